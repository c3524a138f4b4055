//! The simulator's pipeline: from a scene to what reaches the camera for every image
//! of the sequence, with ground truth beside it. Each effect runs only when the scene
//! declares it, and its time and work are recorded (`Simulation::timings`, `work`).
//!
//! Stages: raster the camera's view (exit points, truth) -> the projector's emission
//! -> light samples in projector space (visibility = `shadows`) -> exitance:
//! `subsurface` ([`subsurface`]) or, without it, local reflection `Rd_total E` at each
//! pixel's footprint -> `indirect` ([`indirect`]) -> `specular_leak` ([`specular`]) ->
//! camera `defocus` -> the reflectance standard's reading. Camera formation (exposure,
//! black level, noise, saturation) happens per frame when the capture is written.
//! With `motion`, all of it once per pose the head takes ([`motion`]).

use crate::model::toward::{RENDER_NODES, Views};
use crate::progress::Progress;
use crate::scene::LoadedScene;
use crate::scene::head::Mesh;
use crate::scene::raster::Raster;
use crate::sim::emission::Emission;
use crate::sim::irradiance::{self, DirectIrradiance, direct_irradiance};
use crate::sim::lens_blur::{VaryingBlur, blur_image};
use crate::sim::light::LightSamples;
use crate::sim::pixel_area;
use crate::sim::subsurface::{self, Accuracy, Exit, Exitance};
use crate::sim::{indirect, motion, skin, specular};
use dipolar_core::Medium;
use dipolar_core::bvh::Bvh;
use dipolar_core::camera::Pinhole;
use dipolar_core::sequence::PatternImage;
use glam::DVec3;
use rayon::prelude::*;
use std::sync::atomic::Ordering;
use std::time::Instant;

/// Simulation settings that are not part of the scene (they trade accuracy for time).
#[derive(Debug, Clone, Copy)]
pub struct Options {
    /// Rays per camera pixel side for footprint irradiance (local reflection, specular).
    pub supersample: u32,
    pub accuracy: Accuracy,
}

impl Default for Options {
    fn default() -> Self {
        Self { supersample: 4, accuracy: Accuracy::default() }
    }
}

/// Camera-space ground truth, row-major per pixel.
#[derive(Debug, Clone, Default)]
pub struct Truth {
    pub sigma_a: Vec<[f32; 3]>,
    pub sigma_s_prime: Vec<[f32; 3]>,
    pub ld_mm: Vec<[f32; 3]>,
    pub rd: Vec<[f32; 3]>,
    /// Camera-space depth (z), mm; 0 where no skin.
    pub depth_mm: Vec<f32>,
    /// World-space unit normal.
    pub normal: Vec<[f32; 3]>,
    /// Indirect exitance, mean over the stripe images (0 without `indirect`).
    pub indirect: Vec<[f32; 3]>,
    /// 1 where the pixel sees skin.
    pub mask: Vec<f32>,
}

/// What reaches the camera, before camera formation.
#[derive(Debug, Clone)]
pub struct Simulation {
    pub images: Vec<PatternImage>,
    /// Exitance per pixel, channel and image (fraction of a white diffuser's `E = 1`).
    pub radiance: Exitance,
    /// The reflectance standard's reading under the fully lit image (all channels).
    pub standard: Vec<f32>,
    pub truth: Truth,
    /// Seconds per stage, in order.
    pub timings: Vec<(String, f64)>,
    /// Work per effect (counters), for the summary and tests.
    pub work: Vec<(String, u64)>,
}

/// Runs the simulator on `scene` and its `mesh`.
pub fn simulate(scene: &LoadedScene, mesh: &Mesh, options: &Options, progress: &dyn Progress) -> Simulation {
    let images = scene.sequence().images();
    if scene.scene.effects.motion {
        simulate_moving(scene, mesh, options, images, progress)
    } else {
        simulate_images(scene, mesh, options, images, progress)
    }
}

