//! The Chrome trace-event format (JSON object form: `{"traceEvents": [...]}`), which
//! Perfetto's UI and chrome://tracing open: the records of every process of a run merged
//! into one timeline, a process track per OS process, flow arrows from each round's
//! broadcast through the robot's bid to its receipt.

use super::record::{Kind, Record, reference, sent, stretch};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::path::Path;

/// One trace event.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Event {
    /// What it is.
    pub name: String,
    /// Its category: what the summary and the plot key on.
    #[serde(default)]
    pub cat: String,
    /// Its phase: X (a span), i (an instant), s/t/f (a flow), M (metadata).
    pub ph: String,
    /// When, in microseconds from the run's start (ns precision).
    pub ts: f64,
    /// How long, in microseconds (spans).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dur: Option<f64>,
    /// The OS process.
    pub pid: u32,
    /// The thread (a track within the process).
    pub tid: u32,
    /// A flow's id.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub id: Option<u64>,
    /// A flow end's binding point (`e`: the enclosing slice).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bp: Option<String>,
    /// An instant's scope (`t`: its thread).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub s: Option<String>,
    /// What else it says.
    #[serde(default, skip_serializing_if = "Args::is_empty")]
    pub args: Args,
}

macro_rules! args {
    ($($(#[$doc:meta])* $field:ident: $ty:ty,)*) => {
        /// An event's arguments; each is there only where it applies.
        #[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
        #[serde(default)]
        pub struct Args {
            $($(#[$doc])* #[serde(skip_serializing_if = "Option::is_none")] pub $field: Option<$ty>,)*
        }

        impl Args {
            fn is_empty(&self) -> bool {
                true $(&& self.$field.is_none())*
            }
        }
    };
}

args! {
    /// A metadata event's name (process or thread).
    name: String,
    /// A process's place among the tracks.
    sort_index: i64,
    /// The round.
    round: u32,
    /// The robot.
    robot: u32,
    /// Its species.
    species: String,
    /// The bid's computation as the robot measured it (us).
    compute_us: u32,
    /// A round's phase.
    phase: String,
    /// A round's bidders.
    bidders: u32,
    /// A round's lanes.
    lanes: u32,
    /// A round's awards.
    awards: u32,
    /// A round's slowest bid computation (us).
    slowest_compute_us: u32,
    /// A round closed (false: abandoned, a robot lost or silent).
    closed: bool,
    /// Robots a message woke.
    woken: u32,
    /// Messages a drain handled.
    messages: u32,
    /// Local searches after the first, so far.
    restarts: u32,
    /// Records a robot's buffer could not keep.
    lost: u64,
    /// Records a track holds.
    records: u64,
    /// Whether the track ends in the robot's exit (false: it died).
    exited: bool,
    /// How the track's clock relates to the auctioneer's.
    clock: String,
    /// The robot's clock minus the auctioneer's, as estimated (us; subtracted).
    clock_offset_us: f64,
    /// The estimate's half-width: half the round trip it came from (us).
    clock_uncertainty_us: f64,
    /// The run's id (hex).
    run: String,
    /// CLOCK_MONOTONIC at ts 0 (ns).
    origin_ns: u64,
}

/// A whole trace file.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct TraceFile {
    /// Every event.
    #[serde(rename = "traceEvents")]
    pub trace_events: Vec<Event>,
    /// How viewers show time.
    #[serde(rename = "displayTimeUnit", default)]
    pub display_time_unit: String,
    /// About the run.
    #[serde(rename = "otherData", default)]
    pub other_data: Args,
}

/// One robot's records and who it is.
#[derive(Debug, Clone)]
pub struct RobotTrack {
    /// The robot's id in the run.
    pub robot: u32,
    /// Its species' name.
    pub species: String,
    /// Its OS process (the auctioneer's for a robot thread).
    pub pid: u32,
    /// Its records, in the order made.
    pub records: Vec<Record>,
    /// Records that did not fit its buffer.
    pub lost: u64,
    /// Its clock is the auctioneer's (it ran on this host: its records came from its file
    /// here, or from its thread). Else it handed them over from another host, and its
    /// offset, estimated from its round trips, is taken off.
    pub same_clock: bool,
}

/// A run's records: the auctioneer's and every robot's.
#[derive(Debug, Clone)]
pub struct RunTracks {
    /// The run's id.
    pub run: u64,
    /// The auctioneer's OS process.
    pub pid: u32,
    /// The auctioneer's records, in the order made.
    pub auctioneer: Vec<Record>,
    /// Every robot's track, by id.
    pub robots: Vec<RobotTrack>,
}

/// The auctioneer's threads: its steps, the rounds, the run's stretches.
pub const AUCTIONEER_TID: u32 = 0;
/// The rounds' track.
pub const ROUNDS_TID: u32 = 1;
/// The run's stretches and references.
pub const RUN_TID: u32 = 2;
/// A robot thread's tid (channels): this plus its id.
pub const ROBOT_THREAD_TID: u32 = 1000;

struct Timeline {
    origin: u64,
    events: Vec<Event>,
}

impl Timeline {
    fn us(&self, ns: u64) -> f64 {
        (ns as i128 - self.origin as i128) as f64 / 1000.0
    }

    fn push(&mut self, r: &Record, name: &str, cat: &str, at: (u32, u32), args: Args) {
        let instant = matches!(
            r.kind,
            Kind::Registered
                | Kind::BidReceived
                | Kind::AckReceived
                | Kind::Restart
                | Kind::Launched
                | Kind::Exit
        );
        self.events.push(Event {
            name: name.into(),
            cat: cat.into(),
            ph: if instant { "i" } else { "X" }.into(),
            ts: self.us(r.start_ns),
            dur: (!instant).then(|| (r.end_ns - r.start_ns) as f64 / 1000.0),
            pid: at.0,
            tid: at.1,
            id: None,
            bp: None,
            s: instant.then(|| "t".into()),
            args,
        });
    }

    fn flow(&mut self, ph: &str, id: u64, ns: u64, at: (u32, u32)) {
        self.events.push(Event {
            name: "bid".into(),
            cat: "flow".into(),
            ph: ph.into(),
            ts: self.us(ns),
            dur: None,
            pid: at.0,
            tid: at.1,
            id: Some(id),
            bp: (ph == "f").then(|| "e".into()),
            s: None,
            args: Args::default(),
        });
    }

    fn metadata(&mut self, name: &str, at: (u32, u32), args: Args) {
        self.events.push(Event {
            name: name.into(),
            cat: String::new(),
            ph: "M".into(),
            ts: 0.0,
            dur: None,
            pid: at.0,
            tid: at.1,
            id: None,
            bp: None,
            s: None,
            args,
        });
    }
}

/// A phase's name, from a record's `d`.
pub fn phase_name(d: u8) -> &'static str {
    match d & (super::probe::ABANDONED - 1) {
        0 => "growth",
        1 => "moves",
        _ => "moves and swaps",
    }
}

fn message_name(c: u16) -> &'static str {
    match c {
        sent::START => "start (roster)",
        sent::ROUND => "round",
        sent::FINAL => "final",
        sent::DISMISS => "dismissal",
        sent::STOP => "stop",
        sent::REGISTER => "registration",
        sent::READY => "start confirmation",
        sent::BID => "bid",
        sent::ACK => "acknowledgement",
        sent::REVISE => "revised roster",
        sent::LEAVE => "leave",
        sent::GOODBYE => "goodbye",
        sent::OBSERVE => "observe",
        _ => "message",
    }
}

fn stretch_name(c: u16) -> &'static str {
    match c {
        stretch::SPAWN => "spawn robots",
        stretch::REGISTRATION => "registration",
        stretch::START => "start",
        stretch::AUCTION => "auction",
        stretch::REPAIR => "mission event and its repair",
        _ => "final and dismissal",
    }
}

