//! `hsfm bench calibrate`: a calibrated preset's initialisation (M0) and people-only (M2) rows
//! beside the paper's, with the ratio and a pass or fail per metric and tolerance.
//!
//! The calibrated presets are fitted to these two rows only, never to the full method's: the
//! full method's row is the prediction `hsfm bench solve` tests. M0 is the world
//! initialisation (the scene alignment's cameras at the initial α, the bodies placed by
//! similar triangles); M2 is the solve without L_Places (the paper's Table 3 ablation)
//! started from it, by the fast mode or, as the paper's row was, by the release's Adam
//! schedule (`m2_mode`).
//!
//! Both rows start from the release's initialisation recipe by default
//! ([`InitRecipe::Release`]), because that recipe produced the paper's rows: a simulator
//! calibrated with ours, which removes four of the release's errors (one focal for every view,
//! unconfident bones counted as length 0, the pelvis on the nose's ray, everyone placed from
//! the reference camera), would be made harder than the real data to make up for them.
//!
//! Tolerances (the same for every preset): RRA, CCA and s-CCA within ±25 % of the paper's
//! value; AE within ±3°; W-MPJPE, GA-MPJPE, PA-MPJPE, TE and s-TE within a factor 1.5. M2's
//! signature on EgoHumans is checked too: W-MPJPE at least 2.5× below M0's while AE and
//! CCA@15 get worse than M0's.

use std::fmt;
use std::ops::Range;
use std::time::Instant;

use serde::Serialize;

use super::{coco17_joints, BenchError, PeopleJoints};
use crate::body::BodyModel;
use crate::geometry::Se3;
use crate::metrics::{MetricsConfig, MetricsReport, ScoredFrame};
use crate::progress::ProgressSink;
use crate::sim::{SimConfig, SimSetting, Simulation};
use crate::solver::cold::{solve_cold, Ablation, ColdOptions};
use crate::solver::init::InitRecipe;
use crate::solver::left_right::LeftRight;
use crate::solver::SolverMode;

/// The presets calibrated to the paper's rows.
pub const CALIBRATED_PRESETS: [&str; 2] = ["egohumans", "egoexo"];

/// The metrics of a paper row, in the order of `../shared/reference/paper_tables.json`'s
/// columns: W-MPJPE, GA-MPJPE, PA-MPJPE, TE, s-TE (m), AE (°), RRA@10, RRA@15, CCA@10,
/// CCA@15, s-CCA@10, s-CCA@15 (shares). `None`: not reported.
type PaperRow = [Option<f64>; 12];

/// The metric names, as in our reports' keys.
pub const METRIC_KEYS: [&str; 12] = [
    "w_mpjpe_m",
    "ga_mpjpe_m",
    "pa_mpjpe_m",
    "te_m",
    "s_te_m",
    "ae_deg",
    "rra_at_10deg",
    "rra_at_15deg",
    "cca_at_10pct",
    "cca_at_15pct",
    "s_cca_at_10pct",
    "s_cca_at_15pct",
];

/// The paper's EgoHumans rows (Table 3): HSfM's initialisation and the ablation without
/// L_Places.
const EGOHUMANS_M0: PaperRow = [
    Some(4.28),
    Some(0.51),
    Some(0.06),
    Some(2.37),
    Some(1.15),
    Some(11.00),
    Some(0.52),
    Some(0.79),
    Some(0.26),
    Some(0.38),
    Some(0.49),
    Some(0.74),
];
const EGOHUMANS_M2: PaperRow = [
    Some(1.29),
    Some(0.24),
    Some(0.05),
    Some(2.82),
    Some(0.87),
    Some(13.02),
    Some(0.50),
    Some(0.73),
    Some(0.16),
    Some(0.24),
    Some(0.72),
    Some(0.88),
];
/// The paper's EgoExo4D initialisation row (Table 2, "HSfM (init.)"; no GA-MPJPE reported).
const EGOEXO_M0: PaperRow = [
    Some(5.80),
    None,
    Some(0.08),
    Some(1.27),
    Some(0.34),
    Some(10.06),
    Some(0.81),
    Some(0.88),
    Some(0.05),
    Some(0.10),
    Some(0.64),
    Some(0.84),
];

