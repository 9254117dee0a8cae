//! `rata bench hop` and `rata bench swarm`: latency down to the IPC floor; `rata bench
//! quality` (in `quality`): the auction against the optimum at swarm scale.

use crate::{Failure, output, plots};
use rata_core::bench::hop::{self, Hop, HopReport, HopResult, HopTransport};
use rata_core::bench::swarm::{self as bench_swarm, SwarmRow, SwarmSweep, SweepRow};
use rata_core::bench::{self, Wait, histogram, spawn};
use rata_core::swarm::TransportKind;
use serde_json::Value;
use std::collections::BTreeMap;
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
    /// The swarm over emulated hosts (root, zenoh build): start-up, memory, /dev/shm, the
    /// auction and the bytes crossing hosts per round, against robots
    Hosts(crate::bench_hosts::HostsArgs),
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
    stages: rata_proto::bidding::Stages,
    /// Round trips of the hop measured beside the swarm, for the floor
    #[arg(long, default_value_t = 5000)]
    hop_iterations: u64,
    /// Write results.csv, results.json and plots/ here
    #[arg(long)]
    out: Option<PathBuf>,
    /// Write each run's timeline into DIR (ROBOTS-TRANSPORT-WAIT-REPEAT.json; see `rata run
    /// --trace`)
    #[arg(long, value_name = "DIR")]
    trace: Option<PathBuf>,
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
        Command::Hosts(a) => crate::bench_hosts::run(a),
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
    let configs = hop_configs(&a)?;
    let load_before = bench::load();
    if let Some(dir) = &a.out {
        std::fs::create_dir_all(dir)
            .map_err(|e| Failure::Runtime(format!("--out {}: {e}", dir.display())))?;
    }
    let bar = crate::console::progress_bar(configs.len() as u64, "", false);
    let mut results = Vec::new();
    for h in &configs {
        let what = format!("{} {} {} B", h.transport.name(), h.wait, h.size);
        bar.set_message(what.clone());
        let hist = measure(h).map_err(|e| Failure::Runtime(format!("{what}: {e}")))?;
        if let Some(dir) = &a.out {
            let file = format!("hop-{}-{}-{}.hgrm", h.transport.name(), h.wait, h.size);
            output::write_atomically(&dir.join(file), histogram::hgrm(&hist).as_bytes())?;
        }
        results.push(HopResult::new(h, &hist));
        bar.inc(1);
    }
    bar.finish_and_clear();
    let doc = HopReport {
        machine: bench::machine(load_before, bench::load()),
        results,
    };
    if let Some(dir) = &a.out {
        output::write_json(&dir.join("results.json"), &doc)?;
    }
    if a.json {
        crate::output::print_json(&doc);
    } else {
        print_hops(&doc, a.iterations);
    }
    Ok(())
}

/// Every configuration `rata bench hop` measures, after checking the flags.
fn hop_configs(a: &HopArgs) -> Result<Vec<Hop>, Failure> {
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
    let mut configs = Vec::new();
    for &transport in &a.transport {
        for &wait in &a.wait {
            for &size in &a.size {
                let iceoryx2 = transport == HopTransport::Iceoryx2;
                configs.push(Hop {
                    transport,
                    wait,
                    size,
                    iterations: a.iterations,
                    warmup: (a.iterations / 10).max(100),
                    listeners: if iceoryx2 { a.listeners } else { 1 },
                    pin,
                });
            }
        }
    }
    Ok(configs)
}

fn print_hops(doc: &HopReport, iterations: u64) {
    let head = [
        "transport",
        "wait",
        "size B",
        "p50 us",
        "p90 us",
        "p99 us",
        "p99.9 us",
        "max us",
    ];
    let mut table = vec![head.map(String::from).to_vec()];
    for r in &doc.results {
        let t = &r.rtt_us;
        let mut row = vec![r.transport.into(), r.wait.to_string(), r.size.to_string()];
        row.extend([t.p50, t.p90, t.p99, t.p999, t.max].map(|x| format!("{x:.2}")));
        table.push(row);
    }
    println!("round trip, {iterations} iterations per configuration after warm-up");
    print!("{}", crate::report::table(&table));
}

/// The sweep's repeats and robot counts, in range.
fn check_sweep(a: &SwarmArgs) -> Result<(), Failure> {
    if a.repeat == 0 || a.repeat > 100 {
        return Err(Failure::BadInput(format!(
            "--repeat: must be 1 to 100, got {}",
            a.repeat
        )));
    }
    let max = rata_core::swarm::MAX_ROBOTS;
    if let Some(n) = a.robots.iter().find(|&&n| !(4..=max).contains(&n)) {
        return Err(Failure::BadInput(format!(
            "--robots: each from 4 to {max}, got {n}"
        )));
    }
    Ok(())
}

