//! The zenoh transport (feature `zenoh`): real robot processes over TCP, on loopback and
//! across two network namespaces (as root: those tests are ignored unless asked for, with
//! `-- --ignored`, and fail there without root).

use rata_tests::{
    agent_wrapper, bin, kill, rata_json, robot_process, run_id, spawn_command, success_json,
    temp_dir,
};
use serde_json::{Value, json};
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

const RUN_LIMIT: Duration = Duration::from_secs(60);

/// One namespace test at a time, so that each can check that nothing of it is left.
static NETNS: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn netns_lock() -> std::sync::MutexGuard<'static, ()> {
    NETNS.lock().unwrap_or_else(|e| e.into_inner())
}

/// Robot 0 bids in the first round but takes a minute to: the auction waits on it.
const SLOW_ROBOT_0: &str =
    r#"case " $* " in *" --robot 0 "*) set -- "$@" --bid-delay-ms 60000;; esac"#;

/// Runs `cmd` (a run whose robot 0 is slow to bid), SIGKILLs robot 0 once the auction has
/// started, and checks that it alone is dropped and the run finished within 2 s of the kill
/// (the drop, the rest of the auction and the report).
fn kill_robot_0_mid_auction(cmd: Command, run: &str) {
    let mut w = spawn_command(cmd);
    w.wait_for("auction started", RUN_LIMIT);
    let victim = robot_process(run, 0).expect("robot 0 runs");
    let killed_at = Instant::now();
    kill(victim, "-KILL");
    let (status, out) = w.finish(RUN_LIMIT);
    let took = killed_at.elapsed();
    assert!(status.success(), "{status}");
    let v: Value = serde_json::from_str(&out).unwrap();
    let dropped = v["dropped"].as_array().unwrap();
    assert_eq!(dropped.len(), 1, "{dropped:?}");
    assert_eq!(v["dropped"][0]["robot"], 0);
    assert!(v["robots"][0]["task"].is_null());
    assert!(took < Duration::from_secs(2), "{took:?}");
}

fn iceoryx2_run() -> Value {
    let run = run_id("zenoh-reference");
    rata_json(&["run", "--run-id", &run, "--json"])
}

#[test]
fn the_default_swarm_over_zenoh_equals_iceoryx2_robot_by_robot() {
    let run = run_id("zenoh-loopback");
    let v = rata_json(&["run", "--transport", "zenoh", "--run-id", &run, "--json"]);
    assert_eq!(v["transport"], "zenoh");
    assert_eq!(v["verdict"], "complete");
    assert_eq!(v["dropped"], json!([]));
    assert_eq!(v["greedy_agrees"], true);
    let reference = iceoryx2_run();
    assert_eq!(v["robots"], reference["robots"]);
    assert_eq!(v["rounds"], reference["rounds"]);
}

/// The example mission over zenoh: robots killed and called away, a requirement raised, a
/// task added and one removed, each repair the same as over iceoryx2, event by event.
#[test]
fn the_example_mission_over_zenoh_equals_iceoryx2s_event_by_event() {
    let file = rata_tests::scenario_path("mission-emergency.toml");
    let mission = |transport: &str| {
        let run = run_id(&format!("zenoh-mission-{transport}"));
        let args = ["mission", file.to_str().unwrap(), "--transport", transport];
        rata_json(
            &[
                &args[..],
                &["--run-id", &run, "--reference-seconds", "0", "--json"],
            ]
            .concat(),
        )
    };
    let (over_zenoh, over_iceoryx2) = (mission("zenoh"), mission("iceoryx2"));
    assert_eq!(over_zenoh["complete"], true);
    let rows = |v: &Value| -> Vec<Value> {
        let row = |e: &Value| {
            json!([
                e["robots"],
                e["repair"]["moved"],
                e["repair"]["rounds"],
                e["min_log_success"]
            ])
        };
        v["events"].as_array().unwrap().iter().map(row).collect()
    };
    assert_eq!(rows(&over_zenoh), rows(&over_iceoryx2));
    assert_eq!(rows(&over_zenoh).len(), 5);
    assert_eq!(over_zenoh["swarm"]["assignment"], json!([[4, 5], [0, 2]]));
}

