use crate::{Failure, input, report};
use rata_core::scenario::{self, Instance};
use rata_core::solvers::{self, Cancel, Method, SolveError, reference};
use rata_core::stats::Summary;
use serde_json::{Map, Value, json};
use std::path::PathBuf;
use std::time::Instant;

/// Two min successes closer than this count as a tie (the paper's figures come from mvncdf).
const TIE: f64 = 1e-6;

#[derive(clap::Args)]
pub struct Args {
    /// Suite file: JSON {"instances": [scenario, ...]} (like scenarios/iros2021-numerical.json) or one scenario
    #[arg(long)]
    file: PathBuf,
    /// Comma-separated methods
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "exact,greedy,relaxed,risk-neutral,risk-averse,random"
    )]
    methods: Vec<Method>,

    #[command(flatten)]
    solver: input::SolverArgs,
    /// Print one JSON document instead of the tables
    #[arg(long)]
    json: bool,
}

struct Row {
    /// NaN where exact was beyond the budget: `bound` holds its certified bound then.
    min_success: Vec<f64>,
    bound: Vec<Option<f64>>,
    seconds: Vec<f64>,
    methods: Map<String, Value>,
}

/// Mean, median, 5th percentile and minimum, over the values that are there (not NaN); NaN
/// if none is.
fn summary(values: &[f64]) -> [f64; 4] {
    Summary::of(values).map_or([f64::NAN; 4], |s| [s.mean, s.median, s.p5, s.min])
}

fn paper_min(instance: &Instance, key: &str) -> Option<f64> {
    let p = instance.paper.as_ref()?.get(key)?;
    Some(p.task_success.iter().copied().fold(f64::INFINITY, f64::min))
}

