//! Reading what the user points at: scenarios and assignments.

use crate::Failure;
use rata_core::scenario::{self, Instance};
use rata_core::{Assignment, Scenario};
use std::path::Path;

/// The scenario at `path`, or the built-in emergency-response scenario.
pub fn scenario(path: Option<&Path>) -> Result<Scenario, Failure> {
    match path {
        None => Ok(scenario::emergency_response()),
        Some(p) => scenario::load(p)
            .map(|i: Instance| i.scenario)
            .map_err(|e| Failure::BadInput(e.to_string())),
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
