//! The auctioneer as a pure state machine (no I/O): registration, the start handshake,
//! bidding rounds, the final allocation and its acknowledgements. A driver feeds it bytes,
//! time and robots known lost, and sends what it asks to send.

use super::messages::{Announcement, Bidders, LaneBoard, MAX_REASON, Report, Slots, Wake};
use super::wire::{self, AUCTIONEER, FrameError, Header, Key, PROTOCOL_VERSION, RunSecret, Signed};
use crate::bidding::{Bid, Phase, Stages, allowed, bids_per_robot, change_of, possible};
use crate::coalition::{Belief, Board, Roster, Slot};
use crate::lanes::{LANES, LaneRound, Lanes, delegates};
use crate::model::{Scenario, VarianceModel};
use crate::restarts::{Certificate, Steering};
use hdrhistogram::Histogram;
use serde::Serialize;
use std::collections::VecDeque;
use std::time::{Duration, Instant};

mod mission;

/// How the auctioneer runs one auction.
#[derive(Clone)]
pub struct AuctioneerConfig {
    /// The run's id: frames of other runs are refused.
    pub run: u64,
    /// The run's secret: the robots' keys derive from it.
    pub secret: RunSecret,
    /// A robot that has not bid this long after a round's broadcast is dropped; also how
    /// long robots get to acknowledge the final allocation.
    pub bid_timeout: Duration,
    /// Robots not registered this long after the start are left out, and robots that have
    /// not confirmed the start this long after it went out.
    pub register_timeout: Duration,
    /// The stages the auction runs.
    pub stages: Stages,
    /// Lanes its restarts run in (1 to `lanes::MAX_LANES`; one search needs one).
    pub lanes: usize,
    /// Bidding waits, once every robot has confirmed the start, for the driver's
    /// certificate (`Auctioneer::steer`), which steers the restarts.
    pub steered: bool,
    /// A mission: once every robot has confirmed an allocation, the swarm holds (robots
    /// stay) for the driver's next event (`lose`, `release`, `revise`) or its end
    /// (`end_mission`), instead of being dismissed.
    pub mission: bool,
}

impl AuctioneerConfig {
    /// The defaults: a 1 s bid timeout, 30 s to register, restarts in `lanes::LANES` lanes.
    pub fn new(run: u64, secret: RunSecret) -> Self {
        AuctioneerConfig {
            run,
            secret,
            bid_timeout: Duration::from_millis(1000),
            register_timeout: Duration::from_secs(30),
            stages: Stages::RESTARTS,
            lanes: LANES,
            steered: false,
            mission: false,
        }
    }
}

/// Messages the auctioneer refused, by reason.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize)]
pub struct Rejected {
    /// Not a frame of this protocol, or authentic but not decodable.
    pub undecodable: u64,
    /// Another protocol version.
    pub version: u64,
    /// Another run's message.
    pub foreign_run: u64,
    /// Not signed with the key of the robot it names (forged or corrupted).
    pub unauthenticated: u64,
    /// From a robot id this run does not have, or one not (or no longer) in the auction.
    pub unregistered: u64,
    /// A bid or acknowledgement for another round.
    pub wrong_round: u64,
    /// NaN, infinite or negative where a trait value belongs, NaN or positive log-success.
    pub non_finite: u64,
    /// Well-formed but inconsistent: wrong species, lengths or range, an action the phase
    /// or the stages do not allow or the board makes impossible, a claimed value that does
    /// not match the board, a second registration with another belief.
    pub invalid: u64,
    /// A second answer in one round, or a message the current phase does not expect.
    pub unexpected: u64,
}

impl Rejected {
    /// All rejected messages.
    pub fn total(&self) -> u64 {
        self.undecodable
            + self.version
            + self.foreign_run
            + self.unauthenticated
            + self.unregistered
            + self.wrong_round
            + self.non_finite
            + self.invalid
            + self.unexpected
    }
}

/// Messages that were authentic and harmless but did nothing: repeats robots send on
/// purpose (registration, start confirmation, acknowledgement) and answers that came after
/// the run was over. Not errors, so not among the rejected.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize)]
pub struct Ignored {
    /// A registration, start confirmation or acknowledgement sent again.
    pub repeats: u64,
    /// An answer that came after the run was over.
    pub after_end: u64,
}

/// One completed round: broadcast to last bid, and the slowest robot's computation in it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RoundTiming {
    /// The round's phase (its first lane's).
    pub phase: Phase,
    /// Lanes searching in it.
    pub lanes: u32,
    /// Robots asked to bid (in any lane).
    pub bidders: u32,
    /// Awards made.
    pub awards: u32,
    /// Broadcast to its last bid (auctioneer's clock).
    pub round_us: u64,
    /// The slowest bidder's reported computation.
    pub slowest_compute_us: u64,
}

/// A robot dropped from a run, and why.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Dropped {
    /// The robot.
    pub robot: u32,
    /// Why it was dropped.
    pub reason: String,
    /// Dropped during the auction (it had joined), not before it began.
    #[serde(skip)]
    pub had_joined: bool,
}

