//! Studies of decentralized against centralized allocation over many instances (of the
//! families `rata_solvers::generate` draws): one cell of instance x seed x condition run by every
//! method (`runner`), ground truth (`truth`), the rows on disk (`rows`) and their summary
//! (`summary`). The driver here runs cells in parallel and hands rows back as they come.

pub mod attrition;
pub mod rows;
pub mod runner;
pub mod summary;
pub mod truth;

use rata_proto::model::VarianceModel;
use rata_solvers::reference::Reference;
use rata_solvers::scenario::Instance;
pub use runner::{Condition, Row, Settings, StudyMethod};
use std::collections::HashSet;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{OnceLock, mpsc};

/// A study: every instance, seed and condition, run by every method.
pub struct Plan {
    /// The instances.
    pub instances: Vec<Instance>,
    /// Seeds of the robots' true traits and measurements.
    pub seeds: Vec<u64>,
    /// Knowledge conditions.
    pub conditions: Vec<Condition>,
    /// How every cell runs.
    pub settings: Settings,
    /// Cells run at once.
    pub jobs: usize,
    /// The part of the cells this run takes.
    pub shard: Shard,
}

/// One of N disjoint parts of a study's cells: every N-th cell from the K-th, in the
/// study's order (instance, seed, condition), so each part gets a share of every instance.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// K, from 1.
    pub k: usize,
    /// N.
    pub n: usize,
}

impl Shard {
    /// The whole study.
    pub const WHOLE: Shard = Shard { k: 1, n: 1 };

    /// The cells of `all` in this part.
    pub fn of<C: Clone>(&self, all: &[C]) -> Vec<C> {
        let part = |(i, _): &(usize, &C)| i % self.n == self.k - 1;
        all.iter()
            .enumerate()
            .filter(part)
            .map(|(_, c)| c.clone())
            .collect()
    }
}

impl std::str::FromStr for Shard {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let bad = || format!("must be K/N with 1 <= K <= N <= 100000, got {s:?}");
        let (k, n) = s.split_once('/').ok_or_else(bad)?;
        let (k, n): (usize, usize) = (k.parse().map_err(|_| bad())?, n.parse().map_err(|_| bad())?);
        if k == 0 || k > n || n > 100_000 {
            return Err(bad());
        }
        Ok(Shard { k, n })
    }
}

/// A cell: instance index, seed, condition.
pub type Cell = (usize, u64, Condition);

impl Plan {
    /// The shard's cells: of every cell, but measured knowledge only on independent-model
    /// instances (robots of a correlated species share one draw: there is no robot of its
    /// own to measure).
    pub fn cells(&self) -> Vec<Cell> {
        self.shard.of(&self.every_cell())
    }

    fn every_cell(&self) -> Vec<Cell> {
        let mut cells = Vec::new();
        for (i, inst) in self.instances.iter().enumerate() {
            for &seed in &self.seeds {
                for &c in &self.conditions {
                    if c.measured() && inst.scenario.variance_model == VarianceModel::Correlated {
                        continue;
                    }
                    cells.push((i, seed, c));
                }
            }
        }
        cells
    }

    /// The cells some method's row is missing from `done` for.
    pub fn todo(&self, done: &HashSet<rows::Key>) -> Vec<Cell> {
        self.cells()
            .into_iter()
            .filter(|&(i, seed, c)| {
                self.settings.methods.iter().any(|m| {
                    let key = rows::key(&self.instances[i].scenario.name, seed, &c, m.name());
                    !done.contains(&key)
                })
            })
            .collect()
    }
}

/// Runs the cells on `plan.jobs` threads; `on_rows` gets each cell's rows (on this thread) as
/// it finishes. Stops at the first error, or when `interrupted` is set.
pub fn run(
    plan: &Plan,
    cells: &[Cell],
    interrupted: &AtomicBool,
    on_rows: &mut dyn FnMut(Vec<Row>) -> Result<(), String>,
) -> Result<(), String> {
    let references: Vec<OnceLock<Result<Reference, String>>> =
        plan.instances.iter().map(|_| OnceLock::new()).collect();
    let work = |&(i, seed, condition): &Cell| {
        let instance = &plan.instances[i];
        let reference = references[i]
            .get_or_init(|| runner::reference_of(instance, &plan.settings.options, interrupted));
        reference.clone().and_then(|r| {
            runner::run_cell(instance, seed, condition, &plan.settings, &r, interrupted)
        })
    };
    in_parallel(cells, plan.jobs, interrupted, &work, on_rows)
}

/// Runs `work` on every cell on `jobs` threads; `on_result` gets each result (on this
/// thread) as it comes. Stops at the first error, or when `interrupted` is set.
pub fn in_parallel<C: Sync, R: Send>(
    cells: &[C],
    jobs: usize,
    interrupted: &AtomicBool,
    work: &(dyn Fn(&C) -> Result<R, String> + Sync),
    on_result: &mut dyn FnMut(R) -> Result<(), String>,
) -> Result<(), String> {
    let next = AtomicUsize::new(0);
    let failed = AtomicBool::new(false);
    let (tx, rx) = mpsc::channel::<Result<R, String>>();
    std::thread::scope(|scope| {
        for _ in 0..jobs.max(1) {
            let tx = tx.clone();
            let (next, failed) = (&next, &failed);
            scope.spawn(move || {
                loop {
                    let k = next.fetch_add(1, Ordering::Relaxed);
                    if k >= cells.len()
                        || failed.load(Ordering::Relaxed)
                        || interrupted.load(Ordering::Relaxed)
                    {
                        break;
                    }
                    let result = work(&cells[k]);
                    if result.is_err() {
                        failed.store(true, Ordering::Relaxed);
                    }
                    if tx.send(result).is_err() {
                        break;
                    }
                }
            });
        }
        drop(tx);
        let mut outcome = Ok(());
        for result in rx {
            let step = result.and_then(&mut *on_result);
            if let Err(e) = step {
                failed.store(true, Ordering::Relaxed);
                if outcome.is_ok() {
                    outcome = Err(e);
                }
            }
        }
        outcome
    })?;
    if interrupted.load(Ordering::Relaxed) {
        return Err("interrupted".into());
    }
    Ok(())
}
