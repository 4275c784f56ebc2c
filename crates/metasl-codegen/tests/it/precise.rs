//! Precise mode: JIT kernels calling libm through explicitly registered addresses, at both
//! widths. Results must equal direct libm calls bit for bit, and stay within the dialect's
//! 2 ulp of the correctly rounded value.

use crate::support::{Kernels, Rng, direct, reference, symbols, targets, ulp_diff};
use metasl_codegen::Width;
use metasl_codegen::kernel::MapOp;
use metasl_codegen::precise::PreciseFn;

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
