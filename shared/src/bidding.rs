//! Bids and awards: what a robot offers in a round, and which offers the auctioneer accepts.
//! Shared by the robots (each computes its own bid) and the centralized `greedy` solver, so
//! that both follow one rule.
//!
//! Leximin compares two allocations by the tasks where they differ only, so whether an
//! action improves the allocation, and by how much against another action, is decided by
//! the one or two tasks it touches: that is what keeps every step here cheap.

use crate::coalition::{Board, Roster, Slot, SwapBounds, representatives};
use crate::objective::{cmp_sorted, rank};
use serde::{Deserialize, Serialize};
use std::cmp::Ordering;

/// The auction's phases.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Phase {
    /// Unassigned robots join their best task.
    Growth,
    /// Any robot moves (to another task or out) or swaps with another.
    Exchange { swaps: bool },
}

/// Which stages an auction runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Stages {
    pub moves: bool,
    pub swaps: bool,
    /// Once a local search has converged, start others from new boards (`restarts`).
    pub restarts: bool,
}

impl Stages {
    pub const GROWTH: Stages = Stages {
        moves: false,
        swaps: false,
        restarts: false,
    };
    pub const MOVES: Stages = Stages {
        moves: true,
        swaps: false,
        restarts: false,
    };
    /// One local search: growth, then moves and swaps.
    pub const ALL: Stages = Stages {
        moves: true,
        swaps: true,
        restarts: false,
    };
    /// Local searches from restarts until they stop improving: the default.
    pub const RESTARTS: Stages = Stages {
        moves: true,
        swaps: true,
        restarts: true,
    };

    /// The names `--stages` takes, fastest first.
    pub const NAMES: [&'static str; 4] = ["growth", "moves", "all", "restarts"];

    pub fn name(self) -> &'static str {
        match (self.moves, self.swaps, self.restarts) {
            (_, _, true) => "restarts",
            (_, true, _) => "all",
            (true, _, _) => "moves",
            _ => "growth",
        }
    }

    pub fn by_name(name: &str) -> Option<Stages> {
        [Stages::GROWTH, Stages::MOVES, Stages::ALL, Stages::RESTARTS]
            .into_iter()
            .find(|s| s.name() == name)
    }

    /// The phase after `phase` has stopped improving, if any.
    pub fn next(self, phase: Phase) -> Option<Phase> {
        match phase {
            Phase::Growth if self.moves || self.swaps => {
                Some(Phase::Exchange { swaps: self.swaps })
            }
            _ => None,
        }
    }

    /// Whether an auction of these stages ever runs `phase`.
    /// (A restart begins a new growth: `next` is per local search.)
    pub fn runs(self, phase: Phase) -> bool {
        match phase {
            Phase::Growth => true,
            Phase::Exchange { swaps } => (self.moves || self.swaps) && swaps == self.swaps,
        }
    }
}

impl std::fmt::Display for Stages {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Stages {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Stages::by_name(s)
            .ok_or_else(|| format!("expected {}, got {s:?}", Stages::NAMES.join(", ")))
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Action {
    /// Go to a slot (a task, or out).
    MoveTo(Slot),
    /// Trade slots with another robot.
    SwapWith(u32),
}

/// A robot's offer: an action and the allocation's sorted task log-successes after it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Bid {
    pub robot: u32,
    pub action: Action,
    pub value: Vec<f64>,
}

impl Bid {
    /// Robots a bid involves.
    pub fn robots(&self) -> impl Iterator<Item = u32> {
        let other = match self.action {
            Action::SwapWith(j) => Some(j),
            Action::MoveTo(_) => None,
        };
        std::iter::once(self.robot).chain(other)
    }
}

/// The one or two tasks an action changes and their log-successes after it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Change {
    pub tasks: [Option<(usize, f64)>; 2],
}

