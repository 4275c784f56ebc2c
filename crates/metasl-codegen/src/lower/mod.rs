//! Lowering of validated IR to Cranelift IR: single-point entry points and quad kernels.
//!
//! Every IR function (global function, shader method, constant initialiser, input default) becomes one
//! exported entry `extern "C" fn(*mut CallContext) -> u32` (status). Arguments and results travel in the
//! argument block, shader variables in the instance block, state variables in the state blocks, all laid
//! out per [`crate::layout`] (the entry ABI itself is [`crate::abi`]). Calls between IR functions are
//! inlined (the IR has no recursion), except global functions called from more than one place whose body
//! is large ([`LowerOptions::inline_limit`]) and, once an entry has inlined its budget
//! ([`LowerOptions::inline_budget`]), global functions that would take it past the budget: those are
//! called at their own entry, with the arguments in an argument block on the caller's stack and a copy
//! of the caller's context, the same ABI a host uses.
//! Runtime services (textures, spectra, BSDF helpers) are called through the
//! [`MslRuntimeTable`](metasl_runtime::MslRuntimeTable) the context points to, libm (precise mode)
//! through explicitly registered imports.
//!
//! Values are kept *scalarised*: a flat IR value (no arrays) is one Cranelift value per lane, so the same
//! lane-wise code serves the four-lane quad kernels, where each lane becomes an `f32x4` (one pixel per
//! SIMD lane). Arrays, and structs holding them, live in stack slots or the host blocks.
//!
//! Defined behaviour (dialect section 10) is emitted inline: integer division and remainder guard zero
//! and `INT_MIN / -1`, float-to-int conversion saturates (NaN gives 0), array accesses are bounds-checked
//! (reads give zero, writes are dropped), locals start at zero.
//!
//! Bounded execution ([`LowerOptions::budget_checks`], [`LowerOptions::interrupt_checks`]): a
//! *check point* is every entry into an IR function other than an initialiser (the entry itself and
//! every call, inlined or out of line) and every loop back edge, the same points where the
//! interpreter counts (`metasl_interp::Options::budget`). With a budget, each check point spends one
//! unit of `CallContext::budget` (kept in a register within an entry, passed through out-of-line
//! calls) and ends the call with [`STATUS_BUDGET_EXHAUSTED`] when none is left; with interrupts, each
//! check point reads the flag `CallContext::interrupt` points to and ends the call with
//! [`STATUS_INTERRUPTED`] when it is set. A call tree without loops is caught too, since every call is
//! a check point. Without either, no check is emitted.
//!
//! The entry of an inlined function only spends its unit, without a branch (which would end the block
//! and, with it, what the lowering and `regions` know within one block): the units left may then go
//! below zero, and the next check (a back edge, a call of a function out of line, or the
//! return of the entry) ends the call. A call therefore fails exactly when the interpreter's fails
//! (results are unspecified then), only a little later; and inlined code between two checks is
//! straight-line, so an interrupt is still seen within a bounded time.
//!
//! Each builtin is lowered either inline or as a call (through the runtime table or to libm); which,
//! and the measurements behind each choice, are tabled in `crates/metasl-codegen/README.md` ("How
//! each builtin is lowered"). One `match` over [`Builtin`](metasl_ir::Builtin) (`builtin/mod.rs`)
//! sends every builtin to the method of its family, so a new builtin without a lowering does not
//! compile.
//!
//! Constants a literal, a fold or a [`Specialization`] produces are visible to these choices: with an
//! instance's inputs compiled in, `x / brick_width` with `brick_width = 0.125` becomes `x * 8`. Array
//! arguments of builtins that are plain variables are passed by address, not copied.
//!
//! Fused multiply-add is emitted only in fast mode with [`LowerOptions::fuse_multiply_add`] (off by
//! default, measured slower on phong) and only where the target has FMA: the dialect pins formulas such
//! as `lerp` operation by operation, and precise mode rounds each step as the interpreter does.
//!
//! The lowering mirrors the reference interpreter's evaluation order and formulas operation by
//! operation (no fused multiply-add, sums left to right), so results agree bit for bit except where a
//! transcendental comes from a different implementation.
//!
//! One context, `Lower`, lowers one entry; its `impl` is split by concern over the submodules:
//!
//! - this module: the entry ([`lower_entry`]), [`LowerEnv`], [`LowerOptions`], the `Lower` state;
//! - `values`: lowered values and local slots, loads and stores, stack allocation, constants;
//! - `stmt`: statements and control flow, if-conversion and speculation, the check points;
//! - `expr`: the expression dispatch, `?:` with branches, constructors;
//! - `place`: places (`read_loc`/`write_loc`), fields and indices, bounds checks;
//! - `call`: inlined and out-of-line calls of IR functions, calls through the runtime table;
//! - `arith`: operators, comparisons, conversions, guarded integer division, float helpers;
//! - `builtin`: the builtin dispatch and one file per family (math, geometry, colour, BSDF, texture),
//!   and which builtins run at four lanes in quad kernels;
//! - `quad`: what differs at [`Width::X4`] (quad kernels: [`lower_quad_entry`]): registers and memory in
//!   four lanes, masked control flow, per-lane element access, lane-difference derivatives;
//! - `uniform`: which values of a quad kernel every executing lane agrees on.
//!
//! Single-point `ddx`/`ddy` need no rules here: an `Expr::Derivative` lowers its single-point form,
//! which sema built from ordinary nodes and `Expr::StateDifferential` reads of the
//! `state_dx`/`state_dy` blocks; a quad kernel lowers its argument and takes the lane differences.

