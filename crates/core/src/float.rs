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

/// A number as a message quotes it: as Rust prints it (the shortest digits that read back
/// as the same `f64`), in exponent form where that would run to many zeros (`1e-300`, not
/// three hundred digits; `1e30`).
pub fn number(x: f64) -> String {
    let a = x.abs();
    if a == 0.0 || !a.is_finite() || (1e-5..1e16).contains(&a) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

/// Three numbers as `x,y,z`, each as [`number`] has it: how vector options are written.
pub fn xyz(v: glam::DVec3) -> String {
    format!("{},{},{}", number(v.x), number(v.y), number(v.z))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_are_quoted_short_and_read_back_the_same() {
        assert_eq!(number(1e-300), "1e-300");
        assert_eq!(number(1e30), "1e30");
        assert_eq!(number(10.0), "10");
        assert_eq!(number(-0.5), "-0.5");
        assert_eq!(number(0.0), "0");
        assert_eq!(number(f64::NAN), "NaN");
        assert_eq!(xyz(glam::DVec3::new(1.0, 0.0, 1e-300)), "1,0,1e-300");
        for x in [
            1e-300,
            3.5e-6,
            1.0 / 3.0,
            1e15,
            1.25e16,
            f64::MAX,
            f64::MIN_POSITIVE,
        ] {
            assert_eq!(number(x).parse::<f64>(), Ok(x), "{x}");
        }
    }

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
