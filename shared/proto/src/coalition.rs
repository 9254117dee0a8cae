//! Robot-level coalitions: what every bidder knows (the roster of beliefs and the board of
//! who is where) and the task log-success of a coalition with a robot in or out.
//!
//! Aggregates are exact sums (see `fixed`): a coalition's value depends only on who is in
//! it, never on the order they came, so a value a robot predicts for a move equals the
//! board after the move bit for bit, the board can be kept up to date move by move, and a
//! coalition of prior beliefs scores exactly as the species-level solvers score it.

use crate::fixed::{Fixed, MAX_AGGREGATE, fixed_all};
use crate::model::{Assignment, Scenario, VarianceModel};
use crate::success::trait_log_success;
use serde::{Deserialize, Serialize};

/// What a robot believes of its own traits (Gaussian, per trait).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Belief {
    /// The robot's species (index).
    pub species: u16,
    /// Believed mean per trait.
    pub mean: Vec<f64>,
    /// Believed variance per trait.
    pub variance: Vec<f64>,
}

impl Belief {
    /// The belief's values, bit for bit: two robots with the same key are interchangeable.
    fn key(&self) -> (u16, Vec<u64>) {
        let bits = self.mean.iter().chain(&self.variance).map(|v| v.to_bits());
        (self.species, bits.collect())
    }

    /// Shape and range: `traits` finite values in [0, MAX_AGGREGATE] for mean and variance.
    pub fn check(&self, traits: usize, species: u16) -> Result<(), String> {
        if self.species >= species {
            return Err(format!("species {} of {species}", self.species));
        }
        if self.mean.len() != traits || self.variance.len() != traits {
            return Err(format!(
                "{} means and {} variances for {traits} traits",
                self.mean.len(),
                self.variance.len()
            ));
        }
        let ok = |v: &f64| v.is_finite() && (0.0..=MAX_AGGREGATE).contains(v);
        if !self.mean.iter().chain(&self.variance).all(ok) {
            return Err("a trait value is not finite in [0, 1e15]".into());
        }
        Ok(())
    }
}

/// Where a robot is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub enum Slot {
    /// In no coalition.
    Out,
    /// In the coalition of this task.
    Task(u16),
    /// Dropped from the auction (died or stopped answering).
    Gone,
}

impl Slot {
    /// The slot once the tasks are renumbered: a robot at task m goes to `task_map[m]`, or
    /// out where that task is gone.
    pub fn remapped(self, task_map: &[Option<usize>]) -> Slot {
        match self.task() {
            Some(m) => task_map[m].map_or(Slot::Out, |t| Slot::Task(t as u16)),
            None => self,
        }
    }

    /// The task, for a robot at one.
    pub fn task(self) -> Option<usize> {
        match self {
            Slot::Task(m) => Some(m as usize),
            _ => None,
        }
    }

    /// One byte on the wire: task m is m (tasks are at most 64), Out 254, Gone 255.
    pub fn to_byte(self) -> u8 {
        match self {
            Slot::Task(m) => m as u8,
            Slot::Out => 254,
            Slot::Gone => 255,
        }
    }

    /// The slot of a byte, if it names a task below `tasks`, Out or Gone.
    pub fn from_byte(b: u8, tasks: usize) -> Option<Slot> {
        match b {
            254 => Some(Slot::Out),
            255 => Some(Slot::Gone),
            m if (m as usize) < tasks => Some(Slot::Task(m as u16)),
            _ => None,
        }
    }

    /// A small index for bitmasks: Out 0, task m at m + 1 (Gone has none).
    fn index(self) -> Option<u32> {
        match self {
            Slot::Out => Some(0),
            Slot::Task(m) => Some(m as u32 + 1),
            Slot::Gone => None,
        }
    }
}

/// The roster as it travels: distinct beliefs once each, then a class per robot (a
/// thousand robots of four species cost four beliefs and a thousand small integers).
#[derive(Serialize, Deserialize)]
struct RosterWire {
    variance_model: VarianceModel,
    num_species: u16,
    requirement: Vec<Vec<Option<f64>>>,
    classes: Vec<Belief>,
    class_of: Vec<u32>,
}

/// The static part every bidder knows: tasks, variance model and every robot's belief.
/// Robots with the same belief form a class; robots of one class are interchangeable.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "RosterWire", into = "RosterWire")]
pub struct Roster {
    /// How a coalition's variance grows with its members.
    pub variance_model: VarianceModel,
    /// Species in the scenario.
    pub num_species: u16,
    /// Per task, the requirement per trait (None: unconstrained).
    pub requirement: Vec<Vec<Option<f64>>>,
    /// Distinct beliefs, in the order robot ids first show them.
    pub classes: Vec<Belief>,
    /// Robot i's class; robot ids are indices into this list.
    pub class_of: Vec<u32>,
    /// Per class, means then variances on the exact grid, end to end (width 2U): a robot
    /// catching up on a thousand moves reads one line per move, not three scattered ones.
    fixed: Vec<Fixed>,
    /// Robot i's species (read on every join and leave, in id order).
    species_of: Vec<u16>,
    /// Per trait, the largest mean plus variance of any belief (bounds' rounding slack).
    max_value: Vec<f64>,
    /// Every class's means then variances, end to end: a search over thousands of swap
    /// partners reads them in a stream, where a belief's two allocations scattered over the
    /// heap leave a robot process waiting on memory.
    flat: Vec<f64>,
    /// Per class, its index among the classes of two robots or more (`u32::MAX` for a
    /// class of one): only those are counted per slot on a board, so a swarm of robots with
    /// their own beliefs (measured knowledge: a class each) carries no counts at all.
    group_class: Vec<u32>,
    /// How many classes have two robots or more.
    group_classes: usize,
    /// Single joins valued so far (see `join_value`).
    join_memo: crate::join_memo::JoinMemo,
}

