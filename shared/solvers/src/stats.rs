//! Summaries of samples, with one quantile rule everywhere: linear interpolation between
//! the two nearest order statistics (R's type 7, numpy's default), so the same values get
//! the same median in `rata suite`, `summary.json` and the plots.

use serde::{Deserialize, Serialize};

/// Mean, median, 5th percentile and minimum of a sample.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Values summarized (NaN left out).
    pub n: usize,
    /// Their mean.
    pub mean: f64,
    /// Their median.
    pub median: f64,
    /// Their 5th percentile.
    pub p5: f64,
    /// The smallest.
    pub min: f64,
}

impl Summary {
    /// Over the values that are numbers (NaN left out); `None` if none is.
    pub fn of(values: &[f64]) -> Option<Summary> {
        let mut v: Vec<f64> = values.iter().copied().filter(|x| !x.is_nan()).collect();
        if v.is_empty() {
            return None;
        }
        v.sort_by(f64::total_cmp);
        Some(Summary {
            n: v.len(),
            mean: v.iter().sum::<f64>() / v.len() as f64,
            median: quantile(&v, 0.5),
            p5: quantile(&v, 0.05),
            min: v[0],
        })
    }
    /// `of`, or n = 0 and NaN (JSON null) for the rest if no value is a number.
    pub fn of_or_nan(values: &[f64]) -> Summary {
        Summary::of(values).unwrap_or(Summary {
            n: 0,
            mean: f64::NAN,
            median: f64::NAN,
            p5: f64::NAN,
            min: f64::NAN,
        })
    }
}

/// The `p` quantile (0 <= p <= 1) of sorted, non-empty values, interpolated between the two
/// nearest.
pub fn quantile(sorted: &[f64], p: f64) -> f64 {
    let pos = p * (sorted.len() - 1) as f64;
    let (lo, hi) = (pos.floor() as usize, pos.ceil() as usize);
    sorted[lo] + (sorted[hi] - sorted[lo]) * (pos - lo as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_rule_for_every_quantile() {
        let s = Summary::of(&[4.0, f64::NAN, 1.0, 3.0, 2.0]).unwrap();
        // Four numbers: the median halfway between the middle two, p5 at 0.15 of the way
        // from the first to the second.
        assert_eq!((s.n, s.mean, s.median, s.min), (4, 2.5, 2.5, 1.0));
        assert!((s.p5 - 1.15).abs() < 1e-12, "{}", s.p5);
        assert_eq!(Summary::of(&[f64::NAN]), None);
        assert_eq!(quantile(&[7.0], 0.5), 7.0);
    }
}
