//! Solvers against brute-force enumeration on small random scenarios.

use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use rata_proto::model::{Assignment, Scenario, Species, Task, VarianceModel};
use rata_proto::objective::cmp_leximin;
use rata_proto::success::assignment_log_success;
use rata_solvers::{self as solvers, Method, Options, SolveError, baselines, bound, exact};
use std::cmp::Ordering;

fn random_scenario(rng: &mut StdRng, model: VarianceModel) -> Scenario {
    let (s, u, m) = (
        rng.random_range(1..=3),
        rng.random_range(1..=3),
        rng.random_range(1..=3),
    );
    let species = (0..s)
        .map(|k| Species {
            name: format!("s{k}"),
            count: rng.random_range(0..=4),
            mean: (0..u).map(|_| rng.random_range(0.0..3.0)).collect(),
            // Some zero variances: degenerate aggregates must be handled exactly too.
            variance: (0..u)
                .map(|_| {
                    if rng.random_bool(0.1) {
                        0.0
                    } else {
                        rng.random_range(0.0..2.0)
                    }
                })
                .collect(),
        })
        .collect();
    let tasks = (0..m)
        .map(|k| Task {
            name: format!("t{k}"),
            requirement: (0..u)
                .map(|_| match rng.random_range(0..4) {
                    0 => None,
                    1 => Some(0.0),
                    _ => Some(rng.random_range(0.0..8.0)),
                })
                .collect(),
        })
        .collect();
    Scenario {
        name: "random".into(),
        traits: (0..u).map(|k| format!("u{k}")).collect(),
        variance_model: model,
        species,
        tasks,
    }
}

/// Every assignment of the scenario: each species' count split over the tasks and "unassigned".
fn all_assignments(sc: &Scenario) -> Vec<Assignment> {
    let (m, s) = (sc.num_tasks(), sc.num_species());
    let mut out = vec![Assignment::empty(m, s)];
    for k in 0..s {
        let mut next = Vec::new();
        for x in &out {
            let mut split = vec![0u32; m];
            loop {
                if split.iter().sum::<u32>() <= sc.species[k].count {
                    let mut y = x.clone();
                    for (t, &n) in split.iter().enumerate() {
                        y.set(t, k, n);
                    }
                    next.push(y);
                }
                let mut i = 0;
                while i < m {
                    split[i] += 1;
                    if split[i] <= sc.species[k].count {
                        break;
                    }
                    split[i] = 0;
                    i += 1;
                }
                if i == m {
                    break;
                }
            }
        }
        out = next;
    }
    out
}

#[test]
fn exact_and_baselines_equal_brute_force() {
    let mut rng = StdRng::seed_from_u64(2021);
    let mut cases = 0;
    for model in [VarianceModel::Independent, VarianceModel::Correlated] {
        for _ in 0..200 {
            let sc = random_scenario(&mut rng, model);
            let all = all_assignments(&sc);
            let best = all
                .iter()
                .map(|x| assignment_log_success(&sc, x))
                .max_by(|a, b| cmp_leximin(a, b))
                .unwrap();
            let exact = solvers::solve(&sc, Method::Exact, &Options::default()).unwrap();
            exact.assignment.check(&sc).unwrap();
            assert_eq!(
                cmp_leximin(&exact.task_log_success, &best),
                Ordering::Equal,
                "{sc:?}"
            );
            // Both exact routes, whichever `exact` picked here.
            let never = rata_solvers::Cancel::never();
            for x in [
                exact::by_dynamic_program(&sc, &never).unwrap(),
                exact::by_thresholds(&sc, &never).unwrap(),
            ] {
                x.check(&sc).unwrap();
                let got = assignment_log_success(&sc, &x);
                assert_eq!(cmp_leximin(&got, &best), Ordering::Equal, "{sc:?}");
            }

            for lambda in [0.0, 0.3] {
                let brute = all
                    .iter()
                    .map(|x| baselines::cost(&sc, x, lambda))
                    .fold(f64::INFINITY, f64::min);
                let x =
                    baselines::risk_averse(&sc, lambda, &rata_solvers::Cancel::never()).unwrap();
                x.check(&sc).unwrap();
                let got = baselines::cost(&sc, &x, lambda);
                assert!(
                    got <= brute + 1e-9 * (1.0 + brute),
                    "lambda {lambda}: {got} > {brute} on {sc:?}"
                );
            }
            cases += 1;
        }
    }
    assert_eq!(cases, 400);
}

