//! What each projector pixel emits for each image of the sequence, as a fraction of a
//! white pixel: the pattern, plus, only when the scene declares them, the projector's
//! black level (`projector_black`: dark pixels give `black_level`) and its defocus
//! (`defocus`: the image blurred by a Gaussian of `projector.blur_px`, or, with an
//! `aperture_mm`, of the thin lens's blur at the lit point's distance,
//! `dipolar_core::camera::defocus`), and its brightness falloff towards the corners
//! (`falloff`: `projector.falloff_corner`, `dipolar_core::camera::falloff`).
//!
//! Every image of the sequence is a function of one projector coordinate (stripes and
//! Gray codes vary along one axis; black and fully lit along none), so each image is a
//! 1-D table and the blur a 1-D convolution: exact, and cheap. A blur that varies with
//! distance keeps one table per [`LEVEL_STEP_PX`] of blur and interpolates between the
//! two around a point's.

use crate::scene::LoadedScene;
use dipolar_core::Orientation;
use dipolar_core::camera::Defocus;
use dipolar_core::sequence::{Axis, PatternImage};
use glam::DVec3;

/// Spacing of the blur levels of a depth-dependent defocus, projector pixels (a linear
/// interpolation between Gaussians 0.05 px apart is within 1e-3 of the Gaussian between).
pub const LEVEL_STEP_PX: f64 = 0.05;

/// Per image: the axis it varies along and its emission along that axis.
#[derive(Debug, Clone)]
pub struct Emission {
    /// Per image: its axis, and its line at each blur level.
    images: Vec<(Option<Axis>, Vec<Vec<f32>>)>,
    /// A blur that varies with distance: the lens, the projector's focal length
    /// (pixels), position and forward axis, and the blur of level 0.
    depth: Option<DepthOfField>,
    /// With `falloff`: each projector pixel's relative brightness (row-major), and the
    /// image width.
    brightness: Option<(Vec<f32>, u32)>,
    /// Table entries of dark pixels that emit the black level (0 unless `projector_black`).
    pub black_texels: u64,
    /// Table entries the blur changed (0 unless `defocus`).
    pub blurred_texels: u64,
}

impl Emission {
    /// The emission of `images` under `scene`'s projector and effects.
    pub fn new(scene: &LoadedScene, images: &[PatternImage]) -> Self {
        let s = &scene.scene;
        let sequence = scene.sequence();
        let black = if s.effects.projector_black { s.projector.black_level } else { 0.0 };
        let defocus = s.projector.defocus();
        let depth = (s.effects.defocus && defocus.aperture_mm > 0.0).then(|| {
            let pinhole = s.projector.view().pinhole();
            DepthOfField::new(defocus, &pinhole, scene)
        });
        let blur = s.effects.defocus.then_some(s.projector.blur_px).filter(|b| *b > 0.0);
        let levels: Vec<f64> = match &depth {
            Some(d) => (0..d.levels).map(|l| d.floor_px + l as f64 * LEVEL_STEP_PX).collect(),
            None => vec![blur.unwrap_or(0.0)],
        };
        let (mut black_texels, mut blurred_texels) = (0, 0);
        let images = images
            .iter()
            .map(|&image| {
                let axis = axis_of(scene, image);
                let n = match axis {
                    None => 1,
                    Some(Axis::Column) => s.projector.resolution[0],
                    Some(Axis::Row) => s.projector.resolution[1],
                };
                let mut line: Vec<f32> = (0..n)
                    .map(|i| {
                        let (c, r) = if axis == Some(Axis::Row) { (0, i) } else { (i, 0) };
                        let level = sequence.level(image, c, r);
                        if level < 1.0 {
                            black_texels += u64::from(black > 0.0);
                        }
                        (black + (1.0 - black) * level) as f32
                    })
                    .collect();
                let lines = levels
                    .iter()
                    .map(|&sigma| {
                        if sigma > 0.0 && n > 1 {
                            let blurred = gaussian_blur(&line, sigma);
                            blurred_texels +=
                                line.iter().zip(&blurred).filter(|(a, b)| a != b).count() as u64;
                            blurred
                        } else {
                            line.clone()
                        }
                    })
                    .collect();
                line.clear();
                (axis, lines)
            })
            .collect();
        let brightness = (s.effects.falloff && !s.projector.falloff().is_flat()).then(|| {
            let pinhole = s.projector.view().pinhole();
            let falloff = s.projector.falloff();
            let [w, h] = s.projector.resolution;
            let map = (0..w * h)
                .map(|i| {
                    let px = glam::DVec2::new(f64::from(i % w) + 0.5, f64::from(i / w) + 0.5);
                    falloff.relative(&pinhole, px) as f32
                })
                .collect();
            (map, w)
        });
        Self { images, depth, brightness, black_texels, blurred_texels }
    }