mod arith;
mod builtin;
mod call;
mod expr;
mod place;
mod quad;
mod stmt;
mod uniform;
mod values;

pub use crate::abi::{
    CallContext, FRAME_ALLOWANCE, MAX_FRAME_STACK_BYTES, MAX_SCRATCH_BYTES, MAX_STACK_BYTES,
    SCRATCH_THRESHOLD_BYTES, STATUS_BUDGET_EXHAUSTED, STATUS_INTERRUPTED, STATUS_OK,
    STATUS_SCRATCH_TOO_SMALL, arg_layout, entry_signature, entry_symbol, instance_layout,
};

use crate::error::{CodegenError, Result};
use crate::isa::Features;
use crate::layout::{BlockLayout, LaneKind, flat_lanes, is_flat, lane_offsets};
use crate::precise::{PreciseCalls, PreciseImports};
use crate::width::{Emit, Width};
use cranelift_codegen::ir::{
    Block, InstBuilder, MemFlagsData, SigRef, StackSlot, Type as ClifType, Value, types,
};
use cranelift_frontend::{FunctionBuilder, Variable};
use cranelift_module::Module;
use metasl_ir::{
    ExprId, Function, FunctionId, FunctionKind, Module as IrModule, ParamMode, ShaderId, Type,
    VarRole,
};
use std::mem::offset_of;

use call::{CallPlan, call_plan};
use values::{ConstKey, Frame, LaneValues, Val};

/// How transcendentals are computed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum MathMode {
    /// libm, within 2 ulp of the correctly rounded result.
    #[default]
    Precise,
    /// Inline polynomial approximations ([`crate::fastmath`]); bounds stated there.
    Fast,
}

