//! Brightness across an image: a projector that is dimmer towards its corners, a camera
//! lens that vignettes (docs/method.md section 4, "Falloff and vignetting"). One owner
//! for the simulator, which renders it, and the fit, which divides it out.
//!
//! Relative brightness at pixel `x` (1 at the principal point):
//! `B(x) = cos^4(theta)^[natural] (1 - corner rho^2)`, `theta` the angle between the
//! pixel's ray and the optical axis (natural vignetting of an ideal lens; Hecht, *Optics*,
//! 5th ed., 5.3.4) and `rho` the distance from the principal point over the distance to
//! the image's farthest corner: `corner` is the fraction a lens loses at its corner
//! beyond the natural falloff, a smooth radial model; times an optional
//! [`BrightnessMap`], a coarse grid for what is not radial (a projector's hot spot off
//! its centre, a lens's uneven falloff: what `dipolar measure-optics` measures on a
//! matte target beyond the radial model).

use super::Pinhole;
use alloc::vec::Vec;
use glam::DVec2;

/// How an image's brightness falls away from its centre.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Falloff {
    /// Fraction of the light lost at the image's farthest corner (beyond `natural`), in
    /// [0, 1).
    pub corner: f64,
    /// Include the natural `cos^4` falloff (a camera's lens; a projector's measured
    /// falloff is all in `corner`).
    pub natural: bool,
    /// What is not radial: a map that multiplies the radial model (none: radial only).
    pub map: Option<BrightnessMap>,
}

/// Relative brightness on a grid over an image, bilinear between its nodes: `columns`
/// by `rows` nodes (each at least 2), row-major from the top row, the first node at the
/// image's corner `(0, 0)` and the last at `(width, height)` (pixel edges, not centres),
/// so one grid means the same on any image of the same aspect. Outside the image the
/// border's value continues.
#[derive(Debug, Clone, PartialEq)]
pub struct BrightnessMap {
    /// Nodes across the image.
    pub columns: usize,
    /// Nodes down the image.
    pub rows: usize,
    /// `columns * rows` relative brightnesses, each in [`BrightnessMap::RANGE`].
    pub values: Vec<f64>,
}

impl BrightnessMap {
    /// The most nodes along either axis (a flat field is smooth; a capture file stays small).
    pub const MAX_NODES: usize = 128;
    /// Values a node may take.
    pub const RANGE: core::ops::RangeInclusive<f64> = 0.05..=20.0;

    /// Whether the grid is usable: 2 to [`Self::MAX_NODES`] nodes per axis, one value each,
    /// every value finite and in [`Self::RANGE`].
    pub fn is_valid(&self) -> bool {
        let axis = 2..=Self::MAX_NODES;
        axis.contains(&self.columns)
            && axis.contains(&self.rows)
            && self.values.len() == self.columns * self.rows
            && self.values.iter().all(|v| Self::RANGE.contains(v))
    }

    /// The grid's node coordinates `(column, row)` of continuous pixel `px` on an image
    /// of `size` pixels, clamped to the grid (NaN reads as the first node).
    pub fn node_coordinates(&self, size: DVec2, px: DVec2) -> DVec2 {
        let cells = DVec2::new(self.columns as f64 - 1.0, self.rows as f64 - 1.0);
        let t = px / size * cells;
        let t = DVec2::new(if t.x.is_nan() { 0.0 } else { t.x }, if t.y.is_nan() { 0.0 } else { t.y });
        t.clamp(DVec2::ZERO, cells)
    }

    /// The bilinear weights of the (at most four) nodes at `px` on an image of `size`:
    /// `(node index, weight)`, weights summing to 1.
    pub fn weights(&self, size: DVec2, px: DVec2) -> [(usize, f64); 4] {
        let t = self.node_coordinates(size, px);
        let (c0, r0) = ((t.x as usize).min(self.columns - 2), (t.y as usize).min(self.rows - 2));
        let (fx, fy) = (t.x - c0 as f64, t.y - r0 as f64);
        let at = |c: usize, r: usize| r * self.columns + c;
        [
            (at(c0, r0), (1.0 - fx) * (1.0 - fy)),
            (at(c0 + 1, r0), fx * (1.0 - fy)),
            (at(c0, r0 + 1), (1.0 - fx) * fy),
            (at(c0 + 1, r0 + 1), fx * fy),
        ]
    }

