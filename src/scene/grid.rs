//! Seeded sphere grids. SplitMix64 is written out here (a dozen lines) rather than taken from a
//! crate because the packing must stay bit-identical across crate versions: it is the input that
//! YADE and LIGGGHTS later read, and stored references depend on it.

use super::format::GridSpec;

/// Steele, Lea & Flood's SplitMix64: a 64-bit state, full period, good equidistribution.
#[derive(Debug, Clone)]
pub struct SplitMix64(u64);

impl SplitMix64 {
    pub fn new(seed: u64) -> Self {
        SplitMix64(seed)
    }
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1) with 53 random bits.
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
}

/// The jitter's stream is its own (the seed mixed with a constant, the first 64 bits of √2's
/// fraction), so that a grid's radii are the same with and without jitter.
const JITTER_STREAM: u64 = 0x6A09_E667_F3BC_C908;

/// The largest offset per axis of a jittered grid's centres: two neighbours, each moved by at
/// most `a` along every axis, come at most 2·√3·a closer, which the gap spacing − 2·r_max
/// covers.
pub fn jitter_amplitude(g: &GridSpec) -> f64 {
    g.jitter * (g.spacing - 2.0 * g.radius_max) / (2.0 * 3f64.sqrt())
}

/// Centres and radii of a grid, x fastest, then y, then z.
pub fn generate(g: &GridSpec) -> Vec<([f64; 3], f64)> {
    let mut rng = SplitMix64::new(g.seed);
    let mut shake = SplitMix64::new(g.seed ^ JITTER_STREAM);
    let a = if g.jitter > 0.0 {
        jitter_amplitude(g)
    } else {
        0.0
    };
    let mut out = Vec::with_capacity(g.counts.iter().product());
    for k in 0..g.counts[2] {
        for j in 0..g.counts[1] {
            for i in 0..g.counts[0] {
                let mut p = [
                    g.origin[0] + i as f64 * g.spacing,
                    g.origin[1] + j as f64 * g.spacing,
                    g.origin[2] + k as f64 * g.spacing,
                ];
                let r = g.radius_min + (g.radius_max - g.radius_min) * rng.next_f64();
                if a > 0.0 {
                    for c in &mut p {
                        *c += a * (2.0 * shake.next_f64() - 1.0);
                    }
                }
                out.push((p, r));
            }
        }
    }
    out
}
