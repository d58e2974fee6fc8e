//! The words against the code, so they cannot drift apart again: every command's `--help` names
//! every algorithm and configuration section it accepts; every repository path the README and docs/
//! name exists, and every `cargo` command they give names a package, target and feature that exist;
//! the README's configuration table lists every key the configuration has; and a run folder holds
//! what the README's *Records* list says.

mod support;
use s2es_common::config::{Algorithm, Config};
use s2es_common::files;
use s2es_common::runlock::LOCK_FILE;
use std::path::{Path, PathBuf};
use std::time::Duration;
use support::*;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn readme() -> String {
    std::fs::read_to_string(repo().join("README.md")).expect("README.md")
}

/// Whether `name` occurs in `text` whole, not inside a longer name (`es-exp-er` in `es-exp-er-x`).
fn names(text: &str, name: &str) -> bool {
    let part = |c: char| c.is_ascii_alphanumeric() || c == '-' || c == '_';
    text.match_indices(name).any(|(i, _)| {
        !text[..i].chars().next_back().is_some_and(part) && !text[i + name.len()..].chars().next().is_some_and(part)
    })
}

fn help(args: &[&str]) -> String {
    let o = s2es(args);
    assert!(o.status.success(), "s2es {args:?}: {}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8(o.stdout).expect("help is UTF-8")
}

/// The help paragraph of option `flag` (up to the next option), if the help has it.
fn option_help<'a>(text: &'a str, flag: &str) -> Option<String> {
    let mut lines = text.lines().skip_while(|l| !l.trim_start().starts_with(&format!("{flag} ")));
    let first = lines.next()?;
    let rest = lines.take_while(|l| !l.trim_start().starts_with('-') && !l.trim().is_empty());
    Some(std::iter::once(first).chain(rest).collect::<Vec<&'a str>>().join(" "))
}

/// The subcommands `s2es --help` lists (clap's own `help` aside).
fn commands() -> Vec<String> {
    help(&["--help"])
        .lines()
        .skip_while(|l| !l.starts_with("Commands:"))
        .skip(1)
        .take_while(|l| !l.trim().is_empty())
        .filter_map(|l| l.split_whitespace().next())
        .filter(|c| *c != "help")
        .map(String::from)
        .collect()
}

#[test]
fn every_command_help_names_every_algorithm_and_section_it_accepts() {
    let algorithms: Vec<&str> = Algorithm::ALL.iter().map(|a| a.name()).collect();
    // The sections as the configuration itself serializes, not the help's own list.
    let sections: Vec<String> =
        serde_json::to_value(Config::default()).unwrap().as_object().expect("a table").keys().cloned().collect();
    assert!(sections.len() >= 6 && sections.contains(&"etl".to_string()), "{sections:?}");
    let commands = commands();
    for expected in ["run", "show", "experiment", "report", "bench"] {
        assert!(commands.iter().any(|c| c == expected), "`s2es --help` lacks {expected}: {commands:?}");
    }
    let (mut takes_algo, mut takes_config) = (Vec::new(), Vec::new());
    for c in &commands {
        let text = help(&[c, "--help"]);
        if let Some(algo) = option_help(&text, "--algo") {
            takes_algo.push(c.as_str());
            for a in &algorithms {
                assert!(names(&algo, a), "`s2es {c} --help`: --algo does not name `{a}`: {algo}");
            }
        }
        if let Some(config) = option_help(&text, "--config") {
            takes_config.push(c.as_str());
            for s in &sections {
                assert!(names(&config, s), "`s2es {c} --help`: --config does not name section [{s}]: {config}");
            }
        }
        assert!(!text.contains("--set") || takes_config.contains(&c.as_str()), "{c}: --set without --config");
    }
    assert_eq!(takes_algo, ["run", "experiment", "bench"], "the commands with --algo");
    assert_eq!(takes_config, ["run", "experiment"], "the commands with --config");
}

/// Fenced code blocks apart from the rest of the text.
fn split_fences(text: &str) -> (String, String) {
    let (mut prose, mut code, mut fenced) = (String::new(), String::new(), false);
    for line in text.lines() {
        if line.trim_start().starts_with("```") {
            fenced = !fenced;
            continue;
        }
        let to = if fenced { &mut code } else { &mut prose };
        to.push_str(line);
        to.push('\n');
    }
    (prose, code)
}

/// Every file under `dir` (not target/ or .git/) whose name is `name`.
fn find_named(dir: &Path, name: &str) -> bool {
    std::fs::read_dir(dir).into_iter().flatten().flatten().any(|e| {
        let n = e.file_name();
        if e.file_type().is_ok_and(|t| t.is_dir()) {
            n != "target" && n != ".git" && find_named(&e.path(), name)
        } else {
            n == name
        }
    })
}

/// The hand-written docs whose repository paths and cargo commands are checked (the study's pages in
/// docs/results name run folders, and the pre-registration the folders its runs will write).
const DOCS: [&str; 5] =
    ["README.md", "docs/architecture.md", "docs/model.md", "docs/performance.md", "docs/protocol.md"];

/// The repository paths `doc` names that do not exist. In the README every inline code span with a
/// folder in it is a path; in docs/, which also name services and keys (`coord/world`), only a span
/// that starts with a top-level entry of the repository or ends in a source file's extension is.
fn missing_paths(doc: &str) -> (Vec<String>, usize) {
    let root = repo();
    let text = std::fs::read_to_string(root.join(doc)).unwrap_or_else(|e| panic!("{doc}: {e}"));
    let (prose, code) = split_fences(&text);
    // What a run writes (names from the code) and the folders the docs' commands write (their
    // --out): paths inside a run folder, not the repository. target/ is cargo's build output.
    let mut outside: Vec<String> =
        [files::CONFIG, files::EPISODES, files::SUMMARY, files::TRAFFIC_DIR, files::LOGS_DIR, files::TLS_DIR]
            .into_iter()
            .chain([LOCK_FILE, "checkpoints", "target"])
            .map(String::from)
            .collect();
    let words: Vec<&str> = text.split(|c: char| c.is_whitespace() || c == '`').collect();
    for w in words.windows(2).filter(|w| w[0] == "--out") {
        outside.push(w[1].split('/').next().unwrap().to_string());
    }
    let first = |p: &str| p.trim_start_matches("./").split('/').next().unwrap_or("").to_string();
    let top: Vec<String> = std::fs::read_dir(&root)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n != "target" && n != ".git")
        .collect();
    let source = |p: &str| [".rs", ".md", ".toml", ".py"].iter().any(|x| p.ends_with(x));
    let mut named: Vec<String> = Vec::new();
    // Inline code that reads as a path: no spaces or placeholders, a folder in it or a source file.
    for span in prose.split('`').skip(1).step_by(2) {
        let pathy = !span.is_empty()
            && !span.contains(|c: char| c.is_whitespace() || "<>*$…|[]()=:\"',;{}".contains(c))
            && (span.contains('/') || span.ends_with(".rs"))
            && (doc == "README.md" || top.contains(&first(span)) || source(span));
        if pathy && !span.starts_with('/') && !span.starts_with('-') {
            named.push(span.to_string());
        }
    }
    // Link targets, relative to the doc's own folder.
    let here = Path::new(doc).parent().unwrap_or(Path::new(""));
    for part in text.split("](").skip(1) {
        let target = part.split(')').next().unwrap_or("").split('#').next().unwrap_or("");
        if !target.is_empty() && !target.contains("://") {
            let joined = here.join(target);
            let normal: PathBuf = joined.components().fold(PathBuf::new(), |mut p, c| {
                match c {
                    std::path::Component::ParentDir if p.file_name().is_some() => {
                        p.pop();
                    }
                    c => p.push(c),
                }
                p
            });
            named.push(normal.display().to_string());
        }
    }
    // Elsewhere (prose and code blocks): words that start with a top-level entry of the repository.
    for word in format!("{prose}{code}").split(|c: char| c.is_whitespace() || "`()[]".contains(c)) {
        let word = word.split('#').next().unwrap_or("").trim_matches(|c: char| ",;:*\"'".contains(c));
        let word = word.trim_end_matches('.');
        if word.contains('/') && !word.contains('<') && top.contains(&first(word)) {
            named.extend(expand_braces(word));
        }
    }
    named.sort();
    named.dedup();
    let mut checked = 0;
    let mut missing = Vec::new();
    for p in &named {
        // A path above the repository is not one of its files.
        if p.starts_with("../") || outside.contains(&first(p)) {
            continue;
        }
        let exists = if p.contains('/') { root.join(p).exists() } else { find_named(&root, p) };
        if !exists {
            missing.push(p.clone());
        }
        checked += 1;
    }
    (missing, checked)
}

