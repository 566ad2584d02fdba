//! The body model's data: template, shape and pose blend shapes, joint regressor, skinning
//! weights, kinematic tree, and the precomputed quantities of the fast keypoint path.

use std::path::Path;

use nalgebra::Vector3;

use super::keypoints::{coco_wholebody_sources, KeypointRig, KeypointSource};
use super::npz::{Array, Npz};
use super::{
    BodyError, MAX_SHAPE_COMPONENTS, NUM_JOINTS, NUM_POSE_FEATURES, SMPLX_NUM_VERTICES,
    SMPLX_VERTEX_JOINT_IDS, VERTEX_JOINT_IDS_KEY,
};

/// The open body's file name, as shown in messages and outputs.
pub const OPEN_BODY_NAME: &str = "open_body.npz";
static OPEN_BODY_NPZ: &[u8] = include_bytes!("../../assets/open_body.npz");

/// The arrays of a body model in the SMPL-X layout, C order, before validation.
#[derive(Debug, Clone, Default)]
pub struct BodyModelParts {
    /// A name for messages and outputs (e.g. the file stem).
    pub name: String,
    /// `v_template` (V, 3).
    pub v_template: Vec<[f64; 3]>,
    /// `f` (F, 3) vertex indices.
    pub faces: Vec<[u32; 3]>,
    /// `shapedirs` (V, 3, N) flattened; N = shape components plus expression components (after
    /// the first 300).
    pub shapedirs: Vec<f64>,
    /// N, the last dimension of `shapedirs`.
    pub num_shapedirs: usize,
    /// `posedirs` (V, 3, 486) flattened; `None` for a model without pose correctives.
    pub posedirs: Option<Vec<f64>>,
    /// `J_regressor` (55, V) flattened.
    pub j_regressor: Vec<f64>,
    /// `weights` (V, 55) flattened.
    pub weights: Vec<f64>,
    /// Row 0 of `kintree_table`: each joint's parent, the root's being -1 (or any value ≥ 55,
    /// as uint32 files store 2³² − 1).
    pub parents: Vec<i64>,
    /// The 21 vertex joints (face, feet, fingertips); `None` → SMPL-X's own when V = 10475,
    /// otherwise unavailable.
    pub vertex_joint_ids: Option<Vec<u32>>,
    /// Face landmarks: `lmk_faces_idx` (51) and `lmk_bary_coords` (51, 3).
    pub landmarks: Option<(Vec<u32>, Vec<[f64; 3]>)>,
}

/// A loaded, validated body model.
#[derive(Debug, Clone)]
pub struct BodyModel {
    pub(crate) name: String,
    pub(crate) v_template: Vec<Vector3<f64>>,
    pub(crate) faces: Vec<[u32; 3]>,
    /// (V, 3, stride) with stride = num_shape + num_expression.
    pub(crate) shapedirs: Vec<f64>,
    pub(crate) shapedirs_stride: usize,
    pub(crate) num_shape: usize,
    pub(crate) num_expression: usize,
    pub(crate) posedirs: Option<Vec<f64>>,
    /// Sparse rows of the joint regressor.
    pub(crate) j_regressor: Vec<Vec<(usize, f64)>>,
    /// Sparse skinning weights per vertex.
    pub(crate) weights: Vec<Vec<(usize, f64)>>,
    pub(crate) parents: [Option<usize>; NUM_JOINTS],
    /// Rest joints of the template, and their shape directions (55, 3, stride).
    pub(crate) joint_template: [Vector3<f64>; NUM_JOINTS],
    pub(crate) joint_shapedirs: Vec<f64>,
    pub(crate) keypoint_sources: Vec<KeypointSource>,
    pub(crate) keypoint_rigs: Vec<KeypointRig>,
}

fn need<T>(path: &Path, key: &str, value: Option<Array<T>>) -> Result<Array<T>, BodyError> {
    value.ok_or_else(|| BodyError::MissingKey {
        path: path.to_path_buf(),
        key: key.to_string(),
    })
}

