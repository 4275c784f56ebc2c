//! Operators and conversions: binary operators (with short-circuit `&&`/`||`), comparisons, integer `/`
//! and `%` without traps, matrix products, conversions between types (saturating float-to-int), float
//! division and `fmod` (exact inline forms for constant powers of two), and the float helpers the
//! builtins share (min/max, saturate, dot, multiply-add).

use crate::error::Result;
use crate::precise::PreciseFn;
use cranelift_codegen::ir::condcodes::{FloatCC, IntCC};
use cranelift_codegen::ir::{InstBuilder, Value, types};
use cranelift_module::Module;
use metasl_ir::{BinaryOp, ExprId, Scalar, Type};
use metasl_runtime::MslRuntimeTable;
use smallvec::smallvec;
use std::mem::offset_of;

use crate::lower::stmt::SPECULATION_BUDGET;
use crate::lower::values::{LaneValues, Val};
use crate::lower::{Lower, MathMode, unsupported};

/// `1 / c` when `c` is a power of two (of either sign) whose reciprocal is a normal float.
pub(super) fn exact_reciprocal(c: f32) -> Option<f32> {
    let bits = c.to_bits() & 0x7fff_ffff;
    let exponent = (bits >> 23) as i32;
    let power_of_two = bits & 0x007f_ffff == 0 && (1..=253).contains(&exponent);
    power_of_two.then(|| 1.0 / c)
}

impl<'a, 'b, 'c, M: Module> Lower<'a, 'b, 'c, M> {
    pub(super) fn binary(
        &mut self,
        op: BinaryOp,
        lhs: ExprId,
        rhs: ExprId,
        ty: &Type,
    ) -> Result<Val> {
        let (lt, rt) = (self.node_ty(lhs).clone(), self.node_ty(rhs).clone());
        let mut budget = SPECULATION_BUDGET;
        if matches!(op, BinaryOp::And | BinaryOp::Or)
            && ty.is_scalar()
            && self.speculatable(rhs, &mut budget)
        {
            // A cheap, pure right operand: evaluating it always is not observable and saves a branch.
            let a = self.scalar(lhs)?;
            let r = self.scalar(rhs)?;
            let v = if op == BinaryOp::And {
                self.b.ins().band(a, r)
            } else {
                self.b.ins().bor(a, r)
            };
            return Ok(Val::Lanes(smallvec![v]));
        }
        if matches!(op, BinaryOp::And | BinaryOp::Or) && ty.is_scalar() && self.x4() {
            let a = self.scalar(lhs)?;
            return self.quad_short_circuit(op == BinaryOp::And, a, rhs);
        }
        if matches!(op, BinaryOp::And | BinaryOp::Or) && ty.is_scalar() {
            // Short-circuit: the right operand runs only when it decides the result.
            let a = self.scalar(lhs)?;
            let (rb, merge) = (self.b.create_block(), self.b.create_block());
            self.b.append_block_param(merge, types::I8);
            if op == BinaryOp::And {
                self.b.ins().brif(a, rb, &[], merge, &[a.into()]);
            } else {
                self.b.ins().brif(a, merge, &[a.into()], rb, &[]);
            }
            self.enter(rb);
            let r = self.scalar(rhs)?;
            self.b.ins().jump(merge, &[r.into()]);
            self.enter(merge);
            return Ok(Val::Lanes(smallvec![self.b.block_params(merge)[0]]));
        }
        let a = self.expr(lhs)?;
        let b = self.expr(rhs)?;
        self.binary_values(op, a, &lt, b, &rt, ty)
    }

