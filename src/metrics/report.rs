//! The metrics table: per-element errors pooled over frames, as JSON and as aligned text.

use std::fmt;

use nalgebra::Vector3;
use serde::ser::{Serialize, SerializeMap, Serializer};

use super::{
    centre_errors_se3, centre_errors_sim3, ga_mpjpe_errors, pa_mpjpe_errors,
    relative_rotation_errors_deg, scene_scale, share_within, w_mpjpe_errors, MetricsError,
};
use crate::geometry::Se3;

/// One timestamp's prediction and ground truth, matched by camera id and person id.
#[derive(Debug, Clone, Copy)]
pub struct EvalFrame<'a> {
    /// Predicted `camera_from_world` per camera.
    pub pred_camera_from_world: &'a [Se3],
    /// True `camera_from_world` per camera, same order.
    pub true_camera_from_world: &'a [Se3],
    /// Predicted joints per person (the 17 COCO body joints unless stated), world frame.
    pub pred_joints: &'a [Vec<Vector3<f64>>],
    /// True joints per person, same order.
    pub true_joints: &'a [Vec<Vector3<f64>>],
}

/// One timestamp's prediction and ground truth, owned: what a benchmark collects over a run
/// before it pools the metrics ([`MetricsReport::evaluate_scored`]).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ScoredFrame {
    /// Predicted `camera_from_world` per camera.
    pub pred_camera_from_world: Vec<Se3>,
    /// True `camera_from_world` per camera, same order.
    pub true_camera_from_world: Vec<Se3>,
    /// Predicted joints per person (the 17 COCO body joints unless stated), world frame, metres.
    pub pred_joints: Vec<Vec<Vector3<f64>>>,
    /// True joints per person, same order.
    pub true_joints: Vec<Vec<Vector3<f64>>>,
}

impl ScoredFrame {
    /// The borrowed view the metrics read.
    pub fn as_eval(&self) -> EvalFrame<'_> {
        EvalFrame {
            pred_camera_from_world: &self.pred_camera_from_world,
            true_camera_from_world: &self.true_camera_from_world,
            pred_joints: &self.pred_joints,
            true_joints: &self.true_joints,
        }
    }
}

/// Thresholds of the accuracy metrics.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MetricsConfig {
    /// RRA@τ thresholds, degrees.
    pub rotation_thresholds_deg: Vec<f64>,
    /// CCA@τ and s-CCA@τ thresholds, percent of the scene scale.
    pub centre_thresholds_pct: Vec<f64>,
}

impl Default for MetricsConfig {
    /// τ = 10 and 15, as in the paper's tables.
    fn default() -> Self {
        Self {
            rotation_thresholds_deg: vec![10.0, 15.0],
            centre_thresholds_pct: vec![10.0, 15.0],
        }
    }
}

/// The paper's metrics over one or more frames. Each error is pooled over all its elements
/// (joints, cameras, camera pairs) of all frames and then averaged. `None` means not
/// applicable: no people for the human metrics; two cameras for the Sim(3)-aligned camera
/// metrics, which a similarity makes trivially perfect.
#[derive(Debug, Clone, PartialEq)]
pub struct MetricsReport {
    /// The thresholds used.
    pub config: MetricsConfig,
    /// Frames pooled.
    pub frames: usize,
    /// Most cameras in one frame.
    pub cameras: usize,
    /// Most people in one frame.
    pub people: usize,
    /// W-MPJPE, metres: joint error after one SE(3) fit of the predicted to the true camera centres.
    pub w_mpjpe_m: Option<f64>,
    /// GA-MPJPE, metres: joint error after one Sim(3) fit over all people's joints together.
    pub ga_mpjpe_m: Option<f64>,
    /// PA-MPJPE, metres: joint error after a Sim(3) fit per person.
    pub pa_mpjpe_m: Option<f64>,
    /// TE, metres: camera-centre error after an SE(3) fit of the centres.
    pub te_m: Option<f64>,
    /// s-TE, metres: camera-centre error after a Sim(3) fit of the centres (`None` with two cameras).
    pub s_te_m: Option<f64>,
    /// AE, degrees: geodesic error of the relative rotations over camera pairs i < j.
    pub ae_deg: Option<f64>,
    /// RRA@τ per rotation threshold.
    pub rra: Vec<Option<f64>>,
    /// CCA@τ per centre threshold.
    pub cca: Vec<Option<f64>>,
    /// s-CCA@τ per centre threshold.
    pub s_cca: Vec<Option<f64>>,
}

