//! iceoryx2 transport: shared memory between processes. Per concern one publish-subscribe
//! service of bincode-encoded byte slices, and event services to wake their readers:
//!
//! - `rata/<run>/auctioneer/announcements`: auctioneer to robots, with one wake-up event per
//!   robot (`rata/<run>/robots/<id>/wake`), so a round wakes only the robots asked to bid
//!   (a wake-up costs about 20 us per woken process here; the others see the round when
//!   they next look);
//! - `rata/<run>/robots/reports` (+ `.../reports-ready`): robots to the auctioneer.
//!
//! The configuration is built in code (iceoryx2 would otherwise read `config/iceoryx2.toml`
//! from whatever directory a process starts in), with a file prefix per run so two swarms
//! never share a file, and dead-node scans off (they make start-up quadratic in the robots):
//! the auctioneer cleans up after dead robots itself, and `cleanup_stale` after dead runs.

use super::{Link, TransportError};
use crate::protocol::messages::Wake;
use iceoryx2::config::Config;
use iceoryx2::node::NodeState;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use std::time::Duration;

/// Every rata file in shared memory starts with this, then the run id in hex and `_`.
pub const FILE_PREFIX: &str = "rata_";
/// Spare ports beyond the robots, for observers and tools on a run's services.
pub const SPARE_PORTS: usize = 8;
/// Samples a subscriber may hold per publisher before the oldest is overwritten.
const BUFFER: usize = 16;
/// Shortest wait handed to iceoryx2.
const MIN_WAIT: Duration = Duration::from_millis(1);
/// Initial slice size; larger messages make the publisher reallocate (power of two).
const INITIAL_SLICE: usize = 4096;

type Ipc = ipc::Service;

fn fail(what: &str) -> impl Fn(&dyn std::fmt::Debug) -> TransportError + '_ {
    move |e| TransportError(format!("iceoryx2: {what}: {e:?}"))
}

pub fn run_prefix(run: u64) -> String {
    format!("{FILE_PREFIX}{run:016x}_")
}

/// Where iceoryx2 keeps its node and service files: a tmpfs when there is one. Its default,
/// /tmp/iceoryx2, is on disk on machines like this one, and a 200-robot run creates and
/// removes about a thousand files there.
pub const ROOT: &str = "/dev/shm/rata-iceoryx2/";

/// The configuration every process of run `run` uses.
pub fn config(run: u64) -> Config {
    let mut c = Config::default();
    if std::path::Path::new("/dev/shm").is_dir() {
        c.global
            .set_root_path(&Path::new(ROOT.as_bytes()).expect("a valid root path"));
    }
    c.global.prefix = FileName::new(run_prefix(run).as_bytes()).expect("a valid file-name prefix");
    c.global.node.cleanup_dead_nodes_on_creation = false;
    c.global.node.cleanup_dead_nodes_on_destruction = false;
    c.global.service.cleanup_dead_nodes_on_open = false;
    c
}

fn quiet_logs() {
    iceoryx2::prelude::set_log_level_from_env_or(LogLevel::Error);
}

pub struct ServiceNames {
    pub announcements: String,
    pub reports: String,
    pub reports_ready: String,
    base: String,
}

impl ServiceNames {
    /// The event that wakes robot `id`.
    pub fn wake(&self, id: u32) -> String {
        format!("{}/robots/{id}/wake", self.base)
    }
}

pub fn service_names(run: u64) -> ServiceNames {
    let base = format!("rata/{run:016x}");
    ServiceNames {
        announcements: format!("{base}/auctioneer/announcements"),
        reports: format!("{base}/robots/reports"),
        reports_ready: format!("{base}/robots/reports-ready"),
        base,
    }
}

fn service_name(s: &str) -> Result<ServiceName, TransportError> {
    ServiceName::new(s).map_err(|e| fail("service name")(&e))
}

fn node(run: u64, name: &str) -> Result<Node<Ipc>, TransportError> {
    quiet_logs();
    let name = NodeName::new(name).map_err(|e| fail("node name")(&e))?;
    NodeBuilder::new()
        .name(&name)
        .config(&config(run))
        // We handle SIGINT/SIGTERM ourselves; iceoryx2's handlers would swallow them.
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<Ipc>()
        .map_err(|e| fail("create node")(&e))
}

