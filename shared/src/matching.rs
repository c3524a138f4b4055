//! Fitting a measured stripe profile against a [`ScatterTable`] (docs/method.md section
//! 6.4-6.5): area-normalise, find the phase, pick the row by `rd`, search the row for
//! the `ld` of least squared difference with a parabolic refinement, estimate and
//! remove constant indirect light, match again.
//!
//! The squared difference is evaluated in the discrete Fourier domain, where it equals
//! the profile-domain sum by Parseval's theorem and where a table entry turns into the
//! model at the pixel's own phase with one multiply-add per stored harmonic.
//!
//! Bad input never panics and never yields NaN: it yields [`FitFlags`], and no
//! [`Estimate`] where none can be made. Only a profile of the wrong length is an error.

use crate::camera::pixel_area::{self, PixelFootprint};
use crate::stripes::wrap;
use crate::table::ScatterTable;
use alloc::vec::Vec;
use core::f64::consts::PI;
use core::fmt;

mod flags;
mod lanes;
mod matcher;
pub use flags::FitFlags;
use matcher::{Found, Matcher};

/// A measured profile and what is known about its pixel.
#[derive(Debug, Clone, Copy)]
pub struct ProfileInput<'a> {
    /// Total diffuse reflectance of the pixel (from the fully lit image).
    pub rd: f64,
    /// Footprint of one projector pixel on the skin across the stripes, mm.
    pub pitch_mm: f64,
    /// The `P` readings, one per stripe image, in any linear unit.
    pub profile: &'a [f64],
    /// The point's continuous projector coordinate `u` across the stripes, if known.
    pub column_px: Option<f64>,
    /// The optics' line spread across the stripes at this pixel: a Gaussian's standard
    /// deviation in projector pixels (projector and camera defocus together, see
    /// [`crate::camera::defocus`]); 0 for sharp optics. The model profile is the
    /// skin's times the blur's transfer, harmonic by harmonic.
    pub blur_px: f64,
    /// The camera pixel's footprint across the stripes (it records the light over its
    /// area, [`crate::camera::pixel_area`]); [`PixelFootprint::POINT`] for a point
    /// sample. Its transfer multiplies the model as the blur's does.
    pub pixel: PixelFootprint,
}

/// Tuning of the search.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FitOptions {
    /// Stride of the coarse pass along the `ld` axis (1: exhaustive search).
    pub coarse_step: usize,
    /// Parabolic refinement between grid points (off: nearest grid point).
    pub parabolic: bool,
    /// How constant indirect light is handled.
    pub indirect: Indirect,
    /// What is compared: the whole profile, or only the magnitudes of its first few
    /// harmonics.
    pub domain: MatchDomain,
    /// Where the search along `ld` starts.
    pub start: SearchStart,
}

/// Where the search along the table row starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SearchStart {
    /// At the column whose ratio of the two lowest stripe harmonics matches the
    /// data's (offset and scale free), then downhill: a handful of evaluations. Falls
    /// back to [`SearchStart::CoarseScan`] when the ratio is undefined.
    HarmonicRatio,
    /// A coarse pass every `coarse_step` columns over the whole row.
    CoarseScan,
}

/// What the search compares between measured and model profiles.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MatchDomain {
    /// Every reading, at the pixel's phase (all stored harmonics, aliasing included):
    /// the exact least-squares fit of the method.
    Profile,
    /// The magnitudes `|D_j|` of harmonics `j = 1..=harmonics` (at most `P/2`): shift
    /// invariant, so no phase is needed, and a handful of numbers per candidate.
    /// Ignores aliasing of higher harmonics, which biases profiles sharper than a
    /// pixel or two (docs/method.md section 8, "first few Fourier harmonics").
    Magnitudes {
        /// Harmonics compared.
        harmonics: usize,
    },
    /// No search: the column where the model's ratio of the two lowest stripe harmonics
    /// `|M_b| / |M_a|` (falling with `ld`) equals the data's, between grid columns by
    /// interpolation. Offset, scale and phase free; two DFT bins of the data; aliasing
    /// and every other harmonic ignored, so noisier at high noise. Indirect light comes
    /// from the lower harmonic's scale (with [`Indirect::Harmonics`]); there is no
    /// residual or confidence (0, with [`FitFlags::FLAT_MINIMUM`]). A pattern without two
    /// such harmonics gets [`FitFlags::NO_ESTIMATE`].
    HarmonicRatio,
}

