//! Focused exchange rounds: where a search has many representatives (a swarm of robots of
//! their own beliefs), a round asks the robots likely to bid, not all of them.
//!
//! A round awards a few dozen of a thousand robots' bids (the others no longer improve once
//! the first are taken); the rest wait, asked again round after round. So after a round with
//! awards the next asks only the robots of its best bids, those its awards moved, and a
//! slice of the other representatives in turn. A round that awards nothing is followed by a
//! full one, and only a full round without awards ends the phase: the search still ends
//! where no robot has an improving bid. Below `Focus::min` representatives (prior beliefs:
//! a few classes per slot; small swarms) every round asks every representative, as the
//! search always did. The design and its measurements: docs/design/focus.md.

use crate::bidding::{Bid, Phase, ranked};
use crate::coalition::Slot;

/// When and how exchange rounds focus.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Focus {
    /// A search's exchange focuses from this many representatives on.
    pub min: usize,
    /// The best bids of a round whose robots its focused successor asks again.
    pub bids: usize,
    /// A focused round also asks one representative in this many, in turn: a robot that
    /// gains an improving bid outside the focus is asked within this many rounds.
    pub slices: usize,
}

impl Focus {
    /// The auction's: from 256 representatives, the robots of the 64 best bids and a
    /// sixteenth of the rest (measured in docs/design/focus.md: at 200 robots of their own
    /// beliefs focusing cost more rounds than it saved wake-ups; from 500 on it pays).
    pub const AUCTION: Focus = Focus {
        min: 256,
        bids: 64,
        slices: 16,
    };
    /// Every round asks every representative.
    pub const OFF: Focus = Focus {
        min: usize::MAX,
        bids: 0,
        slices: 1,
    };

    /// Whether a round of `phase` among `representatives` focuses its successors: an
    /// exchange round of many.
    pub fn applies(&self, phase: Phase, representatives: usize) -> bool {
        matches!(phase, Phase::Exchange { .. }) && representatives >= self.min
    }

    /// Whom a focused round asks: of the `representatives` (ascending), those in `focus`
    /// (ascending) and those of the slice of round `round`.
    pub fn asks(&self, representatives: &[u32], focus: &[u32], round: u32) -> Vec<u32> {
        let slice = round as usize % self.slices;
        let kept = representatives.iter().enumerate();
        let kept =
            kept.filter(|&(x, r)| x % self.slices == slice || focus.binary_search(r).is_ok());
        kept.map(|(_, &r)| r).collect()
    }

    /// The focus after a round in which `offered` was bid and the board went from `before`
    /// to `after`: the robots of the best `bids` bids (in the order awards are taken) and
    /// those moved, ascending.
    pub fn after(&self, offered: &[Bid], before: &[Slot], after: &[Slot]) -> Vec<u32> {
        let best = ranked(offered).into_iter().take(self.bids);
        let moved = (0..after.len()).filter(|&i| before[i] != after[i]);
        let best = best.map(|b| b.robot);
        let mut focus: Vec<u32> = best.chain(moved.map(|i| i as u32)).collect();
        focus.sort_unstable();
        focus.dedup();
        focus
    }
}
