//! Fast-mode transcendentals: inline CLIF polynomial approximations at either [`Width`](crate::width::Width).
//!
//! Cranelift has no opcodes for sin, exp, log and friends, and calling libm costs a call per
//! lane (measured in `benches/fastmath.rs`, figures in the crate README). These emitters produce branch-free straight-line code from
//! [`Emit`] helpers only, so they work at scalar and `f32x4` width with bit-identical lanes, use
//! `fma` only where the target has it ([`Emit::mul_add`]), and never emit a libcall. The
//! polynomials are the Cephes single-precision minimax fits (Moshier), combined with range
//! reductions written for branch-free evaluation.
//!
//! # Accuracy
//!
//! Errors are measured against the f64 standard-library function rounded to f32 and counted in
//! ulps of f32 (distance in representable floats, so a correctly rounded result scores 0);
//! where an absolute bound is given it is `|fast - exact|` against the unrounded f64 value.
//! The figures are the maxima observed over deterministic sweeps of 0.2–0.6 million points per
//! row (linear grids plus a log-uniform sweep of bit patterns covering every binade, subnormals
//! included; random log-uniform pairs for the two-argument functions) at both widths, on an
//! FMA+AVX+SSE4.1 ISA and on the SSE2 baseline ISA (no `fma`, fallback rounding); both ISAs
//! stay within the same bounds. The integration test `tests/fastmath.rs` parses this table and
//! asserts every row, so it cannot drift from the code. For `tan` near its poles and for huge
//! `exp`/`pow` results only the ulp figure is meaningful.
//!
//! | function | domain | max ulp | max abs |
//! |---|---|---|---|
//! | sin | [-π, π] | 1 ulp | 7e-8 |
//! | sin | \|x\| <= 8192π | 2 ulp | 1e-7 |
//! | cos | [-π, π] | 1 ulp | 7.5e-8 |
//! | cos | \|x\| <= 8192π | 2 ulp | 1e-7 |
//! | tan | [-π, π] | 2 ulp | – |
//! | tan | \|x\| <= 8192π | 3 ulp | – |
//! | asin | [-1, 1] | 2 ulp | 1.4e-7 |
//! | acos | [-1, 1] | 1 ulp | 2.5e-7 |
//! | atan | all finite | 2 ulp | 1e-7 |
//! | atan2 | all finite pairs | 2 ulp | 2.5e-7 |
//! | exp | [-103.9, 88.7] | 1 ulp | – |
//! | exp2 | [-149.9, 128) | 1 ulp | – |
//! | log | (0, inf) | 1 ulp | – |
//! | log2 | (0, inf) | 1 ulp | – |
//! | log10 | (0, inf) | 2 ulp | – |
//! | pow | x in [2^-10, 2^10], \|y\| <= 4 | 3 ulp | – |
//! | pow | normal results, \|y\| <= 64 | 29 ulp | – |
//! | sqrt | (0, inf) | 0 ulp | – |
//! | rsqrt | (0, inf) | 1 ulp | – |
//!
//! # Special values
//!
//! - NaN in gives NaN out for every function (payloads are not preserved).
//! - `sin`, `tan`, `asin`, `atan`: odd, so `±0` gives `±0`. `cos(±0) = 1`.
//! - `sin`, `cos`, `tan` of `±inf` are NaN. Beyond the accuracy range `|x| <= 8192π` the
//!   Cody-Waite reduction becomes inexact: the error grows roughly as `|x|·2^-24` up to about
//!   `2^20`, and past `2^22` the result is unrelated to `sin(x)`. The reduced argument is
//!   clamped, so `sin` and `cos` stay finite and within `[-1, 1]` for every finite input.
//! - `asin`, `acos` of `|x| > 1` are NaN; `acos(1) = +0`.
//! - `atan(±inf) = ±π/2`; `atan2` follows C `atan2f` for zeros, infinities and signs
//!   (`atan2(±0, -0) = ±π`, `atan2(±inf, -inf) = ±3π/4`, ...).
//! - `exp(x)`: `+inf` for `x > 88.72` and `+inf`, `+0` for `x < -103.98` and `-inf`;
//!   subnormal results are rounded once (the scale is applied in two exact steps).
//!   `exp2` likewise at 128 and -150.
//! - `log*`: `±0 → -inf`, `x < 0 → NaN`, `+inf → +inf`; subnormal inputs are exact-scaled first.
//! - `pow(x, y) = exp2(y·log2 x)` with C's `powf` rules that matter for shaders:
//!   `pow(x, ±0) = 1` for every `x` (NaN too), `pow(1, y) = 1` for every `y`,
//!   `pow(±0, y > 0) = ±0`, `pow(±0, y < 0) = ±inf` (the sign kept for odd integer `y`), a negative
//!   base with an integer exponent `pow(-2, 3) = -8`, a finite negative base with a non-integer exponent
//!   NaN (dialect: C `powf`), `pow(±inf, y)` likewise by the sign of `y` and its parity.
//!   The error grows with `|y·log2 x|` because the absolute error of the `exp2` argument is
//!   amplified by it.
//! - `sqrt` is the native correctly rounded instruction; `rsqrt(x) = 1/sqrt(x)`
//!   (`rsqrt(±0) = ±inf`, `rsqrt(x < 0) = NaN`, `rsqrt(+inf) = 0`).

