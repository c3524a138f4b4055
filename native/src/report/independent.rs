//! Report section: captures rendered by an independent renderer (Mitsuba 3's volumetric
//! path tracer, `tools/independent/render_capture.py`), fitted, against the media the
//! renderer was given. Our own simulator shares the fit's assumptions; this does not.
//! Skipped, with a line saying why, where the renderer is not installed.

use super::Report;
use crate::fit::fit_capture;
use crate::fit::pixels::{Compensation, Reason};
use crate::imageio::read_exr;
use crate::model::{ModelKind, resolve};
use anyhow::{Context, Result, bail};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

/// The renderer's cases (`render_capture.py --list`) the report fits, and the samples
/// per pixel of their stripe frames.
const CASES: [(&str, u32); 6] = [
    ("plane0-skin1", 256),
    ("plane0-skin1", 1024),
    ("plane30-skin1", 256),
    ("plane45-skin2", 256),
    ("sphere80-skin1", 256),
    ("sphere40-skin2", 256),
];

/// The renderer's directory (its script and virtual environment) in this checkout.
fn tools() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../tools/independent")
}

/// Renders `case` into `out`; returns the seconds it took.
fn render(case: &str, spp: u32, out: &Path) -> Result<f64> {
    let started = Instant::now();
    let _ = std::fs::remove_dir_all(out);
    let o = Command::new(tools().join(".venv/bin/python"))
        .arg(tools().join("render_capture.py"))
        .arg(case)
        .arg("--out")
        .arg(out)
        .args(["--spp", &spp.to_string()])
        .output()
        .context("running the independent renderer")?;
    if !o.status.success() {
        bail!("render_capture.py {case}: {}", String::from_utf8_lossy(&o.stderr));
    }
    Ok(started.elapsed().as_secs_f64())
}

/// A rendered capture's ground truth: where the medium is seen, and its `ld`,
/// `sigma_a` and `sigma_s'` per channel (R, G, B) and pixel.
struct Truth {
    mask: Vec<f32>,
    values: [[Vec<f32>; 3]; 3],
}

impl Truth {
    fn read(capture: &Path) -> Result<Self> {
        let map = |name: &str| read_exr(&capture.join(format!("truth/{name}.exr")));
        let channel = |image: &crate::imageio::FloatImage, c: &str| {
            image.channel(c).map(<[f32]>::to_vec).with_context(|| format!("truth map: no channel {c}"))
        };
        let mask = channel(&map("mask")?, "Y")?;
        let mut values: [[Vec<f32>; 3]; 3] = Default::default();
        for (q, name) in ["ld", "sigma_a", "sigma_s_prime"].iter().enumerate() {
            let image = map(name)?;
            for (c, name) in ["R", "G", "B"].iter().enumerate() {
                values[q][c] = channel(&image, name)?;
            }
        }
        Ok(Self { mask, values })
    }

    /// Median over fitted skin pixels of `fitted / truth - 1` per channel, for `ld`,
    /// `sigma_a` and `sigma_s'`: the fit's bias (the renderer's noise scatters pixels
    /// around it).
    fn biases(&self, face: &crate::fit::Face) -> [[f64; 3]; 3] {
        [0, 1, 2].map(|q| {
            [0, 1, 2].map(|c| {
                let mut e: Vec<f64> = (0..face.mask.len())
                    .filter(|&i| face.mask[i] == Reason::Fitted && self.mask[i] == 1.0)
                    .map(|i| {
                        let f = &face.fits[i];
                        let got = [f.ld_mm, f.sigma_a, f.sigma_s_prime][q][c];
                        f64::from(got) / f64::from(self.values[q][c][i]) - 1.0
                    })
                    .collect();
                e.sort_by(f64::total_cmp);
                e.get(e.len() / 2).copied().unwrap_or(f64::NAN)
            })
        })
    }
}

/// Median over fitted pixels of the indirect light the fit removed, as a fraction of
/// the pixel's mean stripe reading (`rd w / P` in the fit's units), per channel: what
/// the per-pixel offset took where the renderer put no inter-reflection.
fn indirect_share(face: &crate::fit::Face) -> [f64; 3] {
    let p = &face.manifest.patterns;
    let lit = f64::from(p.stripe_width) / f64::from(p.stripe_width + p.stripe_gap);
    [0, 1, 2].map(|c| {
        let mut v: Vec<f64> = (0..face.mask.len())
            .filter(|&i| face.mask[i] == Reason::Fitted)
            .map(|i| f64::from(face.fits[i].indirect[c]) / (f64::from(face.fits[i].rd[c]) * lit))
            .filter(|v| v.is_finite())
            .collect();
        v.sort_by(f64::total_cmp);
        v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
    })
}

