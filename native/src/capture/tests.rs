//! Capture through the real GigE Vision stack: aravis' fake camera on 127.0.0.1 renders,
//! for whatever the capture loop has on the projector, the simulator's image at the
//! requested exposure (camera noise and clipping included). The camera is unplugged
//! mid-capture, the capture resumed, and the result fitted against the simulator's
//! ground truth beside a directly simulated capture of the same scene; a matte target
//! (what `dipolar measure-optics` reads) is captured the same way.

use super::journal::{JOURNAL, Journal};
use super::projector::{Cue, Projector};
use super::rig::Rig;
use super::session::{self, Operator, Plan};
use super::{FrameEncoding, MANIFEST, Patterns};
use crate::cmd::capture::AravisCamera;
use crate::fit::fit_capture;
use crate::fit::pixels::{Compensation, Reason};
use crate::scene::{self, LoadedScene};
use crate::sim::camera::{Counters, expose};
use crate::sim::run::{Options, Simulation, simulate};
use anyhow::Result;
use dipolar_camera::{FakeGvCamera, PortLock, Settings};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// The fake cameras listen on GigE Vision's one control port (3956 on 127.0.0.1), so one
/// at a time on this machine: the three captures run in turn inside one test, holding the
/// port's lock (`PortLock`, also held by the camera crate's own test). As three tests,
/// libtest's threads waited on the lock instead of running the CPU-bound tests beside them.
#[test]
fn through_gige_vision_one_fake_camera_at_a_time() {
    let _port = PortLock::acquire().expect("the fake camera's port lock");
    for (name, run) in [
        (
            "an unplugged camera, resumed, fits like a simulated capture",
            unplugged_camera_resumes_and_fits as fn(),
        ),
        ("a full disk stops the capture and loses nothing", full_disk_stops_the_capture_and_loses_nothing),
        ("calibration views recover the rig", calibration_views_recover_the_rig),
        ("a matte target reads as its simulated capture", matte_target_reads_as_its_simulated_capture),
        ("a Bayer camera's mosaic is recorded and fits", a_bayer_cameras_mosaic_is_recorded_and_fits),
    ] {
        let start = std::time::Instant::now();
        run();
        eprintln!("through GigE Vision: {name}: ok ({:.1} s)", start.elapsed().as_secs_f64());
    }
}

/// What the projector shows now: the image's index in the sequence (`None`: the
/// reflectance standard under the fully lit image) and the primary's channel.
type Shown = Arc<Mutex<(Option<usize>, usize)>>;

const BASE_US: f64 = 2000.0;

fn scene() -> LoadedScene {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/scenes");
    let text = std::fs::read_to_string(dir.join("default.toml")).unwrap();
    let text =
        text.split("[effects]").next().unwrap().replace("resolution = [640, 480]", "resolution = [320, 240]");
    let effects = "subsurface = true\nnoise = true\nsaturation = true\n";
    scene::parse(&format!("{text}\n[effects]\n{effects}"), &dir.join("x.toml")).unwrap()
}

/// A fake camera that renders `sim` for what `shown` says.
fn camera(sim: Arc<Simulation>, scene: Arc<LoadedScene>, shown: Shown) -> FakeGvCamera {
    let frames = Arc::new(std::sync::atomic::AtomicU64::new(0));
    FakeGvCamera::start("DIPOLARSIM", move |r| {
        let Some(format) = r.format else { return };
        let (image, channel) = *shown.lock().unwrap();
        let n = (r.width * r.height) as usize;
        if n != sim.standard.len() {
            return; // not configured to the rig's size yet
        }
        // A mono camera sees the primary shown; a Bayer one each photosite's colour.
        let w = r.width as usize;
        let colour = |i: usize| format.mosaic().map_or(channel, |cfa| cfa.channel_at(i % w, i / w));
        let radiance: Vec<f64> = match image {
            Some(k) => (0..n).map(|i| f64::from(sim.radiance.get(i, colour(i), k))).collect(),
            None => sim.standard.iter().map(|&v| f64::from(v)).collect(),
        };
        let s = &scene.scene;
        let seed = frames.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let relative = f64::from(r.exposure_us) / BASE_US;
        let readings =
            expose(&radiance, relative, &s.camera, &s.effects, 0x5eed + seed, &Counters::default());
        format.encode(&readings, r.data);
    })
    .unwrap()
}

