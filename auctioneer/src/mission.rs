//! `rata mission`: a swarm that lives through a mission's events, each repaired live and
//! checked against the new situation's optimum.

use crate::run::{agent_path, run_id, say};
use crate::{Failure, input, report};
use rata_core::mission::report::{MissionReport, Referencing, Row};
use rata_core::mission::{self, MissionError, Plan};
use rata_core::swarm::{self, Progress, SwarmConfig, TransportKind};
use rata_proto::bidding::Stages;
use rata_proto::knowledge::{Knowledge, KnowledgeKind, check_obs_noise};
use std::path::PathBuf;
use std::time::Duration;

#[derive(clap::Args)]
#[command(after_help = "\
A mission file names a scenario and lists events (docs/guide.md, \"Missions\";
scenarios/mission-emergency.toml is an example):
  [[event]]  kind = \"lose\", how = \"killed\" | \"leaving\", robots = [ids] | species = \"s\",
             count = N | count = N | fraction = F
  [[event]]  kind = \"join\", species = \"s\", count = N
  [[event]]  kind = \"observe\", noise = SIGMA, and (optionally) the robots as for lose
  [[event]]  kind = \"require\", task = \"t\", trait = \"u\", value = V
  [[event]]  kind = \"add_task\", task = \"t\", requirement = { u = V, ... }
  [[event]]  kind = \"remove_task\", task = \"t\"
each with at_ms = ms after the first allocation is confirmed, or (without) once the previous
repair has settled.

Exit status: 0 when every event was played and every repair confirmed by every robot; 1 when
the mission was stopped (Ctrl-C, SIGTERM, a failure) or the swarm was not the one asked for
(a robot that was to join never registered; the report is printed first); 2 for bad input
(nothing is started).")]
pub struct Args {
    /// The mission file (TOML); without it, --attrition and --waves make one
    mission: Option<PathBuf>,
    /// With --attrition: the scenario (default: the built-in emergency-response scenario)
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// Lose this fraction of the swarm (killed, chosen by --seed) in --waves waves, each once
    /// the previous repair has settled
    #[arg(long)]
    attrition: Option<f64>,
    /// Waves of --attrition
    #[arg(long, default_value_t = 3)]
    waves: usize,
    /// With --attrition: the seed of the robots' traits and of the losses
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// iceoryx2: one process per robot over shared memory; channels: robots as threads;
    /// zenoh: one process per robot over TCP (a build with the zenoh feature)
    #[arg(long, default_value = "iceoryx2")]
    transport: TransportKind,
    /// prior: robots start believing their species distribution; measured: each starts
    /// from its posterior after a noisy self-measurement (as `rata run --knowledge measured`)
    #[arg(long, default_value = "prior")]
    knowledge: KnowledgeKind,
    /// Standard deviation of the robots' self-measurement at the start (measured knowledge)
    #[arg(long, default_value_t = 1.0)]
    obs_noise: f64,
    /// A robot asked to bid and silent this long is dropped (milliseconds)
    #[arg(long, default_value_t = 1000)]
    bid_timeout: u64,
    /// Auction stages: the first allocation's, and with restarts a repair's (one warm search
    /// from the board, then restarts where the new situation's certificate says they gain)
    #[arg(long, default_value = "restarts")]
    stages: Stages,
    /// Seconds each situation's reference may take (the exact optimum or its certified
    /// bound, the from-scratch twin, the baselines), computed after the mission; 0: none
    #[arg(long, default_value_t = rata_solvers::DEFAULT_REFERENCE_SECONDS)]
    reference_seconds: f64,
    /// Write one CSV row per event (the start included) to FILE
    #[arg(long, value_name = "FILE")]
    csv: Option<PathBuf>,
    /// Write the plot of min success event by event (mission.svg, mission.png) into DIR
    #[arg(long, value_name = "DIR")]
    plots: Option<PathBuf>,
    /// Write the run's timeline to FILE (Chrome trace-event format; each event and its
    /// repair is a stretch on the auctioneer's track)
    #[arg(long, value_name = "FILE")]
    trace: Option<PathBuf>,
    /// The run's id in hex (names its shared-memory services); default: random
    #[arg(long)]
    run_id: Option<String>,
    /// Print one JSON document instead of the table
    #[arg(long)]
    json: bool,
}

fn bad_mission(e: MissionError) -> Failure {
    Failure::BadInput(e.to_string())
}

