//! The global-alignment problem: pair pointmaps with their log-confidence weights, the state
//! (depth maps, cameras, focals, pair similarities), and the objective L_Places.

use nalgebra::Vector3;
use rayon::prelude::*;

use super::SceneError;
use crate::geometry::{PinholeCamera, Se3, Sim3};
use crate::observation::PairPointmap;

/// The geometric mean of the pair scales σ_e is held at this value (DUSt3R's `base_scale`
/// with `norm_pw_scale`): the objective is homogeneous of degree 1 in the scene's scale, so
/// without this gauge a scene-only alignment would shrink the world to a point. In the joint
/// HSfM problem the humans fix the scale instead.
pub const BASE_PAIR_SCALE: f64 = 0.5;

/// One directed pair e = (i, j) as the solvers use it.
#[derive(Debug, Clone)]
pub struct PairData {
    /// Index of camera i (whose frame is the pair's) in [`SceneProblem::camera_ids`].
    pub i: usize,
    /// Index of camera j in [`SceneProblem::camera_ids`].
    pub j: usize,
    /// H × W points of view i in the pair's frame (camera i's frame), row-major.
    pub pts_i: Vec<[f32; 3]>,
    /// H × W points of view j in the pair's frame, row-major.
    pub pts_j: Vec<[f32; 3]>,
    /// Per-pixel weights of view i, log(conf) ≥ 0 (0 where the input was not finite or
    /// conf < 1).
    pub w_i: Vec<f32>,
    /// Per-pixel weights of view j, likewise.
    pub w_j: Vec<f32>,
    /// Mean raw confidence of view i, for the MST's edge scores.
    pub mean_conf_i: f64,
    /// Mean raw confidence of view j, likewise.
    pub mean_conf_j: f64,
}

impl PairData {
    /// The points and weights of side 0 (view i) or side 1 (view j), with the view's index.
    pub fn side(&self, side: usize) -> (usize, &[[f32; 3]], &[f32]) {
        if side == 0 {
            (self.i, &self.pts_i, &self.w_i)
        } else {
            (self.j, &self.pts_j, &self.w_j)
        }
    }
}

/// Pair pointmaps over a set of cameras, all at one network resolution.
#[derive(Debug, Clone)]
pub struct SceneProblem {
    /// The cameras, in rig order; [`PairData::i`] and [`PairData::j`] index it.
    pub camera_ids: Vec<String>,
    /// Width of the pixel grid held (the network resolution, or a subsampled grid of it).
    pub width: usize,
    /// Height of the pixel grid held.
    pub height: usize,
    /// Grid pixel (x, y) sits at pointmap coordinates (stride·x, stride·y).
    pub stride: usize,
    /// Principal point in pointmap coordinates: the centre of the full pointmap.
    pub principal_point: (f64, f64),
    /// The directed pairs.
    pub pairs: Vec<PairData>,
}

/// A solution: per view its depth map, `world_from_camera` and focal (pointmap pixels,
/// principal point at the centre); per pair `world_from_pair` = σ_e P_e.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneState {
    /// Per view, the camera's pose: optical frame → world.
    pub world_from_camera: Vec<Se3>,
    /// Per view, the focal length, pointmap pixels (principal point at the centre).
    pub focal: Vec<f64>,
    /// Per view, the depth of each grid pixel along the optical axis, scene units, row-major.
    pub depth: Vec<Vec<f64>>,
    /// Per pair e, σ_e P_e: the pair's frame (camera i's) → world, with the pair's scale σ_e.
    pub world_from_pair: Vec<Sim3>,
}

#[inline]
pub(crate) fn to_f64(p: &[f32; 3]) -> Vector3<f64> {
    Vector3::new(p[0] as f64, p[1] as f64, p[2] as f64)
}

/// The pixel indices of every `stride`-th pixel of every `stride`-th row of a `width` ×
/// `height` grid.
fn grid_pixels(width: usize, height: usize, stride: usize) -> Vec<usize> {
    (0..height)
        .step_by(stride)
        .flat_map(|y| (0..width).step_by(stride).map(move |x| y * width + x))
        .collect()
}

