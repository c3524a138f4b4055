//! Finding a checkerboard's inner corners in a camera image: saddle points of the
//! smoothed image (where the Hessian's determinant is most negative), refined to
//! sub-pixel by the saddle of a quadratic fitted around each, then ordered into the
//! board's lattice by growing it from the corner nearest the middle.
//!
//! Order: corner `(i, j)` is at `j * cols + i`, `i` along the board's `cols` side (so
//! the board's sides must differ for the numbering to follow the board itself), never
//! mirrored (a board seen from the front keeps its handedness), and of the two half
//! turns the one whose first square (between corners (0, 0) and (1, 1)) is dark, when
//! the square counts tell them apart (one side odd, the other even, as 9 x 6 inner
//! corners); otherwise the one numbered along the image's +x.

use nalgebra::{Matrix2, Vector2};

/// A grey image, row-major, any linear unit.
pub struct Grey<'a> {
    /// Width, pixels.
    pub width: usize,
    /// Height, pixels.
    pub height: usize,
    /// Readings.
    pub data: &'a [f32],
}

fn blur(image: &Grey<'_>, sigma: f64) -> Vec<f64> {
    let r = (3.0 * sigma).ceil() as isize;
    let kernel: Vec<f64> = (-r..=r).map(|k| (-(k * k) as f64 / (2.0 * sigma * sigma)).exp()).collect();
    let sum: f64 = kernel.iter().sum();
    let (w, h) = (image.width as isize, image.height as isize);
    let at = |x: isize, y: isize, data: &dyn Fn(usize) -> f64| {
        data((y.clamp(0, h - 1) * w + x.clamp(0, w - 1)) as usize)
    };
    let src = |i: usize| {
        let v = f64::from(image.data[i]);
        if v.is_finite() { v } else { 0.0 }
    };
    let mut rows = vec![0.0; (w * h) as usize];
    for y in 0..h {
        for x in 0..w {
            rows[(y * w + x) as usize] =
                (-r..=r).map(|k| kernel[(k + r) as usize] * at(x + k, y, &src)).sum::<f64>() / sum;
        }
    }
    let mut out = vec![0.0; (w * h) as usize];
    for y in 0..h {
        for x in 0..w {
            out[(y * w + x) as usize] =
                (-r..=r).map(|k| kernel[(k + r) as usize] * at(x, y + k, &|i| rows[i])).sum::<f64>() / sum;
        }
    }
    out
}

/// Saddle points: sub-pixel positions and their strength.
fn saddles(image: &Grey<'_>) -> (Vec<([f64; 2], f64)>, Vec<f64>) {
    let (w, h) = (image.width, image.height);
    let s = blur(image, 1.5);
    let v = |x: usize, y: usize| s[y * w + x];
    let mut response = vec![0.0; w * h];
    for y in 1..h.saturating_sub(1) {
        for x in 1..w.saturating_sub(1) {
            let ixx = v(x + 1, y) - 2.0 * v(x, y) + v(x - 1, y);
            let iyy = v(x, y + 1) - 2.0 * v(x, y) + v(x, y - 1);
            let ixy = (v(x + 1, y + 1) - v(x + 1, y - 1) - v(x - 1, y + 1) + v(x - 1, y - 1)) / 4.0;
            response[y * w + x] = (ixy * ixy - ixx * iyy).max(0.0);
        }
    }
    let peak = response.iter().cloned().fold(0.0, f64::max);
    let mut found = Vec::new();
    let r = 3;
    for y in r + 2..h.saturating_sub(r + 2) {
        for x in r + 2..w.saturating_sub(r + 2) {
            let c = response[y * w + x];
            if c < 0.05 * peak {
                continue;
            }
            let is_max = (y - r..=y + r)
                .all(|yy| (x - r..=x + r).all(|xx| response[yy * w + xx] <= c || (xx, yy) == (x, y)));
            if !is_max {
                continue;
            }
            // The saddle of the quadratic fitted to the smoothed image in a 5 x 5 window:
            // gradient zero, [2a b; b 2c] d = -[dx; dy] (least squares by normal equations).
            let mut ata = nalgebra::Matrix6::<f64>::zeros();
            let mut atb = nalgebra::Vector6::<f64>::zeros();
            for dy in -2i32..=2 {
                for dx in -2i32..=2 {
                    let (fx, fy) = (f64::from(dx), f64::from(dy));
                    let row = nalgebra::Vector6::new(fx * fx, fx * fy, fy * fy, fx, fy, 1.0);
                    let value = v((x as i32 + dx) as usize, (y as i32 + dy) as usize);
                    ata += row * row.transpose();
                    atb += row * value;
                }
            }
            let Some(q) = ata.lu().solve(&atb) else { continue };
            let hessian = Matrix2::new(2.0 * q[0], q[1], q[1], 2.0 * q[2]);
            let Some(d) = hessian.lu().solve(&Vector2::new(-q[3], -q[4])) else { continue };
            if d.x.abs() > 1.0 || d.y.abs() > 1.0 {
                continue;
            }
            // Pixel (x, y) covers [x, x+1): its centre is x + 0.5.
            found.push(([x as f64 + 0.5 + d.x, y as f64 + 0.5 + d.y], c));
        }
    }
    (found, s)
}

