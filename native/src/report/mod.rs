//! `dipolar report`: what accuracy costs in time, measured on this machine.
//!
//! Runs fitting experiments on synthetic profiles with ground truth (real-space
//! quadrature, independent of the tables) and writes `accuracy.md` with tables and SVG
//! plots (error against time, log axes, Pareto front). Image-level experiments (the fit
//! pipeline, Monte Carlo model mismatch, rendering, simulation) join as those parts land.

mod blur_sweep;
mod effects;
mod fit_images;
mod harness;
mod independent;
mod least_squares;
mod models;
mod relight;
mod renderer;
mod simulator;
mod svg;

use crate::files::write_atomic;
use crate::tables;
use anyhow::{Context, Result};
use dipolar_core::{
    Channel, FitOptions, Indirect, MatchDomain, Orientation, ScatterTable, StripePattern, TableSpec,
};
use harness::{Config, Outcome, evaluate, make_cases};
use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;
use svg::{Plot, Series};

/// Measure accuracy against time for the fitting options and write a report.
///
/// Writes DIR/accuracy.md and DIR/accuracy-*.svg. Every number comes from this run.
#[derive(clap::Args, Debug)]
#[command(after_help = "Example:\n  dipolar report --out docs      (what `cargo xtask report` runs)")]
pub struct Args {
    /// Output directory.
    #[arg(long)]
    out: PathBuf,
    /// Fewer cases and sizes: a smoke run (seconds), not for quoting.
    #[arg(long)]
    quick: bool,
    /// Seed of the synthetic cases and noise.
    #[arg(long, default_value_t = 7)]
    seed: u64,
}

struct Report {
    out: PathBuf,
    md: String,
}

impl Report {
    fn plot(&mut self, name: &str, plot: &Plot) -> Result<()> {
        let file = format!("accuracy-{name}.svg");
        write_atomic(&self.out.join(&file), svg::render(plot).as_bytes())?;
        let _ = writeln!(self.md, "\n![{}]({file})\n", plot.title);
        Ok(())
    }
}

fn pct(v: f64) -> String {
    if v.is_finite() { format!("{:.2} %", 100.0 * v) } else { "-".into() }
}

pub fn run(args: &Args) -> Result<ExitCode> {
    std::fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
    let started = Instant::now();
    let n = if args.quick { 24 } else { 240 };
    let repeats = if args.quick { 1 } else { 15 };
    let stripes = StripePattern::default();
    eprintln!("report: synthesising {n} skin profiles");
    let cases = make_cases(n, stripes, 0.3, args.seed);
    let mut r = Report { out: args.out.clone(), md: String::new() };
    header(&mut r.md, args, n)?;
    let defaults = tables::build_channels(stripes, 1.3, dipolar_core::Model::Dipole)?;

    eprintln!("report: 1/9 table resolution");
    table_resolution(&mut r, &cases, args, repeats)?;
    eprintln!("report: 2/9 matching domain");
    matching_domain(&mut r, &defaults, &cases, args.seed, repeats)?;
    eprintln!("report: 2b/9 the table against Levenberg-Marquardt");
    least_squares::against_table(&mut r, &defaults, &cases, args.seed, args.quick)?;
    eprintln!("report: 3/9 indirect light");
    indirect_light(&mut r, &defaults, &cases, args.seed, repeats)?;
    eprintln!("report: 4/9 noise");
    noise(&mut r, &defaults, &cases, args.seed)?;
    eprintln!("report: 5/9 stripe width and phases");
    stripe_width(&mut r, args, n)?;
    stripe_phases(&mut r, args, n)?;
    eprintln!("report: 6/9 the simulator's subsurface sum");
    simulator::subsurface_sum(&mut r, args.quick)?;
    eprintln!("report: 7/9 the whole fit on a simulated capture");
    fit_images::fit_on_images(&mut r, args.quick)?;
    eprintln!("report: 7c/9 the simulator's effects, each left out");
    effects::leaving_effects_out(&mut r, args.quick)?;
    eprintln!("report: 7d/9 error against each lens's blur");
    blur_sweep::error_against_blur(&mut r, args.quick)?;
    eprintln!("report: 8/9 the renderer, GPU against the CPU reference");
    renderer::gpu_against_cpu(&mut r, args.quick)?;
    eprintln!("report: 9/9 beyond the dipole: the Monte Carlo model");
    models::beyond_the_dipole(&mut r, args.quick)?;
    eprintln!("report: 9b/9 an independent renderer (Mitsuba 3)");
    independent::independent_renderer(&mut r, args.quick)?;

    let _ = writeln!(r.md, "\n---\nGenerated in {:.0} s.", started.elapsed().as_secs_f64());
    let path = args.out.join("accuracy.md");
    write_atomic(&path, r.md.as_bytes())?;
    outln!("{}", path.display());
    Ok(ExitCode::SUCCESS)
}

