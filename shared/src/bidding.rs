//! Bids and awards: what a robot offers in a round, and which offers the auctioneer accepts.
//! Shared by the robots (each computes its own bid) and the centralized `greedy` solver, so
//! that both follow one rule.

use crate::coalition::{Belief, Board, Roster, Slot, members_with};
use crate::objective::{Leximin, cmp_sorted};
use serde::{Deserialize, Serialize};
use std::cmp::Ordering;
use std::collections::HashMap;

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
}

impl Stages {
    pub const GROWTH: Stages = Stages {
        moves: false,
        swaps: false,
    };
    pub const MOVES: Stages = Stages {
        moves: true,
        swaps: false,
    };
    pub const ALL: Stages = Stages {
        moves: true,
        swaps: true,
    };

    /// The phase after `phase` has stopped improving, if any.
    pub fn next(self, phase: Phase) -> Option<Phase> {
        match phase {
            Phase::Growth if self.moves || self.swaps => {
                Some(Phase::Exchange { swaps: self.swaps })
            }
            _ => None,
        }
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

    /// Tasks a bid changes, given the board it was made on.
    pub fn tasks(&self, board: &Board) -> Vec<usize> {
        let mut t: Vec<usize> = self
            .slots_touched(board)
            .into_iter()
            .filter_map(Slot::task)
            .collect();
        t.dedup();
        t
    }

    fn slots_touched(&self, board: &Board) -> [Slot; 2] {
        let from = board.slots[self.robot as usize];
        match self.action {
            Action::MoveTo(to) => [from, to],
            Action::SwapWith(j) => [from, board.slots[j as usize]],
        }
    }
}

/// Into `values`: the task log-successes once `robot` takes `action` on `board` (only the
/// one or two tasks it touches change). The robots' bids and the auctioneer's check of them
/// both come from here, so a claimed value and its check are bit-identical.
pub fn values_after(
    roster: &Roster,
    board: &Board,
    members: &[Vec<usize>],
    robot: usize,
    action: Action,
    values: &mut [f64],
) {
    let here = board.slots[robot];
    let (partner, there) = match action {
        Action::MoveTo(to) => (None, to),
        Action::SwapWith(j) => (Some(j as usize), board.slots[j as usize]),
    };
    values.copy_from_slice(&board.task_log_success);
    if let Some(m) = here.task() {
        values[m] = roster.coalition_value(m, members_with(&members[m], Some(robot), partner));
    }
    if let Some(m) = there.task() {
        values[m] = roster.coalition_value(m, members_with(&members[m], partner, Some(robot)));
    }
}

/// Robot `me`'s best improving bid on `board` in `phase`, or None.
/// Candidates in a fixed order (moves by slot, then swaps by partner id); a later candidate
/// replaces an earlier only if strictly better, so the bid is deterministic.
pub fn best_bid(
    roster: &Roster,
    board: &Board,
    members: &[Vec<usize>],
    me: usize,
    phase: Phase,
) -> Option<Bid> {
    let here = board.slots[me];
    if here == Slot::Gone {
        return None;
    }
    let current = Leximin::new(&board.task_log_success);
    let mut best: Option<Bid> = None;
    let mut values = board.task_log_success.clone();
    let mut consider = |action: Action, values: &[f64]| {
        let value = Leximin::new(values).0;
        if cmp_sorted(&value, &current.0) != Ordering::Greater {
            return;
        }
        if best
            .as_ref()
            .is_none_or(|b| cmp_sorted(&value, &b.value) == Ordering::Greater)
        {
            best = Some(Bid {
                robot: me as u32,
                action,
                value,
            });
        }
    };

    let (moves, swaps) = match phase {
        Phase::Growth => (here == Slot::Out, false),
        Phase::Exchange { swaps } => (true, swaps),
    };
    if moves {
        let targets = (0..roster.num_tasks()).map(|m| Slot::Task(m as u16));
        let targets: Vec<Slot> = if phase == Phase::Growth {
            targets.collect()
        } else {
            targets.chain([Slot::Out]).collect()
        };
        for to in targets {
            if to == here {
                continue;
            }
            values_after(roster, board, members, me, Action::MoveTo(to), &mut values);
            consider(Action::MoveTo(to), &values);
        }
    }
    if swaps {
        // One partner per (slot, belief) is enough: interchangeable partners give equal
        // values, and the lowest id among them is met first.
        let mut seen: Vec<(Slot, usize)> = Vec::new();
        for (j, &there) in board.slots.iter().enumerate() {
            if j == me || there == here || there == Slot::Gone || roster.interchangeable(me, j) {
                continue;
            }
            if seen
                .iter()
                .any(|&(s, k)| s == there && roster.interchangeable(k, j))
            {
                continue;
            }
            seen.push((there, j));
            values_after(
                roster,
                board,
                members,
                me,
                Action::SwapWith(j as u32),
                &mut values,
            );
            consider(Action::SwapWith(j as u32), &values);
        }
    }
    best
}

/// Who bids in a round: among the robots the phase asks (unassigned ones in growth, all in
/// exchange), the lowest id of every class of interchangeable robots (same belief, same
/// slot). The others would offer the very same bid and lose the tie to the lower id, so
/// they are not asked (nor woken): rounds cost what the distinct robots cost.
pub fn bidders(roster: &Roster, board: &Board, phase: Phase) -> Vec<u32> {
    let key = |b: &Belief| {
        (
            b.species,
            b.mean
                .iter()
                .chain(&b.variance)
                .map(|v| v.to_bits())
                .collect::<Vec<u64>>(),
        )
    };
    let mut seen: HashMap<(Slot, (u16, Vec<u64>)), ()> = HashMap::new();
    let mut out = Vec::new();
    for (i, &slot) in board.slots.iter().enumerate() {
        let asked = match phase {
            Phase::Growth => slot == Slot::Out,
            Phase::Exchange { .. } => slot != Slot::Gone,
        };
        if asked && seen.insert((slot, key(&roster.beliefs[i])), ()).is_none() {
            out.push(i as u32);
        }
    }
    out
}

/// The awards of a round: bids best first (ties to the lower robot id), each accepted if it
/// touches no task and no robot an accepted one did. Leximin ignores tasks two allocations
/// share, so every accepted bid still improves the allocation after the others are applied.
pub fn select_awards(board: &Board, bids: &[Bid]) -> Vec<Bid> {
    let current = Leximin::new(&board.task_log_success);
    let mut order: Vec<&Bid> = bids
        .iter()
        .filter(|b| cmp_sorted(&b.value, &current.0) == Ordering::Greater)
        .collect();
    order.sort_by(|a, b| cmp_sorted(&b.value, &a.value).then(a.robot.cmp(&b.robot)));
    let mut tasks_taken: Vec<usize> = Vec::new();
    let mut robots_taken: Vec<u32> = Vec::new();
    let mut awards = Vec::new();
    for bid in order {
        let tasks = bid.tasks(board);
        if tasks.iter().any(|t| tasks_taken.contains(t))
            || bid.robots().any(|r| robots_taken.contains(&r))
        {
            continue;
        }
        tasks_taken.extend(tasks);
        robots_taken.extend(bid.robots());
        awards.push(bid.clone());
    }
    awards
}

/// The slots after applying accepted awards.
pub fn apply_awards(slots: &mut [Slot], awards: &[Bid]) {
    for bid in awards {
        let i = bid.robot as usize;
        match bid.action {
            Action::MoveTo(to) => slots[i] = to,
            Action::SwapWith(j) => slots.swap(i, j as usize),
        }
    }
}
