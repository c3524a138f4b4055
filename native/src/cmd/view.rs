//! `dipolar view`: serves the web viewer and one face bundle on 127.0.0.1 (tiny_http):
//! files streamed from disk or from the page embedded in the binary (`crate::page`),
//! `Range` requests answered, at most `--workers` responses at a time (the rest wait
//! their turn; none is refused for it).

use crate::page::{self, Page};
use anyhow::{Result, bail};
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;

/// Open a fitted face in the browser: serves the viewer and the face's bundle on
/// 127.0.0.1 and prints the link to open. Ctrl-C stops it.
///
/// The viewer needs WebGPU (a current Chrome, Edge or Safari). It is built into this
/// binary when `cargo xtask web` ran before dipolar was built; --www serves another copy.
/// Files are streamed from disk (a large bundle is never held in memory) and `Range`
/// requests are answered, so downloads resume.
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
    /// Serve the viewer from this directory (laid out as www/, with pkg/ built) instead
    /// of the copy built into this binary.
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
    /// Responses sent at a time: the memory and the disk reads stay bounded however many
    /// viewers connect; further requests wait for a free worker.
    #[arg(long, default_value_t = 16, value_parser = clap::value_parser!(u16).range(1..=1024))]
    workers: u16,
}

impl Args {
    /// Serve `face` with the built-in viewer on the default port.
    #[cfg_attr(
        not(feature = "camera"),
        expect(dead_code, reason = "`dipolar scan` serves the face; it needs the `camera` feature")
    )]
    pub fn new(face: PathBuf) -> Args {
        Args {
            face,
            port: 8017,
            www: None,
            host: std::net::Ipv4Addr::LOCALHOST.into(),
            share: false,
            workers: 16,
        }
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
    let page = Page::choose(args.www.as_deref())?;
    let server = tiny_http::Server::http((args.host, args.port)).map_err(|e| {
        anyhow::anyhow!(
            "{}:{}: cannot listen ({e}; another server there? try --port 0)",
            args.host,
            args.port
        )
    })?;
    if !args.host.is_loopback() {
        eprintln!("serving {} to the network on {} (not only this machine)", bundle.display(), args.host);
    }
    let port = server.server_addr().to_ip().map_or(args.port, |a| a.port());
    let shown = if args.host.is_unspecified() { "127.0.0.1".to_string() } else { args.host.to_string() };
    outln!("http://{shown}:{port}/?face=/face.glb");
    std::io::stdout().flush()?;
    let site = Arc::new(Site { page, bundle, share: args.share });
    for worker in serve(Arc::new(server), site, usize::from(args.workers)) {
        let _ = worker.join();
    }
    Ok(ExitCode::SUCCESS)
}

/// What the server serves.
struct Site {
    page: Page,
    bundle: PathBuf,
    /// Other origins may read the bundle.
    share: bool,
}

/// `workers` threads answering `server`'s requests, one response each at a time, until
/// the server is unblocked.
fn serve(
    server: Arc<tiny_http::Server>,
    site: Arc<Site>,
    workers: usize,
) -> Vec<std::thread::JoinHandle<()>> {
    (0..workers.max(1))
        .map(|_| {
            let (server, site) = (Arc::clone(&server), Arc::clone(&site));
            std::thread::spawn(move || {
                while let Ok(request) = server.recv() {
                    // A client that went away mid-response is no error of ours.
                    let _ = answer(request, &site);
                }
            })
        })
        .collect()
}

/// A body to send: a file's bytes `start..start + len`.
struct Body {
    reader: Box<dyn Read + Send>,
    len: u64,
}

/// Opens what `path` names: `/face.glb`, or a file of the page.
fn open(path: &str, site: &Site) -> Option<(page::File, &'static str)> {
    if path == "/face.glb" {
        let file = std::fs::File::open(&site.bundle).ok()?;
        let len = file.metadata().ok()?.len();
        return Some((page::File::Disk(file, len), "model/gltf-binary"));
    }
    let relative = resolve(path)?;
    let kind = content_type(Path::new(relative));
    site.page.open(relative).map(|f| (f, kind))
}