/// Everything a run reports once the auctioneer is done.
#[derive(Debug, Clone)]
pub struct Outcome {
    /// The tasks and every robot's belief, as the start sent them.
    pub roster: Roster,
    /// The final allocation: every robot's slot.
    pub slots: Vec<Slot>,
    /// Robots that registered.
    pub registered: usize,
    /// Robots in the auction when bidding began (registered and confirmed the start), and
    /// those a mission admitted later.
    pub joined: usize,
    /// Robots asked for: all of them, but those a mission reserves to join later and has
    /// not yet asked to.
    pub expected: usize,
    /// Per robot, the true traits it reported with its acknowledgement.
    pub true_traits: Vec<Option<Vec<f64>>>,
    /// Bidding rounds, over every local search.
    pub rounds: u32,
    /// Local searches after the first (0 without restarts).
    pub restarts: u32,
    /// The stages the auction ran.
    pub stages: Stages,
    /// How a certificate steered its restarts, if one did.
    pub steering: Option<Steering>,
    /// Robots dropped, before or during the auction.
    pub dropped: Vec<Dropped>,
    /// Set when the run was stopped before its end.
    pub stopped: Option<String>,
    /// Messages refused, by reason.
    pub rejected: Rejected,
    /// Messages authentic but without effect.
    pub ignored: Ignored,
    /// Messages the auctioneer sent.
    pub messages_sent: u64,
    /// Messages it received, refused ones included.
    pub messages_received: u64,
    /// Microseconds from a round's broadcast to each bid's arrival.
    pub latency_us: Histogram<u64>,
    /// Microseconds each robot reported computing its bid.
    pub compute_us: Histogram<u64>,
    /// Every completed round: its duration and its slowest bid computation.
    pub round_timings: Vec<RoundTiming>,
    /// When the auctioneer was made.
    pub created_at: Instant,
    /// When registration closed, if it did.
    pub registered_at: Option<Instant>,
    /// When the first round went out.
    pub first_round_at: Option<Instant>,
    /// When the final allocation went out.
    pub final_at: Option<Instant>,
    /// When the auctioneer finished.
    pub done_at: Instant,
}

impl Outcome {
    /// When the auction ended: its final allocation went out, or, for an auction stopped
    /// (or left without robots) before that, the auctioneer finished. None if no round went out.
    pub fn auction_ended_at(&self) -> Option<Instant> {
        self.first_round_at?;
        Some(self.final_at.unwrap_or(self.done_at))
    }
}

enum State {
    Registering {
        deadline: Instant,
    },
    /// The start is out; waiting for every robot to confirm it has the roster. (Nothing
    /// else is sent meanwhile, so no reader's buffer can lose it; a robot that missed it
    /// anyway asks again by registering again.)
    Starting {
        deadline: Instant,
    },
    /// Every robot has confirmed the start; bidding waits for the certificate (`steer`).
    Steering,
    Bidding {
        round: u32,
        /// Each lane's part in the round.
        planned: Vec<LaneRound>,
        /// Who computes each class's bids (see `lanes::delegates`).
        delegate: Vec<u32>,
        /// Per robot asked, the lanes it computes in: bit j for `planned[j]`.
        lanes_of: Vec<u8>,
        sent_at: Instant,
        deadline: Instant,
        /// Robots asked to bid in any lane (ascending), and their answers, a list of bids
        /// per lane they were asked in: a round costs its bidders, not the swarm.
        asked: Vec<u32>,
        bids: Vec<Option<Vec<Vec<Bid>>>>,
        waiting: usize,
        /// The slowest bid computation reported so far this round (us).
        slowest: u64,
    },
    Finishing {
        round: u32,
        deadline: Instant,
        resend_at: Instant,
    },
    /// A mission's allocation is confirmed by every robot: waiting for its next event.
    Holding,
    /// A revised roster is out; waiting for every robot to confirm it, then a repair.
    Revising {
        deadline: Instant,
    },
    /// Robots were asked to leave; waiting for their goodbyes, then a repair.
    Releasing {
        waiting: Vec<u32>,
        deadline: Instant,
    },
    /// Robots that join were started: waiting for them to register, then a revision.
    Admitting {
        /// Still to register.
        waiting: Vec<u32>,
        /// Registered.
        joined: Vec<u32>,
        deadline: Instant,
    },
    Done,
}

/// The auctioneer's state machine: registration, rounds, the final and the dismissal. It
/// does no I/O: bytes go in through `handle_bytes`, frames come out of `poll_transmit`,
/// and time comes in as `now`.
pub struct Auctioneer {
    config: AuctioneerConfig,
    scenario: Scenario,
    announcements: Key,
    robot_keys: Vec<Key>,
    /// Species of each robot id.
    species_of: Vec<u16>,
    beliefs: Vec<Option<Belief>>,
    ready: Vec<bool>,
    roster: Option<Roster>,
    /// The local searches, once the roster is known.
    lanes: Option<Lanes>,
    /// The driver's certificate: None until given (with `steered`), then what it gave.
    certificate: Option<Option<Certificate>>,
    /// How it steers the searches, once applied.
    steering: Option<Steering>,
    slots: Vec<Slot>,
    acks: Vec<Option<Vec<f64>>>,
    acks_accepted: u64,
    /// Repairs run so far: local searches after a final allocation that lost a member.
    repairs: u32,
    /// The final allocation out now lost an assigned robot: repair once all have answered.
    final_lost_member: bool,
    /// The next round goes to every robot: robots that confirmed a final allocation learn
    /// it is being repaired (they skip the round unread unless asked in it), and do not
    /// leave at their dismissal grace. Not in a mission, where they hold without one.
    reopen: bool,
    /// A mission repair's stage: its warm search, or the restarts after it.
    repair_stage: Option<mission::RepairStage>,
    /// The repair's warm search is followed by restarts (an event's, with restarts in the
    /// stages), not left alone (a robot lost between events).
    repair_restarts: bool,
    /// The swarm holds a repair's warm allocation, and the situation's certificate is still
    /// to say whether restarts from it can gain (`steer_repair`).
    certificate_due: bool,
    /// Restarts run from an allocation the swarm held (see `settle_repair`).
    improving_held: bool,
    /// Robots a mission reserved to join later (the last ids).
    reserved: usize,
    /// A mission's observations so far (each robot takes each once).
    observations: u32,
    /// The allocation a mission repair started from, until it ends.
    repair_from: Option<Vec<Slot>>,
    /// A repair's warm search's allocation, while its restarts run.
    repair_warm: Option<Vec<Slot>>,
    /// When each robot's repeated registration last made us resend the start.
    start_resent: Vec<Option<Instant>>,
    state: State,
    outbox: VecDeque<(Announcement, Wake)>,
    rounds: u32,
    dropped: Vec<Dropped>,
    stopped: Option<String>,
    rejected: Rejected,
    ignored: Ignored,
    messages_sent: u64,
    messages_received: u64,
    latency_us: Histogram<u64>,
    compute_us: Histogram<u64>,
    rounds_timed: Vec<RoundTiming>,
    created_at: Instant,
    registered_at: Option<Instant>,
    first_round_at: Option<Instant>,
    final_at: Option<Instant>,
    done_at: Option<Instant>,
    joined: usize,
}

