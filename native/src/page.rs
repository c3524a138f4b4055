//! The web viewer's page as `dipolar view` serves it and `dipolar site` copies it: the
//! files embedded in the binary when it was built (`build.rs`, after `cargo xtask web`),
//! or a directory given with `--www` (a viewer being worked on).

use anyhow::{Context, Result, bail};
use std::path::{Path, PathBuf};

mod embedded {
    include!(concat!(env!("OUT_DIR"), "/page.rs"));
}

use crate::page_files::{WASM, page_files};

/// Where the viewer's files come from.
#[derive(Debug, Clone)]
pub enum Page {
    /// Built into this binary.
    Embedded,
    /// A directory laid out as `www/` (index.html, scripts, pkg/).
    Dir(PathBuf),
}

/// One of the page's files.
pub enum File {
    Embedded(&'static [u8]),
    /// A file on disk and its length, bytes.
    Disk(std::fs::File, u64),
}

impl File {
    /// Its length, bytes.
    pub fn len(&self) -> u64 {
        match self {
            Self::Embedded(bytes) => bytes.len() as u64,
            Self::Disk(_, len) => *len,
        }
    }
}

impl Page {
    /// `www` if given (checked to hold a built viewer), else the embedded page; an error
    /// that says what to do when neither has one.
    pub fn choose(www: Option<&Path>) -> Result<Page> {
        match www {
            Some(dir) => {
                if !dir.join("index.html").is_file() {
                    bail!("{}: no viewer site (an index.html and pkg/, as in www/)", dir.display());
                }
                if !dir.join(WASM).is_file() {
                    bail!("{}: the viewer is not built; run `cargo xtask web`", dir.join("pkg").display());
                }
                Ok(Page::Dir(dir.to_path_buf()))
            }
            None if embedded::FILES.iter().any(|(name, _)| *name == WASM) => Ok(Page::Embedded),
            None => bail!(
                "this dipolar was built without the web viewer: run `cargo xtask web`, then build \
                 dipolar again (it embeds www/), or give --www DIR"
            ),
        }
    }

    /// The file at `relative` (a path under the page, `/`-separated, already checked to
    /// name no parent or hidden folder), if the page has it.
    pub fn open(&self, relative: &str) -> Option<File> {
        match self {
            Page::Embedded => {
                embedded::FILES.iter().find(|(name, _)| *name == relative).map(|(_, b)| File::Embedded(b))
            }
            Page::Dir(dir) => {
                let path = dir.join(relative);
                let file = std::fs::File::open(&path).ok()?;
                let meta = file.metadata().ok()?;
                meta.is_file().then(|| File::Disk(file, meta.len()))
            }
        }
    }

    /// Every file a static copy of the page needs, by path under it: the HTML, scripts
    /// and style sheets at its top (the viewer's modules import each other by relative
    /// path) and `pkg/`, with their bytes.
    pub fn files(&self) -> Result<Vec<(String, Vec<u8>)>> {
        match self {
            Page::Embedded => Ok(embedded::FILES.iter().map(|(n, b)| (n.to_string(), b.to_vec())).collect()),
            Page::Dir(dir) => page_files(dir)
                .with_context(|| format!("reading {}", dir.display()))?
                .into_iter()
                .map(|(name, path)| {
                    let bytes =
                        std::fs::read(&path).with_context(|| format!("reading {}", path.display()))?;
                    Ok((name, bytes))
                })
                .collect(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_directory_without_a_built_viewer_is_refused_with_what_to_do() {
        let empty = std::env::temp_dir().join(format!("dipolar-page-{}", std::process::id()));
        std::fs::create_dir_all(&empty).unwrap();
        let e = Page::choose(Some(&empty)).unwrap_err().to_string();
        assert!(e.contains("no viewer site"), "{e}");
        let _ = std::fs::remove_dir_all(&empty);
        let www = Path::new(env!("CARGO_MANIFEST_DIR")).join("../www");
        if www.join(WASM).is_file() {
            let page = Page::choose(Some(&www)).unwrap();
            let files = page.files().unwrap();
            assert!(files.iter().any(|(n, _)| n == "index.html") && files.iter().any(|(n, _)| n == WASM));
            assert!(files.iter().all(|(n, _)| !n.starts_with('.') && !n.contains("..")));
            assert_eq!(
                page.open("index.html").map(|f| f.len()),
                Some(std::fs::metadata(www.join("index.html")).unwrap().len())
            );
            assert!(page.open("nope.js").is_none());
        }
    }
}
