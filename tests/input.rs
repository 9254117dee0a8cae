//! Every kind of bad input gets its own clear error naming the field and the value.

use rata_core::scenario::{ScenarioError, from_json_str, from_toml_str};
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
