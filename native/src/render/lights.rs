//! Irradiance from a rig's lights at a surface point, in f64: the CPU reference's half
//! of `gpu/shaders/irradiance.wgsl` (the same formulas, term by term).
//!
//! Each light gives `E = intensity (d_ref / d)^2 cos(theta) f`, `f` the projector's
//! pattern at the pixel the point projects into (the pixel centre's value) or the
//! spotlight's cone falloff (smoothstep over `softness` inside the cone), times the
//! light's colour; the ambient term adds everywhere.

use super::rig::{LoadedRig, Pattern};
use dipolar_core::camera::Pinhole;
use glam::{DVec2, DVec3};

/// A projector ready to evaluate.
#[derive(Debug, Clone)]
pub struct ProjectorLight {
    pub pinhole: Pinhole,
    pub intensity: f64,
    pub reference_distance_mm: f64,
    pub pattern: Pattern,
    pub image: Option<Vec<[f32; 3]>>,
}

/// A spotlight ready to evaluate.
#[derive(Debug, Clone, Copy)]
pub struct SpotLight {
    pub position_mm: DVec3,
    pub axis: DVec3,
    pub cone_rad: f64,
    pub softness_rad: f64,
    pub colour: [f64; 3],
    pub intensity: f64,
    pub reference_distance_mm: f64,
}

/// Every light of a rig.
#[derive(Debug, Clone)]
pub struct Lights {
    pub projectors: Vec<ProjectorLight>,
    pub spots: Vec<SpotLight>,
    pub ambient: [f64; 3],
}

impl Lights {
    /// The lights of a loaded rig.
    pub fn new(loaded: &LoadedRig) -> Self {
        let rig = &loaded.rig;
        let projectors = rig
            .projectors
            .iter()
            .zip(&loaded.images)
            .map(|(p, image)| ProjectorLight {
                pinhole: p.pose.view().pinhole(),
                intensity: p.intensity,
                reference_distance_mm: p.reference_distance_mm,
                pattern: p.pattern.clone(),
                image: image.clone(),
            })
            .collect();
        let spots = rig
            .spotlights
            .iter()
            .map(|s| SpotLight {
                position_mm: DVec3::from(s.position_mm),
                axis: (DVec3::from(s.look_at_mm) - DVec3::from(s.position_mm)).normalize(),
                cone_rad: s.cone_deg.to_radians(),
                softness_rad: s.softness_deg.to_radians(),
                colour: s.colour,
                intensity: s.intensity,
                reference_distance_mm: s.reference_distance_mm,
            })
            .collect();
        Self { projectors, spots, ambient: rig.ambient }
    }

    /// Positions of every light, projectors first (the order of `visible`'s index).
    pub fn positions(&self) -> Vec<DVec3> {
        self.projectors
            .iter()
            .map(|p| p.pinhole.position_mm)
            .chain(self.spots.iter().map(|s| s.position_mm))
            .collect()
    }

    /// Irradiance (RGB) at `p` with unit normal `n`; `visible(light, p)` says whether
    /// light number `light` (projectors first) reaches `p` (asked only where it would
    /// add light).
    pub fn irradiance(&self, p: DVec3, n: DVec3, visible: &mut dyn FnMut(usize) -> bool) -> [f64; 3] {
        let mut e = self.ambient;
        for (i, pr) in self.projectors.iter().enumerate() {
            if let Some((value, falloff)) = pr.at(p, n)
                && visible(i)
            {
                (0..3).for_each(|c| e[c] += value[c] * falloff);
            }
        }
        for (i, s) in self.spots.iter().enumerate() {
            if let Some(falloff) = s.at(p, n)
                && visible(self.projectors.len() + i)
            {
                (0..3).for_each(|c| e[c] += s.colour[c] * falloff);
            }
        }
        e
    }
}

impl ProjectorLight {
    /// The pattern's colour at `p` and the scalar falloff, if it adds light.
    fn at(&self, p: DVec3, n: DVec3) -> Option<([f64; 3], f64)> {
        let uv = self.pinhole.project(p)?.floor();
        let (w, h) = (f64::from(self.pinhole.width), f64::from(self.pinhole.height));
        if uv.x < 0.0 || uv.y < 0.0 || uv.x >= w || uv.y >= h {
            return None;
        }
        let to_light = self.pinhole.position_mm - p;
        let d = to_light.length();
        let cosine = n.dot(to_light / d);
        if cosine <= 0.0 {
            return None;
        }
        let value = self.value(uv);
        if value == [0.0; 3] {
            return None;
        }
        let r = self.reference_distance_mm / d;
        Some((value, self.intensity * r * r * cosine))
    }

