//! Every task's log-success over every coalition, laid out for the staircases: the lattice
//! of robot-count vectors 0 <= x <= counts split into a *plane* (all species but one) and a
//! *height* (the remaining species, the one with the most robots), a column of heights per
//! plane point. A task's coalitions meeting a threshold are then, per plane point, the
//! heights from the first that meets it: one scan of a contiguous column.

use rata_proto::fixed::Fixed;
use rata_proto::model::{Scenario, VarianceModel};
use rata_proto::success::{trait_log_success, variance_weight};

/// How the lattice is split and indexed.
#[derive(Debug, Clone, PartialEq)]
pub struct Geometry {
    /// Robots per species.
    pub counts: Vec<u32>,
    /// The species counted along a column.
    pub height_species: usize,
    /// Heights per column: its count + 1.
    pub height: usize,
    /// The other species, the first varying fastest (rows of the plane are along it).
    pub plane_species: Vec<usize>,
    /// Per plane species, its count + 1.
    pub radix: Vec<usize>,
    /// Per plane species, the index step of one robot.
    pub strides: Vec<usize>,
    /// Points in the plane.
    pub plane_size: usize,
}

impl Geometry {
    /// None when the lattice has more than `max_points` points.
    pub fn new(counts: &[u32], max_points: usize) -> Option<Self> {
        let s = counts.len();
        let height_species = (0..s).max_by_key(|&k| (counts[k], usize::MAX - k))?;
        let mut plane_species: Vec<usize> = (0..s).filter(|&k| k != height_species).collect();
        // Longest rows first: the kernel runs along them.
        plane_species.sort_by_key(|&k| (u32::MAX - counts[k], k));
        let radix: Vec<usize> = plane_species
            .iter()
            .map(|&k| counts[k] as usize + 1)
            .collect();
        let mut strides = Vec::with_capacity(radix.len());
        let mut plane_size = 1usize;
        for &r in &radix {
            strides.push(plane_size);
            plane_size = plane_size.checked_mul(r)?;
        }
        let height = counts[height_species] as usize + 1;
        plane_size
            .checked_mul(height)
            .filter(|&n| n <= max_points)?;
        Some(Geometry {
            counts: counts.to_vec(),
            height_species,
            height,
            plane_species,
            radix,
            strides,
            plane_size,
        })
    }

    /// Points in the lattice.
    pub fn points(&self) -> usize {
        self.plane_size * self.height
    }

    /// The plane point's digits (robots of each plane species).
    pub fn decode(&self, mut q: usize, digits: &mut [usize]) {
        for (d, &r) in digits.iter_mut().zip(&self.radix) {
            *d = q % r;
            q /= r;
        }
    }

    /// The plane index of a coalition.
    pub fn plane_index(&self, x: &[u32]) -> usize {
        self.plane_species
            .iter()
            .zip(&self.strides)
            .map(|(&k, &s)| x[k] as usize * s)
            .sum()
    }

    /// The coalition at plane point `q`, height `h`.
    pub fn coalition(&self, q: usize, h: usize) -> Vec<u32> {
        let mut digits = vec![0; self.radix.len()];
        self.decode(q, &mut digits);
        let mut x = vec![0u32; self.counts.len()];
        for (&k, &d) in self.plane_species.iter().zip(&digits) {
            x[k] = d as u32;
        }
        x[self.height_species] = h as u32;
        x
    }
}

/// `values[m][q * height + h]`: ln P of task m for the coalition at plane point q, height h,
/// bit for bit what `success::task_log_success` gives (the same exact sums, the same order
/// of terms).
pub struct Table {
    pub values: Vec<Vec<f64>>,
}

impl Table {
    /// Computed on `threads` threads, each a run of plane points.
    pub fn new(scenario: &Scenario, geometry: &Geometry, threads: usize) -> Table {
        let m = scenario.num_tasks();
        let (h, n) = (geometry.height, geometry.points());
        let mut values: Vec<Vec<f64>> = (0..m).map(|_| vec![0.0; n]).collect();
        let per = geometry.plane_size.div_ceil(threads.max(1)).max(1);
        let mut parts: Vec<Vec<&mut [f64]>> = Vec::new();
        for column in values.iter_mut() {
            for (i, chunk) in column.chunks_mut(per * h).enumerate() {
                if parts.len() <= i {
                    parts.push(Vec::new());
                }
                parts[i].push(chunk);
            }
        }
        std::thread::scope(|scope| {
            for (i, mut part) in parts.into_iter().enumerate() {
                scope.spawn(move || fill(scenario, geometry, i * per, &mut part));
            }
        });
        Table { values }
    }
}

/// Fills the columns of plane points `first..` into `out` (one slice per task).
fn fill(scenario: &Scenario, geometry: &Geometry, first: usize, out: &mut [&mut [f64]]) {
    let (u, h) = (scenario.num_traits(), geometry.height);
    let columns = out[0].len() / h;
    let fixed = |v: &[f64]| v.iter().map(|&x| Fixed::from_f64(x)).collect::<Vec<_>>();
    let species: Vec<(Vec<Fixed>, Vec<Fixed>)> = scenario
        .species
        .iter()
        .map(|sp| (fixed(&sp.mean), fixed(&sp.variance)))
        .collect();
    let model = scenario.variance_model;
    let tall = &species[geometry.height_species];
    let mut digits = vec![0; geometry.radix.len()];
    let (mut base_mean, mut base_var) = (vec![Fixed::ZERO; u], vec![Fixed::ZERO; u]);
    let (mut mean, mut var) = (vec![0.0; u], vec![0.0; u]);
    for c in 0..columns {
        geometry.decode(first + c, &mut digits);
        base_mean.fill(Fixed::ZERO);
        base_var.fill(Fixed::ZERO);
        for (&k, &d) in geometry.plane_species.iter().zip(&digits) {
            if d > 0 {
                let w = variance_weight(model, d as u32);
                for t in 0..u {
                    base_mean[t] += species[k].0[t].times(d as u64);
                    base_var[t] += species[k].1[t].times(w);
                }
            }
        }
        for a in 0..h {
            let w = match model {
                VarianceModel::Independent => a as u64,
                VarianceModel::Correlated => (a * a) as u64,
            };
            for t in 0..u {
                mean[t] = (base_mean[t] + tall.0[t].times(a as u64)).to_f64();
                var[t] = (base_var[t] + tall.1[t].times(w)).to_f64();
            }
            for (task, column) in scenario.tasks.iter().zip(out.iter_mut()) {
                let mut total = 0.0;
                for (t, req) in task.requirement.iter().enumerate() {
                    if let Some(req) = req {
                        total += trait_log_success(mean[t], var[t], *req);
                    }
                }
                column[c * h + a] = total;
            }
        }
    }
}
