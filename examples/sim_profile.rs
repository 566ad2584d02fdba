//! Profiles `rig4` frames (run under perf): keypoints-only frames, then pointmap frames.
use std::time::Instant;

use hsfm::body::BodyModel;
use hsfm::sim::{SimConfig, Simulation};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let body = BodyModel::open_body()?;
    let mut config = SimConfig::preset("rig4")?;
    config.pointmap_every_s = 0.0;
    let sim = Simulation::new(config.clone(), &body, 0)?;
    let t = Instant::now();
    for k in 1..201 {
        sim.frame(k)?;
    }
    let kp = t.elapsed().as_secs_f64() * 1e3 / 200.0;
    config.pointmap_every_s = 1.0 / config.fps;
    let sim = Simulation::new(config, &body, 0)?;
    let t = Instant::now();
    for k in 0..10 {
        sim.frame(k)?;
    }
    let pm = t.elapsed().as_secs_f64() * 1e3 / 10.0;
    println!("rig4 keypoints-only frame: {kp:.2} ms; frame with pointmaps: {pm:.1} ms");
    Ok(())
}
