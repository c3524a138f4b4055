//! Rig calibration, the solver: camera and projector intrinsics with lens
//! distortion from views of a planar board, and the camera-projector pose.
//!
//! The usual projector-camera method (Zhang 2000 for each device; Moreno and Taubin
//! 2012 for the projector): the board's corners are found in the camera image; the
//! structured light decoded on the board gives each camera pixel its projector
//! coordinate, and a homography fitted to the pixels around a corner (a *local*
//! homography: the board is flat, the lens distortion locally negligible) carries the
//! corner into the projector's image. Each device is then a camera that saw the same
//! board points; the pose between them follows from the per-view poses and is refined
//! with both devices' reprojection errors.
//!
//! Linear algebra is nalgebra's (SVD, inverses, rotations); the nonlinear refinement is
//! the `levenberg-marquardt` crate (MINPACK's algorithm).
//!
//! `corners.rs` finds a checkerboard's corners in a camera image. Not here yet:
//! capturing the views and the command (`dipolar calibrate`).

pub mod corners;
mod homography;
mod refine;
#[cfg(feature = "camera")]
pub mod session;
#[cfg(feature = "camera")]
pub mod views;
mod zhang;

#[cfg(test)]
mod tests;

pub use homography::homography;
pub use refine::refine;

use anyhow::{Result, bail};
use nalgebra::{Matrix3, Rotation3, Vector3};

/// A pinhole with Brown-Conrady distortion (radial `k1, k2, k3`, tangential `p1, p2`,
/// OpenCV's convention; the model is `dipolar_core::camera::lens`, which rigs and captures carry).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Intrinsics {
    /// Focal lengths, pixels.
    pub fx: f64,
    /// Focal lengths, pixels.
    pub fy: f64,
    /// Principal point, pixels (pixel `(u, v)` covers `[u, u+1) x [v, v+1)`).
    pub cx: f64,
    /// Principal point, pixels.
    pub cy: f64,
    /// `[k1, k2, p1, p2, k3]`.
    pub distortion: [f64; 5],
}

impl Intrinsics {
    /// The pixel of the normalised (undistorted) image point `(x, y)`.
    pub fn pixel(&self, x: f64, y: f64) -> [f64; 2] {
        use glam::DVec2;
        let lens = dipolar_core::camera::Distortion(self.distortion);
        let focal = DVec2::new(self.fx, self.fy);
        dipolar_core::camera::pixel_of(focal, DVec2::new(self.cx, self.cy), &lens, DVec2::new(x, y))
            .to_array()
    }

    /// The camera matrix (no distortion).
    pub fn matrix(&self) -> Matrix3<f64> {
        Matrix3::new(self.fx, 0.0, self.cx, 0.0, self.fy, self.cy, 0.0, 0.0, 1.0)
    }
}

/// Where the board was: board point `X` (z = 0 on the board) is `R X + t` in the
/// device's view space (x right, y down, z forward, mm).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// Rotation, board to view.
    pub rotation: Rotation3<f64>,
    /// Translation, mm.
    pub translation: Vector3<f64>,
}

impl Pose {
    /// The pixel at which `device` sees board point `(x, y)` (mm), if in front of it.
    pub fn project(&self, device: &Intrinsics, board: [f64; 2]) -> Option<[f64; 2]> {
        let p = self.rotation * Vector3::new(board[0], board[1], 0.0) + self.translation;
        (p.z > 1e-9).then(|| device.pixel(p.x / p.z, p.y / p.z))
    }
}

/// One device's calibration.
#[derive(Debug, Clone)]
pub struct Calibration {
    /// Intrinsics and distortion.
    pub intrinsics: Intrinsics,
    /// The board's pose in each view.
    pub poses: Vec<Pose>,
    /// Root-mean-square reprojection error over every corner, pixels.
    pub rms_px: f64,
    /// The same per view.
    pub view_rms_px: Vec<f64>,
}

/// Calibrates a device (camera, or projector seen through local homographies) from the
/// board's corner positions `board` (mm, z = 0) and where it saw them in each view
/// (`views[v][i]`: pixel of corner `i`, or `None` where not found). Needs at least
/// three views of at least six corners, not all parallel.
pub fn calibrate(board: &[[f64; 2]], views: &[Vec<Option<[f64; 2]>>]) -> Result<Calibration> {
    if views.len() < 3 {
        bail!("{} views: calibration needs at least 3 views of the board, at different tilts", views.len());
    }
    let mut homographies = Vec::new();
    for (v, seen) in views.iter().enumerate() {
        let pairs: Vec<([f64; 2], [f64; 2])> =
            board.iter().zip(seen).filter_map(|(b, s)| s.map(|s| (*b, s))).collect();
        if pairs.len() < 6 {
            bail!("view {v}: {} corners found, at least 6 are needed", pairs.len());
        }
        homographies.push(homography(&pairs).ok_or_else(|| anyhow::anyhow!("view {v}: degenerate corners"))?);
    }
    let k = zhang::intrinsics(&homographies)?;
    let initial = Intrinsics { fx: k.0, fy: k.1, cx: k.2, cy: k.3, distortion: [0.0; 5] };
    let poses: Vec<Pose> = homographies.iter().map(|h| zhang::pose(&initial, h)).collect();
    Ok(refine(board, views, initial, poses))
}

/// The pose of the projector relative to the camera, `p_projector = R p_camera + t`,
/// from both devices' poses of the same views: the median-free average of the
/// per-view estimates (rotations averaged through their sum's nearest rotation).
pub fn relative_pose(camera: &[Pose], projector: &[Pose]) -> Pose {
    let mut sum = Matrix3::zeros();
    let mut t = Vector3::zeros();
    for (c, p) in camera.iter().zip(projector) {
        let r = p.rotation * c.rotation.inverse();
        sum += r.matrix();
        t += p.translation - r * c.translation;
    }
    let n = camera.len().max(1) as f64;
    let svd = sum.svd(true, true);
    let (u, v_t) = (svd.u.unwrap_or_else(Matrix3::identity), svd.v_t.unwrap_or_else(Matrix3::identity));
    let mut r = u * v_t;
    if r.determinant() < 0.0 {
        let mut u = u;
        u.column_mut(2).neg_mut();
        r = u * v_t;
    }
    Pose { rotation: Rotation3::from_matrix_unchecked(r), translation: t / n }
}

/// The projector pixel of the camera point `corner`, from decoded correspondences
/// `(camera pixel, projector pixel)` around it: the homography fitted to them (local:
/// the board is flat and distortion is smooth across a small window), applied to the
/// corner. `None` with fewer than 8 correspondences or a degenerate window.
pub fn through_local_homography(corner: [f64; 2], around: &[([f64; 2], [f64; 2])]) -> Option<[f64; 2]> {
    if around.len() < 8 {
        return None;
    }
    let h = homography(around)?;
    let p = h * Vector3::new(corner[0], corner[1], 1.0);
    (p.z.abs() > 1e-12).then(|| [p.x / p.z, p.y / p.z])
}
