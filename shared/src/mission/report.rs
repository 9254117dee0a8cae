//! A mission's report: per event, the repair as the swarm made it (its time, rounds,
//! messages and robots moved), the allocation it damaged, and, computed after the mission
//! (off every repair's critical path), the new situation's reference (the exact optimum or
//! its certified bound), a from-scratch auction (the centralized twin) and the risk-neutral
//! and risk-averse allocations re-solved centrally.

use super::{Plan, Step};
use crate::swarm::mission::{Director, Fault, Played, Snapshot};
use crate::swarm::{Reached, SwarmConfig, SwarmReport, Verdict};
use rata_proto::coalition::{Belief, Board, Roster, Slot};
use rata_proto::model::{Assignment, Scenario};
use rata_proto::objective::min_log;
use rata_proto::protocol::auctioneer::Dropped;
use rata_solvers::{Cancel, Method, Options, greedy, reference};
use serde::Serialize;
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};

/// The whole mission: the first allocation, then a row per event.
#[derive(Debug, Clone, Serialize)]
pub struct MissionReport {
    /// The mission's name.
    pub mission: String,
    /// The name of the scenario the mission plays on.
    pub scenario: String,
    /// The transport the robots spoke over.
    pub transport: String,
    /// The seed of the robots' traits and of the events' choices.
    pub seed: u64,
    /// Robots at the start.
    pub robots: usize,
    /// Every event was played and its repair confirmed by every robot (and the run was
    /// complete): the mission asked for.
    pub complete: bool,
    /// The first allocation (`index` null).
    pub start: Row,
    /// The events, in order.
    pub events: Vec<Row>,
    /// Repairs no event asked for (a robot died or stopped answering while the swarm
    /// held), in order.
    pub faults: Vec<FaultRow>,
    /// CLOCK_MONOTONIC (ns) at the first allocation's confirmation, as the driver saw it:
    /// `applied_ms` and `noticed_ms` count from here.
    pub first_allocation_clock_ns: Option<u64>,
    /// The whole run as `rata run` reports one: its allocation is the last.
    pub swarm: SwarmReport,
}

/// The swarm after one event (or the start).
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    /// The event's place in the mission (null: the start).
    pub index: Option<usize>,
    /// `start`, `lose`, `join`, `require`, `add_task` or `remove_task`.
    pub kind: String,
    /// What happened, in words.
    pub label: String,
    /// When it was planned: ms after the first allocation was confirmed (null: once the
    /// previous repair settled).
    pub at_ms: Option<u64>,
    /// When it was applied, ms after the first allocation was confirmed.
    pub applied_ms: f64,
    /// How long it waited past its time for a repair to settle (ms).
    pub waited_ms: f64,
    /// Robots in the swarm once the event and its repair are done.
    pub robots: usize,
    /// Tasks the situation has after the event.
    pub tasks: usize,
    /// The repair (for the start: the first allocation), if it settled.
    pub repair: Option<Repair>,
    /// ln of the min success of the allocation the event left, nothing done (null at the start).
    pub damaged_min_log_success: Option<f64>,
    /// ln of the min success of the swarm's allocation after it.
    pub min_log_success: Option<f64>,
    /// The centralized figures of the situation, computed after the mission.
    #[serde(flatten)]
    pub checked: Checked,
}

/// A situation's centralized figures, each within the budget (None: none reached).
#[derive(Debug, Clone, Default, Serialize)]
pub struct Checked {
    /// The situation's reference.
    pub reference: Option<RowReference>,
    /// The repair's min success over the reference's (a lower bound on its ratio to the
    /// optimum where the reference is a bound).
    pub ratio: Option<f64>,
    /// A from-scratch auction on the same situation (the centralized twin).
    pub from_scratch: Option<FromScratch>,
    /// ln min success of the risk-neutral allocation, re-solved centrally.
    pub risk_neutral_min_log_success: Option<f64>,
    /// ln min success of the risk-averse allocation (lambda 1), re-solved centrally.
    pub risk_averse_min_log_success: Option<f64>,
}

/// A repair as the swarm made it.
#[derive(Debug, Clone, Serialize)]
pub struct Repair {
    /// From the event to every robot's confirmation (s).
    pub seconds: f64,
    /// Rounds, the final included.
    pub rounds: u32,
    /// Messages sent and received.
    pub messages: u64,
    /// Robots whose slot (task, or none) changed.
    pub moved: usize,
    /// The allocation every robot confirmed first, the warm search's, held while the
    /// certificate decided whether restarts follow (null: the repair was not steered).
    pub held: Option<Held>,
}

