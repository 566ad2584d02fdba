//! Helpers shared by the peer tests (tests that compare against Python packages from PyPI,
//! installed into `tests/.venv` by `bash tests/run.sh`).
//!
//! Use from a test file with `mod common;`.

#![allow(dead_code, reason = "each test binary uses its own subset")]
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "test helpers fail their test by panicking"
)]

use std::path::{Path, PathBuf};

pub mod dds;

/// The Python interpreter of the peer venv, or `None` when the test should be skipped.
///
/// Lookup: the `HSFM_PEER_PYTHON` environment variable (set by `tests/run.sh`); else
/// `tests/.venv/bin/python` when it exists; else, under CI (env `CI` set), a panic, because CI
/// must run every peer test; else a loud `SKIPPED` line on stderr and `None`.
pub fn peer_python() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("HSFM_PEER_PYTHON") {
        let p = PathBuf::from(p);
        assert!(
            p.exists(),
            "HSFM_PEER_PYTHON={} does not exist; run `bash tests/run.sh`",
            p.display()
        );
        return Some(p);
    }
    let venv = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/.venv/bin/python");
    if venv.exists() {
        return Some(venv);
    }
    if std::env::var_os("CI").is_some() {
        panic!(
            "peer venv missing ({}) and HSFM_PEER_PYTHON unset: run `bash tests/run.sh`, \
             which creates it",
            venv.display()
        );
    }
    eprintln!("SKIPPED: peer venv missing, run bash tests/run.sh");
    None
}

/// Path of a peer script in `tests/peers/`.
pub fn peer_script(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/peers")
        .join(name)
}

/// A fresh file path under the system temp folder, unique to this process and `tag`.
pub fn temp_path(tag: &str, ext: &str) -> PathBuf {
    use std::sync::atomic::{AtomicU64, Ordering};
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    std::env::temp_dir().join(format!("hsfm-{tag}-{}-{n}.{ext}", std::process::id()))
}

/// A scratch folder `CARGO_TARGET_TMPDIR/<name>`, created.
pub fn scratch_dir(name: impl AsRef<Path>) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(name);
    std::fs::create_dir_all(&dir).expect("scratch dir");
    dir
}

/// The live tests' rig: rig4 at 64×36 pointmaps and 10 fps (every DDS message far below 1 MB),
/// `seconds` long with pointmaps every `pointmap_every_s` (0: only at the start).
pub fn small_rig4(seconds: f64, pointmap_every_s: f64) -> hsfm::sim::SimConfig {
    let mut config = hsfm::sim::SimConfig::preset("rig4").expect("preset");
    config.pointmap_size = hsfm::sim::PointmapSize::Fixed {
        width: 64,
        height: 36,
    };
    config.seconds = seconds;
    config.fps = 10.0;
    config.pointmap_every_s = pointmap_every_s;
    config
}

/// Records `config` (simulation seed 5) into the input bag `path`.
pub fn record(
    config: hsfm::sim::SimConfig,
    model: &hsfm::body::BodyModel,
    path: &Path,
) -> hsfm::simbag::RecordSummary {
    hsfm::simbag::record_simulation(config, model, 5, path, |_, _| {}).expect("record")
}

/// Runs `python script args...` and returns its stdout; panics with its stderr on failure.
pub fn run_peer(python: &Path, script: &Path, args: &[&std::ffi::OsStr]) -> String {
    let out = std::process::Command::new(python)
        .arg(script)
        .args(args)
        .output()
        .unwrap_or_else(|e| panic!("start {}: {e}", python.display()));
    assert!(
        out.status.success(),
        "{} {} failed ({}):\n{}",
        python.display(),
        script.display(),
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).expect("peer output is UTF-8")
}

/// Copies the bag `input` into a new bag at `output`, every topic with its schema: `keep` sees
/// each message and gives the log time to write it at (its publish time too), or `None` to
/// leave it out. Returns the writer, not finished (the caller may append), and the number of
/// messages left out.
pub fn copy_bag(
    input: &Path,
    output: &Path,
    mut keep: impl FnMut(&hsfm::bag::BagMessage) -> Option<u64>,
) -> (hsfm::bag::BagWriter, usize) {
    let mut reader = hsfm::bag::BagReader::open(input).expect("open the input bag");
    assert!(reader.preload_summary(), "the input bag has a summary");
    let mut w = hsfm::bag::BagWriter::create(output).expect("create the output bag");
    for c in reader.channels() {
        w.add_topic(
            &c.topic,
            &c.schema_name,
            &c.schema_data,
            hsfm::bag::Qos::default(),
        )
        .expect("topic");
    }
    let mut left_out = 0;
    for m in reader {
        let m = m.expect("intact input bag");
        match keep(&m) {
            Some(t) => w
                .write_cdr(m.topic(), m.schema_name(), &m.data, t, t)
                .expect("write"),
            None => left_out += 1,
        }
    }
    (w, left_out)
}
