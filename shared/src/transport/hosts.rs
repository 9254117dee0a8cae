//! Zenoh between hosts, a gateway on each (feature `zenoh`): the auctioneer speaks to one
//! gateway per host, and each gateway serves its host's robots over iceoryx2
//! (`crate::gateway`). Per run and host `h`:
//!
//! - `rata/<run>/hosts/<h>/to`: the auctioneer's announcements for host h, each routed
//!   (`hosts::Routed`: whom to wake there, and the frame as signed). A round goes only to
//!   the hosts of its bidders, once per host however many of them are there; the rest goes
//!   to every host;
//! - `rata/<run>/hosts/<h>/reports`: what host h's robots sent since its last message,
//!   packed (`hosts::pack`), with what the gateway says itself (robots lost), signed with
//!   the host's key. The robots' frames are forwarded untouched, so each is still checked
//!   against its robot's key at the auctioneer;
//! - `rata/<run>/alive/host/<h>` and `rata/<run>/alive/auctioneer`: liveliness tokens.
//!   A host's token gone (its gateway killed, its link cut past the lease) drops its robots.

use super::zenoh::{self as z, Endpoint};
use super::{Link, TransportError};
use rata_proto::protocol::boards::Boards;
use rata_proto::protocol::hosts::{self, HostReport, HostUsage, Routed};
use rata_proto::protocol::messages::{Announcement, AnnouncementHead, ReportHead, Wake};
use rata_proto::protocol::wire::{self, Key};
use std::ops::Range;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use zenoh::handlers::FifoChannelHandler;
use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::sample::{Sample, SampleKind};
use zenoh::{Session, Wait};

/// What crossed between the auctioneer and the hosts, both ways: messages and payload bytes.
#[derive(Debug, Default)]
pub struct Crossed {
    /// Messages the auctioneer sent to hosts.
    pub messages_out: AtomicU64,
    /// Their payload bytes.
    pub bytes_out: AtomicU64,
    /// Messages hosts sent to the auctioneer.
    pub messages_in: AtomicU64,
    /// Their payload bytes.
    pub bytes_in: AtomicU64,
    /// Frames in a gateway's name that failed its host's key (dropped).
    pub forged: AtomicU64,
    /// Payload bytes of the rounds' announcements (all hosts).
    pub rounds_out_bytes: AtomicU64,
    /// Bytes of the bids' frames come from the hosts (with their lengths).
    pub bids_in_bytes: AtomicU64,
}

impl Crossed {
    fn count(messages: &AtomicU64, bytes: &AtomicU64, len: usize) {
        messages.fetch_add(1, Ordering::Relaxed);
        bytes.fetch_add(len as u64, Ordering::Relaxed);
    }

    /// The counts so far.
    pub fn totals(&self) -> Totals {
        let get = |a: &AtomicU64| a.load(Ordering::Relaxed);
        Totals {
            messages_out: get(&self.messages_out),
            bytes_out: get(&self.bytes_out),
            messages_in: get(&self.messages_in),
            bytes_in: get(&self.bytes_in),
            forged: get(&self.forged),
            rounds_out_bytes: get(&self.rounds_out_bytes),
            bids_in_bytes: get(&self.bids_in_bytes),
        }
    }
}

/// `Crossed`'s counts at one moment (the same fields, read).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Totals {
    /// Messages the auctioneer sent to hosts.
    pub messages_out: u64,
    /// Their payload bytes.
    pub bytes_out: u64,
    /// Messages hosts sent to the auctioneer.
    pub messages_in: u64,
    /// Their payload bytes.
    pub bytes_in: u64,
    /// Frames in a gateway's name that failed its host's key.
    pub forged: u64,
    /// Payload bytes of the rounds' announcements.
    pub rounds_out_bytes: u64,
    /// Bytes of the bids' frames.
    pub bids_in_bytes: u64,
}

/// A robot the auctioneer is to drop, and why.
pub type LostRobot = (u32, String);

/// A host the run lost: its gateway's session ended, or it refused its robots.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct HostEvent {
    /// The host.
    pub host: u32,
    /// Its preflight failed (rather than its session ending).
    pub refused: bool,
    /// What happened, for the report.
    pub reason: String,
}

