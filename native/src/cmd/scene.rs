//! `dipolar scene`: check a scene file and say what it will simulate.

use crate::scene::{self, MeshSource, SkinSource};
use crate::sim::emission::Emission;
use anyhow::Result;
use glam::DVec3;
use std::path::PathBuf;
use std::process::ExitCode;

/// Check a scene file (dipolar-scene/1) and summarise the rig, the skin and the
/// effects it declares: what `dipolar simulate` will compute.
#[derive(clap::Args, Debug)]
#[command(
    after_help = "Examples:\n  dipolar scene examples/scenes/default.toml\n  dipolar scene examples/scenes/flat-slab.toml --json\n  dipolar scene examples/scenes/default.toml --rig rig.json"
)]
pub struct Args {
    /// The scene file (TOML, see docs/scene-format.md).
    scene: PathBuf,
    /// Print JSON instead of text.
    #[arg(long)]
    json: bool,
    /// Also write the scene's mesh (in mm) as a Wavefront OBJ file, to look at it in
    /// any 3-D viewer.
    #[arg(long, value_name = "FILE")]
    mesh_obj: Option<PathBuf>,
    /// Also write what the camera records under the fully lit pattern as an RGB PNG:
    /// direct light from the projector (falloff, shadows and black level as declared),
    /// reflected with each point's Rd per channel, through the camera model (noise and
    /// saturation as declared), shown with a 2.2 gamma. No subsurface transport: a
    /// preview of the rig.
    #[arg(long, value_name = "FILE")]
    camera_png: Option<PathBuf>,
    /// Also write the scene's rig as a rig file (dipolar-rig/4 JSON: camera and
    /// projector calibration, reflectance standard), for `dipolar capture --rig`.
    #[arg(long, value_name = "FILE")]
    rig: Option<PathBuf>,
}

