//! Emitting the same float code at two widths: scalar `f32` or four `f32x4` lanes.
//!
//! MetaSL kernels run either one point at a time or four points (a 2x2 quad, or four
//! independent points) per `f32x4` value. The stdlib emitters are written once against [`Emit`]
//! and instantiated at either [`Width`]; every helper here produces the same per-lane IEEE result
//! at both widths, so scalar and vector kernels agree bit for bit.
//!
//! The helpers hide the places where Cranelift's scalar and vector rules differ (see the
//! Cranelift 0.135 notes):
//! - A comparison yields an `i8` boolean for scalars but an `i32x4` lane mask for vectors, and
//!   `select` only takes a scalar condition; vector selection is `bitselect` on the mask
//!   bitcast to the operand type. [`Mask`] carries either form.
//! - `fcopysign` is unsupported on vectors, so sign manipulation is done with integer bit masks.
//! - `fmin`/`fmax` have IEEE-754-2019 NaN semantics and lower to long sequences; shading
//!   languages want `a < b ? a : b`, which Cranelift pattern-matches to a single `minss`/`minps`.
//! - `fma` and `floor`/`ceil`/`trunc`/`nearest` turn into libm libcalls on x86 without FMA+AVX
//!   or SSE4.1; [`Emit`] consults [`Features`] and emits inline sequences instead, so this
//!   module never produces a libcall.
//! - `fcmp one`/`ueq` are unsupported on vectors; [`FloatCmp`] does not offer them.

use cranelift_codegen::ir::condcodes::{FloatCC, IntCC};
use cranelift_codegen::ir::{ConstantData, InstBuilder, MemFlagsData, Type, Value, types};
use cranelift_frontend::FunctionBuilder;

use crate::isa::Features;

/// The width a piece of float code is emitted at.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Width {
    /// One `f32` (integers: `i32`).
    Scalar,
    /// Four `f32` lanes in an `f32x4` (integers: `i32x4`).
    X4,
}

impl Width {
    /// Both widths, for tests and table-driven code.
    pub const ALL: [Width; 2] = [Width::Scalar, Width::X4];

    /// Number of lanes.
    pub fn lanes(self) -> usize {
        match self {
            Width::Scalar => 1,
            Width::X4 => 4,
        }
    }

    /// The float type: `f32` or `f32x4`.
    pub fn float_ty(self) -> Type {
        match self {
            Width::Scalar => types::F32,
            Width::X4 => types::F32X4,
        }
    }

    /// The integer type with the same lane layout: `i32` or `i32x4`.
    pub fn int_ty(self) -> Type {
        match self {
            Width::Scalar => types::I32,
            Width::X4 => types::I32X4,
        }
    }

    /// The type comparisons produce: `i8` (0 or 1) or `i32x4` (0 or all ones per lane).
    pub fn mask_ty(self) -> Type {
        match self {
            Width::Scalar => types::I8,
            Width::X4 => types::I32X4,
        }
    }
}

/// The result of a comparison at some width; see [`Width::mask_ty`].
///
/// Scalar selection stays a Cranelift `select`, which x64 lowers to a compare and a short
/// conditional branch (except the min/max pattern). Computing scalars in lane 0 of vector
/// registers with `bitselect` instead was tried and rejected: every `scalar_to_vector` costs
/// two instructions (scalar `sin` grew from 79 to 113 machine instructions), and scalar `pow`
/// ran slower even on random inputs where the branches mispredict (crate README).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Mask(pub Value);

/// Float comparisons that lower at both widths. `ne` is C's `!=` (true when unordered);
/// Cranelift's `one`/`ueq` are left out because x64 cannot lower them on vectors.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum FloatCmp {
    /// `a == b` (false if either is NaN).
    Eq,
    /// `a != b` (true if either is NaN).
    Ne,
    /// `a < b`.
    Lt,
    /// `a <= b`.
    Le,
    /// `a > b`.
    Gt,
    /// `a >= b`.
    Ge,
    /// Either operand is NaN.
    Unordered,
}

