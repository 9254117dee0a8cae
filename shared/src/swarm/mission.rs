//! A mission on the live swarm: the director plays the plan's events on the auctioneer as
//! the transport drives it (killing robot processes or threads itself for a loss by
//! killing), and records each event's before and after; the mission's report is made from
//! those records once the swarm is dismissed.

use super::{Progress, SwarmConfig, SwarmError, SwarmReport};
use crate::mission::{Change, How, Plan, When};
use rata_proto::coalition::{Roster, Slot};
use rata_proto::model::Scenario;
use rata_proto::protocol::Auctioneer;
use rata_proto::restarts::Certificate;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError, channel};
use std::thread::JoinHandle;
use std::time::Instant;

/// How long one step of the driver waits for the certificate the held swarm waits for.
const CERTIFICATE_POLL: std::time::Duration = std::time::Duration::from_millis(25);

/// The certificate of an event's situation, computed on a thread of its own beside the
/// repair's warm search.
struct Coming {
    /// The certificate, and the seconds it took.
    receiver: Receiver<(Option<Certificate>, f64)>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl Coming {
    fn start(situation: Scenario) -> Self {
        let (send, receiver) = channel();
        let stop = Arc::new(AtomicBool::new(false));
        let flag = stop.clone();
        let work = move || {
            // The repair's rounds, on the same cores, come first: the certificate (and the
            // helpers it starts, which inherit this) takes the time they leave.
            // SAFETY: setpriority on this thread's own id has no memory effects.
            unsafe {
                libc::setpriority(libc::PRIO_PROCESS, libc::gettid() as libc::id_t, 19);
            }
            let started = Instant::now();
            let c = rata_solvers::certificate::certificate(
                &situation,
                &rata_solvers::Cancel::on(&flag),
            );
            let _ = send.send((c, started.elapsed().as_secs_f64()));
        };
        let thread = std::thread::Builder::new()
            .name("repair certificate".into())
            .spawn(work)
            .expect("spawn the certificate's thread");
        Coming {
            receiver,
            stop,
            thread: Some(thread),
        }
    }
}

impl Drop for Coming {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// What the director has the driver do to a robot.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Order {
    /// End its process (SIGKILL) or thread, without a word.
    Kill(u32),
    /// Start it: a robot that joins.
    Spawn(u32),
}

/// The swarm at one moment: its allocation and its counters.
#[derive(Debug, Clone)]
pub struct Snapshot {
    /// When.
    pub at: Instant,
    /// Every robot's slot.
    pub slots: Vec<Slot>,
    /// Rounds so far (finals included).
    pub rounds: u32,
    /// Messages sent and received so far.
    pub messages: (u64, u64),
    /// The tasks and beliefs in force (None before the start).
    pub roster: Option<Roster>,
    /// Robots dropped so far.
    pub dropped: usize,
}

impl Snapshot {
    fn of(a: &Auctioneer, at: Instant) -> Self {
        Snapshot {
            at,
            slots: a.slots().to_vec(),
            rounds: a.rounds(),
            messages: a.messages(),
            roster: a.roster().cloned(),
            dropped: a.dropped().len(),
        }
    }
}

/// One event as it was played.
#[derive(Debug, Clone)]
pub struct Played {
    /// The plan's step.
    pub step: usize,
    /// When it was due.
    pub due: Instant,
    /// The swarm just before it was applied.
    pub before: Snapshot,
    /// The swarm once every robot confirmed the repair's warm allocation, while the
    /// certificate had still to say whether restarts follow (None: not steered, or never).
    pub held: Option<Snapshot>,
    /// The swarm once its repair settled (every robot confirmed it); None if it never did.
    pub settled: Option<Snapshot>,
    /// Seconds the situation's certificate took, beside the repair (None: not steered, or
    /// not in before the end).
    pub certificate_s: Option<f64>,
}

/// A repair no event asked for: a robot died (or stopped answering) while the swarm held.
#[derive(Debug, Clone)]
pub struct Fault {
    /// The last event played before it (None: it came after the first allocation).
    pub after_event: Option<usize>,
    /// When the driver first saw the swarm repairing.
    pub noticed: Instant,
    /// The swarm as it last held, before the fault.
    pub before: Snapshot,
    /// Robots dropped so far when it was noticed (those after, up to `settled`, are its).
    pub dropped_before: usize,
    /// The swarm once the repair settled; None if it never did.
    pub settled: Option<Snapshot>,
    /// The robots it lost, and why (once settled).
    pub lost: Vec<rata_proto::protocol::auctioneer::Dropped>,
}

/// Plays a plan's events on the auctioneer, one at a time, each once the swarm holds.
pub struct Director {
    plan: Plan,
    next: usize,
    /// When the first auction began: the start (the roster) out.
    pub auction_began: Option<Instant>,
    /// The first allocation, once every robot has confirmed it.
    pub first: Option<Snapshot>,
    /// CLOCK_MONOTONIC (ns) when the director saw the first allocation confirmed: a
    /// script's clock can place the report's times by it.
    pub first_clock_ns: Option<u64>,
    /// The events played, in order.
    pub played: Vec<Played>,
    /// Repairs no event asked for, in order.
    pub faults: Vec<Fault>,
    /// The last event is played and settled: the swarm is being dismissed.
    ending: bool,
    /// The last event's certificate, on its way.
    coming: Option<Coming>,
    /// An observation's situation, to certify once the robots' new beliefs are in.
    certify_once_admitted: Option<Scenario>,
}

impl Director {
    /// A director for `plan`.
    pub fn new(plan: Plan) -> Self {
        Director {
            plan,
            next: 0,
            auction_began: None,
            first: None,
            first_clock_ns: None,
            played: Vec::new(),
            faults: Vec::new(),
            ending: false,
            coming: None,
            certify_once_admitted: None,
        }
    }

