//! What the radial falloff leaves of a rig's flat field, measured on its matte targets
//! as one brightness map per device (docs/method.md section 4, "Measuring the optics"):
//! a projector's hot spot off its centre, a lens's uneven falloff.
//!
//! On each target point the fully lit image reads `ln(reading / E) = ln s_k + ln B_c(x) +
//! ln B_p(q)`; with the radial models taken off, what is left is
//! `r = o_k + g_c(x) + g_p(q)`: `g = ln` of each map, bilinear on a coarse grid, `o_k` one
//! offset per capture. Linear least squares over every point, with a penalty on each
//! grid's second differences (a flat field is smooth; nodes the targets never reach
//! follow their neighbours) and a small one on the values (which also splits what the
//! data cannot: a constant, and a pattern that stays the same in camera and projector
//! at every distance, between the two maps). Targets at two or more distances separate
//! the maps by parallax; the fit only ever uses their product along the rays of a face
//! at those distances, which is what the targets measure.

use super::target::FlatSample;
use dipolar_core::camera::Falloff;
use dipolar_core::camera::falloff::BrightnessMap;
use glam::DVec2;
use nalgebra::{DMatrix, DVector};

/// Nodes across each image (down: as its aspect gives).
pub const COLUMNS: usize = 16;
/// Weight of the second differences' squares against the mean squared residual.
const SMOOTHNESS: f64 = 1e-4;
/// Weight of the values' squares.
const RIDGE: f64 = 1e-7;

/// Both maps and what they leave.
#[derive(Debug, Clone)]
pub struct FlatMaps {
    pub camera: BrightnessMap,
    pub projector: BrightnessMap,
    /// Root-mean-square misfit of `ln(reading / E)` with the maps.
    pub rms: f64,
}

/// The grid of `COLUMNS` nodes across an image of `size`, flat.
fn grid(size: DVec2) -> BrightnessMap {
    let rows = ((COLUMNS as f64 - 1.0) * size.y / size.x).round() as usize + 1;
    let rows = rows.clamp(2, BrightnessMap::MAX_NODES);
    BrightnessMap { columns: COLUMNS, rows, values: vec![1.0; COLUMNS * rows] }
}

/// Second differences along rows and columns of a grid whose first node is unknown
/// `first`: `(unknowns, coefficients)` rows of the penalty.
fn second_differences(map: &BrightnessMap, first: usize) -> Vec<[(usize, f64); 3]> {
    let (c, r) = (map.columns, map.rows);
    let at = |x: usize, y: usize| first + y * c + x;
    let mut rows = Vec::new();
    for y in 0..r {
        for x in 1..c - 1 {
            rows.push([(at(x - 1, y), 1.0), (at(x, y), -2.0), (at(x + 1, y), 1.0)]);
        }
    }
    for x in 0..c {
        for y in 1..r - 1 {
            rows.push([(at(x, y - 1), 1.0), (at(x, y), -2.0), (at(x, y + 1), 1.0)]);
        }
    }
    rows
}

