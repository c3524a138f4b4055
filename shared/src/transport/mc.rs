//! The tabulated Monte Carlo transport model: the tallies of [`super::walk`] on a grid of
//! albedos, and the profile functions evaluated from them.
//!
//! A walk's table resolves the escapes by the direction they leave in (bands of
//! `mu^2`, [`super::walk::WalkSpec::views`]); its profiles are the radiant exitance, the
//! sum over the bands. [`McTable::toward`] derives from it the table of what a camera
//! records from a direction (`pi` times the radiance toward it, in the exitance's units:
//! equal to it where the exit is Lambertian), whose profiles every user of a table
//! (media, lookup tables, the simulator) takes unchanged.
//!
//! Everything here is dimensionless: lengths in scattering lengths `1 / sigma_s'`, the
//! albedo as `u = sqrt(3 (1 - alpha'))`. [`crate::Medium`] scales to millimetres:
//! `Rd(r) = sigma_s'^2 R(u, r sigma_s')`, `L(x) = sigma_s' L(u, x sigma_s')`, and the
//! transfer `L^(omega) = T(u) tau(u, omega / sigma_s')`.
//!
//! Between albedo nodes `ln` of each bin's escaping fraction is interpolated by
//! Catmull-Rom splines in `u` (in the diffusion regime `ln R` is close to linear in `u`). Within a
//! node the radial density is log-log linear between bin centres. The transfer is the
//! Hankel transform of the bins, each an annulus of uniform density:
//! `int J0(k rho) dA / area = 2 [rho J1(k rho)]_{rho_0}^{rho_1} / (k (rho_1^2 - rho_0^2))`,
//! tabulated on a logarithmic `k` grid and interpolated by Catmull-Rom splines in `ln k`.

use super::walk::{Tally, WalkSpec};
use alloc::vec::Vec;
use core::f64::consts::PI;

/// Smallest non-zero frequency of the transfer grid, per scattering length.
const K_MIN: f64 = 1e-3;
/// Largest frequency of the transfer grid; beyond it the transfer falls as `1 / k` (single scattering).
const K_MAX: f64 = 1e3;
/// Transfer grid nodes per decade of `k`.
const K_PER_DECADE: usize = 40;

/// What a table's profiles measure.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Exit {
    /// The radiant exitance: light leaving per unit area in every direction (what MCML
    /// tallies, and the dipole's `Rd`).
    AllDirections,
    /// What a camera records from direction cosine `mu` to the normal, outside: `pi`
    /// times the radiance toward it per unit incident power, so equal to the exitance
    /// where the light leaves as a Lambertian surface's does.
    Toward(f64),
}

/// A Monte Carlo table for one `eta`: escaping fractions per albedo node, exit band and
/// radial bin.
#[derive(Debug, Clone)]
pub struct McTable {
    spec: WalkSpec,
    photons: u64,
    seed: u64,
    exit: Exit,
    /// `[node][view][bin]`, `bins + 1` per view (the last: beyond `rho_max` or past `max_path`).
    view_mass: Vec<f32>,
    /// `[node][view]`: standard error of each band's total.
    view_std_err: Vec<f32>,
    /// `[node][bin]`, `bins + 1` per node: the profile's fractions (the exitance: the
    /// bands' sum; or what [`Exit::Toward`] sees).
    mass: Vec<f32>,
    /// `[node]`: standard error of the total escaping fraction.
    total_std_err: Vec<f32>,
    edges: Vec<f64>,
    /// `[node][bin]`: `ln mass` (`-inf` for an empty bin).
    ln_mass: Vec<f64>,
    /// `[node][bin]`: escaping fraction inside the bin's inner edge.
    cumulative: Vec<f64>,
    /// `[node]`: total escaping fraction `Rd_total`, and its logarithm.
    totals: Vec<f64>,
    ln_totals: Vec<f64>,
    /// `[node][k]`: transfer over total, on `k = 0, K_MIN .. K_MAX`.
    tau: Vec<f64>,
    k_nodes: usize,
}

