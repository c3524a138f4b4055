//! Tests of [`super`] (the subsurface integral).

use super::*;
use crate::scene::raster::Raster;
use crate::scene::{self, LoadedScene};
use crate::sim::emission::Emission;
use dipolar_core::sequence::PatternImage;
use dipolar_core::synth::synthesize_profile;
use std::path::Path;

fn slab() -> LoadedScene {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/scenes");
    scene::load(&dir.join("flat-slab.toml")).unwrap()
}

/// Light samples of `images`, and the exit points of the camera pixels within `radius`
/// of the image centre.
fn setup(
    s: &LoadedScene,
    images: &[PatternImage],
    radius: u32,
) -> (LightSamples, Vec<Option<Exit>>, (u32, u32)) {
    let mesh = s.load_mesh().unwrap();
    let camera = s.scene.camera.view().pinhole();
    let projector = s.scene.projector.view().pinhole();
    let d0 = s.scene.projector.view().distance_and_pixel_mm().0;
    let light = LightSamples::new(&mesh, &projector, d0, &Emission::new(s, images), true);
    let seen = Raster::render(&mesh, &camera);
    let (cx, cy) = (camera.width / 2, camera.height / 2);
    let keep = |x: u32, y: u32| x.abs_diff(cx) <= radius && y.abs_diff(cy) <= radius;
    let exits = crate::sim::run::exit_points(s, &mesh, &seen, &keep);
    (light, exits, (camera.width, camera.height))
}

/// Exitance of `images` at the camera pixels within `radius` of the image centre.
fn centre_exitance(
    s: &LoadedScene,
    images: &[PatternImage],
    radius: u32,
    accuracy: Accuracy,
) -> (Exitance, Vec<Option<Exit>>) {
    let (light, exits, (w, h)) = setup(s, images, radius);
    let e = exitance(&light, &exits, w, h, accuracy, &Counters::default(), &|_| ());
    (e, exits)
}

/// Where the table's assumptions hold (a flat homogeneous slab facing the projector),
/// the simulator's 3-D integral reproduces the core's synthesised stripe profiles.
#[test]
fn flat_slab_reproduces_the_synthesised_profiles() {
    let s = slab();
    let images: Vec<PatternImage> = (0..40).map(|index| PatternImage::Stripe { index }).collect();
    let (e, exits) = centre_exitance(&s, &images, 3, Accuracy::default());
    let projector = s.scene.projector.view().pinhole();
    let pitch = s.scene.projector.view().distance_and_pixel_mm().1;
    let mut worst: f64 = 0.0;
    for (pixel, exit) in exits.iter().enumerate() {
        let Some(exit) = exit else { continue };
        let u = projector.project(exit.position_mm).unwrap().x;
        for c in 0..3 {
            let want = synthesize_profile(&exit.media[c], &s.stripes, u, pitch).unwrap();
            let peak = want.iter().copied().fold(0.0, f64::max);
            for (k, w) in want.iter().enumerate() {
                worst = worst.max((f64::from(e.get(pixel, c, k)) - w).abs() / peak);
            }
        }
    }
    assert!(worst < 0.01, "worst difference {:.3} % of the peak", 100.0 * worst);
    eprintln!("flat slab: worst profile difference {:.3} % of the peak", 100.0 * worst);
}

/// Energy: a fully lit homogeneous plane returns `Rd_total` per channel.
#[test]
fn fully_lit_plane_returns_rd_total() {
    let s = slab();
    let (e, exits) = centre_exitance(&s, &[PatternImage::FullyLit], 1, Accuracy::default());
    for (pixel, exit) in exits.iter().enumerate() {
        let Some(exit) = exit else { continue };
        for c in 0..3 {
            let got = f64::from(e.get(pixel, c, 0));
            let want = exit.media[c].rd();
            assert!((got / want - 1.0).abs() < 0.005, "channel {c}: {got} vs Rd_total {want}");
        }
    }
}

#[test]
fn cutoff_radius_holds_all_but_the_tail() {
    for (sa, ss) in [(0.032, 0.74), (0.48, 1.01), (2.0, 0.1)] {
        let m = Medium::from_coefficients(sa, ss, 1.3).unwrap();
        let r = cutoff_radius(&m, 1e-4);
        let inside = m.rd_disc(r) / m.rd();
        assert!(inside > 1.0 - 1e-4 && inside < 1.0 - 1e-5, "({sa}, {ss}): {inside}");
    }
    let clear = Medium::from_coefficients(0.0, 1.0, 1.3).unwrap();
    assert_eq!(cutoff_radius(&clear, 1e-4), 500.0, "no absorption: capped");
}
