//! One swarm run as a benchmark row: what `rata run` measures, flattened. 15 robots is the
//! default swarm (the emergency-response scenario); any other count is the `swarm` family's
//! first instance of that size (4 species, 5 tasks, 3 traits).

use super::Wait;
use super::hop::{Hop, HopTransport};
use crate::swarm::{self, SwarmConfig, TransportKind, Verdict};
use rata_proto::model::Scenario;
use rata_solvers::generate::{self, Family};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::sync::atomic::AtomicBool;

/// One auction of a sweep, as results.csv has it (docs/json.md lists each field).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SwarmRow {
    /// Robots in the run (15: the default swarm).
    pub robots: u32,
    /// The transport the run spoke over.
    pub transport: String,
    /// The wait mode.
    pub wait: String,
    /// The repeat (0-based).
    pub repeat: u32,
    /// Spawn to every robot registered.
    pub startup_s: f64,
    /// First broadcast to the final allocation.
    pub auction_s: f64,
    /// Bidding rounds the auction ran.
    pub rounds: u32,
    /// Bidders per round.
    pub mean_bidders: f64,
    /// Mean round, from broadcast to its last bid received (auctioneer's clock).
    pub round_us: f64,
    /// Of it, the mean of the bidders' slowest bid computation (robots' clocks).
    pub compute_us: f64,
    /// The rest: hops, wake-ups, decoding and scheduling.
    pub communication_us: f64,
    /// Broadcast to bid received, median (microseconds).
    pub latency_p50_us: f64,
    /// The same, 99th percentile.
    pub latency_p99_us: f64,
    /// Messages the auctioneer sent and received.
    pub messages: u64,
    /// CPU seconds, auctioneer and robots.
    pub cpu_s: f64,
    /// The auctioneer's CPU seconds.
    pub auctioneer_cpu_s: f64,
    /// The robots' CPU seconds.
    pub robots_cpu_s: f64,
    /// The auctioneer's peak resident memory.
    pub peak_rss_mb: f64,
    /// The largest robot's peak resident memory.
    pub robot_peak_rss_mb: f64,
    /// The run's peak use of /dev/shm.
    pub peak_shm_mb: f64,
    /// The allocation's min success.
    pub min_success: f64,
}

/// The scenario of a sweep point.
pub fn scenario(robots: u32) -> Scenario {
    if robots == 15 {
        rata_solvers::scenario::emergency_response()
    } else {
        generate::instance(Family::Swarm, 0, 0, robots)
    }
}

/// One auction of the sweep.
pub struct Point {
    /// Robots in the run (15: the default swarm).
    pub robots: u32,
    /// The transport the run speaks over.
    pub transport: TransportKind,
    /// The wait mode.
    pub wait: Wait,
    /// The auction's stages.
    pub stages: rata_proto::bidding::Stages,
    /// The repeat (0-based).
    pub repeat: u32,
}

/// The trace file of one run of a sweep, in `dir`.
pub fn trace_file(dir: &std::path::Path, point: &Point) -> std::path::PathBuf {
    dir.join(format!(
        "{}-{}-{}-{}.json",
        point.robots,
        point.transport.name(),
        point.wait.name(),
        point.repeat
    ))
}

