//! The outcome of a run as `rata run` reports it: the allocation, its success, the
//! centralized references beside it, ground truth, faults, and what the run cost.

use super::resources::Usage;
use super::{SwarmConfig, TransportKind};
use crate::trace::{AuctioneerTrace, Kind, Record, record};
use rata_proto::coalition::{Board, Roster, Slot};
use rata_proto::model::{Assignment, Scenario};
use rata_proto::objective::min_log;
use rata_proto::protocol::Outcome;
use rata_proto::protocol::auctioneer::{Dropped, Ignored, Rejected, RoundTiming};
use rata_proto::restarts::Steering;
use rata_solvers::bound::Bound;
use rata_solvers::{self as solvers, Cancel, Options, SolveError, greedy, reference};
use serde::Serialize;
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};

/// One robot in the report.
#[derive(Debug, Clone, Serialize)]
pub struct RobotLine {
    /// The robot's id in the run (0 to robots - 1).
    pub id: u32,
    /// Its species' name.
    pub species: String,
    /// The task's name, or null when unassigned or dropped.
    pub task: Option<String>,
}

/// A centralized allocation in the report: the optimum or greedy.
#[derive(Debug, Clone, Serialize)]
pub struct Reference {
    /// `exact` or `greedy`.
    pub method: String,
    /// Its robots of each species at each task (tasks x species).
    pub assignment: Assignment,
    /// Its min success.
    pub min_success: f64,
    /// Its min ln P.
    pub min_log_success: f64,
}

impl Reference {
    /// The exact optimum as a reference.
    pub fn optimum(s: &solvers::Solution) -> Self {
        Reference {
            method: "exact".into(),
            min_success: s.min_success(),
            min_log_success: s.min_log_success(),
            assignment: s.assignment.clone(),
        }
    }
}

/// A certified upper bound on the optimum's min success (see `solvers::bound`).
#[derive(Debug, Clone, Serialize)]
pub struct BoundReport {
    /// The bound on the optimum's min success.
    pub min_success: f64,
    /// The same, as ln P.
    pub min_log_success: f64,
    /// How the bound was computed: `species prices` (Lagrangian prices on the counts).
    pub method: String,
    /// Min success of the best allocation the bound was computed beside (the one checked,
    /// greedy's, or one built from the bound's own coalitions): the optimum lies between it
    /// and `min_success`.
    pub reached_min_success: f64,
}

impl BoundReport {
    /// The report of `b`.
    pub fn of(b: &Bound) -> Self {
        BoundReport {
            min_success: b.min_log_success.exp(),
            min_log_success: b.min_log_success,
            method: Bound::METHOD.into(),
            reached_min_success: b.reached.exp(),
        }
    }
}

/// Whether the robots' true traits met the tasks.
#[derive(Debug, Clone, Serialize)]
pub struct GroundTruth {
    /// Per task: did the members' true traits meet every requirement (null if a member's
    /// traits are unknown: it never acknowledged).
    pub task_met: Vec<Option<bool>>,
    /// Every task met (null if one is unknown).
    pub all_met: Option<bool>,
}

/// How long each part of the run took.
#[derive(Debug, Clone, Serialize)]
pub struct Timings {
    /// Spawn to every robot registered.
    pub startup_s: f64,
    /// First round's broadcast to the final allocation.
    pub auction_s: f64,
    /// The centralized references computed for the report (optimum, greedy).
    pub reference_s: f64,
    /// Everything the run did, start to report.
    pub total_s: f64,
}

/// What a bidding round costs, split: the slowest robot's bid computation (the round's
/// critical path on the robots' side) and the rest (wake-ups, IPC, scheduling, and the
/// auctioneer's own work).
#[derive(Debug, Clone, Serialize)]
pub struct RoundCost {
    /// Rounds these figures are over (those with a bidder and a close).
    pub rounds: u64,
    /// Bidders per round.
    pub mean_bidders: f64,
    /// Awards per round.
    pub mean_awards: f64,
    /// Mean round (microseconds).
    pub mean_us: f64,
    /// Round durations' median and 99th percentile (a few slow rounds, a robot's first
    /// bid or a descheduled process, weigh on the mean).
    pub p50_us: u64,
    /// The 99th percentile of the round durations (microseconds).
    pub p99_us: u64,
    /// The slowest bidder's computation, per round (microseconds).
    pub bid_compute_us: f64,
    /// The rest of a round (microseconds).
    pub communication_us: f64,
    /// The same, for the growth rounds and the exchange rounds apart (null if none).
    pub growth: Option<Box<RoundCost>>,
    /// The same for the exchange rounds (moves and swaps) alone.
    pub exchange: Option<Box<RoundCost>>,
}

