#![warn(missing_docs)]
//! rata-proto: the protocol core of rata, quinn-proto style. The model (species, traits,
//! tasks, assignments), exact trait sums and log Phi, coalitions and their boards, bids and
//! the award rule, restarts, the wire format and the auctioneer's and robot's state
//! machines. No I/O and no clock of its own: bytes and time come in, bytes go out.
//!
//! It depends on serialization and math crates only, never on a transport or a driver: the
//! centralized solvers live in `rata-solvers`, the drivers (iceoryx2, channels, zenoh) and
//! the swarm in `rata-core`, and both name this crate in their imports.

pub mod bidding;
pub mod coalition;
pub mod fixed;
pub mod focus;
pub mod join_memo;
pub mod knowledge;
pub mod lanes;
pub mod model;
pub mod normal;
pub mod objective;
pub mod protocol;
pub mod restarts;
pub mod stability;
pub mod success;

pub use model::{Assignment, Scenario, Species, Task, VarianceModel};
