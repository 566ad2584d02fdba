//! Times the fast cold solve of `rig4` timestamps (for `perf record`):
//! `cargo run --release --example cold_profile -- SEEDS` (with `COLD_ONLY` set, the
//! full-resolution scene alignment is not timed on its own first).
use std::time::Instant;

use hsfm::body::BodyModel;
use hsfm::scene::{align_fast, init_mst, FastOptions, SceneProblem};
use hsfm::sim::{SimConfig, Simulation};
use hsfm::solver::cold::{solve_cold, ColdOptions};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let seeds: u64 = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(3);
    let body = BodyModel::open_body()?;
    for seed in 0..seeds {
        let mut config = SimConfig::preset("rig4")?;
        config.pointmap_every_s = 0.0;
        config.images = false;
        config.seconds = 0.5;
        let sim = Simulation::new(config, &body, seed)?;
        let frame = sim.frame(0)?.frame;
        let ids: Vec<String> = frame.cameras.iter().map(|c| c.camera_id.clone()).collect();
        if std::env::var("COLD_ONLY").is_err() {
            let t = Instant::now();
            let problem = SceneProblem::new(&ids, &frame.pointmaps)?;
            let init = init_mst(&problem)?;
            let t_init = t.elapsed().as_secs_f64();
            let (_, report) = align_fast(&problem, &init, &FastOptions::default())?;
            println!(
            "  scene alignment: problem + MST {:.3} s, alignment {:.3} s ({} coarse + {} full sweeps)",
            t_init,
            t.elapsed().as_secs_f64() - t_init,
            report.coarse_sweeps,
            report.sweeps
        );
        }
        let t = Instant::now();
        let cold = solve_cold(&body, &frame, &ColdOptions::default())?;
        println!(
            "seed {seed}: {:.3} s, {} iterations, α {:.2}",
            t.elapsed().as_secs_f64(),
            cold.iterations,
            cold.alpha
        );
    }
    Ok(())
}