/// Lowering choices.
#[derive(Clone, Copy, Debug)]
pub struct LowerOptions {
    /// Precise or fast transcendentals.
    pub math: MathMode,
    /// Spend one unit of `CallContext::budget` at every check point (function entries, loop back
    /// edges) and end the call with [`STATUS_BUDGET_EXHAUSTED`] when it runs out.
    pub budget_checks: bool,
    /// Read the interrupt flag (`CallContext::interrupt`) at every check point and end the call with
    /// [`STATUS_INTERRUPTED`] when it is set.
    pub interrupt_checks: bool,
    /// A global function called from more than one place whose body, with what it inlines, exceeds this
    /// many IR expressions is called, not inlined ([`DEFAULT_INLINE_LIMIT`]). 0 calls every global function
    /// that can be called, also from a single place (the smallest code; and what tests use to run every
    /// call through the call path).
    pub inline_limit: usize,
    /// The most IR expressions one entry grows to by inlining ([`DEFAULT_INLINE_BUDGET`]): a call whose
    /// callee (with what it inlines) would take the entry past it is a call at the callee's entry instead,
    /// whether the callee is called from one place or many, so no function Cranelift compiles is much
    /// larger than this plus its own body, and compile time and memory grow linearly with the program
    /// (register allocation grows faster than linearly with the size of a function). Inlined regardless:
    /// callees of at most [`ALWAYS_INLINED_EXPRS`], and, as they cannot be called at an entry yet, shader
    /// methods and functions with unsized array parameters (they count; the error at
    /// [`MAX_INLINED_EXPRS`] names them). `usize::MAX`: no budget.
    pub inline_budget: usize,
    /// In fast mode, fuse `a * b + c` (written out, and inside `dot`, `lerp`) into one `fma` where the
    /// target has it: one rounding instead of two, so each fused result is the correctly rounded
    /// `a * b + c`. Ignored in precise mode, which rounds every step as the interpreter does. Off by
    /// default: fused phong measured slower than unfused (the figures are in `docs/benchmarks.md`).
    pub fuse_multiply_add: bool,
}

impl Default for LowerOptions {
    fn default() -> Self {
        LowerOptions {
            math: MathMode::default(),
            budget_checks: false,
            interrupt_checks: false,
            inline_limit: DEFAULT_INLINE_LIMIT,
            inline_budget: DEFAULT_INLINE_BUDGET,
            fuse_multiply_add: false,
        }
    }
}

/// The default [`LowerOptions::inline_limit`]. A call has a fixed cost (the callee's context and
/// argument block are written to memory, its results read back, and nothing folds across the call);
/// a body of this size does a few hundred instructions, beside which that cost is small where the call
/// is taken, and every call site beyond the first no longer compiles the body again (measurements in
/// `crates/metasl-codegen/README.md` and `docs/benchmarks.md`).
pub const DEFAULT_INLINE_LIMIT: usize = 400;

/// The default [`LowerOptions::inline_budget`]: above every benchmark shader's entry (so their code is
/// what full inlining gives) and below the sizes where compile time per expression starts to grow
/// (measurements in `docs/benchmarks.md`, "Compile time as programs grow").
pub const DEFAULT_INLINE_BUDGET: usize = 4_000;

/// A callee expanding to at most this many IR expressions is inlined whatever the inline budget: its
/// copy is no more code than the out-of-line call that would replace it (the callee's context and
/// argument block written, the call, the results read back).
pub const ALWAYS_INLINED_EXPRS: usize = 8;

/// Largest number of IR expressions after inlining, per entry point.
pub const MAX_INLINED_EXPRS: usize = 400_000;

/// Everything the lowering of one module shares.
pub struct LowerEnv<'a> {
    /// The IR.
    pub ir: &'a IrModule,
    /// Choices.
    pub options: LowerOptions,
    /// Target features (instruction selection).
    pub features: Features,
    /// The libm imports declared in the module (precise mode).
    pub precise: &'a PreciseImports,
    /// State block layout.
    pub state_layout: BlockLayout,
    /// Input values to compile in as constants, for one shader's instance.
    pub specialization: Option<Specialization<'a>>,
    /// Per function: its expanded size, whether the inline limit calls it out of line, whether it can be
    /// called at an entry at all.
    calls: CallPlan,
    /// Functions calls were emitted to since the last [`LowerEnv::take_called`]: the module must
    /// define them (each is an entry, `metasl_fn_<index>`).
    called: std::cell::RefCell<Vec<FunctionId>>,
    /// Per lowered function: what its frame allocates itself, and the functions it calls out of line.
    frames: std::cell::RefCell<std::collections::HashMap<FunctionId, FrameUse>>,
    /// The same for quad entries (which call nothing out of line).
    quad_frames: std::cell::RefCell<std::collections::HashMap<FunctionId, FrameUse>>,
}

/// What one lowered function's frame allocates itself, and whom it calls out of line.
#[derive(Clone, Debug, Default)]
struct FrameUse {
    /// Bytes of stack slots (at most [`MAX_FRAME_STACK_BYTES`]).
    stack: u32,
    /// Bytes of its scratch area, from the base its context's `scratch` points to.
    scratch: u64,
    /// The functions it calls out of line (sorted, once each).
    callees: Vec<FunctionId>,
}

