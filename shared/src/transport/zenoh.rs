//! Zenoh: the auction across hosts (feature `zenoh`). The same frames as over iceoryx2, on
//! three key expressions per run:
//!
//! - `rata/<run>/to/<robot>`: what the auctioneer sends a robot. Each robot subscribes to
//!   its own key; a message for all goes to `rata/<run>/to/*`, one for some robots (a
//!   round: its bidders) to each of theirs, so a round reaches and wakes only its bidders;
//! - `rata/<run>/reports/<robot>`: each robot's reports (the auctioneer subscribes to all);
//! - `rata/<run>/alive/<auctioneer|robot>`: liveliness tokens, so each side learns at once
//!   (a closed TCP connection: 1-3 ms; a cut link: after the lease, 4 s here) that the
//!   other is gone;
//! - `rata/<run>/trace/<robot>`: a traced robot's records, handed over once at its end
//!   (a robot on another host has no file the auctioneer can read).
//!
//! The auctioneer is a zenoh router listening on one endpoint; robots are clients
//! connecting to it (no mesh among robots), multicast and gossip scouting off. A zenoh
//! JSON5 file, if given, is the starting configuration (TLS, authentication, routers);
//! the mode and the endpoint are then set from the flags.

use super::{Link, TransportError};
use rata_proto::protocol::messages::Wake;
use std::collections::VecDeque;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use zenoh::handlers::{FifoChannel, FifoChannelHandler};
use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::qos::CongestionControl;
use zenoh::sample::{Sample, SampleKind};
use zenoh::{Config, Session, Wait};

/// Where a side listens or connects, and the zenoh configuration it starts from.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Endpoint {
    /// A zenoh locator, e.g. `tcp/127.0.0.1:7447`.
    pub locator: String,
    /// A zenoh configuration file to start from (`--zenoh-config`).
    pub config_file: Option<PathBuf>,
}

/// Samples a subscriber may hold before zenoh's receive thread waits for us.
const QUEUE: usize = 1 << 16;
/// How soon a link that stopped answering is declared dead (zenoh's lease; a closed
/// connection, as after a SIGKILL, is noticed at once). 1 s dropped 38 live robots of 1000
/// on two cores, whose keep-alives were late behind the others' work.
const LEASE_MS: u64 = 4000;

/// A zenoh error, kept as the source of a transport error saying what failed.
pub(crate) fn err(what: &str, e: impl Into<super::BoxError>) -> TransportError {
    TransportError::Zenoh {
        what: what.into(),
        source: e.into(),
    }
}

pub(crate) fn key(run: u64, rest: &str) -> String {
    format!("rata/{run:016x}/{rest}")
}

pub(crate) fn config(
    endpoint: &Endpoint,
    mode: &str,
    listen: bool,
) -> Result<Config, TransportError> {
    let mut c = match &endpoint.config_file {
        Some(path) => Config::from_file(path)
            .map_err(|e| err(&format!("--zenoh-config {}", path.display()), e))?,
        None => {
            let mut c = Config::default();
            for (k, v) in [
                ("scouting/multicast/enabled", "false"),
                ("scouting/gossip/enabled", "false"),
            ] {
                c.insert_json5(k, v).map_err(|e| err(k, e))?;
            }
            c
        }
    };
    let locators = serde_json::to_string(&[&endpoint.locator]).expect("JSON of a string");
    let endpoints = if listen {
        "listen/endpoints"
    } else {
        "connect/endpoints"
    };
    for (k, v) in [
        ("mode", format!("{mode:?}")),
        (endpoints, locators),
        ("transport/link/tx/lease", LEASE_MS.to_string()),
    ] {
        c.insert_json5(k, &v)
            .map_err(|e| err(&format!("{k} = {v}"), e))?;
    }
    Ok(c)
}

pub(crate) fn open(c: Config, endpoint: &Endpoint) -> Result<Session, TransportError> {
    zenoh::open(c)
        .wait()
        .map_err(|e| err(&format!("open a session at {}", endpoint.locator), e))
}

