//! `rata trace`: read a run's timeline (`rata run --trace FILE`): where the time went, and a
//! picture of the first rounds.

use crate::Failure;
use clap::Subcommand;
use rata_core::trace::{chrome, summary};
use std::path::PathBuf;

#[derive(Subcommand)]
pub enum Command {
    /// Where a run's time went, phase by phase (wake-up, drain, decode, compute, send,
    /// return, award), with percentiles, from the trace alone
    Summary {
        /// The trace (`rata run --trace FILE`)
        file: PathBuf,
        /// Print one JSON document instead of the table
        #[arg(long)]
        json: bool,
    },
    /// Draw the first rounds as a timeline, one row per process (timeline.svg and .png)
    Plot {
        /// The trace (`rata run --trace FILE`)
        file: PathBuf,
        /// Directory for the figures (made if missing)
        #[arg(long)]
        out: PathBuf,
        /// Rounds to draw, from the first
        #[arg(long, default_value_t = 8)]
        rounds: u32,
        /// Robot rows at most (the robots that bid earliest in the window)
        #[arg(long, default_value_t = 40)]
        rows: usize,
    },
}

pub fn run(command: Command) -> Result<(), Failure> {
    match command {
        Command::Summary { file, json } => {
            let trace = chrome::read(&file).map_err(Failure::BadInput)?;
            let s = summary::summarize(&trace)
                .map_err(|e| Failure::BadInput(format!("{}: {e}", file.display())))?;
            if json {
                crate::output::print_json(&s);
            } else {
                print_summary(&s);
            }
            Ok(())
        }
        Command::Plot {
            file,
            out,
            rounds,
            rows,
        } => {
            let trace = chrome::read(&file).map_err(Failure::BadInput)?;
            crate::plots::timeline(&trace, &out, rounds, rows)
        }
    }
}

fn print_summary(s: &summary::TraceSummary) {
    println!(
        "{} robots, {} rounds, {} bids; per bid, broadcast to receipt: p50 {} us, p99 {} us, max {} us",
        s.robots, s.rounds, s.bids, s.latency_us.p50, s.latency_us.p99, s.latency_us.max
    );
    println!(
        "rounds: mean {:.1} us (p50 {} us, p99 {} us), slowest bid computation {:.1} us of it\n",
        s.round_cost.mean_us, s.round_cost.p50_us, s.round_cost.p99_us, s.round_cost.bid_compute_us
    );
    println!(
        "{:<10} {:>7} {:>9} {:>9} {:>9} {:>9} {:>9}  spans",
        "phase", "samples", "mean us", "p50 us", "p90 us", "p99 us", "max us"
    );
    for p in &s.phases {
        println!(
            "{:<10} {:>7} {:>9.1} {:>9.1} {:>9.1} {:>9.1} {:>9.1}  {}",
            p.phase, p.samples, p.mean_us, p.p50_us, p.p90_us, p.p99_us, p.max_us, p.spans
        );
    }
}
