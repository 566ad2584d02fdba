//! The synchroniser (message_filters semantics): per-camera keypoints and images grouped into
//! one [`Frame`] per exposure stamp (exact, or approximate within a slop), bounded queues, a
//! per-camera timeout; pointmaps grouped by their own stamp and attached to the next frame.
//!
//! Degradation (DESIGN §2): a frame a camera never completes is emitted after the camera
//! timeout with the cameras it has; such a frame also takes a pointmap group that is not
//! complete yet but already holds every directed pair among the cameras present (a dead
//! camera's pairs are not waited for). A pair refused upstream of the synchroniser (an
//! invalid message, [`Synchroniser::refuse_pointmap`]) counts as arrived, so its group still
//! completes without it.
//!
//! Two transports: a frame whose keypoints are all in while its own stamp's pointmap group
//! is still arriving (some pairs in, pointmaps over iceoryx2 and keypoints over DDS, sent
//! together) waits up to `pointmap_hold_ns` for the rest, so that it is solved with them as a
//! replay of the same messages would; after the hold it goes without, and the group attaches
//! to a later frame.
//!
//! It is sans-io and clock-agnostic: every call takes `now_ns` (the receive clock: wall time
//! live, log time in replay), so replay is deterministic.

use std::collections::{BTreeMap, HashMap, HashSet};

use crate::observation::{CameraObservation, Frame, PairPointmap, RgbImage};

/// How stamps are matched across cameras.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SyncPolicy {
    /// Equal stamps only.
    Exact,
    /// Stamps within `slop_ns` of a frame's first stamp join it.
    Approximate {
        /// Largest stamp difference to the frame's first stamp, nanoseconds (≥ 0).
        slop_ns: i64,
    },
}

/// Synchroniser settings.
#[derive(Debug, Clone, PartialEq)]
pub struct SyncConfig {
    /// The expected cameras, in the rig's order (the first is the reference camera).
    pub cameras: Vec<String>,
    /// How stamps are matched across cameras.
    pub policy: SyncPolicy,
    /// A frame is emitted this long (receive clock) after its first message even if cameras
    /// are missing.
    pub camera_timeout_ns: i64,
    /// A pointmap group is complete with every directed pair of the expected cameras, or
    /// this long after its first pair.
    pub pointmap_timeout_ns: i64,
    /// A complete frame whose own stamp's pointmap group has begun to arrive waits at most
    /// this long (receive clock, from when it became complete) for the rest of the group.
    pub pointmap_hold_ns: i64,
    /// At most this many frames wait; the oldest is emitted early when another arrives.
    pub queue_size: usize,
    /// Whether a frame waits for every camera's image as well as its keypoints.
    pub require_images: bool,
}

impl SyncConfig {
    /// Exact stamps, 0.5 s camera timeout, 10 s pointmap timeout, 0.1 s pointmap hold, 16
    /// frames queued.
    pub fn new(cameras: Vec<String>) -> Self {
        Self {
            cameras,
            policy: SyncPolicy::Exact,
            camera_timeout_ns: 500_000_000,
            pointmap_timeout_ns: 10_000_000_000,
            pointmap_hold_ns: 100_000_000,
            queue_size: 16,
            require_images: false,
        }
    }
}

/// Why an input was not used.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum DropReason {
    /// Its stamp is not newer than a frame already emitted.
    Late,
    /// A camera outside the configured set.
    UnknownCamera,
    /// A second message of one camera for one frame (or pair for one group).
    Duplicate,
    /// A frame emitted with no keypoints at all (images only).
    NoKeypoints,
    /// A pointmap group superseded by a newer complete one before any frame took it.
    Superseded,
}

impl DropReason {
    /// The reason's name in counters and diagnostics (`late`, `unknown_camera`, …).
    pub fn as_str(&self) -> &'static str {
        match self {
            DropReason::Late => "late",
            DropReason::UnknownCamera => "unknown_camera",
            DropReason::Duplicate => "duplicate",
            DropReason::NoKeypoints => "no_keypoints",
            DropReason::Superseded => "superseded",
        }
    }

    /// What the reason means, for messages.
    pub fn explain(&self) -> &'static str {
        match self {
            DropReason::Late => "late (its stamp is not newer than a frame already emitted)",
            DropReason::UnknownCamera => "its camera is not one of the configured cameras",
            DropReason::Duplicate => "a second message of its camera (or pair) for one stamp",
            DropReason::NoKeypoints => "a frame with images but no keypoints",
            DropReason::Superseded => "a pointmap group superseded by a newer complete one",
        }
    }
}