fn header(md: &mut String, args: &Args, n: usize) -> Result<()> {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let days = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs() / 86_400);
    let _ = writeln!(
        md,
        "# What accuracy costs in time\n\n\
         Generated by `cargo xtask report` (`dipolar report --out {}{}`, seed {}) on {} \
         ({cores} cores), {}. Do not edit: rerun the command.\n\n\
         **Cases.** {n} skin media, R, G and B in turn, `rd` and `ld` uniform over each \
         channel's span of the Table 2 regions and Jensen's skins (R: rd 0.14-0.62, ld \
         0.65-4.8 mm; G: 0.075-0.43, 0.61-1.7 mm; B: 0.06-0.34, 0.61-1.09 mm), random \
         sub-pixel phase, pitch 0.3 mm/px, stripes 8/32. Readings come from real-space \
         quadrature of the dipole (`synth::synthesize_profile`), independent of the \
         tables. **Errors** are relative, against that ground truth; **time** is fitting \
         alone on one core, best of several runs, as seconds per megapixel of three \
         channels. The last two sections measure the simulator and the whole fit on a simulated \
         capture, then the renderer against its CPU reference, and the last the Monte Carlo transport model against the dipole.",
        args.out.display(),
        if args.quick { " --quick" } else { "" },
        args.seed,
        cpu,
        civil_date(days as i64),
    );
    Ok(())
}

/// `YYYY-MM-DD` of a day count since 1970-01-01 (Howard Hinnant's civil_from_days).
fn civil_date(days: i64) -> String {
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!("{y:04}-{m:02}-{d:02}")
}

fn row(md: &mut String, label: &str, o: &Outcome) {
    let _ = writeln!(
        md,
        "| {label} | {} | {} | {} | {} | {} | {:.2} | {} |",
        pct(o.median[0]),
        pct(o.p95[0]),
        pct(o.median[1]),
        pct(o.median[2]),
        pct(o.p95[1]),
        o.seconds_per_megapixel(),
        o.failures
    );
}

const ROW_HEAD: &str =
    "| median ld | p95 ld | median sigma_a | median sigma_s' | p95 sigma_a | s / Mpx | no estimate |";
const ROW_RULE: &str = "|---|---|---|---|---|---|---|";

fn table_resolution(r: &mut Report, cases: &[harness::Case], args: &Args, repeats: usize) -> Result<()> {
    let sizes: &[usize] = if args.quick { &[16, 64, 256] } else { &[16, 32, 64, 128, 256, 512] };
    let _ = writeln!(
        r.md,
        "\n## 1. Table resolution and refinement (noise-free)\n\n\
         `ld` columns as listed, `rd` rows scaled alike (200 at 256 columns); nearest \
         grid column against the parabolic refinement. Build time: three tables on all \
         cores.\n\n| ld columns | rd rows | build | memory | refinement {ROW_HEAD}\n|---|---|---|---|---{ROW_RULE}"
    );
    let mut nearest = Vec::new();
    let mut parabolic = Vec::new();
    let mut best_within_1 = None;
    for &ld_steps in sizes {
        let rd_steps = (ld_steps * 200 / 256).max(8);
        let start = Instant::now();
        let built: Vec<ScatterTable> = [Channel::R, Channel::G, Channel::B]
            .into_iter()
            .map(|c| {
                let mut spec = TableSpec::for_channel(c, StripePattern::default(), 1.3);
                spec.ld_steps = ld_steps;
                spec.rd_steps = rd_steps;
                tables::build(spec)
            })
            .collect::<Result<_>>()?;
        let build_ms = start.elapsed().as_secs_f64() * 1e3;
        let mb = built.iter().map(|t| t.size_bytes()).sum::<usize>() as f64 / 1e6;
        let t: [ScatterTable; 3] = built.try_into().map_err(|_| anyhow::anyhow!("three tables"))?;
        for (parab, series) in [(false, &mut nearest), (true, &mut parabolic)] {
            let config = Config {
                options: FitOptions { parabolic: parab, ..FitOptions::default() },
                ..Config::default()
            };
            let o = evaluate(&t, cases, config, args.seed, repeats);
            let mut line = String::new();
            row(&mut line, if parab { "parabolic" } else { "nearest" }, &o);
            let _ = write!(r.md, "| {ld_steps} | {rd_steps} | {build_ms:.0} ms | {mb:.1} MB {line}");
            series.push((o.seconds_per_megapixel(), o.median[0]));
            if parab && o.median[0] < 0.01 && best_within_1.is_none() {
                best_within_1 = Some((ld_steps, o.seconds_per_megapixel(), build_ms));
            }
        }
    }
    if let Some((steps, s, b)) = best_within_1 {
        let _ = writeln!(
            r.md,
            "\nSmallest table with a median `ld` error under 1 %: {steps} columns with the parabolic \
             refinement ({s:.2} s/Mpx to fit, {b:.0} ms to build)."
        );
    }
    let series = vec![
        Series { name: "nearest column".into(), points: nearest },
        Series { name: "parabolic".into(), points: parabolic },
    ];
    r.plot("table-resolution", &cost_plot("Table resolution: error against fitting time", series))
}

