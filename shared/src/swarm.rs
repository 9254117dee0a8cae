//! A whole swarm run: robots as OS processes over iceoryx2 (or as threads over channels),
//! the auctioneer driven here, every child reaped, shared memory cleaned up, and the
//! outcome set beside the centralized optimum.

use crate::bidding::Stages;
use crate::coalition::{Board, Roster, Slot};
use crate::knowledge::{Knowledge, robot_seed, sample_robot};
use crate::model::{Assignment, Scenario, VarianceModel};
use crate::protocol::auctioneer::{Dropped, Rejected};
use crate::protocol::{Auctioneer, AuctioneerConfig, Outcome, Robot};
use crate::solvers::{self, Method, Options, greedy};
use crate::transport::{self, channels, ipc};
use serde::Serialize;
use std::fmt;
use std::os::unix::process::CommandExt;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Robots a swarm may have (one process each).
pub const MAX_ROBOTS: u32 = 2000;
/// How long exited robots get to end before they are killed.
const REAP_GRACE: Duration = Duration::from_secs(3);

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TransportKind {
    Iceoryx2,
    Channels,
}

impl TransportKind {
    pub fn name(self) -> &'static str {
        match self {
            TransportKind::Iceoryx2 => "iceoryx2",
            TransportKind::Channels => "channels",
        }
    }
}

impl std::str::FromStr for TransportKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "iceoryx2" => Ok(TransportKind::Iceoryx2),
            "channels" => Ok(TransportKind::Channels),
            _ => Err(format!("unknown transport {s:?} (iceoryx2 or channels)")),
        }
    }
}

#[derive(Debug, Clone)]
pub struct SwarmConfig {
    pub scenario: Scenario,
    pub transport: TransportKind,
    pub knowledge: Knowledge,
    pub seed: u64,
    /// The run's id: names its services and files.
    pub run: u64,
    pub bid_timeout: Duration,
    pub register_timeout: Duration,
    /// Wait for robots started by hand instead of spawning them (iceoryx2 only).
    pub attach: bool,
    /// The robot executable (iceoryx2).
    pub agent: PathBuf,
    /// Emulated delay before each robot's bid.
    pub bid_delay: Duration,
    pub stages: Stages,
    /// Compute the exact optimum beside the result.
    pub with_optimum: bool,
}

impl SwarmConfig {
    /// The defaults of `rata run`: iceoryx2, prior knowledge, seed 0, 1 s bid timeout,
    /// 30 s registration, robots spawned from `rata-agent`, every stage, optimum computed.
    pub fn new(scenario: Scenario, run: u64) -> Self {
        SwarmConfig {
            scenario,
            transport: TransportKind::Iceoryx2,
            knowledge: Knowledge::Prior,
            seed: 0,
            run,
            bid_timeout: Duration::from_millis(1000),
            register_timeout: Duration::from_secs(30),
            attach: false,
            agent: PathBuf::from("rata-agent"),
            bid_delay: Duration::ZERO,
            stages: Stages::ALL,
            with_optimum: true,
        }
    }
}

#[derive(Debug)]
pub enum SwarmError {
    /// The configuration cannot run (named field, exit status 2).
    Config(String),
    /// Something failed while running.
    Run(String),
}

impl fmt::Display for SwarmError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SwarmError::Config(m) | SwarmError::Run(m) => f.write_str(m),
        }
    }
}

/// What a user watching the run is told as it goes.
#[derive(Debug, Clone, PartialEq)]
pub enum Progress {
    /// Services are up; with `attach`, robots may be started now.
    Listening {
        run: u64,
    },
    Registered {
        robots: usize,
        of: usize,
    },
    AuctionStarted,
}

/// Species of each robot id: robots numbered species by species.
pub fn species_of(scenario: &Scenario) -> Vec<u16> {
    scenario
        .species
        .iter()
        .enumerate()
        .flat_map(|(s, sp)| std::iter::repeat_n(s as u16, sp.count as usize))
        .collect()
}

