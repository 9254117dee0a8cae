//! A round-trip ping-pong between two parties: two processes over iceoryx2 (publish-subscribe,
//! woken by an event or busy-polled) or a Unix-domain socket (the OS reference point), or two
//! threads over crossbeam channels. The initiator timestamps each ping on its monotonic clock
//! and records the round trip when the echo is back; warm-up rounds come first and are not
//! recorded.

use super::Wait;
use crate::transport::{ipc, runtime};

type Ipc = iceoryx2::service::ipc::Service;
use hdrhistogram::Histogram;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use serde::Serialize;
use std::io::{Read, Write};
use std::os::unix::net::{UnixListener, UnixStream};
use std::time::{Duration, Instant};

/// What a hop crosses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HopTransport {
    /// Two processes over iceoryx2 shared memory.
    Iceoryx2,
    /// Two threads over crossbeam channels.
    Channels,
    /// Two processes over a Unix-domain stream socket: the OS reference point.
    Uds,
    /// Two processes over zenoh (TCP on loopback; feature `zenoh`).
    Zenoh,
}

impl HopTransport {
    /// The transport's name, as `--transport` takes it.
    pub fn name(self) -> &'static str {
        match self {
            HopTransport::Iceoryx2 => "iceoryx2",
            HopTransport::Channels => "channels",
            HopTransport::Uds => "uds",
            HopTransport::Zenoh => "zenoh",
        }
    }
}

impl std::str::FromStr for HopTransport {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "iceoryx2" => Ok(HopTransport::Iceoryx2),
            "channels" => Ok(HopTransport::Channels),
            "uds" => Ok(HopTransport::Uds),
            "zenoh" if crate::swarm::HAS_ZENOH => Ok(HopTransport::Zenoh),
            "zenoh" => Err(
                "zenoh: this build has no zenoh transport (build with --features rata-core/zenoh)"
                    .into(),
            ),
            _ => Err(format!(
                "unknown transport {s:?} (iceoryx2, channels or uds)"
            )),
        }
    }
}

/// One configuration of the ping-pong.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hop {
    /// What it crosses.
    pub transport: HopTransport,
    /// How each side waits.
    pub wait: Wait,
    /// Payload bytes.
    pub size: usize,
    /// Round trips measured.
    pub iterations: u64,
    /// Round trips before the measured ones.
    pub warmup: u64,
    /// Listeners on the ping's event (iceoryx2, event mode): the peer's and K-1 idle ones.
    pub listeners: usize,
    /// CPUs for the initiator and the peer.
    pub pin: Option<(usize, usize)>,
}

/// A hop's run ids start with these 16 bits (its files say what they are: `rata<uid>_be7c...`).
pub const BENCH_RUNS: u64 = 0xbe7c << 48;

/// The smallest message: the round's sequence number.
pub const MIN_SIZE: usize = 8;
/// A sequence number that tells the peer to stop.
const STOP: u64 = u64::MAX;
/// How long either side waits for the other before giving up.
const PATIENCE: Duration = Duration::from_secs(10);
/// Samples a hop's publisher preallocates: one in flight and the reader's buffer of 2.
const HOP_SAMPLES: usize = 4;

/// Pins the calling thread to one CPU.
pub fn pin_to(cpu: usize) -> Result<(), String> {
    // SAFETY: a zeroed cpu_set_t with one bit set, passed by pointer with its size.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        libc::CPU_SET(cpu, &mut set);
        if libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) != 0 {
            return Err(format!(
                "--pin: cannot pin to CPU {cpu}: {}",
                std::io::Error::last_os_error()
            ));
        }
    }
    Ok(())
}

/// Round trips in nanoseconds.
pub fn histogram() -> Histogram<u64> {
    Histogram::new_with_bounds(1, 60_000_000_000, 3).expect("valid bounds")
}

