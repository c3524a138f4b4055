//! `dipolar project`: show patterns of the sequence on the projector window, one per
//! line of standard input, to aim and focus a projector (and to test the window).

use crate::args::StripeArgs;
use crate::capture::projector::{Cue, Primary, Projector};
use crate::capture::window::Window;
use anyhow::{Context, Result, bail};
use dipolar_core::sequence::SequenceSpec;
use std::io::BufRead;
use std::process::ExitCode;

/// Show patterns on the projector window (the one `dipolar capture` uses), one per line
/// of standard input: `NAME [red|green|blue]`, NAME from the sequence (`full`, `black`,
/// `stripe-07`, `gray-col-03-inv`...). Prints `shown NAME [PRIMARY]` once each is on
/// screen; ends at the end of input. The sequence is made for the monitor's resolution.
#[derive(clap::Args, Debug)]
#[command(after_help = "Examples:\n  \
    echo full | dipolar project --projector 0          # the fully lit pattern, to focus\n  \
    printf 'stripe-00\\ngray-col-09 red\\n' | dipolar project --projector HDMI-1")]
pub struct Args {
    /// Monitor by name or index (`dipolar capture --projector-list`).
    #[arg(long, default_value = "0")]
    projector: String,
    #[command(flatten)]
    stripes: StripeArgs,
    /// Leave out the Gray codes of the rows.
    #[arg(long)]
    no_gray_rows: bool,
    #[command(flatten)]
    references: crate::args::ReferenceArgs,
}

pub fn run(args: &Args) -> Result<ExitCode> {
    let stripes = args.stripes.pattern()?;
    let mut window = Window::open(&args.projector, |[w, h]| {
        Ok(SequenceSpec {
            width_px: w,
            height_px: h,
            stripes,
            gray_columns: true,
            gray_rows: !args.no_gray_rows,
            references_every: args.references.references_every,
        })
    })?;
    let images = window.sequence().images();
    for line in std::io::stdin().lock().lines() {
        let line = line.context("reading standard input")?;
        let mut words = line.split_whitespace();
        let Some(name) = words.next() else { continue };
        let image = images.iter().copied().find(|i| i.name() == name).with_context(|| {
            format!(
                "`{name}` is not a pattern of this sequence (e.g. full, black, stripe-00, gray-col-00-inv)"
            )
        })?;
        let primary = match words.next() {
            None => None,
            Some(p) => match Primary::ALL.into_iter().find(|q| q.name() == p) {
                Some(q) => Some(q),
                None => bail!("`{p}`: a primary is red, green or blue"),
            },
        };
        window.show(&Cue { name, image, primary })?;
        outln!("shown {}", line.trim());
    }
    Ok(ExitCode::SUCCESS)
}
