//! Progress of long work: the [`Progress`] trait the simulator, the fit, table building
//! and the capture loop report through, and [`Bars`], one progress bar per stage on
//! stderr (hidden when stderr is not a terminal). A module of its own, below every
//! stage that reports, so that reporting creates no import between them.

/// Reports progress: a stage with `total` steps begins, then steps are done.
pub trait Progress: Sync {
    /// A stage called `name` of `total` steps begins (ending the last one).
    fn stage(&self, name: &str, total: u64);
    /// `steps` more steps of the current stage are done.
    fn advance(&self, steps: u64);
}

/// No progress reports.
impl Progress for () {
    fn stage(&self, _: &str, _: u64) {}
    fn advance(&self, _: u64) {}
}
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
