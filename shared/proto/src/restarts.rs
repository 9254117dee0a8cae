//! Restarts: the auction's way out of local optima. Growth, moves and swaps end where no
//! single robot's move or pairwise swap improves the allocation; on hard instances (tasks
//! short in expectation, many species with few robots) the optimum is often a different
//! matching of species to tasks, many robots away. So, once a local search has converged,
//! the auctioneer starts another from a new board and keeps the best allocation found:
//!
//! 1. matching starts: every robot of species s at task (s + k) mod M, or (k - s) mod M, for
//!    each k (2M boards: species-to-task matchings that growth, committing early, misses);
//! 2. kicks of the best allocation so far, each a group exchange between two slots (tasks or
//!    out): two whole coalitions trade places; all (or 2, half, all but one) robots of one
//!    species move; the robots of one species, or of two species, trade slots. Kicks that
//!    touch the bottleneck task come first; an improvement restarts the list from the new best.
//!
//! The robots still compute every bid: a restart is only a new board in a lane of the next
//! round's announcement, and what follows it is the same auction. Searches run in lanes
//! (`lanes`): several at once, each lane taking the next start when its search ends, so a
//! restart costs the robots' bid computation, not a round trip of wake-ups. Kicks need
//! species and slots only, never trait values. The search ends when `FAILING_LIMIT` kicks
//! per lane have ended without improving since the last improvement, the list is
//! exhausted, or after `MAX_RESTARTS`, or once its bid work or its rounds reach their
//! budgets (`WORK_BUDGET`, `ROUND_BUDGET`), so its cost is bounded at any swarm size,
//! deterministically (the same rounds in `greedy` and in every auction). The centralized
//! `greedy` runs this same driver in the same lanes, so the auction still equals it robot
//! by robot.
//!
//! A mission's repair restarts after its warm search (`Restarts::after`): from the
//! certificate's allocation, then kicks of the best, never the matching starts, and with
//! stops of their own (`REPAIR_PATIENCE`).

use crate::coalition::{Board, Roster, Slot};
use crate::objective::{Leximin, cmp_sorted};
use std::collections::VecDeque;

/// Kicks per lane that may end without improving, since the last improvement, before the
/// search stops (measured in one lane on 200 instances per family: 64 keeps every family at
/// its quality, 32 loses a twentieth of the hard ones; in 8 lanes, 8 x 64 closes the
/// `swarm` family's gaps at 250 to 2000 robots, see docs/design/lanes.md).
pub const FAILING_LIMIT: u32 = 64;
/// Restarts at most, whatever happens.
pub const MAX_RESTARTS: u32 = 1024;
/// The most bid work an auction may spend, its first search included, before restarts
/// stop, in candidate evaluations: a lane's round costs its bidders times (their moves plus
/// their swap partners), a round the sum over its lanes. The first search is never cut. A
/// thousand robots of their own beliefs (measured knowledge) spend a million in one
/// exchange round, so their auction is one search (its rounds' bids are a thousand robots'
/// each: 3.1-3.9 s at 1000 robots over iceoryx2 on 2 cores). In 8 lanes the `swarm` family
/// at 500 robots spends it in about 500 rounds, and 4x would double the rounds for no
/// instance newly at 0.99 of the optimum (docs/design/lanes.md).
pub const WORK_BUDGET: u64 = 1_000_000;
/// The work budget while a certificate is wide open (the best allocation more than
/// `OPEN_GAP` below its ceiling): something is known to be left to gain, so the search
/// goes on to the round budget. Measured on the held-out `wide` and `generalist` families
/// (docs/bench/2026-12-23-steering): with `WORK_BUDGET` their restarts ended with the first
/// search, 1 and 2 of 8 instances at 0.99 of the reference at 500 and 1000 robots. Robots
/// of their own beliefs have no certificate and keep `WORK_BUDGET`.
pub const OPEN_WORK_BUDGET: u64 = 64 * WORK_BUDGET;
/// How far (in ln P) below its ceiling the best allocation must be for `OPEN_WORK_BUDGET`:
/// a ratio of 0.999. Closer, what is left is mostly the bound's own slack (the branch
/// proves 5e-4), and the `swarm` family at 1000 robots would spend 700 rounds (1.0 s over
/// iceoryx2, against 0.6 s) for 2e-5.
pub const OPEN_GAP: f64 = 1e-3;
/// The most rounds an auction may run, its first search included, before restarts stop:
/// `ROBOT_ROUNDS` over the robots taking part, but never fewer than `ROUND_BUDGET`.
///
/// Derived from the time an auction may take over iceoryx2 (1 s at 1000 robots, 3 s at
/// 2000): a round of 8 lanes costs about 1.4 ms at 1000 robots and 1.6 ms at 2000 (2
/// cores, restarts of `scenarios/swarm-Nx5x3.toml`), so 700 rounds. Searches of the `swarm`
/// and `contested` families run to at most 1236 rounds at 2000 robots; cut at 700 every
/// instance stays at 0.99 of its reference or better (20 of 20 per family and size, the
/// least 0.9901). Small swarms get more rounds, which cost less there.
pub const ROUND_BUDGET: u64 = 700;
/// See `ROUND_BUDGET`.
pub const ROBOT_ROUNDS: u64 = 700_000;
/// A mission repair's restarts (after its warm search, which is never cut; their first
/// start the certificate's allocation, where it has one) stop, besides every other stop:
/// - where the best allocation is within `OPEN_GAP` of the ceiling (what is left is mostly
///   the bound's slack), once this many rounds have passed without improving it;
/// - elsewhere (the certificate open, or none), after `REPAIR_FAILING_LIMIT` kicks per lane
///   in a row that did not improve it: a count of searches, so it waits longer where each
///   search is longer (2000 robots with 30% lost, tasks short in expectation, where kicks
///   keep gaining for hundreds of rounds).
///
/// Sized in docs/design/missions.md (`examples/repair_sweep.rs`).
pub const REPAIR_PATIENCE: u64 = 32;
/// See `REPAIR_PATIENCE`.
pub const REPAIR_FAILING_LIMIT: u32 = 4;
/// Every species-to-task map is a start while there are at most this many (see
/// `matching_starts`): 3 species on 3 tasks make 27, where the desperate family's optima
/// pool species (measured on 200 instances: the 2M one-to-one maps alone leave 5 below 0.99
/// of the optimum, the worst at 0.02; all 27 leave none).
pub const MATCHING_STARTS: usize = 32;

