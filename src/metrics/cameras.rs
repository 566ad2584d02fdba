//! Camera metrics: TE, s-TE, AE, RRA@τ, CCA@τ, s-CCA@τ.

use nalgebra::Vector3;

use super::MetricsError;
use crate::geometry::{umeyama_se3, umeyama_sim3, Se3, So3};

/// The scene scale of RelPose++ (their eq. 7) used by CCA: the largest distance of a true
/// camera centre from the centroid of all true centres.
pub fn scene_scale(true_centres: &[Vector3<f64>]) -> f64 {
    if true_centres.is_empty() {
        return 0.0;
    }
    let centroid = true_centres.iter().sum::<Vector3<f64>>() / true_centres.len() as f64;
    true_centres
        .iter()
        .map(|c| (c - centroid).norm())
        .fold(0.0, f64::max)
}

fn check_counts(pred: usize, truth: usize) -> Result<(), MetricsError> {
    if pred != truth {
        return Err(MetricsError::CameraCountMismatch { pred, truth });
    }
    if truth < 2 {
        return Err(MetricsError::TooFewCameras { cameras: truth });
    }
    Ok(())
}

/// The rigid transform that best maps two predicted centres onto two true ones: midpoints
/// matched, baselines made parallel by the smallest rotation. The roll about the baseline is
/// left at that smallest rotation; callers that need it fixed use [`two_camera_se3`].
fn two_centre_alignment(
    pred: &[Vector3<f64>],
    truth: &[Vector3<f64>],
) -> Result<(So3, Vector3<f64>, Vector3<f64>), MetricsError> {
    let bp = pred[1] - pred[0];
    let bt = truth[1] - truth[0];
    if bp.norm() == 0.0 || bt.norm() == 0.0 {
        return Err(MetricsError::Alignment(
            crate::geometry::GeometryError::Degenerate {
                reason: "the two camera centres coincide".into(),
            },
        ));
    }
    let (up, ut) = (bp.normalize(), bt.normalize());
    let axis = up.cross(&ut);
    let sin = axis.norm();
    let cos = up.dot(&ut);
    let rotation = if sin > 1e-12 {
        So3::exp(&(axis / sin * sin.atan2(cos)))
    } else if cos > 0.0 {
        So3::identity()
    } else {
        // Antiparallel: a half turn about any axis perpendicular to the baseline.
        let helper = if up.x.abs() < 0.9 {
            Vector3::x()
        } else {
            Vector3::y()
        };
        So3::exp(&(up.cross(&helper).normalize() * std::f64::consts::PI))
    };
    Ok((
        rotation,
        (pred[0] + pred[1]) / 2.0,
        (truth[0] + truth[1]) / 2.0,
    ))
}

/// SE(3) world alignment `true_world_from_pred_world` for two cameras. Two centres fix all but
/// the roll about the baseline; the roll is chosen to best align the cameras' orientations
/// (closed form: maximise Σ_c tr(R_true,cᵀ exp(φ[u]×) R0 R_pred,c) over φ).
pub(crate) fn two_camera_se3(pred: &[Se3], truth: &[Se3]) -> Result<Se3, MetricsError> {
    let pc: Vec<_> = pred.iter().map(Se3::camera_centre).collect();
    let tc: Vec<_> = truth.iter().map(Se3::camera_centre).collect();
    let (r0, mid_p, mid_t) = two_centre_alignment(&pc, &tc)?;
    let u = (tc[1] - tc[0]).normalize();
    let k = crate::geometry::hat(&u);
    // Rotations world_from_camera.
    let m = pred
        .iter()
        .zip(truth)
        .fold(nalgebra::Matrix3::zeros(), |acc, (p, t)| {
            acc + r0.matrix() * p.rotation.matrix().transpose() * t.rotation.matrix()
        });
    let a = (k * m).trace();
    let b = (k * k * m).trace();
    let phi = a.atan2(-b);
    let rotation = So3::exp(&(u * phi)).compose(&r0);
    Ok(Se3::new(rotation, mid_t - rotation.act(&mid_p)))
}

/// Per-camera centre errors (metres) after the least-squares SE(3) fit of the predicted
/// centres to the true ones. Two cameras have a closed form: |‖b_pred‖ − ‖b_true‖| / 2 each.
pub fn centre_errors_se3(
    pred_centres: &[Vector3<f64>],
    true_centres: &[Vector3<f64>],
) -> Result<Vec<f64>, MetricsError> {
    check_counts(pred_centres.len(), true_centres.len())?;
    if true_centres.len() == 2 {
        let (rotation, mid_p, mid_t) = two_centre_alignment(pred_centres, true_centres)?;
        return Ok(pred_centres
            .iter()
            .zip(true_centres)
            .map(|(p, t)| (rotation.act(&(p - mid_p)) + mid_t - t).norm())
            .collect());
    }
    let fit = umeyama_se3(pred_centres, true_centres, None)?;
    Ok(pred_centres
        .iter()
        .zip(true_centres)
        .map(|(p, t)| (fit.act(p) - t).norm())
        .collect())
}