impl RoundCost {
    /// The cost of these rounds, all and by phase.
    pub fn of(rounds: &[RoundTiming]) -> Self {
        let part = |growth: bool| {
            let some: Vec<RoundTiming> = rounds
                .iter()
                .filter(|r| (r.phase == rata_proto::bidding::Phase::Growth) == growth)
                .copied()
                .collect();
            (!some.is_empty() && some.len() < rounds.len()).then(|| Box::new(Self::flat(&some)))
        };
        RoundCost {
            growth: part(true),
            exchange: part(false),
            ..Self::flat(rounds)
        }
    }

    fn flat(rounds: &[RoundTiming]) -> Self {
        let n = rounds.len().max(1) as f64;
        let mean = |f: &dyn Fn(&RoundTiming) -> f64| rounds.iter().map(f).sum::<f64>() / n;
        let (total, compute) = (
            mean(&|r| r.round_us as f64),
            mean(&|r| r.slowest_compute_us as f64),
        );
        let mut durations: Vec<u64> = rounds.iter().map(|r| r.round_us).collect();
        durations.sort_unstable();
        let q = |p: f64| {
            durations
                .get(((durations.len() as f64 - 1.0) * p).round() as usize)
                .copied()
                .unwrap_or(0)
        };
        RoundCost {
            rounds: rounds.len() as u64,
            mean_bidders: mean(&|r| r.bidders as f64),
            mean_awards: mean(&|r| r.awards as f64),
            mean_us: total,
            p50_us: q(0.5),
            p99_us: q(0.99),
            bid_compute_us: compute,
            communication_us: total - compute,
            growth: None,
            exchange: None,
        }
    }
}

/// Percentiles of a latency (microseconds).
#[derive(Debug, Clone, Serialize)]
pub struct Latency {
    /// The median latency (microseconds).
    pub p50: u64,
    /// The 99th-percentile latency (microseconds).
    pub p99: u64,
    /// The largest latency measured (microseconds).
    pub max: u64,
    /// How many latencies the percentiles are over.
    pub samples: u64,
}

impl Latency {
    /// The percentiles a histogram holds.
    pub fn of(h: &hdrhistogram::Histogram<u64>) -> Self {
        let q = |p| {
            if h.is_empty() {
                0
            } else {
                h.value_at_quantile(p)
            }
        };
        Latency {
            p50: q(0.5),
            p99: q(0.99),
            max: h.max(),
            samples: h.len(),
        }
    }
}

/// The stop reason of a run interrupted while its references were computed.
pub const REFERENCES_STOPPED: &str = "interrupted while computing the references";

/// How the run ended, for its exit status.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    /// The auction ran to its final allocation with robots in it.
    Complete,
    /// Stopped before its end (the reason).
    Stopped(String),
    /// No robot registered.
    NoRobots,
    /// Every robot that registered was dropped.
    AllDropped,
    /// The auction ran, but without robots that failed to join it (to start, register or
    /// confirm the start) for reasons of their own: not the swarm asked for.
    Degraded {
        /// Robots in the auction when bidding began (and a mission's that joined later).
        joined: usize,
        /// Robots the swarm has.
        of: usize,
    },
}

impl Verdict {
    /// Why the run failed, for stderr (None: it did not).
    pub fn failure(&self) -> Option<String> {
        match self {
            Verdict::Complete => None,
            Verdict::Stopped(reason) => Some(format!("the run was stopped: {reason}")),
            Verdict::NoRobots => Some("no robot took part (none registered)".into()),
            Verdict::AllDropped => Some("every robot was dropped".into()),
            Verdict::Degraded { joined, of } => Some(format!(
                "{} of the {of} robots never took part",
                of - joined
            )),
        }
    }
}

