//! In-process transport: robots as threads. An announcement for some robots (a round's
//! bidders) goes to their mailboxes alone and wakes them (a parker each); one for all goes
//! to every mailbox. The robots' reports share one crossbeam channel. Fast and
//! deterministic for tests, and the baseline that shows what inter-process communication
//! costs.

use super::{Link, TransportError};
use crossbeam::channel::{Receiver, Sender, TryRecvError, unbounded};
use crossbeam::sync::{Parker, Unparker};
use rata_proto::protocol::messages::Wake;
use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

type Mailbox = Arc<Mutex<VecDeque<Arc<[u8]>>>>;

/// Announcements a robot's mailbox holds before the oldest is dropped, as iceoryx2's
/// subscriber buffer with safe overflow does: a robot that was not woken for a while reads
/// the latest, not every round it missed.
pub const MAILBOX: usize = 16;

/// The auctioneer's end of the in-process transport.
pub struct AuctioneerLink {
    robots: Vec<(Mailbox, Unparker)>,
    from_robots: Receiver<Vec<u8>>,
    /// Kept so the inbox never disconnects, and handed out for injecting messages.
    inbox: Sender<Vec<u8>>,
    pending: VecDeque<Vec<u8>>,
    /// Cleared when this side goes: the robots' `peer_alive`.
    alive: Arc<AtomicBool>,
    /// Busy-poll the inbox instead of sleeping on it (`--wait spin`).
    pub spin: bool,
}

impl Drop for AuctioneerLink {
    fn drop(&mut self) {
        self.alive.store(false, Ordering::Relaxed);
        for (_, unparker) in &self.robots {
            unparker.unpark();
        }
    }
}

/// A robot thread's end of the in-process transport.
pub struct RobotLink {
    to_auctioneer: Sender<Vec<u8>>,
    mailbox: Mailbox,
    parker: Parker,
    auctioneer_alive: Arc<AtomicBool>,
    /// Busy-poll the mailbox this long before parking (`--wait spin`).
    pub spin: Option<Duration>,
    /// Whether this robot sent since its last wait: it spins only then (as over iceoryx2).
    sent: bool,
}

/// The auctioneer's link and one link per robot.
pub fn links(robots: usize) -> (AuctioneerLink, Vec<RobotLink>) {
    let (inbox, from_robots) = unbounded();
    let alive = Arc::new(AtomicBool::new(true));
    let mut ends = Vec::with_capacity(robots);
    let mut links = Vec::with_capacity(robots);
    for _ in 0..robots {
        let mailbox: Mailbox = Arc::default();
        let parker = Parker::new();
        ends.push((mailbox.clone(), parker.unparker().clone()));
        links.push(RobotLink {
            to_auctioneer: inbox.clone(),
            mailbox,
            parker,
            auctioneer_alive: alive.clone(),
            spin: None,
            sent: false,
        });
    }
    (
        AuctioneerLink {
            robots: ends,
            from_robots,
            inbox,
            pending: VecDeque::new(),
            alive,
            spin: false,
        },
        links,
    )
}

impl AuctioneerLink {
    /// A sender into the auctioneer's inbox, as if from a robot.
    pub fn injector(&self) -> Sender<Vec<u8>> {
        self.inbox.clone()
    }
}

fn lock(mailbox: &Mailbox) -> std::sync::MutexGuard<'_, VecDeque<Arc<[u8]>>> {
    // A robot thread that panicked leaves its mailbox usable: the data is plain bytes.
    mailbox.lock().unwrap_or_else(|e| e.into_inner())
}

impl Link for AuctioneerLink {
    fn send(
        &mut self,
        len: usize,
        write: &mut dyn FnMut(&mut [u8]),
        wake: &Wake,
        _bulk: bool,
    ) -> Result<(), TransportError> {
        let mut buf = vec![0u8; len];
        write(&mut buf);
        let message: Arc<[u8]> = buf.into();
        let deliver = |(mailbox, unparker): &(Mailbox, Unparker)| {
            let mut queue = lock(mailbox);
            if queue.len() == MAILBOX {
                queue.pop_front();
            }
            queue.push_back(message.clone());
            drop(queue);
            unparker.unpark();
        };
        // A message for some robots goes to them alone: the others would only skip it.
        match wake {
            Wake::All => self.robots.iter().for_each(deliver),
            Wake::Only(ids) => ids
                .iter()
                .filter_map(|&i| self.robots.get(i as usize))
                .for_each(deliver),
        }
        Ok(())
    }

    fn drain(&mut self, on_message: &mut dyn FnMut(&[u8])) -> Result<(), TransportError> {
        while let Some(m) = self.pending.pop_front() {
            on_message(&m);
        }
        loop {
            match self.from_robots.try_recv() {
                Ok(m) => on_message(&m),
                Err(TryRecvError::Empty | TryRecvError::Disconnected) => return Ok(()),
            }
        }
    }

    fn wait(&mut self, timeout: Duration) -> Result<(), TransportError> {
        if !self.pending.is_empty() {
            return Ok(());
        }
        if self.spin {
            let deadline = std::time::Instant::now() + timeout;
            while std::time::Instant::now() < deadline {
                if let Ok(m) = self.from_robots.try_recv() {
                    self.pending.push_back(m);
                    break;
                }
                std::thread::yield_now();
            }
        } else if let Ok(m) = self.from_robots.recv_timeout(timeout) {
            self.pending.push_back(m);
        }
        Ok(())
    }
}

impl RobotLink {
    /// Forgets what came before: a robot that joins a running swarm starts as a new process
    /// subscribes, with no history (iceoryx2 keeps none either).
    pub fn forget_history(&mut self) {
        lock(&self.mailbox).clear();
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
        self.sent = true;
        let mut buf = vec![0u8; len];
        write(&mut buf);
        // The auctioneer keeps a sender of its own inbox: this fails only once it is gone.
        self.to_auctioneer
            .send(buf)
            .map_err(|_| TransportError::PeerGone)
    }

    fn drain(&mut self, on_message: &mut dyn FnMut(&[u8])) -> Result<(), TransportError> {
        let messages: Vec<Arc<[u8]>> = lock(&self.mailbox).drain(..).collect();
        for m in messages {
            on_message(&m);
        }
        Ok(())
    }

    fn wait(&mut self, timeout: Duration) -> Result<(), TransportError> {
        let mut left = timeout;
        if let Some(window) = self.spin.filter(|_| std::mem::take(&mut self.sent)) {
            let start = std::time::Instant::now();
            let spun = window.min(timeout);
            while start.elapsed() < spun {
                if !lock(&self.mailbox).is_empty() {
                    return Ok(());
                }
                std::thread::yield_now();
            }
            left = timeout.saturating_sub(spun);
        }
        if lock(&self.mailbox).is_empty() && !left.is_zero() {
            self.parker.park_timeout(left);
        }
        Ok(())
    }

    fn peer_alive(&mut self) -> bool {
        self.auctioneer_alive.load(Ordering::Relaxed)
    }
}
