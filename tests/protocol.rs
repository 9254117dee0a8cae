//! The protocol's state machines driven by hand, with time under the test's control: the
//! sans-IO split makes timeouts, faults and forgeries exact and instant to test.

use rata_core::swarm::{self, SwarmConfig, TransportKind};
use rata_proto::bidding::{Action, Bid, Phase, Stages};
use rata_proto::coalition::{Belief, Slot};
use rata_proto::lanes::MAX_LANES;
use rata_proto::protocol::messages::{Announcement, Bidders, LaneBoard, Report, Slots};
use rata_proto::protocol::wire::{self, AUCTIONEER, Header, PROTOCOL_VERSION, RunSecret};
use rata_proto::protocol::{Auctioneer, AuctioneerConfig, Robot, RobotExit};
use rata_solvers::greedy;
use rata_solvers::scenario;
use std::time::{Duration, Instant};

const RUN: u64 = 42;

fn secret() -> RunSecret {
    RunSecret::from_bytes([9; 32])
}

struct Swarm {
    auctioneer: Auctioneer,
    robots: Vec<Robot>,
    /// Robots that register but never bid.
    mute: Vec<u32>,
    /// A robot whose first Start is lost on the way.
    lose_start: Option<u32>,
    /// Starts each robot received.
    starts: Vec<usize>,
    /// Robots whose acknowledgements of the final allocation never arrive (frozen then).
    mute_acks: Vec<u32>,
    /// At each of the next this many final allocations, the first assigned robot not yet
    /// muted is frozen (its acknowledgements muted).
    freeze_at_final: u32,
    /// Final allocations sent (resends to late robots included).
    finals: usize,
    now: Instant,
}

impl Swarm {
    fn new(mute: Vec<u32>, stages: Stages) -> Self {
        Self::of(scenario::emergency_response(), mute, stages)
    }

    fn of(sc: rata_proto::model::Scenario, mute: Vec<u32>, stages: Stages) -> Self {
        let now = Instant::now();
        let cfg = SwarmConfig {
            transport: TransportKind::Channels,
            bid_timeout: Duration::from_millis(500),
            register_timeout: Duration::from_secs(5),
            ..SwarmConfig::new(sc.clone(), RUN)
        };
        let species = swarm::species_of(&sc);
        let mut acfg = AuctioneerConfig::new(RUN, secret());
        acfg.bid_timeout = cfg.bid_timeout;
        acfg.register_timeout = cfg.register_timeout;
        acfg.stages = stages;
        let robots: Vec<Robot> = species
            .iter()
            .enumerate()
            .map(|(i, &s)| swarm::new_robot(&cfg, i as u32, s, &secret(), now))
            .collect();
        Swarm {
            auctioneer: Auctioneer::new(&sc, species, acfg, now),
            starts: vec![0; robots.len()],
            robots,
            mute,
            lose_start: None,
            mute_acks: Vec::new(),
            freeze_at_final: 0,
            finals: 0,
            now,
        }
    }

    /// Delivers everything queued, both ways, until quiet.
    fn pump(&mut self) {
        loop {
            let mut moved = false;
            while let Some((m, _)) = self.auctioneer.poll_transmit() {
                let bytes = m.to_bytes();
                let is_start = matches!(m.message, Announcement::Start { .. });
                if let Announcement::Final { slots, .. } = &m.message {
                    self.finals += 1;
                    let (n, tasks) = (self.starts.len(), 2);
                    let slots = slots.decode(n, tasks).unwrap();
                    let first = (0..slots.len() as u32).find(|i| {
                        slots[*i as usize].task().is_some() && !self.mute_acks.contains(i)
                    });
                    if let (Some(i), true) = (first, self.freeze_at_final > 0) {
                        self.freeze_at_final -= 1;
                        self.mute_acks.push(i);
                    }
                }
                for (k, r) in self.robots.iter_mut().enumerate() {
                    if is_start {
                        if self.lose_start == Some(r.id()) {
                            self.lose_start = None;
                            continue;
                        }
                        self.starts[k] += 1;
                    }
                    r.handle_bytes(self.now, &bytes);
                }
                moved = true;
            }
            for r in &mut self.robots {
                while let Some(m) = r.poll_transmit() {
                    let silenced = (self.mute.contains(&r.id())
                        && matches!(m.message, Report::Bid { .. }))
                        || (self.mute_acks.contains(&r.id())
                            && matches!(m.message, Report::Ack { .. }));
                    if !silenced {
                        self.auctioneer.handle_bytes(self.now, &m.to_bytes());
                    }
                    moved = true;
                }
            }
            if !moved {
                return;
            }
        }
    }

