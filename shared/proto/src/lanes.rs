//! Local searches in lanes: several searches advance in the same round, each on a board of
//! its own. A round asks each lane's bidders (their classes' delegates are woken once, each
//! computing its class's bids in every lane: `delegates`), then awards each lane on its own
//! board. Where a lane's search ends, `Restarts` gives it the next start; idle lanes take
//! starts as they come. So a restart costs the robots' bid computation, not a round trip of
//! wake-ups.
//!
//! Where a lane's exchange has many representatives (a swarm of robots of their own
//! beliefs), its rounds focus (`focus`): after a round with awards, the next asks the
//! robots with the best bids, those moved and a slice of the rest in turn, and only a
//! full round without awards ends the phase.
//!
//! Searches meet: a restart whose exchange reaches a board another search's round was
//! asked on ends there, as it could only follow that search's path.
//!
//! The auctioneer and the centralized `greedy` both step this driver, which makes the
//! auction its twin robot by robot at any width: the same lanes in the same order, the same
//! starts handed out in lane order, the same awards.

use crate::bidding::{
    Bid, Partners, Phase, Stages, apply_awards, best_bids, bidders, bids_per_robot, max_rounds,
    select_awards,
};
use crate::coalition::{Board, Roster, Slot, representatives};
use crate::focus::Focus;
use crate::restarts::{Restarts, Steering};
use std::collections::HashSet;

/// Lanes an auction with restarts runs (sized in `docs/design/lanes.md`: at 8 the `swarm`
/// and `contested` families reach 0.99 of their references on every instance measured).
pub const LANES: usize = 8;
/// The most lanes a round may carry: what the transports size their buffers by.
pub const MAX_LANES: usize = 8;

/// One lane's part in a round: its phase and whom it asks, ascending.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LaneRound {
    /// The lane.
    pub lane: usize,
    /// Its phase.
    pub phase: Phase,
    /// Its bidders, ascending.
    pub bidders: Vec<u32>,
    /// Whom the round would ask unfocused, how many: in an exchange round the board's
    /// representatives, every bidder's swap partners (`focus`).
    pub representatives: usize,
    /// It asks only some of them: it follows a focusing round with awards (`focus`).
    pub focused: bool,
}

#[derive(Debug, Clone)]
struct Lane {
    board: Board,
    phase: Phase,
    /// Rounds of the lane's current search (the guard `max_rounds` is per search).
    rounds: u32,
    /// A search is under way.
    searching: bool,
    /// Its last round awarded nothing: the phase is over.
    phase_over: bool,
    /// Whom the next exchange round asks besides its slice, if it is focused (`focus`).
    focus: Option<Vec<u32>>,
}

/// The local searches of one auction, in lanes, and its restarts.
#[derive(Debug, Clone)]
pub struct Lanes {
    lanes: Vec<Lane>,
    stages: Stages,
    restarts: Option<Restarts>,
    /// A repair: one search, never cut by the budget, ending the auction.
    repairing: bool,
    /// The lane running the auction's first search, until it ends.
    first: Option<usize>,
    /// Local searches after the first that have run a round.
    restarts_run: u32,
    /// When exchange rounds focus.
    focus: Focus,
    /// The boards exchange rounds have been asked on, by any search (focused lanes aside).
    /// A round's outcome is a function of its board alone, so a restart that reaches one of
    /// them can only follow the path of the search that was there: it ends instead (the
    /// first search never does: it is never cut, so its path is always followed to the end).
    /// Kept a byte per robot, as on the wire.
    passed: HashSet<Vec<u8>>,
}

impl Lanes {
    /// An auction's searches from `slots` (robots Gone never take part): the first search
    /// in lane 0, the other `width - 1` lanes idle until restarts give them starts.
    pub fn new(roster: &Roster, slots: Vec<Slot>, stages: Stages, width: usize) -> Self {
        assert!((1..=MAX_LANES).contains(&width), "lanes: {width}");
        let width = if stages.restarts { width } else { 1 };
        let board = Board::compute(roster, slots);
        let lane = |searching| Lane {
            board: board.clone(),
            phase: Phase::Growth,
            rounds: 0,
            searching,
            phase_over: false,
            focus: None,
        };
        Lanes {
            lanes: (0..width).map(|l| lane(l == 0)).collect(),
            stages,
            restarts: stages.restarts.then(|| Restarts::new(width)),
            repairing: false,
            first: Some(0),
            restarts_run: 0,
            focus: Focus::AUCTION,
            passed: HashSet::new(),
        }
    }

