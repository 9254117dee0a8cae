//! One task's coalitions at a threshold: the cheapest one at given species prices, by
//! best-first branch and bound over boxes of robot-count vectors.

use super::log_phi_bounds;
use crate::Cancel;
use rata_proto::model::{Scenario, VarianceModel};
use rata_proto::normal::log_phi;
use rata_proto::success::variance_weight;
use std::cmp::Ordering;
use std::collections::BinaryHeap;

/// Boxes one search may open before it answers with the lower bound it has. Searches at
/// 2000 robots of 4 species close in a few thousand (measured).
pub(super) const NODES_PER_SEARCH: usize = 200_000;

/// The cheapest coalition at some prices, as far as the search got.
#[derive(Debug, Clone)]
pub(super) struct Priced {
    /// A lower bound on min w.x over the coalitions x <= N with ln P_m(x) >= t.
    pub lower: f64,
    /// A coalition reaching t at cost `lower`: the minimum, if the search closed.
    pub point: Option<Vec<u32>>,
}

/// One task's coalitions: ln P_m in floating point, and bounds on it over boxes of
/// robot-count vectors.
pub(super) struct Coalitions {
    model: VarianceModel,
    /// The required traits: requirement, and each species' mean and variance in it.
    traits: Vec<(f64, Vec<f64>, Vec<f64>)>,
    /// Per required trait, the species with variance by mean per variance, highest first
    /// (the order `z_max` adds them in).
    by_ratio: Vec<Vec<usize>>,
}

impl Coalitions {
    pub fn new(scenario: &Scenario, task: usize) -> Self {
        let traits: Vec<(f64, Vec<f64>, Vec<f64>)> = scenario.tasks[task]
            .requirement
            .iter()
            .enumerate()
            .filter_map(|(u, req)| {
                let of = |f: fn(&rata_proto::model::Species) -> &Vec<f64>| {
                    scenario.species.iter().map(|sp| f(sp)[u]).collect()
                };
                req.map(|r| (r, of(|sp| &sp.mean), of(|sp| &sp.variance)))
            })
            .collect();
        let by_ratio = traits
            .iter()
            .map(|(_, mean, var)| {
                let mut order: Vec<usize> = (0..mean.len()).filter(|&s| var[s] > 0.0).collect();
                order.sort_by(|&p, &q| (mean[q] / var[q]).total_cmp(&(mean[p] / var[p])));
                order
            })
            .collect();
        Coalitions {
            model: scenario.variance_model,
            traits,
            by_ratio,
        }
    }

    /// A lower bound on ln P_m(x) (within 7e-5 a trait), or some value below `floor` once
    /// that is certain: each trait's term is at most 0, so the running sum only falls, and a
    /// trait whose z is under `z_floor` (where ln Phi = floor) alone puts it below.
    fn log_success(&self, x: &[u32], floor: f64, z_floor: f64) -> f64 {
        let mut total = 0.0;
        for (req, mean, var) in &self.traits {
            let m: f64 = mean.iter().zip(x).map(|(mu, &n)| mu * f64::from(n)).sum();
            let v: f64 = var
                .iter()
                .zip(x)
                .map(|(v, &n)| v * weight(self.model, n))
                .sum();
            total += trait_bound(m, v, *req, z_floor, log_phi_bounds::below);
            if total < floor {
                return total;
            }
        }
        total
    }

    /// An upper bound on ln P_m over every coalition lo <= x <= hi, trait by trait: the
    /// largest mean, over the smallest spread when that mean covers the requirement and the
    /// largest spread when it falls short (ln Phi rises with z). Like `log_success`, it may
    /// stop early with any value below `floor`.
    pub fn upper(&self, lo: &[u32], hi: &[u32], floor: f64, z_floor: f64) -> f64 {
        let mut terms = vec![0.0; self.traits.len()];
        self.uppers((lo, hi), floor, z_floor, &mut terms)
    }

    /// `upper`, with each required trait's own term in `terms` (their sum is returned; past
    /// the first that puts it below `floor`, the terms are left unset).
    fn uppers(
        &self,
        (lo, hi): (&[u32], &[u32]),
        floor: f64,
        z_floor: f64,
        terms: &mut [f64],
    ) -> f64 {
        let mut total = 0.0;
        for (i, term) in terms.iter_mut().enumerate() {
            *term = self.trait_upper(i, (lo, hi), z_floor);
            total += *term;
            if total < floor {
                return total;
            }
        }
        total
    }

