//! The fast solver of L_Places: majorise–minimise sweeps. The non-squared norm is majorised
//! by IRLS (w‖r‖ ≤ ½(ω‖r‖² + w²/ω), ω = w/‖r₀‖, tight at r₀), and the surrogate is minimised
//! in two exact blocks per sweep:
//! - the pose block ([`super::poses`]): every camera pose, focal and depth-map scale and every
//!   pair similarity jointly, from per-pair-side moments, in the gauge;
//! - the depth block: per pixel, the residuals of all the view's pairs collapse to one weighted
//!   target, and the depth along the pixel's ray is a 1-D least squares.

use nalgebra::{Matrix3, Vector3, Vector6};

use crate::parallel::{chunked_reduce, chunked_reduce_mut};

use super::poses::{params_of, solve_pose_block, write_back, MomentAccumulator, PairBlock};
use super::problem::{to_f64, SceneProblem, SceneState, BASE_PAIR_SCALE};
use super::SceneError;

/// Options of the fast solver.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FastOptions {
    /// Upper bound on sweeps.
    pub max_sweeps: usize,
    /// Stop when a sweep lowers the objective by less than this fraction.
    pub relative_tolerance: f64,
    /// Levenberg–Marquardt iterations of the pose block per sweep.
    pub pose_iterations: usize,
    /// Coarse-to-fine: first converge on every `coarse_stride`-th pixel and row (1 = off).
    pub coarse_stride: usize,
    /// After the coarse grid, solve the full-resolution depths and sweep there too. Off, the
    /// cameras and pairs are the coarse grid's and each full-resolution depth is its coarse
    /// neighbour's (exact at the coarse pixels): enough for a caller that goes on on the same
    /// coarse grid, as the cold HSfM solve does. Ignored on grids too small for a coarse pass.
    pub full_resolution: bool,
}

impl Default for FastOptions {
    fn default() -> Self {
        Self {
            max_sweeps: 100,
            relative_tolerance: 1e-4,
            pose_iterations: 30,
            coarse_stride: 4,
            full_resolution: true,
        }
    }
}

/// What the fast solver did.
#[derive(Debug, Clone, PartialEq)]
pub struct FastReport {
    /// Sweeps on the coarse grid.
    pub coarse_sweeps: usize,
    /// Sweeps at full resolution.
    pub sweeps: usize,
    /// Full-resolution objective at the start of each full-resolution sweep and at the end.
    pub objective_history: Vec<f64>,
}

/// IRLS floor on residual norms, in the gauge's units.
const EPSILON: f64 = 1e-9;
const CHUNK: usize = 8192;
/// One pair side of a view in the depth pass: its points and weights, and the affine map
/// p ↦ s R p + (t − camera centre) of the pair's similarity.
type SideMap<'a> = (&'a [[f32; 3]], &'a [f32], Matrix3<f64>, Vector3<f64>);

/// Pixels per task of the depth pass.
const DEPTH_CHUNK: usize = 2048;
/// Safeguarded Newton iterations per pixel and sweep, at most.
pub(crate) const DEPTH_ITERATIONS: usize = 20;
pub(crate) const DEPTH_TOLERANCE: f64 = 1e-9;

/// One pass over every residual: the objective, and each pair side's IRLS moments.
pub(crate) fn moments_pass(
    problem: &SceneProblem,
    state: &SceneState,
    world: &[Vec<Vector3<f64>>],
) -> (f64, Vec<PairBlock>) {
    let mut loss = 0.0;
    let mut blocks = Vec::with_capacity(problem.pairs.len());
    for (e, pair) in problem.pairs.iter().enumerate() {
        let t = &state.world_from_pair[e];
        let mut sides = Vec::with_capacity(2);
        for side in 0..2 {
            let (v, pts, w) = pair.side(side);
            let depth = &state.depth[v];
            let mid = pts.len() / 2;
            let origin = {
                let (a, b) = problem.pixel_offset(mid);
                let d = depth[mid];
                let x = to_f64(&pts[mid]);
                Vector6::new(d * a, d * b, d, x.x, x.y, x.z)
            };
            let (l, acc) = chunked_reduce(
                pts.len(),
                CHUNK,
                |range| {
                    let (mut l, mut acc) = (0.0, MomentAccumulator::new(origin));
                    for px in range {
                        let wf = w[px] as f64;
                        if wf > 0.0 {
                            let x = to_f64(&pts[px]);
                            let r = (world[v][px] - t.act(&x)).norm();
                            l += wf * r;
                            let d = depth[px];
                            let (a, b) = problem.pixel_offset(px);
                            acc.add(&[d * a, d * b, d, x.x, x.y, x.z], wf / r.max(EPSILON));
                        }
                    }
                    (l, acc)
                },
                |a, b| (a.0 + b.0, a.1.merge(&b.1)),
            )
            .unwrap_or((0.0, MomentAccumulator::new(origin)));
            loss += l;
            sides.push(acc.finish());
        }
        blocks.push(PairBlock {
            i: pair.i,
            j: pair.j,
            sides: [sides[0], sides[1]],
        });
    }
    (loss / problem.area(), blocks)
}

