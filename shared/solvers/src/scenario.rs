//! Reading scenarios from TOML or JSON, with errors that name the field and the value.

use rata_proto::fixed::MAX_AGGREGATE;
use rata_proto::model::{Scenario, Species, Task, VarianceModel};
use rata_proto::success::variance_weight;
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, HashSet};
use std::io::Read;
use std::path::Path;

/// Robots per species at most: the swarm runs one process per robot.
pub const MAX_COUNT: u32 = 10_000;
/// Species, traits and tasks at most each.
pub const MAX_DIMENSION: usize = 64;
/// Names (of the scenario, its traits, species and tasks) at most this many bytes.
pub const MAX_NAME_LEN: usize = 64;
/// Scenario and suite files larger than this are refused before they are read.
pub const MAX_FILE_BYTES: u64 = 16 << 20;
/// An error message line longer than this is cut (a parser may quote a whole line).
const MAX_ERROR_LINE: usize = 160;

/// Why a scenario or suite could not be loaded; its message names the file or field.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("{path}: {message}")]
    Io {
        /// The file.
        path: String,
        /// What went wrong.
        message: String,
    },
    /// The file is not valid TOML/JSON or not of the schema's shape (message has line and column).
    #[error("{path}: {message}")]
    Parse {
        /// The file.
        path: String,
        /// The parser's message, with line and column.
        message: String,
    },
    /// A field holds a value the model cannot take.
    #[error("{field}: {message}")]
    Invalid {
        /// The field's path (`species[1].variance[0]`).
        field: String,
        /// What is wrong with its value.
        message: String,
    },
}

fn invalid(field: impl Into<String>, message: impl Into<String>) -> ScenarioError {
    ScenarioError::Invalid {
        field: field.into(),
        message: message.into(),
    }
}

/// What the paper's code reported for one method on one instance.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PaperMethod {
    /// The allocation (tasks x species), where the paper gives one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub assignment: Option<Vec<Vec<u32>>>,
    /// P_m of each task, as the paper reports it.
    pub task_success: Vec<f64>,
}

/// Paper results keyed by method (risk_adaptive, risk_averse, risk_neutral, random).
pub type PaperResults = BTreeMap<String, PaperMethod>;

