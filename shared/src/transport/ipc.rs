//! iceoryx2 transport: shared memory between processes. Per concern one publish-subscribe
//! service of framed byte slices, and event services to wake their readers:
//!
//! - `rata/<run>/auctioneer/announcements/<g>`: auctioneer to robots, in groups of
//!   `ANNOUNCEMENT_GROUP` robots (one publisher each, and no room for a second), with one
//!   wake-up event per robot (`rata/<run>/robots/<id>/wake`), so a round goes to the groups
//!   of the robots asked to bid and wakes only them (a wake-up costs about 20 us per woken
//!   process here; the others of their group see the round when they next look, and skip
//!   it unread). A publisher hands every sample to each of its subscribers: one service
//!   for all robots made every round cost the whole swarm;
//! - `rata/<run>/auctioneer/roster`: the start, large and sent once, to every robot;
//! - `rata/<run>/robots/reports/<g>` (+ `.../reports-ready`): robots to the auctioneer, in
//!   groups of `REPORT_GROUP` robots. A subscriber looks for samples by scanning every
//!   publisher connected to it, so one service for all robots made each receive cost the
//!   whole swarm (a quarter of the auctioneer's time at 2000 robots); a robot's wake-up of
//!   the auctioneer names its group, and the auctioneer reads that group alone.
//!
//! Memory grows linearly with the robots. iceoryx2 sizes a publisher's segment for the
//! worst case, every subscriber holding a full buffer of distinct samples: for the
//! announcements that is (robots x 18) samples, zero-filled, and every subscriber's
//! connection tracks them all (quadratic in time and memory: 47 s to start 1000 robots
//! before this). But all subscribers hold the same few recent samples, so the publisher
//! preallocates `ANNOUNCEMENT_SAMPLES` and waits briefly in the rare case all are in use.
//! Segments are static, sized by the largest message the run can send (`messages`'
//! capacities): a resizable one costs every reader of it a table of 255 segment views
//! (100 KB of zeroed heap per robot, 27% of the auctioneer's time at 2000 robots).
//!
//! The configuration is built in code (iceoryx2 would otherwise read `config/iceoryx2.toml`
//! from whatever directory a process starts in), with a file prefix per user and run, its
//! files under the user's private directory (see `runtime`), and dead-node scans off (they
//! make start-up quadratic in the robots): the auctioneer cleans up after dead robots
//! itself, and `cleanup_stale` after dead runs.

use super::runtime::{self, RunWatch};
use super::{Link, TransportError};
use iceoryx2::config::Config;
use iceoryx2::node::NodeState;
use iceoryx2::port::LoanError;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use rata_proto::protocol::messages::{Wake, control_capacity, report_capacity, start_capacity};
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// Spare ports beyond the robots, for observers and tools on a run's services.
pub const SPARE_PORTS: usize = 8;
/// Announcements a robot's buffer holds before the oldest is overwritten: nothing a robot
/// needs can be pushed out (the auctioneer sends the next round only once every bidder of
/// this one answered; nothing follows the start or the final allocation but resends).
const ANNOUNCEMENT_BUFFER: usize = 4;
/// Samples each announcements publisher preallocates, whatever the number of robots.
pub const ANNOUNCEMENT_SAMPLES: usize = 2 * ANNOUNCEMENT_BUFFER + 16;
/// Robots per announcements service.
pub const ANNOUNCEMENT_GROUP: usize = 16;
/// Starts a robot's buffer holds, and samples the roster publisher preallocates (the start
/// goes out once, and again to a robot that asks).
const ROSTER_BUFFER: usize = 2;
const ROSTER_SAMPLES: usize = 2 * ROSTER_BUFFER + 4;
/// Reports the auctioneer's buffer holds per robot.
const REPORT_BUFFER: usize = 8;
/// Samples a robot's reports publisher preallocates (one subscriber: the auctioneer).
const REPORT_SAMPLES: usize = REPORT_BUFFER + 4;
/// Robots per reports service.
pub const REPORT_GROUP: usize = 32;
/// How long a send waits for a free sample before it fails.
const LOAN_PATIENCE: Duration = Duration::from_secs(2);
/// Shortest wait handed to iceoryx2.
const MIN_WAIT: Duration = Duration::from_millis(1);
/// Descriptors the auctioneer of `robots` robots holds at most: per robot its connections,
/// the robot's data segment, its wake service and notifier (measured 9.4 per robot at 200,
/// 1000 and 2000 robots: 18708 at 2000), and a few hundred besides.
pub fn files_needed(robots: u64) -> u64 {
    256 + robots * 19 / 2
}

type Ipc = ipc::Service;

/// An iceoryx2 error, kept as the source of a transport error saying what failed.
fn fail<E: std::error::Error + Send + Sync + 'static>(
    what: &str,
) -> impl Fn(E) -> TransportError + '_ {
    move |e| TransportError::Iceoryx2 {
        what: what.into(),
        source: Box::new(e),
    }
}

/// Every file of run `run` in shared memory starts with this.
pub fn run_prefix(run: u64) -> String {
    format!("rata{}_{run:016x}_", runtime::uid())
}

/// iceoryx2's node and service files: the user's directory, `iceoryx2/`.
fn root_dir() -> Result<PathBuf, TransportError> {
    let dir = runtime::user_root()?.join("iceoryx2");
    runtime::ensure_private_dir(&dir)?;
    Ok(dir)
}

/// Registers `run` as hosted by this process: should it die of SIGBUS, its files go with it
/// (see `last_words`).
pub fn host_run(run: u64) -> Option<super::last_words::Hosted> {
    let runs = runtime::user_root().ok()?.join("runs");
    root_dir()
        .ok()
        .map(|root| super::last_words::host(run, &root, &runs))
}

