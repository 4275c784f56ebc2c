//! Precise float32 math: each transcendental is computed in f64 with `libm` and rounded once to
//! f32, which stays well within the 2-ulp bound of dialect section 5 (the f64 result carries
//! ~29 more bits than needed, so the only sizeable error is the final rounding, <= 0.5 ulp plus a
//! vanishing term). `libm` rather than the platform's libm keeps results identical on every host.

/// `sin`
pub fn sin(x: f32) -> f32 {
    libm::sin(f64::from(x)) as f32
}
/// `cos`
pub fn cos(x: f32) -> f32 {
    libm::cos(f64::from(x)) as f32
}
/// `tan`
pub fn tan(x: f32) -> f32 {
    libm::tan(f64::from(x)) as f32
}
/// `asin`
pub fn asin(x: f32) -> f32 {
    libm::asin(f64::from(x)) as f32
}
/// `acos`
pub fn acos(x: f32) -> f32 {
    libm::acos(f64::from(x)) as f32
}
/// `atan`
pub fn atan(x: f32) -> f32 {
    libm::atan(f64::from(x)) as f32
}
/// `atan2(y, x)`
pub fn atan2(y: f32, x: f32) -> f32 {
    libm::atan2(f64::from(y), f64::from(x)) as f32
}
/// `exp`
pub fn exp(x: f32) -> f32 {
    libm::exp(f64::from(x)) as f32
}
/// `exp2`
pub fn exp2(x: f32) -> f32 {
    libm::exp2(f64::from(x)) as f32
}
/// `log` (natural)
pub fn log(x: f32) -> f32 {
    libm::log(f64::from(x)) as f32
}
/// `log2`
pub fn log2(x: f32) -> f32 {
    libm::log2(f64::from(x)) as f32
}
/// `log10`
pub fn log10(x: f32) -> f32 {
    libm::log10(f64::from(x)) as f32
}
/// `pow` with C `powf` special cases (negative base with non-integer exponent gives NaN).
pub fn pow(x: f32, y: f32) -> f32 {
    libm::pow(f64::from(x), f64::from(y)) as f32
}
/// `sqrt` (IEEE, correctly rounded)
pub fn sqrt(x: f32) -> f32 {
    x.sqrt()
}
/// `rsqrt`: 1/sqrt(x), correctly rounded. The f64 quotient of the f64 square root is within 2^-52 of the
/// exact value, and for an f32 argument the exact value is never that close to an f32 rounding boundary,
/// so rounding it to f32 gives the correctly rounded result for every float (`rsqrt_every_float_exhaustive`
/// checks each one against exact integer arithmetic). The JIT emits the same IEEE operations, so both
/// engines give the same bits; negative arguments and NaN give NaN, `rsqrt(±0) = ±inf`, `rsqrt(inf) = 0`.
pub fn rsqrt(x: f32) -> f32 {
    (1.0 / f64::from(x).sqrt()) as f32
}

#[cfg(test)]
mod tests {
    //! Ulp sweeps against the platform's f64 functions (an independent implementation), rounded
    //! to f32: the correctly rounded result up to a negligible double-rounding chance.

    /// Distance in units in the last place between two f32 (0 for equal, NaN pairs and +-0).
    fn ulps(a: f32, b: f32) -> u64 {
        if a.is_nan() && b.is_nan() || a == b {
            return 0;
        }
        if a.is_nan() || b.is_nan() {
            return u64::MAX;
        }
        let key = |x: f32| {
            let i = x.to_bits() as i32;
            if i < 0 {
                -(i64::from(i & 0x7fff_ffff))
            } else {
                i64::from(i)
            }
        };
        key(a).abs_diff(key(b))
    }

    /// Inputs spread over `[lo, hi]`: a uniform grid plus a logarithmic sweep of magnitudes.
    fn inputs(lo: f32, hi: f32) -> Vec<f32> {
        let mut v = Vec::new();
        let n = 20_000;
        for i in 0..=n {
            v.push(lo + (hi - lo) * (i as f32 / n as f32));
        }
        let mut m = 1.0e-30f32;
        while m < 3.0e38 {
            for x in [m, -m] {
                if x >= lo && x <= hi {
                    v.push(x);
                }
            }
            m *= 1.37;
        }
        v
    }

