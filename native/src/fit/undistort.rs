//! Stage 1b of the fit, only for a camera with a lens (`dipolar_core::camera::lens`) or non-square
//! pixels: the merged images are resampled onto the ideal pinhole with the camera's
//! pose, principal point and horizontal focal length (`Pinhole::ideal`), so decoding,
//! geometry, the maps, the bundle and every renderer downstream see a plain pinhole.
//! Each ideal pixel centre's ray is projected through the real lens and the image is
//! read there by Catmull-Rom bicubic interpolation between pixel centres (bilinear
//! reading blurred the stripes enough to add 2-3 % to `ld`; measured in `fit::tests`);
//! outside the real image it reads black, which no pattern decodes.

use super::hdr::Merged;
use dipolar_core::camera::Pinhole;
use glam::DVec2;
use rayon::prelude::*;
use std::ops::Range;

/// Where each ideal pixel reads the real image: the real image's continuous pixel-centre
/// coordinates there (`None` outside the image).
#[derive(Debug, Clone)]
pub struct Resample {
    width: usize,
    height: usize,
    at: Vec<Option<[f32; 2]>>,
}

/// Catmull-Rom weights for the four samples around a fraction `t` in [0, 1).
fn catmull_rom(t: f32) -> [f32; 4] {
    let (t2, t3) = (t * t, t * t * t);
    [
        0.5 * (-t3 + 2.0 * t2 - t),
        0.5 * (3.0 * t3 - 5.0 * t2 + 2.0),
        0.5 * (-3.0 * t3 + 4.0 * t2 + t),
        0.5 * (t3 - t2),
    ]
}

impl Resample {
    /// The resampling from `camera`'s image to `camera.ideal()`'s.
    pub fn to_ideal(camera: &Pinhole) -> Self {
        let ideal = camera.ideal();
        let (w, h) = (camera.width as usize, camera.height as usize);
        let at = (0..w * h)
            .into_par_iter()
            .map(|i| {
                let p = DVec2::new((i % w) as f64 + 0.5, (i / w) as f64 + 0.5);
                let seen = camera.project(ideal.position_mm + ideal.ray(p))?;
                if !(seen.x >= 0.0 && seen.y >= 0.0 && seen.x <= w as f64 && seen.y <= h as f64) {
                    return None;
                }
                // Pixel (x, y)'s centre is (x + 0.5, y + 0.5).
                let c = seen - DVec2::splat(0.5);
                Some([c.x as f32, c.y as f32])
            })
            .collect();
        Self { width: w, height: h, at }
    }

    /// Visits the 4 x 4 samples (index, weight) that make pixel `i` (edges clamped).
    fn taps(&self, at: [f32; 2], mut f: impl FnMut(usize, f32)) {
        let (x0, y0) = (at[0].floor(), at[1].floor());
        let (wx, wy) = (catmull_rom(at[0] - x0), catmull_rom(at[1] - y0));
        let clamp = |v: f32, n: usize| (v.max(0.0) as usize).min(n - 1);
        for (j, wy) in wy.iter().enumerate() {
            let y = clamp(y0 + j as f32 - 1.0, self.height);
            for (k, wx) in wx.iter().enumerate() {
                let x = clamp(x0 + k as f32 - 1.0, self.width);
                f(y * self.width + x, wx * wy);
            }
        }
    }

    /// The rows of the real image whose samples make the ideal image's `rows` (edges
    /// clamped as [`Self::taps`] clamps them; empty where none of them is inside).
    pub fn source_rows(&self, rows: Range<usize>) -> Range<usize> {
        let clamp = |v: f32| (v.max(0.0) as usize).min(self.height - 1);
        let at = &self.at[rows.start * self.width..rows.end * self.width];
        let (lo, hi) = at.iter().flatten().fold((usize::MAX, 0), |(lo, hi), a| {
            let y0 = a[1].floor();
            (lo.min(clamp(y0 - 1.0)), hi.max(clamp(y0 + 2.0) + 1))
        });
        if lo > hi { 0..0 } else { lo..hi }
    }

    /// Ideal pixels `rows` of an image whose real rows `from` are held in `image`.
    fn rgb_rows(&self, image: &[[f32; 3]], from: usize, rows: Range<usize>) -> Vec<[f32; 3]> {
        let offset = from * self.width;
        self.at[rows.start * self.width..rows.end * self.width]
            .par_iter()
            .map(|a| {
                let mut out = [0.0f32; 3];
                if let Some(a) = a {
                    self.taps(*a, |k, w| {
                        for (o, v) in out.iter_mut().zip(image[k - offset]) {
                            *o += w * v;
                        }
                    });
                }
                out
            })
            .collect()
    }

