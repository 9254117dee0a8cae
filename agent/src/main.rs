//! `rata-agent`: one robot of a rata swarm, as its own OS process. It samples its true
//! traits, forms its belief, and takes part in the run's auction over iceoryx2 until the
//! auction ends, it is told to stop, or its auctioneer is gone.

use clap::Parser;
use rata_core::swarm::{MAX_DURATION, TransportKind};
use rata_core::trace::{Kind, Recorder, RobotTrace, TrackHeader, handover, record};
use rata_core::transport::{self, RobotEnd, ipc, runtime};
use rata_proto::knowledge::{Knowledge, KnowledgeKind, check_obs_noise, robot_seed, sample_robot};
use rata_proto::model::{Species, VarianceModel};
use rata_proto::protocol::wire::Credentials;
use rata_proto::protocol::{Robot, RobotExit};
use std::io::Read;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

#[derive(Parser)]
#[command(
    name = "rata-agent",
    version,
    about = "One robot of a rata swarm (normally started by `rata run`; `rata run --attach` prints the command for each robot)"
)]
struct Args {
    /// The run's id (hex), as `rata run` prints it
    #[arg(long)]
    run: String,
    /// This robot's id: its index in the swarm, robots numbered species by species
    #[arg(long)]
    robot: u32,
    /// Index of this robot's species in the scenario
    #[arg(long)]
    species: u16,
    /// The species' trait means, comma-separated
    #[arg(long, value_delimiter = ',', required = true)]
    mean: Vec<f64>,
    /// The species' trait variances, comma-separated
    #[arg(long, value_delimiter = ',', required = true)]
    variance: Vec<f64>,
    /// The run's seed (mixed with the robot id)
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// prior: believe the species distribution; measured: the posterior after a noisy self-measurement
    #[arg(long, default_value = "prior")]
    knowledge: KnowledgeKind,
    /// Standard deviation of the self-measurement (measured knowledge)
    #[arg(long, default_value_t = 1.0)]
    obs_noise: f64,
    /// The scenario's variance model: independent or correlated (measured knowledge needs independent)
    #[arg(long, default_value = "independent")]
    variance_model: VarianceModel,
    /// This robot's keys (two lines of hex, written by `rata run --attach`); - reads them from standard input
    #[arg(long)]
    key_file: String,
    /// Hold every bid back this long (milliseconds; emulates a slower robot or link)
    #[arg(long, default_value_t = 0)]
    bid_delay_ms: u64,
    /// How long to wait for the run's services to appear (seconds)
    #[arg(long, default_value_t = 10.0)]
    join_timeout: f64,
    /// event: sleep until woken; spin: busy-poll briefly after each bid, then sleep
    #[arg(long, default_value = "event")]
    wait: rata_core::bench::Wait,
    /// Fault injection: SIGKILL this robot after it has handled this many messages
    #[arg(long, hide = true)]
    die_after_messages: Option<u32>,
    /// Fault injection: SIGSTOP this robot at the first moment of a phase it takes part in
    /// (registration, growth, exchange, final, or a mission's first repair)
    #[arg(long, hide = true)]
    freeze_at: Option<transport::dying::FreezeAt>,
    /// Exit when the parent process (the auctioneer that spawned us) dies
    #[arg(long)]
    exit_with_parent: bool,
    /// Record this robot's timeline into this file (new; `rata run --trace` names it and
    /// merges it)
    #[arg(long)]
    trace: Option<std::path::PathBuf>,
    /// iceoryx2 (this host's shared memory) or zenoh (TCP, any host; builds with the
    /// zenoh feature)
    #[arg(long, default_value = "iceoryx2")]
    transport: rata_core::swarm::TransportKind,
    /// Zenoh: the auctioneer's endpoint, tcp/HOST:PORT
    #[arg(long, default_value = "tcp/127.0.0.1:7447")]
    connect: String,
    /// Zenoh: a JSON5 configuration to start from (TLS, user and password, routers)
    #[arg(long)]
    zenoh_config: Option<std::path::PathBuf>,
}

fn bad(message: String) -> ExitCode {
    eprintln!("rata-agent: error: {message}");
    ExitCode::from(2)
}

