//! No module of a crate imports a module that imports it (directly or through others): Cargo refuses a
//! circle between crates, this test refuses one between the modules of each crate of the workspace.
//!
//! It reads the sources as text: an import is a path `crate::m…` to a module `m` of the crate, or a
//! `super::` path out of a module file (to the parent's own items, or through it to a sibling). Test
//! modules (`tests.rs`, inline `mod … { … }`) are left out: they import what they test. Run it alone
//! with `cargo test --test module_graph -- --nocapture` to see each crate's graph.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// Every `src/` folder of a workspace crate (the Python package and the patched copy of a dependency are not in
/// the workspace).
fn crate_sources(root: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(dir) = stack.pop() {
        let Ok(entries) = std::fs::read_dir(&dir) else { continue };
        for e in entries.flatten() {
            let p = e.path();
            let name = e.file_name().to_string_lossy().to_string();
            if p.is_dir()
                && !name.starts_with('.')
                && !["target", "python", "tests", "docs", "patched"].contains(&name.as_str())
            {
                stack.push(p);
            }
        }
        if dir.join("Cargo.toml").is_file() && dir.join("src").is_dir() {
            out.push(dir.join("src"));
        }
    }
    out.sort();
    out
}

/// Module path (`a::b`, or `crate` for the root) → file, of one crate's `src/`.
fn modules(src: &Path) -> BTreeMap<String, PathBuf> {
    let mut out = BTreeMap::new();
    let mut stack = vec![src.to_path_buf()];
    while let Some(dir) = stack.pop() {
        for e in std::fs::read_dir(&dir).unwrap().flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
                continue;
            }
            if p.extension().is_none_or(|x| x != "rs") {
                continue;
            }
            let rel = p.strip_prefix(src).unwrap().with_extension("");
            let mut parts: Vec<String> = rel.iter().map(|c| c.to_string_lossy().to_string()).collect();
            if parts.first().is_some_and(|f| f == "bin") || parts.iter().any(|c| c == "tests") {
                continue;
            }
            if parts.last().is_some_and(|l| ["mod", "lib", "main"].contains(&l.as_str())) {
                parts.pop();
            }
            let name = if parts.is_empty() { "crate".to_string() } else { parts.join("::") };
            out.insert(name, p);
        }
    }
    out
}

/// The source without its inline modules (`mod name { … }`, test modules among them); braces are
/// counted per line, which the sources' own formatting makes enough.
fn without_inline_modules(s: &str) -> String {
    let braces = |l: &str| l.matches('{').count() as i64 - l.matches('}').count() as i64;
    let mut out = String::with_capacity(s.len());
    let mut skipping: Option<i64> = None;
    for line in s.split_inclusive('\n') {
        if let Some(depth) = skipping.as_mut() {
            *depth += braces(line);
            if *depth <= 0 {
                skipping = None;
            }
            continue;
        }
        let t = line.trim_start();
        let t = t.strip_prefix("pub(crate) ").or_else(|| t.strip_prefix("pub ")).unwrap_or(t);
        if t.starts_with("mod ") && line.trim_end().ends_with('{') {
            skipping = Some(braces(line));
            continue;
        }
        out.push_str(line);
    }
    out
}

fn ident_at(s: &str) -> &str {
    let end = s.find(|c: char| !(c.is_ascii_alphanumeric() || c == '_')).unwrap_or(s.len());
    &s[..end]
}

