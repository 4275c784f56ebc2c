//! Math builtins: elementwise arithmetic (`abs` ... `pow` on ints and floats, rounding, `lerp`,
//! `smoothstep`, ...), lane tests (`isnan`, `all`, ...), builtins with output arguments (`modf`,
//! `sincos`), and the transcendentals in both math modes (libm calls, folded for constant arguments,
//! or the f32x4 polynomials of [`crate::fastmath`]).

use crate::error::Result;
use crate::fastmath;
use crate::precise::PreciseFn;
use crate::width::{Emit, Width};
use cranelift_codegen::ir::condcodes::{FloatCC, IntCC};
use cranelift_codegen::ir::{InstBuilder, Value, types};
use cranelift_module::Module;
use metasl_ir::{Builtin, Scalar, Type};
use smallvec::{SmallVec, smallvec};

use super::{BuiltinArgs, misrouted, one};
use crate::lower::values::{LaneValues, Val};
use crate::lower::{Lower, MathMode, unsupported};

impl<'a, 'b, 'c, M: Module> Lower<'a, 'b, 'c, M> {
    /// `abs sign min max clamp pow` when every argument is int-based: integer instructions
    /// (`pow` exact, [`Self::ipow`]).
    // Lane loops index several argument vectors in step; an index reads clearer than zipped iterators.
    #[allow(clippy::needless_range_loop)]
    pub(super) fn builtin_int_math(&mut self, func: Builtin, a: &BuiltinArgs) -> Result<Val> {
        use Builtin::*;
        let vals = &a.vals;
        let n = a.n;
        let lanes = |i: usize| a.lanes(i);
        match func {
            Abs | Sign | Min | Max | Clamp | Pow => {
                let ls: Vec<LaneValues> = (0..vals.len()).map(lanes).collect();
                let mut out = LaneValues::with_capacity(n);
                for i in 0..n {
                    let x = |k: usize| ls[k][i];
                    out.push(match func {
                        Abs => self.b.ins().iabs(x(0)),
                        Sign => {
                            let (p, q) = (
                                self.icmp_k(IntCC::SignedGreaterThan, x(0), 0),
                                self.icmp_k(IntCC::SignedLessThan, x(0), 0),
                            );
                            let p = self.convert_lane(p, Scalar::Bool, Scalar::Int);
                            let q = self.convert_lane(q, Scalar::Bool, Scalar::Int);
                            self.b.ins().isub(p, q)
                        }
                        Min => {
                            let lt = self.b.ins().icmp(IntCC::SignedLessThan, x(0), x(1));
                            self.select_any(lt, x(0), x(1))
                        }
                        Max => {
                            let gt = self.b.ins().icmp(IntCC::SignedGreaterThan, x(0), x(1));
                            self.select_any(gt, x(0), x(1))
                        }
                        Clamp => {
                            let gt = self.b.ins().icmp(IntCC::SignedGreaterThan, x(0), x(1));
                            let m = self.select_any(gt, x(0), x(1));
                            let lt = self.b.ins().icmp(IntCC::SignedLessThan, m, x(2));
                            self.select_any(lt, m, x(2))
                        }
                        _ => self.ipow(x(0), x(1)),
                    });
                }
                one(out)
            }
            _ => Err(misrouted(func)),
        }
    }