    /// Lets `by` pass in 50 ms steps, as a driver's polling would.
    fn advance(&mut self, by: Duration) {
        let end = self.now + by;
        while self.now < end {
            self.now = (self.now + Duration::from_millis(50)).min(end);
            self.auctioneer.handle_timeout(self.now);
            for r in &mut self.robots {
                r.handle_timeout(self.now);
            }
            self.pump();
        }
    }

    /// A report from robot `robot`, signed with `key_of`'s key.
    fn report_as(&mut self, robot: u32, key_of: u32, report: Report) {
        let header = Header {
            version: PROTOCOL_VERSION,
            run: RUN,
            sender: robot,
        };
        let bytes = wire::encode(&report, header, &secret().robot(key_of));
        self.auctioneer.handle_bytes(self.now, &bytes);
    }
}

/// An announcement signed as the auctioneer.
fn announce(a: &Announcement) -> Vec<u8> {
    let header = Header {
        version: PROTOCOL_VERSION,
        run: RUN,
        sender: AUCTIONEER,
    };
    wire::encode(a, header, &secret().announcements())
}

fn prior_belief(species: u16) -> Belief {
    let sc = scenario::emergency_response();
    let sp = &sc.species[species as usize];
    Belief {
        species,
        mean: sp.mean.clone(),
        variance: sp.variance.clone(),
    }
}

#[test]
fn a_full_auction_in_memory_matches_greedy() {
    let mut s = Swarm::new(vec![], Stages::ALL);
    s.pump();
    assert!(s.auctioneer.is_done());
    let out = s.auctioneer.outcome();
    let sc = scenario::emergency_response();
    assert_eq!(
        greedy::to_assignment(&out.roster, &out.slots).rows(),
        vec![vec![6, 1], vec![0, 8]]
    );
    assert!(out.dropped.is_empty());
    assert!(out.true_traits.iter().all(Option::is_some));
    assert_eq!(out.rejected.total(), 0);
    assert_eq!(
        greedy::solve(&sc, greedy::Stages::ALL).rows(),
        vec![vec![6, 1], vec![0, 8]]
    );
    for r in &s.robots {
        assert!(
            matches!(r.exit(), Some(RobotExit::Finished { .. })),
            "{:?}",
            r.exit()
        );
    }
    // One start each: nothing is resent to robots that merely take their time.
    assert_eq!(s.starts, vec![1; 15]);
}

#[test]
fn a_silent_bidder_is_dropped_after_the_bid_timeout_and_the_auction_completes() {
    // Robot 0 is the first species-1 bidder of the first round; it never answers.
    let mut s = Swarm::new(vec![0], Stages::ALL);
    s.pump();
    assert!(!s.auctioneer.is_done(), "waits for robot 0");
    s.advance(Duration::from_millis(450));
    assert!(!s.auctioneer.is_done(), "not before the timeout");
    s.advance(Duration::from_millis(100));
    s.advance(Duration::from_millis(600));
    assert!(s.auctioneer.is_done());
    let out = s.auctioneer.outcome();
    assert_eq!(out.slots[0], Slot::Gone);
    assert_eq!(out.dropped.len(), 1);
    assert_eq!(out.dropped[0].robot, 0);
    assert!(
        out.dropped[0].reason.contains("no bid within 500 ms"),
        "{}",
        out.dropped[0].reason
    );
    assert_eq!(s.robots[0].exit(), Some(&RobotExit::Dropped));
    // The other 14 robots were allocated as greedy allocates them.
    let central = greedy::run_rounds(
        &out.roster,
        out.slots
            .iter()
            .map(|&x| {
                if x == Slot::Gone {
                    Slot::Gone
                } else {
                    Slot::Out
                }
            })
            .collect(),
        greedy::Stages::ALL,
        &rata_solvers::Cancel::never(),
    )
    .unwrap();
    assert_eq!(central.slots, out.slots);
}

