//! Binary PPM (Netpbm `P6`), the capture's fast frame encoding (`pnm16`,
//! docs/capture-format.md): a text header `P6 <width> <height> <maxval>` and the samples
//! as they are, RGB interleaved, two bytes each (big-endian) when `maxval` is 256 or
//! more, one below. No compression, so a frame decodes as fast as it is read; every
//! image tool reads it (Netpbm, ImageMagick, Pillow, OpenCV, the `image` crate).
//!
//! Hand-written because the format is a header and a byte swap: the `image` crate's
//! decoder goes through a generic sample buffer (a copy and a conversion more), and
//! this reader also checks the declared size against the file's before allocating.

use super::{MAX_PIXELS, check_size};
use anyhow::{Context, Result, bail};
use std::io::Read;
use std::path::Path;

/// Samples written at full scale (fractions of full scale times this).
const FULL_SCALE: f32 = 65535.0;

/// 16-bit PPM bytes of `rgb` (fractions of full scale, clamped to [0, 1]; NaN reads 0).
pub fn bytes(width: u32, height: u32, rgb: &[[f32; 3]]) -> Result<Vec<u8>> {
    if rgb.len() != (width as usize) * (height as usize) {
        bail!("PPM: {} pixels for a {width} x {height} image", rgb.len());
    }
    let header = format!("P6\n{width} {height}\n65535\n");
    let mut out = Vec::with_capacity(header.len() + rgb.len() * 6);
    out.extend_from_slice(header.as_bytes());
    for p in rgb {
        for v in p {
            // `as` saturates and maps NaN to 0.
            out.extend_from_slice(&((v.clamp(0.0, 1.0) * FULL_SCALE).round() as u16).to_be_bytes());
        }
    }
    Ok(out)
}

/// A parsed header: the size, `maxval`, and where the samples start.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Header {
    pub width: u32,
    pub height: u32,
    pub maxval: u32,
    pub data_offset: usize,
}

impl Header {
    /// Bytes of sample data the header declares.
    pub fn data_len(&self) -> u64 {
        let per_sample = if self.maxval >= 256 { 2 } else { 1 };
        u64::from(self.width) * u64::from(self.height) * 3 * per_sample
    }
}

/// Parses the header at the start of `bytes` (at least the whole header): `P6`, width,
/// height and maxval separated by whitespace, `#` comments to the end of a line
/// between them, one whitespace byte after maxval.
pub fn parse_header(bytes: &[u8]) -> Result<Header> {
    if !bytes.starts_with(b"P6") {
        bail!("not a binary PPM (it does not start with P6)");
    }
    let mut at = 2;
    let mut field = || -> Result<u32> {
        // Whitespace and comments, then digits.
        loop {
            match bytes.get(at) {
                Some(b) if b.is_ascii_whitespace() => at += 1,
                Some(b'#') => {
                    while bytes.get(at).is_some_and(|b| *b != b'\n' && *b != b'\r') {
                        at += 1;
                    }
                }
                Some(b) if b.is_ascii_digit() => break,
                Some(b) => bail!("unexpected byte {b:#04x} in the PPM header"),
                None => bail!("the PPM header ends early"),
            }
        }
        let start = at;
        while bytes.get(at).is_some_and(u8::is_ascii_digit) {
            at += 1;
        }
        let text = std::str::from_utf8(&bytes[start..at]).unwrap_or("");
        text.parse::<u32>().with_context(|| format!("PPM header field {text:?}"))
    };
    let (width, height, maxval) = (field()?, field()?, field()?);
    // Exactly one whitespace byte before the samples.
    if !bytes.get(at).is_some_and(u8::is_ascii_whitespace) {
        bail!("the PPM header ends early (no whitespace after maxval)");
    }
    if width == 0 || height == 0 {
        bail!("the PPM header declares {width} x {height} pixels");
    }
    if !(1..=65535).contains(&maxval) {
        bail!("PPM maxval {maxval}: 1 to 65535");
    }
    Ok(Header { width, height, maxval, data_offset: at + 1 })
}

/// The largest header read before the samples (a header with long comments is refused).
const MAX_HEADER: usize = 4096;

/// The header of the PPM at `path` (its size checked against [`MAX_PIXELS`] and the
/// file's length), without reading its samples.
pub fn read_header(path: &Path) -> Result<Header> {
    let mut file = std::fs::File::open(path).with_context(|| format!("opening {}", path.display()))?;
    let length = file.metadata().with_context(|| format!("reading {}", path.display()))?.len();
    let mut start = Vec::with_capacity(MAX_HEADER);
    (&mut file)
        .take(MAX_HEADER as u64)
        .read_to_end(&mut start)
        .with_context(|| format!("reading {}", path.display()))?;
    let header = parse_header(&start).with_context(|| format!("{}", path.display()))?;
    check_size(path, u64::from(header.width), u64::from(header.height))?;
    let expected = header.data_offset as u64 + header.data_len();
    if length != expected {
        bail!(
            "{}: {length} bytes, a {} x {} PPM of maxval {} has {expected}",
            path.display(),
            header.width,
            header.height,
            header.maxval
        );
    }
    Ok(header)
}

