//! `rata suite`: every instance of a suite solved by several methods, beside the paper's
//! results where the suite has them, and summarized.

use crate::report::{Against, BeyondReport, SolutionReport};
use crate::swarm::Reached;
use rata_solvers::scenario::{Instance, PaperResults};
use rata_solvers::stats::Summary;
use rata_solvers::{self as solvers, Cancel, Method, Options, SolveError, reference};
use serde::Serialize;
use std::collections::BTreeMap;
use std::time::Instant;

/// Two min successes closer than this count as a tie (the paper's figures come from mvncdf).
pub const TIE: f64 = 1e-6;

/// The paper's methods, as its results name them.
pub const PAPER_METHODS: [&str; 4] = ["risk_adaptive", "risk_averse", "risk_neutral", "random"];

/// One method's outcome on one instance.
#[derive(Debug, Clone, Serialize)]
#[serde(untagged)]
pub enum Entry {
    /// The method's solution.
    Solved(SolutionReport),
    /// exact beyond its budget: the certified bound instead.
    Beyond(BeyondReport),
}

impl Entry {
    /// The solution's min success; NaN where exact was beyond the budget.
    pub fn min_success(&self) -> f64 {
        match self {
            Entry::Solved(s) => s.min_success,
            Entry::Beyond(_) => f64::NAN,
        }
    }
    /// The certified bound's min success, where exact was beyond the budget and the bound
    /// was reached.
    pub fn bound(&self) -> Option<f64> {
        match self {
            Entry::Beyond(BeyondReport {
                against: Some(Against::Bound { bound, .. }),
                ..
            }) => Some(bound.min_success),
            _ => None,
        }
    }
    fn seconds(&self) -> f64 {
        match self {
            Entry::Solved(s) => s.seconds,
            Entry::Beyond(b) => b.seconds,
        }
    }
}

/// One instance: each method's outcome, and the paper's results.
#[derive(Debug, Clone, Serialize)]
pub struct InstanceReport {
    /// The instance's scenario name.
    pub name: String,
    /// Outcome per method name.
    pub methods: BTreeMap<String, Entry>,
    /// The paper's results for this instance, where the suite has them.
    pub paper: Option<PaperResults>,
}

/// A method's min successes over the suite, and its time.
#[derive(Debug, Clone, Serialize)]
pub struct MethodSummary {
    /// Over the instances it solved (exact beyond the budget left out).
    #[serde(flatten)]
    pub min_success: Summary,
    /// Wall time over every instance.
    pub total_seconds: f64,
    /// `total_seconds` over the number of instances.
    pub seconds_per_instance: f64,
}

/// exact against the paper's risk-adaptive result, instance by instance.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Versus {
    /// exact's min success above the paper's by more than `tie_tolerance`.
    pub beats: usize,
    /// Within `tie_tolerance`.
    pub ties: usize,
    /// Below it by more than `tie_tolerance`.
    pub loses: usize,
    /// [`TIE`].
    pub tie_tolerance: f64,
}

/// The summary over the suite.
#[derive(Debug, Clone, Serialize)]
pub struct SuiteSummary {
    /// Per method name.
    pub methods: BTreeMap<String, MethodSummary>,
    /// The paper's min successes per its method name, where every instance has them.
    pub paper: BTreeMap<String, Summary>,
    /// Present where exact ran and the suite has the paper's results.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub exact_vs_paper_risk_adaptive: Option<Versus>,
}

/// `rata suite --json`.
#[derive(Debug, Clone, Serialize)]
pub struct SuiteReport {
    /// Per instance, in the suite's order.
    pub instances: Vec<InstanceReport>,
    /// Over all of them.
    pub summary: SuiteSummary,
}

/// A method that failed on an instance.
#[derive(Debug, thiserror::Error)]
#[error("{instance}: {method}: {source}")]
pub struct SuiteError {
    /// The instance's scenario name.
    pub instance: String,
    /// The method that failed.
    pub method: Method,
    /// Why it gave no allocation.
    pub source: SolveError,
}

