//! Motion compensation (docs/method.md section 4, "A person who moves"): a capture whose
//! sequence has motion references (`SequenceSpec::references_every`) is brought back to
//! the pose of its first reference before the columns are decoded and the pixels fitted.
//!
//! Each reference is three phase-shifted sinusoidal fringes across the stripes; their
//! phase is the projector coordinate a pixel sees (modulo the fringes' period), whatever
//! the skin's reflectance, and subsurface scattering only lowers a long fringe's
//! contrast ([`reference_coordinates`]). The skin is
//! smooth on the scale of the motion, so what moves a pixel's stripe profile is the
//! projector coordinate it sees: under a small rigid motion `q = p + t + omega x (p - c)`
//! the camera ray meets the moved surface `(t + omega x (p - c)) . n / (d . n)` further
//! along `d`, which moves the coordinate by
//! `a (n . t + omega . ((p - c) x n))`, `a = (grad u . d) / (d . n)` ([`Design`]). Each
//! reference's change against the first, over every fitted pixel, gives its six motion
//! parameters by robust least squares ([`estimate`]); between references they follow a
//! spline through them in capture order ([`Curve`]). Each pixel's stripe readings
//! then sit at `k - shift_k` instead of `k` and are resampled back onto the integer
//! phases ([`resample`]) by a cubic through their neighbours. A pixel whose references
//! disagree with the rigid motion by more than [`MAX_RESIDUAL_PX`] saw something else
//! pass (an edge, the silhouette, a shadow), and one that would move faster than the
//! phases can follow cannot be resampled: both are masked `moved`.

use super::geometry::PixelGeometry;
use super::hdr::Merged;
use dipolar_core::camera::Pinhole;
use dipolar_core::sequence::{
    PatternImage, REFERENCE_PERIOD_PX, REFERENCE_SHIFTS, SequenceSpec, fringe_coordinate,
};
use dipolar_core::{Orientation, StripePattern};
use glam::DVec3;
use rayon::prelude::*;

/// A pixel whose reference coordinates stray this far (projector pixels) from the rigid
/// motion's is masked `moved` (the fringes read the coordinate to about 0.1 pixel rms on
/// skin, still).
pub const MAX_RESIDUAL_PX: f64 = 0.75;

/// The largest change of a pixel's shift between successive stripe phases (the last
/// and the first included, taken a period apart) that resampling follows: the readings
/// then stay at least a quarter of a phase apart and in order.
pub const MAX_SHIFT_STEP_PX: f64 = 0.75;

/// Smallest modulation `B / A` of a reference's readings for its coordinate to count
/// (a shadow, the background, noise: the fringes keep above 0.5 of it on skin).
const MIN_MODULATION: f64 = 0.2;

/// Smallest mean of a reference's readings, as a fraction of the fully lit one, for its
/// coordinate to count (it is half of it where the skin is lit).
const MIN_LIGHT: f64 = 0.2;

/// The rigid motion of the head at one reference, against the first.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Step {
    /// When it was taken: its images' mean place in the capture sequence.
    pub at: f64,
    /// `[t (mm), omega (radians)]` of `q = p + t + omega x (p - c)`, world axes.
    pub motion: [f64; 6],
    /// Root mean square of the pixels' misfit to the rigid motion, projector pixels.
    pub rms_px: f64,
    /// Pixels the motion was fitted to.
    pub pixels: usize,
}

/// The motion over the sequence.
#[derive(Debug, Clone, PartialEq)]
pub struct Estimate {
    /// The centre `c` of the rotations, mm (the mean of the pixels' points).
    pub centre_mm: DVec3,
    /// One per reference, the first at rest.
    pub steps: Vec<Step>,
}

impl Estimate {
    /// Each motion parameter's [`Curve`] through the steps.
    pub fn curves(&self) -> [Curve; 6] {
        let places: Vec<f64> = self.steps.iter().map(|s| s.at).collect();
        std::array::from_fn(|c| {
            Curve::new(&places, &self.steps.iter().map(|s| s.motion[c]).collect::<Vec<_>>())
        })
    }

