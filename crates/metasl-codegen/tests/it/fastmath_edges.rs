//! Special values of the fast-math functions: NaN, infinities, signed zeros, subnormals,
//! overflow thresholds and out-of-range trigonometric arguments, checked at both widths on the
//! native and baseline ISAs.

use std::f32::consts::{FRAC_PI_2, FRAC_PI_4, PI};

use crate::support::{Kernels, targets, ulp_diff};
use metasl_codegen::Width;
use metasl_codegen::fastmath::FastFn;
use metasl_codegen::kernel::MapOp;

const NAN: f32 = f32::NAN;

/// 2^n exactly, subnormals included (`powi` underflows early).
fn pow2(n: i32) -> f32 {
    if n >= -126 {
        f32::from_bits(((n + 127) as u32) << 23)
    } else {
        f32::from_bits(1 << (n + 149))
    }
}
const INF: f32 = f32::INFINITY;

/// Runs `f` on the inputs for every ISA and width; checks the widths agree bit for bit and
/// returns the results of each ISA.
fn eval(f: FastFn, x: &[f32], y: Option<&[f32]>) -> Vec<(&'static str, Vec<f32>)> {
    let mut out = Vec::new();
    for (isa, t) in targets() {
        let k = Kernels::compile(&t, &[], &[MapOp::Fast(f)]);
        let s = k.run(MapOp::Fast(f), Width::Scalar, x, y);
        let v = k.run(MapOp::Fast(f), Width::X4, x, y);
        for i in 0..x.len() {
            assert_eq!(
                s[i].to_bits(),
                v[i].to_bits(),
                "{isa} {} widths differ at {i}",
                f.name()
            );
        }
        out.push((isa, s));
    }
    out
}

/// `f(x[i]) == want[i]` exactly (bit equality, so the sign of zero counts; any NaN matches NaN).
fn exact1(f: FastFn, cases: &[(f32, f32)]) {
    let x: Vec<f32> = cases.iter().map(|c| c.0).collect();
    for (isa, r) in eval(f, &x, None) {
        for (i, &(xi, want)) in cases.iter().enumerate() {
            let ok = (want.is_nan() && r[i].is_nan()) || want.to_bits() == r[i].to_bits();
            assert!(ok, "{isa} {}({xi:e}) = {:e}, want {want:e}", f.name(), r[i]);
        }
    }
}

fn exact2(f: FastFn, cases: &[(f32, f32, f32)]) {
    let x: Vec<f32> = cases.iter().map(|c| c.0).collect();
    let y: Vec<f32> = cases.iter().map(|c| c.1).collect();
    for (isa, r) in eval(f, &x, Some(&y)) {
        for (i, &(a, b, want)) in cases.iter().enumerate() {
            let ok = (want.is_nan() && r[i].is_nan()) || want.to_bits() == r[i].to_bits();
            assert!(
                ok,
                "{isa} {}({a:e}, {b:e}) = {:e}, want {want:e}",
                f.name(),
                r[i]
            );
        }
    }
}

#[test]
fn trig_special_values() {
    let tiny = f32::from_bits(1);
    for f in [FastFn::Sin, FastFn::Tan] {
        exact1(
            f,
            &[
                (0.0, 0.0),
                (-0.0, -0.0),
                (tiny, tiny),
                (-tiny, -tiny),
                (1e-20, 1e-20),
                (NAN, NAN),
                (INF, NAN),
                (-INF, NAN),
            ],
        );
    }
    exact1(
        FastFn::Cos,
        &[
            (0.0, 1.0),
            (-0.0, 1.0),
            (tiny, 1.0),
            (NAN, NAN),
            (INF, NAN),
            (-INF, NAN),
        ],
    );
}

