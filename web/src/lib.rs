//! `dipolar-web`: the browser viewer's crate (wasm32), driven by `www/main.js`.
//!
//! | module | what |
//! |---|---|
//! | [`texels`] | the bundle as the GPU renderer's input under a parameter mode |
//! | [`state`] | the share link's state (`dipolar-view/2`, `docs/share-link.md`): parsing and validation |
//! | [`frame`] | the state as the renderer's camera and lights, and canvas pixels as rays |
//! | [`probe`] | what lies under a canvas pixel: the face point, its texel and the maps' values there |
//! | [`overlay`] | parameter maps and the mask in false colour, and their colour scales |
//! | `viewer` | (wasm32 only) the page's `Viewer`: the face resident on WebGPU, redrawn on change |
//!
//! The face bundle it loads is `dipolar-face`'s (the same reader `dipolar` uses). All
//! but `viewer` build and run natively too, where `dipolar render --view` renders a
//! share link's state.

pub mod frame;
pub mod overlay;
pub mod probe;
pub mod state;
pub mod texels;
#[cfg(target_arch = "wasm32")]
pub mod viewer;
