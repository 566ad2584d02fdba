//! Profiles keypoints-only `rig4` frames (run under perf).
use std::time::Instant;

use hsfm::body::BodyModel;
use hsfm::sim::{SimConfig, Simulation};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let body = BodyModel::open_body()?;
    let mut config = SimConfig::preset("rig4")?;
    config.pointmap_every_s = 0.0;
    let sim = Simulation::new(config, &body, 0)?;
    let t = Instant::now();
    for k in 1..201 {
        sim.frame(k)?;
    }
    println!(
        "keypoints-only frame: {:.2} ms",
        t.elapsed().as_secs_f64() * 1e3 / 200.0
    );
    Ok(())
}