#[test]
fn a_robot_that_missed_the_start_asks_again_and_bids() {
    // Robot 0 bids first (lowest id of species 1); it never sees the first Start.
    let mut s = Swarm::new(vec![], Stages::ALL);
    s.lose_start = Some(0);
    s.pump();
    assert!(
        !s.auctioneer.auction_started(),
        "waits for robot 0's confirmation"
    );
    // Its registration repeats after a second; the auctioneer sends it the start again.
    s.advance(Duration::from_millis(1100));
    assert!(s.auctioneer.is_done());
    let out = s.auctioneer.outcome();
    assert!(out.dropped.is_empty(), "{:?}", out.dropped);
    assert_eq!(
        greedy::to_assignment(&out.roster, &out.slots).rows(),
        vec![vec![6, 1], vec![0, 8]]
    );
    assert!(
        s.robots
            .iter()
            .all(|r| matches!(r.exit(), Some(RobotExit::Finished { .. })))
    );
}

#[test]
fn robots_never_give_up_on_a_silent_auctioneer_only_on_a_gone_one() {
    let mut s = Swarm::new(vec![], Stages::ALL);
    let mut r = s.robots.remove(0);
    let t0 = s.now;
    assert!(r.poll_transmit().is_some(), "registers at once");
    // A live auctioneer may be busy (or waiting for 2000 others): a minute of silence is
    // no reason to leave.
    for k in 1..=60 {
        r.handle_timeout(t0 + Duration::from_secs(k));
    }
    assert!(r.exit().is_none());
    // Repeats back off: after 1 s, 2, 4, then every 8 s (at 1, 3, 7, 15, ..., 55 s).
    let mut repeats = 0;
    while r.poll_transmit().is_some() {
        repeats += 1;
    }
    assert_eq!(repeats, 9, "registrations repeated in a minute");
    r.auctioneer_lost();
    assert_eq!(r.exit(), Some(&RobotExit::AuctioneerLost));
}

#[test]
fn robots_count_and_ignore_malformed_foreign_and_forged_announcements() {
    let mut s = Swarm::new(vec![], Stages::ALL);
    let mut r = s.robots.remove(0);
    let header = |version, run| Header {
        version,
        run,
        sender: AUCTIONEER,
    };
    let stop = Announcement::Stop {
        reason: "forged".into(),
    };
    let key = secret().announcements();
    let foreign = wire::encode(&stop, header(PROTOCOL_VERSION, RUN + 1), &key);
    let future = wire::encode(&stop, header(PROTOCOL_VERSION + 1, RUN), &key);
    let forged = wire::encode(&stop, header(PROTOCOL_VERSION, RUN), &secret().robot(0));
    let mut flipped = announce(&stop);
    let last = flipped.len() - 1;
    flipped[last] ^= 1;
    for bytes in [&[1u8, 2, 3][..], &[], &foreign, &future, &forged, &flipped] {
        r.handle_bytes(s.now, bytes);
    }
    assert_eq!(r.rejected, 6);
    assert!(
        r.exit().is_none(),
        "garbage neither stops nor confuses a robot"
    );
    // A signed start whose tasks have requirements of different lengths: refused by shape,
    // not a panic.
    let sc = scenario::emergency_response();
    let roster = rata_proto::coalition::Roster::prior(&sc);
    let json = serde_json::to_string(&roster).unwrap();
    assert!(json.contains("[11.0,0.0]"));
    let ragged: Result<rata_proto::coalition::Roster, _> =
        serde_json::from_str(&json.replacen("[11.0,0.0]", "[11.0]", 1));
    assert!(ragged.is_err());
    // A round whose slots name a task that does not exist.
    let good = announce(&Announcement::Start {
        roster: roster.clone(),
    });
    r.handle_bytes(s.now, &good);
    assert!(r.exit().is_none());
    let mut bad_slots = vec![Slot::Out; 15];
    bad_slots[3] = Slot::Task(7);
    let round = announce(&Announcement::Round {
        round: 1,
        asked: Bidders::new(&[0], 15),
        lanes: vec![LaneBoard {
            lane: 0,
            phase: Phase::Growth,
            bidders: Bidders::new(&[0], 15),
            slots: Slots::encode(&bad_slots),
        }],
    });
    r.handle_bytes(s.now, &round);
    assert_eq!(r.rejected, 7);
    assert!(r.exit().is_none());
    // A signed stop is obeyed.
    r.handle_bytes(s.now, &announce(&stop));
    assert_eq!(r.exit(), Some(&RobotExit::Stopped("forged".into())));
}

