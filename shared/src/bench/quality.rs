//! The auction's quality at swarm scale: per instance of a family and size, the swarm run
//! once with restarts (and its references: the exact optimum, or the certified bound) and
//! once as one local search, each set against the same reference.

use crate::swarm::{self, SwarmConfig, SwarmReport, TransportKind, Verdict};
use rata_proto::bidding::Stages;
use rata_solvers::generate::{self, Family};
use rata_solvers::stats::Summary;
use serde::{Deserialize, Serialize};
use std::sync::atomic::AtomicBool;

/// One auction of one instance.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct QualityRow {
    /// The instance's family.
    pub family: String,
    /// Robots in the instance (the sweep's size).
    pub robots: u32,
    /// Its index in the family.
    pub instance: usize,
    /// Its variance model.
    pub model: String,
    /// `all` (one local search) or `restarts`.
    pub stages: String,
    /// Bidding rounds the auction ran, restarts' included.
    pub rounds: u32,
    /// Local searches after the first.
    pub restarts: u32,
    /// Messages the auctioneer sent and received.
    pub messages: u64,
    /// First broadcast to the final allocation.
    pub auction_s: f64,
    /// The auction's min ln P.
    pub min_log_success: f64,
    /// `optimum`, `bound` or `not_reached`.
    pub reference: String,
    /// The optimum's min ln P, or the bound on it.
    pub reference_min_log_success: f64,
    /// Where the reference is the bound: the best allocation it had in hand over it (the
    /// optimum lies between the two); 1 for the optimum.
    pub certificate: f64,
    /// Min success over the reference's: the ratio to the optimum, or a certified lower
    /// bound on it.
    pub ratio: f64,
}

/// What one sweep point is.
pub struct Instance {
    /// The family the instance is drawn from.
    pub family: Family,
    /// Robots in the instance.
    pub robots: u32,
    /// The instance's index in the family.
    pub index: usize,
    /// The seed it is drawn with.
    pub seed: u64,
}

/// How the sweep runs its swarms.
pub struct Setup<'a> {
    /// The swarm's transport.
    pub transport: TransportKind,
    /// The references' budget.
    pub reference_seconds: f64,
    /// The robot executable.
    pub agent: &'a std::path::Path,
}

/// Both auctions of one instance: restarts first (with the references), then one search.
pub fn run(
    at: &Instance,
    setup: &Setup,
    interrupted: &AtomicBool,
) -> Result<Vec<QualityRow>, String> {
    let scenario = generate::instance(at.family, at.seed, at.index, at.robots);
    let model = format!("{:?}", scenario.variance_model).to_lowercase();
    let auction = |stages: Stages, references: bool| {
        let mut config = SwarmConfig::new(scenario.clone(), 0);
        config.transport = setup.transport;
        config.stages = stages;
        config.agent = setup.agent.to_path_buf();
        config.with_optimum = references;
        config.reference_seconds = setup.reference_seconds;
        let r = swarm::run(&config, interrupted, &mut |_| {}).map_err(|e| e.to_string())?;
        if r.verdict != Verdict::Complete {
            return Err(format!("{}: {:?}", scenario.name, r.verdict));
        }
        Ok(r)
    };
    let restarts = auction(Stages::RESTARTS, true)?;
    let (reference, value, certificate) = reference_of(&restarts);
    let one = auction(Stages::ALL, false)?;
    let row = |r: &SwarmReport| QualityRow {
        family: at.family.name().into(),
        robots: at.robots,
        instance: at.index,
        model: model.clone(),
        stages: r.stages.clone(),
        rounds: r.rounds,
        restarts: r.restarts,
        messages: r.messages,
        auction_s: r.timings.auction_s,
        min_log_success: r.min_log_success,
        reference: reference.into(),
        reference_min_log_success: value,
        certificate,
        ratio: rata_solvers::reference::ratio(r.min_log_success, value).unwrap_or(f64::NAN),
    };
    Ok(vec![row(&one), row(&restarts)])
}

/// What the run's references reached: its name, its min ln P and its certificate.
fn reference_of(r: &SwarmReport) -> (&'static str, f64, f64) {
    match (&r.optimum, &r.bound) {
        (Some(o), _) => ("optimum", o.min_log_success, 1.0),
        (None, Some(b)) => {
            let cert = if b.min_success > 0.0 {
                (b.reached_min_success / b.min_success).min(1.0)
            } else {
                1.0
            };
            ("bound", b.min_log_success, cert)
        }
        (None, None) => ("not_reached", f64::NAN, f64::NAN),
    }
}

/// The rows as CSV, a header first.
pub fn csv(rows: &[QualityRow]) -> Result<Vec<u8>, String> {
    let mut w = csv::Writer::from_writer(Vec::new());
    for r in rows {
        w.serialize(r).map_err(|e| e.to_string())?;
    }
    w.into_inner().map_err(|e| e.to_string())
}

/// One line of the table: a family, a size and the auction's stages, over its instances.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct QualityLine {
    /// The family's name.
    pub family: String,
    /// Robots per instance at this line's size.
    pub robots: u32,
    /// `all` or `restarts`.
    pub stages: String,
    /// Instances whose auction ran to its end.
    pub instances: usize,
    /// Instances at 0.99 of the reference or better.
    pub at_099: usize,
    /// Ratios to the reference.
    pub ratio: Option<Summary>,
    /// Bidding rounds per auction, over the instances.
    pub rounds: Option<Summary>,
    /// The most rounds of any instance.
    pub rounds_max: u32,
    /// Messages per auction (sent and received by the auctioneer), over the instances.
    pub messages: Option<Summary>,
    /// Seconds from the first broadcast to the final allocation, over the instances.
    pub auction_s: Option<Summary>,
    /// The references' certificates (1 where the optimum was reached).
    pub certificate: Option<Summary>,
}

/// The table of `rows`: a line per family, size and stages, in the order they first come.
pub fn lines(rows: &[QualityRow]) -> Vec<QualityLine> {
    let mut keys: Vec<(String, u32, String)> = Vec::new();
    for r in rows {
        let k = (r.family.clone(), r.robots, r.stages.clone());
        if !keys.contains(&k) {
            keys.push(k);
        }
    }
    keys.into_iter()
        .map(|(family, robots, stages)| {
            let of: Vec<&QualityRow> = rows
                .iter()
                .filter(|r| r.family == family && r.robots == robots && r.stages == stages)
                .collect();
            let summary = |f: &dyn Fn(&QualityRow) -> f64| {
                Summary::of(&of.iter().map(|r| f(r)).collect::<Vec<_>>())
            };
            QualityLine {
                instances: of.len(),
                at_099: of.iter().filter(|r| r.ratio >= 0.99).count(),
                ratio: summary(&|r| r.ratio),
                rounds: summary(&|r| r.rounds as f64),
                rounds_max: of.iter().map(|r| r.rounds).max().unwrap_or(0),
                messages: summary(&|r| r.messages as f64),
                auction_s: summary(&|r| r.auction_s),
                certificate: summary(&|r| r.certificate),
                family,
                robots,
                stages,
            }
        })
        .collect()
}
