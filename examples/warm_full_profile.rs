//! Times warm joint solves (new pointmaps on a known rig) against cold solves of the same
//! `rig4` timestamps, with their metrics: `cargo run --release --example warm_full_profile
//! [SEEDS]`. Pointmaps every 0.5 s of a walking sequence; each warm solve starts from the
//! previous joint solution of its own budget (cold at the first timestamp), as the sequence
//! solver does. Process CPU time (all threads) is printed beside wall time: steadier on a busy
//! machine.
use std::time::Instant;

use hsfm::body::{BodyModel, COCO17_COUNT};
use hsfm::metrics::{MetricsConfig, MetricsReport, ScoredFrame};
use hsfm::sim::{SimConfig, SimFrame, Simulation};
use hsfm::solver::cold::{solve_cold, ColdOptions, ColdSolution};
use hsfm::solver::prepared::PreparedFrame;
use hsfm::solver::warm_full::{solve_warm_full, WarmFullOptions};

type Error = Box<dyn std::error::Error>;

fn cpu_s() -> f64 {
    // SAFETY: getrusage only writes the struct it is given.
    let mut u: libc::rusage = unsafe { std::mem::zeroed() };
    unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut u) };
    let t = |v: libc::timeval| v.tv_sec as f64 + v.tv_usec as f64 * 1e-6;
    t(u.ru_utime) + t(u.ru_stime)
}

#[derive(Default)]
struct Row {
    frames: Vec<ScoredFrame>,
    wall_ms: Vec<f64>,
    cpu_ms: Vec<f64>,
}

impl Row {
    fn record(
        &mut self,
        body: &BodyModel,
        s: &ColdSolution,
        f: &SimFrame,
        wall_ms: f64,
        cpu_ms: f64,
    ) -> Result<(), Error> {
        let coco: Vec<usize> = (0..COCO17_COUNT).collect();
        self.wall_ms.push(wall_ms);
        self.cpu_ms.push(cpu_ms);
        self.frames.push(ScoredFrame {
            pred_camera_from_world: s.camera_from_world(),
            true_camera_from_world: f.truth.camera_from_world.clone(),
            pred_joints: s
                .bodies
                .iter()
                .map(|p| body.keypoints(p, &coco).map(|k| k.positions))
                .collect::<Result<_, _>>()?,
            true_joints: s
                .person_ids
                .iter()
                .filter_map(|id| f.truth.person(*id).map(|p| p.coco17()))
                .collect(),
        });
        Ok(())
    }

    fn print(&mut self, name: &str) -> Result<(), Error> {
        let m = MetricsReport::evaluate_scored(&self.frames, &MetricsConfig::default())?;
        let median = |v: &mut Vec<f64>| {
            v.sort_by(f64::total_cmp);
            v[v.len() / 2]
        };
        let f = |v: Option<f64>| v.map_or("n/a".into(), |x| format!("{x:.3}"));
        println!(
            "{name:<32} n {:>3}  cpu {:>7.1} ms  wall {:>7.1} ms  W-MPJPE {}  TE {}  RRA@10 {}",
            self.frames.len(),
            median(&mut self.cpu_ms),
            median(&mut self.wall_ms),
            f(m.w_mpjpe_m),
            f(m.te_m),
            f(m.rra.first().copied().flatten()),
        );
        Ok(())
    }
}

fn main() -> Result<(), Error> {
    let seeds: u64 = std::env::args().nth(1).map_or(Ok(2), |s| s.parse())?;
    let body = BodyModel::open_body()?;
    let default = WarmFullOptions::default();
    let budgets = [
        ("warm (default)", default),
        (
            "warm, 2 sweeps",
            WarmFullOptions {
                sweeps: 2,
                ..default
            },
        ),
        (
            "warm, depth 20 its / 1e-9",
            WarmFullOptions {
                depth_iterations: 20,
                depth_tolerance: 1e-9,
                ..default
            },
        ),
        (
            "warm, no stage 2",
            WarmFullOptions {
                stage2: false,
                ..default
            },
        ),
        (
            "warm, betas held",
            WarmFullOptions {
                hold_betas: true,
                ..default
            },
        ),
        (
            "warm, full-resolution sweep",
            WarmFullOptions {
                full_resolution_sweep: true,
                ..default
            },
        ),
    ];
    let mut cold_row = Row::default();
    let mut rows: Vec<Row> = budgets.iter().map(|_| Row::default()).collect();
    for seed in 0..seeds {
        let mut config = SimConfig::preset("rig4")?;
        config.pointmap_every_s = 0.5;
        config.images = false;
        config.seconds = 4.0;
        let sim = Simulation::new(config, &body, seed)?;
        let stamps: Vec<usize> = (0..sim.num_frames())
            .filter(|&k| sim.has_pointmaps(k))
            .collect();
        let first = solve_cold(&body, &sim.frame(stamps[0])?.frame, &ColdOptions::default())?;
        let mut previous: Vec<ColdSolution> = vec![first; budgets.len()];
        for &k in &stamps[1..] {
            let f = sim.frame(k)?;
            let (t, c) = (Instant::now(), cpu_s());
            let cold = solve_cold(&body, &f.frame, &ColdOptions::default())?;
            cold_row.record(
                &body,
                &cold,
                &f,
                t.elapsed().as_secs_f64() * 1e3,
                (cpu_s() - c) * 1e3,
            )?;
            for (b, (_, options)) in budgets.iter().enumerate() {
                let prev = &previous[b];
                let known = |id: u32| prev.body(id);
                let (t, c) = (Instant::now(), cpu_s());
                let prepared = PreparedFrame::at_pointmaps(
                    &f.frame,
                    &prev.problem.camera_ids,
                    &f.frame.pointmaps,
                );
                let warm =
                    solve_warm_full(&body, &prepared, &f.frame.pointmaps, prev, &known, options)?;
                rows[b].record(
                    &body,
                    &warm.full,
                    &f,
                    t.elapsed().as_secs_f64() * 1e3,
                    (cpu_s() - c) * 1e3,
                )?;
                previous[b] = warm.full;
            }
        }
    }
    println!(
        "rig4, pointmaps every 0.5 s for 4 s, {seeds} seeds (the timestamps after the first):"
    );
    cold_row.print("cold solve of each timestamp")?;
    for (row, (name, _)) in rows.iter_mut().zip(&budgets) {
        row.print(name)?;
    }
    Ok(())
}
