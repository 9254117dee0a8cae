//! Where a run's time went, from its trace alone: each bid's path through the phases of a
//! round (the robot woken, its drain, decode and computation, its send, the way back, the
//! award), and the run's own latency and round cost, computed again from the timestamps.

use super::chrome::{AUCTIONEER_TID, Event, ROUNDS_TID, TraceFile};
use crate::swarm::{Latency, RoundCost};
use rata_proto::bidding::Phase;
use rata_proto::protocol::auctioneer::RoundTiming;
use serde::Serialize;
use std::collections::HashMap;

/// One phase's durations over every bid (or round) it was measured in, in microseconds.
#[derive(Debug, Clone, Serialize)]
pub struct PhaseTime {
    /// The phase's name (`broadcast`, `wake-up`, `compute`, ...).
    pub phase: &'static str,
    /// What it spans.
    pub spans: &'static str,
    /// How many bids (or rounds) it was measured over.
    pub samples: usize,
    /// The mean duration (microseconds).
    pub mean_us: f64,
    /// The median duration (microseconds).
    pub p50_us: f64,
    /// The 90th-percentile duration (microseconds).
    pub p90_us: f64,
    /// The 99th-percentile duration (microseconds).
    pub p99_us: f64,
    /// The longest duration measured (microseconds).
    pub max_us: f64,
}

/// What a trace says about its run.
#[derive(Debug, Clone, Serialize)]
pub struct TraceSummary {
    /// Robot tracks with records.
    pub robots: usize,
    /// Rounds the auctioneer broadcast, by its track.
    pub rounds: usize,
    /// Bids the auctioneer received, by its track.
    pub bids: usize,
    /// Each bid's latency from its round's decision to its receipt, as `rata run` reports it.
    pub latency_us: Latency,
    /// The robots' own bid computations, as `rata run` reports them.
    pub bid_compute_us: Latency,
    /// The closed rounds' cost, as `rata run` reports it.
    pub round_cost: RoundCost,
    /// Where a round's time goes, phase by phase.
    pub phases: Vec<PhaseTime>,
}

/// Nanoseconds from the trace's microseconds (written with ns precision).
fn ns(us: f64) -> i64 {
    (us * 1000.0).round() as i64
}

fn end_ns(e: &Event) -> i64 {
    ns(e.ts + e.dur.unwrap_or(0.0))
}

/// A robot's events, by kind.
#[derive(Default)]
struct RobotEvents<'a> {
    drains: Vec<&'a Event>,
    decode: HashMap<u32, &'a Event>,
    compute: HashMap<u32, &'a Event>,
    send: HashMap<u32, &'a Event>,
}

struct Index<'a> {
    broadcast: HashMap<u32, &'a Event>,
    rounds: Vec<&'a Event>,
    round_of: HashMap<u32, &'a Event>,
    received: Vec<&'a Event>,
    awards: Vec<&'a Event>,
    robots: HashMap<u32, RobotEvents<'a>>,
}

fn index(trace: &TraceFile) -> Result<Index<'_>, String> {
    let is_auctioneer = |e: &Event| {
        e.ph == "M" && e.name == "process_name" && e.args.name.as_deref() == Some("auctioneer")
    };
    let pid = trace
        .trace_events
        .iter()
        .find(|e| is_auctioneer(e))
        .map(|e| e.pid)
        .ok_or("no auctioneer track (process_name \"auctioneer\")")?;
    // Which robot each track is, from its metadata.
    let robot_at: HashMap<(u32, u32), u32> = trace
        .trace_events
        .iter()
        .filter(|e| e.ph == "M" && e.args.robot.is_some())
        .map(|e| ((e.pid, e.tid), e.args.robot.expect("filtered")))
        .collect();
    let mut ix = Index {
        broadcast: HashMap::new(),
        rounds: Vec::new(),
        round_of: HashMap::new(),
        received: Vec::new(),
        awards: Vec::new(),
        robots: HashMap::new(),
    };
    for e in trace
        .trace_events
        .iter()
        .filter(|e| e.ph == "X" || e.ph == "i")
    {
        let round = e.args.round.unwrap_or(0);
        if e.pid == pid && (e.tid == AUCTIONEER_TID || e.tid == ROUNDS_TID) {
            match e.cat.as_str() {
                "broadcast" if e.name == "broadcast round" => {
                    ix.broadcast.insert(round, e);
                }
                "round" => {
                    ix.rounds.push(e);
                    ix.round_of.insert(round, e);
                }
                "bid" => ix.received.push(e),
                "award" => ix.awards.push(e),
                _ => {}
            }
            continue;
        }
        let (Some(&robot), Some(_)) = (robot_at.get(&(e.pid, e.tid)), Some(())) else {
            continue;
        };
        let r = ix.robots.entry(robot).or_default();
        match e.cat.as_str() {
            "drain" => r.drains.push(e),
            "decode" => drop(r.decode.insert(round, e)),
            "compute" => drop(r.compute.insert(round, e)),
            "send" if e.name == "send bid" => drop(r.send.insert(round, e)),
            _ => {}
        }
    }
    for r in ix.robots.values_mut() {
        r.drains.sort_by(|a, b| a.ts.total_cmp(&b.ts));
    }
    Ok(ix)
}

/// The drain that holds `at` (the start of the robot's handling of a round).
fn drain_holding<'a>(drains: &[&'a Event], at: i64) -> Option<&'a Event> {
    let i = drains.partition_point(|d| ns(d.ts) <= at);
    drains[..i].last().copied().filter(|d| end_ns(d) >= at)
}

fn histogram() -> hdrhistogram::Histogram<u64> {
    // The auctioneer's own bounds and precision, so the percentiles come out the same.
    hdrhistogram::Histogram::new_with_bounds(1, 60_000_000, 3).expect("valid bounds")
}