impl FloatCmp {
    fn cc(self) -> FloatCC {
        match self {
            FloatCmp::Eq => FloatCC::Equal,
            FloatCmp::Ne => FloatCC::NotEqual,
            FloatCmp::Lt => FloatCC::LessThan,
            FloatCmp::Le => FloatCC::LessThanOrEqual,
            FloatCmp::Gt => FloatCC::GreaterThan,
            FloatCmp::Ge => FloatCC::GreaterThanOrEqual,
            FloatCmp::Unordered => FloatCC::Unordered,
        }
    }
}

const SIGN_BIT: i32 = i32::MIN; // 0x8000_0000
const ABS_MASK: i32 = i32::MAX; // 0x7fff_ffff
/// 2^23: from here on every f32 is an integer.
const TWO_POW_23: f32 = 8_388_608.0;

/// The constant-pool handle of `bytes` (one per distinct value: GVN then merges equal `vconst`s).
///
/// A handle per use was tried (x64 never folds a `vconst` into its user's memory operand, and a merged
/// constant stays live across the kernel, where phong's quad kernel spilled many), and rejected: the
/// egraph hoists each copy out of loops all the same, and marble's quad kernel ran 27 % slower.
pub(crate) fn pool_constant(
    b: &mut FunctionBuilder<'_>,
    bytes: Vec<u8>,
) -> cranelift_codegen::ir::Constant {
    b.func.dfg.constants.insert(ConstantData::from(bytes))
}

/// A [`FunctionBuilder`] positioned in a block, plus the width and target features to emit at.
///
/// All value-producing helpers take operands of `width.float_ty()` (floats) or
/// `width.int_ty()` (integers) and return the same.
pub struct Emit<'a, 'b> {
    /// The builder; lowering code may use it directly for anything not covered here.
    pub b: &'a mut FunctionBuilder<'b>,
    /// Width of the emitted values.
    pub width: Width,
    /// Target features that select instruction sequences.
    pub features: Features,
}

impl<'a, 'b> Emit<'a, 'b> {
    /// Wraps a builder.
    pub fn new(b: &'a mut FunctionBuilder<'b>, width: Width, features: Features) -> Self {
        Emit { b, width, features }
    }

    // ---- constants -------------------------------------------------------------------------

    /// `v` in every lane.
    pub fn splat_const(&mut self, v: f32) -> Value {
        match self.width {
            Width::Scalar => self.b.ins().f32const(v),
            Width::X4 => self.vconst_bits(v.to_bits()),
        }
    }

    /// Integer `v` in every lane.
    pub fn splat_iconst(&mut self, v: i32) -> Value {
        match self.width {
            Width::Scalar => self.b.ins().iconst(types::I32, i64::from(v)),
            // Bit pattern is the same; the vconst type decides the interpretation.
            Width::X4 => {
                let c = self.pool_splat(v as u32);
                self.b.ins().vconst(types::I32X4, c)
            }
        }
    }

    fn pool_splat(&mut self, bits: u32) -> cranelift_codegen::ir::Constant {
        let bytes: Vec<u8> = std::iter::repeat_n(bits.to_le_bytes(), 4)
            .flatten()
            .collect();
        pool_constant(self.b, bytes)
    }

    fn vconst_bits(&mut self, bits: u32) -> Value {
        // A constant-pool load: beats iconst + movd + pshufd.
        let c = self.pool_splat(bits);
        self.b.ins().vconst(types::F32X4, c)
    }

    /// Broadcasts a scalar `f32` value to the width (identity for scalars).
    pub fn splat(&mut self, scalar: Value) -> Value {
        match self.width {
            Width::Scalar => scalar,
            Width::X4 => self.b.ins().splat(types::F32X4, scalar),
        }
    }

    // ---- float arithmetic ------------------------------------------------------------------

    /// `a + b`.
    pub fn fadd(&mut self, a: Value, b: Value) -> Value {
        self.b.ins().fadd(a, b)
    }

