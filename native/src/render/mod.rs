//! Relighting a fitted face (issue 5): a light rig ([`rig`]), the face in texture space
//! ([`face`]), the parameters each texel renders with ([`Mode`]), and two renderers:
//! the f64 CPU reference ([`cpu`], the simulator's subsurface integral over 3-D
//! distances) and the GPU renderer (`dipolar-gpu`, through [`gpu`]).

pub mod cpu;
pub mod face;
pub mod gpu;
pub mod lights;
pub mod rig;

use anyhow::{Result, bail};
use dipolar_core::Medium;
use dipolar_core::presets::{self, Preset};
use face::Face;

/// One render's inputs, whichever the backend.
#[derive(Debug, Clone, Copy)]
pub struct Job<'a> {
    pub face: &'a Face,
    /// Media per texel ([`Mode::media`]).
    pub media: &'a [Option<[Medium; 3]>],
    pub lights: &'a lights::Lights,
    pub effects: cpu::Effects,
    pub view: &'a crate::scene::rig::Pinhole,
}

/// Which scattering parameters each texel renders with.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Mode {
    /// The fitted per-pixel maps (the face's mean where a pixel has no fit).
    Varying,
    /// The face's mean everywhere (the paper's Figure 1a and 2b comparisons).
    Average,
    /// A named literature set everywhere.
    Constant(&'static Preset),
}

impl Mode {
    /// `varying`, `average` or `constant:NAME` (a preset of `dipolar optics --list`).
    pub fn parse(text: &str) -> Result<Self> {
        match text {
            "varying" => Ok(Self::Varying),
            "average" => Ok(Self::Average),
            _ => match text.strip_prefix("constant:") {
                Some(name) => match presets::preset(name) {
                    Some(p) => Ok(Self::Constant(p)),
                    None => {
                        let names: Vec<&str> = presets::PRESETS.iter().map(|p| p.name).collect();
                        bail!("--mode {text}: no preset \"{name}\"; one of {}", names.join(", "))
                    }
                },
                None => bail!("--mode {text}: expected varying, average or constant:NAME"),
            },
        }
    }

    /// The media of every texel holding skin (`None` elsewhere), per channel.
    pub fn media(&self, face: &Face) -> Result<Vec<Option<[Medium; 3]>>> {
        let build = |sa: [f64; 3], ss: [f64; 3]| -> Result<[Medium; 3]> {
            let m = |c: usize| Medium::from_coefficients(sa[c], ss[c], face.eta);
            Ok([m(0)?, m(1)?, m(2)?])
        };
        let constant = match self {
            Self::Constant(p) => Some(build(p.sigma_a, p.sigma_s_prime)?),
            _ => None,
        };
        let mean = match constant {
            Some(m) => m,
            None => {
                let (sa, ss) = face.mean_coefficients()?;
                build(sa, ss)?
            }
        };
        Ok((0..face.depth_mm.len())
            .map(|i| {
                if face.depth_mm[i].is_nan() || face.depth_mm[i] <= 0.0 {
                    return None;
                }
                if *self == Self::Varying && face.usable(i) {
                    let (sa, ss) = (face.sigma_a[i].map(f64::from), face.sigma_s_prime[i].map(f64::from));
                    if let Ok(m) = build(sa, ss) {
                        return Some(m);
                    }
                }
                Some(mean)
            })
            .collect())
    }
}

#[cfg(test)]
mod tests;