    /// `abs sign min max clamp pow` on floats; int results (a mixed int/float call) convert back saturating.
    // Lane loops index several argument vectors in step; an index reads clearer than zipped iterators.
    #[allow(clippy::needless_range_loop)]
    pub(super) fn builtin_float_math(
        &mut self,
        func: Builtin,
        a: &BuiltinArgs,
        ty: &Type,
    ) -> Result<Val> {
        use Builtin::*;
        let vals = &a.vals;
        let tys = &a.tys;
        let n = a.n;
        let lanes = |i: usize| a.lanes(i);
        match func {
            Abs | Sign | Min | Max | Clamp | Pow => {
                // Float computation; int results (a mixed int/float call) convert back saturating.
                let ls: Vec<LaneValues> = (0..vals.len())
                    .map(|k| {
                        let s = tys[k].scalar().unwrap_or(Scalar::Float);
                        lanes(k)
                            .into_iter()
                            .map(|v| self.convert_lane(v, s, Scalar::Float))
                            .collect()
                    })
                    .collect();
                if func == Pow {
                    let r = self.transcendental_lanes(Pow, &[ls[0].clone(), ls[1].clone()])?;
                    let int = ty.is_int_based();
                    return one(r
                        .into_iter()
                        .map(|v| {
                            if int {
                                self.convert_lane(v, Scalar::Float, Scalar::Int)
                            } else {
                                v
                            }
                        })
                        .collect::<LaneValues>());
                }
                let mut out = LaneValues::with_capacity(n);
                for i in 0..n {
                    let x = |k: usize| ls[k][i];
                    let r = match func {
                        Abs => self.b.ins().fabs(x(0)),
                        Sign => {
                            let (z, o, m) = (self.fconst(0.0), self.fconst(1.0), self.fconst(-1.0));
                            let gt = self.b.ins().fcmp(FloatCC::GreaterThan, x(0), z);
                            let lt = self.b.ins().fcmp(FloatCC::LessThan, x(0), z);
                            let s = self.select_any(lt, m, z);
                            self.select_any(gt, o, s)
                        }
                        Min => self.fmin(x(0), x(1)),
                        Max => self.fmax(x(0), x(1)),
                        Clamp => {
                            let m = self.fmax(x(0), x(1));
                            self.fmin(m, x(2))
                        }
                        _ => self.transcendental(Pow, &[x(0), x(1)])?,
                    };
                    out.push(if ty.is_int_based() {
                        self.convert_lane(r, Scalar::Float, Scalar::Int)
                    } else {
                        r
                    });
                }
                one(out)
            }
            _ => Err(misrouted(func)),
        }
    }

    /// Transcendentals, `sqrt`, rounding, `saturate`, `degrees`/`radians`, `step`, `fmod`, `lerp`,
    /// `smoothstep`: lane by lane.
    pub(super) fn builtin_elementwise(&mut self, func: Builtin, a: &BuiltinArgs) -> Result<Val> {
        use Builtin::*;
        let n = a.n;
        let lanes = |i: usize| a.lanes(i);
        match func {
            Acos | Asin | Atan | Cos | Sin | Tan | Exp | Exp2 | Log | Log2 | Log10 | Rsqrt => {
                let x = lanes(0);
                one(self.transcendental_lanes(func, &[x])?)
            }
            Atan2 => {
                let (y, x) = (lanes(0), lanes(1));
                one(self.transcendental_lanes(Atan2, &[y, x])?)
            }
            Sqrt => one(lanes(0)
                .into_iter()
                .map(|v| self.sqrt(v))
                .collect::<LaneValues>()),
            Ceil | Floor | Frac | Round => {
                let mut out = Vec::new();
                for v in lanes(0) {
                    let mut e = self.emit();
                    out.push(match func {
                        Ceil => e.ceil(v),
                        Floor => e.floor(v),
                        Frac => {
                            let f = e.floor(v);
                            e.fsub(v, f)
                        }
                        _ => {
                            let h = e.fadd_const(v, 0.5);
                            e.floor(h)
                        }
                    });
                }
                one(out)
            }
            Saturate => one(lanes(0)
                .into_iter()
                .map(|v| self.saturate(v))
                .collect::<LaneValues>()),
            Degrees | Radians => {
                let k = if func == Degrees {
                    180.0 / std::f32::consts::PI
                } else {
                    std::f32::consts::PI / 180.0
                };
                let c = self.fconst(k);
                one(lanes(0)
                    .into_iter()
                    .map(|v| self.b.ins().fmul(v, c))
                    .collect::<LaneValues>())
            }
            Step => {
                let (e, x) = (lanes(0), lanes(1));
                let (z, o) = (self.fconst(0.0), self.fconst(1.0));
                one((0..n)
                    .map(|i| {
                        let lt = self.b.ins().fcmp(FloatCC::LessThan, x[i], e[i]);
                        self.select_any(lt, z, o)
                    })
                    .collect::<LaneValues>())
            }
            Fmod => {
                let (a, b) = (lanes(0), lanes(1));
                let mut out = Vec::new();
                for i in 0..n {
                    out.push(self.fmod(a[i], b[i])?);
                }
                one(out)
            }
            Lerp => {
                let (p, q, x) = (lanes(0), lanes(1), lanes(2));
                let o = self.fconst(1.0);
                one((0..n)
                    .map(|i| {
                        let om = self.b.ins().fsub(o, x[i]);
                        let l = self.b.ins().fmul(p[i], om);
                        self.mul_add(q[i], x[i], l)
                    })
                    .collect::<LaneValues>())
            }
            Smoothstep => {
                let (lo, hi, x) = (lanes(0), lanes(1), lanes(2));
                let (two, three) = (self.fconst(2.0), self.fconst(3.0));
                one((0..n)
                    .map(|i| {
                        let num = self.b.ins().fsub(x[i], lo[i]);
                        let den = self.b.ins().fsub(hi[i], lo[i]);
                        let q = self.b.ins().fdiv(num, den);
                        let t = self.saturate(q);
                        let tt = self.b.ins().fmul(t, t);
                        let t2 = self.b.ins().fmul(two, t);
                        let k = self.b.ins().fsub(three, t2);
                        self.b.ins().fmul(tt, k)
                    })
                    .collect::<LaneValues>())
            }
            _ => Err(misrouted(func)),
        }
    }

