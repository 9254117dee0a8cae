use crate::Failure;
use rata_solvers::generate::{self, DEFAULT_SWARM_ROBOTS, Family};
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct Args {
    /// paper, tight, desperate, many-species, many-tasks, single-trait, swarm, contested, wide,
    /// generalist or uneven (see docs/guide.md)
    #[arg(long)]
    family: Family,
    /// Instances to draw
    #[arg(long)]
    count: usize,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Robots per instance, 4 to 10000 (swarm, contested, wide, generalist and uneven families
    /// only; a live swarm takes at most 2000)
    #[arg(long)]
    robots: Option<u32>,
    /// Write the suite here (written whole, then renamed into place); default stdout
    #[arg(long)]
    out: Option<PathBuf>,
}

/// The most instances one suite may hold (what `rata suite` and `rata study` accept).
const MAX_COUNT: usize = 100_000;
/// The most robots an instance may have: what a species may count, so every family's split
/// fits. A live swarm takes at most `swarm::MAX_ROBOTS` of them; the centralized methods
/// (`rata solve`, `suite`) take them all.
const MAX_GENERATED_ROBOTS: u32 = rata_solvers::scenario::MAX_COUNT;

pub fn run(a: Args) -> Result<(), Failure> {
    if a.count == 0 || a.count > MAX_COUNT {
        return Err(Failure::BadInput(format!(
            "--count: must be 1 to {MAX_COUNT}, got {}",
            a.count
        )));
    }
    let robots = match (a.family.takes_robots(), a.robots) {
        (true, Some(n)) if !(4..=MAX_GENERATED_ROBOTS).contains(&n) => {
            return Err(Failure::BadInput(format!(
                "--robots: must be 4 to {MAX_GENERATED_ROBOTS}, got {n}"
            )));
        }
        (true, n) => n.unwrap_or(DEFAULT_SWARM_ROBOTS),
        (false, Some(n)) => {
            let takers: Vec<&str> = Family::ALL
                .iter()
                .filter(|f| f.takes_robots())
                .map(|f| f.name())
                .collect();
            return Err(Failure::BadInput(format!(
                "--robots: only the {} families take it, got {n} with --family {}",
                takers.join(", "),
                a.family
            )));
        }
        (false, None) => 0,
    };
    let suite = generate::suite(a.family, a.count, a.seed, robots).map_err(Failure::Runtime)?;
    let text = serde_json::to_string_pretty(&suite).expect("JSON") + "\n";
    match a.out {
        None => print!("{text}"),
        Some(path) => crate::output::write_atomically(&path, text.as_bytes())?,
    }
    Ok(())
}
