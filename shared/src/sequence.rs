//! The projector's capture sequence (docs/method.md section 3): black, fully lit, the
//! stripe sequence, and binary-reflected Gray codes with their inverses for projector
//! columns and rows; plus the decoding of those codes.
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
}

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
    /// The images in capture order: black, fully lit, stripes `0..P`, then for columns
    /// and rows each Gray bit, most significant first, pattern then inverse.
    pub fn images(&self) -> Vec<PatternImage> {
        let mut out = alloc::vec![PatternImage::Black, PatternImage::FullyLit];
        out.extend((0..self.stripes.period_px()).map(|index| PatternImage::Stripe { index }));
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

    /// Whether `image` lights projector pixel (`column`, `row`).
    pub fn is_lit(&self, image: PatternImage, column: u32, row: u32) -> bool {
        match image {
            PatternImage::Black => false,
            PatternImage::FullyLit => true,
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
    /// `black`, `full`, `stripe-07`, `gray-col-03`, `gray-col-03-inv`, `gray-row-00`...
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
        }
    }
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
