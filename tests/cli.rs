//! The `rata` command's JSON documents and human output, end to end.

use rata_tests::{rata, rata_json, scenario_path};

#[test]
fn solve_json_has_the_documented_fields() {
    let v = rata_json(&["solve", "--json"]);
    assert_eq!(v["scenario"], "emergency-response");
    assert_eq!(v["method"], "exact");
    assert_eq!(v["assignment"], serde_json::json!([[6, 1], [0, 8]]));
    for k in [
        "task_log_success",
        "task_success",
        "min_success",
        "min_log_success",
        "seconds",
    ] {
        assert!(!v[k].is_null(), "{k}");
    }
    let min = v["task_success"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p.as_f64().unwrap())
        .fold(1.0, f64::min);
    assert!((v["min_success"].as_f64().unwrap() - min).abs() < 1e-15);
}

#[test]
fn impossible_tasks_show_null_log_success() {
    let dir = std::env::temp_dir().join(format!("rata-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let f = dir.join("short.toml");
    std::fs::write(
        &f,
        "name = \"short\"\ntraits = [\"w\"]\n[[species]]\nname = \"a\"\ncount = 0\nmean = [1.0]\nvariance = [1.0]\n\
         [[tasks]]\nname = \"x\"\nrequirement = [1.0]\n",
    )
    .unwrap();
    let v = rata_json(&["solve", "--scenario", f.to_str().unwrap(), "--json"]);
    assert!(v["min_log_success"].is_null());
    assert_eq!(v["min_success"], 0.0);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn evaluate_json_has_monte_carlo_with_intervals() {
    let sc = scenario_path("emergency-response-unit-variance.toml");
    let args = [
        "evaluate",
        "--scenario",
        sc.to_str().unwrap(),
        "--assignment",
        "[[6,1],[0,8]]",
        "--samples",
        "20000",
        "--seed",
        "5",
        "--json",
    ];
    let v = rata_json(&args);
    let mc = &v["monte_carlo"];
    assert_eq!(mc["samples"], 20000);
    assert_eq!(mc["seed"], 5);
    assert_eq!(mc["task_rate"].as_array().unwrap().len(), 2);
    assert_eq!(mc["task_ci95"].as_array().unwrap().len(), 2);
    let (lo, hi) = (
        mc["all_ci95"][0].as_f64().unwrap(),
        mc["all_ci95"][1].as_f64().unwrap(),
    );
    let all = mc["all_rate"].as_f64().unwrap();
    assert!(lo < all && all < hi);
    // Same seed, same numbers.
    let w = rata_json(&args);
    assert_eq!(v, w);
}

#[test]
fn suite_json_summarizes_methods_beside_the_paper() {
    let v = rata_json(&[
        "suite",
        "--file",
        scenario_path("iros2021-numerical.json").to_str().unwrap(),
        "--methods",
        "exact,risk-neutral",
        "--json",
    ]);
    let instances = v["instances"].as_array().unwrap();
    assert_eq!(instances.len(), 100);
    assert!(instances[0]["methods"]["exact"]["assignment"].is_array());
    assert!(instances[0]["paper"]["risk_adaptive"]["task_success"].is_array());
    let s = &v["summary"];
    for k in [
        "mean",
        "median",
        "p5",
        "min",
        "total_seconds",
        "seconds_per_instance",
    ] {
        assert!(s["methods"]["exact"][k].is_number(), "{k}");
    }
    assert!(s["paper"]["risk_adaptive"]["mean"].is_number());
    let vs = &s["exact_vs_paper_risk_adaptive"];
    assert_eq!(vs["loses"], 0);
    assert_eq!(
        vs["beats"].as_u64().unwrap() + vs["ties"].as_u64().unwrap(),
        100
    );
}

#[test]
fn human_output_shows_the_allocation_table() {
    let out = rata(&["solve", "--method", "greedy"]);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("method    greedy"), "{text}");
    assert!(
        text.lines()
            .any(|l| l.split_whitespace().take(3).eq(["task-1", "6", "1"])),
        "{text}"
    );
    assert!(text.contains("min success 0.8394"), "{text}");
}

#[test]
fn clean_says_what_it_removed_and_leaves_live_runs_alone() {
    let dead = rata_tests::run_id("clean-dead");
    let live = rata_tests::run_id("clean-live");
    // A live run (waiting for its robots), then a run killed while waiting for its robots:
    // it leaves its files behind (every run cleans up dead ones as it starts: this one came
    // after the live run's start).
    let mut waiting = rata_tests::spawn_rata(&["run", "--attach", "--run-id", &live, "--json"]);
    waiting.wait_for("is listening", std::time::Duration::from_secs(30));
    let mut killed = rata_tests::spawn_rata(&["run", "--attach", "--run-id", &dead, "--json"]);
    killed.wait_for("is listening", std::time::Duration::from_secs(30));
    rata_tests::kill(killed.child.id(), "-KILL");
    let _ = killed.child.wait();
    assert!(!rata_tests::files_of(&dead).is_empty());
    // A robot killed mid-run leaves the socket its event listener bound: it goes too.
    let prefix = rata_core::transport::ipc::run_prefix(u64::from_str_radix(&dead, 16).unwrap());
    let root = rata_core::transport::runtime::user_root().unwrap();
    let socket = root
        .join("iceoryx2")
        .join(format!("{prefix}left_by_a_killed_robot.event"));
    let bound = std::os::unix::net::UnixDatagram::bind(&socket).expect("bind a socket");
    drop(bound);
    assert!(rata_tests::files_of(&dead).contains(&socket.display().to_string()));
    let before = rata_tests::files_of(&live);
    let out = rata(&["clean"]);
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    let files = rata_tests::files_of(&dead);
    assert!(files.is_empty(), "left: {files:?}");
    assert!(
        text.starts_with("removed ") && text.contains(" of 1 dead run ("),
        "{text}"
    );
    assert!(text.trim_end().ends_with("live runs untouched"), "{text}");
    assert_eq!(
        rata_tests::files_of(&live),
        before,
        "a live run was touched"
    );
    rata_tests::kill(waiting.child.id(), "-TERM");
    let (status, _) = waiting.finish(std::time::Duration::from_secs(10));
    assert_eq!(status.code(), Some(1));
    assert!(rata_tests::files_of(&live).is_empty());
}

#[test]
fn run_help_documents_the_robot_override_and_the_exit_status() {
    let out = rata(&["run", "--help"]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("RATA_AGENT"), "{text}");
    assert!(
        text.contains("Exit status: 0 when the auction ran to its end"),
        "{text}"
    );
}

#[test]
fn ctrl_c_while_the_references_are_computed_stops_at_once() {
    // A thousand robots of their own beliefs: the centralized greedy takes seconds.
    let mut w = rata_tests::spawn_rata(&[
        "run",
        "--scenario",
        scenario_path("swarm-1000x5x3.toml").to_str().unwrap(),
        "--knowledge",
        "measured",
        "--transport",
        "channels",
        "--json",
    ]);
    w.wait_for(
        "computing the references",
        std::time::Duration::from_secs(120),
    );
    let signalled = std::time::Instant::now();
    rata_tests::kill(w.child.id(), "-INT");
    let (status, out) = w.finish(std::time::Duration::from_secs(30));
    assert!(
        signalled.elapsed() < std::time::Duration::from_secs(2),
        "{:?}",
        signalled.elapsed()
    );
    assert_eq!(status.code(), Some(1));
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(
        v["verdict"]["stopped"],
        "interrupted while computing the references"
    );
    assert!(v["greedy"].is_null() && v["optimum"].is_null());
    assert_eq!(v["robots"].as_array().unwrap().len(), 1000);
}

/// `rata solve --method greedy --json` on `sc`, with a budget the references meet whatever
/// the load, so the values they give are exact.
fn greedy_checked(sc: &std::path::Path) -> serde_json::Value {
    rata_json(&[
        "solve",
        "--scenario",
        sc.to_str().unwrap(),
        "--method",
        "greedy",
        "--reference-seconds",
        "300",
        "--json",
    ])
}

#[test]
fn solve_checks_against_the_optimum_within_reach_and_the_bound_beyond() {
    // Within reach, whatever the machine (exact is estimated well under a second on either
    // min-plus kernel): the optimum. A paper instance on which greedy is at 0.91 of it, and
    // 201 robots of 3 species (exact by thresholds), where greedy reaches it.
    let dir = rata_tests::temp_dir("cli-reference");
    let suite: serde_json::Value =
        serde_json::from_slice(&std::fs::read(scenario_path("iros2021-numerical.json")).unwrap())
            .unwrap();
    let mut one = suite["instances"][74].clone();
    one.as_object_mut().unwrap().remove("paper");
    let paper74 = dir.join("instance-074.json");
    std::fs::write(&paper74, one.to_string()).unwrap();
    let swarm201 = scenario_path("swarm-201x5x3-3sp.toml");
    for (sc, optimum, ratio) in [
        (
            paper74.as_path(),
            -0.217_562_905_473_557_92,
            0.913_626_022_609_415_7,
        ),
        (swarm201.as_path(), -0.327_533_638_149_424_9, 1.0),
    ] {
        let v = greedy_checked(sc);
        assert_eq!(v["reference"]["reached"], "optimum", "{v}");
        let got = v["optimum"]["min_log_success"].as_f64().unwrap();
        assert!((got - optimum).abs() < 1e-12, "{got}");
        let r = v["ratio_to_optimum"].as_f64().unwrap();
        assert!((r - ratio).abs() < 1e-12, "{r}");
        assert!(v["bound"].is_null());
    }
    std::fs::remove_dir_all(&dir).unwrap();

    // 500 robots: beyond the budget, so the certified bound, and greedy's ratio to it.
    let sc = scenario_path("swarm-500x5x3.toml");
    let v = greedy_checked(&sc);
    assert!(v["optimum"].is_null());
    assert_eq!(v["bound"]["method"], "species prices");
    let bound = v["bound"]["min_success"].as_f64().unwrap();
    let (min, ratio) = (
        v["min_success"].as_f64().unwrap(),
        v["ratio_to_bound"].as_f64().unwrap(),
    );
    assert!(bound >= min && (ratio - min / bound).abs() < 1e-12);
    assert!(
        (bound - 0.933_067).abs() < 1e-6 && (ratio - 0.951_925).abs() < 1e-6,
        "{bound} {ratio}"
    );
    // The bound's own allocation (from greedy's, at 0.888), within 0.01% of it: the
    // optimum lies between the two.
    let reached = v["bound"]["reached_min_success"].as_f64().unwrap();
    assert!((reached - 0.932_973).abs() < 1e-6, "{reached}");

    // exact itself refuses there, and says what it can certify.
    let out = rata(&[
        "solve",
        "--scenario",
        sc.to_str().unwrap(),
        "--reference-seconds",
        "300",
    ]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("certified bound: the optimum's min success is at most 0.9331")
            && err.contains("greedy-restarts reaches 0.9330 (--method greedy-restarts)"),
        "{err}"
    );
}

/// The functions of a Rust source and their lengths in lines, from `fn` to its closing
/// brace. Braces in strings, character literals and comments are skipped.
fn function_lengths(source: &str) -> Vec<(String, usize)> {
    let lines: Vec<&str> = source.lines().collect();
    let mut found = Vec::new();
    for (i, line) in lines.iter().enumerate() {
        let code = line.trim_start();
        let Some(name) = code
            .split_once("fn ")
            .filter(|(before, _)| before.split_whitespace().all(|w| FN_PREFIXES.contains(&w)))
            .map(|(_, after)| after.split(['(', '<']).next().unwrap().to_string())
        else {
            continue;
        };
        let mut depth = 0i32;
        let mut opened = false;
        for (j, l) in lines[i..].iter().enumerate() {
            for c in code_braces(l) {
                depth += if c == '{' { 1 } else { -1 };
                opened = true;
            }
            if opened && depth == 0 {
                found.push((name.clone(), j + 1));
                break;
            }
            if !opened && l.trim_end().ends_with(';') {
                break; // a declaration without a body
            }
        }
    }
    found
}

const FN_PREFIXES: [&str; 6] = [
    "pub",
    "pub(crate)",
    "pub(super)",
    "const",
    "async",
    "unsafe",
];

/// The braces of one line of code, outside strings, character literals and `//` comments.
fn code_braces(line: &str) -> Vec<char> {
    let (mut out, mut in_str, mut prev) = (Vec::new(), false, ' ');
    let chars: Vec<char> = line.chars().collect();
    let mut k = 0;
    while k < chars.len() {
        let c = chars[k];
        if in_str {
            if c == '\\' {
                k += 1;
            } else if c == '"' {
                in_str = false;
            }
        } else if c == '"' {
            in_str = true;
        } else if c == '/' && prev == '/' {
            break;
        } else if c == '\'' && chars.get(k + 2) == Some(&'\'') {
            k += 2; // '{' or '}'
        } else if c == '{' || c == '}' {
            out.push(c);
        }
        prev = c;
        k += 1;
    }
    out
}

#[test]
fn the_function_scan_measures_what_it_should() {
    let src = "fn a() {\n    let s = \"}\";\n    let c = '{';\n    // }\n}\npub fn b(x: u8)\n    -> u8 {\n    x\n}\nfn c();\n";
    assert_eq!(
        function_lengths(src),
        [("a".to_string(), 5), ("b".to_string(), 4)]
    );
}

#[test]
fn no_function_of_the_cli_is_over_60_lines() {
    // The CLI parses, calls rata-core and prints: its work lives in the library.
    let mut long = Vec::new();
    let mut dirs = vec![rata_tests::repo().join("auctioneer/src")];
    while let Some(dir) = dirs.pop() {
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                dirs.push(path);
            } else if path.extension().is_some_and(|e| e == "rs") {
                let source = std::fs::read_to_string(&path).unwrap();
                for (name, lines) in function_lengths(&source) {
                    if lines > 60 {
                        long.push(format!("{} {name}: {lines}", path.display()));
                    }
                }
            }
        }
    }
    assert!(long.is_empty(), "{long:?}");
}