impl McTable {
    /// A table from a finished walk.
    pub fn from_tally(spec: WalkSpec, seed: u64, tally: &Tally) -> Self {
        let n = tally.photons.max(1) as f64;
        let row = spec.bins + 1;
        // [node][view][bin], from the walk's [view][bin][node].
        let view_mass: Vec<f32> = (0..spec.u_nodes * spec.node_len())
            .map(|i| {
                let (node, rest) = (i / spec.node_len(), i % spec.node_len());
                (tally.sum(&spec, node, rest / row, rest % row) / n) as f32
            })
            .collect();
        let std_err = |sum: f64, square: f64| {
            let mean = sum / n;
            libm::sqrt((square / n - mean * mean).max(0.0) / n) as f32
        };
        let band = |j: usize, v: usize| (0..row).map(|b| tally.sum(&spec, j, v, b)).sum::<f64>();
        let total_std_err = (0..spec.u_nodes)
            .map(|j| std_err((0..spec.views).map(|v| band(j, v)).sum(), tally.squares[j]))
            .collect();
        let view_std_err = (0..spec.u_nodes * spec.views)
            .map(|jv| std_err(band(jv / spec.views, jv % spec.views), tally.view_squares[jv]))
            .collect();
        Self::assemble(spec, tally.photons, seed, Exit::AllDirections, view_mass, view_std_err, total_std_err)
    }

    /// A table from its stored parts (see [`McTable::parse`]); derives the lookup data.
    /// `view_mass` is `[node][view][bin]`; for [`Exit::AllDirections`] the profile is
    /// the bands' sum, for [`Exit::Toward`] (one band) the band itself.
    pub(crate) fn assemble(
        spec: WalkSpec,
        photons: u64,
        seed: u64,
        exit: Exit,
        view_mass: Vec<f32>,
        view_std_err: Vec<f32>,
        total_std_err: Vec<f32>,
    ) -> Self {
        let row = spec.bins + 1;
        let mass: Vec<f32> = view_mass
            .chunks(spec.node_len())
            .flat_map(|node| {
                (0..row).map(move |b| node.chunks(row).map(|view| f64::from(view[b])).sum::<f64>() as f32)
            })
            .collect();
        let edges = spec.edges();
        let ln_mass = mass.iter().map(|&m| libm::log(f64::from(m))).collect();
        let mut cumulative = Vec::with_capacity(mass.len());
        let mut totals = Vec::with_capacity(spec.u_nodes);
        for node in mass.chunks(row) {
            let mut c = 0.0;
            for &m in node {
                cumulative.push(c);
                c += f64::from(m);
            }
            totals.push(c);
        }
        let k_nodes = 2 + K_PER_DECADE * libm::round(libm::log10(K_MAX / K_MIN)) as usize;
        let ks: Vec<f64> = (0..k_nodes).map(k_of).collect();
        // Annulus means of J0 (the overflow sits at rho_max).
        let mut j0_mean = Vec::with_capacity(k_nodes * row);
        for &k in &ks {
            for b in 0..row {
                j0_mean.push(if b < spec.bins {
                    annulus_j0(k, edges[b], edges[b + 1])
                } else {
                    libm::j0(k * spec.rho_max)
                });
            }
        }
        let mut tau = Vec::with_capacity(spec.u_nodes * k_nodes);
        for (j, node) in mass.chunks(row).enumerate() {
            let total = totals[j];
            for l in 0..k_nodes {
                let f: f64 =
                    node.iter().zip(&j0_mean[l * row..(l + 1) * row]).map(|(&m, &j)| f64::from(m) * j).sum();
                tau.push(if total > 0.0 { f / total } else { 1.0 });
            }
        }
        let ln_totals = totals.iter().map(|&t| libm::log(t)).collect();
        Self {
            spec,
            photons,
            seed,
            exit,
            view_mass,
            view_std_err,
            mass,
            total_std_err,
            edges,
            ln_mass,
            cumulative,
            totals,
            ln_totals,
            tau,
            k_nodes,
        }
    }