/// Where robots to drop and lost hosts are written, from the liveliness callback and from
/// the hosts' own reports alike.
#[derive(Clone)]
struct Losses {
    blocks: Vec<Range<u32>>,
    robots: Arc<Mutex<Vec<LostRobot>>>,
    hosts: Arc<Mutex<Vec<HostEvent>>>,
}

impl Losses {
    /// Robots of host `h` (those of its block among `ids`) are gone, `why`.
    fn robots(&self, h: u32, ids: impl IntoIterator<Item = u32>, why: &str) {
        let block = &self.blocks[h as usize];
        let mine = ids.into_iter().filter(|id| block.contains(id));
        let mut l = self.robots.lock().expect("not poisoned");
        l.extend(mine.map(|id| (id, why.to_string())));
    }

    /// Host `h` is gone, and with it its robots.
    fn host(&self, event: HostEvent, why: &str) {
        let h = event.host;
        self.hosts.lock().expect("not poisoned").push(event);
        self.robots(h, self.blocks[h as usize].clone(), why);
    }
}

/// The host's number in a key `rata/<run>/<middle><h><suffix>`.
fn host_in(s: &Sample, prefix: &str, suffix: &str, hosts: usize) -> Option<u32> {
    let rest = s.key_expr().as_str().strip_prefix(prefix)?;
    let h: u32 = rest.strip_suffix(suffix)?.parse().ok()?;
    ((h as usize) < hosts).then_some(h)
}

/// The auctioneer's side: a router, one publisher per host.
pub struct HostsLink {
    run: u64,
    /// Signs the rounds' deltas (see `boards`).
    announcements: Key,
    /// Per host, the boards it was last sent.
    boards: Vec<Boards>,
    to_host: Vec<Publisher<'static>>,
    keys: Vec<Key>,
    reports: z::Inbox,
    /// Robots to drop and hosts lost or refused, in the order it happened.
    losses: Losses,
    /// Hosts whose gateway is up.
    up: Arc<Mutex<std::collections::BTreeSet<u32>>>,
    /// The run's end (dismissal or stop) was sent: a gateway that leaves now is not lost.
    ended: Arc<std::sync::atomic::AtomicBool>,
    /// What each host's gateway measured.
    usage: Mutex<Vec<Option<HostUsage>>>,
    crossed: Arc<Crossed>,
    _alive: LivelinessToken,
    _hosts: Subscriber<()>,
    _session: Session,
}

impl HostsLink {
    /// The auctioneer's side of run `run`, whose host `h` serves robots `blocks[h]` and
    /// signs with `keys[h]`: a router listening at `endpoint`. `announcements` signs the
    /// rounds' deltas.
    pub fn listen(
        run: u64,
        endpoint: &Endpoint,
        (blocks, keys): (Vec<Range<u32>>, Vec<Key>),
        announcements: Key,
    ) -> Result<Self, TransportError> {
        let session = z::open(z::config(endpoint, "router", true)?, endpoint)?;
        let hosts_count = blocks.len();
        let to_host = (0..blocks.len())
            .map(|h| z::declare_publisher(&session, z::key(run, &format!("hosts/{h}/to"))))
            .collect::<Result<_, _>>()?;
        let reports = z::declare_subscriber(&session, z::key(run, "hosts/*/reports"))?;
        let losses = Losses {
            blocks,
            robots: Arc::new(Mutex::new(Vec::new())),
            hosts: Arc::new(Mutex::new(Vec::new())),
        };
        let (sink, prefix) = (losses.clone(), z::key(run, "alive/host/"));
        let up = Arc::new(Mutex::new(std::collections::BTreeSet::new()));
        let up_sink = up.clone();
        let ended = Arc::new(std::sync::atomic::AtomicBool::new(false));
        let ended_seen = ended.clone();
        let hosts_sub = session
            .liveliness()
            .declare_subscriber(z::key(run, "alive/host/*"))
            .callback(move |s: Sample| {
                let Some(h) = host_in(&s, &prefix, "", sink.blocks.len()) else {
                    return;
                };
                let mut up = up_sink.lock().expect("not poisoned");
                if s.kind() == SampleKind::Delete {
                    up.remove(&h);
                    if ended_seen.load(Ordering::Relaxed) {
                        return; // It left as told.
                    }
                    let reason = "its gateway's session ended".to_string();
                    let why = format!("host {h} lost ({reason})");
                    let event = HostEvent {
                        host: h,
                        refused: false,
                        reason,
                    };
                    sink.host(event, &why);
                } else {
                    up.insert(h);
                }
            })
            .wait()
            .map_err(|e| z::err("declare the hosts' liveliness subscriber", e))?;
        let alive = session
            .liveliness()
            .declare_token(z::key(run, "alive/auctioneer"))
            .wait()
            .map_err(|e| z::err("declare the auctioneer's liveliness token", e))?;
        Ok(HostsLink {
            run,
            announcements,
            boards: vec![Boards::default(); hosts_count],
            to_host,
            keys,
            reports: z::Inbox::new(reports),
            losses,
            up,
            ended,
            usage: Mutex::new(vec![None; hosts_count]),
            crossed: Arc::new(Crossed::default()),
            _alive: alive,
            _hosts: hosts_sub,
            _session: session,
        })
    }

