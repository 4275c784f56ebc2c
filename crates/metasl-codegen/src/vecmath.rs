//! Precise mode at `f32x4` width without four libm calls: inline vector transcendentals.
//!
//! [`emit`] produces, for a [`PreciseFn`] at [`Width::X4`], straight-line vector code that meets
//! precise mode's contract: within 2 ulp of the correctly rounded result over the whole domain,
//! with glibc's special values (signed zeros, NaN, infinities, overflow to `inf`, gradual
//! underflow, C99's `pow` and `atan2` tables). The measured error is at most 0.531 ulp from the
//! exact value (1 ulp from the `f64` reference rounded to `f32`) over sweeps of the whole `f32`
//! range, with and without FMA (`tests/it/vecmath.rs`); the design leaves a wide margin.
//!
//! **How.** The structure is SLEEF's (Cody–Waite range reduction, polynomial kernel,
//! reconstruction, special values patched in with lane masks), but the extra precision that
//! SLEEF's 1-ulp functions get from double-float (hi+lo pairs of `f32`) arithmetic comes here
//! from real `f64` lanes: each `f32x4` is split into two `f64x2` halves (`cvtps2pd`), the core
//! runs twice at `f64x2`, and the halves are rounded back once (`cvtpd2ps`). The core's relative
//! error is at most about 2e-9 (the polynomials'; the `f64` arithmetic adds ~1e-16), which is
//! 0.034 ulp of `f32`, and the only rounding to `f32` is the final one: every result is within
//! 0.54 ulp of the exact value, correctly rounded unless the exact value lies within 0.034 ulp of
//! a rounding boundary. This was chosen over a df port because:
//! - it is exact without FMA as well: df arithmetic needs exact products (an FMA, or Dekker
//!   splitting in five more operations per product), while here no step relies on an exact
//!   product except Cody–Waite's, whose constants have trailing zero bits so the plain
//!   product is exact. [`Emit::features`] only decides whether multiply-adds are fused.
//! - overflow and underflow come out right without a scaling ladder: `f64` covers the whole
//!   `f32` range, subnormals included, so `2^k` is built directly and the final conversion
//!   rounds to `inf`, a subnormal or zero exactly once.
//! - the polynomials need only about 2^-29 relative accuracy, not SLEEF's f32-tight minimax
//!   coefficients: `tools/vecmath_fit.py` fits them (no dependencies) and states each bound.
//!
//! The cost is two copies of the core per vector plus four conversions; still no calls. The
//! `precise_*` groups of the `fastmath` bench compare it with four libm calls
//! (`docs/benchmarks.md`): the inline code is faster for every function but `pow`, by 2-3.5x
//! where glibc is slow (`tan`, `atan`, `atan2`, `log10`); glibc's table-driven `powf` stays
//! ahead of it.
//!
//! **Huge trigonometric arguments.** `sin`, `cos` and `tan` reduce with a three-part π/2 in `f64`
//! for `|x| < 2^24`. A lane beyond that (or infinite) makes the vector take a cold branch that
//! calls libm for all four lanes and keeps libm's result only in those lanes; the common path
//! contains no call, only a `ptest` and a jump. The branch needs the libm import, which is why
//! [`emit`] takes the module and the [`PreciseCalls`] cache.
//!
//! Nothing here becomes a libcall on targets without FMA or SSE4.1: `fma` is emitted only where it
//! is an instruction, `pow`'s integer test uses [`Emit::trunc`] (inline fallback), and rounding an
//! `f64` to an integer is the `1.5·2^52` addition, which also leaves the integer in the low bits
//! of the sum.

use cranelift_codegen::ir::immediates::Imm64;
use cranelift_codegen::ir::{
    ConstantData, Endianness, InstBuilder, MemFlagsData, Type, Value, condcodes::FloatCC,
    condcodes::IntCC, types,
};
use cranelift_module::Module;

use crate::precise::{PreciseCalls, PreciseFn};
use crate::width::{Emit, FloatCmp, Mask, Width};

/// Whether [`emit`] implements `f` (at [`Width::X4`]); for the others callers fall back to
/// libm per lane.
pub fn supports(f: PreciseFn) -> bool {
    !matches!(f, PreciseFn::Fmod)
}