use cranelift_codegen::ir::Value;
use cranelift_codegen::ir::condcodes::IntCC;

use crate::width::{Emit, FloatCmp, Mask};

/// The fast-mode math functions.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum FastFn {
    /// `sin(x)`.
    Sin,
    /// `cos(x)`.
    Cos,
    /// `tan(x)`.
    Tan,
    /// `asin(x)`.
    Asin,
    /// `acos(x)`.
    Acos,
    /// `atan(x)`.
    Atan,
    /// `atan2(y, x)`: the first argument is `y`.
    Atan2,
    /// `e^x`.
    Exp,
    /// `2^x`.
    Exp2,
    /// Natural logarithm.
    Log,
    /// Base-2 logarithm.
    Log2,
    /// Base-10 logarithm.
    Log10,
    /// `pow(x, y)`.
    Pow,
    /// Square root (native).
    Sqrt,
    /// `1 / sqrt(x)`.
    Rsqrt,
}

impl FastFn {
    /// Every function, for table-driven code and tests.
    pub const ALL: [FastFn; 15] = [
        FastFn::Sin,
        FastFn::Cos,
        FastFn::Tan,
        FastFn::Asin,
        FastFn::Acos,
        FastFn::Atan,
        FastFn::Atan2,
        FastFn::Exp,
        FastFn::Exp2,
        FastFn::Log,
        FastFn::Log2,
        FastFn::Log10,
        FastFn::Pow,
        FastFn::Sqrt,
        FastFn::Rsqrt,
    ];

    /// Number of float arguments (1 or 2).
    pub fn arity(self) -> usize {
        match self {
            FastFn::Atan2 | FastFn::Pow => 2,
            _ => 1,
        }
    }

    /// The MetaSL name.
    pub fn name(self) -> &'static str {
        match self {
            FastFn::Sin => "sin",
            FastFn::Cos => "cos",
            FastFn::Tan => "tan",
            FastFn::Asin => "asin",
            FastFn::Acos => "acos",
            FastFn::Atan => "atan",
            FastFn::Atan2 => "atan2",
            FastFn::Exp => "exp",
            FastFn::Exp2 => "exp2",
            FastFn::Log => "log",
            FastFn::Log2 => "log2",
            FastFn::Log10 => "log10",
            FastFn::Pow => "pow",
            FastFn::Sqrt => "sqrt",
            FastFn::Rsqrt => "rsqrt",
        }
    }

    /// Emits the function on `args` (length [`FastFn::arity`]; for `atan2` `[y, x]`, for
    /// `pow` `[x, y]`).
    pub fn emit(self, e: &mut Emit, args: &[Value]) -> Value {
        assert_eq!(
            args.len(),
            self.arity(),
            "{} takes {} argument(s)",
            self.name(),
            self.arity()
        );
        match self {
            FastFn::Sin => sin(e, args[0]),
            FastFn::Cos => cos(e, args[0]),
            FastFn::Tan => tan(e, args[0]),
            FastFn::Asin => asin(e, args[0]),
            FastFn::Acos => acos(e, args[0]),
            FastFn::Atan => atan(e, args[0]),
            FastFn::Atan2 => atan2(e, args[0], args[1]),
            FastFn::Exp => exp(e, args[0]),
            FastFn::Exp2 => exp2(e, args[0]),
            FastFn::Log => log(e, args[0]),
            FastFn::Log2 => log2(e, args[0]),
            FastFn::Log10 => log10(e, args[0]),
            FastFn::Pow => pow(e, args[0], args[1]),
            FastFn::Sqrt => e.sqrt(args[0]),
            FastFn::Rsqrt => rsqrt(e, args[0]),
        }
    }
}

// ---- constants --------------------------------------------------------------------------------

