//! Specular reflection that leaks through imperfect cross-polarisation
//! (`effects.specular_leak`, the fraction that gets through).
//!
//! The skin's surface reflection is a Torrance-Sparrow lobe: Beckmann distribution of
//! roughness `m = 0.35` and Schlick's Fresnel term for the skin's `eta` (Weyrich et al.
//! 2006 measured `m` of 0.3 to 0.45 over faces). In the simulator's units (exitance,
//! so that a white diffuser reads `E`), the reading is
//! `pi f_s E`, `f_s = F(h . l) D(h) G / (4 cos(theta_i) cos(theta_o))` with Cook and
//! Torrance's shadowing-masking `G`,, the same in every
//! channel (the projector's light is white and the interface reflects all colours alike).

use glam::DVec3;
use std::f64::consts::PI;

/// Beckmann roughness of skin.
pub const ROUGHNESS: f64 = 0.35;

/// The specular reading of a surface point with unit `normal`, unit directions
/// `to_light` and `to_camera`, under irradiance `irradiance` (which includes `cos(theta_i)`).
pub fn specular_reading(normal: DVec3, to_light: DVec3, to_camera: DVec3, irradiance: f64, eta: f64) -> f64 {
    let cos_i = normal.dot(to_light);
    let cos_o = normal.dot(to_camera);
    if cos_i <= 0.0 || cos_o <= 0.0 || irradiance <= 0.0 {
        return 0.0;
    }
    let half = (to_light + to_camera).normalize_or_zero();
    let cos_h = normal.dot(half).clamp(1e-6, 1.0);
    let tan2 = (1.0 - cos_h * cos_h) / (cos_h * cos_h);
    let m2 = ROUGHNESS * ROUGHNESS;
    let d = (-tan2 / m2).exp() / (PI * m2 * cos_h.powi(4));
    let f0 = ((eta - 1.0) / (eta + 1.0)).powi(2);
    let f = f0 + (1.0 - f0) * (1.0 - half.dot(to_light).clamp(0.0, 1.0)).powi(5);
    // Cook-Torrance shadowing-masking: keeps the lobe bounded at grazing angles.
    let vh = half.dot(to_camera).max(1e-12);
    let g = (2.0 * cos_h * cos_o / vh).min(2.0 * cos_h * cos_i / vh).min(1.0);
    PI * f * d * g / (4.0 * cos_i * cos_o) * irradiance
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_lobe_peaks_at_the_mirror_direction_and_is_finite_at_grazing() {
        let n = DVec3::Z;
        let l = DVec3::new(0.3, 0.0, 1.0).normalize();
        let mirror = DVec3::new(-0.3, 0.0, 1.0).normalize();
        let off = DVec3::new(0.6, 0.2, 1.0).normalize();
        let peak = specular_reading(n, l, mirror, 1.0, 1.3);
        assert!(peak > 3.0 * specular_reading(n, l, off, 1.0, 1.3));
        // At normal incidence and view: F0 D(0) pi / 4 = F0 / (4 m^2).
        let f0 = (0.3f64 / 2.3).powi(2);
        assert!((specular_reading(n, n, n, 1.0, 1.3) - f0 / (4.0 * ROUGHNESS * ROUGHNESS)).abs() < 1e-12);
        for grazing in [1e-9, 1e-4] {
            let v = DVec3::new(1.0, 0.0, grazing).normalize();
            let r = specular_reading(n, l, v, 1.0, 1.3);
            assert!(r.is_finite() && r < peak, "grazing view {grazing}: {r}");
        }
        assert_eq!(specular_reading(n, -l, mirror, 1.0, 1.3), 0.0, "light from behind");
    }
}
