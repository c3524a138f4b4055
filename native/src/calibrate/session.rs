//! A calibration session: views of the board, recorded through the capture loop's
//! camera and projector, solved into a rig file (`dipolar-rig/4`).

use super::views::{self, View};
use super::{Calibration, Intrinsics, Pose, calibrate, relative_pose};
use crate::capture::projector::Projector;
use crate::capture::rig::{RIG_FORMAT, Rig};
use crate::capture::session::{Camera, Operator};
use crate::capture::{CameraCalibration, Pinhole, Plane, ProjectorCalibration};
use anyhow::{Context, Result, bail};
use dipolar_core::sequence::SequenceSpec;
use nalgebra::Vector3;
use std::time::Duration;

/// The board and how to record it.
#[derive(Debug, Clone)]
pub struct Board {
    /// Inner corners along the board's long side and short side.
    pub cols: usize,
    /// Inner corners along the other side.
    pub rows: usize,
    /// Square side, mm.
    pub square_mm: f64,
}

impl Board {
    /// Corner `(i, j)` at `(i, j) * square_mm` on the board, board order.
    pub fn points(&self) -> Vec<[f64; 2]> {
        (0..self.rows)
            .flat_map(|j| (0..self.cols).map(move |i| [i as f64 * self.square_mm, j as f64 * self.square_mm]))
            .collect()
    }
}

/// What a session found.
#[derive(Debug, Clone)]
pub struct Solved {
    /// The rig file to write.
    pub rig: Rig,
    /// The camera's calibration (with distortion).
    pub camera: Calibration,
    /// The projector's.
    pub projector: Calibration,
    /// Projector from camera.
    pub pose: Pose,
    /// Largest shift lens distortion makes within each image, pixels (camera,
    /// projector): what a pinhole rig file leaves out.
    pub distortion_px: (f64, f64),
}

/// Largest distance between the distorted and the pinhole pixel over an image's border.
fn distortion_px(k: &Intrinsics, (w, h): (u32, u32)) -> f64 {
    let mut worst: f64 = 0.0;
    for t in 0..=20 {
        let f = f64::from(t) / 20.0;
        for (u, v) in [
            (f * f64::from(w), 0.0),
            (f * f64::from(w), f64::from(h)),
            (0.0, f * f64::from(h)),
            (f64::from(w), f * f64::from(h)),
        ] {
            let (x, y) = ((u - k.cx) / k.fx, (v - k.cy) / k.fy);
            let p = k.pixel(x, y);
            worst = worst.max((p[0] - u).hypot(p[1] - v));
        }
    }
    worst
}

/// Records `count` views (the operator moves the board between them; the last view is
/// where the reflectance standard will stand) and solves them.
#[expect(
    clippy::too_many_arguments,
    reason = "the capture loop's devices and operator plus the board and its views: one call site, each argument named"
)]
pub fn run(
    camera: &mut dyn Camera,
    projector: &mut dyn Projector,
    operator: &mut dyn Operator,
    sequence: &SequenceSpec,
    board: &Board,
    count: usize,
    exposure_us: f64,
    latency: Duration,
    reflectance_standard: f64,
) -> Result<Solved> {
    if count < 3 {
        bail!("--views {count}: at least 3 (8 or more, at different tilts, is better)");
    }
    let mut recorded: Vec<View> = Vec::new();
    for v in 0..count {
        let last = if v + 1 == count {
            " (last: where the reflectance standard will stand, facing the projector)"
        } else {
            ""
        };
        operator.ready(&format!(
            "View {} of {count}: hold the board still, tilted differently from before{last}.",
            v + 1
        ))?;
        let view =
            views::record(camera, projector, sequence, (board.cols, board.rows), exposure_us, latency, v)?;
        let decoded = view.projector.iter().filter(|p| p.is_some()).count();
        eprintln!("view {}: {} corners, {decoded} seen by the projector", v + 1, view.corners.len());
        recorded.push(view);
    }
    let (size, bits) = (recorded[0].size, recorded[0].bits);
    if recorded.iter().any(|v| v.size != size) {
        bail!("the camera's frame size changed between views");
    }
    solve(&recorded, board, size, bits, (sequence.width_px, sequence.height_px), reflectance_standard)
}

/// Solves recorded views: each device, then the pose between them, into a rig.
pub fn solve(
    recorded: &[View],
    board: &Board,
    camera_size: (u32, u32),
    bit_depth: u32,
    projector_size: (u32, u32),
    reflectance_standard: f64,
) -> Result<Solved> {
    let points = board.points();
    let camera_views: Vec<Vec<Option<[f64; 2]>>> =
        recorded.iter().map(|v| v.corners.iter().map(|c| Some(*c)).collect()).collect();
    let camera = calibrate(&points, &camera_views).context("calibrating the camera")?;
    let projector_views: Vec<Vec<Option<[f64; 2]>>> = recorded.iter().map(|v| v.projector.clone()).collect();
    let projector = calibrate(&points, &projector_views)
        .context("calibrating the projector (too few corners decoded: is the board lit by the projector?)")?;
    let pose = relative_pose(&camera.poses, &projector.poses);
    let pinhole = |k: &Intrinsics,
                   (w, h): (u32, u32),
                   world_from_view: [[f64; 3]; 3],
                   position: Vector3<f64>| Pinhole {
        resolution: [w, h],
        focal_px: k.fx,
        centre_px: [k.cx, k.cy],
        world_from_view,
        position_mm: [position.x, position.y, position.z],
        focal_y_px: Some(k.fy),
        distortion: Some(k.distortion),
    };
    // World = the camera's view space. The projector: p_p = R p_c + t.
    let r_t = pose.rotation.inverse();
    let projector_position = -(r_t * pose.translation);
    let m = r_t.matrix();
    let columns = [0, 1, 2].map(|c| [m[(0, c)], m[(1, c)], m[(2, c)]]);
    // The standard's plane: the last view's board, facing the projector.
    let last = camera.poses.last().context("no views")?;
    let mut normal = last.rotation * Vector3::z();
    if normal.dot(&(projector_position - last.translation)) < 0.0 {
        normal = -normal;
    }
    let rig = Rig {
        format: RIG_FORMAT.into(),
        camera: CameraCalibration {
            pinhole: pinhole(
                &camera.intrinsics,
                camera_size,
                [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
                Vector3::zeros(),
            ),
            bit_depth,
            black_level: 0.0,
            channels: vec!["R".into(), "G".into(), "B".into()],
            // Calibration measures neither blur nor brightness falloff (yet): a rig file
            // may be given them by hand.
            defocus: None,
            falloff: None,
        },
        projector: ProjectorCalibration {
            pinhole: pinhole(&projector.intrinsics, projector_size, columns, projector_position),
            black_level: 0.0,
            defocus: None,
            falloff: None,
        },
        reflectance_standard,
        reflectance_standard_plane: Plane {
            point_mm: [last.translation.x, last.translation.y, last.translation.z],
            normal: [normal.x, normal.y, normal.z],
        },
    };
    rig.check().context("the calibration")?;
    let distortion = (
        distortion_px(&camera.intrinsics, camera_size),
        distortion_px(&projector.intrinsics, projector_size),
    );
    Ok(Solved { rig, camera, projector, pose, distortion_px: distortion })
}
