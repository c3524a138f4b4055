//! The face's maps: one EXR each, in the capture camera's pixel grid, named and
//! channelled as below. `maps/NAME.exr` of a face directory holds 32-bit floats; the
//! same map embedded in `face.glb` is stored as compactly as its values allow (its
//! `bundle` storage: half floats for all but depth; `docs/face-format.md`).

use crate::exr::Storage;

/// One map of a face.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MapSpec {
    /// The map's name: `maps/NAME.exr`, the key in `face.glb`'s and `report.json`'s map lists.
    pub name: &'static str,
    /// Its channels.
    pub channels: &'static [&'static str],
    /// The unit of its values, as the viewer labels a scale.
    pub unit: &'static str,
    /// Whether a bundle must carry it (the viewer relights with these).
    pub required: bool,
    /// Whether the viewer can overlay it in false colour (a share link may name it).
    pub overlay: bool,
    /// How `face.glb` stores it.
    pub bundle: Storage,
}

const RGB: &[&str] = &["R", "G", "B"];
const Y: &[&str] = &["Y"];

/// Every map a face has, in the order they are written.
pub const MAPS: [MapSpec; 10] = [
    MapSpec {
        name: "sigma_a",
        channels: RGB,
        unit: "1/mm",
        required: true,
        overlay: true,
        bundle: Storage::Half,
    },
    MapSpec {
        name: "sigma_s_prime",
        channels: RGB,
        unit: "1/mm",
        required: true,
        overlay: true,
        bundle: Storage::Half,
    },
    MapSpec { name: "ld", channels: RGB, unit: "mm", required: false, overlay: true, bundle: Storage::Half },
    MapSpec {
        name: "rd",
        channels: RGB,
        unit: "fraction of the light in",
        required: false,
        overlay: true,
        bundle: Storage::Half,
    },
    MapSpec {
        name: "residual",
        channels: RGB,
        unit: "relative to the mean reading",
        required: false,
        overlay: true,
        bundle: Storage::Half8,
    },
    MapSpec {
        name: "indirect",
        channels: RGB,
        unit: "irradiance-normalised exitance",
        required: false,
        overlay: true,
        bundle: Storage::Half,
    },
    MapSpec {
        name: "confidence",
        channels: RGB,
        unit: "1 sharp, 0.37 at 5 % uncertainty",
        required: false,
        overlay: true,
        bundle: Storage::Half8,
    },
    MapSpec { name: "mask", channels: Y, unit: "", required: true, overlay: true, bundle: Storage::Half },
    MapSpec {
        name: "depth",
        channels: Y,
        unit: "mm",
        required: true,
        overlay: false,
        bundle: Storage::Float24,
    },
    MapSpec {
        name: "normal",
        channels: RGB,
        unit: "",
        required: true,
        overlay: false,
        bundle: Storage::Half,
    },
];

/// The map called `name`, if a face has one.
pub fn spec(name: &str) -> Option<&'static MapSpec> {
    MAPS.iter().find(|m| m.name == name)
}

/// The unit of map `name`'s values ("" for none or an unknown map).
pub fn unit(name: &str) -> &'static str {
    spec(name).map_or("", |m| m.unit)
}

/// The maps the viewer can overlay, in [`MAPS`] order.
pub fn overlays() -> impl Iterator<Item = &'static MapSpec> {
    MAPS.iter().filter(|m| m.overlay)
}

/// The maps a bundle must carry.
pub fn required() -> impl Iterator<Item = &'static MapSpec> {
    MAPS.iter().filter(|m| m.required)
}
