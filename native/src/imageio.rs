//! Image files of the capture directory and the face bundle: float EXR with named
//! channels (linear data, ground truth) and 16-bit PNG (camera frames that fit in full
//! scale). Encoders return bytes, so that callers write them atomically
//! ([`crate::files::write_atomic`]) and checksum exactly what they wrote.

use anyhow::{Context, Result, bail};
use exr::prelude::{
    AnyChannel, AnyChannels, Encoding, FlatSamples, Image, LineOrder, ReadChannels, ReadLayers, SmallVec,
};
use image::{ImageEncoder, codecs::png::PngEncoder};
use std::io::Cursor;
use std::path::Path;

/// A float image: `channels` of `width x height` row-major samples each.
#[derive(Debug, Clone, PartialEq)]
pub struct FloatImage {
    pub width: u32,
    pub height: u32,
    /// `(name, samples)` per channel, e.g. `R`, `G`, `B` or `Y`.
    pub channels: Vec<(String, Vec<f32>)>,
}

impl FloatImage {
    /// The samples of channel `name`.
    pub fn channel(&self, name: &str) -> Option<&[f32]> {
        self.channels.iter().find(|(n, _)| n == name).map(|(_, v)| v.as_slice())
    }
}

/// Named channels of one image (`R`, `G`, `B` or `Y`...), each row-major.
pub type Channels = Vec<(&'static str, Vec<f32>)>;

/// Interleaved RGB pixels as the channels `R`, `G`, `B`.
pub fn rgb_channels(pixels: &[[f32; 3]]) -> Channels {
    let [r, g, b] = [0, 1, 2].map(|c| pixels.iter().map(|p| p[c]).collect());
    vec![("R", r), ("G", g), ("B", b)]
}

/// EXR bytes (32-bit float, RLE-compressed 64 x 64 tiles, written in increasing order
/// so that the same image always gives the same bytes) of `channels`, each
/// `width * height` long.
pub fn exr_bytes(width: u32, height: u32, channels: &[(&str, &[f32])]) -> Result<Vec<u8>> {
    let n = (width * height) as usize;
    if let Some((name, c)) = channels.iter().find(|(_, c)| c.len() != n) {
        bail!("EXR channel {name}: {} samples for a {width} x {height} image", c.len());
    }
    let list: SmallVec<[AnyChannel<FlatSamples>; 4]> =
        channels.iter().map(|(name, c)| AnyChannel::new(*name, FlatSamples::F32(c.to_vec()))).collect();
    // The default encoding leaves the order to the threads that compress the tiles.
    let encoding = Encoding { line_order: LineOrder::Increasing, ..Encoding::FAST_LOSSLESS };
    let image =
        Image::from_encoded_channels((width as usize, height as usize), encoding, AnyChannels::sort(list));
    let mut out = Cursor::new(Vec::new());
    exr::prelude::WritableImage::write(&image).to_buffered(&mut out).context("encoding EXR")?;
    Ok(out.into_inner())
}

/// Reads an EXR's first layer as 32-bit floats.
pub fn read_exr(path: &Path) -> Result<FloatImage> {
    // The header first: a file may declare any size, and decoding would allocate it.
    let meta = exr::meta::MetaData::read_from_file(path, false)
        .with_context(|| format!("reading EXR {}", path.display()))?;
    for header in &meta.headers {
        let size = header.layer_size;
        check_size(path, size.0 as u64, size.1 as u64)?;
    }
    let image = exr::prelude::read()
        .no_deep_data()
        .largest_resolution_level()
        .all_channels()
        .first_valid_layer()
        .all_attributes()
        .from_file(path)
        .with_context(|| format!("reading EXR {}", path.display()))?;
    let layer = image.layer_data;
    let size = layer.size;
    let channels = layer
        .channel_data
        .list
        .into_iter()
        .map(|c| {
            let v = match c.sample_data {
                FlatSamples::F32(v) => v,
                FlatSamples::F16(v) => v.into_iter().map(f32::from).collect(),
                FlatSamples::U32(v) => v.into_iter().map(|x| x as f32).collect(),
            };
            (c.name.to_string(), v)
        })
        .collect();
    Ok(FloatImage { width: size.0 as u32, height: size.1 as u32, channels })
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

    /// Tiles are compressed on several threads; the file must not depend on which
    /// finished first (report.json checksums every map).
    #[test]
    fn the_same_image_gives_the_same_exr_bytes() {
        let (w, h) = (640usize, 480usize);
        let noise: Vec<f32> = (0..w * h).map(|i| ((i * 7919) % 1013) as f32 / 1013.0).collect();
        let first = exr_bytes(w as u32, h as u32, &[("R", &noise), ("G", &noise)]).unwrap();
        for _ in 0..8 {
            assert!(exr_bytes(w as u32, h as u32, &[("R", &noise), ("G", &noise)]).unwrap() == first);
        }
    }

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
