//! The SMPL-X forward pass: shape, pose correctives, kinematic chain, linear blend skinning.

use nalgebra::{Matrix3, Vector3};
use rayon::prelude::*;

use super::{
    BodyError, BodyModel, DEFAULT_NUM_BETAS, LEFT_HAND_START, NUM_BODY_JOINTS, NUM_HAND_JOINTS,
    NUM_JOINTS, NUM_POSE_FEATURES, RIGHT_HAND_START,
};
use crate::geometry::So3;

/// Parameters of one body, SMPL-X conventions: axis-angle joint rotations relative to the
/// parent (`pose[0]` is `global_orient`, 1..22 the body pose, 22 jaw, 23/24 eyes, 25..40 the
/// left hand, 40..55 the right hand, flat-hand-mean: zero is the flat hand), betas,
/// expression, and the root translation `transl` added after posing.
#[derive(Debug, Clone, PartialEq)]
pub struct BodyParams {
    /// Shape coefficients (unitless); as many as the model's shape components used.
    pub betas: Vec<f64>,
    /// Expression coefficients (unitless); may be empty.
    pub expression: Vec<f64>,
    /// Axis-angle rotation of each joint relative to its parent, radians.
    pub pose: [Vector3<f64>; NUM_JOINTS],
    /// Root translation added after posing, metres.
    pub transl: Vector3<f64>,
}

impl Default for BodyParams {
    fn default() -> Self {
        Self::rest(DEFAULT_NUM_BETAS)
    }
}

impl BodyParams {
    /// The rest pose with `num_betas` zero betas.
    pub fn rest(num_betas: usize) -> Self {
        Self {
            betas: vec![0.0; num_betas],
            expression: Vec::new(),
            pose: [Vector3::zeros(); NUM_JOINTS],
            transl: Vector3::zeros(),
        }
    }

    /// `global_orient`, the pelvis rotation.
    pub fn global_orient(&self) -> Vector3<f64> {
        self.pose[0]
    }

    /// Sets the 21 body joints from a flat (21×3) axis-angle array.
    pub fn set_body_pose(&mut self, body_pose: &[f64]) -> Result<(), BodyError> {
        set_block(
            &mut self.pose[1..1 + NUM_BODY_JOINTS],
            body_pose,
            "body_pose",
        )
    }

    /// Sets both hands from a flat (30×3) axis-angle array, left hand first.
    pub fn set_hand_pose(&mut self, hand_pose: &[f64]) -> Result<(), BodyError> {
        if hand_pose.len() != 2 * NUM_HAND_JOINTS * 3 {
            return Err(BodyError::BadParams {
                model: String::new(),
                field: "hand_pose",
                got: hand_pose.len(),
                expected: format!(
                    "{} (30 joints × 3, left hand first)",
                    2 * NUM_HAND_JOINTS * 3
                ),
            });
        }
        let (left, right) = hand_pose.split_at(NUM_HAND_JOINTS * 3);
        set_block(
            &mut self.pose[LEFT_HAND_START..LEFT_HAND_START + NUM_HAND_JOINTS],
            left,
            "hand_pose",
        )?;
        set_block(
            &mut self.pose[RIGHT_HAND_START..RIGHT_HAND_START + NUM_HAND_JOINTS],
            right,
            "hand_pose",
        )
    }
}

fn set_block(dst: &mut [Vector3<f64>], src: &[f64], field: &'static str) -> Result<(), BodyError> {
    if src.len() != dst.len() * 3 {
        return Err(BodyError::BadParams {
            model: String::new(),
            field,
            got: src.len(),
            expected: format!("{} ({} joints × 3)", dst.len() * 3, dst.len()),
        });
    }
    for (d, s) in dst.iter_mut().zip(src.chunks_exact(3)) {
        *d = Vector3::new(s[0], s[1], s[2]);
    }
    Ok(())
}

/// Joints and, when asked, vertices of a posed body, in the body's world frame.
#[derive(Debug, Clone, PartialEq)]
pub struct BodyOutput {
    /// The 55 posed joints.
    pub joints: Vec<Vector3<f64>>,
    /// The posed mesh vertices; empty when not requested.
    pub vertices: Vec<Vector3<f64>>,
}