/// The JSON document of `rata run --json`.
#[derive(Debug, Clone, Serialize)]
pub struct SwarmReport {
    /// The scenario's name.
    pub scenario: String,
    /// The transport the robots spoke over: `iceoryx2`, `channels` or `zenoh`.
    pub transport: String,
    /// `prior` or `measured`.
    pub knowledge: String,
    /// Seed of the robots' true traits and measurements.
    pub seed: u64,
    /// The run's id, 16 hex digits.
    pub run: String,
    /// Whether the run was the swarm asked for.
    pub verdict: Verdict,
    /// Robots of each species at each task.
    pub assignment: Assignment,
    /// Every robot and its task.
    pub robots: Vec<RobotLine>,
    /// P_m per task, under the robots' beliefs.
    pub task_success: Vec<f64>,
    /// The allocation's min over tasks of P_m: what the auction maximizes.
    pub min_success: f64,
    /// min_m ln P_m.
    pub min_log_success: f64,
    /// What the references reached within `--reference-seconds` (null: not computed).
    pub reference: Option<ReferenceStatus>,
    /// The exact species-level optimum (null if not computed, stopped, or beyond reach).
    pub optimum: Option<Reference>,
    /// min success over the optimum's.
    pub ratio_to_optimum: Option<f64>,
    /// A certified upper bound on the optimum, where the optimum is beyond the budget.
    pub bound: Option<BoundReport>,
    /// A certified lower bound on the ratio to the optimum (with `bound`).
    pub ratio_to_bound: Option<f64>,
    /// The centralized greedy over the same beliefs and robots (null if not computed).
    pub greedy: Option<Reference>,
    /// The auction's allocation is greedy's, robot by robot.
    pub greedy_agrees: Option<bool>,
    /// Whether the robots' true traits met the tasks.
    pub ground_truth: GroundTruth,
    /// The auction's stages (`--stages`).
    pub stages: String,
    /// Lanes its restarts ran in (`--lanes`; 1 without restarts).
    pub lanes: usize,
    /// Bidding rounds the auction ran, restarts' included (the final and repairs not).
    pub rounds: u32,
    /// Local searches after the first that ran (`--stages restarts`).
    pub restarts: u32,
    /// The certificate that steered the restarts (null: none did: one search, robots of
    /// their own beliefs, or a run stopped before it came).
    pub certificate: Option<CertificateReport>,
    /// Messages the auctioneer sent and received.
    pub messages: u64,
    /// Robots dropped, and why.
    pub dropped: Vec<Dropped>,
    /// Messages refused, by reason.
    pub rejected_messages: Rejected,
    /// Messages authentic but without effect.
    pub ignored_messages: Ignored,
    /// Why the run was stopped (null if it was not).
    pub stopped: Option<String>,
    /// How long each part took.
    pub timings: Timings,
    /// Broadcast to bid received, per bidder per round (microseconds).
    pub latency_us: Latency,
    /// Per bid, microseconds the robot spent computing it.
    pub bid_compute_us: Latency,
    /// What a round costs, split.
    pub round_cost: RoundCost,
    /// CPU, memory and shared memory used.
    pub usage: Usage,
    /// The timeline written (`--trace`; null without).
    pub trace: Option<TraceWritten>,
    /// What crossed between the auctioneer and the hosts (`--hosts`; null on one host).
    pub hosts: Option<HostsReport>,
    /// The robots' roster and slots, for the references, and the certificate the twin
    /// steers by.
    #[serde(skip)]
    basis: Option<Box<Basis>>,
}

/// What the references of a run are computed from: the roster, the final slots, and how
/// the certificate steered the auction (its twin is steered alike).
type Basis = (Roster, Vec<Slot>, Option<Steering>);

/// What crossed the network in a run over hosts: the auctioneer's messages to the hosts'
/// gateways and theirs back (zenoh payloads; TCP and zenoh framing not counted).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct HostsReport {
    /// Hosts the robots were spread over.
    pub hosts: u32,
    /// Messages the auctioneer sent to the hosts.
    pub messages_out: u64,
    /// Their bytes.
    pub bytes_out: u64,
    /// Messages the hosts sent the auctioneer.
    pub messages_in: u64,
    /// Their bytes.
    pub bytes_in: u64,
    /// Of `bytes_out`, the rounds' announcements (the auction's cost per round).
    pub rounds_out_bytes: u64,
    /// Of `bytes_in`, the bids' frames.
    pub bids_in_bytes: u64,
    /// Frames in a gateway's name that failed its host's key: dropped, counted here.
    pub forged_frames: u64,
    /// Hosts lost (their gateway's session ended: killed, or its link cut) or refused
    /// (their preflight failed), in order; their robots were dropped.
    pub lost: Vec<HostLost>,
    /// The auctioneer's proportional set size at the end (kB).
    pub auctioneer_pss_kb: u64,
    /// Each host's memory, as its gateway measured it when the final allocation came
    /// (null: it sent nothing).
    pub usage: Vec<Option<rata_proto::protocol::hosts::HostUsage>>,
}

