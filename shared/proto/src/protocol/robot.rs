//! A robot as a pure state machine (no I/O): it registers, confirms the start, bids in
//! every round it is asked in (from the board it is shown and its roster of beliefs),
//! acknowledges the final allocation, and exits.
//!
//! A robot gives up on the auctioneer only when its driver says the auctioneer is gone
//! (its process ended, its link closed): never for silence, since a live auctioneer may be
//! busy, and a swarm of thousands takes seconds to register.

use super::messages::{Announcement, AnnouncementHead, Bidders, LaneBoard, Report, Slots};
use super::wire::{self, AUCTIONEER, Credentials, Header, PROTOCOL_VERSION, Signed};
use crate::bidding::{Bid, Phase, best_bid};
use crate::coalition::{Belief, Board, Roster, Slot};
use crate::lanes::{MAX_LANES, delegates, lane_bids};
use std::collections::VecDeque;
use std::time::{Duration, Instant};

/// First repeat of a registration (the transport keeps no history: one sent before the
/// auctioneer listened is lost, which only a robot started by hand can do); each further
/// repeat waits twice as long, up to the most. Rare: thousands of robots repeating fast
/// would keep the auctioneer from the registrations that count.
pub const REGISTER_REPEAT: Duration = Duration::from_secs(1);
/// The most a registration repeat waits.
pub const REGISTER_REPEAT_MAX: Duration = Duration::from_secs(8);
/// After acknowledging the final allocation, how long to wait for the dismissal (it may be
/// lost) before leaving anyway: the allocation is final either way.
pub const DISMISS_GRACE: Duration = Duration::from_secs(5);

/// How a robot's part in a run ended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum RobotExit {
    /// Acknowledged the final allocation.
    Finished {
        /// The robot's task in it (None: unassigned).
        task: Option<usize>,
    },
    /// Told to stop.
    Stopped(String),
    /// The auctioneer dropped this robot.
    Dropped,
    /// The auctioneer is gone (its process ended, or its link closed).
    AuctioneerLost,
    /// The auction started without this robot.
    NotAdmitted,
    /// Left the mission when asked (and said goodbye).
    Left,
}

/// A robot's state machine: it registers, bids when asked, acknowledges the final
/// allocation and leaves when dismissed. No I/O: bytes go in through `handle_bytes`,
/// reports come out of `poll_transmit`, and time comes in as `now`.
pub struct Robot {
    run: u64,
    id: u32,
    keys: Credentials,
    belief: Belief,
    true_traits: Vec<f64>,
    /// The robot's own stream of randomness (`knowledge::robot_seed`), for observations.
    seed: u64,
    /// The last mission observation taken (0: none).
    observed: u32,
    roster: Option<Roster>,
    /// Per lane, the board of the last round we bid in there, and its slots' wire bytes,
    /// kept so the next round costs only its changes (found by comparing bytes).
    boards: Vec<Option<(Board, Vec<u8>)>>,
    exit: Option<RobotExit>,
    /// A round we were asked in before we had the roster (we missed the start).
    held_round: Option<Announcement>,
    /// Set once the final allocation came (acknowledged): the robot's task in it, and when.
    task: Option<(Option<usize>, Instant)>,
    /// The last final allocation said a mission goes on: wait for the dismissal, however
    /// long it takes.
    hold: bool,
    outbox: VecDeque<Report>,
    next_register: Option<Instant>,
    register_every: Duration,
    /// Messages refused: not ours, another run or version, forged, undecodable, of the
    /// wrong shape. (Rounds we are not asked in are ignored, not refused.)
    pub rejected: u64,
}

impl Robot {
    /// Robot `id` of run `run`, with its keys, belief, true traits and its own seed (that
    /// of its traits: `knowledge::robot_seed`); its registration is queued at `now`.
    pub fn new(
        run: u64,
        id: u32,
        keys: Credentials,
        (belief, true_traits): (Belief, Vec<f64>),
        seed: u64,
        now: Instant,
    ) -> Self {
        let mut r = Robot {
            run,
            id,
            keys,
            belief,
            true_traits,
            seed,
            observed: 0,
            roster: None,
            boards: vec![None; MAX_LANES],
            exit: None,
            held_round: None,
            task: None,
            hold: false,
            outbox: VecDeque::new(),
            next_register: Some(now),
            register_every: REGISTER_REPEAT,
            rejected: 0,
        };
        r.handle_timeout(now);
        r
    }

