//! The paper reproduced from its own data, and beaten: its reported task successes from its
//! allocations, its emergency-response allocation and Monte Carlo bars, and the exact optimum
//! at least as good as its risk-adaptive result on every one of its 100 instances.

use rata_proto::model::{Assignment, VarianceModel};
use rata_proto::objective::cmp_leximin;
use rata_proto::success::assignment_log_success;
use rata_solvers::montecarlo::simulate;
use rata_solvers::scenario::{self, Instance};
use rata_solvers::{self as solvers, Method, Options, exact};
use rata_tests::scenario_path;
use std::cmp::Ordering;

fn instances() -> Vec<Instance> {
    let v =
        scenario::load_suite(&scenario_path("iros2021-numerical.json")).expect("paper data loads");
    assert_eq!(v.len(), 100);
    v
}

fn solve(i: &Instance, m: Method) -> solvers::Solution {
    solvers::solve(&i.scenario, m, &Options::default()).expect("solves")
}

#[test]
fn paper_allocations_give_its_reported_task_successes() {
    let mut checked = 0;
    for inst in instances() {
        for key in ["risk_adaptive", "risk_averse"] {
            let p = &inst.paper.as_ref().unwrap()[key];
            let x = Assignment::from_rows(p.assignment.as_ref().unwrap()).unwrap();
            x.check(&inst.scenario).unwrap();
            let ours: Vec<f64> = assignment_log_success(&inst.scenario, &x)
                .iter()
                .map(|l| l.exp())
                .collect();
            for (m, (o, r)) in ours.iter().zip(&p.task_success).enumerate() {
                assert!(
                    (o - r).abs() < 1e-6,
                    "{} {key} task {m}: ours {o}, paper {r}",
                    inst.scenario.name
                );
            }
            checked += 1;
        }
    }
    assert_eq!(checked, 200);
}

#[test]
fn exact_is_at_least_the_papers_risk_adaptive_on_every_instance() {
    let mut strictly_better = 0;
    for inst in instances() {
        let p = &inst.paper.as_ref().unwrap()["risk_adaptive"];
        let paper_x = Assignment::from_rows(p.assignment.as_ref().unwrap()).unwrap();
        let exact = solve(&inst, Method::Exact);
        exact.assignment.check(&inst.scenario).unwrap();
        // Optimal under our own scoring of the paper's allocation...
        let paper_ours = assignment_log_success(&inst.scenario, &paper_x);
        assert_ne!(
            cmp_leximin(&exact.task_log_success, &paper_ours),
            Ordering::Less,
            "{}",
            inst.scenario.name
        );
        // ...and at least the paper's reported min success.
        let reported = p.task_success.iter().copied().fold(1.0, f64::min);
        assert!(
            exact.min_success() >= reported - 1e-6,
            "{}: {} < {reported}",
            inst.scenario.name,
            exact.min_success()
        );
        if exact.min_success() > reported + 1e-6 {
            strictly_better += 1;
        }
    }
    // A deterministic computation: 82 of 100 strictly better, the rest tie.
    assert_eq!(strictly_better, 82);
}

#[test]
fn both_exact_routes_give_the_same_leximin_values_on_every_instance() {
    let never = solvers::Cancel::never();
    let mut by_route = [0, 0];
    for inst in instances() {
        let sc = &inst.scenario;
        let dp = exact::by_dynamic_program(sc, &never).unwrap();
        let th = exact::by_thresholds(sc, &never).unwrap();
        let (mut a, mut b) = (
            assignment_log_success(sc, &dp),
            assignment_log_success(sc, &th),
        );
        a.sort_by(f64::total_cmp);
        b.sort_by(f64::total_cmp);
        assert_eq!(a, b, "{}", sc.name);
        by_route[usize::from(exact::route(sc) == exact::Route::Thresholds)] += 1;
    }
    // The estimate sends every paper instance to thresholds (measured faster there too).
    assert_eq!(by_route, [0, 100]);
}

/// Instances 35, 58 and 78 have a task with no positive requirement: an empty coalition
/// meets it with certainty here (the paper's code scored it 0), so the optimum leaves it empty.
#[test]
fn tasks_without_positive_requirement_can_stay_empty() {
    let all = instances();
    for (k, task) in [(35, 2), (58, 0), (78, 1)] {
        let inst = &all[k];
        let exact = solve(inst, Method::Exact);
        let coalition = exact.assignment.coalition(task);
        assert!(
            coalition.iter().all(|&n| n == 0),
            "{}: {coalition:?}",
            inst.scenario.name
        );
        assert_eq!(exact.task_log_success[task], 0.0);
    }
}