fn reference_name(c: u16, d: u8) -> &'static str {
    match (c, d) {
        (reference::GREEDY, _) => "greedy (centralized twin)",
        (_, 0) => "optimum",
        (_, 1) => "bound",
        _ => "reference (not reached)",
    }
}

/// A flow's id: one per round and robot.
fn flow_id(round: u32, robot: u32) -> u64 {
    ((round as u64) << 32) | robot as u64
}

/// The merged timeline of a run.
pub fn build(tracks: &RunTracks) -> TraceFile {
    let origin = tracks
        .auctioneer
        .iter()
        .chain(tracks.robots.iter().flat_map(|t| &t.records))
        .map(|r| r.start_ns)
        .min()
        .unwrap_or(0);
    let mut t = Timeline {
        origin,
        events: Vec::new(),
    };
    let offsets: Vec<Option<(i64, u64)>> = tracks
        .robots
        .iter()
        .map(|r| super::offset::estimate(&tracks.auctioneer, r))
        .collect();
    auctioneer_events(&mut t, tracks);
    for (robot, offset) in tracks.robots.iter().zip(&offsets) {
        robot_events(&mut t, tracks, robot, *offset);
    }
    TraceFile {
        trace_events: t.events,
        display_time_unit: "ms".into(),
        other_data: Args {
            run: Some(format!("{:016x}", tracks.run)),
            origin_ns: Some(origin),
            clock: Some(
                "this host's CLOCK_MONOTONIC; robots on other hosts shifted by their estimated offsets"
                    .into(),
            ),
            ..Args::default()
        },
    }
}

