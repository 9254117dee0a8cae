//! The protocol's state machines driven by hand, with time under the test's control: the
//! sans-IO split makes timeouts and faults exact and instant to test.

use rata_core::coalition::Slot;
use rata_core::protocol::codec;
use rata_core::protocol::messages::{Announcement, Envelope, PROTOCOL_VERSION, Report};
use rata_core::protocol::{Auctioneer, AuctioneerConfig, Robot, RobotExit};
use rata_core::scenario;
use rata_core::solvers::greedy;
use rata_core::swarm::{self, SwarmConfig, TransportKind};
use std::time::{Duration, Instant};

struct Swarm {
    auctioneer: Auctioneer,
    robots: Vec<Robot>,
    /// Robots that register but never bid.
    mute: Vec<u32>,
    /// A robot whose first Start is lost on the way (its buffer overflowed).
    lose_start: Option<u32>,
    now: Instant,
}

impl Swarm {
    fn new(mute: Vec<u32>) -> Self {
        let sc = scenario::emergency_response();
        let now = Instant::now();
        let cfg = SwarmConfig {
            transport: TransportKind::Channels,
            bid_timeout: Duration::from_millis(500),
            register_timeout: Duration::from_secs(5),
            ..SwarmConfig::new(sc.clone(), 42)
        };
        let species = swarm::species_of(&sc);
        let mut acfg = AuctioneerConfig::new(42);
        acfg.bid_timeout = cfg.bid_timeout;
        acfg.register_timeout = cfg.register_timeout;
        let robots = species
            .iter()
            .enumerate()
            .map(|(i, &s)| swarm::new_robot(&cfg, i as u32, s, now))
            .collect();
        Swarm {
            auctioneer: Auctioneer::new(&sc, species, acfg, now),
            robots,
            mute,
            lose_start: None,
            now,
        }
    }