/// The `motion` effect: each group of patterns rendered with the rig moved by the
/// inverse of its pose ([`motion::groups`]), the exitance of every group put back in
/// the sequence's order. Ground truth is the head at the capture's pose
/// ([`motion::truth_pose`]: the first motion reference's, else at rest); the indirect truth is the mean over the groups'
/// stripe images, as recorded. Stage times and work are summed over the poses.
fn simulate_moving(
    scene: &LoadedScene,
    mesh: &Mesh,
    options: &Options,
    images: Vec<PatternImage>,
    progress: &dyn Progress,
) -> Simulation {
    let k = images.len();
    let clock = Instant::now();
    let groups = motion::groups(&scene.scene, k);
    progress.stage("rendering the head at its poses", groups.len() as u64);
    let camera = scene.scene.camera.view().pinhole();
    let (w, h) = (camera.width, camera.height);
    let n = (w * h) as usize;
    let mut radiance = Exitance::zeros(w, h, k);
    let mut standard = Vec::new();
    let mut timings: Vec<(String, f64)> = Vec::new();
    let mut work: Vec<(String, u64)> = Vec::new();
    let mut indirect = vec![[0.0f32; 3]; n];
    let mut stripes_seen = 0usize;
    let is_stripe = |j: &usize| matches!(images[*j], PatternImage::Stripe { .. });
    for group in &groups {
        let at_pose = LoadedScene { scene: motion::moved(&scene.scene, group.pose), ..scene.clone() };
        // A pixel's area is integrated across the stripe profile, which takes every
        // phase (`pixel_area`): a pose with a stripe image renders them all.
        let rendered: Vec<usize> = if group.images.iter().any(is_stripe) {
            let mut all: Vec<usize> = group.images.iter().copied().filter(|j| !is_stripe(j)).collect();
            all.extend((0..k).filter(|j| is_stripe(j)));
            all
        } else {
            group.images.clone()
        };
        let subset: Vec<PatternImage> = rendered.iter().map(|&j| images[j]).collect();
        let part = simulate_images(&at_pose, mesh, options, subset, &());
        let kk = rendered.len();
        let places: Vec<(usize, usize)> = group
            .images
            .iter()
            .map(|j| (*j, rendered.iter().position(|r| r == j).expect("rendered")))
            .collect();
        radiance.data.par_chunks_mut(3 * k).zip(part.radiance.data.par_chunks(3 * kk)).for_each(
            |(all, own)| {
                for c in 0..3 {
                    for &(j, jj) in &places {
                        all[c * k + j] = own[c * kk + jj];
                    }
                }
            },
        );
        let stripes = group.images.iter().filter(|j| is_stripe(j)).count();
        for (sum, own) in indirect.iter_mut().zip(&part.truth.indirect) {
            for c in 0..3 {
                sum[c] += own[c] * stripes as f32;
            }
        }
        stripes_seen += stripes;
        if standard.is_empty() {
            // The standard moves with the rig (it stands at the projector's look-at
            // point): every pose reads it alike.
            standard = part.standard;
        }
        add_up(&mut timings, part.timings);
        add_up(&mut work, part.work);
        progress.advance(1);
    }
    // Ground truth at the capture's pose: what the camera sees of the head there, its
    // normals turned with it.
    let pose = motion::truth_pose(&scene.scene, &images);
    let at_pose = LoadedScene { scene: motion::moved(&scene.scene, pose), ..scene.clone() };
    let seen = Raster::render(mesh, &at_pose.scene.camera.view().pinhole());
    let mut truth = truth_maps(&exit_points(&at_pose, mesh, &seen, &|_, _| true), &seen);
    let turn = glam::DMat3::from_rotation_x(pose.nod_rad);
    truth.normal.iter_mut().filter(|n| **n != [0.0; 3]).for_each(|n| {
        *n = (turn * glam::DVec3::from(n.map(f64::from))).as_vec3().to_array();
    });
    if stripes_seen > 0 {
        indirect.iter_mut().flatten().for_each(|v| *v /= stripes_seen as f32);
    }
    truth.indirect = indirect;
    let worst_um = groups.iter().map(|g| g.max_error_mm).fold(0.0, f64::max) * 1000.0;
    work.push(("motion: poses rendered".into(), groups.len() as u64));
    work.push(("motion: largest pose rounding, um".into(), worst_um.round() as u64));
    let rendered: f64 = timings.iter().map(|(_, t)| t).sum();
    timings
        .push(("motion (poses, truth at rest)".into(), (clock.elapsed().as_secs_f64() - rendered).max(0.0)));
    Simulation { images, radiance, standard, truth, timings, work }
}

/// Adds `more` to `into` by name, keeping the order names first appear in.
fn add_up<T: std::ops::AddAssign>(into: &mut Vec<(String, T)>, more: Vec<(String, T)>) {
    for (name, v) in more {
        match into.iter_mut().find(|(n, _)| *n == name) {
            Some((_, sum)) => *sum += v,
            None => into.push((name, v)),
        }
    }
}

