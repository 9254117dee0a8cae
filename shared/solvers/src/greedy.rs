//! The centralized form of the swarm's auction: the same bidders, bids and award rule,
//! computed in one process. Growth (unassigned robots join their best task), then exchange
//! (moves and swaps) until no bid improves the leximin objective; with restarts, further
//! such local searches from the boards `restarts::Restarts` gives, in lanes
//! (`lanes::Lanes`), keeping the best.

use super::Cancel;
use rata_proto::coalition::{Roster, Slot};
use rata_proto::lanes::{LANES, Lanes};
use rata_proto::model::{Assignment, Scenario};
use rata_proto::restarts::Steering;

pub use rata_proto::bidding::{Stages, max_rounds};
pub use rata_proto::coalition::to_assignment;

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
/// With restarts, local searches run in `lanes::LANES` lanes as `Restarts` says, and the
/// best allocation of them all is the outcome; `rounds` counts the rounds of them all.
/// Nothing steers the restarts: the auction's twin is `twin`.
pub fn run_rounds(
    roster: &Roster,
    slots: Vec<Slot>,
    stages: Stages,
    cancel: &Cancel,
) -> Option<RobotAllocation> {
    run_in_lanes(roster, slots, stages, LANES, None, cancel)
}

/// The auction's twin over `roster` (beliefs about `scenario`'s species) from `slots`: its
/// restarts steered by the certificate the auctioneer computes (`certificate::for_roster`),
/// in `width` lanes.
pub fn twin(
    scenario: &Scenario,
    roster: &Roster,
    slots: Vec<Slot>,
    (stages, width): (Stages, usize),
    cancel: &Cancel,
) -> Option<RobotAllocation> {
    let certificate = stages
        .restarts
        .then(|| super::certificate::for_roster(scenario, roster, cancel))
        .flatten();
    let steering = certificate.map(|c| c.steering(&slots));
    run_in_lanes(roster, slots, stages, width, steering.as_ref(), cancel)
}

/// `run_rounds` with the searches in `width` lanes, as the auction runs them: each round
/// every lane's bidders bid on its board, and each lane awards on its own; the restarts
/// steered as `steering` says, if given, as the auctioneer steers them.
pub fn run_in_lanes(
    roster: &Roster,
    slots: Vec<Slot>,
    stages: Stages,
    width: usize,
    steering: Option<&Steering>,
    cancel: &Cancel,
) -> Option<RobotAllocation> {
    let mut lanes = Lanes::new(roster, slots, stages, width);
    if let Some(s) = steering {
        lanes.steer(s);
    }
    let mut rounds = 0;
    loop {
        if cancel.is_set() {
            return None;
        }
        let planned = lanes.plan(roster);
        if planned.is_empty() {
            break;
        }
        rounds += 1;
        let bids = lanes.bids_of(roster, &planned);
        lanes.close(roster, &planned, &bids);
    }
    Some(RobotAllocation {
        slots: lanes.allocation(),
        rounds,
        restarts: lanes.restarts(),
    })
}

/// Species-level greedy: robots know their species' prior (with restarts, the auction's
/// twin, steered).
pub fn solve(scenario: &Scenario, stages: Stages) -> Assignment {
    solve_within(scenario, stages, &Cancel::never()).expect("never cancelled")
}

/// `solve`, or None once `cancel` is set.
pub fn solve_within(scenario: &Scenario, stages: Stages, cancel: &Cancel) -> Option<Assignment> {
    let roster = Roster::prior(scenario);
    let start = vec![Slot::Out; roster.num_robots()];
    let twin = twin(scenario, &roster, start, (stages, LANES), cancel)?;
    Some(to_assignment(&roster, &twin.slots))
}

/// The min ln P_m the species-level greedy (one search) reaches: a value the optimum is
/// known to reach, where a bisection towards it starts.
pub fn reached(scenario: &Scenario) -> f64 {
    reached_within(scenario, Stages::ALL, &super::Cancel::never())
}

/// `reached` with these stages, or minus infinity if `cancel` stops greedy first.
pub fn reached_within(scenario: &Scenario, stages: Stages, cancel: &super::Cancel) -> f64 {
    let success = |x: Assignment| rata_proto::success::assignment_log_success(scenario, &x);
    solve_within(scenario, stages, cancel).map_or(f64::NEG_INFINITY, |x| {
        rata_proto::objective::min_log(&success(x))
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::generate::{Family, instance};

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

    /// Where the certificate is wide open (a held-out `wide` swarm of 150 robots, its first
    /// search more than 1e-3 below the bound), steered restarts search past the plain work
    /// budget, which ends them with the first search, and reach further.
    #[test]
    fn restarts_search_on_while_the_certificate_is_wide_open() {
        let sc = instance(Family::Wide, 1, 2, 150);
        let roster = Roster::prior(&sc);
        let start = vec![Slot::Out; roster.num_robots()];
        let never = Cancel::never();
        let lanes = (Stages::RESTARTS, LANES);
        let steered = twin(&sc, &roster, start.clone(), lanes, &never).unwrap();
        let plain = run_in_lanes(&roster, start, Stages::RESTARTS, LANES, None, &never).unwrap();
        let one = solve_roster(&roster, Stages::ALL).rounds;
        assert_eq!((one, plain.rounds, steered.rounds), (156, 156, 685));
        let min = |slots: &[Slot]| {
            let x = to_assignment(&roster, slots);
            rata_proto::objective::min_log(&rata_proto::success::assignment_log_success(&sc, &x))
        };
        let (got, before) = (min(&steered.slots), min(&plain.slots));
        assert_eq!(
            (format!("{got:.6}"), format!("{before:.6}")),
            ("-3.675704".into(), "-3.884827".into())
        );
    }
}
