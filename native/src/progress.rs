//! Progress bars for long commands: one bar per stage on stderr, hidden when stderr
//! is not a terminal; the simulator and the fit report through [`Progress`].

use crate::sim::run::Progress;
use indicatif::{ProgressBar, ProgressStyle};
use std::sync::Mutex;

/// A progress bar per stage on stderr (hidden when stderr is not a terminal).
pub struct Bars {
    quiet: bool,
    bar: Mutex<Option<ProgressBar>>,
}

impl Bars {
    /// Bars on stderr, or none when `quiet`.
    pub fn new(quiet: bool) -> Self {
        Self { quiet, bar: Mutex::new(None) }
    }
}

impl Progress for Bars {
    fn stage(&self, name: &str, total: u64) {
        let mut bar = self.bar.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(b) = bar.take() {
            b.finish_and_clear();
        }
        if self.quiet {
            return;
        }
        let b = ProgressBar::new(total).with_message(name.to_string());
        let style = if total > 1 {
            ProgressStyle::with_template("{msg:36} [{bar:30}] {percent:>3}% {elapsed_precise} eta {eta}")
        } else {
            ProgressStyle::with_template("{spinner} {msg} {elapsed_precise}")
        };
        if let Ok(style) = style {
            b.set_style(style.progress_chars("=> "));
        }
        b.enable_steady_tick(std::time::Duration::from_millis(200));
        *bar = Some(b);
    }
    fn advance(&self, steps: u64) {
        if let Some(b) = self.bar.lock().unwrap_or_else(|e| e.into_inner()).as_ref() {
            b.inc(steps);
        }
    }
}
