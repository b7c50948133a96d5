//! A small seeded pseudo-random generator (PCG32, O'Neill's `pcg32_random_r`), so exploration
//! is reproducible from a seed without a heavy dependency; with the normal, Gamma and Beta
//! draws Thompson sampling takes.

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

    /// A standard normal draw (Box-Muller; one of the pair is discarded).
    pub fn normal(&mut self) -> f64 {
        // 1 - u is in (0, 1]: its logarithm is finite.
        let u = 1.0 - self.next_f64();
        let v = self.next_f64();
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }

    /// A Gamma(`shape`, 1) draw (Marsaglia and Tsang 2000; for a shape below 1 the draw
    /// of `shape + 1` times `U^(1/shape)`). `shape` must be finite and > 0; 0 otherwise.
    pub fn gamma(&mut self, shape: f64) -> f64 {
        if !(shape.is_finite() && shape > 0.0) {
            return 0.0;
        }
        if shape < 1.0 {
            let u = 1.0 - self.next_f64();
            return self.gamma(shape + 1.0) * u.powf(1.0 / shape);
        }
        let d = shape - 1.0 / 3.0;
        let c = 1.0 / (9.0 * d).sqrt();
        loop {
            let x = self.normal();
            let v = 1.0 + c * x;
            if v <= 0.0 {
                continue;
            }
            let v = v * v * v;
            let u = 1.0 - self.next_f64();
            if u.ln() < 0.5 * x * x + d - d * v + d * v.ln() {
                return d * v;
            }
        }
    }

    /// A Beta(`a`, `b`) draw, from two Gamma draws. Both must be finite and > 0.
    pub fn beta(&mut self, a: f64, b: f64) -> f64 {
        let x = self.gamma(a);
        let y = self.gamma(b);
        if x + y > 0.0 {
            x / (x + y)
        } else {
            // Both underflowed (shapes far below 1): the mean.
            a / (a + b)
        }
    }
}
