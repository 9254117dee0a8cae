//! Local search over robot counts: k robots of one species (k = 1, 2, 4, ...) move between
//! two slots (a task or the unassigned pool), or two groups of k trade slots, while the
//! allocation's leximin of ln P improves. From greedy's allocation, the reference's way to
//! a feasible allocation close to the bound at swarm scale: greedy moves one robot at a time,
//! so a change of 50 robots of a species is 50 improving steps for it, each of which must
//! improve on its own, and a trade of whole groups is often none.

use super::Cancel;
use rata_proto::model::{Assignment, Scenario};
use rata_proto::objective::cmp_sorted;
use rata_proto::success::task_log_success;
use std::cmp::Ordering;

/// Passes over every move at most (each applies every improving move it meets).
const MAX_PASSES: usize = 10_000;

/// One slot: a task, or the robots left out.
#[derive(Clone, Copy, PartialEq)]
enum Slot {
    Task(usize),
    Out,
}

struct Search<'a> {
    scenario: &'a Scenario,
    x: Assignment,
    log_success: Vec<f64>,
    sorted: Vec<f64>,
}

impl Search<'_> {
    fn held(&self, slot: Slot, s: usize) -> u32 {
        match slot {
            Slot::Task(m) => self.x.get(m, s),
            Slot::Out => self.scenario.species[s].count - self.x.used(s),
        }
    }

    /// Applies the moves (species, from, to, robots) if the leximin improves; else leaves
    /// the allocation as it was.
    fn try_moves(&mut self, moves: &[(usize, Slot, Slot, u32)]) -> bool {
        if moves.iter().any(|&(s, from, _, k)| self.held(from, s) < k) {
            return false;
        }
        let apply = |x: &mut Assignment, sign: i64| {
            for &(s, from, to, k) in moves {
                let k = sign * i64::from(k);
                if let Slot::Task(m) = from {
                    x.add(m, s, -k);
                }
                if let Slot::Task(m) = to {
                    x.add(m, s, k);
                }
            }
        };
        apply(&mut self.x, 1);
        let mut values = self.log_success.clone();
        for &(_, from, to, _) in moves {
            for slot in [from, to] {
                if let Slot::Task(m) = slot {
                    values[m] = task_log_success(self.scenario, m, self.x.coalition(m));
                }
            }
        }
        let mut sorted = values.clone();
        sorted.sort_by(f64::total_cmp);
        if cmp_sorted(&sorted, &self.sorted) == Ordering::Greater {
            self.log_success = values;
            self.sorted = sorted;
            true
        } else {
            apply(&mut self.x, -1);
            false
        }
    }
}

/// The allocation reached from `start` by improving moves and trades of groups of robots.
pub fn polish(scenario: &Scenario, start: &Assignment, cancel: &Cancel) -> Assignment {
    let log_success: Vec<f64> = (0..scenario.num_tasks())
        .map(|m| task_log_success(scenario, m, start.coalition(m)))
        .collect();
    let mut sorted = log_success.clone();
    sorted.sort_by(f64::total_cmp);
    let mut search = Search {
        scenario,
        x: start.clone(),
        log_success,
        sorted,
    };
    let slots: Vec<Slot> = (0..scenario.num_tasks())
        .map(Slot::Task)
        .chain([Slot::Out])
        .collect();
    let species = scenario.num_species();
    let most = scenario
        .species
        .iter()
        .map(|sp| sp.count)
        .max()
        .unwrap_or(0);
    // Largest groups first: big changes while they pay, then finer ones.
    let sizes: Vec<u32> = std::iter::successors(Some(1u32), |k| k.checked_mul(2))
        .take_while(|&k| k <= most)
        .collect::<Vec<_>>()
        .into_iter()
        .rev()
        .collect();
    for _ in 0..MAX_PASSES {
        if cancel.is_set() {
            break;
        }
        let mut improved = false;
        for &k in &sizes {
            for s in 0..species {
                for &a in &slots {
                    for &b in slots.iter().filter(|&&b| b != a) {
                        improved |= search.try_moves(&[(s, a, b, k)]);
                    }
                }
            }
        }
        if !improved {
            // Trades: k of species p from a to b for k of species q from b to a.
            'trades: for &k in &sizes {
                for p in 0..species {
                    for q in (0..species).filter(|&q| q != p) {
                        for (i, &a) in slots.iter().enumerate() {
                            for &b in &slots[i + 1..] {
                                if search.try_moves(&[(p, a, b, k), (q, b, a, k)]) {
                                    improved = true;
                                    break 'trades;
                                }
                            }
                        }
                    }
                }
            }
        }
        if !improved {
            break;
        }
    }
    search.x
}

#[cfg(test)]
mod tests {
    use super::*;
    use rata_proto::success::assignment_log_success;

    fn leximin(scenario: &Scenario, x: &Assignment) -> Vec<f64> {
        let mut v = assignment_log_success(scenario, x);
        v.sort_by(f64::total_cmp);
        v
    }

    #[test]
    fn it_only_improves_and_fills_an_empty_allocation() {
        let sc = crate::scenario::emergency_response();
        let empty = Assignment::empty(sc.num_tasks(), sc.num_species());
        let x = polish(&sc, &empty, &Cancel::never());
        x.check(&sc).unwrap();
        assert_eq!(
            cmp_sorted(&leximin(&sc, &x), &leximin(&sc, &empty)),
            Ordering::Greater
        );
        // A fixed point: polishing again changes nothing.
        assert_eq!(polish(&sc, &x, &Cancel::never()), x);
    }
}
