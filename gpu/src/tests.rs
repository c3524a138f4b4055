//! The passes on a flat face lit evenly, where the answers are known in closed form.
//! Needs a Vulkan adapter (lavapipe in CI, installed by `cargo xtask test`); without one
//! the tests say so and pass, except under `CI`, where they fail.

use crate::*;

fn gpu() -> Option<Gpu> {
    match Gpu::new() {
        Ok(g) => Some(g),
        Err(e) if std::env::var_os("CI").is_none() => {
            eprintln!("skipped: {e}");
            None
        }
        Err(e) => panic!("{e}"),
    }
}

/// A camera 500 mm in front of a plane z = 0, looking down -z; `w x h` texels.
fn camera(w: u32, h: u32) -> Pinhole {
    Pinhole {
        width: w,
        height: h,
        focal_px: 1000.0,
        centre_px: [0.5 * w as f32, 0.5 * h as f32],
        world_from_view: [[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]],
        position_mm: [0.0, 0.0, 500.0],
    }
}

struct Plane {
    depth: Vec<f32>,
    normals: Vec<[f32; 3]>,
    weights: Vec<f32>,
    positions: Vec<[f32; 3]>,
    uvs: Vec<[f32; 2]>,
    indices: Vec<u32>,
}

/// The plane in texture space with weights `w` per Gaussian and `rd_total` per texel.
fn plane(cam: &Pinhole, w: &[f32], rd_total: f32) -> Plane {
    let texels = (cam.width * cam.height) as usize;
    let mut weights = Vec::new();
    for _ in 0..texels * 3 {
        weights.extend_from_slice(w);
        weights.push(rd_total);
    }
    let mut positions = Vec::new();
    let mut uvs = Vec::new();
    let (gw, gh) = (cam.width + 1, cam.height + 1);
    for y in 0..gh {
        for x in 0..gw {
            let (px, py) = (x as f32, y as f32);
            let mm = 500.0 / cam.focal_px;
            positions.push([(px - cam.centre_px[0]) * mm, -(py - cam.centre_px[1]) * mm, 0.0]);
            uvs.push([px / cam.width as f32, py / cam.height as f32]);
        }
    }
    let mut indices = Vec::new();
    for y in 0..cam.height {
        for x in 0..cam.width {
            let i = y * gw + x;
            indices.extend_from_slice(&[i, i + 1, i + gw, i + 1, i + gw + 1, i + gw]);
        }
    }
    Plane {
        depth: vec![500.0; texels],
        normals: vec![[0.0, 0.0, 1.0]; texels],
        weights,
        positions,
        uvs,
        indices,
    }
}

fn face<'a>(cam: Pinhole, p: &'a Plane, variances: &'a [f32]) -> Face<'a> {
    Face {
        texels: cam,
        depth_mm: &p.depth,
        normals: &p.normals,
        weights: &p.weights,
        variances_mm2: variances,
        positions_mm: &p.positions,
        uvs: &p.uvs,
        indices: &p.indices,
    }
}

fn ambient_only(ambient: f32, subsurface: bool, shadows: bool) -> Lights {
    Lights {
        projectors: Vec::new(),
        spotlights: Vec::new(),
        ambient: [ambient; 3],
        shadows,
        subsurface,
        colour_matrix: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
    }
}

