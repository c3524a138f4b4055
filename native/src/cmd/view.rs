//! `dipolar view`: serves the web viewer and one face bundle on 127.0.0.1.

use anyhow::{Context, Result, bail};
use std::io::{BufRead, BufReader, Write};
use std::net::{TcpListener, TcpStream};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Open a fitted face in the browser: serves the viewer (www/) and the face's bundle
/// on 127.0.0.1 and prints the link to open. Ctrl-C stops it.
///
/// The viewer needs WebGPU (a current Chrome, Edge or Safari). Build it first with
/// `cargo xtask web` (wasm, in www/pkg/).
#[derive(clap::Args, Debug)]
#[command(after_help = "Examples:\n  \
    dipolar view target/demo/face            (then open the printed link)\n  \
    dipolar view face/face.glb --port 8080")]
pub struct Args {
    /// A face directory (with face.glb) or a .glb bundle.
    face: PathBuf,
    /// Port on 127.0.0.1 (0: any free port).
    #[arg(long, default_value_t = 8017)]
    port: u16,
    /// The viewer's site (default: this checkout's www/).
    #[arg(long)]
    www: Option<PathBuf>,
}

impl Args {
    /// Serve `face` with the built-in viewer on the default port.
    pub fn new(face: PathBuf) -> Args {
        Args { face, port: 8017, www: None }
    }
}

pub fn run(args: &Args) -> Result<ExitCode> {
    let bundle = if args.face.is_dir() { args.face.join("face.glb") } else { args.face.clone() };
    if !bundle.is_file() {
        bail!(
            "{}: no face bundle (give a face directory from `dipolar fit` or its face.glb)",
            bundle.display()
        );
    }
    let www = args.www.clone().unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../www"));
    if !www.join("index.html").is_file() {
        bail!("{}: no viewer site (give --www DIR)", www.display());
    }
    if !www.join("pkg/dipolar_web_bg.wasm").is_file() {
        bail!("{}: the viewer is not built; run `cargo xtask web`", www.join("pkg").display());
    }
    let listener = TcpListener::bind(("127.0.0.1", args.port)).with_context(|| {
        format!("127.0.0.1:{}: cannot listen (another server there? try --port 0)", args.port)
    })?;
    let port = listener.local_addr()?.port();
    outln!("http://127.0.0.1:{port}/?face=/face.glb");
    std::io::stdout().flush()?;
    for stream in listener.incoming().flatten() {
        let (www, bundle) = (www.clone(), bundle.clone());
        std::thread::spawn(move || {
            let _ = serve(stream, &www, &bundle);
        });
    }
    Ok(ExitCode::SUCCESS)
}

/// Answers one request (GET or HEAD of a file under `www`, or `/face.glb`).
fn serve(stream: TcpStream, www: &Path, bundle: &Path) -> std::io::Result<()> {
    // Requests are a line and headers: 16 KB is plenty, and bounds what a client can make us hold.
    let mut reader = BufReader::new(std::io::Read::take(stream.try_clone()?, 16 * 1024));
    let mut line = String::new();
    reader.read_line(&mut line)?;
    loop {
        let mut header = String::new();
        if reader.read_line(&mut header)? == 0 || header == "\r\n" || header == "\n" {
            break;
        }
    }
    let mut parts = line.split_whitespace();
    let (method, target) = (parts.next().unwrap_or(""), parts.next().unwrap_or(""));
    let path = target.split(['?', '#']).next().unwrap_or("/");
    let mut out = stream;
    if method != "GET" && method != "HEAD" {
        return respond(&mut out, "405 Method Not Allowed", "text/plain", b"GET or HEAD only\n", true);
    }
    let file = match resolve(path, www, bundle) {
        Some(f) => f,
        None => return respond(&mut out, "404 Not Found", "text/plain", b"not found\n", method == "GET"),
    };
    match std::fs::read(&file) {
        Ok(bytes) => respond(&mut out, "200 OK", content_type(&file), &bytes, method == "GET"),
        Err(_) => respond(&mut out, "404 Not Found", "text/plain", b"not found\n", method == "GET"),
    }
}

/// The file a request path names: `/face.glb`, or a file under `www` (no `..`, no
/// hidden names, no backslashes).
fn resolve(path: &str, www: &Path, bundle: &Path) -> Option<PathBuf> {
    if path == "/face.glb" {
        return Some(bundle.to_path_buf());
    }
    let relative = if path == "/" { "index.html" } else { path.strip_prefix('/')? };
    let ok = |part: &str| !part.is_empty() && !part.starts_with('.') && !part.contains(['\\', '%', ':']);
    if !relative.split('/').all(ok) {
        return None;
    }
    let file = www.join(relative);
    file.is_file().then_some(file)
}

fn content_type(file: &Path) -> &'static str {
    match file.extension().and_then(|e| e.to_str()).unwrap_or("") {
        "html" => "text/html; charset=utf-8",
        "js" => "text/javascript; charset=utf-8",
        "css" => "text/css; charset=utf-8",
        "wasm" => "application/wasm",
        "glb" => "model/gltf-binary",
        "json" => "application/json",
        "png" => "image/png",
        _ => "application/octet-stream",
    }
}

fn respond(
    out: &mut TcpStream,
    status: &str,
    kind: &str,
    body: &[u8],
    with_body: bool,
) -> std::io::Result<()> {
    write!(
        out,
        "HTTP/1.1 {status}\r\nContent-Type: {kind}\r\nContent-Length: {}\r\nCache-Control: no-store\r\n\
         X-Content-Type-Options: nosniff\r\nConnection: close\r\n\r\n",
        body.len()
    )?;
    if with_body {
        out.write_all(body)?;
    }
    out.flush()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_files_of_the_site_and_the_bundle_are_served() {
        let www = Path::new(env!("CARGO_MANIFEST_DIR")).join("../www");
        let bundle = Path::new("/tmp/face.glb");
        assert_eq!(resolve("/face.glb", &www, bundle).as_deref(), Some(bundle));
        assert_eq!(resolve("/", &www, bundle), Some(www.join("index.html")));
        assert_eq!(resolve("/main.js", &www, bundle), Some(www.join("main.js")));
        for hostile in [
            "/../Cargo.toml",
            "/%2e%2e/Cargo.toml",
            "/.git/config",
            "//etc/passwd",
            "/a\\..\\b",
            "/C:/x",
            "/nope.js",
        ] {
            assert_eq!(resolve(hostile, &www, bundle), None, "{hostile}");
        }
    }
}