impl Change {
    fn entries(&self) -> impl Iterator<Item = (usize, f64)> + '_ {
        self.tasks.iter().flatten().copied()
    }

    /// Whether the allocation after this change beats the one before it (leximin over the
    /// touched tasks only: the others are shared).
    pub fn improves(&self, board: &Board) -> bool {
        let pair = |f: &dyn Fn((usize, f64)) -> f64| {
            let mut v = [f64::INFINITY; 2];
            for (k, e) in self.entries().enumerate() {
                v[k] = rank(f(e));
            }
            if v[1] < v[0] {
                v.swap(0, 1);
            }
            v
        };
        let before = pair(&|(m, _)| board.task_log_success[m]);
        let after = pair(&|(_, v)| v);
        cmp_sorted(&after, &before) == Ordering::Greater
    }

    /// The allocation's sorted task log-successes after this change.
    pub fn leximin(&self, board: &Board) -> Vec<f64> {
        let mut values = Vec::new();
        self.leximin_into(board, &mut values);
        values
    }

    /// Same, into `values` (a search reuses one buffer for thousands of candidates).
    pub fn leximin_into(&self, board: &Board, values: &mut Vec<f64>) {
        values.clear();
        values.extend(board.task_log_success.iter().map(|&x| rank(x)));
        for (m, v) in self.entries() {
            values[m] = rank(v);
        }
        values.sort_unstable_by(f64::total_cmp);
    }
}

/// Whether `action` by `robot` can be taken on `board` at all.
pub fn possible(board: &Board, robot: usize, action: Action) -> bool {
    let here = board.slots[robot];
    if here == Slot::Gone {
        return false;
    }
    match action {
        Action::MoveTo(Slot::Gone) => false,
        Action::MoveTo(to) => {
            to != here && to.task().is_none_or(|t| t < board.task_log_success.len())
        }
        Action::SwapWith(j) => {
            let j = j as usize;
            j < board.slots.len()
                && j != robot
                && board.slots[j] != Slot::Gone
                && board.slots[j] != here
        }
    }
}

/// Whether `phase` allows `action` from a robot in `here`.
pub fn allowed(phase: Phase, here: Slot, action: Action) -> bool {
    match (phase, action) {
        (Phase::Growth, Action::MoveTo(Slot::Task(_))) => here == Slot::Out,
        (Phase::Growth, _) => false,
        (Phase::Exchange { .. }, Action::MoveTo(_)) => true,
        (Phase::Exchange { swaps }, Action::SwapWith(_)) => swaps,
    }
}

/// What `action` by `robot` does to the tasks it touches (it must be `possible`). The
/// robots' bids and the auctioneer's checks of them both come from here, so a claimed value
/// and its check are bit-identical.
pub fn change_of(roster: &Roster, board: &Board, robot: usize, action: Action) -> Change {
    let here = board.slots[robot];
    let (partner, there) = match action {
        Action::MoveTo(to) => (None, to),
        Action::SwapWith(j) => (Some(j as usize), board.slots[j as usize]),
    };
    let eval = |slot: Slot, out: usize, into: Option<usize>| {
        slot.task().map(|m| {
            (
                m,
                roster.value_with(m, &board.coalitions[m], Some(out), into),
            )
        })
    };
    // Leaving `here` (a partner coming in), and arriving `there` (the partner leaving it).
    let at_here = here.task().map(|m| {
        (
            m,
            roster.value_with(m, &board.coalitions[m], Some(robot), partner),
        )
    });
    let at_there = match partner {
        Some(j) => eval(there, j, Some(robot)),
        None => there.task().map(|m| {
            (
                m,
                roster.value_with(m, &board.coalitions[m], None, Some(robot)),
            )
        }),
    };
    Change {
        tasks: [at_here, at_there],
    }
}

/// Bids a robot offers in an exchange round: its best and its second best. When the best
/// is taken (the awards before it touched its tasks), the second may still improve: a
/// round then awards more (a quarter fewer rounds at 1000 robots with their own beliefs).
/// In growth a robot offers its best task alone.
pub const EXCHANGE_BIDS: usize = 2;

/// How many bids a robot offers in `phase`.
pub fn bids_per_robot(phase: Phase) -> usize {
    match phase {
        Phase::Growth => 1,
        Phase::Exchange { .. } => EXCHANGE_BIDS,
    }
}

