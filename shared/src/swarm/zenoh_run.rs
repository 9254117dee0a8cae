//! Robots as processes over zenoh: the auctioneer listens on an endpoint, robots (spawned
//! here, or started by hand on other hosts with `--attach`) connect to it. A robot is
//! dropped at once when its process exits or its liveliness token goes (its session
//! ended: on another host, there is no process to watch).

use super::{
    CHILD_CHECK, Children, Progress, REAP_GRACE, SwarmConfig, SwarmError, Tracker, spawn_robot,
};
use crate::protocol::Auctioneer;
use crate::protocol::wire::RunSecret;
use crate::transport::zenoh::{AuctioneerLink, Endpoint};
use crate::transport::{self, Link, runtime};
use std::time::Instant;

/// `tcp/HOST:0` becomes `tcp/HOST:PORT` with a port free now (robots must be told one).
fn resolve_port(locator: &str) -> Result<String, SwarmError> {
    let Some((host, "0")) = locator
        .strip_prefix("tcp/")
        .and_then(|a| a.rsplit_once(':'))
    else {
        return Ok(locator.to_string());
    };
    let bare = host.trim_start_matches('[').trim_end_matches(']');
    let listener = std::net::TcpListener::bind((bare, 0))
        .map_err(|e| SwarmError::Run(format!("--listen {locator}: {e}")))?;
    let port = listener
        .local_addr()
        .map_err(|e| SwarmError::Run(format!("--listen {locator}: {e}")))?
        .port();
    Ok(format!("tcp/{host}:{port}"))
}

pub(super) fn run(
    config: &SwarmConfig,
    species: &[u16],
    secret: &RunSecret,
    auctioneer: &mut Auctioneer,
    tracker: &mut Tracker<'_>,
    is_interrupted: &dyn Fn() -> bool,
) -> Result<(), SwarmError> {
    let mut config = config.clone();
    config.zenoh.listen = resolve_port(&config.zenoh.listen)?;
    let endpoint = Endpoint {
        locator: config.zenoh.listen.clone(),
        config_file: config.zenoh.config_file.clone(),
    };
    // The lock holds the run's key files (attach mode) in the per-user directory.
    let lock = runtime::RunLock::acquire(config.run).map_err(SwarmError::Run)?;
    let mut link = AuctioneerLink::listen(config.run, species.len(), &endpoint)
        .map_err(|e| SwarmError::Run(e.to_string()))?;
    let lost = link.lost_robots();
    let mut key_files = Vec::new();
    if config.attach {
        for id in 0..species.len() as u32 {
            let text = secret.credentials(id).to_text();
            key_files.push(lock.write_key_file(id, &text).map_err(SwarmError::Run)?);
        }
    }
    (tracker.progress)(Progress::Listening {
        run: config.run,
        key_files,
    });
    let mut children = Children::new();
    let mut failure = None;
    if !config.attach {
        for (id, &s) in species.iter().enumerate() {
            match spawn_robot(&config, id as u32, s, secret) {
                Ok(child) => children.push(child),
                Err(e) => {
                    let message = format!("spawn {}: {e}", config.agent.display());
                    auctioneer.stop(Instant::now(), &message);
                    failure = Some(message);
                    break;
                }
            }
        }
    }
    let pids: Vec<u32> = children.running.iter().flatten().map(|c| c.id()).collect();
    tracker.usage.watch_robots(&pids);
    let mut next_check = Instant::now();
    let driven = transport::drive_auctioneer(auctioneer, &mut link, is_interrupted, &mut |a| {
        tracker.update(a);
        let gone: Vec<u32> = std::mem::take(&mut *lost.lock().expect("not poisoned"));
        for id in gone {
            a.robot_lost(Instant::now(), id, "robot's zenoh session ended");
        }
        if Instant::now() >= next_check {
            next_check = Instant::now() + CHILD_CHECK;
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
        let _ = transport::flush(auctioneer, &mut link);
        failure.get_or_insert(e.to_string());
    }
    children.reap(REAP_GRACE);
    let _ = link.drain(&mut |bytes| auctioneer.handle_bytes(Instant::now(), bytes));
    tracker.usage.sample();
    drop(link);
    drop(lock);
    failure.map_or(Ok(()), |f| Err(SwarmError::Run(f)))
}