/// How a metric is held to the paper's value.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Tolerance {
    /// Within this factor either way (ratio in [1/f, f]).
    Factor(f64),
    /// Within this share of the paper's value (|ours / paper − 1| ≤ share).
    Relative(f64),
    /// Within this many units (degrees).
    Absolute(f64),
}

impl Tolerance {
    /// The tolerance of metric `key`.
    pub fn of(key: &str) -> Tolerance {
        if key == "ae_deg" {
            Tolerance::Absolute(3.0)
        } else if key.ends_with("_m") {
            Tolerance::Factor(1.5)
        } else {
            Tolerance::Relative(0.25)
        }
    }

    /// Whether `ours` is within the tolerance of `paper`.
    pub fn holds(self, ours: f64, paper: f64) -> bool {
        match self {
            Tolerance::Factor(f) => {
                let r = ours / paper;
                r.is_finite() && r >= 1.0 / f && r <= f
            }
            Tolerance::Relative(s) => ((ours - paper).abs() <= s * paper.abs()) && ours.is_finite(),
            Tolerance::Absolute(d) => (ours - paper).abs() <= d,
        }
    }
}

impl fmt::Display for Tolerance {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Tolerance::Factor(x) => write!(f, "×{x}"),
            Tolerance::Relative(s) => write!(f, "±{:.0} %", 100.0 * s),
            Tolerance::Absolute(d) => write!(f, "±{d}°"),
        }
    }
}

/// One metric of one row against the paper.
#[derive(Debug, Clone, Serialize)]
pub struct MetricCheck {
    /// The metric's key in our reports, e.g. `w_mpjpe_m`.
    pub metric: String,
    /// Our value, in the metric's unit (metres, degrees or a share); `None` if not computed.
    pub ours: Option<f64>,
    /// The paper's value, same unit; `None` if the paper does not report it.
    pub paper: Option<f64>,
    /// ours / paper.
    pub ratio: Option<f64>,
    /// How `ours` is held to `paper` ([`Tolerance::of`] the metric).
    pub tolerance: Tolerance,
    /// `None` when either value is missing.
    pub pass: Option<bool>,
}

/// One method's row against the paper's.
#[derive(Debug, Clone, Serialize)]
pub struct CalibratedRow {
    /// `M0` (the initialisation) or `M2` (without L_Places).
    pub method: String,
    /// The paper's row it is held to.
    pub paper_row: String,
    /// Our metrics of the method over every seed that solved.
    pub metrics: MetricsReport,
    /// One per metric of the paper's row, in its column order.
    pub checks: Vec<MetricCheck>,
    /// Checks passed of those with both values.
    pub passed: usize,
    /// Checks with both values (ours and the paper's).
    pub checked: usize,
}

/// M2's signature on EgoHumans: people alone place the people far better than the
/// initialisation, and the cameras worse.
#[derive(Debug, Clone, Serialize)]
pub struct Signature {
    /// M0's W-MPJPE over M2's (≥ 2.5 to hold).
    pub w_mpjpe_m0_over_m2: Option<f64>,
    /// M2's AE minus M0's, degrees (> 0 to hold).
    pub ae_m2_minus_m0_deg: Option<f64>,
    /// M2's CCA@15 minus M0's (< 0 to hold).
    pub cca15_m2_minus_m0: Option<f64>,
    /// All three hold.
    pub pass: bool,
}

