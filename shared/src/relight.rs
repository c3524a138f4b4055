//! What each texel of a fitted face is relit with: the parameter modes (`varying`,
//! `average`, `constant:NAME`) and the per-texel sum-of-Gaussians weights the GPU's
//! diffusion passes read. Shared by `dipolar render` and the web viewer, so both
//! choose parameters the same way.

use crate::medium::{Medium, MediumError};
use crate::presets::{self, Preset};
use crate::sog::SogTable;
use alloc::string::{String, ToString};
use alloc::vec;
use alloc::vec::Vec;
use core::fmt;

/// Which scattering parameters each texel renders with.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Mode {
    /// The fitted per-pixel maps (the face's mean where a pixel has no usable fit).
    Varying,
    /// The face's mean everywhere (the paper's Figure 1a and 2b comparisons).
    Average,
    /// A named literature set everywhere.
    Constant(&'static Preset),
}

/// Why a mode or a face's parameters were refused.
#[derive(Debug, Clone, PartialEq)]
pub enum ModeError {
    /// Not `varying`, `average` or `constant:NAME`.
    Unknown(String),
    /// `constant:NAME` with no such preset.
    NoPreset(String),
    /// `average` or `varying` on a face with no usable fitted texel.
    NothingFitted,
    /// The mean or preset is not a medium.
    Medium(MediumError),
}

impl fmt::Display for ModeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Unknown(t) => write!(f, "mode \"{t}\": expected varying, average or constant:NAME"),
            Self::NoPreset(n) => {
                write!(f, "no preset \"{n}\"; one of")?;
                for p in presets::PRESETS {
                    write!(f, " {}", p.name)?;
                }
                Ok(())
            }
            Self::NothingFitted => {
                write!(f, "the face has no fitted pixel: nothing to average (use constant:NAME)")
            }
            Self::Medium(e) => write!(f, "{e}"),
        }
    }
}

#[cfg(feature = "std")]
impl std::error::Error for ModeError {}

impl Mode {
    /// `varying`, `average` or `constant:NAME` (a preset of [`presets::PRESETS`]).
    pub fn parse(text: &str) -> Result<Self, ModeError> {
        match text {
            "varying" => Ok(Self::Varying),
            "average" => Ok(Self::Average),
            _ => match text.strip_prefix("constant:") {
                Some(name) => presets::preset(name)
                    .map(Self::Constant)
                    .ok_or_else(|| ModeError::NoPreset(name.to_string())),
                None => Err(ModeError::Unknown(text.to_string())),
            },
        }
    }

    /// The name `parse` reads back.
    pub fn name(&self) -> String {
        match self {
            Self::Varying => "varying".into(),
            Self::Average => "average".into(),
            Self::Constant(p) => alloc::format!("constant:{}", p.name),
        }
    }
}

/// A fitted face's per-texel parameters, row-major over its texels.
#[derive(Debug, Clone, Copy)]
pub struct TexelMaps<'a> {
    /// The transport model the coefficients were fitted with.
    pub model: crate::Model,
    /// Relative index of refraction.
    pub eta: f64,
    /// Whether the texel holds skin (has a surface).
    pub skin: &'a [bool],
    /// Whether the fit succeeded there (mask code 0).
    pub fitted: &'a [bool],
    /// Fitted absorption, 1/mm.
    pub sigma_a: &'a [[f32; 3]],
    /// Fitted reduced scattering, 1/mm.
    pub sigma_s_prime: &'a [[f32; 3]],
}