    /// The grid and walk parameters.
    pub fn spec(&self) -> &WalkSpec {
        &self.spec
    }
    /// Relative index of refraction the table was walked for.
    pub fn eta(&self) -> f64 {
        self.spec.eta
    }
    /// Photons walked.
    pub fn photons(&self) -> u64 {
        self.photons
    }
    /// Seed of the walk.
    pub fn seed(&self) -> u64 {
        self.seed
    }
    /// What the profiles measure.
    pub fn exit(&self) -> Exit {
        self.exit
    }
    /// The profile's escaping fractions, `[node][bin]` with the overflow last.
    pub fn mass(&self) -> &[f32] {
        &self.mass
    }
    /// Stored escaping fractions per exit band, `[node][view][bin]`.
    pub fn view_mass(&self) -> &[f32] {
        &self.view_mass
    }
    /// Stored standard errors of each band's total, `[node][view]`.
    pub fn view_std_errs(&self) -> &[f32] {
        &self.view_std_err
    }

    /// The table of what a camera records from direction cosine `mu_out` (outside, to
    /// the normal): per radial bin `pi L(mu) / E`, the escaping fraction per unit
    /// projected solid angle times `pi`, from the walk's exit bands (each `1 / views`
    /// of the projected solid angle, so a band holding `m` reads `views m`), linear in
    /// `mu^2` between band centres and continued linearly beyond the first and last to
    /// `mu^2 = 0` and `1` (clamped at zero). Near the normal the radiance changes fast
    /// with the angle, and differently near the source and far from it: the last band's
    /// mean (what this returned before, flat beyond its centre) read an independent path
    /// tracer's plane 1-4 % low in the stripe harmonics of green and blue, the linear
    /// continuation within 0.5 % (docs/accuracy.md). Averaged over every direction the
    /// result is the exitance up to the ends' slopes over `8 views`.
    /// `None` for a table without exit bands (`views = 1`, or already derived) or
    /// `mu_out` outside `(0, 1]`.
    pub fn toward(&self, mu_out: f64) -> Option<McTable> {
        let views = self.spec.views;
        if views < 2 || self.exit != Exit::AllDirections || !(mu_out > 0.0 && mu_out <= 1.0) {
            return None;
        }
        let x = (mu_out * mu_out * views as f64 - 0.5).clamp(-0.5, views as f64 - 0.5);
        let v = (x.max(0.0) as usize).min(views - 2);
        let f = x - v as f64;
        let row = self.spec.bins + 1;
        let scale = views as f64;
        let mix = |a: f32, b: f32| (scale * ((1.0 - f) * f64::from(a) + f * f64::from(b))).max(0.0) as f32;
        let mut view_mass = Vec::with_capacity(self.spec.u_nodes * row);
        let mut std_err = Vec::with_capacity(self.spec.u_nodes);
        for (node, errs) in self.view_mass.chunks(self.spec.node_len()).zip(self.view_std_err.chunks(views)) {
            let (a, b) = (&node[v * row..(v + 1) * row], &node[(v + 1) * row..(v + 2) * row]);
            view_mass.extend(a.iter().zip(b).map(|(&a, &b)| mix(a, b)));
            std_err.push(mix(errs[v], errs[v + 1]));
        }
        let spec = WalkSpec { views: 1, ..self.spec };
        Some(Self::assemble(
            spec,
            self.photons,
            self.seed,
            Exit::Toward(mu_out),
            view_mass,
            std_err.clone(),
            std_err,
        ))
    }
    /// Stored standard errors of the totals, `[node]`.
    pub fn total_std_errs(&self) -> &[f32] {
        &self.total_std_err
    }
    /// Largest `u` tabulated: `alpha' >= 1 - u_max^2 / 3`.
    pub fn u_max(&self) -> f64 {
        self.spec.u_max
    }

    /// Node index and weight of `u` (clamped to the grid).
    fn node(&self, u: f64) -> (usize, f64) {
        let x =
            (u / self.spec.u_max * (self.spec.u_nodes - 1) as f64).clamp(0.0, (self.spec.u_nodes - 1) as f64);
        let j = (x as usize).min(self.spec.u_nodes - 2);
        (j, x - j as f64)
    }

