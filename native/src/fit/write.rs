//! The face directory (`dipolar_face::FORMAT`, `docs/face-format.md`): camera-space EXR
//! maps, `face.glb` and `report.json`. Written into a staging directory beside the target and renamed
//! into place when complete, so a failed fit never leaves a face that looks whole.

use super::Face;
use super::pixels::Reason;
use crate::files::{sha256_hex, write_atomic};
use crate::imageio::{Channels, exr_bytes, rgb_channels};
use anyhow::{Context, Result};
use rayon::prelude::*;
use serde_json::json;
use std::path::Path;

/// The format version this build writes.
pub use dipolar_face::FORMAT;

/// Writes `face` as the directory `out` (replacing an earlier one), with `timings` and
/// the capture it came from in the report.
pub fn write_face(out: &Path, face: &Face, capture_dir: &Path) -> Result<serde_json::Value> {
    let name = out.file_name().and_then(|n| n.to_str()).context("--out has no directory name")?;
    let staging = out.with_file_name(format!(".{name}.partial-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&staging);
    let result = (|| -> Result<serde_json::Value> {
        std::fs::create_dir_all(staging.join("maps"))
            .with_context(|| format!("creating {}", staging.display()))?;
        let report = write_into(&staging, face, capture_dir)?;
        if out.exists() {
            std::fs::remove_dir_all(out).with_context(|| format!("replacing {}", out.display()))?;
        }
        std::fs::rename(&staging, out).with_context(|| format!("moving the face into {}", out.display()))?;
        Ok(report)
    })();
    if result.is_err() {
        let _ = std::fs::remove_dir_all(&staging);
    }
    result
}

/// A map as the face directory holds it (its file and checksum) and as the bundle embeds it.
pub struct Embedded {
    pub name: &'static str,
    pub file: String,
    pub sha256: String,
    /// The EXR bytes `face.glb` embeds, stored as `storage`.
    pub compact: Vec<u8>,
    pub storage: dipolar_face::exr::Storage,
}

fn write_into(dir: &Path, face: &Face, capture_dir: &Path) -> Result<serde_json::Value> {
    let (w, h) = (face.width, face.height);
    let n = (w * h) as usize;
    let fitted = |i: usize| face.mask[i] == Reason::Fitted;
    let rgb = |f: &dyn Fn(usize) -> [f32; 3]| {
        rgb_channels(&(0..n).map(|i| if fitted(i) { f(i) } else { [0.0; 3] }).collect::<Vec<_>>())
    };
    let geometry = |f: &dyn Fn(&super::geometry::PixelGeometry) -> [f32; 3]| {
        rgb_channels(&face.geometry.iter().map(|g| g.as_ref().map_or([0.0; 3], f)).collect::<Vec<_>>())
    };
    // Every map of the format, in its order (`dipolar_face::maps::MAPS`).
    let channels_of = |name: &str| -> Channels {
        match name {
            "sigma_a" => rgb(&|i| face.fits[i].sigma_a),
            "sigma_s_prime" => rgb(&|i| face.fits[i].sigma_s_prime),
            "ld" => rgb(&|i| face.fits[i].ld_mm),
            "rd" => rgb(&|i| face.fits[i].rd),
            "residual" => rgb(&|i| face.fits[i].residual),
            "indirect" => rgb(&|i| face.fits[i].indirect),
            "confidence" => rgb(&|i| face.fits[i].confidence),
            "mask" => vec![("Y", face.mask.iter().map(|r| f32::from(r.code())).collect())],
            "depth" => vec![(
                "Y",
                face.geometry.iter().map(|g| g.as_ref().map_or(0.0, |g| g.depth_mm as f32)).collect(),
            )],
            "normal" => geometry(&|g| g.normal.as_vec3().to_array()),
            other => unreachable!("the face format's map {other} has no writer"),
        }
    };
    // The maps encoded, written and hashed in parallel (at 2700 x 1700 one after the
    // other took 4-5 s), kept in the format's order.
    let embedded = dipolar_face::maps::MAPS
        .par_iter()
        .map(|spec| {
            let channels = channels_of(spec.name);
            debug_assert!(channels.iter().map(|(c, _)| *c).eq(spec.channels.iter().copied()));
            let refs: Vec<(&str, &[f32])> = channels.iter().map(|(c, v)| (*c, v.as_slice())).collect();
            let bytes = exr_bytes(w, h, &refs)?;
            // The bundle's copy, as compactly as the map's values allow.
            let compact = dipolar_face::exr::encode_as(w, h, &refs, spec.bundle)?;
            drop(channels);
            let file = format!("maps/{}.exr", spec.name);
            write_atomic(&dir.join(&file), &bytes)?;
            let sha256 = sha256_hex(&bytes);
            Ok(Embedded { name: spec.name, file, sha256, compact, storage: spec.bundle })
        })
        .collect::<Result<Vec<_>>>()?;
    let files: serde_json::Map<String, serde_json::Value> = embedded
        .iter()
        .map(|e| (e.name.to_string(), json!({ "file": e.file, "sha256": e.sha256 })))
        .collect();
    let report = report(face, capture_dir, files.clone());
    let medians: serde_json::Value = ["sigma_a", "sigma_s_prime", "ld", "rd"]
        .iter()
        .map(|key| {
            let per_channel: Vec<serde_json::Value> =
                ["R", "G", "B"].iter().map(|c| report["statistics"][key][c]["median"].clone()).collect();
            (key.to_string(), serde_json::Value::Array(per_channel))
        })
        .collect::<serde_json::Map<_, _>>()
        .into();
    let glb = super::glb::face_glb(face, &embedded, &medians)?;
    write_atomic(&dir.join("face.glb"), &glb)?;
    let text = serde_json::to_string_pretty(&report).context("encoding report.json")?;
    write_atomic(&dir.join("report.json"), format!("{text}\n").as_bytes())?;
    Ok(report)
}

/// `report.json`: provenance, per-stage times, pixels per mask reason, per-channel
/// statistics of each parameter over fitted pixels.
fn report(
    face: &Face,
    capture_dir: &Path,
    maps: serde_json::Map<String, serde_json::Value>,
) -> serde_json::Value {
    let counts: serde_json::Map<String, serde_json::Value> = Reason::ALL
        .iter()
        .map(|r| (r.name().to_string(), json!(face.mask.iter().filter(|m| *m == r).count())))
        .collect();
    let fitted: Vec<usize> = (0..face.mask.len()).filter(|&i| face.mask[i] == Reason::Fitted).collect();
    let stats = |f: &dyn Fn(usize) -> [f32; 3]| -> serde_json::Value {
        let per_channel: Vec<serde_json::Value> = (0..3)
            .map(|c| {
                let mut v: Vec<f64> = fitted.iter().map(|&i| f64::from(f(i)[c])).collect();
                v.sort_by(f64::total_cmp);
                if v.is_empty() {
                    return json!(null);
                }
                let q = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
                json!({ "median": q(0.5), "p05": q(0.05), "p95": q(0.95), "mean": v.iter().sum::<f64>() / v.len() as f64 })
            })
            .collect();
        json!({ "R": per_channel[0], "G": per_channel[1], "B": per_channel[2] })
    };
    json!({
        "format": FORMAT,
        "software": format!("dipolar {}", env!("CARGO_PKG_VERSION")),
        "capture": capture_dir.display().to_string(),
        "capture_source": face.manifest.source.kind,
        "resolution": [face.width, face.height],
        "camera": face.manifest.camera.pinhole,
        "eta": face.eta,
        "model": face.model.name(),
        "camera_gain_from_standard": face.gain,
        "standard_pixels": {
            "lit": face.standard.lit,
            "shadowed": face.standard.shadowed,
            "saturated": face.standard.saturated,
        },
        "units": { "sigma_a": "1/mm", "sigma_s_prime": "1/mm", "ld": "mm", "depth": "mm" },
        "timings_s": face.timings.iter().map(|(s, t)| json!({ "stage": s, "seconds": t })).collect::<Vec<_>>(),
        "mask_codes": Reason::codes_json(),
        "pixels": counts,
        "statistics": {
            "sigma_a": stats(&|i| face.fits[i].sigma_a),
            "sigma_s_prime": stats(&|i| face.fits[i].sigma_s_prime),
            "ld": stats(&|i| face.fits[i].ld_mm),
            "rd": stats(&|i| face.fits[i].rd),
        },
        "maps": maps,
        "per_pixel_speed": speed(face),
        "peak_memory_bytes": crate::memory::peak_bytes(),
        "truth_errors": truth_errors(face),
    })
}

/// The per-pixel stage against its floor, streaming its input once.
fn speed(face: &Face) -> serde_json::Value {
    // Both passes when the indirect light is pooled ("per-pixel fit (1 of 2: ...)").
    let stage: f64 = face.timings.iter().filter(|(s, _)| s.starts_with("per-pixel fit")).map(|t| t.1).sum();
    let pixels = face.geometry.iter().filter(|g| g.is_some()).count();
    json!({
        "stage_s": stage,
        "stream_input_s": face.stream_input_s,
        "pixels_read": pixels,
        "threads": rayon::current_num_threads(),
        "times_stream": if face.stream_input_s > 0.0 { stage / face.stream_input_s } else { 0.0 },
    })
}

/// Median and 90th-percentile relative errors against the capture's ground truth, or
/// `null` (a real capture, or one whose lens makes the pixels differ).
fn truth_errors(face: &Face) -> serde_json::Value {
    let Ok(t) = &face.truth else { return serde_json::Value::Null };
    let per = |v: &[[f64; 3]; 3]| -> serde_json::Value {
        super::truth::COMPARED
            .iter()
            .zip(v)
            .map(|((name, _), c)| (name.to_string(), json!({ "R": c[0], "G": c[1], "B": c[2] })))
            .collect::<serde_json::Map<_, _>>()
            .into()
    };
    json!({ "pixels": t.pixels, "median": per(&t.median), "p90": per(&t.p90) })
}
