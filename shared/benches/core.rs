//! Criterion benchmarks of the core's hot paths: table building and profile matching,
//! next to the cost of merely streaming the same input from memory; and the Monte Carlo
//! model's walk, lookups and table build against the dipole's.
//!
//! Run: `cargo bench -p dipolar-core` (figures land in the issue notes and docs).

use criterion::{BatchSize, Criterion, Throughput, criterion_group, criterion_main};
use dipolar_core::synth::synthesize_profile;
use dipolar_core::{
    Channel, FitOptions, Indirect, MatchDomain, Medium, ProfileFitter, ProfileInput, ScatterTable,
    SearchStart, StripePattern, TableSpec,
};
use std::hint::black_box;

fn specs() -> [TableSpec; 3] {
    [Channel::R, Channel::G, Channel::B].map(|c| TableSpec::for_channel(c, StripePattern::default(), 1.3))
}

/// Rows split over `threads` scoped threads (the native CLI uses rayon the same way).
fn build_threaded(spec: TableSpec, threads: usize) -> ScatterTable {
    ScatterTable::build_by(spec, |data, row_len, fill_row| {
        let rows = data.len() / row_len;
        let per = rows.div_ceil(threads);
        std::thread::scope(|s| {
            for (t, chunk) in data.chunks_mut(per * row_len).enumerate() {
                s.spawn(move || {
                    for (i, row) in chunk.chunks_mut(row_len).enumerate() {
                        fill_row(t * per + i, row);
                    }
                });
            }
        });
    })
    .unwrap()
}

fn tables(c: &mut Criterion) {
    let mut g = c.benchmark_group("table_build");
    g.sample_size(10);
    g.bench_function("three_default_channels_1_thread", |b| {
        b.iter(|| specs().map(|s| ScatterTable::build(black_box(s)).unwrap()))
    });
    g.bench_function("three_default_channels_2_threads", |b| {
        b.iter(|| specs().map(|s| build_threaded(black_box(s), 2)))
    });
    g.finish();
}

/// 1000 skin profiles over the red range, at random-ish phases; `ld` jumps from one
/// profile to the next (the table's cache-unfriendly order).
fn inputs() -> Vec<(f64, Vec<f64>, f64)> {
    (0..1000)
        .map(|i| {
            let t = i as f64 / 1000.0;
            let (rd, ld) = (0.15 + 0.45 * t, 0.7 + 4.0 * ((i * 7919) % 1000) as f64 / 1000.0);
            let m = Medium::from_rd_ld(rd, ld, 1.3).unwrap();
            let u = (i * 37 % 400) as f64 / 10.0;
            (rd, synthesize_profile(&m, &StripePattern::default(), u, 0.3).unwrap(), u)
        })
        .collect()
}

