//! `rata run --trace`: one Chrome trace-event timeline of a whole run, from real robot
//! processes, checked for what it must hold (every round, every bid, their order on the
//! shared clock, every robot), against the run's own numbers, and under a robot's death.

use rata_core::swarm::{self, SwarmConfig, TransportKind, Verdict};
use rata_proto::knowledge::Knowledge;
use rata_solvers::scenario;
use rata_tests::{bin, rata, rata_json, run_id, scenario_path, success_json, temp_dir};
use serde_json::Value;
use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::path::Path;
use std::sync::atomic::AtomicBool;

/// The events of a trace file read as plain JSON, each checked to be a Chrome trace event.
fn chrome_events(path: &Path) -> Vec<Value> {
    let doc: Value = serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap();
    let events = doc["traceEvents"].as_array().expect("traceEvents").clone();
    for e in &events {
        let ph = e["ph"].as_str().unwrap();
        assert!(["X", "i", "s", "t", "f", "M"].contains(&ph), "{e}");
        assert!(
            e["name"].is_string() && e["pid"].is_u64() && e["tid"].is_u64(),
            "{e}"
        );
        assert!(e["ts"].as_f64().is_some_and(|t| t >= 0.0), "{e}");
        if ph == "X" {
            assert!(e["dur"].as_f64().is_some_and(|d| d >= 0.0), "{e}");
        }
        if ["s", "t", "f"].contains(&ph) {
            assert!(e["id"].is_u64(), "{e}");
        }
    }
    events
}

fn ns(e: &Value) -> i64 {
    (e["ts"].as_f64().unwrap() * 1000.0).round() as i64
}

fn end_ns(e: &Value) -> i64 {
    ((e["ts"].as_f64().unwrap() + e["dur"].as_f64().unwrap_or(0.0)) * 1000.0).round() as i64
}

fn cat<'a>(events: &'a [Value], c: &str) -> Vec<&'a Value> {
    events.iter().filter(|e| e["cat"] == c).collect()
}

fn round_of(e: &Value) -> u64 {
    e["args"]["round"].as_u64().unwrap()
}

/// Each robot's track (pid, tid) by robot id, from the metadata.
fn robot_tracks(events: &[Value]) -> BTreeMap<u64, (u64, u64)> {
    events
        .iter()
        .filter(|e| e["ph"] == "M" && e["args"]["robot"].is_u64())
        .map(|e| {
            let at = (e["pid"].as_u64().unwrap(), e["tid"].as_u64().unwrap());
            (e["args"]["robot"].as_u64().unwrap(), at)
        })
        .collect()
}

/// Every bid on its robot's track, in order on the one clock: its round's broadcast, the
/// robot woken, its computation, its send, the auctioneer's receipt, the award.
fn check_every_bid(events: &[Value], robots: &BTreeMap<u64, (u64, u64)>) -> usize {
    let at = |e: &Value| (e["pid"].as_u64().unwrap(), e["tid"].as_u64().unwrap());
    let broadcast: HashMap<u64, &Value> = cat(events, "broadcast")
        .into_iter()
        .filter(|e| e["name"] == "broadcast round")
        .map(|e| (round_of(e), e))
        .collect();
    let award: HashMap<u64, &Value> = cat(events, "award")
        .into_iter()
        .map(|e| (round_of(e), e))
        .collect();
    let track_of: HashMap<(u64, u64), u64> = robots.iter().map(|(&r, &t)| (t, r)).collect();
    let on = |c: &str| -> HashMap<(u64, u64), &Value> {
        cat(events, c)
            .into_iter()
            .filter(|e| e["args"]["round"].is_u64() && track_of.contains_key(&at(e)))
            .map(|e| ((track_of[&at(e)], round_of(e)), e))
            .collect()
    };
    let (computes, sends) = (on("compute"), on("send"));
    let drains = cat(events, "drain");
    let mut checked = 0;
    for got in cat(events, "bid") {
        let (round, robot) = (round_of(got), got["args"]["robot"].as_u64().unwrap());
        let b = broadcast[&round];
        let c = computes[&(robot, round)];
        let s = sends[&(robot, round)];
        let woken = drains
            .iter()
            .find(|d| at(d) == at(c) && ns(d) <= ns(c) && end_ns(d) >= end_ns(c))
            .expect("the drain the bid was computed in");
        let chain = [
            ("broadcast", ns(b)),
            ("woken", ns(woken)),
            ("computing", ns(c)),
            ("computed", end_ns(c)),
            ("sent", ns(s)),
            ("received", ns(got)),
        ];
        for w in chain.windows(2) {
            assert!(w[0].1 <= w[1].1, "round {round} robot {robot}: {chain:?}");
        }
        if let Some(a) = award.get(&round) {
            assert!(
                ns(got) <= ns(a),
                "round {round} robot {robot}: after its award"
            );
        }
        checked += 1;
    }
    checked
}