/// Runs one auction of the sweep (the robots from `agent` over iceoryx2) and measures it;
/// with `trace_dir`, its timeline goes there (`trace_file`).
pub fn run(
    point: &Point,
    agent: &std::path::Path,
    interrupted: &AtomicBool,
    trace_dir: Option<&std::path::Path>,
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
    config.trace = trace_dir.map(|d| trace_file(d, point));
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

/// The points of a sweep: every robot count, transport, wait mode and repeat.
pub fn points(
    robots: &[u32],
    transports: &[TransportKind],
    waits: &[Wait],
    repeat: u32,
    stages: rata_proto::bidding::Stages,
) -> Vec<Point> {
    let mut points = Vec::new();
    for &n in robots {
        for &transport in transports {
            for &wait in waits {
                for r in 0..repeat {
                    points.push(Point {
                        robots: n,
                        transport,
                        wait,
                        stages,
                        repeat: r,
                    });
                }
            }
        }
    }
    points
}

/// The hop a round's floor is made of: 64 bytes (a bid is about that) over the transport,
/// waiting as the swarm does.
pub fn floor_hop(transport: TransportKind, wait: Wait, iterations: u64) -> Hop {
    Hop {
        transport: match transport {
            TransportKind::Iceoryx2 => HopTransport::Iceoryx2,
            TransportKind::Channels => HopTransport::Channels,
            TransportKind::Zenoh => HopTransport::Zenoh,
        },
        wait,
        size: 64,
        iterations: iterations.max(100),
        warmup: 200,
        listeners: 1,
        pin: None,
    }
}

/// The key of a transport and wait mode in `SwarmSweep::hop_one_way_us`.
pub fn hop_key(transport: TransportKind, wait: Wait) -> String {
    format!("{} {wait}", transport.name())
}

/// The floor of a round, from hops measured in the same run: bidders x one-way hop (the
/// wake-ups of each bidder, one after another) + one hop back + the bid computation.
pub fn floor_us(row: &SwarmRow, one_way_us: f64) -> f64 {
    row.mean_bidders * one_way_us + one_way_us + row.compute_us
}

/// A swarm row beside the floor measured in the same sweep.
#[derive(Debug, Clone, Serialize)]
pub struct SweepRow {
    /// The run.
    #[serde(flatten)]
    pub row: SwarmRow,
    /// The one-way hop of its transport and wait mode (median round trip / 2).
    pub hop_one_way_us: f64,
    /// See [`floor_us`].
    pub floor_us: f64,
    /// `round_us` over `floor_us`.
    pub round_over_floor: f64,
    /// Robots as processes: seconds to spawn and reap as many bare processes, one after
    /// another, measured just before the run (see `spawn`).
    pub spawn_floor_s: Option<f64>,
    /// The same with the robot's binary exiting at once (`rata-agent --version`).
    pub agent_floor_s: Option<f64>,
    /// `startup_s` over `spawn_floor_s`.
    pub startup_over_floor: Option<f64>,
}

impl SweepRow {
    /// `row` beside a one-way hop of `one_way_us` and, for robots as processes, the spawn
    /// floors (bare, agent) measured before it.
    pub fn new(row: SwarmRow, one_way_us: f64, spawn_floors: Option<(f64, f64)>) -> Self {
        let floor = floor_us(&row, one_way_us);
        SweepRow {
            round_over_floor: row.round_us / floor,
            floor_us: floor,
            hop_one_way_us: one_way_us,
            spawn_floor_s: spawn_floors.map(|f| f.0),
            agent_floor_s: spawn_floors.map(|f| f.1),
            startup_over_floor: spawn_floors.map(|f| row.startup_s / f.0),
            row,
        }
    }
}

/// `rata bench swarm --json` (and its results.json).
#[derive(Debug, Clone, Serialize)]
pub struct SwarmSweep {
    /// What it ran on (see `bench::machine`).
    pub machine: serde_json::Value,
    /// One-way hop per `hop_key`.
    pub hop_one_way_us: BTreeMap<String, f64>,
    /// One per run.
    pub results: Vec<SweepRow>,
}

/// The columns of results.csv, in order.
const CSV_COLUMNS: [&str; 27] = [
    "robots",
    "transport",
    "wait",
    "repeat",
    "startup_s",
    "auction_s",
    "rounds",
    "mean_bidders",
    "round_us",
    "compute_us",
    "communication_us",
    "hop_one_way_us",
    "floor_us",
    "round_over_floor",
    "latency_p50_us",
    "latency_p99_us",
    "messages",
    "cpu_s",
    "auctioneer_cpu_s",
    "robots_cpu_s",
    "peak_rss_mb",
    "robot_peak_rss_mb",
    "peak_shm_mb",
    "min_success",
    "spawn_floor_s",
    "agent_floor_s",
    "startup_over_floor",
];

impl SwarmSweep {
    /// results.csv: a header and a line per run.
    pub fn csv(&self) -> String {
        let mut csv = CSV_COLUMNS.join(",") + "\n";
        for r in &self.results {
            let v = serde_json::to_value(r).expect("a row serializes");
            let cells: Vec<String> = CSV_COLUMNS
                .iter()
                .map(|c| match &v[*c] {
                    serde_json::Value::String(s) => s.clone(),
                    // Robots as threads have no spawn floor: an empty cell.
                    serde_json::Value::Null => String::new(),
                    other => other.to_string(),
                })
                .collect();
            csv += &(cells.join(",") + "\n");
        }
        csv
    }
}