/// A steered repair's first allocation, every robot having confirmed it.
#[derive(Debug, Clone, Serialize)]
pub struct Held {
    /// From the event to every robot's confirmation of it (s).
    pub seconds: f64,
    /// Rounds to it, its final included.
    pub rounds: u32,
    /// Messages sent and received to it.
    pub messages: u64,
    /// Robots whose slot it changed.
    pub moved: usize,
    /// Its ln min success (None: minus infinity).
    pub min_log_success: Option<f64>,
}

/// The reference of a situation.
#[derive(Debug, Clone, Serialize)]
pub struct RowReference {
    /// Optimum or bound.
    pub reached: Reached,
    /// Its ln min success.
    pub min_log_success: f64,
    /// Seconds it took.
    pub seconds: f64,
}

/// The centralized twin from scratch on a situation.
#[derive(Debug, Clone, Serialize)]
pub struct FromScratch {
    /// ln of its min success.
    pub min_log_success: f64,
    /// Bidding rounds the repair ran.
    pub rounds: u32,
    /// The fewest robots it must move from the damaged allocation (robots of a species
    /// are interchangeable, so this is its best case); null at the start.
    pub moved: Option<usize>,
}

/// A repair no event asked for.
#[derive(Debug, Clone, Serialize)]
pub struct FaultRow {
    /// The last event before it (null: the first allocation).
    pub after_event: Option<usize>,
    /// When the driver saw the swarm repairing, ms after the first allocation.
    pub noticed_ms: f64,
    /// The robots it lost, and why.
    pub lost: Vec<Dropped>,
    /// Robots left once it settled.
    pub robots: usize,
    /// The repair, once every robot confirmed it (null: it never settled).
    pub repair: Option<Repair>,
    /// ln min success after it (null: minus infinity, or never settled).
    pub min_log_success: Option<f64>,
}

/// What the report computes after the mission, and within what.
pub struct Referencing<'a> {
    /// Seconds each situation's reference (and twin) may take (0: none).
    pub seconds: f64,
    /// Stops the computation.
    pub interrupted: &'a AtomicBool,
    /// The start row's references too (a caller that reads only the events' rows, as the
    /// attrition study does, saves them).
    pub start: bool,
}

/// The mission's report from the run's and the director's records.
pub fn build(
    config: &SwarmConfig,
    swarm: SwarmReport,
    director: &Director,
    refs: &Referencing<'_>,
) -> MissionReport {
    let plan = director.plan();
    let species_of = plan.robots.clone();
    let first = (director.auction_began, director.first.as_ref());
    let none = Referencing {
        seconds: 0.0,
        ..*refs
    };
    let start = start_row(
        config,
        plan,
        first,
        &species_of,
        if refs.start { refs } else { &none },
    );
    let t0 = director.first.as_ref().map(|s| s.at);
    let events: Vec<Row> = director
        .played
        .iter()
        .map(|p| event_row(config, plan, p, t0, &species_of, refs))
        .collect();
    let faults = director
        .faults
        .iter()
        .map(|f| fault_row(plan, f, t0, &species_of))
        .collect();
    let settled = events.len() == plan.steps.len() && events.iter().all(|r| r.repair.is_some());
    MissionReport {
        mission: plan.name.clone(),
        scenario: plan.scenario.name.clone(),
        transport: config.transport.name().into(),
        seed: plan.seed,
        robots: plan.initial(),
        complete: settled && swarm.verdict == Verdict::Complete,
        start,
        events,
        faults,
        first_allocation_clock_ns: director.first_clock_ns,
        swarm,
    }
}

fn fault_row(plan: &Plan, f: &Fault, t0: Option<Instant>, species_of: &[u16]) -> FaultRow {
    let after = f.settled.as_ref();
    let b = &f.before;
    let tasks = match f.after_event {
        Some(k) => &plan.steps[k].situation,
        None => &plan.scenario,
    };
    let repair = after.map(|s| {
        let changed = b.slots.iter().zip(&s.slots);
        Repair {
            seconds: s.at.saturating_duration_since(f.noticed).as_secs_f64(),
            rounds: s.rounds - b.rounds,
            messages: (s.messages.0 + s.messages.1) - (b.messages.0 + b.messages.1),
            moved: changed.filter(|(x, y)| **y != Slot::Gone && x != y).count(),
            held: None,
        }
    });
    let roster = after.and_then(|s| s.roster.as_ref()).map(|r| {
        let each = (0..r.num_robots()).map(|i| r.belief(i).clone());
        Roster::new(tasks, each.collect())
    });
    let roster = roster.unwrap_or_else(|| roster_at(plan, species_of, tasks));
    let slots = after.map_or(&b.slots, |s| &s.slots);
    FaultRow {
        after_event: f.after_event,
        noticed_ms: ms_between(t0, f.noticed),
        lost: f.lost.clone(),
        robots: slots.iter().filter(|s| **s != Slot::Gone).count(),
        repair,
        min_log_success: after.map(|s| min_log_of(&roster, &s.slots)),
    }
}

