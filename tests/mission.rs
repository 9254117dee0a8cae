//! Missions on live swarms: `rata mission` plays its events on real robot processes (and
//! on threads), repairs each live, and checks each repair against the new optimum.

use rata_tests::{
    agent_wrapper, assert_nothing_left, bin, kill, rata, rata_json, run_id, scenario_path,
    spawn_command, stopped_robot, temp_dir,
};
use serde_json::Value;
use std::time::Duration;

fn mission(transport: &str, run: &str) -> Value {
    let file = scenario_path("mission-emergency.toml");
    let args = ["mission", file.to_str().unwrap(), "--transport", transport];
    rata_json(&[&args[..], &["--run-id", run, "--json"]].concat())
}

/// Per event: robots left, robots the repair moved, its rounds, and its ln min success.
fn events(v: &Value) -> Vec<(u64, u64, u64, String)> {
    let rows = v["events"].as_array().expect("events");
    let row = |e: &Value| {
        let repair = &e["repair"];
        (
            e["robots"].as_u64().unwrap(),
            repair["moved"].as_u64().unwrap(),
            repair["rounds"].as_u64().unwrap(),
            format!("{:.6}", e["min_log_success"].as_f64().unwrap()),
        )
    };
    rows.iter().map(row).collect()
}

/// The example mission's rows (see `events`), played with nothing going wrong.
fn plain_events() -> Vec<(u64, u64, u64, String)> {
    let row = |robots, moved, rounds, l: &str| (robots, moved, rounds, l.to_string());
    vec![
        row(13, 1, 3, "-1.176085"),
        row(13, 0, 2, "-1.841195"),
        row(11, 1, 3, "-3.181222"),
        row(11, 1, 3, "-5.178988"),
        row(11, 5, 7, "-0.434989"),
    ]
}

/// The example mission's robot losses, robot by robot (goodbyes come in any order).
fn dropped(v: &Value) -> Vec<(u64, String)> {
    let list = v["swarm"]["dropped"].as_array().expect("dropped");
    let row = |d: &Value| {
        let reason = d["reason"].as_str().unwrap().to_string();
        (d["robot"].as_u64().unwrap(), reason)
    };
    let mut out: Vec<_> = list.iter().map(row).collect();
    out.sort();
    out
}

/// The example mission's planned losses: robots 0 and 1 killed, 7 and 8 called away.
fn planned_losses() -> Vec<(u64, String)> {
    let killed = "killed by the mission".to_string();
    let left = "left the mission".to_string();
    vec![
        (0, killed.clone()),
        (1, killed),
        (7, left.clone()),
        (8, left),
    ]
}

/// The example mission on the paper's swarm: two robots killed (their processes get
/// SIGKILL), a requirement raised, two robots called away (each says goodbye), a task
/// added and another removed. Every repair is confirmed by every robot, reaches the exact
/// optimum of its new situation, and moves no more robots than the from-scratch twin must;
/// the robot processes and the threads give the same allocations, and nothing is left.
#[test]
fn a_mission_repairs_every_event_to_the_new_optimum_on_processes_as_on_threads() {
    let run = run_id("mission");
    let processes = mission("iceoryx2", &run);
    let threads = mission("channels", &run_id("mission-threads"));
    assert_eq!(processes["complete"], true);
    let expected = plain_events();
    assert_eq!(events(&processes), expected);
    assert_eq!(events(&threads), expected);
    assert_eq!(
        processes["swarm"]["assignment"],
        threads["swarm"]["assignment"]
    );
    assert_eq!(
        processes["swarm"]["assignment"],
        serde_json::json!([[4, 5], [0, 2]])
    );
    for e in processes["events"].as_array().unwrap() {
        assert_eq!(e["reference"]["reached"], "optimum", "{e}");
        assert_eq!(e["ratio"], 1.0, "{e}");
        assert!(
            e["repair"]["moved"].as_u64() <= e["from_scratch"]["moved"].as_u64(),
            "{e}"
        );
    }
    // What nothing done leaves after the losses and the new task, below the repair (null:
    // minus infinity, the new task has nobody).
    let damaged = |k: usize| {
        let v = &processes["events"][k]["damaged_min_log_success"];
        v.as_f64().unwrap_or(f64::NEG_INFINITY)
    };
    assert!(processes["events"][3]["damaged_min_log_success"].is_null());
    let repaired = |k: usize| processes["events"][k]["min_log_success"].as_f64().unwrap();
    for k in [0, 2, 3] {
        assert!(damaged(k) < repaired(k), "event {k}");
    }
    assert_eq!(dropped(&processes), planned_losses());
    assert_nothing_left(&run);
}