fn matching(c: &mut Criterion) {
    let table = ScatterTable::build(specs()[0]).unwrap();
    let data = inputs();
    // The same profiles in the order neighbouring pixels of a face come in: similar
    // rd and ld one after the other.
    let mut coherent = data.clone();
    coherent.sort_by(|a, b| (a.0, a.1[0] / a.1[20]).partial_cmp(&(b.0, b.1[0] / b.1[20])).unwrap());
    let mut g = c.benchmark_group("matching_1000_profiles");
    g.throughput(Throughput::Elements(data.len() as u64));
    // The floor: reading the same 40 readings + rd per profile once.
    g.bench_function("stream_input_only", |b| {
        b.iter(|| data.iter().map(|(rd, p, u)| rd + u + p.iter().sum::<f64>()).sum::<f64>())
    });
    let coarse = FitOptions { start: SearchStart::CoarseScan, ..FitOptions::default() };
    for (name, options, known, order) in [
        ("harmonics_column_known", FitOptions::default(), true, &data),
        ("harmonics_column_known_coherent_order", FitOptions::default(), true, &coherent),
        ("harmonics_column_known_coarse_start", coarse, true, &data),
        ("harmonics_column_estimated", FitOptions::default(), false, &data),
        (
            "minimum_2_rounds_column_known",
            FitOptions { indirect: Indirect::Minimum { rounds: 2 }, ..FitOptions::default() },
            true,
            &data,
        ),
        (
            "no_indirect_column_known",
            FitOptions { indirect: Indirect::Off, ..FitOptions::default() },
            true,
            &data,
        ),
        ("exhaustive_column_known", FitOptions { coarse_step: 1, ..coarse }, true, &data),
        (
            "harmonic_ratio_no_search",
            FitOptions { domain: MatchDomain::HarmonicRatio, ..FitOptions::default() },
            false,
            &data,
        ),
        (
            "magnitudes_4_no_column",
            FitOptions { domain: MatchDomain::Magnitudes { harmonics: 4 }, ..FitOptions::default() },
            false,
            &data,
        ),
        (
            "magnitudes_8_no_column",
            FitOptions { domain: MatchDomain::Magnitudes { harmonics: 8 }, ..FitOptions::default() },
            false,
            &data,
        ),
    ] {
        let mut fitter = ProfileFitter::new(&table);
        g.bench_function(name, |b| {
            b.iter_batched(
                || (),
                |_| {
                    for (rd, p, u) in order {
                        let input = ProfileInput {
                            pixel: dipolar_core::camera::pixel_area::PixelFootprint::POINT,
                            rd: *rd,
                            pitch_mm: 0.3,
                            profile: p,
                            column_px: known.then_some(*u),
                            blur_px: 0.0,
                        };
                        black_box(fitter.fit(&input, &options).unwrap());
                    }
                },
                BatchSize::SmallInput,
            )
        });
    }
    g.finish();
}

/// The Monte Carlo transport model: photons walked, profile lookups against the
/// dipole's closed forms, one fit table built from each model.
fn transport(c: &mut Criterion) {
    use dipolar_core::Model;
    use dipolar_core::transport::walk::{Tally, WalkSpec, batch_rng, walk};
    let mut g = c.benchmark_group("transport");
    g.sample_size(10);
    let spec = WalkSpec::standard(1.3);
    g.throughput(Throughput::Elements(1000));
    g.bench_function("walk_1000_photons", |b| {
        b.iter(|| {
            let mut t = Tally::new(&spec);
            walk(&spec, &mut batch_rng(1, 0), 1000, &mut t);
            black_box(t.steps)
        })
    });
    let media: Vec<(Medium, Medium)> = (0..1000)
        .map(|i| {
            let (sa, ss) = (0.02 + 0.6 * f64::from(i) / 1000.0, 0.7 + 0.9 * f64::from(i % 7) / 7.0);
            let mc = Medium::from_coefficients_in(Model::monte_carlo(), sa, ss, 1.3).unwrap();
            (Medium::from_coefficients(sa, ss, 1.3).unwrap(), mc)
        })
        .collect();
    for (name, pick) in [("dipole", 0usize), ("mc", 1)] {
        g.bench_function(format!("rd_radial_1000_{name}"), |b| {
            b.iter(|| {
                media
                    .iter()
                    .map(|m| if pick == 0 { &m.0 } else { &m.1 })
                    .map(|m| m.rd_radial(0.7))
                    .sum::<f64>()
            })
        });
        g.bench_function(format!("transfer_ratio_1000_{name}"), |b| {
            b.iter(|| {
                media
                    .iter()
                    .map(|m| if pick == 0 { &m.0 } else { &m.1 })
                    .map(|m| m.transfer_ratio(3.0))
                    .sum::<f64>()
            })
        });
    }
    g.finish();
    let mut g = c.benchmark_group("transport_tables");
    g.sample_size(10);
    for model in [Model::Dipole, Model::monte_carlo()] {
        let spec = TableSpec::for_channel(Channel::R, StripePattern::default(), 1.3).in_model(model);
        g.bench_function(format!("red_table_{}", model.name()), |b| {
            b.iter(|| ScatterTable::build(black_box(spec)).unwrap())
        });
    }
    g.finish();
}

criterion_group!(benches, tables, matching, transport);
criterion_main!(benches);
