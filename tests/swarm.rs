//! The swarm end to end: real robot processes over iceoryx2 (and threads over channels),
//! checked against the centralized solvers, under faults, at scale, and for what it leaves
//! behind.

use rata_core::swarm::{self, SwarmConfig, TransportKind, Verdict};
use rata_core::transport::ipc::ReportInjector;
use rata_proto::bidding::Stages;
use rata_proto::coalition::{Roster, Slot};
use rata_proto::knowledge::Knowledge;
use rata_proto::protocol::messages::Report;
use rata_proto::protocol::wire::{self, Header, PROTOCOL_VERSION, RunSecret};
use rata_solvers::generate::Family;
use rata_solvers::scenario;
use rata_solvers::{self as solvers, Cancel, Method, Options, greedy};
use rata_tests::{
    agent_wrapper, assert_nothing_left, bin, files_of, kill, loose_files, rata, rata_json,
    robots_of, run_id, scenario_path, spawn_rata, temp_dir,
};
use serde_json::{Value, json};
use std::os::unix::process::CommandExt;
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};

const RUN_LIMIT: Duration = Duration::from_secs(60);

fn channels_config(
    sc: rata_proto::model::Scenario,
    knowledge: Knowledge,
    seed: u64,
) -> SwarmConfig {
    SwarmConfig {
        transport: TransportKind::Channels,
        knowledge,
        seed,
        bid_timeout: Duration::from_secs(5),
        register_timeout: Duration::from_secs(10),
        ..SwarmConfig::new(sc, 1)
    }
}

/// `rata` with arguments and environment variables; its output.
fn rata_env(args: &[&str], env: &[(&str, &std::ffi::OsStr)]) -> std::process::Output {
    let mut cmd = std::process::Command::new(bin("rata"));
    cmd.args(args);
    for (k, v) in env {
        cmd.env(k, v);
    }
    cmd.output().expect("run rata")
}

fn assignment_total(v: &Value) -> u64 {
    v["assignment"]
        .as_array()
        .unwrap()
        .iter()
        .flat_map(|r| r.as_array().unwrap())
        .map(|x| x.as_u64().unwrap())
        .sum()
}

#[test]
fn default_swarm_over_iceoryx2_allocates_the_papers_answer_and_cleans_up() {
    let run = run_id("default");
    let v = rata_json(&["run", "--run-id", &run, "--json"]);
    assert_eq!(v["transport"], "iceoryx2");
    assert_eq!(v["verdict"], "complete");
    assert_eq!(v["assignment"], json!([[6, 1], [0, 8]]));
    assert_eq!(v["optimum"]["assignment"], json!([[6, 1], [0, 8]]));
    assert_eq!(v["ratio_to_optimum"], 1.0);
    assert_eq!(v["greedy_agrees"], true);
    assert_eq!(v["robots"].as_array().unwrap().len(), 15);
    assert_eq!(v["dropped"], json!([]));
    assert_eq!(total_rejected(&v), 0, "{}", v["rejected_messages"]);
    assert!(v["ground_truth"]["all_met"].is_boolean());
    assert!(v["latency_us"]["samples"].as_u64().unwrap() > 0);
    for k in ["startup_s", "auction_s", "total_s"] {
        assert!(v["timings"][k].as_f64().unwrap() > 0.0, "{k}");
    }
    assert_nothing_left(&run);
    assert_eq!(
        loose_files(),
        Vec::<String>::new(),
        "readable or writable by others"
    );
}

#[test]
fn auction_equals_greedy_and_nears_the_optimum_on_the_papers_instances() {
    let instances = scenario::load_suite(&scenario_path("iros2021-numerical.json")).unwrap();
    // One local search (`--stages all`) and the default, local searches from restarts:
    // each equals its centralized twin robot by robot.
    for (stages, method, counts) in [
        (Stages::ALL, Method::Greedy, (95, 98)),
        (Stages::RESTARTS, Method::GreedyRestarts, (100, 100)),
    ] {
        let (mut near, mut optimal) = (0, 0);
        for inst in &instances {
            let mut cfg = channels_config(inst.scenario.clone(), Knowledge::Prior, 0);
            cfg.stages = stages;
            let report =
                swarm::run(&cfg, &AtomicBool::new(false), &mut |_| {}).expect("swarm runs");
            let greedy = solvers::solve(&inst.scenario, method, &Options::default()).unwrap();
            let name = &inst.scenario.name;
            assert_eq!(report.greedy_agrees, Some(true), "{name} {stages}");
            assert_eq!(report.assignment, greedy.assignment, "{name} {stages}");
            assert!(report.dropped.is_empty(), "{name}: {:?}", report.dropped);
            let optimum = report
                .optimum
                .as_ref()
                .expect("exact fits the paper's instances");
            near += usize::from(report.min_success >= 0.99 * optimum.min_success);
            optimal += usize::from(report.min_log_success == optimum.min_log_success);
        }
        // A deterministic computation: the counts docs/design/restarts.md states.
        assert_eq!((optimal, near), counts, "{stages}");
    }
}