    /// `isnan`, `isfinite` per lane; `all`, `any` over the lanes.
    pub(super) fn builtin_lane_tests(&mut self, func: Builtin, a: &BuiltinArgs) -> Result<Val> {
        use Builtin::*;
        let vals = &a.vals;
        let tys = &a.tys;
        let lanes = |i: usize| a.lanes(i);
        match func {
            Isnan => one(lanes(0)
                .into_iter()
                .map(|v| self.b.ins().fcmp(FloatCC::Unordered, v, v))
                .collect::<LaneValues>()),
            Isfinite => {
                let inf = self.fconst(f32::INFINITY);
                one(lanes(0)
                    .into_iter()
                    .map(|v| {
                        let a = self.b.ins().fabs(v);
                        self.b.ins().fcmp(FloatCC::LessThan, a, inf)
                    })
                    .collect::<LaneValues>())
            }
            All | Any => {
                let s = tys[0].scalar().unwrap_or(Scalar::Bool);
                let bools: Vec<Value> = vals[0]
                    .lanes()
                    .iter()
                    .map(|&v| self.convert_lane(v, s, Scalar::Bool))
                    .collect();
                let mut acc = bools[0];
                for b in &bools[1..] {
                    acc = if func == All {
                        self.b.ins().band(acc, *b)
                    } else {
                        self.b.ins().bor(acc, *b)
                    };
                }
                one(vec![acc])
            }
            _ => Err(misrouted(func)),
        }
    }

