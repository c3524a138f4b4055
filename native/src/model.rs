//! Choosing the transport model (`--model dipole|mc`, scene key `skin.model`) and making
//! Monte Carlo tables: the shipped one for eta 1.3, others walked on first use and cached.

use crate::files::write_atomic;
use crate::progress::Progress;
use anyhow::{Context, Result};
use dipolar_core::transport::SHIPPED_MC_ETA;
use dipolar_core::transport::walk::{Tally, WalkSpec, batch_rng, walk};
use dipolar_core::{McTable, Model};
use rayon::prelude::*;

pub mod toward;
use std::path::PathBuf;

/// Which transport model, as named on the command line and in files.
#[derive(
    clap::ValueEnum, serde::Serialize, serde::Deserialize, Debug, Clone, Copy, PartialEq, Eq, Default,
)]
#[serde(rename_all = "lowercase")]
pub enum ModelKind {
    /// The dipole diffusion approximation (closed form, any eta).
    #[default]
    Dipole,
    /// The tabulated Monte Carlo random walk (shipped for eta 1.3; other eta walked once and cached).
    Mc,
}

impl ModelKind {
    /// `"dipole"` or `"mc"`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Dipole => "dipole",
            Self::Mc => "mc",
        }
    }

    /// From a name as written in a file.
    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "dipole" => Some(Self::Dipole),
            "mc" => Some(Self::Mc),
            _ => None,
        }
    }
}

/// Photons walked for a cached table (the shipped one has 4 million).
pub const CACHE_PHOTONS: u64 = 1_000_000;
/// Seed of the shipped and cached tables.
pub const SEED: u64 = 20261213;
/// Photons per batch: each batch has its own generator stream, so results do not depend
/// on the number of threads.
const BATCH: u64 = 10_000;

/// The model `kind` for `eta`: the dipole, the shipped Monte Carlo table (eta 1.3), or a
/// table for another eta from the cache (walked and stored there on first use).
pub fn resolve(kind: ModelKind, eta: f64, progress: &dyn Progress) -> Result<Model> {
    if kind == ModelKind::Dipole {
        return Ok(Model::Dipole);
    }
    if (eta - SHIPPED_MC_ETA).abs() <= 1e-9 {
        return Ok(Model::monte_carlo());
    }
    cached_table(&cache_dir(), eta, CACHE_PHOTONS, progress).map(leak)
}

/// The table for `eta` from `cache`, or walked with `photons` and stored there.
fn cached_table(cache: &std::path::Path, eta: f64, photons: u64, progress: &dyn Progress) -> Result<McTable> {
    let spec = WalkSpec::standard(eta);
    anyhow::ensure!(spec.is_valid(), "eta = {eta}: the Monte Carlo walk needs 1 <= eta <= 3");
    let path = cache.join(format!("mc-eta{eta}-v{}.mct", dipolar_core::transport::format::VERSION));
    if let Ok(bytes) = std::fs::read(&path) {
        match McTable::parse(&bytes) {
            Ok(t) if t.eta() == eta => return Ok(t),
            Ok(_) => eprintln!("warning: {} is for another eta; walking a new table", path.display()),
            Err(e) => eprintln!("warning: {}: {e}; walking a new table", path.display()),
        }
    }
    eprintln!("walking a Monte Carlo table for eta {eta} ({photons} photons; cached in {})", path.display());
    let table = generate(spec, photons, SEED, progress);
    std::fs::create_dir_all(cache).with_context(|| format!("creating the cache {}", cache.display()))?;
    write_atomic(&path, &table.to_bytes())?;
    Ok(table)
}

fn leak(table: McTable) -> Model {
    Model::MonteCarlo(Box::leak(Box::new(table)))
}

/// `$DIPOLAR_CACHE`, else `$XDG_CACHE_HOME/dipolar`, else `~/.cache/dipolar`, else the temp dir.
pub fn cache_dir() -> PathBuf {
    let env = |k: &str| std::env::var_os(k).filter(|v| !v.is_empty()).map(PathBuf::from);
    env("DIPOLAR_CACHE")
        .or_else(|| env("XDG_CACHE_HOME").map(|d| d.join("dipolar")))
        .or_else(|| env("HOME").map(|d| d.join(".cache").join("dipolar")))
        .unwrap_or_else(|| std::env::temp_dir().join("dipolar-cache"))
}

/// Walks `photons` photons on all cores in batches of 10 000 (each its own generator
/// stream, merged in order: the result is the same on any number of threads).
pub fn generate(spec: WalkSpec, photons: u64, seed: u64, progress: &dyn Progress) -> McTable {
    let batches = photons.div_ceil(BATCH);
    progress.stage("Monte Carlo random walk (photons)", photons);
    let mut tally = Tally::new(&spec);
    let group = 4 * rayon::current_num_threads() as u64;
    for start in (0..batches).step_by(group as usize) {
        let parts: Vec<Tally> = (start..(start + group).min(batches))
            .into_par_iter()
            .map(|b| {
                let n = BATCH.min(photons - b * BATCH);
                let mut t = Tally::new(&spec);
                walk(&spec, &mut batch_rng(seed, b), n, &mut t);
                progress.advance(n);
                t
            })
            .collect();
        parts.iter().for_each(|p| tally.merge(p));
    }
    McTable::from_tally(spec, seed, &tally)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tables_for_other_eta_are_walked_once_and_cached() {
        let cache = std::env::temp_dir().join(format!("dipolar-mc-cache-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&cache);
        let first = cached_table(&cache, 1.4, 2000, &()).unwrap();
        let file = cache.join(format!("mc-eta1.4-v{}.mct", dipolar_core::transport::format::VERSION));
        assert!(file.is_file());
        let again = cached_table(&cache, 1.4, 2000, &()).unwrap();
        assert_eq!(first.mass(), again.mass(), "read back, not walked again");
        // A damaged cache file is walked again, not trusted.
        let mut bytes = std::fs::read(&file).unwrap();
        bytes[100] ^= 1;
        std::fs::write(&file, bytes).unwrap();
        let fresh = cached_table(&cache, 1.4, 2000, &()).unwrap();
        assert_eq!(fresh.mass(), first.mass(), "same seed, same table");
        McTable::parse(&std::fs::read(&file).unwrap()).unwrap();
        // Higher eta reflects more inside: less light leaves.
        let shipped = match Model::monte_carlo() {
            Model::MonteCarlo(t) => t,
            Model::Dipole => unreachable!(),
        };
        assert!(first.rd_total(0.8) < shipped.rd_total(0.8));
        assert!(cached_table(&cache, 7.0, 2000, &()).is_err());
        let _ = std::fs::remove_dir_all(&cache);
    }
}
