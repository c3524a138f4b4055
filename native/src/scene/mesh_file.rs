//! Meshes from glTF files (`.glb`, or `.gltf` with `.bin` buffers beside it): every
//! triangle primitive of the default scene, with node transforms applied, scaled to mm.
//!
//! A file is untrusted input: its size, its buffers' sizes, the node graph (cycles,
//! shared children), the total vertex count and every accessor's shape are checked
//! before anything is read, so a hostile file gets an error, not a hang or a panic.

use super::head::Mesh;
use anyhow::{Context, Result, bail};
use glam::{DMat3, DMat4, DVec3};
use gltf::accessor::{DataType, Dimensions};
use std::io::Read;
use std::path::Path;

/// Largest file, and largest total of external buffers, read (a head scan is a few MB).
const MAX_BYTES: u64 = 512 << 20;
/// Most vertices accepted over all primitives (50 million).
const MAX_VERTICES: usize = 50_000_000;
/// Deepest node hierarchy accepted.
const MAX_DEPTH: usize = 64;

/// Loads every triangle primitive under the default scene into one mesh, in mm.
pub fn load_gltf(path: &Path, mm_per_unit: f64) -> Result<Mesh> {
    let shown = path.display();
    let bytes = read_limited(path, MAX_BYTES).with_context(|| format!("mesh {shown}"))?;
    let gltf = gltf::Gltf::from_slice(&bytes).with_context(|| format!("{shown}: not a glTF file"))?;
    let base = path.parent().unwrap_or(Path::new("."));
    let mut budget = MAX_BYTES;
    let mut buffers = Vec::new();
    for buffer in gltf.buffers() {
        let data = match buffer.source() {
            gltf::buffer::Source::Bin => {
                gltf.blob.clone().with_context(|| format!("{shown}: missing binary chunk"))?
            }
            gltf::buffer::Source::Uri(uri) if is_plain_file_name(uri) => {
                let want = buffer.length() as u64;
                if want > budget {
                    bail!("{shown}: buffers add up to more than the {MAX_BYTES} bytes accepted");
                }
                budget -= want;
                read_limited(&base.join(uri), want).with_context(|| format!("{shown}: buffer {uri}"))?
            }
            gltf::buffer::Source::Uri(uri) => bail!(
                "{shown}: buffer URI {uri:?}: only plain file names beside the model are read (no data: URIs, paths or percent-encoding)"
            ),
        };
        if data.len() < buffer.length() {
            bail!("{shown}: buffer {} is {} bytes, {} declared", buffer.index(), data.len(), buffer.length());
        }
        buffers.push(data);
    }
    let scene = gltf
        .default_scene()
        .or_else(|| gltf.scenes().next())
        .with_context(|| format!("{shown}: no scene"))?;
    let mut mesh =
        Mesh { positions: Vec::new(), normals: Vec::new(), uvs: Vec::new(), triangles: Vec::new() };
    // Depth-first over the node tree; a node met twice (a cycle or a shared child) is an error.
    let mut visited = vec![false; gltf.nodes().len()];
    let mut stack: Vec<(gltf::Node, DMat4, usize)> = scene.nodes().map(|n| (n, DMat4::IDENTITY, 0)).collect();
    while let Some((node, parent, depth)) = stack.pop() {
        if std::mem::replace(&mut visited[node.index()], true) {
            bail!("{shown}: node {} is reached twice (a cycle or a shared child)", node.index());
        }
        if depth > MAX_DEPTH {
            bail!("{shown}: node hierarchy deeper than {MAX_DEPTH}");
        }
        let local = DMat4::from_cols_array_2d(&node.transform().matrix().map(|c| c.map(f64::from)));
        let world = parent * local;
        stack.extend(node.children().map(|c| (c, world, depth + 1)));
        if let Some(m) = node.mesh() {
            add_mesh(&mut mesh, &m, world, mm_per_unit, &buffers)
                .with_context(|| format!("{shown}: mesh {}", m.index()))?;
        }
    }
    if mesh.triangles.is_empty() {
        bail!("{shown}: no triangles in the default scene");
    }
    mesh.fill_missing_normals();
    Ok(mesh)
}

