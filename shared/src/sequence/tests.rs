//! Tests of [`super`] (`sequence`).

use super::*;
use crate::Orientation;

fn spec(width: u32, height: u32) -> SequenceSpec {
    SequenceSpec {
        width_px: width,
        height_px: height,
        stripes: StripePattern::default(),
        gray_columns: true,
        gray_rows: true,
        references_every: 0,
    }
}

#[test]
fn order_names_and_count() {
    let s = spec(1024, 768);
    let images = s.images();
    // 2 + 40 stripes + 2 x 10 column bits + 2 x 10 row bits.
    assert_eq!(images.len(), 2 + 40 + 20 + 20);
    assert_eq!(images[0].name(), "black");
    assert_eq!(images[1].name(), "full");
    assert_eq!(images[2].name(), "stripe-00");
    assert_eq!(images[41].name(), "stripe-39");
    assert_eq!(images[42].name(), "gray-col-00");
    assert_eq!(images[43].name(), "gray-col-00-inv");
    assert_eq!(images.last().unwrap().name(), "gray-row-09-inv");
    let mut names: alloc::vec::Vec<_> = images.iter().map(|i| i.name()).collect();
    names.sort();
    names.dedup();
    assert_eq!(names.len(), images.len(), "names are unique");
}

#[test]
fn motion_references_sit_among_the_stripes_and_their_fringes_give_the_coordinate() {
    let s = SequenceSpec { references_every: 8, ..spec(1024, 768) };
    let images = s.images();
    // References before stripes 0, 8, 16, 24, 32 and after 39: 6 of 3 images.
    assert_eq!(images.len(), 2 + 40 + 18 + 20 + 20);
    assert_eq!(images[2].name(), "fringe-00-0");
    assert_eq!(images[4].name(), "fringe-00-2");
    assert_eq!(images[5].name(), "stripe-00");
    assert_eq!(images[12].name(), "stripe-07");
    assert_eq!(images[13].name(), "fringe-01-0");
    let last_stripe = images.iter().rposition(|i| matches!(i, PatternImage::Stripe { .. })).unwrap();
    assert_eq!(images[last_stripe + 1].name(), "fringe-05-0");
    assert_eq!(images[last_stripe + 4].name(), "gray-col-00");
    let mut names: alloc::vec::Vec<_> = images.iter().map(|i| i.name()).collect();
    names.sort();
    names.dedup();
    assert_eq!(names.len(), images.len(), "names are unique");
    assert_eq!(SequenceSpec { references_every: 0, ..s }.images(), spec(1024, 768).images());
    // The three shifts' phase is the coordinate modulo the period, to a small part of
    // a pixel through the projector's 8-bit steps, whatever the skin's reflectance and
    // an offset of light; across the stripes only.
    for column in [0u32, 1, 100, 511, 1023] {
        for (albedo, offset) in [(1.0, 0.0), (0.07, 0.01)] {
            let readings = [0, 1, 2].map(|shift| {
                offset + albedo * s.level(PatternImage::Fringe { index: 0, shift }, column, 7 * shift)
            });
            let (x, modulation) = fringe_coordinate(readings).unwrap();
            let want = f64::from(column) % REFERENCE_PERIOD_PX;
            let error = crate::stripes::wrap(x - want + 32.0, 64.0) - 32.0;
            assert!(error.abs() < 0.05, "{column}: {x} vs {want}");
            assert!(modulation > 0.5, "{modulation}");
        }
        let level = s.level(PatternImage::Fringe { index: 0, shift: 1 }, column, 0);
        assert!((level * 255.0 - libm::round(level * 255.0)).abs() < 1e-9, "8-bit levels");
    }
    assert_eq!(fringe_coordinate([0.3, 0.3, 0.3]), None, "no modulation");
    assert_eq!(fringe_coordinate([f64::NAN, 0.3, 0.3]), None);
    assert_eq!(s.level(PatternImage::FullyLit, 3, 3), 1.0);
    assert_eq!(s.level(PatternImage::Black, 3, 3), 0.0);
}

#[test]
fn gray_codes_round_trip_every_column_and_row() {
    assert_eq!(gray_bits(0), 1);
    assert_eq!(gray_bits(1), 1);
    assert_eq!(gray_bits(2), 1);
    assert_eq!(gray_bits(3), 2);
    assert_eq!(gray_bits(u32::MAX), 32);
    assert_eq!(gray_bits(1024), 10);
    assert_eq!(gray_bits(1025), 11);
    for v in 0..5000 {
        assert_eq!(gray_decode(gray_encode(v)), v);
        // Neighbours differ in one bit.
        assert_eq!((gray_encode(v) ^ gray_encode(v + 1)).count_ones(), 1);
    }
    let s = spec(800, 600);
    for (axis, n) in [(Axis::Column, 800), (Axis::Row, 600)] {
        let bits = gray_bits(n);
        for v in 0..n {
            let (c, r) = if axis == Axis::Column { (v, 3) } else { (3, v) };
            let readings: alloc::vec::Vec<(f64, f64)> = (0..bits)
                .map(|bit| {
                    let lit = |inverted| {
                        if s.is_lit(PatternImage::Gray { axis, bit, inverted }, c, r) { 1.0 } else { 0.0 }
                    };
                    (lit(false), lit(true))
                })
                .collect();
            assert_eq!(decode_gray(&readings, 0.5), GrayReading { value: v, certain_bits: bits });
        }
    }
}

