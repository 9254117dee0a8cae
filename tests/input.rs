//! Every kind of bad input gets its own clear error naming the field and the value.

use rata_solvers::scenario::{ScenarioError, from_json_str, from_toml_str};
use rata_tests::rata;

const GOOD: &str = r#"
name = "t"
traits = ["water", "payload"]
variance_model = "independent"

[[species]]
name = "a"
count = 6
mean = [2.0, 1.0]
variance = [0.5, 1.0]

[[species]]
name = "b"
count = 9
mean = [1.0, 2.0]
variance = [1.0, 0.5]

[[tasks]]
name = "t1"
requirement = [11.0, 0.0]

[[tasks]]
name = "t2"
requirement = { payload = 14.0 }
"#;

fn toml_error(from: &str, to: &str) -> String {
    assert!(GOOD.contains(from), "{from}");
    from_toml_str(&GOOD.replacen(from, to, 1), "test.toml")
        .expect_err("must be rejected")
        .to_string()
}

fn assert_has(err: &str, parts: &[&str]) {
    for p in parts {
        assert!(err.contains(p), "error {err:?} lacks {p:?}");
    }
}

#[test]
fn the_good_scenario_loads_with_named_requirements() {
    let s = from_toml_str(GOOD, "test.toml").unwrap().scenario;
    assert_eq!(s.tasks[1].requirement, vec![None, Some(14.0)]);
    assert_eq!(s.tasks[0].requirement, vec![Some(11.0), Some(0.0)]);
}

#[test]
fn syntax_errors_give_line_and_column() {
    let e = from_toml_str(&GOOD.replace("count = 6", "count = = 6"), "test.toml").unwrap_err();
    assert!(matches!(e, ScenarioError::Parse { .. }));
    assert_has(&e.to_string(), &["test.toml", "line 8, column"]);
    let e = from_json_str("{\"name\": \"x\",\n \"traits\": [1,}", "x.json")
        .unwrap_err()
        .to_string();
    assert_has(&e, &["x.json", "line 2 column"]);
}

#[test]
fn unknown_fields_are_named() {
    assert_has(
        &toml_error("name = \"t\"", "name = \"t\"\ncolour = 3"),
        &["unknown field `colour`"],
    );
    assert_has(
        &toml_error("count = 6", "count = 6\nspeed = 1"),
        &["unknown field `speed`"],
    );
    assert_has(
        &toml_error(
            "variance_model = \"independent\"",
            "variance_model = \"joint\"",
        ),
        &["joint", "independent", "correlated"],
    );
}

#[test]
fn wrong_lengths_are_named() {
    assert_eq!(
        toml_error("mean = [2.0, 1.0]", "mean = [2.0, 1.0, 3.0]"),
        "species[0].mean: expected 2 values (one per trait), got 3"
    );
    assert_eq!(
        toml_error("variance = [1.0, 0.5]", "variance = [1.0]"),
        "species[1].variance: expected 2 values (one per trait), got 1"
    );
    assert_eq!(
        toml_error("requirement = [11.0, 0.0]", "requirement = [11.0]"),
        "tasks[0].requirement: expected 2 values (one per trait), got 1"
    );
}

#[test]
fn bad_numbers_are_named_with_their_value() {
    assert_eq!(
        toml_error("variance = [1.0, 0.5]", "variance = [-1, 0.5]"),
        "species[1].variance[0]: must be finite and >= 0, got -1"
    );
    assert_eq!(
        toml_error("mean = [2.0, 1.0]", "mean = [2.0, nan]"),
        "species[0].mean[1]: must be finite and >= 0, got NaN"
    );
    assert_eq!(
        toml_error("requirement = [11.0, 0.0]", "requirement = [inf, 0.0]"),
        "tasks[0].requirement[0]: must be finite and >= 0, got inf"
    );
    assert_eq!(
        toml_error("{ payload = 14.0 }", "{ payload = -2.0 }"),
        "tasks[1].requirement.payload: must be finite and >= 0, got -2"
    );
    assert_eq!(
        toml_error("count = 6", "count = -1"),
        "species[0].count: must be an integer in 0..=10000, got -1"
    );
    assert_eq!(
        toml_error("count = 9", "count = 10001"),
        "species[1].count: must be an integer in 0..=10000, got 10001"
    );
}