impl From<Roster> for RosterWire {
    fn from(r: Roster) -> Self {
        RosterWire {
            variance_model: r.variance_model,
            num_species: r.num_species,
            requirement: r.requirement,
            classes: r.classes,
            class_of: r.class_of,
        }
    }
}

impl TryFrom<RosterWire> for Roster {
    type Error = String;
    /// Everything a roster from the wire must satisfy before any index into it is used.
    fn try_from(w: RosterWire) -> Result<Self, String> {
        let traits = w.requirement.first().map_or(0, Vec::len);
        if w.requirement.is_empty() || traits == 0 || w.num_species == 0 {
            return Err("a roster needs tasks, traits and species".into());
        }
        if let Some(m) = w.requirement.iter().position(|r| r.len() != traits) {
            return Err(format!("task {m} has a requirement of another length"));
        }
        let req_ok =
            |r: &Option<f64>| r.is_none_or(|v| v.is_finite() && (0.0..=MAX_AGGREGATE).contains(&v));
        if !w.requirement.iter().flatten().all(req_ok) {
            return Err("a requirement is not finite in [0, 1e15]".into());
        }
        for (c, b) in w.classes.iter().enumerate() {
            b.check(traits, w.num_species)
                .map_err(|e| format!("class {c}: {e}"))?;
        }
        if w.class_of.iter().any(|&c| c as usize >= w.classes.len()) {
            return Err("a robot's class is out of range".into());
        }
        let roster = Roster::assemble(
            w.variance_model,
            w.num_species,
            w.requirement,
            w.classes,
            w.class_of,
        );
        if roster.variance_model == VarianceModel::Correlated && roster.species_variance().is_none()
        {
            return Err("a correlated roster needs one variance per species".into());
        }
        Ok(roster)
    }
}

impl Roster {
    fn assemble(
        variance_model: VarianceModel,
        num_species: u16,
        requirement: Vec<Vec<Option<f64>>>,
        classes: Vec<Belief>,
        class_of: Vec<u32>,
    ) -> Self {
        let fixed = classes
            .iter()
            .flat_map(|b| fixed_all(&b.mean).into_iter().chain(fixed_all(&b.variance)))
            .collect();
        let species_of = class_of
            .iter()
            .map(|&c| classes[c as usize].species)
            .collect();
        let traits = requirement.first().map_or(0, Vec::len);
        let max_value = (0..traits)
            .map(|u| {
                classes
                    .iter()
                    .map(|b| b.mean[u] + b.variance[u])
                    .fold(0.0, f64::max)
            })
            .collect();
        let flat = classes
            .iter()
            .flat_map(|b| b.mean.iter().chain(&b.variance).copied())
            .collect();
        let mut members = vec![0u32; classes.len()];
        for &c in &class_of {
            members[c as usize] += 1;
        }
        let mut group_classes = 0;
        let group_class = members
            .iter()
            .map(|&n| {
                if n < 2 {
                    return u32::MAX;
                }
                group_classes += 1;
                group_classes as u32 - 1
            })
            .collect();
        Roster {
            variance_model,
            num_species,
            requirement,
            classes,
            class_of,
            fixed,
            species_of,
            max_value,
            flat,
            group_class,
            group_classes,
            join_memo: Default::default(),
        }
    }

    /// Prior knowledge: every robot believes its species' distribution; ids in species order.
    pub fn prior(scenario: &Scenario) -> Self {
        let beliefs = scenario.species.iter().enumerate().flat_map(|(s, sp)| {
            std::iter::repeat_n(
                Belief {
                    species: s as u16,
                    mean: sp.mean.clone(),
                    variance: sp.variance.clone(),
                },
                sp.count as usize,
            )
        });
        Roster::new(scenario, beliefs.collect())
    }

    /// The roster of robots with these beliefs (robot i believes `beliefs[i]`).
    pub fn new(scenario: &Scenario, beliefs: Vec<Belief>) -> Self {
        let mut classes: Vec<Belief> = Vec::new();
        let mut index = std::collections::HashMap::new();
        let class_of = beliefs
            .into_iter()
            .map(|b| {
                *index.entry(b.key()).or_insert_with(|| {
                    classes.push(b);
                    classes.len() as u32 - 1
                })
            })
            .collect();
        Roster::assemble(
            scenario.variance_model,
            scenario.num_species() as u16,
            scenario
                .tasks
                .iter()
                .map(|t| t.requirement.clone())
                .collect(),
            classes,
            class_of,
        )
    }

