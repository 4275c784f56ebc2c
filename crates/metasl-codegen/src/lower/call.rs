//! Calls: IR functions inlined into the caller or called at their own entry (which functions are called out
//! of line, [`out_of_line_functions`]), arguments passed in place, and calls of runtime services through
//! the [`MslRuntimeTable`].

use crate::error::Result;
use crate::layout::{flat_lanes, is_flat, size_align};
use cranelift_codegen::ir::{
    AbiParam, InstBuilder, MemFlagsData, SigRef, Type as ClifType, Value, types,
};
use cranelift_module::Module;
use metasl_ir::{
    Arg, Expr, ExprId, Function, FunctionId, FunctionKind, Module as IrModule, ParamMode, Place,
    PlaceRoot, Projection, Stmt, Type,
};
use metasl_runtime::MslRuntimeTable;
use std::mem::offset_of;

use crate::abi::{CallContext, arg_layout, entry_signature, entry_symbol};
use crate::lower::values::{Frame, LaneValues, LaneVars, Slot, Val, reg_ty};
use crate::lower::{Lower, MAX_INLINED_EXPRS, unsupported};

/// The IR expressions `f` expands to when everything it inlines is inlined, and whether each
/// function is called out of line (see
/// [`LowerOptions::inline_limit`](crate::lower::LowerOptions::inline_limit)). Only global functions
/// qualify (methods see their instance's folded inputs when specialised), and not those with unsized
/// array parameters (bound to the caller's memory by address).
pub(super) fn out_of_line_functions(ir: &IrModule, inline_limit: usize) -> Vec<bool> {
    let n = ir.functions.len();
    let callees = |f: &Function| -> Vec<FunctionId> {
        f.exprs
            .iter()
            .filter_map(|e| match e.kind {
                Expr::Call { func, .. } if func.index() < n => Some(func),
                _ => None,
            })
            .collect()
    };
    let mut call_sites = vec![0usize; n];
    for f in &ir.functions {
        for c in callees(f) {
            call_sites[c.index()] += 1;
        }
    }
    // Callees first, by an explicit stack (call chains may be long); the IR has no recursion, and a
    // function found on the stack again counts as size 0 rather than looping.
    let mut size: Vec<Option<usize>> = vec![None; n];
    let mut out_of_line = vec![false; n];
    let mut on_stack = vec![false; n];
    for root in 0..n {
        let mut stack = vec![(root, false)];
        while let Some((i, expanded)) = stack.pop() {
            if size[i].is_some() {
                continue;
            }
            let f = &ir.functions[i];
            if !expanded {
                on_stack[i] = true;
                stack.push((i, true));
                for c in callees(f) {
                    if size[c.index()].is_none() && !on_stack[c.index()] {
                        stack.push((c.index(), false));
                    }
                }
                continue;
            }
            let inlined: usize = callees(f)
                .iter()
                .map(|c| match size[c.index()] {
                    Some(s) if !out_of_line[c.index()] => s,
                    _ => 0,
                })
                .fold(0usize, usize::saturating_add);
            let total = f.exprs.len().saturating_add(inlined);
            size[i] = Some(total);
            on_stack[i] = false;
            out_of_line[i] = f.kind == FunctionKind::Global
                && (call_sites[i] >= 2 || inline_limit == 0)
                && total > inline_limit
                && !f
                    .params
                    .iter()
                    .any(|p| matches!(p.ty, Type::Array(_, None)));
        }
    }
    out_of_line
}

