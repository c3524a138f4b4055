//! The rig file (`dipolar-rig/4`, reading `dipolar-rig/3`, `dipolar-rig/2` and `dipolar-rig/1`; `docs/capture-format.md`): a camera-projector rig's
//! calibration, exactly the fields a capture manifest embeds. `dipolar calibrate`
//! writes one for a real rig; `dipolar scene FILE --rig OUT` writes a simulated rig's;
//! `dipolar capture --rig FILE` reads one.

use super::{CameraCalibration, Plane, ProjectorCalibration};
use crate::scene::LoadedScene;
use anyhow::{Context, Result, bail};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The rig format version.
pub const RIG_FORMAT: &str = "dipolar-rig/4";
/// The third version, still read: defocus and a radial falloff, no brightness map.
pub const RIG_FORMAT_V3: &str = "dipolar-rig/3";
/// The second version, still read: lenses, no defocus.
pub const RIG_FORMAT_V2: &str = "dipolar-rig/2";
/// The first version, still read: pinholes without a lens.
pub const RIG_FORMAT_V1: &str = "dipolar-rig/1";

/// A rig's calibration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Rig {
    /// `dipolar-rig/4`.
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

/// A pinhole's lens keys: none in version 1; a positive `focal_y_px` and a lens that
/// is one-to-one over the image.
pub fn check_lens(name: &str, p: &super::Pinhole, version_1: bool) -> Result<()> {
    if version_1 && (p.focal_y_px.is_some() || p.distortion.is_some()) {
        bail!("{name}: focal_y_px and distortion are {RIG_FORMAT_V2} keys; this file says {RIG_FORMAT_V1}");
    }
    if let Some(fy) = p.focal_y_px
        && !(fy.is_finite() && fy > 0.0 && (fy / p.focal_px - 1.0).abs() < 0.5)
    {
        bail!("{name}.focal_y_px {fy}: finite, > 0 and within 50 % of focal_px");
    }
    if let Some(d) = &p.distortion {
        let model = super::Pinhole { distortion: None, ..p.clone() }.pinhole();
        crate::scene::check_lens(d, model.corner_radius())
            .map_err(|e| anyhow::anyhow!("{name}.distortion {e}"))?;
    }
    Ok(())
}