    pub(super) fn binary_values(
        &mut self,
        op: BinaryOp,
        a: Val,
        at: &Type,
        b: Val,
        bt: &Type,
        ty: &Type,
    ) -> Result<Val> {
        use BinaryOp::*;
        let (x, y) = (
            LaneValues::from_slice(a.lanes()),
            LaneValues::from_slice(b.lanes()),
        );
        if op == MatMul {
            return Ok(Val::Lanes((self.matmul(&x, at, &y, bt)).into()));
        }
        let n = x.len().max(y.len());
        let pick = |v: &[Value], i: usize| if v.len() == 1 { v[0] } else { v[i] };
        let s = at.scalar();
        if op.is_comparison() {
            let cmp: LaneValues = (0..n)
                .map(|i| self.compare(op, pick(&x, i), pick(&y, i), s))
                .collect();
            if ty.is_scalar() && cmp.len() > 1 {
                // Spectrum, matrix (and other single-bool) equality: all equal / any differs.
                let mut acc = cmp[0];
                for c in &cmp[1..] {
                    acc = if op == Ne {
                        self.b.ins().bor(acc, *c)
                    } else {
                        self.b.ins().band(acc, *c)
                    };
                }
                return Ok(Val::Lanes(smallvec![acc]));
            }
            return Ok(Val::Lanes(cmp));
        }
        let mut out = LaneValues::with_capacity(n);
        for i in 0..n {
            let (p, q) = (pick(&x, i), pick(&y, i));
            out.push(match (op, s) {
                (And, _) | (BitAnd, _) => self.b.ins().band(p, q),
                (Or, _) | (BitOr, _) => self.b.ins().bor(p, q),
                (Xor, _) | (BitXor, _) => self.b.ins().bxor(p, q),
                (Add, Some(Scalar::Int)) | (Add, None) => self.b.ins().iadd(p, q),
                (Sub, Some(Scalar::Int)) | (Sub, None) => self.b.ins().isub(p, q),
                (Mul, Some(Scalar::Int)) | (Mul, None) => self.b.ins().imul(p, q),
                (Shl | Shr, Some(Scalar::Int) | None)
                    if self.x4() && self.splat_i32_constant(q).is_some() =>
                {
                    // The same amount in every lane: a vector shift by a scalar (both mod 32).
                    let k = self.splat_i32_constant(q).unwrap_or(0);
                    let amount = self.b.ins().iconst(types::I32, i64::from(k & 31));
                    if op == Shl {
                        self.b.ins().ishl(p, amount)
                    } else {
                        self.b.ins().sshr(p, amount)
                    }
                }
                (Div | Rem | Shl | Shr, Some(Scalar::Int) | None) if self.x4() => {
                    // No vector division, nor shifts by a per-lane count: one lane at a time.
                    self.per_lane_ints(&[p, q], |lw, a| match op {
                        Div => lw.int_div(a[0], a[1], false),
                        Rem => lw.int_div(a[0], a[1], true),
                        Shl => lw.b.ins().ishl(a[0], a[1]),
                        _ => lw.b.ins().sshr(a[0], a[1]),
                    })
                }
                (Div, Some(Scalar::Int)) => self.int_div(p, q, false),
                (Rem, Some(Scalar::Int)) => self.int_div(p, q, true),
                (Shl, _) => self.b.ins().ishl(p, q),
                (Shr, _) => self.b.ins().sshr(p, q),
                (Add, _) => self.add_or_fuse(p, q, false),
                (Sub, _) => self.add_or_fuse(p, q, true),
                (Mul, _) => self.b.ins().fmul(p, q),
                (Div, Some(Scalar::Float)) => self.fdiv(p, q),
                (Div, _) => self.b.ins().fdiv(p, q),
                (Rem, Some(Scalar::Double)) => return Err(unsupported("`%` on doubles")),
                (Rem, _) => self.fmod(p, q)?,
                (MatMul, _) | (Eq | Ne | Lt | Le | Gt | Ge, _) => unreachable!("handled above"),
            });
        }
        Ok(Val::Lanes(out))
    }