/// A sending side: publisher plus the notifiers that wake the readers.
struct Sender {
    publisher: Publisher<Ipc, [u8], ()>,
    notifiers: Vec<Notifier<Ipc>>,
}

/// A receiving side: subscriber plus the listener it is woken by.
struct Receiver {
    subscriber: Subscriber<Ipc, [u8], ()>,
    listener: Listener<Ipc>,
}

impl Sender {
    /// Publishes one message and wakes whom `wake` names; returns how many subscribers the
    /// message reached.
    fn send(
        &mut self,
        len: usize,
        write: &mut dyn FnMut(&mut [u8]),
        wake: &Wake,
    ) -> Result<usize, TransportError> {
        let mut sample = self
            .publisher
            .loan_slice(len)
            .map_err(|e| fail("loan")(&e))?;
        write(sample.payload_mut());
        let reached = sample.send().map_err(|e| fail("send")(&e))?;
        let notify = |n: &Notifier<Ipc>| n.notify().map(|_| ()).map_err(|e| fail("notify")(&e));
        match wake {
            Wake::All => self.notifiers.iter().try_for_each(notify)?,
            Wake::Only(ids) => ids
                .iter()
                .filter_map(|&i| self.notifiers.get(i as usize))
                .try_for_each(notify)?,
        }
        Ok(reached)
    }
}

impl Receiver {
    fn drain(&mut self, on_message: &mut dyn FnMut(&[u8])) -> Result<(), TransportError> {
        self.listener
            .try_wait(|_| {})
            .map_err(|e| fail("listen")(&e))?;
        while let Some(sample) = self.subscriber.receive().map_err(|e| fail("receive")(&e))? {
            on_message(sample.payload());
        }
        Ok(())
    }

    fn wait(&mut self, timeout: Duration) -> Result<(), TransportError> {
        if self
            .subscriber
            .has_samples()
            .map_err(|e| fail("peek")(&e))?
        {
            return Ok(());
        }
        // iceoryx2 waits with SO_RCVTIMEO, where a zero timeout means "forever": never pass
        // one that rounds to zero (a deadline that just passed would hang the process).
        self.listener
            .timed_wait(|_| {}, timeout.max(MIN_WAIT))
            .map_err(|e| fail("wait")(&e))?;
        Ok(())
    }
}

/// Limits sized for `robots` robots, with room to spare.
fn ports(robots: usize) -> usize {
    robots + SPARE_PORTS
}

/// Creates a publish-subscribe service of byte slices: no history (a ready handshake
/// replaces it), and a slow reader loses its oldest samples rather than blocking the writer.
fn byte_service(
    node: &Node<Ipc>,
    name: &str,
    publishers: usize,
    subscribers: usize,
    nodes: usize,
) -> Result<
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<Ipc, [u8], ()>,
    TransportError,
> {
    node.service_builder(&service_name(name)?)
        .publish_subscribe::<[u8]>()
        .max_publishers(publishers)
        .max_subscribers(subscribers)
        .max_nodes(nodes)
        .subscriber_max_buffer_size(BUFFER)
        .history_size(0)
        .enable_safe_overflow(true)
        .create()
        .map_err(|e| fail(&format!("create {name}"))(&e))
}

/// One side of a run: what it sends on, what it receives from, and its node (which must
/// outlive both).
pub struct Endpoint {
    out: Sender,
    inbox: Receiver,
    node: Node<Ipc>,
}

/// The auctioneer's side: announcements out, reports in.
pub type AuctioneerLink = Endpoint;
/// A robot's side: reports out, announcements in.
pub type RobotLink = Endpoint;