    /// Robots to drop (their host or their process gone), taken by the driver.
    pub fn lost_robots(&self) -> Arc<Mutex<Vec<LostRobot>>> {
        self.losses.robots.clone()
    }

    /// Hosts lost (their gateway's session ended) or refused (their preflight failed), in
    /// order. A refused host's gateway then leaves: its loss follows its refusal.
    pub fn host_events(&self) -> Vec<HostEvent> {
        self.losses.hosts.lock().expect("not poisoned").clone()
    }

    /// What each host's gateway measured (None: nothing came from it).
    pub fn usage(&self) -> Vec<Option<HostUsage>> {
        self.usage.lock().expect("not poisoned").clone()
    }

    /// What has crossed between the auctioneer and the hosts so far.
    pub fn crossed(&self) -> Arc<Crossed> {
        self.crossed.clone()
    }

    /// Waits up to `grace` for every gateway to leave (they go once their robots have):
    /// the run's last messages reach them before the auctioneer's session closes. Then
    /// hands over what they said as they left (their usage), also what trails their
    /// tokens' going by another path, until `quiet` passes with nothing.
    pub fn wait_for_gateways(
        &mut self,
        (grace, quiet): (Duration, Duration),
        on_message: &mut dyn FnMut(&[u8]),
    ) -> Result<(), TransportError> {
        let deadline = Instant::now() + grace;
        while !self.up.lock().expect("not poisoned").is_empty() && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(10));
        }
        loop {
            self.reports.wait(quiet)?;
            let mut heard = false;
            self.drain(&mut |bytes| {
                heard = true;
                on_message(bytes)
            })?;
            if !heard {
                return Ok(());
            }
        }
    }

    fn header(&self) -> wire::Header {
        wire::Header {
            version: wire::PROTOCOL_VERSION,
            run: self.run,
            sender: wire::AUCTIONEER,
        }
    }

    fn put(&self, h: usize, bytes: Vec<u8>) -> Result<(), TransportError> {
        Crossed::count(
            &self.crossed.messages_out,
            &self.crossed.bytes_out,
            bytes.len(),
        );
        self.to_host[h]
            .put(bytes)
            .wait()
            .map_err(|e| z::err("publish", e))
    }

    /// One host's message: its robots' frames to the auctioneer, the gateway's own reports
    /// acted on here. A message that does not unpack goes on whole, to be counted
    /// malformed; a gateway's frame that fails its host's key is dropped and counted.
    fn route(&self, h: u32, bytes: &[u8], on_message: &mut dyn FnMut(&[u8])) {
        let Some(frames) = hosts::unpack(bytes) else {
            return on_message(bytes);
        };
        for frame in frames {
            let sender = wire::header_for(frame, self.run).map(|head| head.sender);
            let Some(from) = sender.ok().and_then(hosts::host_of_sender) else {
                if wire::peek_body::<ReportHead>(frame) == Some(ReportHead::Bid) {
                    let len = frame.len() as u64 + 4;
                    self.crossed.bids_in_bytes.fetch_add(len, Ordering::Relaxed);
                }
                on_message(frame); // A robot's frame: the auctioneer checks it.
                continue;
            };
            let report = (from == h)
                .then(|| wire::open::<HostReport>(frame, &self.keys[h as usize]).ok())
                .flatten();
            if report.is_none() {
                self.crossed.forged.fetch_add(1, Ordering::Relaxed);
            }
            match report {
                Some(HostReport::Lost { robots, reason }) => {
                    self.losses
                        .robots(h, robots, &format!("host {h}: {reason}"))
                }
                Some(HostReport::Refused { why }) => {
                    let reason = format!("refused: {why}");
                    let why = format!("host {h} {reason}");
                    let event = HostEvent {
                        host: h,
                        refused: true,
                        reason,
                    };
                    self.losses.host(event, &why);
                }
                Some(HostReport::Usage(u)) => {
                    self.usage.lock().expect("not poisoned")[h as usize] = Some(u);
                }
                None => {}
            }
        }
    }
}

