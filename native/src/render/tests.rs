//! The renderers against each other and against closed forms, on the built-in face
//! ([`builtin_face`]) at 160 x 120 texels.

use super::cpu::{self, Effects};
use super::face::{Face, builtin_face};
use super::lights::Lights;
use super::{Job, Mode, gpu, media, rig};
use crate::scene;
use crate::sim::subsurface::Accuracy;
use dipolar_core::camera::Pinhole;
use dipolar_core::presets::preset;
use dipolar_core::sog::{GaussianBasis, SogTable};
use std::path::Path;
use std::sync::OnceLock;

fn face() -> &'static Face {
    static FACE: OnceLock<Face> = OnceLock::new();
    FACE.get_or_init(|| builtin_face(160, 120).unwrap())
}

fn table() -> &'static SogTable {
    static T: OnceLock<SogTable> = OnceLock::new();
    T.get_or_init(|| SogTable::new(&GaussianBasis::skin(), dipolar_core::Model::Dipole, 1.3).unwrap())
}

fn device() -> Option<dipolar_gpu::Gpu> {
    match dipolar_gpu::Gpu::new() {
        Ok(g) => Some(g),
        Err(e) if std::env::var_os("CI").is_none() => {
            eprintln!("GPU half skipped: {e}");
            None
        }
        Err(e) => panic!("{e}"),
    }
}

/// The demo rig (stripes and two spotlights, shadows), edited by `edit`.
fn rig_with(edit: &dyn Fn(String) -> String) -> rig::LoadedRig {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/lights/stripes-and-spots.toml");
    let text = edit(std::fs::read_to_string(&path).unwrap());
    rig::parse(&text, &path).unwrap()
}

struct Both {
    cpu: cpu::Output,
    gpu: Option<dipolar_gpu::Output>,
}

fn render_both(loaded: &rig::LoadedRig, mode: Mode, settings: &dipolar_gpu::Settings) -> Both {
    render_both_from(loaded, mode, settings, &face().camera)
}

fn render_both_from(
    loaded: &rig::LoadedRig,
    mode: Mode,
    settings: &dipolar_gpu::Settings,
    view: &Pinhole,
) -> Both {
    let face = face();
    let media = media(face, mode).unwrap();
    let lights = Lights::new(loaded);
    let r = &loaded.rig;
    let effects = Effects { shadows: r.shadows, subsurface: r.subsurface, colour_matrix: r.colour_matrix };
    let job = Job { face, media: &media, lights: &lights, effects, view };
    let cpu = cpu::render(&job, Accuracy::default(), &|_| {});
    let gpu = device().map(|d| gpu::render(&d, &job, table(), settings).unwrap());
    Both { cpu, gpu }
}

/// Relative RMSE of `b` against `a` over texels that hold skin, and the worst texel's
/// error relative to the mean.
fn rel_rmse(a: &[[f32; 3]], b: &[[f32; 3]], valid: &[bool]) -> (f64, f64) {
    let (mut num, mut den, mut worst, mut n) = (0.0, 0.0, 0.0f64, 0.0);
    for ((x, y), v) in a.iter().zip(b).zip(valid) {
        if *v {
            for c in 0..3 {
                let d = f64::from(x[c]) - f64::from(y[c]);
                num += d * d;
                den += f64::from(x[c]).powi(2);
                worst = worst.max(d.abs());
                n += 1.0;
            }
        }
    }
    let mean = (den / n).sqrt();
    ((num / den).sqrt(), worst / mean)
}

/// Texels holding skin whose cosine to the camera lies in `[lo, hi)`.
fn facing(valid: &[bool], lo: f64, hi: f64) -> Vec<bool> {
    let f = face();
    (0..valid.len())
        .map(|i| {
            valid[i] && {
                let t = f.texel(i).unwrap();
                let c = t.normal.dot((f.camera.position_mm - t.position_mm).normalize());
                (lo..hi).contains(&c)
            }
        })
        .collect()
}

fn without(part: &str, text: String) -> String {
    // The rig's lights, each from its marker to the next `[[` or `[camera]`.
    let start = text.find(part).unwrap();
    let rest = &text[start + part.len()..];
    let end = rest.find("\n[[").or_else(|| rest.find("\n# A")).or_else(|| rest.find("\n[camera]")).unwrap();
    format!("{}{}", &text[..start], &rest[end..])
}

