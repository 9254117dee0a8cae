//! The exact leximin optimum at swarm scale, by thresholds.
//!
//! For a threshold t, can every task reach ln P >= t at once? Per task, the coalitions that
//! reach it (F(t)) matter only through their minimal ones, and the robots left over can
//! stay unassigned, so the question is whether minimal coalitions a_m of F_m(t), one per
//! task, fit together: sum_m a_m <= counts. Feasibility of a chain of tasks is a Minkowski
//! sum of up-sets, computed as min-plus convolutions of staircases (`staircase`).
//! Feasibility only falls as t rises, so the max-min value is found by bisection over the
//! values the tasks' log-successes take (`table`).
//!
//! Leximin, as the dynamic program gives it, by levels: with the max-min value t found, a
//! task that cannot rise above t while every other stays at t or more is at t in every
//! allocation that keeps the minimum: it is fixed there, and the rest maximize their own
//! minimum, and so on. If no single task is such a bottleneck (some task must stay at t,
//! but not always the same one), each is tried in turn and the leximin best kept.

mod minplus;
mod staircase;
mod table;

pub use minplus::uses_avx512;
pub use table::Geometry;

use super::{Cancel, SolveError};
use minplus::min_plus;
use rata_proto::model::{Assignment, Scenario};
use rata_proto::objective::{Leximin, cmp_sorted};
use staircase::{Height, Staircase};
use std::cmp::Ordering;
use table::Table;

/// Candidate thresholds held at once; beyond it the bisection narrows by sampled pivots.
const MAX_CANDIDATES: usize = 1 << 22;

/// The pairs a feasibility test's convolutions cost at threshold `t`, as a fraction of
/// plane x rows per convolution (the tasks' mean): counted on the table, built here. The
/// estimate's constants guess this from the plane's dimensions alone, and missed it by up
/// to 19x on families they were not fitted on (docs/design/exact.md). The tests'
/// thresholds lie between a heuristic's floor and the optimum; at the floor it was within
/// 1.9x of whole solves' counts.
pub fn pair_fraction(scenario: &Scenario, geometry: &Geometry, t: f64) -> f64 {
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let table = Table::new(scenario, geometry, threads);
    let rows = geometry.plane_size / geometry.radix.first().copied().unwrap_or(1);
    let tasks = scenario.num_tasks();
    let pairs: f64 = (0..tasks)
        .map(|m| Staircase::new(geometry, &table.values[m], t).pairs)
        .sum();
    pairs / tasks as f64 / (geometry.plane_size as f64 * rows as f64)
}

/// The leximin-optimal allocation. `lower` is an allocation's sorted task values known to
/// be reachable (a heuristic's), or empty.
pub fn solve(
    scenario: &Scenario,
    lower: &[f64],
    cancel: &Cancel,
) -> Result<Assignment, SolveError> {
    let counts = scenario.counts();
    let geometry = Geometry::new(&counts, usize::MAX >> 4).ok_or(SolveError::TooLarge {
        states: counts.iter().map(|&c| c as f64 + 1.0).product(),
    })?;
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let table = Table::new(scenario, &geometry, threads);
    let mut solver = Solver {
        geometry: &geometry,
        table: &table,
        cancel,
        threads,
    };
    let floor = lower.first().copied().unwrap_or(f64::NEG_INFINITY);
    let levels = solver.refine(vec![None; scenario.num_tasks()], floor)?;
    solver.allocation(&levels)
}

struct Solver<'a> {
    geometry: &'a Geometry,
    table: &'a Table,
    cancel: &'a Cancel<'a>,
    threads: usize,
}

