//! Bids and awards: what a robot offers in a round, and which offers the auctioneer accepts.
//! Shared by the robots (each computes its own bid) and the centralized `greedy` solver, so
//! that both follow one rule.
//!
//! Leximin compares two allocations by the tasks where they differ only, so whether an
//! action improves the allocation, and by how much against another action, is decided by
//! the one or two tasks it touches: that is what keeps every step here cheap.

use crate::coalition::{Board, Roster, Slot, SwapBounds, Tangents, group_members, representatives};
use crate::objective::{cmp_sorted, rank};
use serde::{Deserialize, Serialize};
use std::cell::OnceCell;
use std::cmp::Ordering;

/// The auction's phases.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Phase {
    /// Unassigned robots join their best task.
    Growth,
    /// Any robot moves (to another task or out) or swaps with another.
    Exchange {
        /// Swaps are allowed (a stage of their own: see `Stages`).
        swaps: bool,
    },
}

/// Which stages an auction runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Stages {
    /// Exchange may move a robot to another task or out.
    pub moves: bool,
    /// Exchange may swap two robots' slots.
    pub swaps: bool,
    /// Once a local search has converged, start others from new boards (`restarts`).
    pub restarts: bool,
}

impl Stages {
    /// Growth alone: unassigned robots join tasks, nothing moves after.
    pub const GROWTH: Stages = Stages {
        moves: false,
        swaps: false,
        restarts: false,
    };
    /// Growth, then moves (no swaps).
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

    /// The stages' name, as `--stages` takes it.
    pub fn name(self) -> &'static str {
        match (self.moves, self.swaps, self.restarts) {
            (_, _, true) => "restarts",
            (_, true, _) => "all",
            (true, _, _) => "moves",
            _ => "growth",
        }
    }

    /// The stages of a `--stages` name, if it is one.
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

/// What a bid offers to do with the bidder's group.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Action {
    /// Go to a slot (a task, or out).
    MoveTo(Slot),
    /// Trade slots with another robot.
    SwapWith(u32),
}

/// A robot's offer: an action for a group of `count` robots of its class in its slot (it
/// and the next `count - 1` by id: `coalition::group_members`; a swap trades them for as
/// many of the partner's), and the allocation's sorted task log-successes after it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Bid {
    /// The bidder: the lowest id of its group.
    pub robot: u32,
    /// What the group does.
    pub action: Action,
    /// Robots in the group (1, 2, 4, ...: `group_counts`).
    pub count: u32,
    /// The allocation's task log-successes after the action, sorted ascending (leximin order).
    pub value: Vec<f64>,
}

/// Robots a group action involves on `slots` (the bidder's group, then the partner's), or
/// None if either group is short of `count`.
pub fn involved(
    roster: &Roster,
    slots: &[Slot],
    robot: usize,
    action: Action,
    count: u32,
) -> Option<Vec<usize>> {
    let mut robots = group_members(roster, slots, robot, count)?;
    if let Action::SwapWith(j) = action {
        robots.extend(group_members(roster, slots, j as usize, count)?);
    }
    Some(robots)
}

/// The group sizes a bid may offer: 1, 2, 4, ... up to `available`. Powers of two reach any
/// count in a logarithmic number of awards, and cost a robot that many candidates per action.
pub fn group_counts(available: u32) -> impl Iterator<Item = u32> {
    std::iter::successors(Some(1u32), |k| k.checked_mul(2)).take_while(move |&k| k <= available)
}

/// The one or two tasks an action changes and their log-successes after it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Change {
    /// Each changed task and its log-success after the action.
    pub tasks: [Option<(usize, f64)>; 2],
}

impl Change {
    fn entries(&self) -> impl Iterator<Item = (usize, f64)> + '_ {
        self.tasks.iter().flatten().copied()
    }

    /// Whether the allocation after this change beats the one before it (leximin over the
    /// touched tasks only: the others are shared).
    pub fn improves(&self, board: &Board) -> bool {
        self.improves_on(&board.task_log_success)
    }

    /// Same, on the task log-successes `values`.
    fn improves_on(&self, values: &[f64]) -> bool {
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
        let before = pair(&|(m, _)| values[m]);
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
        self.leximin_on(&board.task_log_success, values)
    }

    /// Same, from the task log-successes `before`.
    fn leximin_on(&self, before: &[f64], values: &mut Vec<f64>) {
        values.clear();
        values.extend(before.iter().map(|&x| rank(x)));
        for (m, v) in self.entries() {
            values[m] = rank(v);
        }
        values.sort_unstable_by(f64::total_cmp);
    }
}

