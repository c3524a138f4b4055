//! The lookup table of docs/method.md section 6.3, one per colour channel, over
//! `rd` x `ld` (linear in `rd`, logarithmic in `ld`).
//!
//! **What an entry holds.** Not a profile at one phase but the medium's *shape*
//! in the Fourier domain: the normalised transfer `tau_n = L^(omega_n) / L^(0)` at the
//! stripe harmonics `omega_n = 2 pi n / P` (per projector pixel), `n = 1..=harmonics`,
//! from the closed form of [`crate::Medium::line_transfer`]. The area-normalised
//! profile of a point at any projector coordinate `u` follows exactly
//! ([`crate::synth::profile_from_transfer`]):
//! `m_k = 1/P + sum_n (a_n / w) tau_n cos(2 pi n (k - u + w/2) / P)`.
//! So one table serves every phase (no sub-pixel phase axis, no resampling of the
//! measured profile) and, being in projector-pixel units, every `pitch_mm`
//! (`ld_px = ld_mm / pitch_mm`). Entries need no quadrature, so building is cheap.
//!
//! **What it leaves out.** Harmonics above `harmonics` are dropped; that matters only
//! for profiles sharper than a fraction of a pixel (`z_r` below ~0.2 px), where
//! [`ScatterTable::truncation_bound`] says how much, and the fit flags it.
//!
//! Values are stored as `f32`: they lie in [0, 1] and `f32` keeps 6e-8 of them, far
//! below any measurement noise, at half the memory and bandwidth of `f64`. All
//! arithmetic on them is `f64`.

use crate::fresnel;
use crate::medium::{Medium, MediumError};
use crate::stripes::StripePattern;
use crate::synth::box_harmonic;
use crate::transport::Model;
use alloc::vec;
use alloc::vec::Vec;
use core::f64::consts::PI;
use core::fmt;

mod forms;
pub(crate) use forms::Aliases;
pub(crate) use forms::evaluate as evaluate_form;

/// A colour channel, with its default table range.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Channel {
    /// Red: the most translucent channel in skin.
    R,
    /// Green.
    G,
    /// Blue: the least translucent.
    B,
}

/// The projector-pixel footprint range (mm on the skin) that default tables are sized
/// for: from a close, fine rig (0.1 mm) to a coarse one (1 mm).
pub const DEFAULT_PITCH_RANGE_MM: (f64, f64) = (0.1, 1.0);

/// The smallest and largest dipole total diffuse reflectance `Rd = alpha'/2 (1 +
/// e^{-4/3 A u}) e^{-u}` (Jensen et al. 2001) of the reference skins (Skin1, Skin2 and
/// Tariq et al.'s regions, [`crate::presets`]) in `channel` at index `eta`: the
/// boundary's reflection `A(eta)` lowers it, so an index-matched skin reflects more.
pub fn reference_rd_range(channel: Channel, eta: f64) -> (f64, f64) {
    let a = crate::fresnel::a_term(eta);
    let c = match channel {
        Channel::R => 0,
        Channel::G => 1,
        Channel::B => 2,
    };
    crate::presets::PRESETS
        .iter()
        .filter(|p| {
            p.name.starts_with("skin") || p.name.starts_with("female-") || p.name.starts_with("male-")
        })
        .map(|p| crate::medium::rd_total(p.sigma_s_prime[c] / (p.sigma_a[c] + p.sigma_s_prime[c]), a))
        .fold((f64::INFINITY, 0.0), |(lo, hi), rd| (lo.min(rd), hi.max(rd)))
}

/// Defaults: rows over `rd`, columns over `ld`, harmonics per stripe period.
pub const DEFAULT_RD_STEPS: usize = 200;
/// Default number of `ld` columns.
pub const DEFAULT_LD_STEPS: usize = 256;
/// Default harmonics of a dipole table, as a multiple of the stripe period. The dipole's
/// transfer falls at least as `e^{-z_r q}` ([`ScatterTable::truncation_bound`]), so two
/// periods' worth resolve skin at the default pitches: every capture's fit and every
/// dipole case of `docs/accuracy.md` came out the same as with four (measured
/// 2026-12-14), at half the build time and memory and 15-20 % less per-pixel time.
pub const DIPOLE_HARMONICS_PER_PERIOD: usize = 2;
/// Default harmonics of a Monte Carlo table, per stripe period: its transfer falls
/// slowly (the near-source cusp). With two periods its fit of its own profiles erred by
/// up to 13 % (male lips, blue) instead of 0.3 %.
pub const MONTE_CARLO_HARMONICS_PER_PERIOD: usize = 4;