    /// Number of images.
    pub fn len(&self) -> usize {
        self.images.len()
    }

    /// Emission of image number `k` at projector pixel (`column`, `row`), blurred as at
    /// the focal plane (or everywhere, without a depth of field).
    pub fn value(&self, k: usize, column: u32, row: u32) -> f32 {
        self.at_level(k, column, row, 0) * self.brightness(column, row)
    }

    /// The projector pixel's relative brightness (1 without `falloff`).
    fn brightness(&self, column: u32, row: u32) -> f32 {
        match &self.brightness {
            Some((map, w)) => map.get((row * w + column) as usize).copied().unwrap_or(1.0),
            None => 1.0,
        }
    }

    /// Emission of image number `k` at projector pixel (`column`, `row`) as it lands on
    /// the point `point_mm`: blurred as at that point's distance.
    pub fn value_at(&self, k: usize, column: u32, row: u32, point_mm: DVec3) -> f32 {
        let Some(depth) = &self.depth else { return self.value(k, column, row) };
        let level = depth.level(point_mm);
        let (l0, f) = (level.floor() as usize, level.fract() as f32);
        let a = self.at_level(k, column, row, l0);
        let b = self.brightness(column, row);
        if f == 0.0 {
            return a * b;
        }
        (a + f * (self.at_level(k, column, row, l0 + 1) - a)) * b
    }

    fn at_level(&self, k: usize, column: u32, row: u32, level: usize) -> f32 {
        let (axis, lines) = &self.images[k];
        let line = &lines[level.min(lines.len() - 1)];
        match axis {
            None => line[0],
            Some(Axis::Column) => line[column as usize],
            Some(Axis::Row) => line[row as usize],
        }
    }
}

/// A projector blur that grows away from the focal plane.
#[derive(Debug, Clone)]
struct DepthOfField {
    defocus: Defocus,
    focal_px: f64,
    position_mm: DVec3,
    forward: DVec3,
    floor_px: f64,
    /// Blur levels kept: level `l` is `floor_px + l LEVEL_STEP_PX`.
    levels: usize,
}

impl DepthOfField {
    /// Levels up to the widest blur between half and one and a half times the distance
    /// to the projector's look-at point (a head is far thinner; points beyond take the
    /// nearest level), at most 50 px.
    fn new(defocus: Defocus, projector: &dipolar_core::camera::Pinhole, scene: &LoadedScene) -> Self {
        let forward = projector.world_from_view_rotation.col(2);
        let look_at = DVec3::from(scene.scene.projector.look_at_mm);
        let d0 = (look_at - projector.position_mm).dot(forward).max(1.0);
        let widest = [0.5, 1.5]
            .map(|f| defocus.sigma_px(f * d0, projector.focal_px))
            .into_iter()
            .fold(defocus.floor_px, f64::max);
        let widest = widest.min(50.0);
        let levels = ((widest - defocus.floor_px) / LEVEL_STEP_PX).ceil() as usize + 2;
        Self {
            defocus,
            focal_px: projector.focal_px,
            position_mm: projector.position_mm,
            forward,
            floor_px: defocus.floor_px,
            levels,
        }
    }

    /// The continuous level of the blur at `point_mm`.
    fn level(&self, point_mm: DVec3) -> f64 {
        let distance = (point_mm - self.position_mm).dot(self.forward);
        let sigma = self.defocus.sigma_px(distance, self.focal_px);
        ((sigma - self.floor_px) / LEVEL_STEP_PX).clamp(0.0, (self.levels - 1) as f64)
    }
}