/// Blur as subsurface scattering does: the finest bits lose contrast first, and the
/// decoder stops there instead of guessing; what it returns contains the truth.
#[test]
fn blurred_codes_decode_to_an_interval_containing_the_truth() {
    let s = spec(1024, 4);
    let bits = gray_bits(1024);
    let blur = 6i64; // box blur of +-6 projector pixels
    let mut well_resolved = 0;
    let mut count = 0;
    for v in (0..1024).step_by(7) {
        let readings: alloc::vec::Vec<(f64, f64)> = (0..bits)
            .map(|bit| {
                let avg = |inverted| {
                    let mut sum = 0.0;
                    for d in -blur..=blur {
                        // Beyond the projector's edge there is no light in either image.
                        let Ok(c) = u32::try_from(v as i64 + d) else {
                            continue;
                        };
                        if c < 1024
                            && s.is_lit(PatternImage::Gray { axis: Axis::Column, bit, inverted }, c, 0)
                        {
                            sum += 1.0;
                        }
                    }
                    sum / (2 * blur + 1) as f64
                };
                (avg(false), avg(true))
            })
            .collect();
        let r = decode_gray(&readings, 0.2);
        let width = r.resolution(bits);
        assert!(
            r.value <= v && u64::from(v) < u64::from(r.value) + width,
            "v {v} outside [{}, +{width})",
            r.value
        );
        // Near a transition of a coarse bit its contrast drops too: fewer bits there.
        well_resolved += usize::from(r.certain_bits >= 6);
        count += 1;
    }
    assert!(well_resolved * 10 >= count * 8, "{well_resolved} of {count} pixels with >= 6 bits");
}

#[test]
fn low_contrast_and_nan_are_uncertain() {
    let r = decode_gray(&[(1.0, 0.0), (0.51, 0.49), (1.0, 0.0)], 0.1);
    assert_eq!(r.certain_bits, 1);
    assert_eq!(r.value, 0b110 & 0b100); // MSB 1 -> binary 1xx, low bits unknown -> 100
    assert_eq!(decode_gray(&[(f64::NAN, 0.0)], 0.1).certain_bits, 0);
    assert_eq!(decode_gray(&[], 0.1), GrayReading { value: 0, certain_bits: 0 });
    // More than 32 readings: the first 32 are read, no shift overflows.
    let many = alloc::vec![(1.0, 0.0); 40];
    let r = decode_gray(&many, 0.1);
    assert_eq!(r.certain_bits, 32);
    assert_eq!(r.value, gray_decode(u32::MAX));
    let none = GrayReading { value: 0, certain_bits: 0 };
    assert_eq!(none.resolution(32), 1u64 << 32);
    // A threshold of zero still treats equal readings as uncertain.
    assert_eq!(decode_gray(&[(0.5, 0.5)], 0.0).certain_bits, 0);
}

#[test]
fn stripes_follow_the_shared_convention() {
    let s = spec(64, 8);
    for k in 0..40 {
        for c in 0..64 {
            assert_eq!(
                s.is_lit(PatternImage::Stripe { index: k }, c, 5),
                StripePattern::default().is_lit(k, i64::from(c))
            );
        }
    }
    let h = SequenceSpec { stripes: StripePattern::new(8, 32, Orientation::Horizontal).unwrap(), ..s };
    assert!(
        h.is_lit(PatternImage::Stripe { index: 0 }, 50, 3)
            && !h.is_lit(PatternImage::Stripe { index: 0 }, 3, 50)
    );
    assert!(!s.is_lit(PatternImage::Black, 0, 0) && s.is_lit(PatternImage::FullyLit, 0, 0));
}

#[test]
fn phase_unwrapping_picks_the_nearest_period() {
    assert_eq!(unwrap_phase(100.0, 23.5, 40.0), 103.5);
    assert_eq!(unwrap_phase(119.0, 3.0, 40.0), 123.0);
    assert_eq!(unwrap_phase(82.0, 39.0, 40.0), 79.0);
    for coarse in [0.0, 17.3, 512.0, 1023.9] {
        for phase in [0.0, 0.5, 20.0, 39.9] {
            let u = unwrap_phase(coarse, phase, 40.0);
            assert!((u - coarse).abs() <= 20.0 + 1e-9);
            assert!((wrap(u, 40.0) - phase).abs() < 1e-9);
        }
    }
}
