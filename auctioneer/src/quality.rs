//! `rata bench quality`: the auction against the optimum at swarm scale, per family and size.

use crate::{Failure, output, plots};
use rata_core::bench::quality::{self, Instance, QualityLine, QualityRow, Setup};
use rata_core::swarm::{MAX_ROBOTS, TransportKind};
use rata_solvers::generate::Family;
use std::path::{Path, PathBuf};
use std::sync::atomic::Ordering;

#[derive(clap::Args)]
pub struct QualityArgs {
    /// Families of instances (`rata generate`'s names; swarm and contested take a size)
    #[arg(long, value_delimiter = ',', default_value = "swarm,contested")]
    families: Vec<Family>,
    /// Swarm sizes (robots per instance)
    #[arg(long, value_delimiter = ',', default_value = "250,500,1000,2000")]
    robots: Vec<u32>,
    /// Instances per family and size
    #[arg(long, default_value_t = 20)]
    count: usize,
    /// Seed of the instances (`rata generate --seed`)
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// iceoryx2 (robots as processes) or channels (robots as threads: the same auction)
    #[arg(long, default_value = "iceoryx2")]
    transport: TransportKind,
    /// Seconds each instance's references may take (the exact optimum, or its certified bound)
    #[arg(long, default_value_t = 30.0)]
    reference_seconds: f64,
    /// Write results.csv, summary.json and plots/ here
    #[arg(long, required_unless_present = "replot")]
    out: Option<PathBuf>,
    /// Run nothing: redraw DIR/plots from DIR/summary.json of an earlier run
    #[arg(long, value_name = "DIR", conflicts_with = "out")]
    replot: Option<PathBuf>,
}

pub fn run(a: QualityArgs) -> Result<(), Failure> {
    let out = match (&a.out, &a.replot) {
        (_, Some(dir)) => return replot(dir),
        (Some(out), None) => out.clone(),
        (None, None) => unreachable!("clap requires --out or --replot"),
    };
    check(&a)?;
    let interrupted = crate::console::interrupted_flag()?;
    let load_before = rata_core::bench::load();
    let agent = crate::run::agent_path();
    let setup = Setup {
        transport: a.transport,
        reference_seconds: a.reference_seconds,
        agent: &agent,
    };
    let points: Vec<Instance> = a
        .families
        .iter()
        .flat_map(|&family| {
            a.robots.iter().flat_map(move |&robots| {
                (0..a.count).map(move |index| Instance {
                    family,
                    robots,
                    index,
                    seed: a.seed,
                })
            })
        })
        .collect();
    let bar = crate::console::progress_bar(points.len() as u64, "instances", false);
    let mut rows: Vec<QualityRow> = Vec::new();
    for p in &points {
        bar.set_message(format!("{} {} #{}", p.family.name(), p.robots, p.index));
        rows.extend(quality::run(p, &setup, &interrupted).map_err(Failure::Runtime)?);
        if interrupted.load(Ordering::Relaxed) {
            return Err(Failure::Runtime("interrupted".into()));
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    let lines = quality::lines(&rows);
    let machine = rata_core::bench::machine(load_before, rata_core::bench::load());
    write_files(&out, &rows, &lines, machine)?;
    print!("{}", crate::report::table(&table(&lines)));
    Ok(())
}

fn replot(dir: &Path) -> Result<(), Failure> {
    let path = dir.join("summary.json");
    let bad =
        |e: &dyn std::fmt::Display| Failure::BadInput(format!("--replot: {}: {e}", path.display()));
    let text = std::fs::read_to_string(&path).map_err(|e| bad(&e))?;
    let doc: serde_json::Value = serde_json::from_str(&text).map_err(|e| bad(&e))?;
    let lines: Vec<QualityLine> =
        serde_json::from_value(doc["lines"].clone()).map_err(|e| bad(&e))?;
    std::fs::create_dir_all(dir.join("plots"))
        .map_err(|e| Failure::Runtime(format!("{}: {e}", dir.display())))?;
    plots::quality_plots(&dir.join("plots"), &lines)
}

fn check(a: &QualityArgs) -> Result<(), Failure> {
    if let Some(f) = a.families.iter().find(|f| !f.takes_robots()) {
        return Err(Failure::BadInput(format!(
            "--families: only swarm and contested take a size, got {}",
            f.name()
        )));
    }
    if let Some(n) = a.robots.iter().find(|&&n| !(4..=MAX_ROBOTS).contains(&n)) {
        return Err(Failure::BadInput(format!(
            "--robots: each from 4 to {MAX_ROBOTS}, got {n}"
        )));
    }
    if !(1..=1000).contains(&a.count) {
        return Err(Failure::BadInput(format!(
            "--count: 1 to 1000, got {}",
            a.count
        )));
    }
    if !(a.reference_seconds.is_finite() && a.reference_seconds > 0.0) {
        return Err(Failure::BadInput(format!(
            "--reference-seconds: more than 0, got {}",
            a.reference_seconds
        )));
    }
    Ok(())
}

/// The printed table: a line per family, size and stages.
fn table(lines: &[QualityLine]) -> Vec<Vec<String>> {
    let head = [
        "family",
        "robots",
        "stages",
        "ratio min",
        "ratio median",
        ">= 0.99",
        "rounds median",
        "rounds max",
        "messages median",
        "auction s median",
        "certificate min",
    ];
    let mut t = vec![head.map(String::from).to_vec()];
    let f = |s: &Option<rata_solvers::stats::Summary>,
             pick: fn(&rata_solvers::stats::Summary) -> f64,
             d: usize| {
        s.as_ref()
            .map_or("-".into(), |s| format!("{:.*}", d, pick(s)))
    };
    for l in lines {
        t.push(vec![
            l.family.clone(),
            l.robots.to_string(),
            l.stages.clone(),
            f(&l.ratio, |s| s.min, 5),
            f(&l.ratio, |s| s.median, 5),
            format!("{} of {}", l.at_099, l.instances),
            f(&l.rounds, |s| s.median, 0),
            l.rounds_max.to_string(),
            f(&l.messages, |s| s.median, 0),
            f(&l.auction_s, |s| s.median, 3),
            f(&l.certificate, |s| s.min, 5),
        ]);
    }
    t
}

fn write_files(
    dir: &Path,
    rows: &[QualityRow],
    lines: &[QualityLine],
    machine: serde_json::Value,
) -> Result<(), Failure> {
    std::fs::create_dir_all(dir.join("plots"))
        .map_err(|e| Failure::Runtime(format!("--out {}: {e}", dir.display())))?;
    let bytes = quality::csv(rows).map_err(|e| Failure::Runtime(format!("results.csv: {e}")))?;
    output::write_atomically(&dir.join("results.csv"), &bytes)?;
    let summary = serde_json::json!({
        "machine": machine,
        "lines": lines,
    });
    output::write_atomically(
        &dir.join("summary.json"),
        (serde_json::to_string_pretty(&summary).expect("JSON") + "\n").as_bytes(),
    )?;
    plots::quality_plots(&dir.join("plots"), lines)
}
