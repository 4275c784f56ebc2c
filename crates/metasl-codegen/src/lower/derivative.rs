//! `ddx`/`ddy` in single-point kernels: forward-mode differentiation of the argument from the state
//! differentials (`CallContext::state_dx`/`state_dy`), by the interpreter's rules.

use crate::error::Result;
use cranelift_codegen::ir::InstBuilder;
use cranelift_module::Module;
use metasl_ir::{Axis, BinaryOp, Expr, ExprId, UnaryOp};

use crate::lower::values::{LaneValues, Val};
use crate::lower::{Lower, unsupported};

impl<'a, 'b, 'c, M: Module> Lower<'a, 'b, 'c, M> {
    /// Single-point `ddx`/`ddy`: forward-mode derivative from the state differentials (the interpreter's
    /// rules: constants and loads have derivative zero; sums, products and quotients by their rules).
    pub(super) fn derivative(&mut self, e: ExprId, axis: Axis) -> Result<Val> {
        let f = self.func();
        let node = &f.exprs[e.index()];
        let ty = node.ty.clone();
        match &node.kind {
            Expr::Literal(_) | Expr::Load(_) | Expr::Derivative { .. } | Expr::Call { .. } => {
                self.zero(&ty)
            }
            Expr::State(v) => {
                let block = if axis == Axis::X {
                    self.state_dx
                } else {
                    self.state_dy
                };
                self.state_var(*v, block)
            }
            Expr::Unary {
                op: UnaryOp::Neg,
                arg,
            } => {
                let d = self.derivative(*arg, axis)?;
                Ok(Val::Lanes(
                    d.lanes().iter().map(|x| self.b.ins().fneg(*x)).collect(),
                ))
            }
            Expr::Binary {
                op: op @ (BinaryOp::Add | BinaryOp::Sub),
                lhs,
                rhs,
            } => {
                let (lt, rt) = (self.node_ty(*lhs).clone(), self.node_ty(*rhs).clone());
                let (da, db) = (self.derivative(*lhs, axis)?, self.derivative(*rhs, axis)?);
                self.binary_values(*op, da, &lt, db, &rt, &ty)
            }
            Expr::Binary {
                op: op @ (BinaryOp::Mul | BinaryOp::MatMul),
                lhs,
                rhs,
            } => {
                let (lt, rt) = (self.node_ty(*lhs).clone(), self.node_ty(*rhs).clone());
                let (a, b) = (self.expr(*lhs)?, self.expr(*rhs)?);
                let (da, db) = (self.derivative(*lhs, axis)?, self.derivative(*rhs, axis)?);
                let t1 = self.binary_values(*op, da, &lt, b, &rt, &ty)?;
                let t2 = self.binary_values(*op, a, &lt, db, &rt, &ty)?;
                self.binary_values(BinaryOp::Add, t1, &ty, t2, &ty, &ty)
            }
            Expr::Binary {
                op: BinaryOp::Div,
                lhs,
                rhs,
            } if !ty.is_int_based() => {
                let (lt, rt) = (self.node_ty(*lhs).clone(), self.node_ty(*rhs).clone());
                let (a, b) = (self.expr(*lhs)?, self.expr(*rhs)?);
                let (da, db) = (self.derivative(*lhs, axis)?, self.derivative(*rhs, axis)?);
                let t1 = self.binary_values(BinaryOp::Mul, da, &lt, b.clone(), &rt, &ty)?;
                let t2 = self.binary_values(BinaryOp::Mul, a, &lt, db, &rt, &ty)?;
                let num = self.binary_values(BinaryOp::Sub, t1, &ty, t2, &ty, &ty)?;
                let bb = self.binary_values(BinaryOp::Mul, b.clone(), &rt, b, &rt, &rt)?;
                self.binary_values(BinaryOp::Div, num, &ty, bb, &rt, &ty)
            }
            Expr::Convert { arg } => {
                let from = self.node_ty(*arg).clone();
                let d = self.derivative(*arg, axis)?;
                self.convert(d, &from, &ty)
            }
            Expr::Swizzle { base, lanes } => {
                let d = self.derivative(*base, axis)?;
                Ok(Val::Lanes(
                    lanes.iter().map(|&l| d.lanes()[l as usize]).collect(),
                ))
            }
            Expr::Field { base, field } => {
                let bty = self.node_ty(*base).clone();
                let d = self.derivative(*base, axis)?;
                self.field_of(d, &bty, *field)
            }
            Expr::Index { base, index } => {
                let bty = self.node_ty(*base).clone();
                let d = self.derivative(*base, axis)?;
                let i = self.scalar(*index)?;
                self.index_of(d, &bty, i)
            }
            Expr::Construct { args } => {
                let mut lanes = Vec::new();
                for a in args {
                    let d = self.derivative(*a, axis)?;
                    lanes.extend(d.lanes().iter().copied());
                }
                let n = ty.component_count().unwrap_or(1) as usize;
                if lanes.len() == 1 && n > 1 {
                    lanes = vec![lanes[0]; n];
                }
                Ok(Val::Lanes(lanes.into()))
            }
            Expr::Select { cond, then, else_ } => {
                let c = self.scalar(*cond)?;
                let (tb, eb, merge) = (
                    self.b.create_block(),
                    self.b.create_block(),
                    self.b.create_block(),
                );
                self.b.ins().brif(c, tb, &[], eb, &[]);
                self.enter(tb);
                let a = self.derivative(*then, axis)?;
                let args = self.val_params(&a, &ty, merge)?;
                self.b.ins().jump(merge, &args);
                self.enter(eb);
                let b = self.derivative(*else_, axis)?;
                let bargs: Vec<cranelift_codegen::ir::BlockArg> =
                    b.lanes().iter().map(|v| (*v).into()).collect();
                self.b.ins().jump(merge, &bargs);
                self.enter(merge);
                Ok(Val::Lanes(LaneValues::from_slice(
                    self.b.block_params(merge),
                )))
            }
            _ => Err(unsupported(
                "derivative of a non-linear expression (needs a quad kernel)",
            )),
        }
    }
}