/// The most one chain of frames from a function uses: (stack with allowances, scratch), each the
/// deepest chain below it for that resource.
type ChainUse = (u64, u64);

/// The input values of one shader instance, compiled into its methods as constants (what OSL calls
/// runtime optimisation: arithmetic on them folds, branches on them disappear).
///
/// Only inputs are folded (methods cannot write them), and only flat ones whose lanes are `float`,
/// `int` or `bool` values (no strings); arrays and structs holding arrays stay in the instance block.
#[derive(Clone, Copy, Debug)]
pub struct Specialization<'a> {
    /// The shader whose methods see the values.
    pub shader: ShaderId,
    /// The instance block ([`instance_layout`]) holding the values.
    pub instance: &'a [u8],
    /// Per shader variable: fold it (ignored for variables that are not foldable inputs).
    pub fold: &'a [bool],
}

impl<'a> LowerEnv<'a> {
    /// The environment for `ir`.
    pub fn new(
        ir: &'a IrModule,
        options: LowerOptions,
        features: Features,
        precise: &'a PreciseImports,
    ) -> Self {
        LowerEnv {
            ir,
            options,
            features,
            precise,
            state_layout: BlockLayout::state(ir),
            specialization: None,
            calls: call_plan(ir, options.inline_limit),
            called: std::cell::RefCell::new(Vec::new()),
            frames: std::cell::RefCell::new(std::collections::HashMap::new()),
            quad_frames: std::cell::RefCell::new(std::collections::HashMap::new()),
        }
    }

    /// The scratch memory a call of `entry`'s quad entry needs; checks its stack and scratch against
    /// the bounds of [`Self::check_stack`]. `entry`'s quad entry must have been lowered.
    pub fn quad_scratch_bytes(&self, entry: FunctionId) -> Result<u64> {
        let own = self
            .quad_frames
            .borrow()
            .get(&entry)
            .cloned()
            .unwrap_or_default();
        if u64::from(own.stack) + u64::from(FRAME_ALLOWANCE) > u64::from(MAX_STACK_BYTES) {
            return Err(unsupported(&format!(
                "a quad kernel using {} KiB of stack (more than {} KiB)",
                own.stack / 1024,
                MAX_STACK_BYTES / 1024
            )));
        }
        if own.scratch > MAX_SCRATCH_BYTES {
            return Err(unsupported(&format!(
                "a quad kernel using {} MiB of scratch memory for its arrays (more than {} MiB)",
                own.scratch >> 20,
                MAX_SCRATCH_BYTES >> 20
            )));
        }
        Ok(own.scratch)
    }

    /// The deepest chains of out-of-line calls from `entry`: (stack, scratch) in bytes, each frame's
    /// stack counted with [`FRAME_ALLOWANCE`]; `entry` and every function it calls must have been lowered.
    fn chain_use(&self, entry: FunctionId) -> ChainUse {
        let frames = self.frames.borrow();
        // Deepest use from each function, callees first (call chains are at most 64 deep and acyclic).
        fn deepest(
            f: FunctionId,
            frames: &std::collections::HashMap<FunctionId, FrameUse>,
            memo: &mut std::collections::HashMap<FunctionId, ChainUse>,
        ) -> ChainUse {
            if let Some(d) = memo.get(&f) {
                return *d;
            }
            let own = frames.get(&f).cloned().unwrap_or_default();
            let (mut stack, mut scratch) = (0u64, 0u64);
            for c in &own.callees {
                let (s, x) = deepest(*c, frames, memo);
                (stack, scratch) = (stack.max(s), scratch.max(x));
            }
            let d = (
                u64::from(own.stack) + u64::from(FRAME_ALLOWANCE) + stack,
                own.scratch.saturating_add(scratch),
            );
            memo.insert(f, d);
            d
        }
        deepest(entry, &frames, &mut std::collections::HashMap::new())
    }

