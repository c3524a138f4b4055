//! The light rig, `dipolar-lights/1` (`docs/lights-format.md`): projectors with a
//! pattern, spotlights, an ambient term, and which effects the renderer computes.
//!
//! Every light's irradiance is in the simulator's units: `intensity` is the
//! irradiance on a surface facing the light at `reference_distance_mm`, falling off as
//! the inverse square and the cosine of incidence.

use crate::scene::View;
use anyhow::{Context, Result, bail};
use serde::Deserialize;
use std::path::Path;

/// The version this build reads.
pub const FORMAT: &str = "dipolar-lights/1";
/// Most lights of each kind (the GPU's uniform arrays are this long).
pub const MAX_LIGHTS: usize = dipolar_gpu::MAX_LIGHTS;

/// A parsed, validated light rig.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Rig {
    pub format: String,
    /// Irradiance everywhere, RGB (no visibility).
    #[serde(default)]
    pub ambient: [f64; 3],
    /// Visibility from each light (shadows); off: every light reaches every point facing it.
    #[serde(default)]
    pub shadows: bool,
    /// Light diffuses under the skin; off: local reflection `Rd_total E` only.
    #[serde(default = "yes")]
    pub subsurface: bool,
    /// Camera RGB to output RGB, rows.
    #[serde(default = "identity")]
    pub colour_matrix: [[f64; 3]; 3],
    /// A viewpoint other than the capture camera's (`--camera rig`).
    #[serde(default)]
    pub camera: Option<ViewSpec>,
    #[serde(default, rename = "projector")]
    pub projectors: Vec<Projector>,
    #[serde(default, rename = "spotlight")]
    pub spotlights: Vec<Spotlight>,
}

fn yes() -> bool {
    true
}

fn identity() -> [[f64; 3]; 3] {
    [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
}

fn reference_distance() -> f64 {
    1000.0
}

fn white() -> [f64; 3] {
    [1.0, 1.0, 1.0]
}

/// A pinhole pose as in scene files.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ViewSpec {
    pub resolution: [u32; 2],
    pub fov_deg: f64,
    pub position_mm: [f64; 3],
    pub look_at_mm: [f64; 3],
    #[serde(default = "crate::scene::up")]
    pub up: [f64; 3],
}

impl ViewSpec {
    /// As the scene's view type.
    pub fn view(&self) -> View {
        View {
            resolution: self.resolution,
            fov_deg: self.fov_deg,
            position_mm: self.position_mm,
            look_at_mm: self.look_at_mm,
            up: self.up,
            distortion: [0.0; 5],
        }
    }
}

/// A projector: a pinhole that emits its pattern.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Projector {
    #[serde(flatten)]
    pub pose: ViewSpec,
    #[serde(default = "crate::scene::one")]
    pub intensity: f64,
    #[serde(default = "reference_distance")]
    pub reference_distance_mm: f64,
    pub pattern: Pattern,
}

/// What a projector shows, in its pixels (`u` right, `v` down, pixel `(u, v)` covering
/// `[u, u+1) x [v, v+1)`); a pixel is lit by its centre's value.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase", deny_unknown_fields)]
pub enum Pattern {
    /// Parallel stripes: `width_px` lit in every `period_px`, across the direction at
    /// `angle_deg` from the `u` axis (0: vertical stripes), shifted by `phase_px`.
    Stripes {
        period_px: f64,
        width_px: f64,
        #[serde(default)]
        angle_deg: f64,
        #[serde(default)]
        phase_px: f64,
        #[serde(default = "white")]
        colour: [f64; 3],
    },
    /// One line of light `width_px` wide, `offset_px` from the image centre across
    /// `angle_deg` (the paper's single-stripe comparisons).
    Line {
        width_px: f64,
        #[serde(default)]
        offset_px: f64,
        #[serde(default)]
        angle_deg: f64,
        #[serde(default = "white")]
        colour: [f64; 3],
    },
    /// A PNG (sRGB, 8 or 16 bit) stretched over the projector's pixels (nearest pixel).
    Image { path: String },
}

