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

/// A corner seen from the rows above it: its bucket (its other digits, as a point of the
/// other dimensions' lattice), its first digit and its height, sorted by bucket
/// (`start[b]..start[b + 1]` in `items` for the b-th bucket). Buckets next to each other
/// along the second dimension are next to each other in `items`, so a row reads a run of
/// them as one slice, never visiting an empty one.
struct Buckets {
    start: Vec<usize>,
    items: Vec<(u32, u16, Height)>,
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
        let mut items = vec![(0u32, 0u16, 0 as Height); corners.len()];
        for &(q, h) in corners {
            let b = q as usize / r0;
            items[fill[b]] = (b as u32, (q as usize % r0) as u16, h);
            fill[b] += 1;
        }
        Buckets {
            start: count,
            items,
        }
    }

    /// The corners of buckets `from..to`.
    fn span(&self, from: usize, to: usize) -> &[(u32, u16, Height)] {
        &self.items[self.start[from]..self.start[to]]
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
///
/// A row p reads every bucket b <= p (in the other dimensions): along the second dimension
/// those are one run of buckets, so only the dimensions after it are stepped through, and
/// the bucket's index moves with its digits (the work per row is the corners it reads plus
/// one step per run: on 6 species, stepping every bucket one by one, most of them empty,
/// was 90% of exact's time).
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
    // The digits after the second dimension's, stepped through; the second's are a run.
    let outer = 1.min(rest_radix.len());
    let mut b = vec![0usize; rest_radix.len() - outer];
    let mut sources: Vec<Source> = Vec::new();
    for (k, row) in out.chunks_mut(r0).enumerate() {
        sources.clear();
        b.iter_mut().for_each(|d| *d = 0);
        let at = first + k;
        let run = p.first().map_or(1, |&p0| p0 + 1);
        let mut base = 0;
        loop {
            let corners = buckets.span(base, base + run);
            sources.extend(corners.iter().map(|&(bucket, c0, h)| {
                let input = (at - bucket as usize) * r0;
                (input, c0, h)
            }));
            if !step_below(&mut b, &p[outer..], &rest_strides[outer..], &mut base) {
                break;
            }
        }
        kernel(row, h_in, &sources, inf(g));
        super::staircase::advance(&mut p, rest_radix);
    }
}

