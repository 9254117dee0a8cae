//! The auctioneer as a pure state machine (no I/O): registration, bidding rounds, the final
//! allocation and its acknowledgements. A driver feeds it bytes and time and sends what it
//! asks to send.

use super::codec;
use super::messages::{Announcement, Envelope, PROTOCOL_VERSION, Report, Wake, id_bits};
use crate::bidding::{
    Action, Bid, Phase, Stages, apply_awards, bidders, select_awards, values_after,
};
use crate::coalition::{Belief, Board, Roster, Slot};
use crate::model::Scenario;
use crate::solvers::greedy;
use hdrhistogram::Histogram;
use serde::Serialize;
use std::collections::VecDeque;
use std::time::{Duration, Instant};

#[derive(Debug, Clone, Copy)]
pub struct AuctioneerConfig {
    pub run: u64,
    /// A robot that has not bid this long after a round's broadcast is dropped.
    pub bid_timeout: Duration,
    /// Robots not registered this long after the start are left out.
    pub register_timeout: Duration,
    /// Longest silence towards the robots (they take 1.5 s of silence as the auctioneer's death).
    pub heartbeat: Duration,
    pub stages: Stages,
}

impl AuctioneerConfig {
    pub fn new(run: u64) -> Self {
        AuctioneerConfig {
            run,
            bid_timeout: Duration::from_millis(1000),
            register_timeout: Duration::from_secs(30),
            heartbeat: Duration::from_millis(300),
            stages: Stages::ALL,
        }
    }
}

/// Messages the auctioneer refused, by reason.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize)]
pub struct Rejected {
    /// Not a message of this protocol at all.
    pub undecodable: u64,
    /// Another protocol version.
    pub version: u64,
    /// Another run's message.
    pub foreign_run: u64,
    /// From a robot id this run does not have, or one not (or no longer) in the auction.
    pub unregistered: u64,
    /// A bid or acknowledgement for another round.
    pub wrong_round: u64,
    /// NaN, infinite or negative where a trait value belongs, NaN or positive log-success.
    pub non_finite: u64,
    /// Well-formed but inconsistent: wrong species or lengths, impossible action, a claimed
    /// value that does not match the board.
    pub invalid: u64,
    /// A second answer in one round, or a message the current phase does not expect.
    pub unexpected: u64,
}

impl Rejected {
    pub fn total(&self) -> u64 {
        self.undecodable
            + self.version
            + self.foreign_run
            + self.unregistered
            + self.wrong_round
            + self.non_finite
            + self.invalid
            + self.unexpected
    }
}

/// One completed round: broadcast to last bid, and the slowest robot's computation in it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RoundTiming {
    pub bidders: u32,
    pub round_us: u64,
    pub slowest_compute_us: u64,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Dropped {
    pub robot: u32,
    pub reason: String,
}

/// Everything a run reports once the auctioneer is done.
#[derive(Debug, Clone)]
pub struct Outcome {
    pub roster: Roster,
    pub slots: Vec<Slot>,
    /// Per robot, the true traits it reported with its acknowledgement.
    pub true_traits: Vec<Option<Vec<f64>>>,
    pub rounds: u32,
    pub dropped: Vec<Dropped>,
    /// Set when the run was stopped before its end.
    pub stopped: Option<String>,
    pub rejected: Rejected,
    pub messages_sent: u64,
    pub messages_received: u64,
    /// Microseconds from a round's broadcast to each bid's arrival.
    pub latency_us: Histogram<u64>,
    /// Microseconds each robot reported computing its bid.
    pub compute_us: Histogram<u64>,
    /// Every completed round: its duration and its slowest bid computation.
    pub round_timings: Vec<RoundTiming>,
    pub created_at: Instant,
    pub registered_at: Option<Instant>,
    pub first_round_at: Option<Instant>,
    pub final_at: Option<Instant>,
    pub done_at: Instant,
}

