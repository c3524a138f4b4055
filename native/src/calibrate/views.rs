//! Recording a calibration view: the board under the fully lit pattern (its corners),
//! then the Gray codes of projector columns and rows with their inverses, decoded in a
//! window around each corner and carried into the projector by a local homography.

use super::corners::{self, Grey};
use super::through_local_homography;
use crate::capture::projector::{Cue, Projector};
use crate::capture::session::{Camera, RawFrame};
use anyhow::{Result, bail};
use dipolar_core::sequence::{Axis, PatternImage, SequenceSpec, decode_gray, gray_bits};
use std::time::Duration;

/// Half the side of the window of decoded pixels around a corner, pixels.
pub const WINDOW: i64 = 7;
/// A bit is certain when pattern and inverse differ by this fraction of the lit reading.
const MIN_CONTRAST: f64 = 0.1;
/// Widest projector interval a pixel's code may leave open (its finest bits blurred by
/// a camera pixel that spans several projector pixels), projector pixels: the interval's
/// centre is the reading; the local homography averages the rest.
const MAX_INTERVAL_PX: u64 = 8;

/// One view of the board.
#[derive(Debug, Clone)]
pub struct View {
    /// Camera pixel of each inner corner, board order.
    pub corners: Vec<[f64; 2]>,
    /// Projector pixel of each, where the window around it decoded.
    pub projector: Vec<Option<[f64; 2]>>,
    /// The camera's frame size, pixels.
    pub size: (u32, u32),
    /// The camera's ADC bits.
    pub bits: u32,
}

fn grey(frame: &RawFrame) -> Vec<f32> {
    let c = frame.channels as usize;
    frame.data.chunks_exact(c.max(1)).map(|p| p.iter().sum::<f32>() / c as f32).collect()
}

/// Shows `cue`, waits `latency`, grabs at `exposure_us`, as grey.
fn shot(
    camera: &mut dyn Camera,
    projector: &mut dyn Projector,
    image: PatternImage,
    exposure_us: f64,
    latency: Duration,
) -> Result<(u32, u32, Vec<f32>, u32)> {
    let name = image.name();
    projector.show(&Cue { name: &name, image, primary: None })?;
    std::thread::sleep(latency);
    let frame = camera.grab(exposure_us)?;
    Ok((frame.width, frame.height, grey(&frame), frame.bits))
}

/// Records view `index`: corners of the `cols x rows` board and their projector pixels.
pub fn record(
    camera: &mut dyn Camera,
    projector: &mut dyn Projector,
    sequence: &SequenceSpec,
    (cols, rows): (usize, usize),
    exposure_us: f64,
    latency: Duration,
    index: usize,
) -> Result<View> {
    let (w, h, full, bits) = shot(camera, projector, PatternImage::FullyLit, exposure_us, latency)?;
    let Some(found) = corners::find(&Grey { width: w as usize, height: h as usize, data: &full }, cols, rows)
    else {
        bail!(
            "view {index}: the {cols} x {rows} corners of the board are not all visible (the whole board in view, lit, in focus?)"
        );
    };
    let mut codes: Vec<Vec<(Vec<f32>, Vec<f32>)>> = Vec::new();
    for (axis, size) in [(Axis::Column, sequence.width_px), (Axis::Row, sequence.height_px)] {
        let mut bits = Vec::new();
        for bit in 0..gray_bits(size) {
            let normal = shot(
                camera,
                projector,
                PatternImage::Gray { axis, bit, inverted: false },
                exposure_us,
                latency,
            )?
            .2;
            let inverse = shot(
                camera,
                projector,
                PatternImage::Gray { axis, bit, inverted: true },
                exposure_us,
                latency,
            )?
            .2;
            bits.push((normal, inverse));
        }
        codes.push(bits);
    }
    let decode = |axis: usize, i: usize| -> Option<f64> {
        let readings: Vec<(f64, f64)> =
            codes[axis].iter().map(|(a, b)| (f64::from(a[i]), f64::from(b[i]))).collect();
        let g = decode_gray(&readings, MIN_CONTRAST * f64::from(full[i]));
        let interval = g.resolution(readings.len() as u32);
        (interval <= MAX_INTERVAL_PX).then(|| f64::from(g.value) + interval as f64 / 2.0)
    };
    let projector_points = found
        .iter()
        .map(|c| {
            let (cx, cy) = (c[0].floor() as i64, c[1].floor() as i64);
            let mut around = Vec::new();
            for y in cy - WINDOW..=cy + WINDOW {
                for x in cx - WINDOW..=cx + WINDOW {
                    if x < 0 || y < 0 || x >= i64::from(w) || y >= i64::from(h) {
                        continue;
                    }
                    let i = (y * i64::from(w) + x) as usize;
                    if let (Some(u), Some(v)) = (decode(0, i), decode(1, i)) {
                        around.push(([x as f64 + 0.5, y as f64 + 0.5], [u, v]));
                    }
                }
            }
            through_local_homography(*c, &around)
        })
        .collect();
    Ok(View { corners: found, projector: projector_points, size: (w, h), bits })
}