/// `path` with the segment after `at` (a name the document chooses: a method, a paper's
/// method, a transport and wait mode) replaced by the placeholder docs/json.md uses.
fn placeholder(path: &str, at: &str, name: &str) -> String {
    match path.strip_prefix(at) {
        Some(rest) => {
            let tail = rest.split_once('.').map_or("", |(_, t)| t);
            let sep = if tail.is_empty() { "" } else { "." };
            format!("{at}{name}{sep}{tail}")
        }
        None => path.to_string(),
    }
}

#[test]
fn every_json_document_is_what_docs_json_md_says() {
    let same = |p: &str| p.to_string();
    let swarm200 = scenario_path("swarm-200x5x3.toml");
    let swarm500 = scenario_path("swarm-500x5x3.toml");
    let paper = scenario_path("iros2021-numerical.json");
    let (swarm200, swarm500, paper) = (
        swarm200.to_str().unwrap(),
        swarm500.to_str().unwrap(),
        paper.to_str().unwrap(),
    );
    // exact (no reference), greedy beside the optimum, greedy beside the bound.
    let solves = [
        rata_json(&["solve", "--json"]),
        rata_json(&["solve", "--method", "greedy", "--json"]),
        rata_json(&[
            "solve",
            "--scenario",
            swarm200,
            "--method",
            "greedy",
            "--json",
        ]),
    ];
    assert_eq!(solves[2]["reference"]["reached"], "bound");
    rata_tests::assert_documented("`rata solve --json`", &solves, &same);
    rata_tests::assert_documented(
        "`rata solve --estimate --json`",
        &[rata_json(&["solve", "--estimate", "--json"])],
        &same,
    );
    let evaluate = rata_json(&[
        "evaluate",
        "--assignment",
        "[[6,1],[0,8]]",
        "--samples",
        "1000",
        "--json",
    ]);
    rata_tests::assert_documented("`rata evaluate --json`", &[evaluate], &same);
    // The paper's suite; exact beyond its budget, with the bound in its place.
    let suites = [
        rata_json(&[
            "suite",
            "--file",
            paper,
            "--methods",
            "exact,greedy",
            "--json",
        ]),
        rata_json(&[
            "suite",
            "--file",
            swarm500,
            "--methods",
            "exact,greedy",
            "--max-seconds",
            "1",
            "--json",
        ]),
    ];
    assert_eq!(
        suites[1]["instances"][0]["methods"]["exact"]["reference"],
        "bound"
    );
    let suite_names = |p: &str| {
        let p = placeholder(p, "instances[].methods.", "METHOD");
        let p = placeholder(&p, "instances[].paper.", "PAPER");
        let p = placeholder(&p, "summary.methods.", "METHOD");
        placeholder(&p, "summary.paper.", "PAPER")
    };
    rata_tests::assert_documented("`rata suite --json`", &suites, &suite_names);
    let hop = rata_json(&[
        "bench",
        "hop",
        "--iterations",
        "200",
        "--size",
        "64",
        "--transport",
        "iceoryx2,channels",
        "--json",
    ]);
    rata_tests::assert_documented("`rata bench hop --json`", &[hop], &same);
    let sweep = rata_json(&[
        "bench",
        "swarm",
        "--robots",
        "15",
        "--transport",
        "channels",
        "--wait",
        "event",
        "--json",
    ]);
    rata_tests::assert_documented("`rata bench swarm --json`", &[sweep], &|p: &str| {
        placeholder(p, "hop_one_way_us.", "TRANSPORT WAIT")
    });
}