/// The depth block of view v, exact per pixel: argmin_d Σ_e w_e ‖C + d u − y_e‖ over the
/// targets y_e = σ_e P_e X of all the view's pair sides (u = R ray). With t_e the foot of y_e
/// on the ray and h_e its distance, the cost is Σ w_e √(|u|²(d − t_e)² + h_e²): a convex 1-D
/// problem, solved from the current depth by Newton steps, each replaced by the Weiszfeld step
/// (a majorise–minimise step, always descending) when it raised the cost.
pub(crate) fn depth_pass(problem: &SceneProblem, state: &SceneState, v: usize) -> Vec<f64> {
    depth_pass_with(problem, state, v, DEPTH_ITERATIONS, DEPTH_TOLERANCE)
}

/// [`depth_pass`] with its own iteration cap and relative step tolerance: a warm start from
/// nearby depths needs a few iterations to land far inside the noise.
pub(crate) fn depth_pass_with(
    problem: &SceneProblem,
    state: &SceneState,
    v: usize,
    max_iterations: usize,
    tolerance: f64,
) -> Vec<f64> {
    depth_pass_and_cost(problem, state, v, max_iterations, tolerance).0
}

/// [`depth_pass_with`], and view v's share of L_Places · A at the new depths: Σ over its pair
/// sides and pixels of w ‖S_v − σ_e P_e X‖, which the solve has at hand. Summed per chunk in
/// chunk order, so the same bits on any thread count.
pub(crate) fn depth_pass_and_cost(
    problem: &SceneProblem,
    state: &SceneState,
    v: usize,
    max_iterations: usize,
    tolerance: f64,
) -> (Vec<f64>, f64) {
    depth_pass_built(problem, state, v, max_iterations, tolerance, false)
}

/// [`depth_pass_and_cost`] by the portable build of the lanes when asked (the tests' check
/// that both builds give the same bits), else by the CPU's best.
fn depth_pass_built(
    problem: &SceneProblem,
    state: &SceneState,
    v: usize,
    max_iterations: usize,
    tolerance: f64,
    portable: bool,
) -> (Vec<f64>, f64) {
    let sides: Vec<(usize, usize)> = problem
        .pairs
        .iter()
        .enumerate()
        .flat_map(|(e, p)| {
            [(e, 0), (e, 1)]
                .into_iter()
                .filter(move |&(_, s)| p.side(s).0 == v)
        })
        .collect();
    let pose = &state.world_from_camera[v];
    let rotation = pose.rotation.matrix();
    let centre = pose.translation;
    let focal = state.focal[v];
    // Per side: its points and weights, and y = s R p + (t − centre) as one affine map.
    let maps: Vec<SideMap> = sides
        .iter()
        .map(|&(e, side)| {
            let (_, pts, w) = problem.pairs[e].side(side);
            let t = &state.world_from_pair[e];
            (
                pts,
                w,
                t.scale * t.rotation.matrix(),
                t.translation - centre,
            )
        })
        .collect();
    // The rays' x and y per column and row, as `SceneProblem::ray` computes them: a pixel's
    // ray is then two lookups, not an integer division.
    let width = problem.width;
    let column_ray: Vec<f64> = (0..width)
        .map(|x| problem.pixel_offset(x).0 / focal)
        .collect();
    let row_ray: Vec<f64> = (0..problem.height)
        .map(|y| problem.pixel_offset(y * width).1 / focal)
        .collect();
    let depth0 = &state.depth[v];
    let mut out = vec![0.0; depth0.len()];
    let pass = DepthPass {
        maps: &maps,
        rotation: *rotation,
        column_ray: &column_ray,
        row_ray: &row_ray,
        depth0,
        max_iterations,
        tolerance,
    };
    // Chunks of pixels share one scratch, so no pixel allocates; within a chunk, DEPTH_LANES
    // pixels at a time are solved in lockstep.
    let cost = chunked_reduce_mut(
        &mut out,
        DEPTH_CHUNK,
        |start, chunk| match portable {
            true => pass.chunk_lanes(start, chunk),
            false => pass.chunk(start, chunk),
        },
        |a, b| a + b,
    );
    (out, cost.unwrap_or(0.0))
}

/// What every chunk of one view's depth pass reads.
struct DepthPass<'a> {
    maps: &'a [SideMap<'a>],
    rotation: Matrix3<f64>,
    /// The rays' x and y per column and row.
    column_ray: &'a [f64],
    row_ray: &'a [f64],
    depth0: &'a [f64],
    max_iterations: usize,
    tolerance: f64,
}