/// Resends of the final allocation to robots that have not acknowledged it yet (a safety
/// net: nothing follows the final allocation that could push it out of a reader's buffer,
/// and a resend to thousands of robots that are merely slow to answer is a storm).
const RESEND: Duration = Duration::from_secs(1);
/// Longest robots get to acknowledge a final allocation (the bid timeout, if shorter):
/// acknowledging is no computation, and robots that confirmed a final allocation leave on
/// their own after `robot::DISMISS_GRACE`, which a repair must come well within.
const ACK_PATIENCE: Duration = Duration::from_secs(2);
/// The acknowledgements' patience per robot of the swarm, where that is longer (10,000
/// robots over 5 hosts on 2 cores were not all scheduled within 1 s of the final
/// allocation: 4000 were dropped; at 3 s all confirmed).
const ACK_PER_ROBOT: Duration = Duration::from_micros(300);
/// Repairs of a final allocation that lost assigned robots before they all confirmed it;
/// past these, the robots that did not confirm the last one are left out of it.
pub const MAX_REPAIRS: u32 = 3;
/// A robot's repeated registration after the start makes us resend the start at most this
/// often (the repeat means it missed the start; more repeats add nothing).
const START_RESEND_LIMIT: Duration = Duration::from_millis(250);

fn histogram() -> Histogram<u64> {
    Histogram::new_with_bounds(1, 60_000_000, 3).expect("valid histogram bounds")
}

impl Auctioneer {
    /// An auction over robots 0..n, robot i of species `species_of[i]`.
    pub fn new(
        scenario: &Scenario,
        species_of: Vec<u16>,
        config: AuctioneerConfig,
        now: Instant,
    ) -> Self {
        let n = species_of.len();
        assert!(
            (1..=crate::lanes::MAX_LANES).contains(&config.lanes),
            "lanes: {}",
            config.lanes
        );
        Auctioneer {
            announcements: config.secret.announcements(),
            robot_keys: (0..n as u32).map(|i| config.secret.robot(i)).collect(),
            state: State::Registering {
                deadline: now + config.register_timeout,
            },
            config,
            scenario: scenario.clone(),
            species_of,
            beliefs: vec![None; n],
            ready: vec![false; n],
            roster: None,
            lanes: None,
            certificate: None,
            steering: None,
            slots: vec![Slot::Out; n],
            acks: vec![None; n],
            acks_accepted: 0,
            repairs: 0,
            final_lost_member: false,
            reopen: false,
            repair_stage: None,
            repair_restarts: false,
            certificate_due: false,
            improving_held: false,
            repair_from: None,
            repair_warm: None,
            reserved: 0,
            observations: 0,
            start_resent: vec![None; n],
            outbox: VecDeque::new(),
            rounds: 0,
            dropped: Vec::new(),
            stopped: None,
            rejected: Rejected::default(),
            ignored: Ignored::default(),
            messages_sent: 0,
            messages_received: 0,
            latency_us: histogram(),
            compute_us: histogram(),
            rounds_timed: Vec::new(),
            created_at: now,
            registered_at: None,
            first_round_at: None,
            final_at: None,
            done_at: None,
            joined: 0,
        }
    }

    /// Robots in the run.
    pub fn num_robots(&self) -> usize {
        self.species_of.len()
    }

    /// Robots registered so far.
    pub fn registered(&self) -> usize {
        self.beliefs.iter().filter(|b| b.is_some()).count()
    }

    /// Whether the run is over: dismissed or stopped.
    pub fn is_done(&self) -> bool {
        matches!(self.state, State::Done)
    }

    /// True once bidding has begun (registration closed, every robot has the roster).
    pub fn auction_started(&self) -> bool {
        self.first_round_at.is_some()
    }

    /// The round out now and when it was decided (its bids' latencies count from then),
    /// while bidding.
    pub fn bidding_round(&self) -> Option<(u32, Instant)> {
        match &self.state {
            State::Bidding { round, sent_at, .. } => Some((*round, *sent_at)),
            _ => None,
        }
    }

    /// Every round closed so far (what `Outcome::round_timings` will hold).
    pub fn round_timings(&self) -> &[RoundTiming] {
        &self.rounds_timed
    }

    /// Bids accepted so far (each one's latency is recorded).
    pub fn bids_accepted(&self) -> u64 {
        self.latency_us.len()
    }

    /// Acknowledgements of a final allocation accepted so far (repairs' included).
    pub fn acks_accepted(&self) -> u64 {
        self.acks_accepted
    }

