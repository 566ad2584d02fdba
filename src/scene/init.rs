//! DUSt3R's initialisation of the global alignment: a maximum spanning tree over the pairs
//! (edge score mean(conf_i)·mean(conf_j)), grown pair by pair with weighted Procrustes, a focal
//! per view from its own pointmap (Weiszfeld), then depths and pair similarities.

use nalgebra::Vector3;
use rayon::prelude::*;

use super::problem::{to_f64, SceneProblem, SceneState};
use super::SceneError;
use crate::geometry::{AlignmentMoments, Se3, Sim3};

/// The focal (pixels) that best maps a pointmap in its own camera frame onto the pixel grid,
/// argmin_f Σ_px ‖(x − cx, y − cy) − f·(X/Z, Y/Z)‖: least squares, then 10 Weiszfeld
/// reweightings, as DUSt3R's `estimate_focal_knowing_depth`. Points with Z ≤ 0 are skipped.
pub fn estimate_focal(problem: &SceneProblem, points: &[[f32; 3]]) -> f64 {
    // (pixel offset x, y; X/Z, Y/Z) per usable point.
    type Sample = (f64, f64, f64, f64);
    let samples: Vec<Sample> = points
        .iter()
        .enumerate()
        .filter(|(_, p)| p[2] > 0.0 && p.iter().all(|c| c.is_finite()))
        .map(|(k, p)| {
            let (x, y) = problem.pixel_offset(k);
            (x, y, p[0] as f64 / p[2] as f64, p[1] as f64 / p[2] as f64)
        })
        .collect();
    // Sums in fixed chunks merged in order: the same bits on any thread count.
    let fit = |weight: &(dyn Fn(&Sample) -> f64 + Sync)| {
        let (num, den) = crate::parallel::chunked_reduce(
            samples.len(),
            8192,
            |range| {
                samples[range].iter().fold((0.0, 0.0), |(n, d), s| {
                    let w = weight(s);
                    (
                        n + w * (s.0 * s.2 + s.1 * s.3),
                        d + w * (s.2 * s.2 + s.3 * s.3),
                    )
                })
            },
            |a, b| (a.0 + b.0, a.1 + b.1),
        )
        .unwrap_or((0.0, 0.0));
        if den > 0.0 {
            num / den
        } else {
            (problem.width.max(problem.height) * problem.stride) as f64
        }
    };
    let mut focal = fit(&|_| 1.0);
    for _ in 0..10 {
        let f = focal;
        focal = fit(&|s| {
            let (a, b) = (s.0 - f * s.2, s.1 - f * s.3);
            1.0 / (a * a + b * b).sqrt().max(1e-8)
        });
    }
    focal
}

/// Weighted Sim(3) from `source` (pointmap) to `target` (world) points.
fn register(source: &[[f32; 3]], target: &[Vector3<f64>], weights: &[f32]) -> Result<Sim3, String> {
    let origin_s = source.iter().map(to_f64).sum::<Vector3<f64>>() / source.len() as f64;
    let origin_t = target.iter().sum::<Vector3<f64>>() / target.len() as f64;
    let chunk = 4096;
    let n = source.len().min(target.len()).min(weights.len());
    let moments = crate::parallel::chunked_reduce(
        n,
        chunk,
        |range| {
            let mut m = AlignmentMoments::new(origin_s, origin_t);
            for k in range {
                m.add(&to_f64(&source[k]), &target[k], weights[k] as f64);
            }
            m
        },
        |mut a, b| {
            a.merge(&b);
            a
        },
    )
    .unwrap_or_else(|| AlignmentMoments::new(origin_s, origin_t));
    moments.solve(true).map_err(|e| e.to_string())
}

fn transform(t: &Sim3, pts: &[[f32; 3]]) -> Vec<Vector3<f64>> {
    pts.par_iter().map(|p| t.act(&to_f64(p))).collect()
}

