//! What a run costs the machine: peak shared memory (the growth of /dev/shm's used space
//! while the run lives, sampled), CPU seconds of the auctioneer (this process) and of its
//! robots (the reaped children), and peak resident memory of the auctioneer and of a robot
//! (the largest high-water mark of three robots, the first, middle and last, read from
//! /proc while they live: a child's own accounting counts its parent's memory when it was
//! spawned by vfork).

use serde::Serialize;
use std::time::{Duration, Instant};

/// How often shared memory is sampled while a run lives.
const SAMPLE_EVERY: Duration = Duration::from_millis(50);

/// What a run used: shared memory, CPU and resident memory.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Usage {
    /// Growth of /dev/shm's used space during the run, at its peak (MB, 1e6 bytes).
    pub peak_shm_mb: f64,
    /// CPU seconds (user + system) of this process during the run.
    pub auctioneer_cpu_s: f64,
    /// CPU seconds of the robots' processes reaped during the run.
    pub robots_cpu_s: f64,
    /// Peak resident memory of this process (MB; over its whole life).
    pub auctioneer_peak_rss_mb: f64,
    /// Peak resident memory of a robot process (MB; 0 with threads).
    pub robot_peak_rss_mb: f64,
}

/// Bytes of /dev/shm in use.
pub(crate) fn shm_used() -> Option<u64> {
    let path = c"/dev/shm";
    // SAFETY: statvfs fills the struct we hand it.
    unsafe {
        let mut s: libc::statvfs = std::mem::zeroed();
        (libc::statvfs(path.as_ptr(), &mut s) == 0)
            .then(|| (s.f_blocks - s.f_bfree) as u64 * s.f_frsize as u64)
    }
}

#[cfg(feature = "zenoh")]
/// A process's proportional set size in kB (`/proc/PID/smaps_rollup`; 0 if gone).
pub(crate) fn pss_kb(pid: &str) -> u64 {
    let text = std::fs::read_to_string(format!("/proc/{pid}/smaps_rollup")).unwrap_or_default();
    let line = text.lines().find(|l| l.starts_with("Pss:"));
    let kb = line.and_then(|l| l.split_whitespace().nth(1)?.parse().ok());
    kb.unwrap_or(0)
}

struct Rusage {
    cpu_s: f64,
    maxrss_mb: f64,
}

fn rusage(who: libc::c_int) -> Rusage {
    // SAFETY: getrusage fills the struct we hand it.
    let u = unsafe {
        let mut u: libc::rusage = std::mem::zeroed();
        libc::getrusage(who, &mut u);
        u
    };
    let secs = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    Rusage {
        cpu_s: secs(u.ru_utime) + secs(u.ru_stime),
        // Linux reports kilobytes.
        maxrss_mb: u.ru_maxrss as f64 * 1024.0 / 1e6,
    }
}

pub struct Watch {
    base_shm: Option<u64>,
    peak_shm: u64,
    next: Instant,
    self_cpu: f64,
    children_cpu: f64,
    robots: Vec<u32>,
    robot_peak_kb: u64,
}

/// A process's peak resident set (VmHWM), in kB.
fn high_water_kb(pid: u32) -> Option<u64> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

impl Watch {
    pub fn start(_run: u64) -> Self {
        Watch {
            base_shm: shm_used(),
            peak_shm: 0,
            next: Instant::now(),
            self_cpu: rusage(libc::RUSAGE_SELF).cpu_s,
            children_cpu: rusage(libc::RUSAGE_CHILDREN).cpu_s,
            robots: Vec::new(),
            robot_peak_kb: 0,
        }
    }

    /// The robot processes to sample (their process ids, in robot order).
    pub fn watch_robots(&mut self, pids: &[u32]) {
        let picks = [0, pids.len() / 2, pids.len().saturating_sub(1)];
        self.robots = picks.iter().filter_map(|&i| pids.get(i).copied()).collect();
        self.robots.dedup();
    }

    pub fn sample(&mut self) {
        if let (Some(base), Some(now)) = (self.base_shm, shm_used()) {
            self.peak_shm = self.peak_shm.max(now.saturating_sub(base));
        }
        for &pid in &self.robots {
            if let Some(kb) = high_water_kb(pid) {
                self.robot_peak_kb = self.robot_peak_kb.max(kb);
            }
        }
    }

    pub fn sample_now_and_then(&mut self) {
        let now = Instant::now();
        if now >= self.next {
            self.next = now + SAMPLE_EVERY;
            self.sample();
        }
    }

    pub fn finish(&mut self) -> Usage {
        self.sample();
        let (me, kids) = (rusage(libc::RUSAGE_SELF), rusage(libc::RUSAGE_CHILDREN));
        Usage {
            peak_shm_mb: self.peak_shm as f64 / 1e6,
            auctioneer_cpu_s: me.cpu_s - self.self_cpu,
            robots_cpu_s: kids.cpu_s - self.children_cpu,
            auctioneer_peak_rss_mb: me.maxrss_mb,
            robot_peak_rss_mb: self.robot_peak_kb as f64 * 1024.0 / 1e6,
        }
    }
}
