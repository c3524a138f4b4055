//! The viewer's state: what a share link carries (`dipolar-view/2`, reading
//! `dipolar-view/1` too; `docs/share-link.md`), and how it becomes the renderer's
//! lights and view.
//!
//! Lights and the camera sit on spheres around the face's centre, placed by yaw and
//! pitch from the capture camera's direction (yaw about the camera's up, positive to
//! the viewer's right; pitch up), so a state means the same on every face. Parsing is
//! strict about types and ranges: a malformed or hostile state is refused whole with a
//! reason, and the page falls back to the defaults.

use dipolar_core::relight::Mode;
use dipolar_face::maps::overlays;
use dipolar_gpu as gpu;
use serde::{Deserialize, Serialize};

/// The version written into every state.
pub const FORMAT: &str = "dipolar-view/2";
/// The first version, still read: no pan, aims, split view or overlay.
pub const FORMAT_V1: &str = "dipolar-view/1";

/// Everything a share link restores.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct State {
    /// `dipolar-view/2` (`dipolar-view/1` is read as the same view).
    pub format: String,
    /// `varying`, `average` or `constant:NAME`.
    pub mode: String,
    /// Scale of the displayed exitance.
    pub exposure: f64,
    /// Diffusion under the skin (else local reflection).
    pub subsurface: bool,
    /// Visibility from each light.
    pub shadows: bool,
    /// Irradiance everywhere (grey).
    pub ambient: f64,
    /// The viewing camera.
    pub camera: View,
    /// Stripe projectors.
    pub stripes: Vec<Stripes>,
    /// Spotlights.
    pub spots: Vec<Spot>,
    /// A second parameter mode right of a divider, or none.
    #[serde(default)]
    pub split: Option<Split>,
    /// A parameter map drawn over the face (left of the divider), or none.
    #[serde(default)]
    pub overlay: Option<Overlay>,
}

/// The viewing camera: an orbit about the face's centre, its distance and a pan.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct View {
    /// About the capture camera's up, degrees (positive: to the viewer's right).
    pub yaw_deg: f64,
    /// Up from the capture camera's direction, degrees.
    pub pitch_deg: f64,
    /// 1 is the capture camera's distance; larger is closer.
    pub zoom: f64,
    /// Shift of the view across the screen (right, up), mm at the face's centre.
    #[serde(default)]
    pub pan_mm: [f64; 2],
}

/// The split view: `mode` drawn right of the divider.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Split {
    /// `varying`, `average` or `constant:NAME`, as [`State::mode`].
    pub mode: String,
    /// The divider, as a fraction of the canvas width from its left edge.
    pub at: f64,
}

/// A parameter map shown in false colour over the face.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Overlay {
    /// A map the viewer overlays (`dipolar_face::maps::overlays`).
    pub map: String,
    /// One of its channels.
    pub channel: String,
    /// 0 (only the relit face) to 1 (only the map).
    pub opacity: f64,
}

/// A place on the sphere about the face's centre, as seen from the capture camera.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Orbit {
    /// About the capture camera's up, degrees (positive: to the viewer's right).
    pub yaw_deg: f64,
    /// Up from the capture camera's direction, degrees.
    pub pitch_deg: f64,
    /// Ignored (read for `dipolar-view/1` states, whose lights carried it).
    #[serde(default = "one", skip_serializing)]
    pub zoom: f64,
}

fn one() -> f64 {
    1.0
}

/// Where a light points: offset from the face's centre along the capture camera's
/// right, up and back (towards the camera), mm.
pub type Aim = [f64; 3];

/// A stripe projector aimed at the face's centre (1024 x 768 pixels, 30 degrees).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Stripes {
    /// Where the projector is (600 mm from the centre).
    pub at: Orbit,
    /// What it points at.
    #[serde(default)]
    pub aim_mm: Aim,
    /// Stripe period, projector pixels.
    pub period_px: f64,
    /// Lit width per period, projector pixels.
    pub width_px: f64,
    /// Direction across the stripes from the projector's u axis, degrees.
    pub angle_deg: f64,
    /// Shift across the stripes, projector pixels.
    pub phase_px: f64,
    /// Linear RGB.
    pub colour: [f64; 3],
    /// Irradiance on a facing surface at 600 mm.
    pub intensity: f64,
}

