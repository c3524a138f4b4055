//! The projector's capture sequence (docs/method.md section 3): black, fully lit, the
//! stripe sequence (with motion references among its images when asked for), and
//! binary-reflected Gray codes with their inverses for projector columns and rows;
//! plus the decoding of those codes.
//!
//! The order and the names here are the `dipolar-patterns/1` format
//! (`docs/pattern-sequence.md`): the capture directory lists frames by these names,
//! the simulator renders them, the fit decodes them.

use crate::stripes::{StripePattern, wrap};
use alloc::format;
use alloc::string::String;
use alloc::vec::Vec;

/// A projector coordinate axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Axis {
    /// Projector columns (codes vary along x).
    Column,
    /// Projector rows (codes vary along y).
    Row,
}

/// One projector image of the sequence.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PatternImage {
    /// Everything dark: the black level of camera and projector.
    Black,
    /// Everything lit: total diffuse reflectance, and the reflectance standard.
    FullyLit,
    /// Image `index` (`k`) of the stripe sequence.
    Stripe {
        /// `k = 0..P-1`.
        index: u32,
    },
    /// Bit `bit` (0 = most significant) of the Gray code of the coordinate along `axis`.
    Gray {
        /// Which coordinate.
        axis: Axis,
        /// Bit position, most significant first.
        bit: u32,
        /// The inverse image (lit where the code bit is 0).
        inverted: bool,
    },
    /// Image `shift` of motion reference `index`: a sinusoidal fringe across the
    /// stripes of period [`REFERENCE_PERIOD_PX`], shifted by `shift / 3` of it. The three
    /// of a reference, shown together among the stripe images, give the projector
    /// coordinate a camera pixel sees modulo the period whatever the skin (their phase),
    /// so that the fit can follow the skin's motion.
    Fringe {
        /// Which reference, in capture order.
        index: u32,
        /// `0..REFERENCE_SHIFTS`.
        shift: u32,
    },
}

/// Which images a capture sequence has.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SequenceSpec {
    /// Projector width, pixels.
    pub width_px: u32,
    /// Projector height, pixels.
    pub height_px: u32,
    /// The stripe sequence.
    pub stripes: StripePattern,
    /// Gray codes of the columns (for triangulation and the stripe period).
    pub gray_columns: bool,
    /// Gray codes of the rows.
    pub gray_rows: bool,
    /// A motion reference (its [`REFERENCE_SHIFTS`] [`PatternImage::Fringe`] images)
    /// before the first stripe image, after every `references_every` stripe images and
    /// after the last; 0: none.
    pub references_every: u32,
}

/// Levels of the projector's pattern images: 8-bit (what `dipolar patterns` writes and
/// a projector shows), so a fringe's levels are steps of 1/255.
pub const PROJECTOR_LEVELS: f64 = 255.0;

/// Period of the motion references' fringes, projector pixels: long against the
/// skin's blur (so they keep their contrast), short enough that a camera pixel's
/// reading of a tenth of a pixel's move is well above its noise.
pub const REFERENCE_PERIOD_PX: f64 = 64.0;

/// Images per motion reference: the fewest phase shifts whose phase does not depend on
/// the skin's reflectance or the light's offset.
pub const REFERENCE_SHIFTS: u32 = 3;

/// Bits needed to code `0..n - 1` (at least 1).
pub fn gray_bits(n: u32) -> u32 {
    (32 - n.saturating_sub(1).leading_zeros()).max(1)
}

/// Binary-reflected Gray code of `v`.
pub fn gray_encode(v: u32) -> u32 {
    v ^ (v >> 1)
}

/// Inverse of [`gray_encode`].
pub fn gray_decode(mut g: u32) -> u32 {
    let mut shift = 1;
    while shift < 32 {
        g ^= g >> shift;
        shift <<= 1;
    }
    g
}