/// The posed kinematic chain: for each joint its local rotation, the right Jacobian of its
/// axis-angle, its world rotation W_j and its posed position t_j; and the rest joints.
#[derive(Debug, Clone)]
pub(crate) struct Chain {
    pub local: [Matrix3<f64>; NUM_JOINTS],
    pub right_jacobian: [Matrix3<f64>; NUM_JOINTS],
    pub world_rotation: [Matrix3<f64>; NUM_JOINTS],
    pub posed_joint: [Vector3<f64>; NUM_JOINTS],
    pub rest_joint: [Vector3<f64>; NUM_JOINTS],
}

impl Chain {
    /// The skinning transform of joint j applied to a rest-pose point: W_j (x − J_j) + t_j.
    #[inline]
    pub fn skin(&self, j: usize, x: &Vector3<f64>) -> Vector3<f64> {
        self.world_rotation[j] * (x - self.rest_joint[j]) + self.posed_joint[j]
    }
}

impl BodyModel {
    pub(crate) fn check_params(&self, params: &BodyParams) -> Result<(), BodyError> {
        let bad = |field, got, expected: String| BodyError::BadParams {
            model: self.name.clone(),
            field,
            got,
            expected,
        };
        if params.betas.len() > self.num_shape {
            return Err(bad(
                "betas",
                params.betas.len(),
                format!("at most {}", self.num_shape),
            ));
        }
        if params.expression.len() > self.num_expression {
            return Err(bad(
                "expression",
                params.expression.len(),
                format!("at most {}", self.num_expression),
            ));
        }
        let finite = params
            .betas
            .iter()
            .chain(&params.expression)
            .all(|x| x.is_finite())
            && params.pose.iter().all(|p| p.iter().all(|x| x.is_finite()))
            && params.transl.iter().all(|x| x.is_finite());
        if !finite {
            return Err(bad(
                "parameters",
                0,
                "finite values (found NaN or infinity)".into(),
            ));
        }
        Ok(())
    }

    /// Rest joints J(β, ψ) = J_template + JS [β; ψ]: the regressor applied to the shaped
    /// template, so expression ψ moves joints as in SMPL-X.
    pub(crate) fn rest_joints(&self, params: &BodyParams) -> [Vector3<f64>; NUM_JOINTS] {
        let stride = self.shapedirs_stride;
        let mut joints = self.joint_template;
        for (j, joint) in joints.iter_mut().enumerate() {
            for c in 0..3 {
                let row = &self.joint_shapedirs[(j * 3 + c) * stride..(j * 3 + c + 1) * stride];
                let mut acc = 0.0;
                for (b, r) in params.betas.iter().zip(row) {
                    acc += b * r;
                }
                for (e, r) in params.expression.iter().zip(&row[self.num_shape..]) {
                    acc += e * r;
                }
                joint[c] += acc;
            }
        }
        joints
    }

    pub(crate) fn chain(&self, params: &BodyParams) -> Chain {
        let rest_joint = self.rest_joints(params);
        let mut local = [Matrix3::identity(); NUM_JOINTS];
        let mut right_jacobian = [Matrix3::identity(); NUM_JOINTS];
        let mut world_rotation = [Matrix3::identity(); NUM_JOINTS];
        let mut posed_joint = [Vector3::zeros(); NUM_JOINTS];
        for j in 0..NUM_JOINTS {
            local[j] = *So3::exp(&params.pose[j]).matrix();
            right_jacobian[j] = So3::right_jacobian(&params.pose[j]);
            match self.parents[j] {
                None => {
                    world_rotation[j] = local[j];
                    posed_joint[j] = rest_joint[j] + params.transl;
                }
                Some(p) => {
                    world_rotation[j] = world_rotation[p] * local[j];
                    posed_joint[j] =
                        posed_joint[p] + world_rotation[p] * (rest_joint[j] - rest_joint[p]);
                }
            }
        }
        Chain {
            local,
            right_jacobian,
            world_rotation,
            posed_joint,
            rest_joint,
        }
    }

