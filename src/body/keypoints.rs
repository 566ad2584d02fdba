//! COCO-WholeBody-133 keypoints of a body (DESIGN §5.5 mapping) and the solver's fast path:
//! keypoints with analytic Jacobians, without skinning the whole mesh.

use nalgebra::{Matrix3, Vector3};
use rayon::prelude::*;

use super::forward::Chain;
use super::{BodyError, BodyModel, BodyParams, NUM_JOINTS, NUM_POSE_FEATURES};
use crate::geometry::hat;

/// Keypoints in the COCO-WholeBody layout.
pub const COCO_WHOLEBODY_COUNT: usize = 133;
/// The COCO-17 body keypoints are the first 17 of COCO-WholeBody.
pub const COCO17_COUNT: usize = 17;
/// Body (0–16) and feet (17–22).
pub const BODY_AND_FEET_COUNT: usize = 23;

/// Left/right pairs of COCO-WholeBody: the body's eyes, ears, shoulders, elbows, wrists, hips,
/// knees and ankles, the feet's big toes, small toes and heels, and the two hands point by
/// point. The face's 68 points are left out: a detector's left–right inversion happens on
/// views that show no face.
pub fn left_right_pairs() -> Vec<(usize, usize)> {
    let mut pairs: Vec<(usize, usize)> = (0..8).map(|i| (1 + 2 * i, 2 + 2 * i)).collect();
    pairs.extend([(17, 20), (18, 21), (19, 22)]);
    pairs.extend((0..21).map(|i| (91 + i, 112 + i)));
    pairs
}

/// Where a keypoint comes from on the body.
#[derive(Debug, Clone, PartialEq)]
pub enum KeypointSource {
    /// A skeleton joint.
    Joint(usize),
    /// A weighted combination of vertices (one vertex, or a landmark's barycentric triple).
    Vertices(Vec<(u32, f64)>),
    /// The model cannot place it (e.g. the face contour, or vertex joints on a mesh without
    /// known ids); it gets weight 0.
    Unavailable,
}

/// HSfM's per-keypoint weight k_j: 10 for body and feet (0–22), 1 for face and hands, 0 for
/// the two hand roots (91, 112), which duplicate the wrists.
pub fn coco_wholebody_keypoint_weight(index: usize) -> f64 {
    match index {
        0..=22 => 10.0,
        91 | 112 => 0.0,
        23..=132 => 1.0,
        _ => 0.0,
    }
}

/// SMPL-X "extended joint" indices 55.. of the vertex joints, in the order of
/// [`super::SMPLX_VERTEX_JOINT_IDS`].
const NOSE: usize = 0;
const RIGHT_EYE: usize = 1;
const LEFT_EYE: usize = 2;
const RIGHT_EAR: usize = 3;
const LEFT_EAR: usize = 4;
const FEET: usize = 5; // left big toe, small toe, heel, right big toe, small toe, heel
const LEFT_TIPS: usize = 11; // thumb, index, middle, ring, pinky
const RIGHT_TIPS: usize = 16;

