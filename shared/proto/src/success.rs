//! Task success under the Gaussian trait model: P_m = prod_u Phi((mean_u - req_u) / sd_u).

use crate::fixed::Fixed;
use crate::model::{Assignment, Scenario, VarianceModel};
use crate::normal::log_phi;
use nalgebra::DMatrix;

/// ln P(Y >= req) for a Gaussian aggregate Y ~ N(mean, var).
/// A degenerate aggregate (var 0, e.g. the empty coalition, which is exactly 0) meets the
/// requirement with certainty or not at all.
#[inline]
pub fn trait_log_success(mean: f64, var: f64, req: f64) -> f64 {
    if var > 0.0 {
        log_phi((mean - req) / var.sqrt())
    } else if mean >= req {
        0.0
    } else {
        f64::NEG_INFINITY
    }
}

/// ln P_m from a task's aggregate trait means and variances.
#[inline]
pub fn task_log_success_of(requirement: &[Option<f64>], mean: &[f64], var: &[f64]) -> f64 {
    let mut total = 0.0;
    for (u, req) in requirement.iter().enumerate() {
        if let Some(req) = req {
            total += trait_log_success(mean[u], var[u], *req);
        }
    }
    total
}

/// How many times a species' variance enters a coalition of `x` of its robots.
#[inline]
pub fn variance_weight(model: VarianceModel, x: u32) -> u64 {
    match model {
        VarianceModel::Independent => x as u64,
        VarianceModel::Correlated => x as u64 * x as u64,
    }
}

/// Coalition aggregate of one task: (mean, variance) per trait, summed exactly (see
/// `fixed`), so it equals the same coalition summed robot by robot.
pub fn coalition_aggregate(scenario: &Scenario, coalition: &[u32]) -> (Vec<f64>, Vec<f64>) {
    let u = scenario.num_traits();
    let mut mean = vec![Fixed::ZERO; u];
    let mut var = vec![Fixed::ZERO; u];
    for (sp, &x) in scenario.species.iter().zip(coalition) {
        if x == 0 {
            continue;
        }
        let w = variance_weight(scenario.variance_model, x);
        for t in 0..u {
            mean[t] += Fixed::from_f64(sp.mean[t]).times(x as u64);
            var[t] += Fixed::from_f64(sp.variance[t]).times(w);
        }
    }
    (
        mean.iter().map(|m| m.to_f64()).collect(),
        var.iter().map(|v| v.to_f64()).collect(),
    )
}

/// ln P_m of task m given its coalition (robots per species).
pub fn task_log_success(scenario: &Scenario, task: usize, coalition: &[u32]) -> f64 {
    let (mean, var) = coalition_aggregate(scenario, coalition);
    task_log_success_of(&scenario.tasks[task].requirement, &mean, &var)
}

/// ln P_m of every task under X.
pub fn assignment_log_success(scenario: &Scenario, x: &Assignment) -> Vec<f64> {
    (0..scenario.num_tasks())
        .map(|m| task_log_success(scenario, m, x.coalition(m)))
        .collect()
}

/// Aggregate means Y = X mu and variances (X or X.*X) Var, both tasks x traits: the matrix form
/// the paper writes, in which `solvers::baselines::cost` states the baselines' objectives.
pub fn aggregate_matrices(scenario: &Scenario, x: &Assignment) -> (DMatrix<f64>, DMatrix<f64>) {
    let (m, s, u) = (
        scenario.num_tasks(),
        scenario.num_species(),
        scenario.num_traits(),
    );
    let xm = DMatrix::from_fn(m, s, |i, j| x.get(i, j) as f64);
    let mu = DMatrix::from_fn(s, u, |i, j| scenario.species[i].mean[j]);
    let var = DMatrix::from_fn(s, u, |i, j| scenario.species[i].variance[j]);
    let weights = match scenario.variance_model {
        VarianceModel::Independent => xm.clone(),
        VarianceModel::Correlated => xm.component_mul(&xm),
    };
    (&xm * mu, weights * var)
}