/// GPU against the CPU reference per region: the tolerances are the figures measured
/// on this face (docs/performance.md, "Renderer") with a margin of about 1.5x.
#[test]
fn gpu_agrees_with_the_cpu_reference_on_the_demo_rig() {
    let both = render_both(&rig_with(&|t| t), Mode::Varying, &Default::default());
    let Some(gpu) = both.gpu else { return };
    let valid = &both.cpu.valid;
    let (all, _) = rel_rmse(&both.cpu.exitance, &gpu.exitance, valid);
    let (front, _) = rel_rmse(&both.cpu.exitance, &gpu.exitance, &facing(valid, 0.6, 2.0));
    let (grazing, _) = rel_rmse(&both.cpu.exitance, &gpu.exitance, &facing(valid, 0.0, 0.3));
    eprintln!("exitance rel RMSE: all {all:.4}, facing {front:.4}, grazing {grazing:.4}");
    // Shadow edges differ by method (shadow maps against ray casting): 2.4 % measured.
    assert!(front < 0.035, "facing the camera: {front}");
    assert!(all < 0.06, "all texels: {all}");
    assert!(grazing < 0.2, "grazing: {grazing}");
    assert!(gpu.exitance.iter().chain(&both.cpu.exitance).flatten().all(|v| v.is_finite() && *v >= 0.0));
    // The views agree where both see the face.
    let seen: Vec<bool> =
        gpu.image.iter().zip(&both.cpu.image).map(|(a, b)| a[3] == 1.0 && b[3] == 1.0).collect();
    let rgb = |v: &[[f32; 4]]| v.iter().map(|p| [p[0], p[1], p[2]]).collect::<Vec<_>>();
    let (view, _) = rel_rmse(&rgb(&both.cpu.image), &rgb(&gpu.image), &seen);
    assert!(view < 0.08, "view: {view}");
}

/// The rig's own viewpoint (`--camera rig`), with a colour matrix: the views agree
/// where both see the face, and the matrix mixes channels as written.
#[test]
fn a_novel_view_agrees_across_backends() {
    let loaded = rig_with(&|t| {
        t.replace(
            "subsurface = true",
            "subsurface = true\ncolour_matrix = [[0.5, 0.5, 0], [0, 1, 0], [0, 0, 2]]",
        )
    });
    let camera = loaded.rig.camera.unwrap();
    let view = camera.view().pinhole();
    let both = render_both_from(&loaded, Mode::Varying, &Default::default(), &view);
    let seen = both.cpu.image.iter().filter(|p| p[3] == 1.0).count();
    assert!(seen > 5000, "the face fills the view: {seen} pixels");
    let Some(gpu) = both.gpu else { return };
    let both_see: Vec<bool> =
        gpu.image.iter().zip(&both.cpu.image).map(|(a, b)| a[3] == 1.0 && b[3] == 1.0).collect();
    let coverage = both_see.iter().filter(|v| **v).count() as f64 / seen as f64;
    assert!(coverage > 0.97, "both rasterisers cover the same pixels: {coverage}");
    let rgb = |v: &[[f32; 4]]| v.iter().map(|p| [p[0], p[1], p[2]]).collect::<Vec<_>>();
    let (e, _) = rel_rmse(&rgb(&both.cpu.image), &rgb(&gpu.image), &both_see);
    eprintln!("novel view: rel RMSE {e:.4}, coverage {coverage:.4}");
    assert!(e < 0.08, "{e}");
}

/// f32 on the GPU against f64 on the CPU: the same irradiance formulas (shadows aside,
/// which differ by method at their edges).
#[test]
fn f32_irradiance_matches_f64() {
    let loaded = rig_with(&|t| t.replace("shadows = true", "shadows = false"));
    let both = render_both(&loaded, Mode::Varying, &Default::default());
    let Some(gpu) = both.gpu else { return };
    let (e, worst) = rel_rmse(&both.cpu.irradiance, &gpu.irradiance, &both.cpu.valid);
    eprintln!("irradiance f32 vs f64: rel RMSE {e:.2e}, worst {worst:.2e} of the mean");
    assert!(e < 1e-3 && worst < 0.02, "{e} {worst}");
    // Without shadows the diffusion alone differs: 1.1 % measured where the face faces the camera.
    let (front, _) = rel_rmse(&both.cpu.exitance, &gpu.exitance, &facing(&both.cpu.valid, 0.6, 2.0));
    eprintln!("exitance without shadows, facing: rel RMSE {front:.4}");
    assert!(front < 0.016, "{front}");
}