/// `--max-seconds` is a deadline: on a 1000-robot swarm of the held-out `wide` family (6
/// species, 6 traits, 8 tasks) the auction's twin with restarts is estimated at 0.9 s and
/// takes about 4.7 s in truth (its certificate stays open, so its restarts search on: the
/// estimate does not see that); with a budget of 2 s the solve stops at it, says so, exits 1,
/// and names the allocation it has in hand. (Exact's estimate, counted on its table, is no
/// longer off enough on any instance of the held-out families to stand in here.)
#[test]
fn a_solve_past_its_budget_stops_there_and_says_not_reached() {
    let dir = rata_tests::temp_dir("deadline");
    let out = rata(&[
        "generate", "--family", "wide", "--count", "1", "--robots", "1000",
    ]);
    let suite: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let file = dir.join("wide-1000.json");
    std::fs::write(&file, suite["instances"][0].to_string()).unwrap();
    let file = file.to_str().unwrap();
    let method = ["--method", "greedy-restarts"];
    let estimate = rata_json(
        &[
            &["solve", "--scenario", file, "--estimate", "--json"][..],
            &method,
        ]
        .concat(),
    );
    assert!(estimate["seconds"].as_f64().unwrap() < 2.0, "{estimate}");
    let started = std::time::Instant::now();
    let args = [
        &["solve", "--scenario", file, "--max-seconds", "2", "--json"][..],
        &method,
    ]
    .concat();
    let out = rata(&args);
    let took = started.elapsed().as_secs_f64();
    assert_eq!(out.status.code(), Some(1));
    assert!(out.stdout.is_empty(), "nothing half-written");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains(
            "greedy-restarts not reached: stopped at its budget of 2.0 s (--max-seconds)"
        ) && stderr.contains("in hand: one local search (--method greedy) reaches min success"),
        "{stderr}"
    );
    assert!(took < 2.5, "stopped at the deadline, not {took} s later");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Where the bound's own allocation beats the method's, `rata solve` says so, in the table
/// and in the JSON: one local search on the 1000-robot swarm reaches 0.9909, the bound's
/// coalitions 0.9920 (the bound takes about 0.25 s of its 10 s budget here, so it is not
/// cut by time).
#[test]
fn a_solve_says_when_the_bounds_own_allocation_is_better() {
    let file = scenario_path("swarm-1000x5x3.toml");
    let file = file.to_str().unwrap();
    let v = rata_json(&["solve", "--scenario", file, "--method", "greedy", "--json"]);
    assert_eq!(v["reference"]["reached"], "bound");
    assert_eq!(v["bound_allocation_better"], true);
    let (got, bound_reached) = (
        v["min_success"].as_f64().unwrap(),
        v["bound"]["reached_min_success"].as_f64().unwrap(),
    );
    assert_eq!(
        (format!("{got:.4}"), format!("{bound_reached:.4}")),
        ("0.9909".into(), "0.9920".into())
    );
    let out = rata(&["solve", "--scenario", file, "--method", "greedy"]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains(
            "better      the bound's own allocation reaches 0.9920, above the 0.9909 shown here"
        ),
        "{text}"
    );
}