    /// Local searches after the first, so far.
    pub fn restarts(&self) -> u32 {
        self.lanes.as_ref().map_or(0, Lanes::restarts)
    }

    /// The next message to broadcast, signed, and whom to wake for it.
    pub fn poll_transmit(&mut self) -> Option<(Signed<Announcement>, Wake)> {
        let (message, wake) = self.outbox.pop_front()?;
        self.messages_sent += 1;
        let header = Header {
            version: PROTOCOL_VERSION,
            run: self.config.run,
            sender: AUCTIONEER,
        };
        let key = self.announcements.clone();
        Some((
            Signed {
                message,
                header,
                key,
            },
            wake,
        ))
    }

    /// When `handle_timeout` must be called next.
    pub fn poll_timeout(&self) -> Option<Instant> {
        match &self.state {
            State::Registering { deadline }
            | State::Starting { deadline }
            | State::Revising { deadline }
            | State::Releasing { deadline, .. }
            | State::Admitting { deadline, .. }
            | State::Bidding { deadline, .. } => Some(*deadline),
            State::Finishing {
                deadline,
                resend_at,
                ..
            } => Some((*deadline).min(*resend_at)),
            State::Steering | State::Holding | State::Done => None,
        }
    }

    /// Bidding waits for the certificate: the driver must `steer`.
    pub fn awaits_certificate(&self) -> bool {
        matches!(self.state, State::Steering)
    }

    /// The driver's certificate (None: it has none), given once: it steers the restarts
    /// if the roster is the species' priors it was computed from, and bidding begins if
    /// it was waiting for it.
    pub fn steer(&mut self, now: Instant, certificate: Option<Certificate>) {
        if self.certificate.is_some() {
            return;
        }
        self.certificate = Some(certificate);
        if self.awaits_certificate() {
            self.begin_bidding(now);
        }
    }

    /// Applies the certificate to the searches, where it holds: every belief the prior
    /// of its robot's species (the certificate is the scenario's).
    fn apply_certificate(&mut self) {
        let (Some(Some(c)), Some(roster), Some(lanes)) =
            (&self.certificate, &self.roster, &mut self.lanes)
        else {
            return;
        };
        if *roster == Roster::prior(&self.scenario) {
            let mut steering = c.steering(&self.slots);
            steering.one_search &= self.config.stages.restarts;
            lanes.steer(&steering);
            self.steering = Some(steering);
        }
    }

    /// Stops the run: robots are told to exit.
    pub fn stop(&mut self, now: Instant, reason: &str) {
        if self.is_done() {
            return;
        }
        self.stopped = Some(reason.to_string());
        let mut cut = reason.len().min(MAX_REASON);
        while !reason.is_char_boundary(cut) {
            cut -= 1;
        }
        self.outbox.push_back((
            Announcement::Stop {
                reason: reason[..cut].to_string(),
            },
            Wake::All,
        ));
        self.state = State::Done;
        self.done_at = Some(now);
    }

    fn drop_robot(&mut self, robot: usize, reason: String) {
        if self.slots[robot] == Slot::Gone {
            return;
        }
        self.dropped.push(Dropped {
            robot: robot as u32,
            reason,
            had_joined: self.first_round_at.is_some(),
        });
        if let Some(lanes) = &mut self.lanes {
            let roster = self.roster.as_ref().expect("roster with lanes");
            lanes.robot_gone(roster, robot);
        }
        self.slots[robot] = Slot::Gone;
        if self.roster.is_none() {
            // Gone before the start: it takes no part, registered or not.
            self.beliefs[robot] = None;
        }
    }

    /// Acts on the deadlines that have passed at `now`: registration closing, bids or
    /// acknowledgements overdue, resends.
    pub fn handle_timeout(&mut self, now: Instant) {
        match &mut self.state {
            State::Registering { deadline } if now >= *deadline => {
                let secs = self.config.register_timeout.as_secs_f64();
                for i in 0..self.num_robots() {
                    if self.beliefs[i].is_none() {
                        self.drop_robot(i, format!("did not register within {secs} s"));
                    }
                }
                self.start(now);
            }
            State::Starting { deadline } if now >= *deadline => {
                let secs = self.config.register_timeout.as_secs_f64();
                for i in 0..self.num_robots() {
                    if !self.ready[i] {
                        self.drop_robot(i, format!("did not confirm the start within {secs} s"));
                    }
                }
                self.begin_bidding(now);
            }
            State::Bidding {
                deadline,
                round,
                asked,
                bids,
                ..
            } if now >= *deadline => {
                let round = *round;
                let silent: Vec<usize> = asked
                    .iter()
                    .zip(bids.iter())
                    .filter(|(_, b)| b.is_none())
                    .map(|(&i, _)| i as usize)
                    .collect();
                let ms = self.config.bid_timeout.as_millis();
                for i in silent {
                    self.drop_robot(i, format!("no bid within {ms} ms in round {round}"));
                }
                // Bids were made on boards that still had the dropped robots: ask again.
                self.start_round(now);
            }
            State::Finishing { deadline, .. } if now >= *deadline => {
                let ms = self.ack_timeout().as_millis();
                for i in 0..self.num_robots() {
                    if self.acks[i].is_none() && self.slots[i] != Slot::Gone {
                        self.drop_unconfirmed(
                            i,
                            format!("did not acknowledge the final allocation within {ms} ms"),
                        );
                    }
                }
                self.settle_final(now);
            }
            State::Revising { deadline } if now >= *deadline => {
                // (A revision gets as long as a start: every robot decodes a roster.)
                let secs = self.config.register_timeout.as_secs_f64();
                for i in 0..self.num_robots() {
                    if !self.ready[i] {
                        self.drop_robot(i, format!("did not confirm the revision within {secs} s"));
                    }
                }
                self.mission_repair(now);
            }
            State::Admitting {
                waiting, deadline, ..
            } if now >= *deadline => {
                let secs = self.config.register_timeout.as_secs_f64();
                for robot in std::mem::take(waiting) {
                    let reason = if self.slots[robot as usize] == Slot::Gone {
                        format!("did not register within {secs} s of joining")
                    } else {
                        format!("did not report its observation within {secs} s")
                    };
                    self.not_admitted(robot, reason);
                }
                self.finish_admission(now);
            }
            State::Releasing { waiting, deadline } if now >= *deadline => {
                let ms = self.config.bid_timeout.as_millis();
                for i in std::mem::take(waiting) {
                    self.drop_robot(i as usize, format!("did not say goodbye within {ms} ms"));
                }
                self.mission_repair(now);
            }
            State::Finishing {
                round, resend_at, ..
            } if now >= *resend_at => {
                *resend_at = now + RESEND;
                let round = *round;
                let late: Vec<u32> = (0..self.num_robots())
                    .filter(|&i| self.acks[i].is_none() && self.slots[i] != Slot::Gone)
                    .map(|i| i as u32)
                    .collect();
                self.outbox.push_back((
                    Announcement::Final {
                        round,
                        slots: Slots::encode(&self.slots),
                        hold: self.config.mission,
                    },
                    Wake::Only(late),
                ));
            }
            _ => {}
        }
    }

