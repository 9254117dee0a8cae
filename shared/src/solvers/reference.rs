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
/// greedy's value, all within `options.reference_seconds` (which must be more than 0). Exact
/// is tried only if its estimate takes at most half of that time, and is stopped at 60% of
/// it should it overrun; the bound is bisected until the deadline. `OutOfTime` if not one
/// step of the bound was done in time; `Cancelled` if `cancel`'s flag is set.
pub fn reference(
    scenario: &Scenario,
    options: &Options,
    cancel: &Cancel,
) -> Result<Reference, SolveError> {
    reference_above(scenario, options, cancel, None)
}

/// `reference`, with the bound's bisection started from `reached`, the min ln P of an
/// allocation of this scenario already in hand (the method being checked), instead of
/// running greedy for it: the bound then gets the whole budget.
pub fn reference_above(
    scenario: &Scenario,
    options: &Options,
    cancel: &Cancel,
    reached: Option<f64>,
) -> Result<Reference, SolveError> {
    let cancel = &cancel.within(std::time::Duration::from_secs_f64(
        options.reference_seconds,
    ));
    let budget = cancel.left();
    let exact_fits = cancel.left().is_none_or(|left| {
        super::cost::estimate(scenario, Method::Exact, options).seconds <= 0.5 * left.as_secs_f64()
    });
    if exact_fits {
        // Exact may overrun its estimate: it gets 60% of the time, the bound the rest.
        let exact_cancel = match budget {
            Some(left) => cancel.within(left.mul_f64(0.6)),
            None => *cancel,
        };
        match super::solve_with(scenario, Method::Exact, options, &exact_cancel) {
            Ok(s) => return Ok(Reference::Optimum(s)),
            Err(SolveError::Cancelled) if cancel.interrupted() => {
                return Err(SolveError::Cancelled);
            }
            Err(_) => {}
        }
    }
    let reached = reached.unwrap_or_else(|| greedy::reached_within(scenario, cancel));
    let b = bound::certify(scenario, reached, cancel);
    if cancel.interrupted() {
        return Err(SolveError::Cancelled);
    }
    if b.steps == 0 && cancel.timed_out() {
        let seconds = budget.map_or(0.0, |b| (b.as_secs_f64() * 10.0).round() / 10.0);
        return Err(SolveError::OutOfTime { seconds });
    }
    Ok(Reference::Bound(b))
}
