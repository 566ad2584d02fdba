//! Renders one simulated `rig4` frame the way `hsfm demo` draws a reconstruction: top view and
//! camera view, "before" and "after" over the ghosted truth. The estimates here are the truth
//! perturbed by hand (a similarity and joint noise), to show the picture, not a solver.
//!
//! `cargo run --example render_sim [OUT.png]` (default `target/render_sim.png`).

use std::path::PathBuf;

use nalgebra::Vector3;

use hsfm::body::BodyModel;
use hsfm::geometry::{Se3, Sim3, So3};
use hsfm::render::{
    figure, palette, render_panel_with, with_heading, write_png, CameraGlyph, Mesh, SceneGlyphs,
    Skeleton, Style, View,
};
use hsfm::sim::{SimConfig, SimFrame, Simulation};

/// Every this-many-th pointmap pixel and row becomes a cloud point.
const POINT_STRIDE: usize = 2;
const CAMERA_COLOUR: [u8; 3] = [255, 230, 90];

fn truth_glyphs(
    sim: &Simulation,
    f: &SimFrame,
    with_meshes: bool,
) -> Result<SceneGlyphs, Box<dyn std::error::Error>> {
    let truth = &f.truth;
    let cameras = sim
        .cameras()
        .iter()
        .zip(&truth.camera_from_world)
        .map(|(c, pose)| {
            CameraGlyph::from_camera_from_world(
                pose,
                c.intrinsics.focal,
                c.width,
                c.height,
                CAMERA_COLOUR,
                c.camera_id.clone(),
            )
        })
        .collect();
    let skeletons = truth
        .people
        .iter()
        .enumerate()
        .map(|(i, p)| Skeleton::smplx(p.joints.clone(), palette(i), format!("P{}", p.person_id)))
        .collect();
    let meshes = if with_meshes {
        let faces = sim.body().faces().to_vec();
        sim.posed_people(truth.index)?
            .into_iter()
            .enumerate()
            .map(|(i, p)| Mesh {
                vertices: p.vertices,
                faces: faces.clone(),
                colour: palette(i),
            })
            .collect()
    } else {
        Vec::new()
    };
    // Metric points: each camera's own view from its first pair, divided by the pair's
    // scale, into the world; colours from that camera's image (pointmap resolution).
    let mut points = Vec::new();
    for (c, obs) in f.frame.cameras.iter().enumerate() {
        let Some((pm, pair)) = f
            .frame
            .pointmaps
            .iter()
            .zip(&truth.pairs)
            .find(|(pm, _)| pm.camera_i == obs.camera_id)
        else {
            continue;
        };
        let world_from_camera = truth.camera_from_world[c].inverse();
        let (w, h) = (pm.width as usize, pm.height as usize);
        for v in (0..h).step_by(POINT_STRIDE) {
            for u in (0..w).step_by(POINT_STRIDE) {
                let k = v * w + u;
                let Some(p) = pm.pts_i.get(3 * k..3 * k + 3) else {
                    continue;
                };
                let local =
                    Vector3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2])) / pair.scale;
                let x = world_from_camera.act(&local);
                let colour = obs
                    .image
                    .as_ref()
                    .filter(|im| im.width as usize == w && im.height as usize == h)
                    .and_then(|im| im.data.get(3 * k..3 * k + 3))
                    .map_or([128, 128, 128], |c| [c[0], c[1], c[2]]);
                points.push(([x.x as f32, x.y as f32, x.z as f32], colour));
            }
        }
    }
    Ok(SceneGlyphs {
        cameras,
        skeletons,
        meshes,
        points,
    })
}

/// The truth moved by `t` with every joint jittered by up to `jitter_m` (deterministic).
fn perturbed(truth: &SceneGlyphs, t: &Sim3, jitter_m: f64) -> SceneGlyphs {
    let mut s = truth.transformed(t);
    s.meshes.clear();
    for (i, k) in s.skeletons.iter_mut().enumerate() {
        for (j, p) in k.joints.iter_mut().enumerate() {
            let phase = (i * 97 + j * 13) as f64;
            *p += jitter_m * Vector3::new(phase.sin(), (1.7 * phase).cos(), (2.3 * phase).sin());
        }
    }
    s
}

fn mean_joint_error(a: &SceneGlyphs, b: &SceneGlyphs) -> f64 {
    let (mut sum, mut n) = (0.0, 0);
    for (x, y) in a.skeletons.iter().zip(&b.skeletons) {
        for (p, q) in x.joints.iter().zip(&y.joints).take(22) {
            sum += (p - q).norm();
            n += 1;
        }
    }
    if n == 0 {
        f64::NAN
    } else {
        sum / n as f64
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let out = std::env::args().nth(1).map_or_else(
        || PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("target/render_sim.png"),
        PathBuf::from,
    );
    let body = BodyModel::open_body()?;
    let sim = Simulation::new(SimConfig::preset("rig4")?, &body, 0)?;
    let frame = sim.frame(0)?;
    let truth = truth_glyphs(&sim, &frame, false)?;
    let truth_meshes = truth_glyphs(&sim, &frame, true)?;

    let before = perturbed(
        &truth,
        &Sim3::new(
            1.08,
            So3::exp(&Vector3::new(0.0, 0.07, 0.02)),
            Vector3::new(0.35, 0.0, -0.25),
        ),
        0.05,
    );
    let after = perturbed(&truth, &Sim3::from_se3(&Se3::identity()), 0.02);

    let style = Style::default();
    let top = View::top_fit(Vector3::y(), &[&truth, &after]);
    let size = (640, 400);
    let mut panels = Vec::new();
    for (name, est) in [("before", &before), ("after", &after)] {
        let notes = vec![format!("W-MPJPE {:.3} m", mean_joint_error(est, &truth))];
        let cam = View::camera(&est.cameras[0]);
        panels.push(render_panel_with(
            est,
            Some(&truth),
            &top,
            size,
            &format!("{name}: top view"),
            &notes,
            &style,
        ));
        panels.push(render_panel_with(
            est,
            Some(&truth),
            &cam,
            size,
            &format!("{name}: cam0"),
            &notes,
            &style,
        ));
    }
    let mesh_only = SceneGlyphs {
        skeletons: Vec::new(),
        ..truth_meshes.clone()
    };
    panels.push(render_panel_with(
        &truth_meshes,
        None,
        &top,
        size,
        "truth: meshes",
        &[],
        &style,
    ));
    panels.push(render_panel_with(
        &mesh_only,
        None,
        &View::camera(&truth.cameras[1]),
        size,
        "truth: cam1, meshes",
        &[],
        &style,
    ));
    let fig = with_heading(
        &figure(&panels, 2),
        "hsfm render_sim: rig4 seed 0, frame 0 (estimates are perturbed truth)",
        &style,
    );
    write_png(&out, &fig)?;
    println!(
        "wrote {} ({} x {}, {} points, {} people, {} cameras)",
        out.display(),
        fig.width,
        fig.height,
        truth.points.len(),
        truth.skeletons.len(),
        truth.cameras.len()
    );
    Ok(())
}