/// The configuration every process of run `run` uses.
pub fn config(run: u64) -> Result<Config, TransportError> {
    let mut c = Config::default();
    let root = format!("{}/", root_dir()?.display());
    c.global
        .set_root_path(&Path::new(root.as_bytes()).map_err(fail("root path"))?);
    c.global.prefix = FileName::new(run_prefix(run).as_bytes()).map_err(fail("file prefix"))?;
    c.global.node.cleanup_dead_nodes_on_creation = false;
    c.global.node.cleanup_dead_nodes_on_destruction = false;
    c.global.service.cleanup_dead_nodes_on_open = false;
    Ok(c)
}

fn quiet_logs() {
    iceoryx2::prelude::set_log_level_from_env_or(LogLevel::Error);
}

/// The iceoryx2 services of a run.
pub struct ServiceNames {
    /// The start: the roster, a large message of its own.
    pub roster: String,
    /// The event robots notify when a report is in.
    pub reports_ready: String,
    base: String,
}

impl ServiceNames {
    /// The announcements of robot group `g`.
    pub fn announcements(&self, g: usize) -> String {
        format!("{}/auctioneer/announcements/{g}", self.base)
    }
    /// The event that wakes robot `id`.
    pub fn wake(&self, id: u32) -> String {
        format!("{}/robots/{id}/wake", self.base)
    }
    /// The reports of robot group `g`.
    pub fn reports(&self, g: usize) -> String {
        format!("{}/robots/reports/{g}", self.base)
    }
}

/// The services of run `run`.
pub fn service_names(run: u64) -> ServiceNames {
    let base = format!("rata/{run:016x}");
    ServiceNames {
        roster: format!("{base}/auctioneer/roster"),
        reports_ready: format!("{base}/robots/reports-ready"),
        base,
    }
}

/// Reports groups of a run of `robots` robots, and robot `id`'s group.
pub fn report_groups(robots: usize) -> usize {
    robots.div_ceil(REPORT_GROUP).max(1)
}
fn group_of(id: u32) -> usize {
    id as usize / REPORT_GROUP
}

/// The message sizes of a run: robots, tasks and traits.
#[derive(Debug, Clone, Copy)]
pub struct Dimensions {
    /// Robots the run has (lost and joining ones included).
    pub robots: usize,
    /// The most tasks the run ever has (a mission's events may add some).
    pub tasks: usize,
    /// Traits of the scenario.
    pub traits: usize,
}

impl Dimensions {
    fn start_bytes(self) -> usize {
        start_capacity(self.robots, self.tasks, self.traits)
    }
}

fn service_name(s: &str) -> Result<ServiceName, TransportError> {
    ServiceName::new(s).map_err(fail("service name"))
}

/// Makes the run's management segment in /dev/shm private. iceoryx2 creates it open to
/// every user (it serves every user of a domain); rata's domains are per user and run, so
/// whoever creates it restricts it at once, before the run id is known to anyone: the
/// auctioneer, or a robot started by hand before its auctioneer. (Its name carries a hash
/// of the root path, hence the search.)
fn make_run_segment_private(run: u64) {
    let prefix = run_prefix(run);
    let Ok(entries) = std::fs::read_dir("/dev/shm") else {
        return;
    };
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if name.starts_with(&prefix) && name.ends_with(".global_mgmt") {
            runtime::make_private(&e.path());
        }
    }
}

/// The node of a run's process `name` (`may_create`: the first of the run, which makes the
/// run's management segment private). The swarm's sides and the hop benchmark both use it.
pub(crate) fn node(run: u64, name: &str, may_create: bool) -> Result<Node<Ipc>, TransportError> {
    node_with(run, name, may_create, config(run)?)
}

/// A robot's node: as any other, but its subscribers keep no room for the samples of
/// publishers gone (iceoryx2 keeps 128 such connections per subscriber by default, each
/// with its view of the publisher's segment: 471 KB of heap, zeroed, per subscriber, and a
/// tenth of a robot's start-up). A robot's publishers are the auctioneer's, which outlive
/// it; two is what one borrowed sample at a time can ever leave behind.
fn robot_node(run: u64, name: &str, may_create: bool) -> Result<Node<Ipc>, TransportError> {
    let mut c = config(run)?;
    c.defaults
        .publish_subscribe
        .subscriber_expired_connection_buffer =
        c.defaults.publish_subscribe.subscriber_max_borrowed_samples;
    node_with(run, name, may_create, c)
}

fn node_with(
    run: u64,
    name: &str,
    may_create: bool,
    config: Config,
) -> Result<Node<Ipc>, TransportError> {
    quiet_logs();
    let name = NodeName::new(name).map_err(fail("node name"))?;
    let node = NodeBuilder::new()
        .name(&name)
        .config(&config)
        // We handle SIGINT/SIGTERM ourselves; iceoryx2's handlers would swallow them.
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<Ipc>()
        .map_err(fail("create node"));
    if may_create {
        make_run_segment_private(run);
    }
    node
}

/// A sending side: publishers plus the notifiers that wake the readers (with the event id
/// they are woken with: a robot's reports name its group). A robot has one publisher, its
/// group's reports; the auctioneer one per robot group of announcements, then the roster's.
struct Sender {
    publishers: Vec<Publisher<Ipc, [u8], ()>>,
    notifiers: Vec<Notifier<Ipc>>,
    event: Option<EventId>,
    /// The auctioneer's robots per announcement group (None for a robot).
    group: Option<usize>,
    /// The first robot served (a host's gateway serves a range of the run's ids): the
    /// publishers and notifiers start at its group and at it.
    first: u32,
}