/// `a/{b,c}.rs` as a shell expands it: `a/b.rs`, `a/c.rs` (one group).
fn expand_braces(word: &str) -> Vec<String> {
    let Some((head, rest)) = word.split_once('{') else { return vec![word.to_string()] };
    let Some((alternatives, tail)) = rest.split_once('}') else { return vec![word.to_string()] };
    alternatives.split(',').map(|a| format!("{head}{a}{tail}")).collect()
}

#[test]
fn every_repository_path_the_docs_name_exists() {
    for doc in DOCS {
        let (missing, checked) = missing_paths(doc);
        assert!(missing.is_empty(), "{doc} names {missing:?}, which the repository does not hold");
        assert!(checked >= 3, "{doc}: too few paths found to check");
    }
}

/// `pattern` with `<name>` placeholders (each one path component or part of one) against `path`.
fn matches(pattern: &str, path: &str) -> bool {
    let Some(open) = pattern.find('<') else { return pattern == path };
    let close = pattern[open..].find('>').map(|i| open + i + 1).expect("a closed placeholder");
    let (lit, rest) = (&pattern[..open], &pattern[close..]);
    let Some(tail) = path.strip_prefix(lit) else { return false };
    (1..=tail.len())
        .filter(|&n| tail.is_char_boundary(n))
        .any(|n| !tail[..n].contains('/') && matches(rest, &tail[n..]))
}