impl DepthPass<'_> {
    /// The depths of the pixels from `first` on into `out`; returns their cost. With AVX2
    /// where the CPU has it: the same bits (the same IEEE operations, none fused).
    fn chunk(&self, first: usize, out: &mut [f64]) -> f64 {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2, checked just above.
            return unsafe { self.chunk_avx2(first, out) };
        }
        self.chunk_lanes(first, out)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn chunk_avx2(&self, first: usize, out: &mut [f64]) -> f64 {
        self.chunk_lanes(first, out)
    }

    #[inline(always)]
    fn chunk_lanes(&self, first: usize, out: &mut [f64]) -> f64 {
        let width = self.column_ray.len();
        let mut lanes = DepthLanes::new(self.maps.len());
        let mut cost = 0.0;
        let (mut x, mut y) = (first % width, first / width);
        for (g, group) in out.chunks_mut(DEPTH_LANES).enumerate() {
            let first = first + g * DEPTH_LANES;
            let mut rays = [[0.0; 3]; DEPTH_LANES];
            for (lane, ray) in rays.iter_mut().enumerate() {
                if lane >= group.len() {
                    lanes.clear(lane);
                    continue;
                }
                let u = self.rotation * Vector3::new(self.column_ray[x], self.row_ray[y], 1.0);
                x += 1;
                if x == width {
                    (x, y) = (0, y + 1);
                }
                *ray = [u.x, u.y, u.z];
                lanes.start_pixel(lane, self.depth0[first + lane], u.norm_squared());
            }
            let pixels = first..first + group.len();
            for (side, (pts, w, m, b)) in self.maps.iter().enumerate() {
                lanes.set_side(side, &pts[pixels.clone()], &w[pixels.clone()], m, b, &rays);
            }
            let solved = lanes.solve_lanes(self.max_iterations, self.tolerance);
            for (slot, (d, f)) in group.iter_mut().zip(solved) {
                *slot = d;
                cost += f;
            }
        }
        cost
    }
}

/// Pixels whose depths are solved in lockstep. Each pixel's Newton iterations are one long
/// chain of square roots and divisions; interleaving independent pixels fills the pipeline
/// (on rig4's warm joint solves the pass took about 0.8× the time of one pixel at a time).
const DEPTH_LANES: usize = 8;

/// The 1-D depth problems of DEPTH_LANES pixels, side-major. A side without weight holds
/// w = 0 (and t = h² = 1), so that it adds exact zeros to every sum: each lane computes the
/// same bits as [`solve_depth`] on its pixel's weighted targets alone.
struct DepthLanes {
    t: Vec<[f64; DEPTH_LANES]>,
    h2: Vec<[f64; DEPTH_LANES]>,
    w: Vec<[f64; DEPTH_LANES]>,
    uu: [f64; DEPTH_LANES],
    start: [f64; DEPTH_LANES],
    /// Sides with weight per lane: a pixel with none keeps its start and adds no cost.
    count: [usize; DEPTH_LANES],
}

impl DepthLanes {
    fn new(sides: usize) -> Self {
        Self {
            t: vec![[1.0; DEPTH_LANES]; sides],
            h2: vec![[1.0; DEPTH_LANES]; sides],
            w: vec![[0.0; DEPTH_LANES]; sides],
            uu: [1.0; DEPTH_LANES],
            start: [1.0; DEPTH_LANES],
            count: [0; DEPTH_LANES],
        }
    }

    fn start_pixel(&mut self, lane: usize, d0: f64, uu: f64) {
        self.start[lane] = d0;
        self.uu[lane] = uu;
        self.count[lane] = 0;
    }

    /// One side's targets on the lanes' pixels (`pts` and `w` from the group's first pixel;
    /// lanes past them keep their cleared sides): the map y = m p + b of each point, its foot
    /// t along the lane's ray u and its squared distance h² from the ray, t = u·y / u·u and
    /// h² = ‖y − t u‖², in nalgebra's operation order (so the bits of [`SceneProblem::ray`]'s
    /// formulas), without a branch.
    #[inline(always)]
    fn set_side(
        &mut self,
        side: usize,
        pts: &[[f32; 3]],
        w: &[f32],
        m: &Matrix3<f64>,
        b: &Vector3<f64>,
        rays: &[[f64; 3]; DEPTH_LANES],
    ) {
        const L: usize = DEPTH_LANES;
        // Lane-major copies (lanes past the pixels: weight 0), so that every step below is one
        // operation over all lanes.
        let (mut px, mut py, mut pz, mut wl) = ([0.0; L], [0.0; L], [0.0; L], [0.0; L]);
        for (lane, (p, &w)) in pts.iter().zip(w).enumerate().take(L) {
            (px[lane], py[lane], pz[lane]) = (p[0] as f64, p[1] as f64, p[2] as f64);
            wl[lane] = w as f64;
        }
        let (ux, uy, uz): ([f64; L], [f64; L], [f64; L]) = (
            std::array::from_fn(|l| rays[l][0]),
            std::array::from_fn(|l| rays[l][1]),
            std::array::from_fn(|l| rays[l][2]),
        );
        let n = pts.len().min(w.len()).min(L);
        let (ts, h2s, ws) = (&mut self.t[side], &mut self.h2[side], &mut self.w[side]);
        let (mut t_new, mut h2_new) = ([1.0; L], [1.0; L]);
        for l in 0..L {
            // nalgebra's m * p + b: column by column, then the offset.
            let y0 = m[(0, 0)] * px[l] + m[(0, 1)] * py[l] + m[(0, 2)] * pz[l] + b[0];
            let y1 = m[(1, 0)] * px[l] + m[(1, 1)] * py[l] + m[(1, 2)] * pz[l] + b[1];
            let y2 = m[(2, 0)] * px[l] + m[(2, 1)] * py[l] + m[(2, 2)] * pz[l] + b[2];
            let t = (ux[l] * y0 + uy[l] * y1 + uz[l] * y2) / self.uu[l];
            let (e0, e1, e2) = (y0 - t * ux[l], y1 - t * uy[l], y2 - t * uz[l]);
            t_new[l] = t;
            h2_new[l] = e0 * e0 + e1 * e1 + e2 * e2;
        }
        for l in 0..n {
            let weighted = wl[l] > 0.0;
            ts[l] = if weighted { t_new[l] } else { 1.0 };
            h2s[l] = if weighted { h2_new[l] } else { 1.0 };
            ws[l] = if weighted { wl[l] } else { 0.0 };
            self.count[l] += weighted as usize;
        }
    }

