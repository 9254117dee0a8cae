//! Fault injection for studies (`rata study --drop-robots`): a robot's link that dies after
//! it has delivered a given number of messages. In a process the robot then SIGKILLs itself
//! (the auctioneer sees the process exit, as when a robot is killed from outside); in a
//! thread the link fails, the thread ends, and the swarm tells the auctioneer at once.
//! Counting messages rather than time makes the moment the same on every run.

use super::{Link, TransportError};
use rata_proto::protocol::messages::Wake;
use std::time::Duration;

/// A link that fails (or kills its process) after a set number of messages: fault injection.
pub struct Dying<'a> {
    inner: &'a mut dyn Link,
    left: u32,
    /// Kill the process (true) or fail the link (false, a robot thread).
    kill_process: bool,
}

impl<'a> Dying<'a> {
    /// `inner`, dying after `after_messages` messages; by killing the process if
    /// `kill_process`, else by failing the link.
    pub fn new(inner: &'a mut dyn Link, after_messages: u32, kill_process: bool) -> Self {
        Dying {
            inner,
            left: after_messages,
            kill_process,
        }
    }

    fn die(&self) -> TransportError {
        if self.kill_process {
            kill_self();
        }
        TransportError::Injected
    }
}

fn kill_self() {
    // SAFETY: signalling our own process.
    unsafe {
        libc::kill(libc::getpid(), libc::SIGKILL);
    }
}

impl Link for Dying<'_> {
    fn send(
        &mut self,
        len: usize,
        write: &mut dyn FnMut(&mut [u8]),
        wake: &Wake,
        bulk: bool,
    ) -> Result<(), TransportError> {
        if self.left == 0 {
            return Err(self.die());
        }
        self.inner.send(len, write, wake, bulk)
    }
    fn drain(&mut self, on_message: &mut dyn FnMut(&[u8])) -> Result<(), TransportError> {
        if self.left == 0 {
            return Err(self.die());
        }
        // A message past the count kills the robot on arrival: swallowing it instead left
        // a robot alive and silent, asked to bid and never answering, so its auctioneer
        // dropped it only at the bid timeout instead of seeing it die.
        // The final allocation kills a robot still short of its count: one that computes
        // no bids (not its class's delegate, see `lanes::delegates`) sees only the start
        // and the final, and must still die before the auction ends.
        let (left, kill_process) = (&mut self.left, self.kill_process);
        let mut past_count = false;
        self.inner.drain(&mut |bytes| {
            if *left > 0 && is_final(bytes) {
                *left = 0;
            }
            if *left > 0 {
                *left -= 1;
                on_message(bytes);
            } else if !past_count {
                past_count = true;
                if kill_process {
                    kill_self();
                }
            }
        })?;
        if past_count {
            return Err(self.die());
        }
        Ok(())
    }
    fn wait(&mut self, timeout: Duration) -> Result<(), TransportError> {
        self.inner.wait(timeout)
    }
    fn peer_alive(&mut self) -> bool {
        self.inner.peer_alive()
    }
}

/// Where a robot freezes itself (SIGSTOP, as an operator or a stalled machine would freeze
/// it) in tests and soak runs: the first moment of a phase it takes part in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FreezeAt {
    /// Before it registers.
    Registration,
    /// On the first growth round it is asked to bid in, before bidding.
    Growth,
    /// On the first exchange round it is asked to bid in, before bidding.
    Exchange,
    /// On the final allocation, before acknowledging it.
    Final,
    /// On a mission's first repair: the first round, revised roster or call to leave after
    /// the swarm first holds (a final with `hold`), before handling it.
    Repair,
}

impl std::str::FromStr for FreezeAt {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "registration" => Ok(FreezeAt::Registration),
            "growth" => Ok(FreezeAt::Growth),
            "exchange" => Ok(FreezeAt::Exchange),
            "final" => Ok(FreezeAt::Final),
            "repair" => Ok(FreezeAt::Repair),
            _ => Err(format!(
                "expected registration, growth, exchange, final or repair, got {s:?}"
            )),
        }
    }
}

