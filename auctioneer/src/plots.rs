//! A study's figures, each as SVG and PNG (plotters, with DejaVu Sans embedded so text
//! renders the same on a machine without fonts).

use crate::Failure;
use rata_core::bench::swarm::SwarmRow;
use rata_core::study::Row;
use rata_proto::model::Assignment;
use rata_proto::success::assignment_log_success;
use rata_solvers::montecarlo;
use rata_solvers::scenario;
use rata_solvers::scenario::Instance;
use rata_solvers::{self as solvers, Method, Options};
use serde_json::{Value, json};
use std::collections::BTreeMap;
use std::path::Path;

#[cfg(feature = "plots")]
mod draw;
#[cfg(feature = "plots")]
mod timeline;

/// The study's plots in `dir`; how many files were written.
pub fn study_plots(dir: &Path, rows: &[Row]) -> Result<usize, Failure> {
    let methods = methods_in(rows);
    let mut figures: Vec<Figure> = Vec::new();
    // Distributions over the paper's setting (prior knowledge) when the study has it.
    let prior: Vec<Row> = rows
        .iter()
        .filter(|r| r.knowledge == "prior")
        .cloned()
        .collect();
    let noise = truth_by_noise(rows, &methods);
    let rows = if prior.is_empty() { rows } else { &prior[..] };
    let by_method = |f: &dyn Fn(&Row) -> Option<f64>| -> Vec<(String, Vec<f64>)> {
        methods
            .iter()
            .map(|m| {
                let v = rows
                    .iter()
                    .filter(|r| &r.method == m)
                    .filter_map(f)
                    .collect();
                (m.clone(), v)
            })
            .collect()
    };
    figures.push(Figure::Boxes {
        name: "min-success".into(),
        title: "Min task success per method (prior knowledge)".into(),
        y_label: "min_m P_m".into(),
        groups: by_method(&|r| Some(r.min_success)),
    });
    let ratios = by_method(&|r| r.ratio_to_optimum);
    if ratios.iter().any(|(_, v)| !v.is_empty()) {
        figures.push(Figure::Cdf {
            name: "ratio-cdf".into(),
            title: "Ratio of min success to the exact optimum".into(),
            x_label: "min success / optimum".into(),
            series: ratios,
        });
    }
    if noise.iter().any(|(_, pts)| pts.len() > 1) {
        figures.push(Figure::Lines {
            name: "truth-vs-noise".into(),
            title: "Ground truth: all tasks met with the robots' true traits".into(),
            x_label: "observation noise (sd; 0 = prior knowledge)".into(),
            y_label: "share of runs with every task met".into(),
            series: noise,
        });
    }
    figures.extend(gap_figure(rows));
    write_all(dir, &figures)
}

/// The auction against its centralized twin and the optimum, per family (None if no
/// family has all three).
fn gap_figure(rows: &[Row]) -> Option<Figure> {
    let gap = gap_by_family(rows);
    (!gap.is_empty()).then(|| Figure::Bars {
        name: "gap-per-family".into(),
        title: "Decentralized (auction) against centralized, per family".into(),
        y_label: "mean min success / optimum".into(),
        categories: gap.iter().map(|(f, _)| f.clone()).collect(),
        // The methods as the CLI names them, and what each is.
        series: [
            "auction (the swarm)",
            "greedy (one search, centralized)",
            "exact (the optimum)",
        ]
        .iter()
        .enumerate()
        .map(|(k, m)| (m.to_string(), gap.iter().map(|(_, v)| v[k]).collect()))
        .collect(),
    })
}

/// Methods in the order the rows first name them, auction first.
fn methods_in(rows: &[Row]) -> Vec<String> {
    let mut v: Vec<String> = Vec::new();
    for r in rows {
        if !v.contains(&r.method) {
            v.push(r.method.clone());
        }
    }
    v.sort_by_key(|m| (m != "auction", m != "exact", m != "greedy"));
    v
}