/// The payload of a sample as bytes.
pub(crate) fn bytes(sample: &Sample) -> Vec<u8> {
    sample.payload().to_bytes().into_owned()
}

/// Samples held between `wait` (which receives one to learn that something came) and
/// the next `drain`.
pub(crate) struct Inbox {
    subscriber: Subscriber<FifoChannelHandler<Sample>>,
    held: VecDeque<Sample>,
}

impl Inbox {
    pub(crate) fn new(subscriber: Subscriber<FifoChannelHandler<Sample>>) -> Self {
        Inbox {
            subscriber,
            held: VecDeque::new(),
        }
    }

    /// The next sample come, the held one first, without blocking.
    pub(crate) fn next(&mut self) -> Result<Option<Sample>, TransportError> {
        match self.held.pop_front() {
            Some(s) => Ok(Some(s)),
            None => self.subscriber.try_recv().map_err(|e| err("receive", e)),
        }
    }

    fn drain(&mut self, on_message: &mut dyn FnMut(&[u8])) -> Result<(), TransportError> {
        while let Some(s) = self.next()? {
            on_message(&bytes(&s));
        }
        Ok(())
    }

    pub(crate) fn wait(&mut self, timeout: Duration) -> Result<(), TransportError> {
        if !self.held.is_empty() || timeout.is_zero() {
            return Ok(());
        }
        let got = self.subscriber.recv_timeout(timeout);
        if let Some(s) = got.map_err(|e| err("receive", e))? {
            self.held.push_back(s);
        }
        Ok(())
    }
}

/// The robot a sample's key names after `prefix` (`.../alive/robot/17`), if it is one of
/// the run's `robots`.
fn robot_under(s: &Sample, prefix: &str, robots: usize) -> Option<u32> {
    let id: u32 = s.key_expr().as_str().strip_prefix(prefix)?.parse().ok()?;
    ((id as usize) < robots).then_some(id)
}

fn publish(
    publisher: &Publisher<'static>,
    len: usize,
    write: &mut dyn FnMut(&mut [u8]),
) -> Result<(), TransportError> {
    let mut buf = vec![0u8; len];
    write(&mut buf);
    publisher.put(buf).wait().map_err(|e| err("publish", e))
}

pub(crate) fn declare_publisher(
    session: &Session,
    key: String,
) -> Result<Publisher<'static>, TransportError> {
    session
        .declare_publisher(key)
        .congestion_control(CongestionControl::Block)
        .express(true)
        .wait()
        .map_err(|e| err("declare a publisher", e))
}

pub(crate) fn declare_subscriber(
    session: &Session,
    key: String,
) -> Result<Subscriber<FifoChannelHandler<Sample>>, TransportError> {
    session
        .declare_subscriber(key)
        .with(FifoChannel::new(QUEUE))
        .wait()
        .map_err(|e| err("declare a subscriber", e))
}

/// A client's session at `endpoint`, tried again every `pause` until `deadline`.
pub(crate) fn open_client(
    endpoint: &Endpoint,
    deadline: Instant,
    pause: Duration,
) -> Result<Session, TransportError> {
    loop {
        match open(config(endpoint, "client", false)?, endpoint) {
            Ok(s) => return Ok(s),
            Err(e) if Instant::now() >= deadline => return Err(e),
            Err(_) => std::thread::sleep(pause),
        }
    }
}