impl Solver<'_> {
    fn staircase(&self, task: usize, t: f64) -> Staircase {
        Staircase::new(self.geometry, &self.table.values[task], t)
    }

    /// The staircases of several tasks, on the solver's threads when they are large.
    fn staircases(&self, tasks: &[(usize, f64)]) -> Vec<Staircase> {
        if self.threads < 2 || tasks.len() < 2 || self.geometry.points() < 1 << 16 {
            return tasks.iter().map(|&(m, t)| self.staircase(m, t)).collect();
        }
        let per = tasks.len().div_ceil(self.threads);
        std::thread::scope(|scope| {
            let parts: Vec<_> = tasks
                .chunks(per)
                .map(|part| {
                    scope.spawn(move || {
                        part.iter()
                            .map(|&(m, t)| self.staircase(m, t))
                            .collect::<Vec<_>>()
                    })
                })
                .collect();
            parts
                .into_iter()
                .flat_map(|p| p.join().expect("a staircase thread panicked"))
                .collect()
        })
    }

    fn check(&self) -> Result<(), SolveError> {
        if self.cancel.is_set() {
            Err(SolveError::Cancelled)
        } else {
            Ok(())
        }
    }

    /// Heights of the robots that can serve every task of `stairs` at once, onto `base`
    /// (the heights of what later tasks need; None: nothing).
    fn serve(
        &self,
        stairs: &[&Staircase],
        base: Option<&[Height]>,
    ) -> Result<Vec<Height>, SolveError> {
        let (mut heights, rest) = match (base, stairs.split_last()) {
            (Some(b), _) => (b.to_vec(), stairs),
            (None, Some((last, rest))) => (last.closure.clone(), rest),
            (None, None) => return Ok(vec![0; self.geometry.plane_size]),
        };
        for s in rest.iter().rev() {
            self.check()?;
            heights = min_plus(self.geometry, &s.corners, &heights, self.threads);
        }
        Ok(heights)
    }

    /// Whether a minimal coalition of `first` leaves robots of `rest` heights.
    fn fits(&self, first: &Staircase, rest: &[Height]) -> bool {
        let (top, tallest) = (self.geometry.plane_size - 1, self.geometry.height - 1);
        first
            .corners
            .iter()
            .any(|&(q, h)| rest[top - q as usize] as usize + h as usize <= tallest)
    }

    /// Whether the tasks can all reach their thresholds, given the heights `fixed` that
    /// the fixed tasks need.
    fn feasible(
        &self,
        tasks: &[(usize, f64)],
        fixed: Option<&[Height]>,
    ) -> Result<bool, SolveError> {
        let mut stairs = self.staircases(tasks);
        if stairs.iter().any(|s| s.corners.is_empty()) {
            return Ok(false);
        }
        // The costliest first (it is only looked up), the next costliest last (its
        // closure is free when nothing is fixed).
        stairs.sort_by(|a, b| b.work.total_cmp(&a.work));
        if fixed.is_none() && stairs.len() > 2 {
            let second = stairs.remove(1);
            stairs.push(second);
        }
        let (first, rest) = stairs.split_first().expect("at least one task");
        let rest: Vec<&Staircase> = rest.iter().collect();
        let heights = self.serve(&rest, fixed)?;
        Ok(self.fits(first, &heights))
    }

    /// The leximin levels of every task, given those fixed in `level`, when every free task
    /// can reach `floor` together.
    fn refine(&mut self, level: Vec<Option<f64>>, floor: f64) -> Result<Vec<f64>, SolveError> {
        let free: Vec<usize> = (0..level.len()).filter(|&m| level[m].is_none()).collect();
        if free.is_empty() {
            return Ok(level.into_iter().map(|l| l.expect("all fixed")).collect());
        }
        let fixed_levels: Vec<(usize, f64)> = (0..level.len())
            .filter_map(|m| level[m].map(|t| (m, t)))
            .collect();
        let fixed_stairs = self.staircases(&fixed_levels);
        let fixed_refs: Vec<&Staircase> = fixed_stairs.iter().collect();
        let fixed = match fixed_refs.is_empty() {
            true => None,
            false => Some(self.serve(&fixed_refs, None)?),
        };
        let t = self.max_threshold(&free, floor, fixed.as_deref())?;
        let mut blocked = Vec::new();
        for &j in &free {
            let raised: Vec<(usize, f64)> = free
                .iter()
                .map(|&m| (m, if m == j { t.next_up() } else { t }))
                .collect();
            if !self.feasible(&raised, fixed.as_deref())? {
                blocked.push(j);
            }
        }
        if !blocked.is_empty() {
            let mut level = level;
            blocked.iter().for_each(|&j| level[j] = Some(t));
            return self.refine(level, t);
        }
        // Some task stays at t, but not always the same one: try each.
        let mut best: Option<Vec<f64>> = None;
        for &j in &free {
            let mut tried = level.clone();
            tried[j] = Some(t);
            let levels = self.refine(tried, t)?;
            let better = best.as_ref().is_none_or(|b| {
                cmp_sorted(&Leximin::new(&levels).0, &Leximin::new(b).0) == Ordering::Greater
            });
            if better {
                best = Some(levels);
            }
        }
        Ok(best.expect("free tasks"))
    }

    /// The largest value t, at least `floor`, that every task of `free` can reach at once.
    fn max_threshold(
        &self,
        free: &[usize],
        floor: f64,
        fixed: Option<&[Height]>,
    ) -> Result<f64, SolveError> {
        let test = |t: f64| {
            let tasks: Vec<(usize, f64)> = free.iter().map(|&m| (m, t)).collect();
            self.feasible(&tasks, fixed)
        };
        let values = || {
            free.iter()
                .flat_map(|&m| self.table.values[m].iter().copied())
        };
        let (mut lo, mut hi) = (floor, f64::INFINITY);
        loop {
            let inside = |v: f64| v > lo && v < hi;
            let count = values().filter(|&v| inside(v)).count();
            if count <= MAX_CANDIDATES {
                break;
            }
            // Too many to hold: a pivot from a sample of them.
            let every = count / 4096;
            let mut sample: Vec<f64> = values().filter(|&v| inside(v)).step_by(every).collect();
            let mid = sample.len() / 2;
            let pivot = *sample.select_nth_unstable_by(mid, f64::total_cmp).1;
            if test(pivot)? {
                lo = pivot;
            } else {
                hi = pivot;
            }
        }
        let mut candidates: Vec<f64> = values().filter(|&v| v > lo && v < hi).collect();
        while !candidates.is_empty() {
            let mid = candidates.len() / 2;
            let pivot = *candidates.select_nth_unstable_by(mid, f64::total_cmp).1;
            if test(pivot)? {
                lo = pivot;
                candidates.drain(..=mid);
                candidates.retain(|&v| v > pivot);
            } else {
                candidates.truncate(mid);
                candidates.retain(|&v| v < pivot);
            }
        }
        Ok(lo)
    }

    /// An allocation that gives every task its level.
    fn allocation(&self, levels: &[f64]) -> Result<Assignment, SolveError> {
        let g = self.geometry;
        let all: Vec<(usize, f64)> = levels.iter().copied().enumerate().collect();
        let stairs = self.staircases(&all);
        // needs[k]: heights of what tasks k.. need (needs[M]: nothing).
        let m = levels.len();
        let mut needs: Vec<Vec<Height>> = vec![vec![0; g.plane_size]];
        for k in (0..m).rev() {
            let onto = needs.last().expect("seeded");
            self.check()?;
            let next = min_plus(g, &stairs[k].corners, onto, self.threads);
            needs.push(next);
        }
        needs.reverse();
        let mut left = g.counts.clone();
        let mut assignment = Assignment::empty(m, g.counts.len());
        for k in 0..m {
            let corner = stairs[k].corners.iter().find_map(|&(q, h)| {
                let x = g.coalition(q as usize, h as usize);
                let fits = x.iter().zip(&left).all(|(a, b)| a <= b);
                let rest: Vec<u32> = x
                    .iter()
                    .zip(&left)
                    .map(|(a, b)| b.saturating_sub(*a))
                    .collect();
                let serves = needs[k + 1][g.plane_index(&rest)] as u32 <= rest[g.height_species];
                (fits && serves).then_some(x)
            });
            let x = corner.expect("levels that are feasible together");
            for (s, (&a, l)) in x.iter().zip(left.iter_mut()).enumerate() {
                assignment.set(k, s, a);
                *l -= a;
            }
        }
        Ok(assignment)
    }
}
