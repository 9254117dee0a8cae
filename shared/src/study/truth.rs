//! Ground truth for a study's allocation, two ways:
//! - **realized**: did the robots' own sampled true traits (the ones the swarm's robots
//!   carry for this seed) meet every task? One world, as `rata run` reports it; averaged over
//!   seeds it is the whole pipeline's success rate, measurement included.
//! - **Monte Carlo** (`--samples` worlds): each assigned robot's traits drawn from what is
//!   known of it (its species under prior knowledge, its posterior after measuring itself),
//!   clamped at 0 as the swarm clamps; under the correlated model one draw per species per
//!   task (`montecarlo::simulate`). Rates with 95% Wilson intervals.

use rand::SeedableRng;
use rand::rngs::StdRng;
use rand_distr::{Distribution, StandardNormal};
use rata_proto::coalition::{Belief, Slot};
use rata_proto::knowledge::robot_seed;
use rata_proto::model::{Scenario, VarianceModel};
use rata_solvers::montecarlo::{self, MonteCarlo};

/// How an allocation fares against the robots' true traits.
#[derive(Debug, Clone, PartialEq)]
pub struct Truth {
    /// Monte Carlo: the least task success rate.
    pub min_task_rate: f64,
    /// Monte Carlo: the rate at which every task succeeded.
    pub all_rate: f64,
    /// Its 95% Wilson interval.
    pub all_ci95: [f64; 2],
    /// Whether the robots' own sampled true traits met every task.
    pub realized_all_met: bool,
}

/// The truth of `slots` for `robots` (each one's belief and true traits), by `samples`
/// Monte Carlo worlds.
pub fn of(
    sc: &Scenario,
    robots: &[(Belief, Vec<f64>)],
    slots: &[Slot],
    samples: u64,
    seed: u64,
) -> Truth {
    let realized_all_met = (0..sc.num_tasks()).all(|m| {
        let mut totals = vec![0.0; sc.num_traits()];
        for i in members(slots, m) {
            totals
                .iter_mut()
                .zip(&robots[i].1)
                .for_each(|(t, v)| *t += v);
        }
        sc.tasks[m].is_met_by(&totals)
    });
    let mc_seed = robot_seed(seed, u32::MAX - 1);
    let mc = match sc.variance_model {
        VarianceModel::Correlated => {
            let x = super::runner::assignment_of(sc, slots);
            montecarlo::simulate(sc, &x, samples, mc_seed, true)
        }
        VarianceModel::Independent => sampled(sc, robots, slots, samples, mc_seed),
    };
    Truth {
        min_task_rate: mc.task_rate.iter().copied().fold(1.0, f64::min),
        all_rate: mc.all_rate,
        all_ci95: mc.all_ci95,
        realized_all_met,
    }
}

fn members(slots: &[Slot], m: usize) -> impl Iterator<Item = usize> + '_ {
    slots
        .iter()
        .enumerate()
        .filter(move |(_, s)| s.task() == Some(m))
        .map(|(i, _)| i)
}

/// Independent worlds: every assigned robot draws each trait from its belief.
fn sampled(
    sc: &Scenario,
    robots: &[(Belief, Vec<f64>)],
    slots: &[Slot],
    samples: u64,
    seed: u64,
) -> MonteCarlo {
    let mut rng = StdRng::seed_from_u64(seed);
    let teams: Vec<Vec<usize>> = (0..sc.num_tasks())
        .map(|m| members(slots, m).collect())
        .collect();
    let sd: Vec<Vec<f64>> = robots
        .iter()
        .map(|(b, _)| b.variance.iter().map(|v| v.sqrt()).collect())
        .collect();
    let (mut task_hits, mut all_hits) = (vec![0u64; sc.num_tasks()], 0u64);
    let mut total = vec![0.0; sc.num_traits()];
    for _ in 0..samples {
        let mut all = true;
        for (m, team) in teams.iter().enumerate() {
            total.iter_mut().for_each(|t| *t = 0.0);
            for &i in team {
                for (u, t) in total.iter_mut().enumerate() {
                    let e: f64 = StandardNormal.sample(&mut rng);
                    *t += (robots[i].0.mean[u] + sd[i][u] * e).max(0.0);
                }
            }
            if sc.tasks[m].is_met_by(&total) {
                task_hits[m] += 1;
            } else {
                all = false;
            }
        }
        all_hits += u64::from(all);
    }
    MonteCarlo::from_hits(samples, seed, &task_hits, all_hits)
}
