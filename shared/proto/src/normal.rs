//! The standard normal's log-CDF, accurate where task success lives.
//!
//! statrs has no log-CDF, and `ln(Phi(z))` underflows to -inf below about z = -38.5; a task
//! far short of its requirement must still rank above one even further short, so the
//! lower tail uses the asymptotic series (as scipy's `log_ndtr` does).

use std::f64::consts::{FRAC_1_SQRT_2, PI};

/// ln Phi(z) for the standard normal Phi: about 1e-15 relative error for z <= 0,
/// limited only by the input's rounding above; finite down to z of about -1.9e154.
/// A NaN z (which validated inputs cannot produce) counts as certain failure, -inf: never
/// as a success, and never as a NaN that an ordering could rank above real values.
pub fn log_phi(z: f64) -> f64 {
    if z.is_nan() || z == f64::NEG_INFINITY {
        return f64::NEG_INFINITY;
    }
    if z == f64::INFINITY {
        return 0.0;
    }
    if z > 0.0 {
        // Phi(z) = 1 - erfc(z/sqrt2)/2; log1p keeps the tiny deficit.
        libm::log1p(-0.5 * libm::erfc(z * FRAC_1_SQRT_2))
    } else if z > -20.0 {
        (0.5 * libm::erfc(-z * FRAC_1_SQRT_2)).ln()
    } else {
        log_phi_lower_tail(z)
    }
}

/// Asymptotic series of ln Phi(z) for z <= -20:
/// -z^2/2 - ln(-z) - ln sqrt(2 pi) + ln(1 + sum_n (-1)^n (2n-1)!! / z^(2n)).
fn log_phi_lower_tail(z: f64) -> f64 {
    let inv_z2 = 1.0 / (z * z);
    let mut term = 1.0;
    let mut sum = 0.0;
    for n in 1..=12 {
        term *= -((2 * n - 1) as f64) * inv_z2;
        sum += term;
    }
    -0.5 * z * z - (-z).ln() - 0.5 * (2.0 * PI).ln() + libm::log1p(sum)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// mpmath at 60 digits, as printed there (more digits than an f64 holds, on purpose).
    #[allow(clippy::excessive_precision)]
    const REFERENCE: [(f64, f64); 11] = [
        (-1000.0, -500007.82669481218),
        (-100.0, -5005.5242086942051),
        (-40.0, -804.60844201375379),
        (-38.0, -726.55721601882013),
        (-20.0, -203.91715537109726),
        (-10.0, -53.231285150512471),
        (-5.0, -15.064998393988726),
        (-1.0, -1.8410216450092635),
        (1.0, -0.17275377902344989),
        (5.0, -2.8665161296376359e-7),
        (10.0, -7.6198530241605261e-24),
    ];

    #[test]
    fn matches_reference_values() {
        for (z, want) in REFERENCE {
            let got = log_phi(z);
            let rel = ((got - want) / want).abs();
            assert!(
                rel < 1e-14,
                "log_phi({z}) = {got:e}, want {want:e}, rel {rel:e}"
            );
        }
    }

    #[test]
    fn finite_and_monotone_over_the_range() {
        let mut prev = f64::NEG_INFINITY;
        let mut z = -1e6;
        while z <= 8.0 {
            let v = log_phi(z);
            assert!(v.is_finite(), "log_phi({z}) = {v}");
            assert!(v >= prev, "not monotone at {z}");
            prev = v;
            z = if z < -100.0 { z * 0.9 } else { z + 0.01 };
        }
    }

    #[test]
    fn non_finite_z_is_failure_or_certainty_never_nan() {
        assert_eq!(log_phi(f64::NAN), f64::NEG_INFINITY);
        assert_eq!(log_phi(f64::NEG_INFINITY), f64::NEG_INFINITY);
        assert_eq!(log_phi(f64::INFINITY), 0.0);
        assert_eq!(log_phi(-1e300), f64::NEG_INFINITY);
    }

    #[test]
    fn continuous_at_the_branch_switches() {
        for edge in [-20.0f64, 0.0] {
            let below = log_phi(edge - 1e-12);
            let above = log_phi(edge + 1e-12);
            assert!(((below - above) / below).abs() < 1e-10, "jump at {edge}");
        }
    }
}
