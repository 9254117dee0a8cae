//! Monte Carlo check of an assignment: sample realized traits, count successes.
//! Independent model: every robot draws its own traits. Correlated model: one draw per
//! species per task, shared by that species' robots there. Draws are clamped at 0 by
//! default, as in the paper's robot experiment (a robot cannot carry negative water).

use rand::SeedableRng;
use rand::rngs::StdRng;
use rand_distr::{Distribution, StandardNormal};
use rata_proto::model::{Assignment, Scenario, VarianceModel};
use serde::Serialize;
use statrs::distribution::{ContinuousCDF, Normal};

/// Sampled success of an assignment: per task and for all tasks at once, with 95% Wilson
/// intervals.
#[derive(Debug, Clone, Serialize)]
pub struct MonteCarlo {
    /// Worlds sampled.
    pub samples: u64,
    /// The seed of the sampling.
    pub seed: u64,
    /// Per task, the share of worlds in which it succeeded.
    pub task_rate: Vec<f64>,
    /// The share of worlds in which every task succeeded.
    pub all_rate: f64,
    /// Per task, the 95% Wilson interval of its share.
    pub task_ci95: Vec<[f64; 2]>,
    /// The 95% Wilson interval of `all_rate`.
    pub all_ci95: [f64; 2],
}

/// Wilson score interval at 95%.
pub fn wilson95(successes: u64, n: u64) -> [f64; 2] {
    if n == 0 {
        return [0.0, 1.0];
    }
    let z = Normal::standard().inverse_cdf(0.975);
    let (n, p) = (n as f64, successes as f64 / n as f64);
    let denom = 1.0 + z * z / n;
    let center = (p + z * z / (2.0 * n)) / denom;
    let half = z * (p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt() / denom;
    // Rounding must not leave the estimate itself outside (at p = 1, center + half < 1).
    [
        (center - half).max(0.0).min(p),
        (center + half).min(1.0).max(p),
    ]
}

impl MonteCarlo {
    /// Rates and intervals from hit counts over `samples` worlds.
    pub fn from_hits(samples: u64, seed: u64, task_hits: &[u64], all_hits: u64) -> Self {
        let rate = |h: u64| {
            if samples == 0 {
                0.0
            } else {
                h as f64 / samples as f64
            }
        };
        MonteCarlo {
            samples,
            seed,
            task_rate: task_hits.iter().map(|&h| rate(h)).collect(),
            all_rate: rate(all_hits),
            task_ci95: task_hits.iter().map(|&h| wilson95(h, samples)).collect(),
            all_ci95: wilson95(all_hits, samples),
        }
    }
}

/// Samples `samples` worlds of `x`'s coalitions' traits (per robot under the independent
/// model, one draw per species per task under the correlated one; clamped at 0 if `clamp`)
/// and counts the tasks met.
pub fn simulate(
    scenario: &Scenario,
    x: &Assignment,
    samples: u64,
    seed: u64,
    clamp: bool,
) -> MonteCarlo {
    let mut rng = StdRng::seed_from_u64(seed);
    let (tasks, traits) = (scenario.num_tasks(), scenario.num_traits());
    let sd: Vec<Vec<f64>> = scenario
        .species
        .iter()
        .map(|s| s.variance.iter().map(|v| v.sqrt()).collect())
        .collect();
    let mut task_hits = vec![0u64; tasks];
    let mut all_hits = 0u64;
    let mut total = vec![0.0; traits];
    for _ in 0..samples {
        let mut all = true;
        for (m, task) in scenario.tasks.iter().enumerate() {
            total.iter_mut().for_each(|t| *t = 0.0);
            for (s, sp) in scenario.species.iter().enumerate() {
                let n = x.get(m, s);
                if n == 0 {
                    continue;
                }
                let draws = match scenario.variance_model {
                    VarianceModel::Independent => n,
                    VarianceModel::Correlated => 1,
                };
                let weight = (n / draws) as f64;
                for _ in 0..draws {
                    for u in 0..traits {
                        let e: f64 = StandardNormal.sample(&mut rng);
                        let mut v = sp.mean[u] + sd[s][u] * e;
                        if clamp {
                            v = v.max(0.0);
                        }
                        total[u] += weight * v;
                    }
                }
            }
            if task.is_met_by(&total) {
                task_hits[m] += 1;
            } else {
                all = false;
            }
        }
        if all {
            all_hits += 1;
        }
    }
    MonteCarlo::from_hits(samples, seed, &task_hits, all_hits)
}
