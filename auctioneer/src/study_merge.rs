//! `rata study --merge DIR,DIR,... --out DIR`: the parts of one study (`--shard K/N`), joined
//! row by row, then its summary and plots from the merged rows.

use crate::{Failure, output, plots};
use rata_core::study::attrition::AttritionRow;
use rata_core::study::{self, rows, summary};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

pub fn merge(dirs: &[PathBuf], out: &Path) -> Result<(), Failure> {
    if dirs.len() < 2 {
        return Err(Failure::BadInput(format!(
            "--merge: name at least two directories, got {}",
            dirs.len()
        )));
    }
    let parts: Vec<serde_json::Value> = dirs
        .iter()
        .map(|d| study_json(d))
        .collect::<Result<_, _>>()?;
    let first = &parts[0];
    for (dir, part) in dirs.iter().zip(&parts).skip(1) {
        for field in [
            "kind",
            "row_settings",
            "levels",
            "seeds",
            "instances",
            "suite",
            "paper",
        ] {
            if part[field] != first[field] {
                return Err(Failure::BadInput(format!(
                    "--merge: {} has {field} {} but {} has {} (parts of different studies)",
                    dir.display(),
                    part[field],
                    dirs[0].display(),
                    first[field]
                )));
            }
        }
    }
    let mut merged = first.clone();
    merged["merged"] = dirs.iter().map(|d| d.display().to_string()).collect();
    merged["shard"] = serde_json::json!({"k": 1, "n": 1});
    // Every part read and checked before anything is written.
    let begin = |out: &Path| -> Result<PathBuf, Failure> {
        let csv = crate::study_attrition::prepare(out)?;
        output::write_atomically(&out.join("study.json"), merged.to_string().as_bytes())?;
        Ok(csv)
    };
    if first["kind"] == "attrition" {
        let mut all: Vec<AttritionRow> = joined(dirs, AttritionRow::key)?;
        rows::append(&begin(out)?, &all).map_err(Failure::Runtime)?;
        return crate::study_attrition::finish(out, &mut all);
    }
    let mut all: Vec<study::Row> = joined(dirs, study::Row::key)?;
    let csv = begin(out)?;
    rows::rewrite_sorted(&csv, &mut all, study::Row::key).map_err(Failure::Runtime)?;
    let summary = summary::summary(&all);
    output::write_json(&out.join("summary.json"), &summary)?;
    plots::study_plots(&out.join("plots"), &all)?;
    eprintln!("{} rows in {}", all.len(), csv.display());
    Ok(())
}

fn study_json(dir: &Path) -> Result<serde_json::Value, Failure> {
    let path = dir.join("study.json");
    let text = std::fs::read_to_string(&path)
        .map_err(|e| Failure::BadInput(format!("--merge: {}: {e}", path.display())))?;
    serde_json::from_str(&text)
        .map_err(|e| Failure::BadInput(format!("--merge: {}: {e}", path.display())))
}

/// Every part's rows; a row two parts both hold is refused (parts are disjoint).
fn joined<T, K>(dirs: &[PathBuf], key: impl Fn(&T) -> K) -> Result<Vec<T>, Failure>
where
    T: serde::de::DeserializeOwned,
    K: std::hash::Hash + Eq + std::fmt::Debug,
{
    let mut seen: HashMap<K, usize> = HashMap::new();
    let mut all = Vec::new();
    for (d, dir) in dirs.iter().enumerate() {
        let part: Vec<T> = rows::read(&dir.join("results.csv")).map_err(Failure::BadInput)?;
        for row in part {
            if let Some(other) = seen.insert(key(&row), d) {
                return Err(Failure::BadInput(format!(
                    "--merge: the row {:?} is in both {} and {} (parts overlap)",
                    key(&row),
                    dirs[other].display(),
                    dir.display()
                )));
            }
            all.push(row);
        }
    }
    Ok(all)
}