    /// Restarts after a search that has ended at `slots` (a mission repair's warm search):
    /// every lane idle, each taking kicks of that allocation (`Restarts::after`); the
    /// outcome is the best found, that allocation included.
    pub fn after(roster: &Roster, slots: Vec<Slot>, stages: Stages, width: usize) -> Self {
        let mut lanes = Lanes::new(roster, slots, stages, width);
        lanes.lanes[0].searching = false;
        lanes.first = None;
        lanes.restarts = stages
            .restarts
            .then(|| Restarts::after(lanes.lanes.len(), roster, &lanes.lanes[0].board));
        lanes
    }

    /// The same searches with exchange rounds focused as `focus` says (the auction's is
    /// `Focus::AUCTION`).
    pub fn with_focus(mut self, focus: Focus) -> Self {
        self.focus = focus;
        self
    }

    /// Steers the restarts (before the first round): the auction is its first search
    /// alone, or its restarts stop once the best allocation is certified.
    pub fn steer(&mut self, steering: &Steering) {
        assert!(self.lanes[0].rounds == 0, "steered before the first round");
        if steering.one_search {
            self.restarts = None;
            self.lanes.truncate(1);
        } else if let Some(r) = &mut self.restarts {
            r.steer(&steering.certificate);
        }
    }

    /// Lane `lane`'s board.
    pub fn board(&self, lane: usize) -> &Board {
        &self.lanes[lane].board
    }

    /// Lanes, busy or idle.
    pub fn width(&self) -> usize {
        self.lanes.len()
    }

    /// Local searches after the first that ran (a start the budget cut before its first
    /// round is not one).
    pub fn restarts(&self) -> u32 {
        self.restarts_run
    }

    /// The next round: each busy lane's phase and bidders, in lane order (phases without
    /// bidders are skipped, searches that end hand their lane the next start). Empty when
    /// every search is over: `allocation` is then the outcome. Each call is a round (a
    /// round asked again after a robot was lost is charged again).
    pub fn plan(&mut self, roster: &Roster) -> Vec<LaneRound> {
        let mut planned = Vec::new();
        for l in 0..self.lanes.len() {
            if let Some(round) = self.advance(roster, l) {
                planned.push(round);
            }
        }
        if !self.repairing {
            planned = self.admit(roster, planned);
        }
        for round in &planned {
            self.lanes[round.lane].rounds += 1;
        }
        planned
    }

    /// The lanes of `planned` the restarts' budget lets run this round, charged. Once it
    /// is spent, searches end, but not the first, which is never cut. Beside the first
    /// search, other lanes join in lane order while the round leaves the budget unspent;
    /// the rest wait (a thousand robots of their own beliefs spend it in one round, and
    /// their auction stays one search).
    fn admit(&mut self, roster: &Roster, mut planned: Vec<LaneRound>) -> Vec<LaneRound> {
        let Some(r) = &self.restarts else {
            return planned;
        };
        let tasks = roster.num_tasks();
        let work = |l: &LaneRound| Restarts::round_work(l.bidders.len(), l.representatives, tasks);
        let first = self.first;
        let is_first = |l: &LaneRound| Some(l.lane) == first;
        if r.spent() {
            let (keep, cut): (Vec<_>, Vec<_>) = planned.into_iter().partition(is_first);
            for l in cut {
                self.end_search(roster, l.lane);
            }
            planned = keep;
        } else if let Some(head) = planned.iter().find(|l| is_first(l)) {
            let mut total = work(head);
            planned.retain(|l| {
                let joins = is_first(l) || r.fits_beside_first(total + work(l));
                total += if joins && !is_first(l) { work(l) } else { 0 };
                joins
            });
        }
        let taking_part = self.lanes[0].board.slots.iter();
        let taking_part = taking_part.filter(|s| **s != Slot::Gone).count();
        let total: u64 = planned.iter().map(work).sum();
        if let Some(r) = &mut self.restarts
            && !planned.is_empty()
        {
            r.charge(total, taking_part);
        }
        // A search's first round makes it a restart (all but the auction's first).
        let new = planned.iter().filter(|l| self.lanes[l.lane].rounds == 0);
        self.restarts_run += new.filter(|l| !is_first(l)).count() as u32;
        planned
    }

