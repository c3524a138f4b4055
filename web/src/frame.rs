//! The face's frame: how a viewer [`State`] (orbits, aims and pans about the face's
//! centre, `docs/share-link.md`) becomes the renderer's camera and lights, and back
//! from the canvas: the ray through a pixel, the aim at a picked point, the stripe
//! coordinate under it (what dragging a light changes).

use crate::state::{Aim, Orbit, State, Stripes, View};
use dipolar_core::camera::{Distortion, Pinhole};
use dipolar_face::Bundle;
use dipolar_gpu as gpu;
use glam::{DVec2, DVec3};

/// Distance of lights from the face's centre, mm.
pub const LIGHT_DISTANCE_MM: f64 = 600.0;
/// A stripe projector's pixels and horizontal field of view, degrees.
pub const PROJECTOR_PX: (u32, u32, f64) = (1024, 768, 30.0);

/// The face's centre and the capture camera's axes and distance.
#[derive(Debug, Clone, Copy)]
pub struct Frame {
    /// The mesh's centroid, mm.
    pub centre_mm: DVec3,
    /// Unit vector from the centre towards the capture camera.
    pub back: DVec3,
    /// The capture camera's up, unit.
    pub up: DVec3,
    /// `up x back`: the capture camera's right.
    pub right: DVec3,
    /// The capture camera's distance from the centre, mm.
    pub distance_mm: f64,
    /// The capture camera.
    pub camera: Pinhole,
}

fn f32s(a: DVec3) -> [f32; 3] {
    a.to_array().map(|x| x as f32)
}

fn unit(a: DVec3) -> DVec3 {
    a.try_normalize().unwrap_or(DVec3::Z)
}

impl Frame {
    /// The frame of a bundle: the mesh's centroid and the capture camera.
    pub fn of(bundle: &Bundle) -> Self {
        let n = bundle.positions_mm.len().max(1) as f64;
        let centre =
            bundle.positions_mm.iter().fold(DVec3::ZERO, |acc, p| acc + DVec3::from(p.map(f64::from))) / n;
        let camera = bundle.pinhole();
        let to_camera = camera.position_mm - centre;
        let back = unit(to_camera);
        let up = -camera.world_from_view_rotation.y_axis;
        Self {
            centre_mm: centre,
            back,
            up,
            right: unit(up.cross(back)),
            distance_mm: to_camera.length().max(1.0),
            camera,
        }
    }

    /// The unit direction of an orbit from the centre.
    fn direction(&self, yaw_deg: f64, pitch_deg: f64) -> DVec3 {
        let (yaw, pitch) = (yaw_deg.to_radians(), pitch_deg.to_radians());
        let horizontal = self.back * yaw.cos() + self.right * yaw.sin();
        unit(horizontal * pitch.cos() + self.up * pitch.sin())
    }

    /// Where a light at `o` sits.
    fn place(&self, o: &Orbit) -> DVec3 {
        self.centre_mm + self.direction(o.yaw_deg, o.pitch_deg) * LIGHT_DISTANCE_MM
    }

    /// The world point an aim names.
    pub fn aim_point(&self, aim: &Aim) -> DVec3 {
        self.centre_mm + self.right * aim[0] + self.up * aim[1] + self.back * aim[2]
    }

    /// The aim that names world point `p` (inverse of [`Frame::aim_point`]).
    pub fn aim_of(&self, p: DVec3) -> Aim {
        let d = p - self.centre_mm;
        [d.dot(self.right), d.dot(self.up), d.dot(self.back)]
    }

