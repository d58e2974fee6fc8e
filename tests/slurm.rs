//! `s2es experiment grid … --slurm FILE` on a real one-node Slurm (Debian's slurm-wlm and munge):
//! munged, slurmctld and slurmd start on localhost with every file in the test's temporary folder,
//! the generated script is submitted as is, and the merged report of the array's shards must equal
//! that of the same grid run without Slurm. A guard stops every daemon and job process it started,
//! by pid, even when the test fails. Ignored by plain `cargo test` (it needs the Slurm and munge
//! binaries and root); `.ci/run` installs them and runs it with `--ignored`.

mod support;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};
use support::*;

/// Starts and stops the daemons; on drop, cancels the job, stops every daemon (SIGTERM, then
/// SIGKILL) and any process still holding a file of the temporary folder (a job step), all by pid.
struct Cluster {
    dir: PathBuf,
    conf: PathBuf,
    daemons: Vec<(&'static str, Child)>,
    job: Option<String>,
}

impl Cluster {
    fn client(&self, program: &str) -> Command {
        let mut c = Command::new(program);
        c.env("SLURM_CONF", &self.conf);
        c
    }

    fn start(&mut self, name: &'static str, program: &str, args: &[&str]) {
        let log = std::fs::File::create(self.dir.join(format!("{name}.stderr"))).unwrap();
        let child = self
            .client(program)
            .args(args)
            .stdin(Stdio::null())
            .stdout(log.try_clone().unwrap())
            .stderr(log)
            .spawn()
            .unwrap_or_else(|e| panic!("cannot start {program}: {e} (install slurm-wlm and munge)"));
        self.daemons.push((name, child));
    }

    /// Every daemon still running, or a panic naming the one that stopped and its log.
    fn check_alive(&mut self) {
        let stopped = self.daemons.iter_mut().find_map(|(name, c)| c.try_wait().ok().flatten().map(|s| (*name, s)));
        if let Some((name, status)) = stopped {
            panic!("{name} stopped ({status}): {}", self.logs());
        }
    }

    fn logs(&self) -> String {
        let mut s = String::new();
        for f in ["munged.stderr", "munged.log", "slurmctld.stderr", "slurmctld.log", "slurmd.stderr", "slurmd.log"] {
            if let Ok(t) = std::fs::read_to_string(self.dir.join(f)) {
                let tail: Vec<&str> = t.lines().rev().take(15).collect();
                s.push_str(&format!("\n--- {f}\n{}", tail.into_iter().rev().collect::<Vec<_>>().join("\n")));
            }
        }
        s
    }