enum State {
    Registering {
        deadline: Instant,
    },
    Bidding {
        round: u32,
        phase: Phase,
        board: Board,
        sent_at: Instant,
        deadline: Instant,
        /// Robots asked to bid, and their answers.
        asked: Vec<bool>,
        /// The slowest bid computation reported so far this round (us).
        slowest: u64,
        bids: Vec<Option<Option<Bid>>>,
    },
    Finishing {
        round: u32,
        deadline: Instant,
        resend_at: Instant,
    },
    Done,
}

pub struct Auctioneer {
    config: AuctioneerConfig,
    scenario: Scenario,
    /// Species of each robot id.
    species_of: Vec<u16>,
    beliefs: Vec<Option<Belief>>,
    roster: Option<Roster>,
    slots: Vec<Slot>,
    acks: Vec<Option<Vec<f64>>>,
    /// Robots known gone after the allocation became final.
    lost: Vec<bool>,
    state: State,
    outbox: VecDeque<(Announcement, Wake)>,
    last_sent: Instant,
    rounds: u32,
    dropped: Vec<Dropped>,
    stopped: Option<String>,
    rejected: Rejected,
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
}

/// Resends of the final allocation to robots that have not acknowledged it yet.
const FINAL_RESEND: Duration = Duration::from_millis(200);

impl Auctioneer {
    /// An auction over robots 0..n, robot i of species `species_of[i]`.
    pub fn new(
        scenario: &Scenario,
        species_of: Vec<u16>,
        config: AuctioneerConfig,
        now: Instant,
    ) -> Self {
        let n = species_of.len();
        Auctioneer {
            config,
            scenario: scenario.clone(),
            species_of,
            beliefs: vec![None; n],
            roster: None,
            slots: vec![Slot::Out; n],
            acks: vec![None; n],
            lost: vec![false; n],
            state: State::Registering {
                deadline: now + config.register_timeout,
            },
            outbox: VecDeque::new(),
            last_sent: now,
            rounds: 0,
            dropped: Vec::new(),
            stopped: None,
            rejected: Rejected::default(),
            messages_sent: 0,
            messages_received: 0,
            latency_us: Histogram::new_with_bounds(1, 60_000_000, 3)
                .expect("valid histogram bounds"),
            compute_us: Histogram::new_with_bounds(1, 60_000_000, 3)
                .expect("valid histogram bounds"),
            rounds_timed: Vec::new(),
            created_at: now,
            registered_at: None,
            first_round_at: None,
            final_at: None,
            done_at: None,
        }
    }

    pub fn num_robots(&self) -> usize {
        self.species_of.len()
    }

    pub fn registered(&self) -> usize {
        self.beliefs.iter().filter(|b| b.is_some()).count()
    }

    pub fn is_done(&self) -> bool {
        matches!(self.state, State::Done)
    }

    /// True once bidding has begun (registration closed).
    pub fn auction_started(&self) -> bool {
        self.first_round_at.is_some()
    }

    /// The next message to broadcast, in its envelope, and whom to wake for it.
    pub fn poll_transmit(&mut self, now: Instant) -> Option<(Envelope<Announcement>, Wake)> {
        let (body, wake) = self.outbox.pop_front()?;
        self.last_sent = now;
        self.messages_sent += 1;
        Some((
            Envelope {
                version: PROTOCOL_VERSION,
                run: self.config.run,
                body,
            },
            wake,
        ))
    }

    /// When `handle_timeout` must be called next.
    pub fn poll_timeout(&self) -> Option<Instant> {
        let state = match &self.state {
            State::Registering { deadline } | State::Bidding { deadline, .. } => *deadline,
            State::Finishing {
                deadline,
                resend_at,
                ..
            } => (*deadline).min(*resend_at),
            State::Done => return None,
        };
        Some(state.min(self.last_sent + self.config.heartbeat))
    }

    /// Stops the run: robots are told to exit.
    pub fn stop(&mut self, now: Instant, reason: &str) {
        if self.is_done() {
            return;
        }
        self.stopped = Some(reason.to_string());
        self.outbox.push_back((
            Announcement::Stop {
                reason: reason.to_string(),
            },
            Wake::All,
        ));
        self.state = State::Done;
        self.done_at = Some(now);
    }