    /// An RGB image resampled (the tests' truth maps; the fit resamples bands).
    #[cfg_attr(
        not(test),
        expect(dead_code, reason = "the fit resamples bands; whole images are the tests' truth")
    )]
    pub fn rgb(&self, image: &[[f32; 3]]) -> Vec<[f32; 3]> {
        self.rgb_rows(image, 0, 0..self.height)
    }

    /// A single-channel image resampled (the tests' truth maps).
    #[cfg_attr(
        not(test),
        expect(dead_code, reason = "the fit resamples whole images; single maps are the tests' truth")
    )]
    pub fn scalar(&self, image: &[f32]) -> Vec<f32> {
        self.at
            .par_iter()
            .map(|a| {
                let mut out = 0.0;
                if let Some(a) = a {
                    self.taps(*a, |k, w| out += w * image[k]);
                }
                out
            })
            .collect()
    }

    /// Ideal pixels `rows` of a per-pixel flag whose real rows `from` are held in
    /// `flags`: set where any sample read is (saturation spreads).
    fn any_rows(&self, flags: &[bool], from: usize, rows: Range<usize>) -> Vec<bool> {
        let offset = from * self.width;
        self.at[rows.start * self.width..rows.end * self.width]
            .par_iter()
            .map(|a| {
                let mut set = false;
                if let Some(a) = a {
                    self.taps(*a, |k, w| set |= w != 0.0 && flags[k - offset]);
                }
                set
            })
            .collect()
    }

    /// The ideal camera's rows `rows` of merged images that hold the real rows
    /// [`Self::source_rows`] gives for them.
    pub fn band(&self, m: &Merged, rows: Range<usize>) -> Merged {
        let from = m.first_row as usize;
        Merged {
            data: m.data.iter().map(|image| self.rgb_rows(image, from, rows.clone())).collect(),
            saturated: self.any_rows(&m.saturated, from, rows.clone()),
            non_finite: self.any_rows(&m.non_finite, from, rows.clone()),
            height: rows.len() as u32,
            first_row: rows.start as u32,
            images: m.images.clone(),
            ..*m
        }
    }

    /// The merged images as the ideal camera would have taken them.
    pub fn merged(&self, m: Merged) -> Merged {
        self.band(&m, 0..self.height)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::View;
    use dipolar_core::camera::Distortion;
    use glam::DVec3;

    fn camera(distortion: [f64; 5]) -> Pinhole {
        View {
            resolution: [64, 48],
            fov_deg: 40.0,
            position_mm: [0.0, 0.0, 500.0],
            look_at_mm: [0.0, 0.0, 0.0],
            up: [0.0, 1.0, 0.0],
            distortion,
        }
        .pinhole()
    }

    #[test]
    fn an_ideal_camera_resamples_to_itself_and_a_lens_is_undone() {
        // A smooth image of the plane z = 0 (a linear ramp in world x and y), as the
        // distorted camera sees it; resampled, it is the ideal camera's view.
        let lensed = camera([-0.2, 0.05, 0.001, 0.0, 0.0]);
        assert!(!lensed.is_ideal() && !Distortion([-0.2, 0.05, 0.001, 0.0, 0.0]).is_none());
        let ramp = |cam: &Pinhole, i: usize| {
            let w = cam.width as usize;
            let p = cam.ray_on_plane(
                DVec2::new((i % w) as f64 + 0.5, (i / w) as f64 + 0.5),
                DVec3::ZERO,
                DVec3::Z,
            );
            p.map_or(0.0, |p| (1.0 + 0.004 * p.x + 0.002 * p.y) as f32)
        };
        let n = 64 * 48;
        let seen: Vec<f32> = (0..n).map(|i| ramp(&lensed, i)).collect();
        let ideal = lensed.ideal();
        let expected: Vec<f32> = (0..n).map(|i| ramp(&ideal, i)).collect();
        let resampled = Resample::to_ideal(&lensed).scalar(&seen);
        let mut worst: f32 = 0.0;
        for i in 0..n {
            if resampled[i] != 0.0 {
                worst = worst.max((resampled[i] - expected[i]).abs());
            }
        }
        // Bilinear reading of a ramp that is linear in world, not in pixels: ~1e-4.
        assert!(worst < 1e-3, "{worst}");
        assert!(resampled.iter().filter(|v| **v != 0.0).count() > n * 9 / 10, "most of the image is inside");
        let plain = camera([0.0; 5]);
        let same = Resample::to_ideal(&plain).scalar(&seen);
        assert!((0..n).all(|i| (same[i] - seen[i]).abs() < 1e-6), "the identity, edges included");
    }
}