/// Module → the modules of the same crate it imports.
fn graph(src: &Path) -> BTreeMap<String, BTreeSet<String>> {
    let mods = modules(src);
    let mut g: BTreeMap<String, BTreeSet<String>> = mods.keys().map(|k| (k.clone(), BTreeSet::new())).collect();
    for (m, file) in &mods {
        let text = without_inline_modules(&std::fs::read_to_string(file).unwrap());
        let mut edges = BTreeSet::new();
        for (at, _) in text.match_indices("crate::") {
            let target = ident_at(&text[at + 7..]);
            if mods.contains_key(target) && target != m {
                edges.insert(target.to_string());
            }
        }
        if m == "crate" {
            for line in text.lines() {
                let l = line.trim_start();
                let l = l.strip_prefix("pub ").unwrap_or(l);
                if let Some(rest) = l.strip_prefix("use ") {
                    let rest = rest.strip_prefix("self::").unwrap_or(rest);
                    let target = ident_at(rest);
                    if rest[target.len()..].starts_with("::") && mods.contains_key(target) {
                        edges.insert(target.to_string());
                    }
                }
            }
        } else {
            let parent = m.rsplit_once("::").map_or("crate".to_string(), |(p, _)| p.to_string());
            for (at, _) in text.match_indices("super::") {
                let seg = ident_at(&text[at + 7..]);
                let sibling = if parent == "crate" { seg.to_string() } else { format!("{parent}::{seg}") };
                let through = text[at + 7 + seg.len()..].starts_with("::");
                if !seg.is_empty() && through && mods.contains_key(&sibling) {
                    edges.insert(sibling);
                } else {
                    edges.insert(parent.clone());
                }
            }
        }
        edges.remove(m);
        g.insert(m.clone(), edges);
    }
    g
}

/// A circle through `start`, if there is one.
fn circle(g: &BTreeMap<String, BTreeSet<String>>, start: &str) -> Option<Vec<String>> {
    fn walk(g: &BTreeMap<String, BTreeSet<String>>, start: &str, path: &mut Vec<String>) -> bool {
        let last = path.last().unwrap().clone();
        for next in g.get(&last).into_iter().flatten() {
            if next == start {
                return true;
            }
            if !path.contains(next) {
                path.push(next.clone());
                if walk(g, start, path) {
                    return true;
                }
                path.pop();
            }
        }
        false
    }
    let mut path = vec![start.to_string()];
    walk(g, start, &mut path).then_some(path)
}

#[test]
fn no_module_imports_a_module_that_imports_it() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let crates = crate_sources(root);
    assert!(crates.len() >= 12, "found only {} crates: {crates:?}", crates.len());
    let mut circles = Vec::new();
    for src in &crates {
        let g = graph(src);
        println!("{}", src.strip_prefix(root).unwrap().display());
        for (m, to) in &g {
            println!("  {m} -> {}", to.iter().cloned().collect::<Vec<_>>().join(", "));
        }
        for m in g.keys() {
            if let Some(c) = circle(&g, m) {
                circles.push(format!("{}: {} -> {m}", src.strip_prefix(root).unwrap().display(), c.join(" -> ")));
                break;
            }
        }
    }
    assert!(circles.is_empty(), "module circles:\n{}", circles.join("\n"));
}

#[test]
fn the_checker_finds_a_circle() {
    let dir = std::env::temp_dir().join(format!("s2es-module-graph-{}", std::process::id()));
    let src = dir.join("src");
    std::fs::create_dir_all(&src).unwrap();
    std::fs::write(src.join("lib.rs"), "mod a;\nmod b;\n").unwrap();
    std::fs::write(src.join("a.rs"), "use crate::b::B;\npub struct A;\n").unwrap();
    std::fs::write(
        src.join("b.rs"),
        "pub struct B(crate::a::A);\n#[cfg(test)]\nmod tests {\n    use crate::a::A;\n}\n",
    )
    .unwrap();
    let g = graph(&src);
    assert!(circle(&g, "a").is_some(), "{g:?}");
    std::fs::write(src.join("b.rs"), "pub struct B;\n#[cfg(test)]\nmod tests {\n    use crate::a::A;\n}\n").unwrap();
    let g = graph(&src);
    assert!(circle(&g, "a").is_none(), "a test module's import is not a circle: {g:?}");
    std::fs::remove_dir_all(&dir).ok();
}