    pub fn handle_timeout(&mut self, now: Instant) {
        match &mut self.state {
            State::Registering { deadline } if now >= *deadline => {
                let secs = self.config.register_timeout.as_secs_f64();
                for (i, b) in self.beliefs.iter().enumerate() {
                    if b.is_none() {
                        self.dropped.push(Dropped {
                            robot: i as u32,
                            reason: format!("did not register within {secs} s"),
                        });
                    }
                }
                if self.registered() == 0 {
                    self.stop(now, "no robot registered");
                } else {
                    self.start(now);
                }
            }
            State::Bidding {
                round,
                asked,
                bids,
                deadline,
                ..
            } if now >= *deadline => {
                let (round, ms) = (*round, self.config.bid_timeout.as_millis());
                let silent: Vec<usize> = (0..bids.len())
                    .filter(|&i| asked[i] && bids[i].is_none() && self.slots[i] != Slot::Gone)
                    .collect();
                for i in silent {
                    self.slots[i] = Slot::Gone;
                    self.dropped.push(Dropped {
                        robot: i as u32,
                        reason: format!("no bid within {ms} ms in round {round}"),
                    });
                }
                // Bids were made on a board that still had the dropped robots: ask again.
                let State::Bidding { phase, .. } = self.state else {
                    unreachable!()
                };
                self.start_round(now, phase);
            }
            State::Finishing { deadline, .. } if now >= *deadline => {
                for i in 0..self.acks.len() {
                    if self.acks[i].is_none() && !self.lost[i] && self.slots[i] != Slot::Gone {
                        self.dropped.push(Dropped {
                            robot: i as u32,
                            reason: "did not acknowledge the final allocation".into(),
                        });
                    }
                }
                self.dismiss(now);
            }
            State::Finishing {
                round, resend_at, ..
            } if now >= *resend_at => {
                *resend_at = now + FINAL_RESEND;
                let round = *round;
                self.outbox.push_back((
                    Announcement::Final {
                        round,
                        slots: self.slots.clone(),
                    },
                    Wake::All,
                ));
            }
            _ => {}
        }
        if !self.is_done()
            && self.outbox.is_empty()
            && now >= self.last_sent + self.config.heartbeat
        {
            let registered = match self.state {
                State::Registering { .. } => id_bits(
                    (0..self.num_robots()).filter(|&i| self.beliefs[i].is_some()),
                    self.num_robots(),
                ),
                _ => Vec::new(),
            };
            self.outbox
                .push_back((Announcement::Heartbeat { registered }, Wake::All));
        }
    }

    /// One message from the robots' service, as received.
    pub fn handle_bytes(&mut self, now: Instant, bytes: &[u8]) {
        self.messages_received += 1;
        let Some(envelope) = codec::decode::<Report>(bytes) else {
            // A message of another version may not decode at all; peek at its version field.
            if codec::peek_version(bytes).is_some_and(|v| v != PROTOCOL_VERSION) {
                self.rejected.version += 1;
            } else {
                self.rejected.undecodable += 1;
            }
            return;
        };
        if envelope.version != PROTOCOL_VERSION {
            self.rejected.version += 1;
        } else if envelope.run != self.config.run {
            self.rejected.foreign_run += 1;
        } else if envelope.body.robot() as usize >= self.num_robots() {
            self.rejected.unregistered += 1;
        } else if !envelope.body.numbers_are_sane() {
            self.rejected.non_finite += 1;
        } else {
            self.handle_report(now, envelope.body);
        }
    }