/// A spotlight aimed at the face's centre.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Spot {
    /// Where the light is (600 mm from the centre).
    pub at: Orbit,
    /// What it points at.
    #[serde(default)]
    pub aim_mm: Aim,
    /// Half angle of the cone, degrees.
    pub cone_deg: f64,
    /// Soft edge inside the cone, degrees.
    pub softness_deg: f64,
    /// Linear RGB.
    pub colour: [f64; 3],
    /// Irradiance on a facing surface at 600 mm on the axis.
    pub intensity: f64,
}

impl Default for State {
    /// The demo's rig: stripes from the left at 20 degrees and a warm key light.
    fn default() -> Self {
        Self {
            format: FORMAT.into(),
            mode: "varying".into(),
            exposure: 1.0,
            subsurface: true,
            shadows: true,
            ambient: 0.01,
            camera: View { yaw_deg: 0.0, pitch_deg: 0.0, zoom: 1.0, pan_mm: [0.0; 2] },
            stripes: vec![Stripes {
                at: Orbit { yaw_deg: -25.0, pitch_deg: 5.0, zoom: 1.0 },
                aim_mm: [0.0; 3],
                period_px: 48.0,
                width_px: 12.0,
                angle_deg: 20.0,
                phase_px: 0.0,
                colour: [1.0; 3],
                intensity: 1.0,
            }],
            spots: vec![Spot {
                at: Orbit { yaw_deg: 30.0, pitch_deg: 25.0, zoom: 1.0 },
                aim_mm: [0.0; 3],
                cone_deg: 9.0,
                softness_deg: 3.0,
                colour: [1.0, 0.85, 0.7],
                intensity: 0.8,
            }],
            split: None,
            overlay: None,
        }
    }
}

impl State {
    /// Parses and validates a state (the share link's JSON); the reason on refusal.
    /// A `dipolar-view/1` state is read as the same view in `dipolar-view/2`.
    pub fn parse(json: &str) -> Result<Self, String> {
        if json.len() > 64 * 1024 {
            return Err("state longer than 64 KB".into());
        }
        let mut s: State = serde_json::from_str(json).map_err(|e| format!("not a viewer state: {e}"))?;
        if s.format == FORMAT_V1 {
            let mut aimed = s.stripes.iter().map(|l| l.aim_mm).chain(s.spots.iter().map(|l| l.aim_mm));
            if s.split.is_some()
                || s.overlay.is_some()
                || s.camera.pan_mm != [0.0; 2]
                || aimed.any(|a| a != [0.0; 3])
            {
                return Err(format!("{FORMAT_V1} has no split, overlay, pan_mm or aim_mm: use {FORMAT}"));
            }
            s.format = FORMAT.into();
        }
        s.validate()?;
        Ok(s)
    }

    /// The split view's mode, if any.
    pub fn split_mode(&self) -> Result<Option<Mode>, String> {
        self.split.as_ref().map(|s| Mode::parse(&s.mode).map_err(|e| format!("split.mode: {e}"))).transpose()
    }

    /// The state as the JSON a share link carries.
    pub fn to_json(&self) -> String {
        serde_json::to_string(self).unwrap_or_default()
    }

    /// The parameter mode.
    pub fn mode(&self) -> Result<Mode, String> {
        Mode::parse(&self.mode).map_err(|e| e.to_string())
    }

