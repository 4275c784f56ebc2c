//! Statements and control flow: blocks, `if` (with if-conversion to selects when both sides are short and
//! pure), loops with `break`/`continue` and a check point on each back edge, `switch`, `return`; the
//! check point itself (budget and interrupt, [`Lower::check_point`]); and the speculation rules that
//! decide when both arms of a choice are computed instead of branching.

use crate::error::Result;
use crate::layout::is_flat;
use cranelift_codegen::ir::condcodes::IntCC;
use cranelift_codegen::ir::{Block, InstBuilder, MemFlagsData, Value, types};
use cranelift_frontend::Variable;
use cranelift_module::Module;
use metasl_ir::{
    Arg, BinaryOp, Builtin, Expr, ExprId, Literal, Place, PlaceRoot, Projection, Scalar, Stmt, Type,
};

use crate::abi::{STATUS_BUDGET_EXHAUSTED, STATUS_INTERRUPTED};
use crate::lower::Lower;
use crate::lower::values::Slot;

/// Largest number of expression nodes evaluated unconditionally in place of a branch (both arms of a
/// `?:` or an `if`, the right operand of `&&`/`||`): enough for typical masks and clamps, small enough
/// that computing the untaken side costs less than a mispredicted branch would.
pub(super) const SPECULATION_BUDGET: usize = 24;

impl<'a, 'b, 'c, M: Module> Lower<'a, 'b, 'c, M> {
    pub(super) fn is_filled(&self) -> bool {
        // A block is filled once its last instruction is a terminator.
        let Some(block) = self.b.current_block() else {
            return true;
        };
        match self.b.func.layout.last_inst(block) {
            Some(inst) => self.b.func.dfg.insts[inst].opcode().is_terminator(),
            // The empty block after a `return`/`break`/`continue` is unreachable: it needs no jump,
            // which would give the target a dead predecessor (and a block parameter, fed with zeros, for
            // every variable live there).
            None => self.dead == Some(block),
        }
    }

    /// Switches to `block`, all of whose predecessors have been emitted, and seals it: the SSA builder
    /// then resolves variables there directly, instead of through placeholder block parameters and the
    /// zero constants it makes for them (most of a large program's instructions otherwise). Loop headers
    /// are sealed after their back edge instead.
    pub(super) fn enter(&mut self, block: Block) {
        self.b.switch_to_block(block);
        self.b.seal_block(block);
    }

    /// After a jump/return, code that follows is unreachable: give it a fresh block.
    pub(super) fn continue_unreachable(&mut self) {
        let dead = self.b.create_block();
        self.enter(dead);
        self.dead = Some(dead);
    }

    /// Whether `e` may be evaluated unconditionally: it writes nothing, calls nothing, lowers to
    /// straight-line code (no branch, no bounds check) and costs at most `budget` nodes in all (which it
    /// uses up). Both arms of such a `?:`, `if` or `&&`/`||` are computed and selected between.
    pub(super) fn speculatable(&self, e: ExprId, budget: &mut usize) -> bool {
        use BinaryOp::*;
        let f = self.func();
        let m = self.ir();
        let mut todo = vec![e];
        while let Some(e) = todo.pop() {
            if *budget == 0 {
                return false;
            }
            *budget -= 1;
            let node = &f.exprs[e.index()];
            if !is_flat(m, &node.ty) || node.ty == Type::Spectrum {
                return false;
            }
            let ok = match &node.kind {
                Expr::Literal(lit) => !matches!(lit, Literal::String(_)),
                Expr::Load(place) => self.plain_place(place),
                Expr::State(_) | Expr::StateDifferential { .. } => true,
                Expr::Unary { .. } | Expr::Construct { .. } | Expr::Swizzle { .. } => true,
                Expr::Field { .. } => true,
                Expr::Convert { arg } => {
                    let from = &f.exprs[arg.index()].ty;
                    let flags = |t: &Type| matches!(t, Type::Enum(_) | Type::BsdfComponents);
                    (from.is_numeric() && node.ty.is_numeric())
                        || (flags(from) && node.ty == Type::INT)
                        || (*from == Type::INT && flags(&node.ty))
                }
                Expr::Binary { op, .. } => {
                    let int = node.ty.scalar() == Some(Scalar::Int);
                    let traps_or_calls = matches!(op, Rem | MatMul) || (int && *op == Div);
                    !traps_or_calls
                }
                Expr::Select { .. } | Expr::SelectLanes { .. } => true,
                Expr::Builtin { func, args } => {
                    matches!(
                        func,
                        Builtin::Abs
                            | Builtin::Min
                            | Builtin::Max
                            | Builtin::Clamp
                            | Builtin::Saturate
                            | Builtin::Lerp
                            | Builtin::Step
                            | Builtin::Dot
                    ) && args.iter().all(|a| matches!(a, Arg::Value(_)))
                }
                _ => false,
            };
            if !ok {
                return false;
            }
            todo.extend(node.kind.operands());
        }
        true
    }

