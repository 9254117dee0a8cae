//! What a swarm of robot processes needs from the machine, checked before the first robot
//! starts: shared memory, processes, and (raised where it can be) open files. A swarm that
//! would run out part-way through its start-up refuses with the numbers instead; one that
//! ran out used to lose half its robots and call the rest a run.

use super::{SwarmConfig, SwarmError, TransportKind};
use crate::transport::{ipc, runtime};

/// Threads a robot process runs (its main thread and its signal thread), plus a margin for
/// whatever else of this user starts meanwhile.
const TASKS_PER_ROBOT: u64 = 2;
const TASK_MARGIN: u64 = 64;

/// Bytes of /dev/shm a run of `robots` robots uses at its peak over iceoryx2: per robot
/// its reports segment, its connections, its wake-up event and its node's files (about
/// 43 KB), the roster's samples, and the rounds' samples: `ANNOUNCEMENT_SAMPLES` per group
/// of `ANNOUNCEMENT_GROUP` robots, each of a round's capacity (a board per lane, up to
/// `MAX_LANES`) and a fifth more in iceoryx2's own. Measured peaks, the auctioneer's
/// segments reserved up front, restarts in 8 lanes: 26.5 MB at 500 robots, 61.8 at 1000,
/// 159.7-162.9 at 2000 (this gives 26.7, 62.6, 161.9).
pub fn shm_needed(robots: u64) -> u64 {
    shm_needed_here(robots, robots)
}

/// Bytes of /dev/shm a host serving `here` robots of a run of `robots` uses (its services
/// are its robots', its messages sized for the whole run).
fn shm_needed_here(here: u64, robots: u64) -> u64 {
    let groups = (here as usize).div_ceil(ipc::ANNOUNCEMENT_GROUP).max(1) as u64;
    let round = rata_proto::protocol::messages::control_capacity(robots as usize) as u64;
    let rounds = groups * ipc::ANNOUNCEMENT_SAMPLES as u64 * round * 6 / 5;
    43_000 * here + 560 * here + rounds
}

/// Free /dev/shm a run asks for beyond its estimate: the estimate is the measured peak,
/// and whatever else uses /dev/shm meanwhile takes its share.
const SHM_MARGIN: f64 = 1.05;

fn shm_free() -> Option<u64> {
    // SAFETY: statvfs fills the struct we hand it.
    unsafe {
        let mut s: libc::statvfs = std::mem::zeroed();
        (libc::statvfs(c"/dev/shm".as_ptr(), &mut s) == 0)
            .then(|| s.f_bavail as u64 * s.f_frsize as u64)
    }
}

fn mb(bytes: u64) -> String {
    format!("{:.0} MB", bytes as f64 / 1e6)
}