    /// The map's value at `px` on an image of `size` pixels (1 for a grid that is not
    /// [valid](Self::is_valid)).
    pub fn at(&self, size: DVec2, px: DVec2) -> f64 {
        if !self.is_valid() {
            return 1.0;
        }
        self.weights(size, px).iter().map(|&(i, w)| w * self.values[i]).sum()
    }
}

impl Falloff {
    /// The radial model alone.
    pub fn radial(corner: f64, natural: bool) -> Self {
        Self { corner, natural, map: None }
    }

    /// Whether the model is usable: `corner` finite in [0, 0.95], and its map (if any)
    /// [valid](BrightnessMap::is_valid).
    pub fn is_valid(&self) -> bool {
        self.corner.is_finite()
            && (0.0..=0.95).contains(&self.corner)
            && self.map.as_ref().is_none_or(BrightnessMap::is_valid)
    }

    /// Whether it changes anything.
    pub fn is_flat(&self) -> bool {
        self.corner == 0.0 && !self.natural && self.map.is_none()
    }

    /// Relative brightness at continuous pixel `px` of `pinhole`, in [0.05, 20]: without a
    /// map 1 at the principal point and at most 1; outside the image the corner's value
    /// continues (clamped at 5 %).
    pub fn relative(&self, pinhole: &Pinhole, px: DVec2) -> f64 {
        let offset = px - pinhole.centre_px;
        let (w, h) = (f64::from(pinhole.width), f64::from(pinhole.height));
        let c = pinhole.centre_px;
        let reach = [DVec2::ZERO, DVec2::new(w, 0.0), DVec2::new(0.0, h), DVec2::new(w, h)]
            .iter()
            .map(|k| (*k - c).length_squared())
            .fold(0.0f64, f64::max);
        let rho2 = if reach > 0.0 { offset.length_squared() / reach } else { 0.0 };
        let mut b = 1.0 - self.corner * rho2.min(1.0);
        if self.natural {
            // cos(theta) of the ray through px (focal lengths per axis).
            let t = DVec2::new(offset.x / pinhole.focal_px, offset.y / pinhole.focal_y_px);
            let cos2 = 1.0 / (1.0 + t.length_squared());
            b *= cos2 * cos2;
        }
        if let Some(map) = &self.map {
            b *= map.at(DVec2::new(w, h), px);
        }
        if b.is_finite() { b.clamp(0.05, 20.0) } else { 1.0 }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec3;
    use proptest::prelude::*;

    fn pinhole() -> Pinhole {
        Pinhole::look_at([640, 480], 40.0, DVec3::ZERO, DVec3::Z, DVec3::NEG_Y, Default::default())
    }

    #[test]
    fn one_at_the_centre_corner_at_the_corner_and_cos4_on_top() {
        let p = pinhole();
        let f = Falloff::radial(0.3, false);
        assert_eq!(f.relative(&p, p.centre_px), 1.0);
        assert!((f.relative(&p, DVec2::new(640.0, 480.0)) - 0.7).abs() < 1e-12);
        assert!((f.relative(&p, DVec2::new(0.0, 0.0)) - 0.7).abs() < 1e-12);
        let natural = Falloff::radial(0.0, true);
        // At the right edge's middle: theta = fov / 2 = 20 degrees.
        let edge = natural.relative(&p, DVec2::new(640.0, 240.0));
        assert!((edge - 20f64.to_radians().cos().powi(4)).abs() < 1e-12, "{edge}");
        assert!(Falloff::default().is_flat() && Falloff::default().relative(&p, DVec2::ZERO) == 1.0);
    }

    fn map() -> BrightnessMap {
        // A hot spot at the upper left, 3 x 2 nodes.
        BrightnessMap { columns: 3, rows: 2, values: vec![1.2, 1.0, 0.8, 1.0, 0.9, 0.7] }
    }

    #[test]
    fn a_map_is_its_nodes_at_the_nodes_bilinear_between_and_multiplies_the_radial_model() {
        let p = pinhole();
        let m = map();
        let size = DVec2::new(640.0, 480.0);
        let nodes =
            [(0.0, 0.0, 1.2), (320.0, 0.0, 1.0), (640.0, 0.0, 0.8), (0.0, 480.0, 1.0), (640.0, 480.0, 0.7)];
        for (x, y, v) in nodes {
            assert!((m.at(size, DVec2::new(x, y)) - v).abs() < 1e-12, "{x} {y}");
        }
        // Halfway between the four upper-left nodes; beyond the image the border's value.
        assert!((m.at(size, DVec2::new(160.0, 240.0)) - (1.2 + 1.0 + 1.0 + 0.9) / 4.0).abs() < 1e-12);
        assert!((m.at(size, DVec2::new(-50.0, -50.0)) - 1.2).abs() < 1e-12);
        let f = Falloff { corner: 0.3, natural: false, map: Some(m.clone()) };
        let corner = DVec2::new(640.0, 480.0);
        assert!((f.relative(&p, corner) - 0.7 * 0.7).abs() < 1e-12);
        assert!(f.is_valid() && !f.is_flat());
        // Not valid: too few nodes, a value count that does not match, a value out of range.
        for bad in [
            BrightnessMap { columns: 1, rows: 2, values: vec![1.0, 1.0] },
            BrightnessMap { columns: 2, rows: 2, values: vec![1.0; 3] },
            BrightnessMap { columns: 2, rows: 2, values: vec![1.0, f64::NAN, 1.0, 1.0] },
            BrightnessMap { columns: 2, rows: 2, values: vec![1.0, 0.0, 1.0, 1.0] },
        ] {
            assert!(!bad.is_valid() && bad.at(size, corner) == 1.0, "{bad:?}");
            assert!(!Falloff { map: Some(bad), ..Falloff::default() }.is_valid());
        }
    }

    proptest! {
        #[test]
        fn a_map_is_between_its_nodes_anywhere_and_its_weights_sum_to_one(
            values in prop::collection::vec(0.05f64..=20.0, 12),
            x in prop::num::f64::ANY, y in prop::num::f64::ANY) {
            let m = BrightnessMap { columns: 4, rows: 3, values };
            let size = DVec2::new(320.0, 240.0);
            let w = m.weights(size, DVec2::new(x, y));
            prop_assert!((w.iter().map(|n| n.1).sum::<f64>() - 1.0).abs() < 1e-12);
            prop_assert!(w.iter().all(|n| n.1 >= 0.0 && n.0 < 12));
            let v = m.at(size, DVec2::new(x, y));
            let (lo, hi) = m.values.iter().fold((f64::MAX, 0.0f64), |(a, b), v| (a.min(*v), b.max(*v)));
            prop_assert!(v >= lo - 1e-12 && v <= hi + 1e-12, "{v}");
            let f = Falloff { corner: 0.5, natural: true, map: Some(m) };
            let b = f.relative(&pinhole(), DVec2::new(x, y));
            prop_assert!(b.is_finite() && (0.05..=20.0).contains(&b), "{b}");
        }

        #[test]
        fn brightness_is_in_its_range_anywhere(corner in 0.0f64..0.95, natural in any::<bool>(),
                                               x in prop::num::f64::ANY, y in prop::num::f64::ANY) {
            let f = Falloff::radial(corner, natural);
            prop_assert!(f.is_valid());
            let b = f.relative(&pinhole(), DVec2::new(x, y));
            prop_assert!(b.is_finite() && (0.05..=1.0).contains(&b), "{b}");
        }
    }
}