/// Emits `f(args)` as inline `f32x4` code, or returns `None` (emitting nothing) when `e.width`
/// is [`Width::Scalar`], when `f` is not [`supports`]ed, or when `f` is `sin`, `cos` or `tan`
/// and its libm import (needed by the huge-argument branch) is not available in `calls`.
///
/// `args` are `f32x4` values: one, or two for `atan2(y, x)` and `pow(x, y)`.
pub fn emit<M: Module>(
    e: &mut Emit,
    module: &mut M,
    calls: &mut PreciseCalls,
    f: PreciseFn,
    args: &[Value],
) -> Option<Value> {
    if e.width != Width::X4 || !supports(f) {
        return None;
    }
    assert_eq!(args.len(), f.symbol().arity, "{} arity", f.symbol().name);
    let x = args[0];
    Some(match f {
        PreciseFn::Sin | PreciseFn::Cos | PreciseFn::Tan => {
            calls.func_ref(module, e, f)?;
            trig(e, module, calls, f, x)
        }
        PreciseFn::Exp => {
            // e^±200 is far outside f32 and far inside f64: clamping keeps 2^k representable.
            let xc = e.clamp_keep_nan(x, -200.0, 200.0);
            per_half(e, &[xc], |e, h| exp_half(e, h[0], false))
        }
        PreciseFn::Exp2 => {
            let xc = e.clamp_keep_nan(x, -300.0, 300.0);
            per_half(e, &[xc], |e, h| exp_half(e, h[0], true))
        }
        PreciseFn::Log | PreciseFn::Log2 | PreciseFn::Log10 => log(e, f, x),
        PreciseFn::Pow => pow(e, x, args[1]),
        PreciseFn::Atan => {
            let ax = e.abs(x);
            let t = per_half(e, &[ax], |e, h| {
                let one = dconst(e, 1.0);
                atan_core(e, h[0], one)
            });
            e.xor_sign(t, x)
        }
        PreciseFn::Asin => {
            let ax = e.abs(x);
            let t = per_half(e, &[ax], |e, h| {
                let c = sqrt_one_minus_sq(e, h[0]);
                atan_core(e, h[0], c)
            });
            e.xor_sign(t, x)
        }
        PreciseFn::Acos => per_half(e, &[x], |e, h| {
            let ax = dabs(e, h[0]);
            let c = sqrt_one_minus_sq(e, ax);
            let t = atan_core(e, c, ax);
            pi_minus_if_negative(e, h[0], t)
        }),
        PreciseFn::Atan2 => atan2(e, x, args[1]),
        PreciseFn::Fmod => unreachable!("not supported"),
    })
}

/// The largest `|n|` [`powi`] takes: at most ten `f64` roundings (five squarings, five products).
pub const POWI_MAX: i32 = 32;

/// `pow(x, n)` for an exponent `n` known at compile time to be an integer with `1 <= |n| <=`
/// [`POWI_MAX`], as four lanes: `x^|n|` by squaring and multiplying in `f64` (and `1 / x^|n|` for
/// `n < 0`), rounded to `f32` once. Each `f64` rounding adds at most 2^-53 relative error, so the
/// result is within 0.5 ulp of `f32` plus 2^-49 relative of the exact value: correctly rounded unless
/// the exact value lies that close to a rounding boundary, within 1 ulp always. C99's special values
/// come out of the arithmetic itself: `±0`, `±inf` and negative bases signed by the parity of `n`,
/// NaN staying NaN; overflow and underflow in `f64` happen only where the `f32` result is `inf` or 0
/// (the powers are monotonic in the squarings). `None` when `n` is out of range or `e` is scalar.
pub fn powi(e: &mut Emit, x: Value, n: i32) -> Option<Value> {
    if e.width != Width::X4 || n == 0 || n.unsigned_abs() > POWI_MAX as u32 {
        return None;
    }
    Some(per_half(e, &[x], |e, h| {
        let mut base = h[0];
        let mut acc: Option<Value> = None;
        let mut k = n.unsigned_abs();
        loop {
            if k & 1 == 1 {
                acc = Some(match acc {
                    None => base,
                    Some(a) => e.b.ins().fmul(a, base),
                });
            }
            k >>= 1;
            if k == 0 {
                break;
            }
            base = e.b.ins().fmul(base, base);
        }
        let p = acc.expect("n != 0");
        if n < 0 {
            let one = dconst(e, 1.0);
            e.b.ins().fdiv(one, p)
        } else {
            p
        }
    }))
}

// ---- constants ---------------------------------------------------------------------------------

/// 1.5·2^52: adding it to `|v| < 2^51` rounds `v` to an integer (ties to even) and leaves that
/// integer, two's complement, in the low bits of the sum.
const MAGIC: f64 = 6_755_399_441_055_744.0;

/// π/2 in three parts. The first two have at most 28 significant bits, so `k·PIO2_1` and
/// `k·PIO2_2` are exact for `|k| < 2^24` and the reduction loses nothing until the last part
/// (whose product error is below 2^-100). The sum is π/2 within 2^-108.
const PIO2_1: f64 = f64::from_bits(std::f64::consts::FRAC_PI_2.to_bits() & !((1u64 << 25) - 1));
const PIO2_2: f64 = std::f64::consts::FRAC_PI_2 - PIO2_1;
/// π/2 minus its nearest `f64`.
const PIO2_3: f64 = 6.123_233_995_736_766e-17;
/// From here on `sin`, `cos` and `tan` take the libm branch: `|k| < 2^24·2/π` keeps the
/// Cody–Waite products exact.
const TRIG_MAX: f32 = 16_777_216.0;

