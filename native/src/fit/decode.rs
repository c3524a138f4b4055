//! Stage 3 of the fit: structured light. Each pixel's projector column from the Gray
//! code of the columns (pattern against inverse; decoding stops at the first bit whose
//! two readings differ by less than a fraction of the pixel's fully lit reading, where
//! subsurface scattering has blurred the code, docs/method.md section 3), refined to a
//! sub-pixel column by the phase of the stripe sequence, which is a phase-shift
//! sequence: its first harmonic places the stripe's centre.

use super::hdr::Merged;
use dipolar_core::StripePattern;
use dipolar_core::sequence::{Axis, PatternImage, SequenceSpec, decode_gray, gray_bits, unwrap_phase};
use rayon::prelude::*;
use std::f64::consts::PI;

/// Smallest pattern-inverse difference of a certain bit, as a fraction of the fully lit reading.
pub const MIN_CONTRAST: f64 = 0.1;
/// Pixels whose fully lit reading is below this fraction of the image's 99th percentile
/// are not lit skin (background noise would otherwise decode to random columns).
pub const MIN_LIT: f64 = 0.02;
/// Largest calibrated reading (reflectance times irradiance relative to the standard's)
/// taken as a real surface when choosing that percentile: no surface in the working
/// volume reads 100 times the white standard, so larger readings (a broken frame, a
/// hot pixel) cannot raise the floor and unlight the whole face.
pub const MAX_PLAUSIBLE: f64 = 100.0;

/// Per pixel: the continuous projector column across the stripes (`None`: undecodable),
/// of a whole image.
pub fn columns(merged: &Merged, sequence: &SequenceSpec) -> Vec<Option<f64>> {
    let floor = merged.of(PatternImage::FullyLit).map_or(0.0, lit_floor);
    columns_in(merged, sequence, floor)
}

fn brightness(v: &[f32; 3]) -> f64 {
    f64::from(v[0]) + f64::from(v[1]) + f64::from(v[2])
}

/// The fully lit brightness (summed channels) under which a pixel is not lit skin:
/// [`MIN_LIT`] of the whole image's 99th percentile of plausible readings.
pub fn lit_floor(full: &[[f32; 3]]) -> f64 {
    let mut b: Vec<f64> =
        full.iter().map(brightness).filter(|v| v.is_finite() && *v <= MAX_PLAUSIBLE).collect();
    b.sort_by(f64::total_cmp);
    MIN_LIT * b.get(b.len() * 99 / 100).copied().unwrap_or(0.0)
}

/// [`columns`] of the rows `merged` holds (a band of the image), with the whole image's
/// [`lit_floor`].
pub fn columns_in(merged: &Merged, sequence: &SequenceSpec, floor: f64) -> Vec<Option<f64>> {
    let stripes = sequence.stripes;
    let p = stripes.period_px() as usize;
    let (axis, n) = match stripes.orientation() {
        dipolar_core::Orientation::Vertical => (Axis::Column, sequence.width_px),
        dipolar_core::Orientation::Horizontal => (Axis::Row, sequence.height_px),
    };
    let bits = gray_bits(n);
    let has_code = match axis {
        Axis::Column => sequence.gray_columns,
        Axis::Row => sequence.gray_rows,
    };
    let full = merged.of(PatternImage::FullyLit);
    let stripe_images: Vec<&[[f32; 3]]> =
        (0..p as u32).filter_map(|index| merged.of(PatternImage::Stripe { index })).collect();
    // Per bit: the pattern's image and its inverse's.
    type Pair<'a> = (&'a [[f32; 3]], &'a [[f32; 3]]);
    let code: Vec<Pair> = if has_code {
        (0..bits)
            .filter_map(|bit| {
                Some((
                    merged.of(PatternImage::Gray { axis, bit, inverted: false })?,
                    merged.of(PatternImage::Gray { axis, bit, inverted: true })?,
                ))
            })
            .collect()
    } else {
        Vec::new()
    };
    let (Some(full), true, true) = (full, stripe_images.len() == p, code.len() == bits as usize) else {
        return vec![None; (merged.width * merged.height) as usize];
    };
    let width = merged.width.max(1) as usize;
    (0..(merged.width * merged.height) as usize)
        .into_par_iter()
        .map(|i| {
            let total = brightness(&full[i]);
            if total.is_nan() || total <= floor.max(0.0) {
                return None;
            }
            // A Bayer capture's pixel decodes from its photosite's own reading: the
            // interpolated colours mix neighbours on both sides of a code's edge.
            let own =
                merged.mosaic.map(|cfa| cfa.channel_at(i % width, merged.first_row as usize + i / width));
            let brightness = |v: &[f32; 3]| match own {
                Some(c) => f64::from(v[c]),
                None => brightness(v),
            };
            let lit = brightness(&full[i]);
            let readings: Vec<(f64, f64)> =
                code.iter().map(|(a, b)| (brightness(&a[i]), brightness(&b[i]))).collect();
            let g = decode_gray(&readings, MIN_CONTRAST * lit);
            let mut resolution = g.resolution(bits) as f64;
            let mut value = f64::from(g.value);
            if resolution > f64::from(stripes.period_px()) {
                // One uncertain bit among certain ones is a pixel on that bit's edge:
                // in a Gray code the columns either side differ in that bit only, so
                // either reading is within a pixel (the stripe phase does the rest).
                let (guess, uncertain) =
                    edge_decode(&readings, MIN_CONTRAST * lit, bits, stripes.period_px())?;
                value = f64::from(guess);
                resolution = f64::from(1u32 << uncertain);
            }
            let profile: Vec<f64> = stripe_images.iter().map(|img| brightness(&img[i])).collect();
            let phase = stripe_phase(&profile, &stripes)?;
            let coarse = value + resolution / 2.0;
            Some(unwrap_phase(coarse, phase, f64::from(stripes.period_px())))
        })
        .collect()
}

