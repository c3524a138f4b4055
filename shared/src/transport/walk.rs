//! The white Monte Carlo random walk behind [`super::McTable`] (the design
//! follows MCML, Wang, Jacques and Zheng 1995, without absorption).
//!
//! A photon enters a semi-infinite slab at the origin, heading straight down (the
//! light that entered: the dipole's `Rd` convention). Lengths are in units of the
//! scattering length `1 / sigma_s'` and the medium does not absorb ("white"): free
//! paths are `Exp(1)`, scattering is isotropic (the similarity relation turns
//! `(sigma_s, g)` into `(sigma_s', 0)`). At the boundary the photon's weight splits:
//! `1 - R` escapes, `R` is reflected, with `R` the exact unpolarised Fresnel
//! reflectance from inside (total internal reflection beyond the critical angle).
//! Each escape is tallied by its exit radius, the cosine of its direction outside (in
//! `views` bands of equal projected solid angle, uniform in `mu^2`: what a camera at
//! that angle records, docs/mc-table-format.md) and its path length `L`; absorption
//! `sigma_a` follows afterwards as the weight `exp(-kappa L)`, `kappa = sigma_a / sigma_s'`,
//! for a whole grid of `kappa` at once (the white Monte Carlo scaling).
//!
//! A photon still inside after `max_path` is tallied as escaping far away (beyond the
//! last radial bin) with the path it has so far: exact at `kappa = 0`, where all light
//! eventually leaves, and an overestimate of at most `exp(-kappa max_path)` of its
//! weight otherwise.

use crate::rng::XorShift;
use alloc::vec;
use alloc::vec::Vec;

/// Below this weight a photon plays Russian roulette (survives 1 in 10, weight x 10).
const ROULETTE_WEIGHT: f64 = 1e-4;

/// Exit-direction bands of the shipped table: 8, each `mu^2` in `[v/8, (v+1)/8)` (the
/// band nearest the normal spans 0 to 21 degrees outside).
pub const STANDARD_VIEWS: usize = 8;

/// Most exit-direction bands a table may hold.
pub const MAX_VIEWS: usize = 64;

/// The grid a walk tallies into: albedo nodes in `u = sqrt(3 (1 - alpha'))` and
/// logarithmic radial bins, in scattering lengths.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WalkSpec {
    /// Relative index of refraction of the slab.
    pub eta: f64,
    /// Path length (scattering lengths) after which a photon is tallied as escaped far away.
    pub max_path: f64,
    /// Number of albedo nodes `u_j = j u_max / (nodes - 1)`.
    pub u_nodes: usize,
    /// Largest `u` tabulated (smallest albedo `alpha' = 1 - u_max^2 / 3`).
    pub u_max: f64,
    /// Inner edge of the first logarithmic bin (bin 0 is the disc inside it).
    pub rho_min: f64,
    /// Outer edge of the last bin; farther escapes go to the overflow.
    pub rho_max: f64,
    /// Number of radial bins, the inner disc included.
    pub bins: usize,
    /// Bands of the escaping direction's cosine outside, `mu`, uniform in `mu^2` (each
    /// the same projected solid angle, `pi / views` sr: a Lambertian exit fills them
    /// equally); 1 tallies the exitance alone.
    pub views: usize,
}

impl WalkSpec {
    /// The grid of the shipped table: `u` in steps of 0.01 up to 1.65 (`alpha'` >= 0.0925),
    /// 240 bins from 1e-3 to 1e3 scattering lengths, paths up to 2000 (a truncated
    /// photon overstates its share by at most `exp(-2000 kappa)`: 2e-9 at `alpha'` = 0.99),
    /// [`STANDARD_VIEWS`] bands of the exit direction.
    pub fn standard(eta: f64) -> Self {
        Self {
            eta,
            max_path: 2e3,
            u_nodes: 166,
            u_max: 1.65,
            rho_min: 1e-3,
            rho_max: 1e3,
            bins: 240,
            views: STANDARD_VIEWS,
        }
    }

    /// Values per albedo node: `views` rows of `bins + 1` (the overflow last).
    pub fn node_len(&self) -> usize {
        self.views * (self.bins + 1)
    }

    /// Band of an escape whose direction outside has cosine `mu_out` (`mu^2` uniform).
    pub fn view(&self, mu_out: f64) -> usize {
        ((mu_out * mu_out * self.views as f64) as usize).min(self.views - 1)
    }

    /// `u` of node `j`.
    pub fn u(&self, j: usize) -> f64 {
        self.u_max * j as f64 / (self.u_nodes - 1) as f64
    }

