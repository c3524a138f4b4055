//! Building lookup tables, in parallel across rows with `rayon`, and keeping them on
//! disk for the next fit (`cache.rs`).

mod cache;

use anyhow::{Context, Result};
use dipolar_core::{Channel, Model, ScatterTable, StripePattern, TableSpec};
use rayon::prelude::*;

/// Builds one table, its rows spread over all cores.
pub fn build(spec: TableSpec) -> Result<ScatterTable> {
    ScatterTable::build_by(spec, fill_rows).context("building the lookup table")
}

/// The scheduler [`ScatterTable::build_by`] is given here: `data`'s rows on all cores.
fn fill_rows(data: &mut [f32], row_len: usize, fill_row: &(dyn Fn(usize, &mut [f32]) + Sync)) {
    data.par_chunks_mut(row_len).enumerate().for_each(|(i, row)| fill_row(i, row));
}

/// The three default channel tables' specifications for transport model `model`.
fn channel_specs(stripes: StripePattern, eta: f64, model: Model) -> [TableSpec; 3] {
    [Channel::R, Channel::G, Channel::B].map(|c| TableSpec::for_channel(c, stripes, eta).in_model(model))
}

/// The three default channel tables for transport model `model`.
pub fn build_channels(stripes: StripePattern, eta: f64, model: Model) -> Result<[ScatterTable; 3]> {
    let [r, g, b] = channel_specs(stripes, eta, model);
    Ok([build(r)?, build(g)?, build(b)?])
}

/// [`build_channels`], each table read from the table cache when this binary kept it
/// there and kept there otherwise (`docs/table-cache-format.md`): what `dipolar fit`
/// and `fit-profiles` use. Benchmarks and reports that time the build call
/// [`build_channels`].
pub fn build_channels_cached(stripes: StripePattern, eta: f64, model: Model) -> Result<[ScatterTable; 3]> {
    let dir = cache::default_dir();
    let [r, g, b] = channel_specs(stripes, eta, model);
    Ok([cache::build_cached(r, &dir)?, cache::build_cached(g, &dir)?, cache::build_cached(b, &dir)?])
}

/// Parses a channel name as used in profile lines: `r`, `g` or `b`.
pub fn channel_from_name(name: &str) -> Option<Channel> {
    match name {
        "r" | "R" => Some(Channel::R),
        "g" | "G" => Some(Channel::G),
        "b" | "B" => Some(Channel::B),
        _ => None,
    }
}

/// The name of a channel as used in profile lines.
pub fn channel_name(channel: Channel) -> &'static str {
    match channel {
        Channel::R => "r",
        Channel::G => "g",
        Channel::B => "b",
    }
}