    /// Tasks.
    pub fn num_tasks(&self) -> usize {
        self.requirement.len()
    }
    /// Traits.
    pub fn num_traits(&self) -> usize {
        self.requirement.first().map_or(0, Vec::len)
    }
    /// Robots, registered or not.
    pub fn num_robots(&self) -> usize {
        self.class_of.len()
    }
    /// What `robot` believes of its traits (its class's belief).
    pub fn belief(&self, robot: usize) -> &Belief {
        &self.classes[self.class_of[robot] as usize]
    }
    /// `robot`'s species.
    pub fn species(&self, robot: usize) -> u16 {
        self.species_of[robot]
    }

    /// Class `c`'s means then variances on the exact grid.
    #[inline]
    fn fixed_class(&self, c: usize) -> (&[Fixed], &[Fixed]) {
        let u = self.num_traits();
        self.fixed[c * 2 * u..(c + 1) * 2 * u].split_at(u)
    }

    /// Robot `robot`'s means then variances on the exact grid.
    #[inline]
    fn fixed_belief(&self, robot: usize) -> (&[Fixed], &[Fixed]) {
        self.fixed_class(self.class_of[robot] as usize)
    }

    /// Robot `robot`'s means then variances, from the flat table.
    #[inline]
    fn flat_belief(&self, robot: usize) -> &[f64] {
        let w = 2 * self.num_traits();
        let c = self.class_of[robot] as usize;
        &self.flat[c * w..(c + 1) * w]
    }

    /// Two robots whose exchange changes nothing (same belief).
    pub fn interchangeable(&self, a: usize, b: usize) -> bool {
        self.class_of[a] == self.class_of[b]
    }

    /// Correlated model: the one variance of each species (None if a species has two).
    fn species_variance(&self) -> Option<Vec<Option<&[Fixed]>>> {
        let mut per: Vec<Option<&[Fixed]>> = vec![None; self.num_species as usize];
        for (c, b) in self.classes.iter().enumerate() {
            let (_, var) = self.fixed_class(c);
            match per[b.species as usize] {
                Some(v) if v != var => return None,
                _ => per[b.species as usize] = Some(var),
            }
        }
        Some(per)
    }

    /// How robot `robot` changes a coalition's variance sum for trait `u` when it joins one
    /// that has `n` robots of its species (correlated: (n+1)^2 - n^2 = 2n+1 times the
    /// species variance).
    #[inline]
    fn variance_step(&self, robot: usize, n: u32, u: usize) -> Fixed {
        let var = self.fixed_belief(robot).1[u];
        match self.variance_model {
            VarianceModel::Independent => var,
            VarianceModel::Correlated => var.times(2 * n as u64 + 1),
        }
    }

    /// How `k` robots of `robot`'s class change a coalition's variance sum for trait `u`
    /// when they join one that has `n` robots of their species: k times the variance
    /// (independent), or (n+k)^2 - n^2 = k(2n+k) times it (correlated). The same sum as k
    /// joins one by one, exactly: a group's value equals the board after it, bit for bit.
    #[inline]
    fn group_variance_step(&self, robot: usize, n: u32, k: u32, u: usize) -> Fixed {
        if k == 1 {
            return self.variance_step(robot, n, u);
        }
        let var = self.fixed_belief(robot).1[u];
        match self.variance_model {
            VarianceModel::Independent => var.times(k as u64),
            VarianceModel::Correlated => var.times(k as u64 * (2 * n as u64 + k as u64)),
        }
    }

    /// The mean sum of `k` robots of `robot`'s class for trait `u`.
    #[inline]
    fn group_mean(&self, robot: usize, k: u32, u: usize) -> Fixed {
        let mean = self.fixed_belief(robot).0[u];
        if k == 1 { mean } else { mean.times(k as u64) }
    }

    /// An empty coalition (exactly 0 in every trait).
    pub fn empty_coalition(&self) -> Coalition {
        Coalition {
            mean: vec![Fixed::ZERO; self.num_traits()],
            variance: vec![Fixed::ZERO; self.num_traits()],
            species: vec![0; self.num_species as usize],
            size: 0,
        }
    }

    /// Adds `robot` to coalition `c`, exactly (fixed-point sums).
    pub fn join(&self, c: &mut Coalition, robot: usize) {
        let s = self.species(robot) as usize;
        let (mean, _) = self.fixed_belief(robot);
        let n = c.species[s];
        for (u, (m, v)) in c.mean.iter_mut().zip(c.variance.iter_mut()).enumerate() {
            *m += mean[u];
            *v += self.variance_step(robot, n, u);
        }
        c.species[s] += 1;
        c.size += 1;
    }

