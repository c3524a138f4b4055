//! `dipolar measure-optics`: a rig's blur and flat field from its captures of a matte
//! target, written into a rig file.

use crate::capture::rig::{RIG_FORMAT, Rig};
use crate::capture::{CameraCalibration, Manifest, ProjectorCalibration};
use crate::fit::target::{self, MATTE_MISFIT, TargetSamples};
use crate::progress::{Bars, Progress};
use anyhow::{Context, Result, bail};
use dipolar_core::camera::measure::LensFit;
use std::path::PathBuf;
use std::process::ExitCode;

/// Measure the rig's optics (each lens's blur against distance, the projector's
/// brightness falloff and the camera's vignetting: a radial model each, and a brightness
/// map of 16 nodes across for what is not radial, such as a lamp's hot spot off the
/// centre) from captures of a flat matte target,
/// and write them into a rig file for `dipolar capture --rig` (and `dipolar fit
/// --optics` for captures made before).
///
/// Each TARGET is an ordinary capture (`dipolar capture`, or `dipolar simulate` of a
/// target scene) of a flat board whose surface scatters no light sideways: matte paint
/// or a ceramic tile, not paper, card or sintered PTFE, which spread light inside
/// themselves by a fraction of a millimetre (the measurement reports it: a target that
/// scatters bends the stripes' transfer away from a Gaussian's). The board must show a
/// sharp dark-bright edge inside the projector's light (its own border before a dark
/// background far behind, or a printed dark band): the camera's blur is measured there,
/// under uniform light, and taken off the stripes' blur to leave the projector's. Two
/// or more captures at different distances across the depth a face will stand in give
/// each lens's depth of field (one gives a constant blur), and separate the projector's
/// brightness map from the camera's by parallax. The board's own brightness must be
/// uniform, and it should fill the part of the image a face will: the maps beyond it are
/// only their neighbours' continuation.
///
/// The method: docs/method.md section 4, "Measuring the optics".
#[derive(clap::Args, Debug)]
#[command(after_help = "Examples:\n  \
    dipolar measure-optics near far middle --out rig-measured.json\n  \
    dipolar measure-optics near far --rig rig.json --out rig.json   (the calibrated rig, optics added)\n  \
    dipolar fit capture --out face --optics rig-measured.json")]
pub struct Args {
    /// Capture directories of the matte target, at one distance each.
    #[arg(required = true, value_name = "TARGET")]
    targets: Vec<PathBuf>,
    /// The rig file to add the optics to (default: the rig the first capture records).
    #[arg(long)]
    rig: Option<PathBuf>,
    /// The rig file to write (dipolar-rig/4; replaced atomically).
    #[arg(long)]
    out: PathBuf,
    /// No progress bar.
    #[arg(long, short)]
    quiet: bool,
}