    /// The plan it plays.
    pub fn plan(&self) -> &Plan {
        &self.plan
    }

    /// Most tasks the swarm ever has.
    pub fn max_tasks(&self) -> usize {
        self.plan.max_tasks()
    }

    /// The species of every robot the mission ever has (those past `initial` join later).
    pub fn robots(&self) -> &[u16] {
        &self.plan.robots
    }

    /// Robots at the start.
    pub fn initial(&self) -> usize {
        self.plan.initial()
    }

    /// Called at every step of the driver: once the swarm holds, records the settled
    /// allocation and plays the next event if it is due, or ends the mission after the
    /// last. `order` has the driver kill or start a robot's process or thread, and says
    /// whether it could.
    pub fn direct(
        &mut self,
        a: &mut Auctioneer,
        now: Instant,
        order: &mut dyn FnMut(Order) -> bool,
    ) {
        if self.auction_began.is_none() && a.roster().is_some() {
            self.auction_began = Some(now);
        }
        if !a.admitting()
            && let Some(situation) = self.certify_once_admitted.take()
        {
            let slots = a.slots().to_vec();
            self.coming = Some(certify(a, &situation, &slots));
        }
        if a.awaits_repair_certificate()
            && let Some(p) = self.played.last_mut()
        {
            p.held.get_or_insert_with(|| Snapshot::of(a, now));
        }
        self.hand_over(a, now);
        if !a.settled() {
            self.notice_fault(now);
            return;
        }
        if let Some(f) = self.faults.last_mut()
            && f.settled.is_none()
        {
            f.settled = Some(Snapshot::of(a, now));
            f.lost = a.dropped()[f.dropped_before.min(a.dropped().len())..].to_vec();
        }
        if self.first.is_none() {
            self.first_clock_ns = Some(crate::trace::clock::monotonic_ns());
        }
        let first = self.first.get_or_insert_with(|| Snapshot::of(a, now)).at;
        let mut last_settled = first;
        if let Some(p) = self.played.last_mut() {
            let s = p.settled.get_or_insert_with(|| Snapshot::of(a, now));
            last_settled = s.at;
        }
        let Some(step) = self.plan.steps.get(self.next) else {
            self.ending = a.end_mission(now);
            return;
        };
        let due = match step.when {
            When::AtMs(ms) => first + std::time::Duration::from_millis(ms),
            When::Settled => last_settled,
        };
        if now < due {
            return;
        }
        let before = Snapshot::of(a, now);
        match &step.change {
            Change::Lose {
                robots,
                how: How::Killed,
            } => {
                robots.iter().for_each(|&r| {
                    order(Order::Kill(r));
                });
                a.lose(now, robots, "killed by the mission");
            }
            Change::Lose {
                robots,
                how: How::Leaving,
            } => {
                a.release(now, robots);
            }
            Change::Revise { task_map } => {
                a.revise(now, step.situation.clone(), task_map);
            }
            Change::Observe { robots, noise } => {
                a.observe(now, robots, *noise);
            }
            Change::Join { robots } => {
                // Listening for them first: a registration is never early.
                a.admit(now, robots);
                for &r in robots {
                    if !order(Order::Spawn(r)) {
                        a.robot_lost(now, r, "its process could not be started");
                    }
                }
            }
        }
        if a.steers_repairs() {
            if let Change::Observe { .. } = step.change {
                // Its beliefs are not in yet: certified once they are.
                self.certify_once_admitted = Some(step.situation.clone());
            } else {
                let hit = step.change.damage(&before.slots);
                self.coming = Some(certify(a, &step.situation, &hit));
            }
        }
        self.played.push(Played {
            step: self.next,
            due,
            before,
            held: None,
            settled: None,
            certificate_s: None,
        });
        self.next += 1;
    }

