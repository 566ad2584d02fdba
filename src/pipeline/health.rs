//! Input health: per camera and stream (keypoints, image, pointmaps) the messages received,
//! the rate over a sliding window and the time since the last message, on the receive clock
//! (wall time live, log time in replay). [`super::Ingest`] keeps one; `/diagnostics` reports it
//! ([`super::diagnostics`]), so a silent camera or a dead feeder is visible.

use std::collections::{BTreeMap, HashSet, VecDeque};

use super::InputTopic;

/// Rates are counted over this much receive time.
pub const RATE_WINDOW_NS: i64 = 5_000_000_000;

/// The streams of one camera, in report order.
pub const STREAMS: [&str; 3] = ["keypoints", "image", "pointmaps"];

#[derive(Debug, Clone, Default)]
struct Stream {
    /// Arrivals inside the rate window, oldest first.
    window: VecDeque<i64>,
    first_ns: Option<i64>,
    last_ns: Option<i64>,
    received: u64,
}

/// One stream's figures at a moment.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct StreamHealth {
    /// Messages received on the stream.
    pub received: u64,
    /// Messages per second over the last [`RATE_WINDOW_NS`] (or since the stream's first
    /// message, at least one second, when that is shorter).
    pub rate_hz: f64,
    /// Receive time of the stream's last message, nanoseconds (receive clock); `None` before any.
    pub last_ns: Option<i64>,
}

/// One camera's inputs at a moment.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CameraHealth {
    /// The camera id.
    pub camera: String,
    /// Keypoints, image, pointmaps ([`STREAMS`] order).
    pub streams: [StreamHealth; 3],
}

impl CameraHealth {
    /// The receive time of the camera's last message on any stream.
    pub fn last_input_ns(&self) -> Option<i64> {
        self.streams.iter().filter_map(|s| s.last_ns).max()
    }
}

/// Every camera's inputs at one moment of the receive clock.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct InputHealth {
    /// The receive clock when this was taken; `None` before anything happened.
    pub now_ns: Option<i64>,
    /// The first receive time seen (the start of the run).
    pub started_ns: Option<i64>,
    /// A camera without input for longer than this is stale (the camera timeout).
    pub stale_after_ns: i64,
    /// In rig order.
    pub cameras: Vec<CameraHealth>,
}

impl InputHealth {
    /// How long `camera` has been without input (since the start when it never sent any);
    /// `None` before the clock started or for an unknown camera.
    pub fn silence_ns(&self, camera: &CameraHealth) -> Option<i64> {
        let now = self.now_ns?;
        let since = camera.last_input_ns().or(self.started_ns)?;
        Some(now.saturating_sub(since).max(0))
    }

    /// Whether `camera` has been without input for longer than the camera timeout.
    pub fn is_stale(&self, camera: &CameraHealth) -> bool {
        self.silence_ns(camera)
            .is_some_and(|s| s > self.stale_after_ns)
    }
}

/// Cameras outside the rig that the monitor also tracks (the first seen); later ones are
/// not listed (their messages are dropped as `unknown_camera` and counted there).
pub const MAX_EXTRA_CAMERAS: usize = 8;

/// Counts arrivals per camera and stream.
#[derive(Debug, Clone)]
pub struct InputMonitor {
    cameras: Vec<String>,
    /// `cameras` as a set (a lookup per message, whatever the number of cameras).
    known: HashSet<String>,
    /// Cameras of the rig (the first `rig` of `cameras`).
    rig: usize,
    streams: BTreeMap<(String, usize), Stream>,
    started_ns: Option<i64>,
    now_ns: Option<i64>,
    stale_after_ns: i64,
}

impl InputMonitor {
    /// A monitor of the rig's `cameras` (in rig order); a camera is stale after `stale_after_ns`
    /// nanoseconds without input (the camera timeout).
    pub fn new(cameras: Vec<String>, stale_after_ns: i64) -> Self {
        let known = cameras.iter().cloned().collect();
        Self {
            rig: cameras.len(),
            known,
            cameras,
            streams: BTreeMap::new(),
            started_ns: None,
            now_ns: None,
            stale_after_ns,
        }
    }

    /// Advances the clock (it never goes back).
    pub fn tick(&mut self, now_ns: i64) {
        self.started_ns.get_or_insert(now_ns);
        self.now_ns = Some(self.now_ns.map_or(now_ns, |t| t.max(now_ns)));
        let cut = self.now_ns.unwrap_or(now_ns).saturating_sub(RATE_WINDOW_NS);
        for s in self.streams.values_mut() {
            while s.window.front().is_some_and(|t| *t <= cut) {
                s.window.pop_front();
            }
        }
    }

