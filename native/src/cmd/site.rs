//! `dipolar site`: a self-contained static folder (viewer + bundles + an index of faces).

use crate::files::write_atomic;
use anyhow::{Context, Result};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Write a static site any web host can serve: the viewer (the copy built into this
/// binary, or --www), each face's self-contained bundle under faces/, and faces.html,
/// an index linking each face in the viewer. Upload the folder; share
/// `https://HOST/PATH/index.html?face=faces/NAME.glb`.
///
/// Bundles on another host than the viewer must be served with an
/// `Access-Control-Allow-Origin` header (e.g. `*`) so the browser may fetch them.
#[derive(clap::Args, Debug)]
#[command(after_help = "Examples:\n  \
    dipolar site target/demo/face --out site && (cd site && python3 -m http.server 8000)\n  \
    dipolar site alice/face bob/face.glb --out site")]
pub struct Args {
    /// Face directories (with face.glb) or .glb bundles.
    #[arg(required = true)]
    faces: Vec<PathBuf>,
    /// The folder to write (replaced whole if it exists).
    #[arg(long)]
    out: PathBuf,
    /// Copy the viewer from this directory (laid out as www/, with pkg/ built) instead of
    /// the copy built into this binary.
    #[arg(long)]
    www: Option<PathBuf>,
}

/// A file name for a face: its directory's (or file's) name, letters, digits, `-`, `_`.
fn face_name(path: &Path) -> String {
    let base = if path.is_dir() { path.file_name() } else { path.file_stem() };
    let name: String = base
        .and_then(|n| n.to_str())
        .unwrap_or("face")
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() || c == '-' || c == '_' { c } else { '-' })
        .collect();
    if name.trim_matches('-').is_empty() { "face".into() } else { name }
}

pub fn run(args: &Args) -> Result<ExitCode> {
    let page = crate::page::Page::choose(args.www.as_deref())?;
    let name = args.out.file_name().and_then(|n| n.to_str()).context("--out has no folder name")?;
    let staging = args.out.with_file_name(format!(".{name}.partial-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&staging);
    let result = (|| -> Result<Vec<String>> {
        std::fs::create_dir_all(staging.join("pkg")).context("creating the site folder")?;
        std::fs::create_dir_all(staging.join("faces"))?;
        for (relative, bytes) in page.files()? {
            write_atomic(&staging.join(&relative), &bytes)?;
        }
        let mut names = Vec::new();
        for face in &args.faces {
            let bundle = if face.is_dir() { face.join("face.glb") } else { face.clone() };
            let bytes = std::fs::read(&bundle).with_context(|| {
                format!("{}: no face bundle (give a face directory or its face.glb)", bundle.display())
            })?;
            crate::render::check_bundle(&bytes).with_context(|| bundle.display().to_string())?;
            let mut n = face_name(face);
            while names.contains(&n) {
                n.push('_');
            }
            write_atomic(&staging.join("faces").join(format!("{n}.glb")), &bytes)?;
            names.push(n);
        }
        let items: String = names
            .iter()
            .map(|n| format!("  <li><a href=\"index.html?face=faces/{n}.glb\">{n}</a></li>\n"))
            .collect();
        let index = format!(
            "<!doctype html>\n<html lang=\"en\">\n<head><meta charset=\"utf-8\"><title>Dipolar faces</title>\
             <link rel=\"stylesheet\" href=\"style.css\"></head>\n<body>\n<h1>Faces</h1>\n<ul>\n{items}</ul>\n</body>\n</html>\n"
        );
        write_atomic(&staging.join("faces.html"), index.as_bytes())?;
        Ok(names)
    })();
    let names = match result {
        Ok(n) => n,
        Err(e) => {
            let _ = std::fs::remove_dir_all(&staging);
            return Err(e);
        }
    };
    if args.out.exists() {
        std::fs::remove_dir_all(&args.out).with_context(|| format!("replacing {}", args.out.display()))?;
    }
    std::fs::rename(&staging, &args.out)
        .with_context(|| format!("moving the site into {}", args.out.display()))?;
    outln!("{}: the viewer and {} face(s); open faces.html", args.out.display(), names.len());
    for n in &names {
        outln!("  index.html?face=faces/{n}.glb");
    }
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn face_names_are_safe_in_urls_and_html() {
        assert_eq!(face_name(Path::new("/x/alice.glb")), "alice");
        assert_eq!(face_name(Path::new("/x/<script>.glb")), "-script-");
        assert_eq!(face_name(Path::new("/x/\"&'.glb")), "face");
    }
}
