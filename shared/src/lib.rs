#![warn(missing_docs)]
//! rata-core: the swarm of rata, risk-adaptive task allocation for robot swarms (after
//! Rudolph, Chernova and Ravichandar, IROS 2021), and the lab around it. The transports
//! (iceoryx2, channels, zenoh) and the per-user runtime; the swarm driver that spawns,
//! drives and reaps the robots, and plays missions; the timelines it records; the
//! studies, benches and suites; the fuzz bodies.
//!
//! It drives rata-proto's state machines and checks them with rata-solvers' references;
//! neither of those depends on it.

pub mod bench;
pub mod fuzzing;
pub mod gateway;
pub mod mission;
pub mod report;
pub mod study;
pub mod suite;
pub mod swarm;
pub mod trace;
pub mod transport;
