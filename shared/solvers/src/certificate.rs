//! The certificate that steers the auction's restarts (`restarts::Certificate`): before the
//! first round, from every robot's belief, the min ln P_m the auction's first search will
//! reach (its centralized twin, one search), a certified upper bound on the optimum's (the
//! species-price bound, bisected up from that value), and the allocation the bound built
//! from its coalitions where it beats the first search (the restarts' first start).
//!
//! The bound runs to a budget of work (`BOXES`, boxes its pricing searches open), not of
//! time: what it proves is then the same on every run and machine, and the auction and its
//! twin stop their restarts at the same round. Whatever it has proved when the budget runs out is
//! still a bound (a step either proves its threshold or proves nothing).

use super::{Cancel, Work, bound, greedy};
use rata_proto::coalition::Roster;
use rata_proto::model::Scenario;
use rata_proto::restarts::Certificate;

/// Boxes the steering bound may open over all its pricing searches (`Cancel::charge`):
/// where one search already reaches the optimum the bound certifies it within 30 000
/// (the default swarm 30, contested swarms of 102 to 1000 robots 900 to 27 000), while a
/// bound that cannot close on a wide swarm would run for tens of seconds (5 species, 7
/// tasks, 1000 robots: 24 s unbudgeted). Sized in docs/design/restarts.md.
pub const BOXES: u64 = 250_000;

/// The certificate of `scenario`'s auction under prior knowledge; None if `cancel`'s flag
/// or deadline stopped it (then nothing steers, on either side).
pub fn certificate(scenario: &Scenario, cancel: &Cancel) -> Option<Certificate> {
    let first_search = greedy::reached_within(scenario, greedy::Stages::ALL, cancel);
    let work = Work::new(BOXES);
    let within = cancel.with_work(&work);
    let (bound, better) = bound::certify_and_allocate(scenario, first_search, &within);
    let stopped = cancel.interrupted() || cancel.timed_out();
    (!stopped).then_some(Certificate {
        ceiling: bound.min_log_success,
        first_search,
        allocation: better.map(|s| s.assignment.rows()),
    })
}

/// The certificate for an auction over `roster`: the scenario's where every belief is its
/// species' prior (what the auctioneer checks before it steers), None otherwise (robots of
/// their own beliefs: the species bound is not theirs).
pub fn for_roster(scenario: &Scenario, roster: &Roster, cancel: &Cancel) -> Option<Certificate> {
    (*roster == Roster::prior(scenario))
        .then(|| certificate(scenario, cancel))
        .flatten()
}