impl Args {
    /// Arguments naming a round, if there is one (round 0 is none).
    fn of_round(r: &Record) -> Self {
        Args {
            round: (r.round > 0).then_some(r.round),
            ..Args::default()
        }
    }

    /// Arguments naming a process or a thread.
    fn named(name: &str) -> Self {
        Args {
            name: Some(name.into()),
            ..Args::default()
        }
    }

    fn robot(mut self, robot: u32) -> Self {
        self.robot = Some(robot);
        self
    }
}

fn auctioneer_events(t: &mut Timeline, tracks: &RunTracks) {
    let pid = tracks.pid;
    auctioneer_tracks(t, pid);
    let round_end: HashMap<u32, u64> = tracks
        .auctioneer
        .iter()
        .filter(|r| r.kind == Kind::Round)
        .map(|r| (r.round, r.end_ns))
        .collect();
    for r in &tracks.auctioneer {
        let Some((name, cat, tid, args)) = auctioneer_event(r) else {
            continue;
        };
        t.push(r, &name, cat, (pid, tid), args);
        // A round's broadcast is followed by the wait for its bids, until the round ends.
        if r.kind == Kind::Broadcast
            && r.c == sent::ROUND
            && let Some(&end) = round_end.get(&r.round)
        {
            let wait = Record::new(Kind::Broadcast, r.end_ns, end.max(r.end_ns));
            let at = (pid, AUCTIONEER_TID);
            t.push(&wait, "waiting for bids", "wait", at, Args::of_round(r));
        }
    }
}

/// The auctioneer's process and its three tracks, named.
fn auctioneer_tracks(t: &mut Timeline, pid: u32) {
    t.metadata("process_name", (pid, 0), Args::named("auctioneer"));
    let first = Args {
        sort_index: Some(-1),
        ..Args::default()
    };
    t.metadata("process_sort_index", (pid, 0), first);
    for (tid, n) in [
        (AUCTIONEER_TID, "auctioneer"),
        (ROUNDS_TID, "rounds"),
        (RUN_TID, "run"),
    ] {
        t.metadata("thread_name", (pid, tid), Args::named(n));
    }
}

