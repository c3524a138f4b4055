//! A face directory (`dipolar-face/1`, docs/face-format.md) as the renderers see it:
//! texture space is the capture camera's pixel grid (the maps' own), each texel a patch
//! of skin found from its depth and normal; the mesh (`face.glb`) serves shadows and
//! views other than the capture camera's.

use crate::capture;
use crate::imageio::{FloatImage, read_exr};
use crate::scene::head::Mesh;
use anyhow::{Context, Result, bail};
use dipolar_core::camera::Pinhole;
use glam::{DVec2, DVec3};
use std::path::Path;

/// What the renderers need of a fitted face.
#[derive(Debug, Clone)]
pub struct Face {
    /// The capture camera: pixel `(u, v)` of the maps is texel `(u, v)`.
    pub camera: Pinhole,
    pub eta: f64,
    /// The transport model the coefficients were fitted with (`report.json` `model`).
    pub model: dipolar_core::Model,
    /// Camera-space depth per texel, mm (0: no surface).
    pub depth_mm: Vec<f32>,
    /// World-space unit normal per texel.
    pub normal: Vec<[f32; 3]>,
    /// Fitted coefficients per texel (1/mm), meaningful where `fitted`.
    pub sigma_a: Vec<[f32; 3]>,
    pub sigma_s_prime: Vec<[f32; 3]>,
    pub fitted: Vec<bool>,
    /// The mesh, mm.
    pub mesh: Mesh,
}

/// A texel's patch of surface: its centre, normal and the surface displacement across
/// the texel along `u` and `v` on the tangent plane (mm).
#[derive(Debug, Clone, Copy)]
pub struct Texel {
    pub position_mm: DVec3,
    pub normal: DVec3,
    pub tangent_u_mm: DVec3,
    pub tangent_v_mm: DVec3,
}

impl Face {
    /// Texel grid size.
    pub fn size(&self) -> (u32, u32) {
        (self.camera.width, self.camera.height)
    }

    /// The patch of texel `i` (row-major), if it holds skin. The same construction as
    /// `gpu/shaders/irradiance.wgsl`: the pixel's ray meets the surface at the depth;
    /// its edges' rays meet the tangent plane.
    pub fn texel(&self, i: usize) -> Option<Texel> {
        let z = f64::from(self.depth_mm[i]);
        if !(z > 0.0 && z.is_finite()) {
            return None;
        }
        let w = self.camera.width as usize;
        let pixel = DVec2::new((i % w) as f64 + 0.5, (i / w) as f64 + 0.5);
        let ray = self.camera.ray(pixel);
        let forward = self.camera.world_from_view_rotation.z_axis;
        let p = self.camera.position_mm + ray * (z / ray.dot(forward));
        let n = DVec3::from(self.normal[i].map(f64::from)).normalize_or_zero();
        if n == DVec3::ZERO {
            return None;
        }
        let on = |dx: f64, dy: f64| self.camera.ray_on_plane(pixel + DVec2::new(dx, dy), p, n);
        let tangent_u = on(0.5, 0.0)? - on(-0.5, 0.0)?;
        let tangent_v = on(0.0, 0.5)? - on(0.0, -0.5)?;
        Some(Texel { position_mm: p, normal: n, tangent_u_mm: tangent_u, tangent_v_mm: tangent_v })
    }

    /// Whether texel `i` has fitted coefficients a medium can be built from.
    pub fn usable(&self, i: usize) -> bool {
        let skin = [true];
        dipolar_core::relight::TexelMaps {
            model: self.model,
            eta: self.eta,
            skin: &skin,
            fitted: &self.fitted[i..=i],
            sigma_a: &self.sigma_a[i..=i],
            sigma_s_prime: &self.sigma_s_prime[i..=i],
        }
        .usable(0)
    }