fn signed(v: [f64; 3]) -> String {
    let one = |x: f64| if x.is_finite() { format!("{:+.1}", 100.0 * x) } else { "-".into() };
    format!("{} / {} / {} %", one(v[0]), one(v[1]), one(v[2]))
}

pub fn independent_renderer(r: &mut Report, quick: bool) -> Result<()> {
    let _ = writeln!(
        r.md,
        "\n## An independent renderer: Mitsuba 3's path tracer\n\n\
         Captures rendered by a renderer no one here wrote: Mitsuba 3's volumetric path \
         tracer (`volpath`, `scalar_rgb`) lights a homogeneous medium (isotropic phase, \
         `sigma_s = sigma_s'`) through an index-matched `null` boundary (eta 1.0: Mitsuba \
         cannot connect its delta `projector` emitter through a refracting one) with the \
         pattern sequence, a pinhole camera records it, and `tools/independent/render_capture.py` \
         writes a `dipolar-capture/3` directory from the documents alone (docs/capture-format.md, \
         docs/pattern-sequence.md): the projector on the axis at 600 mm (1024 x 768, 20 deg), \
         the camera 80 mm beside it (0.66 mm per pixel, 3.2 projector pixels across the \
         stripes), stripes of 8 in 40 pixels. Each capture is fitted with `--eta 1.0`; the \
         table gives the median over fitted pixels of fitted / true - 1 (R / G / B), so the \
         renderer's own noise, which scatters pixels, shows as spread, not here, except where \
         it biases the fit (red: compare the 256 and 1024 samples rows). Variants: the \
         Monte Carlo tables toward the camera over each pixel's area (the default), as a \
         point at the pixel's centre (`--point-pixels`), the exitance (`--exitance`), and \
         the dipole; and the default's indirect light pooled over 5 mm of skin \
         (`--indirect-pool-mm 5`) or not removed (`--no-indirect`). The renderer puts no \
         inter-reflection in these scenes, so the indirect light the fit removes (its median \
         share of the mean stripe reading) is model error or noise absorbed by the offset.\n"
    );
    let python = tools().join(".venv/bin/python");
    if !python.is_file() {
        let _ = writeln!(r.md, "Not run: the renderer is not installed (`cargo xtask setup` installs it).");
        return Ok(());
    }
    let _ = writeln!(
        r.md,
        "| case | samples per pixel | render | variant | ld | sigma_a | sigma_s' | indirect removed | fitted pixels |\n\
         |---|---|---|---|---|---|---|---|---|"
    );
    let mc = resolve(ModelKind::Mc, 1.0, &())?;
    let point = Compensation { pixel_area: false, ..Compensation::default() };
    let exitance = Compensation { view: false, ..Compensation::default() };
    let pooled = Compensation { indirect_pool_mm: 5.0, ..Compensation::default() };
    let no_indirect = Compensation {
        options: dipolar_core::FitOptions { indirect: dipolar_core::Indirect::Off, ..Default::default() },
        ..Compensation::default()
    };
    let variants: [(&str, dipolar_core::Model, Compensation); 6] = [
        ("Monte Carlo toward the camera, over the pixel", mc, Compensation::default()),
        ("the same, indirect light pooled over 5 mm", mc, pooled),
        ("the same, no indirect light removed", mc, no_indirect),
        ("the same as points", mc, point),
        ("Monte Carlo exitance", mc, exitance),
        ("dipole", dipolar_core::Model::Dipole, Compensation::default()),
    ];
    let cases: &[(&str, u32)] = if quick { &[("plane0-skin1", 32)] } else { &CASES };
    for &(case, spp) in cases {
        eprintln!("report: independent renderer, {case} at {spp} samples per pixel");
        let capture =
            std::env::temp_dir().join(format!("dipolar-report-mitsuba-{}-{case}", std::process::id()));
        let seconds = render(case, spp, &capture)?;
        let truth = Truth::read(&capture)?;
        for (name, model, compensation) in &variants {
            let face = fit_capture(&capture, 1.0, *model, compensation, &())?;
            let b = truth.biases(&face);
            let fitted = face.mask.iter().filter(|&&m| m == Reason::Fitted).count();
            let _ = writeln!(
                r.md,
                "| {case} | {spp} | {seconds:.0} s | {name} | {} | {} | {} | {} | {fitted} of {} |",
                signed(b[0]),
                signed(b[1]),
                signed(b[2]),
                signed(indirect_share(&face)),
                face.mask.len()
            );
        }
        let _ = std::fs::remove_dir_all(&capture);
    }
    Ok(())
}
