//! Report section: the GPU renderer against the CPU reference, error against time,
//! over the number of Gaussians, the texture resolution and the taps per blur pass;
//! and the CPU reference's own opening ratio.

use super::Report;
use super::svg::{Plot, Series};
use crate::render::cpu::{self, Effects};
use crate::render::face::{Face, builtin_face};
use crate::render::lights::Lights;
use crate::render::{Job, Mode, gpu, media, rig};
use crate::sim::subsurface::Accuracy;
use anyhow::Result;
use dipolar_core::sog::{GaussianBasis, SogTable};
use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

/// Relative RMSE of image `b` against image `a` over the pixels both show (coverage 1)
/// and `keep` selects, and how many there are.
pub(super) fn view_error(a: &[[f32; 4]], b: &[[f32; 4]], keep: &dyn Fn(usize) -> bool) -> (f64, usize) {
    let (mut num, mut den, mut n) = (0.0, 0.0, 0);
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        if x[3] == 1.0 && y[3] == 1.0 && keep(i) {
            n += 1;
            for c in 0..3 {
                num += (f64::from(x[c]) - f64::from(y[c])).powi(2);
                den += f64::from(x[c]).powi(2);
            }
        }
    }
    ((num / den.max(1e-300)).sqrt(), n)
}

/// Whether pixel `i` of the capture view shows skin facing the camera (cosine > 0.6).
fn facing(face: &Face, i: usize) -> bool {
    face.texel(i).is_some_and(|t| t.normal.dot((face.camera.position_mm - t.position_mm).normalize()) > 0.6)
}

pub fn gpu_against_cpu(r: &mut Report, quick: bool) -> Result<()> {
    let (w, h) = if quick { (160, 120) } else { (320, 240) };
    let face = builtin_face(w, h)?;
    let rig_path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/lights/stripes-and-spots.toml");
    let loaded = rig::load(&rig_path)?;
    let lights = Lights::new(&loaded);
    let rr = &loaded.rig;
    let effects = Effects { shadows: rr.shadows, subsurface: rr.subsurface, colour_matrix: rr.colour_matrix };
    let face_media = media(&face, Mode::Varying)?;
    let job = Job { face: &face, media: &face_media, lights: &lights, effects, view: &face.camera };
    let start = Instant::now();
    let reference = cpu::render(&job, Accuracy { theta: 0.1, tail: 1e-4 }, &|_| {});
    let reference_s = start.elapsed().as_secs_f64();
    let threads = rayon::current_num_threads();
    let _ = writeln!(
        r.md,
        "\n## The renderer: GPU against the CPU reference\n\n\
         The built-in face (a perfect fit of the built-in head: female cheek, male lips) at \
         {w} x {h} texels under `examples/lights/stripes-and-spots.toml` (stripe projector, \
         two spotlights, shadows, subsurface). **Reference**: the CPU renderer at theta 0.1, \
         tail 1e-4 ({reference_s:.1} s on {threads} threads). **Error**: relative RMSE of the \
         capture-camera image against the reference, over every pixel showing skin and over \
         those facing the camera (cosine > 0.6; grazing texels are where texture-space \
         stretch correction breaks down). **Time**: one render, wall clock, including the \
         per-texel weights, upload and read-back (GPU: Mesa lavapipe on this machine's CPU \
         unless a GPU is named below), excluding device creation and the weight table.\n"
    );
    let errors = |image: &[[f32; 4]]| {
        (
            view_error(&reference.image, image, &|_| true).0,
            view_error(&reference.image, image, &|i| facing(&face, i)).0,
        )
    };
    let mut cpu_points = Vec::new();
    let _ =
        writeln!(r.md, "| renderer | setting | error, all | error, facing | time |\n|---|---|---|---|---|");
    for theta in if quick { vec![0.3] } else { vec![0.2, 0.3, 0.5] } {
        let start = Instant::now();
        let out = cpu::render(&job, Accuracy { theta, tail: 1e-3 }, &|_| {});
        let s = start.elapsed().as_secs_f64();
        let (all, front) = errors(&out.image);
        let _ = writeln!(
            r.md,
            "| CPU | theta {theta} | {} | {} | {s:.2} s |",
            super::pct(all),
            super::pct(front)
        );
        cpu_points.push((s, all));
    }
    let device = match dipolar_gpu::Gpu::new() {
        Ok(d) => d,
        Err(e) => {
            let _ = writeln!(r.md, "\nGPU rows missing: {e}.");
            return Ok(());
        }
    };
    let mut series = vec![Series { name: "CPU, theta".into(), points: cpu_points }];
    let mut run = |label: &str, gaussians: usize, scale: u32, taps: u32| -> Result<(f64, f64)> {
        let basis = if gaussians == 7 {
            GaussianBasis::skin()
        } else {
            GaussianBasis::geometric(gaussians, 0.0064, 30.0)?
        };
        let table = SogTable::new(&basis, face.model, face.eta)?;
        let small = face.downsampled(scale);
        let small_media = media(&small, Mode::Varying)?;
        let job = Job { face: &small, media: &small_media, lights: &lights, effects, view: &face.camera };
        let settings = dipolar_gpu::Settings { max_taps: taps, ..Default::default() };
        gpu::render(&device, &job, &table, &settings)?; // compiles the pipelines
        let start = Instant::now();
        let out = gpu::render(&device, &job, &table, &settings)?;
        let s = start.elapsed().as_secs_f64();
        let (all, front) = errors(&out.image);
        let _ = writeln!(
            r.md,
            "| GPU | {label} | {} | {} | {:.0} ms |",
            super::pct(all),
            super::pct(front),
            1e3 * s
        );
        Ok((s, all))
    };
    let counts: &[usize] = if quick { &[3, 7] } else { &[2, 3, 5, 7, 9, 12] };
    let points = counts
        .iter()
        .map(|&n| run(&format!("{n} Gaussians{}", if n == 7 { " (skin, default)" } else { "" }), n, 1, 33))
        .collect::<Result<Vec<_>>>()?;
    series.push(Series { name: "GPU, Gaussians".into(), points });
    let scales: &[u32] = if quick { &[2] } else { &[2, 4] };
    let points =
        scales.iter().map(|&s| run(&format!("texture 1/{s}"), 7, s, 33)).collect::<Result<Vec<_>>>()?;
    series.push(Series { name: "GPU, texture 1/2, 1/4".into(), points });
    let taps: &[u32] = if quick { &[9] } else { &[9, 17, 65] };
    let points =
        taps.iter().map(|&t| run(&format!("{t} taps per pass"), 7, 1, t)).collect::<Result<Vec<_>>>()?;
    series.push(Series { name: "GPU, taps".into(), points });
    let _ = writeln!(r.md, "\nGPU adapter: {}.", device.adapter);
    r.plot(
        "renderer",
        &Plot {
            title: "Renderer: image error against the CPU reference, against time".into(),
            x_label: "seconds per render".into(),
            y_label: "relative RMSE, all skin pixels".into(),
            log_x: true,
            log_y: true,
            series,
            pareto: true,
        },
    )
}
