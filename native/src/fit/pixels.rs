//! Stages 5 to 7 of the fit: per pixel, the cosine and distance correction of every
//! image (divide by `E = cos(theta) / d^2` from the geometry), the core's profile fit
//! per channel on all cores, and a mask with one reason per pixel.

use super::geometry::PixelGeometry;
use super::hdr::Merged;
use dipolar_core::sequence::PatternImage;
use dipolar_core::{FitFlags, FitOptions, ProfileInput, ScatterTable, fit_profile};
use rayon::prelude::*;

/// Smallest cosine to the projector or camera that is fitted (75 degrees).
pub const MIN_COSINE: f64 = 0.25;

/// Why a pixel has no fitted parameters (`Fitted` = it has). Stable codes: the
/// `mask.exr` values of `docs/face-format.md`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[repr(u8)]
pub enum Reason {
    Fitted = 0,
    /// No skin, or the structured light does not decode (background, occluded).
    Undecodable = 1,
    GrazingProjector = 2,
    GrazingCamera = 3,
    LowSignal = 4,
    /// Saturated at every exposure in some image.
    Saturated = 5,
    /// At a depth discontinuity (the locally-flat model does not hold).
    Discontinuity = 6,
    /// `ld` or `rd` at the edge of the table's range.
    TableEdge = 7,
    /// The fit found no valid medium.
    NoEstimate = 8,
    /// Some frame read NaN or an infinity at this pixel.
    NonFinite = 9,
}

impl Reason {
    /// Every reason with its stable name.
    pub const ALL: [(Reason, &'static str); 10] = [
        (Reason::Fitted, "fitted"),
        (Reason::Undecodable, "undecodable"),
        (Reason::GrazingProjector, "grazing_projector"),
        (Reason::GrazingCamera, "grazing_camera"),
        (Reason::LowSignal, "low_signal"),
        (Reason::Saturated, "saturated"),
        (Reason::Discontinuity, "discontinuity"),
        (Reason::TableEdge, "table_edge"),
        (Reason::NoEstimate, "no_estimate"),
        (Reason::NonFinite, "non_finite"),
    ];
}

/// What compensations the fit applies (each can be switched off to measure what it buys).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Compensation {
    /// Divide by `cos(theta) / d^2` (off: by `1 / d^2`, as if facing the projector).
    pub cosine: bool,
    /// Per-pixel pitch from the tilted tangent plane (off: the facing footprint).
    pub angle_aware_pitch: bool,
    /// Merge all exposures (off: the first exposure only).
    pub hdr: bool,
    /// The core's fit options (indirect handling among them).
    pub options: FitOptions,
}

impl Default for Compensation {
    fn default() -> Self {
        Self { cosine: true, angle_aware_pitch: true, hdr: true, options: FitOptions::default() }
    }
}

/// Fitted values of one pixel, per channel (R, G, B).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PixelFit {
    pub sigma_a: [f32; 3],
    pub sigma_s_prime: [f32; 3],
    pub ld_mm: [f32; 3],
    pub rd: [f32; 3],
    pub residual: [f32; 3],
    pub indirect: [f32; 3],
    pub confidence: [f32; 3],
}

/// Fits every pixel; returns the fits and the mask.
pub fn fit_pixels(
    merged: &Merged,
    geometry: &[Option<PixelGeometry>],
    tables: &[ScatterTable; 3],
    compensation: &Compensation,
    progress: &(dyn Fn(u64) + Sync),
) -> (Vec<PixelFit>, Vec<Reason>) {
    let p = tables[0].spec().stripes.period_px();
    let full = merged.of(PatternImage::FullyLit).expect("validated sequences have a fully lit image");
    let stripes: Vec<&[[f32; 3]]> =
        (0..p).map(|index| merged.of(PatternImage::Stripe { index }).expect("validated")).collect();
    geometry
        .par_iter()
        .enumerate()
        .map(|(i, g)| {
            let out = fit_one(i, g.as_ref(), merged, full, &stripes, tables, compensation);
            progress(1);
            out
        })
        .unzip()
}

#[allow(clippy::too_many_arguments, reason = "one pixel's inputs, gathered by fit_pixels")]
fn fit_one(
    i: usize,
    g: Option<&PixelGeometry>,
    merged: &Merged,
    full: &[[f32; 3]],
    stripes: &[&[[f32; 3]]],
    tables: &[ScatterTable; 3],
    compensation: &Compensation,
) -> (PixelFit, Reason) {
    if merged.non_finite[i] {
        return (PixelFit::default(), Reason::NonFinite);
    }
    let Some(g) = g else { return (PixelFit::default(), Reason::Undecodable) };
    if g.cos_projector < MIN_COSINE {
        return (PixelFit::default(), Reason::GrazingProjector);
    }
    if g.cos_camera < MIN_COSINE {
        return (PixelFit::default(), Reason::GrazingCamera);
    }
    if merged.saturated[i] {
        return (PixelFit::default(), Reason::Saturated);
    }
    // Without the cosine correction the pixel is taken to face the projector (the
    // distance falloff stays corrected).
    let irradiance = if compensation.cosine { g.irradiance } else { g.irradiance / g.cos_projector };
    let pitch = if compensation.angle_aware_pitch { g.pitch_mm } else { g.facing_pitch_mm };
    let mut fit = PixelFit::default();
    let mut reason = if g.discontinuity { Reason::Discontinuity } else { Reason::Fitted };
    let mut profile = vec![0.0; stripes.len()];
    for c in 0..3 {
        let rd = f64::from(full[i][c]) / irradiance;
        for (v, s) in profile.iter_mut().zip(stripes) {
            *v = f64::from(s[i][c]) / irradiance;
        }
        // The decoded column fixes the phase: 3x faster than estimating it per channel,
        // at the same accuracy (measured on the default capture).
        let input = ProfileInput { rd, pitch_mm: pitch, profile: &profile, column_px: Some(g.column_px) };
        let Ok(result) = fit_profile(&tables[c], &input, &compensation.options) else {
            return (PixelFit::default(), Reason::NoEstimate);
        };
        let Some(e) = result.estimate else {
            let why = if result.flags.contains(FitFlags::LOW_SIGNAL)
                || result.flags.contains(FitFlags::NO_MODULATION)
            {
                Reason::LowSignal
            } else {
                Reason::NoEstimate
            };
            return (PixelFit::default(), why);
        };
        if reason == Reason::Fitted
            && (result.flags.contains(FitFlags::LD_AT_TABLE_MIN)
                || result.flags.contains(FitFlags::LD_AT_TABLE_MAX)
                || result.flags.contains(FitFlags::RD_BEYOND_TABLE))
        {
            reason = Reason::TableEdge;
        }
        fit.sigma_a[c] = e.sigma_a as f32;
        fit.sigma_s_prime[c] = e.sigma_s_prime as f32;
        fit.ld_mm[c] = e.ld_mm as f32;
        fit.rd[c] = e.rd as f32;
        fit.residual[c] = result.residual as f32;
        fit.indirect[c] = (result.indirect * irradiance) as f32;
        fit.confidence[c] = result.confidence as f32;
    }
    (fit, reason)
}