impl SequenceSpec {
    /// The images in capture order: black, fully lit, stripes `0..P` (with the motion
    /// references' fringes, shift 0 to 2, before stripe 0, after every
    /// `references_every` stripes and after the last), then for columns and rows each
    /// Gray bit, most significant first, pattern then inverse.
    pub fn images(&self) -> Vec<PatternImage> {
        let mut out = alloc::vec![PatternImage::Black, PatternImage::FullyLit];
        let p = self.stripes.period_px();
        let mut references = 0;
        let mut reference = |out: &mut Vec<PatternImage>| {
            for shift in 0..REFERENCE_SHIFTS {
                out.push(PatternImage::Fringe { index: references, shift });
            }
            references += 1;
        };
        for index in 0..p {
            if self.references_every > 0 && index % self.references_every == 0 {
                reference(&mut out);
            }
            out.push(PatternImage::Stripe { index });
        }
        if self.references_every > 0 {
            reference(&mut out);
        }
        for (axis, on, n) in
            [(Axis::Column, self.gray_columns, self.width_px), (Axis::Row, self.gray_rows, self.height_px)]
        {
            if on {
                for bit in 0..gray_bits(n) {
                    for inverted in [false, true] {
                        out.push(PatternImage::Gray { axis, bit, inverted });
                    }
                }
            }
        }
        out
    }

    /// The level `image` shows at projector pixel (`column`, `row`), 0 (dark) to 1 (lit):
    /// 0 or 1 but for a fringe, whose level is
    /// `(1 + cos(2 pi (x + 1/2) / L - 2 pi shift / 3)) / 2` of the coordinate `x` across
    /// the stripes (`L` = [`REFERENCE_PERIOD_PX`]), rounded to [`PROJECTOR_LEVELS`].
    pub fn level(&self, image: PatternImage, column: u32, row: u32) -> f64 {
        match image {
            PatternImage::Fringe { shift, .. } => {
                let x = match self.stripes.orientation() {
                    crate::Orientation::Vertical => column,
                    crate::Orientation::Horizontal => row,
                };
                let level = 0.5 * (1.0 + libm::cos(fringe_angle(f64::from(x) + 0.5, shift)));
                libm::round(level.clamp(0.0, 1.0) * PROJECTOR_LEVELS) / PROJECTOR_LEVELS
            }
            _ => f64::from(u8::from(self.is_lit(image, column, row))),
        }
    }

    /// Whether `image` lights projector pixel (`column`, `row`) (a fringe: at half its
    /// range or more; [`SequenceSpec::level`] is what it shows).
    pub fn is_lit(&self, image: PatternImage, column: u32, row: u32) -> bool {
        match image {
            PatternImage::Black => false,
            PatternImage::FullyLit => true,
            PatternImage::Fringe { .. } => self.level(image, column, row) >= 0.5,
            PatternImage::Stripe { index } => {
                self.stripes.is_lit_at(index, i64::from(column), i64::from(row))
            }
            PatternImage::Gray { axis, bit, inverted } => {
                let (v, n) = match axis {
                    Axis::Column => (column, self.width_px),
                    Axis::Row => (row, self.height_px),
                };
                let bits = gray_bits(n);
                let on = bit < bits && (gray_encode(v) >> (bits - 1 - bit)) & 1 == 1;
                on != inverted
            }
        }
    }
}

impl PatternImage {
    /// Stable name, used as the file stem in pattern and capture directories:
    /// `black`, `full`, `stripe-07`, `gray-col-03`, `gray-col-03-inv`, `gray-row-00`,
    /// `fringe-02-0`, `fringe-02-1`, `fringe-02-2`...
    pub fn name(&self) -> String {
        match *self {
            Self::Black => "black".into(),
            Self::FullyLit => "full".into(),
            Self::Stripe { index } => format!("stripe-{index:02}"),
            Self::Gray { axis, bit, inverted } => {
                let a = match axis {
                    Axis::Column => "col",
                    Axis::Row => "row",
                };
                format!("gray-{a}-{bit:02}{}", if inverted { "-inv" } else { "" })
            }
            Self::Fringe { index, shift } => format!("fringe-{index:02}-{shift}"),
        }
    }
}

/// The angle of a fringe image's cosine at coordinate `x` (projector pixels, pixel
/// centres at `+1/2`): `2 pi x / L - 2 pi shift / 3`.
fn fringe_angle(x: f64, shift: u32) -> f64 {
    let tau = 2.0 * core::f64::consts::PI;
    tau * x / REFERENCE_PERIOD_PX - tau * f64::from(shift) / f64::from(REFERENCE_SHIFTS)
}

