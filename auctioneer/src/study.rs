//! `rata study`: every instance x seed x condition through the auction and the centralized
//! methods, into DIR/results.csv, DIR/summary.json and DIR/plots/.

use crate::{Failure, input, output, plots};
use rata_core::knowledge::{Knowledge, KnowledgeKind, check_obs_noise};
use rata_core::scenario::{self, Instance};
use rata_core::study::{self, Condition, Plan, Settings, StudyMethod, rows, summary};
use rata_core::swarm::TransportKind;
use serde_json::json;
use std::path::PathBuf;

/// The paper's 100 instances, built in (`rata study --paper` needs no file).
const PAPER_SUITE: &str = include_str!("../../scenarios/iros2021-numerical.json");

const ALL_METHODS: &str =
    "auction,exact,greedy,greedy-restarts,relaxed,risk-neutral,risk-averse,random";

#[derive(clap::Args)]
pub struct Args {
    /// Suite file (from `rata generate`, or any suite `rata suite` reads)
    #[arg(long, required_unless_present = "paper", conflicts_with = "paper")]
    suite: Option<PathBuf>,
    /// The paper's study: its 100 instances, every method, prior knowledge, and its figures
    #[arg(long)]
    paper: bool,
    /// Directory for results.csv, summary.json, study.json and plots/
    #[arg(long)]
    out: PathBuf,
    /// Seeds 0..K per instance (the robots' true traits and measurements, random's draw)
    #[arg(long, default_value_t = 1)]
    seeds: u64,
    #[arg(long, value_delimiter = ',', default_value = ALL_METHODS)]
    methods: Vec<StudyMethod>,
    /// prior, measured or both (measured runs on independent-model instances only)
    #[arg(long, value_delimiter = ',', default_value = "prior")]
    knowledge: Vec<KnowledgeKind>,
    /// Self-measurement noise levels (standard deviations), one condition each, with measured
    #[arg(long, value_delimiter = ',', default_value = "0.5")]
    obs_noise: Vec<f64>,
    /// channels (robots as threads) or iceoryx2 (robots as processes)
    #[arg(long, default_value = "channels")]
    transport: TransportKind,
    /// Robots killed mid-auction in every auction (each after a number of messages drawn
    /// from the seed); the centralized methods plan for the whole swarm
    #[arg(long, default_value_t = 0)]
    drop_robots: u32,
    /// The auction's stages (see `rata run --help`); greedy is the twin of `all`,
    /// greedy-restarts of `restarts`
    #[arg(long, default_value = "restarts")]
    stages: rata_core::bidding::Stages,
    /// Monte Carlo worlds per allocation for the truth columns
    #[arg(long, default_value_t = 1000)]
    samples: u64,
    /// Cells run at once (default: the cores)
    #[arg(long)]
    jobs: Option<usize>,
    /// Keep the rows already in DIR/results.csv and run only the missing ones
    #[arg(long)]
    resume: bool,
    #[command(flatten)]
    solver: input::SolverArgs,
}

fn conditions(a: &Args) -> Result<Vec<Condition>, Failure> {
    let mut out = Vec::new();
    for k in &a.knowledge {
        match k {
            KnowledgeKind::Prior => out.push(Condition {
                knowledge: Knowledge::Prior,
            }),
            KnowledgeKind::Measured => {
                for &obs_noise in &a.obs_noise {
                    check_obs_noise(obs_noise).map_err(Failure::BadInput)?;
                    out.push(Condition {
                        knowledge: Knowledge::Measured { obs_noise },
                    });
                }
            }
        }
    }
    out.dedup();
    Ok(out)
}

fn instances(a: &Args) -> Result<Vec<Instance>, Failure> {
    let v = match &a.suite {
        Some(path) => scenario::load_suite(path)?,
        None => paper_instances(),
    };
    if v.is_empty() {
        return Err(Failure::BadInput(
            "--suite: the suite has no instances".into(),
        ));
    }
    Ok(v)
}

pub fn paper_instances() -> Vec<Instance> {
    let v = scenario::suite_from_json_str(PAPER_SUITE, "built-in iros2021-numerical.json")
        .expect("the built-in suite is valid");
    v.into_iter()
        .map(|mut i| {
            i.family.get_or_insert_with(|| "paper-published".into());
            i
        })
        .collect()
}