    /// A place with no array index in its path (so reading or writing it needs no bounds check).
    pub(super) fn plain_place(&self, place: &Place) -> bool {
        !place.path.iter().any(|p| matches!(p, Projection::Index(_)))
    }

    /// When both branches of an `if` are short lists of assignments to flat locals with cheap, pure
    /// right-hand sides: the variables they write (the `if` then becomes selects, see [`Self::if_convert`]).
    pub(super) fn if_convertible(&self, then: &[Stmt], else_: &[Stmt]) -> Option<Vec<Variable>> {
        let mut budget = SPECULATION_BUDGET;
        let mut vars = Vec::new();
        for s in then.iter().chain(else_) {
            let Stmt::Expr(e) = s else { return None };
            let Expr::Assign { place, op, value } = &self.func().exprs[e.index()].kind else {
                return None;
            };
            let PlaceRoot::Local(l) = place.root else {
                return None;
            };
            let Slot::Vars(lanes) = &self.frame().locals[l.index()] else {
                return None;
            };
            let compound_ok = match op {
                None => true,
                Some(BinaryOp::Rem | BinaryOp::MatMul | BinaryOp::And | BinaryOp::Or) => false,
                Some(BinaryOp::Div) => self.node_ty(*value).scalar() != Some(Scalar::Int),
                Some(_) => true,
            };
            if !compound_ok || !self.plain_place(place) || !self.speculatable(*value, &mut budget) {
                return None;
            }
            for v in lanes {
                if !vars.contains(v) {
                    vars.push(*v);
                }
            }
        }
        Some(vars)
    }

    /// An `if` without branches: both sides run on the values from before, then each variable either
    /// side writes takes `select(c, then value, else value)`.
    pub(super) fn if_convert(
        &mut self,
        c: Value,
        then: &[Stmt],
        else_: &[Stmt],
        vars: &[Variable],
    ) -> Result<()> {
        let before: Vec<Value> = vars.iter().map(|v| self.b.use_var(*v)).collect();
        self.block(then)?;
        let taken: Vec<Value> = vars.iter().map(|v| self.b.use_var(*v)).collect();
        for (v, x) in vars.iter().zip(&before) {
            self.b.def_var(*v, *x);
        }
        self.block(else_)?;
        for (v, t) in vars.iter().zip(&taken) {
            let e = self.b.use_var(*v);
            if *t != e {
                let chosen = self.select_branchless(c, *t, e);
                self.b.def_var(*v, chosen);
            }
        }
        Ok(())
    }

    /// Lowers a block. An `else if` chain nests blocks as deep as it is long (the front end does not
    /// count chains as nesting): grow the stack on demand.
    pub(super) fn block(&mut self, stmts: &[Stmt]) -> Result<()> {
        stacker::maybe_grow(64 * 1024, 1024 * 1024, || {
            for s in stmts {
                self.stmt(s)?;
            }
            Ok(())
        })
    }

