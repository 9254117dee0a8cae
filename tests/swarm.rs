//! The swarm end to end: real robot processes over iceoryx2 (and threads over channels),
//! checked against the centralized solvers, under faults, and for what it leaves behind.

use rata_core::knowledge::Knowledge;
use rata_core::scenario;
use rata_core::solvers::{self, Method, Options};
use rata_core::swarm::{self, SwarmConfig, TransportKind};
use rata_core::transport::ipc::ReportInjector;
use rata_tests::{
    bin, files_of, kill, rata, rata_json, robots_of, run_id, scenario_path, spawn_rata,
};
use serde_json::Value;
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};

const RUN_LIMIT: Duration = Duration::from_secs(60);

fn assert_nothing_left(run: &str) {
    assert!(
        robots_of(run).is_empty(),
        "robots of run {run} still alive: {:?}",
        robots_of(run)
    );
    assert!(
        files_of(run).is_empty(),
        "files of run {run} left: {:?}",
        files_of(run)
    );
}

fn channels_config(sc: rata_core::Scenario, knowledge: Knowledge, seed: u64) -> SwarmConfig {
    SwarmConfig {
        transport: TransportKind::Channels,
        knowledge,
        seed,
        bid_timeout: Duration::from_secs(5),
        register_timeout: Duration::from_secs(10),
        ..SwarmConfig::new(sc, 1)
    }
}

#[test]
fn default_swarm_over_iceoryx2_allocates_the_papers_answer_and_cleans_up() {
    let run = run_id("default");
    let v = rata_json(&["run", "--run-id", &run, "--json"]);
    assert_eq!(v["transport"], "iceoryx2");
    assert_eq!(v["assignment"], serde_json::json!([[6, 1], [0, 8]]));
    assert_eq!(
        v["optimum"]["assignment"],
        serde_json::json!([[6, 1], [0, 8]])
    );
    assert_eq!(v["ratio_to_optimum"], 1.0);
    assert_eq!(v["greedy_agrees"], true);
    assert_eq!(v["robots"].as_array().unwrap().len(), 15);
    assert!(
        v["dropped"].as_array().unwrap().is_empty(),
        "{}",
        v["dropped"]
    );
    assert_eq!(v["rejected_messages"]["undecodable"], 0);
    assert!(v["ground_truth"]["all_met"].is_boolean());
    assert!(v["latency_us"]["samples"].as_u64().unwrap() > 0);
    for k in ["startup_s", "auction_s", "total_s"] {
        assert!(v["timings"][k].as_f64().unwrap() > 0.0, "{k}");
    }
    assert_nothing_left(&run);
}

#[test]
fn auction_equals_greedy_and_nears_the_optimum_on_the_papers_instances() {
    let instances = scenario::load_suite(&scenario_path("iros2021-numerical.json")).unwrap();
    let mut near = 0;
    for inst in &instances {
        let cfg = channels_config(inst.scenario.clone(), Knowledge::Prior, 0);
        let report = swarm::run(&cfg, &AtomicBool::new(false), &mut |_| {}).expect("swarm runs");
        let greedy = solvers::solve(&inst.scenario, Method::Greedy, &Options::default()).unwrap();
        assert!(report.greedy_agrees, "{}", inst.scenario.name);
        assert_eq!(
            report.assignment, greedy.assignment,
            "{}",
            inst.scenario.name
        );
        assert!(
            report.dropped.is_empty(),
            "{}: {:?}",
            inst.scenario.name,
            report.dropped
        );
        let optimum = report
            .optimum
            .as_ref()
            .expect("exact fits the paper's instances");
        near += (report.min_success >= 0.99 * optimum.min_success) as usize;
    }
    // Measured: 98 of 100.
    assert!(
        near >= 95,
        "auction within 0.99 of exact on only {near} instances"
    );
}

