//! The typed reports of the centralized commands (`rata solve`, `rata suite`): one
//! solution, and the reference it was checked against. The CLI serializes them for `--json`
//! or prints them as tables; `docs/json.md` lists their fields.

use crate::swarm::{self, BoundReport, Reached, ReferenceStatus};
use rata_proto::model::{Assignment, Scenario};
use rata_solvers::Solution;
use rata_solvers::cost::Cost;
use rata_solvers::montecarlo::MonteCarlo;
use rata_solvers::reference::Reference;
use serde::Serialize;

/// One method's allocation of one scenario and its success.
#[derive(Debug, Clone, Serialize)]
pub struct SolutionReport {
    /// The scenario's name.
    pub scenario: String,
    /// The method's name (`exact`, `greedy`, ...).
    pub method: String,
    /// Robots of each species at each task.
    pub assignment: Assignment,
    /// ln P_m per task (minus infinity, JSON null, where a task cannot succeed).
    pub task_log_success: Vec<f64>,
    /// P_m per task.
    pub task_success: Vec<f64>,
    /// min_m P_m.
    pub min_success: f64,
    /// min_m ln P_m.
    pub min_log_success: f64,
    /// Wall time of the method.
    pub seconds: f64,
}

impl SolutionReport {
    /// The report of `s`, found by `method` in `seconds`.
    pub fn new(scenario: &Scenario, method: &str, s: &Solution, seconds: f64) -> Self {
        SolutionReport {
            scenario: scenario.name.clone(),
            method: method.into(),
            assignment: s.assignment.clone(),
            task_log_success: s.task_log_success.clone(),
            task_success: s.task_success(),
            min_success: s.min_success(),
            min_log_success: s.min_log_success(),
            seconds,
        }
    }
}

/// The reference an allocation was checked against, as fields of the allocation's report:
/// `optimum` and `ratio_to_optimum`, or `bound` and `ratio_to_bound` (a certified lower
/// bound on the ratio). A ratio is null where the reference is 0.
#[derive(Debug, Clone, Serialize)]
#[serde(untagged)]
pub enum Against {
    /// The exact optimum.
    Optimum {
        /// The optimum's allocation and success.
        optimum: swarm::Reference,
        /// min success over the optimum's.
        ratio_to_optimum: Option<f64>,
    },
    /// A certified upper bound on the optimum.
    Bound {
        /// The bound and the best allocation it had in hand.
        bound: BoundReport,
        /// min success over the bound: the ratio to the optimum is at least this.
        ratio_to_bound: Option<f64>,
        /// The allocation the bound built (`bound.reached_min_success`) beats the one this
        /// report describes: the figures above are the method's, not the best in hand.
        bound_allocation_better: bool,
    },
}

impl Against {
    /// `r` set beside an allocation of min ln P `min_log_success`.
    pub fn of(r: &Reference, min_log_success: f64) -> Self {
        let ratio = r.ratio(min_log_success);
        match r {
            Reference::Optimum(s) => Against::Optimum {
                optimum: swarm::Reference::optimum(s),
                ratio_to_optimum: ratio,
            },
            Reference::Bound(b) => Against::Bound {
                bound: BoundReport::of(b),
                ratio_to_bound: ratio,
                bound_allocation_better: b.reached > min_log_success,
            },
        }
    }
}

/// `rata solve --json`: the solution, what its reference reached (null with
/// `--no-reference`, for exact, or with a budget of 0) and the reference itself.
#[derive(Debug, Clone, Serialize)]
pub struct SolveReport {
    /// The method's solution.
    #[serde(flatten)]
    pub solution: SolutionReport,
    /// What the reference reached within `--reference-seconds`, and its time.
    pub reference: Option<ReferenceStatus>,
    /// The reference, where one was reached.
    #[serde(flatten)]
    pub against: Option<Against>,
}

/// exact beyond its budget in `rata suite`: the certified bound in the optimum's place.
#[derive(Debug, Clone, Serialize)]
pub struct BeyondReport {
    /// The scenario's name.
    pub scenario: String,
    /// Always `exact`.
    pub method: String,
    /// Time spent on the bound.
    pub seconds: f64,
    /// `bound`, or `not_reached` within `--reference-seconds`.
    pub reference: Reached,
    /// The bound, where one was reached (its ratio is to itself: 1).
    #[serde(flatten)]
    pub against: Option<Against>,
}

/// `rata evaluate --json`: an assignment's success, analytic and sampled.
#[derive(Debug, Clone, Serialize)]
pub struct EvaluateReport {
    /// The scenario's name.
    pub scenario: String,
    /// The assignment evaluated.
    pub assignment: Assignment,
    /// P_m per task, analytic.
    pub task_success: Vec<f64>,
    /// The same by sampling robots' traits.
    pub monte_carlo: MonteCarlo,
}

/// `rata solve --estimate --json`: what a method is estimated to take, the figures its
/// budget is checked against.
#[derive(Debug, Clone, Serialize)]
pub struct EstimateReport {
    /// The method's name.
    pub method: String,
    /// Estimated wall time.
    pub seconds: f64,
    /// Estimated peak memory, in bytes.
    pub bytes: u64,
}

impl EstimateReport {
    /// The report of `method`'s estimate `c`.
    pub fn new(method: &str, c: &Cost) -> Self {
        EstimateReport {
            method: method.into(),
            seconds: c.seconds,
            // Estimates beyond u64 saturate; they are refused long before that.
            bytes: c.bytes as u64,
        }
    }
}