/// The weight log(conf) of one pixel: 0 where the pixel is not finite or conf < 1.
#[inline]
fn weight(conf: f32, point: &[f32]) -> f32 {
    if conf.is_finite() && conf >= 1.0 && point.iter().all(|x| x.is_finite()) {
        conf.ln()
    } else {
        0.0
    }
}

/// The weights of the `kept` pixels (every pixel: `None`), and the mean confidence over all
/// pixels.
fn weights(conf: &[f32], pts: &[f32], kept: Option<&[usize]>) -> (Vec<f32>, f64) {
    let sum: f64 = conf.iter().map(|&c| c as f64).sum();
    let w = match kept {
        None => conf
            .iter()
            .zip(pts.chunks_exact(3))
            .map(|(&c, p)| weight(c, p))
            .collect(),
        Some(kept) => kept
            .iter()
            .map(|&k| weight(conf[k], &pts[3 * k..3 * k + 3]))
            .collect(),
    };
    (w, sum / conf.len().max(1) as f64)
}

impl SceneProblem {
    /// Builds the problem from pair pointmaps; `camera_ids` fixes the camera order. Pairs that
    /// name unknown cameras or have wrong array lengths are errors naming the pair.
    pub fn new(camera_ids: &[String], pointmaps: &[PairPointmap]) -> Result<Self, SceneError> {
        Self::on_grid(camera_ids, pointmaps, 1)
    }

    /// [`SceneProblem::new`] on every `stride`-th pixel of every `stride`-th row (as
    /// [`SceneProblem::subsampled`] would keep them), copying only those pixels.
    pub fn on_grid(
        camera_ids: &[String],
        pointmaps: &[PairPointmap],
        stride: usize,
    ) -> Result<Self, SceneError> {
        let stride = stride.max(1);
        if camera_ids.len() < 2 {
            return Err(SceneError::TooFewCameras(camera_ids.len()));
        }
        let index = |id: &str| camera_ids.iter().position(|c| c == id);
        let mut size = None;
        let mut ends = Vec::with_capacity(pointmaps.len());
        for pm in pointmaps {
            let bad = |message: String| SceneError::BadPair {
                camera_i: pm.camera_i.clone(),
                camera_j: pm.camera_j.clone(),
                message,
            };
            let (Some(i), Some(j)) = (index(&pm.camera_i), index(&pm.camera_j)) else {
                return Err(bad(format!("names a camera outside {camera_ids:?}")));
            };
            if i == j {
                return Err(bad("pairs a camera with itself".into()));
            }
            let (w, h) = (pm.width as usize, pm.height as usize);
            let n = w * h;
            if n == 0 {
                return Err(bad("has zero width or height".into()));
            }
            match size {
                None => size = Some((w, h)),
                Some(s) if s != (w, h) => {
                    return Err(bad(format!(
                    "is {w}×{h} but earlier pairs are {}×{}; all pairs must share one resolution",
                    s.0, s.1
                )))
                }
                _ => {}
            }
            for (field, len, want) in [
                ("pts_i", pm.pts_i.len(), 3 * n),
                ("pts_j", pm.pts_j.len(), 3 * n),
                ("conf_i", pm.conf_i.len(), n),
                ("conf_j", pm.conf_j.len(), n),
            ] {
                if len != want {
                    return Err(bad(format!(
                        "{field} has {len} values, expected {want} (width {w} × height {h}{})",
                        if want > n { " × 3" } else { "" }
                    )));
                }
            }
            ends.push((i, j));
        }
        let (width, height) = size.unwrap_or((0, 0));
        // Every pixel is a plain copy; a grid, a gather of its pixels.
        let kept = (stride > 1).then(|| grid_pixels(width, height, stride));
        let kept = kept.as_deref();
        // The copies and weights of every pair, in parallel (the checks above are cheap).
        let pairs: Vec<PairData> = pointmaps
            .par_iter()
            .zip(ends)
            .map(|(pm, (i, j))| {
                let (w_i, mean_conf_i) = weights(&pm.conf_i, &pm.pts_i, kept);
                let (w_j, mean_conf_j) = weights(&pm.conf_j, &pm.pts_j, kept);
                let pts = |v: &[f32]| match kept {
                    None => v.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect(),
                    Some(kept) => kept
                        .iter()
                        .map(|&k| [v[3 * k], v[3 * k + 1], v[3 * k + 2]])
                        .collect(),
                };
                PairData {
                    i,
                    j,
                    pts_i: pts(&pm.pts_i),
                    pts_j: pts(&pm.pts_j),
                    w_i,
                    w_j,
                    mean_conf_i,
                    mean_conf_j,
                }
            })
            .collect();
        let problem = Self {
            camera_ids: camera_ids.to_vec(),
            width: width.div_ceil(stride),
            height: height.div_ceil(stride),
            stride,
            principal_point: (width as f64 / 2.0, height as f64 / 2.0),
            pairs,
        };
        problem.check_connected()?;
        Ok(problem)
    }