pub fn run(args: &Args) -> Result<ExitCode> {
    let bars = Bars::new(args.quiet);
    let mut targets: Vec<TargetSamples> = Vec::new();
    // The first capture's manifest as recorded (its lenses, for the rig file) and as the
    // samples are (an ideal camera, when it has a lens: the images were undistorted).
    let mut first: Option<Manifest> = None;
    let mut first_ideal: Option<Manifest> = None;
    for dir in &args.targets {
        // The rig first (a manifest's headers), before reading any frame.
        let headers = crate::capture::validate_with(dir, crate::capture::Contents::Headers)
            .with_context(|| format!("target capture {}", dir.display()))?;
        if let Some(m) = &first
            && !same_rig((&m.camera, &m.projector), (&headers.camera, &headers.projector))
        {
            bail!(
                "target capture {}: its camera or projector is not the first capture's ({}); measure one rig at a time",
                dir.display(),
                args.targets[0].display()
            );
        }
        let (manifest, samples) = target::read_validated_target(dir, headers.clone(), &bars)
            .with_context(|| format!("target capture {}", dir.display()))?;
        first.get_or_insert(headers);
        first_ideal.get_or_insert(manifest);
        targets.push(samples);
    }
    bars.stage("", 0);
    let (first, ideal) = first.zip(first_ideal).context("no target captures")?;
    let mut rig = match &args.rig {
        Some(path) => {
            let rig = Rig::load(path)?;
            if !same_rig((&rig.camera, &rig.projector), (&first.camera, &first.projector)) {
                bail!(
                    "--rig {}: its camera or projector is not the one the target captures record; \
                     give the rig they were captured with",
                    path.display()
                );
            }
            rig
        }
        None => Rig {
            format: RIG_FORMAT.into(),
            camera: first.camera.clone(),
            projector: first.projector.clone(),
            reflectance_standard: first.reflectance_standard,
            reflectance_standard_plane: first.reflectance_standard_plane,
        },
    };
    let (camera, projector) = (ideal.camera.pinhole.pinhole(), ideal.projector.pinhole.pinhole());
    let measured = target::measure(&targets, &camera, &projector)?;
    outln!("target captures:");
    for t in &targets {
        outln!(
            "  {}: {} pixels decoded, {} stripe profiles, {} edge crossings, {} flat-field points, median misfit {:.4}{}",
            t.name,
            t.decoded,
            t.profiles.len(),
            t.edges.len(),
            t.flat.len(),
            t.median_misfit,
            if t.median_misfit > MATTE_MISFIT {
                "  (the stripes' transfer is not a Gaussian's: does the target scatter light inside itself?)"
            } else {
                ""
            }
        );
    }
    let lens = |name: &str, fit: &LensFit| -> Result<()> {
        let d = fit.defocus;
        let (near, far) = fit.distance_range_mm;
        if d.aperture_mm > 0.0 {
            outln!(
                "{name} blur: {:.3} px at focus {:.0} mm, pupil {:.2} mm (thin lens); rms misfit {:.3} px over {} of {} measurements, {near:.0}-{far:.0} mm",
                d.floor_px,
                d.focus_mm,
                d.aperture_mm,
                fit.rms_px,
                fit.kept,
                fit.given
            );
        } else {
            outln!(
                "{name} blur: {:.3} px at every distance (the distances measured, {near:.0}-{far:.0} mm, show no depth of field); rms misfit {:.3} px over {} of {} measurements",
                d.floor_px,
                fit.rms_px,
                fit.kept,
                fit.given
            );
        }
        Ok(())
    };
    lens("camera", &measured.camera)?;
    lens("projector", &measured.projector)?;
    outln!(
        "flat field: projector {:.1} % dimmer at its corners, camera {:.1} % beyond its natural cos^4; rms misfit {:.2} %",
        100.0 * measured.projector_falloff.corner,
        100.0 * measured.camera_falloff.corner,
        100.0 * measured.flat_rms_radial
    );
    let span = |f: &dipolar_core::camera::Falloff| {
        f.map.as_ref().map(|m| {
            let (lo, hi) = m.values.iter().fold((f64::MAX, 0.0f64), |(a, b), v| (a.min(*v), b.max(*v)));
            format!("{} x {} nodes, {lo:.3} to {hi:.3}", m.columns, m.rows)
        })
    };
    if let (Some(p), Some(c)) = (span(&measured.projector_falloff), span(&measured.camera_falloff)) {
        outln!(
            "  beyond the radial models, brightness maps: projector {p}, camera {c}; rms misfit {:.2} %",
            100.0 * measured.flat_rms
        );
    }
    rig.format = RIG_FORMAT.into();
    measured.optics().apply_to(&mut rig.camera, &mut rig.projector);
    rig.check().context("the measured optics do not make a valid rig file")?;
    let json = serde_json::to_string_pretty(&rig)?;
    crate::files::write_atomic(&args.out, format!("{json}\n").as_bytes())
        .with_context(|| format!("writing {}", args.out.display()))?;
    outln!("wrote {}", args.out.display());
    Ok(ExitCode::SUCCESS)
}

/// Whether two calibrations (a capture's or a rig file's camera and projector) are one
/// rig: the same intrinsics and the same projector pose relative to the camera (the world
/// frame may differ: a target moved, or the rig did).
fn same_rig(
    a: (&CameraCalibration, &ProjectorCalibration),
    b: (&CameraCalibration, &ProjectorCalibration),
) -> bool {
    let intrinsics = |(c, p): (&CameraCalibration, &ProjectorCalibration)| {
        [&c.pinhole, &p.pinhole].map(|p| (p.resolution, p.focal_px, p.focal_y_px, p.centre_px, p.distortion))
    };
    let relative = |(c, p): (&CameraCalibration, &ProjectorCalibration)| {
        let (c, p) = (c.pinhole.pinhole(), p.pinhole.pinhole());
        let to_camera = c.world_from_view_rotation.transpose();
        (to_camera * p.world_from_view_rotation, to_camera * (p.position_mm - c.position_mm))
    };
    let ((ra, ta), (rb, tb)) = (relative(a), relative(b));
    intrinsics(a) == intrinsics(b) && ra.abs_diff_eq(rb, 1e-9) && ta.abs_diff_eq(tb, 1e-6)
}
