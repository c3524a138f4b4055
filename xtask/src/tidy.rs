//! Invariants checked by a tool, not by memory (docs/ARCHITECTURE.md lists them):
//!
//! - every Rust source file starts with a `//!` module doc;
//! - `dipolar-core` depends on nothing but `libm` and `glam` without its defaults (no
//!   wgpu, aravis, rayon, serde, files).

use std::path::Path;

pub fn check(root: &Path) -> Result<(), String> {
    let mut problems = Vec::new();
    for dir in
        ["shared/src", "gpu/src", "camera/src", "camera/tests", "native/src", "web/src", "xtask/src", "tests"]
    {
        visit(&root.join(dir), &mut |path| {
            let text = std::fs::read_to_string(path).unwrap_or_default();
            let first = text.lines().find(|l| !l.trim().is_empty()).unwrap_or("");
            if !first.starts_with("//!") {
                problems.push(format!("{}: starts without a `//!` module doc", path.display()));
            }
        });
    }
    let manifest = std::fs::read_to_string(root.join("shared/Cargo.toml")).map_err(|e| e.to_string())?;
    let mut section = "";
    for line in manifest.lines() {
        let line = line.trim();
        if line.starts_with('[') {
            section = line;
        } else if section == "[dependencies]" && !line.is_empty() && !line.starts_with('#') {
            let name = line.split(['=', '.', ' ']).next().unwrap_or("");
            let no_std_glam = name == "glam" && line.contains("default-features = false");
            if name != "libm" && !no_std_glam {
                problems.push(format!(
                    "shared/Cargo.toml: dipolar-core must depend only on libm and glam (default-features = false), found '{name}'"
                ));
            }
        }
    }
    if problems.is_empty() { Ok(()) } else { Err(format!("tidy:\n  {}", problems.join("\n  "))) }
}

fn visit(dir: &Path, f: &mut dyn FnMut(&Path)) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    let mut entries: Vec<_> = entries.flatten().map(|e| e.path()).collect();
    entries.sort();
    for path in entries {
        if path.is_dir() {
            visit(&path, f);
        } else if path.extension().is_some_and(|e| e == "rs") {
            f(&path);
        }
    }
}