fn compare(
    r: &mut Report,
    tables: &[ScatterTable; 3],
    cases: &[harness::Case],
    seed: u64,
    repeats: usize,
    variants: Vec<(String, Config)>,
    plot: (&str, &str),
) -> Result<()> {
    let _ = writeln!(r.md, "\n| variant {ROW_HEAD}\n|---{ROW_RULE}");
    let mut series = Vec::new();
    for (name, config) in variants {
        let o = evaluate(tables, cases, config, seed, repeats);
        row(&mut r.md, &name, &o);
        series.push(Series { name, points: vec![(o.seconds_per_megapixel(), o.median[0])] });
    }
    r.plot(plot.0, &cost_plot(plot.1, series))
}

/// Median `ld` error against fitting time, log-log, with the Pareto front.
fn cost_plot(title: &str, series: Vec<Series>) -> Plot {
    Plot {
        title: title.into(),
        x_label: "fitting time, s per megapixel (3 channels, 1 core)".into(),
        y_label: "median relative error of ld".into(),
        log_x: true,
        log_y: true,
        series,
        pareto: true,
    }
}

/// Median and 95th percentile of the `ld` error against a parameter, log-log.
fn spread_plot(title: &str, x_label: &str, median: Vec<(f64, f64)>, p95: Vec<(f64, f64)>) -> Plot {
    Plot {
        title: title.into(),
        x_label: x_label.into(),
        y_label: "relative error of ld".into(),
        log_x: true,
        log_y: true,
        series: vec![
            Series { name: "median".into(), points: median },
            Series { name: "95th percentile".into(), points: p95 },
        ],
        pareto: false,
    }
}

fn matching_domain(
    r: &mut Report,
    t: &[ScatterTable; 3],
    cases: &[harness::Case],
    seed: u64,
    repeats: usize,
) -> Result<()> {
    let _ = writeln!(
        r.md,
        "\n## 2. Profile against harmonic magnitudes (1 % noise of the peak reading)\n\n\
         The whole profile at the pixel's phase (column known, or estimated from the \
         profile), against the magnitudes of the first harmonics (shift invariant: no \
         column needed)."
    );
    let noisy = Config { noise_of_peak: 0.01, ..Config::default() };
    let mut variants = vec![
        ("profile, column known".to_string(), noisy),
        ("profile, column estimated".to_string(), Config { column_known: false, ..noisy }),
    ];
    for h in [2, 4, 8, 16] {
        let options =
            FitOptions { domain: MatchDomain::Magnitudes { harmonics: h }, ..FitOptions::default() };
        variants.push((format!("{h} magnitudes"), Config { column_known: false, options, ..noisy }));
    }
    let options = FitOptions { domain: MatchDomain::HarmonicRatio, ..FitOptions::default() };
    variants.push((
        "two-harmonic ratio, no search".to_string(),
        Config { column_known: false, options, ..noisy },
    ));
    compare(r, t, cases, seed, repeats, variants, ("domain", "Matching domain at 1 % noise"))
}

fn indirect_light(
    r: &mut Report,
    t: &[ScatterTable; 3],
    cases: &[harness::Case],
    seed: u64,
    repeats: usize,
) -> Result<()> {
    let _ = writeln!(
        r.md,
        "\n## 3. Indirect light (10 % of the mean reading, 1 % noise)\n\n\
         No compensation; the paper's estimate from the minima, 1, 2 and 4 rounds; the \
         offset-free match of the harmonics (the default)."
    );
    let base = Config { noise_of_peak: 0.01, indirect: 0.1, ..Config::default() };
    let with = |indirect| Config { options: FitOptions { indirect, ..FitOptions::default() }, ..base };
    let variants = vec![
        ("off".to_string(), with(Indirect::Off)),
        ("minimum, 1 round".to_string(), with(Indirect::Minimum { rounds: 1 })),
        ("minimum, 2 rounds".to_string(), with(Indirect::Minimum { rounds: 2 })),
        ("minimum, 4 rounds".to_string(), with(Indirect::Minimum { rounds: 4 })),
        ("harmonics (free offset)".to_string(), with(Indirect::Harmonics)),
    ];
    compare(r, t, cases, seed, repeats, variants, ("indirect", "Indirect light: error against time"))
}

