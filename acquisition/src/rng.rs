//! A small seeded pseudo-random generator (PCG32, O'Neill's `pcg32_random_r`), so exploration
//! is reproducible from a seed without a heavy dependency.

/// PCG32: 64-bit state, 32-bit output, period 2^64.
#[derive(Debug, Clone)]
pub struct Pcg32 {
    state: u64,
    inc: u64,
}

impl Pcg32 {
    /// A generator from a seed (stream 0x5851f42d4c957f2d, PCG's default increment).
    pub fn new(seed: u64) -> Self {
        let mut rng = Self {
            state: 0,
            inc: (0xda3e_39cb_94b9_5bdb_u64 << 1) | 1,
        };
        rng.next_u32();
        rng.state = rng.state.wrapping_add(seed);
        rng.next_u32();
        rng
    }

    /// The generator's whole state (state, increment), to continue it elsewhere.
    pub fn to_parts(&self) -> (u64, u64) {
        (self.state, self.inc)
    }

    /// A generator that continues from [`Self::to_parts`]; None for an even increment
    /// (not a PCG stream).
    pub fn from_parts(state: u64, inc: u64) -> Option<Self> {
        (inc % 2 == 1).then_some(Self { state, inc })
    }

    /// The next 32 random bits.
    pub fn next_u32(&mut self) -> u32 {
        let old = self.state;
        self.state = old
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(self.inc);
        let xorshifted = (((old >> 18) ^ old) >> 27) as u32;
        let rot = (old >> 59) as u32;
        xorshifted.rotate_right(rot)
    }

    /// Uniform in [0, 1), 53 bits.
    pub fn next_f64(&mut self) -> f64 {
        let hi = (self.next_u32() as u64) << 21;
        let lo = (self.next_u32() >> 11) as u64;
        (hi | lo) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in 0..n (n > 0; 0 for n = 0), without modulo bias.
    pub fn below(&mut self, n: usize) -> usize {
        if n <= 1 {
            return 0;
        }
        let n64 = n as u64;
        let zone = u64::MAX - (u64::MAX % n64);
        loop {
            let v = ((self.next_u32() as u64) << 32) | self.next_u32() as u64;
            if v < zone {
                return (v % n64) as usize;
            }
        }
    }
}
