//! Human metrics: W-MPJPE, GA-MPJPE, PA-MPJPE (metres).

use nalgebra::Vector3;

use super::cameras::two_camera_se3;
use super::MetricsError;
use crate::geometry::{umeyama_se3, umeyama_sim3, Se3};

/// Joints of several people; `joints[h][j]` is joint j of person h. Predicted and true sets
/// must list the same people in the same order with the same joints.
pub type PeopleJoints = [Vec<Vector3<f64>>];

fn check_people(pred: &PeopleJoints, truth: &PeopleJoints) -> Result<(), MetricsError> {
    if pred.len() != truth.len() {
        return Err(MetricsError::PeopleCountMismatch {
            pred: pred.len(),
            truth: truth.len(),
        });
    }
    for (person, (p, t)) in pred.iter().zip(truth).enumerate() {
        if p.len() != t.len() {
            return Err(MetricsError::JointCountMismatch {
                person,
                pred: p.len(),
                truth: t.len(),
            });
        }
    }
    Ok(())
}

/// Errors of every joint of every person after mapping the prediction through `fit`.
fn joint_errors(
    pred: &PeopleJoints,
    truth: &PeopleJoints,
    fit: impl Fn(&Vector3<f64>) -> Vector3<f64>,
) -> Vec<f64> {
    pred.iter()
        .zip(truth)
        .flat_map(|(p, t)| {
            p.iter()
                .zip(t)
                .map(|(pj, tj)| (fit(pj) - tj).norm())
                .collect::<Vec<_>>()
        })
        .collect()
}

/// The SE(3) world alignment used by W-MPJPE: the fit of predicted to true camera centres
/// (cameras are `camera_from_world`). With two cameras the centres leave the roll about the
/// baseline free; it is fixed by the cameras' orientations (see `two_camera_se3`).
pub fn world_alignment_from_cameras(
    pred_cameras: &[Se3],
    true_cameras: &[Se3],
) -> Result<Se3, MetricsError> {
    if pred_cameras.len() != true_cameras.len() {
        return Err(MetricsError::CameraCountMismatch {
            pred: pred_cameras.len(),
            truth: true_cameras.len(),
        });
    }
    match true_cameras.len() {
        0 | 1 => Err(MetricsError::TooFewCameras {
            cameras: true_cameras.len(),
        }),
        2 => two_camera_se3(pred_cameras, true_cameras),
        _ => {
            let pc: Vec<_> = pred_cameras.iter().map(Se3::camera_centre).collect();
            let tc: Vec<_> = true_cameras.iter().map(Se3::camera_centre).collect();
            Ok(umeyama_se3(&pc, &tc, None)?)
        }
    }
}

/// W-MPJPE per joint: errors after the SE(3) fit of the camera centres (no scale: the
/// reconstruction must be metric).
pub fn w_mpjpe_errors(
    pred_cameras: &[Se3],
    true_cameras: &[Se3],
    pred: &PeopleJoints,
    truth: &PeopleJoints,
) -> Result<Vec<f64>, MetricsError> {
    check_people(pred, truth)?;
    let world = world_alignment_from_cameras(pred_cameras, true_cameras)?;
    Ok(joint_errors(pred, truth, |p| world.act(p)))
}

/// GA-MPJPE per joint: errors after one Sim(3) fit over all people's joints together.
pub fn ga_mpjpe_errors(
    pred: &PeopleJoints,
    truth: &PeopleJoints,
) -> Result<Vec<f64>, MetricsError> {
    check_people(pred, truth)?;
    let p: Vec<_> = pred.iter().flatten().copied().collect();
    let t: Vec<_> = truth.iter().flatten().copied().collect();
    let fit = umeyama_sim3(&p, &t, None)?;
    Ok(joint_errors(pred, truth, |x| fit.act(x)))
}

