//! What the drivers record as they run the state machines: each step is timed where the
//! driver takes it, and what it did is read from the state machine's own accessors, so the
//! state machines stay free of clocks and I/O, and a run without a trace pays one branch.

use super::record::{Kind, Record, Recorder, sent, stretch};
use rata_proto::bidding::Phase;
use rata_proto::protocol::auctioneer::RoundTiming;
use rata_proto::protocol::messages::Wake;
use rata_proto::protocol::{Announcement, Auctioneer, Outcome, Report, Robot, wire};
use std::time::Instant;

/// The auctioneer's records, and what it had done when last looked at.
pub struct AuctioneerTrace {
    rec: Recorder,
    run: u64,
    round: Option<(u32, Instant)>,
    closed: usize,
    bids: u64,
    acks: u64,
    /// The final allocation out last (its acknowledgements are of it).
    final_round: u32,
    restarts: u32,
    registered: usize,
}

/// A phase as a record's `d`.
pub fn phase_code(phase: Phase) -> u8 {
    match phase {
        Phase::Growth => 0,
        Phase::Exchange { swaps: false } => 1,
        Phase::Exchange { swaps: true } => 2,
    }
}

/// `d` + this: the round was abandoned (a robot lost or silent), not closed.
pub const ABANDONED: u8 = 8;
/// A closed round's `d` carries its lanes from this bit up.
pub const LANES_SHIFT: u8 = 4;

impl AuctioneerTrace {
    /// A trace of run `run`'s auctioneer.
    pub fn new(run: u64) -> Self {
        AuctioneerTrace {
            rec: Recorder::in_memory(),
            run,
            round: None,
            closed: 0,
            bids: 0,
            acks: 0,
            final_round: 0,
            restarts: 0,
            registered: 0,
        }
    }

    /// The recorder, for the spans the run records itself (spawns, services, references).
    pub fn recorder(&mut self) -> &mut Recorder {
        &mut self.rec
    }

    /// A span of `kind` (with `c`) from `start` to now.
    pub fn span_since(&mut self, kind: Kind, c: u16, start: Instant, a: u32) {
        let r = Record {
            c,
            a,
            ..self.rec.record(kind, start, Instant::now())
        };
        self.rec.push(r);
    }

    /// A message from a robot was handled from `start` to `end`.
    pub fn handled(&mut self, a: &Auctioneer, bytes: &[u8], start: Instant, end: Instant) {
        let sender = wire::header_for(bytes, self.run).map_or(u32::MAX, |h| h.sender);
        let at = self.rec.ns(start);
        if a.registered() > self.registered {
            self.registered = a.registered();
            let r = Record {
                a: sender,
                ..Record::new(Kind::Registered, at, at)
            };
            self.rec.push(r);
        }
        if a.bids_accepted() > self.bids {
            self.bids = a.bids_accepted();
            let r = Record {
                round: self.round.map_or(0, |(r, _)| r),
                a: sender,
                ..Record::new(Kind::BidReceived, at, at)
            };
            self.rec.push(r);
        }
        if a.acks_accepted() > self.acks {
            self.acks = a.acks_accepted();
            let r = Record {
                round: self.final_round,
                a: sender,
                ..Record::new(Kind::AckReceived, at, at)
            };
            self.rec.push(r);
        }
        if let (Some(t), Some((round, _))) = (a.round_timings().get(self.closed), self.round) {
            let r = Record {
                round,
                a: t.awards,
                ..self.rec.record(Kind::Award, start, end)
            };
            self.rec.push(r);
        }
        self.stepped(a, start);
    }

    /// After any step: a round that ended at `at` (closed, or abandoned) is recorded, and
    /// a restart.
    pub fn stepped(&mut self, a: &Auctioneer, at: Instant) {
        let current = a.bidding_round();
        if let Some((round, decided)) = self.round
            && current.is_none_or(|(r, _)| r != round)
        {
            let timings = a.round_timings();
            let r = match timings.get(self.closed) {
                Some(t) => closed_round(self.rec.record(Kind::Round, decided, at), round, t),
                None => Record {
                    round,
                    d: ABANDONED,
                    ..self.rec.record(Kind::Round, decided, at)
                },
            };
            self.rec.push(r);
            self.closed = timings.len();
        }
        self.round = current;
        if a.restarts() > self.restarts {
            self.restarts = a.restarts();
            let r = Record {
                a: self.restarts,
                ..self.rec.record(Kind::Restart, at, at)
            };
            self.rec.push(r);
        }
    }

    /// A message went out from `start` to `end`, waking `wake` (of `robots`).
    pub fn sent(&mut self, message: &Announcement, wake: &Wake, robots: usize, start: Instant) {
        let (c, round) = match message {
            Announcement::Start { .. } => (sent::START, 0),
            Announcement::Round { round, .. } => (sent::ROUND, *round),
            Announcement::Final { round, .. } => {
                self.final_round = *round;
                (sent::FINAL, *round)
            }
            Announcement::Dismiss => (sent::DISMISS, 0),
            Announcement::Stop { .. } => (sent::STOP, 0),
            Announcement::Revise { .. } => (sent::REVISE, 0),
            Announcement::Leave { .. } => (sent::LEAVE, 0),
            Announcement::Observe { .. } => (sent::OBSERVE, 0),
        };
        let woken = match wake {
            Wake::All => robots,
            Wake::Only(ids) => ids.len(),
        };
        let r = Record {
            c,
            round,
            a: woken as u32,
            ..self.rec.record(Kind::Broadcast, start, Instant::now())
        };
        self.rec.push(r);
    }

