//! A certified upper bound on the max-min optimum where the exact methods can't reach: prices
//! on species (Lagrangian duality on the robot counts).
//!
//! For a threshold t let F_m(t) be the coalitions x <= N with ln P_m(x) >= t. If t were
//! reachable, some x_1..x_M with x_m in F_m(t) would have sum_m x_m <= N, so for every price
//! vector w >= 0, sum_m w.x_m <= w.N. Hence one w with sum_m min_{x in F_m(t)} w.x > w.N proves
//! that no allocation reaches t: the optimum's min ln P is below t.
//!
//! Each min_{x in F_m(t)} w.x is bounded from below by best-first branch and bound over boxes
//! of robot-count vectors (`coalitions`): a box is discarded only if an upper bound on ln P_m
//! over it is below t, so what is left bounds the minimum from below even when the node
//! budget stops the search early. The prices come from column generation (`prices`), the
//! threshold from bisection. Nothing here is a heuristic *claim*: a step either proves
//! infeasibility or proves nothing.

mod branch;
mod coalitions;
mod log_phi_bounds;
mod prices;
mod region;

use super::polish::polish;
use super::{Cancel, Solution};
use coalitions::Coalitions;
use prices::{Pool, Verdict};
use rata_proto::model::{Assignment, Scenario};
use region::Region;

/// Bisection steps over the threshold.
const THRESHOLD_STEPS: usize = 40;

/// Bisection stops once its interval is this narrow (in ln P): what is left is the
/// branch's (`BRANCH_GAP`), or costs the bound at most 0.01% where the branch fails.
const BISECTION_WIDTH: f64 = 1e-4;

/// A certified upper bound on the optimum's min ln P_m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bound {
    /// The bound on the optimum's min ln P_m.
    pub min_log_success: f64,
    /// Bisection steps done (each either proved its threshold unreachable or not).
    pub steps: u32,
    /// The min ln P_m of the best allocation in hand: the one the bound was given, or one
    /// built from its own coalitions if better. The optimum lies between the two.
    pub reached: f64,
}

impl Bound {
    /// The name reports give the bound.
    pub const METHOD: &'static str = "species prices";
}

/// A certified upper bound on the optimum's min ln P_m, given a value some allocation is
/// known to reach (`reached`, e.g. greedy's): bisection between it and the bound every task
/// has on its own with all the robots.
pub fn certify(scenario: &Scenario, reached: f64, cancel: &Cancel) -> Bound {
    certify_and_allocate(scenario, reached, cancel).0
}

/// A bound this close (in ln P) to an allocation in hand is tight: the certified ratio is
/// then at least e^-1e-4 = 0.9999.
pub const CERTIFIED_GAP: f64 = 1e-4;

/// How far (in ln P) above the allocation in hand the branch over species-to-task counts
/// proves its threshold: a certified ratio of e^-5e-4 = 0.9995.
pub const BRANCH_GAP: f64 = 5e-4;

