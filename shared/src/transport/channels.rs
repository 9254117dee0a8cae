//! In-process transport: crossbeam channels, robots as threads. Fast and deterministic for
//! tests, and the baseline that shows what inter-process communication costs.

use super::{Link, TransportError};
use crossbeam::channel::{Receiver, RecvTimeoutError, Sender, TryRecvError, unbounded};
use std::collections::VecDeque;
use std::sync::Arc;
use std::time::Duration;

pub struct AuctioneerLink {
    to_robots: Vec<Sender<Arc<[u8]>>>,
    from_robots: Receiver<Vec<u8>>,
    /// Kept so the inbox never disconnects, and handed out for injecting messages.
    inbox: Sender<Vec<u8>>,
    pending: VecDeque<Vec<u8>>,
}

pub struct RobotLink {
    to_auctioneer: Sender<Vec<u8>>,
    from_auctioneer: Receiver<Arc<[u8]>>,
    pending: VecDeque<Arc<[u8]>>,
}

/// The auctioneer's link and one link per robot.
pub fn links(robots: usize) -> (AuctioneerLink, Vec<RobotLink>) {
    let (inbox, from_robots) = unbounded();
    let mut to_robots = Vec::with_capacity(robots);
    let mut links = Vec::with_capacity(robots);
    for _ in 0..robots {
        let (tx, rx) = unbounded();
        to_robots.push(tx);
        links.push(RobotLink {
            to_auctioneer: inbox.clone(),
            from_auctioneer: rx,
            pending: VecDeque::new(),
        });
    }
    (
        AuctioneerLink {
            to_robots,
            from_robots,
            inbox,
            pending: VecDeque::new(),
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

impl Link for AuctioneerLink {
    fn send(&mut self, len: usize, write: &mut dyn FnMut(&mut [u8])) -> Result<(), TransportError> {
        let mut buf = vec![0u8; len];
        write(&mut buf);
        let message: Arc<[u8]> = buf.into();
        for robot in &self.to_robots {
            // A robot that has exited has dropped its receiver: nothing to deliver.
            let _ = robot.send(message.clone());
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
        if self.pending.is_empty()
            && let Ok(m) = self.from_robots.recv_timeout(timeout)
        {
            self.pending.push_back(m);
        }
        Ok(())
    }
}

impl Link for RobotLink {
    fn send(&mut self, len: usize, write: &mut dyn FnMut(&mut [u8])) -> Result<(), TransportError> {
        let mut buf = vec![0u8; len];
        write(&mut buf);
        // The auctioneer holds the inbox's own sender: this only fails if it is gone.
        self.to_auctioneer
            .send(buf)
            .map_err(|_| TransportError("the auctioneer is gone".into()))
    }

    fn drain(&mut self, on_message: &mut dyn FnMut(&[u8])) -> Result<(), TransportError> {
        while let Some(m) = self.pending.pop_front() {
            on_message(&m);
        }
        loop {
            match self.from_auctioneer.try_recv() {
                Ok(m) => on_message(&m),
                Err(TryRecvError::Empty) => return Ok(()),
                // The auctioneer dropped its link: it is gone. The robot's silence timeout
                // turns that into an exit; the driver keeps polling until then.
                Err(TryRecvError::Disconnected) => return Ok(()),
            }
        }
    }

    fn wait(&mut self, timeout: Duration) -> Result<(), TransportError> {
        if self.pending.is_empty() {
            match self.from_auctioneer.recv_timeout(timeout) {
                Ok(m) => self.pending.push_back(m),
                Err(RecvTimeoutError::Timeout) => {}
                Err(RecvTimeoutError::Disconnected) => std::thread::sleep(timeout),
            }
        }
        Ok(())
    }
}
