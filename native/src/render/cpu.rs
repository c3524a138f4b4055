//! The CPU reference renderer (f64): irradiance from the rig at every texel (shadows
//! by ray casting the face mesh, only with `shadows`), then the simulator's subsurface
//! integral ([`crate::sim::subsurface`]) with each exit texel's own media over true
//! 3-D distances (only with `subsurface`; otherwise `Rd_total E`), then the face mesh
//! seen from the view and the colour matrix. Slow and exact: the GPU's yardstick.
//!
//! The texels become light samples exactly as projector pixels do in the simulator:
//! a patch per texel with power `E A` per colour channel, in a 2 x 2 pyramid. Coloured
//! light makes the three channels three "images" of the sum, of which each channel's
//! own is kept (the sum is linear in the power).

use super::Job;
use super::face::{Face, Texel};
use crate::scene::raster::Raster;
use crate::sim::light::{LightSamples, Node, Sheet};
use crate::sim::subsurface::{self, Accuracy, Exit};
use dipolar_core::Medium;
use dipolar_core::bvh::Bvh;
use dipolar_core::camera::Pinhole;
use glam::{DVec2, DVec3};
use rayon::prelude::*;
use std::sync::atomic::{AtomicU64, Ordering};

/// Offset of a shadow ray's start along the normal, and the segment ends ignored, mm
/// (the mesh is a coarser grid than the texels, within about this of their surface).
const SHADOW_OFFSET_MM: f64 = 1.0;

/// What the effects cost: the tests check that undeclared effects cost nothing.
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq)]
pub struct Work {
    pub shadow_rays: u64,
    pub subsurface_nodes: u64,
    pub subsurface_patches: u64,
    pub local_texels: u64,
}

/// What one render computed.
#[derive(Debug, Clone)]
pub struct Output {
    /// Irradiance per texel (RGB).
    pub irradiance: Vec<[f32; 3]>,
    /// Exitance per texel (RGB), in irradiance units, before the colour matrix.
    pub exitance: Vec<[f32; 3]>,
    /// Which texels hold skin.
    pub valid: Vec<bool>,
    /// The view: RGB after the colour matrix, and coverage.
    pub image: Vec<[f32; 4]>,
    pub work: Work,
}

/// Effects and output settings of a render (from the rig).
#[derive(Debug, Clone, Copy)]
pub struct Effects {
    pub shadows: bool,
    pub subsurface: bool,
    pub colour_matrix: [[f64; 3]; 3],
}

/// Renders a job: `face` with `media` per texel under `lights` from `view`.
pub fn render(job: &Job, accuracy: Accuracy, progress: &(dyn Fn(u64) + Sync)) -> Output {
    let Job { face, media, lights, effects, view } = *job;
    let (w, h) = face.size();
    let texels: Vec<Option<Texel>> =
        (0..(w * h) as usize).into_par_iter().map(|i| media[i].and_then(|_| face.texel(i))).collect();
    let valid: Vec<bool> = texels.iter().map(Option::is_some).collect();
    let bvh = effects.shadows.then(|| Bvh::new(&face.mesh.positions, &face.mesh.triangles));
    let positions = lights.positions();
    let rays = AtomicU64::new(0);
    let irradiance: Vec<[f64; 3]> = texels
        .par_iter()
        .map(|t| {
            let Some(t) = t else { return [0.0; 3] };
            let mut visible = |light: usize| match &bvh {
                None => true,
                Some(bvh) => {
                    rays.fetch_add(1, Ordering::Relaxed);
                    let from = t.position_mm + t.normal * SHADOW_OFFSET_MM;
                    !bvh.occluded(from, positions[light], SHADOW_OFFSET_MM)
                }
            };
            lights.irradiance(t.position_mm, t.normal, &mut visible)
        })
        .collect();
    let mut work = Work { shadow_rays: rays.into_inner(), ..Work::default() };
    let exitance: Vec<[f64; 3]> = if effects.subsurface {
        let (e, nodes, patches) = diffuse(face, &texels, media, &irradiance, accuracy, progress);
        work.subsurface_nodes = nodes;
        work.subsurface_patches = patches;
        e
    } else {
        work.local_texels = valid.iter().filter(|v| **v).count() as u64;
        irradiance
            .iter()
            .zip(media)
            .map(|(e, m)| match m {
                Some(m) => [0, 1, 2].map(|c| m[c].rd() * e[c]),
                None => [0.0; 3],
            })
            .collect()
    };
    let to_f32 = |v: &[[f64; 3]]| v.iter().map(|p| p.map(|x| x as f32)).collect::<Vec<_>>();
    let exitance = to_f32(&exitance);
    let image = view_image(face, &exitance, &valid, effects.colour_matrix, view);
    Output { irradiance: to_f32(&irradiance), exitance, valid, image, work }
}