/// 1.5 * 2^23: adding it to a float below 2^22 in magnitude rounds to an integer (ties to
/// even) and leaves that integer in the low mantissa bits.
const ROUND_MAGIC: f32 = 12_582_912.0;
const FRAC_2_PI: f32 = std::f32::consts::FRAC_2_PI;
/// π/2 split for Cody-Waite reduction: the first three parts have at most 10 significant bits,
/// so `k * part` is exact for `|k| <= 2^14`, i.e. `|x| <= 8192π`; the sum of the four parts
/// matches π/2 to 1.2e-18.
const PIO2_1: f32 = 1.570_312_5; // 0x3fc90000
const PIO2_2: f32 = f32::from_bits(0x39fd_c000); // 4.8398971557617188e-4
const PIO2_3: f32 = f32::from_bits(0xb42f_0000); // -1.6298145055770874e-7
const PIO2_4: f32 = f32::from_bits(0x2e85_a309); // 6.0771006282767101e-11
/// Reduced arguments are clamped to this; the reduction never exceeds π/4 + a few ulp inside
/// the accuracy range, so the clamp only acts beyond it.
const REDUCED_LIMIT: f32 = 0.8;

const PIO2_HI: f32 = std::f32::consts::FRAC_PI_2;
const PIO2_LO: f32 = -4.371_139e-8; // π/2 - PIO2_HI
const PIO4_HI: f32 = std::f32::consts::FRAC_PI_4;
const PIO4_LO: f32 = -2.185_569_4e-8;
const PI_HI: f32 = std::f32::consts::PI;
const PI_LO: f32 = -8.742_278e-8;

// Cephes sinf/cosf on [-π/4, π/4], highest degree first.
const SIN_P: [f32; 3] = [-1.951_529_6e-4, 8.332_161e-3, -1.666_665_5e-1];
const COS_P: [f32; 3] = [2.443_315_7e-5, -1.388_731_6e-3, 4.166_664_6e-2];
// Cephes tanf on [-π/4, π/4].
const TAN_P: [f32; 6] = [
    9.385_402e-3,
    3.119_922_3e-3,
    2.443_013_5e-2,
    5.341_128e-2,
    1.333_879_9e-1,
    3.333_315_7e-1,
];
// Cephes asinf on z = x^2 in [0, 0.25].
const ASIN_P: [f32; 5] = [
    4.216_32e-2,
    2.418_131e-2,
    4.547_002_6e-2,
    7.495_300_3e-2,
    1.666_675_2e-1,
];
// Cephes atanf on |t| <= tan(π/8).
const ATAN_P: [f32; 4] = [
    8.053_744_5e-2,
    -1.387_768_5e-1,
    1.997_771_1e-1,
    -3.333_295e-1,
];
const TAN_3PI_8: f32 = 2.414_213_5;
const TAN_PI_8: f32 = 0.414_213_57;

const LOG2_E: f32 = std::f32::consts::LOG2_E;
/// ln 2 split: `LN2_HI` has 9 significant bits so `k * LN2_HI` is exact for `|k| < 2^15`.
const LN2_HI: f32 = 0.693_359_4;
const LN2_LO: f32 = -2.121_944_4e-4;
// Cephes expf on [-ln2/2, ln2/2]: exp(r) = 1 + r + r^2 * P(r).
const EXP_P: [f32; 6] = [
    1.987_569_1e-4,
    1.398_199_9e-3,
    8.333_452e-3,
    4.166_579_6e-2,
    1.666_666_5e-1,
    5.0e-1,
];
// Cephes exp2f on [-0.5, 0.5]: 2^r = 1 + r * P(r).
const EXP2_P: [f32; 6] = [
    1.535_336_2e-4,
    1.339_887_4e-3,
    9.618_437e-3,
    5.550_332_5e-2,
    2.402_264_8e-1,
    6.931_472e-1,
];
// Cephes logf on f = m - 1, m in [sqrt(1/2), sqrt(2)): log(1+f) = f - f^2/2 + f^3 * P(f).
const LOG_P: [f32; 9] = [
    7.037_683_6e-2,
    -1.151_461e-1,
    1.167_699_9e-1,
    -1.242_014_1e-1,
    1.424_932_3e-1,
    -1.666_805_8e-1,
    2.000_071_4e-1,
    -2.499_999_4e-1,
    3.333_333e-1,
];
/// log2(e) - 1, so that `f * log2(e)` is formed as `f * LOG2EA + f` without losing bits.
const LOG2EA: f32 = 0.442_695_04;
// log10 splits (Cephes log10f): log10(2) = L102A + L102B, log10(e) = L10EA + L10EB.
const L102A: f32 = 3.007_812_5e-1;
const L102B: f32 = 2.487_456_6e-4;
const L10EA: f32 = 4.335_937_5e-1;
const L10EB: f32 = 7.007_319e-4;
/// Bits of sqrt(1/2) rounded: the mantissa split point for the logarithms.
const SQRT_HALF_BITS: i32 = 0x3f35_04f3;
const MIN_NORMAL: f32 = f32::MIN_POSITIVE;

// ---- shared pieces ------------------------------------------------------------------------------

