//! Skin given as maps in the mesh's UV space (`[skin] sigma_a_map`, `sigma_s_prime_map`):
//! RGB EXR images of the coefficients in 1/mm, sampled bilinearly at a surface point's
//! UV (glTF convention: `(0, 0)` is the image's top-left corner), edges clamped.
//!
//! The maps are untrusted input: both must be RGB, of one size, and every texel must
//! make a valid medium (finite, >= 0, at most 1e4 / mm, `sigma_a + sigma_s' > 0`); the
//! first bad texel is named in the error.

use crate::imageio::{FloatImage, read_exr};
use anyhow::{Result, bail};
use std::path::Path;

/// Largest coefficient accepted, 1/mm (denser than any tissue by orders of magnitude).
const MAX_COEFFICIENT: f32 = 1e4;

/// The two coefficient maps, channel-interleaved RGB.
#[derive(Debug, Clone, PartialEq)]
pub struct SkinMaps {
    width: u32,
    height: u32,
    sigma_a: Vec<[f32; 3]>,
    sigma_s_prime: Vec<[f32; 3]>,
}

impl SkinMaps {
    /// Loads and validates the maps.
    pub fn load(sigma_a: &Path, sigma_s_prime: &Path) -> Result<Self> {
        let a = rgb(&read_exr(sigma_a)?, sigma_a)?;
        let s = rgb(&read_exr(sigma_s_prime)?, sigma_s_prime)?;
        if (a.0, a.1) != (s.0, s.1) {
            bail!(
                "{} is {} x {} but {} is {} x {}: the two maps must share one UV grid",
                sigma_a.display(),
                a.0,
                a.1,
                sigma_s_prime.display(),
                s.0,
                s.1
            );
        }
        let maps = Self { width: a.0, height: a.1, sigma_a: a.2, sigma_s_prime: s.2 };
        for (i, (pa, ps)) in maps.sigma_a.iter().zip(&maps.sigma_s_prime).enumerate() {
            let (x, y) = (i as u32 % maps.width, i as u32 / maps.width);
            for c in 0..3 {
                for (v, path) in [(pa[c], sigma_a), (ps[c], sigma_s_prime)] {
                    if !(v.is_finite() && (0.0..=MAX_COEFFICIENT).contains(&v)) {
                        bail!(
                            "{}: texel ({x}, {y}) channel {c}: {v} (need a finite value in [0, 1e4] per mm)",
                            path.display()
                        );
                    }
                }
                if pa[c] + ps[c] <= 0.0 {
                    bail!(
                        "texel ({x}, {y}) channel {c}: sigma_a + sigma_s' = 0 (no extinction) in {}",
                        sigma_a.display()
                    );
                }
            }
        }
        Ok(maps)
    }

    /// `(sigma_a, sigma_s_prime)` per channel at `uv`, bilinear (a non-finite `uv` reads
    /// texel (0, 0)).
    pub fn at(&self, uv: [f64; 2]) -> ([f64; 3], [f64; 3]) {
        let coordinate = |t: f64, n: u32| {
            let x = if t.is_finite() { (t * f64::from(n) - 0.5).clamp(0.0, f64::from(n - 1)) } else { 0.0 };
            let i = (x.floor() as u32).min(n - 1);
            (i, (i + 1).min(n - 1), x - f64::from(i))
        };
        let (x0, x1, fx) = coordinate(uv[0], self.width);
        let (y0, y1, fy) = coordinate(uv[1], self.height);
        let sample = |map: &[[f32; 3]]| {
            let at = |x: u32, y: u32| map[(y * self.width + x) as usize];
            let (a, b, c, d) = (at(x0, y0), at(x1, y0), at(x0, y1), at(x1, y1));
            [0, 1, 2].map(|k| {
                let top = f64::from(a[k]) * (1.0 - fx) + f64::from(b[k]) * fx;
                let bottom = f64::from(c[k]) * (1.0 - fx) + f64::from(d[k]) * fx;
                top * (1.0 - fy) + bottom * fy
            })
        };
        (sample(&self.sigma_a), sample(&self.sigma_s_prime))
    }
}

/// `(width, height, RGB texels)` of an image with channels R, G, B.
fn rgb(img: &FloatImage, path: &Path) -> Result<(u32, u32, Vec<[f32; 3]>)> {
    let (Some(r), Some(g), Some(b)) = (img.channel("R"), img.channel("G"), img.channel("B")) else {
        bail!("{}: needs channels R, G and B (one coefficient per colour channel)", path.display());
    };
    if img.width == 0 || img.height == 0 {
        bail!("{}: empty image", path.display());
    }
    Ok((img.width, img.height, (0..r.len()).map(|i| [r[i], g[i], b[i]]).collect()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::imageio::exr_bytes;

    fn write(
        dir: &Path,
        name: &str,
        w: u32,
        h: u32,
        f: impl Fn(u32, u32, usize) -> f32,
    ) -> std::path::PathBuf {
        let channels: Vec<Vec<f32>> =
            (0..3).map(|c| (0..w * h).map(|i| f(i % w, i / w, c)).collect()).collect();
        let bytes =
            exr_bytes(w, h, &[("R", &channels[0]), ("G", &channels[1]), ("B", &channels[2])]).unwrap();
        let path = dir.join(name);
        std::fs::write(&path, bytes).unwrap();
        path
    }

    #[test]
    fn maps_sample_bilinearly_and_bad_texels_are_named() {
        let dir = std::env::temp_dir().join(format!("dipolar-skin-maps-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let a = write(&dir, "a.exr", 4, 2, |x, _, c| 0.01 * (x + 1) as f32 * (c + 1) as f32);
        let s = write(&dir, "s.exr", 4, 2, |_, y, _| 1.0 + y as f32);
        let maps = SkinMaps::load(&a, &s).unwrap();
        // Texel centres: u = (x + 0.5) / 4.
        let (sa, ss) = maps.at([0.375, 0.25]);
        assert!((sa[0] - 0.02).abs() < 1e-7 && (sa[2] - 0.06).abs() < 1e-7 && (ss[1] - 1.0).abs() < 1e-7);
        let (sa, ss) = maps.at([0.5, 0.5]);
        assert!((sa[0] - 0.025).abs() < 1e-7 && (ss[0] - 1.5).abs() < 1e-7, "halfway: {sa:?} {ss:?}");
        let (sa, _) = maps.at([-3.0, f64::NAN]);
        assert!((sa[0] - 0.01).abs() < 1e-7, "clamped");
        let bad = write(&dir, "bad.exr", 4, 2, |x, y, _| if (x, y) == (2, 1) { f32::NAN } else { 0.1 });
        let e = SkinMaps::load(&bad, &s).unwrap_err().to_string();
        assert!(e.contains("bad.exr") && e.contains("(2, 1)"), "{e}");
        let small = write(&dir, "small.exr", 2, 2, |_, _, _| 0.1);
        assert!(SkinMaps::load(&small, &s).unwrap_err().to_string().contains("one UV grid"));
        let zero = write(&dir, "zero.exr", 4, 2, |_, _, _| 0.0);
        assert!(SkinMaps::load(&zero, &zero).unwrap_err().to_string().contains("no extinction"));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
