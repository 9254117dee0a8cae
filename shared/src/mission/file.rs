//! The mission file: TOML, a scenario, a seed and a list of events.

use super::{MissionError, Plan, invalid, plan_events};
use rata_proto::model::Scenario;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::Path;

/// Events a mission may list.
pub const MAX_EVENTS: usize = 1000;

/// The file as written: every event's fields, checked against its kind in planning.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawMission {
    /// A scenario file, relative to the mission file (none: the built-in emergency response).
    scenario: Option<String>,
    #[serde(default)]
    seed: u64,
    #[serde(default, rename = "event")]
    events: Vec<RawEvent>,
}

/// One event's fields, whatever its kind.
#[derive(Deserialize, Default, Clone)]
#[serde(deny_unknown_fields)]
pub(super) struct RawEvent {
    pub kind: String,
    pub at_ms: Option<i64>,
    pub how: Option<String>,
    pub robots: Option<Vec<i64>>,
    pub species: Option<String>,
    pub count: Option<i64>,
    pub fraction: Option<f64>,
    pub task: Option<String>,
    #[serde(rename = "trait")]
    pub trait_name: Option<String>,
    pub value: Option<f64>,
    pub requirement: Option<BTreeMap<String, f64>>,
    pub noise: Option<f64>,
}

/// Reads and plans the mission at `path`; its scenario is found relative to it.
pub fn load(path: &Path) -> Result<Plan, MissionError> {
    let text = rata_solvers::scenario::read(path).map_err(MissionError::Read)?;
    let name = path
        .file_stem()
        .map_or("mission".into(), |s| s.to_string_lossy().into_owned());
    let dir = path.parent().unwrap_or(Path::new("."));
    parse(&text, &path.display().to_string(), &name, &|file| {
        rata_solvers::scenario::load(&dir.join(file)).map(|i| i.scenario)
    })
}

/// Plans a mission from its TOML text; `scenario` loads the file it names.
pub fn parse(
    text: &str,
    origin: &str,
    name: &str,
    scenario: &dyn Fn(&str) -> Result<Scenario, rata_solvers::scenario::ScenarioError>,
) -> Result<Plan, MissionError> {
    let raw: RawMission = toml::from_str(text).map_err(|e| {
        let message = rata_solvers::scenario::shorten(&e.to_string());
        MissionError::Parse {
            path: origin.to_string(),
            message,
        }
    })?;
    let base = match &raw.scenario {
        None => rata_solvers::scenario::emergency_response(),
        Some(file) => scenario(file).map_err(MissionError::Scenario)?,
    };
    if raw.events.len() > MAX_EVENTS {
        return Err(invalid(
            "event",
            format!("at most {MAX_EVENTS} events, got {}", raw.events.len()),
        ));
    }
    let (steps, robots) = plan_events(&base, raw.seed, &raw.events)?;
    Ok(Plan {
        name: name.to_string(),
        scenario: base,
        seed: raw.seed,
        steps,
        robots,
    })
}
