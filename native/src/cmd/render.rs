//! `dipolar render`: a fitted face under a light rig, on the CPU reference or the GPU.

use crate::files::write_atomic;
use crate::imageio::exr_bytes;
use crate::progress::Bars;
use crate::progress::Progress;
use crate::render::cpu::{self, Effects};
use crate::render::lights::Lights;
use crate::render::{Job, Mode, face, gpu, media, rig};
use crate::sim::subsurface::Accuracy;
use anyhow::{Context, Result, bail};
use dipolar_core::sog::{GaussianBasis, SogTable};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

/// Relight a fitted face under a light rig (docs/lights-format.md), or as the web viewer
/// shows a share link (--view), and write the image.
///
/// The rig declares projectors (stripes, a single line, or an image), spotlights, an
/// ambient term, and whether shadows and subsurface scattering are computed; nothing
/// undeclared is computed. Two renderers: `cpu`, the f64 reference (the simulator's
/// subsurface integral over 3-D distances with each texel's own parameters; slow), and
/// `gpu` (wgpu; texture-space sum-of-Gaussians blurs, the same WGSL as the web viewer;
/// runs on Mesa's lavapipe without a GPU).
///
/// Output: `.exr` (linear RGB and coverage A, irradiance units: 1 = a white diffuser
/// facing a light of intensity 1 at its reference distance) or `.png` (sRGB, 8 bit,
/// scaled by --exposure).
#[derive(clap::Args, Debug)]
#[command(after_help = "Examples:\n  \
    dipolar render face --lights examples/lights/stripes-and-spots.toml --out relit.png\n  \
    dipolar render face --lights examples/lights/stripes-and-spots.toml --mode average --out average.png\n  \
    dipolar render face --lights examples/lights/stripes-and-spots.toml --mode constant:skin1 --backend cpu --out skin1.exr\n  \
    dipolar render face --view 'http://127.0.0.1:8000/?face=/face.glb#state=...' --out shared.png\n\n\
    Presets for constant:NAME are those of `dipolar optics --preset` (skin1, skin2, female-cheek, ...).")]
pub struct Args {
    /// The face directory (`dipolar fit ... --out FACE`).
    face: PathBuf,
    /// The light rig (TOML, dipolar-lights/1).
    #[arg(long, required_unless_present = "view", conflicts_with = "view")]
    lights: Option<PathBuf>,
    /// Instead of a rig: a viewer state (docs/share-link.md), as a JSON file or the
    /// share link itself (`...#state=...`): renders what the web viewer shows for it
    /// (camera, lights, mode, split view, overlay) through the viewer's own code, on
    /// the GPU.
    #[arg(long, conflicts_with_all = ["mode", "model", "camera", "exposure", "texture_out"])]
    view: Option<String>,
    /// With --view: the canvas's width in pixels [default: 800, the viewer's].
    #[arg(long)]
    width: Option<u32>,
    /// With --view: the canvas's height in pixels [default: 600].
    #[arg(long)]
    height: Option<u32>,
    /// Parameters per texel: varying (the fitted maps), average (the face's mean), or
    /// constant:NAME (a literature preset).
    #[arg(long, default_value = "varying")]
    mode: String,
    /// cpu (f64 reference) or gpu (wgpu).
    #[arg(long, default_value = "gpu")]
    backend: String,
    /// Transport model to render with: by default the one the face was fitted with
    /// (report.json `model`); another one renders its coefficients under other physics.
    #[arg(long, value_enum)]
    model: Option<crate::model::ModelKind>,
    /// capture (the capture camera) or rig (the camera table of the rig).
    #[arg(long, default_value = "capture")]
    camera: String,
    /// GPU: texture-space resolution divisor (1: the capture camera's pixels).
    #[arg(long, default_value_t = 1)]
    texture_scale: u32,
    /// GPU: Gaussians of the basis (7: d'Eon and Luebke's six for skin and one wider;
    /// other counts: geometric from 0.0064 to 30 mm^2).
    #[arg(long, default_value_t = 7)]
    gaussians: usize,
    /// GPU: most taps per blur pass.
    #[arg(long, default_value_t = 33)]
    max_taps: u32,
    /// CPU: opening ratio of the hierarchical subsurface sum (smaller: slower, closer).
    #[arg(long, default_value_t = 0.3)]
    theta: f64,
    /// Scale applied before writing a PNG.
    #[arg(long, default_value_t = 1.0)]
    exposure: f64,
    /// The image to write (.exr or .png).
    #[arg(long)]
    out: PathBuf,
    /// Also write the texture-space result (the capture camera's pixel grid) as EXR:
    /// exitance R, G, B, irradiance irradiance.R/G/B, and A = 1 where a texel holds skin.
    #[arg(long)]
    texture_out: Option<PathBuf>,
    /// No progress bar.
    #[arg(long, short)]
    quiet: bool,
}

