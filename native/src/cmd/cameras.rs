//! `dipolar cameras`: the GenICam cameras aravis finds, and the features capture uses.

use anyhow::Result;
use std::process::ExitCode;

/// List GenICam cameras (GigE Vision and USB3 Vision, through aravis): id, vendor,
/// model, address, and the features `dipolar capture` uses (pixel formats, region,
/// exposure and gain ranges, triggers).
#[derive(clap::Args, Debug)]
#[command(
    after_help = "Examples:\n  dipolar cameras\n  dipolar cameras --json\n  dipolar cameras --no-features"
)]
pub struct Args {
    /// JSON instead of text.
    #[arg(long)]
    json: bool,
    /// Only list (do not open each camera to read its features).
    #[arg(long)]
    no_features: bool,
}

pub fn run(args: &Args) -> Result<ExitCode> {
    let devices = dipolar_camera::devices();
    let mut out = Vec::new();
    for d in &devices {
        let features = if args.no_features {
            Ok(Vec::new())
        } else {
            dipolar_camera::Camera::open(Some(&d.id)).map(|c| c.features()).map_err(|e| e.to_string())
        };
        out.push((d, features));
    }
    if args.json {
        let list: Vec<serde_json::Value> = out
            .iter()
            .map(|(d, f)| {
                let features = match f {
                    Ok(f) => serde_json::Value::Object(
                        f.iter().map(|(k, v)| (k.clone(), serde_json::Value::String(v.clone()))).collect(),
                    ),
                    Err(e) => serde_json::json!({ "error": e }),
                };
                serde_json::json!({
                    "id": d.id, "vendor": d.vendor, "model": d.model, "address": d.address,
                    "protocol": d.protocol, "physical_id": d.physical_id, "features": features,
                })
            })
            .collect();
        outln!("{}", serde_json::to_string_pretty(&list)?);
        return Ok(ExitCode::SUCCESS);
    }
    if devices.is_empty() {
        eprintln!(
            "no GenICam camera found (GigE Vision: same subnet and interface up; USB3 Vision: udev permissions)"
        );
        return Ok(ExitCode::SUCCESS);
    }
    for (d, features) in out {
        outln!("{}  {} {}  {} ({})", d.id, d.vendor, d.model, d.address, d.protocol);
        match features {
            Ok(f) => {
                for (name, value) in f {
                    outln!("    {name:28} {value}");
                }
            }
            Err(e) => outln!("    cannot open: {e}"),
        }
    }
    Ok(ExitCode::SUCCESS)
}
