//! Up-sets of the lattice as staircases. An up-set U (if x is in it, so is every y >= x) is
//! given by its height function over the plane: h(p) = the least height of a point of U
//! above plane point p (`Staircase::inf` if none), which never grows as p grows.
//!
//! For a task and a threshold t, F(t) = the coalitions whose log-success is at least t, and
//! its up-closure F(t)^ are the coalitions that *contain* one of them: an allocation can
//! always give a task a minimal coalition of F(t) below the one it has and leave the rest
//! of those robots unassigned, so only the minimal coalitions (the staircase's corners)
//! matter. Robots left for tasks k.. that can meet t for each: W_k = F_k(t)^ + W_{k+1}, a
//! Minkowski sum of up-sets, in heights a min-plus convolution:
//! h_k(p) = min over corners a of F_k, a <= p, of a_height + h_{k+1}(p - a).

use super::table::Geometry;

/// Heights are small integers (at most 10001): i16 keeps a row's min-plus in SIMD lanes.
pub type Height = i16;

/// A task's coalitions that meet a threshold, as a staircase.
pub struct Staircase {
    /// The height function of F(t)^ over the plane.
    pub closure: Vec<Height>,
    /// The minimal coalitions: (plane index, height), in plane order.
    pub corners: Vec<(u32, Height)>,
    /// What a min-plus convolution with these corners costs (lattice points it visits).
    pub work: f64,
    /// Its pairs of a corner and a row the corner reaches (rows at or above the corner in
    /// every plane dimension but the first): one kernel call each.
    pub pairs: f64,
}

/// The height meaning "no such point".
pub fn inf(geometry: &Geometry) -> Height {
    geometry.height as Height
}

impl Staircase {
    /// The staircase of the coalitions whose value in `column_values` (one task's table) is
    /// at least `t`.
    pub fn new(geometry: &Geometry, values: &[f64], t: f64) -> Staircase {
        let (h, n) = (geometry.height, geometry.plane_size);
        let inf = inf(geometry);
        // The first height meeting t in each column (not necessarily all above it: a
        // covered task can lose from a robot that adds more variance than mean).
        let first: Vec<Height> = values
            .chunks_exact(h)
            .map(|col| col.iter().position(|&v| v >= t).unwrap_or(h) as Height)
            .collect();
        let mut closure = first.clone();
        let mut corners = Vec::new();
        let (mut work, mut pairs) = (0.0, 0.0);
        let mut digits = vec![0usize; geometry.radix.len()];
        for q in 0..n {
            let mut below = inf;
            for (&digit, &stride) in digits.iter().zip(&geometry.strides) {
                if digit > 0 {
                    below = below.min(closure[q - stride]);
                }
            }
            let own = first[q];
            if own < below {
                corners.push((q as u32, own));
                work += box_size(geometry, &digits);
                pairs += rows_above(geometry, &digits);
            }
            closure[q] = own.min(below);
            advance(&mut digits, &geometry.radix);
        }
        Staircase {
            closure,
            corners,
            work,
            pairs,
        }
    }
}

/// Plane points at or above `digits`: what one corner's shift visits.
fn box_size(geometry: &Geometry, digits: &[usize]) -> f64 {
    digits
        .iter()
        .zip(&geometry.radix)
        .map(|(&d, &r)| (r - d) as f64)
        .product()
}

/// Rows of the plane (points along its first dimension) at or above `digits` in the others.
fn rows_above(geometry: &Geometry, digits: &[usize]) -> f64 {
    digits
        .iter()
        .zip(&geometry.radix)
        .skip(1)
        .map(|(&d, &r)| (r - d) as f64)
        .product()
}

/// The next plane point's digits (odometer, the first digit fastest).
#[inline]
pub fn advance(digits: &mut [usize], radix: &[usize]) {
    for (d, &r) in digits.iter_mut().zip(radix) {
        *d += 1;
        if *d < r {
            return;
        }
        *d = 0;
    }
}