    /// Takes `robot` out of coalition `c`, exactly.
    pub fn leave(&self, c: &mut Coalition, robot: usize) {
        let s = self.species(robot) as usize;
        c.species[s] -= 1;
        c.size -= 1;
        let (mean, _) = self.fixed_belief(robot);
        let n = c.species[s];
        for (u, (m, v)) in c.mean.iter_mut().zip(c.variance.iter_mut()).enumerate() {
            *m -= mean[u];
            *v -= self.variance_step(robot, n, u);
        }
    }

    /// ln P of task m for coalition `c`.
    pub fn value(&self, m: usize, c: &Coalition) -> f64 {
        self.value_with(m, c, None, None)
    }

    /// ln P of task m for coalition `c` with robot `out` gone from it and robot `into`
    /// added (either or both may be None). The same sums as `leave` then `join`, without
    /// changing `c`: the robots' bids and the auctioneer's checks both come from here.
    pub fn value_with(
        &self,
        m: usize,
        c: &Coalition,
        out: Option<usize>,
        into: Option<usize>,
    ) -> f64 {
        self.value_with_groups(m, c, out.map(|i| (i, 1)), into.map(|j| (j, 1)))
    }

    /// Task m's ln P_m with robot `me` joining its coalition `c`, as `value_with(m, c, None,
    /// Some(me))`, remembered (`join_memo`): a growth bid values every task, and most are as
    /// they were at the robot's last bid.
    pub fn join_value(&self, m: usize, c: &Coalition, me: usize) -> f64 {
        let key = (self.class_of[me], m as u16);
        self.join_memo
            .get_or(key, c, || self.value_with_groups(m, c, None, Some((me, 1))))
    }

    /// Same, with groups: `(robot, k)` stands for k robots of that robot's class (all of
    /// one class are interchangeable, so which k does not matter), leaving and joining.
    pub fn value_with_groups(
        &self,
        m: usize,
        c: &Coalition,
        out: Option<(usize, u32)>,
        into: Option<(usize, u32)>,
    ) -> f64 {
        self.value_with_groups_above(m, c, (out, into), f64::NEG_INFINITY)
    }

    /// Same, but once the sum falls below `floor` it stops there and returns what it has:
    /// a value below `floor` and at least the exact one (every trait's ln Phi is at most 0,
    /// so the partial sums only fall). A search that rejects any value below `floor`
    /// decides the same as with the exact value, and what it keeps was summed whole.
    pub fn value_with_groups_above(
        &self,
        m: usize,
        c: &Coalition,
        (out, into): (Option<Group>, Option<Group>),
        floor: f64,
    ) -> f64 {
        let out_species = out.map(|(i, _)| self.species(i) as usize);
        let mut total = 0.0;
        for (u, req) in self.requirement[m].iter().enumerate() {
            let Some(req) = *req else { continue };
            let (mut mean, mut var) = (c.mean[u], c.variance[u]);
            let mut left = 0;
            if let (Some((i, k)), Some(s)) = (out, out_species) {
                mean -= self.group_mean(i, k, u);
                var -= self.group_variance_step(i, c.species[s] - k, k, u);
                left = k;
            }
            if let Some((j, k)) = into {
                let s = self.species(j) as usize;
                let n = c.species[s] - if out_species == Some(s) { left } else { 0 };
                mean += self.group_mean(j, k, u);
                var += self.group_variance_step(j, n, k, u);
            }
            total += trait_log_success(mean.to_f64(), var.to_f64(), req);
            if total == f64::NEG_INFINITY || total < floor {
                break;
            }
        }
        total
    }
}

/// Per task and trait, the tangent of ln Phi at the coalition's current z. ln Phi is
/// concave, so its tangent bounds it from above everywhere: a candidate's bound costs a
/// square root per trait where its exact value costs an erfc, and a search may skip every
/// candidate whose bound cannot win.
pub struct Tangents {
    traits: usize,
    /// Tasks x traits; None where the coalition is degenerate (variance 0: no tangent).
    at: Vec<Option<Tangent>>,
}

#[derive(Clone, Copy)]
struct Tangent {
    z: f64,
    value: f64,
    slope: f64,
    /// The coalition's aggregates as f64 (the bound works in f64, with slack for it).
    mean: f64,
    var: f64,
    req: f64,
}

/// Relative slack added to every bound, so that rounding never puts a bound below the
/// value it bounds.
const BOUND_SLACK: f64 = 1e-9;

impl Roster {
    /// The tangents of every task's traits on `board`.
    pub fn tangents(&self, board: &Board) -> Tangents {
        let u = self.num_traits();
        let mut at = Vec::with_capacity(self.num_tasks() * u);
        for (m, c) in board.coalitions.iter().enumerate() {
            for t in 0..u {
                let tangent = self.requirement[m][t].and_then(|req| {
                    let (mean, var) = (c.mean[t].to_f64(), c.variance[t].to_f64());
                    (var > 0.0).then(|| {
                        let z = (mean - req) / var.sqrt();
                        let value = crate::normal::log_phi(z);
                        // d ln Phi / dz = pdf / cdf, in logs to survive the far tail.
                        let slope =
                            (-0.5 * z * z - 0.5 * (2.0 * std::f64::consts::PI).ln() - value).exp();
                        Tangent {
                            z,
                            value,
                            slope,
                            mean,
                            var,
                            req,
                        }
                    })
                });
                at.push(tangent);
            }
        }
        Tangents { traits: u, at }
    }