fn mean(v: &[f64]) -> Option<f64> {
    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
}

/// Centre errors as fractions of their frame's scene scale, for CCA.
fn relative(errors: &[f64], scale: f64) -> impl Iterator<Item = f64> + '_ {
    errors.iter().map(move |e| e / scale)
}

impl MetricsReport {
    /// [`MetricsReport::evaluate`] over owned frames.
    pub fn evaluate_scored<'a>(
        frames: impl IntoIterator<Item = &'a ScoredFrame>,
        config: &MetricsConfig,
    ) -> Result<Self, MetricsError> {
        let frames: Vec<EvalFrame> = frames.into_iter().map(ScoredFrame::as_eval).collect();
        Self::evaluate(&frames, config)
    }

    /// Computes every metric over the frames.
    pub fn evaluate(
        frames: &[EvalFrame<'_>],
        config: &MetricsConfig,
    ) -> Result<Self, MetricsError> {
        for &value in &config.rotation_thresholds_deg {
            if !(value.is_finite() && value > 0.0) {
                return Err(MetricsError::BadThreshold {
                    name: "rotation_thresholds_deg",
                    value,
                });
            }
        }
        for &value in &config.centre_thresholds_pct {
            if !(value.is_finite() && value > 0.0) {
                return Err(MetricsError::BadThreshold {
                    name: "centre_thresholds_pct",
                    value,
                });
            }
        }
        let (mut w, mut ga, mut pa) = (Vec::new(), Vec::new(), Vec::new());
        let (mut te, mut s_te, mut te_rel, mut s_te_rel) =
            (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        let mut angles = Vec::new();
        let (mut cameras, mut people) = (0, 0);
        for frame in frames {
            let pc: Vec<_> = frame
                .pred_camera_from_world
                .iter()
                .map(Se3::camera_centre)
                .collect();
            let tc: Vec<_> = frame
                .true_camera_from_world
                .iter()
                .map(Se3::camera_centre)
                .collect();
            let scale = scene_scale(&tc);
            let errors = centre_errors_se3(&pc, &tc)?;
            te_rel.extend(relative(&errors, scale));
            te.extend(errors);
            if let Some(errors) = centre_errors_sim3(&pc, &tc)? {
                s_te_rel.extend(relative(&errors, scale));
                s_te.extend(errors);
            }
            let pr: Vec<_> = frame
                .pred_camera_from_world
                .iter()
                .map(|c| c.rotation)
                .collect();
            let tr: Vec<_> = frame
                .true_camera_from_world
                .iter()
                .map(|c| c.rotation)
                .collect();
            angles.extend(relative_rotation_errors_deg(&pr, &tr)?);
            if !frame.true_joints.is_empty() {
                w.extend(w_mpjpe_errors(
                    frame.pred_camera_from_world,
                    frame.true_camera_from_world,
                    frame.pred_joints,
                    frame.true_joints,
                )?);
                ga.extend(ga_mpjpe_errors(frame.pred_joints, frame.true_joints)?);
                pa.extend(pa_mpjpe_errors(frame.pred_joints, frame.true_joints)?);
            }
            cameras = cameras.max(tc.len());
            people = people.max(frame.true_joints.len());
        }
        let share = |values: &[f64], t: f64| (!values.is_empty()).then(|| share_within(values, t));
        Ok(Self {
            frames: frames.len(),
            cameras,
            people,
            w_mpjpe_m: mean(&w),
            ga_mpjpe_m: mean(&ga),
            pa_mpjpe_m: mean(&pa),
            te_m: mean(&te),
            s_te_m: mean(&s_te),
            ae_deg: mean(&angles),
            rra: config
                .rotation_thresholds_deg
                .iter()
                .map(|&t| share(&angles, t))
                .collect(),
            cca: config
                .centre_thresholds_pct
                .iter()
                .map(|&t| share(&te_rel, t / 100.0))
                .collect(),
            s_cca: config
                .centre_thresholds_pct
                .iter()
                .map(|&t| share(&s_te_rel, t / 100.0))
                .collect(),
            config: config.clone(),
        })
    }

    /// Rows of (name, JSON key, value, unit or note), in the paper's order.
    pub(crate) fn rows(&self) -> Vec<(String, String, Option<f64>, &'static str)> {
        let tau = |t: f64| {
            if t.fract() == 0.0 {
                format!("{t:.0}")
            } else {
                format!("{t}").replace('.', "p")
            }
        };
        let mut rows = vec![
            ("W-MPJPE".into(), "w_mpjpe_m".into(), self.w_mpjpe_m, "m"),
            ("GA-MPJPE".into(), "ga_mpjpe_m".into(), self.ga_mpjpe_m, "m"),
            ("PA-MPJPE".into(), "pa_mpjpe_m".into(), self.pa_mpjpe_m, "m"),
            ("TE".into(), "te_m".into(), self.te_m, "m"),
            ("s-TE".into(), "s_te_m".into(), self.s_te_m, "m"),
            ("AE".into(), "ae_deg".into(), self.ae_deg, "deg"),
        ];
        for (t, v) in self.config.rotation_thresholds_deg.iter().zip(&self.rra) {
            rows.push((
                format!("RRA@{t}"),
                format!("rra_at_{}deg", tau(*t)),
                *v,
                "share",
            ));
        }
        for (t, v) in self.config.centre_thresholds_pct.iter().zip(&self.cca) {
            rows.push((
                format!("CCA@{t}"),
                format!("cca_at_{}pct", tau(*t)),
                *v,
                "share",
            ));
        }
        for (t, v) in self.config.centre_thresholds_pct.iter().zip(&self.s_cca) {
            rows.push((
                format!("s-CCA@{t}"),
                format!("s_cca_at_{}pct", tau(*t)),
                *v,
                "share",
            ));
        }
        rows
    }

    pub(crate) fn not_applicable_reason(&self, key: &str) -> &'static str {
        if key.starts_with("s_") && self.cameras == 2 {
            "n/a (2 cameras: a similarity fits them exactly)"
        } else if key.contains("mpjpe") && self.people == 0 {
            "n/a (no people)"
        } else {
            "n/a"
        }
    }
}

