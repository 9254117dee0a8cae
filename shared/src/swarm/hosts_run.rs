//! A swarm spread over hosts: the auctioneer here speaks zenoh to one gateway per host
//! (`rata host`), each serving its host's robots over iceoryx2 (`crate::gateway`). The
//! auctioneer spawns no robot: it writes each host's plan (its robots, their arguments and
//! keys), and the gateways, started on their hosts with them, spawn and serve the robots.

use super::{
    HostLost, HostsReport, SwarmConfig, SwarmError, Tracker, TransportKind, spawn_and_drive,
};
use crate::gateway::plan::{self, HostPlan, PlannedRobot};
use crate::transport::hosts::HostsLink;
use crate::transport::runtime;
use crate::transport::zenoh::Endpoint;
use rata_proto::protocol::Auctioneer;
use rata_proto::protocol::hosts::host_key;
use rata_proto::protocol::wire::RunSecret;
use std::path::PathBuf;

/// How long the last of the gateways' messages may trail their leaving.
const LAST_WORDS: std::time::Duration = std::time::Duration::from_millis(200);
/// How long the gateways get, after the end, to see their robots out and leave.
const GATEWAY_GRACE: std::time::Duration = std::time::Duration::from_secs(5);

/// The plans written, removed with the run (they hold keys).
struct PlanFiles(Vec<PathBuf>);

impl Drop for PlanFiles {
    fn drop(&mut self) {
        self.0.iter().for_each(|p| {
            let _ = std::fs::remove_file(p);
        });
    }
}

/// Host `h`'s plan.
fn plan_of(
    config: &SwarmConfig,
    species: &[u16],
    secret: &RunSecret,
    (h, hosts): (u32, u32),
    connect: &str,
) -> HostPlan {
    // The robots speak iceoryx2 to their gateway, and are traced by nobody.
    let local = SwarmConfig {
        transport: TransportKind::Iceoryx2,
        trace: None,
        ..config.clone()
    };
    let robots_here = plan::block(species.len(), hosts, h)
        .map(|id| PlannedRobot {
            id,
            args: super::agent_args(&local, id, species[id as usize], "-", false),
            key: secret.robot(id).to_hex(),
        })
        .collect();
    HostPlan {
        run: format!("{:016x}", config.run),
        host: h,
        hosts,
        robots: species.len(),
        tasks: config.scenario.num_tasks(),
        traits: config.scenario.num_traits(),
        connect: connect.to_string(),
        zenoh_config: config.zenoh.robot_config_file.clone(),
        host_key: host_key(secret, h).to_hex(),
        announcements: secret.announcements().to_hex(),
        robots_here,
    }
}

fn write_plans(
    config: &SwarmConfig,
    species: &[u16],
    secret: &RunSecret,
    connect: &str,
) -> Result<PlanFiles, SwarmError> {
    let hosts = config.hosts.as_ref().expect("a run over hosts");
    let dir = match &hosts.plans {
        Some(d) => d.clone(),
        None => runtime::user_root()?.join("runs"),
    };
    runtime::ensure_private_dir(&dir)?;
    let mut files = PlanFiles(Vec::new());
    for h in 0..hosts.count {
        let path = plan::plan_path(&dir, config.run, h);
        let plan = plan_of(config, species, secret, (h, hosts.count), connect);
        plan.write(&path)
            .map_err(|e| SwarmError::config("--host-plans", e.to_string()))?;
        files.0.push(path);
    }
    Ok(files)
}

/// What crossed between the hosts, which of them were lost, and what each used.
fn report(link: &HostsLink, count: u32) -> HostsReport {
    let t = link.crossed().totals();
    let lost = (link.host_events().into_iter())
        .map(|e| HostLost {
            host: e.host,
            reason: e.reason,
        })
        .collect();
    HostsReport {
        hosts: count,
        messages_out: t.messages_out,
        bytes_out: t.bytes_out,
        messages_in: t.messages_in,
        bytes_in: t.bytes_in,
        rounds_out_bytes: t.rounds_out_bytes,
        bids_in_bytes: t.bids_in_bytes,
        forged_frames: t.forged,
        lost,
        auctioneer_pss_kb: super::resources::pss_kb("self"),
        usage: link.usage(),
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
    let count = config.hosts.as_ref().expect("a run over hosts").count;
    let mut config = config.clone();
    config.zenoh.listen = super::zenoh_run::resolve_port(&config.zenoh.listen)?;
    let connect = (config.zenoh.connect.clone()).unwrap_or_else(|| config.zenoh.listen.clone());
    let endpoint = Endpoint {
        locator: config.zenoh.listen.clone(),
        config_file: config.zenoh.config_file.clone(),
    };
    let lock = runtime::RunLock::acquire(config.run)?;
    let blocks = (0..count)
        .map(|h| plan::block(species.len(), count, h))
        .collect();
    let keys = (0..count).map(|h| host_key(secret, h)).collect();
    let announcements = secret.announcements();
    let mut link = HostsLink::listen(config.run, &endpoint, (blocks, keys), announcements)?;
    let lost = link.lost_robots();
    let plans = write_plans(&config, species, secret, &connect)?;
    (tracker.progress)(super::Progress::Listening {
        run: config.run,
        key_files: plans.0.clone(),
    });
    // The robots come through their gateways: none is spawned here.
    config.attach = true;
    let failure = spawn_and_drive(
        &config,
        species,
        secret,
        auctioneer,
        tracker,
        is_interrupted,
        &mut link,
        &mut || std::mem::take(&mut *lost.lock().expect("not poisoned")),
    );
    // What the gateways say as they leave (their usage) is read; the rest counts as late.
    let now = std::time::Instant::now;
    let _ = link.wait_for_gateways((GATEWAY_GRACE, LAST_WORDS), &mut |bytes| {
        auctioneer.handle_bytes(now(), bytes)
    });
    tracker.hosts = Some(report(&link, count));
    drop(link);
    drop(plans);
    drop(lock);
    failure.map_or(Ok(()), Err)
}