    /// An upper bound on required trait `i`'s term ln Phi(z) over the box (-inf if z is
    /// under `z_floor` throughout). Where the variance is linear in the counts, from the
    /// trait's largest z over the box's real points (`z_max`), where the corners' bound
    /// would pair the largest mean with the smallest spread of different points: wide boxes
    /// at swarm scale are what the pricing searches open, and this bound discards them where
    /// the corners' could not.
    fn trait_upper(&self, i: usize, (lo, hi): (&[u32], &[u32]), z_floor: f64) -> f64 {
        let (req, mean, var) = &self.traits[i];
        if self.model == VarianceModel::Independent {
            let z = z_max(mean, var, *req, &self.by_ratio[i], (lo, hi));
            // Rounding slack: the sums here and the exact ones may differ in the last bits.
            let z = z + 1e-9 * (1.0 + z.abs());
            return if z < z_floor {
                f64::NEG_INFINITY
            } else {
                log_phi_bounds::above(z)
            };
        }
        let (mut m, mut var_lo, mut var_hi) = (0.0, 0.0, 0.0);
        for s in 0..mean.len() {
            m += mean[s] * f64::from(if mean[s] > 0.0 { hi[s] } else { lo[s] });
            var_lo += var[s] * weight(self.model, lo[s]);
            var_hi += var[s] * weight(self.model, hi[s]);
        }
        // Rounding slack: the exact sums (`fixed`) may differ from these in the last bits.
        m += 1e-12 * (1.0 + m.abs());
        let v = if m >= *req { var_lo } else { var_hi };
        trait_bound(m, v, *req, z_floor, log_phi_bounds::above)
    }

    /// The cheapest coalition in the box `within` with ln P_m >= t at prices `w`, to within
    /// `PRICING_SLACK` of w.N: a lower bound on min w.x over the box's coalitions that reach
    /// t, and the cheapest coalition found that reaches t (with a looser bound, or none, if
    /// `NODES_PER_SEARCH` boxes or `cancel` stopped it first). `None` if none reaches t.
    ///
    /// Every coalition that reaches t is, at every step, in an open box, or costs at least
    /// `bar` (the cheapest found less the slack), so min(cheapest open box, bar) is a lower
    /// bound throughout. Returned with the boxes the search opened: the work a budget
    /// counts (`Cancel::charge`).
    pub fn min_cost(
        &self,
        w: &[f64],
        t: f64,
        within: (&[u32], &[u32]),
        counts: &[u32],
        cancel: &Cancel,
    ) -> (Option<Priced>, u64) {
        let mut opened = 0;
        let priced = self.search(w, t, (within, counts), cancel, &mut opened);
        (priced, opened)
    }

    fn search(
        &self,
        w: &[f64],
        t: f64,
        (within, counts): ((&[u32], &[u32]), &[u32]),
        cancel: &Cancel,
        opened: &mut u64,
    ) -> Option<Priced> {
        let floor = t - 1e-9 * (1.0 + t.abs());
        let z_floor = z_where(floor);
        let near = PRICING_SLACK * cost(w, counts);
        let reaches = |x: &[u32]| self.log_success(x, t, z_floor) >= t;
        let mut open = Open::new(counts.len());
        let mut needs = Needs::new(w, floor, z_floor);
        let mut terms = vec![0.0; self.traits.len()];
        let mut node = Node::new(within.0.to_vec(), within.1.to_vec(), w);
        if self.uppers((&node.lo, &node.hi), floor, z_floor, &mut terms) < floor {
            return None;
        }
        node.bound = needs.cost(self, &node, &terms);
        if node.bound == f64::INFINITY {
            return None;
        }
        open.push(&node);
        let mut child = node.clone();
        let mut best: Option<(f64, Vec<u32>)> = None;
        let bar =
            |best: &Option<(f64, Vec<u32>)>| best.as_ref().map_or(f64::INFINITY, |b| b.0 - near);
        let answer = |lower: f64, best: Option<(f64, Vec<u32>)>| Priced {
            lower: lower.min(bar(&best)),
            point: best.map(|b| b.1),
        };
        for i in 0..NODES_PER_SEARCH {
            *opened = i as u64 + 1;
            // Past the deadline: what is open still bounds the minimum.
            if i % 256 == 255 && cancel.is_set() {
                break;
            }
            if !open.pop_into(&mut node) {
                // Every box discarded: by `upper` alone (none reaches t), or by cost.
                return best.is_some().then(|| answer(f64::INFINITY, best));
            }
            if node.bound >= bar(&best) {
                return Some(answer(node.bound, best));
            }
            node.candidates(w, &reaches, |x| {
                let c = cost(w, x);
                if best.as_ref().is_none_or(|(b, _)| c < *b) {
                    best = Some((c, x.to_vec()));
                }
            });
            if node.bound >= bar(&best) {
                return Some(answer(node.bound, best));
            }
            node.clip(w, bar(&best));
            if node.width == 0 {
                continue;
            }
            for half in [Half::Low, Half::High] {
                node.split_into(w, half, &mut child);
                child.clip(w, bar(&best));
                if self.uppers((&child.lo, &child.hi), floor, z_floor, &mut terms) < floor {
                    continue;
                }
                child.bound = needs.cost(self, &child, &terms);
                if child.bound < bar(&best) {
                    open.push(&child);
                }
            }
        }
        // With nothing open, every box was discarded: by `upper` alone (then nothing reaches
        // t, and an infinite lower bound says so), or by cost (then `best` settles it).
        let lower = open.cheapest().unwrap_or(f64::INFINITY);
        Some(answer(lower, best))
    }
}

