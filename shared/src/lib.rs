#![warn(missing_docs)]
//! rata-core: the model, math, solvers, protocol state machines and transports of rata,
//! risk-adaptive task allocation for robot swarms (after Rudolph, Chernova and Ravichandar,
//! IROS 2021).

pub mod bench;
pub mod fuzzing;
pub mod mission;
pub mod montecarlo;
pub mod report;
pub mod scenario;
pub mod solvers;
pub mod stats;
pub mod study;
pub mod suite;

// The protocol core, under the names the rest of rata has always used.
pub use rata_proto::{
    bidding, coalition, fixed, focus, knowledge, lanes, model, normal, objective, protocol,
    restarts, success,
};

pub use model::{Assignment, Scenario, Species, Task, VarianceModel};
pub use solvers::{Method, Options, Solution, SolveError};
pub mod swarm;
pub mod trace;
pub mod transport;