    /// The motion at place `at` in the sequence.
    #[cfg(test)]
    pub fn at(&self, at: f64) -> [f64; 6] {
        self.curves().map(|c| c.at(at))
    }

    /// The largest displacement of the centre over the steps, mm (for the summary).
    pub fn largest_mm(&self) -> f64 {
        self.steps
            .iter()
            .map(|s| DVec3::new(s.motion[0], s.motion[1], s.motion[2]).length())
            .fold(0.0, f64::max)
    }
}

/// The cubic spline through `values[m]` at the ascending `places[m]` (twice
/// continuously differentiable, not-a-knot ends: the first two pieces and the last two
/// are one cubic each), held beyond the ends. Its slope is what stretches a profile: for a
/// sinusoid sampled every fifth of its period the spline's slope is within 9 % of the
/// true one's amplitude away from the ends (the test below; Catmull-Rom tangents, once
/// differentiable, about 23 %). The default rig's references every 5 stripes sample a 5 s
/// sway at a third of its period, where any cubic misses much more.
#[derive(Debug, Clone, PartialEq)]
pub struct Curve {
    places: Vec<f64>,
    values: Vec<f64>,
    slopes: Vec<f64>,
}

impl Curve {
    /// The spline through `values` at `places` (of the same length, ascending).
    pub fn new(places: &[f64], values: &[f64]) -> Curve {
        let n = places.len().min(values.len());
        let (x, y) = (&places[..n], &values[..n]);
        let slopes = match n {
            0 | 1 => vec![0.0; n],
            2 => vec![(y[1] - y[0]) / (x[1] - x[0]); 2],
            _ => {
                let h: Vec<f64> = x.windows(2).map(|w| w[1] - w[0]).collect();
                let d: Vec<f64> = (0..n - 1).map(|i| (y[i + 1] - y[i]) / h[i]).collect();
                if n == 3 {
                    // The parabola through the three.
                    let c = (d[1] - d[0]) / (h[0] + h[1]);
                    vec![d[0] - c * h[0], d[0] + c * h[0], d[1] + c * h[1]]
                } else {
                    not_a_knot_slopes(&h, &d)
                }
            }
        };
        Curve { places: x.to_vec(), values: y.to_vec(), slopes }
    }

    /// The curve at `at`.
    pub fn at(&self, at: f64) -> f64 {
        let (x, y, s) = (&self.places, &self.values, &self.slopes);
        let n = x.len();
        match n {
            0 => return 0.0,
            1 => return y[0],
            _ => {}
        }
        if at <= x[0] {
            return y[0];
        }
        if at >= x[n - 1] {
            return y[n - 1];
        }
        let i = x.windows(2).position(|w| at < w[1]).unwrap_or(n - 2);
        let h = x[i + 1] - x[i];
        let u = (at - x[i]) / h;
        let (u2, u3) = (u * u, u * u * u);
        (2.0 * u3 - 3.0 * u2 + 1.0) * y[i]
            + (u3 - 2.0 * u2 + u) * h * s[i]
            + (-2.0 * u3 + 3.0 * u2) * y[i + 1]
            + (u3 - u2) * h * s[i + 1]
    }
}

