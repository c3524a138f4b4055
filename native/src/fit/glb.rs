//! `face.glb` of a fitted face: its mesh and base colour from the fit, written by the
//! face format's own writer (`dipolar_face::bundle::write`, `docs/face-format.md`).
//!
//! - The mesh: a grid over the camera's decoded pixels (every `step`-th pixel, so about
//!   100 k vertices at most), positions in metres (glTF's unit) in the capture's world
//!   frame, the fit's normals, texture coordinates into the camera-space maps, no
//!   triangle across a depth discontinuity.
//! - A base-colour texture: the fitted total diffuse reflectance `rd` in sRGB (the
//!   median where no fit), so an ordinary glTF viewer shows a plausible face.

use super::Face;
use super::pixels::Reason;
use anyhow::{Context, Result};
use dipolar_face::bundle::write::{EmbeddedMap, Mesh, Parts};
use image::{ImageEncoder, codecs::png::PngEncoder};
use serde_json::Value;

/// Most grid vertices wanted.
const MAX_VERTICES: usize = 100_000;

/// The GLB bytes of `face`; `embedded` holds each map in the format's order.
pub fn face_glb(face: &Face, embedded: &[super::write::Embedded], medians: &Value) -> Result<Vec<u8>> {
    let mesh = grid_mesh(face);
    let png = base_colour_png(face)?;
    let maps: Vec<EmbeddedMap> = embedded
        .iter()
        .map(|e| EmbeddedMap {
            name: e.name,
            file: &e.file,
            sha256: &e.sha256,
            bytes: &e.compact,
            storage: e.storage,
        })
        .collect();
    let generator = format!("dipolar {}", env!("CARGO_PKG_VERSION"));
    let parts = Parts {
        camera: &face.manifest.camera.pinhole,
        eta: face.eta,
        model: &face.model,
        mesh: &mesh,
        base_colour_png: &png,
        maps: &maps,
        medians,
        generator: &generator,
    };
    dipolar_face::bundle::write::write(&parts).context("encoding face.glb's glTF JSON")
}

/// The grid mesh over the decoded pixels.
fn grid_mesh(face: &Face) -> Mesh {
    let (w, h) = (face.width as usize, face.height as usize);
    let decoded = face.geometry.iter().filter(|g| g.is_some()).count().max(1);
    let step = ((decoded as f64 / MAX_VERTICES as f64).sqrt().ceil() as usize).max(1);
    let (gw, gh) = (w.div_ceil(step), h.div_ceil(step));
    let mut index = vec![u32::MAX; gw * gh];
    let mut mesh = Mesh::default();
    for gy in 0..gh {
        for gx in 0..gw {
            let (x, y) = (gx * step, gy * step);
            let Some(g) = &face.geometry[y * w + x] else { continue };
            index[gy * gw + gx] = mesh.positions_m.len() as u32;
            mesh.positions_m.push((g.position_mm / 1000.0).as_vec3().to_array());
            mesh.normals.push(g.normal.as_vec3().normalize_or_zero().to_array());
            mesh.uvs.push([(x as f32 + 0.5) / w as f32, (y as f32 + 0.5) / h as f32]);
        }
    }
    let depth = |gx: usize, gy: usize| face.geometry[gy * step * w + gx * step].as_ref().map(|g| g.depth_mm);
    for gy in 0..gh.saturating_sub(1) {
        for gx in 0..gw.saturating_sub(1) {
            let quad = [(gx, gy), (gx + 1, gy), (gx, gy + 1), (gx + 1, gy + 1)];
            let ids = quad.map(|(a, b)| index[b * gw + a]);
            if ids.contains(&u32::MAX) {
                continue;
            }
            let ds = quad.map(|(a, b)| depth(a, b).unwrap_or(f64::NAN));
            let (lo, hi) =
                (ds.iter().copied().fold(f64::INFINITY, f64::min), ds.iter().copied().fold(0.0, f64::max));
            // Six pixel footprints per grid step in depth: another surface.
            if (hi - lo).is_nan() || hi - lo >= 6.0 * step as f64 * hi / 1000.0 + 1.0 {
                continue;
            }
            for tri in [[ids[0], ids[2], ids[1]], [ids[1], ids[2], ids[3]]] {
                mesh.indices.extend(oriented(tri, &mesh.positions_m, &mesh.normals));
            }
        }
    }
    mesh
}

/// The triangle wound counter-clockwise about its vertices' mean normal.
fn oriented(tri: [u32; 3], positions: &[[f32; 3]], normals: &[[f32; 3]]) -> [u32; 3] {
    let p = tri.map(|i| glam::Vec3::from(positions[i as usize]));
    let n: glam::Vec3 = tri.iter().map(|&i| glam::Vec3::from(normals[i as usize])).sum();
    if (p[1] - p[0]).cross(p[2] - p[0]).dot(n) < 0.0 { [tri[0], tri[2], tri[1]] } else { tri }
}

/// The fitted `rd` in sRGB, 8-bit RGB PNG at the camera's resolution.
fn base_colour_png(face: &Face) -> Result<Vec<u8>> {
    let fitted: Vec<usize> = (0..face.mask.len()).filter(|&i| face.mask[i] == Reason::Fitted).collect();
    let median = [0, 1, 2].map(|c| {
        let mut v: Vec<f32> = fitted.iter().map(|&i| face.fits[i].rd[c]).collect();
        v.sort_by(f32::total_cmp);
        v.get(v.len() / 2).copied().unwrap_or(0.4)
    });
    let srgb = |l: f32| {
        let l = l.clamp(0.0, 1.0);
        let v = if l <= 0.003_130_8 { 12.92 * l } else { 1.055 * l.powf(1.0 / 2.4) - 0.055 };
        (v * 255.0).round() as u8
    };
    let pixels: Vec<u8> = (0..face.mask.len())
        .flat_map(|i| {
            let rd = if face.mask[i] == Reason::Fitted { face.fits[i].rd } else { median };
            rd.map(srgb)
        })
        .collect();
    let mut png = Vec::new();
    PngEncoder::new(&mut png).write_image(
        &pixels,
        face.width,
        face.height,
        image::ExtendedColorType::Rgb8,
    )?;
    Ok(png)
}
