//! The auction protocol, sans-IO: typed messages and the auctioneer's and robot's state
//! machines. Transports move bytes; these decide what the bytes mean.

pub mod auctioneer;
pub mod codec;
pub mod messages;
pub mod robot;

pub use auctioneer::{Auctioneer, AuctioneerConfig, Outcome};
pub use messages::{Announcement, Envelope, PROTOCOL_VERSION, Report};
pub use robot::{Robot, RobotExit};