/// Robot `me`'s best improving bid on `board` in `phase`, or None.
/// Candidates in a fixed order (moves by slot, then swaps by partner id); a later candidate
/// replaces an earlier only if strictly better, so the bid is deterministic. Swaps are tried
/// with `partners` (ascending): one per (slot, belief), the lowest id, as `representatives`
/// gives them and as an exchange round's bidders are (interchangeable partners give equal
/// values), and only those above `me` (each pair once, searched by its lower id). The
/// search is linear in the partners (each costs its two tasks' traits).
pub fn best_bid(
    roster: &Roster,
    board: &Board,
    me: usize,
    phase: Phase,
    partners: &[u32],
) -> Option<Bid> {
    best_bids(roster, board, me, phase, partners, 1).pop()
}

/// Robot `me`'s `k` best improving bids, best first (see `best_bid`).
pub fn best_bids(
    roster: &Roster,
    board: &Board,
    me: usize,
    phase: Phase,
    partners: &[u32],
    k: usize,
) -> Vec<Bid> {
    let here = board.slots[me];
    if here == Slot::Gone || k == 0 {
        return Vec::new();
    }
    // The k best so far, best first; a candidate enters only if strictly better than the
    // last of them (or while fewer than k), so ties keep the earlier candidate.
    let mut best: Vec<(Action, Vec<f64>)> = Vec::with_capacity(k + 1);
    let consider = |best: &mut Vec<(Action, Vec<f64>)>, action: Action, change: Change| {
        if !change.improves(board) {
            return;
        }
        let value = change.leximin(board);
        if best.len() == k && cmp_sorted(&value, &best[k - 1].1) != Ordering::Greater {
            return;
        }
        let at = best.partition_point(|(_, b)| cmp_sorted(b, &value) != Ordering::Less);
        best.insert(at, (action, value));
        best.truncate(k);
    };

    let (moves, swaps) = match phase {
        Phase::Growth => (here == Slot::Out, false),
        Phase::Exchange { swaps } => (true, swaps),
    };
    if moves {
        let tasks = (0..roster.num_tasks()).map(|m| Slot::Task(m as u16));
        let out = (phase != Phase::Growth).then_some(Slot::Out);
        for to in tasks.chain(out) {
            if to != here {
                let action = Action::MoveTo(to);
                consider(&mut best, action, change_of(roster, board, me, action));
            }
        }
    }
    if swaps {
        // Every partner is first bounded (tangents: a square root per trait), the worse of
        // the two tasks first (if even its bound gets worse, the swap cannot improve the
        // allocation); only a partner whose bounds can improve it and beat the k-th best so
        // far is evaluated exactly.
        let bounds = SwapBounds::new(roster, board, me);
        let values = &board.task_log_success;
        let mut scratch = Vec::with_capacity(values.len());
        // Each pair once: the lower id of the two bids for it (the pair's value is the
        // same from either side), halving the search of a round.
        let start = partners.partition_point(|&j| j as usize <= me);
        for &j in &partners[start..] {
            let (j, there) = (j as usize, board.slots[j as usize]);
            if there == here || roster.interchangeable(me, j) {
                continue;
            }
            let here_first = match (here.task(), there.task()) {
                (Some(a), Some(b)) => rank(values[a]) <= rank(values[b]),
                (a, _) => a.is_some(),
            };
            let bound_of = |first: bool| {
                let (slot, mine) = if first == here_first {
                    (here, true)
                } else {
                    (there, false)
                };
                slot.task().map(|m| {
                    (
                        m,
                        if mine {
                            bounds.here(m, j)
                        } else {
                            bounds.there(m, j)
                        },
                    )
                })
            };
            let first = bound_of(true);
            if let Some((m, v)) = first
                && rank(v) < rank(values[m])
            {
                continue;
            }
            let bound = Change {
                tasks: [first, bound_of(false)],
            };
            if !bound.improves(board) {
                continue;
            }
            if best.len() == k {
                bound.leximin_into(board, &mut scratch);
                if cmp_sorted(&scratch, &best[k - 1].1) != Ordering::Greater {
                    continue;
                }
            }
            let exact = |slot: Slot, out: usize, into: usize| {
                slot.task().map(|m| {
                    (
                        m,
                        roster.value_with(m, &board.coalitions[m], Some(out), Some(into)),
                    )
                })
            };
            let change = Change {
                tasks: [exact(here, me, j), exact(there, j, me)],
            };
            consider(&mut best, Action::SwapWith(j as u32), change);
        }
    }
    best.into_iter()
        .map(|(action, value)| Bid {
            robot: me as u32,
            action,
            value,
        })
        .collect()
}