/// Answers one request: GET or HEAD of the bundle or a file of the page, whole or the
/// one byte range it asks for.
fn answer(request: tiny_http::Request, site: &Site) -> std::io::Result<()> {
    use tiny_http::Method;
    let path = request.url().split(['?', '#']).next().unwrap_or("/").to_string();
    if !matches!(request.method(), Method::Get | Method::Head) {
        let response = text(405, "GET or HEAD only\n").with_header(header("Allow", "GET, HEAD"));
        return request.respond(response);
    }
    let Some((file, kind)) = open(&path, site) else {
        return request.respond(text(404, "not found\n"));
    };
    let cors = site.share && path == "/face.glb";
    let total = file.len();
    let range =
        request.headers().iter().find(|h| h.field.equiv("Range")).map(|h| h.value.as_str().to_string());
    let (status, start, len) = match range.as_deref().map(|r| byte_range(r, total)) {
        None | Some(Range::Ignored) => (200, 0, total),
        Some(Range::Bytes(start, end)) => (206, start, end - start + 1),
        Some(Range::Unsatisfiable) => {
            let response = text(416, "range not satisfiable\n")
                .with_header(header("Content-Range", &format!("bytes */{total}")));
            return request.respond(response);
        }
    };
    let body = match body(file, start, len) {
        Ok(b) => b,
        Err(_) => return request.respond(text(404, "not found\n")),
    };
    let mut headers = vec![
        header("Content-Type", kind),
        header("Cache-Control", "no-store"),
        header("X-Content-Type-Options", "nosniff"),
        header("Accept-Ranges", "bytes"),
    ];
    if status == 206 {
        headers.push(header("Content-Range", &format!("bytes {start}-{}/{total}", start + len - 1)));
    }
    if cors {
        headers.push(header("Access-Control-Allow-Origin", "*"));
        headers.push(header("Access-Control-Expose-Headers", "Content-Length, Content-Range, Accept-Ranges"));
    }
    let length = usize::try_from(body.len).ok();
    // A Content-Length whatever the size (tiny_http would chunk bodies over 32 KiB): the
    // viewer's progress and a download's resumption need the length.
    let response =
        tiny_http::Response::new(tiny_http::StatusCode(status), headers, body.reader, length, None)
            .with_chunked_threshold(usize::MAX);
    request.respond(response)
}

/// The bytes `start..start + len` of `file`, streamed.
fn body(file: page::File, start: u64, len: u64) -> std::io::Result<Body> {
    Ok(match file {
        page::File::Embedded(bytes) => {
            let slice = &bytes[start as usize..(start + len) as usize];
            Body { reader: Box::new(std::io::Cursor::new(slice)), len }
        }
        page::File::Disk(mut file, _) => {
            file.seek(SeekFrom::Start(start))?;
            Body { reader: Box::new(std::io::BufReader::with_capacity(1 << 16, file).take(len)), len }
        }
    })
}

fn header(field: &str, value: &str) -> tiny_http::Header {
    tiny_http::Header::from_bytes(field.as_bytes(), value.as_bytes()).expect("ASCII header names and values")
}

/// A short plain-text answer.
fn text(status: u16, body: &str) -> tiny_http::Response<std::io::Cursor<Vec<u8>>> {
    tiny_http::Response::from_string(body)
        .with_status_code(status)
        .with_header(header("Content-Type", "text/plain; charset=utf-8"))
}

/// What a `Range` header asks of a body of `total` bytes.
#[derive(Debug, PartialEq, Eq)]
enum Range {
    /// The inclusive byte range `first..=last`.
    Bytes(u64, u64),
    /// No single byte range (several, another unit, malformed): the whole body is sent,
    /// as RFC 9110 allows.
    Ignored,
    /// A range wholly past the end: 416.
    Unsatisfiable,
}