    /// The robot's id.
    pub fn id(&self) -> u32 {
        self.id
    }

    /// How the robot's part ended, once it has.
    pub fn exit(&self) -> Option<&RobotExit> {
        self.exit.as_ref()
    }

    /// The next report, signed with this robot's key.
    pub fn poll_transmit(&mut self) -> Option<Signed<Report>> {
        let message = self.outbox.pop_front()?;
        let header = Header {
            version: PROTOCOL_VERSION,
            run: self.run,
            sender: self.id,
        };
        let key = self.keys.robot.clone();
        Some(Signed {
            message,
            header,
            key,
        })
    }

    /// Whether the next report is a bid (drivers may hold bids back to emulate slow robots).
    pub fn next_is_bid(&self) -> bool {
        matches!(self.outbox.front(), Some(Report::Bid { .. }))
    }

    /// The reports waiting to be sent, oldest first.
    pub fn queued(&self) -> impl Iterator<Item = &Report> {
        self.outbox.iter()
    }

    /// The bid waiting to be sent, if any: its round and the computation it reported (us).
    pub fn queued_bid(&self) -> Option<(u32, u32)> {
        self.outbox.iter().find_map(|r| match r {
            Report::Bid {
                round, compute_us, ..
            } => Some((*round, *compute_us)),
            _ => None,
        })
    }

