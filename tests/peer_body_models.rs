//! Peer test: our SMPL-X forward pass (`hsfm::body`) against PyPI `body-models`' independent
//! NumPy SMPL-X (`body_models.smplx.numpy.SMPLX`, run by `tests/peers/body_models_forward.py`;
//! its `pelvis_rotation` is SMPL-X's `global_orient`, flat hand mean).
//!
//! Two models:
//! * a synthetic SMPL-X-layout file the peer writes with NumPy (V = 800, float32, uint32
//!   kintree, 300 shape + 100 expression directions, non-zero pose correctives), loaded here with
//!   `BodyModel::load`;
//! * the open body (`BodyModel::open_body()`), which body-models reads from a padded temporary
//!   copy of `assets/open_body.npz` (zero posedirs, shapedirs padded with zeros, zero hand means).
//!
//! Random shapes and poses (betas in [-2, 2], every one of the 55 joints, jaw, eyes and fingers
//! included, in [-0.5, 0.5] rad per axis-angle component, random translation): every vertex and
//! every joint must agree to 1e-5 m. Two negative controls show that the comparison can fail: the
//! same body with the hands' poses swapped, and the synthetic file without its pose correctives,
//! must both be far outside the tolerance.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "tests fail by panicking"
)]

mod common;

use std::path::Path;

use hsfm::body::{
    BodyModel, BodyOutput, BodyParams, LEFT_HAND_START, NUM_JOINTS, RIGHT_HAND_START,
};
use nalgebra::Vector3;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use serde::Deserialize;
use serde_json::{json, Value};

/// Agreement required on every vertex and joint, metres (Euclidean distance).
const TOL: f64 = 1e-5;
/// A negative control must miss by at least this much.
const CONTROL_MIN: f64 = 100.0 * TOL;
const NUM_SETS: usize = 5;
const SYNTHETIC_VERTICES: usize = 800;

#[derive(Debug, Deserialize)]
struct PeerSet {
    vertices: Vec<[f64; 3]>,
    joints: Vec<[f64; 3]>,
}

#[derive(Debug, Deserialize)]
struct PeerOutput {
    num_vertices: usize,
    sets: Vec<PeerSet>,
}

/// Random SMPL-X parameters: `num_betas` betas and `num_expression` expression coefficients in
/// [-2, 2], all 55 joint rotations with components in [-0.5, 0.5] rad, a random translation.
fn random_params(rng: &mut StdRng, num_betas: usize, num_expression: usize) -> BodyParams {
    let mut p = BodyParams::rest(num_betas);
    for b in p.betas.iter_mut() {
        *b = rng.random_range(-2.0..2.0);
    }
    p.expression = (0..num_expression)
        .map(|_| rng.random_range(-2.0..2.0))
        .collect();
    for r in p.pose.iter_mut() {
        *r = Vector3::from_fn(|_, _| rng.random_range(-0.5..0.5));
    }
    p.transl = Vector3::new(
        rng.random_range(-3.0..3.0),
        rng.random_range(-1.0..1.0),
        rng.random_range(2.0..6.0),
    );
    p
}

/// One parameter set in the peer's request format (body-models' blocks).
fn params_json(p: &BodyParams) -> Value {
    let rows = |joints: &[Vector3<f64>]| -> Vec<[f64; 3]> {
        joints.iter().map(|r| [r.x, r.y, r.z]).collect()
    };
    let v = |r: &Vector3<f64>| [r.x, r.y, r.z];
    json!({
        "betas": p.betas,
        "expression": p.expression,
        "global_orient": v(&p.pose[0]),
        "body_pose": rows(&p.pose[1..22]),
        "jaw_pose": v(&p.pose[22]),
        "leye_pose": v(&p.pose[23]),
        "reye_pose": v(&p.pose[24]),
        "hand_pose": rows(&p.pose[LEFT_HAND_START..NUM_JOINTS]),
        "transl": v(&p.transl),
    })
}

/// Runs the peer on `request` plus the parameter sets.
fn ask_peer(python: &Path, mut request: Value, sets: &[BodyParams]) -> PeerOutput {
    request["sets"] = sets.iter().map(params_json).collect();
    let path = common::temp_path("peer-body-models", "json");
    std::fs::write(&path, serde_json::to_vec(&request).unwrap()).unwrap();
    let stdout = common::run_peer(
        python,
        &common::peer_script("body_models_forward.py"),
        &[path.as_os_str()],
    );
    std::fs::remove_file(&path).ok();
    let out: PeerOutput = serde_json::from_str(stdout.trim()).unwrap_or_else(|e| {
        panic!(
            "body_models_forward.py printed {} bytes that are not its JSON: {e}",
            stdout.len()
        )
    });
    assert_eq!(out.sets.len(), sets.len());
    out
}

/// Largest distance between our vertices and the peer's, and between our joints and the peer's.
fn max_errors(ours: &BodyOutput, peer: &PeerSet) -> (f64, f64) {
    assert_eq!(ours.vertices.len(), peer.vertices.len(), "vertex count");
    assert_eq!(ours.joints.len(), NUM_JOINTS);
    assert_eq!(peer.joints.len(), NUM_JOINTS);
    let worst = |a: &[Vector3<f64>], b: &[[f64; 3]]| {
        a.iter()
            .zip(b)
            .map(|(a, b)| (a - Vector3::from(*b)).norm())
            .fold(0.0, f64::max)
    };
    (
        worst(&ours.vertices, &peer.vertices),
        worst(&ours.joints, &peer.joints),
    )
}

