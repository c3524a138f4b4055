//! What the capture loop asks of a projector: show this pattern (in this primary), and
//! return once it is on screen. `--projector headless` is for rigs whose projector is
//! driven by other software: it names each pattern's file from `dipolar patterns` on
//! stdout and waits a settle time.

use anyhow::{Context, Result, bail};
use dipolar_core::sequence::{PatternImage, SequenceSpec};
use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// A projector primary, for cameras without colour: the pattern is shown in red, green
/// and blue in turn and each frame records one channel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Primary {
    /// The red primary (channel R).
    Red,
    /// The green primary (channel G).
    Green,
    /// The blue primary (channel B).
    Blue,
}

impl Primary {
    /// In channel order.
    pub const ALL: [Primary; 3] = [Primary::Red, Primary::Green, Primary::Blue];

    /// The frame channel this primary records (R = 0, G = 1, B = 2).
    pub fn channel(self) -> usize {
        self as usize
    }

    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            Self::Red => "red",
            Self::Green => "green",
            Self::Blue => "blue",
        }
    }
}

/// One thing to show.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cue<'a> {
    /// What the frames will be called: a pattern name, or `standard` (the fully lit
    /// pattern on the reflectance standard).
    pub name: &'a str,
    /// The image.
    pub image: PatternImage,
    /// `None`: white; otherwise one primary.
    pub primary: Option<Primary>,
}

/// A projector the capture loop drives.
pub trait Projector {
    /// Shows `cue`, returning once the projector presents it (the loop then waits the
    /// measured latency before triggering).
    fn show(&mut self, cue: &Cue<'_>) -> Result<()>;
}

/// For rigs whose projector is driven elsewhere: each cue becomes a line on `out`,
/// `show FILE [PRIMARY]` with FILE the pattern's image in a `dipolar patterns`
/// directory, then the loop waits `settle` for the other software to show it.
pub struct Headless {
    dir: PathBuf,
    files: BTreeMap<String, String>,
    settle: Duration,
    out: Box<dyn Write>,
}

impl Headless {
    /// Reads `dir/patterns.json` (from `dipolar patterns`) and checks it holds every
    /// image of `sequence`.
    pub fn new(dir: &Path, sequence: &SequenceSpec, settle: Duration, out: Box<dyn Write>) -> Result<Self> {
        let (path, json) = read_pattern_manifest(dir)?;
        let size = (json["projector"]["width"].as_u64(), json["projector"]["height"].as_u64());
        let want = (Some(u64::from(sequence.width_px)), Some(u64::from(sequence.height_px)));
        if size != want {
            bail!(
                "{}: patterns for a {:?}x{:?} projector, but the rig's is {}x{}: run `dipolar patterns --projector {}x{}` again",
                path.display(),
                size.0.unwrap_or(0),
                size.1.unwrap_or(0),
                sequence.width_px,
                sequence.height_px,
                sequence.width_px,
                sequence.height_px
            );
        }
        let files: BTreeMap<String, String> = json["images"]
            .as_array()
            .map(|a| {
                a.iter()
                    .filter_map(|e| Some((e["name"].as_str()?.to_string(), e["file"].as_str()?.to_string())))
                    .collect()
            })
            .unwrap_or_default();
        for image in sequence.images() {
            if !files.contains_key(&image.name()) {
                bail!(
                    "{}: no image `{}`: the pattern directory was written for other stripe or Gray-code settings",
                    path.display(),
                    image.name()
                );
            }
        }
        Ok(Self { dir: dir.to_path_buf(), files, settle, out })
    }
}

/// `dir/patterns.json`, checked to be a `dipolar-patterns/2` (or `/1`: no motion
/// references) manifest.
fn read_pattern_manifest(dir: &Path) -> Result<(PathBuf, serde_json::Value)> {
    let path = dir.join("patterns.json");
    let text = std::fs::read_to_string(&path).with_context(|| {
        format!("--patterns {}: reading {} (write it with `dipolar patterns`)", dir.display(), path.display())
    })?;
    let json: serde_json::Value =
        serde_json::from_str(&text).with_context(|| format!("{}: not JSON", path.display()))?;
    if json["format"] != "dipolar-patterns/2" && json["format"] != "dipolar-patterns/1" {
        bail!("{}: not a dipolar-patterns/2 (or /1) manifest", path.display());
    }
    Ok((path, json))
}

/// The sequence a `dipolar patterns` directory was written for (projector size,
/// stripes, which Gray codes), for commands that take the projector from it.
pub fn pattern_directory_sequence(dir: &Path) -> Result<SequenceSpec> {
    let (path, json) = read_pattern_manifest(dir)?;
    let number = |v: &serde_json::Value, what: &str| {
        v.as_u64()
            .and_then(|n| u32::try_from(n).ok())
            .with_context(|| format!("{}: no {what}", path.display()))
    };
    let orientation = match json["stripes"]["orientation"].as_str() {
        Some("horizontal") => dipolar_core::Orientation::Horizontal,
        _ => dipolar_core::Orientation::Vertical,
    };
    let stripes = dipolar_core::StripePattern::new(
        number(&json["stripes"]["width"], "stripes.width")?,
        number(&json["stripes"]["gap"], "stripes.gap")?,
        orientation,
    )
    .with_context(|| format!("{}: stripes", path.display()))?;
    Ok(SequenceSpec {
        width_px: number(&json["projector"]["width"], "projector.width")?,
        height_px: number(&json["projector"]["height"], "projector.height")?,
        stripes,
        gray_columns: json["gray"]["columns"] != false,
        gray_rows: json["gray"]["rows"] == true,
        // Written since the motion references; older directories have none.
        references_every: json["references"]["every"]
            .as_u64()
            .and_then(|n| u32::try_from(n).ok())
            .unwrap_or(0),
    })
}

impl Projector for Headless {
    fn show(&mut self, cue: &Cue<'_>) -> Result<()> {
        let file = &self.files[&cue.image.name()];
        let primary = cue.primary.map(|p| format!(" {}", p.name())).unwrap_or_default();
        writeln!(self.out, "show {}{primary}", self.dir.join(file).display())
            .and_then(|()| self.out.flush())
            .context("writing the projector cue to stdout")?;
        std::thread::sleep(self.settle);
        Ok(())
    }
}