    pub(super) fn stmt(&mut self, s: &Stmt) -> Result<()> {
        match s {
            Stmt::Expr(e) => {
                self.expr(*e)?;
            }
            Stmt::Init { local, value } => {
                let ty = self.func().locals[local.index()].ty.clone();
                let slot = self.frame().locals[local.index()].clone();
                if let (None, Slot::Mem(addr)) = (value, &slot) {
                    // Zeroed where it lives, not through a zero temporary.
                    self.zero_mem(*addr, &ty);
                    return Ok(());
                }
                let v = match value {
                    Some(e) => self.expr(*e)?,
                    None => self.zero(&ty)?,
                };
                if let Slot::Vars(vars) = &slot
                    && self.x4()
                {
                    self.declare_here(vars);
                }
                self.write_slot(&slot, &ty, &v)?;
            }
            Stmt::If { cond, then, else_ } if self.x4() => {
                let c = self.scalar(*cond)?;
                if self.is_uniform(*cond) {
                    self.quad_uniform_if(c, then, else_)?;
                } else {
                    self.quad_if(c, then, else_)?;
                }
            }
            Stmt::Loop { body, continuing } if self.x4() && self.is_uniform_loop(s) => {
                self.quad_uniform_loop(body, continuing)?
            }
            Stmt::Loop { body, continuing } if self.x4() => self.quad_loop(body, continuing)?,
            Stmt::Switch { selector, cases } if self.x4() => {
                let sel = self.scalar(*selector)?;
                self.quad_switch(sel, cases)?;
            }
            Stmt::Break if self.x4() => self.quad_break(false),
            Stmt::Continue if self.x4() => self.quad_break(true),
            Stmt::Return(v) if self.x4() => self.quad_return(*v)?,
            Stmt::If { cond, then, else_ } => {
                let c = self.scalar(*cond)?;
                if let Some(vars) = self.if_convertible(then, else_) {
                    return self.if_convert(c, then, else_, &vars);
                }
                let merge = self.b.create_block();
                let (tb, lower_then) = self.branch_target(then, merge);
                let (eb, lower_else) = self.branch_target(else_, merge);
                if tb == eb {
                    self.b.ins().jump(tb, &[]);
                } else {
                    self.b.ins().brif(c, tb, &[], eb, &[]);
                }
                for (body, block, lower) in [(then, tb, lower_then), (else_, eb, lower_else)] {
                    if lower {
                        self.enter(block);
                        self.block(body)?;
                        if !self.is_filled() {
                            self.b.ins().jump(merge, &[]);
                        }
                    }
                }
                self.enter(merge);
            }
            Stmt::Loop { body, continuing } => {
                let (header, cont, exit) = (
                    self.b.create_block(),
                    self.b.create_block(),
                    self.b.create_block(),
                );
                self.b.ins().jump(header, &[]);
                self.b.switch_to_block(header);
                self.frames
                    .last_mut()
                    .expect("frame")
                    .targets
                    .push((exit, Some(cont)));
                self.block(body)?;
                if self.continued.contains(&cont) {
                    if !self.is_filled() {
                        self.b.ins().jump(cont, &[]);
                    }
                    self.enter(cont);
                }
                self.frames.last_mut().expect("frame").targets.pop();
                // `continuing` may not break or continue (validated), so it needs no targets.
                self.frames
                    .last_mut()
                    .expect("frame")
                    .targets
                    .push((exit, None));
                self.block(continuing)?;
                self.frames.last_mut().expect("frame").targets.pop();
                if !self.is_filled() {
                    self.check_point();
                    self.b.ins().jump(header, &[]);
                }
                // The back edge is the header's last predecessor.
                self.b.seal_block(header);
                self.enter(exit);
            }
            Stmt::Switch { selector, cases } => {
                let sel = self.scalar(*selector)?;
                let exit = self.b.create_block();
                let bodies: Vec<Block> = cases.iter().map(|_| self.b.create_block()).collect();
                let default = cases
                    .iter()
                    .position(|c| c.default)
                    .map_or(exit, |i| bodies[i]);
                let mut sw = cranelift_frontend::Switch::new();
                for (c, blk) in cases.iter().zip(&bodies) {
                    for v in &c.values {
                        sw.set_entry(u128::from(*v as u32), *blk);
                    }
                }
                sw.emit(self.b, sel, default);
                self.frames
                    .last_mut()
                    .expect("frame")
                    .targets
                    .push((exit, None));
                for (i, c) in cases.iter().enumerate() {
                    self.enter(bodies[i]);
                    self.block(&c.body)?;
                    if !self.is_filled() {
                        let next = bodies.get(i + 1).copied().unwrap_or(exit);
                        self.b.ins().jump(next, &[]);
                    }
                }
                self.frames.last_mut().expect("frame").targets.pop();
                self.enter(exit);
            }
            Stmt::Break => {
                let target = self.frame().targets.last().map(|t| t.0);
                if let Some(t) = target {
                    self.b.ins().jump(t, &[]);
                    self.continue_unreachable();
                }
            }
            Stmt::Continue => {
                let target = self.frame().targets.iter().rev().find_map(|t| t.1);
                if let Some(t) = target {
                    self.continued.push(t);
                    self.b.ins().jump(t, &[]);
                    self.continue_unreachable();
                }
            }
            Stmt::Return(v) => {
                self.set_return_value(*v)?;
                let frame = self.frames.last_mut().expect("frame");
                let rb = *frame.ret_block.get_or_insert_with(|| self.b.create_block());
                self.b.ins().jump(rb, &[]);
                self.continue_unreachable();
            }
            Stmt::Block(b) => self.block(b)?,
        }
        Ok(())
    }

    /// Where a branch of an `if` with `body` goes, and whether `body` must be lowered there: an empty
    /// body goes to `merge`, a lone `break` or `continue` straight to its target; anything else to a
    /// new block.
    pub(super) fn branch_target(&mut self, body: &[Stmt], merge: Block) -> (Block, bool) {
        let targets = &self.frame().targets;
        match body {
            [] => (merge, false),
            [Stmt::Break] => match targets.last() {
                Some(&(exit, _)) => (exit, false),
                None => (merge, false),
            },
            [Stmt::Continue] => match targets.iter().rev().find_map(|t| t.1) {
                Some(cont) => {
                    self.continued.push(cont);
                    (cont, false)
                }
                None => (merge, false),
            },
            _ => (self.b.create_block(), true),
        }
    }