/// ln 2 in two parts; the first has 42 bits so `k·LN2_HI` is exact for the `|k| < 2^11`
/// that the argument clamps allow.
const LN2_HI: f64 = f64::from_bits(std::f64::consts::LN_2.to_bits() & !((1u64 << 11) - 1));
/// ln 2 minus its nearest `f64` is 2.319e-17.
const LN2_LO: f64 = (std::f64::consts::LN_2 - LN2_HI) + 2.319_046_813_846_299_6e-17;

// The polynomial kernels, fitted and checked by `tools/vecmath_fit.py` (which prints this block):
// near-minimax for the relative error of the final function, about 2e-9 (0.03 ulp of f32) or
// better, so that the final rounding dominates. The constant terms that make exact cases exact
// (sin 0, cos 0, e^0 = 1, ln 1) are exact.
/// `sin r = r + r·z·P(z)`, `|r| <= π/2`; max relative error 3e-11.
const SIN_WIDE_P: [f64; 5] = [
    -2.390783928466293e-08,
    2.7526547757986147e-06,
    -0.00019840892917540257,
    0.008333331316238708,
    -0.16666666631610186,
];
/// `sin r = r + r·z·P(z)`, `|r| <= π/4`; max relative error 5.5e-12.
const SIN_P: [f64; 4] = [
    2.718236287813019e-06,
    -0.00019839327016462792,
    0.008333329361838065,
    -0.16666666641421876,
];
/// `cos r = 1 + z·Q(z)`; max relative error 7.7e-11.
const COS_Q: [f64; 4] = [
    2.4389643684051315e-05,
    -0.0013886755437962578,
    0.04166662306876749,
    -0.49999999722950705,
];
/// `e^r = 1 + r·Q(r)` as one Horner chain, `|r| <= ln2/2`; max relative error 2e-09.
const EXP_P: [f64; 7] = [
    0.0013843560824803567,
    0.008374237207874998,
    0.041668007478067016,
    0.1666643031814375,
    0.4999999417347419,
    1.0000000323583331,
    1.0,
];
/// `ln m = s·(2 + z·L(z))` for log; max relative error 8.1e-10.
const LOG_L: [f64; 3] = [0.29872013783345996, 0.3997753165092994, 0.6666677645598074];
/// `ln m = s·(2 + z·L(z))` for pow; max relative error 3.6e-14.
const POW_L: [f64; 5] = [
    0.19604853758046267,
    0.22174662731026082,
    0.2857214825874849,
    0.39999995221759044,
    0.666666666771028,
];
/// `atan t = t + t·z·A(z)`, `|t| <= tan(π/8)`; max relative error 6.9e-10.
const ATAN_A: [f64; 5] = [
    -0.060831987335043615,
    0.10595904644541314,
    -0.1424383612198463,
    0.19998488794025204,
    -0.3333331549511473,
];
const TAN_PI_8: f64 = std::f64::consts::SQRT_2 - 1.0;
const TAN_3PI_8: f64 = std::f64::consts::SQRT_2 + 1.0;

// ---- f32x4 <-> two f64x2 ------------------------------------------------------------------------

/// A bitcast that may change the lane count (Cranelift then requires an explicit byte order).
fn bitcast(e: &mut Emit, ty: Type, v: Value) -> Value {
    let flags = MemFlagsData::new().with_endianness(Endianness::Little);
    e.b.ins().bitcast(ty, flags, v)
}

fn shuffle_bytes(e: &mut Emit, a: Value, b: Value, lanes: [u8; 16]) -> Value {
    let imm = e.b.func.dfg.immediates.push(ConstantData::from(&lanes[..]));
    e.b.ins().shuffle(a, b, imm)
}

/// Lanes 0-1 and lanes 2-3 of an `f32x4`, each widened exactly to `f64x2`.
fn split(e: &mut Emit, v: Value) -> [Value; 2] {
    let lo = e.b.ins().fvpromote_low(v);
    let bytes = bitcast(e, types::I8X16, v);
    // Lanes 2,3 moved down: one pshufd.
    let high = shuffle_bytes(
        e,
        bytes,
        bytes,
        [8, 9, 10, 11, 12, 13, 14, 15, 8, 9, 10, 11, 12, 13, 14, 15],
    );
    let high = bitcast(e, types::F32X4, high);
    let hi = e.b.ins().fvpromote_low(high);
    [lo, hi]
}

/// The inverse of [`split`]: each half rounded to `f32` once (`cvtpd2ps`), then concatenated
/// (`punpcklqdq`).
fn join(e: &mut Emit, [lo, hi]: [Value; 2]) -> Value {
    let a = e.b.ins().fvdemote(lo);
    let b = e.b.ins().fvdemote(hi);
    let a = bitcast(e, types::I8X16, a);
    let b = bitcast(e, types::I8X16, b);
    let ab = shuffle_bytes(
        e,
        a,
        b,
        [0, 1, 2, 3, 4, 5, 6, 7, 16, 17, 18, 19, 20, 21, 22, 23],
    );
    bitcast(e, types::F32X4, ab)
}