fn plan(a: &Args) -> Result<Plan, Failure> {
    match (&a.mission, a.attrition) {
        (Some(_), Some(_)) => Err(Failure::BadInput(
            "--attrition: a mission file lists its own events; give one or the other".into(),
        )),
        (Some(file), None) => {
            if a.scenario.is_some() {
                return Err(Failure::BadInput(
                    "--scenario: a mission file names its own scenario".into(),
                ));
            }
            mission::load(file).map_err(bad_mission)
        }
        (None, Some(f)) => {
            let scenario = input::scenario(a.scenario.as_deref())?;
            mission::attrition(&scenario, a.seed, f, a.waves).map_err(bad_mission)
        }
        (None, None) => Err(Failure::BadInput(
            "a mission file, or --attrition F (with --waves K), is needed".into(),
        )),
    }
}

fn config(a: &Args, plan: &Plan) -> Result<SwarmConfig, Failure> {
    if a.bid_timeout == 0 || a.bid_timeout > swarm::MAX_DURATION.as_millis() as u64 {
        return Err(Failure::BadInput(format!(
            "--bid-timeout: must be more than 0 and at most a day (86400000 ms), got {}",
            a.bid_timeout
        )));
    }
    check_obs_noise(a.obs_noise).map_err(|why| Failure::BadInput(format!("--obs-noise: {why}")))?;
    let knowledge = match a.knowledge {
        KnowledgeKind::Prior => Knowledge::Prior,
        KnowledgeKind::Measured => Knowledge::Measured {
            obs_noise: a.obs_noise,
        },
    };
    let config = SwarmConfig {
        transport: a.transport,
        knowledge,
        seed: plan.seed,
        bid_timeout: Duration::from_millis(a.bid_timeout),
        agent: agent_path(),
        stages: a.stages,
        with_optimum: false,
        reference_seconds: input::reference_seconds(a.reference_seconds)?,
        trace: a.trace.clone(),
        ..SwarmConfig::new(plan.scenario.clone(), run_id(a.run_id.as_deref())?)
    };
    swarm::check(&config)?;
    Ok(config)
}

pub fn run(a: Args) -> Result<(), Failure> {
    let plan = plan(&a)?;
    let config = config(&a, &plan)?;
    let interrupted = crate::console::interrupted_flag()?;
    let events = plan.steps.len();
    let mut progress = |p: Progress| {
        if p == Progress::AuctionStarted {
            say(format_args!(
                "rata: swarm up; the mission has {events} events"
            ));
        }
    };
    let (swarm, director) = swarm::mission::run(&config, plan, &interrupted, &mut progress)?;
    // A degraded mission (a robot that was to join never did) still played: each
    // situation, counted from the robots there were, has its reference.
    let played = matches!(
        swarm.verdict,
        swarm::Verdict::Complete | swarm::Verdict::Degraded { .. }
    );
    if config.reference_seconds > 0.0 && played {
        say(format_args!(
            "rata: mission played; computing each situation's references (at most {} s each, Ctrl-C skips them)",
            rata_solvers::scenario::show(config.reference_seconds)
        ));
    }
    let refs = Referencing {
        seconds: if played {
            config.reference_seconds
        } else {
            0.0
        },
        interrupted: &interrupted,
        start: true,
    };
    let report = mission::report::build(&config, swarm, &director, &refs);
    if let Some(path) = &a.csv {
        crate::output::write_atomically(path, csv(&report).as_bytes())?;
    }
    if let Some(dir) = &a.plots {
        crate::plots::mission_plot(dir, &report)?;
    }
    if a.json {
        crate::output::print_json(&report);
    } else {
        print!("{}", table(&report));
    }
    if let Some(why) = report.swarm.failure() {
        return Err(Failure::Runtime(why));
    }
    if !report.complete {
        return Err(Failure::Runtime(
            "the mission did not play to its end: an event's repair never settled".into(),
        ));
    }
    Ok(())
}

/// A repair no event asked for, on a line of its own.
fn fault_line(f: &rata_core::mission::report::FaultRow) -> String {
    let lost: Vec<String> = f
        .lost
        .iter()
        .map(|d| format!("robot {} ({})", d.robot, d.reason))
        .collect();
    let repair = f.repair.as_ref().map_or("never settled".to_string(), |r| {
        format!(
            "repaired in {:.1} ms, {} rounds, {} moved, min success {}",
            r.seconds * 1e3,
            r.rounds,
            r.moved,
            p(f.min_log_success)
        )
    });
    format!(
        "fault at {:.0} ms: {} lost; {} robots left, {repair}\n",
        f.noticed_ms,
        lost.join(", "),
        f.robots
    )
}

/// A min success from its ln: four decimals, or two digits where it is desperately small.
fn p(l: Option<f64>) -> String {
    let show = |l: f64| match l.exp() {
        0.0 => "0".to_string(),
        x if x < 1e-3 => format!("{x:.1e}"),
        x => report::prob(x),
    };
    l.map_or("-".into(), show)
}