/// Larger than brute force reaches: 2-4 species of up to 14 robots, up to 5 tasks.
fn medium_scenario(rng: &mut StdRng, model: VarianceModel) -> Scenario {
    let mut sc = random_scenario(rng, model);
    let u = sc.num_traits();
    sc.species = (0..rng.random_range(2..=4))
        .map(|k| Species {
            name: format!("s{k}"),
            count: rng.random_range(1..=14),
            mean: (0..u).map(|_| rng.random_range(0.0..3.0)).collect(),
            variance: (0..u).map(|_| rng.random_range(0.0..2.0)).collect(),
        })
        .collect();
    let capacity: Vec<f64> = (0..u)
        .map(|j| sc.species.iter().map(|s| s.count as f64 * s.mean[j]).sum())
        .collect();
    let m = rng.random_range(2..=5);
    sc.tasks = (0..m)
        .map(|k| Task {
            name: format!("t{k}"),
            // Around a fair share of the capacity: some tasks covered, some short.
            requirement: capacity
                .iter()
                .map(|c| Some(rng.random_range(0.3..1.6) * c / m as f64))
                .collect(),
        })
        .collect();
    sc
}

#[test]
fn thresholds_equal_the_dynamic_program_on_medium_instances() {
    let mut rng = StdRng::seed_from_u64(8);
    let never = rata_solvers::Cancel::never();
    let (mut cases, mut ties_broken_differently) = (0, 0);
    let (mut within, mut worst) = ([0; 3], 1.0f64);
    for model in [VarianceModel::Independent, VarianceModel::Correlated] {
        for _ in 0..200 {
            let sc = medium_scenario(&mut rng, model);
            let dp = exact::by_dynamic_program(&sc, &never).unwrap();
            let th = exact::by_thresholds(&sc, &never).unwrap();
            th.check(&sc).unwrap();
            let (a, b) = (
                assignment_log_success(&sc, &dp),
                assignment_log_success(&sc, &th),
            );
            // The same leximin values, bit for bit (both compute them the same way).
            let (mut a, mut b) = (a.clone(), b.clone());
            a.sort_by(f64::total_cmp);
            b.sort_by(f64::total_cmp);
            assert_eq!(a, b, "{sc:?}");
            ties_broken_differently += usize::from(dp != th);
            // The certified bound is never below the optimum, and how close it comes.
            let optimum = a[0];
            let reached = solvers::greedy::reached(&sc);
            let b = bound::certify(&sc, reached, &never).min_log_success;
            assert!(b >= optimum, "bound {b} < optimum {optimum}: {sc:?}");
            let ratio = if optimum == f64::NEG_INFINITY {
                1.0
            } else {
                (optimum - b).exp()
            };
            within[usize::from(ratio >= 0.999) + usize::from(ratio >= 0.99)] += 1;
            worst = worst.min(ratio);
            cases += 1;
        }
    }
    assert_eq!(cases, 400);
    // Deterministic: the bound's tightness on these. Prices alone leave an integrality gap
    // (399 within 1%, 396 within 0.1%, the worst 0.98478); the branch over species-to-task
    // counts closes it to `BRANCH_GAP` on every one (docs/design/references.md).
    assert_eq!(
        (within[1] + within[2], within[2]),
        (400, 400),
        "worst {worst}"
    );
    assert!(
        (worst - (-bound::BRANCH_GAP).exp()).abs() < 1e-12,
        "{worst}"
    );
    // Both routes even break the ties alike on all of these.
    assert_eq!(ties_broken_differently, 0);
}