    /// Delivers everything queued, both ways, until quiet.
    fn pump(&mut self) {
        loop {
            let mut moved = false;
            while let Some((m, _)) = self.auctioneer.poll_transmit(self.now) {
                let bytes = codec::encode(&m);
                let is_start = matches!(m.body, Announcement::Start { .. });
                for r in &mut self.robots {
                    if is_start && self.lose_start == Some(r.id()) {
                        self.lose_start = None;
                        continue;
                    }
                    r.handle_bytes(self.now, &bytes);
                }
                moved = true;
            }
            for r in &mut self.robots {
                while let Some(m) = r.poll_transmit() {
                    let silenced =
                        self.mute.contains(&r.id()) && matches!(m.body, Report::Bid { .. });
                    if !silenced {
                        self.auctioneer.handle_bytes(self.now, &codec::encode(&m));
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
}

#[test]
fn a_full_auction_in_memory_matches_greedy() {
    let mut s = Swarm::new(vec![]);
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
}

#[test]
fn a_silent_bidder_is_dropped_after_the_bid_timeout_and_the_auction_completes() {
    // Robot 0 is the first species-1 bidder of the first round; it never answers.
    let mut s = Swarm::new(vec![0]);
    s.pump();
    assert!(!s.auctioneer.is_done(), "waits for robot 0");
    s.advance(Duration::from_millis(499));
    assert!(!s.auctioneer.is_done(), "not before the timeout");
    s.advance(Duration::from_millis(2));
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
    );
    assert_eq!(central.slots, out.slots);
}

#[test]
fn a_robot_that_missed_the_start_resyncs_and_bids() {
    // Robot 0 bids first (lowest id of species 1); it never sees the first Start.
    let mut s = Swarm::new(vec![]);
    s.lose_start = Some(0);
    s.pump();
    s.advance(Duration::from_millis(100));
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
fn robots_exit_when_the_auctioneer_falls_silent_or_never_speaks() {
    let mut s = Swarm::new(vec![]);
    // Registrations go out but the auctioneer never hears them: it is "dead".
    let mut r = s.robots.remove(0);
    let t0 = s.now;
    assert!(r.poll_transmit().is_some());
    r.handle_timeout(t0 + Duration::from_secs(4));
    assert!(r.exit().is_none(), "waits up to the join timeout");
    r.handle_timeout(t0 + Duration::from_secs(5));
    assert_eq!(r.exit(), Some(&RobotExit::AuctioneerLost));
    // After a first word, 1.5 s of silence is enough.
    let mut r = s.robots.remove(0);
    let hb = codec::encode(&Envelope {
        version: PROTOCOL_VERSION,
        run: 42,
        body: Announcement::Heartbeat {
            registered: Vec::new(),
        },
    });
    r.handle_bytes(t0, &hb);
    r.handle_timeout(t0 + Duration::from_millis(1400));
    assert!(r.exit().is_none());
    r.handle_timeout(t0 + Duration::from_millis(1501));
    assert_eq!(r.exit(), Some(&RobotExit::AuctioneerLost));
}

#[test]
fn robots_count_and_ignore_malformed_and_foreign_announcements() {
    let mut s = Swarm::new(vec![]);
    let mut r = s.robots.remove(0);
    let foreign = codec::encode(&Envelope {
        version: PROTOCOL_VERSION,
        run: 41,
        body: Announcement::Dismiss,
    });
    let future = codec::encode(&Envelope {
        version: PROTOCOL_VERSION + 1,
        run: 42,
        body: Announcement::Dismiss,
    });
    for bytes in [&[1u8, 2, 3][..], &[], &foreign, &future] {
        r.handle_bytes(s.now, bytes);
    }
    assert_eq!(r.rejected, 4);
    assert!(
        r.exit().is_none(),
        "garbage neither stops nor confuses a robot"
    );
}

#[test]
fn a_registration_timeout_starts_without_the_missing_robots() {
    let mut s = Swarm::new(vec![]);
    // Robot 14 never comes up at all.
    let absent = s.robots.pop().unwrap();
    assert_eq!(absent.id(), 14);
    s.pump();
    assert!(!s.auctioneer.auction_started());
    s.advance(Duration::from_secs(5));
    s.advance(Duration::from_secs(1));
    assert!(s.auctioneer.is_done());
    let out = s.auctioneer.outcome();
    assert_eq!(out.slots[14], Slot::Gone);
    assert!(
        out.dropped[0].reason.contains("did not register"),
        "{:?}",
        out.dropped
    );
    assert!(
        s.robots
            .iter()
            .all(|r| matches!(r.exit(), Some(RobotExit::Finished { .. })))
    );
}

#[test]
fn a_robot_stops_repeating_its_registration_once_the_auctioneer_has_it() {
    use rata_core::protocol::messages::id_bits;
    let mut s = Swarm::new(vec![]);
    let t0 = s.now;
    let mut r = s.robots.remove(3);
    assert!(matches!(
        r.poll_transmit().map(|m| m.body),
        Some(Report::Register { .. })
    ));
    // Not yet in the registered set: it repeats.
    let others = codec::encode(&Envelope {
        version: PROTOCOL_VERSION,
        run: 42,
        body: Announcement::Heartbeat {
            registered: id_bits([0, 1].into_iter(), 15),
        },
    });
    r.handle_bytes(t0, &others);
    r.handle_timeout(t0 + Duration::from_millis(300));
    assert!(matches!(
        r.poll_transmit().map(|m| m.body),
        Some(Report::Register { .. })
    ));
    // In it: silence.
    let mine = codec::encode(&Envelope {
        version: PROTOCOL_VERSION,
        run: 42,
        body: Announcement::Heartbeat {
            registered: id_bits([3].into_iter(), 15),
        },
    });
    r.handle_bytes(t0 + Duration::from_millis(300), &mine);
    r.handle_timeout(t0 + Duration::from_millis(900));
    assert!(r.poll_transmit().is_none());
    assert!(r.exit().is_none());
}