pub fn check(config: &SwarmConfig) -> Result<(), SwarmError> {
    let n = config.scenario.num_robots();
    if n == 0 {
        return Err(SwarmError::Config(
            "species[*].count: the swarm has no robots".into(),
        ));
    }
    if n > MAX_ROBOTS {
        return Err(SwarmError::Config(format!(
            "species[*].count: at most {MAX_ROBOTS} robots in a swarm, got {n}"
        )));
    }
    if let Knowledge::Measured { obs_noise } = config.knowledge {
        if config.scenario.variance_model == VarianceModel::Correlated {
            return Err(SwarmError::Config(
                "--knowledge measured: needs variance_model = \"independent\" (robots of a correlated species share one draw), got \"correlated\"".into(),
            ));
        }
        if !(obs_noise.is_finite() && obs_noise > 0.0) {
            return Err(SwarmError::Config(format!(
                "--obs-noise: must be finite and > 0, got {obs_noise}"
            )));
        }
    }
    if config.attach && config.transport == TransportKind::Channels {
        return Err(SwarmError::Config(
            "--attach: robots started by hand need --transport iceoryx2".into(),
        ));
    }
    Ok(())
}

/// The arguments of `rata-agent` for robot `id` of this run.
pub fn agent_args(config: &SwarmConfig, id: u32, species: u16, with_parent: bool) -> Vec<String> {
    let sp = &config.scenario.species[species as usize];
    let list = |v: &[f64]| v.iter().map(f64::to_string).collect::<Vec<_>>().join(",");
    let mut args = vec![
        "--run".into(),
        format!("{:016x}", config.run),
        "--robot".into(),
        id.to_string(),
        "--species".into(),
        species.to_string(),
        "--mean".into(),
        list(&sp.mean),
        "--variance".into(),
        list(&sp.variance),
        "--seed".into(),
        config.seed.to_string(),
        "--variance-model".into(),
        config.scenario.variance_model.to_string(),
    ];
    if let Knowledge::Measured { obs_noise } = config.knowledge {
        args.extend([
            "--knowledge".into(),
            "measured".into(),
            "--obs-noise".into(),
            obs_noise.to_string(),
        ]);
    }
    if !config.bid_delay.is_zero() {
        args.extend([
            "--bid-delay-ms".into(),
            config.bid_delay.as_millis().to_string(),
        ]);
    }
    if with_parent {
        args.push("--exit-with-parent".into());
    }
    args
}

/// The robots' processes; killed and reaped on drop whatever happens.
struct Children(Vec<Option<Child>>);

/// How often the auctioneer looks for robot processes that have exited.
const CHILD_CHECK: Duration = Duration::from_millis(20);

impl Children {
    /// Robots whose process has exited since the last call, with how it ended.
    fn exited(&mut self) -> Vec<(u32, std::process::ExitStatus)> {
        let mut out = Vec::new();
        for (id, child) in self.0.iter_mut().enumerate() {
            if let Some(c) = child
                && let Ok(Some(status)) = c.try_wait()
            {
                out.push((id as u32, status));
                *child = None;
            }
        }
        out
    }

    /// Waits up to `grace` for every child, then kills the rest; returns how many were killed.
    fn reap(&mut self, grace: Duration) -> usize {
        let deadline = Instant::now() + grace;
        let mut killed = 0;
        for child in self.0.iter_mut().flatten() {
            loop {
                match child.try_wait() {
                    Ok(Some(_)) => break,
                    Ok(None) if Instant::now() < deadline => {
                        std::thread::sleep(Duration::from_millis(5))
                    }
                    _ => {
                        let _ = child.kill();
                        let _ = child.wait();
                        killed += 1;
                        break;
                    }
                }
            }
        }
        self.0.clear();
        killed
    }
}

impl Drop for Children {
    fn drop(&mut self) {
        self.reap(Duration::ZERO);
    }
}

/// Runs one swarm to its end. `interrupted` stops it cleanly (Ctrl-C).
pub fn run(
    config: &SwarmConfig,
    interrupted: &AtomicBool,
    progress: &mut dyn FnMut(Progress),
) -> Result<SwarmReport, SwarmError> {
    check(config)?;
    let started = Instant::now();
    let species = species_of(&config.scenario);
    let mut acfg = AuctioneerConfig::new(config.run);
    acfg.bid_timeout = config.bid_timeout;
    acfg.register_timeout = config.register_timeout;
    acfg.stages = config.stages;
    let mut auctioneer = Auctioneer::new(&config.scenario, species.clone(), acfg, started);
    let mut tracker = Tracker {
        progress,
        registered: 0,
        started: false,
    };
    let is_interrupted = || interrupted.load(Ordering::Relaxed);
    match config.transport {
        TransportKind::Iceoryx2 => run_processes(
            config,
            &species,
            &mut auctioneer,
            &mut tracker,
            &is_interrupted,
        )?,
        TransportKind::Channels => run_threads(
            config,
            &species,
            &mut auctioneer,
            &mut tracker,
            &is_interrupted,
        )?,
    }
    Ok(SwarmReport::new(
        config,
        &auctioneer.outcome(),
        started,
        Instant::now(),
    ))
}