/// How far above the cheapest a coalition may cost for a search to stop, as a share of
/// w.N: a coalition priced this close serves the program as well, and the lower bound that
/// comes with it keeps the proof exact.
const PRICING_SLACK: f64 = 1e-7;

fn cost(w: &[f64], x: &[u32]) -> f64 {
    x.iter().zip(w).map(|(&n, &p)| p * f64::from(n)).sum()
}

/// The largest z = (a.x - r) / sqrt(b.x) over the real points lo <= x <= hi (b >= 0;
/// `order`: the species with b > 0 by a / b, highest first), +inf where b.x can be 0 with
/// the mean covering r. At variance b.x = V the largest mean A(V) takes species in that
/// order from the low corner (species without variance at their best end throughout): A is
/// concave and piecewise linear, and on a piece A = c + r + kV the ratio (c + kV) / sqrt(V)
/// peaks at an end or at V = c / k.
fn z_max(a: &[f64], b: &[f64], r: f64, order: &[usize], (lo, hi): (&[u32], &[u32])) -> f64 {
    let (mut mean, mut var) = (0.0, 0.0);
    for s in 0..a.len() {
        let at = if b[s] == 0.0 && a[s] > 0.0 {
            hi[s]
        } else {
            lo[s]
        };
        mean += a[s] * f64::from(at);
        var += b[s] * f64::from(lo[s]);
    }
    let z = |mean: f64, var: f64| -> f64 {
        if var > 0.0 {
            (mean - r) / var.sqrt()
        } else if mean >= r {
            f64::INFINITY
        } else {
            f64::NEG_INFINITY
        }
    };
    let mut best = z(mean, var);
    for &s in order {
        let span = f64::from(hi[s] - lo[s]);
        if span == 0.0 {
            continue;
        }
        let k = a[s] / b[s];
        let (v0, v1) = (var, var + b[s] * span);
        let c = mean - r - k * v0;
        if k != 0.0 {
            let v = c / k;
            if v > v0 && v < v1 {
                best = best.max((c + k * v) / v.sqrt());
            }
        }
        mean += a[s] * span;
        var = v1;
        best = best.max(z(mean, var));
    }
    best
}

/// What every coalition reaching t needs, trait by trait: its term ln Phi(z) >= t less what
/// the other traits' terms can give at most over the box (each at most 0), so z >= that
/// term's floor (`z_floor` at the least), so a mean of at least r + z sqrt(variance). Where
/// a task asks for several traits each alone must do better than t: at swarm scale the
/// boxes near the cheapest coalition are discarded by this, not split down to a robot.
///
/// Over a box that is at least the need at the corner whose variance makes it least, and
/// sqrt(V) is bounded by planes in the counts, which make the need linear, a'.x >= d: under
/// the independent model (V linear) by the chord of sqrt (z >= 0) or its tangent at the
/// high corner (below 0); under the correlated model
/// (sqrt(V) a norm of the counts) by its tangent plane through the box's centre, or by the
/// low corner's plus sqrt(variance) a robot. Meeting each need from a box's low corner costs
/// at least what a fractional knapsack pays, the cheapest need per price first: a lower
/// bound on a box's cost far tighter than its low corner's wherever the corner is far from
/// the requirement, as most boxes of a wide search are.
struct Needs {
    /// ln P below which a coalition does not reach t, and the z where ln Phi is that.
    floor: f64,
    z_floor: f64,
    /// The z where ln Phi is floor (1 - k / FLOOR_STEPS), made as they are asked for.
    z_steps: [f64; FLOOR_STEPS],
    w: Vec<f64>,
    /// Scratch: a trait's effective means a', and the species by price per a'.
    effective: Vec<f64>,
    order: Vec<usize>,
}

