//! A whole swarm run: robots as OS processes over iceoryx2 (or as threads over channels),
//! the auctioneer driven here, every child reaped, shared memory cleaned up, and the
//! outcome set beside the centralized references.

pub(crate) mod children;
#[cfg(feature = "zenoh")]
mod hosts_run;
pub mod mission;
pub mod preflight;
mod report;
pub(crate) mod resources;
mod steering;
pub mod tracing;
#[cfg(feature = "zenoh")]
mod zenoh_run;

pub use report::{
    BoundReport, CertificateReport, GroundTruth, HostLost, HostsReport, Latency, Reached,
    Reference, ReferenceStatus, RobotLine, RoundCost, SwarmReport, Timings, TraceWritten, Verdict,
};
pub use resources::Usage;

use crate::trace::chrome::RobotTrack;
use crate::trace::record::stretch;
use crate::trace::{Kind, Recorder, RobotTrace};
use crate::transport::premises::Premises;
use crate::transport::{self, Link, TransportError, channels, ipc, runtime};
use children::Children;
use rata_proto::bidding::Stages;
use rata_proto::knowledge::{Knowledge, robot_seed, sample_robot};
use rata_proto::model::{Scenario, VarianceModel};
use rata_proto::protocol::wire::RunSecret;
use rata_proto::protocol::{Auctioneer, AuctioneerConfig, Robot};
use std::path::PathBuf;
use std::process::Child;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Robots a swarm may have (one process each).
pub const MAX_ROBOTS: u32 = 2000;
/// How long exited robots get to end before they are killed.
const REAP_GRACE: Duration = Duration::from_secs(3);
/// The longest any duration flag may be.
pub const MAX_DURATION: Duration = Duration::from_secs(24 * 3600);

/// What carries the swarm's messages.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TransportKind {
    /// Robots as processes over iceoryx2 shared memory.
    Iceoryx2,
    /// Robots as threads over in-process channels: the baseline.
    Channels,
    /// Robots as processes over zenoh (TCP): on this host or others (feature `zenoh`).
    Zenoh,
}

impl TransportKind {
    /// The transport's name, as `--transport` takes it.
    pub fn name(self) -> &'static str {
        match self {
            TransportKind::Iceoryx2 => "iceoryx2",
            TransportKind::Channels => "channels",
            TransportKind::Zenoh => "zenoh",
        }
    }
}

/// Whether this build has the zenoh transport.
pub const HAS_ZENOH: bool = cfg!(feature = "zenoh");

impl std::str::FromStr for TransportKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "iceoryx2" => Ok(TransportKind::Iceoryx2),
            "channels" => Ok(TransportKind::Channels),
            "zenoh" if HAS_ZENOH => Ok(TransportKind::Zenoh),
            "zenoh" => Err(
                "zenoh: this build has no zenoh transport (build with --features rata-core/zenoh)"
                    .into(),
            ),
            _ => Err(format!(
                "unknown transport {s:?} (iceoryx2, channels{})",
                if HAS_ZENOH { " or zenoh" } else { "" }
            )),
        }
    }
}

/// Everything one swarm run needs.
#[derive(Debug, Clone)]
pub struct SwarmConfig {
    /// The scenario.
    pub scenario: Scenario,
    /// What carries the messages.
    pub transport: TransportKind,
    /// What the robots know of their own traits.
    pub knowledge: Knowledge,
    /// Seed of the robots' true traits and measurements.
    pub seed: u64,
    /// The run's id: names its services and files.
    pub run: u64,
    /// A robot that has not bid this long after a round's broadcast is dropped.
    pub bid_timeout: Duration,
    /// Robots not registered this long after the spawn are left out.
    pub register_timeout: Duration,
    /// Wait for robots started by hand instead of spawning them (iceoryx2 only).
    pub attach: bool,
    /// The robot executable (iceoryx2).
    pub agent: PathBuf,
    /// Emulated delay before each robot's bid.
    pub bid_delay: Duration,
    /// The auction's stages.
    pub stages: Stages,
    /// Lanes its restarts run in (1 to `lanes::MAX_LANES`).
    pub lanes: usize,
    /// Its restarts are steered by a certificate, where the beliefs are the priors
    /// (`solvers::certificate`; `rata run --unsteered` turns it off).
    pub steered: bool,
    /// Compute the centralized references (exact optimum, greedy) beside the result.
    pub with_optimum: bool,
    /// Seconds the references may take (`--reference-seconds`; 0: none).
    pub reference_seconds: f64,
    /// Robots that die mid-run (fault injection): (robot id, messages it handles first).
    pub faults: Vec<(u32, u32)>,
    /// How the auctioneer waits for bids: woken by events, or busy-polling (robots always
    /// sleep until woken: a swarm of spinning robots would starve a small machine).
    pub wait: crate::bench::Wait,
    /// Zenoh: the auctioneer's endpoint and configuration, and the robots'.
    pub zenoh: ZenohSettings,
    /// Write the run's timeline here (`--trace`): a Chrome trace-event file.
    pub trace: Option<PathBuf>,
    /// Spread the robots over hosts, a gateway on each (`--hosts`; zenoh between hosts).
    pub hosts: Option<HostsSettings>,
}