#[test]
fn greedy_and_relaxed_give_valid_assignments_no_better_than_exact() {
    let mut rng = StdRng::seed_from_u64(7);
    for model in [VarianceModel::Independent, VarianceModel::Correlated] {
        for _ in 0..60 {
            let sc = random_scenario(&mut rng, model);
            let exact = solvers::solve(&sc, Method::Exact, &Options::default()).unwrap();
            for method in [
                Method::Greedy,
                Method::GreedyGrowth,
                Method::GreedyMoves,
                Method::Relaxed,
                Method::Random,
            ] {
                let s = solvers::solve(
                    &sc,
                    method,
                    &Options {
                        starts: 4,
                        ..Options::default()
                    },
                )
                .unwrap();
                s.assignment.check(&sc).unwrap();
                assert_ne!(
                    cmp_leximin(&s.task_log_success, &exact.task_log_success),
                    Ordering::Greater,
                    "{method}"
                );
            }
        }
    }
}

#[test]
fn random_sends_every_robot_and_follows_its_seed() {
    let sc = rata_solvers::scenario::emergency_response();
    let a = baselines::random(&sc, 11);
    assert_eq!(a, baselines::random(&sc, 11));
    assert_eq!((a.used(0), a.used(1)), (6, 9));
    let differ = (0..20).any(|s| baselines::random(&sc, s) != a);
    assert!(differ);
}

#[test]
fn every_solver_refuses_what_its_budget_cannot_pay_for_with_the_estimate() {
    use rata_solvers::cost::Budget;
    let mut sc = rata_solvers::scenario::emergency_response();
    for s in &mut sc.species {
        s.count = 10_000;
    }
    // 1e8 robot-count vectors: 5.6 GB of tables for the exact dynamic program.
    match solvers::solve(&sc, Method::Exact, &Options::default()) {
        Err(SolveError::OverBudget { method, cost, .. }) => {
            assert_eq!(method, Method::Exact);
            assert!(cost.bytes > Budget::default().bytes, "{cost:?}");
        }
        other => panic!("expected OverBudget, got {other:?}"),
    }
    // Every method, with a budget too small for any of them.
    let tight = Options {
        budget: Budget {
            seconds: 1e-9,
            bytes: 1.0,
        },
        ..Options::default()
    };
    for method in Method::ALL {
        let e = solvers::solve(
            &rata_solvers::scenario::emergency_response(),
            method,
            &tight,
        )
        .unwrap_err();
        assert!(
            matches!(e, SolveError::OverBudget { .. }),
            "{method}: {e:?}"
        );
        assert!(e.to_string().contains("beyond the budget of"), "{e}");
    }
    // The command: exit 1 and the estimate.
    let path = rata_tests::scenario_path("swarm-500x5x3.toml");
    let out = rata_tests::rata(&[
        "solve",
        "--scenario",
        path.to_str().unwrap(),
        "--method",
        "exact",
    ]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("exact is estimated to take"), "{err}");
    assert!(
        err.contains("beyond the budget of 60.0 s and 4.3 GB (--max-seconds, --max-memory-gb)"),
        "{err}"
    );
    let est = rata_tests::rata_json(&[
        "solve",
        "--scenario",
        path.to_str().unwrap(),
        "--method",
        "exact",
        "--estimate",
        "--json",
    ]);
    assert!(est["seconds"].as_f64().unwrap() > 60.0);
}