#[test]
fn a_registration_timeout_starts_without_the_missing_robots() {
    let mut s = Swarm::new(vec![], Stages::ALL);
    // Robot 14 never comes up at all.
    let absent = s.robots.pop().unwrap();
    assert_eq!(absent.id(), 14);
    s.pump();
    assert!(!s.auctioneer.auction_started());
    s.advance(Duration::from_millis(4900));
    assert!(!s.auctioneer.auction_started());
    s.advance(Duration::from_secs(1));
    assert!(s.auctioneer.is_done());
    let out = s.auctioneer.outcome();
    assert_eq!(out.slots[14], Slot::Gone);
    assert_eq!(out.dropped.len(), 1);
    assert_eq!(out.dropped[0].reason, "did not register within 5 s");
    assert!(
        s.robots
            .iter()
            .all(|r| matches!(r.exit(), Some(RobotExit::Finished { .. })))
    );
}

#[test]
fn a_robot_lost_during_registration_is_dropped_once_and_the_auction_starts_at_once() {
    let mut s = Swarm::new(vec![], Stages::ALL);
    let gone = s.robots.pop().unwrap();
    s.pump();
    assert!(!s.auctioneer.auction_started(), "waits for robot 14");
    s.auctioneer
        .robot_lost(s.now, gone.id(), "robot process exited (signal 9)");
    s.pump();
    assert!(
        s.auctioneer.is_done(),
        "no wait for the registration timeout"
    );
    s.advance(Duration::from_secs(6));
    let out = s.auctioneer.outcome();
    assert_eq!(out.dropped.len(), 1, "{:?}", out.dropped);
    assert_eq!(out.dropped[0].robot, 14);
    assert_eq!(out.registered, 14);
}

#[test]
fn only_a_robots_own_key_registers_it_and_nobody_locks_it_out() {
    let mut s = Swarm::new(vec![], Stages::ALL);
    let mut lying = prior_belief(0);
    lying.mean = vec![1e6, 1e6];
    // Another process claims robot 0 with robot 1's key, then with no key it has.
    s.report_as(
        0,
        1,
        Report::Register {
            belief: lying.clone(),
        },
    );
    let header = Header {
        version: PROTOCOL_VERSION,
        run: RUN,
        sender: 0,
    };
    let forged = wire::encode(
        &Report::Register { belief: lying },
        header,
        &RunSecret::from_bytes([1; 32]).robot(0),
    );
    s.auctioneer.handle_bytes(s.now, &forged);
    assert_eq!(s.auctioneer.outcome().rejected.unauthenticated, 2);
    // The real robot 0 registers as it always would, and the auction is the usual one.
    s.pump();
    assert!(s.auctioneer.is_done());
    let out = s.auctioneer.outcome();
    assert!(out.dropped.is_empty());
    assert_eq!(*out.roster.belief(0), prior_belief(0));
    assert_eq!(
        greedy::to_assignment(&out.roster, &out.slots).rows(),
        vec![vec![6, 1], vec![0, 8]]
    );
}

#[test]
fn a_registration_of_the_wrong_shape_or_species_is_invalid() {
    let mut s = Swarm::new(vec![], Stages::ALL);
    let wrong_species = prior_belief(1);
    s.report_as(
        0,
        0,
        Report::Register {
            belief: wrong_species,
        },
    );
    let mut short = prior_belief(0);
    short.mean.pop();
    s.report_as(0, 0, Report::Register { belief: short });
    let mut huge = prior_belief(0);
    huge.variance[0] = 1e300;
    s.report_as(0, 0, Report::Register { belief: huge });
    let mut nan = prior_belief(0);
    nan.mean[1] = f64::NAN;
    s.report_as(0, 0, Report::Register { belief: nan });
    let r = s.auctioneer.outcome().rejected;
    assert_eq!((r.invalid, r.non_finite), (3, 1), "{r:?}");
    assert_eq!(s.auctioneer.registered(), 0);
}