    /// Whether every node's total is positive and at most the previous one's, to `f32`
    /// rounding (a walk guarantees it: each escape's weight `exp(-kappa L)` falls with
    /// `kappa`), and near 1 at most for the exitance (Russian roulette conserves weight
    /// only on average; toward one direction a camera may see up to a few times it).
    pub(crate) fn totals_fall(&self) -> bool {
        let most = if self.exit == Exit::AllDirections { 1.1 } else { 4.0 };
        self.totals.iter().all(|&t| t > 0.0 && t <= most)
            && self.totals.windows(2).all(|w| w[1] <= w[0] * (1.0 + 1e-6))
    }

    /// Total escaping fraction `Rd_total(u)`: `ln T` linear in `u` between nodes.
    pub fn rd_total(&self, u: f64) -> f64 {
        let (j, t) = self.node(u);
        self.total_at(j, t)
    }

    fn total_at(&self, j: usize, t: f64) -> f64 {
        libm::exp(self.along_u(j, t, |i| self.ln_totals[i]))
    }

    /// Catmull-Rom in `u` through nodes `j - 1 .. j + 2` of `value(node)`; past an end
    /// the missing node is extrapolated quadratically (so the end intervals stay exact
    /// for quadratics; `ln Rd_total` bends fast near `u_max`, where `kappa` runs off).
    fn along_u(&self, j: usize, t: f64, value: impl Fn(usize) -> f64) -> f64 {
        let last = self.spec.u_nodes - 1;
        let before = if j == 0 { 3.0 * value(0) - 3.0 * value(1) + value(2) } else { value(j - 1) };
        let after = if j + 2 > last {
            3.0 * value(last) - 3.0 * value(last - 1) + value(last - 2)
        } else {
            value(j + 2)
        };
        catmull_rom(before, value(j), value(j + 1), after, t)
    }

    /// Standard error of [`McTable::rd_total`] at `u` (interpolated like the totals).
    pub fn rd_total_std_err(&self, u: f64) -> f64 {
        let (j, t) = self.node(u);
        let (a, b) = (f64::from(self.total_std_err[j]), f64::from(self.total_std_err[j + 1]));
        a + t * (b - a)
    }

    /// The `u` with `rd_total(u) = rd`: the exact inverse of the interpolant (totals fall
    /// strictly with `u`: every photon's weight `exp(-kappa L)` does). `None` outside
    /// `(rd_total(u_max), rd_total(0)]`.
    pub fn invert_rd_total(&self, rd: f64) -> Option<f64> {
        let t = &self.totals;
        let last = t.len() - 1;
        if !(rd > t[last] && rd <= t[0]) {
            return None;
        }
        // Largest j with t[j] >= rd.
        let j = t.partition_point(|&v| v >= rd).saturating_sub(1).min(last - 1);
        // The root of ln total - ln rd on the spline between nodes j and j + 1 (monotone
        // there: the totals fall steadily) by the Illinois variant of regula falsi:
        // superlinear, bracketed, a handful of evaluations to 1e-13 of the interval.
        let target = libm::log(rd);
        let g = |t: f64| self.along_u(j, t, |i| self.ln_totals[i]) - target;
        let (mut a, mut b) = (0.0f64, 1.0f64);
        let (mut ga, mut gb) = (g(a), g(b));
        let mut f = 0.0;
        for _ in 0..40 {
            f = if ga != gb { (a * gb - b * ga) / (gb - ga) } else { 0.5 * (a + b) };
            let gf = g(f);
            if gf == 0.0 || (b - a).abs() < 1e-13 {
                break;
            }
            if (gf > 0.0) == (ga > 0.0) {
                (a, ga) = (f, gf);
                gb *= 0.5; // Illinois: halve the stale end's value
            } else {
                (b, gb) = (f, gf);
                ga *= 0.5;
            }
            if (b - a).abs() < 1e-13 {
                break;
            }
        }
        let f = f.clamp(0.0, 1.0);
        Some(self.spec.u(j) + f * (self.spec.u(j + 1) - self.spec.u(j)))
    }