/// The default harmonics per stripe period of a table of `model`.
pub fn default_harmonics_per_period(model: Model) -> usize {
    match model {
        Model::Dipole => DIPOLE_HARMONICS_PER_PERIOD,
        Model::MonteCarlo(_) => MONTE_CARLO_HARMONICS_PER_PERIOD,
    }
}

/// Everything a table is built from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TableSpec {
    /// The transport model the entries come from.
    pub model: Model,
    /// Relative index of refraction.
    pub eta: f64,
    /// The stripe sequence the profiles come from.
    pub stripes: StripePattern,
    /// Smallest total diffuse reflectance (first row).
    pub rd_min: f64,
    /// Largest total diffuse reflectance (last row).
    pub rd_max: f64,
    /// Number of rows (uniform in `rd`).
    pub rd_steps: usize,
    /// Smallest translucency, projector pixels (first column).
    pub ld_min_px: f64,
    /// Largest translucency, projector pixels (last column).
    pub ld_max_px: f64,
    /// Number of columns (uniform in `ln ld`).
    pub ld_steps: usize,
    /// Stripe harmonics stored per entry.
    pub harmonics: usize,
}

impl TableSpec {
    /// Default table for one channel: `rd` and `ld` ranges cover every Table 2 region
    /// and Jensen's Skin1/Skin2 for that channel (docs/reference-values.md) with margin.
    /// `rd` follows the index: the reference skins' total diffuse reflectance at `eta`
    /// ([`reference_rd_range`]: at 1.3 red 0.138..0.623, at 1.0 up to 0.728), from half
    /// the smallest to 1.3 times the largest, but never past halfway to 1 (the physical
    /// maximum, a medium that does not absorb). `ld`: 0.3 mm to 2 to 5 times the
    /// largest (red 0.66..4.82 mm, green 0.61..1.69, blue 0.61..1.09), for pitches in
    /// [`DEFAULT_PITCH_RANGE_MM`].
    pub fn for_channel(channel: Channel, stripes: StripePattern, eta: f64) -> Self {
        let ld_max_mm = match channel {
            Channel::R => 10.0,
            Channel::G => 4.0,
            Channel::B => 2.5,
        };
        let (lo, hi) = reference_rd_range(channel, eta);
        Self::with_ranges(stripes, eta, (0.5 * lo, (1.3 * hi).min(0.5 * (1.0 + hi))), (0.3, ld_max_mm))
    }

    /// Default table spanning every channel's range (for profiles of unknown channel).
    pub fn all_channels(stripes: StripePattern, eta: f64) -> Self {
        let [r, g, b] = [Channel::R, Channel::G, Channel::B].map(|c| Self::for_channel(c, stripes, eta));
        let rd_min = r.rd_min.min(g.rd_min).min(b.rd_min);
        let rd_max = r.rd_max.max(g.rd_max).max(b.rd_max);
        Self::with_ranges(stripes, eta, (rd_min, rd_max), (0.3, 10.0))
    }

    /// Default resolution over the given `rd` range and `ld` range in mm, converted to
    /// pixels over [`DEFAULT_PITCH_RANGE_MM`].
    pub fn with_ranges(stripes: StripePattern, eta: f64, rd: (f64, f64), ld_mm: (f64, f64)) -> Self {
        let (pitch_min, pitch_max) = DEFAULT_PITCH_RANGE_MM;
        Self {
            model: Model::Dipole,
            eta,
            stripes,
            rd_min: rd.0,
            rd_max: rd.1,
            rd_steps: DEFAULT_RD_STEPS,
            ld_min_px: ld_mm.0 / pitch_max,
            ld_max_px: ld_mm.1 / pitch_min,
            ld_steps: DEFAULT_LD_STEPS,
            harmonics: DIPOLE_HARMONICS_PER_PERIOD * stripes.period_px() as usize,
        }
    }

    /// The same table for transport model `model`, with the model's default harmonics
    /// ([`default_harmonics_per_period`]); for the Monte Carlo model the `rd` range is
    /// narrowed to what the model reaches.
    pub fn in_model(mut self, model: Model) -> Self {
        self.model = model;
        self.harmonics = default_harmonics_per_period(model) * self.stripes.period_px() as usize;
        let (lo, hi) = model.rd_range();
        self.rd_min = self.rd_min.max(lo * 1.0001);
        self.rd_max = self.rd_max.min(hi * 0.9999);
        self
    }

