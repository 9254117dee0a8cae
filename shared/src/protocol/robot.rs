//! A robot as a pure state machine (no I/O): it registers, bids in every round from the
//! board it is shown and its roster of beliefs, acknowledges the final allocation, and exits.

use super::codec;
use super::messages::{Announcement, Envelope, PROTOCOL_VERSION, Report, has_bit};
use crate::bidding::best_bid;
use crate::coalition::{Belief, Roster, Slot};
use std::collections::VecDeque;
use std::time::{Duration, Instant};

/// Silence from the auctioneer after which a robot takes it for dead and exits.
pub const AUCTIONEER_SILENCE: Duration = Duration::from_millis(1500);
/// How often a robot repeats its registration until the auction starts (no history in the
/// transport: a registration sent before the auctioneer listened is lost).
pub const REGISTER_REPEAT: Duration = Duration::from_millis(250);

#[derive(Debug, Clone, PartialEq, Eq)]
pub enum RobotExit {
    /// Acknowledged the final allocation.
    Finished { task: Option<usize> },
    /// Told to stop.
    Stopped(String),
    /// The auctioneer dropped this robot.
    Dropped,
    /// Heard nothing from the auctioneer for too long (or never).
    AuctioneerLost,
    /// The auction started without this robot.
    NotAdmitted,
}

pub struct Robot {
    run: u64,
    id: u32,
    belief: Belief,
    true_traits: Vec<f64>,
    roster: Option<Roster>,
    exit: Option<RobotExit>,
    /// A round announced before we had the roster (we missed the start).
    held_round: Option<Announcement>,
    /// Set once the final allocation came (acknowledged): the robot's task in it.
    task: Option<Option<usize>>,
    outbox: VecDeque<Report>,
    started: Instant,
    last_heard: Option<Instant>,
    next_register: Option<Instant>,
    /// How long to wait for the auctioneer's first word.
    join_timeout: Duration,
    /// Messages refused: undecodable, another run or version, inconsistent.
    pub rejected: u64,
}

impl Robot {
    pub fn new(
        run: u64,
        id: u32,
        belief: Belief,
        true_traits: Vec<f64>,
        join_timeout: Duration,
        now: Instant,
    ) -> Self {
        let mut r = Robot {
            run,
            id,
            belief,
            true_traits,
            roster: None,
            exit: None,
            held_round: None,
            task: None,
            outbox: VecDeque::new(),
            started: now,
            last_heard: None,
            next_register: Some(now),
            join_timeout,
            rejected: 0,
        };
        r.handle_timeout(now);
        r
    }

    pub fn id(&self) -> u32 {
        self.id
    }

    pub fn exit(&self) -> Option<&RobotExit> {
        self.exit.as_ref()
    }

    pub fn poll_transmit(&mut self) -> Option<Envelope<Report>> {
        let body = self.outbox.pop_front()?;
        Some(Envelope {
            version: PROTOCOL_VERSION,
            run: self.run,
            body,
        })
    }

    pub fn poll_timeout(&self) -> Option<Instant> {
        if self.exit.is_some() {
            return None;
        }
        let silence = self.silence_deadline();
        Some(self.next_register.map_or(silence, |r| r.min(silence)))
    }

    pub fn handle_timeout(&mut self, now: Instant) {
        if self.exit.is_some() {
            return;
        }
        if now >= self.silence_deadline() {
            // Silence after the final allocation is the end of the run, not a failure.
            self.exit = Some(self.finished_or(RobotExit::AuctioneerLost));
            return;
        }
        if let Some(at) = self.next_register
            && now >= at
        {
            self.outbox.push_back(Report::Register {
                robot: self.id,
                belief: self.belief.clone(),
            });
            self.next_register = Some(now + REGISTER_REPEAT);
        }
    }

    /// Finished if the final allocation was acknowledged, else `otherwise`.
    fn finished_or(&self, otherwise: RobotExit) -> RobotExit {
        match self.task {
            Some(task) => RobotExit::Finished { task },
            None => otherwise,
        }
    }

    fn silence_deadline(&self) -> Instant {
        match self.last_heard {
            Some(t) => t + AUCTIONEER_SILENCE,
            None => self.started + self.join_timeout,
        }
    }

    pub fn handle_bytes(&mut self, now: Instant, bytes: &[u8]) {
        if self.exit.is_some() {
            return;
        }
        match codec::decode::<Announcement>(bytes) {
            Some(e) if e.version == PROTOCOL_VERSION && e.run == self.run => {
                self.last_heard = Some(now);
                self.handle(now, e.body);
            }
            _ => self.rejected += 1,
        }
    }

    fn handle(&mut self, now: Instant, announcement: Announcement) {
        let me = self.id as usize;
        match announcement {
            Announcement::Start { roster } => {
                if self.roster.is_some() {
                    return; // a resend meant for another robot
                }
                if roster.beliefs.get(me) == Some(&self.belief) {
                    self.roster = Some(roster);
                    self.next_register = None;
                    // A round that came before the start we missed: bid on it now.
                    if let Some(round) = self.held_round.take() {
                        self.handle(now, round);
                    }
                } else {
                    self.exit = Some(RobotExit::NotAdmitted);
                }
            }
            Announcement::Round {
                round,
                phase,
                board,
                bidders,
            } => {
                let Some(roster) = &self.roster else {
                    // Bidding began and we missed the start: keep the round, ask again.
                    self.held_round = Some(Announcement::Round {
                        round,
                        phase,
                        board,
                        bidders,
                    });
                    self.next_register = Some(now);
                    self.handle_timeout(now);
                    return;
                };
                let (n, m) = (roster.num_robots(), roster.num_tasks());
                let sane = board.slots.len() == n
                    && board.task_log_success.len() == m
                    && board.slots.iter().all(|s| s.task().is_none_or(|t| t < m))
                    && board
                        .task_log_success
                        .iter()
                        .all(|v| !v.is_nan() && *v <= 0.0);
                if !sane {
                    self.rejected += 1;
                    return;
                }
                if board.slots[me] == Slot::Gone {
                    self.exit = Some(RobotExit::Dropped);
                    return;
                }
                if !bidders.contains(&self.id) {
                    // Not asked this round (an interchangeable robot with a lower id bids).
                    return;
                }
                // The one clock read a state machine makes: a measurement, not a decision.
                let computing = std::time::Instant::now();
                let members = board.members(m);
                let bid = best_bid(roster, &board, &members, me, phase);
                let compute_us = computing.elapsed().as_micros().min(u32::MAX as u128) as u32;
                self.outbox.push_back(Report::Bid {
                    robot: self.id,
                    round,
                    bid,
                    compute_us,
                });
            }
            Announcement::Final { round, slots } => {
                if slots.get(me).is_none_or(|s| *s == Slot::Gone) {
                    self.exit = Some(RobotExit::Dropped);
                    return;
                }
                self.task = Some(slots.get(me).and_then(|s| s.task()));
                self.outbox.push_back(Report::Ack {
                    robot: self.id,
                    round,
                    true_traits: self.true_traits.clone(),
                });
            }
            Announcement::Dismiss => self.exit = Some(self.finished_or(RobotExit::NotAdmitted)),
            Announcement::Heartbeat { registered } => {
                // Our registration is in: stop repeating it (a lost start is caught by the
                // first round we see without it).
                if self.roster.is_none() && has_bit(&registered, me) {
                    self.next_register = None;
                }
            }
            Announcement::Stop { reason } => self.exit = Some(RobotExit::Stopped(reason)),
        }
    }
}