/// Cody-Waite reduction by π/2: returns `(r, q)` with `x = k·π/2 + r`, `|r| <= π/4` (plus
/// rounding) and `q = k mod 4` as integer lanes.
fn reduce_pio2(e: &mut Emit, x: Value) -> (Value, Value) {
    let c = e.splat_const(FRAC_2_PI);
    let t = e.mul_add_const(x, c, ROUND_MAGIC);
    let magic = e.splat_const(ROUND_MAGIC);
    let k = e.fsub(t, magic);
    let tb = e.to_bits(t);
    let q = e.band_const(tb, 3);
    // Each k * PIO2_i (i < 4) is exact in range, so the fused and unfused forms agree there.
    let mut r = x;
    for part in [PIO2_1, PIO2_2, PIO2_3, PIO2_4] {
        let p = e.splat_const(-part);
        r = e.mul_add(k, p, r);
    }
    // k = 0 means r = x exactly; selecting x also keeps the sign of -0, which the sum above
    // loses (-0 + +0 = +0 for the parts of opposite sign).
    let k0 = e.fcmp_const(FloatCmp::Eq, k, 0.0);
    let r = e.select(k0, x, r);
    let r = e.clamp_keep_nan(r, -REDUCED_LIMIT, REDUCED_LIMIT);
    (r, q)
}

/// sin and cos of the reduced argument `r` (|r| <= π/4).
fn sin_cos_poly(e: &mut Emit, r: Value) -> (Value, Value) {
    let z = e.fmul(r, r);
    // sin: r + r*z*P(z)
    let ps = e.horner(z, &SIN_P);
    let rz = e.fmul(r, z);
    let s = e.mul_add(rz, ps, r);
    // For r = -0 the product term is +0 (P(0) < 0) and -0 + +0 = +0; keep sin(-0) = -0.
    let r0 = e.fcmp_const(FloatCmp::Eq, r, 0.0);
    let s = e.select(r0, r, s);
    // cos: 1 - z/2 + z^2*Q(z), summed small terms first
    let pc = e.horner(z, &COS_P);
    let zz = e.fmul(z, z);
    let h = e.fmul_const(z, -0.5);
    let w = e.mul_add(zz, pc, h);
    let c = e.fadd_const(w, 1.0);
    (s, c)
}

/// Picks `±sin r` / `±cos r` by quadrant: `q & 1` swaps, `q & 2` negates.
fn by_quadrant(e: &mut Emit, q: Value, s: Value, c: Value) -> Value {
    let odd = e.band_const(q, 1);
    let swap = e.icmp_const(IntCC::NotEqual, odd, 0);
    let v = e.select(swap, c, s);
    let two = e.band_const(q, 2);
    let sign = e.ishl(two, 30);
    let vb = e.to_bits(v);
    let r = e.bxor(vb, sign);
    e.from_bits(r)
}

// ---- trigonometric --------------------------------------------------------------------------

/// `sin(x)`.
pub fn sin(e: &mut Emit, x: Value) -> Value {
    let (r, q) = reduce_pio2(e, x);
    let (s, c) = sin_cos_poly(e, r);
    by_quadrant(e, q, s, c)
}

/// `cos(x)`.
pub fn cos(e: &mut Emit, x: Value) -> Value {
    let (r, q) = reduce_pio2(e, x);
    let (s, c) = sin_cos_poly(e, r);
    let q1 = e.iadd_const(q, 1);
    by_quadrant(e, q1, s, c)
}

/// `(sin(x), cos(x))` sharing one reduction.
pub fn sin_cos(e: &mut Emit, x: Value) -> (Value, Value) {
    let (r, q) = reduce_pio2(e, x);
    let (s, c) = sin_cos_poly(e, r);
    let sv = by_quadrant(e, q, s, c);
    let q1 = e.iadd_const(q, 1);
    let cv = by_quadrant(e, q1, s, c);
    (sv, cv)
}

/// `tan(x)`.
pub fn tan(e: &mut Emit, x: Value) -> Value {
    let (r, q) = reduce_pio2(e, x);
    let z = e.fmul(r, r);
    let p = e.horner(z, &TAN_P);
    let rz = e.fmul(r, z);
    let t = e.mul_add(rz, p, r);
    // Odd quadrants: tan(r + π/2) = -1/tan(r). tan has period π, so q & 2 does not matter.
    let m1 = e.splat_const(-1.0);
    let inv = e.fdiv(m1, t);
    let odd = e.band_const(q, 1);
    let swap = e.icmp_const(IntCC::NotEqual, odd, 0);
    e.select(swap, inv, t)
}