/// The `cols x rows` inner corners of a checkerboard in `image`, in board order, or
/// `None` when the lattice is not found whole.
pub fn find(image: &Grey<'_>, cols: usize, rows: usize) -> Option<Vec<[f64; 2]>> {
    let (points, smooth) = saddles(image);
    if points.len() < cols * rows || cols < 2 || rows < 2 {
        return None;
    }
    let p = |k: usize| Vector2::new(points[k].0[0], points[k].0[1]);
    let nearest = |q: Vector2<f64>, radius: f64| {
        (0..points.len())
            .map(|k| (k, (p(k) - q).norm()))
            .filter(|(_, d)| *d < radius)
            .min_by(|a, b| a.1.total_cmp(&b.1))
    };
    // Seed: the saddle nearest the saddles' centroid; axes from its nearest neighbours.
    let centroid = (0..points.len()).map(p).sum::<Vector2<f64>>() / points.len() as f64;
    let seed = nearest(centroid, f64::INFINITY)?.0;
    let mut by_distance: Vec<(usize, f64)> =
        (0..points.len()).filter(|&k| k != seed).map(|k| (k, (p(k) - p(seed)).norm())).collect();
    by_distance.sort_by(|a, b| a.1.total_cmp(&b.1));
    let u = p(by_distance.first()?.0) - p(seed);
    let v = by_distance.iter().take(6).map(|(k, _)| p(*k) - p(seed)).min_by(|a, b| {
        (a.dot(&u) / (a.norm() * u.norm())).abs().total_cmp(&(b.dot(&u) / (b.norm() * u.norm())).abs())
    })?;
    // Grow the lattice: each known node predicts its four neighbours with the local axes.
    let mut lattice: std::collections::HashMap<(i32, i32), usize> = Default::default();
    let mut used = vec![false; points.len()];
    lattice.insert((0, 0), seed);
    used[seed] = true;
    let mut frontier = vec![(0i32, 0i32)];
    while let Some((i, j)) = frontier.pop() {
        let here = p(lattice[&(i, j)]);
        let axis = |di: i32, dj: i32, fallback: Vector2<f64>| {
            let forward = lattice.get(&(i + di, j + dj)).map(|&k| p(k) - here);
            let back = lattice.get(&(i - di, j - dj)).map(|&k| here - p(k));
            forward.or(back).unwrap_or(fallback)
        };
        let (lu, lv) = (axis(1, 0, u), axis(0, 1, v));
        for (di, dj, step) in [(1, 0, lu), (-1, 0, -lu), (0, 1, lv), (0, -1, -lv)] {
            let key = (i + di, j + dj);
            if lattice.contains_key(&key) {
                continue;
            }
            if let Some((k, _)) = nearest(here + step, 0.3 * step.norm())
                && !used[k]
            {
                used[k] = true;
                lattice.insert(key, k);
                frontier.push(key);
            }
        }
    }
    let (i0, i1) = (lattice.keys().map(|k| k.0).min()?, lattice.keys().map(|k| k.0).max()?);
    let (j0, j1) = (lattice.keys().map(|k| k.1).min()?, lattice.keys().map(|k| k.1).max()?);
    let (span_i, span_j) = ((i1 - i0 + 1) as usize, (j1 - j0 + 1) as usize);
    if lattice.len() != cols * rows {
        return None;
    }
    // Which lattice axis is the board's `cols` side: the one that long.
    let swap = if (span_i, span_j) == (cols, rows) {
        false
    } else if (span_i, span_j) == (rows, cols) {
        true
    } else {
        return None;
    };
    let mut ordered = vec![[0.0; 2]; cols * rows];
    for (&(i, j), &k) in &lattice {
        let (li, lj) = ((i - i0) as usize, (j - j0) as usize);
        let (bi, bj) = if swap { (lj, li) } else { (li, lj) };
        ordered[bj * cols + bi] = points[k].0;
    }
    let at = |o: &[[f64; 2]], i: usize, j: usize| Vector2::new(o[j * cols + i][0], o[j * cols + i][1]);
    // A board seen from the front keeps its handedness (x right and y down on the board
    // stay a right-handed pair in the image): undo a mirrored numbering.
    let (ex, ey) =
        (at(&ordered, cols - 1, 0) - at(&ordered, 0, 0), at(&ordered, 0, rows - 1) - at(&ordered, 0, 0));
    if ex.x * ey.y - ex.y * ey.x < 0.0 {
        for j in 0..rows {
            ordered[j * cols..(j + 1) * cols].reverse();
        }
    }
    // What is left is a half turn: the first square's colour tells (with one side's
    // square count odd and the other's even), else the numbering that runs along +x.
    let half_turn = if (cols + rows) % 2 == 1 {
        let centre = (at(&ordered, 0, 0) + at(&ordered, 1, 1)) / 2.0;
        let reference = (at(&ordered, 1, 0) + at(&ordered, 2.min(cols - 1), 1)) / 2.0;
        let value = |p: Vector2<f64>| {
            let (x, y) = (p.x.max(0.0) as usize, p.y.max(0.0) as usize);
            smooth[y.min(image.height - 1) * image.width + x.min(image.width - 1)]
        };
        value(centre) > value(reference)
    } else {
        (at(&ordered, cols - 1, 0) - at(&ordered, 0, 0)).x < 0.0
    };
    if half_turn {
        ordered.reverse();
    }
    Some(ordered)
}