impl Default for FitOptions {
    fn default() -> Self {
        Self {
            coarse_step: 32,
            parabolic: true,
            indirect: Indirect::Harmonics,
            domain: MatchDomain::Profile,
            start: SearchStart::HarmonicRatio,
        }
    }
}

/// How constant indirect light `b` (the same in every reading) is handled.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Indirect {
    /// Assume there is none.
    Off,
    /// The paper's estimate (docs/method.md 6.5), repeated `rounds` times: match, then
    /// with the matched shape `m` (sum 1) and raw readings `p = S m + b`,
    /// `min p - (sum p) m_min = b (1 - P m_min)`; subtract `b`, match again.
    Minimum {
        /// Estimate-subtract-rematch rounds.
        rounds: usize,
    },
    /// Offset-free matching: a constant only changes the DC term of the profile, so
    /// match the harmonics alone, with a free scale (variable projection), and read
    /// `b` off the DC term. No iteration; uses every reading.
    Harmonics,
    /// The estimate of [`Indirect::Harmonics`] as it comes, for pooling over
    /// neighbours: `b` may come out negative (noise, a model that differs from the
    /// light), and the match stays the free-offset one. Clamping each pixel's `b` at zero
    /// would bias any average of them upward; the pool is clamped instead.
    Free,
    /// A known `b` per reading, in the input profile's unit (for example pooled from
    /// the neighbours' [`Indirect::Free`] estimates): subtracted from every reading
    /// before a match with no offset. Where it would leave under 5 % of the light,
    /// nothing is subtracted and the fit says [`FitFlags::INDIRECT_DOMINATES`].
    Given {
        /// Indirect light in each reading, the input profile's unit.
        per_reading: f64,
    },
}

/// The fitted medium of one pixel and channel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// Absorption, 1/mm.
    pub sigma_a: f64,
    /// Reduced scattering, 1/mm.
    pub sigma_s_prime: f64,
    /// Translucency, mm.
    pub ld_mm: f64,
    /// Reduced albedo.
    pub alpha_prime: f64,
    /// Total diffuse reflectance (the input's).
    pub rd: f64,
}

/// Result of [`fit_profile`]. Every number is finite.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProfileFit {
    /// The fitted medium, `None` when the input allows none (see `flags`).
    pub estimate: Option<Estimate>,
    /// Constant indirect light removed from each reading, in the input's unit.
    pub indirect: f64,
    /// RMS difference of the normalised profiles relative to the mean reading.
    pub residual: f64,
    /// Relative standard uncertainty of `ld` from the curvature and depth of the error
    /// minimum (least-squares estimate); 0 for a perfect fit, 1 when undetermined.
    pub ld_rel_uncertainty: f64,
    /// `exp(-ld_rel_uncertainty / 0.05)`: 1 for a sharp, exact minimum, 0.37 at 5 %.
    pub confidence: f64,
    /// The projector coordinate used (given, or estimated from the profile).
    pub column_px: f64,
    /// What was unusual.
    pub flags: FitFlags,
}

impl ProfileFit {
    fn failed(flags: FitFlags) -> Self {
        Self {
            estimate: None,
            indirect: 0.0,
            residual: 0.0,
            ld_rel_uncertainty: 1.0,
            confidence: 0.0,
            column_px: 0.0,
            flags,
        }
    }
}