/// The slopes at the knots of the not-a-knot cubic spline with intervals `h` and
/// divided differences `d` (at least three intervals): the tridiagonal system of de
/// Boor's "A Practical Guide to Splines" (chapter IV), by the Thomas algorithm.
fn not_a_knot_slopes(h: &[f64], d: &[f64]) -> Vec<f64> {
    let n = h.len() + 1;
    let (mut lower, mut diag, mut upper, mut rhs) = (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let first = h[0] + h[1];
    (diag[0], upper[0]) = (h[1], first);
    rhs[0] = ((first + 2.0 * h[0]) * h[1] * d[0] + h[0] * h[0] * d[1]) / first;
    for i in 1..n - 1 {
        (lower[i], diag[i], upper[i]) = (h[i], 2.0 * (h[i - 1] + h[i]), h[i - 1]);
        rhs[i] = 3.0 * (h[i] * d[i - 1] + h[i - 1] * d[i]);
    }
    let last = h[n - 3] + h[n - 2];
    (lower[n - 1], diag[n - 1]) = (last, h[n - 3]);
    rhs[n - 1] = (h[n - 2] * h[n - 2] * d[n - 3] + (2.0 * last + h[n - 2]) * h[n - 3] * d[n - 2]) / last;
    for i in 1..n {
        let f = lower[i] / diag[i - 1];
        diag[i] -= f * upper[i - 1];
        rhs[i] -= f * rhs[i - 1];
    }
    let mut slopes = vec![0.0; n];
    slopes[n - 1] = rhs[n - 1] / diag[n - 1];
    for i in (0..n - 1).rev() {
        slopes[i] = (rhs[i] - upper[i] * slopes[i + 1]) / diag[i];
    }
    slopes
}

/// How the coordinate a pixel sees moves with the head: `shift = a (row . motion)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Design {
    /// `a (n, (p - c) x n)`: the shift per unit of each motion parameter, projector pixels.
    pub row: [f64; 6],
}

impl Design {
    /// A pixel's shift under `motion`, projector pixels across the stripes.
    pub fn shift_px(&self, motion: &[f64; 6]) -> f64 {
        self.row.iter().zip(motion).map(|(r, m)| r * m).sum()
    }

    /// The design of the pixel whose geometry is `g`, seen by `camera`, lit by
    /// `projector` across stripes of `orientation`, rotations about `centre`; `None`
    /// where the camera ray grazes the surface or the projector does not see it.
    pub fn of(
        g: &PixelGeometry,
        camera: &Pinhole,
        projector: &Pinhole,
        orientation: Orientation,
        centre: DVec3,
    ) -> Option<Design> {
        let p = g.position_mm;
        let d = (p - camera.position_mm).normalize_or_zero();
        let n = g.normal;
        let dn = d.dot(n);
        if dn.is_nan() || dn.abs() <= 0.2 {
            return None;
        }
        let across = |q: DVec3| {
            projector.project(q).map(|x| match orientation {
                Orientation::Vertical => x.x,
                Orientation::Horizontal => x.y,
            })
        };
        // The coordinate's gradient, by central differences (exact for a pinhole's
        // projection to second order; 0.01 mm is far below any pixel).
        let e = 0.01;
        let mut grad = DVec3::ZERO;
        for axis in 0..3 {
            let step = DVec3::AXES[axis] * e;
            grad[axis] = (across(p + step)? - across(p - step)?) / (2.0 * e);
        }
        let a = grad.dot(d) / dn;
        let lever = (p - centre).cross(n);
        let row = [a * n.x, a * n.y, a * n.z, a * lever.x, a * lever.y, a * lever.z];
        row.iter().all(|v| v.is_finite()).then_some(Design { row })
    }
}

/// The projector coordinate across the stripes (modulo [`REFERENCE_PERIOD_PX`]) that
/// each pixel of `merged` sees in motion reference `index`, from its three fringes'
/// summed brightness; `None` where they do not say it (too dark against the fully lit
/// reading `full`, too little modulation, not in the capture).
pub fn reference_coordinates(merged: &Merged, index: u32) -> Vec<Option<f64>> {
    let n = (merged.width * merged.height) as usize;
    let fringes: Option<Vec<&[[f32; 3]]>> =
        (0..REFERENCE_SHIFTS).map(|shift| merged.of(PatternImage::Fringe { index, shift })).collect();
    let (Some(fringes), Some(full)) = (fringes, merged.of(PatternImage::FullyLit)) else {
        return vec![None; n];
    };
    (0..n)
        .into_par_iter()
        .map(|i| {
            let readings = [0, 1, 2].map(|s| brightness(&fringes[s][i]));
            let (x, modulation) = fringe_coordinate(readings)?;
            let mean = readings.iter().sum::<f64>() / 3.0;
            (modulation >= MIN_MODULATION && mean >= MIN_LIGHT * brightness(&full[i])).then_some(x)
        })
        .collect()
}

