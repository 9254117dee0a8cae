//! What flows over the wire, inside the frames of `wire`.
//!
//! A round's announcement leads with what a reader needs to tell whether it is asked (kind,
//! round, the robots asked in any lane), so a robot that is not asked reads a few bytes and
//! stops: it never decodes, authenticates or computes anything for a round it has no part
//! in.

use crate::bidding::{Bid, Phase};
use crate::coalition::{Belief, Roster, Slot};
use crate::lanes::MAX_LANES;
use serde::{Deserialize, Serialize};

/// Every robot's slot, a byte each (see `Slot::to_byte`): what a round's board is on the
/// wire (the rest follows from it and the roster). Decoded with a copy, not per robot.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Slots(#[serde(with = "serde_bytes")] pub Vec<u8>);

impl Slots {
    /// The wire bytes of `slots`.
    pub fn encode(slots: &[Slot]) -> Self {
        Slots(slots.iter().map(|s| s.to_byte()).collect())
    }

    /// The slots, if there are `robots` of them and each names a task below `tasks`, Out
    /// or Gone.
    pub fn decode(&self, robots: usize, tasks: usize) -> Option<Vec<Slot>> {
        if !self.fits(robots, tasks) {
            return None;
        }
        Some(
            self.0
                .iter()
                .map(|&b| Slot::from_byte(b, tasks).expect("checked"))
                .collect(),
        )
    }

    /// Whether there are `robots` slots, each naming a task below `tasks`, Out or Gone.
    pub fn fits(&self, robots: usize, tasks: usize) -> bool {
        self.0.len() == robots && self.0.iter().all(|&b| (b as usize) < tasks || b >= 254)
    }

    /// Robots.
    pub fn len(&self) -> usize {
        self.0.len()
    }

    /// Whether there are no robots.
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }
}

/// The robots asked to bid: a list while short, a bitmap (a bit per robot) once that is
/// smaller. Either way at most an eighth of a byte per robot in the swarm.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub enum Bidders {
    /// Robot ids, ascending.
    List(Vec<u32>),
    /// A bit per robot, least significant first.
    Bits(Vec<u8>),
}

impl Bidders {
    /// `ids` ascending, out of `robots`.
    pub fn new(ids: &[u32], robots: usize) -> Self {
        if ids.len() * 4 <= robots.div_ceil(8) {
            Bidders::List(ids.to_vec())
        } else {
            let mut bits = vec![0u8; robots.div_ceil(8)];
            ids.iter()
                .for_each(|&i| bits[i as usize / 8] |= 1 << (i % 8));
            Bidders::Bits(bits)
        }
    }

    /// Whether these are robot ids of a swarm of `robots`, ascending, each once (a list
    /// from the wire may say anything: the ids index every robot's data).
    pub fn fits(&self, robots: usize) -> bool {
        match self {
            Bidders::List(ids) => {
                ids.windows(2).all(|w| w[0] < w[1])
                    && ids.last().is_none_or(|&i| (i as usize) < robots)
            }
            Bidders::Bits(bits) => {
                bits.len() == robots.div_ceil(8)
                    && (robots.is_multiple_of(8)
                        || bits.last().is_none_or(|&b| b >> (robots % 8) == 0))
            }
        }
    }

    /// The ids, ascending.
    pub fn ids(&self) -> Vec<u32> {
        match self {
            Bidders::List(ids) => ids.clone(),
            Bidders::Bits(bits) => bits
                .iter()
                .enumerate()
                .filter(|(_, b)| **b != 0)
                .flat_map(|(k, &b)| {
                    (0..8)
                        .filter(move |i| b & (1 << i) != 0)
                        .map(move |i| (8 * k + i) as u32)
                })
                .collect(),
        }
    }

    /// Whether robot `id` is asked.
    pub fn contains(&self, id: u32) -> bool {
        match self {
            Bidders::List(ids) => ids.binary_search(&id).is_ok(),
            Bidders::Bits(bits) => bits
                .get(id as usize / 8)
                .is_some_and(|b| b & (1 << (id % 8)) != 0),
        }
    }
}

/// The longest `Stop` reason sent (a longer one is cut): announcements have a fixed
/// capacity.
pub const MAX_REASON: usize = 200;

const FRAME: usize = super::wire::HEADER_LEN + super::wire::TAG_LEN + 16;