/// The maps of camera and projector (images of `camera_size` and `projector_size`
/// pixels) beyond the radial models `camera_radial` and `projector_radial`, from each
/// capture's flat-field points. None with too few points or a singular system.
pub fn fit(
    captures: &[&[FlatSample]],
    camera_radial: &Falloff,
    projector_radial: &Falloff,
    camera_size: DVec2,
    projector_size: DVec2,
) -> Option<FlatMaps> {
    let (camera, projector) = (grid(camera_size), grid(projector_size));
    let (nc, np, k) = (camera.values.len(), projector.values.len(), captures.len());
    let n = nc + np + k;
    let points: usize = captures.iter().map(|c| c.len()).sum();
    if points < 100 || k == 0 {
        return None;
    }
    // ln of the radial models' brightness at each point, from its rho^2 (as the corner
    // search used it).
    let residual = |f: &FlatSample| {
        f.log_ratio
            - f.log_natural
            - (1.0 - camera_radial.corner * f.camera_rho2).ln()
            - (1.0 - projector_radial.corner * f.projector_rho2).ln()
    };
    let row = |f: &FlatSample, capture: usize| -> [(usize, f64); 9] {
        let c = camera.weights(camera_size, f.camera_px);
        let p = projector.weights(projector_size, f.projector_px);
        [
            c[0],
            c[1],
            c[2],
            c[3],
            (nc + p[0].0, p[0].1),
            (nc + p[1].0, p[1].1),
            (nc + p[2].0, p[2].1),
            (nc + p[3].0, p[3].1),
            (nc + np + capture, 1.0),
        ]
    };
    let mut normal = DMatrix::<f64>::zeros(n, n);
    let mut rhs = DVector::<f64>::zeros(n);
    let per_point = 1.0 / points as f64;
    for (capture, flat) in captures.iter().enumerate() {
        for f in flat.iter() {
            let r = residual(f);
            let a = row(f, capture);
            for &(i, wi) in &a {
                rhs[i] += per_point * wi * r;
                for &(j, wj) in &a {
                    normal[(i, j)] += per_point * wi * wj;
                }
            }
        }
    }
    for d in second_differences(&camera, 0).into_iter().chain(second_differences(&projector, nc)) {
        for &(i, wi) in &d {
            for &(j, wj) in &d {
                normal[(i, j)] += SMOOTHNESS * wi * wj;
            }
        }
    }
    for i in 0..nc + np {
        normal[(i, i)] += RIDGE;
    }
    let solution = normal.cholesky()?.solve(&rhs);
    if solution.iter().any(|v| !v.is_finite()) {
        return None;
    }
    let mut after_sq = 0.0;
    for (capture, flat) in captures.iter().enumerate() {
        for f in flat.iter() {
            let model: f64 = row(f, capture).iter().map(|&(i, w)| w * solution[i]).sum();
            after_sq += (residual(f) - model).powi(2);
        }
    }
    let range = BrightnessMap::RANGE;
    let values = |from: usize, count: usize| -> Vec<f64> {
        (from..from + count).map(|i| solution[i].exp().clamp(*range.start(), *range.end())).collect()
    };
    Some(FlatMaps {
        camera: BrightnessMap { values: values(0, nc), ..camera },
        projector: BrightnessMap { values: values(nc, np), ..projector },
        rms: (after_sq * per_point).sqrt(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Points of targets at three distances: the projector pixel a camera pixel sees moves
    /// with the distance (parallax along x, as a rig with its projector beside the camera).
    fn targets(truth: impl Fn(DVec2, DVec2) -> f64) -> Vec<Vec<FlatSample>> {
        let (camera, projector) = (DVec2::new(320.0, 240.0), DVec2::new(1024.0, 768.0));
        [-120.0, 0.0, 120.0]
            .iter()
            .enumerate()
            .map(|(k, shift)| {
                let mut out = Vec::new();
                for y in (40..200).step_by(4) {
                    for x in (60..260).step_by(4) {
                        let px = DVec2::new(f64::from(x), f64::from(y));
                        let q = px / camera * projector + DVec2::new(*shift, 0.0);
                        out.push(FlatSample {
                            log_ratio: truth(px, q).ln() + 0.3 * k as f64,
                            camera_rho2: 0.0,
                            projector_rho2: 0.0,
                            log_natural: 0.0,
                            camera_px: px,
                            projector_px: q,
                        });
                    }
                }
                out
            })
            .collect()
    }

    #[test]
    fn a_hot_spot_off_the_projector_centre_and_a_camera_gradient_come_back_where_the_targets_saw_them() {
        let (camera_size, projector_size) = (DVec2::new(320.0, 240.0), DVec2::new(1024.0, 768.0));
        let hot = |q: DVec2| {
            1.0 + 0.15 * (-(q - DVec2::new(350.0, 300.0)).length_squared() / (2.0 * 200.0f64.powi(2))).exp()
        };
        let tilt = |x: DVec2| 1.0 - 0.1 * x.x / 320.0;
        let truth = |x: DVec2, q: DVec2| tilt(x) * hot(q);
        let data = targets(truth);
        let captures: Vec<&[FlatSample]> = data.iter().map(Vec::as_slice).collect();
        let flat = Falloff::default();
        let maps = fit(&captures, &flat, &flat, camera_size, projector_size).expect("maps");
        let (_, _, rms_radial) = super::super::target::flat_field(&captures);
        assert!(rms_radial > 0.02 && maps.rms < 0.002, "{rms_radial} -> {}", maps.rms);
        // The product along the rays the targets measured, up to one constant.
        let mut ratios = Vec::new();
        for f in captures[1] {
            let model =
                maps.camera.at(camera_size, f.camera_px) * maps.projector.at(projector_size, f.projector_px);
            ratios.push(model / truth(f.camera_px, f.projector_px));
        }
        let mean = ratios.iter().sum::<f64>() / ratios.len() as f64;
        let worst = ratios.iter().map(|r| (r / mean - 1.0).abs()).fold(0.0, f64::max);
        assert!(worst < 0.005, "worst {worst}");
        // Parallax separates what curves: the hot spot is the projector's (its map peaks
        // within a node of it), not the camera's (a gradient along the parallax is not
        // separable: a shift of the projector pixel is one factor per capture).
        let nodes = |m: &BrightnessMap, size: DVec2| {
            let cells = DVec2::new(m.columns as f64 - 1.0, m.rows as f64 - 1.0);
            (0..m.values.len())
                .map(|i| {
                    (DVec2::new((i % m.columns) as f64, (i / m.columns) as f64) * size / cells, m.values[i])
                })
                .collect::<Vec<_>>()
        };
        let peak = nodes(&maps.projector, projector_size)
            .into_iter()
            .fold((DVec2::ZERO, 0.0), |a, b| if b.1 > a.1 { b } else { a });
        assert!((peak.0 - DVec2::new(350.0, 300.0)).abs().max_element() < 70.0, "{peak:?}");
        let camera_curve = |y: f64| {
            let v = |x: f64| maps.camera.at(camera_size, DVec2::new(x, y)).ln();
            v(70.0) - 2.0 * v(160.0) + v(250.0)
        };
        assert!(camera_curve(120.0).abs() < 0.01, "{}", camera_curve(120.0));
    }

    #[test]
    fn too_few_points_give_no_maps_and_a_uniform_field_gives_flat_ones() {
        let size = DVec2::new(320.0, 240.0);
        let flat = Falloff::default();
        assert!(fit(&[&[]], &flat, &flat, size, size).is_none());
        let data = targets(|_, _| 0.8);
        let captures: Vec<&[FlatSample]> = data.iter().map(Vec::as_slice).collect();
        let maps = fit(&captures, &flat, &flat, size, DVec2::new(1024.0, 768.0)).expect("maps");
        let spread = |m: &BrightnessMap| m.values.iter().map(|v| (v - 1.0).abs()).fold(0.0, f64::max);
        assert!(spread(&maps.camera) < 1e-6 && spread(&maps.projector) < 1e-6 && maps.rms < 1e-9);
    }
}