    /// `a - b`.
    pub fn fsub(&mut self, a: Value, b: Value) -> Value {
        self.b.ins().fsub(a, b)
    }

    /// `a * b`.
    pub fn fmul(&mut self, a: Value, b: Value) -> Value {
        self.b.ins().fmul(a, b)
    }

    /// `a / b`.
    pub fn fdiv(&mut self, a: Value, b: Value) -> Value {
        self.b.ins().fdiv(a, b)
    }

    /// Correctly rounded square root (native at both widths).
    pub fn sqrt(&mut self, a: Value) -> Value {
        self.b.ins().sqrt(a)
    }

    /// `a * b + c`: one fused `fma` when the target has it natively, else `fmul` then `fadd`
    /// (two roundings). The choice depends only on the target, so both widths agree.
    pub fn mul_add(&mut self, a: Value, b: Value, c: Value) -> Value {
        if self.features.native_fma() {
            self.b.ins().fma(a, b, c)
        } else {
            let p = self.b.ins().fmul(a, b);
            self.b.ins().fadd(p, c)
        }
    }

    /// `a * b + k` with a constant `k`.
    pub fn mul_add_const(&mut self, a: Value, b: Value, k: f32) -> Value {
        let k = self.splat_const(k);
        self.mul_add(a, b, k)
    }

    /// `a * k` with a constant `k`.
    pub fn fmul_const(&mut self, a: Value, k: f32) -> Value {
        let k = self.splat_const(k);
        self.fmul(a, k)
    }

    /// `a + k` with a constant `k`.
    pub fn fadd_const(&mut self, a: Value, k: f32) -> Value {
        let k = self.splat_const(k);
        self.fadd(a, k)
    }

    /// Horner evaluation of `c[0]*x^(n-1) + ... + c[n-1]` (highest coefficient first) with
    /// [`Emit::mul_add`]. An empty coefficient list is the zero polynomial.
    pub fn horner(&mut self, x: Value, coeffs: &[f32]) -> Value {
        let Some((first, rest)) = coeffs.split_first() else {
            return self.splat_const(0.0);
        };
        let mut acc = self.splat_const(*first);
        for &c in rest {
            acc = self.mul_add_const(acc, x, c);
        }
        acc
    }

    // ---- bits ----------------------------------------------------------------------------

    /// Reinterprets floats as integers of the same lane layout.
    pub fn to_bits(&mut self, f: Value) -> Value {
        let ty = self.width.int_ty();
        self.b.ins().bitcast(ty, MemFlagsData::new(), f)
    }

    /// Reinterprets integers as floats of the same lane layout.
    pub fn from_bits(&mut self, i: Value) -> Value {
        let ty = self.width.float_ty();
        self.b.ins().bitcast(ty, MemFlagsData::new(), i)
    }

    /// `|a|` by clearing the sign bit (also for NaN).
    pub fn abs(&mut self, a: Value) -> Value {
        let bits = self.to_bits(a);
        let m = self.splat_iconst(ABS_MASK);
        let r = self.b.ins().band(bits, m);
        self.from_bits(r)
    }

    /// `-a` by flipping the sign bit (also for NaN and zero).
    pub fn neg(&mut self, a: Value) -> Value {
        let bits = self.to_bits(a);
        let m = self.splat_iconst(SIGN_BIT);
        let r = self.b.ins().bxor(bits, m);
        self.from_bits(r)
    }

    /// The magnitude of `mag` with the sign of `sign` (C `copysignf`), with `band`/`bor`
    /// because `fcopysign` does not lower on x64 vectors.
    pub fn copysign(&mut self, mag: Value, sign: Value) -> Value {
        let mb = self.to_bits(mag);
        let sb = self.to_bits(sign);
        let am = self.splat_iconst(ABS_MASK);
        let sm = self.splat_iconst(SIGN_BIT);
        let m = self.b.ins().band(mb, am);
        let s = self.b.ins().band(sb, sm);
        let r = self.b.ins().bor(m, s);
        self.from_bits(r)
    }