    /// An upper bound of `value_with(m, c, out, into)`, from the tangents of `c`'s board.
    /// Computed in f64 from the aggregates (not exactly, as `value_with` is: the exact sums
    /// cost an i128 conversion per trait), with slack for every rounding on the way.
    pub fn value_bound_with(
        &self,
        tangents: &Tangents,
        m: usize,
        c: &Coalition,
        out: Option<usize>,
        into: Option<usize>,
    ) -> f64 {
        let out_species = out.map(|i| self.species(i) as usize);
        let step = |n: u32, var: f64| match self.variance_model {
            VarianceModel::Independent => var,
            VarianceModel::Correlated => (2 * n as u64 + 1) as f64 * var,
        };
        let mut total = 0.0;
        for u in 0..tangents.traits {
            let Some(t) = tangents.at[m * tangents.traits + u] else {
                if self.requirement[m][u].is_some() {
                    // Degenerate now: no tangent, so the exact value, once.
                    return self.value_with(m, c, out, into);
                }
                continue;
            };
            let (mut mean, mut var, mut scale) = (t.mean, t.var, t.mean.abs() + t.var);
            if let (Some(i), Some(s)) = (out, out_species) {
                let b = self.belief(i);
                mean -= b.mean[u];
                let v = step(c.species[s] - 1, b.variance[u]);
                var -= v;
                scale += b.mean[u] + v;
            }
            if let Some(j) = into {
                let s = self.species(j) as usize;
                let n = c.species[s] - u32::from(out_species == Some(s));
                let b = self.belief(j);
                mean += b.mean[u];
                let v = step(n, b.variance[u]);
                var += v;
                scale += b.mean[u] + v;
            }
            // The f64 sums are off the exact ones by at most a few ulps of `scale`; where
            // that could flip the sign of the variance, take the exact value.
            let err = scale * 1e-14;
            if var <= 4.0 * err {
                return self.value_with(m, c, out, into);
            }
            let sd = var.sqrt();
            let z = (mean - t.req) / sd;
            // A bound on how far this z can be from the exact one.
            let dz = (err + (mean - t.req).abs() * err / var) / sd + z.abs() * 1e-14;
            let rise = t.slope * (z - t.z) + t.slope * dz;
            let slack = BOUND_SLACK * (t.value.abs() + rise.abs()) + 1e-300;
            total += (t.value + rise + slack).min(0.0);
        }
        total
    }
}

/// The bound of one task's value over many swap partners, with everything that does not
/// depend on the partner worked out once: per trait, z = (c + sign x mu_j) /
/// sqrt(d + sign x var_j), where the robot bidding leaves (sign +1: the partner comes in)
/// or joins (sign -1: the partner goes). Independent model only (under the correlated
/// one robots are species priors, few classes, and the general bound serves).
struct SwapSide {
    sign: f64,
    /// Per constrained trait: c, d, its tangent, and the rounding allowance of its sums.
    traits: Vec<(usize, f64, f64, Tangent, f64)>,
}

impl SwapSide {
    /// The bound with a partner of belief `b` (means then variances), or None where the
    /// f64 sums are too close to a zero variance to trust (the exact value is needed then).
    #[inline]
    fn bound(&self, b: &[f64]) -> Option<f64> {
        let traits = b.len() / 2;
        let mut total = 0.0;
        for &(u, c, d, t, err) in &self.traits {
            let var = d + self.sign * b[traits + u];
            if var <= 4.0 * err {
                return None;
            }
            // One division: z = num / sd and the allowance (err + |num| err / var) / sd,
            // both from 1/sd (its rounding is inside the allowance's z term).
            let inv_sd = 1.0 / var.sqrt();
            let num = c + self.sign * b[u];
            let z = num * inv_sd;
            let dz = err * (1.0 + num.abs() * inv_sd * inv_sd) * inv_sd + z.abs() * 1e-14;
            let rise = t.slope * (z - t.z + dz);
            total +=
                (t.value + rise + BOUND_SLACK * (t.value.abs() + rise.abs()) + 1e-300).min(0.0);
        }
        Some(total)
    }
}

/// Upper bounds of the two tasks a swap of robot `me` touches, each worked out only when
/// needed, with everything that does not depend on the partner done once: a swap search
/// over thousands of partners costs a few square roots for most of them.
pub struct SwapBounds<'a> {
    roster: &'a Roster,
    board: &'a Board,
    tangents: &'a Tangents,
    me: usize,
    here: Option<SwapSide>,
    there: Vec<Option<SwapSide>>,
    /// The bounds of me's task so far, by the partner's class (NaN: not yet): a partner
    /// there stands for its class, whatever its own task, so partners of one class on
    /// different tasks share it.
    here_by_class: Vec<std::cell::Cell<f64>>,
}

