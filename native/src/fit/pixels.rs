//! Stages 5 to 7 of the fit: per pixel, the cosine and distance correction of every
//! image (divide by `E = cos(theta) / d^2` from the geometry), the core's profile fit
//! per channel on all cores, and a mask with one reason per pixel.

use super::geometry::PixelGeometry;
use super::hdr::Merged;
use dipolar_core::camera::pixel_area::PixelFootprint;
use dipolar_core::sequence::PatternImage;
use dipolar_core::{FitFlags, FitOptions, Indirect, ProfileFitter, ProfileInput, ScatterTable};
use rayon::prelude::*;

/// Smallest cosine to the projector or camera that is fitted (75 degrees).
pub const MIN_COSINE: f64 = 0.25;

/// Why a pixel has no fitted parameters: the face format's mask codes.
pub use dipolar_face::Reason;

/// What compensations the fit applies (each can be switched off to measure what it buys).
#[derive(Debug, Clone, PartialEq)]
pub struct Compensation {
    /// Divide by `cos(theta) / d^2` (off: by `1 / d^2`, as if facing the projector).
    pub cosine: bool,
    /// Per-pixel pitch from the tilted tangent plane (off: the facing footprint).
    pub angle_aware_pitch: bool,
    /// Merge all exposures (off: the first exposure only).
    pub hdr: bool,
    /// Model the optics the capture records: blur, projector falloff, vignetting (off:
    /// sharp stripes and uniform light, as before captures recorded them).
    pub optics: bool,
    /// Match each pixel against what the camera records from its angle (a Monte Carlo
    /// model with exit bands, `model::toward`); off: against the exitance, the light
    /// leaving in every direction, as fits did before. The dipole has no angles.
    pub view: bool,
    /// Model each camera pixel as recording the light over its area (its footprint
    /// across the stripes from the decoded columns, `dipolar_core::camera::pixel_area`);
    /// off: as a point at its centre, as fits did before.
    pub pixel_area: bool,
    /// A Bayer camera's capture: fit each colour at its own photosites only (the one
    /// reading of each pixel that was recorded, not interpolated) and fill the other two
    /// colours from the neighbours' fits (`fit::mosaic`); off: every colour at every
    /// pixel from the demosaiced frames as they are. Captures without a mosaic are fitted
    /// the same either way.
    pub photosites: bool,
    /// Optics to take instead of the capture's record (`--optics RIG`).
    pub optics_from: Option<super::optics::RigOptics>,
    /// With `options.indirect` the free offset (`Indirect::Harmonics`): pool the
    /// indirect light over this radius of skin, mm (`fit::indirect`); 0: each
    /// pixel's own offset, as fits did before.
    pub indirect_pool_mm: f64,
    /// A capture with motion references: estimate the motion and bring the stripes back
    /// to one pose before decoding and fitting (`fit::motion`); off: fit them as they
    /// are (the motion is still estimated and reported). Captures without references
    /// are fitted the same either way.
    pub motion: bool,
    /// The core's fit options (indirect handling among them).
    pub options: FitOptions,
    /// Camera rows merged at a time (`--band-rows`): `None` as many as
    /// `fit::hdr::BAND_BYTES` holds (the whole image for frames that read only
    /// whole), `Some(0)` the whole image. The maps are the same to the bit either way.
    pub band_rows: Option<usize>,
}

impl Default for Compensation {
    fn default() -> Self {
        Self {
            cosine: true,
            angle_aware_pitch: true,
            hdr: true,
            pixel_area: true,
            photosites: true,
            motion: true,
            optics: true,
            view: true,
            optics_from: None,
            indirect_pool_mm: 0.0,
            options: FitOptions::default(),
            band_rows: None,
        }
    }
}

/// Fitted values of one pixel, per channel (R, G, B).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PixelFit {
    pub sigma_a: [f32; 3],
    pub sigma_s_prime: [f32; 3],
    pub ld_mm: [f32; 3],
    pub rd: [f32; 3],
    pub residual: [f32; 3],
    pub indirect: [f32; 3],
    pub confidence: [f32; 3],
}

/// Fits every pixel; returns the fits and the mask. `blur_px`: each pixel's optics line
/// spread across the stripes (`fit/optics.rs`).
pub fn fit_pixels(
    merged: &Merged,
    geometry: &[Option<PixelGeometry>],
    blur_px: &[f64],
    tables: &[ScatterTable; 3],
    compensation: &Compensation,
    progress: &(dyn Fn(u64) + Sync),
) -> (Vec<PixelFit>, Vec<Reason>) {
    let mut fits = vec![PixelFit::default(); geometry.len()];
    let mut mask = vec![Reason::Undecodable; geometry.len()];
    let out = Outputs { fits: &mut fits, mask: &mut mask };
    fit_pixels_into(merged, geometry, blur_px, tables, compensation, None, &|_| true, out, progress);
    (fits, mask)
}