    /// Checks that no chain of out-of-line calls from `entry` needs more than [`MAX_STACK_BYTES`] of
    /// stack in all (each frame's own allocations plus [`FRAME_ALLOWANCE`] for what Cranelift adds), the
    /// bound a single entry is held to, nor more than [`MAX_SCRATCH_BYTES`] of scratch memory; `entry` and
    /// every function it calls must have been lowered.
    pub fn check_stack(&self, entry: FunctionId) -> Result<()> {
        let (used, scratch) = self.chain_use(entry);
        if used > u64::from(MAX_STACK_BYTES) {
            return Err(unsupported(&format!(
                "a chain of calls using {} KiB of stack (more than {} KiB)",
                used / 1024,
                MAX_STACK_BYTES / 1024
            )));
        }
        if scratch > MAX_SCRATCH_BYTES {
            return Err(unsupported(&format!(
                "a call using {} MiB of scratch memory for its arrays (more than {} MiB)",
                scratch >> 20,
                MAX_SCRATCH_BYTES >> 20
            )));
        }
        Ok(())
    }

    /// The scratch memory a call of `entry` needs ([`CallContext::scratch_size`]): its own area plus the
    /// deepest chain of out-of-line calls below it; 0 when it keeps everything on the stack. `entry`
    /// and every function it calls must have been lowered (after [`crate::driver::define_entries`]).
    pub fn scratch_bytes(&self, entry: FunctionId) -> u64 {
        self.chain_use(entry).1
    }

    /// Whether every call of `f` is a call, not an inlined copy ([`LowerOptions::inline_limit`]); the
    /// inline budget makes more calls calls, per entry, as each entry is lowered.
    pub fn calls_out_of_line(&self, f: FunctionId) -> bool {
        self.calls
            .out_of_line
            .get(f.index())
            .copied()
            .unwrap_or(false)
    }

    /// The functions lowered code has called out of line since the last call (with repeats): the
    /// module must define their entries too, under [`entry_symbol`].
    pub fn take_called(&self) -> Vec<FunctionId> {
        std::mem::take(&mut *self.called.borrow_mut())
    }

    /// The same environment, compiling the foldable inputs of `spec` in as constants.
    pub fn specialized(self, spec: Specialization<'a>) -> Self {
        LowerEnv {
            specialization: Some(spec),
            ..self
        }
    }
}

/// The lanes of shader variable `var` as constants from `spec`, or `None` when it is not folded.
fn folded_input(
    m: &IrModule,
    spec: &Specialization<'_>,
    var: usize,
) -> Option<Vec<(LaneKind, u32)>> {
    let shader = &m.shaders[spec.shader.index()];
    let v = &shader.vars[var];
    if v.role != VarRole::Input || !spec.fold.get(var).copied().unwrap_or(false) {
        return None;
    }
    if !is_flat(m, &v.ty) || matches!(v.ty, Type::Texture(_)) {
        return None;
    }
    let base = instance_layout(m, shader).offsets[var] as usize;
    let kinds = flat_lanes(m, &v.ty);
    let mut out = Vec::with_capacity(kinds.len());
    for (k, off) in kinds.into_iter().zip(lane_offsets(m, &v.ty)) {
        if !matches!(k, LaneKind::F32 | LaneKind::I32 | LaneKind::Bool) {
            return None;
        }
        let at = base + off as usize;
        let bytes = spec.instance.get(at..at + 4)?;
        out.push((
            k,
            u32::from_le_bytes([bytes[0], bytes[1], bytes[2], bytes[3]]),
        ));
    }
    Some(out)
}

/// Builds the entry of `func` into `b` (a builder for a function with [`entry_signature`]). The caller
/// seals and finalizes the builder, then runs [`crate::regions::assign_alias_regions`] on the function.
pub fn lower_entry<M: Module>(
    b: &mut FunctionBuilder,
    module: &mut M,
    env: &LowerEnv<'_>,
    func: FunctionId,
) -> Result<()> {
    lower_entry_at(b, module, env, func, Width::Scalar)
}

