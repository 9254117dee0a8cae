//! Random scenarios from named families (`rata generate`). Every family draws species the
//! paper's way (its Table 1: each species has a dominant trait, mean U(4,5) and variance
//! U(0,0.5) there, U(0,1) and U(0,1) elsewhere, U{5..15} robots), and differs in shape and
//! in how much the tasks ask for. Instances alternate between the variance models.
//!
//! The paper does not print the range of its requirements. Its 100 instances show, per trait,
//! requirements that are 0 in 26% of the entries and whose column sums are at most 0.79 of the
//! swarm's expected capacity (median 0.56). `paper` draws a column total ~ U(0.3, 0.8) of the
//! capacity, sets each entry to 0 with probability 0.26, and splits the total over the rest by
//! uniform weights: entry/capacity quantiles (10/50/90%) 0.060/0.214/0.469 against the
//! published 0.057/0.207/0.422, column sums 0.339/0.548/0.754 against 0.301/0.559/0.704.

use crate::scenario;
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use rata_proto::model::{Scenario, Species, Task, VarianceModel};
use std::fmt;
use std::str::FromStr;

/// A family of random instances (`rata generate --family`; docs/guide.md describes each).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Family {
    /// The paper's sampling ranges.
    Paper,
    /// Requirements adding up to 0.9-1.0 of the expected capacity per trait.
    Tight,
    /// Every requirement 1.5-3 fair shares: short in expectation.
    Desperate,
    /// 4-6 species, otherwise as the paper.
    ManySpecies,
    /// 4-10 tasks, otherwise as the paper.
    ManyTasks,
    /// One trait, otherwise as the paper.
    SingleTrait,
    /// Swarm scale: 4 species, 5 tasks, 3 traits, hundreds to thousands of robots.
    Swarm,
    /// Swarm scale: 3 species each strong in one trait, tasks contesting them.
    Contested,
    /// Swarm scale, wide: 4-6 species, 4-6 traits, 6-10 tasks, the paper's species, a fifth
    /// of the requirements 0 (held out: nothing in the auction was tuned on it).
    Wide,
    /// Swarm scale: 4-6 species strong in two traits each, 4-6 traits, 6-10 tasks each
    /// asking for two or three traits (held out, as `wide`).
    Generalist,
    /// Swarm scale: 3 species of uneven size, strong in one or two of 4 traits with wide
    /// variances, 4-6 tasks of which each leaves about a third of the traits unasked (held
    /// out from the estimates' calibration: other means, variances and shapes).
    Uneven,
}

impl Family {
    /// Every family.
    pub const ALL: [Family; 11] = [
        Family::Paper,
        Family::Tight,
        Family::Desperate,
        Family::ManySpecies,
        Family::ManyTasks,
        Family::SingleTrait,
        Family::Swarm,
        Family::Contested,
        Family::Wide,
        Family::Generalist,
        Family::Uneven,
    ];
    /// The family's name, as `--family` takes it.
    pub fn name(self) -> &'static str {
        match self {
            Family::Paper => "paper",
            Family::Tight => "tight",
            Family::Desperate => "desperate",
            Family::ManySpecies => "many-species",
            Family::ManyTasks => "many-tasks",
            Family::SingleTrait => "single-trait",
            Family::Swarm => "swarm",
            Family::Contested => "contested",
            Family::Wide => "wide",
            Family::Generalist => "generalist",
            Family::Uneven => "uneven",
        }
    }
    /// What the family is, for `--help` and the guide.
    pub fn describe(self) -> &'static str {
        match self {
            Family::Paper => "the paper's generator: 3 species, 3 traits, 3 tasks",
            Family::Tight => "as paper, requirements summing to 0.9-1.0 of the expected capacity",
            Family::Desperate => "every requirement 1.5-3x a fair share (capacity / tasks)",
            Family::ManySpecies => "4-6 species, 3 traits, 3 tasks",
            Family::ManyTasks => "3 species, 3 traits, 4-10 tasks",
            Family::SingleTrait => "3 species, 1 trait, 3 tasks",
            Family::Swarm => "--robots N over 4 species, 3 traits, 5 tasks, 0.85 of capacity",
            Family::Contested => {
                "--robots N over 3 species each strong in one of 3 traits, 5 tasks, 0.83-0.9 of capacity"
            }
            Family::Wide => {
                "--robots N over 4-6 species, 4-6 traits, 6-10 tasks, 0.85 of capacity, a fifth of requirements 0"
            }
            Family::Generalist => {
                "--robots N over 4-6 species strong in 2 traits, 4-6 traits, 6-10 tasks asking 2-3 traits, 0.8-0.95 of capacity"
            }
            Family::Uneven => {
                "--robots N over 3 species of uneven size, 4 traits, 4-6 tasks, a third of requirements 0"
            }
        }
    }

    /// Whether the family's instances take `--robots`.
    pub fn takes_robots(self) -> bool {
        matches!(
            self,
            Family::Swarm | Family::Contested | Family::Wide | Family::Generalist | Family::Uneven
        )
    }
}