/// A host the run lost.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct HostLost {
    /// The host, counted from 0.
    pub host: u32,
    /// What happened to it.
    pub reason: String,
}

/// The certificate that steered an auction's restarts (`restarts::Certificate`).
#[derive(Debug, Clone, Serialize)]
pub struct CertificateReport {
    /// The certified upper bound on the optimum's min success it steered by.
    pub ceiling_min_success: f64,
    /// The same ceiling as ln P (finite where the success underflows).
    pub ceiling_min_log_success: f64,
    /// The min success of the auction's first search, as its twin ran it centrally.
    pub first_search_min_success: f64,
    /// The first search was certified: the auction was that search alone.
    pub one_search: bool,
    /// Seconds the auctioneer took to compute it, beside the start-up.
    pub seconds: f64,
}

/// The trace file a run wrote.
#[derive(Debug, Clone, Serialize)]
pub struct TraceWritten {
    /// The file `--trace` named.
    pub file: std::path::PathBuf,
    /// Its size in bytes, as written.
    pub bytes: u64,
}

fn secs(a: Option<Instant>, b: Option<Instant>) -> f64 {
    match (a, b) {
        (Some(a), Some(b)) => b.saturating_duration_since(a).as_secs_f64(),
        _ => 0.0,
    }
}

impl SwarmReport {
    /// The auction's report, with no references yet (see `add_references`).
    pub(super) fn new(
        config: &SwarmConfig,
        outcome: &Outcome,
        usage: Usage,
        started: Instant,
        auction_done: Instant,
    ) -> Self {
        let sc = &config.scenario;
        let roster: &Roster = &outcome.roster;
        let board = Board::compute(roster, outcome.slots.clone());
        let min_log = min_log(&board.task_log_success);
        let took_part = outcome.registered;
        let left = outcome.slots.iter().filter(|s| **s != Slot::Gone).count();
        // (A mission's robots that join later are not asked for at the start.)
        let of = outcome.expected;
        let verdict = match &outcome.stopped {
            Some(reason) => Verdict::Stopped(reason.clone()),
            None if took_part == 0 => Verdict::NoRobots,
            None if left == 0 => Verdict::AllDropped,
            None if outcome.joined < of => Verdict::Degraded {
                joined: outcome.joined,
                of,
            },
            None => Verdict::Complete,
        };
        let total_s = auction_done
            .saturating_duration_since(started)
            .as_secs_f64();
        SwarmReport {
            scenario: sc.name.clone(),
            transport: config.transport.name().into(),
            knowledge: config.knowledge.name().into(),
            seed: config.seed,
            run: format!("{:016x}", config.run),
            robots: robot_lines(sc, roster, &outcome.slots),
            assignment: greedy::to_assignment(roster, &outcome.slots),
            task_success: board.task_log_success.iter().map(|l| l.exp()).collect(),
            min_success: min_log.exp(),
            min_log_success: min_log,
            reference: None,
            ratio_to_optimum: None,
            ratio_to_bound: None,
            optimum: None,
            bound: None,
            greedy_agrees: None,
            greedy: None,
            ground_truth: ground_truth(sc, &board, outcome),
            stages: outcome.stages.name().into(),
            lanes: if outcome.stages.restarts {
                config.lanes
            } else {
                1
            },
            rounds: outcome.rounds,
            restarts: outcome.restarts,
            certificate: outcome.steering.as_ref().map(|s| CertificateReport {
                ceiling_min_success: s.certificate.ceiling.exp(),
                ceiling_min_log_success: s.certificate.ceiling,
                first_search_min_success: s.certificate.first_search.exp(),
                one_search: s.one_search,
                seconds: 0.0,
            }),
            messages: outcome.messages_sent + outcome.messages_received,
            dropped: outcome.dropped.clone(),
            rejected_messages: outcome.rejected.clone(),
            ignored_messages: outcome.ignored.clone(),
            stopped: match &verdict {
                Verdict::Stopped(reason) => Some(reason.clone()),
                _ => None,
            },
            verdict,
            timings: Timings {
                startup_s: secs(Some(started), outcome.registered_at),
                auction_s: secs(outcome.first_round_at, outcome.auction_ended_at()),
                reference_s: 0.0,
                total_s,
            },
            latency_us: Latency::of(&outcome.latency_us),
            bid_compute_us: Latency::of(&outcome.compute_us),
            round_cost: RoundCost::of(&outcome.round_timings),
            usage,
            trace: None,
            hosts: None,
            basis: Some(Box::new((
                roster.clone(),
                outcome.slots.clone(),
                outcome.steering.clone(),
            ))),
        }
    }

