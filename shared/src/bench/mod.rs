//! Benchmarks (`rata bench`): a two-party ping-pong per transport (`hop`), sweeps of the
//! whole swarm (`swarm`, beside the floor of its start-up: `spawn`) and the auction against
//! the optimum at swarm scale (`quality`), with the machine they ran on recorded beside the
//! numbers.

pub mod histogram;
pub mod hop;
#[cfg(feature = "zenoh")]
mod hop_zenoh;
pub mod quality;
pub mod spawn;
pub mod swarm;

use serde::Serialize;
use serde_json::{Value, json};

/// How a receiver waits for its next message.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Wait {
    /// Blocks until woken (an iceoryx2 event, a socket read, a channel receive).
    #[default]
    Event,
    /// Busy-polls: the lowest latency, a core per waiting party.
    Spin,
}

impl Wait {
    /// The wait mode's name, as `--wait` takes it.
    pub fn name(self) -> &'static str {
        match self {
            Wait::Event => "event",
            Wait::Spin => "spin",
        }
    }
}

impl std::fmt::Display for Wait {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Wait {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "event" => Ok(Wait::Event),
            "spin" => Ok(Wait::Spin),
            _ => Err(format!("unknown wait mode {s:?} (event or spin)")),
        }
    }
}

fn read_trim(path: &str) -> Option<String> {
    std::fs::read_to_string(path)
        .ok()
        .map(|s| s.trim().to_string())
}

/// The 1-minute load average.
pub fn load() -> Option<f64> {
    read_trim("/proc/loadavg")?
        .split_whitespace()
        .next()?
        .parse()
        .ok()
}

/// The machine's online CPUs. Not `available_parallelism`: a benchmark that pinned itself
/// to one core would record a one-core machine.
fn online_cores() -> usize {
    // SAFETY: sysconf reads a system constant; it has no preconditions.
    let n = unsafe { libc::sysconf(libc::_SC_NPROCESSORS_ONLN) };
    usize::try_from(n).unwrap_or(1).max(1)
}

/// What the numbers were measured on: CPU, cores, kernel, clock source, the clock used,
/// the load, and the commit of the working directory (if it is a git checkout).
pub fn machine(load_before: Option<f64>, load_after: Option<f64>) -> Value {
    let cpu = read_trim("/proc/cpuinfo").and_then(|c| {
        c.lines()
            .find(|l| l.starts_with("model name"))
            .and_then(|l| l.split(':').nth(1))
            .map(|s| s.trim().to_string())
    });
    let commit = std::process::Command::new("git")
        .args(["rev-parse", "--short", "HEAD"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string());
    json!({
        "cpu": cpu,
        "cores": online_cores(),
        "kernel": read_trim("/proc/sys/kernel/osrelease"),
        "clocksource": read_trim("/sys/devices/system/clocksource/clocksource0/current_clocksource"),
        "clock": "CLOCK_MONOTONIC (std::time::Instant), nanoseconds",
        "load_before": load_before,
        "load_after": load_after,
        "commit": commit,
        "rata": env!("CARGO_PKG_VERSION"),
    })
}