pub fn run(args: &Args) -> Result<ExitCode> {
    let loaded = scene::load(&args.scene)?;
    let s = &loaded.scene;
    let mesh = loaded.load_mesh()?;
    if let Some(path) = &args.mesh_obj {
        crate::files::write_atomic(path, obj_text(&mesh).as_bytes())?;
    }
    if let Some(path) = &args.rig {
        let rig = crate::capture::rig::Rig::of_scene(&loaded);
        let json = serde_json::to_string_pretty(&rig)?;
        crate::files::write_atomic(path, format!("{json}\n").as_bytes())?;
    }
    if let Some(path) = &args.camera_png {
        crate::files::write_atomic(path, &camera_preview_png(&loaded, &mesh)?)?;
    }
    let (lo, hi) = mesh.bounds();
    let size = hi - lo;
    let (cam_d, cam_px) = s.camera.view().distance_and_pixel_mm();
    let (proj_d, proj_px) = s.projector.view().distance_and_pixel_mm();
    let sequence = loaded.sequence();
    let patterns = sequence.images().len();
    let frames = patterns * s.capture.exposures.len();
    let mesh_name = match &loaded.mesh {
        MeshSource::BuiltinHead => "built-in head".to_string(),
        MeshSource::BuiltinPlane => "built-in plane".to_string(),
        MeshSource::File(p) => p.display().to_string(),
    };
    let skin = match &loaded.skin {
        SkinSource::Regions(subject) => {
            format!("{subject:?} Table 2 regions over the face-wide mean").to_lowercase()
        }
        SkinSource::Uniform(p) => format!("uniform {} ({})", p.name, p.source),
        SkinSource::Maps(_) => "coefficient maps in UV space".to_string(),
    };
    let (on, off): (Vec<_>, Vec<_>) = s.effects.list().into_iter().partition(|(_, on)| *on);
    fn names(v: &[(&'static str, bool)]) -> Vec<&'static str> {
        v.iter().map(|(n, _)| *n).collect()
    }
    let period_mm = f64::from(loaded.stripes.period_px()) * proj_px;
    let regions = loaded.region_areas(&mesh);
    let region_text: Vec<String> = regions.iter().map(|(r, a)| format!("{r} {:.1} %", 100.0 * a)).collect();
    if args.json {
        let v = serde_json::json!({
            "scene": args.scene.display().to_string(),
            "name": s.name,
            "mesh": {"source": mesh_name, "vertices": mesh.positions.len(), "triangles": mesh.triangles.len(),
                     "size_mm": [size.x, size.y, size.z]},
            "skin": skin,
            "region_area_fraction": regions.iter().map(|(r, a)| (r.to_string(), *a)).collect::<std::collections::BTreeMap<_, _>>(),
            "camera": {"resolution": s.camera.resolution, "pixel_mm": cam_px, "distance_mm": cam_d},
            "projector": {"resolution": s.projector.resolution, "pixel_mm": proj_px, "distance_mm": proj_d,
                          "stripe_period_mm": period_mm},
            "patterns": patterns,
            "frames": frames,
            "effects_on": names(&on),
            "effects_off": names(&off),
        });
        outln!("{v}");
    } else {
        outln!(
            "scene     {} {}",
            args.scene.display(),
            s.name.as_deref().map(|n| format!("({n})")).unwrap_or_default()
        );
        outln!(
            "mesh      {mesh_name}: {} vertices, {} triangles, {:.0} x {:.0} x {:.0} mm",
            mesh.positions.len(),
            mesh.triangles.len(),
            size.x,
            size.y,
            size.z
        );
        outln!("skin      {skin}, eta {}", s.skin.eta);
        if !region_text.is_empty() {
            outln!("regions   of the surface: {}", region_text.join(", "));
        }
        if let SkinSource::Regions(subject) = loaded.skin {
            for (region, centre) in scene::regions::CENTRES {
                if !regions.iter().any(|(r, _)| *r == region) {
                    continue;
                }
                let (sa, ss) = scene::regions::coefficients(subject, DVec3::from(centre));
                let ld: Vec<String> = (0..3)
                    .map(|c| {
                        dipolar_core::Medium::from_coefficients(sa[c], ss[c], s.skin.eta)
                            .map_or("-".into(), |m| format!("{:.3}", m.ld_mm()))
                    })
                    .collect();
                outln!(
                    "          {region:<9} sigma_a {sa:.4?} /mm, sigma_s' {ss:.4?} /mm, ld {} mm",
                    ld.join(", ")
                );
            }
        }
        outln!(
            "camera    {}x{}, {} bit, {:.3} mm per pixel at {:.0} mm",
            s.camera.resolution[0],
            s.camera.resolution[1],
            s.camera.bit_depth,
            cam_px,
            cam_d
        );
        outln!(
            "projector {}x{}, {:.3} mm per pixel at {:.0} mm: stripe period {} px = {:.1} mm",
            s.projector.resolution[0],
            s.projector.resolution[1],
            proj_px,
            proj_d,
            loaded.stripes.period_px(),
            period_mm
        );
        outln!("sequence  {patterns} patterns x {} exposures = {frames} frames", s.capture.exposures.len());
        outln!("effects   on: {}", if on.is_empty() { "none".into() } else { names(&on).join(", ") });
        outln!("          off: {}", if off.is_empty() { "none".into() } else { names(&off).join(", ") });
    }
    Ok(ExitCode::SUCCESS)
}

/// The mesh as Wavefront OBJ text (positions, UVs, normals; 1-based indices).
fn obj_text(mesh: &scene::head::Mesh) -> String {
    use std::fmt::Write;
    let mut s = String::from("# dipolar scene mesh, millimetres\n");
    for p in &mesh.positions {
        let _ = writeln!(s, "v {} {} {}", p.x, p.y, p.z);
    }
    for uv in &mesh.uvs {
        // OBJ's v runs up, glTF's down.
        let _ = writeln!(s, "vt {} {}", uv[0], 1.0 - uv[1]);
    }
    for n in &mesh.normals {
        let _ = writeln!(s, "vn {} {} {}", n.x, n.y, n.z);
    }
    for t in &mesh.triangles {
        let [a, b, c] = t.map(|i| i + 1);
        let _ = writeln!(s, "f {a}/{a}/{a} {b}/{b}/{b} {c}/{c}/{c}");
    }
    s
}

/// The camera's frame under the fully lit pattern at the first exposure (see
/// `Args::camera_png`), as RGB: the simulator's direct irradiance, reflected where it
/// enters with each point's total diffuse reflectance `Rd` per channel (subsurface
/// transport left out: a preview of the rig), through the camera model with the noise
/// and saturation the scene declares.
fn camera_preview_png(loaded: &scene::LoadedScene, mesh: &scene::head::Mesh) -> Result<Vec<u8>> {
    use crate::sim::camera::{Counters as CameraCounters, expose};
    use crate::sim::irradiance::{Counters, direct_irradiance};
    use crate::sim::skin::coefficients_at;
    use dipolar_core::sequence::PatternImage;
    use image::ImageEncoder;
    let s = &loaded.scene;
    let e = direct_irradiance(
        loaded,
        mesh,
        &[PatternImage::FullyLit],
        &Emission::new(loaded, &[PatternImage::FullyLit]),
        2,
        &Counters::default(),
    );
    let full = e.of(PatternImage::FullyLit).unwrap_or_default();
    let (lo, hi) = mesh.bounds();
    let frame = loaded.region_frame(lo, hi);
    let mut radiance = [vec![0.0; full.len()], vec![0.0; full.len()], vec![0.0; full.len()]];
    for (i, irradiance) in full.iter().enumerate() {
        let Some(p) = e.seen.surface(mesh, i as u32 % e.width, i as u32 / e.width) else { continue };
        let (sa, ss) = coefficients_at(loaded, frame, p.position_mm, p.uv);
        for c in 0..3 {
            let rd =
                dipolar_core::Medium::from_coefficients(sa[c], ss[c], s.skin.eta).map_or(0.0, |m| m.rd());
            radiance[c][i] = rd * irradiance;
        }
    }
    let exposure = s.capture.exposures[0];
    let channels =
        radiance.map(|r| expose(&r, exposure, &s.camera, &s.effects, 1, &CameraCounters::default()));
    let pixels: Vec<u8> = (0..full.len())
        // Displayed with a 2.2 gamma: the frame itself is linear.
        .flat_map(|i| {
            channels.iter().map(move |ch| (255.0 * ch[i].clamp(0.0, 1.0).powf(1.0 / 2.2)).round() as u8)
        })
        .collect();
    let mut png = Vec::new();
    image::codecs::png::PngEncoder::new(&mut png).write_image(
        &pixels,
        e.width,
        e.height,
        image::ExtendedColorType::Rgb8,
    )?;
    Ok(png)
}