/// Bytes the start of a run with these dimensions takes at most, framed: the bound a
/// transport sizes its buffers by (bincode's varints at their widest, every robot a class
/// of its own). Tested against the widest messages.
pub fn start_capacity(robots: usize, tasks: usize, traits: usize) -> usize {
    let (n, m, u) = (robots, tasks, traits);
    let belief = 3 + 2 * (9 + 8 * u);
    FRAME + 1 + 1 + 3 + 9 + m * (9 + 9 * u) + 9 + n * belief + 9 + 5 * n
}

/// Bytes any other announcement of a run of `robots` robots takes at most, framed.
pub fn control_capacity(robots: usize) -> usize {
    let n = robots;
    let bidders = 1 + 9 + 2 * (n / 8 + 1);
    let lane = 1 + 2 + bidders + 9 + n;
    let round = 1 + 5 + bidders + 9 + MAX_LANES * lane;
    let stop = 1 + 9 + MAX_REASON;
    FRAME + round.max(stop)
}

/// Bytes any report of a run with these dimensions takes at most, framed.
pub fn report_capacity(tasks: usize, traits: usize) -> usize {
    let (m, u) = (tasks, traits);
    let register = 1 + 3 + 2 * (9 + 8 * u);
    let lane = 9 + crate::bidding::EXCHANGE_BIDS * (5 + 6 + 5 + 9 + 8 * m);
    let bid = 1 + 5 + 9 + MAX_LANES * lane + 5;
    let ack = 1 + 5 + 9 + 8 * u;
    FRAME + register.max(bid).max(ack)
}

/// One lane of a round: its phase, its bidders and its board.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LaneBoard {
    /// The lane (below `MAX_LANES`, ascending in a round).
    pub lane: u8,
    /// Growth or exchange.
    pub phase: Phase,
    /// The robots asked to bid in this lane.
    pub bidders: Bidders,
    /// The lane's board.
    pub slots: Slots,
}

/// Auctioneer to all robots.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Announcement {
    /// Registration is closed: the tasks and every robot's belief (robots that never
    /// registered are Gone in the first round). Answer with Ready.
    Start {
        /// The tasks and every robot's belief.
        roster: Roster,
    },
    /// A bidding round: each lane's search on its board (see `lanes`); a robot asked in
    /// any of them bids in each it is asked in.
    Round {
        /// The round's number, counted over the run.
        round: u32,
        /// The robots asked in any lane.
        asked: Bidders,
        /// The lanes searching, in lane order.
        lanes: Vec<LaneBoard>,
    },
    /// The final allocation: acknowledge it with your true traits (again each time it
    /// comes: an acknowledgement may be lost), then wait to be dismissed.
    Final {
        /// The round the allocation is final in.
        round: u32,
        /// Every robot's slot in the final allocation: a task, out, or gone.
        slots: Slots,
        /// A mission goes on after it: stay until dismissed (without, a robot leaves on
        /// its own once `robot::DISMISS_GRACE` has passed).
        hold: bool,
    },
    /// The run is over (every acknowledgement is in, or its time is up): exit.
    Dismiss,
    /// Exit now (the run was interrupted or failed).
    Stop {
        /// Why the run stopped, for the robot's log (Ctrl-C, a failure).
        reason: String,
    },
    /// A mission's situation changed (its tasks or requirements, or who is in the swarm):
    /// the roster now. Answer with Ready; a repair of the allocation follows.
    Revise {
        /// The tasks and every robot's belief, as they are now.
        roster: Roster,
    },
    /// These robots leave the mission: each says goodbye and exits.
    Leave {
        /// The robots leaving.
        robots: Bidders,
    },
    /// These robots measure their own traits once more and register again with the
    /// updated belief (`knowledge::observe`); the roster with those beliefs follows.
    Observe {
        /// The robots observing.
        robots: Bidders,
        /// The measurement noise's standard deviation.
        noise: f64,
        /// The mission's observation, counted from 1 (a robot takes each once).
        index: u32,
    },
}

impl Announcement {
    /// Large and rare (a roster): a transport may carry it apart from the rest.
    pub fn is_bulk(&self) -> bool {
        matches!(
            self,
            Announcement::Start { .. } | Announcement::Revise { .. }
        )
    }
}

/// The leading fields of an announcement, decodable from the same bytes (bincode writes a
/// variant's index, then its fields in order): the same variants in the same order.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub enum AnnouncementHead {
    /// The start: the roster (its body is not decoded here).
    Start,
    /// A round, up to its lanes.
    Round {
        /// The round's number.
        round: u32,
        /// Who is asked, in any lane.
        asked: Bidders,
    },
    /// The final allocation.
    Final,
    /// The dismissal: every acknowledgement is in.
    Dismiss,
    /// A stop: the run was interrupted or failed.
    Stop,
    /// A revised roster.
    Revise,
    /// Robots named to leave the mission.
    Leave,
    /// Robots named to measure themselves again.
    Observe,
}

