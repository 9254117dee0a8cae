//! The attrition study: the paper's thesis drawn as a curve. Each cell is one instance
//! under one seed, a fraction of its robots killed at once in a live mission (robots as
//! threads), the swarm's repair beside the re-optimum, the baselines re-solved and the
//! allocation nothing was done to. At each level, the share of tasks the repaired
//! allocation leaves short in expectation says how desperate the times are.

use crate::mission::report::{MissionReport, Referencing, Row};
use crate::mission::{self, Plan};
use crate::swarm::{self, SwarmConfig, TransportKind};
use rata_proto::bidding::Stages;
use rata_proto::model::{Assignment, Scenario};
use rata_solvers::scenario::Instance;
use serde::{Deserialize, Serialize};
use std::sync::atomic::AtomicBool;

/// The largest fraction of a swarm a level may kill.
pub const MAX_LEVEL: f64 = 0.9;

/// One cell: instance index, seed, attrition level.
pub type Cell = (usize, u64, f64);

/// One row of an attrition study's `results.csv`: one method's allocation after one loss.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AttritionRow {
    /// The instance's name.
    pub instance: String,
    /// Its family.
    pub family: String,
    /// The seed (the robots' traits, and which robots are lost).
    pub seed: u64,
    /// The fraction of the swarm killed.
    pub attrition: f64,
    /// Robots left.
    pub robots: usize,
    /// `auction` (the live swarm's repair), `reference` (the exact re-optimum, or its
    /// certified bound), `risk-neutral`, `risk-averse` (re-solved centrally) or `nothing`
    /// (the old allocation, the lost robots gone).
    pub method: String,
    /// min_m P_m (0 where a task is certain to fail; empty where the method was past its
    /// budget).
    pub min_success: Option<f64>,
    /// `optimum` or `bound` on the reference's row.
    pub reached: Option<String>,
    /// The auction's min success over the reference's (on the auction's row).
    pub ratio_to_reference: Option<f64>,
    /// Share of the tasks the repaired allocation leaves short in expectation (some
    /// trait's expected aggregate below its requirement), on the auction's row.
    pub short_in_expectation: Option<f64>,
}

impl AttritionRow {
    /// What identifies a row: instance, seed, level (bits), method.
    pub fn key(&self) -> (String, u64, u64, String) {
        let level = self.attrition.to_bits();
        (self.instance.clone(), self.seed, level, self.method.clone())
    }
}

/// `--attrition`'s levels: each at least 0 and at most `MAX_LEVEL`, in order, no repeats.
pub fn check_levels(levels: &[f64]) -> Result<(), String> {
    if levels.is_empty() {
        return Err("--attrition: name at least one level".into());
    }
    if let Some(bad) = levels
        .iter()
        .find(|l| !(l.is_finite() && **l >= 0.0 && **l <= MAX_LEVEL))
    {
        return Err(format!(
            "--attrition: each level must be from 0 to {MAX_LEVEL}, got {bad}"
        ));
    }
    if levels.windows(2).any(|w| w[0] >= w[1]) {
        return Err(format!(
            "--attrition: levels must ascend, without repeats, got {levels:?}"
        ));
    }
    Ok(())
}

/// Every cell of `instances` x `seeds` x `levels`, in that order.
pub fn cells(instances: usize, seeds: &[u64], levels: &[f64]) -> Vec<Cell> {
    let mut out = Vec::new();
    for i in 0..instances {
        for &seed in seeds {
            out.extend(levels.iter().map(|&l| (i, seed, l)));
        }
    }
    out
}

/// How every cell runs.
#[derive(Debug, Clone)]
pub struct AttritionSettings {
    /// Seconds each situation's references may take.
    pub reference_seconds: f64,
    /// The auction's stages.
    pub stages: Stages,
}

/// The mission of a cell: `level` of the swarm killed at once (none at 0).
fn cell_plan(sc: &Scenario, seed: u64, level: f64) -> Result<Plan, String> {
    let robots = swarm::species_of(sc).len();
    // A level that loses no robot (0, or a tiny swarm) is the first allocation alone.
    if (level * robots as f64).round() < 1.0 {
        return Ok(Plan {
            name: format!("no loss of {}", sc.name),
            scenario: sc.clone(),
            seed,
            steps: Vec::new(),
            robots: swarm::species_of(sc),
        });
    }
    mission::attrition(sc, seed, level, 1).map_err(|e| format!("{}: {e}", sc.name))
}

/// Runs one cell: the mission on robots as threads, its references, and the rows.
pub fn run_cell(
    instance: &Instance,
    (seed, level): (u64, f64),
    settings: &AttritionSettings,
    interrupted: &AtomicBool,
) -> Result<Vec<AttritionRow>, String> {
    let sc = &instance.scenario;
    let plan = cell_plan(sc, seed, level)?;
    let mut config = SwarmConfig::new(sc.clone(), rand::random());
    config.transport = TransportKind::Channels;
    config.seed = seed;
    config.with_optimum = false;
    config.stages = settings.stages;
    config.reference_seconds = settings.reference_seconds;
    // Only the last row is read: the start's references only where it is the last.
    let start = plan.steps.is_empty();
    let (report, director) = swarm::mission::run(&config, plan, interrupted, &mut |_| {})
        .map_err(|e| format!("{}: mission: {e}", sc.name))?;
    let refs = Referencing {
        seconds: settings.reference_seconds,
        interrupted,
        start,
    };
    let m = mission::report::build(&config, report, &director, &refs);
    if !m.complete {
        return Err(format!("{}: the mission did not play to its end", sc.name));
    }
    Ok(rows_of(instance, (seed, level), &m))
}

