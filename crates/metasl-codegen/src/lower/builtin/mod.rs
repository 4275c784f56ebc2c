//! Builtins: evaluating their arguments, and the one dispatch `match` over [`Builtin`] that sends each to
//! the lowering of its family (`math`, `geometry`, `color`, `bsdf`, `texture`; `ddx`/`ddy` are
//! `Expr::Derivative`, lowered in `expr`). The dispatch names every builtin and has no wildcard arm,
//! so a new builtin without a lowering is a compile error. Which builtins are inline and which are calls,
//! and why, is tabled in `crates/metasl-codegen/README.md`.

mod bsdf;
mod color;
mod geometry;
mod math;
mod quad;
mod texture;

pub(in crate::lower) use math::libm_fn;
pub(in crate::lower) use quad::runs_at_four_lanes;

use crate::error::{CodegenError, Result};
use cranelift_module::Module;
use metasl_ir::{Arg, Builtin, Expr, ExprId, Projection, Type};
use smallvec::smallvec;

use crate::lower::place::{Loc, LocBase};
use crate::lower::values::{LaneValues, Val};
use crate::lower::{Lower, unsupported};

/// Evaluated builtin arguments: values, their types, and the places of `out`/`inout` arguments.
pub(super) type ArgValues = (Vec<Val>, Vec<Type>, Vec<Option<Loc>>);

/// A builtin's evaluated arguments, for the family lowerings.
pub(super) struct BuiltinArgs {
    /// The argument values.
    pub(super) vals: Vec<Val>,
    /// Their types.
    pub(super) tys: Vec<Type>,
    /// The places of `out`/`inout` arguments (`None` for the others).
    pub(super) locs: Vec<Option<Loc>>,
    /// The lane count of the result.
    pub(super) n: usize,
}

impl BuiltinArgs {
    /// The lanes of argument `i`, a scalar broadcast to the result's lane count.
    pub(super) fn lanes(&self, i: usize) -> LaneValues {
        let l = LaneValues::from_slice(self.vals[i].lanes());
        if l.len() == 1 && self.n > 1 {
            smallvec![l[0]; self.n]
        } else {
            l
        }
    }
}

/// A flat builtin result.
pub(super) fn one(v: impl Into<LaneValues>) -> Result<Val> {
    Ok(Val::Lanes(v.into()))
}

/// The error for a builtin passed to another family's lowering (which [`Lower::builtin`]'s dispatch
/// rules out).
pub(super) fn misrouted(func: Builtin) -> CodegenError {
    unsupported(&format!(
        "builtin {func:?} passed to the lowering of another family"
    ))
}

impl<'a, 'b, 'c, M: Module> Lower<'a, 'b, 'c, M> {
    /// Whether evaluating `e` can change any variable (assignments, `++`/`--`, calls with `out`
    /// arguments or of user functions, which may write shader variables).
    pub(super) fn writes_memory(&self, e: ExprId) -> bool {
        let f = self.func();
        let mut todo = vec![e];
        while let Some(e) = todo.pop() {
            let kind = &f.exprs[e.index()].kind;
            match kind {
                Expr::Assign { .. } | Expr::IncDec { .. } | Expr::Call { .. } => return true,
                Expr::Builtin { args, .. } if args.iter().any(|a| matches!(a, Arg::Place(_))) => {
                    return true;
                }
                _ => todo.extend(kind.operands()),
            }
        }
        false
    }