    /// One target of one lane, as given (the tests' way in).
    #[cfg(test)]
    fn set_target(&mut self, side: usize, lane: usize, t: f64, h2: f64, w: f64) {
        (self.t[side][lane], self.h2[side][lane], self.w[side][lane]) = (t, h2, w);
        self.count[lane] += (w > 0.0) as usize;
    }

    /// A lane past the end of the pixels: finite numbers, no targets.
    fn clear(&mut self, lane: usize) {
        self.start_pixel(lane, 1.0, 1.0);
        for side in 0..self.t.len() {
            (self.t[side][lane], self.h2[side][lane], self.w[side][lane]) = (1.0, 1.0, 0.0);
        }
    }

    /// [`solve_depth`] on every lane at once: (depth, f) per lane, f = 0 for a lane without
    /// targets. With AVX2 where the CPU has it: four lanes per instruction instead of two, and
    /// the same bits (the same IEEE operations, none fused).
    #[cfg(test)]
    fn solve(&self, max_iterations: usize, tolerance: f64) -> [(f64, f64); DEPTH_LANES] {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2, checked just above.
            return unsafe { self.solve_avx2(max_iterations, tolerance) };
        }
        self.solve_lanes(max_iterations, tolerance)
    }

    #[cfg(all(test, target_arch = "x86_64"))]
    #[target_feature(enable = "avx2")]
    fn solve_avx2(&self, max_iterations: usize, tolerance: f64) -> [(f64, f64); DEPTH_LANES] {
        self.solve_lanes(max_iterations, tolerance)
    }

    #[inline(always)]
    fn solve_lanes(&self, max_iterations: usize, tolerance: f64) -> [(f64, f64); DEPTH_LANES] {
        const L: usize = DEPTH_LANES;
        let uu = self.uu;
        let mut d = self.start;
        // The last point that lowered f, its f, and the Weiszfeld step from it.
        let (mut best_f, mut best_d, mut best_weiszfeld) = ([f64::INFINITY; L], d, d);
        let mut done = self.count.map(|c| c == 0);
        for _ in 0..max_iterations {
            if done.iter().all(|x| *x) {
                break;
            }
            let (mut f, mut g, mut hess) = ([0.0; L], [0.0; L], [0.0; L]);
            let (mut num, mut den) = ([0.0; L], [0.0; L]);
            for ((t, h2), w) in self.t.iter().zip(&self.h2).zip(&self.w) {
                for l in 0..L {
                    let rho = (uu[l] * (d[l] - t[l]) * (d[l] - t[l]) + h2[l])
                        .sqrt()
                        .max(EPSILON);
                    let inv = 1.0 / rho;
                    f[l] += w[l] * rho;
                    g[l] += w[l] * uu[l] * (d[l] - t[l]) * inv;
                    hess[l] += w[l] * uu[l] * h2[l].max(EPSILON * EPSILON) * inv * inv * inv;
                    num[l] += w[l] * t[l] * inv;
                    den[l] += w[l] * inv;
                }
            }
            for l in 0..L {
                if done[l] {
                    continue;
                }
                // A step that raised f is undone for the Weiszfeld step from the point before.
                if f[l] > best_f[l] {
                    d[l] = best_weiszfeld[l];
                    continue;
                }
                let weiszfeld = num[l] / den[l];
                (best_f[l], best_d[l], best_weiszfeld[l]) = (f[l], d[l], weiszfeld);
                let newton = d[l] - g[l] / hess[l];
                let next = if newton.is_finite() && newton > 0.0 {
                    newton
                } else {
                    weiszfeld
                };
                let step = (next - d[l]).abs();
                d[l] = next;
                done[l] = step <= tolerance * d[l].abs();
            }
        }
        std::array::from_fn(|l| {
            if self.count[l] == 0 {
                return (self.start[l], 0.0);
            }
            let floor = 1e-6 * self.start[l];
            if best_d[l] >= floor && best_f[l].is_finite() {
                (best_d[l], best_f[l])
            } else {
                let d = floor.max(best_d[l]);
                let targets = (0..self.t.len())
                    .filter(|&s| self.w[s][l] > 0.0)
                    .map(|s| (self.t[s][l], self.h2[s][l], self.w[s][l]));
                (d, depth_cost(targets, uu[l], d))
            }
        })
    }
}

/// Σ w √(uu (d − t)² + h²): a pixel's distances to its targets (t, h², w) along the ray at
/// depth d.
fn depth_cost(targets: impl IntoIterator<Item = (f64, f64, f64)>, uu: f64, d: f64) -> f64 {
    targets
        .into_iter()
        .map(|(t, h2, w)| w * (uu * (d - t) * (d - t) + h2).sqrt())
        .sum()
}

