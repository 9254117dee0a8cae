//! The exact integer optimum of the paper's max-min problem (its eqs. 4-6), leximin ties.

use super::dp::{self, LeximinCombine};
use super::{Cancel, SolveError};
use crate::model::{Assignment, Scenario};
use crate::success::task_log_success;

pub fn solve(scenario: &Scenario, cancel: &Cancel) -> Result<Assignment, SolveError> {
    dp::solve(
        &scenario.counts(),
        scenario.num_tasks(),
        (scenario.num_species() * scenario.num_traits()) as f64,
        &LeximinCombine,
        |m, x| task_log_success(scenario, m, x),
        cancel,
    )
}
