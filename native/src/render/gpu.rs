//! The bridge to the GPU renderer (`dipolar-gpu`): the face, its per-texel
//! sum-of-Gaussians weights (from the core's [`SogTable`]) and the rig as f32 data.

use super::Job;
use super::lights::Lights;
use super::rig::Pattern;
use crate::render::cpu::Effects;
use anyhow::Result;
use dipolar_core::Medium;
use dipolar_core::relight::texel_weights_into;
use dipolar_core::sog::SogTable;
use dipolar_gpu as gpu;
use rayon::prelude::*;

/// The rig's lights in the GPU's terms.
pub fn lights(lights: &Lights, effects: Effects) -> gpu::Lights {
    let f = |v: [f64; 3]| v.map(|x| x as f32);
    gpu::Lights {
        projectors: lights
            .projectors
            .iter()
            .map(|p| gpu::Projector {
                pinhole: gpu::Pinhole::from(&p.pinhole),
                intensity: p.intensity as f32,
                reference_distance_mm: p.reference_distance_mm as f32,
                pattern: match &p.pattern {
                    Pattern::Stripes { period_px, width_px, angle_deg, phase_px, colour } => {
                        gpu::Pattern::Stripes {
                            period_px: *period_px as f32,
                            width_px: *width_px as f32,
                            angle_rad: angle_deg.to_radians() as f32,
                            phase_px: *phase_px as f32,
                            colour: f(*colour),
                        }
                    }
                    Pattern::Line { width_px, offset_px, angle_deg, colour } => gpu::Pattern::Line {
                        width_px: *width_px as f32,
                        offset_px: *offset_px as f32,
                        angle_rad: angle_deg.to_radians() as f32,
                        colour: f(*colour),
                    },
                    Pattern::Image { .. } => gpu::Pattern::Image(p.image.clone().unwrap_or_default()),
                },
            })
            .collect(),
        spotlights: lights
            .spots
            .iter()
            .map(|s| gpu::Spotlight {
                position_mm: s.position_mm.as_vec3().to_array(),
                axis: s.axis.as_vec3().to_array(),
                cone_rad: s.cone_rad as f32,
                softness_rad: s.softness_rad as f32,
                colour: f(s.colour),
                intensity: s.intensity as f32,
                reference_distance_mm: s.reference_distance_mm as f32,
            })
            .collect(),
        ambient: f(lights.ambient),
        shadows: effects.shadows,
        subsurface: effects.subsurface,
        colour_matrix: effects.colour_matrix.map(f),
    }
}

/// Per texel and channel: the basis weights then `Rd_total` (`dipolar_gpu::Face::weights`).
pub fn weights(media: &[Option<[Medium; 3]>], table: &SogTable) -> Vec<f32> {
    let n = table.basis().variances_mm2().len();
    let mut out = vec![0f32; media.len() * 3 * (n + 1)];
    out.par_chunks_mut(3 * (n + 1)).zip(media).for_each(|(o, m)| texel_weights_into(m.as_ref(), table, o));
    out
}

/// Renders a job on the GPU.
pub fn render(
    device: &gpu::Gpu,
    job: &Job,
    table: &SogTable,
    settings: &gpu::Settings,
) -> Result<gpu::Output> {
    let Job { face, media, lights: rig_lights, effects, view } = *job;
    let weights = weights(media, table);
    let variances: Vec<f32> = table.basis().variances_mm2().iter().map(|v| *v as f32).collect();
    // Texels without media are not skin: depth 0.
    let depth: Vec<f32> =
        face.depth_mm.iter().zip(media).map(|(d, m)| if m.is_some() { *d } else { 0.0 }).collect();
    let positions: Vec<[f32; 3]> = face.mesh.positions.iter().map(|p| p.as_vec3().to_array()).collect();
    let uvs: Vec<[f32; 2]> = face.mesh.uvs.iter().map(|uv| uv.map(|x| x as f32)).collect();
    let indices: Vec<u32> = face.mesh.triangles.iter().flatten().copied().collect();
    let input = gpu::Face {
        texels: gpu::Pinhole::from(&face.camera),
        depth_mm: &depth,
        normals: &face.normal,
        weights: &weights,
        variances_mm2: &variances,
        positions_mm: &positions,
        uvs: &uvs,
        indices: &indices,
    };
    Ok(device.render(&input, &lights(rig_lights, effects), settings, &gpu::Pinhole::from(view))?)
}
