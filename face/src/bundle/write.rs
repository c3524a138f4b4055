//! `face.glb` from its parts: a binary glTF 2.0 file any viewer opens, and the bundle the
//! Dipolar viewer loads ([`super::parse`] reads it back).
//!
//! - The mesh as given (positions in metres, glTF's unit), normals, texture coordinates
//!   into the camera-space maps.
//! - A base-colour texture (the caller's PNG: the fitted `rd` in sRGB), so an ordinary
//!   glTF viewer shows a plausible face.
//! - The node's rotation and translation stand the face upright for other viewers: the
//!   capture camera's right, up and backward become glTF's +X, +Y, +Z, the mesh's centre
//!   the origin. (A calibrated rig's world is the camera's own, y down; a simulated
//!   scene's is y up: both look as the camera saw them.) Dipolar's readers take the
//!   positions as stored, in the world frame, and ignore the node.
//! - The vendor extension [`crate::EXTENSION`] on the material, listed in
//!   `extensionsUsed` only (so other viewers ignore it): version, units, the capture
//!   camera, every map embedded (EXR bytes in a buffer view, so the one file is the whole
//!   bundle a link shares) with its file name and checksum, mask codes and medians.

use crate::camera::PinholeRecord;
use crate::mask::Reason;
use crate::{EXTENSION, VERSION};
use serde_json::{Value, json};

/// The face's mesh as `face.glb` stores it.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Mesh {
    /// Vertex positions, metres, in the capture's world frame.
    pub positions_m: Vec<[f32; 3]>,
    /// Unit normals per vertex.
    pub normals: Vec<[f32; 3]>,
    /// Texture coordinates per vertex into the maps (`(x + 0.5) / W`, `(y + 0.5) / H` at a
    /// pixel's centre).
    pub uvs: Vec<[f32; 2]>,
    /// Triangles, counter-clockwise seen from outside, three indices each.
    pub indices: Vec<u32>,
}

/// One map embedded in the bundle.
#[derive(Debug, Clone, Copy)]
pub struct EmbeddedMap<'a> {
    /// Its name ([`crate::maps::MAPS`]).
    pub name: &'a str,
    /// Its file in the face directory (`maps/NAME.exr`).
    pub file: &'a str,
    /// SHA-256 of that file, hex.
    pub sha256: &'a str,
    /// The EXR bytes embedded: the map stored as `storage` ([`crate::exr::encode_as`]
    /// with the map's [`crate::maps::MapSpec::bundle`]), not necessarily the file's.
    pub bytes: &'a [u8],
    /// How `bytes` store the map.
    pub storage: crate::exr::Storage,
}

/// Everything a bundle holds.
#[derive(Debug, Clone, Copy)]
pub struct Parts<'a> {
    /// The capture camera (the ideal pinhole whose pixels are the maps' texels).
    pub camera: &'a PinholeRecord,
    /// Relative index of refraction the fit assumed.
    pub eta: f64,
    /// The transport model the parameters were fitted with.
    pub model: &'a dipolar_core::Model,
    /// The mesh.
    pub mesh: &'a Mesh,
    /// The base colour texture, PNG bytes.
    pub base_colour_png: &'a [u8],
    /// The maps, in the order they are embedded.
    pub maps: &'a [EmbeddedMap<'a>],
    /// Per-channel medians of the fitted parameters (`{"sigma_a": [r, g, b], ...}`).
    pub medians: &'a Value,
    /// The writing program, e.g. `dipolar 0.1.0` (glTF's `asset.generator`).
    pub generator: &'a str,
}

