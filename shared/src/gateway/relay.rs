//! The gateway's loop: announcements from the auctioneer to the host's robots, their
//! reports back in one message per round, their deaths told, and everything reaped.

use super::plan::HostPlan;
use super::{GatewayEnd, GatewayError};
use crate::swarm::children::{self, Children};
use crate::swarm::preflight;
use crate::transport::hosts::HostUplink;
use crate::transport::ipc::Heartbeat;
use crate::transport::premises::Premises;
use crate::transport::zenoh::Endpoint as ZenohEndpoint;
use crate::transport::{Link, TransportError, ipc, runtime};
use rata_proto::protocol::boards::{Boards, RoundDelta, announcement_frame};
use rata_proto::protocol::hosts::{self, HostReport, HostUsage, Routed};
use rata_proto::protocol::messages::AnnouncementHead;
use rata_proto::protocol::wire;
use std::collections::BTreeSet;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Longest the gateway holds a round's reports for robots of its host still computing.
pub const HOLD: Duration = Duration::from_millis(50);
/// Longest the gateway sleeps: it is woken by its robots and by the network alike, so
/// this only paces its checks of its children and of the auctioneer's life.
const POLL: Duration = Duration::from_millis(100);
/// How often the gateway looks whether the auctioneer is still there.
const LIFE_CHECK: Duration = Duration::from_millis(200);
/// How long the auctioneer is looked for at the start.
const CONNECT_TIMEOUT: Duration = Duration::from_secs(20);
/// Robots whose memory a host measures (evenly spaced by id), for the mean per robot.
const PSS_SAMPLE: usize = 100;
/// How long the end waits for the host's memory to be measured.
const MEASURE_PATIENCE: Duration = Duration::from_secs(5);
/// How long a refused gateway stays for its refusal to reach the auctioneer.
const REFUSAL_LINGER: Duration = Duration::from_millis(500);
/// How long the robots get to exit after the end before they are killed.
const REAP_GRACE: Duration = Duration::from_secs(3);

/// What the gateway relays, and the round it is holding reports for.
struct Relay {
    run: u64,
    host: u32,
    key: wire::Key,
    /// Checks the auctioneer's frames, and signs the rounds rebuilt from deltas.
    announcements: wire::Key,
    /// The boards last received, per lane.
    boards: Boards,
    served: std::ops::Range<u32>,
    held: Vec<Vec<u8>>,
    held_since: Option<Instant>,
    /// Robots of this host asked in the round, not yet answered.
    pending: BTreeSet<u32>,
    ended: Option<GatewayEnd>,
    /// The host's memory, measured once the final allocation came.
    measuring: Measuring,
}

/// Where the host's measurement of its memory is.
enum Measuring {
    /// The final allocation has not come.
    NotYet,
    /// It came: measure now.
    Due,
    /// On its thread.
    Running(crossbeam::channel::Receiver<HostUsage>),
    /// Sent, or given up.
    Done,
}

impl Relay {
    /// An announcement from the auctioneer, onto the host's services.
    fn down(&mut self, link: &mut ipc::Endpoint, bytes: &[u8]) -> Result<(), TransportError> {
        let Some(routed) = Routed::from_bytes(bytes) else {
            return Ok(()); // Malformed: nothing a robot could use.
        };
        let rebuilt;
        let frame = if routed.delta {
            // A round's boards as deltas: checked, then rebuilt as the auctioneer framed it.
            let delta = wire::open::<RoundDelta>(routed.frame, &self.announcements);
            let Some(round) = delta.ok().and_then(|d| self.boards.apply(&d)) else {
                return Ok(()); // Forged or out of step: the robots' timeouts tell.
            };
            rebuilt = announcement_frame(&round, self.run, &self.announcements);
            &rebuilt[..]
        } else {
            routed.frame
        };
        match wire::peek_body::<AnnouncementHead>(frame) {
            Some(AnnouncementHead::Round { asked, .. }) => {
                let here = asked.ids().into_iter().filter(|i| self.served.contains(i));
                self.pending = here.collect();
            }
            Some(AnnouncementHead::Final) if matches!(self.measuring, Measuring::NotYet) => {
                self.measuring = Measuring::Due
            }
            Some(AnnouncementHead::Dismiss) => {
                // The robots leave once dismissed: their memory is read first.
                self.measured(MEASURE_PATIENCE);
                self.ended = Some(GatewayEnd::Dismissed)
            }
            Some(AnnouncementHead::Stop) => {
                self.ended = Some(GatewayEnd::Stopped("the auctioneer stopped the run".into()))
            }
            _ => {}
        }
        link.send(
            frame.len(),
            &mut |b| b.copy_from_slice(frame),
            &routed.wake,
            routed.bulk,
        )
    }