/// Per method, (noise, share of rows whose realized traits met every task), over the
/// instances measured at all (independent-model ones), so every point has the same ones.
fn truth_by_noise(rows: &[Row], methods: &[String]) -> Vec<(String, Vec<(f64, f64)>)> {
    let measured: std::collections::HashSet<&str> = rows
        .iter()
        .filter(|r| r.knowledge == "measured")
        .map(|r| r.instance.as_str())
        .collect();
    methods
        .iter()
        .map(|m| {
            let mut by: BTreeMap<u64, (u64, u64)> = BTreeMap::new();
            for r in rows
                .iter()
                .filter(|r| &r.method == m && measured.contains(r.instance.as_str()))
            {
                let e = by.entry(r.obs_noise.to_bits()).or_default();
                e.0 += u64::from(r.realized_all_met);
                e.1 += 1;
            }
            let mut pts: Vec<(f64, f64)> = by
                .into_iter()
                .map(|(k, (met, n))| (f64::from_bits(k), met as f64 / n as f64))
                .collect();
            pts.sort_by(|a, b| a.0.total_cmp(&b.0));
            (m.clone(), pts)
        })
        .collect()
}

/// Per family, the mean ratio to the optimum of auction, greedy and exact (prior rows).
fn gap_by_family(rows: &[Row]) -> Vec<(String, [f64; 3])> {
    let mut by: BTreeMap<String, [Vec<f64>; 3]> = BTreeMap::new();
    for r in rows.iter().filter(|r| r.knowledge == "prior") {
        let k = match r.method.as_str() {
            "auction" => 0,
            "greedy" => 1,
            "exact" => 2,
            _ => continue,
        };
        if let Some(x) = r.ratio_to_optimum {
            by.entry(r.family.clone()).or_default()[k].push(x);
        }
    }
    by.into_iter()
        .filter(|(_, v)| !v[0].is_empty())
        .map(|(f, v)| {
            let mean = |x: &Vec<f64>| {
                if x.is_empty() {
                    0.0
                } else {
                    x.iter().sum::<f64>() / x.len() as f64
                }
            };
            (f, [mean(&v[0]), mean(&v[1]), mean(&v[2])])
        })
        .collect()
}

/// `rata bench swarm`'s plots: latency and auction time against robots, a line per transport
/// and wait mode, and each configuration's round split into compute and communication.
pub fn bench_plots(dir: &Path, rows: &[SwarmRow]) -> Result<(), Failure> {
    let mut keys: Vec<(String, String)> = Vec::new();
    for r in rows {
        let k = (r.transport.clone(), r.wait.clone());
        if !keys.contains(&k) {
            keys.push(k);
        }
    }
    let series = |f: &dyn Fn(&SwarmRow) -> f64| -> Vec<(String, Vec<(f64, f64)>)> {
        keys.iter()
            .map(|(t, w)| {
                let mut by: BTreeMap<u32, Vec<f64>> = BTreeMap::new();
                for r in rows.iter().filter(|r| &r.transport == t && &r.wait == w) {
                    by.entry(r.robots).or_default().push(f(r));
                }
                let pts = by
                    .into_iter()
                    .map(|(n, v)| (n as f64, v.iter().sum::<f64>() / v.len() as f64))
                    .collect();
                (format!("{t}, {w}"), pts)
            })
            .collect()
    };
    let figures = vec![
        Figure::Lines {
            name: "latency".into(),
            title: "Broadcast to bid received, median (auctioneer's clock)".into(),
            x_label: "robots".into(),
            y_label: "latency p50 (us)".into(),
            series: series(&|r| r.latency_p50_us),
        },
        Figure::Lines {
            name: "auction-time".into(),
            title: "Auction time, first round to the final allocation".into(),
            x_label: "robots".into(),
            y_label: "auction (ms)".into(),
            series: series(&|r| r.auction_s * 1e3),
        },
        round_split(rows),
    ];
    write_all(dir, &figures).map(|_| ())
}