/// Runs `core` on the low and the high halves of `args` (all `f32x4`) and joins the results.
fn per_half(
    e: &mut Emit,
    args: &[Value],
    mut core: impl FnMut(&mut Emit, &[Value]) -> Value,
) -> Value {
    let halves: Vec<[Value; 2]> = args.iter().map(|&a| split(e, a)).collect();
    let lo: Vec<Value> = halves.iter().map(|h| h[0]).collect();
    let hi: Vec<Value> = halves.iter().map(|h| h[1]).collect();
    let rlo = core(e, &lo);
    let rhi = core(e, &hi);
    join(e, [rlo, rhi])
}

// ---- f64x2 helpers --------------------------------------------------------------------------------

fn dconst(e: &mut Emit, v: f64) -> Value {
    dconst_bits(e, types::F64X2, v.to_bits())
}

fn diconst(e: &mut Emit, v: i64) -> Value {
    dconst_bits(e, types::I64X2, v as u64)
}

fn dconst_bits(e: &mut Emit, ty: Type, bits: u64) -> Value {
    let bytes: Vec<u8> = std::iter::repeat_n(bits.to_le_bytes(), 2)
        .flatten()
        .collect();
    let c = crate::width::pool_constant(e.b, bytes);
    e.b.ins().vconst(ty, c)
}

/// `a·b + c`, fused only where `fma` is an instruction (otherwise Cranelift would call `fma`
/// per lane). No caller needs the fused rounding.
fn dmla(e: &mut Emit, a: Value, b: Value, c: Value) -> Value {
    if e.features.native_fma() {
        e.b.ins().fma(a, b, c)
    } else {
        let p = e.b.ins().fmul(a, b);
        e.b.ins().fadd(p, c)
    }
}

fn dmla_k(e: &mut Emit, a: Value, b: f64, c: Value) -> Value {
    let b = dconst(e, b);
    dmla(e, a, b, c)
}

fn dhorner(e: &mut Emit, x: Value, coeffs: &[f64]) -> Value {
    let (first, rest) = coeffs.split_first().expect("non-empty polynomial");
    let mut acc = dconst(e, *first);
    for &c in rest {
        let c = dconst(e, c);
        acc = dmla(e, acc, x, c);
    }
    acc
}

fn dbits(e: &mut Emit, v: Value) -> Value {
    e.b.ins().bitcast(types::I64X2, MemFlagsData::new(), v)
}

fn dfrom_bits(e: &mut Emit, v: Value) -> Value {
    e.b.ins().bitcast(types::F64X2, MemFlagsData::new(), v)
}

fn dabs(e: &mut Emit, v: Value) -> Value {
    e.b.ins().fabs(v)
}

/// `mask ? a : b` with an `i64x2` lane mask (all ones or zero).
fn dselect(e: &mut Emit, mask: Value, a: Value, b: Value) -> Value {
    let m = e.b.ins().bitcast(types::F64X2, MemFlagsData::new(), mask);
    e.b.ins().bitselect(m, a, b)
}

fn dfcmp(e: &mut Emit, cc: FloatCC, a: Value, b: Value) -> Value {
    e.b.ins().fcmp(cc, a, b)
}

fn dshl(e: &mut Emit, v: Value, n: i64) -> Value {
    let n = e.b.ins().iconst(types::I32, Imm64::new(n));
    e.b.ins().ishl(v, n)
}

// ---- sin, cos, tan --------------------------------------------------------------------------------

fn trig<M: Module>(
    e: &mut Emit,
    module: &mut M,
    calls: &mut PreciseCalls,
    f: PreciseFn,
    x: Value,
) -> Value {
    let ax = e.abs(x);
    // Ordered: NaN stays on the inline path, which propagates it; ±inf goes to libm (NaN).
    let big = e.fcmp_const(FloatCmp::Ge, ax, TRIG_MAX);
    let fast = per_half(e, &[x], |e, h| match f {
        PreciseFn::Tan => tan_half(e, h[0]),
        _ => sin_cos_half(e, f == PreciseFn::Cos, h[0]),
    });
    // The series' `r + r·z·P` turns -0 into +0. Below 2^-12, sin x and tan x round to x
    // (x²/3 < 2^-25 is less than half an ulp), which also keeps the sign of zero.
    let fast = if f == PreciseFn::Cos {
        fast
    } else {
        let tiny = e.fcmp_const(FloatCmp::Lt, ax, 2.441_406_3e-4);
        e.select(tiny, x, fast)
    };
    let any = e.mask_any(big);
    let slow = e.b.create_block();
    let cont = e.b.create_block();
    let res = e.b.append_block_param(cont, types::F32X4);
    e.b.ins().brif(any, slow, &[], cont, &[fast.into()]);
    e.b.set_cold_block(slow);
    e.b.switch_to_block(slow);
    let lib = calls
        .emit(module, e, f, &[x])
        .expect("import resolved before emitting");
    // Only the huge lanes take libm's value, so a lane's result never depends on its neighbours.
    let merged = e.select(big, lib, fast);
    e.b.ins().jump(cont, &[merged.into()]);
    e.b.switch_to_block(cont);
    res
}