/// Every robot of the start with its species' prior, the tasks of `situation`.
fn roster_at(plan: &Plan, species_of: &[u16], situation: &Scenario) -> Roster {
    let belief = |&s: &u16| {
        let sp = &plan.scenario.species[s as usize];
        Belief {
            species: s,
            mean: sp.mean.clone(),
            variance: sp.variance.clone(),
        }
    };
    Roster::new(situation, species_of.iter().map(belief).collect())
}

fn min_log_of(roster: &Roster, slots: &[Slot]) -> f64 {
    min_log(&Board::compute(roster, slots.to_vec()).task_log_success)
}

fn start_row(
    config: &SwarmConfig,
    plan: &Plan,
    (began, first): (Option<Instant>, Option<&Snapshot>),
    species_of: &[u16],
    refs: &Referencing<'_>,
) -> Row {
    // What the robots believe at the start: their species' priors, or with measured
    // knowledge each its own posterior.
    let roster = match first.and_then(|s| s.roster.as_ref()) {
        Some(r) => {
            let each = (0..r.num_robots()).map(|i| r.belief(i).clone());
            Roster::new(&plan.scenario, each.collect())
        }
        None => roster_at(plan, species_of, &plan.scenario),
    };
    let reached = first.map(|s| min_log_of(&roster, &s.slots));
    let mut row = Row {
        index: None,
        kind: "start".into(),
        label: "the first allocation".into(),
        at_ms: None,
        applied_ms: 0.0,
        waited_ms: 0.0,
        robots: plan.initial(),
        tasks: plan.scenario.num_tasks(),
        repair: first.map(|s| Repair {
            seconds: ms_between(began, s.at) / 1e3,
            rounds: s.rounds,
            messages: s.messages.0 + s.messages.1,
            moved: 0,
            held: None,
        }),
        damaged_min_log_success: None,
        min_log_success: reached,
        checked: Checked::default(),
    };
    // Robots that join later take no part at the start.
    let out: Vec<Slot> = (0..species_of.len())
        .map(|i| {
            if i < plan.initial() {
                Slot::Out
            } else {
                Slot::Gone
            }
        })
        .collect();
    let (situation, species_of) = super::believed_situation(&plan.scenario, &roster, &out);
    let figures = (&out[..], &species_of[..], reached);
    row.checked = centralized(config, &situation, figures, refs, true);
    row
}

fn ms_between(a: Option<Instant>, b: Instant) -> f64 {
    a.map_or(0.0, |a| b.saturating_duration_since(a).as_secs_f64() * 1e3)
}

fn event_row(
    config: &SwarmConfig,
    plan: &Plan,
    played: &Played,
    t0: Option<Instant>,
    species_of: &[u16],
    refs: &Referencing<'_>,
) -> Row {
    let step: &Step = &plan.steps[played.step];
    let after = played.settled.as_ref();
    // What the robots believe once the repair settled (an observation changes it), on the
    // new situation's tasks.
    let beliefs = after
        .or(Some(&played.before))
        .and_then(|s| s.roster.as_ref());
    let roster = match beliefs {
        Some(r) => {
            let each = (0..r.num_robots()).map(|i| r.belief(i).clone());
            Roster::new(&step.situation, each.collect())
        }
        None => roster_at(plan, species_of, &step.situation),
    };
    let hit = step.change.damage(&played.before.slots);
    // The situation as it turned out: robots lost during the repair (a fault, not the
    // plan) are gone from it, and neither moved nor kept.
    let truth = after.map_or(&hit, |s| &s.slots);
    let (situation, species_of) = super::believed_situation(&step.situation, &roster, truth);
    let species_of = &species_of[..];
    let live = |(a, t): (&Slot, &Slot)| if *t == Slot::Gone { Slot::Gone } else { *a };
    let hit_live: Vec<Slot> = hit.iter().zip(truth).map(live).collect();
    let moved = |s: &Snapshot| {
        let changed = hit_live.iter().zip(&s.slots);
        changed.filter(|(a, b)| **a != Slot::Gone && a != b).count()
    };
    let b = &played.before;
    let held = played.held.as_ref().map(|h| Held {
        seconds: h.at.saturating_duration_since(b.at).as_secs_f64(),
        rounds: h.rounds - b.rounds,
        messages: (h.messages.0 + h.messages.1) - (b.messages.0 + b.messages.1),
        moved: moved(h),
        min_log_success: Some(min_log_of(&roster, &h.slots)),
    });
    let repair = after.map(|s| Repair {
        seconds: s.at.saturating_duration_since(b.at).as_secs_f64(),
        rounds: s.rounds - b.rounds,
        messages: (s.messages.0 + s.messages.1) - (b.messages.0 + b.messages.1),
        moved: moved(s),
        held,
    });
    let reached = after.map(|s| min_log_of(&roster, &s.slots));
    let mut row = Row {
        index: Some(step.index),
        kind: step.kind.into(),
        label: step.label.clone(),
        at_ms: match step.when {
            super::When::AtMs(ms) => Some(ms),
            super::When::Settled => None,
        },
        applied_ms: ms_between(t0, b.at),
        waited_ms: b.at.saturating_duration_since(played.due).as_secs_f64() * 1e3,
        robots: situation.species.iter().map(|s| s.count as usize).sum(),
        tasks: situation.num_tasks(),
        repair,
        damaged_min_log_success: Some(min_log_of(&roster, &hit)),
        min_log_success: reached,
        checked: Checked::default(),
    };
    let figures = (&hit_live[..], species_of, reached);
    row.checked = centralized(config, &situation, figures, refs, false);
    row
}

