//! Reading what the user points at: scenarios and assignments.

use crate::Failure;
use rata_proto::model::{Assignment, Scenario};
use rata_solvers::cost::Budget;
use rata_solvers::scenario::{self, Instance};
use rata_solvers::{DEFAULT_LAMBDA, Options};
use std::path::Path;

/// The scenario at `path`, or the built-in emergency-response scenario.
pub fn scenario(path: Option<&Path>) -> Result<Scenario, Failure> {
    match path {
        None => Ok(scenario::emergency_response()),
        Some(p) => scenario::load(p)
            .map(|i: Instance| i.scenario)
            .map_err(Failure::from),
    }
}

/// An assignment given as JSON rows, e.g. `[[6,1],[0,8]]`, checked against the scenario.
pub fn assignment(text: &str, scenario: &Scenario) -> Result<Assignment, Failure> {
    let bad = |m: String| Failure::BadInput(format!("--assignment: {m}"));
    let rows: Vec<Vec<u32>> = serde_json::from_str(text).map_err(|e| {
        bad(format!(
            "expected rows of robot counts like [[6,1],[0,8]], got {text:?} ({e})"
        ))
    })?;
    let x = Assignment::from_rows(&rows).map_err(bad)?;
    x.check(scenario).map_err(bad)?;
    Ok(x)
}

/// The knobs some solvers take, shared by `solve` and `suite`.
#[derive(clap::Args)]
pub struct SolverArgs {
    /// Weight of the variance term of risk-averse
    #[arg(long, default_value_t = DEFAULT_LAMBDA)]
    lambda: f64,
    /// Seed of random and of relaxed's starting points
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Starting points of relaxed's multi-start search (at most 10000)
    #[arg(long, default_value_t = 20)]
    starts: usize,
    #[command(flatten)]
    pub budget: BudgetArgs,
    /// Seconds the reference an allocation is checked against (the exact optimum, or its
    /// certified bound) may take; 0: no reference
    #[arg(long, default_value_t = rata_solvers::DEFAULT_REFERENCE_SECONDS)]
    pub reference_seconds: f64,
}

/// Checks `--reference-seconds`: 0 (none) to a day.
pub fn reference_seconds(v: f64) -> Result<f64, Failure> {
    if !(v.is_finite() && (0.0..=86_400.0).contains(&v)) {
        return Err(Failure::BadInput(format!(
            "--reference-seconds: must be 0 (none) to 86400 (a day), got {}",
            rata_solvers::scenario::show(v)
        )));
    }
    Ok(v)
}

impl SolverArgs {
    /// The flags that shape a solver's answers, as they are set.
    pub fn settings(&self) -> Vec<(&'static str, serde_json::Value)> {
        vec![
            ("--lambda", self.lambda.into()),
            ("--seed", self.seed.into()),
            ("--starts", self.starts.into()),
            ("--max-seconds", self.budget.max_seconds.into()),
            ("--max-memory-gb", self.budget.max_memory_gb.into()),
            ("--reference-seconds", self.reference_seconds.into()),
        ]
    }
}

/// How much a computation may be estimated to take before it is refused.
#[derive(clap::Args)]
pub struct BudgetArgs {
    /// Refuse a computation estimated to take longer (seconds)
    #[arg(long, default_value_t = 60.0)]
    max_seconds: f64,
    /// Refuse a computation estimated to need more memory (GiB)
    #[arg(long, default_value_t = 4.0)]
    max_memory_gb: f64,
}

impl BudgetArgs {
    pub fn budget(&self) -> Result<Budget, Failure> {
        let ok = |v: f64, most: f64| v.is_finite() && v > 0.0 && v <= most;
        if !ok(self.max_seconds, 1e9) {
            return Err(Failure::BadInput(format!(
                "--max-seconds: must be more than 0 and at most 1e9, got {}",
                rata_solvers::scenario::show(self.max_seconds)
            )));
        }
        if !ok(self.max_memory_gb, 1e6) {
            return Err(Failure::BadInput(format!(
                "--max-memory-gb: must be more than 0 and at most 1e6, got {}",
                rata_solvers::scenario::show(self.max_memory_gb)
            )));
        }
        Ok(Budget {
            seconds: self.max_seconds,
            bytes: self.max_memory_gb * (1u64 << 30) as f64,
        })
    }
}

impl SolverArgs {
    pub fn options(&self) -> Result<Options, Failure> {
        if !(self.lambda.is_finite() && self.lambda >= 0.0) {
            return Err(Failure::BadInput(format!(
                "--lambda: must be finite and >= 0, got {}",
                self.lambda
            )));
        }
        if !(1..=10_000).contains(&self.starts) {
            return Err(Failure::BadInput(format!(
                "--starts: must be at least 1 and at most 10000, got {}",
                self.starts
            )));
        }
        Ok(Options {
            lambda: self.lambda,
            seed: self.seed,
            starts: self.starts,
            budget: self.budget.budget()?,
            reference_seconds: reference_seconds(self.reference_seconds)?,
        })
    }
}