/// Restarts against one local search and the optimum on two hard families (100 instances
/// each, seed 1): never worse than one search, and at 0.99 of the optimum's success (or
/// better) on the counts docs/design/restarts.md states.
#[test]
fn restarts_close_most_of_greedys_gap_on_hard_families() {
    use rata_solvers::generate::{Family, instance};
    for (family, counts) in [(Family::Desperate, (23, 100)), (Family::Tight, (95, 100))] {
        let (mut one, mut restarts) = (0, 0);
        for i in 0..100 {
            let sc = instance(family, 1, i, 0);
            let solve = |m| solvers::solve(&sc, m, &Options::default()).unwrap();
            let (e, g, r) = (
                solve(Method::Exact),
                solve(Method::Greedy),
                solve(Method::GreedyRestarts),
            );
            assert_ne!(
                cmp_leximin(&r.task_log_success, &g.task_log_success),
                Ordering::Less,
                "{}",
                sc.name
            );
            assert!(r.min_log_success() <= e.min_log_success(), "{}", sc.name);
            let near = |s: &solvers::Solution| s.min_success() >= 0.99 * e.min_success();
            one += usize::from(near(&g));
            restarts += usize::from(near(&r));
        }
        assert_eq!((one, restarts), counts, "{family}");
    }
}

/// The bound and what it certifies, from greedy-restarts' allocation: never below any
/// allocation a method finds, and its own allocation fits the counts and reaches what the
/// bound says.
fn certify_at_scale(sc: &Scenario) -> (f64, f64) {
    let never = solvers::Cancel::never();
    let restarts = solvers::solve(sc, Method::GreedyRestarts, &Options::default()).unwrap();
    let (b, own) = bound::certify_and_allocate(sc, restarts.min_log_success(), &never);
    let mut found = vec![restarts.min_log_success()];
    for method in [Method::Greedy, Method::GreedyGrowth, Method::Random] {
        found.push(
            solvers::solve(sc, method, &Options::default())
                .unwrap()
                .min_log_success(),
        );
    }
    if let Some(own) = &own {
        own.assignment.check(sc).unwrap();
        assert_eq!(own.min_log_success(), b.reached);
        found.push(own.min_log_success());
    }
    for f in found {
        assert!(
            b.min_log_success >= f,
            "bound {} below {f}",
            b.min_log_success
        );
    }
    (b.min_log_success, b.reached)
}

#[test]
fn the_bound_certifies_swarms_to_a_twentieth_of_a_percent() {
    use rata_solvers::generate::{Family, instance};
    // Where exact runs (100 robots of 4 species, both models): the optimum, within 0.05%.
    for k in 0..4 {
        let sc = instance(Family::Swarm, 1, k, 100);
        let optimum = solvers::solve(&sc, Method::Exact, &Options::default())
            .unwrap()
            .min_log_success();
        let (b, reached) = certify_at_scale(&sc);
        assert!(
            b >= optimum && reached <= optimum,
            "{reached} <= {optimum} <= {b}"
        );
        assert!(
            b - optimum <= bound::BRANCH_GAP + 1e-12,
            "instance {k}: bound {b}, optimum {optimum}"
        );
    }
    // Beyond it: the certificate (the bound's allocation over the bound) at 500 robots of 4
    // species and 1002 contested ones, both models.
    let sc = rata_solvers::scenario::load(&rata_tests::scenario_path("swarm-500x5x3.toml"))
        .unwrap()
        .scenario;
    // 250 robots, instance 0: prices alone certified 0.9954 there (the integrality gap).
    let mut scale = vec![
        sc,
        instance(Family::Swarm, 1, 0, 250),
        instance(Family::Swarm, 1, 1, 500),
    ];
    scale.extend((0..2).map(|k| instance(Family::Contested, 1, k, 1002)));
    for sc in &scale {
        let (b, reached) = certify_at_scale(sc);
        assert!(
            b - reached <= bound::BRANCH_GAP + 1e-12,
            "{}: {reached} .. {b}",
            sc.name
        );
    }
}

