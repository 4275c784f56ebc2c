//! Precise mode: JIT kernels calling libm through explicitly registered addresses, at both
//! widths. Results must equal direct libm calls bit for bit, and stay within the dialect's
//! 2 ulp of the correctly rounded value.

#![allow(unsafe_code)]

use crate::support::{Kernels, Rng, targets, ulp_diff};
use metasl_codegen::Width;
use metasl_codegen::kernel::MapOp;
use metasl_codegen::precise::{LIBM_SYMBOLS, PreciseFn};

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
    fn fmodf(x: f32, y: f32) -> f32;
}

/// The addresses, as the runtime's `math_symbols()` would hand them over.
fn symbols() -> Vec<(&'static str, *const u8)> {
    let addrs: [*const u8; 14] = [
        sinf as *const u8,
        cosf as *const u8,
        tanf as *const u8,
        asinf as *const u8,
        acosf as *const u8,
        atanf as *const u8,
        atan2f as *const u8,
        expf as *const u8,
        exp2f as *const u8,
        logf as *const u8,
        log2f as *const u8,
        log10f as *const u8,
        powf as *const u8,
        fmodf as *const u8,
    ];
    LIBM_SYMBOLS.iter().map(|s| s.name).zip(addrs).collect()
}

fn direct(f: PreciseFn, x: f32, y: f32) -> f32 {
    // SAFETY: plain libm functions on f32 values; no pointers, no preconditions.
    unsafe {
        match f {
            PreciseFn::Sin => sinf(x),
            PreciseFn::Cos => cosf(x),
            PreciseFn::Tan => tanf(x),
            PreciseFn::Asin => asinf(x),
            PreciseFn::Acos => acosf(x),
            PreciseFn::Atan => atanf(x),
            PreciseFn::Atan2 => atan2f(x, y),
            PreciseFn::Exp => expf(x),
            PreciseFn::Exp2 => exp2f(x),
            PreciseFn::Log => logf(x),
            PreciseFn::Log2 => log2f(x),
            PreciseFn::Log10 => log10f(x),
            PreciseFn::Pow => powf(x, y),
            PreciseFn::Fmod => fmodf(x, y),
        }
    }
}

fn reference(f: PreciseFn, x: f64, y: f64) -> f64 {
    match f {
        PreciseFn::Sin => x.sin(),
        PreciseFn::Cos => x.cos(),
        PreciseFn::Tan => x.tan(),
        PreciseFn::Asin => x.asin(),
        PreciseFn::Acos => x.acos(),
        PreciseFn::Atan => x.atan(),
        PreciseFn::Atan2 => x.atan2(y),
        PreciseFn::Exp => x.exp(),
        PreciseFn::Exp2 => x.exp2(),
        PreciseFn::Log => x.ln(),
        PreciseFn::Log2 => x.log2(),
        PreciseFn::Log10 => x.log10(),
        PreciseFn::Pow => x.powf(y),
        PreciseFn::Fmod => x % y,
    }
}

/// Inputs on each function's usual domain (plus a few specials).
fn inputs(f: PreciseFn, rng: &mut Rng) -> (Vec<f32>, Vec<f32>) {
    let n = 20_003; // odd: exercises the scalar tail of the f32x4 kernel
    let mut xs = Vec::with_capacity(n);
    let mut ys = Vec::with_capacity(n);
    for _ in 0..n {
        let (x, y) = match f {
            PreciseFn::Sin | PreciseFn::Cos | PreciseFn::Tan => (rng.uniform(-1e4, 1e4), 0.0),
            PreciseFn::Asin | PreciseFn::Acos => (rng.uniform(-1.0, 1.0), 0.0),
            PreciseFn::Atan => (rng.uniform(-1e3, 1e3), 0.0),
            PreciseFn::Atan2 => (rng.uniform(-10.0, 10.0), rng.uniform(-10.0, 10.0)),
            PreciseFn::Exp => (rng.uniform(-100.0, 88.0), 0.0),
            PreciseFn::Exp2 => (rng.uniform(-140.0, 127.0), 0.0),
            PreciseFn::Log | PreciseFn::Log2 | PreciseFn::Log10 => {
                (2f64.powf(rng.uniform(-140.0, 127.0)), 0.0)
            }
            PreciseFn::Pow => (2f64.powf(rng.uniform(-10.0, 10.0)), rng.uniform(-8.0, 8.0)),
            PreciseFn::Fmod => (rng.uniform(-1e3, 1e3), rng.uniform(0.1, 10.0)),
        };
        xs.push(x as f32);
        ys.push(y as f32);
    }
    for s in [0.0, -0.0, f32::INFINITY, f32::NAN] {
        xs.push(s);
        ys.push(1.0);
    }
    (xs, ys)
}

#[test]
fn precise_kernels_call_libm_at_both_widths() {
    let syms = symbols();
    let ops: Vec<MapOp> = PreciseFn::ALL.iter().map(|&f| MapOp::Precise(f)).collect();
    let mut rng = Rng(0x9e_c15e);
    for (isa, t) in targets() {
        let k = Kernels::compile(&t, &syms, &ops);
        for f in PreciseFn::ALL {
            let (x, y) = inputs(f, &mut rng);
            let y = (f.symbol().arity == 2).then_some(y);
            for w in Width::ALL {
                let out = k.run(MapOp::Precise(f), w, &x, y.as_deref());
                for i in 0..x.len() {
                    let yi = y.as_ref().map_or(0.0, |y| y[i]);
                    let d = direct(f, x[i], yi);
                    assert!(
                        d.to_bits() == out[i].to_bits() || (d.is_nan() && out[i].is_nan()),
                        "{isa} {w:?} {}({}, {yi}) = {} but libm gives {d}",
                        f.symbol().name,
                        x[i],
                        out[i]
                    );
                    let exact = reference(f, f64::from(x[i]), f64::from(yi)) as f32;
                    assert!(
                        ulp_diff(out[i], exact) <= 2,
                        "{isa} {}({}, {yi}) = {} vs {exact}",
                        f.symbol().name,
                        x[i],
                        out[i]
                    );
                }
            }
        }
    }
}
