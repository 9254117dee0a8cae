//! What flows over the wire. Every message travels in an [`Envelope`] carrying the protocol
//! version and the run id, so a message of another run or version is recognised and dropped.

use crate::bidding::{Bid, Phase};
use crate::coalition::{Belief, Board, Roster, Slot};
use serde::{Deserialize, Serialize};

/// Bumped whenever a message changes shape or meaning.
pub const PROTOCOL_VERSION: u16 = 1;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Envelope<T> {
    pub version: u16,
    pub run: u64,
    pub body: T,
}

/// Auctioneer to all robots.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Announcement {
    /// Registration is closed: the tasks and every robot's belief (robots that never
    /// registered are Gone in the first round).
    Start { roster: Roster },
    /// A bidding round on the current board.
    Round {
        round: u32,
        phase: Phase,
        board: Board,
        bidders: Vec<u32>,
    },
    /// The final allocation: acknowledge it with your true traits (again each time it
    /// comes: an acknowledgement may be lost), then wait to be dismissed.
    Final { round: u32, slots: Vec<Slot> },
    /// The auctioneer is alive (sent while it waits). During registration it carries the
    /// robots registered so far (a bit per robot id), so they stop repeating themselves.
    Heartbeat { registered: Vec<u8> },
    /// The run is over (every acknowledgement is in, or its time is up): exit.
    Dismiss,
    /// Exit now (the run was interrupted or failed).
    Stop { reason: String },
}

/// A set of robot ids as a bitmask, a bit per robot.
pub fn id_bits(ids: impl Iterator<Item = usize>, robots: usize) -> Vec<u8> {
    let mut bits = vec![0u8; robots.div_ceil(8)];
    ids.for_each(|i| bits[i / 8] |= 1 << (i % 8));
    bits
}

pub fn has_bit(bits: &[u8], id: usize) -> bool {
    bits.get(id / 8).is_some_and(|b| b & (1 << (id % 8)) != 0)
}

/// Whom a transport wakes for a message (every robot receives every message).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Wake {
    All,
    Only(Vec<u32>),
}

/// A robot to the auctioneer.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Report {
    /// Here I am, of this species, believing this about my traits.
    Register { robot: u32, belief: Belief },
    /// My best improving bid in `round`, or None if I have none; and how long I took to
    /// compute it (for measuring what a round costs besides communication).
    Bid {
        robot: u32,
        round: u32,
        bid: Option<Bid>,
        compute_us: u32,
    },
    /// I accept the final allocation; my true traits, for ground-truth scoring only.
    Ack {
        robot: u32,
        round: u32,
        true_traits: Vec<f64>,
    },
}

impl Report {
    pub fn robot(&self) -> u32 {
        match self {
            Report::Register { robot, .. }
            | Report::Bid { robot, .. }
            | Report::Ack { robot, .. } => *robot,
        }
    }

    /// Numbers a sane robot can send: trait values finite and >= 0; log-successes NaN-free
    /// and <= 0 (-inf is a real value: certain failure).
    pub fn numbers_are_sane(&self) -> bool {
        let traits_ok = |v: &[f64]| v.iter().all(|x| x.is_finite() && *x >= 0.0);
        match self {
            Report::Register { belief, .. } => {
                traits_ok(&belief.mean) && traits_ok(&belief.variance)
            }
            Report::Bid { bid, .. } => bid
                .as_ref()
                .is_none_or(|b| b.value.iter().all(|x| !x.is_nan() && *x <= 0.0)),
            Report::Ack { true_traits, .. } => traits_ok(true_traits),
        }
    }
}