/// The GLB bytes of `parts`.
pub fn write(parts: &Parts) -> Result<Vec<u8>, serde_json::Error> {
    let mesh = parts.mesh;
    let mut bin = Vec::new();
    let mut views = Vec::new();
    let mut push = |bytes: &[u8], target: Option<u32>| {
        pad(&mut bin, 0);
        let mut view = json!({ "buffer": 0, "byteOffset": bin.len(), "byteLength": bytes.len() });
        if let Some(t) = target {
            view["target"] = json!(t);
        }
        bin.extend_from_slice(bytes);
        views.push(view);
        views.len() - 1
    };
    const VERTICES: u32 = 34962;
    const INDICES: u32 = 34963;
    let floats = |v: &[f32]| v.iter().flat_map(|f| f.to_le_bytes()).collect::<Vec<u8>>();
    let pos_view = push(&floats(mesh.positions_m.as_flattened()), Some(VERTICES));
    let normal_view = push(&floats(mesh.normals.as_flattened()), Some(VERTICES));
    let uv_view = push(&floats(mesh.uvs.as_flattened()), Some(VERTICES));
    let index_bytes: Vec<u8> = mesh.indices.iter().flat_map(|i| i.to_le_bytes()).collect();
    let index_view = push(&index_bytes, Some(INDICES));
    let png_view = push(parts.base_colour_png, None);
    let mut maps = serde_json::Map::new();
    for m in parts.maps {
        let view = push(m.bytes, None);
        maps.insert(
            m.name.into(),
            json!({ "file": m.file, "sha256": m.sha256, "bufferView": view, "storage": m.storage.name() }),
        );
    }
    pad(&mut bin, 0);
    let (lo, hi) =
        mesh.positions_m.iter().fold(([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]), |(lo, hi), p| {
            (
                [lo[0].min(p[0]), lo[1].min(p[1]), lo[2].min(p[2])],
                [hi[0].max(p[0]), hi[1].max(p[1]), hi[2].max(p[2])],
            )
        });
    let centre = if mesh.positions_m.is_empty() {
        glam::DVec3::ZERO
    } else {
        (glam::Vec3::from(lo) + glam::Vec3::from(hi)).as_dvec3() * 0.5
    };
    let (rotation, translation) = upright(&parts.camera.pinhole(), centre);
    let gltf = json!({
        "asset": { "version": "2.0", "generator": parts.generator },
        "extensionsUsed": [EXTENSION],
        "scene": 0,
        "scenes": [{ "nodes": [0] }],
        "nodes": [{ "mesh": 0, "name": "face", "rotation": rotation, "translation": translation }],
        "meshes": [{ "name": "face", "primitives": [{
            "attributes": { "POSITION": 0, "NORMAL": 1, "TEXCOORD_0": 2 },
            "indices": 3, "material": 0, "mode": 4
        }]}],
        "materials": [{
            "name": "skin",
            "pbrMetallicRoughness": { "baseColorTexture": { "index": 0 }, "metallicFactor": 0.0, "roughnessFactor": 0.6 },
            "extensions": { EXTENSION: {
                "version": VERSION,
                "space": "camera pixels of the capture; TEXCOORD_0 addresses the maps",
                "resolution": parts.camera.resolution,
                "camera": parts.camera,
                "units": { "sigma_a": "1/mm", "sigma_s_prime": "1/mm", "ld": "mm", "depth": "mm", "positions": "m" },
                "eta": parts.eta,
                "model": parts.model.name(),
                "maps": maps,
                "mask_codes": Reason::codes_json(),
                "medians": parts.medians,
            }}
        }],
        "textures": [{ "source": 0, "sampler": 0 }],
        "samplers": [{ "magFilter": 9729, "minFilter": 9729, "wrapS": 33071, "wrapT": 33071 }],
        "images": [{ "bufferView": png_view, "mimeType": "image/png" }],
        "buffers": [{ "byteLength": bin.len() }],
        "bufferViews": views,
        "accessors": [
            { "bufferView": pos_view, "componentType": 5126, "count": mesh.positions_m.len(), "type": "VEC3", "min": lo, "max": hi },
            { "bufferView": normal_view, "componentType": 5126, "count": mesh.normals.len(), "type": "VEC3" },
            { "bufferView": uv_view, "componentType": 5126, "count": mesh.uvs.len(), "type": "VEC2" },
            { "bufferView": index_view, "componentType": 5125, "count": mesh.indices.len(), "type": "SCALAR" },
        ],
    });
    let mut json_bytes = serde_json::to_vec(&gltf)?;
    pad(&mut json_bytes, b' ');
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

/// The node transform that shows the face as `camera` saw it, upright, centred on
/// `centre_m` (world, metres): the rotation taking the camera's right, up (-down) and
/// backward (-forward) to +X, +Y, +Z (glTF's up is +Y, and viewers look toward -Z),
/// as a unit quaternion `[x, y, z, w]`, and the translation, metres.
pub fn upright(camera: &dipolar_core::camera::Pinhole, centre_m: glam::DVec3) -> ([f64; 4], [f64; 3]) {
    let view_from_world = camera.world_from_view_rotation.transpose();
    let display_from_world = glam::DMat3::from_diagonal(glam::DVec3::new(1.0, -1.0, -1.0)) * view_from_world;
    let q = glam::DQuat::from_mat3(&display_from_world).normalize();
    let q = if q.is_finite() { q } else { glam::DQuat::IDENTITY };
    let t = -(q * centre_m);
    let t = if t.is_finite() { t } else { glam::DVec3::ZERO };
    (q.to_array(), t.to_array())
}

/// Pads `bytes` with `fill` to a multiple of 4 (glTF's chunk and view alignment).
fn pad(bytes: &mut Vec<u8>, fill: u8) {
    while !bytes.len().is_multiple_of(4) {
        bytes.push(fill);
    }
}
