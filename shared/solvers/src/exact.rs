//! The exact integer optimum of the paper's max-min problem (its eqs. 4-6), leximin ties,
//! by whichever of two exact methods is estimated cheaper: the dynamic program over pairs
//! of robot-count vectors (`dp`), or thresholds (`threshold`), which reaches swarm scale.
//! Both give the leximin-optimal values; where several allocations share them, each picks
//! its own deterministically.

use super::cost::{self, Cost};
use super::dp::{self, LeximinCombine};
use super::{Cancel, SolveError, greedy, threshold};
use rata_proto::model::{Assignment, Scenario};
use rata_proto::objective::Leximin;
use rata_proto::success::{assignment_log_success, task_log_success};

/// How `solve` reaches the optimum.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Route {
    /// Over remaining-robot vectors (`dp`): small swarms, many tasks.
    DynamicProgram,
    /// Per-task thresholds over the lattice (`threshold`): swarm scale.
    Thresholds,
}

impl Route {
    /// The route's name, as reports show it.
    pub fn name(self) -> &'static str {
        match self {
            Route::DynamicProgram => "dynamic program",
            Route::Thresholds => "thresholds",
        }
    }
}

/// Thresholds unless the dynamic program is estimated faster (and fits where they don't).
pub fn prefers_thresholds(dp: &Cost, thresholds: &Cost) -> bool {
    thresholds.seconds < dp.seconds || !dp.seconds.is_finite()
}

/// The route `solve` takes: the one estimated faster.
pub fn route(scenario: &Scenario) -> Route {
    let (dp, th) = (
        cost::exact_by_dynamic_program(scenario),
        cost::thresholds(scenario),
    );
    if prefers_thresholds(&dp, &th) {
        Route::Thresholds
    } else {
        Route::DynamicProgram
    }
}

/// The exact optimum (leximin ties), by the faster route.
pub fn solve(scenario: &Scenario, cancel: &Cancel) -> Result<Assignment, SolveError> {
    match route(scenario) {
        Route::DynamicProgram => by_dynamic_program(scenario, cancel),
        Route::Thresholds => by_thresholds(scenario, cancel),
    }
}

/// The exact optimum by the dynamic program over remaining-robot vectors.
pub fn by_dynamic_program(scenario: &Scenario, cancel: &Cancel) -> Result<Assignment, SolveError> {
    dp::solve(
        &scenario.counts(),
        scenario.num_tasks(),
        &LeximinCombine,
        |m, x| task_log_success(scenario, m, x),
        cancel,
    )
}

/// Thresholds, from the centralized greedy's values (a reachable floor: the bisection
/// starts there, not at -inf).
pub fn by_thresholds(scenario: &Scenario, cancel: &Cancel) -> Result<Assignment, SolveError> {
    let start = greedy::solve(scenario, greedy::Stages::ALL);
    let floor = Leximin::new(&assignment_log_success(scenario, &start)).0;
    threshold::solve(scenario, &floor, cancel)
}
