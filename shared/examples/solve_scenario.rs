//! Solving a scenario file centrally: the exact risk-adaptive optimum (max over allocations
//! of min_m ln P_m), the auction's centralized twin, and the paper's risk-neutral and
//! risk-averse baselines, each with its robots per task and species and its min success.
//!
//! Run: `cargo run --release -p rata-core --example solve_scenario -- scenarios/emergency-response.toml`

use rata_proto::objective::min_log;
use rata_proto::success::assignment_log_success;
use rata_solvers::{Cancel, DEFAULT_LAMBDA, baselines, exact, greedy};
use std::path::PathBuf;

fn main() -> Result<(), String> {
    let path = std::env::args().nth(1).map_or_else(
        || PathBuf::from("scenarios/emergency-response.toml"),
        PathBuf::from,
    );
    let scenario = rata_solvers::scenario::load(&path)
        .map_err(|e| e.to_string())?
        .scenario;
    println!(
        "{}: {} robots of {} species, {} tasks",
        scenario.name,
        scenario.num_robots(),
        scenario.num_species(),
        scenario.num_tasks()
    );
    // Exact is the reference every other allocation is measured against.
    let optimum = exact::solve(&scenario, &Cancel::never()).map_err(|e| e.to_string())?;
    let twin = greedy::solve(&scenario, greedy::Stages::RESTARTS);
    let neutral = baselines::risk_neutral(&scenario).map_err(|e| e.to_string())?;
    // The weight the paper's own code gives the variance term.
    let averse = baselines::risk_averse(&scenario, DEFAULT_LAMBDA, &Cancel::never());
    let averse = averse.map_err(|e| e.to_string())?;
    let best = min_log(&assignment_log_success(&scenario, &optimum)).exp();
    for (method, x) in [
        ("exact", &optimum),
        ("auction's twin", &twin),
        ("risk-neutral", &neutral),
        ("risk-averse", &averse),
    ] {
        let success = min_log(&assignment_log_success(&scenario, x)).exp();
        let share = success / best;
        println!(
            "{method:>15}: min success {success:.4} ({share:.4} of the optimum's), tasks x species {:?}",
            x.rows()
        );
    }
    Ok(())
}
