//! From a camera buffer to linear readings: the pixel formats Dipolar reads.
//!
//! Readings are fractions of full scale: a `MonoN` code `c` reads `c / (2^N - 1)`.
//! 10- and 12-bit formats come in 16-bit little-endian containers (GenICam's
//! unpacked `Mono10`, `Mono12`, `BayerRG12`...), like `Mono16`. A Bayer format's frame
//! is its mosaic, one reading per photosite ([`Frame::mosaic`] says which colour is
//! where); `dipolar capture` demosaics it (`dipolar_core::camera::mosaic`).

pub use dipolar_core::camera::Cfa;

/// One frame: linear readings in `[0, 1]`, row-major, `channels` interleaved.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// 1 (mono, or a Bayer mosaic) or 3 (RGB).
    pub channels: u32,
    /// The colour filter of a Bayer format's photosites (`None`: mono or RGB).
    pub mosaic: Option<Cfa>,
    /// ADC bits of the format (the quantisation step is `1 / (2^bits - 1)`).
    pub bits: u32,
    /// Readings, `width * height * channels`.
    pub data: Vec<f32>,
}

/// A pixel format Dipolar reads, by its GenICam name.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// 8-bit mono.
    Mono8,
    /// 10-bit mono in 16-bit containers.
    Mono10,
    /// 12-bit mono in 16-bit containers.
    Mono12,
    /// 16-bit mono.
    Mono16,
    /// 8-bit RGB, interleaved.
    Rgb8,
    /// A Bayer mosaic (`BayerRG8` ... `BayerBG16`) of 8, 10, 12 or 16 bits, above 8 in
    /// 16-bit containers.
    Bayer(Cfa, u32),
}

/// Bits of the Bayer formats.
const BAYER_BITS: [u32; 4] = [8, 10, 12, 16];

impl Format {
    /// Every format, in the order Dipolar prefers them: the most bits first, mono before
    /// a mosaic of as many (a mono camera records each colour under one projector
    /// primary, at every pixel); a raw mosaic before the camera's own RGB (demosaiced by
    /// an unknown, maybe nonlinear, method), and a colour camera's mosaic before the
    /// mono it converts from it.
    pub fn preference() -> Vec<Format> {
        let bayer = |bits: u32| Cfa::ALL.map(|cfa| Format::Bayer(cfa, bits));
        let mut all = Vec::new();
        for (mono, bits) in
            [(Some(Format::Mono16), 16), (Some(Format::Mono12), 12), (Some(Format::Mono10), 10), (None, 8)]
        {
            all.extend(mono);
            all.extend(bayer(bits));
        }
        all.extend([Format::Rgb8, Format::Mono8]);
        all
    }

    /// The GenICam name.
    pub fn name(self) -> String {
        match self {
            Self::Mono8 => "Mono8".into(),
            Self::Mono10 => "Mono10".into(),
            Self::Mono12 => "Mono12".into(),
            Self::Mono16 => "Mono16".into(),
            Self::Rgb8 => "RGB8".into(),
            Self::Bayer(cfa, bits) => format!("Bayer{}{bits}", cfa.name()),
        }
    }

    /// The format named `name` (GenICam's names; `RGB8Packed` is the old name of RGB8).
    pub fn from_name(name: &str) -> Option<Format> {
        Some(match name {
            "Mono8" => Self::Mono8,
            "Mono10" => Self::Mono10,
            "Mono12" => Self::Mono12,
            "Mono16" => Self::Mono16,
            "RGB8" | "RGB8Packed" => Self::Rgb8,
            _ => {
                let rest = name.strip_prefix("Bayer")?;
                let cfa = Cfa::from_name(rest.get(..2)?)?;
                let bits: u32 = rest.get(2..)?.parse().ok()?;
                BAYER_BITS.contains(&bits).then_some(Self::Bayer(cfa, bits))?
            }
        })
    }

    /// ADC bits.
    pub fn bits(self) -> u32 {
        match self {
            Self::Mono8 | Self::Rgb8 => 8,
            Self::Mono10 => 10,
            Self::Mono12 => 12,
            Self::Mono16 => 16,
            Self::Bayer(_, bits) => bits,
        }
    }

    /// Colour channels per pixel (1 for a mosaic: one colour per photosite).
    pub fn channels(self) -> u32 {
        if self == Self::Rgb8 { 3 } else { 1 }
    }

    /// The colour filter of a Bayer format.
    pub fn mosaic(self) -> Option<Cfa> {
        match self {
            Self::Bayer(cfa, _) => Some(cfa),
            _ => None,
        }
    }

    /// Bytes per pixel.
    pub fn bytes_per_pixel(self) -> usize {
        match self {
            Self::Mono8 => 1,
            Self::Mono10 | Self::Mono12 | Self::Mono16 => 2,
            Self::Rgb8 => 3,
            Self::Bayer(_, bits) => bits.div_ceil(8) as usize,
        }
    }

    /// Whether each reading is one byte.
    fn bytewise(self) -> bool {
        self.bytes_per_pixel() == self.channels() as usize
    }