/// Everything the arguments must satisfy before the robot touches shared memory.
fn validate(a: &Args) -> Result<(u64, Knowledge, Duration), String> {
    let run = u64::from_str_radix(&a.run, 16)
        .ok()
        .filter(|_| !a.run.is_empty() && a.run.len() <= 16)
        .ok_or_else(|| format!("--run: expected up to 16 hex digits, got {:?}", a.run))?;
    if a.mean.len() != a.variance.len() {
        return Err(format!(
            "--variance: expected {} values (one per trait, as --mean), got {}",
            a.mean.len(),
            a.variance.len()
        ));
    }
    let bound = rata_proto::fixed::MAX_AGGREGATE;
    if let Some(v) = a
        .mean
        .iter()
        .chain(&a.variance)
        .find(|v| !(v.is_finite() && (0.0..=bound).contains(*v)))
    {
        return Err(format!(
            "--mean/--variance: must be finite in [0, {bound:e}], got {v}"
        ));
    }
    let knowledge = match a.knowledge {
        KnowledgeKind::Prior => Knowledge::Prior,
        KnowledgeKind::Measured => {
            if a.variance_model != VarianceModel::Independent {
                return Err(format!(
                    "--knowledge measured: needs --variance-model independent, got {}",
                    a.variance_model
                ));
            }
            check_obs_noise(a.obs_noise).map_err(|why| format!("--obs-noise: {why}"))?;
            Knowledge::Measured {
                obs_noise: a.obs_noise,
            }
        }
    };
    if !(a.join_timeout.is_finite()
        && a.join_timeout > 0.0
        && a.join_timeout <= MAX_DURATION.as_secs_f64())
    {
        return Err(format!(
            "--join-timeout: must be more than 0 and at most a day (86400 s), got {}",
            rata_solvers::scenario::show(a.join_timeout)
        ));
    }
    if a.bid_delay_ms > MAX_DURATION.as_millis() as u64 {
        return Err(format!(
            "--bid-delay-ms: at most a day (86400000), got {}",
            a.bid_delay_ms
        ));
    }
    Ok((run, knowledge, Duration::from_secs_f64(a.join_timeout)))
}

fn credentials(key_file: &str) -> Result<Credentials, String> {
    let mut text = String::new();
    let read = if key_file == "-" {
        std::io::stdin().take(4096).read_to_string(&mut text)
    } else {
        std::fs::File::open(key_file).and_then(|f| f.take(4096).read_to_string(&mut text))
    };
    read.map_err(|e| format!("--key-file {key_file}: {e}"))?;
    Credentials::from_text(&text)
        .ok_or_else(|| format!("--key-file {key_file}: expected two lines of 64 hex digits"))
}

/// Joins the run's iceoryx2 services (the auctioneer creates them; in attach mode it may
/// not be up yet); None after the join timeout or a quit, said on stderr.
fn join_iceoryx2(
    a: &Args,
    run: u64,
    join_timeout: Duration,
    started: Instant,
    quit: &dyn Fn() -> bool,
) -> Option<Box<dyn transport::Link>> {
    let mut joiner = match ipc::Joiner::new(run, a.robot, a.mean.len()) {
        Ok(j) => j,
        Err(e) => {
            eprintln!("rata-agent {}: cannot join run {}: {e}", a.robot, a.run);
            ipc::remove_files_of_absent_run(run);
            return None;
        }
    };
    let mut link = loop {
        match joiner.open() {
            Ok(link) => break link,
            Err((j, e)) => {
                if started.elapsed() >= join_timeout || quit() {
                    eprintln!("rata-agent {}: cannot join run {}: {e}", a.robot, a.run);
                    drop(j);
                    ipc::remove_files_of_absent_run(run);
                    return None;
                }
                joiner = j;
                std::thread::sleep(Duration::from_millis(50));
            }
        }
    };
    if a.wait == rata_core::bench::Wait::Spin {
        link.set_spin(Some(rata_core::swarm::ROBOT_SPIN_WINDOW));
        link.spin_after_send();
    }
    Some(Box::new(link))
}

fn join_zenoh(
    a: &Args,
    run: u64,
    join_timeout: Duration,
) -> Result<Box<dyn transport::Link>, String> {
    transport::zenoh_robot(
        run,
        a.robot,
        &a.connect,
        a.zenoh_config.clone(),
        join_timeout,
    )
    .map_err(|e| e.to_string())
}

fn main() -> ExitCode {
    let launched = Instant::now();
    runtime::private_umask();
    let a = Args::parse();
    runtime::exit_on_sigbus(&format!("rata-agent {}", a.robot));
    let (run, knowledge, join_timeout) = match validate(&a) {
        Ok(v) => v,
        Err(e) => return bad(e),
    };
    let keys = match credentials(&a.key_file) {
        Ok(k) => k,
        Err(e) => return bad(e),
    };
    let species = Species {
        name: String::new(),
        count: 1,
        mean: a.mean.clone(),
        variance: a.variance.clone(),
    };
    let seed = robot_seed(a.seed, a.robot);
    let traits = sample_robot(&species, a.species, knowledge, seed);
    let quit = match quit_on_signals() {
        Ok(q) => q,
        Err(e) => return bad(e),
    };
    let parent_gone = watch_parent(a.exit_with_parent);
    if parent_gone() {
        return ExitCode::FAILURE;
    }
    let should_quit = || quit.load(Ordering::Relaxed) || parent_gone();
    let mut trace = match a.trace.as_deref().map(|p| recorder(p, &a)).transpose() {
        Ok(t) => t,
        Err(e) => return bad(e),
    };
    let joining = Instant::now();
    let joined = join(&a, run, join_timeout, &should_quit);
    if let Some(t) = &mut trace {
        startup(t, launched, joining);
    }
    let mut link = match joined {
        Ok(link) => link,
        Err(code) => return code,
    };
    let robot_key = keys.robot.clone();
    let mut robot = Robot::new(run, a.robot, keys, traits, seed, Instant::now());
    let (mut dying, mut freezing);
    let link: &mut dyn transport::Link = match (a.die_after_messages, a.freeze_at) {
        (Some(n), _) => {
            dying = transport::dying::Dying::new(link.as_mut(), n, true);
            &mut dying
        }
        (None, Some(at)) => {
            freezing = transport::dying::Freezing::new(link.as_mut(), at, a.robot);
            &mut freezing
        }
        (None, None) => link.as_mut(),
    };
    let delay = Duration::from_millis(a.bid_delay_ms);
    let end = transport::drive_robot(&mut robot, link, &should_quit, delay, trace.as_mut());
    let handing_over = link.carries_traces();
    if let Some(image) = trace
        .as_mut()
        .filter(|_| handing_over)
        .and_then(|t| t.recorder().image())
    {
        // Across hosts the auctioneer cannot read our file: it gets the track this way.
        let sealed = handover::seal(run, a.robot, &robot_key, image);
        if let Err(e) = link.hand_over_trace(&sealed) {
            eprintln!("rata-agent {}: trace not handed over: {e}", a.robot);
        }
    }
    exit_status(&robot, end, a.robot)
}