#[test]
fn empty_lists_are_named() {
    assert_eq!(
        toml_error("traits = [\"water\", \"payload\"]", "traits = []"),
        "traits: must list at least one trait"
    );
    let no_species = r#"name = "t"
traits = ["w"]
species = []
[[tasks]]
name = "x"
requirement = [1.0]"#;
    assert_eq!(
        from_toml_str(no_species, "t").unwrap_err().to_string(),
        "species: must list at least one species"
    );
    let no_tasks = r#"name = "t"
traits = ["w"]
tasks = []
[[species]]
name = "a"
count = 1
mean = [1.0]
variance = [1.0]"#;
    assert_eq!(
        from_toml_str(no_tasks, "t").unwrap_err().to_string(),
        "tasks: must list at least one task"
    );
}

#[test]
fn duplicates_and_unknown_traits_are_named() {
    assert_eq!(
        toml_error("[\"water\", \"payload\"]", "[\"water\", \"water\"]"),
        "traits[1]: duplicate name \"water\""
    );
    assert_eq!(
        toml_error("name = \"b\"", "name = \"a\""),
        "species[1].name: duplicate name \"a\""
    );
    assert_eq!(
        toml_error("name = \"t2\"", "name = \"t1\""),
        "tasks[1].name: duplicate name \"t1\""
    );
    assert_eq!(
        toml_error("{ payload = 14.0 }", "{ fuel = 14.0 }"),
        "tasks[1].requirement.fuel: unknown trait \"fuel\" (traits are [\"water\", \"payload\"])"
    );
    assert_eq!(
        toml_error("name = \"t\"", "name = \"\""),
        "name: must not be empty"
    );
}

