//! The viewer's state: what a share link carries (`dipolar-view/1`,
//! `docs/share-link.md`), and how it becomes the renderer's lights and view.
//!
//! Lights and the camera sit on spheres around the face's centre, placed by yaw and
//! pitch from the capture camera's direction (yaw about the camera's up, positive to
//! the viewer's right; pitch up), so a state means the same on every face. Parsing is
//! strict about types and ranges: a malformed or hostile state is refused whole with a
//! reason, and the page falls back to the defaults.

use crate::bundle::Bundle;
use dipolar_core::relight::Mode;
use dipolar_gpu as gpu;
use serde::{Deserialize, Serialize};

/// The version written into every state.
pub const FORMAT: &str = "dipolar-view/1";
/// Distance of lights from the face's centre, mm.
const LIGHT_DISTANCE_MM: f64 = 600.0;

/// Everything a share link restores.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct State {
    /// `dipolar-view/1`.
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
    pub camera: Orbit,
    /// Stripe projectors.
    pub stripes: Vec<Stripes>,
    /// Spotlights.
    pub spots: Vec<Spot>,
}

/// A place on the sphere about the face's centre, as seen from the capture camera.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Orbit {
    /// About the capture camera's up, degrees (positive: to the viewer's right).
    pub yaw_deg: f64,
    /// Up from the capture camera's direction, degrees.
    pub pitch_deg: f64,
    /// Camera only: 1 is the capture camera's distance; larger is closer.
    #[serde(default = "one")]
    pub zoom: f64,
}

fn one() -> f64 {
    1.0
}

/// A stripe projector aimed at the face's centre (1024 x 768 pixels, 30 degrees).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Stripes {
    /// Where the projector is (600 mm from the centre).
    pub at: Orbit,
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
            camera: Orbit { yaw_deg: 0.0, pitch_deg: 0.0, zoom: 1.0 },
            stripes: vec![Stripes {
                at: Orbit { yaw_deg: -25.0, pitch_deg: 5.0, zoom: 1.0 },
                period_px: 48.0,
                width_px: 12.0,
                angle_deg: 20.0,
                phase_px: 0.0,
                colour: [1.0; 3],
                intensity: 1.0,
            }],
            spots: vec![Spot {
                at: Orbit { yaw_deg: 30.0, pitch_deg: 25.0, zoom: 1.0 },
                cone_deg: 9.0,
                softness_deg: 3.0,
                colour: [1.0, 0.85, 0.7],
                intensity: 0.8,
            }],
        }
    }
}

impl State {
    /// Parses and validates a state (the share link's JSON); the reason on refusal.
    pub fn parse(json: &str) -> Result<Self, String> {
        if json.len() > 64 * 1024 {
            return Err("state longer than 64 KB".into());
        }
        let s: State = serde_json::from_str(json).map_err(|e| format!("not a viewer state: {e}"))?;
        s.validate()?;
        Ok(s)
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
            return Err(format!("format \"{}\": this viewer reads {FORMAT}", self.format.escape_default()));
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
        orbit("camera", &self.camera)?;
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
            range(&format!("{n}.cone_deg"), s.cone_deg, 0.5, 60.0)?;
            range(&format!("{n}.softness_deg"), s.softness_deg, 0.0, s.cone_deg)?;
            range(&format!("{n}.intensity"), s.intensity, 0.0, 100.0)?;
            colour(&format!("{n}.colour"), &s.colour)?;
        }
        Ok(())
    }
}

/// The face's frame: its centre and the capture camera's axes and distance.
#[derive(Debug, Clone, Copy)]
pub struct Frame {
    /// The mesh's centroid, mm.
    pub centre_mm: [f64; 3],
    /// Unit vector from the centre towards the capture camera.
    pub back: [f64; 3],
    /// The capture camera's up, unit.
    pub up: [f64; 3],
    /// The capture camera's distance from the centre, mm.
    pub distance_mm: f64,
    /// The capture camera.
    pub camera: gpu::Pinhole,
}

