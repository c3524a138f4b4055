//! Report section: a face fitted from a simulated capture, relit under a new rig, against
//! the ground-truth head under the same rig (the paper's Figure 7 comparison), for each
//! parameter mode. Both images come from the CPU reference renderer, whose subsurface
//! integral is the simulator's, so the truth image is the simulator's physics with the
//! true geometry and coefficients; the fitted face brings its own geometry and maps.

use super::Report;
use super::renderer::view_error as error;
use crate::render::cpu::{self, Effects};
use crate::render::face::{self, Face, with_camera_uvs};
use crate::render::lights::Lights;
use crate::render::{Job, Mode, media, rig};
use crate::scene::LoadedScene;
use crate::scene::head::Mesh;
use crate::sim::run::Simulation;
use crate::sim::subsurface::Accuracy;
use anyhow::Result;
use dipolar_core::presets::preset;
use std::fmt::Write as _;
use std::path::Path;

/// The ground truth as a face: the simulator's truth maps and the scene's mesh.
fn truth_face(scene: &LoadedScene, mesh: &Mesh, sim: &Simulation) -> Face {
    let camera = scene.scene.camera.view().pinhole();
    let t = &sim.truth;
    Face {
        camera,
        eta: scene.scene.skin.eta,
        model: dipolar_core::Model::Dipole,
        depth_mm: t.depth_mm.clone(),
        normal: t.normal.clone(),
        sigma_a: t.sigma_a.clone(),
        sigma_s_prime: t.sigma_s_prime.clone(),
        fitted: t.mask.iter().map(|m| *m == 1.0).collect(),
        mesh: with_camera_uvs(mesh.clone(), &camera),
    }
}

pub fn against_truth(
    r: &mut Report,
    scene: &LoadedScene,
    mesh: &Mesh,
    sim: &Simulation,
    face_dir: &Path,
    quick: bool,
) -> Result<()> {
    let truth = truth_face(scene, mesh, sim);
    let fitted = face::load(face_dir)?;
    let rig_path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/lights/stripes-and-spots.toml");
    let loaded = rig::load(&rig_path)?;
    let lights = Lights::new(&loaded);
    let rr = &loaded.rig;
    let effects = Effects { shadows: rr.shadows, subsurface: rr.subsurface, colour_matrix: rr.colour_matrix };
    let accuracy = Accuracy::default();
    let view = truth.camera;
    let render = |face: &Face, mode: Mode, effects: Effects| -> Result<cpu::Output> {
        let media = media(face, mode)?;
        Ok(cpu::render(
            &Job { face, media: &media, lights: &lights, effects, view: &view },
            accuracy,
            &|_| {},
        ))
    };
    let reference = render(&truth, Mode::Varying, effects)?;
    // Shadow edges: pixels whose 7 x 7 neighbourhood holds both a texel the projector
    // cannot reach and one it can (its visibility alone: the projector fully lit, no
    // other light, no diffusion).
    let visibility_text = std::fs::read_to_string(&rig_path)?;
    let projector_only =
        visibility_text.split("# A warm").next().unwrap_or("").replace("width_px = 12", "width_px = 48");
    let visibility = rig::parse(&projector_only, &rig_path)?;
    let visibility_lights = Lights::new(&visibility);
    let local = Effects { subsurface: false, ..effects };
    let seen = |shadows: bool| -> Result<cpu::Output> {
        let media = media(&truth, Mode::Varying)?;
        let job = Job {
            face: &truth,
            media: &media,
            lights: &visibility_lights,
            effects: Effects { shadows, ..local },
            view: &view,
        };
        Ok(cpu::render(&job, accuracy, &|_| {}))
    };
    let (shadowed, open) = (seen(true)?, seen(false)?);
    let (w, h) = (view.width as usize, view.height as usize);
    let ratio: Vec<f64> = (0..w * h)
        .map(|i| {
            let (a, b) = (shadowed.irradiance[i], open.irradiance[i]);
            let (sa, sb) = (a.iter().sum::<f32>(), b.iter().sum::<f32>());
            if sb > 0.0 { f64::from(sa / sb) } else { f64::NAN }
        })
        .collect();
    let edge: Vec<bool> = (0..w * h)
        .map(|i| {
            let (x, y) = ((i % w) as i64, (i / w) as i64);
            let (mut dark, mut lit) = (false, false);
            for dy in -3..=3 {
                for dx in -3..=3 {
                    let (u, v) = (x + dx, y + dy);
                    if u >= 0 && v >= 0 && (u as usize) < w && (v as usize) < h {
                        let q = ratio[v as usize * w + u as usize];
                        dark |= q < 0.5;
                        lit |= q > 0.9;
                    }
                }
            }
            dark && lit
        })
        .collect();
    // Lips: where the true coefficients are the female lips' (Table 2, green absorption
    // 0.25 /mm against 0.17-0.18 elsewhere).
    let lips_g = preset("female-lips").map_or(0.25, |p| p.sigma_a[1]) as f32;
    let lips: Vec<bool> = truth.sigma_a.iter().map(|s| (s[1] - lips_g).abs() < 0.02).collect();
    let _ = writeln!(
        r.md,
        "\n## Relighting the fitted face against ground truth (the paper's Figure 7)\n\n\
         The face fitted above (default options) and the ground-truth head (true geometry and \
         coefficients from the simulator's truth maps), both relit by the CPU reference under \
         `examples/lights/stripes-and-spots.toml`, a rig the capture never saw (stripes at 20 \
         degrees, two spotlights, shadows). **Error**: relative RMSE of the fitted face's image \
         against the truth's, over the pixels both show, and over two regions: shadow edges \
         (pixels within 3 of both a texel the projector reaches and one in its shadow) and the lips (the true lips \
         coefficients). `average` is the fitted face's mean everywhere; `constant` a literature \
         set everywhere (Jensen's skin1 and skin2).\n\n\
         | mode | all skin | shadow edges | lips |\n|---|---|---|---|"
    );
    let mut modes = vec![("varying", Mode::Varying), ("average", Mode::Average)];
    if !quick {
        for name in ["skin1", "skin2"] {
            if let Some(p) = preset(name) {
                modes.push((
                    if name == "skin1" { "constant:skin1" } else { "constant:skin2" },
                    Mode::Constant(p),
                ));
            }
        }
    }
    for (name, mode) in modes {
        let out = render(&fitted, mode, effects)?;
        let (all, n_all) = error(&reference.image, &out.image, &|_| true);
        let (at_edges, n_edges) = error(&reference.image, &out.image, &|i| edge[i]);
        let (on_lips, n_lips) = error(&reference.image, &out.image, &|i| lips[i]);
        let _ = writeln!(
            r.md,
            "| {name} | {} ({n_all} px) | {} ({n_edges} px) | {} ({n_lips} px) |",
            super::pct(all),
            super::pct(at_edges),
            super::pct(on_lips)
        );
    }
    Ok(())
}
