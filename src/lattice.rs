//! Particle lattices for verification: regular, jittered and random sets, with a small
//! deterministic generator so that every case is reproducible bit for bit.

/// SplitMix64 (Steele, Lea & Flood 2014): tiny, fast, reproducible.
#[derive(Clone, Debug)]
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Rng(seed ^ 0x9E37_79B9_7F4A_7C15)
    }

    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in [a, b).
    pub fn range(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.uniform()
    }

    pub fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n as u64) as usize
    }
}

/// A regular lattice of `n[a]` nodes per dimension, spacing `dx`, the first node at
/// `origin + dx/2` (cell-centred, as DualSPHysics and PySPH fill a block).
pub fn regular<const D: usize>(origin: [f64; D], n: [usize; D], dx: f64) -> Vec<[f64; D]> {
    let total: usize = n.iter().product();
    (0..total)
        .map(|mut k| {
            std::array::from_fn(|a| {
                let i = k % n[a];
                k /= n[a];
                origin[a] + (i as f64 + 0.5) * dx
            })
        })
        .collect()
}

/// Displace every position by an independent uniform offset in `[−amp, amp]^D`.
pub fn jitter<const D: usize>(positions: &mut [[f64; D]], amp: f64, rng: &mut Rng) {
    for x in positions.iter_mut() {
        for v in x.iter_mut() {
            *v += rng.range(-amp, amp);
        }
    }
}