/// The one structural error: a profile whose length is not the stripe period.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct WrongLength {
    /// `P` of the table's stripe pattern.
    pub expected: usize,
    /// Readings given.
    pub got: usize,
}

impl fmt::Display for WrongLength {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "profile has {} readings, the stripe sequence has {}", self.got, self.expected)
    }
}

#[cfg(feature = "std")]
impl std::error::Error for WrongLength {}

/// Modulation `(max - min) / max` below which a profile counts as flat.
const FLAT_MODULATION: f64 = 1e-6;
/// Smallest fraction of the readings' sum that the matched stripe shape must explain
/// when the offset is free; below it the offset "dominates".
const MIN_MODULATED_FRACTION: f64 = 0.05;
/// Smallest transfer of the stripes' first harmonic through the optics' blur that is
/// fitted: below it (a blur wider than about 0.4 periods) the stripes are washed out.
const MIN_BLUR_TRANSFER: f64 = 0.05;
/// Most alternations of column refinement and `ld` search when the column is estimated.
const PHASE_ROUNDS: usize = 6;

/// Fits one profile. See the module documentation for the steps. For many profiles
/// against one table, [`ProfileFitter`] reuses its buffers.
pub fn fit_profile(
    table: &ScatterTable,
    input: &ProfileInput<'_>,
    options: &FitOptions,
) -> Result<ProfileFit, WrongLength> {
    ProfileFitter::new(table).fit(input, options)
}

/// [`fit_profile`] with buffers kept from one profile to the next (one per thread).
pub struct ProfileFitter<'t> {
    table: &'t ScatterTable,
    matcher: Matcher<'t>,
    raw: Vec<f64>,
}

impl<'t> ProfileFitter<'t> {
    /// A fitter for profiles against `table`.
    pub fn new(table: &'t ScatterTable) -> Self {
        let p = table.spec().stripes.period_px() as usize;
        Self { table, matcher: Matcher::new(table), raw: Vec::with_capacity(p) }
    }