fn phase_of(name: Option<&str>) -> Phase {
    match name {
        Some("growth") => Phase::Growth,
        Some("moves") => Phase::Exchange { swaps: false },
        _ => Phase::Exchange { swaps: true },
    }
}

/// The phases' durations (ns), by phase, over every bid received.
#[derive(Default)]
struct PerBid {
    wake: Vec<i64>,
    drain: Vec<i64>,
    decode: Vec<i64>,
    compute: Vec<i64>,
    send: Vec<i64>,
    back: Vec<i64>,
}

fn per_bid(
    ix: &Index<'_>,
    latency: &mut hdrhistogram::Histogram<u64>,
    compute: &mut hdrhistogram::Histogram<u64>,
) -> PerBid {
    let mut p = PerBid::default();
    for got in &ix.received {
        let (round, robot) = (
            got.args.round.unwrap_or(0),
            got.args.robot.unwrap_or(u32::MAX),
        );
        if let Some(decided) = ix.round_of.get(&round) {
            let us = (ns(got.ts) - ns(decided.ts)).max(0) as u64 / 1000;
            latency.saturating_record(us.max(1));
        }
        let Some(r) = ix.robots.get(&robot) else {
            continue;
        };
        let Some(c) = r.compute.get(&round) else {
            continue;
        };
        let compute_us = c.args.compute_us.unwrap_or(0) as u64;
        compute.saturating_record(compute_us.max(1));
        p.compute.push(compute_us as i64 * 1000);
        let (Some(b), Some(d), Some(s)) = (
            ix.broadcast.get(&round),
            r.decode.get(&round),
            r.send.get(&round),
        ) else {
            continue;
        };
        if let Some(drain) = drain_holding(&r.drains, ns(d.ts)) {
            p.wake.push(ns(drain.ts) - ns(b.ts));
            p.drain.push(ns(d.ts) - ns(drain.ts));
        }
        p.decode.push(ns(d.dur.unwrap_or(0.0)));
        p.send.push(ns(s.dur.unwrap_or(0.0)));
        p.back.push(ns(got.ts) - ns(s.ts));
    }
    p
}

fn phase_time(phase: &'static str, spans: &'static str, values_ns: &[i64]) -> PhaseTime {
    let mut us: Vec<f64> = values_ns.iter().map(|&v| v as f64 / 1000.0).collect();
    us.sort_by(f64::total_cmp);
    let q = |p: f64| {
        if us.is_empty() {
            0.0
        } else {
            rata_solvers::stats::quantile(&us, p)
        }
    };
    PhaseTime {
        phase,
        spans,
        samples: us.len(),
        mean_us: if us.is_empty() {
            0.0
        } else {
            us.iter().sum::<f64>() / us.len() as f64
        },
        p50_us: q(0.5),
        p90_us: q(0.9),
        p99_us: q(0.99),
        max_us: us.last().copied().unwrap_or(0.0),
    }
}

/// The summary of a trace.
pub fn summarize(trace: &TraceFile) -> Result<TraceSummary, String> {
    let ix = index(trace)?;
    let (mut latency, mut compute) = (histogram(), histogram());
    let p = per_bid(&ix, &mut latency, &mut compute);
    let closed: Vec<RoundTiming> = ix
        .rounds
        .iter()
        .filter(|e| e.args.closed == Some(true))
        .map(|e| RoundTiming {
            phase: phase_of(e.args.phase.as_deref()),
            lanes: e.args.lanes.unwrap_or(1),
            bidders: e.args.bidders.unwrap_or(0),
            awards: e.args.awards.unwrap_or(0),
            round_us: ns(e.dur.unwrap_or(0.0)).max(0) as u64 / 1000,
            slowest_compute_us: e.args.slowest_compute_us.unwrap_or(0) as u64,
        })
        .collect();
    let durations = |events: &[&Event]| -> Vec<i64> {
        events.iter().map(|e| ns(e.dur.unwrap_or(0.0))).collect()
    };
    let broadcasts: Vec<&Event> = ix.broadcast.values().copied().collect();
    let closed_rounds: Vec<&Event> = ix
        .rounds
        .iter()
        .copied()
        .filter(|e| e.args.closed == Some(true))
        .collect();
    let phases = vec![
        phase_time(
            "broadcast",
            "the auctioneer sends a round and wakes its bidders",
            &durations(&broadcasts),
        ),
        phase_time(
            "wake-up",
            "broadcast start to the robot's wait returning",
            &p.wake,
        ),
        phase_time(
            "drain",
            "the robot woken to its handling of the round (older messages skipped)",
            &p.drain,
        ),
        phase_time(
            "decode",
            "the round decoded, the robot's board brought up to date",
            &p.decode,
        ),
        phase_time(
            "compute",
            "the bid computed (the robot's own measurement)",
            &p.compute,
        ),
        phase_time(
            "send",
            "the bid published and the auctioneer notified",
            &p.send,
        ),
        phase_time(
            "return",
            "the robot's send to the auctioneer's receipt",
            &p.back,
        ),
        phase_time(
            "award",
            "the last bid handled: awards applied, the next round decided",
            &durations(&ix.awards),
        ),
        phase_time(
            "round",
            "a round's decision to its close",
            &durations(&closed_rounds),
        ),
    ];
    Ok(TraceSummary {
        robots: ix.robots.len(),
        rounds: ix.broadcast.len(),
        bids: ix.received.len(),
        latency_us: Latency::of(&latency),
        bid_compute_us: Latency::of(&compute),
        round_cost: RoundCost::of(&closed),
        phases,
    })
}
