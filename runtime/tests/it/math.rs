//! Every libm address handed to the JIT, called, gives the libm result.

#![allow(unsafe_code)]

use metasl_runtime::math_symbols;

#[link(name = "m")]
unsafe extern "C" {
    fn sinf(x: f32) -> f32;
    fn cosf(x: f32) -> f32;
    fn tanf(x: f32) -> f32;
    fn asinf(x: f32) -> f32;
    fn acosf(x: f32) -> f32;
    fn atanf(x: f32) -> f32;
    fn atan2f(y: f32, x: f32) -> f32;
    fn expf(x: f32) -> f32;
    fn exp2f(x: f32) -> f32;
    fn logf(x: f32) -> f32;
    fn log2f(x: f32) -> f32;
    fn log10f(x: f32) -> f32;
    fn powf(x: f32, y: f32) -> f32;
    fn floorf(x: f32) -> f32;
    fn ceilf(x: f32) -> f32;
    fn truncf(x: f32) -> f32;
    fn nearbyintf(x: f32) -> f32;
    fn fmaf(x: f32, y: f32, z: f32) -> f32;
    fn fmodf(x: f32, y: f32) -> f32;
    fn sqrtf(x: f32) -> f32;
}

type F1 = unsafe extern "C" fn(f32) -> f32;
type F2 = unsafe extern "C" fn(f32, f32) -> f32;
type F3 = unsafe extern "C" fn(f32, f32, f32) -> f32;

/// The libm function of a name, called directly, and an f64 reference that tells the
/// functions apart (so an address under the wrong name cannot pass).
fn reference(name: &str, a: f32, b: f32, c: f32) -> (f32, f64) {
    let (x, y, z) = (f64::from(a), f64::from(b), f64::from(c));
    // SAFETY: plain libm calls on floats; they have no preconditions.
    unsafe {
        match name {
            "sinf" => (sinf(a), x.sin()),
            "cosf" => (cosf(a), x.cos()),
            "tanf" => (tanf(a), x.tan()),
            "asinf" => (asinf(a), x.asin()),
            "acosf" => (acosf(a), x.acos()),
            "atanf" => (atanf(a), x.atan()),
            "atan2f" => (atan2f(a, b), x.atan2(y)),
            "expf" => (expf(a), x.exp()),
            "exp2f" => (exp2f(a), x.exp2()),
            "logf" => (logf(a), x.ln()),
            "log2f" => (log2f(a), x.log2()),
            "log10f" => (log10f(a), x.log10()),
            "powf" => (powf(a, b), x.powf(y)),
            "floorf" => (floorf(a), x.floor()),
            "ceilf" => (ceilf(a), x.ceil()),
            "truncf" => (truncf(a), x.trunc()),
            "nearbyintf" => (nearbyintf(a), x.round_ties_even()),
            "fmaf" => (fmaf(a, b, c), x.mul_add(y, z)),
            "fmodf" => (fmodf(a, b), x % y),
            "sqrtf" => (sqrtf(a), x.sqrt()),
            other => panic!("unexpected symbol {other}"),
        }
    }
}

#[test]
fn every_address_computes_its_function() {
    let expected = [
        "sinf",
        "cosf",
        "tanf",
        "asinf",
        "acosf",
        "atanf",
        "atan2f",
        "expf",
        "exp2f",
        "logf",
        "log2f",
        "log10f",
        "powf",
        "floorf",
        "ceilf",
        "truncf",
        "nearbyintf",
        "fmaf",
        "fmodf",
        "sqrtf",
    ];
    let names: Vec<&str> = math_symbols().iter().map(|s| s.name).collect();
    assert_eq!(names, expected);
    let inputs = [
        (0.3f32, 1.7f32, -0.2f32),
        (0.77, 2.5, 0.125),
        (0.9, 0.6, 3.0),
        (0.5, 3.25, -1.0),
    ];
    for sym in math_symbols() {
        assert!(!sym.address.is_null(), "{}", sym.name);
        for &(a, b, c) in &inputs {
            // SAFETY: the address is the libm function of that name, whose signature takes
            // `arity` floats and returns a float.
            let got = unsafe {
                match sym.arity {
                    1 => std::mem::transmute::<*const u8, F1>(sym.address)(a),
                    2 => std::mem::transmute::<*const u8, F2>(sym.address)(a, b),
                    3 => std::mem::transmute::<*const u8, F3>(sym.address)(a, b, c),
                    n => panic!("{} has arity {n}", sym.name),
                }
            };
            let (direct, exact) = reference(sym.name, a, b, c);
            assert_eq!(
                got.to_bits(),
                direct.to_bits(),
                "{}({a}, {b}, {c})",
                sym.name
            );
            let tolerance = 1e-6 * exact.abs().max(1.0);
            assert!(
                (f64::from(got) - exact).abs() <= tolerance,
                "{}({a}, {b}, {c}) = {got}, f64 gives {exact}",
                sym.name
            );
        }
    }
    assert!(metasl_runtime::math_symbol("powf").is_some());
    assert!(metasl_runtime::math_symbol("rsqrtf").is_none());
}