/// Robots as processes over iceoryx2: spawn (unless attached), drive, reap, clean up.
fn run_processes(
    config: &SwarmConfig,
    species: &[u16],
    auctioneer: &mut Auctioneer,
    tracker: &mut Tracker<'_>,
    is_interrupted: &dyn Fn() -> bool,
) -> Result<(), SwarmError> {
    // Whatever killed runs left behind must not get in the way (or stay forever).
    ipc::cleanup_stale();
    let mut link = ipc::AuctioneerLink::create(config.run, species.len())
        .map_err(|e| SwarmError::Run(e.to_string()))?;
    (tracker.progress)(Progress::Listening { run: config.run });
    let mut children = Children(Vec::new());
    let mut failure = None;
    if !config.attach {
        for (id, &s) in species.iter().enumerate() {
            let spawned = Command::new(&config.agent)
                .args(agent_args(config, id as u32, s, true))
                .stdin(Stdio::null())
                .stdout(Stdio::null())
                // Own process group: a terminal's Ctrl-C reaches only the auctioneer, which
                // stops the robots in order.
                .process_group(0)
                .spawn();
            match spawned {
                Ok(child) => children.0.push(Some(child)),
                Err(e) => {
                    let message = format!("spawn {}: {e}", config.agent.display());
                    // Stop the robots already up; reaping and cleanup follow below.
                    auctioneer.stop(Instant::now(), &message);
                    failure = Some(message);
                    break;
                }
            }
        }
    }
    let mut next_check = Instant::now();
    let driven = transport::drive_auctioneer(auctioneer, &mut link, is_interrupted, &mut |a| {
        tracker.update(a);
        // A robot process that exited before the end is lost: no need to wait for its bid
        // timeout. (Cheap enough every 20 ms: one waitpid per robot.)
        if Instant::now() >= next_check {
            next_check = Instant::now() + CHILD_CHECK;
            // A clean exit follows an acknowledgement that may still be in flight.
            for (id, status) in children.exited().into_iter().filter(|(_, s)| !s.success()) {
                a.robot_lost(
                    Instant::now(),
                    id,
                    &format!("robot process exited ({status})"),
                );
            }
        }
    });
    if let Err(e) = &driven {
        auctioneer.stop(Instant::now(), &format!("transport failure: {e}"));
        let _ = transport::flush(auctioneer, &mut link, Instant::now());
        failure.get_or_insert(e.to_string());
    }
    children.reap(REAP_GRACE);
    link.cleanup_dead_robots();
    drop(link);
    // Robots started by hand leave when dismissed; what a straggler keeps is removed by the
    // next run's cleanup.
    ipc::remove_run_files_when_alone(
        config.run,
        if config.attach {
            REAP_GRACE
        } else {
            Duration::ZERO
        },
    );
    failure.map_or(Ok(()), |f| Err(SwarmError::Run(f)))
}

/// Robots as threads over channels.
fn run_threads(
    config: &SwarmConfig,
    species: &[u16],
    auctioneer: &mut Auctioneer,
    tracker: &mut Tracker<'_>,
    is_interrupted: &dyn Fn() -> bool,
) -> Result<(), SwarmError> {
    let (mut link, robot_links) = channels::links(species.len());
    (tracker.progress)(Progress::Listening { run: config.run });
    let abort = AtomicBool::new(false);
    let driven = std::thread::scope(|scope| {
        for (id, mut robot_link) in robot_links.into_iter().enumerate() {
            let (s, abort) = (species[id], &abort);
            scope.spawn(move || {
                let mut robot = new_robot(config, id as u32, s, Instant::now());
                let quit = || abort.load(Ordering::Relaxed);
                let _ =
                    transport::drive_robot(&mut robot, &mut robot_link, &quit, config.bid_delay);
            });
        }
        let driven = transport::drive_auctioneer(auctioneer, &mut link, is_interrupted, &mut |a| {
            tracker.update(a)
        });
        if driven.is_err() {
            abort.store(true, Ordering::Relaxed);
        }
        driven
    });
    driven.map_err(|e| SwarmError::Run(e.to_string()))
}

