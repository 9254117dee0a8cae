//! The auction protocol, sans-IO: frames, typed messages and the auctioneer's and robot's
//! state machines. Transports move bytes; these decide what the bytes mean.

pub mod auctioneer;
pub mod boards;
pub mod hosts;
pub mod messages;
pub mod robot;
pub mod wire;

pub use auctioneer::{Auctioneer, AuctioneerConfig, Outcome};
pub use messages::{Announcement, Report};
pub use robot::{Robot, RobotExit};
pub use wire::PROTOCOL_VERSION;