/// One synchronised timestamp.
#[derive(Debug, Clone, PartialEq)]
pub struct SyncedFrame {
    /// The cameras' observations and the pointmaps attached, in rig order.
    pub frame: Frame,
    /// Expected cameras whose keypoints did not arrive in time.
    pub missing_cameras: Vec<String>,
    /// Stamp of the pointmap group attached, if any (it may be older than the frame).
    pub pointmaps_stamp_ns: Option<i64>,
    /// Whether the frame was complete (every expected camera) when emitted.
    pub complete: bool,
}

#[derive(Debug, Clone)]
struct PendingFrame {
    stamp_ns: i64,
    first_arrival_ns: i64,
    /// When its last expected input arrived (the pointmap hold counts from here).
    complete_ns: Option<i64>,
    keypoints: BTreeMap<usize, CameraObservation>,
    images: BTreeMap<usize, RgbImage>,
}

#[derive(Debug, Clone)]
struct PendingPointmaps {
    first_arrival_ns: i64,
    pairs: Vec<PairPointmap>,
    /// Directed pairs arrived, valid (in `pairs`) or refused (they count towards
    /// completeness): a lookup per pair, whatever the number of cameras.
    arrived: HashSet<(String, String)>,
}

impl PendingPointmaps {
    fn has(&self, i: &str, j: &str) -> bool {
        self.arrived.contains(&(i.to_string(), j.to_string()))
    }

    /// Directed pairs arrived (valid or refused), each counted once.
    fn arrived(&self) -> usize {
        self.arrived.len()
    }
}

/// The synchroniser.
#[derive(Debug, Clone)]
pub struct Synchroniser {
    config: SyncConfig,
    pending: Vec<PendingFrame>,
    pointmap_groups: BTreeMap<i64, PendingPointmaps>,
    /// A complete pointmap group waiting for the next frame.
    ready_pointmaps: Option<(i64, Vec<PairPointmap>)>,
    last_emitted_ns: Option<i64>,
    drops: BTreeMap<DropReason, u64>,
    /// Per camera: frames emitted without it.
    missed: Vec<u64>,
    /// Camera id → its place in the rig order.
    index: HashMap<String, usize>,
}

impl Synchroniser {
    /// A synchroniser for `config`, with nothing pending.
    pub fn new(config: SyncConfig) -> Self {
        let n = config.cameras.len();
        let mut index = HashMap::with_capacity(n);
        for (k, c) in config.cameras.iter().enumerate() {
            index.entry(c.clone()).or_insert(k);
        }
        Self {
            index,
            config,
            pending: Vec::new(),
            pointmap_groups: BTreeMap::new(),
            ready_pointmaps: None,
            last_emitted_ns: None,
            drops: BTreeMap::new(),
            missed: vec![0; n],
        }
    }

    /// The settings.
    pub fn config(&self) -> &SyncConfig {
        &self.config
    }

    /// Inputs dropped so far, by reason.
    pub fn drops(&self) -> &BTreeMap<DropReason, u64> {
        &self.drops
    }

    /// Per expected camera, the number of frames emitted without its keypoints.
    pub fn missed_per_camera(&self) -> impl Iterator<Item = (&str, u64)> {
        self.config
            .cameras
            .iter()
            .map(String::as_str)
            .zip(self.missed.iter().copied())
    }

    /// Frames waiting.
    pub fn pending_frames(&self) -> usize {
        self.pending.len()
    }

    fn drop_input(&mut self, reason: DropReason) {
        *self.drops.entry(reason).or_default() += 1;
    }

    fn camera_index(&self, id: &str) -> Option<usize> {
        self.index.get(id).copied()
    }

    fn matches(&self, a: i64, b: i64) -> bool {
        match self.config.policy {
            SyncPolicy::Exact => a == b,
            SyncPolicy::Approximate { slop_ns } => (a - b).abs() <= slop_ns,
        }
    }