/// A mission file `name` in `dir` on the paper's emergency-response swarm: its seed and
/// events (TOML).
fn emergency_mission(
    dir: &std::path::Path,
    name: &str,
    seed: u64,
    events: &str,
) -> std::path::PathBuf {
    let file = dir.join(name);
    let scenario = scenario_path("emergency-response.toml");
    let text = format!(
        "scenario = {:?}\nseed = {seed}\n{events}",
        scenario.display().to_string()
    );
    std::fs::write(&file, text).unwrap();
    file
}

fn refused(text: &str, expected: &str) {
    let dir = temp_dir("bad-mission");
    let file = dir.join("bad.toml");
    std::fs::write(&file, text).unwrap();
    let out = rata(&["mission", file.to_str().unwrap(), "--transport", "channels"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{text}\n{stderr}");
    assert!(stderr.contains(expected), "{expected:?} not in {stderr:?}");
    assert!(
        !stderr.contains("swarm up"),
        "a bad mission started a swarm: {stderr}"
    );
    assert!(
        out.stdout.is_empty(),
        "nothing half-written: {:?}",
        out.stdout
    );
}

/// A bad mission is refused before anything starts, with the event, the field and the value.
#[test]
fn a_bad_mission_names_the_event_the_field_and_the_value() {
    let lose = |rest: &str| format!("[[event]]\nkind = \"lose\"\n{rest}\n");
    refused(
        &lose("species = \"species-1\"\ncount = 7"),
        "event[0] (lose).count: must be 1 to the 6 robots left there, got 7",
    );
    refused(
        &lose("robots = [3, 99]"),
        "event[0] (lose).robots[1]: no robot 99 (robots are 0 to 14)",
    );
    refused(
        &format!("{}{}", lose("robots = [3]"), lose("robots = [3]")),
        "event[1] (lose).robots[0]: robot 3 is lost already",
    );
    refused(
        &lose("fraction = 1.5"),
        "event[0] (lose).fraction: must be more than 0 and less than 1, got 1.5",
    );
    refused(
        &lose("count = 15"),
        "event[0] (lose).count: would lose all 15 robots left: a mission keeps one",
    );
    refused(
        &lose("how = \"melted\"\ncount = 1"),
        "event[0] (lose).how: killed or leaving, got \"melted\"",
    );
    refused(
        &lose("count = 1\ntask = \"task-1\""),
        "event[0] (lose).task: a lose event has no field task",
    );
    refused(
        "[[event]]\nkind = \"explode\"\n",
        "event[0].kind: unknown kind \"explode\"",
    );
    refused(
        "[[event]]\nkind = \"join\"\nspecies = \"species-9\"\ncount = 1\n",
        "event[0] (join).species: unknown species \"species-9\" (species are [\"species-1\", \"species-2\"])",
    );
    refused(
        "[[event]]\nkind = \"join\"\nspecies = \"species-1\"\ncount = 1986\n",
        "event[0] (join).count: must be 1 to 1985 (a mission has at most 2000 robots, lost ones included), got 1986",
    );
    refused(
        "[[event]]\nkind = \"require\"\ntask = \"task-9\"\ntrait = \"water\"\nvalue = 1.0\n",
        "event[0] (require).task: no task \"task-9\" now (tasks are [\"task-1\", \"task-2\"])",
    );
    refused(
        "[[event]]\nkind = \"require\"\ntask = \"task-1\"\ntrait = \"water\"\nvalue = -1.0\n",
        "event[0] (require).value: must be finite and >= 0, got -1",
    );
    refused(
        "[[event]]\nkind = \"remove_task\"\ntask = \"task-1\"\n[[event]]\nkind = \"remove_task\"\ntask = \"task-2\"\n",
        "event[1] (remove_task).task: would remove the last task: a mission keeps one",
    );
    refused(
        "[[event]]\nkind = \"lose\"\ncount = 1\nat_ms = 50\n[[event]]\nkind = \"lose\"\ncount = 1\nat_ms = 10\n",
        "event[1] (lose).at_ms: must be from 50 (the previous event's) to a day, got 10",
    );
    let observe = |rest: &str| format!("[[event]]\nkind = \"observe\"\n{rest}\n");
    refused(&observe(""), "event[0] (observe).noise: missing");
    refused(
        &observe("noise = 0.0"),
        "event[0] (observe).noise: must be finite, > 0 and at most 1e6, got 0",
    );
    refused(
        &observe("noise = 0.1\nhow = \"killed\""),
        "event[0] (observe).how: an observe event has no field how",
    );
    let dir = temp_dir("bad-mission");
    let correlated = std::fs::read_to_string(scenario_path("emergency-response.toml"))
        .unwrap()
        .replace("\"independent\"", "\"correlated\"");
    std::fs::write(dir.join("correlated.toml"), correlated).unwrap();
    refused(
        &format!("scenario = \"correlated.toml\"\n{}", observe("noise = 0.1")),
        "event[0] (observe).kind: needs variance_model = \"independent\"",
    );
    refused("scenario = \"nowhere.toml\"\n", "scenario: ");
    refused("colour = \"red\"\n", "unknown field `colour`");
}

/// The attrition generator on a 200-robot swarm over threads: three waves of random
/// losses totalling a fifth of the swarm, each repaired to within 0.999 of its certified
/// reference, the robots left as many as the plan says.
#[test]
fn attrition_loses_its_fraction_in_waves_and_each_repair_is_checked() {
    let sc = scenario_path("swarm-200x5x3.toml");
    let v = rata_json(&[
        "mission",
        "--scenario",
        sc.to_str().unwrap(),
        "--attrition",
        "0.2",
        "--waves",
        "3",
        "--transport",
        "channels",
        "--json",
    ]);
    assert_eq!(v["complete"], true);
    let robots: Vec<u64> = v["events"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e["robots"].as_u64().unwrap())
        .collect();
    assert_eq!(robots, vec![187, 173, 160]);
    for e in v["events"].as_array().unwrap() {
        assert!(e["ratio"].as_f64().unwrap() >= 0.999, "{e}");
    }
}

/// A steered repair: every robot confirms the warm search's allocation first, and the swarm
/// holds it while the situation's certificate decides; restarts follow only where it says
/// they gain, and every robot confirms again. The same on processes as on threads.
#[test]
fn a_steered_repair_holds_its_warm_allocation_until_the_certificate_decides() {
    let sc = scenario_path("swarm-100x5x3.toml");
    let played = |transport: &str| {
        let v = rata_json(&[
            "mission",
            "--scenario",
            sc.to_str().unwrap(),
            "--attrition",
            "0.3",
            "--waves",
            "3",
            "--transport",
            transport,
            "--reference-seconds",
            "0",
            "--json",
        ]);
        assert_eq!(v["complete"], true, "{transport}");
        let rows = v["events"].as_array().unwrap().iter().map(|e| {
            let (r, h) = (&e["repair"], &e["repair"]["held"]);
            assert!(h["seconds"].as_f64() <= r["seconds"].as_f64(), "{e}");
            let count = |x: &Value, k: &str| x[k].as_u64().unwrap();
            let ln = format!("{:.6}", e["min_log_success"].as_f64().unwrap());
            (
                count(h, "rounds"),
                count(r, "rounds"),
                count(h, "moved"),
                count(r, "moved"),
                ln,
            )
        });
        rows.collect::<Vec<_>>()
    };
    let row = |held, rounds, held_moved, moved, ln: &str| {
        (held, rounds, held_moved, moved, ln.to_string())
    };
    // Certified as held after the first two waves; after the third, restarts raise the
    // min success, and 1 robot more moves.
    let expected = vec![
        row(6, 6, 10, 10, "-1.761744"),
        row(5, 5, 7, 7, "-4.406735"),
        row(6, 40, 11, 12, "-9.517610"),
    ];
    assert_eq!(played("channels"), expected);
    assert_eq!(played("iceoryx2"), expected);
}

/// `rata mission --json` has exactly the fields docs/json.md lists (the run's own report
/// under `swarm` is `rata run --json`'s, checked there).
#[test]
fn the_json_of_rata_mission_is_what_docs_json_md_says() {
    let v = mission("channels", &run_id("mission-json"));
    let normal = |p: &str| {
        if p.starts_with("swarm.") {
            "swarm".to_string()
        } else {
            p.to_string()
        }
    };
    // A mission with a fault row beside the example mission.
    let (with_fault, _) = robot_5_killed_between_events("mission-json-fault");
    rata_tests::assert_documented("`rata mission --json`", &[v, with_fault], &normal);
}

/// Robots join a live swarm: new processes (threads) register into it mid-mission, the
/// roster with them goes out, and the repair puts them to work; then robots are lost, the
/// joined ones among those that may go. The same on processes as on threads.
#[test]
fn robots_that_join_register_into_the_live_swarm_and_are_put_to_work() {
    let dir = temp_dir("join-mission");
    let file = emergency_mission(
        &dir,
        "join.toml",
        3,
        "\
         [[event]]\nkind = \"lose\"\nspecies = \"species-2\"\ncount = 4\n\
         [[event]]\nkind = \"join\"\nspecies = \"species-2\"\ncount = 3\n\
         [[event]]\nkind = \"lose\"\nrobots = [15, 2]\n",
    );
    let run = run_id("join");
    let play = |transport: &str, run: &str| {
        let args = ["mission", file.to_str().unwrap(), "--transport", transport];
        rata_json(&[&args[..], &["--run-id", run, "--json"]].concat())
    };
    let processes = play("iceoryx2", &run);
    let threads = play("channels", &run_id("join-threads"));
    assert_eq!(processes["complete"], true);
    assert_eq!(events(&processes), events(&threads));
    let robots: Vec<u64> = events(&processes).iter().map(|e| e.0).collect();
    assert_eq!(robots, vec![11, 14, 12]);
    let moved: Vec<u64> = events(&processes).iter().map(|e| e.1).collect();
    assert_eq!(moved, vec![2, 4, 0]);
    for e in processes["events"].as_array().unwrap() {
        assert_eq!(e["ratio"], 1.0, "{e}");
    }
    // The joined robots (15, 16 and 17) are put to work; 15 is lost again.
    let lines = processes["swarm"]["robots"].as_array().unwrap();
    assert_eq!(lines.len(), 18);
    let task = |id: usize| lines[id]["task"].clone();
    assert_eq!(
        (task(15), task(16), task(17)),
        (Value::Null, "task-2".into(), "task-2".into())
    );
    let dropped: Vec<u64> = processes["swarm"]["dropped"]
        .as_array()
        .unwrap()
        .iter()
        .map(|d| d["robot"].as_u64().unwrap())
        .collect();
    assert!(dropped.contains(&15) && dropped.contains(&2), "{dropped:?}");
    assert_eq!(
        processes["swarm"]["assignment"],
        threads["swarm"]["assignment"]
    );
    assert_nothing_left(&run);
}

/// A robot executable that freezes robot 9 (species-2, at task-2) in the mission's first
/// repair: it stops itself on the repair's first message.
fn robot_9_frozen_in_the_first_repair(dir: &std::path::Path) -> std::path::PathBuf {
    let prelude = r#"case " $* " in *" --robot 9 "*) set -- "$@" --freeze-at repair;; esac"#;
    agent_wrapper(dir, "freeze-9-at-repair", prelude)
}

/// `rata mission FILE --json` with its robots started by `agent`, watched.
fn spawn_mission(
    file: &std::path::Path,
    run: &str,
    agent: &std::path::Path,
) -> rata_tests::Watched {
    let mut cmd = std::process::Command::new(bin("rata"));
    cmd.args(["mission", file.to_str().unwrap(), "--run-id", run, "--json"])
        .env("RATA_AGENT", agent);
    spawn_command(cmd)
}

const MISSION_LIMIT: Duration = Duration::from_secs(120);

/// Every repair reached the optimum of the situation as it turned out.
fn assert_every_repair_optimal(v: &Value) {
    for e in v["events"].as_array().unwrap() {
        assert_eq!(e["reference"]["reached"], "optimum", "{e}");
        assert_eq!(e["ratio"], 1.0, "{e}");
    }
}

/// A robot killed while the first repair waits for its bid: dropped at once (its process's
/// exit seen), the repair goes on without it, and every later situation counts the robots
/// there are (12, not the plan's 13), each repair at its optimum.
#[test]
fn a_robot_killed_during_a_repair_is_dropped_and_every_repair_is_checked_without_it() {
    let dir = temp_dir("mission-kill-in-repair");
    let agent = robot_9_frozen_in_the_first_repair(&dir);
    let run = run_id("mission-kill-in-repair");
    let file = scenario_path("mission-emergency.toml");
    let mut w = spawn_mission(&file, &run, &agent);
    let victim = stopped_robot(&run, 9, MISSION_LIMIT);
    kill(victim, "-KILL");
    let (status, out) = w.finish(MISSION_LIMIT);
    assert!(status.success(), "{status}: {:?}", w.stderr);
    let v: Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["complete"], true);
    let mut expected = planned_losses();
    expected.push((9, "robot process exited (signal: 9 (SIGKILL))".into()));
    expected.sort();
    assert_eq!(dropped(&v), expected);
    let rows: Vec<_> = events(&v).into_iter().map(|e| (e.0, e.1, e.3)).collect();
    let row = |robots, moved, l: &str| (robots, moved, l.to_string());
    assert_eq!(
        rows,
        vec![
            row(12, 0, "-2.088956"),
            row(12, 1, "-2.093794"),
            row(10, 1, "-5.178988"),
            row(10, 1, "-6.081101"),
            row(10, 5, "-0.693148"),
        ]
    );
    assert_every_repair_optimal(&v);
    assert_nothing_left(&run);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A robot frozen in a repair (asked for no bid in it) is dropped when it does not
/// acknowledge the repaired allocation; the event due meanwhile waits for that repair to
/// settle, then is played on the swarm without the robot.
#[test]
fn a_robot_frozen_in_a_repair_is_dropped_at_the_ack_timeout_and_the_next_event_waits() {
    let dir = temp_dir("mission-freeze-in-repair");
    let agent = robot_9_frozen_in_the_first_repair(&dir);
    let file = emergency_mission(
        &dir,
        "queued.toml",
        7,
        "\
         [[event]]\nkind = \"lose\"\nat_ms = 100\nspecies = \"species-1\"\ncount = 2\n\
         [[event]]\nkind = \"require\"\nat_ms = 150\ntask = \"task-1\"\ntrait = \"water\"\nvalue = 12.0\n",
    );
    let run = run_id("mission-freeze-in-repair");
    let mut w = spawn_mission(&file, &run, &agent);
    let (status, out) = w.finish(MISSION_LIMIT);
    assert!(status.success(), "{status}: {:?}", w.stderr);
    let v: Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["complete"], true);
    let frozen = (
        9,
        "did not acknowledge the final allocation within 1000 ms".to_string(),
    );
    let mut expected = vec![frozen];
    expected.extend(dropped(&v).into_iter().filter(|d| d.0 != 9));
    expected.sort();
    assert_eq!(dropped(&v), expected);
    // The first repair waited an acknowledgement's timeout for robot 9; the second
    // event, due 50 ms after the first, waited for it.
    let first = &v["events"][0];
    assert!(
        first["repair"]["seconds"].as_f64().unwrap() >= 1.0,
        "{first}"
    );
    let waited = v["events"][1]["waited_ms"].as_f64().unwrap();
    assert!(waited >= 900.0, "the second event waited {waited} ms");
    let rows: Vec<_> = events(&v).into_iter().map(|e| (e.0, e.3)).collect();
    assert_eq!(
        rows,
        vec![(12, "-2.088956".into()), (12, "-2.093794".into())]
    );
    assert_every_repair_optimal(&v);
    assert_nothing_left(&run);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The auctioneer stopped (SIGSTOP) in the middle of a repair, past every bid timeout,
/// then continued: no robot is lost for its pause, and the mission plays as it does with
/// nothing wrong.
#[test]
fn an_auctioneer_stopped_during_a_repair_and_continued_loses_no_robot() {
    let dir = temp_dir("mission-stopped-auctioneer");
    let agent = robot_9_frozen_in_the_first_repair(&dir);
    let run = run_id("mission-stopped-auctioneer");
    let file = scenario_path("mission-emergency.toml");
    let mut w = spawn_mission(&file, &run, &agent);
    let robot = stopped_robot(&run, 9, MISSION_LIMIT);
    kill(w.child.id(), "-STOP");
    kill(robot, "-CONT");
    std::thread::sleep(Duration::from_millis(2500));
    kill(w.child.id(), "-CONT");
    let (status, out) = w.finish(MISSION_LIMIT);
    assert!(status.success(), "{status}: {:?}", w.stderr);
    let v: Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["complete"], true);
    assert_eq!(dropped(&v), planned_losses());
    assert_eq!(events(&v), plain_events());
    assert_eq!(
        v["swarm"]["assignment"],
        serde_json::json!([[4, 5], [0, 2]])
    );
    assert_nothing_left(&run);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A robot that was to join whose process fails before it registers: the others join and
/// are put to work, the situation counts the robots there are, and the mission, not the
/// swarm it asked for, exits 1 and says why.
#[test]
fn a_joining_robot_that_never_registers_leaves_the_mission_degraded() {
    let dir = temp_dir("mission-failed-join");
    let agent = agent_wrapper(
        &dir,
        "robot-15-fails",
        r#"case " $* " in *" --robot 15 "*) exit 3;; esac"#,
    );
    let file = emergency_mission(
        &dir,
        "join.toml",
        3,
        "\
         [[event]]\nkind = \"join\"\nspecies = \"species-2\"\ncount = 2\n",
    );
    let run = run_id("mission-failed-join");
    let mut w = spawn_mission(&file, &run, &agent);
    let (status, out) = w.finish(MISSION_LIMIT);
    assert_eq!(status.code(), Some(1), "{:?}", w.stderr);
    let error =
        "error: 1 of the 17 robots never took part: 1 robot process exited (exit status: 3)";
    assert!(w.stderr.iter().any(|l| l == error), "{:?}", w.stderr);
    let v: Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["complete"], false);
    assert_eq!(
        v["swarm"]["verdict"],
        serde_json::json!({"degraded": {"joined": 16, "of": 17}})
    );
    assert_eq!(
        dropped(&v),
        vec![(15, "robot process exited (exit status: 3)".into())]
    );
    assert_eq!(v["events"][0]["robots"], 16);
    assert_eq!(v["swarm"]["robots"][16]["task"], "task-2");
    assert_every_repair_optimal(&v);
    assert_nothing_left(&run);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The emergency-response swarm loses one named robot (robot 3, of species-1): the repair,
/// on processes as on threads, reaches the best min success of the 14 robots left, found
/// here by trying every allocation.
#[test]
fn losing_one_named_robot_repairs_to_the_brute_force_optimum_of_the_robots_left() {
    use rata_proto::success::assignment_log_success;
    let dir = temp_dir("mission-lose-one");
    let file = emergency_mission(
        &dir,
        "lose-3.toml",
        7,
        "[[event]]\nkind = \"lose\"\nrobots = [3]\n",
    );
    let mut sc = rata_proto::model::emergency_response();
    sc.species[0].count -= 1;
    let (a, b) = (sc.species[0].count, sc.species[1].count);
    let mut best = f64::NEG_INFINITY;
    for (a1, b1) in (0..=a).flat_map(|x| (0..=b).map(move |y| (x, y))) {
        for (a2, b2) in (0..=a - a1).flat_map(|x| (0..=b - b1).map(move |y| (x, y))) {
            let x =
                rata_proto::model::Assignment::from_rows(&[vec![a1, b1], vec![a2, b2]]).unwrap();
            let task = assignment_log_success(&sc, &x);
            best = best.max(task.iter().copied().fold(f64::INFINITY, f64::min));
        }
    }
    for transport in ["iceoryx2", "channels"] {
        let run = run_id(&format!("mission-lose-one-{transport}"));
        let args = ["mission", file.to_str().unwrap(), "--transport", transport];
        let v = rata_json(&[&args[..], &["--run-id", &run, "--json"]].concat());
        let event = &v["events"][0];
        assert_eq!(event["robots"], 14, "{transport}");
        let reached = event["min_log_success"].as_f64().unwrap();
        assert!(
            (reached - best).abs() < 1e-12,
            "{transport}: {reached} vs {best}"
        );
        assert_eq!(event["reference"]["reached"], "optimum", "{transport}");
        assert_nothing_left(&run);
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A mission that loses every robot of the only species with the trait a task needs:
/// certain failure (ln min success minus infinity, null in the JSON), the exact optimum
/// no better, and no ratio; robots of that species join and the swarm recovers to the
/// new optimum. The mission itself played as asked: exit 0, nothing left.
#[test]
fn losing_every_robot_a_task_needs_is_certain_failure_until_such_robots_join() {
    let dir = temp_dir("mission-no-pumps");
    std::fs::write(
        dir.join("pumps.toml"),
        "name = \"pumps-and-carriers\"\ntraits = [\"water\", \"payload\"]\n\
         [[species]]\nname = \"pump\"\ncount = 4\nmean = [3.0, 0.0]\nvariance = [0.5, 0.0]\n\
         [[species]]\nname = \"carrier\"\ncount = 6\nmean = [0.0, 2.0]\nvariance = [0.0, 0.5]\n\
         [[tasks]]\nname = \"fire\"\nrequirement = { water = 5.0 }\n\
         [[tasks]]\nname = \"debris\"\nrequirement = { payload = 6.0 }\n",
    )
    .unwrap();
    let file = dir.join("no-pumps.toml");
    std::fs::write(
        &file,
        "scenario = \"pumps.toml\"\nseed = 1\n\
         [[event]]\nkind = \"lose\"\nspecies = \"pump\"\ncount = 4\n\
         [[event]]\nkind = \"join\"\nspecies = \"pump\"\ncount = 2\n",
    )
    .unwrap();
    let run = run_id("mission-no-pumps");
    let args = [
        "mission",
        file.to_str().unwrap(),
        "--run-id",
        &run,
        "--json",
    ];
    let v = rata_json(&args);
    assert_eq!(v["complete"], true);
    let lost = &v["events"][0];
    assert_eq!(lost["robots"], 6);
    for field in ["damaged_min_log_success", "min_log_success", "ratio"] {
        assert!(lost[field].is_null(), "{field}: {lost}");
    }
    assert_eq!(lost["reference"]["reached"], "optimum");
    assert!(lost["reference"]["min_log_success"].is_null(), "{lost}");
    let joined = &v["events"][1];
    assert_eq!(joined["robots"], 8);
    assert_eq!(joined["repair"]["moved"], 2);
    assert_eq!(joined["ratio"], 1.0);
    assert_eq!(joined["reference"]["reached"], "optimum");
    assert_nothing_left(&run);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Robots observe their own traits mid-mission (every robot, then those of one species):
/// each measures itself again, registers its updated belief, the roster with them goes out
/// and the repair puts the robots where what they now believe says. Every repair reaches
/// the optimum over those beliefs, and processes and threads give the same allocations.
#[test]
fn robots_that_observe_themselves_are_reallocated_by_what_they_now_believe() {
    let dir = temp_dir("observe-mission");
    let file = emergency_mission(
        &dir,
        "observe.toml",
        7,
        "\
         [[event]]\nkind = \"observe\"\nnoise = 0.3\n\
         [[event]]\nkind = \"lose\"\nspecies = \"species-1\"\ncount = 2\n\
         [[event]]\nkind = \"observe\"\nspecies = \"species-2\"\nnoise = 0.3\n",
    );
    let run = run_id("observe");
    let play = |transport: &str, run: &str| {
        let args = ["mission", file.to_str().unwrap(), "--transport", transport];
        rata_json(&[&args[..], &["--run-id", run, "--json"]].concat())
    };
    let processes = play("iceoryx2", &run);
    let threads = play("channels", &run_id("observe-threads"));
    assert_eq!(processes["complete"], true);
    assert_eq!(events(&processes), events(&threads));
    assert_eq!(
        processes["swarm"]["assignment"],
        threads["swarm"]["assignment"]
    );
    let labels: Vec<&str> = processes["events"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e["label"].as_str().unwrap())
        .collect();
    assert_eq!(
        labels,
        vec![
            "observe 15 robots (noise 0.3)",
            "lose 2 robots (killed)",
            "observe 9 robots (noise 0.3)"
        ]
    );
    let rows: Vec<_> = events(&processes)
        .into_iter()
        .map(|e| (e.0, e.1, e.3))
        .collect();
    let row = |robots, moved, l: &str| (robots, moved, l.to_string());
    assert_eq!(
        rows,
        vec![
            row(15, 6, "-0.000004"),
            row(13, 2, "-0.292760"),
            row(13, 2, "-0.050715"),
        ]
    );
    // What nothing done leaves, scored on the new beliefs, differs from what the start
    // reached on the old: the beliefs changed.
    let start = processes["start"]["min_log_success"].as_f64().unwrap();
    let damaged = processes["events"][0]["damaged_min_log_success"]
        .as_f64()
        .unwrap();
    assert!((start - damaged).abs() > 0.1, "{start} {damaged}");
    assert_every_repair_optimal(&processes);
    assert_nothing_left(&run);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The mission `hold.toml` (one event, 1.5 s after the first allocation) with robot 5's
/// process killed while the swarm holds before it: the report, the run.
fn robot_5_killed_between_events(name: &str) -> (Value, String) {
    let dir = temp_dir(name);
    let file = emergency_mission(
        &dir,
        "hold.toml",
        7,
        "[[event]]\nkind = \"require\"\nat_ms = 1500\ntask = \"task-1\"\ntrait = \"water\"\nvalue = 12.0\n",
    );
    let run = run_id(name);
    let mut w = spawn_mission(&file, &run, &bin("rata-agent"));
    w.wait_for("swarm up", MISSION_LIMIT);
    // The first allocation of 15 robots settles within milliseconds; the event is due
    // 1.5 s after it.
    std::thread::sleep(Duration::from_millis(500));
    kill(
        rata_tests::robot_process(&run, 5).expect("robot 5 runs"),
        "-KILL",
    );
    let (status, out) = w.finish(MISSION_LIMIT);
    assert!(status.success(), "{status}: {:?}", w.stderr);
    std::fs::remove_dir_all(&dir).unwrap();
    (serde_json::from_str(&out).unwrap(), run)
}

/// A robot killed while the swarm holds between events (a fault, not the plan): its exit
/// is seen at once and the allocation repaired without it (a fault row), so the next
/// event neither waits for it nor counts it.
#[test]
fn a_robot_killed_between_events_is_dropped_at_once() {
    let (v, run) = robot_5_killed_between_events("mission-kill-between");
    assert_eq!(v["complete"], true);
    let killed = (5, "robot process exited (signal: 9 (SIGKILL))".to_string());
    assert_eq!(dropped(&v), vec![killed.clone()]);
    let rows: Vec<_> = events(&v).into_iter().map(|e| (e.0, e.3)).collect();
    assert_eq!(rows, vec![(14, "-0.697231".to_string())]);
    assert_every_repair_optimal(&v);
    let faults = v["faults"].as_array().unwrap();
    assert_eq!(faults.len(), 1, "{faults:?}");
    let f = &faults[0];
    assert!(f["after_event"].is_null(), "{f}");
    assert_eq!(
        f["lost"],
        serde_json::json!([{"robot": 5, "reason": killed.1}])
    );
    assert_eq!(f["robots"], 14);
    assert_eq!(f["repair"]["moved"], 0);
    assert_eq!(
        format!("{:.6}", f["min_log_success"].as_f64().unwrap()),
        "-0.694567"
    );
    assert_nothing_left(&run);
}

/// A mission from measured knowledge: each robot starts from its own posterior, and the
/// start and every repair are scored on those beliefs, each at the optimum of what the
/// robots believe (repairs of robots of their own beliefs have no certificate: their
/// restarts run to the kick limit; a warm search alone left events 1 and 2 at 0.95 and
/// 0.34 of it). The same over iceoryx2 and channels.
#[test]
fn a_mission_from_measured_knowledge_repairs_every_event_to_the_optimum_of_the_beliefs() {
    let file = scenario_path("mission-emergency.toml");
    let play = |transport: &str, run: &str| {
        let args = ["mission", file.to_str().unwrap(), "--transport", transport];
        let measured = ["--knowledge", "measured", "--obs-noise", "0.5"];
        rata_json(&[&args[..], &measured, &["--run-id", run, "--json"]].concat())
    };
    let run = run_id("measured-mission");
    let processes = play("iceoryx2", &run);
    let threads = play("channels", &run_id("measured-mission-threads"));
    assert_eq!(processes["complete"], true);
    assert_eq!(processes["swarm"]["knowledge"], "measured");
    assert_eq!(events(&processes), events(&threads));
    assert_eq!(processes["start"]["reference"]["reached"], "optimum");
    assert_eq!(processes["start"]["ratio"], 1.0);
    assert_every_repair_optimal(&processes);
    let rounds: Vec<u64> = events(&processes).iter().map(|e| e.2).collect();
    assert_eq!(rounds, vec![15, 17, 13, 18, 17]);
    assert_nothing_left(&run);
}