/// The simulator at the scene's pose for `images`.
fn simulate_images(
    scene: &LoadedScene,
    mesh: &Mesh,
    options: &Options,
    images: Vec<PatternImage>,
    progress: &dyn Progress,
) -> Simulation {
    let s = &scene.scene;
    let effects = s.effects;
    let camera = s.camera.view().pinhole();
    let projector = s.projector.view().pinhole();
    let (w, h) = (camera.width, camera.height);
    let n = (w * h) as usize;
    let mut timings = Vec::new();
    let mut work = Vec::new();
    let mut clock = Instant::now();
    let mut lap = |name: &str, timings: &mut Vec<(String, f64)>| {
        timings.push((name.to_string(), clock.elapsed().as_secs_f64()));
        clock = Instant::now();
    };

    progress.stage("camera view and ground truth", 1);
    let seen = Raster::render(mesh, &camera);
    let exits = exit_points(scene, mesh, &seen, &|_, _| true);
    let eta = s.skin.eta;
    let (lo, hi) = mesh.bounds();
    let frame = scene.region_frame(lo, hi);
    let media_at = |p: DVec3, uv: [f64; 2]| media(scene, frame, p, uv);
    let mut truth = truth_maps(&exits, &seen);
    lap("camera view and ground truth", &mut timings);

    let emission = Emission::new(scene, &images);
    work.push(("projector_black: dark texels at the black level".into(), emission.black_texels));
    work.push(("defocus: projector texels blurred".into(), emission.blurred_texels));
    let light = (effects.subsurface || effects.indirect).then(|| {
        progress.stage("light samples in projector space", 1);
        let d0 = s.projector.view().distance_and_pixel_mm().0;
        let light = LightSamples::new(mesh, &projector, d0, &emission, effects.shadows);
        work.push(("light samples: layers peeled (no shadows)".into(), light.peeled_layers as u64));
        lap("light samples (visibility)", &mut timings);
        light
    });

    let mut footprint: Option<DirectIrradiance> = None;
    let direct_footprint = |work: &mut Vec<(String, u64)>| {
        progress.stage("direct irradiance per camera pixel", 1);
        let counters = irradiance::Counters::default();
        let e = direct_irradiance(scene, mesh, &images, &emission, options.supersample, &counters);
        work.push(("shadows: shadow-map lookups".into(), counters.shadow_tests.load(Ordering::Relaxed)));
        e
    };

    let mut radiance = if let (true, Some(light)) = (effects.subsurface, &light) {
        let seen_count = exits.iter().filter(|e| e.is_some()).count() as u64;
        progress.stage("subsurface scattering", seen_count);
        let counters = subsurface::Counters::default();
        let mut r =
            subsurface::exitance(light, &exits, w, h, options.accuracy, &counters, &|d| progress.advance(d));
        work.push(("subsurface: pyramid nodes".into(), counters.nodes.load(Ordering::Relaxed)));
        work.push(("subsurface: pixel patches".into(), counters.patches.load(Ordering::Relaxed)));
        lap("subsurface", &mut timings);
        // A camera pixel records the light over its area, not at the centre the sum
        // was evaluated at.
        let orientation = scene.stripes.orientation();
        let pixels = pixel_area::integrate(&mut r, &exits, &images, &camera, &projector, orientation);
        work.push(("subsurface: pixel areas integrated".into(), pixels));
        lap("pixel areas", &mut timings);
        r
    } else {
        let e = direct_footprint(&mut work);
        let mut r = Exitance::zeros(w, h, images.len());
        let k = r.images;
        for (i, exit) in exits.iter().enumerate() {
            let Some(exit) = exit else { continue };
            for c in 0..3 {
                let rd = exit.media[c].rd();
                for j in 0..k {
                    r.data[(i * 3 + c) * k + j] = (rd * e.irradiance[j][i]) as f32;
                }
            }
        }
        footprint = Some(e);
        lap("local reflection (no subsurface)", &mut timings);
        r
    };

    if let (true, Some(light)) = (effects.indirect, &light) {
        progress.stage("indirect light (one bounce)", 1);
        let bvh = Bvh::new(&mesh.positions, &mesh.triangles);
        let counters = indirect::Counters::default();
        let stripes: Vec<bool> = images.iter().map(|i| matches!(i, PatternImage::Stripe { .. })).collect();
        let rd_at = |p: DVec3, uv: [f64; 2]| media_at(p, uv).map_or([0.0; 3], |m| m.map(|m| m.rd()));
        truth.indirect =
            indirect::add_indirect(light, &exits, &rd_at, &bvh, &mut radiance, &stripes, &counters);
        work.push(("indirect: visibility rays".into(), counters.rays.load(Ordering::Relaxed)));
        lap("indirect", &mut timings);
    }

    if effects.specular_leak > 0.0 {
        let e = match footprint.take() {
            Some(e) => e,
            None => direct_footprint(&mut work),
        };
        progress.stage("specular leak", 1);
        let k = radiance.images;
        let mut lobes = 0u64;
        for (i, exit) in exits.iter().enumerate() {
            let Some(exit) = exit else { continue };
            let p = exit.position_mm;
            let to_light = (projector.position_mm - p).normalize();
            let to_camera = (camera.position_mm - p).normalize();
            lobes += 1;
            for j in 0..k {
                let v = specular::specular_reading(exit.normal, to_light, to_camera, e.irradiance[j][i], eta);
                let v = (effects.specular_leak * v) as f32;
                for c in 0..3 {
                    radiance.data[(i * 3 + c) * k + j] += v;
                }
            }
        }
        work.push(("specular_leak: lobes evaluated".into(), lobes));
        lap("specular leak", &mut timings);
    }

    let mut standard = standard_reading(scene, &camera, &projector);
    if effects.vignetting {
        // The lens passes less light towards the image's corners: every frame and the
        // standard's alike.
        progress.stage("camera vignetting", 1);
        let vignetting = s.camera.vignetting();
        let relative: Vec<f32> = (0..n)
            .map(|i| {
                let px = glam::DVec2::new(f64::from(i as u32 % w) + 0.5, f64::from(i as u32 / w) + 0.5);
                vignetting.relative(&camera, px) as f32
            })
            .collect();
        let k = radiance.images;
        radiance.data.par_chunks_mut(3 * k).zip(&relative).for_each(|(pixel, v)| {
            pixel.iter_mut().for_each(|x| *x *= v);
        });
        standard.iter_mut().zip(&relative).for_each(|(x, v)| *x *= v);
        work.push(("vignetting: pixels dimmed".into(), n as u64));
        lap("camera vignetting", &mut timings);
    }
    let lens = s.camera.defocus();
    if effects.defocus && !lens.is_sharp() {
        progress.stage("camera defocus", 1);
        let k = radiance.images;
        // Each pixel's blur from the distance of what it sees (the floor where it sees
        // nothing); without an aperture, one blur everywhere.
        let varying = (lens.aperture_mm > 0.0).then(|| {
            let sigmas: Vec<f64> =
                truth.depth_mm.iter().map(|&z| lens.sigma_px(f64::from(z), camera.focal_px)).collect();
            VaryingBlur::new(w, h, &sigmas)
        });
        let blur = |plane: &[f32]| match &varying {
            Some(varying) => varying.apply(plane),
            None => blur_image(plane, w, h, lens.floor_px),
        };
        let planes: Vec<Vec<f32>> = (0..3 * k)
            .into_par_iter()
            .map(|ck| {
                let plane: Vec<f32> = (0..n).map(|i| radiance.data[i * 3 * k + ck]).collect();
                blur(&plane)
            })
            .collect();
        for (ck, plane) in planes.iter().enumerate() {
            for (i, v) in plane.iter().enumerate() {
                radiance.data[i * 3 * k + ck] = *v;
            }
        }
        // The standard stands at the projector's look-at point.
        let look_at = DVec3::from(s.projector.look_at_mm);
        let standard_depth = camera.view_from_world(look_at).z;
        let sigma = lens.sigma_px(standard_depth, camera.focal_px);
        if sigma > 0.0 {
            standard = blur_image(&standard, w, h, sigma);
        }
        work.push(("defocus: camera planes blurred".into(), planes.len() as u64));
        lap("camera defocus", &mut timings);
    }
    Simulation { images, radiance, standard, truth, timings, work }
}

