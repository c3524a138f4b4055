//! Light entering the skin, sampled where the projector puts it: one sample per
//! projector pixel on each surface layer the projector reaches, aggregated into a
//! pyramid (2 x 2 cells per level) for the subsurface and indirect integrals.
//!
//! A sample is the patch one projector pixel lights on the surface's tangent plane:
//! its centre, the tangents `J_u`, `J_v` (mm per projector pixel), its area
//! `|J_u x J_v|`, and its power for a white pixel, `E A` with `E = cos(theta)
//! (d0/d)^2` (the units of `irradiance`). Image `k` puts `P_k = E A e_k` into it, `e_k`
//! the pixel's emission ([`Emission`]). Stripe edges are thus exact at projector-pixel
//! resolution, as in the lookup table's model (docs/method.md section 6.3).
//!
//! A node of the pyramid keeps, per image, the power `P_k` of its samples and its first
//! moments `m_k = sum P_k,j (uv_j - uv)` (projector pixels about the node's power
//! centroid), so a sum over its samples of any smooth kernel is exact to first order
//! in the node's size whatever the pattern inside it (the moments see a stripe edge);
//! and the covariance of its white-image power, for a second-order term that is exact
//! for the fully lit image and approximate for patterns.
//!
//! Visibility: the first layer holds only surfaces the projector sees first, which is
//! what `shadows` means. Without `shadows`, hidden layers are peeled and lit too, as if
//! occluders were transparent to the projector.

use crate::scene::head::Mesh;
use crate::scene::raster::Raster;
use crate::sim::emission::Emission;
use dipolar_core::camera::Pinhole;
use glam::{DVec2, DVec3};
use rayon::prelude::*;

/// Marks an empty cell.
const EMPTY: u32 = u32::MAX;
/// Most surface layers peeled without `shadows`.
const MAX_LAYERS: usize = 8;
/// Smallest `cos(theta)` that still takes light (beyond it patches stretch without bound).
const MIN_COSINE: f64 = 0.02;

/// A projector-space patch of lit surface (one pixel, or a cell of the pyramid).
#[derive(Debug, Clone, Copy)]
pub struct Node {
    /// Power centroid, mm.
    pub centre_mm: DVec3,
    /// Power centroid in projector pixels.
    pub uv_px: DVec2,
    /// Surface displacement per projector pixel along u and v (power-weighted mean), mm.
    pub tangent_u_mm: DVec3,
    pub tangent_v_mm: DVec3,
    /// Area-weighted mean normal (unit).
    pub normal: DVec3,
    /// Power-weighted mean texture coordinates (approximate across UV seams).
    pub uv: [f64; 2],
    /// Radius about `centre_mm` that holds every sample's patch, mm.
    pub extent_mm: f64,
    /// Surface area, mm^2.
    pub area_mm2: f64,
    /// Power under a white image (`E A`), in irradiance units x mm^2.
    pub power: f64,
    /// Covariance `(uu, uv, vv)` of that power about `uv_px`, projector pixels^2 (a
    /// pixel, uniform over its square: 1/12, 0, 1/12).
    pub cov_uv_px2: [f64; 3],
    /// Cell coordinates in its level.
    pub cell: (u32, u32),
}

/// One cell of a level being built: a node, its per-image powers and moments.
type Built = Option<(Node, Vec<f32>, Vec<f32>)>;

/// One level of a sheet's pyramid.
#[derive(Debug, Clone)]
pub struct Level {
    pub width: u32,
    pub height: u32,
    /// Node index per cell, or [`EMPTY`].
    cells: Vec<u32>,
    pub nodes: Vec<Node>,
    /// `power[node * K + k]`: power of image `k`.
    pub power: Vec<f32>,
    /// `moments[(node * 2 + axis) * K + k]`: first moment of image `k` along u (axis 0)
    /// and v (axis 1), projector pixels x power. Empty at level 0 (a pixel is its own centroid).
    pub moments: Vec<f32>,
}

impl Level {
    /// A `width x height` level from its cells in row-major order, each empty or a node
    /// with its per-image powers and moments (moments empty at level 0).
    fn assemble(width: u32, height: u32, cells: impl IntoIterator<Item = Built>) -> Self {
        let mut level = Self {
            width,
            height,
            cells: vec![EMPTY; (width * height) as usize],
            nodes: Vec::new(),
            power: Vec::new(),
            moments: Vec::new(),
        };
        for (i, cell) in cells.into_iter().enumerate() {
            if let Some((node, powers, moments)) = cell {
                level.cells[i] = level.nodes.len() as u32;
                level.nodes.push(node);
                level.power.extend(powers);
                level.moments.extend(moments);
            }
        }
        level
    }