/// `rata bench hosts`' plots against robots, both axes log: start-up beside its floor, the
/// auction beside one host's, bytes per round, and memory per robot and gateway.
pub fn hosts_plots(dir: &Path, rows: &[crate::bench_hosts::HostsRow]) -> Result<(), Failure> {
    let line = |name: &str, f: &dyn Fn(&crate::bench_hosts::HostsRow) -> f64| {
        let pts = rows.iter().map(|r| (r.robots as f64, f(r))).collect();
        (name.to_string(), pts)
    };
    let robots = rows.first().map_or(0, |r| r.one_host_robots);
    let one_host = format!("one host, {robots} robots (iceoryx2)");
    let figure = |name: &str, title: &str, y_label: &str, series| Figure::LogLines {
        name: name.into(),
        title: title.into(),
        x_label: "robots (5 hosts)".into(),
        y_label: y_label.into(),
        series,
    };
    let figures = vec![
        figure(
            "startup",
            "Start-up over hosts, and spawning as many bare processes",
            "seconds",
            vec![
                line("start-up (every robot registered)", &|r| r.startup_s),
                line("spawn and reap bare processes", &|r| r.spawn_floor_s),
            ],
        ),
        figure(
            "auction",
            "The auction over hosts, and one host's over iceoryx2",
            "seconds",
            vec![
                line("auction over hosts", &|r| r.auction_s),
                line(&one_host, &|r| r.one_host_auction_s),
            ],
        ),
        figure(
            "bytes-per-round",
            "Bytes crossing hosts per round",
            "bytes",
            vec![
                line("the round, to the hosts", &|r| r.round_bytes_out),
                line("the bids, from the hosts", &|r| r.round_bytes_in),
            ],
        ),
        figure(
            "memory",
            "Memory: PSS per robot, per gateway and of the auctioneer; /dev/shm per host",
            "kB",
            vec![
                line("PSS per robot", &|r| r.robot_pss_kb),
                line("PSS per gateway", &|r| r.gateway_pss_kb),
                line("PSS of the auctioneer", &|r| r.auctioneer_pss_mb * 1024.0),
                line("/dev/shm per host", &|r| r.shm_mb_per_host * 1024.0),
            ],
        ),
    ];
    write_all(dir, &figures).map(|_| ())
}

/// The mean round split into bid computation and communication, a bar per robot count,
/// transport and wait mode.
fn round_split(rows: &[SwarmRow]) -> Figure {
    let mut configs: Vec<(u32, String, String)> = Vec::new();
    for r in rows {
        let k = (r.robots, r.transport.clone(), r.wait.clone());
        if !configs.contains(&k) {
            configs.push(k);
        }
    }
    let mean_of = |f: &dyn Fn(&SwarmRow) -> f64| -> Vec<f64> {
        configs
            .iter()
            .map(|k| {
                let v: Vec<f64> = rows
                    .iter()
                    .filter(|r| r.robots == k.0 && r.transport == k.1 && r.wait == k.2)
                    .map(f)
                    .collect();
                v.iter().sum::<f64>() / v.len().max(1) as f64
            })
            .collect()
    };
    // Short labels: twelve bars must stay readable.
    let short = |t: &str| if t == "iceoryx2" { "iox2" } else { "chan" };
    Figure::Stacked {
        name: "round-split".into(),
        title: "Mean round: bid computation and communication (iox2: iceoryx2, chan: channels)"
            .into(),
        y_label: "us per round".into(),
        categories: configs
            .iter()
            .map(|(n, t, w)| format!("{n} {} {w}", short(t)))
            .collect(),
        series: vec![
            ("bid compute".into(), mean_of(&|r| r.compute_us)),
            ("communication".into(), mean_of(&|r| r.communication_us)),
        ],
    }
}

