//! Build one timestamp's observations, solve it, print the paper's metrics: the library in
//! about forty lines.
//!
//! `cargo run --release --example solve_frame -- [PRESET] [SEED]` (default `egohumans` 0).
//! The simulator stands in for the upstream networks here: `sim.frame(k)?.frame` is the same
//! `observation::Frame` a user builds from their own keypoints, body initialisations and
//! pairwise pointmaps (one `CameraObservation` per camera, one `PairPointmap` per ordered pair).
use hsfm::body::BodyModel;
use hsfm::metrics::{MetricsConfig, MetricsReport, ScoredFrame};
use hsfm::sim::{SimConfig, Simulation};
use hsfm::solver::cold::{solve_cold, ColdOptions};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let preset = args.next().unwrap_or_else(|| "egohumans".into());
    let seed: u64 = args.next().map_or(Ok(0), |s| s.parse())?;

    // Observations: per camera the people's 2D keypoints and body initialisations, per pair
    // of cameras a DUSt3R-style pointmap.
    let body = BodyModel::open_body()?;
    let sim = Simulation::new(SimConfig::preset(&preset)?, &body, seed)?;
    let simulated = sim.frame(0)?;
    let frame = &simulated.frame;
    println!(
        "{preset} seed {seed}: {} cameras, {} pair pointmaps",
        frame.cameras.len(),
        frame.pointmaps.len()
    );

    // Optimise: scene alignment, world initialisation, the three HSfM stages.
    let solution = solve_cold(&body, frame, &ColdOptions::default())?;
    println!(
        "metric scale α = {:.3}, {} people",
        solution.alpha,
        solution.bodies.len()
    );

    // Print: the paper's metrics against the simulator's ground truth.
    let scored = ScoredFrame {
        pred_camera_from_world: solution.camera_from_world(),
        true_camera_from_world: simulated.truth.camera_from_world.clone(),
        pred_joints: solution.coco17_joints(&body)?,
        true_joints: simulated.truth.coco17_joints_of(&solution.person_ids),
    };
    println!(
        "{}",
        MetricsReport::evaluate_scored([&scored], &MetricsConfig::default())?
    );
    Ok(())
}
