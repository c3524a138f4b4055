//! Writing a capture directory from a simulation: camera formation per frame
//! (exposure, black level, and noise and saturation as declared), the frames, the
//! ground truth, and the manifest last.

use super::{FORMAT, FileRef, Frame, FrameEncoding, MANIFEST, Manifest, Patterns, SATURATED, Source, Timing};
use crate::files::{sha256_hex, write_atomic};
use crate::imageio::{Channels, exr_bytes, rgb_channels};
use crate::progress::Progress;
use crate::scene::LoadedScene;
use crate::sim::camera::{self, expose};
use crate::sim::run::Simulation;
use anyhow::{Context, Result};
use dipolar_core::camera::mosaic::demosaic;
use rayon::prelude::*;
use std::collections::BTreeMap;
use std::path::Path;
use std::sync::atomic::Ordering;
use std::time::Instant;

/// Seed of frame `frame`, channel `channel`: noise is reproducible and independent
/// between frames and channels.
fn seed(frame: usize, channel: usize) -> u64 {
    0x5eed_0000_0000 + (frame as u64) * 3 + channel as u64
}

/// Writes `sim` of `scene` (read from `scene_path`) as a capture directory `dir`, frames
/// that clip at full scale (`effects.saturation`) as PPM ([`FrameEncoding::Pnm16`], the
/// encoding that decodes fastest). Returns the manifest; `work` gains camera counters
/// and `timings` the writing time.
pub fn write_simulated(
    dir: &Path,
    scene_path: &Path,
    scene: &LoadedScene,
    sim: &mut Simulation,
    progress: &dyn Progress,
) -> Result<Manifest> {
    write_simulated_as(dir, scene_path, scene, sim, FrameEncoding::Pnm16, progress)
}