    /// The run's stretches, from the outcome's instants.
    pub fn stretches(&mut self, outcome: &Outcome) {
        let marks = [
            (
                stretch::REGISTRATION,
                Some(outcome.created_at),
                outcome.registered_at,
            ),
            (
                stretch::START,
                outcome.registered_at,
                outcome.first_round_at,
            ),
            (
                stretch::AUCTION,
                outcome.first_round_at,
                outcome.auction_ended_at(),
            ),
            (stretch::FINAL, outcome.final_at, Some(outcome.done_at)),
        ];
        for (c, from, to) in marks {
            if let (Some(from), Some(to)) = (from, to) {
                let r = Record {
                    c,
                    ..self.rec.record(Kind::Stretch, from, to)
                };
                self.rec.push(r);
            }
        }
    }

    /// Every record.
    pub fn into_records(self) -> Vec<Record> {
        self.rec.into_records()
    }
}

fn closed_round(span: Record, round: u32, t: &RoundTiming) -> Record {
    Record {
        round,
        a: t.bidders,
        b: t.slowest_compute_us.min(u32::MAX as u64) as u32,
        c: t.awards.min(u16::MAX as u32) as u16,
        d: phase_code(t.phase) | (t.lanes.min(15) as u8) << LANES_SHIFT,
        ..span
    }
}

/// A report's round: a bid's, or the final allocation's it acknowledges (0 for others).
fn report_round(report: &Report) -> u32 {
    match report {
        Report::Bid { round, .. } | Report::Ack { round, .. } => *round,
        _ => 0,
    }
}

/// A report as a record's `c`.
pub fn report_code(report: &Report) -> u16 {
    match report {
        Report::Register { .. } => sent::REGISTER,
        Report::Ready => sent::READY,
        Report::Bid { .. } => sent::BID,
        Report::Ack { .. } => sent::ACK,
        Report::Goodbye => sent::GOODBYE,
    }
}

/// A robot's records.
pub struct RobotTrace {
    rec: Recorder,
}

/// What a robot had queued and whether it had left, before a message.
#[derive(Clone, Copy)]
pub struct Before {
    bid: Option<(u32, u32)>,
    queued: usize,
    exited: bool,
}

impl RobotTrace {
    /// A robot's trace into `rec`.
    pub fn new(rec: Recorder) -> Self {
        RobotTrace { rec }
    }

    /// The recorder, for the spans the robot records itself (its start-up).
    pub fn recorder(&mut self) -> &mut Recorder {
        &mut self.rec
    }

    /// The records (a file's stay in the file, too).
    pub fn into_recorder(self) -> Recorder {
        self.rec
    }

    /// The robot before it handles a message.
    pub fn before(robot: &Robot) -> Before {
        Before {
            bid: robot.queued_bid(),
            queued: robot.queued().count(),
            exited: robot.exit().is_some(),
        }
    }

    /// A message was handled from `start` to `end`: a bid computed, or the robot's part
    /// changed (the roster, the final allocation, the end), is recorded.
    pub fn handled(&mut self, robot: &Robot, before: Before, start: Instant, end: Instant) {
        let bid = robot.queued_bid();
        if let Some((round, compute_us)) = bid.filter(|_| bid != before.bid) {
            // The bid's own measurement splits the handling: decoding and the board's
            // update first, the bid's computation last.
            let end_ns = self.rec.ns(end);
            let start_ns = self.rec.ns(start);
            let computing = end_ns
                .saturating_sub(compute_us as u64 * 1000)
                .max(start_ns);
            self.rec.push(Record {
                round,
                ..Record::new(Kind::Decode, start_ns, computing)
            });
            self.rec.push(Record {
                round,
                a: compute_us,
                ..Record::new(Kind::Compute, computing, end_ns)
            });
            return;
        }
        let answered = robot.queued().count() > before.queued;
        let left = robot.exit().is_some() && !before.exited;
        if answered || left {
            let (c, round) = match robot.queued().last() {
                Some(r) if answered => (report_code(r), report_round(r)),
                _ => (0, 0),
            };
            let r = Record {
                c,
                round,
                ..self.rec.record(Kind::Handle, start, end)
            };
            self.rec.push(r);
        }
    }

    /// The robot's wait returned at `woken` and it handled `messages` until now.
    pub fn drained(&mut self, woken: Instant, messages: u32) {
        let r = Record {
            a: messages,
            ..self.rec.record(Kind::Drain, woken, Instant::now())
        };
        self.rec.push(r);
    }

    /// A report went out from `start` until now.
    pub fn sent(&mut self, report: &Report, start: Instant) {
        let round = report_round(report);
        let r = Record {
            c: report_code(report),
            round,
            ..self.rec.record(Kind::Send, start, Instant::now())
        };
        self.rec.push(r);
    }

    /// The robot's part ended now.
    pub fn exited(&mut self) {
        let now = Instant::now();
        let r = self.rec.record(Kind::Exit, now, now);
        self.rec.push(r);
    }
}
