//! Image files of the capture directory and the face bundle: float EXR with named
//! channels (linear data, ground truth; the format's one reader and writer is
//! `dipolar_face::exr`, shared with the viewer), and 16-bit PNG and binary PPM
//! ([`ppm`]) for camera frames that fit in full scale. Encoders return bytes, so that callers write them atomically
//! ([`crate::files::write_atomic`]) and checksum exactly what they wrote.

use anyhow::{Context, Result, bail};
use dipolar_face::exr::{self, Limit};
use image::{ImageEncoder, codecs::png::PngEncoder};
use std::path::Path;

pub use dipolar_face::exr::FloatImage;

pub mod ppm;

/// Named channels of one image (`R`, `G`, `B` or `Y`...), each row-major.
pub type Channels = Vec<(&'static str, Vec<f32>)>;

/// Interleaved RGB pixels as the channels `R`, `G`, `B`.
pub fn rgb_channels(pixels: &[[f32; 3]]) -> Channels {
    let [r, g, b] = [0, 1, 2].map(|c| pixels.iter().map(|p| p[c]).collect());
    vec![("R", r), ("G", g), ("B", b)]
}

/// EXR bytes of `channels`, each `width * height` long (`dipolar_face::exr::encode`:
/// the same image always gives the same bytes).
pub fn exr_bytes(width: u32, height: u32, channels: &[(&str, &[f32])]) -> Result<Vec<u8>> {
    Ok(exr::encode(width, height, channels)?)
}

/// Reads an EXR's first layer as 32-bit floats (at most [`MAX_PIXELS`]).
pub fn read_exr(path: &Path) -> Result<FloatImage> {
    let bytes = std::fs::read(path).with_context(|| format!("reading EXR {}", path.display()))?;
    exr::decode(&bytes, Limit::Pixels(MAX_PIXELS)).with_context(|| format!("reading EXR {}", path.display()))
}

/// Most pixels an image file may declare: 64 Mpixel (the published camera is 4.6).
pub const MAX_PIXELS: u64 = 64 << 20;

/// Refuses a header that declares more than [`MAX_PIXELS`] before anything is allocated.
fn check_size(path: &Path, width: u64, height: u64) -> Result<()> {
    if width.saturating_mul(height) > MAX_PIXELS {
        bail!(
            "{}: the header declares {width} x {height} pixels, more than the {} Mpixel any camera or map here has",
            path.display(),
            MAX_PIXELS >> 20
        );
    }
    Ok(())
}

/// 16-bit RGB PNG bytes of `rgb` (fractions of full scale, clamped to [0, 1]).
pub fn png16_rgb_bytes(width: u32, height: u32, rgb: &[[f32; 3]]) -> Result<Vec<u8>> {
    if rgb.len() != (width * height) as usize {
        bail!("PNG: {} pixels for a {width} x {height} image", rgb.len());
    }
    // The encoder takes 16-bit samples in native byte order.
    let mut raw = Vec::with_capacity(rgb.len() * 6);
    for p in rgb {
        for v in p {
            raw.extend_from_slice(&((v.clamp(0.0, 1.0) * 65535.0).round() as u16).to_ne_bytes());
        }
    }
    let mut out = Vec::new();
    PngEncoder::new(&mut out)
        .write_image(&raw, width, height, image::ExtendedColorType::Rgb16)
        .context("encoding PNG")?;
    Ok(out)
}

/// The size of a 16-bit RGB PNG from its header, without decoding its pixels.
pub fn png16_rgb_dimensions(path: &Path) -> Result<(u32, u32)> {
    use image::ImageDecoder;
    let reader = image::ImageReader::open(path).with_context(|| format!("opening {}", path.display()))?;
    let reader = reader.with_guessed_format().with_context(|| format!("reading {}", path.display()))?;
    let decoder =
        reader.into_decoder().with_context(|| format!("reading the PNG header of {}", path.display()))?;
    if decoder.color_type() != image::ColorType::Rgb16 {
        bail!("{}: not a 16-bit RGB PNG ({:?})", path.display(), decoder.color_type());
    }
    let (w, h) = decoder.dimensions();
    check_size(path, u64::from(w), u64::from(h))?;
    Ok((w, h))
}

/// Reads a 16-bit RGB PNG as fractions of full scale.
pub fn read_png16_rgb(path: &Path) -> Result<(u32, u32, Vec<[f32; 3]>)> {
    // The header first: a declared size past the limit is refused before decoding.
    png16_rgb_dimensions(path)?;
    let img = image::ImageReader::open(path)
        .with_context(|| format!("opening {}", path.display()))?
        .decode()
        .with_context(|| format!("decoding PNG {}", path.display()))?;
    let image::DynamicImage::ImageRgb16(buf) = img else {
        bail!("{}: not a 16-bit RGB PNG", path.display());
    };
    let (w, h) = buf.dimensions();
    Ok((w, h, buf.pixels().map(|p| p.0.map(|v| f32::from(v) / 65535.0)).collect()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exr_and_png_round_trip() {
        let dir = std::env::temp_dir().join(format!("dipolar-imageio-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let (w, h) = (5, 3);
        let r: Vec<f32> = (0..15).map(|i| i as f32 * 0.1).collect();
        let g: Vec<f32> = (0..15).map(|i| -(i as f32)).collect();
        let bytes = exr_bytes(w, h, &[("R", &r), ("G", &g)]).unwrap();
        std::fs::write(dir.join("a.exr"), bytes).unwrap();
        let back = read_exr(&dir.join("a.exr")).unwrap();
        assert_eq!((back.width, back.height), (5, 3));
        assert_eq!(back.channel("R").unwrap(), r.as_slice());
        assert_eq!(back.channel("G").unwrap(), g.as_slice());
        assert!(exr_bytes(w, h, &[("Y", &r[..3])]).is_err());
        let rgb: Vec<[f32; 3]> = (0..15).map(|i| [i as f32 / 14.0, 0.5, 2.0]).collect();
        std::fs::write(dir.join("a.png"), png16_rgb_bytes(w, h, &rgb).unwrap()).unwrap();
        let (pw, ph, px) = read_png16_rgb(&dir.join("a.png")).unwrap();
        assert_eq!((pw, ph), (5, 3));
        for (a, b) in px.iter().zip(&rgb) {
            assert!((a[0] - b[0]).abs() < 1e-4 && (a[1] - 0.5).abs() < 1e-4 && a[2] == 1.0);
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