/// A receiving side: subscribers (the reports of each group, or the announcements) and the
/// listener it is woken by, whose event ids say which subscribers have news.
struct Receiver {
    subscribers: Vec<Subscriber<Ipc, [u8], ()>>,
    listener: Listener<Ipc>,
    /// Whether wake-ups name the subscriber to read (the auctioneer's, by reports group).
    by_group: bool,
    /// Subscribers named by a wake-up not yet drained.
    dirty: Vec<bool>,
    /// The reports group of the first subscriber (a gateway serves a range of groups).
    first_group: usize,
    any_dirty: bool,
    /// Busy-poll the subscribers this long before sleeping on the listener (`--wait spin`).
    spin: Option<Duration>,
    /// A robot spins only after it has sent (it just bid: it may be asked again at once);
    /// every robot sees every round of its group, and 15 of them spinning after each would
    /// starve two cores.
    spin_after_send: bool,
    sent: bool,
}

impl Receiver {
    fn new(
        subscribers: Vec<Subscriber<Ipc, [u8], ()>>,
        listener: Listener<Ipc>,
        by_group: bool,
    ) -> Self {
        let n = subscribers.len();
        Receiver {
            subscribers,
            listener,
            by_group,
            dirty: vec![true; n],
            first_group: 0,
            any_dirty: true,
            spin: None,
            spin_after_send: false,
            sent: false,
        }
    }

    /// A wake-up with event `id`: the reports group it names, or (a robot's: its wake
    /// events carry no group) every subscriber.
    fn mark(&mut self, id: EventId, by_group: bool) {
        let g = id.as_value().checked_sub(self.first_group);
        match g.and_then(|g| self.dirty.get_mut(g)) {
            Some(d) if by_group => *d = true,
            _ => self.dirty.iter_mut().for_each(|d| *d = true),
        }
        self.any_dirty = true;
    }
}

impl Sender {
    /// Publishers a message goes through: a robot's one; for the auctioneer, the roster's for
    /// bulk, else the groups of the robots it wakes (all groups for all robots).
    fn targets(&self, wake: &Wake, bulk: bool) -> Vec<usize> {
        let Some(size) = self.group else {
            return vec![0];
        };
        let groups = self.publishers.len() - 1;
        let first_group = self.first as usize / size;
        match (bulk, wake) {
            (true, _) => vec![groups],
            (false, Wake::All) => (0..groups).collect(),
            (false, Wake::Only(ids)) => {
                let mut g: Vec<usize> = ids
                    .iter()
                    .filter_map(|&i| (i as usize / size).checked_sub(first_group))
                    .filter(|&g| g < groups)
                    .collect();
                g.dedup();
                g
            }
        }
    }

    /// Publishes one message (written once, copied to further publishers) and wakes whom
    /// `wake` names; returns how many subscribers it reached.
    fn send(
        &mut self,
        len: usize,
        write: &mut dyn FnMut(&mut [u8]),
        wake: &Wake,
        bulk: bool,
    ) -> Result<usize, TransportError> {
        let targets = self.targets(wake, bulk);
        let mut written: Option<Vec<u8>> = None;
        let mut reached = 0;
        for (k, &t) in targets.iter().enumerate() {
            let mut sample = loan(&self.publishers[t], len)?;
            match &written {
                Some(bytes) => sample.payload_mut().copy_from_slice(bytes),
                None => {
                    write(sample.payload_mut());
                    if k + 1 < targets.len() {
                        written = Some(sample.payload().to_vec());
                    }
                }
            }
            reached += sample.send().map_err(fail("send"))?;
        }
        let event = self.event;
        let notify = |n: &Notifier<Ipc>| {
            match event {
                Some(id) => n.notify_with_custom_event_id(id),
                None => n.notify(),
            }
            .map(|_| ())
            .map_err(fail("notify"))
        };
        match wake {
            Wake::All => self.notifiers.iter().try_for_each(notify)?,
            Wake::Only(ids) => ids
                .iter()
                .filter_map(|&i| i.checked_sub(self.first))
                .filter_map(|i| self.notifiers.get(i as usize))
                .try_for_each(notify)?,
        }
        Ok(reached)
    }
}

/// A sample of `len` bytes. All preallocated samples in use means readers still hold old
/// ones (they are reading): wait for one, a while.
fn loan(
    publisher: &Publisher<Ipc, [u8], ()>,
    len: usize,
) -> Result<iceoryx2::sample_mut::SampleMut<Ipc, [u8], ()>, TransportError> {
    let deadline = Instant::now() + LOAN_PATIENCE;
    loop {
        match publisher.loan_slice(len) {
            Ok(sample) => return Ok(sample),
            Err(LoanError::OutOfMemory | LoanError::ExceedsMaxLoans)
                if Instant::now() < deadline =>
            {
                std::thread::sleep(Duration::from_micros(200))
            }
            Err(e) => return Err(fail("loan")(e)),
        }
    }
}

impl Receiver {
    /// Reads every subscriber a wake-up named (all of them after a wait that timed out: a
    /// wake-up may come before its sample is visible, or a notification may fail).
    fn drain(&mut self, on_message: &mut dyn FnMut(&[u8])) -> Result<(), TransportError> {
        let mut ids = Vec::new();
        match self.listener.try_wait(|a| ids.push(a.id)) {
            Ok(_) | Err(iceoryx2::port::listener::ListenerWaitError::InterruptSignal) => {}
            Err(e) => return Err(fail("listen")(e)),
        }
        ids.into_iter().for_each(|id| self.mark(id, self.by_group));
        if !self.any_dirty {
            return Ok(());
        }
        self.any_dirty = false;
        for (g, subscriber) in self.subscribers.iter().enumerate() {
            if !std::mem::take(&mut self.dirty[g]) {
                continue;
            }
            while let Some(sample) = subscriber.receive().map_err(fail("receive"))? {
                on_message(sample.payload());
            }
        }
        Ok(())
    }

