//! `rata bench hop` and `rata bench swarm`: latency down to the IPC floor; `rata bench
//! quality` (in `quality`): the auction against the optimum at swarm scale.

use crate::{Failure, output, plots};
use rata_core::bench::hop::{self, Hop, HopTransport};
use rata_core::bench::swarm::{self as bench_swarm, SwarmRow};
use rata_core::bench::{self, Wait};
use rata_core::swarm::TransportKind;
use serde_json::{Value, json};
use std::path::{Path, PathBuf};
use std::sync::atomic::Ordering;

#[derive(clap::Subcommand)]
pub enum Command {
    /// Round-trip ping-pong between two processes (threads for channels)
    Hop(HopArgs),
    /// Sweep the swarm over robot counts, transports and wait modes
    Swarm(SwarmArgs),
    /// The auction against the optimum (or its certified bound) per family and swarm size
    Quality(crate::quality::QualityArgs),
    /// The far side of `bench hop` (started by it)
    #[command(hide = true)]
    HopPeer(PeerArgs),
}

#[derive(clap::Args)]
pub struct HopArgs {
    /// iceoryx2, channels or uds (a Unix-domain socket: the OS reference point)
    #[arg(long, value_delimiter = ',', default_value = "iceoryx2,channels,uds")]
    transport: Vec<HopTransport>,
    /// event (sleep until woken) or spin (busy-poll)
    #[arg(long, value_delimiter = ',', default_value = "event,spin")]
    wait: Vec<Wait>,
    /// Message sizes in bytes (at least 8)
    #[arg(long, value_delimiter = ',', default_value = "64,1024,65536")]
    size: Vec<usize>,
    /// Round trips measured per configuration (after a tenth as many for warm-up)
    #[arg(long, default_value_t = 10_000)]
    iterations: u64,
    /// Listeners on the event the initiator notifies (iceoryx2, event mode): the peer's and K-1 idle ones
    #[arg(long, default_value_t = 1)]
    listeners: usize,
    /// CPUs for the initiator and the peer, e.g. 0,1
    #[arg(long, value_delimiter = ',')]
    pin: Vec<usize>,
    /// Print one JSON document instead of the table
    #[arg(long)]
    json: bool,
    /// Write results.json and an HDR percentile file per configuration here
    #[arg(long)]
    out: Option<PathBuf>,
}

#[derive(clap::Args)]
pub struct PeerArgs {
    #[arg(long)]
    transport: HopTransport,
    #[arg(long)]
    wait: Wait,
    #[arg(long)]
    size: usize,
    #[arg(long, default_value_t = 1)]
    listeners: usize,
    #[arg(long)]
    pin: Option<usize>,
    #[arg(long)]
    id: String,
}

#[derive(clap::Args)]
pub struct SwarmArgs {
    /// Robot counts (15: the default swarm; others: the swarm family's first instance)
    #[arg(long, value_delimiter = ',', default_value = "15,100,1000")]
    robots: Vec<u32>,
    #[arg(long, value_delimiter = ',', default_value = "iceoryx2,channels")]
    transport: Vec<TransportKind>,
    /// How the auctioneer waits for bids: event or spin
    #[arg(long, value_delimiter = ',', default_value = "event,spin")]
    wait: Vec<Wait>,
    #[arg(long, default_value_t = 1)]
    repeat: u32,
    /// Auction stages (see `rata run --help`); default all, one local search, the auction
    /// latency work measures (restarts, `rata run`'s default, runs ten times the rounds)
    #[arg(long, default_value = "all")]
    stages: rata_core::bidding::Stages,
    /// Round trips of the hop measured beside the swarm, for the floor
    #[arg(long, default_value_t = 5000)]
    hop_iterations: u64,
    /// Write results.csv, results.json and plots/ here
    #[arg(long)]
    out: Option<PathBuf>,
    /// Print one JSON document instead of the table
    #[arg(long)]
    json: bool,
    /// Run nothing: redraw DIR/plots from DIR/results.json of an earlier sweep
    #[arg(long, value_name = "DIR", conflicts_with = "out")]
    replot: Option<PathBuf>,
}

pub fn run(c: Command) -> Result<(), Failure> {
    match c {
        Command::Hop(a) => hop_command(a),
        Command::Swarm(a) => swarm_command(a),
        Command::Quality(a) => crate::quality::run(a),
        Command::HopPeer(a) => {
            // SAFETY: prctl with PR_SET_PDEATHSIG only sets this process's death signal.
            unsafe {
                libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL);
            }
            let h = Hop {
                transport: a.transport,
                wait: a.wait,
                size: a.size,
                iterations: 0,
                warmup: 0,
                listeners: a.listeners,
                pin: a.pin.map(|b| (b, b)),
            };
            let id = u64::from_str_radix(&a.id, 16)
                .map_err(|e| Failure::BadInput(format!("--id: {e}")))?;
            hop::peer(&h, id).map_err(Failure::Runtime)
        }
    }
}

