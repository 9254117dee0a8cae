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
    /// The robot.
    pub robot: u32,
    /// Its species' name.
    pub species: String,
    /// Its OS process (the auctioneer's for a robot thread).
    pub pid: u32,
    /// Its records.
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
    /// Its records.
    pub auctioneer: Vec<Record>,
    /// The robots'.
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

fn auctioneer_events(t: &mut Timeline, tracks: &RunTracks) {
    let pid = tracks.pid;
    let name = |n: &str| Args {
        name: Some(n.into()),
        ..Args::default()
    };
    t.metadata("process_name", (pid, 0), name("auctioneer"));
    t.metadata(
        "process_sort_index",
        (pid, 0),
        Args {
            sort_index: Some(-1),
            ..Args::default()
        },
    );
    for (tid, n) in [
        (AUCTIONEER_TID, "auctioneer"),
        (ROUNDS_TID, "rounds"),
        (RUN_TID, "run"),
    ] {
        t.metadata("thread_name", (pid, tid), name(n));
    }
    let round_end: HashMap<u32, u64> = tracks
        .auctioneer
        .iter()
        .filter(|r| r.kind == Kind::Round)
        .map(|r| (r.round, r.end_ns))
        .collect();
    let main = (pid, AUCTIONEER_TID);
    for r in &tracks.auctioneer {
        let round = (r.round > 0).then_some(r.round);
        match r.kind {
            Kind::Spawn => t.push(
                r,
                "spawn robot",
                "startup",
                (pid, RUN_TID),
                Args {
                    robot: Some(r.a),
                    ..Args::default()
                },
            ),
            Kind::Services => t.push(
                r,
                "node and services",
                "startup",
                (pid, RUN_TID),
                Args::default(),
            ),
            Kind::Registered => t.push(
                r,
                "registered",
                "startup",
                main,
                Args {
                    robot: Some(r.a),
                    ..Args::default()
                },
            ),
            Kind::Broadcast => {
                let what = message_name(r.c);
                t.push(
                    r,
                    &format!("broadcast {what}"),
                    "broadcast",
                    main,
                    Args {
                        round,
                        woken: Some(r.a),
                        ..Args::default()
                    },
                );
                if let Some(&end) = round_end.get(&r.round).filter(|_| r.c == sent::ROUND) {
                    let wait = Record::new(Kind::Broadcast, r.end_ns, end.max(r.end_ns));
                    t.push(
                        &wait,
                        "waiting for bids",
                        "wait",
                        main,
                        Args {
                            round,
                            ..Args::default()
                        },
                    );
                }
            }
            Kind::BidReceived => t.push(
                r,
                "bid received",
                "bid",
                main,
                Args {
                    round,
                    robot: Some(r.a),
                    ..Args::default()
                },
            ),
            Kind::AckReceived => t.push(
                r,
                "ack received",
                "ack",
                main,
                Args {
                    round,
                    robot: Some(r.a),
                    ..Args::default()
                },
            ),
            Kind::Round => t.push(
                r,
                &format!("round {}", r.round),
                "round",
                (pid, ROUNDS_TID),
                Args {
                    round,
                    phase: Some(phase_name(r.d).into()),
                    closed: Some(r.d & super::probe::ABANDONED == 0),
                    bidders: Some(r.a),
                    lanes: Some((r.d >> super::probe::LANES_SHIFT) as u32),
                    slowest_compute_us: Some(r.b),
                    awards: Some(r.c as u32),
                    ..Args::default()
                },
            ),
            Kind::Award => t.push(
                r,
                "award",
                "award",
                main,
                Args {
                    round,
                    awards: Some(r.a),
                    ..Args::default()
                },
            ),
            Kind::Restart => t.push(
                r,
                "restart",
                "restart",
                (pid, ROUNDS_TID),
                Args {
                    restarts: Some(r.a),
                    ..Args::default()
                },
            ),
            Kind::Stretch => t.push(
                r,
                stretch_name(r.c),
                "stretch",
                (pid, RUN_TID),
                Args::default(),
            ),
            Kind::Reference => t.push(
                r,
                reference_name(r.c, r.d),
                "reference",
                (pid, RUN_TID),
                Args::default(),
            ),
            _ => {}
        }
    }
}

fn robot_events(
    t: &mut Timeline,
    tracks: &RunTracks,
    track: &RobotTrack,
    offset: Option<(i64, u64)>,
) {
    let threads = track.pid == tracks.pid;
    let at = if threads {
        (track.pid, ROBOT_THREAD_TID + track.robot)
    } else {
        (track.pid, track.pid)
    };
    let label = format!("robot {} ({})", track.robot, track.species);
    let exited = track.records.iter().any(|r| r.kind == Kind::Exit);
    let correct = !track.same_clock;
    let meta = Args {
        name: Some(label.clone()),
        robot: Some(track.robot),
        species: Some(track.species.clone()),
        records: Some(track.records.len() as u64),
        lost: Some(track.lost),
        exited: Some(exited),
        clock: Some(
            if correct {
                "another host's: shifted by the estimated offset"
            } else {
                "this host's (the estimate is only recorded)"
            }
            .into(),
        ),
        clock_offset_us: offset.map(|(o, _)| o as f64 / 1000.0),
        clock_uncertainty_us: offset.map(|(_, u)| u as f64 / 1000.0),
        ..Args::default()
    };
    if threads {
        t.metadata("thread_name", at, meta);
    } else {
        t.metadata("process_name", at, meta);
        t.metadata(
            "process_sort_index",
            at,
            Args {
                sort_index: Some(track.robot as i64),
                ..Args::default()
            },
        );
        t.metadata(
            "thread_name",
            at,
            Args {
                name: Some(label),
                ..Args::default()
            },
        );
    }
    let shift = match (correct, offset) {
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
        let round = (r.round > 0).then_some(r.round);
        let args = Args {
            round,
            ..Args::default()
        };
        match r.kind {
            Kind::Launched => t.push(r, "launched", "startup", at, args),
            Kind::Join => t.push(r, "join (node and services)", "startup", at, args),
            Kind::Drain => t.push(
                r,
                "drain",
                "drain",
                at,
                Args {
                    messages: Some(r.a),
                    ..args
                },
            ),
            Kind::Decode => t.push(r, "decode and update board", "decode", at, args),
            Kind::Compute => {
                t.push(
                    r,
                    "compute bid",
                    "compute",
                    at,
                    Args {
                        compute_us: Some(r.a),
                        ..args
                    },
                );
                if let (Some(&b), Some(&got)) = (broadcast.get(&r.round), received.get(&r.round)) {
                    let id = flow_id(r.round, track.robot);
                    t.flow("s", id, b, main);
                    t.flow("t", id, r.start_ns, at);
                    t.flow("f", id, got, main);
                }
            }
            Kind::Send => t.push(r, &format!("send {}", message_name(r.c)), "send", at, args),
            Kind::Handle => {
                let what = match r.c {
                    sent::READY => "handle roster",
                    sent::ACK => "handle final",
                    sent::REGISTER => "handle round before the roster",
                    _ => "handle end",
                };
                t.push(r, what, "handle", at, args)
            }
            Kind::Exit => t.push(r, "exit", "exit", at, args),
            _ => {}
        }
    }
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