/// `certify`, and the best allocation the bound's coalitions led to, if one beats
/// `reached`: wherever a mix of priced coalitions fits the counts, allocations made from
/// the mix (`allocate`).
///
/// First `Branch::close` proves the threshold `BRANCH_GAP` above the allocation in hand
/// (raising it as it finds better ones), within half the time. Where that fails, bisection
/// between the allocation in hand and the bound every task has on its own, until the bound
/// is within `CERTIFIED_GAP` of an allocation or its interval narrower than
/// `BISECTION_WIDTH`; where that leaves a gap (the convexified problem's optimum above every
/// allocation), the branch resumes from the parts it left open, with the time left.
pub fn certify_and_allocate(
    scenario: &Scenario,
    reached: f64,
    cancel: &Cancel,
) -> (Bound, Option<Solution>) {
    let counts = scenario.counts();
    let tasks: Vec<Coalitions> = (0..scenario.num_tasks())
        .map(|task| Coalitions::new(scenario, task))
        .collect();
    let alone = alone(&tasks, &counts);
    let mut pool = Pool::new(scenario.num_tasks());
    let mut in_hand = InHand {
        given: reached,
        best: None,
    };
    // First the threshold just above the allocation in hand, split as far as it takes
    // (within half the time); the bisection only where that fails, and after it the split
    // resumed with the time left where the bisection left a gap.
    let mut search = branch::Branch::new(scenario.num_tasks(), &counts);
    if reached > f64::NEG_INFINITY {
        let first = match cancel.left() {
            Some(left) => cancel.within(left.mul_f64(0.5)),
            None => *cancel,
        };
        let closed = search.close(scenario, &tasks, (&mut pool, &mut in_hand), alone, &first);
        if let Some(mut t) = closed {
            // Where prices alone are tight, one more threshold, `CERTIFIED_GAP` above the
            // allocation, is often proved at once.
            let tight = in_hand.value() + CERTIFIED_GAP;
            let whole = Region::whole(scenario.num_tasks(), &counts);
            if tight < t
                && prices::prove_unreachable(scenario, &tasks, tight, (&mut pool, &whole), cancel)
                    == Verdict::Unreachable
            {
                t = tight;
            }
            let bound = Bound {
                min_log_success: t,
                steps: 1,
                reached: in_hand.value(),
            };
            return (bound, in_hand.best);
        }
    }
    let (mut unreachable, steps) =
        bisect(scenario, &tasks, (&mut pool, &mut in_hand), alone, cancel);
    if reached > f64::NEG_INFINITY
        && unreachable - in_hand.value() > CERTIFIED_GAP
        && search.resumable()
        && !cancel.is_set()
        && let Some(t) = search.close(
            scenario,
            &tasks,
            (&mut pool, &mut in_hand),
            unreachable,
            cancel,
        )
    {
        unreachable = unreachable.min(t);
    }
    let bound = Bound {
        min_log_success: unreachable,
        steps,
        reached: in_hand.value(),
    };
    (bound, in_hand.best)
}

/// The bound every task has on its own: the least, over the tasks, of the most ln P any
/// coalition of the counts could give it.
fn alone(tasks: &[Coalitions], counts: &[u32]) -> f64 {
    let zero = vec![0; counts.len()];
    tasks
        .iter()
        .map(|c| c.upper(&zero, counts, f64::NEG_INFINITY, f64::NEG_INFINITY))
        .fold(0.0, f64::min)
}

/// Bisection between the allocation in hand and `alone` (the bound every task has on its
/// own): the threshold proved unreachable, and the steps that settled something.
fn bisect(
    scenario: &Scenario,
    tasks: &[Coalitions],
    (pool, in_hand): (&mut Pool, &mut InHand),
    alone: f64,
    cancel: &Cancel,
) -> (f64, u32) {
    let counts = scenario.counts();
    let mut unreachable = alone;
    let mut lo = in_hand.value().min(alone);
    if lo == f64::NEG_INFINITY {
        // Nothing reached: start from a value far below any finite log-success.
        lo = unreachable.min(0.0) - 1e6;
    }
    let whole = Region::whole(scenario.num_tasks(), &counts);
    let mut steps = 0;
    for _ in 0..THRESHOLD_STEPS {
        let have = in_hand.value();
        if cancel.is_set()
            || unreachable - lo <= BISECTION_WIDTH
            || unreachable - have <= CERTIFIED_GAP
        {
            break;
        }
        let t = 0.5 * (lo + unreachable);
        let verdict = prices::prove_unreachable(scenario, tasks, t, (pool, &whole), cancel);
        if verdict == Verdict::Fits
            && let Some((mix, _)) = prices::mixture(pool, t, &counts, &whole)
            && in_hand.offer(allocate(scenario, &mix, cancel))
        {
            lo = lo.max(in_hand.value().min(unreachable));
        }
        // A step cut short by the deadline proved nothing: it is not counted.
        if cancel.is_set() && verdict != Verdict::Unreachable {
            break;
        }
        steps += 1;
        if verdict == Verdict::Unreachable {
            unreachable = t;
        } else {
            lo = lo.max(t);
        }
    }
    (unreachable, steps)
}