#[test]
fn a_traced_run_is_one_chrome_timeline_of_every_process_and_agrees_with_the_run() {
    let dir = temp_dir("trace-run");
    let file = dir.join("run.json");
    let run = rata_json(&["run", "--trace", file.to_str().unwrap(), "--json"]);
    assert_eq!(run["verdict"], "complete");
    assert_eq!(run["trace"]["file"], file.to_str().unwrap());
    let meta = std::fs::metadata(&file).unwrap();
    assert_eq!(run["trace"]["bytes"], meta.len());
    use std::os::unix::fs::PermissionsExt;
    assert_eq!(meta.permissions().mode() & 0o077, 0, "private to the user");
    let events = chrome_events(&file);

    // A process track per OS process: the auctioneer and each of the 15 robots, named.
    let names: BTreeSet<String> = events
        .iter()
        .filter(|e| e["name"] == "process_name")
        .map(|e| e["args"]["name"].as_str().unwrap().to_string())
        .collect();
    let mut expected: BTreeSet<String> = (0..15)
        .map(|i| format!("robot {i} (species-{})", if i < 6 { 1 } else { 2 }))
        .collect();
    expected.insert("auctioneer".into());
    assert_eq!(names, expected);
    let robots = robot_tracks(&events);
    let pids: BTreeSet<u64> = robots.values().map(|t| t.0).collect();
    assert_eq!(pids.len(), 15, "one OS process per robot");

    // Every round has its broadcast; the final its own.
    let rounds = run["rounds"].as_u64().unwrap();
    let broadcasts = cat(&events, "broadcast");
    let bidding: BTreeSet<u64> = broadcasts
        .iter()
        .filter(|e| e["name"] == "broadcast round")
        .map(|e| round_of(e))
        .collect();
    assert_eq!(bidding, (1..rounds).collect::<BTreeSet<_>>());
    let finals: Vec<u64> = broadcasts
        .iter()
        .filter(|e| e["name"] == "broadcast final")
        .map(|e| round_of(e))
        .collect();
    assert_eq!(finals, vec![rounds]);

    // One bid per bidder, on the robots' tracks and received.
    for r in cat(&events, "round") {
        let (round, bidders) = (round_of(r), r["args"]["bidders"].as_u64().unwrap());
        let on_robots = cat(&events, "compute")
            .iter()
            .filter(|e| round_of(e) == round)
            .count() as u64;
        let received = cat(&events, "bid")
            .iter()
            .filter(|e| round_of(e) == round)
            .count() as u64;
        assert_eq!((on_robots, received), (bidders, bidders), "round {round}");
    }
    let bids = check_every_bid(&events, &robots);
    assert_eq!(bids as u64, run["latency_us"]["samples"].as_u64().unwrap());
    // Each bid's flow: the broadcast, the robot's computation, the receipt.
    let flows = |ph: &str| events.iter().filter(|e| e["ph"] == ph).count();
    assert_eq!((flows("s"), flows("t"), flows("f")), (bids, bids, bids));

    // Every robot took part: registered, bid or not, and exited.
    for (robot, track) in &robots {
        let on_track = |c: &str| {
            events.iter().any(|e| {
                e["cat"] == c && (e["pid"].as_u64().unwrap(), e["tid"].as_u64().unwrap()) == *track
            })
        };
        assert!(
            on_track("startup") && on_track("send") && on_track("exit"),
            "robot {robot}"
        );
    }
    let named: BTreeSet<&str> = cat(&events, "stretch")
        .iter()
        .chain(cat(&events, "reference").iter())
        .map(|e| e["name"].as_str().unwrap())
        .collect();
    let want = [
        "registration",
        "start",
        "auction",
        "final and dismissal",
        "spawn robots",
    ];
    assert!(want.iter().all(|w| named.contains(w)), "{named:?}");
    assert!(
        named.contains("greedy (centralized twin)") && named.contains("optimum"),
        "{named:?}"
    );

    // The summary, from the trace alone, says what the run said.
    let summary = rata_json(&["trace", "summary", file.to_str().unwrap(), "--json"]);
    for key in ["latency_us", "bid_compute_us", "round_cost"] {
        assert_eq!(summary[key], run[key], "{key}");
    }
    assert_eq!(summary["robots"], 15);
    assert_eq!(summary["bids"].as_u64(), Some(bids as u64));
    let normal = |p: &str| {
        p.replace("round_cost.growth.", "round_cost.")
            .replace("round_cost.exchange.", "round_cost.")
    };
    rata_tests::assert_documented("`rata trace summary --json`", &[summary], &normal);

    // Nothing but the trace is left beside it.
    let left: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(left, vec![std::ffi::OsString::from("run.json")]);
    std::fs::remove_dir_all(&dir).unwrap();
}