    /// Brings lane `l` to a phase with bidders, ending searches (and taking new starts) as
    /// it must: its part in the next round, or None if it has no search left.
    fn advance(&mut self, roster: &Roster, l: usize) -> Option<LaneRound> {
        if !self.lanes[l].searching {
            self.take_spare(roster, l);
        }
        while self.lanes[l].searching {
            let lane = &mut self.lanes[l];
            if std::mem::take(&mut lane.phase_over) {
                match self.stages.next(lane.phase) {
                    Some(next) => lane.phase = next,
                    None => self.end_search(roster, l),
                }
                continue;
            }
            if lane.rounds >= max_rounds(roster.num_robots()) {
                self.end_search(roster, l);
                continue;
            }
            let mut asked = bidders(roster, &lane.board, lane.phase);
            if asked.is_empty() {
                lane.phase_over = true;
                continue;
            }
            let exchange = matches!(lane.phase, Phase::Exchange { .. });
            if exchange && !self.focus.applies(lane.phase, asked.len()) && !self.repairing {
                let board = lane.board.slots.iter().map(|s| s.to_byte()).collect();
                let met = !self.passed.insert(board);
                if met && self.first != Some(l) {
                    self.end_search(roster, l);
                    continue;
                }
            }
            let representatives = asked.len();
            let mut focused = false;
            if let Some(focus) = &lane.focus {
                let narrowed = self.focus.asks(&asked, focus, lane.rounds);
                if !narrowed.is_empty() {
                    focused = true;
                    asked = narrowed;
                }
            }
            return Some(LaneRound {
                lane: l,
                phase: lane.phase,
                bidders: asked,
                representatives,
                focused,
            });
        }
        None
    }

    /// Every bid of the round `planned`, lane by lane, computed in this process: what the
    /// robots send, as `greedy` (the auction's twin) gathers it.
    pub fn bids_of(&self, roster: &Roster, planned: &[LaneRound]) -> Vec<Vec<Bid>> {
        let bids = |l: &LaneRound| {
            let leads = l.bidders.iter().copied();
            lane_bids(roster, self.board(l.lane), l.phase, leads, &l.bidders)
        };
        planned.iter().map(bids).collect()
    }

    /// The round `planned` (what `plan` gave) closes with `bids[k]` offered in its k-th
    /// lane: each lane's awards, applied to its board; how many each made.
    pub fn close(
        &mut self,
        roster: &Roster,
        planned: &[LaneRound],
        bids: &[Vec<Bid>],
    ) -> Vec<usize> {
        assert_eq!(planned.len(), bids.len(), "one list of bids per lane");
        let mut made = Vec::with_capacity(planned.len());
        for (round, offered) in planned.iter().zip(bids) {
            let lane = &mut self.lanes[round.lane];
            let awards = select_awards(roster, &lane.board, round.phase, offered);
            let focusing = self.focus.applies(round.phase, round.representatives);
            let before = focusing.then(|| lane.board.slots.clone());
            apply_awards(roster, &mut lane.board, &awards);
            // A focused round that awards nothing is followed by a full one: only a full
            // round without awards ends the phase.
            lane.phase_over = awards.is_empty() && !round.focused;
            lane.focus = (before.filter(|_| !awards.is_empty()))
                .map(|before| self.focus.after(offered, &before, &lane.board.slots));
            made.push(awards.len());
        }
        made
    }

    /// Lane `l`'s search is over: it takes the next start, or idles.
    fn end_search(&mut self, roster: &Roster, l: usize) {
        let lane = &mut self.lanes[l];
        lane.searching = false;
        if self.repairing {
            return;
        }
        let first = self.first == Some(l);
        if first {
            self.first = None;
        }
        let next = (self.restarts.as_mut()).and_then(|r| r.next(roster, &lane.board, first));
        if let Some(start) = next {
            self.start(roster, l, &start);
        }
    }