/// What the auctioneer knows of the optimum before the first round, from every robot's
/// belief (prior knowledge: the species' priors): a certified upper bound on the optimum's
/// min ln P_m (`ceiling`), and the min ln P_m the auction's first search reaches, as its
/// centralized twin runs it (`first_search`). Restarts are steered by it: none where the
/// first search is within `CERTIFIED_GAP` of the ceiling, and none after the best
/// allocation found comes within it. It is a function of the beliefs alone (the bound runs
/// to a budget of work, not of time), so the auction and its twin stop at the same round.
#[derive(Debug, Clone, PartialEq)]
pub struct Certificate {
    /// A certified upper bound on the optimum's min ln P_m.
    pub ceiling: f64,
    /// The min ln P_m of the first search's allocation.
    pub first_search: f64,
    /// Robots of each species at each task (tasks x species) of an allocation the bound
    /// built from its coalitions, where it beats the first search: the restarts' first
    /// start, from which the robots search as from any other.
    pub allocation: Option<Vec<Vec<u32>>>,
}

/// How close (in ln P) to the ceiling an allocation is certified: within a ratio of
/// e^-1e-4 = 0.9999 of the optimum's min success.
pub const CERTIFIED_GAP: f64 = 1e-4;

impl Certificate {
    /// Whether an allocation of min ln P_m `min_log_success` is certified.
    pub fn certifies(&self, min_log_success: f64) -> bool {
        within_gap(min_log_success, self.ceiling)
    }

    /// How it steers an auction from `slots`: the auction is its first search alone where
    /// that search is certified and every robot takes part in it, as the certificate
    /// assumed (decided once, before the first round: a twin replays the decision).
    pub fn steering(&self, slots: &[Slot]) -> Steering {
        let everyone = slots.iter().all(|s| *s == Slot::Out);
        Steering {
            certificate: self.clone(),
            one_search: everyone && self.certifies(self.first_search),
        }
    }
}

/// How a certificate steers one auction (`Certificate::steering`).
#[derive(Debug, Clone, PartialEq)]
pub struct Steering {
    /// The certificate.
    pub certificate: Certificate,
    /// The auction is its first search alone; otherwise restarts stop once the best
    /// allocation is certified.
    pub one_search: bool,
}