/// Restarts in one lane run one search at a time; in the default eight they take a fraction
/// of its rounds (and at both, a restart that reaches a board another search passed ends:
/// 182 and 27 rounds on the default swarm before). At every width the auction equals greedy
/// run in as many lanes robot by robot, and a round wakes one robot per class asked
/// (`lanes::delegates`).
#[test]
fn restarts_equal_their_twin_in_one_lane_and_in_eight() {
    let swarm200 = scenario::load(&scenario_path("swarm-200x5x3.toml")).unwrap();
    let cases = [
        (scenario::emergency_response(), [(141, 24), (21, 23)]),
        (swarm200.scenario, [(1059, 82), (497, 441)]),
    ];
    for (sc, counts) in cases {
        let species = sc.num_species() as f64;
        let mut reached = Vec::new();
        for (lanes, (rounds, restarts)) in [1, 8].into_iter().zip(counts) {
            let mut cfg = channels_config(sc.clone(), Knowledge::Prior, 0);
            cfg.lanes = lanes;
            // The restarts to their budget (`restarts_steered_by_the_certificate_...` below).
            cfg.steered = false;
            let report = swarm::run(&cfg, &AtomicBool::new(false), &mut |_| {}).expect("runs");
            let name = format!("{} in {lanes} lanes", sc.name);
            assert_eq!(report.greedy_agrees, Some(true), "{name}");
            assert_eq!(
                (report.rounds, report.restarts),
                (rounds, restarts),
                "{name}"
            );
            assert!(report.round_cost.mean_bidders <= species, "{name}");
            reached.push(report.min_log_success);
        }
        // Eight lanes search further in fewer rounds: never a worse allocation here.
        assert!(reached[1] >= reached[0], "{}: {reached:?}", sc.name);
    }
}

/// The certificate steers the restarts: where the first search is certified the auction is
/// that search alone (the default swarm: 19 rounds, as `--stages all`), elsewhere restarts
/// stop once the best allocation is within 1e-4 of the bound (a 102-robot contested swarm),
/// or start from the bound's own allocation and stop once within 1e-4 of it (the 200-robot
/// swarm); the twin is steered alike, and none ends more than 1e-4 below the restarts run
/// to their budget.
#[test]
fn restarts_steered_by_the_certificate_stop_where_nothing_is_left_to_gain() {
    let swarm200 = scenario::load(&scenario_path("swarm-200x5x3.toml")).unwrap();
    let contested = rata_solvers::generate::instance(Family::Contested, 7, 0, 102);
    let cases = [
        (scenario::emergency_response(), (19, 0), true),
        (contested, (107, 7), false),
        (swarm200.scenario, (178, 66), false),
    ];
    for (sc, counts, one_search) in cases {
        let run = |steered| {
            let mut cfg = channels_config(sc.clone(), Knowledge::Prior, 0);
            cfg.steered = steered;
            swarm::run(&cfg, &AtomicBool::new(false), &mut |_| {}).expect("runs")
        };
        let (steered, free) = (run(true), run(false));
        let name = &sc.name;
        assert_eq!(steered.greedy_agrees, Some(true), "{name}");
        assert_eq!((steered.rounds, steered.restarts), counts, "{name}");
        let c = steered.certificate.as_ref().expect("steered");
        assert_eq!(c.one_search, one_search, "{name}");
        assert!(free.certificate.is_none(), "{name}");
        // Never more than the certified gap below the restarts run to their budget.
        let gap = rata_proto::restarts::CERTIFIED_GAP;
        let (got, unsteered) = (steered.min_log_success, free.min_log_success);
        assert!(got >= unsteered - gap, "{name}: {got} against {unsteered}");
        assert!(steered.rounds <= free.rounds, "{name}");
    }
}

