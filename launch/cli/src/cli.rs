//! The command line. User mistakes end in one line on stderr and exit code 2; failures of a run that
//! started end in one line and exit code 1.

use crate::exit::EXIT_USAGE;
#[cfg(not(feature = "analysis"))]
use crate::exit::{NO_ANALYSIS, usage};
use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "s2es",
    version,
    about = "Stationary and scalable experience sharing on the Minefield Navigation Task"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Train the tanks of one run and write its run folder.
    Run(crate::run::RunArgs),
    /// Print a minefield layout file as an ASCII grid with every tank's observation and valid actions;
    /// or, with --run and --episode, draw one greedy episode of a run's saved policies.
    Show(crate::show::ShowArgs),
    /// Run the grid of one experiment of docs/model.md §9 (resumable, shardable).
    Experiment(crate::experiment::ExperimentArgs),
    /// Aggregate run folders over seeds into curves.csv, figures (PNG, SVG), tables and report.md.
    #[cfg(feature = "analysis")]
    Report(crate::report::ReportArgs),
    /// Wall time of the multi-process system against the in-process runner on the same work.
    Bench(crate::bench::BenchArgs),
    /// Gather the records a Zenoh run's tank hosts wrote into the world's run folder.
    Collect(crate::collect::CollectArgs),
    /// Rewrite the record files of finished runs as gzip at the best level (the same rows, smaller).
    Compact(crate::compact::CompactArgs),
    /// Watch a run folder, or a folder of runs (a sweep), live in the terminal (q quits).
    #[cfg(feature = "analysis")]
    Watch(crate::watch::WatchArgs),
    /// The answering side of `s2es bench`'s Zenoh ping-pong (the bench starts it).
    #[cfg(feature = "zenoh")]
    #[command(hide = true)]
    ZenohPong(crate::bench::PongArgs),
}

pub fn main() -> i32 {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        // A usage mistake is one line; help and version print as usual.
        #[cfg(not(feature = "analysis"))]
        Err(e)
            if e.kind() == clap::error::ErrorKind::InvalidSubcommand
                && std::env::args().nth(1).is_some_and(|c| c == "report" || c == "watch") =>
        {
            eprintln!("error: {NO_ANALYSIS}");
            return EXIT_USAGE;
        }
        Err(e) if e.use_stderr() && e.kind() != clap::error::ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand => {
            // The first paragraph of clap's message, on one line.
            let text = e.render().to_string();
            let first: Vec<&str> = text.lines().take_while(|l| !l.trim().is_empty()).map(str::trim).collect();
            eprintln!("{}", if first.is_empty() { "error: bad arguments".to_string() } else { first.join(" ") });
            return EXIT_USAGE;
        }
        Err(e) => e.exit(),
    };
    match cli.command {
        Command::Run(args) => crate::run::main(args),
        #[cfg(feature = "analysis")]
        Command::Show(args) if args.run.is_some() => crate::show::run(args),
        #[cfg(not(feature = "analysis"))]
        Command::Show(args) if args.run.is_some() => usage(NO_ANALYSIS),
        Command::Show(args) => crate::show::layout(args),
        Command::Experiment(args) => crate::experiment::main(args),
        #[cfg(feature = "analysis")]
        Command::Report(args) => crate::report::main(args),
        Command::Bench(args) => crate::bench::main(args),
        // SAFETY: nothing before this point started a thread (only the arguments were parsed).
        #[cfg(feature = "zenoh")]
        Command::ZenohPong(args) => unsafe { crate::bench::pong(args) },
        Command::Collect(args) => crate::collect::main(args),
        Command::Compact(args) => crate::compact::main(args),
        #[cfg(feature = "analysis")]
        Command::Watch(args) => crate::watch::main(args),
    }
}
