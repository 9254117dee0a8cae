//! The min-plus convolution of a staircase's corners with a height function: the heights
//! of F^ + W, h_out(p) = min over corners a <= p of a_height + h_in(p - a).
//!
//! Output-stationary: each row of the plane (its first dimension) is computed whole, from
//! every corner whose other digits lie at or below the row's, with the row held in
//! registers. (Corner by corner, each row would be loaded and stored once per corner; a
//! masked store followed by a load of the same row cannot be forwarded, and that stall
//! was most of the time.) Rows are short (26 heights at 100 robots, 51 at 200), so the
//! AVX-512 kernel covers up to 64 in two registers with masks, and no scalar tail.

use super::staircase::{Height, inf};
use super::table::Geometry;

/// A corner seen from the rows above it: its first digit and its height, grouped by its
/// other digits (`start[b]..start[b + 1]` in `items` for the b-th point of the other
/// dimensions' lattice).
struct Buckets {
    start: Vec<usize>,
    items: Vec<(u16, Height)>,
}

impl Buckets {
    fn new(g: &Geometry, corners: &[(u32, Height)]) -> Buckets {
        let r0 = g.radix.first().copied().unwrap_or(1);
        let rest = g.plane_size / r0;
        let mut count = vec![0usize; rest + 1];
        for &(q, _) in corners {
            count[q as usize / r0 + 1] += 1;
        }
        for b in 0..rest {
            count[b + 1] += count[b];
        }
        let mut fill = count.clone();
        let mut items = vec![(0u16, 0 as Height); corners.len()];
        for &(q, h) in corners {
            let b = q as usize / r0;
            items[fill[b]] = ((q as usize % r0) as u16, h);
            fill[b] += 1;
        }
        Buckets {
            start: count,
            items,
        }
    }

    fn of(&self, b: usize) -> &[(u16, Height)] {
        &self.items[self.start[b]..self.start[b + 1]]
    }
}

/// One contribution to a row: the input row it reads (its start in h_in), the corner's
/// first digit (the shift along the row) and its height.
type Source = (usize, u16, Height);

/// h_out = min over corners a <= p of a_height + h_in(p - a) (capped at INF), on
/// `threads` threads, each a run of rows.
pub fn min_plus(
    g: &Geometry,
    corners: &[(u32, Height)],
    h_in: &[Height],
    threads: usize,
) -> Vec<Height> {
    let mut out = vec![inf(g); g.plane_size];
    let r0 = g.radix.first().copied().unwrap_or(1);
    let rows = g.plane_size / r0;
    let buckets = Buckets::new(g, corners);
    // A thread costs tens of microseconds: worth it only for a large convolution.
    let work = corners.len() * rows;
    if threads < 2 || work < 1 << 16 {
        rows_of(g, &buckets, h_in, &mut out, 0);
        return out;
    }
    let per = rows.div_ceil(threads);
    std::thread::scope(|scope| {
        for (k, block) in out.chunks_mut(per * r0).enumerate() {
            let buckets = &buckets;
            scope.spawn(move || rows_of(g, buckets, h_in, block, k * per));
        }
    });
    out
}

/// Rows `first..` of the output, into `out`.
fn rows_of(g: &Geometry, buckets: &Buckets, h_in: &[Height], out: &mut [Height], first: usize) {
    let r0 = g.radix.first().copied().unwrap_or(1);
    let rest_radix = g.radix.get(1..).unwrap_or(&[]);
    let rest_strides: Vec<usize> = g
        .strides
        .get(1..)
        .unwrap_or(&[])
        .iter()
        .map(|s| s / r0)
        .collect();
    let mut p = vec![0usize; rest_radix.len()];
    decode(first, rest_radix, &mut p);
    let mut b = vec![0usize; rest_radix.len()];
    let mut sources: Vec<Source> = Vec::new();
    for (k, row) in out.chunks_mut(r0).enumerate() {
        // Every bucket b <= p, and the input row p - b it reads.
        sources.clear();
        b.iter_mut().for_each(|d| *d = 0);
        let at = first + k;
        loop {
            let bucket: usize = b.iter().zip(&rest_strides).map(|(d, s)| d * s).sum();
            let input = (at - bucket) * r0;
            sources.extend(buckets.of(bucket).iter().map(|&(c0, h)| (input, c0, h)));
            if !step_below(&mut b, &p) {
                break;
            }
        }
        kernel(row, h_in, &sources, inf(g));
        super::staircase::advance(&mut p, rest_radix);
    }
}