    /// The viewing camera of `v` for a canvas of `width x height`: the capture camera
    /// (its field of view across the width, its principal point, square pixels) turned
    /// about the centre by the orbit, moved towards it by the zoom and shifted across the
    /// screen by the pan. The default view (no yaw, pitch or pan, zoom 1) is exactly the
    /// capture camera: the face is where the camera saw it.
    pub fn view(&self, v: &View, width: u32, height: u32) -> Pinhole {
        let (width, height) = (width.max(1), height.max(1));
        let c = &self.camera;
        let turn = self.turn(v.yaw_deg, v.pitch_deg);
        let axes = glam::DMat3::from_quat(turn) * c.world_from_view_rotation;
        let offset = c.position_mm - self.centre_mm;
        let shift = axes.x_axis * v.pan_mm[0] - axes.y_axis * v.pan_mm[1];
        let position = self.centre_mm + turn * offset / v.zoom.max(0.25) + shift;
        let k = f64::from(width) / f64::from(c.width.max(1));
        let centre_y = c.centre_px.y * k + 0.5 * (f64::from(height) - f64::from(c.height) * k);
        Pinhole {
            width,
            height,
            focal_px: c.focal_px * k,
            focal_y_px: c.focal_px * k,
            distortion: Distortion::NONE,
            centre_px: DVec2::new(c.centre_px.x * k, centre_y),
            world_from_view_rotation: axes,
            position_mm: position,
        }
    }

    /// The rotation taking the capture camera's direction from the centre (`back`) to the
    /// orbit's: `yaw` about `up`, then `pitch` towards `up`.
    fn turn(&self, yaw_deg: f64, pitch_deg: f64) -> glam::DQuat {
        let yaw = glam::DQuat::from_axis_angle(self.up, yaw_deg.to_radians());
        let right = yaw * self.right;
        glam::DQuat::from_axis_angle(-right, pitch_deg.to_radians()) * yaw
    }

    /// The pinhole of stripe projector `s`.
    pub fn projector(&self, s: &Stripes) -> Pinhole {
        let (w, h, fov) = PROJECTOR_PX;
        let (position, target) = (self.place(&s.at), self.aim_point(&s.aim_mm));
        Pinhole::look_at([w, h], fov, position, target, self.up, Distortion::NONE)
    }

    /// The coordinate across `s`'s stripes (projector pixels, before the phase) where
    /// its projector sees world point `p`, as the irradiance shader computes it; `None`
    /// behind the projector.
    pub fn stripe_coordinate(&self, s: &Stripes, p: DVec3) -> Option<f64> {
        let pin = self.projector(s);
        let q = pin.view_from_world(p);
        if q.z <= 1e-6 || !q.is_finite() {
            return None;
        }
        // Pixel minus the image centre (the shader's `px + 0.5 - size / 2`, continuous).
        let c = (pin.focal_px * q.x / q.z, pin.focal_px * q.y / q.z);
        let a = s.angle_deg.to_radians();
        Some(c.0 * a.cos() + c.1 * a.sin())
    }