    fn wait(&mut self, timeout: Duration) -> Result<(), TransportError> {
        if self.any_dirty {
            return Ok(());
        }
        let armed = !self.spin_after_send || std::mem::take(&mut self.sent);
        let timeout = match self.spin.filter(|_| armed) {
            Some(window) => {
                let spun = window.min(timeout);
                if self.spin_wait(spun)? || spun == timeout {
                    return Ok(());
                }
                timeout - spun
            }
            None => timeout,
        };
        // iceoryx2 waits with SO_RCVTIMEO, where a zero timeout means "forever": never pass
        // one that rounds to zero (a deadline that just passed would hang the process).
        let mut ids = Vec::new();
        let woken = match self
            .listener
            .timed_wait(|a| ids.push(a.id), timeout.max(MIN_WAIT))
        {
            Ok(n) => n,
            // A signal (Ctrl-C, SIGTERM) cut the wait short: the caller looks at its flags.
            Err(iceoryx2::port::listener::ListenerWaitError::InterruptSignal) => return Ok(()),
            Err(e) => return Err(fail("wait")(e)),
        };
        ids.into_iter().for_each(|id| self.mark(id, self.by_group));
        if woken == 0 {
            // Quiet for a whole wait: look everywhere once.
            self.dirty.iter_mut().for_each(|d| *d = true);
            self.any_dirty = true;
        }
        Ok(())
    }
}

impl Receiver {
    /// Polls every subscriber until one holds a sample or `timeout` passes, yielding the
    /// core between polls (on 2 cores the robots must still run). A sample is seen as soon
    /// as it is published, before its sender's wake-up arrives.
    /// Whether a sample came.
    fn spin_wait(&mut self, timeout: Duration) -> Result<bool, TransportError> {
        let deadline = Instant::now() + timeout;
        loop {
            for (g, subscriber) in self.subscribers.iter().enumerate() {
                if subscriber.has_samples().map_err(fail("poll"))? {
                    self.dirty[g] = true;
                    self.any_dirty = true;
                }
            }
            if self.any_dirty {
                return Ok(true);
            }
            if Instant::now() >= deadline {
                return Ok(false);
            }
            std::thread::yield_now();
        }
    }
}

pub(crate) type ByteService =
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<Ipc, [u8], ()>;
pub(crate) type EventService = iceoryx2::service::port_factory::event::PortFactory<Ipc>;

/// Creates a publish-subscribe service of byte slices: no history (a ready handshake
/// replaces it), and a slow reader loses its oldest samples rather than blocking the writer.
pub(crate) fn byte_service(
    node: &Node<Ipc>,
    name: &str,
    publishers: usize,
    subscribers: usize,
    buffer: usize,
) -> Result<ByteService, TransportError> {
    node.service_builder(&service_name(name)?)
        .publish_subscribe::<[u8]>()
        .max_publishers(publishers)
        .max_subscribers(subscribers)
        .max_nodes(publishers + subscribers)
        .subscriber_max_buffer_size(buffer)
        .subscriber_max_borrowed_samples(2)
        .history_size(0)
        .enable_safe_overflow(true)
        .create()
        .map_err(|e| fail(&format!("create {name}"))(e))
}

/// Opens a publish-subscribe service of byte slices another process created.
pub(crate) fn open_byte_service(
    node: &Node<Ipc>,
    name: &str,
) -> Result<ByteService, TransportError> {
    node.service_builder(&service_name(name)?)
        .publish_subscribe::<[u8]>()
        .open()
        .map_err(|e| fail(&format!("open {name}"))(e))
}

/// Creates an event service: `notifiers` and `listeners` ports at most, over `nodes` nodes.
pub(crate) fn event_service(
    node: &Node<Ipc>,
    name: &str,
    notifiers: usize,
    listeners: usize,
    nodes: usize,
) -> Result<EventService, TransportError> {
    node.service_builder(&service_name(name)?)
        .event()
        .max_notifiers(notifiers)
        .max_listeners(listeners)
        .max_nodes(nodes)
        .create()
        .map_err(|e| fail(&format!("create {name}"))(e))
}

/// Opens an event service another process created.
pub(crate) fn open_event_service(
    node: &Node<Ipc>,
    name: &str,
) -> Result<EventService, TransportError> {
    node.service_builder(&service_name(name)?)
        .event()
        .open()
        .map_err(|e| fail(&format!("open {name}"))(e))
}

/// A publisher of slices up to `capacity` bytes in a static segment of `samples` samples.
pub(crate) fn publisher(
    service: &ByteService,
    capacity: usize,
    samples: usize,
    what: &str,
) -> Result<Publisher<Ipc, [u8], ()>, TransportError> {
    service
        .publisher_builder()
        .initial_max_slice_len(capacity)
        .override_sample_preallocation(move |_| samples)
        .create()
        .map_err(fail(what))
}

/// One side of a run: what it sends on, what it receives from, and its node (which must
/// outlive both). A robot's side also watches the run's lock.
pub struct Endpoint {
    out: Sender,
    inbox: Receiver,
    watch: Option<RunWatch>,
    /// Held, never read: the ports above are the node's, and fields drop in order.
    _node: Node<Ipc>,
}

/// The auctioneer's side: announcements out, reports in.
pub type AuctioneerLink = Endpoint;
/// A robot's side: reports out, announcements in.
pub type RobotLink = Endpoint;

impl Endpoint {
    /// Creates the run's services (they must not exist yet) for a run of these dimensions.
    pub fn create(run: u64, dims: Dimensions) -> Result<Self, TransportError> {
        Self::create_for(run, dims, 0..dims.robots as u32)
    }