/// asin of `|x|` before the sign is applied, plus the values acos needs:
/// `(t, big)` where for `|x| <= 0.5` `t = asin|x|`, and for `|x| > 0.5`
/// `t = asin(sqrt((1-|x|)/2))` so that `asin|x| = π/2 - 2t`.
fn asin_core(e: &mut Emit, ax: Value) -> (Value, Mask) {
    let big = e.fcmp_const(FloatCmp::Gt, ax, 0.5);
    let one = e.splat_const(1.0);
    let om = e.fsub(one, ax); // exact for |x| in [0.5, 1] (Sterbenz)
    let zb = e.fmul_const(om, 0.5);
    let zs = e.fmul(ax, ax);
    let z = e.select(big, zb, zs);
    let sq = e.sqrt(z);
    let s = e.select(big, sq, ax);
    let p = e.horner(z, &ASIN_P);
    let sz = e.fmul(s, z);
    let t = e.mul_add(sz, p, s);
    (t, big)
}

/// `hi + (lo - 2t)`: the π-multiple constants minus `2t`, with the constant's rounding error
/// folded in before the final rounding.
fn const_minus_two_t(e: &mut Emit, hi: f32, lo: f32, t: Value) -> Value {
    let m2 = e.splat_const(-2.0);
    let lo_v = e.splat_const(lo);
    let a = e.mul_add(t, m2, lo_v);
    e.fadd_const(a, hi)
}

/// `asin(x)`.
pub fn asin(e: &mut Emit, x: Value) -> Value {
    let ax = e.abs(x);
    let (t, big) = asin_core(e, ax);
    let rb = const_minus_two_t(e, PIO2_HI, PIO2_LO, t);
    let r = e.select(big, rb, t);
    e.copysign(r, x)
}

/// `acos(x)`.
pub fn acos(e: &mut Emit, x: Value) -> Value {
    let ax = e.abs(x);
    let (t, big) = asin_core(e, ax);
    // |x| <= 0.5: π/2 - asin(x)
    let st = e.xor_sign(t, x);
    let lo = e.splat_const(PIO2_LO);
    let d = e.fsub(lo, st);
    let small = e.fadd_const(d, PIO2_HI);
    // x > 0.5: 2t;  x < -0.5: π - 2t
    let two_t = e.fadd(t, t);
    let neg_branch = const_minus_two_t(e, PI_HI, PI_LO, t);
    let neg = e.fcmp_const(FloatCmp::Lt, x, 0.0);
    let bigv = e.select(neg, neg_branch, two_t);
    e.select(big, bigv, small)
}

/// `base + atan(num/den)` for `|num/den| <= tan(π/8)` (plus rounding), with `base` given as a
/// hi/lo pair so the constant's rounding error is added before the final rounding.
fn atan_reduced(e: &mut Emit, num: Value, den: Value, base_hi: Value, base_lo: Value) -> Value {
    let t = e.fdiv(num, den);
    let z = e.fmul(t, t);
    let p = e.horner(z, &ATAN_P);
    let tz = e.fmul(t, z);
    let y = e.mul_add(tz, p, base_lo);
    let y = e.fadd(y, t);
    e.fadd(y, base_hi)
}

/// Octant bases for the atan reductions: `(hi, lo)` = π/2 where `big`, π/4 where `mid`, else 0.
fn atan_bases(e: &mut Emit, big: Mask, mid: Mask) -> (Value, Value) {
    let zero = e.splat_const(0.0);
    let hi = e.select_const(mid, PIO4_HI, zero);
    let hi = e.select_const(big, PIO2_HI, hi);
    let lo = e.select_const(mid, PIO4_LO, zero);
    let lo = e.select_const(big, PIO2_LO, lo);
    (hi, lo)
}

/// `atan(x)`.
pub fn atan(e: &mut Emit, x: Value) -> Value {
    let ax = e.abs(x);
    let big = e.fcmp_const(FloatCmp::Gt, ax, TAN_3PI_8);
    let mid = e.fcmp_const(FloatCmp::Gt, ax, TAN_PI_8);
    let one = e.splat_const(1.0);
    // big: π/2 + atan(-1/|x|); mid: π/4 + atan((|x|-1)/(|x|+1)); else atan(|x|/1)
    let axm1 = e.fsub(ax, one);
    let axp1 = e.fadd(ax, one);
    let num = e.select(mid, axm1, ax);
    let num = e.select_const(big, -1.0, num);
    let den = e.select(mid, axp1, one);
    let den = e.select(big, ax, den);
    let (hi, lo) = atan_bases(e, big, mid);
    let r = atan_reduced(e, num, den, hi, lo);
    e.copysign(r, x)
}

