//! Entry points for the fuzz targets (`fuzz/`, `cargo xtask fuzz`, docs/robustness.md):
//! each takes untrusted bytes the way its command does and says whether they were
//! accepted. Not an API; a panic, hang or abort in any of them is a bug.

use crate::cmd::fit_profiles::{Tables, fit_line};
use dipolar_core::{FitOptions, StripePattern};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// A scene file's text, as `dipolar scene` and `simulate` parse it.
pub fn scene(text: &str) -> bool {
    crate::scene::parse(text, Path::new("fuzz/scene.toml")).is_ok()
}

/// A light rig's text, as `dipolar render --lights` parses it.
pub fn lights(text: &str) -> bool {
    crate::render::rig::parse(text, Path::new("fuzz/lights.toml")).is_ok()
}

/// A capture manifest's bytes, validated as `dipolar check` does (written into a scratch
/// directory of this process, whose frames do not exist).
pub fn manifest(bytes: &[u8]) -> bool {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    let dir = DIR.get_or_init(|| {
        let d = std::env::temp_dir().join(format!("dipolar-fuzz-manifest-{}", std::process::id()));
        let _ = std::fs::create_dir_all(&d);
        d
    });
    crate::files::write_atomic(&dir.join(crate::capture::MANIFEST), bytes).is_ok()
        && crate::capture::validate(dir).is_ok()
}

/// A PPM frame's bytes, decoded as the fit reads `pnm16` frames (the whole decode; the
/// run reader shares its header checks and sample conversion).
pub fn ppm_frame(bytes: &[u8]) -> bool {
    crate::imageio::ppm::decode(bytes).is_ok()
}

static TABLES: OnceLock<Tables> = OnceLock::new();

/// Builds what [`profile_line`] fits against (seconds under coverage instrumentation:
/// call it before timing inputs).
pub fn prepare_profile_line() {
    profile_tables();
}

/// One `dipolar fit-profiles` input line, fitted against the default stripes' tables
/// (built once).
pub fn profile_line(text: &str) -> bool {
    matches!(fit_line(text, profile_tables(), &FitOptions::default()), Ok(Ok(_)))
}

fn profile_tables() -> &'static Tables {
    TABLES.get_or_init(|| {
        let stripes = StripePattern::new(8, 32, dipolar_core::Orientation::Vertical).expect("valid");
        let model = dipolar_core::Model::Dipole;
        Tables {
            channels: crate::tables::build_channels(stripes, 1.3, model).expect("default tables"),
            all: OnceLock::new(),
            stripes,
            eta: 1.3,
            model,
        }
    })
}
