//! The progress bar of `flock run`: on stderr, only when stderr is a terminal
//! and only once the run has lasted a second, so that short runs and
//! redirected output stay quiet.

use flock_sim::{Observer, Sample, SimError};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::IsTerminal;
use std::time::{Duration, Instant};

/// How long a run goes before its bar appears.
const SHOW_AFTER: Duration = Duration::from_secs(1);

/// An [`Observer`] that moves a progress bar to each logged step.
pub(crate) struct Progress {
    /// Whether a bar may be shown at all (stderr is a terminal).
    enabled: bool,
    start: Instant,
    total_steps: u64,
    bar: Option<ProgressBar>,
}

impl Progress {
    /// A bar for a run of `total_steps` steps, starting now.
    pub(crate) fn new(total_steps: usize) -> Self {
        Self {
            enabled: std::io::stderr().is_terminal(),
            start: Instant::now(),
            total_steps: total_steps as u64,
            bar: None,
        }
    }

    fn show(&self) -> ProgressBar {
        // The clock shows the whole run, not just the time since the bar appeared.
        let bar =
            ProgressBar::with_draw_target(Some(self.total_steps), ProgressDrawTarget::stderr())
                .with_elapsed(self.start.elapsed());
        // ASCII only: indicatif is built without unicode-width.
        if let Ok(style) = ProgressStyle::with_template(
            "{elapsed_precise} [{bar:40}] {pos}/{len} steps, {eta} left",
        ) {
            bar.set_style(style.progress_chars("=> "));
        }
        bar
    }
}

impl Observer for Progress {
    fn observe(&mut self, sample: &Sample<'_>) -> Result<(), SimError> {
        if !self.enabled {
            return Ok(());
        }
        if self.bar.is_none() && self.start.elapsed() >= SHOW_AFTER {
            self.bar = Some(self.show());
        }
        if let Some(bar) = &self.bar {
            bar.set_position(sample.step as u64);
        }
        Ok(())
    }
}

impl Drop for Progress {
    /// The bar disappears before the report or an error is printed.
    fn drop(&mut self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}