    /// `kappa = sigma_a / sigma_s' = u^2 / (3 - u^2)` of node `j`.
    pub fn kappa(&self, j: usize) -> f64 {
        let u = self.u(j);
        u * u / (3.0 - u * u)
    }

    /// The `bins + 1` radial edges: 0, then `rho_min` .. `rho_max` geometrically.
    pub fn edges(&self) -> Vec<f64> {
        let ratio = libm::log(self.rho_max / self.rho_min) / (self.bins - 1) as f64;
        let mut e = vec![0.0];
        e.extend((0..self.bins).map(|i| self.rho_min * libm::exp(ratio * i as f64)));
        if let Some(last) = e.last_mut() {
            *last = self.rho_max;
        }
        e
    }

    /// Bin of exit radius `rho` (`bins` = overflow).
    pub fn bin(&self, rho: f64) -> usize {
        if rho < self.rho_min {
            return 0;
        }
        if rho >= self.rho_max || rho.is_nan() {
            return self.bins;
        }
        let t = libm::log(rho / self.rho_min) / libm::log(self.rho_max / self.rho_min);
        (1 + (t * (self.bins - 1) as f64) as usize).min(self.bins - 1)
    }

    /// Whether the grid is usable: finite, ordered, non-empty, `u_max < sqrt 3`.
    pub fn is_valid(&self) -> bool {
        crate::fresnel::eta_is_valid(self.eta)
            && self.max_path.is_finite()
            && self.max_path > 0.0
            && self.u_nodes >= 4
            && self.u_max > 0.0
            && self.u_max < crate::medium::U_MAX
            && self.rho_min > 0.0
            && self.rho_min < self.rho_max
            && self.rho_max.is_finite()
            && self.bins >= 2
            && (1..=MAX_VIEWS).contains(&self.views)
            && self.u_nodes.saturating_mul(self.node_len()) <= 1 << 24
    }
}

/// What a walk has tallied: per albedo node and exit band, the escaping weight per
/// radial bin (plus overflow), and per-photon second moments of the totals for their
/// standard errors.
#[derive(Debug, Clone, PartialEq)]
pub struct Tally {
    /// `[view][bin][u_node]`, `bins + 1` bins per view (the last is the overflow),
    /// summed weights: an escape adds to every node of one bin, so they lie together
    /// ([`Tally::sum`] reads one).
    pub sums: Vec<f64>,
    /// `[u_node][view]`: sum over photons of (the photon's escaping weight in the band)^2.
    pub view_squares: Vec<f64>,
    /// `[u_node]`: sum over photons of (the photon's total escaping weight)^2.
    pub squares: Vec<f64>,
    /// Photons launched.
    pub photons: u64,
    /// Free flights taken.
    pub steps: u64,
    /// Photons stopped at `max_path`.
    pub truncated: u64,
}

impl Tally {
    /// An empty tally for `spec`.
    pub fn new(spec: &WalkSpec) -> Self {
        Self {
            sums: vec![0.0; spec.u_nodes * spec.node_len()],
            view_squares: vec![0.0; spec.u_nodes * spec.views],
            squares: vec![0.0; spec.u_nodes],
            photons: 0,
            steps: 0,
            truncated: 0,
        }
    }

    /// The summed weight of node `node`, band `view`, bin `bin` (`bins`: the overflow).
    pub fn sum(&self, spec: &WalkSpec, node: usize, view: usize, bin: usize) -> f64 {
        self.sums[(view * (spec.bins + 1) + bin) * spec.u_nodes + node]
    }

    /// Adds `other` (same spec) into `self`.
    pub fn merge(&mut self, other: &Tally) {
        for (a, b) in self.sums.iter_mut().zip(&other.sums) {
            *a += b;
        }
        for (a, b) in self.squares.iter_mut().zip(&other.squares) {
            *a += b;
        }
        for (a, b) in self.view_squares.iter_mut().zip(&other.view_squares) {
            *a += b;
        }
        self.photons += other.photons;
        self.steps += other.steps;
        self.truncated += other.truncated;
    }
}

/// The generator of batch `batch` of a run seeded `seed`: batches are independent
/// streams, so a run's result does not depend on how batches are scheduled.
pub fn batch_rng(seed: u64, batch: u64) -> XorShift {
    XorShift::new(seed ^ batch.wrapping_mul(0xd134_2543_de82_ef95).rotate_left(17))
}

