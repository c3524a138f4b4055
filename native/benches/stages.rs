//! Criterion benchmarks of the pipeline's hot paths outside the core: HDR
//! merge, structured-light decoding, triangulation, the per-pixel fit (both match modes,
//! and its floor: the time to read its input once) and the lookup tables on a simulated
//! 320 x 240 capture of the default scene, and one GPU relight (irradiance, shadow maps,
//! the diffusion passes) of the built-in face.
//!
//! `cargo bench -p dipolar --bench stages` (the capture is simulated once by the real
//! binary first, ~10 s). The core's table and matching benches: `cargo bench -p dipolar-core`.
#![expect(clippy::disallowed_methods, reason = "a bench harness: writes its scratch scene directly")]

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use dipolar::bench::{
    Compensation, GpuRelight, build_channels, columns, fit_pixels, load_and_merge, stream_input, triangulate,
    validate,
};
use dipolar_core::{FitOptions, MatchDomain};
use std::hint::black_box;
use std::path::PathBuf;
use std::process::Command;

/// Simulates the default scene at 320 x 240 into a temporary capture directory, its
/// frames in `frames` (`ppm` or `png`, `dipolar simulate --frames`).
fn capture(frames: &str) -> PathBuf {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let dir = std::env::temp_dir().join(format!("dipolar-bench-stages-{}", std::process::id()));
    let text = std::fs::read_to_string(root.join("examples/scenes/default.toml")).expect("default scene");
    std::fs::create_dir_all(&dir).expect("temp dir");
    let scene = dir.join("scene.toml");
    std::fs::write(&scene, text.replace("resolution = [640, 480]", "resolution = [320, 240]"))
        .expect("scene");
    let out = dir.join(format!("capture-{frames}"));
    let _ = std::fs::remove_dir_all(&out);
    let status = Command::new(env!("CARGO_BIN_EXE_dipolar"))
        .args([
            "simulate",
            scene.to_str().unwrap_or(""),
            "--out",
            out.to_str().unwrap_or(""),
            "-q",
            "--frames",
            frames,
        ])
        .status()
        .expect("the dipolar binary runs");
    assert!(status.success(), "simulating the bench capture");
    out
}

fn stages(c: &mut Criterion) {
    let dir = capture("ppm");
    let png = capture("png");
    let png_manifest = validate(&png).expect("a valid capture");
    let manifest = validate(&dir).expect("a valid capture");
    let sequence = manifest.sequence().expect("its sequence");
    let merged = load_and_merge(&dir, &manifest, true, true).expect("merge");
    let cols = columns(&merged, &sequence);
    let camera = manifest.camera.pinhole.pinhole();
    let projector = manifest.projector.pinhole.pinhole();
    let geometry = triangulate(&camera, &projector, sequence.stripes.orientation(), &cols);
    let tables = build_channels(sequence.stripes, 1.3, dipolar_core::Model::Dipole).expect("tables");
    let pixels = u64::from(merged.width) * u64::from(merged.height);

    let mut g = c.benchmark_group("fit_stages_320x240");
    g.sample_size(10);
    g.throughput(Throughput::Elements(pixels));
    // The frames as PPM (the default) and as PNG, and reading the PPM files alone.
    g.bench_function("load_and_hdr_merge", |b| {
        b.iter(|| load_and_merge(black_box(&dir), &manifest, true, true).unwrap())
    });
    g.bench_function("load_and_hdr_merge_png", |b| {
        b.iter(|| load_and_merge(black_box(&png), &png_manifest, true, true).unwrap())
    });
    // The floor under loading: every frame file read once (from the page cache).
    let files: Vec<PathBuf> =
        manifest.frames.iter().chain(&manifest.standard_frames).map(|f| dir.join(&f.file)).collect();
    g.bench_function("read_frame_files_once", |b| {
        b.iter(|| files.iter().map(|f| std::fs::read(black_box(f)).map_or(0, |b| b.len())).sum::<usize>())
    });
    g.bench_function("decode_structured_light", |b| b.iter(|| columns(black_box(&merged), &sequence)));
    g.bench_function("triangulate", |b| {
        b.iter(|| triangulate(&camera, &projector, sequence.stripes.orientation(), black_box(&cols)))
    });
    let sharp = vec![0.0; geometry.len()];
    g.bench_function("fit_pixels", |b| {
        b.iter(|| {
            fit_pixels(&merged, black_box(&geometry), &sharp, &tables, &Compensation::default(), &|_| {})
        })
    });
    // The same through a modelled blur of 1.2 projector pixels: the model built harmonic
    // by harmonic instead of from the stored forms (what modelling the optics costs).
    let blurred = vec![1.2; geometry.len()];
    g.bench_function("fit_pixels_blur_modelled", |b| {
        b.iter(|| {
            fit_pixels(&merged, black_box(&geometry), &blurred, &tables, &Compensation::default(), &|_| {})
        })
    });
    let ratio = Compensation {
        options: FitOptions { domain: MatchDomain::HarmonicRatio, ..FitOptions::default() },
        ..Compensation::default()
    };
    g.bench_function("fit_pixels_match_ratio", |b| {
        b.iter(|| fit_pixels(&merged, black_box(&geometry), &sharp, &tables, &ratio, &|_| {}))
    });
    // The per-pixel stage's floor: its input read once (the stage's target: "within a small factor").
    let period = sequence.stripes.period_px();
    g.bench_function("fit_pixels_floor_stream_input", |b| {
        b.iter(|| stream_input(&merged, black_box(&geometry), period))
    });
    g.bench_function("lookup_tables_3_channels", |b| {
        b.iter(|| build_channels(sequence.stripes, 1.3, dipolar_core::Model::Dipole).unwrap())
    });
    g.finish();
    let _ = std::fs::remove_dir_all(dir.parent().unwrap_or(&dir));

    match GpuRelight::new(320, 240) {
        Ok(relight) => {
            let mut g = c.benchmark_group("render_gpu_320x240");
            g.sample_size(10);
            relight.run().expect("compiles the pipelines");
            g.bench_function("relight_with_diffusion_passes", |b| b.iter(|| relight.run().unwrap()));
            g.finish();
        }
        Err(e) => eprintln!("no GPU relight benchmark: {e:#}"),
    }
}

criterion_group!(benches, stages);
criterion_main!(benches);