/// The README's list of what `s2es run --out DIR` writes: (pattern below DIR, description).
fn readme_records() -> Vec<(String, String)> {
    let text = readme();
    let after = text.split_once("`s2es run --out DIR` writes").expect("the Records list").1;
    let block = after.split("```").nth(1).expect("a code block after it");
    block
        .lines()
        .filter_map(|l| l.trim().strip_prefix("DIR/"))
        .map(|l| {
            let (p, d) = l.split_once(' ').unwrap_or((l, ""));
            (p.to_string(), d.trim().to_string())
        })
        .collect()
}

/// Every file under `dir`, relative to it.
fn files_under(dir: &Path) -> Vec<String> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap().flatten() {
            if e.file_type().unwrap().is_dir() {
                stack.push(e.path());
            } else {
                out.push(e.path().strip_prefix(dir).unwrap().display().to_string());
            }
        }
    }
    out.sort();
    out
}

#[test]
fn a_run_folder_holds_what_the_readme_lists() {
    let records = readme_records();
    assert!(records.len() >= 8, "{records:?}");
    let dir = Scratch::new("records");
    let mut seen = vec![false; records.len()];
    for transport in ["inproc", "processes"] {
        let out = dir.s(transport);
        // `records.shares` adds the one file the README lists that a default run does not write.
        let args =
            ["run", "--transport", transport, "--agents", "2", "--episodes", "3", "--set", "records.shares=true"];
        let args = [&args[..], &["--out", &out]].concat();
        let o = s2es_within(&args, Duration::from_secs(60));
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let written = files_under(&dir.path(transport));
        for f in &written {
            let i = records.iter().position(|(p, _)| matches(p, f));
            let i = i.unwrap_or_else(|| panic!("{transport}: {f} is not in the README's Records list"));
            seen[i] = true;
        }
        // Per-process stderr files are the process transport's alone.
        assert_eq!(written.iter().any(|f| f.ends_with(".stderr")), transport == "processes", "{written:?}");
    }
    for ((p, d), seen) in records.iter().zip(seen) {
        assert!(seen || d.contains("failed run only"), "the README lists DIR/{p}, which no complete run wrote");
    }
    // --prepare-only: the lock, config.toml, a running summary, and empty traffic/ and logs/.
    let prepared = dir.path("prepared");
    let o = s2es(&["run", "--agents", "2", "--episodes", "3", "--out", &dir.s("prepared"), "--prepare-only"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(files_under(&prepared), [LOCK_FILE, files::CONFIG, files::SUMMARY]);
    for d in [files::TRAFFIC_DIR, files::LOGS_DIR] {
        assert_eq!(std::fs::read_dir(prepared.join(d)).unwrap().count(), 0, "{d}/ is empty");
    }
    assert_eq!(summary(&prepared)["status"], "running");
}

/// Every `cargo …` command line the docs give (inline code or a code block line), as its words.
fn cargo_commands(text: &str) -> Vec<Vec<String>> {
    let (prose, code) = split_fences(text);
    let mut lines: Vec<String> = prose.split('`').skip(1).step_by(2).map(String::from).collect();
    lines.extend(code.lines().map(String::from));
    let mut out = Vec::new();
    for line in lines {
        // `a && b`: each command on its own; a trailing `\` continues the line and is no word.
        for part in line.split("&&") {
            let words: Vec<String> = part.split_whitespace().filter(|w| *w != "\\").map(String::from).collect();
            if let Some(at) = words.iter().position(|w| w == "cargo") {
                out.push(words[at..].iter().take_while(|w| !w.starts_with('#') && *w != "--").cloned().collect());
            }
        }
    }
    out
}

/// The workspace's packages (and the Python package's): name → (target kind, target name) and features.
fn packages() -> std::collections::BTreeMap<String, (Vec<(String, String)>, Vec<String>)> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let o = std::process::Command::new(cargo)
        .current_dir(repo())
        .args(["metadata", "--offline", "--no-deps", "--format-version", "1"])
        .output()
        .expect("cargo metadata runs");
    assert!(o.status.success(), "cargo metadata: {}", String::from_utf8_lossy(&o.stderr));
    let meta: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let mut out = std::collections::BTreeMap::new();
    for p in meta["packages"].as_array().unwrap() {
        let targets = p["targets"]
            .as_array()
            .unwrap()
            .iter()
            .flat_map(|t| {
                let name = t["name"].as_str().unwrap().to_string();
                t["kind"].as_array().unwrap().iter().map(move |k| (k.as_str().unwrap().to_string(), name.clone()))
            })
            .collect();
        let features = p["features"].as_object().unwrap().keys().cloned().collect();
        out.insert(p["name"].as_str().unwrap().to_string(), (targets, features));
    }
    out
}

/// What is wrong with one cargo command line, if anything: a package, target or feature it names
/// that the workspace does not have.
fn cargo_command_error(
    words: &[String],
    packages: &std::collections::BTreeMap<String, (Vec<(String, String)>, Vec<String>)>,
) -> Option<String> {
    let value =
        |flag: &str| -> Vec<&str> { words.windows(2).filter(|w| w[0] == flag).map(|w| w[1].as_str()).collect() };
    let mut chosen: Vec<&str> = value("-p");
    chosen.extend(value("--package"));
    for p in &chosen {
        if !packages.contains_key(*p) {
            return Some(format!("no package {p}"));
        }
    }
    // No -p: the root package (what `cargo test --test X` reaches) or, with --workspace, any.
    let all: Vec<&str> = packages.keys().map(String::as_str).collect();
    let scope: Vec<&str> = match (chosen.is_empty(), words.iter().any(|w| w == "--workspace")) {
        (false, _) => chosen,
        (true, true) => all,
        (true, false) => vec!["s2es-tests"],
    };
    for (flag, kind) in [("--bench", "bench"), ("--test", "test"), ("--bin", "bin")] {
        for name in value(flag) {
            let found = scope.iter().any(|p| packages[*p].0.iter().any(|(k, n)| k == kind && n == name));
            if !found {
                return Some(format!("no {kind} target {name} in {scope:?}"));
            }
        }
    }
    for features in value("--features") {
        for f in features.split(',') {
            if !scope.iter().any(|p| packages[*p].1.iter().any(|x| x == f)) {
                return Some(format!("no feature {f} in {scope:?}"));
            }
        }
    }
    None
}

#[test]
fn every_cargo_command_the_docs_name_has_its_package_and_target() {
    let packages = packages();
    let mut checked = 0;
    for doc in DOCS {
        let text = std::fs::read_to_string(repo().join(doc)).unwrap();
        for words in cargo_commands(&text) {
            if let Some(e) = cargo_command_error(&words, &packages) {
                panic!("{doc}: `{}`: {e}", words.join(" "));
            }
            checked += 1;
        }
    }
    assert!(checked >= 6, "too few cargo commands found: {checked}");
    // The check itself: a moved bench and a missing package are named.
    let words = |s: &str| s.split(' ').map(String::from).collect::<Vec<_>>();
    assert!(cargo_command_error(&words("cargo bench -p s2es-common --bench iox_ops"), &packages).is_some());
    assert!(cargo_command_error(&words("cargo test -p s2es-nothing"), &packages).is_some());
    assert!(cargo_command_error(&words("cargo test --test golden"), &packages).is_none());
}

#[test]
fn the_readme_configuration_table_lists_every_key_and_no_other() {
    let keys = s2es_common::config::build::ConfigBuilder::new().keys();
    let text = readme();
    let table = text.split_once("## Configuration reference").expect("the configuration reference").1;
    let mut listed: Vec<String> = table
        .lines()
        .skip_while(|l| !l.starts_with('|'))
        .take_while(|l| l.starts_with('|'))
        .filter_map(|l| l.split('|').nth(1))
        .flat_map(|cell| cell.split('`').skip(1).step_by(2).map(String::from).collect::<Vec<_>>())
        .collect();
    listed.sort();
    listed.dedup();
    let missing: Vec<&String> = keys.iter().filter(|k| !listed.contains(k)).collect();
    let unknown: Vec<&String> = listed.iter().filter(|k| !keys.contains(k)).collect();
    assert!(missing.is_empty(), "the README's configuration table lacks {missing:?}");
    assert!(unknown.is_empty(), "the README's configuration table lists {unknown:?}, which are no keys");
    assert!(keys.len() >= 40, "{keys:?}");
}