    /// Fits one profile, as [`fit_profile`] does.
    pub fn fit(&mut self, input: &ProfileInput<'_>, options: &FitOptions) -> Result<ProfileFit, WrongLength> {
        let table = self.table;
        let spec = table.spec();
        let p = spec.stripes.period_px() as usize;
        if input.profile.len() != p {
            return Err(WrongLength { expected: p, got: input.profile.len() });
        }
        let mut flags = FitFlags::empty();
        if !input.rd.is_finite() || !input.pitch_mm.is_finite() || !lanes::all_finite(input.profile) {
            return Ok(ProfileFit::failed(FitFlags::NON_FINITE_INPUT));
        }
        if !(input.rd > 0.0 && input.rd < 1.0) {
            return Ok(ProfileFit::failed(FitFlags::RD_OUT_OF_RANGE));
        }
        if input.pitch_mm <= 0.0 {
            return Ok(ProfileFit::failed(FitFlags::INVALID_PITCH));
        }
        if !(input.blur_px >= 0.0 && input.blur_px.is_finite()) {
            return Ok(ProfileFit::failed(FitFlags::INVALID_BLUR));
        }
        if !input.pixel.is_finite() {
            return Ok(ProfileFit::failed(FitFlags::INVALID_BLUR));
        }
        let per_period = 1.0 / p as f64;
        let first = crate::camera::defocus::gaussian_transfer(input.blur_px, per_period)
            * pixel_area::transfer(input.pixel, per_period);
        if first < MIN_BLUR_TRANSFER {
            return Ok(ProfileFit::failed(FitFlags::BLURRED_OUT));
        }
        self.matcher.set_blur(input.blur_px, input.pixel);
        // Work on readings scaled to a largest magnitude in [0.5, 2): no sum or DFT can
        // overflow. The scale is a power of two, so scaling is exact (and a product).
        let (lowest, highest) = lanes::min_max(input.profile);
        let largest = highest.max(-lowest).max(0.0);
        if largest == 0.0 {
            return Ok(ProfileFit::failed(FitFlags::LOW_SIGNAL));
        }
        // `largest = m 2^e`, m in [0.5, 1); e clamped so that 2^-e and 2^e stay finite.
        let exponent = libm::frexp(largest).1.clamp(-1021, 1023);
        let (scale, magnitude) = (libm::ldexp(1.0, -exponent), libm::ldexp(1.0, exponent));
        let raw = &mut self.raw;
        raw.clear();
        raw.extend(input.profile.iter().map(|v| v * scale));
        // Rounding is monotone, so the scaled extremes are the extremes scaled.
        let (mut min, mut max) = (lowest * scale, highest * scale);
        let mut sum = lanes::sum(raw);
        let mut given = 0.0;
        if let Indirect::Given { per_reading } = options.indirect {
            if !per_reading.is_finite() {
                return Ok(ProfileFit::failed(FitFlags::NON_FINITE_INPUT));
            }
            let b = per_reading * scale;
            let left = sum - p as f64 * b;
            if left < MIN_MODULATED_FRACTION * sum {
                flags |= FitFlags::INDIRECT_DOMINATES;
            } else if b != 0.0 {
                raw.iter_mut().for_each(|v| *v -= b);
                (min, max, sum, given) = (min - b, max - b, left, b);
            }
        }
        if min < 0.0 {
            flags |= FitFlags::NEGATIVE_SAMPLES;
        }
        if !(sum > 0.0 && max > 0.0 && sum.is_finite()) {
            return Ok(ProfileFit::failed(flags | FitFlags::LOW_SIGNAL));
        }
        if (max - min) / max < FLAT_MODULATION {
            return Ok(ProfileFit::failed(flags | FitFlags::NO_MODULATION));
        }

        if options.domain == MatchDomain::HarmonicRatio {
            let matcher = &mut self.matcher;
            let column = input.column_px.filter(|c| c.is_finite()).unwrap_or(0.0);
            let Some((x, scale)) = matcher.ratio_only(input.rd, raw, &mut flags) else {
                return Ok(ProfileFit::failed(flags | FitFlags::NO_ESTIMATE));
            };
            // As for the harmonics: normalised readings p / sum = kappa m + b / sum.
            let mut indirect = given;
            if matches!(options.indirect, Indirect::Harmonics | Indirect::Free) {
                let b = offset_from_scale(scale, sum, p);
                let free = options.indirect == Indirect::Free;
                if scale < MIN_MODULATED_FRACTION {
                    flags |= FitFlags::INDIRECT_DOMINATES;
                } else if b.is_finite() && (b > 0.0 || free) {
                    indirect = b;
                }
            }
            let found = Found { x, ssd: 0.0, curvature: 0.0, scale };
            return Ok(matcher.finish(found, input, indirect * magnitude, column, flags));
        }
        let column = match input.column_px {
            Some(c) if c.is_finite() => c,
            given => {
                if given.is_some() {
                    flags |= FitFlags::NON_FINITE_INPUT;
                }
                flags |= FitFlags::PHASE_ESTIMATED;
                estimate_column(raw, spec.stripes.width_px(), table.twiddle())
            }
        };
        let magnitudes = match options.domain {
            MatchDomain::Magnitudes { harmonics } => harmonics.clamp(1, p / 2),
            MatchDomain::Profile | MatchDomain::HarmonicRatio => 0,
        };
        let matcher = &mut self.matcher;
        matcher.start(input.rd, raw, column, magnitudes, &mut flags);

        let mut indirect = given;
        let free_offset = matches!(options.indirect, Indirect::Harmonics | Indirect::Free);
        let mut best = matcher.search(options, free_offset, None);
        if flags.contains(FitFlags::PHASE_ESTIMATED) && options.domain == MatchDomain::Profile {
            // The first harmonic's phase is biased for sharp profiles (aliasing): refine
            // the column by a shrinking pattern search on the error, match again, and
            // repeat while that still lowers the error (phase and ld are coupled).
            for _ in 0..PHASE_ROUNDS {
                matcher.refine_column(best.x, free_offset);
                let next = matcher.search(options, free_offset, Some(best.x));
                let improved = next.ssd < best.ssd * (1.0 - 1e-9);
                best = next;
                if !improved {
                    break;
                }
            }
        }
        let column = matcher.column;
        match options.indirect {
            Indirect::Off | Indirect::Given { .. } => {}
            Indirect::Free => {
                let b = offset_from_scale(best.scale, sum, p);
                if best.scale < MIN_MODULATED_FRACTION {
                    flags |= FitFlags::INDIRECT_DOMINATES;
                } else if b.is_finite() {
                    indirect = b;
                }
            }
            Indirect::Harmonics => {
                let b = offset_from_scale(best.scale, sum, p);
                if best.scale < MIN_MODULATED_FRACTION {
                    // Under 5 % of the light would be the stripes' own: not a fit to trust.
                    flags |= FitFlags::INDIRECT_DOMINATES;
                    best = matcher.search(options, false, None);
                } else if b > 0.0 && b.is_finite() {
                    indirect = b;
                } else {
                    // More modulation than the shape allows: no light to remove, so match
                    // with the offset fixed at zero (near the free-offset minimum).
                    best = matcher.search(options, false, Some(best.x));
                }
            }
            Indirect::Minimum { rounds } => {
                for _ in 0..rounds {
                    let model = matcher.model_profile(&best);
                    let b = offset_from_minima(raw, &model).max(-indirect); // total stays >= 0
                    let s: f64 = raw.iter().sum();
                    if b.abs() <= 1e-12 * s {
                        break;
                    }
                    if s - p as f64 * b <= 0.0 {
                        flags |= FitFlags::INDIRECT_DOMINATES;
                        break;
                    }
                    indirect += b;
                    raw.iter_mut().for_each(|v| *v -= b);
                    matcher.load(raw);
                    best = matcher.search(options, false, Some(best.x));
                }
            }
        }
        Ok(matcher.finish(best, input, indirect * magnitude, column, flags))
    }
}

