//! The paper's model: species with Gaussian traits, tasks with trait requirements, and an
//! assignment X (tasks x species) of robot counts.

use serde::{Deserialize, Serialize};
use std::fmt;

/// How a coalition's trait variance grows with its members.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum VarianceModel {
    /// Each robot's traits are sampled on their own: Var = sum_s x_s var_s.
    #[default]
    Independent,
    /// The paper's eq. 3, robots of a species move together: Var = sum_s x_s^2 var_s.
    Correlated,
}

impl fmt::Display for VarianceModel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            VarianceModel::Independent => "independent",
            VarianceModel::Correlated => "correlated",
        })
    }
}

impl std::str::FromStr for VarianceModel {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "independent" => Ok(VarianceModel::Independent),
            "correlated" => Ok(VarianceModel::Correlated),
            _ => Err(format!(
                "unknown variance model {s:?} (independent or correlated)"
            )),
        }
    }
}

/// A robot species: how many robots, and each trait's Gaussian mean and variance per robot.
#[derive(Debug, Clone, PartialEq)]
pub struct Species {
    /// The species' name, as scenarios and tables show it.
    pub name: String,
    /// Robots of the species.
    pub count: u32,
    /// Trait means, one per trait.
    pub mean: Vec<f64>,
    /// Trait variances, one per trait.
    pub variance: Vec<f64>,
}

/// A task: the minimum aggregate of each trait its coalition must reach.
#[derive(Debug, Clone, PartialEq)]
pub struct Task {
    /// The task's name.
    pub name: String,
    /// Minimum aggregate per trait; `None` leaves the trait unconstrained.
    pub requirement: Vec<Option<f64>>,
}

impl Task {
    /// Whether aggregate traits `totals` (one per trait) meet every requirement.
    pub fn is_met_by(&self, totals: &[f64]) -> bool {
        self.requirement
            .iter()
            .zip(totals)
            .all(|(req, t)| req.is_none_or(|r| *t >= r))
    }
}

/// A scenario: traits, species, tasks and the variance model (the paper's S, U and M).
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// The scenario's name.
    pub name: String,
    /// The traits' names; every per-trait vector has one entry per trait, in this order.
    pub traits: Vec<String>,
    /// How a coalition's variance grows with its members.
    pub variance_model: VarianceModel,
    /// The species.
    pub species: Vec<Species>,
    /// The tasks.
    pub tasks: Vec<Task>,
}

impl Scenario {
    /// Traits (U).
    pub fn num_traits(&self) -> usize {
        self.traits.len()
    }
    /// Species (S).
    pub fn num_species(&self) -> usize {
        self.species.len()
    }
    /// Tasks (M).
    pub fn num_tasks(&self) -> usize {
        self.tasks.len()
    }
    /// Robots per species.
    pub fn counts(&self) -> Vec<u32> {
        self.species.iter().map(|s| s.count).collect()
    }
    /// Robots in all.
    pub fn num_robots(&self) -> u32 {
        self.species.iter().map(|s| s.count).sum()
    }
}

/// X: how many robots of each species go to each task (rows tasks, columns species).
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct Assignment {
    species: usize,
    counts: Vec<u32>,
}

impl Assignment {
    /// No robot anywhere: `tasks` x `species` zeros.
    pub fn empty(tasks: usize, species: usize) -> Self {
        Assignment {
            species,
            counts: vec![0; tasks * species],
        }
    }

    /// From nested rows; every row must have the same length.
    pub fn from_rows(rows: &[Vec<u32>]) -> Result<Self, String> {
        let species = rows.first().map_or(0, Vec::len);
        if let Some((m, r)) = rows.iter().enumerate().find(|(_, r)| r.len() != species) {
            return Err(format!(
                "row {m} has {} entries, row 0 has {species}",
                r.len()
            ));
        }
        Ok(Assignment {
            species,
            counts: rows.concat(),
        })
    }

    /// Tasks (rows).
    pub fn num_tasks(&self) -> usize {
        self.counts.len().checked_div(self.species).unwrap_or(0)
    }
    /// Species (columns).
    pub fn num_species(&self) -> usize {
        self.species
    }
    /// Robots of `species` at `task`.
    pub fn get(&self, task: usize, species: usize) -> u32 {
        self.counts[task * self.species + species]
    }
    /// Sets the robots of `species` at `task` to `n`.
    pub fn set(&mut self, task: usize, species: usize, n: u32) {
        self.counts[task * self.species + species] = n;
    }
    /// Adds `delta` (possibly negative) robots of `species` at `task`.
    pub fn add(&mut self, task: usize, species: usize, delta: i64) {
        let c = &mut self.counts[task * self.species + species];
        *c = (*c as i64 + delta) as u32;
    }
    /// Task m's coalition: robots per species.
    pub fn coalition(&self, task: usize) -> &[u32] {
        &self.counts[task * self.species..(task + 1) * self.species]
    }
    /// The rows (one per task), as nested vectors.
    pub fn rows(&self) -> Vec<Vec<u32>> {
        self.counts
            .chunks(self.species.max(1))
            .map(<[u32]>::to_vec)
            .collect()
    }
    /// Robots of a species used over all tasks.
    pub fn used(&self, species: usize) -> u32 {
        (0..self.num_tasks()).map(|m| self.get(m, species)).sum()
    }

    /// Shape matches the scenario and no species is over-used.
    pub fn check(&self, scenario: &Scenario) -> Result<(), String> {
        if self.num_tasks() != scenario.num_tasks() || self.species != scenario.num_species() {
            return Err(format!(
                "expected {} rows (tasks) of {} entries (species), got {} rows of {}",
                scenario.num_tasks(),
                scenario.num_species(),
                self.num_tasks(),
                self.species
            ));
        }
        for (s, sp) in scenario.species.iter().enumerate() {
            let used = self.used(s);
            if used > sp.count {
                return Err(format!(
                    "species '{}' (column {s}) is given {used} robots, has {}",
                    sp.name, sp.count
                ));
            }
        }
        Ok(())
    }
}

impl fmt::Display for Assignment {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{}",
            serde_json::to_string(&self.rows()).map_err(|_| fmt::Error)?
        )
    }
}

impl Serialize for Assignment {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        self.rows().serialize(s)
    }
}

/// A number as an error message shows it: as written for ordinary magnitudes, in e
/// notation for huge or tiny ones (1e300 rather than 301 digits).
pub fn show(v: f64) -> String {
    if v != 0.0 && v.is_finite() && !(1e-4..1e9).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        v.to_string()
    }
}

/// The emergency-response scenario of the paper (its Robotarium experiment): two species,
/// two traits, two tasks, variances as printed in its text. `scenarios/emergency-response.toml`
/// holds the same, and a test checks that the two agree.
pub fn emergency_response() -> Scenario {
    let species = |name: &str, count, mean: [f64; 2], variance: [f64; 2]| Species {
        name: name.into(),
        count,
        mean: mean.to_vec(),
        variance: variance.to_vec(),
    };
    let task = |name: &str, requirement: [f64; 2]| Task {
        name: name.into(),
        requirement: requirement.map(Some).to_vec(),
    };
    Scenario {
        name: "emergency-response".into(),
        traits: vec!["water".into(), "payload".into()],
        variance_model: VarianceModel::Independent,
        species: vec![
            species("species-1", 6, [2.0, 1.0], [0.5, 1.0]),
            species("species-2", 9, [1.0, 2.0], [1.0, 0.5]),
        ],
        tasks: vec![task("task-1", [11.0, 0.0]), task("task-2", [0.0, 14.0])],
    }
}
