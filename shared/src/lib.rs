//! rata-core: the model, math, solvers, protocol state machines and transports of rata,
//! risk-adaptive task allocation for robot swarms (after Rudolph, Chernova and Ravichandar,
//! IROS 2021).

pub mod bench;
pub mod bidding;
pub mod coalition;
pub mod fixed;
pub mod fuzzing;
pub mod model;
pub mod montecarlo;
pub mod normal;
pub mod objective;
pub mod report;
pub mod restarts;
pub mod scenario;
pub mod solvers;
pub mod stats;
pub mod study;
pub mod success;
pub mod suite;

pub use model::{Assignment, Scenario, Species, Task, VarianceModel};
pub use solvers::{Method, Options, Solution, SolveError};
pub mod knowledge;
pub mod protocol;
pub mod swarm;
pub mod transport;