/// The subsurface integral with the texels as light samples and exit points.
fn diffuse(
    face: &Face,
    texels: &[Option<Texel>],
    media: &[Option<[Medium; 3]>],
    irradiance: &[[f64; 3]],
    accuracy: Accuracy,
    progress: &(dyn Fn(u64) + Sync),
) -> (Vec<[f64; 3]>, u64, u64) {
    let (w, h) = face.size();
    let uv = |i: usize| {
        [((i as u32 % w) as f64 + 0.5) / f64::from(w), ((i as u32 / w) as f64 + 0.5) / f64::from(h)]
    };
    let leaves: Vec<Option<(Node, Vec<f32>)>> = texels
        .iter()
        .enumerate()
        .map(|(i, t)| {
            let t = t.as_ref()?;
            let e = irradiance[i];
            let area = t.tangent_u_mm.cross(t.tangent_v_mm).length();
            let power = area * (e[0] + e[1] + e[2]) / 3.0;
            if !(power > 0.0 && power.is_finite()) {
                return None;
            }
            let (x, y) = (i as u32 % w, i as u32 / w);
            let (tu, tv) = (t.tangent_u_mm, t.tangent_v_mm);
            let node = Node {
                centre_mm: t.position_mm,
                uv_px: DVec2::new(f64::from(x) + 0.5, f64::from(y) + 0.5),
                tangent_u_mm: tu,
                tangent_v_mm: tv,
                normal: t.normal,
                uv: uv(i),
                extent_mm: 0.5 * (tu + tv).length().max((tu - tv).length()),
                area_mm2: area,
                power,
                cov_uv_px2: [1.0 / 12.0, 0.0, 1.0 / 12.0],
                cell: (x, y),
            };
            Some((node, e.iter().map(|c| (c * area) as f32).collect()))
        })
        .collect();
    let samples = LightSamples {
        images: 3,
        sheets: Sheet::from_leaves(w, h, leaves, 3).into_iter().collect(),
        peeled_layers: 0,
    };
    let exits: Vec<Option<Exit>> = texels
        .iter()
        .enumerate()
        .map(|(i, t)| {
            let (t, m) = (t.as_ref()?, media[i]?);
            Some(Exit { position_mm: t.position_mm, normal: t.normal, uv: uv(i), media: m })
        })
        .collect();
    let counters = subsurface::Counters::default();
    let out = subsurface::exitance(&samples, &exits, w, h, accuracy, &counters, progress);
    let exitance = (0..(w * h) as usize).map(|i| [0, 1, 2].map(|c| f64::from(out.get(i, c, c)))).collect();
    (exitance, counters.nodes.into_inner(), counters.patches.into_inner())
}

/// The face mesh seen from `view`, each pixel the texture-space exitance at its texture
/// coordinates (bilinear over texels holding skin), times the colour matrix; as
/// `gpu/shaders/view.wgsl`.
pub fn view_image(
    face: &Face,
    exitance: &[[f32; 3]],
    valid: &[bool],
    colour_matrix: [[f64; 3]; 3],
    view: &Pinhole,
) -> Vec<[f32; 4]> {
    let (w, h) = face.size();
    let raster = Raster::render(&face.mesh, view);
    (0..view.width * view.height)
        .into_par_iter()
        .map(|i| {
            let Some(s) = raster.surface(&face.mesh, i % view.width, i / view.width) else { return [0.0; 4] };
            let at = DVec2::new(s.uv[0] * f64::from(w) - 0.5, s.uv[1] * f64::from(h) - 0.5);
            let base = at.floor();
            let f = at - base;
            let (mut acc, mut norm) = (DVec3::ZERO, 0.0);
            for (dx, dy, k) in [
                (0, 0, (1.0 - f.x) * (1.0 - f.y)),
                (1, 0, f.x * (1.0 - f.y)),
                (0, 1, (1.0 - f.x) * f.y),
                (1, 1, f.x * f.y),
            ] {
                let (x, y) = (base.x as i64 + dx, base.y as i64 + dy);
                if x < 0 || y < 0 || x >= i64::from(w) || y >= i64::from(h) {
                    continue;
                }
                let t = (y * i64::from(w) + x) as usize;
                if valid[t] {
                    acc += k * DVec3::from(exitance[t].map(f64::from));
                    norm += k;
                }
            }
            let rgb = if norm > 1e-6 { acc / norm } else { DVec3::ZERO };
            let out = colour_matrix.map(|row| DVec3::from(row).dot(rgb) as f32);
            [out[0], out[1], out[2], 1.0]
        })
        .collect()
}
