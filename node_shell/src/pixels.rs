//! Pixel arithmetic the image nodes share (environment classifier, SPANet crops).

/// `x.round().clamp(0.0, 255.0) as u8` (halves away from zero, NaN to 0), without the
/// libm call `round` becomes on baseline x86-64: for 0 <= x < 255.5 the fraction
/// `x - trunc(x)` is exact, so comparing it with 0.5 rounds exactly as `round` does.
pub fn round_u8(x: f32) -> u8 {
    if x.is_nan() || x <= 0.0 {
        return 0;
    }
    if x >= 255.5 {
        return 255;
    }
    let t = x as u32;
    let up = u32::from(x - t as f32 >= 0.5);
    (t + up).min(255) as u8
}

#[cfg(test)]
mod tests {
    use super::round_u8;

    #[test]
    fn round_u8_is_round_then_clamp() {
        let reference = |x: f32| x.round().clamp(0.0, 255.0) as u8;
        // Every f32 from -2 to 300 whose bit pattern is a multiple of 61, plus the halves
        // and their neighbours (where rounding decides), NaN and the infinities.
        let mut checked = 0u64;
        for bits in (0u32..=300f32.to_bits()).step_by(61) {
            for x in [f32::from_bits(bits), -f32::from_bits(bits)] {
                if x >= -2.0 {
                    assert_eq!(round_u8(x), reference(x), "x = {x:e}");
                    checked += 1;
                }
            }
        }
        for k in 0..600 {
            let half = k as f32 / 2.0;
            for x in [
                half,
                f32::from_bits(half.to_bits() + 1),
                f32::from_bits(half.to_bits().saturating_sub(1)),
            ] {
                assert_eq!(round_u8(x), reference(x), "x = {x:e}");
            }
        }
        for x in [
            f32::NAN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            255.49998,
            255.5,
            0.49999997,
        ] {
            assert_eq!(round_u8(x), reference(x), "x = {x:e}");
        }
        assert!(checked > 10_000_000);
    }
}
