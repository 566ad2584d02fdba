//! The command line's one progress display: [`TerminalProgress`], the [`ProgressSink`] that
//! every long library call of a subcommand reports to. The library draws and prints nothing
//! itself; this is the only place a bar is drawn or a progress line printed.

use std::io::IsTerminal;

use hsfm::progress::ProgressSink;

/// A one-line `indicatif` bar on stderr, redrawn in place at most 10 times a second, hidden
/// unless stderr is a terminal (so logs and pipes get no control characters); notes are lines
/// on stderr, printed above the bar while one is drawn.
#[derive(Debug)]
pub struct TerminalProgress {
    bar: indicatif::ProgressBar,
    /// Whether anything is shown at all.
    enabled: bool,
    /// Whether the call gave a length: only then is there a bar to draw.
    measured: bool,
    /// The frame count the message last showed.
    frames: Option<u64>,
}

impl TerminalProgress {
    /// A display headed `label` (e.g. `replay`), showing anything only when `enabled`, and a
    /// bar only when stderr is a terminal too.
    pub fn new(label: &str, enabled: bool) -> Self {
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
        Self {
            bar,
            enabled,
            measured: false,
            frames: None,
        }
    }
}

impl ProgressSink for TerminalProgress {
    fn set_length(&mut self, len: u64) {
        self.measured = true;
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

    fn note(&mut self, line: &str) {
        if !self.enabled {
            return;
        }
        if self.measured && !self.bar.is_hidden() {
            self.bar.println(line);
        } else {
            eprintln!("{line}");
        }
    }

    fn finish(&mut self) {
        // The last state stays on its line; a call that gave no length leaves no bar behind.
        if self.measured {
            self.bar.abandon();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_disabled_display_is_hidden_and_silent() {
        let mut bar = TerminalProgress::new("test", false);
        assert!(bar.bar.is_hidden());
        bar.set_length(3);
        bar.set_position(3, 3);
        bar.note("not shown");
        bar.finish();
    }
}