impl Link for HostsLink {
    fn send(
        &mut self,
        len: usize,
        write: &mut dyn FnMut(&mut [u8]),
        wake: &Wake,
        bulk: bool,
    ) -> Result<(), TransportError> {
        let mut frame = vec![0u8; len];
        write(&mut frame);
        let round = match wire::peek_body::<AnnouncementHead>(&frame) {
            Some(AnnouncementHead::Round { .. }) => wire::peek_body::<Announcement>(&frame),
            Some(AnnouncementHead::Dismiss | AnnouncementHead::Stop) => {
                self.ended.store(true, Ordering::Relaxed);
                None
            }
            _ => None,
        };
        for h in 0..self.to_host.len() {
            let wake = match wake {
                Wake::All => Wake::All,
                Wake::Only(ids) => {
                    let block = &self.losses.blocks[h];
                    let here: Vec<u32> = (ids.iter().copied())
                        .filter(|id| block.contains(id))
                        .collect();
                    if here.is_empty() {
                        continue;
                    }
                    Wake::Only(here)
                }
            };
            // A round crosses as its boards' deltas from what this host was last sent.
            let signed = match &round {
                Some(Announcement::Round {
                    round,
                    asked,
                    lanes,
                }) => {
                    let delta = self.boards[h].delta(*round, asked, lanes);
                    Some(wire::encode(&delta, self.header(), &self.announcements))
                }
                _ => None,
            };
            let delta = signed.is_some();
            let frame = signed.as_deref().unwrap_or(&frame);
            let routed = Routed {
                wake,
                bulk,
                delta,
                frame,
            }
            .to_bytes();
            if delta {
                let len = routed.len() as u64;
                (self.crossed.rounds_out_bytes).fetch_add(len, Ordering::Relaxed);
            }
            self.put(h, routed)?;
        }
        Ok(())
    }

    fn drain(&mut self, on_message: &mut dyn FnMut(&[u8])) -> Result<(), TransportError> {
        let prefix = z::key(self.run, "hosts/");
        let hosts = self.to_host.len();
        while let Some(sample) = self.reports.next()? {
            let bytes = z::bytes(&sample);
            Crossed::count(
                &self.crossed.messages_in,
                &self.crossed.bytes_in,
                bytes.len(),
            );
            match host_in(&sample, &prefix, "/reports", hosts) {
                Some(h) => self.route(h, &bytes, on_message),
                None => on_message(&bytes),
            }
        }
        Ok(())
    }

    fn wait(&mut self, timeout: Duration) -> Result<(), TransportError> {
        self.reports.wait(timeout)
    }
}

/// A gateway's side: a client of the auctioneer's router. The announcements are received
/// on a thread of their own, which wakes the gateway's iceoryx2 listener for each: one wait
/// then serves the robots and the network (a timed poll of either would cost a scheduler
/// tick, 4 ms here, per round).
pub struct HostUplink {
    reports: Publisher<'static>,
    /// The announcements' subscriber, until its thread takes it.
    subscriber: Option<Subscriber<FifoChannelHandler<Sample>>>,
    announcements: crossbeam::channel::Receiver<Vec<u8>>,
    receiving: Option<std::thread::JoinHandle<()>>,
    stop: Arc<std::sync::atomic::AtomicBool>,
    auctioneer: Subscriber<FifoChannelHandler<Sample>>,
    auctioneer_gone: bool,
    _alive: LivelinessToken,
    session: Session,
}