impl Endpoint {
    /// Creates the run's services (they must not exist yet) for `robots` robots.
    pub fn create(run: u64, robots: usize) -> Result<Self, TransportError> {
        let node = node(run, "auctioneer")?;
        let names = service_names(run);
        let n = ports(robots);
        // One auctioneer speaks to n robots; n robots speak to one auctioneer.
        let announcements = byte_service(&node, &names.announcements, SPARE_PORTS, n, n + 1)?;
        let reports = byte_service(&node, &names.reports, n, SPARE_PORTS, n + 1)?;
        let reports_ready = node
            .service_builder(&service_name(&names.reports_ready)?)
            .event()
            .max_notifiers(n)
            .max_listeners(SPARE_PORTS)
            .max_nodes(n + 1)
            .create()
            .map_err(|e| fail("create reports-ready")(&e))?;
        let broadcast = Sender {
            publisher: announcements
                .publisher_builder()
                .initial_max_slice_len(INITIAL_SLICE)
                .allocation_strategy(AllocationStrategy::PowerOfTwo)
                .create()
                .map_err(|e| fail("announcements publisher")(&e))?,
            notifiers: (0..robots as u32)
                .map(|id| {
                    let wake = node
                        .service_builder(&service_name(&names.wake(id))?)
                        .event()
                        .max_notifiers(SPARE_PORTS)
                        .max_listeners(SPARE_PORTS)
                        .max_nodes(SPARE_PORTS + 2)
                        .create()
                        .map_err(|e| fail("create wake")(&e))?;
                    wake.notifier_builder()
                        .create()
                        .map_err(|e| fail("wake notifier")(&e))
                })
                .collect::<Result<_, _>>()?,
        };
        let inbox = Receiver {
            subscriber: reports
                .subscriber_builder()
                .create()
                .map_err(|e| fail("reports subscriber")(&e))?,
            listener: reports_ready
                .listener_builder()
                .create()
                .map_err(|e| fail("reports listener")(&e))?,
        };
        Ok(Endpoint {
            out: broadcast,
            inbox,
            node,
        })
    }

    /// Removes what dead robots of this run left (they were killed, or crashed).
    pub fn cleanup_dead_robots(&self) -> usize {
        let state = self.node.try_cleanup_dead_nodes();
        state.cleanups as usize
    }
}

impl Link for Endpoint {
    fn send(
        &mut self,
        len: usize,
        write: &mut dyn FnMut(&mut [u8]),
        wake: &Wake,
    ) -> Result<(), TransportError> {
        self.out.send(len, write, wake).map(|_| ())
    }
    fn drain(&mut self, on_message: &mut dyn FnMut(&[u8])) -> Result<(), TransportError> {
        self.inbox.drain(on_message)
    }
    fn wait(&mut self, timeout: Duration) -> Result<(), TransportError> {
        self.inbox.wait(timeout)
    }
}

/// A publisher on the run's robot reports, with the notifier that wakes the auctioneer.
fn reports_sender(node: &Node<Ipc>, names: &ServiceNames) -> Result<Sender, TransportError> {
    let reports = node
        .service_builder(&service_name(&names.reports)?)
        .publish_subscribe::<[u8]>()
        .open()
        .map_err(|e| fail("open reports")(&e))?;
    let ready = node
        .service_builder(&service_name(&names.reports_ready)?)
        .event()
        .open()
        .map_err(|e| fail("open reports-ready")(&e))?;
    Ok(Sender {
        publisher: reports
            .publisher_builder()
            .initial_max_slice_len(1024)
            .allocation_strategy(AllocationStrategy::PowerOfTwo)
            .create()
            .map_err(|e| fail("reports publisher")(&e))?,
        notifiers: vec![
            ready
                .notifier_builder()
                .create()
                .map_err(|e| fail("reports notifier")(&e))?,
        ],
    })
}

impl Endpoint {
    /// Opens the run's services as robot `robot` (they must exist: the auctioneer made them).
    pub fn open(run: u64, robot: u32) -> Result<Self, TransportError> {
        let node = node(run, &format!("robot-{robot}"))?;
        let names = service_names(run);
        let announcements = node
            .service_builder(&service_name(&names.announcements)?)
            .publish_subscribe::<[u8]>()
            .open()
            .map_err(|e| fail("open announcements")(&e))?;
        let wake = node
            .service_builder(&service_name(&names.wake(robot))?)
            .event()
            .open()
            .map_err(|e| fail("open wake")(&e))?;
        // Listen before speaking: announcements sent before we subscribe are lost.
        let announcements = Receiver {
            subscriber: announcements
                .subscriber_builder()
                .create()
                .map_err(|e| fail("announcements subscriber")(&e))?,
            listener: wake
                .listener_builder()
                .create()
                .map_err(|e| fail("wake listener")(&e))?,
        };
        let reports = reports_sender(&node, &names)?;
        Ok(Endpoint {
            out: reports,
            inbox: announcements,
            node,
        })
    }
}

