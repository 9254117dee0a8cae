use crate::{Failure, input, report};
use rata_core::swarm::{self, Progress, SwarmConfig, SwarmReport, TransportKind};
use rata_proto::bidding::Stages;
use rata_proto::knowledge::{Knowledge, KnowledgeKind, check_obs_noise};
use std::path::PathBuf;
use std::time::Duration;

#[derive(clap::Args)]
#[command(after_help = "\
Environment:
  RATA_AGENT  the robot executable to spawn (default: rata-agent beside this rata); tests and
              fault injection point it at a wrapper

Exit status: 0 when the auction ran to its end; 1 when it was stopped (Ctrl-C, SIGTERM, a
failure), when no robot took part, or when every robot was dropped (the report is printed
first); 2 for bad input.")]
pub struct Args {
    /// Scenario file (.toml or .json); default: the built-in emergency-response scenario
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// iceoryx2: one process per robot over shared memory; channels: robots as threads;
    /// zenoh: one process per robot over TCP, on this host or others (a build with the
    /// zenoh feature: cargo build --release --features rata-core/zenoh)
    #[arg(long, default_value = "iceoryx2")]
    transport: TransportKind,
    /// Zenoh: where the auctioneer listens, tcp/ADDR:PORT (port 0: a free one)
    #[arg(long, default_value = swarm::DEFAULT_LISTEN)]
    listen: String,
    /// Zenoh: the endpoint robots connect to (default: --listen's)
    #[arg(long)]
    connect: Option<String>,
    /// Zenoh: the auctioneer's JSON5 configuration to start from (TLS, user/password
    /// dictionary, routers); mode and endpoint are then set from the flags
    #[arg(long)]
    zenoh_config: Option<PathBuf>,
    /// Zenoh: the configuration spawned robots start from (their --zenoh-config)
    #[arg(long)]
    robot_zenoh_config: Option<PathBuf>,
    /// prior: robots believe their species distribution; measured: their posterior after a noisy self-measurement
    #[arg(long, default_value = "prior")]
    knowledge: KnowledgeKind,
    /// Standard deviation of the robots' self-measurement (measured knowledge)
    #[arg(long, default_value_t = 1.0)]
    obs_noise: f64,
    /// Seed of the robots' true traits and measurements
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// A robot asked to bid and silent this long after the round's broadcast is dropped; also how long robots get to confirm the start and acknowledge the end (milliseconds, at most a day)
    #[arg(long, default_value_t = 1000)]
    bid_timeout: u64,
    /// Robots not registered this long after start-up are left out (seconds, at most a day)
    #[arg(long, default_value_t = 30.0)]
    register_timeout: f64,
    /// Wait for robots started by hand (prints their commands and key files) instead of spawning them
    #[arg(long)]
    attach: bool,
    /// Zenoh: spread the robots over K hosts, in blocks of ids, each served by its gateway
    /// (`rata host --plan FILE`, started there); up to 10000 robots, 2000 per host
    #[arg(long, value_name = "K")]
    hosts: Option<u32>,
    /// With --hosts: the private directory each host's plan (its robots and keys) is
    /// written to, for its gateway (default: the run's private directory)
    #[arg(long, value_name = "DIR", requires = "hosts")]
    host_plans: Option<PathBuf>,
    /// The run's id in hex (names its shared-memory services); default: random
    #[arg(long)]
    run_id: Option<String>,
    /// Emulated delay before each robot's bid (milliseconds, at most a day)
    #[arg(long, default_value_t = 0)]
    bid_delay_ms: u64,
    /// Auction stages: growth; moves (growth, then moves); all (growth, then moves and
    /// swaps: one local search, the fastest full auction); restarts (local searches from
    /// species-to-task starts and group-exchange kicks until they stop improving: the default,
    /// nearer the optimum on hard instances, more rounds)
    #[arg(long, default_value = "restarts")]
    stages: Stages,
    /// Local searches the restarts run at once, each on its own board in every round (1 to 8)
    #[arg(long, default_value_t = rata_proto::lanes::LANES)]
    lanes: usize,
    /// Restarts unsteered: run them to their budget, without the certificate (a bound on the
    /// optimum, computed beside the start-up) that stops them once the best allocation is
    /// within 1e-4 of it
    #[arg(long)]
    unsteered: bool,
    /// How the auctioneer waits for bids: event (sleep until woken) or spin (busy-poll,
    /// yielding the core; each robot polls for 300 us after its bid, then sleeps until woken)
    #[arg(long, env = "RATA_WAIT", default_value = "event")]
    wait: rata_core::bench::Wait,
    /// Do not compute the centralized references (exact optimum or its certified bound, greedy)
    #[arg(long)]
    no_optimum: bool,
    /// Seconds the references may take after the auction (the greedy twin, then the exact
    /// optimum or its certified bound); the report says what they reached; 0: none
    #[arg(long, default_value_t = rata_solvers::DEFAULT_REFERENCE_SECONDS)]
    reference_seconds: f64,
    /// Write the run's timeline to FILE: every process's rounds, bids and start-up in the
    /// Chrome trace-event format (open it in ui.perfetto.dev or chrome://tracing; read it
    /// with `rata trace summary` and `rata trace plot`)
    #[arg(long, value_name = "FILE")]
    trace: Option<PathBuf>,
    /// Print one JSON document instead of the summary
    #[arg(long)]
    json: bool,
}

