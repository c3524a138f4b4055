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

/// EXR bytes (32-bit float, RLE-compressed 64 x 64 tiles, written in increasing order
/// so that the same image always gives the same bytes) of `channels`, each
/// `width * height` long.
pub fn encode(width: u32, height: u32, channels: &[(&str, &[f32])]) -> Result<Vec<u8>, ExrError> {
    let n = width as usize * height as usize;
    if let Some((name, c)) = channels.iter().find(|(_, c)| c.len() != n) {
        return Err(ExrError::ChannelLength {
            name: name.to_string(),
            samples: c.len(),
            size: (width, height),
        });
    }
    let list: SmallVec<[AnyChannel<FlatSamples>; 4]> =
        channels.iter().map(|(name, c)| AnyChannel::new(*name, FlatSamples::F32(c.to_vec()))).collect();
    // The default encoding leaves the order to the threads that compress the tiles.
    let encoding = Encoding { line_order: LineOrder::Increasing, ..Encoding::FAST_LOSSLESS };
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
}
