//! Report section: the simulator's subsurface sum, accuracy against time. The flat
//! slab is the one scene with an exact reference (the core's real-space synthesis of
//! the stripe profiles), so the hierarchical 3-D sum is measured there over its knobs.

use super::Report;
use super::svg::{Plot, Series};
use crate::scene::{self, raster::Raster};
use crate::sim::emission::Emission;
use crate::sim::light::LightSamples;
use crate::sim::run::exit_points;
use crate::sim::subsurface::{Accuracy, Counters, exitance};
use anyhow::Result;
use dipolar_core::sequence::PatternImage;
use dipolar_core::synth::synthesize_profile;
use std::fmt::Write as _;
use std::path::Path;
use std::sync::atomic::Ordering;
use std::time::Instant;

pub fn subsurface_sum(r: &mut Report, quick: bool) -> Result<()> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/scenes/flat-slab.toml");
    let s = scene::load(&path)?;
    let mesh = s.load_mesh()?;
    let images: Vec<PatternImage> = (0..40).map(|index| PatternImage::Stripe { index }).collect();
    let camera = s.scene.camera.view().pinhole();
    let projector = s.scene.projector.view().pinhole();
    let (d0, pitch) = s.scene.projector.view().distance_and_pixel_mm();
    let light = LightSamples::new(&mesh, &projector, d0, &Emission::new(&s, &images), true);
    let seen = Raster::render(&mesh, &camera);
    let radius = if quick { 6 } else { 20 };
    let (cx, cy) = (camera.width / 2, camera.height / 2);
    let keep = |x: u32, y: u32| x.abs_diff(cx) <= radius && y.abs_diff(cy) <= radius;
    let exits = exit_points(&s, &mesh, &seen, &keep);
    let pixels = exits.iter().flatten().count();
    // The reference profiles, once.
    let reference: Vec<Option<[Vec<f64>; 3]>> = exits
        .iter()
        .map(|e| {
            let e = e.as_ref()?;
            let u = projector.project(e.position_mm)?.x;
            Some([0, 1, 2].map(|c| synthesize_profile(&e.media[c], &s.stripes, u, pitch).unwrap_or_default()))
        })
        .collect();
    let threads = rayon::current_num_threads();
    let _ = writeln!(
        r.md,
        "\n## The simulator's subsurface sum\n\n\
         The flat slab (`examples/scenes/flat-slab.toml`: Skin1, a plane facing the projector, \
         0.21 mm per projector pixel, subsurface only) is where the table's assumptions hold, \
         so the core's real-space synthesis of the 40 stripe readings is an exact reference \
         for the simulator's 3-D hierarchical sum. {pixels} camera pixels at the image centre; \
         **error**: largest and median difference over pixels, channels and images, relative \
         to each profile's peak; **time**: the sum alone, microseconds per camera pixel for \
         40 images and 3 channels on {threads} threads. `theta` opens a node when its extent \
         exceeds `theta` times its distance; `tail` is the share of `Rd_total` left beyond \
         the cut-off radius. The default is theta 0.3, tail 1e-3 (`dipolar simulate --theta`).\n\n\
         | tail | theta | largest error | median error | us per pixel | nodes + patches per pixel |\n\
         |---|---|---|---|---|---|"
    );
    let thetas: &[f64] = if quick { &[0.2, 0.5] } else { &[0.1, 0.15, 0.2, 0.3, 0.4, 0.5, 0.7] };
    let mut series = Vec::new();
    for tail in [1e-4, 1e-3] {
        let mut points = Vec::new();
        for &theta in thetas {
            let counters = Counters::default();
            let start = Instant::now();
            let e = exitance(
                &light,
                &exits,
                camera.width,
                camera.height,
                Accuracy { theta, tail },
                &counters,
                &|_| {},
            );
            let us = 1e6 * start.elapsed().as_secs_f64() / pixels as f64;
            let mut errors = Vec::new();
            for (pixel, want) in reference.iter().enumerate() {
                let Some(want) = want else { continue };
                for (c, want) in want.iter().enumerate() {
                    let peak = want.iter().copied().fold(0.0, f64::max);
                    for (k, w) in want.iter().enumerate() {
                        errors.push((f64::from(e.get(pixel, c, k)) - w).abs() / peak);
                    }
                }
            }
            errors.sort_by(f64::total_cmp);
            let (largest, median) = (errors.last().copied().unwrap_or(0.0), errors[errors.len() / 2]);
            let work =
                (counters.nodes.load(Ordering::Relaxed) + counters.patches.load(Ordering::Relaxed)) as f64;
            let _ = writeln!(
                r.md,
                "| {tail:e} | {theta} | {} | {} | {us:.0} | {:.0} |",
                super::pct(largest),
                super::pct(median),
                work / pixels as f64
            );
            points.push((us, largest));
        }
        series.push(Series { name: format!("tail {tail:e}"), points });
    }
    r.plot(
        "simulator-subsurface",
        &Plot {
            title: "Simulator: flat-slab profile error against the sum's time".into(),
            x_label: format!("microseconds per camera pixel (40 images, 3 channels, {threads} threads)"),
            y_label: "largest profile error / peak".into(),
            log_x: true,
            log_y: true,
            series,
            pareto: true,
        },
    )
}
