//! floor/ceil/trunc/nearest: the native instructions and the libcall-free fallback sequence,
//! bit-exact against Rust's `f32` methods on every kind of input. The fallback is exercised
//! both on the SSE2 baseline ISA (where `MapOp::Round` must choose it) and, forced, on the
//! native ISA.

use crate::support::{Kernels, Rng, targets};
use metasl_codegen::kernel::MapOp;
use metasl_codegen::{Rounding, Width};

fn reference(r: Rounding, x: f32) -> f32 {
    match r {
        Rounding::Floor => x.floor(),
        Rounding::Ceil => x.ceil(),
        Rounding::Trunc => x.trunc(),
        Rounding::Nearest => x.round_ties_even(),
    }
}

fn inputs() -> Vec<f32> {
    let two23 = 8_388_608.0f32;
    let mut v = vec![
        0.0,
        -0.0,
        0.5,
        -0.5,
        0.49999997,
        -0.49999997,
        1.0,
        -1.0,
        1.5,
        -1.5,
        2.5,
        -2.5,
        3.5,
        -3.5,
        f32::MIN_POSITIVE,
        -f32::MIN_POSITIVE,
        f32::from_bits(1),
        -f32::from_bits(1),
        f32::MAX,
        -f32::MAX,
        f32::INFINITY,
        f32::NEG_INFINITY,
        f32::NAN,
        -f32::NAN,
        f32::from_bits(0x7f80_0001), // signalling NaN
        4_194_304.5,                 // 2^22 + 0.5
        -4_194_304.5,
        4_194_305.5,
        1e10,
        -1e10,
        2_147_483_648.0, // 2^31: beyond i32
        -2_147_483_648.0,
        2_147_483_904.0,
    ];
    // 2^23 ± k: where the magnitude test switches paths
    for k in 0..8u32 {
        for base in [two23, 2.0 * two23] {
            let b = base.to_bits();
            for bits in [b + k, b - k] {
                let x = f32::from_bits(bits);
                v.extend([x, -x]);
            }
        }
        let x = two23 - k as f32 * 0.5;
        v.extend([x, -x]);
    }
    // every half-integer and quarter in [-64, 64]
    v.extend((-256..=256).map(|i| i as f32 * 0.25));
    // a stride through the whole bit space, and random values near integers
    v.extend((0..=u32::MAX).step_by(4099).map(f32::from_bits));
    let mut rng = Rng(0x000f_100f);
    for _ in 0..50_000 {
        let n = rng.uniform(-1e7, 1e7).round();
        v.push((n + rng.uniform(-1e-3, 1e-3)) as f32);
    }
    v
}

fn check(isa: &str, k: &Kernels, op: MapOp, r: Rounding, x: &[f32]) {
    for w in Width::ALL {
        let out = k.run(op, w, x, None);
        for (i, &xi) in x.iter().enumerate() {
            let want = reference(r, xi);
            let ok = if want.is_nan() {
                out[i].is_nan()
            } else {
                out[i].to_bits() == want.to_bits()
            };
            assert!(
                ok,
                "{isa} {op:?} {w:?}: f({xi:e} = {:#x}) = {:e}, want {want:e}",
                xi.to_bits(),
                out[i]
            );
        }
    }
}

const MODES: [Rounding; 4] = [
    Rounding::Floor,
    Rounding::Ceil,
    Rounding::Trunc,
    Rounding::Nearest,
];

#[test]
fn native_and_fallback_rounding_are_bit_exact() {
    let x = inputs();
    let ops: Vec<MapOp> = MODES
        .iter()
        .flat_map(|&r| [MapOp::Round(r), MapOp::RoundFallback(r)])
        .collect();
    for (isa, t) in targets() {
        // Compiling at all proves no libcall: the JIT wrapper rejects libcall relocations.
        let k = Kernels::compile(&t, &[], &ops);
        for r in MODES {
            check(isa, &k, MapOp::Round(r), r, &x);
            check(isa, &k, MapOp::RoundFallback(r), r, &x);
        }
    }
}