/// The capture plan of `loaded`'s rig, patterns and exposures.
fn plan_of(loaded: &LoadedScene) -> Plan {
    let s = &loaded.scene;
    Plan {
        rig: Rig::of_scene(loaded),
        patterns: Patterns::of_scene(&s.patterns),
        exposures: s.capture.exposures.clone(),
        base_exposure_us: BASE_US,
        frame_encoding: FrameEncoding::Pnm16,
    }
}

/// A fake camera rendering `sim` (plugged in: `Some`), and what the projector shows it.
fn fake_camera(
    sim: &Arc<Simulation>,
    loaded: &Arc<LoadedScene>,
) -> (Shown, Arc<Mutex<Option<FakeGvCamera>>>) {
    let shown: Shown = Arc::new(Mutex::new((None, 0)));
    let fake = Arc::new(Mutex::new(Some(camera(sim.clone(), loaded.clone(), shown.clone()))));
    (shown, fake)
}

/// The simulated projector: it tells the fake camera what it shows, and pulls the
/// camera's plug at show number `unplug_at`.
struct SimProjector {
    sim: Arc<Simulation>,
    shown: Shown,
    shows: usize,
    unplug_at: Option<usize>,
    fake: Arc<Mutex<Option<FakeGvCamera>>>,
}

impl Projector for SimProjector {
    fn show(&mut self, cue: &Cue<'_>) -> Result<()> {
        self.shows += 1;
        if Some(self.shows) == self.unplug_at {
            self.fake.lock().unwrap().take();
        }
        let index =
            if cue.name == "standard" { None } else { self.sim.images.iter().position(|i| *i == cue.image) };
        *self.shown.lock().unwrap() = (index, cue.primary.map_or(0, |p| p.channel()));
        Ok(())
    }
}

struct Ready;
impl Operator for Ready {
    fn ready(&mut self, _: &str) -> Result<()> {
        Ok(())
    }
}

fn settings() -> Settings {
    Settings {
        region: Some([0, 0, 320, 240]),
        frame_rate_hz: Some(200.0),
        frame_timeout: Duration::from_millis(1500),
        ..Settings::default()
    }
}

fn median_ld_error(dir: &Path, sim: &Simulation) -> [f64; 3] {
    let face = fit_capture(dir, 1.3, dipolar_core::Model::Dipole, &Compensation::default(), &()).unwrap();
    let pixels: Vec<usize> = (0..face.mask.len())
        .filter(|&i| face.mask[i] == Reason::Fitted && sim.truth.mask[i] == 1.0)
        .collect();
    assert!(pixels.len() > 5000, "{} fitted pixels", pixels.len());
    [0, 1, 2].map(|c| {
        let mut e: Vec<f64> = pixels
            .iter()
            .map(|&i| (f64::from(face.fits[i].ld_mm[c]) / f64::from(sim.truth.ld_mm[i][c]) - 1.0).abs())
            .collect();
        e.sort_by(f64::total_cmp);
        e[e.len() / 2]
    })
}