/// A robot's link that stops the robot's process when `at` comes (see `FreezeAt`). The
/// process goes on where it stopped once continued (SIGCONT).
pub struct Freezing<'a> {
    inner: &'a mut dyn Link,
    at: FreezeAt,
    robot: u32,
    frozen: bool,
    /// A final that holds the swarm has come (a mission's repair may follow).
    held: bool,
}

impl<'a> Freezing<'a> {
    /// Freezes at once for `FreezeAt::Registration` (nothing has been sent yet).
    pub fn new(inner: &'a mut dyn Link, at: FreezeAt, robot: u32) -> Self {
        let mut f = Freezing {
            inner,
            at,
            robot,
            frozen: false,
            held: false,
        };
        if at == FreezeAt::Registration {
            f.freeze();
        }
        f
    }

    fn freeze(&mut self) {
        self.frozen = true;
        // SAFETY: signalling our own process.
        unsafe {
            libc::kill(libc::getpid(), libc::SIGSTOP);
        }
    }
}

/// Whether announcement `bytes` is a final allocation (read before authentication: a
/// test harness).
fn is_final(bytes: &[u8]) -> bool {
    use rata_proto::protocol::messages::AnnouncementHead;
    let head = rata_proto::protocol::wire::peek_body::<AnnouncementHead>(bytes);
    matches!(head, Some(AnnouncementHead::Final))
}

/// Whether announcement `bytes` is robot `robot`'s moment to freeze at `at`, `held` once a
/// final that holds the swarm has come (and set by one).
fn is_the_moment(at: FreezeAt, robot: u32, held: &mut bool, bytes: &[u8]) -> bool {
    use rata_proto::bidding::Phase;
    use rata_proto::protocol::messages::Announcement;
    // A robot asked in a lane of the phase (read before authentication: a test harness).
    match rata_proto::protocol::wire::peek_body::<Announcement>(bytes) {
        Some(Announcement::Round { lanes, .. }) if at != FreezeAt::Repair => {
            lanes.iter().any(|l| {
                l.bidders.contains(robot)
                    && match at {
                        FreezeAt::Growth => l.phase == Phase::Growth,
                        FreezeAt::Exchange => l.phase != Phase::Growth,
                        _ => false,
                    }
            })
        }
        Some(Announcement::Final { hold, .. }) => {
            *held |= hold;
            at == FreezeAt::Final
        }
        Some(
            Announcement::Round { .. }
            | Announcement::Revise { .. }
            | Announcement::Leave { .. }
            | Announcement::Observe { .. },
        ) => at == FreezeAt::Repair && *held,
        _ => false,
    }
}

impl Link for Freezing<'_> {
    fn send(
        &mut self,
        len: usize,
        write: &mut dyn FnMut(&mut [u8]),
        wake: &Wake,
        bulk: bool,
    ) -> Result<(), TransportError> {
        self.inner.send(len, write, wake, bulk)
    }
    fn drain(&mut self, on_message: &mut dyn FnMut(&[u8])) -> Result<(), TransportError> {
        let mut moment = false;
        let (frozen, at, robot, held) = (self.frozen, self.at, self.robot, &mut self.held);
        let mut is_moment = |bytes: &[u8]| !frozen && is_the_moment(at, robot, held, bytes);
        let mut held: Vec<Vec<u8>> = Vec::new();
        self.inner.drain(&mut |bytes| {
            if moment || is_moment(bytes) {
                // From the moment on, hold the messages until after the freeze.
                moment = true;
                held.push(bytes.to_vec());
            } else {
                on_message(bytes);
            }
        })?;
        if moment {
            self.freeze();
        }
        held.iter().for_each(|b| on_message(b));
        Ok(())
    }
    fn wait(&mut self, timeout: Duration) -> Result<(), TransportError> {
        self.inner.wait(timeout)
    }
    fn peer_alive(&mut self) -> bool {
        self.inner.peer_alive()
    }
}
