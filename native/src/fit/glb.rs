//! `face.glb`: the face as a binary glTF 2.0 file any viewer opens, and the bundle the
//! Dipolar viewer loads and users share (`docs/face-format.md`).
//!
//! - The mesh: a grid over the camera's decoded pixels (every `step`-th pixel, so about
//!   100 k vertices at most), positions in metres (glTF's unit) in the capture's world
//!   frame, the fit's normals, texture coordinates into the camera-space maps, no
//!   triangle across a depth discontinuity.
//! - A base-colour texture: the fitted total diffuse reflectance `rd` in sRGB (the
//!   median where no fit), so an ordinary glTF viewer shows a plausible face.
//! - The vendor extension `DIPOLAR_subsurface` on the material (in `extensionsUsed`
//!   only, so other viewers ignore it): version, units, the capture camera, every
//!   camera-space map embedded (EXR bytes in a buffer view, so the one file is the whole
//!   bundle a link shares) with its file name and checksum, mask codes and medians.

use super::Face;
use super::pixels::Reason;
use anyhow::{Context, Result};
use image::{ImageEncoder, codecs::png::PngEncoder};
use serde_json::{Value, json};

/// The extension's name.
pub const EXTENSION: &str = "DIPOLAR_subsurface";
/// Most grid vertices wanted.
const MAX_VERTICES: usize = 100_000;

/// The extension's version this build writes.
pub const EXTENSION_VERSION: u32 = 3;

