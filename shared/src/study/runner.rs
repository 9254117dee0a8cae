//! One cell of a study: an instance under one seed and one knowledge condition, allocated by
//! every method, each allocation scored under its beliefs, against the optimum (or the
//! certified bound), and against ground truth.

use super::truth::{self, Truth};
use crate::swarm::{self, SwarmConfig, TransportKind};
use rata_proto::bidding::Stages;
use rata_proto::coalition::{Belief, Board, Roster, Slot};
use rata_proto::knowledge::{Knowledge, robot_seed, sample_robot};
use rata_proto::lanes;
use rata_proto::model::{Assignment, Scenario};
use rata_proto::objective::min_log;
use rata_proto::success::assignment_log_success;
use rata_solvers::reference::{self, Reference};
use rata_solvers::scenario::Instance;
use rata_solvers::{self as solvers, Cancel, Method, Options, greedy};
use std::fmt;
use std::str::FromStr;
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};

/// A study's method: the decentralized auction, or a centralized solver.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StudyMethod {
    /// The decentralized auction, over the study's transport.
    Auction,
    /// A centralized solver.
    Central(Method),
}

impl StudyMethod {
    /// The method's name, as `--methods` takes it.
    pub fn name(self) -> &'static str {
        match self {
            StudyMethod::Auction => "auction",
            StudyMethod::Central(m) => m.name(),
        }
    }
}

impl fmt::Display for StudyMethod {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for StudyMethod {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        if s == "auction" {
            return Ok(StudyMethod::Auction);
        }
        s.parse::<Method>()
            .map(StudyMethod::Central)
            .map_err(|e| format!("{e}, or auction"))
    }
}

/// One knowledge condition: the paper's prior beliefs, or robots that measured themselves.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Condition {
    /// What the robots know of their traits.
    pub knowledge: Knowledge,
}

impl Condition {
    /// Whether the robots measured themselves.
    pub fn measured(&self) -> bool {
        matches!(self.knowledge, Knowledge::Measured { .. })
    }
    /// The noise column: 0 under prior knowledge.
    pub fn obs_noise(&self) -> f64 {
        match self.knowledge {
            Knowledge::Prior => 0.0,
            Knowledge::Measured { obs_noise } => obs_noise,
        }
    }
}

/// One row of `results.csv` (see docs/guide.md for each column).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Row {
    /// The instance's name.
    pub instance: String,
    /// The family the instance was drawn from (or `paper`).
    pub family: String,
    /// The seed of the robots' true traits and measurements, and of random.
    pub seed: u64,
    /// `prior` or `measured`.
    pub knowledge: String,
    /// The measurement noise (0 under prior knowledge).
    pub obs_noise: f64,
    /// The method that made the allocation (`auction`, `exact`, ...).
    pub method: String,
    /// min_m P_m under the robots' beliefs.
    pub min_success: f64,
    /// min_m ln P_m.
    pub min_log_success: f64,
    /// min success over the optimum's.
    pub ratio_to_optimum: Option<f64>,
    /// min success over the certified bound's, where exact was beyond its budget.
    pub ratio_to_bound: Option<f64>,
    /// Monte Carlo: the least task success rate.
    pub truth_min_task_rate: f64,
    /// Monte Carlo: the rate at which every task succeeded.
    pub truth_all_rate: f64,
    /// Its 95% Wilson interval, low end.
    pub truth_all_ci_lo: f64,
    /// The high end of that 95% interval.
    pub truth_all_ci_hi: f64,
    /// 1 if the robots' own sampled true traits met every task.
    pub realized_all_met: u8,
    /// Wall time (for the auction, start-up and auction).
    pub seconds: f64,
    /// Rounds (the auction's, or greedy's).
    pub rounds: Option<u32>,
    /// Messages (the auction's).
    pub messages: Option<u64>,
    /// Robots the auction dropped (killed by `--drop-robots`, or failed).
    pub dropped: Option<u32>,
    /// The allocation, tasks x species, as JSON.
    pub assignment: String,
}

impl Row {
    /// What identifies a row: a resumed study skips cells whose rows are all there.
    pub fn key(&self) -> (String, u64, String, u64, String) {
        (
            self.instance.clone(),
            self.seed,
            self.knowledge.clone(),
            self.obs_noise.to_bits(),
            self.method.clone(),
        )
    }
}

/// How every cell of a study runs.
#[derive(Debug, Clone)]
pub struct Settings {
    /// The methods every cell runs.
    pub methods: Vec<StudyMethod>,
    /// The auction's transport.
    pub transport: TransportKind,
    /// Monte Carlo worlds per allocation for the truth columns.
    pub samples: u64,
    /// The solvers' options and budgets.
    pub options: Options,
    /// The robot executable, for the iceoryx2 transport.
    pub agent: std::path::PathBuf,
    /// Robots killed mid-auction in every auction (`--drop-robots`).
    pub drop_robots: u32,
    /// The auction's stages (`--stages`).
    pub stages: Stages,
}