impl fmt::Display for Family {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Family {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Family::ALL
            .into_iter()
            .find(|f| f.name() == s)
            .ok_or_else(|| {
                let names: Vec<&str> = Family::ALL.iter().map(|f| f.name()).collect();
                format!("unknown family {s:?} ({})", names.join(", "))
            })
    }
}

/// Robots per instance of the `swarm` family when `--robots` is not given.
pub const DEFAULT_SWARM_ROBOTS: u32 = 100;

/// Instance `index` of the family: a function of (family, seed, index) only, so any
/// instance can be regenerated alone.
pub fn instance(family: Family, seed: u64, index: usize, robots: u32) -> Scenario {
    let mix = rata_proto::knowledge::robot_seed(seed ^ (family as u64) << 56, index as u32);
    let mut rng = StdRng::seed_from_u64(mix);
    let model = if index.is_multiple_of(2) {
        VarianceModel::Independent
    } else {
        VarianceModel::Correlated
    };
    let (s, u, m) = match family {
        Family::ManySpecies => (rng.random_range(4..=6), 3, 3),
        Family::ManyTasks => (3, 3, rng.random_range(4..=10)),
        Family::SingleTrait => (3, 1, 3),
        Family::Swarm => (4, 3, 5),
        Family::Contested => (3, 3, 5),
        Family::Uneven => (3, 4, rng.random_range(4..=6)),
        Family::Wide | Family::Generalist => (
            rng.random_range(4..=6),
            rng.random_range(4..=6),
            rng.random_range(6..=10),
        ),
        _ => (3, 3, 3),
    };
    let mut species: Vec<Species> = match family {
        Family::Contested => (0..s).map(|k| contested_species(k, u)).collect(),
        Family::Generalist => (0..s).map(|k| generalist_species(&mut rng, k, u)).collect(),
        Family::Uneven => (0..s).map(|k| uneven_species(&mut rng, k, u)).collect(),
        _ => (0..s).map(|k| paper_species(&mut rng, k, u)).collect(),
    };
    if family == Family::Uneven {
        split_unevenly(&mut rng, &mut species, robots);
    } else if family.takes_robots() {
        let per = robots / s as u32;
        for (k, sp) in species.iter_mut().enumerate() {
            sp.count = per + u32::from((k as u32) < robots % s as u32);
        }
    }
    let capacity: Vec<f64> = (0..u)
        .map(|j| species.iter().map(|sp| sp.count as f64 * sp.mean[j]).sum())
        .collect();
    let mut columns: Vec<Vec<f64>> = capacity
        .iter()
        .map(|&c| requirement_column(&mut rng, family, c, m))
        .collect();
    if family == Family::Generalist {
        ask_two_or_three_traits(&mut rng, &mut columns, &capacity);
    }
    let tasks = (0..m)
        .map(|t| Task {
            name: format!("task-{}", t + 1),
            requirement: columns.iter().map(|col| Some(round(col[t]))).collect(),
        })
        .collect();
    Scenario {
        name: format!("{}-{seed}-{index:04}", family.name()),
        traits: (0..u).map(|j| format!("trait-{}", j + 1)).collect(),
        variance_model: model,
        species,
        tasks,
    }
}