    /// When `handle_timeout` should next be called (none once the robot has exited).
    pub fn poll_timeout(&self) -> Option<Instant> {
        if self.exit.is_some() {
            return None;
        }
        let dismissal = (self.task.filter(|_| !self.hold)).map(|(_, at)| at + DISMISS_GRACE);
        match (self.next_register, dismissal) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        }
    }

    /// Acts on the deadlines passed at `now`: a registration repeat, or leaving when the
    /// dismissal did not come.
    pub fn handle_timeout(&mut self, now: Instant) {
        if self.exit.is_some() {
            return;
        }
        if let Some((task, at)) = self.task
            && !self.hold
            && now >= at + DISMISS_GRACE
        {
            self.exit = Some(RobotExit::Finished { task });
            return;
        }
        if let Some(at) = self.next_register
            && now >= at
        {
            self.outbox.push_back(Report::Register {
                belief: self.belief.clone(),
            });
            self.next_register = Some(now + self.register_every);
            self.register_every = (self.register_every * 2).min(REGISTER_REPEAT_MAX);
        }
    }

    /// The driver found the auctioneer gone.
    pub fn auctioneer_lost(&mut self) {
        if self.exit.is_none() {
            self.exit = Some(self.finished_or(RobotExit::AuctioneerLost));
        }
    }

    /// Finished if the final allocation was acknowledged, else `otherwise`.
    fn finished_or(&self, otherwise: RobotExit) -> RobotExit {
        match self.task {
            Some((task, _)) => RobotExit::Finished { task },
            None => otherwise,
        }
    }

    /// Takes one frame from the auctioneer, received at `now`: a frame that is not for this
    /// robot, forged or malformed is counted in `rejected` and otherwise ignored.
    pub fn handle_bytes(&mut self, now: Instant, bytes: &[u8]) {
        if self.exit.is_some() {
            return;
        }
        match wire::header_for(bytes, self.run) {
            Ok(h) if h.sender == AUCTIONEER => {}
            _ => return self.rejected += 1,
        }
        match wire::peek_body::<AnnouncementHead>(bytes) {
            // A round we are not asked in is none of our business: skip it unread. (After
            // a final allocation it means that allocation is being repaired: wait for the
            // next one rather than leave.)
            Some(AnnouncementHead::Round { asked, .. }) if !asked.contains(self.id) => {
                self.task = None;
                return;
            }
            // The start resent for a robot that missed it: a run has one roster, and we
            // have it and confirmed it. Decoding it again costs a millisecond per thousand
            // robots, paid by every robot that drains it, and a confirmation from each
            // would answer one robot's request with a thousand reports: authenticate it
            // only (a forgery is still counted).
            Some(AnnouncementHead::Start) if self.roster.is_some() => {
                if wire::authenticate(bytes, &self.keys.announcements).is_err() {
                    self.rejected += 1;
                }
                return;
            }
            _ => {}
        }
        match wire::open::<Announcement>(bytes, &self.keys.announcements) {
            Ok(a) => self.handle(now, a),
            Err(_) => self.rejected += 1,
        }
    }

    /// The slots of a round or the final allocation, if they fit our roster (every index
    /// into them is checked here, once).
    fn decode(&self, slots: &Slots) -> Option<Vec<Slot>> {
        let r = self.roster.as_ref()?;
        slots.decode(r.num_robots(), r.num_tasks())
    }

    /// Builds the first board (every robot out) and bids on it once, unasked and unsent:
    /// the first bid of a robot asleep since the start pays for its board and for its
    /// memory's first touches, and that should happen now, not on a round's critical path.
    fn warm_up(&mut self) {
        let roster = self.roster.as_ref().expect("called with a roster");
        let out = Slots::encode(&vec![Slot::Out; roster.num_robots()]);
        let me = self.id as usize;
        self.board_for(0, &out);
        if let (Some(roster), Some((board, _))) = (&self.roster, &self.boards[0]) {
            let _ = best_bid(roster, board, me, Phase::Growth, &[]);
        }
    }

    /// The board of lane `lane`'s `slots` (which must fit the roster): the lane's last one,
    /// brought up to date where they differ.
    fn board_for(&mut self, lane: usize, slots: &Slots) -> &Board {
        let roster = self.roster.as_ref().expect("a roster before any board");
        match &mut self.boards[lane] {
            Some((board, last)) => {
                let tasks = roster.num_tasks();
                let moved = last
                    .iter()
                    .zip(&slots.0)
                    .enumerate()
                    .filter(|(_, (a, b))| a != b);
                let changes: Vec<(usize, Slot)> = moved
                    .map(|(i, (_, &b))| {
                        (i, Slot::from_byte(b, tasks).expect("checked by the caller"))
                    })
                    .collect();
                board.set_changes(roster, &changes);
                last.copy_from_slice(&slots.0);
            }
            none => {
                let decoded = slots
                    .decode(roster.num_robots(), roster.num_tasks())
                    .expect("checked by the caller");
                *none = Some((Board::compute(roster, decoded), slots.0.clone()));
            }
        }
        &self.boards[lane].as_ref().expect("just set").0
    }

    /// Our bids in every lane of a round where we compute for a lead (of our class, as its
    /// delegate: see `lanes::delegates`), the lanes checked to fit.
    fn bid_in_lanes(&mut self, lanes: &[LaneBoard]) -> Vec<Vec<Bid>> {
        let roster = self.roster.as_ref().expect("checked by the caller");
        let Some(first) = lanes.first() else {
            return Vec::new();
        };
        let me = self.id;
        let mine = roster.class_of[me as usize];
        // Robots gone are gone in every lane.
        let slots = first.slots.decode(roster.num_robots(), roster.num_tasks());
        let delegate = delegates(roster, &slots.expect("checked by the caller"));
        let ours = |i: &&u32| {
            let class = roster.class_of[**i as usize];
            class == mine && delegate[class as usize] == me
        };
        // Per lane, its bidders and the leads among them we compute for.
        let work: Vec<(&LaneBoard, Vec<u32>, Vec<u32>)> = lanes
            .iter()
            .map(|lane| {
                let bidders = lane.bidders.ids();
                let leads = bidders.iter().filter(ours).copied().collect();
                (lane, bidders, leads)
            })
            .filter(|(_, _, leads): &(_, _, Vec<u32>)| !leads.is_empty())
            .collect();
        let mut out = Vec::new();
        for (lane, bidders, leads) in work {
            self.board_for(lane.lane as usize, &lane.slots);
            let roster = self.roster.as_ref().expect("checked by the caller");
            let board = &self.boards[lane.lane as usize]
                .as_ref()
                .expect("just made")
                .0;
            out.push(lane_bids(
                roster,
                board,
                lane.phase,
                leads.into_iter(),
                &bidders,
            ));
        }
        out
    }

    fn handle(&mut self, now: Instant, announcement: Announcement) {
        let me = self.id as usize;
        match announcement {
            Announcement::Start { roster } => {
                if self.roster.is_some() {
                    return; // resent for another robot (see handle_bytes)
                }
                self.take_roster(now, roster);
            }
            Announcement::Revise { roster } => {
                // Boards of the old roster are of no use under the new one.
                self.boards = vec![None; MAX_LANES];
                self.task = None;
                self.take_roster(now, roster);
            }
            Announcement::Leave { robots } => {
                if robots.contains(self.id) {
                    self.outbox.push_back(Report::Goodbye);
                    self.exit = Some(RobotExit::Left);
                }
            }
            Announcement::Observe {
                robots,
                noise,
                index,
            } => self.observe(now, &robots, noise, index),
            Announcement::Round {
                round,
                asked,
                lanes,
            } => {
                if self.roster.is_none() {
                    // Asked to bid but we missed the start: keep the round, ask again.
                    self.held_round = Some(Announcement::Round {
                        round,
                        asked,
                        lanes,
                    });
                    self.next_register = Some(now);
                    self.register_every = REGISTER_REPEAT;
                    self.handle_timeout(now);
                    return;
                }
                // A final allocation we confirmed is being repaired.
                self.task = None;
                // The one clock read a state machine makes: a measurement, not a decision.
                let computing = std::time::Instant::now();
                let roster = self.roster.as_ref().expect("checked above");
                if !lanes_fit(&lanes, &asked, roster) {
                    return self.rejected += 1;
                }
                if lanes
                    .first()
                    .is_some_and(|l| l.slots.0[me] == Slot::Gone.to_byte())
                {
                    self.exit = Some(RobotExit::Dropped);
                    return;
                }
                let lanes = self.bid_in_lanes(&lanes);
                let compute_us = computing.elapsed().as_micros().min(u32::MAX as u128) as u32;
                self.outbox.push_back(Report::Bid {
                    round,
                    lanes,
                    compute_us,
                });
            }
            Announcement::Final { round, slots, hold } => {
                if self.roster.is_none() {
                    // We never had the roster: we took no part.
                    self.exit = Some(RobotExit::NotAdmitted);
                    return;
                }
                let Some(slots) = self.decode(&slots) else {
                    return self.rejected += 1;
                };
                if slots[me] == Slot::Gone {
                    self.exit = Some(RobotExit::Dropped);
                    return;
                }
                let at = self.task.map_or(now, |(_, at)| at);
                self.task = Some((slots[me].task(), at));
                self.hold = hold;
                self.next_register = None;
                self.outbox.push_back(Report::Ack {
                    round,
                    true_traits: self.true_traits.clone(),
                });
            }
            Announcement::Dismiss => self.exit = Some(self.finished_or(RobotExit::NotAdmitted)),
            Announcement::Stop { reason } => self.exit = Some(RobotExit::Stopped(reason)),
        }
    }
}

