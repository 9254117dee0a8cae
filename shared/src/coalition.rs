//! Robot-level coalitions: what every bidder knows (the roster of beliefs and the board of
//! who is where) and the task log-success of a coalition with one robot in or out.
//!
//! Task values are always summed from scratch over members in robot-id order, so a value a
//! robot predicts in its bid is bit-identical to the one the next board shows: awards that
//! improve by prediction improve in fact, and the auction terminates.

use crate::model::{Scenario, VarianceModel};
use crate::success::task_log_success_of;
use serde::{Deserialize, Serialize};

/// What a robot believes of its own traits (Gaussian, per trait).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Belief {
    pub species: u16,
    pub mean: Vec<f64>,
    pub variance: Vec<f64>,
}

/// Where a robot is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub enum Slot {
    /// In no coalition.
    Out,
    Task(u16),
    /// Dropped from the auction (died or stopped answering).
    Gone,
}

impl Slot {
    pub fn task(self) -> Option<usize> {
        match self {
            Slot::Task(m) => Some(m as usize),
            _ => None,
        }
    }
}

/// The static part every bidder knows: tasks, variance model and every robot's belief.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Roster {
    pub variance_model: VarianceModel,
    pub num_species: u16,
    /// Per task, the requirement per trait (None: unconstrained).
    pub requirement: Vec<Vec<Option<f64>>>,
    /// Robot i's belief; robot ids are indices into this list.
    pub beliefs: Vec<Belief>,
}

impl Roster {
    /// Prior knowledge: every robot believes its species' distribution; ids in species order.
    pub fn prior(scenario: &Scenario) -> Self {
        let mut beliefs = Vec::new();
        for (s, sp) in scenario.species.iter().enumerate() {
            for _ in 0..sp.count {
                beliefs.push(Belief {
                    species: s as u16,
                    mean: sp.mean.clone(),
                    variance: sp.variance.clone(),
                });
            }
        }
        Roster::new(scenario, beliefs)
    }

    pub fn new(scenario: &Scenario, beliefs: Vec<Belief>) -> Self {
        Roster {
            variance_model: scenario.variance_model,
            num_species: scenario.num_species() as u16,
            requirement: scenario
                .tasks
                .iter()
                .map(|t| t.requirement.clone())
                .collect(),
            beliefs,
        }
    }

    pub fn num_tasks(&self) -> usize {
        self.requirement.len()
    }
    pub fn num_traits(&self) -> usize {
        self.requirement.first().map_or(0, Vec::len)
    }
    pub fn num_robots(&self) -> usize {
        self.beliefs.len()
    }

    /// Two robots whose exchange changes nothing (same belief): swaps between them are skipped.
    pub fn interchangeable(&self, a: usize, b: usize) -> bool {
        self.beliefs[a] == self.beliefs[b]
    }

    /// ln P of task m with the members `members` (ascending ids).
    pub fn coalition_value(&self, m: usize, members: impl Iterator<Item = usize>) -> f64 {
        let u = self.num_traits();
        let mut mean = vec![0.0; u];
        let mut var = vec![0.0; u];
        let mut per_species = vec![0u32; self.num_species as usize];
        let mut species_variance: Vec<Option<&[f64]>> = vec![None; self.num_species as usize];
        for i in members {
            let b = &self.beliefs[i];
            mean.iter_mut().zip(&b.mean).for_each(|(a, v)| *a += v);
            match self.variance_model {
                VarianceModel::Independent => {
                    var.iter_mut().zip(&b.variance).for_each(|(a, v)| *a += v);
                }
                VarianceModel::Correlated => {
                    per_species[b.species as usize] += 1;
                    species_variance[b.species as usize].get_or_insert(&b.variance);
                }
            }
        }
        if self.variance_model == VarianceModel::Correlated {
            for (s, &n) in per_species.iter().enumerate() {
                if let Some(v) = species_variance[s] {
                    let w = (n as f64) * (n as f64);
                    var.iter_mut().zip(v).for_each(|(a, v)| *a += w * v);
                }
            }
        }
        task_log_success_of(&self.requirement[m], &mean, &var)
    }
}

/// Members of a task in ascending id order, with one robot excluded and one included.
pub fn members_with<'a>(
    members: &'a [usize],
    exclude: Option<usize>,
    include: Option<usize>,
) -> impl Iterator<Item = usize> + 'a {
    let mut inc = include;
    let mut it = members
        .iter()
        .copied()
        .filter(move |&i| Some(i) != exclude)
        .peekable();
    std::iter::from_fn(move || match (inc, it.peek().copied()) {
        (Some(a), Some(b)) if a < b => inc.take(),
        (Some(_), None) => inc.take(),
        _ => it.next(),
    })
}

/// The allocation as every bidder is shown it in a round.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Board {
    pub slots: Vec<Slot>,
    /// Aggregate mean and variance per task and trait (tasks x traits, row-major).
    pub mean: Vec<f64>,
    pub variance: Vec<f64>,
    /// Robots per task and species (tasks x species): what the correlated model needs.
    pub species_counts: Vec<u32>,
    pub task_log_success: Vec<f64>,
}

impl Board {
    pub fn compute(roster: &Roster, slots: Vec<Slot>) -> Self {
        let (m_count, u, s) = (
            roster.num_tasks(),
            roster.num_traits(),
            roster.num_species as usize,
        );
        let members = members_by_task(m_count, &slots);
        let mut mean = vec![0.0; m_count * u];
        let mut variance = vec![0.0; m_count * u];
        let mut species_counts = vec![0u32; m_count * s];
        for (m, list) in members.iter().enumerate() {
            for &i in list {
                let b = &roster.beliefs[i];
                species_counts[m * s + b.species as usize] += 1;
                for t in 0..u {
                    mean[m * u + t] += b.mean[t];
                    if roster.variance_model == VarianceModel::Independent {
                        variance[m * u + t] += b.variance[t];
                    }
                }
            }
            if roster.variance_model == VarianceModel::Correlated {
                for sp in 0..s {
                    let n = species_counts[m * s + sp] as f64;
                    if let Some(v) = list
                        .iter()
                        .map(|&i| &roster.beliefs[i])
                        .find(|b| b.species as usize == sp)
                    {
                        for t in 0..u {
                            variance[m * u + t] += n * n * v.variance[t];
                        }
                    }
                }
            }
        }
        let task_log_success = (0..m_count)
            .map(|m| roster.coalition_value(m, members[m].iter().copied()))
            .collect();
        Board {
            slots,
            mean,
            variance,
            species_counts,
            task_log_success,
        }
    }

    pub fn members(&self, num_tasks: usize) -> Vec<Vec<usize>> {
        members_by_task(num_tasks, &self.slots)
    }
}

pub fn members_by_task(num_tasks: usize, slots: &[Slot]) -> Vec<Vec<usize>> {
    let mut members = vec![Vec::new(); num_tasks];
    for (i, slot) in slots.iter().enumerate() {
        if let Some(m) = slot.task() {
            members[m].push(i);
        }
    }
    members
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn members_with_keeps_id_order() {
        let m = [1, 4, 7];
        let got: Vec<_> = members_with(&m, Some(4), Some(5)).collect();
        assert_eq!(got, vec![1, 5, 7]);
        let got: Vec<_> = members_with(&m, None, Some(9)).collect();
        assert_eq!(got, vec![1, 4, 7, 9]);
        let got: Vec<_> = members_with(&m, Some(1), Some(0)).collect();
        assert_eq!(got, vec![0, 4, 7]);
        let got: Vec<_> = members_with(&[], None, None).collect();
        assert!(got.is_empty());
    }
}