/// The capture in `dir` (through GigE Vision) fits within 1.25 times (plus half a
/// point) the median `ld` error of the simulator's own capture of `sim` in `direct`;
/// both directories are removed.
fn fits_like_its_simulated_capture(what: &str, dir: &Path, direct: &Path, sim: &Simulation) {
    let through_gige = median_ld_error(dir, sim);
    let simulated = median_ld_error(direct, sim);
    eprintln!(
        "{what}median ld error: GigE Vision capture {through_gige:.4?}, simulated capture {simulated:.4?}"
    );
    for c in 0..3 {
        assert!(
            through_gige[c] <= 1.25 * simulated[c] + 0.005,
            "channel {c}: {:.4} through GigE Vision vs {:.4} simulated",
            through_gige[c],
            simulated[c]
        );
    }
    let _ = std::fs::remove_dir_all(dir);
    let _ = std::fs::remove_dir_all(direct);
}

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("dipolar-capture-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// A capture through GigE Vision survives an unplugged camera (`--resume`) and fits like
/// a simulated one.
fn unplugged_camera_resumes_and_fits() {
    let loaded = scene();
    let mesh = loaded.load_mesh().unwrap();
    let mut direct = simulate(&loaded, &mesh, &Options::default(), &());
    let direct_dir = temp("direct");
    super::write::write_simulated(&direct_dir, &direct_dir.join("scene.toml"), &loaded, &mut direct, &())
        .unwrap();
    let sim = Arc::new(direct);
    let loaded = Arc::new(loaded);
    let plan = plan_of(&loaded);
    let (shown, fake) = fake_camera(&sim, &loaded);
    let dir = temp("gige");
    let mut projector = SimProjector {
        sim: sim.clone(),
        shown: shown.clone(),
        shows: 0,
        unplug_at: Some(120),
        fake: fake.clone(),
    };

    // First session: the camera is unplugged at the 120th pattern shown.
    let mut cam = AravisCamera::open(Some("127.0.0.1"), &settings()).unwrap();
    let err =
        session::capture(&dir, plan.journal().unwrap(), &mut cam, &mut projector, &mut Ready, None, &())
            .unwrap_err();
    let message = format!("{err:#}");
    eprintln!("first session: {message}");
    assert!(message.contains("--resume") && message.contains("camera"), "{message}");
    assert!(!dir.join(MANIFEST).exists(), "an interrupted capture has no manifest");
    let journal = Journal::load(&dir).unwrap();
    let kept = journal.manifest.frames.len() + journal.manifest.standard_frames.len();
    assert!(kept > 40, "frames before the unplug are kept: {kept}");
    let before: Vec<(String, Vec<u8>)> = journal
        .manifest
        .frames
        .iter()
        .map(|f| (f.file.clone(), std::fs::read(dir.join(&f.file)).unwrap()))
        .collect();
    drop(cam);

    // Plugged in again: --resume records the rest and leaves what landed untouched.
    *fake.lock().unwrap() = Some(camera(sim.clone(), loaded.clone(), shown.clone()));
    projector.unplug_at = None;
    let mut cam = AravisCamera::open(Some("127.0.0.1"), &settings()).unwrap();
    let summary =
        session::capture(&dir, Journal::load(&dir).unwrap(), &mut cam, &mut projector, &mut Ready, None, &())
            .unwrap();
    assert_eq!(summary.frames_recorded + kept, (sim.images.len() + 1) * plan.exposures.len());
    assert!(!dir.join(JOURNAL).exists());
    for (file, bytes) in &before {
        assert_eq!(&std::fs::read(dir.join(file)).unwrap(), bytes, "{file} changed on resume");
    }
    super::validate(&dir).unwrap();
    eprintln!(
        "resumed: {} frames, {} shows in {:.1} s, latency {:?} (measured)",
        summary.frames_recorded, summary.shows, summary.sequence_s, summary.latency
    );
    drop(cam);
    fake.lock().unwrap().take();

    fits_like_its_simulated_capture("", &dir, &direct_dir, &sim);
}

/// A colour camera sending `BayerGR8` through GigE Vision: one frame per pattern and
/// exposure, demosaiced as recorded, the mosaic in the manifest; it fits like the
/// simulator's capture of the same 8-bit Bayer camera (`effects.bayer`).
fn a_bayer_cameras_mosaic_is_recorded_and_fits() {
    let mut loaded = scene();
    loaded.scene.camera.bit_depth = 8;
    loaded.scene.effects.bayer = true;
    loaded.scene.camera.bayer = "GR".into();
    let mesh = loaded.load_mesh().unwrap();
    let mut direct = simulate(&loaded, &mesh, &Options::default(), &());
    let direct_dir = temp("bayer-direct");
    super::write::write_simulated(&direct_dir, &direct_dir.join("scene.toml"), &loaded, &mut direct, &())
        .unwrap();
    let sim = Arc::new(direct);
    let loaded = Arc::new(loaded);
    let plan = plan_of(&loaded);
    let (shown, fake) = fake_camera(&sim, &loaded);
    let dir = temp("bayer-gige");
    let mut projector =
        SimProjector { sim: sim.clone(), shown, shows: 0, unplug_at: None, fake: fake.clone() };
    let settings = Settings { pixel_format: Some("BayerGR8".into()), ..settings() };
    let mut cam = AravisCamera::open(Some("127.0.0.1"), &settings).unwrap();
    let summary =
        session::capture(&dir, plan.journal().unwrap(), &mut cam, &mut projector, &mut Ready, None, &())
            .unwrap();
    let patterns = sim.images.len() + 1;
    assert_eq!(summary.shows, patterns - 1, "one show per pattern of the sequence, not one per primary");
    let manifest = super::validate(&dir).unwrap();
    let mosaic = manifest.mosaic.expect("the mosaic is recorded");
    assert_eq!((mosaic.layout.as_str(), mosaic.demosaic.as_str()), ("GR", "malvar-he-cutler-2004"));
    assert_eq!(manifest.camera.bit_depth, 8);
    drop(cam);
    fake.lock().unwrap().take();
    fits_like_its_simulated_capture("Bayer GR 8-bit, ", &dir, &direct_dir, &sim);
}

/// A matte target (`examples/scenes/optics-target.toml`, the sequence `dipolar
/// measure-optics` reads) captured through GigE Vision reads as its simulated capture:
/// as many stripe profiles and edge crossings, the same blur on each, and matte.
fn matte_target_reads_as_its_simulated_capture() {
    let scenes = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/scenes");
    let path = scenes.join("optics-target.toml");
    let text =
        std::fs::read_to_string(&path).unwrap().replace("resolution = [640, 480]", "resolution = [320, 240]");
    let loaded = scene::parse(&text, &path).unwrap();
    let mesh = loaded.load_mesh().unwrap();
    // One ray per pixel, as the target scenes are simulated (their header says why).
    let mut direct = simulate(&loaded, &mesh, &Options { supersample: 1, ..Options::default() }, &());
    let direct_dir = temp("target-direct");
    super::write::write_simulated(&direct_dir, &path, &loaded, &mut direct, &()).unwrap();
    let sim = Arc::new(direct);
    let loaded = Arc::new(loaded);
    let plan = plan_of(&loaded);
    let (shown, fake) = fake_camera(&sim, &loaded);
    let mut projector =
        SimProjector { sim: sim.clone(), shown, shows: 0, unplug_at: None, fake: fake.clone() };
    let dir = temp("target-gige");
    let mut cam = AravisCamera::open(Some("127.0.0.1"), &settings()).unwrap();
    session::capture(&dir, plan.journal().unwrap(), &mut cam, &mut projector, &mut Ready, None, &()).unwrap();
    drop(cam);
    fake.lock().unwrap().take();

    let (_, through) = crate::fit::target::read_target(&dir, &()).unwrap();
    let (_, simulated) = crate::fit::target::read_target(&direct_dir, &()).unwrap();
    let median = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
    };
    let edge_blur = |t: &crate::fit::target::TargetSamples| median(t.edges.iter().map(|e| e.0).collect());
    let stripe_blur = |t: &crate::fit::target::TargetSamples| {
        median(t.profiles.iter().map(|p| p.sigma_u_sq.sqrt()).collect())
    };
    eprintln!(
        "matte target: through GigE Vision {} profiles, {} edges, camera blur {:.3} px, stripes {:.3} px, misfit {:.4}; simulated {} / {} / {:.3} / {:.3} / {:.4}",
        through.profiles.len(),
        through.edges.len(),
        edge_blur(&through),
        stripe_blur(&through),
        through.median_misfit,
        simulated.profiles.len(),
        simulated.edges.len(),
        edge_blur(&simulated),
        stripe_blur(&simulated),
        simulated.median_misfit
    );
    let near = |a: f64, b: f64, tolerance: f64| (a / b - 1.0).abs() < tolerance;
    assert!(near(through.profiles.len() as f64, simulated.profiles.len() as f64, 0.1));
    assert!(near(through.edges.len() as f64, simulated.edges.len() as f64, 0.1));
    assert!(near(edge_blur(&through), edge_blur(&simulated), 0.05));
    assert!(near(stripe_blur(&through), stripe_blur(&simulated), 0.05));
    assert!(through.median_misfit < crate::fit::target::MATTE_MISFIT, "the target reads as matte");
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_dir_all(&direct_dir);
}

