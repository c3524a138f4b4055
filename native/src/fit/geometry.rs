//! Stage 4 of the fit: geometry from the decoded projector columns (docs/method.md section
//! 5). Each pixel's camera ray meets the plane of its projector column; the depths
//! are smoothed (a Gaussian over neighbours on the same surface; where some are
//! missing, the Gaussian-weighted plane through the rest), normals come from the
//! smoothed points of neighbours on the same surface, and per pixel the fit gets:
//! - `pitch_mm`: the footprint of one projector pixel across the stripes on the
//!   surface's tangent plane, so tilt stretches it (angle-aware fitting without a 3-D
//!   table, docs/method.md section 8);
//! - the irradiance factor `E = cos(theta_projector) / d^2` (the convention of the
//!   reflectance-standard gain in `hdr`), the cosines to projector and camera, and
//!   whether the pixel sits at a depth discontinuity.

use dipolar_core::Orientation;
use dipolar_core::camera::Pinhole;
use glam::{DVec2, DVec3};
use rayon::prelude::*;

/// Gaussian sigma of the depth smoothing on the surface, mm: the light a pixel returns
/// entered over its diffusion footprint, so the normal that corrects it is the surface's
/// at that scale, not at the camera pixel's (on the scanned head, whose skin has detail
/// finer than that, median ld error 2.9 % at 0.65 mm, 2.1 % at 1.0 mm, 2.4 % at 2 mm; the
/// built-in head is unchanged from 0.65 to 1.0 mm). Measured on simulated captures.
const SMOOTH_SIGMA_MM: f64 = 1.0;
/// At least this many camera pixels.
const MIN_SIGMA_PX: f64 = 1.5;
/// Neighbours further than this many of their own pixel footprints in depth are on
/// another surface.
const SAME_SURFACE: f64 = 6.0;

/// Geometry of one camera pixel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PixelGeometry {
    pub position_mm: DVec3,
    pub normal: DVec3,
    /// Camera-space depth (z), mm.
    pub depth_mm: f64,
    pub pitch_mm: f64,
    pub irradiance: f64,
    pub cos_projector: f64,
    pub cos_camera: f64,
    /// A neighbour is missing or on another surface.
    pub discontinuity: bool,
    /// The decoded projector coordinate across the stripes.
    pub column_px: f64,
    /// A projector pixel's footprint on a surface facing the projector at this
    /// distance, mm (the pitch without the tilt; for measuring what the tilt buys).
    pub facing_pitch_mm: f64,
}