    fn validate(&self) -> Result<(), String> {
        if self.format != FORMAT {
            return Err(format!(
                "format \"{}\": this viewer reads {FORMAT} and {FORMAT_V1}",
                self.format.escape_default()
            ));
        }
        self.mode()?;
        let range = |name: &str, v: f64, lo: f64, hi: f64| {
            if v.is_finite() && (lo..=hi).contains(&v) {
                Ok(())
            } else {
                Err(format!("{name} = {v}: {lo} to {hi}"))
            }
        };
        range("exposure", self.exposure, 1e-3, 1e3)?;
        range("ambient", self.ambient, 0.0, 10.0)?;
        let orbit = |name: &str, o: &Orbit| {
            range(&format!("{name}.yaw_deg"), o.yaw_deg, -180.0, 180.0)?;
            range(&format!("{name}.pitch_deg"), o.pitch_deg, -85.0, 85.0)?;
            range(&format!("{name}.zoom"), o.zoom, 0.25, 8.0)
        };
        let c = &self.camera;
        orbit("camera", &Orbit { yaw_deg: c.yaw_deg, pitch_deg: c.pitch_deg, zoom: c.zoom })?;
        range("camera.pan_mm", c.pan_mm[0], -1e3, 1e3)?;
        range("camera.pan_mm", c.pan_mm[1], -1e3, 1e3)?;
        let aim = |name: &str, a: &Aim| a.iter().try_for_each(|v| range(name, *v, -1e3, 1e3));
        if let Some(split) = &self.split {
            self.split_mode()?;
            range("split.at", split.at, 0.0, 1.0)?;
        }
        if let Some(o) = &self.overlay {
            let Some(channels) = overlays().find(|m| m.name == o.map).map(|m| m.channels) else {
                let names: Vec<&str> = overlays().map(|m| m.name).collect();
                return Err(format!(
                    "overlay.map \"{}\": one of {}",
                    o.map.escape_default(),
                    names.join(", ")
                ));
            };
            if !channels.contains(&o.channel.as_str()) {
                return Err(format!(
                    "overlay.channel \"{}\": {} has {}",
                    o.channel.escape_default(),
                    o.map,
                    channels.join(", ")
                ));
            }
            range("overlay.opacity", o.opacity, 0.0, 1.0)?;
        }
        if self.stripes.len() > gpu::MAX_LIGHTS || self.spots.len() > gpu::MAX_LIGHTS {
            return Err(format!(
                "at most {} stripe projectors and {} spotlights",
                gpu::MAX_LIGHTS,
                gpu::MAX_LIGHTS
            ));
        }
        let colour = |name: &str, c: &[f64; 3]| c.iter().try_for_each(|v| range(name, *v, 0.0, 10.0));
        for (i, s) in self.stripes.iter().enumerate() {
            let n = format!("stripes[{i}]");
            orbit(&n, &s.at)?;
            aim(&format!("{n}.aim_mm"), &s.aim_mm)?;
            range(&format!("{n}.period_px"), s.period_px, 2.0, 1024.0)?;
            range(&format!("{n}.width_px"), s.width_px, 0.0, s.period_px)?;
            range(&format!("{n}.angle_deg"), s.angle_deg, -360.0, 360.0)?;
            range(&format!("{n}.phase_px"), s.phase_px, -1e4, 1e4)?;
            range(&format!("{n}.intensity"), s.intensity, 0.0, 100.0)?;
            colour(&format!("{n}.colour"), &s.colour)?;
        }
        for (i, s) in self.spots.iter().enumerate() {
            let n = format!("spots[{i}]");
            orbit(&n, &s.at)?;
            aim(&format!("{n}.aim_mm"), &s.aim_mm)?;
            range(&format!("{n}.cone_deg"), s.cone_deg, 0.5, 60.0)?;
            range(&format!("{n}.softness_deg"), s.softness_deg, 0.0, s.cone_deg)?;
            range(&format!("{n}.intensity"), s.intensity, 0.0, 100.0)?;
            colour(&format!("{n}.colour"), &s.colour)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_state_round_trips_through_json() {
        let s = State::default();
        assert_eq!(State::parse(&s.to_json()).unwrap(), s);
    }

    #[test]
    fn hostile_states_are_refused_with_a_reason() {
        let good = State::default().to_json();
        for (bad, says) in [
            (String::from("javascript:alert(1)"), "not a viewer state"),
            (String::from("<img src=x onerror=alert(1)>"), "not a viewer state"),
            (good.replace("\"varying\"", "\"<script>\""), "expected varying"),
            (good.replace("dipolar-view/2", "dipolar-view/9"), "this viewer reads"),
            (
                good.replace(
                    "\"overlay\":null",
                    "\"overlay\":{\"map\":\"<b>\",\"channel\":\"R\",\"opacity\":1}",
                ),
                "overlay.map",
            ),
            (
                good.replace(
                    "\"overlay\":null",
                    "\"overlay\":{\"map\":\"mask\",\"channel\":\"R\",\"opacity\":1}",
                ),
                "mask has Y",
            ),
            (
                good.replace(
                    "\"overlay\":null",
                    "\"overlay\":{\"map\":\"ld\",\"channel\":\"G\",\"opacity\":2}",
                ),
                "opacity",
            ),
            (good.replace("\"split\":null", "\"split\":{\"mode\":\"average\",\"at\":1.5}"), "split.at"),
            (
                good.replace("\"split\":null", "\"split\":{\"mode\":\"constant:nobody\",\"at\":0.5}"),
                "split.mode",
            ),
            (good.replace("\"pan_mm\":[0.0,0.0]", "\"pan_mm\":[1e9,0.0]"), "pan_mm"),
            (good.replacen("\"aim_mm\":[0.0,0.0,0.0]", "\"aim_mm\":[0.0,null,0.0]", 1), "not a viewer state"),
            (good.replace("\"exposure\":1.0", "\"exposure\":1e308"), "exposure"),
            (good.replace("\"cone_deg\":9.0", "\"cone_deg\":-1"), "cone_deg"),
            (good.replace("\"shadows\":true", "\"shadows\":true,\"extra\":1"), "unknown field"),
            ("x".repeat(70_000), "64 KB"),
        ] {
            let e = State::parse(&bad).unwrap_err();
            assert!(e.contains(says), "{bad:.80}: {e}");
        }
    }

    #[test]
    fn a_version_1_state_reads_as_the_same_view_and_may_not_use_version_2_keys() {
        // As dipolar-view/1 wrote it: lights' orbits with zoom, no pan, aims, split or overlay.
        let v1 = r#"{"format":"dipolar-view/1","mode":"average","exposure":2.0,"subsurface":true,
            "shadows":false,"ambient":0.0,"camera":{"yaw_deg":10.0,"pitch_deg":-5.0,"zoom":1.5},
            "stripes":[{"at":{"yaw_deg":-25.0,"pitch_deg":5.0,"zoom":1.0},"period_px":48.0,"width_px":12.0,
            "angle_deg":20.0,"phase_px":3.0,"colour":[1.0,1.0,1.0],"intensity":1.0}],"spots":[]}"#;
        let s = State::parse(v1).unwrap();
        assert_eq!(s.format, FORMAT);
        assert_eq!(s.camera, View { yaw_deg: 10.0, pitch_deg: -5.0, zoom: 1.5, pan_mm: [0.0; 2] });
        assert_eq!(s.stripes[0].aim_mm, [0.0; 3]);
        assert_eq!(State::parse(&s.to_json()).unwrap(), s, "written back as version 2");
        let e =
            State::parse(&v1.replace(r#""spots":[]"#, r#""spots":[],"split":{"mode":"varying","at":0.5}"#))
                .unwrap_err();
        assert!(e.contains("use dipolar-view/2"), "{e}");
    }

    #[test]
    fn the_documented_example_is_the_default_state() {
        let doc = include_str!("../../docs/share-link.md");
        let example =
            doc.split("```json\n").nth(1).and_then(|b| b.split("```").next()).expect("a json block");
        assert_eq!(State::parse(example).unwrap(), State::default());
        let written: serde_json::Value = serde_json::from_str(&State::default().to_json()).unwrap();
        assert_eq!(
            serde_json::from_str::<serde_json::Value>(example).unwrap(),
            written,
            "written as documented"
        );
    }

    #[test]
    fn every_overlay_map_and_channel_validates() {
        for spec in overlays() {
            let (map, channels) = (spec.name, spec.channels);
            for c in channels {
                let s = State {
                    overlay: Some(Overlay { map: map.into(), channel: (*c).into(), opacity: 0.5 }),
                    split: Some(Split { mode: "constant:skin1".into(), at: 0.25 }),
                    ..State::default()
                };
                assert_eq!(State::parse(&s.to_json()).unwrap(), s);
            }
        }
    }
}
