//! A certified upper bound on the max-min optimum where the exact methods can't reach: prices
//! on species (Lagrangian duality on the robot counts).
//!
//! For a threshold t let F_m(t) be the coalitions x <= N with ln P_m(x) >= t. If t were
//! reachable, some x_1..x_M with x_m in F_m(t) would have sum_m x_m <= N, so for every price
//! vector w >= 0, sum_m w.x_m <= w.N. Hence one w with sum_m min_{x in F_m(t)} w.x > w.N proves
//! that no allocation reaches t: the optimum's min ln P is below t.
//!
//! Each min_{x in F_m(t)} w.x is bounded from below by best-first branch and bound over boxes
//! of robot-count vectors: a box is discarded only if an upper bound on ln P_m over it
//! (`Coalitions::upper`) is below t, so what is left bounds the minimum from below even when
//! the node budget stops the search early. The prices are found by projected subgradient
//! ascent, the threshold by bisection. Nothing here is a heuristic *claim*: a step either
//! proves infeasibility or proves nothing.

use super::Cancel;
use crate::model::{Scenario, VarianceModel};
use crate::success::{task_log_success, trait_log_success, variance_weight};
use std::cmp::Ordering;
use std::collections::BinaryHeap;

/// Boxes each branch and bound may open before it answers with the lower bound it has.
const NODES_PER_SEARCH: usize = 4_000;
/// Price vectors tried per threshold.
const PRICE_STEPS: usize = 24;
/// Bisection steps over the threshold.
const THRESHOLD_STEPS: usize = 40;

/// A certified upper bound on the optimum's min ln P_m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bound {
    pub min_log_success: f64,
    /// Bisection steps done (each either proved its threshold unreachable or not).
    pub steps: u32,
}

impl Bound {
    pub const METHOD: &'static str = "species prices";
}

/// One task's coalitions: bounds over boxes of robot-count vectors.
struct Coalitions<'a> {
    scenario: &'a Scenario,
    task: usize,
}

impl Coalitions<'_> {
    /// An upper bound on ln P_m over every coalition lo <= x <= hi, trait by trait: the
    /// largest mean, over the smallest spread when that mean covers the requirement and the
    /// largest spread when it falls short (ln Phi rises with z).
    fn upper(&self, lo: &[u32], hi: &[u32]) -> f64 {
        let sc = self.scenario;
        let mut total = 0.0;
        for (u, req) in sc.tasks[self.task].requirement.iter().enumerate() {
            let Some(req) = *req else { continue };
            let (mut mean, mut var_lo, mut var_hi) = (0.0, 0.0, 0.0);
            for (s, sp) in sc.species.iter().enumerate() {
                let mu = sp.mean[u];
                mean += mu * f64::from(if mu > 0.0 { hi[s] } else { lo[s] });
                var_lo += sp.variance[u] * weight(sc.variance_model, lo[s]);
                var_hi += sp.variance[u] * weight(sc.variance_model, hi[s]);
            }
            // Rounding slack: the exact sums (`fixed`) may differ from these in the last bits.
            mean += 1e-12 * (1.0 + mean.abs());
            let var = if mean >= req { var_lo } else { var_hi };
            total += trait_log_success(mean, var, req);
            if total == f64::NEG_INFINITY {
                break;
            }
        }
        total
    }

    /// A lower bound on min w.x over coalitions with ln P_m >= t, and the cheapest point or
    /// box corner found (for the price step). `None` if no coalition reaches t.
    fn min_cost(&self, w: &[f64], t: f64, counts: &[u32]) -> Option<(f64, Vec<u32>)> {
        let slack = 1e-9 * (1.0 + t.abs());
        let cost = |x: &[u32]| -> f64 { x.iter().zip(w).map(|(&n, &p)| p * f64::from(n)).sum() };
        let mut open = BinaryHeap::new();
        let root = Node {
            cost: 0.0,
            width: counts.iter().map(|&c| u64::from(c)).sum(),
            lo: vec![0; counts.len()],
            hi: counts.to_vec(),
        };
        if self.upper(&root.lo, &root.hi) < t - slack {
            return None;
        }
        open.push(root);
        for _ in 0..NODES_PER_SEARCH {
            let node = open.pop()?;
            // Best first: nothing left is cheaper than this corner, so if it reaches t, it is
            // the minimum.
            if task_log_success(self.scenario, self.task, &node.lo) >= t {
                return Some((node.cost, node.lo));
            }
            if node.width == 0 {
                continue;
            }
            for (lo, hi) in node.split(w) {
                if self.upper(&lo, &hi) >= t - slack {
                    let width = lo.iter().zip(&hi).map(|(a, b)| u64::from(b - a)).sum();
                    open.push(Node {
                        cost: cost(&lo),
                        width,
                        lo,
                        hi,
                    });
                }
            }
        }
        open.pop().map(|n| (n.cost, n.lo))
    }
}

fn weight(model: VarianceModel, x: u32) -> f64 {
    variance_weight(model, x) as f64
}

/// A box of coalitions, ordered cheapest corner first, then smallest (deepest) first.
struct Node {
    cost: f64,
    width: u64,
    lo: Vec<u32>,
    hi: Vec<u32>,
}