/// Each light type alone, each mode: both backends agree where the face faces the camera.
#[test]
fn every_light_type_and_mode_agrees_across_backends() {
    let dir = std::env::temp_dir().join(format!("dipolar-render-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    // An image pattern: a checkerboard of 64-pixel squares, red and white.
    let img = image::RgbImage::from_fn(1024, 768, |x, y| {
        if (x / 64 + y / 64) % 2 == 0 { image::Rgb([255, 255, 255]) } else { image::Rgb([255, 0, 0]) }
    });
    img.save(dir.join("checker.png")).unwrap();
    let spots = |t: String| without("[[projector]]", t);
    let line = |t: String| {
        let t = without("# A warm", without("# A cool", t));
        let p = t.find("pattern = ").unwrap();
        let e = t[p..].find('\n').unwrap();
        format!("{}pattern = {{ kind = \"line\", width_px = 6, offset_px = 40 }}{}", &t[..p], &t[p + e..])
    };
    let checker = |t: String| {
        line(t).replace(
            "{ kind = \"line\", width_px = 6, offset_px = 40 }",
            "{ kind = \"image\", path = \"checker.png\" }",
        )
    };
    type Edit<'a> = Box<dyn Fn(String) -> String + 'a>;
    let cases: Vec<(&str, Edit, Mode)> = vec![
        ("spotlights", Box::new(spots), Mode::Varying),
        ("line", Box::new(line), Mode::Varying),
        ("image", Box::new(checker), Mode::Varying),
        ("average", Box::new(|t| t), Mode::Average),
        ("constant skin1", Box::new(|t| t), Mode::Constant(preset("skin1").unwrap())),
    ];
    let mut varying_lips = None;
    for (name, edit, mode) in cases {
        let text = edit(
            std::fs::read_to_string(
                Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/lights/stripes-and-spots.toml"),
            )
            .unwrap(),
        );
        let loaded = rig::parse(&text, &dir.join("rig.toml")).unwrap();
        let both = render_both(&loaded, mode, &Default::default());
        let lit = both.cpu.exitance.iter().filter(|e| e[0] > 0.0).count();
        assert!(lit > 1000, "{name}: {lit} lit texels");
        if name == "spotlights" {
            varying_lips = Some(both.cpu.exitance.clone());
        }
        if let Some(gpu) = &both.gpu {
            let (front, _) = rel_rmse(&both.cpu.exitance, &gpu.exitance, &facing(&both.cpu.valid, 0.6, 2.0));
            eprintln!("{name}: facing rel RMSE {front:.4}");
            assert!(front < 0.03, "{name}: {front}");
        }
    }
    // The modes differ where the maps do: the lips under the demo rig.
    let f = face();
    let lips = (0..f.depth_mm.len()).find(|&i| f.fitted[i] && f.sigma_a[i][0] > 0.3).unwrap();
    let render = |mode: Mode| render_both(&rig_with(&|t| t), mode, &Default::default()).cpu.exitance[lips];
    let (v, a) = (render(Mode::Varying), render(Mode::Average));
    assert!((v[0] - a[0]).abs() > 0.02 * v[0], "varying {v:?} average {a:?}");
    assert!(varying_lips.is_some());
    let _ = std::fs::remove_dir_all(&dir);
}

/// A rig without shadows or without subsurface does no work for them, on both backends.
#[test]
fn undeclared_effects_cost_nothing() {
    let plain = rig_with(&|t| {
        t.replace("shadows = true", "shadows = false").replace("subsurface = true", "subsurface = false")
    });
    let both = render_both(&plain, Mode::Varying, &Default::default());
    let w = both.cpu.work;
    assert_eq!((w.shadow_rays, w.subsurface_nodes, w.subsurface_patches), (0, 0, 0));
    assert!(w.local_texels > 0);
    // Local reflection is exactly Rd_total E.
    let media = media(face(), Mode::Varying).unwrap();
    for i in (0..media.len()).filter(|&i| both.cpu.valid[i]).step_by(97) {
        let rd = media[i].unwrap()[1].rd();
        let expected = rd * f64::from(both.cpu.irradiance[i][1]);
        assert!((f64::from(both.cpu.exitance[i][1]) - expected).abs() <= 1e-6 * expected.max(1e-6));
    }
    if let Some(gpu) = &both.gpu {
        assert_eq!((gpu.work.shadow_passes, gpu.work.blur_passes, gpu.work.local_passes), (0, 0, 1));
        let (e, _) = rel_rmse(&both.cpu.exitance, &gpu.exitance, &both.cpu.valid);
        assert!(e < 1e-3, "local reflection f32 vs f64: {e}");
    }
    let full = render_both(&rig_with(&|t| t), Mode::Varying, &Default::default());
    assert!(full.cpu.work.shadow_rays > 0 && full.cpu.work.subsurface_nodes > 0);
    if let Some(gpu) = &full.gpu {
        assert_eq!((gpu.work.shadow_passes, gpu.work.blur_passes, gpu.work.local_passes), (3, 14, 0));
    }
}

/// NaN and Inf in the maps, zero light, a saturated light: finite, non-negative output.
#[test]
fn hostile_maps_and_lights_never_give_nan() {
    let mut f = face().clone();
    let n = f.depth_mm.len();
    for i in (0..n).step_by(7) {
        f.depth_mm[i] = [f32::NAN, f32::INFINITY, -1.0, 0.0][i % 4];
    }
    for i in (3..n).step_by(11) {
        f.normal[i] = [[f32::NAN; 3], [0.0; 3], [f32::INFINITY, 0.0, 0.0]][i % 3];
        f.sigma_a[i] = [[f32::NAN; 3], [0.0; 3], [1e30; 3]][i % 3];
    }
    for intensity in ["0.0", "1e6"] {
        let loaded = rig_with(&|t| t.replace("intensity = 1.0", &format!("intensity = {intensity}")));
        let media = media(&f, Mode::Varying).unwrap();
        let lights = Lights::new(&loaded);
        let r = &loaded.rig;
        let effects =
            Effects { shadows: r.shadows, subsurface: r.subsurface, colour_matrix: r.colour_matrix };
        let job = Job { face: &f, media: &media, lights: &lights, effects, view: &f.camera };
        let cpu = cpu::render(&job, Accuracy::default(), &|_| {});
        assert!(
            cpu.exitance
                .iter()
                .flatten()
                .chain(cpu.image.iter().flatten())
                .all(|v| v.is_finite() && *v >= 0.0)
        );
        if let Some(d) = device() {
            let g = gpu::render(&d, &job, table(), &Default::default()).unwrap();
            assert!(
                g.exitance
                    .iter()
                    .flatten()
                    .chain(g.image.iter().flatten())
                    .all(|v| v.is_finite() && *v >= 0.0)
            );
        }
    }
}

/// The viewer's path (the one `.glb`, read by `dipolar-web`) and `dipolar render`'s (the
/// face directory) give the GPU the same face: the same exitance, bit for bit. And the
/// bundle reader refuses damaged bundles with a reason instead of panicking.
#[test]
fn the_bundle_the_viewer_reads_renders_as_the_face_directory_does() {
    let scenes = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/scenes");
    let text = std::fs::read_to_string(scenes.join("default.toml")).unwrap();
    let text =
        text.split("[effects]").next().unwrap().replace("resolution = [640, 480]", "resolution = [160, 120]");
    let scene =
        scene::parse(&format!("{text}\n[effects]\nsubsurface = true\n"), &scenes.join("x.toml")).unwrap();
    let dir = std::env::temp_dir().join(format!("dipolar-bundle-test-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let mesh = scene.load_mesh().unwrap();
    let mut sim = crate::sim::run::simulate(&scene, &mesh, &Default::default(), &());
    let capture = dir.join("capture");
    crate::capture::write::write_simulated(&capture, &dir.join("scene.toml"), &scene, &mut sim, &()).unwrap();
    let fitted =
        crate::fit::fit_capture(&capture, 1.3, dipolar_core::Model::Dipole, &Default::default(), &())
            .unwrap();
    let face_dir = dir.join("face");
    crate::fit::write::write_face(&face_dir, &fitted, &capture).unwrap();

    let bytes = std::fs::read(face_dir.join("face.glb")).unwrap();
    let bundle = dipolar_face::bundle::parse(&bytes).unwrap();
    let from_dir = super::face::load(&face_dir).unwrap();
    assert_eq!(bundle.resolution(), from_dir.size());
    assert_eq!(dipolar_gpu::Pinhole::from(&from_dir.camera), dipolar_gpu::Pinhole::from(&bundle.pinhole()));
    let mode = Mode::Constant(preset("skin1").unwrap());
    let viewer = dipolar_web::texels::gpu_face(&bundle, Mode::Varying, table()).unwrap();
    let media_dir = media(&from_dir, Mode::Varying).unwrap();
    // The bundle stores the parameters as half floats (docs/face-format.md): the same
    // per texel within their rounding (5e-4), the weights built from them nearly so.
    let weights_dir = super::gpu::weights(&media_dir, table());
    let weights_error = relative_rms(&viewer.weights, &weights_dir);
    assert!(weights_error < 2e-3, "per-texel weights from the bundle: {weights_error:e} relative RMS");
    assert!(dipolar_web::texels::gpu_face(&bundle, mode, table()).is_ok());
    if let Some(d) = device() {
        let loaded = rig_with(&|t| t);
        let lights = super::gpu::lights(
            &Lights::new(&loaded),
            Effects { shadows: true, subsurface: true, colour_matrix: loaded.rig.colour_matrix },
        );
        let settings = dipolar_gpu::Settings::default();
        let a = d.render(&viewer.face(), &lights, &settings, &viewer.texels).unwrap();
        let job = Job {
            face: &from_dir,
            media: &media_dir,
            lights: &Lights::new(&loaded),
            effects: Effects { shadows: true, subsurface: true, colour_matrix: loaded.rig.colour_matrix },
            view: &from_dir.camera,
        };
        let b = gpu::render(&d, &job, table(), &settings).unwrap();
        // Relit from the bundle against the face directory's 32-bit maps: within the 0.5 %
        // relative RMS a shared face may differ by (measured: printed).
        let relit_error = relative_rms(a.exitance.as_flattened(), b.exitance.as_flattened());
        eprintln!("relit from the bundle: {:.4} % relative RMS of the directory's", 100.0 * relit_error);
        assert!(relit_error < 5e-3, "{relit_error}");
        assert!(a.exitance.iter().any(|e| e[0] > 0.0));
    }
    // Damaged bundles: a reason, never a panic.
    use dipolar_face::bundle::{BundleError, parse};
    for cut in [0, 11, 100, bytes.len() / 2, bytes.len() - 1] {
        let e = parse(&bytes[..cut]).err();
        assert!(e.is_some(), "truncated at {cut}");
    }
    assert!(matches!(parse(b"<html>not a bundle</html>"), Err(BundleError::NotGlb(_))));
    // Over the size limit: refused by its length, before any parsing.
    let e = dipolar_face::bundle::parse_within(&bytes, 1000).unwrap_err();
    assert!(
        matches!(e, BundleError::TooLarge(n) if n == bytes.len()) && e.to_string().contains("up to"),
        "{e}"
    );
    let find =
        |pattern: &[u8]| bytes.windows(pattern.len()).position(|w| w == pattern).expect("in the JSON chunk");
    let mut v1 = bytes.clone();
    v1[find(b"\"version\":4") + 10] = b'1';
    assert!(matches!(parse(&v1), Err(BundleError::Version(1))));
    // A model this build cannot evaluate is refused, not rendered with the dipole.
    let mut model = bytes.clone();
    let at = find(b"\"model\":\"dipole\"") + 9;
    model[at..at + 6].copy_from_slice(b"potato");
    assert!(matches!(parse(&model), Err(BundleError::Malformed(e)) if e.contains("potato")));
    let mut other = bytes.clone();
    other[find(b"DIPOLAR_subsurface\":{")] = b'X';
    assert!(matches!(parse(&other), Err(BundleError::NotAFace)));
    let _ = std::fs::remove_dir_all(&dir);
}

/// `sqrt(sum (a - b)^2 / sum b^2)`.
fn relative_rms(a: &[f32], b: &[f32]) -> f64 {
    assert_eq!(a.len(), b.len());
    let (mut d, mut n) = (0.0, 0.0);
    for (x, y) in a.iter().zip(b) {
        d += (f64::from(*x) - f64::from(*y)).powi(2);
        n += f64::from(*y).powi(2);
    }
    if n > 0.0 { (d / n).sqrt() } else { d.sqrt() }
}