    /// A robot's frame, held for the next message up.
    fn up(&mut self, frame: &[u8]) {
        if let Ok(h) = wire::peek(frame) {
            self.pending.remove(&h.sender);
        }
        self.held.push(frame.to_vec());
        self.held_since.get_or_insert_with(Instant::now);
    }

    /// Robots of the host that died: told at once.
    fn lost(&mut self, robots: Vec<u32>, reason: String) {
        robots.iter().for_each(|r| {
            self.pending.remove(r);
        });
        let report = HostReport::Lost { robots, reason };
        self.held
            .push(hosts::sign(&report, self.run, self.host, &self.key));
        self.held_since.get_or_insert_with(Instant::now);
    }

    /// The host's memory, measured on a thread of its own once the final allocation is out
    /// (every robot still up), the robots' from a sample of `PSS_SAMPLE` of them: reading
    /// 2000 robots' memory maps took 4.9 s beside 10,000 robots acknowledging, and the
    /// acknowledgements must not wait for it.
    fn measure(&mut self, children: &Children) {
        use crate::swarm::resources::{pss_kb, shm_used};
        let pids = children.pids();
        let (tx, rx) = crossbeam::channel::bounded(1);
        std::thread::spawn(move || {
            let every = pids.len().div_ceil(PSS_SAMPLE).max(1);
            // A robot that left meanwhile (dismissed) is not counted.
            let sample: Vec<u64> = (pids.iter().step_by(every))
                .map(|p| pss_kb(&p.to_string()))
                .filter(|&kb| kb > 0)
                .collect();
            let mean = sample.iter().sum::<u64>() / (sample.len() as u64).max(1);
            let _ = tx.send(HostUsage {
                robots: pids.len() as u32,
                sampled: sample.len() as u32,
                gateway_pss_kb: pss_kb("self"),
                robots_pss_kb: mean * pids.len() as u64,
                shm_kb: shm_used().unwrap_or(0) / 1024,
            });
        });
        self.measuring = Measuring::Running(rx);
    }

    /// The measurement, held for the next message up once it is done: waited for up to
    /// `patience` (zero: only if it is done already).
    fn measured(&mut self, patience: Duration) {
        let Measuring::Running(rx) = &self.measuring else {
            return;
        };
        let usage = match rx.recv_timeout(patience) {
            Ok(usage) => usage,
            Err(crossbeam::channel::RecvTimeoutError::Timeout) if patience.is_zero() => return,
            Err(_) => return self.measuring = Measuring::Done,
        };
        self.measuring = Measuring::Done;
        let report = HostReport::Usage(usage);
        self.held
            .push(hosts::sign(&report, self.run, self.host, &self.key));
        self.held_since.get_or_insert_with(Instant::now);
    }

    /// Sends what is held once the round's robots here have all answered, or it waited
    /// long, or `now_anyway`.
    fn flush(&mut self, uplink: &mut HostUplink, now_anyway: bool) -> Result<(), TransportError> {
        let Some(since) = self.held_since else {
            return Ok(());
        };
        if now_anyway || self.pending.is_empty() || since.elapsed() >= HOLD {
            uplink.send(&std::mem::take(&mut self.held))?;
            self.held_since = None;
        }
        Ok(())
    }
}

