//! Control flow in quad kernels: divergent `if`, `?:`, `&&`/`||`, `switch` and loops under the execution
//! mask, uniform ones as real branches, `break`/`continue`/`return` per lane.

use crate::error::Result;
use cranelift_codegen::ir::condcodes::IntCC;
use cranelift_codegen::ir::{InstBuilder, Value, types};
use cranelift_frontend::Variable;
use cranelift_module::Module;
use metasl_ir::{ExprId, Stmt, Type};

use crate::lower::Lower;
use crate::lower::values::Val;

/// The masks of one loop (or `switch`) in a quad kernel: the lanes that left it by `break`, and (loops
/// only) the lanes that skipped to the next iteration by `continue`.
#[derive(Clone, Copy, Debug)]
pub(in crate::lower) struct LaneExits {
    pub(in crate::lower) broke: Variable,
    pub(in crate::lower) continued: Option<Variable>,
}

/// Where `break` and `continue` go in a quad kernel: out of a divergent loop or `switch` by masks, or
/// out of a uniform loop ([`super::uniform`]) by a jump, every executing lane together.
#[derive(Clone, Copy, Debug)]
pub(in crate::lower) enum QuadTarget {
    Masked(LaneExits),
    Uniform {
        exit: cranelift_codegen::ir::Block,
        cont: Option<cranelift_codegen::ir::Block>,
    },
}

impl<'a, 'b, 'c, M: Module> Lower<'a, 'b, 'c, M> {
    // ---- masked control flow ----------------------------------------------------------------

    /// Whether `stmts` can take lanes out of the flow that reaches their end (`break`, `continue` or
    /// `return` anywhere inside, except `break`/`continue` of a loop or `switch` inside them).
    pub(in crate::lower) fn may_leave(stmts: &[Stmt], in_loop: bool, in_switch: bool) -> bool {
        stmts.iter().any(|s| match s {
            Stmt::Return(_) => true,
            Stmt::Break => !in_loop && !in_switch,
            Stmt::Continue => !in_loop,
            Stmt::If { then, else_, .. } => {
                Self::may_leave(then, in_loop, in_switch)
                    || Self::may_leave(else_, in_loop, in_switch)
            }
            Stmt::Loop { body, continuing } => {
                Self::may_leave(body, true, false) || Self::may_leave(continuing, true, false)
            }
            Stmt::Switch { cases, .. } => cases
                .iter()
                .any(|c| Self::may_leave(&c.body, in_loop, true)),
            Stmt::Block(b) => Self::may_leave(b, in_loop, in_switch),
            Stmt::Expr(_) | Stmt::Init { .. } => false,
        })
    }

    /// A mask variable starting at no lanes.
    fn mask_var(&mut self) -> Variable {
        let var = self.b.declare_var(types::I32X4);
        let z = self.konst(types::I32X4, 0);
        self.b.def_var(var, z);
        var
    }

    fn or_into(&mut self, var: Variable, m: Value) {
        let old = self.b.use_var(var);
        let new = self.b.ins().bor(old, m);
        self.b.def_var(var, new);
    }

    /// Runs `body` under the lanes of `m`, skipping it when no lane is set; adds the lanes that reach
    /// its end to `after`.
    fn masked_part(
        &mut self,
        m: Value,
        after: Variable,
        body: impl FnOnce(&mut Self) -> Result<()>,
    ) -> Result<()> {
        let (run, skip) = (self.b.create_block(), self.b.create_block());
        let any = self.any_lane(m);
        self.b.ins().brif(any, run, &[], skip, &[]);
        self.enter(run);
        self.set_exec(m);
        self.region_depth += 1;
        let uniform = std::mem::replace(&mut self.uniform_ctx, false);
        let r = body(self);
        self.uniform_ctx = uniform;
        self.region_depth -= 1;
        r?;
        if !self.is_filled() {
            let reached = self.exec_mask();
            self.or_into(after, reached);
            self.b.ins().jump(skip, &[]);
        }
        self.enter(skip);
        Ok(())
    }