fn within_gap(min_log_success: f64, ceiling: f64) -> bool {
    min_log_success >= ceiling - CERTIFIED_GAP
}

/// A perturbation of an allocation: robots of the named slots and species change places.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kick {
    /// The coalitions of two slots trade places.
    SwapCoalitions(Slot, Slot),
    /// The first `count` robots (by id) of `species` in `from` go to `to`.
    MoveGroup {
        species: u16,
        from: Slot,
        to: Slot,
        count: usize,
    },
    /// Robots of species `p` in slot `a` and of species `q` in slot `b` trade slots.
    SwapGroups { p: u16, a: Slot, q: u16, b: Slot },
}

impl Kick {
    fn apply(self, roster: &Roster, best: &[Slot]) -> Vec<Slot> {
        let mut out = best.to_vec();
        match self {
            Kick::SwapCoalitions(a, b) => out.iter_mut().for_each(|s| {
                if *s == a {
                    *s = b
                } else if *s == b {
                    *s = a
                }
            }),
            Kick::MoveGroup {
                species,
                from,
                to,
                count,
            } => {
                let members = (0..best.len()).filter(|&i| best[i] == from);
                for i in members
                    .filter(|&i| roster.species(i) == species)
                    .take(count)
                {
                    out[i] = to;
                }
            }
            Kick::SwapGroups { p, a, q, b } => {
                for (i, s) in out.iter_mut().enumerate() {
                    let sp = roster.species(i);
                    if sp == p && best[i] == a {
                        *s = b;
                    } else if sp == q && best[i] == b {
                        *s = a;
                    }
                }
            }
        }
        out
    }

    fn touches(self, slot: Slot) -> bool {
        match self {
            Kick::SwapCoalitions(a, b) | Kick::SwapGroups { a, b, .. } => a == slot || b == slot,
            Kick::MoveGroup { from, to, .. } => from == slot || to == slot,
        }
    }
}

/// The kicks of `best`, those touching its bottleneck task first.
fn kicks(roster: &Roster, best: &Board) -> Vec<Kick> {
    let tasks = roster.num_tasks();
    let slots: Vec<Slot> = std::iter::once(Slot::Out)
        .chain((0..tasks).map(|m| Slot::Task(m as u16)))
        .collect();
    let species = roster.num_species;
    // Robots per (slot, species): empty groups make no kick.
    let mut count = vec![0usize; slots.len() * species as usize];
    let at = |slot: Slot, s: u16| slot.task().map_or(0, |m| m + 1) * species as usize + s as usize;
    for (i, &slot) in best.slots.iter().enumerate() {
        if slot != Slot::Gone {
            count[at(slot, roster.species(i))] += 1;
        }
    }
    let mut out = Vec::new();
    for (x, &a) in slots.iter().enumerate() {
        for &b in &slots[x + 1..] {
            out.push(Kick::SwapCoalitions(a, b));
        }
    }
    for s in 0..species {
        for &from in &slots {
            let c = count[at(from, s)];
            for &to in slots.iter().filter(|&&to| to != from) {
                // All of them, then 2, half and all but one (a single robot's move is
                // the local search's own).
                let mut sizes = vec![c];
                let mut part = vec![2, c / 2, c.div_ceil(2), c.saturating_sub(1)];
                part.retain(|&q| (2..c).contains(&q));
                part.sort_unstable();
                part.dedup();
                sizes.extend(part);
                sizes.retain(|&q| q >= 1);
                for count in sizes {
                    out.push(Kick::MoveGroup {
                        species: s,
                        from,
                        to,
                        count,
                    });
                }
            }
        }
    }
    for p in 0..species {
        for q in 0..species {
            for (x, &a) in slots.iter().enumerate() {
                for &b in &slots[x + 1..] {
                    if count[at(a, p)] > 0 && count[at(b, q)] > 0 {
                        out.push(Kick::SwapGroups { p, a, q, b });
                    }
                }
            }
        }
    }
    let worst = (0..tasks)
        .min_by(|&a, &b| best.task_log_success[a].total_cmp(&best.task_log_success[b]))
        .map(|m| Slot::Task(m as u16));
    // Stable: the bottleneck's kicks first, each group in the order above.
    out.sort_by_key(|k| worst.is_none_or(|w| !k.touches(w)));
    out
}