/// Where [`fit_pixels_into`] writes, per pixel.
pub struct Outputs<'a> {
    pub fits: &'a mut [PixelFit],
    pub mask: &'a mut [Reason],
}

/// [`fit_pixels`] of the pixels `chosen(i)` accepts, written into `out` (the others
/// are left as they are; `progress` counts them too, so the calls over a partition of
/// the pixels count each once only if each call is given only its share: it is given
/// the chosen pixels' count per row). `given`: per pixel, indirect light per reading
/// to remove (`PixelFit::indirect`'s unit, `fit::indirect::pool`); a pixel without
/// one is matched with `compensation.options` as they are.
#[allow(clippy::too_many_arguments)]
pub fn fit_pixels_into(
    merged: &Merged,
    geometry: &[Option<PixelGeometry>],
    blur_px: &[f64],
    tables: &[ScatterTable; 3],
    compensation: &Compensation,
    given: Option<&[Option<[f32; 3]>]>,
    chosen: &(dyn Fn(usize) -> bool + Sync),
    out: Outputs<'_>,
    progress: &(dyn Fn(u64) + Sync),
) {
    let p = tables[0].spec().stripes.period_px();
    let (full, stripes) = stage_images(merged, p);
    let images: Vec<&[[f32; 3]]> = std::iter::once(full).chain(stripes).collect();
    let inputs = Inputs { merged, images: &images, blur_px, compensation, geometry, given };
    let width = (merged.width as usize).max(1);
    // The rows `merged` holds, row by row into the output, allocated once: each thread
    // keeps its fitters' buffers, the progress bar moves per row.
    let rows = merged.rows();
    let band = rows.start * width..rows.end * width;
    (out.fits[band.clone()].par_chunks_mut(width).zip(out.mask[band.clone()].par_chunks_mut(width)))
        .zip(geometry[band].par_chunks(width))
        .enumerate()
        .for_each_init(
            || Scratch { fitters: tables.each_ref().map(ProfileFitter::new), profile: vec![0.0; p as usize] },
            |scratch, (y, ((fits, mask), row))| {
                let outputs = fits.iter_mut().zip(mask.iter_mut());
                let mut done = 0;
                for (x, (g, (fit, reason))) in row.iter().zip(outputs).enumerate() {
                    let at = Held { i: (rows.start + y) * width + x, j: y * width + x };
                    if chosen(at.i) {
                        (*fit, *reason) = fit_one(at, g.as_ref(), &inputs, scratch);
                        done += 1;
                    }
                }
                progress(done);
            },
        );
}

/// A pixel by its index in the camera image (`i`) and in the rows the merged band holds (`j`).
#[derive(Clone, Copy)]
struct Held {
    i: usize,
    j: usize,
}

/// The images the per-pixel stage reads: the fully lit one and the `period` stripes.
fn stage_images(merged: &Merged, period: u32) -> (&[[f32; 3]], Vec<&[[f32; 3]]>) {
    let full = merged.of(PatternImage::FullyLit).expect("validated sequences have a fully lit image");
    let stripes =
        (0..period).map(|index| merged.of(PatternImage::Stripe { index }).expect("validated")).collect();
    (full, stripes)
}

/// What every pixel's fit reads.
struct Inputs<'a> {
    merged: &'a Merged,
    /// The fully lit image, then the `P` stripe images.
    images: &'a [&'a [[f32; 3]]],
    /// Per pixel, the optics' line spread, projector pixels.
    blur_px: &'a [f64],
    compensation: &'a Compensation,
    /// Every pixel's geometry (a pixel's footprint comes from its neighbours' columns).
    geometry: &'a [Option<PixelGeometry>],
    /// Per pixel, indirect light per reading to remove, if pooled.
    given: Option<&'a [Option<[f32; 3]>]>,
}

/// A thread's reusable buffers: one fitter per channel table, one profile.
struct Scratch<'t> {
    fitters: [ProfileFitter<'t>; 3],
    profile: Vec<f64>,
}

/// The floor the per-pixel stage is measured against: one read, on the same threads,
/// of every value it reads (the fully lit and the `P` stripe images, three channels, at
/// every pixel with geometry). Returns their sum (so that nothing is optimised away).
pub fn stream_input(merged: &Merged, geometry: &[Option<PixelGeometry>], period: u32) -> f64 {
    let (full, stripes) = stage_images(merged, period);
    let width = (merged.width as usize).max(1);
    let rows = merged.rows();
    geometry[rows.start * width..rows.end * width]
        .par_chunks(width)
        .enumerate()
        .map(|(y, row)| {
            let mut s = [0.0f32; 3];
            for j in (0..row.len()).filter(|&x| row[x].is_some()).map(|x| y * width + x) {
                for image in std::iter::once(&full).chain(&stripes) {
                    for c in 0..3 {
                        s[c] += image[j][c];
                    }
                }
            }
            f64::from(s[0] + s[1] + s[2])
        })
        .sum()
}