#[test]
fn repeated_registrations_after_the_start_resend_it_at_most_every_quarter_second() {
    let mut s = Swarm::new(vec![0], Stages::ALL);
    s.pump();
    assert!(s.auctioneer.auction_started());
    let before = s.auctioneer.outcome().messages_sent;
    for _ in 0..10 {
        s.report_as(
            3,
            3,
            Report::Register {
                belief: prior_belief(0),
            },
        );
    }
    let mut starts = 0;
    while let Some((m, _)) = s.auctioneer.poll_transmit() {
        starts += usize::from(matches!(m.message, Announcement::Start { .. }));
    }
    assert_eq!(starts, 1, "ten repeats, one start");
    assert_eq!(s.auctioneer.outcome().messages_sent, before + 1);
    assert_eq!(s.auctioneer.outcome().ignored.repeats, 10);
    s.now += Duration::from_millis(300);
    s.report_as(
        3,
        3,
        Report::Register {
            belief: prior_belief(0),
        },
    );
    assert!(matches!(
        s.auctioneer.poll_transmit().map(|(m, _)| m.message),
        Some(Announcement::Start { .. })
    ));
}

#[test]
fn bids_outside_their_phase_or_stages_are_invalid() {
    // Growth-only auction: robot 0 is asked in round 1 (growth).
    let mut s = Swarm::new(vec![0], Stages::GROWTH);
    s.pump();
    assert!(s.auctioneer.auction_started());
    let swap = Bid {
        robot: 0,
        action: Action::SwapWith(7),
        count: 1,
        value: vec![-1.0, -1.0],
    };
    let leave = Bid {
        robot: 0,
        action: Action::MoveTo(Slot::Out),
        count: 1,
        value: vec![-1.0, -1.0],
    };
    // Groups the board does not have (more robots than the swarm, and none), each claiming
    // the value the arithmetic gives for that many robots: only the check that the group
    // exists refuses them (applied, the award would find no such robots).
    let roster = rata_proto::coalition::Roster::prior(&scenario::emergency_response());
    let board = rata_proto::coalition::Board::compute(&roster, vec![Slot::Out; 15]);
    let join_as = |robot: u32, count| {
        let action = Action::MoveTo(Slot::Task(0));
        let change = rata_proto::bidding::change_of(&roster, &board, robot as usize, action, count);
        Bid {
            robot,
            action,
            count,
            value: change.leximin(&board),
        }
    };
    let join = |count| join_as(0, count);
    let join_of = |robot| join_as(robot, 1);
    for bid in [swap, leave, join(1000), join(0)] {
        s.report_as(
            0,
            0,
            Report::Bid {
                round: 1,
                lanes: vec![vec![bid]],
                compute_us: 1,
            },
        );
    }
    // A right action with a value the board does not give.
    let wrong_value = Bid {
        robot: 0,
        action: Action::MoveTo(Slot::Task(0)),
        count: 1,
        value: vec![-0.5, -0.25],
    };
    s.report_as(
        0,
        0,
        Report::Bid {
            round: 1,
            lanes: vec![vec![wrong_value]],
            compute_us: 1,
        },
    );
    // A bid for robot 6 (species 2: not robot 0's class, whose bids robot 6 computes), as
    // the board values it; and a list for a lane robot 0 is not asked in.
    let for_another = join_of(6);
    for lanes in [vec![vec![for_another]], vec![vec![], vec![]]] {
        s.report_as(
            0,
            0,
            Report::Bid {
                round: 1,
                lanes,
                compute_us: 1,
            },
        );
    }
    // Another round, a robot not asked (robot 10: robot 6 computes species 2's bids), a NaN.
    s.report_as(
        0,
        0,
        Report::Bid {
            round: 9,
            lanes: vec![],
            compute_us: 1,
        },
    );
    s.report_as(
        10,
        10,
        Report::Bid {
            round: 1,
            lanes: vec![],
            compute_us: 1,
        },
    );
    let nan = Bid {
        robot: 0,
        action: Action::MoveTo(Slot::Task(0)),
        count: 1,
        value: vec![f64::NAN, 0.0],
    };
    s.report_as(
        0,
        0,
        Report::Bid {
            round: 1,
            lanes: vec![vec![nan]],
            compute_us: 1,
        },
    );
    let r = s.auctioneer.outcome().rejected;
    assert_eq!(
        (r.invalid, r.wrong_round, r.unexpected, r.non_finite),
        (7, 1, 1, 1),
        "{r:?}"
    );
}

