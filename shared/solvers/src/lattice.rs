//! The lattice of robot-count vectors 0 <= x <= counts, indexed in mixed radix so that
//! idx(r - x) = idx(r) - idx(x): the dynamic program never builds difference vectors.

/// The lattice 0 <= x <= counts, in mixed radix.
pub struct Lattice {
    /// The upper corner: robots per species.
    pub counts: Vec<u32>,
    /// The index step of one robot of each species.
    pub strides: Vec<usize>,
    /// Points in the lattice.
    pub size: usize,
}

impl Lattice {
    /// None when the lattice has more than `max_size` points.
    pub fn new(counts: &[u32], max_size: usize) -> Option<Self> {
        let mut strides = Vec::with_capacity(counts.len());
        let mut size: usize = 1;
        for &c in counts {
            strides.push(size);
            size = size
                .checked_mul(c as usize + 1)
                .filter(|&n| n <= max_size)?;
        }
        Some(Lattice {
            counts: counts.to_vec(),
            strides,
            size,
        })
    }

    /// The index of `x`.
    pub fn index(&self, x: &[u32]) -> usize {
        x.iter()
            .zip(&self.strides)
            .map(|(&v, &s)| v as usize * s)
            .sum()
    }

    /// The vector at index `idx`, into `out`.
    pub fn decode(&self, mut idx: usize, out: &mut [u32]) {
        for (k, &c) in self.counts.iter().enumerate() {
            let radix = c as usize + 1;
            out[k] = (idx % radix) as u32;
            idx /= radix;
        }
    }

    /// Visits the index of every x <= r (componentwise), x = 0 first, in index order.
    #[inline]
    pub fn for_each_below(&self, r: &[u32], digits: &mut [u32], mut visit: impl FnMut(usize)) {
        digits.iter_mut().for_each(|d| *d = 0);
        let mut idx = 0usize;
        loop {
            visit(idx);
            let mut k = 0;
            loop {
                if k == r.len() {
                    return;
                }
                if digits[k] < r[k] {
                    digits[k] += 1;
                    idx += self.strides[k];
                    break;
                }
                idx -= digits[k] as usize * self.strides[k];
                digits[k] = 0;
                k += 1;
            }
        }
    }

    /// Points x <= r summed over every r in the lattice: prod_s (c_s+1)(c_s+2)/2.
    pub fn pairs(&self) -> f64 {
        self.counts
            .iter()
            .map(|&c| (c as f64 + 1.0) * (c as f64 + 2.0) / 2.0)
            .product()
    }
}