/// Exact unpolarised Fresnel reflectance for light inside a medium of relative index
/// `eta` meeting the boundary at `cos_i` (Born and Wolf; 1 beyond the critical angle).
pub fn fresnel_internal(cos_i: f64, eta: f64) -> f64 {
    let sin_t2 = eta * eta * (1.0 - cos_i * cos_i);
    if sin_t2 >= 1.0 {
        return 1.0;
    }
    let cos_t = libm::sqrt(1.0 - sin_t2);
    let rs = (eta * cos_i - cos_t) / (eta * cos_i + cos_t);
    let rp = (eta * cos_t - cos_i) / (eta * cos_t + cos_i);
    0.5 * (rs * rs + rp * rp)
}

/// A uniform direction on the sphere (Marsaglia 1972: a point in the unit disc by
/// rejection, then `(2 x sqrt(1 - s), 2 y sqrt(1 - s), 1 - 2 s)`, `s = x^2 + y^2`).
pub fn isotropic(rng: &mut XorShift) -> [f64; 3] {
    loop {
        let (x, y) = (2.0 * rng.uniform() - 1.0, 2.0 * rng.uniform() - 1.0);
        let s = x * x + y * y;
        if s < 1.0 {
            let k = 2.0 * libm::sqrt(1.0 - s);
            return [x * k, y * k, 1.0 - 2.0 * s];
        }
    }
}

/// Walks `photons` photons with `rng`, adding to `tally`.
pub fn walk(spec: &WalkSpec, rng: &mut XorShift, photons: u64, tally: &mut Tally) {
    let (nodes, views) = (spec.u_nodes, spec.views);
    let row = spec.bins + 1;
    let kappa: Vec<f64> = (0..nodes).map(|j| spec.kappa(j)).collect();
    // This photon's escaping weight per band and node, `[view][node]`.
    let mut photon_total = vec![0.0; nodes * views];
    for _ in 0..photons {
        photon_total.iter_mut().for_each(|t| *t = 0.0);
        let mut add = |w: f64, view: usize, bin: usize, path: f64, sums: &mut [f64]| {
            let at = (view * row + bin) * nodes;
            let cells =
                sums[at..at + nodes].iter_mut().zip(&mut photon_total[view * nodes..(view + 1) * nodes]);
            for ((sum, total), k) in cells.zip(&kappa) {
                let e = w * libm::exp(-k * path);
                *sum += e;
                *total += e;
            }
        };
        // Position (x, y, depth z >= 0), direction (dz > 0 goes deeper), weight, path.
        let (mut x, mut y, mut z) = (0.0f64, 0.0f64, 0.0f64);
        let (mut dx, mut dy, mut dz) = (0.0f64, 0.0f64, 1.0f64);
        let (mut w, mut path) = (1.0f64, 0.0f64);
        loop {
            let s = -libm::log(1.0 - rng.uniform()); // Exp(1), never ln 0
            tally.steps += 1;
            if dz < 0.0 && z + s * dz <= 0.0 {
                // Reaches the boundary: split the weight, reflect the rest. Free paths
                // are memoryless, so the reflected photon draws a fresh one.
                let t = -z / dz;
                x += t * dx;
                y += t * dy;
                z = 0.0;
                path += t;
                let r = fresnel_internal(-dz, spec.eta);
                if r < 1.0 {
                    // Snell: the cosine outside, sqrt(1 - eta^2 sin^2) (not past the
                    // critical angle, where r = 1).
                    let mu_out = libm::sqrt((1.0 - spec.eta * spec.eta * (1.0 - dz * dz)).max(0.0));
                    add(w * (1.0 - r), spec.view(mu_out), spec.bin(libm::hypot(x, y)), path, &mut tally.sums);
                }
                w *= r;
                dz = -dz;
            } else {
                x += s * dx;
                y += s * dy;
                z += s * dz;
                path += s;
                [dx, dy, dz] = isotropic(rng);
            }
            if w < ROULETTE_WEIGHT {
                if rng.uniform() < 0.1 {
                    w *= 10.0;
                } else {
                    break;
                }
            }
            if path > spec.max_path {
                // Far away and late: counted as leaving evenly in every band.
                tally.truncated += 1;
                for view in 0..views {
                    add(w / views as f64, view, spec.bins, path, &mut tally.sums);
                }
                break;
            }
        }
        for (j, sq) in tally.squares.iter_mut().enumerate() {
            let t: f64 = (0..views).map(|v| photon_total[v * nodes + j]).sum();
            *sq += t * t;
        }
        for (j, sq) in tally.view_squares.chunks_mut(views).enumerate() {
            for (v, sq) in sq.iter_mut().enumerate() {
                let t = photon_total[v * nodes + j];
                *sq += t * t;
            }
        }
        tally.photons += 1;
    }
}
