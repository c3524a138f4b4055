//! Brightness across an image: a projector that is dimmer towards its corners, a camera
//! lens that vignettes (docs/method.md section 4, "Falloff and vignetting"). One owner
//! for the simulator, which renders it, and the fit, which divides it out.
//!
//! Relative brightness at pixel `x` (1 at the principal point):
//! `B(x) = cos^4(theta)^[natural] (1 - corner rho^2)`, `theta` the angle between the
//! pixel's ray and the optical axis (natural vignetting of an ideal lens; Hecht, *Optics*,
//! 5th ed., 5.3.4) and `rho` the distance from the principal point over the distance to
//! the image's farthest corner: `corner` is the fraction a lens loses at its corner
//! beyond the natural falloff, a smooth radial model.

use super::Pinhole;
use glam::DVec2;

/// How an image's brightness falls away from its centre.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Falloff {
    /// Fraction of the light lost at the image's farthest corner (beyond `natural`), in
    /// [0, 1).
    pub corner: f64,
    /// Include the natural `cos^4` falloff (a camera's lens; a projector's measured
    /// falloff is all in `corner`).
    pub natural: bool,
}

impl Falloff {
    /// Whether the model is usable: `corner` finite in [0, 0.95].
    pub fn is_valid(&self) -> bool {
        self.corner.is_finite() && (0.0..=0.95).contains(&self.corner)
    }

    /// Whether it changes anything.
    pub fn is_flat(&self) -> bool {
        self.corner == 0.0 && !self.natural
    }

    /// Relative brightness at continuous pixel `px` of `pinhole`, in (0, 1]: 1 at the
    /// principal point; outside the image the corner's value continues (clamped at 5 %).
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
        if b.is_finite() { b.max(0.05) } else { 1.0 }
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
        let f = Falloff { corner: 0.3, natural: false };
        assert_eq!(f.relative(&p, p.centre_px), 1.0);
        assert!((f.relative(&p, DVec2::new(640.0, 480.0)) - 0.7).abs() < 1e-12);
        assert!((f.relative(&p, DVec2::new(0.0, 0.0)) - 0.7).abs() < 1e-12);
        let natural = Falloff { corner: 0.0, natural: true };
        // At the right edge's middle: theta = fov / 2 = 20 degrees.
        let edge = natural.relative(&p, DVec2::new(640.0, 240.0));
        assert!((edge - 20f64.to_radians().cos().powi(4)).abs() < 1e-12, "{edge}");
        assert!(Falloff::default().is_flat() && Falloff::default().relative(&p, DVec2::ZERO) == 1.0);
    }

    proptest! {
        #[test]
        fn brightness_is_in_its_range_anywhere(corner in 0.0f64..0.95, natural in any::<bool>(),
                                               x in prop::num::f64::ANY, y in prop::num::f64::ANY) {
            let f = Falloff { corner, natural };
            prop_assert!(f.is_valid());
            let b = f.relative(&pinhole(), DVec2::new(x, y));
            prop_assert!(b.is_finite() && (0.05..=1.0).contains(&b), "{b}");
        }
    }
}