    /// Sets the centralized references beside the auction's allocation, all within the
    /// run's `reference_seconds`: the greedy twin over the same robots first, then the exact
    /// optimum or its certified bound. Only for a complete run (a stopped or degraded one
    /// is compared with nothing). Ctrl-C (`interrupted`) stops them, and the run.
    pub fn add_references(
        &mut self,
        config: &SwarmConfig,
        interrupted: &AtomicBool,
        mut trace: Option<&mut AuctioneerTrace>,
    ) {
        let Some((roster, slots, steering)) = self.basis.as_deref() else {
            return;
        };
        let budget = config.reference_seconds;
        if self.verdict != Verdict::Complete || budget <= 0.0 {
            return;
        }
        let started = Instant::now();
        let cancel = Cancel::on(interrupted).within(Duration::from_secs_f64(budget));
        let greedy = central_greedy(roster, (slots, steering.as_ref()), config, &cancel);
        if let Some(t) = trace.as_deref_mut() {
            t.span_since(Kind::Reference, record::reference::GREEDY, started, 0);
        }
        let referencing = Instant::now();
        let options = Options {
            reference_seconds: cancel.left().map_or(0.0, |d| d.as_secs_f64()),
            ..Options::default()
        };
        // The bound's bisection starts from the auction's own allocation (an allocation of
        // the scenario, whatever the robots believed): the certificate is then at least the
        // auction's ratio, and no greedy runs again for a start.
        let auction =
            rata_proto::success::assignment_log_success(&config.scenario, &self.assignment);
        let reached = Some(rata_proto::objective::min_log(&auction));
        let reference = if options.reference_seconds > 0.0 {
            reference::reference_above(&config.scenario, &options, &cancel, reached)
        } else {
            Err(SolveError::OutOfTime { seconds: budget })
        };
        if let Some(t) = trace {
            let reached = match &reference {
                Ok(reference::Reference::Optimum(_)) => 0,
                Ok(reference::Reference::Bound(_)) => 1,
                Err(_) => 2,
            };
            let r = Record {
                c: record::reference::OPTIMUM,
                d: reached,
                ..t.recorder()
                    .record(Kind::Reference, referencing, Instant::now())
            };
            t.recorder().push(r);
        }
        let seconds = started.elapsed().as_secs_f64();
        self.timings.reference_s = seconds;
        self.timings.total_s += seconds;
        if cancel.interrupted() {
            // Stopped while the references were computed: what they had is dropped.
            self.verdict = Verdict::Stopped(REFERENCES_STOPPED.into());
            self.stopped = Some(REFERENCES_STOPPED.into());
            return;
        }
        self.greedy_agrees = greedy.as_ref().map(|(_, g)| g == slots);
        self.greedy = greedy.map(|(r, _)| r);
        self.reference = Some(ReferenceStatus::of(&reference, budget, seconds));
        let ratio = reference
            .as_ref()
            .ok()
            .and_then(|r| r.ratio(self.min_log_success));
        match reference {
            Ok(reference::Reference::Optimum(s)) => {
                self.optimum = Some(Reference::optimum(&s));
                self.ratio_to_optimum = ratio;
            }
            Ok(reference::Reference::Bound(b)) => {
                self.bound = Some(BoundReport::of(&b));
                self.ratio_to_bound = ratio;
            }
            Err(_) => {}
        }
    }
}

/// What the references reached within their time budget.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Reached {
    /// The exact optimum.
    Optimum,
    /// A certified bound on it (the optimum was beyond the budget).
    Bound,
    /// Neither, within the budget.
    NotReached,
}