    /// One message from the robots' service, as received.
    pub fn handle_bytes(&mut self, now: Instant, bytes: &[u8]) {
        self.messages_received += 1;
        let header = match wire::header_for(bytes, self.config.run) {
            Ok(h) => h,
            Err(FrameError::Version(_)) => return self.rejected.version += 1,
            Err(FrameError::ForeignRun) => return self.rejected.foreign_run += 1,
            Err(_) => return self.rejected.undecodable += 1,
        };
        let robot = header.sender as usize;
        let Some(key) = self.robot_keys.get(robot) else {
            return self.rejected.unregistered += 1;
        };
        let report: Report = match wire::open(bytes, key) {
            Ok(r) => r,
            Err(FrameError::Unauthenticated) => return self.rejected.unauthenticated += 1,
            Err(_) => return self.rejected.undecodable += 1,
        };
        if self.is_done() {
            self.ignored.after_end += 1;
        } else if !report.numbers_are_sane() {
            self.rejected.non_finite += 1;
        } else {
            self.handle_report(now, robot, report);
        }
    }

    fn handle_report(&mut self, now: Instant, robot: usize, report: Report) {
        match report {
            Report::Register { belief } => self.handle_register(now, robot, belief),
            Report::Ready => match self.state {
                State::Starting { .. } | State::Revising { .. }
                    if self.slots[robot] != Slot::Gone =>
                {
                    if std::mem::replace(&mut self.ready[robot], true) {
                        self.ignored.repeats += 1;
                    } else {
                        self.begin_if_all_ready(now);
                    }
                }
                _ if self.slots[robot] == Slot::Gone => self.rejected.unregistered += 1,
                // A confirmation of a start resent to a robot that missed it.
                _ => self.ignored.repeats += 1,
            },
            Report::Bid {
                round,
                lanes,
                compute_us,
            } => self.handle_bid(now, robot, round, lanes, compute_us),
            Report::Ack { round, true_traits } => match self.state {
                State::Finishing { round: current, .. } => {
                    if round != current {
                        self.rejected.wrong_round += 1;
                    } else if self.slots[robot] == Slot::Gone {
                        self.rejected.unregistered += 1;
                    } else if true_traits.len() != self.scenario.num_traits() {
                        self.rejected.invalid += 1;
                    } else if self.acks[robot].is_some() {
                        self.ignored.repeats += 1;
                    } else {
                        self.acks[robot] = Some(true_traits);
                        self.acks_accepted += 1;
                        self.finish_if_all_answered(now);
                    }
                }
                _ => self.rejected.unexpected += 1,
            },
            Report::Goodbye => self.handle_goodbye(now, robot),
        }
    }

    fn handle_goodbye(&mut self, now: Instant, robot: usize) {
        let State::Releasing { waiting, .. } = &mut self.state else {
            return self.rejected.unexpected += 1;
        };
        let Some(k) = waiting.iter().position(|&w| w as usize == robot) else {
            return self.rejected.unexpected += 1;
        };
        waiting.swap_remove(k);
        let done = waiting.is_empty();
        self.drop_robot(robot, "left the mission".into());
        if done {
            self.mission_repair(now);
        }
    }

    fn handle_register(&mut self, now: Instant, robot: usize, belief: Belief) {
        if self.is_joining(robot) {
            return self.register_joining(now, robot, belief);
        }
        if self.slots[robot] == Slot::Gone {
            return self.rejected.unregistered += 1;
        }
        if !self.belief_fits(robot, &belief) {
            return self.rejected.invalid += 1;
        }
        match (&self.state, &self.beliefs[robot]) {
            (_, Some(known)) if *known != belief => self.rejected.invalid += 1,
            (State::Registering { .. }, Some(_)) => self.ignored.repeats += 1,
            (State::Registering { .. }, None) => {
                self.beliefs[robot] = Some(belief);
                self.start_if_all_registered(now);
            }
            // Registered, and repeating after the start: it missed the start. Resend it,
            // at most every START_RESEND_LIMIT per robot.
            (_, Some(_)) => {
                self.ignored.repeats += 1;
                let due = self.start_resent[robot]
                    .is_none_or(|t| now.saturating_duration_since(t) >= START_RESEND_LIMIT);
                if due && self.roster.is_some() {
                    self.start_resent[robot] = Some(now);
                    self.send_start(Wake::Only(vec![robot as u32]));
                }
            }
            // Registration closed before this robot came.
            (_, None) => self.rejected.unregistered += 1,
        }
    }

