//! Exact integer optimization of a per-task score over assignments, by dynamic programming
//! over the robots left: V_m(r) = best over x <= r of combine(f_m(x), V_{m+1}(r - x)).
//! Exact for any combination under which a common part never changes the order of two
//! values: sums (the baselines) and leximin (the risk-adaptive objective).

use super::lattice::Lattice;
use super::{Cancel, SolveError};
use rata_proto::model::Assignment;
use std::cmp::Ordering;

/// Lattice points at most: choices are stored as u32 indices. (What a solve may cost is
/// the budget's business: see `cost`.)
pub const MAX_STATES: usize = u32::MAX as usize;

/// How per-task scores combine into an allocation's value; larger is better.
pub trait Combine {
    /// Length of a value covering `tasks` tasks.
    fn width(&self, tasks: usize) -> usize;
    /// out = value of a task scoring `f` together with the later tasks' value `rest`.
    fn combine(&self, f: f64, rest: &[f64], out: &mut [f64]);
    /// The objective's order on two values (greater is better).
    fn cmp(&self, a: &[f64], b: &[f64]) -> Ordering;
    /// False only if combine(f, rest) surely does not beat `best` (a cheap prune).
    fn may_beat(&self, _f: f64, _rest: &[f64], _best: &[f64]) -> bool {
        true
    }
}

/// Work the DP will do, for the size check.
pub fn work_estimate(lattice: &Lattice, tasks: usize, table_cost: f64) -> f64 {
    let s = lattice.size as f64;
    let middle = tasks.saturating_sub(2) as f64 * lattice.pairs();
    s * tasks as f64 * table_cost + middle + s * (lattice.counts.len() as f64 + 1.0)
}

/// Solves max over X of the combined score; `score(m, x)` is task m's score of coalition x.
/// Ties are broken deterministically: a candidate replaces the best only if strictly better.
pub fn solve<C: Combine>(
    counts: &[u32],
    tasks: usize,
    combine: &C,
    score: impl Fn(usize, &[u32]) -> f64,
    cancel: &Cancel,
) -> Result<Assignment, SolveError> {
    let too_large = || SolveError::TooLarge {
        states: counts.iter().map(|&c| c as f64 + 1.0).product(),
    };
    let lattice = Lattice::new(counts, MAX_STATES).ok_or_else(too_large)?;
    let (n, s) = (lattice.size, counts.len());
    let mut x = vec![0u32; s];

    // f_m(x) for every task and coalition.
    let mut table = vec![0.0; tasks * n];
    for i in 0..n {
        lattice.decode(i, &mut x);
        for m in 0..tasks {
            table[m * n + i] = score(m, &x);
        }
    }

    // value[m] holds V_m over the lattice (layer 0 only at r = counts); choice[m] its argmax x.
    let mut value: Vec<Vec<f64>> = vec![Vec::new(); tasks];
    let mut choice: Vec<Vec<u32>> = vec![Vec::new(); tasks];
    let last = tasks - 1;

    // Last task alone: a best-below sweep (each r takes x = r or the best of r - e_k).
    {
        let f = &table[last * n..(last + 1) * n];
        let mut best = vec![0u32; n];
        for r in 0..n {
            lattice.decode(r, &mut x);
            let mut arg = r as u32;
            for k in 0..s {
                if x[k] > 0 {
                    let cand = best[r - lattice.strides[k]];
                    if combine.cmp(&[f[cand as usize]], &[f[arg as usize]]) == Ordering::Greater {
                        arg = cand;
                    }
                }
            }
            best[r] = arg;
        }
        let w = combine.width(1);
        let mut v = vec![0.0; n * w];
        for r in 0..n {
            combine.combine(f[best[r] as usize], &[], &mut v[r * w..(r + 1) * w]);
        }
        value[last] = v;
        choice[last] = best;
    }

    let mut digits = vec![0u32; s];
    for m in (0..last).rev() {
        let f = &table[m * n..(m + 1) * n];
        let (w, w_rest) = (combine.width(tasks - m), combine.width(tasks - m - 1));
        let rest_value = &value[m + 1];
        let targets: Vec<usize> = if m == 0 {
            vec![n - 1]
        } else {
            (0..n).collect()
        };
        let mut v = vec![0.0; targets.len() * w];
        let mut arg = vec![0u32; targets.len()];
        let mut cand = vec![0.0; w];
        let mut best = vec![0.0; w];
        for (slot, &r) in targets.iter().enumerate() {
            if slot % 1024 == 0 && cancel.is_set() {
                return Err(SolveError::Cancelled);
            }
            lattice.decode(r, &mut x);
            let mut best_x = usize::MAX;
            lattice.for_each_below(&x, &mut digits, |xi| {
                let rest = &rest_value[(r - xi) * w_rest..(r - xi + 1) * w_rest];
                if best_x != usize::MAX && !combine.may_beat(f[xi], rest, &best) {
                    return;
                }
                combine.combine(f[xi], rest, &mut cand);
                if best_x == usize::MAX || combine.cmp(&cand, &best) == Ordering::Greater {
                    best.copy_from_slice(&cand);
                    best_x = xi;
                }
            });
            v[slot * w..(slot + 1) * w].copy_from_slice(&best);
            arg[slot] = best_x as u32;
        }
        value[m] = v;
        choice[m] = arg;
    }

    // Walk the choices forward from all robots available.
    let mut assignment = Assignment::empty(tasks, s);
    let mut r = n - 1;
    for m in 0..tasks {
        let xi = if m == 0 && tasks > 1 {
            choice[0][0]
        } else {
            choice[m][r]
        } as usize;
        lattice.decode(xi, &mut x);
        for (k, &c) in x.iter().enumerate() {
            assignment.set(m, k, c);
        }
        r -= xi;
    }
    Ok(assignment)
}

/// Leximin over task log-successes: values are ascending-sorted vectors.
pub struct LeximinCombine;

impl Combine for LeximinCombine {
    fn width(&self, tasks: usize) -> usize {
        tasks
    }
    #[inline]
    fn combine(&self, f: f64, rest: &[f64], out: &mut [f64]) {
        let pos = rest.partition_point(|&v| v < f);
        out[..pos].copy_from_slice(&rest[..pos]);
        out[pos] = f;
        out[pos + 1..].copy_from_slice(&rest[pos..]);
    }
    #[inline]
    fn cmp(&self, a: &[f64], b: &[f64]) -> Ordering {
        rata_proto::objective::cmp_sorted(a, b)
    }
    #[inline]
    fn may_beat(&self, f: f64, rest: &[f64], best: &[f64]) -> bool {
        let lowest = rest.first().map_or(f, |&r| r.min(f));
        lowest >= best[0]
    }
}

/// A sum of per-task scores (the baselines' negated costs).
pub struct SumCombine;

impl Combine for SumCombine {
    fn width(&self, _tasks: usize) -> usize {
        1
    }
    #[inline]
    fn combine(&self, f: f64, rest: &[f64], out: &mut [f64]) {
        out[0] = f + rest.first().copied().unwrap_or(0.0);
    }
    #[inline]
    fn cmp(&self, a: &[f64], b: &[f64]) -> Ordering {
        a[0].total_cmp(&b[0])
    }
}