    /// `c ? a : b` without a branch, for a condition that depends on the data (an if-converted `if`, a
    /// speculated `?:`, a dynamic index, the BSDF helpers' masks). x64 lowers a float `select` to a
    /// conditional jump around a move, which mispredicts on such conditions as a real branch would
    /// (bsdf_select's lobe masks); done on the bit patterns it is a `cmov`. Conditions that almost
    /// always go one way (bounds, NaN and zero checks inside the math) keep the plain `select`.
    pub(super) fn select_branchless(&mut self, c: Value, a: Value, b: Value) -> Value {
        if self.b.func.dfg.value_type(a).is_vector() {
            return self.bitselect_lanes(c, a, b);
        }
        let int_ty = match self.b.func.dfg.value_type(a) {
            types::F32 => types::I32,
            types::F64 => types::I64,
            _ => return self.b.ins().select(c, a, b),
        };
        let float_ty = self.b.func.dfg.value_type(a);
        let flags = MemFlagsData::new();
        let ai = self.b.ins().bitcast(int_ty, flags, a);
        let bi = self.b.ins().bitcast(int_ty, flags, b);
        let r = self.b.ins().select(c, ai, bi);
        self.b.ins().bitcast(float_ty, flags, r)
    }

    /// Evaluates a `return`'s value into the frame's return slot.
    pub(super) fn set_return_value(&mut self, value: Option<ExprId>) -> Result<()> {
        if let Some(e) = value {
            let val = self.expr(e)?;
            let ty = self.func().ret.clone();
            if let Some(slot) = self.frame().ret_vars.clone() {
                self.write_slot(&slot, &ty, &val)?;
            }
        }
        Ok(())
    }

    /// A check point (a loop back edge or the entry of a compiled function): with a budget, spends one
    /// unit or ends the call with [`STATUS_BUDGET_EXHAUSTED`] when none is left (or inlined entries
    /// overspent, [`Self::spend_unit`]); then, with interrupts, ends it with [`STATUS_INTERRUPTED`] when
    /// the flag is set. The interpreter checks in the same order.
    pub(super) fn check_point(&mut self) {
        let abort = self.abort;
        if let Some(var) = self.budget_left {
            let left = self.b.use_var(var);
            let out = self.b.ins().icmp_imm_s(IntCC::SignedLessThan, left, 1);
            let status = self
                .b
                .ins()
                .iconst(types::I32, i64::from(STATUS_BUDGET_EXHAUSTED));
            let go = self.b.create_block();
            self.b.ins().brif(out, abort, &[status.into()], go, &[]);
            self.enter(go);
            let next = self.b.ins().iadd_imm_s(left, -1);
            self.b.def_var(var, next);
        }
        if let Some(flag) = self.interrupt_flag {
            // An atomic load: Cranelift may neither merge it with an earlier read of the flag nor move
            // it out of a loop, as it could a plain load of memory the code never writes.
            let set = self
                .b
                .ins()
                .atomic_load(types::I8, MemFlagsData::trusted(), flag);
            let status = self
                .b
                .ins()
                .iconst(types::I32, i64::from(STATUS_INTERRUPTED));
            let go = self.b.create_block();
            self.b.ins().brif(set, abort, &[status.into()], go, &[]);
            self.enter(go);
        }
    }

    /// Ends the call with [`STATUS_BUDGET_EXHAUSTED`] if inlined entries spent more than was left:
    /// before the entry returns, and before the units left are handed to a function called out of
    /// line (whose entry could not tell them from a large budget).
    pub(super) fn settle_budget(&mut self) {
        if let Some(var) = self.budget_left {
            let left = self.b.use_var(var);
            let over = self.b.ins().icmp_imm_s(IntCC::SignedLessThan, left, 0);
            let status = self
                .b
                .ins()
                .iconst(types::I32, i64::from(STATUS_BUDGET_EXHAUSTED));
            let go = self.b.create_block();
            let abort = self.abort;
            self.b.ins().brif(over, abort, &[status.into()], go, &[]);
            self.enter(go);
        }
    }

    /// The check point at the entry of an inlined function, without its check: one unit spent, checked
    /// by the next [`Self::check_point`] or [`Self::settle_budget`] (see the module docs).
    pub(super) fn spend_unit(&mut self) {
        if let Some(var) = self.budget_left {
            let left = self.b.use_var(var);
            let next = self.b.ins().iadd_imm_s(left, -1);
            self.b.def_var(var, next);
        }
    }
}