#[test]
fn robots_as_if_on_other_hosts_hand_their_traces_over_and_their_offsets_are_estimated() {
    // Each robot records into a directory of its own, as on another host: the auctioneer
    // finds no file of it and must take the track the robot hands over at its end.
    let dir = temp_dir("zenoh-trace");
    let elsewhere = dir.join("elsewhere");
    std::fs::create_dir_all(&elsewhere).unwrap();
    let prelude = format!(
        r#"n=$#; prev=""
for a in "$@"; do
  if [ "$prev" = "--trace" ]; then a="{}/$(basename "$a")"; fi
  set -- "$@" "$a"; prev="$a"
done
shift $n"#,
        elsewhere.display()
    );
    let remote = agent_wrapper(&dir, "remote-robot", &prelude);
    let file = dir.join("run.json");
    let run = run_id("zenoh-trace");
    let out = Command::new(bin("rata"))
        .args([
            "run",
            "--transport",
            "zenoh",
            "--run-id",
            &run,
            "--no-optimum",
            "--json",
        ])
        .args(["--trace", file.to_str().unwrap()])
        .env("RATA_AGENT", &remote)
        .output()
        .unwrap();
    let v = success_json(&out, "rata run --transport zenoh --trace");
    assert_eq!(v["verdict"], "complete");
    assert_eq!(
        std::fs::read_dir(&elsewhere).unwrap().count(),
        15,
        "each robot's own file"
    );
    let trace: Value = serde_json::from_slice(&std::fs::read(&file).unwrap()).unwrap();
    let robots: Vec<&Value> = trace["traceEvents"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|e| e["name"] == "process_name" && e["args"]["robot"].is_u64())
        .collect();
    assert_eq!(robots.len(), 15, "every robot's track, handed over");
    for r in robots {
        let args = &r["args"];
        assert_eq!(
            args["clock"],
            "another host's: shifted by the estimated offset"
        );
        assert_eq!(args["exited"], true);
        let (offset, within) = (
            args["clock_offset_us"].as_f64().unwrap(),
            args["clock_uncertainty_us"].as_f64().unwrap(),
        );
        // One host, so the true offset is 0 (to the clocks' pairing, under a microsecond):
        // the estimate is off by at most its uncertainty, half the shortest round trip.
        assert!(offset.abs() <= within + 1.0, "{args}");
        assert!(within > 0.0 && within < 5_000.0, "{args}");
    }
    let summary = rata_json(&["trace", "summary", file.to_str().unwrap(), "--json"]);
    assert_eq!(summary["bids"], v["latency_us"]["samples"]);
    assert_eq!(summary["latency_us"], v["latency_us"]);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_robot_killed_mid_auction_over_zenoh_is_dropped_within_two_seconds() {
    let dir = temp_dir("kill");
    let slow = agent_wrapper(&dir, "slow-robot-0", SLOW_ROBOT_0);
    let run = run_id("zenoh-kill");
    let mut cmd = Command::new(bin("rata"));
    cmd.args(["run", "--transport", "zenoh", "--run-id", &run])
        .args(["--bid-timeout", "120000", "--json"])
        .env("RATA_AGENT", &slow);
    kill_robot_0_mid_auction(cmd, &run);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn robots_that_fail_authentication_are_refused_and_the_run_says_so() {
    let dir = temp_dir("auth");
    let dict = dir.join("dictionary.txt");
    std::fs::write(&dict, "robot:secret-of-the-lab\n").unwrap();
    let config = |name: &str, body: String| {
        let path = dir.join(name);
        std::fs::write(&path, body).unwrap();
        path
    };
    let auctioneer = config(
        "auctioneer.json5",
        format!(
            r#"{{ transport: {{ auth: {{ usrpwd: {{ dictionary_file: "{}" }} }} }} }}"#,
            dict.display()
        ),
    );
    let robot = |password: &str| {
        config(
            &format!("robot-{password}.json5"),
            format!(
                r#"{{ transport: {{ auth: {{ usrpwd: {{ user: "robot", password: "{password}" }} }} }} }}"#
            ),
        )
    };
    let run_with = |robot_config: &Path| {
        let run = run_id(&format!("zenoh-auth-{}", robot_config.display()));
        Command::new(bin("rata"))
            .args(["run", "--transport", "zenoh", "--run-id", &run, "--json"])
            .arg("--zenoh-config")
            .arg(&auctioneer)
            .arg("--robot-zenoh-config")
            .arg(robot_config)
            .output()
            .unwrap()
    };
    let good = run_with(&robot("secret-of-the-lab"));
    let v = success_json(&good, "the run with the right password");
    assert_eq!(v["verdict"], "complete");
    assert_eq!(v["dropped"], json!([]));

    let bad = run_with(&robot("guessed"));
    assert_eq!(bad.status.code(), Some(1));
    let v: Value = serde_json::from_slice(&bad.stdout).unwrap();
    assert_eq!(v["verdict"], "no_robots");
    assert_eq!(v["dropped"].as_array().unwrap().len(), 15);
    let stderr = String::from_utf8_lossy(&bad.stderr);
    assert!(stderr.contains("no robot took part"), "{stderr}");
    assert_eq!(
        stderr.matches("cannot join run").count(),
        15,
        "each refused robot says so: {stderr}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `scripts/netns-swarm.sh` with `args` (as root: these tests are ignored unless asked
/// for); it fails where the kernel lacks what it needs.
fn netns_swarm(args: &[&str], env: &[(&str, &Path)]) -> (std::process::Output, Duration) {
    rata_tests::require_root("network namespaces");
    let script = rata_tests::repo().join("scripts/netns-swarm.sh");
    let mut cmd = Command::new(script);
    cmd.args(args).env("RATA", bin("rata"));
    for (k, v) in env {
        cmd.env(k, v);
    }
    let started = Instant::now();
    let out = cmd.output().unwrap();
    assert_ne!(
        out.status.code(),
        Some(77),
        "netns-swarm.sh cannot run here: {}",
        String::from_utf8_lossy(&out.stderr).trim()
    );
    (out, started.elapsed())
}

fn namespaces_left() -> String {
    let out = Command::new("ip").args(["netns", "list"]).output().unwrap();
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .filter(|l| l.starts_with("rt"))
        .collect::<Vec<_>>()
        .join(",")
}

#[test]
#[ignore = "needs root: network namespaces"]
fn across_two_network_namespaces_the_allocation_equals_iceoryx2s() {
    let _one = netns_lock();
    let (out, _) = netns_swarm(&[], &[]);
    let v = success_json(&out, "netns-swarm.sh");
    assert_eq!(v["transport"], "zenoh");
    assert_eq!(v["verdict"], "complete");
    assert_eq!(v["robots"], iceoryx2_run()["robots"]);
    assert_eq!(namespaces_left(), "", "namespaces left behind");
}

#[test]
#[ignore = "needs root: network namespaces"]
fn across_namespaces_a_robot_killed_mid_auction_is_dropped_within_two_seconds() {
    let _one = netns_lock();
    rata_tests::require_root("network namespaces");
    let dir = temp_dir("netns-kill");
    let slow = agent_wrapper(&dir, "slow-robot-0", SLOW_ROBOT_0);
    let run = run_id("netns-kill");
    let script = rata_tests::repo().join("scripts/netns-swarm.sh");
    let mut cmd = Command::new(script);
    cmd.args(["--", "--run-id", &run, "--bid-timeout", "120000"])
        .env("RATA", bin("rata"))
        .env("NETNS_AGENT", &slow);
    kill_robot_0_mid_auction(cmd, &run);
    assert_eq!(namespaces_left(), "", "namespaces left behind");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
#[ignore = "needs root: network namespaces"]
fn across_a_slow_link_the_auction_completes_and_each_round_pays_the_round_trip() {
    let _one = netns_lock();
    let (plain, _) = netns_swarm(&[], &[]);
    let plain = success_json(&plain, "netns-swarm.sh");
    let mut line = format!(
        "auction over the plain link {:.3} s",
        plain["timings"]["auction_s"].as_f64().unwrap()
    );
    for delay_ms in [2.0, 10.0] {
        let (out, _) = netns_swarm(&["--delay", &delay_ms.to_string()], &[]);
        let v = success_json(&out, &format!("netns-swarm.sh --delay {delay_ms}"));
        assert_eq!(v["verdict"], "complete");
        assert_eq!(v["robots"], plain["robots"]);
        // Every round is a broadcast out and bids back: at least one delayed round trip.
        let (auction, rounds) = (
            v["timings"]["auction_s"].as_f64().unwrap(),
            v["rounds"].as_f64().unwrap(),
        );
        assert!(
            auction >= (rounds - 1.0) * 2.0 * delay_ms / 1e3,
            "{auction} s, {rounds} rounds"
        );
        line += &format!(", {delay_ms} ms each way {auction:.3} s ({rounds} rounds)");
    }
    eprintln!("{line}");
    assert_eq!(namespaces_left(), "", "namespaces left behind");
}

#[test]
fn bad_endpoints_are_refused_with_the_flag_named() {
    for (args, want) in [
        (
            &["--listen", "udp/1.2.3.4"][..],
            "--listen: expected tcp/HOST:PORT, got \"udp/1.2.3.4\"",
        ),
        (
            &["--connect", "tcp/host:99999"][..],
            "--connect: expected tcp/HOST:PORT, got \"tcp/host:99999\"",
        ),
        (
            &["--attach"][..],
            "--listen: robots started by hand must know the port",
        ),
    ] {
        let out = Command::new(bin("rata"))
            .args(["run", "--transport", "zenoh"])
            .args(args)
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(want), "{args:?}: {err}");
    }
}

#[test]
fn rata_bench_measures_the_zenoh_hop_and_swarm() {
    let v = rata_json(&[
        "bench",
        "hop",
        "--transport",
        "zenoh",
        "--wait",
        "event",
        "--size",
        "64",
        "--iterations",
        "200",
        "--json",
    ]);
    let r = &v["results"][0];
    assert_eq!(
        (r["transport"].as_str(), r["size"].as_u64()),
        (Some("zenoh"), Some(64))
    );
    let p50 = r["rtt_us"]["p50"].as_f64().unwrap();
    assert!(p50 > 0.0 && p50 <= r["rtt_us"]["max"].as_f64().unwrap());
    let v = rata_json(&[
        "bench",
        "swarm",
        "--robots",
        "15",
        "--transport",
        "zenoh",
        "--wait",
        "event",
        "--hop-iterations",
        "200",
        "--json",
    ]);
    let row = &v["results"][0];
    assert_eq!(row["transport"], "zenoh");
    assert_eq!(row["rounds"], 19);
}

#[test]
fn robots_started_by_hand_join_by_the_run_id() {
    let port = std::net::TcpListener::bind(("127.0.0.1", 0))
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let run = run_id("zenoh-attach");
    let listen = format!("tcp/127.0.0.1:{port}");
    let mut cmd = Command::new(bin("rata"));
    cmd.args(["run", "--transport", "zenoh", "--attach", "--run-id", &run])
        .args(["--listen", &listen, "--json"]);
    let mut w = spawn_command(cmd);
    w.wait_for("--robot 14 ", RUN_LIMIT);
    let mut robots = Vec::new();
    let printed = w.stderr.clone();
    for line in printed
        .iter()
        .filter(|l| l.trim_start().starts_with("rata-agent "))
    {
        let args: Vec<&str> = line.split_whitespace().skip(1).collect();
        assert!(
            args.windows(2).any(|p| p == ["--connect", listen.as_str()]),
            "{line}"
        );
        robots.push(Command::new(bin("rata-agent")).args(&args).spawn().unwrap());
    }
    assert_eq!(robots.len(), 15);
    let (status, out) = w.finish(RUN_LIMIT);
    assert!(status.success(), "{status}");
    let v: Value = serde_json::from_str(&out).unwrap();
    assert_eq!(
        (v["verdict"].as_str(), v["dropped"].clone()),
        (Some("complete"), json!([]))
    );
    assert_eq!(v["robots"], iceoryx2_run()["robots"]);
    for mut r in robots {
        assert!(r.wait().unwrap().success());
    }
}