    fn sweep(name: &str, f: fn(f32) -> f32, reference: fn(f64) -> f64, lo: f32, hi: f32) {
        let mut worst = (0u64, 0.0f32);
        for x in inputs(lo, hi) {
            let want = reference(f64::from(x)) as f32;
            let d = ulps(f(x), want);
            if d > worst.0 {
                worst = (d, x);
            }
        }
        assert!(worst.0 <= 2, "{name}: {} ulp at {:e}", worst.0, worst.1);
    }

    #[test]
    fn trigonometric_within_2_ulp() {
        // Huge arguments exercise argument reduction.
        sweep("sin", super::sin, f64::sin, -1.0e30, 1.0e30);
        sweep("sin", super::sin, f64::sin, -100.0, 100.0);
        sweep("cos", super::cos, f64::cos, -3.0e38, 3.0e38);
        sweep("cos", super::cos, f64::cos, -100.0, 100.0);
        sweep("tan", super::tan, f64::tan, -1.0e30, 1.0e30);
        sweep("tan", super::tan, f64::tan, -10.0, 10.0);
        sweep("asin", super::asin, f64::asin, -1.0, 1.0);
        sweep("acos", super::acos, f64::acos, -1.0, 1.0);
        sweep("atan", super::atan, f64::atan, -1.0e30, 1.0e30);
        sweep("atan", super::atan, f64::atan, -20.0, 20.0);
    }

    #[test]
    fn exponential_and_logarithmic_within_2_ulp() {
        sweep("exp", super::exp, f64::exp, -104.0, 89.0);
        sweep("exp2", super::exp2, f64::exp2, -150.0, 128.0);
        sweep("log", super::log, f64::ln, 0.0, 3.0e38);
        sweep("log", super::log, f64::ln, 0.0, 4.0);
        sweep("log2", super::log2, f64::log2, 0.0, 3.0e38);
        sweep("log10", super::log10, f64::log10, 0.0, 3.0e38);
        sweep("sqrt", super::sqrt, f64::sqrt, 0.0, 3.0e38);
    }

    /// Whether `y` is `1/sqrt(x)` correctly rounded to f32, for a positive finite `x`, decided in exact
    /// integer arithmetic: the exact value `r` lies strictly between the midpoints from `y` to its two
    /// neighbours, i.e. `lo² · x < 1 < hi²· x` (`r` is never a midpoint: that would make `x = 1/m²` a
    /// float with `m` of 25 significant bits).
    fn rsqrt_is_correctly_rounded(x: f32, y: f32) -> bool {
        use std::cmp::Ordering;
        // `v` as an odd integer (or 0) times a power of two.
        fn split(v: f64) -> (u128, i32) {
            let bits = v.to_bits();
            let exp = ((bits >> 52) & 0x7ff) as i32;
            let frac = bits & ((1 << 52) - 1);
            let (mut m, mut e) = if exp == 0 {
                (frac, -1074)
            } else {
                (frac | (1 << 52), exp - 1075)
            };
            if m != 0 {
                let zeros = m.trailing_zeros();
                m >>= zeros;
                e += zeros as i32;
            }
            (u128::from(m), e)
        }
        // `m² · x` against 1; midpoints have at most 26 significant bits and floats 24, so the product
        // of the odd parts fits in 76 bits.
        let against_one = |m: f64| -> Ordering {
            let (mm, me) = split(m);
            let (xm, xe) = split(f64::from(x));
            let p = mm * mm * xm;
            let k = 2 * me + xe;
            if k >= 0 {
                return if k == 0 { p.cmp(&1) } else { Ordering::Greater };
            }
            if -k >= 127 {
                return Ordering::Less;
            }
            p.cmp(&(1u128 << -k))
        };
        if !(y.is_finite() && y > 0.0) {
            return false;
        }
        let below = f32::from_bits(y.to_bits() - 1);
        let above = f32::from_bits(y.to_bits() + 1);
        let lo = (f64::from(y) + f64::from(below)) / 2.0;
        let hi = (f64::from(y) + f64::from(above)) / 2.0;
        against_one(lo) == Ordering::Less && against_one(hi) == Ordering::Greater
    }