    fn is_late(&self, stamp_ns: i64) -> bool {
        self.last_emitted_ns.is_some_and(|last| stamp_ns <= last)
    }

    /// The pending frame a camera's message at `stamp_ns` joins (created when none matches);
    /// `None` when the stamp is late.
    fn frame_for(
        &mut self,
        stamp_ns: i64,
        now_ns: i64,
        out: &mut Vec<SyncedFrame>,
    ) -> Option<usize> {
        if let Some(k) = self
            .pending
            .iter()
            .position(|f| self.matches(f.stamp_ns, stamp_ns))
        {
            return Some(k);
        }
        if self.is_late(stamp_ns) {
            self.drop_input(DropReason::Late);
            return None;
        }
        while self.pending.len() >= self.config.queue_size.max(1) {
            self.emit_oldest(out);
        }
        let frame = PendingFrame {
            stamp_ns,
            first_arrival_ns: now_ns,
            complete_ns: None,
            keypoints: BTreeMap::new(),
            images: BTreeMap::new(),
        };
        let at = self.pending.partition_point(|f| f.stamp_ns < stamp_ns);
        self.pending.insert(at, frame);
        Some(at)
    }

    /// One camera's keypoints. Returns the frames this completes (and older ones it forces out).
    pub fn push_keypoints(
        &mut self,
        stamp_ns: i64,
        obs: CameraObservation,
        now_ns: i64,
    ) -> Vec<SyncedFrame> {
        let mut out = Vec::new();
        let Some(c) = self.camera_index(&obs.camera_id) else {
            self.drop_input(DropReason::UnknownCamera);
            return out;
        };
        self.ready_groups(now_ns);
        let Some(k) = self.frame_for(stamp_ns, now_ns, &mut out) else {
            return out;
        };
        match self.pending[k].keypoints.entry(c) {
            std::collections::btree_map::Entry::Occupied(_) => {
                self.drop_input(DropReason::Duplicate)
            }
            std::collections::btree_map::Entry::Vacant(slot) => {
                slot.insert(obs);
            }
        }
        self.emit_complete(now_ns, &mut out);
        out
    }

    /// One camera's image.
    pub fn push_image(
        &mut self,
        stamp_ns: i64,
        camera_id: &str,
        image: RgbImage,
        now_ns: i64,
    ) -> Vec<SyncedFrame> {
        let mut out = Vec::new();
        let Some(c) = self.camera_index(camera_id) else {
            self.drop_input(DropReason::UnknownCamera);
            return out;
        };
        self.ready_groups(now_ns);
        let Some(k) = self.frame_for(stamp_ns, now_ns, &mut out) else {
            return out;
        };
        match self.pending[k].images.entry(c) {
            std::collections::btree_map::Entry::Occupied(_) => {
                self.drop_input(DropReason::Duplicate)
            }
            std::collections::btree_map::Entry::Vacant(slot) => {
                slot.insert(image);
            }
        }
        self.emit_complete(now_ns, &mut out);
        out
    }

    /// One directed pair's pointmap.
    pub fn push_pointmap(
        &mut self,
        stamp_ns: i64,
        pair: PairPointmap,
        now_ns: i64,
    ) -> Vec<SyncedFrame> {
        let mut out = Vec::new();
        if self.camera_index(&pair.camera_i).is_none()
            || self.camera_index(&pair.camera_j).is_none()
        {
            self.drop_input(DropReason::UnknownCamera);
            return out;
        }
        let group = self.group_for(stamp_ns, now_ns);
        let key = (pair.camera_i.clone(), pair.camera_j.clone());
        if group
            .pairs
            .iter()
            .any(|p| p.camera_i == key.0 && p.camera_j == key.1)
        {
            self.drop_input(DropReason::Duplicate);
        } else {
            group.arrived.insert(key);
            group.pairs.push(pair);
        }
        self.ready_groups(now_ns);
        self.emit_complete(now_ns, &mut out);
        out
    }