/// The initiator's side of a ping-pong with a peer that runs `peer` (the same configuration,
/// in another process for iceoryx2 and uds: `spawn_peer(id)` starts it).
pub fn run(
    hop: &Hop,
    id: u64,
    spawn_peer: &dyn Fn(u64) -> Result<std::process::Child, String>,
) -> Result<Histogram<u64>, String> {
    if let Some((a, _)) = hop.pin {
        pin_to(a)?;
    }
    match hop.transport {
        HopTransport::Channels => channels(hop),
        HopTransport::Uds => {
            let path = socket_path(id)?;
            let _ = std::fs::remove_file(&path);
            let listener =
                UnixListener::bind(&path).map_err(|e| format!("{}: {e}", path.display()))?;
            let mut child = spawn_peer(id)?;
            let accepted = accept_within(&listener, &mut child);
            let _ = std::fs::remove_file(&path);
            let stream = accepted?;
            let result = uds_initiator(hop, stream);
            finish(child, result)
        }
        HopTransport::Iceoryx2 => {
            // A run of its own: its lock keeps other runs' cleanups away while it lives.
            let lock = runtime::RunLock::acquire(id).map_err(|e| e.to_string())?;
            let result = (|| {
                let side = IoxSide::create(hop, id, true)?;
                let mut child = spawn_peer(id)?;
                let ready = side.wait_ready(&mut child);
                let result = ready.and_then(|_| side.initiate(hop));
                finish(child, result)
            })();
            ipc::remove_run_files_when_alone(id, Duration::from_millis(500));
            drop(lock);
            result
        }
        #[cfg(feature = "zenoh")]
        HopTransport::Zenoh => {
            let id = super::hop_zenoh::id_with_port(id)?;
            let side = super::hop_zenoh::router(id)?;
            let mut child = spawn_peer(id)?;
            let result = super::hop_zenoh::initiate(hop, side, &mut child);
            finish(child, result)
        }
        #[cfg(not(feature = "zenoh"))]
        HopTransport::Zenoh => Err("zenoh: this build has no zenoh transport".into()),
    }
}

fn finish(
    mut child: std::process::Child,
    result: Result<Histogram<u64>, String>,
) -> Result<Histogram<u64>, String> {
    let deadline = Instant::now() + Duration::from_secs(3);
    loop {
        match child.try_wait() {
            Ok(Some(status)) if status.success() || result.is_err() => break,
            Ok(Some(status)) => return Err(format!("hop peer: {status}")),
            _ if Instant::now() >= deadline => {
                let _ = child.kill();
                let _ = child.wait();
                break;
            }
            _ => std::thread::sleep(Duration::from_millis(5)),
        }
    }
    result
}

/// The peer's side, in its own process.
pub fn peer(hop: &Hop, id: u64) -> Result<(), String> {
    if let Some((_, b)) = hop.pin {
        pin_to(b)?;
    }
    match hop.transport {
        HopTransport::Uds => {
            let path = socket_path(id)?;
            let stream =
                UnixStream::connect(&path).map_err(|e| format!("{}: {e}", path.display()))?;
            uds_peer(hop, stream)
        }
        HopTransport::Iceoryx2 => IoxSide::create(hop, id, false)?.echo(hop),
        HopTransport::Channels => Err("channels: the peer is a thread".into()),
        #[cfg(feature = "zenoh")]
        HopTransport::Zenoh => super::hop_zenoh::echo(hop, id),
        #[cfg(not(feature = "zenoh"))]
        HopTransport::Zenoh => Err("zenoh: this build has no zenoh transport".into()),
    }
}

fn socket_path(id: u64) -> Result<std::path::PathBuf, String> {
    let root = runtime::user_root().map_err(|e| e.to_string())?;
    Ok(root.join(format!("bench-{id:016x}.sock")))
}

fn accept_within(
    listener: &UnixListener,
    child: &mut std::process::Child,
) -> Result<UnixStream, String> {
    listener.set_nonblocking(true).map_err(|e| e.to_string())?;
    let deadline = Instant::now() + PATIENCE;
    loop {
        match listener.accept() {
            Ok((s, _)) => {
                s.set_nonblocking(false).map_err(|e| e.to_string())?;
                return Ok(s);
            }
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                if let Ok(Some(status)) = child.try_wait() {
                    return Err(format!("hop peer exited: {status}"));
                }
                if Instant::now() >= deadline {
                    return Err("hop peer did not connect within 10 s".into());
                }
                std::thread::sleep(Duration::from_millis(1));
            }
            Err(e) => return Err(e.to_string()),
        }
    }
}

fn seq_of(buf: &[u8]) -> u64 {
    u64::from_le_bytes(buf[..8].try_into().expect("at least 8 bytes"))
}