/// `x - q·π/2` for an integer `q` with `|q| < 2^24` (exact but for the last part).
fn reduce_pio2(e: &mut Emit, x: Value, q: Value) -> Value {
    let r = dmla_k(e, q, -PIO2_1, x);
    let r = dmla_k(e, q, -PIO2_2, r);
    dmla_k(e, q, -PIO2_3, r)
}

/// `v` with its sign flipped where bit 0 of `bits` (an `i64x2`) is set.
fn flip_by_bit0(e: &mut Emit, v: Value, bits: Value) -> Value {
    let flip = dshl(e, bits, 63);
    let vb = dbits(e, v);
    let vb = e.b.ins().bxor(vb, flip);
    dfrom_bits(e, vb)
}

/// sin or cos of `|x| < 2^24` (NaN passes through) with one polynomial:
/// sin: `x = k·π + r`, `sin x = (-1)^k sin r`; cos: `x = (k + ½)·π + r`,
/// `cos x = (-1)^(k+1) sin r`; `|r| <= π/2` in both.
fn sin_cos_half(e: &mut Emit, cos: bool, x: Value) -> Value {
    let magic = dconst(e, MAGIC);
    let inv_pi = dconst(e, std::f64::consts::FRAC_1_PI);
    let u = if cos {
        // Rounding u costs nothing: any k near x/π - ½ keeps |r| within the fitted range.
        let half = dconst(e, -0.5);
        dmla(e, x, inv_pi, half)
    } else {
        e.b.ins().fmul(x, inv_pi)
    };
    let t = e.b.ins().fadd(u, magic);
    let kf = e.b.ins().fsub(t, magic);
    // q = 2k (sin) or 2k + 1 (cos) quarter turns: exact.
    let q = e.b.ins().fadd(kf, kf);
    let q = if cos {
        let one = dconst(e, 1.0);
        e.b.ins().fadd(q, one)
    } else {
        q
    };
    let r = reduce_pio2(e, x, q);
    let z = e.b.ins().fmul(r, r);
    let p = dhorner(e, z, &SIN_WIDE_P);
    let rz = e.b.ins().fmul(r, z);
    let v = dmla(e, rz, p, r);
    let k = dbits(e, t);
    let k = if cos {
        let one = diconst(e, 1);
        e.b.ins().iadd(k, one)
    } else {
        k
    };
    flip_by_bit0(e, v, k)
}

/// tan of `|x| < 2^24` (NaN passes through): `x = k·π/2 + r`, `|r| <= π/4`,
/// `tan x = sin r / cos r` for even k and `-cos r / sin r` for odd k.
fn tan_half(e: &mut Emit, x: Value) -> Value {
    let magic = dconst(e, MAGIC);
    let t = dmla_k(e, x, std::f64::consts::FRAC_2_PI, magic);
    let kf = e.b.ins().fsub(t, magic);
    let r = reduce_pio2(e, x, kf);
    let z = e.b.ins().fmul(r, r);
    let p = dhorner(e, z, &SIN_P);
    let rz = e.b.ins().fmul(r, z);
    let s = dmla(e, rz, p, r);
    let q = dhorner(e, z, &COS_Q);
    let one = dconst(e, 1.0);
    let c = dmla(e, z, q, one);

    let k = dbits(e, t);
    let one_i = diconst(e, 1);
    let zero_i = diconst(e, 0);
    let k_odd = e.b.ins().band(k, one_i);
    let odd = e.b.ins().isub(zero_i, k_odd);
    let num = dselect(e, odd, c, s);
    let den = dselect(e, odd, s, c);
    let v = e.b.ins().fdiv(num, den);
    flip_by_bit0(e, v, k)
}

// ---- exp, exp2 --------------------------------------------------------------------------------------