/// Serves the host `plan` names until its run ends (or `interrupted`); robots are spawned
/// from `agent`.
pub(super) fn serve(
    plan: &HostPlan,
    agent: &Path,
    interrupted: &AtomicBool,
) -> Result<GatewayEnd, GatewayError> {
    let run = (plan.run_id()).ok_or_else(|| GatewayError::Plan("run".into()))?;
    let key = plan
        .key()
        .ok_or_else(|| GatewayError::Plan("host_key".into()))?;
    let endpoint = ZenohEndpoint {
        locator: plan.connect.clone(),
        config_file: plan.zenoh_config.clone(),
    };
    let mut uplink = HostUplink::connect(run, plan.host, &endpoint, CONNECT_TIMEOUT)?;
    let here = plan.robots_here.len() as u64;
    if let Err(short) = preflight::check_host(here, plan.robots as u64) {
        let why = format!("{here} robots over iceoryx2: {short}");
        let refused = HostReport::Refused { why: why.clone() };
        uplink.send(&[hosts::sign(&refused, run, plan.host, &key)])?;
        // The session closes with the gateway: give the refusal time to leave first.
        std::thread::sleep(REFUSAL_LINGER);
        return Err(GatewayError::Refused(why));
    }
    let premises = Premises::take(run)?;
    let dims = ipc::Dimensions {
        robots: plan.robots,
        tasks: plan.tasks,
        traits: plan.traits,
    };
    let mut link = ipc::Endpoint::create_for(run, dims, plan.served())?;
    let beat = premises.heartbeat();
    let served_end = relay_all(
        plan,
        agent,
        (interrupted, &beat),
        (run, key),
        &mut link,
        &mut uplink,
    );
    drop(uplink);
    drop(link);
    drop(premises);
    served_end
}

fn relay_all(
    plan: &HostPlan,
    agent: &Path,
    (interrupted, beat): (&AtomicBool, &Heartbeat),
    (run, key): (u64, wire::Key),
    link: &mut ipc::Endpoint,
    uplink: &mut HostUplink,
) -> Result<GatewayEnd, GatewayError> {
    uplink.start_receiving(run, plan.served().start)?;
    let mut children = Children::new();
    for r in &plan.robots_here {
        beat.beat();
        let mut args = r.args.clone();
        args.push("--exit-with-parent".into());
        let keys = plan.credentials(r).expect("checked when read").to_text();
        let spawned = children::spawn(agent, &args, &keys, children.group());
        let child = spawned.map_err(|source| GatewayError::Spawn {
            agent: agent.to_path_buf(),
            source,
        })?;
        children.push(r.id, child);
    }
    let announcements = wire::Key::from_hex(&plan.announcements).expect("checked when read");
    let mut relay = Relay {
        run,
        host: plan.host,
        key,
        announcements,
        boards: Boards::default(),
        served: plan.served(),
        held: Vec::new(),
        held_since: None,
        pending: BTreeSet::new(),
        ended: None,
        measuring: Measuring::NotYet,
    };
    let end = relay_until_end(
        &mut relay,
        (uplink, link),
        &mut children,
        (interrupted, beat),
    );
    if !matches!(end, Ok(GatewayEnd::Dismissed)) {
        relay.served.clone().for_each(|id| children.kill(id));
    }
    children.reap(REAP_GRACE);
    end
}

fn relay_until_end(
    relay: &mut Relay,
    (uplink, link): (&mut HostUplink, &mut ipc::Endpoint),
    children: &mut Children,
    (interrupted, beat): (&AtomicBool, &Heartbeat),
) -> Result<GatewayEnd, GatewayError> {
    let mut alive = relay.served.len();
    let mut next_life_check = Instant::now();
    loop {
        beat.beat();
        while let Some(bytes) = uplink.try_recv()? {
            relay.down(link, &bytes)?;
        }
        link.drain(&mut |frame| relay.up(frame))?;
        let died: Vec<_> = children.exited();
        alive -= died.len();
        let failed: Vec<_> = died.into_iter().filter(|(_, s)| !s.success()).collect();
        if let Some((_, status)) = failed.first() {
            let reason = runtime::exit_reason(*status);
            relay.lost(failed.iter().map(|(id, _)| *id).collect(), reason);
        }
        if matches!(relay.measuring, Measuring::Due) {
            relay.measure(children);
        }
        relay.measured(Duration::ZERO);
        relay.flush(uplink, false)?;
        if relay.ended.is_some() && alive == 0 {
            relay.measured(MEASURE_PATIENCE);
            relay.flush(uplink, true)?;
            return Ok(relay.ended.take().expect("ended"));
        }
        if interrupted.load(Ordering::Relaxed) {
            return Ok(GatewayEnd::Stopped("interrupted".into()));
        }
        let now = Instant::now();
        if now >= next_life_check {
            next_life_check = now + LIFE_CHECK;
            if !uplink.auctioneer_alive() {
                // Dismissed already, its robots on their way out: they are reaped below.
                return Ok(relay
                    .ended
                    .take()
                    .unwrap_or(GatewayEnd::Stopped("the auctioneer is gone".into())));
            }
        }
        link.wait(POLL)?;
    }
}