fn rows_of(instance: &Instance, (seed, level): (u64, f64), m: &MissionReport) -> Vec<AttritionRow> {
    let last: &Row = m.events.last().unwrap_or(&m.start);
    let p = |l: Option<f64>| l.map(f64::exp);
    let row = |method: &str, min_success: Option<f64>| AttritionRow {
        instance: instance.scenario.name.clone(),
        family: instance.family.clone().unwrap_or_default(),
        seed,
        attrition: level,
        robots: last.robots,
        method: method.into(),
        min_success,
        reached: None,
        ratio_to_reference: None,
        short_in_expectation: None,
    };
    let reference = last.checked.reference.as_ref();
    // At the start nothing was lost: nothing done is the first allocation.
    let nothing = match last.index {
        Some(_) => last.damaged_min_log_success,
        None => last.min_log_success,
    };
    vec![
        AttritionRow {
            ratio_to_reference: last.checked.ratio,
            short_in_expectation: short_share(&instance.scenario, &m.swarm.assignment),
            ..row("auction", p(last.min_log_success))
        },
        AttritionRow {
            reached: reference.map(|r| format!("{:?}", r.reached).to_lowercase()),
            ..row("reference", p(reference.map(|r| r.min_log_success)))
        },
        row("risk-neutral", p(last.checked.risk_neutral_min_log_success)),
        row("risk-averse", p(last.checked.risk_averse_min_log_success)),
        row("nothing", p(nothing)),
    ]
    .into_iter()
    // ln minus infinity is null in the report: certain failure, min success 0.
    .map(|mut r| {
        if r.method == "auction" || r.method == "nothing" {
            r.min_success = r.min_success.or(Some(0.0));
        }
        r
    })
    .collect()
}

/// The share of tasks whose expected aggregate falls short of a requirement under the
/// allocation `x` (the species' means; their counts do not enter).
fn short_share(sc: &Scenario, x: &Assignment) -> Option<f64> {
    if x.num_tasks() != sc.num_tasks() || x.num_species() != sc.species.len() {
        return None;
    }
    let short = sc.tasks.iter().enumerate().filter(|(m, task)| {
        task.requirement.iter().enumerate().any(|(u, req)| {
            let mean: f64 = (0..sc.species.len())
                .map(|s| x.get(*m, s) as f64 * sc.species[s].mean[u])
                .sum();
            req.is_some_and(|r| mean < r)
        })
    });
    Some(short.count() as f64 / sc.num_tasks().max(1) as f64)
}

/// The methods, in the order summaries and plots list them.
pub const METHODS: [&str; 5] = [
    "auction",
    "reference",
    "risk-neutral",
    "risk-averse",
    "nothing",
];

/// Per family, level and method: the mean min success over the cells where every method
/// has one (a reference or baseline past its budget leaves its cell out, so that each
/// curve is over the same cells), and on the auction's rows the mean ratio to the
/// reference and the mean share of tasks short in expectation. `cells` counts the cells
/// in the means, `left_out` those left out.
pub fn summary(rows: &[AttritionRow]) -> serde_json::Value {
    use std::collections::BTreeMap;
    type CellKey = (String, u64, String, u64);
    let cell_of = |r: &AttritionRow| {
        (
            r.family.clone(),
            r.attrition.to_bits(),
            r.instance.clone(),
            r.seed,
        )
    };
    let mut valued: BTreeMap<CellKey, usize> = BTreeMap::new();
    for r in rows {
        *valued.entry(cell_of(r)).or_default() += usize::from(r.min_success.is_some());
    }
    let complete = |r: &AttritionRow| valued.get(&cell_of(r)) == Some(&METHODS.len());
    let mut keys: Vec<(String, u64, usize)> = rows
        .iter()
        .map(|r| {
            (
                r.family.clone(),
                r.attrition.to_bits(),
                method_rank(&r.method),
            )
        })
        .collect();
    keys.sort();
    keys.dedup();
    let mean = |v: Vec<f64>| (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64);
    let groups: Vec<serde_json::Value> = keys
        .iter()
        .map(|(family, level, rank)| {
            let here = |r: &&AttritionRow| {
                &r.family == family
                    && r.attrition.to_bits() == *level
                    && method_rank(&r.method) == *rank
            };
            let of: Vec<&AttritionRow> = rows.iter().filter(here).collect();
            let kept: Vec<&AttritionRow> = of.iter().copied().filter(|r| complete(r)).collect();
            let pick = |f: &dyn Fn(&AttritionRow) -> Option<f64>| {
                mean(kept.iter().filter_map(|r| f(r)).collect())
            };
            serde_json::json!({
                "family": family,
                "attrition": f64::from_bits(*level),
                "method": of[0].method,
                "cells": kept.len(),
                "left_out": of.len() - kept.len(),
                "min_success": pick(&|r| r.min_success),
                "ratio_to_reference": pick(&|r| r.ratio_to_reference),
                "short_in_expectation": pick(&|r| r.short_in_expectation),
            })
        })
        .collect();
    serde_json::json!({ "kind": "attrition", "groups": groups })
}

fn method_rank(method: &str) -> usize {
    METHODS
        .iter()
        .position(|m| *m == method)
        .unwrap_or(METHODS.len())
}
