//! `dipolar-web`: the browser viewer's crate (wasm32).
//!
//! Today: [`bundle`] reads a self-contained face bundle (`face.glb` with its maps and
//! camera embedded, `docs/face-format.md`) from bytes, as the browser fetches it, and
//! [`texels`] turns it into the GPU renderer's input under a parameter mode. Both build
//! for `wasm32-unknown-unknown` (checked by `cargo xtask test`) and run natively, where
//! `tests/cli.rs` reads the bundle `dipolar fit` writes. The page itself (canvas,
//! controls, share links; issue 6) is still to come.

pub mod bundle;
pub mod state;
pub mod texels;
#[cfg(target_arch = "wasm32")]
pub mod viewer;
