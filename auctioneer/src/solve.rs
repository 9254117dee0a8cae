use crate::{Failure, input, report};
use rata_core::Scenario;
use rata_core::solvers::bound::{self, Bound};
use rata_core::solvers::reference;
use rata_core::solvers::{self, Cancel, Method, SolveError, greedy};
use rata_core::swarm::ReferenceStatus;
use std::path::PathBuf;
use std::time::Instant;

#[derive(clap::Args)]
pub struct Args {
    /// Scenario file (.toml or .json); default: the built-in emergency-response scenario
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// exact, greedy (one local search), greedy-restarts (the auction's default twin), greedy-growth, greedy-moves, relaxed, risk-neutral, risk-averse, random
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
    /// Do not check the allocation against the optimum (or, beyond the budget, its bound)
    #[arg(long)]
    no_reference: bool,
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
    let s = match solvers::solve(&scenario, a.method, &options) {
        Ok(s) => s,
        Err(e @ SolveError::OverBudget { .. }) if a.method == Method::Exact => {
            return Err(Failure::Runtime(beyond_reach(&scenario, &e, &options)));
        }
        Err(e) => return Err(Failure::Runtime(format!("{}: {e}", a.method))),
    };
    let seconds = t.elapsed().as_secs_f64();
    // Every other method is checked against the optimum, or the bound beyond it, within
    // --reference-seconds.
    let checked = a.method != Method::Exact && !a.no_reference && options.reference_seconds > 0.0;
    let started = Instant::now();
    let against = checked.then(|| {
        reference::reference_above(
            &scenario,
            &options,
            &Cancel::never(),
            Some(s.min_log_success()),
        )
    });
    let status = against.as_ref().map(|r| {
        ReferenceStatus::of(
            r,
            options.reference_seconds,
            started.elapsed().as_secs_f64(),
        )
    });
    let against = against.and_then(Result::ok);
    if a.json {
        let mut v = report::solution_json(&scenario, a.method.name(), &s, seconds);
        v["reference"] = serde_json::json!(status);
        if let Some(r) = &against {
            report::reference_json(&mut v, r, s.min_log_success());
        }
        println!("{v}");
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
    if let Some(r) = &against {
        println!("{}", report::reference_line(r, s.min_log_success()));
    } else if checked {
        println!(
            "optimum     not reached within {} s (--reference-seconds)",
            rata_core::scenario::show(options.reference_seconds)
        );
    }
    Ok(())
}

/// exact over its budget: the refusal, and the certified bound instead (within
/// --reference-seconds, greedy-restarts' start included).
fn beyond_reach(
    scenario: &Scenario,
    e: &SolveError,
    options: &rata_core::solvers::Options,
) -> String {
    let seconds = options.reference_seconds.max(0.001);
    let cancel = Cancel::never().within(std::time::Duration::from_secs_f64(seconds));
    let reached = greedy::reached_within(scenario, greedy::Stages::RESTARTS, &cancel);
    let b = bound::certify(scenario, reached, &cancel);
    format!(
        "exact: {e}\ncertified bound: the optimum's min success is at most {} (ln {}), by {}; \
         greedy-restarts reaches {} (--method greedy-restarts){}",
        report::prob(b.min_log_success.exp()),
        report::log(b.min_log_success),
        Bound::METHOD,
        report::prob(reached.exp()),
        if b.reached > reached {
            format!(
                ", an allocation from the bound's coalitions {}",
                report::prob(b.reached.exp())
            )
        } else {
            String::new()
        },
    )
}