    /// SMPL-X's pose-corrective feature: vec(R_j − I), row-major, for joints 1..55.
    pub(crate) fn pose_feature(chain: &Chain) -> [f64; NUM_POSE_FEATURES] {
        let mut f = [0.0; NUM_POSE_FEATURES];
        for j in 1..NUM_JOINTS {
            let d = chain.local[j] - Matrix3::identity();
            for r in 0..3 {
                for c in 0..3 {
                    f[(j - 1) * 9 + r * 3 + c] = d[(r, c)];
                }
            }
        }
        f
    }

    /// The rest-pose position of vertex v after shape, expression and pose correctives.
    #[inline]
    pub(crate) fn shaped_vertex(
        &self,
        v: usize,
        params: &BodyParams,
        pose_feature: Option<&[f64; NUM_POSE_FEATURES]>,
    ) -> Vector3<f64> {
        let stride = self.shapedirs_stride;
        let mut x = self.v_template[v];
        for c in 0..3 {
            let row = &self.shapedirs[(v * 3 + c) * stride..(v * 3 + c + 1) * stride];
            let mut acc = 0.0;
            for (b, r) in params.betas.iter().zip(row) {
                acc += b * r;
            }
            for (e, r) in params.expression.iter().zip(&row[self.num_shape..]) {
                acc += e * r;
            }
            if let (Some(posedirs), Some(f)) = (&self.posedirs, pose_feature) {
                let prow =
                    &posedirs[(v * 3 + c) * NUM_POSE_FEATURES..(v * 3 + c + 1) * NUM_POSE_FEATURES];
                for (p, x) in prow.iter().zip(f.iter()) {
                    acc += p * x;
                }
            }
            x[c] += acc;
        }
        x
    }

    /// Linear blend skinning of one shaped rest-pose vertex.
    #[inline]
    pub(crate) fn skin_vertex(&self, v: usize, x: &Vector3<f64>, chain: &Chain) -> Vector3<f64> {
        self.weights[v]
            .iter()
            .fold(Vector3::zeros(), |acc, &(j, w)| acc + w * chain.skin(j, x))
    }

    /// The forward pass: the 55 posed joints, and the posed vertices when `with_vertices`.
    pub fn forward(
        &self,
        params: &BodyParams,
        with_vertices: bool,
    ) -> Result<BodyOutput, BodyError> {
        self.check_params(params)?;
        let chain = self.chain(params);
        let joints = chain.posed_joint.to_vec();
        let vertices = if with_vertices {
            let feature = self.posedirs.as_ref().map(|_| Self::pose_feature(&chain));
            (0..self.num_vertices())
                .map(|v| {
                    let x = self.shaped_vertex(v, params, feature.as_ref());
                    self.skin_vertex(v, &x, &chain)
                })
                .collect()
        } else {
            Vec::new()
        };
        Ok(BodyOutput { joints, vertices })
    }

