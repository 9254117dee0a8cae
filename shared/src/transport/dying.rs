//! Fault injection for studies (`rata study --drop-robots`): a robot's link that dies after
//! it has delivered a given number of messages. In a process the robot then SIGKILLs itself
//! (the auctioneer sees the process exit, as when a robot is killed from outside); in a
//! thread the link fails, the thread ends, and the swarm tells the auctioneer at once.
//! Counting messages rather than time makes the moment the same on every run.

use super::{Link, TransportError};
use crate::protocol::messages::Wake;
use std::time::Duration;

pub struct Dying<'a> {
    inner: &'a mut dyn Link,
    left: u32,
    /// Kill the process (true) or fail the link (false, a robot thread).
    kill_process: bool,
}

impl<'a> Dying<'a> {
    pub fn new(inner: &'a mut dyn Link, after_messages: u32, kill_process: bool) -> Self {
        Dying {
            inner,
            left: after_messages,
            kill_process,
        }
    }

    fn die(&self) -> TransportError {
        if self.kill_process {
            // SAFETY: signalling our own process.
            unsafe {
                libc::kill(libc::getpid(), libc::SIGKILL);
            }
        }
        TransportError("killed (fault injection)".into())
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
        let left = &mut self.left;
        self.inner.drain(&mut |bytes| {
            if *left > 0 {
                *left -= 1;
                on_message(bytes);
            }
        })
    }
    fn wait(&mut self, timeout: Duration) -> Result<(), TransportError> {
        self.inner.wait(timeout)
    }
    fn peer_alive(&mut self) -> bool {
        self.inner.peer_alive()
    }
}