fn add_mesh(
    mesh: &mut Mesh,
    m: &gltf::Mesh,
    world: DMat4,
    mm_per_unit: f64,
    buffers: &[Vec<u8>],
) -> Result<()> {
    let normal_matrix = DMat3::from_mat4(world).inverse().transpose();
    // A mirroring transform reverses the winding (glTF 2.0, 3.7.4).
    let mirrored = world.determinant() < 0.0;
    for primitive in m.primitives().filter(|p| p.mode() == gltf::mesh::Mode::Triangles) {
        let Some(position) = primitive.get(&gltf::Semantic::Positions) else { continue };
        check_accessor(&position, "POSITION", Some((Dimensions::Vec3, DataType::F32)))?;
        let normal = primitive.get(&gltf::Semantic::Normals);
        if let Some(n) = &normal {
            check_accessor(n, "NORMAL", Some((Dimensions::Vec3, DataType::F32)))?;
        }
        if let Some(t) = primitive.get(&gltf::Semantic::TexCoords(0)) {
            check_accessor(&t, "TEXCOORD_0", None)?;
        }
        if let Some(i) = primitive.indices() {
            check_accessor(&i, "indices", None)?;
        }
        let n = position.count();
        if mesh.positions.len() + n > MAX_VERTICES {
            bail!("more than {MAX_VERTICES} vertices");
        }
        let reader = primitive.reader(|b| buffers.get(b.index()).map(|d| d.as_slice()));
        let first = mesh.positions.len() as u32;
        let positions: Vec<DVec3> = reader
            .read_positions()
            .context("POSITION unreadable")?
            .map(|p| world.transform_point3(DVec3::from(p.map(f64::from))) * mm_per_unit)
            .collect();
        if positions.len() != n || positions.iter().any(|p| !p.is_finite()) {
            bail!("POSITION: unreadable or non-finite values");
        }
        let normals: Vec<DVec3> = match reader.read_normals() {
            Some(it) if normal.is_some() => {
                it.map(|v| (normal_matrix * DVec3::from(v.map(f64::from))).normalize_or_zero()).collect()
            }
            _ => vec![DVec3::ZERO; n],
        };
        let uvs: Vec<[f64; 2]> = match reader.read_tex_coords(0) {
            Some(t) => t.into_f32().map(|uv| [f64::from(uv[0]), f64::from(uv[1])]).collect(),
            None => vec![[0.0, 0.0]; n],
        };
        let indices: Vec<u32> = match reader.read_indices() {
            Some(i) => i.into_u32().collect(),
            None => (0..n as u32).collect(),
        };
        if indices.iter().any(|&i| i as usize >= n) || uvs.len() != n || normals.len() != n {
            bail!("indices or attributes do not match its {n} vertices");
        }
        mesh.normals.extend(normals);
        mesh.positions.extend(positions);
        mesh.uvs.extend(uvs);
        mesh.triangles.extend(indices.chunks_exact(3).map(|t| {
            let [a, b, c] = [first + t[0], first + t[1], first + t[2]];
            if mirrored { [a, c, b] } else { [a, b, c] }
        }));
    }
    Ok(())
}

/// An accessor the reader can iterate safely: at least one element, the shape expected.
fn check_accessor(a: &gltf::Accessor, name: &str, shape: Option<(Dimensions, DataType)>) -> Result<()> {
    if a.count() == 0 {
        bail!("{name}: an accessor with no elements");
    }
    if a.view().is_none() {
        bail!("{name}: sparse or view-less accessors are not read");
    }
    if let Some((dims, ty)) = shape
        && (a.dimensions() != dims || a.data_type() != ty)
    {
        bail!("{name}: {:?} of {:?}, expected {dims:?} of {ty:?}", a.dimensions(), a.data_type());
    }
    Ok(())
}

/// A relative file name without separators, parent steps, schemes or escapes.
fn is_plain_file_name(uri: &str) -> bool {
    !uri.is_empty() && !uri.contains(['/', '\\', ':', '%']) && uri != ".." && uri != "."
}