/// The allocation one method made, robot by robot.
struct Allocated {
    slots: Vec<Slot>,
    /// ln P_m under the method's beliefs.
    task_log_success: Vec<f64>,
    seconds: f64,
    rounds: Option<u32>,
    messages: Option<u64>,
    dropped: Option<u32>,
}

/// Runs every method on one cell; `reference` is the instance's optimum or bound.
pub fn run_cell(
    instance: &Instance,
    seed: u64,
    condition: Condition,
    settings: &Settings,
    reference: &Reference,
    interrupted: &AtomicBool,
) -> Result<Vec<Row>, String> {
    let sc = &instance.scenario;
    let robots = robots(sc, condition.knowledge, seed);
    // The robots' beliefs: what the auction and its centralized twin allocate on.
    let roster = Roster::new(sc, robots.iter().map(|(b, _)| b.clone()).collect());
    let mut rows = Vec::new();
    for &method in &settings.methods {
        let a = allocate(sc, seed, condition, settings, method, &roster, interrupted)?;
        let min_log_success = min_log(&a.task_log_success);
        // Against the optimum over species priors: a like-for-like ratio under prior
        // knowledge only (measured beliefs are judged by the truth columns).
        let ratio = reference
            .ratio(min_log_success)
            .filter(|_| !condition.measured());
        let t = truth::of(sc, &robots, &a.slots, settings.samples, seed);
        rows.push(row(
            instance,
            seed,
            condition,
            method,
            &a,
            min_log_success,
            ratio,
            reference,
            &t,
        ));
    }
    Ok(rows)
}

#[allow(clippy::too_many_arguments)]
fn row(
    instance: &Instance,
    seed: u64,
    condition: Condition,
    method: StudyMethod,
    a: &Allocated,
    min_log_success: f64,
    ratio: Option<f64>,
    reference: &Reference,
    t: &Truth,
) -> Row {
    let sc = &instance.scenario;
    let (to_optimum, to_bound) = match reference {
        Reference::Optimum(_) => (ratio, None),
        Reference::Bound(_) => (None, ratio),
    };
    Row {
        instance: sc.name.clone(),
        family: instance.family.clone().unwrap_or_else(|| "-".into()),
        seed,
        knowledge: condition.knowledge.name().into(),
        obs_noise: condition.obs_noise(),
        method: method.name().into(),
        min_success: min_log_success.exp(),
        min_log_success,
        ratio_to_optimum: to_optimum,
        ratio_to_bound: to_bound,
        truth_min_task_rate: t.min_task_rate,
        truth_all_rate: t.all_rate,
        truth_all_ci_lo: t.all_ci95[0],
        truth_all_ci_hi: t.all_ci95[1],
        realized_all_met: u8::from(t.realized_all_met),
        seconds: a.seconds,
        rounds: a.rounds,
        messages: a.messages,
        dropped: a.dropped,
        assignment: assignment_of(sc, &a.slots).to_string(),
    }
}

/// Every robot's belief and true traits under the condition, as the swarm draws them.
pub fn robots(sc: &Scenario, knowledge: Knowledge, seed: u64) -> Vec<(Belief, Vec<f64>)> {
    swarm::species_of(sc)
        .iter()
        .enumerate()
        .map(|(i, &s)| {
            sample_robot(
                &sc.species[s as usize],
                s,
                knowledge,
                robot_seed(seed, i as u32),
            )
        })
        .collect()
}

fn allocate(
    sc: &Scenario,
    seed: u64,
    condition: Condition,
    settings: &Settings,
    method: StudyMethod,
    roster: &Roster,
    interrupted: &AtomicBool,
) -> Result<Allocated, String> {
    let started = Instant::now();
    match method {
        StudyMethod::Auction => auction(sc, seed, condition, settings, roster, interrupted),
        // The centralized twin of the auction: the same rule over the same beliefs.
        StudyMethod::Central(m) if m.greedy_stages().is_some() => {
            let stages = m.greedy_stages().expect("a greedy method");
            let start = vec![Slot::Out; roster.num_robots()];
            let cancel = Cancel::on(interrupted);
            let central = greedy::twin(sc, roster, start, (stages, lanes::LANES), &cancel)
                .ok_or_else(|| format!("{}: {m}: cancelled", sc.name))?;
            let board = Board::compute(roster, central.slots.clone());
            Ok(Allocated {
                task_log_success: board.task_log_success,
                slots: central.slots,
                seconds: started.elapsed().as_secs_f64(),
                rounds: Some(central.rounds),
                messages: None,
                dropped: None,
            })
        }
        StudyMethod::Central(m) => {
            let options = Options {
                seed,
                ..settings.options
            };
            let s = solvers::solve_with(sc, m, &options, &Cancel::on(interrupted))
                .map_err(|e| format!("{}: {m}: {e}", sc.name))?;
            Ok(Allocated {
                slots: slots_of(sc, &s.assignment),
                task_log_success: s.task_log_success,
                seconds: started.elapsed().as_secs_f64(),
                rounds: None,
                messages: None,
                dropped: None,
            })
        }
    }
}