/// What the machine lacks for a swarm.
#[derive(Debug, thiserror::Error)]
pub enum Shortfall {
    /// Too little free /dev/shm.
    #[error("needs about {} of /dev/shm, {} free (free some, or mount it larger)", mb(*needed), mb(*free))]
    SharedMemory {
        /// Bytes the run reserves.
        needed: u64,
        /// Bytes free.
        free: u64,
    },
    /// Too few open files allowed.
    #[error(transparent)]
    OpenFiles(#[from] runtime::OpenFileLimit),
    /// Too few processes and threads left.
    #[error("needs about {needed} more processes and threads, {free} left under {limit}")]
    Tasks {
        /// Tasks the swarm starts.
        needed: u64,
        /// Tasks this user may still start.
        free: u64,
        /// The limit that binds.
        limit: String,
    },
}

/// Checks shared memory, processes and open files for `robots` robot processes.
pub fn check(config: &SwarmConfig, robots: u64) -> Result<(), SwarmError> {
    let refuse = |shortfall: Shortfall| SwarmError::Refused {
        robots,
        transport: config.transport.name(),
        shortfall,
    };
    if config.transport == TransportKind::Iceoryx2 {
        check_services(robots, shm_needed(robots)).map_err(refuse)?;
    }
    if !config.attach {
        check_tasks(robots).map_err(refuse)?;
    }
    Ok(())
}

/// Whether this host can serve `here` robots of a run of `robots` over iceoryx2 (a host's
/// gateway, before it spawns them): its /dev/shm, open files and processes.
pub fn check_host(here: u64, robots: u64) -> Result<(), Shortfall> {
    check_services(here, shm_needed_here(here, robots))?;
    check_tasks(here)
}

fn check_services(robots: u64, needed: u64) -> Result<(), Shortfall> {
    if let Some(free) = shm_free()
        && (free as f64) < needed as f64 * SHM_MARGIN
    {
        return Err(Shortfall::SharedMemory { needed, free });
    }
    runtime::raise_open_files(ipc::files_needed(robots))?;
    Ok(())
}

fn check_tasks(robots: u64) -> Result<(), Shortfall> {
    if let Some((free, limit)) = tasks_free() {
        let needed = robots * TASKS_PER_ROBOT + TASK_MARGIN;
        if free < needed {
            return Err(Shortfall::Tasks {
                needed,
                free,
                limit,
            });
        }
    }
    Ok(())
}

/// Tasks (processes and threads) this user may still start, and the limit that binds: the
/// user's RLIMIT_NPROC (not for root), the kernel's threads-max and pid_max.
fn tasks_free() -> Option<(u64, String)> {
    let (mine, all) = count_tasks(runtime::uid())?;
    let read = |p: &str| std::fs::read_to_string(p).ok()?.trim().parse::<u64>().ok();
    let mut limits: Vec<(u64, String)> = Vec::new();
    for (path, name) in [
        ("/proc/sys/kernel/threads-max", "kernel.threads-max"),
        ("/proc/sys/kernel/pid_max", "kernel.pid_max"),
    ] {
        if let Some(max) = read(path) {
            limits.push((max.saturating_sub(all), format!("{name} = {max}")));
        }
    }
    let mut nproc = libc::rlimit {
        rlim_cur: 0,
        rlim_max: 0,
    };
    // SAFETY: getrlimit with a valid rlimit struct.
    let ok = unsafe { libc::getrlimit(libc::RLIMIT_NPROC, &mut nproc) } == 0;
    // SAFETY: geteuid has no preconditions.
    let root = unsafe { libc::geteuid() } == 0;
    if ok && !root && nproc.rlim_cur != libc::RLIM_INFINITY {
        limits.push((
            nproc.rlim_cur.saturating_sub(mine),
            format!("the process limit (ulimit -u) {}", nproc.rlim_cur),
        ));
    }
    limits.into_iter().min_by_key(|(free, _)| *free)
}

/// Tasks (threads) of user `uid`, and of everyone, from /proc.
fn count_tasks(uid: u32) -> Option<(u64, u64)> {
    let (mut mine, mut all) = (0, 0);
    for e in std::fs::read_dir("/proc").ok()?.flatten() {
        let name = e.file_name();
        if !name.to_string_lossy().bytes().all(|b| b.is_ascii_digit()) {
            continue;
        }
        let Ok(status) = std::fs::read_to_string(e.path().join("status")) else {
            continue;
        };
        let field = |key: &str| {
            status
                .lines()
                .find_map(|l| l.strip_prefix(key))
                .and_then(|v| v.split_whitespace().next()?.parse::<u64>().ok())
        };
        let threads = field("Threads:").unwrap_or(1);
        all += threads;
        if field("Uid:") == Some(uid as u64) {
            mine += threads;
        }
    }
    Some((mine, all))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shared_memory_estimate_is_the_measured_one() {
        // 43 KB a robot, 560 N for the roster, and the rounds' samples: 32 groups of 24 of
        // 5383 bytes at 500 robots, 125 of 24 of 20767 at 2000, and a fifth more.
        assert_eq!(shm_needed(500), 26_740_972);
        assert_eq!(shm_needed(2000), 161_881_200);
    }

    #[test]
    fn this_process_counts_among_its_users_tasks() {
        let (mine, all) = count_tasks(runtime::uid()).unwrap();
        assert!(mine >= 1 && all >= mine, "{mine} {all}");
        assert!(tasks_free().is_some());
    }
}