/// The coordinate across the stripes (modulo [`REFERENCE_PERIOD_PX`], in `[0, L)`,
/// pixel centres at integers) that a motion reference's three readings
/// (`I_s = A + B cos(theta - 2 pi s / 3)`) say, and their modulation `B / A`; `None`
/// where they are not finite or all equal.
pub fn fringe_coordinate(readings: [f64; 3]) -> Option<(f64, f64)> {
    let [i0, i1, i2] = readings;
    // theta = atan2(sqrt(3) (I1 - I2), 2 I0 - I1 - I2); A the mean, B the amplitude.
    let (y, x) = (libm::sqrt(3.0) * (i1 - i2), 2.0 * i0 - i1 - i2);
    let a = (i0 + i1 + i2) / 3.0;
    let b = libm::sqrt(x * x + y * y) / 3.0;
    if !(a.is_finite() && b.is_finite() && b > 0.0 && a > 0.0) {
        return None;
    }
    let theta = libm::atan2(y, x);
    let tau = 2.0 * core::f64::consts::PI;
    Some((wrap(theta / tau * REFERENCE_PERIOD_PX - 0.5, REFERENCE_PERIOD_PX), b / a))
}

/// A decoded Gray code at one camera pixel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct GrayReading {
    /// The coordinate, from the bits down to the first uncertain one (those below are
    /// taken as 0): exact when `certain_bits` equals the code length.
    pub value: u32,
    /// Leading bits whose pattern and inverse differed by at least the threshold.
    pub certain_bits: u32,
}

impl GrayReading {
    /// Width of the coordinate interval the reading pins down: `2^(bits - certain_bits)`
    /// (`bits` at most 32).
    pub fn resolution(&self, bits: u32) -> u64 {
        1u64 << (bits.min(32) - self.certain_bits.min(bits.min(32)))
    }
}

/// Decodes one pixel's Gray code from `(pattern, inverse)` readings per bit, most
/// significant first. A bit is `pattern > inverse`; it is *certain* when the two differ
/// by at least `min_contrast` (e.g. a fraction of the fully lit minus black reading):
/// subsurface scattering blurs the finest bits first, so decoding stops at the first
/// uncertain bit rather than guessing (docs/method.md section 3).
///
/// At most 32 bits are read (further readings are ignored); a `min_contrast` of 0 or
/// less counts equal readings as uncertain all the same.
pub fn decode_gray(readings: &[(f64, f64)], min_contrast: f64) -> GrayReading {
    let readings = &readings[..readings.len().min(32)];
    let min_contrast = if min_contrast > 0.0 { min_contrast } else { f64::MIN_POSITIVE };
    let bits = readings.len() as u32;
    let mut gray = 0u32;
    let mut certain_bits = 0;
    for (i, &(pattern, inverse)) in readings.iter().enumerate() {
        let d = pattern - inverse;
        // Written so that a NaN reading or threshold counts as uncertain.
        let certain = d.abs() >= min_contrast;
        if !certain {
            break;
        }
        if d > 0.0 {
            gray |= 1 << (bits - 1 - i as u32);
        }
        certain_bits += 1;
    }
    // Uncertain low bits read as 0 in the Gray domain; decode and keep the interval start.
    let low = bits - certain_bits;
    let value = if low >= 32 { 0 } else { (gray_decode(gray) >> low) << low };
    GrayReading { value, certain_bits }
}

/// Combines a coarse coordinate with the stripe phase `u` (known modulo the period):
/// the coordinate congruent to `u` modulo `period` nearest to `coarse`; an exact tie
/// goes to the lower one. `period` must be > 0. From a [`GrayReading`], pass the
/// centre of its interval (`value + resolution / 2`); the result is right when the
/// interval is at most one period wide (for P = 40: at most 5 uncertain bits).
pub fn unwrap_phase(coarse: f64, phase: f64, period: f64) -> f64 {
    let base = coarse - wrap(coarse - phase, period);
    let up = base + period;
    if (up - coarse).abs() < (coarse - base).abs() { up } else { base }
}

#[cfg(test)]
mod tests;