/// The 133 keypoint sources: body 0–16 ← SMPL-X joints [55,57,56,59,58,16,17,18,19,20,21,1,2,
/// 4,5,7,8] (55+ are vertex joints), feet 17–22 ← vertex joints 60–65, face 23–39 (contour)
/// unavailable, face 40–90 ← the 51 static landmarks, hands 91–132 ← wrist, then per finger
/// (thumb, index, middle, ring, pinky) joints 1–3 and the fingertip vertex.
pub(crate) fn coco_wholebody_sources(
    vertex_joints: Option<&[u32]>,
    landmarks: Option<&[[(u32, f64); 3]]>,
) -> Vec<KeypointSource> {
    use KeypointSource::{Joint, Unavailable, Vertices};
    let vj = |k: usize| match vertex_joints {
        Some(ids) => Vertices(vec![(ids[k], 1.0)]),
        None => Unavailable,
    };
    let mut out = vec![
        vj(NOSE),
        vj(LEFT_EYE),
        vj(RIGHT_EYE),
        vj(LEFT_EAR),
        vj(RIGHT_EAR),
    ];
    out.extend([16, 17, 18, 19, 20, 21, 1, 2, 4, 5, 7, 8].map(Joint));
    out.extend((0..6).map(|k| vj(FEET + k)));
    out.extend((0..17).map(|_| Unavailable));
    for i in 0..51 {
        out.push(match landmarks {
            Some(l) if i < l.len() => Vertices(l[i].to_vec()),
            _ => Unavailable,
        });
    }
    // SMPL-X finger joints per hand start: index 0, middle 3, pinky 6, ring 9, thumb 12.
    // COCO order: thumb, index, middle, ring, pinky.
    for (wrist, hand_start, tips) in [(20, 25, LEFT_TIPS), (21, 40, RIGHT_TIPS)] {
        out.push(Joint(wrist));
        for (finger, smplx_offset) in [12, 0, 3, 9, 6].into_iter().enumerate() {
            for k in 0..3 {
                out.push(Joint(hand_start + smplx_offset + k));
            }
            out.push(vj(tips + finger));
        }
    }
    debug_assert_eq!(out.len(), COCO_WHOLEBODY_COUNT);
    out
}

/// Ancestors of joint j from j up to the root, j included.
fn ancestors_inclusive(parents: &[Option<usize>; NUM_JOINTS], j: usize) -> Vec<usize> {
    let mut out = vec![j];
    let mut k = j;
    while let Some(p) = parents[k] {
        out.push(p);
        k = p;
    }
    out
}

#[derive(Debug, Clone)]
struct RigVertex {
    vertex: usize,
    lambda: f64,
}

/// What the fast path needs of one keypoint, precomputed at load time.
#[derive(Debug, Clone)]
pub(crate) struct KeypointRig {
    /// Joints whose rotation moves the keypoint, ascending; the Jacobian has a block for each.
    influence: Vec<usize>,
    vertices: Vec<RigVertex>,
}

impl KeypointRig {
    pub(crate) fn new(model: &BodyModel, source: &KeypointSource) -> Self {
        let mut moves = [false; NUM_JOINTS];
        let mut vertices = Vec::new();
        match source {
            KeypointSource::Unavailable => {}
            KeypointSource::Joint(j) => {
                for a in ancestors_inclusive(&model.parents, *j).into_iter().skip(1) {
                    moves[a] = true;
                }
            }
            KeypointSource::Vertices(list) => {
                for &(v, lambda) in list {
                    let v = v as usize;
                    vertices.push(RigVertex { vertex: v, lambda });
                    for &(j, _) in &model.weights[v] {
                        for a in ancestors_inclusive(&model.parents, j) {
                            moves[a] = true;
                        }
                    }
                    if let Some(posedirs) = &model.posedirs {
                        let rows =
                            &posedirs[v * 3 * NUM_POSE_FEATURES..(v + 1) * 3 * NUM_POSE_FEATURES];
                        for (a, flag) in moves.iter_mut().enumerate().skip(1) {
                            let block = (0..3).flat_map(|c| {
                                &rows[c * NUM_POSE_FEATURES + (a - 1) * 9
                                    ..c * NUM_POSE_FEATURES + a * 9]
                            });
                            if block.into_iter().any(|x| *x != 0.0) {
                                *flag = true;
                            }
                        }
                    }
                }
            }
        }
        let influence = (0..NUM_JOINTS).filter(|&a| moves[a]).collect();
        Self {
            influence,
            vertices,
        }
    }
}

/// Keypoints of one body in the body's world frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Keypoints {
    /// The COCO-WholeBody indices evaluated, in order.
    pub indices: Vec<usize>,
    /// Their positions.
    pub positions: Vec<Vector3<f64>>,
    /// Whether the model can place each (unavailable ones sit at the origin, weight them 0).
    pub available: Vec<bool>,
}

