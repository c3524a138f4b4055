//! The plane-to-image homography from point pairs: the normalised direct linear
//! transform (Hartley and Zisserman, Algorithm 4.2).

use nalgebra::{DMatrix, Matrix3};

/// The similarity that moves `points` to their centroid and scales their mean distance
/// to sqrt 2 (conditioning for the DLT).
fn normaliser(points: impl Iterator<Item = [f64; 2]> + Clone) -> Matrix3<f64> {
    let n = points.clone().count().max(1) as f64;
    let (sx, sy) = points.clone().fold((0.0, 0.0), |(a, b), p| (a + p[0], b + p[1]));
    let (mx, my) = (sx / n, sy / n);
    let d = points.map(|p| ((p[0] - mx).powi(2) + (p[1] - my).powi(2)).sqrt()).sum::<f64>() / n;
    let s = if d > 0.0 { std::f64::consts::SQRT_2 / d } else { 1.0 };
    Matrix3::new(s, 0.0, -s * mx, 0.0, s, -s * my, 0.0, 0.0, 1.0)
}

/// `H` with `to ~ H from` (homogeneous) over `pairs` (`from`, `to`), least squares in
/// the algebraic error; `None` for fewer than 4 pairs or a degenerate configuration.
pub fn homography(pairs: &[([f64; 2], [f64; 2])]) -> Option<Matrix3<f64>> {
    if pairs.len() < 4 {
        return None;
    }
    let (na, nb) = (normaliser(pairs.iter().map(|p| p.0)), normaliser(pairs.iter().map(|p| p.1)));
    let mut a = DMatrix::zeros(2 * pairs.len().max(5), 9);
    for (i, (from, to)) in pairs.iter().enumerate() {
        let f = na * nalgebra::Vector3::new(from[0], from[1], 1.0);
        let t = nb * nalgebra::Vector3::new(to[0], to[1], 1.0);
        let (x, y, u, v) = (f.x / f.z, f.y / f.z, t.x / t.z, t.y / t.z);
        let rows =
            [[-x, -y, -1.0, 0.0, 0.0, 0.0, u * x, u * y, u], [0.0, 0.0, 0.0, -x, -y, -1.0, v * x, v * y, v]];
        for (r, row) in rows.iter().enumerate() {
            for (c, value) in row.iter().enumerate() {
                a[(2 * i + r, c)] = *value;
            }
        }
    }
    let svd = a.svd(false, true);
    let v_t = svd.v_t?;
    let smallest = svd.singular_values.iter().enumerate().min_by(|a, b| a.1.total_cmp(b.1))?.0;
    let h = v_t.row(smallest);
    let hn = Matrix3::new(h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], h[8]);
    let h = nb.try_inverse()? * hn * na;
    let scale = h[(2, 2)];
    (scale.abs() > 1e-15 && h.iter().all(|v| v.is_finite())).then(|| h / scale)
}
