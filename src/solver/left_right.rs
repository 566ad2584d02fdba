//! Detections whose left and right sides are exchanged, found against the other views and put
//! back, the cameras held.
//!
//! Left–right inversion is the most frequent gross error of 2D pose estimators (Ronchi and
//! Perona, ICCV 2017), and most of all on back views, which show no face to tell the sides
//! apart. Such a detection is a mirror image of the body: under L_Humans' squared loss it pulls
//! its camera towards the far side of the person, and with one or two people nothing else in
//! L_Humans holds the camera there. On `egoexo` (one person, seeds 0–19) that turned the full
//! method's AE from 8.0° at initialisation into 24.6°; with the simulator's back-view
//! inversions off it ended at 12.8°, and relabelled at 7.8° (`cargo run --release --example
//! left_right`). A multi-view body settles which labelling a view supports: after stage 1 has
//! fitted every body to every view with the cameras held (the global orientations at the body
//! initialisations', which left–right inversions of the 2D keypoints do not touch), each
//! view's keypoints are compared with the body's projections up to a 2D similarity
//! ([`aligned_residual`]), as detected and exchanged; the view whose exchanged residual is
//! below [`SWAP_RATIO`] of its detected one is relabelled, the bodies are fitted again, and so
//! on while a view qualifies, at most [`MAX_ROUNDS`] times. The body a view is compared
//! against is the other views' as much as its own.

use nalgebra::Vector2;

use super::humans::{
    project, residual_weight, stage_keypoints, MetricCamera, PersonViews, ViewKeypoints,
};
use super::SolverError;
use crate::body::{left_right_pairs, BodyModel, BodyParams, Keypoints};

/// A view is relabelled when its [`aligned_residual`] with left and right exchanged is below
/// this share of its residual as detected. Correctly labelled views sit above it: a right-way
/// view's exchanged residual holds the distance between the two sides (a shoulder width
/// against pixel noise), and a side view, whose two sides project close together, has a
/// ratio near 1. On the simulator's truth (egoexo seeds 20–59, egohumans 0–19) 76 of 85
/// inverted views fell below 0.5 and 3 of 358 right ones.
pub const SWAP_RATIO: f64 = 0.5;

/// Confident body and foot keypoints a view needs for its labelling to be judged: a 2D
/// similarity takes 4 of their 2 n coordinates, and a few left over would let noise decide.
pub const MIN_KEYPOINTS: usize = 8;

/// Relabel-and-refit rounds after stage 1, at most.
pub const MAX_ROUNDS: usize = 3;

/// Whether the solver relabels left–right inverted detections after stage 1.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum LeftRight {
    /// Every detection as the detector labelled it (the release).
    AsDetected,
    /// Relabel the views that fit their person's body far better with left and right
    /// exchanged (the default in the fast mode).
    #[default]
    Resolve,
}

/// The view with every left–right pair of keypoints exchanged.
pub fn exchanged(view: &ViewKeypoints) -> ViewKeypoints {
    let mut out = view.clone();
    for (a, b) in left_right_pairs() {
        if a < out.keypoints.len() && b < out.keypoints.len() {
            out.keypoints.swap(a, b);
        }
    }
    out
}

/// The weighted squared distance between a view's detected keypoints and the body's
/// projections into the view's camera after the best 2D similarity (scale, rotation,
/// translation) has moved the projections onto the detections: Σ w ‖d − (s R p + t)‖², w each
/// keypoint's L_Humans weight. The similarity takes up what a camera's rotation, focal and a
/// body's placement get wrong, which the held cameras of a cold solve's stage 1 do by degrees,
/// so what is left is the body's shape against the detection's, where a left–right inversion
/// shows; a similarity cannot mirror. `None` below [`MIN_KEYPOINTS`] usable keypoints.
pub fn aligned_residual(
    view: &ViewKeypoints,
    keypoints: &Keypoints,
    camera: &MetricCamera,
    alpha: f64,
    num_cameras: usize,
) -> Option<f64> {
    let mut pairs: Vec<(f64, Vector2<f64>, Vector2<f64>)> = Vec::new();
    for (row, &k) in keypoints.indices.iter().enumerate() {
        let w = residual_weight(view, k, num_cameras, keypoints.indices.len());
        if w == 0.0 || !keypoints.available[row] {
            continue;
        }
        if let Some(p) = project(camera, alpha, &keypoints.positions[row]) {
            pairs.push((w, p.pixel, view.keypoints[k].0));
        }
    }
    if pairs.len() < MIN_KEYPOINTS {
        return None;
    }
    similarity_residual(&pairs)
}