    fn handle_report(&mut self, now: Instant, report: Report) {
        let robot = report.robot() as usize;
        match (report, &mut self.state) {
            (Report::Register { belief, .. }, State::Registering { .. }) => {
                let u = self.scenario.num_traits();
                if belief.species != self.species_of[robot]
                    || belief.mean.len() != u
                    || belief.variance.len() != u
                {
                    self.rejected.invalid += 1;
                    return;
                }
                // Robots repeat their registration until the auction starts; the first counts.
                self.beliefs[robot].get_or_insert(belief);
                if self.registered() == self.num_robots() {
                    self.start(now);
                }
            }
            // A registration repeated after the start, from a robot in the auction: it missed
            // the start (a reader's buffer overflowed while it was not scheduled). Resend it.
            (Report::Register { .. }, _)
                if self.beliefs[robot].is_some() && self.slots[robot] != Slot::Gone =>
            {
                if let Some(roster) = &self.roster {
                    let start = Announcement::Start {
                        roster: roster.clone(),
                    };
                    self.outbox
                        .push_back((start, Wake::Only(vec![robot as u32])));
                }
            }
            (Report::Register { .. }, _) => self.rejected.unregistered += 1,
            (
                Report::Bid {
                    round,
                    bid,
                    compute_us,
                    ..
                },
                State::Bidding {
                    round: current,
                    asked,
                    bids,
                    sent_at,
                    board,
                    slowest,
                    ..
                },
            ) => {
                if round != *current {
                    self.rejected.wrong_round += 1;
                } else if self.slots[robot] == Slot::Gone {
                    self.rejected.unregistered += 1;
                } else if !asked[robot] || bids[robot].is_some() {
                    self.rejected.unexpected += 1;
                } else if bid.as_ref().is_some_and(|b| {
                    !bid_is_consistent(self.roster.as_ref().expect("roster set"), board, robot, b)
                }) {
                    self.rejected.invalid += 1;
                } else {
                    let us = now.saturating_duration_since(*sent_at).as_micros() as u64;
                    self.latency_us.saturating_record(us.max(1));
                    self.compute_us
                        .saturating_record((compute_us as u64).max(1));
                    *slowest = (*slowest).max(compute_us as u64);
                    bids[robot] = Some(bid);
                    let all_in = (0..bids.len())
                        .all(|i| !asked[i] || bids[i].is_some() || self.slots[i] == Slot::Gone);
                    if all_in {
                        self.close_round(now);
                    }
                }
            }
            (
                Report::Ack {
                    round, true_traits, ..
                },
                State::Finishing { round: current, .. },
            ) => {
                if round != *current {
                    self.rejected.wrong_round += 1;
                } else if self.slots[robot] == Slot::Gone
                    || true_traits.len() != self.scenario.num_traits()
                {
                    self.rejected.invalid += 1;
                } else {
                    self.acks[robot].get_or_insert(true_traits);
                    self.finish_if_all_answered(now);
                }
            }
            (Report::Bid { .. } | Report::Ack { .. }, _) => self.rejected.unexpected += 1,
        }
    }

    /// Done once every robot of the allocation has acknowledged it or is known lost.
    fn finish_if_all_answered(&mut self, now: Instant) {
        let answered = (0..self.num_robots())
            .all(|i| self.acks[i].is_some() || self.lost[i] || self.slots[i] == Slot::Gone);
        if answered {
            self.dismiss(now);
        }
    }