/// The skin's media (R, G, B) at `p_mm` in the region frame `frame`; `None` if the
/// scene's coefficients make no valid medium.
fn media(scene: &LoadedScene, frame: (DVec3, DVec3), p_mm: DVec3, uv: [f64; 2]) -> Option<[Medium; 3]> {
    media_in(scene.model, scene, frame, p_mm, uv)
}

/// [`media`] of transport model `model` (the scene's, or the scene's toward a view).
fn media_in(
    model: dipolar_core::Model,
    scene: &LoadedScene,
    frame: (DVec3, DVec3),
    p_mm: DVec3,
    uv: [f64; 2],
) -> Option<[Medium; 3]> {
    let (sa, ss) = skin::coefficients_at(scene, frame, p_mm, uv);
    match [0, 1, 2].map(|c| Medium::from_coefficients_in(model, sa[c], ss[c], scene.scene.skin.eta)) {
        [Ok(r), Ok(g), Ok(b)] => Some([r, g, b]),
        _ => None,
    }
}

/// The exit point of every camera pixel of `seen` that sees skin and that `keep(x, y)`
/// accepts (row-major, `None` elsewhere). Its media are what the camera records from
/// there: a Monte Carlo model with exit bands toward the pixel's own view direction
/// (`model::toward::Views`, the nearest of its render nodes), the dipole as it is.
pub fn exit_points(
    scene: &LoadedScene,
    mesh: &Mesh,
    seen: &Raster,
    keep: &(dyn Fn(u32, u32) -> bool + Sync),
) -> Vec<Option<Exit>> {
    let (lo, hi) = mesh.bounds();
    let frame = scene.region_frame(lo, hi);
    let w = seen.width;
    let eye = DVec3::from(scene.scene.camera.position_mm);
    let views = Views::new(scene.model, RENDER_NODES);
    (0..(seen.width * seen.height) as usize)
        .into_par_iter()
        .map(|i| {
            let (x, y) = (i as u32 % w, i as u32 / w);
            if !keep(x, y) {
                return None;
            }
            let surface = seen.surface(mesh, x, y)?;
            let cos_camera = surface.normal.dot((eye - surface.position_mm).normalize_or_zero());
            let model = views.toward(cos_camera);
            let media = media_in(model, scene, frame, surface.position_mm, surface.uv)?;
            Some(Exit { position_mm: surface.position_mm, normal: surface.normal, uv: surface.uv, media })
        })
        .collect()
}