/// A spotlight: a point light inside a cone with a soft edge.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Spotlight {
    pub position_mm: [f64; 3],
    pub look_at_mm: [f64; 3],
    /// Half angle of the cone, degrees.
    pub cone_deg: f64,
    /// Width of the soft edge inside the cone, degrees (smoothstep from full to none).
    #[serde(default)]
    pub softness_deg: f64,
    #[serde(default = "white")]
    pub colour: [f64; 3],
    #[serde(default = "crate::scene::one")]
    pub intensity: f64,
    #[serde(default = "reference_distance")]
    pub reference_distance_mm: f64,
}

/// A rig with its image patterns loaded (linear RGB per projector pixel, row-major).
#[derive(Debug, Clone)]
pub struct LoadedRig {
    pub rig: Rig,
    /// Per projector: the image pattern's pixels, if it has one.
    pub images: Vec<Option<Vec<[f32; 3]>>>,
}

/// Reads and validates a rig file; image patterns are read relative to it.
pub fn load(path: &Path) -> Result<LoadedRig> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("{}: cannot read the light rig", path.display()))?;
    parse(&text, path)
}

/// Parses and validates a rig; `path` names it in errors and anchors image paths.
pub fn parse(text: &str, path: &Path) -> Result<LoadedRig> {
    let rig: Rig =
        toml::from_str(text).with_context(|| format!("{}: not a valid light rig", path.display()))?;
    let at = |key: &str| format!("{}: {key}", path.display());
    if rig.format != FORMAT {
        bail!("{}: format = \"{}\": this build reads \"{FORMAT}\"", path.display(), rig.format);
    }
    if rig.projectors.len() > MAX_LIGHTS || rig.spotlights.len() > MAX_LIGHTS {
        bail!("{}: at most {MAX_LIGHTS} projectors and {MAX_LIGHTS} spotlights", path.display());
    }
    non_negative(&rig.ambient, &at("ambient"))?;
    if rig.colour_matrix.iter().flatten().any(|v| !(v.is_finite() && v.abs() <= 1e6)) {
        bail!("{}: entries must be finite, within 1e6", at("colour_matrix"));
    }
    if let Some(camera) = &rig.camera {
        crate::scene::check_view("camera", camera.view(), &at)?;
    }
    let mut images = Vec::new();
    for (i, p) in rig.projectors.iter().enumerate() {
        let name = format!("projector[{i}]");
        crate::scene::check_view(&name, p.pose.view(), &at)?;
        strength(p.intensity, p.reference_distance_mm, &at(&name))?;
        images.push(match &p.pattern {
            Pattern::Stripes { period_px, width_px, angle_deg, phase_px, colour } => {
                if !(period_px.is_finite() && *period_px >= 1.0 && *period_px <= 1e5) {
                    bail!("{}: {period_px}: 1 to 1e5 pixels", at(&format!("{name}.pattern.period_px")));
                }
                if !(width_px.is_finite() && *width_px >= 0.0 && width_px <= period_px) {
                    bail!("{}: {width_px}: 0 to period_px", at(&format!("{name}.pattern.width_px")));
                }
                finite(&[*angle_deg, *phase_px], &at(&format!("{name}.pattern")))?;
                non_negative(colour, &at(&format!("{name}.pattern.colour")))?;
                None
            }
            Pattern::Line { width_px, offset_px, angle_deg, colour } => {
                if !(width_px.is_finite() && *width_px >= 0.0 && *width_px <= 1e5) {
                    bail!("{}: {width_px}: 0 to 1e5 pixels", at(&format!("{name}.pattern.width_px")));
                }
                finite(&[*angle_deg, *offset_px], &at(&format!("{name}.pattern")))?;
                non_negative(colour, &at(&format!("{name}.pattern.colour")))?;
                None
            }
            Pattern::Image { path: file } => {
                let full = path.parent().unwrap_or(Path::new(".")).join(file);
                Some(
                    read_pattern(&full, p.pose.resolution)
                        .with_context(|| at(&format!("{name}.pattern.path")))?,
                )
            }
        });
    }
    for (i, s) in rig.spotlights.iter().enumerate() {
        let name = format!("spotlight[{i}]");
        finite(&[s.position_mm, s.look_at_mm].concat(), &at(&name))?;
        if (glam::DVec3::from(s.look_at_mm) - glam::DVec3::from(s.position_mm)).length() < 1e-6 {
            bail!("{}: looks at its own position", at(&name));
        }
        if !(s.cone_deg > 0.0 && s.cone_deg < 89.0) {
            bail!("{}: {}: between 0 and 89 degrees", at(&format!("{name}.cone_deg")), s.cone_deg);
        }
        if !(s.softness_deg >= 0.0 && s.softness_deg <= s.cone_deg) {
            bail!("{}: {}: 0 to cone_deg", at(&format!("{name}.softness_deg")), s.softness_deg);
        }
        strength(s.intensity, s.reference_distance_mm, &at(&name))?;
        non_negative(&s.colour, &at(&format!("{name}.colour")))?;
    }
    Ok(LoadedRig { rig, images })
}