    /// A divergent `if`: each side under its lanes.
    pub(in crate::lower) fn quad_if(
        &mut self,
        c: Value,
        then: &[Stmt],
        else_: &[Stmt],
    ) -> Result<()> {
        let full = self.exec_full;
        let leaves = Self::may_leave(then, false, false) || Self::may_leave(else_, false, false);
        let old = self.exec_mask();
        let c = self.as_i32x4(c);
        let mt = self.b.ins().band(old, c);
        let me = self.b.ins().band_not(old, c);
        let after = self.mask_var();
        self.exec_full = false;
        if !then.is_empty() {
            self.masked_part(mt, after, |lw| lw.block(then))?;
        } else {
            self.or_into(after, mt);
        }
        if !else_.is_empty() {
            self.masked_part(me, after, |lw| lw.block(else_))?;
        } else {
            self.or_into(after, me);
        }
        let rest = self.b.use_var(after);
        self.set_exec(rest);
        // Without a way out, the lanes after the `if` are those before it.
        self.exec_full = full && !leaves;
        Ok(())
    }

    /// `c ? then : else` in a quad kernel when an arm cannot be evaluated in every lane: each arm under
    /// its lanes, the results merged.
    pub(in crate::lower) fn quad_select(
        &mut self,
        c: Value,
        then: ExprId,
        else_: ExprId,
        ty: &Type,
    ) -> Result<Val> {
        let full = self.exec_full;
        let old = self.exec_mask();
        let c = self.as_i32x4(c);
        let mt = self.b.ins().band(old, c);
        let me = self.b.ins().band_not(old, c);
        let slot = self.new_slot(ty)?;
        self.exec_full = false;
        let unused = self.mask_var();
        for (m, e) in [(mt, then), (me, else_)] {
            self.masked_part(m, unused, |lw| {
                let v = lw.expr(e)?;
                lw.write_slot(&slot, ty, &v)
            })?;
        }
        self.set_exec(old);
        self.exec_full = full;
        self.read_slot(&slot, ty)
    }

    /// A loop in a quad kernel: the body runs while any lane is in the loop.
    pub(in crate::lower) fn quad_loop(&mut self, body: &[Stmt], continuing: &[Stmt]) -> Result<()> {
        let full = self.exec_full;
        let exits = LaneExits {
            broke: self.mask_var(),
            continued: Some(self.mask_var()),
        };
        let (header, exit) = (self.b.create_block(), self.b.create_block());
        self.b.ins().jump(header, &[]);
        self.b.switch_to_block(header);
        self.exec_full = false;
        self.quad_targets.push(QuadTarget::Masked(exits));
        self.region_depth += 1;
        let uniform = std::mem::replace(&mut self.uniform_ctx, false);
        let r = self.quad_loop_body(body, continuing, exits);
        self.uniform_ctx = uniform;
        self.region_depth -= 1;
        r?;
        self.quad_targets.pop();
        self.quad_back_edge(header, exit);
        let broke = self.b.use_var(exits.broke);
        self.set_exec(broke);
        // Lanes leave a loop only by `break` (into `broke`) or `return`.
        self.exec_full = full && !Self::may_leave(body, true, false);
        Ok(())
    }

    fn quad_loop_body(
        &mut self,
        body: &[Stmt],
        continuing: &[Stmt],
        exits: LaneExits,
    ) -> Result<()> {
        self.block(body)?;
        if !self.is_filled() {
            // Lanes that continued go on with the `continuing` part.
            let cont = exits.continued.expect("loop");
            let back = self.b.use_var(cont);
            let now = self.exec_mask();
            let m = self.b.ins().bor(now, back);
            self.set_exec(m);
            let z = self.konst(types::I32X4, 0);
            self.b.def_var(cont, z);
            self.block(continuing)?;
        }
        Ok(())
    }