/// Reads exactly `buf.len()` bytes, busy-polling a non-blocking socket in spin mode.
fn read_full(s: &mut UnixStream, buf: &mut [u8], wait: Wait) -> Result<(), String> {
    if wait == Wait::Event {
        return s.read_exact(buf).map_err(|e| e.to_string());
    }
    let mut got = 0;
    let deadline = Instant::now() + PATIENCE;
    while got < buf.len() {
        match s.read(&mut buf[got..]) {
            Ok(0) => return Err("peer closed".into()),
            Ok(n) => got += n,
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                if Instant::now() >= deadline {
                    return Err("no answer within 10 s".into());
                }
                std::hint::spin_loop();
            }
            Err(e) => return Err(e.to_string()),
        }
    }
    Ok(())
}

fn uds_setup(s: &UnixStream, wait: Wait) -> Result<(), String> {
    s.set_nonblocking(wait == Wait::Spin)
        .map_err(|e| e.to_string())?;
    if wait == Wait::Event {
        s.set_read_timeout(Some(PATIENCE))
            .map_err(|e| e.to_string())?;
    }
    Ok(())
}

fn uds_initiator(hop: &Hop, mut s: UnixStream) -> Result<Histogram<u64>, String> {
    uds_setup(&s, hop.wait)?;
    let mut h = histogram();
    let (mut out, mut back) = (vec![0u8; hop.size], vec![0u8; hop.size]);
    for i in 0..hop.warmup + hop.iterations {
        out[..8].copy_from_slice(&i.to_le_bytes());
        let t = Instant::now();
        s.write_all(&out).map_err(|e| e.to_string())?;
        read_full(&mut s, &mut back, hop.wait)?;
        let ns = t.elapsed().as_nanos() as u64;
        if seq_of(&back) != i {
            return Err(format!("uds: echo {} for ping {i}", seq_of(&back)));
        }
        if i >= hop.warmup {
            h.saturating_record(ns.max(1));
        }
    }
    out[..8].copy_from_slice(&STOP.to_le_bytes());
    s.write_all(&out).map_err(|e| e.to_string())?;
    Ok(h)
}

fn uds_peer(hop: &Hop, mut s: UnixStream) -> Result<(), String> {
    uds_setup(&s, hop.wait)?;
    let mut buf = vec![0u8; hop.size];
    loop {
        read_full(&mut s, &mut buf, hop.wait)?;
        if seq_of(&buf) == STOP {
            return Ok(());
        }
        s.write_all(&buf).map_err(|e| e.to_string())?;
    }
}

fn channels(hop: &Hop) -> Result<Histogram<u64>, String> {
    let (ping_tx, ping_rx) = crossbeam::channel::bounded::<Vec<u8>>(1);
    let (pong_tx, pong_rx) = crossbeam::channel::bounded::<Vec<u8>>(1);
    let (wait, pin) = (hop.wait, hop.pin);
    let recv = move |rx: &crossbeam::channel::Receiver<Vec<u8>>| -> Result<Vec<u8>, String> {
        match wait {
            Wait::Event => rx.recv_timeout(PATIENCE).map_err(|e| e.to_string()),
            Wait::Spin => {
                let deadline = Instant::now() + PATIENCE;
                loop {
                    if let Ok(v) = rx.try_recv() {
                        return Ok(v);
                    }
                    if Instant::now() >= deadline {
                        return Err("no answer within 10 s".into());
                    }
                    std::hint::spin_loop();
                }
            }
        }
    };
    std::thread::scope(|scope| {
        let echo = scope.spawn(move || -> Result<(), String> {
            if let Some((_, b)) = pin {
                pin_to(b)?;
            }
            loop {
                let v = recv(&ping_rx)?;
                if seq_of(&v) == STOP {
                    return Ok(());
                }
                pong_tx.send(v).map_err(|e| e.to_string())?;
            }
        });
        let mut h = histogram();
        let mut buf = vec![0u8; hop.size];
        let mut result = Ok(());
        for i in 0..hop.warmup + hop.iterations {
            buf[..8].copy_from_slice(&i.to_le_bytes());
            let t = Instant::now();
            // The message is a buffer handed over, as the swarm's channels hand frames.
            if let Err(e) = ping_tx.send(buf.clone()) {
                result = Err(e.to_string());
                break;
            }
            match recv(&pong_rx) {
                Ok(v) => buf = v,
                Err(e) => {
                    result = Err(e);
                    break;
                }
            }
            if i >= hop.warmup {
                h.saturating_record((t.elapsed().as_nanos() as u64).max(1));
            }
        }
        buf[..8].copy_from_slice(&STOP.to_le_bytes());
        let _ = ping_tx.send(buf);
        let joined = echo
            .join()
            .map_err(|_| "echo thread panicked".to_string())?;
        result.and(joined).map(|_| h)
    })
}

