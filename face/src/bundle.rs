//! A face bundle from bytes: the mesh, the capture camera and the camera-space maps
//! embedded in `face.glb` (`DIPOLAR_subsurface` versions [`MIN_VERSION`] to [`VERSION`]).
//! Untrusted input: every size, index and map is checked, and failures say what is wrong
//! in words a page can show. [`write`] makes the bytes this reads.

pub mod write;

use crate::camera::PinholeRecord;
use crate::{EXTENSION, MIN_VERSION, VERSION};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::fmt;

/// Largest side of the maps.
const MAX_SIDE: u32 = 8192;
/// Largest bundle read, bytes (1 GiB; a 2700 x 1700 face is about 600 MB). The page
/// refuses larger ones before reading them (`www/main.js`); this guards other callers.
pub const MAX_BUNDLE_BYTES: usize = 1 << 30;

/// Why bytes are not a face bundle this build can show.
#[derive(Debug, Clone, PartialEq)]
pub enum BundleError {
    /// Not a glTF binary at all (or a truncated one).
    NotGlb(String),
    /// A glTF, but without the Dipolar extension: not a face bundle.
    NotAFace,
    /// A face bundle of another version.
    Version(u64),
    /// More bytes than [`MAX_BUNDLE_BYTES`].
    TooLarge(usize),
    /// Something the format requires is missing or malformed.
    Malformed(String),
}

impl fmt::Display for BundleError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NotGlb(e) => write!(f, "not a glTF binary (.glb) file, or a truncated one: {e}"),
            Self::NotAFace => {
                write!(f, "a glTF file, but not a Dipolar face bundle (no {EXTENSION} extension)")
            }
            Self::Version(v) => {
                write!(
                    f,
                    "a face bundle of version {v}; this viewer reads versions {MIN_VERSION} to {VERSION} (fit the capture again)"
                )
            }
            Self::Malformed(e) => write!(f, "a damaged face bundle: {e}"),
            Self::TooLarge(n) => write!(
                f,
                "the face is {} MB: this viewer opens bundles up to {} MB",
                n.div_ceil(1 << 20),
                MAX_BUNDLE_BYTES >> 20
            ),
        }
    }
}

impl std::error::Error for BundleError {}

/// One decoded map: `channels[name]` row-major at the bundle's resolution.
#[derive(Debug, Clone, PartialEq)]
pub struct Map {
    /// Samples per channel name.
    pub channels: BTreeMap<String, Vec<f32>>,
}

/// A face bundle's content.
#[derive(Debug, Clone)]
pub struct Bundle {
    /// The capture camera (an ideal pinhole: the fit undoes a lens): its pixels are the
    /// maps' texels.
    pub camera: PinholeRecord,
    /// Relative index of refraction the fit assumed.
    pub eta: f64,
    /// The transport model the fitted parameters belong to (and the viewer renders with).
    pub model: dipolar_core::Model,
    /// Every embedded map by name (at least the [`crate::maps::required`] ones).
    pub maps: BTreeMap<String, Map>,
    /// Mesh vertices in mm (the file stores metres), texture coordinates, triangles.
    pub positions_mm: Vec<[f32; 3]>,
    /// Unit normals per vertex (empty where the file has none).
    pub normals: Vec<[f32; 3]>,
    /// Texture coordinates per vertex.
    pub uvs: Vec<[f32; 2]>,
    /// Triangles, three indices each.
    pub indices: Vec<u32>,
}

impl Bundle {
    /// `(width, height)` of the maps.
    pub fn resolution(&self) -> (u32, u32) {
        (self.camera.resolution[0], self.camera.resolution[1])
    }

    /// The capture camera as the model.
    pub fn pinhole(&self) -> dipolar_core::camera::Pinhole {
        self.camera.pinhole()
    }

    /// Samples of `map`'s `channel` (checked present when parsed, for the required maps).
    pub fn channel(&self, map: &str, channel: &str) -> Option<&[f32]> {
        self.maps.get(map)?.channels.get(channel).map(Vec::as_slice)
    }
}

fn malformed<T>(what: impl Into<String>) -> Result<T, BundleError> {
    Err(BundleError::Malformed(what.into()))
}

