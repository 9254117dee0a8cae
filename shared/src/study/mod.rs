//! Studies of decentralized against centralized allocation over many instances: random
//! instance families (`generate`), one cell of instance x seed x condition run by every
//! method (`runner`), ground truth (`truth`), the rows on disk (`rows`) and their summary
//! (`summary`). The driver here runs cells in parallel and hands rows back as they come.

pub mod generate;
pub mod rows;
pub mod runner;
pub mod summary;
pub mod truth;

use crate::model::VarianceModel;
use crate::scenario::Instance;
use crate::solvers::reference::Reference;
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
}

/// A cell: instance index, seed, condition.
pub type Cell = (usize, u64, Condition);

impl Plan {
    /// Every cell, but measured knowledge only on independent-model instances (robots of a
    /// correlated species share one draw: there is no robot of its own to measure).
    pub fn cells(&self) -> Vec<Cell> {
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
    let next = AtomicUsize::new(0);
    let failed = AtomicBool::new(false);
    let (tx, rx) = mpsc::channel::<Result<Vec<Row>, String>>();
    std::thread::scope(|scope| {
        for _ in 0..plan.jobs.max(1) {
            let tx = tx.clone();
            let (next, failed, references) = (&next, &failed, &references);
            scope.spawn(move || {
                loop {
                    let k = next.fetch_add(1, Ordering::Relaxed);
                    if k >= cells.len()
                        || failed.load(Ordering::Relaxed)
                        || interrupted.load(Ordering::Relaxed)
                    {
                        break;
                    }
                    let (i, seed, condition) = cells[k];
                    let instance = &plan.instances[i];
                    let reference = references[i].get_or_init(|| {
                        runner::reference_of(instance, &plan.settings.options, interrupted)
                    });
                    let result = reference.clone().and_then(|r| {
                        runner::run_cell(instance, seed, condition, &plan.settings, &r, interrupted)
                    });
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
            let step = result.and_then(&mut *on_rows);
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