    /// `a` with its sign bit flipped where `sign` has its sign bit set: `a * sign(sign)`
    /// without a multiply, exact for every input.
    pub fn xor_sign(&mut self, a: Value, sign: Value) -> Value {
        let ab = self.to_bits(a);
        let sb = self.to_bits(sign);
        let sm = self.splat_iconst(SIGN_BIT);
        let s = self.b.ins().band(sb, sm);
        let r = self.b.ins().bxor(ab, s);
        self.from_bits(r)
    }

    // ---- integers ------------------------------------------------------------------------

    /// Integer `a + b` (wrapping).
    pub fn iadd(&mut self, a: Value, b: Value) -> Value {
        self.b.ins().iadd(a, b)
    }

    /// Integer `a - b` (wrapping).
    pub fn isub(&mut self, a: Value, b: Value) -> Value {
        self.b.ins().isub(a, b)
    }

    /// Integer `a + k` (wrapping).
    pub fn iadd_const(&mut self, a: Value, k: i32) -> Value {
        let k = self.splat_iconst(k);
        self.b.ins().iadd(a, k)
    }

    /// Bitwise and with a constant.
    pub fn band_const(&mut self, a: Value, k: i32) -> Value {
        let k = self.splat_iconst(k);
        self.b.ins().band(a, k)
    }

    /// Bitwise or with a constant.
    pub fn bor_const(&mut self, a: Value, k: i32) -> Value {
        let k = self.splat_iconst(k);
        self.b.ins().bor(a, k)
    }

    /// Bitwise xor.
    pub fn bxor(&mut self, a: Value, b: Value) -> Value {
        self.b.ins().bxor(a, b)
    }

    // The shift amount is always a scalar i32: x64 lowers vector shifts by a scalar count, and
    // the `*_imm` builder helpers would materialise the count at the vector type.
    fn shift_amount(&mut self, n: u8) -> Value {
        debug_assert!(n < 32);
        self.b.ins().iconst(types::I32, i64::from(n))
    }

    /// Logical shift left by `n < 32`.
    pub fn ishl(&mut self, a: Value, n: u8) -> Value {
        let n = self.shift_amount(n);
        self.b.ins().ishl(a, n)
    }

    /// Logical shift right by `n < 32`.
    pub fn ushr(&mut self, a: Value, n: u8) -> Value {
        let n = self.shift_amount(n);
        self.b.ins().ushr(a, n)
    }

    /// Arithmetic shift right by `n < 32`.
    pub fn sshr(&mut self, a: Value, n: u8) -> Value {
        let n = self.shift_amount(n);
        self.b.ins().sshr(a, n)
    }

    /// Signed integer to float (round to nearest even).
    pub fn int_to_float(&mut self, i: Value) -> Value {
        let ty = self.width.float_ty();
        self.b.ins().fcvt_from_sint(ty, i)
    }

    /// Float to signed integer, truncating, saturating at the `i32` range, NaN gives 0
    /// (MetaSL's defined conversion).
    pub fn float_to_int_sat(&mut self, f: Value) -> Value {
        let ty = self.width.int_ty();
        self.b.ins().fcvt_to_sint_sat(ty, f)
    }

    // ---- comparisons and selection -----------------------------------------------------------

    /// Float comparison.
    pub fn fcmp(&mut self, cmp: FloatCmp, a: Value, b: Value) -> Mask {
        Mask(self.b.ins().fcmp(cmp.cc(), a, b))
    }

    /// Float comparison against a constant.
    pub fn fcmp_const(&mut self, cmp: FloatCmp, a: Value, k: f32) -> Mask {
        let k = self.splat_const(k);
        self.fcmp(cmp, a, k)
    }

    /// Integer comparison.
    pub fn icmp(&mut self, cc: IntCC, a: Value, b: Value) -> Mask {
        Mask(self.b.ins().icmp(cc, a, b))
    }