/// What to run.
#[derive(Debug, Clone, PartialEq)]
pub struct CalibrateBenchOptions {
    /// The simulation preset, one of [`CALIBRATED_PRESETS`].
    pub preset: String,
    /// Simulation seeds, one scene (its first timestamp) each.
    pub seeds: Range<u64>,
    /// Changes to the preset's simulation (`--sim`), applied to every seed.
    pub sim_settings: Vec<SimSetting>,
    /// A fixed pointmap size instead of the preset's (a quick run, e.g. 128×72 in the tests).
    pub pointmap_size: Option<(u32, u32)>,
    /// Whose initialisation recipe both rows start from (the release's reproduces the
    /// paper's).
    pub init_recipe: InitRecipe,
    /// The solver of the M2 row: ours (`Fast`) or the release's Adam schedule (`Reference`,
    /// the one that produced the paper's row; about 35× slower).
    pub m2_mode: SolverMode,
}

/// The report of `hsfm bench calibrate`.
#[derive(Debug, Clone, Serialize)]
pub struct CalibrateBenchReport {
    /// The simulation preset.
    pub preset: String,
    /// The `--sim` changes applied, each as `path=value`.
    pub sim_settings: Vec<String>,
    /// Seeds run, failed ones included.
    pub seeds: usize,
    /// The initialisation recipe both rows started from.
    pub init_recipe: InitRecipe,
    /// The solver of the M2 row.
    pub m2_mode: SolverMode,
    /// The M0 row, then M2's where the paper has one.
    pub rows: Vec<CalibratedRow>,
    /// On presets with an M2 row in the paper.
    pub signature: Option<Signature>,
    /// Seeds whose solve failed, with the error.
    pub failures: Vec<String>,
    /// Median seconds per seed (simulation and both rows).
    pub seed_s_median: f64,
}

fn paper_rows(preset: &str) -> Result<Vec<(&'static str, &'static str, PaperRow)>, BenchError> {
    match preset {
        "egohumans" => Ok(vec![
            ("M0", "EgoHumans HSfM (init.), Table 3", EGOHUMANS_M0),
            ("M2", "EgoHumans M2 (w/o L_Places), Table 3", EGOHUMANS_M2),
        ]),
        "egoexo" => Ok(vec![("M0", "EgoExo4D HSfM (init.), Table 2", EGOEXO_M0)]),
        other => Err(BenchError::Other(format!(
            "bench calibrate: preset `{other}` is not calibrated to the paper; calibrated \
             presets: {}",
            CALIBRATED_PRESETS.join(", ")
        ))),
    }
}

/// Our value of metric `key` (one of [`METRIC_KEYS`]), by the report's own key names.
pub fn metric_value(m: &MetricsReport, key: &str) -> Option<f64> {
    m.rows()
        .into_iter()
        .find(|(_, k, _, _)| k == key)
        .and_then(|(_, _, value, _)| value)
}

fn checks(m: &MetricsReport, paper: &PaperRow) -> Vec<MetricCheck> {
    METRIC_KEYS
        .iter()
        .zip(paper)
        .map(|(&key, &paper)| {
            let ours = metric_value(m, key);
            let tolerance = Tolerance::of(key);
            let (ratio, pass) = match (ours, paper) {
                (Some(o), Some(p)) => (Some(o / p), Some(tolerance.holds(o, p))),
                _ => (None, None),
            };
            MetricCheck {
                metric: key.to_string(),
                ours,
                paper,
                ratio,
                tolerance,
                pass,
            }
        })
        .collect()
}

