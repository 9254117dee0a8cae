#![warn(missing_docs)]
//! rata-solvers: the problem's math above the protocol core. Scenario files and their
//! validation, the generated families, the centralized solvers (each returns an integer
//! assignment X with column sums <= counts), the certified bound and the certificate that
//! steers the auction's restarts, the estimates the budgets check, and Monte Carlo.
//!
//! It depends on rata-proto (the model, coalitions, bids) and on math crates only. It never
//! spawns a process, opens shared memory or a socket, or knows a transport: the swarm, the
//! transports and the lab sit above it, in rata-core.

pub mod generate;
pub mod montecarlo;
pub mod scenario;
pub mod stats;

pub mod baselines;
pub mod bound;
pub mod certificate;
pub mod cost;
pub mod dp;
pub mod exact;
pub mod greedy;
pub mod lattice;
pub mod polish;
pub mod reference;
pub mod relaxed;
pub mod threshold;

use rata_proto::model::{Assignment, Scenario};
use rata_proto::success::assignment_log_success;
use std::fmt;
use std::str::FromStr;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

/// Stops a long computation from outside (Ctrl-C), at a deadline (a time budget), or once
/// it has done a given amount of work (`Work`): solvers look at it between steps.
#[derive(Clone, Copy)]
pub struct Cancel<'a> {
    flag: Option<&'a AtomicBool>,
    deadline: Option<std::time::Instant>,
    work: Option<&'a Work>,
}

/// A budget of work, counted where a solver's steps join (the bound counts the boxes its
/// pricing searches open, once every task of a round is priced): unlike a deadline it stops
/// a computation at the same step on every run and machine, so what it proved is
/// deterministic.
#[derive(Debug)]
pub struct Work {
    spent: AtomicU64,
    limit: u64,
}

impl Work {
    /// A budget of `limit` units.
    pub fn new(limit: u64) -> Self {
        Work {
            spent: AtomicU64::new(0),
            limit,
        }
    }
    /// Units spent so far.
    pub fn spent(&self) -> u64 {
        self.spent.load(Ordering::Relaxed)
    }
    fn exhausted(&self) -> bool {
        self.spent() >= self.limit
    }
}

impl<'a> Cancel<'a> {
    /// Never set.
    pub fn never() -> Cancel<'static> {
        Cancel {
            flag: None,
            deadline: None,
            work: None,
        }
    }
    /// Set once `flag` is.
    pub fn on(flag: &'a AtomicBool) -> Self {
        Cancel {
            flag: Some(flag),
            deadline: None,
            work: None,
        }
    }
    /// Also set once `work` is spent (solvers charge it with `charge`).
    pub fn with_work(self, work: &'a Work) -> Self {
        Cancel {
            work: Some(work),
            ..self
        }
    }
    /// Charges `units` of work, if it has a work budget. Call only where a step's threads
    /// have joined, so every run sees the same count at the same step.
    pub fn charge(&self, units: u64) {
        if let Some(w) = self.work {
            w.spent.fetch_add(units, Ordering::Relaxed);
        }
    }
    /// Whether its work budget (not the flag or the deadline) stopped it.
    pub fn worked_out(&self) -> bool {
        self.work.is_some_and(Work::exhausted)
    }
    /// Also set once `budget` has passed from now.
    pub fn within(self, budget: std::time::Duration) -> Self {
        let at = std::time::Instant::now().checked_add(budget);
        Cancel {
            deadline: match (self.deadline, at) {
                (Some(d), Some(a)) => Some(d.min(a)),
                (d, a) => d.or(a),
            },
            ..self
        }
    }
    /// Whether the computation must stop now.
    pub fn is_set(&self) -> bool {
        self.interrupted() || self.timed_out() || self.worked_out()
    }
    /// Whether the flag (not the deadline) stopped it.
    pub fn interrupted(&self) -> bool {
        self.flag.is_some_and(|f| f.load(Ordering::Relaxed))
    }
    /// Whether the deadline has passed.
    pub fn timed_out(&self) -> bool {
        self.deadline
            .is_some_and(|d| std::time::Instant::now() >= d)
    }
    /// Time left before the deadline (None: no deadline).
    pub fn left(&self) -> Option<std::time::Duration> {
        self.deadline
            .map(|d| d.saturating_duration_since(std::time::Instant::now()))
    }
}

/// The paper's code's weight of the variance term in its risk-averse baseline.
pub const DEFAULT_LAMBDA: f64 = 1e-11;