fn shape_error(path: &Path, key: &str, got: &[usize], expected: &str) -> BodyError {
    BodyError::BadArray {
        path: path.to_path_buf(),
        key: key.to_string(),
        message: format!("has shape {got:?}, expected {expected}"),
    }
}

fn triples_f64(a: &Array<f64>) -> Vec<[f64; 3]> {
    a.data.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect()
}

fn to_indices(path: &Path, key: &str, a: &Array<i64>, bound: usize) -> Result<Vec<u32>, BodyError> {
    a.data
        .iter()
        .map(|&v| {
            if v < 0 || v as usize >= bound {
                Err(BodyError::BadArray {
                    path: path.to_path_buf(),
                    key: key.to_string(),
                    message: format!("holds index {v}, outside 0..{bound}"),
                })
            } else {
                Ok(v as u32)
            }
        })
        .collect()
}

impl BodyModel {
    /// Loads a body model from an `.npz` file in the SMPL-X layout (float32 or float64;
    /// `kintree_table` int64 or uint32; `posedirs`, landmarks and vertex joints optional).
    pub fn load(path: &Path) -> Result<Self, BodyError> {
        Self::read(path, Npz::open(path)?)
    }

    /// The open body model shipped with hsfm (`assets/open_body.npz`, derived from Anny; see
    /// `assets/OPEN_BODY_LICENSE.md`), built into the binary.
    pub fn open_body() -> Result<Self, BodyError> {
        let label = Path::new(OPEN_BODY_NAME);
        Self::read(label, Npz::new(label, std::io::Cursor::new(OPEN_BODY_NPZ))?)
    }