    /// Evaluates builtin arguments. Array arguments that are plain variables are passed by address
    /// instead of copied when no argument writes memory (the builtin only reads them).
    pub(super) fn arg_values(&mut self, args: &[Arg]) -> Result<ArgValues> {
        let mut vals = Vec::new();
        let mut tys = Vec::new();
        let mut locs = Vec::new();
        // `out`/`inout` places are written only after the builtin has read its inputs.
        let borrow = args.iter().all(|a| match a {
            Arg::Value(e) => !self.writes_memory(*e),
            Arg::Place(p) => p.path.iter().all(|proj| match proj {
                Projection::Index(e) => !self.writes_memory(*e),
                _ => true,
            }),
        });
        let f = self.func();
        for a in args {
            match a {
                Arg::Value(e) => {
                    let ty = self.node_ty(*e).clone();
                    // A sized array passed to an unsized parameter keeps its static length.
                    let inner = match &f.exprs[e.index()].kind {
                        Expr::Convert { arg } if matches!(ty, Type::Array(_, None)) => *arg,
                        _ => *e,
                    };
                    let inner_ty = self.node_ty(inner).clone();
                    let borrowed = match &f.exprs[inner.index()].kind {
                        Expr::Load(place)
                            if borrow && matches!(inner_ty, Type::Array(_, Some(_))) =>
                        {
                            let loc = self.place(place)?;
                            match loc.base {
                                LocBase::AggMem {
                                    addr, valid: None, ..
                                } => Some(Val::Mem { addr, ty: inner_ty }),
                                _ => None,
                            }
                        }
                        _ => None,
                    };
                    let v = match borrowed {
                        Some(v) => v,
                        // Quad kernels pass the sized array itself (the lanes are split per point
                        // before the single-point lowering sees it, `quad_builtin`).
                        None if self.x4() && inner != *e => self.expr(inner)?,
                        None => self.expr(*e)?,
                    };
                    tys.push(ty);
                    vals.push(v);
                    locs.push(None);
                }
                Arg::Place(p) => {
                    let loc = self.place(p)?;
                    tys.push(loc.ty.clone());
                    vals.push(self.read_loc(&loc)?);
                    locs.push(Some(loc));
                }
            }
        }
        Ok((vals, tys, locs))
    }

    /// Lowers a builtin call: its arguments, then the lowering of its family.
    pub(super) fn builtin(&mut self, func: Builtin, args: &[Arg], ty: &Type) -> Result<Val> {
        let (vals, tys, locs) = self.arg_values(args)?;
        if self.x4() {
            return self.quad_builtin(func, vals, tys, locs, ty);
        }
        let n = ty.component_count().unwrap_or(1) as usize;
        let a = BuiltinArgs { vals, tys, locs, n };
        self.builtin_dispatch(func, &a, ty)
    }

    /// Lowers builtin `func` on evaluated arguments `a` (at the current width).
    pub(super) fn builtin_dispatch(
        &mut self,
        func: Builtin,
        a: &BuiltinArgs,
        ty: &Type,
    ) -> Result<Val> {
        use Builtin::*;
        let all_int = a.tys.iter().all(|t| t.is_int_based());
        match func {
            Abs | Sign | Min | Max | Clamp | Pow if all_int => self.builtin_int_math(func, a),
            Abs | Sign | Min | Max | Clamp | Pow => self.builtin_float_math(func, a, ty),
            Acos | Asin | Atan | Cos | Sin | Tan | Exp | Exp2 | Log | Log2 | Log10 | Rsqrt
            | Atan2 | Sqrt | Ceil | Floor | Frac | Round | Saturate | Degrees | Radians | Step
            | Fmod | Lerp | Smoothstep => self.builtin_elementwise(func, a),
            Isnan | Isfinite | All | Any => self.builtin_lane_tests(func, a),
            Modf | Sincos => self.builtin_with_outputs(func, a),
            Transpose | Cross | Dot | Length | Distance | Normalize | Faceforward | Reflect
            | Refract | TransformToLocal | TransformFromLocal | RotateBasis => {
                self.builtin_geometry(func, a)
            }
            Luminance | EvalAtWavelength | MaxValue | MinValue | MaxValueWavelength
            | MinValueWavelength => self.builtin_color(func, a),
            BsdfInvalidSample | BsdfCheckType | BsdfComponentSum | BsdfChooseComponent => {
                self.builtin_bsdf(func, a)
            }
            Tex1D | Tex2D | Tex3D | TexCube => self.builtin_texture(func, a),
            Ddx | Ddy => Err(unsupported("ddx/ddy outside Expr::Derivative")),
        }
    }
}