#[test]
fn a_sample_of_paper_instances_over_iceoryx2_equals_greedy() {
    let suite: Value = serde_json::from_str(
        &std::fs::read_to_string(scenario_path("iros2021-numerical.json")).unwrap(),
    )
    .unwrap();
    let dir = temp_dir("sample");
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
            "greedy-restarts",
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
    let args = |t: &str, run: &str, seed: &str| {
        [
            "run",
            "--knowledge",
            "measured",
            "--obs-noise",
            "0.5",
            "--seed",
            seed,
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
        let a = args(t, &run, "7");
        let v = rata_json(&a.iter().map(String::as_str).collect::<Vec<_>>());
        assert_eq!(v["knowledge"], "measured");
        assert_eq!(v["greedy_agrees"], true, "{t}");
        seen.push((v["robots"].clone(), v["task_success"].clone()));
    }
    assert_eq!(seen[0], seen[1], "channels and iceoryx2 differ");
    assert_eq!(seen[1], seen[2], "two iceoryx2 runs differ");
    // Another seed gives other beliefs, hence (here) other success values.
    let run = run_id("determinism-other");
    let a = args("channels", &run, "8");
    let v = rata_json(&a.iter().map(String::as_str).collect::<Vec<_>>());
    assert_ne!(v["task_success"], seen[0].1);
}

/// Five hundred robots of their own beliefs: their exchange focuses (most rounds ask a
/// fraction of them, `Focus::AUCTION`), each robot working out its swap partners from
/// its own board; the auction still equals its twin, robot by robot, over iceoryx2 and as
/// threads.
#[test]
fn robots_of_their_own_beliefs_focus_their_exchange_and_equal_their_twin() {
    let sc = scenario_path("swarm-500x5x3.toml");
    let mut seen = Vec::new();
    for t in ["channels", "iceoryx2"] {
        let run = run_id(&format!("focus-{t}"));
        let v = rata_json(&[
            "run",
            "--scenario",
            sc.to_str().unwrap(),
            "--knowledge",
            "measured",
            "--transport",
            t,
            "--run-id",
            &run,
            "--json",
        ]);
        assert_eq!(v["greedy_agrees"], true, "{t}");
        assert_eq!(
            (&v["rounds"], &v["restarts"]),
            (&json!(534), &json!(3)),
            "{t}"
        );
        let exchange = &v["round_cost"]["exchange"];
        assert_eq!(exchange["rounds"], 34, "{t}");
        // 4336 robots asked over the 34 exchange rounds, against 500 a round unfocused.
        let asked = exchange["mean_bidders"].as_f64().unwrap() * 34.0;
        assert_eq!(asked.round(), 4336.0, "{t}");
        seen.push(v["robots"].clone());
        assert_nothing_left(&run);
    }
    assert_eq!(seen[0], seen[1], "channels and iceoryx2 differ");
}

#[test]
fn measured_knowledge_refuses_the_correlated_model() {
    let dir = temp_dir("corr");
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

/// The allocation greedy makes of the default scenario without robot `gone`.
fn greedy_without(gone: usize) -> Vec<Vec<u32>> {
    let sc = scenario::emergency_response();
    let roster = Roster::prior(&sc);
    let mut slots = vec![Slot::Out; roster.num_robots()];
    slots[gone] = Slot::Gone;
    let a = greedy::run_rounds(&roster, slots, greedy::Stages::ALL, &Cancel::never()).unwrap();
    greedy::to_assignment(&roster, &a.slots).rows()
}

#[test]
fn a_robot_killed_mid_auction_is_dropped_at_once_and_the_run_completes() {
    // Robot 0 bids in the first round, but takes a minute to: the auction cannot get past
    // that round until it is killed, and it cannot bid before it is.
    let dir = temp_dir("kill-robot");
    let slow = agent_wrapper(
        &dir,
        "slow-robot-0",
        r#"case " $* " in *" --robot 0 "*) set -- "$@" --bid-delay-ms 60000;; esac"#,
    );
    let run = run_id("kill-robot");
    let mut cmd = std::process::Command::new(bin("rata"));
    cmd.args(["run", "--run-id", &run, "--bid-timeout", "120000", "--json"])
        .env("RATA_AGENT", &slow);
    let mut w = rata_tests::spawn_command(cmd);
    w.wait_for("auction started", RUN_LIMIT);
    let victim = rata_tests::robot_process(&run, 0).expect("robot 0 runs");
    let killed_at = Instant::now();
    kill(victim, "-KILL");
    let (status, out) = w.finish(RUN_LIMIT);
    assert!(
        killed_at.elapsed() < Duration::from_secs(10),
        "dropped at once, not at the bid timeout"
    );
    assert!(status.success(), "{status}");
    let v: Value = serde_json::from_str(&out).unwrap();
    assert_eq!(
        v["dropped"],
        json!([{"robot": 0, "reason": "robot process exited (signal: 9 (SIGKILL))"}])
    );
    assert!(
        v["robots"][0]["task"].is_null(),
        "a dropped robot holds no task"
    );
    assert_eq!(v["assignment"], json!(greedy_without(0)));
    assert_eq!(v["greedy_agrees"], true);
    assert_nothing_left(&run);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_robot_dying_during_registration_is_dropped_at_once_and_the_run_says_it_is_degraded() {
    let dir = temp_dir("die-registering");
    let dying = agent_wrapper(
        &dir,
        "robot-5-dies",
        r#"case " $* " in *" --robot 5 "*) exit 3;; esac"#,
    );
    let run = run_id("die-registering");
    let started = Instant::now();
    let out = rata_env(
        &["run", "--run-id", &run, "--json"],
        &[("RATA_AGENT", dying.as_os_str())],
    );
    // Far from the 30 s registration timeout.
    assert!(
        started.elapsed() < Duration::from_secs(10),
        "{:?}",
        started.elapsed()
    );
    // Not the swarm asked for: it says so, and still reports the auction that ran.
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains(
            "error: 1 of the 15 robots never took part: 1 robot process exited (exit status: 3)"
        ),
        "{err}"
    );
    let v: Value = serde_json::from_slice(&out.stdout).expect("the JSON is still printed");
    assert_eq!(v["verdict"], json!({"degraded": {"joined": 14, "of": 15}}));
    assert_eq!(
        v["dropped"],
        json!([{"robot": 5, "reason": "robot process exited (exit status: 3)"}])
    );
    assert_eq!(v["assignment"], json!(greedy_without(5)));
    assert_eq!(assignment_total(&v), 14);
    assert_nothing_left(&run);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_run_in_which_no_robot_takes_part_exits_non_zero_and_still_reports() {
    let dir = temp_dir("all-die");
    let dying = agent_wrapper(&dir, "all-die", "exit 4");
    let run = run_id("all-die");
    let out = rata_env(
        &["run", "--run-id", &run, "--json"],
        &[("RATA_AGENT", dying.as_os_str())],
    );
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("error: no robot took part (none registered)"),
        "{err}"
    );
    let v: Value = serde_json::from_slice(&out.stdout).expect("the JSON is still printed");
    assert_eq!(v["verdict"], "no_robots");
    assert_eq!(v["dropped"].as_array().unwrap().len(), 15);
    assert!(
        v["optimum"].is_null() && v["greedy"].is_null(),
        "nothing to compare"
    );
    assert_nothing_left(&run);
    std::fs::remove_dir_all(&dir).unwrap();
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
    assert_eq!(v["assignment"], json!([[6, 1], [0, 8]]));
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
        let (status, out) = w.finish(Duration::from_secs(10));
        assert_eq!(
            status.code(),
            Some(1),
            "{signal}: a stopped run is a failed run"
        );
        let v: Value = serde_json::from_str(&out).expect("the JSON is still printed");
        assert_eq!(v["verdict"], json!({"stopped": "interrupted"}));
        // Its first round was out ("auction started"), so the auction ran until the stop.
        let (auction, total) = (&v["timings"]["auction_s"], &v["timings"]["total_s"]);
        assert!(
            auction.as_f64() > Some(0.0) && auction.as_f64() < total.as_f64(),
            "{signal}: {}",
            v["timings"]
        );
        assert!(
            v["greedy"].is_null() && v["optimum"].is_null(),
            "a stopped run compares with nothing"
        );
        assert!(
            w.stderr
                .iter()
                .any(|l| l.contains("the run was stopped: interrupted"))
        );
        assert_nothing_left(&run);
    }
}

/// Ctrl-C while bidding waits for the certificate stops the run there: no round goes out.
/// A held-out `wide` swarm of 2000 robots over channels is up in about 0.2 s, and its
/// certificate takes about 2 s on a 2-core host, so a signal at 0.8 s lands in the wait.
#[test]
fn ctrl_c_while_the_certificate_is_awaited_stops_the_run_before_bidding() {
    let dir = temp_dir("steering-sigint");
    let out = rata_tests::rata(&[
        "generate", "--family", "wide", "--count", "1", "--robots", "2000", "--seed", "1",
    ]);
    let suite: Value = serde_json::from_slice(&out.stdout).unwrap();
    let file = dir.join("wide-2000.json");
    std::fs::write(&file, suite["instances"][0].to_string()).unwrap();
    let file = file.to_str().unwrap();
    // The table, not --json: 2000 robots' JSON outgrows the pipe the harness reads at the end.
    let args = [
        "run",
        "--scenario",
        file,
        "--transport",
        "channels",
        "--no-optimum",
    ];
    let mut w = spawn_rata(&args);
    std::thread::sleep(Duration::from_millis(800));
    kill(w.child.id(), "-INT");
    let (status, out) = w.finish(Duration::from_secs(10));
    assert_eq!(status.code(), Some(1));
    assert!(out.contains(" in 0 rounds, 0 restarts in 8 lanes"), "{out}");
    assert!(!out.contains("\nrestarts  "), "nothing steered: {out}");
    assert!(out.contains("stopped      interrupted"), "{out}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn two_swarms_run_at_once_without_interference() {
    let (a, b) = (run_id("twin-a"), run_id("twin-b"));
    let unit = scenario_path("emergency-response-unit-variance.toml");
    let mut wa = spawn_rata(&["run", "--run-id", &a, "--json"]);
    let mut wb = spawn_rata(&[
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
    assert_eq!(va["assignment"], json!([[6, 1], [0, 8]]));
    assert_eq!(va["scenario"], "emergency-response");
    assert_eq!(vb["scenario"], "emergency-response-unit-variance");
    for v in [&va, &vb] {
        assert_eq!(v["greedy_agrees"], true);
        assert_eq!(total_rejected(v), 0, "{}", v["rejected_messages"]);
        assert_eq!(v["dropped"], json!([]));
    }
    assert_nothing_left(&a);
    assert_nothing_left(&b);
}

#[test]
fn malformed_foreign_and_forged_reports_are_dropped_and_counted() {
    use rata_proto::coalition::Belief;
    let run = run_id("inject");
    let run_number = u64::from_str_radix(&run, 16).unwrap();
    let mut w = spawn_rata(&["run", "--attach", "--run-id", &run, "--json"]);
    let listening = w.wait_for("is listening", RUN_LIMIT);
    assert!(listening.contains(&run));
    let mut inj = ReportInjector::open(run_number, 0).expect("open the run's reports");
    let belief = Belief {
        species: 0,
        mean: vec![2.0, 1.0],
        variance: vec![0.5, 1.0],
    };
    let frame = |version, run, sender, key: &wire::Key| {
        let header = Header {
            version,
            run,
            sender,
        };
        wire::encode(
            &Report::Register {
                belief: belief.clone(),
            },
            header,
            key,
        )
    };
    let stranger = RunSecret::from_bytes([7; 32]);
    let garbage: [Vec<u8>; 6] = [
        vec![0xff; 40],
        vec![b'R', b'T', 1],
        frame(PROTOCOL_VERSION, run_number ^ 1, 0, &stranger.robot(0)),
        frame(PROTOCOL_VERSION + 1, run_number, 0, &stranger.robot(0)),
        frame(PROTOCOL_VERSION, run_number, 999, &stranger.robot(999)),
        // A registration in robot 0's name with a key that is not robot 0's.
        frame(PROTOCOL_VERSION, run_number, 0, &stranger.robot(0)),
    ];
    // The first message may go nowhere while the connection comes up: resend it until it lands.
    let deadline = Instant::now() + Duration::from_secs(5);
    let mut first = 0;
    while inj.send(&garbage[0]).unwrap() == 0 {
        assert!(
            Instant::now() < deadline,
            "the injector never reached the auctioneer"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    first += 1;
    for g in &garbage[1..] {
        assert_eq!(inj.send(g).unwrap(), 1);
    }
    // Now the real robots, started by hand with the commands (and key files) it printed.
    let commands: Vec<String> = (0..15).map(|_| w.next_line(RUN_LIMIT)).collect();
    let mut robots: Vec<std::process::Child> = commands
        .iter()
        .map(|line| {
            let args: Vec<&str> = line.split_whitespace().skip(1).collect();
            assert_eq!(line.split_whitespace().next(), Some("rata-agent"), "{line}");
            std::process::Command::new(bin("rata-agent"))
                .args(args)
                .spawn()
                .unwrap()
        })
        .collect();
    let (status, out) = w.finish(RUN_LIMIT);
    drop(inj);
    for r in &mut robots {
        assert!(r.wait().unwrap().success());
    }
    // The injector outlived the auctioneer's tidying up: tidy after it.
    rata_core::transport::ipc::cleanup_stale();
    assert!(status.success(), "{status}");
    let v: Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["assignment"], json!([[6, 1], [0, 8]]));
    let r = &v["rejected_messages"];
    assert_eq!(
        (
            r["undecodable"].as_u64(),
            r["foreign_run"].as_u64(),
            r["version"].as_u64()
        ),
        (Some(first + 1), Some(1), Some(1)),
        "{r}"
    );
    assert_eq!(
        (r["unregistered"].as_u64(), r["unauthenticated"].as_u64()),
        (Some(1), Some(1)),
        "{r}"
    );
    assert_nothing_left(&run);
}

#[test]
fn five_hundred_robots_run_under_a_soft_limit_of_1024_open_files() {
    let run = run_id("five-hundred");
    let mut cmd = std::process::Command::new(bin("rata"));
    cmd.args([
        "run",
        "--scenario",
        scenario_path("swarm-500x5x3.toml").to_str().unwrap(),
        "--run-id",
        &run,
        // A budget the bound meets whatever the load, so its ratio below is exact.
        "--reference-seconds",
        "300",
        "--json",
    ]);
    // The desktop default: soft 1024, the hard limit higher (rata raises its soft limit).
    // SAFETY: setrlimit between fork and exec is async-signal-safe.
    unsafe {
        cmd.pre_exec(|| {
            let mut l = libc::rlimit {
                rlim_cur: 0,
                rlim_max: 0,
            };
            libc::getrlimit(libc::RLIMIT_NOFILE, &mut l);
            l.rlim_cur = 1024;
            libc::setrlimit(libc::RLIMIT_NOFILE, &l);
            Ok(())
        });
    }
    let mut w = rata_tests::spawn_command(cmd);
    w.wait_for("auction started", RUN_LIMIT);
    // The auctioneer raised its soft limit to the hard one, and holds no more descriptors
    // than it estimated (running out mid-run fails silently inside iceoryx2).
    let auctioneer = w.child.id();
    let fds = std::fs::read_dir(format!("/proc/{auctioneer}/fd")).map_or(0, |d| d.count());
    let needed = rata_core::transport::ipc::files_needed(500) as usize;
    assert!(
        fds > 4000 && fds <= needed,
        "{fds} descriptors, {needed} estimated"
    );
    let limits = std::fs::read_to_string(format!("/proc/{auctioneer}/limits")).unwrap();
    let open_files: Vec<&str> = limits
        .lines()
        .find(|l| l.starts_with("Max open files"))
        .unwrap()
        .split_whitespace()
        .skip(3)
        .take(2)
        .collect();
    assert_eq!(open_files[0], open_files[1], "soft limit = hard limit");
    // A robot holds its own descriptors only, none of the auctioneer's (thousands).
    if let Some(pid) = rata_tests::robot_process(&run, 499) {
        let fds = std::fs::read_dir(format!("/proc/{pid}/fd")).map_or(0, |d| d.count());
        assert!(fds <= 64, "robot 499 holds {fds} descriptors");
    }
    let (status, out) = w.finish(Duration::from_secs(120));
    assert!(status.success(), "{status}: {:?}", w_stderr_tail(&out));
    let v: Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["verdict"], "complete");
    assert_eq!(v["dropped"], json!([]));
    assert_eq!(v["robots"].as_array().unwrap().len(), 500);
    let central = solvers::solve(
        &scenario::load(&scenario_path("swarm-500x5x3.toml"))
            .unwrap()
            .scenario,
        Method::GreedyRestarts,
        &Options::default(),
    )
    .unwrap();
    assert_eq!(v["assignment"], json!(central.assignment.rows()));
    // Beyond exact reach: checked against the certified bound instead.
    assert!(v["optimum"].is_null() && v["greedy_agrees"] == json!(true));
    assert_eq!(v["bound"]["method"], "species prices");
    // The branch proves the threshold 5e-4 above the auction's allocation, and prices then
    // the one CERTIFIED_GAP above it: the ratio is e^-1e-4.
    let ratio = v["ratio_to_bound"].as_f64().unwrap();
    let tight = (-rata_solvers::bound::CERTIFIED_GAP).exp();
    assert!((ratio - tight).abs() < 1e-12, "{ratio}");
    assert_nothing_left(&run);
}

#[test]
fn a_hard_limit_too_low_for_the_swarm_is_refused_with_the_number_needed() {
    let mut cmd = std::process::Command::new(bin("rata"));
    cmd.args(["run", "--scenario"])
        .arg(scenario_path("swarm-500x5x3.toml"))
        .args(["--no-optimum", "--json"]);
    // SAFETY: setrlimit between fork and exec is async-signal-safe.
    unsafe {
        cmd.pre_exec(|| {
            let l = libc::rlimit {
                rlim_cur: 2048,
                rlim_max: 2048,
            };
            libc::setrlimit(libc::RLIMIT_NOFILE, &l);
            Ok(())
        });
    }
    let out = cmd.output().unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert_eq!(out.stdout, b"");
    assert_eq!(
        String::from_utf8_lossy(&out.stderr).trim(),
        "error: 500 robots over iceoryx2: needs about 5006 open files, and the hard limit is \
         2048 (raise it: ulimit -Hn, or /etc/security/limits.conf)"
    );
}

/// Every message a run's report counts as rejected, of every kind.
fn total_rejected(v: &Value) -> u64 {
    let kinds = v["rejected_messages"]
        .as_object()
        .expect("rejected_messages");
    kinds.values().map(|x| x.as_u64().unwrap()).sum()
}

fn w_stderr_tail(out: &str) -> String {
    out.chars()
        .rev()
        .take(300)
        .collect::<String>()
        .chars()
        .rev()
        .collect()
}

#[test]
fn a_hundred_runs_four_at_a_time_never_clean_up_each_other() {
    let mut failures = Vec::new();
    for batch in 0..25 {
        let runs: Vec<String> = (0..4)
            .map(|k| run_id(&format!("race-{batch}-{k}")))
            .collect();
        let watched: Vec<_> = runs
            .iter()
            .map(|r| spawn_rata(&["run", "--run-id", r, "--no-optimum", "--json"]))
            .collect();
        for (mut w, r) in watched.into_iter().zip(&runs) {
            let (status, out) = w.finish(RUN_LIMIT);
            let ok = status.success()
                && serde_json::from_str::<Value>(&out)
                    .is_ok_and(|v| v["assignment"] == json!([[6, 1], [0, 8]]));
            if !ok {
                failures.push(r.clone());
            }
        }
        for r in &runs {
            assert_nothing_left(r);
        }
    }
    assert_eq!(failures, Vec::<String>::new());
}

#[test]
#[ignore = "needs root: runs a swarm as a second user (nobody)"]
fn two_users_run_swarms_on_one_machine_at_once() {
    rata_tests::require_root("a swarm run as a second user, nobody");
    let mut other = std::process::Command::new("setpriv");
    other
        .args(["--reuid=65534", "--regid=65534", "--clear-groups", "--"])
        .arg(bin("rata"))
        .args(["run", "--json"])
        .env_remove("XDG_RUNTIME_DIR")
        .current_dir("/");
    let mut w_other = rata_tests::spawn_command(other);
    let run = run_id("first-user");
    let mine = rata_json(&["run", "--run-id", &run, "--json"]);
    let (status, out) = w_other.finish(RUN_LIMIT);
    assert!(status.success(), "the second user's run: {status}: {out}");
    let theirs: Value = serde_json::from_str(&out).unwrap();
    assert_eq!(mine["assignment"], json!([[6, 1], [0, 8]]));
    assert_eq!(theirs["assignment"], json!([[6, 1], [0, 8]]));
    // Each kept to its own directory, and nothing of either is open to the other.
    assert!(std::path::Path::new("/dev/shm/rata-65534").is_dir());
    use std::os::unix::fs::MetadataExt;
    assert_eq!(
        std::fs::metadata("/dev/shm/rata-65534").unwrap().mode() & 0o777,
        0o700
    );
    assert_eq!(loose_files(), Vec::<String>::new());
    assert_nothing_left(&run);
}

#[test]
fn a_swarm_over_channels_reports_the_stopped_verdict_when_interrupted() {
    let sc = scenario::emergency_response();
    let cfg = SwarmConfig {
        bid_delay: Duration::from_millis(30),
        ..channels_config(sc, Knowledge::Prior, 0)
    };
    let stop = AtomicBool::new(false);
    let report = std::thread::scope(|s| {
        s.spawn(|| {
            std::thread::sleep(Duration::from_millis(100));
            stop.store(true, std::sync::atomic::Ordering::Relaxed);
        });
        swarm::run(&cfg, &stop, &mut |_| {}).unwrap()
    });
    assert_eq!(report.verdict, Verdict::Stopped("interrupted".into()));
    assert!(report.greedy.is_none() && report.optimum.is_none());
}

/// `rata run --stages all` with robot 6 frozen (SIGSTOP, by itself) at `phase`: the run
/// still ends, with robot 6 in no coalition and every robot in one having confirmed it.
/// Robot 6 is the lowest of species 2, so it computes its species' bids (`lanes::delegates`)
/// until it is dropped.
fn run_with_robot_6_frozen_at(phase: &str, dir: &std::path::Path) -> (Option<i32>, Value, String) {
    let frozen = agent_wrapper(
        dir,
        &format!("freeze-6-at-{phase}"),
        &format!(r#"case " $* " in *" --robot 6 "*) set -- "$@" --freeze-at {phase};; esac"#),
    );
    let run = run_id(&format!("freeze-{phase}"));
    let out = rata_env(
        &[
            "run",
            "--run-id",
            &run,
            "--stages",
            "all",
            "--register-timeout",
            "4",
            "--json",
        ],
        &[("RATA_AGENT", frozen.as_os_str())],
    );
    assert_nothing_left(&run);
    let v: Value = serde_json::from_slice(&out.stdout).expect("the report");
    (
        out.status.code(),
        v,
        String::from_utf8_lossy(&out.stderr).into(),
    )
}

#[test]
fn a_robot_frozen_at_any_phase_is_dropped_and_the_allocation_counts_only_confirmed_robots() {
    let dir = temp_dir("freeze");
    let phases = [
        ("registration", "did not register within 4 s", 1),
        ("growth", "no bid within 1000 ms in round 1", 0),
        ("exchange", "no bid within 1000 ms in round 16", 0),
        (
            "final",
            "did not acknowledge the final allocation within 1000 ms",
            0,
        ),
    ];
    let runs: Vec<_> = std::thread::scope(|s| {
        let handles: Vec<_> = phases
            .iter()
            .map(|(phase, ..)| s.spawn(|| run_with_robot_6_frozen_at(phase, &dir)))
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    for ((phase, reason, exit), (code, v, err)) in phases.iter().zip(runs) {
        assert_eq!(code, Some(*exit), "{phase}: {err}");
        assert_eq!(
            v["dropped"],
            json!([{"robot": 6, "reason": reason}]),
            "{phase}"
        );
        assert!(v["robots"][6]["task"].is_null(), "{phase}");
        // Robot 6 was at task 0 (species 1): the rest is the allocation without it.
        assert_eq!(v["assignment"], json!([[6, 0], [0, 8]]), "{phase}");
        assert_eq!(assignment_total(&v), 14, "{phase}");
        let confirmed = v["robots"].as_array().unwrap().iter();
        assert_eq!(confirmed.filter(|r| !r["task"].is_null()).count(), 14);
        assert!(v["ground_truth"]["all_met"].is_boolean(), "{phase}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The default swarm, one local search, every bid 30 ms late, its auction under way.
fn slow_run_started(run: &str) -> rata_tests::Watched {
    let mut w = spawn_rata(&[
        "run",
        "--run-id",
        run,
        "--stages",
        "all",
        "--bid-delay-ms",
        "30",
        "--no-optimum",
        "--json",
    ]);
    w.wait_for("auction started", RUN_LIMIT);
    w
}

#[test]
fn an_auctioneer_stopped_past_the_bid_timeout_and_continued_loses_no_robot() {
    let plain = rata_json(&["run", "--stages", "all", "--no-optimum", "--json"]);
    let run = run_id("stopped-auctioneer");
    let mut w = slow_run_started(&run);
    kill(w.child.id(), "-STOP");
    std::thread::sleep(Duration::from_millis(2500));
    kill(w.child.id(), "-CONT");
    let (status, out) = w.finish(RUN_LIMIT);
    assert!(status.success(), "{status}");
    let v: Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["verdict"], "complete");
    assert_eq!(v["dropped"], json!([]));
    assert_eq!(v["robots"], plain["robots"]);
    assert_nothing_left(&run);
}

#[test]
fn swarms_in_one_process_each_notice_their_own_killed_robot_at_once() {
    // Two iceoryx2 swarms as threads of this process, a robot of each killed mid-auction:
    // each must see its own robot's exit (not the other's), not time it out.
    let sc = scenario::emergency_response();
    let reports: Vec<_> = std::thread::scope(|s| {
        let handles: Vec<_> = [3u32, 9]
            .into_iter()
            .map(|victim| {
                let sc = sc.clone();
                s.spawn(move || {
                    let run = u64::from_str_radix(&run_id(&format!("two-swarms-{victim}")), 16);
                    let mut cfg = SwarmConfig::new(sc, run.unwrap());
                    cfg.agent = bin("rata-agent");
                    cfg.with_optimum = false;
                    cfg.bid_timeout = Duration::from_secs(60);
                    cfg.faults = vec![(victim, 3)];
                    swarm::run(&cfg, &AtomicBool::new(false), &mut |_| {}).unwrap()
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    for (report, victim) in reports.iter().zip([3u32, 9]) {
        assert_eq!(report.verdict, Verdict::Complete);
        let dropped: Vec<(u32, &str)> = report
            .dropped
            .iter()
            .map(|d| (d.robot, d.reason.as_str()))
            .collect();
        assert_eq!(
            dropped,
            vec![(victim, "robot process exited (signal: 9 (SIGKILL))")]
        );
        // Noticed at its death, far from the 60 s bid timeout.
        assert!(
            report.timings.auction_s < 30.0,
            "{}",
            report.timings.auction_s
        );
    }
}

#[test]
fn the_references_run_within_their_budget_after_the_auction_is_shown() {
    // The default swarm: the optimum, well within the budget.
    let v = rata_json(&["run", "--transport", "channels", "--json"]);
    assert_eq!(v["reference"]["reached"], "optimum");
    assert_eq!(v["reference"]["budget_s"], 10.0);
    assert_eq!(v["ratio_to_optimum"], 1.0);
    // None asked for: nothing computed, nothing claimed.
    let v = rata_json(&[
        "run",
        "--transport",
        "channels",
        "--reference-seconds",
        "0",
        "--json",
    ]);
    assert!(v["reference"].is_null() && v["optimum"].is_null() && v["greedy"].is_null());
    // 500 robots of 4 species: exact is beyond reach; the bound gets the budget, no more,
    // and the auction's outcome is on stderr before the references start.
    let out = rata(&[
        "run",
        "--scenario",
        scenario_path("swarm-500x5x3.toml").to_str().unwrap(),
        "--transport",
        "channels",
        "--reference-seconds",
        "2",
        "--json",
    ]);
    let v = rata_tests::success_json(&out, "rata run");
    assert_eq!(v["reference"]["reached"], "bound");
    let spent = v["reference"]["seconds"].as_f64().unwrap();
    assert!(
        spent <= 2.0 + 1.0,
        "the references took {spent} s of a 2 s budget"
    );
    assert!(v["ratio_to_bound"].as_f64().unwrap() > 0.9);
    let err = String::from_utf8_lossy(&out.stderr);
    let done = err
        .find("rata: auction done: min success")
        .expect("the auction's line");
    assert!(
        err[done..].contains("computing the references (at most 2 s"),
        "{err}"
    );
}

#[test]
fn rata_solve_checks_against_a_reference_within_its_budget() {
    let v = rata_json(&[
        "solve",
        "--scenario",
        scenario_path("swarm-500x5x3.toml").to_str().unwrap(),
        "--method",
        "greedy",
        "--reference-seconds",
        "1",
        "--json",
    ]);
    assert_eq!(v["reference"]["reached"], "bound");
    assert!(v["reference"]["seconds"].as_f64().unwrap() <= 1.0 + 1.0);
    assert!(v["bound"]["min_success"].as_f64().unwrap() >= v["min_success"].as_f64().unwrap());
    let out = rata(&["solve", "--reference-seconds", "100000"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&out.stderr)
            .contains("--reference-seconds: must be 0 (none) to 86400 (a day), got 100000"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
#[ignore = "needs root: a mount namespace with a small /dev/shm"]
fn a_dev_shm_too_small_for_the_swarm_is_refused_before_any_robot_starts() {
    // A private 12 MB tmpfs on /dev/shm (a mount namespace: the machine's is untouched).
    rata_tests::require_root("a mount namespace with a small /dev/shm");
    let script = format!(
        "mount -t tmpfs -o size=12m tmpfs /dev/shm || exit 97; {} run --scenario {} --no-optimum --json; rc=$?; echo \"files $(find /dev/shm -type f | wc -l)\" >&2; exit $rc",
        bin("rata").display(),
        scenario_path("swarm-500x5x3.toml").display()
    );
    let out = std::process::Command::new("unshare")
        .args(["-m", "sh", "-c", &script])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert_eq!(out.stdout, b"", "no report: nothing ran");
    assert!(
        err.contains(
            "error: 500 robots over iceoryx2: needs about 27 MB of /dev/shm, 13 MB free \
             (free some, or mount it larger)"
        ),
        "{err}"
    );
    assert!(err.contains("files 0"), "nothing left: {err}");
}

#[test]
fn an_auctioneer_hit_by_sigbus_says_so_and_takes_its_runs_files_with_it() {
    let run = run_id("sigbus-auctioneer");
    let mut w = slow_run_started(&run);
    kill(w.child.id(), "-BUS");
    let (status, _) = w.finish(RUN_LIMIT);
    assert_eq!(status.code(), Some(71));
    let said = w.stderr.join("\n");
    assert!(
        said.contains("error: rata (its robots end with it; `rata clean` removes what is left): shared memory ran out (/dev/shm is full): exiting"),
        "{said}"
    );
    // Its robots end with it (PR_SET_PDEATHSIG); its files went in the handler.
    let deadline = Instant::now() + Duration::from_secs(10);
    while !robots_of(&run).is_empty() && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(50));
    }
    assert_nothing_left(&run);
}

#[test]
fn the_library_example_runs_an_auction_in_memory_at_the_optimum() {
    assert_eq!(
        rata_tests::run_example("auction_in_memory", &[]),
        "assignment  [[6,1],[0,8]] (tasks x species)\nmin success 0.8394\n\
         ratio to the exact optimum 1.0000\n"
    );
}

#[test]
fn the_json_of_rata_run_is_what_docs_json_md_says() {
    let documented = rata_tests::documented_paths("`rata run --json`");
    // Real reports: the exact optimum; the bound (200 robots of 4 species); a robot dropped.
    let emergency = scenario::emergency_response();
    let swarm200 = scenario::load(&scenario_path("swarm-200x5x3.toml"))
        .unwrap()
        .scenario;
    let mut dropping = channels_config(emergency.clone(), Knowledge::Prior, 0);
    // Robot 0 computes its species' bids, so it is asked, and dies after 3 messages.
    dropping.faults = vec![(0, 3)];
    let mut traced = channels_config(emergency.clone(), Knowledge::Prior, 0);
    let trace_dir = rata_tests::temp_dir("json-doc-trace");
    traced.trace = Some(trace_dir.join("run.json"));
    let configs = [
        channels_config(emergency, Knowledge::Prior, 0),
        channels_config(swarm200, Knowledge::Prior, 0),
        dropping,
        traced,
    ];
    let mut seen = std::collections::BTreeSet::new();
    for cfg in &configs {
        let report = swarm::run(cfg, &AtomicBool::new(false), &mut |_| {}).unwrap();
        rata_tests::json_paths(&serde_json::to_value(&report).unwrap(), "", &mut seen);
    }
    assert!(seen.contains("bound.min_success") && seen.contains("dropped[].reason"));
    // The growth and exchange rounds repeat round_cost's own fields.
    let normal = |p: &str| {
        p.replace("round_cost.growth.", "round_cost.")
            .replace("round_cost.exchange.", "round_cost.")
    };
    for p in &seen {
        let n = normal(p);
        let listed = documented.contains(&n)
            || documented.contains(p)
            || (n.ends_with("[]") && documented.iter().any(|d| d.starts_with(&n)));
        assert!(listed, "{p} is in the output but not in docs/json.md");
    }
    // The other way: every documented field is in some report (the verdict's objects come
    // only from stopped and degraded runs, tested with their exit statuses; `hosts`' only
    // from runs over hosts, checked in tests/hosts.rs).
    let elsewhere = |d: &str| d.starts_with("verdict.") || d.starts_with("hosts.");
    for d in documented.iter().filter(|d| !elsewhere(d)) {
        let found = seen
            .iter()
            .any(|p| p == d || normal(p) == *d || p.starts_with(&format!("{d}.")));
        assert!(found, "{d} is in docs/json.md but in no report");
    }
    std::fs::remove_dir_all(&trace_dir).unwrap();
}

#[test]
fn the_two_terminal_attach_example_runs_the_swarm_by_hand() {
    // scripts/attach-example.sh: the auctioneer with --attach, then every robot started
    // from the command line it printed.
    let dir = rata_tests::bin("rata").parent().unwrap().to_path_buf();
    let out = std::process::Command::new(rata_tests::repo().join("scripts/attach-example.sh"))
        .arg(&dir)
        .output()
        .unwrap();
    let (stdout, stderr) = (
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr),
    );
    assert!(out.status.success(), "{stdout}\n{stderr}");
    assert!(stderr.contains("started 15 robots by hand"), "{stderr}");
    let row = |task: &str| {
        stdout
            .lines()
            .find(|l| l.starts_with(task))
            .map(|l| l.split_whitespace().take(3).collect::<Vec<_>>())
    };
    assert_eq!(row("task-1"), Some(vec!["task-1", "6", "1"]), "{stdout}");
    assert_eq!(row("task-2"), Some(vec!["task-2", "0", "8"]), "{stdout}");
    assert!(stdout.contains("dropped      none"), "{stdout}");
    let run = stdout
        .split("run ")
        .nth(1)
        .and_then(|r| r.split_whitespace().next())
        .unwrap();
    assert_nothing_left(run);
}