/// Minimises f(d) = Σ w √(uu (d − t)² + h²) over d from `d0`; returns the last evaluated
/// point that lowered f (within the tolerance of the minimum when the steps converged) and
/// f there. One pixel at a time: the reference of [`DepthLanes::solve_lanes`], which the depth pass
/// runs.
#[cfg(test)]
fn solve_depth(
    targets: &[(f64, f64, f64)],
    uu: f64,
    d0: f64,
    max_iterations: usize,
    tolerance: f64,
) -> (f64, f64) {
    // Newton steps, checked at the next iterate (where f comes with the derivatives): one
    // that raised f is undone for the Weiszfeld step from the point before, which never does.
    let mut d = d0;
    let mut best = (f64::INFINITY, d0, d0); // (f, d, Weiszfeld step from d)
    for _ in 0..max_iterations {
        let (mut f, mut g, mut hess, mut num, mut den) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for &(t, h2, w) in targets {
            let rho = (uu * (d - t) * (d - t) + h2).sqrt().max(EPSILON);
            let inv = 1.0 / rho;
            f += w * rho;
            g += w * uu * (d - t) * inv;
            hess += w * uu * h2.max(EPSILON * EPSILON) * inv * inv * inv;
            num += w * t * inv;
            den += w * inv;
        }
        if f > best.0 {
            d = best.2;
            continue;
        }
        let weiszfeld = num / den;
        best = (f, d, weiszfeld);
        let newton = d - g / hess;
        let next = if newton.is_finite() && newton > 0.0 {
            newton
        } else {
            weiszfeld
        };
        let step = (next - d).abs();
        d = next;
        if step <= tolerance * d.abs() {
            break;
        }
    }
    // The point itself, not the step that would follow it: its f is known.
    let (f, d) = (best.0, best.1);
    let floor = 1e-6 * d0;
    if d >= floor && f.is_finite() {
        (d, f)
    } else {
        (
            floor.max(d),
            depth_cost(targets.iter().copied(), uu, floor.max(d)),
        )
    }
}

/// Sweeps on one grid until a sweep gains less than the tolerance; returns the objective
/// before the first sweep and after each.
fn sweeps(
    problem: &SceneProblem,
    state: &mut SceneState,
    options: &FastOptions,
    history: &mut Vec<f64>,
) -> usize {
    let sum_s = problem.pairs.len() as f64 * BASE_PAIR_SCALE.ln();
    let mut count = 0;
    let mut previous: Option<f64> = None;
    loop {
        let world: Vec<Vec<Vector3<f64>>> = (0..problem.num_cameras())
            .map(|v| problem.world_points(state, v))
            .collect();
        let (objective, blocks) = moments_pass(problem, state, &world);
        history.push(objective);
        if let Some(p) = previous {
            if p - objective < options.relative_tolerance * p {
                break;
            }
        }
        previous = Some(objective);
        if count == options.max_sweeps {
            break;
        }
        count += 1;
        let (mut views, mut pairs) = params_of(state);
        solve_pose_block(
            &mut views,
            &mut pairs,
            &blocks,
            sum_s,
            options.pose_iterations,
        );
        write_back(state, &views, &pairs);
        state.depth = (0..problem.num_cameras())
            .map(|v| depth_pass(problem, state, v))
            .collect();
    }
    count
}

/// Minimises L_Places from `init` (e.g. [`super::init_mst`]): coarse-to-fine majorise–minimise
/// sweeps until a sweep gains less than the tolerance. Returns the state in the gauge and what
/// happened (the history holds full-resolution objectives only, or the coarse grid's when
/// `full_resolution` is off).
pub fn align_fast(
    problem: &SceneProblem,
    init: &SceneState,
    options: &FastOptions,
) -> Result<(SceneState, FastReport), SceneError> {
    let mut state = init.clone();
    SceneProblem::normalise_gauge(&mut state);
    let mut history = Vec::new();
    let mut coarse_sweeps = 0;
    let stride = options.coarse_stride.max(1);
    if stride > 1 && problem.width >= 8 * stride && problem.height >= 8 * stride {
        let (coarse, kept) = problem.subsampled(stride);
        let mut coarse_state = SceneState {
            depth: state
                .depth
                .iter()
                .map(|d| kept.iter().map(|&k| d[k]).collect())
                .collect(),
            ..state.clone()
        };
        let mut coarse_history = Vec::new();
        coarse_sweeps = sweeps(&coarse, &mut coarse_state, options, &mut coarse_history);
        // Carry the cameras and pairs up; each full-resolution depth starts from its coarse
        // neighbour and is then solved exactly.
        let (cw, ch) = (coarse.width, coarse.height);
        state.world_from_camera = coarse_state.world_from_camera;
        state.focal = coarse_state.focal;
        state.world_from_pair = coarse_state.world_from_pair;
        state.depth = coarse_state
            .depth
            .iter()
            .map(|d| {
                (0..problem.num_pixels())
                    .map(|px| {
                        let (x, y) = ((px % problem.width) / stride, (px / problem.width) / stride);
                        d[y.min(ch - 1) * cw + x.min(cw - 1)]
                    })
                    .collect()
            })
            .collect();
        if !options.full_resolution {
            return Ok((
                state,
                FastReport {
                    coarse_sweeps,
                    sweeps: 0,
                    objective_history: coarse_history,
                },
            ));
        }
        state.depth = (0..problem.num_cameras())
            .map(|v| depth_pass(problem, &state, v))
            .collect();
    }
    let full_sweeps = sweeps(problem, &mut state, options, &mut history);
    if !history.iter().all(|x| x.is_finite()) {
        return Err(SceneError::Alignment {
            camera_i: problem.camera_ids[0].clone(),
            camera_j: String::new(),
            message: "the objective became non-finite".into(),
        });
    }
    Ok((
        state,
        FastReport {
            coarse_sweeps,
            sweeps: full_sweeps,
            objective_history: history,
        },
    ))
}