    /// Escaping fraction of bin `b` at node weight (`j`, `t`).
    /// `ln mass` by Catmull-Rom in `u` where the four nodes hold photons, else linear
    /// in the mass.
    fn bin_mass(&self, j: usize, t: f64, b: usize) -> f64 {
        let row = self.spec.bins + 1;
        let last = self.spec.u_nodes - 1;
        let ln = |i: usize| self.ln_mass[i * row + b];
        let span = j.saturating_sub(1).min(last - 3)..=(j + 2).min(last).max(3);
        if span.clone().all(|i| ln(i).is_finite()) {
            libm::exp(self.along_u(j, t, ln))
        } else {
            let (a, c) = (f64::from(self.mass[j * row + b]), f64::from(self.mass[(j + 1) * row + b]));
            a + t * (c - a)
        }
    }

    fn bin_area(&self, b: usize) -> f64 {
        PI * (self.edges[b + 1] * self.edges[b + 1] - self.edges[b] * self.edges[b])
    }

    /// Centre of bin `b >= 1` (geometric mean of its edges).
    fn centre(&self, b: usize) -> f64 {
        libm::sqrt(self.edges[b] * self.edges[b + 1])
    }

    /// `[R, dR/drho, d^2R/drho^2]`: escaping fraction per unit area at radius `rho`
    /// (scattering lengths), log-log linear between bin centres.
    pub fn density_jet(&self, u: f64, rho: f64) -> [f64; 3] {
        if rho.is_nan() || u.is_nan() {
            return [f64::NAN; 3];
        }
        let rho = rho.abs();
        let bins = self.spec.bins;
        if rho >= self.spec.rho_max {
            return [0.0; 3];
        }
        let (j, t) = self.node(u);
        let density = |b: usize| self.bin_mass(j, t, b) / self.bin_area(b);
        // Segment [centre(b), centre(b + 1)] holding rho; flat outside the centres.
        let b = self.spec.bin(rho).max(1);
        let b = if rho < self.centre(b) { b - 1 } else { b };
        if b == 0 || b + 1 >= bins {
            let d = density(b.clamp(1, bins - 1));
            return [d, 0.0, 0.0];
        }
        let (c0, c1) = (self.centre(b), self.centre(b + 1));
        let (d0, d1) = (density(b), density(b + 1));
        if d0 > 0.0 && d1 > 0.0 {
            let s = libm::log(d1 / d0) / libm::log(c1 / c0);
            let r = d0 * libm::pow(rho / c0, s);
            [r, s * r / rho, s * (s - 1.0) * r / (rho * rho)]
        } else {
            let slope = (d1 - d0) / (c1 - c0);
            [d0 + slope * (rho - c0), slope, 0.0]
        }
    }

    /// Escaping fraction inside radius `a` (scattering lengths); `a = inf` gives the total.
    pub fn disc(&self, u: f64, a: f64) -> f64 {
        if a.is_nan() || u.is_nan() {
            return f64::NAN;
        }
        let (j, t) = self.node(u);
        let total = self.total_at(j, t);
        if a == f64::INFINITY {
            return total;
        }
        let a = a.abs();
        let b = self.spec.bin(a).min(self.spec.bins);
        let (r0, r1) = (self.edges[b.min(self.spec.bins - 1)], self.edges[b.min(self.spec.bins - 1) + 1]);
        let part =
            if b == self.spec.bins { 0.0 } else { ((a * a - r0 * r0) / (r1 * r1 - r0 * r0)).clamp(0.0, 1.0) };
        // Fractions of the total, linear in u: never more than the total.
        let row = self.spec.bins + 1;
        let fraction = |i: usize| {
            let below = self.cumulative[i * row + b];
            let inside = if part > 0.0 { part * f64::from(self.mass[i * row + b]) } else { 0.0 };
            (below + inside) / self.totals[i]
        };
        total * (fraction(j) + t * (fraction(j + 1) - fraction(j))).min(1.0)
    }

