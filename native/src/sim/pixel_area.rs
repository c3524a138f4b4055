//! What a camera pixel records of the subsurface light: the exitance over its whole
//! area, not at its centre (`dipolar_core::camera::pixel_area`, docs/method.md section
//! 4). The subsurface sum gives the exitance at each pixel's centre point, image by
//! image; across the stripes the pixel's square covers a parallelogram of projector
//! coordinates (its corners traced onto the tangent plane and into the projector), so
//! its stripe profile is averaged over that footprint, harmonic by harmonic. The fully
//! lit image and the Gray codes are left as point samples (the first is smooth; the
//! second only moves where a code's edge crosses a pixel).

use crate::sim::subsurface::{Exit, Exitance};
use dipolar_core::Orientation;
use dipolar_core::camera::Pinhole;
use dipolar_core::camera::pixel_area::{PixelFootprint, ProfileIntegrator};
use dipolar_core::sequence::PatternImage;
use glam::DVec2;
use rayon::prelude::*;

/// The footprint of camera pixel (`x`, `y`) across the stripes: the projector
/// coordinate's change between the midpoints of its opposite edges, on the tangent
/// plane of what it sees. `None` where an edge's midpoint meets no projector pixel.
pub fn footprint(
    camera: &Pinhole,
    projector: &Pinhole,
    orientation: Orientation,
    exit: &Exit,
    x: u32,
    y: u32,
) -> Option<PixelFootprint> {
    let across = |pixel: DVec2| {
        let q = camera.ray_on_plane(pixel, exit.position_mm, exit.normal)?;
        let p = projector.project(q)?;
        Some(match orientation {
            Orientation::Vertical => p.x,
            Orientation::Horizontal => p.y,
        })
    };
    let (cx, cy) = (f64::from(x) + 0.5, f64::from(y) + 0.5);
    let along_x_px = across(DVec2::new(cx + 0.5, cy))? - across(DVec2::new(cx - 0.5, cy))?;
    let along_y_px = across(DVec2::new(cx, cy + 0.5))? - across(DVec2::new(cx, cy - 0.5))?;
    let f = PixelFootprint { along_x_px, along_y_px };
    f.is_finite().then_some(f)
}

/// Averages every pixel's stripe profile in `exitance` over the pixel's footprint;
/// returns the pixels integrated.
pub fn integrate(
    exitance: &mut Exitance,
    exits: &[Option<Exit>],
    images: &[PatternImage],
    camera: &Pinhole,
    projector: &Pinhole,
    orientation: Orientation,
) -> u64 {
    // The stripe images' places in the sequence, in phase order.
    let mut stripes: Vec<(u32, usize)> = images
        .iter()
        .enumerate()
        .filter_map(|(j, image)| match image {
            PatternImage::Stripe { index } => Some((*index, j)),
            _ => None,
        })
        .collect();
    stripes.sort_unstable();
    let p = stripes.len();
    let k = exitance.images;
    let width = exitance.width;
    if p < 2 {
        return 0;
    }
    exitance
        .data
        .par_chunks_mut(3 * k)
        .zip(exits)
        .enumerate()
        // Each thread's integrator (twiddles and buffers) and profile, made once.
        .map_init(
            || (ProfileIntegrator::new(p), vec![0.0; p]),
            |(integrator, profile), (i, (pixel, exit))| {
                let Some(exit) = exit else { return 0 };
                let (x, y) = (i as u32 % width, i as u32 / width);
                let Some(fp) = footprint(camera, projector, orientation, exit, x, y) else { return 0 };
                for c in 0..3 {
                    let channel = &mut pixel[c * k..(c + 1) * k];
                    for (v, &(_, j)) in profile.iter_mut().zip(&stripes) {
                        *v = f64::from(channel[j]);
                    }
                    integrator.integrate(profile, fp);
                    for (v, &(_, j)) in profile.iter().zip(&stripes) {
                        // Ringing of a point-sampled hard edge may dip below zero: light is not negative.
                        channel[j] = v.max(0.0) as f32;
                    }
                }
                1
            },
        )
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use dipolar_core::Medium;
    use dipolar_core::camera::Distortion;
    use glam::DVec3;

    /// The flat slab's rig (projector on the axis, camera beside it), both at 600 mm.
    fn rig() -> (Pinhole, Pinhole) {
        let at = |position: DVec3, resolution: [u32; 2]| {
            Pinhole::look_at(resolution, 20.0, position, DVec3::ZERO, DVec3::Y, Distortion::NONE)
        };
        (at(DVec3::new(60.0, 0.0, 600.0), [320, 240]), at(DVec3::new(0.0, 0.0, 600.0), [1024, 768]))
    }

    fn exit_at(camera: &Pinhole, x: u32, y: u32) -> Exit {
        let q = camera
            .ray_on_plane(DVec2::new(f64::from(x) + 0.5, f64::from(y) + 0.5), DVec3::ZERO, DVec3::Z)
            .unwrap();
        let medium = Medium::from_coefficients(0.032, 0.74, 1.3).unwrap();
        Exit { position_mm: q, normal: DVec3::Z, uv: [0.5, 0.5], media: [medium; 3] }
    }

    #[test]
    fn a_pixels_footprint_is_its_width_in_projector_pixels() {
        let (camera, projector) = rig();
        let exit = exit_at(&camera, 160, 120);
        let f = footprint(&camera, &projector, Orientation::Vertical, &exit, 160, 120).unwrap();
        // Same fov over 320 and 1024 pixels: 3.2 projector pixels per camera pixel, and
        // a little more, as the camera stands 3 mm farther off and 5.7 degrees aside.
        // (both factors 603 / 600: the distance, and 1 / cos of the camera's angle).
        let expected = 3.2 * (603.0 / 600.0) * (603.0 / 600.0);
        assert!((f.along_x_px - expected).abs() < 0.02, "{f:?} against {expected}");
        assert!(f.along_y_px.abs() < 0.01, "{f:?}");
        let rows = footprint(&camera, &projector, Orientation::Horizontal, &exit, 160, 120).unwrap();
        assert!(rows.along_x_px.abs() < 0.01 && (rows.along_y_px - f.along_x_px).abs() < 0.02, "{rows:?}");
    }

    #[test]
    fn stripe_images_are_averaged_and_the_rest_left_as_they_are() {
        let (camera, projector) = rig();
        let images: Vec<PatternImage> = [PatternImage::FullyLit]
            .into_iter()
            .chain((0..8).map(|index| PatternImage::Stripe { index }))
            .collect();
        let exits = vec![Some(exit_at(&camera, 0, 0)), None];
        let mut exitance = Exitance::zeros(2, 1, images.len());
        // A point-sampled stripe: lit in two phases of eight.
        for c in 0..3 {
            let base = c * images.len();
            exitance.data[base] = 0.5;
            exitance.data[base + 3] = 1.0;
            exitance.data[base + 4] = 1.0;
        }
        let before = exitance.data.clone();
        let done = integrate(&mut exitance, &exits, &images, &camera, &projector, Orientation::Vertical);
        assert_eq!(done, 1, "the pixel without skin is skipped");
        let stripes = &exitance.data[1..9];
        assert_eq!(exitance.data[0], 0.5, "the fully lit image stays");
        // Kept but for the ringing of so hard an edge, clamped at 0.
        assert!((stripes.iter().sum::<f32>() - 2.0).abs() < 0.01, "light is kept: {stripes:?}");
        assert!(stripes[2] > 0.05 && stripes[3] < 1.0, "spread into the neighbouring phases: {stripes:?}");
        assert_eq!(&exitance.data[27..], &before[27..], "nothing written where no skin is seen");
    }
}