pub fn random_run_id() -> u64 {
    let mut bytes = [0u8; 8];
    rand::fill(&mut bytes);
    u64::from_le_bytes(bytes)
}

/// `--run-id`: up to 16 hex digits, or a random id.
pub fn run_id(given: Option<&str>) -> Result<u64, Failure> {
    match given {
        None => Ok(random_run_id()),
        Some(h) => u64::from_str_radix(h, 16)
            .ok()
            .filter(|_| !h.is_empty() && h.len() <= 16)
            .ok_or_else(|| {
                Failure::BadInput(format!("--run-id: expected up to 16 hex digits, got {h:?}"))
            }),
    }
}

pub fn agent_path() -> PathBuf {
    if let Some(p) = std::env::var_os("RATA_AGENT") {
        return p.into();
    }
    let exe = std::env::current_exe().unwrap_or_default();
    exe.with_file_name("rata-agent")
}

/// The timeouts and delays: finite, positive where they must be, at most a day.
fn check_durations(a: &Args) -> Result<(), String> {
    let day = swarm::MAX_DURATION.as_secs_f64();
    if !(a.register_timeout.is_finite() && a.register_timeout > 0.0 && a.register_timeout <= day) {
        return Err(format!(
            "--register-timeout: must be more than 0 and at most a day (86400 s), got {}",
            rata_solvers::scenario::show(a.register_timeout)
        ));
    }
    for (flag, ms, zero_ok) in [
        ("--bid-timeout", a.bid_timeout, false),
        ("--bid-delay-ms", a.bid_delay_ms, true),
    ] {
        if (!zero_ok && ms == 0) || ms as f64 > day * 1e3 {
            return Err(format!(
                "{flag}: must be {} and at most a day (86400000 ms), got {ms}",
                if zero_ok { "at least 0" } else { "more than 0" }
            ));
        }
    }
    Ok(())
}

fn config(a: &Args) -> Result<SwarmConfig, Failure> {
    let bad = |m: String| Failure::BadInput(m);
    let scenario = input::scenario(a.scenario.as_deref())?;
    check_obs_noise(a.obs_noise).map_err(|why| bad(format!("--obs-noise: {why}")))?;
    let knowledge = match a.knowledge {
        KnowledgeKind::Prior => Knowledge::Prior,
        KnowledgeKind::Measured => Knowledge::Measured {
            obs_noise: a.obs_noise,
        },
    };
    let stages = a.stages;
    let run = run_id(a.run_id.as_deref())?;
    check_durations(a).map_err(bad)?;
    let config = SwarmConfig {
        transport: a.transport,
        knowledge,
        seed: a.seed,
        bid_timeout: Duration::from_millis(a.bid_timeout),
        register_timeout: Duration::from_secs_f64(a.register_timeout),
        attach: a.attach,
        agent: agent_path(),
        bid_delay: Duration::from_millis(a.bid_delay_ms),
        stages,
        lanes: a.lanes,
        steered: !a.unsteered,
        with_optimum: !a.no_optimum && a.reference_seconds > 0.0,
        reference_seconds: input::reference_seconds(a.reference_seconds)?,
        wait: a.wait,
        trace: a.trace.clone(),
        zenoh: swarm::ZenohSettings {
            listen: a.listen.clone(),
            connect: a.connect.clone(),
            config_file: a.zenoh_config.clone(),
            robot_config_file: a.robot_zenoh_config.clone(),
        },
        hosts: a.hosts.map(|count| swarm::HostsSettings {
            count,
            plans: a.host_plans.clone(),
        }),
        ..SwarmConfig::new(scenario, run)
    };
    swarm::check(&config)?;
    Ok(config)
}