impl HostUplink {
    /// Host `h`'s gateway in run `run`: connects and waits (up to `timeout`) until the
    /// auctioneer is seen alive. The announcements wait until `start_receiving`.
    pub fn connect(
        run: u64,
        h: u32,
        endpoint: &Endpoint,
        timeout: Duration,
    ) -> Result<Self, TransportError> {
        let deadline = Instant::now() + timeout;
        let session = z::open_client(endpoint, deadline, Duration::from_millis(100))?;
        let announcements = z::declare_subscriber(&session, z::key(run, &format!("hosts/{h}/to")))?;
        let reports = z::declare_publisher(&session, z::key(run, &format!("hosts/{h}/reports")))?;
        let auctioneer = z::await_auctioneer(&session, run, endpoint, (deadline, timeout))?;
        let alive = session
            .liveliness()
            .declare_token(z::key(run, &format!("alive/host/{h}")))
            .wait()
            .map_err(|e| z::err("declare the host's liveliness token", e))?;
        Ok(HostUplink {
            reports,
            subscriber: Some(announcements),
            announcements: crossbeam::channel::never(),
            receiving: None,
            stop: Arc::new(std::sync::atomic::AtomicBool::new(false)),
            auctioneer,
            auctioneer_gone: false,
            _alive: alive,
            session,
        })
    }

    /// Starts receiving the announcements on a thread of its own, which wakes the host's
    /// reports listener of run `run` (its services made already) for each, naming the
    /// reports group of robot `first`.
    pub fn start_receiving(&mut self, run: u64, first: u32) -> Result<(), TransportError> {
        let (tx, rx) = crossbeam::channel::unbounded();
        let halt = self.stop.clone();
        let announcements = self.subscriber.take().expect("received once");
        let (opened_tx, opened) = crossbeam::channel::bounded(1);
        let receiving = std::thread::spawn(move || {
            // Made on this thread, which alone uses it.
            let waker = match super::ipc::Waker::open(run, first) {
                Ok(w) => w,
                Err(e) => return drop(opened_tx.send(Err(e))),
            };
            let _ = opened_tx.send(Ok(()));
            while !halt.load(Ordering::Relaxed) {
                match announcements.recv_timeout(Duration::from_millis(50)) {
                    Ok(Some(s)) => {
                        if tx.send(z::bytes(&s)).is_err() || waker.wake().is_err() {
                            return;
                        }
                    }
                    Ok(None) => {}
                    Err(_) => return,
                }
            }
        });
        let opened = opened.recv().unwrap_or(Err(TransportError::PeerGone));
        if let Err(e) = opened {
            let _ = receiving.join();
            return Err(e);
        }
        self.announcements = rx;
        self.receiving = Some(receiving);
        Ok(())
    }

    /// The next announcement come for the host, without blocking.
    pub fn try_recv(&mut self) -> Result<Option<Vec<u8>>, TransportError> {
        match self.announcements.try_recv() {
            Ok(bytes) => Ok(Some(bytes)),
            Err(crossbeam::channel::TryRecvError::Empty) => Ok(None),
            Err(e) => Err(z::err("receive the announcements", e)),
        }
    }

    /// Sends what the host's robots sent (and the gateway's own frames) as one message.
    pub fn send(&mut self, frames: &[Vec<u8>]) -> Result<(), TransportError> {
        let packed = hosts::pack(frames);
        (self.reports.put(packed).wait()).map_err(|e| z::err("publish", e))
    }

    /// Whether the auctioneer's token is still there.
    pub fn auctioneer_alive(&mut self) -> bool {
        while let Ok(Some(s)) = self.auctioneer.try_recv() {
            self.auctioneer_gone = s.kind() == SampleKind::Delete;
        }
        !self.auctioneer_gone
    }
}

impl Drop for HostUplink {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.receiving.take() {
            let _ = t.join();
        }
        // Closed, not dropped: what was sent last (the host's usage) leaves first.
        let _ = self.session.close().wait();
    }
}