/// `e^x` (or `2^x`) for `|x| <= 300`, NaN passing through: `x = k·ln2 + r`, `|r| <= ln2/2`,
/// `e^r` by a polynomial, times `2^k` built in the exponent field (`|k| <= 433` is a normal
/// `f64`, so no scaling steps are needed).
fn exp_half(e: &mut Emit, x: Value, base2: bool) -> Value {
    let magic = dconst(e, MAGIC);
    let (t, r) = if base2 {
        let t = e.b.ins().fadd(x, magic);
        let kf = e.b.ins().fsub(t, magic);
        // Exact: x and k are close and both multiples of x's ulp.
        let f = e.b.ins().fsub(x, kf);
        let ln2 = dconst(e, std::f64::consts::LN_2);
        (t, e.b.ins().fmul(f, ln2))
    } else {
        let t = dmla_k(e, x, std::f64::consts::LOG2_E, magic);
        let kf = e.b.ins().fsub(t, magic);
        let r = dmla_k(e, kf, -LN2_HI, x);
        (t, dmla_k(e, kf, -LN2_LO, r))
    };
    let p = dhorner(e, r, &EXP_P);
    // (k + 1023) << 52; the 2^51 of MAGIC's significand is shifted out.
    let tb = dbits(e, t);
    let bias = diconst(e, 1023);
    let eb = e.b.ins().iadd(tb, bias);
    let eb = dshl(e, eb, 52);
    let scale = dfrom_bits(e, eb);
    e.b.ins().fmul(p, scale)
}

// ---- log, log2, log10, pow ------------------------------------------------------------------------

/// `x = 2^k · m` with `m` in `[√½, √2)` for positive finite `x` (subnormals included), by
/// integer operations on the `f32` bits (musl's reduction). Returns `(m, k as f32)`; other
/// inputs give garbage that the callers replace.
fn decompose(e: &mut Emit, x: Value) -> (Value, Value) {
    let tiny = e.fcmp_const(FloatCmp::Lt, x, f32::MIN_POSITIVE);
    let scaled = e.fmul_const(x, 33_554_432.0); // 2^25
    let xs = e.select(tiny, scaled, x);
    let minus25 = e.splat_iconst(-25);
    let zero = e.splat_iconst(0);
    let adj = e.select_int(tiny, minus25, zero);
    let bits = e.to_bits(xs);
    // Subtracting √½'s bits makes the exponent field count from √½ instead of 1.
    let ix = e.iadd_const(bits, -0x3f35_04f3);
    let k = e.sshr(ix, 23);
    let k = e.iadd(k, adj);
    let mant = e.band_const(ix, 0x007f_ffff);
    let iy = e.iadd_const(mant, 0x3f35_04f3);
    let m = e.from_bits(iy);
    let kf = e.int_to_float(k);
    (m, kf)
}

/// `ln m` for `m` in `[√½, √2)` (exactly widened from `f32`) by the atanh series (`ln m = 2 atanh s`, `s = (m-1)/(m+1)`).
fn ln_mantissa(e: &mut Emit, m: Value, coeffs: &[f64]) -> Value {
    let one = dconst(e, 1.0);
    let two = dconst(e, 2.0);
    // Exact: m has 24 bits.
    let f = e.b.ins().fsub(m, one);
    let d = e.b.ins().fadd(f, two);
    let s = e.b.ins().fdiv(f, d);
    let z = e.b.ins().fmul(s, s);
    let l = dhorner(e, z, coeffs);
    let u = dmla(e, z, l, two);
    e.b.ins().fmul(s, u)
}

fn log(e: &mut Emit, f: PreciseFn, x: Value) -> Value {
    let (m, kf) = decompose(e, x);
    let v = per_half(e, &[m, kf], |e, h| {
        let r = ln_mantissa(e, h[0], &LOG_L);
        match f {
            PreciseFn::Log => dmla_k(e, h[1], std::f64::consts::LN_2, r),
            // k is added exactly, so log2 of a power of two is exact.
            PreciseFn::Log2 => dmla_k(e, r, std::f64::consts::LOG2_E, h[1]),
            _ => {
                let l = dconst(e, std::f64::consts::LOG10_E);
                let r10 = e.b.ins().fmul(r, l);
                dmla_k(e, h[1], std::f64::consts::LOG10_2, r10)
            }
        }
    });
    let is_inf = e.fcmp_const(FloatCmp::Eq, x, f32::INFINITY);
    let v = e.select_const(is_inf, f32::INFINITY, v);
    let is_zero = e.fcmp_const(FloatCmp::Eq, x, 0.0);
    let v = e.select_const(is_zero, f32::NEG_INFINITY, v);
    // Negative and NaN inputs fail `x >= 0` (-0 passes: -inf, set above).
    let ok = e.fcmp_const(FloatCmp::Ge, x, 0.0);
    let nan = e.splat_const(f32::NAN);
    e.select(ok, v, nan)
}

