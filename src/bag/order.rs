//! Log-time order for players: a bag is read in file order, but a player (`hsfm feed`,
//! `hsfm replay`) must send or ingest its messages in `log_time` order, as `ros2 bag play`
//! does; a bounded reorder window of bag time turns the one into the other.
//!
//! A bag's file order is its writer's order. A recorder writes in receive order, so file order
//! and log-time order differ by at most the spread of its inputs' latencies; a bag edited or
//! merged by a tool (log times moved, topics appended) can differ by more. Messages are held
//! until a message logged [`REORDER_WINDOW_NS`] later has been read (or the bag ends, or the
//! held bytes pass [`REORDER_MAX_BYTES`]), then released oldest first; ties keep file order.
//! A message logged earlier than one already released is released at once, and counted.

use std::cmp::{Ordering, Reverse};
use std::collections::BinaryHeap;

use super::{BagError, BagMessage};

/// How far (bag time) file order may lag log-time order and still be put right: 1 s.
pub const REORDER_WINDOW_NS: u64 = 1_000_000_000;
/// Held bytes beyond which the oldest message is released early, window or not (256 MiB).
pub const REORDER_MAX_BYTES: usize = 256 << 20;

/// One line for a player's summary: what was reordered and what came too late for the
/// window; `None` when the bag was already in log-time order.
pub fn reorder_summary(reordered: u64, late: u64) -> Option<String> {
    (reordered > 0 || late > 0).then(|| {
        format!(
            "{reordered} messages put back in log-time order, {late} beyond the {:.0} s window \
             taken out of order",
            REORDER_WINDOW_NS as f64 * 1e-9
        )
    })
}

/// A held message, ordered by (log time, position in the file).
struct Held {
    seq: u64,
    message: BagMessage,
}

impl Held {
    fn key(&self) -> (u64, u64) {
        (self.message.log_time, self.seq)
    }
}

impl PartialEq for Held {
    fn eq(&self, other: &Self) -> bool {
        self.key() == other.key()
    }
}
impl Eq for Held {}
impl PartialOrd for Held {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Held {
    fn cmp(&self, other: &Self) -> Ordering {
        self.key().cmp(&other.key())
    }
}

/// Yields a bag reader's messages in log-time order (within the window); errors pass through
/// as soon as they are read, so damage is still reported where the file has it.
pub struct LogTimeOrder<I> {
    inner: I,
    held: BinaryHeap<Reverse<Held>>,
    held_bytes: usize,
    /// Latest log time read so far.
    newest_read: u64,
    /// Log time of the last message released.
    last_released: Option<u64>,
    read: u64,
    ended: bool,
    window_ns: u64,
    max_bytes: usize,
    reordered: u64,
    late: u64,
}

impl<I> std::fmt::Debug for LogTimeOrder<I> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LogTimeOrder")
            .field("held", &self.held.len())
            .field("held_bytes", &self.held_bytes)
            .field("reordered", &self.reordered)
            .field("late", &self.late)
            .finish_non_exhaustive()
    }
}

impl<I: Iterator<Item = Result<BagMessage, BagError>>> LogTimeOrder<I> {
    /// Log-time order with the default window ([`REORDER_WINDOW_NS`], [`REORDER_MAX_BYTES`]).
    pub fn new(inner: I) -> Self {
        Self::with_window(inner, REORDER_WINDOW_NS, REORDER_MAX_BYTES)
    }

    /// Log-time order with a window of `window_ns` of bag time and at most `max_bytes` held.
    pub fn with_window(inner: I, window_ns: u64, max_bytes: usize) -> Self {
        Self {
            inner,
            held: BinaryHeap::new(),
            held_bytes: 0,
            newest_read: 0,
            last_released: None,
            read: 0,
            ended: false,
            window_ns,
            max_bytes,
            reordered: 0,
            late: 0,
        }
    }

    /// Messages read after a message logged later than them, and put back in order.
    pub fn reordered(&self) -> u64 {
        self.reordered
    }

    /// Messages read too late to be put back in order (beyond the window, or past the byte
    /// limit): released at once, after messages logged later.
    pub fn late(&self) -> u64 {
        self.late
    }

    fn releasable(&self) -> bool {
        match self.held.peek() {
            Some(Reverse(oldest)) => {
                let t = oldest.message.log_time;
                self.ended
                    || self.held_bytes > self.max_bytes
                    || self.newest_read.saturating_sub(t) >= self.window_ns
                    || self.last_released.is_some_and(|last| t < last)
            }
            None => false,
        }
    }

    fn release(&mut self) -> Option<BagMessage> {
        let Reverse(h) = self.held.pop()?;
        let t = h.message.log_time;
        self.held_bytes = self.held_bytes.saturating_sub(h.message.data.len());
        self.last_released = Some(self.last_released.map_or(t, |last| last.max(t)));
        Some(h.message)
    }
}