/// What a user is told as the run goes: where to start robots or gateways by hand, and
/// when the auction starts.
fn say_progress(config: &SwarmConfig, p: Progress) {
    match p {
        Progress::Listening { run, key_files } if config.hosts.is_some() => {
            say(format_args!(
                "rata: run {run:016x} is listening; start a gateway on each host:"
            ));
            for plan in key_files {
                say(format_args!("  rata host --plan {}", plan.display()));
            }
        }
        Progress::Listening { run, key_files } if config.attach => {
            say(format_args!(
                "rata: run {run:016x} is listening; start its robots:"
            ));
            for (id, &s) in swarm::species_of(&config.scenario).iter().enumerate() {
                let key = key_files[id].display().to_string();
                say(format_args!(
                    "  rata-agent {}",
                    swarm::agent_args(config, id as u32, s, &key, false).join(" ")
                ));
            }
        }
        Progress::AuctionStarted => say(format_args!("rata: auction started")),
        _ => {}
    }
}

pub fn run(a: Args) -> Result<(), Failure> {
    let config = config(&a)?;
    let interrupted = crate::console::interrupted_flag()?;
    let mut progress = |p: Progress| say_progress(&config, p);
    // The auction alone first: its outcome is shown before the references start.
    let (mut result, mut trace) = swarm::run_auction(&config, &interrupted, &mut progress)?;
    let compare = config.with_optimum && result.verdict == swarm::Verdict::Complete;
    if !a.json {
        print_auction(&config, &result);
    }
    if compare {
        say(format_args!(
            "rata: auction done: min success {} in {} rounds, {:.3} s; computing the references (at most {} s, Ctrl-C skips them)",
            report::prob(result.min_success),
            result.rounds,
            result.timings.auction_s,
            rata_solvers::scenario::show(config.reference_seconds)
        ));
        let traced = trace.as_mut().map(|t| &mut t.auctioneer);
        result.add_references(&config, &interrupted, traced);
    }
    swarm::write_trace(&mut result, &config, trace)?;
    if a.json {
        crate::output::print_json(&result);
    } else {
        print_outcome(&config, &result);
        if let Some(t) = &result.trace {
            println!(
                "trace        {} ({:.1} MB; rata trace summary, rata trace plot, or ui.perfetto.dev)",
                t.file.display(),
                t.bytes as f64 / 1e6
            );
        }
    }
    match result.failure() {
        Some(why) => Err(Failure::Runtime(why)),
        None => Ok(()),
    }
}

/// A progress line on stderr. A closed stderr (a reader that went away) must not stop the
/// swarm halfway (`eprintln!` would panic), so errors are ignored.
pub fn say(line: std::fmt::Arguments) {
    use std::io::Write;
    let _ = writeln!(std::io::stderr(), "{line}");
}

