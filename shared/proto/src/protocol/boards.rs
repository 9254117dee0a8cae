//! A round's boards as they cross to a host: each lane's board as the slots that changed
//! since the last round the host was sent, so that a round costs the network what it changed,
//! not a byte per robot per lane. The host's gateway rebuilds the round and its frame, byte
//! for byte the auctioneer's (bincode's encoding and the keyed tag are deterministic), and
//! hands that to its robots.
//!
//! The delta travels signed with the announcements' key, which every robot holds already to
//! check the auctioneer's frames: the gateway checks it, and signs the round it rebuilds with
//! the same key. (A symmetric tag: any holder of the key can sign announcements; a host's
//! gateway is trusted with no more than each of its robots is.)

use super::messages::{Announcement, Bidders, LaneBoard, Slots};
use super::wire::{self, Header, Key};
use crate::bidding::Phase;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// A board whose runs of changes number more than one in this many slots goes whole.
const WHOLE_AT: usize = 9;

/// A lane's board: whole, or what changed since the host's last board of the lane.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum BoardDelta {
    /// Every robot's slot (the lane's first board the host sees).
    Whole(Slots),
    /// Where the board differs from the last, in runs: (first robot, robots, their slot
    /// byte). A group's move changes consecutive robots of a class: one run.
    Changed(Vec<(u32, u32, u8)>),
}

/// One lane of a round, its board as a delta.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LaneDelta {
    /// The lane.
    pub lane: u8,
    /// Growth or exchange.
    pub phase: Phase,
    /// The robots asked to bid in this lane.
    pub bidders: Bidders,
    /// Its board.
    pub board: BoardDelta,
}

/// A round with its boards as deltas.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RoundDelta {
    /// The round's number.
    pub round: u32,
    /// The robots asked in any lane.
    pub asked: Bidders,
    /// The lanes, in lane order.
    pub lanes: Vec<LaneDelta>,
}

/// The last board of each lane a host was sent (kept alike on both ends of its link).
#[derive(Debug, Clone, Default)]
pub struct Boards(BTreeMap<u8, Vec<u8>>);

impl Boards {
    /// The round as a delta from the boards last sent, which it then replaces.
    pub fn delta(&mut self, round: u32, asked: &Bidders, lanes: &[LaneBoard]) -> RoundDelta {
        let lanes = lanes.iter().map(|l| {
            let now = &l.slots.0;
            let changed = (self.0.get(&l.lane))
                .filter(|last| last.len() == now.len())
                .map(|last| runs_changed(last, now));
            // A run costs up to 9 bytes, a slot of the whole board 1: a board that changed in
            // many places (a restart's new start) goes whole.
            let board = match changed {
                Some(c) if c.len() * WHOLE_AT < now.len() => BoardDelta::Changed(c),
                _ => BoardDelta::Whole(l.slots.clone()),
            };
            self.0.insert(l.lane, now.clone());
            LaneDelta {
                lane: l.lane,
                phase: l.phase,
                bidders: l.bidders.clone(),
                board,
            }
        });
        let lanes = lanes.collect();
        RoundDelta {
            round,
            asked: asked.clone(),
            lanes,
        }
    }

    /// The round a delta stands for, the boards then its own; None where the delta does
    /// not apply (a change past a board, or to a lane never sent whole).
    pub fn apply(&mut self, d: &RoundDelta) -> Option<Announcement> {
        let mut lanes = Vec::with_capacity(d.lanes.len());
        for l in &d.lanes {
            let slots = match &l.board {
                BoardDelta::Whole(s) => s.0.clone(),
                BoardDelta::Changed(runs) => {
                    let mut slots = self.0.get(&l.lane)?.clone();
                    for &(first, len, b) in runs {
                        let end = (first as usize).checked_add(len as usize)?;
                        slots.get_mut(first as usize..end)?.fill(b);
                    }
                    slots
                }
            };
            self.0.insert(l.lane, slots.clone());
            lanes.push(LaneBoard {
                lane: l.lane,
                phase: l.phase,
                bidders: l.bidders.clone(),
                slots: Slots(slots),
            });
        }
        Some(Announcement::Round {
            round: d.round,
            asked: d.asked.clone(),
            lanes,
        })
    }
}

