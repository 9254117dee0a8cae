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
use crate::model::Scenario;
use crate::solvers::Cancel;

/// Parts of the region priced at most: past it, the branch proves nothing.
const MAX_PARTS: usize = 1_000;

/// A threshold no allocation reaches, `GAP` above the allocation in hand (which the search
/// may improve), if prices prove it on every part of a split of the region within
/// `MAX_PARTS` parts and the time; `None` otherwise. Never above `ceiling`, the threshold
/// already proved.
pub(super) fn close(
    scenario: &Scenario,
    tasks: &[Coalitions],
    (pool, in_hand): (&mut Pool, &mut InHand),
    ceiling: f64,
    cancel: &Cancel,
) -> Option<f64> {
    let counts = scenario.counts();
    let mut t = in_hand.value() + GAP;
    let mut open = vec![Region::whole(tasks.len(), &counts)];
    let mut parts = 0;
    while let Some(region) = open.pop() {
        if t >= ceiling {
            return Some(ceiling);
        }
        parts += 1;
        if parts > MAX_PARTS || cancel.is_set() {
            return None;
        }
        if prices::prove_unreachable(scenario, tasks, t, (pool, &region), cancel)
            == Verdict::Unreachable
        {
            continue;
        }
        // Known coalitions fit, or come within the pricing's slack of fitting (the prices
        // stalled): either way the mix that overfills least shows where to split.
        let (mix, over) = prices::mixture(pool, t, &counts, &region)?;
        if over <= 1e-9 && in_hand.offer(allocate(scenario, &mix, cancel)) {
            // A better allocation: the threshold rises, and this part is tried again.
            t = t.max(in_hand.value() + GAP);
            open.push(region);
            continue;
        }
        // A fitting mix of one coalition per task would have been an allocation reaching t.
        let (task, s, k) = fractional(&mix)?;
        open.extend(region.split(task, s, k).into_iter().rev());
    }
    Some(t)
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
