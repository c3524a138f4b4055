//! Parsers and shared option groups for the command line.

use anyhow::{Context, Result, bail};
use dipolar_core::{Orientation, StripePattern};

/// One value per colour channel, from `R,G,B` (any number of comma-separated values).
#[derive(Debug, Clone, PartialEq)]
pub struct Channels(pub Vec<f64>);

/// Parses `R,G,B` (or any number of comma-separated channels) into numbers.
pub fn parse_channels(s: &str) -> Result<Channels, String> {
    s.split(',')
        .map(|v| {
            v.trim()
                .parse::<f64>()
                .map_err(|_| format!("'{v}' is not a number (expected e.g. 0.032,0.17,0.48)"))
        })
        .collect::<Result<Vec<f64>, String>>()
        .map(Channels)
}

/// Stripe pattern options, shared by every command that reads or makes profiles.
#[derive(clap::Args, Debug, Clone, Copy)]
pub struct StripeArgs {
    /// Lit projector pixels per stripe.
    #[arg(long, default_value_t = 8)]
    pub stripe_width: u32,
    /// Dark projector pixels between stripes (period = width + gap = images in the sequence).
    #[arg(long, default_value_t = 32)]
    pub stripe_gap: u32,
}

impl StripeArgs {
    /// The pattern, or a message saying what is wrong with it.
    pub fn pattern(&self) -> Result<StripePattern> {
        StripePattern::new(self.stripe_width, self.stripe_gap, Orientation::Vertical)
            .with_context(|| format!("--stripe-width {} --stripe-gap {}", self.stripe_width, self.stripe_gap))
    }
}

/// The motion references of a capture sequence (`patterns`, `project`, `capture`).
#[derive(clap::Args, Debug, Clone, Copy)]
pub struct ReferenceArgs {
    /// A motion reference (three fringe images) before the first stripe, after every N
    /// stripes and after the last, so that the fit can follow a person who moves
    /// (`dipolar fit` compensates; docs/method.md, "A person who moves"). 0: none. 5 adds
    /// 27 images to the default 82.
    #[arg(long, value_name = "N", default_value_t = 0, value_parser = clap::value_parser!(u32).range(0..=1000))]
    pub references_every: u32,
}

/// A sensor region `X,Y,WIDTH,HEIGHT` in pixels (`--region` of `capture` and `calibrate`).
#[cfg_attr(
    not(feature = "camera"),
    expect(dead_code, reason = "used by the capture commands, which need the `camera` feature")
)]
pub fn parse_region(s: &str) -> Result<[u32; 4], String> {
    let v: Vec<u32> = s
        .split(',')
        .map(|p| p.trim().parse())
        .collect::<Result<_, _>>()
        .map_err(|_| format!("'{s}': expected X,Y,WIDTH,HEIGHT in pixels, e.g. 0,0,1280,960"))?;
    <[u32; 4]>::try_from(v).map_err(|_| format!("'{s}': expected four numbers X,Y,WIDTH,HEIGHT"))
}

/// Checks that the per-channel lists have one length.
pub fn same_length(a: (&str, &[f64]), b: (&str, &[f64])) -> Result<()> {
    if a.1.len() != b.1.len() {
        bail!(
            "{} has {} channels but {} has {}: give one value per channel to each",
            a.0,
            a.1.len(),
            b.0,
            b.1.len()
        );
    }
    Ok(())
}

/// A JSON number, or `null` where it is not finite (JSON has no NaN or infinity).
pub fn json_number(v: f64) -> serde_json::Value {
    serde_json::Number::from_f64(v).map_or(serde_json::Value::Null, serde_json::Value::Number)
}

/// How frames that clip at full scale are written (`--frames`).
#[derive(clap::ValueEnum, Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Frames {
    /// 16-bit binary PPM: uncompressed, read as fast as the disk gives it (about 20 % more
    /// disk than PNG on noisy frames; `frame_encoding` `pnm16`).
    #[default]
    Ppm,
    /// 16-bit PNG: deflate-compressed, about a sixth less disk, twice as slow to read
    /// (`png16`).
    Png,
}

impl Frames {
    /// The capture's frame encoding.
    pub fn encoding(self) -> crate::capture::FrameEncoding {
        match self {
            Self::Ppm => crate::capture::FrameEncoding::Pnm16,
            Self::Png => crate::capture::FrameEncoding::Png16,
        }
    }
}
