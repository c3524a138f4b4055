//! The maps' image format: OpenEXR with named 32-bit float channels (`R`, `G`, `B` or
//! `Y`), to and from bytes, so that writers checksum exactly what they write and the
//! viewer reads maps embedded in `face.glb` without files. Also the capture directory's
//! float images (ground truth, EXR frames): one reader and one writer for every EXR of
//! the project.

use exr::prelude::{
    AnyChannel, AnyChannels, Encoding, FlatSamples, Image, LineOrder, ReadChannels, ReadLayers, SmallVec,
};
use std::fmt;
use std::io::Cursor;

/// A float image: `channels` of `width x height` row-major samples each.
#[derive(Debug, Clone, PartialEq)]
pub struct FloatImage {
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// `(name, samples)` per channel, e.g. `R`, `G`, `B` or `Y`, in the file's order
    /// (EXR sorts channels by name).
    pub channels: Vec<(String, Vec<f32>)>,
}

impl FloatImage {
    /// The samples of channel `name`.
    pub fn channel(&self, name: &str) -> Option<&[f32]> {
        self.channels.iter().find(|(n, _)| n == name).map(|(_, v)| v.as_slice())
    }
}

/// Why bytes did not become an EXR, or an EXR not bytes.
#[derive(Debug, Clone, PartialEq)]
pub enum ExrError {
    /// A channel's sample count is not `width * height`.
    ChannelLength {
        /// The channel.
        name: String,
        /// Its samples.
        samples: usize,
        /// The image's width and height.
        size: (u32, u32),
    },
    /// The header declares more pixels than the caller allows (checked before anything
    /// is allocated: a header may declare any size).
    TooLarge {
        /// Declared width and height.
        size: (u64, u64),
        /// The caller's limit, pixels.
        max_pixels: u64,
    },
    /// The header declares other dimensions than the caller expects.
    WrongSize {
        /// Declared width and height.
        size: (u64, u64),
        /// Expected width and height.
        expected: (u32, u32),
    },
    /// More channels than any map or frame has.
    TooManyChannels(usize),
    /// The EXR reader or writer failed.
    Codec(String),
}

impl fmt::Display for ExrError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::ChannelLength { name, samples, size } => {
                write!(f, "EXR channel {name}: {samples} samples for a {} x {} image", size.0, size.1)
            }
            Self::TooLarge { size, max_pixels } => write!(
                f,
                "the header declares {} x {} pixels, more than the {} Mpixel allowed",
                size.0,
                size.1,
                max_pixels >> 20
            ),
            Self::WrongSize { size, expected } => {
                write!(f, "{}x{}, but the camera has {}x{}", size.0, size.1, expected.0, expected.1)
            }
            Self::TooManyChannels(n) => write!(f, "{n} channels (a map has at most 3)"),
            Self::Codec(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for ExrError {}

/// Most channels an image may have.
const MAX_CHANNELS: usize = 16;

/// How [`encode_as`] stores an image's samples.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Storage {
    /// 32-bit floats, RLE-compressed 64 x 64 tiles: fast and exact (a face directory's
    /// maps, ground truth, frames).
    Exact,
    /// 16-bit half floats (11 significant bits: within 0.05 % of the value, from 6e-5 to
    /// 65504; smaller values keep 6e-8 absolute), ZIP-compressed blocks of 16 lines: a
    /// bundle's maps whose values need no more.
    Half,
    /// Half floats rounded to 8 significant bits (within 0.44 % of the value: the 3 lowest
    /// mantissa bits zero), ZIP-compressed like [`Storage::Half`]: a bundle's diagnostic
    /// maps (residual, confidence), statistics whose last digits mean nothing.
    Half8,
    /// 24-bit floats (PXR24: 32-bit floats rounded to 15 stored mantissa bits, within
    /// 1.6e-5 of the value), their differences ZIP-compressed in blocks of 16 lines: a
    /// bundle's maps that need more than half floats (depth in mm: half floats would step
    /// by 0.25 to 0.5 mm at 600 mm, these by 0.01 mm).
    Float24,
}

impl Storage {
    /// Its name in `face.glb` (`docs/face-format.md`).
    pub fn name(self) -> &'static str {
        match self {
            Self::Exact => "f32-rle",
            Self::Half => "f16-zip",
            Self::Half8 => "f16-8bit-zip",
            Self::Float24 => "f24-pxr24",
        }
    }
}