    /// A registration's belief is of the robot's species and of the scenario's shape, in
    /// range, and, under the correlated model (robots of a species move together), the
    /// species' own distribution.
    fn belief_fits(&self, robot: usize, belief: &Belief) -> bool {
        let sc = &self.scenario;
        if belief.species != self.species_of[robot]
            || belief
                .check(sc.num_traits(), sc.num_species() as u16)
                .is_err()
        {
            return false;
        }
        let sp = &sc.species[belief.species as usize];
        sc.variance_model != VarianceModel::Correlated
            || (belief.mean == sp.mean && belief.variance == sp.variance)
    }

    fn handle_bid(
        &mut self,
        now: Instant,
        robot: usize,
        round: u32,
        offered: Vec<Vec<Bid>>,
        compute_us: u32,
    ) {
        let stages = self.config.stages;
        let (roster, lanes) = match (&self.roster, &self.lanes) {
            (Some(r), Some(l)) => (r, l),
            _ => return self.rejected.unexpected += 1,
        };
        let State::Bidding {
            round: current,
            planned,
            delegate,
            lanes_of,
            asked,
            bids,
            sent_at,
            slowest,
            waiting,
            ..
        } = &mut self.state
        else {
            return self.rejected.unexpected += 1;
        };
        if round != *current {
            return self.rejected.wrong_round += 1;
        }
        if self.slots[robot] == Slot::Gone {
            return self.rejected.unregistered += 1;
        }
        let Ok(k) = asked.binary_search(&(robot as u32)) else {
            return self.rejected.unexpected += 1;
        };
        if bids[k].is_some() {
            return self.rejected.unexpected += 1;
        }
        // One list per lane where it computes for a lead, in lane order: bids of those
        // leads only, at most the phase's number each, each consistent with the lane's board.
        let ours = |i: &u32| delegate[roster.class_of[*i as usize] as usize] == robot as u32;
        let mine: Vec<&LaneRound> = in_lanes(planned.iter(), lanes_of[k]).collect();
        let fits = |(lane, list): (&&LaneRound, &Vec<Bid>)| {
            let board = lanes.board(lane.lane);
            let lead = |b: &Bid| lane.bidders.binary_search(&b.robot).is_ok() && ours(&b.robot);
            let per_lead = |b: &Bid| list.iter().filter(|c| c.robot == b.robot).count();
            list.iter().all(|b| {
                lead(b)
                    && per_lead(b) <= bids_per_robot(lane.phase)
                    && bid_is_consistent(roster, board, lane.phase, stages, b)
            })
        };
        if mine.len() != offered.len() || !mine.iter().zip(&offered).all(fits) {
            return self.rejected.invalid += 1;
        }
        let us = now.saturating_duration_since(*sent_at).as_micros() as u64;
        self.latency_us.saturating_record(us.max(1));
        self.compute_us
            .saturating_record((compute_us as u64).max(1));
        *slowest = (*slowest).max(compute_us as u64);
        bids[k] = Some(offered);
        *waiting -= 1;
        if *waiting == 0 {
            self.close_round(now);
        }
    }

    /// Settled once every robot of the allocation has acknowledged it or is gone.
    fn finish_if_all_answered(&mut self, now: Instant) {
        let answered =
            (0..self.num_robots()).all(|i| self.acks[i].is_some() || self.slots[i] == Slot::Gone);
        if answered {
            self.settle_final(now);
        }
    }

    /// How long the robots get to acknowledge: no computation, but every robot is woken
    /// at once, and thousands of them take a while to be scheduled on a few cores.
    fn ack_timeout(&self) -> Duration {
        let waking = ACK_PER_ROBOT * self.num_robots() as u32;
        self.config.bid_timeout.min(ACK_PATIENCE).max(waking)
    }

    /// Drops a robot that has not confirmed the final allocation out now: it leaves the
    /// allocation, which then needs a repair if it held a task there.
    fn drop_unconfirmed(&mut self, robot: usize, reason: String) {
        self.final_lost_member |= self.slots[robot].task().is_some();
        self.drop_robot(robot, reason);
    }

    /// Every robot left has confirmed the final allocation: dismiss them, unless it lost an
    /// assigned robot on the way and a repair is left (an allocation that counts a robot
    /// that never confirmed it is not the swarm's allocation).
    fn settle_final(&mut self, now: Instant) {
        if self.final_lost_member && self.repairs < MAX_REPAIRS {
            self.repair(now);
        } else if self.config.mission {
            self.state = State::Holding;
        } else {
            self.dismiss(now);
        }
    }

    /// A local search from the final allocation without the robots it lost, ending in a
    /// new final allocation every robot must confirm again.
    fn repair(&mut self, now: Instant) {
        self.repairs += 1;
        self.final_lost_member = false;
        self.acks.iter_mut().for_each(|a| *a = None);
        self.reopen = true;
        let (Some(roster), Some(lanes)) = (&self.roster, &mut self.lanes) else {
            unreachable!("a final allocation comes after the roster")
        };
        lanes.repair(roster, &self.slots);
        self.start_round(now);
    }