fn swarm_command(a: SwarmArgs) -> Result<(), Failure> {
    if let Some(dir) = &a.replot {
        return replot(dir);
    }
    check_sweep(&a)?;
    if let Some(dir) = &a.trace {
        std::fs::create_dir_all(dir)
            .map_err(|e| Failure::BadInput(format!("--trace {}: {e}", dir.display())))?;
    }
    let interrupted = crate::console::interrupted_flag()?;
    let load_before = bench::load();
    let one_way = floor_hops(&a)?;
    let agent = crate::run::agent_path();
    let points = bench_swarm::points(&a.robots, &a.transport, &a.wait, a.repeat, a.stages);
    let bar = crate::console::progress_bar(points.len() as u64, "runs", false);
    let mut results = Vec::new();
    for point in &points {
        let (t, w) = (point.transport, point.wait);
        bar.set_message(format!("{} robots, {}, {w}", point.robots, t.name()));
        // The start-up's floor, measured beside each run of robots as processes.
        let spawn_floors = (t != TransportKind::Channels)
            .then(|| spawn::floors(&agent, point.robots))
            .transpose()
            .map_err(|e| Failure::Runtime(format!("spawn floor: {e}")))?;
        let row = bench_swarm::run(point, &agent, &interrupted, a.trace.as_deref())
            .map_err(Failure::Runtime)?;
        if interrupted.load(Ordering::Relaxed) {
            return Err(Failure::Runtime("interrupted".into()));
        }
        results.push(SweepRow::new(
            row,
            one_way[&bench_swarm::hop_key(t, w)],
            spawn_floors,
        ));
        bar.inc(1);
    }
    bar.finish_and_clear();
    let doc = SwarmSweep {
        machine: bench::machine(load_before, bench::load()),
        hop_one_way_us: one_way,
        results,
    };
    if let Some(dir) = &a.out {
        write_swarm_files(dir, &doc)?;
    }
    if a.json {
        crate::output::print_json(&doc);
    } else {
        print_sweep(&doc);
    }
    Ok(())
}

/// The one-way hops the floor is made of, measured in this run per transport and wait mode.
fn floor_hops(a: &SwarmArgs) -> Result<BTreeMap<String, f64>, Failure> {
    let mut one_way = BTreeMap::new();
    for &t in &a.transport {
        for &wait in &a.wait {
            let h = bench_swarm::floor_hop(t, wait, a.hop_iterations);
            let hist = measure(&h).map_err(|e| Failure::Runtime(format!("hop: {e}")))?;
            let us = rata_core::bench::histogram::Rtt::of(&hist).p50 / 2.0;
            one_way.insert(bench_swarm::hop_key(t, wait), us);
        }
    }
    Ok(one_way)
}

fn print_sweep(doc: &SwarmSweep) {
    let head = [
        "robots",
        "transport",
        "wait",
        "start-up s",
        "spawn s",
        "x spawn",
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
    ];
    let mut table = vec![head.map(String::from).to_vec()];
    for v in &doc.results {
        let r = &v.row;
        table.push(vec![
            r.robots.to_string(),
            r.transport.clone(),
            r.wait.clone(),
            format!("{:.3}", r.startup_s),
            v.spawn_floor_s.map_or("-".into(), |x| format!("{x:.3}")),
            v.startup_over_floor
                .map_or("-".into(), |x| format!("{x:.2}")),
            format!("{:.1}", r.auction_s * 1e3),
            r.rounds.to_string(),
            format!("{:.2}", r.mean_bidders),
            format!("{:.1}", r.round_us),
            format!("{:.1}", r.compute_us),
            format!("{:.1}", v.floor_us),
            format!("{:.2}", v.round_over_floor),
            format!("{:.0}", r.latency_p50_us),
            format!("{:.0}", r.latency_p99_us),
            format!("{:.2}", r.cpu_s),
        ]);
    }
    let hops: Vec<String> = doc
        .hop_one_way_us
        .iter()
        .map(|(k, v)| format!("{k} {v:.2} us"))
        .collect();
    println!(
        "one-way hop (64 B, median of the round trip / 2): {}",
        hops.join(", ")
    );
    print!("{}", crate::report::table(&table));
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

fn write_swarm_files(dir: &Path, doc: &SwarmSweep) -> Result<(), Failure> {
    std::fs::create_dir_all(dir.join("plots"))
        .map_err(|e| Failure::Runtime(format!("--out {}: {e}", dir.display())))?;
    output::write_json(&dir.join("results.json"), doc)?;
    output::write_atomically(&dir.join("results.csv"), doc.csv().as_bytes())?;
    let rows: Vec<SwarmRow> = doc.results.iter().map(|r| r.row.clone()).collect();
    plots::bench_plots(&dir.join("plots"), &rows)
}