    /// The readings of a `width x height` image in `bytes`, or `None` when `bytes` is
    /// shorter than the image (a truncated buffer). Extra bytes (padding) are ignored.
    pub fn decode(self, bytes: &[u8], width: u32, height: u32) -> Option<Frame> {
        let samples = (width as usize).checked_mul(height as usize)?.checked_mul(self.channels() as usize)?;
        let needed = (width as usize).checked_mul(height as usize)?.checked_mul(self.bytes_per_pixel())?;
        let bytes = bytes.get(..needed)?;
        let full_scale = ((1u32 << self.bits()) - 1) as f32;
        let data: Vec<f32> = if self.bytewise() {
            bytes.iter().map(|&c| f32::from(c) / full_scale).collect()
        } else {
            bytes
                .chunks_exact(2)
                // Codes above full scale (garbage in the container's top bits) clip.
                .map(|c| (f32::from(u16::from_le_bytes([c[0], c[1]])) / full_scale).min(1.0))
                .collect()
        };
        debug_assert_eq!(data.len(), samples);
        Some(Frame {
            width,
            height,
            channels: self.channels(),
            mosaic: self.mosaic(),
            bits: self.bits(),
            data,
        })
    }

    /// Encodes readings (clamped to `[0, 1]`, rounded to the nearest code; NaN reads 0)
    /// into `out`, the inverse of [`Format::decode`]: what a fake camera sends.
    pub fn encode(self, readings: &[f32], out: &mut [u8]) {
        let full_scale = ((1u32 << self.bits()) - 1) as f32;
        let code = |v: f32| {
            let v = if v.is_nan() { 0.0 } else { v.clamp(0.0, 1.0) };
            (v * full_scale).round() as u16
        };
        if self.bytewise() {
            for (o, &v) in out.iter_mut().zip(readings) {
                *o = code(v) as u8;
            }
        } else {
            for (o, &v) in out.chunks_exact_mut(2).zip(readings) {
                o.copy_from_slice(&code(v).to_le_bytes());
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_format_round_trips_its_codes() {
        for format in Format::preference() {
            let (w, h) = (5u32, 3u32);
            let n = (w * h * format.channels()) as usize;
            let full = ((1u32 << format.bits()) - 1) as f32;
            let readings: Vec<f32> = (0..n).map(|i| (i as f32 * 37.0 % full).round() / full).collect();
            let mut bytes = vec![0u8; (w * h) as usize * format.bytes_per_pixel()];
            format.encode(&readings, &mut bytes);
            let frame = format.decode(&bytes, w, h).unwrap();
            assert_eq!(frame.data, readings, "{format:?}");
            assert_eq!(Format::from_name(&format.name()), Some(format));
            assert_eq!(frame.mosaic, format.mosaic());
        }
    }

    #[test]
    fn bayer_formats_are_named_as_genicam_names_them() {
        assert_eq!(Format::from_name("BayerRG8"), Some(Format::Bayer(Cfa::Rg, 8)));
        assert_eq!(Format::from_name("BayerBG12"), Some(Format::Bayer(Cfa::Bg, 12)));
        assert_eq!(Format::Bayer(Cfa::Gb, 16).name(), "BayerGB16");
        for bad in ["BayerRG", "BayerRG9", "BayerXY8", "Bayer", "BayerRG12p", "RGB16"] {
            assert_eq!(Format::from_name(bad), None, "{bad}");
        }
        // A 12-bit mosaic in 16-bit containers reads like Mono12, one reading per photosite.
        let frame = Format::Bayer(Cfa::Gr, 12).decode(&[0xff, 0x0f, 0x00, 0x08], 2, 1).unwrap();
        assert_eq!((frame.channels, frame.mosaic), (1, Some(Cfa::Gr)));
        assert!((frame.data[0] - 1.0).abs() < 1e-7 && (frame.data[1] - 2048.0 / 4095.0).abs() < 1e-7);
        // Preferred: the most bits, mono before a mosaic, the mosaic before the camera's RGB.
        let order = Format::preference();
        let at = |f: Format| order.iter().position(|o| *o == f).unwrap();
        assert!(at(Format::Mono12) < at(Format::Bayer(Cfa::Rg, 12)));
        assert!(at(Format::Bayer(Cfa::Rg, 12)) < at(Format::Mono10));
        assert!(at(Format::Bayer(Cfa::Bg, 8)) < at(Format::Rgb8) && at(Format::Rgb8) < at(Format::Mono8));
    }

    #[test]
    fn mono16_is_little_endian_and_full_scale_reads_one() {
        let frame = Format::Mono16.decode(&[0xff, 0xff, 0x00, 0x80], 2, 1).unwrap();
        assert_eq!(frame.data[0], 1.0);
        assert!((frame.data[1] - 32768.0 / 65535.0).abs() < 1e-7);
    }

    #[test]
    fn hostile_buffers_are_refused_or_clipped_never_out_of_range() {
        assert!(Format::Mono16.decode(&[0; 7], 2, 2).is_none(), "truncated");
        assert!(Format::Rgb8.decode(&[0; 8], u32::MAX, u32::MAX).is_none(), "absurd size");
        // Garbage in the top bits of a 12-bit container clips at full scale.
        let frame = Format::Mono12.decode(&[0xff, 0xff], 1, 1).unwrap();
        assert_eq!(frame.data, vec![1.0]);
        let mut out = [0u8; 6];
        Format::Mono16.encode(&[f32::NAN, f32::INFINITY, -1.0], &mut out);
        assert_eq!(out, [0, 0, 0xff, 0xff, 0, 0]);
    }
}