    fn dismiss(&mut self, now: Instant) {
        self.outbox.push_back((Announcement::Dismiss, Wake::All));
        self.state = State::Done;
        self.done_at = Some(now);
    }

    fn start_if_all_registered(&mut self, now: Instant) {
        let all = (0..self.num_robots())
            .all(|i| self.beliefs[i].is_some() || self.slots[i] == Slot::Gone);
        if all {
            self.start(now);
        }
    }

    /// Registration closes: the roster goes out, and robots confirm they have it.
    fn start(&mut self, now: Instant) {
        let beliefs: Vec<Belief> = (0..self.num_robots())
            .map(|i| {
                self.beliefs[i].clone().unwrap_or_else(|| {
                    let sp = &self.scenario.species[self.species_of[i] as usize];
                    Belief {
                        species: self.species_of[i],
                        mean: sp.mean.clone(),
                        variance: sp.variance.clone(),
                    }
                })
            })
            .collect();
        let roster = Roster::new(&self.scenario, beliefs);
        let (stages, width) = (self.config.stages, self.config.lanes);
        self.lanes = Some(Lanes::new(&roster, self.slots.clone(), stages, width));
        self.roster = Some(roster);
        self.registered_at = Some(now);
        if self.slots.iter().all(|s| *s == Slot::Gone) {
            return self.finish(now);
        }
        self.send_start(Wake::All);
        self.state = State::Starting {
            deadline: now + self.config.register_timeout,
        };
    }

    fn send_start(&mut self, wake: Wake) {
        if let Some(roster) = &self.roster {
            let start = Announcement::Start {
                roster: roster.clone(),
            };
            self.outbox.push_back((start, wake));
        }
    }

    fn begin_if_all_ready(&mut self, now: Instant) {
        if (0..self.num_robots()).all(|i| self.ready[i] || self.slots[i] == Slot::Gone) {
            if matches!(self.state, State::Revising { .. }) {
                self.mission_repair(now);
            } else {
                self.begin_bidding(now);
            }
        }
    }

    fn begin_bidding(&mut self, now: Instant) {
        if self.config.steered && self.certificate.is_none() {
            self.state = State::Steering;
            return;
        }
        self.apply_certificate();
        self.first_round_at = Some(now);
        self.joined = self.slots.iter().filter(|s| **s != Slot::Gone).count();
        self.start_round(now);
    }

    /// The next round of the searches, or the final allocation once they are over.
    fn start_round(&mut self, now: Instant) {
        let n = self.num_robots();
        let (Some(roster), Some(lanes)) = (&self.roster, &mut self.lanes) else {
            unreachable!("rounds start after the roster")
        };
        if self.slots.iter().all(|s| *s == Slot::Gone) {
            return self.finish(now);
        }
        let planned = lanes.plan(roster);
        if planned.is_empty() {
            self.slots = lanes.allocation();
            if self.after_warm_search(now) {
                return;
            }
            return self.finish(now);
        }
        // Each lead's bids come from its class's delegate: one robot woken per class asked.
        let delegate = delegates(roster, &self.slots);
        let delegate_of = |&i: &u32| delegate[roster.class_of[i as usize] as usize];
        let leads = planned.iter().flat_map(|l| &l.bidders);
        let mut asked_ids: Vec<u32> = leads.map(delegate_of).collect();
        asked_ids.sort_unstable();
        asked_ids.dedup();
        // Per robot asked, the lanes (bits, by their place in `planned`) it computes in.
        let mut lanes_of = vec![0u8; asked_ids.len()];
        for (j, lane) in planned.iter().enumerate() {
            for lead in &lane.bidders {
                let k = asked_ids.binary_search(&delegate_of(lead)).expect("asked");
                lanes_of[k] |= 1 << j;
            }
        }
        let boards = planned.iter().map(|l| LaneBoard {
            lane: l.lane as u8,
            phase: l.phase,
            bidders: Bidders::new(&l.bidders, n),
            slots: Slots::encode(&lanes.board(l.lane).slots),
        });
        let boards = boards.collect();
        self.rounds += 1;
        let wake = if std::mem::take(&mut self.reopen) {
            Wake::All
        } else {
            Wake::Only(asked_ids.clone())
        };
        self.outbox.push_back((
            Announcement::Round {
                round: self.rounds,
                asked: Bidders::new(&asked_ids, n),
                lanes: boards,
            },
            wake,
        ));
        self.state = State::Bidding {
            round: self.rounds,
            planned,
            delegate,
            lanes_of,
            sent_at: now,
            deadline: now + self.config.bid_timeout,
            waiting: asked_ids.len(),
            bids: vec![None; asked_ids.len()],
            asked: asked_ids,
            slowest: 0,
        };
    }