/// The best allocation in hand: the value given, and one found since if it beats that.
struct InHand {
    given: f64,
    best: Option<Solution>,
}

impl InHand {
    fn value(&self) -> f64 {
        self.best
            .as_ref()
            .map_or(self.given, Solution::min_log_success)
    }

    /// Keeps `found` if it beats what is in hand; true if it did.
    fn offer(&mut self, found: Option<Solution>) -> bool {
        match found {
            Some(found) if found.min_log_success() > self.value() => {
                self.best = Some(found);
                true
            }
            _ => false,
        }
    }
}

/// The best allocation from a mix of coalitions that fits the counts: one of each task's
/// mixed coalitions, for every choice that fits (at most `CHOICES`: a basic mix has at most
/// species + tasks coalitions, so a few tasks mix two), and the mix's mean rounded down and
/// to the nearest; each then polished.
fn allocate(scenario: &Scenario, mix: &prices::Mix, cancel: &Cancel) -> Option<Solution> {
    let mut starts = choices(scenario, mix);
    starts.extend(rounded(scenario, mix));
    starts
        .into_iter()
        // A mix that overfills the counts rounds to allocations that may too.
        .filter(|x| x.check(scenario).is_ok())
        .map(|x| Solution::new(scenario, polish(scenario, &x, cancel)))
        .max_by(|a, b| rata_proto::objective::cmp_leximin(&a.task_log_success, &b.task_log_success))
}

/// The mix's mean, rounded down, and rounded to the nearest within each species' count
/// (largest remainders first): both fit the counts.
fn rounded(scenario: &Scenario, mix: &prices::Mix) -> [Assignment; 2] {
    let (tasks, species) = (scenario.num_tasks(), scenario.num_species());
    let (mut down, mut nearest) = (
        Assignment::empty(tasks, species),
        Assignment::empty(tasks, species),
    );
    for s in 0..species {
        let mean: Vec<f64> = mix
            .iter()
            .map(|used| used.iter().map(|(w, x)| w * f64::from(x[s])).sum())
            .collect();
        let floor: Vec<u32> = mean.iter().map(|k| (k + 1e-9).floor() as u32).collect();
        let mut left = scenario.species[s].count.saturating_sub(floor.iter().sum());
        let mut order: Vec<usize> = (0..tasks).collect();
        order.sort_by(|&a, &b| {
            (mean[b] - f64::from(floor[b])).total_cmp(&(mean[a] - f64::from(floor[a])))
        });
        for (m, &k) in floor.iter().enumerate() {
            down.set(m, s, k);
            nearest.set(m, s, k);
        }
        for m in order {
            if left > 0 && mean[m] - f64::from(floor[m]) > 0.5 {
                nearest.add(m, s, 1);
                left -= 1;
            }
        }
    }
    [down, nearest]
}

/// Choices of one mixed coalition per task tried at most.
const CHOICES: usize = 256;

/// The allocations that take one of each task's mixed coalitions and fit the counts.
fn choices(scenario: &Scenario, mix: &prices::Mix) -> Vec<Assignment> {
    let counts = scenario.counts();
    let total: usize = mix.iter().map(Vec::len).product();
    let mut out = Vec::new();
    for mut code in 0..total.min(CHOICES) {
        let mut x = Assignment::empty(scenario.num_tasks(), counts.len());
        for (m, used) in mix.iter().enumerate() {
            let (_, pick) = &used[code % used.len()];
            code /= used.len();
            for (s, &k) in pick.iter().enumerate() {
                x.set(m, s, k);
            }
        }
        if x.check(scenario).is_ok() {
            out.push(x);
        }
    }
    out
}
