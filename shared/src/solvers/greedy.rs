//! The centralized form of the swarm's auction: the same bidders, bids and award rule,
//! computed in one process. Growth (unassigned robots join their best task), then exchange
//! (moves and swaps) until no bid improves the leximin objective; with restarts, further
//! such local searches from the boards `restarts::Restarts` gives, keeping the best.

use super::Cancel;
use crate::bidding::{Bid, Phase, apply_awards, best_bids, bidders, bids_per_robot, select_awards};
use crate::coalition::{Board, Roster, Slot};
use crate::model::{Assignment, Scenario};
use crate::restarts::Restarts;

pub use crate::bidding::{Stages, max_rounds};
pub use crate::coalition::to_assignment;

/// The outcome of a robot-level greedy run.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotAllocation {
    /// Every robot's slot at the end.
    pub slots: Vec<Slot>,
    /// Rounds over every local search.
    pub rounds: u32,
    /// Local searches after the first (with restarts).
    pub restarts: u32,
}

/// Runs the auction's rule centrally over any roster (prior or measured beliefs).
pub fn solve_roster(roster: &Roster, stages: Stages) -> RobotAllocation {
    run_rounds(
        roster,
        vec![Slot::Out; roster.num_robots()],
        stages,
        &Cancel::never(),
    )
    .expect("never cancelled")
}

/// Same, from given slots (robots marked Gone never take part); None once `cancel` is set.
/// With restarts, local searches follow one another as `Restarts` says, and the best
/// allocation of them all is the outcome; `rounds` counts them all.
pub fn run_rounds(
    roster: &Roster,
    slots: Vec<Slot>,
    stages: Stages,
    cancel: &Cancel,
) -> Option<RobotAllocation> {
    let mut board = Board::compute(roster, slots);
    let mut restarts = stages.restarts.then(Restarts::new);
    let mut rounds = 0;
    loop {
        rounds += local_search(roster, &mut board, stages, restarts.as_mut(), cancel)?;
        match restarts.as_mut().and_then(|r| r.next(roster, &board)) {
            Some(start) => board.set_slots(roster, &start),
            None => break,
        }
    }
    Some(match restarts {
        Some(r) => RobotAllocation {
            slots: r.best().expect("one search ended").to_vec(),
            rounds,
            restarts: r.restarts(),
        },
        None => RobotAllocation {
            slots: board.slots,
            rounds,
            restarts: 0,
        },
    })
}

/// One local search on `board`: growth, then exchange, until no bid improves (or the
/// round guard); its rounds.
fn local_search(
    roster: &Roster,
    board: &mut Board,
    stages: Stages,
    mut restarts: Option<&mut Restarts>,
    cancel: &Cancel,
) -> Option<u32> {
    let mut phase = Phase::Growth;
    let mut rounds = 0;
    let taking_part = board.slots.iter().filter(|s| **s != Slot::Gone).count();
    while rounds < max_rounds(roster.num_robots()) {
        if cancel.is_set() {
            return None;
        }
        let asked = bidders(roster, board, phase);
        let admitted =
            |r: &mut Restarts| r.admit_round(asked.len(), roster.num_tasks(), taking_part);
        if !asked.is_empty() && !restarts.as_deref_mut().is_none_or(admitted) {
            break;
        }
        let awards = if asked.is_empty() {
            Vec::new()
        } else {
            rounds += 1;
            let k = bids_per_robot(phase);
            let bids: Vec<Bid> = asked
                .iter()
                .flat_map(|&i| best_bids(roster, board, i as usize, phase, &asked, k))
                .collect();
            select_awards(roster, board, phase, &bids)
        };
        if awards.is_empty() {
            match stages.next(phase) {
                Some(next) => {
                    phase = next;
                    continue;
                }
                None => break,
            }
        }
        apply_awards(roster, board, &awards);
    }
    Some(rounds)
}

/// Species-level greedy: robots know their species' prior.
pub fn solve(scenario: &Scenario, stages: Stages) -> Assignment {
    let roster = Roster::prior(scenario);
    to_assignment(&roster, &solve_roster(&roster, stages).slots)
}

/// The min ln P_m the species-level greedy (one search) reaches: a value the optimum is
/// known to reach, where a bisection towards it starts.
pub fn reached(scenario: &Scenario) -> f64 {
    reached_within(scenario, Stages::ALL, &super::Cancel::never())
}

/// `reached` with these stages, or minus infinity if `cancel` stops greedy first.
pub fn reached_within(scenario: &Scenario, stages: Stages, cancel: &super::Cancel) -> f64 {
    let roster = crate::coalition::Roster::prior(scenario);
    let start = vec![crate::coalition::Slot::Out; roster.num_robots()];
    match run_rounds(&roster, start, stages, cancel) {
        Some(a) => {
            let x = to_assignment(&roster, &a.slots);
            crate::objective::min_log(&crate::success::assignment_log_success(scenario, &x))
        }
        None => f64::NEG_INFINITY,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::study::generate::{Family, instance};

    /// At swarm scale growth sends groups, and the auction's rounds grow with the log of
    /// the swarm: the `swarm` family's first instance at 100 and at 2000 robots (one robot
    /// per award, 101 and 1969 rounds).
    #[test]
    fn rounds_grow_with_the_log_of_the_swarm() {
        let rounds = |n| {
            let roster = Roster::prior(&instance(Family::Swarm, 1, 0, n));
            solve_roster(&roster, Stages::ALL).rounds
        };
        assert_eq!((rounds(100), rounds(2000)), (101, 246));
    }
}
