//! The risk-adaptive objective: maximize min_m ln P_m, ties decided by the next-worst task
//! and so on (leximin). Leximin is independent of tasks two allocations share, which is what
//! makes the exact dynamic program and the auction's batched awards sound.

use std::cmp::Ordering;

/// Task log-successes sorted ascending: the form in which allocations are compared.
#[derive(Debug, Clone, PartialEq)]
pub struct Leximin(pub Vec<f64>);

/// A log-success as it is ranked: NaN (which no validated input produces: a debug build
/// stops at it) ranks as certain failure, so it can never look best.
#[inline]
pub fn rank(x: f64) -> f64 {
    debug_assert!(!x.is_nan(), "a task log-success is NaN");
    if x.is_nan() { f64::NEG_INFINITY } else { x }
}

impl Leximin {
    /// The leximin key of per-task log-successes (NaN ranks as minus infinity).
    pub fn new(task_log_success: &[f64]) -> Self {
        let mut v: Vec<f64> = task_log_success.iter().map(|&x| rank(x)).collect();
        v.sort_by(f64::total_cmp);
        Leximin(v)
    }
    /// The smallest log-success (infinity without tasks).
    pub fn min(&self) -> f64 {
        self.0.first().copied().unwrap_or(f64::INFINITY)
    }
}

/// The smallest log-success, NaN ranked as -inf (`f64::min` would skip a NaN).
pub fn min_log(values: &[f64]) -> f64 {
    values.iter().fold(f64::INFINITY, |m, &x| m.min(rank(x)))
}

/// Compares two ascending-sorted vectors: the larger minimum wins, then the next-worst.
#[inline]
pub fn cmp_sorted(a: &[f64], b: &[f64]) -> Ordering {
    for (x, y) in a.iter().zip(b) {
        match rank(*x).total_cmp(&rank(*y)) {
            Ordering::Equal => continue,
            o => return o,
        }
    }
    a.len().cmp(&b.len())
}

impl PartialOrd for Leximin {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(cmp_sorted(&self.0, &other.0))
    }
}

/// Leximin comparison of two unsorted task log-success vectors.
pub fn cmp_leximin(a: &[f64], b: &[f64]) -> Ordering {
    cmp_sorted(&Leximin::new(a).0, &Leximin::new(b).0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn larger_minimum_wins_then_next_worst() {
        assert_eq!(cmp_leximin(&[-1.0, -5.0], &[-4.0, -4.5]), Ordering::Less);
        assert_eq!(
            cmp_leximin(&[-1.0, -4.0, -3.0], &[-4.0, -2.0, -2.5]),
            Ordering::Less
        );
        assert_eq!(cmp_leximin(&[-1.0, -4.0], &[-4.0, -1.0]), Ordering::Equal);
        assert_eq!(
            cmp_leximin(&[f64::NEG_INFINITY, 0.0], &[-1e9, -1e9]),
            Ordering::Less
        );
    }

    /// In a release build a NaN ranks as certain failure; a debug build stops at it.
    #[test]
    #[cfg_attr(debug_assertions, should_panic(expected = "is NaN"))]
    fn nan_never_compares_as_best() {
        assert_eq!(cmp_leximin(&[f64::NAN, 0.0], &[-1e9, -1e9]), Ordering::Less);
        assert_eq!(min_log(&[0.0, f64::NAN]), f64::NEG_INFINITY);
    }
}
