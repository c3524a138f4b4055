//! The on-disk form of an [`McTable`], `dipolar-mc-table/2` (docs/mc-table-format.md):
//! little-endian, fixed header, `f32` payload, FNV-1a 64 checksum last. Version 1
//! (no exit bands: the exitance alone) still reads.
//!
//! | bytes | what |
//! |---|---|
//! | 8 | magic `DPLRMCT\0` |
//! | 4 | `u32` version = 2 |
//! | 3 x 4 | `u32` albedo nodes `K`, radial bins `B`, exit bands `V` |
//! | 7 x 8 | `f64` eta, g (0: isotropic after the similarity relation), u_max, rho_min, rho_max, max_path, view cosine (0: every direction) |
//! | 2 x 8 | `u64` photons, seed |
//! | 4 K V (B + 1) | `f32` escaping fraction `[node][view][bin]`, overflow last per band |
//! | 4 K V | `f32` standard error of each band's total |
//! | 4 K | `f32` standard error of each node's total |
//! | 8 | `u64` FNV-1a 64 of every byte before it |

use super::mc::{Exit, McTable};
use super::walk::WalkSpec;
use alloc::vec::Vec;
use core::fmt;

/// First bytes of a table file.
pub const MAGIC: [u8; 8] = *b"DPLRMCT\0";
/// The format version this code writes (and version 1 it reads).
pub const VERSION: u32 = 2;
/// Header bytes of version 1 and of version 2.
const HEADER_V1: usize = 8 + 4 + 8 + 6 * 8 + 2 * 8;
const HEADER_V2: usize = 8 + 4 + 12 + 7 * 8 + 2 * 8;

/// Why bytes are not a Monte Carlo table.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum McFormatError {
    /// Shorter than its header says, or longer.
    Length {
        /// Bytes needed.
        expected: usize,
        /// Bytes given.
        found: usize,
    },
    /// Not a table file.
    Magic,
    /// A version this code does not read.
    Version(u32),
    /// The checksum does not match: the file is damaged.
    Checksum,
    /// A header field is out of range (named).
    Field(&'static str),
    /// A stored value is negative or not finite.
    Value,
}

impl fmt::Display for McFormatError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::Length { expected, found } => {
                write!(f, "Monte Carlo table: {found} bytes, its header needs {expected}")
            }
            Self::Magic => write!(f, "not a Monte Carlo table (no DPLRMCT magic)"),
            Self::Version(v) => {
                write!(f, "Monte Carlo table version {v}; this build reads versions 1 to {VERSION}")
            }
            Self::Checksum => write!(f, "Monte Carlo table damaged: checksum mismatch"),
            Self::Field(name) => write!(f, "Monte Carlo table: header field {name} out of range"),
            Self::Value => write!(f, "Monte Carlo table: a stored fraction is negative or not finite"),
        }
    }
}

#[cfg(feature = "std")]
impl std::error::Error for McFormatError {}

/// FNV-1a, 64 bits.
fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &b| (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3))
}

struct Reader<'a>(&'a [u8]);
impl Reader<'_> {
    fn take<const N: usize>(&mut self) -> [u8; N] {
        let (a, rest) = self.0.split_at(N);
        self.0 = rest;
        a.try_into().unwrap_or([0; N])
    }
    fn u32(&mut self) -> u32 {
        u32::from_le_bytes(self.take())
    }
    fn u64(&mut self) -> u64 {
        u64::from_le_bytes(self.take())
    }
    fn f64(&mut self) -> f64 {
        f64::from_le_bytes(self.take())
    }
    fn f32(&mut self) -> f32 {
        f32::from_le_bytes(self.take())
    }
}