impl Needs {
    fn new(w: &[f64], floor: f64, z_floor: f64) -> Self {
        Needs {
            floor,
            z_floor,
            z_steps: [f64::NAN; FLOOR_STEPS],
            w: w.to_vec(),
            effective: vec![0.0; w.len()],
            order: Vec::with_capacity(w.len()),
        }
    }

    /// The least z a trait's term can have where that term must be at least `term`
    /// (floor <= term <= 0): the z of the step at or below it, so never above the true one.
    fn z_at(&mut self, term: f64) -> f64 {
        let share = 1.0 - term / self.floor;
        // The cast rounds the share down, saturates, and takes NaN and below 0 to 0.
        let k = ((share * FLOOR_STEPS as f64) as usize).min(FLOOR_STEPS - 1);
        if k == 0 {
            return self.z_floor;
        }
        if self.z_steps[k].is_nan() {
            let at = self.floor * (1.0 - k as f64 / FLOOR_STEPS as f64);
            self.z_steps[k] = z_where(at).max(self.z_floor);
        }
        self.z_steps[k]
    }

    /// A lower bound on w.x over the box's real points that meet every trait's need (at
    /// least the low corner's cost); +inf where no point does. `terms`: each required
    /// trait's upper term over the box (`Coalitions::uppers`).
    fn cost(&mut self, c: &Coalitions, node: &Node, terms: &[f64]) -> f64 {
        let mut bound = node.cost;
        if !self.z_floor.is_finite() {
            return bound;
        }
        let all: f64 = terms.iter().sum();
        for (i, (req, mean, var)) in c.traits.iter().enumerate() {
            let z = self.z_at(self.floor - (all - terms[i]));
            let spread = |at: &[u32]| -> f64 {
                var.iter()
                    .zip(at)
                    .map(|(v, &n)| v * weight(c.model, n))
                    .sum()
            };
            let (v_lo, v_hi) = (spread(&node.lo), spread(&node.hi));
            // The corner's variance that makes the need least: valid under either model.
            let root = if z >= 0.0 { v_lo.sqrt() } else { v_hi.sqrt() };
            let mut spent = self.knapsack(node, req + z * root, |s| mean[s]);
            if c.model == VarianceModel::Independent && v_hi > v_lo {
                // V is linear in the counts: sqrt(V) >= its chord over [v_lo, v_hi] (for
                // z >= 0), sqrt(V) <= its tangent at v_hi (below 0).
                let (at, root, slope) = if z >= 0.0 {
                    let slope = (v_hi.sqrt() - v_lo.sqrt()) / (v_hi - v_lo);
                    (v_lo, v_lo.sqrt(), slope)
                } else {
                    (v_hi, v_hi.sqrt(), 0.5 / v_hi.sqrt())
                };
                // mean.x - z (root + slope (var.x - at)) >= r:
                let need = req + z * (root - slope * at);
                spent = spent.max(self.knapsack(node, need, |s| mean[s] - z * slope * var[s]));
            } else if c.model == VarianceModel::Correlated {
                // sqrt(V) is a norm of the counts: at least its tangent plane through the
                // box's centre (z >= 0, Cauchy-Schwarz), at most the low corner's plus
                // sqrt(var_s) a robot added (below 0, the triangle inequality).
                if z >= 0.0 {
                    let centre = |s: usize| 0.5 * f64::from(node.lo[s] + node.hi[s]);
                    let norm = (0..var.len())
                        .map(|s| var[s] * centre(s) * centre(s))
                        .sum::<f64>()
                        .sqrt();
                    if norm > 0.0 {
                        let gain = |s: usize| mean[s] - z * var[s] * centre(s) / norm;
                        spent = spent.max(self.knapsack(node, *req, gain));
                    }
                } else {
                    let lo_sum: f64 = (0..var.len())
                        .map(|s| var[s].sqrt() * f64::from(node.lo[s]))
                        .sum();
                    let need = req + z * (v_lo.sqrt() - lo_sum);
                    spent = spent.max(self.knapsack(node, need, |s| mean[s] - z * var[s].sqrt()));
                }
            }
            if spent == f64::INFINITY {
                return spent;
            }
            bound = bound.max(spent);
        }
        bound * (1.0 - 1e-12)
    }