impl Node {
    /// Halve the box along the species whose range costs most (the widest, among free ones).
    fn split(&self, w: &[f64]) -> [(Vec<u32>, Vec<u32>); 2] {
        let span = |s: usize| f64::from(self.hi[s] - self.lo[s]);
        let key = |s: usize| (w[s] * span(s), span(s));
        let s = (0..self.lo.len())
            .filter(|&s| self.hi[s] > self.lo[s])
            .max_by(|&a, &b| key(a).partial_cmp(&key(b)).unwrap_or(Ordering::Equal))
            .expect("a box of width > 0 has a free species");
        let mid = self.lo[s] + (self.hi[s] - self.lo[s]) / 2;
        let (mut low_hi, mut high_lo) = (self.hi.clone(), self.lo.clone());
        low_hi[s] = mid;
        high_lo[s] = mid + 1;
        [(self.lo.clone(), low_hi), (high_lo, self.hi.clone())]
    }
}

impl PartialEq for Node {
    fn eq(&self, other: &Self) -> bool {
        self.cmp(other) == Ordering::Equal
    }
}
impl Eq for Node {}
impl PartialOrd for Node {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Node {
    // BinaryHeap pops the greatest: the greatest here is the cheapest, then the narrowest.
    fn cmp(&self, other: &Self) -> Ordering {
        other
            .cost
            .total_cmp(&self.cost)
            .then(other.width.cmp(&self.width))
            .then_with(|| other.lo.cmp(&self.lo))
    }
}

/// Does some price vector prove that no allocation gives every task ln P >= t?
fn proves_unreachable(scenario: &Scenario, t: f64, cancel: &Cancel) -> bool {
    let counts = scenario.counts();
    let s = counts.len();
    let tasks: Vec<Coalitions> = (0..scenario.num_tasks())
        .map(|task| Coalitions { scenario, task })
        .collect();
    // Scarce species first: prices inversely proportional to the counts.
    let inverse: Vec<f64> = counts.iter().map(|&c| 1.0 / f64::from(c.max(1))).collect();
    let mut w = normalized(inverse);
    for step in 0..PRICE_STEPS {
        if cancel.is_set() {
            return false;
        }
        let mut need = 0.0;
        let mut used = vec![0.0; s];
        for task in &tasks {
            match task.min_cost(&w, t, &counts) {
                // Some task can't reach t at all.
                None => return true,
                Some((c, x)) => {
                    need += c;
                    used.iter_mut()
                        .zip(&x)
                        .for_each(|(u, &n)| *u += f64::from(n));
                }
            }
        }
        let supply: f64 = w.iter().zip(&counts).map(|(p, &n)| p * f64::from(n)).sum();
        if need > supply * (1.0 + 1e-9) + 1e-9 {
            return true;
        }
        // Subgradient of sum_m min w.x - w.N: what the cheapest coalitions use beyond N.
        let g: Vec<f64> = used
            .iter()
            .zip(&counts)
            .map(|(u, &n)| (u - f64::from(n)) / f64::from(n.max(1)))
            .collect();
        let norm = g.iter().map(|v| v * v).sum::<f64>().sqrt();
        if norm == 0.0 {
            return false;
        }
        let rate = 0.5 / (1.0 + step as f64).sqrt();
        w = normalized(
            w.iter()
                .zip(&g)
                .map(|(p, d)| (p + rate * d / norm).max(0.0))
                .collect(),
        );
    }
    false
}

fn normalized(mut w: Vec<f64>) -> Vec<f64> {
    let total: f64 = w.iter().sum();
    if total > 0.0 {
        w.iter_mut().for_each(|p| *p /= total);
    } else {
        let n = w.len() as f64;
        w.iter_mut().for_each(|p| *p = 1.0 / n);
    }
    w
}

/// A certified upper bound on the optimum's min ln P_m, given a value some allocation is
/// known to reach (`reached`, e.g. greedy's): bisection between it and the bound every task
/// has on its own with all the robots.
pub fn certify(scenario: &Scenario, reached: f64, cancel: &Cancel) -> Bound {
    let counts = scenario.counts();
    let zero = vec![0; counts.len()];
    let alone = (0..scenario.num_tasks())
        .map(|task| Coalitions { scenario, task }.upper(&zero, &counts))
        .fold(0.0, f64::min);
    let mut unreachable = alone;
    let mut lo = reached.min(alone);
    if lo == f64::NEG_INFINITY {
        // Nothing reached: start from a value far below any finite log-success.
        lo = unreachable.min(0.0) - 1e6;
    }
    let mut steps = 0;
    for _ in 0..THRESHOLD_STEPS {
        if cancel.is_set() || unreachable - lo <= 1e-6 * (1.0 + unreachable.abs()) {
            break;
        }
        let t = 0.5 * (lo + unreachable);
        // A step cut short by the deadline proved nothing: it is not counted.
        let proved = proves_unreachable(scenario, t, cancel);
        if cancel.is_set() && !proved {
            break;
        }
        steps += 1;
        if proved {
            unreachable = t;
        } else {
            lo = t;
        }
    }
    Bound {
        min_log_success: unreachable,
        steps,
    }
}
