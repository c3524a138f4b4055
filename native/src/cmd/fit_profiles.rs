//! `dipolar fit-profiles`: fit JSON-line profiles against the lookup tables.

use crate::args::{StripeArgs, json_number};
use crate::exit;
use crate::tables::{self, channel_from_name};
use anyhow::{Context, Result};
use dipolar_core::{
    FitOptions, Indirect, MatchDomain, ProfileFit, ProfileInput, ScatterTable, SearchStart, TableSpec,
    fit_profile,
};
use serde::Deserialize;
use std::io::{BufRead, Write};
use std::process::ExitCode;
use std::sync::OnceLock;

/// Fit stripe profiles read as JSON lines from standard input.
///
/// Each input line: {"rd": R, "pitch_mm": P, "profile": [one reading per stripe image],
/// "column": U (optional: the point's projector coordinate; else the phase is estimated),
/// "channel": "r"|"g"|"b" (optional: that channel's table; else one spanning all)}.
/// Other fields are ignored. Each output line: {"line", "sigma_a", "sigma_s_prime",
/// "ld", "alpha_prime", "rd", "indirect", "residual", "confidence",
/// "ld_rel_uncertainty", "column", "flags": [...]}; the medium's fields are null when
/// the flags say no estimate was possible. A line that cannot be read gets
/// {"line": N, "error": "..."} and the rest go on; the exit code is then 3.
#[derive(clap::Args, Debug)]
#[command(after_help = "Examples:\n  \
    dipolar profiles --preset skin1 --points 3 | dipolar fit-profiles\n  \
    dipolar profiles --preset male-stubble --noise 0.01 | dipolar fit-profiles --format table\n\n\
    Flags: non_finite_input, rd_out_of_range, invalid_pitch, low_signal, no_modulation, \
    no_estimate, invalid_blur, blurred_out (no estimate); negative_samples, phase_estimated, rd_beyond_table, ld_at_table_min, \
    ld_at_table_max, flat_minimum, model_truncated, indirect_dominates (qualify it).")]
pub struct Args {
    /// Relative index of refraction.
    #[arg(long, default_value_t = 1.3)]
    eta: f64,
    /// Transport model: `dipole` or `mc` (the tabulated Monte Carlo walk).
    #[arg(long, value_enum, default_value_t = crate::model::ModelKind::Dipole)]
    model: crate::model::ModelKind,
    #[command(flatten)]
    stripes: StripeArgs,
    /// Output: one JSON line per input line, or a readable table.
    #[arg(long, value_enum, default_value_t = Format::Json)]
    format: Format,
    /// Where the search along ld starts: "ratio" at the column whose ratio of the two
    /// lowest stripe harmonics matches the profile's, then downhill; "coarse" with a pass
    /// every --coarse-step columns (slower; the same minimum where the error has one).
    #[arg(long, value_enum, default_value_t = StartMode::Ratio)]
    start: StartMode,
    /// Stride of the coarse search along ld (1 searches every column), for --start coarse
    /// and for profiles whose harmonic ratio is undefined.
    #[arg(long, default_value_t = FitOptions::default().coarse_step)]
    coarse_step: usize,
    /// Constant indirect light: "harmonics" matches the profile's harmonics with a free
    /// offset; "minimum" is the paper's estimate from the minima, repeated
    /// --indirect-rounds times; "off" assumes none.
    #[arg(long, value_enum, default_value_t = IndirectMode::Harmonics)]
    indirect: IndirectMode,
    /// Estimate-subtract-rematch rounds of --indirect minimum.
    #[arg(long, default_value_t = 2)]
    indirect_rounds: usize,
    /// Use the nearest table column instead of the parabolic refinement.
    #[arg(long)]
    nearest: bool,
    /// Match only the magnitudes of the first N harmonics (shift-invariant, faster;
    /// needs no column) instead of the whole profile.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u16).range(1..))]
    magnitudes: Option<u16>,
    /// Match only the ratio of the two lowest stripe harmonics (no search, no column
    /// needed; fastest, noisier; indirect light from the lower harmonic, no residual or
    /// confidence).
    #[arg(long, conflicts_with = "magnitudes")]
    ratio: bool,
}