    /// Creates the services of robots `served` of a run of these dimensions (a host's
    /// gateway serves its host's robots; messages are still sized for the whole run).
    pub fn create_for(
        run: u64,
        dims: Dimensions,
        served: std::ops::Range<u32>,
    ) -> Result<Self, TransportError> {
        let node = node(run, "auctioneer", true)?;
        let names = service_names(run);
        let robots = dims.robots;
        let n = served.len() + SPARE_PORTS;
        let (a, b) = (served.start as usize, served.end as usize);
        let first_report = a / REPORT_GROUP;
        let groups = report_groups(robots);
        let report_range = first_report..b.div_ceil(REPORT_GROUP).clamp(first_report + 1, groups);
        // One auctioneer speaks to each group of robots, and each group to the auctioneer.
        let per = ANNOUNCEMENT_GROUP + SPARE_PORTS;
        let last = b
            .div_ceil(ANNOUNCEMENT_GROUP)
            .max(a / ANNOUNCEMENT_GROUP + 1);
        let mut publishers = (a / ANNOUNCEMENT_GROUP..last)
            .map(|g| {
                let service =
                    byte_service(&node, &names.announcements(g), 1, per, ANNOUNCEMENT_BUFFER)?;
                publisher(
                    &service,
                    control_capacity(robots),
                    ANNOUNCEMENT_SAMPLES,
                    "announcements publisher",
                )
            })
            .collect::<Result<Vec<_>, _>>()?;
        let roster = byte_service(&node, &names.roster, 1, n, ROSTER_BUFFER)?;
        publishers.push(publisher(
            &roster,
            dims.start_bytes(),
            ROSTER_SAMPLES,
            "roster publisher",
        )?);
        let reports: Vec<ByteService> = (report_range.clone())
            .map(|g| {
                byte_service(
                    &node,
                    &names.reports(g),
                    REPORT_GROUP + SPARE_PORTS,
                    2,
                    REPORT_BUFFER,
                )
            })
            .collect::<Result<_, _>>()?;
        let reports_ready = node
            .service_builder(&service_name(&names.reports_ready)?)
            .event()
            .max_notifiers(n)
            .max_listeners(2)
            .max_nodes(n + 1)
            .event_id_max_value(groups.max(2))
            .create()
            .map_err(fail("create reports-ready"))?;
        let broadcast = Sender {
            publishers,
            group: Some(ANNOUNCEMENT_GROUP),
            first: served.start,
            notifiers: (served.clone())
                .map(|id| {
                    let wake = event_service(&node, &names.wake(id), 2, 2, 4)?;
                    wake.notifier_builder()
                        .create()
                        .map_err(fail("wake notifier"))
                })
                .collect::<Result<_, _>>()?,
            event: None,
        };
        let subscribers = reports
            .iter()
            .map(|r| {
                r.subscriber_builder()
                    .create()
                    .map_err(fail("reports subscriber"))
            })
            .collect::<Result<_, _>>()?;
        let listener = reports_ready
            .listener_builder()
            .create()
            .map_err(fail("reports listener"))?;
        reserve_segments(run)?;
        let mut inbox = Receiver::new(subscribers, listener, true);
        inbox.first_group = report_range.start;
        Ok(Endpoint {
            out: broadcast,
            inbox,
            watch: None,
            _node: node,
        })
    }

    /// Busy-poll what comes in for up to `window` of each wait before sleeping until woken
    /// (`--wait spin`; `None`: sleep at once).
    pub fn set_spin(&mut self, window: Option<Duration>) {
        self.inbox.spin = window;
    }

    /// Spin only in the wait after a send (a robot's: see `Receiver::spin_after_send`).
    pub fn spin_after_send(&mut self) {
        self.inbox.spin_after_send = true;
    }
}

impl Link for Endpoint {
    fn send(
        &mut self,
        len: usize,
        write: &mut dyn FnMut(&mut [u8]),
        wake: &Wake,
        bulk: bool,
    ) -> Result<(), TransportError> {
        self.inbox.sent = true;
        self.out.send(len, write, wake, bulk).map(|_| ())
    }
    fn drain(&mut self, on_message: &mut dyn FnMut(&[u8])) -> Result<(), TransportError> {
        self.inbox.drain(on_message)
    }
    fn wait(&mut self, timeout: Duration) -> Result<(), TransportError> {
        self.inbox.wait(timeout)
    }
    fn peer_alive(&mut self) -> bool {
        self.watch.as_ref().is_none_or(RunWatch::alive)
    }
}

/// A publisher on robot `id`'s group of the run's reports, with the notifier that wakes the
/// auctioneer (naming the group). A report's size depends on the traits, which the robot
/// knows, and the tasks, which it does not yet: it sizes for the most tasks a scenario may
/// have (a few hundred bytes either way).
fn reports_sender(
    node: &Node<Ipc>,
    names: &ServiceNames,
    id: u32,
    traits: usize,
) -> Result<Sender, TransportError> {
    let g = group_of(id);
    let reports = open_byte_service(node, &names.reports(g))?;
    let ready = open_event_service(node, &names.reports_ready)?;
    let capacity = report_capacity(rata_solvers::scenario::MAX_DIMENSION, traits);
    Ok(Sender {
        publishers: vec![publisher(
            &reports,
            capacity,
            REPORT_SAMPLES,
            "reports publisher",
        )?],
        group: None,
        first: 0,
        notifiers: vec![
            ready
                .notifier_builder()
                .create()
                .map_err(fail("reports notifier"))?,
        ],
        event: Some(EventId::new(g)),
    })
}

/// Wakes the run's reports listener from another thread of the listening process (a
/// gateway's thread that receives the auctioneer's messages from the network): a node and a
/// notifier of its own, since iceoryx2's ports stay on the thread that made them.
pub struct Waker {
    notifier: Notifier<Ipc>,
    event: EventId,
    _node: Node<Ipc>,
}

