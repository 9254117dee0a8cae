//! `rata study`: every instance x seed x condition through the auction and the centralized
//! methods, into DIR/results.csv, DIR/summary.json and DIR/plots/.

use crate::{Failure, input, output, plots};
use rata_core::study::{self, Condition, Plan, Settings, StudyMethod, rows, summary};
use rata_core::swarm::TransportKind;
use rata_proto::knowledge::{Knowledge, KnowledgeKind, check_obs_noise};
use rata_solvers::scenario::{self, Instance};
use serde_json::json;
use std::path::PathBuf;

/// The paper's 100 instances, built in (`rata study --paper` needs no file).
const PAPER_SUITE: &str = include_str!("../../scenarios/iros2021-numerical.json");

const ALL_METHODS: &str =
    "auction,exact,greedy,greedy-restarts,relaxed,risk-neutral,risk-averse,random";

#[derive(clap::Args)]
pub struct Args {
    /// Suite file (from `rata generate`, or any suite `rata suite` reads)
    #[arg(long, required_unless_present_any = ["paper", "merge"], conflicts_with = "paper")]
    pub(crate) suite: Option<PathBuf>,
    /// The paper's study: its 100 instances, every method, prior knowledge, and its figures
    #[arg(long)]
    pub(crate) paper: bool,
    /// Directory for results.csv, summary.json, study.json and plots/
    #[arg(long)]
    pub(crate) out: PathBuf,
    /// Seeds 0..K per instance (the robots' true traits and measurements, random's draw)
    #[arg(long, default_value_t = 1)]
    pub(crate) seeds: u64,
    #[arg(long, value_delimiter = ',', default_value = ALL_METHODS)]
    pub(crate) methods: Vec<StudyMethod>,
    /// prior, measured or both (measured runs on independent-model instances only)
    #[arg(long, value_delimiter = ',', default_value = "prior")]
    pub(crate) knowledge: Vec<KnowledgeKind>,
    /// Self-measurement noise levels (standard deviations), one condition each, with measured
    #[arg(long, value_delimiter = ',', default_value = "0.5")]
    pub(crate) obs_noise: Vec<f64>,
    /// channels (robots as threads) or iceoryx2 (robots as processes)
    #[arg(long, default_value = "channels")]
    pub(crate) transport: TransportKind,
    /// Robots killed mid-auction in every auction (each after a number of messages drawn
    /// from the seed); the centralized methods plan for the whole swarm
    #[arg(long, default_value_t = 0)]
    pub(crate) drop_robots: u32,
    /// The auction's stages (see `rata run --help`); greedy is the twin of `all`,
    /// greedy-restarts of `restarts`
    #[arg(long, default_value = "restarts")]
    pub(crate) stages: rata_proto::bidding::Stages,
    /// Monte Carlo worlds per allocation for the truth columns
    #[arg(long, default_value_t = 1000)]
    pub(crate) samples: u64,
    /// Cells run at once (default: the cores)
    #[arg(long)]
    pub(crate) jobs: Option<usize>,
    /// Keep the rows already in DIR/results.csv and run only the missing ones
    #[arg(long)]
    pub(crate) resume: bool,
    /// An attrition study instead: each instance x seed x level (the fraction of the swarm
    /// killed at once, 0 to 0.9) a live mission on robots as threads, its repair beside the
    /// exact re-optimum, risk-neutral and risk-averse re-solved, and nothing done
    #[arg(long, value_delimiter = ',', conflicts_with_all = ["methods", "knowledge", "obs_noise", "transport", "drop_robots", "samples", "resume"])]
    pub(crate) attrition: Option<Vec<f64>>,
    /// Run the K-th of N disjoint parts of the study's cells (K/N); `--merge` joins them
    #[arg(long, default_value = "1/1")]
    pub(crate) shard: study::Shard,
    /// Join the studies in these directories (the parts `--shard` ran) into --out: their
    /// rows, then the summary and plots from them
    #[arg(long, value_delimiter = ',', conflicts_with_all = ["suite", "paper", "attrition", "shard", "resume"])]
    pub(crate) merge: Option<Vec<PathBuf>>,
    #[command(flatten)]
    pub(crate) solver: input::SolverArgs,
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
                    check_obs_noise(obs_noise)
                        .map_err(|why| Failure::BadInput(format!("--obs-noise: {why}")))?;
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
    if let Some(dirs) = &a.merge {
        return crate::study_merge::merge(dirs, &a.out);
    }
    if let Some(levels) = &a.attrition {
        return crate::study_attrition::run(&a, levels, instances(&a)?);
    }
    let plan = plan(&a)?;
    let csv = prepare(&a, &plan)?;
    let mut all = run_cells(&plan, &csv)?;
    rows::rewrite_sorted(&csv, &mut all, study::Row::key).map_err(Failure::Runtime)?;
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
    if a.samples == 0 || a.samples > 10_000_000 {
        return Err(bad("--samples", "1 to 1e7", a.samples.to_string()));
    }
    if a.methods.is_empty() {
        return Err(Failure::BadInput("--methods: name at least one".into()));
    }
    let jobs = jobs(a)?;
    let plan = Plan {
        instances: instances(a)?,
        seeds: seeds(a)?,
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
        shard: a.shard,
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
    let mut all: Vec<study::Row> = rows::read(csv).map_err(Failure::Runtime)?;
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
        "kind": "methods",
        "shard": shard_json(a.shard),
        "jobs": plan.jobs,
        "rata": env!("CARGO_PKG_VERSION"),
    })
}

/// The shard a study's directory holds.
pub fn shard_json(shard: study::Shard) -> serde_json::Value {
    json!({"k": shard.k, "n": shard.n})
}

/// `--jobs`, or the cores.
pub fn jobs(a: &Args) -> Result<usize, Failure> {
    let jobs = a
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    if jobs == 0 || jobs > 256 {
        return Err(Failure::BadInput(format!(
            "--jobs: must be 1 to 256, got {jobs}"
        )));
    }
    Ok(jobs)
}

/// `--seeds`: 1 to 10000.
pub fn seeds(a: &Args) -> Result<Vec<u64>, Failure> {
    if a.seeds == 0 || a.seeds > 10_000 {
        return Err(Failure::BadInput(format!(
            "--seeds: must be 1 to 10000, got {}",
            a.seeds
        )));
    }
    Ok((0..a.seeds).collect())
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
