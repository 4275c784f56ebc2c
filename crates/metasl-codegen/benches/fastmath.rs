//! ns per element of the fast-math kernels (f32x4 and scalar JIT code) against Rust's `f32`
//! std functions (libm), over the same L1-resident arrays, in one run; and of precise mode at
//! `f32x4`, inline (`vecmath`, group `precise_<fn>/vecmath_f32x4`) against four libm calls per
//! vector (`libm_f32x4`).
//!
//! `CARGO_TARGET_DIR=/work/target-codegen cargo bench -p metasl-codegen --bench fastmath`
//! Criterion reports time per iteration of `N` elements and the throughput in elements/s.

#![allow(unsafe_code)]
// criterion_group! generates an undocumented public function.
#![allow(missing_docs)]

#[path = "../tests/it/support.rs"]
mod common;

use std::hint::black_box;
use std::time::Duration;

use common::{Kernels, Rng, symbols};
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use metasl_codegen::fastmath::FastFn;
use metasl_codegen::jit::Jit;
use metasl_codegen::kernel::{MapOp, define_map_kernel};
use metasl_codegen::precise::PreciseFn;
use metasl_codegen::vecmath;
use metasl_codegen::{CodegenOptions, Target, Width};

/// Elements per iteration: 3 arrays of 16 KiB, resident in L1/L2.
const N: usize = 4096;

fn inputs(f: FastFn) -> (Vec<f32>, Option<Vec<f32>>) {
    let mut rng = Rng(0xbe_c4);
    let mut uni = |lo: f64, hi: f64| {
        (0..N)
            .map(|_| rng.uniform(lo, hi) as f32)
            .collect::<Vec<_>>()
    };
    match f {
        FastFn::Sin | FastFn::Exp => (uni(-10.0, 10.0), None),
        FastFn::Log => (uni(1e-3, 1e3), None),
        FastFn::Pow => (uni(0.01, 100.0), Some(uni(-4.0, 4.0))),
        _ => unreachable!("not benchmarked"),
    }
}

fn std_fn(f: FastFn, x: &[f32], y: Option<&[f32]>, out: &mut [f32]) {
    match (f, y) {
        (FastFn::Sin, _) => x.iter().zip(out).for_each(|(a, o)| *o = a.sin()),
        (FastFn::Exp, _) => x.iter().zip(out).for_each(|(a, o)| *o = a.exp()),
        (FastFn::Log, _) => x.iter().zip(out).for_each(|(a, o)| *o = a.ln()),
        (FastFn::Pow, Some(y)) => x
            .iter()
            .zip(y)
            .zip(out)
            .for_each(|((a, b), o)| *o = a.powf(*b)),
        _ => unreachable!("not benchmarked"),
    }
}

fn bench(c: &mut Criterion) {
    let target = Target::host_jit(&CodegenOptions::default()).expect("host target");
    eprintln!("target: {}", target.features());
    let fns = [FastFn::Sin, FastFn::Exp, FastFn::Log, FastFn::Pow];
    let ops: Vec<MapOp> = fns.iter().map(|&f| MapOp::Fast(f)).collect();
    let k = Kernels::compile(&target, &[], &ops);
    for f in fns {
        let (x, y) = inputs(f);
        let mut g = c.benchmark_group(f.name());
        g.throughput(Throughput::Elements(N as u64));
        for (label, w) in [("jit_f32x4", Width::X4), ("jit_scalar", Width::Scalar)] {
            let run = k.runner(MapOp::Fast(f), w);
            let mut out = vec![0.0f32; N];
            g.bench_function(label, |b| {
                b.iter(|| run(black_box(&x), y.as_deref(), &mut out));
            });
        }
        let mut out = vec![0.0f32; N];
        g.bench_function("rust_std", |b| {
            b.iter(|| std_fn(f, black_box(&x), y.as_deref(), &mut out));
        });
        g.finish();
    }
}

fn precise_inputs(f: PreciseFn) -> (Vec<f32>, Option<Vec<f32>>) {
    let mut rng = Rng(0xbe_c5);
    let mut uni = |lo: f64, hi: f64| {
        (0..N)
            .map(|_| rng.uniform(lo, hi) as f32)
            .collect::<Vec<_>>()
    };
    match f {
        PreciseFn::Sin | PreciseFn::Cos | PreciseFn::Tan => (uni(-100.0, 100.0), None),
        PreciseFn::Asin | PreciseFn::Acos => (uni(-1.0, 1.0), None),
        PreciseFn::Atan => (uni(-10.0, 10.0), None),
        PreciseFn::Atan2 => (uni(-10.0, 10.0), Some(uni(-10.0, 10.0))),
        PreciseFn::Exp => (uni(-80.0, 80.0), None),
        PreciseFn::Exp2 => (uni(-120.0, 120.0), None),
        PreciseFn::Log | PreciseFn::Log2 | PreciseFn::Log10 => (uni(1e-3, 1e3), None),
        PreciseFn::Pow => (uni(0.01, 100.0), Some(uni(-4.0, 4.0))),
        PreciseFn::Fmod => (uni(-1e3, 1e3), Some(uni(0.1, 10.0))),
    }
}

/// Precise mode at f32x4: the inline vector functions against the per-lane libm calls.
fn precise(c: &mut Criterion) {
    let target = Target::host_jit(&CodegenOptions::default()).expect("host target");
    let fns: Vec<PreciseFn> = PreciseFn::ALL
        .into_iter()
        .filter(|&f| vecmath::supports(f))
        .collect();
    let ops: Vec<MapOp> = fns
        .iter()
        .flat_map(|&f| [MapOp::Precise(f), MapOp::VecPrecise(f)])
        .collect();
    let k = Kernels::compile(&target, &symbols(), &ops);
    for f in fns {
        let (x, y) = precise_inputs(f);
        let mut g = c.benchmark_group(format!("precise_{}", f.symbol().name));
        g.throughput(Throughput::Elements(N as u64));
        for (label, op) in [
            ("libm_f32x4", MapOp::Precise(f)),
            ("vecmath_f32x4", MapOp::VecPrecise(f)),
        ] {
            let run = k.runner(op, Width::X4);
            let mut out = vec![0.0f32; N];
            g.bench_function(label, |b| {
                b.iter(|| run(black_box(&x), y.as_deref(), &mut out));
            });
        }
        g.finish();
    }
}

/// Code generation cost of one kernel (f32x4 loop plus scalar tail): new JIT module, CLIF
/// construction, compilation, finalization, at the default and the fast-compile tier.
fn compile_time(c: &mut Criterion) {
    let mut g = c.benchmark_group("compile");
    for (tier, opts) in [
        ("speed", CodegenOptions::default()),
        ("fast_compile", CodegenOptions::fast_compile()),
    ] {
        let target = Target::host_jit(&opts).expect("host target");
        for f in [FastFn::Sin, FastFn::Pow] {
            g.bench_function(format!("{}_{tier}", f.name()), |b| {
                b.iter(|| {
                    let mut jit = Jit::new(&target, &[]).expect("jit");
                    define_map_kernel(&mut jit, "k", MapOp::Fast(f), Width::X4).expect("kernel");
                    let module = jit.finalize().expect("finalize").into_module();
                    // SAFETY: no pointer into this module was taken, so nothing dangles.
                    unsafe { module.free_memory() };
                });
            });
        }
    }
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2))
        .sample_size(30);
    targets = bench, precise, compile_time
}
criterion_main!(benches);
