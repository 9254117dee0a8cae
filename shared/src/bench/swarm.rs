//! One swarm run as a benchmark row: what `rata run` measures, flattened. 15 robots is the
//! default swarm (the emergency-response scenario); any other count is the `swarm` family's
//! first instance of that size (4 species, 5 tasks, 3 traits).

use super::Wait;
use crate::model::Scenario;
use crate::study::generate::{self, Family};
use crate::swarm::{self, SwarmConfig, TransportKind, Verdict};
use serde::{Deserialize, Serialize};
use std::sync::atomic::AtomicBool;

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SwarmRow {
    pub robots: u32,
    pub transport: String,
    pub wait: String,
    pub repeat: u32,
    pub startup_s: f64,
    pub auction_s: f64,
    pub rounds: u32,
    pub mean_bidders: f64,
    /// Mean round, from broadcast to its last bid received (auctioneer's clock).
    pub round_us: f64,
    /// Of it, the mean of the bidders' slowest bid computation (robots' clocks).
    pub compute_us: f64,
    /// The rest: hops, wake-ups, decoding and scheduling.
    pub communication_us: f64,
    pub latency_p50_us: f64,
    pub latency_p99_us: f64,
    pub messages: u64,
    pub cpu_s: f64,
    pub auctioneer_cpu_s: f64,
    pub robots_cpu_s: f64,
    pub peak_rss_mb: f64,
    pub robot_peak_rss_mb: f64,
    pub peak_shm_mb: f64,
    pub min_success: f64,
}

/// The scenario of a sweep point.
pub fn scenario(robots: u32) -> Scenario {
    if robots == 15 {
        crate::scenario::emergency_response()
    } else {
        generate::instance(Family::Swarm, 0, 0, robots)
    }
}

/// One auction of the sweep.
pub struct Point {
    pub robots: u32,
    pub transport: TransportKind,
    pub wait: Wait,
    pub stages: crate::bidding::Stages,
    pub repeat: u32,
}

pub fn run(
    point: &Point,
    agent: &std::path::Path,
    interrupted: &AtomicBool,
) -> Result<SwarmRow, String> {
    let &Point {
        robots,
        transport,
        wait,
        stages,
        repeat,
    } = point;
    let mut config = SwarmConfig::new(scenario(robots), rand::random());
    config.transport = transport;
    config.wait = wait;
    config.stages = stages;
    config.agent = agent.to_path_buf();
    config.with_optimum = false;
    let r = swarm::run(&config, interrupted, &mut |_| {}).map_err(|e| e.to_string())?;
    if r.verdict != Verdict::Complete {
        return Err(format!(
            "{robots} robots over {}: {:?}",
            transport.name(),
            r.verdict
        ));
    }
    let c = &r.round_cost;
    Ok(SwarmRow {
        robots,
        transport: transport.name().into(),
        wait: wait.name().into(),
        repeat,
        startup_s: r.timings.startup_s,
        auction_s: r.timings.auction_s,
        rounds: r.rounds,
        mean_bidders: c.mean_bidders,
        round_us: c.mean_us,
        compute_us: c.bid_compute_us,
        communication_us: c.communication_us,
        latency_p50_us: r.latency_us.p50 as f64,
        latency_p99_us: r.latency_us.p99 as f64,
        messages: r.messages,
        cpu_s: r.usage.auctioneer_cpu_s + r.usage.robots_cpu_s,
        auctioneer_cpu_s: r.usage.auctioneer_cpu_s,
        robots_cpu_s: r.usage.robots_cpu_s,
        peak_rss_mb: r.usage.auctioneer_peak_rss_mb,
        robot_peak_rss_mb: r.usage.robot_peak_rss_mb,
        peak_shm_mb: r.usage.peak_shm_mb,
        min_success: r.min_success,
    })
}