#[cfg(test)]
mod tests {
    use super::super::problem::tests::exact_problem;
    use super::super::{align_reference, init_mst, ReferenceOptions};
    use super::*;

    #[test]
    fn fast_solver_decreases_the_objective_and_keeps_the_gauge() {
        let (problem, _truth) = exact_problem(4, 40, 24, 5, 0.03);
        let init = init_mst(&problem).unwrap();
        let (state, report) = align_fast(&problem, &init, &FastOptions::default()).unwrap();
        let h = &report.objective_history;
        assert!(
            h.last().unwrap() < &(0.9 * problem.objective(&init)),
            "{h:?}"
        );
        assert!((SceneProblem::pair_scale_geometric_mean(&state) - BASE_PAIR_SCALE).abs() < 1e-9);
        // Monotone up to round-off: every sweep is a majorise–minimise step (the history starts
        // after the coarse phase when there is one; this grid is too small for it).
        for w in h.windows(2) {
            assert!(w[1] <= w[0] * (1.0 + 1e-9), "{h:?}");
        }
    }

    /// Camera rotations (`camera_from_world`) and centres of a solved state.
    fn cameras_of(state: &SceneState) -> (Vec<crate::geometry::So3>, Vec<Vector3<f64>>) {
        let cfw = SceneProblem::camera_from_world(state);
        (
            cfw.iter().map(|c| c.rotation).collect(),
            state
                .world_from_camera
                .iter()
                .map(|c| c.translation)
                .collect(),
        )
    }

    /// Largest relative-rotation disagreement (degrees) and largest centre disagreement after
    /// the least-squares similarity, relative to the spread of `b`'s centres.
    fn pose_disagreement(a: &SceneState, b: &SceneState) -> (f64, f64) {
        use crate::metrics::{centre_errors_sim3, relative_rotation_errors_deg};
        let ((ra, ca), (rb, cb)) = (cameras_of(a), cameras_of(b));
        let angle = relative_rotation_errors_deg(&ra, &rb)
            .unwrap()
            .into_iter()
            .fold(0.0, f64::max);
        let mean = cb.iter().sum::<Vector3<f64>>() / cb.len() as f64;
        let spread = cb.iter().map(|c| (c - mean).norm()).fold(0.0, f64::max);
        let centre = centre_errors_sim3(&ca, &cb)
            .unwrap()
            .unwrap()
            .into_iter()
            .fold(0.0, f64::max);
        (angle, centre / spread)
    }

    /// The fast solver against the reference (the release's Adam schedule) on an exact 4-camera
    /// rig at 128 × 72 with 3 % pointmap noise, from the same MST initialisation: its final
    /// L_Places is within 0.5 % of the reference's, and their cameras agree to 0.5° in every
    /// relative rotation and to 3 % of the rig's spread in every centre (after the least-squares
    /// similarity: the two solvers' gauges differ). Measured on seeds 5–8: objective ratios
    /// 1.00012–1.00024, rotations 0.06–0.16°, centres 0.5–1.0 % of the spread; both improve the
    /// initialisation by ~23 %.
    #[test]
    fn compare_with_reference() {
        let (problem, _truth) = exact_problem(4, 128, 72, 5, 0.03);
        let init = init_mst(&problem).unwrap();
        let t0 = std::time::Instant::now();
        let (reference, _) = align_reference(&problem, &init, &ReferenceOptions::default());
        let tr = t0.elapsed();
        let t0 = std::time::Instant::now();
        let (fast, report) = align_fast(&problem, &init, &FastOptions::default()).unwrap();
        let tf = t0.elapsed();
        let (o_init, o_ref, o_fast) = (
            problem.objective(&init),
            problem.objective(&reference),
            problem.objective(&fast),
        );
        let (angle, centre) = pose_disagreement(&fast, &reference);
        eprintln!(
            "init {o_init:.6}; reference {o_ref:.6} in {tr:?}; fast {o_fast:.6} in {tf:?} \
             ({} sweeps); ratio {:.5}; cameras {angle:.3}°, centres {:.2} % of the spread",
            report.sweeps,
            o_fast / o_ref,
            100.0 * centre
        );
        assert!(
            o_ref < 0.9 * o_init,
            "the reference did not improve on the initialisation: {o_ref} vs {o_init}"
        );
        assert!(
            o_fast <= 1.005 * o_ref,
            "fast {o_fast} vs reference {o_ref}"
        );
        assert!(angle < 0.5, "relative rotations disagree by {angle}°");
        assert!(
            centre < 0.03,
            "centres disagree by {:.2} % of the spread",
            100.0 * centre
        );
    }
}

#[cfg(test)]
mod brute_force {
    use super::super::init_mst;
    use super::super::problem::tests::exact_problem;
    use super::*;