/// Which renderer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Backend {
    Cpu,
    Gpu,
}

pub fn run(args: &Args) -> Result<ExitCode> {
    let backend = match args.backend.as_str() {
        "cpu" => Backend::Cpu,
        "gpu" => Backend::Gpu,
        other => bail!("--backend {other}: expected cpu or gpu"),
    };
    let extension = args.out.extension().and_then(|e| e.to_str()).unwrap_or("");
    if !matches!(extension, "exr" | "png") {
        bail!("--out {}: give a .exr or .png file", args.out.display());
    }
    if !(args.exposure.is_finite() && args.exposure > 0.0) {
        bail!("--exposure {}: must be finite and > 0", args.exposure);
    }
    if !(args.theta > 0.0 && args.theta <= 1.0) {
        bail!("--theta {}: between 0 and 1", args.theta);
    }
    if !(1..=16).contains(&args.texture_scale) {
        bail!("--texture-scale {}: 1 to 16", args.texture_scale);
    }
    if !(3..=255).contains(&args.max_taps) {
        bail!("--max-taps {}: 3 to 255", args.max_taps);
    }
    let start = Instant::now();
    if let Some(view) = &args.view {
        return run_view(args, view, backend, start);
    }
    if args.width.is_some() || args.height.is_some() {
        bail!("--width and --height size a --view render (a rig renders from its camera)");
    }
    let lights_file = args.lights.as_deref().context("--lights or --view")?;
    let mode = Mode::parse(&args.mode)?;
    let loaded = rig::load(lights_file)?;
    let mut face = face::load(&args.face)?;
    if let Some(kind) = args.model {
        if kind.name() != face.model.name() {
            eprintln!(
                "note: {} was fitted with the {} model; rendering its coefficients with {}",
                args.face.display(),
                face.model.name(),
                kind.name()
            );
        }
        face.model = crate::model::resolve(kind, face.eta, &())?;
    }
    let view = match args.camera.as_str() {
        "capture" => face.camera,
        "rig" => match &loaded.rig.camera {
            Some(c) => c.view().pinhole(),
            None => bail!("--camera rig: {} has no [camera]", lights_file.display()),
        },
        other => bail!("--camera {other}: expected capture or rig"),
    };
    let effects = Effects {
        shadows: loaded.rig.shadows,
        subsurface: loaded.rig.subsurface,
        colour_matrix: loaded.rig.colour_matrix,
    };
    let lights = Lights::new(&loaded);
    let bars = Bars::new(args.quiet);
    let (w, h) = face.size();
    let (image, texture, summary) = match backend {
        Backend::Cpu => {
            let media = media(&face, mode)?;
            let texels = media.iter().filter(|m| m.is_some()).count() as u64;
            bars.stage("subsurface (CPU reference)", texels);
            let accuracy = Accuracy { theta: args.theta, ..Accuracy::default() };
            let job = Job { face: &face, media: &media, lights: &lights, effects, view: &view };
            let out = cpu::render(&job, accuracy, &|n| bars.advance(n));
            let work = out.work;
            let texture = Texture {
                width: w,
                height: h,
                exitance: out.exitance,
                irradiance: out.irradiance,
                valid: out.valid,
            };
            (
                out.image,
                texture,
                format!(
                    "cpu: {texels} texels, {} shadow rays, {} subsurface nodes + {} patches, {} local texels",
                    work.shadow_rays, work.subsurface_nodes, work.subsurface_patches, work.local_texels
                ),
            )
        }
        Backend::Gpu => {
            bars.stage("GPU", 1);
            let basis = if args.gaussians == 7 {
                GaussianBasis::skin()
            } else {
                GaussianBasis::geometric(args.gaussians, 0.0064, 30.0).context("--gaussians")?
            };
            let table = SogTable::new(&basis, face.model, face.eta)?;
            let face = face.downsampled(args.texture_scale);
            let media = media(&face, mode)?;
            let device = dipolar_gpu::Gpu::new().context("--backend gpu (or use --backend cpu)")?;
            let settings = dipolar_gpu::Settings { max_taps: args.max_taps, ..Default::default() };
            let job = Job { face: &face, media: &media, lights: &lights, effects, view: &view };
            let out = gpu::render(&device, &job, &table, &settings)?;
            let work = out.work;
            let valid = media.iter().map(Option::is_some).collect();
            let (tw, th) = face.size();
            let texture =
                Texture { width: tw, height: th, exitance: out.exitance, irradiance: out.irradiance, valid };
            (
                out.image,
                texture,
                format!(
                    "gpu ({}): {} texels, {} shadow maps, {} blur passes, {} local passes",
                    device.adapter, work.texels, work.shadow_passes, work.blur_passes, work.local_passes
                ),
            )
        }
    };
    bars.stage("", 0);
    write_image(&args.out, view.width, view.height, &image, args.exposure)?;
    if let Some(path) = &args.texture_out {
        texture.write(path)?;
    }
    outln!("{}: {} x {} ({} mode)", args.out.display(), view.width, view.height, args.mode);
    outln!("{summary}");
    outln!("time: {:.2} s", start.elapsed().as_secs_f64());
    Ok(ExitCode::SUCCESS)
}