    /// `modf` and `sincos`, which also write output arguments.
    pub(super) fn builtin_with_outputs(&mut self, func: Builtin, a: &BuiltinArgs) -> Result<Val> {
        use Builtin::*;
        let vals = &a.vals;
        let locs = &a.locs;
        let lanes = |i: usize| a.lanes(i);
        match func {
            Modf => {
                let x = lanes(0);
                let mut frac = Vec::new();
                let mut int = Vec::new();
                for v in x {
                    let mut e = self.emit();
                    let t = e.trunc(v);
                    let d = e.fsub(v, t);
                    let a = e.abs(v);
                    let inf = e.splat_const(f32::INFINITY);
                    let is_inf = e.fcmp(crate::width::FloatCmp::Eq, a, inf);
                    let z = e.splat_const(0.0);
                    let d = e.select(is_inf, z, d);
                    frac.push(e.copysign(d, v));
                    int.push(t);
                }
                if let Some(Some(loc)) = locs.get(1) {
                    self.write_loc(loc, &Val::Lanes(int.into()))?;
                }
                one(frac)
            }
            Sincos => {
                let x = vals[0].lanes().to_vec();
                let mut s = Vec::new();
                let mut c = Vec::new();
                for v in x {
                    s.push(self.transcendental(Sin, &[v])?);
                    c.push(self.transcendental(Cos, &[v])?);
                }
                if let Some(Some(loc)) = locs.get(1) {
                    self.write_loc(loc, &Val::Lanes(s.into()))?;
                }
                if let Some(Some(loc)) = locs.get(2) {
                    self.write_loc(loc, &Val::Lanes(c.into()))?;
                }
                one(Vec::new())
            }
            _ => Err(misrouted(func)),
        }
    }

    /// `pow(x, y)` at four lanes for a constant integer exponent `y`: products in `f64`
    /// (`vecmath::powi`, within 1 ulp in either math mode); `None` otherwise.
    fn powi_x4(&mut self, x: Value, y: Value) -> Option<Value> {
        if !self.x4() {
            return None;
        }
        let y = self.f32_constant(y)?;
        if y != y.trunc() || y.abs() > crate::vecmath::POWI_MAX as f32 {
            return None;
        }
        let mut e = Emit::new(self.b, self.width, self.env.features);
        crate::vecmath::powi(&mut e, x, y as i32)
    }

    pub(in crate::lower) fn precise_call(&mut self, f: PreciseFn, args: &[Value]) -> Result<Value> {
        // Constant arguments (a literal such as `log(5.0)`, or an input compiled in by specialisation):
        // the value now, from the same C function the call would reach.
        let constants: Option<Vec<f32>> = args.iter().map(|a| self.f32_constant(*a)).collect();
        if let Some(value) = constants.and_then(|c| metasl_runtime::call_math(f.symbol().name, &c))
        {
            return Ok(self.fconst(value));
        }
        if f == PreciseFn::Pow
            && let Some(v) = self.powi_x4(args[0], args[1])
        {
            return Ok(v);
        }
        let mut e = Emit::new(self.b, self.width, self.env.features);
        // Four lanes: the vector polynomials (within the same 2 ulp), not four libm calls.
        if e.width == Width::X4
            && let Some(v) = crate::vecmath::emit(&mut e, self.module, &mut self.precise, f, args)
        {
            return Ok(v);
        }
        self.precise
            .emit(self.module, &mut e, f, args)
            .ok_or_else(|| {
                unsupported(&format!(
                    "libm function {} is not among this module's imports",
                    f.symbol().name
                ))
            })
    }