    /// A directed pair whose message was refused (counted by the caller): its group completes
    /// without it instead of waiting for the pointmap timeout. Unknown cameras are ignored.
    pub fn refuse_pointmap(
        &mut self,
        stamp_ns: i64,
        camera_i: &str,
        camera_j: &str,
        now_ns: i64,
    ) -> Vec<SyncedFrame> {
        let mut out = Vec::new();
        if self.camera_index(camera_i).is_none() || self.camera_index(camera_j).is_none() {
            return out;
        }
        let group = self.group_for(stamp_ns, now_ns);
        group
            .arrived
            .insert((camera_i.to_string(), camera_j.to_string()));
        self.ready_groups(now_ns);
        self.emit_complete(now_ns, &mut out);
        out
    }

    /// The pending pointmap group a pair stamped `stamp_ns` joins (created when none matches).
    fn group_for(&mut self, stamp_ns: i64, now_ns: i64) -> &mut PendingPointmaps {
        let key = self
            .pointmap_groups
            .keys()
            .copied()
            .find(|&s| self.matches(s, stamp_ns))
            .unwrap_or(stamp_ns);
        self.pointmap_groups
            .entry(key)
            .or_insert_with(|| PendingPointmaps {
                first_arrival_ns: now_ns,
                pairs: Vec::new(),
                arrived: HashSet::new(),
            })
    }

    /// Emits what the clock has released: frames past their camera timeout, pointmap groups
    /// past theirs.
    pub fn poll(&mut self, now_ns: i64) -> Vec<SyncedFrame> {
        let mut out = Vec::new();
        self.ready_groups(now_ns);
        // Holds that have run out.
        self.emit_complete(now_ns, &mut out);
        while self
            .pending
            .first()
            .is_some_and(|f| now_ns - f.first_arrival_ns >= self.config.camera_timeout_ns)
        {
            self.emit_oldest(&mut out);
        }
        out
    }

    /// End of input: every pending frame, oldest first, with what it has.
    pub fn flush(&mut self) -> Vec<SyncedFrame> {
        let mut out = Vec::new();
        self.ready_groups(i64::MAX);
        while !self.pending.is_empty() {
            self.emit_oldest(&mut out);
        }
        out
    }

    fn expected_pairs(&self) -> usize {
        let n = self.config.cameras.len();
        n * n.saturating_sub(1)
    }

    /// Moves complete or timed-out pointmap groups to `ready_pointmaps` (the newest wins).
    fn ready_groups(&mut self, now_ns: i64) {
        let expected = self.expected_pairs();
        let timeout = self.config.pointmap_timeout_ns;
        let ready: Vec<i64> = self
            .pointmap_groups
            .iter()
            .filter(|(_, g)| {
                g.arrived() >= expected || now_ns.saturating_sub(g.first_arrival_ns) >= timeout
            })
            .map(|(s, _)| *s)
            .collect();
        for stamp in ready {
            if let Some(group) = self.pointmap_groups.remove(&stamp) {
                if group.pairs.is_empty() {
                    // Every pair was refused: nothing to attach.
                    continue;
                }
                match &self.ready_pointmaps {
                    Some((s, _)) if *s > stamp => {
                        self.drop_input(DropReason::Superseded);
                        continue;
                    }
                    Some(_) => self.drop_input(DropReason::Superseded),
                    None => {}
                }
                self.ready_pointmaps = Some((stamp, group.pairs));
            }
        }
    }

    fn is_complete(&self, f: &PendingFrame) -> bool {
        let n = self.config.cameras.len();
        f.keypoints.len() == n && (!self.config.require_images || f.images.len() == n)
    }

    /// Whether a complete frame still waits for its own stamp's pointmap group, which has
    /// begun to arrive (a group in `pointmap_groups` is neither complete nor timed out).
    fn holds(&self, f: &PendingFrame, now_ns: i64) -> bool {
        let since = f.complete_ns.unwrap_or(now_ns);
        now_ns.saturating_sub(since) < self.config.pointmap_hold_ns
            && self
                .pointmap_groups
                .keys()
                .any(|&s| self.matches(s, f.stamp_ns))
    }

    /// Emits the newest complete frame that is not held for its pointmaps and every older one
    /// (message_filters drops those; we solve them with what they have).
    fn emit_complete(&mut self, now_ns: i64, out: &mut Vec<SyncedFrame>) {
        let complete: Vec<bool> = self.pending.iter().map(|f| self.is_complete(f)).collect();
        for (f, &c) in self.pending.iter_mut().zip(&complete) {
            if c && f.complete_ns.is_none() {
                f.complete_ns = Some(now_ns);
            }
        }
        if let Some(k) = (0..self.pending.len())
            .rev()
            .find(|&k| complete[k] && !self.holds(&self.pending[k], now_ns))
        {
            for _ in 0..=k {
                self.emit_oldest(out);
            }
        }
    }