#[test]
fn answers_after_the_end_are_ignored_not_rejected() {
    let mut s = Swarm::new(vec![], Stages::ALL);
    s.pump();
    assert!(s.auctioneer.is_done());
    for _ in 0..3 {
        s.report_as(
            2,
            2,
            Report::Ack {
                round: 99,
                true_traits: vec![1.0, 1.0],
            },
        );
    }
    let out = s.auctioneer.outcome();
    assert_eq!(out.rejected.total(), 0);
    assert_eq!(out.ignored.after_end, 3);
}

#[test]
fn a_stopped_auction_tells_every_robot_to_stop() {
    let mut s = Swarm::new(vec![0], Stages::ALL);
    s.pump();
    s.auctioneer.stop(s.now, "interrupted");
    s.pump();
    let out = s.auctioneer.outcome();
    assert_eq!(out.stopped.as_deref(), Some("interrupted"));
    assert!(
        s.robots
            .iter()
            .all(|r| r.exit() == Some(&RobotExit::Stopped("interrupted".into())))
    );
}

/// Found by AFL++: a round naming a bidder past the swarm made a robot index out of bounds
/// (its swap partners are the round's bidders).
#[test]
fn a_round_whose_bidders_are_not_robots_of_the_swarm_is_refused() {
    let mut s = Swarm::new(vec![], Stages::ALL);
    let mut r = s.robots.remove(0);
    let sc = scenario::emergency_response();
    let roster = rata_proto::coalition::Roster::prior(&sc);
    r.handle_bytes(s.now, &announce(&Announcement::Start { roster }));
    while r.poll_transmit().is_some() {}
    let mut slots = vec![Slot::Task(0); 15];
    slots[14] = Slot::Out;
    let lane = |lane, bidders| LaneBoard {
        lane,
        phase: Phase::Exchange { swaps: true },
        bidders,
        slots: Slots::encode(&slots),
    };
    let good = || Bidders::List(vec![0, 3]);
    for (asked, lanes) in [
        (Bidders::List(vec![0, 15]), vec![lane(0, good())]),
        (good(), vec![lane(0, Bidders::List(vec![0, 69]))]),
        (good(), vec![lane(0, Bidders::List(vec![3, 0]))]),
        (good(), vec![lane(0, Bidders::Bits(vec![0b1, 0b1000_0000]))]),
        // Lanes out of order, and a lane past the most a round carries.
        (good(), vec![lane(1, good()), lane(0, good())]),
        (good(), vec![lane(MAX_LANES as u8, good())]),
    ] {
        r.handle_bytes(
            s.now,
            &announce(&Announcement::Round {
                round: 1,
                asked,
                lanes,
            }),
        );
    }
    assert_eq!(r.rejected, 6);
    assert!(r.poll_transmit().is_none(), "no bid on a round refused");
    assert!(r.exit().is_none());
}

#[test]
fn a_resent_start_is_authenticated_not_decoded_nor_answered() {
    let mut s = Swarm::new(vec![], Stages::ALL);
    let mut r = s.robots.remove(0);
    let roster = rata_proto::coalition::Roster::prior(&scenario::emergency_response());
    let start = announce(&Announcement::Start { roster });
    let reports = |r: &mut Robot| {
        std::iter::from_fn(|| r.poll_transmit().map(|m| m.message)).collect::<Vec<_>>()
    };
    r.handle_bytes(s.now, &start);
    assert!(matches!(reports(&mut r).last(), Some(Report::Ready)));
    // Resent for a robot that missed it: we confirmed already, and a thousand robots
    // confirming again would answer one request with a thousand reports.
    r.handle_bytes(s.now, &start);
    assert_eq!((reports(&mut r), r.rejected), (vec![], 0));
    // A run has one roster and we hold it: a resent start is authenticated, not decoded
    // again (at 1000 robots with their own beliefs, decoding it cost every woken robot a
    // millisecond). A signed frame of the start's variant and any body is taken as it.
    let header = Header {
        version: PROTOCOL_VERSION,
        run: RUN,
        sender: AUCTIONEER,
    };
    let other_body = wire::encode(&(0u8, 1u8, 2u8), header, &secret().announcements());
    r.handle_bytes(s.now, &other_body);
    assert_eq!((reports(&mut r), r.rejected), (vec![], 0));
    let forged = wire::encode(&(0u8, 1u8, 2u8), header, &secret().robot(0));
    r.handle_bytes(s.now, &forged);
    assert_eq!((reports(&mut r), r.rejected), (vec![], 1));
    assert!(r.exit().is_none());
}

