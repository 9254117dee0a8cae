//! Robots as processes over zenoh: the auctioneer listens on an endpoint, robots (spawned
//! here, or started by hand on other hosts with `--attach`) connect to it. A robot is
//! dropped at once when its process exits or its liveliness token goes (its session
//! ended: on another host, there is no process to watch).

use super::{SwarmConfig, SwarmError, Tracker, listening, spawn_and_drive};
use crate::transport::runtime;
use crate::transport::zenoh::{AuctioneerLink, Endpoint};
use rata_proto::protocol::Auctioneer;
use rata_proto::protocol::wire::RunSecret;
use std::collections::HashMap;
use std::sync::Mutex;

fn listen(locator: &str, source: std::io::Error) -> SwarmError {
    SwarmError::Listen {
        locator: locator.to_string(),
        source,
    }
}

/// `tcp/HOST:0` becomes `tcp/HOST:PORT` with a port free now (robots must be told one).
pub(super) fn resolve_port(locator: &str) -> Result<String, SwarmError> {
    let Some((host, "0")) = locator
        .strip_prefix("tcp/")
        .and_then(|a| a.rsplit_once(':'))
    else {
        return Ok(locator.to_string());
    };
    let bare = host.trim_start_matches('[').trim_end_matches(']');
    let listener =
        std::net::TcpListener::bind((bare, 0)).map_err(|source| listen(locator, source))?;
    let port = listener
        .local_addr()
        .map_err(|source| listen(locator, source))?
        .port();
    Ok(format!("tcp/{host}:{port}"))
}

/// How long a traced run waits for robots on other hosts to hand their tracks over.
const HANDOVER_WAIT: std::time::Duration = std::time::Duration::from_secs(3);

/// Robots on other hosts hand their tracks over as they leave (those spawned here wrote
/// their files, complete once reaped): waits, up to `HANDOVER_WAIT`, for every robot that
/// acknowledged the final allocation and left no file here.
fn wait_for_handovers(
    acknowledged: &[Option<Vec<f64>>],
    dir: &std::path::Path,
    handed: &Mutex<HashMap<u32, Vec<u8>>>,
) {
    let remote: Vec<u32> = (0..acknowledged.len() as u32)
        .filter(|&id| acknowledged[id as usize].is_some())
        .filter(|&id| !super::tracing::robot_trace_file(dir, id).exists())
        .collect();
    let deadline = std::time::Instant::now() + HANDOVER_WAIT;
    loop {
        let missing = {
            let h = handed.lock().expect("not poisoned");
            remote.iter().any(|id| !h.contains_key(id))
        };
        if !missing || std::time::Instant::now() >= deadline {
            return;
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
}

pub(super) fn run(
    config: &SwarmConfig,
    species: &[u16],
    secret: &RunSecret,
    auctioneer: &mut Auctioneer,
    tracker: &mut Tracker<'_>,
    is_interrupted: &dyn Fn() -> bool,
) -> Result<(), SwarmError> {
    super::preflight::check(config, species.len() as u64)?;
    let mut config = config.clone();
    config.zenoh.listen = resolve_port(&config.zenoh.listen)?;
    let endpoint = Endpoint {
        locator: config.zenoh.listen.clone(),
        config_file: config.zenoh.config_file.clone(),
    };
    // The lock holds the run's key files (attach mode) in the per-user directory.
    let lock = runtime::RunLock::acquire(config.run)?;
    let mut link = AuctioneerLink::listen(config.run, species.len(), &endpoint)?;
    let lost = link.lost_robots();
    let handed = link.handed_traces();
    listening(&config, species.len(), secret, &lock, tracker)?;
    let failure = spawn_and_drive(
        &config,
        species,
        secret,
        auctioneer,
        tracker,
        is_interrupted,
        &mut link,
        &mut || {
            let ids = std::mem::take(&mut *lost.lock().expect("not poisoned"));
            ids.into_iter()
                .map(|id| (id, "robot's session ended".into()))
                .collect()
        },
    );
    if let Some(t) = &mut tracker.trace {
        let acknowledged = auctioneer.outcome().true_traits;
        wait_for_handovers(&acknowledged, t.dir(), &handed);
        t.handed = std::mem::take(&mut *handed.lock().expect("not poisoned"));
    }
    drop(link);
    drop(lock);
    failure.map_or(Ok(()), Err)
}
