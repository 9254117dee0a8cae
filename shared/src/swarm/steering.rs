//! The certificate that steers the restarts (`solvers::certificate`), computed on a thread
//! of its own while the robots start and register, off the auction's critical path, and
//! handed to the auctioneer once every robot has confirmed the start. Bidding waits for
//! it only if it is not ready by then.

use rata_proto::model::Scenario;
use rata_proto::protocol::Auctioneer;
use rata_proto::restarts::Certificate;
use rata_solvers::{Cancel, certificate};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError, channel};
use std::thread::Scope;
use std::time::{Duration, Instant};

/// How often a wait for the certificate looks at Ctrl-C.
const POLL: Duration = Duration::from_millis(25);

/// The certificate on its way.
pub(super) struct Steering<'a> {
    coming: Receiver<(Option<Certificate>, f64)>,
    /// Stops the computation: Ctrl-C, or the run over without it.
    stop: &'a AtomicBool,
    interrupted: &'a AtomicBool,
    /// Seconds it took, once handed over.
    pub seconds: Option<f64>,
}

impl<'a> Steering<'a> {
    /// Starts computing `scenario`'s certificate on a thread of `scope`.
    pub fn start<'scope>(
        scope: &'scope Scope<'scope, 'a>,
        scenario: &'a Scenario,
        (stop, interrupted): (&'a AtomicBool, &'a AtomicBool),
    ) -> Self {
        let (send, coming) = channel();
        let work = move || {
            let started = Instant::now();
            let c = certificate::certificate(scenario, &Cancel::on(stop));
            let _ = send.send((c, started.elapsed().as_secs_f64()));
        };
        std::thread::Builder::new()
            .name("certificate".into())
            .spawn_scoped(scope, work)
            .expect("spawn the certificate's thread");
        Steering {
            coming,
            stop,
            interrupted,
            seconds: None,
        }
    }

    /// Hands the certificate over if the auctioneer waits for it, waiting for it as long
    /// as it takes (its work is bounded). Ctrl-C ends the wait without it: the driver then
    /// stops the run, and bidding never begins.
    pub fn hand_over(&mut self, a: &mut Auctioneer) {
        if !a.awaits_certificate() {
            return;
        }
        let certificate = loop {
            match self.coming.recv_timeout(POLL) {
                Ok((c, seconds)) => {
                    self.seconds = Some(seconds);
                    break c;
                }
                Err(RecvTimeoutError::Timeout) if self.interrupted.load(Ordering::Relaxed) => {
                    self.stop.store(true, Ordering::Relaxed);
                    return;
                }
                Err(RecvTimeoutError::Timeout) => {}
                // The computation died: nothing steers.
                Err(RecvTimeoutError::Disconnected) => break None,
            }
        };
        self.stop.store(true, Ordering::Relaxed);
        a.steer(Instant::now(), certificate);
    }
}

impl Drop for Steering<'_> {
    /// A run over before the certificate came does not wait for it.
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
    }
}
