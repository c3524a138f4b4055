//! A bundle as the GPU renderer's input: texel grid = the maps' pixels, media per texel
//! under a parameter mode (`dipolar_core::relight`, as `dipolar render` chooses them),
//! per-texel sum-of-Gaussians weights from the core's table.

use dipolar_core::relight::{Mode, ModeError, TexelMaps, texel_weights_into};
use dipolar_core::sog::SogTable;
use dipolar_face::Bundle;
use dipolar_gpu as gpu;

/// Owned data behind a [`gpu::Face`].
#[derive(Debug, Clone)]
#[expect(missing_docs, reason = "the fields of `dipolar_gpu::Face`, owned: documented there")]
pub struct GpuFace {
    pub texels: gpu::Pinhole,
    pub depth_mm: Vec<f32>,
    pub normals: Vec<[f32; 3]>,
    pub weights: Vec<f32>,
    pub variances_mm2: Vec<f32>,
    pub positions_mm: Vec<[f32; 3]>,
    pub uvs: Vec<[f32; 2]>,
    pub indices: Vec<u32>,
}

impl GpuFace {
    /// The borrowed view the renderer takes.
    pub fn face(&self) -> gpu::Face<'_> {
        gpu::Face {
            texels: self.texels,
            depth_mm: &self.depth_mm,
            normals: &self.normals,
            weights: &self.weights,
            variances_mm2: &self.variances_mm2,
            positions_mm: &self.positions_mm,
            uvs: &self.uvs,
            indices: &self.indices,
        }
    }
}

/// The renderer's input for `bundle` under `mode`.
pub fn gpu_face(bundle: &Bundle, mode: Mode, table: &SogTable) -> Result<GpuFace, ModeError> {
    let rgb = |name: &str| -> Vec<[f32; 3]> {
        let c = |ch: &str| bundle.channel(name, ch).unwrap_or(&[]);
        let (r, g, b) = (c("R"), c("G"), c("B"));
        (0..r.len().min(g.len()).min(b.len())).map(|i| [r[i], g[i], b[i]]).collect()
    };
    let depth: Vec<f32> = bundle
        .channel("depth", "Y")
        .unwrap_or(&[])
        .iter()
        .map(|d| if d.is_finite() { *d } else { 0.0 })
        .collect();
    let mask = bundle.channel("mask", "Y").unwrap_or(&[]);
    let skin: Vec<bool> = depth.iter().map(|d| *d > 0.0).collect();
    let fitted: Vec<bool> = mask.iter().map(|m| *m == 0.0).collect();
    let (sigma_a, sigma_s_prime) = (rgb("sigma_a"), rgb("sigma_s_prime"));
    let maps = TexelMaps {
        model: bundle.model,
        eta: bundle.eta,
        skin: &skin,
        fitted: &fitted,
        sigma_a: &sigma_a,
        sigma_s_prime: &sigma_s_prime,
    };
    let media = maps.media(mode)?;
    let n = table.basis().variances_mm2().len();
    let mut weights = vec![0f32; media.len() * 3 * (n + 1)];
    for (out, m) in weights.chunks_mut(3 * (n + 1)).zip(&media) {
        texel_weights_into(m.as_ref(), table, out);
    }
    let depth_mm = depth.iter().zip(&media).map(|(d, m)| if m.is_some() { *d } else { 0.0 }).collect();
    Ok(GpuFace {
        texels: gpu::Pinhole::from(&bundle.pinhole()),
        depth_mm,
        normals: rgb("normal"),
        weights,
        variances_mm2: table.basis().variances_mm2().iter().map(|v| *v as f32).collect(),
        positions_mm: bundle.positions_mm.clone(),
        uvs: bundle.uvs.clone(),
        indices: bundle.indices.clone(),
    })
}
