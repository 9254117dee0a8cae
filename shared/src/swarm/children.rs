//! A swarm's robot processes: each swarm waits only for its own children.
//!
//! `rata study --jobs N` runs several swarms as threads of one process, so no swarm may
//! reap "any child" (`waitpid(-1)`): it would take another swarm's robot, whose exit that
//! swarm then never sees, and whose pid it may later signal after the kernel reused it.
//! Each swarm's robots share a process group of their own (the first robot's; not the
//! terminal's, so Ctrl-C reaches only the auctioneer, which stops them in order), and a
//! check is `waitpid(-group, WNOHANG)` until it has nothing, and no descriptor per robot (a
//! pidfd each would take 2000 more at the 2000-robot cap, past this machine's hard limit of
//! 20000). The kernel looks at every child for each such call (28.7 us at 2000 children,
//! 2.4 us at 100, measured here), so a check comes at most every `CHECK_EVERY`: drivers
//! that check at every step would pay it several times a round.
//!
//! The group lives as long as any of its processes, zombies included, and nothing is
//! reaped while robots are being spawned, so every robot can join it even if the first
//! one has already exited.

use std::io::Write;
use std::os::unix::process::CommandExt;
use std::path::Path;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// Spawns `agent` with `args` into process group `group` (0: a new one), with none of our
/// descriptors (iceoryx2 opens them without close-on-exec), and `keys` through a pipe on
/// its standard input (never in its arguments).
///
/// Our descriptors are marked close-on-exec here, in this process, rather than in the child
/// between fork and exec: a `pre_exec` hook would make the standard library fork, copying
/// the page tables of every segment mapped so far (spawning grew quadratic), where without
/// one it uses posix_spawn.
pub(crate) fn spawn(
    agent: &Path,
    args: &[String],
    keys: &str,
    group: i32,
) -> std::io::Result<Child> {
    crate::transport::runtime::cloexec_above_stderr()?;
    let mut child = Command::new(agent)
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::null())
        .process_group(group)
        .spawn()?;
    let mut stdin = child.stdin.take().expect("piped stdin");
    // A robot that died already cannot take its keys (a broken pipe): its exit is noticed
    // like any other.
    let _ = stdin.write_all(keys.as_bytes());
    Ok(child)
}

/// The robots' processes; killed and reaped on drop whatever happens.
pub(crate) struct Children {
    running: Vec<Option<Child>>,
    /// Robot id by process id.
    ids: std::collections::HashMap<u32, usize>,
    /// The robots' process group (the first robot's pid).
    group: Option<u32>,
    /// When `exited` last looked.
    checked_at: Option<Instant>,
}

/// Shortest time between two looks for exited robots: a death is noticed within it.
const CHECK_EVERY: Duration = Duration::from_millis(5);

impl Children {
    pub(crate) fn new() -> Self {
        Children {
            running: Vec::new(),
            ids: std::collections::HashMap::new(),
            group: None,
            checked_at: None,
        }
    }

    /// The process group the next robot joins (0: a new one, for the first).
    pub(crate) fn group(&self) -> i32 {
        self.group.map_or(0, |g| g as i32)
    }

    /// Adds robot `id`'s process.
    pub(crate) fn push(&mut self, id: u32, child: Child) {
        self.group.get_or_insert(child.id());
        self.ids.insert(child.id(), id as usize);
        let id = id as usize;
        if self.running.len() <= id {
            self.running.resize_with(id + 1, || None);
        }
        self.running[id] = Some(child);
    }

    /// The process ids, in robot order.
    pub(crate) fn pids(&self) -> Vec<u32> {
        self.running.iter().flatten().map(Child::id).collect()
    }

    /// Kills robot `id`'s process (SIGKILL), if it still runs; its exit is noticed by
    /// `exited` like any other.
    pub(crate) fn kill(&mut self, id: u32) {
        if let Some(Some(child)) = self.running.get_mut(id as usize) {
            let _ = child.kill();
        }
    }

    /// Robots whose process has exited since the last look, with how it ended; nothing if
    /// the last look was less than `CHECK_EVERY` ago.
    pub(crate) fn exited(&mut self) -> Vec<(u32, ExitStatus)> {
        use std::os::unix::process::ExitStatusExt;
        let Some(group) = self.group else {
            return Vec::new();
        };
        if self.checked_at.is_some_and(|t| t.elapsed() < CHECK_EVERY) {
            return Vec::new();
        }
        self.checked_at = Some(Instant::now());
        let mut out = Vec::new();
        loop {
            let mut status = 0;
            // SAFETY: waitpid on this swarm's own process group, not blocking.
            let pid = unsafe { libc::waitpid(-(group as libc::pid_t), &mut status, libc::WNOHANG) };
            if pid <= 0 {
                return out;
            }
            if let Some(id) = self.ids.remove(&(pid as u32)) {
                // Reaped already: the handle must never signal or wait on that pid again.
                self.running[id] = None;
                out.push((id as u32, ExitStatus::from_raw(status)));
            }
        }
    }

    /// Waits up to `grace` for every child, then kills the rest; returns how many were
    /// killed. Only this swarm's own children are signalled, each unreaped until then.
    pub(crate) fn reap(&mut self, grace: Duration) -> usize {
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
        self.ids.clear();
        killed
    }
}

impl Drop for Children {
    fn drop(&mut self) {
        self.reap(Duration::ZERO);
    }
}