    /// A transcendental over all lanes of its arguments. In fast mode, lanes go four at a time through
    /// the f32x4 polynomials (faster than libm there), while a lone scalar lane calls libm: the scalar
    /// polynomials are slower than libm (measured in crates/metasl-codegen/README.md), and libm's
    /// accuracy is within every fast-mode bound.
    pub(in crate::lower) fn transcendental_lanes(
        &mut self,
        f: Builtin,
        args: &[LaneValues],
    ) -> Result<LaneValues> {
        let n = args[0].len();
        if self.x4() {
            // Every lane is four points already.
            let mut out = LaneValues::with_capacity(n);
            for i in 0..n {
                let lane: SmallVec<[Value; 2]> = args.iter().map(|a| a[i]).collect();
                if f == Builtin::Pow
                    && let Some(v) = self.powi_x4(lane[0], lane[1])
                {
                    out.push(v);
                    continue;
                }
                out.push(
                    if self.env.options.math == MathMode::Fast && f != Builtin::Rsqrt {
                        let mut e = Emit::new(self.b, Width::X4, self.env.features);
                        fast_fn(&mut e, f, &lane)?
                    } else {
                        self.libm_lane(f, &lane)?
                    },
                );
            }
            return Ok(out);
        }
        if self.env.options.math != MathMode::Fast || n < 2 || f == Builtin::Rsqrt {
            let mut out = LaneValues::with_capacity(n);
            for i in 0..n {
                let lane: SmallVec<[Value; 2]> = args.iter().map(|a| a[i]).collect();
                out.push(self.libm_lane(f, &lane)?);
            }
            return Ok(out);
        }
        let mut out = LaneValues::with_capacity(n);
        for chunk in (0..n).collect::<Vec<_>>().chunks(4) {
            let packed: Vec<Value> = args
                .iter()
                .map(|a| {
                    let mut v = self.b.ins().splat(types::F32X4, a[chunk[0]]);
                    for (k, &i) in chunk.iter().enumerate().skip(1) {
                        v = self.b.ins().insertlane(v, a[i], k as u8);
                    }
                    v
                })
                .collect();
            let mut e = Emit::new(self.b, Width::X4, self.env.features);
            let r = fast_fn(&mut e, f, &packed)?;
            for k in 0..chunk.len() {
                out.push(self.b.ins().extractlane(r, k as u8));
            }
        }
        Ok(out)
    }

    pub(in crate::lower) fn transcendental(&mut self, f: Builtin, args: &[Value]) -> Result<Value> {
        self.transcendental_lanes(
            f,
            &args
                .iter()
                .map(|a| smallvec![*a])
                .collect::<SmallVec<[_; 2]>>(),
        )
        .map(|v| v[0])
    }

    /// One lane through libm (both modes; see [`Self::transcendental_lanes`]).
    pub(in crate::lower) fn libm_lane(&mut self, f: Builtin, args: &[Value]) -> Result<Value> {
        if f == Builtin::Rsqrt {
            return Ok(self.rsqrt(args[0]));
        }
        let pf = libm_fn(f).ok_or_else(|| unsupported("precise math function"))?;
        self.precise_call(pf, args)
    }

    /// `rsqrt(x)`, correctly rounded: `1 / sqrt(x)` in f64, rounded once to f32, the operations of the
    /// interpreter's `metasl_interp::math::rsqrt` (each IEEE, so the engines agree bit for bit). The f32
    /// `1 / sqrt(x)` rounds twice and is 1 ulp off for some inputs; the f64 quotient is within 2^-52 of the
    /// exact value, which no f32 rounding boundary comes close enough to for an f32 argument (checked
    /// for every float by `metasl-interp`'s exhaustive test; the cost is in `crates/metasl-codegen/README.md`).
    pub(in crate::lower) fn rsqrt(&mut self, x: Value) -> Value {
        if self.x4() {
            return self.rsqrt_x4(x);
        }
        let wide = self.b.ins().fpromote(types::F64, x);
        let root = self.b.ins().sqrt(wide);
        let one = self.b.ins().f64const(1.0);
        let r = self.b.ins().fdiv(one, root);
        self.b.ins().fdemote(types::F32, r)
    }