#[test]
fn the_cli_exits_2_with_the_error_and_prints_nothing_on_stdout() {
    let dir = std::env::temp_dir().join(format!("rata-input-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.toml");
    std::fs::write(
        &bad,
        GOOD.replacen("variance = [1.0, 0.5]", "variance = [-1, 0.5]", 1),
    )
    .unwrap();
    let cases: Vec<(Vec<String>, &str)> = vec![
        (
            vec![
                "solve".into(),
                "--scenario".into(),
                bad.display().to_string(),
            ],
            "species[1].variance[0]: must be finite and >= 0, got -1",
        ),
        (
            vec![
                "solve".into(),
                "--scenario".into(),
                dir.join("missing.toml").display().to_string(),
            ],
            "missing.toml",
        ),
        (
            vec![
                "solve".into(),
                "--scenario".into(),
                dir.join("x.yaml").display().to_string(),
            ],
            "unknown file extension",
        ),
        (
            vec!["solve".into(), "--method".into(), "magic".into()],
            "unknown method \"magic\"",
        ),
        (
            vec!["solve".into(), "--lambda=-1".into()],
            "--lambda: must be finite and >= 0, got -1",
        ),
        (
            vec![
                "evaluate".into(),
                "--assignment".into(),
                "[[7,1],[0,8]]".into(),
            ],
            "--assignment: species 'species-1' (column 0) is given 7 robots, has 6",
        ),
        (
            vec!["evaluate".into(), "--assignment".into(), "[[6,1]]".into()],
            "--assignment: expected 2 rows (tasks) of 2 entries (species), got 1 rows of 2",
        ),
        (
            vec![
                "evaluate".into(),
                "--assignment".into(),
                "[[6,1],[0]]".into(),
            ],
            "--assignment: row 1 has 1 entries, row 0 has 2",
        ),
        (
            vec!["evaluate".into(), "--assignment".into(), "six".into()],
            "--assignment: expected rows of robot counts",
        ),
        (
            vec![
                "suite".into(),
                "--file".into(),
                bad.display().to_string(),
                "--json".into(),
            ],
            "species[1].variance[0]",
        ),
    ];
    for (args, want) in cases {
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let out = rata(&args);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        assert!(out.stdout.is_empty(), "{args:?} printed on stdout");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(want), "{args:?}: {err:?} lacks {want:?}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn aggregates_that_could_overflow_are_refused_with_the_field_named() {
    assert_eq!(
        toml_error("mean = [2.0, 1.0]", "mean = [2e14, 1.0]"),
        "species[0].mean[0]: count x mean is 1.2e15 (count 6), at most 1e15"
    );
    assert_eq!(
        toml_error("mean = [2.0, 1.0]", "mean = [1e308, 1.0]"),
        "species[0].mean[0]: must be at most 1e15, got 1e308"
    );
    // Each species within the bound, their sum over it.
    let both = GOOD
        .replacen("mean = [2.0, 1.0]", "mean = [1e14, 1.0]", 1)
        .replacen("mean = [1.0, 2.0]", "mean = [1e14, 2.0]", 1);
    assert_eq!(
        from_toml_str(&both, "t").unwrap_err().to_string(),
        "traits[0]: the mean of trait \"water\" summed over all robots is 1.5e15, at most 1e15"
    );
    // Correlated: count^2 x variance.
    let corr = GOOD
        .replacen("\"independent\"", "\"correlated\"", 1)
        .replacen("variance = [1.0, 0.5]", "variance = [2e13, 0.5]", 1);
    assert_eq!(
        from_toml_str(&corr, "t").unwrap_err().to_string(),
        "species[1].variance[0]: count^2 x variance is 1.62e15 (count 9), at most 1e15"
    );
    assert_eq!(
        toml_error("requirement = [11.0, 0.0]", "requirement = [2e15, 0.0]"),
        "tasks[0].requirement[0]: must be at most 1e15, got 2e15"
    );
}

#[test]
fn json_errors_name_the_field_path() {
    let json = r#"{"name": "j", "traits": ["w"], "variance_model": "sideways",
        "species": [{"name": "a", "count": 1, "mean": [1.0], "variance": [1.0]}],
        "tasks": [{"name": "t", "requirement": [1.0]}]}"#;
    let e = from_json_str(json, "j.json").unwrap_err().to_string();
    assert_has(
        &e,
        &["j.json", "variance_model: unknown variant `sideways`"],
    );
    let deep = json
        .replace("\"sideways\"", "\"independent\"")
        .replace("\"count\": 1", "\"count\": \"many\"");
    let e = from_json_str(&deep, "j.json").unwrap_err().to_string();
    assert_has(&e, &["species[0].count: invalid type: string \"many\""]);
}

#[test]
fn error_lines_are_short_even_when_the_parser_quotes_a_huge_line() {
    let huge = format!("name = \"t\"\ntraits = [{}]]\n", "\"w\", ".repeat(40_000));
    let e = from_toml_str(&huge, "huge.toml").unwrap_err().to_string();
    assert!(e.len() < 2000, "{} bytes", e.len());
    assert!(e.lines().all(|l| l.chars().count() <= 200), "{e}");
}

#[test]
fn every_stated_limit_is_enforced() {
    let long = "n".repeat(65);
    assert_eq!(
        toml_error("name = \"t\"", &format!("name = \"{long}\"")),
        "name: at most 64 bytes, got 65"
    );
    let many: Vec<String> = (0..65)
        .map(|k| {
            format!("[[species]]\nname = \"s{k}\"\ncount = 1\nmean = [1.0]\nvariance = [1.0]\n")
        })
        .collect();
    let text = format!(
        "name = \"t\"\ntraits = [\"w\"]\n{}[[tasks]]\nname = \"x\"\nrequirement = [1.0]\n",
        many.concat()
    );
    assert_eq!(
        from_toml_str(&text, "t").unwrap_err().to_string(),
        "species: at most 64 species, got 65"
    );
    let tasks: Vec<String> = (0..65)
        .map(|k| format!("[[tasks]]\nname = \"t{k}\"\nrequirement = [1.0]\n"))
        .collect();
    let text = format!(
        "name = \"t\"\ntraits = [\"w\"]\n[[species]]\nname = \"a\"\ncount = 1\nmean = [1.0]\nvariance = [1.0]\n{}",
        tasks.concat()
    );
    assert_eq!(
        from_toml_str(&text, "t").unwrap_err().to_string(),
        "tasks: at most 64 tasks, got 65"
    );
    // 64 traits load, 65 are refused.
    let with_traits = |n: usize| {
        let names: Vec<String> = (0..n).map(|k| format!("\"t{k}\"")).collect();
        let ones = vec!["1.0"; n].join(",");
        format!(
            "name = \"t\"\ntraits = [{}]\n[[species]]\nname = \"a\"\ncount = 1\nmean = [{ones}]\nvariance = [{ones}]\n[[tasks]]\nname = \"x\"\nrequirement = [{ones}]\n",
            names.join(",")
        )
    };
    assert_eq!(
        from_toml_str(&with_traits(64), "t")
            .unwrap()
            .scenario
            .num_traits(),
        64
    );
    assert_eq!(
        from_toml_str(&with_traits(65), "t")
            .unwrap_err()
            .to_string(),
        "traits: at most 64 traits, got 65"
    );
    // Every kind of name: 64 bytes load, 65 are refused.
    let named = |trait_name: &str, species: &str, task: &str| {
        format!(
            "name = \"t\"\ntraits = [\"{trait_name}\"]\n[[species]]\nname = \"{species}\"\ncount = 1\nmean = [1.0]\nvariance = [1.0]\n[[tasks]]\nname = \"{task}\"\nrequirement = [1.0]\n"
        )
    };
    let longest = "n".repeat(64);
    assert!(from_toml_str(&named(&longest, &longest, &longest), "t").is_ok());
    for (text, want) in [
        (
            named(&long, "a", "x"),
            "traits[0]: at most 64 bytes, got 65",
        ),
        (
            named("w", &long, "x"),
            "species[0].name: at most 64 bytes, got 65",
        ),
        (
            named("w", "a", &long),
            "tasks[0].name: at most 64 bytes, got 65",
        ),
    ] {
        assert_eq!(from_toml_str(&text, "t").unwrap_err().to_string(), want);
    }
    // Independent variances: count x variance per species, and their sum per trait.
    assert_eq!(
        toml_error("variance = [1.0, 0.5]", "variance = [2e14, 0.5]"),
        "species[1].variance[0]: count x variance is 1.8e15 (count 9), at most 1e15"
    );
    let both = GOOD
        .replacen("variance = [1.0, 0.5]", "variance = [6e13, 0.5]", 1)
        .replacen("variance = [0.5, 1.0]", "variance = [1e14, 1.0]", 1);
    assert_eq!(
        from_toml_str(&both, "t").unwrap_err().to_string(),
        "traits[0]: the variance of trait \"water\" summed over all robots is 1.14e15, at most 1e15"
    );
    // Robots in a swarm: 2001 over two species.
    let dir = std::env::temp_dir().join(format!("rata-limits-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let f = dir.join("big.toml");
    std::fs::write(&f, GOOD.replacen("count = 6", "count = 1992", 1)).unwrap();
    let out = rata(&["run", "--scenario", f.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&out.stderr)
            .contains("species[*].count: at most 2000 robots in a swarm on one host, got 2001")
    );
    // Files over 16 MiB are refused before they are read (a sparse file: nothing to read).
    let big = dir.join("huge.toml");
    std::fs::File::create(&big)
        .unwrap()
        .set_len(17 << 20)
        .unwrap();
    let started = std::time::Instant::now();
    let out = rata(&["solve", "--scenario", big.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&out.stderr)
            .contains("huge.toml: file of 17825792 bytes, at most 16777216 (16 MiB)")
    );
    assert!(started.elapsed() < std::time::Duration::from_secs(5));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn names_with_control_characters_reach_the_terminal_escaped() {
    let dir = std::env::temp_dir().join(format!("rata-escape-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let f = dir.join("esc.toml");
    std::fs::write(
        &f,
        GOOD.replacen("name = \"t1\"", "name = \"t1\\u001b[31mred\"", 1),
    )
    .unwrap();
    let out = rata(&["solve", "--scenario", f.to_str().unwrap()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        !out.stdout.contains(&0x1b),
        "a raw escape reached the terminal"
    );
    assert!(String::from_utf8_lossy(&out.stdout).contains("t1\\u{1b}[31mred"));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn every_flag_is_checked_with_exit_2() {
    let cases: [(&[&str], &str); 11] = [
        (
            &["run", "--register-timeout", "1e300"],
            "--register-timeout: must be more than 0 and at most a day (86400 s), got 1e300",
        ),
        (
            &["run", "--register-timeout", "nan"],
            "--register-timeout: must be more than 0 and at most a day (86400 s), got NaN",
        ),
        (
            &["run", "--bid-timeout", "0"],
            "--bid-timeout: must be more than 0 and at most a day (86400000 ms), got 0",
        ),
        (
            &["run", "--bid-timeout", "86400001"],
            "--bid-timeout: must be more than 0 and at most a day (86400000 ms), got 86400001",
        ),
        (
            &["run", "--bid-delay-ms", "100000000"],
            "--bid-delay-ms: must be at least 0 and at most a day (86400000 ms), got 100000000",
        ),
        (
            &["run", "--obs-noise", "inf"],
            "--obs-noise: must be finite, > 0 and at most 1e6, got inf",
        ),
        (
            &["run", "--run-id", "12345678901234567"],
            "--run-id: expected up to 16 hex digits, got \"12345678901234567\"",
        ),
        (&["run", "--lanes", "0"], "--lanes: expected 1 to 8, got 0"),
        (&["run", "--lanes", "9"], "--lanes: expected 1 to 8, got 9"),
        (
            &["run", "--stages", "some"],
            "'--stages <STAGES>': expected growth, moves, all, restarts, got \"some\"",
        ),
        (
            &["solve", "--starts", "0"],
            "--starts: must be at least 1 and at most 10000, got 0",
        ),
    ];
    for (args, want) in cases {
        let out = rata(args);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        assert!(out.stdout.is_empty());
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(want), "{args:?}: {err:?} lacks {want:?}");
    }
}

#[test]
fn the_robot_binary_checks_its_flags_with_exit_2() {
    let agent = rata_tests::bin("rata-agent");
    let base = [
        "--run",
        "ab",
        "--robot",
        "0",
        "--species",
        "0",
        "--mean",
        "1",
        "--variance",
        "1",
        "--key-file",
        "/nonexistent",
    ];
    let cases: [(&[&str], &str); 5] = [
        (
            &["--join-timeout", "inf"],
            "--join-timeout: must be more than 0 and at most a day (86400 s), got inf",
        ),
        (
            &["--join-timeout", "nan"],
            "--join-timeout: must be more than 0 and at most a day (86400 s), got NaN",
        ),
        (
            &["--variance-model", "sideways"],
            "unknown variance model \"sideways\" (independent or correlated)",
        ),
        (
            &["--knowledge", "measured", "--obs-noise", "0"],
            "--obs-noise: must be finite, > 0 and at most 1e6, got 0",
        ),
        (&[], "--key-file /nonexistent: No such file or directory"),
    ];
    for (extra, want) in cases {
        let out = std::process::Command::new(&agent)
            .args(base)
            .args(extra)
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2), "{extra:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(want), "{extra:?}: {err:?} lacks {want:?}");
    }
}

#[test]
fn a_robot_hit_by_sigbus_says_shared_memory_ran_out_and_exits_71() {
    // A robot waiting to join a run that never comes; SIGBUS is what a write into a page of
    // a full /dev/shm raises, and its handler is what this checks.
    let dir = std::env::temp_dir().join(format!("rata-sigbus-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let keys = dir.join("keys");
    std::fs::write(&keys, format!("{}\n{}\n", "ab".repeat(32), "cd".repeat(32))).unwrap();
    let robot = std::process::Command::new(rata_tests::bin("rata-agent"))
        .args(["--run", "5b05", "--robot", "3", "--species", "0"])
        .args(["--mean", "1", "--variance", "1", "--join-timeout", "60"])
        .arg("--key-file")
        .arg(&keys)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(500));
    rata_tests::kill(robot.id(), "-BUS");
    let out = robot.wait_with_output().unwrap();
    assert_eq!(out.status.code(), Some(71));
    assert_eq!(
        String::from_utf8_lossy(&out.stderr),
        "rata-agent 3: shared memory ran out (/dev/shm is full): exiting\n"
    );
    // How its auctioneer reports such an exit.
    use std::os::unix::process::ExitStatusExt;
    assert_eq!(
        rata_core::transport::runtime::exit_reason(std::process::ExitStatus::from_raw(71 << 8)),
        "robot ran out of shared memory (/dev/shm is full)"
    );
    // What the robot made for the run it waited for goes with `rata clean`.
    assert!(rata(&["clean"]).status.success());
    let left = std::fs::read_dir("/dev/shm")
        .unwrap()
        .flatten()
        .filter(|e| {
            e.file_name()
                .to_string_lossy()
                .contains("_0000000000005b05_")
        })
        .count();
    assert_eq!(left, 0);
    std::fs::remove_dir_all(&dir).unwrap();
}