/// The initiator creates (once); the peer opens, again until the initiator has created it.
fn retry<T>(
    initiator: bool,
    what: &str,
    mut attempt: impl FnMut() -> Result<T, String>,
) -> Result<T, String> {
    let deadline = Instant::now() + PATIENCE;
    loop {
        match attempt() {
            Ok(v) => return Ok(v),
            Err(_) if !initiator && Instant::now() < deadline => {
                std::thread::sleep(Duration::from_millis(2))
            }
            Err(x) => return Err(format!("{what}: {x}")),
        }
    }
}

/// One side of the iceoryx2 ping-pong: ping and pong services of byte slices, each with an
/// event that wakes its reader.
struct IoxSide {
    out: Publisher<Ipc, [u8], ()>,
    inbox: Subscriber<Ipc, [u8], ()>,
    notifier: Notifier<Ipc>,
    listener: Listener<Ipc>,
    /// Idle listeners on the peer's wake-up event (--listeners).
    _idle: Vec<Listener<Ipc>>,
    ready: Option<Subscriber<Ipc, [u8], ()>>,
    _ready_out: Option<Publisher<Ipc, [u8], ()>>,
    _node: Node<Ipc>,
}

impl IoxSide {
    fn create(hop: &Hop, id: u64, initiator: bool) -> Result<Self, String> {
        let e =
            |what: &'static str| move |x: &dyn std::fmt::Debug| format!("iceoryx2: {what}: {x:?}");
        // The swarm's own builders: the same node configuration, services and ports, so the
        // floor is measured on what the swarm runs on.
        let side = if initiator {
            "hop-initiator"
        } else {
            "hop-peer"
        };
        let node = ipc::node(id, side, initiator).map_err(|x| x.to_string())?;
        let base = format!("rata/bench/{id:016x}");
        let listeners = hop.listeners.max(1);
        let open = |s: &str| {
            let name = format!("{base}/{s}");
            retry(initiator, &format!("service {s}"), || {
                if initiator {
                    ipc::byte_service(&node, &name, 1, 1, 2)
                } else {
                    ipc::open_byte_service(&node, &name)
                }
                .map_err(|x| x.to_string())
            })
        };
        let event = |s: &str| {
            let name = format!("{base}/{s}");
            retry(initiator, &format!("event {s}"), || {
                if initiator {
                    ipc::event_service(&node, &name, 2, listeners + 1, 2)
                } else {
                    ipc::open_event_service(&node, &name)
                }
                .map_err(|x| x.to_string())
            })
        };
        let (ping, pong, ping_ev, pong_ev, ready) = (
            open("ping")?,
            open("pong")?,
            event("ping-event")?,
            event("pong-event")?,
            open("ready")?,
        );
        let (out_svc, in_svc, out_ev, in_ev) = if initiator {
            (&ping, &pong, &ping_ev, &pong_ev)
        } else {
            (&pong, &ping, &pong_ev, &ping_ev)
        };
        let out = ipc::publisher(out_svc, hop.size, HOP_SAMPLES, "publisher")
            .map_err(|x| x.to_string())?;
        let inbox = in_svc
            .subscriber_builder()
            .create()
            .map_err(|x| e("subscriber")(&x))?;
        let notifier = out_ev
            .notifier_builder()
            .create()
            .map_err(|x| e("notifier")(&x))?;
        let listener = in_ev
            .listener_builder()
            .create()
            .map_err(|x| e("listener")(&x))?;
        // The peer carries the extra listeners on the event the initiator notifies.
        let idle = if initiator {
            Vec::new()
        } else {
            (1..listeners)
                .map(|_| {
                    in_ev
                        .listener_builder()
                        .create()
                        .map_err(|x| e("listener")(&x))
                })
                .collect::<Result<_, _>>()?
        };
        // The initiator subscribed to "ready" before it started the peer, so the peer's one
        // sample, sent once all its ports exist, reaches it.
        let (ready_sub, ready_out) = if initiator {
            (
                Some(
                    ready
                        .subscriber_builder()
                        .create()
                        .map_err(|x| e("ready")(&x))?,
                ),
                None,
            )
        } else {
            let p = ready
                .publisher_builder()
                .initial_max_slice_len(1)
                .create()
                .map_err(|x| e("ready")(&x))?;
            let s = p.loan_slice(1).map_err(|x| e("ready")(&x))?;
            s.send().map_err(|x| e("ready")(&x))?;
            (None, Some(p))
        };
        Ok(IoxSide {
            out,
            inbox,
            notifier,
            listener,
            _idle: idle,
            ready: ready_sub,
            _ready_out: ready_out,
            _node: node,
        })
    }

