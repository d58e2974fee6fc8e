//! `s2es bench`: the multi-process system against the in-process runner (`s2es_launch::bench`), and the
//! hidden `s2es zenoh-pong`, the answering side of its Zenoh ping–pong.

use crate::args::algo_help;
use crate::exit::{failed, usage};
use clap::Args;
use s2es_common::config::TransportKind;

#[derive(Args)]
pub struct BenchArgs {
    /// Tank counts to compare, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "3,5,10,15,30")]
    agents: Vec<u32>,
    /// Wait modes of the processes, comma-separated (spin, yield, event, hybrid).
    #[arg(long, value_delimiter = ',', default_value = "yield,hybrid")]
    wait: Vec<String>,
    #[arg(long, value_name = "NAME", default_value = "s2es-q", help = algo_help())]
    algo: String,
    #[arg(long, default_value_t = 5)]
    bombs: u32,
    #[arg(long, default_value_t = 16)]
    size: u32,
    #[arg(long, default_value_t = 300)]
    episodes: u32,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Empty rounds each process run times first: the floor under a step (also the barrier's rounds).
    #[arg(long, default_value_t = 2000)]
    probe_rounds: u32,
    /// Runs of each measurement; medians and spreads are printed.
    #[arg(long, default_value_t = 1)]
    repeat: u32,
    /// Multi-process transports to measure beside in-process, comma-separated: iceoryx2 (each --wait
    /// mode; `processes`, its old name, is read too), zenoh (loopback TCP).
    #[arg(long, value_delimiter = ',', default_value = "iceoryx2")]
    transport: Vec<String>,
}

pub fn main(args: BenchArgs) -> i32 {
    let mut waits = Vec::new();
    for w in &args.wait {
        match toml::Value::String(w.clone()).try_into() {
            Ok(mode) => waits.push(mode),
            Err(_) => return usage(format!("--wait: unknown wait mode `{w}` (spin, yield, event, hybrid)")),
        }
    }
    let mut transports = Vec::new();
    for t in &args.transport {
        match toml::Value::String(t.clone()).try_into() {
            Ok(kind @ (TransportKind::Iceoryx | TransportKind::Zenoh)) => transports.push(kind),
            _ => return usage(format!("--transport: `{t}` is not a multi-process transport (iceoryx2, zenoh)")),
        }
    }
    if let Err(why) = transports.iter().try_for_each(|t| t.built()) {
        return usage(format!("--transport: {why}"));
    }
    let plan = s2es_launch::bench::BenchPlan {
        algo: args.algo,
        agents: args.agents,
        bombs: args.bombs,
        size: args.size,
        episodes: args.episodes,
        seed: args.seed,
        probe_rounds: args.probe_rounds,
        waits,
        transports,
        repeat: args.repeat,
    };
    match s2es_launch::bench::run(&plan) {
        Ok(()) => 0,
        Err(e) => failed(e),
    }
}

/// The answering side of the bench's Zenoh ping–pong (`s2es zenoh-pong`, started by the bench).
#[cfg(feature = "zenoh")]
#[derive(Args)]
pub struct PongArgs {
    #[arg(long)]
    endpoint: String,
    #[arg(long)]
    prefix: String,
    /// The credentials folder; none: plain TCP.
    #[arg(long)]
    tls: Option<std::path::PathBuf>,
}

/// # Safety
///
/// It gives the process a tank's Zenoh runtime threads (an environment variable), so the process
/// must have a single thread until it is called.
#[cfg(feature = "zenoh")]
pub unsafe fn pong(args: PongArgs) -> i32 {
    // SAFETY: passed on from the caller.
    match unsafe { s2es_link::zenoh_pong(&args.endpoint, &args.prefix, args.tls) } {
        Ok(()) => 0,
        Err(e) => failed(e),
    }
}