    fn dismiss(&mut self, now: Instant) {
        self.outbox.push_back((Announcement::Dismiss, Wake::All));
        self.state = State::Done;
        self.done_at = Some(now);
    }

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
        for (i, b) in self.beliefs.iter().enumerate() {
            if b.is_none() {
                self.slots[i] = Slot::Gone;
            }
        }
        let roster = Roster::new(&self.scenario, beliefs);
        self.outbox.push_back((
            Announcement::Start {
                roster: roster.clone(),
            },
            Wake::All,
        ));
        self.roster = Some(roster);
        self.registered_at = Some(now);
        self.first_round_at = Some(now);
        self.start_round(now, Phase::Growth);
    }

    fn start_round(&mut self, now: Instant, phase: Phase) {
        let roster = self.roster.as_ref().expect("roster set at start");
        if self.slots.iter().all(|s| *s == Slot::Gone)
            || self.rounds >= greedy::max_rounds(self.num_robots())
        {
            return self.finish(now);
        }
        let board = Board::compute(roster, self.slots.clone());
        let asked_ids = bidders(roster, &board, phase);
        if asked_ids.is_empty() {
            // Nobody to ask: the phase is over.
            return match self.config.stages.next(phase) {
                Some(next) => self.start_round(now, next),
                None => self.finish(now),
            };
        }
        self.rounds += 1;
        let mut asked = vec![false; self.num_robots()];
        asked_ids.iter().for_each(|&i| asked[i as usize] = true);
        self.outbox.push_back((
            Announcement::Round {
                round: self.rounds,
                phase,
                board: board.clone(),
                bidders: asked_ids.clone(),
            },
            Wake::Only(asked_ids),
        ));
        self.state = State::Bidding {
            round: self.rounds,
            phase,
            board,
            sent_at: now,
            deadline: now + self.config.bid_timeout,
            asked,
            slowest: 0,
            bids: vec![None; self.num_robots()],
        };
    }

    /// A robot is known to be gone (its process exited): drop it now rather than at its
    /// next timeout. Acknowledged robots have finished and are not lost.
    pub fn robot_lost(&mut self, now: Instant, robot: u32, reason: &str) {
        let i = robot as usize;
        if i >= self.num_robots()
            || self.slots[i] == Slot::Gone
            || self.acks[i].is_some()
            || self.is_done()
        {
            return;
        }
        self.dropped.push(Dropped {
            robot,
            reason: reason.to_string(),
        });
        match &self.state {
            State::Registering { .. } => {
                self.beliefs[i] = None;
                self.slots[i] = Slot::Gone;
            }
            State::Bidding { phase, .. } => {
                let phase = *phase;
                self.slots[i] = Slot::Gone;
                // The board changed under the bids: ask again.
                self.start_round(now, phase);
            }
            State::Finishing { .. } => {
                // The allocation is final: the robot keeps its slot, unacknowledged.
                self.lost[i] = true;
                self.finish_if_all_answered(now);
            }
            State::Done => {}
        }
    }

    fn close_round(&mut self, now: Instant) {
        let State::Bidding {
            phase,
            board,
            bids,
            asked,
            sent_at,
            slowest,
            ..
        } = &self.state
        else {
            return;
        };
        self.rounds_timed.push(RoundTiming {
            bidders: asked.iter().filter(|&&a| a).count() as u32,
            round_us: now.saturating_duration_since(*sent_at).as_micros() as u64,
            slowest_compute_us: *slowest,
        });
        let offered: Vec<Bid> = bids.iter().flatten().flatten().cloned().collect();
        let awards = select_awards(board, &offered);
        let phase = *phase;
        if awards.is_empty() {
            match self.config.stages.next(phase) {
                Some(next) => self.start_round(now, next),
                None => self.finish(now),
            }
        } else {
            apply_awards(&mut self.slots, &awards);
            self.start_round(now, phase);
        }
    }

    fn finish(&mut self, now: Instant) {
        self.rounds += 1;
        self.final_at = Some(now);
        self.outbox.push_back((
            Announcement::Final {
                round: self.rounds,
                slots: self.slots.clone(),
            },
            Wake::All,
        ));
        if self.slots.iter().all(|s| *s == Slot::Gone) {
            self.state = State::Done;
            self.done_at = Some(now);
        } else {
            self.state = State::Finishing {
                round: self.rounds,
                deadline: now + self.config.bid_timeout,
                resend_at: now + FINAL_RESEND,
            };
        }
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
            true_traits: self.acks.clone(),
            rounds: self.rounds,
            dropped: self.dropped.clone(),
            stopped: self.stopped.clone(),
            rejected: self.rejected.clone(),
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

/// A bid names a possible action and claims the value the board gives it.
fn bid_is_consistent(roster: &Roster, board: &Board, robot: usize, bid: &Bid) -> bool {
    let m = roster.num_tasks();
    if bid.robot as usize != robot || bid.value.len() != m {
        return false;
    }
    let here = board.slots[robot];
    let possible = match bid.action {
        Action::MoveTo(Slot::Gone) => false,
        Action::MoveTo(to) => to != here && to.task().is_none_or(|t| t < m),
        Action::SwapWith(j) => {
            let j = j as usize;
            j < board.slots.len()
                && j != robot
                && board.slots[j] != Slot::Gone
                && board.slots[j] != here
        }
    };
    if !possible {
        return false;
    }
    let mut values = vec![0.0; m];
    values_after(
        roster,
        board,
        &board.members(m),
        robot,
        bid.action,
        &mut values,
    );
    crate::objective::Leximin::new(&values).0 == bid.value
}