/// Where `now` differs from `last` (of one length), as runs of one new slot byte.
fn runs_changed(last: &[u8], now: &[u8]) -> Vec<(u32, u32, u8)> {
    let mut runs: Vec<(u32, u32, u8)> = Vec::new();
    let changed = (last.iter().zip(now).enumerate()).filter(|(_, (a, b))| a != b);
    for (i, (_, &b)) in changed {
        match runs.last_mut() {
            Some((first, len, byte)) if *byte == b && (*first + *len) as usize == i => *len += 1,
            _ => runs.push((i as u32, 1, b)),
        }
    }
    runs
}

/// The auctioneer's frame of `announcement` in run `run`, signed with `key`: what the
/// gateway hands its robots.
pub fn announcement_frame(announcement: &Announcement, run: u64, key: &Key) -> Vec<u8> {
    let header = Header {
        version: wire::PROTOCOL_VERSION,
        run,
        sender: wire::AUCTIONEER,
    };
    wire::encode(announcement, header, key)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::protocol::wire::RunSecret;

    fn lane(lane: u8, slots: &[u8]) -> LaneBoard {
        LaneBoard {
            lane,
            phase: Phase::Exchange { swaps: true },
            bidders: Bidders::new(&[1], slots.len()),
            slots: Slots(slots.to_vec()),
        }
    }

    #[test]
    fn rebuilt_rounds_are_the_auctioneers_frames_byte_for_byte() {
        let key = RunSecret::from_bytes([3; 32]).announcements();
        let (mut sent, mut rebuilt) = (Boards::default(), Boards::default());
        let asked = Bidders::new(&[1, 4], 40);
        // Boards of 40 robots: a few changes go as runs, a new board whole.
        let board = |changes: &[(usize, u8)]| {
            let mut b = vec![0u8; 40];
            changes.iter().for_each(|&(i, v)| b[i] = v);
            b
        };
        let rounds = [
            vec![lane(0, &board(&[(0, 255), (2, 1), (3, 1), (4, 254)]))],
            vec![
                lane(0, &board(&[(0, 255), (2, 1), (3, 2), (4, 254)])),
                lane(3, &board(&[])),
            ],
            vec![lane(3, &board(&[(5, 1)]))],
            vec![
                lane(0, &board(&[(2, 1), (3, 2), (4, 254)])),
                lane(3, &board(&[(5, 1)])),
            ],
        ];
        for (r, lanes) in rounds.iter().enumerate() {
            let round = Announcement::Round {
                round: r as u32,
                asked: asked.clone(),
                lanes: lanes.clone(),
            };
            let d = sent.delta(r as u32, &asked, lanes);
            if r == 2 {
                assert_eq!(d.lanes[0].board, BoardDelta::Changed(vec![(5, 1, 1)]));
            }
            let back = rebuilt.apply(&d).unwrap();
            assert_eq!(
                announcement_frame(&back, 7, &key),
                announcement_frame(&round, 7, &key)
            );
        }
    }

    #[test]
    fn changes_come_in_runs_of_one_slot() {
        let last = [0, 0, 0, 0, 1, 1, 255, 255];
        let now = [2, 2, 0, 3, 3, 1, 2, 2];
        assert_eq!(
            runs_changed(&last, &now),
            vec![(0, 2, 2), (3, 2, 3), (6, 2, 2)]
        );
        assert_eq!(runs_changed(&last, &last), vec![]);
    }

    #[test]
    fn a_delta_that_does_not_apply_is_refused() {
        let mut boards = Boards::default();
        let asked = Bidders::new(&[1], 3);
        let changed = |changes| RoundDelta {
            round: 1,
            asked: asked.clone(),
            lanes: vec![LaneDelta {
                lane: 2,
                phase: Phase::Growth,
                bidders: asked.clone(),
                board: BoardDelta::Changed(changes),
            }],
        };
        assert_eq!(
            boards.apply(&changed(vec![(0, 1, 1)])),
            None,
            "never sent whole"
        );
        boards.delta(0, &asked, &[lane(2, &[0, 0, 0])]);
        assert_eq!(
            boards.apply(&changed(vec![(2, 2, 1)])),
            None,
            "past the board"
        );
        assert_eq!(
            boards.apply(&changed(vec![(u32::MAX, 2, 1)])),
            None,
            "overflows"
        );
        assert!(boards.apply(&changed(vec![(1, 2, 1)])).is_some());
    }
}