    /// Line response at distance `xi` (scattering lengths): each bin an annulus of
    /// uniform density, crossed by a chord `2 (sqrt(rho_1^2 - xi^2) - sqrt(rho_0^2 - xi^2))`.
    pub fn line(&self, u: f64, xi: f64) -> f64 {
        if xi.is_nan() || u.is_nan() {
            return f64::NAN;
        }
        let (j, t) = self.node(u);
        let x2 = xi * xi;
        let chord = |r: f64| libm::sqrt((r * r - x2).max(0.0));
        (0..self.spec.bins)
            .filter(|&b| self.edges[b + 1] > xi.abs())
            .map(|b| {
                let d = self.bin_mass(j, t, b) / self.bin_area(b);
                2.0 * d * (chord(self.edges[b + 1]) - chord(self.edges[b]))
            })
            .sum()
    }

    /// Normalised transfer `tau(u, k)` = Hankel transform over total at frequency `k`
    /// (radians per scattering length): 1 at `k = 0`. Interpolated in `u` at the (up to
    /// four) `k` nodes around `k`, then in `k` (both steps linear in the stored values:
    /// the order changes only rounding), as [`McTable::tau_row`] does for a whole row.
    pub fn tau(&self, u: f64, k: f64) -> f64 {
        if k.is_nan() || u.is_nan() {
            return f64::NAN;
        }
        let (j, t) = self.node(u);
        let at = self.k_position(k.abs());
        self.along_k(at, |l| self.tau_at_u(j, t, l))
    }

    /// `tau` at albedo `u` on every `k` node, for [`McTable::tau_in_row`]: many
    /// frequencies at one albedo (a lookup-table entry's harmonics) interpolate in `u`
    /// once per node instead of four times per frequency, to the same bits as
    /// [`McTable::tau`].
    pub fn tau_row(&self, u: f64) -> Vec<f64> {
        let (j, t) = self.node(u);
        (0..self.k_nodes).map(|l| self.tau_at_u(j, t, l)).collect()
    }

    /// `tau(u, k)` from `row = tau_row(u)`; NaN for a NaN `k` or row.
    pub fn tau_in_row(&self, row: &[f64], k: f64) -> f64 {
        if k.is_nan() || row.len() != self.k_nodes {
            return f64::NAN;
        }
        self.along_k(self.k_position(k.abs()), |l| row[l])
    }

    /// `tau(u, n k_1)` for `n = 1..=out.len()`: a lookup-table entry's harmonics. The
    /// row at `u` is interpolated once ([`McTable::tau_row`]) and the place of `n k_1`
    /// on the logarithmic `k` grid is `k_1`'s plus `log10 n` (a logarithm per entry,
    /// not per harmonic: those were a third of a table's build); equal to
    /// [`McTable::tau`] to rounding.
    pub fn tau_harmonics(&self, u: f64, k_1: f64, out: &mut [f32]) {
        if u.is_nan() || k_1.is_nan() {
            out.iter_mut().for_each(|v| *v = f32::NAN);
            return;
        }
        let row = self.tau_row(u);
        let k_1 = k_1.abs();
        let x_1 = if k_1 > 0.0 { libm::log10(k_1 / K_MIN) * K_PER_DECADE as f64 + 1.0 } else { 0.0 };
        for (i, v) in out.iter_mut().enumerate() {
            let n = i + 1;
            let k = k_1 * n as f64;
            let at = if k <= K_MIN || k >= K_MAX {
                self.k_position(k)
            } else {
                let log_n = LOG10_N.get(n).copied().unwrap_or_else(|| libm::log10(n as f64));
                let x = x_1 + K_PER_DECADE as f64 * log_n;
                let l = (x as usize).clamp(1, self.k_nodes - 2);
                KAt::Grid(l, x - l as f64)
            };
            *v = self.along_k(at, |l| row[l]) as f32;
        }
    }

    /// The transfer of `k` node `l`, interpolated in `u` (node `j`, weight `t`).
    fn tau_at_u(&self, j: usize, t: f64, l: usize) -> f64 {
        self.along_u(j, t, |i| self.tau[i * self.k_nodes + l])
    }

    /// Where `k` falls on the transfer grid.
    fn k_position(&self, k: f64) -> KAt {
        if k <= K_MIN {
            return KAt::Low((k / K_MIN) * (k / K_MIN));
        }
        if k >= K_MAX {
            return KAt::High(K_MAX / k);
        }
        let x = libm::log10(k / K_MIN) * K_PER_DECADE as f64 + 1.0;
        let l = (x as usize).clamp(1, self.k_nodes - 2);
        KAt::Grid(l, x - l as f64)
    }