impl<'a, 'b, 'c, M: Module> Lower<'a, 'b, 'c, M> {
    /// Lowers `func` with `args` (one per parameter; `out` parameters start at zero): returns the result
    /// (if any) and the final values of the `out`/`inout` parameters.
    ///
    /// `alias[i]`: the memory of the caller's variable passed to `out`/`inout` parameter `i`, used as the
    /// parameter itself (see [`Self::call`]); its final value is then already in place and is not among
    /// the returned values.
    pub(super) fn inline_call(
        &mut self,
        func: FunctionId,
        args: Vec<Option<Val>>,
        alias: &[Option<Value>],
    ) -> Result<(Option<Val>, Vec<Val>)> {
        let f = self.env.ir.function(func);
        self.inlined_exprs += f.exprs.len();
        if self.inlined_exprs > MAX_INLINED_EXPRS {
            return Err(unsupported(&format!(
                "programs larger than {MAX_INLINED_EXPRS} expressions after inlining"
            )));
        }
        // Entering a function is a check point, so a call tree without loops is bounded too. Not that
        // of a global constant's initialiser, read at every use: it is one expression (no loop), and
        // what it calls checks at its own entry.
        if f.kind != FunctionKind::Init {
            self.check_point();
        }
        let ret_vars = if f.ret == Type::Void {
            None
        } else {
            Some(self.new_slot(&f.ret)?)
        };
        // Locals declared at the top level of the body are zeroed (or initialised) by their declaration,
        // which runs before any use, so they get no definition here; others (nested, where a `switch`
        // may jump past the declaration) start at zero here.
        let declared_at_top: Vec<usize> = f
            .body
            .iter()
            .filter_map(|s| match s {
                Stmt::Init { local, .. } => Some(local.index()),
                _ => None,
            })
            .collect();
        let mut locals = Vec::with_capacity(f.locals.len());
        for (i, l) in f.locals.iter().enumerate() {
            let aliased = f
                .params
                .iter()
                .zip(alias)
                .any(|(p, a)| a.is_some() && p.local.index() == i);
            if aliased {
                // Replaced by the caller's memory below.
                locals.push(Slot::Vars(LaneVars::new()));
                continue;
            }
            let is_param = f.params.iter().any(|p| p.local.index() == i);
            locals.push(match &l.ty {
                Type::Array(_, None) => Slot::Unsized {
                    addr: self.b.ins().iconst(self.ptr, 0),
                    len: self.b.ins().iconst(types::I32, 0),
                },
                t if !is_param && declared_at_top.contains(&i) => {
                    if is_flat(self.ir(), t) {
                        let vars = flat_lanes(self.ir(), t)
                            .into_iter()
                            .map(|k| self.b.declare_var(reg_ty(k)))
                            .collect();
                        Slot::Vars(vars)
                    } else {
                        let (size, align) = size_align(self.ir(), t);
                        Slot::Mem(self.stack_alloc(size, align)?)
                    }
                }
                t => self.new_slot(t)?,
            });
        }
        for ((p, v), a) in f.params.iter().zip(args).zip(alias) {
            if let Some(addr) = a {
                // The caller's memory is the parameter: an `out` one starts at zero, an `inout` one
                // holds the caller's value already.
                if p.mode == ParamMode::Out {
                    self.zero_mem(*addr, &p.ty);
                }
                locals[p.local.index()] = Slot::Mem(*addr);
                continue;
            }
            // `None` (an `out` parameter): the fresh slot already holds zero.
            let Some(v) = v else { continue };
            let slot = match (&locals[p.local.index()], v) {
                (Slot::Unsized { .. }, Val::Unsized { addr, len, .. }) => {
                    Slot::Unsized { addr, len }
                }
                (
                    Slot::Unsized { .. },
                    Val::Mem {
                        addr,
                        ty: Type::Array(_, Some(n)),
                    },
                ) => Slot::Unsized {
                    addr,
                    len: self.b.ins().iconst(types::I32, i64::from(n)),
                },
                (slot, v) => {
                    let slot = slot.clone();
                    self.write_slot(&slot, &p.ty, &v)?;
                    slot
                }
            };
            locals[p.local.index()] = slot;
        }
        self.frames.push(Frame {
            func,
            locals,
            ret_block: None,
            ret_vars,
            targets: Vec::new(),
        });
        // A `return` that ends the body falls through into the code after the call.
        let (body, tail_return) = match f.body.split_last() {
            Some((Stmt::Return(v), rest)) => (rest, Some(v)),
            _ => (&f.body[..], None),
        };
        self.block(body)?;
        if let (Some(v), false) = (tail_return, self.is_filled()) {
            self.set_return_value(*v)?;
        }
        if let Some(ret_block) = self.frame().ret_block {
            if !self.is_filled() {
                self.b.ins().jump(ret_block, &[]);
            }
            self.enter(ret_block);
        }
        let frame = self.frames.pop().expect("frame pushed above");
        let ret = match &frame.ret_vars {
            Some(slot) => Some(self.take_slot(slot, &f.ret)?),
            None => None,
        };
        let mut outs = Vec::new();
        for (p, a) in f.params.iter().zip(alias) {
            if p.mode != ParamMode::In && a.is_none() {
                let slot = frame.locals[p.local.index()].clone();
                outs.push(self.take_slot(&slot, &p.ty)?);
            }
        }
        Ok((ret, outs))
    }