/// Builds the quad entry of `func` ([`quad`]): the same signature as [`lower_entry`]'s, with the
/// argument, instance and state blocks in the quad layout ([`crate::abi::QUAD_LANES`]). Every call
/// it makes is inlined.
pub fn lower_quad_entry<M: Module>(
    b: &mut FunctionBuilder,
    module: &mut M,
    env: &LowerEnv<'_>,
    func: FunctionId,
) -> Result<()> {
    lower_entry_at(b, module, env, func, Width::X4)
}

fn lower_entry_at<M: Module>(
    b: &mut FunctionBuilder,
    module: &mut M,
    env: &LowerEnv<'_>,
    func: FunctionId,
    width: Width,
) -> Result<()> {
    if width == Width::X4 {
        quad::check_quad_support(env.ir, func)?;
    }
    let ptr = module.target_config().pointer_type();
    let entry = b.create_block();
    b.append_block_params_for_function_params(entry);
    b.switch_to_block(entry);
    b.seal_block(entry);
    let ctx = b.block_params(entry)[0];
    let f = env.ir.function(func);
    let fl = MemFlagsData::trusted().with_readonly().with_can_move();
    let mut field = |offset: usize| b.ins().load(ptr, fl, ctx, offset as i32);
    let runtime = field(offset_of!(CallContext, runtime));
    let state = field(offset_of!(CallContext, state));
    let state_dx = field(offset_of!(CallContext, state_dx));
    let state_dy = field(offset_of!(CallContext, state_dy));
    let instance = field(offset_of!(CallContext, instance));
    let args = field(offset_of!(CallContext, args));
    let interrupt = env
        .options
        .interrupt_checks
        .then(|| field(offset_of!(CallContext, interrupt)));
    // Every way a call ends early goes through here with its status.
    let abort = b.create_block();
    b.append_block_param(abort, types::I32);
    b.set_cold_block(abort);
    let budget_left = env.options.budget_checks.then(|| {
        let var = b.declare_var(types::I64);
        let given = b.ins().load(
            types::I64,
            MemFlagsData::trusted(),
            ctx,
            offset_of!(CallContext, budget) as i32,
        );
        // Counted signed (inlined entries may take it below zero, `Lower::spend_unit`): a budget
        // above `i64::MAX` is `i64::MAX`, which no call spends.
        let max = b.ins().iconst(types::I64, i64::MAX);
        let left = b.ins().umin(given, max);
        b.def_var(var, left);
        var
    });
    // Folded inputs are constants defined here, in the entry block, which dominates every use.
    let mut spec_inputs = Vec::new();
    if let (Some(spec), FunctionKind::Method(sid)) = (&env.specialization, f.kind)
        && sid == spec.shader
    {
        for var in 0..env.ir.shaders[sid.index()].vars.len() {
            spec_inputs.push(folded_input(env.ir, spec, var).map(|lanes| {
                lanes
                    .into_iter()
                    .map(|(k, bits)| match k {
                        LaneKind::F32 => b.ins().f32const(f32::from_bits(bits)),
                        LaneKind::Bool => b.ins().iconst(types::I8, i64::from(bits != 0)),
                        _ => b.ins().iconst(types::I32, i64::from(bits as i32)),
                    })
                    .collect()
            }));
        }
    }
    let mut lw = Lower {
        b,
        module,
        env,
        precise: PreciseCalls::new(env.precise),
        ptr,
        ctx,
        runtime,
        state,
        state_dx,
        state_dy,
        instance,
        frames: Vec::new(),
        stack_bytes: 0,
        call_slots: None,
        scratch_bytes: 0,
        scratch_bases: Vec::new(),
        inlined_exprs: 0,
        forced: Vec::new(),
        sigs: Vec::new(),
        abort,
        budget_left,
        interrupt_flag: interrupt,
        spec_inputs,
        consts: vec![None; 256],
        dead: None,
        continued: Vec::new(),
        callees: Vec::new(),
        width,
        exec: None,
        exec_full: true,
        quad_targets: Vec::new(),
        uniform_ctx: true,
        next_params: None,
        region_depth: 0,
        var_depth: Vec::new(),
        uniform_leaves: false,
    };
    if width == Width::X4 {
        let var = lw.b.declare_var(types::I32X4);
        let all = lw.full_mask();
        lw.b.def_var(var, all);
        lw.exec = Some(var);
        // Folded inputs are the same in every lane.
        let folded = std::mem::take(&mut lw.spec_inputs);
        lw.spec_inputs = folded
            .into_iter()
            .map(|lanes| {
                lanes.map(|lanes| {
                    lanes
                        .into_iter()
                        .map(|v| {
                            let k = values::lane_kind_of(lw.b.func.dfg.value_type(v));
                            let k = if lw.b.func.dfg.value_type(v) == types::I8 {
                                LaneKind::Bool
                            } else {
                                k
                            };
                            lw.widen(k, v)
                        })
                        .collect()
                })
            })
            .collect();
    }
    let scale = i64::from(lw.scale());
    // Parameters come from the argument block.
    let layout = arg_layout(env.ir, f);
    let mut param_vals = Vec::new();
    for (i, p) in f.params.iter().enumerate() {
        let addr =
            lw.b.ins()
                .iadd_imm_s(args, i64::from(layout.offsets[i]) * scale);
        let v = match (&p.ty, p.mode) {
            (Type::Array(elem, None), _) => {
                let data = lw.load_block_ptr(addr, 0);
                let len =
                    lw.b.ins()
                        .load(types::I32, MemFlagsData::trusted(), addr, 8 * scale as i32);
                Val::Unsized {
                    addr: data,
                    len,
                    elem: (**elem).clone(),
                }
            }
            (_, ParamMode::Out) => {
                param_vals.push(None);
                continue;
            }
            (ty, _) => lw.load_value(addr, ty)?,
        };
        param_vals.push(Some(v));
    }
    let no_alias = vec![None; param_vals.len()];
    let (ret, outs) = lw.inline_call(func, param_vals, &no_alias)?;
    // Results go back to the argument block.
    for ((i, p), v) in f
        .params
        .iter()
        .enumerate()
        .filter(|(_, p)| p.mode != ParamMode::In)
        .zip(outs)
    {
        let addr =
            lw.b.ins()
                .iadd_imm_s(args, i64::from(layout.offsets[i]) * scale);
        lw.store_value(addr, &p.ty, &v)?;
    }
    if f.ret != Type::Void
        && let Some(ret) = ret
    {
        let addr =
            lw.b.ins()
                .iadd_imm_s(args, i64::from(layout.offsets[f.params.len()]) * scale);
        lw.store_value(addr, &f.ret, &ret)?;
    }
    let mut callees = std::mem::take(&mut lw.callees);
    callees.sort();
    callees.dedup();
    lw.patch_scratch_bases();
    let frames = if width == Width::X4 {
        &env.quad_frames
    } else {
        &env.frames
    };
    frames.borrow_mut().insert(
        func,
        FrameUse {
            stack: lw.stack_bytes,
            scratch: lw.scratch_bytes,
            callees,
        },
    );
    // What inlined entries spent since the last check is checked here, before the call reports
    // success; what is left goes back to the caller (an out-of-line caller continues with it).
    lw.settle_budget();
    if let Some(var) = lw.budget_left {
        let left = lw.b.use_var(var);
        let at = offset_of!(CallContext, budget) as i32;
        lw.b.ins().store(MemFlagsData::trusted(), left, lw.ctx, at);
    }
    let ok = lw.b.ins().iconst(types::I32, i64::from(STATUS_OK));
    lw.b.ins().return_(&[ok]);
    lw.enter(abort);
    let status = lw.b.block_params(abort)[0];
    lw.b.ins().return_(&[status]);
    Ok(())
}