/// One flat JSON object: `frames`, `cameras`, `people` and one key per metric with its unit in
/// the name (`w_mpjpe_m`, `ae_deg`, `rra_at_10deg`, `cca_at_15pct`, …); `null` when not
/// applicable.
impl Serialize for MetricsReport {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let rows = self.rows();
        let mut map = serializer.serialize_map(Some(3 + rows.len()))?;
        map.serialize_entry("frames", &self.frames)?;
        map.serialize_entry("cameras", &self.cameras)?;
        map.serialize_entry("people", &self.people)?;
        for (_, key, value, _) in &rows {
            map.serialize_entry(key, value)?;
        }
        map.end()
    }
}

/// An aligned table: metric, value, unit; "n/a (why)" where not applicable.
impl fmt::Display for MetricsReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "{} frame(s), {} camera(s), {} people",
            self.frames, self.cameras, self.people
        )?;
        writeln!(f, "{:<10} {:>10}  unit", "metric", "value")?;
        for (name, key, value, unit) in self.rows() {
            match value {
                Some(v) => writeln!(f, "{name:<10} {v:>10.4}  {unit}")?,
                None => writeln!(
                    f,
                    "{name:<10} {:>10}  {}",
                    "-",
                    self.not_applicable_reason(&key)
                )?,
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::So3;

    fn rig(n: usize) -> Vec<Se3> {
        (0..n)
            .map(|k| {
                let a = k as f64 * std::f64::consts::TAU / n as f64;
                let rotation = So3::exp(&Vector3::new(0.0, a + 0.3, 0.1));
                let centre = Vector3::new(3.0 * a.cos(), 1.5, 3.0 * a.sin());
                Se3::new(rotation, -rotation.act(&centre))
            })
            .collect()
    }

    fn people() -> Vec<Vec<Vector3<f64>>> {
        vec![
            vec![
                Vector3::new(0.0, 0.0, 0.0),
                Vector3::new(0.0, 1.0, 0.0),
                Vector3::new(0.3, 1.5, 0.0),
            ],
            vec![
                Vector3::new(1.0, 0.0, 0.0),
                Vector3::new(1.0, 1.0, 0.1),
                Vector3::new(1.2, 1.6, 0.0),
            ],
        ]
    }

    #[test]
    fn perfect_prediction_gives_zero_errors_and_full_accuracy() {
        let cams = rig(4);
        let joints = people();
        let frame = EvalFrame {
            pred_camera_from_world: &cams,
            true_camera_from_world: &cams,
            pred_joints: &joints,
            true_joints: &joints,
        };
        let r = MetricsReport::evaluate(&[frame, frame], &MetricsConfig::default()).unwrap();
        assert_eq!((r.frames, r.cameras, r.people), (2, 4, 2));
        for v in [
            r.w_mpjpe_m,
            r.ga_mpjpe_m,
            r.pa_mpjpe_m,
            r.te_m,
            r.s_te_m,
            r.ae_deg,
        ] {
            assert!(v.unwrap() < 1e-9);
        }
        assert!(r
            .rra
            .iter()
            .chain(&r.cca)
            .chain(&r.s_cca)
            .all(|v| *v == Some(1.0)));
        let json = serde_json::to_value(&r).unwrap();
        assert_eq!(json["rra_at_10deg"], 1.0);
        assert_eq!(json["s_cca_at_15pct"], 1.0);
        assert_eq!(json["people"], 2);
        let table = r.to_string();
        assert!(
            table.contains("W-MPJPE") && table.contains("s-CCA@15"),
            "{table}"
        );
    }

    #[test]
    fn two_cameras_report_sim3_metrics_as_not_applicable() {
        let cams = rig(2);
        let frame = EvalFrame {
            pred_camera_from_world: &cams,
            true_camera_from_world: &cams,
            pred_joints: &[],
            true_joints: &[],
        };
        let r = MetricsReport::evaluate(&[frame], &MetricsConfig::default()).unwrap();
        assert!(r.s_te_m.is_none() && r.s_cca.iter().all(Option::is_none));
        assert!(r.te_m.is_some() && r.cca.iter().all(Option::is_some));
        assert!(r.w_mpjpe_m.is_none());
        let json = serde_json::to_value(&r).unwrap();
        assert!(json["s_te_m"].is_null());
        assert!(r.to_string().contains("n/a (2 cameras"), "{r}");
        assert!(r.to_string().contains("n/a (no people)"), "{r}");
    }

    #[test]
    fn thresholds_are_parameters() {
        let cams = rig(4);
        // Rotate camera 0 by 12° about its axis: three of six pairs are 12° off.
        let mut pred = cams.clone();
        pred[0].rotation =
            So3::exp(&Vector3::new(0.0, 0.0, 12f64.to_radians())).compose(&pred[0].rotation);
        pred[0].translation = -pred[0].rotation.act(&cams[0].camera_centre());
        let frame = EvalFrame {
            pred_camera_from_world: &pred,
            true_camera_from_world: &cams,
            pred_joints: &[],
            true_joints: &[],
        };
        let config = MetricsConfig {
            rotation_thresholds_deg: vec![5.0, 12.5, 30.0],
            centre_thresholds_pct: vec![2.5],
        };
        let r = MetricsReport::evaluate(&[frame], &config).unwrap();
        assert_eq!(r.rra, vec![Some(0.5), Some(1.0), Some(1.0)]);
        let json = serde_json::to_value(&r).unwrap();
        assert_eq!(json["rra_at_12p5deg"], 1.0);
        assert_eq!(json["cca_at_2p5pct"], 1.0);
        let bad = MetricsConfig {
            rotation_thresholds_deg: vec![-1.0],
            ..MetricsConfig::default()
        };
        assert!(MetricsReport::evaluate(&[frame], &bad).is_err());
    }

    /// Owned frames pool to the same report as the borrowed ones, predictions on the
    /// prediction side: a world that is 10 % too big shows in TE against the truth's own size.
    #[test]
    fn owned_frames_give_the_borrowed_frames_report() {
        let truth = rig(4);
        let big: Vec<Se3> = truth
            .iter()
            .map(|c| Se3::new(c.rotation, 1.1 * c.translation))
            .collect();
        let joints = people();
        let owned = vec![ScoredFrame {
            pred_camera_from_world: big.clone(),
            true_camera_from_world: truth.clone(),
            pred_joints: joints.clone(),
            true_joints: joints.clone(),
        }];
        let borrowed = [EvalFrame {
            pred_camera_from_world: &big,
            true_camera_from_world: &truth,
            pred_joints: &joints,
            true_joints: &joints,
        }];
        let config = MetricsConfig::default();
        let a = MetricsReport::evaluate_scored(&owned, &config).unwrap();
        let b = MetricsReport::evaluate(&borrowed, &config).unwrap();
        assert_eq!(a, b);
        let view = owned[0].as_eval();
        assert!(std::ptr::eq(
            view.pred_camera_from_world,
            &owned[0].pred_camera_from_world[..]
        ));
        assert!(std::ptr::eq(
            view.true_camera_from_world,
            &owned[0].true_camera_from_world[..]
        ));
        assert!(std::ptr::eq(view.pred_joints, &owned[0].pred_joints[..]));
        assert!(std::ptr::eq(view.true_joints, &owned[0].true_joints[..]));
        assert!(a.te_m.unwrap() > 0.01);
    }
}