impl Rig {
    /// The simulated rig of `scene`: what `dipolar simulate` writes into its manifest.
    pub fn of_scene(scene: &LoadedScene) -> Rig {
        let s = &scene.scene;
        let pinhole = |view: &crate::scene::View| dipolar_face::PinholeRecord::of(&view.pinhole());
        // The simulated lenses' blur, as a calibrated rig would carry it (only when the
        // scene renders it).
        let lens = |d: dipolar_core::camera::Defocus| {
            (s.effects.defocus && !d.is_sharp()).then(|| super::DefocusRecord::of(d))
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
                defocus: lens(s.camera.defocus()),
                falloff: (s.effects.vignetting).then(|| super::FalloffRecord::of(&s.camera.vignetting())),
            },
            projector: ProjectorCalibration {
                pinhole: pinhole(&s.projector.view()),
                black_level: if s.effects.projector_black { s.projector.black_level } else { 0.0 },
                defocus: lens(s.projector.defocus()),
                falloff: (s.effects.falloff && !s.projector.falloff().is_flat())
                    .then(|| super::FalloffRecord::of(&s.projector.falloff())),
            },
            reflectance_standard: s.capture.reflectance_standard,
            reflectance_standard_plane: Plane { point_mm: look_at.to_array(), normal: normal.to_array() },
        }
    }

    /// Reads and checks a rig file.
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
        if ![RIG_FORMAT, RIG_FORMAT_V3, RIG_FORMAT_V2, RIG_FORMAT_V1].contains(&self.format.as_str()) {
            bail!(
                "format \"{}\": this build reads {RIG_FORMAT}, {RIG_FORMAT_V3}, {RIG_FORMAT_V2} and {RIG_FORMAT_V1}",
                self.format
            );
        }
        let optics = [
            ("camera", &self.camera.defocus, &self.camera.falloff),
            ("projector", &self.projector.defocus, &self.projector.falloff),
        ];
        for (name, defocus, falloff) in optics {
            if (defocus.is_some() || falloff.is_some())
                && [RIG_FORMAT_V2, RIG_FORMAT_V1].contains(&self.format.as_str())
            {
                bail!("{name}: defocus and falloff are {RIG_FORMAT_V3} keys; this file says {}", self.format);
            }
            if falloff.as_ref().is_some_and(|f| f.map.is_some()) && self.format != RIG_FORMAT {
                bail!("{name}: falloff.map is a {RIG_FORMAT} key; this file says {}", self.format);
            }
            if let Some(f) = falloff
                && !f.falloff().is_valid()
            {
                if let Some(m) = f.map.as_ref().filter(|_| (0.0..=0.95).contains(&f.corner)) {
                    let range = dipolar_core::camera::falloff::BrightnessMap::RANGE;
                    bail!(
                        "{name}.falloff.map ({} x {} nodes, {} values): 2 to {} nodes per axis, one value per node, \
                         each from {} to {}",
                        m.columns,
                        m.rows,
                        m.values.len(),
                        dipolar_core::camera::falloff::BrightnessMap::MAX_NODES,
                        range.start(),
                        range.end()
                    );
                }
                bail!(
                    "{name}.falloff.corner {}: the fraction of light lost at the corners, 0 to 0.95",
                    f.corner
                );
            }
            if let Some(d) = defocus {
                let model = d.defocus();
                if !(model.is_valid()
                    && model.floor_px <= 50.0
                    && model.aperture_mm <= 100.0
                    && model.focus_mm <= 1e5)
                {
                    bail!(
                        "{name}.defocus {d:?}: floor_px 0 to 50, aperture_mm 0 to 100, and with an aperture focus_mm > 0 (at most 100000)"
                    );
                }
            }
        }
        for (name, p) in [("camera", &self.camera.pinhole), ("projector", &self.projector.pinhole)] {
            check_lens(name, p, self.format == RIG_FORMAT_V1)?;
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

#[cfg(test)]
mod tests {
    use super::*;

    fn rig() -> Rig {
        let scene = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/scenes/default.toml");
        Rig::of_scene(&crate::scene::load(&scene).unwrap())
    }

    #[test]
    fn version_1_reads_without_a_lens_and_version_2_carries_one() {
        let mut r = rig();
        assert_eq!(r.format, RIG_FORMAT);
        assert!(r.camera.pinhole.distortion.is_none(), "an ideal scene lens is not written");
        r.format = RIG_FORMAT_V1.into();
        r.check().unwrap();
        r.camera.pinhole.distortion = Some([-0.1, 0.02, 0.0, 0.0, 0.0]);
        let e = format!("{:#}", r.check().unwrap_err());
        assert!(e.contains("are dipolar-rig/2 keys"), "{e}");
        r.format = RIG_FORMAT.into();
        r.camera.pinhole.focal_y_px = Some(r.camera.pinhole.focal_px * 1.002);
        r.check().unwrap();
        let json = serde_json::to_string(&r).unwrap();
        assert!(json.contains("\"distortion\":[-0.1,0.02,0.0,0.0,0.0]") && json.contains("focal_y_px"));
        let back = serde_json::from_str::<Rig>(&json).unwrap().camera.pinhole;
        assert_eq!(
            (back.focal_y_px, back.distortion),
            (r.camera.pinhole.focal_y_px, r.camera.pinhole.distortion)
        );
    }

    #[test]
    fn lenses_that_fold_or_are_not_finite_and_absurd_focal_lengths_are_refused() {
        for (distortion, fy, says) in [
            (Some([-5.0, 0.0, 0.0, 0.0, 0.0]), None, "folds over inside the image"),
            (Some([f64::NAN, 0.0, 0.0, 0.0, 0.0]), None, "finite"),
            (Some([0.0, 0.0, 0.0, 0.0, 11.0]), None, "-10 to 10"),
            (None, Some(-5.0), "focal_y_px"),
            (None, Some(f64::INFINITY), "focal_y_px"),
        ] {
            let mut r = rig();
            r.projector.pinhole.distortion = distortion;
            r.projector.pinhole.focal_y_px = fy;
            let e = format!("{:#}", r.check().unwrap_err());
            assert!(e.contains(says) && e.contains("projector"), "{distortion:?} {fy:?}: {e}");
        }
    }
}