    /// The face on a texel grid `factor` times coarser (the GPU's texture resolution
    /// knob): depth and normal of the first skin texel in each block, coefficients
    /// averaged over its fitted texels; the pinhole scaled to match.
    pub fn downsampled(&self, factor: u32) -> Face {
        if factor <= 1 {
            return self.clone();
        }
        let (w, h) = self.size();
        let (nw, nh) = (w.div_ceil(factor), h.div_ceil(factor));
        let s = 1.0 / f64::from(factor);
        let camera = Pinhole {
            width: nw,
            height: nh,
            focal_px: self.camera.focal_px * s,
            centre_px: self.camera.centre_px * s,
            ..self.camera
        };
        let n = (nw * nh) as usize;
        let mut out = Face {
            camera,
            eta: self.eta,
            model: self.model,
            depth_mm: vec![0.0; n],
            normal: vec![[0.0; 3]; n],
            sigma_a: vec![[0.0; 3]; n],
            sigma_s_prime: vec![[0.0; 3]; n],
            fitted: vec![false; n],
            mesh: self.mesh.clone(),
        };
        for by in 0..nh {
            for bx in 0..nw {
                let b = (by * nw + bx) as usize;
                let (mut depth, mut normal, mut count, mut cells) = (0.0f64, DVec3::ZERO, 0u32, 0u32);
                let (mut sa, mut ss, mut fitted) = ([0.0f64; 3], [0.0f64; 3], 0u32);
                for y in by * factor..((by + 1) * factor).min(h) {
                    for x in bx * factor..((bx + 1) * factor).min(w) {
                        let i = (y * w + x) as usize;
                        cells += 1;
                        if self.depth_mm[i] > 0.0 {
                            depth += f64::from(self.depth_mm[i]);
                            normal += DVec3::from(self.normal[i].map(f64::from));
                            count += 1;
                        }
                        if self.usable(i) {
                            for c in 0..3 {
                                sa[c] += f64::from(self.sigma_a[i][c]);
                                ss[c] += f64::from(self.sigma_s_prime[i][c]);
                            }
                            fitted += 1;
                        }
                    }
                }
                // A block is skin when most of it is (its depth the mean of its skin).
                if 2 * count > cells {
                    out.depth_mm[b] = (depth / f64::from(count)) as f32;
                    out.normal[b] = normal.normalize_or_zero().as_vec3().to_array();
                }
                if fitted > 0 {
                    out.fitted[b] = true;
                    out.sigma_a[b] = sa.map(|v| (v / f64::from(fitted)) as f32);
                    out.sigma_s_prime[b] = ss.map(|v| (v / f64::from(fitted)) as f32);
                }
            }
        }
        out
    }
}

/// Reads a face directory: `report.json` (camera, eta), the maps, `face.glb`.
pub fn load(dir: &Path) -> Result<Face> {
    let report_path = dir.join("report.json");
    let text = std::fs::read_to_string(&report_path)
        .with_context(|| format!("{}: not a face directory (run `dipolar fit` first)", dir.display()))?;
    let report: serde_json::Value =
        serde_json::from_str(&text).with_context(|| format!("{}: not JSON", report_path.display()))?;
    if report["format"] != crate::fit::write::FORMAT {
        bail!(
            "{}: format {}: this build reads {}",
            report_path.display(),
            report["format"],
            crate::fit::write::FORMAT
        );
    }
    let camera: capture::Pinhole = serde_json::from_value(report["camera"].clone()).with_context(|| {
        format!(
            "{}: no camera calibration (written since this build; fit the capture again)",
            report_path.display()
        )
    })?;
    let camera = camera.pinhole();
    let eta = report["eta"]
        .as_f64()
        .filter(|e| dipolar_core::fresnel::eta_is_valid(*e))
        .with_context(|| format!("{}: no valid eta (fit the capture again)", report_path.display()))?;
    let kind = match report["model"].as_str() {
        None => crate::model::ModelKind::Dipole, // written before models were recorded
        Some(name) => crate::model::ModelKind::from_name(name).with_context(|| {
            format!("{}: model {name:?}: expected \"dipole\" or \"mc\"", report_path.display())
        })?,
    };
    let model = crate::model::resolve(kind, eta, &())?;
    let (w, h) = (camera.width, camera.height);
    let map = |name: &str, channels: &[&str]| -> Result<Vec<Vec<f32>>> {
        let path = dir.join("maps").join(format!("{name}.exr"));
        // The report vouches for each map: a file changed since the fit is refused.
        if let Some(want) = report["maps"][name]["sha256"].as_str() {
            let bytes = std::fs::read(&path).with_context(|| format!("reading {}", path.display()))?;
            if crate::files::sha256_hex(&bytes) != want {
                bail!(
                    "{}: changed since the fit (checksum differs from report.json); fit again",
                    path.display()
                );
            }
        }
        let img: FloatImage = read_exr(&path)?;
        if (img.width, img.height) != (w, h) {
            bail!("{}: {}x{}, but the camera has {w}x{h}", path.display(), img.width, img.height);
        }
        channels
            .iter()
            .map(|c| {
                img.channel(c)
                    .map(<[f32]>::to_vec)
                    .with_context(|| format!("{}: no channel {c}", path.display()))
            })
            .collect()
    };
    let rgb = |name: &str| -> Result<Vec<[f32; 3]>> {
        let c = map(name, &["R", "G", "B"])?;
        Ok((0..c[0].len()).map(|i| [c[0][i], c[1][i], c[2][i]]).collect())
    };
    let sanitise = |v: f32| if v.is_finite() { v } else { 0.0 };
    let depth_mm: Vec<f32> = map("depth", &["Y"])?.remove(0).into_iter().map(sanitise).collect();
    let mask = map("mask", &["Y"])?.remove(0);
    let (sigma_a, sigma_s_prime) = (rgb("sigma_a")?, rgb("sigma_s_prime")?);
    let valid = |c: &[f32; 3]| c.iter().all(|v| v.is_finite() && *v > 0.0);
    let fitted: Vec<bool> =
        (0..mask.len()).map(|i| mask[i] == 0.0 && valid(&sigma_a[i]) && valid(&sigma_s_prime[i])).collect();
    let mesh = load_mesh(&dir.join("face.glb"))?;
    Ok(Face { camera, eta, model, depth_mm, normal: rgb("normal")?, sigma_a, sigma_s_prime, fitted, mesh })
}

