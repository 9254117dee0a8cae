//! The paper's baselines: risk-neutral and risk-averse (minimized exactly over integers by
//! the same dynamic program as `exact`, since their costs are sums over tasks), and random.

use super::dp::{self, SumCombine};
use super::{Cancel, SolveError};
use nalgebra::DMatrix;
use rand::RngExt;
use rand::SeedableRng;
use rand::rngs::StdRng;
use rata_proto::model::{Assignment, Scenario};
use rata_proto::success::{aggregate_matrices, coalition_aggregate};

/// Task m's share of ||max(Y* - X mu, 0)||_F^2 (unconstrained traits cost nothing).
fn shortfall(scenario: &Scenario, m: usize, mean: &[f64]) -> f64 {
    scenario.tasks[m]
        .requirement
        .iter()
        .zip(mean)
        .map(|(req, mean)| req.map_or(0.0, |r| (r - mean).max(0.0).powi(2)))
        .sum()
}

/// The risk-neutral baseline: the risk-averse one with lambda = 0.
pub fn risk_neutral(scenario: &Scenario) -> Result<Assignment, SolveError> {
    risk_averse(scenario, 0.0, &Cancel::never())
}

/// min ||max(Y* - X mu, 0)||_F^2 + lambda ||Var_Y||_F^2 over integer X.
pub fn risk_averse(
    scenario: &Scenario,
    lambda: f64,
    cancel: &Cancel,
) -> Result<Assignment, SolveError> {
    dp::solve(
        &scenario.counts(),
        scenario.num_tasks(),
        &SumCombine,
        |m, x| {
            let (mean, var) = coalition_aggregate(scenario, x);
            let spread: f64 = var.iter().map(|v| v * v).sum();
            -(shortfall(scenario, m, &mean) + lambda * spread)
        },
        cancel,
    )
}

/// The risk-averse cost of a whole assignment in the paper's own matrix form,
/// ||max(Y* - X mu, 0)||_F^2 + lambda ||Var_Y||_F^2 (lambda = 0: risk-neutral), with
/// unconstrained traits costing nothing. The dynamic program scores task by task instead;
/// this is the statement it is checked against.
pub fn cost(scenario: &Scenario, x: &Assignment, lambda: f64) -> f64 {
    let (mean, var) = aggregate_matrices(scenario, x);
    let required = DMatrix::from_fn(scenario.num_tasks(), scenario.num_traits(), |m, u| {
        scenario.tasks[m].requirement[u].unwrap_or(0.0)
    });
    (required - mean).map(|short| short.max(0.0)).norm_squared() + lambda * var.norm_squared()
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