/// Per-camera centre errors after the least-squares Sim(3) fit; `None` with two cameras, where
/// a similarity maps any two centres exactly and the metric says nothing.
pub fn centre_errors_sim3(
    pred_centres: &[Vector3<f64>],
    true_centres: &[Vector3<f64>],
) -> Result<Option<Vec<f64>>, MetricsError> {
    check_counts(pred_centres.len(), true_centres.len())?;
    if true_centres.len() == 2 {
        return Ok(None);
    }
    let fit = umeyama_sim3(pred_centres, true_centres, None)?;
    Ok(Some(
        pred_centres
            .iter()
            .zip(true_centres)
            .map(|(p, t)| (fit.act(p) - t).norm())
            .collect(),
    ))
}

fn mean(values: &[f64]) -> f64 {
    values.iter().sum::<f64>() / values.len() as f64
}

/// TE: mean camera-centre error (metres) after an SE(3) fit of the centres.
pub fn te(
    pred_centres: &[Vector3<f64>],
    true_centres: &[Vector3<f64>],
) -> Result<f64, MetricsError> {
    Ok(mean(&centre_errors_se3(pred_centres, true_centres)?))
}

/// s-TE: mean camera-centre error (metres) after a Sim(3) fit of the centres. Two cameras are
/// an error here ([`centre_errors_sim3`] reports them as not applicable).
pub fn s_te(
    pred_centres: &[Vector3<f64>],
    true_centres: &[Vector3<f64>],
) -> Result<f64, MetricsError> {
    match centre_errors_sim3(pred_centres, true_centres)? {
        Some(errors) => Ok(mean(&errors)),
        None => Err(MetricsError::NotApplicable {
            metric: "s-TE",
            reason: "a similarity maps any two camera centres exactly",
        }),
    }
}

/// Geodesic angles (degrees) between predicted and true relative rotations R_j R_iᵀ of every
/// camera pair i < j, in the order (0,1), (0,2), …, (1,2), …; rotations are `camera_from_world`.
pub fn relative_rotation_errors_deg(pred: &[So3], truth: &[So3]) -> Result<Vec<f64>, MetricsError> {
    check_counts(pred.len(), truth.len())?;
    let n = truth.len();
    let mut out = Vec::with_capacity(n * (n - 1) / 2);
    for i in 0..n {
        for j in i + 1..n {
            let rel_pred = pred[j].compose(&pred[i].inverse());
            let rel_true = truth[j].compose(&truth[i].inverse());
            out.push(rel_pred.angle_to(&rel_true).to_degrees());
        }
    }
    Ok(out)
}

/// AE: mean relative-rotation angle error over camera pairs, degrees.
pub fn ae_deg(pred: &[So3], truth: &[So3]) -> Result<f64, MetricsError> {
    Ok(mean(&relative_rotation_errors_deg(pred, truth)?))
}

