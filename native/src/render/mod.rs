//! Relighting a fitted face: a light rig ([`rig`]), the face in texture space
//! ([`face`]), the parameters each texel renders with ([`Mode`]), and two renderers:
//! the f64 CPU reference ([`cpu`], the simulator's subsurface integral over 3-D
//! distances) and the GPU renderer (`dipolar-gpu`, through [`gpu`]).

pub mod cpu;
pub mod face;
pub mod gpu;
pub mod lights;
pub mod rig;
pub mod view;

use anyhow::Result;
use dipolar_core::Medium;
use dipolar_core::relight::TexelMaps;
use face::Face;

/// One render's inputs, whichever the backend.
#[derive(Debug, Clone, Copy)]
pub struct Job<'a> {
    pub face: &'a Face,
    /// Media per texel ([`media`]).
    pub media: &'a [Option<[Medium; 3]>],
    pub lights: &'a lights::Lights,
    pub effects: cpu::Effects,
    pub view: &'a dipolar_core::camera::Pinhole,
}

pub use dipolar_core::relight::Mode;

/// The media of every skin texel of `face` under `mode` (`None` where no skin), as
/// the web viewer chooses them (`dipolar_core::relight`).
pub fn media(face: &Face, mode: Mode) -> Result<Vec<Option<[Medium; 3]>>> {
    let skin: Vec<bool> = face.depth_mm.iter().map(|d| d.is_finite() && *d > 0.0).collect();
    let maps = TexelMaps {
        model: face.model,
        eta: face.eta,
        skin: &skin,
        fitted: &face.fitted,
        sigma_a: &face.sigma_a,
        sigma_s_prime: &face.sigma_s_prime,
    };
    maps.media(mode).map_err(|e| anyhow::anyhow!("--mode {}: {e}", mode.name()))
}

/// Checks that `bytes` are a face bundle the viewer can show (the face format's reader,
/// the viewer's own).
pub fn check_bundle(bytes: &[u8]) -> Result<()> {
    dipolar_face::bundle::parse(bytes)?;
    Ok(())
}

#[cfg(test)]
mod tests;