/// A publisher into a run's robot reports, as a foreign or faulty robot would be: for tools
/// and tests that put arbitrary bytes on the wire.
pub struct ReportInjector {
    sender: Sender,
    _node: Node<Ipc>,
}

impl ReportInjector {
    pub fn open(run: u64) -> Result<Self, TransportError> {
        let node = node(run, "injector")?;
        let sender = reports_sender(&node, &service_names(run))?;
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
        )
    }
}

/// Directories where iceoryx2 keeps a run's files: /dev/shm and its root directory tree.
fn resource_dirs() -> Vec<std::path::PathBuf> {
    let root = std::path::PathBuf::from(config(0).global.root_path().to_string());
    let mut dirs = vec![std::path::PathBuf::from("/dev/shm"), root.clone()];
    if let Ok(entries) = std::fs::read_dir(&root) {
        dirs.extend(entries.flatten().map(|e| e.path()).filter(|p| p.is_dir()));
    }
    dirs
}

/// The run a file belongs to, from its name.
fn run_of(file_name: &str) -> Option<u64> {
    let rest = file_name.strip_prefix(FILE_PREFIX)?;
    if rest.len() > 17 && rest.as_bytes()[16] == b'_' {
        u64::from_str_radix(&rest[..16], 16).ok()
    } else {
        None
    }
}

/// Run ids that have files in shared memory or under iceoryx2's root directory.
pub fn runs_on_disk() -> Vec<u64> {
    let mut runs: Vec<u64> = resource_dirs()
        .iter()
        .filter_map(|d| std::fs::read_dir(d).ok())
        .flat_map(|entries| entries.flatten())
        .filter_map(|e| run_of(&e.file_name().to_string_lossy()))
        .collect();
    runs.sort_unstable();
    runs.dedup();
    runs
}

/// Nodes of `run`: (alive, dead ones cleaned up).
fn clean_dead_nodes(run: u64) -> (usize, usize) {
    let cfg = config(run);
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

/// Removes the files iceoryx2 keeps per prefix (its global management segment), once no
/// node of the run is alive: with a prefix per run they would otherwise pile up.
pub fn remove_run_files(run: u64) -> usize {
    if clean_dead_nodes(run).0 > 0 {
        return 0;
    }
    let mut removed = 0;
    for dir in resource_dirs() {
        let Ok(entries) = std::fs::read_dir(&dir) else {
            continue;
        };
        for e in entries.flatten() {
            if run_of(&e.file_name().to_string_lossy()) == Some(run)
                && e.path().is_file()
                && std::fs::remove_file(e.path()).is_ok()
            {
                removed += 1;
            }
        }
    }
    removed
}

/// Waits up to `patience` for the run's other nodes to end (robots started by hand exit
/// when dismissed), then removes its files; returns whether it could.
pub fn remove_run_files_when_alone(run: u64, patience: Duration) -> bool {
    let deadline = std::time::Instant::now() + patience;
    loop {
        if clean_dead_nodes(run).0 == 0 {
            remove_run_files(run);
            return true;
        }
        if std::time::Instant::now() >= deadline {
            return false;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Removes what dead nodes of every rata run left (killed runs or robots), and the files of
/// runs with no node alive; returns how many dead nodes were cleaned. Alive runs keep all.
pub fn cleanup_stale() -> usize {
    quiet_logs();
    let mut cleaned = 0;
    for run in runs_on_disk() {
        let (alive, dead) = clean_dead_nodes(run);
        cleaned += dead;
        if alive == 0 {
            remove_run_files(run);
        }
    }
    cleaned
}