/// Parses `bytes=A-B`, `bytes=A-` and `bytes=-N` (the last N bytes) against `total`.
fn byte_range(value: &str, total: u64) -> Range {
    let Some(spec) = value.trim().strip_prefix("bytes=") else { return Range::Ignored };
    if spec.contains(',') {
        return Range::Ignored;
    }
    let Some((a, b)) = spec.trim().split_once('-') else { return Range::Ignored };
    let (a, b) = (a.trim(), b.trim());
    let number = |s: &str| if s.bytes().all(|c| c.is_ascii_digit()) { s.parse::<u64>().ok() } else { None };
    match (a.is_empty(), b.is_empty()) {
        (true, true) => Range::Ignored,
        (true, false) => match number(b) {
            Some(0) => Range::Unsatisfiable,
            Some(n) if total > 0 => Range::Bytes(total.saturating_sub(n), total - 1),
            Some(_) => Range::Unsatisfiable,
            None => Range::Ignored,
        },
        (false, _) => {
            let Some(first) = number(a) else { return Range::Ignored };
            let last = if b.is_empty() { Some(u64::MAX) } else { number(b) };
            match last {
                None => Range::Ignored,
                Some(last) if last < first => Range::Ignored,
                Some(_) if first >= total => Range::Unsatisfiable,
                Some(last) => Range::Bytes(first, last.min(total - 1)),
            }
        }
    }
}