/// gltf-json 1.4's validation indexes the accessors by each primitive's `POSITION` before
/// checking the index (a panic, found by fuzzing: `fuzz/`, docs/robustness.md): refuse an
/// out-of-range one first. The document is read as leniently as the glTF reader reads it
/// (unknown fields skipped unread, so invalid UTF-8 inside them passes), from a `.glb`'s
/// JSON chunk or, as the reader also accepts, plain JSON. Anything else wrong is left to
/// the glTF reader to report.
fn positions_in_range(bytes: &[u8]) -> Result<(), BundleError> {
    #[derive(Deserialize)]
    struct Doc {
        #[serde(default)]
        accessors: Vec<serde::de::IgnoredAny>,
        #[serde(default)]
        meshes: Vec<MeshDoc>,
    }
    #[derive(Deserialize)]
    struct MeshDoc {
        #[serde(default)]
        primitives: Vec<PrimitiveDoc>,
    }
    #[derive(Deserialize)]
    struct PrimitiveDoc {
        #[serde(default)]
        attributes: Attributes,
    }
    #[derive(Deserialize, Default)]
    struct Attributes {
        #[serde(rename = "POSITION")]
        position: Option<u64>,
    }
    let json = match gltf::binary::Glb::from_slice(bytes) {
        Ok(glb) => glb.json.into_owned(),
        Err(_) => bytes.to_vec(),
    };
    let Ok(doc) = serde_json::from_slice::<Doc>(&json) else { return Ok(()) };
    let accessors = doc.accessors.len() as u64;
    for primitive in doc.meshes.iter().flat_map(|m| &m.primitives) {
        if let Some(i) = primitive.attributes.position.filter(|i| *i >= accessors) {
            return Err(BundleError::NotGlb(format!("a mesh's POSITION names accessor {i} of {accessors}")));
        }
    }
    Ok(())
}

/// The glTF of `bytes` with every buffer view inside the binary chunk and every
/// accessor inside its view (the glTF reader slices without checking).
fn open(bytes: &[u8], max_bytes: usize) -> Result<gltf::Gltf, BundleError> {
    if bytes.len() > max_bytes {
        return Err(BundleError::TooLarge(bytes.len()));
    }
    positions_in_range(bytes)?;
    let gltf = gltf::Gltf::from_slice(bytes).map_err(|e| BundleError::NotGlb(e.to_string()))?;
    let blob = gltf.blob.as_deref().ok_or_else(|| BundleError::NotGlb("no binary chunk".into()))?;
    for (i, v) in gltf.views().enumerate() {
        if v.offset().checked_add(v.length()).is_none_or(|end| end > blob.len()) {
            return malformed(format!("buffer view {i} runs past the binary chunk"));
        }
    }
    for a in gltf.accessors() {
        let Some(view) = a.view() else { return malformed("an accessor without a buffer view") };
        let stride = view.stride().unwrap_or(a.size());
        let needed = a
            .count()
            .checked_sub(1)
            .map_or(Some(0), |n| n.checked_mul(stride))
            .and_then(|x| x.checked_add(a.size()));
        if a.offset().checked_add(needed.unwrap_or(usize::MAX)).is_none_or(|end| end > view.length()) {
            return malformed(format!("accessor {} runs past its buffer view", a.index()));
        }
    }
    Ok(gltf)
}

/// The mesh of the bytes of a `.glb` (the first triangle primitive: positions in mm,
/// normals where the file has them, texture coordinates, triangles), without decoding
/// the maps: what `dipolar render` needs beside a face directory's map files.
pub fn parse_mesh(bytes: &[u8]) -> Result<MeshData, BundleError> {
    let gltf = open(bytes, MAX_BUNDLE_BYTES)?;
    mesh(&gltf, gltf.blob.as_deref().unwrap_or_default())
}

/// Reads a bundle from the bytes of a `.glb`.
pub fn parse(bytes: &[u8]) -> Result<Bundle, BundleError> {
    parse_within(bytes, MAX_BUNDLE_BYTES)
}

