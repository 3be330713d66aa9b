//! Episode progress of the long evaluation commands: a bar on a terminal, a line per tenth of
//! the episodes otherwise (CI, `nohup`, a pod or Slurm log), so a run of hours never looks hung.
//! Wall-clock time appears here only, never in a result.

use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::time::Instant;

/// Reports how many of `total` episodes of one evaluation have ended.
pub struct EpisodeProgress {
    label: String,
    total: usize,
    bar: Option<ProgressBar>,
    lines: bool,
    started: Instant,
}

impl EpisodeProgress {
    /// `quiet` (machine-readable output asked for) shows nothing.
    pub fn new(label: &str, total: usize, quiet: bool) -> Self {
        let terminal = std::io::stderr().is_terminal();
        let bar = (!quiet && terminal).then(|| {
            let b = ProgressBar::new(total as u64);
            b.set_style(
                ProgressStyle::with_template(
                    "{spinner} {msg} {pos}/{len} episodes [{bar:30}] (ETA {eta})",
                )
                .unwrap_or_else(|_| ProgressStyle::default_bar())
                .progress_chars("=> "),
            );
            b.set_message(label.to_string());
            b
        });
        Self {
            label: label.to_string(),
            total,
            bar,
            lines: !quiet && !terminal,
            started: Instant::now(),
        }
    }

    /// Called with the number of episodes ended so far (from any worker thread).
    pub fn finished(&self, ended: usize) {
        if let Some(b) = &self.bar {
            b.set_position(ended as u64);
        }
        // A line at each tenth (and the last), whatever the total.
        let tenth = |n: usize| n * 10 / self.total.max(1);
        if self.lines && (ended == self.total || tenth(ended) != tenth(ended - 1)) {
            eprintln!(
                "{}: {ended}/{} episodes, {:.0} s elapsed",
                self.label,
                self.total,
                self.started.elapsed().as_secs_f64()
            );
        }
    }
}

impl Drop for EpisodeProgress {
    fn drop(&mut self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}