    /// The least w.x over the box's real points with gain.x >= need, from the low corner by
    /// the cheapest gain per price first (a fractional knapsack); +inf if none reaches it.
    fn knapsack(&mut self, node: &Node, need: f64, gain: impl Fn(usize) -> f64) -> f64 {
        // Slack for rounding: the bound must never exceed the true minimum.
        let need = need - 1e-9 * (1.0 + need.abs());
        for (s, e) in self.effective.iter_mut().enumerate() {
            *e = gain(s);
        }
        let effective = &self.effective;
        let mut short = need
            - effective
                .iter()
                .zip(&node.lo)
                .map(|(e, &n)| e * f64::from(n))
                .sum::<f64>();
        let mut spent = node.cost;
        if short <= 0.0 {
            return spent;
        }
        let w = &self.w;
        self.order.clear();
        self.order
            .extend((0..effective.len()).filter(|&s| effective[s] > 0.0));
        self.order
            .sort_by(|&p, &q| (w[p] / effective[p]).total_cmp(&(w[q] / effective[q])));
        for &s in &self.order {
            let room = effective[s] * f64::from(node.hi[s] - node.lo[s]);
            let take = room.min(short);
            spent += w[s] * take / effective[s];
            short -= take;
            if short <= 0.0 {
                return spent;
            }
        }
        f64::INFINITY
    }
}

/// Steps between a search's floor and 0 at which a trait's own floor is set (`Needs`).
const FLOOR_STEPS: usize = 64;

/// One trait's term in ln P by `bound` (above or below ln Phi), -inf if z is under
/// `z_floor`.
#[inline]
fn trait_bound(mean: f64, var: f64, req: f64, z_floor: f64, bound: fn(f64) -> f64) -> f64 {
    if var > 0.0 {
        let z = (mean - req) / var.sqrt();
        if z < z_floor {
            f64::NEG_INFINITY
        } else {
            bound(z)
        }
    } else if mean >= req {
        0.0
    } else {
        f64::NEG_INFINITY
    }
}