/// The situation's centralized figures: the twin from scratch (its moves counted from
/// `hit`, but not at the start), the baselines, and the reference above the best
/// allocation in hand (`reached`, the swarm's).
fn centralized(
    config: &SwarmConfig,
    situation: &Scenario,
    (hit, species_of, reached): (&[Slot], &[u16], Option<f64>),
    refs: &Referencing<'_>,
    at_start: bool,
) -> Checked {
    let mut checked = Checked::default();
    if refs.seconds <= 0.0 {
        return checked;
    }
    let started = Instant::now();
    let cancel = Cancel::on(refs.interrupted).within(Duration::from_secs_f64(refs.seconds));
    let prior = Roster::prior(situation);
    let start = vec![Slot::Out; prior.num_robots()];
    let width = (config.stages, config.lanes);
    checked.from_scratch = greedy::twin(situation, &prior, start, width, &cancel).map(|t| {
        let x = greedy::to_assignment(&prior, &t.slots);
        FromScratch {
            min_log_success: min_log_of(&prior, &t.slots),
            rounds: t.rounds,
            moved: (!at_start).then(|| fewest_moves(situation, species_of, hit, &x)),
        }
    });
    // The baselines within what is left of the budget (their dynamic program is refused,
    // not run, where its estimate is past it).
    let left = || cancel.left().map_or(0.0, |d| d.as_secs_f64());
    let baseline = |method| {
        let seconds = left().max(1e-3);
        let budget = rata_solvers::cost::Budget {
            seconds,
            ..Default::default()
        };
        let options = Options {
            budget,
            ..Options::default()
        };
        let solved = rata_solvers::solve_with(situation, method, &options, &cancel);
        solved.ok().map(|s| s.min_log_success())
    };
    checked.risk_neutral_min_log_success = baseline(Method::RiskNeutral);
    checked.risk_averse_min_log_success = baseline(Method::RiskAverse);
    let scratch = checked.from_scratch.as_ref().map(|f| f.min_log_success);
    let best = [reached, scratch].into_iter().flatten().reduce(f64::max);
    let options = Options {
        reference_seconds: left(),
        ..Options::default()
    };
    if options.reference_seconds <= 0.0 {
        return checked;
    }
    if let Ok(r) = reference::reference_above(situation, &options, &cancel, best) {
        checked.ratio = reached.and_then(|m| r.ratio(m));
        checked.reference = Some(RowReference {
            reached: Reached::of(&Ok(r.clone())),
            min_log_success: r.min_log_success(),
            seconds: started.elapsed().as_secs_f64(),
        });
    }
    checked
}

/// The fewest robots an allocation of counts `x` moves from `hit` (robot i of species
/// `species_of[i]`; robots of a species are interchangeable): per species, those not
/// already where `x` wants some.
fn fewest_moves(situation: &Scenario, species_of: &[u16], hit: &[Slot], x: &Assignment) -> usize {
    let (m, s) = (situation.num_tasks(), situation.num_species());
    // Where the damaged allocation has each species' live robots: per task, and out (m).
    let mut have = vec![vec![0usize; m + 1]; s];
    for (slot, &sp) in hit.iter().zip(species_of) {
        match slot {
            Slot::Gone => {}
            Slot::Out => have[sp as usize][m] += 1,
            Slot::Task(t) => have[sp as usize][*t as usize] += 1,
        }
    }
    let mut moved = 0;
    for (sp, here) in have.iter().enumerate() {
        let live: usize = here.iter().sum();
        let assigned: usize = (0..m).map(|t| x.get(t, sp) as usize).sum();
        let want = |t: usize| {
            if t < m {
                x.get(t, sp) as usize
            } else {
                live - assigned
            }
        };
        let kept: usize = (0..=m).map(|t| want(t).min(here[t])).sum();
        moved += live - kept;
    }
    moved
}