/// min over 2D similarities S of Σ w ‖d − S(p)‖², for (w, p, d) in `pairs`; `None` below
/// three pairs or when the p all coincide.
fn similarity_residual(pairs: &[(f64, Vector2<f64>, Vector2<f64>)]) -> Option<f64> {
    if pairs.len() < 3 {
        return None;
    }
    let total: f64 = pairs.iter().map(|(w, _, _)| w).sum();
    if total.is_nan() || total <= 0.0 {
        return None;
    }
    let p_mean = pairs.iter().map(|(w, p, _)| *w * p).sum::<Vector2<f64>>() / total;
    let d_mean = pairs.iter().map(|(w, _, d)| *w * d).sum::<Vector2<f64>>() / total;
    // Weighted 2D Procrustes with scale: with P, D the centred points, the best s R has
    // entries (a, −b; b, a) / Σ w ‖P‖², a = Σ w P·D, b = Σ w P × D, and the residual is
    // Σ w ‖D‖² − (a² + b²) / Σ w ‖P‖².
    let (mut a, mut b, mut pp, mut dd) = (0.0, 0.0, 0.0, 0.0);
    for (w, p, d) in pairs {
        let (p, d) = (p - p_mean, d - d_mean);
        a += w * p.dot(&d);
        b += w * (p.x * d.y - p.y * d.x);
        pp += w * p.norm_squared();
        dd += w * d.norm_squared();
    }
    if pp.is_nan() || pp <= 1e-12 * total {
        return None;
    }
    Some((dd - (a * a + b * b) / pp).max(0.0))
}

/// Per person of `people` and per view, the ratio of the view's [`aligned_residual`] with left
/// and right exchanged to its residual as detected (`None` where either is undefined or the
/// detected one is 0): well below 1 for an inverted view, near 1 for a side view, above 1
/// for a view the right way round. `bodies` holds one body per person.
pub fn inversion_ratios(
    model: &BodyModel,
    people: &[PersonViews],
    bodies: &[BodyParams],
    cameras: &[MetricCamera],
    alpha: f64,
) -> Result<Vec<Vec<Option<f64>>>, SolverError> {
    let indices = stage_keypoints(false);
    people
        .iter()
        .zip(bodies)
        .map(|(person, params)| {
            let keypoints = model.keypoints(params, &indices)?;
            Ok(person
                .views
                .iter()
                .map(|view| {
                    let camera = cameras.get(view.camera)?;
                    let as_detected =
                        aligned_residual(view, &keypoints, camera, alpha, cameras.len())?;
                    let swapped = aligned_residual(
                        &exchanged(view),
                        &keypoints,
                        camera,
                        alpha,
                        cameras.len(),
                    )?;
                    (as_detected > 0.0 && swapped.is_finite()).then(|| swapped / as_detected)
                })
                .collect())
        })
        .collect()
}