/// Table 1 of the paper; species k's dominant trait is k mod traits.
fn paper_species(rng: &mut StdRng, k: usize, traits: usize) -> Species {
    let dominant = k % traits;
    let (mut mean, mut variance) = (Vec::new(), Vec::new());
    for j in 0..traits {
        if j == dominant {
            mean.push(round(rng.random_range(4.0..5.0)));
            variance.push(round(rng.random_range(0.0..0.5)));
        } else {
            mean.push(round(rng.random_range(0.0..1.0)));
            variance.push(round(rng.random_range(0.0..1.0)));
        }
    }
    Species {
        name: format!("species-{}", k + 1),
        count: rng.random_range(5..=15),
        mean,
        variance,
    }
}

/// A contested swarm's species: strong in its own trait (mean 4.0, variance 0.3), weak and
/// noisy in the others (0.8, 0.8), so every task competes for each species' strength.
fn contested_species(k: usize, traits: usize) -> Species {
    let strong = |j: usize| j == k % traits;
    Species {
        name: format!("species-{}", k + 1),
        count: 1,
        mean: (0..traits)
            .map(|j| if strong(j) { 4.0 } else { 0.8 })
            .collect(),
        variance: (0..traits)
            .map(|j| if strong(j) { 0.3 } else { 0.8 })
            .collect(),
    }
}

/// Ranges of a trait's mean and variance.
type Draw = (std::ops::Range<f64>, std::ops::Range<f64>);

/// Species k, strong in the traits `strong` says (mean and variance from `high`), weak in
/// the others (from `low`): per trait, its mean drawn, then its variance.
fn two_level_species(
    rng: &mut StdRng,
    k: usize,
    traits: usize,
    strong: impl Fn(usize) -> bool,
    (high, low): (Draw, Draw),
) -> Species {
    let (mut mean, mut variance) = (Vec::new(), Vec::new());
    for j in 0..traits {
        let (m, v) = if strong(j) { &high } else { &low };
        mean.push(round(rng.random_range(m.clone())));
        variance.push(round(rng.random_range(v.clone())));
    }
    Species {
        name: format!("species-{}", k + 1),
        count: 1,
        mean,
        variance,
    }
}

/// A generalist's species: strong in traits k and k + 1 (mean U(2, 3.5), variance
/// U(0.2, 1.5)), weak elsewhere (U(0, 1) and U(0, 1)).
fn generalist_species(rng: &mut StdRng, k: usize, traits: usize) -> Species {
    let strong = |j: usize| j == k % traits || j == (k + 1) % traits;
    let ranges = ((2.0..3.5, 0.2..1.5), (0.0..1.0, 0.0..1.0));
    two_level_species(rng, k, traits, strong, ranges)
}

/// An uneven swarm's species: strong in trait k and, half the time, in trait k + 2 (mean
/// U(1.5, 3.5), variance U(0.5, 2.5)), weak elsewhere (U(0, 0.6) and U(0, 0.3)).
fn uneven_species(rng: &mut StdRng, k: usize, traits: usize) -> Species {
    let second = rng.random_bool(0.5);
    let strong = |j: usize| j == k % traits || (second && j == (k + 2) % traits);
    let ranges = ((1.5..3.5, 0.5..2.5), (0.0..0.6, 0.0..0.3));
    two_level_species(rng, k, traits, strong, ranges)
}

/// `robots` split over the species by weights U(0.5, 3), at least one each.
fn split_unevenly(rng: &mut StdRng, species: &mut [Species], robots: u32) {
    let w: Vec<f64> = species.iter().map(|_| rng.random_range(0.5..3.0)).collect();
    let sum: f64 = w.iter().sum();
    let n = species.len() as u32;
    let mut left = robots;
    for (k, sp) in species.iter_mut().enumerate() {
        let after = n - k as u32 - 1;
        sp.count = if after == 0 {
            left
        } else {
            ((robots as f64 * w[k] / sum).round() as u32).clamp(1, left - after)
        };
        left -= sp.count;
    }
}