impl Waker {
    /// A waker of run `run`'s reports listener, naming the reports group of robot `robot`.
    pub fn open(run: u64, robot: u32) -> Result<Self, TransportError> {
        let node = node(run, "waker", false)?;
        let ready = open_event_service(&node, &service_names(run).reports_ready)?;
        let notifier = (ready.notifier_builder().create()).map_err(fail("waker notifier"))?;
        Ok(Waker {
            notifier,
            event: EventId::new(group_of(robot)),
            _node: node,
        })
    }

    /// Wakes the listener.
    pub fn wake(&self) -> Result<(), TransportError> {
        (self.notifier.notify_with_custom_event_id(self.event))
            .map(|_| ())
            .map_err(fail("notify"))
    }
}

/// Backs every segment of `run` that exists now with real pages of /dev/shm (the auctioneer
/// calls it once its services are up, before any robot joins, so they are all its own).
/// iceoryx2's segments are sparse: their pages are taken as they are first written, and a
/// write into a page a full /dev/shm cannot give raises SIGBUS, which would end the
/// auctioneer mid-run with its files left behind. Reserved up front, a full /dev/shm fails
/// the run's start instead, with a word.
fn reserve_segments(run: u64) -> Result<(), TransportError> {
    use std::os::fd::AsRawFd;
    let prefix = run_prefix(run);
    let entries = std::fs::read_dir("/dev/shm").map_err(|source| TransportError::Io {
        what: "/dev/shm".into(),
        source,
    })?;
    for e in entries.flatten() {
        if !e.file_name().to_string_lossy().starts_with(&prefix) {
            continue;
        }
        let Ok(file) = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .open(e.path())
        else {
            continue;
        };
        let len = file.metadata().map_or(0, |m| m.len()) as libc::off_t;
        // SAFETY: posix_fallocate on an open descriptor of ours.
        let rc = unsafe { libc::posix_fallocate(file.as_raw_fd(), 0, len) };
        if rc == libc::ENOSPC {
            return Err(TransportError::SharedMemoryFull);
        }
    }
    Ok(())
}

/// A robot's way into a run: its node, made once, and its services, opened once they exist
/// (a robot started by hand may come before its auctioneer).
pub struct Joiner {
    run: u64,
    robot: u32,
    traits: usize,
    node: Node<Ipc>,
}

impl Joiner {
    /// Robot `robot` of run `run`, with `traits` traits.
    pub fn new(run: u64, robot: u32, traits: usize) -> Result<Self, TransportError> {
        Ok(Joiner {
            run,
            robot,
            traits,
            // A robot spawned by its auctioneer finds the run there; one started by hand
            // may come first and make the run's segment itself.
            node: robot_node(run, &format!("robot-{robot}"), !runtime::has_lock(run))?,
        })
    }

    /// Opens the run's services as robot `robot` (they must exist: the auctioneer made
    /// them) and the run's lock; hands the node back if they are not there yet.
    pub fn open(self) -> Result<Endpoint, (Self, TransportError)> {
        match self.try_open() {
            Ok((out, inbox)) => {
                let watch = RunWatch::open(self.run);
                Ok(Endpoint {
                    out,
                    inbox,
                    watch,
                    _node: self.node,
                })
            }
            Err(e) => Err((self, e)),
        }
    }

    fn try_open(&self) -> Result<(Sender, Receiver), TransportError> {
        let names = service_names(self.run);
        let group = self.robot as usize / ANNOUNCEMENT_GROUP;
        let (roster, announcements) = (
            open_byte_service(&self.node, &names.roster)?,
            open_byte_service(&self.node, &names.announcements(group))?,
        );
        let wake = open_event_service(&self.node, &names.wake(self.robot))?;
        // Listen before speaking: announcements sent before we subscribe are lost.
        let subscribers = [roster, announcements]
            .iter()
            .map(|service| {
                service
                    .subscriber_builder()
                    .create()
                    .map_err(fail("announcements subscriber"))
            })
            .collect::<Result<Vec<_>, _>>()?;
        let listener = wake
            .listener_builder()
            .create()
            .map_err(fail("wake listener"))?;
        let inbox = Receiver::new(subscribers, listener, false);
        Ok((
            reports_sender(&self.node, &names, self.robot, self.traits)?,
            inbox,
        ))
    }
}

/// A publisher into a run's robot reports, as a foreign or faulty robot would be: for tools
/// and tests that put arbitrary bytes on the wire.
pub struct ReportInjector {
    sender: Sender,
    _node: Node<Ipc>,
}

impl ReportInjector {
    /// Publishes into the reports group of robot `as_robot`.
    pub fn open(run: u64, as_robot: u32) -> Result<Self, TransportError> {
        let node = node(run, "injector", false)?;
        let sender = reports_sender(
            &node,
            &service_names(run),
            as_robot,
            rata_solvers::scenario::MAX_DIMENSION,
        )?;
        Ok(ReportInjector {
            sender,
            _node: node,
        })
    }

    /// Publishes `bytes`; returns how many subscribers it reached (0 until the connection
    /// to the auctioneer is up: iceoryx2 keeps no history).
    pub fn send(&mut self, bytes: &[u8]) -> Result<usize, TransportError> {
        self.sender.send(
            bytes.len(),
            &mut |buf| buf.copy_from_slice(bytes),
            &Wake::All,
            false,
        )
    }
}

/// Directories where iceoryx2 keeps a run's files: /dev/shm and its root directory tree,
/// each node's own directory (`nodes/<node id>/`) included.
fn resource_dirs() -> Vec<PathBuf> {
    let mut dirs = vec![PathBuf::from("/dev/shm")];
    if let Ok(root) = root_dir() {
        let subdirs = |d: &std::path::Path| -> Vec<PathBuf> {
            std::fs::read_dir(d).map_or(Vec::new(), |entries| {
                entries
                    .flatten()
                    .map(|e| e.path())
                    .filter(|p| p.is_dir() && !p.is_symlink())
                    .collect()
            })
        };
        for sub in subdirs(&root) {
            dirs.extend(subdirs(&sub));
            dirs.push(sub);
        }
        dirs.push(root);
    }
    dirs
}