impl<I: Iterator<Item = Result<BagMessage, BagError>>> Iterator for LogTimeOrder<I> {
    type Item = Result<BagMessage, BagError>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            if self.releasable() {
                return self.release().map(Ok);
            }
            if self.ended {
                return None;
            }
            match self.inner.next() {
                None => self.ended = true,
                Some(Err(e)) => return Some(Err(e)),
                Some(Ok(m)) => {
                    let t = m.log_time;
                    if self.last_released.is_some_and(|last| t < last) {
                        self.late += 1;
                    } else if t < self.newest_read {
                        self.reordered += 1;
                    }
                    self.newest_read = self.newest_read.max(t);
                    self.held_bytes += m.data.len();
                    self.held.push(Reverse(Held {
                        seq: self.read,
                        message: m,
                    }));
                    self.read += 1;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use std::io::Cursor;

    use super::*;
    use crate::bag::{BagReader, BagWriter};
    use crate::msgs::std_msgs::Header;

    /// A bag with one `Header` message per log time, in the given file order (the frame id says
    /// which message it is: its index in `log_times`).
    fn bag(log_times: &[u64]) -> Vec<u8> {
        let mut w =
            BagWriter::with_options(Cursor::new(Vec::new()), "mem", "m.mcap", Default::default())
                .unwrap();
        for (i, &t) in log_times.iter().enumerate() {
            let h = Header {
                frame_id: format!("m{i}"),
                ..Default::default()
            };
            w.write("/a", &h, t, t).unwrap();
        }
        w.finish().unwrap().into_inner()
    }

    fn order(bytes: &[u8], window_ns: u64, max_bytes: usize) -> (Vec<(u64, String)>, u64, u64) {
        let reader = BagReader::new(Cursor::new(bytes), "mem", Some(bytes.len() as u64));
        let mut o = LogTimeOrder::with_window(reader, window_ns, max_bytes);
        let got = o
            .by_ref()
            .map(|m| {
                let m = m.unwrap();
                (m.log_time, m.decode::<Header>().unwrap().frame_id)
            })
            .collect();
        (got, o.reordered(), o.late())
    }

    const MS: u64 = 1_000_000;

    #[test]
    fn messages_come_out_in_log_time_order_with_ties_in_file_order() {
        // File order: a frame's "pointmaps" (m2, m3) written after its "keypoints" (m1) but
        // logged 90 ms before them; m4 ties with m1.
        let times = [0, 100 * MS, 10 * MS, 10 * MS, 100 * MS, 200 * MS, 150 * MS];
        let (got, reordered, late) = order(&bag(&times), REORDER_WINDOW_NS, REORDER_MAX_BYTES);
        let names: Vec<&str> = got.iter().map(|(_, n)| n.as_str()).collect();
        assert_eq!(names, ["m0", "m2", "m3", "m1", "m4", "m6", "m5"]);
        assert!(got.windows(2).all(|w| w[0].0 <= w[1].0), "{got:?}");
        assert_eq!((reordered, late), (3, 0));
    }

    #[test]
    fn an_ordered_bag_passes_unchanged() {
        let times: Vec<u64> = (0..50).map(|i| i * 7 * MS).collect();
        let (got, reordered, late) = order(&bag(&times), REORDER_WINDOW_NS, REORDER_MAX_BYTES);
        let want: Vec<(u64, String)> = times
            .iter()
            .enumerate()
            .map(|(i, &t)| (t, format!("m{i}")))
            .collect();
        assert_eq!(got, want);
        assert_eq!((reordered, late), (0, 0));
    }

    #[test]
    fn a_message_beyond_the_window_comes_late_and_is_counted() {
        // m3 is logged 50 ms, read after m2 (logged 400 ms): with a 100 ms window, m0..m1 are
        // already released by then (m1 at 100 ms < 400 − 100).
        let times = [0, 100 * MS, 400 * MS, 50 * MS, 450 * MS];
        let (got, reordered, late) = order(&bag(&times), 100 * MS, REORDER_MAX_BYTES);
        let names: Vec<&str> = got.iter().map(|(_, n)| n.as_str()).collect();
        assert_eq!(names, ["m0", "m1", "m3", "m2", "m4"]);
        assert_eq!((reordered, late), (0, 1));
    }

    #[test]
    fn the_byte_limit_releases_the_oldest_early() {
        // A window longer than the bag holds everything; a byte limit of 0 releases each
        // message as soon as it is read, so file order comes back.
        let times = [0, 100 * MS, 10 * MS, 20 * MS];
        let (got, _, late) = order(&bag(&times), u64::MAX, 0);
        let names: Vec<&str> = got.iter().map(|(_, n)| n.as_str()).collect();
        assert_eq!(names, ["m0", "m1", "m2", "m3"]);
        assert_eq!(late, 2);
        let (got, _, late) = order(&bag(&times), u64::MAX, REORDER_MAX_BYTES);
        let names: Vec<&str> = got.iter().map(|(_, n)| n.as_str()).collect();
        assert_eq!(names, ["m0", "m2", "m3", "m1"]);
        assert_eq!(late, 0);
    }

    #[test]
    fn errors_pass_through_and_the_messages_read_before_still_come() {
        let e = || BagError::Corrupt {
            path: "x".into(),
            offset: 7,
            record: "Chunk".into(),
            reason: "bad CRC".into(),
        };
        let bytes = bag(&[5 * MS, 0]);
        let msgs: Vec<BagMessage> =
            BagReader::new(Cursor::new(&bytes), "mem", Some(bytes.len() as u64))
                .map(Result::unwrap)
                .collect();
        let items = vec![Ok(msgs[0].clone()), Err(e()), Ok(msgs[1].clone())];
        let got: Vec<Result<u64, String>> = LogTimeOrder::new(items.into_iter())
            .map(|r| r.map(|m| m.log_time).map_err(|e| e.to_string()))
            .collect();
        assert_eq!(got.len(), 3);
        assert!(
            got[0].as_ref().is_err_and(|e| e.contains("bad CRC")),
            "{got:?}"
        );
        assert_eq!(got[1..], [Ok(0), Ok(5 * MS)]);
    }
}
