//! A timeline of a run. Every process records what it did and when, on the host's
//! CLOCK_MONOTONIC (the auctioneer and robot threads in memory, each robot process into a
//! file it maps), and the auctioneer merges the records into one Chrome trace-event file
//! that Perfetto and chrome://tracing open. `summary` reads such a file back and says where
//! a round's time went.

pub mod chrome;
pub mod clock;
pub mod handover;
pub mod offset;
pub mod probe;
pub mod record;
pub mod summary;
pub mod timeline;

pub use probe::{AuctioneerTrace, RobotTrace};
pub use record::{Kind, Record, Recorder, Track, TrackHeader};
