//! The paper's own method: the continuous relaxation of the max-min problem, solved by
//! multi-start SQP (the paper used MATLAB's GlobalSearch), then the paper's rounding.

use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use rata_proto::model::{Assignment, Scenario, VarianceModel};
use rata_proto::normal::log_phi;
use rata_proto::success::assignment_log_success;

/// Keeps the relaxation smooth where a coalition is (nearly) empty.
const VARIANCE_FLOOR: f64 = 1e-9;
/// Evaluations of the objective per start at most.
pub const MAX_EVALUATIONS: usize = 400;

struct Relaxation<'a> {
    scenario: &'a Scenario,
    tasks: usize,
    species: usize,
}

impl Relaxation<'_> {
    /// f_m(x) and its gradient with respect to task m's row of x.
    fn task(&self, m: usize, x: &[f64], grad: &mut [f64]) -> f64 {
        let sc = self.scenario;
        let row = &x[m * self.species..(m + 1) * self.species];
        grad.iter_mut().for_each(|g| *g = 0.0);
        let mut total = 0.0;
        for (u, req) in sc.tasks[m].requirement.iter().enumerate() {
            let Some(req) = req else { continue };
            let (mut mean, mut var) = (0.0, VARIANCE_FLOOR);
            for (s, sp) in sc.species.iter().enumerate() {
                mean += row[s] * sp.mean[u];
                var += match sc.variance_model {
                    VarianceModel::Independent => row[s],
                    VarianceModel::Correlated => row[s] * row[s],
                } * sp.variance[u];
            }
            let sd = var.sqrt();
            let z = (mean - req) / sd;
            let lp = log_phi(z);
            total += lp;
            // d ln Phi / dz = pdf / cdf, in logs to survive the far tail.
            let ratio = (-0.5 * z * z - 0.5 * (2.0 * std::f64::consts::PI).ln() - lp).exp();
            for (s, sp) in sc.species.iter().enumerate() {
                let dvar = match sc.variance_model {
                    VarianceModel::Independent => 1.0,
                    VarianceModel::Correlated => 2.0 * row[s],
                } * sp.variance[u];
                let dz = sp.mean[u] / sd - (mean - req) * dvar / (2.0 * var * sd);
                grad[s] += ratio * dz;
            }
        }
        total
    }

    /// -min_m f_m(x), with the gradient of the worst task.
    fn objective(&self, x: &[f64], grad: Option<&mut [f64]>) -> f64 {
        let mut worst = (f64::INFINITY, 0, vec![0.0; self.species]);
        let mut g = vec![0.0; self.species];
        for m in 0..self.tasks {
            let f = self.task(m, x, &mut g);
            if f < worst.0 {
                worst = (f, m, g.clone());
            }
        }
        if let Some(grad) = grad {
            grad.iter_mut().for_each(|v| *v = 0.0);
            for s in 0..self.species {
                grad[worst.1 * self.species + s] = -worst.2[s];
            }
        }
        -worst.0
    }
}

/// Best continuous point over `starts` random starting points (seeded).
pub fn solve_continuous(scenario: &Scenario, starts: usize, seed: u64) -> Vec<f64> {
    let (tasks, species) = (scenario.num_tasks(), scenario.num_species());
    let problem = Relaxation {
        scenario,
        tasks,
        species,
    };
    let counts = scenario.counts();
    let bounds: Vec<(f64, f64)> = (0..tasks * species)
        .map(|i| (0.0, counts[i % species] as f64))
        .collect();
    // Column sums <= counts, as g(x) <= 0.
    let columns: Vec<_> = (0..species)
        .map(|s| {
            let c = counts[s] as f64;
            move |x: &[f64], grad: Option<&mut [f64]>, _: &mut ()| {
                if let Some(g) = grad {
                    for (i, v) in g.iter_mut().enumerate() {
                        *v = if i % species == s { 1.0 } else { 0.0 };
                    }
                }
                (0..tasks).map(|m| x[m * species + s]).sum::<f64>() - c
            }
        })
        .collect();
    let cons: Vec<&dyn slsqp::Func<()>> =
        columns.iter().map(|c| c as &dyn slsqp::Func<()>).collect();
    let mut rng = StdRng::seed_from_u64(seed);
    let mut best: Option<(f64, Vec<f64>)> = None;
    for _ in 0..starts.max(1) {
        // A random split of each species over the tasks, not always using every robot.
        let mut start = vec![0.0; tasks * species];
        for s in 0..species {
            let w: Vec<f64> = (0..tasks).map(|_| rng.random::<f64>()).collect();
            let total: f64 = w.iter().sum::<f64>() / rng.random_range(0.7..1.0);
            for m in 0..tasks {
                start[m * species + s] = counts[s] as f64 * w[m] / total;
            }
        }
        let func = |x: &[f64], g: Option<&mut [f64]>, _: &mut ()| problem.objective(x, g);
        let tols = slsqp::StopTols {
            ftol_rel: 1e-10,
            xtol_abs: vec![1e-8; tasks * species],
            ..Default::default()
        };
        let (x, f) = match slsqp::minimize(
            func,
            &start,
            &bounds,
            &cons,
            (),
            MAX_EVALUATIONS,
            Some(tols),
        ) {
            Ok((_, x, f)) => (x, f),
            Err((_, x, f)) => (x, f),
        };
        let feasible = columns.iter().all(|c| c(&x, None, &mut ()) <= 1e-6);
        if feasible && f.is_finite() && best.as_ref().is_none_or(|(bf, _)| f < *bf) {
            best = Some((f, x));
        }
    }
    best.map(|(_, x)| x)
        .unwrap_or_else(|| vec![0.0; tasks * species])
}

/// The paper's rounding: round every entry, then while a species is over-used remove one of
/// its robots from the task most likely to succeed.
pub fn round(scenario: &Scenario, x: &[f64]) -> Assignment {
    let (tasks, species) = (scenario.num_tasks(), scenario.num_species());
    let mut a = Assignment::empty(tasks, species);
    for m in 0..tasks {
        for s in 0..species {
            a.set(m, s, x[m * species + s].max(0.0).round() as u32);
        }
    }
    for s in 0..species {
        while a.used(s) > scenario.species[s].count {
            let values = assignment_log_success(scenario, &a);
            let m = (0..tasks)
                .filter(|&m| a.get(m, s) > 0)
                .max_by(|&i, &j| values[i].total_cmp(&values[j]).then(j.cmp(&i)))
                .expect("an over-used species has robots somewhere");
            a.add(m, s, -1);
        }
    }
    a
}

/// The paper's method: the continuous relaxation from `starts` points (seeded), rounded.
pub fn solve(scenario: &Scenario, starts: usize, seed: u64) -> Assignment {
    round(scenario, &solve_continuous(scenario, starts, seed))
}
