//! Invariants checked by a tool, not by memory (docs/ARCHITECTURE.md lists them):
//!
//! - every Rust source file starts with a `//!` module doc;
//! - `dipolar-core` depends on nothing but `libm` and `glam` without its defaults (no
//!   wgpu, aravis, rayon, serde, files);
//! - the top-level modules of `native/` import each other without a circle;
//! - the repository stands alone and speaks of the product: no text points outside it
//!   (the resources folder beside a checkout, which a clone lacks) or at the tracker's
//!   issue numbers.
//!
//! (What clippy can check is in `clippy.toml`: printing only through `outln!`, no
//! `std::process::exit`, writes only through `files::write_atomic`.)

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

pub fn check(root: &Path) -> Result<(), String> {
    let mut problems = Vec::new();
    for dir in [
        "shared/src",
        "face/src",
        "gpu/src",
        "camera/src",
        "camera/tests",
        "native/src",
        "web/src",
        "xtask/src",
        "tests",
    ] {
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
    if let Some(cycle) = module_cycle(&root.join("native/src")) {
        problems.push(format!(
            "native/src: its modules import each other in a circle: {} (move what they share into a module below them)",
            cycle.join(" -> ")
        ));
    }
    problems.extend(outside_references(root));
    if problems.is_empty() { Ok(()) } else { Err(format!("tidy:\n  {}", problems.join("\n  "))) }
}

/// A circle among the top-level modules of the crate at `src` (by `crate::NAME` paths in
/// non-test code), if there is one.
fn module_cycle(src: &Path) -> Option<Vec<String>> {
    let mut modules = BTreeMap::new();
    for entry in std::fs::read_dir(src).ok()?.flatten() {
        let path = entry.path();
        let name = path.file_stem()?.to_string_lossy().into_owned();
        if path.is_dir() || (path.extension().is_some_and(|e| e == "rs") && name != "lib" && name != "main") {
            modules.entry(name).or_insert_with(BTreeSet::new);
        }
    }
    let names: BTreeSet<String> = modules.keys().cloned().collect();
    for name in &names {
        let mut files: Vec<PathBuf> = vec![src.join(format!("{name}.rs"))];
        visit(&src.join(name), &mut |p| files.push(p.to_path_buf()));
        for file in files {
            let is_test = file.file_name().is_some_and(|f| f == "tests.rs")
                || file.components().any(|c| c.as_os_str() == "tests");
            let Ok(text) = std::fs::read_to_string(&file) else { continue };
            if is_test {
                continue;
            }
            let code = text.split("#[cfg(test)]").next().unwrap_or("");
            let used = crate_paths(code).into_iter().filter(|m| m != name && names.contains(m));
            modules.get_mut(name).expect("listed").extend(used);
        }
    }
    // Depth-first search; a node met again while on the stack closes a circle.
    fn visit_node(
        node: &str,
        graph: &BTreeMap<String, BTreeSet<String>>,
        done: &mut BTreeSet<String>,
        stack: &mut Vec<String>,
    ) -> Option<Vec<String>> {
        if let Some(at) = stack.iter().position(|n| n == node) {
            let mut cycle = stack[at..].to_vec();
            cycle.push(node.to_string());
            return Some(cycle);
        }
        if !done.insert(node.to_string()) {
            return None;
        }
        stack.push(node.to_string());
        for next in &graph[node] {
            if let Some(c) = visit_node(next, graph, done, stack) {
                return Some(c);
            }
        }
        stack.pop();
        None
    }
    let mut done = BTreeSet::new();
    modules.keys().find_map(|m| visit_node(m, &modules, &mut done, &mut Vec::new()))
}

/// The first segments of `crate::` paths in `code`: `crate::a::b` and each item of
/// `crate::{a, b::c}` give `a` (and `b`).
fn crate_paths(code: &str) -> BTreeSet<String> {
    let ident = |s: &str| s.chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect::<String>();
    let mut out = BTreeSet::new();
    for (at, _) in code.match_indices("crate::") {
        let rest = &code[at + "crate::".len()..];
        if let Some(group) = rest.strip_prefix('{') {
            let (mut depth, mut start) = (1, true);
            for (i, c) in group.char_indices() {
                match c {
                    '{' => depth += 1,
                    '}' => depth -= 1,
                    ',' if depth == 1 => start = true,
                    c if start && depth == 1 && (c.is_alphanumeric() || c == '_') => {
                        out.insert(ident(&group[i..]));
                        start = false;
                    }
                    _ => {}
                }
                if depth == 0 {
                    break;
                }
            }
        } else {
            let name = ident(rest);
            if !name.is_empty() {
                out.insert(name);
            }
        }
    }
    out
}

/// Tracked text that points outside the repository or at the tracker.
fn outside_references(root: &Path) -> Vec<String> {
    let Ok(out) = std::process::Command::new("git").args(["ls-files", "-z"]).current_dir(root).output()
    else {
        return vec!["tidy: cannot run git ls-files".into()];
    };
    let texts = ["rs", "md", "toml", "js", "mjs", "wgsl", "html", "css", "json", "sh"];
    let mut problems = Vec::new();
    for file in String::from_utf8_lossy(&out.stdout).split('\0').filter(|f| !f.is_empty()) {
        let path = Path::new(file);
        let is_text =
            path.extension().is_some_and(|e| texts.iter().any(|t| e == *t)) || file.starts_with(".ci/");
        let Ok(text) = std::fs::read_to_string(root.join(path)) else { continue };
        if !is_text {
            continue;
        }
        for (n, line) in text.lines().enumerate() {
            if line.contains(concat!("..", "/shared")) {
                problems.push(format!(
                    "{file}:{}: points outside the repository ({}): a clone has no such folder",
                    n + 1,
                    concat!("..", "/shared")
                ));
            }
            if let Some(issue) = issue_number(line) {
                problems.push(format!(
                    "{file}:{}: names the tracker's \"{issue}\": say what the thing is instead",
                    n + 1
                ));
            }
        }
    }
    problems
}

/// A tracker reference in `line` ("issue", "issues" or "Issue", a space, a digit), if any.
fn issue_number(line: &str) -> Option<String> {
    let lower = line.to_lowercase();
    for (at, _) in lower.match_indices("issue") {
        if at > 0 && lower[..at].chars().next_back().is_some_and(|c| c.is_alphanumeric()) {
            continue;
        }
        let rest = lower[at + "issue".len()..].strip_prefix('s').unwrap_or(&lower[at + "issue".len()..]);
        let digits = rest.strip_prefix(' ').unwrap_or("");
        if digits.starts_with(|c: char| c.is_ascii_digit()) {
            return Some(lower[at..].chars().take(12).collect::<String>().trim().to_string());
        }
    }
    None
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
