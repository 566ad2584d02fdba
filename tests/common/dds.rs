//! Helpers of the tests that start DDS participants (`hsfm node`, `hsfm feed`, ROS 2 and
//! Cyclone DDS peers): the private network namespace they run in, child processes and the
//! ROS 2 environment.
//!
//! Network rule (DESIGN §6): every such test re-executes itself inside a private network
//! namespace that has only loopback (`unshare -n`, as root), so no DDS traffic leaves the
//! machine. Outside CI without `unshare` rights the test prints SKIPPED and passes; under CI it
//! fails.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use hsfm::bench::node::NETNS_SCRIPT;

/// Set in the re-executed test process inside the namespace.
const INSIDE: &str = "HSFM_TEST_IN_PRIVATE_NETNS";

/// Runs `test` (this binary's test of that name) inside a private loopback-only network
/// namespace. Returns true when the caller is already inside and should run the body.
pub fn enter_private_netns(test: &str) -> bool {
    if std::env::var_os(INSIDE).is_some() {
        return true;
    }
    let probe = Command::new("unshare")
        .args(["-n", "bash", "-c", NETNS_SCRIPT, "_", "true"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status();
    if !probe.is_ok_and(|s| s.success()) {
        if std::env::var_os("CI").is_some() {
            panic!(
                "cannot make a private network namespace (`unshare -n` as root, `ip` from \
                 iproute2); CI must run this test"
            );
        }
        eprintln!(
            "SKIPPED: cannot make a private network namespace (needs root for `unshare -n` and \
             `ip` from iproute2); DDS tests run only inside one"
        );
        return false;
    }
    // One namespaced test at a time per test binary: each runs a node, a feeder and peers
    // against wall-clock timeouts, and side by side on 2 cores they starve each other. A test
    // that panicked poisons nothing we need.
    static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());
    let _turn = ONE_AT_A_TIME
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    let exe = std::env::current_exe().expect("test binary path");
    let status = Command::new("unshare")
        .args(["-n", "bash", "-c", NETNS_SCRIPT, "_"])
        .arg(&exe)
        .args([test, "--exact", "--nocapture", "--test-threads=1"])
        .env(INSIDE, "1")
        .status()
        .expect("run the test inside unshare -n");
    assert!(
        status.success(),
        "the test inside the private network namespace failed ({status})"
    );
    false
}

/// A child process killed when dropped, with its stderr in a file.
pub struct Proc {
    pub name: &'static str,
    pub child: Child,
    pub stderr: PathBuf,
}

impl Proc {
    pub fn stderr_text(&self) -> String {
        std::fs::read_to_string(&self.stderr).unwrap_or_default()
    }

    /// Waits for the exit, at most `timeout`.
    pub fn wait(&mut self, timeout: Duration) -> Option<std::process::ExitStatus> {
        let t = Instant::now();
        while t.elapsed() < timeout {
            if let Ok(Some(s)) = self.child.try_wait() {
                return Some(s);
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        None
    }

    /// SIGTERM, as a user stops the node: it must exit 0 within 20 s. Returns its stderr.
    pub fn terminate(&mut self) -> String {
        let pid = self.child.id().to_string();
        let _ = std::process::Command::new("kill")
            .args(["-TERM", &pid])
            .status();
        let status = self.wait(Duration::from_secs(20));
        assert!(
            status.is_some_and(|s| s.success()),
            "{} did not exit 0 on SIGTERM within 20 s ({status:?}){}",
            self.name,
            report(&[self])
        );
        self.stderr_text()
    }

    /// Whether the process is still running.
    pub fn alive(&mut self) -> bool {
        matches!(self.child.try_wait(), Ok(None))
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Starts `cmd` with its stderr in `dir/<name>.stderr`.
pub fn spawn(dir: &Path, name: &'static str, cmd: &mut Command, stdin: bool, stdout: bool) -> Proc {
    std::fs::create_dir_all(dir).expect("scratch dir");
    let stderr = dir.join(format!("{}.stderr", name.replace([' ', '(', ')'], "_")));
    let file = std::fs::File::create(&stderr).expect("stderr file");
    cmd.stdin(if stdin { Stdio::piped() } else { Stdio::null() })
        .stdout(if stdout {
            Stdio::piped()
        } else {
            Stdio::null()
        })
        .stderr(file);
    let child = cmd.spawn().unwrap_or_else(|e| panic!("start {name}: {e}"));
    Proc {
        name,
        child,
        stderr,
    }
}

/// `hsfm ARGS` (this package's executable) in the ROS 2 environment ([`ros_env`]), stdin and
/// stdout closed, stderr in `dir/<name>.stderr`.
pub fn spawn_hsfm(dir: &Path, name: &'static str, args: &[&str]) -> Proc {
    spawn(
        dir,
        name,
        ros_env(Command::new(env!("CARGO_BIN_EXE_hsfm")).args(args)),
        false,
        false,
    )
}

/// The rclpy peer `tests/peers/rclpy_peer.py ARGS` run by `python` in the ROS 2 environment,
/// stdin and stdout piped (it prints READY, then what it was asked for; "stop" on stdin ends
/// it), stderr in `dir/<name>.stderr`.
pub fn spawn_rclpy_peer(dir: &Path, name: &'static str, python: &Path, args: &[&str]) -> Proc {
    spawn(
        dir,
        name,
        ros_env(
            Command::new(python)
                .arg(super::peer_script("rclpy_peer.py"))
                .args(args),
        ),
        true,
        true,
    )
}

/// Waits at most 60 s for a peer's first stdout line, which must be READY; otherwise panics
/// with "`failure` within 60 s" and what `procs` said.
pub fn wait_ready(rx: &std::sync::mpsc::Receiver<String>, failure: &str, procs: &[&Proc]) {
    let ready = rx.recv_timeout(Duration::from_secs(60));
    assert_eq!(
        ready.as_deref(),
        Ok("READY"),
        "{failure} within 60 s{}",
        report(procs)
    );
}

/// Everything the processes said, for failure messages.
pub fn report(procs: &[&Proc]) -> String {
    procs
        .iter()
        .map(|p| format!("\n----- {} stderr -----\n{}", p.name, p.stderr_text()))
        .collect()
}

/// The environment of every process: Fast DDS for rclpy, UDPv4 only with large socket buffers
/// (`tests/peers/fastdds_udp_large_buffers.xml`: the default 212 KB receive buffer loses
/// messages of several hundred KB, such as the body meshes at the default decimation).
pub fn ros_env(cmd: &mut Command) -> &mut Command {
    cmd.env("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
        .env(
            "FASTDDS_DEFAULT_PROFILES_FILE",
            super::peer_script("fastdds_udp_large_buffers.xml"),
        )
        .env_remove("FASTDDS_BUILTIN_TRANSPORTS")
        .env("ROS_DOMAIN_ID", "0")
        .env_remove("ROS_LOCALHOST_ONLY")
        .env_remove("ROS_AUTOMATIC_DISCOVERY_RANGE")
}

/// Lines of a child's stdout, read on a thread.
pub fn lines_of(child: &mut Child) -> std::sync::mpsc::Receiver<String> {
    use std::io::BufRead;
    let (tx, rx) = std::sync::mpsc::channel::<String>();
    let stdout = child.stdout.take().expect("piped stdout");
    std::thread::spawn(move || {
        for line in std::io::BufReader::new(stdout).lines() {
            let Ok(line) = line else { break };
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    rx
}