#[derive(clap::ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
enum IndirectMode {
    Harmonics,
    Minimum,
    Off,
}

#[derive(clap::ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
enum StartMode {
    Ratio,
    Coarse,
}

#[derive(clap::ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
enum Format {
    Json,
    Table,
}

#[derive(Deserialize)]
pub(crate) struct Line {
    rd: f64,
    pitch_mm: f64,
    profile: Vec<f64>,
    column: Option<f64>,
    channel: Option<String>,
    truth: Option<Truth>,
}

#[derive(Deserialize)]
struct Truth {
    sigma_a: f64,
    sigma_s_prime: f64,
    ld: f64,
}

pub fn run(args: &Args) -> Result<ExitCode> {
    let stripes = args.stripes.pattern()?;
    let model = crate::model::resolve(args.model, args.eta, &crate::progress::Bars::new(false))?;
    let channels = tables::build_channels_cached(stripes, args.eta, model)
        .with_context(|| format!("--eta {} --model {}", args.eta, args.model.name()))?;
    let all = OnceLock::new();
    let indirect = match args.indirect {
        IndirectMode::Harmonics => Indirect::Harmonics,
        IndirectMode::Minimum => Indirect::Minimum { rounds: args.indirect_rounds },
        IndirectMode::Off => Indirect::Off,
    };
    let domain = match (args.ratio, args.magnitudes) {
        (true, _) => MatchDomain::HarmonicRatio,
        (false, Some(n)) => MatchDomain::Magnitudes { harmonics: usize::from(n) },
        (false, None) => MatchDomain::Profile,
    };
    let start = match args.start {
        StartMode::Ratio => SearchStart::HarmonicRatio,
        StartMode::Coarse => SearchStart::CoarseScan,
    };
    let options = FitOptions {
        coarse_step: args.coarse_step.max(1),
        parabolic: !args.nearest,
        indirect,
        domain,
        start,
    };
    let mut out = std::io::stdout().lock();
    if args.format == Format::Table {
        writeln!(
            out,
            "{:>5} {:>2} {:>9} {:>9} {:>9} {:>8} {:>6} {:>21}  flags",
            "line", "ch", "ld/mm", "sa/mm", "ss'/mm", "indirect", "conf", "err ld/sa/ss' (truth)"
        )?;
    }
    let tables = Tables { channels, all, stripes, eta: args.eta, model };
    let mut failed = 0usize;
    for (n, text) in std::io::stdin().lock().lines().enumerate() {
        let number = n + 1;
        let text = match text {
            Ok(t) => t,
            Err(e) => {
                failed += 1;
                report_error(&mut out, args.format, number, &format!("cannot read standard input: {e}"))?;
                break;
            }
        };
        if text.trim().is_empty() {
            continue;
        }
        match fit_line(&text, &tables, &options)? {
            Ok((line, fit)) => report_fit(&mut out, args.format, number, &line, &fit)?,
            Err(message) => {
                failed += 1;
                report_error(&mut out, args.format, number, &message)?;
            }
        }
    }
    if failed > 0 {
        eprintln!("error: {failed} line(s) could not be fitted (see their \"error\" lines)");
        return Ok(ExitCode::from(exit::PARTIAL));
    }
    Ok(ExitCode::SUCCESS)
}

/// The tables lines are fitted against: one per channel, and (built on the first line
/// without a channel) one over all three.
pub(crate) struct Tables {
    pub channels: [ScatterTable; 3],
    pub all: OnceLock<Result<ScatterTable>>,
    pub stripes: dipolar_core::StripePattern,
    pub eta: f64,
    pub model: dipolar_core::Model,
}