fn spawn_peer(h: &Hop) -> impl Fn(u64) -> Result<std::process::Child, String> + '_ {
    move |id| {
        let mut cmd =
            std::process::Command::new(std::env::current_exe().map_err(|e| e.to_string())?);
        cmd.args([
            "bench",
            "hop-peer",
            "--transport",
            h.transport.name(),
            "--wait",
            h.wait.name(),
        ])
        .args([
            "--size",
            &h.size.to_string(),
            "--listeners",
            &h.listeners.to_string(),
        ])
        .args(["--id", &format!("{id:016x}")]);
        if let Some((_, b)) = h.pin {
            cmd.args(["--pin", &b.to_string()]);
        }
        cmd.spawn().map_err(|e| format!("start the hop peer: {e}"))
    }
}

/// Percentiles of a round-trip histogram (ns) in microseconds.
fn rtt_json(h: &hdrhistogram::Histogram<u64>) -> Value {
    let us = |q: f64| h.value_at_quantile(q) as f64 / 1e3;
    json!({"p50": us(0.5), "p90": us(0.9), "p99": us(0.99), "p999": us(0.999), "max": h.max() as f64 / 1e3,
           "mean": h.mean() / 1e3})
}

/// The HDR histogram's percentile distribution (the `.hgrm` text HdrHistogram's plotter reads).
fn hgrm(h: &hdrhistogram::Histogram<u64>) -> String {
    let mut s = String::from("       Value     Percentile TotalCount 1/(1-Percentile)\n\n");
    for v in h.iter_quantiles(2) {
        let q = v.quantile_iterated_to();
        let inv = if q < 1.0 {
            format!("{:.2}", 1.0 / (1.0 - q))
        } else {
            "inf".into()
        };
        s += &format!(
            "{:12.3} {:14.12} {:10} {:>14}\n",
            v.value_iterated_to() as f64 / 1e3,
            q,
            v.count_since_last_iteration(),
            inv
        );
    }
    s += &format!(
        "#[Mean = {:.3}, StdDeviation = {:.3}]\n#[Max = {:.3}, Total count = {}]\n#[Unit: microseconds, round trip]\n",
        h.mean() / 1e3,
        h.stdev() / 1e3,
        h.max() as f64 / 1e3,
        h.len()
    );
    s
}

fn pin_of(pin: &[usize]) -> Result<Option<(usize, usize)>, Failure> {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    match pin {
        [] => Ok(None),
        [a, b] if *a < cores && *b < cores => Ok(Some((*a, *b))),
        _ => Err(Failure::BadInput(format!(
            "--pin: two CPUs below {cores}, got {pin:?}"
        ))),
    }
}

/// Measures one configuration.
pub fn measure(h: &Hop) -> Result<hdrhistogram::Histogram<u64>, String> {
    hop::run(
        h,
        hop::BENCH_RUNS | (rand::random::<u64>() >> 16),
        &spawn_peer(h),
    )
}