/// The run a file of this user belongs to, from its name.
fn run_of(file_name: &str, user_prefix: &str) -> Option<u64> {
    let rest = file_name.strip_prefix(user_prefix)?;
    if rest.len() > 17 && rest.as_bytes()[16] == b'_' {
        u64::from_str_radix(&rest[..16], 16).ok()
    } else {
        None
    }
}

fn user_prefix() -> String {
    format!("rata{}_", runtime::uid())
}

/// Run ids of this user that have files in shared memory or under iceoryx2's root.
pub fn runs_on_disk() -> Vec<u64> {
    let prefix = user_prefix();
    let mut runs: Vec<u64> = resource_dirs()
        .iter()
        .filter_map(|d| std::fs::read_dir(d).ok())
        .flat_map(|entries| entries.flatten())
        .filter_map(|e| run_of(&e.file_name().to_string_lossy(), &prefix))
        .collect();
    runs.sort_unstable();
    runs.dedup();
    runs
}

/// Nodes of `run`: (alive, dead ones cleaned up).
fn clean_dead_nodes(run: u64) -> (usize, usize) {
    let Ok(cfg) = config(run) else {
        return (0, 0);
    };
    let (mut alive, mut dead) = (0, Vec::new());
    let _ = Node::<Ipc>::list(&cfg, |state| {
        match state {
            NodeState::Dead(view) => dead.push(view),
            _ => alive += 1,
        }
        CallbackProgression::Continue
    });
    let cleaned = dead
        .into_iter()
        .filter(|v| v.clone().try_remove_stale_resources().is_ok())
        .count();
    (alive, cleaned)
}

/// The nodes of `run` still alive (its dead ones are left as they are: their files go
/// with the run's). Releasing a dead node's resources one by one costs tens of
/// milliseconds each, seconds for a mission that killed hundreds of robots.
fn live_nodes(run: u64) -> usize {
    let Ok(cfg) = config(run) else {
        return 0;
    };
    let mut alive = 0;
    let _ = Node::<Ipc>::list(&cfg, |state| {
        alive += usize::from(!matches!(state, NodeState::Dead(_)));
        CallbackProgression::Continue
    });
    alive
}

/// Removes the files of `run` from shared memory and iceoryx2's root; returns how many.
/// Only for a run known dead (its lock taken) or never started (no lock and no live node).
fn remove_files_of(run: u64) -> usize {
    let prefix = user_prefix();
    let mut removed = 0;
    for dir in resource_dirs() {
        let Ok(entries) = std::fs::read_dir(&dir) else {
            continue;
        };
        let before = removed;
        for e in entries.flatten() {
            // Files and the event sockets iceoryx2 binds (a killed process leaves its own);
            // never a directory.
            let is_dir = e.file_type().is_ok_and(|t| t.is_dir());
            if run_of(&e.file_name().to_string_lossy(), &prefix) == Some(run)
                && !is_dir
                && std::fs::remove_file(e.path()).is_ok()
            {
                removed += 1;
            }
        }
        // A node's directory goes with its last file of this run (iceoryx2 leaves it when a
        // node's creation fails part-way, as when /dev/shm is full); never an empty one
        // that held none: another run's node may have made it an instant ago and not yet
        // written its first file.
        let nodes = dir.parent().and_then(|p| p.file_name()) == Some("nodes".as_ref());
        if nodes && removed > before {
            let _ = std::fs::remove_dir(&dir);
        }
    }
    removed
}