/// The GLB bytes of `face`; `maps` is the face directory's map list (name -> {file,
/// sha256}) and `embedded` each map's EXR bytes, in the same order.
pub fn face_glb(
    face: &Face,
    maps: &serde_json::Map<String, Value>,
    embedded: &[(String, Vec<u8>)],
    medians: Value,
) -> Result<Vec<u8>> {
    let (w, h) = (face.width as usize, face.height as usize);
    let decoded = face.geometry.iter().filter(|g| g.is_some()).count().max(1);
    let step = ((decoded as f64 / MAX_VERTICES as f64).sqrt().ceil() as usize).max(1);
    let (gw, gh) = (w.div_ceil(step), h.div_ceil(step));
    let mut index = vec![u32::MAX; gw * gh];
    let (mut positions, mut normals, mut uvs) = (Vec::new(), Vec::new(), Vec::new());
    for gy in 0..gh {
        for gx in 0..gw {
            let (x, y) = (gx * step, gy * step);
            let Some(g) = &face.geometry[y * w + x] else { continue };
            index[gy * gw + gx] = (positions.len()) as u32;
            positions.push((g.position_mm / 1000.0).as_vec3().to_array());
            normals.push(g.normal.as_vec3().normalize_or_zero().to_array());
            uvs.push([(x as f32 + 0.5) / w as f32, (y as f32 + 0.5) / h as f32]);
        }
    }
    let depth = |gx: usize, gy: usize| face.geometry[gy * step * w + gx * step].as_ref().map(|g| g.depth_mm);
    let mut indices: Vec<u32> = Vec::new();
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
                indices.extend(oriented(tri, &positions, &normals));
            }
        }
    }
    let png = base_colour_png(face)?;
    let mut bin = Vec::new();
    let mut views = Vec::new();
    let mut push = |bytes: &[u8], target: Option<u32>| {
        while bin.len() % 4 != 0 {
            bin.push(0);
        }
        let mut view = json!({ "buffer": 0, "byteOffset": bin.len(), "byteLength": bytes.len() });
        if let Some(t) = target {
            view["target"] = json!(t);
        }
        bin.extend_from_slice(bytes);
        views.push(view);
        views.len() - 1
    };
    let floats = |v: &[[f32; 3]]| v.iter().flatten().flat_map(|f| f.to_le_bytes()).collect::<Vec<u8>>();
    let pos_view = push(&floats(&positions), Some(34962));
    let normal_view = push(&floats(&normals), Some(34962));
    let uv_bytes: Vec<u8> = uvs.iter().flatten().flat_map(|f| f.to_le_bytes()).collect();
    let uv_view = push(&uv_bytes, Some(34962));
    let index_bytes: Vec<u8> = indices.iter().flat_map(|i| i.to_le_bytes()).collect();
    let index_view = push(&index_bytes, Some(34963));
    let png_view = push(&png, None);
    let mut maps = maps.clone();
    for (name, bytes) in embedded {
        let view = push(bytes, None);
        if let Some(entry) = maps.get_mut(name) {
            entry["bufferView"] = json!(view);
        }
    }
    while bin.len() % 4 != 0 {
        bin.push(0);
    }
    let (lo, hi) = positions.iter().fold(([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]), |(lo, hi), p| {
        (
            [lo[0].min(p[0]), lo[1].min(p[1]), lo[2].min(p[2])],
            [hi[0].max(p[0]), hi[1].max(p[1]), hi[2].max(p[2])],
        )
    });
    let mask_codes: Vec<Value> =
        Reason::ALL.iter().map(|(r, n)| json!({ "code": *r as u8, "reason": n })).collect();
    let gltf = json!({
        "asset": { "version": "2.0", "generator": format!("dipolar {}", env!("CARGO_PKG_VERSION")) },
        "extensionsUsed": [EXTENSION],
        "scene": 0,
        "scenes": [{ "nodes": [0] }],
        "nodes": [{ "mesh": 0, "name": "face" }],
        "meshes": [{ "name": "face", "primitives": [{
            "attributes": { "POSITION": 0, "NORMAL": 1, "TEXCOORD_0": 2 },
            "indices": 3, "material": 0, "mode": 4
        }]}],
        "materials": [{
            "name": "skin",
            "pbrMetallicRoughness": { "baseColorTexture": { "index": 0 }, "metallicFactor": 0.0, "roughnessFactor": 0.6 },
            "extensions": { EXTENSION: {
                "version": EXTENSION_VERSION,
                "space": "camera pixels of the capture; TEXCOORD_0 addresses the maps",
                "resolution": [face.width, face.height],
                "camera": face.manifest.camera.pinhole,
                "units": { "sigma_a": "1/mm", "sigma_s_prime": "1/mm", "ld": "mm", "depth": "mm", "positions": "m" },
                "eta": face.eta,
                "model": face.model.name(),
                "maps": maps,
                "mask_codes": mask_codes,
                "medians": medians,
            }}
        }],
        "textures": [{ "source": 0, "sampler": 0 }],
        "samplers": [{ "magFilter": 9729, "minFilter": 9729, "wrapS": 33071, "wrapT": 33071 }],
        "images": [{ "bufferView": png_view, "mimeType": "image/png" }],
        "buffers": [{ "byteLength": bin.len() }],
        "bufferViews": views,
        "accessors": [
            { "bufferView": pos_view, "componentType": 5126, "count": positions.len(), "type": "VEC3", "min": lo, "max": hi },
            { "bufferView": normal_view, "componentType": 5126, "count": normals.len(), "type": "VEC3" },
            { "bufferView": uv_view, "componentType": 5126, "count": uvs.len(), "type": "VEC2" },
            { "bufferView": index_view, "componentType": 5125, "count": indices.len(), "type": "SCALAR" },
        ],
    });
    let mut json_bytes = serde_json::to_vec(&gltf).context("encoding glTF JSON")?;
    while json_bytes.len() % 4 != 0 {
        json_bytes.push(b' ');
    }
    let total = 12 + 8 + json_bytes.len() + 8 + bin.len();
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&(total as u32).to_le_bytes());
    out.extend_from_slice(&(json_bytes.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&json_bytes);
    out.extend_from_slice(&(bin.len() as u32).to_le_bytes());
    out.extend_from_slice(b"BIN\0");
    out.extend_from_slice(&bin);
    Ok(out)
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