/// Jacobians of the evaluated keypoints. ∂/∂transl is the identity for every available
/// keypoint and is not stored.
#[derive(Debug, Clone, PartialEq)]
pub struct KeypointJacobians {
    /// Number of betas differentiated (the length of `params.betas`).
    pub num_betas: usize,
    /// ∂p_k/∂β, row-major per keypoint: `d_betas[(k * 3 + c) * num_betas + b]`.
    pub d_betas: Vec<f64>,
    /// Keypoint k's blocks are `pose_joints[pose_offsets[k]..pose_offsets[k + 1]]`.
    pub pose_offsets: Vec<usize>,
    /// The joint of each block.
    pub pose_joints: Vec<usize>,
    /// ∂p_k/∂θ_joint (3×3) for the joint's axis-angle parameters (`pose[joint]`; joint 0 is
    /// `global_orient`).
    pub pose_blocks: Vec<Matrix3<f64>>,
}

impl KeypointJacobians {
    /// ∂p_k/∂β as a 3 × num_betas slice, row-major.
    pub fn d_betas_of(&self, k: usize) -> &[f64] {
        &self.d_betas[k * 3 * self.num_betas..(k + 1) * 3 * self.num_betas]
    }

    /// The (joint, ∂p_k/∂θ_joint) blocks of keypoint k.
    pub fn pose_blocks_of(&self, k: usize) -> impl Iterator<Item = (usize, &Matrix3<f64>)> {
        let range = self.pose_offsets[k]..self.pose_offsets[k + 1];
        self.pose_joints[range.clone()]
            .iter()
            .copied()
            .zip(&self.pose_blocks[range])
    }
}

/// The chain's shape derivatives: ∂t_j/∂β for every posed joint, (55, 3, nb).
fn posed_joint_shape_derivatives(model: &BodyModel, chain: &Chain, nb: usize) -> Vec<f64> {
    let stride = model.shapedirs_stride;
    let js = |j: usize, c: usize, b: usize| model.joint_shapedirs[(j * 3 + c) * stride + b];
    let mut dt = vec![0.0; NUM_JOINTS * 3 * nb];
    for j in 0..NUM_JOINTS {
        match model.parents[j] {
            None => {
                for c in 0..3 {
                    for b in 0..nb {
                        dt[(j * 3 + c) * nb + b] = js(j, c, b);
                    }
                }
            }
            Some(p) => {
                let w = &chain.world_rotation[p];
                for b in 0..nb {
                    let d = Vector3::new(
                        js(j, 0, b) - js(p, 0, b),
                        js(j, 1, b) - js(p, 1, b),
                        js(j, 2, b) - js(p, 2, b),
                    );
                    let wd = w * d;
                    for c in 0..3 {
                        dt[(j * 3 + c) * nb + b] = dt[(p * 3 + c) * nb + b] + wd[c];
                    }
                }
            }
        }
    }
    dt
}

impl BodyModel {
    /// Positions of the requested COCO-WholeBody keypoints (indices 0..133).
    pub fn keypoints(
        &self,
        params: &BodyParams,
        indices: &[usize],
    ) -> Result<Keypoints, BodyError> {
        self.check_params(params)?;
        self.check_indices(indices)?;
        let chain = self.chain(params);
        let feature = self.posedirs.as_ref().map(|_| Self::pose_feature(&chain));
        let mut positions = Vec::with_capacity(indices.len());
        let mut available = Vec::with_capacity(indices.len());
        for &k in indices {
            let (p, ok) = match &self.keypoint_sources[k] {
                KeypointSource::Unavailable => (Vector3::zeros(), false),
                KeypointSource::Joint(j) => (chain.posed_joint[*j], true),
                KeypointSource::Vertices(list) => (
                    list.iter().fold(Vector3::zeros(), |acc, &(v, lambda)| {
                        let x = self.shaped_vertex(v as usize, params, feature.as_ref());
                        acc + lambda * self.skin_vertex(v as usize, &x, &chain)
                    }),
                    true,
                ),
            };
            positions.push(p);
            available.push(ok);
        }
        Ok(Keypoints {
            indices: indices.to_vec(),
            positions,
            available,
        })
    }