/// Triangulates every pixel with a column (`columns[i]`, projector pixels across the
/// stripes of `orientation`).
pub fn triangulate(
    camera: &Pinhole,
    projector: &Pinhole,
    orientation: Orientation,
    columns: &[Option<f64>],
) -> Vec<Option<PixelGeometry>> {
    let (w, h) = (camera.width as usize, camera.height as usize);
    // Raw distance along each camera ray.
    let raw: Vec<Option<f64>> = (0..w * h)
        .into_par_iter()
        .map(|i| {
            let u = columns[i]?;
            let ray = camera.ray(DVec2::new((i % w) as f64 + 0.5, (i / w) as f64 + 0.5));
            // Through a projector lens the pixels of coordinate u lie on a curved surface:
            // its local plane where the ray meets it, found by a few fixed-point steps
            // from the projector's centre line (an ideal projector: one plane, one step).
            let mut along = 0.5 * f64::from(across_extent(projector, orientation));
            let mut t = f64::NAN;
            for _ in 0..6 {
                let normal = stripe_plane_normal(projector, orientation, u, along);
                let denom = ray.dot(normal);
                if denom.abs() < 1e-9 {
                    return None;
                }
                t = (projector.position_mm - camera.position_mm).dot(normal) / denom;
                if projector.is_ideal() {
                    break;
                }
                let q = projector.project(camera.position_mm + ray * t)?;
                along = match orientation {
                    Orientation::Vertical => q.y,
                    Orientation::Horizontal => q.x,
                };
            }
            (t.is_finite() && t > 0.0).then_some(t)
        })
        .collect();
    let pixel_angle = 1.0 / camera.focal_px;
    // The camera pixel's footprint at the median depth sets the smoothing in pixels.
    let mut depths: Vec<f64> = raw.iter().flatten().copied().collect();
    depths.sort_by(f64::total_cmp);
    let footprint_mm = depths.get(depths.len() / 2).map_or(1.0, |t| t * pixel_angle);
    let sigma_px = (SMOOTH_SIGMA_MM / footprint_mm).max(MIN_SIGMA_PX);
    // Wide kernels are sampled every `stride` pixels (about 19 x 19 taps at most): the
    // depth is smooth at that scale, and the cost stays flat with resolution.
    let stride = ((sigma_px / 3.0).floor() as i64).max(1);
    let taps = (3.0 * sigma_px / stride as f64).ceil() as i64;
    // The taps' offsets and Gaussian weights once (not one `exp` per tap per pixel).
    let kernel: Vec<((i64, i64), f64)> = (-taps..=taps)
        .flat_map(|ky| (-taps..=taps).map(move |kx| (kx * stride, ky * stride)))
        .map(|(dx, dy)| ((dx, dy), (-0.5 * ((dx * dx + dy * dy) as f64) / (sigma_px * sigma_px)).exp()))
        .collect();
    let smoothed: Vec<Option<(f64, bool)>> = (0..w * h)
        .into_par_iter()
        .map(|i| {
            let t0 = raw[i]?;
            let (x, y) = ((i % w) as i64, (i / w) as i64);
            let at = |dx: i64, dy: i64| -> Option<f64> {
                let (nx, ny) = (x + dx, y + dy);
                if nx < 0 || ny < 0 || nx >= w as i64 || ny >= h as i64 {
                    return None;
                }
                raw[ny as usize * w + nx as usize]
                    .filter(|&t| same_surface(t0, t, dx.abs().max(dy.abs()), pixel_angle))
            };
            let broken = (-1..=1).any(|dy| (-1..=1).any(|dx| at(dx, dy).is_none()));
            let (mut sum, mut total, mut taps) = (0.0, 0.0, 0);
            for &((dx, dy), g) in &kernel {
                if let Some(t) = at(dx, dy) {
                    sum += g * t;
                    total += g;
                    taps += 1;
                }
            }
            // All taps present: the kernel is symmetric, so its mean is the local plane's
            // value here. Where some are missing (an edge, a hole, a step), the mean of the
            // rest is biased by the depth's slope; the plane fitted to them is not (a second
            // pass, for those pixels only).
            let t = if taps == kernel.len() {
                sum / total
            } else {
                let mut local = LocalPlane::default();
                for &((dx, dy), g) in &kernel {
                    if let Some(t) = at(dx, dy) {
                        local.add(dx as f64, dy as f64, t - t0, g);
                    }
                }
                local.value_at_centre().map_or(sum / total, |d| t0 + d)
            };
            Some((t, broken))
        })
        .collect();
    let point = |i: usize| -> Option<DVec3> {
        let (t, _) = smoothed[i]?;
        Some(camera.position_mm + camera.ray(DVec2::new((i % w) as f64 + 0.5, (i / w) as f64 + 0.5)) * t)
    };
    (0..w * h)
        .into_par_iter()
        .map(|i| {
            let (t0, broken) = smoothed[i]?;
            let p = point(i)?;
            let (x, y) = (i % w, i / w);
            // A neighbour on another surface (across a depth step) is no neighbour: the
            // difference to it would tilt the normal towards the step.
            let neighbour =
                |j: usize| smoothed[j].filter(|&(t, _)| same_surface(t0, t, 1, pixel_angle)).and(point(j));
            // Central differences where both sides exist, else one-sided.
            let along =
                |a: Option<usize>, b: Option<usize>| match (a.and_then(neighbour), b.and_then(neighbour)) {
                    (Some(pa), Some(pb)) => Some(pb - pa),
                    (Some(pa), None) => Some(p - pa),
                    (None, Some(pb)) => Some(pb - p),
                    (None, None) => None,
                };
            let dx = along((x > 0).then(|| i - 1), (x + 1 < w).then(|| i + 1))?;
            let dy = along((y > 0).then(|| i - w), (y + 1 < h).then(|| i + w))?;
            let mut normal = dx.cross(dy).normalize_or_zero();
            if normal == DVec3::ZERO {
                return None;
            }
            let to_camera = (camera.position_mm - p).normalize();
            if normal.dot(to_camera) < 0.0 {
                normal = -normal;
            }
            let to_projector = projector.position_mm - p;
            let d = to_projector.length();
            let cos_projector = normal.dot(to_projector / d);
            let cos_camera = normal.dot(to_camera);
            let pitch_mm = footprint_across(projector, orientation, p, normal);
            Some(PixelGeometry {
                position_mm: p,
                normal,
                depth_mm: camera.view_from_world(p).z,
                pitch_mm,
                irradiance: cos_projector.max(0.0) / (d * d),
                cos_projector,
                cos_camera,
                discontinuity: broken,
                column_px: columns[i].unwrap_or(f64::NAN),
                facing_pitch_mm: d / projector.focal_px,
            })
        })
        .collect()
}

