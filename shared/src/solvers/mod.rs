//! Centralized solvers. Each returns an integer assignment X with column sums <= counts.

pub mod baselines;
pub mod dp;
pub mod exact;
pub mod greedy;
pub mod lattice;
pub mod relaxed;

use crate::model::{Assignment, Scenario};
use crate::success::assignment_log_success;
use std::fmt;
use std::str::FromStr;

/// The paper's code's weight of the variance term in its risk-averse baseline.
pub const DEFAULT_LAMBDA: f64 = 1e-11;

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Method {
    /// The integer optimum of the risk-adaptive max-min problem (leximin ties).
    Exact,
    /// Growth, moves and swaps: the centralized form of the swarm's auction.
    Greedy,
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
    pub const ALL: [Method; 8] = [
        Method::Exact,
        Method::Greedy,
        Method::GreedyGrowth,
        Method::GreedyMoves,
        Method::Relaxed,
        Method::RiskNeutral,
        Method::RiskAverse,
        Method::Random,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Method::Exact => "exact",
            Method::Greedy => "greedy",
            Method::GreedyGrowth => "greedy-growth",
            Method::GreedyMoves => "greedy-moves",
            Method::Relaxed => "relaxed",
            Method::RiskNeutral => "risk-neutral",
            Method::RiskAverse => "risk-averse",
            Method::Random => "random",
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
    pub lambda: f64,
    pub seed: u64,
    /// Starting points of the relaxed method's multi-start search.
    pub starts: usize,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            lambda: DEFAULT_LAMBDA,
            seed: 0,
            starts: 20,
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub enum SolveError {
    TooLarge { states: f64, max_states: usize },
    TooMuchWork { work: f64, max_work: f64 },
}

impl fmt::Display for SolveError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SolveError::TooLarge { states, max_states } => write!(
                f,
                "instance too large for the exact dynamic program: {states:.3e} robot-count vectors \
                 (prod of count+1 over species), limit {max_states}"
            ),
            SolveError::TooMuchWork { work, max_work } => write!(
                f,
                "instance too large for the exact dynamic program: about {work:.3e} steps, limit {max_work:.1e}"
            ),
        }
    }
}

impl std::error::Error for SolveError {}

#[derive(Debug, Clone, PartialEq)]
pub struct Solution {
    pub assignment: Assignment,
    pub task_log_success: Vec<f64>,
}

impl Solution {
    pub fn new(scenario: &Scenario, assignment: Assignment) -> Self {
        let task_log_success = assignment_log_success(scenario, &assignment);
        Solution {
            assignment,
            task_log_success,
        }
    }
    pub fn min_log_success(&self) -> f64 {
        self.task_log_success
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min)
    }
    pub fn min_success(&self) -> f64 {
        self.min_log_success().exp()
    }
    pub fn task_success(&self) -> Vec<f64> {
        self.task_log_success.iter().map(|l| l.exp()).collect()
    }
}

pub fn solve(
    scenario: &Scenario,
    method: Method,
    options: &Options,
) -> Result<Solution, SolveError> {
    let assignment = match method {
        Method::Exact => exact::solve(scenario)?,
        Method::Greedy => greedy::solve(scenario, greedy::Stages::ALL),
        Method::GreedyGrowth => greedy::solve(scenario, greedy::Stages::GROWTH),
        Method::GreedyMoves => greedy::solve(scenario, greedy::Stages::MOVES),
        Method::Relaxed => relaxed::solve(scenario, options.starts, options.seed),
        Method::RiskNeutral => baselines::risk_neutral(scenario)?,
        Method::RiskAverse => baselines::risk_averse(scenario, options.lambda)?,
        Method::Random => baselines::random(scenario, options.seed),
    };
    Ok(Solution::new(scenario, assignment))
}