/// A centralized allocation method.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Method {
    /// The integer optimum of the risk-adaptive max-min problem (leximin ties).
    Exact,
    /// Growth, moves and swaps: the centralized form of the swarm's auction.
    Greedy,
    /// Greedy's local searches from restarts: the centralized form of the swarm's default
    /// auction (`--stages restarts`).
    GreedyRestarts,
    /// Growth only (for measuring what each stage of greedy contributes).
    GreedyGrowth,
    /// Growth and moves, no swaps.
    GreedyMoves,
    /// The paper's continuous relaxation, multi-start SQP, then its rounding.
    Relaxed,
    /// min ||max(Y* - X mu, 0)||_F^2, exactly over integers.
    RiskNeutral,
    /// The risk-neutral cost plus lambda ||Var_Y||_F^2, exactly over integers.
    RiskAverse,
    /// Every robot to a uniformly random task.
    Random,
}

impl Method {
    /// Every method, in the order the CLI lists them.
    pub const ALL: [Method; 9] = [
        Method::Exact,
        Method::Greedy,
        Method::GreedyRestarts,
        Method::GreedyGrowth,
        Method::GreedyMoves,
        Method::Relaxed,
        Method::RiskNeutral,
        Method::RiskAverse,
        Method::Random,
    ];

    /// The method's name, as `--method` takes it.
    pub fn name(self) -> &'static str {
        match self {
            Method::Exact => "exact",
            Method::Greedy => "greedy",
            Method::GreedyRestarts => "greedy-restarts",
            Method::GreedyGrowth => "greedy-growth",
            Method::GreedyMoves => "greedy-moves",
            Method::Relaxed => "relaxed",
            Method::RiskNeutral => "risk-neutral",
            Method::RiskAverse => "risk-averse",
            Method::Random => "random",
        }
    }
}

impl Method {
    /// The auction stages a greedy method runs (None for the other methods).
    pub fn greedy_stages(self) -> Option<greedy::Stages> {
        match self {
            Method::Greedy => Some(greedy::Stages::ALL),
            Method::GreedyRestarts => Some(greedy::Stages::RESTARTS),
            Method::GreedyGrowth => Some(greedy::Stages::GROWTH),
            Method::GreedyMoves => Some(greedy::Stages::MOVES),
            _ => None,
        }
    }
}

impl fmt::Display for Method {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Method {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Method::ALL
            .into_iter()
            .find(|m| m.name() == s)
            .ok_or_else(|| {
                let names: Vec<_> = Method::ALL.iter().map(|m| m.name()).collect();
                format!("unknown method {s:?} (methods: {})", names.join(", "))
            })
    }
}

/// Knobs some methods take.
#[derive(Debug, Clone, Copy)]
pub struct Options {
    /// Weight of risk-averse's variance term (`--lambda`).
    pub lambda: f64,
    /// Seed of random and of relaxed's starting points.
    pub seed: u64,
    /// Starting points of the relaxed method's multi-start search.
    pub starts: usize,
    /// The most a solve may be estimated to cost (see `cost`).
    pub budget: cost::Budget,
    /// Wall-clock seconds the reference (optimum or bound) of an allocation may take; 0:
    /// no reference.
    pub reference_seconds: f64,
}

/// The references' default time budget (`--reference-seconds`).
pub const DEFAULT_REFERENCE_SECONDS: f64 = 10.0;

impl Default for Options {
    fn default() -> Self {
        Options {
            lambda: DEFAULT_LAMBDA,
            seed: 0,
            starts: 20,
            budget: cost::Budget::default(),
            reference_seconds: DEFAULT_REFERENCE_SECONDS,
        }
    }
}

/// Why a method gave no allocation.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SolveError {
    /// Estimated beyond the budget: refused before it started.
    #[error(
        "{method} is estimated to take {cost}, beyond the budget of {} and {} (--max-seconds, --max-memory-gb)",
        cost::show_seconds(budget.seconds),
        cost::show_bytes(budget.bytes)
    )]
    OverBudget {
        /// The method refused.
        method: Method,
        /// Its estimate.
        cost: cost::Cost,
        /// The budget it exceeds.
        budget: cost::Budget,
    },
    /// More robot-count vectors than the dynamic program can index.
    #[error(
        "instance too large for the exact dynamic program: {states:.3e} robot-count vectors (prod of count+1 over species), at most 2^32"
    )]
    TooLarge {
        /// The vectors it would need.
        states: f64,
    },
    /// Stopped from outside before it finished.
    #[error("cancelled")]
    Cancelled,
    /// Its time budget ran out before it had an answer.
    #[error("not reached within {seconds} s (--reference-seconds)")]
    OutOfTime {
        /// The budget that ran out.
        seconds: f64,
    },
    /// Estimated within `--max-seconds`, it ran to that budget without an answer and was
    /// stopped there: the budget is a deadline, not only a check of the estimate.
    #[error("{method} not reached: stopped at its budget of {} (--max-seconds)", cost::show_seconds(*seconds))]
    PastDeadline {
        /// The method stopped.
        method: Method,
        /// The budget it ran to.
        seconds: f64,
    },
}

