//! Times warm keypoints-only timestamps on `rig4` (4 cameras × 4 people) after one cold solve,
//! for a few solver settings: `cargo run --release --example warm_profile`.
use std::time::Instant;

use hsfm::body::BodyModel;
use hsfm::sim::{SimConfig, Simulation};
use hsfm::solver::cold::{solve_cold, ColdOptions};
use hsfm::solver::prepared::PreparedFrame;
use hsfm::solver::warm::{solve_keypoints, WarmOptions};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let body = BodyModel::open_body()?;
    let mut config = SimConfig::preset("rig4")?;
    config.pointmap_every_s = 0.0;
    config.images = false;
    config.seconds = 2.0;
    let sim = Simulation::new(config, &body, 0)?;
    let cold = solve_cold(&body, &sim.frame(0)?.frame, &ColdOptions::default())?;
    let sims: Vec<_> = (1..40).map(|k| sim.frame(k)).collect::<Result<_, _>>()?;
    let frames: Vec<_> = sims.iter().map(|f| f.frame.clone()).collect();
    let coco: Vec<usize> = (0..hsfm::body::COCO17_COUNT).collect();
    for (iters, tol) in [(10, 1e-6), (3, 1e-6), (2, 1e-6), (1, 1e-6)] {
        let mut bodies = cold.bodies.clone();
        let mut ms = Vec::new();
        let mut its = 0;
        let mut errs = Vec::new();
        for (f, truth) in frames.iter().zip(&sims) {
            let ids = cold.person_ids.clone();
            let known = |id: u32| ids.iter().position(|p| *p == id).map(|k| bodies[k].clone());
            let t = Instant::now();
            let w = solve_keypoints(
                &body,
                &PreparedFrame::on_solution(f, &cold),
                &cold,
                &known,
                &WarmOptions {
                    max_iterations: iters,
                    relative_tolerance: tol,
                    place_newcomers: false,
                    ..WarmOptions::default()
                },
            )?;
            ms.push(t.elapsed().as_secs_f64() * 1e3);
            its += w.report.iterations;
            if w.person_ids == cold.person_ids {
                bodies = w.bodies;
            }
            let pred: Vec<_> = bodies
                .iter()
                .map(|p| body.keypoints(p, &coco).map(|k| k.positions))
                .collect::<Result<_, _>>()?;
            let tj: Vec<_> = cold
                .person_ids
                .iter()
                .filter_map(|id| truth.truth.person(*id).map(|p| p.coco17()))
                .collect();
            let e = hsfm::metrics::w_mpjpe_errors(
                &cold.camera_from_world(),
                &truth.truth.camera_from_world,
                &pred,
                &tj,
            )?;
            errs.push(e.iter().sum::<f64>() / e.len() as f64);
        }
        ms.sort_by(f64::total_cmp);
        println!(
            "iters {iters:>2} tol {tol:e}: median {:.2} ms p95 {:.2} ms, mean iterations {:.1}, W-MPJPE {:.4} m",
            ms[ms.len() / 2],
            ms[ms.len() * 95 / 100],
            its as f64 / frames.len() as f64,
            errs.iter().sum::<f64>() / errs.len().max(1) as f64
        );
    }
    Ok(())
}