    #[test]
    fn rsqrt_check_catches_a_misrounded_result() {
        // 1/sqrt(x) in f32 rounds twice; the check finds the inputs where that is 1 ulp off, and it
        // rejects a neighbour of a correct result.
        let twice = |x: f32| 1.0 / x.sqrt();
        let misrounded = (1..200_000u32)
            .map(|i| f32::from_bits(0x3f80_0000 + i * 37))
            .filter(|&x| !rsqrt_is_correctly_rounded(x, twice(x)))
            .count();
        assert!(misrounded > 1000, "{misrounded}");
        for x in [0.5f32, 2.0, 3.0, 1e-40, 7e37] {
            let y = super::rsqrt(x);
            for wrong in [y.to_bits() - 1, y.to_bits() + 1] {
                assert!(
                    !rsqrt_is_correctly_rounded(x, f32::from_bits(wrong)),
                    "{x:e}"
                );
            }
        }
        // Powers of four have exact results: the midpoints on either side are unequal there.
        assert!(rsqrt_is_correctly_rounded(4.0, 0.5));
        assert!(rsqrt_is_correctly_rounded(0.25, 2.0));
    }

    /// Every float whose bits are the given stride apart (all subnormals, and both ends of every binade),
    /// and the special values.
    #[test]
    fn rsqrt_is_correctly_rounded_over_a_sweep() {
        let mut xs: Vec<u32> = (1..0x7f80_0000u32).step_by(1009).collect();
        xs.extend(1..5000);
        xs.extend((0x0070_0000..0x0080_1000).step_by(3));
        for e in 1..255u32 {
            let start = e << 23;
            xs.extend(start..start + 64);
            xs.extend(start - 64..start);
        }
        xs.extend(0x7f7f_f000..0x7f80_0000);
        for bits in xs {
            let x = f32::from_bits(bits);
            let y = super::rsqrt(x);
            assert!(rsqrt_is_correctly_rounded(x, y), "rsqrt({x:e}) = {y:e}");
        }
        assert_eq!(super::rsqrt(0.0), f32::INFINITY);
        assert_eq!(super::rsqrt(-0.0), f32::NEG_INFINITY);
        assert_eq!(super::rsqrt(f32::INFINITY).to_bits(), 0);
        for x in [-1.0f32, -1e-45, f32::NEG_INFINITY, f32::NAN, -f32::NAN] {
            assert!(super::rsqrt(x).is_nan(), "{x}");
        }
    }

    /// Every positive finite float (2^31 - 2^23 of them): run once in a release build,
    /// `cargo test --release -p metasl-interp --lib -- --ignored rsqrt_every_float`.
    #[test]
    #[ignore = "exhaustive: about two billion inputs, meant for a release build"]
    fn rsqrt_every_float_exhaustive() {
        let mut wrong = Vec::new();
        for bits in 1..0x7f80_0000u32 {
            let x = f32::from_bits(bits);
            if !rsqrt_is_correctly_rounded(x, super::rsqrt(x)) {
                wrong.push(bits);
            }
        }
        assert!(
            wrong.is_empty(),
            "{} misrounded, first {:x?}",
            wrong.len(),
            &wrong[..wrong.len().min(8)]
        );
    }

    #[test]
    fn two_argument_within_2_ulp() {
        let xs = inputs(-1.0e6, 1.0e6);
        let step = xs.len() / 300;
        for (i, &y) in xs.iter().enumerate().step_by(step.max(1)) {
            for &x in xs.iter().skip(i % 7).step_by(step.max(1)) {
                let want = f64::from(y).atan2(f64::from(x)) as f32;
                assert!(ulps(super::atan2(y, x), want) <= 2, "atan2({y:e}, {x:e})");
            }
        }
        for &a in &inputs(0.0, 1.0e4)[..] {
            for b in [-40.5f32, -3.0, -0.5, 0.0, 0.37, 1.0, 2.0, 7.25, 30.0] {
                let want = f64::from(a).powf(f64::from(b)) as f32;
                assert!(ulps(super::pow(a, b), want) <= 2, "pow({a:e}, {b})");
            }
        }
        assert!(super::pow(-2.0, 0.5).is_nan());
        assert_eq!(super::pow(-2.0, 3.0), -8.0);
    }

    #[test]
    fn ulp_measure_is_sound() {
        assert_eq!(ulps(1.0, 1.0), 0);
        assert_eq!(ulps(1.0, f32::from_bits(1.0f32.to_bits() + 2)), 2);
        assert_eq!(ulps(-0.0, 0.0), 0);
        assert_eq!(ulps(f32::from_bits(1), -f32::from_bits(1)), 2);
        assert_eq!(ulps(1.0, f32::NAN), u64::MAX);
    }
}