/// PA-MPJPE per joint: errors after a Sim(3) fit per person.
pub fn pa_mpjpe_errors(
    pred: &PeopleJoints,
    truth: &PeopleJoints,
) -> Result<Vec<f64>, MetricsError> {
    check_people(pred, truth)?;
    let mut out = Vec::new();
    for (p, t) in pred.iter().zip(truth) {
        let fit = umeyama_sim3(p, t, None)?;
        out.extend(p.iter().zip(t).map(|(pj, tj)| (fit.act(pj) - tj).norm()));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{Sim3, So3};

    fn person(offset: Vector3<f64>) -> Vec<Vector3<f64>> {
        // A crude 5-joint stick figure, 1.7 m tall.
        [
            Vector3::new(0.0, 0.0, 0.0),
            Vector3::new(0.0, 0.9, 0.0),
            Vector3::new(0.0, 1.7, 0.0),
            Vector3::new(-0.4, 1.4, 0.1),
            Vector3::new(0.4, 1.4, -0.1),
        ]
        .iter()
        .map(|j| j + offset)
        .collect()
    }

    fn rig() -> Vec<Se3> {
        [(4.0, 0.0), (0.0, 4.0), (-4.0, 0.5), (0.3, -4.0)]
            .iter()
            .map(|&(x, z)| {
                let rotation = So3::exp(&Vector3::new(0.1 * x, 0.2 * z, 0.05));
                let centre = Vector3::new(x, 1.8, z);
                Se3::new(rotation, -rotation.act(&centre))
            })
            .collect()
    }

    #[test]
    fn a_rigidly_moved_world_has_zero_w_mpjpe() {
        let truth = vec![
            person(Vector3::zeros()),
            person(Vector3::new(1.5, 0.0, 0.5)),
        ];
        let cams = rig();
        let motion = Se3::new(
            So3::exp(&Vector3::new(0.5, -0.3, 2.0)),
            Vector3::new(1.0, -5.0, 2.0),
        );
        let pred: Vec<_> = truth
            .iter()
            .map(|p| p.iter().map(|j| motion.act(j)).collect())
            .collect();
        let pred_cams: Vec<_> = cams.iter().map(|c| c.compose(&motion.inverse())).collect();
        let e = w_mpjpe_errors(&pred_cams, &cams, &pred, &truth).unwrap();
        assert!(e.iter().all(|&x| x < 1e-12), "{e:?}");
        // Same for two cameras, where the roll comes from the orientations.
        let e2 = w_mpjpe_errors(&pred_cams[..2], &cams[..2], &pred, &truth).unwrap();
        assert!(e2.iter().all(|&x| x < 1e-10), "{e2:?}");
    }

    #[test]
    fn people_displaced_in_a_correct_rig_show_up_in_w_mpjpe_only() {
        // Cameras exact; person 1 translated by 0.3 m. W-MPJPE: 0 for person 0's joints and
        // 0.3 for person 1's; PA-MPJPE: 0 (each person is exact up to its own similarity).
        let truth = vec![
            person(Vector3::zeros()),
            person(Vector3::new(1.5, 0.0, 0.5)),
        ];
        let mut pred = truth.clone();
        for j in pred[1].iter_mut() {
            *j += Vector3::new(0.0, 0.0, 0.3);
        }
        let cams = rig();
        let w = w_mpjpe_errors(&cams, &cams, &pred, &truth).unwrap();
        for (k, e) in w.iter().enumerate() {
            let want = if k < 5 { 0.0 } else { 0.3 };
            assert!((e - want).abs() < 1e-12);
        }
        let pa = pa_mpjpe_errors(&pred, &truth).unwrap();
        assert!(pa.iter().all(|&e| e < 1e-12));
        // GA: one similarity cannot undo a relative displacement; the error is positive.
        let ga = ga_mpjpe_errors(&pred, &truth).unwrap();
        let ga_mean = ga.iter().sum::<f64>() / ga.len() as f64;
        assert!(ga_mean > 0.01, "GA-MPJPE {ga_mean}");
    }

    #[test]
    fn a_scaled_group_has_zero_ga_mpjpe_but_not_w_mpjpe() {
        let truth = vec![
            person(Vector3::zeros()),
            person(Vector3::new(1.5, 0.0, 0.5)),
        ];
        let s = Sim3::new(
            1.2,
            So3::exp(&Vector3::new(0.0, 0.7, 0.0)),
            Vector3::new(0.2, 0.0, 0.1),
        );
        let pred: Vec<_> = truth
            .iter()
            .map(|p| p.iter().map(|j| s.act(j)).collect())
            .collect();
        let ga = ga_mpjpe_errors(&pred, &truth).unwrap();
        assert!(ga.iter().all(|&e| e < 1e-12));
        let cams = rig();
        let w = w_mpjpe_errors(&cams, &cams, &pred, &truth).unwrap();
        assert!(w.iter().sum::<f64>() / w.len() as f64 > 0.1);
    }

    #[test]
    fn mismatched_people_are_errors() {
        let a = vec![person(Vector3::zeros())];
        let b = vec![person(Vector3::zeros()), person(Vector3::zeros())];
        assert!(matches!(
            ga_mpjpe_errors(&a, &b),
            Err(MetricsError::PeopleCountMismatch { .. })
        ));
        let mut c = a.clone();
        c[0].pop();
        assert!(matches!(
            pa_mpjpe_errors(&c, &a),
            Err(MetricsError::JointCountMismatch {
                person: 0,
                pred: 4,
                truth: 5
            })
        ));
    }
}