/// An allocation and its success per task.
#[derive(Debug, Clone, PartialEq)]
pub struct Solution {
    /// Robots of each species at each task.
    pub assignment: Assignment,
    /// ln P_m per task.
    pub task_log_success: Vec<f64>,
}

impl Solution {
    /// `assignment` with its success on `scenario`.
    pub fn new(scenario: &Scenario, assignment: Assignment) -> Self {
        let task_log_success = assignment_log_success(scenario, &assignment);
        Solution {
            assignment,
            task_log_success,
        }
    }
    /// min_m ln P_m.
    pub fn min_log_success(&self) -> f64 {
        rata_proto::objective::min_log(&self.task_log_success)
    }
    /// min_m P_m.
    pub fn min_success(&self) -> f64 {
        self.min_log_success().exp()
    }
    /// P_m per task.
    pub fn task_success(&self) -> Vec<f64> {
        self.task_log_success.iter().map(|l| l.exp()).collect()
    }
}

/// Solves `scenario` by `method` within the budget in `options`, or says why not.
pub fn solve(
    scenario: &Scenario,
    method: Method,
    options: &Options,
) -> Result<Solution, SolveError> {
    solve_with(scenario, method, options, &Cancel::never())
}

/// `solve`, stopping with `SolveError::Cancelled` once `cancel` is set. A method estimated
/// within the budget's seconds is stopped there all the same if it overruns
/// (`SolveError::PastDeadline`): the budget is a deadline.
pub fn solve_with(
    scenario: &Scenario,
    method: Method,
    options: &Options,
    cancel: &Cancel,
) -> Result<Solution, SolveError> {
    let cost = cost::estimate(scenario, method, options);
    solve_estimated(scenario, method, options, cancel, cost)
}

/// `solve_with` where `cost` is `method`'s estimate on `scenario`, already in hand (an
/// estimate may build exact's table to count its work: it is not taken twice).
pub fn solve_estimated(
    scenario: &Scenario,
    method: Method,
    options: &Options,
    cancel: &Cancel,
    cost: cost::Cost,
) -> Result<Solution, SolveError> {
    if !cost.fits(&options.budget) {
        return Err(SolveError::OverBudget {
            method,
            cost,
            budget: options.budget,
        });
    }
    let seconds = options.budget.seconds;
    let deadline = match std::time::Duration::try_from_secs_f64(seconds) {
        Ok(budget) => cancel.within(budget),
        Err(_) => *cancel,
    };
    let solved = solve_by(scenario, method, options, &deadline);
    match solved {
        Err(SolveError::Cancelled) if deadline.timed_out() && !cancel.is_set() => {
            Err(SolveError::PastDeadline { method, seconds })
        }
        solved => solved,
    }
}

/// `method` on `scenario`, stopping with `SolveError::Cancelled` once `cancel` is set.
fn solve_by(
    scenario: &Scenario,
    method: Method,
    options: &Options,
    cancel: &Cancel,
) -> Result<Solution, SolveError> {
    let greedy =
        |stages| greedy::solve_within(scenario, stages, cancel).ok_or(SolveError::Cancelled);
    if let Some(stages) = method.greedy_stages() {
        return Ok(Solution::new(scenario, greedy(stages)?));
    }
    let assignment = match method {
        Method::Exact => exact::solve(scenario, cancel)?,
        Method::Greedy | Method::GreedyRestarts | Method::GreedyGrowth | Method::GreedyMoves => {
            unreachable!("solved above")
        }
        Method::Relaxed => relaxed::solve(scenario, options.starts, options.seed),
        Method::RiskNeutral => baselines::risk_averse(scenario, 0.0, cancel)?,
        Method::RiskAverse => baselines::risk_averse(scenario, options.lambda, cancel)?,
        Method::Random => baselines::random(scenario, options.seed),
    };
    Ok(Solution::new(scenario, assignment))
}

#[cfg(test)]
mod cancel_tests {
    use super::Cancel;
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::time::Duration;

    #[test]
    fn a_deadline_sets_it_and_a_flag_is_told_apart() {
        let flag = AtomicBool::new(false);
        let c = Cancel::on(&flag).within(Duration::from_secs(3600));
        assert!(!c.is_set() && !c.timed_out() && c.left().unwrap() > Duration::from_secs(3599));
        // The nearer deadline wins.
        let c = c.within(Duration::ZERO);
        assert!(c.is_set() && c.timed_out() && !c.interrupted());
        flag.store(true, Ordering::Relaxed);
        assert!(Cancel::on(&flag).interrupted() && Cancel::never().left().is_none());
    }
}