pub fn run(a: Args) -> Result<(), Failure> {
    let plan = plan(&a)?;
    let csv = prepare(&a, &plan)?;
    let mut all = run_cells(&plan, &csv)?;
    rows::rewrite_sorted(&csv, &mut all).map_err(Failure::Runtime)?;
    let dir = &a.out;
    let mut summary = summary::summary(&all);
    if a.paper {
        summary["paper"] = plots::paper_figures(&dir.join("plots"), &all, &plan.instances)?;
    }
    output::write_json(&dir.join("summary.json"), &summary)?;
    plots::study_plots(&dir.join("plots"), &all)?;
    let written = std::fs::read_dir(dir.join("plots")).map_or(0, |d| d.count());
    eprintln!(
        "{} rows in {}, summary.json, {written} plot files in {}",
        all.len(),
        csv.display(),
        dir.join("plots").display()
    );
    print_table(&summary);
    Ok(())
}

/// The study the flags ask for, after checking them.
fn plan(a: &Args) -> Result<Plan, Failure> {
    let bad = |flag: &str, range: &str, v: String| {
        Failure::BadInput(format!("{flag}: must be {range}, got {v}"))
    };
    if a.seeds == 0 || a.seeds > 10_000 {
        return Err(bad("--seeds", "1 to 10000", a.seeds.to_string()));
    }
    if a.samples == 0 || a.samples > 10_000_000 {
        return Err(bad("--samples", "1 to 1e7", a.samples.to_string()));
    }
    if a.methods.is_empty() {
        return Err(Failure::BadInput("--methods: name at least one".into()));
    }
    let jobs = a
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    if jobs == 0 || jobs > 256 {
        return Err(bad("--jobs", "1 to 256", jobs.to_string()));
    }
    let plan = Plan {
        instances: instances(a)?,
        seeds: (0..a.seeds).collect(),
        conditions: conditions(a)?,
        settings: Settings {
            methods: a.methods.clone(),
            transport: a.transport,
            samples: a.samples,
            options: a.solver.options()?,
            agent: crate::run::agent_path(),
            drop_robots: a.drop_robots,
            stages: a.stages,
        },
        jobs,
    };
    let n = a.drop_robots;
    if let Some(small) = plan.instances.iter().find(|i| i.scenario.num_robots() <= n) {
        return Err(Failure::BadInput(format!(
            "--drop-robots: must leave a robot, got {n} with {} robots in {}",
            small.scenario.num_robots(),
            small.scenario.name
        )));
    }
    Ok(plan)
}

/// The output directory, ready: plots/ made, study.json written, results.csv either absent
/// or kept with `--resume` under the same settings. Returns results.csv's path.
fn prepare(a: &Args, plan: &Plan) -> Result<PathBuf, Failure> {
    let dir = &a.out;
    std::fs::create_dir_all(dir.join("plots"))
        .map_err(|e| Failure::Runtime(format!("--out {}: {e}", dir.display())))?;
    let csv = dir.join("results.csv");
    if !a.resume && csv.exists() {
        return Err(Failure::BadInput(format!(
            "--out: {} already holds results.csv (--resume to go on with it, or another directory)",
            dir.display()
        )));
    }
    if a.resume && csv.exists() {
        same_settings(a, &dir.join("study.json"))?;
    }
    output::write_atomically(
        &dir.join("study.json"),
        study_json(a, plan).to_string().as_bytes(),
    )?;
    Ok(csv)
}

/// Runs the cells results.csv does not hold yet, appending each cell's rows as it ends;
/// returns every row, kept and new.
fn run_cells(plan: &Plan, csv: &std::path::Path) -> Result<Vec<study::Row>, Failure> {
    let mut all = rows::read(csv).map_err(Failure::Runtime)?;
    let done = rows::keys(&all);
    let todo = plan.todo(&done);
    let interrupted = crate::console::interrupted_flag()?;
    let bar = crate::console::progress_bar(todo.len() as u64, "cells", false);
    if !all.is_empty() {
        eprintln!(
            "resuming: {} rows kept, {} cells to run",
            all.len(),
            todo.len()
        );
    }
    let result = study::run(plan, &todo, &interrupted, &mut |cell_rows| {
        let fresh: Vec<_> = cell_rows
            .into_iter()
            .filter(|r| !done.contains(&r.key()))
            .collect();
        rows::append(csv, &fresh)?;
        let name = fresh
            .first()
            .map(|r| r.instance.clone())
            .unwrap_or_default();
        bar.set_message(name);
        all.extend(fresh);
        bar.inc(1);
        Ok(())
    });
    bar.finish_and_clear();
    result.map_err(|e| match e.as_str() {
        "interrupted" => Failure::Runtime(format!(
            "interrupted: {} rows in {} (rata study --resume goes on)",
            all.len(),
            csv.display()
        )),
        _ => Failure::Runtime(e),
    })?;
    Ok(all)
}