/// Watches run `run`'s auctioneer's liveliness, once it is seen alive (before `deadline`,
/// `timeout` after the start): the subscriber that will tell when it goes.
pub(crate) fn await_auctioneer(
    session: &Session,
    run: u64,
    endpoint: &Endpoint,
    (deadline, timeout): (Instant, Duration),
) -> Result<Subscriber<FifoChannelHandler<Sample>>, TransportError> {
    let auctioneer = session
        .liveliness()
        .declare_subscriber(key(run, "alive/auctioneer"))
        .history(true)
        .with(FifoChannel::new(16))
        .wait()
        .map_err(|e| err("declare the auctioneer's liveliness subscriber", e))?;
    loop {
        let left = deadline.saturating_duration_since(Instant::now());
        match (auctioneer.recv_timeout(left)).map_err(|e| err("receive", e))? {
            Some(s) if s.kind() == SampleKind::Put => return Ok(auctioneer),
            Some(_) => continue,
            None => {
                return Err(TransportError::NoAuctioneer {
                    transport: "zenoh",
                    run,
                    at: endpoint.locator.clone(),
                    seconds: timeout.as_secs_f64(),
                });
            }
        }
    }
}

/// The auctioneer's side: a router on its endpoint.
pub struct AuctioneerLink {
    run: u64,
    /// To every robot (`to/*`), and to each robot asked so far (declared on first use).
    to_all: Publisher<'static>,
    to_robot: std::collections::HashMap<u32, Publisher<'static>>,
    reports: Inbox,
    _alive: LivelinessToken,
    _robots: Subscriber<()>,
    /// Robots whose liveliness token went away, for the driver to drop.
    lost: Arc<Mutex<Vec<u32>>>,
    _traces: Subscriber<()>,
    /// Traces robots handed over, by robot (sealed; opened by the trace's merge).
    traces: Arc<Mutex<std::collections::HashMap<u32, Vec<u8>>>>,
    session: Session,
}

impl AuctioneerLink {
    /// The auctioneer's side of run `run` for `robots` robots: a router listening at
    /// `endpoint`, watching the robots' liveliness.
    pub fn listen(run: u64, robots: usize, endpoint: &Endpoint) -> Result<Self, TransportError> {
        let session = open(config(endpoint, "router", true)?, endpoint)?;
        let to_all = declare_publisher(&session, key(run, "to/*"))?;
        let reports = Inbox::new(declare_subscriber(&session, key(run, "reports/*"))?);
        let lost = Arc::new(Mutex::new(Vec::new()));
        let sink = lost.clone();
        let prefix = key(run, "alive/robot/");
        let robots_sub = session
            .liveliness()
            .declare_subscriber(key(run, "alive/robot/*"))
            .callback(move |s: Sample| {
                if let (SampleKind::Delete, Some(id)) = (s.kind(), robot_under(&s, &prefix, robots))
                {
                    sink.lock().expect("not poisoned").push(id);
                }
            })
            .wait()
            .map_err(|e| err("declare the robots' liveliness subscriber", e))?;
        let alive = session
            .liveliness()
            .declare_token(key(run, "alive/auctioneer"))
            .wait()
            .map_err(|e| err("declare the auctioneer's liveliness token", e))?;
        let traces = Arc::new(Mutex::new(std::collections::HashMap::new()));
        let (store, prefix) = (traces.clone(), key(run, "trace/"));
        let traces_sub = session
            .declare_subscriber(key(run, "trace/*"))
            .callback(move |s: Sample| {
                if let Some(id) = robot_under(&s, &prefix, robots) {
                    store.lock().expect("not poisoned").insert(id, bytes(&s));
                }
            })
            .wait()
            .map_err(|e| err("declare the traces' subscriber", e))?;
        Ok(AuctioneerLink {
            run,
            to_all,
            to_robot: std::collections::HashMap::new(),
            reports,
            _alive: alive,
            _robots: robots_sub,
            lost,
            _traces: traces_sub,
            traces,
            session,
        })
    }

    /// The traces robots have handed over so far (sealed), by robot.
    pub fn handed_traces(&self) -> Arc<Mutex<std::collections::HashMap<u32, Vec<u8>>>> {
        self.traces.clone()
    }

    /// Where robots whose session ended are reported (taken by the driver).
    pub fn lost_robots(&self) -> Arc<Mutex<Vec<u32>>> {
        self.lost.clone()
    }
}