    /// An idle lane takes a start if restarts have one.
    fn take_spare(&mut self, roster: &Roster, l: usize) {
        if self.repairing {
            return;
        }
        let slots = &self.lanes[l].board.slots;
        if let Some(start) = self.restarts.as_mut().and_then(|r| r.spare(roster, slots)) {
            self.start(roster, l, &start);
        }
    }

    fn start(&mut self, roster: &Roster, l: usize, slots: &[Slot]) {
        let lane = &mut self.lanes[l];
        lane.board.set_slots(roster, slots);
        lane.phase = Phase::Growth;
        lane.rounds = 0;
        lane.searching = true;
        lane.phase_over = false;
        lane.focus = None;
    }

    /// The allocation once every search is over: the best found (or the one search's end).
    /// A repair's is the better of its end and the best found before.
    pub fn allocation(&mut self) -> Vec<Slot> {
        let board = &self.lanes[0].board;
        match &mut self.restarts {
            Some(r) if self.repairing => r.keep_best(board).to_vec(),
            Some(r) => r
                .best()
                .map_or_else(|| board.slots.clone(), <[Slot]>::to_vec),
            None => board.slots.clone(),
        }
    }

    /// A repair: one search in lane 0 from `slots` (the final allocation without the robots
    /// it lost), never cut by the budget; other lanes stay idle.
    pub fn repair(&mut self, roster: &Roster, slots: &[Slot]) {
        self.repairing = true;
        self.lanes.iter_mut().for_each(|l| l.searching = false);
        self.start(roster, 0, slots);
    }

    /// Robot `robot` has left the auction: Gone on every board and in every start to come.
    pub fn robot_gone(&mut self, roster: &Roster, robot: usize) {
        for lane in &mut self.lanes {
            lane.board.move_robot(roster, robot, Slot::Gone);
        }
        if let Some(r) = &mut self.restarts {
            r.robot_gone(roster, robot);
        }
    }
}

/// Who computes each class's bids in a round: its lowest robot still taking part, by class
/// (`u32::MAX` for a class with none left). Robots of a class are interchangeable (one
/// belief), so one of them computes the bids of every lead of its class in every lane: a
/// round wakes a robot per class asked, not one per lead. With measured knowledge every
/// robot is a class of its own and computes its own bids.
pub fn delegates(roster: &Roster, slots: &[Slot]) -> Vec<u32> {
    let mut out = vec![u32::MAX; roster.classes.len()];
    for (i, slot) in slots.iter().enumerate().rev() {
        if *slot != Slot::Gone {
            out[roster.class_of[i] as usize] = i as u32;
        }
    }
    out
}