    fn check_connected(&self) -> Result<(), SceneError> {
        let n = self.camera_ids.len();
        if let Some(c) = (0..n).find(|&c| !self.pairs.iter().any(|p| p.i == c || p.j == c)) {
            return Err(SceneError::CameraWithoutPairs {
                camera: self.camera_ids[c].clone(),
            });
        }
        let mut reached = vec![false; n];
        reached[0] = true;
        let mut changed = true;
        while changed {
            changed = false;
            for p in &self.pairs {
                if reached[p.i] != reached[p.j] {
                    reached[p.i] = true;
                    reached[p.j] = true;
                    changed = true;
                }
            }
        }
        let unreached: Vec<String> = (0..n)
            .filter(|&c| !reached[c])
            .map(|c| self.camera_ids[c].clone())
            .collect();
        if unreached.is_empty() {
            Ok(())
        } else {
            Err(SceneError::Disconnected {
                first: self.camera_ids[0].clone(),
                unreached,
            })
        }
    }

    /// Number of cameras.
    pub fn num_cameras(&self) -> usize {
        self.camera_ids.len()
    }

    /// Pixels of the grid held: width × height.
    pub fn num_pixels(&self) -> usize {
        self.width * self.height
    }

    /// The principal point (pointmap pixels): the centre, as DUSt3R fixes it.
    pub fn principal_point(&self) -> (f64, f64) {
        self.principal_point
    }

    /// The pointmaps' own resolution (the network's), whatever grid the problem holds: the
    /// principal point is its centre.
    pub fn pointmap_size(&self) -> (usize, usize) {
        let (cx, cy) = self.principal_point;
        ((2.0 * cx).round() as usize, (2.0 * cy).round() as usize)
    }

    /// The grid pixel at pointmap pixel (x, y), if the grid holds that pixel.
    pub fn grid_index(&self, x: usize, y: usize) -> Option<usize> {
        let s = self.stride;
        (x.is_multiple_of(s) && y.is_multiple_of(s) && x / s < self.width && y / s < self.height)
            .then(|| (y / s) * self.width + x / s)
    }

    /// The pointmap pixel (x, y) of grid pixel `px`.
    #[inline]
    pub fn grid_position(&self, px: usize) -> (usize, usize) {
        (
            (px % self.width) * self.stride,
            (px / self.width) * self.stride,
        )
    }

    /// Offset of grid pixel `px` from the principal point, pointmap pixels. Pixel (x, y)
    /// covers the square [x, x+1) × [y, y+1) of continuous pointmap coordinates — those of the
    /// `crop` formula, so that image keypoints and pointmaps agree — and samples its centre.
    /// (DUSt3R's own grid puts pixel centres at integers with the principal point at W/2: half
    /// a pixel off; with the crop formula's coordinates the centre convention is the exact one.)
    #[inline]
    pub fn pixel_offset(&self, px: usize) -> (f64, f64) {
        let (x, y) = self.grid_position(px);
        (
            x as f64 + 0.5 - self.principal_point.0,
            y as f64 + 0.5 - self.principal_point.1,
        )
    }