#[test]
fn even_light_on_a_plane_reflects_rd_total_and_blurs_nothing_away() {
    let Some(gpu) = gpu() else { return };
    let cam = camera(96, 64);
    let variances = [0.01, 0.1, 1.0, 4.0];
    let w = [0.1, 0.2, 0.15, 0.05];
    let p = plane(&cam, &w, 0.5);
    let lights = ambient_only(2.0, true, false);
    let out = gpu.render(&face(cam, &p, &variances), &lights, &Settings::default(), &cam).unwrap();
    assert_eq!(out.work.blur_passes, 8);
    assert_eq!((out.work.shadow_passes, out.work.local_passes), (0, 0));
    // Texel size 0.5 mm: 3 sigma of the widest Gaussian (6 mm) is 12 texels, so the
    // centre sees only lit texels and gets E sum w = 2 x 0.5.
    let centre = (32 * 96 + 48) as usize;
    for c in 0..3 {
        assert!((out.irradiance[centre][c] - 2.0).abs() < 1e-6);
        assert!((out.exitance[centre][c] - 1.0).abs() < 1e-4, "{:?}", out.exitance[centre]);
    }
    // The view from the same camera shows the texture.
    let i = out.image[centre];
    assert!((i[0] - 1.0).abs() < 1e-3 && i[3] == 1.0, "{i:?}");
    // Near the edge light is lost (nothing beyond the face), never gained.
    assert!(out.exitance[(32 * 96) as usize][0] < 0.9);
    assert!(out.exitance.iter().flatten().all(|v| v.is_finite() && *v <= 1.0 + 1e-4));
}

#[test]
fn without_subsurface_no_blur_runs_and_reflection_is_local() {
    let Some(gpu) = gpu() else { return };
    let cam = camera(32, 32);
    let p = plane(&cam, &[0.3], 0.4);
    let out = gpu
        .render(&face(cam, &p, &[1.0]), &ambient_only(1.0, false, true), &Settings::default(), &cam)
        .unwrap();
    assert_eq!((out.work.blur_passes, out.work.local_passes, out.work.shadow_passes), (0, 1, 0));
    assert!(out.exitance.iter().all(|e| (e[0] - 0.4).abs() < 1e-6));
}

#[test]
fn a_spotlight_lights_its_cone_and_casts_no_shadow_on_an_open_plane() {
    let Some(gpu) = gpu() else { return };
    let cam = camera(64, 64);
    let p = plane(&cam, &[0.5], 0.5);
    let mut lights = ambient_only(0.0, false, true);
    lights.spotlights.push(Spotlight {
        position_mm: [0.0, 0.0, 400.0],
        axis: [0.0, 0.0, -1.0],
        cone_rad: 0.02,
        softness_rad: 0.0,
        colour: [1.0, 0.5, 0.25],
        intensity: 1.0,
        reference_distance_mm: 400.0,
    });
    let out = gpu.render(&face(cam, &p, &[1.0]), &lights, &Settings::default(), &cam).unwrap();
    assert_eq!(out.work.shadow_passes, 1);
    let centre = 32 * 64 + 32;
    // Facing, at the reference distance, unshadowed: E = colour.
    let e = out.irradiance[centre];
    assert!((e[0] - 1.0).abs() < 1e-3 && (e[1] - 0.5).abs() < 1e-3, "{e:?}");
    // The cone (0.02 rad at 400 mm: radius 8 mm = 16 texels) ends inside the image.
    assert_eq!(out.irradiance[32 * 64 + 2], [0.0; 3]);
}

#[test]
fn a_resident_face_relit_again_matches_a_fresh_render() {
    let Some(gpu) = gpu() else { return };
    let cam = camera(48, 40);
    let p = plane(&cam, &[0.2, 0.3], 0.5);
    let variances = [0.1, 2.0];
    let f = face(cam, &p, &variances);
    let mut spot = ambient_only(0.1, true, true);
    spot.spotlights.push(Spotlight {
        position_mm: [0.0, 0.0, 400.0],
        axis: [0.0, 0.0, -1.0],
        cone_rad: 0.02,
        softness_rad: 0.005,
        colour: [1.0, 0.5, 0.25],
        intensity: 1.0,
        reference_distance_mm: 400.0,
    });
    let mut image = spot.clone();
    image.spotlights.clear();
    image.projectors.push(Projector {
        pinhole: Pinhole { width: 8, height: 8, focal_px: 20.0, centre_px: [4.0, 4.0], ..cam },
        intensity: 1.0,
        reference_distance_mm: 500.0,
        pattern: Pattern::Image((0..64).map(|i| [(i % 3) as f32, 1.0, 0.5]).collect()),
    });
    let plain = ambient_only(1.0, false, false);
    let mut renderer = gpu.renderer(&f, &Settings::default()).unwrap();
    // Shadows on, off, a pattern buffer that grows, subsurface off: each relight stands alone.
    for lights in [&spot, &image, &plain, &spot] {
        let work = renderer.relight(&gpu, lights).unwrap();
        let fresh = gpu.render(&f, lights, &Settings::default(), &cam).unwrap();
        assert_eq!(work, fresh.work);
        assert_eq!(gpu.read_exitance(&renderer).unwrap(), fresh.exitance);
    }
}