impl<'a> SwapBounds<'a> {
    /// The bounds robot `me` uses to prune its swaps on `board`, whose tangents are
    /// `tangents` (`Roster::tangents`: the same for every bidder on the board).
    pub fn new(roster: &'a Roster, board: &'a Board, tangents: &'a Tangents, me: usize) -> Self {
        let here = board.slots[me]
            .task()
            .and_then(|m| roster.swap_side(tangents, m, me, true));
        let there = (0..roster.num_tasks())
            .map(|m| roster.swap_side(tangents, m, me, false))
            .collect();
        SwapBounds {
            roster,
            board,
            tangents,
            me,
            here,
            there,
            here_by_class: vec![std::cell::Cell::new(f64::NAN); roster.classes.len()],
        }
    }

    /// A bound of me's task with me out and `j` in.
    pub fn here(&self, m: usize, j: usize) -> f64 {
        let known = &self.here_by_class[self.roster.class_of[j] as usize];
        if known.get().is_nan() {
            known.set(self.side(self.here.as_ref(), m, self.me, j));
        }
        known.get()
    }

    /// A bound of `j`'s task `m` with `j` out and me in.
    pub fn there(&self, m: usize, j: usize) -> f64 {
        self.side(self.there[m].as_ref(), m, j, self.me)
    }

    fn side(&self, side: Option<&SwapSide>, m: usize, out: usize, into: usize) -> f64 {
        let partner = if out == self.me { into } else { out };
        side.and_then(|s| s.bound(self.roster.flat_belief(partner)))
            .unwrap_or_else(|| {
                self.roster.value_bound_with(
                    self.tangents,
                    m,
                    &self.board.coalitions[m],
                    Some(out),
                    Some(into),
                )
            })
    }
}

impl Roster {
    /// The swap side of task `m` for robot `me`: `me` leaves it (and a partner joins) or
    /// joins it (and a partner leaves). None if a constrained trait has no tangent (a
    /// degenerate coalition) or the model is correlated.
    fn swap_side(
        &self,
        tangents: &Tangents,
        m: usize,
        me: usize,
        me_leaves: bool,
    ) -> Option<SwapSide> {
        if self.variance_model != VarianceModel::Independent {
            return None;
        }
        let b = self.belief(me);
        let sign = if me_leaves { 1.0 } else { -1.0 };
        let mut traits = Vec::new();
        for u in 0..tangents.traits {
            if self.requirement[m][u].is_none() {
                continue;
            }
            let t = tangents.at[m * tangents.traits + u]?;
            let (c, d) = (
                t.mean - sign * b.mean[u] - t.req,
                t.var - sign * b.variance[u],
            );
            // The f64 sums are off the exact ones by at most a few ulps of their scale.
            let scale = t.mean.abs() + t.var + b.mean[u] + b.variance[u] + self.max_value[u];
            traits.push((u, c, d, t, scale * 1e-14));
        }
        Some(SwapSide { sign, traits })
    }
}

/// `(robot, k)`: k robots of that robot's class, leaving or joining a coalition together.
pub type Group = (usize, u32);

/// A task's coalition as sums: per trait the exact mean and variance aggregates (the
/// variance under the roster's model), and robots per species.
#[derive(Debug, Clone, PartialEq)]
pub struct Coalition {
    /// Exact sum of the members' trait means, per trait.
    pub mean: Vec<Fixed>,
    /// Exact aggregate variance per trait, under the roster's variance model.
    pub variance: Vec<Fixed>,
    /// Members per species.
    pub species: Vec<u32>,
    /// Members.
    pub size: u32,
}

/// The allocation as every bidder sees it in a round: who is where, each task's coalition
/// and its log-success. Only `slots` travels: the rest follows from it and the roster.
#[derive(Debug, Clone, PartialEq)]
pub struct Board {
    /// Every robot's slot, by id.
    pub slots: Vec<Slot>,
    /// Each task's coalition.
    pub coalitions: Vec<Coalition>,
    /// Each task's ln P_m.
    pub task_log_success: Vec<f64>,
    /// Robots per (class, slot), class-major over Out then the tasks: the largest group the
    /// lowest robot of a class in a slot may lead (see `group_size`).
    class_slot: Vec<u32>,
}

impl Board {
    /// The board of `slots` (one per robot of the roster), summed from scratch.
    pub fn compute(roster: &Roster, slots: Vec<Slot>) -> Self {
        let mut coalitions = vec![roster.empty_coalition(); roster.num_tasks()];
        for (i, slot) in slots.iter().enumerate() {
            if let Some(m) = slot.task() {
                roster.join(&mut coalitions[m], i);
            }
        }
        let task_log_success = (0..roster.num_tasks())
            .map(|m| roster.value(m, &coalitions[m]))
            .collect();
        let mut class_slot = vec![0; roster.group_classes * (roster.num_tasks() + 1)];
        for (i, slot) in slots.iter().enumerate() {
            if let Some(at) = class_slot_index(roster, i, *slot) {
                class_slot[at] += 1;
            }
        }
        Board {
            slots,
            coalitions,
            task_log_success,
            class_slot,
        }
    }