    /// The latest receive time seen.
    pub fn now_ns(&self) -> Option<i64> {
        self.now_ns
    }

    /// A message arrived on `topic` (valid or not: the camera is alive either way). Topics
    /// that are not a camera's input are ignored.
    pub fn record(&mut self, topic: &str, now_ns: i64) {
        self.tick(now_ns);
        let (camera, k) = match InputTopic::parse(topic) {
            Some(InputTopic::Keypoints { camera_id }) => (camera_id, 0),
            Some(InputTopic::Image { camera_id }) => (camera_id, 1),
            Some(InputTopic::Pointmaps { camera_id }) => (camera_id, 2),
            None => return,
        };
        if !self.known.contains(&camera) {
            if self.cameras.len() >= self.rig + MAX_EXTRA_CAMERAS {
                return;
            }
            self.known.insert(camera.clone());
            self.cameras.push(camera.clone());
        }
        let s = self.streams.entry((camera, k)).or_default();
        s.received += 1;
        s.first_ns.get_or_insert(now_ns);
        s.last_ns = Some(now_ns);
        s.window.push_back(now_ns);
    }

    /// The figures at the latest receive time seen.
    pub fn snapshot(&self) -> InputHealth {
        let now = self.now_ns;
        let cameras = self
            .cameras
            .iter()
            .map(|cam| {
                let mut streams: [StreamHealth; 3] = Default::default();
                for (k, out) in streams.iter_mut().enumerate() {
                    if let Some(s) = self.streams.get(&(cam.clone(), k)) {
                        let span_ns = match (now, s.first_ns) {
                            (Some(now), Some(first)) => now
                                .saturating_sub(first)
                                .clamp(1_000_000_000, RATE_WINDOW_NS),
                            _ => RATE_WINDOW_NS,
                        };
                        *out = StreamHealth {
                            received: s.received,
                            rate_hz: s.window.len() as f64 / (span_ns as f64 * 1e-9),
                            last_ns: s.last_ns,
                        };
                    }
                }
                CameraHealth {
                    camera: cam.clone(),
                    streams,
                }
            })
            .collect();
        InputHealth {
            now_ns: now,
            started_ns: self.started_ns,
            stale_after_ns: self.stale_after_ns,
            cameras,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const S: i64 = 1_000_000_000;

    #[test]
    fn rates_staleness_and_recovery() {
        let mut m = InputMonitor::new(vec!["a".into(), "b".into()], S / 2);
        for k in 0..100 {
            let t = k * S / 10;
            m.record("/a/keypoints", t);
            if k < 50 {
                m.record("/b/keypoints", t);
            }
            if k % 10 == 0 {
                m.record("/a/image", t);
            }
        }
        m.record("/ground_truth/rig", 10 * S);
        let h = m.snapshot();
        assert_eq!(h.cameras.len(), 2, "only camera topics count");
        let (a, b) = (&h.cameras[0], &h.cameras[1]);
        assert!((a.streams[0].rate_hz - 10.0).abs() < 0.3, "{a:?}");
        assert!((a.streams[1].rate_hz - 1.0).abs() < 0.3, "{a:?}");
        assert_eq!(a.streams[2].received, 0);
        assert!(!h.is_stale(a));
        // b went quiet at 4.9 s: at 10 s its window is empty and it is stale.
        assert_eq!(b.streams[0].received, 50);
        assert_eq!(b.streams[0].rate_hz, 0.0);
        assert!(h.is_stale(b));
        assert_eq!(h.silence_ns(b), Some(10 * S - 49 * S / 10));
        m.record("/b/keypoints", 10 * S);
        assert!(!m.snapshot().is_stale(&m.snapshot().cameras[1]));
    }

    #[test]
    fn a_camera_never_heard_is_stale_after_the_timeout_from_the_start() {
        let mut m = InputMonitor::new(vec!["a".into()], S / 2);
        m.tick(0);
        let h = m.snapshot();
        assert!(!h.is_stale(&h.cameras[0]));
        m.tick(S);
        let h = m.snapshot();
        assert!(h.is_stale(&h.cameras[0]));
        assert_eq!(h.cameras[0].last_input_ns(), None);
    }
}