/// Whether `action` by a group of `count` led by `robot` can be taken on `board` at all.
pub fn possible(roster: &Roster, board: &Board, robot: usize, action: Action, count: u32) -> bool {
    possible_shape(board, robot, action)
        && involved(roster, &board.slots, robot, action, count).is_some()
}

/// `possible` but for the groups' sizes: the slots and robots the action names.
fn possible_shape(board: &Board, robot: usize, action: Action) -> bool {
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

/// What `action` by a group of `count` led by `robot` does to the tasks it touches (it
/// must be `possible`). The robots' bids and the auctioneer's checks of them both come
/// from here, so a claimed value and its check are bit-identical.
pub fn change_of(
    roster: &Roster,
    board: &Board,
    robot: usize,
    action: Action,
    count: u32,
) -> Change {
    change_above(roster, board, (robot, action, count), false)
}

/// `change_of`, exact where the change improves the board; a task's sum is cut short
/// (`Roster::value_with_groups_above`) once below the lower of the touched tasks' values
/// now, since no change that leaves a task below that improves the board. For a search
/// that drops whatever does not improve: it decides as with `change_of`, and what it keeps
/// is bit for bit `change_of`'s.
fn change_if_improving(
    roster: &Roster,
    board: &Board,
    robot: usize,
    action: Action,
    count: u32,
) -> Change {
    change_above(roster, board, (robot, action, count), true)
}

fn change_above(
    roster: &Roster,
    board: &Board,
    (robot, action, count): (usize, Action, u32),
    cut_short: bool,
) -> Change {
    let here = board.slots[robot];
    let (partner, there) = match action {
        Action::MoveTo(to) => (None, to),
        Action::SwapWith(j) => (Some((j as usize, count)), board.slots[j as usize]),
    };
    let now = |slot: Slot| slot.task().map(|m| rank(board.task_log_success[m]));
    let floor = match (cut_short, now(here), now(there)) {
        (false, ..) => f64::NEG_INFINITY,
        (true, Some(a), Some(b)) => a.min(b),
        (true, a, b) => a.or(b).unwrap_or(f64::NEG_INFINITY),
    };
    let me = (robot, count);
    let eval = |slot: Slot, out: Option<(usize, u32)>, into: Option<(usize, u32)>| {
        slot.task().map(|m| {
            let c = &board.coalitions[m];
            (m, roster.value_with_groups_above(m, c, (out, into), floor))
        })
    };
    // Leaving `here` (the partner's group coming in), and arriving `there` (the partner's
    // group leaving it).
    let left = eval(here, Some(me), partner);
    if left.is_some_and(|(_, v)| v < floor) {
        // It cannot improve whatever `there` becomes: not valued, and marked so.
        let unvalued = there.task().map(|m| (m, f64::NEG_INFINITY));
        return Change {
            tasks: [left, unvalued],
        };
    }
    Change {
        tasks: [left, eval(there, partner, Some(me))],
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

/// Robot `me`'s best improving bid on `board` in `phase`, or None (see `best_bids`).
pub fn best_bid(
    roster: &Roster,
    board: &Board,
    me: usize,
    phase: Phase,
    partners: &[u32],
) -> Option<Bid> {
    let tangents = OnceCell::new();
    best_bids(
        roster,
        board,
        me,
        phase,
        Partners::all(partners),
        1,
        &tangents,
    )
    .pop()
}

/// Whom a bidder searches swaps with: the board's representatives (`all`, ascending), and
/// those of them not asked to bid this round (`not_asked`, ascending). A pair of two asked
/// robots is searched by its lower id (the pair's value is the same from either side,
/// which halves a round's search); a pair with a partner not asked, by the asked robot.
#[derive(Debug, Clone, Copy)]
pub struct Partners<'a> {
    /// Every representative of the board.
    pub all: &'a [u32],
    /// Those not asked this round.
    pub not_asked: &'a [u32],
}

impl<'a> Partners<'a> {
    /// A round that asks every representative.
    pub fn all(all: &'a [u32]) -> Self {
        Partners {
            all,
            not_asked: &[],
        }
    }

    /// The partners robot `me` searches, ascending: those below it that are not asked,
    /// then every one above it.
    fn of(self, me: usize) -> impl Iterator<Item = u32> + 'a {
        let below = self.not_asked.partition_point(|&j| (j as usize) < me);
        let above = self.all.partition_point(|&j| j as usize <= me);
        self.not_asked[..below]
            .iter()
            .chain(&self.all[above..])
            .copied()
    }
}

/// Robot `me`'s `k` best improving bids, best first, for distinct actions (each with its
/// best group size). `me` is the lowest robot of its class in its slot, as every bidder
/// is: its group may be as large as its class there (`Board::group_size`).
///
/// Candidates in a fixed order (moves by slot, then swaps by partner id; group sizes
/// ascending within each); a later candidate replaces an earlier only if strictly better,
/// so the bid is deterministic. Swaps are tried with `partners` (ascending): one per (slot,
/// belief), the lowest id, as `representatives` gives them (interchangeable partners give
/// equal values), each pair once (`Partners`). Single swaps are bounded first (tangents: a
/// square root per trait; `tangents` holds the board's, made on first use and shared by
/// the bidders on one board); group swaps, which only classes of several robots have, are
/// evaluated exactly.
pub fn best_bids(
    roster: &Roster,
    board: &Board,
    me: usize,
    phase: Phase,
    partners: Partners,
    k: usize,
    tangents: &OnceCell<Tangents>,
) -> Vec<Bid> {
    let here = board.slots[me];
    if here == Slot::Gone || k == 0 {
        return Vec::new();
    }
    let swaps = match phase {
        Phase::Growth => {
            let available = board.group_size(roster, me);
            return growth_bid(roster, board, available, me)
                .into_iter()
                .collect();
        }
        Phase::Exchange { swaps } => swaps,
    };
    let mut best = Best::new(k);
    let tasks = (0..roster.num_tasks()).map(|m| Slot::Task(m as u16));
    // Leaving `here` is the same move whatever the destination: valued once. Joining a
    // task is valued as growth values it (remembered per coalition). The values are
    // `change_of`'s, bit for bit.
    let leave = here.task().map(|m| {
        let c = &board.coalitions[m];
        (m, roster.value_with_groups(m, c, Some((me, 1)), None))
    });
    for to in tasks.chain(std::iter::once(Slot::Out)) {
        if to != here {
            let action = Action::MoveTo(to);
            let join = to
                .task()
                .map(|t| (t, roster.join_value(t, &board.coalitions[t], me)));
            let change = Change {
                tasks: [leave, join],
            };
            if let Some(single) = best.consider(board, action, 1, change) {
                let most = group_limit(board.group_size(roster, me));
                consider_groups(&mut best, roster, board, me, action, most, Some(single));
            }
        }
    }
    if swaps {
        let tangents = tangents.get_or_init(|| roster.tangents(board));
        let bounds = SwapBounds::new(roster, board, tangents, me);
        let mut scratch = Vec::with_capacity(board.task_log_success.len());
        for j in partners.of(me) {
            let (j, there) = (j as usize, board.slots[j as usize]);
            if there == here || roster.interchangeable(me, j) {
                continue;
            }
            let action = Action::SwapWith(j as u32);
            let single = match single_swap_bound(&bounds, board, &best, me, j, &mut scratch) {
                SingleSwap::CannotImprove => continue,
                SingleSwap::BelowBar => None,
                SingleSwap::Open => {
                    let change = change_if_improving(roster, board, me, action, 1);
                    match best.consider(board, action, 1, change) {
                        Some(value) => Some(value),
                        None => continue,
                    }
                }
            };
            let both = board
                .group_size(roster, me)
                .min(board.group_size(roster, j));
            let most = group_limit(both);
            consider_groups(&mut best, roster, board, me, action, most, single);
        }
    }
    best.into_bids(me)
}

/// The k best candidates so far, best first, one per action.
struct Best {
    k: usize,
    entries: Vec<(Action, u32, Vec<f64>)>,
}

impl Best {
    fn new(k: usize) -> Self {
        Best {
            k,
            entries: Vec::with_capacity(k + 1),
        }
    }

    /// The value a candidate must beat to enter, if the list is full.
    fn bar(&self) -> Option<&[f64]> {
        (self.entries.len() == self.k).then(|| self.entries[self.k - 1].2.as_slice())
    }

    /// A candidate enters only if it improves the board and is strictly better than the
    /// last kept (while fewer than k, than nothing) and than the same action's kept entry,
    /// which it then replaces: ties keep the earlier candidate. Its value if it improves
    /// the board (whether or not it entered).
    fn consider(
        &mut self,
        board: &Board,
        action: Action,
        count: u32,
        change: Change,
    ) -> Option<Vec<f64>> {
        if !change.improves(board) {
            return None;
        }
        let value = change.leximin(board);
        self.offer(action, count, &value);
        Some(value)
    }

    /// `consider` for an improving candidate of value `value` (copied only if it enters).
    fn offer(&mut self, action: Action, count: u32, value: &[f64]) {
        if let Some(p) = self.entries.iter().position(|(a, _, _)| *a == action) {
            if cmp_sorted(value, &self.entries[p].2) != Ordering::Greater {
                return;
            }
            self.entries.remove(p);
        } else if self
            .bar()
            .is_some_and(|bar| cmp_sorted(value, bar) != Ordering::Greater)
        {
            return;
        }
        let at = self
            .entries
            .partition_point(|(_, _, b)| cmp_sorted(b, value) != Ordering::Less);
        self.entries.insert(at, (action, count, value.to_vec()));
        self.entries.truncate(self.k);
    }

    fn into_bids(self, me: usize) -> Vec<Bid> {
        self.entries
            .into_iter()
            .map(|(action, count, value)| Bid {
                robot: me as u32,
                action,
                count,
                value,
            })
            .collect()
    }
}

/// Exchange offers groups only where a class has at least this many robots in a slot: below
/// it, rounds are few anyway, and the single-robot search is kept as it was (measured: with
/// groups from 4 robots up, restarts left 2 of 100 desperate instances short of 0.99 of the
/// optimum where single robots leave none; from 16 up, the paper's and the hard families'
/// results are the single-robot search's, robot for robot).
pub const GROUP_MIN_CLASS: u32 = 16;

/// The largest group a class of `size` robots in a slot offers.
fn group_limit(size: u32) -> u32 {
    if size >= GROUP_MIN_CLASS { size } else { 1 }
}

/// Groups of 2, 4, ... robots taking `action`, up to `most`, while each improves the board
/// and beats the group half its size (`previous`: the single's value, where known). A
/// group that does no better than half of it ends the doubling: the value of moving k
/// robots between two tasks rises, then falls, with k.
fn consider_groups(
    best: &mut Best,
    roster: &Roster,
    board: &Board,
    me: usize,
    action: Action,
    most: u32,
    mut previous: Option<Vec<f64>>,
) {
    for count in group_counts(most).skip(1) {
        let change = change_if_improving(roster, board, me, action, count);
        if !change.improves(board) {
            return;
        }
        let value = change.leximin(board);
        if previous
            .as_ref()
            .is_some_and(|p| cmp_sorted(&value, p) != Ordering::Greater)
        {
            return;
        }
        best.offer(action, count, &value);
        previous = Some(value);
    }
}

/// What the bounds say of a single swap.
enum SingleSwap {
    /// Not even its bound improves the allocation: neither does any group swap of the pair
    /// (one more robot each way only moves further the same way).
    CannotImprove,
    /// It may improve the allocation, but its bound cannot beat the k-th best so far.
    BelowBar,
    /// Worth evaluating exactly.
    Open,
}

/// A single swap of `me` with `j`, by its bounds: the worse of the two tasks first (if even
/// its bound gets worse, the swap cannot improve the allocation), then both, then against
/// the k-th best so far.
fn single_swap_bound(
    bounds: &SwapBounds,
    board: &Board,
    best: &Best,
    me: usize,
    j: usize,
    scratch: &mut Vec<f64>,
) -> SingleSwap {
    let (here, there) = (board.slots[me], board.slots[j]);
    let values = &board.task_log_success;
    let here_first = match (here.task(), there.task()) {
        (Some(a), Some(b)) => rank(values[a]) <= rank(values[b]),
        (a, _) => a.is_some(),
    };
    let bound_of = |first: bool| {
        if first == here_first {
            here.task().map(|m| (m, bounds.here(m, j)))
        } else {
            there.task().map(|m| (m, bounds.there(m, j)))
        }
    };
    let first = bound_of(true);
    if let Some((m, v)) = first
        && rank(v) < rank(values[m])
    {
        return SingleSwap::CannotImprove;
    }
    let bound = Change {
        tasks: [first, bound_of(false)],
    };
    if !bound.improves(board) {
        return SingleSwap::CannotImprove;
    }
    match best.bar() {
        Some(bar) => {
            bound.leximin_into(board, scratch);
            if cmp_sorted(scratch, bar) != Ordering::Greater {
                SingleSwap::BelowBar
            } else {
                SingleSwap::Open
            }
        }
        None => SingleSwap::Open,
    }
}

/// Growth's groups: a class sends 1 / (GROWTH_SHARE x tasks) of its robots still out at
/// once (a power of two), while that is at least GROWTH_GROUP_MIN; fewer go one at a time.
/// Measured at 100 to 2000 robots of the `swarm` family: 2 keeps rounds at 2000 robots
/// within 3x those at 100 (8: 7x) with the restarts at the same quality.
const GROWTH_SHARE: u32 = 2;
const GROWTH_GROUP_MIN: u32 = 4;

/// Growth: robot `me` (unassigned, the lowest of its class out) joins the task a single
/// robot of its class improves most. While its class out (`available`) is large, a group
/// goes: a share of them (`GROWTH_SHARE`), doubled further while, with 2k - 1 of them
/// there, one more would still choose that task. The share shrinks with the robots left,
/// so the last joins are single, and the rounds grow with the log of the class, not with
/// it; a swarm of small classes grows one robot at a time, as at the paper's scale.
fn growth_bid(roster: &Roster, board: &Board, available: u32, me: usize) -> Option<Bid> {
    if board.slots[me] != Slot::Out {
        return None;
    }
    let join = |m: usize, have: u32| {
        let c = &board.coalitions[m];
        let into = |k: u32| (k > 0).then_some((me, k));
        let before = roster.value_with_groups(m, c, None, into(have));
        let after = roster.value_with_groups(m, c, None, into(have + 1));
        (before, after)
    };
    let singles: Vec<f64> = (0..roster.num_tasks())
        .map(|m| roster.join_value(m, &board.coalitions[m], me))
        .collect();
    // The best single join on the task values `values`, with task m's join worth `m_after`.
    let best_single = |values: &[f64], m: usize, m_after: f64| {
        let mut best: Option<(usize, Vec<f64>)> = None;
        let mut scratch = Vec::with_capacity(values.len());
        for (t, &single) in singles.iter().enumerate() {
            let after = if t == m { m_after } else { single };
            let change = Change {
                tasks: [Some((t, after)), None],
            };
            if !change.improves_on(values) {
                continue;
            }
            change.leximin_on(values, &mut scratch);
            if best
                .as_ref()
                .is_none_or(|(_, b)| cmp_sorted(&scratch, b) == Ordering::Greater)
            {
                best = Some((t, scratch.clone()));
            }
        }
        best.map(|(t, _)| t)
    };
    let values = &board.task_log_success;
    let m = best_single(values, usize::MAX, 0.0)?;
    let share = available / (GROWTH_SHARE * roster.num_tasks() as u32);
    // Few robots left (or few to begin with): one at a time, as the paper-scale auction.
    let mut count = 1;
    if share >= GROWTH_GROUP_MIN {
        count = group_counts(share).last().unwrap_or(1);
        while count * 2 <= available {
            let (before, after) = join(m, 2 * count - 1);
            let mut there = values.clone();
            there[m] = before;
            if best_single(&there, m, after) != Some(m) {
                break;
            }
            count *= 2;
        }
    }
    let action = Action::MoveTo(Slot::Task(m as u16));
    Some(Bid {
        robot: me as u32,
        action,
        count,
        value: change_of(roster, board, me, action, count).leximin(board),
    })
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

/// `bids` best first, ties to the lower robot id: the order awards are taken in.
pub fn ranked(bids: &[Bid]) -> Vec<&Bid> {
    let mut order: Vec<&Bid> = bids.iter().collect();
    order.sort_by(|a, b| cmp_sorted(&b.value, &a.value).then(a.robot.cmp(&b.robot)));
    order
}

/// The awards of a round. Bids best first (ties to the lower robot id); each is taken again
/// on the board as the awards before it left it, and accepted if its robots have not moved
/// this round and it still improves the allocation there. Every award is a strict
/// improvement, so the auction ends; several per round keep the rounds few. In growth, a
/// round awards each task at most once: a second join to a task already grown this round
/// would be ranked by a value computed before the first, and would pile robots onto one
/// task while the bids for others wait.
pub fn select_awards(roster: &Roster, board: &Board, phase: Phase, bids: &[Bid]) -> Vec<Bid> {
    let order = ranked(bids);
    let mut working = board.clone();
    let mut moved = vec![false; board.slots.len()];
    let mut touched = vec![false; board.coalitions.len()];
    let disjoint = phase == Phase::Growth;
    let mut awards = Vec::new();
    for bid in order {
        let robot = bid.robot as usize;
        if !possible_shape(&working, robot, bid.action) {
            continue;
        }
        let Some(robots) = involved(roster, &working.slots, robot, bid.action, bid.count) else {
            continue;
        };
        if robots.iter().any(|&r| moved[r]) {
            continue;
        }
        let change = change_of(roster, &working, robot, bid.action, bid.count);
        if disjoint && change.entries().any(|(m, _)| touched[m]) {
            continue;
        }
        if change.improves(&working) {
            change.entries().for_each(|(m, _)| touched[m] = true);
            move_involved(roster, &mut working, robot, bid.action, &robots);
            robots.into_iter().for_each(|r| moved[r] = true);
            awards.push(bid.clone());
        }
    }
    awards
}

/// Carries out `action` of the group of `count` led by `robot` on `board` (it must be
/// `possible`); each task changed is scored once.
pub fn apply(roster: &Roster, board: &mut Board, robot: usize, action: Action, count: u32) {
    let robots = involved(roster, &board.slots, robot, action, count).expect("possible");
    move_involved(roster, board, robot, action, &robots);
}

/// Moves the robots `involved` gave for `action` by `robot`: its group to the target slot,
/// and for a swap the partner's group (the second half) to `robot`'s slot.
fn move_involved(
    roster: &Roster,
    board: &mut Board,
    robot: usize,
    action: Action,
    robots: &[usize],
) {
    let changes: Vec<(usize, Slot)> = match action {
        Action::MoveTo(to) => robots.iter().map(|&i| (i, to)).collect(),
        Action::SwapWith(j) => {
            let (a, b) = (board.slots[robot], board.slots[j as usize]);
            let (mine, theirs) = robots.split_at(robots.len() / 2);
            let to_b = mine.iter().map(|&i| (i, b));
            to_b.chain(theirs.iter().map(|&i| (i, a))).collect()
        }
    };
    board.set_changes(roster, &changes);
}

/// Applies a round's awards (in the order they were accepted).
pub fn apply_awards(roster: &Roster, board: &mut Board, awards: &[Bid]) {
    for bid in awards {
        apply(roster, board, bid.robot as usize, bid.action, bid.count);
    }
}

/// Rounds at most in one local search; each strictly improves a finite objective, so this is only a guard.
pub fn max_rounds(robots: usize) -> u32 {
    (16 * robots as u32).max(64) + 1000
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::model::{Scenario, Species, Task, VarianceModel};

    /// Four species of 50 robots, each strong in its own trait, and five tasks.
    pub(crate) fn four_species() -> Scenario {
        let species = |s: usize| Species {
            name: format!("species-{s}"),
            count: 50,
            mean: (0..3)
                .map(|u| {
                    if u == s % 3 {
                        4.0
                    } else {
                        0.8 + 0.1 * s as f64
                    }
                })
                .collect(),
            variance: (0..3).map(|u| if u == s % 3 { 0.3 } else { 0.8 }).collect(),
        };
        let task = |m: usize| Task {
            name: format!("task-{m}"),
            requirement: (0..3)
                .map(|u| Some(20.0 + 5.0 * ((m + u) % 3) as f64))
                .collect(),
        };
        Scenario {
            name: "four-species".into(),
            traits: vec!["a".into(), "b".into(), "c".into()],
            variance_model: VarianceModel::Independent,
            species: (0..4).map(species).collect(),
            tasks: (0..5).map(task).collect(),
        }
    }

    /// A group's action equals its robots' single moves, bit for bit, in value and board;
    /// and a group is possible only as large as its class in its slot.
    #[test]
    fn a_group_moves_as_its_robots_one_by_one() {
        for model in [VarianceModel::Independent, VarianceModel::Correlated] {
            let mut sc = four_species();
            sc.variance_model = model;
            let roster = Roster::prior(&sc);
            // Species 0 (ids 0..50) at task 0, the rest of species 1 (ids 50..100) out.
            let slots: Vec<Slot> = (0..roster.num_robots())
                .map(|i| if i < 50 { Slot::Task(0) } else { Slot::Out })
                .collect();
            let board = Board::compute(&roster, slots);
            assert_eq!(board.group_size(&roster, 0), 50);
            assert!(possible(
                &roster,
                &board,
                0,
                Action::MoveTo(Slot::Task(1)),
                50
            ));
            assert!(!possible(
                &roster,
                &board,
                0,
                Action::MoveTo(Slot::Task(1)),
                51
            ));
            assert!(!possible(
                &roster,
                &board,
                0,
                Action::MoveTo(Slot::Task(1)),
                0
            ));
            for (action, count) in [
                (Action::MoveTo(Slot::Task(1)), 16),
                (Action::MoveTo(Slot::Out), 32),
                (Action::SwapWith(50), 8),
            ] {
                let predicted = change_of(&roster, &board, 0, action, count);
                let mut grouped = board.clone();
                apply(&roster, &mut grouped, 0, action, count);
                let mut one_by_one = board.clone();
                let mine = involved(&roster, &board.slots, 0, action, count).unwrap();
                let (a, b) = match action {
                    Action::MoveTo(to) => (to, to),
                    Action::SwapWith(j) => (board.slots[j as usize], board.slots[0]),
                };
                for (k, &i) in mine.iter().enumerate() {
                    let to = if k < count as usize { a } else { b };
                    one_by_one.move_robot(&roster, i, to);
                }
                assert_eq!(grouped, one_by_one, "{model:?} {action:?} x{count}");
                assert_eq!(grouped, Board::compute(&roster, grouped.slots.clone()));
                for (m, v) in predicted.entries() {
                    assert_eq!(v.to_bits(), grouped.task_log_success[m].to_bits());
                }
            }
        }
    }

    /// A focused round searches every pair with an asked robot in it exactly once: a pair
    /// of two asked robots by the lower id, a pair with one not asked by the asked one;
    /// pairs of two not asked are not searched. A full round, by the lower id of each pair.
    #[test]
    fn a_focused_round_searches_every_pair_with_an_asked_robot_once() {
        let all: Vec<u32> = (0..12).collect();
        let not_asked = [0, 2, 5, 6, 11];
        let pairs = |partners: Partners, asked: &[u32]| {
            let mut seen = Vec::new();
            for &me in asked {
                seen.extend(partners.of(me as usize).map(|j| (me.min(j), me.max(j))));
            }
            seen.sort_unstable();
            seen
        };
        let asked: Vec<u32> = all
            .iter()
            .copied()
            .filter(|j| !not_asked.contains(j))
            .collect();
        let partners = Partners {
            all: &all,
            not_asked: &not_asked,
        };
        let mut expected = Vec::new();
        for a in 0..12 {
            for b in a + 1..12 {
                if asked.contains(&a) || asked.contains(&b) {
                    expected.push((a, b));
                }
            }
        }
        assert_eq!(pairs(partners, &asked), expected);
        let every: Vec<(u32, u32)> = (0..12)
            .flat_map(|a| (a + 1..12).map(move |b| (a, b)))
            .collect();
        assert_eq!(pairs(Partners::all(&all), &all), every);
    }
}