/// One input line (JSON) fitted: its fit, or the message of its error line; the outer
/// error is fatal (a table that cannot be built).
pub(crate) fn fit_line(
    text: &str,
    tables: &Tables,
    options: &FitOptions,
) -> Result<std::result::Result<(Line, ProfileFit), String>> {
    let line: Line = match serde_json::from_str(text) {
        Ok(l) => l,
        Err(e) => return Ok(Err(format!("not a profile line: {e}"))),
    };
    let table = match line.channel.as_deref() {
        Some(name) => match channel_from_name(name) {
            Some(c) => &tables.channels[c as usize],
            None => return Ok(Err(format!("channel '{name}': expected r, g or b"))),
        },
        None => match tables.all.get_or_init(|| {
            tables::build(TableSpec::all_channels(tables.stripes, tables.eta).in_model(tables.model))
        }) {
            Ok(t) => t,
            Err(e) => anyhow::bail!("{e:#}"),
        },
    };
    let input = ProfileInput {
        pixel: dipolar_core::camera::pixel_area::PixelFootprint::POINT,
        rd: line.rd,
        pitch_mm: line.pitch_mm,
        profile: &line.profile,
        column_px: line.column,
        blur_px: 0.0,
    };
    Ok(fit_profile(table, &input, options).map(|fit| (line, fit)).map_err(|e| e.to_string()))
}

fn report_error(out: &mut impl Write, format: Format, line: usize, message: &str) -> Result<()> {
    match format {
        Format::Json => writeln!(out, "{}", serde_json::json!({ "line": line, "error": message }))?,
        Format::Table => writeln!(out, "{line:>5} error: {message}")?,
    }
    Ok(())
}

fn report_fit(
    out: &mut impl Write,
    format: Format,
    number: usize,
    line: &Line,
    fit: &ProfileFit,
) -> Result<()> {
    let flags: Vec<&str> = fit.flags.names().collect();
    let e = fit.estimate;
    match format {
        Format::Json => {
            let field = |f: fn(&dipolar_core::Estimate) -> f64| {
                e.as_ref().map_or(serde_json::Value::Null, |e| json_number(f(e)))
            };
            let value = serde_json::json!({
                "line": number,
                "sigma_a": field(|e| e.sigma_a),
                "sigma_s_prime": field(|e| e.sigma_s_prime),
                "ld": field(|e| e.ld_mm),
                "alpha_prime": field(|e| e.alpha_prime),
                "rd": field(|e| e.rd),
                "indirect": json_number(fit.indirect),
                "residual": json_number(fit.residual),
                "confidence": json_number(fit.confidence),
                "ld_rel_uncertainty": json_number(fit.ld_rel_uncertainty),
                "column": json_number(fit.column_px),
                "flags": flags,
            });
            writeln!(out, "{value}")?;
        }
        Format::Table => {
            let channel = line.channel.as_deref().unwrap_or("-");
            match e {
                Some(e) => {
                    let errors = line.truth.as_ref().map_or_else(String::new, |t| {
                        let rel = |a: f64, b: f64| 100.0 * (a - b) / b;
                        format!(
                            "{:+6.2}%/{:+6.2}%/{:+6.2}%",
                            rel(e.ld_mm, t.ld),
                            rel(e.sigma_a, t.sigma_a),
                            rel(e.sigma_s_prime, t.sigma_s_prime)
                        )
                    });
                    writeln!(
                        out,
                        "{number:>5} {channel:>2} {:>9.4} {:>9.5} {:>9.5} {:>8.2e} {:>6.3} {errors:>21}  {}",
                        e.ld_mm,
                        e.sigma_a,
                        e.sigma_s_prime,
                        fit.indirect,
                        fit.confidence,
                        flags.join(",")
                    )?;
                }
                None => {
                    writeln!(out, "{number:>5} {channel:>2} {:>9} no estimate: {}", "-", flags.join(","))?
                }
            }
        }
    }
    Ok(())
}