/// The page file a request path names (`/` is `index.html`; no `..`, no hidden names,
/// no backslashes, no escapes).
fn resolve(path: &str) -> Option<&str> {
    let relative = if path == "/" { "index.html" } else { path.strip_prefix('/')? };
    let ok = |part: &str| !part.is_empty() && !part.starts_with('.') && !part.contains(['\\', '%', ':']);
    relative.split('/').all(ok).then_some(relative)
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

#[cfg(test)]
mod tests {
    use super::*;
    use std::net::TcpStream;

    #[test]
    fn only_files_of_the_page_are_named() {
        assert_eq!(resolve("/"), Some("index.html"));
        assert_eq!(resolve("/main.js"), Some("main.js"));
        assert_eq!(resolve("/pkg/dipolar_web.js"), Some("pkg/dipolar_web.js"));
        for hostile in [
            "/../Cargo.toml",
            "/%2e%2e/Cargo.toml",
            "/.git/config",
            "//etc/passwd",
            "/a\\..\\b",
            "/C:/x",
            "x",
        ] {
            assert_eq!(resolve(hostile), None, "{hostile}");
        }
    }

    #[test]
    fn byte_ranges_follow_rfc_9110() {
        assert_eq!(byte_range("bytes=0-99", 1000), Range::Bytes(0, 99));
        assert_eq!(byte_range("bytes=900-", 1000), Range::Bytes(900, 999));
        assert_eq!(byte_range("bytes=900-5000", 1000), Range::Bytes(900, 999));
        assert_eq!(byte_range("bytes=-100", 1000), Range::Bytes(900, 999));
        assert_eq!(byte_range("bytes=-5000", 1000), Range::Bytes(0, 999));
        assert_eq!(byte_range("bytes=1000-", 1000), Range::Unsatisfiable);
        assert_eq!(byte_range("bytes=-0", 1000), Range::Unsatisfiable);
        assert_eq!(byte_range("bytes=0-", 0), Range::Unsatisfiable);
        for ignored in ["bytes=5-2", "bytes=0-1,5-6", "items=0-1", "bytes=a-b", "bytes=-", "bytes=+1-2", ""] {
            assert_eq!(byte_range(ignored, 1000), Range::Ignored, "{ignored}");
        }
    }

    /// A server of `www` and a bundle of `bundle` bytes on a free port, `workers` wide.
    fn server(bundle: &[u8], share: bool, workers: usize) -> (Arc<tiny_http::Server>, u16, PathBuf) {
        let www = std::env::temp_dir().join(format!("dipolar-view-www-{}-{share}", std::process::id()));
        std::fs::create_dir_all(www.join("pkg")).unwrap();
        std::fs::write(www.join("index.html"), "<!doctype html>").unwrap();
        std::fs::write(www.join("main.js"), "export {};").unwrap();
        std::fs::write(www.join("pkg/dipolar_web_bg.wasm"), b"\0asm").unwrap();
        let glb = www.join(".face.glb");
        std::fs::write(&glb, bundle).unwrap();
        let site = Site { page: Page::choose(Some(&www)).unwrap(), bundle: glb, share };
        let server = Arc::new(tiny_http::Server::http(("127.0.0.1", 0)).unwrap());
        let port = server.server_addr().to_ip().unwrap().port();
        serve(Arc::clone(&server), Arc::new(site), workers);
        (server, port, www)
    }

    /// The status line, headers and body of `request` (sent as is).
    fn exchange(port: u16, request: &str) -> (String, Vec<u8>) {
        let mut client = TcpStream::connect(("127.0.0.1", port)).unwrap();
        client.write_all(request.as_bytes()).unwrap();
        let mut response = Vec::new();
        client.read_to_end(&mut response).unwrap();
        let split = response.windows(4).position(|w| w == b"\r\n\r\n").unwrap();
        (String::from_utf8_lossy(&response[..split]).into_owned(), response[split + 4..].to_vec())
    }

    fn get(port: u16, path: &str, extra: &str) -> (String, Vec<u8>) {
        exchange(port, &format!("GET {path} HTTP/1.1\r\nHost: x\r\n{extra}Connection: close\r\n\r\n"))
    }

    #[test]
    fn content_types_ranges_and_cors_only_when_sharing_the_bundle() {
        let bundle: Vec<u8> = (0..=255u8).cycle().take(10_000).collect();
        let (plain_server, plain, www) = server(&bundle, false, 2);
        let (head, body) = get(plain, "/face.glb", "");
        assert!(
            head.starts_with("HTTP/1.1 200") && head.contains("Content-Type: model/gltf-binary"),
            "{head}"
        );
        assert!(head.contains("Accept-Ranges: bytes") && !head.contains("Access-Control"), "{head}");
        assert!(head.contains("Content-Length: 10000") && !head.contains("chunked"), "{head}");
        assert_eq!(body, bundle);
        let (head, body) = get(plain, "/face.glb", "Range: bytes=100-199\r\n");
        assert!(
            head.starts_with("HTTP/1.1 206") && head.contains("Content-Range: bytes 100-199/10000"),
            "{head}"
        );
        assert_eq!(body, &bundle[100..200]);
        let (head, body) = get(plain, "/face.glb", "Range: bytes=-10\r\n");
        assert!(head.contains("Content-Range: bytes 9990-9999/10000"), "{head}");
        assert_eq!(body, &bundle[9990..]);
        let (head, _) = get(plain, "/face.glb", "Range: bytes=20000-\r\n");
        assert!(head.starts_with("HTTP/1.1 416") && head.contains("Content-Range: bytes */10000"), "{head}");
        let (head, body) = exchange(plain, "HEAD /face.glb HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n");
        assert!(
            head.starts_with("HTTP/1.1 200") && head.contains("Content-Length: 10000") && body.is_empty(),
            "{head}"
        );
        let (head, _) = exchange(
            plain,
            "POST /face.glb HTTP/1.1\r\nHost: x\r\nContent-Length: 0\r\nConnection: close\r\n\r\n",
        );
        assert!(head.starts_with("HTTP/1.1 405") && head.contains("Allow: GET, HEAD"), "{head}");
        let (head, body) = get(plain, "/", "");
        assert!(head.contains("text/html") && body == b"<!doctype html>", "{head}");
        assert!(get(plain, "/main.js", "").0.contains("text/javascript"));
        assert!(get(plain, "/../Cargo.toml", "").0.starts_with("HTTP/1.1 404"));
        assert!(
            get(plain, "/.face.glb", "").0.starts_with("HTTP/1.1 404"),
            "hidden files are not the page's"
        );
        let (shared_server, shared, _) = server(&bundle, true, 1);
        let (head, _) = get(shared, "/face.glb", "");
        assert!(head.contains("Access-Control-Allow-Origin: *"), "{head}");
        let (page, _) = get(shared, "/index.html", "");
        assert!(!page.contains("Access-Control"), "{page}");
        for s in [plain_server, shared_server] {
            for _ in 0..2 {
                s.unblock();
            }
        }
        let _ = std::fs::remove_dir_all(www);
    }
}