/// The auction's part of the report, printed before the references are computed.
fn print_auction(config: &SwarmConfig, r: &SwarmReport) {
    let sc = &config.scenario;
    println!("swarm     {}", report::describe(sc));
    println!(
        "          over {}, {} knowledge, seed {}, run {}",
        r.transport, r.knowledge, r.seed, r.run
    );
    let one_search = r.certificate.as_ref().is_some_and(|c| c.one_search);
    let restarts = if one_search {
        String::new()
    } else {
        let s = if r.lanes == 1 { "" } else { "s" };
        format!(", {} restarts in {} lane{s}", r.restarts, r.lanes)
    };
    println!(
        "timings   start-up {:.3} s, auction {:.3} ms in {} rounds{restarts} ({} messages)",
        r.timings.startup_s,
        r.timings.auction_s * 1e3,
        r.rounds,
        r.messages,
    );
    if let Some(c) = &r.certificate {
        println!("{}", steering_line(c, r.min_log_success));
    }
    println!(
        "latency   broadcast to bid: p50 {} us, p99 {} us, max {} us\n",
        r.latency_us.p50, r.latency_us.p99, r.latency_us.max
    );
    let extra: Vec<Vec<String>> = (0..sc.num_tasks())
        .map(|m| {
            let met = match r.ground_truth.task_met[m] {
                Some(true) => "met",
                Some(false) => "not met",
                None => "unknown",
            };
            vec![report::prob(r.task_success[m]), met.to_string()]
        })
        .collect();
    print!(
        "{}",
        report::allocation_table(sc, &r.assignment, &["success", "truth"], &extra)
    );
    println!(
        "\nmin success  {} (ln {})",
        report::prob(r.min_success),
        report::log(r.min_log_success)
    );
    if r.dropped.is_empty() {
        println!("dropped      none");
    }
    for d in &r.dropped {
        println!("dropped      robot {}: {}", d.robot, d.reason);
    }
    println!(
        "rejected     {} messages ({} repeats and {} after the end ignored)",
        r.rejected_messages.total(),
        r.ignored_messages.repeats,
        r.ignored_messages.after_end
    );
}

/// How the certificate steered the restarts.
fn steering_line(c: &rata_core::swarm::CertificateReport, min_log_success: f64) -> String {
    let bound = report::prob(c.ceiling_min_success);
    let beside = format!("{:.3} s beside the start-up", c.seconds);
    let gap = rata_proto::restarts::CERTIFIED_GAP;
    if c.one_search {
        format!(
            "restarts  none: the first search is within {gap:.0e} (ln) of the certified bound {bound} ({beside})"
        )
    } else if min_log_success >= c.ceiling_min_log_success - gap {
        format!("restarts  stopped within {gap:.0e} (ln) of the certified bound {bound} ({beside})")
    } else {
        let short = c.ceiling_min_log_success - min_log_success;
        format!(
            "restarts  ran to their budget, {} (ln) below the certified bound {bound} ({beside})",
            report::log(short)
        )
    }
}

/// What follows the references: how the allocation compares, or why it is compared with
/// nothing.
fn print_outcome(config: &SwarmConfig, r: &SwarmReport) {
    if let Some(reason) = &r.stopped {
        // What it had when it stopped, compared with nothing.
        println!("stopped      {}", report::name(reason));
        return;
    }
    if r.verdict != swarm::Verdict::Complete {
        println!("optimum      not computed (the run is not the swarm asked for)");
        return;
    }
    print_references(config, r);
    println!(
        "timings      references {:.3} s, total {:.3} s",
        r.timings.reference_s, r.timings.total_s
    );
}

fn print_references(config: &SwarmConfig, r: &SwarmReport) {
    let beliefs = if r.knowledge == "prior" {
        "same beliefs"
    } else {
        "species priors"
    };
    match &r.optimum {
        Some(o) => println!(
            "optimum      {} {} (exact, {beliefs}){}",
            report::prob(o.min_success),
            o.assignment,
            r.ratio_to_optimum
                .map_or(String::new(), |x| format!("; ratio {x:.4}"))
        ),
        None => match &r.bound {
            Some(b) => println!(
                "bound        {} on the optimum (certified, {}; exact is beyond the budget; \
                 an allocation reaches {}){}",
                report::prob(b.min_success),
                b.method,
                report::prob(b.reached_min_success),
                r.ratio_to_bound
                    .map_or(String::new(), |x| format!("; ratio at least {x:.4}"))
            ),
            None if config.with_optimum => println!(
                "optimum      not reached within {} s (--reference-seconds)",
                rata_solvers::scenario::show(config.reference_seconds)
            ),
            None => println!("optimum      not computed (--no-optimum)"),
        },
    }
    if let (Some(g), Some(agrees)) = (&r.greedy, r.greedy_agrees) {
        println!(
            "greedy       {} {} (centralized, same beliefs): {}",
            report::prob(g.min_success),
            g.assignment,
            if agrees { "agrees" } else { "differs" }
        );
    }
}