/// The flags that shape every row (its key does not hold them): rows made under other
/// values of any of them cannot be mixed with these.
fn row_settings(a: &Args) -> serde_json::Map<String, serde_json::Value> {
    let mut m = serde_json::Map::new();
    m.insert("--samples".into(), a.samples.into());
    m.insert("--stages".into(), a.stages.name().into());
    m.insert("--transport".into(), a.transport.name().into());
    m.insert("--drop-robots".into(), a.drop_robots.into());
    for (flag, value) in a.solver.settings() {
        m.insert(flag.into(), value);
    }
    m
}

/// `--resume` goes on only with the settings the kept rows were made with.
fn same_settings(a: &Args, path: &std::path::Path) -> Result<(), Failure> {
    let shown = path.display();
    let kept: serde_json::Value = std::fs::read_to_string(path)
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok())
        .ok_or_else(|| {
            Failure::BadInput(format!(
                "--resume: {shown} is missing or unreadable: the kept rows' settings are unknown"
            ))
        })?;
    for (flag, value) in row_settings(a) {
        match kept["row_settings"].get(&flag) {
            Some(v) if *v == value => {}
            Some(v) => {
                return Err(Failure::BadInput(format!(
                    "--resume: {flag} is {value} here but {v} in {shown} (rows of both would mix; use another --out)"
                )));
            }
            None => {
                return Err(Failure::BadInput(format!(
                    "--resume: {shown} does not say which {flag} its rows were made with"
                )));
            }
        }
    }
    Ok(())
}

/// What the study was, kept beside its results.
fn study_json(a: &Args, plan: &Plan) -> serde_json::Value {
    json!({
        "command": std::env::args().collect::<Vec<_>>(),
        "suite": a.suite.as_ref().map(|p| p.display().to_string()),
        "paper": a.paper,
        "instances": plan.instances.len(),
        "seeds": a.seeds,
        "methods": a.methods.iter().map(|m| m.name()).collect::<Vec<_>>(),
        "conditions": plan.conditions.iter().map(|c| json!({"knowledge": c.knowledge.name(), "obs_noise": c.obs_noise()})).collect::<Vec<_>>(),
        "transport": a.transport.name(),
        "samples": a.samples,
        "drop_robots": a.drop_robots,
        "row_settings": row_settings(a),
        "jobs": plan.jobs,
        "rata": env!("CARGO_PKG_VERSION"),
    })
}

fn print_table(summary: &serde_json::Value) {
    let mut table = vec![
        [
            "family",
            "knowledge",
            "noise",
            "method",
            "rows",
            "min success",
            "ratio",
            ">=0.99",
            "truth all",
            "s/row",
        ]
        .map(String::from)
        .to_vec(),
    ];
    let f = |v: &serde_json::Value| v.as_f64().map_or("-".to_string(), |x| format!("{x:.4}"));
    for g in summary["groups"].as_array().into_iter().flatten() {
        table.push(vec![
            g["family"].as_str().unwrap_or("").into(),
            g["knowledge"].as_str().unwrap_or("").into(),
            format!("{}", g["obs_noise"].as_f64().unwrap_or(0.0)),
            g["method"].as_str().unwrap_or("").into(),
            g["rows"].to_string(),
            f(&g["min_success"]["mean"]),
            f(&g["ratio_to_optimum"]["mean"]),
            g["at_least_0.99_of_optimum"].to_string(),
            f(&g["truth_all_rate"]["mean"]),
            g["seconds"]["mean"]
                .as_f64()
                .map_or("-".into(), |x| format!("{x:.4}")),
        ]);
    }
    print!("{}", crate::report::table(&table));
}
