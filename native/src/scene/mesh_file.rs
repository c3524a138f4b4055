//! Meshes from glTF files (`.glb`, or `.gltf` with external `.bin` buffers): every
//! triangle primitive of the default scene, with node transforms applied, scaled to mm.

use super::head::Mesh;
use anyhow::{Context, Result, bail};
use glam::{DMat3, DMat4, DVec3};
use std::path::Path;

/// Largest file read (a head scan is a few MB).
const MAX_BYTES: u64 = 512 << 20;

/// Loads every triangle primitive under the default scene into one mesh, in mm.
pub fn load_gltf(path: &Path, mm_per_unit: f64) -> Result<Mesh> {
    let size = std::fs::metadata(path).with_context(|| format!("mesh {}", path.display()))?.len();
    if size > MAX_BYTES {
        bail!("mesh {}: {size} bytes, more than the {MAX_BYTES} accepted", path.display());
    }
    let bytes = std::fs::read(path).with_context(|| format!("reading mesh {}", path.display()))?;
    let gltf =
        gltf::Gltf::from_slice(&bytes).with_context(|| format!("{}: not a glTF file", path.display()))?;
    let base = path.parent().unwrap_or(Path::new("."));
    let mut buffers = Vec::new();
    for buffer in gltf.buffers() {
        let data = match buffer.source() {
            gltf::buffer::Source::Bin => {
                gltf.blob.clone().with_context(|| format!("{}: missing binary chunk", path.display()))?
            }
            gltf::buffer::Source::Uri(uri)
                if !uri.contains(':') && !uri.starts_with('/') && !uri.contains("..") =>
            {
                std::fs::read(base.join(uri)).with_context(|| format!("{}: buffer {uri}", path.display()))?
            }
            gltf::buffer::Source::Uri(uri) => {
                bail!("{}: buffer URI {uri:?}: only files beside the model are read", path.display())
            }
        };
        if data.len() < buffer.length() {
            bail!(
                "{}: buffer {} is {} bytes, {} declared",
                path.display(),
                buffer.index(),
                data.len(),
                buffer.length()
            );
        }
        buffers.push(data);
    }
    let mut mesh =
        Mesh { positions: Vec::new(), normals: Vec::new(), uvs: Vec::new(), triangles: Vec::new() };
    let scene = gltf
        .default_scene()
        .or_else(|| gltf.scenes().next())
        .with_context(|| format!("{}: no scene", path.display()))?;
    let mut stack: Vec<(gltf::Node, DMat4)> = scene.nodes().map(|n| (n, DMat4::IDENTITY)).collect();
    while let Some((node, parent)) = stack.pop() {
        let local = DMat4::from_cols_array_2d(&node.transform().matrix().map(|c| c.map(f64::from)));
        let world = parent * local;
        stack.extend(node.children().map(|c| (c, world)));
        let Some(m) = node.mesh() else { continue };
        let normal_matrix = DMat3::from_mat4(world).inverse().transpose();
        for primitive in m.primitives().filter(|p| p.mode() == gltf::mesh::Mode::Triangles) {
            let reader = primitive.reader(|b| buffers.get(b.index()).map(|d| d.as_slice()));
            let Some(positions) = reader.read_positions() else { continue };
            let first = mesh.positions.len() as u32;
            let positions: Vec<DVec3> = positions
                .map(|p| world.transform_point3(DVec3::from(p.map(f64::from))) * mm_per_unit)
                .collect();
            let n = positions.len();
            let normals: Option<Vec<DVec3>> = reader.read_normals().map(|it| {
                it.map(|v| (normal_matrix * DVec3::from(v.map(f64::from))).normalize_or(DVec3::Z)).collect()
            });
            let uvs: Vec<[f64; 2]> = match reader.read_tex_coords(0) {
                Some(t) => t.into_f32().map(|uv| [f64::from(uv[0]), f64::from(uv[1])]).collect(),
                None => vec![[0.0, 0.0]; n],
            };
            let indices: Vec<u32> = match reader.read_indices() {
                Some(i) => i.into_u32().collect(),
                None => (0..n as u32).collect(),
            };
            if indices.iter().any(|&i| i as usize >= n)
                || uvs.len() != n
                || normals.as_ref().is_some_and(|v| v.len() != n)
            {
                bail!(
                    "{}: mesh {} has indices or attributes that do not match its vertices",
                    path.display(),
                    m.index()
                );
            }
            mesh.normals.extend(normals.unwrap_or_else(|| vec![DVec3::ZERO; n]));
            mesh.positions.extend(positions);
            mesh.uvs.extend(uvs);
            mesh.triangles
                .extend(indices.chunks_exact(3).map(|t| [first + t[0], first + t[1], first + t[2]]));
        }
    }
    if mesh.triangles.is_empty() {
        bail!("{}: no triangles in the default scene", path.display());
    }
    if mesh.positions.iter().any(|p| !p.is_finite()) {
        bail!("{}: non-finite vertex positions", path.display());
    }
    mesh.fill_missing_normals();
    Ok(mesh)
}