    fn validate(&self) -> Result<(), TableError> {
        if !fresnel::eta_is_valid(self.eta) {
            return Err(TableError::Eta(self.eta));
        }
        self.model.check_eta(self.eta).map_err(TableError::Model)?;
        let (lo, hi) = self.model.rd_range();
        if !(self.rd_min > lo && self.rd_min < self.rd_max && self.rd_max < hi) {
            return Err(TableError::RdRange(self.rd_min, self.rd_max));
        }
        if !(self.ld_min_px > 0.0 && self.ld_min_px < self.ld_max_px && self.ld_max_px.is_finite()) {
            return Err(TableError::LdRange(self.ld_min_px, self.ld_max_px));
        }
        let period = self.stripes.period_px() as usize;
        let harmonics_ok = self.harmonics >= 1 && self.harmonics <= MAX_HARMONICS_PER_PERIOD * period;
        // Per entry: the harmonics and their forms.
        let per_entry = harmonics_ok.then(|| self.harmonics + forms::stride(self.harmonics, period));
        let entries =
            self.rd_steps.checked_mul(self.ld_steps).zip(per_entry).and_then(|(e, h)| e.checked_mul(h));
        match entries {
            Some(n) if self.rd_steps >= 2 && self.ld_steps >= 3 && n <= MAX_VALUES => Ok(()),
            _ => Err(TableError::Size {
                rd_steps: self.rd_steps,
                ld_steps: self.ld_steps,
                harmonics: self.harmonics,
            }),
        }
    }
}

/// Below this, a harmonic's transfer changes no fit (readings are normalised to sum 1).
pub const TAU_NEGLIGIBLE: f64 = 1e-10;

/// Truncation bound (largest error from the dropped harmonics, relative to the mean
/// reading) above which a fit says the table lacks harmonics.
pub const TRUNCATION_LIMIT: f64 = 1e-3;

/// Most stored harmonics per stripe period (the defaults are 2 and 4; the forms' per-bin
/// buffers hold `2 x` this many aliases, `table/forms.rs`).
pub const MAX_HARMONICS_PER_PERIOD: usize = 30;

/// Largest table accepted, in stored values, entries and forms (2^30: 4 GiB of `f32`).
pub const MAX_VALUES: usize = 1 << 30;

/// Why a table could not be built.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TableError {
    /// `eta` outside the boundary model's range.
    Eta(f64),
    /// The transport model does not serve this table (another `eta`).
    Model(MediumError),
    /// `rd` range not inside (0, 1) or empty.
    RdRange(f64, f64),
    /// `ld` range not positive, finite and non-empty.
    LdRange(f64, f64),
    /// Too few rows/columns/harmonics (at least 2, 3, 1) or too many values.
    Size {
        /// Requested rows.
        rd_steps: usize,
        /// Requested columns.
        ld_steps: usize,
        /// Requested harmonics.
        harmonics: usize,
    },
}

impl fmt::Display for TableError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::Eta(eta) => {
                write!(f, "table eta = {eta} outside [{}, {}]", fresnel::ETA_MIN, fresnel::ETA_MAX)
            }
            Self::Model(e) => write!(f, "table: {e}"),
            Self::RdRange(a, b) => {
                write!(
                    f,
                    "table rd range [{a}, {b}] must satisfy 0 < min < max < 1 (and lie in the model's range)"
                )
            }
            Self::LdRange(a, b) => write!(f, "table ld range [{a}, {b}] px must satisfy 0 < min < max < inf"),
            Self::Size { rd_steps, ld_steps, harmonics } => write!(
                f,
                "table of {rd_steps} x {ld_steps} entries x {harmonics} harmonics: need >= 2 x 3 x 1, at most {MAX_HARMONICS_PER_PERIOD} harmonics per stripe period and <= {MAX_VALUES} values"
            ),
        }
    }
}

#[cfg(feature = "std")]
impl std::error::Error for TableError {}

