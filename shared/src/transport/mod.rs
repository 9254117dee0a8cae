//! Transports move framed messages between the auctioneer and the robots; the drivers here
//! run the sans-IO state machines over any of them.

pub mod channels;
pub mod dying;
#[cfg(feature = "zenoh")]
pub mod hosts;
pub mod ipc;
pub mod last_words;
pub mod premises;
pub mod runtime;
#[cfg(feature = "zenoh")]
pub mod zenoh;

use crate::trace::{AuctioneerTrace, RobotTrace};
use rata_proto::protocol::messages::Wake;
use rata_proto::protocol::wire::Signed;
use rata_proto::protocol::{Auctioneer, Robot};
use serde::Serialize;
use std::time::{Duration, Instant};

/// Any error, as a source kept inside another.
pub type BoxError = Box<dyn std::error::Error + Send + Sync>;

/// A transport failed: what it was doing, and why (the underlying error kept as the source).
#[derive(Debug, thiserror::Error)]
pub enum TransportError {
    /// An iceoryx2 call failed.
    #[error("iceoryx2: {what}: {source:?}")]
    Iceoryx2 {
        /// What the transport was doing.
        what: String,
        /// iceoryx2's error.
        #[source]
        source: BoxError,
    },
    /// A zenoh call failed.
    #[error("zenoh: {what}: {source}")]
    Zenoh {
        /// What the transport was doing.
        what: String,
        /// zenoh's error.
        #[source]
        source: BoxError,
    },
    /// A file of the run (or /dev/shm) could not be read or written.
    #[error("{what}: {source}")]
    Io {
        /// The file or directory.
        what: String,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
    /// The per-user directory or the run's lock could not be had.
    #[error(transparent)]
    Runtime(#[from] runtime::RuntimeError),
    /// The other side's end of the link is gone (a channel robot whose auctioneer left).
    #[error("the auctioneer is gone")]
    PeerGone,
    /// A fault injected by a test killed the link.
    #[error("killed (fault injection)")]
    Injected,
    /// /dev/shm has no room for the run's shared-memory segments.
    #[error("/dev/shm is full: no room for the run's shared-memory segments")]
    SharedMemoryFull,
    /// The transport asked for is not in this build.
    #[error("this build has no {0} transport")]
    NotBuilt(&'static str),
    /// No auctioneer answered at the address given within the time given.
    #[error("{transport}: no auctioneer of run {run:016x} at {at} within {seconds:.1} s")]
    NoAuctioneer {
        /// The transport that looked (`zenoh`).
        transport: &'static str,
        /// The run whose auctioneer was looked for.
        run: u64,
        /// Where it was looked for.
        at: String,
        /// How long it was waited for, in seconds.
        seconds: f64,
    },
}

/// One side's connection: the auctioneer's broadcast and inbox, or a robot's.
pub trait Link {
    /// Sends one message of `len` bytes that `write` puts into the transport's buffer
    /// (for iceoryx2, a loaned shared-memory slice: no copy). `wake` says whom to wake for
    /// it; others may receive it too, and see it when they next look. `bulk` marks a large,
    /// rare message (the roster), which a transport may carry apart.
    fn send(
        &mut self,
        len: usize,
        write: &mut dyn FnMut(&mut [u8]),
        wake: &Wake,
        bulk: bool,
    ) -> Result<(), TransportError>;
    /// Hands every message that has arrived to `on_message`, without blocking.
    fn drain(&mut self, on_message: &mut dyn FnMut(&[u8])) -> Result<(), TransportError>;
    /// Blocks until a message may have arrived or `timeout` has passed.
    fn wait(&mut self, timeout: Duration) -> Result<(), TransportError>;
    /// A robot's view: whether the auctioneer is still there (its process holds the run's
    /// lock, its end of the link is open). The auctioneer's side always answers true.
    fn peer_alive(&mut self) -> bool {
        true
    }
    /// Whether a robot's trace goes over this link (`hand_over_trace`): only a link that
    /// may cross hosts carries it; on one host the auctioneer reads the robot's file, and
    /// the robot need not seal its track for nothing.
    fn carries_traces(&self) -> bool {
        false
    }
    /// A robot hands its trace (sealed, see `trace::handover`) to the auctioneer at its
    /// end, where `carries_traces`.
    fn hand_over_trace(&mut self, _sealed: &[u8]) -> Result<(), TransportError> {
        Ok(())
    }
}

/// A robot's zenoh link to the auctioneer at `locator` (the `zenoh` feature; an error in
/// a build without it).
pub fn zenoh_robot(
    run: u64,
    robot: u32,
    locator: &str,
    config_file: Option<std::path::PathBuf>,
    timeout: Duration,
) -> Result<Box<dyn Link>, TransportError> {
    #[cfg(feature = "zenoh")]
    {
        let endpoint = zenoh::Endpoint {
            locator: locator.to_string(),
            config_file,
        };
        zenoh::RobotLink::connect(run, robot, &endpoint, timeout)
            .map(|l| Box::new(l) as Box<dyn Link>)
    }
    #[cfg(not(feature = "zenoh"))]
    {
        let _ = (run, robot, locator, config_file, timeout);
        Err(TransportError::NotBuilt("zenoh"))
    }
}

/// Sends one signed message.
pub fn send_signed<T: Serialize>(
    link: &mut dyn Link,
    signed: &Signed<T>,
    wake: &Wake,
    bulk: bool,
) -> Result<(), TransportError> {
    link.send(signed.len(), &mut |buf| signed.write(buf), wake, bulk)
}

/// Longest the auctioneer sleeps without looking at its stop condition (Ctrl-C, robots'
/// processes): a robot that dies while the auctioneer waits for its bid is noticed within
/// this.
const AUCTIONEER_POLL: Duration = Duration::from_millis(25);
/// Longest a robot sleeps: it is woken when asked to bid, so this only paces its checks of
/// its own stop conditions and of its auctioneer's life (a spawned robot is ended by the
/// kernel when its auctioneer dies; this is for robots started by hand). Each robot's
/// period is spread over +-25% by its id: thousands of robots started together and polling
/// in step would stall the auction once a period.
const ROBOT_POLL: Duration = Duration::from_millis(2000);

fn robot_poll(id: u32) -> Duration {
    let spread = rata_proto::knowledge::robot_seed(0x9011, id) % 501; // 0..=500 per mille
    ROBOT_POLL.mul_f64(0.75 + spread as f64 / 1000.0)
}

fn until(deadline: Option<Instant>, now: Instant, poll: Duration) -> Duration {
    deadline
        .map_or(poll, |d| d.saturating_duration_since(now))
        .min(poll)
}

/// Runs the auctioneer until it is done. `interrupted` is polled at least every 50 ms; once
/// it answers true the robots are told to stop. `supervise` sees the state after every step
/// (to report progress, or to tell it of robots known dead). `trace`, if given, records
/// every step.
pub fn drive_auctioneer(
    auctioneer: &mut Auctioneer,
    link: &mut dyn Link,
    interrupted: &dyn Fn() -> bool,
    supervise: &mut dyn FnMut(&mut Auctioneer),
    mut trace: Option<&mut AuctioneerTrace>,
) -> Result<(), TransportError> {
    let mut pause = Pause::new(Instant::now());
    loop {
        let now = Instant::now();
        let grace = pause.grace(now);
        if grace.is_none() && auctioneer.poll_timeout().is_some_and(|t| t <= now) {
            // What came before the deadline counts: a driver descheduled or stopped past
            // it must read what is waiting before it drops robots as silent.
            drain_into(auctioneer, link, trace.as_deref_mut())?;
        }
        let now = Instant::now();
        if grace.is_none() {
            auctioneer.handle_timeout(now);
        }
        if interrupted() {
            auctioneer.stop(now, "interrupted");
        }
        flush_traced(auctioneer, link, trace.as_deref_mut())?;
        supervise(auctioneer);
        if let Some(t) = trace.as_deref_mut() {
            t.stepped(auctioneer, now);
        }
        flush_traced(auctioneer, link, trace.as_deref_mut())?;
        if auctioneer.is_done() {
            return Ok(());
        }
        let wait = until(
            grace.or(auctioneer.poll_timeout()),
            Instant::now(),
            AUCTIONEER_POLL,
        );
        pause.waiting(Instant::now(), wait);
        link.wait(wait)?;
        drain_into(auctioneer, link, trace.as_deref_mut())?;
    }
}

/// The auctioneer's driver away far longer than it meant to be (stopped by SIGSTOP, or
/// descheduled): past it, the deadlines that passed meanwhile are no fault of the robots.
const PAUSED: Duration = Duration::from_millis(500);
/// After such a pause, the robots get this long to answer what was sent before it (or
/// during it, half-sent) before any deadline is acted on.
const PAUSE_GRACE: Duration = Duration::from_secs(1);

/// Notices the driver's own pauses: a step's work, or its wait past what it asked for,
/// taking longer than `PAUSED`.
struct Pause {
    /// When the step began, or when its wait should end.
    mark: Instant,
    grace_until: Option<Instant>,
}

impl Pause {
    fn new(now: Instant) -> Self {
        Pause {
            mark: now,
            grace_until: None,
        }
    }

    fn check(&mut self, now: Instant) {
        if now.saturating_duration_since(self.mark) > PAUSED {
            self.grace_until = Some(now + PAUSE_GRACE);
        }
    }

    /// The step's work is done: it waits `wait` from `now`.
    fn waiting(&mut self, now: Instant, wait: Duration) {
        self.check(now);
        self.mark = now + wait;
    }

    /// At the top of a step: the end of the grace the robots have, if in one.
    fn grace(&mut self, now: Instant) -> Option<Instant> {
        self.check(now);
        self.mark = now;
        self.grace_until.filter(|&g| now < g)
    }
}

/// Hands the auctioneer every message that has arrived, each at the moment it is handled.
pub fn drain_into(
    auctioneer: &mut Auctioneer,
    link: &mut dyn Link,
    mut trace: Option<&mut AuctioneerTrace>,
) -> Result<(), TransportError> {
    link.drain(&mut |bytes| {
        let now = Instant::now();
        auctioneer.handle_bytes(now, bytes);
        if let Some(t) = trace.as_deref_mut() {
            t.handled(auctioneer, bytes, now, Instant::now());
        }
    })
}

/// Sends everything the auctioneer has queued.
pub fn flush(auctioneer: &mut Auctioneer, link: &mut dyn Link) -> Result<(), TransportError> {
    flush_traced(auctioneer, link, None)
}

/// Sends everything the auctioneer has queued, each send recorded in `trace`.
pub fn flush_traced(
    auctioneer: &mut Auctioneer,
    link: &mut dyn Link,
    mut trace: Option<&mut AuctioneerTrace>,
) -> Result<(), TransportError> {
    while let Some((signed, wake)) = auctioneer.poll_transmit() {
        let start = Instant::now();
        send_signed(link, &signed, &wake, signed.message.is_bulk())?;
        if let Some(t) = trace.as_deref_mut() {
            t.sent(&signed.message, &wake, auctioneer.num_robots(), start);
        }
    }
    Ok(())
}

/// Why a robot's driver returned.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum RobotEnd {
    /// The state machine exited (see `Robot::exit`).
    Exited,
    /// `quit` answered true (a signal, or the parent process died).
    Quit,
}

/// Runs a robot until it exits. `bid_delay` holds every bid back this long, emulating a
/// robot's slower computation or link. `trace`, if given, records what it does.
pub fn drive_robot(
    robot: &mut Robot,
    link: &mut dyn Link,
    quit: &dyn Fn() -> bool,
    bid_delay: Duration,
    mut trace: Option<&mut RobotTrace>,
) -> Result<RobotEnd, TransportError> {
    let poll = robot_poll(robot.id());
    let mut next_life_check = Instant::now();
    loop {
        let now = Instant::now();
        robot.handle_timeout(now);
        if now >= next_life_check {
            next_life_check = now + poll;
            if !link.peer_alive() {
                robot.auctioneer_lost();
            }
        }
        loop {
            if robot.next_is_bid() && !bid_delay.is_zero() {
                std::thread::sleep(bid_delay);
            }
            let Some(signed) = robot.poll_transmit() else {
                break;
            };
            let start = Instant::now();
            send_signed(link, &signed, &Wake::All, false)?;
            if let Some(t) = trace.as_deref_mut() {
                t.sent(&signed.message, start);
            }
        }
        if robot.exit().is_some() {
            if let Some(t) = trace.as_deref_mut() {
                t.exited();
            }
            return Ok(RobotEnd::Exited);
        }
        if quit() {
            return Ok(RobotEnd::Quit);
        }
        link.wait(until(robot.poll_timeout(), Instant::now(), poll))?;
        let woken = Instant::now();
        let mut messages = 0;
        link.drain(&mut |bytes| {
            let now = Instant::now();
            let before = trace.as_ref().map(|_| RobotTrace::before(robot));
            robot.handle_bytes(now, bytes);
            messages += 1;
            if let (Some(t), Some(before)) = (trace.as_deref_mut(), before) {
                t.handled(robot, before, now, Instant::now());
            }
        })?;
        if let Some(t) = trace.as_deref_mut().filter(|_| messages > 0) {
            t.drained(woken, messages);
        }
    }
}