fn noise(r: &mut Report, t: &[ScatterTable; 3], cases: &[harness::Case], seed: u64) -> Result<()> {
    let _ = writeln!(
        r.md,
        "\n## 4. Camera noise (default fit)\n\nGaussian noise, standard deviation relative to \
         each profile's peak reading.\n\n| noise {ROW_HEAD}\n|---{ROW_RULE}"
    );
    let (mut median, mut p95) = (Vec::new(), Vec::new());
    for level in [0.0, 0.001, 0.003, 0.01, 0.03, 0.1] {
        let o = evaluate(t, cases, Config { noise_of_peak: level, ..Config::default() }, seed, 1);
        row(&mut r.md, &pct(level), &o);
        if level > 0.0 {
            median.push((level, o.median[0]));
            p95.push((level, o.p95[0]));
        }
    }
    r.plot(
        "noise",
        &spread_plot("Error of ld against camera noise", "noise, fraction of the peak reading", median, p95),
    )
}

fn stripe_width(r: &mut Report, args: &Args, n: usize) -> Result<()> {
    let _ = writeln!(
        r.md,
        "\n## 5. Stripe width at a fixed camera noise\n\n\
         Stripes of 1 to 16 pixels with 32 dark pixels between them; Gaussian noise of \
         0.2 % of the fully lit reading in every image, so narrow stripes, which return \
         less light, see a worse signal-to-noise ratio.\n\n| width {ROW_HEAD}\n|---{ROW_RULE}"
    );
    let (mut median, mut p95) = (Vec::new(), Vec::new());
    let widths: &[u32] = if args.quick { &[2, 8] } else { &[1, 2, 4, 8, 16] };
    for &w in widths {
        let stripes = StripePattern::new(w, 32, Orientation::Vertical)?;
        let cases = make_cases(n, stripes, 0.3, args.seed);
        let t = tables::build_channels(stripes, 1.3, dipolar_core::Model::Dipole)?;
        let o = evaluate(&t, &cases, Config { noise_of_full: 0.002, ..Config::default() }, args.seed, 1);
        row(&mut r.md, &format!("{w} px"), &o);
        median.push((f64::from(w), o.median[0]));
        p95.push((f64::from(w), o.p95[0]));
    }
    r.plot(
        "stripe-width",
        &spread_plot(
            "Error of ld against stripe width (noise 0.2 % of fully lit)",
            "stripe width, projector pixels (gap 32)",
            median,
            p95,
        ),
    )
}

/// Sequences of 40, 20 and 10 stripe phases (images): the same 1:4 duty cycle with
/// the period shortened, at the same camera noise. Fewer images capture faster; the
/// profile of a translucent point then spans more than one period and its shape fades.
fn stripe_phases(r: &mut Report, args: &Args, n: usize) -> Result<()> {
    let _ = writeln!(
        r.md,
        "\n## 5b. Number of stripe phases\n\n\
         The stripe sequence with 40, 20 and 10 phases (one image each): stripes of 8, 4 and 2 \
         pixels with 32, 16 and 8 dark pixels between them, the same 1:4 duty cycle, noise of \
         0.2 % of the fully lit reading in every image as above. Halving the phases halves the \
         stripe images of a capture (and the time a subject must keep still) and the numbers \
         matched per pixel; a translucent point's profile then spreads over more than one \
         period and its shape fades into the offset.\n\n| phases {ROW_HEAD}\n|---{ROW_RULE}"
    );
    let mut points = Vec::new();
    let phases: &[(u32, u32)] = if args.quick { &[(8, 32), (2, 8)] } else { &[(8, 32), (4, 16), (2, 8)] };
    for &(w, gap) in phases {
        let stripes = StripePattern::new(w, gap, Orientation::Vertical)?;
        let cases = make_cases(n, stripes, 0.3, args.seed);
        let t = tables::build_channels(stripes, 1.3, dipolar_core::Model::Dipole)?;
        let o = evaluate(&t, &cases, Config { noise_of_full: 0.002, ..Config::default() }, args.seed, 3);
        row(&mut r.md, &format!("{} ({w}/{gap})", w + gap), &o);
        points.push((o.seconds_per_megapixel(), o.median[0]));
    }
    r.plot(
        "stripe-phases",
        &Plot {
            title: "Median ld error against fitting time: 40, 20, 10 stripe phases".into(),
            x_label: "fitting time, s per megapixel (3 channels, 1 core)".into(),
            y_label: "median relative error of ld".into(),
            log_x: true,
            log_y: true,
            series: vec![Series { name: "phases 40 / 20 / 10".into(), points }],
            pareto: true,
        },
    )
}

#[cfg(test)]
mod tests {
    #[test]
    fn civil_dates() {
        assert_eq!(super::civil_date(0), "1970-01-01");
        assert_eq!(super::civil_date(20_435), "2025-12-13");
        assert_eq!(super::civil_date(11_016), "2000-02-29");
    }
}