    /// The swarm repairs though no event is in play: a fault (noted once).
    fn notice_fault(&mut self, now: Instant) {
        let event_in_play = self.played.last().is_some_and(|p| p.settled.is_none());
        let fault_open = self.faults.last().is_some_and(|f| f.settled.is_none());
        if event_in_play || fault_open || self.ending {
            return;
        }
        // The swarm as it last held: the latest settled allocation on record.
        let settled = self.played.iter().filter_map(|p| p.settled.as_ref());
        let faults = self.faults.iter().filter_map(|f| f.settled.as_ref());
        let latest = self.first.iter().chain(settled).chain(faults);
        let Some(before) = latest.max_by_key(|s| s.at) else {
            return;
        };
        self.faults.push(Fault {
            after_event: self.played.len().checked_sub(1),
            noticed: now,
            before: before.clone(),
            dropped_before: before.dropped,
            settled: None,
            lost: Vec::new(),
        });
    }

    /// The certificate, once the swarm holds the repair's warm allocation: only then is it
    /// looked at, so what it decides never depends on when it came.
    fn hand_over(&mut self, a: &mut Auctioneer, now: Instant) {
        if !a.awaits_repair_certificate() {
            if a.settled() {
                self.coming = None; // Its swarm is no more (a fault repaired it).
            }
            return;
        }
        let Some(c) = &self.coming else {
            return a.steer_repair(now, None); // None is coming.
        };
        // The swarm holds and nothing else is coming: wait on it here (a step at a time,
        // so Ctrl-C is still seen) rather than on the transport.
        let (certificate, seconds) = match c.receiver.recv_timeout(CERTIFICATE_POLL) {
            Ok(received) => received,
            Err(RecvTimeoutError::Timeout) => return,
            Err(RecvTimeoutError::Disconnected) => (None, 0.0),
        };
        if let Some(p) = self.played.last_mut() {
            p.certificate_s = Some(seconds);
        }
        self.coming = None;
        a.steer_repair(now, certificate);
    }
}

/// Starts the certificate of `situation` as the swarm stands: robots lost outside the plan
/// gone, beliefs as the robots hold them.
fn certify(a: &Auctioneer, situation: &Scenario, slots: &[Slot]) -> Coming {
    let roster = a.roster().expect("an event after the start");
    let (believed, _) = crate::mission::believed_situation(situation, roster, slots);
    Coming::start(believed)
}

/// The scenario the swarm's ids stand for at the end: every robot of the start (lost ones
/// included, as the report's robot lines name them), the tasks as the last event left them.
pub fn final_scenario(plan: &Plan) -> Scenario {
    let mut sc = plan.scenario.clone();
    if let Some(last) = plan.steps.last() {
        sc.tasks = last.situation.tasks.clone();
    }
    sc
}

/// Runs `plan` on a live swarm configured by `config` (its scenario and seed are the
/// plan's): the report of the whole run, its allocation the last, and the director's
/// records of every event. The references are not computed here (see `mission::report`).
pub fn run(
    config: &SwarmConfig,
    plan: Plan,
    interrupted: &AtomicBool,
    progress: &mut dyn FnMut(Progress),
) -> Result<(SwarmReport, Director), SwarmError> {
    let mut config = config.clone();
    config.scenario = plan.scenario.clone();
    config.seed = plan.seed;
    let mut director = Director::new(plan);
    let (mut report, mut trace) =
        super::run_directed(&config, interrupted, progress, Some(&mut director))?;
    if let Some(t) = &mut trace {
        mark_events(&mut t.auctioneer, &director.played);
    }
    // The run's report names the final tasks.
    let mut named = config.clone();
    named.scenario = final_scenario(director.plan());
    super::write_trace(&mut report, &named, trace)?;
    Ok((report, director))
}

/// Each event and its repair on the auctioneer's timeline.
fn mark_events(trace: &mut crate::trace::AuctioneerTrace, played: &[Played]) {
    use crate::trace::record::stretch;
    for p in played {
        if let Some(settled) = &p.settled {
            let rec = trace.recorder();
            let span = rec.record(crate::trace::Kind::Stretch, p.before.at, settled.at);
            let r = crate::trace::record::Record {
                c: stretch::REPAIR,
                a: p.step as u32,
                ..span
            };
            rec.push(r);
        }
    }
}
