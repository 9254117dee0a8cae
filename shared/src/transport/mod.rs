//! Transports move encoded messages between the auctioneer and the robots; the drivers here
//! run the sans-IO state machines over any of them.

pub mod channels;
pub mod ipc;

use crate::protocol::codec;
use crate::protocol::messages::{Report, Wake};
use crate::protocol::{Auctioneer, Robot};
use std::fmt;
use std::time::{Duration, Instant};

#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TransportError(pub String);

impl fmt::Display for TransportError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for TransportError {}

/// One side's connection: the auctioneer's broadcast and inbox, or a robot's.
pub trait Link {
    /// Sends one message of `len` bytes that `write` puts into the transport's buffer
    /// (for iceoryx2, a loaned shared-memory slice: no copy). Every reader receives it;
    /// `wake` says whom to wake for it (the others see it when they next look).
    fn send(
        &mut self,
        len: usize,
        write: &mut dyn FnMut(&mut [u8]),
        wake: &Wake,
    ) -> Result<(), TransportError>;
    /// Hands every message that has arrived to `on_message`, without blocking.
    fn drain(&mut self, on_message: &mut dyn FnMut(&[u8])) -> Result<(), TransportError>;
    /// Blocks until a message may have arrived or `timeout` has passed.
    fn wait(&mut self, timeout: Duration) -> Result<(), TransportError>;
}

/// Longest the auctioneer sleeps without looking at its stop condition (Ctrl-C, robots'
/// processes).
const AUCTIONEER_POLL: Duration = Duration::from_millis(50);
/// Longest a robot sleeps: it is woken when asked to bid, so this only paces its checks of
/// its own stop conditions and the board it was not woken for. Hundreds of robots polling
/// faster would cost the two cores more than they save.
const ROBOT_POLL: Duration = Duration::from_millis(250);

fn until(deadline: Option<Instant>, now: Instant, poll: Duration) -> Duration {
    deadline
        .map_or(poll, |d| d.saturating_duration_since(now))
        .min(poll)
}

/// Runs the auctioneer until it is done. `interrupted` is polled at least every 50 ms; once
/// it answers true the robots are told to stop. `supervise` sees the state after every step
/// (to report progress, or to tell it of robots known dead).
pub fn drive_auctioneer(
    auctioneer: &mut Auctioneer,
    link: &mut dyn Link,
    interrupted: &dyn Fn() -> bool,
    supervise: &mut dyn FnMut(&mut Auctioneer),
) -> Result<(), TransportError> {
    loop {
        let now = Instant::now();
        auctioneer.handle_timeout(now);
        if interrupted() {
            auctioneer.stop(now, "interrupted");
        }
        flush(auctioneer, link, now)?;
        supervise(auctioneer);
        flush(auctioneer, link, Instant::now())?;
        if auctioneer.is_done() {
            return Ok(());
        }
        link.wait(until(
            auctioneer.poll_timeout(),
            Instant::now(),
            AUCTIONEER_POLL,
        ))?;
        link.drain(&mut |bytes| auctioneer.handle_bytes(Instant::now(), bytes))?;
    }
}

/// Sends everything the auctioneer has queued.
pub fn flush(
    auctioneer: &mut Auctioneer,
    link: &mut dyn Link,
    now: Instant,
) -> Result<(), TransportError> {
    while let Some((message, wake)) = auctioneer.poll_transmit(now) {
        let len = codec::encoded_len(&message);
        link.send(
            len,
            &mut |buf| {
                codec::encode_into(&message, buf);
            },
            &wake,
        )?;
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
/// robot's slower computation or link.
pub fn drive_robot(
    robot: &mut Robot,
    link: &mut dyn Link,
    quit: &dyn Fn() -> bool,
    bid_delay: Duration,
) -> Result<RobotEnd, TransportError> {
    loop {
        let now = Instant::now();
        robot.handle_timeout(now);
        while let Some(message) = robot.poll_transmit() {
            if matches!(message.body, Report::Bid { .. }) && !bid_delay.is_zero() {
                std::thread::sleep(bid_delay);
            }
            let len = codec::encoded_len(&message);
            link.send(
                len,
                &mut |buf| {
                    codec::encode_into(&message, buf);
                },
                &Wake::All,
            )?;
        }
        if robot.exit().is_some() {
            return Ok(RobotEnd::Exited);
        }
        if quit() {
            return Ok(RobotEnd::Quit);
        }
        link.wait(until(robot.poll_timeout(), Instant::now(), ROBOT_POLL))?;
        link.drain(&mut |bytes| robot.handle_bytes(Instant::now(), bytes))?;
    }
}