fn pow(e: &mut Emit, x: Value, y: Value) -> Value {
    let ax = e.abs(x);
    let (m, kf) = decompose(e, ax);
    let r = per_half(e, &[m, kf, y], |e, h| {
        // In base 2, so that k enters exactly: for x = 2^k and integer y the exponent y·k is
        // exact and so is the result, ties at the subnormal boundary included.
        let lm = ln_mantissa(e, h[0], &POW_L);
        let l = dmla_k(e, lm, std::f64::consts::LOG2_E, h[1]);
        let w = e.b.ins().fmul(h[2], l);
        // Clamp to ±300 keeping NaN (the result is 0 or inf in f32 beyond ±150).
        let lo = dconst(e, -300.0);
        let hi = dconst(e, 300.0);
        let below = dfcmp(e, FloatCC::LessThan, w, lo);
        let w = dselect(e, below, lo, w);
        let above = dfcmp(e, FloatCC::GreaterThan, w, hi);
        let w = dselect(e, above, hi, w);
        exp_half(e, w, true)
    });

    // For x > 0 finite and y finite the core is already right (x = 1 and y = 0 give exactly
    // 1), and such vectors skip the special cases, which are a third of the code. So do lanes
    // with x = +0 and y > 0 (result +0), patched here: `pow(saturate(c), n)` has them wherever
    // `c <= 0`, which in shading is most quads.
    let xbits = e.to_bits(x);
    let x_plus_zero = e.icmp_const(IntCC::Equal, xbits, 0);
    let r = e.select_const(x_plus_zero, 0.0, r);
    let x_pos = e.fcmp_const(FloatCmp::Gt, x, 0.0);
    let y_pos = e.fcmp_const(FloatCmp::Gt, y, 0.0);
    let zero_base = e.mask_and(x_plus_zero, y_pos);
    let x_pos = e.mask_or(x_pos, zero_base);
    let x_fin = e.fcmp_const(FloatCmp::Lt, x, f32::INFINITY);
    let ay = e.abs(y);
    let y_fin = e.fcmp_const(FloatCmp::Lt, ay, f32::INFINITY);
    let ordinary = e.mask_and(x_pos, x_fin);
    let ordinary = e.mask_and(ordinary, y_fin);
    let all = e.mask_all(ordinary);
    let special = e.b.create_block();
    let cont = e.b.create_block();
    let res = e.b.append_block_param(cont, types::F32X4);
    e.b.ins().brif(all, cont, &[r.into()], special, &[]);
    e.b.switch_to_block(special);
    let r = pow_special_cases(e, x, y, r);
    e.b.ins().jump(cont, &[r.into()]);
    e.b.switch_to_block(cont);
    res
}

/// C99's cases of `pow(x, y)` patched into the core's `|x|^y`, each overriding the ones before.
fn pow_special_cases(e: &mut Emit, x: Value, y: Value, r: Value) -> Value {
    let ax = e.abs(x);
    let ty = e.trunc(y);
    let y_int = e.fcmp(FloatCmp::Eq, ty, y); // true for ±inf, false for NaN
    let ay = e.abs(y);
    let y_small = e.fcmp_const(FloatCmp::Lt, ay, 16_777_216.0);
    let yi = e.float_to_int_sat(y);
    let y_low = e.band_const(yi, 1);
    let y_odd_bit = e.icmp_const(IntCC::NotEqual, y_low, 0);
    let y_odd = e.mask_and(y_int, y_small);
    let y_odd = e.mask_and(y_odd, y_odd_bit);

    // Negative finite base: ±|x|^y for integer y, NaN otherwise.
    let neg_r = e.neg(r);
    let signed = e.select(y_odd, neg_r, r);
    let nan = e.splat_const(f32::NAN);
    let neg_base = e.select(y_int, signed, nan);
    let x_neg = e.fcmp_const(FloatCmp::Lt, x, 0.0);
    let r = e.select(x_neg, neg_base, r);

    // x = ±0 or ±inf: 0 or inf by (y < 0) xor (x == 0), signed like x when y is an odd integer.
    let x_zero = e.fcmp_const(FloatCmp::Eq, ax, 0.0);
    let x_inf = e.fcmp_const(FloatCmp::Eq, ax, f32::INFINITY);
    let y_neg = e.fcmp_const(FloatCmp::Lt, y, 0.0);
    let to_zero = Mask(e.bxor(y_neg.0, x_zero.0));
    let inf = e.splat_const(f32::INFINITY);
    let v = e.select_const(to_zero, 0.0, inf);
    let v_signed = e.copysign(v, x);
    let v = e.select(y_odd, v_signed, v);
    let x_edge = e.mask_or(x_zero, x_inf);
    let r = e.select(x_edge, v, r);

    // y = ±inf: 1 for |x| = 1, else 0 or inf by (|x| < 1) xor (y < 0).
    let y_inf = e.fcmp_const(FloatCmp::Eq, ay, f32::INFINITY);
    let x_lt1 = e.fcmp_const(FloatCmp::Lt, ax, 1.0);
    let to_zero = Mask(e.bxor(x_lt1.0, y_neg.0));
    let v = e.select_const(to_zero, 0.0, inf);
    let x_one = e.fcmp_const(FloatCmp::Eq, ax, 1.0);
    let v = e.select_const(x_one, 1.0, v);
    let r = e.select(y_inf, v, r);

    let any_nan = e.fcmp(FloatCmp::Unordered, x, y);
    let r = e.select(any_nan, nan, r);

    // pow(x, ±0) = 1 and pow(1, y) = 1, even for NaN.
    let y_zero = e.fcmp_const(FloatCmp::Eq, y, 0.0);
    let x_is_1 = e.fcmp_const(FloatCmp::Eq, x, 1.0);
    let one = e.mask_or(y_zero, x_is_1);
    e.select_const(one, 1.0, r)
}

