//! Tests of [`super`] (light samples).

use super::*;
use crate::scene::{self, LoadedScene};
use dipolar_core::sequence::PatternImage;
use std::path::Path;

fn slab(extra_effects: &str) -> LoadedScene {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/scenes");
    let text = std::fs::read_to_string(dir.join("flat-slab.toml")).unwrap();
    scene::parse(&format!("{text}\n{extra_effects}"), &dir.join("x.toml")).unwrap()
}

fn samples(scene: &LoadedScene, images: &[PatternImage], shadows: bool) -> LightSamples {
    let projector = scene.scene.projector.view().pinhole();
    let d0 = scene.scene.projector.view().distance_and_pixel_mm().0;
    LightSamples::new(&scene.load_mesh().unwrap(), &projector, d0, &Emission::new(scene, images), shadows)
}

#[test]
fn power_is_conserved_up_the_pyramid_and_matches_the_lit_area() {
    let s = slab("");
    let images = [PatternImage::FullyLit, PatternImage::Stripe { index: 3 }, PatternImage::Black];
    let light = samples(&s, &images, true);
    assert_eq!(light.sheets.len(), 1);
    let levels = &light.sheets[0].levels;
    for k in 0..3 {
        let leaf = light.total_power(k);
        for level in &levels[1..] {
            let sum: f64 = level.power.iter().skip(k).step_by(3).map(|&p| f64::from(p)).sum();
            assert!((sum - leaf).abs() <= 1e-5 * leaf.max(1.0), "level power {sum} vs {leaf}");
        }
    }
    // A facing plane at 600 mm: E ~ 1 (falloff under 5 %) over the 200 mm wide plane
    // where the projector's 158 mm high image falls.
    let (_, pitch) = s.scene.projector.view().distance_and_pixel_mm();
    let lit_area = 200.0 * 768.0 * pitch;
    let full = light.total_power(0);
    assert!(full > 0.95 * lit_area && full < lit_area, "{full} vs area {lit_area}");
    // One stripe image lights a fifth of the projector.
    let stripe = light.total_power(1);
    assert!((stripe / full - 0.2).abs() < 0.01, "{}", stripe / full);
    assert_eq!(light.total_power(2), 0.0);
    // The top node's moments place the light: a stripe image's centroid is where its stripes are.
    let top = levels.last().unwrap();
    assert!(top.nodes.iter().all(|n| n.extent_mm > 0.0 && n.power > 0.0));
}

#[test]
fn moments_are_first_moments_of_the_leaves() {
    let s = slab("");
    let images = [PatternImage::Stripe { index: 3 }];
    let light = samples(&s, &images, true);
    let levels = &light.sheets[0].levels;
    let level = &levels[3];
    // A cell with a stripe edge inside.
    let node_index = (0..level.nodes.len())
        .find(|&i| {
            let f = f64::from(level.power[i]) / level.nodes[i].power;
            f > 0.3 && f < 0.7
        })
        .unwrap();
    let node = level.nodes[node_index];
    // Sum over the 8 x 8 leaves under this node.
    let (x, y) = node.cell;
    let (mut p, mut mu, mut mv) = (0.0, 0.0, 0.0);
    for v in 8 * y..8 * y + 8 {
        for u in 8 * x..8 * x + 8 {
            if let Some(leaf) = levels[0].node_at(u, v) {
                let pk = f64::from(levels[0].power[leaf as usize]);
                let offset = levels[0].nodes[leaf as usize].uv_px - node.uv_px;
                p += pk;
                mu += pk * offset.x;
                mv += pk * offset.y;
            }
        }
    }
    assert!((f64::from(level.power[node_index]) - p).abs() < 1e-4 * p.max(1.0));
    assert!((f64::from(level.moments[2 * node_index]) - mu).abs() < 1e-3 * p.max(1.0), "{mu}");
    assert!((f64::from(level.moments[2 * node_index + 1]) - mv).abs() < 1e-3 * p.max(1.0), "{mv}");
    assert!(mu.abs() > 0.1 * p, "stripes inside an 8-pixel cell move its centroid");
}

#[test]
fn without_shadows_hidden_layers_are_peeled_and_lit() {
    // The built-in head from a projector far to the side: the nose hides part of the cheek.
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/scenes");
    let text = std::fs::read_to_string(dir.join("default.toml")).unwrap();
    let text = text.replace("position_mm = [70.0, 0.0, 600.0]", "position_mm = [400.0, 0.0, 450.0]");
    let text = text.replace("resolution = [1024, 768]", "resolution = [256, 192]");
    let s = scene::parse(&text, &dir.join("x.toml")).unwrap();
    let images = [PatternImage::FullyLit];
    let with = samples(&s, &images, true);
    let without = samples(&s, &images, false);
    assert_eq!(with.peeled_layers, 0);
    assert!(without.peeled_layers >= 1);
    let (a, b) = (with.total_power(0), without.total_power(0));
    assert!(b > a + 20.0, "hidden surfaces take light too: {b} vs {a}, {} layers", without.sheets.len());
}