/// Turns auctioneer state changes into progress reports.
struct Tracker<'a> {
    progress: &'a mut dyn FnMut(Progress),
    registered: usize,
    started: bool,
}

impl Tracker<'_> {
    fn update(&mut self, a: &Auctioneer) {
        if a.registered() != self.registered {
            self.registered = a.registered();
            (self.progress)(Progress::Registered {
                robots: self.registered,
                of: a.num_robots(),
            });
        }
        if a.auction_started() && !self.started {
            self.started = true;
            (self.progress)(Progress::AuctionStarted);
        }
    }
}

/// Robot `id` with its sampled traits and belief (what `rata-agent` does in its process).
pub fn new_robot(config: &SwarmConfig, id: u32, species: u16, now: Instant) -> Robot {
    let sp = &config.scenario.species[species as usize];
    let (belief, truth) = sample_robot(sp, species, config.knowledge, robot_seed(config.seed, id));
    Robot::new(config.run, id, belief, truth, config.register_timeout, now)
}

#[derive(Debug, Clone, Serialize)]
pub struct RobotLine {
    pub id: u32,
    pub species: String,
    /// The task's name, or null when unassigned or dropped.
    pub task: Option<String>,
}

#[derive(Debug, Clone, Serialize)]
pub struct Reference {
    pub method: String,
    pub assignment: Assignment,
    pub min_success: f64,
    pub min_log_success: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct GroundTruth {
    /// Per task: did the members' true traits meet every requirement (null if a member's
    /// traits are unknown: it never acknowledged).
    pub task_met: Vec<Option<bool>>,
    pub all_met: Option<bool>,
}

#[derive(Debug, Clone, Serialize)]
pub struct Timings {
    pub startup_s: f64,
    pub auction_s: f64,
    pub total_s: f64,
}

/// What a bidding round costs, split: the slowest robot's bid computation (the round's
/// critical path on the robots' side) and the rest (wake-ups, IPC, scheduling, and the
/// auctioneer's own work).
#[derive(Debug, Clone, Serialize)]
pub struct RoundCost {
    pub rounds: u64,
    pub mean_bidders: f64,
    pub mean_us: f64,
    pub bid_compute_us: f64,
    pub communication_us: f64,
}

impl RoundCost {
    fn of(rounds: &[crate::protocol::auctioneer::RoundTiming]) -> Self {
        let n = rounds.len().max(1) as f64;
        let mean = |f: &dyn Fn(&crate::protocol::auctioneer::RoundTiming) -> f64| {
            rounds.iter().map(f).sum::<f64>() / n
        };
        let (total, compute) = (
            mean(&|r| r.round_us as f64),
            mean(&|r| r.slowest_compute_us as f64),
        );
        RoundCost {
            rounds: rounds.len() as u64,
            mean_bidders: mean(&|r| r.bidders as f64),
            mean_us: total,
            bid_compute_us: compute,
            communication_us: total - compute,
        }
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct Latency {
    pub p50: u64,
    pub p99: u64,
    pub max: u64,
    pub samples: u64,
}

impl Latency {
    fn of(h: &hdrhistogram::Histogram<u64>) -> Self {
        let q = |p| {
            if h.is_empty() {
                0
            } else {
                h.value_at_quantile(p)
            }
        };
        Latency {
            p50: q(0.5),
            p99: q(0.99),
            max: h.max(),
            samples: h.len(),
        }
    }
}

/// The JSON document of `rata run --json`.
#[derive(Debug, Clone, Serialize)]
pub struct SwarmReport {
    pub scenario: String,
    pub transport: String,
    pub knowledge: String,
    pub seed: u64,
    pub run: String,
    pub assignment: Assignment,
    pub robots: Vec<RobotLine>,
    pub task_success: Vec<f64>,
    pub min_success: f64,
    pub min_log_success: f64,
    /// The exact species-level optimum (null if not computed or beyond the exact method).
    pub optimum: Option<Reference>,
    pub ratio_to_optimum: Option<f64>,
    /// The centralized greedy over the same beliefs and the same robots.
    pub greedy: Reference,
    pub greedy_agrees: bool,
    pub ground_truth: GroundTruth,
    pub rounds: u32,
    pub messages: u64,
    pub dropped: Vec<Dropped>,
    pub rejected_messages: Rejected,
    pub stopped: Option<String>,
    pub timings: Timings,
    pub latency_us: Latency,
    /// Per bid, microseconds the robot spent computing it.
    pub bid_compute_us: Latency,
    pub round_cost: RoundCost,
}

impl SwarmReport {
    fn new(config: &SwarmConfig, outcome: &Outcome, started: Instant, ended: Instant) -> Self {
        let sc = &config.scenario;
        let roster: &Roster = &outcome.roster;
        let board = Board::compute(roster, outcome.slots.clone());
        let min_log = board
            .task_log_success
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min);
        let assignment = greedy::to_assignment(roster, &outcome.slots);

        // The centralized greedy over the robots that took part.
        let start_slots: Vec<Slot> = outcome
            .slots
            .iter()
            .map(|s| {
                if *s == Slot::Gone {
                    Slot::Gone
                } else {
                    Slot::Out
                }
            })
            .collect();
        let central = greedy::run_rounds(roster, start_slots, config.stages);
        let central_board = Board::compute(roster, central.slots.clone());
        let central_min = central_board
            .task_log_success
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min);
        let greedy_ref = Reference {
            method: "greedy".into(),
            assignment: greedy::to_assignment(roster, &central.slots),
            min_success: central_min.exp(),
            min_log_success: central_min,
        };

        let optimum = config
            .with_optimum
            .then(|| solvers::solve(sc, Method::Exact, &Options::default()).ok())
            .flatten()
            .map(|s| Reference {
                method: "exact".into(),
                min_success: s.min_success(),
                min_log_success: s.min_log_success(),
                assignment: s.assignment,
            });
        let ratio = optimum
            .as_ref()
            .filter(|o| o.min_success > 0.0)
            .map(|o| min_log.exp() / o.min_success);

        let members = board.members(sc.num_tasks());
        let task_met: Vec<Option<bool>> = (0..sc.num_tasks())
            .map(|m| {
                let mut total = vec![0.0; sc.num_traits()];
                for &i in &members[m] {
                    let traits = outcome.true_traits[i].as_ref()?;
                    total.iter_mut().zip(traits).for_each(|(t, v)| *t += v);
                }
                Some(
                    sc.tasks[m]
                        .requirement
                        .iter()
                        .zip(&total)
                        .all(|(r, t)| r.is_none_or(|r| *t >= r)),
                )
            })
            .collect();
        let all_met = task_met
            .iter()
            .copied()
            .collect::<Option<Vec<bool>>>()
            .map(|v| v.iter().all(|&b| b));

        let secs = |a: Option<Instant>, b: Option<Instant>| match (a, b) {
            (Some(a), Some(b)) => b.saturating_duration_since(a).as_secs_f64(),
            _ => 0.0,
        };
        let h = &outcome.latency_us;
        SwarmReport {
            scenario: sc.name.clone(),
            transport: config.transport.name().into(),
            knowledge: config.knowledge.name().into(),
            seed: config.seed,
            run: format!("{:016x}", config.run),
            robots: outcome
                .slots
                .iter()
                .enumerate()
                .map(|(i, s)| RobotLine {
                    id: i as u32,
                    species: sc.species[roster.beliefs[i].species as usize].name.clone(),
                    task: s.task().map(|m| sc.tasks[m].name.clone()),
                })
                .collect(),
            assignment,
            task_success: board.task_log_success.iter().map(|l| l.exp()).collect(),
            min_success: min_log.exp(),
            min_log_success: min_log,
            optimum,
            ratio_to_optimum: ratio,
            greedy_agrees: central.slots == outcome.slots,
            greedy: greedy_ref,
            ground_truth: GroundTruth { task_met, all_met },
            rounds: outcome.rounds,
            messages: outcome.messages_sent + outcome.messages_received,
            dropped: outcome.dropped.clone(),
            rejected_messages: outcome.rejected.clone(),
            stopped: outcome.stopped.clone(),
            timings: Timings {
                startup_s: secs(Some(started), outcome.registered_at),
                auction_s: secs(outcome.first_round_at, outcome.final_at),
                total_s: ended.saturating_duration_since(started).as_secs_f64(),
            },
            latency_us: Latency::of(h),
            bid_compute_us: Latency::of(&outcome.compute_us),
            round_cost: RoundCost::of(&outcome.round_timings),
        }
    }
}