/// One figure, before it is drawn.
#[cfg_attr(not(feature = "plots"), allow(dead_code))]
pub enum Figure {
    /// Box plots, one per group (quartiles, median, whiskers to min and max).
    Boxes {
        name: String,
        title: String,
        y_label: String,
        groups: Vec<(String, Vec<f64>)>,
    },
    /// Empirical CDFs, one line per series.
    Cdf {
        name: String,
        title: String,
        x_label: String,
        series: Vec<(String, Vec<f64>)>,
    },
    Lines {
        name: String,
        title: String,
        x_label: String,
        y_label: String,
        series: Vec<(String, Vec<(f64, f64)>)>,
    },
    /// Lines on log axes both ways (sizes and costs over decades).
    LogLines {
        name: String,
        title: String,
        x_label: String,
        y_label: String,
        series: Vec<(String, Vec<(f64, f64)>)>,
    },
    /// Ratios to a reference, drawn as what they miss of it (1 - ratio) on a log axis, so
    /// that 0.99, 0.999 and 1 stay apart; a ratio of 1 (or within `SHORTFALL_FLOOR`) sits
    /// on the floor.
    Shortfall {
        name: String,
        title: String,
        x_label: String,
        series: Vec<(String, Vec<(f64, f64)>)>,
    },
    /// Stacked bars: per category, the series on top of each other.
    Stacked {
        name: String,
        title: String,
        y_label: String,
        categories: Vec<String>,
        series: Vec<(String, Vec<f64>)>,
    },
    /// Grouped bars: per category, one bar per series.
    Bars {
        name: String,
        title: String,
        y_label: String,
        categories: Vec<String>,
        series: Vec<(String, Vec<f64>)>,
    },
}

#[cfg(feature = "plots")]
fn write_all(dir: &Path, figures: &[Figure]) -> Result<usize, Failure> {
    for f in figures {
        draw::figure(dir, f)
            .map_err(|e| Failure::Runtime(format!("plot {}: {e}", dir.display())))?;
    }
    Ok(2 * figures.len())
}

#[cfg(not(feature = "plots"))]
fn write_all(_dir: &Path, figures: &[Figure]) -> Result<usize, Failure> {
    if !figures.is_empty() {
        eprintln!("rata: built without the plots feature: no plots written");
    }
    Ok(0)
}

/// The paper's figures beside ours: per-task and min success of each method over its 100
/// instances, and the emergency-response Monte Carlo bars. Returns the numbers drawn.
pub fn paper_figures(dir: &Path, rows: &[Row], instances: &[Instance]) -> Result<Value, Failure> {
    // Ours (the study's rows) against the paper's reported results, method by method.
    let pairs = [
        ("exact", "risk_adaptive"),
        ("risk-neutral", "risk_neutral"),
        ("risk-averse", "risk_averse"),
        ("random", "random"),
    ];
    let by_name: BTreeMap<&str, &Instance> = instances
        .iter()
        .map(|i| (i.scenario.name.as_str(), i))
        .collect();
    let (mut task_groups, mut min_groups) = (Vec::new(), Vec::new());
    let mut numbers = serde_json::Map::new();
    for (ours, theirs) in pairs {
        let [task_ours, min_ours, task_paper, min_paper] =
            beside_paper(rows, &by_name, ours, theirs)?;
        if task_ours.is_empty() {
            continue;
        }
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
        numbers.insert(
            ours.into(),
            json!({"points_task": task_ours.len(), "points_min": min_ours.len(),
                   "mean_task_success": mean(&task_ours), "mean_min_success": mean(&min_ours),
                   "paper_mean_task_success": mean(&task_paper), "paper_mean_min_success": mean(&min_paper)}),
        );
        let short = theirs.trim_start_matches("risk_");
        task_groups.push((format!("{short} (ours)"), task_ours));
        task_groups.push((format!("paper {short}"), task_paper));
        min_groups.push((format!("{short} (ours)"), min_ours));
        min_groups.push((format!("paper {short}"), min_paper));
    }
    let bars = emergency_bars()?;
    let figures = paper_set(task_groups, min_groups, &bars);
    write_all(dir, &figures)?;
    numbers.insert(
        "emergency_response".into(),
        json!(bars.iter().map(|(n, v, x)| json!({"method": n, "task_1": v[0], "task_2": v[1], "both": v[2], "assignment": x})).collect::<Vec<_>>()),
    );
    Ok(Value::Object(numbers))
}