impl McTable {
    /// The table as `dipolar-mc-table/2` bytes.
    pub fn to_bytes(&self) -> Vec<u8> {
        let s = self.spec();
        let values = self.view_mass().len() + self.view_std_errs().len() + s.u_nodes;
        let mut out = Vec::with_capacity(HEADER_V2 + 4 * values + 8);
        out.extend_from_slice(&MAGIC);
        out.extend_from_slice(&VERSION.to_le_bytes());
        for n in [s.u_nodes, s.bins, s.views] {
            out.extend_from_slice(&(n as u32).to_le_bytes());
        }
        let view_cos = match self.exit() {
            Exit::AllDirections => 0.0,
            Exit::Toward(mu) => mu,
        };
        for v in [s.eta, 0.0, s.u_max, s.rho_min, s.rho_max, s.max_path, view_cos] {
            out.extend_from_slice(&v.to_le_bytes());
        }
        out.extend_from_slice(&self.photons().to_le_bytes());
        out.extend_from_slice(&self.seed().to_le_bytes());
        for v in self.view_mass().iter().chain(self.view_std_errs()).chain(self.total_std_errs()) {
            out.extend_from_slice(&v.to_le_bytes());
        }
        let sum = fnv1a(&out);
        out.extend_from_slice(&sum.to_le_bytes());
        out
    }

    /// Reads `dipolar-mc-table/2` (or `/1`) bytes, checking length, magic, version,
    /// checksum and every field before allocating by them.
    pub fn parse(bytes: &[u8]) -> Result<Self, McFormatError> {
        if bytes.len() < HEADER_V1 + 8 {
            return Err(McFormatError::Length { expected: HEADER_V1 + 8, found: bytes.len() });
        }
        if bytes[..8] != MAGIC {
            return Err(McFormatError::Magic);
        }
        let mut r = Reader(&bytes[8..]);
        let version = r.u32();
        if !(1..=VERSION).contains(&version) {
            return Err(McFormatError::Version(version));
        }
        if version == 2 && bytes.len() < HEADER_V2 + 8 {
            return Err(McFormatError::Length { expected: HEADER_V2 + 8, found: bytes.len() });
        }
        let (nodes, bins) = (r.u32() as usize, r.u32() as usize);
        let views = if version == 1 { 1 } else { r.u32() as usize };
        let [eta, g, u_max, rho_min, rho_max, max_path] = [(); 6].map(|_| r.f64());
        let view_cos = if version == 1 { 0.0 } else { r.f64() };
        let (photons, seed) = (r.u64(), r.u64());
        let spec = WalkSpec { eta, max_path, u_nodes: nodes, u_max, rho_min, rho_max, bins, views };
        if !spec.is_valid() {
            return Err(McFormatError::Field("nodes, bins, views, eta, u_max, rho or max_path"));
        }
        if g != 0.0 {
            return Err(McFormatError::Field("g (only 0, isotropic after the similarity relation)"));
        }
        let exit = if view_cos == 0.0 {
            Exit::AllDirections
        } else if view_cos > 0.0 && view_cos <= 1.0 && views == 1 {
            Exit::Toward(view_cos)
        } else {
            return Err(McFormatError::Field("view cosine (0, or in (0, 1] with one band)"));
        };
        let (header, band_errors) = if version == 1 { (HEADER_V1, 0) } else { (HEADER_V2, nodes * views) };
        let values = nodes * spec.node_len() + band_errors + nodes;
        let expected = header + 4 * values + 8;
        if bytes.len() != expected {
            return Err(McFormatError::Length { expected, found: bytes.len() });
        }
        let (body, sum) = bytes.split_at(expected - 8);
        if fnv1a(body) != u64::from_le_bytes(sum.try_into().unwrap_or([0; 8])) {
            return Err(McFormatError::Checksum);
        }
        let data: Vec<f32> = (0..values).map(|_| r.f32()).collect();
        if data.iter().any(|v| !(v.is_finite() && *v >= 0.0)) {
            return Err(McFormatError::Value);
        }
        let (view_mass, rest) = data.split_at(nodes * spec.node_len());
        let (view_err, total_err) = rest.split_at(band_errors);
        // Version 1 has one band, whose error is the node's.
        let view_err = if version == 1 { total_err } else { view_err };
        let table = Self::assemble(
            spec,
            photons,
            seed,
            exit,
            view_mass.to_vec(),
            view_err.to_vec(),
            total_err.to_vec(),
        );
        if !table.totals_fall() {
            return Err(McFormatError::Field("fractions (totals must be > 0 and fall with u)"));
        }
        Ok(table)
    }
}