    /// Integer comparison against a constant.
    pub fn icmp_const(&mut self, cc: IntCC, a: Value, k: i32) -> Mask {
        let k = self.splat_iconst(k);
        self.icmp(cc, a, k)
    }

    /// Whether any lane of the mask is set, as an `i8` boolean for `brif`.
    pub fn mask_any(&mut self, m: Mask) -> Value {
        match self.width {
            Width::Scalar => m.0,
            Width::X4 => self.b.ins().vany_true(m.0),
        }
    }

    /// Whether every lane of the mask is set, as an `i8` boolean for `brif`.
    pub fn mask_all(&mut self, m: Mask) -> Value {
        match self.width {
            Width::Scalar => m.0,
            Width::X4 => self.b.ins().vall_true(m.0),
        }
    }

    /// Lane-wise `a && b`.
    pub fn mask_and(&mut self, a: Mask, b: Mask) -> Mask {
        Mask(self.b.ins().band(a.0, b.0))
    }

    /// Lane-wise `a || b`.
    pub fn mask_or(&mut self, a: Mask, b: Mask) -> Mask {
        Mask(self.b.ins().bor(a.0, b.0))
    }

    /// Lane-wise `!a`.
    pub fn mask_not(&mut self, a: Mask) -> Mask {
        match self.width {
            // A scalar mask is 0 or 1; `bnot` would give 0xff/0xfe, both "true".
            Width::Scalar => {
                let one = self.b.ins().iconst(types::I8, 1);
                Mask(self.b.ins().bxor(a.0, one))
            }
            Width::X4 => Mask(self.b.ins().bnot(a.0)),
        }
    }

    /// Lane-wise `mask ? a : b` for float operands.
    pub fn select(&mut self, mask: Mask, a: Value, b: Value) -> Value {
        match self.width {
            Width::Scalar => self.b.ins().select(mask.0, a, b),
            Width::X4 => {
                // bitselect needs the mask in the operand type.
                let m = self
                    .b
                    .ins()
                    .bitcast(types::F32X4, MemFlagsData::new(), mask.0);
                self.b.ins().bitselect(m, a, b)
            }
        }
    }

    /// Lane-wise `mask ? a : b` for integer operands.
    pub fn select_int(&mut self, mask: Mask, a: Value, b: Value) -> Value {
        match self.width {
            Width::Scalar => self.b.ins().select(mask.0, a, b),
            Width::X4 => self.b.ins().bitselect(mask.0, a, b),
        }
    }

    /// Lane-wise `mask ? k : b` with a constant `k`.
    pub fn select_const(&mut self, mask: Mask, k: f32, b: Value) -> Value {
        let k = self.splat_const(k);
        self.select(mask, k, b)
    }

    /// HLSL/MetaSL `min`: `a < b ? a : b` (returns `b` when either is NaN). Emitted in the
    /// compare+select form that Cranelift matches to one `minss`/`minps`.
    pub fn fmin_hlsl(&mut self, a: Value, b: Value) -> Value {
        let m = self.fcmp(FloatCmp::Lt, a, b);
        self.select(m, a, b)
    }

    /// HLSL/MetaSL `max`: `a > b ? a : b` (returns `b` when either is NaN); one
    /// `maxss`/`maxps`.
    pub fn fmax_hlsl(&mut self, a: Value, b: Value) -> Value {
        // Written as `b < a` (same truth table as `a > b`, NaN included): the form Cranelift
        // matches to `maxss`/`maxps`; `a > b` gives a branch at scalar width.
        let m = self.fcmp(FloatCmp::Lt, b, a);
        self.select(m, a, b)
    }