#[test]
fn the_bound_stops_at_its_deadline_on_a_huge_scenario() {
    // 64 species, traits and tasks: one bisection step prices 64 tasks over 64 species,
    // minutes of branch and bound if the searches did not look at the deadline.
    let mut rng = StdRng::seed_from_u64(64);
    let mut sc = Scenario {
        name: "huge".into(),
        traits: (0..64).map(|u| format!("u{u}")).collect(),
        variance_model: VarianceModel::Independent,
        species: Vec::new(),
        tasks: Vec::new(),
    };
    sc.species = (0..64)
        .map(|s| Species {
            name: format!("s{s}"),
            count: 3,
            mean: (0..64).map(|_| rng.random_range(0.0..2.0)).collect(),
            variance: (0..64).map(|_| rng.random_range(0.0..1.0)).collect(),
        })
        .collect();
    sc.tasks = (0..64)
        .map(|m| Task {
            name: format!("t{m}"),
            requirement: (0..64).map(|_| Some(rng.random_range(0.0..4.0))).collect(),
        })
        .collect();
    let flag = std::sync::atomic::AtomicBool::new(false);
    let cancel = solvers::Cancel::on(&flag).within(std::time::Duration::from_secs(1));
    let start = std::time::Instant::now();
    let b = bound::certify(&sc, f64::NEG_INFINITY, &cancel);
    // A generous margin over the second: a branch-and-bound search checks every 256 boxes.
    assert!(
        start.elapsed().as_secs_f64() < 10.0,
        "{:?}",
        start.elapsed()
    );
    assert!(cancel.timed_out() && !cancel.interrupted(), "{b:?}");
}

/// Runs this long or longer are the ones a budget is about.
const LONG_S: f64 = 0.01;

/// Per method, the most its time estimate is off from the recorded runs (the larger of
/// measured / estimated and its inverse): on runs of `LONG_S` or more every method is
/// within 2x (worst 1.92x, greedy on swarm-2000x5x3); on shorter ones (tens of microseconds
/// to a few milliseconds, where the fixed costs the estimates carry for larger runs
/// dominate) as recorded, rounded up. Memory (peak RSS against the estimate) is within 1.3x
/// on every run.
const TIME_MISS: [(&str, f64, f64); 7] = [
    ("exact", 2.0, 1.8),
    ("greedy", 2.0, 2.2),
    ("greedy-restarts", 2.0, 5.2),
    ("relaxed", 2.0, 5.3),
    ("risk-neutral", 2.0, 31.0),
    ("risk-averse", 2.0, 25.0),
    ("random", 2.0, 3.7),
];

/// exact's estimate of the scenario at `path` (seconds, bytes), from `rata solve --estimate`
/// on the portable kernel and 2 cores, as the recorded runs had.
fn exact_estimate(path: &std::path::Path, cores: usize) -> (f64, f64) {
    let mut cmd = if cores > 2 {
        let mut c = std::process::Command::new("taskset");
        c.args(["-c", "0,1"]).arg(rata_tests::bin("rata"));
        c
    } else {
        std::process::Command::new(rata_tests::bin("rata"))
    };
    let out = cmd
        .env("RATA_PORTABLE_KERNELS", "1")
        .args([
            "solve",
            "--scenario",
            path.to_str().unwrap(),
            "--estimate",
            "--json",
        ])
        .output()
        .unwrap();
    let est = rata_tests::success_json(&out, "rata solve --estimate");
    (
        est["seconds"].as_f64().unwrap(),
        est["bytes"].as_f64().unwrap(),
    )
}

