//! Times `rig4` frames (with and without pointmaps) and writes the first frame's images as
//! PPM files into the directory given as the first argument (optional).

use std::time::Instant;

use hsfm::body::BodyModel;
use hsfm::sim::{SimConfig, Simulation};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let body = BodyModel::open_body()?;
    for preset in ["rig2", "rig4", "rig8", "egoexo", "court"] {
        let mut config = SimConfig::preset(preset)?;
        config.seconds = 4.0;
        config.fps = 10.0;
        config.pointmap_every_s = 1.0;
        let t = Instant::now();
        let sim = Simulation::new(config, &body, 0)?;
        let build = t.elapsed();
        let mut with_pm = Vec::new();
        let mut without = Vec::new();
        for k in 0..sim.num_frames() {
            let t = Instant::now();
            let f = sim.frame(k)?;
            let dt = t.elapsed().as_secs_f64() * 1e3;
            if f.frame.pointmaps.is_empty() {
                without.push(dt);
            } else {
                with_pm.push(dt);
            }
        }
        let med = |v: &mut Vec<f64>| {
            v.sort_by(|a, b| a.total_cmp(b));
            v[v.len() / 2]
        };
        println!(
            "{preset}: {} cameras, {} people; build {:.0} ms; frame with pointmaps median {:.1} ms ({} frames), keypoints-only median {:.2} ms ({} frames)",
            sim.cameras().len(),
            sim.people().len(),
            build.as_secs_f64() * 1e3,
            med(&mut with_pm),
            with_pm.len(),
            med(&mut without),
            without.len()
        );
        if let Some(dir) = std::env::args().nth(1) {
            let f = sim.frame(0)?;
            for cam in &f.frame.cameras {
                if let Some(img) = &cam.image {
                    let mut out = format!("P6\n{} {}\n255\n", img.width, img.height).into_bytes();
                    out.extend(&img.data);
                    std::fs::write(format!("{dir}/{preset}_{}.ppm", cam.camera_id), out)?;
                }
            }
        }
    }
    Ok(())
}