/// The MST initialisation, in the gauge (pair scales' geometric mean = BASE_PAIR_SCALE).
pub fn init_mst(problem: &SceneProblem) -> Result<SceneState, SceneError> {
    let n = problem.num_cameras();
    let fail = |e: usize, message: String| SceneError::Alignment {
        camera_i: problem.camera_ids[problem.pairs[e].i].clone(),
        camera_j: problem.camera_ids[problem.pairs[e].j].clone(),
        message,
    };
    // Per unordered pair, the better-scored directed pair.
    let score = |e: usize| problem.pairs[e].mean_conf_i * problem.pairs[e].mean_conf_j;
    let mut best: std::collections::BTreeMap<(usize, usize), usize> = Default::default();
    for (e, p) in problem.pairs.iter().enumerate() {
        let key = (p.i.min(p.j), p.i.max(p.j));
        match best.get(&key) {
            Some(&other) if score(other) >= score(e) => {}
            _ => {
                best.insert(key, e);
            }
        }
    }
    // Maximum spanning tree by Kruskal.
    let mut edges: Vec<usize> = best.values().copied().collect();
    edges.sort_by(|&a, &b| score(b).total_cmp(&score(a)));
    let mut component: Vec<usize> = (0..n).collect();
    fn root(c: &mut [usize], mut x: usize) -> usize {
        while c[x] != x {
            c[x] = c[c[x]];
            x = c[x];
        }
        x
    }
    let mut tree = Vec::new();
    for &e in &edges {
        let (a, b) = (
            root(&mut component, problem.pairs[e].i),
            root(&mut component, problem.pairs[e].j),
        );
        if a != b {
            component[a] = b;
            tree.push(e);
        }
    }
    // Grow the world along the tree in score order, deferring edges that touch nothing placed.
    let mut world: Vec<Option<Vec<Vector3<f64>>>> = vec![None; n];
    let mut world_from_camera: Vec<Option<Se3>> = vec![None; n];
    let mut todo: std::collections::VecDeque<usize> = tree.into_iter().collect();
    if let Some(first) = todo.pop_front() {
        let p = &problem.pairs[first];
        world[p.i] = Some(p.pts_i.iter().map(to_f64).collect());
        world[p.j] = Some(p.pts_j.iter().map(to_f64).collect());
        world_from_camera[p.i] = Some(Se3::identity());
    }
    let mut stalled = 0;
    while let Some(e) = todo.pop_front() {
        let p = &problem.pairs[e];
        let (placed_i, placed_j) = (world[p.i].is_some(), world[p.j].is_some());
        let (anchor, pts_anchor, w_anchor) = match (placed_i, placed_j) {
            (true, false) => (p.i, &p.pts_i, &p.w_i),
            (false, true) => (p.j, &p.pts_j, &p.w_j),
            _ => {
                todo.push_back(e);
                stalled += 1;
                if stalled > todo.len() {
                    break;
                }
                continue;
            }
        };
        stalled = 0;
        let target = world[anchor].as_ref().map_or(&[][..], |w| &w[..]);
        let t = register(pts_anchor, target, w_anchor).map_err(|m| fail(e, m))?;
        if anchor == p.i {
            world[p.j] = Some(transform(&t, &p.pts_j));
        } else {
            world[p.i] = Some(transform(&t, &p.pts_i));
        }
        // The pair's frame is camera i's: its origin and axes place camera i.
        if world_from_camera[p.i].is_none() {
            world_from_camera[p.i] = Some(Se3::new(t.rotation, t.translation));
        }
    }
    let world: Vec<Vec<Vector3<f64>>> = world
        .into_iter()
        .enumerate()
        .map(|(v, w)| {
            w.ok_or_else(|| SceneError::Disconnected {
                first: problem.camera_ids[0].clone(),
                unreached: vec![problem.camera_ids[v].clone()],
            })
        })
        .collect::<Result<_, _>>()?;
    // Each view's own-frame pointmap: the best pair where it is the first view.
    let own_pair = |v: usize| -> Option<usize> {
        (0..problem.pairs.len())
            .filter(|&e| problem.pairs[e].i == v)
            .max_by(|&a, &b| score(a).total_cmp(&score(b)))
    };
    let mut cameras = Vec::with_capacity(n);
    let mut focal = Vec::with_capacity(n);
    for v in 0..n {
        let own = own_pair(v);
        let pose = match (world_from_camera[v], own) {
            (Some(pose), _) => pose,
            (None, Some(e)) => {
                let t = register(&problem.pairs[e].pts_i, &world[v], &problem.pairs[e].w_i)
                    .map_err(|m| fail(e, m))?;
                Se3::new(t.rotation, t.translation)
            }
            (None, None) => {
                return Err(SceneError::CameraWithoutPairs {
                    camera: format!("{} (as the first view of a pair)", problem.camera_ids[v]),
                })
            }
        };
        cameras.push(pose);
        focal.push(match own {
            Some(e) => estimate_focal(problem, &problem.pairs[e].pts_i),
            None => (problem.width.max(problem.height) * problem.stride) as f64,
        });
    }
    let world_from_pair = (0..problem.pairs.len())
        .into_par_iter()
        .map(|e| {
            register(
                &problem.pairs[e].pts_i,
                &world[problem.pairs[e].i],
                &problem.pairs[e].w_i,
            )
            .map_err(|m| fail(e, m))
        })
        .collect::<Result<Vec<_>, _>>()?;
    let depth = (0..n)
        .map(|v| {
            let camera_from_world = cameras[v].inverse();
            let z: Vec<f64> = world[v]
                .iter()
                .map(|s| camera_from_world.act(s).z)
                .collect();
            let mut sorted: Vec<f64> = z.iter().copied().filter(|d| *d > 0.0).collect();
            sorted.sort_by(f64::total_cmp);
            let floor = sorted.get(sorted.len() / 2).copied().unwrap_or(1.0) * 1e-3;
            z.into_iter()
                .map(|d| if d > floor { d } else { floor })
                .collect()
        })
        .collect();
    let mut state = SceneState {
        world_from_camera: cameras,
        focal,
        depth,
        world_from_pair,
    };
    SceneProblem::normalise_gauge(&mut state);
    Ok(state)
}

