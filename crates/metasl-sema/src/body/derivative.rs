//! Single-point derivatives: the forward-mode form of a `ddx`/`ddy` argument, written into the IR
//! as ordinary nodes (`Expr::Derivative::single_point`), so that the interpreter and the lowering
//! evaluate one expression instead of each differentiating the argument by its own rules (dialect
//! section 8).
//!
//! The rules, applied to the argument bottom-up (`da` is the derivative of `a` along the axis):
//! - a node whose type has no floating-point lane (ints, bools, enums, flags, strings, textures and
//!   aggregates of them) is piecewise constant: zero; so is a conversion from such a type;
//! - literals, loads (shader inputs, constants), global constants and nested derivatives: zero;
//! - `state::v`: its differential, `Expr::StateDifferential`;
//! - `-a`: `-da`; `a ± b`: `da ± db`; `a * b` (also matrix products): `da * b + a * db`;
//!   `a / b`: `(da * b - a * db) / (b * b)`;
//! - `c ? a : b`: `c ? da : db`, on the same condition;
//! - a conversion between floating-point types: the same conversion of `da`;
//! - constructors, swizzles, fields and indices: the same node over the derivatives of the pieces
//!   (an index is not differentiated).
//!
//! Anything else (calls of user functions, builtins, `%`, assignments) has no single-point form;
//! sema rejects such arguments unless non-linear derivatives are allowed (quad kernels).
//!
//! A zero stays symbolic through projections and constructors (a projection of zero is zero) and
//! becomes a literal where arithmetic reads it, so the engines compute the operations the rules
//! name, `0 * b` included (NaN for an infinite `b`). The form reads operands of the argument as
//! often as the rules name them (the quotient rule reads `b` three times); the linear arguments
//! sema accepts by default have no side effects, so that is not observable.

use super::FnLower;
use metasl_ir::{
    Axis, BinaryOp, Expr, ExprId, FunctionKind, Literal, Module, Scalar, Type, UnaryOp,
};
use std::collections::HashMap;

/// Arrays with more elements than this get no zero constructor (a node per element); a form that
/// would need one has no single-point form.
const MAX_ZERO_ARRAY: u32 = 4096;

/// The derivative of one node while a form is built.
#[derive(Clone, Copy)]
enum D {
    /// Exactly zero (of the node's type), not written as a node yet.
    Zero,
    /// The node computing it.
    Node(ExprId),
}

/// One form under construction: its axis, the derivatives of the nodes seen so far and the zero
/// nodes made, by type.
struct Forward {
    axis: Axis,
    memo: HashMap<ExprId, Option<D>>,
    zeros: HashMap<Type, Option<ExprId>>,
}

/// Whether a value of `ty` has a floating-point lane (a struct: in one of its fields).
fn has_float_lanes(m: &Module, ty: &Type) -> bool {
    match ty {
        Type::Array(e, _) => has_float_lanes(m, e),
        Type::Struct(id) => m.structs[id.index()]
            .fields
            .iter()
            .any(|f| has_float_lanes(m, &f.ty)),
        t => t.is_float_based(),
    }
}