/// `du / drd` at each row: `1 / Rd'(u)` for the dipole, central differences of the
/// rows' `u` for a tabulated model (whose inverse ignores a start anyway).
fn row_slopes(spec: &TableSpec, rows: &[(f64, f64)], a: f64) -> Vec<f64> {
    let h = (spec.rd_max - spec.rd_min) / (spec.rd_steps - 1) as f64;
    (0..rows.len())
        .map(|i| match spec.model {
            Model::Dipole => 1.0 / crate::medium::rd_total_slope_from_u(rows[i].0, a),
            Model::MonteCarlo(_) => {
                let (lo, hi) = (i.saturating_sub(1), (i + 1).min(rows.len() - 1));
                (rows[hi].0 - rows[lo].0) / (h * (hi - lo).max(1) as f64)
            }
        })
        .collect()
}

/// The lookup table: axes and row-major shape values `[rd][ld][n - 1]`.
#[derive(Debug, Clone)]
pub struct ScatterTable {
    spec: TableSpec,
    a: f64,
    /// Per row: `(u, alpha')` from inverting `Rd_total`.
    rows: Vec<(f64, f64)>,
    /// Per row: `du / drd` there (the dipole's exactly, another model's by differences).
    row_slopes: Vec<f64>,
    /// `(P/2) a_n / w` for `n = 1..=harmonics`: the stripe box's weight of each harmonic
    /// in the DFT of an area-normalised profile.
    box_weights: Vec<f64>,
    /// `(cos, sin)(2 pi m / P)` for `m = 0..P`: the DFT's twiddle factors.
    twiddle: Vec<(f64, f64)>,
    shape: Vec<f32>,
    /// Which harmonics land in which DFT bin (for [`Self::forms`]).
    aliases: Aliases,
    /// Per entry, the phase-free quadratic forms of the model's energy (`table/forms.rs`),
    /// `[rd][ld][Aliases::stride]`.
    forms: Vec<f32>,
    /// The two lowest harmonics `a < b <= P/2` with a non-zero box weight (indices
    /// `n - 1`), if the pattern has two.
    low_harmonics: Option<(usize, usize)>,
    /// Per entry `[rd][ld]`: `|c_b| tau_b / (|c_a| tau_a)` of those two (0 where
    /// `tau_a = 0`), the matcher's starting guess; falls with `ld`.
    low_ratio: Vec<f32>,
    /// Per entry `[rd][ld]`: how many leading harmonics are at least [`TAU_NEGLIGIBLE`]
    /// (`tau_n` falls with `n`; the rest change no fit).
    active: Vec<u16>,
    /// Per row: the continuous `ld` column below which [`Self::truncation_bound`] exceeds
    /// [`TRUNCATION_LIMIT`] (the bound falls with `ld`).
    truncated_below: Vec<f64>,
    /// `(ln ld_min_px, ln ld_max_px)`.
    ln_ld_range: (f64, f64),
    /// The real DFT as a matrix, `[k][2 (j - 1) + {0, 1}] = (cos, -sin)(2 pi j k / P)`
    /// for bins `j = 1..=P/2`: row `k` is what reading `k` adds to every bin.
    dft_rows: Vec<f64>,
}

impl ScatterTable {
    /// Builds the table on the calling thread.
    pub fn build(spec: TableSpec) -> Result<Self, TableError> {
        Self::build_by(spec, |data, row_len, fill_row| {
            for (i, row) in data.chunks_mut(row_len).enumerate() {
                fill_row(i, row);
            }
        })
    }