/// The next point b <= p (odometer), `index` following b's digits by their strides; false
/// after the last.
#[inline]
fn step_below(b: &mut [usize], p: &[usize], strides: &[usize], index: &mut usize) -> bool {
    for ((d, &top), &stride) in b.iter_mut().zip(p).zip(strides) {
        if *d < top {
            *d += 1;
            *index += stride;
            return true;
        }
        *index -= *d * stride;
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

/// Set (to anything) to run the portable kernel on any processor: to compare the two,
/// or to time the portable one where AVX-512 is there.
pub const PORTABLE_ENV: &str = "RATA_PORTABLE_KERNELS";

/// Whether this process runs the AVX-512 kernel: the processor has AVX-512 BW and
/// `PORTABLE_ENV` is not set (read once).
pub fn uses_avx512() -> bool {
    static USE: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *USE.get_or_init(|| {
        #[cfg(target_arch = "x86_64")]
        let has = std::arch::is_x86_feature_detected!("avx512bw");
        #[cfg(not(target_arch = "x86_64"))]
        let has = false;
        has && std::env::var_os(PORTABLE_ENV).is_none()
    })
}

/// Whether every read of every source lies inside `h_in`: source (s, c0, h) reads
/// h_in[s..s + n - c0] for a row of n, which needs c0 <= n and s + n - c0 <= h_in.len().
/// The AVX-512 kernel's unchecked loads rely on it, so it is asserted before each row
/// (once per row, outside the loop over sources' lanes).
fn reads_in_bounds(n: usize, h_in: &[Height], sources: &[Source]) -> bool {
    sources
        .iter()
        .all(|&(s, c0, _)| (c0 as usize) <= n && s + n - c0 as usize <= h_in.len())
}

/// row[j] = min over sources (s, c0, h), j >= c0, of h + h_in[s + j - c0], capped at inf.
fn kernel(row: &mut [Height], h_in: &[Height], sources: &[Source], inf: Height) {
    #[cfg(target_arch = "x86_64")]
    if row.len() <= 64 && uses_avx512() {
        assert!(reads_in_bounds(row.len(), h_in, sources));
        // SAFETY: the processor has AVX-512 BW (checked by `uses_avx512`), and every
        // source's reads lie inside h_in (asserted just above).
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
    ///
    /// # Safety
    /// The processor has AVX-512 F and BW, `row.len() <= 64`, and every source (s, c0, _)
    /// has c0 <= row.len() and s + row.len() - c0 <= h_in.len().
    #[target_feature(enable = "avx512f,avx512bw")]
    pub unsafe fn kernel_avx512(
        row: &mut [Height],
        h_in: &[Height],
        sources: &[Source],
        inf: Height,
    ) {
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
            // SAFETY: every lane the masks keep reads h_in[s..s + n - c0], inside h_in (the
            // caller's promise).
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

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    /// Random rows, inputs and sources within bounds, heights near the cap (saturation).
    fn case(rng: &mut rand::rngs::StdRng) -> (usize, Vec<Height>, Vec<Source>, Height) {
        let n = rng.random_range(1..=64);
        let inf: Height = rng.random_range(1..=i16::MAX);
        let len = n * rng.random_range(1..=8);
        let h_in: Vec<Height> = (0..len).map(|_| rng.random_range(0..=inf)).collect();
        let sources = (0..rng.random_range(0..40))
            .map(|_| {
                let c0 = rng.random_range(0..n) as u16;
                let s = rng.random_range(0..=len - n);
                (s, c0, rng.random_range(0..=inf))
            })
            .collect();
        (n, h_in, sources, inf)
    }

    #[test]
    fn the_avx512_kernel_equals_the_portable_one_where_the_processor_has_it() {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx512bw") {
            let mut rng = rand::rngs::StdRng::seed_from_u64(7);
            for k in 0..20_000 {
                let (n, h_in, sources, inf) = case(&mut rng);
                assert!(reads_in_bounds(n, &h_in, &sources));
                let (mut fast, mut slow) = (vec![0; n], vec![0; n]);
                // SAFETY: AVX-512 BW checked above; the sources are in bounds.
                unsafe { simd::kernel_avx512(&mut fast, &h_in, &sources, inf) };
                kernel_any(&mut slow, &h_in, &sources, inf);
                assert_eq!(fast, slow, "case {k}: n {n}, inf {inf}, {sources:?}");
            }
            eprintln!("compared the AVX-512 and portable kernels on 20000 random rows");
            return;
        }
        eprintln!("this processor has no AVX-512 BW: only the portable kernel runs here");
    }

    /// h_out(p) = min over corners a <= p of a_height + h_in(p - a), capped at inf, point
    /// by point.
    fn min_plus_by_definition(
        g: &Geometry,
        corners: &[(u32, Height)],
        h_in: &[Height],
    ) -> Vec<Height> {
        let dims = g.radix.len();
        let (mut pd, mut ad) = (vec![0; dims], vec![0; dims]);
        (0..g.plane_size)
            .map(|p| {
                g.decode(p, &mut pd);
                let mut best = inf(g);
                for &(a, h) in corners {
                    g.decode(a as usize, &mut ad);
                    if ad.iter().zip(&pd).all(|(a, p)| a <= p) {
                        let v = h_in[p - a as usize].saturating_add(h).min(inf(g));
                        best = best.min(v);
                    }
                }
                best
            })
            .collect()
    }

    #[test]
    fn min_plus_equals_its_definition_on_planes_of_one_to_five_dimensions() {
        let mut rng = rand::rngs::StdRng::seed_from_u64(11);
        for k in 0..300 {
            let species = rng.random_range(2..=6);
            let counts: Vec<u32> = (0..species).map(|_| rng.random_range(1..=6)).collect();
            let g = Geometry::new(&counts, usize::MAX).unwrap();
            let cap = inf(&g);
            let h_in: Vec<Height> = (0..g.plane_size)
                .map(|_| rng.random_range(0..=cap))
                .collect();
            let corners: Vec<(u32, Height)> = (0..rng.random_range(0..30))
                .map(|_| {
                    let q = rng.random_range(0..g.plane_size) as u32;
                    (q, rng.random_range(0..=cap))
                })
                .collect();
            let want = min_plus_by_definition(&g, &corners, &h_in);
            for threads in [1, 2] {
                let got = min_plus(&g, &corners, &h_in, threads);
                assert_eq!(got, want, "case {k}: counts {counts:?}, {threads} threads");
            }
        }
    }

    #[test]
    fn a_source_reading_past_the_input_is_caught() {
        let h_in = vec![0; 10];
        assert!(reads_in_bounds(4, &h_in, &[(6, 0, 1), (0, 3, 1)]));
        assert!(!reads_in_bounds(4, &h_in, &[(7, 0, 1)]));
        assert!(!reads_in_bounds(4, &h_in, &[(0, 5, 1)]));
    }
}