    /// A robot is known to be gone (its process exited): drop it now rather than at its
    /// next timeout. Robots that acknowledged the final allocation out now have finished
    /// and are not lost, unless a mission holds them for its next event.
    pub fn robot_lost(&mut self, now: Instant, robot: u32, reason: &str) {
        let i = robot as usize;
        if self.is_joining(i) {
            return self.joining_lost(now, robot, reason);
        }
        if i >= self.num_robots() || self.slots[i] == Slot::Gone || self.is_done() {
            return;
        }
        // (A mission holding between events still counts on every robot that confirmed.)
        if self.acks[i].is_some() && !matches!(self.state, State::Holding) {
            return;
        }
        if let State::Finishing { .. } = self.state {
            // It never confirmed the allocation: it leaves it (repaired once all answered).
            self.drop_unconfirmed(i, reason.to_string());
            return self.finish_if_all_answered(now);
        }
        self.drop_robot(i, reason.to_string());
        match &mut self.state {
            State::Registering { .. } => self.start_if_all_registered(now),
            State::Starting { .. } | State::Revising { .. } => self.begin_if_all_ready(now),
            // The boards changed under the bids: ask again.
            State::Bidding { .. } => self.start_round(now),
            // A mission's robot lost between events: the allocation is repaired without
            // it, by its warm search alone (no certificate comes for it).
            State::Holding => {
                // The certificate due (if one was) is of a swarm that is no more.
                self.certificate_due = false;
                self.repair_restarts = false;
                self.mission_repair(now)
            }
            State::Releasing { waiting, .. } => {
                waiting.retain(|&w| w != robot);
                if waiting.is_empty() {
                    self.mission_repair(now);
                }
            }
            State::Steering | State::Admitting { .. } | State::Finishing { .. } | State::Done => {}
        }
    }

    fn close_round(&mut self, now: Instant) {
        let State::Bidding {
            planned,
            lanes_of,
            bids,
            waiting,
            sent_at,
            slowest,
            ..
        } = &self.state
        else {
            return;
        };
        let (Some(roster), Some(lanes)) = (&self.roster, &mut self.lanes) else {
            unreachable!("rounds run after the roster")
        };
        // Each lane's bids, lead by lead in id order (as `greedy` gathers them).
        let mut offered = vec![Vec::new(); planned.len()];
        for (&mask, answer) in lanes_of.iter().zip(bids) {
            let mut lists = answer.iter().flatten();
            for out in in_lanes(&mut offered, mask) {
                out.extend(lists.next().into_iter().flatten().cloned());
            }
        }
        // Stable: each lead's bids stay best first.
        offered.iter_mut().for_each(|o| o.sort_by_key(|b| b.robot));
        let made = lanes.close(roster, planned, &offered);
        self.rounds_timed.push(RoundTiming {
            phase: planned[0].phase,
            lanes: planned.len() as u32,
            bidders: (bids.iter().filter(|b| b.is_some()).count() + waiting) as u32,
            awards: made.iter().sum::<usize>() as u32,
            round_us: now.saturating_duration_since(*sent_at).as_micros() as u64,
            slowest_compute_us: *slowest,
        });
        self.start_round(now);
    }

    fn finish(&mut self, now: Instant) {
        self.repair_stage = None;
        self.settle_repair();
        self.rounds += 1;
        self.reopen = false;
        self.final_at = Some(now);
        if self.slots.iter().all(|s| *s == Slot::Gone) {
            // Nobody is left to tell: the run is over.
            self.state = State::Done;
            self.done_at = Some(now);
            self.outbox.push_back((Announcement::Dismiss, Wake::All));
            return;
        }
        self.outbox.push_back((
            Announcement::Final {
                round: self.rounds,
                slots: Slots::encode(&self.slots),
                hold: self.config.mission,
            },
            Wake::All,
        ));
        self.state = State::Finishing {
            round: self.rounds,
            deadline: now + self.ack_timeout(),
            resend_at: now + RESEND,
        };
    }

    /// The run's outcome; call once done.
    pub fn outcome(&self) -> Outcome {
        let roster = self
            .roster
            .clone()
            .unwrap_or_else(|| Roster::prior(&self.scenario));
        Outcome {
            roster,
            slots: self.slots.clone(),
            registered: self.registered(),
            joined: self.joined,
            expected: self.num_robots() - self.reserved,
            true_traits: self.acks.clone(),
            rounds: self.rounds,
            restarts: self.restarts(),
            stages: self.config.stages,
            steering: self.steering.clone(),
            dropped: self.dropped.clone(),
            stopped: self.stopped.clone(),
            rejected: self.rejected.clone(),
            ignored: self.ignored.clone(),
            messages_sent: self.messages_sent,
            messages_received: self.messages_received,
            latency_us: self.latency_us.clone(),
            compute_us: self.compute_us.clone(),
            round_timings: self.rounds_timed.clone(),
            created_at: self.created_at,
            registered_at: self.registered_at,
            first_round_at: self.first_round_at,
            final_at: self.final_at,
            done_at: self.done_at.unwrap_or(self.created_at),
        }
    }
}

/// The items of a round's lanes (its `planned`, or what is gathered for each) whose bits
/// `mask` sets, in order.
fn in_lanes<T>(lanes: impl IntoIterator<Item = T>, mask: u8) -> impl Iterator<Item = T> {
    let set = move |(j, _): &(usize, T)| mask & 1 << j != 0;
    lanes.into_iter().enumerate().filter(set).map(|(_, l)| l)
}

/// A round's lanes fit a robot's lane bits.
const _: () = assert!(crate::lanes::MAX_LANES <= u8::BITS as usize);

/// A bid names an action the phase and stages allow and the board makes possible for its
/// robot, and claims the value the board gives it.
fn bid_is_consistent(
    roster: &Roster,
    board: &Board,
    phase: Phase,
    stages: Stages,
    bid: &Bid,
) -> bool {
    let robot = bid.robot as usize;
    bid.value.len() == roster.num_tasks()
        && stages.runs(phase)
        && allowed(phase, board.slots[robot], bid.action)
        && possible(roster, board, robot, bid.action, bid.count)
        && change_of(roster, board, robot, bid.action, bid.count).leximin(board) == bid.value
}

impl std::fmt::Debug for Auctioneer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Auctioneer")
            .field("run", &self.config.run)
            .field("robots", &self.num_robots())
            .field("rounds", &self.rounds)
            .finish()
    }
}
