//! Nonlinear refinement of a device's calibration: every parameter (intrinsics,
//! distortion, each view's pose) against the reprojection error of every corner, by
//! Levenberg-Marquardt (Zhang 2000, section 3.3; the `levenberg-marquardt` crate).

use super::{Calibration, Intrinsics, Pose};
use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt};
use nalgebra::{DMatrix, DVector, Dyn, Owned, Rotation3, Vector3};

/// Parameters: `fx, fy, cx, cy, k1, k2, p1, p2`, then per view a rotation vector and a
/// translation. `k3` stays 0 (OpenCV's `CALIB_FIX_K3`): corners rarely reach the image's
/// far corners, where it would separate from `k2`, and free it trades off against `k1`
/// and `k2` (measured: `k1` -0.171 for a true -0.12 with `k3` free, on six central views).
const INTRINSIC: usize = 8;

struct Problem<'a> {
    board: &'a [[f64; 2]],
    views: &'a [Vec<Option<[f64; 2]>>],
    x: DVector<f64>,
}

fn unpack(x: &DVector<f64>, views: usize) -> (Intrinsics, Vec<Pose>) {
    let k = Intrinsics { fx: x[0], fy: x[1], cx: x[2], cy: x[3], distortion: [x[4], x[5], x[6], x[7], 0.0] };
    let poses = (0..views)
        .map(|v| {
            let o = INTRINSIC + 6 * v;
            Pose {
                rotation: Rotation3::from_scaled_axis(Vector3::new(x[o], x[o + 1], x[o + 2])),
                translation: Vector3::new(x[o + 3], x[o + 4], x[o + 5]),
            }
        })
        .collect();
    (k, poses)
}

fn pack(k: &Intrinsics, poses: &[Pose]) -> DVector<f64> {
    let mut x = vec![k.fx, k.fy, k.cx, k.cy];
    x.extend(&k.distortion[..4]);
    for p in poses {
        x.extend(p.rotation.scaled_axis().iter());
        x.extend(p.translation.iter());
    }
    DVector::from_vec(x)
}

/// Reprojection residuals (projected minus seen, pixels) of `x`; a corner behind the
/// device counts 1e6 pixels.
fn residuals(board: &[[f64; 2]], views: &[Vec<Option<[f64; 2]>>], x: &DVector<f64>) -> Vec<f64> {
    let (k, poses) = unpack(x, views.len());
    let mut r = Vec::new();
    for (pose, seen) in poses.iter().zip(views) {
        for (b, s) in board.iter().zip(seen) {
            let Some(s) = s else { continue };
            let p = pose.project(&k, *b).unwrap_or([1e6, 1e6]);
            r.push(p[0] - s[0]);
            r.push(p[1] - s[1]);
        }
    }
    r
}

impl LeastSquaresProblem<f64, Dyn, Dyn> for Problem<'_> {
    type ResidualStorage = Owned<f64, Dyn>;
    type JacobianStorage = Owned<f64, Dyn, Dyn>;
    type ParameterStorage = Owned<f64, Dyn>;

    fn set_params(&mut self, x: &DVector<f64>) {
        self.x.copy_from(x);
    }
    fn params(&self) -> DVector<f64> {
        self.x.clone()
    }
    fn residuals(&self) -> Option<DVector<f64>> {
        let r = residuals(self.board, self.views, &self.x);
        r.iter().all(|v| v.is_finite()).then(|| DVector::from_vec(r))
    }
    fn jacobian(&self) -> Option<DMatrix<f64>> {
        // Central differences, a step relative to each parameter's size.
        let base = residuals(self.board, self.views, &self.x);
        let mut j = DMatrix::zeros(base.len(), self.x.len());
        for c in 0..self.x.len() {
            let h = 1e-6 * self.x[c].abs().max(1e-2);
            let (mut up, mut down) = (self.x.clone(), self.x.clone());
            up[c] += h;
            down[c] -= h;
            let (ru, rd) = (residuals(self.board, self.views, &up), residuals(self.board, self.views, &down));
            for r in 0..base.len() {
                j[(r, c)] = (ru[r] - rd[r]) / (2.0 * h);
            }
        }
        j.iter().all(|v| v.is_finite()).then_some(j)
    }
}

/// Refines `initial` and `poses` against the corners `views` of `board`.
pub fn refine(
    board: &[[f64; 2]],
    views: &[Vec<Option<[f64; 2]>>],
    initial: Intrinsics,
    poses: Vec<Pose>,
) -> Calibration {
    let problem = Problem { board, views, x: pack(&initial, &poses) };
    let (solved, _) = LevenbergMarquardt::new().with_patience(200).minimize(problem);
    let (intrinsics, poses) = unpack(&solved.x, views.len());
    let mut all = Vec::new();
    let mut view_rms_px = Vec::new();
    for (v, seen) in views.iter().enumerate() {
        let r = residuals(board, std::slice::from_ref(seen), &{
            let mut x = pack(&intrinsics, &poses[v..=v]);
            x.resize_vertically_mut(INTRINSIC + 6, 0.0);
            x
        });
        view_rms_px.push(rms(&r));
        all.extend(r);
    }
    Calibration { intrinsics, poses, rms_px: rms(&all), view_rms_px }
}

fn rms(r: &[f64]) -> f64 {
    if r.is_empty() {
        return 0.0;
    }
    // Two residuals per corner: the rms of the corner's distance.
    (r.iter().map(|v| v * v).sum::<f64>() / (r.len() / 2).max(1) as f64).sqrt()
}
