//! Species prices that prove a threshold unreachable, by column generation: a linear
//! program over coalitions already known to reach the threshold proposes the prices, and
//! each task's cheapest coalition at those prices either proves the threshold unreachable or
//! joins the program.
//!
//! The program only proposes; the proof is the priced check `sum_m min w.x_m > w.N`, with
//! lower bounds from the branch and bound, so a numerical slip in the program costs
//! tightness, never validity.

use super::coalitions::{Coalitions, Priced};
use super::region::Region;
use crate::Cancel;
use microlp::{ComparisonOp, OptimizationDirection, Problem};
use rata_proto::model::Scenario;
use rata_proto::success::task_log_success;
use std::collections::HashSet;
use std::sync::atomic::{AtomicUsize, Ordering};

/// Rounds of pricing and re-solving the program per threshold.
const ROUNDS_PER_THRESHOLD: usize = 200;

/// Coalitions found so far, per task, with their ln P_m: the program's columns. Kept across
/// thresholds, where each serves every threshold it reaches.
pub(super) struct Pool {
    columns: Vec<Vec<(Vec<u32>, f64)>>,
    seen: Vec<HashSet<Vec<u32>>>,
}

impl Pool {
    pub fn new(tasks: usize) -> Self {
        Pool {
            columns: vec![Vec::new(); tasks],
            seen: vec![HashSet::new(); tasks],
        }
    }

    /// Per task, its coalitions in the region that reach t; `None` if some task has none.
    fn reaching(&self, t: f64, region: &Region) -> Option<Vec<Vec<&Vec<u32>>>> {
        self.columns
            .iter()
            .enumerate()
            .map(|(task, columns)| {
                let reaching: Vec<&Vec<u32>> = columns
                    .iter()
                    .filter(|(x, value)| *value >= t && region.contains(task, x))
                    .map(|(x, _)| x)
                    .collect();
                (!reaching.is_empty()).then_some(reaching)
            })
            .collect()
    }

    /// Adds a coalition of `task`; false if it was there already.
    fn add(&mut self, scenario: &Scenario, task: usize, x: Vec<u32>) -> bool {
        if !self.seen[task].insert(x.clone()) {
            return false;
        }
        let value = task_log_success(scenario, task, &x);
        self.columns[task].push((x, value));
        true
    }
}

/// What the prices found at one threshold.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Verdict {
    /// Some price vector proves that no allocation gives every task ln P >= t.
    Unreachable,
    /// A mix of known coalitions that reach t fits the counts: no price vector can prove it.
    Fits,
    /// Neither, within the rounds, the node budget or the time.
    Unsettled,
}

/// Does some price vector prove that no allocation in the region gives every task
/// ln P >= t?
pub(super) fn prove_unreachable(
    scenario: &Scenario,
    tasks: &[Coalitions],
    t: f64,
    (pool, region): (&mut Pool, &Region),
    cancel: &Cancel,
) -> Verdict {
    let counts = scenario.counts();
    if region.overfull(&counts) {
        return Verdict::Unreachable;
    }
    let n: Vec<f64> = counts.iter().map(|&c| f64::from(c.max(1))).collect();
    // Without a column for every task the program is unbounded: start from prices inverse
    // to the counts (scarce species dear), w.N = 1.
    let mut w = match master(pool, t, &n, region) {
        // Known coalitions fit already (columns kept from other thresholds or parts).
        Some((value, _)) if value <= 1e-9 => return Verdict::Fits,
        Some((_, w)) => w,
        None => n.iter().map(|c| 1.0 / (c * n.len() as f64)).collect(),
    };
    for _ in 0..ROUNDS_PER_THRESHOLD {
        if cancel.is_set() {
            return Verdict::Unsettled;
        }
        let mut need = 0.0;
        let mut added = false;
        let (priced, opened) = price_all(tasks, &w, t, (&counts, region), cancel);
        cancel.charge(opened);
        for (task, priced) in priced.into_iter().enumerate() {
            match priced {
                // Some task can't reach t at all.
                None => return Verdict::Unreachable,
                Some(priced) => {
                    need += priced.lower;
                    if let Some(x) = priced.point {
                        added |= pool.add(scenario, task, x);
                    }
                }
            }
        }
        let supply: f64 = w.iter().zip(&n).map(|(p, c)| p * c).sum();
        if need > supply * (1.0 + 1e-9) + 1e-12 {
            return Verdict::Unreachable;
        }
        if !added {
            // The program's prices are as good as its columns allow, and they prove nothing.
            return Verdict::Unsettled;
        }
        match master(pool, t, &n, region) {
            Some((value, next)) if value > 1e-9 => w = next,
            // The known coalitions, mixed, fit the counts at t: prices can't prove it.
            Some(_) => return Verdict::Fits,
            None => return Verdict::Unsettled,
        }
    }
    Verdict::Unsettled
}

