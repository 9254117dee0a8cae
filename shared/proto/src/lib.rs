#![warn(missing_docs)]
//! rata-proto: the protocol core of rata, quinn-proto style. The model (species, traits,
//! tasks, assignments), exact trait sums and log Phi, coalitions and their boards, bids and
//! the award rule, restarts, the wire format and the auctioneer's and robot's state
//! machines. No I/O and no clock of its own: bytes and time come in, bytes go out. Its
//! drivers (iceoryx2, channels, zenoh) and everything centralized live in `rata-core`,
//! which re-exports these modules under the same names.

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
