//! The journal of a capture in progress (`capture.partial.json`): the manifest so far,
//! rewritten (atomically) each time frames land, so an interrupted capture loses at
//! most the pattern in flight and `dipolar capture --resume DIR` knows what is left.
//! When the last frame lands the manifest is written as `capture.json` and the journal
//! removed: a directory with `capture.json` is still a complete capture.

use super::{Frame, MANIFEST, Manifest};
use crate::files::write_atomic;
use anyhow::{Context, Result, bail};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The journal's file name.
pub const JOURNAL: &str = "capture.partial.json";
/// The journal format version.
pub const JOURNAL_FORMAT: &str = "dipolar-capture-journal/1";

/// A capture in progress.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Journal {
    /// `dipolar-capture-journal/1`.
    pub format: String,
    /// Exposure time of relative exposure 1, µs.
    pub base_exposure_us: f64,
    /// The manifest to be: settings, and the frames that have landed (any order).
    pub manifest: Manifest,
}

impl Journal {
    /// Reads `dir`'s journal, keeping only frames whose files are intact (a frame whose
    /// file is missing or changed is captured again).
    pub fn load(dir: &Path) -> Result<Journal> {
        let path = dir.join(JOURNAL);
        if dir.join(MANIFEST).is_file() {
            bail!("{}: the capture is complete (it has {MANIFEST}); nothing to resume", dir.display());
        }
        let text = std::fs::read_to_string(&path).with_context(|| {
            format!("--resume {}: no capture in progress ({JOURNAL} missing)", dir.display())
        })?;
        let mut journal: Journal = serde_json::from_str(&text)
            .with_context(|| format!("{}: not a {JOURNAL_FORMAT} journal", path.display()))?;
        if journal.format != JOURNAL_FORMAT {
            bail!("{}: format \"{}\", this build reads {JOURNAL_FORMAT}", path.display(), journal.format);
        }
        let intact = |f: &Frame| super::check_file(dir, &f.file, &f.sha256).is_ok();
        journal.manifest.frames.retain(intact);
        journal.manifest.standard_frames.retain(intact);
        Ok(journal)
    }

    /// Writes the journal into `dir` (atomically).
    pub fn save(&self, dir: &Path) -> Result<()> {
        let json = serde_json::to_string_pretty(self).context("encoding the capture journal")?;
        write_atomic(&dir.join(JOURNAL), format!("{json}\n").as_bytes())
    }

    /// Whether frame (`pattern`, `exposure_index`) has landed.
    pub fn has(&self, pattern: &str, exposure_index: usize) -> bool {
        let list = if pattern == "standard" { &self.manifest.standard_frames } else { &self.manifest.frames };
        list.iter().any(|f| f.pattern == pattern && f.exposure_index == exposure_index)
    }

    /// Records a frame that has landed.
    pub fn add(&mut self, frame: Frame) {
        let list = if frame.pattern == "standard" {
            &mut self.manifest.standard_frames
        } else {
            &mut self.manifest.frames
        };
        list.retain(|f| !(f.pattern == frame.pattern && f.exposure_index == frame.exposure_index));
        list.push(frame);
    }
}
