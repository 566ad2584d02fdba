//! Progress of long library calls (`hsfm replay`'s [`crate::pipeline::replay::replay_with_progress`],
//! `hsfm simulate`'s [`crate::simbag::record_simulation`] callback): the library reports it to a
//! [`ProgressSink`] and draws nothing itself. The command line (feature `cli`) draws it as a bar
//! on stderr with `indicatif` ([`TerminalProgress`]), only when stderr is a terminal.

/// Where a long call reports how far it is. Amounts are in the call's unit (bytes of input
/// read for a replay, frames for a simulation); `frames` counts the frames done so far.
pub trait ProgressSink {
    /// The whole amount of work.
    fn set_length(&mut self, len: u64);
    /// `done` of the whole amount is done, `frames` frames so far.
    fn set_position(&mut self, done: u64, frames: u64);
    /// The work ended (done or stopped by an error).
    fn finish(&mut self);
}

/// Reports nowhere.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoProgress;

impl ProgressSink for NoProgress {
    fn set_length(&mut self, _len: u64) {}
    fn set_position(&mut self, _done: u64, _frames: u64) {}
    fn finish(&mut self) {}
}

/// A one-line `indicatif` bar on stderr, redrawn in place at most 10 times a second; hidden
/// unless stderr is a terminal (so logs and pipes get no control characters).
#[cfg(feature = "cli")]
#[derive(Debug)]
pub struct TerminalProgress {
    bar: indicatif::ProgressBar,
    /// The frame count the message last showed.
    frames: Option<u64>,
}

#[cfg(feature = "cli")]
impl TerminalProgress {
    /// A bar headed `label` (e.g. `replay`), drawn when `enabled` and stderr is a terminal.
    pub fn new(label: &str, enabled: bool) -> Self {
        use std::io::IsTerminal;
        let bar = if enabled && std::io::stderr().is_terminal() {
            let bar = indicatif::ProgressBar::with_draw_target(
                None,
                indicatif::ProgressDrawTarget::stderr_with_hz(10),
            );
            let style =
                indicatif::ProgressStyle::with_template("{prefix} [{bar:30}] {percent:>3}%  {msg}")
                    .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
                    .progress_chars("=> ");
            bar.set_style(style);
            bar.set_prefix(label.to_string());
            bar
        } else {
            indicatif::ProgressBar::hidden()
        };
        Self { bar, frames: None }
    }
}

#[cfg(feature = "cli")]
impl ProgressSink for TerminalProgress {
    fn set_length(&mut self, len: u64) {
        self.bar.set_length(len);
    }

    fn set_position(&mut self, done: u64, frames: u64) {
        if self.bar.is_hidden() {
            return;
        }
        self.bar.set_position(done);
        if self.frames != Some(frames) {
            self.frames = Some(frames);
            let secs = self.bar.elapsed().as_secs_f64();
            self.bar.set_message(format!(
                "{frames} frames  {:.1} frames/s",
                frames as f64 / secs.max(1e-9)
            ));
        }
    }

    fn finish(&mut self) {
        // The last state stays on its line, as the hand-drawn bars left it.
        self.bar.abandon();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// What a call reported, in order.
    #[derive(Default)]
    struct Recorded(Vec<(u64, u64, u64)>, bool);

    impl ProgressSink for Recorded {
        fn set_length(&mut self, len: u64) {
            self.0.push((len, 0, 0));
        }
        fn set_position(&mut self, done: u64, frames: u64) {
            self.0.push((u64::MAX, done, frames));
        }
        fn finish(&mut self) {
            self.1 = true;
        }
    }

    #[test]
    fn progress_sinks_are_object_safe() {
        let mut r = Recorded::default();
        let sink: &mut dyn ProgressSink = &mut r;
        sink.set_length(10);
        sink.set_position(4, 2);
        sink.finish();
        assert_eq!(r.0, vec![(10, 0, 0), (u64::MAX, 4, 2)]);
        assert!(r.1);
        let mut none = NoProgress;
        let sink: &mut dyn ProgressSink = &mut none;
        sink.set_position(1, 1);
        sink.finish();
    }

    #[cfg(feature = "cli")]
    #[test]
    fn a_disabled_terminal_bar_is_hidden() {
        let mut bar = TerminalProgress::new("test", false);
        assert!(bar.bar.is_hidden());
        bar.set_length(3);
        bar.set_position(3, 3);
        bar.finish();
    }
}