impl Link for AuctioneerLink {
    fn send(
        &mut self,
        len: usize,
        write: &mut dyn FnMut(&mut [u8]),
        wake: &Wake,
        _bulk: bool,
    ) -> Result<(), TransportError> {
        let ids = match wake {
            Wake::All => return publish(&self.to_all, len, write),
            Wake::Only(ids) => ids,
        };
        let mut buf = vec![0u8; len];
        write(&mut buf);
        for &id in ids {
            let publisher = match self.to_robot.entry(id) {
                std::collections::hash_map::Entry::Occupied(e) => e.into_mut(),
                std::collections::hash_map::Entry::Vacant(e) => {
                    let k = key(self.run, &format!("to/{id}"));
                    e.insert(declare_publisher(&self.session, k)?)
                }
            };
            publisher
                .put(buf.clone())
                .wait()
                .map_err(|e| err("publish", e))?;
        }
        Ok(())
    }
    fn drain(&mut self, on_message: &mut dyn FnMut(&[u8])) -> Result<(), TransportError> {
        self.reports.drain(on_message)
    }
    fn wait(&mut self, timeout: Duration) -> Result<(), TransportError> {
        self.reports.wait(timeout)
    }
}

/// A robot's side: a client of the auctioneer's router.
pub struct RobotLink {
    run: u64,
    robot: u32,
    reports: Publisher<'static>,
    announcements: Inbox,
    _alive: LivelinessToken,
    auctioneer: Subscriber<FifoChannelHandler<Sample>>,
    auctioneer_gone: bool,
    session: Session,
}

impl RobotLink {
    /// Connects and waits (up to `timeout`) until the run's auctioneer is seen alive.
    pub fn connect(
        run: u64,
        robot: u32,
        endpoint: &Endpoint,
        timeout: Duration,
    ) -> Result<Self, TransportError> {
        let deadline = Instant::now() + timeout;
        // A thousand robots connecting at once overrun the router's accept queue (at 1000
        // robots one in nine was refused): try again, spread by id, until the timeout.
        let pause =
            Duration::from_millis(50 + rata_proto::knowledge::robot_seed(0x2e40, robot) % 200);
        let session = open_client(endpoint, deadline, pause)?;
        let to_me = key(run, &format!("to/{robot}"));
        let announcements = Inbox::new(declare_subscriber(&session, to_me)?);
        let reports = declare_publisher(&session, key(run, &format!("reports/{robot}")))?;
        let auctioneer = await_auctioneer(&session, run, endpoint, (deadline, timeout))?;
        let alive = session
            .liveliness()
            .declare_token(key(run, &format!("alive/robot/{robot}")))
            .wait()
            .map_err(|e| err("declare the robot's liveliness token", e))?;
        Ok(RobotLink {
            run,
            robot,
            reports,
            announcements,
            _alive: alive,
            auctioneer,
            auctioneer_gone: false,
            session,
        })
    }
}

impl Link for RobotLink {
    fn send(
        &mut self,
        len: usize,
        write: &mut dyn FnMut(&mut [u8]),
        _wake: &Wake,
        _bulk: bool,
    ) -> Result<(), TransportError> {
        publish(&self.reports, len, write)
    }
    fn drain(&mut self, on_message: &mut dyn FnMut(&[u8])) -> Result<(), TransportError> {
        self.announcements.drain(on_message)
    }
    fn wait(&mut self, timeout: Duration) -> Result<(), TransportError> {
        self.announcements.wait(timeout)
    }
    fn carries_traces(&self) -> bool {
        true
    }
    fn hand_over_trace(&mut self, sealed: &[u8]) -> Result<(), TransportError> {
        let k = key(self.run, &format!("trace/{}", self.robot));
        self.session
            .put(k, sealed.to_vec())
            .congestion_control(CongestionControl::Block)
            .wait()
            .map_err(|e| err("hand over the trace", e))
    }
    fn peer_alive(&mut self) -> bool {
        while let Ok(Some(s)) = self.auctioneer.try_recv() {
            self.auctioneer_gone = s.kind() == SampleKind::Delete;
        }
        !self.auctioneer_gone
    }
}