/// The report as a table: a line on the mission, then a row per event.
fn table(r: &MissionReport) -> String {
    let mut out = format!(
        "mission   {}: {} robots of {}, over {}, seed {}\n",
        report::name(&r.mission),
        r.robots,
        report::name(&r.scenario),
        r.transport,
        r.seed
    );
    out += &format!(
        "          start-up {:.3} s; the whole mission {:.3} s, {} rounds, {} messages\n\n",
        r.swarm.timings.startup_s, r.swarm.timings.total_s, r.swarm.rounds, r.swarm.messages
    );
    let head = [
        "event",
        "at ms",
        "robots",
        "repair ms",
        "rounds",
        "moved",
        "damaged",
        "repair",
        "reference",
        "ratio",
        "scratch",
        "moved",
        "neutral",
        "averse",
    ];
    let mut rows = vec![head.iter().map(|s| s.to_string()).collect::<Vec<_>>()];
    for row in std::iter::once(&r.start).chain(&r.events) {
        rows.push(cells(row));
    }
    out += &report::table(&rows);
    out += "\n(min success; moved: robots whose task changed; scratch: the centralized twin from scratch, with the fewest moves its counts need; reference: o optimum, b certified bound)\n";
    for f in &r.faults {
        out += &fault_line(f);
    }
    out
}

fn cells(row: &Row) -> Vec<String> {
    let label = match row.index {
        None => "start".to_string(),
        Some(i) => format!("{i} {}", report::name(&row.label)),
    };
    let repair = row.repair.as_ref();
    let reference = row.checked.reference.as_ref().map_or("-".into(), |x| {
        let mark = match x.reached {
            swarm::Reached::Optimum => "o",
            _ => "b",
        };
        format!("{}{mark}", p(Some(x.min_log_success)))
    });
    let scratch = row.checked.from_scratch.as_ref();
    vec![
        label,
        format!("{:.0}", row.applied_ms),
        row.robots.to_string(),
        repair.map_or("-".into(), |x| format!("{:.1}", x.seconds * 1e3)),
        repair.map_or("-".into(), |x| x.rounds.to_string()),
        repair.map_or("-".into(), |x| x.moved.to_string()),
        p(row.damaged_min_log_success),
        p(row.min_log_success),
        reference,
        row.checked.ratio.map_or("-".into(), |x| format!("{x:.4}")),
        p(scratch.map(|s| s.min_log_success)),
        scratch
            .and_then(|s| s.moved)
            .map_or("-".into(), |m| m.to_string()),
        p(row.checked.risk_neutral_min_log_success),
        p(row.checked.risk_averse_min_log_success),
    ]
}

/// One CSV row per event, the start first (`index` empty).
pub fn csv(r: &MissionReport) -> String {
    let mut out = String::from(
        "index,kind,label,at_ms,applied_ms,waited_ms,robots,tasks,repair_s,rounds,messages,moved,held_s,held_rounds,held_messages,held_moved,damaged_min_log_success,min_log_success,reference,reference_min_log_success,ratio,scratch_min_log_success,scratch_rounds,scratch_moved,risk_neutral_min_log_success,risk_averse_min_log_success\n",
    );
    let opt = |v: Option<String>| v.unwrap_or_default();
    let num = |v: Option<f64>| opt(v.map(|x| x.to_string()));
    for row in std::iter::once(&r.start).chain(&r.events) {
        let repair = row.repair.as_ref();
        let held = repair.and_then(|x| x.held.as_ref());
        let scratch = row.checked.from_scratch.as_ref();
        let reference = row.checked.reference.as_ref();
        let fields = [
            opt(row.index.map(|i| i.to_string())),
            row.kind.clone(),
            format!("\"{}\"", row.label.replace('"', "\"\"")),
            opt(row.at_ms.map(|x| x.to_string())),
            row.applied_ms.to_string(),
            row.waited_ms.to_string(),
            row.robots.to_string(),
            row.tasks.to_string(),
            num(repair.map(|x| x.seconds)),
            opt(repair.map(|x| x.rounds.to_string())),
            opt(repair.map(|x| x.messages.to_string())),
            opt(repair.map(|x| x.moved.to_string())),
            num(held.map(|h| h.seconds)),
            opt(held.map(|h| h.rounds.to_string())),
            opt(held.map(|h| h.messages.to_string())),
            opt(held.map(|h| h.moved.to_string())),
            num(row.damaged_min_log_success),
            num(row.min_log_success),
            opt(reference.map(|x| format!("{:?}", x.reached).to_lowercase())),
            num(reference.map(|x| x.min_log_success)),
            num(row.checked.ratio),
            num(scratch.map(|s| s.min_log_success)),
            opt(scratch.map(|s| s.rounds.to_string())),
            opt(scratch.and_then(|s| s.moved).map(|m| m.to_string())),
            num(row.checked.risk_neutral_min_log_success),
            num(row.checked.risk_averse_min_log_success),
        ];
        out += &fields.join(",");
        out.push('\n');
    }
    out
}
