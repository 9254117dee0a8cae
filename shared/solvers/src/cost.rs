//! What a solver will cost before it runs: an estimate of its time and memory from the
//! scenario's dimensions, each method's model calibrated on this machine (docs/design/exact.md: the
//! estimates beside measured times). A solve whose estimate exceeds the budget is refused
//! with the estimate, rather than started and left running for hours.

use super::Method;
use super::dp;
use super::lattice::Lattice;
use rata_proto::model::Scenario;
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
    // A class per species and slot it holds: at most one per two robots on small swarms
    // (24 robots of 4 species on 5 tasks hold about 12 of the 24 pairs).
    let bidders = (s * (m + 1.0)).min(n / 2.0).max(1.0);
    let exchange_rounds = 0.05 * n + 10.0;
    let per_bid = 2.0 * (m + 1.0) * u * log_phi + bidders * 2.0 * u * 15e-9;
    let exchange = exchange_rounds * (bidders * per_bid + n * 5e-9);
    Cost {
        seconds: 1e-4 + growth + exchange,
        // Small swarms' peak equals `random`'s: nothing beyond the process.
        bytes: n * (64.0 + 8.0 * m) + s * u * 64.0,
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
        // 1.3: fitted on the paper's instances and the swarm scenarios (scripts/calibrate.py).
        seconds: 1.3 * starts as f64 * evaluations * per_eval,
        bytes: 1e6 + 8.0 * vars * vars * 4.0,
    }
}

/// The threshold method (`threshold`): the table of every task's value over the lattice,
/// then feasibility tests, about log2 of the values plus two per task at each of about
/// (tasks + 1) / 2 leximin levels, each a scan of every table and min-plus convolutions for
/// all tasks but two. A convolution costs its pairs of a corner and a row it reaches (one
/// kernel call each, `pair_ns`) and its runs of buckets (`min_plus_runs`, counted exactly
/// from the lattice's shape); the pairs, as a fraction of plane x rows, are
/// `corner_row_fraction`. All measured by counting in the solver (docs/design/exact.md).
pub fn thresholds(scenario: &Scenario) -> Cost {
    match super::threshold::Geometry::new(&scenario.counts(), usize::MAX >> 4) {
        Some(g) => thresholds_with(scenario, &g, None),
        None => Cost {
            seconds: f64::INFINITY,
            bytes: f64::INFINITY,
        },
    }
}

/// Tables estimated to cost at most this are built, to count the pairs up front.
const COUNT_TABLE_SECONDS: f64 = 1.0;

/// `thresholds` with the pairs counted on the table at the centralized greedy's floor
/// (`threshold::pair_fraction`), where the table and the greedy are each estimated within
/// `COUNT_TABLE_SECONDS`; beyond, as `thresholds`. The count costs the table and a
/// staircase per task: a tenth or so of the solve it estimates.
pub fn thresholds_counted(scenario: &Scenario) -> Cost {
    let Some(g) = super::threshold::Geometry::new(&scenario.counts(), usize::MAX >> 4) else {
        return thresholds(scenario);
    };
    if table_seconds(scenario, &g) > COUNT_TABLE_SECONDS
        || greedy(scenario).seconds > COUNT_TABLE_SECONDS
    {
        return thresholds_with(scenario, &g, None);
    }
    let start = super::greedy::solve(scenario, super::greedy::Stages::ALL);
    let values = rata_proto::success::assignment_log_success(scenario, &start);
    let floor = values.iter().copied().fold(f64::INFINITY, f64::min);
    let fraction = super::threshold::pair_fraction(scenario, &g, floor);
    thresholds_with(scenario, &g, Some(fraction))
}

fn threads() -> f64 {
    std::thread::available_parallelism().map_or(1, |n| n.get()) as f64
}

/// The table's time: points x tasks x traits, 45 ns each, over the threads.
fn table_seconds(scenario: &Scenario, g: &super::threshold::Geometry) -> f64 {
    let (m, u) = (scenario.num_tasks() as f64, scenario.num_traits() as f64);
    g.points() as f64 * m * u * 45e-9 / threads()
}