/// The kind of a report, decodable from its leading bytes: the same variants in the same
/// order as `Report`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub enum ReportHead {
    /// A registration.
    Register,
    /// Ready to bid.
    Ready,
    /// Bids.
    Bid,
    /// An acknowledgement.
    Ack,
    /// A goodbye.
    Goodbye,
}

/// Whom a transport wakes for a message (every robot may receive every message).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Wake {
    /// Every robot of the run (the start, the final, a stop).
    All,
    /// Only the robots a round asks, by id (the others see it when they next look).
    Only(Vec<u32>),
}

/// A robot to the auctioneer (the frame's authenticated sender says which robot).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Report {
    /// Here I am, of this species, believing this about my traits.
    Register {
        /// My species and what I believe of my traits.
        belief: Belief,
    },
    /// I have the roster; ready to bid.
    Ready,
    /// My best improving bids in `round`, in each lane I was asked in (in lane order), best
    /// first (none if I have none; at most `bids_per_robot` of the lane's phase); and how
    /// long I took to compute them (for measuring what a round costs besides communication).
    Bid {
        /// The round bid in.
        round: u32,
        /// The bids of each lane I was asked in, best first.
        lanes: Vec<Vec<Bid>>,
        /// Microseconds the robot spent computing them.
        compute_us: u32,
    },
    /// I accept the final allocation; my true traits, for ground-truth scoring only.
    Ack {
        /// The round of the final allocation acknowledged.
        round: u32,
        /// My true traits, one per trait.
        true_traits: Vec<f64>,
    },
    /// I am leaving the mission, as asked (`Announcement::Leave`).
    Goodbye,
}