#[derive(Deserialize)]
#[serde(untagged)]
enum RawRequirement {
    /// One entry per trait; every entry counts (a 0 too), as in the paper's code.
    All(Vec<f64>),
    /// Named traits only; the rest are unconstrained.
    Named(BTreeMap<String, f64>),
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSpecies {
    name: String,
    count: i64,
    mean: Vec<f64>,
    variance: Vec<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTask {
    name: String,
    requirement: RawRequirement,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawScenario {
    name: String,
    traits: Vec<String>,
    #[serde(default)]
    variance_model: VarianceModel,
    species: Vec<RawSpecies>,
    tasks: Vec<RawTask>,
    /// Results a publication reported for this scenario (the paper's data set carries them).
    #[serde(default)]
    paper: Option<PaperResults>,
    /// The generator family it was drawn from (`rata generate`).
    #[serde(default)]
    family: Option<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSuite {
    #[serde(default)]
    #[allow(dead_code)]
    description: Option<String>,
    instances: Vec<RawScenario>,
}

/// A scenario with the results published for it, if any.
#[derive(Debug, Clone)]
pub struct Instance {
    /// The scenario.
    pub scenario: Scenario,
    /// The paper's results for it.
    pub paper: Option<PaperResults>,
    /// The family it was generated from (`rata generate`).
    pub family: Option<String>,
}

enum Format {
    Toml,
    Json,
}

fn format_of(path: &Path) -> Result<Format, ScenarioError> {
    match path.extension().and_then(|e| e.to_str()) {
        Some("toml") => Ok(Format::Toml),
        Some("json") => Ok(Format::Json),
        other => Err(ScenarioError::Io {
            path: path.display().to_string(),
            message: format!("unknown file extension {other:?}: expected .toml or .json"),
        }),
    }
}

/// Reads a file of at most `MAX_FILE_BYTES` (checked while reading, so a special file or
/// one that grows cannot make us read more).
pub fn read(path: &Path) -> Result<String, ScenarioError> {
    let io = |message: String| ScenarioError::Io {
        path: path.display().to_string(),
        message,
    };
    let file = std::fs::File::open(path).map_err(|e| io(e.to_string()))?;
    if let Ok(meta) = file.metadata()
        && meta.len() > MAX_FILE_BYTES
    {
        return Err(io(format!(
            "file of {} bytes, at most {MAX_FILE_BYTES} (16 MiB)",
            meta.len()
        )));
    }
    let mut text = String::new();
    file.take(MAX_FILE_BYTES + 1)
        .read_to_string(&mut text)
        .map_err(|e| io(e.to_string()))?;
    if text.len() as u64 > MAX_FILE_BYTES {
        return Err(io(format!(
            "more than {MAX_FILE_BYTES} bytes (16 MiB), the most a scenario file may hold"
        )));
    }
    Ok(text)
}

pub use rata_proto::model::show;

/// Cuts every line of an error message to `MAX_ERROR_LINE` characters.
pub fn shorten(message: &str) -> String {
    message
        .trim_end()
        .lines()
        .map(|line| {
            if line.chars().count() > MAX_ERROR_LINE {
                let cut: String = line.chars().take(MAX_ERROR_LINE).collect();
                format!("{cut}...")
            } else {
                line.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// Parses TOML or JSON; JSON errors name the field path, as TOML's do.
fn parse<T: serde::de::DeserializeOwned>(
    text: &str,
    format: Format,
    origin: &str,
) -> Result<T, ScenarioError> {
    let parse_error = |message: String| ScenarioError::Parse {
        path: origin.to_string(),
        message: shorten(&message),
    };
    match format {
        Format::Toml => toml::from_str(text).map_err(|e| parse_error(e.to_string())),
        Format::Json => parse_json(text).map_err(|(path, inner)| match path {
            None => parse_error(inner),
            Some(path) => parse_error(format!("{path}: {inner}")),
        }),
    }
}

/// JSON with the failing field's path (None: the document's top level).
fn parse_json<T: serde::de::DeserializeOwned>(text: &str) -> Result<T, (Option<String>, String)> {
    let de = &mut serde_json::Deserializer::from_str(text);
    serde_path_to_error::deserialize(de).map_err(|e| {
        let path = e.path().to_string();
        let inner = e.into_inner().to_string();
        ((path != "." && !path.is_empty()).then_some(path), inner)
    })
}

/// Loads one scenario (TOML or JSON, by extension).
pub fn load(path: &Path) -> Result<Instance, ScenarioError> {
    let format = format_of(path)?;
    let raw: RawScenario = parse(&read(path)?, format, &path.display().to_string())?;
    validate(raw, "")
}

/// Parses one scenario from TOML text.
pub fn from_toml_str(text: &str, origin: &str) -> Result<Instance, ScenarioError> {
    validate(parse(text, Format::Toml, origin)?, "")
}

/// Parses one scenario from JSON text.
pub fn from_json_str(text: &str, origin: &str) -> Result<Instance, ScenarioError> {
    validate(parse(text, Format::Json, origin)?, "")
}

/// A scenario as JSON in the schema `load` reads (requirements as one entry per trait when
/// every trait is constrained, as a table of the constrained ones otherwise).
pub fn to_json(sc: &Scenario) -> serde_json::Value {
    let species: Vec<serde_json::Value> = sc
        .species
        .iter()
        .map(|s| {
            serde_json::json!({"name": s.name, "count": s.count, "mean": s.mean,
                "variance": s.variance})
        })
        .collect();
    let tasks: Vec<serde_json::Value> = sc
        .tasks
        .iter()
        .map(|t| {
            let requirement = if t.requirement.iter().all(Option::is_some) {
                serde_json::json!(t.requirement)
            } else {
                let named: BTreeMap<&str, f64> = sc
                    .traits
                    .iter()
                    .zip(&t.requirement)
                    .filter_map(|(n, r)| r.map(|r| (n.as_str(), r)))
                    .collect();
                serde_json::json!(named)
            };
            serde_json::json!({"name": t.name, "requirement": requirement})
        })
        .collect();
    serde_json::json!({"name": sc.name, "traits": sc.traits,
        "variance_model": sc.variance_model, "species": species, "tasks": tasks})
}

pub use rata_proto::model::emergency_response;

/// Loads a suite: a JSON file `{"instances": [scenario, ...]}` (parsed once, straight into
/// its instances), or a single scenario file.
pub fn load_suite(path: &Path) -> Result<Vec<Instance>, ScenarioError> {
    let origin = path.display().to_string();
    let format = format_of(path)?;
    let text = read(path)?;
    match format {
        Format::Toml => Ok(vec![from_toml_str(&text, &origin)?]),
        Format::Json => suite_from_json_str(&text, &origin),
    }
}

/// Parses a suite (or a single scenario) from JSON text, as `load_suite` reads a file.
pub fn suite_from_json_str(text: &str, origin: &str) -> Result<Vec<Instance>, ScenarioError> {
    let suite: RawSuite = match parse_json(text) {
        Ok(suite) => suite,
        // Wrong at the top level: perhaps one scenario rather than a suite.
        Err((None, suite_error)) => {
            return match from_json_str(text, origin) {
                Ok(one) => Ok(vec![one]),
                Err(_) if text.contains("\"instances\"") => Err(ScenarioError::Parse {
                    path: origin.to_string(),
                    message: shorten(&suite_error),
                }),
                Err(e) => Err(e),
            };
        }
        Err((Some(path), inner)) => {
            return Err(ScenarioError::Parse {
                path: origin.to_string(),
                message: shorten(&format!("{path}: {inner}")),
            });
        }
    };
    suite
        .instances
        .into_iter()
        .enumerate()
        .map(|(i, raw)| validate(raw, &format!("instances[{i}].")))
        .collect()
}

/// Checks a name at `field`: not blank, at most `MAX_NAME_LEN` bytes, and not one `seen`
/// already holds (then added to it). Mission files name tasks by the same rule.
pub fn check_name(
    field: &str,
    name: &str,
    seen: &mut HashSet<String>,
) -> Result<(), ScenarioError> {
    if name.trim().is_empty() {
        return Err(invalid(field, "must not be empty"));
    }
    if name.len() > MAX_NAME_LEN {
        return Err(invalid(
            field,
            format!("at most {MAX_NAME_LEN} bytes, got {}", name.len()),
        ));
    }
    if !seen.insert(name.to_string()) {
        return Err(invalid(field, format!("duplicate name {name:?}")));
    }
    Ok(())
}

fn check_len(field: &str, what: &str, got: usize) -> Result<(), ScenarioError> {
    if got == 0 {
        return Err(invalid(field, format!("must list at least one {what}")));
    }
    if got > MAX_DIMENSION {
        // "species" is its own plural.
        let plural = if what.ends_with('s') {
            what.to_string()
        } else {
            format!("{what}s")
        };
        return Err(invalid(
            field,
            format!("at most {MAX_DIMENSION} {plural}, got {got}"),
        ));
    }
    Ok(())
}

fn check_values(field: &str, values: &[f64], expected: usize) -> Result<(), ScenarioError> {
    if values.len() != expected {
        return Err(invalid(
            field,
            format!(
                "expected {expected} values (one per trait), got {}",
                values.len()
            ),
        ));
    }
    for (u, v) in values.iter().enumerate() {
        check_number(&format!("{field}[{u}]"), *v)?;
    }
    Ok(())
}

/// Checks a number at `field`: finite and >= 0, as every mean, variance and requirement.
pub fn check_number(field: &str, v: f64) -> Result<(), ScenarioError> {
    if !(v.is_finite() && v >= 0.0) {
        return Err(invalid(
            field,
            format!("must be finite and >= 0, got {}", show(v)),
        ));
    }
    if v > MAX_AGGREGATE {
        return Err(invalid(
            field,
            format!("must be at most {MAX_AGGREGATE:e}, got {v:e}"),
        ));
    }
    Ok(())
}

/// Every aggregate a coalition can reach stays within `MAX_AGGREGATE`: per species
/// count x mean and count (or count^2, correlated) x variance, and their sums over species
/// per trait. Past it, sums would lose their exactness and z-values their meaning.
fn check_aggregates(
    prefix: &str,
    traits: &[String],
    model: VarianceModel,
    species: &[Species],
) -> Result<(), ScenarioError> {
    let weight_name = match model {
        VarianceModel::Independent => "count",
        VarianceModel::Correlated => "count^2",
    };
    for (u, name) in traits.iter().enumerate() {
        let (mut mean_total, mut var_total) = (0.0, 0.0);
        for (s, sp) in species.iter().enumerate() {
            let mean = sp.count as f64 * sp.mean[u];
            let var = variance_weight(model, sp.count) as f64 * sp.variance[u];
            for (what, total, weight) in [("mean", mean, "count"), ("variance", var, weight_name)] {
                if total > MAX_AGGREGATE {
                    return Err(invalid(
                        format!("{prefix}species[{s}].{what}[{u}]"),
                        format!(
                            "{weight} x {what} is {total:e} (count {}), at most {MAX_AGGREGATE:e}",
                            sp.count
                        ),
                    ));
                }
            }
            mean_total += mean;
            var_total += var;
        }
        for (what, total) in [("mean", mean_total), ("variance", var_total)] {
            if total > MAX_AGGREGATE {
                return Err(invalid(
                    format!("{prefix}traits[{u}]"),
                    format!(
                        "the {what} of trait {name:?} summed over all robots is {total:e}, at most {MAX_AGGREGATE:e}"
                    ),
                ));
            }
        }
    }
    Ok(())
}

fn validate(raw: RawScenario, prefix: &str) -> Result<Instance, ScenarioError> {
    let f = |s: &str| format!("{prefix}{s}");
    check_name(&f("name"), &raw.name, &mut HashSet::new())?;
    check_len(&f("traits"), "trait", raw.traits.len())?;
    let mut seen = HashSet::new();
    for (u, t) in raw.traits.iter().enumerate() {
        check_name(&f(&format!("traits[{u}]")), t, &mut seen)?;
    }
    let num_traits = raw.traits.len();

    check_len(&f("species"), "species", raw.species.len())?;
    let mut seen = HashSet::new();
    let mut species = Vec::with_capacity(raw.species.len());
    for (s, sp) in raw.species.into_iter().enumerate() {
        let at = |k: &str| f(&format!("species[{s}].{k}"));
        check_name(&at("name"), &sp.name, &mut seen)?;
        if !(0..=MAX_COUNT as i64).contains(&sp.count) {
            return Err(invalid(
                at("count"),
                format!("must be an integer in 0..={MAX_COUNT}, got {}", sp.count),
            ));
        }
        check_values(&at("mean"), &sp.mean, num_traits)?;
        check_values(&at("variance"), &sp.variance, num_traits)?;
        species.push(Species {
            name: sp.name,
            count: sp.count as u32,
            mean: sp.mean,
            variance: sp.variance,
        });
    }

    check_aggregates(prefix, &raw.traits, raw.variance_model, &species)?;

    check_len(&f("tasks"), "task", raw.tasks.len())?;
    let mut seen = HashSet::new();
    let mut tasks = Vec::with_capacity(raw.tasks.len());
    for (m, t) in raw.tasks.into_iter().enumerate() {
        let at = |k: &str| f(&format!("tasks[{m}].{k}"));
        check_name(&at("name"), &t.name, &mut seen)?;
        let requirement = match t.requirement {
            RawRequirement::All(values) => {
                check_values(&at("requirement"), &values, num_traits)?;
                values.into_iter().map(Some).collect()
            }
            RawRequirement::Named(table) => {
                let mut req = vec![None; num_traits];
                for (name, v) in table {
                    let field = at(&format!("requirement.{name}"));
                    let u = raw.traits.iter().position(|t| *t == name).ok_or_else(|| {
                        invalid(
                            &field,
                            format!("unknown trait {name:?} (traits are {:?})", raw.traits),
                        )
                    })?;
                    check_number(&field, v)?;
                    req[u] = Some(v);
                }
                req
            }
        };
        tasks.push(Task {
            name: t.name,
            requirement,
        });
    }

    if let Some(paper) = &raw.paper {
        for (method, result) in paper {
            if result.task_success.len() != tasks.len() {
                return Err(invalid(
                    f(&format!("paper.{method}.task_success")),
                    format!(
                        "expected {} values (one per task), got {}",
                        tasks.len(),
                        result.task_success.len()
                    ),
                ));
            }
        }
    }

    Ok(Instance {
        scenario: Scenario {
            name: raw.name,
            traits: raw.traits,
            variance_model: raw.variance_model,
            species,
            tasks,
        },
        paper: raw.paper,
        family: raw.family,
    })
}