/// Runs the calibration rows of a calibrated preset; each finished seed is a note to
/// `progress`.
pub fn bench_calibrate(
    options: &CalibrateBenchOptions,
    body: &BodyModel,
    progress: &mut dyn ProgressSink,
) -> Result<CalibrateBenchReport, BenchError> {
    let paper = paper_rows(&options.preset)?;
    let mut preset = SimConfig::preset(&options.preset)?.with_settings(&options.sim_settings)?;
    preset.images = false;
    preset.seconds = 0.0;
    if let Some((width, height)) = options.pointmap_size {
        preset.pointmap_size = crate::sim::PointmapSize::Fixed { width, height };
    }
    let mut m0_rows: Vec<ScoredFrame> = Vec::new();
    let mut m2_rows: Vec<ScoredFrame> = Vec::new();
    let mut failures = Vec::new();
    let mut seed_times = Vec::new();
    let total = options.seeds.clone().count();
    let started = Instant::now();
    let m2 = ColdOptions {
        mode: options.m2_mode,
        ablation: Ablation::NoPlaces,
        init_recipe: options.init_recipe,
        // The release takes every detection as labelled; so was the paper's M2 row made.
        left_right: LeftRight::AsDetected,
        ..ColdOptions::default()
    };
    for (done, seed) in options.seeds.clone().enumerate() {
        let t = Instant::now();
        let sim = Simulation::new(preset.clone(), body, seed)?;
        let frame = sim.frame(0)?;
        match solve_cold(body, &frame.frame, &m2) {
            Ok(s) => {
                let truth_of = |ids: &[u32]| -> PeopleJoints {
                    ids.iter()
                        .filter_map(|id| frame.truth.person(*id).map(|p| p.coco17()))
                        .collect()
                };
                let init_cams: Vec<Se3> = s
                    .init
                    .world_from_camera
                    .iter()
                    .map(|c| Se3::new(c.rotation, s.init_alpha * c.translation).inverse())
                    .collect();
                m0_rows.push(ScoredFrame {
                    pred_camera_from_world: init_cams,
                    pred_joints: coco17_joints(body, &s.init_bodies)?,
                    true_camera_from_world: frame.truth.camera_from_world.clone(),
                    true_joints: truth_of(&s.person_ids),
                });
                m2_rows.push(ScoredFrame {
                    pred_camera_from_world: s.camera_from_world(),
                    pred_joints: coco17_joints(body, &s.bodies)?,
                    true_camera_from_world: frame.truth.camera_from_world.clone(),
                    true_joints: truth_of(&s.person_ids),
                });
            }
            Err(e) => failures.push(format!("seed {seed}: {e}")),
        }
        seed_times.push(t.elapsed().as_secs_f64());
        let per = started.elapsed().as_secs_f64() / (done + 1) as f64;
        progress.note(&format!(
            "bench calibrate: seed {seed} done ({}/{total}), about {:.0} s left",
            done + 1,
            per * (total - done - 1) as f64
        ));
    }
    if m0_rows.is_empty() {
        return Err(BenchError::Other(format!(
            "bench calibrate: every seed failed ({})",
            failures.join("; ")
        )));
    }
    let config = MetricsConfig::default();
    let m0 = MetricsReport::evaluate_scored(&m0_rows, &config)?;
    let m2 = MetricsReport::evaluate_scored(&m2_rows, &config)?;
    let mut rows = Vec::new();
    for (method, paper_row, values) in &paper {
        let metrics = if *method == "M0" { &m0 } else { &m2 };
        let checks = checks(metrics, values);
        let checked = checks.iter().filter(|c| c.pass.is_some()).count();
        let passed = checks.iter().filter(|c| c.pass == Some(true)).count();
        rows.push(CalibratedRow {
            method: method.to_string(),
            paper_row: paper_row.to_string(),
            metrics: metrics.clone(),
            checks,
            passed,
            checked,
        });
    }
    let signature = (paper.len() > 1).then(|| {
        let ratio = m0.w_mpjpe_m.zip(m2.w_mpjpe_m).map(|(a, b)| a / b);
        let ae = m0.ae_deg.zip(m2.ae_deg).map(|(a, b)| b - a);
        let cca = metric_value(&m0, "cca_at_15pct")
            .zip(metric_value(&m2, "cca_at_15pct"))
            .map(|(a, b)| b - a);
        Signature {
            w_mpjpe_m0_over_m2: ratio,
            ae_m2_minus_m0_deg: ae,
            cca15_m2_minus_m0: cca,
            pass: ratio.is_some_and(|r| r >= 2.5)
                && ae.is_some_and(|d| d > 0.0)
                && cca.is_some_and(|d| d < 0.0),
        }
    });
    seed_times.sort_by(f64::total_cmp);
    Ok(CalibrateBenchReport {
        preset: options.preset.clone(),
        sim_settings: options.sim_settings.iter().map(|s| s.to_string()).collect(),
        seeds: total,
        init_recipe: options.init_recipe,
        m2_mode: options.m2_mode,
        rows,
        signature,
        failures,
        seed_s_median: super::percentile(&seed_times, 0.5),
    })
}

