//! Remembered joins: a bid values its robot joining every task, and between two of a
//! robot's bids only the tasks awarded in the rounds between changed. The value of a robot
//! of a class joining a coalition is a function of the class, the task and the coalition's
//! exact aggregates alone, so a value found for an equal coalition is the value: nothing is
//! approximated, and the bids, rounds and allocation are those of the search without it.
//! On 64 species, traits and tasks one search took 30.6 s of CPU, 16.4 s of it in growth,
//! where every bidder revalued all 64 tasks, 64 traits each, every round
//! (docs/design/auction.md, "Wide inputs").
//!
//! Each key keeps the last few coalitions it was valued on, as many as the lanes that
//! search side by side on boards of their own. Leaving a task and moving groups are not
//! remembered: tried with them, the memo churned and that search was slower (19.9 s against
//! 15.5 s); a leave is valued once per bid instead (`bidding::best_bids`).

use crate::coalition::Coalition;
use std::collections::HashMap;
use std::sync::Mutex;

/// Coalitions remembered per key: one per lane.
const PER_KEY: usize = 8;
/// Bytes of coalitions remembered before the memo starts again. A robot process values
/// its own class alone (a few KB); a central search of 64 species, traits and tasks keeps
/// 64 x 64 keys of up to 8 coalitions of 2.3 KB: 75 MB (at 64 MB, clearing it cost that
/// search 2.5 s of its 15.5).
const MAX_BYTES: usize = 128 << 20;

/// Whether two coalitions are equal, the cheap differences first: most coalitions a key
/// holds differ from the asked one in their members (a tenth of the search went into
/// comparing the traits' sums first, as `==` does).
fn same(a: &Coalition, b: &Coalition) -> bool {
    a.size == b.size && a.species == b.species && a.mean == b.mean && a.variance == b.variance
}

/// Roughly what remembering `c` costs.
fn bytes(c: &Coalition) -> usize {
    (c.mean.len() + c.variance.len()) * size_of::<crate::fixed::Fixed>()
        + c.species.len() * size_of::<u32>()
        + 128
}

/// What is valued: a robot of a class joining a task, (class, task).
pub type Join = (u32, u16);

#[derive(Default)]
struct Entries {
    values: Vec<(Coalition, f64)>,
    /// Where the next coalition goes once `values` is full.
    next: usize,
}

/// The memo a roster carries (never compared, cloned or sent: a clone starts empty).
#[derive(Default)]
pub struct JoinMemo {
    /// Boxed: a roster travels inside the start message, which stays small beside the others.
    memo: Box<Mutex<Memo>>,
}

#[derive(Default)]
struct Memo {
    entries: HashMap<Join, Entries>,
    bytes: usize,
}

impl JoinMemo {
    /// The value of `key` on its task's coalition `c`: remembered, or `value()` computed and
    /// remembered.
    pub fn get_or(&self, key: Join, c: &Coalition, value: impl FnOnce() -> f64) -> f64 {
        if let Ok(memo) = self.memo.lock()
            && let Some(e) = memo.entries.get(&key)
            && let Some((_, v)) = e.values.iter().find(|(seen, _)| same(seen, c))
        {
            return *v;
        }
        let v = value();
        if let Ok(mut memo) = self.memo.lock() {
            if memo.bytes >= MAX_BYTES {
                *memo = Memo::default();
            }
            let e = memo.entries.entry(key).or_default();
            if e.values.len() < PER_KEY {
                e.values.push((c.clone(), v));
                memo.bytes += bytes(c);
            } else {
                e.values[e.next] = (c.clone(), v);
                e.next = (e.next + 1) % PER_KEY;
            }
        }
        v
    }
}

impl Clone for JoinMemo {
    fn clone(&self) -> Self {
        JoinMemo::default()
    }
}

impl PartialEq for JoinMemo {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

impl std::fmt::Debug for JoinMemo {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("JoinMemo")
    }
}
