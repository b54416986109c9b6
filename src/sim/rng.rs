//! Counter-based randomness: every random number is a pure function of
//! (seed, factory, episode, step, stream, item), computed with 32-bit wrapping integer
//! operations only, so `shaders/rng.wgsl` reproduces it bit for bit and no RNG state has
//! to be stored, advanced or synchronised between threads.

/// Chris Wellons' `lowbias32` finaliser: a bijection on u32 with low avalanche bias.
#[inline]
pub fn mix32(mut x: u32) -> u32 {
    x ^= x >> 16;
    x = x.wrapping_mul(0x7feb_352d);
    x ^= x >> 15;
    x = x.wrapping_mul(0x846c_a68b);
    x ^= x >> 16;
    x
}

/// Where a draw comes from. Two draws with different keys are independent.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RngKey {
    pub seed: u32,
    pub factory: u32,
    pub episode: u32,
    pub step: u32,
    pub stream: u32,
    pub item: u32,
}

/// The hash of a key. Absorbing one word at a time (rather than xor-ing them together)
/// keeps permutations of the words apart.
#[inline]
pub fn draw(k: RngKey) -> u32 {
    let mut h = 0x9e37_79b9u32;
    for w in [k.seed, k.factory, k.episode, k.step, k.stream, k.item] {
        h = mix32(h ^ w).wrapping_add(0x632b_e5ab);
    }
    mix32(h)
}

/// A draw in `0..n` (n > 0). The modulo bias is below n / 2³², irrelevant for the small
/// ranges used here, and plain `%` is what WGSL does the same way.
#[inline]
pub fn below(k: RngKey, n: u32) -> u32 {
    draw(k) % n.max(1)
}

/// A draw in `lo..=hi` for integers.
#[inline]
pub fn range_i32(k: RngKey, lo: i32, hi: i32) -> i32 {
    let span = (hi - lo) as u32 + 1;
    lo + below(k, span) as i32
}

/// Probability `p` as the integer threshold that `draw(k) < threshold` compares with.
pub fn probability_threshold(p: f64) -> u32 {
    (p.clamp(0.0, 1.0) * 4_294_967_295.0).round() as u32
}

/// A small sequential generator for host-side work that is not part of the simulated
/// state (layout generation, proptest helpers): still counter-based, so it is reproducible.
#[derive(Clone, Debug)]
pub struct Sequence {
    key: RngKey,
}

impl Sequence {
    pub fn new(seed: u32, stream: u32) -> Self {
        Self { key: RngKey { seed, factory: 0, episode: 0, step: 0, stream, item: 0 } }
    }
    pub fn next_u32(&mut self) -> u32 {
        self.key.item = self.key.item.wrapping_add(1);
        draw(self.key)
    }
    pub fn range_i32(&mut self, lo: i32, hi: i32) -> i32 {
        lo + (self.next_u32() % ((hi - lo) as u32 + 1)) as i32
    }
    pub fn unit_f64(&mut self) -> f64 {
        self.next_u32() as f64 / 4_294_967_296.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn key(item: u32) -> RngKey {
        RngKey { seed: 7, factory: 3, episode: 1, step: 42, stream: 5, item }
    }

    #[test]
    fn draw_is_a_pure_function_of_the_key() {
        assert_eq!(draw(key(9)), draw(key(9)));
        assert_ne!(draw(key(9)), draw(key(10)));
        let swapped = RngKey { factory: 42, step: 3, ..key(9) };
        assert_ne!(draw(key(9)), draw(swapped), "swapping two words must change the draw");
    }

    #[test]
    fn draws_are_roughly_uniform() {
        let mut buckets = [0u32; 16];
        for i in 0..160_000 {
            buckets[(draw(key(i)) >> 28) as usize] += 1;
        }
        for (b, &count) in buckets.iter().enumerate() {
            assert!((9_000..11_000).contains(&count), "bucket {b} has {count} of 160000");
        }
    }
}
