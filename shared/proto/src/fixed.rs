//! Exact sums of trait values. A coalition's aggregate is a sum over its members; summed in
//! floating point it would depend on the order robots joined, so a value a robot predicts
//! for a move could differ in its last bit from the board after the move, and the
//! centralized solvers (which multiply counts by species values) could disagree with the
//! robots (which add members one by one). Instead every value is taken on a grid of 2^-64
//! and summed in i128: exact, order-free, and the same whether a coalition is built robot by
//! robot or as count x value. The grid is exact for every f64 of at least 2^-11 (and for
//! all of the paper's data); smaller values enter rounded to a multiple of 2^-64 (5.4e-20).

use serde::{Deserialize, Serialize};
use std::ops::{Add, AddAssign, Sub, SubAssign};

/// 2^64: one unit of a trait value is this many grid steps.
const SCALE: f64 = 18_446_744_073_709_551_616.0;

/// The largest trait aggregate a scenario may reach (see `scenario`): far inside i128's
/// range on this grid (1e15 x 2^64 is about 1.8e34; i128 holds 1.7e38), so no sum the
/// validated inputs can form overflows.
pub const MAX_AGGREGATE: f64 = 1e15;

/// A trait value or sum of them, in grid steps.
#[derive(
    Debug, Clone, Copy, Default, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize,
)]
pub struct Fixed(pub i128);

impl Fixed {
    /// Zero.
    pub const ZERO: Fixed = Fixed(0);

    /// The grid point nearest `v` (finite and >= 0; validation guarantees both). Out of
    /// range saturates rather than wraps, and NaN maps to 0.
    #[inline]
    pub fn from_f64(v: f64) -> Fixed {
        debug_assert!(v.is_finite() && v >= 0.0, "trait value {v}");
        Fixed((v * SCALE).round() as i128)
    }

    /// The sum as the nearest f64 (one rounding, of the exact sum).
    #[inline]
    pub fn to_f64(self) -> f64 {
        nearest_f64(self.0) * (1.0 / SCALE)
    }

    /// `n` times this value, exactly.
    #[inline]
    pub fn times(self, n: u64) -> Fixed {
        Fixed(self.0.saturating_mul(n as i128))
    }
}

impl Add for Fixed {
    type Output = Fixed;
    #[inline]
    fn add(self, o: Fixed) -> Fixed {
        Fixed(self.0.saturating_add(o.0))
    }
}

impl Sub for Fixed {
    type Output = Fixed;
    #[inline]
    fn sub(self, o: Fixed) -> Fixed {
        Fixed(self.0.saturating_sub(o.0))
    }
}

impl AddAssign for Fixed {
    #[inline]
    fn add_assign(&mut self, o: Fixed) {
        *self = *self + o;
    }
}

impl SubAssign for Fixed {
    #[inline]
    fn sub_assign(&mut self, o: Fixed) {
        *self = *self - o;
    }
}

/// Grid values of a list of trait values.
pub fn fixed_all(values: &[f64]) -> Vec<Fixed> {
    values.iter().map(|&v| Fixed::from_f64(v)).collect()
}

/// `x as f64` (the nearest, ties to even), without the runtime's i128 conversion, which
/// took 3.5% of a 64-trait search: the top 63 bits of |x| with a sticky bit for the rest
/// round exactly as x does (the rounding point is 10 bits above the sticky one), and the
/// power-of-two scaling back is exact.
#[inline]
fn nearest_f64(x: i128) -> f64 {
    if let Ok(small) = i64::try_from(x) {
        return small as f64;
    }
    let n = x.unsigned_abs();
    let shift = 65 - n.leading_zeros(); // n >> shift has 63 bits
    let sticky = u64::from(n & ((1u128 << shift) - 1) != 0);
    let top = ((n >> shift) as u64 | sticky) as i64 as f64;
    let v = top * f64::from_bits(((1023 + shift) as u64) << 52);
    if x < 0 { -v } else { v }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_conversion_is_the_runtimes_bit_for_bit() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand::rngs::StdRng::seed_from_u64(128);
        let mut edges = vec![0, 1, -1, i128::MAX, i128::MIN, i128::MIN + 1];
        for b in 52..127 {
            for d in [-1i128, 0, 1] {
                // Around powers of two, and halfway cases between f64 neighbours.
                edges.push((1i128 << b) + d);
                edges.push(-((1i128 << b) + d));
                edges.push((1i128 << b) + (1i128 << (b - 53)) + d);
                edges.push((3i128 << (b - 1)) + (1i128 << (b - 53)) + d);
            }
        }
        let random = (0..200_000).map(|_| {
            let bits = rng.random_range(0..128);
            rng.random::<i128>() >> bits
        });
        for x in edges.into_iter().chain(random) {
            assert_eq!(nearest_f64(x).to_bits(), (x as f64).to_bits(), "{x}");
        }
    }

    #[test]
    fn sums_are_exact_and_order_free() {
        // 0.1 + 0.2 + 0.3 in f64 depends on the order; on the grid it does not.
        let v = [0.1, 0.2, 0.3, 4.438_716_2, 1e-7];
        let forward = v.iter().fold(Fixed::ZERO, |a, &x| a + Fixed::from_f64(x));
        let backward = v
            .iter()
            .rev()
            .fold(Fixed::ZERO, |a, &x| a + Fixed::from_f64(x));
        assert_eq!(forward, backward);
        assert_ne!((0.1 + 0.2) + 0.3, 0.1 + (0.2 + 0.3));
        // Adding and removing returns exactly to where it was: an emptied coalition is 0.
        let mut s = Fixed::ZERO;
        for &x in &v {
            s += Fixed::from_f64(x);
        }
        for &x in &v {
            s -= Fixed::from_f64(x);
        }
        assert_eq!(s, Fixed::ZERO);
    }

    #[test]
    fn counts_times_values_equal_repeated_sums() {
        let x = Fixed::from_f64(4.438_716_2);
        let repeated = (0..6).fold(Fixed::ZERO, |a, _| a + x);
        assert_eq!(repeated, x.times(6));
        assert_eq!(x.times(6).to_f64(), 6.0 * 4.438_716_2);
    }

    #[test]
    fn values_of_at_least_2_to_the_minus_11_are_exact() {
        for v in [2f64.powi(-11), 0.001_057_064_033_746_613, 0.5, 3.0, 1e15] {
            assert_eq!(Fixed::from_f64(v).to_f64(), v);
        }
        // Below, the nearest grid point.
        let tiny = 1e-25;
        assert_eq!(Fixed::from_f64(tiny), Fixed::ZERO);
    }
}