    /// Builds the table with a caller-chosen scheduler: `schedule(data, row_len, fill_row)`
    /// must call `fill_row(i, row)` once for every row `i` of `data.chunks_mut(row_len)`
    /// (e.g. in parallel with `rayon`'s `par_chunks_mut`). It is called twice: for the
    /// entries, then for their quadratic forms.
    pub fn build_by(
        spec: TableSpec,
        schedule: impl Fn(&mut [f32], usize, &(dyn Fn(usize, &mut [f32]) + Sync)),
    ) -> Result<Self, TableError> {
        spec.validate()?;
        let a = fresnel::a_term(spec.eta);
        let rows: Vec<(f64, f64)> = (0..spec.rd_steps)
            .map(|i| {
                let rd = spec.rd_min + (spec.rd_max - spec.rd_min) * i as f64 / (spec.rd_steps - 1) as f64;
                // rd is inside the model's range by validation, so the inverse exists.
                spec.model.invert_rd_total(rd, a, None).unwrap_or((0.0, 1.0))
            })
            .collect();
        let row_slopes = row_slopes(&spec, &rows, a);
        let (p, w) = (f64::from(spec.stripes.period_px()), f64::from(spec.stripes.width_px()));
        let box_weights: Vec<f64> =
            (1..=spec.harmonics).map(|n| 0.5 * p * box_harmonic(&spec.stripes, n) / w).collect();
        let twiddle: Vec<(f64, f64)> = (0..spec.stripes.period_px())
            .map(|m| {
                let t = 2.0 * PI * f64::from(m) / p;
                (libm::cos(t), libm::sin(t))
            })
            .collect();
        let period = spec.stripes.period_px() as usize;
        let aliases = Aliases::new(period, &box_weights);
        let mut low = (0..(period / 2).min(spec.harmonics)).filter(|&k| box_weights[k] != 0.0);
        let low_harmonics = low.next().zip(low.next());
        let bins = period / 2;
        let dft_rows = (0..period)
            .flat_map(|k| (1..=bins).map(move |j| (j * k) % period))
            .flat_map(|m: usize| {
                let (c, s): (f64, f64) = twiddle[m];
                [c, -s]
            })
            .collect();
        let mut table = Self {
            spec,
            a,
            rows,
            row_slopes,
            box_weights,
            twiddle,
            shape: Vec::new(),
            aliases,
            forms: Vec::new(),
            low_harmonics,
            low_ratio: Vec::new(),
            active: Vec::new(),
            truncated_below: Vec::new(),
            ln_ld_range: (libm::log(spec.ld_min_px), libm::log(spec.ld_max_px)),
            dft_rows,
        };
        let row_len = spec.ld_steps * spec.harmonics;
        let mut data = vec![0.0f32; spec.rd_steps * row_len];
        let fill_row = |i: usize, row: &mut [f32]| {
            let u = table.rows[i].0;
            for (j, entry) in row.chunks_mut(spec.harmonics).enumerate() {
                let ld_px = table.ld_px(j);
                table.fill_entry(u, ld_px, entry);
            }
        };
        schedule(&mut data, row_len, &fill_row);
        table.shape = data;
        let stride = table.aliases.stride();
        let mut forms = vec![0.0f32; spec.rd_steps * spec.ld_steps * stride];
        let fill_forms = |i: usize, row: &mut [f32]| {
            for (j, out) in row.chunks_mut(stride).enumerate() {
                let above = (i + 1 < spec.rd_steps).then(|| table.entry(i + 1, j));
                forms::forms_of(&table.aliases, table.entry(i, j), above, out);
            }
        };
        schedule(&mut forms, spec.ld_steps * stride, &fill_forms);
        table.forms = forms;
        if let Some((a, b)) = table.low_harmonics {
            let (ca, cb) = (table.box_weights[a].abs(), table.box_weights[b].abs());
            table.low_ratio = table
                .shape
                .chunks_exact(spec.harmonics)
                .map(|tau| {
                    let (ta, tb) = (ca * f64::from(tau[a]), cb * f64::from(tau[b]));
                    if ta > 0.0 { (tb / ta) as f32 } else { 0.0 }
                })
                .collect();
        }
        table.active = table
            .shape
            .chunks_exact(spec.harmonics)
            .map(|tau| tau.iter().position(|&t| f64::from(t) < TAU_NEGLIGIBLE).unwrap_or(tau.len()) as u16)
            .collect();
        table.truncated_below = (0..spec.rd_steps).map(|i| table.truncation_column(i)).collect();
        Ok(table)
    }

    /// The column where row `i`'s truncation bound falls to [`TRUNCATION_LIMIT`]
    /// (bisection; 0 when it never exceeds it, past the last column when it always does).
    fn truncation_column(&self, i: usize) -> f64 {
        let u = self.rows[i].0;
        let truncated = |x: f64| self.truncation_bound(u, libm::exp(self.ln_ld_px(x))) > TRUNCATION_LIMIT;
        let last = (self.spec.ld_steps - 1) as f64;
        if !truncated(0.0) {
            return 0.0;
        }
        if truncated(last) {
            return last + 1.0;
        }
        let (mut lo, mut hi) = (0.0, last);
        for _ in 0..40 {
            let mid = 0.5 * (lo + hi);
            if truncated(mid) { lo = mid } else { hi = mid }
        }
        hi
    }

