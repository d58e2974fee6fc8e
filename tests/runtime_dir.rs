//! Where a user's iceoryx2 roots live: `S2ES_RUNTIME_DIR` first, accepted only as a private folder of
//! this user, so a folder another user planted (or made writable) is refused in one line that names
//! the owner and the way out (issue 21, part 4).

mod support;

use std::os::unix::fs::PermissionsExt;
use std::process::Command;
use support::{Scratch, bin_dir};

fn run_with_runtime_dir(dir: &str, out: &str) -> std::process::Output {
    Command::new(bin_dir().join("s2es"))
        .args([
            "run",
            "--algo",
            "s2es-q",
            "--agents",
            "2",
            "--bombs",
            "2",
            "--episodes",
            "3",
            "--seed",
            "1",
            "--out",
            out,
        ])
        .env("S2ES_RUNTIME_DIR", dir)
        .output()
        .expect("s2es runs")
}

#[test]
fn a_private_runtime_dir_is_used_and_a_writable_one_refused() {
    let tmp = Scratch::new("runtime");
    let dir = format!("/tmp/s2es-rt{}", std::process::id());
    let _ = std::fs::remove_dir_all(&dir);
    let ok = run_with_runtime_dir(&dir, &tmp.s("ok"));
    assert!(ok.status.success(), "{}", String::from_utf8_lossy(&ok.stderr));
    let mode = std::fs::metadata(&dir).expect("the runtime folder was made").permissions().mode();
    assert_eq!(mode & 0o777, 0o700, "made private");
    // Another user's kind of folder: writable by everyone.
    std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o777)).unwrap();
    let refused = run_with_runtime_dir(&dir, &tmp.s("refused"));
    let err = String::from_utf8_lossy(&refused.stderr);
    assert!(!refused.status.success(), "a world-writable runtime folder was used");
    assert!(err.contains(&format!("{dir} is not a private folder")) && err.contains("S2ES_RUNTIME_DIR"), "{err}");
    let long = format!("/tmp/s2es-a-runtime-folder-too-long-{}", std::process::id());
    let refused = run_with_runtime_dir(&long, &tmp.s("long"));
    let err = String::from_utf8_lossy(&refused.stderr);
    assert!(!refused.status.success() && err.contains("characters long"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_dir_all(&long);
}

#[test]
fn an_out_folder_others_can_write_is_refused_untouched() {
    let tmp = Scratch::new("shared-out");
    let shared = tmp.path("shared");
    std::fs::create_dir_all(&shared).unwrap();
    std::fs::set_permissions(&shared, std::fs::Permissions::from_mode(0o777)).unwrap();
    for out in [tmp.s("shared/run"), tmp.s("shared")] {
        let o = support::s2es(&["run", "--transport", "inproc", "--agents", "2", "--episodes", "2", "--out", &out]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{out}: {err}");
        assert!(err.contains("can be written by other users (mode 777)"), "{out}: {err}");
        assert!(!std::path::Path::new(&out).join("config.toml").exists(), "{out}: written");
    }
    // A link planted in place of the logs folder of an existing run folder.
    let run = tmp.path("mine");
    std::fs::create_dir_all(&run).unwrap();
    std::os::unix::fs::symlink(tmp.path("elsewhere"), run.join("logs")).unwrap();
    std::fs::create_dir_all(tmp.path("elsewhere")).unwrap();
    let o =
        support::s2es(&["run", "--transport", "inproc", "--agents", "2", "--episodes", "2", "--out", &tmp.s("mine")]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("it is a link, not a folder"), "{err}");
    assert!(std::fs::read_dir(tmp.path("elsewhere")).unwrap().next().is_none(), "written through the link");
}
