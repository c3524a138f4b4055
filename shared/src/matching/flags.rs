//! What the fit noticed about a pixel: a small bit set, serialisable by name.

use core::ops::{BitOr, BitOrAssign};

/// Conditions met during a fit. Flags with "no estimate" in their description leave
/// [`super::ProfileFit::estimate`] empty; the others qualify an estimate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Hash)]
pub struct FitFlags(u32);

macro_rules! flags {
    ($($(#[$doc:meta])* $name:ident = $bit:expr, $text:expr;)*) => {
        impl FitFlags {
            $($(#[$doc])* pub const $name: Self = Self(1 << $bit);)*
            /// Every flag with its stable name (used in JSON output and the docs).
            pub const ALL: &'static [(Self, &'static str)] = &[$((Self::$name, $text)),*];
        }
    };
}

flags! {
    /// NaN or infinity in `rd`, `pitch_mm` or a reading (no estimate), or in the column (then estimated).
    NON_FINITE_INPUT = 0, "non_finite_input";
    /// `rd` outside (0, 1): no medium has it (no estimate).
    RD_OUT_OF_RANGE = 1, "rd_out_of_range";
    /// `pitch_mm` not > 0 (no estimate).
    INVALID_PITCH = 2, "invalid_pitch";
    /// Readings sum to <= 0 (no estimate).
    LOW_SIGNAL = 3, "low_signal";
    /// Readings are constant: no shape to match (no estimate).
    NO_MODULATION = 4, "no_modulation";
    /// Some readings are negative (noise after black-level subtraction); fitted anyway.
    NEGATIVE_SAMPLES = 5, "negative_samples";
    /// The column was not given (or not finite) and was estimated from the profile.
    PHASE_ESTIMATED = 6, "phase_estimated";
    /// `rd` outside the table's rows: the edge row's shape was used.
    RD_BEYOND_TABLE = 7, "rd_beyond_table";
    /// Best match at the table's smallest `ld`: the true `ld` may be smaller.
    LD_AT_TABLE_MIN = 8, "ld_at_table_min";
    /// Best match at the table's largest `ld`: the true `ld` may be larger.
    LD_AT_TABLE_MAX = 9, "ld_at_table_max";
    /// The error has no curvature at its minimum: `ld` is undetermined.
    FLAT_MINIMUM = 10, "flat_minimum";
    /// The matched profile is sharper than the table's harmonics resolve.
    MODEL_TRUNCATED = 11, "model_truncated";
    /// The estimated indirect light would leave (almost) no stripe signal: under 5 % of
    /// the readings explained by the stripes. Fitted without removing it.
    INDIRECT_DOMINATES = 12, "indirect_dominates";
    /// The matched parameters do not form a valid medium (no estimate).
    NO_ESTIMATE = 13, "no_estimate";
    /// `blur_px` negative or not finite (no estimate).
    INVALID_BLUR = 14, "invalid_blur";
    /// The optics' blur leaves under 5 % of the stripes' first harmonic: no shape left
    /// to match (no estimate).
    BLURRED_OUT = 15, "blurred_out";
}

impl FitFlags {
    /// No flags.
    pub const fn empty() -> Self {
        Self(0)
    }
    /// Whether every flag of `other` is set.
    pub const fn contains(self, other: Self) -> bool {
        self.0 & other.0 == other.0
    }
    /// Whether no flag is set.
    pub const fn is_empty(self) -> bool {
        self.0 == 0
    }
    /// The raw bits (stable: bit `i` is the `i`-th entry of [`FitFlags::ALL`]).
    pub const fn bits(self) -> u32 {
        self.0
    }
    /// Names of the flags set, in bit order.
    pub fn names(self) -> impl Iterator<Item = &'static str> {
        Self::ALL.iter().filter(move |(f, _)| self.contains(*f)).map(|(_, n)| *n)
    }
}

impl BitOr for FitFlags {
    type Output = Self;
    fn bitor(self, rhs: Self) -> Self {
        Self(self.0 | rhs.0)
    }
}

impl BitOrAssign for FitFlags {
    fn bitor_assign(&mut self, rhs: Self) {
        self.0 |= rhs.0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_unique_and_bits_follow_order() {
        for (i, (f, _)) in FitFlags::ALL.iter().enumerate() {
            assert_eq!(f.bits(), 1 << i);
        }
        let both = FitFlags::LOW_SIGNAL | FitFlags::NEGATIVE_SAMPLES;
        assert_eq!(both.names().collect::<alloc::vec::Vec<_>>(), ["low_signal", "negative_samples"]);
        assert!(FitFlags::empty().is_empty());
    }
}