/// `atan2(y, x)` with C `atan2f` semantics for zeros, infinities and signs.
pub fn atan2(e: &mut Emit, y: Value, x: Value) -> Value {
    let ax = e.abs(x);
    let ay = e.abs(y);
    // (±inf, ±inf) would give inf/inf; its angle is that of (1, 1).
    let xinf = e.fcmp_const(FloatCmp::Eq, ax, f32::INFINITY);
    let yinf = e.fcmp_const(FloatCmp::Eq, ay, f32::INFINITY);
    let both_inf = e.mask_and(xinf, yinf);
    let one = e.splat_const(1.0);
    let ax = e.select(both_inf, one, ax);
    let ay = e.select(both_inf, one, ay);
    // Scale by an exact power of two so that the products and sums below neither overflow
    // nor lose subnormal bits; the angle depends only on the ratio.
    let m = e.fmax_hlsl(ax, ay);
    let huge = e.fcmp_const(FloatCmp::Gt, m, 1.844_674_4e19); // 2^64
    let tiny = e.fcmp_const(FloatCmp::Lt, m, 5.421_011e-20); // 2^-64
    let unit = e.splat_const(1.0);
    let sc = e.select_const(tiny, 1.844_674_4e19, unit);
    let sc = e.select_const(huge, 5.421_011e-20, sc);
    let ax = e.fmul(ax, sc);
    let ay = e.fmul(ay, sc);
    let ax_big = e.fmul_const(ax, TAN_3PI_8);
    let ax_mid = e.fmul_const(ax, TAN_PI_8);
    let big = e.fcmp(FloatCmp::Gt, ay, ax_big);
    let mid = e.fcmp(FloatCmp::Gt, ay, ax_mid);
    // big: π/2 + atan(-ax/ay); mid: π/4 + atan((ay-ax)/(ay+ax)); else atan(ay/ax)
    let d = e.fsub(ay, ax);
    let s = e.fadd(ay, ax);
    let nax = e.neg(ax);
    let num = e.select(mid, d, ay);
    let num = e.select(big, nax, num);
    let den = e.select(mid, s, ax);
    let den = e.select(big, ay, den);
    let (hi, lo) = atan_bases(e, big, mid);
    let a = atan_reduced(e, num, den, hi, lo);
    // y == 0: the angle is 0 (then π for negative x), also for x == 0 where num/den is 0/0.
    let yzero = e.fcmp_const(FloatCmp::Eq, ay, 0.0);
    let zero = e.splat_const(0.0);
    let a = e.select(yzero, zero, a);
    // Negative x, including -0: reflect to π - a.
    let xb = e.to_bits(x);
    let xneg = e.icmp_const(IntCC::SignedLessThan, xb, 0);
    let lo = e.splat_const(PI_LO);
    let r = e.fsub(lo, a);
    let r = e.fadd_const(r, PI_HI);
    let a = e.select(xneg, r, a);
    let a = e.copysign(a, y);
    // A NaN x with y == 0 went through the y == 0 override; restore NaN.
    let nan = e.fcmp(FloatCmp::Unordered, x, y);
    let nanv = e.fadd(x, y);
    e.select(nan, nanv, a)
}

// ---- exponentials ---------------------------------------------------------------------------

/// `p * 2^k` for integer lanes `k` in `[-152, 130]`, in two exact steps so that a subnormal
/// result is rounded only once and `2^128` overflows to infinity correctly.
fn scale_pow2(e: &mut Emit, p: Value, k: Value) -> Value {
    let k1 = e.sshr(k, 1);
    let k2 = e.isub(k, k1);
    let b1 = e.iadd_const(k1, 127);
    let b1 = e.ishl(b1, 23);
    let s1 = e.from_bits(b1);
    let b2 = e.iadd_const(k2, 127);
    let b2 = e.ishl(b2, 23);
    let s2 = e.from_bits(b2);
    let y = e.fmul(p, s1);
    e.fmul(y, s2)
}

/// Rounds `v` (|v| < 2^22) to the nearest integer: returns it as float and as integer lanes.
fn round_magic(e: &mut Emit, t_plus_magic: Value) -> (Value, Value) {
    let magic = e.splat_const(ROUND_MAGIC);
    let k = e.fsub(t_plus_magic, magic);
    let tb = e.to_bits(t_plus_magic);
    let ki = e.iadd_const(tb, -(ROUND_MAGIC.to_bits() as i32));
    (k, ki)
}

/// `e^x`.
pub fn exp(e: &mut Emit, x: Value) -> Value {
    // Outside [-104, 89] the result is 0 or inf anyway; clamping keeps k in scale_pow2's range.
    let xc = e.clamp_keep_nan(x, -104.0, 89.0);
    let l2e = e.splat_const(LOG2_E);
    let t = e.mul_add_const(xc, l2e, ROUND_MAGIC);
    let (k, ki) = round_magic(e, t);
    let hi = e.splat_const(-LN2_HI);
    let r = e.mul_add(k, hi, xc);
    let lo = e.splat_const(-LN2_LO);
    let r = e.mul_add(k, lo, r);
    let p = e.horner(r, &EXP_P);
    let z = e.fmul(r, r);
    let w = e.mul_add(p, z, r);
    let y = e.fadd_const(w, 1.0);
    scale_pow2(e, y, ki)
}

