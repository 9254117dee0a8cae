//! What a run costs the machine: peak shared memory (the growth of /dev/shm's used space
//! while the run lives, sampled), CPU seconds and peak resident memory of the auctioneer
//! (this process) and of its robots (the reaped children: the largest one's peak).

use serde::Serialize;
use std::time::{Duration, Instant};

/// How often shared memory is sampled while a run lives.
const SAMPLE_EVERY: Duration = Duration::from_millis(50);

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
    /// Peak resident memory of the largest robot process reaped (MB; 0 with threads).
    pub robot_peak_rss_mb: f64,
}

fn shm_used() -> Option<u64> {
    let path = c"/dev/shm";
    // SAFETY: statvfs fills the struct we hand it.
    unsafe {
        let mut s: libc::statvfs = std::mem::zeroed();
        (libc::statvfs(path.as_ptr(), &mut s) == 0)
            .then(|| (s.f_blocks - s.f_bfree) as u64 * s.f_frsize as u64)
    }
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
}

impl Watch {
    pub fn start(_run: u64) -> Self {
        Watch {
            base_shm: shm_used(),
            peak_shm: 0,
            next: Instant::now(),
            self_cpu: rusage(libc::RUSAGE_SELF).cpu_s,
            children_cpu: rusage(libc::RUSAGE_CHILDREN).cpu_s,
        }
    }

    pub fn sample(&mut self) {
        if let (Some(base), Some(now)) = (self.base_shm, shm_used()) {
            self.peak_shm = self.peak_shm.max(now.saturating_sub(base));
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
            robot_peak_rss_mb: kids.maxrss_mb,
        }
    }
}