/// Seconds of the fastest of three [`stream_input`] passes.
pub fn stream_input_seconds(merged: &Merged, geometry: &[Option<PixelGeometry>], period: u32) -> f64 {
    let read_once = || {
        let start = std::time::Instant::now();
        std::hint::black_box(stream_input(merged, geometry, period));
        start.elapsed().as_secs_f64()
    };
    (0..3).map(|_| read_once()).fold(f64::INFINITY, f64::min)
}

fn fit_one(
    Held { i, j }: Held,
    g: Option<&PixelGeometry>,
    inputs: &Inputs<'_>,
    scratch: &mut Scratch<'_>,
) -> (PixelFit, Reason) {
    let Inputs { merged, images, blur_px, compensation, geometry, given } = *inputs;
    let given = given.and_then(|g| g[i]);
    if merged.non_finite[j] {
        return (PixelFit::default(), Reason::NonFinite);
    }
    let Some(g) = g else { return (PixelFit::default(), Reason::Undecodable) };
    if g.cos_projector < MIN_COSINE {
        return (PixelFit::default(), Reason::GrazingProjector);
    }
    if g.cos_camera < MIN_COSINE {
        return (PixelFit::default(), Reason::GrazingCamera);
    }
    if merged.saturated[j] {
        return (PixelFit::default(), Reason::Saturated);
    }
    // Without the cosine correction the pixel is taken to face the projector (the
    // distance falloff stays corrected).
    let irradiance = if compensation.cosine { g.irradiance } else { g.irradiance / g.cos_projector };
    let pitch = if compensation.angle_aware_pitch { g.pitch_mm } else { g.facing_pitch_mm };
    let mut fit = PixelFit::default();
    let mut reason = if g.discontinuity { Reason::Discontinuity } else { Reason::Fitted };
    let (full, stripes) = images.split_first().expect("the fully lit image and the stripes");
    let (fitters, profile) = (&mut scratch.fitters, &mut scratch.profile);
    let per_irradiance = 1.0 / irradiance;
    let blur_px = if compensation.optics { blur_px.get(i).copied().unwrap_or(0.0) } else { 0.0 };
    let pixel = if compensation.pixel_area {
        let w = merged.width as usize;
        let h = geometry.len() / w.max(1);
        super::optics::column_steps(geometry, w, h, i % w, i / w).unwrap_or(PixelFootprint::POINT)
    } else {
        PixelFootprint::POINT
    };
    // A Bayer capture: the pixel's own colour only (`fit::mosaic` fills the others).
    let channels = match merged.mosaic {
        Some(cfa) => {
            let own = cfa.channel_at(i % merged.width as usize, i / merged.width as usize);
            own..own + 1
        }
        None => 0..3,
    };
    for c in channels {
        let rd = f64::from(full[j][c]) * per_irradiance;
        for (v, s) in profile.iter_mut().zip(stripes) {
            *v = f64::from(s[j][c]) * per_irradiance;
        }
        // The decoded column fixes the phase: 3x faster than estimating it per channel,
        // at the same accuracy (measured on the default capture).
        let input =
            ProfileInput { pixel, rd, pitch_mm: pitch, profile, column_px: Some(g.column_px), blur_px };
        let mut options = compensation.options;
        if let Some(given) = given {
            options.indirect = Indirect::Given { per_reading: f64::from(given[c]) * per_irradiance };
        }
        let Ok(result) = fitters[c].fit(&input, &options) else {
            return (PixelFit::default(), Reason::NoEstimate);
        };
        let Some(e) = result.estimate else {
            let why = if result.flags.contains(FitFlags::BLURRED_OUT) {
                Reason::BlurredOut
            } else if result.flags.contains(FitFlags::LOW_SIGNAL)
                || result.flags.contains(FitFlags::NO_MODULATION)
            {
                Reason::LowSignal
            } else {
                Reason::NoEstimate
            };
            return (PixelFit::default(), why);
        };
        if reason == Reason::Fitted
            && (result.flags.contains(FitFlags::LD_AT_TABLE_MIN)
                || result.flags.contains(FitFlags::LD_AT_TABLE_MAX)
                || result.flags.contains(FitFlags::RD_BEYOND_TABLE))
        {
            reason = Reason::TableEdge;
        }
        fit.sigma_a[c] = e.sigma_a as f32;
        fit.sigma_s_prime[c] = e.sigma_s_prime as f32;
        fit.ld_mm[c] = e.ld_mm as f32;
        fit.rd[c] = e.rd as f32;
        fit.residual[c] = result.residual as f32;
        fit.indirect[c] = (result.indirect * irradiance) as f32;
        fit.confidence[c] = result.confidence as f32;
    }
    (fit, reason)
}
