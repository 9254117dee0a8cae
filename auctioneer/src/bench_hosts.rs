//! `rata bench hosts`: the swarm over emulated hosts (`scripts/hosts.sh`, as root) at each
//! size, beside what it is judged against in the same run: spawning and reaping as many bare
//! processes, and the auction of one host over iceoryx2.

use crate::{Failure, output, plots};
use rata_core::bench::spawn;
use serde_json::Value;
use std::path::PathBuf;
use std::process::Command;

#[derive(clap::Args)]
#[command(after_help = "\
Needs root (namespaces) and a build with the zenoh feature. Each size's scenario is
SCENARIOS/swarm-<N>x5x3.toml (scripts/make-swarm-scenario.py N writes one). Writes
results.csv and plots/ (SVG and PNG) to --out.")]
pub struct HostsArgs {
    /// Robot counts, each run over --hosts hosts
    #[arg(long, value_delimiter = ',', default_value = "1000,2000,5000,10000")]
    robots: Vec<u32>,
    /// Hosts the robots are spread over (a gateway each; the auctioneer on one more)
    #[arg(long, default_value_t = 5)]
    hosts: u32,
    /// Robots of the one-host auction the others are compared with (iceoryx2)
    #[arg(long, default_value_t = 2000)]
    one_host: u32,
    /// The auction's stages, here and on one host (see `rata run --stages`)
    #[arg(long, default_value = "restarts")]
    stages: rata_proto::bidding::Stages,
    /// Where the scenarios are
    #[arg(long, default_value = "scenarios")]
    scenarios: PathBuf,
    /// The emulation script
    #[arg(long, default_value = "scripts/hosts.sh")]
    script: PathBuf,
    /// Write results.csv and plots/ here
    #[arg(long)]
    out: PathBuf,
}

/// One size's run over hosts, and its measures.
pub struct HostsRow {
    pub robots: u32,
    pub verdict: String,
    pub dropped: usize,
    pub startup_s: f64,
    pub spawn_floor_s: f64,
    pub auction_s: f64,
    pub one_host_auction_s: f64,
    pub one_host_robots: u32,
    pub rounds: u64,
    pub round_bytes_out: f64,
    pub round_bytes_in: f64,
    pub robot_pss_kb: f64,
    pub gateway_pss_kb: f64,
    pub auctioneer_pss_mb: f64,
    pub shm_mb_per_host: f64,
}

fn scenario(a: &HostsArgs, robots: u32) -> Result<String, Failure> {
    let path = a.scenarios.join(format!("swarm-{robots}x5x3.toml"));
    if !path.is_file() {
        return Err(Failure::BadInput(format!(
            "--robots {robots}: no {} (scripts/make-swarm-scenario.py {robots} writes it)",
            path.display()
        )));
    }
    Ok(path.display().to_string())
}

/// The JSON a command printed, which must have succeeded.
fn json_of(cmd: &mut Command, what: &str) -> Result<Value, Failure> {
    let out = cmd
        .output()
        .map_err(|e| Failure::Runtime(format!("{what}: {e}")))?;
    let v: Option<Value> = serde_json::from_slice(&out.stdout).ok();
    match v {
        Some(v) if v.get("verdict").is_some() => Ok(v),
        _ => Err(Failure::Runtime(format!(
            "{what}: exit {}: {}",
            out.status,
            String::from_utf8_lossy(&out.stderr).trim()
        ))),
    }
}

fn over_hosts(a: &HostsArgs, robots: u32) -> Result<Value, Failure> {
    let rata = std::env::current_exe().map_err(|e| Failure::Runtime(e.to_string()))?;
    let mut cmd = Command::new(&a.script);
    cmd.args(["--hosts", &a.hosts.to_string(), "--shm", "2g", "--"])
        .args(["--scenario", &scenario(a, robots)?, "--no-optimum"])
        .args(["--register-timeout", "600", "--stages", a.stages.name()])
        .env("RATA", rata);
    json_of(
        &mut cmd,
        &format!("{} --hosts {}", a.script.display(), a.hosts),
    )
}

fn one_host(a: &HostsArgs) -> Result<f64, Failure> {
    let rata = std::env::current_exe().map_err(|e| Failure::Runtime(e.to_string()))?;
    let mut cmd = Command::new(rata);
    cmd.args(["run", "--scenario", &scenario(a, a.one_host)?])
        .args(["--no-optimum", "--json", "--stages", a.stages.name()]);
    let v = json_of(&mut cmd, "rata run (one host)")?;
    Ok(v["timings"]["auction_s"].as_f64().unwrap_or(f64::NAN))
}

