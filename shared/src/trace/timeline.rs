//! What a timeline picture of a trace shows: the first rounds, one row per process (the
//! auctioneer, then the robots that took part), spans by kind, and the flow of each bid
//! from its round's broadcast to the robot's computation.

use super::chrome::{AUCTIONEER_TID, Event, TraceFile};
use std::collections::{BTreeMap, HashMap};

/// What a span was.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum SpanKind {
    /// The auctioneer sends a round.
    Broadcast,
    /// The auctioneer waits for bids.
    Waiting,
    /// The auctioneer awards and decides the next round.
    Award,
    /// A robot woken, handling what came.
    Drain,
    /// A robot decodes the round and updates its board.
    Decode,
    /// A robot computes its bid.
    Compute,
    /// A robot sends its bid.
    Send,
    /// A bid arrives (an instant).
    BidReceived,
}

impl SpanKind {
    /// Every kind, in the legend's order.
    pub const ALL: [SpanKind; 8] = [
        SpanKind::Broadcast,
        SpanKind::Waiting,
        SpanKind::Award,
        SpanKind::BidReceived,
        SpanKind::Drain,
        SpanKind::Decode,
        SpanKind::Compute,
        SpanKind::Send,
    ];

    /// The legend's words.
    pub fn label(self) -> &'static str {
        match self {
            SpanKind::Broadcast => "broadcast (auctioneer)",
            SpanKind::Waiting => "waiting for bids",
            SpanKind::Award => "award, next round",
            SpanKind::BidReceived => "bid received",
            SpanKind::Drain => "robot woken, draining",
            SpanKind::Decode => "decode, board update",
            SpanKind::Compute => "bid computed",
            SpanKind::Send => "bid sent",
        }
    }

    fn of(e: &Event) -> Option<SpanKind> {
        Some(match (e.cat.as_str(), e.name.as_str()) {
            ("broadcast", "broadcast round") => SpanKind::Broadcast,
            ("wait", _) => SpanKind::Waiting,
            ("award", _) => SpanKind::Award,
            ("bid", _) => SpanKind::BidReceived,
            ("drain", _) => SpanKind::Drain,
            ("decode", _) => SpanKind::Decode,
            ("compute", _) => SpanKind::Compute,
            ("send", "send bid") => SpanKind::Send,
            _ => return None,
        })
    }
}

/// One span (or instant: start = end) on a row, in microseconds from the window's start.
#[derive(Debug, Clone, PartialEq)]
pub struct Span {
    /// The row it is drawn on: 0 the auctioneer, then robots.
    pub row: usize,
    /// Its start, microseconds from the window's.
    pub start_us: f64,
    /// Its end, microseconds from the window's start.
    pub end_us: f64,
    /// What it is, which sets its colour.
    pub kind: SpanKind,
}

/// A bid's flow: its round's broadcast on the auctioneer's row to its computation.
#[derive(Debug, Clone, PartialEq)]
pub struct Flow {
    /// The broadcast's start.
    pub from_us: f64,
    /// The robot's row.
    pub row: usize,
    /// Its computation's start.
    pub to_us: f64,
}

/// The picture's content.
#[derive(Debug, Clone)]
pub struct Timeline {
    /// Rounds shown: the first and the last.
    pub rounds: (u32, u32),
    /// Rounds in the whole trace.
    pub total_rounds: usize,
    /// Robot tracks in the whole trace.
    pub robots: usize,
    /// Row labels, top to bottom: the auctioneer, then robots by id.
    pub rows: Vec<String>,
    /// Robots with events in the window left out (past the row limit).
    pub hidden_robots: usize,
    /// Every span in the window.
    pub spans: Vec<Span>,
    /// Every bid's flow in the window.
    pub flows: Vec<Flow>,
    /// The window's length (us).
    pub length_us: f64,
}

