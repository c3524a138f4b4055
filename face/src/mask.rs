//! The mask: why a texel has no fitted parameters. Its codes are the values of
//! `mask.exr` and the `mask_codes` of `face.glb` and `report.json`; code and name are
//! stable across versions (`docs/face-format.md`), the sentence is what people read.

/// Why a pixel has no fitted parameters (`Fitted`: it has).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[repr(u8)]
pub enum Reason {
    /// Fitted: the maps hold its parameters.
    Fitted = 0,
    /// No skin, or the structured light does not decode (background, occluded).
    Undecodable = 1,
    /// The surface is seen by the projector at more than the fit's largest angle.
    GrazingProjector = 2,
    /// The surface is seen by the camera at more than the fit's largest angle.
    GrazingCamera = 3,
    /// Too little stripe modulation above the noise.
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
    /// The lenses' blur there leaves the stripes too little contrast to fit.
    BlurredOut = 10,
    /// The skin moved there during the capture more than the fit corrects (or an edge
    /// or the silhouette passed over the pixel).
    Moved = 11,
}

impl Reason {
    /// Every reason, in code order.
    pub const ALL: [Reason; 12] = [
        Reason::Fitted,
        Reason::Undecodable,
        Reason::GrazingProjector,
        Reason::GrazingCamera,
        Reason::LowSignal,
        Reason::Saturated,
        Reason::Discontinuity,
        Reason::TableEdge,
        Reason::NoEstimate,
        Reason::NonFinite,
        Reason::BlurredOut,
        Reason::Moved,
    ];

    /// The stable code (the value in `mask.exr`).
    pub fn code(self) -> u8 {
        self as u8
    }

    /// The reason of a code, if it is one.
    pub fn from_code(code: u8) -> Option<Self> {
        Self::ALL.get(usize::from(code)).copied()
    }

    /// The reason of a `mask.exr` sample (a float holding a code), if it is one.
    pub fn from_sample(sample: f32) -> Option<Self> {
        (sample.is_finite() && sample >= 0.0 && sample.fract() == 0.0 && sample < 256.0)
            .then(|| Self::from_code(sample as u8))
            .flatten()
    }

    /// The stable name (`report.json` pixel counts, `mask_codes`).
    pub fn name(self) -> &'static str {
        match self {
            Self::Fitted => "fitted",
            Self::Undecodable => "undecodable",
            Self::GrazingProjector => "grazing_projector",
            Self::GrazingCamera => "grazing_camera",
            Self::LowSignal => "low_signal",
            Self::Saturated => "saturated",
            Self::Discontinuity => "discontinuity",
            Self::TableEdge => "table_edge",
            Self::NoEstimate => "no_estimate",
            Self::NonFinite => "non_finite",
            Self::BlurredOut => "blurred_out",
            Self::Moved => "moved",
        }
    }

    /// What the reason means, in words a page shows.
    pub fn sentence(self) -> &'static str {
        match self {
            Self::Fitted => "fitted",
            Self::Undecodable => "undecodable: no skin, or the structured light does not decode",
            Self::GrazingProjector => "grazing to the projector",
            Self::GrazingCamera => "grazing to the camera",
            Self::LowSignal => "low signal (no stripe modulation)",
            Self::Saturated => "saturated at every exposure",
            Self::Discontinuity => "at a depth discontinuity",
            Self::TableEdge => "ld or rd at the edge of the lookup table",
            Self::NoEstimate => "the fit found no valid medium",
            Self::NonFinite => "a frame read NaN or an infinity here",
            Self::BlurredOut => "the lenses blur the stripes out here (focus them, or use wider stripes)",
            Self::Moved => "the skin moved here during the capture more than the fit corrects",
        }
    }

    /// `mask_codes` as written into `face.glb` and `report.json`: code and name of each.
    pub fn codes_json() -> serde_json::Value {
        Self::ALL.iter().map(|r| serde_json::json!({ "code": r.code(), "reason": r.name() })).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_are_their_positions_and_names_are_unique() {
        for (i, r) in Reason::ALL.iter().enumerate() {
            assert_eq!(usize::from(r.code()), i);
            assert_eq!(Reason::from_code(r.code()), Some(*r));
            assert_eq!(Reason::from_sample(f32::from(r.code())), Some(*r));
            assert!(Reason::ALL.iter().filter(|o| o.name() == r.name()).count() == 1);
        }
        assert_eq!(Reason::from_code(Reason::ALL.len() as u8), None);
        for bad in [f32::NAN, -1.0, 0.5, Reason::ALL.len() as f32, f32::INFINITY, 1e9] {
            assert_eq!(Reason::from_sample(bad), None, "{bad}");
        }
    }
}
