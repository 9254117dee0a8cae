//! Missions: a swarm that lives through events. A mission file names a scenario and lists
//! events (robots lost, leaving or joining, robots observing their own traits, requirements
//! changed, tasks added or removed), each at a
//! time after the first allocation is confirmed or once the previous repair has settled.
//! Planning resolves every event against the swarm as it will stand (which robots, chosen
//! by the mission's seed; the tasks after it), so a bad mission is refused before anything
//! starts and the same mission plays the same way on every run and transport.

mod file;
mod plan;
pub mod report;

pub use file::{MAX_EVENTS, load, parse};
pub use plan::attrition;
use plan::plan_events;

use rata_proto::coalition::{Roster, Slot};
use rata_proto::model::{Scenario, Species};
use serde::Serialize;

/// When an event happens.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum When {
    /// This many milliseconds after the first allocation is confirmed (an event whose time
    /// comes while a repair runs waits for it to settle).
    AtMs(u64),
    /// As soon as the previous repair has settled.
    Settled,
}

/// How lost robots go.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum How {
    /// Their processes are killed (SIGKILL; a thread robot stops without a word).
    Killed,
    /// Each is asked to leave, says goodbye and exits.
    Leaving,
}

/// What an event does to the swarm, resolved.
#[derive(Debug, Clone, PartialEq)]
pub enum Change {
    /// These robots (ascending ids) go.
    Lose {
        /// The robots lost, by id.
        robots: Vec<u32>,
        /// Killed (SIGKILL of the process) or leaving (asked, with a goodbye).
        how: How,
    },
    /// These robots (ascending ids, past every robot before them) join: new processes
    /// that register into the running swarm.
    Join {
        /// The new robots' ids, reserved from the start.
        robots: Vec<u32>,
    },
    /// These robots (ascending ids) measure their own traits once more, with noise of
    /// standard deviation `noise`, and update their beliefs; the roster follows.
    Observe {
        /// The robots that measure themselves, by id.
        robots: Vec<u32>,
        /// The measurement noise's standard deviation.
        noise: f64,
    },
    /// The tasks change to the step's situation's: a robot at task m goes to
    /// `task_map[m]` (None: that task is gone).
    Revise {
        /// Old task index to new.
        task_map: Vec<Option<usize>>,
    },
}

impl Change {
    /// The slots it leaves, nothing done: lost robots gone, joining ones out, robots of a
    /// removed task out.
    pub fn damage(&self, before: &[Slot]) -> Vec<Slot> {
        let mut slots = before.to_vec();
        match self {
            Change::Lose { robots, .. } => {
                robots.iter().for_each(|&r| slots[r as usize] = Slot::Gone)
            }
            Change::Join { robots } => robots.iter().for_each(|&r| slots[r as usize] = Slot::Out),
            Change::Observe { .. } => {}
            Change::Revise { task_map } => slots.iter_mut().for_each(|s| *s = s.remapped(task_map)),
        }
        slots
    }
}

/// `situation` with its species counted from the robots alive: robot i, of species
/// `species_of[i]`, where `alive(i)`.
pub fn recounted(
    situation: &Scenario,
    species_of: &[u16],
    alive: impl Fn(usize) -> bool,
) -> Scenario {
    let mut sc = situation.clone();
    sc.species.iter_mut().for_each(|sp| sp.count = 0);
    for (i, &s) in species_of.iter().enumerate() {
        if alive(i) {
            sc.species[s as usize].count += 1;
        }
    }
    sc
}

/// The situation robots in `slots` stand in: `situation`'s tasks, the robots not gone.
/// Robots lost outside the plan (a fault) count as they are, not as planned.
pub fn situation_of(situation: &Scenario, species_of: &[u16], slots: &[Slot]) -> Scenario {
    recounted(situation, species_of, |i| slots[i] != Slot::Gone)
}

