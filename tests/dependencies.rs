//! Which crate links what: the logic links no transport, so that the Python package, or a binding of the
//! learner alone, holds no second iceoryx2 beside iceoryx2's own Python package. Read from `cargo tree`
//! (offline: the test's own build fetched everything) and from the Python package's lock file, which its
//! build (`maturin`, `--locked`) follows.

use std::path::Path;
use std::process::Command;

/// The packages `cargo tree -p <package> <extra>` lists (normal dependencies, the package itself included).
fn tree(package: &str, extra: &[&str]) -> Vec<String> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let o = Command::new(cargo)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(["tree", "--offline", "--locked", "-e", "normal", "--prefix", "none", "--format", "{p}", "-p", package])
        .args(extra)
        .output()
        .expect("cargo tree runs");
    assert!(o.status.success(), "cargo tree -p {package}: {}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8_lossy(&o.stdout).lines().filter_map(|l| l.split_whitespace().next()).map(String::from).collect()
}

fn transports_in(packages: &[String]) -> Vec<&String> {
    packages
        .iter()
        .filter(|p| ["iceoryx2", "zenoh", "s2es-iox", "s2es-zenoh", "s2es-link"].contains(&p.as_str()))
        .collect()
}

#[test]
fn the_logic_links_no_transport() {
    for (package, extra) in [
        ("s2es-common", &[][..]),
        ("s2es-transport", &[][..]),
        ("s2es-world", &["--no-default-features"][..]),
        ("s2es-agent", &["--no-default-features"][..]),
        // Reading run folders back needs neither the launcher nor a transport (issue 31, item 1).
        ("s2es-analysis", &[][..]),
    ] {
        let packages = tree(package, extra);
        assert!(packages.len() > 3, "{package}: {packages:?}");
        assert!(transports_in(&packages).is_empty(), "{package} {extra:?} links {:?}", transports_in(&packages));
    }
    // And the processes do: the test would pass on a tree that lists nothing.
    assert!(!transports_in(&tree("s2es-agent", &[])).is_empty());
}

#[test]
fn the_analysis_does_not_depend_on_the_launcher() {
    let packages = tree("s2es-analysis", &[]);
    assert!(packages.iter().any(|p| p == "s2es-study"), "{packages:?}");
    assert!(!packages.iter().any(|p| p == "s2es-launch"), "s2es-analysis depends on s2es-launch: {packages:?}");
    // The study's sweeps do run processes through the launcher: the check can fail.
    assert!(tree("s2es-study", &[]).iter().any(|p| p == "s2es-launch"));
}

#[test]
fn the_python_package_links_no_iceoryx2() {
    let lock = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("python/Cargo.lock")).unwrap();
    let names: Vec<String> =
        lock.lines().filter_map(|l| l.strip_prefix("name = \"")).map(|n| n.trim_end_matches('"').to_string()).collect();
    assert!(names.iter().any(|n| n == "s2es-world") && names.iter().any(|n| n == "pyo3"), "{names:?}");
    let found: Vec<&String> = names.iter().filter(|n| n.starts_with("iceoryx2") || n.starts_with("zenoh")).collect();
    assert!(found.is_empty(), "python/Cargo.lock holds {found:?}");
    assert!(transports_in(&names).is_empty(), "python/Cargo.lock holds {:?}", transports_in(&names));
}

#[test]
fn only_the_link_the_backends_and_the_tests_name_a_backend() {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let o = Command::new(cargo)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(["metadata", "--offline", "--locked", "--no-deps", "--format-version", "1"])
        .output()
        .expect("cargo metadata runs");
    assert!(o.status.success(), "cargo metadata: {}", String::from_utf8_lossy(&o.stderr));
    let meta: serde_json::Value = serde_json::from_slice(&o.stdout).expect("cargo metadata's JSON");
    let backends = ["iceoryx2", "zenoh", "s2es-iox", "s2es-zenoh"];
    // The backends themselves (the Zenoh crate's tests run an iceoryx2-free world), the link, and the
    // end-to-end tests, whose fake tank speaks the wire it attacks.
    let allowed = ["s2es-iox", "s2es-zenoh", "s2es-link", "s2es-tests"];
    let mut naming = Vec::new();
    for p in meta["packages"].as_array().expect("packages") {
        let name = p["name"].as_str().unwrap_or_default();
        for d in p["dependencies"].as_array().into_iter().flatten() {
            let dep = d["name"].as_str().unwrap_or_default();
            // s2es-common's iceoryx2 is the payloads' derive alone, optional, which s2es-iox turns on.
            let derive_only = name == "s2es-common" && d["optional"].as_bool() == Some(true);
            if backends.contains(&dep) && d["kind"].is_null() && !derive_only {
                naming.push(format!("{name} -> {dep}"));
            }
        }
    }
    assert!(naming.iter().any(|n| n.starts_with("s2es-link ")), "the check sees the link's: {naming:?}");
    let strays: Vec<&String> =
        naming.iter().filter(|n| !allowed.iter().any(|a| n.starts_with(&format!("{a} ")))).collect();
    assert!(strays.is_empty(), "a crate besides the link and the backends names a backend: {strays:?}");
}
