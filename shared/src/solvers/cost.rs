//! What a solver will cost before it runs: an estimate of its time and memory from the
//! scenario's dimensions, each method's model calibrated on this machine (docs/design/exact.md: the
//! estimates beside measured times). A solve whose estimate exceeds the budget is refused
//! with the estimate, rather than started and left running for hours.

use super::Method;
use super::dp;
use super::lattice::Lattice;
use crate::model::Scenario;
use std::fmt;

/// Estimated seconds and bytes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cost {
    /// Wall seconds on this machine.
    pub seconds: f64,
    /// Peak memory.
    pub bytes: f64,
}

/// The most a solve may be estimated to take.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Budget {
    /// Wall seconds.
    pub seconds: f64,
    /// Memory.
    pub bytes: f64,
}

impl Default for Budget {
    /// A minute and 4 GiB: what an interactive command should take before it asks.
    fn default() -> Self {
        Budget {
            seconds: 60.0,
            bytes: 4.0 * (1u64 << 30) as f64,
        }
    }
}

impl Cost {
    /// Whether the estimate is within `budget`, in time and memory.
    pub fn fits(&self, budget: &Budget) -> bool {
        self.seconds <= budget.seconds && self.bytes <= budget.bytes
    }
}

/// Seconds and bytes the way a person reads them.
pub fn show_seconds(s: f64) -> String {
    match s {
        s if s < 1e-3 => format!("{:.0} us", s * 1e6),
        s if s < 1.0 => format!("{:.1} ms", s * 1e3),
        s if s < 3600.0 => format!("{s:.1} s"),
        s if s < 86400.0 * 365.0 => format!("{:.1} h", s / 3600.0),
        s => format!("{:.1e} years", s / (86400.0 * 365.0)),
    }
}

/// Bytes the way a person reads them (kB, MB, GB).
pub fn show_bytes(b: f64) -> String {
    match b {
        b if b < 1e6 => format!("{:.0} kB", b / 1e3),
        b if b < 1e9 => format!("{:.0} MB", b / 1e6),
        b => format!("{:.1} GB", b / 1e9),
    }
}

impl fmt::Display for Cost {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} and {}",
            show_seconds(self.seconds),
            show_bytes(self.bytes)
        )
    }
}

/// Nanoseconds of one step of the dynamic program (a pair x <= r visited); a wider value
/// (leximin over more tasks) costs a little more per step. Fitted on this machine.
fn dp_step_ns(width: usize) -> f64 {
    2.5 + 0.5 * width as f64
}

/// The dynamic program over robot-count vectors (exact's, the baselines'), for a value of
/// `width` numbers per task.
fn dynamic_program(scenario: &Scenario, width: usize) -> Cost {
    let counts = scenario.counts();
    let tasks = scenario.num_tasks();
    let states: f64 = counts.iter().map(|&c| c as f64 + 1.0).product();
    let table_cost = (scenario.num_species() * scenario.num_traits()) as f64;
    let work = match Lattice::new(&counts, usize::MAX >> 8) {
        Some(lattice) => dp::work_estimate(&lattice, tasks, table_cost),
        None => f64::INFINITY,
    };
    // Per state: the score table (a value per task), every task's values (up to `width`
    // numbers each) and its choices.
    let per_state = tasks as f64 * (8.0 + 8.0 * width as f64 + 4.0);
    Cost {
        seconds: 1e-3 + work * dp_step_ns(width) * 1e-9,
        bytes: states * per_state,
    }
}

/// The exact method's dynamic program (leximin values, a number per task).
pub fn exact_by_dynamic_program(scenario: &Scenario) -> Cost {
    dynamic_program(scenario, scenario.num_tasks())
}

/// The auction's rule run centrally over prior beliefs (species are the classes): growth
/// rounds placing one robot per task each (between one and min(species, tasks) a round:
/// the geometric middle is taken) with a bidder per species, then exchange rounds with a
/// bidder per species and slot, each bid costing its moves and swaps, each round a pass
/// over the robots.
fn greedy(scenario: &Scenario) -> Cost {
    let (n, s, m, u) = (
        scenario.num_robots() as f64,
        scenario.num_species() as f64,
        scenario.num_tasks() as f64,
        scenario.num_traits() as f64,
    );
    let log_phi = 60e-9;
    let growth_rounds = n / s.min(m).sqrt();
    let growth = growth_rounds * (s * m * u * log_phi + n * 5e-9);
    let bidders = (s * (m + 1.0)).min(n);
    let exchange_rounds = 0.05 * n + 10.0;
    let per_bid = 2.0 * (m + 1.0) * u * log_phi + bidders * 2.0 * u * 15e-9;
    let exchange = exchange_rounds * (bidders * per_bid + n * 5e-9);
    Cost {
        seconds: 1e-4 + growth + exchange,
        bytes: 1e6 + n * (64.0 + 8.0 * m) + s * u * 64.0,
    }
}

/// The relaxation: every start runs SQP for up to `MAX_EVALUATIONS` evaluations (about
/// 250 on average: most converge earlier), each dominated by its least-squares subproblem,
/// cubic in the variables (tasks x species).
fn relaxed(scenario: &Scenario, starts: usize) -> Cost {
    let vars = (scenario.num_tasks() * scenario.num_species()) as f64;
    let per_eval = 1.0e-6
        + 7.7e-10 * vars.powi(3)
        + (scenario.num_tasks() * scenario.num_species() * scenario.num_traits()) as f64 * 60e-9;
    let evaluations = (super::relaxed::MAX_EVALUATIONS as f64).min(250.0);
    Cost {
        // 1.6: fitted on the paper's instances and the swarm scenarios (scripts/calibrate.py).
        seconds: 1.6 * starts as f64 * evaluations * per_eval,
        bytes: 1e6 + 8.0 * vars * vars * 4.0,
    }
}

