//! `dipolar-face`: the face format, owned once for the two sides that use it. `dipolar
//! fit` writes a face (a directory of maps, `face.glb`, `report.json`); `dipolar render`,
//! `dipolar site` and the web viewer read it. Everything both sides must agree on lives
//! here, so no copy can drift (`docs/face-format.md` is the contract for other tools):
//!
//! | module | what |
//! |---|---|
//! | [`bundle`] | `face.glb` read from untrusted bytes ([`bundle::parse`]) and written ([`bundle::write`]) |
//! | [`maps`] | the table of maps: names, channels, units, which a bundle needs |
//! | [`mask`] | the mask codes: [`Reason`] with its stable code, name and sentence |
//! | [`exr`] | EXR to and from bytes (every EXR of the project: maps, ground truth, frames) |
//! | [`camera`] | the camera record as files carry it, and the core's pinhole model it stands for |
//!
//! The crate knows nothing of the fit, files or the GPU; it builds for wasm32.

pub mod bundle;
pub mod camera;
pub mod exr;
pub mod maps;
pub mod mask;

pub use bundle::{Bundle, BundleError, Map};
pub use camera::PinholeRecord;
pub use mask::Reason;

/// The face directory's format (`report.json` `format`).
pub const FORMAT: &str = "dipolar-face/1";
/// The glTF vendor extension on `face.glb`'s material that makes it a face bundle.
pub const EXTENSION: &str = "DIPOLAR_subsurface";
/// The extension version this build writes, and the newest it reads (3 added `model`;
/// 4 embeds the maps as compactly as their values allow, `storage`).
pub const VERSION: u64 = 4;
/// The oldest extension version this build reads (2: no `model`, so the dipole).
pub const MIN_VERSION: u64 = 2;