/// The size of the PPM at `path`, from its header.
pub fn dimensions(path: &Path) -> Result<(u32, u32)> {
    read_header(path).map(|h| (h.width, h.height))
}

/// Reads the PPM at `path` as fractions of full scale (`sample / maxval`).
pub fn read(path: &Path) -> Result<(u32, u32, Vec<[f32; 3]>)> {
    // The header first: a declared size past the limit, or one the file does not hold,
    // is refused before anything image-sized is allocated.
    read_header(path)?;
    let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    decode(&bytes).with_context(|| format!("{}", path.display()))
}

/// A PPM read a run of pixels at a time, in order (its header checked first, as by
/// [`read_header`]): a frame is merged without a buffer of its whole bytes or pixels.
pub struct Pixels {
    file: std::io::BufReader<std::fs::File>,
    header: Header,
    left: u64,
    bytes: Vec<u8>,
    path: std::path::PathBuf,
}

impl Pixels {
    /// Opens the PPM at `path` after its header.
    pub fn open(path: &Path) -> Result<Self> {
        use std::io::{Seek, SeekFrom};
        let header = read_header(path)?;
        let mut file = std::fs::File::open(path).with_context(|| format!("opening {}", path.display()))?;
        file.seek(SeekFrom::Start(header.data_offset as u64))
            .with_context(|| format!("reading {}", path.display()))?;
        let left = u64::from(header.width) * u64::from(header.height);
        let file = std::io::BufReader::with_capacity(1 << 16, file);
        Ok(Self { file, header, left, bytes: Vec::new(), path: path.to_path_buf() })
    }

    /// The header read.
    pub fn header(&self) -> Header {
        self.header
    }

    /// Passes over the next `pixels` pixels without converting them (a band of rows
    /// further down the frame is read from its first pixel).
    pub fn skip(&mut self, pixels: u64) -> Result<()> {
        if pixels > self.left {
            bail!("{}: {pixels} pixels skipped, {} left", self.path.display(), self.left);
        }
        let per_pixel: u64 = if self.header.maxval >= 256 { 6 } else { 3 };
        let bytes = i64::try_from(pixels * per_pixel).context("a skip past 2^63 bytes")?;
        self.file.seek_relative(bytes).with_context(|| format!("reading {}", self.path.display()))?;
        self.left -= pixels;
        Ok(())
    }

    /// The next `out.len()` pixels, as fractions of full scale (`sample / maxval`, as
    /// [`decode`]).
    pub fn read(&mut self, out: &mut [[f32; 3]]) -> Result<()> {
        if out.len() as u64 > self.left {
            bail!("{}: {} pixels asked for, {} left", self.path.display(), out.len(), self.left);
        }
        let wide = self.header.maxval >= 256;
        self.bytes.resize(out.len() * if wide { 6 } else { 3 }, 0);
        self.file.read_exact(&mut self.bytes).with_context(|| format!("reading {}", self.path.display()))?;
        samples_into(&self.bytes, self.header.maxval, out);
        self.left -= out.len() as u64;
        Ok(())
    }
}

/// Decodes a whole PPM held in memory.
pub fn decode(bytes: &[u8]) -> Result<(u32, u32, Vec<[f32; 3]>)> {
    let h = parse_header(bytes)?;
    if u64::from(h.width) * u64::from(h.height) > MAX_PIXELS {
        bail!("the header declares {} x {} pixels, more than {MAX_PIXELS}", h.width, h.height);
    }
    let data = &bytes[h.data_offset.min(bytes.len())..];
    if data.len() as u64 != h.data_len() {
        bail!(
            "{} bytes of samples, a {} x {} PPM of maxval {} has {}",
            data.len(),
            h.width,
            h.height,
            h.maxval,
            h.data_len()
        );
    }
    let mut pixels = vec![[0f32; 3]; (h.width as usize) * (h.height as usize)];
    samples_into(data, h.maxval, &mut pixels);
    Ok((h.width, h.height, pixels))
}