/// Relabels, in place, for each person of `people` the one view whose keypoints fit the
/// person's body (`bodies`, one per person) best with left and right exchanged, if its
/// [`inversion_ratios`] entry is below [`SWAP_RATIO`]; returns the views it relabelled as
/// (person_id, camera index).
/// One view per person and call, because the body was fitted to the inverted views too: the
/// caller fits again before asking for the next. A person seen in one view only is left
/// alone: their body is that view's own fit.
pub fn relabel_inverted_views(
    model: &BodyModel,
    people: &mut [PersonViews],
    bodies: &[BodyParams],
    cameras: &[MetricCamera],
    alpha: f64,
) -> Result<Vec<(u32, usize)>, SolverError> {
    let ratios = inversion_ratios(model, people, bodies, cameras, alpha)?;
    let mut relabelled = Vec::new();
    for (person, ratios) in people.iter_mut().zip(ratios) {
        if person.views.len() < 2 {
            continue;
        }
        let best = ratios
            .iter()
            .enumerate()
            .filter_map(|(i, r)| r.map(|r| (i, r)))
            .filter(|&(_, r)| r < SWAP_RATIO)
            .min_by(|x, y| x.1.total_cmp(&y.1));
        if let Some((i, _)) = best {
            person.views[i] = exchanged(&person.views[i]);
            relabelled.push((person.person_id, person.views[i].camera));
        }
    }
    Ok(relabelled)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::solver::cold::{solve_cold, ColdOptions, ColdSolution};
    use crate::solver::joint::cameras_of;

    /// A view whose keypoint k sits at (k, −k) with confidence k / 133.
    fn numbered_view() -> ViewKeypoints {
        ViewKeypoints {
            camera: 0,
            keypoints: (0..133)
                .map(|k| (Vector2::new(k as f64, -(k as f64)), k as f64 / 133.0))
                .collect(),
            bbox_height: 100.0,
            score: 0.9,
            init: None,
        }
    }

    /// (w, p, d) pairs with d = S(p) + noise for the similarity S = (s R, t).
    fn similar_pairs(noise: f64) -> Vec<(f64, Vector2<f64>, Vector2<f64>)> {
        let (c, sn) = (1.7 * 0.3f64.cos(), 1.7 * 0.3f64.sin());
        (0..9)
            .map(|i| {
                let x = i as f64;
                let p = Vector2::new(x.sin() * 40.0 + x, (1.3 * x).cos() * 25.0 - 2.0 * x);
                let d = Vector2::new(c * p.x - sn * p.y + 12.0, sn * p.x + c * p.y - 7.0)
                    + noise * Vector2::new((3.1 * x).sin(), (2.3 * x).cos());
                (0.5 + 0.1 * x, p, d)
            })
            .collect()
    }

    /// Σ w ‖d − (a p.x − b p.y + tx, b p.x + a p.y + ty)‖² at (a, b, tx, ty).
    fn cost_at(pairs: &[(f64, Vector2<f64>, Vector2<f64>)], x: &nalgebra::Vector4<f64>) -> f64 {
        pairs
            .iter()
            .map(|(w, p, d)| {
                let q = Vector2::new(
                    x[0] * p.x - x[1] * p.y + x[2],
                    x[1] * p.x + x[0] * p.y + x[3],
                );
                w * (d - q).norm_squared()
            })
            .sum()
    }

    #[test]
    fn the_similarity_residual_is_the_least_squares_minimum() {
        // An exact similarity leaves nothing.
        let exact = similar_pairs(0.0);
        assert!(similarity_residual(&exact).unwrap() < 1e-9);
        // With noise: the 4-parameter linear least squares solved directly (normal equations)
        // reaches the closed form's value, and no nearby similarity does better.
        let noisy = similar_pairs(3.0);
        let closed = similarity_residual(&noisy).unwrap();
        let mut normal = nalgebra::Matrix4::<f64>::zeros();
        let mut rhs = nalgebra::Vector4::<f64>::zeros();
        for (w, p, d) in &noisy {
            let rows = [
                (nalgebra::Vector4::new(p.x, -p.y, 1.0, 0.0), d.x),
                (nalgebra::Vector4::new(p.y, p.x, 0.0, 1.0), d.y),
            ];
            for (j, y) in rows {
                normal += *w * j * j.transpose();
                rhs += *w * y * j;
            }
        }
        let best = normal.lu().solve(&rhs).unwrap();
        let direct = cost_at(&noisy, &best);
        assert!(
            (closed - direct).abs() <= 1e-9 * direct.max(1.0),
            "{closed} vs {direct}"
        );
        for k in 0..4 {
            for step in [-1e-3, 1e-3] {
                let mut x = best;
                x[k] += step;
                assert!(cost_at(&noisy, &x) >= direct);
            }
        }
        // A mirror image is not a similarity.
        let mirrored: Vec<_> = exact
            .iter()
            .map(|(w, p, d)| (*w, *p, Vector2::new(-d.x, d.y)))
            .collect();
        assert!(similarity_residual(&mirrored).unwrap() > 100.0);
        // Too few or coincident points.
        assert!(similarity_residual(&exact[..2]).is_none());
        let same: Vec<_> = exact
            .iter()
            .map(|(w, _, d)| (*w, Vector2::new(1.0, 2.0), *d))
            .collect();
        assert!(similarity_residual(&same).is_none());
    }

    #[test]
    fn exchanging_swaps_exactly_the_left_right_pairs_and_twice_is_the_identity() {
        let view = numbered_view();
        let once = exchanged(&view);
        let pairs = left_right_pairs();
        for (k, (pixel, confidence)) in once.keypoints.iter().enumerate() {
            let partner = pairs
                .iter()
                .find_map(|&(a, b)| (a == k).then_some(b).or((b == k).then_some(a)));
            let source = partner.unwrap_or(k);
            assert_eq!(*pixel, view.keypoints[source].0, "keypoint {k}");
            assert_eq!(*confidence, view.keypoints[source].1, "keypoint {k}");
        }
        // Nose, face and the rest stay; shoulders, hips and hands move.
        assert_eq!(once.keypoints[0], view.keypoints[0]);
        assert_eq!(once.keypoints[40], view.keypoints[40]);
        assert_eq!(once.keypoints[5], view.keypoints[6]);
        assert_eq!(once.keypoints[11], view.keypoints[12]);
        assert_eq!(once.keypoints[95], view.keypoints[116]);
        assert_eq!(exchanged(&once), view);
        // A short view (body keypoints only) swaps what it has.
        let mut short = view.clone();
        short.keypoints.truncate(23);
        let short_once = exchanged(&short);
        assert_eq!(short_once.keypoints.len(), 23);
        assert_eq!(short_once.keypoints[17], view.keypoints[20]);
    }

    /// `preset`'s first timestamp alone, without images, at width × height pointmaps.
    fn one_timestamp(preset: &str, width: u32, height: u32) -> crate::sim::SimConfig {
        let mut config = crate::sim::SimConfig::preset(preset).unwrap();
        config.seconds = 0.0;
        config.images = false;
        config.pointmap_size = crate::sim::PointmapSize::Fixed { width, height };
        config
    }

    /// A cold-solved 64×36 rig4 frame (no left–right inversions in its detections), solved
    /// as detected: the model, the solution, its people's views and its metric cameras.
    fn solved_rig(seed: u64) -> (BodyModel, ColdSolution, Vec<PersonViews>, Vec<MetricCamera>) {
        let model = BodyModel::open_body().unwrap();
        let config = one_timestamp("rig4", 64, 36);
        let frame = crate::sim::Simulation::new(config, &model, seed)
            .unwrap()
            .frame(0)
            .unwrap()
            .frame;
        let options = ColdOptions {
            left_right: LeftRight::AsDetected,
            ..Default::default()
        };
        let solved = solve_cold(&model, &frame, &options).unwrap();
        let people = solved.people_views(&frame.cameras);
        let cameras = cameras_of(&solved.problem, &solved.scene);
        (model, solved, people, cameras)
    }

    #[test]
    fn correctly_labelled_views_are_left_alone() {
        for seed in [1, 4] {
            let (model, solved, people, cameras) = solved_rig(seed);
            let mut relabelled = people.clone();
            let n = relabel_inverted_views(
                &model,
                &mut relabelled,
                &solved.bodies,
                &cameras,
                solved.alpha,
            )
            .unwrap();
            assert!(n.is_empty(), "seed {seed}: {n:?} relabelled");
            assert_eq!(relabelled, people, "seed {seed}");
        }
    }

    /// Every view exchanged in turn: the view is put back when the exchange moves its
    /// keypoints well beyond their noise (front and back views), and no other view is ever
    /// touched (a side view's exchange may stand: its two sides project close together).
    #[test]
    fn an_exchanged_view_is_found_and_put_back() {
        let (model, solved, people, cameras) = solved_rig(1);
        let mut restored = 0;
        let mut tried = 0;
        for (h, person) in people.iter().enumerate() {
            if person.views.len() < 2 {
                continue;
            }
            for v in 0..person.views.len() {
                tried += 1;
                let mut inverted = people.clone();
                inverted[h].views[v] = exchanged(&person.views[v]);
                let n = relabel_inverted_views(
                    &model,
                    &mut inverted,
                    &solved.bodies,
                    &cameras,
                    solved.alpha,
                )
                .unwrap();
                assert!(n.len() <= 1, "person {h} view {v}: {n:?} relabelled");
                if n.len() == 1 {
                    assert_eq!(n[0], (person.person_id, person.views[v].camera));
                    assert_eq!(
                        inverted, people,
                        "person {h} view {v}: a wrong view relabelled"
                    );
                    restored += 1;
                }
            }
        }
        assert!(tried >= 8, "{tried} views tried");
        assert!(
            restored * 3 >= tried * 2,
            "{restored} of {tried} exchanged views put back"
        );
    }

    #[test]
    fn a_person_seen_once_is_left_alone() {
        let (model, solved, people, cameras) = solved_rig(1);
        let mut alone = vec![PersonViews {
            person_id: people[0].person_id,
            views: vec![exchanged(&people[0].views[0])],
        }];
        let before = alone.clone();
        let n = relabel_inverted_views(
            &model,
            &mut alone,
            &solved.bodies[..1],
            &cameras,
            solved.alpha,
        )
        .unwrap();
        assert!(n.is_empty());
        assert_eq!(alone, before);
    }

    /// Without inversions in the detections, resolving changes nothing: the solution is the
    /// as-detected one to the bit.
    #[test]
    fn resolving_without_inversions_is_the_as_detected_solve_to_the_bit() {
        let (model, as_detected, _, _) = solved_rig(4);
        let config = one_timestamp("rig4", 64, 36);
        let frame = crate::sim::Simulation::new(config, &model, 4)
            .unwrap()
            .frame(0)
            .unwrap()
            .frame;
        let resolved = solve_cold(&model, &frame, &ColdOptions::default()).unwrap();
        assert_eq!(resolved.bodies, as_detected.bodies);
        assert_eq!(resolved.alpha.to_bits(), as_detected.alpha.to_bits());
        assert_eq!(
            resolved.final_objective.to_bits(),
            as_detected.final_objective.to_bits()
        );
    }

    /// The simulator's back-view inversions at a high rate on `egoexo`: the cold solve
    /// relabels most of them and next to none of the right views.
    #[test]
    fn a_cold_solve_relabels_the_views_the_simulator_inverted() {
        let model = BodyModel::open_body().unwrap();
        let mut config = one_timestamp("egoexo", 128, 72);
        config.keypoint_noise.back_swap_rate = 1.5;
        let (mut inverted, mut caught, mut wrong, mut right) = (0, 0, 0, 0);
        for seed in 0..4 {
            let frame = crate::sim::Simulation::new(config.clone(), &model, seed)
                .unwrap()
                .frame(0)
                .unwrap();
            let solved = solve_cold(&model, &frame.frame, &ColdOptions::default()).unwrap();
            for (camera, views) in frame.truth.views.iter().enumerate() {
                for v in views.iter().filter(|v| v.detected) {
                    let relabelled = solved.relabelled_views.contains(&(v.reported_id, camera));
                    match (v.swapped, relabelled) {
                        (true, true) => caught += 1,
                        (true, false) => {}
                        (false, true) => wrong += 1,
                        (false, false) => right += 1,
                    }
                    inverted += usize::from(v.swapped);
                }
            }
        }
        assert!(inverted >= 4, "{inverted} inverted views");
        assert!(
            caught * 3 >= inverted * 2,
            "{caught} of {inverted} relabelled"
        );
        assert!(
            wrong <= 1,
            "{wrong} right views relabelled ({right} left alone)"
        );
    }
}
