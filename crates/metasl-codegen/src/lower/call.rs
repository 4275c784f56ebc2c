//! Calls: IR functions inlined into the caller or called at their own entry (which calls are calls: the
//! inline limit per function, [`call_plan`], and the inline budget per entry, [`Lower::call_out_of_line`]),
//! arguments passed in place, and calls of runtime services through the [`MslRuntimeTable`].

use crate::error::{CodegenError, Result};
use crate::layout::{flat_lanes, is_flat};
use cranelift_codegen::ir::{
    AbiParam, InstBuilder, MemFlagsData, SigRef, StackSlotData, StackSlotKind, Type as ClifType,
    Value, types,
};
use cranelift_module::Module;
use metasl_ir::{
    Arg, Expr, ExprId, Function, FunctionId, FunctionKind, Module as IrModule, ParamMode, Place,
    PlaceRoot, Projection, Stmt, Type,
};
use metasl_runtime::MslRuntimeTable;
use std::mem::offset_of;

use crate::abi::{
    CallContext, MAX_FRAME_STACK_BYTES, SCRATCH_THRESHOLD_BYTES, arg_layout, entry_signature,
    entry_symbol,
};
use crate::lower::values::{Frame, LaneValues, LaneVars, Slot, Val};
use crate::lower::{ALWAYS_INLINED_EXPRS, Lower, MAX_INLINED_EXPRS, unsupported};

/// How the calls of each IR function are lowered, decided once per module from the inline limit
/// ([`LowerOptions::inline_limit`](crate::lower::LowerOptions::inline_limit)); the inline budget
/// ([`LowerOptions::inline_budget`](crate::lower::LowerOptions::inline_budget)) is applied on top, per
/// entry while it is lowered ([`Lower::call_out_of_line`]), from `size`.
pub(super) struct CallPlan {
    /// Per function: the IR expressions it expands to when every call the inline limit leaves inlined is
    /// inlined. It bounds what inlining the function adds to an entry (the budget can only take more of
    /// it out of line).
    pub(super) size: Vec<usize>,
    /// Per function: every call of it is a call at its entry (the inline limit).
    pub(super) out_of_line: Vec<bool>,
    /// Per function: it can be called at an entry at all. Only global functions qualify (methods see
    /// their instance's folded inputs when specialised), and not those with unsized array parameters
    /// (bound to the caller's memory by address).
    pub(super) callable: Vec<bool>,
}

/// The [`CallPlan`] of `ir` under `inline_limit`: a global function called from more than one place whose
/// expanded body exceeds the limit is called out of line.
pub(super) fn call_plan(ir: &IrModule, inline_limit: usize) -> CallPlan {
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
    let callable: Vec<bool> = ir
        .functions
        .iter()
        .map(|f| {
            f.kind == FunctionKind::Global
                && !f
                    .params
                    .iter()
                    .any(|p| matches!(p.ty, Type::Array(_, None)))
        })
        .collect();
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
            out_of_line[i] =
                callable[i] && (call_sites[i] >= 2 || inline_limit == 0) && total > inline_limit;
        }
    }
    CallPlan {
        size: size.into_iter().map(Option::unwrap_or_default).collect(),
        out_of_line,
        callable,
    }
}

impl<'a, 'b, 'c, M: Module> Lower<'a, 'b, 'c, M> {
    /// Whether this call of `func` is a call at its entry rather than an inlined copy: when the inline
    /// limit says so for every call of it, or when inlining it (at most its expanded size) would take this
    /// entry past [`LowerOptions::inline_budget`](crate::lower::LowerOptions::inline_budget). The entry
    /// only grows, so once one call of `func` goes out of line every later call of it does too, and so do
    /// calls of anything as large. Callees of at most [`ALWAYS_INLINED_EXPRS`] are inlined regardless.
    ///
    /// A function that cannot be called at an entry (a method, a function with unsized array parameters)
    /// is inlined past the budget; it is recorded, so the error at [`MAX_INLINED_EXPRS`] can name it.
    pub(super) fn call_out_of_line(&mut self, func: FunctionId) -> bool {
        // Quad kernels inline every call: entries are single-point code.
        if self.x4() {
            return false;
        }
        let plan = &self.env.calls;
        let i = func.index();
        if plan.out_of_line[i] {
            return true;
        }
        let size = plan.size[i];
        if size <= ALWAYS_INLINED_EXPRS
            || self.inlined_exprs.saturating_add(size) <= self.env.options.inline_budget
        {
            return false;
        }
        if plan.callable[i] {
            return true;
        }
        match self.forced.iter_mut().find(|(f, _)| *f == func) {
            Some((_, copies)) => *copies += 1,
            None => self.forced.push((func, 1)),
        }
        false
    }