/// The mesh of a face's `face.glb`, read by the face format's own reader (the viewer's).
fn load_mesh(path: &Path) -> Result<Mesh> {
    let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    let m = dipolar_face::bundle::parse_mesh(&bytes).with_context(|| format!("{}", path.display()))?;
    let f64s = |v: &[f32; 3]| DVec3::from(v.map(f64::from));
    let mut mesh = Mesh {
        positions: m.positions_mm.iter().map(f64s).collect(),
        normals: if m.normals.is_empty() {
            vec![DVec3::ZERO; m.positions_mm.len()]
        } else {
            m.normals.iter().map(f64s).collect()
        },
        uvs: m.uvs.iter().map(|uv| uv.map(f64::from)).collect(),
        triangles: m.indices.chunks_exact(3).map(|t| [t[0], t[1], t[2]]).collect(),
    };
    mesh.fill_missing_normals();
    Ok(mesh)
}

/// A face as a perfect fit of the built-in head would give, seen by the default scene's
/// camera at `width x height`: the female cheek preset everywhere but the lips (male
/// lips), depth and normals from the mesh, texture coordinates addressing the camera's
/// pixels as in `face.glb`. For tests and the report (no files, no fit).
pub fn builtin_face(width: u32, height: u32) -> Result<Face> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/scenes");
    let text = std::fs::read_to_string(dir.join("default.toml"))?;
    let text = text.replace("resolution = [640, 480]", &format!("resolution = [{width}, {height}]"));
    let scene = crate::scene::parse(&text, &dir.join("default.toml"))?;
    let mesh = scene.load_mesh()?;
    let camera = scene.scene.camera.view().pinhole();
    let raster = crate::scene::raster::Raster::render(&mesh, &camera);
    let preset = |name: &str| dipolar_core::presets::preset(name).context("a built-in preset");
    let (cheek, lips) = (preset("female-cheek")?, preset("male-lips")?);
    let n = (width * height) as usize;
    let mut face = Face {
        camera,
        eta: 1.3,
        model: dipolar_core::Model::Dipole,
        depth_mm: vec![0.0; n],
        normal: vec![[0.0; 3]; n],
        sigma_a: vec![[0.0; 3]; n],
        sigma_s_prime: vec![[0.0; 3]; n],
        fitted: vec![false; n],
        mesh: Mesh::default(),
    };
    for i in 0..n {
        let Some(s) = raster.surface(&mesh, i as u32 % width, i as u32 / width) else { continue };
        face.depth_mm[i] = camera.view_from_world(s.position_mm).z as f32;
        face.normal[i] = s.normal.as_vec3().to_array();
        let p = s.position_mm;
        let on_lips = p.y < -45.0 && p.y > -75.0 && p.x.abs() < 28.0;
        let skin = if on_lips { lips } else { cheek };
        face.sigma_a[i] = skin.sigma_a.map(|v| v as f32);
        face.sigma_s_prime[i] = skin.sigma_s_prime.map(|v| v as f32);
        face.fitted[i] = true;
    }
    face.mesh = with_camera_uvs(mesh, &camera);
    Ok(face)
}

/// `mesh` with texture coordinates addressing `camera`'s pixels, as in `face.glb`
/// (for meshes of the whole head: only what the camera sees maps correctly).
pub fn with_camera_uvs(mut mesh: Mesh, camera: &Pinhole) -> Mesh {
    let (w, h) = (f64::from(camera.width), f64::from(camera.height));
    for (uv, p) in mesh.uvs.iter_mut().zip(&mesh.positions) {
        let px = camera.project(*p).unwrap_or_default();
        *uv = [px.x / w, px.y / h];
    }
    mesh
}