/// [`parse`] with a size limit of `max_bytes`.
pub fn parse_within(bytes: &[u8], max_bytes: usize) -> Result<Bundle, BundleError> {
    let gltf = open(bytes, max_bytes)?;
    let blob = gltf.blob.as_deref().unwrap_or_default();
    let ext =
        gltf.materials().find_map(|m| m.extension_value(EXTENSION).cloned()).ok_or(BundleError::NotAFace)?;
    let version = ext["version"].as_u64().unwrap_or(0);
    if !(MIN_VERSION..=VERSION).contains(&version) {
        return Err(BundleError::Version(version));
    }
    let camera: PinholeRecord = serde_json::from_value(ext["camera"].clone())
        .map_err(|e| BundleError::Malformed(format!("camera: {e}")))?;
    let [w, h] = camera.resolution;
    if w == 0 || h == 0 || w > MAX_SIDE || h > MAX_SIDE {
        return malformed(format!("camera resolution {w}x{h}"));
    }
    if camera.numbers().any(|v| !v.is_finite()) || camera.focal_px <= 0.0 {
        return malformed("camera: non-finite values or focal length <= 0");
    }
    if !camera.pinhole().is_ideal() {
        return malformed("camera: a lens or non-square pixels (a face's camera is the ideal pinhole)");
    }
    let eta = ext["eta"].as_f64().filter(|e| dipolar_core::fresnel::eta_is_valid(*e));
    let eta = eta.ok_or_else(|| BundleError::Malformed("eta missing or outside [1, 3]".into()))?;
    let model = match ext["model"].as_str().unwrap_or("dipole") {
        "dipole" => dipolar_core::Model::Dipole,
        "mc" if (eta - dipolar_core::transport::SHIPPED_MC_ETA).abs() <= 1e-9 => {
            dipolar_core::Model::monte_carlo()
        }
        "mc" => {
            return malformed(format!(
                "model mc at eta {eta}: this build has the Monte Carlo table for eta 1.3 only"
            ));
        }
        other => return malformed(format!("model {other:?}: expected \"dipole\" or \"mc\"")),
    };
    let views: Vec<gltf::buffer::View> = gltf.views().collect();
    let slice = |index: usize| -> Result<&[u8], BundleError> {
        let view = views.get(index).ok_or_else(|| BundleError::Malformed(format!("buffer view {index}")))?;
        let (start, len) = (view.offset(), view.length());
        blob.get(start..start.saturating_add(len))
            .ok_or_else(|| BundleError::Malformed(format!("buffer view {index} runs past the binary chunk")))
    };
    let mut maps = BTreeMap::new();
    let listed = ext["maps"].as_object().ok_or_else(|| BundleError::Malformed("no map list".into()))?;
    for (name, entry) in listed {
        let index = entry["bufferView"]
            .as_u64()
            .ok_or_else(|| BundleError::Malformed(format!("map {name}: not embedded")))?;
        let image = crate::exr::decode(slice(index as usize)?, crate::exr::Limit::Size(w, h))
            .map_err(|e| BundleError::Malformed(format!("map {name}: {e}")))?;
        maps.insert(name.clone(), Map { channels: image.channels.into_iter().collect() });
    }
    for spec in crate::maps::required() {
        let name = spec.name;
        let map = maps.get(name).ok_or_else(|| BundleError::Malformed(format!("no {name} map")))?;
        if let Some(c) = spec.channels.iter().find(|c| !map.channels.contains_key(**c)) {
            return malformed(format!("map {name} has no channel {c}"));
        }
    }
    let MeshData { positions_mm, normals, uvs, indices } = mesh(&gltf, blob)?;
    Ok(Bundle { camera, eta, model, maps, positions_mm, normals, uvs, indices })
}

/// A bundle's mesh.
#[derive(Debug, Clone, PartialEq)]
pub struct MeshData {
    /// Vertices, mm (the file stores metres).
    pub positions_mm: Vec<[f32; 3]>,
    /// Unit normals per vertex, or empty where the file has none.
    pub normals: Vec<[f32; 3]>,
    /// Texture coordinates per vertex.
    pub uvs: Vec<[f32; 2]>,
    /// Triangles, three indices each.
    pub indices: Vec<u32>,
}

/// The first triangle primitive: positions (to mm), normals, texture coordinates, indices.
fn mesh(gltf: &gltf::Gltf, blob: &[u8]) -> Result<MeshData, BundleError> {
    let primitive = gltf
        .meshes()
        .flat_map(|m| m.primitives().collect::<Vec<_>>())
        .find(|p| p.mode() == gltf::mesh::Mode::Triangles)
        .ok_or_else(|| BundleError::Malformed("no triangle mesh".into()))?;
    let reader = primitive.reader(|b| match b.source() {
        gltf::buffer::Source::Bin => Some(blob),
        gltf::buffer::Source::Uri(_) => None,
    });
    let positions: Vec<[f32; 3]> = reader
        .read_positions()
        .ok_or_else(|| BundleError::Malformed("mesh without positions".into()))?
        .map(|p| p.map(|v| v * 1000.0))
        .collect();
    let uvs: Vec<[f32; 2]> = reader
        .read_tex_coords(0)
        .ok_or_else(|| BundleError::Malformed("mesh without TEXCOORD_0".into()))?
        .into_f32()
        .collect();
    let normals: Vec<[f32; 3]> = reader.read_normals().map_or_else(Vec::new, Iterator::collect);
    let indices: Vec<u32> = match reader.read_indices() {
        Some(i) => i.into_u32().collect(),
        None => (0..positions.len() as u32).collect(),
    };
    if uvs.len() != positions.len() || !indices.len().is_multiple_of(3) {
        return malformed("mesh: texture coordinates per vertex and whole triangles");
    }
    if !(normals.is_empty() || normals.len() == positions.len()) {
        return malformed("mesh: normals for some vertices only");
    }
    if indices.iter().any(|&i| i as usize >= positions.len()) {
        return malformed("mesh: an index past the last vertex");
    }
    let coordinates = positions.iter().flatten().chain(normals.iter().flatten()).chain(uvs.iter().flatten());
    if coordinates.into_iter().any(|v| !v.is_finite()) {
        return malformed("mesh: non-finite coordinates");
    }
    Ok(MeshData { positions_mm: positions, normals, uvs, indices })
}

#[cfg(test)]
mod tests;