    /// The node at cell (`x`, `y`), if any.
    pub fn node_at(&self, x: u32, y: u32) -> Option<u32> {
        if x >= self.width || y >= self.height {
            return None;
        }
        let n = self.cells[(y * self.width + x) as usize];
        (n != EMPTY).then_some(n)
    }
}

/// The samples of one surface layer, finest level first.
#[derive(Debug, Clone)]
pub struct Sheet {
    pub levels: Vec<Level>,
}

/// Every sample of light entering the surface, for `images` images.
#[derive(Debug, Clone)]
pub struct LightSamples {
    pub images: usize,
    pub sheets: Vec<Sheet>,
    /// Layers peeled beyond the first (0 with `shadows`).
    pub peeled_layers: usize,
}

impl LightSamples {
    /// Samples the light `emission` puts on `mesh` from `projector`, `d0_mm` being the
    /// distance at which a facing surface receives `E = 1`; `shadows` keeps only the
    /// surfaces the projector sees first.
    pub fn new(mesh: &Mesh, projector: &Pinhole, d0_mm: f64, emission: &Emission, shadows: bool) -> Self {
        let mut sheets = Vec::new();
        let mut raster = Raster::render(mesh, projector);
        loop {
            if let Some(sheet) = Sheet::new(mesh, projector, &raster, d0_mm, emission) {
                sheets.push(sheet);
            }
            if shadows || sheets.len() >= MAX_LAYERS || raster.triangle.iter().all(|&t| t == u32::MAX) {
                break;
            }
            raster = Raster::render_beyond(mesh, projector, Some(&raster));
            if raster.triangle.iter().all(|&t| t == u32::MAX) {
                break;
            }
        }
        let peeled_layers = if shadows { 0 } else { sheets.len().saturating_sub(1) };
        Self { images: emission.len(), sheets, peeled_layers }
    }

    /// Total power of image `k` over all samples (a check of energy bookkeeping).
    #[cfg(test)]
    pub fn total_power(&self, k: usize) -> f64 {
        let n = self.images;
        self.sheets
            .iter()
            .map(|s| s.levels[0].power.iter().skip(k).step_by(n).map(|&p| f64::from(p)).sum::<f64>())
            .sum()
    }
}

impl Sheet {
    fn new(
        mesh: &Mesh,
        projector: &Pinhole,
        raster: &Raster,
        d0_mm: f64,
        emission: &Emission,
    ) -> Option<Self> {
        let k_images = emission.len();
        let (w, h) = (projector.width, projector.height);
        let leaves: Vec<Option<(Node, Vec<f32>)>> = (0..w * h)
            .into_par_iter()
            .map(|i| {
                let (u, v) = (i % w, i / w);
                let s = raster.surface(mesh, u, v)?;
                let (p, n) = (s.position_mm, s.normal);
                let to_projector = projector.position_mm - p;
                let d = to_projector.length();
                let cosine = n.dot(to_projector / d);
                if cosine < MIN_COSINE {
                    return None;
                }
                // The pixel's corners' rays on the tangent plane at p.
                let on_plane = |px: DVec2| projector.ray_on_plane(px, p, n);
                let (uf, vf) = (f64::from(u), f64::from(v));
                let tangent_u =
                    on_plane(DVec2::new(uf + 1.0, vf + 0.5))? - on_plane(DVec2::new(uf, vf + 0.5))?;
                let tangent_v =
                    on_plane(DVec2::new(uf + 0.5, vf + 1.0))? - on_plane(DVec2::new(uf + 0.5, vf))?;
                let area = tangent_u.cross(tangent_v).length();
                let power = cosine * (d0_mm / d).powi(2) * area;
                if !(power.is_finite() && power > 0.0) {
                    return None;
                }
                let extent = 0.5 * (tangent_u + tangent_v).length().max((tangent_u - tangent_v).length());
                let node = Node {
                    centre_mm: p,
                    uv_px: DVec2::new(uf + 0.5, vf + 0.5),
                    tangent_u_mm: tangent_u,
                    tangent_v_mm: tangent_v,
                    normal: n,
                    uv: s.uv,
                    extent_mm: extent,
                    area_mm2: area,
                    power,
                    cov_uv_px2: [1.0 / 12.0, 0.0, 1.0 / 12.0],
                    cell: (u, v),
                };
                let powers = (0..k_images)
                    .map(|k| (power * f64::from(emission.value_at(k, u, v, p))) as f32)
                    .collect();
                Some((node, powers))
            })
            .collect();
        Self::from_leaves(w, h, leaves, k_images)
    }

