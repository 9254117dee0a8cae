//! What a process holds on its host while it makes a run's iceoryx2 services (the
//! auctioneer for its robots, or a gateway for its host's): the run's lock, its last words'
//! home, a watch on stuck segments; and, when it lets go, the run's files removed before
//! any of those. One sequence for both, in one order.

use super::ipc::{self, Heartbeat, Unsticker};
use super::last_words::Hosted;
use super::runtime::{RunLock, RuntimeError};
use std::time::Duration;

/// A run's premises on this host, held from before its services are made until after its
/// robots are reaped. Dropped, they remove what the run left once its robots are gone
/// (waiting `grace` for robots that leave by themselves), then let go of the rest.
pub struct Premises {
    run: u64,
    grace: Duration,
    // Dropped in this order, after the run's files are removed.
    unsticker: Unsticker,
    _hosted: Option<Hosted>,
    lock: RunLock,
}

impl Premises {
    /// Takes run `run`'s premises: what dead runs left goes first (live runs keep
    /// everything, this one's included once its lock is taken), then the lock.
    pub fn take(run: u64) -> Result<Self, RuntimeError> {
        ipc::cleanup_stale();
        let lock = RunLock::acquire(run)?;
        let hosted = ipc::host_run(run);
        // iceoryx2 can hang on a segment a robot killed mid-creation left half-made: while
        // the driver does not step, such segments are removed (see `ipc::Unsticker`).
        let unsticker = Unsticker::start(run);
        Ok(Premises {
            run,
            grace: Duration::ZERO,
            unsticker,
            _hosted: hosted,
            lock,
        })
    }

    /// The run's lock (its private directory).
    pub fn lock(&self) -> &RunLock {
        &self.lock
    }

    /// What the driver beats at each step.
    pub fn heartbeat(&self) -> Heartbeat {
        self.unsticker.heartbeat()
    }

    /// Lets go, having waited up to `grace` for robots that leave by themselves (robots
    /// started by hand; what a straggler keeps is removed by the next run's cleanup).
    pub fn release(mut self, grace: Duration) {
        self.grace = grace;
    }
}

impl Drop for Premises {
    fn drop(&mut self) {
        ipc::remove_run_files_when_alone(self.run, self.grace);
    }
}