/// Share of values at or below a threshold (RRA@τ on angles, CCA@τ on centre errors).
pub fn share_within(values: &[f64], threshold: f64) -> f64 {
    values.iter().filter(|&&v| v <= threshold).count() as f64 / values.len() as f64
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Sim3;
    use std::f64::consts::PI;

    /// Four cameras on the corners of a square of side 2 m at height 1.5 m, looking inwards.
    fn square_rig() -> Vec<Se3> {
        (0..4)
            .map(|k| {
                let a = k as f64 * PI / 2.0;
                let centre = Vector3::new(2f64.sqrt() * a.cos(), 1.5, 2f64.sqrt() * a.sin());
                // Optical axis towards the origin, y down.
                let z = (-centre).normalize();
                let x = Vector3::y().cross(&z).normalize();
                let y = z.cross(&x);
                let world_from_camera = nalgebra::Matrix3::from_columns(&[x, y, z]);
                let rotation = So3::from_matrix(&world_from_camera.transpose());
                Se3::new(rotation, -rotation.act(&centre))
            })
            .collect()
    }

    #[test]
    fn rotated_scaled_square_has_zero_s_te_and_the_derived_te() {
        // Truth: corners (±1, ±1) around the centre, half-diagonal √2. Prediction: the same
        // square scaled by 2 and moved by a rigid transform. The SE(3) fit cannot scale, so it
        // centres the squares and aligns them: each corner is off by (2 − 1)·√2 = √2 m.
        let truth = square_rig();
        let true_centres: Vec<_> = truth.iter().map(Se3::camera_centre).collect();
        let motion = Sim3::new(
            2.0,
            So3::exp(&Vector3::new(0.3, -1.1, 0.4)),
            Vector3::new(4.0, -2.0, 7.0),
        );
        let pred_centres: Vec<_> = true_centres.iter().map(|c| motion.act(c)).collect();
        let te = te(&pred_centres, &true_centres).unwrap();
        assert!((te - 2f64.sqrt()).abs() < 1e-12, "TE = {te}");
        let s_te = s_te(&pred_centres, &true_centres).unwrap();
        assert!(s_te < 1e-12, "s-TE = {s_te}");
        // Scene scale is the half-diagonal, √2: every camera is off by exactly 100 % of it.
        let scale = scene_scale(&true_centres);
        assert!((scale - 2f64.sqrt()).abs() < 1e-12);
        let errors = centre_errors_se3(&pred_centres, &true_centres).unwrap();
        assert_eq!(share_within(&errors, 0.99 * scale), 0.0);
        assert_eq!(share_within(&errors, 1.01 * scale), 1.0);
    }

    #[test]
    fn one_displaced_camera_gives_hand_derived_te() {
        // Truth: square corners (±1, 0, ±1). Prediction: one corner pushed 0.4 m outwards along
        // its diagonal. By symmetry the SE(3) fit keeps the rotation and shifts the prediction by
        // −0.1 m along that diagonal (the mean displacement): errors 0.3, 0.1, 0.1, 0.1.
        let d = Vector3::new(1.0, 0.0, 1.0).normalize();
        let truth = [
            Vector3::new(1.0, 0.0, 1.0),
            Vector3::new(-1.0, 0.0, 1.0),
            Vector3::new(-1.0, 0.0, -1.0),
            Vector3::new(1.0, 0.0, -1.0),
        ];
        let mut pred = truth;
        pred[0] += 0.4 * d;
        let errors = centre_errors_se3(&pred, &truth).unwrap();
        for (e, want) in errors.iter().zip([0.3, 0.1, 0.1, 0.1]) {
            assert!((e - want).abs() < 1e-12, "{errors:?}");
        }
        assert!((te(&pred, &truth).unwrap() - 0.15).abs() < 1e-12);
    }

    #[test]
    fn two_cameras_have_closed_form_te_and_no_sim3_metrics() {
        let truth = [Vector3::new(0.0, 1.0, 0.0), Vector3::new(3.0, 1.0, 4.0)]; // 5 m apart
        let pred = [Vector3::new(10.0, 0.0, 0.0), Vector3::new(10.0, 6.0, 0.0)]; // 6 m apart
        let errors = centre_errors_se3(&pred, &truth).unwrap();
        assert!(
            (errors[0] - 0.5).abs() < 1e-12 && (errors[1] - 0.5).abs() < 1e-12,
            "{errors:?}"
        );
        assert!(centre_errors_sim3(&pred, &truth).unwrap().is_none());
        assert!(matches!(
            s_te(&pred, &truth),
            Err(MetricsError::NotApplicable { .. })
        ));
    }

    #[test]
    fn two_camera_alignment_recovers_a_rigid_motion_with_its_roll() {
        let truth: Vec<_> = square_rig().into_iter().take(2).collect();
        let motion = Se3::new(
            So3::exp(&Vector3::new(-0.7, 0.2, 1.9)),
            Vector3::new(1.0, 2.0, 3.0),
        );
        // Predicted cameras are the true rig in another world frame: pred_world = motion(true).
        let pred: Vec<_> = truth.iter().map(|c| c.compose(&motion.inverse())).collect();
        let fit = two_camera_se3(&pred, &truth).unwrap();
        assert!((fit.to_matrix() - motion.inverse().to_matrix()).norm() < 1e-10);
    }

    #[test]
    fn relative_rotation_errors_are_world_invariant_and_derivable() {
        let truth: Vec<_> = square_rig().iter().map(|c| c.rotation).collect();
        // A change of world frame leaves relative rotations alone.
        let world = So3::exp(&Vector3::new(0.4, 0.5, -0.6));
        let same: Vec<_> = truth.iter().map(|r| r.compose(&world)).collect();
        assert!(ae_deg(&same, &truth).unwrap() < 1e-10);
        // Rotating camera 0 by 12° about its optical axis: pairs (0,1), (0,2), (0,3) are 12°
        // off, the other three exact. AE = 6°, RRA@10 = 0.5, RRA@15 = 1.
        let mut pred = truth.clone();
        pred[0] = So3::exp(&Vector3::new(0.0, 0.0, 12f64.to_radians())).compose(&pred[0]);
        let errors = relative_rotation_errors_deg(&pred, &truth).unwrap();
        assert_eq!(errors.len(), 6);
        assert!((ae_deg(&pred, &truth).unwrap() - 6.0).abs() < 1e-9);
        assert_eq!(share_within(&errors, 10.0), 0.5);
        assert_eq!(share_within(&errors, 15.0), 1.0);
    }

    #[test]
    fn mismatched_or_degenerate_inputs_are_errors() {
        let a = Vector3::zeros();
        assert!(matches!(
            te(&[a, a], &[a]),
            Err(MetricsError::CameraCountMismatch { pred: 2, truth: 1 })
        ));
        assert!(matches!(
            te(&[a], &[a]),
            Err(MetricsError::TooFewCameras { cameras: 1 })
        ));
        let line = [a, Vector3::x(), 2.0 * Vector3::x()];
        let err = te(&line, &line).unwrap_err();
        assert!(err.to_string().contains("collinear"), "{err}");
    }
}