    /// The medium (in projector-pixel units) of albedo coordinate `u` and translucency
    /// `ld_px`: `sigma_t' = 1 / (ld u)`, `sigma_a = u / (3 ld)` (docs/method.md section 2).
    fn medium_px(&self, u: f64, ld_px: f64) -> Option<Medium> {
        let sigma_t_prime = 1.0 / (ld_px * u);
        let sigma_a = u / (3.0 * ld_px);
        Medium::from_coefficients_in(
            self.spec.model,
            sigma_a,
            (sigma_t_prime - sigma_a).max(0.0),
            self.spec.eta,
        )
        .ok()
    }

    /// `tau_n = L^(omega_n) / L^(0)` for `n = 1..=entry.len()` ([`Medium::transfer_ratio`]),
    /// for a medium with `u = sqrt(3 (1 - alpha'))` and translucency `ld_px`.
    fn fill_entry(&self, u: f64, ld_px: f64, entry: &mut [f32]) {
        let d_omega = 2.0 * PI / f64::from(self.spec.stripes.period_px());
        let Some(m) = self.medium_px(u, ld_px) else {
            entry.fill(0.0);
            return;
        };
        m.transfer_ratios(d_omega, entry);
    }

    /// The specification the table was built from.
    pub fn spec(&self) -> &TableSpec {
        &self.spec
    }
    /// `A(eta)` of the table.
    pub fn a(&self) -> f64 {
        self.a
    }
    /// `rd` of row `i`.
    pub fn rd(&self, i: usize) -> f64 {
        let s = &self.spec;
        s.rd_min + (s.rd_max - s.rd_min) * i as f64 / (s.rd_steps - 1) as f64
    }
    /// `(u, alpha')` of row `i`.
    pub fn row_medium(&self, i: usize) -> (f64, f64) {
        self.rows[i]
    }
    /// `u` at continuous row `i0 + f` (`f` in `[0, 1]`): the two rows' `u` by cubic
    /// Hermite interpolation in `rd` with their slopes `du / drd`. For the default
    /// dipole tables within ~1e-9 of the exact inverse, so that one Newton step from it
    /// reaches rounding ([`crate::medium::u_from_rd_near`]).
    pub fn u_near(&self, i0: usize, f: f64) -> f64 {
        let i1 = (i0 + 1).min(self.rows.len() - 1);
        let h = self.rd(i1) - self.rd(i0);
        let (u0, u1) = (self.rows[i0].0, self.rows[i1].0);
        let (s0, s1) = (self.row_slopes[i0] * h, self.row_slopes[i1] * h);
        let (f2, f3) = (f * f, f * f * f);
        (2.0 * f3 - 3.0 * f2 + 1.0) * u0
            + (f3 - 2.0 * f2 + f) * s0
            + (3.0 * f2 - 2.0 * f3) * u1
            + (f3 - f2) * s1
    }
    /// Continuous row coordinate of `rd` (may lie outside `0..rd_steps - 1`).
    pub fn rd_coordinate(&self, rd: f64) -> f64 {
        let s = &self.spec;
        (rd - s.rd_min) / (s.rd_max - s.rd_min) * (s.rd_steps - 1) as f64
    }
    /// `ld` in projector pixels of column `j`.
    pub fn ld_px(&self, j: usize) -> f64 {
        libm::exp(self.ln_ld_px(j as f64))
    }
    /// `ln ld_px` at continuous column coordinate `x`.
    pub fn ln_ld_px(&self, x: f64) -> f64 {
        let (lo, hi) = self.ln_ld_range;
        lo + (hi - lo) * x / (self.spec.ld_steps - 1) as f64
    }
    /// Whether a profile at continuous row `y` (`i0 + f`) and column `x` is sharper than
    /// the stored harmonics resolve ([`Self::truncation_bound`] above
    /// [`TRUNCATION_LIMIT`]; the rows' thresholds interpolated).
    pub fn is_truncated(&self, i0: usize, f: f64, x: f64) -> bool {
        let below = |i: usize| self.truncated_below[i.min(self.spec.rd_steps - 1)];
        let threshold = below(i0) + f * (below(i0 + 1) - below(i0));
        x < threshold
    }
    /// Leading harmonics of entry (`i`, `j`) at least `1e-10` (the rest are negligible).
    pub(crate) fn active(&self, i: usize, j: usize) -> usize {
        usize::from(self.active[i * self.spec.ld_steps + j])
    }
    /// Step of the `ld` axis in `ln ld`.
    pub fn ln_ld_step(&self) -> f64 {
        self.ln_ld_px(1.0) - self.ln_ld_px(0.0)
    }
    /// The stored `tau_1..tau_harmonics` of entry (`i`, `j`).
    pub fn entry(&self, i: usize, j: usize) -> &[f32] {
        let h = self.spec.harmonics;
        let start = (i * self.spec.ld_steps + j) * h;
        &self.shape[start..start + h]
    }
    /// `(P/2) a_n / w` of harmonic `n = 1..=harmonics` (index `n - 1`).
    pub fn box_weights(&self) -> &[f64] {
        &self.box_weights
    }
    /// `(cos, sin)(2 pi m / P)`, `m = 0..P`.
    pub fn twiddle(&self) -> &[(f64, f64)] {
        &self.twiddle
    }
    /// `|c_b| tau_b / (|c_a| tau_a)` of entry (`i`, `j`) for the two lowest harmonics
    /// (see [`Self::low_harmonics`]); `None` without two such harmonics.
    pub(crate) fn low_ratio(&self, i: usize, j: usize) -> Option<f64> {
        self.low_ratio.get(i * self.spec.ld_steps + j).map(|&r| f64::from(r))
    }
    /// The two lowest harmonics with a non-zero box weight (indices `n - 1`), `<= P/2`.
    pub(crate) fn low_harmonics(&self) -> Option<(usize, usize)> {
        self.low_harmonics
    }
    /// The real DFT matrix, `P` rows of `P/2` `(cos, -sin)` pairs.
    pub(crate) fn dft_rows(&self) -> &[f64] {
        &self.dft_rows
    }
    /// The alias structure of the table's harmonics.
    pub(crate) fn aliases(&self) -> &Aliases {
        &self.aliases
    }
    /// The stored forms of entry (`i`, `j`): `C_k` then `X_k` (cross with row `i + 1`,
    /// zero on the last row), each `k` as an `f32` pair `hi, lo`.
    pub(crate) fn forms(&self, i: usize, j: usize) -> (&[f32], &[f32]) {
        let stride = self.aliases.stride();
        let start = (i * self.spec.ld_steps + j) * stride;
        self.forms[start..start + stride].split_at(stride / 2)
    }
    /// Memory held by the shape values and their forms, bytes.
    pub fn size_bytes(&self) -> usize {
        (self.shape.len() + self.forms.len() + self.low_ratio.len()) * core::mem::size_of::<f32>()
            + self.active.len() * core::mem::size_of::<u16>()
            + (self.dft_rows.len() + self.truncated_below.len()) * core::mem::size_of::<f64>()
    }