/// The projector coordinate `image` varies along (`None`: constant).
fn axis_of(scene: &LoadedScene, image: PatternImage) -> Option<Axis> {
    match image {
        PatternImage::Black | PatternImage::FullyLit => None,
        PatternImage::Stripe { .. } => Some(match scene.stripes.orientation() {
            Orientation::Vertical => Axis::Column,
            Orientation::Horizontal => Axis::Row,
        }),
        PatternImage::Gray { axis, .. } => Some(axis),
        PatternImage::Fringe { .. } => Some(match scene.stripes.orientation() {
            Orientation::Vertical => Axis::Column,
            Orientation::Horizontal => Axis::Row,
        }),
    }
}

/// `line` convolved with a normalised Gaussian of standard deviation `sigma` pixels,
/// truncated at 4 sigma; edges clamp (the projector's border pixels repeat), so a
/// constant line stays exactly constant.
pub fn gaussian_blur(line: &[f32], sigma: f64) -> Vec<f32> {
    let reach = (4.0 * sigma).ceil() as i64;
    let weights: Vec<f64> = (-reach..=reach).map(|i| (-0.5 * (i as f64 / sigma).powi(2)).exp()).collect();
    let total: f64 = weights.iter().sum();
    let weights: Vec<f64> = weights.into_iter().map(|w| w / total).collect();
    convolve_clamped(line, &weights)
}

/// `line` convolved with the normalised, odd-length `kernel` (centred), edges clamped.
pub fn convolve_clamped(line: &[f32], kernel: &[f64]) -> Vec<f32> {
    let reach = (kernel.len() / 2) as i64;
    let n = line.len() as i64;
    (0..n)
        .map(|i| {
            let sum: f64 = (-reach..=reach)
                .zip(kernel)
                .map(|(d, w)| w * f64::from(line[(i + d).clamp(0, n - 1) as usize]))
                .sum();
            sum as f32
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene;
    use std::path::Path;

    fn scene(effects: &str) -> LoadedScene {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/scenes");
        let text = std::fs::read_to_string(dir.join("flat-slab.toml")).unwrap();
        let text =
            text.split("[effects]").next().unwrap().replace("[projector]", "[projector]\nblack_level = 0.01");
        scene::parse(&format!("{text}\n[effects]\n{effects}"), &dir.join("x.toml")).unwrap()
    }

    #[test]
    fn emission_matches_the_sequence_and_adds_only_declared_effects() {
        let plain = scene("");
        let images = plain.sequence().images();
        let e = Emission::new(&plain, &images);
        let seq = plain.sequence();
        for (k, &image) in images.iter().enumerate() {
            for (c, r) in [(0, 0), (17, 300), (1023, 767), (512, 5)] {
                assert_eq!(e.value(k, c, r), if seq.is_lit(image, c, r) { 1.0 } else { 0.0 }, "{image:?}");
            }
        }
        assert_eq!((e.black_texels, e.blurred_texels), (0, 0));
        let black = Emission::new(&scene("projector_black = true"), &images);
        assert_eq!(black.value(0, 3, 3), 0.01, "the black image shows the black level");
        assert!(black.black_texels > 0 && black.blurred_texels == 0);
        let blurred = Emission::new(&scene("defocus = true"), &images);
        assert!(blurred.blurred_texels > 0);
        // Blur keeps each stripe's light: the mean over a period is unchanged.
        let k = images.iter().position(|&i| i == PatternImage::Stripe { index: 5 }).unwrap();
        let mean = |e: &Emission| (400..440).map(|c| f64::from(e.value(k, c, 0))).sum::<f64>() / 40.0;
        assert!((mean(&blurred) - mean(&e)).abs() < 1e-6);
        assert!(blurred.value(k, 5, 0) < 1.0 && blurred.value(k, 4, 0) > 0.0, "edges soften");
        assert_eq!(blurred.value(1, 100, 100), 1.0, "fully lit stays exactly 1");
    }
}