/// A weighted least-squares plane `t = a + b x + c y` through depth samples around a pixel
/// (offsets in pixels, depths relative to the pixel's own): local linear smoothing.
#[derive(Default)]
struct LocalPlane {
    /// Weighted sums of 1, x, y, xx, xy, yy and of t, tx, ty.
    w: [f64; 6],
    wt: [f64; 3],
}

impl LocalPlane {
    fn add(&mut self, x: f64, y: f64, t: f64, g: f64) {
        for (s, v) in self.w.iter_mut().zip([1.0, x, y, x * x, x * y, y * y]) {
            *s += g * v;
        }
        for (s, v) in self.wt.iter_mut().zip([t, t * x, t * y]) {
            *s += g * v;
        }
    }

    /// `a`, the plane at the centre, by Cramer's rule on the 3 x 3 normal equations; `None`
    /// where the taps do not span a plane (all on a line).
    fn value_at_centre(&self) -> Option<f64> {
        let [s, x, y, xx, xy, yy] = self.w;
        let det3 = |m: [[f64; 3]; 3]| {
            m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
                - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
                + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
        };
        let normal = [[s, x, y], [x, xx, xy], [y, xy, yy]];
        let det = det3(normal);
        // Relative to the weights' scale: a line of taps gives a zero up to rounding.
        if det.is_nan() || det.abs() <= 1e-9 * s * xx.max(1.0) * yy.max(1.0) {
            return None;
        }
        let [t, tx, ty] = self.wt;
        let a = det3([[t, x, y], [tx, xx, xy], [ty, xy, yy]]) / det;
        a.is_finite().then_some(a)
    }
}

/// Whether depth `t` (mm along its ray), `steps` pixels from a pixel at depth `t0`, is on
/// the same surface: within `(1 + steps)` times [`SAME_SURFACE`] pixel footprints.
fn same_surface(t0: f64, t: f64, steps: i64, pixel_angle: f64) -> bool {
    (t - t0).abs() < SAME_SURFACE * t0 * pixel_angle * (1.0 + steps as f64)
}

/// Normal of the plane through the projector's pinhole holding its column `u`
/// (vertical stripes) or row `u` (horizontal).
/// The plane of the projector's rays at coordinate `u` across the stripes; through a
/// lens, the plane of those near the coordinate `along` the stripes (where the image
/// of a line of pixels curves, its tangent plane there).
fn stripe_plane_normal(projector: &Pinhole, orientation: Orientation, u: f64, along: f64) -> DVec3 {
    let (a, b) = if projector.is_ideal() {
        (0.0, f64::from(across_extent(projector, orientation)))
    } else {
        (along - 4.0, along + 4.0)
    };
    let (a, b) = match orientation {
        Orientation::Vertical => (DVec2::new(u, a), DVec2::new(u, b)),
        Orientation::Horizontal => (DVec2::new(a, u), DVec2::new(b, u)),
    };
    projector.ray(a).cross(projector.ray(b)).normalize()
}

/// The projector's extent along its stripes, pixels.
fn across_extent(projector: &Pinhole, orientation: Orientation) -> u32 {
    match orientation {
        Orientation::Vertical => projector.height,
        Orientation::Horizontal => projector.width,
    }
}