/// `v` as a half float with its `drop` lowest mantissa bits rounded away (to nearest, ties
/// away from zero; a carry into the exponent is the next power of two, as it should be).
fn half_rounded(v: f32, drop: u32) -> exr::prelude::f16 {
    let bits = exr::prelude::f16::from_f32(v).to_bits();
    let exponent_all_ones = bits & 0x7c00 == 0x7c00;
    if exponent_all_ones || drop == 0 {
        return exr::prelude::f16::from_bits(bits); // infinities and NaN as they are
    }
    let half = 1u16 << (drop - 1);
    let sign = bits & 0x8000;
    let magnitude = ((bits & 0x7fff) + half) & !((1u16 << drop) - 1);
    exr::prelude::f16::from_bits(sign | magnitude.min(0x7c00))
}

/// EXR bytes (32-bit float, RLE-compressed 64 x 64 tiles, written in increasing order
/// so that the same image always gives the same bytes) of `channels`, each
/// `width * height` long: [`encode_as`] with [`Storage::Exact`].
pub fn encode(width: u32, height: u32, channels: &[(&str, &[f32])]) -> Result<Vec<u8>, ExrError> {
    encode_as(width, height, channels, Storage::Exact)
}

/// EXR bytes of `channels` (each `width * height` long) stored as `storage` says, blocks
/// written in increasing order (the same image always gives the same bytes). Half floats
/// are rounded to nearest; values beyond their range become infinities, so callers keep
/// [`Storage::Half`] for maps whose values are within it.
pub fn encode_as(
    width: u32,
    height: u32,
    channels: &[(&str, &[f32])],
    storage: Storage,
) -> Result<Vec<u8>, ExrError> {
    let n = width as usize * height as usize;
    if let Some((name, c)) = channels.iter().find(|(_, c)| c.len() != n) {
        return Err(ExrError::ChannelLength {
            name: name.to_string(),
            samples: c.len(),
            size: (width, height),
        });
    }
    let samples = |c: &[f32]| match storage {
        Storage::Half => FlatSamples::F16(c.iter().map(|&v| exr::prelude::f16::from_f32(v)).collect()),
        Storage::Half8 => FlatSamples::F16(c.iter().map(|&v| half_rounded(v, 3)).collect()),
        Storage::Exact | Storage::Float24 => FlatSamples::F32(c.to_vec()),
    };
    let list: SmallVec<[AnyChannel<FlatSamples>; 4]> =
        channels.iter().map(|(name, c)| AnyChannel::new(*name, samples(c))).collect();
    // The default encoding leaves the order to the threads that compress the tiles.
    let encoding = match storage {
        Storage::Exact => Encoding { line_order: LineOrder::Increasing, ..Encoding::FAST_LOSSLESS },
        Storage::Half | Storage::Half8 => Encoding::SMALL_LOSSLESS,
        // PXR24 rounds 32-bit floats to 24 and compresses their horizontal differences:
        // a smooth map such as depth shrinks six times against ZIP (measured on the
        // default face at 640 x 480: 89 KB against 516 KB).
        Storage::Float24 => Encoding {
            compression: exr::compression::Compression::PXR24,
            blocks: exr::image::Blocks::ScanLines,
            line_order: LineOrder::Increasing,
        },
    };
    let image =
        Image::from_encoded_channels((width as usize, height as usize), encoding, AnyChannels::sort(list));
    let mut out = Cursor::new(Vec::new());
    exr::prelude::WritableImage::write(&image)
        .to_buffered(&mut out)
        .map_err(|e| ExrError::Codec(format!("encoding EXR: {e}")))?;
    Ok(out.into_inner())
}

/// What [`decode`] accepts before it allocates.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Limit {
    /// At most this many pixels (any shape).
    Pixels(u64),
    /// Exactly this width and height (a map of a known camera).
    Size(u32, u32),
}

