//! Fast bounds on ln Phi for the branch and bound, from a table: ln Phi is concave, so a
//! tangent at a grid point lies above it and a chord between two grid points below it. The
//! box bounds need only an upper bound to stay valid; the tangent is within h^2 / 2 of the
//! value (|ln Phi''| <= 1), 3e-5 at h = 1/128, and costs a lookup instead of an erfc, an
//! exp and a log.

use rata_proto::normal::log_phi;
use std::sync::OnceLock;

/// The table's range; outside it the exact function (below) or its monotone limit (above).
const LO: f64 = -38.0;
const HI: f64 = 10.0;
const PER_UNIT: f64 = 128.0;
/// Covers the table values' own rounding (about 1e-15 relative).
const SLACK: f64 = 1e-12;

struct Table {
    value: Vec<f64>,
    slope: Vec<f64>,
}

fn table() -> &'static Table {
    static TABLE: OnceLock<Table> = OnceLock::new();
    TABLE.get_or_init(|| {
        let n = ((HI - LO) * PER_UNIT) as usize + 1;
        let z = |i: usize| LO + i as f64 / PER_UNIT;
        let value: Vec<f64> = (0..n).map(|i| log_phi(z(i))).collect();
        // d/dz ln Phi = pdf / Phi.
        let ln_sqrt_2pi = 0.5 * (2.0 * std::f64::consts::PI).ln();
        let slope = (0..n)
            .map(|i| (-0.5 * z(i) * z(i) - ln_sqrt_2pi - value[i]).exp())
            .collect();
        Table { value, slope }
    })
}

/// The grid cell [z_i, z_i+1] holding z (LO <= z < HI), and z - z_i.
fn cell(t: &Table, z: f64) -> (usize, f64) {
    // Rounding may put a z just under HI on the last grid point: it belongs to the last cell.
    // (The cast rounds the non-negative offset down without a call to `floor`.)
    let i = (((z - LO) * PER_UNIT) as usize).min(t.value.len() - 2);
    (i, z - (LO + i as f64 / PER_UNIT))
}

/// An upper bound on ln Phi(z).
#[inline]
pub fn above(z: f64) -> f64 {
    if z >= HI {
        return 0.0;
    }
    if z.is_nan() || z < LO {
        return log_phi(z);
    }
    let t = table();
    let (i, dz) = cell(t, z);
    // The tangent at the cell's left end, and the right end's value (ln Phi rises).
    let tangent = t.value[i] + t.slope[i] * dz;
    tangent.min(t.value[i + 1]) + SLACK * (1.0 + t.value[i].abs())
}

/// A lower bound on ln Phi(z).
#[inline]
pub fn below(z: f64) -> f64 {
    if z.is_nan() || z < LO {
        return log_phi(z);
    }
    let t = table();
    if z >= HI {
        return *t.value.last().expect("a table") - SLACK;
    }
    let (i, dz) = cell(t, z);
    let chord = t.value[i] + (t.value[i + 1] - t.value[i]) * dz * PER_UNIT;
    chord.max(t.value[i]) - SLACK * (1.0 + t.value[i].abs())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn they_bracket_ln_phi_and_stay_close() {
        let mut worst: f64 = 0.0;
        for k in -400_000..=120_000 {
            let z = k as f64 * 1e-4 + 1.234e-5;
            let exact = log_phi(z);
            let (a, b) = (above(z), below(z));
            assert!(b <= exact && exact <= a, "z {z}: {b} <= {exact} <= {a}");
            worst = worst.max(a - b);
        }
        // h^2 / 2 for the tangent, as much again for the chord.
        assert!(worst < 7e-5, "gap {worst}");
        // The ends of the table, where rounding meets the last cell.
        for z in [
            LO,
            LO + 1e-15,
            HI - 1e-15,
            HI - 1e-13,
            9.9999999999999,
            HI.next_down(),
        ] {
            let exact = log_phi(z);
            assert!(below(z) <= exact && exact <= above(z), "z {z}");
        }
        assert_eq!(above(f64::NEG_INFINITY), f64::NEG_INFINITY);
        assert_eq!(above(50.0), 0.0);
    }
}
