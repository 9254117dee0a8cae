use crate::{Failure, input, report};
use rata_core::solvers::{self, Method};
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
    #[command(flatten)]
    solver: input::SolverArgs,
    /// Print the method's estimated time and memory (what the budget is checked against) and stop
    #[arg(long)]
    estimate: bool,
    /// Print one JSON document instead of the table
    #[arg(long)]
    json: bool,
}

pub fn run(a: Args) -> Result<(), Failure> {
    let scenario = input::scenario(a.scenario.as_deref())?;
    let options = a.solver.options()?;
    if a.estimate {
        let c = rata_core::solvers::cost::estimate(&scenario, a.method, &options);
        if a.json {
            println!(
                "{}",
                serde_json::json!({"method": a.method.name(), "seconds": c.seconds, "bytes": c.bytes})
            );
        } else {
            println!("{}: estimated {c}", a.method);
        }
        return Ok(());
    }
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