/// An auctioneer record as an event: its name, category, track and arguments (None for
/// the kinds it does not show).
fn auctioneer_event(r: &Record) -> Option<(String, &'static str, u32, Args)> {
    let round = Args::of_round(r);
    let none = Args::default();
    Some(match r.kind {
        Kind::Spawn => ("spawn robot".into(), "startup", RUN_TID, none.robot(r.a)),
        Kind::Services => ("node and services".into(), "startup", RUN_TID, none),
        Kind::Registered => (
            "registered".into(),
            "startup",
            AUCTIONEER_TID,
            none.robot(r.a),
        ),
        Kind::Broadcast => {
            let args = Args {
                woken: Some(r.a),
                ..round
            };
            let name = format!("broadcast {}", message_name(r.c));
            (name, "broadcast", AUCTIONEER_TID, args)
        }
        Kind::BidReceived => (
            "bid received".into(),
            "bid",
            AUCTIONEER_TID,
            round.robot(r.a),
        ),
        Kind::AckReceived => (
            "ack received".into(),
            "ack",
            AUCTIONEER_TID,
            round.robot(r.a),
        ),
        Kind::Round => {
            let args = Args {
                phase: Some(phase_name(r.d).into()),
                closed: Some(r.d & super::probe::ABANDONED == 0),
                bidders: Some(r.a),
                lanes: Some((r.d >> super::probe::LANES_SHIFT) as u32),
                slowest_compute_us: Some(r.b),
                awards: Some(r.c as u32),
                ..round
            };
            (format!("round {}", r.round), "round", ROUNDS_TID, args)
        }
        Kind::Award => {
            let args = Args {
                awards: Some(r.a),
                ..round
            };
            ("award".into(), "award", AUCTIONEER_TID, args)
        }
        Kind::Restart => {
            let args = Args {
                restarts: Some(r.a),
                ..none
            };
            ("restart".into(), "restart", ROUNDS_TID, args)
        }
        Kind::Stretch => (stretch_name(r.c).into(), "stretch", RUN_TID, none),
        Kind::Reference => (reference_name(r.c, r.d).into(), "reference", RUN_TID, none),
        _ => return None,
    })
}

fn robot_events(
    t: &mut Timeline,
    tracks: &RunTracks,
    track: &RobotTrack,
    offset: Option<(i64, u64)>,
) {
    let at = robot_track(t, tracks, track, offset);
    let shift = match (!track.same_clock, offset) {
        (true, Some((o, _))) => o,
        _ => 0,
    };
    let main = (tracks.pid, AUCTIONEER_TID);
    let received: HashMap<u32, u64> = tracks
        .auctioneer
        .iter()
        .filter(|r| r.kind == Kind::BidReceived && r.a == track.robot)
        .map(|r| (r.round, r.start_ns))
        .collect();
    let broadcast: HashMap<u32, u64> = tracks
        .auctioneer
        .iter()
        .filter(|r| r.kind == Kind::Broadcast && r.c == sent::ROUND)
        .map(|r| (r.round, r.start_ns))
        .collect();
    for r in &track.records {
        let r = &shifted(r, shift);
        let Some((name, cat, args)) = robot_event(r) else {
            continue;
        };
        t.push(r, &name, cat, at, args);
        // A bid's computation is where its round's flow passes through the robot.
        if r.kind == Kind::Compute
            && let (Some(&b), Some(&got)) = (broadcast.get(&r.round), received.get(&r.round))
        {
            let id = flow_id(r.round, track.robot);
            t.flow("s", id, b, main);
            t.flow("t", id, r.start_ns, at);
            t.flow("f", id, got, main);
        }
    }
}