#[cfg(test)]
mod tests {
    use super::super::problem::tests::exact_problem;
    use super::*;
    use crate::metrics::{centre_errors_sim3, relative_rotation_errors_deg};

    #[test]
    fn focal_of_an_exact_pointmap_is_recovered() {
        let (w, h, f) = (40usize, 30usize, 37.5);
        let pts: Vec<[f32; 3]> = (0..w * h)
            .map(|k| {
                let z = 2.0 + (k % 7) as f64 * 0.1;
                let x = ((k % w) as f64 + 0.5 - w as f64 / 2.0) / f * z;
                let y = ((k / w) as f64 + 0.5 - h as f64 / 2.0) / f * z;
                [x as f32, y as f32, z as f32]
            })
            .collect();
        let problem = SceneProblem {
            camera_ids: vec![],
            width: w,
            height: h,
            stride: 1,
            principal_point: (w as f64 / 2.0, h as f64 / 2.0),
            pairs: vec![],
        };
        assert!((estimate_focal(&problem, &pts) - f).abs() < 1e-3);
    }

    #[test]
    fn mst_init_recovers_an_exact_rig_up_to_similarity() {
        let (problem, truth) = exact_problem(4, 48, 27, 3, 0.0);
        let state = init_mst(&problem).unwrap();
        let pred = SceneProblem::camera_from_world(&state);
        let gt = SceneProblem::camera_from_world(&truth);
        let angles = relative_rotation_errors_deg(
            &pred.iter().map(|c| c.rotation).collect::<Vec<_>>(),
            &gt.iter().map(|c| c.rotation).collect::<Vec<_>>(),
        )
        .unwrap();
        assert!(angles.iter().all(|a| *a < 1e-3), "{angles:?}");
        let centres = |s: &[Se3]| s.iter().map(Se3::camera_centre).collect::<Vec<_>>();
        let errors = centre_errors_sim3(&centres(&pred), &centres(&gt))
            .unwrap()
            .unwrap();
        assert!(errors.iter().all(|e| *e < 1e-4), "{errors:?}");
        for (f, t) in state.focal.iter().zip(&truth.focal) {
            assert!((f / t - 1.0).abs() < 1e-4, "focal {f} vs {t}");
        }
        // In the gauge, the objective of the exact problem is ~0 from the start.
        assert!(
            problem.objective(&state) < 1e-4,
            "{}",
            problem.objective(&state)
        );
    }
}

#[cfg(test)]
mod brute_force {
    use super::*;

    #[test]
    fn weiszfeld_focal_matches_a_brute_force_scan() {
        // Noisy pointmap with outliers: the robust focal minimises Σ‖offset − f·(X/Z, Y/Z)‖.
        let (w, h, f) = (32usize, 24usize, 30.0);
        let mut pts: Vec<[f32; 3]> = Vec::new();
        for k in 0..w * h {
            let z = 2.0 + (k % 5) as f64 * 0.2;
            let noise = ((k * 7919 % 97) as f64 / 97.0 - 0.5) * 0.02;
            let mut x = ((k % w) as f64 + 0.5 - w as f64 / 2.0) / f * z * (1.0 + noise);
            if k % 41 == 0 {
                x *= 3.0;
            }
            let y = ((k / w) as f64 + 0.5 - h as f64 / 2.0) / f * z;
            pts.push([x as f32, y as f32, z as f32]);
        }
        let problem = SceneProblem {
            camera_ids: vec![],
            width: w,
            height: h,
            stride: 1,
            principal_point: (w as f64 / 2.0, h as f64 / 2.0),
            pairs: vec![],
        };
        let cost = |focal: f64| -> f64 {
            pts.iter()
                .enumerate()
                .map(|(k, p)| {
                    let (a, b) = problem.pixel_offset(k);
                    (a - focal * p[0] as f64 / p[2] as f64)
                        .hypot(b - focal * p[1] as f64 / p[2] as f64)
                })
                .sum()
        };
        let est = estimate_focal(&problem, &pts);
        let best = (0..20001)
            .map(|k| 20.0 + 20.0 * k as f64 / 20000.0)
            .min_by(|a, b| cost(*a).total_cmp(&cost(*b)))
            .unwrap();
        assert!((est - best).abs() < 2e-3, "{est} vs brute force {best}");
    }
}