    /// The pattern at projector pixel `px` (integer coordinates).
    pub fn value(&self, px: DVec2) -> [f64; 3] {
        let size = DVec2::new(f64::from(self.pinhole.width), f64::from(self.pinhole.height));
        let c = px + DVec2::splat(0.5) - 0.5 * size;
        let along = |angle_deg: f64| {
            let a = angle_deg.to_radians();
            c.x * a.cos() + c.y * a.sin()
        };
        let lit = |on: bool, colour: &[f64; 3]| if on { *colour } else { [0.0; 3] };
        match &self.pattern {
            Pattern::Stripes { period_px, width_px, angle_deg, phase_px, colour } => {
                let t = along(*angle_deg) - phase_px;
                lit(t - period_px * (t / period_px).floor() < *width_px, colour)
            }
            Pattern::Line { width_px, offset_px, angle_deg, colour } => {
                lit((along(*angle_deg) - offset_px).abs() < 0.5 * width_px, colour)
            }
            Pattern::Image { .. } => {
                let pixels = self.image.as_ref().expect("image patterns are loaded with the rig");
                let v = pixels[(px.y as usize) * self.pinhole.width as usize + px.x as usize];
                v.map(f64::from)
            }
        }
    }
}

impl SpotLight {
    /// The scalar falloff at `p` (colour aside), if it adds light.
    fn at(&self, p: DVec3, n: DVec3) -> Option<f64> {
        let to_light = self.position_mm - p;
        let d = to_light.length();
        let l = to_light / d;
        let cosine = n.dot(l);
        if cosine.is_nan() || cosine <= 0.0 {
            return None;
        }
        let angle = (-l).dot(self.axis).clamp(-1.0, 1.0).acos();
        let f = if angle <= self.cone_rad - self.softness_rad {
            1.0
        } else if angle < self.cone_rad {
            let t = (self.cone_rad - angle) / self.softness_rad;
            t * t * (3.0 - 2.0 * t)
        } else {
            0.0
        };
        if f <= 0.0 {
            return None;
        }
        let r = self.reference_distance_mm / d;
        Some(self.intensity * r * r * cosine * f)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::rig::parse;
    use std::path::Path;

    fn lights(pattern: &str) -> Lights {
        let text = format!(
            "format = \"dipolar-lights/1\"\n[[projector]]\nresolution = [100, 80]\nfov_deg = 30\n\
             position_mm = [0, 0, 500]\nlook_at_mm = [0, 0, 0]\nreference_distance_mm = 500\npattern = {pattern}\n\
             [[spotlight]]\nposition_mm = [0, 0, 500]\nlook_at_mm = [0, 0, 0]\ncone_deg = 10\nsoftness_deg = 4\n\
             reference_distance_mm = 500\ncolour = [1, 0.5, 0.25]\n"
        );
        Lights::new(&parse(&text, Path::new("t.toml")).unwrap())
    }

    #[test]
    fn stripes_and_lines_light_whole_projector_pixels() {
        let l = lights("{ kind = \"stripes\", period_px = 10, width_px = 4, phase_px = 2 }");
        let p = &l.projectors[0];
        // Pixel centre x - 50 + 0.5 - phase 2: pixels 52..55 of each period of 10 are lit.
        let lit: Vec<u32> = (50..62).filter(|&x| p.value(DVec2::new(f64::from(x), 3.0))[0] > 0.0).collect();
        assert_eq!(lit, vec![52, 53, 54, 55]);
        let l = lights("{ kind = \"line\", width_px = 3, offset_px = 10.2, angle_deg = 90 }");
        let lit: Vec<u32> =
            (0..80).filter(|&y| l.projectors[0].value(DVec2::new(7.0, f64::from(y)))[0] > 0.0).collect();
        assert_eq!(lit, vec![49, 50, 51]);
    }

    #[test]
    fn irradiance_follows_distance_cosine_and_the_cone() {
        let l = lights("{ kind = \"stripes\", period_px = 10, width_px = 10 }");
        let up = DVec3::Z;
        let mut always = |_: usize| true;
        // On the axis at the reference distance, facing: projector 1 + spot colour.
        let e = l.irradiance(DVec3::ZERO, up, &mut always);
        assert!((e[0] - 2.0).abs() < 1e-12 && (e[1] - 1.5).abs() < 1e-12, "{e:?}");
        // Tilted 60 degrees: half.
        let tilted = DVec3::new(60f64.to_radians().sin(), 0.0, 60f64.to_radians().cos());
        let e = l.irradiance(DVec3::ZERO, tilted, &mut always);
        assert!((e[0] - 1.0).abs() < 1e-12, "{e:?}");
        // Outside the spot's cone (10 degrees at 500 mm: radius 88 mm), inside the projector's.
        let e = l.irradiance(DVec3::new(100.0, 0.0, 0.0), up, &mut always);
        assert!(e[0] == e[1] && e[1] == e[2] && e[0] > 0.9, "{e:?}");
        // Shadowed from every light: nothing.
        assert_eq!(l.irradiance(DVec3::ZERO, up, &mut |_| false), [0.0; 3]);
        // Facing away: nothing, and visibility is not even asked.
        assert_eq!(l.irradiance(DVec3::ZERO, -up, &mut |_| panic!("asked")), [0.0; 3]);
    }
}
