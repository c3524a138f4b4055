//! `dipolar patterns`: the projector images of the capture sequence, as PNG files and
//! a manifest, for projector software of the user's own (`docs/pattern-sequence.md`).

use crate::args::StripeArgs;
use crate::files::{sha256_hex, write_atomic};
use anyhow::{Context, Result, bail};
use dipolar_core::sequence::{Axis, PatternImage, SequenceSpec, gray_bits};
use image::{ImageEncoder, codecs::png::PngEncoder};
use rayon::prelude::*;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Write the projector's capture sequence as 8-bit PNG images plus `patterns.json`.
///
/// Order: black, fully lit, the stripe images 0..P-1, then Gray codes of the columns and
/// of the rows (most significant bit first, each followed by its inverse). Files are
/// written under temporary names and renamed when complete; the manifest comes last,
/// so a directory with a manifest is always complete.
#[derive(clap::Args, Debug)]
#[command(after_help = "Examples:\n  \
    dipolar patterns --projector 1024x768 --out patterns\n  \
    dipolar patterns --projector 1920x1080 --stripe-width 6 --stripe-gap 34 --no-gray-rows --out p")]
pub struct Args {
    /// Projector resolution, WIDTHxHEIGHT pixels.
    #[arg(long, value_parser = parse_resolution, default_value = "1024x768")]
    projector: (u32, u32),
    /// Output directory (created if missing; files of the same names are replaced).
    #[arg(long)]
    out: PathBuf,
    #[command(flatten)]
    stripes: StripeArgs,
    /// Leave out the Gray codes of the rows (columns alone fix the stripe period).
    #[arg(long)]
    no_gray_rows: bool,
    #[command(flatten)]
    references: crate::args::ReferenceArgs,
}

/// Largest projector side accepted.
const MAX_SIDE: u32 = 16384;

fn parse_resolution(s: &str) -> Result<(u32, u32), String> {
    let err = || format!("'{s}': expected WIDTHxHEIGHT, e.g. 1024x768 (each 1 to {MAX_SIDE})");
    let (w, h) = s.split_once(['x', 'X']).ok_or_else(err)?;
    let (w, h): (u32, u32) = (w.trim().parse().map_err(|_| err())?, h.trim().parse().map_err(|_| err())?);
    if w == 0 || h == 0 || w > MAX_SIDE || h > MAX_SIDE {
        return Err(err());
    }
    Ok((w, h))
}

pub fn run(args: &Args) -> Result<ExitCode> {
    let (width_px, height_px) = args.projector;
    let spec = SequenceSpec {
        width_px,
        height_px,
        stripes: args.stripes.pattern()?,
        gray_columns: true,
        gray_rows: !args.no_gray_rows,
        references_every: args.references.references_every,
    };
    if args.out.is_file() {
        bail!("--out {}: is a file; give a directory", args.out.display());
    }
    std::fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
    // A manifest vouches for the files beside it: drop an older one before replacing them.
    let manifest_path = args.out.join("patterns.json");
    match std::fs::remove_file(&manifest_path) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
            return Err(e).with_context(|| format!("removing the old {}", manifest_path.display()));
        }
        _ => {}
    }
    let images = spec.images();
    eprintln!("writing {} patterns of {width_px}x{height_px} to {}", images.len(), args.out.display());
    let write = |(index, image): (usize, &PatternImage)| write_image(&args.out, &spec, index, *image);
    // One frame buffer per thread: beyond 4 Mpixel frames, one at a time bounds memory.
    let entries: Vec<serde_json::Value> = if u64::from(width_px) * u64::from(height_px) <= 4 << 20 {
        images.par_iter().enumerate().map(write).collect::<Result<_>>()?
    } else {
        images.iter().enumerate().map(write).collect::<Result<_>>()?
    };
    let manifest = serde_json::json!({
        "format": "dipolar-patterns/2",
        "software": concat!("dipolar ", env!("CARGO_PKG_VERSION")),
        "projector": {"width": width_px, "height": height_px},
        "stripes": {
            "width": spec.stripes.width_px(),
            "gap": spec.stripes.gap_px(),
            "orientation": match spec.stripes.orientation() {
                dipolar_core::Orientation::Vertical => "vertical",
                dipolar_core::Orientation::Horizontal => "horizontal",
            },
        },
        "gray": {
            "columns": spec.gray_columns,
            "rows": spec.gray_rows,
            "column_bits": gray_bits(width_px),
            "row_bits": gray_bits(height_px),
        },
        "references": {"every": spec.references_every},
        "images": entries,
    });
    let text = serde_json::to_string_pretty(&manifest)?;
    write_atomic(&manifest_path, text.as_bytes())?;
    outln!("{}", manifest_path.display());
    Ok(ExitCode::SUCCESS)
}

fn write_image(
    dir: &Path,
    spec: &SequenceSpec,
    index: usize,
    image: PatternImage,
) -> Result<serde_json::Value> {
    let (w, h) = (spec.width_px, spec.height_px);
    let mut pixels = vec![0u8; w as usize * h as usize];
    for (row, line) in pixels.chunks_mut(w as usize).enumerate() {
        for (column, p) in line.iter_mut().enumerate() {
            *p = (spec.level(image, column as u32, row as u32) * dipolar_core::sequence::PROJECTOR_LEVELS)
                .round() as u8;
        }
    }
    let mut png = Vec::new();
    PngEncoder::new(&mut png)
        .write_image(&pixels, w, h, image::ExtendedColorType::L8)
        .context("encoding PNG")?;
    let file = format!("{}.png", image.name());
    write_atomic(&dir.join(&file), &png)?;
    let mut entry =
        serde_json::json!({"index": index, "name": image.name(), "file": file, "sha256": sha256_hex(&png)});
    match image {
        PatternImage::Black => entry["kind"] = "black".into(),
        PatternImage::FullyLit => entry["kind"] = "full".into(),
        PatternImage::Stripe { index } => {
            entry["kind"] = "stripe".into();
            entry["stripe_index"] = index.into();
        }
        PatternImage::Gray { axis, bit, inverted } => {
            entry["kind"] = "gray".into();
            entry["axis"] = if axis == Axis::Column { "column" } else { "row" }.into();
            entry["bit"] = bit.into();
            entry["inverted"] = inverted.into();
        }
        PatternImage::Fringe { index, shift } => {
            entry["kind"] = "fringe".into();
            entry["reference_index"] = index.into();
            entry["shift"] = shift.into();
        }
    }
    Ok(entry)
}