/// The board of an allocation given as robots of each species at each task: each species'
/// robots still taking part, in id order, fill the tasks in order, the rest stay out;
/// robots gone from `slots` stay gone and take no seat (a mission's certificate counts
/// only the robots left; at the start, a robot lost leaves the last seat empty).
fn board_of(roster: &Roster, counts: &[Vec<u32>], slots: &[Slot]) -> Vec<Slot> {
    let mut left: Vec<Vec<u32>> = counts.to_vec();
    (0..slots.len())
        .map(|i| {
            if slots[i] == Slot::Gone {
                return Slot::Gone;
            }
            let s = roster.species(i) as usize;
            let task = (0..left.len()).find(|&m| left[m].get(s).is_some_and(|&k| k > 0));
            match task {
                Some(m) => {
                    left[m][s] -= 1;
                    Slot::Task(m as u16)
                }
                None => Slot::Out,
            }
        })
        .collect()
}

/// Species-to-task maps to start from: every robot of species s at task (s + k) mod M, or
/// (k - s) mod M, for each k (the one-to-one matchings growth misses by committing early);
/// and, when there are at most `MATCHING_STARTS` maps in all, every other map too (several
/// species pooled on one task: when tasks are short in expectation the optimum often pools
/// them). Beyond that only the one-to-one ones: a prefix of the other maps in some order is
/// arbitrary, and at swarm scale it spends the round budget the kicks would use. Robots
/// gone stay gone; distinct boards only, in a fixed order.
fn matching_starts(roster: &Roster, slots: &[Slot]) -> Vec<Vec<Slot>> {
    let tasks = roster.num_tasks();
    let species = roster.num_species as usize;
    let board = |task_of: &dyn Fn(usize) -> usize| -> Vec<Slot> {
        (0..slots.len())
            .map(|i| match slots[i] {
                Slot::Gone => Slot::Gone,
                _ => Slot::Task(task_of(roster.species(i) as usize) as u16),
            })
            .collect()
    };
    let mut out: Vec<Vec<Slot>> = Vec::new();
    let push = |start: Vec<Slot>, out: &mut Vec<Vec<Slot>>| {
        if !out.contains(&start) {
            out.push(start);
        }
    };
    for k in 0..tasks {
        push(board(&|s| (s + k) % tasks), &mut out);
        push(board(&|s| (k + tasks - s % tasks) % tasks), &mut out);
    }
    let maps = u32::try_from(species)
        .ok()
        .and_then(|s| tasks.checked_pow(s))
        .filter(|&n| n <= MATCHING_STARTS);
    for code in 0..maps.unwrap_or(0) {
        // Species s's task is digit s of `code` in base M.
        push(board(&|s| code / tasks.pow(s as u32) % tasks), &mut out);
    }
    out
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Stage {
    Matchings,
    Kicks,
}

/// The restart driver: told where each local search ended, it says where the next starts.
#[derive(Debug, Clone)]
pub struct Restarts {
    stage: Stage,
    best: Option<Board>,
    best_value: Vec<f64>,
    /// The matching starts, made when first asked for (only the robots gone matter).
    starts: Option<VecDeque<Vec<Slot>>>,
    kicks: VecDeque<Kick>,
    failing: u32,
    restarts: u32,
    /// Bid work spent (see `WORK_BUDGET`).
    work: u64,
    /// Rounds run, and how many may be (see `ROUND_BUDGET`).
    rounds: u64,
    round_budget: u64,
    /// Lanes the searches run in (see `lanes`).
    lanes: usize,
    /// A certified upper bound on the optimum's min ln P_m (see `Certificate`).
    ceiling: Option<f64>,
    /// The certificate's allocation, the first start while it is not taken.
    seed: Option<Vec<Vec<u32>>>,
    /// Restarts of a mission repair (`after`): they also stop `REPAIR_PATIENCE` rounds
    /// after the last improvement.
    repair: bool,
    /// Rounds run when the best allocation last improved.
    improved_at: u64,
}

impl Restarts {
    /// Before the first local search, for searches in `lanes` lanes.
    pub fn new(lanes: usize) -> Self {
        Restarts {
            stage: Stage::Matchings,
            best: None,
            best_value: Vec::new(),
            starts: None,
            kicks: VecDeque::new(),
            failing: 0,
            restarts: 0,
            work: 0,
            rounds: 0,
            round_budget: ROUND_BUDGET,
            lanes,
            ceiling: None,
            seed: None,
            repair: false,
            improved_at: 0,
        }
    }

    /// Restarts after a search that has already ended at `board` (a mission repair's warm
    /// search): its allocation is the best so far, and the restarts are kicks of it, never
    /// the matching starts (boards from scratch, each a whole search: what a repair must
    /// not pay for again).
    pub fn after(lanes: usize, roster: &Roster, board: &Board) -> Self {
        let mut r = Restarts::new(lanes);
        r.repair = true;
        r.offer(board);
        r.stage = Stage::Kicks;
        r.reload_kicks(roster);
        r
    }

    /// Starts handed out (local searches after the first, begun or not).
    pub fn restarts(&self) -> u32 {
        self.restarts
    }

    /// Restarts stop once the best allocation is within `CERTIFIED_GAP` of `certificate`'s
    /// ceiling, and start first from its allocation, if it has one.
    pub fn steer(&mut self, certificate: &Certificate) {
        self.ceiling = Some(certificate.ceiling);
        self.seed.clone_from(&certificate.allocation);
    }

    /// The best allocation is certified: nothing left to gain but `CERTIFIED_GAP`.
    pub fn certified(&self) -> bool {
        match (self.ceiling, self.best_min()) {
            (Some(ceiling), Some(best)) => within_gap(best, ceiling),
            _ => false,
        }
    }

    /// The best allocation's min ln P_m, once there is one.
    fn best_min(&self) -> Option<f64> {
        self.best_value.first().copied()
    }

    /// The bid work of a lane's round of `bidders` bidders among `partners` representatives
    /// (`tasks` tasks): each bidder weighs its moves and its swap partners.
    pub fn round_work(bidders: usize, partners: usize, tasks: usize) -> u64 {
        (bidders as u64) * (partners as u64 + tasks as u64 + 1)
    }

    /// Whether a round of `work` may run beside the first search, which is never cut:
    /// only while it leaves the budget unspent (a thousand robots of their own beliefs
    /// spend it in one round, and their auction stays one search).
    pub fn fits_beside_first(&self, work: u64) -> bool {
        self.work.saturating_add(work) < self.work_budget()
    }

    /// `OPEN_WORK_BUDGET` while a certificate is wide open, `WORK_BUDGET` otherwise.
    fn work_budget(&self) -> u64 {
        if self.ceiling.is_some() && !self.near_ceiling() {
            OPEN_WORK_BUDGET
        } else {
            WORK_BUDGET
        }
    }

    /// The best allocation is within `OPEN_GAP` of the certificate's ceiling: what is left
    /// is mostly the bound's slack.
    fn near_ceiling(&self) -> bool {
        match (self.ceiling, self.best_min()) {
            (Some(ceiling), Some(best)) => best >= ceiling - OPEN_GAP,
            _ => false,
        }
    }

    /// Charges a round of `work` (`robots` taking part).
    pub fn charge(&mut self, work: u64, robots: usize) {
        self.work = self.work.saturating_add(work);
        self.rounds += 1;
        self.round_budget = ROUND_BUDGET.max(ROBOT_ROUNDS / robots.max(1) as u64);
    }

    /// The budget is spent, or the best allocation certified: searches other than the
    /// first end, and none start.
    pub fn spent(&self) -> bool {
        let patience =
            self.repair && self.near_ceiling() && self.rounds >= self.improved_at + REPAIR_PATIENCE;
        self.work >= self.work_budget()
            || self.rounds >= self.round_budget
            || self.certified()
            || patience
    }

    /// The best allocation found so far.
    pub fn best(&self) -> Option<&[Slot]> {
        self.best.as_ref().map(|b| b.slots.as_slice())
    }

    /// Keeps `board` as the best allocation if it is better; whether it was.
    fn offer(&mut self, board: &Board) -> bool {
        let value = Leximin::new(&board.task_log_success).0;
        let improved = self.best.is_none() || cmp_sorted(&value, &self.best_value).is_gt();
        if improved {
            self.best = Some(board.clone());
            self.best_value = value;
            self.improved_at = self.rounds;
        }
        improved
    }

    /// A last search (a repair) has ended at `board`: the best allocation, it included.
    pub fn keep_best(&mut self, board: &Board) -> &[Slot] {
        self.offer(board);
        self.best().expect("offered one")
    }

    /// A local search has ended at `board` (`first`: the auction's first): the slots its
    /// lane starts from next, or None (once every lane has none, the search is over and
    /// `best` is the allocation). An improvement found while kicking restarts the kicks
    /// from it; every other kick's search that ends counts towards `FAILING_LIMIT`.
    pub fn next(&mut self, roster: &Roster, board: &Board, first: bool) -> Option<Vec<Slot>> {
        let improved = self.offer(board);
        if self.stage == Stage::Kicks && improved {
            self.failing = 0;
            self.reload_kicks(roster);
        } else if self.stage == Stage::Kicks && !first {
            self.failing += 1;
        }
        self.spare(roster, &board.slots)
    }

    /// The next start for a lane with no search (robots gone from `slots` stay gone), or
    /// None: kicks wait for a best allocation, and none come once the search is over.
    pub fn spare(&mut self, roster: &Roster, slots: &[Slot]) -> Option<Vec<Slot>> {
        let per_lane = if self.repair {
            REPAIR_FAILING_LIMIT
        } else {
            FAILING_LIMIT
        };
        let failing_limit = per_lane * self.lanes as u32;
        if self.restarts >= MAX_RESTARTS || self.failing >= failing_limit || self.spent() {
            return None;
        }
        let next = self.next_start(roster, slots);
        self.restarts += u32::from(next.is_some());
        next
    }

    fn next_start(&mut self, roster: &Roster, slots: &[Slot]) -> Option<Vec<Slot>> {
        if let Some(counts) = self.seed.take() {
            return Some(board_of(roster, &counts, slots));
        }
        if self.stage == Stage::Matchings {
            let starts = self
                .starts
                .get_or_insert_with(|| matching_starts(roster, slots).into());
            if let Some(start) = starts.pop_front() {
                return Some(start);
            }
            // Kicks are of the best allocation: none before a search has ended.
            self.best.as_ref()?;
            self.stage = Stage::Kicks;
            self.reload_kicks(roster);
        }
        let best = self.best.as_ref()?.slots.clone();
        while let Some(kick) = self.kicks.pop_front() {
            let start = kick.apply(roster, &best);
            if start != best {
                return Some(start);
            }
        }
        None
    }

    fn reload_kicks(&mut self, roster: &Roster) {
        let best = self.best.as_ref().expect("set before any kick");
        self.kicks = kicks(roster, best).into();
    }

    /// Robot `robot` has left the auction: it is gone from the best allocation and from
    /// every start still to come.
    pub fn robot_gone(&mut self, roster: &Roster, robot: usize) {
        if let Some(best) = &mut self.best {
            best.move_robot(roster, robot, Slot::Gone);
            self.best_value = Leximin::new(&best.task_log_success).0;
        }
        for start in self.starts.iter_mut().flatten() {
            start[robot] = Slot::Gone;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::emergency_response;

    #[test]
    fn no_start_moves_a_robot_that_is_gone_and_the_search_ends() {
        let roster = Roster::prior(&emergency_response());
        let n = roster.num_robots();
        let mut slots: Vec<Slot> = (0..n).map(|i| Slot::Task((i % 2) as u16)).collect();
        slots[3] = Slot::Gone;
        let mut board = Board::compute(&roster, slots);
        let mut restarts = Restarts::new(1);
        let mut starts = 0;
        let mut first = true;
        while let Some(start) = restarts.next(&roster, &board, std::mem::take(&mut first)) {
            assert_eq!(start[3], Slot::Gone);
            assert_eq!(start.iter().filter(|s| **s == Slot::Gone).count(), 1);
            board = Board::compute(&roster, start);
            starts += 1;
            assert!(starts <= MAX_RESTARTS);
        }
        // Every start ended where it began (no search in between), so nothing improved:
        // the 4 species-to-task maps (2 species, 2 tasks), then every kick of the one
        // best board (fewer than FAILING_LIMIT), each once.
        assert_eq!(starts, 41);
        assert_eq!(restarts.restarts(), starts);
    }

    #[test]
    fn a_certificate_starts_the_restarts_from_its_allocation_and_ends_them_once_certified() {
        let sc = emergency_response();
        let roster = Roster::prior(&sc);
        let n = roster.num_robots();
        let mut slots = vec![Slot::Out; n];
        slots[0] = Slot::Gone;
        let optimum = Board::compute(
            &roster,
            board_of(&roster, &[vec![6, 1], vec![0, 8]], &slots),
        );
        let ceiling = *Leximin::new(&optimum.task_log_success).0.first().unwrap();
        let certificate = Certificate {
            ceiling,
            first_search: f64::NEG_INFINITY,
            allocation: Some(vec![vec![6, 1], vec![0, 8]]),
        };
        let mut restarts = Restarts::new(1);
        restarts.steer(&certificate);
        // Its first start is the allocation, robot 0 (of species 0) still gone and taking
        // no seat: its species' other 5 robots fill task 0's 6 seats as far as they go.
        let start = restarts
            .spare(&roster, &slots)
            .expect("the certificate's start");
        let count = |m: u16, s: u16| {
            let at = |i: &usize| start[*i] == Slot::Task(m) && roster.species(*i) == s;
            (0..n).filter(at).count()
        };
        assert_eq!(start[0], Slot::Gone);
        assert_eq!(
            [count(0, 0), count(0, 1), count(1, 0), count(1, 1)],
            [5, 1, 0, 8]
        );
        assert!(!restarts.spent());
        // A search ends at a board within the gap of the ceiling: nothing more starts.
        assert_eq!(restarts.next(&roster, &optimum, true), None);
        assert!(restarts.certified() && restarts.spent());
    }

    #[test]
    fn a_robot_gone_takes_no_seat_in_the_certificates_start() {
        let roster = Roster::prior(&emergency_response());
        let mut slots = vec![Slot::Out; roster.num_robots()];
        // Robot 6 is species 1's first: the counts (a mission's, of the 14 robots left)
        // seat the next one at task 0, and every other robot somewhere.
        slots[6] = Slot::Gone;
        let start = board_of(&roster, &[vec![6, 1], vec![0, 7]], &slots);
        assert_eq!(start[6], Slot::Gone);
        assert_eq!(start[7], Slot::Task(0));
        assert!(start.iter().all(|s| *s != Slot::Out));
    }

    #[test]
    fn a_repairs_restarts_kick_the_warm_allocation_and_stop_once_they_stop_gaining() {
        let roster = Roster::prior(&emergency_response());
        let n = roster.num_robots();
        let warm: Vec<Slot> = (0..n).map(|i| Slot::Task((i % 2) as u16)).collect();
        let board = Board::compute(&roster, warm.clone());
        let better = Board::compute(&roster, board_of(&roster, &[vec![6, 1], vec![0, 8]], &warm));
        let charge = |restarts: &mut Restarts, rounds| {
            (0..rounds).for_each(|_| restarts.charge(1, n));
        };
        // No certificate: kicks, no matching start, until REPAIR_FAILING_LIMIT of them end
        // in a row without improving, however many rounds that takes.
        let mut open = Restarts::after(1, &roster, &board);
        assert_eq!(open.best(), Some(warm.as_slice()));
        let first_kick = kicks(&roster, &board)[0].apply(&roster, &warm);
        assert_eq!(open.spare(&roster, &warm), Some(first_kick));
        charge(&mut open, 10 * REPAIR_PATIENCE);
        for _ in 1..REPAIR_FAILING_LIMIT {
            assert!(open.next(&roster, &board, false).is_some());
        }
        assert_eq!(open.next(&roster, &board, false), None);
        // Within OPEN_GAP of a ceiling: REPAIR_PATIENCE rounds after the last improvement.
        let value = *Leximin::new(&better.task_log_success).0.first().unwrap();
        let mut tight = Restarts::after(1, &roster, &board);
        tight.steer(&Certificate {
            ceiling: value + OPEN_GAP / 2.0,
            first_search: f64::NEG_INFINITY,
            allocation: None,
        });
        charge(&mut tight, REPAIR_PATIENCE);
        assert!(
            !tight.spent(),
            "the warm allocation is far below the ceiling"
        );
        assert!(tight.offer(&better));
        charge(&mut tight, REPAIR_PATIENCE - 1);
        assert!(!tight.spent());
        charge(&mut tight, 1);
        assert!(tight.spent());
        assert_eq!(tight.spare(&roster, &warm), None);
    }
}