fn traced(config: &SwarmConfig, file: Option<&Path>) -> swarm::SwarmReport {
    let config = SwarmConfig {
        trace: file.map(Path::to_path_buf),
        ..config.clone()
    };
    swarm::run(&config, &AtomicBool::new(false), &mut |_| {}).unwrap()
}

#[test]
fn tracing_changes_no_allocation_over_processes_or_threads() {
    let dir = temp_dir("trace-same");
    let sc = scenario::load(&scenario_path("swarm-100x5x3.toml"))
        .unwrap()
        .scenario;
    for transport in [TransportKind::Iceoryx2, TransportKind::Channels] {
        let mut config = SwarmConfig::new(sc.clone(), 0);
        config.transport = transport;
        config.agent = bin("rata-agent");
        config.with_optimum = false;
        config.knowledge = Knowledge::Prior;
        config.run = u64::from_str_radix(&run_id(transport.name()), 16).unwrap();
        let plain = traced(&config, None);
        let file = dir.join(format!("{}.json", transport.name()));
        let with = traced(&config, Some(&file));
        assert_eq!(plain.verdict, Verdict::Complete);
        assert_eq!(with.assignment, plain.assignment, "{}", transport.name());
        assert_eq!(with.rounds, plain.rounds, "{}", transport.name());
        let events = chrome_events(&file);
        let robots = robot_tracks(&events);
        assert_eq!(robots.len(), 100, "{}", transport.name());
        let bids = check_every_bid(&events, &robots);
        assert_eq!(bids as u64, with.latency_us.samples);
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_killed_robots_partial_track_is_kept() {
    let dir = temp_dir("trace-killed");
    let file = dir.join("run.json");
    let mut config = SwarmConfig::new(scenario::emergency_response(), 0);
    config.agent = bin("rata-agent");
    config.with_optimum = false;
    config.run = u64::from_str_radix(&run_id("trace-killed"), 16).unwrap();
    // Robot 3 kills itself (SIGKILL) after it has handled 3 messages.
    config.faults = vec![(3, 3)];
    let report = traced(&config, Some(&file));
    assert_eq!(report.dropped.len(), 1);
    assert_eq!(report.dropped[0].robot, 3);
    let events = chrome_events(&file);
    let robots = robot_tracks(&events);
    assert_eq!(robots.len(), 15, "the dead robot's track is there too");
    let meta = events
        .iter()
        .find(|e| e["name"] == "process_name" && e["args"]["robot"] == 3)
        .unwrap();
    assert_eq!(meta["args"]["exited"], false);
    let track = robots[&3];
    let kept: Vec<&str> = events
        .iter()
        .filter(|e| {
            (e["pid"].as_u64().unwrap(), e["tid"].as_u64().unwrap()) == track && e["ph"] != "M"
        })
        .map(|e| e["name"].as_str().unwrap())
        .collect();
    // What it did before it died: launched, joined, registered, took the roster.
    for what in [
        "launched",
        "join (node and services)",
        "send registration",
        "handle roster",
    ] {
        assert!(kept.contains(&what), "{kept:?}");
    }
    assert!(!kept.contains(&"exit"), "{kept:?}");
    // The others finished.
    let exited = events
        .iter()
        .filter(|e| e["name"] == "process_name" && e["args"]["exited"] == true)
        .count();
    assert_eq!(exited, 14);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn trace_plot_draws_and_bad_traces_and_paths_are_refused() {
    let dir = temp_dir("trace-cli");
    let file = dir.join("run.json");
    let out = rata(&[
        "run",
        "--transport",
        "channels",
        "--no-optimum",
        "--trace",
        file.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains(&format!("trace        {}", file.display())),
        "{text}"
    );
    let plot = |out: &Path| {
        rata(&[
            "trace",
            "plot",
            file.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
    };
    let plots = dir.join("plots");
    let out = plot(&plots);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let png = std::fs::read(plots.join("timeline.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    let svg = std::fs::read_to_string(plots.join("timeline.svg")).unwrap();
    assert!(svg.contains("auctioneer") && svg.contains("robot 0 (species-1)"));
    // The same trace draws the same file.
    let again = dir.join("again");
    assert!(plot(&again).status.success());
    assert_eq!(
        std::fs::read_to_string(again.join("timeline.svg")).unwrap(),
        svg
    );
    let summary = rata(&["trace", "summary", file.to_str().unwrap()]);
    let table = String::from_utf8_lossy(&summary.stdout);
    for phase in [
        "wake-up", "drain", "decode", "compute", "send", "return", "award",
    ] {
        assert!(table.lines().any(|l| l.starts_with(phase)), "{table}");
    }

    // Not a trace: exit 2, the file named.
    let not = dir.join("not.json");
    std::fs::write(&not, "{\"traceEvents\": 3}").unwrap();
    let out = rata(&["trace", "summary", not.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("not.json: not a Chrome trace-event file"),
        "{err}"
    );
    // A trace path that cannot be written: refused before anything runs.
    let nowhere = dir.join("missing").join("run.json");
    let out = rata(&[
        "run",
        "--transport",
        "channels",
        "--trace",
        nowhere.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains(&format!("--trace {}", nowhere.display())),
        "{err}"
    );
    let out = rata(&[
        "run",
        "--transport",
        "channels",
        "--trace",
        dir.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("is a directory"));

    // A bench sweep traces each run into its own file.
    let traces = dir.join("sweep");
    let out = rata(&[
        "bench",
        "swarm",
        "--robots",
        "4",
        "--transport",
        "channels",
        "--wait",
        "event",
        "--repeat",
        "2",
        "--hop-iterations",
        "200",
        "--trace",
        traces.to_str().unwrap(),
        "--json",
    ]);
    let sweep = success_json(&out, "rata bench swarm --trace");
    let mut files: Vec<String> = std::fs::read_dir(&traces)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    files.sort();
    assert_eq!(
        files,
        ["4-channels-event-0.json", "4-channels-event-1.json"]
    );
    let first = rata_json(&[
        "trace",
        "summary",
        traces.join(&files[0]).to_str().unwrap(),
        "--json",
    ]);
    let row = &sweep["results"][0];
    assert_eq!(first["round_cost"]["mean_us"], row["round_us"]);
    std::fs::remove_dir_all(&dir).unwrap();
}