pub fn run(a: Args) -> Result<(), Failure> {
    let instances = scenario::load_suite(&a.file).map_err(|e| Failure::BadInput(e.to_string()))?;
    if instances.is_empty() {
        return Err(Failure::BadInput(format!(
            "{}: instances: the suite is empty",
            a.file.display()
        )));
    }
    let options = a.solver.options()?;
    let bar = crate::console::progress_bar(instances.len() as u64, "", a.json);

    let mut rows = Vec::with_capacity(instances.len());
    for inst in &instances {
        bar.set_message(inst.scenario.name.clone());
        let mut row = Row {
            min_success: vec![],
            bound: vec![],
            seconds: vec![],
            methods: Map::new(),
        };
        for &method in &a.methods {
            let t = Instant::now();
            let fail =
                |e: SolveError| Failure::Runtime(format!("{}: {method}: {e}", inst.scenario.name));
            let s = match solvers::solve(&inst.scenario, method, &options) {
                Ok(s) => s,
                // Beyond exact reach: its certified bound in place of the optimum.
                Err(SolveError::OverBudget { .. }) if method == Method::Exact => {
                    let r = match reference::reference(&inst.scenario, &options, &Cancel::never()) {
                        Ok(r) => Some(r),
                        // Not even the bound within --reference-seconds: said, not fatal.
                        Err(SolveError::OutOfTime { .. }) => None,
                        Err(e) => return Err(fail(e)),
                    };
                    let seconds = t.elapsed().as_secs_f64();
                    let mut v = json!({"scenario": inst.scenario.name, "method": "exact",
                        "seconds": seconds, "reference": if r.is_some() { "bound" } else { "not_reached" }});
                    if let Some(r) = &r {
                        report::reference_json(&mut v, r, r.min_log_success());
                    }
                    row.min_success.push(f64::NAN);
                    row.bound
                        .push(r.as_ref().map(|r| r.min_log_success().exp()));
                    row.seconds.push(seconds);
                    row.methods.insert(method.name().into(), v);
                    continue;
                }
                Err(e) => return Err(fail(e)),
            };
            let seconds = t.elapsed().as_secs_f64();
            row.bound.push(None);
            row.min_success.push(s.min_success());
            row.seconds.push(seconds);
            row.methods.insert(
                method.name().into(),
                report::solution_json(&inst.scenario, method.name(), &s, seconds),
            );
        }
        rows.push(row);
        bar.inc(1);
    }
    bar.finish_and_clear();

    let column = |k: usize| rows.iter().map(|r| r.min_success[k]).collect::<Vec<_>>();
    let paper_keys = ["risk_adaptive", "risk_averse", "risk_neutral", "random"];
    let paper_column = |key: &str| {
        instances
            .iter()
            .map(|i| paper_min(i, key))
            .collect::<Option<Vec<f64>>>()
    };

    // exact against the paper's risk-adaptive result, instance by instance.
    let versus = a
        .methods
        .iter()
        .position(|&m| m == Method::Exact)
        .zip(paper_column("risk_adaptive"))
        .map(|(k, paper)| {
            let ours = column(k);
            let mut c = [0usize; 3];
            for (o, p) in ours.iter().zip(&paper).filter(|(o, _)| !o.is_nan()) {
                c[if o - p > TIE {
                    0
                } else if p - o > TIE {
                    2
                } else {
                    1
                }] += 1;
            }
            c
        });

    let mut summary_json = Map::new();
    for (k, m) in a.methods.iter().enumerate() {
        let [mean, median, p5, min] = summary(&column(k));
        let secs: f64 = rows.iter().map(|r| r.seconds[k]).sum();
        summary_json.insert(
            m.name().into(),
            json!({"mean": mean, "median": median, "p5": p5, "min": min,
                   "total_seconds": secs, "seconds_per_instance": secs / rows.len() as f64}),
        );
    }
    let mut paper_json = Map::new();
    for key in paper_keys {
        if let Some(col) = paper_column(key) {
            let [mean, median, p5, min] = summary(&col);
            paper_json.insert(
                key.into(),
                json!({"mean": mean, "median": median, "p5": p5, "min": min}),
            );
        }
    }

    if a.json {
        let instances_json: Vec<Value> = instances
            .iter()
            .zip(&rows)
            .map(|(i, r)| json!({"name": i.scenario.name, "methods": r.methods, "paper": i.paper}))
            .collect();
        let mut summary = json!({"methods": summary_json, "paper": paper_json});
        if let Some([b, t, l]) = versus {
            summary["exact_vs_paper_risk_adaptive"] =
                json!({"beats": b, "ties": t, "loses": l, "tie_tolerance": TIE});
        }
        println!(
            "{}",
            json!({"instances": instances_json, "summary": summary})
        );
        return Ok(());
    }

    let mut head = vec!["instance".to_string()];
    head.extend(a.methods.iter().map(|m| m.name().to_string()));
    let has_paper = paper_column("risk_adaptive").is_some();
    if has_paper {
        head.push("paper".into());
    }
    let mut table = vec![head];
    for (i, r) in instances.iter().zip(&rows) {
        let mut row = vec![i.scenario.name.clone()];
        row.extend(r.min_success.iter().zip(&r.bound).map(|(&p, b)| match b {
            Some(b) => format!("<={}", report::prob(*b)),
            None => report::prob(p),
        }));
        if let Some(p) = paper_min(i, "risk_adaptive") {
            row.push(report::prob(p));
        }
        table.push(row);
    }
    println!("min_m P_m per instance (paper: its risk-adaptive result)\n");
    print!("{}", report::table(&table));
    let bounded = rows
        .iter()
        .filter(|r| r.bound.iter().any(Option::is_some))
        .count();
    if bounded > 0 {
        println!(
            "\nexact beyond the budget on {bounded} instances: <= is its certified bound \
             (species prices), left out of the summary"
        );
    }

    println!("\nsummary of min_m P_m over {} instances\n", rows.len());
    let mut table = vec![
        [
            "method",
            "mean",
            "median",
            "p5",
            "min",
            "total s",
            "ms/instance",
        ]
        .map(String::from)
        .to_vec(),
    ];
    for m in &a.methods {
        let s = &summary_json[m.name()];
        let f = |key: &str| report::prob(s[key].as_f64().unwrap_or(f64::NAN));
        let secs = s["total_seconds"].as_f64().unwrap_or(0.0);
        table.push(vec![
            m.name().into(),
            f("mean"),
            f("median"),
            f("p5"),
            f("min"),
            format!("{secs:.3}"),
            format!("{:.3}", 1e3 * secs / rows.len() as f64),
        ]);
    }
    for (key, s) in &paper_json {
        let f = |k: &str| report::prob(s[k].as_f64().unwrap_or(f64::NAN));
        table.push(vec![
            format!("paper {key}"),
            f("mean"),
            f("median"),
            f("p5"),
            f("min"),
            "".into(),
            "".into(),
        ]);
    }
    print!("{}", report::table(&table));
    if let Some([b, t, l]) = versus {
        println!(
            "\nexact against the paper's risk-adaptive: beats {b}, ties {t}, loses {l} (tie: within {TIE:e})"
        );
    }
    Ok(())
}
