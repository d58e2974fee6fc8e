//! Runs over Zenoh (`transport.kind = zenoh`), on this machine or across hosts: the endpoints and
//! key prefix a run uses, the commands that start it on several hosts (`--prepare-only`), and
//! `s2es collect`, which gathers every host's records into one run folder.

use s2es_common::Config;
use s2es_common::config::{RecordFormat, ZenohSettings};
use s2es_common::failure::Failure;
use s2es_common::names::agent_name;
use s2es_common::records::{EpisodeRow, RunStatus, Summary, TrafficRow, check_traffic};
use s2es_common::{csvfile, files};
use std::path::{Path, PathBuf};

/// What `s2es run` fixes before it writes `config.toml`: a key prefix of the run folder, and a free
/// port when the listen endpoint says 0 (only on this machine: a run across hosts needs a port that
/// every tank knows in advance). Every host then reads the same settings.
pub fn resolve(mut cfg: Config, out: &Path, across_hosts: bool) -> Result<Config, String> {
    let z = &mut cfg.transport.zenoh;
    if z.prefix.is_empty() {
        z.prefix = ZenohSettings::derived_prefix(out);
    }
    if let Some(host) = z.listen.strip_suffix(":0") {
        if across_hosts {
            return Err(format!(
                "invalid configuration: transport.zenoh.listen: `{}` has port 0, which tanks on other hosts cannot \
                 know; give a port, e.g. --set transport.zenoh.listen=tcp/0.0.0.0:7447",
                z.listen
            ));
        }
        let bind = host.trim_start_matches("tcp/").trim_start_matches('[').trim_end_matches(']');
        let port = std::net::TcpListener::bind((bind, 0))
            .and_then(|l| l.local_addr())
            .map_err(|e| format!("invalid configuration: transport.zenoh.listen: cannot bind {}: {e}", z.listen))?
            .port();
        z.listen = format!("{host}:{port}");
    }
    if across_hosts && z.connect.is_empty() {
        return Err(format!(
            "invalid configuration: transport.zenoh.connect: a run across hosts needs the world's address as the tanks \
             reach it, e.g. --set transport.zenoh.connect=tcp/<world host>:{}",
            z.listen.rsplit(':').next().unwrap_or("7447")
        ));
    }
    Ok(cfg)
}

/// The commands of a run across hosts: what to copy where (the credentials of each process to its
/// own host only), what to start on each host, and how to gather the records afterwards.
pub fn hand_start(cfg: &Config, run: &Path, world: &Path, agent: &Path) -> String {
    let z = &cfg.transport.zenoh;
    let (run, config) = (run.display(), run.join(files::CONFIG));
    let copy = if z.insecure {
        format!(
            "1. on every other host: mkdir -p {run} and copy {} there (it is all a host needs)\n   \
             warning: transport.zenoh.insecure: plain TCP, anyone who reaches {} can read and write this run\n",
            config.display(),
            z.listen
        )
    } else {
        format!(
            "1. on every other host: mkdir -p {run}/{tls} && chmod 700 {run}/{tls}, and copy {} and {run}/{ca} there;\n   \
             to each tank's host only its own {run}/{tls}/agent_<i>.pem and agent_<i>.key (the .key files are \
             secret: mode 600, on no host but this one and their tank's)\n",
            config.display(),
            tls = files::TLS_DIR,
            ca = files::TLS_CA,
        )
    };
    let mut text = format!(
        "prepared {run} for a Zenoh run (key prefix {}{}).\n{copy}\
         2. on the world's host, first (listens on {}):\n  {} --run {run}\n\
         3. on each tank's host, one command per tank (they connect to {}):\n",
        z.prefix,
        if z.insecure { ", plain TCP" } else { ", TLS with the run's own certificates" },
        z.listen,
        world.display(),
        z.connect_endpoint(),
    );
    for i in 0..cfg.run.agents {
        text.push_str(&format!("  {} --run {run} --id {i}\n", agent.display()));
    }
    text.push_str(&format!(
        "4. afterwards, on the world's host: copy each tank host's folder here (e.g. rsync -a <host>:{run}/ \
         /tmp/<host>/) and gather it: s2es collect {run} /tmp/<host> ...\n"
    ));
    text
}

