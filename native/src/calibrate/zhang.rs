//! Zhang's closed-form start (Zhang, "A flexible new technique for camera calibration",
//! PAMI 2000, section 3.1): intrinsics from the homographies of three or more views of
//! a plane, then each view's pose. Zero skew is assumed (square-grid sensors).

use super::{Intrinsics, Pose};
use anyhow::{Result, bail};
use nalgebra::{DMatrix, Matrix3, Rotation3};

/// `v_ij` of Zhang's eq. (7) for homography `h`.
fn v(h: &Matrix3<f64>, i: usize, j: usize) -> [f64; 6] {
    let (hi, hj) = (h.column(i), h.column(j));
    [
        hi[0] * hj[0],
        hi[0] * hj[1] + hi[1] * hj[0],
        hi[1] * hj[1],
        hi[2] * hj[0] + hi[0] * hj[2],
        hi[2] * hj[1] + hi[1] * hj[2],
        hi[2] * hj[2],
    ]
}

/// `(fx, fy, cx, cy)` from the views' homographies (board to image).
pub fn intrinsics(homographies: &[Matrix3<f64>]) -> Result<(f64, f64, f64, f64)> {
    // Two constraints per view, plus zero skew (B12 = 0).
    let mut a = DMatrix::zeros(2 * homographies.len() + 1, 6);
    for (k, h) in homographies.iter().enumerate() {
        let (v12, v11, v22) = (v(h, 0, 1), v(h, 0, 0), v(h, 1, 1));
        for c in 0..6 {
            a[(2 * k, c)] = v12[c];
            a[(2 * k + 1, c)] = v11[c] - v22[c];
        }
    }
    a[(2 * homographies.len(), 1)] = 1.0;
    let svd = a.svd(false, true);
    let v_t = svd.v_t.ok_or_else(|| anyhow::anyhow!("calibration: SVD failed"))?;
    let smallest =
        svd.singular_values.iter().enumerate().min_by(|a, b| a.1.total_cmp(b.1)).map(|m| m.0).unwrap_or(5);
    let b = v_t.row(smallest);
    let (b11, b12, b22, b13, b23, b33) = (b[0], b[1], b[2], b[3], b[4], b[5]);
    let den = b11 * b22 - b12 * b12;
    let v0 = (b12 * b13 - b11 * b23) / den;
    let lambda = b33 - (b13 * b13 + v0 * (b12 * b13 - b11 * b23)) / b11;
    let alpha = (lambda / b11).sqrt();
    let beta = (lambda * b11 / den).sqrt();
    let u0 = -b13 * alpha * alpha / lambda;
    if ![alpha, beta, u0, v0].iter().all(|x| x.is_finite()) || alpha <= 0.0 || beta <= 0.0 {
        bail!("calibration: the views do not fix the intrinsics (tilt the board more between views)");
    }
    Ok((alpha, beta, u0, v0))
}

/// The board's pose from its homography and the intrinsics (Zhang's section 3.1; the
/// rotation made orthonormal, appendix C).
pub fn pose(k: &Intrinsics, h: &Matrix3<f64>) -> Pose {
    let k_inv = k.matrix().try_inverse().unwrap_or_else(Matrix3::identity);
    let (h1, h2, h3) = (h.column(0).into_owned(), h.column(1).into_owned(), h.column(2).into_owned());
    let mut lambda = 1.0 / (k_inv * h1).norm();
    // The board is in front of the device.
    if (k_inv * h3).z * lambda < 0.0 {
        lambda = -lambda;
    }
    let (r1, r2) = (lambda * (k_inv * h1), lambda * (k_inv * h2));
    let r3 = r1.cross(&r2);
    let q = Matrix3::from_columns(&[r1, r2, r3]);
    let svd = q.svd(true, true);
    let r = svd.u.unwrap_or_else(Matrix3::identity) * svd.v_t.unwrap_or_else(Matrix3::identity);
    Pose { rotation: Rotation3::from_matrix_unchecked(r), translation: lambda * (k_inv * h3) }
}