    /// The transfer at `at` from the values of the `k` nodes, `value(l)`.
    fn along_k(&self, at: KAt, value: impl Fn(usize) -> f64) -> f64 {
        match at {
            // tau = 1 - c k^2 near 0.
            KAt::Low(k2) => 1.0 + (value(1) - 1.0) * k2,
            KAt::High(ratio) => value(self.k_nodes - 1) * ratio,
            KAt::Grid(l, f) => {
                // Catmull-Rom in ln k over nodes l-1 .. l+2 (clamped to the log-spaced part).
                let p = |i: usize| value(i.clamp(1, self.k_nodes - 1));
                catmull_rom(p(l - 1), p(l), p(l + 1), p(l + 2), f)
            }
        }
    }
}

/// `log10 n` for `n < 512` (index 0 unused), for [`McTable::tau_harmonics`].
static LOG10_N: [f64; 512] = {
    // ln n by the series of atanh, exact to rounding for these n: const fns cannot call libm.
    let mut t = [0.0f64; 512];
    let mut n = 2;
    while n < 512 {
        // log10 n = log10 (n - 1) + 2 atanh(1 / (2n - 1)) / ln 10.
        let y = 1.0 / (2 * n - 1) as f64;
        let (mut term, mut sum, mut k) = (y, 0.0, 1);
        while k < 60 {
            sum += term / k as f64;
            term *= y * y;
            k += 2;
        }
        t[n] = t[n - 1] + 2.0 * sum / core::f64::consts::LN_10;
        n += 1;
    }
    t
};

/// A frequency's place on the transfer grid: below its first node (`(k / K_MIN)^2`),
/// between nodes (`l`, weight), or beyond its last (`K_MAX / k`).
#[derive(Clone, Copy)]
enum KAt {
    Low(f64),
    Grid(usize, f64),
    High(f64),
}

/// `k` of transfer node `l`: 0, then `K_MIN .. K_MAX` geometrically.
fn k_of(l: usize) -> f64 {
    if l == 0 { 0.0 } else { K_MIN * libm::pow(10.0, (l - 1) as f64 / K_PER_DECADE as f64) }
}

/// Mean of `J0(k rho)` over the annulus `r0 < rho < r1` by area.
fn annulus_j0(k: f64, r0: f64, r1: f64) -> f64 {
    if k * r1 < 1e-4 {
        return 1.0 - k * k * (r0 * r0 + r1 * r1) / 8.0;
    }
    2.0 * (r1 * libm::j1(k * r1) - r0 * libm::j1(k * r0)) / (k * (r1 * r1 - r0 * r0))
}

/// Catmull-Rom spline through `p1` (f = 0) and `p2` (f = 1).
fn catmull_rom(p0: f64, p1: f64, p2: f64, p3: f64, f: f64) -> f64 {
    let f2 = f * f;
    0.5 * (2.0 * p1
        + (p2 - p0) * f
        + (2.0 * p0 - 5.0 * p1 + 4.0 * p2 - p3) * f2
        + (3.0 * p1 - p0 - 3.0 * p2 + p3) * f2 * f)
}

#[cfg(test)]
mod spline_tests {
    use super::{LOG10_N, catmull_rom};

    #[test]
    fn the_logarithm_table_is_the_library_s() {
        for (n, v) in LOG10_N.iter().enumerate().skip(1) {
            assert!((v - libm::log10(n as f64)).abs() < 1e-13, "log10 {n}: {v}");
        }
    }

    #[test]
    fn catmull_rom_interpolates_and_is_exact_for_quadratics() {
        let f = |x: f64| 3.0 - 2.0 * x + 0.5 * x * x;
        for t in [0.0, 0.25, 0.5, 0.9, 1.0] {
            let got = catmull_rom(f(-1.0), f(0.0), f(1.0), f(2.0), t);
            assert!((got - f(t)).abs() < 1e-12, "{t}: {got} vs {}", f(t));
        }
    }
}
