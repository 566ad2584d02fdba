//! Peer test: TE and s-TE (DESIGN §7) against PyPI `evo`'s own Umeyama alignment
//! (`evo.core.geometry.umeyama_alignment`, run by `tests/peers/evo_align.py`).
//!
//! Random camera centres: truth uniform in a 10 m box; pred = a random Sim(3) of truth plus
//! noise of 0.05–0.5 m per coordinate. Our `hsfm::metrics::{te, s_te}` must agree with evo to
//! 1e-9, absolute and relative.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "tests fail by panicking"
)]

mod common;

use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use serde::Deserialize;

const TOL: f64 = 1e-9;

#[derive(Debug, Deserialize)]
struct EvoOutput {
    te_m: f64,
    s_te_m: f64,
    n: usize,
}

fn random_rotation(rng: &mut StdRng) -> UnitQuaternion<f64> {
    // Uniform on SO(3): a uniform point in the unit 4-ball, normalised.
    loop {
        let q = Quaternion::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        );
        let n = q.norm();
        if n > 0.1 && n <= 1.0 {
            return UnitQuaternion::from_quaternion(q);
        }
    }
}

fn random_vector(rng: &mut StdRng, half_width: f64) -> Vector3<f64> {
    if half_width == 0.0 {
        return Vector3::zeros();
    }
    Vector3::from_fn(|_, _| rng.random_range(-half_width..half_width))
}

/// (pred, truth) camera centres for one case.
fn random_case(
    rng: &mut StdRng,
    cameras: usize,
    noise_m: f64,
) -> (Vec<Vector3<f64>>, Vec<Vector3<f64>>) {
    let truth: Vec<_> = (0..cameras)
        .map(|_| random_vector(rng, 5.0) + Vector3::new(0.0, 0.0, 5.0))
        .collect();
    let rotation = random_rotation(rng);
    let scale = rng.random_range(0.3..3.0);
    let translation = random_vector(rng, 20.0);
    let pred = truth
        .iter()
        .map(|x| scale * (rotation * x) + translation + random_vector(rng, noise_m))
        .collect();
    (pred, truth)
}

fn evo(python: &std::path::Path, pred: &[Vector3<f64>], truth: &[Vector3<f64>]) -> EvoOutput {
    let rows = |v: &[Vector3<f64>]| v.iter().map(|p| [p.x, p.y, p.z]).collect::<Vec<_>>();
    let input = serde_json::json!({ "pred": rows(pred), "truth": rows(truth) });
    let path = common::temp_path("peer-evo", "json");
    std::fs::write(&path, serde_json::to_vec(&input).unwrap()).unwrap();
    let stdout = common::run_peer(
        python,
        &common::peer_script("evo_align.py"),
        &[path.as_os_str()],
    );
    std::fs::remove_file(&path).ok();
    let out: EvoOutput = serde_json::from_str(stdout.trim())
        .unwrap_or_else(|e| panic!("evo_align.py printed {stdout:?}: {e}"));
    assert_eq!(out.n, pred.len());
    out
}

fn assert_agree(what: &str, ours: f64, peer: f64, relative: bool) {
    let diff = (ours - peer).abs();
    assert!(
        diff <= TOL,
        "{what}: ours {ours:.17e} vs evo {peer:.17e} (absolute difference {diff:.3e})"
    );
    if relative {
        assert!(
            diff <= TOL * peer.abs(),
            "{what}: ours {ours:.17e} vs evo {peer:.17e} (relative difference {:.3e})",
            diff / peer.abs()
        );
    }
}

#[test]
fn te_and_s_te_agree_with_evo() {
    let Some(python) = common::peer_python() else {
        return;
    };
    let mut rng = StdRng::seed_from_u64(0x45_56_4f);
    let mut checked = 0;
    for cameras in [3, 4, 8, 16, 64] {
        for _ in 0..3 {
            let noise_m = rng.random_range(0.05..0.5);
            let (pred, truth) = random_case(&mut rng, cameras, noise_m);
            let peer = evo(&python, &pred, &truth);
            let te = hsfm::metrics::te(&pred, &truth).expect("te");
            let s_te = hsfm::metrics::s_te(&pred, &truth).expect("s_te");
            let case = format!("{cameras} cameras, noise {noise_m:.3} m");
            assert_agree(&format!("TE, {case}"), te, peer.te_m, true);
            assert_agree(&format!("s-TE, {case}"), s_te, peer.s_te_m, true);
            // The Sim(3) fit can only do better than the SE(3) fit of the same data.
            assert!(s_te <= te + TOL, "{case}: s-TE {s_te} > TE {te}");
            checked += 1;
        }
    }
    // Exact correspondences up to a Sim(3): s-TE is zero for both (to rounding).
    let (pred, truth) = random_case(&mut rng, 8, 0.0);
    let peer = evo(&python, &pred, &truth);
    let s_te = hsfm::metrics::s_te(&pred, &truth).expect("s_te");
    assert_agree("s-TE, exact Sim(3)", s_te, peer.s_te_m, false);
    assert!(s_te < 1e-9, "s-TE of an exact Sim(3) is {s_te}");
    let te = hsfm::metrics::te(&pred, &truth).expect("te");
    assert_agree("TE, exact Sim(3)", te, peer.te_m, true);
    checked += 1;
    eprintln!("peer_evo: {checked} cases agree with evo to {TOL:e}");
}