    /// Exact integer power with wrapping (dialect 5): binary exponentiation in a loop; a negative exponent
    /// gives 0, except bases 1 (1) and -1 (+-1).
    pub(in crate::lower) fn ipow(&mut self, base: Value, exp: Value) -> Value {
        let header = self.b.create_block();
        let body = self.b.create_block();
        let exit = self.b.create_block();
        for _ in 0..3 {
            self.b.append_block_param(header, types::I32);
        }
        self.b.append_block_param(exit, types::I32);
        let one = self.b.ins().iconst(types::I32, 1);
        let neg = self.b.ins().icmp_imm_s(IntCC::SignedLessThan, exp, 0);
        let zero = self.b.ins().iconst(types::I32, 0);
        let e0 = self.b.ins().select(neg, zero, exp);
        self.b
            .ins()
            .jump(header, &[one.into(), base.into(), e0.into()]);
        self.b.switch_to_block(header);
        let (r, bb, e) = (
            self.b.block_params(header)[0],
            self.b.block_params(header)[1],
            self.b.block_params(header)[2],
        );
        let done = self.b.ins().icmp_imm_s(IntCC::Equal, e, 0);
        self.b.ins().brif(done, exit, &[r.into()], body, &[]);
        self.enter(body);
        let bit = self.b.ins().band_imm_s(e, 1);
        let odd = self.b.ins().icmp_imm_s(IntCC::NotEqual, bit, 0);
        let rb = self.b.ins().imul(r, bb);
        let r2 = self.b.ins().select(odd, rb, r);
        let b2 = self.b.ins().imul(bb, bb);
        let e2 = self.b.ins().ushr_imm_s(e, 1);
        self.b
            .ins()
            .jump(header, &[r2.into(), b2.into(), e2.into()]);
        self.b.seal_block(header);
        self.enter(exit);
        let pos = self.b.block_params(exit)[0];
        // Negative exponents.
        let is1 = self.b.ins().icmp_imm_s(IntCC::Equal, base, 1);
        let ism1 = self.b.ins().icmp_imm_s(IntCC::Equal, base, -1);
        let ebit = self.b.ins().band_imm_s(exp, 1);
        let even = self.b.ins().icmp_imm_s(IntCC::Equal, ebit, 0);
        let m1 = self.b.ins().iconst(types::I32, -1);
        let sign = self.b.ins().select(even, one, m1);
        let negv = self.b.ins().select(ism1, sign, zero);
        let negv = self.b.ins().select(is1, one, negv);
        self.b.ins().select(neg, negv, pos)
    }
}

/// The libm function precise mode calls for the float transcendental `f` (`None` for other builtins).
pub(in crate::lower) fn libm_fn(f: Builtin) -> Option<PreciseFn> {
    Some(match f {
        Builtin::Sin => PreciseFn::Sin,
        Builtin::Cos => PreciseFn::Cos,
        Builtin::Tan => PreciseFn::Tan,
        Builtin::Asin => PreciseFn::Asin,
        Builtin::Acos => PreciseFn::Acos,
        Builtin::Atan => PreciseFn::Atan,
        Builtin::Atan2 => PreciseFn::Atan2,
        Builtin::Exp => PreciseFn::Exp,
        Builtin::Exp2 => PreciseFn::Exp2,
        Builtin::Log => PreciseFn::Log,
        Builtin::Log2 => PreciseFn::Log2,
        Builtin::Log10 => PreciseFn::Log10,
        Builtin::Pow => PreciseFn::Pow,
        _ => return None,
    })
}

/// Fast-mode `f` at the width of `e` (the polynomials of [`fastmath`]).
fn fast_fn(e: &mut Emit, f: Builtin, a: &[Value]) -> Result<Value> {
    Ok(match f {
        Builtin::Sin => fastmath::sin(e, a[0]),
        Builtin::Cos => fastmath::cos(e, a[0]),
        Builtin::Tan => fastmath::tan(e, a[0]),
        Builtin::Asin => fastmath::asin(e, a[0]),
        Builtin::Acos => fastmath::acos(e, a[0]),
        Builtin::Atan => fastmath::atan(e, a[0]),
        Builtin::Atan2 => fastmath::atan2(e, a[0], a[1]),
        Builtin::Exp => fastmath::exp(e, a[0]),
        Builtin::Exp2 => fastmath::exp2(e, a[0]),
        Builtin::Log => fastmath::log(e, a[0]),
        Builtin::Log2 => fastmath::log2(e, a[0]),
        Builtin::Log10 => fastmath::log10(e, a[0]),
        Builtin::Pow => fastmath::pow(e, a[0], a[1]),
        _ => return Err(unsupported("fast math function")),
    })
}