/// Solves every instance by every method (`started` is told each instance's index and name
/// before its methods run).
pub fn run(
    instances: &[Instance],
    methods: &[Method],
    options: &Options,
    started: &mut dyn FnMut(usize, &str),
) -> Result<SuiteReport, SuiteError> {
    let mut reports = Vec::with_capacity(instances.len());
    for (k, inst) in instances.iter().enumerate() {
        started(k, &inst.scenario.name);
        let mut entries = BTreeMap::new();
        for &method in methods {
            let entry = solve_one(inst, method, options).map_err(|source| SuiteError {
                instance: inst.scenario.name.clone(),
                method,
                source,
            })?;
            entries.insert(method.name().to_string(), entry);
        }
        reports.push(InstanceReport {
            name: inst.scenario.name.clone(),
            methods: entries,
            paper: inst.paper.clone(),
        });
    }
    let summary = summarize(instances, &reports, methods);
    Ok(SuiteReport {
        instances: reports,
        summary,
    })
}

fn solve_one(inst: &Instance, method: Method, options: &Options) -> Result<Entry, SolveError> {
    let t = Instant::now();
    match solvers::solve(&inst.scenario, method, options) {
        Ok(s) => {
            let seconds = t.elapsed().as_secs_f64();
            Ok(Entry::Solved(SolutionReport::new(
                &inst.scenario,
                method.name(),
                &s,
                seconds,
            )))
        }
        // Beyond exact reach (estimated, or stopped at its deadline): its certified bound in
        // place of the optimum.
        Err(SolveError::OverBudget { .. } | SolveError::PastDeadline { .. })
            if method == Method::Exact =>
        {
            let r = reference::reference(&inst.scenario, options, &Cancel::never());
            // Not even the bound within --reference-seconds: said, not fatal.
            if let Err(e) = &r
                && !matches!(e, SolveError::OutOfTime { .. })
            {
                return Err(e.clone());
            }
            Ok(Entry::Beyond(BeyondReport {
                scenario: inst.scenario.name.clone(),
                method: method.name().into(),
                seconds: t.elapsed().as_secs_f64(),
                reference: Reached::of(&r),
                against: r.ok().map(|r| Against::of(&r, r.min_log_success())),
            }))
        }
        Err(e) => Err(e),
    }
}

/// The paper's min success of one method on one instance.
pub fn paper_min(instance: &Instance, key: &str) -> Option<f64> {
    let p = instance.paper.as_ref()?.get(key)?;
    Some(p.task_success.iter().copied().fold(f64::INFINITY, f64::min))
}

/// The paper's min successes of one method, if every instance has them.
fn paper_column(instances: &[Instance], key: &str) -> Option<Vec<f64>> {
    instances.iter().map(|i| paper_min(i, key)).collect()
}

fn summarize(
    instances: &[Instance],
    reports: &[InstanceReport],
    methods: &[Method],
) -> SuiteSummary {
    let column = |m: Method| -> Vec<f64> {
        reports
            .iter()
            .map(|r| r.methods[m.name()].min_success())
            .collect()
    };
    let n = reports.len().max(1) as f64;
    let methods_summary = methods
        .iter()
        .map(|&m| {
            let total: f64 = reports.iter().map(|r| r.methods[m.name()].seconds()).sum();
            let s = MethodSummary {
                min_success: Summary::of_or_nan(&column(m)),
                total_seconds: total,
                seconds_per_instance: total / n,
            };
            (m.name().to_string(), s)
        })
        .collect();
    let paper = PAPER_METHODS
        .iter()
        .filter_map(|&k| {
            Some((
                k.to_string(),
                Summary::of_or_nan(&paper_column(instances, k)?),
            ))
        })
        .collect();
    let versus = methods
        .contains(&Method::Exact)
        .then(|| paper_column(instances, "risk_adaptive"))
        .flatten()
        .map(|paper| versus(&column(Method::Exact), &paper));
    SuiteSummary {
        methods: methods_summary,
        paper,
        exact_vs_paper_risk_adaptive: versus,
    }
}

fn versus(ours: &[f64], paper: &[f64]) -> Versus {
    let mut v = Versus {
        beats: 0,
        ties: 0,
        loses: 0,
        tie_tolerance: TIE,
    };
    for (o, p) in ours.iter().zip(paper).filter(|(o, _)| !o.is_nan()) {
        if o - p > TIE {
            v.beats += 1;
        } else if p - o > TIE {
            v.loses += 1;
        } else {
            v.ties += 1;
        }
    }
    v
}