    /// A sheet over a `width x height` grid of patches in row-major order, each empty or a
    /// patch (`uv_px` and `cov_uv_px2` in grid pixels, `cell` its grid coordinates) with
    /// its power per image; the pyramid is built above it. `None` when every cell is empty.
    /// The simulator's grid is the projector's pixels; the renderer's, the face's texels.
    pub fn from_leaves(
        width: u32,
        height: u32,
        leaves: Vec<Option<(Node, Vec<f32>)>>,
        k_images: usize,
    ) -> Option<Self> {
        let level =
            Level::assemble(width, height, leaves.into_iter().map(|l| l.map(|(n, p)| (n, p, Vec::new()))));
        if level.nodes.is_empty() {
            return None;
        }
        let mut levels = vec![level];
        while levels.last().is_some_and(|l| l.width.max(l.height) > 4) {
            let next = coarsen(levels.last().expect("non-empty"), k_images);
            levels.push(next);
        }
        Some(Self { levels })
    }
}

/// The next level up: each node aggregates the (up to) 2 x 2 nodes below it.
fn coarsen(fine: &Level, k_images: usize) -> Level {
    let (w, h) = (fine.width.div_ceil(2), fine.height.div_ceil(2));
    let fine_moments = !fine.moments.is_empty();
    let built: Vec<Built> = (0..w * h)
        .into_par_iter()
        .map(|i| {
            let (x, y) = (i % w, i / w);
            let children: Vec<u32> = [(0, 0), (1, 0), (0, 1), (1, 1)]
                .iter()
                .filter_map(|&(dx, dy)| fine.node_at(2 * x + dx, 2 * y + dy))
                .collect();
            if children.is_empty() {
                return None;
            }
            let nodes: Vec<&Node> = children.iter().map(|&c| &fine.nodes[c as usize]).collect();
            let power: f64 = nodes.iter().map(|n| n.power).sum();
            let area: f64 = nodes.iter().map(|n| n.area_mm2).sum();
            let weighted =
                |f: &dyn Fn(&Node) -> DVec3| nodes.iter().map(|n| f(n) * n.power).sum::<DVec3>() / power;
            let centre = weighted(&|n| n.centre_mm);
            let uv = nodes.iter().map(|n| n.uv_px * n.power).sum::<DVec2>() / power;
            let normal =
                nodes.iter().map(|n| n.normal * n.area_mm2).sum::<DVec3>().normalize_or(nodes[0].normal);
            let extent =
                nodes.iter().map(|n| (n.centre_mm - centre).length() + n.extent_mm).fold(0.0, f64::max);
            let mut cov = [0.0; 3];
            for n in &nodes {
                let o = n.uv_px - uv;
                cov[0] += n.power * (n.cov_uv_px2[0] + o.x * o.x);
                cov[1] += n.power * (n.cov_uv_px2[1] + o.x * o.y);
                cov[2] += n.power * (n.cov_uv_px2[2] + o.y * o.y);
            }
            let node = Node {
                centre_mm: centre,
                uv_px: uv,
                tangent_u_mm: weighted(&|n| n.tangent_u_mm),
                tangent_v_mm: weighted(&|n| n.tangent_v_mm),
                normal,
                uv: [0, 1].map(|c| nodes.iter().map(|n| n.uv[c] * n.power).sum::<f64>() / power),
                extent_mm: extent,
                area_mm2: area,
                power,
                cov_uv_px2: cov.map(|c| c / power),
                cell: (x, y),
            };
            let mut powers = vec![0f32; k_images];
            let mut moments = vec![0f32; 2 * k_images];
            for (&c, n) in children.iter().zip(&nodes) {
                let c = c as usize;
                let offset = n.uv_px - uv;
                for k in 0..k_images {
                    let p = fine.power[c * k_images + k];
                    powers[k] += p;
                    moments[k] += p * offset.x as f32;
                    moments[k_images + k] += p * offset.y as f32;
                    if fine_moments {
                        moments[k] += fine.moments[2 * c * k_images + k];
                        moments[k_images + k] += fine.moments[(2 * c + 1) * k_images + k];
                    }
                }
            }
            Some((node, powers, moments))
        })
        .collect();
    Level::assemble(w, h, built)
}

#[cfg(test)]
mod tests;