/// The parameters with the left and right hands' poses exchanged (a hand-order mistake).
fn hands_swapped(p: &BodyParams) -> BodyParams {
    let mut q = p.clone();
    for k in 0..RIGHT_HAND_START - LEFT_HAND_START {
        q.pose.swap(LEFT_HAND_START + k, RIGHT_HAND_START + k);
    }
    q
}

/// Compares `model` with the peer's answers; returns the worst (vertex, joint) errors.
fn compare(what: &str, model: &BodyModel, sets: &[BodyParams], peer: &PeerOutput) -> (f64, f64) {
    assert_eq!(
        peer.num_vertices,
        model.num_vertices(),
        "{what}: vertex count"
    );
    let (mut worst_v, mut worst_j) = (0.0f64, 0.0f64);
    for (i, (p, answer)) in sets.iter().zip(&peer.sets).enumerate() {
        let ours = model.forward(p, true).expect("forward");
        let (dv, dj) = max_errors(&ours, answer);
        eprintln!(
            "{what}, set {i} ({} betas, {} expression): max |dv| {dv:.3e} m, max |dJ| {dj:.3e} m",
            p.betas.len(),
            p.expression.len()
        );
        assert!(
            dv < TOL && dj < TOL,
            "{what}, set {i}: ours and body-models differ by {dv:.3e} m on vertices, {dj:.3e} m \
             on joints (tolerance {TOL:e} m)"
        );
        worst_v = worst_v.max(dv);
        worst_j = worst_j.max(dj);
    }
    (worst_v, worst_j)
}

/// Negative control: `model` on `sets` transformed by `change` must miss the peer by more than
/// CONTROL_MIN somewhere, or the comparison would not catch that mistake.
fn control(
    what: &str,
    model: &BodyModel,
    sets: &[BodyParams],
    peer: &PeerOutput,
    change: impl Fn(&BodyParams) -> BodyParams,
) {
    let worst = sets
        .iter()
        .zip(&peer.sets)
        .map(|(p, answer)| {
            let (dv, dj) = max_errors(&model.forward(&change(p), true).unwrap(), answer);
            dv.max(dj)
        })
        .fold(0.0, f64::max);
    eprintln!("negative control, {what}: max error {worst:.3e} m (must exceed {CONTROL_MIN:e})");
    assert!(
        worst > CONTROL_MIN,
        "negative control `{what}` misses body-models by only {worst:.3e} m: the comparison \
         cannot tell that mistake apart"
    );
}

/// Parameter sets for one model: 10 betas (the release's count) and, when the model has
/// expression directions, 10 expression coefficients; the last set uses all `all_betas` shape
/// and `all_expression` expression components of the model instead.
fn parameter_sets(rng: &mut StdRng, all_betas: usize, all_expression: usize) -> Vec<BodyParams> {
    let mut sets: Vec<_> = (0..NUM_SETS - 1)
        .map(|_| random_params(rng, 10, all_expression.min(10)))
        .collect();
    sets.push(random_params(rng, all_betas, all_expression));
    sets
}

#[test]
fn forward_pass_agrees_with_body_models_on_a_synthetic_smplx_file() {
    let Some(python) = common::peer_python() else {
        return;
    };
    let path = common::temp_path("peer-body-models-synthetic", "npz");
    let without_posedirs = common::temp_path("peer-body-models-synthetic-noposedirs", "npz");
    let mut rng = StdRng::seed_from_u64(0x5350_4c58);
    // The peer writes the file before it evaluates it: 300 shape and 100 expression components.
    let sets = parameter_sets(&mut rng, 300, 100);
    let request = json!({
        "make_synthetic": {
            "path": path,
            "V": SYNTHETIC_VERTICES,
            "seed": 11,
            "without_posedirs_path": without_posedirs,
        },
    });
    let peer = ask_peer(&python, request, &sets);
    let model = BodyModel::load(&path).expect("load the synthetic file");
    let plain = BodyModel::load(&without_posedirs).expect("load the file without posedirs");
    std::fs::remove_file(&path).ok();
    std::fs::remove_file(&without_posedirs).ok();
    assert_eq!(model.num_vertices(), SYNTHETIC_VERTICES);
    assert_eq!(model.num_shape_components(), 300);
    assert_eq!(model.num_expression_components(), 100);
    assert!(model.has_pose_correctives());
    assert!(!plain.has_pose_correctives());

    let (dv, dj) = compare("synthetic V=800", &model, &sets, &peer);
    control(
        "synthetic, hands swapped",
        &model,
        &sets,
        &peer,
        hands_swapped,
    );
    control(
        "synthetic, no pose correctives",
        &plain,
        &sets,
        &peer,
        BodyParams::clone,
    );
    eprintln!(
        "peer_body_models: synthetic file agrees with body-models over {NUM_SETS} sets: \
         max |dv| {dv:.3e} m, max |dJ| {dj:.3e} m"
    );
}

#[test]
fn forward_pass_agrees_with_body_models_on_the_open_body() {
    let Some(python) = common::peer_python() else {
        return;
    };
    let model = BodyModel::open_body().expect("open body");
    let mut rng = StdRng::seed_from_u64(0x4f50_454e);
    assert_eq!(model.num_expression_components(), 0);
    let sets = parameter_sets(&mut rng, model.num_shape_components(), 0);
    let asset = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/open_body.npz");
    let peer = ask_peer(&python, json!({ "model": asset, "pad": true }), &sets);
    let (dv, dj) = compare("open body", &model, &sets, &peer);
    control(
        "open body, hands swapped",
        &model,
        &sets,
        &peer,
        hands_swapped,
    );
    eprintln!(
        "peer_body_models: open body agrees with body-models over {NUM_SETS} sets: \
         max |dv| {dv:.3e} m, max |dJ| {dj:.3e} m"
    );
}