struct Lower<'a, 'b, 'c, M: Module> {
    b: &'a mut FunctionBuilder<'b>,
    module: &'a mut M,
    env: &'a LowerEnv<'c>,
    precise: PreciseCalls<'c>,
    ptr: ClifType,
    ctx: Value,
    runtime: Value,
    state: Value,
    state_dx: Value,
    state_dy: Value,
    instance: Value,
    frames: Vec<Frame>,
    /// Bytes of stack slots allocated so far ([`MAX_FRAME_STACK_BYTES`]).
    stack_bytes: u32,
    /// The stack slots out-of-line calls share: the callee's context, the argument block, and the bytes
    /// of stack counted for the block ([`Lower::call_slots`]).
    call_slots: Option<(StackSlot, StackSlot, u32)>,
    /// Bytes of this frame's scratch area allocated so far: the next allocation's offset, and in the end
    /// where the scratch of the functions it calls out of line starts.
    scratch_bytes: u64,
    /// The constants giving out-of-line callees the start of their scratch (this frame's final
    /// `scratch_bytes`, unknown while the frame is lowered): made as 0, set at the end of the entry.
    scratch_bases: Vec<cranelift_codegen::ir::Inst>,
    inlined_exprs: usize,
    /// Functions that cannot be called at an entry inlined past the inline budget, with their number of
    /// copies ([`Lower::call_out_of_line`]).
    forced: Vec<(FunctionId, usize)>,
    sigs: Vec<(&'static str, SigRef)>,
    /// Where a call ending early returns from, with its status as the block parameter.
    abort: Block,
    /// The units left (`CallContext::budget`), when compiled with a budget.
    budget_left: Option<Variable>,
    /// The address of the interrupt flag, when compiled with interrupt checks.
    interrupt_flag: Option<Value>,
    /// Per shader variable of the specialised shader: its folded lanes (entry-block constants).
    spec_inputs: Vec<Option<LaneValues>>,
    /// Constants recently made in a block, by type and bits, direct-mapped ([`Lower::konst`]): reused
    /// instead of made again (most of the instructions of an inlined program were repeated zeros and
    /// literals, and every one costs compile time before Cranelift's value numbering removes it).
    consts: Vec<Option<(ConstKey, Value)>>,
    /// The last block made for unreachable code ([`Self::continue_unreachable`]).
    dead: Option<Block>,
    /// The functions this entry calls out of line.
    callees: Vec<FunctionId>,
    /// The continue targets some `continue` has jumped to (a loop whose body never continues runs its
    /// `continuing` part in the block where the body ends).
    continued: Vec<Block>,
    /// One point (`Scalar`) or a quad (`X4`, [`quad`]).
    width: Width,
    /// Quad kernels: the lanes executing.
    exec: Option<Variable>,
    /// Quad kernels: the executing lanes are known to be all four (writes need no mask).
    exec_full: bool,
    /// Quad kernels: where `break` and `continue` of each enclosing loop or `switch` go.
    quad_targets: Vec<quad::QuadTarget>,
    /// Quad kernels: every executing lane runs the code being lowered (no divergent construct encloses
    /// it in its function), so a `return` there is a jump.
    uniform_ctx: bool,
    /// Quad kernels: the uniformity of the parameters of the function about to be inlined (from its
    /// call's arguments).
    next_params: Option<Vec<bool>>,
    /// Quad kernels: how many masked regions (sides of a divergent `if`, loop bodies, `switch` cases,
    /// the right of `&&`/`||`, arms of `?:`) enclose the code being lowered.
    region_depth: u32,
    /// Quad kernels: the region depth at which each local's variables were declared (see
    /// `Lower::def_lane_var`).
    var_depth: Vec<u32>,
    /// Quad kernels: a uniform expression is being lowered at one lane (`Lower::quad_uniform_expr`);
    /// its leaves are read at four lanes and lane 0 taken.
    uniform_leaves: bool,
}

fn unsupported(what: &str) -> CodegenError {
    CodegenError::Compile {
        function: String::new(),
        message: format!("not supported by the JIT yet: {what}"),
    }
}

impl<'a, 'b, 'c, M: Module> Lower<'a, 'b, 'c, M> {
    fn ir(&self) -> &'c IrModule {
        self.env.ir
    }

    fn frame(&self) -> &Frame {
        self.frames.last().expect("lowering inside a function")
    }

    fn func(&self) -> &'c Function {
        self.env.ir.function(self.frame().func)
    }

    fn node_ty(&self, e: ExprId) -> &'c Type {
        &self.func().exprs[e.index()].ty
    }

    fn emit(&mut self) -> Emit<'_, 'b> {
        Emit::new(self.b, self.width, self.env.features)
    }
}