/// The paper's figures: per-task and min success, ours beside the paper's, and the
/// emergency-response bars.
fn paper_set(
    task_groups: Vec<(String, Vec<f64>)>,
    min_groups: Vec<(String, Vec<f64>)>,
    bars: &[(String, [f64; 3], Value)],
) -> Vec<Figure> {
    vec![
        Figure::Boxes {
            name: "paper-task-success".into(),
            title: "Per-task success, 300 points per method (ours beside the paper's)".into(),
            y_label: "P_m".into(),
            groups: task_groups,
        },
        Figure::Boxes {
            name: "paper-min-success".into(),
            title: "Min task success, 100 points per method (ours beside the paper's)".into(),
            y_label: "min_m P_m".into(),
            groups: min_groups,
        },
        Figure::Bars {
            name: "emergency-response".into(),
            title: "Emergency response: Monte Carlo success, 10,000 samples".into(),
            y_label: "success rate".into(),
            categories: vec!["task 1".into(), "task 2".into(), "both".into()],
            series: bars
                .iter()
                .map(|(n, v, _)| (n.clone(), v.to_vec()))
                .collect(),
        },
    ]
}

/// One of our methods (`ours`, the study's rows of seed 0, prior knowledge) beside the
/// paper's (`theirs`) over the same instances: per-task successes and min successes, ours
/// then the paper's.
fn beside_paper(
    rows: &[Row],
    by_name: &BTreeMap<&str, &Instance>,
    ours: &str,
    theirs: &str,
) -> Result<[Vec<f64>; 4], Failure> {
    let [mut task_ours, mut min_ours, mut task_paper, mut min_paper] = [(); 4].map(|_| Vec::new());
    let mine = rows
        .iter()
        .filter(|r| r.method == ours && r.seed == 0 && r.knowledge == "prior");
    for r in mine {
        let Some(inst) = by_name.get(r.instance.as_str()) else {
            continue;
        };
        let x = Assignment::from_rows(
            &serde_json::from_str::<Vec<Vec<u32>>>(&r.assignment).unwrap_or_default(),
        )
        .map_err(Failure::Runtime)?;
        let p: Vec<f64> = assignment_log_success(&inst.scenario, &x)
            .iter()
            .map(|l| l.exp())
            .collect();
        min_ours.push(p.iter().copied().fold(1.0, f64::min));
        task_ours.extend(p);
        if let Some(pm) = inst.paper.as_ref().and_then(|p| p.get(theirs)) {
            min_paper.push(pm.task_success.iter().copied().fold(1.0, f64::min));
            task_paper.extend(pm.task_success.iter().copied());
        }
    }
    Ok([task_ours, min_ours, task_paper, min_paper])
}