    /// A call of `func`'s entry: the arguments go to an argument block on this function's stack, the
    /// callee gets a copy of this call's context pointing to it, and the results (the return value, then
    /// every `out`/`inout` parameter in order, as [`Lower::inline_call`] gives them) are read back from
    /// the block. The callee's budget and interrupt flag are this call's: it starts with the units left
    /// here and this call continues with what it leaves; when it ends early, this call ends with its
    /// status.
    pub(super) fn out_of_line_call(
        &mut self,
        func: FunctionId,
        args: Vec<Option<Val>>,
    ) -> Result<(Option<Val>, Vec<Val>)> {
        let f = self.env.ir.function(func);
        let layout = arg_layout(self.env.ir, f);
        let block = self.stack_alloc(layout.size, 16)?;
        for (i, (p, v)) in f.params.iter().zip(&args).enumerate() {
            // `out` parameters start at zero in the callee; nothing to pass.
            let Some(v) = v else { continue };
            let addr = self.b.ins().iadd_imm_s(block, i64::from(layout.offsets[i]));
            self.store_value(addr, &p.ty, v)?;
        }
        let size = std::mem::size_of::<CallContext>() as u32;
        let child = self.stack_alloc(size, 8)?;
        let flags = MemFlagsData::trusted();
        let (scratch, scratch_size) = self.callee_scratch();
        for (field, value) in [
            (offset_of!(CallContext, runtime), self.runtime),
            (offset_of!(CallContext, state), self.state),
            (offset_of!(CallContext, state_dx), self.state_dx),
            (offset_of!(CallContext, state_dy), self.state_dy),
            (offset_of!(CallContext, instance), self.instance),
            (offset_of!(CallContext, args), block),
            (offset_of!(CallContext, scratch), scratch),
            (offset_of!(CallContext, scratch_size), scratch_size),
        ] {
            self.b.ins().store(flags, value, child, field as i32);
        }
        let budget = offset_of!(CallContext, budget) as i32;
        if let Some(var) = self.budget_left {
            let left = self.b.use_var(var);
            self.b.ins().store(flags, left, child, budget);
        }
        if let Some(flag) = self.interrupt_flag {
            let at = offset_of!(CallContext, interrupt) as i32;
            self.b.ins().store(flags, flag, child, at);
        }
        let sig = entry_signature(self.module);
        let id = self
            .module
            .declare_function(&entry_symbol(func), cranelift_module::Linkage::Local, &sig)
            .map_err(|e| unsupported(&format!("declaring `{}`: {e}", f.name)))?;
        self.env.called.borrow_mut().push(func);
        self.callees.push(func);
        let callee = self.module.declare_func_in_func(id, self.b.func);
        let call = self.b.ins().call(callee, &[child]);
        let status = self.b.inst_results(call)[0];
        if let Some(var) = self.budget_left {
            let left = self.b.ins().load(types::I64, flags, child, budget);
            self.b.def_var(var, left);
        }
        if self.budget_left.is_some() || self.interrupt_flag.is_some() {
            let go = self.b.create_block();
            let abort = self.abort;
            self.b.ins().brif(status, abort, &[status.into()], go, &[]);
            self.enter(go);
        }
        let ret = if f.ret == Type::Void {
            None
        } else {
            let at = layout.offsets[f.params.len()];
            let addr = self.b.ins().iadd_imm_s(block, i64::from(at));
            Some(self.load_value(addr, &f.ret)?)
        };
        let mut outs = Vec::new();
        for (i, p) in f.params.iter().enumerate() {
            if p.mode != ParamMode::In {
                let addr = self.b.ins().iadd_imm_s(block, i64::from(layout.offsets[i]));
                outs.push(self.load_value(addr, &p.ty)?);
            }
        }
        Ok((ret, outs))
    }

    /// Whether evaluating `e` reads or writes local `l` of the current function.
    pub(super) fn mentions_local(&self, e: ExprId, l: metasl_ir::LocalId) -> bool {
        let f = self.func();
        let mut todo = vec![e];
        while let Some(e) = todo.pop() {
            let kind = &f.exprs[e.index()].kind;
            let place_is_l = |p: &Place| p.root == PlaceRoot::Local(l);
            let hit = match kind {
                Expr::Load(p) | Expr::Assign { place: p, .. } | Expr::IncDec { place: p, .. } => {
                    place_is_l(p)
                }
                Expr::Call { args, .. } | Expr::Builtin { args, .. } => args
                    .iter()
                    .any(|a| matches!(a, Arg::Place(p) if place_is_l(p))),
                _ => false,
            };
            if hit {
                return true;
            }
            todo.extend(kind.operands());
        }
        false
    }