/// [`write_simulated`] with frames that clip at full scale in `clipping` (PNG or PPM;
/// frames that do not clip are EXR whatever it says).
pub fn write_simulated_as(
    dir: &Path,
    scene_path: &Path,
    scene: &LoadedScene,
    sim: &mut Simulation,
    clipping: FrameEncoding,
    progress: &dyn Progress,
) -> Result<Manifest> {
    let s = &scene.scene;
    std::fs::create_dir_all(dir.join("frames")).with_context(|| format!("creating {}", dir.display()))?;
    std::fs::create_dir_all(dir.join("truth"))
        .with_context(|| format!("creating {}/truth", dir.display()))?;
    // A directory with a manifest is complete: take the old one away before anything changes.
    match std::fs::remove_file(dir.join(MANIFEST)) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
        Err(e) => {
            return Err(e).with_context(|| format!("removing the old {}", dir.join(MANIFEST).display()));
        }
    }
    let start = Instant::now();
    let (w, h) = (sim.radiance.width, sim.radiance.height);
    let n = (w * h) as usize;
    let encoding =
        if s.effects.saturation && clipping.clips_at_full_scale() { clipping } else { FrameEncoding::Exr };
    let counters = camera::Counters::default();
    let exposures = &s.capture.exposures;
    // (pattern name, exposure index, radiance per channel) of every frame, then the standard.
    let jobs: Vec<(String, usize, Option<usize>)> = sim
        .images
        .iter()
        .enumerate()
        .flat_map(|(j, image)| (0..exposures.len()).map(move |e| (image.name(), e, Some(j))))
        .chain((0..exposures.len()).map(|e| ("standard".to_string(), e, None)))
        .collect();
    progress.stage("camera frames", jobs.len() as u64);
    let radiance = &sim.radiance;
    let standard = &sim.standard;
    let mosaic = s.camera.mosaic(&s.effects);
    let frames: Vec<Frame> = jobs
        .par_iter()
        .enumerate()
        .map(|(index, (pattern, e, image))| -> Result<Frame> {
            let value = |i: usize, c: usize| match image {
                Some(j) => f64::from(radiance.get(i, c, *j)),
                None => f64::from(standard[i]),
            };
            let rgb: Vec<[f32; 3]> = match mosaic {
                // One colour per photosite, exposed (noise, clipping) as the sensor records
                // it, then demosaiced as `dipolar capture` does a Bayer camera's frames.
                Some(cfa) => {
                    let plane: Vec<f64> =
                        (0..n).map(|i| value(i, cfa.channel_at(i % w as usize, i / w as usize))).collect();
                    let readings =
                        expose(&plane, exposures[*e], &s.camera, &s.effects, seed(index, 0), &counters);
                    let clip = s.effects.saturation.then_some(SATURATED);
                    demosaic(&readings, w as usize, h as usize, cfa, clip)
                }
                None => {
                    let channels: Vec<Vec<f32>> = (0..3)
                        .map(|c| {
                            let plane: Vec<f64> = (0..n).map(|i| value(i, c)).collect();
                            expose(&plane, exposures[*e], &s.camera, &s.effects, seed(index, c), &counters)
                        })
                        .collect();
                    (0..n).map(|i| [channels[0][i], channels[1][i], channels[2][i]]).collect()
                }
            };
            let file = format!("frames/{pattern}-e{e}.{}", encoding.extension());
            let bytes = encoding.bytes(w, h, &rgb)?;
            write_atomic(&dir.join(&file), &bytes)?;
            progress.advance(1);
            Ok(Frame { pattern: pattern.clone(), exposure_index: *e, file, sha256: sha256_hex(&bytes) })
        })
        .collect::<Result<_>>()?;
    let (standard_frames, frames): (Vec<Frame>, Vec<Frame>) =
        frames.into_iter().partition(|f| f.pattern == "standard");
    sim.work.push(("noise: random draws".into(), counters.noise_draws.load(Ordering::Relaxed)));
    sim.work.push(("saturation: samples clipped".into(), counters.clipped.load(Ordering::Relaxed)));
    sim.timings.push(("camera formation and frames".into(), start.elapsed().as_secs_f64()));

    let start = Instant::now();
    progress.stage("ground truth", 1);
    let t = &sim.truth;
    let mut truth = BTreeMap::new();
    let maps: Vec<(&str, Channels)> = vec![
        ("sigma_a", rgb_channels(&t.sigma_a)),
        ("sigma_s_prime", rgb_channels(&t.sigma_s_prime)),
        ("ld", rgb_channels(&t.ld_mm)),
        ("rd", rgb_channels(&t.rd)),
        ("depth", vec![("Y", t.depth_mm.clone())]),
        ("normal", rgb_channels(&t.normal)),
        ("indirect", rgb_channels(&t.indirect)),
        ("mask", vec![("Y", t.mask.clone())]),
    ];
    for (name, channels) in maps {
        let refs: Vec<(&str, &[f32])> = channels.iter().map(|(c, v)| (*c, v.as_slice())).collect();
        let bytes = exr_bytes(w, h, &refs)?;
        let file = format!("truth/{name}.exr");
        write_atomic(&dir.join(&file), &bytes)?;
        truth.insert(name.to_string(), FileRef { file, sha256: sha256_hex(&bytes) });
    }
    sim.timings.push(("ground truth files".into(), start.elapsed().as_secs_f64()));

    let rig = super::rig::Rig::of_scene(scene);
    let scene_bytes = std::fs::read(scene_path).ok();
    let manifest = Manifest {
        format: FORMAT.into(),
        software: format!("dipolar {}", env!("CARGO_PKG_VERSION")),
        source: Source {
            kind: "simulated".into(),
            scene: Some(scene_path.display().to_string()),
            scene_sha256: scene_bytes.as_deref().map(sha256_hex),
            effects: s.effects.list().iter().filter(|(_, on)| *on).map(|(e, _)| e.to_string()).collect(),
        },
        camera: rig.camera,
        projector: rig.projector,
        patterns: Patterns::of_scene(&s.patterns),
        exposures: exposures.clone(),
        reflectance_standard: rig.reflectance_standard,
        reflectance_standard_plane: rig.reflectance_standard_plane,
        frame_encoding: encoding,
        mosaic: mosaic.map(super::MosaicRecord::of),
        frames,
        standard_frames,
        truth,
        timings_s: sim
            .timings
            .iter()
            .map(|(stage, seconds)| Timing { stage: stage.clone(), seconds: *seconds })
            .collect(),
    };
    let json = serde_json::to_string_pretty(&manifest).context("encoding the manifest")?;
    write_atomic(&dir.join(MANIFEST), format!("{json}\n").as_bytes())?;
    Ok(manifest)
}