/// `thresholds` on the lattice `g`, with the pairs' fraction of plane x rows given (None:
/// the fitted one).
fn thresholds_with(
    scenario: &Scenario,
    g: &super::threshold::Geometry,
    fraction: Option<f64>,
) -> Cost {
    let m = scenario.num_tasks() as f64;
    let threads = threads();
    let (points, plane) = (g.points() as f64, g.plane_size as f64);
    let rows = plane / g.radix.first().copied().unwrap_or(1) as f64;
    let table = table_seconds(scenario, g);
    let tests = ((points * m).log2().max(1.0) + 2.0 * m) * ((m + 1.0) / 2.0).max(1.0);
    let scan = points * m * 1.0e-9 + m * 6e-6;
    let fraction = fraction.unwrap_or_else(|| corner_row_fraction(g.radix.len()));
    let pairs = fraction * plane * rows;
    let convolution = pairs * pair_ns() * 1e-9 + min_plus_runs(&g.radix) * 14e-9;
    let min_plus = (m - 2.0).max(0.0) * convolution / threads;
    let table_bytes = points * m * 8.0;
    Cost {
        seconds: 1e-4 + table + tests * (scan + min_plus),
        // Beside the table and the plane's staircases, allocator and thread overhead that
        // grows with the table to about 16 MB (fitted by scripts/calibrate.py).
        bytes: table_bytes + table_bytes.min(16e6) + plane * m * 6.0,
    }
}

/// Runs of buckets one convolution steps through: per row p, one per point of the
/// dimensions after the second at or below p's, so rows x the product of (radix + 1) / 2
/// over those dimensions.
fn min_plus_runs(radix: &[usize]) -> f64 {
    let rows: f64 = radix.iter().skip(1).map(|&r| r as f64).product();
    rows * radix
        .iter()
        .skip(2)
        .map(|&r| (r as f64 + 1.0) / 2.0)
        .product::<f64>()
}

/// The pairs of a corner and a row it reaches, over plane x rows, by the plane's
/// dimensions: each further dimension halves, or less, the rows a corner reaches and thins
/// the corners. Counted over whole solves: 0.12-0.17 on 3 species (contested, 250 to 1000
/// robots; swarm-201x5x3-3sp), 0.021-0.061 on 4 (the `swarm` family at 250 robots;
/// swarm-100 and -200x5x3: the corners are 0.05-0.13 of the plane, each reaching 0.40 of
/// the rows), 0.0015-0.0019 on 5 and 0.0002-0.0008 on 6 (the many-species family's
/// largest). Where the range is wide, its geometric middle.
fn corner_row_fraction(dimensions: usize) -> f64 {
    match dimensions {
        0..=2 => 0.15,
        3 => 0.035,
        4 => 0.002,
        _ => 6e-4,
    }
}

/// Core nanoseconds of one kernel call (a corner's contribution to a row): the AVX-512
/// kernel holds the row in registers; the portable one, compiled for any x86-64, runs about
/// twice as long (fitted on swarm-200x5x3: 4.5e9 pairs, 17.7 s on an Intel Xeon with
/// AVX-512, 38 s on an AMD EPYC without).
fn pair_ns() -> f64 {
    if super::threshold::uses_avx512() {
        7.0
    } else {
        16.0
    }
}

/// Greedy from restarts: the 2M matching starts and, typically, twice the kicks allowed to
/// fail in a row, each search about a fifth of a first one (it starts near a local
/// optimum: measured 30-45 first searches' worth in all from 17 to 250 robots). From about
/// 400 robots on, the round budget (`restarts::ROUND_BUDGET`, `ROBOT_ROUNDS`) cuts them:
/// measured 19, 16 and 7 first searches' worth at 500, 1000 and 2000 robots, which the
/// fall as 1/N follows within 2x (scripts/calibrate.py).
fn greedy_restarts(scenario: &Scenario) -> Cost {
    let one = greedy(scenario);
    let (m, n) = (scenario.num_tasks() as f64, scenario.num_robots() as f64);
    let budgeted = (380.0 / n).min(1.0);
    let searches =
        1.0 + 0.22 * (2.0 * m + 2.0 * rata_proto::restarts::FAILING_LIMIT as f64) * budgeted;
    Cost {
        seconds: one.seconds * searches,
        bytes: one.bytes,
    }
}

/// The resident memory of a `rata solve` process before any solver allocates: 6.6-9.1 MB
/// peak RSS with `random`, the smallest solver, over the calibration runs on this host
/// (the same instance varies by 1-2 MB from one series to another); their geometric middle.
pub const PROCESS_BYTES: f64 = 7.75e6;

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
        // The route by the fitted estimates (as `exact::route` takes it); the thresholds'
        // time, where they are the route, with their pairs counted up front.
        Method::Exact => {
            let (dp, thresholds) = (exact_by_dynamic_program(scenario), thresholds(scenario));
            if super::exact::prefers_thresholds(&dp, &thresholds) {
                thresholds_counted(scenario)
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
        rata_proto::model::VarianceModel::Independent => scenario.num_robots() as f64,
        rata_proto::model::VarianceModel::Correlated => {
            (scenario.num_species() * scenario.num_tasks()) as f64
        }
    } * scenario.num_traits() as f64;
    Cost {
        seconds: samples as f64 * (draws_per_sample * 12e-9 + scenario.num_tasks() as f64 * 5e-9),
        bytes: 1e6,
    }
}