#[test]
fn trig_beyond_the_accuracy_range_stays_bounded() {
    let mut x = vec![
        f32::MAX,
        -f32::MAX,
        1e30,
        -1e30,
        1e10,
        16_777_216.0,
        4_194_304.5,
        1e5,
        -123_456.7,
    ];
    // a log-uniform sweep from the end of the accuracy range to f32::MAX
    let mut v = 8192.0 * PI;
    while v < f32::MAX / 1.01 {
        x.push(v);
        x.push(-v);
        v *= 1.01;
    }
    for f in [FastFn::Sin, FastFn::Cos] {
        for (isa, r) in eval(f, &x, None) {
            for (i, &ri) in r.iter().enumerate() {
                assert!(ri.abs() <= 1.0, "{isa} {}({:e}) = {ri:e}", f.name(), x[i]);
            }
        }
    }
    for (isa, r) in eval(FastFn::Tan, &x, None) {
        for (i, ri) in r.iter().enumerate() {
            assert!(!ri.is_nan(), "{isa} tan({:e}) is NaN", x[i]);
        }
    }
    // Graceful degradation: still close up to 2^17.
    let x: Vec<f32> = (0..2000).map(|i| 30_000.0 + i as f32 * 50.123).collect();
    for (isa, r) in eval(FastFn::Sin, &x, None) {
        for (i, &ri) in r.iter().enumerate() {
            let err = (f64::from(ri) - f64::from(x[i]).sin()).abs();
            assert!(err < 1e-3, "{isa} sin({}) error {err:e}", x[i]);
        }
    }
}

#[test]
fn inverse_trig_special_values() {
    exact1(
        FastFn::Asin,
        &[
            (0.0, 0.0),
            (-0.0, -0.0),
            (1.0, FRAC_PI_2),
            (-1.0, -FRAC_PI_2),
            (1.000_001, NAN),
            (-2.0, NAN),
            (INF, NAN),
            (NAN, NAN),
        ],
    );
    exact1(
        FastFn::Acos,
        &[
            (1.0, 0.0),
            (-1.0, PI),
            (0.0, FRAC_PI_2),
            (-0.0, FRAC_PI_2),
            (1.000_001, NAN),
            (-INF, NAN),
            (NAN, NAN),
        ],
    );
    exact1(
        FastFn::Atan,
        &[
            (0.0, 0.0),
            (-0.0, -0.0),
            (INF, FRAC_PI_2),
            (-INF, -FRAC_PI_2),
            (1.0, FRAC_PI_4),
            (-1.0, -FRAC_PI_4),
            (f32::MAX, FRAC_PI_2),
            (NAN, NAN),
        ],
    );
}

#[test]
fn atan2_follows_c_on_special_pairs() {
    let specials = [
        0.0,
        -0.0,
        1.0,
        -1.0,
        0.5,
        -3.0,
        INF,
        -INF,
        NAN,
        f32::MAX,
        -f32::MAX,
        f32::MIN_POSITIVE,
        f32::from_bits(1),
        -f32::from_bits(7),
        1e30,
        -1e-30,
    ];
    let mut ys = Vec::new();
    let mut xs = Vec::new();
    for &y in &specials {
        for &x in &specials {
            ys.push(y);
            xs.push(x);
        }
    }
    for (isa, r) in eval(FastFn::Atan2, &ys, Some(&xs)) {
        for i in 0..ys.len() {
            let want = f64::from(ys[i]).atan2(f64::from(xs[i])) as f32;
            let ok = if want.is_nan() || want == 0.0 {
                want.to_bits() == r[i].to_bits() || (want.is_nan() && r[i].is_nan())
            } else {
                ulp_diff(r[i], want) <= 2
            };
            assert!(
                ok,
                "{isa} atan2({:e}, {:e}) = {:e}, want {want:e}",
                ys[i], xs[i], r[i]
            );
        }
    }
}

#[test]
fn exp_thresholds_and_exact_powers() {
    exact1(
        FastFn::Exp,
        &[
            (0.0, 1.0),
            (-0.0, 1.0),
            (NAN, NAN),
            (INF, INF),
            (-INF, 0.0),
            (88.73, INF),
            (1000.0, INF),
            (-104.0, 0.0),
            (-1000.0, 0.0),
        ],
    );
    // Just below overflow, and subnormal results, against the reference.
    let x = [88.72, 88.7228, -87.5, -95.0, -100.0, -103.0, -103.9];
    for (isa, r) in eval(FastFn::Exp, &x, None) {
        for i in 0..x.len() {
            let want = f64::from(x[i]).exp() as f32;
            assert!(
                ulp_diff(r[i], want) <= 1,
                "{isa} exp({}) = {:e}, want {want:e}",
                x[i],
                r[i]
            );
        }
    }
    let mut cases: Vec<(f32, f32)> = (-149..=127).map(|n| (n as f32, pow2(n))).collect();
    cases.extend([
        (128.0, INF),
        (-150.0, 0.0),
        (-151.0, 0.0),
        (NAN, NAN),
        (INF, INF),
        (-INF, 0.0),
        (-0.0, 1.0),
    ]);
    exact1(FastFn::Exp2, &cases);
}

