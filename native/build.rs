//! Embeds the web viewer in the `dipolar` binary (`src/page.rs`): the page at the top of
//! `www/` and `www/pkg/` as `cargo xtask web` built it (`src/page_files.rs` says which
//! files), so that an installed `dipolar view` and `dipolar site` need no source
//! checkout. Without a built viewer (no `www/pkg/dipolar_web_bg.wasm`) nothing is
//! embedded, and those commands ask for `cargo xtask web` or `--www DIR`; building the
//! viewer makes cargo run this again (it watches `www/`).

#[path = "src/page_files.rs"]
mod page_files;

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

#[expect(clippy::disallowed_macros, reason = "a build script speaks to cargo on standard output")]
fn main() {
    let www = Path::new(env!("CARGO_MANIFEST_DIR")).join("../www");
    println!("cargo:rerun-if-changed={}", www.display());
    println!("cargo:rerun-if-changed={}", www.join("pkg").display());
    let files = if www.join(page_files::WASM).is_file() {
        page_files::page_files(&www).expect("reading www/")
    } else {
        Vec::new()
    };
    let mut code =
        String::from("/// The viewer's files, by path under `www/` (none when it was not built).\n");
    code.push_str("pub static FILES: &[(&str, &[u8])] = &[\n");
    for (name, path) in &files {
        let path = path.canonicalize().unwrap_or_else(|_| path.clone());
        let _ = writeln!(code, "    ({name:?}, include_bytes!({path:?})),");
    }
    code.push_str("];\n");
    let out = PathBuf::from(std::env::var_os("OUT_DIR").expect("cargo sets OUT_DIR")).join("page.rs");
    #[expect(clippy::disallowed_methods, reason = "a build script's generated source under OUT_DIR")]
    std::fs::write(out, code).expect("writing the embedded page's index");
}