    fn check_indices(&self, indices: &[usize]) -> Result<(), BodyError> {
        match indices.iter().find(|&&k| k >= COCO_WHOLEBODY_COUNT) {
            Some(&k) => Err(BodyError::BadParams {
                model: self.name.clone(),
                field: "keypoint index",
                got: k,
                expected: format!("indices below {COCO_WHOLEBODY_COUNT}"),
            }),
            None => Ok(()),
        }
    }

    /// The requested keypoints with their Jacobians with respect to betas, every joint's
    /// axis-angle (including `global_orient`, body, jaw, eyes and hands) and `transl`.
    pub fn keypoints_with_jacobians(
        &self,
        params: &BodyParams,
        indices: &[usize],
    ) -> Result<(Keypoints, KeypointJacobians), BodyError> {
        self.check_params(params)?;
        self.check_indices(indices)?;
        let nb = params.betas.len();
        let stride = self.shapedirs_stride;
        let chain = self.chain(params);
        let dt = posed_joint_shape_derivatives(self, &chain, nb);
        // M_a = W_a J_r(θ_a): a perturbation δ of θ_a turns the subtree by the world vector M_a δ.
        let m: [Matrix3<f64>; NUM_JOINTS] =
            std::array::from_fn(|a| chain.world_rotation[a] * chain.right_jacobian[a]);
        let needs_posedirs = self.posedirs.is_some()
            && indices
                .iter()
                .any(|&k| !self.keypoint_rigs[k].vertices.is_empty());
        let feature = needs_posedirs.then(|| Self::pose_feature(&chain));
        // ∂vec(R_a)/∂θ_a (9×3, row-major vec): column k is vec(R_a [J_r e_k]×).
        let d_feature: Vec<[[f64; 9]; 3]> = if needs_posedirs {
            (0..NUM_JOINTS)
                .map(|a| {
                    std::array::from_fn(|k| {
                        let d =
                            chain.local[a] * hat(&chain.right_jacobian[a].column(k).into_owned());
                        std::array::from_fn(|i| d[(i / 3, i % 3)])
                    })
                })
                .collect()
        } else {
            Vec::new()
        };

        let mut positions = Vec::with_capacity(indices.len());
        let mut available = Vec::with_capacity(indices.len());
        let mut d_betas = vec![0.0; indices.len() * 3 * nb];
        let mut pose_offsets = Vec::with_capacity(indices.len() + 1);
        let mut pose_joints = Vec::new();
        let mut pose_blocks = Vec::new();
        pose_offsets.push(0);
        let mut blocks = [Matrix3::zeros(); NUM_JOINTS];
        for (row, &k) in indices.iter().enumerate() {
            let rig = &self.keypoint_rigs[k];
            let db = &mut d_betas[row * 3 * nb..(row + 1) * 3 * nb];
            for &a in &rig.influence {
                blocks[a] = Matrix3::zeros();
            }
            let (position, ok) = match &self.keypoint_sources[k] {
                KeypointSource::Unavailable => (Vector3::zeros(), false),
                KeypointSource::Joint(j) => {
                    let t = chain.posed_joint[*j];
                    db.copy_from_slice(&dt[j * 3 * nb..(j + 1) * 3 * nb]);
                    for &a in &rig.influence {
                        blocks[a] = -hat(&(t - chain.posed_joint[a])) * m[a];
                    }
                    (t, true)
                }
                KeypointSource::Vertices(_) => {
                    let mut p = Vector3::zeros();
                    for rv in &rig.vertices {
                        let v = rv.vertex;
                        let x = self.shaped_vertex(v, params, feature.as_ref());
                        let mut acc = [Vector3::zeros(); NUM_JOINTS];
                        let mut wsum = [0.0; NUM_JOINTS];
                        let mut w_bar = Matrix3::zeros();
                        for &(j, w) in &self.weights[v] {
                            let q = chain.skin(j, &x);
                            p += rv.lambda * w * q;
                            w_bar += w * chain.world_rotation[j];
                            let mut a = Some(j);
                            while let Some(i) = a {
                                acc[i] += w * q;
                                wsum[i] += w;
                                a = self.parents[i];
                            }
                            // ∂/∂β: W_j (S_v − JS_j) + ∂t_j/∂β.
                            let wj = &chain.world_rotation[j];
                            for b in 0..nb {
                                let d = Vector3::new(
                                    self.shapedir(v, 0, b)
                                        - self.joint_shapedirs[(j * 3) * stride + b],
                                    self.shapedir(v, 1, b)
                                        - self.joint_shapedirs[(j * 3 + 1) * stride + b],
                                    self.shapedir(v, 2, b)
                                        - self.joint_shapedirs[(j * 3 + 2) * stride + b],
                                );
                                let wd = wj * d;
                                for c in 0..3 {
                                    db[c * nb + b] +=
                                        rv.lambda * w * (wd[c] + dt[(j * 3 + c) * nb + b]);
                                }
                            }
                        }
                        for &a in &rig.influence {
                            if wsum[a] != 0.0 {
                                blocks[a] -= rv.lambda
                                    * hat(&(acc[a] - wsum[a] * chain.posed_joint[a]))
                                    * m[a];
                            }
                        }
                        if let (Some(posedirs), true) = (&self.posedirs, needs_posedirs) {
                            let rows = &posedirs
                                [v * 3 * NUM_POSE_FEATURES..(v + 1) * 3 * NUM_POSE_FEATURES];
                            for &a in rig.influence.iter().filter(|&&a| a > 0) {
                                // P_v,a (3×9) · ∂vec(R_a)/∂θ_a (9×3), then through the blended rotation.
                                let mut pd = Matrix3::zeros();
                                for c in 0..3 {
                                    let prow = &rows[c * NUM_POSE_FEATURES + (a - 1) * 9
                                        ..c * NUM_POSE_FEATURES + a * 9];
                                    for kk in 0..3 {
                                        let col = &d_feature[a][kk];
                                        pd[(c, kk)] =
                                            prow.iter().zip(col).map(|(x, y)| x * y).sum();
                                    }
                                }
                                blocks[a] += rv.lambda * w_bar * pd;
                            }
                        }
                    }
                    (p, true)
                }
            };
            positions.push(position);
            available.push(ok);
            for &a in &rig.influence {
                pose_joints.push(a);
                pose_blocks.push(blocks[a]);
            }
            pose_offsets.push(pose_joints.len());
        }
        Ok((
            Keypoints {
                indices: indices.to_vec(),
                positions,
                available,
            },
            KeypointJacobians {
                num_betas: nb,
                d_betas,
                pose_offsets,
                pose_joints,
                pose_blocks,
            },
        ))
    }

