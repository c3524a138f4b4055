//! The rig file (`dipolar-rig/1`, `docs/capture-format.md`): a camera-projector rig's
//! calibration, exactly the fields a capture manifest embeds. `dipolar calibrate`
//! writes one for a real rig; `dipolar scene FILE --rig OUT` writes a simulated rig's;
//! `dipolar capture --rig FILE` reads one.

use super::{CameraCalibration, Pinhole, Plane, ProjectorCalibration};
use crate::scene::LoadedScene;
use anyhow::{Context, Result, bail};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The rig format version.
pub const RIG_FORMAT: &str = "dipolar-rig/1";

/// A rig's calibration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Rig {
    /// `dipolar-rig/1`.
    pub format: String,
    /// The camera (its `bit_depth` is replaced by the pixel format's at capture).
    pub camera: CameraCalibration,
    /// The projector.
    pub projector: ProjectorCalibration,
    /// Reflectance of the white standard, in (0, 1].
    pub reflectance_standard: f64,
    /// Where the standard stands during its frames.
    pub reflectance_standard_plane: Plane,
}

impl Rig {
    /// The simulated rig of `scene`: what `dipolar simulate` writes into its manifest.
    pub fn of_scene(scene: &LoadedScene) -> Rig {
        let s = &scene.scene;
        let pinhole = |view: &crate::scene::View| {
            let p = crate::scene::rig::Pinhole::from_view(view);
            let r = p.world_from_view_rotation;
            Pinhole {
                resolution: view.resolution,
                focal_px: p.focal_px,
                centre_px: p.centre_px.to_array(),
                world_from_view: [r.x_axis.to_array(), r.y_axis.to_array(), r.z_axis.to_array()],
                position_mm: p.position_mm.to_array(),
            }
        };
        let look_at = glam::DVec3::from(s.projector.look_at_mm);
        let normal = (glam::DVec3::from(s.projector.position_mm) - look_at).normalize();
        Rig {
            format: RIG_FORMAT.into(),
            camera: CameraCalibration {
                pinhole: pinhole(&s.camera.view()),
                bit_depth: s.camera.bit_depth,
                black_level: s.camera.black_level,
                channels: vec!["R".into(), "G".into(), "B".into()],
            },
            projector: ProjectorCalibration {
                pinhole: pinhole(&s.projector.view()),
                black_level: if s.effects.projector_black { s.projector.black_level } else { 0.0 },
            },
            reflectance_standard: s.capture.reflectance_standard,
            reflectance_standard_plane: Plane { point_mm: look_at.to_array(), normal: normal.to_array() },
        }
    }

    /// Reads and checks a rig file.
    #[cfg_attr(not(feature = "camera"), allow(dead_code))]
    pub fn load(path: &Path) -> Result<Rig> {
        let meta = std::fs::metadata(path).with_context(|| format!("reading rig file {}", path.display()))?;
        if meta.len() > 1 << 20 {
            bail!("rig file {}: {} bytes; a rig file is a few kB of JSON", path.display(), meta.len());
        }
        let text =
            std::fs::read_to_string(path).with_context(|| format!("reading rig file {}", path.display()))?;
        let rig: Rig = serde_json::from_str(&text).with_context(|| {
            format!("rig file {}: not a {RIG_FORMAT} file (docs/capture-format.md)", path.display())
        })?;
        rig.check().with_context(|| format!("rig file {}", path.display()))?;
        Ok(rig)
    }

    /// What every reader relies on.
    pub fn check(&self) -> Result<()> {
        if self.format != RIG_FORMAT {
            bail!("format \"{}\": this build reads {RIG_FORMAT}", self.format);
        }
        for (name, p) in [("camera", &self.camera.pinhole), ("projector", &self.projector.pinhole)] {
            let [w, h] = p.resolution;
            if !(1..=16384).contains(&w) || !(1..=16384).contains(&h) {
                bail!("{name}.resolution {w}x{h}: each side 1 to 16384");
            }
            let finite = p.focal_px.is_finite()
                && p.focal_px > 0.0
                && p.centre_px
                    .iter()
                    .chain(p.position_mm.iter())
                    .chain(p.world_from_view.iter().flatten())
                    .all(|v| v.is_finite());
            if !finite {
                bail!("{name}: focal_px must be > 0 and every number finite");
            }
        }
        if !(self.reflectance_standard > 0.0 && self.reflectance_standard <= 1.0) {
            bail!("reflectance_standard {}: in (0, 1]", self.reflectance_standard);
        }
        let plane = self.reflectance_standard_plane;
        let n = glam::DVec3::from(plane.normal);
        if plane.point_mm.iter().chain(&plane.normal).any(|v| !v.is_finite())
            || (n.length() - 1.0).abs() > 1e-6
        {
            bail!("reflectance_standard_plane: a finite point and a unit normal");
        }
        if !(1..=32).contains(&self.camera.bit_depth) {
            bail!("camera.bit_depth {}: 1 to 32", self.camera.bit_depth);
        }
        let black = [self.camera.black_level, self.projector.black_level];
        if !black.iter().all(|b| (0.0..1.0).contains(b)) {
            bail!("black levels must be in [0, 1)");
        }
        Ok(())
    }
}