    /// The argument block (of `args_size` bytes) and the callee context of an out-of-line call: stack
    /// slots that every out-of-line call of this entry shares, the block grown to the largest callee's.
    /// A call's slots are dead once its results are read, before the next call's are written (a call's
    /// arguments are evaluated before its block is filled), so one pair serves every call site, and the
    /// frame and the alias regions do not grow with their number: Cranelift's alias analysis updates
    /// every region at every call, quadratic in the call sites with a slot each. A block too large for
    /// the frame stays per call ([`Self::stack_alloc`], which may give scratch memory).
    fn call_slots(&mut self, args_size: u32) -> Result<(Value, Value)> {
        let (context, block, counted) = match self.call_slots {
            Some(slots) => slots,
            None => {
                let size = std::mem::size_of::<CallContext>() as u32;
                let rounded = size.next_multiple_of(16);
                if self.stack_bytes.saturating_add(rounded + 16) > MAX_FRAME_STACK_BYTES {
                    let block = self.stack_alloc(args_size, 16)?;
                    return Ok((block, self.stack_alloc(size, 8)?));
                }
                self.stack_bytes += rounded + 16;
                let slot = |b: &mut cranelift_frontend::FunctionBuilder, size, shift| {
                    b.create_sized_stack_slot(StackSlotData::new(
                        StackSlotKind::ExplicitSlot,
                        size,
                        shift,
                    ))
                };
                let slots = (slot(self.b, size, 3), slot(self.b, 16, 4), 16);
                self.call_slots = Some(slots);
                slots
            }
        };
        let child = self.b.ins().stack_addr(self.ptr, context, 0);
        let needed = args_size.max(1).next_multiple_of(16);
        if needed <= counted {
            return Ok((self.b.ins().stack_addr(self.ptr, block, 0), child));
        }
        let growth = needed - counted;
        if args_size >= SCRATCH_THRESHOLD_BYTES
            || self.stack_bytes.saturating_add(growth) > MAX_FRAME_STACK_BYTES
        {
            return Ok((self.stack_alloc(args_size, 16)?, child));
        }
        self.stack_bytes += growth;
        self.b.func.sized_stack_slots[block].size = needed;
        self.call_slots = Some((context, block, needed));
        Ok((self.b.ins().stack_addr(self.ptr, block, 0), child))
    }

    /// The error for an entry past [`MAX_INLINED_EXPRS`], naming the function that cannot be called out of
    /// line whose copies inlined past the budget are the largest, if any: the budget kept every other
    /// callee out.
    fn too_large(&self) -> CodegenError {
        let sizes = &self.env.calls.size;
        let culprit = self
            .forced
            .iter()
            .max_by_key(|(f, copies)| sizes[f.index()].saturating_mul(*copies))
            .map(|(f, copies)| {
                let what = if self.env.ir.function(*f).kind == FunctionKind::Global {
                    "a function with unsized array parameters"
                } else {
                    "a shader method"
                };
                format!(
                    "; `{}` ({what}, {} expressions with what it inlines) cannot be called out of \
                     line and was inlined {copies} times past the inline budget",
                    self.env.ir.function(*f).name,
                    sizes[f.index()]
                )
            })
            .unwrap_or_default();
        unsupported(&format!(
            "programs larger than {MAX_INLINED_EXPRS} expressions after inlining{culprit}"
        ))
    }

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
            return Err(self.too_large());
        }
        // A quad kernel inlines every call, so past the inline budget it is refused, and its entry runs
        // the lanes one after the other through the single-point entry (which calls out of line): compile
        // time and memory stay linear in the program, as they are for single-point entries.
        if self.x4() && self.inlined_exprs > self.env.options.inline_budget {
            return Err(unsupported(&format!(
                "a quad kernel of more than {} IR expressions after inlining (the inline budget)",
                self.env.options.inline_budget
            )));
        }
        // Entering a function is a check point, so a call tree without loops is bounded too. Not that
        // of a global constant's initialiser, read at every use: it is one expression (no loop), and
        // what it calls checks at its own entry. An inlined function only spends its unit.
        if f.kind != FunctionKind::Init {
            if self.frames.is_empty() {
                self.check_point();
            } else {
                self.spend_unit();
            }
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
                            .map(|k| {
                                let ty = self.reg(k);
                                self.b.declare_var(ty)
                            })
                            .collect();
                        Slot::Vars(vars)
                    } else {
                        let (size, align) = self.mem_size_align(t);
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
                    // Four lanes in a quad kernel: the elements are in the quad layout.
                    len: self.konst(self.reg(crate::layout::LaneKind::I32), u64::from(n)),
                },
                (slot, v) => {
                    let slot = slot.clone();
                    self.write_slot(&slot, &p.ty, &v)?;
                    slot
                }
            };
            locals[p.local.index()] = slot;
        }
        // A quad kernel's lanes that return stop executing in the callee; all go on after the call.
        let exec_at_call = self.exec.map(|var| (self.b.use_var(var), self.exec_full));
        let uniform = self.x4().then(|| {
            let params = self
                .next_params
                .take()
                .unwrap_or_else(|| vec![false; f.params.len()]);
            let inputs = match f.kind {
                FunctionKind::Method(sid) => super::uniform::uniform_inputs(self.ir(), sid),
                _ => Vec::new(),
            };
            std::rc::Rc::new(super::uniform::Uniformity::analyze(
                self.ir(),
                func,
                &params,
                inputs,
            ))
        });
        let uniform_ctx = std::mem::replace(&mut self.uniform_ctx, true);
        self.frames.push(Frame {
            func,
            locals,
            ret_block: None,
            ret_vars,
            targets: Vec::new(),
            uniform,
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
        self.uniform_ctx = uniform_ctx;
        if let Some((mask, full)) = exec_at_call {
            self.set_exec(mask);
            self.exec_full = full;
        }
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
        let (block, child) = self.call_slots(layout.size)?;
        for (i, (p, v)) in f.params.iter().zip(&args).enumerate() {
            // `out` parameters start at zero in the callee; nothing to pass.
            let Some(v) = v else { continue };
            let addr = self.b.ins().iadd_imm_s(block, i64::from(layout.offsets[i]));
            self.store_value(addr, &p.ty, v)?;
        }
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
        self.settle_budget();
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
        let out_of_line = self.call_out_of_line(func);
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
        if self.x4() {
            // Which arguments every executing lane passes the same (the callee's analysis starts there).
            let params = args
                .iter()
                .map(|a| match a {
                    Arg::Value(e) => self.is_uniform(*e),
                    Arg::Place(_) => false,
                })
                .collect();
            self.next_params = Some(params);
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