/// The paper's bars beside ours: 10,000 Monte Carlo samples of each of its allocations
/// (the risk-adaptive one is also exact's), unit variances as its code used, clamped at 0 as
/// its robots were. (Our exactly minimized baselines pick other, tied, allocations.)
fn emergency_bars() -> Result<Vec<(String, [f64; 3], Value)>, Failure> {
    let sc = scenario::from_toml_str(
        include_str!("../../scenarios/emergency-response-unit-variance.toml"),
        "built-in emergency-response-unit-variance",
    )
    .map_err(|e| Failure::Runtime(e.to_string()))?
    .scenario;
    let exact = solvers::solve(&sc, Method::Exact, &Options::default())?;
    let mut out = Vec::new();
    for (name, rows) in [
        ("risk-adaptive (exact)", exact.assignment.rows()),
        ("risk-neutral", vec![vec![5, 3], vec![1, 6]]),
        ("risk-averse", vec![vec![4, 3], vec![2, 6]]),
    ] {
        let x = Assignment::from_rows(&rows).map_err(Failure::Runtime)?;
        let mc = montecarlo::simulate(&sc, &x, 10_000, 0, true);
        out.push((
            format!("{name}, ours"),
            [mc.task_rate[0], mc.task_rate[1], mc.all_rate],
            json!(rows),
        ));
    }
    // Each beside the paper's bar for it.
    let paper = [
        ("paper risk-adaptive", [0.79, 0.77, 0.61]),
        ("paper risk-neutral", [0.79, 0.36, 0.29]),
        ("paper risk-averse", [0.53, 0.53, 0.28]),
    ];
    for (k, (name, v)) in paper.into_iter().enumerate() {
        out.insert(2 * k + 1, (name.into(), v, Value::Null));
    }
    Ok(out)
}

/// `rata bench quality`'s plots: the auction's ratio to the reference (the optimum, or its
/// certified bound) against the swarm's size, median and least over the instances, a line
/// per family and stages.
pub fn quality_plots(
    dir: &Path,
    lines: &[rata_core::bench::quality::QualityLine],
) -> Result<(), Failure> {
    let mut keys: Vec<(String, String)> = Vec::new();
    for l in lines {
        let k = (l.family.clone(), l.stages.clone());
        if !keys.contains(&k) {
            keys.push(k);
        }
    }
    let series = |pick: fn(&rata_solvers::stats::Summary) -> f64| {
        keys.iter()
            .map(|(family, stages)| {
                let name = if stages == "all" {
                    "one search"
                } else {
                    "restarts"
                };
                let pts = lines
                    .iter()
                    .filter(|l| &l.family == family && &l.stages == stages)
                    .filter_map(|l| l.ratio.map(|r| (l.robots as f64, pick(&r))))
                    .collect();
                (format!("{family}, {name}"), pts)
            })
            .collect()
    };
    let figures = vec![
        Figure::Shortfall {
            name: "quality-median".into(),
            title: "What the auction's min success misses of the reference's, median".into(),
            x_label: "robots".into(),
            series: series(|s| s.median),
        },
        Figure::Shortfall {
            name: "quality-min".into(),
            title: "What the auction's min success misses of the reference's, worst".into(),
            x_label: "robots".into(),
            series: series(|s| s.min),
        },
    ];
    write_all(dir, &figures).map(|_| ())
}

/// The first `rounds` rounds of a trace as `timeline.svg` and `timeline.png` in `dir`.
pub fn timeline(
    trace: &rata_core::trace::chrome::TraceFile,
    dir: &Path,
    rounds: u32,
    rows: usize,
) -> Result<(), Failure> {
    let t =
        rata_core::trace::timeline::first_rounds(trace, rounds, rows).map_err(Failure::BadInput)?;
    std::fs::create_dir_all(dir)
        .map_err(|e| Failure::Runtime(format!("--out {}: {e}", dir.display())))?;
    #[cfg(feature = "plots")]
    {
        timeline::draw(dir, &t)
            .map_err(|e| Failure::Runtime(format!("plot {}: {e}", dir.display())))?;
        println!("{}", dir.join("timeline.png").display());
    }
    #[cfg(not(feature = "plots"))]
    {
        let _ = t;
        eprintln!("rata: built without the plots feature: no plots written");
    }
    Ok(())
}

