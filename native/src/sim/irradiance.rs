//! Direct irradiance from the projector on the surface seen by each camera pixel, for
//! every image of the pattern sequence.
//!
//! Units: a white projector pixel gives `E = cos(theta) (d0 / d)^2`, where `theta` is
//! the angle between the surface normal and the direction to the projector, `d` the
//! distance to the projector's pinhole and `d0` the distance to its look-at point; so
//! a surface facing the projector at its look-at point receives `E = 1`.
//!
//! Each camera pixel's footprint is supersampled (`S x S` rays through the pixel,
//! intersected with the surface's tangent plane and projected into the projector), so
//! stripe edges inside a footprint give the lit fraction, not an aliased 0 or 1.
//!
//! What the projector emits (pattern, black level and defocus as declared) comes from
//! [`Emission`]; `shadows` (projector visibility by shadow map) only when declared.
//! [`Counters`] records the work it did, so tests can check that a disabled effect did
//! none.

use crate::scene::LoadedScene;
use crate::scene::head::Mesh;
use crate::scene::raster::Raster;
use crate::sim::emission::Emission;
use dipolar_core::sequence::PatternImage;
use glam::{DVec2, DVec3};
use rayon::prelude::*;
use std::sync::atomic::{AtomicU64, Ordering};

/// Work done per effect (for tests of "a disabled effect costs nothing").
#[derive(Debug, Default)]
pub struct Counters {
    /// Shadow-map lookups.
    pub shadow_tests: AtomicU64,
}

/// The direct irradiance of every pattern at every camera pixel.
#[derive(Debug, Clone)]
pub struct DirectIrradiance {
    pub width: u32,
    pub height: u32,
    pub images: Vec<PatternImage>,
    /// `irradiance[image][pixel]`, row-major pixels; 0 where the camera sees nothing.
    pub irradiance: Vec<Vec<f64>>,
    /// What each camera pixel sees (the raster the irradiance was computed on).
    pub seen: Raster,
}

impl DirectIrradiance {
    /// The irradiance of `image`, if it was computed.
    pub fn of(&self, image: PatternImage) -> Option<&[f64]> {
        self.images.iter().position(|&i| i == image).map(|k| self.irradiance[k].as_slice())
    }
}

/// Per camera pixel: where its footprint lands in the projector, and the light scale.
struct Footprint {
    /// Projector pixel coordinates of the sub-samples (inside the projector image).
    samples: Vec<(u32, u32)>,
    /// Number of sub-samples taken (lit fraction = lit / taken).
    taken: u32,
    /// `cos(theta) (d0/d)^2`, or 0 where the projector cannot light the point.
    scale: f64,
    /// The point lit (its distance sets a depth-dependent projector blur).
    point_mm: DVec3,
}

/// Computes the direct irradiance of `images` for `scene` on `mesh`, with
/// `supersample^2` rays per camera pixel; `emission` is [`Emission::new`] of `images`.
pub fn direct_irradiance(
    scene: &LoadedScene,
    mesh: &Mesh,
    images: &[PatternImage],
    emission: &Emission,
    supersample: u32,
    counters: &Counters,
) -> DirectIrradiance {
    let s = &scene.scene;
    let camera = s.camera.view().pinhole();
    let projector = s.projector.view().pinhole();
    let seen = Raster::render(mesh, &camera);
    let shadow_map = s.effects.shadows.then(|| Raster::render(mesh, &projector));
    let d0 = s.projector.view().distance_and_pixel_mm().0;
    let n = supersample.max(1);
    let footprints: Vec<Option<Footprint>> = (0..camera.width * camera.height)
        .into_par_iter()
        .map(|i| {
            let (x, y) = (i % camera.width, i / camera.width);
            let surface = seen.surface(mesh, x, y)?;
            let (p, normal) = (surface.position_mm, surface.normal);
            let to_projector = projector.position_mm - p;
            let d = to_projector.length();
            let cosine = normal.dot(to_projector / d);
            if cosine <= 0.0 {
                return Some(Footprint { samples: Vec::new(), taken: 1, scale: 0.0, point_mm: p });
            }
            if let Some(map) = &shadow_map {
                counters.shadow_tests.fetch_add(1, Ordering::Relaxed);
                // Slope-scaled tolerance: a projector pixel spans more depth at grazing angles.
                let footprint_mm = projector.view_from_world(p).z / projector.focal_px;
                if !map.sees(&projector, p, 1.0 + 2.0 * footprint_mm / cosine.max(0.05)) {
                    return Some(Footprint { samples: Vec::new(), taken: 1, scale: 0.0, point_mm: p });
                }
            }
            let mut samples = Vec::with_capacity((n * n) as usize);
            for j in 0..n {
                for k in 0..n {
                    let sub = DVec2::new(
                        f64::from(x) + (f64::from(k) + 0.5) / f64::from(n),
                        f64::from(y) + (f64::from(j) + 0.5) / f64::from(n),
                    );
                    // On the tangent plane at p.
                    let Some(q) = camera.ray_on_plane(sub, p, normal) else { continue };
                    if let Some(px) = projector.project(q)
                        && px.x >= 0.0
                        && px.y >= 0.0
                        && px.x < f64::from(projector.width)
                        && px.y < f64::from(projector.height)
                    {
                        samples.push((px.x as u32, px.y as u32));
                    }
                }
            }
            Some(Footprint { samples, taken: n * n, scale: cosine * (d0 / d) * (d0 / d), point_mm: p })
        })
        .collect();
    let irradiance = (0..images.len())
        .into_par_iter()
        .map(|k| {
            footprints
                .iter()
                .map(|f| {
                    let Some(f) = f else { return 0.0 };
                    if f.scale == 0.0 {
                        return 0.0;
                    }
                    let emitted: f64 = f
                        .samples
                        .iter()
                        .map(|&(c, r)| f64::from(emission.value_at(k, c, r, f.point_mm)))
                        .sum();
                    f.scale * emitted / f64::from(f.taken)
                })
                .collect()
        })
        .collect();
    DirectIrradiance { width: camera.width, height: camera.height, images: images.to_vec(), irradiance, seen }
}

#[cfg(test)]
mod tests;
