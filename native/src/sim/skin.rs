//! The skin's optical coefficients at a surface point: the scene's Table 2 regions
//! (in the scene's head frame), its uniform preset, or its UV-space maps.

use crate::scene::{LoadedScene, SkinSource, regions};
use glam::DVec3;

/// `(sigma_a, sigma_s_prime)` per channel (R, G, B), 1/mm, at `p_mm` with texture
/// coordinates `uv`, with the head frame `(centre, half_axes)` of
/// [`LoadedScene::region_frame`].
pub fn coefficients_at(
    scene: &LoadedScene,
    frame: (DVec3, DVec3),
    p_mm: DVec3,
    uv: [f64; 2],
) -> ([f64; 3], [f64; 3]) {
    match &scene.skin {
        SkinSource::Uniform(p) => (p.sigma_a, p.sigma_s_prime),
        SkinSource::Regions(subject) => regions::coefficients(*subject, (p_mm - frame.0) / frame.1),
        SkinSource::Maps(maps) => maps.at(uv),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene;
    use std::path::Path;

    #[test]
    fn uniform_and_region_skins() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/scenes");
        let slab = scene::load(&dir.join("flat-slab.toml")).unwrap();
        let frame = (DVec3::ZERO, DVec3::ONE);
        assert_eq!(coefficients_at(&slab, frame, DVec3::new(5.0, 5.0, 0.0), [0.5; 2]).0, [0.032, 0.17, 0.48]);
        let head = scene::load(&dir.join("default.toml")).unwrap();
        let frame = head.region_frame(DVec3::ZERO, DVec3::ONE);
        // The lips' centre (normalised (0, -0.51, 0.9)) carries the female lips.
        let lips = coefficients_at(&head, frame, DVec3::new(0.0, -0.51 * 110.0, 0.9 * 95.0), [0.5; 2]);
        assert_eq!(lips.0, dipolar_core::presets::preset("female-lips").unwrap().sigma_a);
    }
}