/// `--hosts K` and `--host-plans DIR`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct HostsSettings {
    /// Hosts the robots are spread over, in contiguous blocks of ids.
    pub count: u32,
    /// Where each host's plan is written (default: the run's private directory).
    pub plans: Option<PathBuf>,
}

/// Robots a swarm spread over hosts may have.
pub const MAX_HOSTED_ROBOTS: u32 = 10_000;

/// `--listen`, `--connect`, `--zenoh-config`, `--robot-zenoh-config`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ZenohSettings {
    /// Where the auctioneer listens (port 0: a free port, chosen at start).
    pub listen: String,
    /// What robots connect to (default: the listen endpoint).
    pub connect: Option<String>,
    /// The auctioneer's zenoh configuration file (`--zenoh-config`).
    pub config_file: Option<PathBuf>,
    /// The robots' (`--robot-zenoh-config`).
    pub robot_config_file: Option<PathBuf>,
}

/// The auctioneer's endpoint by default: loopback, a free port.
pub const DEFAULT_LISTEN: &str = "tcp/127.0.0.1:0";

impl Default for ZenohSettings {
    fn default() -> Self {
        ZenohSettings {
            listen: DEFAULT_LISTEN.into(),
            connect: None,
            config_file: None,
            robot_config_file: None,
        }
    }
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
            stages: Stages::RESTARTS,
            lanes: rata_proto::lanes::LANES,
            steered: true,
            with_optimum: true,
            reference_seconds: rata_solvers::DEFAULT_REFERENCE_SECONDS,
            wait: crate::bench::Wait::Event,
            faults: Vec::new(),
            zenoh: ZenohSettings::default(),
            trace: None,
            hosts: None,
        }
    }
}