#[derive(Debug, thiserror::Error)]
pub enum CollectError {
    #[error("{0}: no config.toml; is it a run folder?")]
    NotARun(String),
    #[error("{from} is a folder of another run: its config.toml differs from {into}'s")]
    OtherRun { from: String, into: String },
    #[error("{path} differs from the file already in the run folder; remove one of them")]
    Conflict { path: String },
    #[error("cannot copy {path}: {source}")]
    Io { path: String, source: std::io::Error },
    #[error("cannot read the world's {path} (collect into the world's run folder): {source}")]
    World { path: String, source: std::io::Error },
    #[error("the traffic logs do not agree with the world's records of {into}, nothing collected: {why}")]
    Disagree { into: String, why: String },
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> CollectError + '_ {
    move |source| CollectError::Io { path: path.display().to_string(), source }
}

/// A tank's own files in a run folder (relative paths): its traffic log, checkpoints and logs.
fn tank_files(dir: &Path, agents: u32) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for i in 0..agents as usize {
        let me = agent_name(i);
        // Plain or compressed, as that host's tank wrote it (`records.traffic`).
        if let Some(traffic) = csvfile::existing(&dir.join(files::traffic(i))) {
            out.push(traffic.strip_prefix(dir).expect("found under dir").to_path_buf());
        }
        let checkpoints = Path::new("checkpoints").join(&me);
        if let Ok(entries) = std::fs::read_dir(dir.join(&checkpoints)) {
            for e in entries.flatten() {
                out.push(checkpoints.join(e.file_name()));
            }
        }
        // Only the names a tank writes, never any other `agent_<i>.*` a host folder may hold.
        let logs = [format!("{}/{me}.log", files::LOGS_DIR), format!("{}/{me}.stderr", files::LOGS_DIR)];
        for rel in logs.into_iter().chain([files::failure(&me), files::profile(&me), files::shares(&me)]) {
            if std::fs::symlink_metadata(dir.join(&rel)).is_ok() {
                out.push(PathBuf::from(rel));
            }
        }
    }
    out
}

/// Copy every tank's records of each `from` folder into `into`; a file that is there already must be
/// the same, and once every tank's traffic log is there, the logs must agree with the world's episode
/// rows ([`check_traffic`]): nothing is written otherwise. A summary that names a tank seen dead takes
/// the tank's own record of why, once collected. Returns the tanks whose traffic log is still missing
/// afterwards.
pub fn collect(into: &Path, from: &[PathBuf]) -> Result<Vec<usize>, CollectError> {
    let config = |d: &Path| {
        std::fs::read_to_string(d.join(files::CONFIG)).map_err(|_| CollectError::NotARun(d.display().to_string()))
    };
    let ours = config(into)?;
    let cfg = s2es_common::config::build::from_toml(&ours, files::CONFIG)
        .map_err(|_| CollectError::NotARun(into.display().to_string()))?;
    let read = |src: &Path| {
        // A link or a FIFO in a host folder is refused by name, never followed.
        s2es_common::bounded::read_regular(src, s2es_common::bounded::MAX_RECORD_BYTES, "record file").map_err(io(src))
    };
    // What would be written, read whole first: a log that disagrees leaves the run folder as it was.
    let mut copies: Vec<(PathBuf, Vec<u8>)> = Vec::new();
    for dir in from {
        if config(dir)? != ours {
            return Err(CollectError::OtherRun { from: dir.display().to_string(), into: into.display().to_string() });
        }
        for rel in tank_files(dir, cfg.run.agents) {
            let (src, dst) = (dir.join(&rel), into.join(&rel));
            let bytes = read(&src)?;
            let same = match copies.iter().find(|(p, _)| *p == dst) {
                Some((_, planned)) => Some(*planned == bytes),
                None => std::fs::read(&dst).ok().map(|have| have == bytes),
            };
            match same {
                Some(true) => continue,
                // A log is rewritten by every start of the tank; the copy from its own host wins.
                Some(_) if !rel.starts_with(files::LOGS_DIR) => {
                    return Err(CollectError::Conflict { path: src.display().to_string() });
                }
                _ => copies.push((dst, bytes)),
            }
        }
    }
    let traffic = |i: usize| -> Option<Result<Vec<u8>, CollectError>> {
        let base = into.join(files::traffic(i));
        let copied =
            copies.iter().find(|(p, _)| [RecordFormat::Csv, RecordFormat::CsvGz].iter().any(|f| *p == f.path(&base)));
        match copied {
            Some((p, bytes)) => Some(csvfile::decode(p, bytes.clone()).map_err(io(p))),
            None => csvfile::existing(&base).map(|p| csvfile::read(&p).map_err(io(&p))),
        }
    };
    let logs: Vec<Option<Result<Vec<u8>, CollectError>>> = (0..cfg.run.agents as usize).map(traffic).collect();
    let missing: Vec<usize> = (0..logs.len()).filter(|&i| logs[i].is_none()).collect();
    if missing.is_empty() {
        let logs: Vec<Vec<TrafficRow>> =
            logs.into_iter().flatten().map(|l| l.map(|b| TrafficRow::read_all(&b))).collect::<Result<_, _>>()?;
        let world = csvfile::resolve(&into.join(files::EPISODES));
        let bytes = csvfile::read(&world)
            .map_err(|source| CollectError::World { path: world.display().to_string(), source })?;
        let episodes = EpisodeRow::read_all(&bytes);
        let complete = Summary::read(into).is_some_and(|s| s.status == RunStatus::Complete);
        check_traffic(&episodes, &logs, complete)
            .map_err(|why| CollectError::Disagree { into: into.display().to_string(), why })?;
    }
    for (dst, bytes) in copies {
        if let Some(parent) = dst.parent() {
            std::fs::create_dir_all(parent).map_err(io(parent))?;
        }
        s2es_common::bounded::write_file(&dst, bytes).map_err(io(&dst))?;
    }
    name_the_cause(into, cfg.run.agents)
        .map_err(|e| CollectError::Io { path: e.path.display().to_string(), source: e.source })?;
    Ok(missing)
}