/// The allocation a local search reaches from `start` (the auction's repair, centrally).
fn searched_from(
    out: &rata_proto::protocol::Outcome,
    start: Vec<Slot>,
    stages: Stages,
) -> Vec<Slot> {
    greedy::run_rounds(&out.roster, start, stages, &rata_solvers::Cancel::never())
        .unwrap()
        .slots
}

/// The undisturbed auction's outcome, and the same auction with the first assigned robot
/// frozen at the final allocation (its acknowledgement never arrives), run until it waits.
fn frozen_at_the_final() -> (rata_proto::protocol::Outcome, Swarm) {
    let mut plain = Swarm::new(vec![], Stages::ALL);
    plain.pump();
    let mut s = Swarm::new(vec![], Stages::ALL);
    s.freeze_at_final = 1;
    s.pump();
    (plain.auctioneer.outcome(), s)
}

#[test]
fn an_assigned_robot_that_never_confirms_the_final_allocation_is_dropped_and_it_is_repaired() {
    let (before, mut s) = frozen_at_the_final();
    assert!(!s.auctioneer.is_done(), "waits for the frozen robot");
    let frozen = s.mute_acks[0] as usize;
    assert_eq!(before.slots[frozen].task(), Some(0));
    s.advance(Duration::from_millis(450));
    assert!(!s.auctioneer.is_done(), "not before the timeout");
    s.advance(Duration::from_millis(100));
    assert!(s.auctioneer.is_done());
    let out = s.auctioneer.outcome();
    assert_eq!(out.dropped.len(), 1);
    assert_eq!(
        out.dropped[0].reason,
        "did not acknowledge the final allocation within 500 ms"
    );
    // The repair is the local search from the first final allocation without the robot.
    let mut start = before.slots.clone();
    start[frozen] = Slot::Gone;
    assert_eq!(out.slots, searched_from(&out, start, Stages::ALL));
    assert_eq!(out.slots[frozen], Slot::Gone);
    assert_eq!(s.finals, 2);
    assert!(out.rounds > before.rounds, "the repair ran rounds");
    // Every robot in the allocation confirmed it; the frozen one is in none.
    for (i, slot) in out.slots.iter().enumerate() {
        assert_eq!(
            out.true_traits[i].is_some(),
            *slot != Slot::Gone,
            "robot {i}"
        );
    }
    for (i, r) in s.robots.iter().enumerate() {
        if i != frozen {
            assert!(matches!(r.exit(), Some(RobotExit::Finished { .. })), "{i}");
        }
    }
}

#[test]
fn an_unassigned_robot_that_never_confirms_is_dropped_without_a_repair() {
    // A robot that brings nothing but variance to covered tasks stays out of them.
    let mut sc = scenario::emergency_response();
    let mut idle = sc.species[0].clone();
    idle.name = "idle".into();
    idle.count = 1;
    idle.mean.iter_mut().for_each(|m| *m = 0.0);
    idle.variance.iter_mut().for_each(|v| *v = 50.0);
    sc.species.push(idle);
    let mut plain = Swarm::of(sc.clone(), vec![], Stages::ALL);
    plain.pump();
    let before = plain.auctioneer.outcome();
    assert_eq!(before.slots[15], Slot::Out);
    let idle = 15;
    let mut s = Swarm::of(sc, vec![], Stages::ALL);
    s.mute_acks = vec![idle];
    s.pump();
    s.advance(Duration::from_millis(550));
    assert!(s.auctioneer.is_done());
    let out = s.auctioneer.outcome();
    let mut want = before.slots.clone();
    want[idle as usize] = Slot::Gone;
    assert_eq!(out.slots, want);
    assert_eq!((out.rounds, s.finals), (before.rounds, 1));
}