    /// Every `stride`-th pixel of every `stride`-th row: a coarse problem over the same
    /// cameras and pairs, for coarse-to-fine solving. Also returns the kept pixel indices.
    pub fn subsampled(&self, stride: usize) -> (SceneProblem, Vec<usize>) {
        let stride = stride.max(1);
        let (w, h) = (self.width.div_ceil(stride), self.height.div_ceil(stride));
        let kept = grid_pixels(self.width, self.height, stride);
        let pick = |v: &[[f32; 3]]| kept.iter().map(|&k| v[k]).collect();
        let pickw = |v: &[f32]| kept.iter().map(|&k| v[k]).collect();
        let pairs = self
            .pairs
            .iter()
            .map(|p| PairData {
                i: p.i,
                j: p.j,
                pts_i: pick(&p.pts_i),
                pts_j: pick(&p.pts_j),
                w_i: pickw(&p.w_i),
                w_j: pickw(&p.w_j),
                mean_conf_i: p.mean_conf_i,
                mean_conf_j: p.mean_conf_j,
            })
            .collect();
        let coarse = SceneProblem {
            camera_ids: self.camera_ids.clone(),
            width: w,
            height: h,
            stride: self.stride * stride,
            principal_point: self.principal_point,
            pairs,
        };
        (coarse, kept)
    }

    /// The pointmap-pixel intrinsics of view v in a state.
    pub fn intrinsics(&self, state: &SceneState, v: usize) -> PinholeCamera {
        let (cx, cy) = self.principal_point();
        PinholeCamera::new(state.focal[v], cx, cy)
    }

    /// The camera-frame ray (z = 1) of pixel index `px` for focal `f`; pixel (x, y) sits at
    /// integer coordinates, as in DUSt3R's pixel grid.
    #[inline]
    pub fn ray(&self, px: usize, focal: f64) -> Vector3<f64> {
        let (a, b) = self.pixel_offset(px);
        Vector3::new(a / focal, b / focal, 1.0)
    }

    /// The world point S_v(px) of a state.
    #[inline]
    pub fn world_point(&self, state: &SceneState, v: usize, px: usize) -> Vector3<f64> {
        state.world_from_camera[v].act(&(state.depth[v][px] * self.ray(px, state.focal[v])))
    }

    /// All world points of view v.
    pub fn world_points(&self, state: &SceneState, v: usize) -> Vec<Vector3<f64>> {
        (0..self.num_pixels())
            .map(|px| self.world_point(state, v, px))
            .collect()
    }

    /// A = Σ_e H·W, the normaliser of each side's sum (DUSt3R's `total_area_i`), over the grid
    /// held.
    pub fn area(&self) -> f64 {
        (self.pairs.len() * self.num_pixels()) as f64
    }

    /// L_Places = Σ_e Σ_{v∈{i,j}} Σ_px log(conf) ‖S_v(px) − σ_e P_e X_v^e(px)‖ / A.
    pub fn objective(&self, state: &SceneState) -> f64 {
        let world: Vec<Vec<Vector3<f64>>> = (0..self.num_cameras())
            .into_par_iter()
            .map(|v| self.world_points(state, v))
            .collect();
        // Per pair in parallel, summed in pair order: the same bits on any thread count.
        let per_pair: Vec<f64> = self
            .pairs
            .par_iter()
            .enumerate()
            .map(|(e, pair)| {
                let t = &state.world_from_pair[e];
                (0..2)
                    .map(|side| {
                        let (v, pts, w) = pair.side(side);
                        pts.iter()
                            .zip(w)
                            .zip(&world[v])
                            .map(|((p, &w), s)| {
                                if w > 0.0 {
                                    w as f64 * (s - t.act(&to_f64(p))).norm()
                                } else {
                                    0.0
                                }
                            })
                            .sum::<f64>()
                    })
                    .sum::<f64>()
            })
            .collect();
        per_pair.iter().sum::<f64>() / self.area()
    }

    /// Geometric mean of the pair scales.
    pub fn pair_scale_geometric_mean(state: &SceneState) -> f64 {
        let n = state.world_from_pair.len().max(1) as f64;
        (state
            .world_from_pair
            .iter()
            .map(|t| t.scale.ln())
            .sum::<f64>()
            / n)
            .exp()
    }