    /// Clamps `x` to `[lo, hi]` but lets NaN through unchanged (`min`/`max` would replace it),
    /// which the math functions need to propagate NaN inputs.
    pub fn clamp_keep_nan(&mut self, x: Value, lo: f32, hi: f32) -> Value {
        let lo_v = self.splat_const(lo);
        let below = self.fcmp(FloatCmp::Lt, x, lo_v);
        let x = self.select(below, lo_v, x);
        let hi_v = self.splat_const(hi);
        let above = self.fcmp(FloatCmp::Gt, x, hi_v);
        self.select(above, hi_v, x)
    }

    // ---- rounding ------------------------------------------------------------------------

    /// Round toward negative infinity (C `floorf`).
    pub fn floor(&mut self, x: Value) -> Value {
        if self.features.native_rounding() {
            self.b.ins().floor(x)
        } else {
            self.round_fallback(x, Rounding::Floor)
        }
    }

    /// Round toward positive infinity (C `ceilf`).
    pub fn ceil(&mut self, x: Value) -> Value {
        if self.features.native_rounding() {
            self.b.ins().ceil(x)
        } else {
            self.round_fallback(x, Rounding::Ceil)
        }
    }

    /// Round toward zero (C `truncf`).
    pub fn trunc(&mut self, x: Value) -> Value {
        if self.features.native_rounding() {
            self.b.ins().trunc(x)
        } else {
            self.round_fallback(x, Rounding::Trunc)
        }
    }

    /// Round to nearest, ties to even (C `nearbyintf`/`rintf` in the default mode).
    pub fn nearest(&mut self, x: Value) -> Value {
        if self.features.native_rounding() {
            self.b.ins().nearest(x)
        } else {
            self.round_fallback(x, Rounding::Nearest)
        }
    }

    /// The rounding functions without SSE4.1, exact for every f32 (the libcall-free path).
    ///
    /// For `|x| >= 2^23` every float is already an integer (and NaN/inf must be returned as
    /// is), so the result is `x` itself. Below that, `fcvt_to_sint_sat` truncates exactly (the
    /// value fits in i32) and converting back is exact; floor and ceil then correct by one
    /// where truncation went the wrong way. Nearest uses `(|x| + 2^23) - 2^23`, whose addition
    /// rounds to an integer with ties to even because the sum lies in `[2^23, 2^24)` where the
    /// float spacing is 1. Finally the sign of `x` is copied onto the result so that zero
    /// results carry C's sign (`floor(-0) = -0`, `ceil(-0.5) = -0`, `trunc(-0.5) = -0`,
    /// `nearest(-0.4) = -0`); every non-zero result already has the sign of `x`.
    pub fn round_fallback(&mut self, x: Value, mode: Rounding) -> Value {
        let ax = self.abs(x);
        let small = self.fcmp_const(FloatCmp::Lt, ax, TWO_POW_23);
        let r = match mode {
            Rounding::Nearest => {
                let big = self.splat_const(TWO_POW_23);
                let s = self.fadd(ax, big);
                self.fsub(s, big)
            }
            Rounding::Trunc | Rounding::Floor | Rounding::Ceil => {
                let i = self.float_to_int_sat(x);
                let t = self.int_to_float(i);
                match mode {
                    Rounding::Trunc => t,
                    Rounding::Floor => {
                        let too_big = self.fcmp(FloatCmp::Gt, t, x);
                        let one = self.splat_const(1.0);
                        let t1 = self.fsub(t, one);
                        self.select(too_big, t1, t)
                    }
                    Rounding::Ceil => {
                        let too_small = self.fcmp(FloatCmp::Lt, t, x);
                        let one = self.splat_const(1.0);
                        let t1 = self.fadd(t, one);
                        self.select(too_small, t1, t)
                    }
                    Rounding::Nearest => unreachable!("handled above"),
                }
            }
        };
        let r = self.copysign(r, x);
        self.select(small, r, x)
    }
}

/// The four rounding modes of [`Emit::round_fallback`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Rounding {
    /// Toward negative infinity.
    Floor,
    /// Toward positive infinity.
    Ceil,
    /// Toward zero.
    Trunc,
    /// To nearest, ties to even.
    Nearest,
}