/// `2^x`.
pub fn exp2(e: &mut Emit, x: Value) -> Value {
    let xc = e.clamp_keep_nan(x, -151.0, 129.0);
    let t = e.fadd_const(xc, ROUND_MAGIC);
    let (k, ki) = round_magic(e, t);
    let r = e.fsub(xc, k); // exact
    exp2_reduced(e, r, ki)
}

/// `2^r * 2^k` for `|r| <= 0.5` and integer lanes `k` in `scale_pow2`'s range.
fn exp2_reduced(e: &mut Emit, r: Value, k: Value) -> Value {
    let p = e.horner(r, &EXP2_P);
    let one = e.splat_const(1.0);
    let y = e.mul_add(r, p, one);
    scale_pow2(e, y, k)
}

// ---- logarithms -----------------------------------------------------------------------------

/// Splits positive finite `x` into `x = 2^e · (1 + f)` with `1 + f` in `[sqrt(1/2), sqrt(2))`
/// and evaluates the shared polynomial part. Returns `(f, y, fe)` where
/// `log(1+f) ≈ f + y` (y holds `-f^2/2 + f^3 P(f)`) and `fe` is `e` as float.
fn log_core(e: &mut Emit, x: Value) -> (Value, Value, Value) {
    // Subnormals: scale by 2^23 (exact) and correct the exponent.
    let sub = e.fcmp_const(FloatCmp::Lt, x, MIN_NORMAL);
    let xs = e.fmul_const(x, 8_388_608.0);
    let xs = e.select(sub, xs, x);
    let m23 = e.splat_iconst(-23);
    let zero = e.splat_iconst(0);
    let eadj = e.select_int(sub, m23, zero);
    let ix = e.to_bits(xs);
    let ixo = e.iadd_const(ix, -SQRT_HALF_BITS);
    let ex = e.sshr(ixo, 23);
    let ex = e.iadd(ex, eadj);
    let mb = e.band_const(ixo, 0x007f_ffff);
    let mb = e.iadd_const(mb, SQRT_HALF_BITS);
    let m = e.from_bits(mb);
    let f = e.fadd_const(m, -1.0); // exact: m in [0.70, 1.42]
    let z = e.fmul(f, f);
    let p = e.horner(f, &LOG_P);
    let fz = e.fmul(f, z);
    // y = f^3 P(f) - f^2/2, with the halving folded into an fma where available.
    let fzp = e.fmul(fz, p);
    let mh = e.splat_const(-0.5);
    let y = e.mul_add(z, mh, fzp);
    let fe = e.int_to_float(ex);
    (f, y, fe)
}

/// Replaces the results for inputs outside `(0, inf)`: `±0 → -inf`, `+inf → +inf`,
/// negative or NaN → NaN.
fn log_specials(e: &mut Emit, x: Value, r: Value) -> Value {
    let pos = e.fcmp_const(FloatCmp::Gt, x, 0.0);
    let fin = e.fcmp_const(FloatCmp::Lt, x, f32::INFINITY);
    let ok = e.mask_and(pos, fin);
    let nan = e.splat_const(f32::NAN);
    let is0 = e.fcmp_const(FloatCmp::Eq, x, 0.0);
    let sp = e.select_const(is0, f32::NEG_INFINITY, nan);
    let isinf = e.fcmp_const(FloatCmp::Eq, x, f32::INFINITY);
    let sp = e.select_const(isinf, f32::INFINITY, sp);
    e.select(ok, r, sp)
}

/// Natural logarithm.
pub fn log(e: &mut Emit, x: Value) -> Value {
    let (f, y, fe) = log_core(e, x);
    let lo = e.splat_const(LN2_LO);
    let y = e.mul_add(fe, lo, y);
    let r = e.fadd(f, y);
    let hi = e.splat_const(LN2_HI);
    let r = e.mul_add(fe, hi, r);
    log_specials(e, x, r)
}

/// `log2(1 + f)` from [`log_core`]'s parts: `(f + y) * log2(e)` formed as
/// `(f + y) * (log2(e) - 1) + y + f` so the large part is added exactly last.
fn log2_mantissa(e: &mut Emit, f: Value, y: Value) -> Value {
    let l = e.splat_const(LOG2EA);
    let w = e.fmul(f, l);
    let w = e.mul_add(y, l, w);
    let w = e.fadd(w, y);
    e.fadd(w, f)
}

/// Base-2 logarithm.
pub fn log2(e: &mut Emit, x: Value) -> Value {
    let (f, y, fe) = log_core(e, x);
    let w = log2_mantissa(e, f, y);
    let r = e.fadd(w, fe);
    log_specials(e, x, r)
}