    fn emit_oldest(&mut self, out: &mut Vec<SyncedFrame>) {
        if self.pending.is_empty() {
            return;
        }
        let f = self.pending.remove(0);
        self.last_emitted_ns = Some(
            self.last_emitted_ns
                .map_or(f.stamp_ns, |l| l.max(f.stamp_ns)),
        );
        if f.keypoints.is_empty() {
            self.drop_input(DropReason::NoKeypoints);
            return;
        }
        let complete = self.is_complete(&f);
        let mut missing_cameras = Vec::new();
        for (c, id) in self.config.cameras.iter().enumerate() {
            if !f.keypoints.contains_key(&c) {
                missing_cameras.push(id.clone());
                self.missed[c] += 1;
            }
        }
        let mut images = f.images;
        let cameras: Vec<CameraObservation> = f
            .keypoints
            .into_iter()
            .map(|(c, mut obs)| {
                if let Some(img) = images.remove(&c) {
                    obs.image = Some(img);
                }
                obs
            })
            .collect();
        // A pointmap group attaches to the first frame emitted after it is ready; a group
        // stamped later than this frame waits for a frame at or after its own stamp.
        let attach = match &self.ready_pointmaps {
            Some((s, _)) => *s <= f.stamp_ns || self.matches(*s, f.stamp_ns),
            None => false,
        };
        let (pointmaps_stamp_ns, pointmaps) = if attach {
            match self.ready_pointmaps.take() {
                Some((s, p)) => (Some(s), p),
                None => (None, Vec::new()),
            }
        } else if !complete {
            // A camera timed out: a pending group with every pair among the cameras present
            // (the newest such, not later than this frame) is complete enough for this frame.
            let present: Vec<&str> = cameras.iter().map(|c| c.camera_id.as_str()).collect();
            let covering = self
                .pointmap_groups
                .iter()
                .rev()
                .find(|(&s, g)| {
                    (s <= f.stamp_ns || self.matches(s, f.stamp_ns))
                        && !g.pairs.is_empty()
                        && present.len() >= 2
                        && present
                            .iter()
                            .all(|i| present.iter().all(|j| i == j || g.has(i, j)))
                })
                .map(|(&s, _)| s);
            match covering.and_then(|s| self.pointmap_groups.remove(&s).map(|g| (s, g))) {
                Some((s, g)) => (Some(s), g.pairs),
                None => (None, Vec::new()),
            }
        } else {
            (None, Vec::new())
        };
        out.push(SyncedFrame {
            frame: Frame {
                stamp_ns: f.stamp_ns,
                cameras,
                pointmaps,
            },
            missing_cameras,
            pointmaps_stamp_ns,
            complete,
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cams(n: usize) -> Vec<String> {
        (0..n).map(|c| format!("cam{c}")).collect()
    }

    fn obs(c: usize) -> CameraObservation {
        CameraObservation {
            camera_id: format!("cam{c}"),
            width: 64,
            height: 48,
            people: Vec::new(),
            image: None,
        }
    }

    fn pair(i: usize, j: usize) -> PairPointmap {
        PairPointmap {
            camera_i: format!("cam{i}"),
            camera_j: format!("cam{j}"),
            width: 1,
            height: 1,
            crop: [1.0, 1.0, 0.0, 0.0],
            pts_i: vec![0.0; 3],
            pts_j: vec![0.0; 3],
            conf_i: vec![1.0],
            conf_j: vec![1.0],
        }
    }

    const MS: i64 = 1_000_000;

    #[test]
    fn exact_frame_completes_when_every_camera_arrives() {
        let mut s = Synchroniser::new(SyncConfig::new(cams(3)));
        assert!(s.push_keypoints(100, obs(0), 0).is_empty());
        assert!(s.push_keypoints(100, obs(2), 1).is_empty());
        // Another stamp does not join it under the exact policy.
        assert!(s.push_keypoints(101, obs(1), 2).is_empty());
        let out = s.push_keypoints(100, obs(1), 3);
        assert_eq!(out.len(), 1);
        assert!(out[0].complete);
        assert_eq!(out[0].frame.stamp_ns, 100);
        let ids: Vec<&str> = out[0]
            .frame
            .cameras
            .iter()
            .map(|c| c.camera_id.as_str())
            .collect();
        assert_eq!(
            ids,
            ["cam0", "cam1", "cam2"],
            "rig order, not arrival order"
        );
        assert_eq!(s.pending_frames(), 1);
    }

    #[test]
    fn approximate_joins_within_slop_only() {
        let mut config = SyncConfig::new(cams(2));
        config.policy = SyncPolicy::Approximate { slop_ns: 5 * MS };
        let mut s = Synchroniser::new(config);
        s.push_keypoints(1000 * MS, obs(0), 0);
        let out = s.push_keypoints(1004 * MS, obs(1), 1);
        assert_eq!(out.len(), 1);
        assert_eq!(out[0].frame.cameras.len(), 2);
        s.push_keypoints(2000 * MS, obs(0), 2);
        assert!(
            s.push_keypoints(2006 * MS, obs(1), 3).is_empty(),
            "outside the slop"
        );
        assert_eq!(s.pending_frames(), 2);
    }

    #[test]
    fn timeout_emits_with_what_is_valid_and_counts_the_missing_camera() {
        let mut s = Synchroniser::new(SyncConfig::new(cams(3)));
        s.push_keypoints(100, obs(0), 0);
        s.push_keypoints(100, obs(1), 10 * MS);
        assert!(s.poll(400 * MS).is_empty());
        let out = s.poll(500 * MS);
        assert_eq!(out.len(), 1);
        assert!(!out[0].complete);
        assert_eq!(out[0].missing_cameras, ["cam2"]);
        assert_eq!(out[0].frame.cameras.len(), 2);
        let missed: Vec<(&str, u64)> = s.missed_per_camera().collect();
        assert_eq!(missed, [("cam0", 0), ("cam1", 0), ("cam2", 1)]);
        // The late camera's message is dropped, not solved twice.
        assert!(s.push_keypoints(100, obs(2), 600 * MS).is_empty());
        assert_eq!(s.drops().get(&DropReason::Late), Some(&1));
    }

    #[test]
    fn a_newer_complete_frame_releases_older_incomplete_ones_in_order() {
        let mut s = Synchroniser::new(SyncConfig::new(cams(2)));
        s.push_keypoints(100, obs(0), 0);
        s.push_keypoints(200, obs(0), 1);
        let out = s.push_keypoints(200, obs(1), 2);
        let stamps: Vec<i64> = out.iter().map(|f| f.frame.stamp_ns).collect();
        assert_eq!(stamps, [100, 200]);
        assert!(!out[0].complete && out[1].complete);
    }

    #[test]
    fn bounded_queue_forces_the_oldest_out() {
        let mut config = SyncConfig::new(cams(2));
        config.queue_size = 3;
        let mut s = Synchroniser::new(config);
        let mut emitted = Vec::new();
        for k in 0..10 {
            emitted.extend(s.push_keypoints(k, obs(0), k));
            assert!(s.pending_frames() <= 3);
        }
        let stamps: Vec<i64> = emitted.iter().map(|f| f.frame.stamp_ns).collect();
        assert_eq!(stamps, (0..7).collect::<Vec<i64>>());
        assert_eq!(s.flush().len(), 3);
    }

    #[test]
    fn duplicates_and_unknown_cameras_are_counted() {
        let mut s = Synchroniser::new(SyncConfig::new(cams(2)));
        s.push_keypoints(100, obs(0), 0);
        s.push_keypoints(100, obs(0), 1);
        s.push_keypoints(100, obs(7), 2);
        assert_eq!(s.drops().get(&DropReason::Duplicate), Some(&1));
        assert_eq!(s.drops().get(&DropReason::UnknownCamera), Some(&1));
    }

    #[test]
    fn pointmaps_attach_to_the_frame_once_the_group_is_complete() {
        let mut s = Synchroniser::new(SyncConfig::new(cams(2)));
        s.push_pointmap(100, pair(0, 1), 0);
        s.push_pointmap(100, pair(1, 0), 1);
        s.push_keypoints(100, obs(0), 2);
        let out = s.push_keypoints(100, obs(1), 3);
        assert_eq!(out[0].frame.pointmaps.len(), 2);
        assert_eq!(out[0].pointmaps_stamp_ns, Some(100));
        // Consumed: the next frame has none.
        s.push_keypoints(200, obs(0), 4);
        let out = s.push_keypoints(200, obs(1), 5);
        assert!(out[0].frame.pointmaps.is_empty());
    }

    #[test]
    fn late_pointmaps_attach_to_the_next_frame_and_incomplete_groups_wait_for_their_timeout() {
        let mut config = SyncConfig::new(cams(3));
        config.pointmap_timeout_ns = 1000 * MS;
        let mut s = Synchroniser::new(config);
        // Four of six pairs computed for stamp 100, arriving after its frame was solved.
        for c in 0..3 {
            s.push_keypoints(100, obs(c), 0);
        }
        for (i, j) in [(0, 1), (1, 0), (0, 2), (2, 0)] {
            s.push_pointmap(100, pair(i, j), 10 * MS);
        }
        for c in 0..3 {
            s.push_keypoints(200, obs(c), 20 * MS);
        }
        let out: Vec<SyncedFrame> = (0..3)
            .flat_map(|c| s.push_keypoints(300, obs(c), 500 * MS))
            .collect();
        assert_eq!(out.len(), 1);
        assert!(
            out[0].frame.pointmaps.is_empty(),
            "the group is incomplete until its timeout"
        );
        assert!(s.poll(1500 * MS).is_empty());
        let out: Vec<SyncedFrame> = (0..3)
            .flat_map(|c| s.push_keypoints(400, obs(c), 1600 * MS))
            .collect();
        assert_eq!(out[0].frame.pointmaps.len(), 4);
        assert_eq!(out[0].pointmaps_stamp_ns, Some(100));
    }

    #[test]
    fn a_complete_frame_waits_for_its_own_pointmaps_in_flight_then_goes_without() {
        // Pointmaps and keypoints of one stamp sent together over two transports: the
        // keypoints overtake the last pair.
        let mut s = Synchroniser::new(SyncConfig::new(cams(2)));
        s.push_pointmap(100, pair(0, 1), 0);
        assert!(s.push_keypoints(100, obs(0), MS).is_empty());
        assert!(s.push_keypoints(100, obs(1), 2 * MS).is_empty(), "held");
        assert!(s.poll(50 * MS).is_empty(), "still held");
        let out = s.push_pointmap(100, pair(1, 0), 60 * MS);
        assert_eq!(out.len(), 1);
        assert_eq!(out[0].frame.pointmaps.len(), 2);
        assert_eq!(out[0].pointmaps_stamp_ns, Some(100));

        // The last pair never comes: the frame goes without after the hold (100 ms from when
        // it became complete), and the group attaches to a later frame once complete.
        s.push_pointmap(200, pair(0, 1), 200 * MS);
        s.push_keypoints(200, obs(0), 201 * MS);
        assert!(s.push_keypoints(200, obs(1), 202 * MS).is_empty());
        assert!(s.poll(301 * MS).is_empty());
        let out = s.poll(302 * MS);
        assert_eq!(out.len(), 1);
        assert_eq!(out[0].frame.stamp_ns, 200);
        assert!(out[0].frame.pointmaps.is_empty());
        assert!(s.push_pointmap(200, pair(1, 0), 400 * MS).is_empty());
        s.push_keypoints(300, obs(0), 500 * MS);
        let out = s.push_keypoints(300, obs(1), 500 * MS);
        assert_eq!(out[0].pointmaps_stamp_ns, Some(200));
        assert_eq!(out[0].frame.pointmaps.len(), 2);
    }

    #[test]
    fn only_a_group_of_the_frames_own_stamp_holds_it_and_a_hold_of_0_holds_nothing() {
        let mut s = Synchroniser::new(SyncConfig::new(cams(2)));
        s.push_pointmap(100, pair(0, 1), 0);
        s.push_keypoints(200, obs(0), MS);
        let out = s.push_keypoints(200, obs(1), MS);
        assert_eq!(out.len(), 1, "stamp 100's group does not hold frame 200");
        assert!(out[0].frame.pointmaps.is_empty());

        let mut config = SyncConfig::new(cams(2));
        config.pointmap_hold_ns = 0;
        let mut s = Synchroniser::new(config);
        s.push_pointmap(100, pair(0, 1), 0);
        s.push_keypoints(100, obs(0), MS);
        assert_eq!(s.push_keypoints(100, obs(1), MS).len(), 1);
    }

    #[test]
    fn a_newer_complete_frame_releases_a_held_one() {
        let mut s = Synchroniser::new(SyncConfig::new(cams(2)));
        s.push_pointmap(100, pair(0, 1), 0);
        s.push_keypoints(100, obs(0), MS);
        assert!(s.push_keypoints(100, obs(1), MS).is_empty());
        s.push_keypoints(200, obs(0), 2 * MS);
        let out = s.push_keypoints(200, obs(1), 3 * MS);
        let stamps: Vec<i64> = out.iter().map(|f| f.frame.stamp_ns).collect();
        assert_eq!(stamps, [100, 200]);
        assert!(out.iter().all(|f| f.frame.pointmaps.is_empty()));
    }

    #[test]
    fn images_ride_with_their_frame() {
        let mut config = SyncConfig::new(cams(2));
        config.require_images = true;
        let mut s = Synchroniser::new(config);
        let img = RgbImage {
            width: 1,
            height: 1,
            data: vec![1, 2, 3],
        };
        s.push_keypoints(100, obs(0), 0);
        s.push_keypoints(100, obs(1), 1);
        s.push_image(100, "cam0", img.clone(), 2);
        let out = s.push_image(100, "cam1", img.clone(), 3);
        assert_eq!(out.len(), 1);
        assert!(out[0]
            .frame
            .cameras
            .iter()
            .all(|c| c.image.as_ref() == Some(&img)));
    }

    #[test]
    fn a_dead_cameras_pairs_are_not_waited_for_once_its_keypoints_time_out() {
        let mut s = Synchroniser::new(SyncConfig::new(cams(3)));
        // cam2 publishes nothing: neither keypoints nor pairs.
        s.push_pointmap(100, pair(0, 1), 0);
        s.push_pointmap(100, pair(1, 0), 1);
        s.push_keypoints(100, obs(0), 2);
        s.push_keypoints(100, obs(1), 3);
        let out = s.poll(2 + 500 * MS);
        assert_eq!(out.len(), 1);
        assert_eq!(out[0].missing_cameras, ["cam2"]);
        assert_eq!(
            out[0].frame.pointmaps.len(),
            2,
            "not the 10 s pointmap timeout"
        );
        assert_eq!(out[0].pointmaps_stamp_ns, Some(100));
        // A group not covering the cameras present waits.
        s.push_pointmap(200, pair(0, 1), 600 * MS);
        s.push_keypoints(200, obs(0), 600 * MS);
        s.push_keypoints(200, obs(1), 600 * MS);
        let out = s.poll(1200 * MS);
        assert_eq!(out.len(), 1);
        assert!(out[0].frame.pointmaps.is_empty());
        assert!(s.drops().is_empty(), "{:?}", s.drops());
    }

    #[test]
    fn a_refused_pair_completes_its_group() {
        let mut s = Synchroniser::new(SyncConfig::new(cams(2)));
        s.push_pointmap(100, pair(0, 1), 0);
        assert!(s.refuse_pointmap(100, "cam1", "cam0", 1).is_empty());
        // Unknown cameras are ignored.
        s.refuse_pointmap(100, "cam7", "cam0", 1);
        s.push_keypoints(100, obs(0), 2);
        let out = s.push_keypoints(100, obs(1), 3);
        assert_eq!(out.len(), 1);
        assert_eq!(
            out[0].frame.pointmaps.len(),
            1,
            "without waiting for the timeout"
        );
        // A group of refused pairs only attaches nothing.
        s.refuse_pointmap(200, "cam0", "cam1", 4);
        s.refuse_pointmap(200, "cam1", "cam0", 5);
        s.push_keypoints(200, obs(0), 6);
        let out = s.push_keypoints(200, obs(1), 7);
        assert!(out[0].frame.pointmaps.is_empty());
        assert_eq!(out[0].pointmaps_stamp_ns, None);
    }
}
