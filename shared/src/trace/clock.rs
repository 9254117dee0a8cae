//! Timestamps on the host's CLOCK_MONOTONIC, in nanoseconds: the clock every process of a
//! run on one host shares, so their records line up without any correction.

use std::time::Instant;

/// CLOCK_MONOTONIC now, in nanoseconds.
pub fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes one timespec, which `ts` is.
    unsafe {
        libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts);
    }
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// Turns the `Instant`s the state machines are given into CLOCK_MONOTONIC nanoseconds.
/// (On Linux an `Instant` is CLOCK_MONOTONIC, but it does not say its value: the two are
/// read side by side once, and differences between `Instant`s are kept exactly, so a
/// latency computed from the trace is the one the auctioneer measured, to the nanosecond.)
#[derive(Debug, Clone, Copy)]
pub struct Clock {
    base: Instant,
    base_ns: u64,
}

impl Clock {
    /// The pairing with the tightest of a few side-by-side reads (their gap bounds the
    /// error, tens of nanoseconds).
    pub fn new() -> Self {
        let mut best: Option<(u128, Clock)> = None;
        for _ in 0..8 {
            let before = Instant::now();
            let ns = monotonic_ns();
            let after = Instant::now();
            let gap = after.duration_since(before);
            let pair = Clock {
                base: before + gap / 2,
                base_ns: ns,
            };
            if best.is_none_or(|(g, _)| gap.as_nanos() < g) {
                best = Some((gap.as_nanos(), pair));
            }
        }
        best.expect("eight reads").1
    }

    /// `t` in CLOCK_MONOTONIC nanoseconds.
    pub fn ns(&self, t: Instant) -> u64 {
        match t.checked_duration_since(self.base) {
            Some(d) => self.base_ns + d.as_nanos() as u64,
            None => self
                .base_ns
                .saturating_sub(self.base.duration_since(t).as_nanos() as u64),
        }
    }
}

impl Default for Clock {
    fn default() -> Self {
        Self::new()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn instants_keep_their_differences_and_meet_the_clock() {
        let c = Clock::new();
        let t = Instant::now();
        let later = t + Duration::from_nanos(1234);
        assert_eq!(c.ns(later) - c.ns(t), 1234);
        let earlier = t - Duration::from_nanos(777);
        assert_eq!(c.ns(t) - c.ns(earlier), 777);
        // The pairing is within a few microseconds of a fresh read.
        let (a, m) = (c.ns(Instant::now()), monotonic_ns());
        assert!(m.abs_diff(a) < 50_000, "{a} vs {m}");
    }
}