impl Report {
    /// Numbers a sane robot can send: trait values finite and >= 0; log-successes NaN-free
    /// and <= 0 (-inf is a real value: certain failure).
    pub fn numbers_are_sane(&self) -> bool {
        let traits_ok = |v: &[f64]| v.iter().all(|x| x.is_finite() && *x >= 0.0);
        match self {
            Report::Register { belief } => traits_ok(&belief.mean) && traits_ok(&belief.variance),
            Report::Ready | Report::Goodbye => true,
            Report::Bid { lanes, .. } => lanes
                .iter()
                .flatten()
                .all(|b| b.value.iter().all(|x| !x.is_nan() && *x <= 0.0)),
            Report::Ack { true_traits, .. } => traits_ok(true_traits),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::protocol::wire::{self, Header, RunSecret};

    #[test]
    fn bidders_take_the_smaller_form_and_answer_membership() {
        let few = Bidders::new(&[3, 900], 2000);
        assert!(matches!(few, Bidders::List(_)));
        let many: Vec<u32> = (0..2000).step_by(3).collect();
        let b = Bidders::new(&many, 2000);
        assert!(matches!(&b, Bidders::Bits(bits) if bits.len() == 250));
        for id in 0..2000 {
            assert_eq!(b.contains(id), id % 3 == 0);
        }
        assert_eq!(b.ids(), many);
        assert_eq!(few.ids(), vec![3, 900]);
        assert!(b.fits(2000) && few.fits(2000));
        assert!(!few.fits(900), "an id past the swarm");
        assert!(!Bidders::List(vec![4, 3]).fits(10), "out of order");
        assert!(
            !Bidders::Bits(vec![0, 0b100]).fits(10),
            "a bit past the swarm"
        );
        assert!(!Bidders::Bits(vec![0]).fits(10), "too short");
        assert!(few.contains(900) && !few.contains(4) && !b.contains(5000));
    }

    #[test]
    fn the_widest_messages_fit_the_capacities() {
        use crate::bidding::{Action, Bid};
        use crate::coalition::Belief;
        use crate::model::{Scenario, Species, Task, VarianceModel};
        let (n, m, u) = (300, 64, 64);
        let wide = |i: usize| f64::MAX * (1.0 - i as f64 * 1e-9);
        let scenario = Scenario {
            name: "wide".into(),
            traits: (0..u).map(|t| format!("t{t}")).collect(),
            variance_model: VarianceModel::Independent,
            species: (0..64)
                .map(|s| Species {
                    name: format!("s{s}"),
                    count: 1,
                    mean: vec![1.0; u],
                    variance: vec![1.0; u],
                })
                .collect(),
            tasks: (0..m)
                .map(|t| Task {
                    name: format!("m{t}"),
                    requirement: vec![Some(wide(t)); u],
                })
                .collect(),
        };
        // Every robot its own class, of the widest species number.
        let beliefs = (0..n)
            .map(|i| Belief {
                species: 63,
                mean: vec![wide(i); u],
                variance: vec![wide(i); u],
            })
            .collect();
        let roster = Roster::new(&scenario, beliefs);
        let ann = |a: &Announcement| wire::frame_len(a);
        let all: Vec<u32> = (0..n as u32).collect();
        let widest_slots = Slots::encode(&vec![Slot::Gone; n]);
        let revise = Announcement::Revise {
            roster: roster.clone(),
        };
        let start = Announcement::Start { roster };
        assert!(ann(&start) <= start_capacity(n, m, u), "{}", ann(&start));
        assert!(ann(&revise) <= start_capacity(n, m, u), "{}", ann(&revise));
        let lanes = |bidders: &[u32], phase| {
            let lane = |l: usize| LaneBoard {
                lane: (u8::MAX as usize - MAX_LANES + l) as u8,
                phase,
                bidders: Bidders::new(bidders, n),
                slots: widest_slots.clone(),
            };
            (0..MAX_LANES).map(lane).collect()
        };
        for a in [
            Announcement::Round {
                round: u32::MAX,
                asked: Bidders::new(&all, n),
                lanes: lanes(&all, Phase::Exchange { swaps: true }),
            },
            Announcement::Round {
                round: u32::MAX,
                asked: Bidders::new(&all[..n / 32], n),
                lanes: lanes(&all[..n / 32], Phase::Growth),
            },
            Announcement::Final {
                round: u32::MAX,
                slots: widest_slots,
                hold: true,
            },
            Announcement::Leave {
                robots: Bidders::new(&all, n),
            },
            Announcement::Observe {
                robots: Bidders::new(&all, n),
                noise: f64::MAX,
                index: u32::MAX,
            },
            Announcement::Stop {
                reason: "x".repeat(MAX_REASON),
            },
        ] {
            assert!(ann(&a) <= control_capacity(n), "{}", ann(&a));
        }
        let reports = [
            Report::Register {
                belief: Belief {
                    species: u16::MAX,
                    mean: vec![f64::MAX; u],
                    variance: vec![f64::MAX; u],
                },
            },
            Report::Bid {
                round: u32::MAX,
                lanes: vec![
                    vec![
                        Bid {
                            robot: u32::MAX,
                            action: Action::SwapWith(u32::MAX),
                            count: u32::MAX,
                            value: vec![f64::MIN; m],
                        };
                        crate::bidding::EXCHANGE_BIDS
                    ];
                    MAX_LANES
                ],
                compute_us: u32::MAX,
            },
            Report::Ack {
                round: u32::MAX,
                true_traits: vec![f64::MAX; u],
            },
        ];
        for r in reports {
            assert!(wire::frame_len(&r) <= report_capacity(m, u));
        }
    }

    #[test]
    fn a_rounds_head_decodes_from_the_whole_announcement() {
        let lane = |lane, bidders: &[u32]| LaneBoard {
            lane,
            phase: Phase::Exchange { swaps: true },
            bidders: Bidders::new(bidders, 10),
            slots: Slots::encode(&[Slot::Out; 10]),
        };
        let round = Announcement::Round {
            round: 7,
            asked: Bidders::new(&[1, 4, 5], 10),
            lanes: vec![lane(0, &[1, 4]), lane(2, &[4, 5])],
        };
        let secret = RunSecret::from_bytes([1; 32]);
        let header = Header {
            version: wire::PROTOCOL_VERSION,
            run: 1,
            sender: wire::AUCTIONEER,
        };
        let bytes = wire::encode(&round, header, &secret.announcements());
        assert_eq!(
            wire::peek_body::<AnnouncementHead>(&bytes),
            Some(AnnouncementHead::Round {
                round: 7,
                asked: Bidders::new(&[1, 4, 5], 10),
            })
        );
        let bid = Report::Bid {
            round: 3,
            lanes: vec![vec![]],
            compute_us: 9,
        };
        let bid = wire::encode(&bid, header, &secret.robot(0));
        assert_eq!(wire::peek_body::<ReportHead>(&bid), Some(ReportHead::Bid));
        let stop = wire::encode(
            &Announcement::Stop { reason: "x".into() },
            header,
            &secret.announcements(),
        );
        assert_eq!(
            wire::peek_body::<AnnouncementHead>(&stop),
            Some(AnnouncementHead::Stop)
        );
    }
}
