//! The ping-pong over zenoh (feature `zenoh`): the initiator a router on a loopback port,
//! the peer a client of it, as the swarm's auctioneer and robots are. The port rides in the
//! low 16 bits of the hop's id (the peer is told only the id).

use super::Wait;
use super::hop::{Hop, MIN_SIZE, histogram};
use hdrhistogram::Histogram;
use std::time::{Duration, Instant};
use zenoh::handlers::{FifoChannel, FifoChannelHandler};
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::qos::CongestionControl;
use zenoh::sample::Sample;
use zenoh::{Config, Session, Wait as _};

const STOP: u64 = u64::MAX;
const PATIENCE: Duration = Duration::from_secs(10);

/// A hop id with a free loopback port in its low 16 bits.
pub fn id_with_port(id: u64) -> Result<u64, String> {
    let l = std::net::TcpListener::bind(("127.0.0.1", 0)).map_err(|e| format!("zenoh: {e}"))?;
    let port = l.local_addr().map_err(|e| format!("zenoh: {e}"))?.port();
    Ok((id & !0xffff) | port as u64)
}

/// One end of the hop: a session, its publisher and its subscriber.
pub struct Side {
    out: Publisher<'static>,
    inbox: Subscriber<FifoChannelHandler<Sample>>,
    _session: Session,
}

fn side(id: u64, initiator: bool) -> Result<Side, String> {
    fn e(what: &'static str) -> impl Fn(zenoh::Error) -> String {
        move |x| format!("zenoh: {what}: {x}")
    }
    let locator = format!("[\"tcp/127.0.0.1:{}\"]", id & 0xffff);
    let mut c = Config::default();
    let (mode, endpoints) = if initiator {
        ("\"router\"", "listen/endpoints")
    } else {
        ("\"client\"", "connect/endpoints")
    };
    for (k, v) in [
        ("mode", mode),
        (endpoints, locator.as_str()),
        ("scouting/multicast/enabled", "false"),
        ("scouting/gossip/enabled", "false"),
    ] {
        c.insert_json5(k, v)
            .map_err(|x| format!("zenoh: {k}: {x}"))?;
    }
    let session = zenoh::open(c).wait().map_err(e("open"))?;
    let (send, receive) = if initiator {
        ("ping", "pong")
    } else {
        ("pong", "ping")
    };
    let out = session
        .declare_publisher(format!("rata-bench/{id:016x}/{send}"))
        .congestion_control(CongestionControl::Block)
        .express(true)
        .wait()
        .map_err(e("publisher"))?;
    let inbox = session
        .declare_subscriber(format!("rata-bench/{id:016x}/{receive}"))
        .with(FifoChannel::new(1024))
        .wait()
        .map_err(e("subscriber"))?;
    Ok(Side {
        out,
        inbox,
        _session: session,
    })
}

impl Side {
    fn send(&self, seq: u64, size: usize) -> Result<(), String> {
        let mut buf = vec![0u8; size.max(MIN_SIZE)];
        buf[..8].copy_from_slice(&seq.to_le_bytes());
        self.out
            .put(buf)
            .wait()
            .map_err(|x| format!("zenoh: put: {x}"))
    }

    /// The next sequence number, or None by `deadline`.
    fn receive(&self, wait: Wait, deadline: Instant) -> Result<Option<u64>, String> {
        let seq = |s: Sample| {
            let b = s.payload().to_bytes();
            u64::from_le_bytes(b[..8].try_into().unwrap_or([0xff; 8]))
        };
        loop {
            let now = Instant::now();
            if now >= deadline {
                return Ok(None);
            }
            let got = match wait {
                Wait::Spin => self.inbox.try_recv(),
                Wait::Event => self.inbox.recv_timeout(deadline - now),
            }
            .map_err(|x| format!("zenoh: receive: {x}"))?;
            if let Some(s) = got {
                return Ok(Some(seq(s)));
            }
            if wait == Wait::Spin {
                std::hint::spin_loop();
            }
        }
    }
}

/// The initiator's end, a router listening on the port in `id`: open it before the peer
/// starts, since a client that finds no router fails at once.
pub fn router(id: u64) -> Result<Side, String> {
    side(id, true)
}

/// The initiator on its end `s`: pings until the first echo (declarations reach the peer
/// asynchronously), then warm-up and measured round trips.
pub fn initiate(
    hop: &Hop,
    s: Side,
    peer: &mut std::process::Child,
) -> Result<Histogram<u64>, String> {
    let first = Instant::now() + PATIENCE;
    loop {
        s.send(0, hop.size)?;
        if s.receive(hop.wait, Instant::now() + Duration::from_millis(20))? == Some(0) {
            break;
        }
        if let Ok(Some(status)) = peer.try_wait() {
            return Err(format!("zenoh hop peer exited: {status}"));
        }
        if Instant::now() >= first {
            return Err("zenoh: no echo within 10 s".into());
        }
    }
    // Echoes of the repeated first ping still in flight are skipped by sequence number.
    let mut h = histogram();
    for i in 1..=hop.warmup + hop.iterations {
        let t = Instant::now();
        s.send(i, hop.size)?;
        loop {
            match s.receive(hop.wait, Instant::now() + PATIENCE)? {
                Some(back) if back == i => break,
                Some(0) => continue,
                Some(back) => return Err(format!("zenoh: echo {back} for ping {i}")),
                None => return Err("zenoh: no answer within 10 s".into()),
            }
        }
        if i > hop.warmup {
            h.saturating_record((t.elapsed().as_nanos() as u64).max(1));
        }
    }
    s.send(STOP, hop.size)?;
    Ok(h)
}

pub fn echo(hop: &Hop, id: u64) -> Result<(), String> {
    let s = side(id, false)?;
    loop {
        match s.receive(hop.wait, Instant::now() + PATIENCE)? {
            Some(STOP) => return Ok(()),
            Some(seq) => s.send(seq, hop.size)?,
            None => return Err("zenoh: no ping within 10 s".into()),
        }
    }
}
