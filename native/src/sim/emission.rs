//! What each projector pixel emits for each image of the sequence, as a fraction of a
//! white pixel: the pattern, plus, only when the scene declares them, the projector's
//! black level (`projector_black`: dark pixels give `black_level`) and its defocus
//! (`defocus`: the image blurred by a Gaussian of `projector.blur_px`).
//!
//! Every image of the sequence is a function of one projector coordinate (stripes and
//! Gray codes vary along one axis; black and fully lit along none), so each image is a
//! 1-D table and the blur a 1-D convolution: exact, and cheap.

use crate::scene::LoadedScene;
use dipolar_core::Orientation;
use dipolar_core::sequence::{Axis, PatternImage};

/// Per image: the axis it varies along and its emission along that axis.
#[derive(Debug, Clone)]
pub struct Emission {
    images: Vec<(Option<Axis>, Vec<f32>)>,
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
        let blur = s.effects.defocus.then_some(s.projector.blur_px).filter(|b| *b > 0.0);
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
                        if sequence.is_lit(image, c, r) {
                            1.0
                        } else {
                            black_texels += u64::from(black > 0.0);
                            black as f32
                        }
                    })
                    .collect();
                if let (Some(sigma), true) = (blur, n > 1) {
                    let before = line.clone();
                    line = gaussian_blur(&line, sigma);
                    blurred_texels += before.iter().zip(&line).filter(|(a, b)| a != b).count() as u64;
                }
                (axis, line)
            })
            .collect();
        Self { images, black_texels, blurred_texels }
    }

    /// Number of images.
    pub fn len(&self) -> usize {
        self.images.len()
    }

    /// Emission of image number `k` at projector pixel (`column`, `row`).
    pub fn value(&self, k: usize, column: u32, row: u32) -> f32 {
        let (axis, line) = &self.images[k];
        match axis {
            None => line[0],
            Some(Axis::Column) => line[column as usize],
            Some(Axis::Row) => line[row as usize],
        }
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
    }
}

/// `line` convolved with a normalised Gaussian of standard deviation `sigma` pixels,
/// truncated at 4 sigma; edges clamp (the projector's border pixels repeat), so a
/// constant line stays exactly constant.
pub fn gaussian_blur(line: &[f32], sigma: f64) -> Vec<f32> {
    let reach = (4.0 * sigma).ceil() as i64;
    let weights: Vec<f64> = (-reach..=reach).map(|i| (-0.5 * (i as f64 / sigma).powi(2)).exp()).collect();
    let total: f64 = weights.iter().sum();
    let n = line.len() as i64;
    (0..n)
        .map(|i| {
            let sum: f64 = (-reach..=reach)
                .zip(&weights)
                .map(|(d, w)| w * f64::from(line[(i + d).clamp(0, n - 1) as usize]))
                .sum();
            (sum / total) as f32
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