#[test]
fn greedy_is_near_the_optimum_on_the_papers_instances() {
    let all = instances();
    let (mut near, mut min_optimal, mut optimal) = (0, 0, 0);
    for inst in &all {
        let (e, g) = (solve(inst, Method::Exact), solve(inst, Method::Greedy));
        assert!(g.min_success() <= e.min_success());
        near += usize::from(g.min_success() >= 0.99 * e.min_success());
        min_optimal += usize::from(g.min_log_success() == e.min_log_success());
        optimal +=
            usize::from(cmp_leximin(&g.task_log_success, &e.task_log_success) == Ordering::Equal);
    }
    // Deterministic: the counts docs/results.md states.
    assert_eq!((near, min_optimal, optimal), (98, 95, 94));
}

#[test]
fn emergency_response_gives_the_papers_allocation() {
    for file in [
        "emergency-response.toml",
        "emergency-response-unit-variance.toml",
    ] {
        for model in [VarianceModel::Independent, VarianceModel::Correlated] {
            let mut inst = scenario::load(&scenario_path(file)).unwrap();
            inst.scenario.variance_model = model;
            let s = solve(&inst, Method::Exact);
            assert_eq!(
                s.assignment.rows(),
                vec![vec![6, 1], vec![0, 8]],
                "{file} {model}"
            );
        }
    }
    assert_eq!(
        scenario::emergency_response(),
        scenario::load(&scenario_path("emergency-response.toml"))
            .unwrap()
            .scenario
    );
}

#[test]
fn monte_carlo_reproduces_the_papers_bars() {
    let sc = scenario::load(&scenario_path("emergency-response-unit-variance.toml"))
        .unwrap()
        .scenario;
    // (allocation, task 1, task 2, both) as the paper's figure shows them.
    let bars = [
        ("risk-adaptive", [[6, 1], [0, 8]], [0.79, 0.77, 0.61]),
        ("risk-neutral", [[5, 3], [1, 6]], [0.79, 0.36, 0.29]),
        ("risk-averse", [[4, 3], [2, 6]], [0.53, 0.53, 0.28]),
    ];
    for (name, rows, want) in bars {
        let x = Assignment::from_rows(&rows.map(|r| r.to_vec())).unwrap();
        let mc = simulate(&sc, &x, 100_000, 7, true);
        let got = [mc.task_rate[0], mc.task_rate[1], mc.all_rate];
        for (g, w) in got.iter().zip(want) {
            assert!(
                (g - w).abs() <= 0.015,
                "{name}: got {got:?}, paper {want:?}"
            );
        }
        for (rate, ci) in got.iter().zip(mc.task_ci95.iter().chain([&mc.all_ci95])) {
            assert!(ci[0] <= *rate && *rate <= ci[1] && ci[1] - ci[0] < 0.01);
        }
    }
}

#[test]
fn monte_carlo_without_clamping_matches_the_analytic_success() {
    // Unclamped independent draws are exactly the Gaussian model.
    let sc = scenario::emergency_response();
    let x = Assignment::from_rows(&[vec![6, 1], vec![0, 8]]).unwrap();
    let analytic: Vec<f64> = assignment_log_success(&sc, &x)
        .iter()
        .map(|l| l.exp())
        .collect();
    let mc = simulate(&sc, &x, 200_000, 3, false);
    for (m, (rate, p)) in mc.task_rate.iter().zip(&analytic).enumerate() {
        assert!((rate - p).abs() < 0.005, "task {m}: {rate} vs {p}");
    }
}

#[test]
fn greedy_from_restarts_reaches_the_optimum_on_all_of_the_papers_instances() {
    let all = instances();
    let (mut min_optimal, mut optimal) = (0, 0);
    for inst in &all {
        let (e, g) = (
            solve(inst, Method::Exact),
            solve(inst, Method::GreedyRestarts),
        );
        assert!(g.min_success() <= e.min_success());
        min_optimal += usize::from(g.min_log_success() == e.min_log_success());
        optimal +=
            usize::from(cmp_leximin(&g.task_log_success, &e.task_log_success) == Ordering::Equal);
    }
    // Restarts stop once the min success is certified within 1e-4 of the bound: its value is
    // the optimum's on all 100, the whole leximin vector on 99.
    assert_eq!((min_optimal, optimal), (100, 99));
}

#[test]
fn the_built_in_emergency_response_is_the_scenario_file() {
    // The protocol core holds the paper's scenario as data; the file is its copy.
    let file = scenario::load(&scenario_path("emergency-response.toml")).unwrap();
    assert_eq!(file.scenario, scenario::emergency_response());
}
