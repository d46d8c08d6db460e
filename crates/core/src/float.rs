//! Float helpers for the inner loops.

/// `x.floor() as i32`, for every `x` (NaN gives 0, out-of-range values saturate), without
/// a call into libm: the default x86-64 target has no rounding instruction, and the voxel
/// walk takes three floors per local ray.
#[inline(always)]
pub fn floor_i32(x: f32) -> i32 {
    // Truncation rounds towards zero (saturating, NaN to 0); it is one above the floor
    // exactly when it lies above `x`: a negative non-integer, or below i32's range.
    let t = x as i32;
    if (t as f32) > x {
        t.saturating_sub(1)
    } else {
        t
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn floor_i32_matches_floor_then_cast() {
        let special = [
            0.0,
            -0.0,
            0.5,
            -0.5,
            1.0,
            -1.0,
            -1e-45,
            1e-45,
            2147483520.0,
            2147483648.0,
            -2147483648.0,
            -2147483904.0,
            3e9,
            -3e9,
            f32::MAX,
            f32::MIN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::NAN,
            -f32::NAN,
        ];
        for x in special {
            assert_eq!(floor_i32(x), x.floor() as i32, "{x:e}");
        }
        // Every 97th bit pattern of the whole f32 range, both signs.
        for bits in (0..=u32::MAX).step_by(97) {
            let x = f32::from_bits(bits);
            assert_eq!(floor_i32(x), x.floor() as i32, "{x:e} ({bits:#x})");
        }
    }
}
