//! `rata`: risk-adaptive task allocation for robot swarms. A thin driver over rata-core.

mod bench;
mod bench_hosts;
mod console;
mod evaluate;
mod generate;
mod host;
mod input;
mod mission;
mod output;
mod plots;
mod quality;
mod report;
mod run;
mod solve;
mod study;
mod study_attrition;
mod study_merge;
mod suite;
mod trace;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "rata",
    version,
    about = "Risk-adaptive task allocation for robot swarms (after Rudolph, Chernova and Ravichandar, IROS 2021)"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Allocate robots to tasks with one centralized method
    Solve(solve::Args),
    /// Score an assignment: analytic success and Monte Carlo
    Evaluate(evaluate::Args),
    /// Solve every instance of a suite by several methods and summarize
    Suite(suite::Args),
    /// Run a swarm: one process per robot, an auction over iceoryx2 shared memory
    Run(run::Args),
    /// A host's gateway in a run spread over hosts (`rata run --transport zenoh --hosts K`):
    /// serves the host's robots over iceoryx2, speaks zenoh to the auctioneer
    Host(host::Args),
    /// Run a swarm through a mission: robots lost, leaving, joining or observing themselves,
    /// requirements and tasks changed, each event repaired live and checked against the new
    /// optimum
    Mission(mission::Args),
    /// Latency benchmarks: a two-party hop per transport, and swarm sweeps
    Bench {
        #[command(subcommand)]
        command: bench::Command,
    },
    /// Write a suite of random scenarios from a named family
    Generate(generate::Args),
    /// Run a suite through the auction and the centralized methods: results.csv, summary, plots
    Study(study::Args),
    /// Read a run's timeline (`rata run --trace FILE`): a summary of where the time went, a plot
    Trace {
        #[command(subcommand)]
        command: trace::Command,
    },
    /// Remove shared memory left by killed runs (runs whose auctioneer is gone; live runs are untouched)
    Clean,
}

/// A failure: exit status 2 for bad input, 1 for anything else.
pub enum Failure {
    /// A flag, file or field the command cannot take (exit status 2).
    BadInput(String),
    /// Something failed while the command ran (exit status 1).
    Runtime(String),
}

/// A scenario or suite that does not load is the user's input.
impl From<rata_solvers::scenario::ScenarioError> for Failure {
    fn from(e: rata_solvers::scenario::ScenarioError) -> Self {
        Failure::BadInput(e.to_string())
    }
}

/// A swarm that cannot run as configured is bad input; one that failed running is not.
impl From<rata_core::swarm::SwarmError> for Failure {
    fn from(e: rata_core::swarm::SwarmError) -> Self {
        match e {
            e @ rata_core::swarm::SwarmError::Config { .. } => Failure::BadInput(e.to_string()),
            e => Failure::Runtime(e.to_string()),
        }
    }
}

impl From<rata_solvers::SolveError> for Failure {
    fn from(e: rata_solvers::SolveError) -> Self {
        Failure::Runtime(e.to_string())
    }
}

impl From<rata_core::suite::SuiteError> for Failure {
    fn from(e: rata_core::suite::SuiteError) -> Self {
        Failure::Runtime(e.to_string())
    }
}

fn main() -> ExitCode {
    rata_core::transport::runtime::private_umask();
    rata_core::transport::runtime::exit_on_sigbus(
        "error: rata (its robots end with it; `rata clean` removes what is left)",
    );
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Solve(a) => solve::run(a),
        Command::Evaluate(a) => evaluate::run(a),
        Command::Suite(a) => suite::run(a),
        Command::Run(a) => run::run(a),
        Command::Host(a) => host::run(a),
        Command::Mission(a) => mission::run(a),
        Command::Generate(a) => generate::run(a),
        Command::Bench { command } => bench::run(command),
        Command::Study(a) => study::run(a),
        Command::Trace { command } => trace::run(command),
        Command::Clean => {
            let c = rata_core::transport::ipc::cleanup_stale();
            let plural =
                |n: usize, what: &str| format!("{n} {what}{}", if n == 1 { "" } else { "s" });
            println!(
                "removed {} of {} ({} released); live runs untouched",
                plural(c.files, "file"),
                plural(c.runs, "dead run"),
                plural(c.dead_nodes, "dead node")
            );
            Ok(())
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(Failure::BadInput(m)) => {
            eprintln!("error: {m}");
            ExitCode::from(2)
        }
        Err(Failure::Runtime(m)) => {
            eprintln!("error: {m}");
            ExitCode::from(1)
        }
    }
}