fn hop_command(a: HopArgs) -> Result<(), Failure> {
    if a.iterations == 0 || a.iterations > 100_000_000 {
        return Err(Failure::BadInput(format!(
            "--iterations: must be 1 to 1e8, got {}",
            a.iterations
        )));
    }
    if let Some(s) = a
        .size
        .iter()
        .find(|&&s| !(hop::MIN_SIZE..=1 << 24).contains(&s))
    {
        return Err(Failure::BadInput(format!(
            "--size: each from {} to 16777216 bytes, got {s}",
            hop::MIN_SIZE
        )));
    }
    if a.listeners == 0 || a.listeners > 256 {
        return Err(Failure::BadInput(format!(
            "--listeners: must be 1 to 256, got {}",
            a.listeners
        )));
    }
    let pin = pin_of(&a.pin)?;
    let load_before = bench::load();
    let mut results = Vec::new();
    let mut configs: Vec<Hop> = Vec::new();
    for &transport in &a.transport {
        for &wait in &a.wait {
            for &size in &a.size {
                configs.push(Hop {
                    transport,
                    wait,
                    size,
                    iterations: a.iterations,
                    warmup: (a.iterations / 10).max(100),
                    listeners: if transport == HopTransport::Iceoryx2 {
                        a.listeners
                    } else {
                        1
                    },
                    pin,
                });
            }
        }
    }
    let bar = crate::console::progress_bar(configs.len() as u64, "", false);
    if let Some(dir) = &a.out {
        std::fs::create_dir_all(dir)
            .map_err(|e| Failure::Runtime(format!("--out {}: {e}", dir.display())))?;
    }
    for h in &configs {
        bar.set_message(format!("{} {} {} B", h.transport.name(), h.wait, h.size));
        let hist = measure(h).map_err(|e| {
            Failure::Runtime(format!(
                "{} {} {} B: {e}",
                h.transport.name(),
                h.wait,
                h.size
            ))
        })?;
        if let Some(dir) = &a.out {
            let f = dir.join(format!(
                "hop-{}-{}-{}.hgrm",
                h.transport.name(),
                h.wait,
                h.size
            ));
            output::write_atomically(&f, hgrm(&hist).as_bytes())?;
        }
        results.push(json!({"transport": h.transport.name(), "wait": h.wait, "size": h.size,
            "iterations": h.iterations, "listeners": h.listeners, "pin": h.pin.map(|(a, b)| vec![a, b]),
            "rtt_us": rtt_json(&hist)}));
        bar.inc(1);
    }
    bar.finish_and_clear();
    let doc = json!({"machine": bench::machine(load_before, bench::load()), "results": results});
    if let Some(dir) = &a.out {
        output::write_atomically(
            &dir.join("results.json"),
            (serde_json::to_string_pretty(&doc).expect("JSON") + "\n").as_bytes(),
        )?;
    }
    if a.json {
        println!("{doc}");
        return Ok(());
    }
    let mut table = vec![
        [
            "transport",
            "wait",
            "size B",
            "p50 us",
            "p90 us",
            "p99 us",
            "p99.9 us",
            "max us",
        ]
        .map(String::from)
        .to_vec(),
    ];
    for r in doc["results"].as_array().into_iter().flatten() {
        let f = |k: &str| format!("{:.2}", r["rtt_us"][k].as_f64().unwrap_or(f64::NAN));
        table.push(vec![
            r["transport"].as_str().unwrap_or("").into(),
            r["wait"].as_str().unwrap_or("").into(),
            r["size"].to_string(),
            f("p50"),
            f("p90"),
            f("p99"),
            f("p999"),
            f("max"),
        ]);
    }
    println!(
        "round trip, {} iterations per configuration after warm-up",
        a.iterations
    );
    print!("{}", crate::report::table(&table));
    Ok(())
}

/// The floor of a round, from hops measured in the same run: bidders x one-way hop (the
/// wake-ups of each bidder, one after another) + one hop back + the bid computation.
fn floor_us(row: &SwarmRow, one_way_us: f64) -> f64 {
    row.mean_bidders * one_way_us + one_way_us + row.compute_us
}