/// Every task's cheapest coalition at prices w, the tasks shared among the cores (each
/// answer is the task's own, whichever thread computes it).
fn price_all(
    tasks: &[Coalitions],
    w: &[f64],
    t: f64,
    (counts, region): (&[u32], &Region),
    cancel: &Cancel,
) -> (Vec<Option<Priced>>, u64) {
    let workers = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .min(tasks.len());
    if workers <= 1 {
        let each = tasks.iter().enumerate();
        let each = each.map(|(i, c)| c.min_cost(w, t, region.task(i), counts, cancel));
        return each.fold((Vec::new(), 0), |(mut out, n), (p, opened)| {
            out.push(p);
            (out, n + opened)
        });
    }
    let next = AtomicUsize::new(0);
    let work = || {
        let mut done = Vec::new();
        loop {
            let i = next.fetch_add(1, Ordering::Relaxed);
            let Some(task) = tasks.get(i) else { break done };
            done.push((i, task.min_cost(w, t, region.task(i), counts, cancel)));
        }
    };
    let mut out = vec![None; tasks.len()];
    let mut opened = 0;
    std::thread::scope(|scope| {
        let helpers: Vec<_> = (1..workers).map(|_| scope.spawn(work)).collect();
        let mine = work();
        for (i, (priced, n)) in helpers
            .into_iter()
            .flat_map(|h| h.join().expect("a pricing thread panicked"))
            .chain(mine)
        {
            out[i] = priced;
            opened += n;
        }
    });
    (out, opened)
}

/// The program over the pool's coalitions in the region that reach t, in prices scaled by the counts
/// (v_s = w_s N_s, so its coefficients lie in [0, 1]):
///   maximize sum_m pi_m - sum_s v_s  s.t.  pi_m <= sum_s v_s x_s / N_s for every column x of
///   task m,  sum_s v_s <= 1,  v >= 0.
/// Its value is > 0 exactly when no mix of those coalitions fits the counts. Returns the
/// value and the prices w; `None` if some task has no column or the solver fails.
fn master(pool: &Pool, t: f64, n: &[f64], region: &Region) -> Option<(f64, Vec<f64>)> {
    let mut lp = Problem::new(OptimizationDirection::Maximize);
    let v: Vec<_> = n.iter().map(|_| lp.add_var(-1.0, (0.0, 1.0))).collect();
    for reaching in pool.reaching(t, region)? {
        let pi = lp.add_var(1.0, (f64::NEG_INFINITY, f64::INFINITY));
        for x in reaching {
            let mut row = vec![(pi, 1.0)];
            row.extend(
                v.iter()
                    .zip(x)
                    .zip(n)
                    .map(|((&v, &k), c)| (v, -f64::from(k) / c)),
            );
            lp.add_constraint(&row, ComparisonOp::Le, 0.0);
        }
    }
    let all: Vec<_> = v.iter().map(|&v| (v, 1.0)).collect();
    lp.add_constraint(&all, ComparisonOp::Le, 1.0);
    let solution = lp.solve().ok()?.into_solution().ok()?;
    let w = v
        .iter()
        .zip(n)
        .map(|(&v, c)| solution.var_value(v).max(0.0) / c)
        .collect();
    Some((solution.objective(), w))
}

/// Per task, its coalitions in the mix and their weights, heaviest first.
pub(super) type Mix = Vec<Vec<(f64, Vec<u32>)>>;

/// The mix of the pool's coalitions in the region that reach t which overfills the counts
/// least: per task, the coalitions it mixes, with their weights, and the largest share by
/// which it overfills a species' count (0 where it fits). `None` if some task has no
/// coalition there (or the program fails).
pub(super) fn mixture(pool: &Pool, t: f64, counts: &[u32], region: &Region) -> Option<(Mix, f64)> {
    let n: Vec<f64> = counts.iter().map(|&c| f64::from(c.max(1))).collect();
    let mut lp = Problem::new(OptimizationDirection::Minimize);
    let over = lp.add_var(1.0, (0.0, f64::INFINITY));
    let mut weights = Vec::new();
    let mut use_of: Vec<Vec<(microlp::Variable, f64)>> = vec![Vec::new(); n.len()];
    for reaching in pool.reaching(t, region)? {
        let vars: Vec<_> = reaching
            .iter()
            .map(|_| lp.add_var(0.0, (0.0, 1.0)))
            .collect();
        let one: Vec<_> = vars.iter().map(|&v| (v, 1.0)).collect();
        lp.add_constraint(&one, ComparisonOp::Eq, 1.0);
        for (&v, x) in vars.iter().zip(&reaching) {
            for (s, &k) in x.iter().enumerate() {
                use_of[s].push((v, f64::from(k) / n[s]));
            }
        }
        weights.push((vars, reaching));
    }
    for row in &mut use_of {
        row.push((over, -1.0));
        lp.add_constraint(&*row, ComparisonOp::Le, 1.0);
    }
    let solution = lp.solve().ok()?.into_solution().ok()?;
    let mix = weights
        .iter()
        .map(|(vars, xs)| {
            let mut used: Vec<(f64, Vec<u32>)> = vars
                .iter()
                .zip(xs)
                .map(|(&v, x)| (solution.var_value(v), (*x).clone()))
                .filter(|(w, _)| *w > 1e-9)
                .collect();
            used.sort_by(|a, b| b.0.total_cmp(&a.0));
            used
        })
        .collect();
    Some((mix, solution.var_value(over)))
}