/// The threshold method (`threshold`): the table of every task's value over the lattice,
/// then feasibility tests, about log2 of the values plus two per task at each of up to
/// tasks - 1 leximin levels, each a scan of every table and min-plus convolutions for all
/// tasks but two. A staircase's corners (about 0.13 of the plane's points) each visit
/// about 0.22 of the plane's rows; both ratios measured on the swarm benchmarks.
pub fn thresholds(scenario: &Scenario) -> Cost {
    let counts = scenario.counts();
    let (m, u) = (scenario.num_tasks() as f64, scenario.num_traits() as f64);
    let Some(g) = super::threshold::Geometry::new(&counts, usize::MAX >> 4) else {
        return Cost {
            seconds: f64::INFINITY,
            bytes: f64::INFINITY,
        };
    };
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get()) as f64;
    let (points, plane) = (g.points() as f64, g.plane_size as f64);
    let rows = plane / g.radix.first().copied().unwrap_or(1) as f64;
    let table = points * m * u * 45e-9 / threads;
    let tests = ((points * m).log2().max(1.0) + 2.0 * m) * (m - 1.0).max(1.0);
    let scan = points * m * 1.5e-9 + m * 6e-6;
    let min_plus = (m - 2.0).max(0.0) * (0.13 * plane) * (0.22 * rows).max(1.0) * 4e-9 / threads;
    let table_bytes = points * m * 8.0;
    Cost {
        seconds: 1e-4 + table + tests * (scan + min_plus),
        // Beside the table and the plane's staircases, allocator and thread overhead that
        // grows with the table to about 16 MB (fitted by scripts/calibrate.py).
        bytes: table_bytes + table_bytes.min(16e6) + plane * m * 6.0,
    }
}

/// Greedy from restarts: the 2M matching starts and, typically, twice the kicks allowed to
/// fail in a row, each search about a quarter of a first one (it starts near a local
/// optimum: measured 30-45 first searches' worth in all from 17 to 250 robots). From about
/// 400 robots on, the round budget (`restarts::ROUND_BUDGET`, `ROBOT_ROUNDS`) cuts them:
/// measured 19, 16 and 7 first searches' worth at 500, 1000 and 2000 robots, which the
/// fall as 1/N follows within 2x (scripts/calibrate.py).
fn greedy_restarts(scenario: &Scenario) -> Cost {
    let one = greedy(scenario);
    let (m, n) = (scenario.num_tasks() as f64, scenario.num_robots() as f64);
    let budgeted = (380.0 / n).min(1.0);
    let searches = 1.0 + 0.25 * (2.0 * m + 2.0 * crate::restarts::FAILING_LIMIT as f64) * budgeted;
    Cost {
        seconds: one.seconds * searches,
        bytes: one.bytes,
    }
}

/// The resident memory of a `rata solve` process before any solver allocates: 6.4-7.4 MB
/// peak RSS with `random`, the smallest solver, on every instance measured.
pub const PROCESS_BYTES: f64 = 7e6;

/// Estimated cost of solving `scenario` by `method`: its time, and the peak resident memory
/// of a process running it (`PROCESS_BYTES` included).
pub fn estimate(scenario: &Scenario, method: Method, options: &super::Options) -> Cost {
    let mut c = solver(scenario, method, options);
    c.bytes += PROCESS_BYTES;
    c
}

/// The solver's own time and memory.
fn solver(scenario: &Scenario, method: Method, options: &super::Options) -> Cost {
    match method {
        Method::Exact => {
            let (dp, thresholds) = (exact_by_dynamic_program(scenario), thresholds(scenario));
            if super::exact::prefers_thresholds(&dp, &thresholds) {
                thresholds
            } else {
                dp
            }
        }
        Method::RiskNeutral | Method::RiskAverse => dynamic_program(scenario, 1),
        Method::Greedy | Method::GreedyGrowth | Method::GreedyMoves => greedy(scenario),
        Method::GreedyRestarts => greedy_restarts(scenario),
        Method::Relaxed => relaxed(scenario, options.starts),
        // Dominated by scoring the allocation (30-100 us measured, whatever the size).
        Method::Random => Cost {
            seconds: 5e-5 + scenario.num_robots() as f64 * 5e-9,
            bytes: 1e4,
        },
    }
}

/// A Monte Carlo evaluation: per sample, a normal draw per trait per robot (independent
/// model) or per species in a task (correlated).
pub fn monte_carlo(scenario: &Scenario, samples: u64) -> Cost {
    let draws_per_sample = match scenario.variance_model {
        crate::model::VarianceModel::Independent => scenario.num_robots() as f64,
        crate::model::VarianceModel::Correlated => {
            (scenario.num_species() * scenario.num_tasks()) as f64
        }
    } * scenario.num_traits() as f64;
    Cost {
        seconds: samples as f64 * (draws_per_sample * 12e-9 + scenario.num_tasks() as f64 * 5e-9),
        bytes: 1e6,
    }
}
