//! Indirect light: one bounce of inter-reflection over the mesh (`effects.indirect`).
//!
//! Light that entered the skin leaves it again (exitance `M = Rd_total E` at the
//! source, its few-mm subsurface spread neglected: inter-reflection integrates over
//! centimetres) and lights other parts of the face:
//! `E_ind(x) = sum_s Phi_s cos(theta_x) cos(theta_s) / (pi d^2 + A_s) V(x, s)`,
//! `Phi_s = Rd_total(s) P_s` the power a source patch re-emits per channel, `A_s` its
//! area (the disc-to-point form factor keeps near pairs finite), `V` visibility by ray
//! cast ([`Bvh`]). Sources are a level of the light pyramid, receivers a grid of camera
//! pixels; `E_ind` is smooth, so it is interpolated to every pixel (bilinear, among
//! grid neighbours on the same surface) and its subsurface response is taken as local,
//! `M_ind = Rd_total(x) E_ind` (error of order `ld^2 grad^2 E / E`).

use crate::sim::light::LightSamples;
use crate::sim::subsurface::{Exit, Exitance};
use dipolar_core::bvh::Bvh;
use glam::DVec3;
use rayon::prelude::*;
use std::f64::consts::PI;
use std::sync::atomic::{AtomicU64, Ordering};

/// Most source patches (a pyramid level is chosen to stay below it).
const MAX_SOURCES: usize = 4096;
/// Most receivers (the camera grid step is chosen to stay below it).
const MAX_RECEIVERS: usize = 4096;

/// Work done.
#[derive(Debug, Default)]
pub struct Counters {
    /// Visibility rays cast.
    pub rays: AtomicU64,
    /// Receivers evaluated.
    pub receivers: AtomicU64,
}

struct Source {
    centre: DVec3,
    normal: DVec3,
    area: f64,
    /// `Rd_total` per channel.
    rd: [f64; 3],
    /// Sheet, level, node.
    at: (usize, usize, usize),
}

/// Adds the indirect exitance to `exitance`; returns the indirect exitance per pixel
/// and channel averaged over the images flagged in `average_over` (the truth map).
pub fn add_indirect(
    samples: &LightSamples,
    exits: &[Option<Exit>],
    rd_at: &(dyn Fn(DVec3, [f64; 2]) -> [f64; 3] + Sync),
    bvh: &Bvh,
    exitance: &mut Exitance,
    average_over: &[bool],
    counters: &Counters,
) -> Vec<[f32; 3]> {
    let k = samples.images;
    let (w, h) = (exitance.width, exitance.height);
    let sources = sources(samples, rd_at);
    let seen = exits.iter().filter(|e| e.is_some()).count().max(1);
    let step = ((seen as f64 / MAX_RECEIVERS as f64).sqrt().ceil() as u32).max(1);
    let (gw, gh) = (w.div_ceil(step), h.div_ceil(step));
    // Irradiance at each receiver: 3 channels x k images.
    let receivers: Vec<Option<Vec<f32>>> = (0..gw * gh)
        .into_par_iter()
        .map(|g| {
            let (x, y) = ((g % gw) * step, (g / gw) * step);
            let exit = exits[(y * w + x) as usize].as_ref()?;
            counters.receivers.fetch_add(1, Ordering::Relaxed);
            let mut e = vec![0f32; 3 * k];
            let mut rays = 0;
            let r = exit.position_mm;
            for s in &sources {
                let d = s.centre - r;
                let d2 = d.length_squared();
                let cos_r = exit.normal.dot(d);
                let cos_s = -s.normal.dot(d);
                if cos_r <= 0.0 || cos_s <= 0.0 {
                    continue;
                }
                rays += 1;
                if bvh.occluded(r + exit.normal * 0.5, s.centre + s.normal * 0.5, 0.1) {
                    continue;
                }
                let g = cos_r * cos_s / d2 / (PI * d2 + s.area);
                let (sheet, level, node) = s.at;
                let power = &samples.sheets[sheet].levels[level].power[node * k..(node + 1) * k];
                for c in 0..3 {
                    let f = (g * s.rd[c]) as f32;
                    for (o, p) in e[c * k..(c + 1) * k].iter_mut().zip(power) {
                        *o += f * p;
                    }
                }
            }
            counters.rays.fetch_add(rays, Ordering::Relaxed);
            Some(e)
        })
        .collect();
    let average_count = average_over.iter().filter(|&&b| b).count().max(1) as f32;
    let rows: Vec<(usize, Vec<f32>, [f32; 3])> = exits
        .par_iter()
        .enumerate()
        .filter_map(|(i, exit)| {
            let exit = exit.as_ref()?;
            let (x, y) = (i as u32 % w, i as u32 / w);
            let e = interpolate(exits, &receivers, (x, y), (w, gw, gh, step), exit)?;
            let rd = rd_at(exit.position_mm, exit.uv);
            let mut m = vec![0f32; 3 * k];
            let mut mean = [0f32; 3];
            for c in 0..3 {
                for j in 0..k {
                    m[c * k + j] = rd[c] as f32 * e[c * k + j];
                    if average_over[j] {
                        mean[c] += m[c * k + j] / average_count;
                    }
                }
            }
            Some((i, m, mean))
        })
        .collect();
    let mut truth = vec![[0f32; 3]; (w * h) as usize];
    for (i, m, mean) in rows {
        for (o, v) in exitance.data[i * 3 * k..(i + 1) * 3 * k].iter_mut().zip(&m) {
            *o += v;
        }
        truth[i] = mean;
    }
    truth
}

