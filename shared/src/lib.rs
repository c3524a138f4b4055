//! `dipolar-core`: the optics of Dipolar, shared by the native tools and the web viewer.
//!
//! The crate implements `docs/method.md` sections 2, 3, 6 and 7 (its conventions:
//! section 9):
//!
//! | module | what |
//! |---|---|
//! | [`fresnel`] | `Fdr(eta)` and `A(eta)` |
//! | [`medium`] | a per-channel [`Medium`] from (`sigma_a`, `sigma_s_prime`) or (`rd`, `ld`), `Rd_total` and its inverse |
//! | [`dipole`] | the dipole's radial profile `Rd(r)`, line response `L(x)` and its Fourier transform |
//! | [`transport`] | the transport [`Model`] behind a medium's profiles: the dipole or a tabulated Monte Carlo walk |
//! | [`stripes`] | the stripe [`StripePattern`] and its lighting convention |
//! | [`sequence`] | the projector sequence (black, fully lit, stripes, Gray codes) and Gray decoding |
//! | [`synth`] | real-space synthesis of a point's stripe profile (the reference) |
//! | [`table`] | the per-channel [`ScatterTable`] over `rd` x `ld` |
//! | [`matching`] | fitting a measured profile against a table: [`fit_profile`] |
//! | [`sog`] | the sum-of-Gaussians approximation of `Rd(r)` for real-time rendering |
//! | [`presets`] | named coefficient sets from `docs/reference-values.md` |
//! | [`relight`] | parameter modes for relighting and the GPU's per-texel weights |
//! | [`bvh`] | a bounding-volume hierarchy over triangles: visibility and the nearest hit of a ray |
//! | [`camera`] | the camera model: a pinhole with a Brown-Conrady lens, rays and projection |
//! | [`bessel`], [`quadrature`] | `x K1(x)` and Gauss-Legendre rules the above rest on |
//! | [`rng`] | a small deterministic generator for synthetic data |
//!
//! # Conventions
//!
//! - Lengths are in millimetres and coefficients in 1/mm unless a name says
//!   otherwise (`_px`: projector pixels, `_mm`: millimetres).
//! - All arithmetic is `f64`. Tables store their shape values as `f32` (see [`table`]).
//! - Functions of a single number follow IEEE rules (NaN in, NaN out). The fit never
//!   returns NaN: unusable input yields [`FitFlags`] and no estimate.
//! - `#![no_std]` without the default `std` feature; `alloc` is required, maths is `libm`.
#![cfg_attr(not(feature = "std"), no_std)]
#![cfg_attr(
    test,
    expect(clippy::disallowed_macros, reason = "tests report measured figures on stdout (`--nocapture`)")
)]

extern crate alloc;

pub mod bessel;
pub mod bvh;
pub mod camera;
pub mod dipole;
pub mod fresnel;
pub mod matching;
pub mod medium;
pub mod presets;
pub mod quadrature;
pub mod relight;
pub mod rng;
pub mod sequence;
pub mod sog;
pub mod stripes;
pub mod synth;
pub mod table;
#[cfg(test)]
mod test_support;
pub mod transport;

pub use matching::{
    Estimate, FitFlags, FitOptions, Indirect, MatchDomain, ProfileFit, ProfileFitter, ProfileInput,
    SearchStart, WrongLength, fit_profile,
};
pub use medium::{Medium, MediumError};
pub use stripes::{Orientation, PatternError, StripePattern};
pub use table::{Channel, ScatterTable, TableError, TableSpec};
pub use transport::{McTable, Model};
