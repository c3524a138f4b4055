//! The stripe sequence (docs/method.md section 3).
//!
//! **Convention**, used by every part of the project: image `k` (`k = 0..P-1`)
//! lights the projector pixels whose coordinate `c` across the stripes satisfies
//! `(c - k) mod P < w`; pixel `c` covers the continuous interval `[c, c + 1)`.
//! For [`Orientation::Vertical`] stripes `c` is the projector column, for
//! [`Orientation::Horizontal`] the row.

use core::fmt;

/// Which projector coordinate the stripes vary along.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Orientation {
    /// Vertical stripes: lit or dark by projector column.
    #[default]
    Vertical,
    /// Horizontal stripes: lit or dark by projector row.
    Horizontal,
}

/// Why a stripe pattern was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PatternError {
    /// The stripe must be at least one pixel wide.
    ZeroWidth,
    /// Without a gap every image is fully lit: the sequence carries no profile.
    ZeroGap,
    /// The period exceeds [`StripePattern::MAX_PERIOD`].
    PeriodTooLong(u64),
}

impl fmt::Display for PatternError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::ZeroWidth => write!(f, "stripe width must be at least 1 projector pixel"),
            Self::ZeroGap => {
                write!(f, "stripe gap must be at least 1 projector pixel (a gap of 0 lights everything)")
            }
            Self::PeriodTooLong(p) => {
                write!(f, "stripe period {p} exceeds the maximum of {} pixels", StripePattern::MAX_PERIOD)
            }
        }
    }
}

#[cfg(feature = "std")]
impl std::error::Error for PatternError {}

/// Stripes `width_px` wide with `gap_px` dark pixels between them, shifted by one
/// pixel per image: `P = width + gap` images.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StripePattern {
    width_px: u32,
    gap_px: u32,
    orientation: Orientation,
}

impl Default for StripePattern {
    /// The published compromise: 8 lit, 32 dark, 40 images, vertical.
    fn default() -> Self {
        Self { width_px: 8, gap_px: 32, orientation: Orientation::Vertical }
    }
}

impl StripePattern {
    /// Longest period accepted: beyond it a capture would take thousands of images.
    pub const MAX_PERIOD: u32 = 1024;

    /// A pattern of `width_px` lit and `gap_px` dark pixels.
    pub fn new(width_px: u32, gap_px: u32, orientation: Orientation) -> Result<Self, PatternError> {
        if width_px == 0 {
            return Err(PatternError::ZeroWidth);
        }
        if gap_px == 0 {
            return Err(PatternError::ZeroGap);
        }
        let period = u64::from(width_px) + u64::from(gap_px);
        if period > u64::from(Self::MAX_PERIOD) {
            return Err(PatternError::PeriodTooLong(period));
        }
        Ok(Self { width_px, gap_px, orientation })
    }

    /// Lit pixels per stripe, `w`.
    pub fn width_px(&self) -> u32 {
        self.width_px
    }
    /// Dark pixels between stripes, `g`.
    pub fn gap_px(&self) -> u32 {
        self.gap_px
    }
    /// Period `P = w + g`, also the number of images in the sequence.
    pub fn period_px(&self) -> u32 {
        self.width_px + self.gap_px
    }
    /// Which coordinate the stripes vary along.
    pub fn orientation(&self) -> Orientation {
        self.orientation
    }
    /// Fraction of the surface each image lights, `w / P`.
    pub fn lit_fraction(&self) -> f64 {
        f64::from(self.width_px) / f64::from(self.period_px())
    }

    /// Whether image `k` lights pixel coordinate `c`: `(c - k) mod P < w`.
    pub fn is_lit(&self, image: u32, c: i64) -> bool {
        let p = i64::from(self.period_px());
        (c - i64::from(image)).rem_euclid(p) < i64::from(self.width_px)
    }

    /// Whether image `k` lights projector pixel (`column`, `row`), by orientation.
    pub fn is_lit_at(&self, image: u32, column: i64, row: i64) -> bool {
        match self.orientation {
            Orientation::Vertical => self.is_lit(image, column),
            Orientation::Horizontal => self.is_lit(image, row),
        }
    }
}

/// `x` modulo `period` in `[0, period)` (the no-std `f64::rem_euclid`).
pub fn wrap(x: f64, period: f64) -> f64 {
    let r = libm::fmod(x, period);
    let r = if r < 0.0 { r + period } else { r };
    if r >= period { 0.0 } else { r }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_pixel_is_lit_in_exactly_w_images() {
        for (w, g) in [(8, 32), (1, 1), (3, 7), (16, 16)] {
            let s = StripePattern::new(w, g, Orientation::Vertical).unwrap();
            for c in -100..100 {
                let lit = (0..s.period_px()).filter(|&k| s.is_lit(k, c)).count();
                assert_eq!(lit, w as usize, "pattern {w}/{g}, pixel {c}");
            }
        }
    }

    #[test]
    fn image_zero_lights_pixels_zero_to_w() {
        let s = StripePattern::default();
        assert!((0..8).all(|c| s.is_lit(0, c)) && !s.is_lit(0, 8) && !s.is_lit(0, -1) && s.is_lit(0, 40));
        assert!(s.is_lit(1, 8) && !s.is_lit(1, 0));
        let h = StripePattern::new(8, 32, Orientation::Horizontal).unwrap();
        assert!(h.is_lit_at(0, 100, 3) && !h.is_lit_at(0, 3, 100));
    }

    #[test]
    fn wrap_matches_rem_euclid() {
        for x in [-81.5, -40.0, -1e-18, 0.0, 3.25, 39.999, 40.0, 1e9 + 0.5] {
            let w = wrap(x, 40.0);
            assert!((0.0..40.0).contains(&w), "{x}: {w}");
            // std's rem_euclid can round up to the period itself (-1e-18 -> 40.0).
            let r = x.rem_euclid(40.0);
            assert_eq!(w, if r == 40.0 { 0.0 } else { r }, "{x}");
        }
    }

    #[test]
    fn refuses_degenerate_patterns() {
        assert_eq!(StripePattern::new(0, 32, Orientation::Vertical), Err(PatternError::ZeroWidth));
        assert_eq!(StripePattern::new(8, 0, Orientation::Vertical), Err(PatternError::ZeroGap));
        assert!(StripePattern::new(u32::MAX, u32::MAX, Orientation::Vertical).is_err());
    }
}