    /// For each argument of a call: the memory of the caller's local to use as the callee's `out` or
    /// `inout` parameter directly, instead of copying it back (and in). Only a whole local in memory
    /// (an array or a struct holding one) that no other argument mentions qualifies: the callee cannot
    /// name the caller's locals, so writing in place is not observable.
    pub(super) fn aliased_out_args(&self, args: &[Arg]) -> Vec<Option<Value>> {
        args.iter()
            .enumerate()
            .map(|(i, a)| {
                let Arg::Place(p) = a else { return None };
                let PlaceRoot::Local(l) = p.root else {
                    return None;
                };
                let Slot::Mem(addr) = self.frame().locals[l.index()] else {
                    return None;
                };
                let alone = p.path.is_empty()
                    && args.iter().enumerate().all(|(j, other)| {
                        j == i
                            || match other {
                                Arg::Value(e) => !self.mentions_local(*e, l),
                                Arg::Place(q) => {
                                    q.root != PlaceRoot::Local(l)
                                        && q.path.iter().all(|proj| match proj {
                                            Projection::Index(e) => !self.mentions_local(*e, l),
                                            _ => true,
                                        })
                                }
                            }
                    });
                alone.then_some(addr)
            })
            .collect()
    }

    pub(super) fn call(&mut self, func: FunctionId, args: &[Arg]) -> Result<Val> {
        let callee = self.env.ir.function(func);
        let out_of_line = self.env.calls_out_of_line(func);
        let alias = if out_of_line {
            vec![None; args.len()]
        } else {
            self.aliased_out_args(args)
        };
        let mut vals = Vec::with_capacity(args.len());
        let mut places = Vec::new();
        for ((a, p), aliased) in args.iter().zip(&callee.params).zip(&alias) {
            if aliased.is_some() {
                vals.push(None);
                continue;
            }
            match a {
                Arg::Value(e) => {
                    let v = self.expr(*e)?;
                    let from = self.node_ty(*e).clone();
                    vals.push(Some(if from != p.ty {
                        self.convert(v, &from, &p.ty)?
                    } else {
                        v
                    }));
                }
                Arg::Place(pl) => {
                    let loc = self.place(pl)?;
                    vals.push(if p.mode == ParamMode::InOut {
                        Some(self.read_loc(&loc)?)
                    } else {
                        None
                    });
                    places.push(loc);
                }
            }
        }
        let (ret, outs) = if out_of_line {
            self.out_of_line_call(func, vals)?
        } else {
            self.inline_call(func, vals, &alias)?
        };
        for (loc, v) in places.iter().zip(outs) {
            self.write_loc(loc, &v)?;
        }
        Ok(ret.unwrap_or(Val::Lanes(LaneValues::new())))
    }

    pub(super) fn runtime_fn(&mut self, offset: usize) -> Value {
        let fl = MemFlagsData::trusted().with_readonly().with_can_move();
        self.b.ins().load(self.ptr, fl, self.runtime, offset as i32)
    }

    pub(super) fn sig(
        &mut self,
        name: &'static str,
        params: &[ClifType],
        ret: Option<ClifType>,
    ) -> SigRef {
        if let Some((_, s)) = self.sigs.iter().find(|(n, _)| *n == name) {
            return *s;
        }
        let mut sig = self.module.make_signature();
        for p in params {
            sig.params.push(AbiParam::new(*p));
        }
        if let Some(r) = ret {
            sig.returns.push(AbiParam::new(r));
        }
        let s = self.b.import_signature(sig);
        self.sigs.push((name, s));
        s
    }

    pub(super) fn call_runtime(
        &mut self,
        name: &'static str,
        offset: usize,
        params: &[ClifType],
        ret: Option<ClifType>,
        args: &[Value],
    ) -> Option<Value> {
        let sig = self.sig(name, params, ret);
        let f = self.runtime_fn(offset);
        let call = self.b.ins().call_indirect(sig, f, args);
        self.b.inst_results(call).first().copied()
    }

    pub(super) fn host_context(&mut self) -> Value {
        let fl = MemFlagsData::trusted().with_readonly().with_can_move();
        self.b.ins().load(
            self.ptr,
            fl,
            self.runtime,
            offset_of!(MslRuntimeTable, host_context) as i32,
        )
    }

    /// Stores float lanes into a fresh stack buffer (for spectra and arrays passed to the runtime).
    pub(super) fn spill_f32(&mut self, lanes: &[Value]) -> Result<Value> {
        let addr = self.stack_alloc(4 * lanes.len() as u32, 4)?;
        for (i, l) in lanes.iter().enumerate() {
            self.b
                .ins()
                .store(MemFlagsData::trusted(), *l, addr, 4 * i as i32);
        }
        Ok(addr)
    }

    pub(super) fn load_f32s(&mut self, addr: Value, n: usize) -> Vec<Value> {
        (0..n)
            .map(|i| {
                self.b
                    .ins()
                    .load(types::F32, MemFlagsData::trusted(), addr, 4 * i as i32)
            })
            .collect()
    }
}