#[test]
fn the_estimates_hold_against_the_recorded_runs() {
    // docs/bench/2026-12-21-calibration: every method on the paper's 100 instances and on
    // the repository's swarm and many-species scenarios, measured on a host without AVX-512 (so exact's
    // estimates are taken on the portable min-plus kernel too).
    let repo = rata_tests::repo();
    let dir = rata_tests::temp_dir("calibration");
    let suite: serde_json::Value = serde_json::from_slice(
        &std::fs::read(repo.join("scenarios/iros2021-numerical.json")).unwrap(),
    )
    .unwrap();
    let file_of = |instance: &str| -> Option<std::path::PathBuf> {
        for ext in ["toml", "json"] {
            let file = repo.join("scenarios").join(format!("{instance}.{ext}"));
            if file.exists() {
                return Some(file);
            }
        }
        let one = suite["instances"]
            .as_array()?
            .iter()
            .find(|i| i["name"] == instance)?;
        let path = dir.join(format!("{instance}.json"));
        // Written once: every method's row of the instance reads the same file.
        if !path.exists() {
            let mut one = one.clone();
            one.as_object_mut().unwrap().remove("paper");
            std::fs::write(&path, one.to_string()).unwrap();
        }
        Some(path)
    };
    let mut worst: std::collections::BTreeMap<String, (f64, f64)> = Default::default();
    let mut checked = 0;
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    assert!(
        cores >= 2,
        "the recorded runs had 2 cores; this machine has {cores}"
    );
    for csv in ["paper.csv", "swarm.csv"] {
        let text =
            std::fs::read_to_string(repo.join("docs/bench/2026-12-21-calibration").join(csv))
                .unwrap();
        for line in text.lines().skip(1) {
            let f: Vec<&str> = line.split(',').collect();
            let Some(path) = file_of(f[0]) else { continue };
            let (method, measured_s, peak) = (f[2], f[4].parse::<f64>().unwrap(), f[6]);
            let (seconds, bytes) = if method == "exact" {
                exact_estimate(&path, cores)
            } else {
                // The other methods' estimates depend on neither the kernel nor the cores.
                let sc = rata_solvers::scenario::load(&path).unwrap().scenario;
                let c = solvers::cost::estimate(&sc, method.parse().unwrap(), &Options::default());
                (c.seconds, c.bytes)
            };
            let miss = |a: f64, b: f64| (a / b).max(b / a);
            let time = miss(measured_s, seconds);
            let memory = miss(peak.parse().unwrap(), bytes);
            assert!(
                memory <= 1.3,
                "{} {method}: memory off by {memory:.2}x",
                f[0]
            );
            let w = worst.entry(method.to_string()).or_insert((0.0, 0.0));
            if measured_s >= LONG_S {
                w.0 = f64::max(w.0, time);
            } else {
                w.1 = f64::max(w.1, time);
            }
            checked += 1;
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
    assert_eq!(checked, 758);
    for (method, long, short) in TIME_MISS {
        let (l, s) = worst[method];
        assert!(
            l <= long,
            "{method}: long runs' time off by {l:.2}x, more than {long}"
        );
        assert!(
            s <= short,
            "{method}: short runs' time off by {s:.2}x, more than {short}"
        );
    }
}

/// docs/bench/2026-12-23-estimates: exact on families no cost model was fitted on: `uneven`
/// (3 species of uneven size, 4 traits, 4-6 tasks, wide variances, a third of the
/// requirements 0) at 250, 500 and 1000 robots, and `wide` and `generalist` (4-6 species,
/// 6-10 tasks) at 40. Each instance is drawn again from its name and robots; exact's
/// estimate is within 2x of the recorded time and 1.3x of the memory.
#[test]
fn the_exact_estimate_holds_on_families_it_was_not_calibrated_on() {
    use rata_solvers::generate;
    let repo = rata_tests::repo();
    let dir = rata_tests::temp_dir("held-out-estimates");
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    assert!(
        cores >= 2,
        "the recorded runs had 2 cores; this machine has {cores}"
    );
    let mut seen = std::collections::BTreeSet::new();
    for csv in ["uneven.csv", "wide-generalist-40.csv"] {
        let path = repo.join("docs/bench/2026-12-23-estimates").join(csv);
        for line in std::fs::read_to_string(path).unwrap().lines().skip(1) {
            let f: Vec<&str> = line.split(',').collect();
            let (name, robots) = (f[0], f[1].parse::<u32>().unwrap());
            let parts: Vec<&str> = name.rsplitn(3, '-').collect();
            let (index, seed, family) = (parts[0], parts[1], parts[2]);
            let family: generate::Family = family.parse().unwrap();
            let (seed, index) = (seed.parse().unwrap(), index.parse().unwrap());
            let sc = generate::instance(family, seed, index, robots);
            assert_eq!((sc.name.as_str(), sc.num_robots() as u32), (name, robots));
            let path = dir.join(format!("{name}-{robots}.json"));
            std::fs::write(&path, rata_solvers::scenario::to_json(&sc).to_string()).unwrap();
            let (seconds, bytes) = exact_estimate(&path, cores);
            let (measured, peak) = (f[4].parse::<f64>().unwrap(), f[6].parse::<f64>().unwrap());
            let time = (measured / seconds).max(seconds / measured);
            let memory = (peak / bytes).max(bytes / peak);
            assert!(time <= 2.0, "{name} ({robots}): time off by {time:.2}x");
            assert!(
                memory <= 1.3,
                "{name} ({robots}): memory off by {memory:.2}x"
            );
            seen.insert(format!("{family} {robots}"));
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
    let seen: Vec<String> = seen.into_iter().collect();
    assert_eq!(
        seen,
        [
            "generalist 40",
            "uneven 1000",
            "uneven 250",
            "uneven 500",
            "wide 40"
        ]
    );
}

#[test]
fn the_solve_scenario_example_prints_each_method_against_the_optimum() {
    let path = rata_tests::repo().join("scenarios/emergency-response.toml");
    let out = rata_tests::run_example("solve_scenario", &[path.as_os_str()]);
    let lines = [
        "emergency-response: 15 robots of 2 species, 2 tasks",
        "          exact: min success 0.8394 (1.0000 of the optimum's), tasks x species [[6, 1], [0, 8]]",
        " auction's twin: min success 0.8394 (1.0000 of the optimum's), tasks x species [[6, 1], [0, 8]]",
        "   risk-neutral: min success 0.7130 (0.8495 of the optimum's), tasks x species [[6, 0], [0, 9]]",
        "    risk-averse: min success 0.4980 (0.5933 of the optimum's), tasks x species [[5, 1], [0, 7]]",
    ];
    assert_eq!(out, lines.join("\n") + "\n");
}

#[test]
fn the_solvers_depend_on_no_transport_and_no_driver() {
    let deps = rata_tests::dependencies("shared/solvers");
    for name in [
        "rata-core",
        "iceoryx2",
        "zenoh",
        "crossbeam",
        "libc",
        "memmap2",
    ] {
        assert!(
            !deps.iter().any(|d| d.starts_with(name)),
            "rata-solvers depends on {name}"
        );
    }
    assert!(deps.iter().any(|d| d == "rata-proto"), "{deps:?}");
}

#[test]
fn the_solvers_start_no_process_and_open_no_socket() {
    let src = rata_tests::repo().join("shared/solvers/src");
    let files = rata_tests::rust_files(&src);
    assert!(files.len() >= 20, "{files:?}");
    for file in &files {
        let text = std::fs::read_to_string(file).unwrap();
        let code = text.split("#[cfg(test)]").next().unwrap();
        for (n, line) in code.lines().enumerate() {
            let line = line.split("//").next().unwrap();
            for forbidden in ["std::process", "std::net", "rata_core"] {
                assert!(
                    !line.contains(forbidden),
                    "{}:{}: {forbidden}",
                    file.display(),
                    n + 1
                );
            }
        }
    }
}

#[test]
fn no_crate_re_exports_another() {
    for lib in [
        "shared/proto/src/lib.rs",
        "shared/solvers/src/lib.rs",
        "shared/src/lib.rs",
    ] {
        let text = std::fs::read_to_string(rata_tests::repo().join(lib)).unwrap();
        let re_exports: Vec<&str> = text
            .lines()
            .filter(|l| l.trim_start().starts_with("pub use rata_"))
            .collect();
        assert!(re_exports.is_empty(), "{lib}: {re_exports:?}");
    }
}