/// Who bids in a round, in id order (in an exchange round, also the swap partners). Growth: the lowest unassigned id of each species (it
/// picks its own best task; the next of its species bids once it is placed). Exchange: the
/// lowest id of every class of interchangeable robots (same belief, same slot). With prior
/// beliefs both are the lowest of each class: the others would offer the very same bid and
/// lose the tie to the lower id, so they are not asked (nor woken), and a round costs what
/// the distinct robots cost.
pub fn bidders(roster: &Roster, board: &Board, phase: Phase) -> Vec<u32> {
    match phase {
        Phase::Growth => {
            let mut seen = vec![false; roster.num_species as usize];
            let mut out = Vec::new();
            for (i, slot) in board.slots.iter().enumerate() {
                let s = roster.species(i) as usize;
                if *slot == Slot::Out && !seen[s] {
                    seen[s] = true;
                    out.push(i as u32);
                }
            }
            out
        }
        Phase::Exchange { .. } => representatives(roster, &board.slots),
    }
}

/// The awards of a round. Bids best first (ties to the lower robot id); each is taken again
/// on the board as the awards before it left it, and accepted if its robots have not moved
/// this round and it still improves the allocation there. Every award is a strict
/// improvement, so the auction ends; several per round keep the rounds few. In growth, a
/// round awards each task at most once: a second join to a task already grown this round
/// would be ranked by a value computed before the first, and would pile robots onto one
/// task while the bids for others wait.
pub fn select_awards(roster: &Roster, board: &Board, phase: Phase, bids: &[Bid]) -> Vec<Bid> {
    let mut order: Vec<&Bid> = bids.iter().collect();
    order.sort_by(|a, b| cmp_sorted(&b.value, &a.value).then(a.robot.cmp(&b.robot)));
    let mut working = board.clone();
    let mut moved = vec![false; board.slots.len()];
    let mut touched = vec![false; board.coalitions.len()];
    let disjoint = phase == Phase::Growth;
    let mut awards = Vec::new();
    for bid in order {
        if bid.robots().any(|r| moved[r as usize]) {
            continue;
        }
        let robot = bid.robot as usize;
        if !possible(&working, robot, bid.action) {
            continue;
        }
        let change = change_of(roster, &working, robot, bid.action);
        if disjoint && change.entries().any(|(m, _)| touched[m]) {
            continue;
        }
        if change.improves(&working) {
            change.entries().for_each(|(m, _)| touched[m] = true);
            apply(roster, &mut working, robot, bid.action);
            bid.robots().for_each(|r| moved[r as usize] = true);
            awards.push(bid.clone());
        }
    }
    awards
}

/// Carries out `action` of `robot` on `board`.
pub fn apply(roster: &Roster, board: &mut Board, robot: usize, action: Action) {
    match action {
        Action::MoveTo(to) => board.move_robot(roster, robot, to),
        Action::SwapWith(j) => {
            let (a, b) = (board.slots[robot], board.slots[j as usize]);
            // Through Out, so each task sees one leave and one join.
            board.move_robot(roster, robot, Slot::Out);
            board.move_robot(roster, j as usize, a);
            board.move_robot(roster, robot, b);
        }
    }
}

/// Applies a round's awards (in the order they were accepted).
pub fn apply_awards(roster: &Roster, board: &mut Board, awards: &[Bid]) {
    for bid in awards {
        apply(roster, board, bid.robot as usize, bid.action);
    }
}
