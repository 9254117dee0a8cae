//! Branch and bound over species-to-task counts: what closes the gap the prices leave.
//!
//! The species-price bound is the optimum of the problem with each task's coalitions
//! convexified. Where the best mix has a task mixing two coalitions, the bound may lie above
//! every allocation (the integrality gap). To prove a threshold t unreachable where prices
//! alone can't, the region of allocations is split on a mixed task's count of one species
//! (at most k, or at least k + 1, k the mix's mean rounded down: each half loses one of the
//! mixed coalitions), until prices prove every part unreachable. A part whose known
//! coalitions still fit yields allocations (from its mix, polished); one that beats the
//! allocation in hand raises t, and every part proved before stays proved (F_m(t) only
//! shrinks as t rises).

use super::coalitions::Coalitions;
use super::prices::{self, Mix, Pool, Verdict};
use super::region::Region;
use super::{BRANCH_GAP as GAP, InHand, allocate};
use crate::Cancel;
use rata_proto::model::Scenario;

/// Parts of the region priced at most: past it, the branch proves nothing.
const MAX_PARTS: usize = 1_000;

/// The parts of the region not yet proved unreachable: a search cut by the deadline can be
/// resumed (after the bisection, with the time it left), every part proved before staying
/// proved at the higher threshold a better allocation brings.
pub(super) struct Branch {
    open: Vec<Region>,
    parts: usize,
    /// Parts priced at most (`MAX_PARTS`).
    limit: usize,
    /// The search met a part it cannot split (or a program that failed): resuming it is
    /// pointless.
    stuck: bool,
}

impl Branch {
    pub fn new(tasks: usize, counts: &[u32]) -> Self {
        Branch {
            open: vec![Region::whole(tasks, counts)],
            parts: 0,
            limit: MAX_PARTS,
            stuck: false,
        }
    }

    /// Whether resuming the search could still prove something.
    pub fn resumable(&self) -> bool {
        !self.stuck && !self.open.is_empty() && self.parts < self.limit
    }

    /// A threshold no allocation reaches, `GAP` above the allocation in hand (which the
    /// search may improve), if prices prove it on every part of a split of the region within
    /// `MAX_PARTS` parts and the time; `None` otherwise, with the parts left open kept for a
    /// later call. Never above `ceiling`, the threshold already proved.
    pub fn close(
        &mut self,
        scenario: &Scenario,
        tasks: &[Coalitions],
        (pool, in_hand): (&mut Pool, &mut InHand),
        ceiling: f64,
        cancel: &Cancel,
    ) -> Option<f64> {
        let counts = scenario.counts();
        let mut t = in_hand.value() + GAP;
        while let Some(region) = self.open.pop() {
            if t >= ceiling {
                self.open.push(region);
                return Some(ceiling);
            }
            if self.parts >= self.limit || cancel.is_set() {
                self.open.push(region);
                return None;
            }
            self.parts += 1;
            let verdict = prices::prove_unreachable(scenario, tasks, t, (pool, &region), cancel);
            if verdict == Verdict::Unreachable {
                continue;
            }
            // Known coalitions fit, or come within the pricing's slack of fitting (the prices
            // stalled, or the deadline cut them): either way the mix that overfills least shows
            // where to split.
            let Some((mix, over)) = prices::mixture(pool, t, &counts, &region) else {
                return self.stop(region);
            };
            if over <= 1e-9 && in_hand.offer(allocate(scenario, &mix, cancel)) {
                // A better allocation: the threshold rises, and this part is tried again.
                t = t.max(in_hand.value() + GAP);
                self.open.push(region);
                continue;
            }
            // A fitting mix of one coalition per task would have been an allocation reaching t.
            let Some((task, s, k)) = fractional(&mix) else {
                return self.stop(region);
            };
            self.open.extend(region.split(task, s, k).into_iter().rev());
        }
        Some(t)
    }

    fn stop(&mut self, region: Region) -> Option<f64> {
        self.open.push(region);
        self.stuck = true;
        None
    }
}

/// Where to split: the mixed task and species whose coalitions' counts differ most, at the
/// mix's mean count rounded down (so both halves lose a coalition of the mix).
fn fractional(mix: &Mix) -> Option<(usize, usize, u32)> {
    let mut pick: Option<(u32, usize, usize, u32)> = None;
    for (task, used) in mix.iter().enumerate().filter(|(_, used)| used.len() > 1) {
        let total: f64 = used.iter().map(|(w, _)| w).sum();
        for s in 0..used[0].1.len() {
            let (lo, hi) = used.iter().fold((u32::MAX, 0), |(lo, hi), (_, x)| {
                (lo.min(x[s]), hi.max(x[s]))
            });
            if hi > lo && pick.is_none_or(|(spread, ..)| hi - lo > spread) {
                let mean = used.iter().map(|(w, x)| w * f64::from(x[s])).sum::<f64>() / total;
                let k = ((mean + 1e-9).floor() as u32).clamp(lo, hi - 1);
                pick = Some((hi - lo, task, s, k));
            }
        }
    }
    pick.map(|(_, task, s, k)| (task, s, k))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_branch_cut_short_resumes_where_it_stopped() {
        use crate::generate::{Family, instance};
        use crate::{Method, Options, solve};
        // 250 robots of 4 species: prices alone leave the integrality gap, the branch
        // splits it into parts.
        let sc = instance(Family::Swarm, 1, 0, 250);
        let reached = solve(&sc, Method::GreedyRestarts, &Options::default())
            .unwrap()
            .min_log_success();
        let (m, counts) = (sc.num_tasks(), sc.counts());
        let tasks: Vec<Coalitions> = (0..m).map(|task| Coalitions::new(&sc, task)).collect();
        let alone = super::super::alone(&tasks, &counts);
        let fresh = || {
            (
                Pool::new(m),
                InHand {
                    given: reached,
                    best: None,
                },
            )
        };
        let never = Cancel::never();
        let (mut pool, mut in_hand) = fresh();
        let mut whole = Branch::new(m, &counts);
        let t = whole.close(&sc, &tasks, (&mut pool, &mut in_hand), alone, &never);
        assert!(t.is_some(), "{t:?}");
        assert_eq!(whole.parts, 7);
        // Cut after 3 parts, then resumed: the same proof, part for part.
        let (mut pool, mut in_hand) = fresh();
        let mut cut = Branch::new(m, &counts);
        cut.limit = 3;
        assert_eq!(
            cut.close(&sc, &tasks, (&mut pool, &mut in_hand), alone, &never),
            None
        );
        assert!(!cut.resumable() && cut.parts == 3);
        cut.limit = MAX_PARTS;
        assert!(cut.resumable());
        assert_eq!(
            cut.close(&sc, &tasks, (&mut pool, &mut in_hand), alone, &never),
            t
        );
        assert_eq!(cut.parts, whole.parts);
    }

    #[test]
    fn it_splits_the_mixed_task_where_its_coalitions_differ_most() {
        // Task 0 takes one coalition; task 1 mixes two that differ by 1 in species 0 and by
        // 4 in species 1 (mean 0.25 * 2 + 0.75 * 6 = 5).
        let mix: Mix = vec![
            vec![(1.0, vec![2, 2])],
            vec![(0.75, vec![3, 6]), (0.25, vec![4, 2])],
        ];
        assert_eq!(fractional(&mix), Some((1, 1, 5)));
        // One coalition per task: nothing to split.
        assert_eq!(fractional(&vec![vec![(1.0, vec![2, 2])]]), None);
    }
}