/// `--view`: a viewer state through the viewer's own code.
fn run_view(args: &Args, view: &str, backend: Backend, start: Instant) -> Result<ExitCode> {
    if backend == Backend::Cpu {
        bail!("--view renders as the web viewer does, on the GPU: drop --backend cpu (or give --lights)");
    }
    let state = crate::render::view::read_state(view)?;
    let glb = if args.face.is_dir() { args.face.join("face.glb") } else { args.face.clone() };
    let bytes = std::fs::read(&glb).with_context(|| {
        format!("{}: no face bundle (give a face directory or its face.glb)", glb.display())
    })?;
    let gpu = dipolar_gpu::Gpu::new().context("--view needs a GPU (Mesa's lavapipe will do)")?;
    let (width, height) = (args.width.unwrap_or(800), args.height.unwrap_or(600));
    let image = crate::render::view::render_state(&gpu, &bytes, &state, width, height)
        .with_context(|| glb.display().to_string())?;
    write_image(&args.out, width, height, &image, 1.0)?;
    outln!("{}: {width} x {height} (the viewer's state, {} mode)", args.out.display(), state.mode);
    outln!("gpu ({})", gpu.adapter);
    outln!("time: {:.2} s", start.elapsed().as_secs_f64());
    Ok(ExitCode::SUCCESS)
}

/// A texture-space result.
struct Texture {
    width: u32,
    height: u32,
    exitance: Vec<[f32; 3]>,
    irradiance: Vec<[f32; 3]>,
    valid: Vec<bool>,
}

impl Texture {
    fn write(&self, path: &Path) -> Result<()> {
        let c = |v: &[[f32; 3]], k: usize| v.iter().map(|p| p[k]).collect::<Vec<f32>>();
        let (r, g, b) = (c(&self.exitance, 0), c(&self.exitance, 1), c(&self.exitance, 2));
        let (ir, ig, ib) = (c(&self.irradiance, 0), c(&self.irradiance, 1), c(&self.irradiance, 2));
        let a: Vec<f32> = self.valid.iter().map(|v| f32::from(u8::from(*v))).collect();
        let channels = [
            ("R", &r[..]),
            ("G", &g[..]),
            ("B", &b[..]),
            ("A", &a[..]),
            ("irradiance.R", &ir[..]),
            ("irradiance.G", &ig[..]),
            ("irradiance.B", &ib[..]),
        ];
        write_atomic(path, &exr_bytes(self.width, self.height, &channels)?)
    }
}

/// Writes RGBA as EXR (linear) or PNG (sRGB, 8 bit, times `exposure`), atomically.
pub fn write_image(path: &Path, width: u32, height: u32, image: &[[f32; 4]], exposure: f64) -> Result<()> {
    let bytes = if path.extension().is_some_and(|e| e == "exr") {
        let c = |k: usize| image.iter().map(|p| p[k]).collect::<Vec<f32>>();
        let (r, g, b, a) = (c(0), c(1), c(2), c(3));
        exr_bytes(width, height, &[("R", &r), ("G", &g), ("B", &b), ("A", &a)])?
    } else {
        let srgb = |v: f32| {
            let v = (f64::from(v) * exposure).clamp(0.0, 1.0);
            let s = if v <= 0.003_130_8 { 12.92 * v } else { 1.055 * v.powf(1.0 / 2.4) - 0.055 };
            (s * 255.0).round() as u8
        };
        let mut buf = Vec::with_capacity(image.len() * 3);
        for p in image {
            buf.extend([srgb(p[0]), srgb(p[1]), srgb(p[2])]);
        }
        let mut out = Vec::new();
        image::codecs::png::PngEncoder::new(&mut out)
            .write_image(&buf, width, height, image::ExtendedColorType::Rgb8)
            .context("encoding PNG")?;
        out
    };
    write_atomic(path, &bytes)
}

use image::ImageEncoder;
