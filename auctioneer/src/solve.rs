use crate::{Failure, input, report};
use rata_core::solvers::{self, DEFAULT_LAMBDA, Method, Options};
use std::path::PathBuf;
use std::time::Instant;

#[derive(clap::Args)]
pub struct Args {
    /// Scenario file (.toml or .json); default: the built-in emergency-response scenario
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// exact, greedy, greedy-growth, greedy-moves, relaxed, risk-neutral, risk-averse, random
    #[arg(long, default_value = "exact")]
    method: Method,
    /// Weight of the variance term of risk-averse
    #[arg(long, default_value_t = DEFAULT_LAMBDA)]
    lambda: f64,
    /// Seed of random and of relaxed's starting points
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Starting points of relaxed's multi-start search
    #[arg(long, default_value_t = 20)]
    starts: usize,
    /// Print one JSON document instead of the table
    #[arg(long)]
    json: bool,
}

pub fn run(a: Args) -> Result<(), Failure> {
    if !(a.lambda.is_finite() && a.lambda >= 0.0) {
        return Err(Failure::BadInput(format!(
            "--lambda: must be finite and >= 0, got {}",
            a.lambda
        )));
    }
    let scenario = input::scenario(a.scenario.as_deref())?;
    let options = Options {
        lambda: a.lambda,
        seed: a.seed,
        starts: a.starts,
    };
    let t = Instant::now();
    let s = solvers::solve(&scenario, a.method, &options)
        .map_err(|e| Failure::Runtime(format!("{}: {e}", a.method)))?;
    let seconds = t.elapsed().as_secs_f64();
    if a.json {
        println!(
            "{}",
            report::solution_json(&scenario, a.method.name(), &s, seconds)
        );
        return Ok(());
    }
    println!("scenario  {}", report::describe(&scenario));
    println!("method    {} ({:.3} ms)\n", a.method, seconds * 1e3);
    let extra: Vec<Vec<String>> = s
        .task_log_success
        .iter()
        .map(|&l| vec![report::prob(l.exp()), report::log(l)])
        .collect();
    print!(
        "{}",
        report::allocation_table(&scenario, &s.assignment, &["success", "ln success"], &extra)
    );
    println!(
        "\nmin success {} (ln {})",
        report::prob(s.min_success()),
        report::log(s.min_log_success())
    );
    Ok(())
}
