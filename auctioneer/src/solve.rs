use crate::{Failure, input, report};
use rata_core::report::{Against, EstimateReport, SolutionReport, SolveReport};
use rata_core::swarm::ReferenceStatus;
use rata_proto::model::Scenario;
use rata_solvers::Solution;
use rata_solvers::bound::{self, Bound};
use rata_solvers::reference::{self, Reference};
use rata_solvers::{self as solvers, Cancel, Method, Options, SolveError, greedy};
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
        print_estimate(&scenario, a.method, &options, a.json);
        return Ok(());
    }
    let t = Instant::now();
    let s = match solvers::solve(&scenario, a.method, &options) {
        Ok(s) => s,
        Err(e @ SolveError::OverBudget { .. }) if a.method == Method::Exact => {
            return Err(Failure::Runtime(beyond_reach(&scenario, &e, &options)));
        }
        Err(e @ SolveError::PastDeadline { .. }) => {
            return Err(Failure::Runtime(past_deadline(&scenario, &e)));
        }
        Err(e) => return Err(Failure::Runtime(format!("{}: {e}", a.method))),
    };
    let seconds = t.elapsed().as_secs_f64();
    // Every other method is checked against the optimum, or the bound beyond it, within
    // --reference-seconds.
    let checked = a.method != Method::Exact && !a.no_reference && options.reference_seconds > 0.0;
    let (status, against) = if checked {
        let (status, r) = check(&scenario, &options, s.min_log_success());
        (Some(status), r)
    } else {
        (None, None)
    };
    if a.json {
        let r = SolveReport {
            solution: SolutionReport::new(&scenario, a.method.name(), &s, seconds),
            reference: status,
            against: against
                .as_ref()
                .map(|r| Against::of(r, s.min_log_success())),
        };
        crate::output::print_json(&r);
        return Ok(());
    }
    println!("scenario  {}", report::describe(&scenario));
    println!("method    {} ({:.3} ms)\n", a.method, seconds * 1e3);
    print_solution(&scenario, &s);
    if let Some(r) = &against {
        println!("{}", report::reference_line(r, s.min_log_success()));
    } else if checked {
        println!(
            "optimum     not reached within {} s (--reference-seconds)",
            rata_solvers::scenario::show(options.reference_seconds)
        );
    }
    Ok(())
}

/// The method's estimated time and memory, what the budget is checked against.
fn print_estimate(scenario: &Scenario, method: Method, options: &Options, json: bool) {
    let c = rata_solvers::cost::estimate(scenario, method, options);
    if json {
        crate::output::print_json(&EstimateReport::new(method.name(), &c));
    } else {
        println!("{method}: estimated {c}");
    }
}

/// The reference of an allocation of min ln P `reached` within --reference-seconds: what
/// it reached, and the reference if it reached one.
fn check(
    scenario: &Scenario,
    options: &Options,
    reached: f64,
) -> (ReferenceStatus, Option<Reference>) {
    let started = Instant::now();
    let r = reference::reference_above(scenario, options, &Cancel::never(), Some(reached));
    let seconds = started.elapsed().as_secs_f64();
    let status = ReferenceStatus::of(&r, options.reference_seconds, seconds);
    (status, r.ok())
}

/// The allocation table with each task's success, and the min.
fn print_solution(scenario: &Scenario, s: &Solution) {
    let extra: Vec<Vec<String>> = s
        .task_log_success
        .iter()
        .map(|&l| vec![report::prob(l.exp()), report::log(l)])
        .collect();
    print!(
        "{}",
        report::allocation_table(scenario, &s.assignment, &["success", "ln success"], &extra)
    );
    println!(
        "\nmin success {} (ln {})",
        report::prob(s.min_success()),
        report::log(s.min_log_success())
    );
}

/// A method stopped at its deadline: what it proved (nothing: exact proves the optimum at
/// its end only) and the allocation in hand, one local search's (milliseconds: the budget
/// is spent).
fn past_deadline(scenario: &Scenario, e: &SolveError) -> String {
    let one = greedy::solve(scenario, greedy::Stages::ALL);
    let s = Solution::new(scenario, one);
    format!(
        "{e}; nothing proved; in hand: one local search (--method greedy) reaches min success \
         {} with {:?}, not proved optimal",
        report::prob(s.min_success()),
        s.assignment.rows()
    )
}

/// exact over its budget: the refusal, and the certified bound instead (within
/// --reference-seconds, greedy-restarts' start included).
fn beyond_reach(scenario: &Scenario, e: &SolveError, options: &Options) -> String {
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