    fn read<R: std::io::Read + std::io::Seek>(
        path: &Path,
        mut npz: Npz<R>,
    ) -> Result<Self, BodyError> {
        let v_template = need(path, "v_template", npz.f64("v_template")?)?;
        if v_template.shape.len() != 2 || v_template.shape[1] != 3 || v_template.shape[0] == 0 {
            return Err(shape_error(path, "v_template", &v_template.shape, "(V, 3)"));
        }
        let v = v_template.shape[0];
        let f = need(path, "f", npz.i64("f")?)?;
        if f.shape.len() != 2 || f.shape[1] != 3 {
            return Err(shape_error(path, "f", &f.shape, "(F, 3)"));
        }
        let faces_flat = to_indices(path, "f", &f, v)?;
        let shapedirs = need(path, "shapedirs", npz.f64("shapedirs")?)?;
        if shapedirs.shape.len() != 3 || shapedirs.shape[0] != v || shapedirs.shape[1] != 3 {
            return Err(shape_error(
                path,
                "shapedirs",
                &shapedirs.shape,
                &format!("({v}, 3, N)"),
            ));
        }
        let posedirs = match npz.f64("posedirs")? {
            None => None,
            Some(p) if p.shape == [v, 3, NUM_POSE_FEATURES] => Some(p.data),
            // Some SMPL-family files store posedirs as (486, V·3).
            Some(p) if p.shape == [NUM_POSE_FEATURES, v * 3] => {
                let mut out = vec![0.0; v * 3 * NUM_POSE_FEATURES];
                for feat in 0..NUM_POSE_FEATURES {
                    for vc in 0..v * 3 {
                        out[vc * NUM_POSE_FEATURES + feat] = p.data[feat * v * 3 + vc];
                    }
                }
                Some(out)
            }
            Some(p) => {
                return Err(shape_error(
                    path,
                    "posedirs",
                    &p.shape,
                    &format!("({v}, 3, {NUM_POSE_FEATURES})"),
                ))
            }
        };
        let j_regressor = need(path, "J_regressor", npz.f64("J_regressor")?)?;
        if j_regressor.shape != [NUM_JOINTS, v] {
            return Err(shape_error(
                path,
                "J_regressor",
                &j_regressor.shape,
                &format!("({NUM_JOINTS}, {v})"),
            ));
        }
        let weights = need(path, "weights", npz.f64("weights")?)?;
        if weights.shape != [v, NUM_JOINTS] {
            return Err(shape_error(
                path,
                "weights",
                &weights.shape,
                &format!("({v}, {NUM_JOINTS})"),
            ));
        }
        let kintree = need(path, "kintree_table", npz.i64("kintree_table")?)?;
        if kintree.shape != [2, NUM_JOINTS] {
            return Err(shape_error(
                path,
                "kintree_table",
                &kintree.shape,
                &format!("(2, {NUM_JOINTS})"),
            ));
        }
        let vertex_joint_ids = match npz.i64(VERTEX_JOINT_IDS_KEY)? {
            None => None,
            Some(a) if a.data.len() == SMPLX_VERTEX_JOINT_IDS.len() => {
                Some(to_indices(path, VERTEX_JOINT_IDS_KEY, &a, v)?)
            }
            Some(a) => return Err(shape_error(path, VERTEX_JOINT_IDS_KEY, &a.shape, "(21,)")),
        };
        let landmarks = match (npz.i64("lmk_faces_idx")?, npz.f64("lmk_bary_coords")?) {
            (Some(idx), Some(bary)) => {
                let n = idx.data.len();
                if bary.shape != [n, 3] {
                    return Err(shape_error(
                        path,
                        "lmk_bary_coords",
                        &bary.shape,
                        &format!("({n}, 3)"),
                    ));
                }
                Some((
                    to_indices(path, "lmk_faces_idx", &idx, faces_flat.len() / 3)?,
                    triples_f64(&bary),
                ))
            }
            _ => None,
        };
        let name = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "body".into());
        let parts = BodyModelParts {
            name,
            v_template: triples_f64(&v_template),
            faces: faces_flat
                .chunks_exact(3)
                .map(|c| [c[0], c[1], c[2]])
                .collect(),
            num_shapedirs: shapedirs.shape[2],
            shapedirs: shapedirs.data,
            posedirs,
            j_regressor: j_regressor.data,
            weights: weights.data,
            parents: kintree.data[..NUM_JOINTS].to_vec(),
            vertex_joint_ids,
            landmarks,
        };
        Self::from_parts(parts).map_err(|e| match e {
            BodyError::BadArray { key, message, .. } => BodyError::BadArray {
                path: path.to_path_buf(),
                key,
                message,
            },
            other => other,
        })
    }

    /// Builds a model from arrays in memory, validating every shape and index.
    pub fn from_parts(parts: BodyModelParts) -> Result<Self, BodyError> {
        let bad = |key: &str, message: String| BodyError::BadArray {
            path: parts.name.clone().into(),
            key: key.into(),
            message,
        };
        let v = parts.v_template.len();
        if v == 0 {
            return Err(bad("v_template", "is empty".into()));
        }
        let stride = parts.num_shapedirs;
        if parts.shapedirs.len() != v * 3 * stride {
            return Err(bad(
                "shapedirs",
                format!(
                    "has {} values, expected {v}×3×{stride}",
                    parts.shapedirs.len()
                ),
            ));
        }
        if let Some(p) = &parts.posedirs {
            if p.len() != v * 3 * NUM_POSE_FEATURES {
                return Err(bad(
                    "posedirs",
                    format!("has {} values, expected {v}×3×{NUM_POSE_FEATURES}", p.len()),
                ));
            }
        }
        if parts.j_regressor.len() != NUM_JOINTS * v {
            return Err(bad(
                "J_regressor",
                format!(
                    "has {} values, expected {NUM_JOINTS}×{v}",
                    parts.j_regressor.len()
                ),
            ));
        }
        if parts.weights.len() != v * NUM_JOINTS {
            return Err(bad(
                "weights",
                format!(
                    "has {} values, expected {v}×{NUM_JOINTS}",
                    parts.weights.len()
                ),
            ));
        }
        for (key, values) in [
            (
                "v_template",
                parts
                    .v_template
                    .iter()
                    .flatten()
                    .copied()
                    .collect::<Vec<_>>(),
            ),
            ("shapedirs", parts.shapedirs.clone()),
            ("J_regressor", parts.j_regressor.clone()),
            ("weights", parts.weights.clone()),
        ] {
            if let Some(i) = values.iter().position(|x| !x.is_finite()) {
                return Err(bad(
                    key,
                    format!("holds a non-finite value at flat index {i}"),
                ));
            }
        }
        if let Some(face) = parts
            .faces
            .iter()
            .find(|f| f.iter().any(|&i| i as usize >= v))
        {
            return Err(bad(
                "f",
                format!("face {face:?} indexes past the {v} vertices"),
            ));
        }
        if parts.parents.len() != NUM_JOINTS {
            return Err(bad(
                "kintree_table",
                format!("has {} parents, expected {NUM_JOINTS}", parts.parents.len()),
            ));
        }
        let mut parents = [None; NUM_JOINTS];
        for (j, &p) in parts.parents.iter().enumerate() {
            let is_root = p < 0 || p as usize >= NUM_JOINTS;
            match (j, is_root) {
                (0, true) => {}
                (0, false) => {
                    return Err(bad(
                        "kintree_table",
                        format!("joint 0 has parent {p}; the root must have none"),
                    ))
                }
                (_, true) => {
                    return Err(bad(
                        "kintree_table",
                        format!("joint {j} has no parent ({p}); only joint 0 may be the root"),
                    ))
                }
                (_, false) if p as usize >= j => {
                    return Err(bad(
                        "kintree_table",
                        format!("joint {j} has parent {p}; parents must precede their children"),
                    ))
                }
                _ => parents[j] = Some(p as usize),
            }
        }
        let num_shape = stride.min(MAX_SHAPE_COMPONENTS);
        let num_expression = stride - num_shape;

        let sparse_rows = |dense: &[f64], cols: usize| -> Vec<Vec<(usize, f64)>> {
            dense
                .chunks_exact(cols)
                .map(|row| {
                    row.iter()
                        .enumerate()
                        .filter(|(_, w)| **w != 0.0)
                        .map(|(i, w)| (i, *w))
                        .collect()
                })
                .collect()
        };
        let j_regressor = sparse_rows(&parts.j_regressor, v);
        let weights = sparse_rows(&parts.weights, NUM_JOINTS);
        if let Some(vertex) = weights.iter().position(|w| w.is_empty()) {
            return Err(bad(
                "weights",
                format!("vertex {vertex} has no skinning weight"),
            ));
        }

        let v_template: Vec<Vector3<f64>> =
            parts.v_template.iter().map(|p| Vector3::from(*p)).collect();
        let mut joint_template = [Vector3::zeros(); NUM_JOINTS];
        let mut joint_shapedirs = vec![0.0; NUM_JOINTS * 3 * stride];
        for (j, row) in j_regressor.iter().enumerate() {
            for &(vi, w) in row {
                joint_template[j] += w * v_template[vi];
                let src = &parts.shapedirs[vi * 3 * stride..(vi + 1) * 3 * stride];
                let dst = &mut joint_shapedirs[j * 3 * stride..(j + 1) * 3 * stride];
                for (d, s) in dst.iter_mut().zip(src) {
                    *d += w * s;
                }
            }
        }

        let vertex_joint_ids = match parts.vertex_joint_ids {
            Some(ids) => {
                if ids.len() != SMPLX_VERTEX_JOINT_IDS.len() || ids.iter().any(|&i| i as usize >= v)
                {
                    return Err(bad(
                        super::VERTEX_JOINT_IDS_KEY,
                        format!("must hold 21 vertex ids below {v}"),
                    ));
                }
                Some(ids)
            }
            None if v == SMPLX_NUM_VERTICES => Some(SMPLX_VERTEX_JOINT_IDS.to_vec()),
            None => None,
        };
        let landmarks = match parts.landmarks {
            Some((faces_idx, bary)) => {
                if faces_idx.len() != bary.len()
                    || faces_idx.iter().any(|&f| f as usize >= parts.faces.len())
                {
                    return Err(bad(
                        "lmk_faces_idx",
                        "must index faces and match lmk_bary_coords".into(),
                    ));
                }
                Some(
                    faces_idx
                        .iter()
                        .zip(&bary)
                        .map(|(&fi, b)| {
                            let face = parts.faces[fi as usize];
                            [(face[0], b[0]), (face[1], b[1]), (face[2], b[2])]
                        })
                        .collect::<Vec<_>>(),
                )
            }
            None => None,
        };
        let keypoint_sources =
            coco_wholebody_sources(vertex_joint_ids.as_deref(), landmarks.as_deref());

        let mut model = BodyModel {
            name: parts.name,
            v_template,
            faces: parts.faces,
            shapedirs: parts.shapedirs,
            shapedirs_stride: stride,
            num_shape,
            num_expression,
            posedirs: parts.posedirs,
            j_regressor,
            weights,
            parents,
            joint_template,
            joint_shapedirs,
            keypoint_sources,
            keypoint_rigs: Vec::new(),
        };
        model.keypoint_rigs = model
            .keypoint_sources
            .iter()
            .map(|s| KeypointRig::new(&model, s))
            .collect();
        Ok(model)
    }

    /// The model's name (the file stem when loaded from a file).
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Vertex count V.
    pub fn num_vertices(&self) -> usize {
        self.v_template.len()
    }

    /// Triangles.
    pub fn faces(&self) -> &[[u32; 3]] {
        &self.faces
    }

    /// Number of shape components (betas) the file provides.
    pub fn num_shape_components(&self) -> usize {
        self.num_shape
    }

    /// Number of expression components the file provides.
    pub fn num_expression_components(&self) -> usize {
        self.num_expression
    }

    /// Whether the model has pose correctives.
    pub fn has_pose_correctives(&self) -> bool {
        self.posedirs.is_some()
    }

    /// Each joint's parent; `None` for the pelvis.
    pub fn parents(&self) -> &[Option<usize>; NUM_JOINTS] {
        &self.parents
    }

    /// Applies the joint regressor to a mesh (e.g. posed vertices): one point per joint.
    pub fn regress_joints(
        &self,
        vertices: &[Vector3<f64>],
    ) -> Result<Vec<Vector3<f64>>, BodyError> {
        if vertices.len() != self.num_vertices() {
            return Err(BodyError::BadParams {
                model: self.name.clone(),
                field: "vertices",
                got: vertices.len(),
                expected: format!("{} (the model's vertex count)", self.num_vertices()),
            });
        }
        Ok(self
            .j_regressor
            .iter()
            .map(|row| {
                row.iter()
                    .fold(Vector3::zeros(), |acc, &(v, w)| acc + w * vertices[v])
            })
            .collect())
    }

    /// Where each of the 133 COCO-WholeBody keypoints comes from.
    pub fn keypoint_sources(&self) -> &[KeypointSource] {
        &self.keypoint_sources
    }

    /// Index into `shapedirs` of vertex `v`, coordinate `c`, component `n`.
    #[inline]
    pub(crate) fn shapedir(&self, v: usize, c: usize, n: usize) -> f64 {
        self.shapedirs[(v * 3 + c) * self.shapedirs_stride + n]
    }

    /// A random model with SMPL-X's structure (55 joints, its parents), for tests and
    /// benchmarks of files of a given size: `num_vertices` vertices scattered around a
    /// skeleton, up to 4 skinning weights per vertex, a sparse regressor, `num_shapedirs`
    /// shape directions, and pose correctives when asked. Its values are random, not a body.
    pub fn synthetic(
        num_vertices: usize,
        num_shapedirs: usize,
        with_posedirs: bool,
        seed: u64,
    ) -> Self {
        use rand::rngs::StdRng;
        use rand::{Rng, SeedableRng};
        let mut rng = StdRng::seed_from_u64(seed);
        let parents: Vec<i64> = super::SMPLX_PARENTS.iter().map(|&p| p as i64).collect();
        // A skeleton: each joint offset from its parent.
        let mut joints = [Vector3::<f64>::zeros(); NUM_JOINTS];
        for j in 1..NUM_JOINTS {
            let p = parents[j] as usize;
            let offset = Vector3::new(
                rng.random_range(-0.2..0.2),
                rng.random_range(-0.2..0.2),
                rng.random_range(-0.05..0.05),
            );
            joints[j] = joints[p] + offset;
        }
        let v = num_vertices.max(NUM_JOINTS);
        let mut v_template = Vec::with_capacity(v);
        let mut weights = vec![0.0; v * NUM_JOINTS];
        let mut j_regressor = vec![0.0; NUM_JOINTS * v];
        for i in 0..v {
            // The first 55 vertices sit near their joints so that each joint has a regressor.
            let home = if i < NUM_JOINTS {
                i
            } else {
                rng.random_range(0..NUM_JOINTS)
            };
            let jitter = Vector3::new(
                rng.random_range(-0.05..0.05),
                rng.random_range(-0.05..0.05),
                rng.random_range(-0.05..0.05),
            );
            v_template.push((joints[home] + jitter).into());
            let mut influences = vec![home];
            if let Some(p) = super::SMPLX_PARENTS.get(home).copied().filter(|&p| p >= 0) {
                influences.push(p as usize);
            }
            for _ in 0..rng.random_range(0..3) {
                influences.push(rng.random_range(0..NUM_JOINTS));
            }
            let raw: Vec<f64> = influences
                .iter()
                .map(|_| rng.random_range(0.1..1.0))
                .collect();
            let total: f64 = raw.iter().sum();
            for (&j, w) in influences.iter().zip(&raw) {
                weights[i * NUM_JOINTS + j] += w / total;
            }
        }
        for j in 0..NUM_JOINTS {
            let mut members = vec![j];
            for _ in 0..3 {
                members.push(rng.random_range(0..v));
            }
            let raw: Vec<f64> = members.iter().map(|_| rng.random_range(0.1..1.0)).collect();
            let total: f64 = raw.iter().sum();
            for (&m, w) in members.iter().zip(&raw) {
                j_regressor[j * v + m] += w / total;
            }
        }
        let shapedirs = (0..v * 3 * num_shapedirs)
            .map(|_| rng.random_range(-0.01..0.01))
            .collect();
        let posedirs = with_posedirs.then(|| {
            (0..v * 3 * NUM_POSE_FEATURES)
                .map(|_| rng.random_range(-0.002..0.002))
                .collect()
        });
        let faces: Vec<[u32; 3]> = (0..2 * v)
            .map(|_| {
                [
                    rng.random_range(0..v as u32),
                    rng.random_range(0..v as u32),
                    rng.random_range(0..v as u32),
                ]
            })
            .collect();
        let vertex_joint_ids = (0..21).map(|_| rng.random_range(0..v as u32)).collect();
        let landmarks = (
            (0..51)
                .map(|_| rng.random_range(0..faces.len() as u32))
                .collect(),
            (0..51)
                .map(|_| {
                    let a: f64 = rng.random_range(0.0..1.0);
                    let b: f64 = rng.random_range(0.0..(1.0 - a));
                    [a, b, 1.0 - a - b]
                })
                .collect(),
        );
        let parts = BodyModelParts {
            name: format!("synthetic_v{v}_seed{seed}"),
            v_template,
            faces,
            shapedirs,
            num_shapedirs,
            posedirs,
            j_regressor,
            weights,
            parents,
            vertex_joint_ids: Some(vertex_joint_ids),
            landmarks: Some(landmarks),
        };
        // The construction above satisfies every check of from_parts.
        match Self::from_parts(parts) {
            Ok(m) => m,
            Err(e) => unreachable!("synthetic model is valid by construction: {e}"),
        }
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::body::{BodyParams, NUM_POSE_FEATURES};
    use npyz::WriterBuilder;
    use std::io::Write;

    /// One array to write: its shape and typed values.
    pub(crate) enum Values {
        F32(Vec<f32>),
        F64(Vec<f64>),
        I64(Vec<i64>),
        U32(Vec<u32>),
    }

    fn npy<T: npyz::AutoSerialize + Copy>(shape: &[u64], data: &[T]) -> Vec<u8> {
        let mut buf = Vec::new();
        let mut w = npyz::WriteOptions::new()
            .default_dtype()
            .shape(shape)
            .writer(&mut buf)
            .begin_nd()
            .unwrap();
        w.extend(data.iter().copied()).unwrap();
        w.finish().unwrap();
        buf
    }

    pub(crate) fn write_npz(path: &Path, arrays: &[(&str, Vec<u64>, Values)]) {
        let file = std::fs::File::create(path).unwrap();
        let mut zip = zip::ZipWriter::new(file);
        for (name, shape, values) in arrays {
            zip.start_file(format!("{name}.npy"), zip::write::FileOptions::default())
                .unwrap();
            let bytes = match values {
                Values::F32(v) => npy(shape, v),
                Values::F64(v) => npy(shape, v),
                Values::I64(v) => npy(shape, v),
                Values::U32(v) => npy(shape, v),
            };
            zip.write_all(&bytes).unwrap();
        }
        zip.finish().unwrap();
    }

    /// The arrays of a model in the SMPL-X layout, float32 or float64, with the kintree as
    /// uint32 (root 2³² − 1) or int64 (root −1).
    pub(crate) fn model_arrays(
        model: &BodyModel,
        float32: bool,
        uint32_kintree: bool,
    ) -> Vec<(&'static str, Vec<u64>, Values)> {
        let v = model.num_vertices();
        let floats = |data: Vec<f64>| {
            if float32 {
                Values::F32(data.iter().map(|&x| x as f32).collect())
            } else {
                Values::F64(data)
            }
        };
        let mut dense_reg = vec![0.0; NUM_JOINTS * v];
        for (j, row) in model.j_regressor.iter().enumerate() {
            for &(vi, w) in row {
                dense_reg[j * v + vi] = w;
            }
        }
        let mut dense_w = vec![0.0; v * NUM_JOINTS];
        for (vi, row) in model.weights.iter().enumerate() {
            for &(j, w) in row {
                dense_w[vi * NUM_JOINTS + j] = w;
            }
        }
        let parents: Vec<i64> = model
            .parents
            .iter()
            .map(|p| p.map_or(-1, |p| p as i64))
            .collect();
        let mut kintree = parents.clone();
        kintree.extend(0..NUM_JOINTS as i64);
        let kintree = if uint32_kintree {
            Values::U32(
                kintree
                    .iter()
                    .map(|&x| if x < 0 { u32::MAX } else { x as u32 })
                    .collect(),
            )
        } else {
            Values::I64(kintree)
        };
        let mut out = vec![
            (
                "v_template",
                vec![v as u64, 3],
                floats(
                    model
                        .v_template
                        .iter()
                        .flat_map(|p| [p.x, p.y, p.z])
                        .collect(),
                ),
            ),
            (
                "f",
                vec![model.faces.len() as u64, 3],
                Values::U32(model.faces.iter().flatten().copied().collect()),
            ),
            (
                "shapedirs",
                vec![v as u64, 3, model.shapedirs_stride as u64],
                floats(model.shapedirs.clone()),
            ),
            (
                "J_regressor",
                vec![NUM_JOINTS as u64, v as u64],
                floats(dense_reg),
            ),
            (
                "weights",
                vec![v as u64, NUM_JOINTS as u64],
                floats(dense_w),
            ),
            ("kintree_table", vec![2, NUM_JOINTS as u64], kintree),
        ];
        if let Some(p) = &model.posedirs {
            out.push((
                "posedirs",
                vec![v as u64, 3, NUM_POSE_FEATURES as u64],
                floats(p.clone()),
            ));
        }
        out
    }

    fn temp(name: &str) -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("hsfm-body-tests-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        dir.join(name)
    }

    #[test]
    fn the_open_body_loads_and_is_human_sized() {
        let model = BodyModel::open_body().unwrap();
        assert!(model.num_shape_components() >= 10);
        let out = model.forward(&BodyParams::rest(10), true).unwrap();
        let ys: Vec<f64> = out.vertices.iter().map(|v| v.y).collect();
        let height = ys.iter().cloned().fold(f64::MIN, f64::max)
            - ys.iter().cloned().fold(f64::MAX, f64::min);
        assert!((1.5..1.9).contains(&height), "height {height}");
        // Body and feet keypoints are all available on the open body.
        assert!(model.keypoint_sources()[..23]
            .iter()
            .all(|s| *s != KeypointSource::Unavailable));
    }

    #[test]
    fn npz_round_trip_in_every_dtype() {
        let model = BodyModel::synthetic(120, 14, true, 21);
        let mut params = BodyParams::rest(10);
        params.pose[5] = nalgebra::Vector3::new(0.3, -0.2, 0.5);
        params.betas[2] = 1.0;
        let expected = model.forward(&params, true).unwrap();
        for (float32, uint32) in [(false, false), (true, true), (false, true)] {
            let path = temp(&format!("m_{float32}_{uint32}.npz"));
            write_npz(&path, &model_arrays(&model, float32, uint32));
            let loaded = BodyModel::load(&path).unwrap();
            assert_eq!(loaded.num_vertices(), 120);
            assert_eq!(loaded.parents(), model.parents());
            assert!(loaded.has_pose_correctives());
            let out = loaded.forward(&params, true).unwrap();
            let tol = if float32 { 1e-5 } else { 1e-12 };
            for (a, b) in out.vertices.iter().zip(&expected.vertices) {
                assert!((a - b).norm() < tol);
            }
            // Without vertex ids and landmarks, a non-SMPL-X mesh has no face keypoints.
            assert_eq!(loaded.keypoint_sources()[0], KeypointSource::Unavailable);
        }
    }

    #[test]
    fn optional_keys_may_be_missing_and_extras_are_used() {
        let model = BodyModel::synthetic(100, 10, false, 22);
        let path = temp("no_posedirs.npz");
        let mut arrays = model_arrays(&model, true, false);
        arrays.push((
            "hsfm_vertex_joint_ids",
            vec![21],
            Values::I64((0..21).collect()),
        ));
        arrays.push(("lmk_faces_idx", vec![51], Values::I64((0..51).collect())));
        arrays.push((
            "lmk_bary_coords",
            vec![51, 3],
            Values::F32(vec![1.0 / 3.0; 153]),
        ));
        write_npz(&path, &arrays);
        let loaded = BodyModel::load(&path).unwrap();
        assert!(!loaded.has_pose_correctives());
        assert_eq!(
            loaded.keypoint_sources()[0],
            KeypointSource::Vertices(vec![(0, 1.0)])
        );
        assert!(
            matches!(loaded.keypoint_sources()[40], KeypointSource::Vertices(ref l) if l.len() == 3)
        );
    }

    #[test]
    fn files_that_are_not_body_models_get_named_errors() {
        let model = BodyModel::synthetic(100, 10, false, 23);
        let path = temp("missing.npz");
        let arrays: Vec<_> = model_arrays(&model, false, false)
            .into_iter()
            .filter(|a| a.0 != "weights")
            .collect();
        write_npz(&path, &arrays);
        let err = BodyModel::load(&path).unwrap_err().to_string();
        assert!(err.contains("`weights` is missing"), "{err}");

        let path = temp("bad_shape.npz");
        let mut arrays = model_arrays(&model, false, false);
        arrays[4] = (
            "weights",
            vec![NUM_JOINTS as u64, 100],
            Values::F64(vec![0.0; 5500]),
        );
        write_npz(&path, &arrays);
        let err = BodyModel::load(&path).unwrap_err().to_string();
        assert!(
            err.contains("`weights` has shape [55, 100], expected (100, 55)"),
            "{err}"
        );

        let path = temp("not_a_zip.npz");
        std::fs::write(&path, b"hello").unwrap();
        let err = BodyModel::load(&path).unwrap_err().to_string();
        assert!(err.contains("not an .npz archive"), "{err}");

        let err = BodyModel::load(&temp("does_not_exist.npz"))
            .unwrap_err()
            .to_string();
        assert!(err.contains("cannot read body model"), "{err}");

        let path = temp("bad_tree.npz");
        let mut arrays = model_arrays(&model, false, false);
        let mut kt: Vec<i64> = crate::body::SMPLX_PARENTS
            .iter()
            .map(|&p| p as i64)
            .collect();
        kt[7] = 30;
        kt.extend(0..55);
        arrays[5] = ("kintree_table", vec![2, 55], Values::I64(kt));
        write_npz(&path, &arrays);
        let err = BodyModel::load(&path).unwrap_err().to_string();
        assert!(err.contains("joint 7 has parent 30"), "{err}");
    }
}
