//! A host's gateway (`rata host`): on a host of a multi-host run, the one process that
//! serves the host's robots over iceoryx2, exactly as the auctioneer does on one host, and
//! speaks zenoh to the auctioneer on another host (`transport::hosts`).
//!
//! Robots do not change: they see an auctioneer's services and its run lock. What crosses
//! the network is one message per announcement per host (the auctioneer's frame, and whom
//! to wake), and one per round back: the gateway holds its robots' reports until every
//! robot of the host asked in the round has answered (or `HOLD` passes), and sends them
//! together. Every frame is forwarded as it was signed, so the protocol's checks stay end
//! to end; the gateway signs only what it says itself (which of its robots died).

pub mod plan;
#[cfg(feature = "zenoh")]
mod relay;

use crate::transport::{TransportError, runtime};
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

/// How a gateway's service ended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum GatewayEnd {
    /// The run was dismissed: its robots confirmed and left.
    Dismissed,
    /// The auctioneer stopped the run, or went away, or we were interrupted: why.
    Stopped(String),
}

/// A gateway that could not serve.
#[derive(Debug, thiserror::Error)]
pub enum GatewayError {
    /// The plan's run id or keys do not parse.
    #[error("the plan: {0}")]
    Plan(String),
    /// The transport failed.
    #[error(transparent)]
    Transport(#[from] TransportError),
    /// The per-user directory or the run's lock could not be had.
    #[error(transparent)]
    Runtime(#[from] runtime::RuntimeError),
    /// The host cannot serve its robots (told to the auctioneer too): what is short.
    #[error("refused: {0}")]
    Refused(String),
    /// A robot could not be started.
    #[error("spawn {}: {source}", agent.display())]
    Spawn {
        /// The robot executable.
        agent: PathBuf,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
}

/// Serves the host `plan` names until its run ends (or `interrupted`), its robots spawned
/// from `agent` (an error in a build without zenoh).
pub fn serve(
    plan: &plan::HostPlan,
    agent: &Path,
    interrupted: &AtomicBool,
) -> Result<GatewayEnd, GatewayError> {
    #[cfg(feature = "zenoh")]
    {
        relay::serve(plan, agent, interrupted)
    }
    #[cfg(not(feature = "zenoh"))]
    {
        let _ = (plan, agent, interrupted);
        Err(TransportError::NotBuilt("zenoh").into())
    }
}
