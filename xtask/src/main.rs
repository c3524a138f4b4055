//! Project automation, the README's two commands:
//!
//! - `cargo xtask demo`: builds `dipolar` and runs the main job on embedded defaults
//!   (no camera, no data files).
//! - `cargo xtask test`: installs what the checks need (idempotently), then runs every
//!   check CI runs: formatting, clippy, the no-std wasm build, docs, tidy rules, tests.
//! - `cargo xtask report`: regenerates `docs/accuracy.md` (what accuracy costs in time).
//! - `cargo xtask stages`: regenerates the stage table of `docs/performance.md`.
//!
//! Only `std`: this crate must build before anything else is installed.
#![expect(
    clippy::disallowed_macros,
    clippy::disallowed_methods,
    reason = "the developers' tool, not the product: it talks to a terminal and writes scratch and generated files (clippy.toml's rules are the product's)"
)]

mod testrun;
mod tidy;

use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode, Stdio};
use std::time::Instant;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let result = match args.first().map(String::as_str) {
        Some("demo") => demo(),
        Some("test") => test(),
        Some("setup") => setup(),
        Some("tidy") => tidy::check(&root()),
        Some("report") => report(),
        Some("stages") => stages(&args[1..]),
        Some("web") => web(),
        Some("bench-viewer") => bench_viewer(),
        Some("fuzz") => fuzz(args.get(1).map(String::as_str), &args[2.min(args.len())..]),
        _ => {
            eprintln!(
                "usage: cargo xtask <command>\n\n  \
                 demo   build dipolar and run the demo on embedded defaults\n  \
                 test   set up (idempotently) and run every check and test\n  \
                 setup  only the set-up step of `test`\n  \
                 tidy   only the invariants a tool checks (module docs, layering, references)\n  \
                 report measure accuracy against time and write docs/accuracy.md (+ SVG plots)\n  \
                 stages [--published]  time every stage of simulate and fit (and peak memory) into docs/performance.md\n  \
                 web    build the web viewer (release wasm, wasm-bindgen, wasm-opt) into www/pkg/\n  \
                 bench-viewer  frame times of the viewer in headless Chromium on the demo face (after `demo`)\n  \
                 fuzz [SECONDS [TARGET...]]  run the fuzz targets (fuzz/; all by default) for SECONDS each (default 60) and report"
            );
            return ExitCode::from(2);
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("xtask: {e}");
            ExitCode::FAILURE
        }
    }
}

type Result<T = ()> = std::result::Result<T, String>;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().expect("xtask lives in the workspace").to_path_buf()
}

/// The build's target directory (honours `CARGO_TARGET_DIR`).
fn target_dir() -> PathBuf {
    let target =
        std::env::var_os("CARGO_TARGET_DIR").map(PathBuf::from).unwrap_or_else(|| PathBuf::from("target"));
    root().join(target)
}

/// The `dipolar` binary of a release build.
fn release_binary() -> PathBuf {
    target_dir().join("release/dipolar")
}

fn cargo() -> Command {
    let mut c = Command::new(std::env::var("CARGO").unwrap_or_else(|_| "cargo".into()));
    c.current_dir(root());
    // A CI machine builds once from nothing: incremental compilation's bookkeeping
    // would only cost it time (and disk).
    if std::env::var_os("CI").is_some() {
        c.env("CARGO_INCREMENTAL", "0");
    }
    c
}

/// Runs a command to completion, echoing it, failing with its name.
fn run(mut cmd: Command, what: &str) -> Result {
    let start = Instant::now();
    eprintln!("\n==> {what}");
    let status = cmd.status().map_err(|e| format!("{what}: cannot start: {e}"))?;
    if !status.success() {
        return Err(format!("{what} failed ({status})"));
    }
    eprintln!("    ({what}: {:.1} s)", start.elapsed().as_secs_f64());
    Ok(())
}

fn output(cmd: &mut Command) -> Option<String> {
    cmd.stderr(Stdio::null())
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).into_owned())
}

