//! Progress of long library calls (`hsfm replay`'s [`crate::pipeline::replay::replay_with_progress`],
//! `hsfm demo`'s [`crate::demo::run_demo`], the benchmarks' seeds and timestamps): the library
//! reports it to a [`ProgressSink`] and draws and prints nothing itself. The `hsfm` binary
//! shows it (a bar on stderr when stderr is a terminal, the notes as lines); other callers
//! pass [`NoProgress`] or their own sink. ([`crate::simbag::record_simulation`] takes a
//! `(done, total)` closure instead, which a caller can forward to a sink.)

/// Where a long call reports how far it is. Amounts are in the call's unit (bytes of input
/// read for a replay, frames for a simulation); `frames` counts the frames done so far.
pub trait ProgressSink {
    /// The whole amount of work.
    fn set_length(&mut self, len: u64);
    /// `done` of the whole amount is done, `frames` frames so far.
    fn set_position(&mut self, done: u64, frames: u64);
    /// One line saying how far the work is, for a log (e.g. `bench solve: seed 3 (4/20) in
    /// 80 s …`): a call whose steps are few and long reports each with a note instead of a
    /// length and positions.
    fn note(&mut self, line: &str);
    /// The work ended (done or stopped by an error).
    fn finish(&mut self);
}

/// Reports nowhere.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoProgress;

impl ProgressSink for NoProgress {
    fn set_length(&mut self, _len: u64) {}
    fn set_position(&mut self, _done: u64, _frames: u64) {}
    fn note(&mut self, _line: &str) {}
    fn finish(&mut self) {}
}

#[cfg(test)]
mod tests {
    use super::*;

    /// What a call reported, in order.
    #[derive(Default)]
    struct Recorded(Vec<(u64, u64, u64)>, Vec<String>, bool);

    impl ProgressSink for Recorded {
        fn set_length(&mut self, len: u64) {
            self.0.push((len, 0, 0));
        }
        fn set_position(&mut self, done: u64, frames: u64) {
            self.0.push((u64::MAX, done, frames));
        }
        fn note(&mut self, line: &str) {
            self.1.push(line.to_string());
        }
        fn finish(&mut self) {
            self.2 = true;
        }
    }

    #[test]
    fn progress_sinks_are_object_safe() {
        let mut r = Recorded::default();
        let sink: &mut dyn ProgressSink = &mut r;
        sink.set_length(10);
        sink.set_position(4, 2);
        sink.note("half way");
        sink.finish();
        assert_eq!(r.0, vec![(10, 0, 0), (u64::MAX, 4, 2)]);
        assert_eq!(r.1, ["half way"]);
        assert!(r.2);
        let mut none = NoProgress;
        let sink: &mut dyn ProgressSink = &mut none;
        sink.set_position(1, 1);
        sink.note("nowhere");
        sink.finish();
    }
}
