//! A swarm spread over emulated hosts (feature `zenoh`): `scripts/hosts.sh` makes each host
//! a network and a mount namespace with its own /dev/shm, the auctioneer on one, a gateway
//! (`rata host`) and its robots on each of the others. Those tests need root and are ignored
//! unless asked for (`-- --ignored`; `.ci/run` does); the flag checks run everywhere.

use rata_tests::{bin, rata, require_root, scenario_path, success_json, temp_dir};
use serde_json::{Value, json};
use std::process::{Command, Output};

/// One emulated swarm at a time, so that each can check that nothing of it is left.
static HOSTS: std::sync::Mutex<()> = std::sync::Mutex::new(());

const SWARM: &str = "swarm-50x5x3.toml";

/// `scripts/hosts.sh` over `hosts` hosts with `faults`, the 48-robot swarm, and `flags` for
/// `rata run`.
fn over_hosts(hosts: u32, faults: &[&str], flags: &[&str]) -> Output {
    require_root("network and mount namespaces");
    let script = rata_tests::repo().join("scripts/hosts.sh");
    let scenario = scenario_path(SWARM);
    let out = Command::new(script)
        .args(["--hosts", &hosts.to_string()])
        .args(faults)
        .args([
            "--",
            "--scenario",
            scenario.to_str().unwrap(),
            "--no-optimum",
        ])
        .args(flags)
        .env("RATA", bin("rata"))
        .output()
        .unwrap();
    assert_ne!(
        out.status.code(),
        Some(77),
        "hosts.sh cannot run here: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// Nothing of an emulated swarm is left: namespaces, robot processes, gateways.
fn assert_nothing_left() {
    let out = Command::new("ip").args(["netns", "list"]).output().unwrap();
    let left: Vec<String> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .filter(|l| l.starts_with("rh"))
        .map(str::to_string)
        .collect();
    assert!(left.is_empty(), "namespaces left: {left:?}");
    let gateways = rata_tests::processes_with(&["host", "--plan"]);
    assert!(gateways.is_empty(), "gateways left: {gateways:?}");
}

/// Robot ids by the host that served them (blocks of 16 of the 48).
fn hosts_robots(v: &Value, host: u64) -> Vec<u64> {
    let dropped = v["dropped"].as_array().unwrap();
    let mut ids: Vec<u64> = dropped
        .iter()
        .map(|d| d["robot"].as_u64().unwrap())
        .collect();
    ids.sort_unstable();
    assert_eq!(
        ids,
        (16 * host..16 * host + 16).collect::<Vec<_>>(),
        "{dropped:?}"
    );
    ids
}

#[test]
#[ignore = "needs root: network and mount namespaces"]
fn over_three_hosts_the_allocation_equals_one_hosts_robot_by_robot() {
    let _one = HOSTS.lock().unwrap_or_else(|e| e.into_inner());
    let out = over_hosts(3, &[], &[]);
    let v = success_json(&out, "hosts.sh --hosts 3");
    let scenario = scenario_path(SWARM);
    let one = rata(&[
        "run",
        "--scenario",
        scenario.to_str().unwrap(),
        "--no-optimum",
        "--json",
    ]);
    let one = success_json(&one, "rata run (one host)");
    assert_eq!(v["verdict"], "complete");
    assert_eq!(v["robots"], one["robots"]);
    assert_eq!(v["rounds"], one["rounds"]);
    let h = &v["hosts"];
    assert_eq!(h["hosts"], 3);
    assert_eq!(h["forged_frames"], 0);
    assert_eq!(h["lost"], json!([]));
    for host in h["usage"].as_array().unwrap() {
        assert_eq!(host["robots"], 16, "{host}");
        assert_eq!(host["sampled"], 16, "{host}");
        assert!(host["robots_pss_kb"].as_u64().unwrap() > 0, "{host}");
    }
    // Its fields are docs/json.md's, and docs/json.md's are in it (a lost host's in the
    // fault tests below).
    let documented = rata_tests::documented_paths("`rata run --json`");
    let mut seen = std::collections::BTreeSet::new();
    rata_tests::json_paths(h, "hosts", &mut seen);
    for p in &seen {
        let empty_list = p.ends_with("[]") && documented.iter().any(|d| d.starts_with(p));
        assert!(
            documented.contains(p) || empty_list,
            "{p} is not in docs/json.md"
        );
    }
    for d in documented
        .iter()
        .filter(|d| d.starts_with("hosts.") && !d.starts_with("hosts.lost"))
    {
        let parent = seen.iter().any(|p| p.starts_with(&format!("{d}.")));
        assert!(
            seen.contains(d) || parent,
            "{d} is in docs/json.md but not in the output"
        );
    }
    // A round goes once to each host with a bidder, not once per robot.
    let rounds = v["rounds"].as_u64().unwrap();
    assert!(
        h["messages_out"].as_u64().unwrap() <= 3 * (rounds + 20),
        "{h}"
    );
    assert_nothing_left();
}

#[test]
#[ignore = "needs root: network and mount namespaces"]
fn a_killed_gateway_drops_its_hosts_robots_and_the_run_names_the_host() {
    let _one = HOSTS.lock().unwrap_or_else(|e| e.into_inner());
    // Bids held 50 ms: the auction is still going 1.2 s after the gateways start.
    let out = over_hosts(3, &["--kill-gateway", "1@1200"], &["--bid-delay-ms", "50"]);
    let v = success_json(&out, "hosts.sh --kill-gateway 1@1200");
    assert_eq!(v["verdict"], "complete");
    let lost = &v["hosts"]["lost"];
    assert_eq!(
        lost,
        &json!([{"host": 1, "reason": "its gateway's session ended"}])
    );
    for id in hosts_robots(&v, 1) {
        let d = v["dropped"]
            .as_array()
            .unwrap()
            .iter()
            .find(|d| d["robot"] == id);
        let reason = d.unwrap()["reason"].as_str().unwrap();
        assert_eq!(reason, "host 1 lost (its gateway's session ended)");
        assert!(v["robots"][id as usize]["task"].is_null());
    }
    assert!(v["min_success"].as_f64().unwrap() > 0.0);
    assert_nothing_left();
}

#[test]
#[ignore = "needs root: network and mount namespaces"]
fn a_cut_link_drops_its_hosts_robots_and_the_run_names_the_host() {
    let _one = HOSTS.lock().unwrap_or_else(|e| e.into_inner());
    let out = over_hosts(3, &["--cut-host", "1@1200"], &["--bid-delay-ms", "50"]);
    let v = success_json(&out, "hosts.sh --cut-host 1@1200");
    assert_eq!(v["verdict"], "complete");
    // Robots asked in a round are dropped by the bid timeout; the rest with the host, once
    // zenoh's lease on its link runs out.
    assert_eq!(v["hosts"]["lost"][0]["host"], 1);
    hosts_robots(&v, 1);
    assert_nothing_left();
}

#[test]
#[ignore = "needs root: network and mount namespaces"]
fn a_gateway_frozen_past_its_lease_is_lost_and_one_thawed_in_time_is_not() {
    let _one = HOSTS.lock().unwrap_or_else(|e| e.into_inner());
    // Frozen (SIGSTOP) for longer than zenoh's 4 s lease: the host is lost, its robots
    // dropped; thawed after the run, its gateway finds the auctioneer gone and leaves.
    let flags = ["--stages", "all", "--bid-delay-ms", "30"];
    let out = over_hosts(3, &["--stop-gateway", "1@1200+8000"], &flags);
    let v = success_json(&out, "hosts.sh --stop-gateway 1@1200+8000");
    assert_eq!(v["verdict"], "complete");
    assert_eq!(v["hosts"]["lost"][0]["host"], 1);
    hosts_robots(&v, 1);
    assert_nothing_left();
    // Frozen for 2 s: the robots asked meanwhile miss their bids, and the rest of the host
    // confirms; its gateway leaves when dismissed, which is no loss.
    let out = over_hosts(3, &["--stop-gateway", "1@1200+2000"], &flags);
    let v = success_json(&out, "hosts.sh --stop-gateway 1@1200+2000");
    assert_eq!(v["verdict"], "complete");
    assert_eq!(v["hosts"]["lost"], json!([]));
    let dropped = v["dropped"].as_array().unwrap();
    assert!(!dropped.is_empty(), "nobody was asked while frozen");
    for d in dropped {
        let (id, why) = (d["robot"].as_u64().unwrap(), d["reason"].as_str().unwrap());
        assert!(
            (16..32).contains(&id) && why.starts_with("no bid within"),
            "{d}"
        );
    }
    assert_nothing_left();
}

#[test]
#[ignore = "needs root: network and mount namespaces"]
fn two_swarms_over_hosts_at_once_each_end_in_their_own_truth() {
    let _one = HOSTS.lock().unwrap_or_else(|e| e.into_inner());
    // Each its own namespaces, bridge and run: one loses a gateway, the other nothing.
    let (plain, faulted) = std::thread::scope(|s| {
        let plain = s.spawn(|| over_hosts(3, &[], &[]));
        let faulted =
            s.spawn(|| over_hosts(3, &["--kill-gateway", "1@1200"], &["--bid-delay-ms", "50"]));
        (plain.join().unwrap(), faulted.join().unwrap())
    });
    let plain = success_json(&plain, "hosts.sh --hosts 3");
    let faulted = success_json(&faulted, "hosts.sh --kill-gateway 1@1200");
    assert_eq!(plain["verdict"], "complete");
    assert_eq!(plain["hosts"]["lost"], json!([]));
    assert_eq!(plain["dropped"], json!([]));
    assert_eq!(faulted["hosts"]["lost"][0]["host"], 1);
    hosts_robots(&faulted, 1);
    assert_nothing_left();
}

#[test]
#[ignore = "needs root: network and mount namespaces"]
fn a_host_short_of_shared_memory_is_refused_with_its_numbers() {
    let _one = HOSTS.lock().unwrap_or_else(|e| e.into_inner());
    let out = over_hosts(3, &["--small-shm", "2"], &[]);
    assert_eq!(out.status.code(), Some(1), "not the swarm asked for");
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["verdict"], json!({"degraded": {"joined": 32, "of": 48}}));
    let why = v["hosts"]["lost"][0]["reason"].as_str().unwrap();
    assert!(
        why.starts_with(
            "refused: 16 robots over iceoryx2: needs about 1 MB of /dev/shm, 0 MB free"
        ),
        "{why}"
    );
    hosts_robots(&v, 2);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("16 host 2 refused: 16 robots over iceoryx2"),
        "{stderr}"
    );
    assert_nothing_left();
}

