//! `rata study --attrition LEVELS`: every instance x seed x level a live mission that kills
//! that fraction of the swarm at once, into DIR/results.csv, DIR/summary.json and
//! DIR/plots/attrition-FAMILY.{svg,png}.

use crate::study::{Args, jobs, seeds, shard_json};
use crate::{Failure, output, plots};
use rata_core::study::attrition::{self, AttritionRow, AttritionSettings};
use rata_core::study::{self, rows};
use rata_solvers::scenario::Instance;
use serde_json::json;
use std::path::Path;

pub fn run(a: &Args, levels: &[f64], instances: Vec<Instance>) -> Result<(), Failure> {
    attrition::check_levels(levels).map_err(Failure::BadInput)?;
    let seeds = seeds(a)?;
    let jobs = jobs(a)?;
    let settings = AttritionSettings {
        reference_seconds: crate::input::reference_seconds(a.solver.reference_seconds)?,
        stages: a.stages,
    };
    let all = attrition::cells(instances.len(), &seeds, levels);
    let cells = a.shard.of(&all);
    let csv = prepare(&a.out)?;
    output::write_atomically(
        &a.out.join("study.json"),
        study_json(a, levels, instances.len())
            .to_string()
            .as_bytes(),
    )?;
    let interrupted = crate::console::interrupted_flag()?;
    let bar = crate::console::progress_bar(cells.len() as u64, "missions", false);
    let mut rows_all: Vec<AttritionRow> = Vec::new();
    let work = |&(i, seed, level): &attrition::Cell| {
        attrition::run_cell(&instances[i], (seed, level), &settings, &interrupted)
    };
    let result = study::in_parallel(&cells, jobs, &interrupted, &work, &mut |rows| {
        rows::append(&csv, &rows)?;
        rows_all.extend(rows);
        bar.inc(1);
        Ok(())
    });
    bar.finish_and_clear();
    result.map_err(Failure::Runtime)?;
    finish(&a.out, &mut rows_all)
}

/// The output directory, ready: plots/ made, no results.csv in it yet. Returns its path.
pub fn prepare(dir: &Path) -> Result<std::path::PathBuf, Failure> {
    std::fs::create_dir_all(dir.join("plots"))
        .map_err(|e| Failure::Runtime(format!("--out {}: {e}", dir.display())))?;
    let csv = dir.join("results.csv");
    if csv.exists() {
        return Err(Failure::BadInput(format!(
            "--out: {} already holds results.csv (use another directory)",
            dir.display()
        )));
    }
    Ok(csv)
}

/// results.csv sorted, the summary and the plots, from every row.
pub fn finish(dir: &Path, rows_all: &mut [AttritionRow]) -> Result<(), Failure> {
    let csv = dir.join("results.csv");
    rows::rewrite_sorted(&csv, rows_all, AttritionRow::key).map_err(Failure::Runtime)?;
    let summary = attrition::summary(rows_all);
    output::write_json(&dir.join("summary.json"), &summary)?;
    let written = plots::attrition_plots(&dir.join("plots"), &summary)?;
    eprintln!(
        "{} rows in {}, summary.json, {written} plot files in {}",
        rows_all.len(),
        csv.display(),
        dir.join("plots").display()
    );
    print_table(&summary);
    Ok(())
}

/// The flags that shape every row: a merge joins only parts made with the same.
fn study_json(a: &Args, levels: &[f64], instances: usize) -> serde_json::Value {
    json!({
        "command": std::env::args().collect::<Vec<_>>(),
        "kind": "attrition",
        "suite": a.suite.as_ref().map(|p| p.display().to_string()),
        "paper": a.paper,
        "instances": instances,
        "seeds": a.seeds,
        "levels": levels,
        "row_settings": {
            "--stages": a.stages.name(),
            "--reference-seconds": a.solver.reference_seconds,
        },
        "shard": shard_json(a.shard),
        "rata": env!("CARGO_PKG_VERSION"),
    })
}

fn print_table(summary: &serde_json::Value) {
    let mut table = vec![
        [
            "family",
            "attrition",
            "method",
            "cells",
            "left out",
            "min success",
            "ratio",
            "short",
        ]
        .map(String::from)
        .to_vec(),
    ];
    let f = |v: &serde_json::Value| v.as_f64().map_or("-".to_string(), |x| format!("{x:.4}"));
    for g in summary["groups"].as_array().into_iter().flatten() {
        table.push(vec![
            g["family"].as_str().unwrap_or("").into(),
            format!("{}", g["attrition"].as_f64().unwrap_or(0.0)),
            g["method"].as_str().unwrap_or("").into(),
            g["cells"].to_string(),
            g["left_out"].to_string(),
            f(&g["min_success"]),
            f(&g["ratio_to_reference"]),
            f(&g["short_in_expectation"]),
        ]);
    }
    print!("{}", crate::report::table(&table));
}