/// Waits up to `patience` for the run's other nodes to end (robots started by hand exit
/// when dismissed), then removes its files; returns whether it could. The run's own
/// auctioneer calls this, holding the run's lock.
pub fn remove_run_files_when_alone(run: u64, patience: Duration) -> bool {
    let deadline = Instant::now() + patience;
    loop {
        // The caller's own node may still be listed while it goes: count only others.
        if live_nodes(run) == 0 {
            remove_files_of(run);
            return true;
        }
        if Instant::now() >= deadline {
            return false;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// A robot that could not join removes what it made, unless the run is there after all.
pub fn remove_files_of_absent_run(run: u64) {
    if !runtime::has_lock(run) && clean_dead_nodes(run).0 == 0 {
        remove_files_of(run);
    }
}

/// Removes the segments of `run` that their creator left half-made: empty, not yet readable
/// (iceoryx2 makes a segment readable only once it is initialized), and older than
/// `older_than`. A process killed or frozen between creating a segment and sizing it leaves
/// such a file, and iceoryx2 0.10 retries opening an empty segment forever (its wait has no
/// timeout for that case): whoever opens it next (the auctioneer connecting to a killed
/// robot's port, a cleanup of the dead run) hangs until the file is gone. Creation takes
/// microseconds, so a file that old is stuck. Returns how many went.
pub fn remove_stuck_segments(run: u64, older_than: Duration) -> usize {
    use std::os::unix::fs::MetadataExt;
    let prefix = run_prefix(run);
    let Ok(entries) = std::fs::read_dir("/dev/shm") else {
        return 0;
    };
    let now = std::time::SystemTime::now();
    let mut removed = 0;
    for e in entries.flatten() {
        if !e.file_name().to_string_lossy().starts_with(&prefix) {
            continue;
        }
        let Ok(meta) = e.metadata() else { continue };
        let age = meta
            .modified()
            .ok()
            .and_then(|t| now.duration_since(t).ok())
            .unwrap_or(Duration::ZERO);
        let readable = meta.mode() & 0o400 != 0;
        if meta.is_file()
            && meta.len() == 0
            && !readable
            && age >= older_than
            && std::fs::remove_file(e.path()).is_ok()
        {
            removed += 1;
        }
    }
    removed
}

/// Unsticks a process's own iceoryx2 calls: while it lives, and whenever `heartbeat` (the
/// milliseconds of `epoch` at the caller's last step) is more than a second old, removes
/// the run's stuck segments (see `remove_stuck_segments`). A healthy driver steps at least
/// every 25 ms, so this costs nothing then.
pub struct Unsticker {
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
    heartbeat: std::sync::Arc<std::sync::atomic::AtomicU64>,
    epoch: Instant,
}

/// How long a driver may go without a step before its run's stuck segments are looked for.
const STALL: Duration = Duration::from_secs(1);

impl Unsticker {
    /// Starts watching run `run`'s segments on a thread of its own.
    pub fn start(run: u64) -> Self {
        use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
        let stop = std::sync::Arc::new(AtomicBool::new(false));
        let heartbeat = std::sync::Arc::new(AtomicU64::new(0));
        let epoch = Instant::now();
        let thread = {
            let (stop, heartbeat) = (stop.clone(), heartbeat.clone());
            std::thread::Builder::new()
                .name("unsticker".into())
                .stack_size(64 << 10)
                .spawn(move || {
                    while !stop.load(Ordering::Relaxed) {
                        std::thread::sleep(Duration::from_millis(250));
                        let last = Duration::from_millis(heartbeat.load(Ordering::Relaxed));
                        if epoch.elapsed().saturating_sub(last) > STALL {
                            remove_stuck_segments(run, STALL);
                        }
                    }
                })
                .ok()
        };
        Unsticker {
            stop,
            thread,
            heartbeat,
            epoch,
        }
    }

    /// What the driver beats at each step.
    pub fn heartbeat(&self) -> Heartbeat {
        Heartbeat {
            at: self.heartbeat.clone(),
            epoch: self.epoch,
        }
    }
}

/// A driver's steps, as an `Unsticker` watches them.
#[derive(Clone)]
pub struct Heartbeat {
    at: std::sync::Arc<std::sync::atomic::AtomicU64>,
    epoch: Instant,
}

impl Heartbeat {
    /// The driver took a step.
    pub fn beat(&self) {
        let ms = self.epoch.elapsed().as_millis() as u64;
        self.at.store(ms, std::sync::atomic::Ordering::Relaxed);
    }
}

impl Drop for Unsticker {
    fn drop(&mut self) {
        self.stop.store(true, std::sync::atomic::Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// What a cleanup removed.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Cleaned {
    /// Dead runs (auctioneer gone) whose files went.
    pub runs: usize,
    /// Dead nodes (killed robots or auctioneers) whose resources iceoryx2 released.
    pub dead_nodes: usize,
    /// Files of dead runs removed.
    pub files: usize,
}

/// Removes what dead runs of this user left: runs whose lock is free, and files of runs
/// with no lock and no live node (a robot started by hand for a run that never came).
/// Live runs, and runs starting right now, keep everything.
pub fn cleanup_stale() -> Cleaned {
    quiet_logs();
    let mut cleaned = Cleaned::default();
    for dead in runtime::dead_runs() {
        // Nothing of a dead run is being made: whatever is half-made is stuck.
        remove_stuck_segments(dead.run, Duration::ZERO);
        cleaned.dead_nodes += clean_dead_nodes(dead.run).1;
        cleaned.files += remove_files_of(dead.run);
        cleaned.files += dead.finish();
        cleaned.runs += 1;
    }
    for run in runs_on_disk() {
        if runtime::has_lock(run) {
            continue;
        }
        remove_stuck_segments(run, STALL);
        let (alive, dead) = clean_dead_nodes(run);
        cleaned.dead_nodes += dead;
        if alive == 0 {
            let files = remove_files_of(run);
            cleaned.files += files;
            cleaned.runs += usize::from(files > 0);
        }
    }
    cleaned
}

#[cfg(test)]
mod stuck_tests {
    use super::*;
    use std::os::unix::fs::PermissionsExt;

    fn make(run: u64, name: &str, bytes: &[u8], mode: u32, age_s: u64) -> PathBuf {
        let path = PathBuf::from(format!("/dev/shm/{}{name}", run_prefix(run)));
        std::fs::write(&path, bytes).unwrap();
        std::fs::set_permissions(&path, std::fs::Permissions::from_mode(mode)).unwrap();
        let then = std::time::SystemTime::now() - Duration::from_secs(age_s);
        let f = std::fs::OpenOptions::new().write(true).open(&path);
        // Root opens a 0200 file for writing either way; set its age through the handle.
        if let Ok(f) = f {
            f.set_modified(then).unwrap();
        }
        path
    }

    #[test]
    fn only_empty_unreadable_segments_past_their_age_are_stuck() {
        let run = 0x5eed_0000_0000_0000 | u64::from(std::process::id());
        let stuck = make(run, "a.connection", b"", 0o200, 10);
        let young = make(run, "b.connection", b"", 0o200, 0);
        let ready = make(run, "c.connection", b"", 0o600, 10);
        let sized = make(run, "d.data", b"x", 0o200, 10);
        assert_eq!(remove_stuck_segments(run, Duration::from_secs(5)), 1);
        assert!(!stuck.exists());
        assert!(young.exists() && ready.exists() && sized.exists());
        // A dead run's are all stuck, however young.
        assert_eq!(remove_stuck_segments(run, Duration::ZERO), 1);
        assert!(!young.exists());
        for p in [ready, sized] {
            std::fs::remove_file(p).unwrap();
        }
    }
}
