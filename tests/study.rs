//! `rata generate` and `rata study`, end to end: valid and reproducible families, a small
//! study's files cross-checked against `rata run` and `rata solve`, and `--resume`.

use rata_solvers::generate::Family;
use rata_solvers::scenario;
use rata_tests::{bin, rata, rata_json};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("rata-study-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn generate(dir: &Path, family: &str, count: &str, seed: &str, extra: &[&str]) -> PathBuf {
    let out = dir.join(format!("{family}-{seed}.json"));
    let mut args = vec![
        "generate", "--family", family, "--count", count, "--seed", seed,
    ];
    args.extend_from_slice(extra);
    args.extend(["--out", out.to_str().unwrap()]);
    let o = rata(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    out
}

#[test]
fn every_family_is_valid_reproducible_and_of_its_shape() {
    let dir = scratch("families");
    for family in Family::ALL {
        let name = family.name();
        let extra: &[&str] = if family.takes_robots() {
            &["--robots", "150"]
        } else {
            &[]
        };
        let a = generate(&dir, name, "30", "5", extra);
        // Reproducible: the same bytes from stdout as from --out, and again.
        let mut args = vec!["generate", "--family", name, "--count", "30", "--seed", "5"];
        args.extend_from_slice(extra);
        let again = rata(&args);
        assert_eq!(again.stdout, std::fs::read(&a).unwrap(), "{name}");
        let other = generate(&dir, name, "30", "6", extra);
        assert_ne!(
            std::fs::read(&other).unwrap(),
            std::fs::read(&a).unwrap(),
            "{name}"
        );
        let suite = scenario::load_suite(&a).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(suite.len(), 30);
        for (k, inst) in suite.iter().enumerate() {
            let sc = &inst.scenario;
            assert_eq!(inst.family.as_deref(), Some(name));
            // Both variance models, alternating.
            assert_eq!(
                sc.variance_model.to_string(),
                ["independent", "correlated"][k % 2]
            );
            let (s, u, m) = (sc.num_species(), sc.num_traits(), sc.num_tasks());
            let shape_ok = match family {
                Family::ManySpecies => (4..=6).contains(&s) && u == 3 && m == 3,
                Family::ManyTasks => s == 3 && u == 3 && (4..=10).contains(&m),
                Family::SingleTrait => s == 3 && u == 1 && m == 3,
                Family::Swarm => s == 4 && u == 3 && m == 5 && sc.num_robots() == 150,
                Family::Contested => s == 3 && u == 3 && m == 5 && sc.num_robots() == 150,
                Family::Wide | Family::Generalist => {
                    (4..=6).contains(&s)
                        && (4..=6).contains(&u)
                        && (6..=10).contains(&m)
                        && sc.num_robots() == 150
                }
                Family::Uneven => {
                    s == 3 && u == 4 && (4..=6).contains(&m) && sc.num_robots() == 150
                }
                _ => s == 3 && u == 3 && m == 3,
            };
            assert!(shape_ok, "{name}: {s} species, {u} traits, {m} tasks");
            for (k, sp) in sc.species.iter().enumerate() {
                if family == Family::Contested {
                    // Strong in its own trait alone.
                    let mut want = (vec![0.8; 3], vec![0.8; 3]);
                    (want.0[k], want.1[k]) = (4.0, 0.3);
                    assert_eq!((sp.count, &sp.mean, &sp.variance), (50, &want.0, &want.1));
                    continue;
                }
                if family == Family::Generalist {
                    // Strong in two traits: mean in [2, 3.5].
                    let strong = sp.mean.iter().filter(|&&x| (2.0..=3.5).contains(&x));
                    assert_eq!(strong.count(), 2, "{name}: {:?}", sp.mean);
                    continue;
                }
                if family == Family::Uneven {
                    // Strong in its own trait k, and maybe k + 2: mean in [1.5, 3.5],
                    // variance in [0.5, 2.5]; weak (mean below 0.6) elsewhere.
                    let strong: Vec<usize> = (0..u).filter(|&j| sp.mean[j] >= 1.5).collect();
                    let mut two = vec![k, (k + 2) % u];
                    two.sort();
                    assert!(strong == [k] || strong == two, "{name}: {:?}", sp.mean);
                    for j in 0..u {
                        let (lo, hi) = if strong.contains(&j) {
                            (0.5, 2.5)
                        } else {
                            (0.0, 0.3)
                        };
                        assert!(
                            (lo..=hi).contains(&sp.variance[j]),
                            "{name}: {:?}",
                            sp.variance
                        );
                    }
                    assert!(sp.count >= 1, "{name}");
                    continue;
                }
                if !family.takes_robots() {
                    assert!((5..=15).contains(&sp.count), "{name}: {}", sp.count);
                }
                // One dominant trait: mean in [4, 5], variance in [0, 0.5].
                let dominant = sp
                    .mean
                    .iter()
                    .filter(|&&x| (4.0..=5.0).contains(&x))
                    .count();
                assert_eq!(dominant, 1, "{name}: {:?}", sp.mean);
            }
            let capacity: Vec<f64> = (0..u)
                .map(|j| {
                    sc.species
                        .iter()
                        .map(|sp| sp.count as f64 * sp.mean[j])
                        .sum()
                })
                .collect();
            for (j, cap) in capacity.iter().enumerate() {
                let col: Vec<f64> = sc.tasks.iter().map(|t| t.requirement[j].unwrap()).collect();
                let total: f64 = col.iter().sum();
                let fair = cap / m as f64;
                let ok = match family {
                    Family::Desperate => col
                        .iter()
                        .all(|r| *r >= 1.5 * fair * 0.999 && *r <= 3.0 * fair * 1.001),
                    Family::Tight => total >= 0.9 * cap * 0.999 && total <= cap * 1.001,
                    Family::Swarm => col.iter().all(|r| *r <= 0.85 * 1.5 * fair * 1.001),
                    Family::Wide => col.iter().all(|r| *r <= 0.85 / 0.8 * 1.5 * fair * 1.001),
                    Family::Uneven => col.iter().all(|r| *r <= 0.8 / 0.65 * 1.7 * fair * 1.001),
                    // 0.8-0.95 of the capacity over the tasks asking for the trait.
                    Family::Generalist => {
                        total == 0.0 || (total >= 0.8 * cap * 0.999 && total <= 0.95 * cap * 1.001)
                    }
                    // 0.83-0.9 of the capacity, each task 0.6, 1.0 or 1.4 shares of it.
                    Family::Contested => {
                        total >= 0.83 * cap * 0.999
                            && total <= 0.9 * cap * 1.001
                            && col.iter().all(|r| {
                                *r >= total * 0.6 / 6.2 * 0.999 && *r <= total * 1.4 / 3.8 * 1.001
                            })
                    }
                    _ => total <= 0.8 * cap * 1.001,
                };
                assert!(ok, "{name} trait {j}: {col:?}, capacity {cap}");
            }
        }
    }
    // Bad input names the flag and the value.
    let o = rata(&["generate", "--family", "paper", "--count", "0"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--count: must be 1 to 100000, got 0"));
    let o = rata(&[
        "generate", "--family", "paper", "--count", "3", "--robots", "9",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains(
        "--robots: only the swarm, contested, wide, generalist, uneven families take it, got 9"
    ));
    let o = rata(&["generate", "--family", "big", "--count", "3"]);
    assert_eq!(o.status.code(), Some(2));
    // Centrally solved scenarios may be larger than a live swarm: up to a species' most.
    let o = rata(&[
        "generate", "--family", "swarm", "--count", "1", "--robots", "10001",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--robots: must be 4 to 10000, got 10001"));
    let o = rata(&[
        "generate", "--family", "swarm", "--count", "1", "--robots", "10000",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let suite =
        rata_solvers::scenario::suite_from_json_str(&String::from_utf8_lossy(&o.stdout), "stdout")
            .unwrap();
    assert_eq!(suite[0].scenario.num_robots(), 10000);
    std::fs::remove_dir_all(&dir).unwrap();
}

const COLUMNS: &str = "instance,family,seed,knowledge,obs_noise,method,min_success,min_log_success,ratio_to_optimum,ratio_to_bound,truth_min_task_rate,truth_all_rate,truth_all_ci_lo,truth_all_ci_hi,realized_all_met,seconds,rounds,messages,dropped,assignment";

fn read_rows(path: &Path) -> Vec<Vec<String>> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some(COLUMNS));
    lines
        .map(|l| {
            // The assignment, last, is the only quoted field.
            let (head, quoted) = l.split_once(",\"").unwrap();
            let mut v: Vec<String> = head.split(',').map(String::from).collect();
            v.push(quoted.trim_end_matches('"').to_string());
            v
        })
        .collect()
}

fn col(name: &str) -> usize {
    COLUMNS.split(',').position(|c| c == name).unwrap()
}

/// PNG width and height from its header.
fn png_size(path: &Path) -> (u32, u32) {
    let b = std::fs::read(path).unwrap();
    assert_eq!(&b[..8], b"\x89PNG\r\n\x1a\n", "{}", path.display());
    let be = |i: usize| u32::from_be_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]]);
    (be(16), be(20))
}

#[test]
fn a_small_study_writes_its_rows_summary_and_plots_and_agrees_with_run_and_solve() {
    let dir = scratch("small");
    let suite = generate(&dir, "paper", "3", "11", &[]);
    let out = dir.join("out");
    let o = rata(&[
        "study",
        "--suite",
        suite.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--seeds",
        "2",
        "--knowledge",
        "prior,measured",
        "--obs-noise",
        "0.2,1",
        "--methods",
        "auction,exact,greedy,random",
        "--samples",
        "300",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rows = read_rows(&out.join("results.csv"));
    // 3 instances x 2 seeds x prior, + 2 independent instances (0 and 2) x 2 seeds x 2 noises,
    // times 4 methods.
    assert_eq!(rows.len(), (3 * 2 + 2 * 2 * 2) * 4);
    let summary: Value =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["rows"], rows.len());
    let study: Value =
        serde_json::from_slice(&std::fs::read(out.join("study.json")).unwrap()).unwrap();
    assert_eq!(study["samples"], 300);
    for name in [
        "min-success",
        "ratio-cdf",
        "truth-vs-noise",
        "gap-per-family",
    ] {
        let png = out.join("plots").join(format!("{name}.png"));
        assert_eq!(png_size(&png), (1280, 720), "{name}");
        let svg = std::fs::read_to_string(out.join("plots").join(format!("{name}.svg"))).unwrap();
        assert!(
            svg.contains("width=\"1280\"") && svg.contains("height=\"720\"") && svg.len() > 2000,
            "{name}"
        );
    }
    // Exact's rows: ratio 1, and the optimum `rata solve` gives.
    let instances = scenario::load_suite(&suite).unwrap();
    let one = dir.join("one.json");
    for r in &rows {
        let inst = instances
            .iter()
            .find(|i| i.scenario.name == r[col("instance")])
            .unwrap();
        std::fs::write(
            &one,
            rata_solvers::scenario::to_json(&inst.scenario).to_string(),
        )
        .unwrap();
        let prior = r[col("knowledge")] == "prior";
        match r[col("method")].as_str() {
            "exact" => {
                let s = rata_json(&["solve", "--scenario", one.to_str().unwrap(), "--json"]);
                let want = s["min_success"].as_f64().unwrap();
                assert_eq!(r[col("min_success")].parse::<f64>().unwrap(), want);
                assert_eq!(r[col("ratio_to_optimum")], if prior { "1.0" } else { "" });
            }
            // The auction row is `rata run --transport channels` with that seed, robot for robot.
            "auction" => {
                let seed = r[col("seed")].clone();
                let mut args = vec![
                    "run",
                    "--scenario",
                    one.to_str().unwrap(),
                    "--transport",
                    "channels",
                    "--seed",
                    &seed,
                    "--no-optimum",
                    "--json",
                ];
                let noise = r[col("obs_noise")].clone();
                if !prior {
                    args.extend(["--knowledge", "measured", "--obs-noise", &noise]);
                }
                let v = rata_json(&args);
                let x: Value = serde_json::from_str(&r[col("assignment")]).unwrap();
                assert_eq!(v["assignment"], x, "{r:?}");
                assert_eq!(
                    r[col("min_success")].parse::<f64>().unwrap(),
                    v["min_success"].as_f64().unwrap()
                );
                assert_eq!(
                    r[col("rounds")].parse::<u64>().unwrap(),
                    v["rounds"].as_u64().unwrap()
                );
                let met = v["ground_truth"]["all_met"].as_bool().unwrap();
                assert_eq!(r[col("realized_all_met")], if met { "1" } else { "0" });
            }
            _ => {}
        }
        let (lo, rate, hi) = (
            r[col("truth_all_ci_lo")].parse::<f64>().unwrap(),
            r[col("truth_all_rate")].parse::<f64>().unwrap(),
            r[col("truth_all_ci_hi")].parse::<f64>().unwrap(),
        );
        assert!(lo <= rate && rate <= hi && hi - lo < 0.2, "{r:?}");
    }
    read_study_example_agrees(&out, &rows);
    // Run again into the same directory without --resume: refused, nothing touched.
    let before = std::fs::read(out.join("results.csv")).unwrap();
    let o = rata(&[
        "study",
        "--suite",
        suite.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert_eq!(std::fs::read(out.join("results.csv")).unwrap(), before);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The `read_study` example's lines, per method: its rows, mean min success and rows at 0.99
/// of the optimum, as this file's own reader counts them from the same CSV.
fn read_study_example_agrees(out: &Path, rows: &[Vec<String>]) {
    let printed = rata_tests::run_example("read_study", &[out.as_os_str()]);
    let mut want = format!("{} rows in {}\n", rows.len(), out.display());
    for method in ["auction", "exact", "greedy", "random"] {
        let mine: Vec<_> = rows.iter().filter(|r| r[col("method")] == method).collect();
        let value = |r: &Vec<String>, c| r[col(c)].parse::<f64>().ok();
        let sum: f64 = mine.iter().map(|r| value(r, "min_success").unwrap()).sum();
        let near = mine
            .iter()
            .filter(|r| value(r, "ratio_to_optimum").is_some_and(|q| q >= 0.99))
            .count();
        want += &format!(
            "{method:>12}: {} rows, mean min success {:.4}, at 0.99 of the optimum on {near}\n",
            mine.len(),
            sum / mine.len() as f64
        );
    }
    assert_eq!(printed, want);
}

/// Every column but `seconds`, which is measured.
fn without_seconds(rows: Vec<Vec<String>>) -> Vec<Vec<String>> {
    rows.into_iter()
        .map(|mut r| {
            r.remove(col("seconds"));
            r
        })
        .collect()
}

#[test]
fn a_killed_study_resumes_where_it_stopped_and_ends_as_if_never_killed() {
    let dir = scratch("resume");
    let suite = generate(&dir, "many-tasks", "24", "3", &[]);
    let args = |out: &Path| -> Vec<String> {
        [
            "study",
            "--suite",
            suite.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--seeds",
            "2",
            "--methods",
            "auction,exact,greedy,relaxed",
            "--samples",
            "200",
            "--jobs",
            "2",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect()
    };
    let whole = dir.join("whole");
    let o = std::process::Command::new(bin("rata"))
        .args(args(&whole))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));

    let cut = dir.join("cut");
    let mut child = std::process::Command::new(bin("rata"))
        .args(args(&cut))
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    // Kill it once some rows are on disk.
    let csv = cut.join("results.csv");
    let deadline = Instant::now() + Duration::from_secs(60);
    while std::fs::metadata(&csv).map_or(0, |m| m.len()) < 4000 {
        assert!(Instant::now() < deadline, "no rows after 60 s");
        std::thread::sleep(Duration::from_millis(5));
    }
    rata_tests::kill(child.id(), "-KILL");
    child.wait().unwrap();
    let kept = std::fs::read_to_string(&csv).unwrap().lines().count() - 1;
    let total = read_rows(&whole.join("results.csv")).len();
    assert!(
        kept > 0 && kept < total,
        "{kept} of {total} rows before the kill"
    );

    let mut resumed = args(&cut);
    resumed.push("--resume".into());
    let o = std::process::Command::new(bin("rata"))
        .args(&resumed)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("resuming:"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert_eq!(
        without_seconds(read_rows(&csv)),
        without_seconds(read_rows(&whole.join("results.csv")))
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn robots_dropped_mid_auction_are_counted_and_the_auctions_complete() {
    let dir = scratch("drop");
    let suite = generate(&dir, "paper", "2", "2", &[]);
    let out = dir.join("out");
    let o = rata(&[
        "study",
        "--suite",
        suite.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--seeds",
        "2",
        "--methods",
        "auction,greedy",
        "--drop-robots",
        "2",
        "--transport",
        "iceoryx2",
        "--samples",
        "100",
        "--jobs",
        "2",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rows = read_rows(&out.join("results.csv"));
    assert_eq!(rows.len(), 2 * 2 * 2);
    for r in &rows {
        // Robot processes SIGKILLed after a few messages: every auction loses both and
        // still completes; the centralized methods plan for the whole swarm.
        let want = if r[col("method")] == "auction" {
            "2"
        } else {
            ""
        };
        assert_eq!(r[col("dropped")], want, "{r:?}");
    }
    // (Two swarms at once in this process, `--jobs 2`: that each sees its own robots die at
    // once, not at the bid timeout, is checked exactly, reason by reason, in
    // swarm.rs's swarms_in_one_process_each_notice_their_own_killed_robot_at_once; a cell's
    // seconds include the start-up and vary with the load.)
    let o = rata(&[
        "study",
        "--suite",
        suite.to_str().unwrap(),
        "--out",
        dir.join("x").to_str().unwrap(),
        "--drop-robots",
        "1000",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("--drop-robots: must leave a robot, got 1000")
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn resume_refuses_other_row_settings_naming_the_flag_and_samples_must_be_one_or_more() {
    let dir = scratch("resume-settings");
    let suite = generate(&dir, "paper", "1", "5", &[]);
    let out = dir.join("out");
    let study = |extra: &[&str]| {
        let mut args = vec![
            "study",
            "--suite",
            suite.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--methods",
            "greedy",
        ];
        args.extend_from_slice(extra);
        if !extra.contains(&"--samples") {
            args.extend(["--samples", "20"]);
        }
        rata(&args)
    };
    assert!(study(&[]).status.success());
    let before = std::fs::read(out.join("results.csv")).unwrap();
    let study_json = std::fs::read(out.join("study.json")).unwrap();
    for (extra, flag, here, there) in [
        (
            &["--resume", "--samples", "21"][..],
            "--samples",
            "21",
            "20",
        ),
        (
            &["--resume", "--stages", "all"],
            "--stages",
            "\"all\"",
            "\"restarts\"",
        ),
        (
            &["--resume", "--drop-robots", "1"],
            "--drop-robots",
            "1",
            "0",
        ),
        (
            &["--resume", "--max-seconds", "5"],
            "--max-seconds",
            "5.0",
            "60.0",
        ),
    ] {
        let o = study(extra);
        assert_eq!(o.status.code(), Some(2), "{extra:?}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(
            err.contains(&format!("--resume: {flag} is {here} here but {there} in")),
            "{extra:?}: {err}"
        );
        // Nothing touched.
        assert_eq!(std::fs::read(out.join("results.csv")).unwrap(), before);
        assert_eq!(std::fs::read(out.join("study.json")).unwrap(), study_json);
    }
    // The same settings resume (nothing left to run).
    assert!(study(&["--resume"]).status.success());
    assert_eq!(std::fs::read(out.join("results.csv")).unwrap(), before);
    let o = rata(&[
        "study",
        "--suite",
        suite.to_str().unwrap(),
        "--out",
        dir.join("zero").to_str().unwrap(),
        "--samples",
        "0",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("--samples: must be 1 to 1e7, got 0"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

fn study(args: &[&str]) {
    let o = rata(&[&["study"], args].concat());
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

/// Runs the same study whole and as two shards, merges the shards, and returns the whole
/// and merged results.csv.
fn whole_and_merged(dir: &Path, args: &[&str]) -> (String, String) {
    let out = |name: &str| dir.join(name).display().to_string();
    study(&[args, &["--out", &out("whole")]].concat());
    study(&[args, &["--shard", "1/2", "--out", &out("part-1")]].concat());
    study(&[args, &["--shard", "2/2", "--out", &out("part-2")]].concat());
    let parts = format!("{},{}", out("part-1"), out("part-2"));
    study(&["--merge", &parts, "--out", &out("merged")]);
    let read = |name: &str| std::fs::read_to_string(dir.join(name).join("results.csv")).unwrap();
    (read("whole"), read("merged"))
}

/// The attrition study on four `paper`-family instances, two seeds, four levels: every
/// row of every mission, the five methods' curves and the share of tasks short in
/// expectation. Its two shards, merged, are the whole study row for row.
#[test]
fn an_attrition_study_draws_success_against_losses_and_its_shards_merge_into_it() {
    let dir = scratch("attrition");
    let suite = generate(&dir, "paper", "4", "1", &[]);
    let args = [
        "--suite",
        suite.to_str().unwrap(),
        "--attrition",
        "0,0.2,0.4,0.6",
        "--seeds",
        "2",
    ];
    let (whole, merged) = whole_and_merged(&dir, &args);
    assert_eq!(whole, merged);
    let mut reader = csv::Reader::from_reader(whole.as_bytes());
    let rows: Vec<rata_core::study::attrition::AttritionRow> =
        reader.deserialize().map(Result::unwrap).collect();
    assert_eq!(rows.len(), 4 * 2 * 4 * 5);
    let cell = |r: &rata_core::study::attrition::AttritionRow, method: &str| {
        let same = |o: &&rata_core::study::attrition::AttritionRow| {
            o.instance == r.instance && o.seed == r.seed && o.attrition == r.attrition
        };
        let of = rows
            .iter()
            .filter(same)
            .find(|o| o.method == method)
            .unwrap();
        of.min_success.unwrap()
    };
    for r in rows.iter().filter(|r| r.method == "auction") {
        // The repair starts from what nothing done leaves and only improves on it; no
        // allocation beats the exact re-optimum.
        assert!(
            r.min_success.unwrap() >= cell(r, "nothing") - 1e-12,
            "{r:?}"
        );
        assert!(
            r.min_success.unwrap() <= cell(r, "reference") + 1e-12,
            "{r:?}"
        );
        if r.attrition == 0.0 {
            assert_eq!(r.min_success.unwrap(), cell(r, "nothing"), "{r:?}");
        }
    }
    // The curves, as summary.json has them: the auction holds the re-optimum as robots
    // are lost, above the baselines, while more and more tasks are short in expectation.
    let summary: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("merged/summary.json")).unwrap())
            .unwrap();
    let curve = |method: &str, field: &str| -> Vec<String> {
        let groups = summary["groups"].as_array().unwrap();
        let of = groups.iter().filter(|g| g["method"] == method);
        of.map(|g| format!("{:.4}", g[field].as_f64().unwrap()))
            .collect()
    };
    assert_eq!(
        curve("auction", "min_success"),
        ["0.8105", "0.4321", "0.0690", "0.0000"]
    );
    assert_eq!(
        curve("reference", "min_success"),
        curve("auction", "min_success")
    );
    assert_eq!(
        curve("risk-neutral", "min_success"),
        ["0.4342", "0.2744", "0.0645", "0.0000"]
    );
    assert_eq!(
        curve("nothing", "min_success"),
        ["0.8105", "0.1233", "0.0194", "0.0000"]
    );
    assert_eq!(
        curve("auction", "short_in_expectation"),
        ["0.0000", "0.4583", "0.8333", "1.0000"]
    );
    for plot in ["attrition-paper", "attrition-short-paper"] {
        let png = dir.join("merged/plots").join(format!("{plot}.png"));
        assert_eq!(png_size(&png), (1280, 720), "{plot}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// A study of every method, two shards merged: the whole study's rows, but for their wall
/// times; a merge of overlapping parts, or of parts of different studies, is refused.
#[test]
fn a_study_in_shards_merges_into_the_whole_and_a_bad_merge_is_refused() {
    let dir = scratch("shards");
    let suite = generate(&dir, "paper", "3", "2", &[]);
    let args = [
        "--suite",
        suite.to_str().unwrap(),
        "--seeds",
        "2",
        "--methods",
        "auction,exact,greedy,risk-neutral",
        "--samples",
        "200",
    ];
    let (whole, merged) = whole_and_merged(&dir, &args);
    let table = |text: &str| {
        let path = dir.join("table.csv");
        std::fs::write(&path, text).unwrap();
        without_seconds(read_rows(&path))
    };
    assert_eq!(table(&whole), table(&merged));
    assert_eq!(table(&whole).len(), 3 * 2 * 4);
    let out = |name: &str| dir.join(name).display().to_string();
    let refused = |parts: String, expected: &str| {
        let o = rata(&["study", "--merge", &parts, "--out", &out("refused")]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(err.contains(expected), "{expected:?} not in {err:?}");
        assert!(
            !dir.join("refused/results.csv").exists(),
            "nothing half-written"
        );
    };
    refused(
        format!("{},{}", out("part-1"), out("whole")),
        "parts overlap",
    );
    let att = out("attrition");
    study(&[
        "--suite",
        suite.to_str().unwrap(),
        "--attrition",
        "0",
        "--out",
        &att,
    ]);
    refused(
        format!("{},{att}", out("part-1")),
        "has kind \"attrition\" but",
    );
    let _ = std::fs::remove_dir_all(&dir);
}