#[test]
fn a_sample_of_paper_instances_over_iceoryx2_equals_greedy() {
    let suite: Value = serde_json::from_str(
        &std::fs::read_to_string(scenario_path("iros2021-numerical.json")).unwrap(),
    )
    .unwrap();
    let dir = std::env::temp_dir().join(format!("rata-swarm-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for k in [0, 17, 42, 77, 99] {
        let inst = &suite["instances"][k];
        let file = dir.join(format!("instance-{k}.json"));
        std::fs::write(&file, inst.to_string()).unwrap();
        let run = run_id(&format!("sample-{k}"));
        let v = rata_json(&[
            "run",
            "--scenario",
            file.to_str().unwrap(),
            "--run-id",
            &run,
            "--json",
        ]);
        let greedy = rata_json(&[
            "solve",
            "--scenario",
            file.to_str().unwrap(),
            "--method",
            "greedy",
            "--json",
        ]);
        assert_eq!(v["assignment"], greedy["assignment"], "instance {k}");
        assert_eq!(v["greedy_agrees"], true, "instance {k}");
        assert_nothing_left(&run);
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn same_scenario_and_seed_give_the_same_allocation_on_both_transports() {
    // Measured knowledge: every robot's belief is its own, so robot-level order matters.
    let args = |t: &str, run: &str| {
        [
            "run",
            "--knowledge",
            "measured",
            "--obs-noise",
            "0.5",
            "--seed",
            "7",
            "--transport",
            t,
            "--run-id",
            run,
            "--json",
        ]
        .map(String::from)
        .to_vec()
    };
    let mut seen = Vec::new();
    for (i, t) in ["channels", "iceoryx2", "iceoryx2"].into_iter().enumerate() {
        let run = run_id(&format!("determinism-{i}"));
        let a = args(t, &run);
        let v = rata_json(&a.iter().map(String::as_str).collect::<Vec<_>>());
        assert_eq!(v["knowledge"], "measured");
        assert_eq!(v["greedy_agrees"], true, "{t}");
        seen.push((v["robots"].clone(), v["task_success"].clone()));
    }
    assert_eq!(seen[0], seen[1], "channels and iceoryx2 differ");
    assert_eq!(seen[1], seen[2], "two iceoryx2 runs differ");
    // Another seed gives other beliefs, hence (here) other success values.
    let run = run_id("determinism-other");
    let mut a = args("channels", &run);
    a[6] = "8".into();
    let v = rata_json(&a.iter().map(String::as_str).collect::<Vec<_>>());
    assert_ne!(v["task_success"], seen[0].1);
}

#[test]
fn measured_knowledge_refuses_the_correlated_model() {
    let out = rata(&[
        "run",
        "--scenario",
        scenario_path("iros2021-numerical.json").to_str().unwrap(),
        "--knowledge",
        "measured",
    ]);
    // A suite file is not one scenario: the error names it; a correlated scenario file:
    assert_eq!(out.status.code(), Some(2));
    let dir = std::env::temp_dir().join(format!("rata-corr-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let f = dir.join("corr.toml");
    let text = std::fs::read_to_string(scenario_path("emergency-response.toml"))
        .unwrap()
        .replace("\"independent\"", "\"correlated\"");
    std::fs::write(&f, text).unwrap();
    let out = rata(&[
        "run",
        "--scenario",
        f.to_str().unwrap(),
        "--knowledge",
        "measured",
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&out.stderr)
            .contains("--knowledge measured: needs variance_model = \"independent\"")
    );
    assert!(out.stdout.is_empty());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_robot_killed_mid_auction_is_dropped_and_the_run_completes() {
    let run = run_id("kill-robot");
    let mut w = spawn_rata(&["run", "--run-id", &run, "--bid-delay-ms", "40", "--json"]);
    w.wait_for("auction started", RUN_LIMIT);
    std::thread::sleep(Duration::from_millis(100));
    let victims = rata_tests::processes_with(&["--run", &run, "--robot", "3"]);
    assert_eq!(victims.len(), 1, "robot 3 of {run}");
    kill(victims[0], "-KILL");
    let (status, out) = w.finish(RUN_LIMIT);
    assert!(status.success(), "{status}");
    let v: Value = serde_json::from_str(&out).unwrap();
    let dropped = v["dropped"].as_array().unwrap();
    assert!(dropped.iter().any(|d| d["robot"] == 3), "{dropped:?}");
    assert!(
        v["robots"][3]["task"].is_null(),
        "a dropped robot holds no task"
    );
    let used: u64 = v["assignment"]
        .as_array()
        .unwrap()
        .iter()
        .flat_map(|r| r.as_array().unwrap())
        .map(|x| x.as_u64().unwrap())
        .sum();
    assert!(used <= 14);
    assert_nothing_left(&run);
}

#[test]
fn killing_the_auctioneer_ends_every_robot_and_the_next_run_cleans_up() {
    let run = run_id("kill-auctioneer");
    let mut w = spawn_rata(&["run", "--run-id", &run, "--bid-delay-ms", "40", "--json"]);
    w.wait_for("auction started", RUN_LIMIT);
    let robots = robots_of(&run);
    assert_eq!(robots.len(), 15, "{robots:?}");
    kill(w.child.id(), "-KILL");
    let killed_at = Instant::now();
    let _ = w.child.wait();
    while !robots_of(&run).is_empty() {
        assert!(
            killed_at.elapsed() < Duration::from_secs(2),
            "robots alive 2 s after the auctioneer died: {:?}",
            robots_of(&run)
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    // The killed auctioneer's files stay until someone cleans up: the next run does.
    assert!(!files_of(&run).is_empty());
    let next = run_id("after-kill");
    let v = rata_json(&["run", "--run-id", &next, "--json"]);
    assert_eq!(v["assignment"], serde_json::json!([[6, 1], [0, 8]]));
    assert_nothing_left(&run);
    assert_nothing_left(&next);
}

#[test]
fn sigterm_and_sigint_stop_the_whole_swarm_cleanly() {
    for (i, signal) in ["-TERM", "-INT"].into_iter().enumerate() {
        let run = run_id(&format!("signal-{i}"));
        let mut w = spawn_rata(&["run", "--run-id", &run, "--bid-delay-ms", "50", "--json"]);
        w.wait_for("auction started", RUN_LIMIT);
        kill(w.child.id(), signal);
        let (status, _) = w.finish(Duration::from_secs(10));
        assert_eq!(
            status.code(),
            Some(1),
            "{signal}: a stopped run is a failed run"
        );
        assert_nothing_left(&run);
    }
}

#[test]
fn two_swarms_run_at_once_without_interference() {
    let (a, b) = (run_id("twin-a"), run_id("twin-b"));
    let unit = scenario_path("emergency-response-unit-variance.toml");
    let wa = spawn_rata(&["run", "--run-id", &a, "--json"]);
    let wb = spawn_rata(&[
        "run",
        "--run-id",
        &b,
        "--scenario",
        unit.to_str().unwrap(),
        "--knowledge",
        "measured",
        "--json",
    ]);
    let (sa, oa) = wa.finish(RUN_LIMIT);
    let (sb, ob) = wb.finish(RUN_LIMIT);
    assert!(sa.success() && sb.success());
    let (va, vb): (Value, Value) = (
        serde_json::from_str(&oa).unwrap(),
        serde_json::from_str(&ob).unwrap(),
    );
    assert_eq!(va["assignment"], serde_json::json!([[6, 1], [0, 8]]));
    assert_eq!(va["scenario"], "emergency-response");
    assert_eq!(vb["scenario"], "emergency-response-unit-variance");
    for v in [&va, &vb] {
        assert_eq!(v["greedy_agrees"], true);
        assert_eq!(v["rejected_messages"]["foreign_run"], 0);
        assert!(v["dropped"].as_array().unwrap().is_empty());
    }
    assert_nothing_left(&a);
    assert_nothing_left(&b);
}

#[test]
fn malformed_and_foreign_messages_are_dropped_and_counted() {
    use rata_core::coalition::Belief;
    use rata_core::protocol::codec;
    use rata_core::protocol::messages::{Envelope, PROTOCOL_VERSION, Report};
    let run = run_id("inject");
    let run_number = u64::from_str_radix(&run, 16).unwrap();
    let mut w = spawn_rata(&["run", "--attach", "--run-id", &run, "--json"]);
    w.wait_for("is listening", RUN_LIMIT);
    let mut inj = ReportInjector::open(run_number).expect("open the run's reports");
    let belief = Belief {
        species: 0,
        mean: vec![2.0, 1.0],
        variance: vec![0.5, 1.0],
    };
    let envelope = |version, run, body| codec::encode(&Envelope { version, run, body });
    let register = |robot, belief: Belief| Report::Register { robot, belief };
    let garbage: [Vec<u8>; 7] = [
        vec![0xff; 7],
        Vec::new(),
        envelope(
            PROTOCOL_VERSION,
            run_number ^ 1,
            register(0, belief.clone()),
        ),
        envelope(
            PROTOCOL_VERSION + 1,
            run_number,
            register(0, belief.clone()),
        ),
        envelope(PROTOCOL_VERSION, run_number, register(999, belief.clone())),
        envelope(
            PROTOCOL_VERSION,
            run_number,
            register(
                1,
                Belief {
                    mean: vec![f64::NAN, 1.0],
                    ..belief.clone()
                },
            ),
        ),
        envelope(
            PROTOCOL_VERSION,
            run_number,
            Report::Bid {
                robot: 2,
                round: 5,
                bid: None,
                compute_us: 0,
            },
        ),
    ];
    // The first message may go nowhere while the connection comes up: resend it until it lands.
    let deadline = Instant::now() + Duration::from_secs(5);
    while inj.send(&garbage[0]).unwrap() == 0 {
        assert!(
            Instant::now() < deadline,
            "the injector never reached the auctioneer"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    for g in &garbage[1..] {
        assert_eq!(inj.send(g).unwrap(), 1);
    }
    // Now the real robots, started by hand as `--attach` asks.
    let sc = scenario::emergency_response();
    let cfg = SwarmConfig {
        attach: true,
        with_optimum: false,
        ..SwarmConfig::new(sc.clone(), run_number)
    };
    let mut robots: Vec<std::process::Child> = swarm::species_of(&sc)
        .iter()
        .enumerate()
        .map(|(id, &s)| {
            std::process::Command::new(bin("rata-agent"))
                .args(swarm::agent_args(&cfg, id as u32, s, false))
                .spawn()
                .unwrap()
        })
        .collect();
    let (status, out) = w.finish(RUN_LIMIT);
    drop(inj);
    // The injector outlived the auctioneer's tidying up: tidy after it.
    rata_core::transport::ipc::remove_run_files_when_alone(run_number, Duration::from_secs(2));
    for r in &mut robots {
        assert!(r.wait().unwrap().success());
    }
    assert!(status.success(), "{status}");
    let v: Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["assignment"], serde_json::json!([[6, 1], [0, 8]]));
    let r = &v["rejected_messages"];
    // The first garbage message may have landed more than once.
    assert!(r["undecodable"].as_u64().unwrap() >= 2, "{r}");
    assert_eq!(r["foreign_run"], 1, "{r}");
    assert_eq!(r["version"], 1, "{r}");
    assert_eq!(r["unregistered"], 1, "{r}");
    assert_eq!(r["non_finite"], 1, "{r}");
    assert_eq!(r["unexpected"], 1, "{r}");
    assert_nothing_left(&run);
}