/// Base-10 logarithm.
pub fn log10(e: &mut Emit, x: Value) -> Value {
    let (f, y, fe) = log_core(e, x);
    let s = e.fadd(f, y);
    let w = e.fmul_const(s, L10EB);
    let a = e.splat_const(L10EA);
    let w = e.mul_add(y, a, w);
    let w = e.mul_add(f, a, w);
    let b = e.splat_const(L102B);
    let w = e.mul_add(fe, b, w);
    let c = e.splat_const(L102A);
    let r = e.mul_add(fe, c, w);
    log_specials(e, x, r)
}

/// `pow(x, y)`.
///
/// `y * log2(x)` is not formed in one rounding: with `log2 x = fe + w` (`fe` the exponent,
/// `|w| <= 1/2`) and `y = yh + yl` (`yh` the top 12 significant bits), `yh * fe` is exact and
/// is split into integer and fraction exactly, and only the small remainder `yl*fe + y*w`
/// carries rounding error. This removes the error that otherwise grows with the exponent of
/// `x`; what remains grows with `|y * w|`.
pub fn pow(e: &mut Emit, x: Value, y: Value) -> Value {
    // |x|^y first; the sign rules of C `powf` for negative bases are applied at the end.
    let ax = e.abs(x);
    let (f, yp, fe) = log_core(e, ax);
    let w = log2_mantissa(e, f, yp);
    // The plain product decides the overflow, underflow and NaN lanes.
    let l = e.fadd(w, fe);
    let l = log_specials(e, ax, l);
    let t = e.fmul(y, l);

    let ybits = e.to_bits(y);
    let yhb = e.band_const(ybits, !0xfff);
    let yh = e.from_bits(yhb);
    let yl = e.fsub(y, yh); // exact
    let a = e.fmul(yh, fe); // exact: 12 x 8 significant bits
    // Where the result is finite and non-zero, |a| <= 2|t| <= 302; the clamp only keeps the
    // other lanes inside the magic-number range (they are replaced below).
    let a = e.clamp_keep_nan(a, -400.0, 400.0);
    let ta = e.fadd_const(a, ROUND_MAGIC);
    let (ka, kai) = round_magic(e, ta);
    let ra = e.fsub(a, ka); // exact
    let yw = e.fmul(y, w);
    let c = e.mul_add(yl, fe, yw);
    let r = e.fadd(ra, c);
    let r = e.clamp_keep_nan(r, -400.0, 400.0);
    let tr = e.fadd_const(r, ROUND_MAGIC);
    let (kr, kri) = round_magic(e, tr);
    let r2 = e.fsub(r, kr); // exact
    let k = e.iadd(kai, kri);
    let p = exp2_reduced(e, r2, k);

    let over = e.fcmp_const(FloatCmp::Gt, t, 129.0);
    let p = e.select_const(over, f32::INFINITY, p);
    let under = e.fcmp_const(FloatCmp::Lt, t, -151.0);
    let p = e.select_const(under, 0.0, p);
    let nan = e.fcmp(FloatCmp::Unordered, t, t);
    let p = e.select(nan, t, p);
    // Negative bases (sign bit set, so -0 and -inf too): an odd integer exponent negates the result, a
    // non-integer one gives NaN for finite x < 0 (C `powf`).
    let xbits = e.to_bits(x);
    let negative = e.icmp_const(IntCC::SignedLessThan, xbits, 0);
    let yt = e.trunc(y);
    let y_int = e.fcmp(FloatCmp::Eq, yt, y);
    let ay = e.abs(y);
    let small = e.fcmp_const(FloatCmp::Lt, ay, 16_777_216.0);
    let yi = e.float_to_int_sat(y);
    let bit = e.band_const(yi, 1);
    let odd_bit = e.icmp_const(IntCC::NotEqual, bit, 0);
    let odd = e.mask_and(odd_bit, small);
    let odd = e.mask_and(odd, y_int);
    let flip = e.mask_and(negative, odd);
    let np = e.neg(p);
    let p = e.select(flip, np, p);
    let below = e.fcmp_const(FloatCmp::Lt, x, 0.0);
    let finite = e.fcmp_const(FloatCmp::Lt, ax, f32::INFINITY);
    let finite_negative = e.mask_and(below, finite);
    let not_int = e.mask_not(y_int);
    let bad = e.mask_and(finite_negative, not_int);
    let p = e.select_const(bad, f32::NAN, p);
    let y0 = e.fcmp_const(FloatCmp::Eq, y, 0.0);
    let x1 = e.fcmp_const(FloatCmp::Eq, x, 1.0);
    let one = e.mask_or(y0, x1);
    e.select_const(one, 1.0, p)
}

/// `1 / sqrt(x)`.
pub fn rsqrt(e: &mut Emit, x: Value) -> Value {
    let s = e.sqrt(x);
    let one = e.splat_const(1.0);
    e.fdiv(one, s)
}