    /// Standing height of a body with these betas: the vertical extent (y, SMPL-X's up axis)
    /// of its rest-pose mesh, metres; 0 for a model without vertices.
    pub fn standing_height(&self, betas: &[f64]) -> Result<f64, BodyError> {
        let params = BodyParams {
            betas: betas.to_vec(),
            ..BodyParams::rest(0)
        };
        let out = self.forward(&params, true)?;
        let (lo, hi) = out
            .vertices
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
                (lo.min(v.y), hi.max(v.y))
            });
        Ok(if hi >= lo { hi - lo } else { 0.0 })
    }

    /// The forward pass of several people at once, in parallel.
    pub fn forward_batch(
        &self,
        people: &[BodyParams],
        with_vertices: bool,
    ) -> Result<Vec<BodyOutput>, BodyError> {
        people
            .par_iter()
            .map(|p| self.forward(p, with_vertices))
            .collect()
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use rand::rngs::StdRng;
    use rand::{Rng, SeedableRng};

    pub(crate) fn random_params(rng: &mut StdRng, num_betas: usize) -> BodyParams {
        let mut p = BodyParams::rest(num_betas);
        for b in p.betas.iter_mut() {
            *b = rng.random_range(-2.0..2.0);
        }
        for j in 0..NUM_JOINTS {
            p.pose[j] = Vector3::new(
                rng.random_range(-0.6..0.6),
                rng.random_range(-0.6..0.6),
                rng.random_range(-0.6..0.6),
            );
        }
        p.transl = Vector3::new(
            rng.random_range(-3.0..3.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(2.0..6.0),
        );
        p
    }

    #[test]
    fn rest_pose_joints_are_the_regressed_template() {
        let model = BodyModel::synthetic(400, 12, true, 1);
        let out = model.forward(&BodyParams::rest(10), true).unwrap();
        for (a, b) in out.joints.iter().zip(&model.joint_template) {
            assert!((a - b).norm() < 1e-12);
        }
        for (a, b) in out.vertices.iter().zip(&model.v_template) {
            assert!((a - b).norm() < 1e-12);
        }
    }

    #[test]
    fn posed_joints_equal_the_regressor_applied_to_the_posed_mesh_in_rest_shape() {
        // With zero pose the chain is rigid translation; joints follow vertices exactly.
        let model = BodyModel::synthetic(300, 10, false, 2);
        let mut p = BodyParams::rest(10);
        p.transl = Vector3::new(0.5, -1.0, 3.0);
        p.betas[3] = 1.5;
        let out = model.forward(&p, true).unwrap();
        for (j, row) in model.j_regressor.iter().enumerate() {
            let regressed = row
                .iter()
                .fold(Vector3::zeros(), |a, &(v, w)| a + w * out.vertices[v]);
            assert!((regressed - out.joints[j]).norm() < 1e-12);
        }
    }

    #[test]
    fn global_orient_rotates_about_the_pelvis() {
        let model = BodyModel::synthetic(200, 10, false, 3);
        let mut p = BodyParams::rest(10);
        p.pose[0] = Vector3::new(0.0, 1.0, 0.0);
        let out = model.forward(&p, true).unwrap();
        let r = So3::exp(&p.pose[0]);
        let pelvis = model.joint_template[0];
        for (posed, rest) in out.vertices.iter().zip(&model.v_template) {
            assert!((posed - (r.act(&(rest - pelvis)) + pelvis)).norm() < 1e-12);
        }
    }

    #[test]
    fn bad_params_are_named_errors() {
        let model = BodyModel::synthetic(100, 10, false, 4);
        let err = model.forward(&BodyParams::rest(11), false).unwrap_err();
        assert!(err.to_string().contains("betas"), "{err}");
        let mut p = BodyParams::rest(10);
        p.transl.x = f64::NAN;
        assert!(model.forward(&p, false).is_err());
        assert!(p
            .set_body_pose(&[0.0; 62])
            .unwrap_err()
            .to_string()
            .contains("body_pose"));
        assert!(p.set_hand_pose(&[0.0; 45]).is_err());
        p.set_hand_pose(&[0.1; 90]).unwrap();
        assert_eq!(p.pose[RIGHT_HAND_START + 14], Vector3::new(0.1, 0.1, 0.1));
    }

    #[test]
    fn batch_equals_one_by_one() {
        let model = BodyModel::synthetic(300, 10, true, 5);
        let mut rng = StdRng::seed_from_u64(6);
        let people: Vec<_> = (0..4).map(|_| random_params(&mut rng, 10)).collect();
        let batch = model.forward_batch(&people, true).unwrap();
        for (p, b) in people.iter().zip(&batch) {
            assert_eq!(&model.forward(p, true).unwrap(), b);
        }
    }

    #[test]
    fn standing_height_of_the_open_body_is_human() {
        let model = BodyModel::open_body().unwrap();
        let h = model.standing_height(&[0.0; 10]).unwrap();
        assert!((1.4..2.1).contains(&h), "{h}");
        // Betas change it; a rest pose with no betas is the template's height.
        assert_ne!(model.standing_height(&[2.0; 10]).unwrap(), h);
        assert_eq!(model.standing_height(&[]).unwrap(), h);
    }
}