    /// A `switch` in a quad kernel: each case under the lanes whose selector matches it or that fell
    /// through from the case before.
    pub(in crate::lower) fn quad_switch(
        &mut self,
        sel: Value,
        cases: &[metasl_ir::SwitchCase],
    ) -> Result<()> {
        let full = self.exec_full;
        let old = self.exec_mask();
        let exits = LaneExits {
            broke: self.mask_var(),
            continued: None,
        };
        // Lanes matching some listed value; the default takes the others.
        let mut matched_any = self.konst(types::I32X4, 0);
        let mut matches = Vec::with_capacity(cases.len());
        for c in cases {
            let mut m = self.konst(types::I32X4, 0);
            for v in &c.values {
                let k = self.konst(types::I32X4, i64::from(*v) as u64);
                let eq = self.b.ins().icmp(IntCC::Equal, sel, k);
                m = self.b.ins().bor(m, eq);
            }
            matched_any = self.b.ins().bor(matched_any, m);
            matches.push(m);
        }
        self.exec_full = false;
        self.quad_targets.push(QuadTarget::Masked(exits));
        let falling = self.mask_var();
        for (c, m) in cases.iter().zip(matches) {
            let m = if c.default {
                let others = self.b.ins().bnot(matched_any);
                self.b.ins().bor(m, others)
            } else {
                m
            };
            let entering = self.b.ins().band(old, m);
            let fell = self.b.use_var(falling);
            let here = self.b.ins().bor(entering, fell);
            let z = self.konst(types::I32X4, 0);
            self.b.def_var(falling, z);
            self.masked_part(here, falling, |lw| lw.block(&c.body))?;
        }
        self.quad_targets.pop();
        let broke = self.b.use_var(exits.broke);
        let fell = self.b.use_var(falling);
        let mut rest = self.b.ins().bor(broke, fell);
        if !cases.iter().any(|c| c.default) {
            // Without a default, lanes matching no case go on after the `switch`.
            let unmatched = self.b.ins().band_not(old, matched_any);
            rest = self.b.ins().bor(rest, unmatched);
        }
        self.set_exec(rest);
        self.exec_full = full && !cases.iter().any(|c| Self::may_leave(&c.body, false, true));
        Ok(())
    }

    /// `break` or `continue` in a quad kernel: the executing lanes leave, by masks or, out of a uniform
    /// loop, by a jump.
    pub(in crate::lower) fn quad_break(&mut self, is_continue: bool) {
        enum Exit {
            Lanes(Variable),
            Jump(cranelift_codegen::ir::Block),
        }
        let exit = if is_continue {
            // The innermost loop's (a `switch` passes `continue` on).
            self.quad_targets.iter().rev().find_map(|t| match t {
                QuadTarget::Masked(e) => e.continued.map(Exit::Lanes),
                QuadTarget::Uniform { cont, .. } => cont.map(Exit::Jump),
            })
        } else {
            self.quad_targets.last().map(|t| match t {
                QuadTarget::Masked(e) => Exit::Lanes(e.broke),
                QuadTarget::Uniform { exit, .. } => Exit::Jump(*exit),
            })
        };
        match exit {
            Some(Exit::Lanes(var)) => {
                let m = self.exec_mask();
                self.or_into(var, m);
                let z = self.konst(types::I32X4, 0);
                self.set_exec(z);
            }
            Some(Exit::Jump(block)) => {
                if is_continue {
                    self.continued.push(block);
                }
                self.b.ins().jump(block, &[]);
                self.continue_unreachable();
            }
            None => {}
        }
    }

    /// The value of a uniform condition (an `i32x4` mask all executing lanes agree on), as an `i8`:
    /// whether an executing lane has it set.
    pub(in crate::lower) fn uniform_condition(&mut self, c: Value) -> Value {
        let c = self.as_i32x4(c);
        let m = if self.exec_full {
            c
        } else {
            let e = self.exec_mask();
            self.b.ins().band(c, e)
        };
        self.any_lane(m)
    }

    /// A uniform `if` in a quad kernel: a real branch; every executing lane takes the same side.
    pub(in crate::lower) fn quad_uniform_if(
        &mut self,
        c: Value,
        then: &[Stmt],
        else_: &[Stmt],
    ) -> Result<()> {
        let full = self.exec_full;
        let leaves = Self::may_leave(then, false, false) || Self::may_leave(else_, false, false);
        let cs = self.uniform_condition(c);
        let (tb, eb, merge) = (
            self.b.create_block(),
            self.b.create_block(),
            self.b.create_block(),
        );
        self.b.ins().brif(cs, tb, &[], eb, &[]);
        for (block, body) in [(tb, then), (eb, else_)] {
            self.enter(block);
            self.block(body)?;
            if !self.is_filled() {
                self.b.ins().jump(merge, &[]);
            }
        }
        self.enter(merge);
        self.exec_full = full && !leaves;
        Ok(())
    }