    pub(super) fn compare(&mut self, op: BinaryOp, p: Value, q: Value, s: Option<Scalar>) -> Value {
        use BinaryOp::*;
        let float = matches!(s, Some(Scalar::Float | Scalar::Half | Scalar::Double));
        if float {
            let cc = match op {
                Eq => FloatCC::Equal,
                Ne => FloatCC::NotEqual,
                Lt => FloatCC::LessThan,
                Le => FloatCC::LessThanOrEqual,
                Gt => FloatCC::GreaterThan,
                _ => FloatCC::GreaterThanOrEqual,
            };
            self.b.ins().fcmp(cc, p, q)
        } else {
            let unsigned_bool = s == Some(Scalar::Bool);
            let cc = match (op, unsigned_bool) {
                (Eq, _) => IntCC::Equal,
                (Ne, _) => IntCC::NotEqual,
                (Lt, false) => IntCC::SignedLessThan,
                (Le, false) => IntCC::SignedLessThanOrEqual,
                (Gt, false) => IntCC::SignedGreaterThan,
                (_, false) => IntCC::SignedGreaterThanOrEqual,
                (Lt, true) => IntCC::UnsignedLessThan,
                (Le, true) => IntCC::UnsignedLessThanOrEqual,
                (Gt, true) => IntCC::UnsignedGreaterThan,
                (_, true) => IntCC::UnsignedGreaterThanOrEqual,
            };
            self.b.ins().icmp(cc, p, q)
        }
    }

    /// Integer `/` or `%` without traps: by zero gives 0, `INT_MIN / -1` gives `INT_MIN` (remainder 0).
    pub(super) fn int_div(&mut self, p: Value, q: Value, rem: bool) -> Value {
        let zero = self.b.ins().iconst(types::I32, 0);
        let one = self.b.ins().iconst(types::I32, 1);
        let is_zero = self.b.ins().icmp_imm_s(IntCC::Equal, q, 0);
        let is_m1 = self.b.ins().icmp_imm_s(IntCC::Equal, q, -1);
        let is_min = self
            .b
            .ins()
            .icmp_imm_s(IntCC::Equal, p, i64::from(i32::MIN));
        let overflow = self.b.ins().band(is_m1, is_min);
        let bad = self.b.ins().bor(is_zero, overflow);
        let safe_q = self.b.ins().select(bad, one, q);
        let r = if rem {
            self.b.ins().srem(p, safe_q)
        } else {
            self.b.ins().sdiv(p, safe_q)
        };
        // With the divisor replaced by 1 an overflow already gives INT_MIN (quotient) or 0 (remainder).
        self.b.ins().select(is_zero, zero, r)
    }

    /// `M * v`, `v * M`, `A * B` (row-major), each sum accumulated from zero, left to right.
    pub(super) fn matmul(&mut self, x: &[Value], at: &Type, y: &[Value], bt: &Type) -> Vec<Value> {
        let (r, k, c) = match (at, bt) {
            (Type::Matrix(_, r, k), Type::Vector(..)) => (*r, *k, 1),
            (Type::Vector(_, k), Type::Matrix(_, _, c)) => (1, *k, *c),
            (Type::Matrix(_, r, k), Type::Matrix(_, _, c)) => (*r, *k, *c),
            _ => (1, 1, 1),
        };
        let (r, k, c) = (usize::from(r), usize::from(k), usize::from(c));
        let double = at.scalar() == Some(Scalar::Double);
        let mut out = Vec::with_capacity(r * c);
        for i in 0..r {
            for j in 0..c {
                let mut s = if double {
                    self.b.ins().f64const(0.0)
                } else {
                    self.fconst(0.0)
                };
                for t in 0..k {
                    let p = self.b.ins().fmul(x[i * k + t], y[t * c + j]);
                    s = self.b.ins().fadd(s, p);
                }
                out.push(s);
            }
        }
        out
    }