    /// The exact per-pixel depth block against a brute-force scan of the 1-D cost.
    #[test]
    fn depth_block_matches_a_brute_force_scan() {
        let (problem, _) = exact_problem(3, 12, 8, 21, 0.05);
        let state = init_mst(&problem).unwrap();
        let v = 1;
        let depths = depth_pass(&problem, &state, v);
        let cost = |px: usize, d: f64| -> f64 {
            let mut s = state.clone();
            s.depth[v][px] = d;
            let point = problem.world_point(&s, v, px);
            problem
                .pairs
                .iter()
                .enumerate()
                .flat_map(|(e, p)| (0..2).map(move |side| (e, p, side)))
                .filter(|(_, p, side)| p.side(*side).0 == v)
                .map(|(e, p, side)| {
                    let (_, pts, w) = p.side(side);
                    w[px] as f64 * (point - s.world_from_pair[e].act(&to_f64(&pts[px]))).norm()
                })
                .sum()
        };
        for px in [0, 17, 40, 95] {
            let d = depths[px];
            let c = cost(px, d);
            let d0 = state.depth[v][px];
            let best = (0..4001)
                .map(|k| d0 * (0.8 + 0.4 * k as f64 / 4000.0))
                .map(|x| cost(px, x))
                .fold(f64::MAX, f64::min);
            assert!(
                c <= best + 1e-6 * best,
                "pixel {px}: {c} vs brute force {best}"
            );
        }
    }

    /// The 1-D depth solve from starts far off its minimiser (where Newton overshoots on the
    /// near-linear arms and the Weiszfeld fallback must take over) against a dense scan.
    #[test]
    fn depth_solve_from_far_starts_matches_a_dense_scan() {
        let targets = [
            (2.0, 1e-4, 3.0),
            (2.3, 4e-4, 1.0),
            (1.7, 1e-6, 2.0),
            (5.0, 0.2, 0.5),
            (2.1, 0.0, 1.5),
        ];
        let uu = 1.3;
        let f = |d: f64| {
            targets
                .iter()
                .map(|&(t, h2, w)| w * (uu * (d - t) * (d - t) + h2).sqrt())
                .sum::<f64>()
        };
        let best = (1..=200_000)
            .map(|k| k as f64 * 5e-5)
            .map(f)
            .fold(f64::MAX, f64::min);
        let starts = [0.01, 0.5, 1.9, 2.05, 4.0, 40.0];
        // The same starts in one set of lanes (the last two empty).
        let mut lanes = DepthLanes::new(targets.len());
        for lane in 0..DEPTH_LANES {
            if lane >= starts.len() {
                lanes.clear(lane);
                continue;
            }
            lanes.start_pixel(lane, starts[lane], uu);
            for (side, &(t, h2, w)) in targets.iter().enumerate() {
                lanes.set_target(side, lane, t, h2, w);
            }
        }
        let solved = lanes.solve(DEPTH_ITERATIONS, DEPTH_TOLERANCE);
        // The portable build of the lanes, whichever one `solve` picked on this CPU.
        assert_eq!(lanes.solve_lanes(DEPTH_ITERATIONS, DEPTH_TOLERANCE), solved);
        for (lane, &d0) in starts.iter().enumerate() {
            let (d, fd) = solve_depth(&targets, uu, d0, DEPTH_ITERATIONS, DEPTH_TOLERANCE);
            assert!(
                f(d) <= best + 1e-9,
                "start {d0}: f({d}) = {} vs {best}",
                f(d)
            );
            assert_eq!(solved[lane], (d, fd), "start {d0}: lanes vs one pixel");
        }
        assert_eq!(solved[DEPTH_LANES - 1], (1.0, 0.0), "an empty lane");
    }

    /// The depth pass one pixel at a time with `SceneProblem::ray`: the lockstep pass's
    /// reference. Returns the depths and the summed cost.
    fn per_pixel_depth_pass(
        problem: &SceneProblem,
        state: &SceneState,
        v: usize,
        max_iterations: usize,
        tolerance: f64,
    ) -> (Vec<f64>, f64) {
        let pose = &state.world_from_camera[v];
        let mut cost = 0.0;
        let depths = (0..problem.num_pixels())
            .map(|px| {
                let u = pose.rotation.matrix() * problem.ray(px, state.focal[v]);
                let uu = u.norm_squared();
                let mut targets = Vec::new();
                for (e, pair) in problem.pairs.iter().enumerate() {
                    for side in 0..2 {
                        let (view, pts, w) = pair.side(side);
                        if view != v || w[px] <= 0.0 {
                            continue;
                        }
                        let sim = &state.world_from_pair[e];
                        let y = sim.scale * sim.rotation.matrix() * to_f64(&pts[px])
                            + (sim.translation - pose.translation);
                        let t = u.dot(&y) / uu;
                        targets.push((t, (y - t * u).norm_squared(), w[px] as f64));
                    }
                }
                let d0 = state.depth[v][px];
                if targets.is_empty() {
                    return d0;
                }
                let (d, f) = solve_depth(&targets, uu, d0, max_iterations, tolerance);
                cost += f;
                d
            })
            .collect();
        (depths, cost)
    }