impl Reached {
    /// What reference `r` is: the optimum, the bound, or (an error) neither.
    pub fn of(r: &Result<reference::Reference, SolveError>) -> Self {
        match r {
            Ok(reference::Reference::Optimum(_)) => Reached::Optimum,
            Ok(reference::Reference::Bound(_)) => Reached::Bound,
            Err(_) => Reached::NotReached,
        }
    }
}

/// The reference an allocation was checked against, and what it cost.
#[derive(Debug, Clone, Serialize)]
pub struct ReferenceStatus {
    /// Optimum, bound, or neither.
    pub reached: Reached,
    /// The time the references were given (`--reference-seconds`).
    pub budget_s: f64,
    /// What the references took.
    pub seconds: f64,
}

impl ReferenceStatus {
    /// The status of reference `r`, computed in `seconds` of a budget of `budget_s`.
    pub fn of(r: &Result<reference::Reference, SolveError>, budget_s: f64, seconds: f64) -> Self {
        ReferenceStatus {
            reached: Reached::of(r),
            budget_s,
            seconds,
        }
    }
}

impl SwarmReport {
    /// Why the run failed, for stderr (None: it did not): the verdict, and for a degraded
    /// run how many robots failed to join for each reason.
    pub fn failure(&self) -> Option<String> {
        let why = self.verdict.failure()?;
        let Verdict::Degraded { .. } = self.verdict else {
            return Some(why);
        };
        let mut reasons: Vec<(String, usize)> = Vec::new();
        for d in &self.dropped {
            if !d.had_joined {
                match reasons.iter_mut().find(|(r, _)| *r == d.reason) {
                    Some((_, n)) => *n += 1,
                    None => reasons.push((d.reason.clone(), 1)),
                }
            }
        }
        let list: Vec<String> = reasons.iter().map(|(r, n)| format!("{n} {r}")).collect();
        Some(format!("{why}: {}", list.join("; ")))
    }
}

/// The centralized greedy over the robots that took part, and its slots.
fn central_greedy(
    roster: &Roster,
    (slots, steering): (&[Slot], Option<&Steering>),
    config: &SwarmConfig,
    cancel: &Cancel,
) -> Option<(Reference, Vec<Slot>)> {
    let start: Vec<Slot> = slots
        .iter()
        .map(|s| {
            if *s == Slot::Gone {
                Slot::Gone
            } else {
                Slot::Out
            }
        })
        .collect();
    let (stages, width) = (config.stages, config.lanes);
    let central = greedy::run_in_lanes(roster, start, stages, width, steering, cancel)?;
    let board = Board::compute(roster, central.slots.clone());
    let min = min_log(&board.task_log_success);
    let reference = Reference {
        method: "greedy".into(),
        assignment: greedy::to_assignment(roster, &central.slots),
        min_success: min.exp(),
        min_log_success: min,
    };
    Some((reference, central.slots))
}

fn robot_lines(sc: &Scenario, roster: &Roster, slots: &[Slot]) -> Vec<RobotLine> {
    slots
        .iter()
        .enumerate()
        .map(|(i, s)| RobotLine {
            id: i as u32,
            species: sc.species[roster.species(i) as usize].name.clone(),
            task: s.task().map(|m| sc.tasks[m].name.clone()),
        })
        .collect()
}

fn ground_truth(sc: &Scenario, board: &Board, outcome: &Outcome) -> GroundTruth {
    let members = board.members(sc.num_tasks());
    let task_met: Vec<Option<bool>> = (0..sc.num_tasks())
        .map(|m| {
            let mut total = vec![0.0; sc.num_traits()];
            for &i in &members[m] {
                let traits = outcome.true_traits[i].as_ref()?;
                total.iter_mut().zip(traits).for_each(|(t, v)| *t += v);
            }
            Some(sc.tasks[m].is_met_by(&total))
        })
        .collect();
    let all_met = task_met
        .iter()
        .copied()
        .collect::<Option<Vec<bool>>>()
        .map(|v| v.iter().all(|&b| b));
    GroundTruth { task_met, all_met }
}

impl TransportKind {
    /// Whether robots of this transport are processes (their resources show as children).
    pub fn processes(self) -> bool {
        matches!(self, TransportKind::Iceoryx2 | TransportKind::Zenoh)
    }
}
