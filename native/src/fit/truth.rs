//! A simulated capture carries its ground truth (`truth/`, docs/capture-format.md):
//! `dipolar fit` then says how far the fit is from it, so anyone can measure what an
//! option or a compensation costs in accuracy (the fit's accuracy targets are these numbers).

use super::pixels::{PixelFit, Reason};
use crate::capture::Manifest;
use crate::imageio::read_exr;
use anyhow::{Context, Result};
use std::path::Path;

/// A fitted parameter's value per channel.
pub type Pick = fn(&PixelFit) -> [f32; 3];

/// Parameters compared: the truth map's name and the fitted value.
pub const COMPARED: [(&str, Pick); 3] =
    [("ld", |f| f.ld_mm), ("sigma_a", |f| f.sigma_a), ("sigma_s_prime", |f| f.sigma_s_prime)];

/// Median relative errors per channel against the capture's ground truth.
#[derive(Debug, Clone, PartialEq)]
pub struct TruthErrors {
    /// Pixels compared: fitted, and skin in the truth.
    pub pixels: usize,
    /// Per parameter of [`COMPARED`], per channel (R, G, B): median of `|fit / truth - 1|`.
    pub median: [[f64; 3]; 3],
    /// The same, 90th percentile.
    pub p90: [[f64; 3]; 3],
}

/// Why a face was not compared with the truth (a capture without it is not an error).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NotCompared {
    /// The capture carries no ground truth (a real one).
    NoTruth,
    /// The camera had lens distortion: the face is in the ideal pinhole's pixels, the
    /// truth in the lens's.
    Lensed,
}

/// Compares the fit (`fits`, `mask`) with the ground truth of the capture in `dir`
/// (`lensed`: its images were resampled to the ideal pinhole).
pub fn compare(
    manifest: &Manifest,
    dir: &Path,
    lensed: bool,
    fits: &[PixelFit],
    mask: &[Reason],
) -> Result<Result<TruthErrors, NotCompared>> {
    let wanted = COMPARED.iter().map(|c| c.0).chain(["mask"]);
    let Some(files) = wanted.map(|name| manifest.truth.get(name)).collect::<Option<Vec<_>>>() else {
        return Ok(Err(NotCompared::NoTruth));
    };
    if lensed {
        return Ok(Err(NotCompared::Lensed));
    }
    let read =
        |file: &str| read_exr(&dir.join(file)).with_context(|| format!("reading the truth map {file}"));
    let truth_mask = read(&files[3].file)?;
    let truth_mask = truth_mask.channel("Y").context("truth mask: no channel Y")?.to_vec();
    let pixels: Vec<usize> =
        (0..mask.len()).filter(|&i| mask[i] == Reason::Fitted && truth_mask.get(i) == Some(&1.0)).collect();
    let mut median = [[f64::NAN; 3]; 3];
    let mut p90 = [[f64::NAN; 3]; 3];
    for (k, (name, pick)) in COMPARED.iter().enumerate() {
        let map = read(&files[k].file)?;
        for (c, channel) in ["R", "G", "B"].iter().enumerate() {
            let want = map.channel(channel).with_context(|| format!("truth {name}: no channel {channel}"))?;
            let mut errors: Vec<f64> = pixels
                .iter()
                .filter_map(|&i| {
                    let got = f64::from(pick(&fits[i])[c]);
                    let want = f64::from(*want.get(i)?);
                    (want > 0.0).then(|| (got / want - 1.0).abs())
                })
                .collect();
            errors.sort_by(f64::total_cmp);
            let at = |q: f64| errors.get(((errors.len().max(1) - 1) as f64 * q).round() as usize).copied();
            median[k][c] = at(0.5).unwrap_or(f64::NAN);
            p90[k][c] = at(0.9).unwrap_or(f64::NAN);
        }
    }
    Ok(Ok(TruthErrors { pixels: pixels.len(), median, p90 }))
}