#[test]
#[ignore = "needs root: network and mount namespaces"]
fn a_gateway_with_a_wrong_key_is_rejected_and_counted() {
    let _one = HOSTS.lock().unwrap_or_else(|e| e.into_inner());
    let out = over_hosts(3, &["--forge-host", "1"], &[]);
    let v = success_json(&out, "hosts.sh --forge-host 1");
    // Its robots sign their own frames and still take part; what the gateway says in its
    // own name (its usage) fails the host's key, is dropped, and counted.
    assert_eq!(v["verdict"], "complete");
    assert_eq!(v["dropped"], json!([]));
    assert_eq!(v["hosts"]["forged_frames"], 1);
    assert!(v["hosts"]["usage"][1].is_null());
    assert!(v["hosts"]["usage"][0].is_object());
    assert_nothing_left();
}

#[test]
fn hosts_that_cannot_be_are_refused_with_the_flag_named() {
    let dir = temp_dir("hosts-flags");
    // Two species of half the robots each (a species has at most 10000).
    let scenario = |robots: u32, path: &str| {
        let species = |k: u32, n: u32| {
            format!("[[species]]\nname = \"s{k}\"\ncount = {n}\nmean = [1.0]\nvariance = [0.1]\n")
        };
        let toml = format!(
            "name = \"big\"\ntraits = [\"a\"]\n{}{}[[tasks]]\nname = \"t\"\nrequirement = [1.0]\n",
            species(0, robots / 2),
            species(1, robots - robots / 2)
        );
        let p = dir.join(path);
        std::fs::write(&p, toml).unwrap();
        p.display().to_string()
    };
    let big = scenario(10_001, "big.toml");
    let dense = scenario(4001, "dense.toml");
    for (args, want) in [
        (
            vec!["--hosts", "2"],
            "--hosts: hosts speak zenoh to the auctioneer: needs --transport zenoh, got iceoryx2",
        ),
        (
            vec!["--transport", "zenoh", "--hosts", "0"],
            "--hosts: expected 1 to 64, got 0",
        ),
        (
            vec!["--transport", "zenoh", "--hosts", "5", "--scenario", &big],
            "at most 10000 robots over hosts and 2000 on each, got 10001 on 5 (2001 on the fullest)",
        ),
        (
            vec!["--transport", "zenoh", "--hosts", "2", "--scenario", &dense],
            "got 4001 on 2 (2001 on the fullest)",
        ),
        (
            vec!["--transport", "zenoh", "--scenario", &dense],
            "at most 2000 robots in a swarm on one host, got 4001",
        ),
    ] {
        let out = Command::new(bin("rata"))
            .arg("run")
            .args(&args)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(want), "{args:?}: {err}");
    }
    let plan = dir.join("plan.json");
    std::fs::write(&plan, r#"{"run": "zz"}"#).unwrap();
    let out = Command::new(bin("rata"))
        .args(["host", "--plan"])
        .arg(&plan)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("plan.json: (file): missing field"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}