/// Decodes a Gray code whose leading (coarse) bits are all certain but one: returns the
/// column with every bit read by comparison, and how many trailing bits stay
/// uncertain. `None` when two or more coarse bits are uncertain (not an edge: no signal).
fn edge_decode(readings: &[(f64, f64)], min_contrast: f64, bits: u32, period: u32) -> Option<(u32, u32)> {
    // Bits whose place value is at least half the period must be right for unwrapping.
    let fine = (f64::from(period) / 2.0).log2().floor().max(0.0) as u32;
    let coarse = bits.saturating_sub(fine) as usize;
    let certain = |(a, b): &(f64, f64)| (a - b).abs() >= min_contrast;
    let uncertain_coarse = readings.iter().take(coarse).filter(|r| !certain(r)).count();
    if uncertain_coarse > 1 {
        return None;
    }
    let code = readings.iter().fold(0u32, |code, (a, b)| (code << 1) | u32::from(a > b));
    let trailing = readings.iter().rev().take_while(|r| !certain(r)).count() as u32;
    Some((dipolar_core::sequence::gray_decode(code), trailing.min(fine)))
}

/// The projector coordinate (modulo the period) of the point whose stripe profile is
/// `profile`: reading `k` is brightest when the lit pixels `[k, k + w)` are centred on
/// it, so the first harmonic's phase gives the centre `k* = u - w/2`.
pub fn stripe_phase(profile: &[f64], stripes: &StripePattern) -> Option<f64> {
    let p = profile.len() as f64;
    let (mut re, mut im) = (0.0, 0.0);
    for (k, v) in profile.iter().enumerate() {
        let a = 2.0 * PI * k as f64 / p;
        re += v * a.cos();
        im -= v * a.sin();
    }
    if !re.is_finite() || !im.is_finite() || re.hypot(im) == 0.0 {
        return None;
    }
    let centre = (-im.atan2(re)) * p / (2.0 * PI);
    Some(dipolar_core::stripes::wrap(centre + 0.5 * f64::from(stripes.width_px()), p))
}

#[cfg(test)]
mod tests {
    use super::*;
    use dipolar_core::Medium;
    use dipolar_core::synth::synthesize_profile;

    #[test]
    fn the_stripe_phase_recovers_the_projector_coordinate() {
        let stripes = StripePattern::default();
        let m = Medium::from_coefficients(0.032, 0.74, 1.3).unwrap();
        for u in [0.0, 3.3, 17.5, 39.9, 123.25] {
            let profile = synthesize_profile(&m, &stripes, u, 0.3).unwrap();
            let got = stripe_phase(&profile, &stripes).unwrap();
            let want = dipolar_core::stripes::wrap(u, 40.0);
            let diff = dipolar_core::stripes::wrap(got - want + 20.0, 40.0) - 20.0;
            assert!(diff.abs() < 0.02, "u {u}: phase gives {got}, want {want}");
        }
        assert_eq!(stripe_phase(&[0.0; 40], &stripes), None);
    }

    #[test]
    fn a_pixel_on_a_coarse_bit_edge_still_decodes_within_a_pixel() {
        use dipolar_core::sequence::gray_encode;
        let bits = 10;
        for column in [255u32, 511, 127, 300] {
            // The pixel straddles column and column + 1: the bit where their codes differ reads equal.
            let (a, b) = (gray_encode(column), gray_encode(column + 1));
            let readings: Vec<(f64, f64)> = (0..bits)
                .map(|k| {
                    let shift = bits - 1 - k;
                    let (x, y) = ((a >> shift) & 1, (b >> shift) & 1);
                    if x != y {
                        (0.5, 0.5)
                    } else if x == 1 {
                        (1.0, 0.0)
                    } else {
                        (0.0, 1.0)
                    }
                })
                .collect();
            let (value, uncertain) = edge_decode(&readings, 0.1, bits, 40).unwrap();
            assert!(value == column || value == column + 1, "{column}: {value}");
            assert!(uncertain <= 1, "only an edge in the last bit leaves it uncertain: {uncertain}");
        }
        // Two uncertain coarse bits: no signal, no guess.
        let mut readings = vec![(1.0, 0.0); 10];
        readings[0] = (0.5, 0.5);
        readings[2] = (0.5, 0.5);
        assert_eq!(edge_decode(&readings, 0.1, 10, 40), None);
    }
}