/// `later - first` of two coordinates modulo the fringes' period, in `(-L/2, L/2]`.
fn moved_by(first: f64, later: f64) -> f64 {
    let half = REFERENCE_PERIOD_PX / 2.0;
    half - dipolar_core::stripes::wrap(half - (later - first), REFERENCE_PERIOD_PX)
}

/// Where each motion reference and each stripe image is in the capture sequence.
pub struct Places {
    /// Per reference, its images' mean place.
    pub references: Vec<f64>,
    /// Per stripe index, its place.
    pub stripes: Vec<f64>,
}

impl Places {
    /// The places of `sequence`'s references and stripes.
    pub fn of(sequence: &SequenceSpec) -> Places {
        let images = sequence.images();
        let place = |wanted: PatternImage| images.iter().position(|&i| i == wanted).map(|p| p as f64);
        let mut references = Vec::new();
        for index in 0.. {
            let at: Option<Vec<f64>> =
                (0..REFERENCE_SHIFTS).map(|shift| place(PatternImage::Fringe { index, shift })).collect();
            let Some(at) = at else { break };
            references.push(at.iter().sum::<f64>() / at.len() as f64);
        }
        let stripes = (0..sequence.stripes.period_px())
            .map(|index| place(PatternImage::Stripe { index }).unwrap_or(0.0))
            .collect();
        Places { references, stripes }
    }
}

fn brightness(v: &[f32; 3]) -> f64 {
    f64::from(v[0]) + f64::from(v[1]) + f64::from(v[2])
}

/// Each reference's coordinates ([`reference_coordinates`]), first to last.
pub type Coordinates = Vec<Vec<Option<f64>>>;

/// The coordinates of every reference of `places` in `merged`.
pub fn coordinates(merged: &Merged, places: &Places) -> Coordinates {
    (0..places.references.len() as u32).map(|index| reference_coordinates(merged, index)).collect()
}

/// Estimates the motion from the references' `coordinates`, at the pixels `usable` with
/// a design; `None` when there are fewer than two references, or too few pixels see
/// them (100).
pub fn estimate(
    coordinates: &Coordinates,
    usable: &(dyn Fn(usize) -> bool + Sync),
    designs: &[Option<Design>],
    places: &Places,
    centre_mm: DVec3,
) -> Option<Estimate> {
    if coordinates.len() < 2 {
        return None;
    }
    let first = &coordinates[0];
    let mut steps = vec![Step { at: places.references[0], motion: [0.0; 6], rms_px: 0.0, pixels: 0 }];
    for (m, later) in coordinates.iter().enumerate().skip(1) {
        let samples: Vec<([f64; 6], f64)> = (0..designs.len())
            .filter(|&i| usable(i))
            .filter_map(|i| Some((designs[i]?.row, moved_by(first[i]?, later[i]?))))
            .collect();
        if samples.len() < 100 {
            return None;
        }
        let (motion, rms_px) = robust_fit(&samples);
        steps.push(Step { at: places.references[m], motion, rms_px, pixels: samples.len() });
    }
    Some(Estimate { centre_mm, steps })
}