#[test]
fn bad_input_is_an_error_not_a_panic() {
    let Some(gpu) = gpu() else { return };
    let cam = camera(8, 8);
    let mut p = plane(&cam, &[0.5], 0.5);
    p.weights.pop();
    let e = gpu.render(&face(cam, &p, &[1.0]), &ambient_only(1.0, true, false), &Settings::default(), &cam);
    assert!(matches!(e, Err(GpuError::Input(_))), "{e:?}");
}

#[test]
fn a_lost_device_is_reported() {
    let Some(gpu) = gpu() else { return };
    assert_eq!(gpu.lost(), None);
    gpu.lose();
    let why = gpu.lost().expect("destroying the device reports it lost");
    assert!(why.contains("Destroyed"), "{why}");
}

#[test]
fn an_overlay_covers_the_face_by_its_opacity_and_a_part_draws_only_its_columns() {
    let Some(gpu) = gpu() else { return };
    let cam = camera(32, 24);
    let p = plane(&cam, &[0.5], 0.5);
    let f = face(cam, &p, &[1.0]);
    let lights = ambient_only(1.0, true, false);
    let mut plain = gpu.renderer(&f, &Settings::default()).unwrap();
    plain.relight(&gpu, &lights).unwrap();
    let mut covered = gpu.renderer(&f, &Settings::default()).unwrap();
    covered.relight(&gpu, &lights).unwrap();
    let texels = (cam.width * cam.height) as usize;
    // Left half of the texels opaque green, right half half-transparent blue.
    let overlay: Vec<[f32; 4]> =
        (0..texels)
            .map(|i| {
                if (i as u32 % cam.width) < cam.width / 2 {
                    [0.0, 1.0, 0.0, 1.0]
                } else {
                    [0.0, 0.0, 1.0, 0.5]
                }
            })
            .collect();
    covered.set_overlay(&gpu, Some(&overlay)).unwrap();
    let m = lights.colour_matrix;
    let shaded = gpu.draw_image(&cam, m, &mut [(&mut plain, None)]).unwrap();
    let over = gpu.draw_image(&cam, m, &mut [(&mut covered, None)]).unwrap();
    let at = |img: &[[f32; 4]], x: u32, y: u32| img[(y * cam.width + x) as usize];
    let s = at(&shaded, 24, 12);
    assert!(s[0] > 0.1 && s[3] == 1.0, "{s:?}");
    assert!((at(&over, 4, 12)[1] - 1.0).abs() < 1e-4 && at(&over, 4, 12)[0] < 1e-4, "opaque: the overlay");
    let half = at(&over, 24, 12);
    assert!(
        (half[0] - 0.5 * s[0]).abs() < 1e-3 && (half[2] - (0.5 * s[2] + 0.5)).abs() < 1e-3,
        "{half:?} {s:?}"
    );
    // A split: the plain face everywhere, then the covered one right of column 16.
    let split = gpu.draw_image(&cam, m, &mut [(&mut plain, None), (&mut covered, Some((16, 32)))]).unwrap();
    for y in [3, 12, 20] {
        assert_eq!(at(&split, 4, y), at(&shaded, 4, y), "left of the divider: untouched");
        assert_eq!(at(&split, 24, y), at(&over, 24, y), "right of it: the second face");
    }
    // Removing the overlay restores the shading; a wrong size is an error.
    covered.set_overlay(&gpu, None).unwrap();
    assert_eq!(gpu.draw_image(&cam, m, &mut [(&mut covered, None)]).unwrap(), shaded);
    assert!(matches!(covered.set_overlay(&gpu, Some(&overlay[1..])), Err(GpuError::Input(_))));
}