/// Reads at most `limit` bytes of a regular file, refusing larger ones and non-files.
fn read_limited(path: &Path, limit: u64) -> Result<Vec<u8>> {
    let meta = std::fs::metadata(path).with_context(|| format!("{}", path.display()))?;
    if !meta.is_file() {
        bail!("{}: not a regular file", path.display());
    }
    if meta.len() > limit {
        bail!("{}: {} bytes, more than the {limit} accepted", path.display(), meta.len());
    }
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    std::fs::File::open(path)?.take(limit).read_to_end(&mut bytes)?;
    Ok(bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(name: &str, json: &str) -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("dipolar-gltf-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(name);
        std::fs::write(&path, json).unwrap();
        path
    }

    fn triangle(nodes: &str, scene_nodes: &str) -> String {
        format!(
            r#"{{"asset":{{"version":"2.0"}},"scene":0,"scenes":[{{"nodes":{scene_nodes}}}],"nodes":{nodes},
            "meshes":[{{"primitives":[{{"attributes":{{"POSITION":0}}}}]}}],
            "buffers":[{{"byteLength":36,"uri":"tri.bin"}}],
            "bufferViews":[{{"buffer":0,"byteLength":36}}],
            "accessors":[{{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,1,0]}}]}}"#
        )
    }

    fn with_bin(name: &str, json: &str) -> std::path::PathBuf {
        let path = write(name, json);
        // 3 vertices (0,0,0), (1,0,0), (0,1,0) as little-endian f32.
        let floats: [f32; 9] = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0];
        let bytes: Vec<u8> = floats.iter().flat_map(|f| f.to_le_bytes()).collect();
        std::fs::write(path.with_file_name("tri.bin"), bytes).unwrap();
        path
    }

    #[test]
    fn a_plain_triangle_loads_with_normals_and_scale() {
        let mesh = load_gltf(&with_bin("ok.gltf", &triangle(r#"[{"mesh":0}]"#, "[0]")), 10.0).unwrap();
        assert_eq!(mesh.triangles, vec![[0, 1, 2]]);
        assert_eq!(mesh.positions[1], DVec3::new(10.0, 0.0, 0.0));
        assert!((mesh.normals[0] - DVec3::Z).length() < 1e-12);
    }

    #[test]
    fn a_mirrored_node_keeps_normals_outward() {
        let nodes = r#"[{"mesh":0,"scale":[-1,1,1]}]"#;
        let mesh = load_gltf(&with_bin("mirror.gltf", &triangle(nodes, "[0]")), 1.0).unwrap();
        assert_eq!(mesh.triangles, vec![[0, 2, 1]]);
        assert!((mesh.normals[0] - DVec3::Z).length() < 1e-12, "{}", mesh.normals[0]);
    }

    #[test]
    fn hostile_files_are_refused() {
        // A node that is its own child, and one shared by two parents.
        let cycle =
            load_gltf(&with_bin("cycle.gltf", &triangle(r#"[{"mesh":0,"children":[0]}]"#, "[0]")), 1.0);
        assert!(format!("{:#}", cycle.unwrap_err()).contains("reached twice"));
        let shared = r#"[{"children":[2]},{"children":[2]},{"mesh":0}]"#;
        let shared = load_gltf(&with_bin("shared.gltf", &triangle(shared, "[0,1]")), 1.0);
        assert!(format!("{:#}", shared.unwrap_err()).contains("reached twice"));
        // Buffers that leave the model's folder.
        for uri in ["../tri.bin", "/etc/passwd", "data:application/octet-stream;base64,AAAA", "tri%2ebin"] {
            let json = triangle(r#"[{"mesh":0}]"#, "[0]").replace("tri.bin", uri);
            let e = load_gltf(&write("uri.gltf", &json), 1.0).unwrap_err();
            assert!(format!("{e:#}").contains("plain file names"), "{uri}: {e:#}");
        }
        // An accessor of no elements, and one of the wrong shape.
        let empty = triangle(r#"[{"mesh":0}]"#, "[0]").replace(r#""count":3"#, r#""count":0"#);
        assert!(load_gltf(&with_bin("empty.gltf", &empty), 1.0).is_err());
        let vec2 = triangle(r#"[{"mesh":0}]"#, "[0]")
            .replace(r#""type":"VEC3","min":[0,0,0],"max":[1,1,0]"#, r#""type":"VEC2""#);
        assert!(load_gltf(&with_bin("vec2.gltf", &vec2), 1.0).is_err());
        // Not glTF at all, and a directory.
        assert!(load_gltf(&write("junk.glb", "junk"), 1.0).is_err());
        assert!(load_gltf(&std::env::temp_dir(), 1.0).is_err());
    }
}