/// An image pattern as linear RGB, checked against the projector's resolution.
fn read_pattern(path: &Path, resolution: [u32; 2]) -> Result<Vec<[f32; 3]>> {
    let img = image::open(path).with_context(|| format!("{}: cannot read the PNG", path.display()))?;
    let img = img.to_rgb32f();
    if [img.width(), img.height()] != resolution {
        bail!(
            "{}: {}x{} pixels, but the projector has {}x{}: resize it to the projector",
            path.display(),
            img.width(),
            img.height(),
            resolution[0],
            resolution[1]
        );
    }
    let linear = |s: f32| if s <= 0.04045 { s / 12.92 } else { ((s + 0.055) / 1.055).powf(2.4) };
    Ok(img.pixels().map(|p| [linear(p[0]), linear(p[1]), linear(p[2])]).collect())
}

fn finite(v: &[f64], at: &str) -> Result<()> {
    if v.iter().all(|x| x.is_finite() && x.abs() <= 1e9) {
        Ok(())
    } else {
        bail!("{at}: values must be finite, within 1e9")
    }
}

fn non_negative(v: &[f64], at: &str) -> Result<()> {
    if v.iter().all(|x| x.is_finite() && *x >= 0.0 && *x <= 1e6) {
        Ok(())
    } else {
        bail!("{at}: {v:?}: each finite, 0 to 1e6")
    }
}

fn strength(intensity: f64, distance: f64, at: &str) -> Result<()> {
    if !(intensity.is_finite() && (0.0..=1e6).contains(&intensity)) {
        bail!("{at}.intensity: {intensity}: 0 to 1e6");
    }
    if !(distance.is_finite() && distance > 0.0 && distance <= 1e9) {
        bail!("{at}.reference_distance_mm: {distance}: finite and > 0");
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    const RIG: &str = r#"
format = "dipolar-lights/1"
ambient = [0.01, 0.01, 0.01]
shadows = true

[[projector]]
resolution = [800, 600]
fov_deg = 30
position_mm = [0, 0, 600]
look_at_mm = [0, 0, 0]
pattern = { kind = "stripes", period_px = 40, width_px = 10 }

[[spotlight]]
position_mm = [300, 200, 500]
look_at_mm = [0, 0, 0]
cone_deg = 15
softness_deg = 5
"#;

    #[test]
    fn a_rig_parses_with_its_defaults() {
        let r = parse(RIG, Path::new("rig.toml")).unwrap().rig;
        assert!(r.shadows && r.subsurface);
        assert_eq!(r.projectors[0].pose.up, [0.0, 1.0, 0.0]);
        assert_eq!(r.spotlights[0].intensity, 1.0);
        assert_eq!(r.colour_matrix, identity());
    }

    #[test]
    fn bad_rigs_name_the_key() {
        for (from, to, key) in [
            ("period_px = 40", "period_px = 0.5", "period_px"),
            ("width_px = 10", "width_px = 50", "width_px"),
            ("cone_deg = 15", "cone_deg = 95", "cone_deg"),
            ("softness_deg = 5", "softness_deg = 25", "softness_deg"),
            ("ambient = [0.01, 0.01, 0.01]", "ambient = [-1, 0, 0]", "ambient"),
            ("dipolar-lights/1", "dipolar-lights/9", "this build reads"),
            ("fov_deg = 30", "fov_deg = 300", "fov_deg"),
            ("shadows = true", "shadow = true", "unknown field"),
        ] {
            let text = RIG.replace(from, to);
            let e = format!("{:#}", parse(&text, Path::new("rig.toml")).unwrap_err());
            assert!(e.contains(key), "{from} -> {to}: {e}");
        }
    }
}