fn swarm_command(a: SwarmArgs) -> Result<(), Failure> {
    if let Some(dir) = &a.replot {
        return replot(dir);
    }
    if a.repeat == 0 || a.repeat > 100 {
        return Err(Failure::BadInput(format!(
            "--repeat: must be 1 to 100, got {}",
            a.repeat
        )));
    }
    if let Some(n) = a
        .robots
        .iter()
        .find(|&&n| !(4..=rata_core::swarm::MAX_ROBOTS).contains(&n))
    {
        return Err(Failure::BadInput(format!(
            "--robots: each from 4 to {}, got {n}",
            rata_core::swarm::MAX_ROBOTS
        )));
    }
    let interrupted = crate::console::interrupted_flag()?;
    let load_before = bench::load();
    // The hops the floor is made of, measured in this run: each transport and wait mode,
    // 64 bytes (a bid is about that).
    let mut one_way = std::collections::BTreeMap::new();
    for &t in &a.transport {
        for &wait in &a.wait {
            let transport = match t {
                TransportKind::Iceoryx2 => HopTransport::Iceoryx2,
                TransportKind::Channels => HopTransport::Channels,
                TransportKind::Zenoh => HopTransport::Zenoh,
            };
            let h = Hop {
                transport,
                wait,
                size: 64,
                iterations: a.hop_iterations.max(100),
                warmup: 200,
                listeners: 1,
                pin: None,
            };
            let hist = measure(&h).map_err(|e| Failure::Runtime(format!("hop: {e}")))?;
            one_way.insert(
                format!("{} {wait}", t.name()),
                hist.value_at_quantile(0.5) as f64 / 2e3,
            );
        }
    }
    let agent = crate::run::agent_path();
    let mut runs = Vec::new();
    for &n in &a.robots {
        for &t in &a.transport {
            for &w in &a.wait {
                for r in 0..a.repeat {
                    runs.push((n, t, w, r));
                }
            }
        }
    }
    let bar = crate::console::progress_bar(runs.len() as u64, "runs", false);
    let mut rows: Vec<Value> = Vec::new();
    let mut flat: Vec<SwarmRow> = Vec::new();
    for (n, t, w, r) in runs {
        bar.set_message(format!("{n} robots, {}, {w}", t.name()));
        let point = bench_swarm::Point {
            robots: n,
            transport: t,
            wait: w,
            stages: a.stages,
            repeat: r,
        };
        let row = bench_swarm::run(&point, &agent, &interrupted).map_err(Failure::Runtime)?;
        if interrupted.load(Ordering::Relaxed) {
            return Err(Failure::Runtime("interrupted".into()));
        }
        let hop = one_way[&format!("{} {w}", t.name())];
        let floor = floor_us(&row, hop);
        let mut v = serde_json::to_value(&row).expect("JSON");
        v["hop_one_way_us"] = json!(hop);
        v["floor_us"] = json!(floor);
        v["round_over_floor"] = json!(row.round_us / floor);
        rows.push(v);
        flat.push(row);
        bar.inc(1);
    }
    bar.finish_and_clear();
    let doc = json!({"machine": bench::machine(load_before, bench::load()),
                     "hop_one_way_us": one_way, "results": rows});
    if let Some(dir) = &a.out {
        write_swarm_files(dir, &doc, &flat)?;
    }
    if a.json {
        println!("{doc}");
        return Ok(());
    }
    let mut table = vec![
        [
            "robots",
            "transport",
            "wait",
            "start-up s",
            "auction ms",
            "rounds",
            "bidders",
            "round us",
            "compute us",
            "floor us",
            "x floor",
            "p50 us",
            "p99 us",
            "cpu s",
        ]
        .map(String::from)
        .to_vec(),
    ];
    for v in &rows {
        let f = |k: &str, d: usize| format!("{:.*}", d, v[k].as_f64().unwrap_or(f64::NAN));
        table.push(vec![
            v["robots"].to_string(),
            v["transport"].as_str().unwrap_or("").into(),
            v["wait"].as_str().unwrap_or("").into(),
            f("startup_s", 3),
            format!("{:.1}", v["auction_s"].as_f64().unwrap_or(0.0) * 1e3),
            v["rounds"].to_string(),
            f("mean_bidders", 2),
            f("round_us", 1),
            f("compute_us", 1),
            f("floor_us", 1),
            f("round_over_floor", 2),
            f("latency_p50_us", 0),
            f("latency_p99_us", 0),
            f("cpu_s", 2),
        ]);
    }
    println!(
        "one-way hop (64 B, median of the round trip / 2): {}",
        one_way
            .iter()
            .map(|(k, v)| format!("{k} {v:.2} us"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    print!("{}", crate::report::table(&table));
    Ok(())
}

fn replot(dir: &Path) -> Result<(), Failure> {
    let path = dir.join("results.json");
    let text = std::fs::read_to_string(&path)
        .map_err(|e| Failure::BadInput(format!("--replot: {}: {e}", path.display())))?;
    let doc: Value = serde_json::from_str(&text)
        .map_err(|e| Failure::BadInput(format!("--replot: {}: {e}", path.display())))?;
    let rows: Vec<SwarmRow> = serde_json::from_value(doc["results"].clone())
        .map_err(|e| Failure::BadInput(format!("--replot: {}: results: {e}", path.display())))?;
    std::fs::create_dir_all(dir.join("plots"))
        .map_err(|e| Failure::Runtime(format!("{}: {e}", dir.display())))?;
    plots::bench_plots(&dir.join("plots"), &rows)
}

fn write_swarm_files(dir: &Path, doc: &Value, rows: &[SwarmRow]) -> Result<(), Failure> {
    std::fs::create_dir_all(dir.join("plots"))
        .map_err(|e| Failure::Runtime(format!("--out {}: {e}", dir.display())))?;
    output::write_atomically(
        &dir.join("results.json"),
        (serde_json::to_string_pretty(doc).expect("JSON") + "\n").as_bytes(),
    )?;
    let results = doc["results"].as_array().expect("results");
    let columns: Vec<&str> = [
        "robots",
        "transport",
        "wait",
        "repeat",
        "startup_s",
        "auction_s",
        "rounds",
        "mean_bidders",
        "round_us",
        "compute_us",
        "communication_us",
        "hop_one_way_us",
        "floor_us",
        "round_over_floor",
        "latency_p50_us",
        "latency_p99_us",
        "messages",
        "cpu_s",
        "auctioneer_cpu_s",
        "robots_cpu_s",
        "peak_rss_mb",
        "robot_peak_rss_mb",
        "peak_shm_mb",
        "min_success",
    ]
    .to_vec();
    let mut csv = columns.join(",") + "\n";
    for v in results {
        let cells: Vec<String> = columns
            .iter()
            .map(|c| match &v[*c] {
                Value::String(s) => s.clone(),
                other => other.to_string(),
            })
            .collect();
        csv += &(cells.join(",") + "\n");
    }
    output::write_atomically(&dir.join("results.csv"), csv.as_bytes())?;
    plots::bench_plots(&dir.join("plots"), rows)
}