impl FnLower<'_> {
    /// The single-point form of `ddx(arg)` (`Axis::X`) or `ddy(arg)`: a node of `arg`'s type
    /// computing the derivative from the state differentials, or `None` when the argument is
    /// outside the rules.
    pub(super) fn single_point(&mut self, arg: ExprId, axis: Axis) -> Option<ExprId> {
        let mut fw = Forward {
            axis,
            memo: HashMap::new(),
            zeros: HashMap::new(),
        };
        let d = self.forward(&mut fw, arg)?;
        let ty = self.f.exprs[arg.index()].ty.clone();
        self.materialize(&mut fw, d, &ty)
    }

    /// The derivative of `e` (once per node: operands may be shared).
    fn forward(&mut self, fw: &mut Forward, e: ExprId) -> Option<D> {
        if let Some(d) = fw.memo.get(&e) {
            return *d;
        }
        let d = stacker::maybe_grow(64 * 1024, 1024 * 1024, || self.forward_node(fw, e));
        fw.memo.insert(e, d);
        d
    }

    fn node_ty(&self, e: ExprId) -> Type {
        self.f.exprs[e.index()].ty.clone()
    }

    fn forward_node(&mut self, fw: &mut Forward, e: ExprId) -> Option<D> {
        let node = &self.f.exprs[e.index()];
        let (kind, ty, span) = (node.kind.clone(), node.ty.clone(), node.span);
        if !has_float_lanes(&self.cx.module, &ty) {
            return Some(D::Zero);
        }
        let node = |lw: &mut Self, kind: Expr, ty: Type| D::Node(lw.push(kind, ty, span));
        Some(match kind {
            Expr::Literal(_)
            | Expr::Load(_)
            | Expr::Derivative { .. }
            | Expr::StateDifferential { .. } => D::Zero,
            Expr::Call { func, args }
                if args.is_empty() && self.cx.sigs[func.index()].kind == FunctionKind::Init =>
            {
                D::Zero
            }
            Expr::State(var) => node(self, Expr::StateDifferential { var, axis: fw.axis }, ty),
            Expr::Unary {
                op: UnaryOp::Neg,
                arg,
            } => {
                let da = self.forward(fw, arg)?;
                let da = self.materialize(fw, da, &ty)?;
                node(
                    self,
                    Expr::Unary {
                        op: UnaryOp::Neg,
                        arg: da,
                    },
                    ty,
                )
            }
            Expr::Binary { op, lhs, rhs } => return self.forward_binary(fw, op, lhs, rhs, &ty, e),
            Expr::Select { cond, then, else_ } => {
                let (dt, de) = (self.forward(fw, then)?, self.forward(fw, else_)?);
                if let (D::Zero, D::Zero) = (dt, de) {
                    return Some(D::Zero);
                }
                let then = self.materialize(fw, dt, &ty)?;
                let else_ = self.materialize(fw, de, &ty)?;
                node(self, Expr::Select { cond, then, else_ }, ty)
            }
            Expr::Convert { arg } => {
                let from = self.node_ty(arg);
                if !has_float_lanes(&self.cx.module, &from) {
                    return Some(D::Zero);
                }
                if !(from.is_float_based() && ty.is_float_based()) {
                    return None;
                }
                let da = self.forward(fw, arg)?;
                let da = self.materialize(fw, da, &from)?;
                node(self, Expr::Convert { arg: da }, ty)
            }
            Expr::Construct { args } => {
                let mut ds = Vec::with_capacity(args.len());
                for a in &args {
                    ds.push(self.forward(fw, *a)?);
                }
                if ds.iter().all(|d| matches!(d, D::Zero)) {
                    return Some(D::Zero);
                }
                let mut parts = Vec::with_capacity(args.len());
                for (a, d) in args.iter().zip(ds) {
                    let aty = self.node_ty(*a);
                    parts.push(match d {
                        D::Node(n) => n,
                        // A piece without float lanes is never read as a derivative (every reader
                        // of such a value is zero by the first rule): its own value will do where
                        // it has no zero constructor (strings, textures).
                        D::Zero if !has_float_lanes(&self.cx.module, &aty) => {
                            self.zero(fw, &aty).unwrap_or(*a)
                        }
                        D::Zero => self.zero(fw, &aty)?,
                    });
                }
                node(self, Expr::Construct { args: parts }, ty)
            }
            Expr::Swizzle { base, lanes } => match self.forward(fw, base)? {
                D::Zero => D::Zero,
                D::Node(base) => node(self, Expr::Swizzle { base, lanes }, ty),
            },
            Expr::Field { base, field } => match self.forward(fw, base)? {
                D::Zero => D::Zero,
                D::Node(base) => node(self, Expr::Field { base, field }, ty),
            },
            Expr::Index { base, index } => match self.forward(fw, base)? {
                D::Zero => D::Zero,
                D::Node(base) => node(self, Expr::Index { base, index }, ty),
            },
            _ => return None,
        })
    }

    /// Sum, difference, product and quotient rules (`e` is `lhs op rhs`, of type `ty`).
    fn forward_binary(
        &mut self,
        fw: &mut Forward,
        op: BinaryOp,
        lhs: ExprId,
        rhs: ExprId,
        ty: &Type,
        e: ExprId,
    ) -> Option<D> {
        let span = self.f.exprs[e.index()].span;
        let (lt, rt) = (self.node_ty(lhs), self.node_ty(rhs));
        let bin = |lw: &mut Self, op: BinaryOp, lhs: ExprId, rhs: ExprId, ty: &Type| {
            lw.push(Expr::Binary { op, lhs, rhs }, ty.clone(), span)
        };
        let (da, db) = match op {
            BinaryOp::Add | BinaryOp::Sub | BinaryOp::Mul | BinaryOp::MatMul | BinaryOp::Div => {
                (self.forward(fw, lhs)?, self.forward(fw, rhs)?)
            }
            _ => return None,
        };
        if matches!(op, BinaryOp::Add | BinaryOp::Sub) && matches!((da, db), (D::Zero, D::Zero)) {
            return Some(D::Zero);
        }
        let da = self.materialize(fw, da, &lt)?;
        let db = self.materialize(fw, db, &rt)?;
        Some(D::Node(match op {
            BinaryOp::Add | BinaryOp::Sub => bin(self, op, da, db, ty),
            // d(a * b) = da * b + a * db
            BinaryOp::Mul | BinaryOp::MatMul => {
                let t1 = bin(self, op, da, rhs, ty);
                let t2 = bin(self, op, lhs, db, ty);
                bin(self, BinaryOp::Add, t1, t2, ty)
            }
            // d(a / b) = (da * b - a * db) / (b * b)
            _ => {
                let t1 = bin(self, BinaryOp::Mul, da, rhs, ty);
                let t2 = bin(self, BinaryOp::Mul, lhs, db, ty);
                let num = bin(self, BinaryOp::Sub, t1, t2, ty);
                let bb = bin(self, BinaryOp::Mul, rhs, rhs, &rt);
                bin(self, BinaryOp::Div, num, bb, ty)
            }
        }))
    }

    /// A node for `d`, of type `ty`.
    fn materialize(&mut self, fw: &mut Forward, d: D, ty: &Type) -> Option<ExprId> {
        match d {
            D::Node(n) => Some(n),
            D::Zero => self.zero(fw, ty),
        }
    }

    /// A node computing the zero value of `ty` (one per type and form), if the IR can write one.
    fn zero(&mut self, fw: &mut Forward, ty: &Type) -> Option<ExprId> {
        if let Some(z) = fw.zeros.get(ty) {
            return *z;
        }
        let z = self.make_zero(fw, ty);
        fw.zeros.insert(ty.clone(), z);
        z
    }

    fn make_zero(&mut self, fw: &mut Forward, ty: &Type) -> Option<ExprId> {
        let span = self.f.span;
        let literal = match ty {
            Type::Scalar(Scalar::Bool) => Some(Literal::Bool(false)),
            Type::Scalar(Scalar::Int) | Type::Enum(_) | Type::BsdfComponents => {
                Some(Literal::Int(0))
            }
            Type::Scalar(Scalar::Float | Scalar::Half) => Some(Literal::Float(0.0)),
            Type::Scalar(Scalar::Double) => Some(Literal::Double(0.0)),
            _ => None,
        };
        if let Some(lit) = literal {
            return Some(self.push(Expr::Literal(lit), ty.clone(), span));
        }
        let args = match ty {
            Type::Struct(id) => {
                let fields: Vec<Type> = self.cx.module.structs[id.index()]
                    .fields
                    .iter()
                    .map(|f| f.ty.clone())
                    .collect();
                let mut args = Vec::with_capacity(fields.len());
                for f in &fields {
                    args.push(self.zero(fw, f)?);
                }
                args
            }
            Type::Array(e, Some(n)) if *n <= MAX_ZERO_ARRAY => {
                vec![self.zero(fw, e)?; *n as usize]
            }
            // Vectors, matrices, colors, spectra: one zero lane, broadcast.
            _ => vec![self.zero(fw, &Type::Scalar(ty.scalar()?))?],
        };
        Some(self.push(Expr::Construct { args }, ty.clone(), span))
    }
}