/// Installs what the checks need, skipping whatever is already there.
fn setup() -> Result {
    let rustup = |args: &[&str]| {
        let mut c = Command::new("rustup");
        c.args(args);
        c
    };
    let targets =
        output(rustup(&["target", "list", "--installed"]).stdout(Stdio::piped())).unwrap_or_default();
    if !targets.lines().any(|l| l.trim() == "wasm32-unknown-unknown") {
        run(
            rustup(&["target", "add", "wasm32-unknown-unknown"]),
            "rustup target add wasm32-unknown-unknown",
        )?;
    }
    for (component, probe) in [("clippy", "cargo-clippy"), ("rustfmt", "rustfmt")] {
        let present =
            Command::new(probe).arg("--version").stdout(Stdio::null()).stderr(Stdio::null()).status();
        if !present.is_ok_and(|s| s.success()) {
            run(rustup(&["component", "add", component]), &format!("rustup component add {component}"))?;
        }
    }
    ensure_capture_tools()?;
    node_tools()?;
    independent_renderer()
}

/// The independent renderer the tests fit (Mitsuba 3, `tools/independent/`): a Python
/// virtual environment in `tools/independent/.venv` with `requirements.txt`.
fn independent_renderer() -> Result {
    let dir = root().join("tools/independent");
    let python = dir.join(".venv/bin/python");
    let probe = Command::new(&python)
        .args(["-c", "import mitsuba, numpy"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status();
    if probe.is_ok_and(|s| s.success()) {
        return Ok(());
    }
    let venv = || {
        let mut c = Command::new("python3");
        c.args(["-m", "venv", ".venv"]).current_dir(&dir);
        c
    };
    if run(venv(), "python3 -m venv tools/independent/.venv").is_err() {
        apt_install(&["python3", "python3-venv"], "or install Python 3.9+ with venv yourself")?;
        run(venv(), "python3 -m venv tools/independent/.venv")?;
    }
    let mut pip = Command::new(&python);
    pip.args(["-m", "pip", "install", "--quiet", "--disable-pip-version-check", "-r", "requirements.txt"])
        .current_dir(&dir);
    run(pip, "pip install -r tools/independent/requirements.txt (Mitsuba 3)")
}

/// Installs Debian `packages` (needs root); when the package lists are stale (a fresh
/// image), refreshes them once and retries.
fn apt_install(packages: &[&str], otherwise: &str) -> Result {
    let what = format!("apt-get install {} (needs root; {otherwise})", packages.join(" "));
    let install = || {
        let mut apt = Command::new("apt-get");
        apt.args(["install", "-y", "--no-install-recommends"])
            .args(packages)
            .env("DEBIAN_FRONTEND", "noninteractive");
        apt
    };
    if run(install(), &what).is_ok() {
        return Ok(());
    }
    let mut update = Command::new("apt-get");
    update.arg("update").env("DEBIAN_FRONTEND", "noninteractive");
    run(update, "apt-get update")?;
    run(install(), &what)
}

/// aravis for `dipolar capture` (the `camera` feature, on by default): its headers and
/// pkg-config files to build against, libusb's (Debian's libaravis-dev forgets them),
/// and `aravis-tools` for the GigE Vision fake camera the tests run as a process.
fn ensure_capture_tools() -> Result {
    let has = |probe: &mut Command| {
        probe.stdout(Stdio::null()).stderr(Stdio::null()).status().is_ok_and(|s| s.success())
    };
    let libs = has(Command::new("pkg-config").args(["--exists", "aravis-0.8", "libusb-1.0"]));
    let tools = has(Command::new("arv-fake-gv-camera-0.8").arg("--help"));
    if !(libs && tools) {
        apt_install(
            &["pkg-config", "libaravis-dev", "libusb-1.0-0-dev", "aravis-tools"],
            "or build dipolar with --no-default-features, without camera capture",
        )?;
    }
    // The projector window's test: a virtual X server and its screenshots.
    if !(on_path("Xvfb") && on_path("xwd")) {
        apt_install(&["xvfb", "x11-apps"], "or install Xvfb and xwd yourself")?;
    }
    Ok(())
}

/// Whether an executable `name` is in a directory of `PATH` (for tools without a
/// harmless `--version`).
fn on_path(name: &str) -> bool {
    std::env::var_os("PATH")
        .is_some_and(|path| std::env::split_paths(&path).any(|dir| dir.join(name).is_file()))
}

/// Node and the npm tools the tests drive (Khronos glTF-Validator), from `tools/package.json`.
fn node_tools() -> Result {
    let has = |probe: &str| {
        Command::new(probe)
            .arg("--version")
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .status()
            .is_ok_and(|s| s.success())
    };
    if !(has("node") && has("npm")) {
        apt_install(&["nodejs", "npm"], "or install Node 18+ yourself")?;
    }
    ensure_lavapipe()?;
    // Chromium for the browser tests (WebGPU on SwiftShader, headless).
    if !Path::new("/usr/bin/chromium").is_file() {
        apt_install(&["chromium"], "or install Chromium yourself")?;
    }
    let tools = root().join("tools");
    let installed = ["gltf-validator", "playwright-core", "binaryen"]
        .iter()
        .all(|m| tools.join(format!("node_modules/{m}/package.json")).is_file());
    if !installed {
        let mut npm = Command::new("npm");
        npm.args(["install", "--no-audit", "--no-fund"]).current_dir(&tools);
        run(npm, "npm install (tools/)")?;
    }
    Ok(())
}

fn test() -> Result {
    let start = Instant::now();
    setup()?;
    let mut fmt = cargo();
    fmt.args(["fmt", "--all", "--", "--check"]);
    run(fmt, "cargo fmt --check")?;
    tidy::check(&root())?;
    eprintln!("\n==> tidy: module docs, dependency direction: ok");
    let mut clippy = cargo();
    clippy.args(["clippy", "--workspace", "--all-targets", "--", "-D", "warnings"]);
    run(clippy, "cargo clippy -D warnings")?;
    let mut nostd = cargo();
    nostd.args([
        "build",
        "-p",
        "dipolar-core",
        "--no-default-features",
        "--target",
        "wasm32-unknown-unknown",
    ]);
    run(nostd, "no-std build of dipolar-core for wasm32")?;
    let mut web = cargo();
    web.args([
        "clippy",
        "-p",
        "dipolar-web",
        "-p",
        "dipolar-gpu",
        "--target",
        "wasm32-unknown-unknown",
        "--",
        "-D",
        "warnings",
    ]);
    run(web, "dipolar-web and dipolar-gpu (WebGPU) for wasm32, clippy -D warnings")?;
    // The fuzz targets' bodies (`fuzz/src/lib.rs`) are a workspace crate: clippy above
    // checked them, the tests run them (fuzzing itself: `xtask fuzz`).
    // The browser test (tests/cli.rs) loads the release viewer from www/pkg.
    self::web()?;
    let mut doc = cargo();
    doc.args([
        "doc",
        "--no-deps",
        "-p",
        "dipolar-core",
        "-p",
        "dipolar-gpu",
        "-p",
        "dipolar-camera",
        "-p",
        "dipolar",
    ])
    .env("RUSTDOCFLAGS", "-D warnings");
    run(doc, "cargo doc -D warnings")?;
    // CI gates a landing: there the property tests draw a fixed set of cases (any
    // failure is then reproducible); elsewhere each run explores new ones.
    let mut env = Vec::new();
    if std::env::var_os("CI").is_some() && std::env::var_os("PROPTEST_RNG_SEED").is_none() {
        env.push(("PROPTEST_RNG_SEED", "20261213"));
        eprintln!("    (CI: PROPTEST_RNG_SEED=20261213)");
    }
    testrun::workspace(&env)?;
    eprintln!("\nall checks passed in {:.0} s", start.elapsed().as_secs_f64());
    Ok(())
}

/// Mesa's lavapipe: a Vulkan CPU adapter, so the GPU renderer runs without a GPU.
fn ensure_lavapipe() -> Result {
    let lavapipe = std::fs::read_dir("/usr/share/vulkan/icd.d")
        .map(|d| d.flatten().any(|e| e.file_name().to_string_lossy().starts_with("lvp_icd")))
        .unwrap_or(false);
    if !lavapipe {
        apt_install(&["mesa-vulkan-drivers", "libvulkan1"], "or install a Vulkan driver")?;
    }
    Ok(())
}

/// `tests/browser/bench.mjs` on the demo's face: the viewer's frame times by what a
/// change calls for, in one browser run.
fn bench_viewer() -> Result {
    setup()?;
    web()?;
    let mut build = cargo();
    build.args(["build", "--release", "--quiet", "-p", "dipolar"]);
    run(build, "cargo build --release -p dipolar")?;
    let face = target_dir().join("demo/face");
    if !face.join("face.glb").is_file() {
        return Err(format!("{}: no demo face; run `cargo xtask demo` first", face.display()));
    }
    let mut bench = Command::new("node");
    bench
        .arg(root().join("tests/browser/bench.mjs"))
        .arg(release_binary())
        .arg(&face)
        .arg(root().join("www"));
    bench.current_dir(root());
    run(bench, "the viewer's frame times (tests/browser/bench.mjs)")
}

/// The fuzz targets (`fuzz/fuzz_targets/`), each with the seeds its corpus starts from.
const FUZZ_TARGETS: [&str; 7] =
    ["bundle", "state", "scene", "lights", "manifest", "ppm_frame", "profile_line"];

/// Runs every fuzz target for `seconds` (libFuzzer through cargo-fuzz, on the stable
/// toolchain with `RUSTC_BOOTSTRAP=1` and no sanitizer: these machines reach no
/// nightly), seeded from the project's own files; prints executions and findings.
fn fuzz(seconds: Option<&str>, only: &[String]) -> Result {
    let seconds: u32 =
        seconds.unwrap_or("60").parse().map_err(|_| "fuzz SECONDS: a whole number".to_string())?;
    // libFuzzer (libfuzzer-sys) is C++.
    let cxx = Command::new("c++").arg("--version").stdout(Stdio::null()).stderr(Stdio::null()).status();
    if !cxx.is_ok_and(|s| s.success()) {
        apt_install(&["g++"], "the fuzz targets' libFuzzer is C++")?;
    }
    if output(Command::new("cargo").args(["fuzz", "--version"])).is_none() {
        let mut install = Command::new("cargo");
        install.args(["install", "cargo-fuzz", "--locked"]);
        run(install, "cargo install cargo-fuzz")?;
    }
    let fuzz_dir = root().join("fuzz");
    seed_corpora(&fuzz_dir)?;
    let mut report = Vec::new();
    for target in FUZZ_TARGETS.into_iter().filter(|t| only.is_empty() || only.iter().any(|o| o == t)) {
        // Inputs up to twice the largest seed (a seed face bundle is ~90 KB).
        let largest = std::fs::read_dir(fuzz_dir.join("corpus").join(target))
            .map(|d| d.filter_map(|e| e.ok()?.metadata().ok()).map(|m| m.len()).max().unwrap_or(0))
            .unwrap_or(0);
        let max_len = (2 * largest).clamp(65536, 1 << 20);
        let log = fuzz_dir.join(format!("artifacts/{target}.log"));
        std::fs::create_dir_all(fuzz_dir.join(format!("artifacts/{target}"))).map_err(|e| e.to_string())?;
        let file = std::fs::File::create(&log).map_err(|e| format!("{}: {e}", log.display()))?;
        let mut cmd = Command::new("cargo");
        cmd.current_dir(&fuzz_dir)
            .env("RUSTC_BOOTSTRAP", "1")
            .args([
                "fuzz",
                "run",
                target,
                "--features",
                "libfuzzer",
                "--sanitizer",
                "none",
                "--release",
                "--",
            ])
            .arg(format!("-max_total_time={seconds}"))
            .arg(format!("-max_len={max_len}"))
            .args(["-print_final_stats=1", "-rss_limit_mb=4096", "-timeout=10"])
            .arg(format!("-artifact_prefix={}/", fuzz_dir.join(format!("artifacts/{target}")).display()))
            .stdout(file.try_clone().map_err(|e| e.to_string())?)
            .stderr(file);
        eprintln!("\n==> fuzzing {target} for {seconds} s (log: {})", log.display());
        let status = cmd.status().map_err(|e| format!("cargo fuzz: {e}"))?;
        let text = std::fs::read_to_string(&log).unwrap_or_default();
        let stat = |name: &str| {
            text.lines()
                .find_map(|l| l.strip_prefix(&format!("stat::{name}:")).map(|v| v.trim().to_string()))
                .unwrap_or_else(|| "?".into())
        };
        let findings = std::fs::read_dir(fuzz_dir.join(format!("artifacts/{target}")))
            .map(|d| {
                d.filter_map(|e| e.ok()).filter(|e| e.file_name().to_string_lossy().contains('-')).count()
            })
            .unwrap_or(0);
        report.push(format!(
            "{target:>13}: {} executions in {seconds} s, {} corpus entries, {findings} finding(s), {}",
            stat("number_of_executed_units"),
            text.lines()
                .rev()
                .find_map(|l| l.split("corp: ").nth(1).map(|c| c
                    .split(' ')
                    .next()
                    .unwrap_or("?")
                    .to_string()))
                .unwrap_or_else(|| "?".into()),
            if status.success() { "clean" } else { "STOPPED (see the log)" }
        ));
    }
    println!("\nfuzzing ({seconds} s per target, libFuzzer, no sanitizer):");
    for line in &report {
        println!("{line}");
    }
    if report.iter().any(|l| l.contains("STOPPED")) {
        Err("a fuzz target found a crash".into())
    } else {
        Ok(())
    }
}

/// Starting inputs: the example scenes and rigs, the viewer's default state, a manifest
/// and profile lines the binary writes, a small face bundle.
fn seed_corpora(fuzz_dir: &Path) -> Result {
    let copy_all = |target: &str, dir: &Path, ext: &str| -> Result {
        let out = fuzz_dir.join("corpus").join(target);
        std::fs::create_dir_all(&out).map_err(|e| e.to_string())?;
        for entry in std::fs::read_dir(dir).map_err(|e| format!("{}: {e}", dir.display()))? {
            let path = entry.map_err(|e| e.to_string())?.path();
            if path.extension().is_some_and(|e| e == ext) {
                std::fs::copy(&path, out.join(path.file_name().unwrap())).map_err(|e| e.to_string())?;
            }
        }
        Ok(())
    };
    copy_all("scene", &root().join("examples/scenes"), "toml")?;
    copy_all("lights", &root().join("examples/lights"), "toml")?;
    let put = |target: &str, name: &str, bytes: &[u8]| -> Result {
        let out = fuzz_dir.join("corpus").join(target);
        std::fs::create_dir_all(&out).map_err(|e| e.to_string())?;
        std::fs::write(out.join(name), bytes).map_err(|e| e.to_string())
    };
    let doc = std::fs::read_to_string(root().join("docs/share-link.md")).map_err(|e| e.to_string())?;
    if let Some(state) = doc.split("```json\n").nth(1).and_then(|b| b.split("```").next()) {
        put("state", "default.json", state.as_bytes())?;
    }
    let mut build = cargo();
    build.args(["build", "--release", "--quiet", "-p", "dipolar"]);
    run(build, "cargo build --release -p dipolar")?;
    let exe = release_binary();
    let lines = Command::new(&exe)
        .args(["profiles", "--preset", "skin1", "--points", "3"])
        .output()
        .map_err(|e| e.to_string())?
        .stdout;
    for (k, line) in String::from_utf8_lossy(&lines).lines().enumerate() {
        put("profile_line", &format!("line-{k}.json"), line.as_bytes())?;
    }
    // A tiny capture and face: the flat plane at 32 x 24.
    let scratch = target_dir().join("fuzz-seeds");
    let scene = scratch.join("tiny.toml");
    std::fs::create_dir_all(&scratch).map_err(|e| e.to_string())?;
    let text =
        std::fs::read_to_string(root().join("examples/scenes/default.toml")).map_err(|e| e.to_string())?;
    let text = text
        .replace("resolution = [640, 480]", "resolution = [32, 24]")
        .replace("mesh = \"builtin\"", "mesh = \"builtin:plane\"");
    std::fs::write(&scene, text).map_err(|e| e.to_string())?;
    let (capture, face) = (scratch.join("capture"), scratch.join("face"));
    let _ = std::fs::remove_dir_all(&capture);
    let _ = std::fs::remove_dir_all(&face);
    run_dipolar(
        &exe,
        &["simulate", &scene.display().to_string(), "--out", &capture.display().to_string(), "-q"],
    )?;
    run_dipolar(&exe, &["fit", &capture.display().to_string(), "--out", &face.display().to_string(), "-q"])?;
    put(
        "manifest",
        "capture.json",
        &std::fs::read(capture.join("capture.json")).map_err(|e| e.to_string())?,
    )?;
    put("bundle", "face.glb", &std::fs::read(face.join("face.glb")).map_err(|e| e.to_string())?)?;
    // One frame of that capture (PPM, as frames that clip are written) and a small one.
    let frame = capture.join("frames/full-e0.ppm");
    put("ppm_frame", "frame.ppm", &std::fs::read(&frame).map_err(|e| format!("{}: {e}", frame.display()))?)?;
    put("ppm_frame", "tiny.ppm", b"P6\n# a comment\n2 1\n255\n\x00\x80\xff\x10\x20\x30")?;
    Ok(())
}

fn demo() -> Result {
    // The same idempotent set-up as `test` (wasm target, lavapipe, Node tools...): the
    // demo ends in the web viewer.
    setup()?;
    let mut build = cargo();
    build.args(["build", "--release", "--quiet", "-p", "dipolar"]);
    run(build, "cargo build --release -p dipolar")?;
    let exe = release_binary();
    let step = |title: &str| println!("\n--- {title}");
    step("Optics of Jensen's Skin1 (per channel R, G, B)");
    run_dipolar(&exe, &["optics", "--sigma-a", "0.032,0.17,0.48", "--sigma-s-prime", "0.74,0.88,1.01"])?;
    for (preset, extra, title) in [
        ("female-cheek", &[][..], "Fit of synthetic stripe profiles: female cheek, noise-free"),
        (
            "male-stubble",
            &["--noise", "0.01", "--indirect", "0.1", "--omit-column"][..],
            "Male stubble with 1 % noise, 10 % indirect light, unknown phase",
        ),
    ] {
        step(title);
        let mut profiles = Command::new(&exe);
        profiles.args(["profiles", "--preset", preset, "--points", "2", "--pitch-mm", "0.3"]).args(extra);
        let mut fit = Command::new(&exe);
        fit.args(["fit-profiles", "--format", "table"]);
        pipe(profiles, fit)?;
    }
    step("Sum-of-Gaussians weights for real-time rendering (Skin1)");
    run_dipolar(&exe, &["sog", "--sigma-a", "0.032,0.17,0.48", "--sigma-s-prime", "0.74,0.88,1.01"])?;
    step("A simulated capture of the built-in head, every effect on (about 25 s on 2 cores)");
    let capture = target_dir().join("demo/capture");
    let (scene, out) = (root().join("examples/scenes/default.toml"), capture.display().to_string());
    run_dipolar(&exe, &["simulate", &scene.display().to_string(), "--out", &out])?;
    run_dipolar(&exe, &["check", &out])?;
    step("Fitting that capture: per-pixel sigma_a, sigma_s', ld and rd (about 3 s)");
    let face = target_dir().join("demo/face").display().to_string();
    run_dipolar(&exe, &["fit", &out, "--out", &face])?;
    let rig = root().join("examples/lights/stripes-and-spots.toml").display().to_string();
    for (backend, title) in [
        (
            "gpu",
            "Relighting the face under a stripe projector and two spotlights, on the GPU (lavapipe without one)",
        ),
        ("cpu", "The same on the CPU reference renderer (3-D subsurface integral; about 12 s)"),
    ] {
        step(title);
        let image = target_dir().join(format!("demo/relit-{backend}.png")).display().to_string();
        run_dipolar(&exe, &["render", &face, "--lights", &rig, "--backend", backend, "--out", &image])?;
    }
    step("The web viewer (wasm; the first build installs wasm-bindgen, a few minutes)");
    web()?;
    // dipolar embeds the viewer it finds in www/ when built (native/build.rs): built again
    // now that www/pkg exists, so that `dipolar view` and `dipolar site` carry it.
    let mut rebuild = cargo();
    rebuild.args(["build", "--release", "--quiet", "-p", "dipolar"]);
    run(rebuild, "cargo build --release -p dipolar (with the viewer built in)")?;
    let view = [exe.display().to_string(), "view".into(), face.clone()];
    use std::io::IsTerminal as _;
    if std::io::stdout().is_terminal() {
        println!("\nServing the viewer; open the link below in Chrome, Edge or Safari (Ctrl-C stops):");
        run_dipolar(&exe, &["view", &face])?;
    } else {
        println!("\nTo relight the face in a browser: {}", view.join(" "));
    }
    println!("\nMore: {} --help", exe.display());
    Ok(())
}

fn report() -> Result {
    let mut build = cargo();
    build.args(["build", "--release", "--quiet", "-p", "dipolar"]);
    run(build, "cargo build --release -p dipolar")?;
    let mut report = Command::new(release_binary());
    report.args(["report", "--out"]).arg(root().join("docs"));
    run(report, "dipolar report --out docs")
}

/// `dipolar stages` on the release build: the generated stage table of docs/performance.md.
fn stages(extra: &[String]) -> Result {
    let mut build = cargo();
    build.args(["build", "--release", "--quiet", "-p", "dipolar"]);
    run(build, "cargo build --release -p dipolar")?;
    let mut stages = Command::new(release_binary());
    stages
        .current_dir(root())
        .args(["stages", "examples/scenes/default.toml", "--doc", "docs/performance.md", "--work"])
        .arg(target_dir().join("stages"))
        .args(extra);
    run(stages, "dipolar stages")
}

/// The wasm-bindgen CLI must match the `wasm-bindgen` crate the viewer links exactly.
const WASM_BINDGEN: &str = "0.2.130";

/// Builds the viewer: release wasm, JS bindings (wasm-bindgen, installed at the matching
/// version when missing), then wasm-opt (npm `binaryen`, in tools/) when present.
fn web() -> Result {
    setup_web()?;
    let mut build = cargo();
    build.args(["build", "--profile", "web", "-p", "dipolar-web", "--target", "wasm32-unknown-unknown"]);
    run(build, "dipolar-web (release, wasm32)")?;
    let wasm = target_dir().join("wasm32-unknown-unknown/web/dipolar_web.wasm");
    let pkg = root().join("www/pkg");
    let mut bindgen = Command::new(wasm_bindgen());
    bindgen.args(["--target", "web", "--no-typescript", "--out-dir"]).arg(&pkg).arg(&wasm);
    run(bindgen, "wasm-bindgen --target web")?;
    let out = pkg.join("dipolar_web_bg.wasm");
    let opt = root().join("tools/node_modules/.bin/wasm-opt");
    if opt.is_file() {
        // -O1, not -O2: on this viewer (2026-12-18, 2 cores) -O2 took 35 s for 1.34 MB
        // (548 KB gzipped), -O1 12 s for 1.37 MB (532 KB gzipped: what a link sends).
        let mut o = Command::new(&opt);
        o.args([
            "-O1",
            "--enable-bulk-memory",
            "--enable-nontrapping-float-to-int",
            "--enable-sign-ext",
            "--enable-mutable-globals",
            "-o",
        ])
        .arg(&out)
        .arg(&out);
        run(o, "wasm-opt -O1")?;
    }
    let bytes = std::fs::read(&out).map_err(|e| format!("{}: {e}", out.display()))?;
    let gz = Command::new("sh")
        .arg("-c")
        .arg(format!("gzip -9c '{}' | wc -c", out.display()))
        .output()
        .ok()
        .and_then(|o| String::from_utf8_lossy(&o.stdout).trim().parse::<usize>().ok())
        .unwrap_or(0);
    println!("www/pkg: dipolar_web_bg.wasm {} KB ({} KB gzipped)", bytes.len() / 1024, gz / 1024);
    Ok(())
}

/// The wasm-bindgen binary cargo installs.
fn wasm_bindgen() -> PathBuf {
    let home = std::env::var_os("CARGO_HOME")
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cargo")))
        .unwrap_or_else(|| PathBuf::from(".cargo"));
    home.join("bin/wasm-bindgen")
}

/// Installs the wasm-bindgen CLI at the viewer's version: only its `wasm-bindgen` binary,
/// without the TLS stack of its default features (the test runner's downloads), which
/// was much of its build, and unoptimised (`--debug`): measured back to back, 64 s to
/// build against 187 s, 1.5 s to run on the viewer against 0.4 s, and the same output to
/// the byte. (Not `--locked`: its lock file names a `webpki-roots` the registry no
/// longer serves.)
fn setup_web() -> Result {
    let version = output(Command::new(wasm_bindgen()).arg("--version")).unwrap_or_default();
    if !version.contains(WASM_BINDGEN) {
        let mut install = cargo();
        install.args(["install", "wasm-bindgen-cli", "--version", WASM_BINDGEN]);
        install.args(["--no-default-features", "--bin", "wasm-bindgen", "--debug"]);
        run(install, "cargo install wasm-bindgen-cli (matching the viewer's wasm-bindgen)")?;
    }
    Ok(())
}

fn run_dipolar(exe: &Path, args: &[&str]) -> Result {
    let status = Command::new(exe).args(args).status().map_err(|e| format!("{}: {e}", exe.display()))?;
    if status.success() { Ok(()) } else { Err(format!("dipolar {} failed ({status})", args.join(" "))) }
}

fn pipe(mut first: Command, mut second: Command) -> Result {
    let mut a = first.stdout(Stdio::piped()).spawn().map_err(|e| e.to_string())?;
    let stdout = a.stdout.take().ok_or("no pipe")?;
    let b = second.stdin(stdout).status().map_err(|e| e.to_string())?;
    let a = a.wait().map_err(|e| e.to_string())?;
    if a.success() && b.success() { Ok(()) } else { Err(format!("pipeline failed ({a}, {b})")) }
}