/// The finest pyramid level (the same in every sheet) with at most [`MAX_SOURCES`] nodes.
fn sources(samples: &LightSamples, rd_at: &(dyn Fn(DVec3, [f64; 2]) -> [f64; 3] + Sync)) -> Vec<Source> {
    let levels = samples.sheets.iter().map(|s| s.levels.len()).min().unwrap_or(0);
    let level = (0..levels)
        .find(|&l| samples.sheets.iter().map(|s| s.levels[l].nodes.len()).sum::<usize>() <= MAX_SOURCES)
        .unwrap_or(levels.saturating_sub(1));
    let mut out = Vec::new();
    for (s, sheet) in samples.sheets.iter().enumerate() {
        let Some(lv) = sheet.levels.get(level) else { continue };
        for (n, node) in lv.nodes.iter().enumerate() {
            out.push(Source {
                centre: node.centre_mm,
                normal: node.normal,
                area: node.area_mm2,
                rd: rd_at(node.centre_mm, node.uv),
                at: (s, level, n),
            });
        }
    }
    out
}

/// Bilinear interpolation among the grid receivers around pixel `(x, y)` that lie on
/// the same surface (within three grid steps in 3-D); the nearest such receiver of
/// the 4 x 4 around it where bilinear finds none.
fn interpolate(
    exits: &[Option<Exit>],
    receivers: &[Option<Vec<f32>>],
    (x, y): (u32, u32),
    (w, gw, gh, step): (u32, u32, u32, u32),
    exit: &Exit,
) -> Option<Vec<f32>> {
    let p = exit.position_mm;
    let (fx, fy) = (f64::from(x) / f64::from(step), f64::from(y) / f64::from(step));
    let (i0, j0) = (fx.floor() as u32, fy.floor() as u32);
    let (tx, ty) = (fx - f64::from(i0), fy - f64::from(j0));
    let receiver = |i: u32, j: u32| -> Option<(&Vec<f32>, f64)> {
        if i >= gw || j >= gh {
            return None;
        }
        let e = receivers[(j * gw + i) as usize].as_ref()?;
        let q = exits[(j * step * w + i * step) as usize].as_ref()?.position_mm;
        Some((e, (q - p).length()))
    };
    // The grid spacing in mm near p, from the nearest existing neighbour.
    let mut spacing: f64 = 0.0;
    for (i, j) in [(i0, j0), (i0 + 1, j0), (i0, j0 + 1), (i0 + 1, j0 + 1)] {
        if let Some((_, d)) = receiver(i, j) {
            spacing = spacing.max(d);
        }
    }
    let limit = 3.0 * spacing.max(1e-9);
    let mut sum: Option<Vec<f32>> = None;
    let mut total = 0.0;
    for (i, j, wgt) in [
        (i0, j0, (1.0 - tx) * (1.0 - ty)),
        (i0 + 1, j0, tx * (1.0 - ty)),
        (i0, j0 + 1, (1.0 - tx) * ty),
        (i0 + 1, j0 + 1, tx * ty),
    ] {
        let Some((e, d)) = receiver(i, j) else { continue };
        if d > limit || wgt <= 0.0 {
            continue;
        }
        let acc = sum.get_or_insert_with(|| vec![0.0; e.len()]);
        for (a, v) in acc.iter_mut().zip(e) {
            *a += wgt as f32 * v;
        }
        total += wgt;
    }
    if let Some(mut s) = sum {
        s.iter_mut().for_each(|v| *v /= total as f32);
        return Some(s);
    }
    let mut best: Option<(&Vec<f32>, f64)> = None;
    for j in j0.saturating_sub(1)..j0 + 3 {
        for i in i0.saturating_sub(1)..i0 + 3 {
            if let Some((e, d)) = receiver(i, j)
                && best.is_none_or(|b| d < b.1)
            {
                best = Some((e, d));
            }
        }
    }
    best.map(|b| b.0.clone())
}