/// Pixels from `bytes` of samples (two big-endian bytes each when `maxval` is 256 or
/// more, else one), as `sample / maxval`, into `out` (as many as both hold). A
/// division, not a multiply by the reciprocal: the same numbers as the PNG reader's
/// `v / 65535`, so that a capture fits to the bit alike in either encoding.
fn samples_into(bytes: &[u8], maxval: u32, out: &mut [[f32; 3]]) {
    let scale = maxval as f32;
    if maxval >= 256 {
        for (p, c) in out.iter_mut().zip(bytes.chunks_exact(6)) {
            *p = [[c[0], c[1]], [c[2], c[3]], [c[4], c[5]]].map(|s| f32::from(u16::from_be_bytes(s)) / scale);
        }
    } else {
        for (p, c) in out.iter_mut().zip(bytes.chunks_exact(3)) {
            *p = [c[0], c[1], c[2]].map(|s| f32::from(s) / scale);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn round_trips_and_reads_what_other_tools_write() {
        let rgb: Vec<[f32; 3]> = (0..15).map(|i| [i as f32 / 14.0, 0.5, 2.0]).collect();
        let (w, h, back) = decode(&bytes(5, 3, &rgb).unwrap()).unwrap();
        assert_eq!((w, h), (5, 3));
        for (a, b) in back.iter().zip(&rgb) {
            assert!((a[0] - b[0]).abs() < 1e-5 && (a[1] - 0.5).abs() < 1e-5 && a[2] == 1.0, "{a:?}");
        }
        // Netpbm's own layout: comments, other whitespace, an 8-bit and a 12-bit maxval.
        let mut eight = b"P6 # from another tool\n2\t1\r\n255\n".to_vec();
        eight.extend_from_slice(&[255, 0, 51, 0, 255, 102]);
        let (_, _, px) = decode(&eight).unwrap();
        assert_eq!(px, vec![[1.0, 0.0, 0.2], [0.0, 1.0, 0.4]]);
        let mut twelve = b"P6\n1 1\n4095\n".to_vec();
        twelve.extend_from_slice(&[0x0f, 0xff, 0x08, 0x00, 0x00, 0x00]);
        let (_, _, px) = decode(&twelve).unwrap();
        assert!(
            (px[0][0] - 1.0).abs() < 1e-6 && (px[0][1] - 2048.0 / 4095.0).abs() < 1e-6 && px[0][2] == 0.0
        );
        // The `image` crate, a third-party reader, reads what we write.
        let img = image::load_from_memory(&bytes(5, 3, &rgb).unwrap()).unwrap();
        let image::DynamicImage::ImageRgb16(buf) = img else { panic!("not 16-bit RGB") };
        assert_eq!(buf.get_pixel(4, 2).0, [65535, 32768, 65535]);
    }

    #[test]
    fn read_a_run_at_a_time_it_is_the_whole_decode() {
        let rgb: Vec<[f32; 3]> = (0..35).map(|i| [i as f32 / 34.0, 1.0 - i as f32 / 34.0, 0.25]).collect();
        let path = std::env::temp_dir().join(format!("dipolar-ppm-runs-{}.ppm", std::process::id()));
        std::fs::write(&path, bytes(7, 5, &rgb).unwrap()).unwrap();
        let (_, _, whole) = read(&path).unwrap();
        let mut pixels = Pixels::open(&path).unwrap();
        assert_eq!((pixels.header().width, pixels.header().height), (7, 5));
        let mut runs = vec![[0.0; 3]; 35];
        let (a, b) = runs.split_at_mut(12);
        pixels.read(a).unwrap();
        pixels.read(b).unwrap();
        assert_eq!(runs, whole);
        assert!(pixels.read(&mut [[0.0; 3]]).is_err(), "past the end");
        std::fs::remove_file(&path).unwrap();
    }

    #[test]
    fn bad_headers_and_short_files_are_errors() {
        let good = bytes(2, 2, &[[0.5; 3]; 4]).unwrap();
        for (bad, needle) in [
            (b"P3\n2 2\n65535\n".to_vec(), "P6"),
            (b"P6\n2 2\n".to_vec(), "early"),
            (b"P6\n0 2\n65535\n".to_vec(), "0 x 2"),
            (b"P6\n2 2\n70000\n".to_vec(), "maxval"),
            (b"P6\n2 x\n65535\n".to_vec(), "unexpected"),
            (good[..good.len() - 1].to_vec(), "bytes of samples"),
            (b"P6\n99999999 99999999\n65535\n".to_vec(), "more than"),
        ] {
            let e = format!("{:#}", decode(&bad).unwrap_err());
            assert!(e.contains(needle), "{needle}: {e}");
        }
    }

    proptest! {
        #[test]
        fn any_bytes_decode_or_fail_without_panicking(bytes in prop::collection::vec(any::<u8>(), 0..64)) {
            let mut input = b"P6\n".to_vec();
            input.extend(bytes);
            let _ = decode(&input);
        }
    }
}
