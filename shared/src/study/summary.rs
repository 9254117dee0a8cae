//! `summary.json`: per family, knowledge, noise and method, the distribution of min success,
//! the ratio to the optimum (or to the bound), ground truth, and cost.

use super::Row;
use rata_solvers::montecarlo::wilson95;
use rata_solvers::stats::Summary;
use serde_json::{Value, json};
use std::collections::BTreeMap;

/// Mean, median, 5th percentile and minimum (`stats::Summary`); null when empty.
pub fn stats(values: &[f64]) -> Value {
    Summary::of(values).map_or(Value::Null, |s| json!(s))
}

/// What a summary line is of: family, knowledge, noise (bits), method.
pub type Group = (String, String, u64, String);

/// The rows of each summary line.
pub fn groups(rows: &[Row]) -> BTreeMap<Group, Vec<&Row>> {
    let mut g: BTreeMap<Group, Vec<&Row>> = BTreeMap::new();
    for r in rows {
        g.entry((
            r.family.clone(),
            r.knowledge.clone(),
            r.obs_noise.to_bits(),
            r.method.clone(),
        ))
        .or_default()
        .push(r);
    }
    g
}

/// The document of `summary.json`, from the study's rows.
pub fn summary(rows: &[Row]) -> Value {
    let groups: Vec<Value> = groups(rows)
        .into_iter()
        .map(|((family, knowledge, noise, method), rs)| {
            let col =
                |f: fn(&Row) -> Option<f64>| rs.iter().filter_map(|r| f(r)).collect::<Vec<_>>();
            let ratios = col(|r| r.ratio_to_optimum);
            let met = rs.iter().filter(|r| r.realized_all_met == 1).count() as u64;
            json!({
                "family": family, "knowledge": knowledge, "obs_noise": f64::from_bits(noise),
                "method": method, "rows": rs.len(),
                "min_success": stats(&col(|r| Some(r.min_success))),
                "ratio_to_optimum": stats(&ratios),
                "at_least_0.99_of_optimum": ratios.iter().filter(|&&x| x >= 0.99).count(),
                "ratio_to_bound": stats(&col(|r| r.ratio_to_bound)),
                "truth_all_rate": stats(&col(|r| Some(r.truth_all_rate))),
                "truth_min_task_rate": stats(&col(|r| Some(r.truth_min_task_rate))),
                "realized_all_met": {"rate": met as f64 / rs.len() as f64,
                                     "ci95": wilson95(met, rs.len() as u64)},
                "seconds": stats(&col(|r| Some(r.seconds))),
                "rounds": stats(&col(|r| r.rounds.map(f64::from))),
                "messages": stats(&col(|r| r.messages.map(|m| m as f64))),
            })
        })
        .collect();
    json!({"rows": rows.len(), "groups": groups})
}