/// The robot's track, named (a thread of the auctioneer's process for robots as threads,
/// a process of its own otherwise): where its events go.
fn robot_track(
    t: &mut Timeline,
    tracks: &RunTracks,
    track: &RobotTrack,
    offset: Option<(i64, u64)>,
) -> (u32, u32) {
    let threads = track.pid == tracks.pid;
    let at = if threads {
        (track.pid, ROBOT_THREAD_TID + track.robot)
    } else {
        (track.pid, track.pid)
    };
    let label = format!("robot {} ({})", track.robot, track.species);
    let clock = if track.same_clock {
        "this host's (the estimate is only recorded)"
    } else {
        "another host's: shifted by the estimated offset"
    };
    let meta = Args {
        species: Some(track.species.clone()),
        records: Some(track.records.len() as u64),
        lost: Some(track.lost),
        exited: Some(track.records.iter().any(|r| r.kind == Kind::Exit)),
        clock: Some(clock.into()),
        clock_offset_us: offset.map(|(o, _)| o as f64 / 1000.0),
        clock_uncertainty_us: offset.map(|(_, u)| u as f64 / 1000.0),
        ..Args::named(&label).robot(track.robot)
    };
    if threads {
        t.metadata("thread_name", at, meta);
        return at;
    }
    t.metadata("process_name", at, meta);
    let place = Args {
        sort_index: Some(track.robot as i64),
        ..Args::default()
    };
    t.metadata("process_sort_index", at, place);
    t.metadata("thread_name", at, Args::named(&label));
    at
}

/// A robot's record as an event: its name, category and arguments (None for the kinds it
/// does not show).
fn robot_event(r: &Record) -> Option<(String, &'static str, Args)> {
    let args = Args::of_round(r);
    Some(match r.kind {
        Kind::Launched => ("launched".into(), "startup", args),
        Kind::Join => ("join (node and services)".into(), "startup", args),
        Kind::Drain => {
            let args = Args {
                messages: Some(r.a),
                ..args
            };
            ("drain".into(), "drain", args)
        }
        Kind::Decode => ("decode and update board".into(), "decode", args),
        Kind::Compute => {
            let args = Args {
                compute_us: Some(r.a),
                ..args
            };
            ("compute bid".into(), "compute", args)
        }
        Kind::Send => (format!("send {}", message_name(r.c)), "send", args),
        Kind::Handle => {
            let what = match r.c {
                sent::READY => "handle roster",
                sent::ACK => "handle final",
                sent::REGISTER => "handle round before the roster",
                _ => "handle end",
            };
            (what.into(), "handle", args)
        }
        Kind::Exit => ("exit".into(), "exit", args),
        _ => return None,
    })
}

fn shifted(r: &Record, by: i64) -> Record {
    let move_ns = |ns: u64| (ns as i64 - by).max(0) as u64;
    Record {
        start_ns: move_ns(r.start_ns),
        end_ns: move_ns(r.end_ns),
        ..*r
    }
}

/// Writes `trace` to `path` whole or not at all (a temporary file, then renamed).
pub fn write(path: &Path, trace: &TraceFile) -> Result<(), String> {
    let shown = path.display();
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let name = path
        .file_name()
        .ok_or_else(|| format!("--trace {shown}: not a file name"))?;
    let temp = dir.join(format!(
        ".{}.{}.tmp",
        name.to_string_lossy(),
        std::process::id()
    ));
    let written = std::fs::File::create(&temp)
        .map_err(|e| e.to_string())
        .and_then(|f| {
            let mut w = std::io::BufWriter::with_capacity(1 << 20, f);
            serde_json::to_writer(&mut w, trace).map_err(|e| e.to_string())?;
            std::io::Write::flush(&mut w).map_err(|e| e.to_string())
        })
        .and_then(|_| std::fs::rename(&temp, path).map_err(|e| e.to_string()));
    if written.is_err() {
        let _ = std::fs::remove_file(&temp);
    }
    written.map_err(|e| format!("--trace {shown}: {e}"))
}

/// Reads a trace file.
pub fn read(path: &Path) -> Result<TraceFile, String> {
    let file = std::fs::File::open(path).map_err(|e| format!("{}: {e}", path.display()))?;
    serde_json::from_reader(std::io::BufReader::with_capacity(1 << 20, file))
        .map_err(|e| format!("{}: not a Chrome trace-event file: {e}", path.display()))
}