    /// Robots of `robot`'s class in its slot: the group it may lead if it is the lowest of
    /// them, as bidders are (0 if it is gone).
    pub fn group_size(&self, roster: &Roster, robot: usize) -> u32 {
        match (
            self.slots[robot],
            class_slot_index(roster, robot, self.slots[robot]),
        ) {
            (Slot::Gone, _) => 0,
            (_, Some(at)) => self.class_slot[at],
            (_, None) => 1,
        }
    }

    /// Robot `robot` goes from `from` to `to` in the class counts.
    fn count_move(&mut self, roster: &Roster, robot: usize, from: Slot, to: Slot) {
        if let Some(at) = class_slot_index(roster, robot, from) {
            self.class_slot[at] -= 1;
        }
        if let Some(at) = class_slot_index(roster, robot, to) {
            self.class_slot[at] += 1;
        }
    }

    /// Moves robot `robot` to `to`, keeping the sums and values of the two tasks current.
    pub fn move_robot(&mut self, roster: &Roster, robot: usize, to: Slot) {
        let from = self.slots[robot];
        if from == to {
            return;
        }
        if let Some(m) = from.task() {
            roster.leave(&mut self.coalitions[m], robot);
        }
        if let Some(m) = to.task() {
            roster.join(&mut self.coalitions[m], robot);
        }
        self.count_move(roster, robot, from, to);
        self.slots[robot] = to;
        for m in [from.task(), to.task()].into_iter().flatten() {
            self.task_log_success[m] = roster.value(m, &self.coalitions[m]);
        }
    }

    /// Brings the board to `slots`: the robots that moved leave and join, and each task
    /// that changed is scored once (a robot catching up on many rounds pays for its
    /// changes, not for a score per move).
    pub fn set_slots(&mut self, roster: &Roster, slots: &[Slot]) {
        let changes: Vec<(usize, Slot)> = slots.iter().copied().enumerate().collect();
        self.set_changes(roster, &changes);
    }

    /// Same, from a list of (robot, new slot).
    pub fn set_changes(&mut self, roster: &Roster, changes: &[(usize, Slot)]) {
        let mut changed = vec![false; self.coalitions.len()];
        for &(i, to) in changes {
            let from = self.slots[i];
            if from == to {
                continue;
            }
            if let Some(m) = from.task() {
                roster.leave(&mut self.coalitions[m], i);
                changed[m] = true;
            }
            if let Some(m) = to.task() {
                roster.join(&mut self.coalitions[m], i);
                changed[m] = true;
            }
            self.count_move(roster, i, from, to);
            self.slots[i] = to;
        }
        for (m, c) in changed.into_iter().enumerate() {
            if c {
                self.task_log_success[m] = roster.value(m, &self.coalitions[m]);
            }
        }
    }

    /// The robots at each of `num_tasks` tasks, ascending.
    pub fn members(&self, num_tasks: usize) -> Vec<Vec<usize>> {
        members_by_task(num_tasks, &self.slots)
    }
}

/// The robots at each of `num_tasks` tasks on `slots`, ascending.
pub fn members_by_task(num_tasks: usize, slots: &[Slot]) -> Vec<Vec<usize>> {
    let mut members = vec![Vec::new(); num_tasks];
    for (i, slot) in slots.iter().enumerate() {
        if let Some(m) = slot.task() {
            members[m].push(i);
        }
    }
    members
}

/// The lowest id of every (slot, class) pair among `slots`, in id order: each stands for
/// the robots interchangeable with it (same belief, same place).
pub fn representatives(roster: &Roster, slots: &[Slot]) -> Vec<u32> {
    // Slots index at most 65 (Out and 64 tasks): one u128 of seen slots per class.
    let mut seen = vec![0u128; roster.classes.len()];
    let mut out = Vec::new();
    for (i, slot) in slots.iter().enumerate() {
        let Some(s) = slot.index() else { continue };
        let mask = &mut seen[roster.class_of[i] as usize];
        if *mask & (1 << s) == 0 {
            *mask |= 1 << s;
            out.push(i as u32);
        }
    }
    out
}

/// Robots that move together in one award: `lead` and the next `count - 1` robots by id of
/// its class in its slot (interchangeable with it, so the lowest ones stand for any).
/// None if there are not that many.
pub fn group_members(
    roster: &Roster,
    slots: &[Slot],
    lead: usize,
    count: u32,
) -> Option<Vec<usize>> {
    let (class, slot) = (roster.class_of[lead], slots[lead]);
    let members: Vec<usize> = std::iter::once(lead)
        .chain((lead + 1..slots.len()).filter(|&i| roster.class_of[i] == class && slots[i] == slot))
        .take(count as usize)
        .collect();
    (count >= 1 && members.len() == count as usize).then_some(members)
}

