//! What an allocation is checked against: the exact optimum where it is within the budget,
//! otherwise a certified upper bound on it (`bound`).

use super::bound::{self, Bound};
use super::{Cancel, Method, Options, Solution, SolveError, greedy};
use rata_proto::model::Scenario;

/// What an allocation is checked against.
#[derive(Debug, Clone, PartialEq)]
pub enum Reference {
    /// The exact optimum.
    Optimum(Solution),
    /// A certified upper bound on it, where the optimum was out of reach.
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
        ratio(min_log_success, self.min_log_success())
    }
}

/// min success over a reference's, from their ln P: None when the reference's is minus
/// infinity (nothing can succeed).
pub fn ratio(min_log_success: f64, reference_min_log_success: f64) -> Option<f64> {
    let r = reference_min_log_success;
    (r > f64::NEG_INFINITY).then(|| (min_log_success - r).exp().min(1.0))
}

/// Exact estimated to take at most this long runs first; beyond it the bound runs first,
/// and exact only if the bound's certificate is not already tight.
const CHEAP_EXACT_SECONDS: f64 = 1.0;

/// The optimum, or a certified bound on it, within `options.reference_seconds` (which must
/// be more than 0):
/// - exact first where its estimate is at most `CHEAP_EXACT_SECONDS` and half the budget,
///   stopped at 60% of the budget should it overrun;
/// - otherwise the bound first (bisected up from the centralized greedy's value), and then
///   exact only if the bound is not within `bound::CERTIFIED_GAP` of an allocation it has
///   in hand and exact's estimate takes at most half of what is left.
///
/// `OutOfTime` if not one step of the bound was done in time; `Cancelled` if `cancel`'s
/// flag is set.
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
    let exact_cost = super::cost::estimate(scenario, Method::Exact, options);
    let exact_seconds = exact_cost.seconds;
    let fits_half = |c: &Cancel| {
        c.left()
            .is_none_or(|l| exact_seconds <= 0.5 * l.as_secs_f64())
    };
    if exact_seconds <= CHEAP_EXACT_SECONDS
        && fits_half(cancel)
        && let Some(r) = exact_within(scenario, options, cancel, 0.6, exact_cost)?
    {
        return Ok(r);
    }
    let reached =
        reached.unwrap_or_else(|| greedy::reached_within(scenario, greedy::Stages::ALL, cancel));
    // Where exact may follow, the bound leaves it the time exact is estimated to need.
    let exact_may_follow = exact_seconds > CHEAP_EXACT_SECONDS && fits_half(cancel);
    let bound_cancel = match cancel.left() {
        Some(left) if exact_may_follow => cancel.within(left.mul_f64(0.5)),
        _ => *cancel,
    };
    let b = bound::certify(scenario, reached, &bound_cancel);
    if cancel.interrupted() {
        return Err(SolveError::Cancelled);
    }
    let tight = b.min_log_success - b.reached <= bound::CERTIFIED_GAP;
    if !tight
        && exact_may_follow
        && fits_half(cancel)
        && let Some(r) = exact_within(scenario, options, cancel, 0.9, exact_cost)?
    {
        return Ok(r);
    }
    if b.steps == 0 && cancel.timed_out() {
        let seconds = budget.map_or(0.0, |b| (b.as_secs_f64() * 10.0).round() / 10.0);
        return Err(SolveError::OutOfTime { seconds });
    }
    Ok(Reference::Bound(b))
}

/// Exact within `share` of the time left: the optimum, or None if it did not finish.
/// `cost` is exact's estimate, taken once by the caller.
fn exact_within(
    scenario: &Scenario,
    options: &Options,
    cancel: &Cancel,
    share: f64,
    cost: super::cost::Cost,
) -> Result<Option<Reference>, SolveError> {
    let exact_cancel = match cancel.left() {
        Some(left) => cancel.within(left.mul_f64(share)),
        None => *cancel,
    };
    match super::solve_estimated(scenario, Method::Exact, options, &exact_cancel, cost) {
        Ok(s) => Ok(Some(Reference::Optimum(s))),
        Err(SolveError::Cancelled) if cancel.interrupted() => Err(SolveError::Cancelled),
        Err(_) => Ok(None),
    }
}
