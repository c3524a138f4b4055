//! Scene files (`dipolar-scene/1`, `docs/scene-format.md`): the virtual rig the
//! simulator renders. Parsing rejects unknown keys (a typo is an error, not a silent
//! default) and validates every value with its key in the message.

pub mod head;
pub mod mesh_file;
pub mod motion;
pub mod raster;
pub mod regions;
pub mod skin_maps;

use anyhow::{Context, Result, bail};
use dipolar_core::camera::falloff::BrightnessMap;
use dipolar_core::camera::{Cfa, Defocus, Distortion, Falloff, Pinhole};
use dipolar_core::{Orientation, StripePattern};
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// The one format version this build reads.
pub const FORMAT: &str = "dipolar-scene/1";

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    pub format: String,
    #[serde(default)]
    pub name: Option<String>,
    pub head: Head,
    pub skin: Skin,
    pub camera: Camera,
    pub projector: Projector,
    #[serde(default)]
    pub patterns: Patterns,
    #[serde(default)]
    pub capture: Capture,
    #[serde(default)]
    pub effects: Effects,
    /// How the head moves during the capture (used when `effects.motion`).
    #[serde(default)]
    pub motion: motion::Motion,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Head {
    /// `builtin` (= `builtin:head`), `builtin:plane`, or a `.glb`/`.gltf` path relative
    /// to the scene file.
    pub mesh: String,
    /// Millimetres per mesh unit.
    #[serde(default = "one")]
    pub mm_per_unit: f64,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Skin {
    /// `female` or `male` (Table 2 regions on the face), or `uniform:NAME` with a
    /// preset of `dipolar profiles --list-presets`; or absent, with both maps given.
    #[serde(default)]
    pub preset: Option<String>,
    /// RGB EXR of `sigma_a` (1/mm) in the mesh's UV space, relative to the scene file.
    #[serde(default)]
    pub sigma_a_map: Option<String>,
    /// RGB EXR of `sigma_s'` (1/mm) in the mesh's UV space.
    #[serde(default)]
    pub sigma_s_prime_map: Option<String>,
    #[serde(default = "default_eta")]
    pub eta: f64,
    /// Transport model of the skin's profiles: `dipole` (default) or `mc`.
    #[serde(default)]
    pub model: crate::model::ModelKind,
    /// Centre of the head frame the regions are placed in, mm (default: the built-in
    /// head's origin, or the mesh's bounding-box centre).
    #[serde(default)]
    pub region_centre_mm: Option<[f64; 3]>,
    /// Half-axes of that frame, mm (default: 75, 110, 95 for the built-in head, or the
    /// mesh's bounding-box half-extents).
    #[serde(default)]
    pub region_half_axes_mm: Option<[f64; 3]>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Camera {
    pub resolution: [u32; 2],
    /// Horizontal field of view, degrees.
    pub fov_deg: f64,
    pub position_mm: [f64; 3],
    pub look_at_mm: [f64; 3],
    #[serde(default = "up")]
    pub up: [f64; 3],
    #[serde(default = "bit_depth")]
    pub bit_depth: u32,
    /// Black level, fraction of full scale.
    #[serde(default)]
    pub black_level: f64,
    /// Read noise, standard deviation as a fraction of full scale.
    #[serde(default)]
    pub read_noise: f64,
    /// Electrons at full scale (sets shot noise).
    #[serde(default = "full_well")]
    pub full_well_e: f64,
    /// Fraction of full scale that unit radiance (a perfect white surface facing the
    /// projector at its look-at point, fully lit) reaches at exposure 1.
    #[serde(default = "exposure_gain")]
    pub exposure_gain: f64,
    /// Defocus blur, standard deviation in camera pixels (used when `effects.defocus`):
    /// everywhere without an aperture, else at the focal plane (the lens's floor).
    #[serde(default = "camera_blur")]
    pub blur_px: f64,
    /// Distance along the optical axis in focus, mm (with `aperture_mm`).
    #[serde(default)]
    pub focus_mm: f64,
    /// Entrance pupil diameter, mm (default 0: no depth of field, `blur_px` everywhere).
    /// With it, blur grows away from `focus_mm` as a thin lens's does
    /// (`dipolar_core::camera::defocus`).
    #[serde(default)]
    pub aperture_mm: f64,
    /// Fraction of the light the lens loses at the image's corners beyond the natural
    /// `cos^4` (used when `effects.vignetting`; `dipolar_core::camera::falloff`).
    #[serde(default)]
    pub vignetting_corner: f64,
    /// What of the lens's falloff is not radial (and the sensor's uneven gain): relative
    /// brightness on a grid over the image, rows from the top, each at least 2 numbers
    /// (`dipolar_core::camera::falloff::BrightnessMap`), multiplying the radial model;
    /// used when `effects.vignetting`. Default none.
    #[serde(default)]
    pub brightness_map: Option<Vec<Vec<f64>>>,
    /// Lens distortion `[k1, k2, p1, p2, k3]` (Brown-Conrady, OpenCV's order; default
    /// none): the simulator renders through it, the fit undoes it.
    #[serde(default)]
    pub distortion: [f64; 5],
    /// The colour filter array of a Bayer sensor (`RG`, `GR`, `GB`, `BG`: GenICam's
    /// names, default `RG`), used when `effects.bayer`: each photosite records one
    /// colour and the frames are demosaiced (`dipolar_core::camera::mosaic`).
    #[serde(default = "bayer_layout")]
    pub bayer: String,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Projector {
    pub resolution: [u32; 2],
    /// Horizontal field of view, degrees.
    pub fov_deg: f64,
    pub position_mm: [f64; 3],
    pub look_at_mm: [f64; 3],
    #[serde(default = "up")]
    pub up: [f64; 3],
    /// Light of a black pixel as a fraction of a white one (1 / contrast).
    #[serde(default)]
    pub black_level: f64,
    /// Defocus blur, standard deviation in projector pixels (used when `effects.defocus`):
    /// everywhere without an aperture, else at the focal plane (the lens's floor).
    #[serde(default = "projector_blur")]
    pub blur_px: f64,
    /// Distance along the optical axis in focus, mm (with `aperture_mm`).
    #[serde(default)]
    pub focus_mm: f64,
    /// Entrance pupil diameter, mm (default 0: no depth of field, `blur_px` everywhere).
    #[serde(default)]
    pub aperture_mm: f64,
    /// Fraction of its brightness the projector loses at its image's corners (used when
    /// `effects.falloff`; `dipolar_core::camera::falloff`).
    #[serde(default)]
    pub falloff_corner: f64,
    /// What of the projector's brightness is not radial (a hot spot off its centre, a
    /// lamp's uneven light): relative brightness on a grid over its image, rows from the
    /// top, as `camera.brightness_map`; used when `effects.falloff`. Default none.
    #[serde(default)]
    pub brightness_map: Option<Vec<Vec<f64>>>,
    /// Lens distortion `[k1, k2, p1, p2, k3]` (Brown-Conrady, OpenCV's order; default
    /// none): the simulator renders through it, the fit undoes it.
    #[serde(default)]
    pub distortion: [f64; 5],
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Patterns {
    #[serde(default = "stripe_width")]
    pub stripe_width: u32,
    #[serde(default = "stripe_gap")]
    pub stripe_gap: u32,
    #[serde(default = "vertical")]
    pub orientation: String,
    #[serde(default = "yes")]
    pub gray_columns: bool,
    #[serde(default = "yes")]
    pub gray_rows: bool,
    /// A motion reference (three fringes) before the first stripe, after every this
    /// many stripes and after the last (`dipolar_core::sequence::PatternImage::Fringe`);
    /// 0 (default): none.
    #[serde(default)]
    pub references_every: u32,
}

impl Default for Patterns {
    fn default() -> Self {
        Self {
            stripe_width: 8,
            stripe_gap: 32,
            orientation: vertical(),
            gray_columns: true,
            gray_rows: true,
            references_every: 0,
        }
    }
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Capture {
    /// Relative exposure times, one frame per pattern and exposure.
    #[serde(default = "exposures")]
    pub exposures: Vec<f64>,
    /// Reflectance of the white standard imaged under the fully lit pattern.
    #[serde(default = "reflectance_standard")]
    pub reflectance_standard: f64,
}

impl Default for Capture {
    fn default() -> Self {
        Self { exposures: exposures(), reflectance_standard: reflectance_standard() }
    }
}

/// Every physical effect the simulator can add; absent means off.
#[derive(Debug, Clone, Copy, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Effects {
    #[serde(default)]
    pub subsurface: bool,
    #[serde(default)]
    pub indirect: bool,
    #[serde(default)]
    pub shadows: bool,
    #[serde(default)]
    pub noise: bool,
    #[serde(default)]
    pub saturation: bool,
    #[serde(default)]
    pub projector_black: bool,
    /// Fraction of specular reflection leaking through the crossed polarisers.
    #[serde(default)]
    pub specular_leak: f64,
    #[serde(default)]
    pub defocus: bool,
    /// The projector's brightness falls towards its corners (`projector.falloff_corner`).
    #[serde(default)]
    pub falloff: bool,
    /// The camera vignettes: natural `cos^4` and `camera.vignetting_corner`.
    #[serde(default)]
    pub vignetting: bool,
    /// The camera is a colour-mosaic (Bayer) one: one colour per photosite, noise and
    /// clipping per photosite, the frames demosaiced (`camera.bayer`).
    #[serde(default)]
    pub bayer: bool,
    /// The head moves during the capture (`[motion]`): each pattern is rendered with
    /// the head at its pose along the path.
    #[serde(default)]
    pub motion: bool,
}

impl Effects {
    /// `(name, on)` of every effect, in a fixed order.
    pub fn list(&self) -> [(&'static str, bool); 12] {
        [
            ("subsurface", self.subsurface),
            ("indirect", self.indirect),
            ("shadows", self.shadows),
            ("noise", self.noise),
            ("saturation", self.saturation),
            ("projector_black", self.projector_black),
            ("specular_leak", self.specular_leak > 0.0),
            ("defocus", self.defocus),
            ("falloff", self.falloff),
            ("vignetting", self.vignetting),
            ("bayer", self.bayer),
            ("motion", self.motion),
        ]
    }
}

pub(crate) fn one() -> f64 {
    1.0
}
fn default_eta() -> f64 {
    1.3
}
pub(crate) fn up() -> [f64; 3] {
    [0.0, 1.0, 0.0]
}
fn bayer_layout() -> String {
    "RG".into()
}
fn bit_depth() -> u32 {
    16
}
fn full_well() -> f64 {
    20_000.0
}
fn exposure_gain() -> f64 {
    0.8
}
fn camera_blur() -> f64 {
    0.7
}
fn projector_blur() -> f64 {
    1.0
}
fn stripe_width() -> u32 {
    8
}
fn stripe_gap() -> u32 {
    32
}
fn vertical() -> String {
    "vertical".into()
}
fn yes() -> bool {
    true
}
fn exposures() -> Vec<f64> {
    vec![1.0, 0.25]
}
fn reflectance_standard() -> f64 {
    0.99
}

/// The pinhole part that camera and projector share.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct View {
    pub resolution: [u32; 2],
    /// Horizontal field of view, degrees.
    pub fov_deg: f64,
    pub position_mm: [f64; 3],
    pub look_at_mm: [f64; 3],
    pub up: [f64; 3],
    /// Lens distortion `[k1, k2, p1, p2, k3]` (`dipolar_core::camera::lens`; zero: ideal).
    pub distortion: [f64; 5],
}

impl View {
    /// The pinhole this view describes (validated by [`parse`]).
    pub fn pinhole(&self) -> Pinhole {
        Pinhole::look_at(
            self.resolution,
            self.fov_deg,
            self.position_mm.into(),
            self.look_at_mm.into(),
            self.up.into(),
            Distortion(self.distortion),
        )
    }

    /// Distance to the look-at point, and the footprint of one pixel there (mm) on a
    /// surface facing the view.
    pub fn distance_and_pixel_mm(&self) -> (f64, f64) {
        let distance = (glam::DVec3::from(self.look_at_mm) - glam::DVec3::from(self.position_mm)).length();
        (distance, 2.0 * distance * (self.fov_deg.to_radians() / 2.0).tan() / f64::from(self.resolution[0]))
    }
}

/// A scene's `brightness_map` rows as the grid they declare (ragged rows give a grid
/// that is not valid, which the scene's check refuses).
fn grid(rows: &[Vec<f64>]) -> BrightnessMap {
    let columns = rows.first().map_or(0, Vec::len);
    let ragged = rows.iter().any(|r| r.len() != columns);
    BrightnessMap {
        columns: if ragged { 0 } else { columns },
        rows: rows.len(),
        values: rows.iter().flatten().copied().collect(),
    }
}

impl Camera {
    /// The Bayer filter layout when the scene declares `effects.bayer` (its `camera.bayer`,
    /// checked by [`parse`]).
    pub fn mosaic(&self, effects: &Effects) -> Option<Cfa> {
        effects.bayer.then(|| Cfa::from_name(&self.bayer).unwrap_or(Cfa::Rg))
    }

    /// The lens's vignetting, as declared (whether the scene uses it: `effects.vignetting`).
    pub fn vignetting(&self) -> Falloff {
        Falloff {
            corner: self.vignetting_corner,
            natural: true,
            map: self.brightness_map.as_deref().map(grid),
        }
    }

    /// The lens's defocus, as declared (whether the scene uses it: `effects.defocus`).
    pub fn defocus(&self) -> Defocus {
        Defocus { floor_px: self.blur_px, focus_mm: self.focus_mm, aperture_mm: self.aperture_mm }
    }

    /// The camera's pinhole.
    pub fn view(&self) -> View {
        View {
            resolution: self.resolution,
            fov_deg: self.fov_deg,
            position_mm: self.position_mm,
            look_at_mm: self.look_at_mm,
            up: self.up,
            distortion: self.distortion,
        }
    }
}

impl Projector {
    /// The brightness falloff, as declared (whether the scene uses it: `effects.falloff`).
    pub fn falloff(&self) -> Falloff {
        Falloff { corner: self.falloff_corner, natural: false, map: self.brightness_map.as_deref().map(grid) }
    }

    /// The lens's defocus, as declared (whether the scene uses it: `effects.defocus`).
    pub fn defocus(&self) -> Defocus {
        Defocus { floor_px: self.blur_px, focus_mm: self.focus_mm, aperture_mm: self.aperture_mm }
    }

    /// The projector's pinhole.
    pub fn view(&self) -> View {
        View {
            resolution: self.resolution,
            fov_deg: self.fov_deg,
            position_mm: self.position_mm,
            look_at_mm: self.look_at_mm,
            up: self.up,
            distortion: self.distortion,
        }
    }
}

/// Which mesh a scene asks for.
#[derive(Debug, Clone, PartialEq)]
pub enum MeshSource {
    /// The project's generated head (`head::builtin_head`), in mm.
    BuiltinHead,
    /// A flat square of skin facing +z, 200 mm wide, in mm.
    BuiltinPlane,
    /// A glTF file.
    File(PathBuf),
}

/// How skin coefficients are placed on the mesh.
#[derive(Debug, Clone, PartialEq)]
pub enum SkinSource {
    /// Table 2 regions of one subject on the face.
    Regions(regions::Subject),
    /// One preset everywhere.
    Uniform(&'static dipolar_core::presets::Preset),
    /// Coefficient maps in UV space.
    Maps(std::sync::Arc<skin_maps::SkinMaps>),
}

/// A parsed and validated scene, with paths resolved.
#[derive(Debug, Clone)]
pub struct LoadedScene {
    pub scene: Scene,
    /// The transport model `skin.model` names, for `skin.eta`.
    pub model: dipolar_core::Model,
    pub mesh: MeshSource,
    pub skin: SkinSource,
    pub stripes: StripePattern,
}

impl LoadedScene {
    /// The projector's pattern sequence the scene declares.
    pub fn sequence(&self) -> dipolar_core::sequence::SequenceSpec {
        let s = &self.scene;
        dipolar_core::sequence::SequenceSpec {
            width_px: s.projector.resolution[0],
            height_px: s.projector.resolution[1],
            stripes: self.stripes,
            gray_columns: s.patterns.gray_columns,
            gray_rows: s.patterns.gray_rows,
            references_every: s.patterns.references_every,
        }
    }

    /// The frame the skin regions are placed in: `(centre, half-axes)` in mm, from the
    /// scene when it gives one, else the built-in head's, else the bounding box
    /// `lo..hi` of the mesh.
    pub fn region_frame(&self, lo: glam::DVec3, hi: glam::DVec3) -> (glam::DVec3, glam::DVec3) {
        let skin = &self.scene.skin;
        let (default_centre, default_half) = match self.mesh {
            MeshSource::BuiltinHead => {
                (glam::DVec3::ZERO, glam::DVec3::from(head::HEAD_HALF_AXES_MM) * self.scene.head.mm_per_unit)
            }
            _ => ((lo + hi) / 2.0, ((hi - lo) / 2.0).max(glam::DVec3::splat(1e-9))),
        };
        (
            skin.region_centre_mm.map_or(default_centre, glam::DVec3::from),
            skin.region_half_axes_mm.map_or(default_half, glam::DVec3::from),
        )
    }

    /// Area fraction of the mesh in each skin region (`regions::weights`), for a region
    /// preset; the built-in head is in the regions' frame, other meshes are mapped into
    /// it by their bounding box (approximate for a bust with shoulders).
    pub fn region_areas(&self, mesh: &head::Mesh) -> Vec<(&'static str, f64)> {
        let SkinSource::Regions(subject) = self.skin else { return Vec::new() };
        let (lo, hi) = mesh.bounds();
        let (centre, half) = self.region_frame(lo, hi);
        let mut areas: Vec<(&'static str, f64)> = Vec::new();
        let mut total = 0.0;
        for t in &mesh.triangles {
            let [a, b, c] = t.map(|i| mesh.positions[i as usize]);
            let area = 0.5 * (b - a).cross(c - a).length();
            total += area;
            let n = ((a + b + c) / 3.0 - centre) / half;
            for w in regions::weights(subject, n) {
                match areas.iter_mut().find(|(r, _)| *r == w.region) {
                    Some(e) => e.1 += w.weight * area,
                    None => areas.push((w.region, w.weight * area)),
                }
            }
        }
        areas.iter_mut().for_each(|e| e.1 /= total.max(f64::MIN_POSITIVE));
        areas
    }

    /// The scene's mesh, in mm (`head.mm_per_unit` scales builtins and files alike).
    pub fn load_mesh(&self) -> Result<head::Mesh> {
        let scale = self.scene.head.mm_per_unit;
        let mut mesh = match &self.mesh {
            MeshSource::BuiltinHead => head::builtin_head(160, 256),
            MeshSource::BuiltinPlane => head::builtin_plane(200.0, 64),
            MeshSource::File(path) => return mesh_file::load_gltf(path, scale),
        };
        mesh.positions.iter_mut().for_each(|p| *p *= scale);
        Ok(mesh)
    }
}

/// Reads, parses and validates a scene file.
pub fn load(path: &Path) -> Result<LoadedScene> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading scene {}", path.display()))?;
    parse(&text, path)
}

/// Parses and validates scene text; `path` names it in messages and anchors relative paths.
pub fn parse(text: &str, path: &Path) -> Result<LoadedScene> {
    let scene: Scene =
        toml::from_str(text).with_context(|| format!("{}: not a valid scene", path.display()))?;
    let at = |key: &str| format!("{}: {key}", path.display());
    if scene.format != FORMAT {
        bail!("{}: format = \"{}\": this build reads \"{FORMAT}\"", path.display(), scene.format);
    }
    let mesh = match scene.head.mesh.as_str() {
        "builtin" | "builtin:head" => MeshSource::BuiltinHead,
        "builtin:plane" => MeshSource::BuiltinPlane,
        other if other.ends_with(".glb") || other.ends_with(".gltf") => {
            let base = path.parent().unwrap_or(Path::new("."));
            MeshSource::File(base.join(other))
        }
        other => {
            bail!("{}: \"{other}\": expected builtin, builtin:plane or a .glb/.gltf path", at("head.mesh"))
        }
    };
    positive(scene.head.mm_per_unit, &at("head.mm_per_unit"))?;
    let base = path.parent().unwrap_or(Path::new("."));
    let skin = match (&scene.skin.preset, &scene.skin.sigma_a_map, &scene.skin.sigma_s_prime_map) {
        (Some(preset), None, None) => match preset.as_str() {
            "female" => SkinSource::Regions(regions::Subject::Female),
            "male" => SkinSource::Regions(regions::Subject::Male),
            other => match other.strip_prefix("uniform:").and_then(dipolar_core::presets::preset) {
                Some(p) => SkinSource::Uniform(p),
                None => bail!(
                    "{}: \"{other}\": expected female, male or uniform:NAME (NAME from `dipolar profiles --list-presets`)",
                    at("skin.preset")
                ),
            },
        },
        (None, Some(a), Some(s_prime)) => SkinSource::Maps(std::sync::Arc::new(
            skin_maps::SkinMaps::load(&base.join(a), &base.join(s_prime))
                .with_context(|| at("skin.sigma_a_map / sigma_s_prime_map"))?,
        )),
        _ => bail!(
            "{}: give either preset, or both sigma_a_map and sigma_s_prime_map (RGB EXR in the mesh's UV space)",
            at("skin")
        ),
    };
    if let Some(c) = scene.skin.region_centre_mm
        && c.iter().any(|v| !v.is_finite() || v.abs() > 1e9)
    {
        bail!("{}: {c:?}: finite, within 1e9 mm", at("skin.region_centre_mm"));
    }
    if let Some(h) = scene.skin.region_half_axes_mm
        && h.iter().any(|v| v.is_nan() || *v <= 0.0 || *v > 1e9)
    {
        bail!("{}: {h:?}: each > 0 and within 1e9 mm", at("skin.region_half_axes_mm"));
    }
    if !dipolar_core::fresnel::eta_is_valid(scene.skin.eta) {
        bail!("{}: {} outside [1, 3]", at("skin.eta"), scene.skin.eta);
    }
    check_view("camera", scene.camera.view(), &at)?;
    check_view("projector", scene.projector.view(), &at)?;
    let c = &scene.camera;
    if !(8..=16).contains(&c.bit_depth) {
        bail!("{}: {} (8 to 16)", at("camera.bit_depth"), c.bit_depth);
    }
    if Cfa::from_name(&c.bayer).is_none() {
        bail!(
            "{}: \"{}\": one of RG, GR, GB, BG (the first row's first two colours)",
            at("camera.bayer"),
            c.bayer
        );
    }
    fraction(c.black_level, &at("camera.black_level"))?;
    fraction(c.read_noise, &at("camera.read_noise"))?;
    positive(c.full_well_e, &at("camera.full_well_e"))?;
    positive(c.exposure_gain, &at("camera.exposure_gain"))?;
    fraction(scene.projector.black_level, &at("projector.black_level"))?;
    for (v, key) in [(c.blur_px, "camera.blur_px"), (scene.projector.blur_px, "projector.blur_px")] {
        if !(0.0..=50.0).contains(&v) {
            bail!("{}: {v}: blur sigma in pixels, 0 to 50", at(key));
        }
    }
    for (f, device, corner) in [
        (c.vignetting(), "camera", "vignetting_corner"),
        (scene.projector.falloff(), "projector", "falloff_corner"),
    ] {
        if !(f.corner.is_finite() && (0.0..=0.95).contains(&f.corner)) {
            bail!(
                "{}: {}: the fraction of light lost at the corners, 0 to 0.95",
                at(&format!("{device}.{corner}")),
                f.corner
            );
        }
        if let Some(map) = f.map.as_ref().filter(|m| !m.is_valid()) {
            let (lo, hi) = (BrightnessMap::RANGE.start(), BrightnessMap::RANGE.end());
            let shape = if map.columns == 0 {
                format!("{} rows of different lengths", map.rows)
            } else {
                format!("{} rows of {} numbers", map.rows, map.columns)
            };
            bail!(
                "{}: {shape}: a grid of relative brightness over the image, rows from the top, 2 to {} rows \
                 of the same 2 to {} numbers each, every one from {lo} to {hi}",
                at(&format!("{device}.brightness_map")),
                BrightnessMap::MAX_NODES,
                BrightnessMap::MAX_NODES,
            );
        }
    }
    for (d, name) in [(c.defocus(), "camera"), (scene.projector.defocus(), "projector")] {
        if !(0.0..=100.0).contains(&d.aperture_mm) {
            bail!(
                "{}: {}: a lens's entrance pupil in mm, 0 to 100",
                at(&format!("{name}.aperture_mm")),
                d.aperture_mm
            );
        }
        if d.aperture_mm > 0.0 && !(10.0..=1e5).contains(&d.focus_mm) {
            bail!(
                "{}: {}: with an aperture, the distance in focus in mm, 10 to 100000",
                at(&format!("{name}.focus_mm")),
                d.focus_mm
            );
        }
    }
    let orientation = match scene.patterns.orientation.as_str() {
        "vertical" => Orientation::Vertical,
        "horizontal" => Orientation::Horizontal,
        other => bail!("{}: \"{other}\": vertical or horizontal", at("patterns.orientation")),
    };
    let stripes = StripePattern::new(scene.patterns.stripe_width, scene.patterns.stripe_gap, orientation)
        .with_context(|| at("patterns"))?;
    if scene.patterns.references_every > 1000 {
        bail!(
            "{}: {}: 0 (none) to 1000 stripes",
            at("patterns.references_every"),
            scene.patterns.references_every
        );
    }
    let e = &scene.capture.exposures;
    if e.is_empty() || e.len() > 8 || e.iter().any(|v| !(v.is_finite() && *v > 0.0)) {
        bail!("{}: {e:?}: 1 to 8 exposures, each finite and > 0", at("capture.exposures"));
    }
    fraction(scene.capture.reflectance_standard, &at("capture.reflectance_standard"))?;
    if scene.capture.reflectance_standard == 0.0 {
        bail!("{}: must be > 0", at("capture.reflectance_standard"));
    }
    fraction(scene.effects.specular_leak, &at("effects.specular_leak"))?;
    scene.motion.check(&at)?;
    let model =
        crate::model::resolve(scene.skin.model, scene.skin.eta, &()).with_context(|| at("skin.model"))?;
    Ok(LoadedScene { scene, model, mesh, skin, stripes })
}

pub(crate) fn check_view(name: &str, view: View, at: &dyn Fn(&str) -> String) -> Result<()> {
    let View { resolution, fov_deg, position_mm: position, look_at_mm: look_at, up, distortion } = view;
    // A view's raster holds ~28 bytes per pixel: 8192 x 8192 is ~1.9 GB.
    if resolution.iter().any(|&r| r == 0 || r > 8192) {
        bail!("{}: {resolution:?}: each side 1 to 8192", at(&format!("{name}.resolution")));
    }
    if !(fov_deg > 0.1 && fov_deg < 170.0) {
        bail!("{}: {fov_deg}: between 0.1 and 170 degrees", at(&format!("{name}.fov_deg")));
    }
    let all = position.iter().chain(&look_at).chain(&up);
    if all.clone().any(|v| !v.is_finite()) {
        bail!("{}: position, look_at and up must be finite", at(name));
    }
    if all.clone().any(|v| v.abs() > 1e9) {
        bail!("{}: coordinates beyond 1e9 mm", at(name));
    }
    let d = glam::DVec3::from(look_at) - glam::DVec3::from(position);
    // Finite and below 1e9 (checked above), so nothing below can overflow to NaN.
    if d.length() < 1e-6 {
        bail!("{}: looks at its own position", at(name));
    }
    if d.normalize().cross(glam::DVec3::from(up)).length() < 1e-6 {
        bail!("{}: up is parallel to the viewing direction (or zero)", at(&format!("{name}.up")));
    }
    check_lens(&distortion, view.pinhole().corner_radius())
        .map_err(|e| anyhow::anyhow!("{}: {e}", at(&format!("{name}.distortion"))))
}

/// A lens `[k1, k2, p1, p2, k3]` is finite, within +-10 and one-to-one over the image
/// (normalised radius up to `corner_radius`).
pub(crate) fn check_lens(distortion: &[f64; 5], corner_radius: f64) -> std::result::Result<(), String> {
    if distortion.iter().any(|k| !(k.is_finite() && k.abs() <= 10.0)) {
        return Err(format!("{distortion:?}: each coefficient finite, -10 to 10"));
    }
    if !Distortion(*distortion).is_invertible_within(corner_radius * 1.05) {
        return Err(format!(
            "{distortion:?}: this lens folds over inside the image (no unique ray per pixel)"
        ));
    }
    Ok(())
}

fn positive(v: f64, at: &str) -> Result<()> {
    if v.is_finite() && v > 0.0 { Ok(()) } else { bail!("{at}: {v}: must be finite and > 0") }
}

fn fraction(v: f64, at: &str) -> Result<()> {
    if (0.0..=1.0).contains(&v) { Ok(()) } else { bail!("{at}: {v}: must lie in [0, 1]") }
}

#[cfg(test)]
mod tests;