impl fmt::Display for CalibrateBenchReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "hsfm bench calibrate: {} seeds of {} ({:.1} s per seed), {} initialisation, M2 by {}",
            self.seeds,
            self.preset,
            self.seed_s_median,
            match self.init_recipe {
                InitRecipe::Release => "the release's",
                InitRecipe::Ours => "our",
            },
            match self.m2_mode {
                SolverMode::Fast => "the fast mode",
                SolverMode::Reference => "the release's Adam schedule",
            }
        )?;
        if !self.sim_settings.is_empty() {
            writeln!(f, "  simulation changed: {}", self.sim_settings.join(", "))?;
        }
        let opt = |v: Option<f64>| v.map_or("n/a".to_string(), |x| format!("{x:.3}"));
        for row in &self.rows {
            writeln!(
                f,
                "  {} against {}: {} of {} within tolerance",
                row.method, row.paper_row, row.passed, row.checked
            )?;
            writeln!(
                f,
                "    {:<15} {:>8} {:>8} {:>7} {:>7}  verdict",
                "metric", "ours", "paper", "ratio", "tol."
            )?;
            for c in &row.checks {
                let verdict = match c.pass {
                    Some(true) => "pass",
                    Some(false) => "FAIL",
                    None => "-",
                };
                writeln!(
                    f,
                    "    {:<15} {:>8} {:>8} {:>7} {:>7}  {verdict}",
                    c.metric,
                    opt(c.ours),
                    opt(c.paper),
                    c.ratio.map_or("n/a".into(), |r| format!("{r:.2}")),
                    c.tolerance.to_string(),
                )?;
            }
        }
        if let Some(s) = &self.signature {
            writeln!(
                f,
                "  M2's signature (W-MPJPE M0/M2 >= 2.5: {}; AE M2 - M0 > 0: {}; CCA@15 M2 - M0 \
                 < 0: {}): {}",
                opt(s.w_mpjpe_m0_over_m2),
                opt(s.ae_m2_minus_m0_deg),
                opt(s.cca15_m2_minus_m0),
                if s.pass { "pass" } else { "FAIL" }
            )?;
        }
        for failure in &self.failures {
            writeln!(f, "  failed: {failure}")?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tolerances_hold_at_their_edges_and_fail_beyond() {
        assert!(Tolerance::Factor(1.5).holds(1.5, 1.0));
        assert!(Tolerance::Factor(1.5).holds(1.0 / 1.5, 1.0));
        assert!(!Tolerance::Factor(1.5).holds(1.51, 1.0));
        assert!(!Tolerance::Factor(1.5).holds(0.66, 1.0));
        assert!(Tolerance::Relative(0.25).holds(0.65, 0.52));
        assert!(!Tolerance::Relative(0.25).holds(0.66, 0.52));
        assert!(Tolerance::Absolute(3.0).holds(14.0, 11.0));
        assert!(!Tolerance::Absolute(3.0).holds(7.9, 11.0));
        assert!(!Tolerance::Factor(1.5).holds(f64::NAN, 1.0));
        assert_eq!(Tolerance::of("ae_deg"), Tolerance::Absolute(3.0));
        assert_eq!(Tolerance::of("s_te_m"), Tolerance::Factor(1.5));
        assert_eq!(Tolerance::of("s_cca_at_15pct"), Tolerance::Relative(0.25));
    }

    #[test]
    fn an_uncalibrated_preset_is_refused_with_the_calibrated_ones() {
        let err = paper_rows("rig4").unwrap_err().to_string();
        assert!(err.contains("egohumans") && err.contains("egoexo"), "{err}");
    }
}