    /// A uniform loop in a quad kernel: a real loop, left by jumps, that also ends when no lane is left
    /// in it (every lane returned).
    pub(in crate::lower) fn quad_uniform_loop(
        &mut self,
        body: &[Stmt],
        continuing: &[Stmt],
    ) -> Result<()> {
        let full = self.exec_full;
        let (header, cont, exit) = (
            self.b.create_block(),
            self.b.create_block(),
            self.b.create_block(),
        );
        self.b.ins().jump(header, &[]);
        self.b.switch_to_block(header);
        self.quad_targets.push(QuadTarget::Uniform {
            exit,
            cont: Some(cont),
        });
        let r = self.block(body);
        self.quad_targets.pop();
        r?;
        if self.continued.contains(&cont) {
            if !self.is_filled() {
                self.b.ins().jump(cont, &[]);
            }
            self.enter(cont);
        }
        self.block(continuing)?;
        self.quad_back_edge(header, exit);
        self.exec_full = full && !Self::may_leave(body, true, false);
        Ok(())
    }

    /// The end of a quad kernel's loop body: a check point, then round again while any lane is in the
    /// loop; the code after the loop continues in `exit`.
    fn quad_back_edge(
        &mut self,
        header: cranelift_codegen::ir::Block,
        exit: cranelift_codegen::ir::Block,
    ) {
        if !self.is_filled() {
            self.check_point();
            let m = self.exec_mask();
            let any = self.any_lane(m);
            self.b.ins().brif(any, header, &[], exit, &[]);
        }
        self.b.seal_block(header);
        self.enter(exit);
    }

    /// `return` in a quad kernel: the value is written in the executing lanes, which then stop; in
    /// uniform control flow (every executing lane returns) by a jump to the end of the function.
    pub(in crate::lower) fn quad_return(&mut self, value: Option<ExprId>) -> Result<()> {
        self.set_return_value(value)?;
        if self.uniform_ctx {
            let frame = self.frames.last_mut().expect("frame");
            let rb = *frame.ret_block.get_or_insert_with(|| self.b.create_block());
            self.b.ins().jump(rb, &[]);
            self.continue_unreachable();
            return Ok(());
        }
        let z = self.konst(types::I32X4, 0);
        self.set_exec(z);
        Ok(())
    }

    /// Whether `e` is uniform in the function being lowered ([`super::uniform`]).
    pub(in crate::lower) fn is_uniform(&self, e: ExprId) -> bool {
        self.frame()
            .uniform
            .as_ref()
            .is_some_and(|u| u.expr(self.ir(), e))
    }

    /// Whether loop statement `s` of the function being lowered is uniform.
    pub(in crate::lower) fn is_uniform_loop(&self, s: &Stmt) -> bool {
        self.frame()
            .uniform
            .as_ref()
            .is_some_and(|u| u.is_uniform_loop(s))
    }
    /// `a && b` / `a || b` in a quad kernel: `b` is evaluated in the lanes where it decides the result.
    pub(in crate::lower) fn quad_short_circuit(
        &mut self,
        and: bool,
        a: Value,
        rhs: ExprId,
    ) -> Result<Val> {
        let full = self.exec_full;
        let old = self.exec_mask();
        let m = if and {
            self.b.ins().band(old, a)
        } else {
            self.b.ins().band_not(old, a)
        };
        let r = self.mask_var();
        let unused = self.mask_var();
        self.exec_full = false;
        self.masked_part(m, unused, |lw| {
            let v = lw.scalar(rhs)?;
            lw.def_lane_var(r, v);
            Ok(())
        })?;
        self.set_exec(old);
        self.exec_full = full;
        let rv = self.b.use_var(r);
        let out = if and {
            self.b.ins().band(a, rv)
        } else {
            self.b.ins().bor(a, rv)
        };
        Ok(Val::Lanes(smallvec::smallvec![out]))
    }
}
