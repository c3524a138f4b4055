//! Which files of a viewer's directory (laid out as `www/`) make the page: one rule
//! for what `build.rs` embeds and what `dipolar view --www` and `dipolar site` read.

use std::path::{Path, PathBuf};

/// The viewer's wasm, by which a page is known to be built.
pub const WASM: &str = "pkg/dipolar_web_bg.wasm";

/// The page's files under `dir`, by `/`-separated path, sorted: the HTML, scripts and
/// style sheets at its top (the viewer's modules import each other by relative path)
/// and every file of `pkg/`; hidden names left out.
pub fn page_files(dir: &Path) -> std::io::Result<Vec<(String, PathBuf)>> {
    let mut files = Vec::new();
    for folder in ["", "pkg/"] {
        for entry in std::fs::read_dir(dir.join(folder))? {
            let entry = entry?;
            let (path, name) = (entry.path(), entry.file_name().to_string_lossy().into_owned());
            let kind = path.extension().and_then(|e| e.to_str()).unwrap_or("");
            let wanted = !folder.is_empty() || matches!(kind, "html" | "js" | "css");
            if entry.file_type()?.is_file() && !name.starts_with('.') && wanted {
                files.push((format!("{folder}{name}"), path));
            }
        }
    }
    files.sort();
    Ok(files)
}