impl Robot {
    /// A mission's observation: if we are asked (and have not taken this one), measure our
    /// traits again, update our belief and register with it until the roster has it.
    fn observe(&mut self, now: Instant, robots: &Bidders, noise: f64, index: u32) {
        let Some(roster) = &self.roster else {
            return;
        };
        if !robots.fits(roster.num_robots()) || crate::knowledge::check_obs_noise(noise).is_err() {
            return self.rejected += 1;
        }
        if !robots.contains(self.id) || index <= self.observed {
            return;
        }
        self.observed = index;
        let mut rng = crate::knowledge::observation_rng(self.seed, index);
        self.belief = crate::knowledge::observe(&self.belief, &self.true_traits, noise, &mut rng);
        // A final allocation we confirmed is being repaired.
        self.task = None;
        self.next_register = Some(now);
        self.register_every = REGISTER_REPEAT;
        self.handle_timeout(now);
    }

    /// The roster of a start or a revision: taken if it admits us as we are, and
    /// confirmed; a round held back for want of it is bid on now.
    fn take_roster(&mut self, now: Instant, roster: Roster) {
        let me = self.id as usize;
        let admitted = me < roster.num_robots() && *roster.belief(me) == self.belief;
        if !admitted {
            self.exit = Some(RobotExit::NotAdmitted);
            return;
        }
        self.roster = Some(roster);
        self.next_register = None;
        self.outbox.push_back(Report::Ready);
        self.warm_up();
        // A round that came before the start we missed: bid on it now.
        if let Some(round) = self.held_round.take() {
            self.handle(now, round);
        }
    }
}

/// Whether a round's lanes fit the roster: at most `MAX_LANES`, ascending and below it, each
/// board and bidder list of the swarm's size, and `asked` the robots asked in any of them
/// (every index into them is checked here, once).
fn lanes_fit(lanes: &[LaneBoard], asked: &Bidders, roster: &Roster) -> bool {
    let (n, m) = (roster.num_robots(), roster.num_tasks());
    let ascending = lanes.windows(2).all(|w| w[0].lane < w[1].lane);
    let each = lanes
        .iter()
        .all(|l| (l.lane as usize) < MAX_LANES && l.slots.fits(n, m) && l.bidders.fits(n));
    ascending && each && asked.fits(n)
}
