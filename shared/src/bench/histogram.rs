//! Round-trip histograms (nanoseconds) as `rata bench hop` reports them: percentiles in
//! microseconds, and the `.hgrm` text HdrHistogram's plotter reads.

use hdrhistogram::Histogram;
use serde::Serialize;

/// Percentiles of a round trip, in microseconds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Rtt {
    /// The median (microseconds).
    pub p50: f64,
    /// The 90th percentile (microseconds).
    pub p90: f64,
    /// The 99th percentile (microseconds).
    pub p99: f64,
    /// The 99.9th percentile (microseconds).
    pub p999: f64,
    /// The slowest sample (microseconds).
    pub max: f64,
    /// The mean over every sample (microseconds).
    pub mean: f64,
}

impl Rtt {
    /// Of a histogram of round trips in nanoseconds.
    pub fn of(h: &Histogram<u64>) -> Self {
        let us = |q: f64| h.value_at_quantile(q) as f64 / 1e3;
        Rtt {
            p50: us(0.5),
            p90: us(0.9),
            p99: us(0.99),
            p999: us(0.999),
            max: h.max() as f64 / 1e3,
            mean: h.mean() / 1e3,
        }
    }
}

/// The histogram's percentile distribution in HdrHistogram's `.hgrm` text format.
pub fn hgrm(h: &Histogram<u64>) -> String {
    let mut s = String::from("       Value     Percentile TotalCount 1/(1-Percentile)\n\n");
    for v in h.iter_quantiles(2) {
        let q = v.quantile_iterated_to();
        let inv = if q < 1.0 {
            format!("{:.2}", 1.0 / (1.0 - q))
        } else {
            "inf".into()
        };
        s += &format!(
            "{:12.3} {:14.12} {:10} {:>14}\n",
            v.value_iterated_to() as f64 / 1e3,
            q,
            v.count_since_last_iteration(),
            inv
        );
    }
    s += &format!(
        "#[Mean = {:.3}, StdDeviation = {:.3}]\n#[Max = {:.3}, Total count = {}]\n#[Unit: microseconds, round trip]\n",
        h.mean() / 1e3,
        h.stdev() / 1e3,
        h.max() as f64 / 1e3,
        h.len()
    );
    s
}