/// Ground-truth maps of the exit points.
fn truth_maps(exits: &[Option<Exit>], seen: &Raster) -> Truth {
    let n = exits.len();
    let mut t = Truth {
        sigma_a: vec![[0.0; 3]; n],
        sigma_s_prime: vec![[0.0; 3]; n],
        ld_mm: vec![[0.0; 3]; n],
        rd: vec![[0.0; 3]; n],
        depth_mm: vec![0.0; n],
        normal: vec![[0.0; 3]; n],
        indirect: vec![[0.0; 3]; n],
        mask: vec![0.0; n],
    };
    for (i, exit) in exits.iter().enumerate() {
        let Some(e) = exit else { continue };
        t.sigma_a[i] = e.media.map(|m| m.sigma_a() as f32);
        t.sigma_s_prime[i] = e.media.map(|m| m.sigma_s_prime() as f32);
        t.ld_mm[i] = e.media.map(|m| m.ld_mm() as f32);
        t.rd[i] = e.media.map(|m| m.rd() as f32);
        t.depth_mm[i] = seen.depth_mm[i] as f32;
        t.normal[i] = e.normal.as_vec3().to_array();
        t.mask[i] = 1.0;
    }
    t
}

/// The reflectance standard (a white diffuser of the scene's reflectance, put in the
/// plane through the projector's look-at point facing the projector) under the fully
/// lit image: `rho cos(theta) (d0/d)^2` at each camera pixel, 0 where the projector
/// cannot reach.
fn standard_reading(scene: &LoadedScene, camera: &Pinhole, projector: &Pinhole) -> Vec<f32> {
    let s = &scene.scene;
    let rho = s.capture.reflectance_standard;
    let look_at = DVec3::from(s.projector.look_at_mm);
    let normal = (projector.position_mm - look_at).normalize();
    let d0 = (projector.position_mm - look_at).length();
    (0..camera.width * camera.height)
        .map(|i| {
            let px = glam::DVec2::new(f64::from(i % camera.width) + 0.5, f64::from(i / camera.width) + 0.5);
            let Some(p) = camera.ray_on_plane(px, look_at, normal) else { return 0.0 };
            let Some(q) = projector.project(p) else { return 0.0 };
            if q.x < 0.0
                || q.y < 0.0
                || q.x >= f64::from(projector.width)
                || q.y >= f64::from(projector.height)
            {
                return 0.0;
            }
            let to_projector = projector.position_mm - p;
            let d = to_projector.length();
            // The projector's own falloff lights the standard too.
            let brightness =
                if s.effects.falloff { s.projector.falloff().relative(projector, q) } else { 1.0 };
            (rho * brightness * normal.dot(to_projector / d).max(0.0) * (d0 / d).powi(2)) as f32
        })
        .collect()
}

#[cfg(test)]
mod tests;