    /// The lockstep depth pass (its targets and its solves, in both builds) is the per-pixel
    /// solve, bit for bit: on a grid whose pixel count is no multiple of the lanes, with sides
    /// without weight, a pixel without any, and starts far enough off for the Weiszfeld
    /// fallback.
    #[test]
    fn lockstep_depth_pass_is_the_per_pixel_solve_bit_for_bit() {
        let (mut problem, _) = exact_problem(3, 21, 11, 5, 0.05);
        assert_ne!(problem.num_pixels() % DEPTH_LANES, 0);
        let view0_sides: Vec<(usize, usize)> = (0..problem.pairs.len())
            .flat_map(|e| [(e, 0), (e, 1)])
            .filter(|&(e, s)| problem.pairs[e].side(s).0 == 0)
            .collect();
        for (k, &(e, s)) in view0_sides.iter().enumerate() {
            let pair = &mut problem.pairs[e];
            let w = if s == 0 { &mut pair.w_i } else { &mut pair.w_j };
            for (px, x) in w.iter_mut().enumerate() {
                if px == 7 || (px + k) % 5 == 0 {
                    *x = 0.0;
                }
            }
        }
        let mut state = init_mst(&problem).unwrap();
        for (v, d) in state.depth.iter_mut().enumerate() {
            for (px, x) in d.iter_mut().enumerate() {
                *x *= 1.0 + 0.6 * (((px * 7 + v * 3) % 11) as f64 / 10.0 - 0.5);
            }
        }
        for (iterations, tolerance) in [(3, 1e-4), (DEPTH_ITERATIONS, DEPTH_TOLERANCE)] {
            for v in 0..problem.num_cameras() {
                let (lanes, lanes_cost) =
                    depth_pass_and_cost(&problem, &state, v, iterations, tolerance);
                let (one, one_cost) =
                    per_pixel_depth_pass(&problem, &state, v, iterations, tolerance);
                assert_eq!(lanes, one, "view {v}, {iterations} iterations");
                assert_eq!(lanes_cost, one_cost, "view {v}, {iterations} iterations");
                // The portable build too, whichever one the pass picked on this CPU.
                let portable = depth_pass_built(&problem, &state, v, iterations, tolerance, true);
                assert_eq!(portable, (lanes, lanes_cost), "view {v}: portable build");
            }
        }
        // Pixel 7 of view 0 has no weighted side: it keeps its start.
        let (d, _) = depth_pass_and_cost(&problem, &state, 0, 3, 1e-4);
        assert_eq!(d[7], state.depth[0][7]);
    }

    /// The depth pass's cost is L_Places at its new depths: summed over the views and divided
    /// by A it is the full objective pass's value, and every view has its share.
    #[test]
    fn depth_pass_cost_is_the_objective_at_the_new_depths() {
        let (problem, _) = exact_problem(3, 20, 12, 23, 0.05);
        let mut state = init_mst(&problem).unwrap();
        let mut total = 0.0;
        let mut depths = Vec::new();
        for v in 0..problem.num_cameras() {
            let (d, cost) = depth_pass_and_cost(&problem, &state, v, 3, 1e-4);
            assert!(cost > 0.0, "view {v}");
            total += cost;
            depths.push(d);
        }
        state.depth = depths;
        let objective = problem.objective(&state);
        let from_pass = total / problem.area();
        assert!(
            // The pass measures each distance as √(|u|²(d − t)² + h²): rounding at 1e-11.
            (from_pass - objective).abs() <= 1e-9 * objective,
            "{from_pass} vs {objective}"
        );
    }

    /// The pose block's solution is a minimum of its surrogate: no single-parameter nudge of
    /// any view or pair lowers it.
    #[test]
    fn pose_block_solution_is_a_local_minimum() {
        let (problem, _) = exact_problem(3, 16, 10, 22, 0.05);
        let state = init_mst(&problem).unwrap();
        let world: Vec<Vec<Vector3<f64>>> =
            (0..3).map(|v| problem.world_points(&state, v)).collect();
        let (_, blocks) = moments_pass(&problem, &state, &world);
        let (mut views, mut pairs) = params_of(&state);
        let sum_s: f64 = pairs.iter().map(|p| p.s).sum();
        solve_pose_block(&mut views, &mut pairs, &blocks, sum_s, 200);
        let cost = |views: &[super::super::poses::ViewParams],
                    pairs: &[super::super::poses::PairParams]|
         -> f64 {
            blocks
                .iter()
                .zip(pairs)
                .map(|(b, p)| {
                    super::super::poses::side_cost(&views[b.i], p, &b.sides[0])
                        + super::super::poses::side_cost(&views[b.j], p, &b.sides[1])
                })
                .sum()
        };
        let c0 = cost(&views, &pairs);
        for v in 0..3 {
            for step in [1e-4, -1e-4] {
                let mut vv = views.clone();
                vv[v].log_g += step;
                assert!(cost(&vv, &pairs) >= c0 * (1.0 - 1e-9));
                let mut vv = views.clone();
                vv[v].centre.x += step;
                assert!(cost(&vv, &pairs) >= c0 * (1.0 - 1e-9));
                let mut vv = views.clone();
                vv[v].rotation = vv[v]
                    .rotation
                    .compose(&crate::geometry::So3::exp(&Vector3::new(0.0, step, 0.0)));
                assert!(cost(&vv, &pairs) >= c0 * (1.0 - 1e-9));
            }
        }
        // Moving one pair's log-scale against another's keeps the gauge; neither lowers the cost.
        for step in [1e-4, -1e-4] {
            let mut pp = pairs.clone();
            pp[0].s += step;
            pp[1].s -= step;
            assert!(cost(&views, &pp) >= c0 * (1.0 - 1e-9));
        }
    }
}