    pub(super) fn convert(&mut self, v: Val, from: &Type, to: &Type) -> Result<Val> {
        if from == to {
            return Ok(v);
        }
        match (from, to) {
            (c, Type::Spectrum) | (Type::Spectrum, c) if c.is_color() && self.x4() => {
                // Through the runtime, one lane at a time.
                let (from, to) = (from.clone(), to.clone());
                return self.per_lane(&[(&v, &from)], &to, |lw, a| {
                    let mut a = a;
                    lw.convert(a.remove(0), &from, &to)
                });
            }
            (Type::Array(elem, Some(n)), Type::Array(_, None)) => {
                let Val::Mem { addr, .. } = v else {
                    return Err(unsupported("array conversion"));
                };
                // In a quad kernel the elements stay in the quad layout, which a length of four lanes
                // tells (`Lower::shared_elements`).
                let len = self.konst(self.reg(crate::layout::LaneKind::I32), u64::from(*n));
                return Ok(Val::Unsized {
                    addr,
                    len,
                    elem: (**elem).clone(),
                });
            }
            (Type::Array(..), Type::Array(..)) => return Ok(v),
            (Type::String, Type::Texture(_)) => {
                return Err(unsupported("texture file names in compiled code"));
            }
            (Type::Enum(_) | Type::BsdfComponents, Type::Scalar(Scalar::Int))
            | (Type::Scalar(Scalar::Int), Type::Enum(_) | Type::BsdfComponents) => return Ok(v),
            (c, Type::Spectrum) if c.is_color() => {
                let l = v.lanes().to_vec();
                let out = self.stack_alloc(4 * metasl_ir::SPECTRUM_SAMPLES as u32, 4)?;
                let p = self.ptr;
                self.call_runtime(
                    "color_to_spectrum",
                    offset_of!(MslRuntimeTable, color_to_spectrum),
                    &[types::F32, types::F32, types::F32, p],
                    None,
                    &[l[0], l[1], l[2], out],
                );
                return Ok(Val::Lanes(
                    (self.load_f32s(out, metasl_ir::SPECTRUM_SAMPLES)).into(),
                ));
            }
            (Type::Spectrum, c) if c.is_color() => {
                let s = self.spill_f32(v.lanes())?;
                let out = self.stack_alloc(12, 4)?;
                let p = self.ptr;
                self.call_runtime(
                    "spectrum_to_color",
                    offset_of!(MslRuntimeTable, spectrum_to_color),
                    &[p, p],
                    None,
                    &[s, out],
                );
                let mut lanes = self.load_f32s(out, 3);
                if *to == Type::Color {
                    lanes.push(self.fconst(1.0));
                }
                return Ok(Val::Lanes(lanes.into()));
            }
            _ => {}
        }
        let (Some(fs), Some(ts)) = (from.scalar(), to.scalar()) else {
            let (Some(_), Some(_)) = (from.scalar().or(Some(Scalar::Int)), to.scalar()) else {
                return Err(unsupported(&format!("conversion from {from} to {to}")));
            };
            // Enum/flags to a lane type: the int value converted.
            return self.convert(v, &Type::INT, to);
        };
        let n = to.component_count().unwrap_or(1) as usize;
        let lanes: Vec<Value> = v
            .lanes()
            .iter()
            .map(|&x| self.convert_lane(x, fs, ts))
            .collect();
        let lanes = if lanes.len() == 1 && n > 1 {
            vec![lanes[0]; n]
        } else {
            lanes
        };
        Ok(Val::Lanes(lanes.into()))
    }