/// The situation as the swarm sees it, the robots in `slots` believing what `roster` says:
/// `situation`'s tasks and the robots not gone, with the species of every robot. While
/// every robot believes its species' prior, these are `situation`'s species, recounted.
/// Once robots have observed themselves (each its own belief), each class of robots that
/// believe alike is a species of its own, in the order robot ids first show them: the
/// optimum of that scenario is the optimum over what the robots believe.
pub fn believed_situation(
    situation: &Scenario,
    roster: &Roster,
    slots: &[Slot],
) -> (Scenario, Vec<u16>) {
    let n = roster.num_robots();
    let species_of: Vec<u16> = (0..n).map(|i| roster.belief(i).species).collect();
    let prior = |c: &rata_proto::coalition::Belief| {
        let sp = &situation.species[c.species as usize];
        c.mean == sp.mean && c.variance == sp.variance
    };
    if roster.classes.iter().all(prior) {
        return (situation_of(situation, &species_of, slots), species_of);
    }
    let species = roster.classes.iter().enumerate().map(|(k, c)| Species {
        name: format!("{} ({k})", situation.species[c.species as usize].name),
        count: 0,
        mean: c.mean.clone(),
        variance: c.variance.clone(),
    });
    let mut sc = Scenario {
        species: species.collect(),
        ..situation.clone()
    };
    let class_of: Vec<u16> = roster.class_of.iter().map(|&c| c as u16).collect();
    for (i, &c) in class_of.iter().enumerate() {
        if slots[i] != Slot::Gone {
            sc.species[c as usize].count += 1;
        }
    }
    (sc, class_of)
}

/// One event, resolved against the swarm as it stands when it comes.
#[derive(Debug, Clone)]
pub struct Step {
    /// Its place in the mission (0-based).
    pub index: usize,
    /// The event's kind as the file names it (`lose`, `join`, `require`, `add_task`,
    /// `remove_task`).
    pub kind: &'static str,
    /// What it does, in words.
    pub label: String,
    /// When it is due: ms after the first allocation, or once the last repair settled.
    pub when: When,
    /// What it does to the swarm, resolved to robot ids and tasks.
    pub change: Change,
    /// The situation after it: the scenario's species with the robots left, and the
    /// tasks as they are then.
    pub situation: Scenario,
}

/// A mission ready to play: its scenario, seed and resolved events.
#[derive(Debug, Clone)]
pub struct Plan {
    /// The mission's name (its file's stem, or the generator's description).
    pub name: String,
    /// The swarm at the start.
    pub scenario: Scenario,
    /// The seed of the robots' traits and of the events' choices.
    pub seed: u64,
    /// The events, in order.
    pub steps: Vec<Step>,
    /// The species of every robot the mission ever has: the start's (numbered species by
    /// species), then those that join, in the order they do.
    pub robots: Vec<u16>,
}

impl Plan {
    /// Robots at the start (those after them join later).
    pub fn initial(&self) -> usize {
        self.scenario.species.iter().map(|s| s.count as usize).sum()
    }
}

impl Plan {
    /// Most tasks the swarm ever has (what the transport's roster messages must hold).
    pub fn max_tasks(&self) -> usize {
        let during = self.steps.iter().map(|s| s.situation.num_tasks());
        during.fold(self.scenario.num_tasks(), usize::max)
    }
}

/// Why a mission cannot be played: its file, its scenario, or an event's field.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MissionError {
    /// The file could not be read.
    #[error(transparent)]
    Read(rata_solvers::scenario::ScenarioError),
    /// The file is not TOML of the mission's shape.
    #[error("{path}: {message}")]
    Parse {
        /// The file.
        path: String,
        /// The parser's message, with line and column.
        message: String,
    },
    /// Its scenario is not valid.
    #[error("scenario: {0}")]
    Scenario(#[source] rata_solvers::scenario::ScenarioError),
    /// A field of the mission holds a value it cannot take.
    #[error("{field}: {message}")]
    Invalid {
        /// The field (`event[2] (lose).count`).
        field: String,
        /// What is wrong with its value.
        message: String,
    },
}

fn invalid(field: impl Into<String>, message: impl Into<String>) -> MissionError {
    MissionError::Invalid {
        field: field.into(),
        message: message.into(),
    }
}