    fn wait_ready(&self, child: &mut std::process::Child) -> Result<(), String> {
        let ready = self.ready.as_ref().expect("the initiator");
        let deadline = Instant::now() + PATIENCE;
        loop {
            if ready.receive().map_err(|x| format!("{x:?}"))?.is_some() {
                // The peer subscribed before it said ready: pings reach it from now on.
                return Ok(());
            }
            if let Ok(Some(status)) = child.try_wait() {
                return Err(format!("hop peer exited: {status}"));
            }
            if Instant::now() >= deadline {
                return Err("hop peer not ready within 10 s".into());
            }
            std::thread::sleep(Duration::from_micros(200));
        }
    }

    fn send(&self, seq: u64, size: usize, wait: Wait) -> Result<(), String> {
        let mut s = self
            .out
            .loan_slice(size)
            .map_err(|x| format!("loan: {x:?}"))?;
        s.payload_mut()[..8].copy_from_slice(&seq.to_le_bytes());
        s.send().map_err(|x| format!("send: {x:?}"))?;
        if wait == Wait::Event {
            self.notifier
                .notify()
                .map_err(|x| format!("notify: {x:?}"))?;
        }
        Ok(())
    }

    fn receive(&self, wait: Wait) -> Result<u64, String> {
        let deadline = Instant::now() + PATIENCE;
        loop {
            if let Some(sample) = self
                .inbox
                .receive()
                .map_err(|x| format!("receive: {x:?}"))?
            {
                return Ok(seq_of(sample.payload()));
            }
            if Instant::now() >= deadline {
                return Err("no answer within 10 s".into());
            }
            match wait {
                Wait::Spin => std::hint::spin_loop(),
                Wait::Event => {
                    self.listener
                        .timed_wait(|_| {}, Duration::from_millis(100))
                        .map_err(|x| format!("wait: {x:?}"))?;
                }
            }
        }
    }

    fn initiate(&self, hop: &Hop) -> Result<Histogram<u64>, String> {
        let mut h = histogram();
        for i in 0..hop.warmup + hop.iterations {
            let t = Instant::now();
            self.send(i, hop.size, hop.wait)?;
            let back = self.receive(hop.wait)?;
            let ns = t.elapsed().as_nanos() as u64;
            if back != i {
                return Err(format!("iceoryx2: echo {back} for ping {i}"));
            }
            if i >= hop.warmup {
                h.saturating_record(ns.max(1));
            }
        }
        self.send(STOP, hop.size, hop.wait)?;
        Ok(h)
    }

    fn echo(&self, hop: &Hop) -> Result<(), String> {
        loop {
            let seq = self.receive(hop.wait)?;
            if seq == STOP {
                return Ok(());
            }
            self.send(seq, hop.size, hop.wait)?;
        }
    }
}

/// One configuration's round trips, as `rata bench hop --json` reports them.
#[derive(Debug, Clone, Serialize)]
pub struct HopResult {
    /// `iceoryx2`, `channels`, `uds` or `zenoh`.
    pub transport: &'static str,
    /// How the receivers waited.
    pub wait: Wait,
    /// Message size in bytes.
    pub size: usize,
    /// Round trips measured (after warm-up).
    pub iterations: u64,
    /// Listeners on the ping's event.
    pub listeners: usize,
    /// CPUs of the initiator and the peer, if pinned.
    pub pin: Option<[usize; 2]>,
    /// The round trip's percentiles.
    pub rtt_us: super::histogram::Rtt,
}

impl HopResult {
    /// `hop`'s configuration and the round trips measured on it.
    pub fn new(hop: &Hop, h: &Histogram<u64>) -> Self {
        HopResult {
            transport: hop.transport.name(),
            wait: hop.wait,
            size: hop.size,
            iterations: hop.iterations,
            listeners: hop.listeners,
            pin: hop.pin.map(|(a, b)| [a, b]),
            rtt_us: super::histogram::Rtt::of(h),
        }
    }
}

/// `rata bench hop --json` (and its results.json).
#[derive(Debug, Clone, Serialize)]
pub struct HopReport {
    /// What it ran on (see `bench::machine`).
    pub machine: serde_json::Value,
    /// One per configuration.
    pub results: Vec<HopResult>,
}