/// Mounts a tmpfs of `kib` KiB at `dir` (needs root), or says why not.
fn tmpfs(dir: &Path, kib: u32) -> std::result::Result<(), String> {
    std::fs::create_dir_all(dir).map_err(|e| e.to_string())?;
    let o = std::process::Command::new("mount")
        .args(["-t", "tmpfs", "-o", &format!("size={kib}k"), "tmpfs"])
        .arg(dir)
        .output()
        .map_err(|e| e.to_string())?;
    if o.status.success() { Ok(()) } else { Err(String::from_utf8_lossy(&o.stderr).into_owned()) }
}

/// A full disk stops the capture and loses nothing already written; with more room the
/// capture resumes.
fn full_disk_stops_the_capture_and_loses_nothing() {
    let root = temp("full-disk");
    let dir = root.join("capture");
    if let Err(e) = tmpfs(&root, 384) {
        // Without root (or in a container without mount rights) there is no small disk
        // to fill; docs/robustness.md says where this runs.
        eprintln!("SKIPPED: cannot mount a tmpfs at {}: {e}", root.display());
        return;
    }
    struct Unmount(PathBuf);
    impl Drop for Unmount {
        fn drop(&mut self) {
            let _ = std::process::Command::new("umount").arg(&self.0).status();
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
    let _unmount = Unmount(root.clone());
    // Frames of noise (incompressible): 64 x 48 x 6 bytes, about 18 kB each as PNG.
    let counter = Arc::new(std::sync::atomic::AtomicU64::new(1));
    let fake = FakeGvCamera::start("DIPOLARFULL", move |r| {
        let Some(format) = r.format else { return };
        let mut rng =
            dipolar_core::rng::XorShift::new(counter.fetch_add(1, std::sync::atomic::Ordering::Relaxed));
        let n = (r.width * r.height * format.channels()) as usize;
        let readings: Vec<f32> = (0..n).map(|_| rng.uniform() as f32).collect();
        format.encode(&readings, r.data);
    })
    .unwrap();
    let loaded = scene();
    let mut rig = Rig::of_scene(&loaded);
    rig.camera.pinhole.resolution = [64, 48];
    let plan = Plan {
        rig,
        patterns: Patterns {
            stripe_width: 4,
            stripe_gap: 4,
            orientation: "vertical".into(),
            gray_columns: true,
            gray_rows: false,
            references_every: 0,
        },
        exposures: vec![1.0],
        base_exposure_us: BASE_US,
        frame_encoding: FrameEncoding::Png16,
    };
    struct Nothing;
    impl Projector for Nothing {
        fn show(&mut self, _: &Cue<'_>) -> Result<()> {
            Ok(())
        }
    }
    let settings = Settings { region: Some([0, 0, 64, 48]), ..settings() };
    let mut cam = AravisCamera::open(Some(fake.address()), &settings).unwrap();
    let zero = Some(Duration::ZERO);
    let err = session::capture(&dir, plan.journal().unwrap(), &mut cam, &mut Nothing, &mut Ready, zero, &())
        .unwrap_err();
    let message = format!("{err:#}");
    eprintln!("full disk: {message}");
    assert!(message.contains("--resume"), "{message}");
    let journal = Journal::load(&dir).unwrap();
    let kept = journal.manifest.frames.len() + journal.manifest.standard_frames.len();
    let total = plan.journal().unwrap().manifest.sequence().unwrap().images().len() + 1;
    assert!(kept > 3 && kept < total, "{kept} of {total} frames landed before the disk filled");
    // No temporary files are left to eat the space.
    let leftovers: Vec<_> = std::fs::read_dir(dir.join("frames"))
        .unwrap()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().ends_with(".tmp"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
    // More room: the capture resumes and completes, the early frames untouched.
    let early: Vec<(String, String)> =
        journal.manifest.frames.iter().map(|f| (f.file.clone(), f.sha256.clone())).collect();
    let grown =
        std::process::Command::new("mount").args(["-o", "remount,size=4096k"]).arg(&root).status().unwrap();
    assert!(grown.success());
    let summary =
        session::capture(&dir, Journal::load(&dir).unwrap(), &mut cam, &mut Nothing, &mut Ready, zero, &())
            .unwrap();
    for (file, sha) in early {
        let f = summary.manifest.frames.iter().find(|f| f.file == file).unwrap();
        assert_eq!(f.sha256, sha, "{file}");
    }
    super::validate(&dir).unwrap();
}

/// Calibration views of a board through GigE Vision recover the rig.
fn calibration_views_recover_the_rig() {
    use crate::calibrate::session::{self as calibration, Board};
    use crate::calibrate::{Intrinsics, Pose};
    use dipolar_core::sequence::{PatternImage, SequenceSpec};
    use nalgebra::{Rotation3, Vector3};
    // A camera with a mild barrel lens (up to ~4 px at the corners) and pixels 0.3 %
    // taller than wide: the rig file must carry both.
    let camera_k =
        Intrinsics { fx: 700.0, fy: 702.0, cx: 322.0, cy: 238.0, distortion: [-0.08, 0.0, 0.0, 0.0, 0.0] };
    let camera_lens = dipolar_core::camera::Distortion(camera_k.distortion);
    let projector_k = Intrinsics { fx: 1500.0, fy: 1500.0, cx: 512.0, cy: 400.0, distortion: [0.0; 5] };
    // Projector from camera: 100 mm to the right, turned to the board 600 mm ahead.
    let between = Pose {
        rotation: Rotation3::from_euler_angles(0.0, 0.167, 0.0),
        translation: Vector3::new(-100.0, 0.0, 10.0),
    };
    let board = Board { cols: 9, rows: 6, square_mm: 25.0 };
    let poses: Vec<Pose> = [
        (0.3, 0.1, 0.0),
        (-0.3, 0.2, 0.1),
        (0.1, -0.35, -0.1),
        (-0.2, -0.25, 0.05),
        (0.25, 0.3, 3.2),
        (0.0, 0.1, 0.2),
    ]
    .iter()
    .map(|&(ax, ay, az)| {
        let rotation = Rotation3::from_euler_angles(ax, ay, az);
        let centre = rotation * Vector3::new(100.0, 62.5, 0.0);
        Pose { rotation, translation: Vector3::new(0.0, 0.0, 600.0) - centre }
    })
    .collect();
    let sequence = SequenceSpec {
        width_px: 1024,
        height_px: 768,
        stripes: dipolar_core::StripePattern::new(8, 32, dipolar_core::Orientation::Vertical).unwrap(),
        gray_columns: true,
        gray_rows: true,
        references_every: 0,
    };
    // What each of a view's 4 samples per pixel sees (albedo, projector pixel if any),
    // traced when the operator has moved the board (outside the camera's frame callback,
    // which then only looks the pattern up: a callback that traced the board took long
    // enough under load to miss the capture's timeouts). The frames of a view differ
    // only in the pattern.
    type Samples = Vec<(f64, Option<(u32, u32)>)>;
    let (w, h) = (640usize, 480usize);
    let trace = move |pose: &Pose| -> Samples {
        let n = pose.rotation * Vector3::z();
        let mut samples = Vec::with_capacity(w * h * 4);
        for y in 0..h {
            for x in 0..w {
                for s in 0..4 {
                    let (u, v) =
                        (x as f64 + 0.25 + 0.5 * f64::from(s % 2), y as f64 + 0.25 + 0.5 * f64::from(s / 2));
                    let seen =
                        glam::DVec2::new((u - camera_k.cx) / camera_k.fx, (v - camera_k.cy) / camera_k.fy);
                    let ideal = camera_lens.undistort(seen).unwrap();
                    let d = Vector3::new(ideal.x, ideal.y, 1.0);
                    let t = n.dot(&pose.translation) / n.dot(&d);
                    let world = t * d;
                    let b = pose.rotation.inverse() * (world - pose.translation);
                    let (a, c) = ((b.x / 25.0).floor() as i64 + 1, (b.y / 25.0).floor() as i64 + 1);
                    let albedo = if !((0..=9).contains(&a) && (0..=6).contains(&c)) {
                        0.5
                    } else if (a + c) % 2 == 0 {
                        0.1
                    } else {
                        0.9
                    };
                    let q = between.rotation * world + between.translation;
                    let p = projector_k.pixel(q.x / q.z, q.y / q.z);
                    let inside = p[0] >= 0.0 && p[1] >= 0.0 && p[0] < 1024.0 && p[1] < 768.0;
                    samples.push((albedo, inside.then(|| (p[0] as u32, p[1] as u32))));
                }
            }
        }
        samples
    };
    // (the board as the current view holds it, the image on the projector)
    let state: Arc<Mutex<(Arc<Samples>, PatternImage)>> =
        Arc::new(Mutex::new((Arc::new(Vec::new()), PatternImage::Black)));
    let fill_state = state.clone();
    let fake = FakeGvCamera::start("DIPOLARCAL", move |r| {
        let Some(format) = r.format else { return };
        let (samples, image) = {
            let state = fill_state.lock().unwrap();
            (state.0.clone(), state.1)
        };
        if samples.len() != r.width as usize * r.height as usize * 4 {
            return; // no board yet, or not configured to the rig's size yet
        }
        let readings: Vec<f32> = samples
            .chunks_exact(4)
            .map(|pixel| {
                let sum: f64 = pixel
                    .iter()
                    .map(|&(albedo, p)| {
                        let lit = p.is_some_and(|(px, py)| sequence.is_lit(image, px, py));
                        albedo * if lit { 0.8 } else { 0.02 } + 0.01
                    })
                    .sum();
                sum as f32 / 4.0
            })
            .collect();
        format.encode(&readings, r.data);
    })
    .unwrap();
    struct Shows(Arc<Mutex<(Arc<Samples>, PatternImage)>>);
    impl Projector for Shows {
        fn show(&mut self, cue: &Cue<'_>) -> Result<()> {
            self.0.lock().unwrap().1 = cue.image;
            Ok(())
        }
    }
    /// The operator: holds the board in the next pose.
    struct Views<F>(Arc<Mutex<(Arc<Samples>, PatternImage)>>, Vec<Pose>, usize, F);
    impl<F: FnMut(&Pose) -> Samples> Operator for Views<F> {
        fn ready(&mut self, _: &str) -> Result<()> {
            let pose = self.1[self.2.min(self.1.len() - 1)];
            self.2 += 1;
            let samples = Arc::new((self.3)(&pose));
            self.0.lock().unwrap().0 = samples;
            Ok(())
        }
    }
    let settings = Settings { region: Some([0, 0, 640, 480]), ..settings() };
    let mut cam = AravisCamera::open(Some(fake.address()), &settings).unwrap();
    let solved = calibration::run(
        &mut cam,
        &mut Shows(state.clone()),
        &mut Views(state.clone(), poses.clone(), 0, trace),
        &sequence,
        &board,
        poses.len(),
        BASE_US,
        Duration::ZERO,
        0.99,
    )
    .unwrap();
    let (c, p) = (&solved.camera, &solved.projector);
    eprintln!(
        "camera {:?} rms {:.3} px; projector {:?} rms {:.3} px; pose {:?}; distortion {:?} px",
        c.intrinsics, c.rms_px, p.intrinsics, p.rms_px, solved.pose, solved.distortion_px
    );
    assert!((c.intrinsics.fx / camera_k.fx - 1.0).abs() < 0.01, "{:?}", c.intrinsics);
    assert!((p.intrinsics.fx / projector_k.fx - 1.0).abs() < 0.02, "{:?}", p.intrinsics);
    assert!(c.rms_px < 0.3 && p.rms_px < 1.0, "{} {}", c.rms_px, p.rms_px);
    assert!((solved.pose.translation - between.translation).norm() < 5.0, "{:?}", solved.pose);
    assert!(solved.pose.rotation.angle_to(&between.rotation) < 0.01, "{:?}", solved.pose);
    // The rig file is one a capture can use.
    solved.rig.check().unwrap();
    assert_eq!(solved.rig.camera.pinhole.resolution, [640, 480]);
    assert_eq!(solved.rig.camera.bit_depth, 16);
    let stored = &solved.rig.camera.pinhole;
    let k1 = stored.distortion.expect("the lens is stored")[0];
    assert!((k1 - camera_k.distortion[0]).abs() < 0.02, "k1 {k1}");
    assert!((stored.focal_y_px.unwrap() / stored.focal_px - 702.0 / 700.0).abs() < 0.002, "{stored:?}");
}

/// A capture resumed with a camera that delivers another colour arrangement (a Bayer
/// mosaic where the frames so far recorded every colour) is refused before anything is
/// shown or written: its frames would mix two kinds of reading.
#[test]
fn resuming_with_another_mosaic_is_refused() {
    struct Bayer;
    impl session::Camera for Bayer {
        fn sensor(&self) -> session::Sensor {
            session::Sensor::Mosaic(dipolar_core::camera::Cfa::Rg)
        }
        fn grab(&mut self, _: f64) -> Result<session::RawFrame> {
            anyhow::bail!("no frame may be asked for")
        }
    }
    struct Nothing;
    impl Projector for Nothing {
        fn show(&mut self, _: &Cue<'_>) -> Result<()> {
            anyhow::bail!("nothing may be shown")
        }
    }
    let loaded = scene();
    let dir = temp("mosaic-resume");
    let mut journal = plan_of(&loaded).journal().unwrap();
    journal.add(super::Frame {
        pattern: "standard".into(),
        exposure_index: 0,
        file: "frames/standard-e0.ppm".into(),
        sha256: String::new(),
    });
    std::fs::create_dir_all(&dir).unwrap();
    let err =
        session::capture(&dir, journal, &mut Bayer, &mut Nothing, &mut Ready, Some(Duration::ZERO), &())
            .unwrap_err();
    let message = format!("{err:#}");
    assert!(
        message.contains("recorded as every colour") && message.contains("a Bayer RG mosaic"),
        "{message}"
    );
    assert!(!dir.join(JOURNAL).exists(), "the journal is left as it was (not rewritten)");
    let _ = std::fs::remove_dir_all(&dir);
}