fn mean_of(usage: &[Value], field: &str, per_robot: bool) -> f64 {
    let hosts: Vec<&Value> = usage.iter().filter(|u| u.is_object()).collect();
    let sum = |f: &str| {
        hosts
            .iter()
            .map(|u| u[f].as_f64().unwrap_or(0.0))
            .sum::<f64>()
    };
    let over = if per_robot {
        sum("robots")
    } else {
        hosts.len() as f64
    };
    sum(field) / over.max(1.0)
}

/// `complete`, or the name of a verdict with fields (`degraded`).
fn verdict_name(v: &Value) -> String {
    match v {
        Value::String(s) => s.clone(),
        Value::Object(m) => m.keys().next().cloned().unwrap_or_default(),
        _ => String::new(),
    }
}

fn row(robots: u32, v: &Value, spawn_floor_s: f64, one_host: (u32, f64)) -> HostsRow {
    let h = &v["hosts"];
    let usage = h["usage"].as_array().cloned().unwrap_or_default();
    let num = |x: &Value| x.as_f64().unwrap_or(f64::NAN);
    let rounds = v["rounds"].as_u64().unwrap_or(0);
    let per_round = |x: &Value| num(x) / rounds.max(1) as f64;
    HostsRow {
        robots,
        verdict: verdict_name(&v["verdict"]),
        dropped: v["dropped"].as_array().map_or(0, Vec::len),
        startup_s: num(&v["timings"]["startup_s"]),
        spawn_floor_s,
        auction_s: num(&v["timings"]["auction_s"]),
        one_host_auction_s: one_host.1,
        one_host_robots: one_host.0,
        rounds,
        round_bytes_out: per_round(&h["rounds_out_bytes"]),
        round_bytes_in: per_round(&h["bids_in_bytes"]),
        robot_pss_kb: mean_of(&usage, "robots_pss_kb", true),
        gateway_pss_kb: mean_of(&usage, "gateway_pss_kb", false),
        auctioneer_pss_mb: num(&h["auctioneer_pss_kb"]) / 1024.0,
        shm_mb_per_host: mean_of(&usage, "shm_kb", false) / 1024.0,
    }
}

fn csv(rows: &[HostsRow]) -> String {
    let mut out = String::from(
        "robots,verdict,dropped,startup_s,spawn_floor_s,startup_over_floor,auction_s,one_host_auction_s,auction_over_one_host,rounds,round_bytes_out,round_bytes_in,robot_pss_kb,gateway_pss_kb,auctioneer_pss_mb,shm_mb_per_host\n",
    );
    for r in rows {
        out += &format!(
            "{},{},{},{:.3},{:.3},{:.2},{:.3},{:.3},{:.2},{},{:.0},{:.0},{:.0},{:.0},{:.1},{:.1}\n",
            r.robots,
            r.verdict,
            r.dropped,
            r.startup_s,
            r.spawn_floor_s,
            r.startup_s / r.spawn_floor_s,
            r.auction_s,
            r.one_host_auction_s,
            r.auction_s / r.one_host_auction_s,
            r.rounds,
            r.round_bytes_out,
            r.round_bytes_in,
            r.robot_pss_kb,
            r.gateway_pss_kb,
            r.auctioneer_pss_mb,
            r.shm_mb_per_host
        );
    }
    out
}

pub fn run(a: HostsArgs) -> Result<(), Failure> {
    let max = rata_core::swarm::MAX_HOSTED_ROBOTS;
    if let Some(n) = a.robots.iter().find(|&&n| !(a.hosts..=max).contains(&n)) {
        let why = format!(
            "--robots: each from --hosts ({}) to {max}, got {n}",
            a.hosts
        );
        return Err(Failure::BadInput(why));
    }
    std::fs::create_dir_all(a.out.join("plots"))
        .map_err(|e| Failure::BadInput(format!("--out {}: {e}", a.out.display())))?;
    let one_host_auction_s = one_host(&a)?;
    let mut rows = Vec::new();
    for &n in &a.robots {
        eprintln!("rata bench hosts: {n} robots over {} hosts", a.hosts);
        let floor = spawn::floor(std::path::Path::new(spawn::BARE), &[], n)
            .map_err(|e| Failure::Runtime(format!("spawn floor: {e}")))?;
        let v = over_hosts(&a, n)?;
        rows.push(row(n, &v, floor, (a.one_host, one_host_auction_s)));
    }
    let table = csv(&rows);
    output::write_atomically(&a.out.join("results.csv"), table.as_bytes())?;
    plots::hosts_plots(&a.out.join("plots"), &rows)?;
    print!("{table}");
    Ok(())
}