    /// The renderer's lights for `state`.
    pub fn lights(&self, state: &State) -> gpu::Lights {
        let f = |c: [f64; 3]| c.map(|v| v as f32);
        gpu::Lights {
            projectors: state
                .stripes
                .iter()
                .map(|s| gpu::Projector {
                    pinhole: gpu::Pinhole::from(&self.projector(s)),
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
                    let position = self.place(&s.at);
                    gpu::Spotlight {
                        position_mm: f32s(position),
                        axis: f32s(unit(self.aim_point(&s.aim_mm) - position)),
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

    fn frame() -> Frame {
        // A camera 500 mm in front of the origin, looking along +z (down = +y).
        let camera = Pinhole {
            width: 640,
            height: 480,
            focal_px: 800.0,
            focal_y_px: 800.0,
            distortion: Distortion::NONE,
            centre_px: DVec2::new(320.0, 240.0),
            world_from_view_rotation: glam::DMat3::IDENTITY,
            position_mm: DVec3::new(0.0, 0.0, -500.0),
        };
        let back = DVec3::NEG_Z;
        let up = DVec3::NEG_Y;
        Frame { centre_mm: DVec3::ZERO, back, up, right: up.cross(back), distance_mm: 500.0, camera }
    }

    #[test]
    fn the_default_view_is_the_capture_camera_and_its_centre_ray_hits_the_centre() {
        let f = frame();
        let v = f.view(&State::default().camera, 640, 480);
        assert_eq!(v.position_mm, DVec3::new(0.0, 0.0, -500.0));
        let (o, d) = (v.position_mm, v.ray(DVec2::new(320.0, 240.0)));
        assert!((o + d * 500.0).length() < 1e-6, "{}", o + d * 500.0);
        // A pixel right of the centre looks right of the face (the camera's +x).
        let d = v.ray(DVec2::new(420.0, 240.0));
        assert!(d.dot(f.right) > 0.1);
    }

    #[test]
    fn the_orbit_turns_the_camera_to_the_lights_directions_and_keeps_the_centre_in_view() {
        let f = frame();
        for (yaw, pitch) in [(30.0, 0.0), (-50.0, 20.0), (0.0, -60.0), (170.0, 80.0)] {
            let v = f.view(&View { yaw_deg: yaw, pitch_deg: pitch, zoom: 2.0, pan_mm: [0.0; 2] }, 640, 480);
            let at = v.position_mm;
            let expected = f.centre_mm + f.direction(yaw, pitch) * 250.0;
            assert!((at - expected).length() < 1e-3, "{yaw} {pitch}: {at} vs {expected}");
            let forward = v.world_from_view_rotation.z_axis;
            assert!(forward.dot((f.centre_mm - at).normalize()) > 1.0 - 1e-6, "looks at the centre");
        }
    }

    #[test]
    fn the_default_view_is_the_capture_camera_scaled_to_the_canvas() {
        let mut f = frame();
        f.camera.centre_px = DVec2::new(300.0, 250.0);
        let v = f.view(&State::default().camera, 1280, 1000);
        assert_eq!((v.focal_px, v.centre_px), (1600.0, DVec2::new(600.0, 500.0 + 20.0)));
        assert!(v.is_ideal());
        assert_eq!(
            (v.world_from_view_rotation, v.position_mm),
            (f.camera.world_from_view_rotation, f.camera.position_mm)
        );
    }

    #[test]
    fn a_pan_moves_the_view_across_the_screen_without_turning_it() {
        let f = frame();
        let mut view = State::default().camera;
        view.pan_mm = [10.0, -5.0];
        let v = f.view(&view, 640, 480);
        let at = v.position_mm + v.ray(DVec2::new(320.0, 240.0)) * 500.0;
        assert!((at - (f.right * 10.0 - f.up * 5.0)).length() < 1e-4, "{at}");
        assert_eq!(v.world_from_view_rotation.z_axis, DVec3::Z);
    }

    #[test]
    fn aims_round_trip_and_point_the_spot_at_them() {
        let f = frame();
        let p = DVec3::new(12.0, -30.0, 4.0);
        assert!((f.aim_point(&f.aim_of(p)) - p).length() < 1e-12);
        let mut s = State::default();
        s.spots[0].aim_mm = f.aim_of(p);
        let spot = &f.lights(&s).spotlights[0];
        let from = DVec3::from(spot.position_mm.map(f64::from));
        let axis = DVec3::from(spot.axis.map(f64::from));
        assert!(axis.dot((p - from).normalize()) > 1.0 - 1e-6);
    }

    #[test]
    fn moving_the_phase_by_the_stripe_coordinate_keeps_a_point_in_the_same_place_of_the_pattern() {
        let f = frame();
        let s = State::default().stripes[0].clone();
        let (a, b) = (DVec3::new(0.0, 0.0, 0.0), DVec3::new(20.0, 5.0, 0.0));
        let (sa, sb) = (f.stripe_coordinate(&s, a).unwrap(), f.stripe_coordinate(&s, b).unwrap());
        assert!((sa - sb).abs() > 5.0, "{sa} {sb}");
        // The centre is on the projector's axis: its coordinate is 0.
        assert!(sa.abs() < 1e-3, "{sa}");
        let behind = f.place(&s.at) * 2.0 - f.centre_mm;
        assert!(f.stripe_coordinate(&s, behind).is_none());
    }
}