    /// Waits, bounded, until `done` holds; the daemons' logs explain a timeout.
    fn wait_for(&mut self, what: &str, limit: Duration, mut done: impl FnMut(&Cluster) -> bool) {
        let start = Instant::now();
        while !done(self) {
            self.check_alive();
            assert!(start.elapsed() < limit, "{what}: not within {limit:?}{}", self.logs());
            std::thread::sleep(Duration::from_millis(200));
        }
    }
}

/// Pids of processes whose working folder or an open file is inside `dir`.
fn holders(dir: &Path) -> Vec<i32> {
    let me = std::process::id() as i32;
    let mut pids = Vec::new();
    for e in std::fs::read_dir("/proc").into_iter().flatten().flatten() {
        let Ok(pid) = e.file_name().to_string_lossy().parse::<i32>() else { continue };
        if pid == me {
            continue;
        }
        let inside = |p: PathBuf| std::fs::read_link(p).is_ok_and(|t| t.starts_with(dir));
        let fds = std::fs::read_dir(e.path().join("fd")).into_iter().flatten().flatten();
        if inside(e.path().join("cwd")) || fds.into_iter().any(|fd| inside(fd.path())) {
            pids.push(pid);
        }
    }
    pids
}

impl Drop for Cluster {
    fn drop(&mut self) {
        if let Some(job) = &self.job {
            let _ = self.client("scancel").arg(job).status();
        }
        for (_, child) in self.daemons.iter_mut().rev() {
            unsafe { libc::kill(child.id() as i32, libc::SIGTERM) };
            let start = Instant::now();
            while matches!(child.try_wait(), Ok(None)) && start.elapsed() < Duration::from_secs(5) {
                std::thread::sleep(Duration::from_millis(50));
            }
            let _ = child.kill();
            let _ = child.wait();
        }
        for pid in holders(&self.dir) {
            unsafe { libc::kill(pid, libc::SIGKILL) };
        }
    }
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

fn short_hostname() -> String {
    let mut buf = [0u8; 256];
    let rc = unsafe { libc::gethostname(buf.as_mut_ptr() as *mut libc::c_char, buf.len()) };
    assert_eq!(rc, 0, "gethostname");
    let name = String::from_utf8_lossy(&buf[..buf.iter().position(|&b| b == 0).unwrap_or(0)]).into_owned();
    name.split('.').next().unwrap_or("localhost").to_string()
}

fn ok(o: Output, what: &str) -> String {
    assert!(o.status.success(), "{what}: {}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// Entries of the folders a Slurm or munge installation writes to by default: none may appear.
fn system_entries() -> Vec<PathBuf> {
    let dirs =
        ["/var/spool", "/var/log", "/var/lib", "/run", "/etc/slurm", "/etc/munge", "/var/log/slurm", "/var/log/munge"];
    let mut v: Vec<PathBuf> = dirs
        .iter()
        .flat_map(|d| std::fs::read_dir(d).into_iter().flatten().flatten().map(|e| e.path()))
        .filter(|p| {
            let n = p.to_string_lossy();
            n.contains("slurm") || n.contains("munge")
        })
        .collect();
    v.sort();
    v
}

fn slurm_conf(dir: &Path, host: &str) -> String {
    let d = dir.display();
    format!(
        "ClusterName=s2estest\nSlurmctldHost={host}(127.0.0.1)\nSlurmUser=root\nSlurmdUser=root\n\
         SlurmctldPort={}\nSlurmdPort={}\nAuthType=auth/munge\nAuthInfo=socket={d}/munge.socket\n\
         CredType=cred/munge\nStateSaveLocation={d}/state\nSlurmdSpoolDir={d}/spool\n\
         SlurmctldPidFile={d}/slurmctld.pid\nSlurmdPidFile={d}/slurmd.pid\nSlurmctldLogFile={d}/slurmctld.log\n\
         SlurmdLogFile={d}/slurmd.log\nProctrackType=proctrack/linuxproc\nTaskPlugin=task/none\n\
         JobAcctGatherType=jobacct_gather/none\nAccountingStorageType=accounting_storage/none\n\
         JobCompType=jobcomp/none\nSchedulerType=sched/builtin\nSelectType=select/cons_tres\n\
         SelectTypeParameters=CR_CPU\nMpiDefault=none\nReturnToService=2\n\
         SlurmdParameters=config_overrides\nMinJobAge=600\n\
         NodeName=s2esnode NodeAddr=127.0.0.1 CPUs=8 State=UNKNOWN\n\
         PartitionName=s2es Nodes=s2esnode Default=YES MaxTime=INFINITE State=UP\n",
        free_port(),
        free_port()
    )
}

/// The grid of the test; with `extra`, e.g. `--slurm FILE`.
fn grid(out: &Path, extra: &[&str]) -> Output {
    let out = out.display().to_string();
    let mut args =
        vec!["experiment", "grid", "--algo", "s2es-q,s2es-h", "--scenario", "2x3", "--vary", "transfer.b=100,200"];
    args.extend(["--runs", "2", "--episodes", "40", "--transport", "processes", "--out", &out]);
    args.extend_from_slice(extra);
    s2es(&args)
}

#[test]
#[ignore = "needs slurm-wlm, munge and root: run by .ci/run with --ignored"]
fn a_grid_submitted_to_slurm_as_is_reports_what_it_reports_without_slurm() {
    let started = Instant::now();
    let before = system_entries();
    let scratch = Scratch::new("slurm");
    let dir = scratch.0.clone();
    for sub in ["state", "spool"] {
        std::fs::create_dir_all(dir.join(sub)).unwrap();
    }
    let conf = dir.join("slurm.conf");
    std::fs::write(&conf, slurm_conf(&dir, &short_hostname())).unwrap();
    let mut c = Cluster { dir: dir.clone(), conf: conf.clone(), daemons: Vec::new(), job: None };
    let key = dir.join("munge.key");
    ok(Command::new("mungekey").args(["-c", "-f", "-b", "1024", "-k"]).arg(&key).output().unwrap(), "mungekey");
    let d = dir.display().to_string();
    c.start(
        "munged",
        "munged",
        &[
            "-F",
            "-f",
            &format!("--key-file={}", key.display()),
            &format!("--socket={d}/munge.socket"),
            &format!("--log-file={d}/munged.log"),
            &format!("--pid-file={d}/munged.pid"),
            &format!("--seed-file={d}/munged.seed"),
        ],
    );
    c.wait_for("munged's socket", Duration::from_secs(20), |c| c.dir.join("munge.socket").exists());
    let conf_s = conf.display().to_string();
    c.start("slurmctld", "slurmctld", &["-D", "-i", "-f", &conf_s]);
    c.start("slurmd", "slurmd", &["-D", "-N", "s2esnode", "-f", &conf_s]);
    c.wait_for("the node idle", Duration::from_secs(60), |c| {
        c.client("sinfo")
            .args(["-h", "-o", "%t"])
            .output()
            .is_ok_and(|o| String::from_utf8_lossy(&o.stdout).trim() == "idle")
    });

    // The script, written by s2es and submitted untouched.
    let out = dir.join("sweep");
    let script = dir.join("grid.sbatch");
    let wrote = ok(grid(&out, &["--slurm", &script.display().to_string(), "--tasks", "3"]), "--slurm");
    assert!(wrote.contains("8 runs in 3 array tasks, 3 CPUs each"), "{wrote}");
    assert!(!out.join("s2es-q__16x16_a2_b3__transfer.b=100").exists(), "writing the script runs nothing");
    let id = ok(c.client("sbatch").arg("--parsable").arg(&script).output().unwrap(), "sbatch").trim().to_string();
    c.job = Some(id.clone());
    c.wait_for("the array", Duration::from_secs(300), |c| {
        c.client("squeue").args(["-h", "-j", &id]).output().is_ok_and(|o| o.status.success() && o.stdout.is_empty())
    });
    let jobs = ok(c.client("scontrol").args(["show", "job", &id]).output().unwrap(), "scontrol");
    let states: Vec<&str> = jobs.split_whitespace().filter(|w| w.starts_with("JobState=")).collect();
    let logs = || {
        (0..3)
            .map(|i| std::fs::read_to_string(out.join(format!("slurm-logs/task_{i}.err"))).unwrap_or_default())
            .collect::<Vec<_>>()
            .join("\n")
    };
    assert_eq!(states, vec!["JobState=COMPLETED"; 3], "{jobs}\n{}", logs());
    for i in 0..3 {
        let log = std::fs::read_to_string(out.join(format!("slurm-logs/task_{i}.out"))).unwrap();
        assert!(log.contains(&format!("in shard {}/3 of 8", i + 1)), "task {i}: {log}");
    }

    // The same grid without Slurm; both reports' records-derived files are equal byte for byte.
    let plain = dir.join("plain");
    ok(grid(&plain, &["--jobs", "2"]), "the grid without Slurm");
    for (sweep, report) in [(&out, dir.join("report_slurm")), (&plain, dir.join("report_plain"))] {
        let r = s2es(&["report", &sweep.display().to_string(), "--out", &report.display().to_string()]);
        assert!(ok(r, "report").contains("8 runs in 4 groups"), "{}", sweep.display());
    }
    for f in ["curves.csv", "frontier.csv", "frontier.md"] {
        let a = std::fs::read(dir.join("report_slurm").join(f)).unwrap();
        let b = std::fs::read(dir.join("report_plain").join(f)).unwrap();
        assert!(a == b, "{f} differs between the Slurm and the plain grid");
    }
    drop(c);
    assert!(holders(&dir).is_empty(), "a process outlived the guard");
    assert_eq!(system_entries(), before, "files outside the temporary folder");
    eprintln!("slurm test: {:.1} s", started.elapsed().as_secs_f64());
}
