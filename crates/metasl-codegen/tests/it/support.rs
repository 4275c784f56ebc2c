//! Shared test support: compiling map kernels and calling them.
//!
//! This is the only test code that turns JIT code pointers into callable functions.

#![allow(unsafe_code, dead_code)]

use metasl_codegen::jit::{FinalizedJit, Jit};
use metasl_codegen::kernel::{MapOp, define_map_kernel};
use metasl_codegen::precise::{LIBM_SYMBOLS, PreciseFn};
use metasl_codegen::{CodegenOptions, Purpose, Target, Width};

/// The C signature of every map kernel.
pub type MapFn = unsafe extern "C" fn(*const f32, *const f32, *mut f32, usize);

/// A set of compiled kernels sharing one module (kept alive for the pointers).
pub struct Kernels {
    _jit: FinalizedJit,
    fns: Vec<(MapOp, Width, MapFn)>,
}

impl Kernels {
    /// Compiles `ops` at every width in one JIT module of `target`.
    pub fn compile(target: &Target, symbols: &[(&'static str, *const u8)], ops: &[MapOp]) -> Self {
        let mut jit = Jit::new(target, symbols).expect("jit");
        let mut ids = Vec::new();
        for (k, &op) in ops.iter().enumerate() {
            for w in Width::ALL {
                let name = format!("k{k}_{w:?}");
                let id = define_map_kernel(&mut jit, &name, op, w)
                    .unwrap_or_else(|e| panic!("{op:?} at {w:?}: {e}"));
                ids.push((op, w, id));
            }
        }
        let jit = jit.finalize().expect("finalize");
        let fns = ids
            .into_iter()
            .map(|(op, w, id)| {
                let p = jit.function_ptr(id).expect("defined");
                // SAFETY: `p` is the entry of a function this module compiled with the map
                // kernel signature (four pointer-sized integer arguments, no return) in the
                // target's default calling convention, which is `extern "C"` on the host.
                let f = unsafe { std::mem::transmute::<*const u8, MapFn>(p) };
                (op, w, f)
            })
            .collect();
        Kernels { _jit: jit, fns }
    }

    /// Runs `op` at `width` over `x` (and `y` for binary ops).
    pub fn run(&self, op: MapOp, width: Width, x: &[f32], y: Option<&[f32]>) -> Vec<f32> {
        let mut out = vec![f32::from_bits(0x7fc0_dead); x.len()];
        self.runner(op, width)(x, y, &mut out);
        out
    }

    /// A safe closure running `op` at `width` into a caller-provided output slice.
    pub fn runner(
        &self,
        op: MapOp,
        width: Width,
    ) -> impl Fn(&[f32], Option<&[f32]>, &mut [f32]) + '_ {
        let f = self
            .fns
            .iter()
            .find(|(o, w, _)| *o == op && *w == width)
            .map(|(_, _, f)| *f)
            .expect("kernel compiled");
        move |x, y, out| {
            assert_eq!(out.len(), x.len());
            if let Some(y) = y {
                assert_eq!(x.len(), y.len());
            }
            assert_eq!(y.is_some(), op.arity() == 2);
            let yp = y.map_or(std::ptr::null(), |y| y.as_ptr());
            // SAFETY: the kernel reads `x.len()` floats from `x` (and from `y` when binary,
            // whose length was checked), writes exactly `out.len() == x.len()` floats to `out`
            // and keeps no pointer; `out` is a unique borrow, so it overlaps neither input.
            unsafe { f(x.as_ptr(), yp, out.as_mut_ptr(), x.len()) };
        }
    }
}

/// The two ISAs every numeric test runs on: the host with detected features, and the SSE2
/// baseline (no FMA, no SSE4.1) that exercises the fallbacks.
pub fn targets() -> Vec<(&'static str, Target)> {
    let o = CodegenOptions::default();
    vec![
        ("native", Target::host_jit(&o).expect("host target")),
        (
            "baseline",
            Target::host_baseline(Purpose::Jit, &o).expect("baseline target"),
        ),
    ]
}

/// Distance in representable f32 values (0 when equal, `u64::MAX` when exactly one is NaN;
/// two NaNs are equal). `+0` and `-0` are at distance 0.
pub fn ulp_diff(a: f32, b: f32) -> u64 {
    match (a.is_nan(), b.is_nan()) {
        (true, true) => return 0,
        (true, false) | (false, true) => return u64::MAX,
        _ => {}
    }
    fn ord(x: f32) -> i64 {
        let b = x.to_bits() as i32;
        if b < 0 {
            i64::from(i32::MIN) - i64::from(b)
        } else {
            i64::from(b)
        }
    }
    (ord(a) - ord(b)).unsigned_abs()
}

/// Deterministic pseudo-random numbers (SplitMix64) so sweeps are reproducible.
pub struct Rng(pub u64);

impl Rng {
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform in `[lo, hi)`.
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        let u = (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
        lo + (hi - lo) * u
    }
}

/// `n` points evenly spaced over `[lo, hi]`, as f32.
pub fn linspace(lo: f64, hi: f64, n: usize) -> Vec<f32> {
    (0..n)
        .map(|i| (lo + (hi - lo) * i as f64 / (n - 1) as f64) as f32)
        .collect()
}

/// Every `stride`-th positive float bit pattern from `lo` to `hi` (inclusive bounds as floats):
/// a log-uniform sweep that covers every binade, subnormals included when `lo` is.
pub fn bit_sweep(lo: f32, hi: f32, stride: u32) -> Vec<f32> {
    assert!(lo >= 0.0 && hi >= lo);
    let (a, b) = (lo.to_bits(), hi.to_bits());
    (a..=b)
        .step_by(stride as usize)
        .map(f32::from_bits)
        .collect()
}

// ---- libm: the precise-mode imports and their references ----

/// The libm addresses of the precise-mode imports, from the runtime's `math_symbols()` (what a host
/// hands the JIT).
pub fn symbols() -> Vec<(&'static str, *const u8)> {
    LIBM_SYMBOLS
        .iter()
        .map(|s| {
            let address = metasl_runtime::math_symbol(s.name)
                .unwrap_or_else(|| panic!("the runtime has no `{}`", s.name));
            (s.name, address.cast::<u8>())
        })
        .collect()
}

/// `f(x[, y])` by a direct libm call through the runtime (`atan2f(x, y)`: the first argument is `y` in
/// C's order).
pub fn direct(f: PreciseFn, x: f32, y: f32) -> f32 {
    let args = [x, y];
    metasl_runtime::call_math(f.symbol().name, &args[..f.symbol().arity])
        .unwrap_or_else(|| panic!("the runtime has no `{}`", f.symbol().name))
}

/// The `f64` std function: the accuracy reference (correctly rounded after `as f32` except
/// within an `f64` ulp of an `f32` rounding boundary).
pub fn reference(f: PreciseFn, x: f64, y: f64) -> f64 {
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
