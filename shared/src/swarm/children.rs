//! A swarm's robot processes: each swarm waits only for its own children.
//!
//! `rata study --jobs N` runs several swarms as threads of one process, so no swarm may
//! reap "any child" (`waitpid(-1)`): it would take another swarm's robot, whose exit that
//! swarm then never sees, and whose pid it may later signal after the kernel reused it.
//! Each child gets a pidfd (it becomes readable when the child exits) registered in the
//! swarm's own epoll set: a check is one `epoll_wait` that names the exited children, and
//! each is then reaped by its own pid. Asking each of 2000 children in turn cost a tenth
//! of the auctioneer's time; this costs one system call per check plus one per exit.

use std::os::fd::{AsRawFd, FromRawFd, OwnedFd};
use std::process::{Child, ExitStatus};
use std::time::{Duration, Instant};

/// The robots' processes; killed and reaped on drop whatever happens.
pub(super) struct Children {
    running: Vec<Option<Child>>,
    /// Each child's pidfd while it is unreaped (None where the kernel has no pidfds).
    pidfds: Vec<Option<OwnedFd>>,
    epoll: Option<OwnedFd>,
}

fn pidfd_open(pid: u32) -> Option<OwnedFd> {
    // SAFETY: pidfd_open takes a pid and flags and returns a new descriptor or -1.
    let fd = unsafe { libc::syscall(libc::SYS_pidfd_open, pid as libc::pid_t, 0) };
    // SAFETY: a non-negative result is a descriptor we own.
    (fd >= 0).then(|| unsafe { OwnedFd::from_raw_fd(fd as i32) })
}

impl Children {
    pub(super) fn new() -> Self {
        // SAFETY: epoll_create1 returns a new descriptor or -1.
        let fd = unsafe { libc::epoll_create1(libc::EPOLL_CLOEXEC) };
        Children {
            running: Vec::new(),
            pidfds: Vec::new(),
            // SAFETY: a non-negative result is a descriptor we own.
            epoll: (fd >= 0).then(|| unsafe { OwnedFd::from_raw_fd(fd) }),
        }
    }

    /// Adds robot `running.len()`'s process.
    pub(super) fn push(&mut self, child: Child) {
        let index = self.running.len();
        let pidfd = self.epoll.as_ref().and_then(|ep| {
            let fd = pidfd_open(child.id())?;
            let mut event = libc::epoll_event {
                events: libc::EPOLLIN as u32,
                u64: index as u64,
            };
            // SAFETY: both descriptors are open; the event is read during the call only.
            let added = unsafe {
                libc::epoll_ctl(
                    ep.as_raw_fd(),
                    libc::EPOLL_CTL_ADD,
                    fd.as_raw_fd(),
                    &mut event,
                )
            };
            (added == 0).then_some(fd)
        });
        self.running.push(Some(child));
        self.pidfds.push(pidfd);
    }

    /// The process ids, in robot order.
    pub(super) fn pids(&self) -> Vec<u32> {
        self.running.iter().flatten().map(Child::id).collect()
    }

    /// Robots whose process has exited since the last call, with how it ended.
    pub(super) fn exited(&mut self) -> Vec<(u32, ExitStatus)> {
        let ready = match &self.epoll {
            Some(ep) if self.pidfds.iter().all(Option::is_some) => ready(ep, self.running.len()),
            // No pidfds here (or one could not be made): ask each child.
            _ => (0..self.running.len()).collect(),
        };
        let mut out = Vec::new();
        for id in ready {
            let Some(child) = self.running[id].as_mut() else {
                continue;
            };
            // waitpid on this child's own pid; the status is kept by `Child` from here on.
            if let Ok(Some(status)) = child.try_wait() {
                // Closing the pidfd takes it out of the epoll set.
                if self.pidfds[id].take().is_some() || self.epoll.is_none() {
                    out.push((id as u32, status));
                }
            }
        }
        out
    }

    /// Waits up to `grace` for every child, then kills the rest; returns how many were
    /// killed. Only this swarm's own children are signalled, each unreaped until then.
    pub(super) fn reap(&mut self, grace: Duration) -> usize {
        let deadline = Instant::now() + grace;
        let mut killed = 0;
        for child in self.running.iter_mut().flatten() {
            loop {
                match child.try_wait() {
                    Ok(Some(_)) => break,
                    Ok(None) if Instant::now() < deadline => {
                        std::thread::sleep(Duration::from_millis(5))
                    }
                    _ => {
                        let _ = child.kill();
                        let _ = child.wait();
                        killed += 1;
                        break;
                    }
                }
            }
        }
        self.running.clear();
        self.pidfds.clear();
        killed
    }
}

/// The children whose pidfd is readable (exited), without blocking: at most 256 a call;
/// the rest are named by the next one.
fn ready(epoll: &OwnedFd, children: usize) -> Vec<usize> {
    let mut events = vec![libc::epoll_event { events: 0, u64: 0 }; children.clamp(1, 256)];
    // SAFETY: the buffer holds `events.len()` events; timeout 0 never blocks.
    let n = unsafe {
        libc::epoll_wait(
            epoll.as_raw_fd(),
            events.as_mut_ptr(),
            events.len() as i32,
            0,
        )
    };
    let n = n.max(0) as usize;
    events[..n].iter().map(|e| e.u64 as usize).collect()
}

impl Drop for Children {
    fn drop(&mut self) {
        self.reap(Duration::ZERO);
    }
}