/// A tank on another host that said why it stopped: the world there only saw it go, so its summary
/// names a dead tank; the tank's own record, now collected, is the cause (the world's line follows it).
fn name_the_cause(into: &Path, agents: u32) -> Result<(), s2es_common::records::RecordError> {
    let Some(mut summary) = Summary::read(into) else { return Ok(()) };
    let Some(seen) = summary.failure.clone().filter(Failure::is_dead_unexplained) else { return Ok(()) };
    // Only a record of this run: since it started, and before the world saw the tank go.
    let since = seen.unix_ms.saturating_sub((summary.wall_s * 1e3) as u64);
    let own = Failure::earliest(into, (0..agents as usize).map(agent_name), since);
    let Some(own) = own.filter(|own| own.unix_ms <= seen.unix_ms && *own != seen) else { return Ok(()) };
    summary.error = Some(format!("{own} (then: {})", summary.error.as_deref().unwrap_or(&seen.message)));
    summary.failure = Some(own);
    summary.write(into)
}

#[cfg(test)]
mod tests {
    use super::*;
    use s2es_common::failure::What;
    use s2es_common::names::WORLD;

    fn run_folder(dir: &Path) {
        std::fs::create_dir_all(dir.join(files::LOGS_DIR)).unwrap();
        std::fs::write(dir.join(files::CONFIG), "[run]\nagents = 2\n").unwrap();
    }

    /// Over hosts, the world only saw the tank go; the tank's record, collected, is the cause.
    #[test]
    fn collect_names_a_dead_tank_by_its_own_record() {
        let root = std::env::temp_dir().join(format!("s2es-collect-cause-{}", std::process::id()));
        let (into, host) = (root.join("world"), root.join("host"));
        run_folder(&into);
        run_folder(&host);
        let cfg = s2es_common::config::build::from_toml("[run]\nagents = 2\n", files::CONFIG).unwrap();
        let own = Failure::new("agent_1", What::Io, "agent_1: No space left on device", "agent_1").in_episode(Some(3));
        own.write(&host, "agent_1").unwrap();
        let seen =
            Failure { unix_ms: own.unix_ms + 10, ..Failure::new("agent_1", What::Dead, "agent_1 is dead", WORLD) };
        let failed = Summary::new(&cfg, RunStatus::Failed, Some(seen.clone()), &Default::default(), 5.0);
        failed.write(&into).unwrap();
        assert_eq!(collect(&into, std::slice::from_ref(&host)).unwrap(), vec![0, 1], "no traffic logs");
        let s = Summary::read(&into).unwrap();
        assert_eq!(s.failure.as_ref(), Some(&own));
        assert_eq!(s.error.as_deref(), Some("agent_1: No space left on device (then: agent_1 is dead)"));
        // Collecting again changes nothing.
        collect(&into, std::slice::from_ref(&host)).unwrap();
        assert_eq!(Summary::read(&into).unwrap(), s);
        std::fs::remove_dir_all(&root).unwrap();
    }
}
