//! `rata-agent`: one robot of a rata swarm, as its own OS process. It samples its true
//! traits, forms its belief, and takes part in the run's auction over iceoryx2 until the
//! auction ends, it is told to stop, or the auctioneer goes silent.

use clap::Parser;
use rata_core::coalition::Belief;
use rata_core::knowledge::{Knowledge, KnowledgeKind, robot_seed, sample_robot};
use rata_core::protocol::{Robot, RobotExit};
use rata_core::transport::{self, RobotEnd, ipc};
use rata_core::{Species, VarianceModel};
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

#[derive(Parser)]
#[command(
    name = "rata-agent",
    version,
    about = "One robot of a rata swarm (normally started by `rata run`)"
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
    /// The scenario's variance model (measured knowledge needs independent)
    #[arg(long, default_value = "independent")]
    variance_model: String,
    /// Hold every bid back this long (emulates a slower robot or link)
    #[arg(long, default_value_t = 0)]
    bid_delay_ms: u64,
    /// How long to wait for the auctioneer's services and first word
    #[arg(long, default_value_t = 10.0)]
    join_timeout: f64,
    /// Exit when the parent process (the auctioneer that spawned us) dies
    #[arg(long)]
    exit_with_parent: bool,
}

fn bad(message: String) -> ExitCode {
    eprintln!("rata-agent: error: {message}");
    ExitCode::from(2)
}

fn main() -> ExitCode {
    let a = Args::parse();
    let Ok(run) = u64::from_str_radix(&a.run, 16) else {
        return bad(format!("--run: expected a hex run id, got {:?}", a.run));
    };
    if a.mean.len() != a.variance.len() {
        return bad(format!(
            "--variance: expected {} values (one per trait, as --mean), got {}",
            a.mean.len(),
            a.variance.len()
        ));
    }
    if let Some(v) = a
        .mean
        .iter()
        .chain(&a.variance)
        .find(|v| !(v.is_finite() && **v >= 0.0))
    {
        return bad(format!(
            "--mean/--variance: must be finite and >= 0, got {v}"
        ));
    }
    let knowledge = match a.knowledge {
        KnowledgeKind::Prior => Knowledge::Prior,
        KnowledgeKind::Measured => {
            if a.variance_model != VarianceModel::Independent.to_string() {
                return bad(format!(
                    "--knowledge measured: needs --variance-model independent, got {:?}",
                    a.variance_model
                ));
            }
            if !(a.obs_noise.is_finite() && a.obs_noise > 0.0) {
                return bad(format!(
                    "--obs-noise: must be finite and > 0, got {}",
                    a.obs_noise
                ));
            }
            Knowledge::Measured {
                obs_noise: a.obs_noise,
            }
        }
    };
    let species = Species {
        name: String::new(),
        count: 1,
        mean: a.mean,
        variance: a.variance,
    };
    let (belief, truth): (Belief, Vec<f64>) =
        sample_robot(&species, a.species, knowledge, robot_seed(a.seed, a.robot));

    let quit = Arc::new(AtomicBool::new(false));
    {
        let quit = quit.clone();
        // SIGINT and SIGTERM end the robot cleanly (its shared memory is released on the way out).
        if let Err(e) = ctrlc::set_handler(move || quit.store(true, Ordering::Relaxed)) {
            return bad(format!("signal handler: {e}"));
        }
    }
    let parent = std::os::unix::process::parent_id();
    let join_timeout = Duration::from_secs_f64(a.join_timeout.max(0.0));
    let started = Instant::now();

    // The auctioneer creates the services; in attach mode it may not be up yet.
    let mut link = loop {
        match ipc::RobotLink::open(run, a.robot) {
            Ok(link) => break link,
            Err(e) if started.elapsed() >= join_timeout || quit.load(Ordering::Relaxed) => {
                eprintln!("rata-agent {}: cannot join run {}: {e}", a.robot, a.run);
                return ExitCode::FAILURE;
            }
            Err(_) => std::thread::sleep(Duration::from_millis(50)),
        }
    };
    let mut robot = Robot::new(run, a.robot, belief, truth, join_timeout, Instant::now());
    let should_quit = || {
        quit.load(Ordering::Relaxed)
            || (a.exit_with_parent && std::os::unix::process::parent_id() != parent)
    };
    match transport::drive_robot(
        &mut robot,
        &mut link,
        &should_quit,
        Duration::from_millis(a.bid_delay_ms),
    ) {
        Ok(RobotEnd::Exited) => match robot.exit() {
            Some(RobotExit::Finished { .. }) => ExitCode::SUCCESS,
            // Told to stop: the auctioneer says why.
            Some(RobotExit::Stopped(_)) => ExitCode::FAILURE,
            Some(other) => {
                eprintln!("rata-agent {}: {other:?}", a.robot);
                ExitCode::FAILURE
            }
            None => ExitCode::FAILURE,
        },
        Ok(RobotEnd::Quit) => ExitCode::FAILURE,
        Err(e) => {
            eprintln!("rata-agent {}: {e}", a.robot);
            ExitCode::FAILURE
        }
    }
}