fn auction(
    sc: &Scenario,
    seed: u64,
    condition: Condition,
    settings: &Settings,
    roster: &Roster,
    interrupted: &AtomicBool,
) -> Result<Allocated, String> {
    // A fresh run id per auction: parallel cells never share services.
    let mut config = SwarmConfig::new(sc.clone(), rand::random());
    config.transport = settings.transport;
    config.knowledge = condition.knowledge;
    config.seed = seed;
    config.agent = settings.agent.clone();
    config.with_optimum = false;
    config.register_timeout = Duration::from_secs(30);
    config.faults = faults(sc, seed, settings.drop_robots);
    config.stages = settings.stages;
    let r = swarm::run(&config, interrupted, &mut |_| {})
        .map_err(|e| format!("{}: auction: {e}", sc.name))?;
    if r.verdict != swarm::Verdict::Complete {
        return Err(format!("{}: auction: {:?}", sc.name, r.verdict));
    }
    let slots: Vec<Slot> = r
        .robots
        .iter()
        .map(|line| match &line.task {
            Some(name) => Slot::Task(
                sc.tasks
                    .iter()
                    .position(|t| &t.name == name)
                    .expect("a task of the scenario") as u16,
            ),
            None => Slot::Out,
        })
        .collect();
    // Scored as the report scores it: the robots' beliefs on the board.
    Ok(Allocated {
        task_log_success: Board::compute(roster, slots.clone()).task_log_success,
        slots,
        seconds: r.timings.startup_s + r.timings.auction_s,
        rounds: Some(r.rounds),
        messages: Some(r.messages),
        dropped: Some(r.dropped.len() as u32),
    })
}

/// The robots `--drop-robots` kills in this cell, and after how many messages each: drawn
/// from the seed and the instance, so every run of the study kills the same ones at the same
/// moment (counted in the messages it received, so the moment differs between transports,
/// which deliver different broadcasts to a robot). Each handles 2 to 6 messages first: the
/// start and then 1 to 5 of its bid requests and the broadcasts it sees; one that sees
/// fewer (it computes no bids: not its class's delegate) dies on the final allocation. So
/// each dies during the auction, having registered, and `dropped` counts them all.
pub fn faults(sc: &Scenario, seed: u64, k: u32) -> Vec<(u32, u32)> {
    use rand::{RngExt, SeedableRng};
    let n = sc.num_robots();
    let name = sc.name.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
        (h ^ b as u64).wrapping_mul(0x100_0000_01b3)
    });
    let mut rng = rand::rngs::StdRng::seed_from_u64(robot_seed(seed ^ name, 0xd20f));
    let mut ids: Vec<u32> = (0..n).collect();
    (0..k.min(n))
        .map(|i| {
            let j = rng.random_range(i as usize..ids.len());
            ids.swap(i as usize, j);
            (ids[i as usize], rng.random_range(2..=6))
        })
        .collect()
}

/// A species-level assignment robot by robot: each species' robots in id order, task by task.
pub fn slots_of(sc: &Scenario, x: &Assignment) -> Vec<Slot> {
    let mut slots = Vec::with_capacity(sc.num_robots() as usize);
    for s in 0..sc.num_species() {
        let mut left = sc.species[s].count;
        for m in 0..sc.num_tasks() {
            let n = x.get(m, s).min(left);
            slots.extend(std::iter::repeat_n(Slot::Task(m as u16), n as usize));
            left -= n;
        }
        slots.extend(std::iter::repeat_n(Slot::Out, left as usize));
    }
    slots
}

/// The species-level assignment of robot-level slots.
pub fn assignment_of(sc: &Scenario, slots: &[Slot]) -> Assignment {
    let species = swarm::species_of(sc);
    let mut x = Assignment::empty(sc.num_tasks(), sc.num_species());
    for (i, slot) in slots.iter().enumerate() {
        if let Some(m) = slot.task() {
            x.add(m, species[i] as usize, 1);
        }
    }
    x
}

/// The instance's reference: the optimum, or its certified bound beyond the budget.
pub fn reference_of(
    instance: &Instance,
    options: &Options,
    interrupted: &AtomicBool,
) -> Result<Reference, String> {
    reference::reference(&instance.scenario, options, &Cancel::on(interrupted))
        .map_err(|e| format!("{}: reference: {e}", instance.scenario.name))
}

/// The min ln P of a species-level assignment (for tests and cross-checks).
pub fn min_log_success_of(sc: &Scenario, x: &Assignment) -> f64 {
    min_log(&assignment_log_success(sc, x))
}
