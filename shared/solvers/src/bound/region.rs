//! Where a branch of the search over species-to-task counts lies: per task, a box of the
//! coalitions it may take.

/// Per task, the box lo <= x <= hi its coalition lies in.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Region {
    lo: Vec<Vec<u32>>,
    hi: Vec<Vec<u32>>,
}

impl Region {
    /// Every coalition of every task: 0 to the species' counts.
    pub fn whole(tasks: usize, counts: &[u32]) -> Self {
        Region {
            lo: vec![vec![0; counts.len()]; tasks],
            hi: vec![counts.to_vec(); tasks],
        }
    }

    /// The lowest and highest coalition `task` may take.
    pub fn task(&self, task: usize) -> (&[u32], &[u32]) {
        (&self.lo[task], &self.hi[task])
    }

    pub fn contains(&self, task: usize, x: &[u32]) -> bool {
        let (lo, hi) = self.task(task);
        x.iter()
            .zip(lo.iter().zip(hi))
            .all(|(k, (a, b))| a <= k && k <= b)
    }

    /// The two halves of the region on `task`'s count of species `s`: at most `k`, and at
    /// least `k + 1` (`k` within its range, below its top).
    pub fn split(&self, task: usize, s: usize, k: u32) -> [Region; 2] {
        debug_assert!(self.lo[task][s] <= k && k < self.hi[task][s]);
        let (mut low, mut high) = (self.clone(), self.clone());
        low.hi[task][s] = k;
        high.lo[task][s] = k + 1;
        [low, high]
    }

    /// Whether the tasks' least coalitions together already need more than the counts.
    pub fn overfull(&self, counts: &[u32]) -> bool {
        (0..counts.len()).any(|s| self.lo.iter().map(|lo| lo[s]).sum::<u32>() > counts[s])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_split_covers_its_region_and_nothing_else() {
        let whole = Region::whole(2, &[3, 5]);
        let [low, high] = whole.split(1, 1, 2);
        for a in 0..=3 {
            for b in 0..=5 {
                let x = [a, b];
                assert!(whole.contains(1, &x));
                // Every coalition of task 1 lies in exactly one half; task 0 in both.
                assert_eq!(low.contains(1, &x) as u8 + high.contains(1, &x) as u8, 1);
                assert!(low.contains(0, &x) && high.contains(0, &x));
                assert_eq!(low.contains(1, &x), b <= 2);
            }
        }
        assert!(!high.overfull(&[3, 5]));
        // Both tasks forced to take at least 3 of species 1: 6 > 5.
        let [_, both] = high.split(0, 1, 2);
        assert!(both.overfull(&[3, 5]));
    }
}
