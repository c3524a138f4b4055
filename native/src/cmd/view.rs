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
    /// Address to listen on. The default, 127.0.0.1, serves this machine only; another
    /// (0.0.0.0: every interface) serves the network, deliberately.
    #[arg(long, default_value = "127.0.0.1")]
    host: std::net::IpAddr,
    /// Let viewers on other sites load the bundle (`Access-Control-Allow-Origin: *` on
    /// `/face.glb` only), to share it by a link to another viewer.
    #[arg(long)]
    share: bool,
}

impl Args {
    /// Serve `face` with the built-in viewer on the default port.
    #[cfg_attr(
        not(feature = "camera"),
        expect(dead_code, reason = "`dipolar scan` serves the face; it needs the `camera` feature")
    )]
    pub fn new(face: PathBuf) -> Args {
        Args { face, port: 8017, www: None, host: std::net::Ipv4Addr::LOCALHOST.into(), share: false }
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
    let listener = TcpListener::bind((args.host, args.port)).with_context(|| {
        format!("{}:{}: cannot listen (another server there? try --port 0)", args.host, args.port)
    })?;
    if !args.host.is_loopback() {
        eprintln!("serving {} to the network on {} (not only this machine)", bundle.display(), args.host);
    }
    let port = listener.local_addr()?.port();
    let shown = if args.host.is_unspecified() { "127.0.0.1".to_string() } else { args.host.to_string() };
    outln!("http://{shown}:{port}/?face=/face.glb");
    std::io::stdout().flush()?;
    let share = args.share;
    for stream in listener.incoming().flatten() {
        let (www, bundle) = (www.clone(), bundle.clone());
        std::thread::spawn(move || {
            let _ = serve(stream, &www, &bundle, share);
        });
    }
    Ok(ExitCode::SUCCESS)
}

/// Answers one request (GET or HEAD of a file under `www`, or `/face.glb`, which other
/// origins may read when `share`).
fn serve(stream: TcpStream, www: &Path, bundle: &Path, share: bool) -> std::io::Result<()> {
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
        return respond(&mut out, "405 Method Not Allowed", "text/plain", b"GET or HEAD only\n", true, false);
    }
    let file = match resolve(path, www, bundle) {
        Some(f) => f,
        None => {
            return respond(&mut out, "404 Not Found", "text/plain", b"not found\n", method == "GET", false);
        }
    };
    let cors = share && path == "/face.glb";
    match std::fs::read(&file) {
        Ok(bytes) => respond(&mut out, "200 OK", content_type(&file), &bytes, method == "GET", cors),
        Err(_) => respond(&mut out, "404 Not Found", "text/plain", b"not found\n", method == "GET", false),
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
    cors: bool,
) -> std::io::Result<()> {
    let cors = if cors { "Access-Control-Allow-Origin: *\r\n" } else { "" };
    write!(
        out,
        "HTTP/1.1 {status}\r\nContent-Type: {kind}\r\nContent-Length: {}\r\nCache-Control: no-store\r\n\
         X-Content-Type-Options: nosniff\r\n{cors}Connection: close\r\n\r\n",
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

    /// The response headers to `GET path` from a server with `share`.
    fn headers(path: &str, share: bool) -> String {
        use std::io::Read;
        let www = Path::new(env!("CARGO_MANIFEST_DIR")).join("../www");
        let bundle = std::env::temp_dir().join(format!("dipolar-view-{}.glb", std::process::id()));
        std::fs::write(&bundle, b"glTF").unwrap();
        let listener = TcpListener::bind(("127.0.0.1", 0)).unwrap();
        let address = listener.local_addr().unwrap();
        let server = std::thread::spawn(move || {
            let (stream, _) = listener.accept().unwrap();
            serve(stream, &www, &bundle, share).unwrap();
        });
        let mut client = TcpStream::connect(address).unwrap();
        write!(client, "GET {path} HTTP/1.1\r\nHost: x\r\n\r\n").unwrap();
        let mut response = String::new();
        client.read_to_string(&mut response).unwrap();
        server.join().unwrap();
        response.split("\r\n\r\n").next().unwrap().to_string()
    }

    #[test]
    fn content_types_and_cors_only_when_sharing_the_bundle() {
        let plain = headers("/face.glb", false);
        assert!(plain.contains("Content-Type: model/gltf-binary"), "{plain}");
        assert!(!plain.contains("Access-Control"), "{plain}");
        let shared = headers("/face.glb", true);
        assert!(shared.contains("Access-Control-Allow-Origin: *"), "{shared}");
        let page = headers("/index.html", true);
        assert!(page.contains("text/html") && !page.contains("Access-Control"), "{page}");
        assert!(headers("/main.js", false).contains("text/javascript"));
        assert!(headers("/../Cargo.toml", true).starts_with("HTTP/1.1 404"));
    }
}