    /// [`Self::keypoints_with_jacobians`] for several people, in parallel.
    pub fn keypoints_with_jacobians_batch(
        &self,
        people: &[BodyParams],
        indices: &[usize],
    ) -> Result<Vec<(Keypoints, KeypointJacobians)>, BodyError> {
        people
            .par_iter()
            .map(|p| self.keypoints_with_jacobians(p, indices))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::super::forward::tests::random_params;
    use super::*;
    use rand::rngs::StdRng;
    use rand::SeedableRng;

    fn all() -> Vec<usize> {
        (0..COCO_WHOLEBODY_COUNT).collect()
    }

    #[test]
    fn mapping_matches_the_design() {
        let sources = coco_wholebody_sources(Some(&super::super::SMPLX_VERTEX_JOINT_IDS), None);
        assert_eq!(sources.len(), 133);
        // Body: nose ← vertex 9120, left eye ← 9448 (SMPL-X joint 57), left shoulder ← joint 16.
        assert_eq!(sources[0], KeypointSource::Vertices(vec![(9120, 1.0)]));
        assert_eq!(sources[1], KeypointSource::Vertices(vec![(9448, 1.0)]));
        assert_eq!(sources[2], KeypointSource::Vertices(vec![(9929, 1.0)]));
        assert_eq!(sources[3], KeypointSource::Vertices(vec![(6, 1.0)]));
        assert_eq!(sources[5], KeypointSource::Joint(16));
        assert_eq!(sources[16], KeypointSource::Joint(8));
        // Feet 17–22 ← 5770, 5780, 8846, 8463, 8474, 8635.
        assert_eq!(sources[17], KeypointSource::Vertices(vec![(5770, 1.0)]));
        assert_eq!(sources[22], KeypointSource::Vertices(vec![(8635, 1.0)]));
        // Face contour and, without landmarks, the whole face: unavailable.
        assert!(sources[23..91]
            .iter()
            .all(|s| *s == KeypointSource::Unavailable));
        // Left hand: wrist, thumb1..3 = 37..39, thumb tip 5361, index1 = 25, pinky tip 5286.
        assert_eq!(sources[91], KeypointSource::Joint(20));
        assert_eq!(sources[92], KeypointSource::Joint(37));
        assert_eq!(sources[95], KeypointSource::Vertices(vec![(5361, 1.0)]));
        assert_eq!(sources[96], KeypointSource::Joint(25));
        assert_eq!(sources[104], KeypointSource::Joint(34)); // ring1
        assert_eq!(sources[108], KeypointSource::Joint(31)); // pinky1
        assert_eq!(sources[111], KeypointSource::Vertices(vec![(5286, 1.0)]));
        // Right hand: wrist 21, thumb1 = 52, index tip 7669.
        assert_eq!(sources[112], KeypointSource::Joint(21));
        assert_eq!(sources[113], KeypointSource::Joint(52));
        assert_eq!(sources[120], KeypointSource::Vertices(vec![(7669, 1.0)]));
        assert_eq!(sources[132], KeypointSource::Vertices(vec![(8022, 1.0)]));
        assert_eq!(coco_wholebody_keypoint_weight(22), 10.0);
        assert_eq!(coco_wholebody_keypoint_weight(91), 0.0);
        assert_eq!(coco_wholebody_keypoint_weight(112), 0.0);
        assert_eq!(coco_wholebody_keypoint_weight(50), 1.0);
    }

    #[test]
    fn fast_path_equals_the_full_forward_pass() {
        for with_posedirs in [false, true] {
            let model = BodyModel::synthetic(500, 16, with_posedirs, 7);
            let mut rng = StdRng::seed_from_u64(8);
            let params = random_params(&mut rng, 10);
            let full = model.forward(&params, true).unwrap();
            let (kp, _) = model.keypoints_with_jacobians(&params, &all()).unwrap();
            let plain = model.keypoints(&params, &all()).unwrap();
            for (a, b) in kp.positions.iter().zip(&plain.positions) {
                assert!((a - b).norm() < 1e-12);
            }
            for (k, source) in model.keypoint_sources().iter().enumerate() {
                let expected = match source {
                    KeypointSource::Joint(j) => full.joints[*j],
                    KeypointSource::Vertices(list) => {
                        list.iter().fold(Vector3::zeros(), |a, &(v, l)| {
                            a + l * full.vertices[v as usize]
                        })
                    }
                    KeypointSource::Unavailable => {
                        assert!(!kp.available[k]);
                        continue;
                    }
                };
                assert!((kp.positions[k] - expected).norm() < 1e-12, "keypoint {k}");
            }
        }
    }

    /// Every Jacobian block against central differences, with and without pose correctives.
    #[test]
    fn jacobians_match_central_differences() {
        for (with_posedirs, seed) in [(false, 9), (true, 10)] {
            let model = BodyModel::synthetic(400, 12, with_posedirs, seed);
            let mut rng = StdRng::seed_from_u64(seed + 100);
            let params = random_params(&mut rng, 10);
            let indices = all();
            let (kp, jac) = model.keypoints_with_jacobians(&params, &indices).unwrap();
            let eval = |p: &BodyParams| model.keypoints(p, &indices).unwrap().positions;
            // Positions are metres from the origin; h = 1e-5 balances truncation (h²) against
            // round-off (1e-16 · 5 m / h), both well below 1e-6 of a 1 cm/rad Jacobian entry.
            let h = 1e-5;
            let mut worst: f64 = 0.0;
            let mut check = |analytic: &dyn Fn(usize) -> Vector3<f64>,
                             plus: Vec<Vector3<f64>>,
                             minus: Vec<Vector3<f64>>,
                             what: &str| {
                for k in 0..indices.len() {
                    if !kp.available[k] {
                        continue;
                    }
                    let fd = (plus[k] - minus[k]) / (2.0 * h);
                    let an = analytic(k);
                    let err = (fd - an).norm() / an.norm().max(fd.norm()).max(1e-2);
                    worst = worst.max(err);
                    assert!(
                        err < 1e-6,
                        "{what}, keypoint {k}: analytic {an:?} vs fd {fd:?}"
                    );
                }
            };
            for b in 0..10 {
                let (mut p, mut m) = (params.clone(), params.clone());
                p.betas[b] += h;
                m.betas[b] -= h;
                let d = |k: usize| {
                    let s = jac.d_betas_of(k);
                    Vector3::new(s[b], s[jac.num_betas + b], s[2 * jac.num_betas + b])
                };
                check(&d, eval(&p), eval(&m), &format!("beta {b}"));
            }
            for joint in 0..NUM_JOINTS {
                for c in 0..3 {
                    let (mut p, mut m) = (params.clone(), params.clone());
                    p.pose[joint][c] += h;
                    m.pose[joint][c] -= h;
                    let d = |k: usize| {
                        jac.pose_blocks_of(k)
                            .find(|(j, _)| *j == joint)
                            .map_or(Vector3::zeros(), |(_, block)| block.column(c).into_owned())
                    };
                    check(&d, eval(&p), eval(&m), &format!("joint {joint} axis {c}"));
                }
            }
            for c in 0..3 {
                let (mut p, mut m) = (params.clone(), params.clone());
                p.transl[c] += h;
                m.transl[c] -= h;
                let d = |_k: usize| {
                    let mut e = Vector3::zeros();
                    e[c] = 1.0;
                    e
                };
                check(&d, eval(&p), eval(&m), "transl");
            }
            eprintln!("worst relative Jacobian error (posedirs: {with_posedirs}): {worst:.2e}");
            assert!(worst > 0.0);
        }
    }

    #[test]
    fn small_rotations_also_match_finite_differences() {
        // Near the rest pose the axis-angle Jacobians pass through the small-angle series.
        let model = BodyModel::synthetic(300, 10, true, 11);
        let mut params = BodyParams::rest(10);
        params.pose[4] = Vector3::new(1e-9, -2e-9, 0.0);
        let indices: Vec<usize> = (0..23).collect();
        let (_, jac) = model.keypoints_with_jacobians(&params, &indices).unwrap();
        let h = 1e-6;
        for c in 0..3 {
            let (mut p, mut m) = (params.clone(), params.clone());
            p.pose[4][c] += h;
            m.pose[4][c] -= h;
            let kp_p = model.keypoints(&p, &indices).unwrap().positions;
            let kp_m = model.keypoints(&m, &indices).unwrap().positions;
            // Left knee (4) moves the left ankle, keypoint 15.
            let fd = (kp_p[15] - kp_m[15]) / (2.0 * h);
            let an = jac
                .pose_blocks_of(15)
                .find(|(j, _)| *j == 4)
                .unwrap()
                .1
                .column(c)
                .into_owned();
            assert!((fd - an).norm() / an.norm() < 1e-6);
        }
    }

    #[test]
    fn batch_equals_one_by_one_and_bad_indices_are_errors() {
        let model = BodyModel::synthetic(300, 10, false, 12);
        let mut rng = StdRng::seed_from_u64(13);
        let people: Vec<_> = (0..4).map(|_| random_params(&mut rng, 10)).collect();
        let batch = model
            .keypoints_with_jacobians_batch(&people, &all())
            .unwrap();
        for (p, b) in people.iter().zip(&batch) {
            assert_eq!(&model.keypoints_with_jacobians(p, &all()).unwrap(), b);
        }
        assert!(model.keypoints(&people[0], &[133]).is_err());
    }
}