/// Least squares of `row . x = y` over `samples`, reweighted three times (Tukey's
/// biweight at 4.7 robust deviations, from the median absolute residual), with a ridge
/// of 1e-9 of the normal matrix's mean diagonal (motions no pixel sees stay 0).
/// Returns the parameters and the root mean square residual of the pixels kept.
fn robust_fit(samples: &[([f64; 6], f64)]) -> ([f64; 6], f64) {
    let mut weights = vec![1.0; samples.len()];
    let mut x = [0.0; 6];
    for _ in 0..4 {
        let mut a = [[0.0; 6]; 6];
        let mut b = [0.0; 6];
        for ((row, y), w) in samples.iter().zip(&weights) {
            for r in 0..6 {
                b[r] += w * row[r] * y;
                for c in 0..6 {
                    a[r][c] += w * row[r] * row[c];
                }
            }
        }
        let ridge = 1e-9 * (0..6).map(|i| a[i][i]).sum::<f64>() / 6.0;
        (0..6).for_each(|i| a[i][i] += ridge.max(f64::MIN_POSITIVE));
        x = solve6(a, b).unwrap_or([0.0; 6]);
        let residuals: Vec<f64> = samples.iter().map(|(row, y)| y - dot6(row, &x)).collect();
        let mut magnitudes: Vec<f64> = residuals.iter().map(|r| r.abs()).collect();
        magnitudes.sort_by(f64::total_cmp);
        let scale = (1.4826 * magnitudes[magnitudes.len() / 2]).max(1e-3);
        for (w, r) in weights.iter_mut().zip(&residuals) {
            let u = r / (4.685 * scale);
            *w = if u.abs() < 1.0 { (1.0 - u * u).powi(2) } else { 0.0 };
        }
    }
    let kept: Vec<f64> = samples
        .iter()
        .zip(&weights)
        .filter(|(_, w)| **w > 0.0)
        .map(|((row, y), _)| y - dot6(row, &x))
        .collect();
    let rms = (kept.iter().map(|r| r * r).sum::<f64>() / kept.len().max(1) as f64).sqrt();
    (x, rms)
}

fn dot6(a: &[f64; 6], b: &[f64; 6]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// `A x = b` by Gaussian elimination with partial pivoting; `None` if singular.
fn solve6(mut a: [[f64; 6]; 6], mut b: [f64; 6]) -> Option<[f64; 6]> {
    for col in 0..6 {
        let pivot = (col..6).max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs()))?;
        if a[pivot][col].is_nan() || a[pivot][col] == 0.0 {
            return None;
        }
        a.swap(col, pivot);
        b.swap(col, pivot);
        let (top, below) = a.split_at_mut(col + 1);
        let pivot_row = &top[col];
        for (offset, row) in below.iter_mut().enumerate() {
            let f = row[col] / pivot_row[col];
            for (x, p) in row[col..].iter_mut().zip(&pivot_row[col..]) {
                *x -= f * p;
            }
            b[col + 1 + offset] -= f * b[col];
        }
    }
    let mut x = [0.0; 6];
    for row in (0..6).rev() {
        let s: f64 = (row + 1..6).map(|k| a[row][k] * x[k]).sum();
        x[row] = (b[row] - s) / a[row][row];
    }
    x.iter().all(|v| v.is_finite()).then_some(x)
}

/// A profile read at phases `k - shift[k]` (`readings[k]`), resampled onto the integer
/// phases `0..P` (periodic in `P`): each by the cubic through the four readings around
/// it. `None` if the shifts change by more than [`MAX_SHIFT_STEP_PX`] between phases.
pub fn resample(readings: &[f64], shift: &[f64], out: &mut [f64]) -> Option<()> {
    let p = readings.len();
    if p < 4 || shift.len() != p || out.len() != p {
        return None;
    }
    for k in 0..p {
        if (shift[(k + 1) % p] - shift[k]).abs() > MAX_SHIFT_STEP_PX || !shift[k].is_finite() {
            return None;
        }
    }
    // The reading `j` (any integer) sits at `j - shift[j mod P]`.
    let at = |j: i64| j as f64 - shift[j.rem_euclid(p as i64) as usize];
    let value = |j: i64| readings[j.rem_euclid(p as i64) as usize];
    for (m, o) in out.iter_mut().enumerate() {
        let target = m as f64;
        // The reading just at or below the target: the shifts are below a period.
        let mut j = (target + shift[m]).floor() as i64;
        while at(j) > target {
            j -= 1;
        }
        while at(j + 1) <= target {
            j += 1;
        }
        let xs = [at(j - 1), at(j), at(j + 1), at(j + 2)];
        let ys = [value(j - 1), value(j), value(j + 1), value(j + 2)];
        *o = lagrange4(&xs, &ys, target);
    }
    Some(())
}