#[test]
fn repairs_stop_after_three_and_the_last_allocation_counts_only_robots_that_confirmed_it() {
    use rata_proto::protocol::auctioneer::MAX_REPAIRS;
    for stages in [Stages::ALL, Stages::RESTARTS] {
        let mut s = Swarm::new(vec![], stages);
        s.freeze_at_final = MAX_REPAIRS + 1;
        s.pump();
        s.advance(Duration::from_secs(5));
        assert!(s.auctioneer.is_done(), "{stages:?}");
        let out = s.auctioneer.outcome();
        assert_eq!(s.finals, MAX_REPAIRS as usize + 1, "{stages:?}");
        assert_eq!(out.dropped.len(), MAX_REPAIRS as usize + 1);
        let gone: Vec<u32> = (0..out.slots.len() as u32)
            .filter(|&i| out.slots[i as usize] == Slot::Gone)
            .collect();
        let mut frozen = s.mute_acks.clone();
        frozen.sort_unstable();
        assert_eq!(gone, frozen);
        for (i, slot) in out.slots.iter().enumerate() {
            assert_eq!(
                out.true_traits[i].is_some(),
                *slot != Slot::Gone,
                "robot {i}"
            );
        }
    }
}

#[test]
fn a_robot_lost_before_confirming_leaves_the_allocation_at_once_and_it_is_repaired() {
    let (before, mut s) = frozen_at_the_final();
    let lost = s.mute_acks[0];
    s.auctioneer
        .robot_lost(s.now, lost, "robot process exited (signal: 9 (SIGKILL))");
    s.pump();
    assert!(s.auctioneer.is_done(), "no timeout needed");
    let out = s.auctioneer.outcome();
    let mut start = before.slots.clone();
    start[lost as usize] = Slot::Gone;
    assert_eq!(out.slots, searched_from(&out, start, Stages::ALL));
    assert_eq!(s.finals, 2);
}

/// What the protocol core may not name outside its unit tests: any way of doing I/O or
/// starting work of its own. (The drivers are out of its reach: rata-proto does not depend
/// on rata-core, iceoryx2 or zenoh, which the next test checks.)
const NOT_IN_THE_CORE: [&str; 5] = [
    "std::fs",
    "std::net",
    "std::process",
    "std::thread",
    "std::io",
];

#[test]
fn the_protocol_core_does_no_io_and_reads_the_clock_once() {
    let src = rata_tests::repo().join("shared/proto/src");
    let files = rata_tests::rust_files(&src);
    assert!(files.len() >= 14, "{files:?}");
    let mut clock_reads = Vec::new();
    for file in &files {
        let text = std::fs::read_to_string(file).unwrap();
        let name = file.strip_prefix(&src).unwrap().display().to_string();
        // Unit tests sit at the end of a module and may use anything.
        let code = text.split("#[cfg(test)]").next().unwrap();
        for (n, line) in code.lines().enumerate() {
            let line = line.split("//").next().unwrap();
            for forbidden in NOT_IN_THE_CORE {
                assert!(!line.contains(forbidden), "{name}:{}: {forbidden}", n + 1);
            }
            if line.contains("Instant::now") || line.contains("SystemTime") {
                clock_reads.push(format!("{name}:{}", n + 1));
            }
        }
    }
    // The robot times its own bid computation: a measurement it reports, not a decision.
    assert_eq!(clock_reads.len(), 1, "{clock_reads:?}");
    assert!(
        clock_reads[0].starts_with("protocol/robot.rs:"),
        "{clock_reads:?}"
    );
}

#[test]
fn the_protocol_core_depends_on_no_transport_and_no_driver() {
    let deps = rata_tests::dependencies("shared/proto");
    for name in [
        "rata-core",
        "rata-solvers",
        "iceoryx2",
        "zenoh",
        "crossbeam",
        "libc",
    ] {
        assert!(
            !deps.iter().any(|d| d.starts_with(name)),
            "rata-proto depends on {name}"
        );
    }
    let has = |name: &str| deps.iter().any(|d| d == name);
    assert!(has("bincode") && has("serde"), "{deps:?}");
}
