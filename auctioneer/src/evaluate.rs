use crate::{Failure, input, report};
use rata_core::report::EvaluateReport;
use rata_proto::model::Scenario;
use rata_proto::success::assignment_log_success;
use rata_solvers::montecarlo;
use std::path::PathBuf;
use std::time::Instant;

#[derive(clap::Args)]
pub struct Args {
    /// Scenario file (.toml or .json); default: the built-in emergency-response scenario
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// Robots per task and species as JSON rows, e.g. '[[6,1],[0,8]]'
    #[arg(long)]
    assignment: String,
    /// Monte Carlo samples
    #[arg(long, default_value_t = 100_000)]
    samples: u64,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Do not clamp sampled traits at 0
    #[arg(long)]
    no_clamp: bool,
    #[command(flatten)]
    budget: input::BudgetArgs,
    /// Print one JSON document instead of the table
    #[arg(long)]
    json: bool,
}

pub fn run(a: Args) -> Result<(), Failure> {
    let scenario = input::scenario(a.scenario.as_deref())?;
    let x = input::assignment(&a.assignment, &scenario)?;
    if a.samples == 0 {
        return Err(Failure::BadInput(
            "--samples: must be at least 1, got 0".into(),
        ));
    }
    let cost = rata_solvers::cost::monte_carlo(&scenario, a.samples);
    let budget = a.budget.budget()?;
    if !cost.fits(&budget) {
        return Err(Failure::Runtime(format!(
            "monte carlo of {} samples is estimated to take {cost}, beyond the budget of {} (--max-seconds)",
            a.samples,
            rata_solvers::cost::show_seconds(budget.seconds)
        )));
    }
    let task_success: Vec<f64> = assignment_log_success(&scenario, &x)
        .iter()
        .map(|l| l.exp())
        .collect();
    let t = Instant::now();
    let monte_carlo = montecarlo::simulate(&scenario, &x, a.samples, a.seed, !a.no_clamp);
    let seconds = t.elapsed().as_secs_f64();
    let r = EvaluateReport {
        scenario: scenario.name.clone(),
        assignment: x,
        task_success,
        monte_carlo,
    };
    if a.json {
        crate::output::print_json(&r);
    } else {
        print_evaluation(&scenario, &r, !a.no_clamp, seconds);
    }
    Ok(())
}

fn print_evaluation(scenario: &Scenario, r: &EvaluateReport, clamped: bool, seconds: f64) {
    let mc = &r.monte_carlo;
    println!("scenario  {}", report::describe(scenario));
    println!(
        "monte carlo  {} samples, seed {}, {} ({seconds:.3} s)\n",
        mc.samples,
        mc.seed,
        if clamped {
            "traits clamped at 0"
        } else {
            "unclamped"
        },
    );
    let ci = |c: [f64; 2]| format!("[{:.4}, {:.4}]", c[0], c[1]);
    let extra: Vec<Vec<String>> = (0..scenario.num_tasks())
        .map(|m| {
            vec![
                report::prob(r.task_success[m]),
                report::prob(mc.task_rate[m]),
                ci(mc.task_ci95[m]),
            ]
        })
        .collect();
    let heads = ["analytic", "sampled", "95% CI"];
    print!(
        "{}",
        report::allocation_table(scenario, &r.assignment, &heads, &extra)
    );
    println!(
        "\nall tasks  analytic {}  sampled {} {}",
        report::prob(r.task_success.iter().product()),
        report::prob(mc.all_rate),
        ci(mc.all_ci95)
    );
}