/// The constant `b` per reading a free-offset match implies: normalised readings
/// `p / sum = kappa m + b / sum` sum to 1, and the shape `m` to 1, so `P b = (1 - kappa) sum`.
fn offset_from_scale(kappa: f64, sum: f64, p: usize) -> f64 {
    (1.0 - kappa) / p as f64 * sum
}

/// Nayar-style `b` from the minima: `(min p - S' m_min) / (1 - P m_min)`.
fn offset_from_minima(raw: &[f64], model: &[f64]) -> f64 {
    let m_min = model.iter().cloned().fold(f64::MAX, f64::min);
    let p_min = raw.iter().cloned().fold(f64::MAX, f64::min);
    let s: f64 = raw.iter().sum();
    let denom = 1.0 - raw.len() as f64 * m_min;
    if denom <= 1e-6 { 0.0 } else { (p_min - s * m_min) / denom }
}

/// The first harmonic's phase: a box of width `w` lit around `u` peaks at image
/// `k = u - w/2`, so `arg D_1 = 2 pi (w/2 - u) / P`.
fn estimate_column(profile: &[f64], width_px: u32, twiddle: &[(f64, f64)]) -> f64 {
    let p = profile.len() as f64;
    let (mut re, mut im) = (0.0, 0.0);
    for (v, (c, s)) in profile.iter().zip(twiddle) {
        re += v * c;
        im -= v * s;
    }
    let arg = libm::atan2(im, re);
    wrap(0.5 * f64::from(width_px) - arg * p / (2.0 * PI), p)
}

#[cfg(test)]
mod tests;