/// This robot's record file, made new and private (its directory too, if missing: on
/// another host than the auctioneer's, the directory it names is not there).
fn recorder(path: &std::path::Path, a: &Args) -> Result<RobotTrace, String> {
    if let Some(dir) = path
        .parent()
        .filter(|d| !d.as_os_str().is_empty() && !d.exists())
    {
        use std::os::unix::fs::DirBuilderExt;
        std::fs::DirBuilder::new()
            .recursive(true)
            .mode(0o700)
            .create(dir)
            .map_err(|e| format!("--trace {}: {e}", path.display()))?;
    }
    let header = TrackHeader {
        robot: a.robot,
        species: a.species,
        pid: std::process::id(),
    };
    Recorder::to_file(path, header, record::ROBOT_CAPACITY)
        .map(RobotTrace::new)
        .map_err(|e| format!("--trace {}: {e}", path.display()))
}

/// The robot's start-up: the process began, then it joined the run's services.
fn startup(t: &mut RobotTrace, launched: Instant, joining: Instant) {
    let rec = t.recorder();
    let r = rec.record(Kind::Launched, launched, launched);
    rec.push(r);
    let r = rec.record(Kind::Join, joining, Instant::now());
    rec.push(r);
}

/// A flag SIGINT and SIGTERM set: the robot then ends cleanly (its shared memory is released
/// on the way out).
fn quit_on_signals() -> Result<Arc<AtomicBool>, String> {
    let quit = Arc::new(AtomicBool::new(false));
    let flag = quit.clone();
    ctrlc::set_handler(move || flag.store(true, Ordering::Relaxed))
        .map_err(|e| format!("signal handler: {e}"))?;
    Ok(quit)
}

/// With `exit_with_parent`, the kernel ends us the moment the auctioneer that spawned us
/// dies (however it dies): no robot outlives its run. The returned check says whether the
/// parent is gone already (always false without the flag).
fn watch_parent(exit_with_parent: bool) -> impl Fn() -> bool {
    let parent = std::os::unix::process::parent_id();
    if exit_with_parent {
        // SAFETY: prctl with PR_SET_PDEATHSIG only sets this process's death signal.
        unsafe {
            libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL);
        }
    }
    move || exit_with_parent && std::os::unix::process::parent_id() != parent
}

/// The robot's link to its run, or the exit status that says why there is none.
fn join(
    a: &Args,
    run: u64,
    join_timeout: Duration,
    should_quit: &dyn Fn() -> bool,
) -> Result<Box<dyn transport::Link>, ExitCode> {
    let cannot_join = ExitCode::from(runtime::EXIT_CANNOT_JOIN as u8);
    match a.transport {
        TransportKind::Iceoryx2 => {
            join_iceoryx2(a, run, join_timeout, Instant::now(), should_quit).ok_or(cannot_join)
        }
        TransportKind::Zenoh => join_zenoh(a, run, join_timeout).map_err(|e| {
            eprintln!("rata-agent {}: cannot join run {}: {e}", a.robot, a.run);
            cannot_join
        }),
        TransportKind::Channels => Err(bad(
            "--transport: channels are threads inside `rata run`, not a robot process".into(),
        )),
    }
}

/// Success only for a robot that acknowledged the final allocation.
fn exit_status(
    robot: &Robot,
    end: Result<RobotEnd, transport::TransportError>,
    id: u32,
) -> ExitCode {
    match end {
        Ok(RobotEnd::Exited) => match robot.exit() {
            // Acknowledged, or left a mission as asked.
            Some(RobotExit::Finished { .. } | RobotExit::Left) => ExitCode::SUCCESS,
            // Told to stop: the auctioneer says why.
            Some(RobotExit::Stopped(_)) => ExitCode::FAILURE,
            Some(other) => {
                eprintln!("rata-agent {id}: {other:?}");
                ExitCode::FAILURE
            }
            None => ExitCode::FAILURE,
        },
        Ok(RobotEnd::Quit) => ExitCode::FAILURE,
        Err(e) => {
            eprintln!("rata-agent {id}: {e}");
            ExitCode::FAILURE
        }
    }
}
