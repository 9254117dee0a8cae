use crate::{Failure, input, report};
use rata_core::suite::{self, SuiteReport, TIE};
use rata_solvers::Method;
use rata_solvers::scenario::{self, Instance};
use std::path::PathBuf;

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

pub fn run(a: Args) -> Result<(), Failure> {
    let instances = scenario::load_suite(&a.file)?;
    if instances.is_empty() {
        return Err(Failure::BadInput(format!(
            "{}: instances: the suite is empty",
            a.file.display()
        )));
    }
    let options = a.solver.options()?;
    let bar = crate::console::progress_bar(instances.len() as u64, "", a.json);
    let r = suite::run(&instances, &a.methods, &options, &mut |k, name| {
        bar.set_position(k as u64);
        bar.set_message(name.to_string());
    })?;
    bar.finish_and_clear();
    if a.json {
        crate::output::print_json(&r);
        return Ok(());
    }
    print_instances(&instances, &a.methods, &r);
    print_summary(&a.methods, &r);
    Ok(())
}

/// min success per instance and method (<= its bound where exact was beyond the budget).
fn print_instances(instances: &[Instance], methods: &[Method], r: &SuiteReport) {
    let mut head = vec!["instance".to_string()];
    head.extend(methods.iter().map(|m| m.name().to_string()));
    let has_paper = instances
        .iter()
        .all(|i| suite::paper_min(i, "risk_adaptive").is_some());
    if has_paper {
        head.push("paper".into());
    }
    let mut table = vec![head];
    for (i, ir) in instances.iter().zip(&r.instances) {
        let mut row = vec![ir.name.clone()];
        row.extend(methods.iter().map(|m| {
            let e = &ir.methods[m.name()];
            match e.bound() {
                Some(b) => format!("<={}", report::prob(b)),
                None => report::prob(e.min_success()),
            }
        }));
        if let Some(p) = suite::paper_min(i, "risk_adaptive") {
            row.push(report::prob(p));
        }
        table.push(row);
    }
    println!("min_m P_m per instance (paper: its risk-adaptive result)\n");
    print!("{}", report::table(&table));
    let bounded = r
        .instances
        .iter()
        .filter(|ir| ir.methods.values().any(|e| e.bound().is_some()))
        .count();
    if bounded > 0 {
        println!(
            "\nexact beyond the budget on {bounded} instances: <= is its certified bound \
             (species prices), left out of the summary"
        );
    }
}

/// The summary table: each method's min successes and time, then the paper's.
fn print_summary(methods: &[Method], r: &SuiteReport) {
    let n = r.instances.len();
    println!("\nsummary of min_m P_m over {n} instances\n");
    let head = [
        "method",
        "mean",
        "median",
        "p5",
        "min",
        "total s",
        "ms/instance",
    ];
    let mut table = vec![head.map(String::from).to_vec()];
    let stats = |s: &rata_solvers::stats::Summary| {
        [s.mean, s.median, s.p5, s.min].map(report::prob).to_vec()
    };
    for m in methods {
        let s = &r.summary.methods[m.name()];
        let mut row = vec![m.name().to_string()];
        row.extend(stats(&s.min_success));
        row.push(format!("{:.3}", s.total_seconds));
        row.push(format!("{:.3}", 1e3 * s.seconds_per_instance));
        table.push(row);
    }
    for (key, s) in &r.summary.paper {
        let mut row = vec![format!("paper {key}")];
        row.extend(stats(s));
        row.extend(["".into(), "".into()]);
        table.push(row);
    }
    print!("{}", report::table(&table));
    if let Some(v) = r.summary.exact_vs_paper_risk_adaptive {
        println!(
            "\nexact against the paper's risk-adaptive: beats {}, ties {}, loses {} (tie: within {TIE:e})",
            v.beats, v.ties, v.loses
        );
    }
}