/// An attrition study's figures, two per family: mean min success against the fraction
/// of the swarm lost, a line per method; and the share of tasks the auction's repaired
/// allocation leaves short in expectation.
pub fn attrition_plots(dir: &Path, summary: &serde_json::Value) -> Result<usize, Failure> {
    let groups = summary["groups"].as_array().cloned().unwrap_or_default();
    let mut families: Vec<String> = groups
        .iter()
        .filter_map(|g| g["family"].as_str().map(String::from))
        .collect();
    families.dedup();
    let figures: Vec<Figure> = families
        .iter()
        .flat_map(|family| {
            let line = |method: &str, field: &str| {
                let points = groups.iter().filter(|g| {
                    g["family"].as_str() == Some(family) && g["method"].as_str() == Some(method)
                });
                let at =
                    |g: &serde_json::Value| Some((g["attrition"].as_f64()?, g[field].as_f64()?));
                points.filter_map(at).collect::<Vec<_>>()
            };
            // The auction last, drawn over the re-optimum it meets.
            let methods = rata_core::study::attrition::METHODS.iter().rev();
            let series = methods.map(|m| (name_of(m).to_string(), line(m, "min_success")));
            let short = (
                "tasks short in expectation (auction's allocation)".to_string(),
                line("auction", "short_in_expectation"),
            );
            [
                Figure::Lines {
                    name: format!("attrition-{family}"),
                    title: format!("Min task success as robots are lost ({family})"),
                    x_label: "robots lost (fraction of the swarm)".into(),
                    y_label: "min_m P_m (mean over instances and seeds)".into(),
                    series: series.filter(|(_, p)| !p.is_empty()).collect(),
                },
                Figure::Lines {
                    name: format!("attrition-short-{family}"),
                    title: format!("Tasks short in expectation as robots are lost ({family})"),
                    x_label: "robots lost (fraction of the swarm)".into(),
                    y_label: "share of tasks (mean over instances and seeds)".into(),
                    series: vec![short],
                },
            ]
        })
        .collect();
    write_all(dir, &figures)
}

fn name_of(method: &str) -> &str {
    match method {
        "auction" => "auction (risk-adaptive, repaired live)",
        "reference" => "exact re-optimum (or its bound)",
        "risk-neutral" => "risk-neutral, re-solved",
        "risk-averse" => "risk-averse, re-solved",
        _ => "nothing done",
    }
}

/// A mission's min success event by event (mission.svg and .png in `dir`), on a log scale
/// (ln): the swarm's allocation after each repair, nothing done after each event, the
/// reference, and the risk-neutral and risk-averse allocations re-solved centrally.
/// Events, not seconds, across: a mission's repairs take milliseconds, its waits anything.
pub fn mission_plot(
    dir: &Path,
    r: &rata_core::mission::report::MissionReport,
) -> Result<(), Failure> {
    use rata_core::mission::report::Row;
    std::fs::create_dir_all(dir)
        .map_err(|e| Failure::Runtime(format!("--plots {}: {e}", dir.display())))?;
    let rows: Vec<&Row> = std::iter::once(&r.start).chain(&r.events).collect();
    let series = |name: &str, y: &dyn Fn(&Row) -> Option<f64>| {
        let at = |(k, row): (usize, &&Row)| y(row).filter(|l| l.is_finite()).map(|l| (k as f64, l));
        (
            name.to_string(),
            rows.iter().enumerate().filter_map(at).collect::<Vec<_>>(),
        )
    };
    let figure = Figure::Lines {
        name: "mission".into(),
        title: format!("Min task success through the mission ({})", r.mission),
        x_label: "event (0: the first allocation)".into(),
        y_label: "ln min_m P_m".into(),
        series: [
            series("reference", &|row| {
                row.checked.reference.as_ref().map(|x| x.min_log_success)
            }),
            series("nothing done", &|row| row.damaged_min_log_success),
            series("risk-neutral", &|row| {
                row.checked.risk_neutral_min_log_success
            }),
            series("risk-averse", &|row| {
                row.checked.risk_averse_min_log_success
            }),
            // Last, so that it is drawn over the reference it meets.
            series("auction (repaired)", &|row| row.min_log_success),
        ]
        .into_iter()
        // A series beyond every budget (the baselines' dynamic program at swarm scale).
        .filter(|(_, points)| !points.is_empty())
        .collect(),
    };
    write_all(dir, &[figure]).map(|_| ())
}