    pub(super) fn convert_lane(&mut self, x: Value, from: Scalar, to: Scalar) -> Value {
        use Scalar::*;
        let f = |s: Scalar| matches!(s, Float | Half);
        match (from, to) {
            _ if from == to || (f(from) && f(to)) => x,
            (Bool, Int) if self.x4() => {
                let one = self.konst(types::I32X4, 1);
                self.b.ins().band(x, one)
            }
            (Bool, Float | Half) if self.x4() => {
                let one = self.konst(types::I32X4, 1);
                let i = self.b.ins().band(x, one);
                self.b.ins().fcvt_from_sint(types::F32X4, i)
            }
            (Int, Bool) if self.x4() => self.icmp_k(IntCC::NotEqual, x, 0),
            (Int, Float | Half) if self.x4() => self.b.ins().fcvt_from_sint(types::F32X4, x),
            (Float | Half, Bool) if self.x4() => {
                let z = self.fconst(0.0);
                self.b.ins().fcmp(FloatCC::NotEqual, x, z)
            }
            (Float | Half, Int) if self.x4() => self.b.ins().fcvt_to_sint_sat(types::I32X4, x),
            (Bool, Int) => self.b.ins().uextend(types::I32, x),
            (Bool, Double) => {
                let i = self.b.ins().uextend(types::I32, x);
                self.b.ins().fcvt_from_sint(types::F64, i)
            }
            (Bool, _) => {
                let i = self.b.ins().uextend(types::I32, x);
                self.b.ins().fcvt_from_sint(types::F32, i)
            }
            (Int, Bool) => self.b.ins().icmp_imm_s(IntCC::NotEqual, x, 0),
            // A literal converts now (`float3(1, 0, 0)`), so later rewrites see a float constant; `as`
            // rounds to nearest like `cvtsi2ss`.
            (Int, Double) => match self.i32_constant(x) {
                Some(k) => self.konst(types::F64, f64::from(k).to_bits()),
                None => self.b.ins().fcvt_from_sint(types::F64, x),
            },
            (Int, _) => match self.i32_constant(x) {
                Some(k) => self.fconst(k as f32),
                None => self.b.ins().fcvt_from_sint(types::F32, x),
            },
            (Double, Bool) => {
                let z = self.b.ins().f64const(0.0);
                self.b.ins().fcmp(FloatCC::NotEqual, x, z)
            }
            (_, Bool) => {
                let z = self.fconst(0.0);
                self.b.ins().fcmp(FloatCC::NotEqual, x, z)
            }
            (_, Int) => {
                let x = self.without_zero_addend(x);
                self.b.ins().fcvt_to_sint_sat(types::I32, x)
            }
            (Double, _) => self.b.ins().fdemote(types::F32, x),
            (_, Double) => self.b.ins().fpromote(types::F64, x),
            // float <-> half share the representation.
            _ => x,
        }
    }

    /// `x` with additions and subtractions of a constant zero (of either sign) peeled off, for a
    /// conversion to `int`: `x + 0.0` differs from `x` only for `x = -0.0` (it gives `+0.0`), and both
    /// convert to 0. Lattice code such as `int(floor(p) + float3(1, 0, 0))` then converts each
    /// `floor(p.y)` once instead of once per corner (marble: 24 conversions and multiplications become 6).
    pub(super) fn without_zero_addend(&self, mut x: Value) -> Value {
        use cranelift_codegen::ir::{InstructionData, Opcode};
        let is_zero = |v: Value| self.f32_constant(v) == Some(0.0);
        for _ in 0..8 {
            let Some(def) = self.defining(x) else {
                break;
            };
            x = match def {
                InstructionData::Binary {
                    opcode: Opcode::Fadd,
                    args: [a, b],
                } if is_zero(b) => a,
                InstructionData::Binary {
                    opcode: Opcode::Fadd,
                    args: [a, b],
                } if is_zero(a) => b,
                InstructionData::Binary {
                    opcode: Opcode::Fsub,
                    args: [a, b],
                } if is_zero(b) => a,
                _ => break,
            };
        }
        x
    }

    /// Float division; by a constant power of two whose reciprocal is a normal float, a multiplication
    /// by that reciprocal: the same correctly rounded quotient (both are x * 2^-k rounded once), at a
    /// fraction of the latency.
    pub(super) fn fdiv(&mut self, x: Value, y: Value) -> Value {
        if let Some(c) = self.f32_constant(y)
            && let Some(r) = exact_reciprocal(c)
        {
            let r = self.fconst(r);
            return self.b.ins().fmul(x, r);
        }
        self.b.ins().fdiv(x, y)
    }

    /// C `fmodf`. By a constant `y = ±2^k`, `k >= 0`, inline and exact: `x - trunc(x / y) * y` with
    /// every step exact (`x * 2^-k` cannot overflow, `trunc` and `* 2^k` are exact, and the difference
    /// is representable), the sign of `x` on a zero result, NaN for infinite `x`, as `fmodf`.
    /// Otherwise a call of libm `fmodf`.
    pub(super) fn fmod(&mut self, x: Value, y: Value) -> Result<Value> {
        if let Some(c) = self.f32_constant(y)
            && c.abs() >= 1.0
            && let Some(r) = exact_reciprocal(c.abs())
        {
            let rc = self.fconst(r);
            let q = self.b.ins().fmul(x, rc);
            let t = self.emit().trunc(q);
            let yc = self.fconst(c.abs());
            let m = self.b.ins().fmul(t, yc);
            let d = self.b.ins().fsub(x, m);
            // `fcopysign` has no vector form.
            return Ok(if self.x4() {
                self.emit().copysign(d, x)
            } else {
                self.b.ins().fcopysign(d, x)
            });
        }
        self.precise_call(PreciseFn::Fmod, &[x, y])
    }

