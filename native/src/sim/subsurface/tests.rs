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

/// A patch of `side_mm` square in the plane z = 0, centred on the origin.
fn square_patch(side_mm: f64) -> Node {
    Node {
        centre_mm: DVec3::ZERO,
        uv_px: glam::DVec2::ZERO,
        tangent_u_mm: DVec3::X * side_mm,
        tangent_v_mm: DVec3::Y * side_mm,
        normal: DVec3::Z,
        uv: [0.0; 2],
        extent_mm: side_mm * std::f64::consts::FRAC_1_SQRT_2,
        area_mm2: side_mm * side_mm,
        power: side_mm * side_mm,
        cov_uv_px2: [1.0 / 12.0, 0.0, 1.0 / 12.0],
        cell: (0, 0),
    }
}

/// Integral of `Rd(|x_o - x|)` over the square patch by brute force, independent of the
/// edge formula: thin rings about `x_o`'s foot, each holding `2 pi (F(r_1) - F(r_0))`
/// (`F` from `rd_disc`, the table's own density) times the share of its circle inside
/// the square, counted at 2000 angles; divided by the area.
fn brute_mean(m: &Medium, side_mm: f64, x_o: DVec3) -> f64 {
    let (rings, angles) = (3000, 2000);
    let z = x_o.z;
    let reach = [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)]
        .map(|(a, b)| ((0.5 * side_mm * a - x_o.x).powi(2) + (0.5 * side_mm * b - x_o.y).powi(2)).sqrt())
        .into_iter()
        .fold(0.0, f64::max);
    let f = |r: f64| m.rd_disc((r * r + z * z).sqrt());
    let mut sum = 0.0;
    for i in 0..rings {
        // Rings finer near x_o (r ~ t^2), where a spike sits.
        let (t0, t1) = (f64::from(i) / f64::from(rings), f64::from(i + 1) / f64::from(rings));
        let (r0, r1) = (reach * t0 * t0, reach * t1 * t1);
        let r = 0.5 * (r0 + r1);
        let inside = (0..angles)
            .filter(|&k| {
                let a = 2.0 * PI * (f64::from(k) + 0.5) / f64::from(angles);
                let (x, y) = (x_o.x + r * a.cos(), x_o.y + r * a.sin());
                x.abs() < 0.5 * side_mm && y.abs() < 0.5 * side_mm
            })
            .count();
        sum += (f(r1) - f(r0)) * inside as f64 / f64::from(angles);
    }
    sum / (side_mm * side_mm)
}

/// The exact patch mean agrees with a brute-force integral wherever the exit point
/// falls: at the centre, near an edge and a corner, outside in a neighbour, off the
/// plane; for the dipole (bounded `Rd`) and the Monte Carlo table (a spike at `r -> 0`).
#[test]
fn exact_patch_mean_matches_brute_force_wherever_the_point_falls() {
    let side = 0.2;
    let media = [
        Medium::from_coefficients(0.17, 0.88, 1.0).unwrap(),
        Medium::from_coefficients(0.48, 1.01, 1.3).unwrap(),
        Medium::from_coefficients_in(dipolar_core::Model::monte_carlo(), 0.48, 1.01, 1.3).unwrap(),
        Medium::from_coefficients_in(dipolar_core::Model::monte_carlo(), 0.03, 3.0, 1.3).unwrap(),
    ];
    let points = [
        DVec3::ZERO,
        DVec3::new(0.099, 0.0, 0.0),
        DVec3::new(0.097, -0.098, 0.0),
        DVec3::new(0.03, 0.07, 0.0),
        DVec3::new(0.21, 0.05, 0.0),
        DVec3::new(0.3, 0.3, 0.0),
        DVec3::new(0.05, 0.0, 0.04),
    ];
    let mut worst: f64 = 0.0;
    for m in &media {
        for &x_o in &points {
            let (exact, brute) = (patch_mean_exact(m, &square_patch(side), x_o), brute_mean(m, side, x_o));
            assert!((exact / brute - 1.0).abs() < 2e-3, "{m:?} at {x_o}: exact {exact}, brute force {brute}");
            worst = worst.max((exact / brute - 1.0).abs());
        }
    }
    // Measured: 5.1e-4 with 3 nodes per piece (3.8e-4 with 4).
    eprintln!("exact patch mean: worst {worst:.1e} from brute force");
}

/// A fully lit plane returns `Rd_total` at every pixel, wherever its centre falls among
/// the projector's pixels, even for a Monte Carlo table index-matched (its exitance
/// spikes as `1 / r` within a scattering length; sampled at points, pixels read up to
/// 19 % high or low in a lattice of where their centres fell).
#[test]
fn fully_lit_plane_returns_rd_total_at_every_pixel_for_a_spiky_profile() {
    let mut s = slab();
    s.scene.skin.eta = 1.0;
    let table = dipolar_core::Model::monte_carlo();
    let (light, mut exits, (w, h)) = setup(&s, &[PatternImage::FullyLit], 12);
    for exit in exits.iter_mut().flatten() {
        // The shipped table (walked for eta 1.3) stands in: any spiky profile will do.
        exit.media = [(0.032, 0.74), (0.17, 0.88), (0.48, 1.01)]
            .map(|(sa, ss)| Medium::from_coefficients_in(table, sa, ss, 1.3).unwrap());
    }
    let e = exitance(&light, &exits, w, h, Accuracy::default(), &Counters::default(), &|_| ());
    let mut worst: f64 = 0.0;
    for (pixel, exit) in exits.iter().enumerate() {
        let Some(exit) = exit else { continue };
        for c in 0..3 {
            worst = worst.max((f64::from(e.get(pixel, c, 0)) / exit.media[c].rd() - 1.0).abs());
        }
    }
    // Measured: 0.28 % (sampling the patches at points, as before: 19 %).
    eprintln!("fully lit plane, spiky profile: worst pixel {:.2} % from Rd_total", 100.0 * worst);
    assert!(worst < 0.005, "worst pixel {:.2} % from Rd_total", 100.0 * worst);
}