/// Why a swarm run failed: its configuration, the machine, or something while it ran.
#[derive(Debug, thiserror::Error)]
pub enum SwarmError {
    /// The configuration cannot run: the flag or field, and what is wrong with its value
    /// (exit status 2).
    #[error("{field}: {why}")]
    Config {
        /// The flag or field (`--lanes`, `species[*].count`).
        field: String,
        /// What is wrong, with the value given.
        why: String,
    },
    /// The machine lacks what the swarm needs (checked before any robot starts).
    #[error("{robots} robots over {transport}: {shortfall}")]
    Refused {
        /// Robots asked for.
        robots: u64,
        /// The transport's name.
        transport: &'static str,
        /// What is short.
        shortfall: preflight::Shortfall,
    },
    /// A robot process could not be started.
    #[error("spawn {}: {source}", agent.display())]
    Spawn {
        /// The robot executable.
        agent: PathBuf,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
    /// The run's trace could not be merged or written.
    #[error("--trace {}: {why}", file.display())]
    Trace {
        /// The trace file.
        file: PathBuf,
        /// What failed.
        why: String,
    },
    /// The address to listen on could not be had.
    #[error("--listen {locator}: {source}")]
    Listen {
        /// The locator asked for.
        locator: String,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
    /// The transport failed (its error, and iceoryx2's or zenoh's beneath it, as sources).
    #[error(transparent)]
    Transport(#[from] TransportError),
    /// The per-user directory, the run's lock or a key file could not be had.
    #[error(transparent)]
    Runtime(#[from] transport::runtime::RuntimeError),
}

/// What a user watching the run is told as it goes.
#[derive(Debug, Clone, PartialEq)]
pub enum Progress {
    /// Services are up; with `attach`, robots may be started now (each with its key file).
    Listening {
        /// The run's id.
        run: u64,
        /// Per robot, the file its keys are in.
        key_files: Vec<PathBuf>,
    },
    /// Robots have registered.
    Registered {
        /// So many.
        robots: usize,
        /// Of so many.
        of: usize,
    },
    /// The first round is out.
    AuctionStarted,
    /// The auction is over; the references (optimum, greedy) are being computed.
    Referencing,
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

impl SwarmError {
    /// A configuration error at `field`.
    pub fn config(field: &str, why: impl Into<String>) -> Self {
        SwarmError::Config {
            field: field.into(),
            why: why.into(),
        }
    }
}

/// Checks a duration flag: positive and at most a day.
pub fn check_duration(flag: &str, d: Duration) -> Result<(), SwarmError> {
    if d.is_zero() || d > MAX_DURATION {
        let why = format!("must be more than 0 and at most a day, got {d:?}");
        return Err(SwarmError::config(flag, why));
    }
    Ok(())
}

/// A zenoh TCP locator: `tcp/HOST:PORT`.
fn check_locator(flag: &str, locator: &str) -> Result<(), SwarmError> {
    let ok = locator
        .strip_prefix("tcp/")
        .and_then(|a| a.rsplit_once(':'))
        .is_some_and(|(host, port)| !host.is_empty() && port.parse::<u16>().is_ok());
    if ok {
        Ok(())
    } else {
        Err(SwarmError::config(
            flag,
            format!("expected tcp/HOST:PORT, got {locator:?}"),
        ))
    }
}

/// Whether `config` can run: robots, durations, transport and fault plan (a named field
/// if not).
pub fn check(config: &SwarmConfig) -> Result<(), SwarmError> {
    let n = config.scenario.num_robots();
    if n == 0 {
        return Err(SwarmError::config(
            "species[*].count",
            "the swarm has no robots",
        ));
    }
    match &config.hosts {
        None if n > MAX_ROBOTS => {
            let why = format!("at most {MAX_ROBOTS} robots in a swarm on one host, got {n}");
            return Err(SwarmError::config("species[*].count", why));
        }
        None => {}
        Some(h) => check_hosts(config, h, n)?,
    }
    let most = rata_proto::lanes::MAX_LANES;
    if !(1..=most).contains(&config.lanes) {
        let why = format!("expected 1 to {most}, got {}", config.lanes);
        return Err(SwarmError::config("--lanes", why));
    }
    if let Knowledge::Measured { obs_noise } = config.knowledge {
        if config.scenario.variance_model == VarianceModel::Correlated {
            return Err(SwarmError::config(
                "--knowledge measured",
                "needs variance_model = \"independent\" (robots of a correlated species share one draw), got \"correlated\"",
            ));
        }
        rata_proto::knowledge::check_obs_noise(obs_noise)
            .map_err(|why| SwarmError::config("--obs-noise", why))?;
    }
    check_duration("--bid-timeout", config.bid_timeout)?;
    check_duration("--register-timeout", config.register_timeout)?;
    if config.bid_delay > MAX_DURATION {
        let why = format!("at most a day, got {:?}", config.bid_delay);
        return Err(SwarmError::config("--bid-delay-ms", why));
    }
    if config.attach && config.transport == TransportKind::Channels {
        return Err(SwarmError::config(
            "--attach",
            "robots started by hand need --transport iceoryx2 or zenoh",
        ));
    }
    if config.transport == TransportKind::Zenoh {
        check_locator("--listen", &config.zenoh.listen)?;
        if let Some(c) = &config.zenoh.connect {
            check_locator("--connect", c)?;
        }
        if config.attach && config.zenoh.connect.is_none() && config.zenoh.listen.ends_with(":0") {
            let why = format!(
                "robots started by hand must know the port: give one (--listen tcp/ADDR:PORT), got {:?}",
                config.zenoh.listen
            );
            return Err(SwarmError::config("--listen", why));
        }
    }
    Ok(())
}

fn check_hosts(config: &SwarmConfig, hosts: &HostsSettings, n: u32) -> Result<(), SwarmError> {
    let most = rata_proto::protocol::hosts::MAX_HOSTS;
    if !(1..=most).contains(&hosts.count) {
        let why = format!("expected 1 to {most}, got {}", hosts.count);
        return Err(SwarmError::config("--hosts", why));
    }
    if config.transport != TransportKind::Zenoh {
        let why = format!(
            "hosts speak zenoh to the auctioneer: needs --transport zenoh, got {}",
            config.transport.name()
        );
        return Err(SwarmError::config("--hosts", why));
    }
    let per_host = n.div_ceil(hosts.count);
    if n > MAX_HOSTED_ROBOTS || per_host > MAX_ROBOTS {
        let why = format!(
            "at most {MAX_HOSTED_ROBOTS} robots over hosts and {MAX_ROBOTS} on each, got {n} on {} ({per_host} on the fullest)",
            hosts.count
        );
        return Err(SwarmError::config("species[*].count", why));
    }
    if n < hosts.count {
        let why = format!(
            "every host needs a robot: {n} robots on {} hosts",
            hosts.count
        );
        return Err(SwarmError::config("--hosts", why));
    }
    Ok(())
}

/// In spin mode a robot that just sent (bid) busy-polls this long before it sleeps until
/// woken: long enough to catch the next round's announcement, short enough that a swarm
/// larger than the cores does not starve them (it yields between polls).
pub const ROBOT_SPIN_WINDOW: Duration = Duration::from_micros(300);

/// The auctioneer spins through every wait in spin mode (it is one process).
fn auctioneer_spin(config: &SwarmConfig) -> Option<Duration> {
    (config.wait == crate::bench::Wait::Spin).then_some(MAX_DURATION)
}

/// How many messages robot `id` handles before it dies, if it is to (fault injection).
pub fn fault_of(config: &SwarmConfig, id: u32) -> Option<u32> {
    config
        .faults
        .iter()
        .find(|(r, _)| *r == id)
        .map(|(_, n)| *n)
}

/// The arguments of `rata-agent` for robot `id` of this run; its keys come from
/// `key_file` (`-`: standard input).
pub fn agent_args(
    config: &SwarmConfig,
    id: u32,
    species: u16,
    key_file: &str,
    spawned: bool,
) -> Vec<String> {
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
        "--key-file".into(),
        key_file.into(),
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
    if config.wait == crate::bench::Wait::Spin {
        args.extend(["--wait".into(), "spin".into()]);
    }
    if let Some(n) = fault_of(config, id) {
        args.extend(["--die-after-messages".into(), n.to_string()]);
    }
    if config.transport == TransportKind::Zenoh {
        args.extend(["--transport".into(), "zenoh".into()]);
        let connect = config
            .zenoh
            .connect
            .as_ref()
            .unwrap_or(&config.zenoh.listen);
        args.extend(["--connect".into(), connect.clone()]);
        if let Some(f) = &config.zenoh.robot_config_file {
            args.extend(["--zenoh-config".into(), f.display().to_string()]);
        }
    }
    if let Some(dir) = tracing::robot_trace_dir(config) {
        let file = tracing::robot_trace_file(&dir, id);
        args.extend(["--trace".into(), file.display().to_string()]);
    }
    if spawned {
        args.push("--exit-with-parent".into());
    }
    args
}

/// Runs one swarm to its end, references included (if asked), and writes its trace (if
/// asked). `interrupted` stops it cleanly (Ctrl-C), the references' computation included.
pub fn run(
    config: &SwarmConfig,
    interrupted: &AtomicBool,
    progress: &mut dyn FnMut(Progress),
) -> Result<SwarmReport, SwarmError> {
    let (mut report, mut trace) = run_auction(config, interrupted, progress)?;
    if config.with_optimum && report.verdict == Verdict::Complete {
        progress(Progress::Referencing);
        report.add_references(
            config,
            interrupted,
            trace.as_mut().map(|t| &mut t.auctioneer),
        );
    }
    write_trace(&mut report, config, trace)?;
    Ok(report)
}

/// Runs the auction of one swarm, without its references: the report, and the run's trace
/// still to be written (`write_trace`) once the references are added, if they are.
pub fn run_auction(
    config: &SwarmConfig,
    interrupted: &AtomicBool,
    progress: &mut dyn FnMut(Progress),
) -> Result<(SwarmReport, Option<tracing::RunTrace>), SwarmError> {
    run_directed(config, interrupted, progress, None)
}

/// `run_auction`, with a mission's director playing its events once the first allocation
/// is confirmed (the swarm holds between them, and is dismissed after the last).
fn run_directed(
    config: &SwarmConfig,
    interrupted: &AtomicBool,
    progress: &mut dyn FnMut(Progress),
    director: Option<&mut mission::Director>,
) -> Result<(SwarmReport, Option<tracing::RunTrace>), SwarmError> {
    check(config)?;
    let started = Instant::now();
    let usage = resources::Watch::start(config.run);
    // A mission's swarm has ids for the robots that join it later, reserved from the start.
    let species = director
        .as_ref()
        .map_or_else(|| species_of(&config.scenario), |d| d.robots().to_vec());
    let secret = RunSecret::random();
    let mut acfg = AuctioneerConfig::new(config.run, secret.clone());
    acfg.bid_timeout = config.bid_timeout;
    acfg.register_timeout = config.register_timeout;
    acfg.stages = config.stages;
    acfg.lanes = config.lanes;
    // Restarts are steered by a certificate from the species' priors (robots of their own
    // beliefs have none: the species bound is not theirs).
    acfg.steered = config.steered && config.stages.restarts && config.knowledge == Knowledge::Prior;
    acfg.mission = director.is_some();
    let steered = acfg.steered;
    let mut auctioneer = Auctioneer::new(&config.scenario, species.clone(), acfg, started);
    if let Some(d) = &director {
        auctioneer.reserve(d.initial());
    }
    let stop_certificate = AtomicBool::new(false);
    let trace = tracing::RunTrace::begin(config, &secret)?;
    std::thread::scope(|scope| {
        let steering = steered.then(|| {
            let flags = (&stop_certificate, interrupted);
            steering::Steering::start(scope, &config.scenario, flags)
        });
        let tracker = Tracker {
            progress,
            registered: 0,
            started: false,
            usage,
            heartbeat: None,
            trace,
            steering,
            director,
            hosts: None,
        };
        drive_and_report(
            config,
            (&species, &secret),
            &mut auctioneer,
            tracker,
            interrupted,
            started,
        )
    })
}

/// Drives the auction over the configured transport to its end, and makes its report.
fn drive_and_report(
    config: &SwarmConfig,
    (species, secret): (&[u16], &RunSecret),
    auctioneer: &mut Auctioneer,
    mut tracker: Tracker<'_>,
    interrupted: &AtomicBool,
    started: Instant,
) -> Result<(SwarmReport, Option<tracing::RunTrace>), SwarmError> {
    let is_interrupted = || interrupted.load(Ordering::Relaxed);
    let drive: Driver = match config.transport {
        TransportKind::Iceoryx2 => run_processes,
        TransportKind::Channels => run_threads,
        #[cfg(feature = "zenoh")]
        TransportKind::Zenoh if config.hosts.is_some() => hosts_run::run,
        #[cfg(feature = "zenoh")]
        TransportKind::Zenoh => zenoh_run::run,
        #[cfg(not(feature = "zenoh"))]
        TransportKind::Zenoh => {
            return Err(SwarmError::config(
                "--transport zenoh",
                "this build has no zenoh transport",
            ));
        }
    };
    let driven = drive(
        config,
        species,
        secret,
        auctioneer,
        &mut tracker,
        &is_interrupted,
    );
    let certificate_s = tracker.steering.take().and_then(|s| s.seconds);
    let mut trace = tracker.trace.take();
    if let Err(e) = driven {
        // A run that failed leaves no robots' directory behind.
        if let Some(t) = trace {
            t.abandon();
        }
        return Err(e);
    }
    let auction_done = Instant::now();
    let usage = tracker.usage.finish();
    let outcome = auctioneer.outcome();
    if let Some(t) = &mut trace {
        t.auctioneer.stretches(&outcome);
    }
    // A mission's report names the tasks as its last event left them.
    let named;
    let reported = match &tracker.director {
        Some(d) => {
            named = SwarmConfig {
                scenario: mission::final_scenario(d.plan()),
                ..config.clone()
            };
            &named
        }
        None => config,
    };
    let mut report = SwarmReport::new(reported, &outcome, usage, started, auction_done);
    if let (Some(c), Some(s)) = (&mut report.certificate, certificate_s) {
        c.seconds = s;
    }
    report.hosts = tracker.hosts.take();
    Ok((report, trace))
}

/// Merges and writes the run's trace, if it has one, and says so in the report.
pub fn write_trace(
    report: &mut SwarmReport,
    config: &SwarmConfig,
    trace: Option<tracing::RunTrace>,
) -> Result<(), SwarmError> {
    if let Some(t) = trace {
        let bytes = t.finish(config).map_err(|why| SwarmError::Trace {
            file: config.trace.clone().unwrap_or_default(),
            why,
        })?;
        report.trace = Some(report::TraceWritten {
            file: config.trace.clone().unwrap_or_default(),
            bytes,
        });
    }
    Ok(())
}

/// Runs the auction over one transport: robots up, the auction driven to its end, robots
/// and the transport's resources gone.
type Driver = fn(
    &SwarmConfig,
    &[u16],
    &RunSecret,
    &mut Auctioneer,
    &mut Tracker<'_>,
    &dyn Fn() -> bool,
) -> Result<(), SwarmError>;

/// Robots as processes over iceoryx2: spawn (unless attached), drive, reap, clean up.
fn run_processes(
    config: &SwarmConfig,
    species: &[u16],
    secret: &RunSecret,
    auctioneer: &mut Auctioneer,
    tracker: &mut Tracker<'_>,
    is_interrupted: &dyn Fn() -> bool,
) -> Result<(), SwarmError> {
    preflight::check(config, species.len() as u64)?;
    let premises = Premises::take(config.run)?;
    tracker.heartbeat = Some(premises.heartbeat());
    let tasks = config.scenario.num_tasks();
    let dims = ipc::Dimensions {
        robots: species.len(),
        tasks: tracker.director.as_ref().map_or(tasks, |d| d.max_tasks()),
        traits: config.scenario.num_traits(),
    };
    let making = Instant::now();
    let made = ipc::AuctioneerLink::create(config.run, dims);
    if let Some(t) = &mut tracker.trace {
        t.auctioneer.span_since(Kind::Services, 0, making, 0);
    }
    // Nothing of a run that could not start stays behind (the premises see to it).
    let mut link = made?;
    link.set_spin(auctioneer_spin(config));
    listening(config, species.len(), secret, premises.lock(), tracker)?;
    let failure = spawn_and_drive(
        config,
        species,
        secret,
        auctioneer,
        tracker,
        is_interrupted,
        &mut link,
        &mut Vec::new,
    );
    drop(link);
    // Robots started by hand leave when dismissed.
    premises.release(if config.attach {
        REAP_GRACE
    } else {
        Duration::ZERO
    });
    failure.map_or(Ok(()), Err)
}

/// The run is listening: with `attach`, each robot's key file is written (into the run's
/// private directory) for the user to hand it.
fn listening(
    config: &SwarmConfig,
    robots: usize,
    secret: &RunSecret,
    lock: &runtime::RunLock,
    tracker: &mut Tracker<'_>,
) -> Result<(), SwarmError> {
    let mut key_files = Vec::new();
    if config.attach {
        for id in 0..robots as u32 {
            let text = secret.credentials(id).to_text();
            key_files.push(lock.write_key_file(id, &text)?);
        }
    }
    (tracker.progress)(Progress::Listening {
        run: config.run,
        key_files,
    });
    Ok(())
}

/// Spawns the robots (unless attached), drives the auction over `link` until it is done,
/// drops at once each robot whose process exits (or that `lost` names: a transport's own
/// death notices), then reaps them all and takes what came after the end. The failure, if
/// one stopped the run.
#[allow(clippy::too_many_arguments)]
fn spawn_and_drive(
    config: &SwarmConfig,
    species: &[u16],
    secret: &RunSecret,
    auctioneer: &mut Auctioneer,
    tracker: &mut Tracker<'_>,
    is_interrupted: &dyn Fn() -> bool,
    link: &mut dyn transport::Link,
    lost: &mut dyn FnMut() -> Vec<(u32, String)>,
) -> Option<SwarmError> {
    let mut children = Children::new();
    let mut failure = None;
    let mut trace = tracker.trace.take();
    // A mission's robots that join later are spawned when they do.
    let first_wave = tracker
        .director
        .as_ref()
        .map_or(species.len(), |d| d.initial());
    if !config.attach {
        let spawning = Instant::now();
        for (id, &s) in species.iter().enumerate().take(first_wave) {
            tracker.beat();
            let start = Instant::now();
            let spawned = spawn_robot(config, id as u32, s, secret, children.group());
            if let Some(t) = &mut trace {
                t.auctioneer.span_since(Kind::Spawn, 0, start, id as u32);
            }
            match spawned {
                Ok(child) => children.push(id as u32, child),
                Err(source) => {
                    let e = SwarmError::Spawn {
                        agent: config.agent.clone(),
                        source,
                    };
                    // Stop the robots already up; reaping and cleanup follow below.
                    auctioneer.stop(Instant::now(), &e.to_string());
                    failure = Some(e);
                    break;
                }
            }
        }
        if let Some(t) = &mut trace {
            t.auctioneer
                .span_since(Kind::Stretch, stretch::SPAWN, spawning, 0);
        }
    }
    tracker.usage.watch_robots(&children.pids());
    let driven = transport::drive_auctioneer(
        auctioneer,
        link,
        is_interrupted,
        &mut |a| {
            tracker.update(a);
            for (id, why) in lost() {
                a.robot_lost(Instant::now(), id, &why);
            }
            // A robot process that exited before the end is lost: no need to wait for its bid
            // timeout. (A waitpid on the swarm's process group at most every 5 ms: see `children`.) A
            // clean exit follows an acknowledgement that may still be in flight. Before the
            // director looks, so that it sees the repair a death starts in the same step.
            for (id, status) in children.exited().into_iter().filter(|(_, s)| !s.success()) {
                a.robot_lost(Instant::now(), id, &runtime::exit_reason(status));
            }
            tracker.direct(a, &mut |order| match order {
                mission::Order::Kill(id) => {
                    children.kill(id);
                    true
                }
                mission::Order::Spawn(id) => {
                    let s = species[id as usize];
                    let spawned = spawn_robot(config, id, s, secret, children.group());
                    spawned.map(|child| children.push(id, child)).is_ok()
                }
            });
        },
        trace.as_mut().map(|t| &mut t.auctioneer),
    );
    let traced = trace.as_mut().map(|t| &mut t.auctioneer);
    if let Err(e) = driven {
        auctioneer.stop(Instant::now(), &format!("transport failure: {e}"));
        let _ = transport::flush_traced(auctioneer, link, traced);
        failure.get_or_insert(e.into());
    }
    children.reap(REAP_GRACE);
    // Answers that came after the end (late duplicates of acknowledgements) are counted
    // as such, not as rejected.
    let _ = link.drain(&mut |bytes| auctioneer.handle_bytes(Instant::now(), bytes));
    tracker.usage.sample();
    tracker.trace = trace;
    failure
}

/// Spawns robot `id` into the swarm's process group `group` (see `children::spawn`).
fn spawn_robot(
    config: &SwarmConfig,
    id: u32,
    species: u16,
    secret: &RunSecret,
    group: i32,
) -> std::io::Result<Child> {
    let args = agent_args(config, id, species, "-", true);
    let keys = secret.credentials(id).to_text();
    children::spawn(&config.agent, &args, &keys, group)
}

/// Robots as threads over channels.
fn run_threads(
    config: &SwarmConfig,
    species: &[u16],
    secret: &RunSecret,
    auctioneer: &mut Auctioneer,
    tracker: &mut Tracker<'_>,
    is_interrupted: &dyn Fn() -> bool,
) -> Result<(), SwarmError> {
    let (mut link, robot_links) = channels::links(species.len());
    link.spin = auctioneer_spin(config).is_some();
    (tracker.progress)(Progress::Listening {
        run: config.run,
        key_files: Vec::new(),
    });
    let abort = AtomicBool::new(false);
    // Robot threads that died (fault injection): the auctioneer is told at once, as it is
    // of a robot process that exits.
    let died: Vec<AtomicBool> = (0..species.len()).map(|_| AtomicBool::new(false)).collect();
    // Robot threads a mission kills: each stops at once, without a word. Those that join
    // later wait to be started.
    let killed: Vec<AtomicBool> = (0..species.len()).map(|_| AtomicBool::new(false)).collect();
    let first_wave = tracker
        .director
        .as_ref()
        .map_or(species.len(), |d| d.initial());
    let started: Vec<AtomicBool> = (0..species.len())
        .map(|id| AtomicBool::new(id < first_wave))
        .collect();
    let mut told = vec![false; species.len()];
    let mut trace = tracker.trace.take();
    let tracing = trace.is_some();
    let driven = std::thread::scope(|scope| {
        let mut robots = Vec::new();
        for (id, mut robot_link) in robot_links.into_iter().enumerate() {
            let fault = fault_of(config, id as u32);
            let (died, killed, started) = (&died[id], &killed[id], &started[id]);
            if config.wait == crate::bench::Wait::Spin {
                robot_link.spin = Some(ROBOT_SPIN_WINDOW);
            }
            let (s, abort) = (species[id], &abort);
            let secret = secret.clone();
            let thread = std::thread::Builder::new()
                .stack_size(256 << 10)
                .spawn_scoped(scope, move || {
                    if !started.load(Ordering::Relaxed) {
                        while !started.load(Ordering::Relaxed) {
                            if abort.load(Ordering::Relaxed) {
                                return None;
                            }
                            std::thread::park_timeout(Duration::from_millis(5));
                        }
                        robot_link.forget_history();
                    }
                    let mut robot_trace = tracing.then(|| RobotTrace::new(Recorder::in_memory()));
                    let mut robot = new_robot(config, id as u32, s, &secret, Instant::now());
                    let quit = || abort.load(Ordering::Relaxed) || killed.load(Ordering::Relaxed);
                    let mut dying;
                    let link: &mut dyn Link = match fault {
                        Some(n) => {
                            dying = transport::dying::Dying::new(&mut robot_link, n, false);
                            &mut dying
                        }
                        None => &mut robot_link,
                    };
                    let driven = transport::drive_robot(
                        &mut robot,
                        link,
                        &quit,
                        config.bid_delay,
                        robot_trace.as_mut(),
                    );
                    if driven.is_err() {
                        died.store(true, Ordering::Relaxed);
                    }
                    robot_trace.map(|t| RobotTrack {
                        robot: id as u32,
                        species: tracing::species_name(&config.scenario, s),
                        pid: std::process::id(),
                        records: t.into_recorder().into_records(),
                        lost: 0,
                        same_clock: true,
                    })
                })
                .expect("spawn a robot thread");
            robots.push(thread);
        }
        let driven = transport::drive_auctioneer(
            auctioneer,
            &mut link,
            is_interrupted,
            &mut |a| {
                tracker.update(a);
                // (Before the director looks, as for processes.)
                for (id, d) in died.iter().enumerate() {
                    if !told[id] && d.load(Ordering::Relaxed) {
                        told[id] = true;
                        a.robot_lost(
                            Instant::now(),
                            id as u32,
                            "robot thread died (fault injection)",
                        );
                    }
                }
                tracker.direct(a, &mut |order| {
                    let (flags, id) = match order {
                        mission::Order::Kill(id) => (&killed, id),
                        mission::Order::Spawn(id) => (&started, id),
                    };
                    flags[id as usize].store(true, Ordering::Relaxed);
                    true
                });
            },
            trace.as_mut().map(|t| &mut t.auctioneer),
        );
        if driven.is_err() {
            abort.store(true, Ordering::Relaxed);
        }
        let _ = link.drain(&mut |bytes| auctioneer.handle_bytes(Instant::now(), bytes));
        // Robots still waiting (for a dismissal they missed) see their auctioneer go.
        drop(link);
        let tracks = robots.into_iter().filter_map(|h| h.join().ok().flatten());
        if let Some(t) = &mut trace {
            t.threads = tracks.collect();
        }
        driven
    });
    tracker.trace = trace;
    Ok(driven?)
}

/// Turns auctioneer state changes into progress reports, and samples resource use.
struct Tracker<'a> {
    progress: &'a mut dyn FnMut(Progress),
    registered: usize,
    started: bool,
    usage: resources::Watch,
    /// Beaten at each step of the driver (iceoryx2: see `ipc::Unsticker`).
    heartbeat: Option<ipc::Heartbeat>,
    /// The run's timeline, if traced (taken by the driver while it drives).
    trace: Option<tracing::RunTrace>,
    /// The certificate on its way to the auctioneer, if it steers.
    steering: Option<steering::Steering<'a>>,
    /// A mission's director, playing its events.
    director: Option<&'a mut mission::Director>,
    /// What crossed between the hosts, in a run over hosts.
    hosts: Option<HostsReport>,
}

impl Tracker<'_> {
    /// A mission's next event, if it is due (`order` kills or starts a robot's process or
    /// thread, and says whether it could).
    fn direct(&mut self, a: &mut Auctioneer, order: &mut dyn FnMut(mission::Order) -> bool) {
        if let Some(d) = &mut self.director {
            d.direct(a, Instant::now(), order);
        }
    }

    fn beat(&self) {
        if let Some(h) = &self.heartbeat {
            h.beat();
        }
    }

    fn update(&mut self, a: &mut Auctioneer) {
        if let Some(s) = &mut self.steering {
            s.hand_over(a);
        }
        self.beat();
        self.usage.sample_now_and_then();
        if a.registered() != self.registered {
            self.registered = a.registered();
            (self.progress)(Progress::Registered {
                robots: self.registered,
                of: a.num_robots(),
            });
        }
        if a.auction_started() && !self.started {
            self.started = true;
            // Every robot is up and has the roster: a sample now, however short the run.
            self.usage.sample();
            (self.progress)(Progress::AuctionStarted);
        }
    }
}

/// Robot `id` with its sampled traits and belief (what `rata-agent` does in its process).
pub fn new_robot(
    config: &SwarmConfig,
    id: u32,
    species: u16,
    secret: &RunSecret,
    now: Instant,
) -> Robot {
    let sp = &config.scenario.species[species as usize];
    let seed = robot_seed(config.seed, id);
    let traits = sample_robot(sp, species, config.knowledge, seed);
    Robot::new(config.run, id, secret.credentials(id), traits, seed, now)
}