    pub(super) fn fmin(&mut self, a: Value, b: Value) -> Value {
        let lt = self.b.ins().fcmp(FloatCC::LessThan, a, b);
        self.select_any(lt, a, b)
    }

    pub(super) fn fmax(&mut self, a: Value, b: Value) -> Value {
        let gt = self.b.ins().fcmp(FloatCC::GreaterThan, a, b);
        self.select_any(gt, a, b)
    }

    /// `c ? a : b`: a plain `select` on one point (see [`Self::select_branchless`]), lane by lane on four.
    pub(super) fn select_any(&mut self, c: Value, a: Value, b: Value) -> Value {
        if self.b.func.dfg.value_type(a).is_vector() {
            self.bitselect_lanes(c, a, b)
        } else {
            self.b.ins().select(c, a, b)
        }
    }

    pub(super) fn saturate(&mut self, x: Value) -> Value {
        let (z, o) = (self.fconst(0.0), self.fconst(1.0));
        let m = self.fmax(x, z);
        self.fmin(m, o)
    }

    pub(super) fn dot(&mut self, a: &[Value], b: &[Value]) -> Value {
        let mut s = self.b.ins().fmul(a[0], b[0]);
        for i in 1..a.len() {
            s = self.mul_add(a[i], b[i], s);
        }
        s
    }

    /// Whether multiply-adds are fused: fast mode on a host with FMA (and AVX, see
    /// [`Features::native_fma`](crate::isa::Features::native_fma)). Precise mode rounds every step,
    /// as the interpreter and the dialect's formulas do.
    pub(super) fn fuses(&self) -> bool {
        self.env.options.math == MathMode::Fast
            && self.env.options.fuse_multiply_add
            && self.env.features.native_fma()
    }

    /// `a * b + c` on `f32`: one `fma` (one rounding) when [`Lower::fuses`], else a multiply and an add.
    pub(super) fn mul_add(&mut self, a: Value, b: Value, c: Value) -> Value {
        if self.fuses() && self.b.func.dfg.value_type(a) == types::F32 {
            return self.b.ins().fma(a, b, c);
        }
        let m = self.b.ins().fmul(a, b);
        self.b.ins().fadd(m, c)
    }

    /// The factors of `v` when it is an `f32` product (`fmul`).
    pub(super) fn product(&self, v: Value) -> Option<(Value, Value)> {
        use cranelift_codegen::ir::{InstructionData, Opcode};
        match self.defining(v)? {
            InstructionData::Binary {
                opcode: Opcode::Fmul,
                args: [a, b],
            } if self.b.func.dfg.value_type(v) == types::F32 => Some((a, b)),
            _ => None,
        }
    }

    /// `p + q` (`subtract`: `p - q`) on floats; with [`Lower::fuses`], a product operand is fused into an
    /// `fma` (`x*y + z`, `x*y - z`, `z - x*y`).
    pub(super) fn add_or_fuse(&mut self, p: Value, q: Value, subtract: bool) -> Value {
        if self.fuses() {
            if let Some((a, b)) = self.product(p) {
                let c = if subtract { self.b.ins().fneg(q) } else { q };
                return self.b.ins().fma(a, b, c);
            }
            if let Some((a, b)) = self.product(q) {
                let a = if subtract { self.b.ins().fneg(a) } else { a };
                return self.b.ins().fma(a, b, p);
            }
        }
        if subtract {
            self.b.ins().fsub(p, q)
        } else {
            self.b.ins().fadd(p, q)
        }
    }

    pub(super) fn sqrt(&mut self, x: Value) -> Value {
        self.b.ins().sqrt(x)
    }
}