// ---- atan, asin, acos, atan2 ---------------------------------------------------------------------

/// `atan(n/d)` in `[0, π/2]` for `n, d >= 0` (not both zero, not both infinite; NaN in either
/// gives NaN): the ratio is reduced to `|t| <= tan(π/8)` with one division,
/// `t = n/d`, `(n-d)/(n+d)` (plus π/4) or `-d/n` (plus π/2).
fn atan_core(e: &mut Emit, n: Value, d: Value) -> Value {
    let d1 = dconst(e, TAN_PI_8);
    let d1 = e.b.ins().fmul(d, d1);
    let c1 = dfcmp(e, FloatCC::LessThanOrEqual, n, d1);
    let d2 = dconst(e, TAN_3PI_8);
    let d2 = e.b.ins().fmul(d, d2);
    let c2 = dfcmp(e, FloatCC::LessThanOrEqual, n, d2);
    let n_minus_d = e.b.ins().fsub(n, d);
    let n_plus_d = e.b.ins().fadd(n, d);
    let minus_d = e.b.ins().fneg(d);
    let num = dselect(e, c2, n_minus_d, minus_d);
    let num = dselect(e, c1, n, num);
    let den = dselect(e, c2, n_plus_d, n);
    let den = dselect(e, c1, d, den);
    let zero = dconst(e, 0.0);
    let pi4 = dconst(e, std::f64::consts::FRAC_PI_4);
    let pi2 = dconst(e, std::f64::consts::FRAC_PI_2);
    let off = dselect(e, c2, pi4, pi2);
    let off = dselect(e, c1, zero, off);

    let t = e.b.ins().fdiv(num, den);
    let z = e.b.ins().fmul(t, t);
    let a = dhorner(e, z, &ATAN_A);
    let tz = e.b.ins().fmul(t, z);
    let at = dmla(e, tz, a, t);
    e.b.ins().fadd(off, at)
}

/// `√(1 - a²)` for the `f32` value `a`: `a²` is exact in `f64`, so the only errors are the
/// subtraction's and the square root's roundings. NaN for `|a| > 1`.
fn sqrt_one_minus_sq(e: &mut Emit, a: Value) -> Value {
    let one = dconst(e, 1.0);
    let a2 = e.b.ins().fmul(a, a);
    let c = e.b.ins().fsub(one, a2);
    e.b.ins().sqrt(c)
}

/// `x < 0 ? π - t : t`, rounded once. `-0` keeps `t`; the callers make that irrelevant or fix it.
fn pi_minus_if_negative(e: &mut Emit, x: Value, t: Value) -> Value {
    let zero = dconst(e, 0.0);
    let neg = dfcmp(e, FloatCC::LessThan, x, zero);
    let pi = dconst(e, std::f64::consts::PI);
    let flipped = e.b.ins().fsub(pi, t);
    dselect(e, neg, flipped, t)
}

fn atan2(e: &mut Emit, y: Value, x: Value) -> Value {
    let ay = e.abs(y);
    let ax = e.abs(x);
    let t = per_half(e, &[ay, ax, x], |e, h| {
        let t = atan_core(e, h[0], h[1]);
        pi_minus_if_negative(e, h[2], t)
    });
    // The two cases the ratio cannot express; the sign of x decides, -0 included.
    let xb = e.to_bits(x);
    let x_signed = e.icmp_const(IntCC::SignedLessThan, xb, 0);
    let pi = e.splat_const(std::f32::consts::PI);
    let zero = e.splat_const(0.0);
    let zeros_v = e.select(x_signed, pi, zero);
    let y_zero = e.fcmp_const(FloatCmp::Eq, ay, 0.0);
    let x_zero = e.fcmp_const(FloatCmp::Eq, ax, 0.0);
    let both_zero = e.mask_and(y_zero, x_zero);
    let t = e.select(both_zero, zeros_v, t);
    let three_pi4 = e.splat_const((3.0 * std::f64::consts::FRAC_PI_4) as f32);
    let pi4 = e.splat_const(std::f32::consts::FRAC_PI_4);
    let infs_v = e.select(x_signed, three_pi4, pi4);
    let y_inf = e.fcmp_const(FloatCmp::Eq, ay, f32::INFINITY);
    let x_inf = e.fcmp_const(FloatCmp::Eq, ax, f32::INFINITY);
    let both_inf = e.mask_and(y_inf, x_inf);
    let t = e.select(both_inf, infs_v, t);
    // t >= 0 (or NaN): the sign is y's.
    e.xor_sign(t, y)
}