/// The next point b <= p (odometer); false after the last.
#[inline]
fn step_below(b: &mut [usize], p: &[usize]) -> bool {
    for (d, &top) in b.iter_mut().zip(p) {
        if *d < top {
            *d += 1;
            return true;
        }
        *d = 0;
    }
    false
}

fn decode(mut i: usize, radix: &[usize], digits: &mut [usize]) {
    for (d, &r) in digits.iter_mut().zip(radix) {
        *d = i % r;
        i /= r;
    }
}

/// row[j] = min over sources (s, c0, h), j >= c0, of h + h_in[s + j - c0], capped at inf.
fn kernel(row: &mut [Height], h_in: &[Height], sources: &[Source], inf: Height) {
    #[cfg(target_arch = "x86_64")]
    if row.len() <= 64 && std::arch::is_x86_feature_detected!("avx512bw") {
        // SAFETY: the processor has AVX-512 BW (checked just above).
        return unsafe { simd::kernel_avx512(row, h_in, sources, inf) };
    }
    kernel_any(row, h_in, sources, inf)
}

fn kernel_any(row: &mut [Height], h_in: &[Height], sources: &[Source], inf: Height) {
    let n = row.len();
    row.fill(inf);
    for &(s, c0, h) in sources {
        let c0 = c0 as usize;
        for (o, &i) in row[c0..].iter_mut().zip(&h_in[s..s + n - c0]) {
            *o = (*o).min(i.saturating_add(h).min(inf));
        }
    }
}

#[cfg(target_arch = "x86_64")]
mod simd {
    use super::{Height, Source};
    use std::arch::x86_64::*;

    /// Rows of up to 64 heights, held in two registers across every source.
    #[target_feature(enable = "avx512f,avx512bw")]
    pub fn kernel_avx512(row: &mut [Height], h_in: &[Height], sources: &[Source], inf: Height) {
        let n = row.len();
        let lanes = |k: usize| -> u32 { if k >= 32 { u32::MAX } else { (1u32 << k) - 1 } };
        let (full0, full1) = (lanes(n), lanes(n.saturating_sub(32)));
        let infv = _mm512_set1_epi16(inf);
        let (mut acc0, mut acc1) = (infv, infv);
        let base = h_in.as_ptr();
        for &(s, c0, h) in sources {
            let c0 = c0 as usize;
            let add = _mm512_set1_epi16(h);
            // Lane j reads h_in[s + j - c0], for c0 <= j < n: lanes below c0 are masked off
            // (a masked-off lane is never read, so its address may lie outside h_in).
            let m0 = full0 & !lanes(c0);
            let m1 = full1 & !lanes(c0.saturating_sub(32));
            let from = base.wrapping_add(s).wrapping_sub(c0);
            // SAFETY: every lane the masks keep reads h_in[s..s + n - c0], inside h_in.
            unsafe {
                let v0 = _mm512_maskz_loadu_epi16(m0, from);
                acc0 = _mm512_mask_min_epi16(acc0, m0, acc0, _mm512_adds_epi16(v0, add));
                if m1 != 0 {
                    let v1 = _mm512_maskz_loadu_epi16(m1, from.wrapping_add(32));
                    acc1 = _mm512_mask_min_epi16(acc1, m1, acc1, _mm512_adds_epi16(v1, add));
                }
            }
        }
        acc0 = _mm512_min_epi16(acc0, infv);
        acc1 = _mm512_min_epi16(acc1, infv);
        // SAFETY: the masks keep the stores inside `row`.
        unsafe {
            _mm512_mask_storeu_epi16(row.as_mut_ptr(), full0, acc0);
            if full1 != 0 {
                _mm512_mask_storeu_epi16(row.as_mut_ptr().wrapping_add(32), full1, acc1);
            }
        }
    }
}