/// Where robot `robot` in `slot` counts in a board's class counts (None if it is gone, or
/// the only robot of its class).
fn class_slot_index(roster: &Roster, robot: usize, slot: Slot) -> Option<usize> {
    let s = slot.index()? as usize;
    let g = roster.group_class[roster.class_of[robot] as usize];
    (g != u32::MAX).then(|| g as usize * (roster.num_tasks() + 1) + s)
}

/// Counts robots per task and species.
pub fn to_assignment(roster: &Roster, slots: &[Slot]) -> Assignment {
    let mut x = Assignment::empty(roster.num_tasks(), roster.num_species as usize);
    for (i, slot) in slots.iter().enumerate() {
        if let Some(m) = slot.task() {
            x.add(m, roster.species(i) as usize, 1);
        }
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::emergency_response;
    use crate::success::task_log_success;

    #[test]
    fn moves_keep_the_board_equal_to_one_summed_from_scratch() {
        for model in [VarianceModel::Independent, VarianceModel::Correlated] {
            let mut sc = emergency_response();
            sc.variance_model = model;
            let roster = Roster::prior(&sc);
            let n = roster.num_robots();
            let mut board = Board::compute(&roster, vec![Slot::Out; n]);
            let plan = [
                (0, 0),
                (7, 1),
                (1, 0),
                (8, 0),
                (0, 1),
                (7, 2),
                (3, 1),
                (1, 2),
            ];
            for (robot, to) in plan {
                let to = if to == 2 { Slot::Out } else { Slot::Task(to) };
                // The prediction equals the board after the move, bit for bit.
                let from = board.slots[robot];
                let predicted: Vec<f64> = (0..2)
                    .map(|m| {
                        let out = (from.task() == Some(m)).then_some(robot);
                        let into = (to.task() == Some(m)).then_some(robot);
                        roster.value_with(m, &board.coalitions[m], out, into)
                    })
                    .collect();
                board.move_robot(&roster, robot, to);
                assert_eq!(predicted, board.task_log_success);
                assert_eq!(board, Board::compute(&roster, board.slots.clone()));
                let mut caught_up = Board::compute(&roster, vec![Slot::Out; n]);
                caught_up.set_slots(&roster, &board.slots);
                assert_eq!(caught_up, board);
            }
            // And a coalition of prior beliefs scores as the species-level formula does.
            let x = to_assignment(&roster, &board.slots);
            for m in 0..2 {
                assert_eq!(
                    board.task_log_success[m],
                    task_log_success(&sc, m, x.coalition(m))
                );
            }
        }
    }

    #[test]
    fn the_roster_travels_as_classes_and_refuses_bad_shapes() {
        let sc = emergency_response();
        let roster = Roster::prior(&sc);
        assert_eq!(roster.classes.len(), 2);
        let json = serde_json::to_string(&roster).unwrap();
        let back: Roster = serde_json::from_str(&json).unwrap();
        assert_eq!(back, roster);
        let ragged = json.replacen("[11.0,0.0]", "[11.0]", 1);
        assert!(serde_json::from_str::<Roster>(&ragged).is_err());
        let bad_class = json.replacen("\"class_of\":[0", "\"class_of\":[7", 1);
        assert!(serde_json::from_str::<Roster>(&bad_class).is_err());
    }

    /// Class counts only for classes of two robots or more: robots of their own beliefs
    /// (measured knowledge) carry none, and each is a group of one.
    #[test]
    fn only_classes_of_several_robots_are_counted_per_slot() {
        let sc = emergency_response();
        let prior = Roster::prior(&sc);
        let board = Board::compute(&prior, vec![Slot::Out; 15]);
        assert_eq!(board.class_slot.len(), 2 * 3);
        assert_eq!(board.group_size(&prior, 0), 6);
        let own: Vec<Belief> = (0..15)
            .map(|i| Belief {
                species: (i >= 7) as u16,
                mean: vec![1.0 + i as f64, 1.0],
                variance: vec![0.5, 0.5],
            })
            .collect();
        let measured = Roster::new(&sc, own);
        let mut board = Board::compute(&measured, vec![Slot::Out; 15]);
        assert!(board.class_slot.is_empty());
        board.move_robot(&measured, 3, Slot::Task(1));
        board.move_robot(&measured, 4, Slot::Gone);
        let sizes: Vec<u32> = [0, 3, 4]
            .iter()
            .map(|&i| board.group_size(&measured, i))
            .collect();
        assert_eq!(sizes, [1, 1, 0]);
    }

    #[test]
    fn representatives_are_the_lowest_ids_per_slot_and_class() {
        let sc = emergency_response();
        let roster = Roster::prior(&sc);
        let mut slots = vec![Slot::Out; 15];
        slots[0] = Slot::Task(1);
        slots[2] = Slot::Task(1);
        slots[6] = Slot::Gone;
        assert_eq!(representatives(&roster, &slots), vec![0, 1, 7]);
    }
}