/// The z below which ln Phi(z) < floor (a little under, so that no z at or above it is
/// refused): by bisection, ln Phi rising with z.
fn z_where(floor: f64) -> f64 {
    if floor >= 0.0 {
        return f64::INFINITY;
    }
    // Far below 0 (a swarm short by hundreds of standard deviations: ln P near -1000) the
    // bracket widens: a floor of -inf there would leave every box its low corner's cost.
    let (mut lo, mut hi) = (-40.0, 40.0);
    while log_phi(lo) >= floor {
        if lo < -1e12 {
            return f64::NEG_INFINITY;
        }
        (lo, hi) = (2.0 * lo, lo);
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if log_phi(mid) >= floor {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    lo - 1e-9 * (1.0 + lo.abs())
}

fn weight(model: VarianceModel, x: u32) -> f64 {
    variance_weight(model, x) as f64
}

/// Robots a box spans, over all species.
fn width(lo: &[u32], hi: &[u32]) -> u64 {
    lo.iter().zip(hi).map(|(a, b)| u64::from(b - a)).sum()
}

/// A box of coalitions, with the cost of its low corner, a lower bound on the cost of its
/// coalitions that may reach t (`Needs`), and the robots it spans.
#[derive(Clone)]
struct Node {
    cost: f64,
    bound: f64,
    width: u64,
    lo: Vec<u32>,
    hi: Vec<u32>,
}

impl Node {
    fn new(lo: Vec<u32>, hi: Vec<u32>, w: &[f64]) -> Self {
        let at_lo = cost(w, &lo);
        Node {
            cost: at_lo,
            bound: at_lo,
            width: width(&lo, &hi),
            lo,
            hi,
        }
    }

    /// Offers the coalitions in the box worth trying to `found`: the low corner, the low
    /// corner with the species that cost nothing at their most (as cheap), and the first
    /// point on the diagonal from the low to the high corner that reaches t (by bisection),
    /// if the high corner does.
    fn candidates(
        &self,
        w: &[f64],
        reaches: &impl Fn(&[u32]) -> bool,
        mut found: impl FnMut(&[u32]),
    ) {
        let mut any = false;
        if reaches(&self.lo) {
            found(&self.lo);
            any = true;
        }
        // Without a free species the free corner is the low corner: tried once.
        if w.iter()
            .zip(&self.lo)
            .zip(&self.hi)
            .any(|((&p, a), b)| p == 0.0 && a < b)
        {
            let free = self.free_corner(w);
            if reaches(&free) {
                found(&free);
                any = true;
            }
        }
        if !any && self.width > 0 && reaches(&self.hi) {
            // The point k/64 of the way along the diagonal, rounded up.
            const STEPS: u64 = 64;
            let mut x = self.lo.clone();
            let at = |k: u64, x: &mut [u32]| {
                for (s, x) in x.iter_mut().enumerate() {
                    let span = u64::from(self.hi[s] - self.lo[s]);
                    *x = self.lo[s] + (span * k).div_ceil(STEPS) as u32;
                }
            };
            let (mut lo, mut hi) = (0, STEPS);
            while hi - lo > 1 {
                let mid = (lo + hi) / 2;
                at(mid, &mut x);
                if reaches(&x) {
                    hi = mid;
                } else {
                    lo = mid;
                }
            }
            at(hi, &mut x);
            found(&x);
        }
    }

    /// Narrows the box to the coalitions in it that cost less than `bar`: a priced species
    /// can add at most (bar - w.lo) / w_s robots to the low corner.
    fn clip(&mut self, w: &[f64], bar: f64) {
        if !bar.is_finite() {
            return;
        }
        let room = bar - self.cost;
        for (s, &p) in w.iter().enumerate() {
            if p > 0.0 {
                // Rounded up a little: a box a robot too wide is still a valid box. (The
                // cast rounds down, none below 0, and saturates: no call to `floor`.)
                let most = (room / p * (1.0 + 1e-9) + 1e-9) as u64;
                if most < u64::from(self.hi[s] - self.lo[s]) {
                    self.hi[s] = self.lo[s] + most as u32;
                }
            }
        }
        self.width = width(&self.lo, &self.hi);
    }

    /// The low corner with every species of price 0 at its most.
    fn free_corner(&self, w: &[f64]) -> Vec<u32> {
        let mut x = self.lo.clone();
        for (s, &p) in w.iter().enumerate() {
            if p == 0.0 {
                x[s] = self.hi[s];
            }
        }
        x
    }

    /// One half of the box, into `out`: halved along the species whose range costs most, a
    /// cheap species' range counting as a quarter of an average one's (left whole, a species
    /// that costs nothing would keep every box's bound as loose as its whole range makes it).
    fn split_into(&self, w: &[f64], half: Half, out: &mut Node) {
        let floor = 0.25 * w.iter().sum::<f64>() / w.len() as f64;
        let span = |s: usize| f64::from(self.hi[s] - self.lo[s]);
        let key = |s: usize| ((w[s] + floor) * span(s), span(s));
        let s = (0..self.lo.len())
            .filter(|&s| self.hi[s] > self.lo[s])
            .max_by(|&a, &b| key(a).partial_cmp(&key(b)).unwrap_or(Ordering::Equal))
            .expect("a box of width > 0 has a free species");
        let mid = self.lo[s] + (self.hi[s] - self.lo[s]) / 2;
        out.lo.copy_from_slice(&self.lo);
        out.hi.copy_from_slice(&self.hi);
        match half {
            Half::Low => out.hi[s] = mid,
            Half::High => out.lo[s] = mid + 1,
        }
        out.cost = cost(w, &out.lo);
        out.bound = out.cost;
        out.width = width(&out.lo, &out.hi);
    }
}

#[derive(Clone, Copy)]
enum Half {
    Low,
    High,
}

/// The open boxes: their corners in one flat store (slots reused), and a heap of the
/// cheapest, then narrowest, then latest: popping copies a box out instead of moving two
/// vectors through the heap.
struct Open {
    species: usize,
    corners: Vec<u32>,
    free: Vec<u32>,
    heap: BinaryHeap<Entry>,
    pushed: u64,
}

impl Open {
    fn new(species: usize) -> Self {
        Open {
            species,
            corners: Vec::new(),
            free: Vec::new(),
            heap: BinaryHeap::new(),
            pushed: 0,
        }
    }

    fn push(&mut self, node: &Node) {
        let slot = self.free.pop().unwrap_or_else(|| {
            self.corners
                .resize(self.corners.len() + 2 * self.species, 0);
            (self.corners.len() / (2 * self.species) - 1) as u32
        });
        let at = slot as usize * 2 * self.species;
        self.corners[at..at + self.species].copy_from_slice(&node.lo);
        self.corners[at + self.species..at + 2 * self.species].copy_from_slice(&node.hi);
        self.pushed += 1;
        self.heap.push(Entry {
            bound: node.bound,
            cost: node.cost,
            width: node.width,
            order: self.pushed,
            slot,
        });
    }

    /// The cheapest box into `node`; false if none is open.
    fn pop_into(&mut self, node: &mut Node) -> bool {
        let Some(e) = self.heap.pop() else {
            return false;
        };
        let at = e.slot as usize * 2 * self.species;
        node.lo
            .copy_from_slice(&self.corners[at..at + self.species]);
        node.hi
            .copy_from_slice(&self.corners[at + self.species..at + 2 * self.species]);
        node.cost = e.cost;
        node.bound = e.bound;
        node.width = e.width;
        self.free.push(e.slot);
        true
    }

    fn cheapest(&self) -> Option<f64> {
        self.heap.peek().map(|e| e.bound)
    }
}

struct Entry {
    bound: f64,
    cost: f64,
    width: u64,
    order: u64,
    slot: u32,
}

impl PartialEq for Entry {
    fn eq(&self, other: &Self) -> bool {
        self.cmp(other) == Ordering::Equal
    }
}
impl Eq for Entry {}
impl PartialOrd for Entry {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Entry {
    // BinaryHeap pops the greatest: here the cheapest, then the narrowest, then the latest.
    fn cmp(&self, other: &Self) -> Ordering {
        other
            .bound
            .total_cmp(&self.bound)
            .then(other.width.cmp(&self.width))
            .then(self.order.cmp(&other.order))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rata_proto::success::task_log_success;

    /// Calls `visit` on every point lo <= x <= hi (odometer, the first digit fastest).
    fn every_point(lo: &[u32], hi: &[u32], mut visit: impl FnMut(&[u32])) {
        let mut x = lo.to_vec();
        loop {
            visit(&x);
            let Some(d) = (0..x.len()).find(|&d| x[d] < hi[d]) else {
                return;
            };
            x[d] += 1;
            x[..d].copy_from_slice(&lo[..d]);
        }
    }

    /// A task of 2-3 species (up to 6 robots each) and 2 traits, the given model.
    fn small_task(rng: &mut rand::rngs::StdRng, model: VarianceModel) -> Scenario {
        let species = (0..rng.random_range(2..=3))
            .map(|k| rata_proto::model::Species {
                name: format!("s{k}"),
                count: rng.random_range(1..=6),
                mean: (0..2).map(|_| rng.random_range(0.0..3.0)).collect(),
                variance: (0..2).map(|_| rng.random_range(0.0..2.0)).collect(),
            })
            .collect();
        Scenario {
            name: "small".into(),
            traits: vec!["a".into(), "b".into()],
            variance_model: model,
            species,
            tasks: vec![rata_proto::model::Task {
                name: "t".into(),
                requirement: (0..2).map(|_| Some(rng.random_range(0.0..8.0))).collect(),
            }],
        }
    }

    #[test]
    fn a_boxs_needs_never_cost_more_than_its_cheapest_coalition_reaching_t() {
        let mut rng = rand::rngs::StdRng::seed_from_u64(9);
        let mut raised = 0;
        for case in 0..3000 {
            let model = [VarianceModel::Independent, VarianceModel::Correlated][case % 2];
            let sc = small_task(&mut rng, model);
            let counts = sc.counts();
            let c = Coalitions::new(&sc, 0);
            let lo: Vec<u32> = counts.iter().map(|&n| rng.random_range(0..=n)).collect();
            let hi: Vec<u32> = lo
                .iter()
                .zip(&counts)
                .map(|(&l, &n)| rng.random_range(l..=n))
                .collect();
            let w: Vec<f64> = counts
                .iter()
                .map(|_| {
                    if rng.random_bool(0.2) {
                        0.0
                    } else {
                        rng.random_range(0.0..1.0)
                    }
                })
                .collect();
            // A threshold some point of the box reaches, or just misses.
            let probe: Vec<u32> = lo
                .iter()
                .zip(&hi)
                .map(|(&l, &h)| rng.random_range(l..=h))
                .collect();
            let t = task_log_success(&sc, 0, &probe) - rng.random_range(-0.5..0.5);
            let floor = t - 1e-9 * (1.0 + t.abs());
            let mut needs = Needs::new(&w, floor, z_where(floor));
            let node = Node::new(lo.clone(), hi.clone(), &w);
            let mut terms = vec![0.0; c.traits.len()];
            c.uppers(
                (&node.lo, &node.hi),
                f64::NEG_INFINITY,
                z_where(floor),
                &mut terms,
            );
            let bound = needs.cost(&c, &node, &terms);
            // The cheapest coalition of the box reaching t, point by point.
            let mut cheapest = f64::INFINITY;
            every_point(&lo, &hi, |x| {
                if task_log_success(&sc, 0, x) >= t {
                    cheapest = cheapest.min(cost(&w, x));
                }
            });
            assert!(
                bound <= cheapest,
                "case {case} ({model:?}): bound {bound} above the cheapest {cheapest}, box {lo:?}..{hi:?}, w {w:?}, t {t}"
            );
            raised += usize::from(bound > node.cost * (1.0 + 1e-9) + 1e-12);
        }
        // How many of the boxes the needs priced above their low corner (seed 9).
        assert_eq!(raised, 1202);
    }

    #[test]
    fn z_max_bounds_every_point_of_the_box_and_is_exact_on_a_point() {
        let mut rng = rand::rngs::StdRng::seed_from_u64(5);
        for case in 0..2000 {
            let species = rng.random_range(1..=4);
            let a: Vec<f64> = (0..species).map(|_| rng.random_range(0.0..5.0)).collect();
            // Some species without variance.
            let b: Vec<f64> = (0..species)
                .map(|_| {
                    if rng.random_bool(0.2) {
                        0.0
                    } else {
                        rng.random_range(0.01..3.0)
                    }
                })
                .collect();
            let lo: Vec<u32> = (0..species).map(|_| rng.random_range(0..4)).collect();
            let hi: Vec<u32> = lo.iter().map(|&l| l + rng.random_range(0..6)).collect();
            let total_hi: f64 = a.iter().zip(&hi).map(|(a, &h)| a * f64::from(h)).sum();
            let r = rng.random_range(0.0..total_hi.max(1.0) * 1.3);
            let mut order: Vec<usize> = (0..species).filter(|&s| b[s] > 0.0).collect();
            order.sort_by(|&p, &q| (a[q] / b[q]).total_cmp(&(a[p] / b[p])));
            let bound = z_max(&a, &b, r, &order, (&lo, &hi));
            // Every integer point, and the largest of them, against the bound.
            let mut largest = f64::NEG_INFINITY;
            every_point(&lo, &hi, |x| {
                let m: f64 = a.iter().zip(x).map(|(a, &n)| a * f64::from(n)).sum();
                let v: f64 = b.iter().zip(x).map(|(b, &n)| b * f64::from(n)).sum();
                let z = if v > 0.0 {
                    (m - r) / v.sqrt()
                } else if m >= r {
                    f64::INFINITY
                } else {
                    f64::NEG_INFINITY
                };
                assert!(
                    z <= bound || z - bound <= 1e-12 * (1.0 + z.abs()),
                    "case {case}: z {z} at {x:?} above the bound {bound}"
                );
                largest = largest.max(z);
            });
            // On boxes of one point the bound is that point's z.
            if lo == hi {
                assert_eq!(bound, largest, "case {case}");
            }
        }
    }

    #[test]
    fn the_floors_z_is_found_however_far_below_zero_the_floor_is() {
        // Down to ln P -804 the bracket [-40, 40] holds it; below, it once gave -inf, and
        // with it no box priced above its low corner (swarms short by hundreds of sds).
        for floor in [-0.5, -30.0, -804.0, -1000.0, -1125.0, -1e5] {
            let z = z_where(floor);
            assert!(z.is_finite(), "floor {floor}: {z}");
            assert!(
                log_phi(z) < floor,
                "floor {floor}: ln Phi({z}) = {}",
                log_phi(z)
            );
            let above = z + 1e-6 * (1.0 + z.abs());
            assert!(
                log_phi(above) >= floor,
                "floor {floor}: {z} is not the edge"
            );
        }
        assert_eq!(z_where(0.0), f64::INFINITY);
    }
}