/// Spacing of the stripe lines on the surface: within the tangent plane at `p`, the
/// distance, perpendicular to the line where the plane of `p`'s projector coordinate
/// meets it, to the lines of the coordinates half a pixel either side. (The
/// displacement of the ray at a fixed other coordinate is longer wherever the lines
/// run slanted on the surface, which made `ld` up to 2x too large on the head's
/// doubly tilted parts.) Infinite where the tangent plane is edge-on to the projector.
fn footprint_across(projector: &Pinhole, orientation: Orientation, p: DVec3, normal: DVec3) -> f64 {
    let Some(q) = projector.project(p) else { return f64::INFINITY };
    let u = match orientation {
        Orientation::Vertical => q.x,
        Orientation::Horizontal => q.y,
    };
    let along = match orientation {
        Orientation::Vertical => q.y,
        Orientation::Horizontal => q.x,
    };
    let line = normal.cross(stripe_plane_normal(projector, orientation, u, along));
    let across = normal.cross(line).normalize_or_zero();
    if across == DVec3::ZERO {
        return f64::INFINITY;
    }
    // Distance along `across` from p to the plane of coordinate `v`.
    let to_plane = |v: f64| {
        let n = stripe_plane_normal(projector, orientation, v, along);
        let denom = n.dot(across);
        (denom.abs() > 1e-12).then(|| -n.dot(p - projector.position_mm) / denom)
    };
    match (to_plane(u - 0.5), to_plane(u + 0.5)) {
        (Some(a), Some(b)) => (b - a).abs(),
        _ => f64::INFINITY,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use dipolar_core::camera::Distortion;

    /// An ideal pinhole at `position` looking at the origin, 20 degrees wide.
    fn view(position: [f64; 3], res: [u32; 2]) -> Pinhole {
        Pinhole::look_at(res, 20.0, position.into(), DVec3::ZERO, DVec3::Y, Distortion([0.0; 5]))
    }

    #[test]
    fn a_plane_triangulates_exactly_and_tilt_stretches_the_pitch() {
        let camera = view([60.0, 0.0, 600.0], [64, 48]);
        let projector = view([0.0, 0.0, 600.0], [1024, 768]);
        // The plane z = 0 tilted by 30 degrees about y: n = (sin 30, 0, cos 30).
        let n = DVec3::new(0.5, 0.0, 0.75f64.sqrt());
        let columns: Vec<Option<f64>> = (0..64 * 48)
            .map(|i| {
                let ray = camera.ray(DVec2::new((i % 64) as f64 + 0.5, (i / 64) as f64 + 0.5));
                let t = -(camera.position_mm).dot(n) / ray.dot(n);
                Some(projector.project(camera.position_mm + ray * t)?.x)
            })
            .collect();
        let g = triangulate(&camera, &projector, Orientation::Vertical, &columns);
        let centre = g[24 * 64 + 32].unwrap();
        // Smoothing a depth that is not linear in the pixel coordinates leaves ~0.05 mm.
        assert!(centre.position_mm.dot(n).abs() < 0.1, "on the plane: {:?}", centre.position_mm);
        assert!((centre.normal - n).length() < 1e-3, "{:?}", centre.normal);
        assert!(!centre.discontinuity);
        // Facing pitch at 600 mm: 2 * 600 * tan(10 deg) / 1024; the tilt stretches it by ~1/cos.
        let facing = 2.0 * 600.0 * 10f64.to_radians().tan() / 1024.0;
        let ratio = centre.pitch_mm / facing;
        assert!(ratio > 1.1 && ratio < 1.2, "{ratio}");
        // Doubly tilted: the spacing perpendicular to the lines on the surface, which is
        // what the table's line model needs, checked against a direct construction.
        let n2 = DVec3::new(0.4, 0.6, 0.6928203230275509).normalize();
        let p = DVec3::new(20.0, -10.0, 0.0);
        let got = footprint_across(&projector, Orientation::Vertical, p, n2);
        let u = projector.project(p).unwrap().x;
        // Points of the surface on the columns u and u + 1, at many rows: the smallest
        // distance between the two lines.
        let on_column = |c: f64, v: f64| {
            let ray = projector.ray(DVec2::new(c, v));
            projector.position_mm + ray * ((p - projector.position_mm).dot(n2) / ray.dot(n2))
        };
        let v0 = projector.project(p).unwrap().y;
        let a = on_column(u, v0);
        let want = (0..2000)
            .map(|k| (on_column(u + 1.0, v0 - 50.0 + 0.05 * f64::from(k)) - a).length())
            .fold(f64::INFINITY, f64::min);
        assert!((got / want - 1.0).abs() < 1e-3, "{got} vs {want}");
        let naive = (on_column(u + 0.5, v0) - on_column(u - 0.5, v0)).length();
        assert!(naive > 1.05 * got, "the slanted displacement is longer: {naive} vs {got}");
        assert!(
            (centre.cos_projector - n.dot((projector.position_mm - centre.position_mm).normalize())).abs()
                < 1e-3
        );
        let edge = g[0].unwrap();
        assert!(edge.discontinuity, "the image border has no neighbour");
        assert!(g.iter().all(|p| p.is_some()));
    }

    #[test]
    fn the_local_plane_is_exact_for_a_slope_and_refuses_a_line() {
        // Taps on one side only of a sloped depth: the plane's value at the centre is the
        // depth there, where the mean of the taps is off by the slope times their offset.
        let mut one_sided = LocalPlane::default();
        for (x, y) in [(0, -1), (0, 0), (0, 1), (-1, -1), (-1, 0), (-1, 1), (-2, 0)] {
            let g = (-0.5 * f64::from(x * x + y * y)).exp();
            one_sided.add(f64::from(x), f64::from(y), 3.0 + 0.7 * f64::from(x) - 0.2 * f64::from(y), g);
        }
        assert!((one_sided.value_at_centre().unwrap() - 3.0).abs() < 1e-12);
        let mut line = LocalPlane::default();
        for x in -2..=2 {
            line.add(f64::from(x), 0.0, f64::from(x), 1.0);
        }
        assert_eq!(line.value_at_centre(), None, "taps on a line span no plane");
        assert_eq!(LocalPlane::default().value_at_centre(), None);
    }

    #[test]
    fn normals_beside_a_depth_step_come_from_their_own_surface() {
        let camera = view([60.0, 0.0, 600.0], [64, 48]);
        let projector = view([0.0, 0.0, 600.0], [1024, 768]);
        // Two planes facing the camera's axis: z = 0 left of column 32, z = -300 mm right
        // of it (a step of about 90 pixel footprints, 3.3 mm each here: the same-surface
        // test allows six per pixel of offset, plus one, so the kernel's farthest taps, 5
        // pixels off, would take a step of 150 mm for a slope).
        let depth_of = |x: usize| if x < 32 { 0.0 } else { -300.0 };
        let columns: Vec<Option<f64>> = (0..64 * 48)
            .map(|i| {
                let ray = camera.ray(DVec2::new((i % 64) as f64 + 0.5, (i / 64) as f64 + 0.5));
                let t = (depth_of(i % 64) - camera.position_mm.z) / ray.z;
                Some(projector.project(camera.position_mm + ray * t)?.x)
            })
            .collect();
        let g = triangulate(&camera, &projector, Orientation::Vertical, &columns);
        for x in [31, 32] {
            let p = g[24 * 64 + x].unwrap();
            assert!(p.discontinuity, "column {x} is beside the step");
            assert!((p.position_mm.z - depth_of(x)).abs() < 0.1, "column {x}: {:?}", p.position_mm);
            // One-sided differences of a depth that is not linear in the pixels: 0.26
            // degrees off here; across the step (the neighbour on the other plane) the
            // normal would be tilted by about 85 degrees.
            assert!((p.normal - DVec3::Z).length() < 1e-2, "column {x}: normal {:?}", p.normal);
            assert!(p.normal.is_finite() && p.pitch_mm.is_finite() && p.irradiance.is_finite());
        }
        assert!(!g[24 * 64 + 16].unwrap().discontinuity);
    }
}
