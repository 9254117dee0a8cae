//! The paper's baselines: risk-neutral and risk-averse (minimized exactly over integers by
//! the same dynamic program as `exact`, since their costs are sums over tasks), and random.

use super::SolveError;
use super::dp::{self, SumCombine};
use crate::model::{Assignment, Scenario};
use crate::success::coalition_aggregate;
use rand::RngExt;
use rand::SeedableRng;
use rand::rngs::StdRng;

/// Task m's share of ||max(Y* - X mu, 0)||_F^2 (unconstrained traits cost nothing).
fn shortfall(scenario: &Scenario, m: usize, mean: &[f64]) -> f64 {
    scenario.tasks[m]
        .requirement
        .iter()
        .zip(mean)
        .map(|(req, mean)| req.map_or(0.0, |r| (r - mean).max(0.0).powi(2)))
        .sum()
}

pub fn risk_neutral(scenario: &Scenario) -> Result<Assignment, SolveError> {
    risk_averse(scenario, 0.0)
}

/// min ||max(Y* - X mu, 0)||_F^2 + lambda ||Var_Y||_F^2 over integer X.
pub fn risk_averse(scenario: &Scenario, lambda: f64) -> Result<Assignment, SolveError> {
    dp::solve(
        &scenario.counts(),
        scenario.num_tasks(),
        (scenario.num_species() * scenario.num_traits()) as f64,
        &SumCombine,
        |m, x| {
            let (mean, var) = coalition_aggregate(scenario, x);
            let spread: f64 = var.iter().map(|v| v * v).sum();
            -(shortfall(scenario, m, &mean) + lambda * spread)
        },
    )
}

/// The paper's random baseline: every robot to a uniformly random task.
pub fn random(scenario: &Scenario, seed: u64) -> Assignment {
    let mut rng = StdRng::seed_from_u64(seed);
    let mut x = Assignment::empty(scenario.num_tasks(), scenario.num_species());
    for (s, sp) in scenario.species.iter().enumerate() {
        for _ in 0..sp.count {
            x.add(rng.random_range(0..scenario.num_tasks()), s, 1);
        }
    }
    x
}
