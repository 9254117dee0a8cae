//! Reading a study's rows: `rata study --out DIR` writes DIR/results.csv, one row per
//! instance, seed, knowledge, noise and method. This reads them back with the library's
//! reader and prints, per method, its rows, their mean min success, and on how many the
//! method is within 0.99 of the optimum.
//!
//! Run: `rata study --suite scenarios/iros2021-numerical.json --out /tmp/study`, then
//! `cargo run --release -p rata-core --example read_study -- /tmp/study`

use rata_core::study::{Row, rows};
use std::path::PathBuf;

fn main() -> Result<(), String> {
    let dir = PathBuf::from(std::env::args().nth(1).ok_or("usage: read_study DIR")?);
    let path = dir.join("results.csv");
    if !path.is_file() {
        return Err(format!(
            "{}: not found (is DIR a study's --out?)",
            path.display()
        ));
    }
    let all: Vec<Row> = rows::read(&path)?;
    // Methods in the order their first row comes.
    let mut methods: Vec<&str> = Vec::new();
    for r in &all {
        if !methods.contains(&r.method.as_str()) {
            methods.push(&r.method);
        }
    }
    println!("{} rows in {}", all.len(), dir.display());
    for method in methods {
        let mine: Vec<&Row> = all.iter().filter(|r| r.method == method).collect();
        let mean = mine.iter().map(|r| r.min_success).sum::<f64>() / mine.len() as f64;
        // Rows without an optimum (exact beyond its budget) are not counted as near it.
        let near = mine
            .iter()
            .filter(|r| r.ratio_to_optimum.is_some_and(|q| q >= 0.99))
            .count();
        println!(
            "{method:>12}: {} rows, mean min success {mean:.4}, at 0.99 of the optimum on {near}",
            mine.len()
        );
    }
    Ok(())
}