/// The bids of `leads` (ascending) in a lane of `phase` on `board`, each lead's best first,
/// with the lane's bidders as swap partners: what `greedy` gathers, and what the robots
/// computing for them send.
pub fn lane_bids(
    roster: &Roster,
    board: &Board,
    phase: Phase,
    leads: impl Iterator<Item = u32>,
    bidders: &[u32],
) -> Vec<Bid> {
    let k = bids_per_robot(phase);
    // Swap partners: every representative of the board (the bidders of a full round).
    let all = match phase {
        Phase::Exchange { swaps: true } => representatives(roster, &board.slots),
        _ => Vec::new(),
    };
    // Both ascending: those of `all` not among the bidders, in one pass.
    let mut asked = bidders.iter().peekable();
    let not_asked: Vec<u32> = (all.iter().copied())
        .filter(|&j| {
            while asked.next_if(|&&b| b < j).is_some() {}
            asked.peek() != Some(&&j)
        })
        .collect();
    let partners = Partners {
        all: &all,
        not_asked: &not_asked,
    };
    // Every bidder's swap bounds start from the board's tangents: worked out once.
    let tangents = std::cell::OnceCell::new();
    leads
        .flat_map(|i| best_bids(roster, board, i as usize, phase, partners, k, &tangents))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::emergency_response;
    use crate::restarts::WORK_BUDGET;

    /// Runs `lanes` to the end, computing every bid centrally: the lanes of each round.
    fn run(roster: &Roster, lanes: &mut Lanes) -> Vec<Vec<usize>> {
        let mut rounds = Vec::new();
        loop {
            let planned = lanes.plan(roster);
            if planned.is_empty() {
                return rounds;
            }
            let bids = lanes.bids_of(roster, &planned);
            lanes.close(roster, &planned, &bids);
            rounds.push(planned.iter().map(|l| l.lane).collect());
        }
    }

    /// The matching starts run beside the first search from its first round; but searches
    /// beside it join a round only while the round leaves the work budget unspent, and the
    /// first search is never cut: with all but one evaluation spent it runs alone, its 18
    /// rounds, and no restart runs (as a thousand robots of their own beliefs, which spend
    /// the budget in one round, stay one search).
    #[test]
    fn searches_beside_the_first_wait_for_the_work_budget() {
        let roster = Roster::prior(&emergency_response());
        let out = vec![Slot::Out; roster.num_robots()];
        let fresh = Lanes::new(&roster, out.clone(), Stages::RESTARTS, 8);
        let mut free = fresh.clone();
        let rounds = run(&roster, &mut free);
        assert_eq!(rounds[0], [0, 1, 2, 3, 4]);
        // 20 bidding rounds (the auction counts the final allocation's as its 21st).
        assert_eq!((rounds.len(), free.restarts()), (20, 23));
        let mut tight = fresh;
        let n = roster.num_robots();
        tight.restarts.as_mut().unwrap().charge(WORK_BUDGET - 1, n);
        let rounds = run(&roster, &mut tight);
        assert!(rounds.iter().all(|lanes| lanes == &[0]), "{rounds:?}");
        assert_eq!((rounds.len(), tight.restarts()), (18, 0));
        let mut one = Lanes::new(&roster, out, Stages::ALL, 8);
        assert_eq!((run(&roster, &mut one).len(), one.width()), (18, 1));
        assert_eq!(tight.allocation(), one.allocation());
    }

    /// Three hundred robots of their own beliefs (four species of 75, each robot a class of
    /// its own): after its first full round the exchange focuses, asking 4249 robots over
    /// 58 rounds where every round asking all takes 21 rounds of 300, and it ends on a full
    /// round in which no robot has an improving bid.
    #[test]
    fn an_exchange_of_many_beliefs_focuses_and_ends_where_no_robot_bids() {
        use crate::focus::Focus;
        use crate::knowledge::{Knowledge, robot_seed, sample_robot};
        let mut sc = crate::bidding::tests::four_species();
        sc.species.iter_mut().for_each(|s| s.count = 75);
        let measured = Knowledge::Measured { obs_noise: 1.0 };
        let beliefs = (0..300u32).map(|i| {
            let s = (i / 75) as u16;
            sample_robot(&sc.species[s as usize], s, measured, robot_seed(0, i)).0
        });
        let roster = Roster::new(&sc, beliefs.collect());
        let search = |focus: Focus| {
            let lanes = Lanes::new(&roster, vec![Slot::Out; 300], Stages::ALL, 1);
            let mut lanes = lanes.with_focus(focus);
            let mut exchange = Vec::new();
            loop {
                let planned = lanes.plan(&roster);
                let Some(round) = planned.first() else { break };
                if round.phase != Phase::Growth {
                    exchange.push((round.bidders.len(), round.representatives));
                }
                let bids = lanes.bids_of(&roster, &planned);
                lanes.close(&roster, &planned, &bids);
            }
            assert!(exchange.iter().all(|&(_, r)| r == 300));
            assert_eq!(exchange.first(), Some(&(300, 300)));
            assert_eq!(exchange.last(), Some(&(300, 300)));
            let board = Board::compute(&roster, lanes.allocation());
            let everyone = representatives(&roster, &board.slots);
            let phase = Phase::Exchange { swaps: true };
            let left = lane_bids(&roster, &board, phase, everyone.iter().copied(), &everyone);
            assert!(left.is_empty(), "{left:?}");
            let asked: usize = exchange.iter().map(|(b, _)| b).sum();
            (exchange.len(), asked)
        };
        assert_eq!(search(Focus::AUCTION), (58, 4249));
        assert_eq!(search(Focus::OFF), (21, 6300));
    }
}