/// The first layer of EXR `bytes` as 32-bit floats (16-bit and integer samples
/// converted), after checking its header against `limit`. Untrusted input: a header
/// is checked before any pixel is allocated.
pub fn decode(bytes: &[u8], limit: Limit) -> Result<FloatImage, ExrError> {
    let codec = |e: exr::error::Error| ExrError::Codec(e.to_string());
    let meta = exr::meta::MetaData::read_from_buffered(Cursor::new(bytes), false).map_err(codec)?;
    for header in &meta.headers {
        check(header.layer_size.0 as u64, header.layer_size.1 as u64, limit)?;
        if header.channels.list.len() > MAX_CHANNELS {
            return Err(ExrError::TooManyChannels(header.channels.list.len()));
        }
    }
    let image = exr::prelude::read()
        .no_deep_data()
        .largest_resolution_level()
        .all_channels()
        .first_valid_layer()
        .all_attributes()
        .from_buffered(Cursor::new(bytes))
        .map_err(codec)?;
    let layer = image.layer_data;
    let size = layer.size;
    check(size.0 as u64, size.1 as u64, limit)?;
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

fn check(width: u64, height: u64, limit: Limit) -> Result<(), ExrError> {
    match limit {
        Limit::Pixels(max) if width.saturating_mul(height) > max => {
            Err(ExrError::TooLarge { size: (width, height), max_pixels: max })
        }
        Limit::Size(w, h) if (width, height) != (u64::from(w), u64::from(h)) => {
            Err(ExrError::WrongSize { size: (width, height), expected: (w, h) })
        }
        _ => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Tiles are compressed on several threads; the bytes must not depend on which
    /// finished first (report.json checksums every map).
    #[test]
    fn the_same_image_gives_the_same_bytes() {
        let (w, h) = (640usize, 480usize);
        let noise: Vec<f32> = (0..w * h).map(|i| ((i * 7919) % 1013) as f32 / 1013.0).collect();
        let first = encode(w as u32, h as u32, &[("R", &noise), ("G", &noise)]).unwrap();
        for _ in 0..8 {
            assert!(encode(w as u32, h as u32, &[("R", &noise), ("G", &noise)]).unwrap() == first);
        }
    }

    #[test]
    fn images_round_trip_and_limits_are_checked_before_decoding() {
        let r: Vec<f32> = (0..15).map(|i| i as f32 * 0.1).collect();
        let g: Vec<f32> = (0..15).map(|i| -(i as f32)).collect();
        let bytes = encode(5, 3, &[("R", &r), ("G", &g)]).unwrap();
        let back = decode(&bytes, Limit::Pixels(15)).unwrap();
        assert_eq!((back.width, back.height), (5, 3));
        assert_eq!(back.channel("R").unwrap(), r.as_slice());
        assert_eq!(back.channel("G").unwrap(), g.as_slice());
        assert_eq!(decode(&bytes, Limit::Size(5, 3)).unwrap(), back);
        assert!(matches!(decode(&bytes, Limit::Pixels(14)), Err(ExrError::TooLarge { .. })));
        assert!(matches!(decode(&bytes, Limit::Size(3, 5)), Err(ExrError::WrongSize { .. })));
        assert!(matches!(encode(5, 3, &[("Y", &r[..3])]), Err(ExrError::ChannelLength { .. })));
        assert!(matches!(decode(&bytes[..bytes.len() / 2], Limit::Pixels(15)), Err(ExrError::Codec(_))));
        assert!(matches!(decode(b"not an exr", Limit::Pixels(15)), Err(ExrError::Codec(_))));
    }

    /// The bundle's storages keep what they promise, over the values maps hold (from
    /// 1e-4 to 2000, and zero), and give the same bytes for the same image.
    #[test]
    fn compact_storages_round_within_their_stated_precision() {
        let (w, h) = (97u32, 61u32);
        let n = (w * h) as usize;
        let values: Vec<f32> = (0..n)
            .map(|i| if i % 11 == 0 { 0.0 } else { 1e-4 * 2e7f32.powf((i * 7919 % n) as f32 / n as f32) })
            .collect();
        for (storage, relative) in [
            (Storage::Half, 4.9e-4),
            (Storage::Half8, 4.4e-3),
            (Storage::Float24, 1.6e-5),
            (Storage::Exact, 0.0),
        ] {
            let bytes = encode_as(w, h, &[("Y", &values)], storage).unwrap();
            assert!(
                bytes == encode_as(w, h, &[("Y", &values)], storage).unwrap(),
                "{storage:?}: deterministic"
            );
            let back = decode(&bytes, Limit::Size(w, h)).unwrap();
            let worst = values
                .iter()
                .zip(back.channel("Y").unwrap())
                .map(|(a, b)| if *a == 0.0 { f64::from(b.abs()) } else { f64::from((b / a - 1.0).abs()) })
                .fold(0.0, f64::max);
            // Half floats under 6.1e-5 are subnormal; the maps' values are above it.
            assert!(worst <= relative, "{storage:?}: worst relative error {worst:e}, promised {relative:e}");
        }
    }
}