impl TexelMaps<'_> {
    /// Whether texel `i` has fitted coefficients a medium can be built from.
    pub fn usable(&self, i: usize) -> bool {
        let ok = |v: &[f32; 3], min: f32| v.iter().all(|x| x.is_finite() && *x >= min && *x < 1e6);
        self.fitted[i] && ok(&self.sigma_a[i], 0.0) && ok(&self.sigma_s_prime[i], f32::MIN_POSITIVE)
    }

    /// Mean coefficients over usable texels, per channel (`average` mode).
    pub fn mean_coefficients(&self) -> Option<([f64; 3], [f64; 3])> {
        let mut n = 0usize;
        let (mut sa, mut ss) = ([0.0; 3], [0.0; 3]);
        for i in (0..self.fitted.len()).filter(|&i| self.usable(i)) {
            n += 1;
            for c in 0..3 {
                sa[c] += f64::from(self.sigma_a[i][c]);
                ss[c] += f64::from(self.sigma_s_prime[i][c]);
            }
        }
        (n > 0).then(|| (sa.map(|v| v / n as f64), ss.map(|v| v / n as f64)))
    }

    /// The media of every skin texel under `mode` (`None` where no skin).
    pub fn media(&self, mode: Mode) -> Result<Vec<Option<[Medium; 3]>>, ModeError> {
        let build = |sa: [f64; 3], ss: [f64; 3]| -> Result<[Medium; 3], MediumError> {
            let m = |c: usize| Medium::from_coefficients_in(self.model, sa[c], ss[c], self.eta);
            Ok([m(0)?, m(1)?, m(2)?])
        };
        let everywhere = match mode {
            Mode::Constant(p) => build(p.sigma_a, p.sigma_s_prime).map_err(ModeError::Medium)?,
            _ => {
                let (sa, ss) = self.mean_coefficients().ok_or(ModeError::NothingFitted)?;
                build(sa, ss).map_err(ModeError::Medium)?
            }
        };
        Ok((0..self.skin.len())
            .map(|i| {
                if !self.skin[i] {
                    return None;
                }
                if mode == Mode::Varying && self.usable(i) {
                    let (sa, ss) = (self.sigma_a[i].map(f64::from), self.sigma_s_prime[i].map(f64::from));
                    if let Ok(m) = build(sa, ss) {
                        return Some(m);
                    }
                }
                Some(everywhere)
            })
            .collect())
    }
}

/// One texel's weights in the GPU's layout: per channel, the basis weights `w_j` then
/// `Rd_total` (`out[c * (n + 1) + j]`, `n` Gaussians); zeros without a medium.
pub fn texel_weights_into(media: Option<&[Medium; 3]>, table: &SogTable, out: &mut [f32]) {
    let n = table.basis().variances_mm2().len();
    out[..3 * (n + 1)].fill(0.0);
    let Some(media) = media else { return };
    let mut w = vec![0.0; n];
    for (c, m) in media.iter().enumerate() {
        table.weights_into(m, &mut w);
        let row = &mut out[c * (n + 1)..(c + 1) * (n + 1)];
        row[..n].iter_mut().zip(&w).for_each(|(o, v)| *o = *v as f32);
        row[n] = m.rd() as f32;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sog::GaussianBasis;

    #[test]
    fn modes_parse_and_choose_parameters() {
        assert_eq!(Mode::parse("average"), Ok(Mode::Average));
        assert_eq!(Mode::parse("constant:skin1").unwrap().name(), "constant:skin1");
        assert!(matches!(Mode::parse("constant:nope"), Err(ModeError::NoPreset(_))));
        assert!(matches!(Mode::parse("<script>"), Err(ModeError::Unknown(_))));
        let skin = [true, true, true, false];
        let fitted = [true, false, true, true];
        let sigma_a = [[0.1; 3], [9.0; 3], [f32::NAN; 3], [0.2; 3]];
        let sigma_s_prime = [[1.0; 3]; 4];
        let maps = TexelMaps {
            model: crate::Model::Dipole,
            eta: 1.3,
            skin: &skin,
            fitted: &fitted,
            sigma_a: &sigma_a,
            sigma_s_prime: &sigma_s_prime,
        };
        // Usable: texels 0 and 3 (1 is unfitted, 2 NaN); the mean takes both.
        let mean = maps.mean_coefficients().unwrap().0;
        assert!(mean.iter().all(|m| (m - 0.15).abs() < 1e-7), "{mean:?}");
        let v = maps.media(Mode::Varying).unwrap();
        assert!(v[3].is_none());
        assert!((v[0].unwrap()[0].sigma_a() - f64::from(0.1f32)).abs() < 1e-12);
        assert!((v[1].unwrap()[0].sigma_a() - 0.15).abs() < 1e-6, "no fit: the mean");
        let none = TexelMaps { fitted: &[false; 4], ..maps };
        assert_eq!(none.media(Mode::Average), Err(ModeError::NothingFitted));
        assert!(none.media(Mode::Constant(presets::preset("skin2").unwrap())).is_ok());
    }

    #[test]
    fn weights_layout_holds_rd_total_last() {
        let table = SogTable::new(&GaussianBasis::skin(), crate::Model::Dipole, 1.3).unwrap();
        let m = Medium::from_coefficients(0.032, 0.74, 1.3).unwrap();
        let mut out = vec![1.0; 24];
        texel_weights_into(Some(&[m; 3]), &table, &mut out);
        let sum: f32 = out[..7].iter().sum();
        assert!((sum - out[7]).abs() < 1e-6 && (f64::from(out[7]) - m.rd()).abs() < 1e-6);
        texel_weights_into(None, &table, &mut out);
        assert!(out.iter().all(|v| *v == 0.0));
    }
}