#[test]
fn log_special_values_and_exact_powers() {
    let common = [
        (0.0, f32::NEG_INFINITY),
        (-0.0, f32::NEG_INFINITY),
        (-1.0, NAN),
        (-INF, NAN),
        (INF, INF),
        (NAN, NAN),
        (1.0, 0.0),
    ];
    for f in [FastFn::Log, FastFn::Log2, FastFn::Log10] {
        exact1(f, &common);
    }
    let cases: Vec<(f32, f32)> = (-149..=127).map(|n| (pow2(n), n as f32)).collect();
    exact1(FastFn::Log2, &cases);
    let x: Vec<f32> = (-37..=38).map(|k| 10f32.powi(k)).collect();
    for (isa, r) in eval(FastFn::Log10, &x, None) {
        for i in 0..x.len() {
            let want = f64::from(x[i]).log10() as f32;
            assert!(
                ulp_diff(r[i], want) <= 2,
                "{isa} log10({:e}) = {}",
                x[i],
                r[i]
            );
        }
    }
}

#[test]
fn pow_special_cases() {
    exact2(
        FastFn::Pow,
        &[
            (NAN, 0.0, 1.0),
            (INF, -0.0, 1.0),
            (0.0, 0.0, 1.0),
            (-1.0, 0.0, 1.0),
            (1.0, NAN, 1.0),
            (1.0, INF, 1.0),
            (1.0, -INF, 1.0),
            (0.0, 2.0, 0.0),
            (-0.0, 3.0, -0.0),
            (-0.0, 2.0, 0.0),
            (0.0, -1.0, INF),
            (-0.0, -3.0, -INF),
            (-0.0, -2.0, INF),
            (-2.0, 2.0, 4.0),
            (-2.0, 3.0, -8.0),
            (-2.0, -1.0, -0.5),
            (-0.5, 2.5, NAN),
            (-INF, 3.0, -INF),
            (-INF, 2.0, INF),
            (-INF, -3.0, -0.0),
            (-8.0, 1.0 / 3.0, NAN),
            (NAN, 1.0, NAN),
            (2.0, NAN, NAN),
            (INF, 2.0, INF),
            (INF, -2.0, 0.0),
            (0.5, INF, 0.0),
            (2.0, INF, INF),
            (2.0, -INF, 0.0),
            (0.5, -INF, INF),
            (2.0, 128.0, INF),
            (2.0, -150.0, 0.0),
            (2.0, 10.0, 1024.0),
            (4.0, 0.5, 2.0),
            (10.0, 2.0, 100.0),
            (f32::MAX, 2.0, INF),
        ],
    );
}

#[test]
fn sqrt_and_rsqrt_special_values() {
    exact1(
        FastFn::Sqrt,
        &[
            (-1.0, NAN),
            (-0.0, -0.0),
            (0.0, 0.0),
            (INF, INF),
            (4.0, 2.0),
            (NAN, NAN),
        ],
    );
    exact1(
        FastFn::Rsqrt,
        &[
            (0.0, INF),
            (-0.0, f32::NEG_INFINITY),
            (INF, 0.0),
            (-1.0, NAN),
            (4.0, 0.5),
            (NAN, NAN),
        ],
    );
}

#[test]
fn odd_lengths_use_the_scalar_tail() {
    // Lengths 0..=9 through the f32x4 kernel: main loop plus tail must cover every element.
    let t = &targets()[0].1;
    let k = Kernels::compile(t, &[], &[MapOp::Fast(FastFn::Exp)]);
    for n in 0..=9 {
        let x: Vec<f32> = (0..n).map(|i| i as f32 * 0.25 - 1.0).collect();
        let s = k.run(MapOp::Fast(FastFn::Exp), Width::Scalar, &x, None);
        let v = k.run(MapOp::Fast(FastFn::Exp), Width::X4, &x, None);
        assert_eq!(s.len(), n);
        for i in 0..n {
            assert_eq!(s[i].to_bits(), v[i].to_bits());
            assert!(
                ulp_diff(v[i], f64::from(x[i]).exp() as f32) <= 1,
                "n={n} i={i}"
            );
        }
    }
}