type V = [f64; 3];
fn add(a: V, b: V) -> V {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}
fn sub(a: V, b: V) -> V {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn scale(a: V, s: f64) -> V {
    a.map(|x| x * s)
}
fn dot(a: V, b: V) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn cross(a: V, b: V) -> V {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}
fn unit(a: V) -> V {
    let l = dot(a, a).sqrt();
    if l > 0.0 { scale(a, 1.0 / l) } else { [0.0, 0.0, 1.0] }
}
fn f32s(a: V) -> [f32; 3] {
    a.map(|x| x as f32)
}

impl Frame {
    /// The frame of a bundle: the mesh's centroid and the capture camera.
    pub fn of(bundle: &Bundle, camera: gpu::Pinhole) -> Self {
        let n = bundle.positions_mm.len().max(1) as f64;
        let centre = bundle
            .positions_mm
            .iter()
            .fold([0.0; 3], |acc, p| add(acc, [f64::from(p[0]), f64::from(p[1]), f64::from(p[2])]))
            .map(|v| v / n);
        let c = &bundle.camera;
        let to_camera = sub(c.position_mm, centre);
        Self {
            centre_mm: centre,
            back: unit(to_camera),
            up: scale(c.world_from_view[1], -1.0),
            distance_mm: dot(to_camera, to_camera).sqrt().max(1.0),
            camera,
        }
    }

    /// The point at `distance` from the centre in the direction of `o`.
    fn place(&self, o: &Orbit, distance: f64) -> V {
        let right = unit(cross(self.up, self.back));
        let (yaw, pitch) = (o.yaw_deg.to_radians(), o.pitch_deg.to_radians());
        let horizontal = add(scale(self.back, yaw.cos()), scale(right, yaw.sin()));
        let dir = unit(add(scale(horizontal, pitch.cos()), scale(self.up, pitch.sin())));
        add(self.centre_mm, scale(dir, distance))
    }

    /// A pinhole at `position` looking at the centre, `width x height`, horizontal field `fov_deg`.
    fn look(&self, position: V, width: u32, height: u32, fov_deg: f64) -> gpu::Pinhole {
        let forward = unit(sub(self.centre_mm, position));
        // As `Pinhole::from_view` natively: right = forward x up, down = forward x right.
        let right = unit(cross(forward, self.up));
        let down = cross(forward, right);
        gpu::Pinhole {
            width,
            height,
            focal_px: (0.5 * f64::from(width) / (0.5 * fov_deg.to_radians()).tan()) as f32,
            centre_px: [0.5 * width as f32, 0.5 * height as f32],
            world_from_view: [f32s(right), f32s(down), f32s(forward)],
            position_mm: f32s(position),
        }
    }

    /// The viewing camera of `state` for a canvas of `width x height`: the capture
    /// camera's field of view, orbiting the centre.
    pub fn view(&self, o: &Orbit, width: u32, height: u32) -> gpu::Pinhole {
        let fov =
            2.0 * (0.5 * f64::from(self.camera.width) / f64::from(self.camera.focal_px)).atan().to_degrees();
        self.look(self.place(o, self.distance_mm / o.zoom.max(0.25)), width.max(1), height.max(1), fov)
    }

    /// The renderer's lights for `state`.
    pub fn lights(&self, state: &State) -> gpu::Lights {
        let f = |c: [f64; 3]| c.map(|v| v as f32);
        gpu::Lights {
            projectors: state
                .stripes
                .iter()
                .map(|s| gpu::Projector {
                    pinhole: self.look(self.place(&s.at, LIGHT_DISTANCE_MM), 1024, 768, 30.0),
                    intensity: s.intensity as f32,
                    reference_distance_mm: LIGHT_DISTANCE_MM as f32,
                    pattern: gpu::Pattern::Stripes {
                        period_px: s.period_px as f32,
                        width_px: s.width_px as f32,
                        angle_rad: s.angle_deg.to_radians() as f32,
                        phase_px: s.phase_px as f32,
                        colour: f(s.colour),
                    },
                })
                .collect(),
            spotlights: state
                .spots
                .iter()
                .map(|s| {
                    let position = self.place(&s.at, LIGHT_DISTANCE_MM);
                    gpu::Spotlight {
                        position_mm: f32s(position),
                        axis: f32s(unit(sub(self.centre_mm, position))),
                        cone_rad: s.cone_deg.to_radians() as f32,
                        softness_rad: s.softness_deg.to_radians() as f32,
                        colour: f(s.colour),
                        intensity: s.intensity as f32,
                        reference_distance_mm: LIGHT_DISTANCE_MM as f32,
                    }
                })
                .collect(),
            ambient: [state.ambient as f32; 3],
            shadows: state.shadows,
            subsurface: state.subsurface,
            colour_matrix: {
                let e = state.exposure as f32;
                [[e, 0.0, 0.0], [0.0, e, 0.0], [0.0, 0.0, e]]
            },
        }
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
            (good.replace("dipolar-view/1", "dipolar-view/9"), "this viewer reads"),
            (good.replace("\"exposure\":1.0", "\"exposure\":1e308"), "exposure"),
            (good.replace("\"cone_deg\":9.0", "\"cone_deg\":-1"), "cone_deg"),
            (good.replace("\"shadows\":true", "\"shadows\":true,\"extra\":1"), "unknown field"),
            ("x".repeat(70_000), "64 KB"),
        ] {
            let e = State::parse(&bad).unwrap_err();
            assert!(e.contains(says), "{bad:.80}: {e}");
        }
    }
}
