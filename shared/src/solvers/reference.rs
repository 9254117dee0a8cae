//! What an allocation is checked against: the exact optimum where it is within the budget,
//! otherwise a certified upper bound on it (`bound`).

use super::bound::{self, Bound};
use super::{Cancel, Method, Options, Solution, SolveError, greedy};
use crate::model::Scenario;

#[derive(Debug, Clone, PartialEq)]
pub enum Reference {
    Optimum(Solution),
    Bound(Bound),
}

impl Reference {
    /// The optimum's min ln P_m, or the bound on it.
    pub fn min_log_success(&self) -> f64 {
        match self {
            Reference::Optimum(s) => s.min_log_success(),
            Reference::Bound(b) => b.min_log_success,
        }
    }
    /// min success / the reference's: the ratio to the optimum, or a certified lower bound
    /// on it. None when the reference is 0 (nothing can succeed).
    pub fn ratio(&self, min_log_success: f64) -> Option<f64> {
        let r = self.min_log_success();
        (r > f64::NEG_INFINITY).then(|| (min_log_success - r).exp().min(1.0))
    }
}

/// The optimum if `exact` fits the budget, else the bound, bisected up from the centralized
/// greedy's value. Cancelled only if `cancel` is set.
pub fn reference(
    scenario: &Scenario,
    options: &Options,
    cancel: &Cancel,
) -> Result<Reference, SolveError> {
    match super::solve_with(scenario, Method::Exact, options, cancel) {
        Ok(s) => return Ok(Reference::Optimum(s)),
        Err(SolveError::Cancelled) => return Err(SolveError::Cancelled),
        Err(_) => {}
    }
    let b = bound::certify(scenario, greedy::reached(scenario), cancel);
    if cancel.is_set() {
        return Err(SolveError::Cancelled);
    }
    Ok(Reference::Bound(b))
}