/// Each task asks for two or three traits: the rest of its row is cleared, and each
/// trait's column rescaled to 0.8-0.95 of the capacity over the tasks that ask for it (a
/// trait no task asks for stays unasked).
fn ask_two_or_three_traits(rng: &mut StdRng, columns: &mut [Vec<f64>], capacity: &[f64]) {
    let (traits, tasks) = (columns.len(), columns[0].len());
    for t in 0..tasks {
        let asks = rng.random_range(2..=3usize).min(traits);
        let first = rng.random_range(0..traits);
        for (j, col) in columns.iter_mut().enumerate() {
            if (j + traits - first) % traits >= asks {
                col[t] = 0.0;
            }
        }
    }
    for (col, &c) in columns.iter_mut().zip(capacity) {
        let sum: f64 = col.iter().sum();
        let total = c * rng.random_range(0.8..0.95);
        if sum > 0.0 {
            col.iter_mut().for_each(|x| *x *= total / sum);
        }
    }
}

/// One trait's requirements over the tasks, from the swarm's expected capacity in it.
fn requirement_column(rng: &mut StdRng, family: Family, capacity: f64, tasks: usize) -> Vec<f64> {
    let fair = capacity / tasks as f64;
    match family {
        Family::Desperate => (0..tasks)
            .map(|_| rng.random_range(1.5..3.0) * fair)
            .collect(),
        Family::Swarm | Family::Generalist => (0..tasks)
            .map(|_| 0.85 * fair * rng.random_range(0.5..1.5))
            .collect(),
        Family::Uneven => (0..tasks)
            .map(|_| {
                if rng.random_bool(0.35) {
                    0.0
                } else {
                    0.8 / 0.65 * fair * rng.random_range(0.3..1.7)
                }
            })
            .collect(),
        Family::Wide => (0..tasks)
            .map(|_| {
                let zero = rng.random_bool(0.2);
                if zero {
                    0.0
                } else {
                    0.85 / 0.8 * fair * rng.random_range(0.5..1.5)
                }
            })
            .collect(),
        Family::Tight => {
            let total = capacity * rng.random_range(0.9..1.0);
            split(rng, total, tasks, 0.0)
        }
        // 0.83-0.9 of the capacity, each task 0.6, 1.0 or 1.4 shares of it.
        Family::Contested => {
            let total = capacity * rng.random_range(0.83..0.9);
            let shares: Vec<f64> = (0..tasks)
                .map(|_| [0.6, 1.0, 1.4][rng.random_range(0..3)])
                .collect();
            let sum: f64 = shares.iter().sum();
            shares.iter().map(|f| total * f / sum).collect()
        }
        _ => {
            let total = capacity * rng.random_range(0.3..0.8);
            split(rng, total, tasks, 0.26)
        }
    }
}

/// `total` split over the tasks by uniform weights, each entry 0 with probability `zero`.
fn split(rng: &mut StdRng, total: f64, tasks: usize, zero: f64) -> Vec<f64> {
    let w: Vec<f64> = (0..tasks)
        .map(|_| {
            if rng.random_bool(zero) {
                0.0
            } else {
                rng.random_range(0.0..1.0)
            }
        })
        .collect();
    let sum: f64 = w.iter().sum();
    w.iter()
        .map(|x| if sum > 0.0 { total * x / sum } else { 0.0 })
        .collect()
}

/// Six significant digits: files stay readable, and the value read back is the value used.
fn round(x: f64) -> f64 {
    if x == 0.0 {
        return 0.0;
    }
    let scale = 10f64.powi(5 - x.abs().log10().floor() as i32);
    (x * scale).round() / scale
}

/// A suite of `count` instances as JSON `{"description", "instances": [...]}`; every
/// instance is validated by the scenario loader before it is written.
pub fn suite(
    family: Family,
    count: usize,
    seed: u64,
    robots: u32,
) -> Result<serde_json::Value, String> {
    let mut instances = Vec::with_capacity(count);
    for index in 0..count {
        let sc = instance(family, seed, index, robots);
        let mut v = scenario::to_json(&sc);
        let text = v.to_string();
        scenario::from_json_str(&text, &sc.name).map_err(|e| format!("{}: {e}", sc.name))?;
        v["family"] = family.name().into();
        instances.push(v);
    }
    Ok(serde_json::json!({
        "description": format!(
            "rata generate --family {family} --count {count} --seed {seed}{}: {}",
            if family.takes_robots() { format!(" --robots {robots}") } else { String::new() },
            family.describe()
        ),
        "instances": instances,
    }))
}
