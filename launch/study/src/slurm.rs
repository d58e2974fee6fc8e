//! `s2es experiment … --slurm FILE`: the sweep as an sbatch job array that a user submits as is. Array
//! task i runs shard i+1 of N (`--shard`), one run at a time, with the CPUs one run of the grid takes;
//! every task writes into the same sweep folder (a shared file system), and `s2es report` reads the
//! shards' run folders together. Resubmitting resumes: complete runs are skipped.

use crate::experiment::RunSpec;
use s2es_common::config::TransportKind;
use std::path::{Path, PathBuf};

/// Slurm's default `MaxArraySize` is 1001: indices 0..=1000.
pub const MAX_TASKS: usize = 1000;
/// Where each array task's stdout and stderr go, inside the sweep folder.
pub const LOG_DIR: &str = "slurm-logs";

/// Why no script was written.
#[derive(Debug, thiserror::Error)]
pub enum SlurmError {
    #[error("--tasks must be in 1..={max}, got {got}")]
    Tasks { got: usize, max: usize },
    #[error("{what} `{path}`: a Slurm script cannot name a path with whitespace or `%` in #SBATCH lines")]
    Path { what: &'static str, path: String },
    #[error("--sbatch `{0}`: expected one option starting with `-`, on one line")]
    Option(String),
    #[error("cannot find the s2es binary: {0}")]
    Exe(std::io::Error),
    #[error("cannot write {path}: {source}")]
    Write { path: String, source: std::io::Error },
}

/// A path made absolute against the current folder (array tasks start elsewhere).
pub fn absolute(p: &Path) -> PathBuf {
    std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf())
}

/// What the script runs.
#[derive(Debug, Clone)]
pub struct Job {
    /// `s2es experiment` arguments, without `--jobs`, `--shard` and `--out`.
    pub argv: Vec<String>,
    pub out: PathBuf,
    pub runs: usize,
    /// CPUs of one run: with the process transport its world and every tank, else one.
    pub cpus: u32,
    pub name: String,
}

impl Job {
    pub fn new(runs: &[RunSpec], argv: Vec<String>, out: &Path, transport: TransportKind) -> Job {
        let widest = runs.iter().map(|r| r.scenario.agents).max().unwrap_or(1);
        let cpus = if transport == TransportKind::InProcess { 1 } else { widest + 1 };
        let name = format!("s2es-{}", argv.first().map_or("experiment", String::as_str));
        Job { argv, out: absolute(out), runs: runs.len(), cpus, name }
    }

    /// The script's text for `exe`, with `tasks` array tasks and the extra `#SBATCH` options.
    pub fn render(&self, exe: &Path, tasks: usize, extra: &[String]) -> String {
        let out = self.out.display().to_string();
        let logs = format!("{out}/{LOG_DIR}");
        let mut s = String::from("#!/bin/bash\n");
        s.push_str(&format!(
            "# s2es: {} runs as a Slurm job array; task i runs shard i+1 of {tasks}.\n# Submit as is: sbatch {}\n# Resubmitting resumes (complete runs are skipped). Afterwards: s2es report {out}\n",
            self.runs,
            "<this file>"
        ));
        s.push_str(&format!("#SBATCH --job-name={}\n", self.name));
        s.push_str(&format!("#SBATCH --array=0-{}\n", tasks - 1));
        s.push_str("#SBATCH --ntasks=1\n");
        s.push_str(&format!("#SBATCH --cpus-per-task={}\n", self.cpus));
        s.push_str(&format!("#SBATCH --output={logs}/task_%a.out\n#SBATCH --error={logs}/task_%a.err\n"));
        for o in extra {
            s.push_str(&format!("#SBATCH {o}\n"));
        }
        s.push_str("set -euo pipefail\n");
        let mut cmd: Vec<String> = vec![quote(&exe.display().to_string()), quote("experiment")];
        cmd.extend(self.argv.iter().map(|a| quote(a)));
        cmd.extend([quote("--jobs"), quote("1"), quote("--shard")]);
        cmd.push(format!("\"$((SLURM_ARRAY_TASK_ID + 1))/{tasks}\""));
        cmd.extend([quote("--out"), quote(&out)]);
        s.push_str(&format!("exec {}\n", cmd.join(" ")));
        s
    }

    /// Write the script (executable) and the log folder; returns what to tell the user.
    /// `tasks`: array tasks (default: one per run, at most [`MAX_TASKS`]); `sbatch`: extra options.
    pub fn write(&self, script: &Path, tasks: Option<usize>, sbatch: &[String]) -> Result<String, SlurmError> {
        let tasks = tasks.unwrap_or(self.runs.min(MAX_TASKS));
        let max = self.runs.min(MAX_TASKS);
        if tasks == 0 || tasks > max {
            return Err(SlurmError::Tasks { got: tasks, max });
        }
        let out = self.out.display().to_string();
        if out.chars().any(|c| c.is_whitespace() || c == '%') {
            return Err(SlurmError::Path { what: "--out", path: out });
        }
        if let Some(bad) = sbatch.iter().find(|o| !o.starts_with('-') || o.contains('\n')) {
            return Err(SlurmError::Option(bad.clone()));
        }
        let exe = std::env::current_exe().map_err(SlurmError::Exe)?;
        let logs = self.out.join(LOG_DIR);
        let werr = |path: &Path| {
            let path = path.display().to_string();
            move |source| SlurmError::Write { path, source }
        };
        std::fs::create_dir_all(&logs).map_err(werr(&logs))?;
        std::fs::write(script, self.render(&exe, tasks, sbatch)).map_err(werr(script))?;
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(script, std::fs::Permissions::from_mode(0o755)).map_err(werr(script))?;
        Ok(format!(
            "wrote {}: {} runs in {tasks} array tasks, {} CPUs each, logs in {}\nsubmit it with: sbatch {}\nthen: s2es report {out}",
            script.display(),
            self.runs,
            self.cpus,
            logs.display(),
            script.display()
        ))
    }
}

/// One shell word, single-quoted unless it is plainly safe.
fn quote(s: &str) -> String {
    if !s.is_empty() && s.chars().all(|c| c.is_ascii_alphanumeric() || "-_./=,:+@".contains(c)) {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', "'\\''"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiment::Experiment;

    #[test]
    fn the_script_runs_one_shard_per_array_task() {
        let runs = Experiment::Ablations.runs(&crate::experiment::Seeds::first(2), 100);
        let argv =
            vec!["grid".to_string(), "--vary".into(), "transfer.b=1000,5000".into(), "--set".into(), "a b='c'".into()];
        let job = Job::new(&runs, argv, Path::new("/data/sweep"), TransportKind::Iceoryx);
        assert_eq!(job.cpus, 6, "5 tanks and the world");
        let text = job.render(Path::new("/opt/s2es"), 4, &["--partition=cpu".into()]);
        assert!(text.starts_with("#!/bin/bash\n"));
        for line in [
            "#SBATCH --array=0-3",
            "#SBATCH --cpus-per-task=6",
            "#SBATCH --output=/data/sweep/slurm-logs/task_%a.out",
            "#SBATCH --partition=cpu",
            "exec /opt/s2es experiment grid --vary transfer.b=1000,5000 --set 'a b='\\''c'\\''' --jobs 1 --shard \"$((SLURM_ARRAY_TASK_ID + 1))/4\" --out /data/sweep",
        ] {
            assert!(text.lines().any(|l| l == line), "{line}\n{text}");
        }
        assert_eq!(Job::new(&runs, vec![], Path::new("/x"), TransportKind::InProcess).cpus, 1);
    }
}