/// Rounds `first ..= first + rounds - 1` (the first broadcast's round onwards), the
/// auctioneer and at most `max_rows` robots.
pub fn first_rounds(trace: &TraceFile, rounds: u32, max_rows: usize) -> Result<Timeline, String> {
    let ev = &trace.trace_events;
    let auctioneer = ev
        .iter()
        .find(|e| {
            e.ph == "M" && e.name == "process_name" && e.args.name.as_deref() == Some("auctioneer")
        })
        .map(|e| e.pid)
        .ok_or("no auctioneer track")?;
    let is_main = |e: &Event| e.pid == auctioneer && e.tid == AUCTIONEER_TID;
    let broadcasts: BTreeMap<u32, &Event> = ev
        .iter()
        .filter(|e| is_main(e) && SpanKind::of(e) == Some(SpanKind::Broadcast))
        .map(|e| (e.args.round.unwrap_or(0), e))
        .collect();
    let (&first, start) = broadcasts.iter().next().ok_or("no round in the trace")?;
    let last = first + rounds.max(1) - 1;
    let end = ev
        .iter()
        .filter(|e| is_main(e) && e.cat == "award" && e.args.round.is_some_and(|r| r <= last))
        .map(|e| e.ts + e.dur.unwrap_or(0.0))
        .fold(start.ts, f64::max);
    let (t0, t1) = (start.ts, end);
    let inside = |e: &Event| e.ts + e.dur.unwrap_or(0.0) >= t0 && e.ts <= t1;
    let labels: HashMap<(u32, u32), (u32, String)> = ev
        .iter()
        .filter(|e| e.ph == "M" && e.name != "process_sort_index")
        .filter_map(|e| Some(((e.pid, e.tid), (e.args.robot?, e.args.name.clone()?))))
        .collect();
    let mut robots: BTreeMap<u32, (u32, u32)> = BTreeMap::new();
    for e in ev
        .iter()
        .filter(|e| !is_main(e) && inside(e) && SpanKind::of(e).is_some())
    {
        if let Some((id, _)) = labels.get(&(e.pid, e.tid)) {
            robots.insert(*id, (e.pid, e.tid));
        }
    }
    let shown: Vec<(u32, (u32, u32))> = robots
        .iter()
        .take(max_rows)
        .map(|(&i, &t)| (i, t))
        .collect();
    let mut rows = vec!["auctioneer".to_string()];
    let mut row_of: HashMap<(u32, u32), usize> = HashMap::new();
    row_of.insert((auctioneer, AUCTIONEER_TID), 0);
    for (i, (_, track)) in shown.iter().enumerate() {
        rows.push(labels[track].1.clone());
        row_of.insert(*track, i + 1);
    }
    let clip = |t: f64| t.clamp(t0, t1) - t0;
    let mut spans = Vec::new();
    // Ordered, so the same trace draws the same file.
    let mut computes: BTreeMap<(usize, u32), f64> = BTreeMap::new();
    for e in ev.iter().filter(|e| inside(e)) {
        let (Some(kind), Some(&row)) = (SpanKind::of(e), row_of.get(&(e.pid, e.tid))) else {
            continue;
        };
        if kind == SpanKind::Compute {
            computes.insert((row, e.args.round.unwrap_or(0)), e.ts - t0);
        }
        spans.push(Span {
            row,
            start_us: clip(e.ts),
            end_us: clip(e.ts + e.dur.unwrap_or(0.0)),
            kind,
        });
    }
    let flows = computes
        .iter()
        .filter_map(|(&(row, round), &to_us)| {
            let b = broadcasts.get(&round)?;
            Some(Flow {
                from_us: b.ts - t0,
                row,
                to_us,
            })
        })
        .collect();
    Ok(Timeline {
        rounds: (
            first,
            last.min(*broadcasts.keys().last().expect("one at least")),
        ),
        total_rounds: broadcasts.len(),
        robots: labels.len(),
        rows,
        hidden_robots: robots.len() - shown.len(),
        spans,
        flows,
        length_us: t1 - t0,
    })
}
