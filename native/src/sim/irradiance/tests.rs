//! Tests of [`super`] (direct irradiance).

use super::*;
use crate::scene;
use crate::sim::emission::Emission;
use dipolar_core::sequence::{Axis, decode_gray, gray_bits};
use std::path::Path;

fn scene(mesh: &str, camera: [f64; 3], projector: [f64; 3], effects: &str) -> LoadedScene {
    let text = format!(
        r#"format = "dipolar-scene/1"
[head]
mesh = "{mesh}"
[skin]
preset = "uniform:skin1"
[camera]
resolution = [80, 60]
fov_deg = 24.0
position_mm = {camera:?}
look_at_mm = [0.0, 0.0, 0.0]
[projector]
resolution = [512, 384]
fov_deg = 30.0
position_mm = {projector:?}
look_at_mm = [0.0, 0.0, 0.0]
black_level = 0.01
[effects]
{effects}
"#
    );
    scene::parse(&text, Path::new("test.toml")).unwrap()
}

fn index(images: &[PatternImage], wanted: PatternImage) -> usize {
    images.iter().position(|&i| i == wanted).unwrap()
}

/// Each projector pixel is lit in exactly w stripe images, so at every camera pixel
/// the stripe irradiances sum to w times the fully lit one, whatever the footprint.
#[test]
fn stripes_sum_to_w_times_fully_lit() {
    let s = scene("builtin:plane", [60.0, 0.0, 600.0], [0.0, 0.0, 600.0], "");
    let mesh = s.load_mesh().unwrap();
    let counters = Counters::default();
    let e = direct_irradiance(
        &s,
        &mesh,
        &s.sequence().images(),
        &Emission::new(&s, &s.sequence().images()),
        4,
        &counters,
    );
    let full = e.of(PatternImage::FullyLit).unwrap();
    let black = e.of(PatternImage::Black).unwrap();
    let mut checked = 0;
    for i in 0..full.len() {
        let sum: f64 = (0..40).map(|k| e.of(PatternImage::Stripe { index: k }).unwrap()[i]).sum();
        assert!((sum - 8.0 * full[i]).abs() < 1e-12, "pixel {i}: {sum} vs {}", 8.0 * full[i]);
        assert_eq!(black[i], 0.0);
        checked += usize::from(full[i] > 0.0);
    }
    assert!(checked > full.len() / 2);
    // The plane's centre faces the projector at its look-at distance: E = 1 there.
    let centre = full[(30 * 80 + 40) as usize];
    assert!((centre - 1.0).abs() < 0.01, "{centre}");
    // Stripe edges inside a footprint give fractions, not only 0 or 1.
    let stripe = &e.irradiance[index(&e.images, PatternImage::Stripe { index: 3 })];
    assert!(stripe.iter().zip(full).any(|(s, f)| *f > 0.0 && *s > 0.05 * f && *s < 0.95 * f));
    assert_eq!(counters.shadow_tests.load(Ordering::Relaxed), 0, "shadows off: no shadow work");
}

/// The Gray codes of the simulated images decode to the projector column that the
/// geometry says each camera pixel sees.
#[test]
fn gray_codes_decode_to_the_geometric_correspondence() {
    let s = scene("builtin", [0.0, 0.0, 600.0], [70.0, 0.0, 600.0], "");
    let mesh = s.load_mesh().unwrap();
    let e = direct_irradiance(
        &s,
        &mesh,
        &s.sequence().images(),
        &Emission::new(&s, &s.sequence().images()),
        3,
        &Counters::default(),
    );
    let camera = s.scene.camera.view().pinhole();
    let projector = s.scene.projector.view().pinhole();
    let seen = Raster::render(&mesh, &camera);
    let full = e.of(PatternImage::FullyLit).unwrap();
    let bits = gray_bits(512);
    let (mut good, mut total) = (0, 0);
    for y in 0..60 {
        for x in 0..80 {
            let i = (y * 80 + x) as usize;
            if full[i] < 0.3 {
                continue;
            }
            let readings: Vec<(f64, f64)> = (0..bits)
                .map(|bit| {
                    let on = e.irradiance
                        [index(&e.images, PatternImage::Gray { axis: Axis::Column, bit, inverted: false })]
                        [i];
                    let off = e.irradiance
                        [index(&e.images, PatternImage::Gray { axis: Axis::Column, bit, inverted: true })][i];
                    (on, off)
                })
                .collect();
            let decoded = decode_gray(&readings, 0.2 * full[i]);
            let truth = projector.project(seen.surface(&mesh, x, y).unwrap().position_mm).unwrap().x;
            total += 1;
            let width = decoded.resolution(bits) as f64;
            // The decoded interval contains the true column, give or take the footprint.
            if truth >= f64::from(decoded.value) - 1.5 && truth < f64::from(decoded.value) + width + 1.5 {
                good += 1;
            }
        }
    }
    assert!(total > 500, "{total} lit pixels");
    assert!(good * 100 >= total * 98, "{good} of {total} pixels decode to their column");
}

#[test]
fn shadows_and_projector_black_do_their_work_only_when_declared() {
    // A projector far to the side: the nose shadows the cheek.
    let (camera, projector) = ([0.0, 0.0, 600.0], [350.0, 0.0, 450.0]);
    let s_off = scene("builtin", camera, projector, "");
    let s_on = scene("builtin", camera, projector, "shadows = true\nprojector_black = true");
    let mesh = s_off.load_mesh().unwrap();
    let (c_off, c_on) = (Counters::default(), Counters::default());
    let off = direct_irradiance(
        &s_off,
        &mesh,
        &s_off.sequence().images(),
        &Emission::new(&s_off, &s_off.sequence().images()),
        2,
        &c_off,
    );
    let on = direct_irradiance(
        &s_on,
        &mesh,
        &s_on.sequence().images(),
        &Emission::new(&s_on, &s_on.sequence().images()),
        2,
        &c_on,
    );
    assert_eq!(c_off.shadow_tests.load(Ordering::Relaxed), 0);
    assert!(c_on.shadow_tests.load(Ordering::Relaxed) > 1000);
    let full = index(&off.images, PatternImage::FullyLit);
    let shadowed = off.irradiance[full]
        .iter()
        .zip(&on.irradiance[full])
        .filter(|(a, b)| **a > 0.1 && **b == 0.0)
        .count();
    assert!(shadowed > 20, "{shadowed} pixels fall into shadow");
    // Where lit, the fully lit image is unchanged by the black level (no dark pixels).
    let same = off.irradiance[full]
        .iter()
        .zip(&on.irradiance[full])
        .filter(|(a, b)| **b > 0.0 && (**a - **b).abs() > 1e-12)
        .count();
    assert_eq!(same, 0);
    // The black image now carries the projector's black level.
    let black = index(&on.images, PatternImage::Black);
    for (b, f) in on.irradiance[black].iter().zip(&on.irradiance[full]) {
        assert!((b - 0.01 * f).abs() < 1e-9, "f32 emission tables");
    }
}