/// The cubic through four points, at `x`.
fn lagrange4(xs: &[f64; 4], ys: &[f64; 4], x: f64) -> f64 {
    let mut sum = 0.0;
    for i in 0..4 {
        let mut w = 1.0;
        for j in 0..4 {
            if i != j {
                w *= (x - xs[j]) / (xs[i] - xs[j]);
            }
        }
        sum += w * ys[i];
    }
    sum
}

/// What compensation did, for the mask and the summary.
pub struct Compensated {
    /// Per pixel: moved more than can be corrected.
    pub moved: Vec<bool>,
    /// The largest shift any fitted pixel's profile was resampled by, projector pixels.
    pub largest_shift_px: f64,
}

/// Brings every stripe image of `merged` (the whole image) back to the first
/// reference's pose under `estimate`, pixel by pixel, channel by channel; flags the
/// pixels that moved more than that corrects, or whose references (`coordinates`)
/// stray from the rigid motion by more than [`MAX_RESIDUAL_PX`] (something else passed).
pub fn compensate(
    merged: &mut Merged,
    stripes: &StripePattern,
    estimate: &Estimate,
    designs: &[Option<Design>],
    places: &Places,
    coordinates: &Coordinates,
) -> Compensated {
    let p = stripes.period_px() as usize;
    let curves = estimate.curves();
    let motions: Vec<[f64; 6]> =
        places.stripes.iter().map(|&at| curves.each_ref().map(|c| c.at(at))).collect();
    let slots: Vec<usize> = (0..p as u32)
        .map(|index| {
            merged.images.iter().position(|&i| i == PatternImage::Stripe { index }).expect("validated")
        })
        .collect();
    let n = (merged.width * merged.height) as usize;
    // Each reference's fringes per channel: their mean is the pixel's brightness under
    // half the light, wherever the skin it sees has moved to.
    let fringes: Vec<Vec<&[[f32; 3]]>> = (0..estimate.steps.len() as u32)
        .map(|index| {
            (0..REFERENCE_SHIFTS)
                .filter_map(|shift| merged.of(PatternImage::Fringe { index, shift }))
                .collect()
        })
        .collect();
    let reference_places: Vec<f64> = estimate.steps.iter().map(|s| s.at).collect();
    // Per reference and pixel, the brightness against the first reference's, averaged
    // over the 3 x 3 skin pixels around (the fringes' mean is as noisy as one reading:
    // unaveraged, the correction cost a still capture 7 % of its ld accuracy).
    let w = merged.width as usize;
    let h = n / w.max(1);
    let mean_at = |f: &[&[[f32; 3]]], i: usize| -> [f64; 3] {
        std::array::from_fn(|c| {
            f.iter().map(|image| f64::from(image[i][c])).sum::<f64>() / f.len().max(1) as f64
        })
    };
    // Each reference's fringe mean per pixel, once (the 3 x 3 average reads each nine times).
    let means: Vec<Vec<[f64; 3]>> =
        fringes.iter().map(|f| (0..n).into_par_iter().map(|i| mean_at(f, i)).collect()).collect();
    let ratios: Vec<Vec<[f64; 3]>> = fringes
        .iter()
        .zip(&means)
        .map(|(f, mean)| {
            (0..n)
                .into_par_iter()
                .map(|i| {
                    if f.is_empty() || fringes[0].is_empty() {
                        return [f64::NAN; 3];
                    }
                    let (x, y) = ((i % w) as i64, (i / w) as i64);
                    let mut sum = [0.0; 3];
                    let mut count = 0.0;
                    for (dx, dy) in (-1..=1).flat_map(|dy| (-1..=1).map(move |dx| (dx, dy))) {
                        let (u, v) = (x + dx, y + dy);
                        if u < 0 || v < 0 || u >= w as i64 || v >= h as i64 {
                            continue;
                        }
                        let j = v as usize * w + u as usize;
                        if designs[j].is_none() {
                            continue;
                        }
                        let (a, b) = (mean[j], means[0][j]);
                        if (0..3).all(|c| a[c].is_finite() && b[c].is_finite() && a[c] > 0.0 && b[c] > 0.0) {
                            (0..3).for_each(|c| sum[c] += a[c] / b[c]);
                            count += 1.0;
                        }
                    }
                    if count > 0.0 { sum.map(|v| v / count) } else { [f64::NAN; 3] }
                })
                .collect()
        })
        .collect();
    let strays = |i: usize, design: &Design| {
        let Some(first) = coordinates.first().and_then(|c| c[i]) else { return false };
        coordinates.iter().zip(&estimate.steps).skip(1).any(|(c, step)| {
            c[i].is_some_and(|x| (moved_by(first, x) - design.shift_px(&step.motion)).abs() > MAX_RESIDUAL_PX)
        })
    };
    // Per pixel: its new readings (`None`: it moved more than that corrects).
    let data = &merged.data;
    let new: Vec<Option<Option<Vec<[f32; 3]>>>> = (0..n)
        .into_par_iter()
        .map(|i| {
            let design = designs[i]?;
            if strays(i, &design) {
                return Some(None);
            }
            let shift: Vec<f64> = motions.iter().map(|m| design.shift_px(m)).collect();
            let (mut readings, mut out, mut values) = (vec![0.0; p], vec![0.0; p], vec![[0.0f32; 3]; p]);
            for c in 0..3 {
                // The brightness of what the pixel sees, against the first reference's,
                // through the sequence: each reading over it at its time.
                let gains: Vec<f64> = ratios.iter().map(|r| r[i][c]).collect();
                let curve =
                    gains.iter().all(|g| g.is_finite()).then(|| Curve::new(&reference_places, &gains));
                let gain = |k: usize| curve.as_ref().map_or(1.0, |c| c.at(places.stripes[k]));
                for (k, r) in readings.iter_mut().enumerate() {
                    *r = f64::from(data[slots[k]][i][c]) / gain(k);
                }
                if resample(&readings, &shift, &mut out).is_none() {
                    return Some(None);
                }
                for (k, v) in values.iter_mut().enumerate() {
                    v[c] = out[k] as f32;
                }
            }
            Some(Some(values))
        })
        .collect();
    let mut moved = vec![false; n];
    let mut largest = 0.0f64;
    for (i, values) in new.into_iter().enumerate() {
        match values {
            None => {}
            Some(None) => moved[i] = true,
            Some(Some(values)) => {
                let design = designs[i].expect("a design");
                largest = motions.iter().map(|m| design.shift_px(m).abs()).fold(largest, f64::max);
                for (k, v) in values.into_iter().enumerate() {
                    merged.data[slots[k]][i] = v;
                }
            }
        }
    }
    Compensated { moved, largest_shift_px: largest }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn resampling_undoes_a_known_shift_of_a_smooth_profile() {
        let p = 40;
        let profile = |x: f64| {
            1.0 + (2.0 * std::f64::consts::PI * x / 40.0).cos()
                + 0.3 * (4.0 * std::f64::consts::PI * x / 40.0).sin()
        };
        let shift: Vec<f64> = (0..p).map(|k| 0.8 * (k as f64 / 7.0).sin()).collect();
        let readings: Vec<f64> = (0..p).map(|k| profile(k as f64 - shift[k])).collect();
        let mut out = vec![0.0; p];
        resample(&readings, &shift, &mut out).unwrap();
        for (m, v) in out.iter().enumerate() {
            assert!((v - profile(m as f64)).abs() < 2e-3, "{m}: {v} vs {}", profile(m as f64));
        }
        // No shift: the readings as they are.
        resample(&readings, &vec![0.0; p], &mut out).unwrap();
        assert_eq!(out, readings);
        // A jump the phases cannot follow.
        let mut jump = vec![0.0; p];
        jump[10] = 0.9;
        assert!(resample(&readings, &jump, &mut out).is_none());
    }

    #[test]
    fn the_motion_curve_passes_through_its_steps_and_holds_beyond() {
        let step = |at: f64, x: f64| Step { at, motion: [x, -x, 0.0, 0.0, 0.0, 0.0], rms_px: 0.0, pixels: 0 };
        let e = Estimate {
            centre_mm: DVec3::ZERO,
            steps: vec![step(2.0, 0.0), step(10.0, 1.0), step(18.0, 0.5), step(26.0, -0.2)],
        };
        for s in &e.steps {
            assert!((e.at(s.at)[0] - s.motion[0]).abs() < 1e-12);
        }
        assert_eq!(e.at(0.0)[0], 0.0);
        assert_eq!(e.at(40.0)[1], 0.2);
        let mid = e.at(14.0)[0];
        assert!(mid > 0.5 && mid < 1.2, "{mid}");
        // A sinusoid sampled every fifth of its period: the curve and its slope, away
        // from the ends.
        let omega = std::f64::consts::TAU / 25.0;
        let places: Vec<f64> = (0..14).map(|m| 3.0 + 5.0 * m as f64).collect();
        let values: Vec<f64> = places.iter().map(|t| (omega * t + 0.3).sin()).collect();
        let curve = Curve::new(&places, &values);
        let (mut worst, mut worst_slope) = (0.0f64, 0.0f64);
        for i in 0..=500 {
            let t = places[1] + (places[12] - places[1]) * f64::from(i) / 500.0;
            worst = worst.max((curve.at(t) - (omega * t + 0.3).sin()).abs());
            let slope = (curve.at(t + 1e-4) - curve.at(t - 1e-4)) / 2e-4;
            worst_slope = worst_slope.max((slope - omega * (omega * t + 0.3).cos()).abs() / omega);
        }
        assert!(worst < 0.025 && worst_slope < 0.1, "{worst}, slope {worst_slope}");
        // Not-a-knot: any cubic exactly, on uneven places.
        let cubic = |t: f64| t * t * t - 2.0 * t * t + t;
        let places = [0.0, 1.0, 2.5, 3.0, 4.5, 6.0];
        let curve = Curve::new(&places, &places.map(cubic));
        for t in [0.3, 1.7, 2.9, 5.2] {
            assert!((curve.at(t) - cubic(t)).abs() < 1e-9, "{t}");
        }
        // Two points: a line; three: held beyond, through all three.
        let line = Curve::new(&[0.0, 2.0], &[1.0, 3.0]);
        assert!((line.at(1.5) - 2.5).abs() < 1e-12);
        let three = Curve::new(&[0.0, 1.0, 3.0], &[0.0, 1.0, 9.0]);
        assert!((three.at(1.0) - 1.0).abs() < 1e-12 && three.at(5.0) == 9.0);
    }

    #[test]
    fn a_rigid_motion_is_recovered_from_its_shifts_through_outliers() {
        let mut rng = dipolar_core::rng::XorShift::new(3);
        let truth = [0.4, -0.2, 0.7, 0.002, -0.001, 0.0005];
        let samples: Vec<([f64; 6], f64)> = (0..2000)
            .map(|i| {
                let row: [f64; 6] = std::array::from_fn(|c| rng.gaussian() * if c < 3 { 1.0 } else { 60.0 });
                let noise = 0.02 * rng.gaussian();
                let y = dot6(&row, &truth) + noise + if i % 20 == 0 { 5.0 } else { 0.0 };
                (row, y)
            })
            .collect();
        let (x, rms) = robust_fit(&samples);
        for c in 0..6 {
            assert!(
                (x[c] - truth[c]).abs() < 0.01 * truth[c].abs().max(0.01),
                "{c}: {} vs {}",
                x[c],
                truth[c]
            );
        }
        assert!(rms < 0.03, "outliers are dropped: {rms}");
    }

    #[test]
    fn moves_are_taken_the_short_way_round_the_fringes_period() {
        assert!((moved_by(10.0, 10.4) - 0.4).abs() < 1e-12);
        assert!((moved_by(63.8, 0.3) - 0.5).abs() < 1e-12);
        assert!((moved_by(0.3, 63.8) + 0.5).abs() < 1e-12);
    }
}