    /// Rescales the whole world (depths, camera positions, pair similarities) so that the pair
    /// scales' geometric mean is [`BASE_PAIR_SCALE`]; the objective scales by the same factor.
    pub fn normalise_gauge(state: &mut SceneState) {
        let lambda = BASE_PAIR_SCALE / Self::pair_scale_geometric_mean(state);
        for d in &mut state.depth {
            for x in d.iter_mut() {
                *x *= lambda;
            }
        }
        for c in &mut state.world_from_camera {
            c.translation *= lambda;
        }
        for t in &mut state.world_from_pair {
            t.scale *= lambda;
            t.translation *= lambda;
        }
    }

    /// Cameras as `camera_from_world`, at the state's (scene) scale.
    pub fn camera_from_world(state: &SceneState) -> Vec<Se3> {
        state.world_from_camera.iter().map(Se3::inverse).collect()
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::geometry::So3;
    use rand::rngs::StdRng;
    use rand::{Rng, SeedableRng};

    /// An exact synthetic problem: `n` cameras on a ring looking inwards at a bumpy surface,
    /// each view's pointmaps generated from the true depths, every pair at a random scale.
    /// Returns the problem and the true state (in the gauge).
    pub(crate) fn exact_problem(
        n: usize,
        width: usize,
        height: usize,
        seed: u64,
        noise: f64,
    ) -> (SceneProblem, SceneState) {
        let mut rng = StdRng::seed_from_u64(seed);
        let focal = width as f64 * 0.9;
        let mut world_from_camera = Vec::new();
        for k in 0..n {
            let a = k as f64 / n as f64 * 1.2 + rng.random_range(-0.05..0.05);
            let centre = Vector3::new(3.0 * a.sin(), rng.random_range(-0.3..0.3), -3.0 * a.cos());
            // Optical axis towards the origin, y down.
            let z = (-centre).normalize();
            let x = Vector3::new(0.0, 1.0, 0.0).cross(&z).normalize();
            let y = z.cross(&x);
            let r = nalgebra::Matrix3::from_columns(&[x, y, z]);
            world_from_camera.push(Se3::new(So3::from_matrix(&r), centre));
        }
        let focals: Vec<f64> = (0..n).map(|_| focal * rng.random_range(0.9..1.1)).collect();
        let (cx, cy) = (width as f64 / 2.0, height as f64 / 2.0);
        // Depth: distance to a sphere-ish bumpy surface around the origin, via a smooth function.
        let depth: Vec<Vec<f64>> = (0..n)
            .map(|v| {
                (0..width * height)
                    .map(|px| {
                        let x = (px % width) as f64;
                        let y = (px / width) as f64;
                        3.0 + 0.4
                            * ((x - cx) / width as f64 * 5.0 + v as f64).sin()
                            * ((y - cy) / height as f64 * 4.0).cos()
                    })
                    .collect()
            })
            .collect();
        let truth_partial = SceneState {
            world_from_camera: world_from_camera.clone(),
            focal: focals.clone(),
            depth: depth.clone(),
            world_from_pair: Vec::new(),
        };
        let shell = SceneProblem {
            camera_ids: (0..n).map(|k| format!("cam{k}")).collect(),
            width,
            height,
            stride: 1,
            principal_point: (width as f64 / 2.0, height as f64 / 2.0),
            pairs: Vec::new(),
        };
        let world: Vec<Vec<Vector3<f64>>> = (0..n)
            .map(|v| shell.world_points(&truth_partial, v))
            .collect();
        let mut pointmaps = Vec::new();
        let mut world_from_pair = Vec::new();
        #[allow(
            clippy::needless_range_loop,
            reason = "i and j index cameras and name them"
        )]
        for i in 0..n {
            for j in 0..n {
                if i == j {
                    continue;
                }
                // The pair frame is camera i's frame at scale 1/σ: X = (1/σ) camera_from_world_i · S.
                let sigma: f64 = rng.random_range(0.1..3.0);
                let cam_i = world_from_camera[i];
                let t = Sim3::new(sigma, cam_i.rotation, cam_i.translation);
                let inv = t.inverse();
                let mut make = |v: usize| -> (Vec<f32>, Vec<f32>) {
                    let mut pts = Vec::with_capacity(3 * width * height);
                    let mut conf = Vec::with_capacity(width * height);
                    for s in &world[v] {
                        let mut p = inv.act(s);
                        if noise > 0.0 {
                            p *= 1.0 + noise * rng.random_range(-1.0..1.0);
                        }
                        pts.extend([p.x as f32, p.y as f32, p.z as f32]);
                        conf.push(rng.random_range(1.5..6.0));
                    }
                    (pts, conf)
                };
                let (pts_i, conf_i) = make(i);
                let (pts_j, conf_j) = make(j);
                pointmaps.push(PairPointmap {
                    camera_i: format!("cam{i}"),
                    camera_j: format!("cam{j}"),
                    width: width as u32,
                    height: height as u32,
                    crop: [1.0, 1.0, 0.0, 0.0],
                    pts_i,
                    pts_j,
                    conf_i,
                    conf_j,
                });
                world_from_pair.push(t);
            }
        }
        let problem = SceneProblem::new(&shell.camera_ids, &pointmaps).unwrap();
        let mut truth = SceneState {
            world_from_camera,
            focal: focals,
            depth,
            world_from_pair,
        };
        SceneProblem::normalise_gauge(&mut truth);
        (problem, truth)
    }

    /// A problem built on a grid is the full problem subsampled (points, weights, confidences,
    /// the grid's geometry), odd sizes and bad pixels included; grid positions and indices
    /// are each other's inverse and off-grid pixels have no index.
    #[test]
    fn a_problem_built_on_a_grid_is_the_full_problem_subsampled() {
        let mut rng = StdRng::seed_from_u64(3);
        let (w, h) = (13usize, 7usize);
        let ids: Vec<String> = (0..3).map(|k| format!("cam{k}")).collect();
        let mut pointmaps = Vec::new();
        for (i, j) in [(0, 1), (1, 2), (2, 0)] {
            let mut side = || {
                let mut pts: Vec<f32> = (0..3 * w * h)
                    .map(|_| rng.random_range(-2.0..2.0))
                    .collect();
                let mut conf: Vec<f32> = (0..w * h).map(|_| rng.random_range(0.5..6.0)).collect();
                pts[3 * 5 + 1] = f32::NAN;
                conf[8] = f32::INFINITY;
                (pts, conf)
            };
            let ((pts_i, conf_i), (pts_j, conf_j)) = (side(), side());
            pointmaps.push(PairPointmap {
                camera_i: ids[i].clone(),
                camera_j: ids[j].clone(),
                width: w as u32,
                height: h as u32,
                crop: [1.0, 1.0, 0.0, 0.0],
                pts_i,
                pts_j,
                conf_i,
                conf_j,
            });
        }
        let full = SceneProblem::new(&ids, &pointmaps).unwrap();
        assert!(full.pairs[0].w_i[5] == 0.0 && full.pairs[0].w_i[4] > 0.0);
        for stride in [1, 2, 3, 4, 20] {
            let grid = SceneProblem::on_grid(&ids, &pointmaps, stride).unwrap();
            let (sub, kept) = full.subsampled(stride);
            assert_eq!(
                (grid.width, grid.height, grid.stride),
                (w.div_ceil(stride), h.div_ceil(stride), stride)
            );
            assert_eq!(
                (grid.width, grid.height, grid.stride),
                (sub.width, sub.height, sub.stride)
            );
            assert_eq!(grid.principal_point, full.principal_point);
            assert_eq!(grid.pointmap_size(), (w, h));
            for (a, b) in grid.pairs.iter().zip(&sub.pairs) {
                assert_eq!((a.i, a.j), (b.i, b.j));
                assert_eq!(a.w_i, b.w_i);
                assert_eq!(a.w_j, b.w_j);
                assert_eq!(a.mean_conf_i.to_bits(), b.mean_conf_i.to_bits());
                let bits = |v: &[[f32; 3]]| -> Vec<[u32; 3]> {
                    v.iter().map(|p| p.map(f32::to_bits)).collect()
                };
                assert_eq!(bits(&a.pts_i), bits(&b.pts_i));
                assert_eq!(bits(&a.pts_j), bits(&b.pts_j));
            }
            for (px, &k) in kept.iter().enumerate() {
                let (x, y) = grid.grid_position(px);
                assert_eq!((x, y), (k % w, k / w));
                assert_eq!(grid.grid_index(x, y), Some(px));
                assert_eq!(full.grid_index(x, y), Some(k));
                assert_eq!(grid.pixel_offset(px), full.pixel_offset(k));
            }
            if stride > 1 {
                assert_eq!(grid.grid_index(1, 0), None);
                assert_eq!(grid.grid_index(0, stride * grid.height), None);
            }
        }
    }

    #[test]
    fn the_true_state_of_an_exact_problem_has_zero_objective() {
        let (problem, truth) = exact_problem(3, 32, 18, 1, 0.0);
        assert!((SceneProblem::pair_scale_geometric_mean(&truth) - BASE_PAIR_SCALE).abs() < 1e-12);
        let l = problem.objective(&truth);
        assert!(l < 1e-6, "objective {l}");
        // Moving one camera makes it positive.
        let mut moved = truth.clone();
        moved.world_from_camera[1].translation.x += 0.1;
        assert!(problem.objective(&moved) > 1e-3);
    }

    #[test]
    fn the_objective_is_homogeneous_in_the_scale() {
        let (problem, truth) = exact_problem(3, 16, 12, 2, 0.05);
        let l = problem.objective(&truth);
        let mut scaled = truth.clone();
        for d in &mut scaled.depth {
            d.iter_mut().for_each(|x| *x *= 2.0);
        }
        scaled
            .world_from_camera
            .iter_mut()
            .for_each(|c| c.translation *= 2.0);
        scaled.world_from_pair.iter_mut().for_each(|t| {
            t.scale *= 2.0;
            t.translation *= 2.0
        });
        assert!((problem.objective(&scaled) - 2.0 * l).abs() < 1e-9 * l);
        SceneProblem::normalise_gauge(&mut scaled);
        assert!((problem.objective(&scaled) - l).abs() < 1e-9 * l);
    }

    #[test]
    fn bad_pointmaps_are_named_errors() {
        let ids: Vec<String> = vec!["a".into(), "b".into(), "c".into()];
        let pm = |i: &str, j: &str, n: usize| PairPointmap {
            camera_i: i.into(),
            camera_j: j.into(),
            width: 4,
            height: 2,
            crop: [1.0, 1.0, 0.0, 0.0],
            pts_i: vec![1.0; n],
            pts_j: vec![1.0; 24],
            conf_i: vec![2.0; 8],
            conf_j: vec![2.0; 8],
        };
        let err = SceneProblem::new(&ids, &[pm("a", "b", 23)])
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("(a, b)") && err.contains("pts_i has 23 values, expected 24"),
            "{err}"
        );
        let err = SceneProblem::new(&ids, &[pm("a", "x", 24)])
            .unwrap_err()
            .to_string();
        assert!(err.contains("outside"), "{err}");
        let err = SceneProblem::new(&ids, &[pm("a", "b", 24), pm("b", "a", 24)])
            .unwrap_err()
            .to_string();
        assert!(err.contains("`c` appears in no pointmap pair"), "{err}");
        let ids4: Vec<String> = vec!["a".into(), "b".into(), "c".into(), "d".into()];
        let err = SceneProblem::new(&ids4, &[pm("a", "b", 24), pm("c", "d", 24)])
            .unwrap_err()
            .to_string();
        assert!(err.contains("do not connect"), "{err}");
        // Non-finite points and confidences below 1 get weight 0 instead of poisoning the sum.
        let mut odd = pm("a", "b", 24);
        odd.pts_i[0] = f32::NAN;
        odd.conf_i[1] = 0.5;
        let p = SceneProblem::new(&ids[..2], &[odd, pm("b", "a", 24)]).unwrap();
        assert_eq!(p.pairs[0].w_i[0], 0.0);
        assert_eq!(p.pairs[0].w_i[1], 0.0);
        assert!(p.pairs[0].w_i[2] > 0.0);
    }
}