    /// Upper bound on the largest error, relative to the mean reading, of the
    /// normalised profile of a medium (`u`, `ld_px`) from the dropped harmonics:
    /// `sum_{n > N} |a_n| tau_n / w * P`, bounded by a geometric series in the ratio of
    /// successive `tau_n` (for the dipole both of its terms fall at least as
    /// `e^{-z_r q}`; for the Monte Carlo model the ratio of its own `tau_{N+2} / tau_{N+1}`).
    pub fn truncation_bound(&self, u: f64, ld_px: f64) -> f64 {
        let s = &self.spec;
        let n = s.harmonics as f64;
        let p = f64::from(s.stripes.period_px());
        let w = f64::from(s.stripes.width_px());
        let d_omega = 2.0 * PI / p;
        let (tau_next, ratio) = match s.model {
            Model::Dipole => {
                let sigma_tr = 1.0 / ld_px;
                let z_r = ld_px * u;
                let q = |k: f64| libm::sqrt(sigma_tr * sigma_tr + (d_omega * k) * (d_omega * k));
                let tau_next = 2.0 * libm::exp(-z_r * (q(n + 1.0) - sigma_tr))
                    / (1.0 + libm::exp(-(4.0 * self.a / 3.0) * z_r * sigma_tr));
                (tau_next, libm::exp(-z_r * (q(n + 2.0) - q(n + 1.0))))
            }
            Model::MonteCarlo(_) => match self.medium_px(u, ld_px) {
                Some(m) => {
                    let (t1, t2) =
                        (m.transfer_ratio(d_omega * (n + 1.0)), m.transfer_ratio(d_omega * (n + 2.0)));
                    (t1.abs(), if t1.abs() > 0.0 { (t2 / t1).abs().min(0.999) } else { 0.0 })
                }
                None => (1.0, 0.0),
            },
        };
        let first = 2.0 / (PI * (n + 1.0)) * tau_next;
        first / (1.0 - ratio).max(1e-300) * p / w
    }
}

#[cfg(test)]
mod tests;
