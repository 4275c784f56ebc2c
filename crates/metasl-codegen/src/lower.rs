//! Lowering of validated IR to Cranelift IR: single-point entry points.
//!
//! Every IR function (global function, shader method, constant initialiser, input default) becomes one
//! exported entry `extern "C" fn(*mut CallContext) -> u32` (status). Arguments and results travel in the
//! argument block, shader variables in the instance block, state variables in the state blocks, all laid
//! out per [`crate::layout`]. Calls between IR functions are inlined (the IR has no recursion), except
//! global functions called from more than one place whose body is large ([`LowerOptions::inline_limit`]):
//! those are called at their own entry, with the arguments in an argument block on the caller's stack and a
//! copy of the caller's context, the same ABI a host uses. Runtime services (textures, spectra, BSDF
//! helpers) are called through the [`MslRuntimeTable`] the context points to, libm (precise mode) through
//! explicitly registered imports.
//!
//! Values are kept *scalarised*: a flat IR value (no arrays) is one Cranelift value per lane, so the same
//! lane-wise code serves the four-lane quad kernels, where each lane becomes an `f32x4` (one pixel per
//! SIMD lane). Arrays, and structs holding them, live in stack slots or the host blocks.
//!
//! Defined behaviour (dialect section 10) is emitted inline: integer division and remainder guard zero
//! and `INT_MIN / -1`, float-to-int conversion saturates (NaN gives 0), array accesses are bounds-checked
//! (reads give zero, writes are dropped), locals start at zero. With a loop bound, every loop back-edge
//! decrements `CallContext::loop_budget` and ends the call with [`STATUS_LOOP_LIMIT`] when it runs out.
//!
//! # How each builtin is lowered (one `match` over [`Builtin`] in `Lower::builtin`)
//!
//! | builtins | lowering | why |
//! |---|---|---|
//! | abs min max clamp saturate step sign lerp smoothstep frac round floor ceil sqrt rsqrt dot cross length distance normalize faceforward reflect refract transform_* transpose all any isnan isfinite degrees radians, int pow | Cranelift instructions, inline | exact formulas; min/max as compare + select (one `minss`/`maxss`); floor/ceil use `roundss` with SSE4.1, else the exact integer sequence of [`crate::width`] (never a libcall) |
//! | sin cos tan asin acos atan atan2 exp exp2 log log2 log10 float pow, sincos, rotate_basis, modf | precise: libm through registered imports (`sinf` ...), or, with constant arguments, the value the same C function gives, folded at compile time; fast: the f32x4 polynomials of [`crate::fastmath`], four lanes of a vector argument at a time, and libm for a scalar argument | libm is within 2 ulp; the f32x4 polynomials beat glibc by 1.5-2x, the scalar ones are slower than glibc (crates/metasl-codegen/README.md) |
//! | fmod, `%` on floats | libm `fmodf`; inline `x - trunc(x * 2^-k) * 2^k` (sign of `x`) when the divisor is a constant `±2^k`, `k >= 0` | exact either way (every step of the inline sequence is exact); the call costs about 5 ns |
//! | `/` on floats | `fdiv`; by a constant power of two with a normal reciprocal, `fmul` by the reciprocal | the same correctly rounded quotient; `divss` has 3-4x the latency of `mulss` |
//! | conversions | `int` literal to float: a float constant; float to `int` of `x ± 0.0`: of `x` | the same values (`x + 0.0` differs from `x` only at `-0.0`, and both convert to 0); lattice code then converts each coordinate once (marble: 24 conversions to 6) |
//! | luminance(Color3/Color), bsdf_check_type, bsdf_invalid_sample | inline, the runtime's formula | measured 1.3-1.8 ns inline against 2.7-3.0 ns through the table (runtime/README.md) |
//! | bsdf_component_sum, bsdf_choose_component on sized arrays of up to 16 elements | inline, unrolled, step for step the runtime's algorithm with its branches | the arrays are small and often constant; the calls and the array copies they need dominated `bsdf_select` (140 ns against 25 ns native); branches beat chained selects (36 against 51 ns: component masks are usually uniform across neighbouring points); `tests/inline_lowerings.rs` checks them against the runtime |
//! | luminance(Spectrum), eval_at_wavelength, max/min_value(_wavelength), Spectrum<->Color, bsdf_component_sum and bsdf_choose_component on unsized arrays | call through [`MslRuntimeTable`] | 7-72 ns of work per call, call overhead under 5 %; one implementation keeps the engines identical |
//! | tex1D tex2D tex3D texCUBE | call through [`MslRuntimeTable`] | the host may replace the texture system |
//! | ddx ddy | `Expr::Derivative`: forward-mode from the state differentials | single-point kernels |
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

use crate::error::{CodegenError, Result};
use crate::fastmath;
use crate::isa::Features;
use crate::layout::{
    BlockLayout, LaneKind, Lanes, array_stride, field_offset, flat_lanes, is_flat, lane_count,
    lane_offsets, size_align,
};
use crate::precise::{PreciseCalls, PreciseFn, PreciseImports};
use crate::width::{Emit, Width};
use cranelift_codegen::ir::condcodes::{FloatCC, IntCC};
use cranelift_codegen::ir::{
    AbiParam, Block, InstBuilder, MemFlagsData, SigRef, Signature, StackSlotData, StackSlotKind,
    Type as ClifType, Value, types,
};
use cranelift_frontend::{FunctionBuilder, Variable};
use cranelift_module::Module;
use metasl_ir::{
    Arg, Axis, BinaryOp, Builtin, Expr, ExprId, Function, FunctionId, FunctionKind, Literal,
    Module as IrModule, ParamMode, Place, PlaceRoot, Projection, Scalar, ShaderId, StateVar, Stmt,
    Type, UnaryOp, VarRole,
};
use metasl_runtime::MslRuntimeTable;
use smallvec::{SmallVec, smallvec};
use std::mem::offset_of;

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
    /// Emit the loop-iteration budget check on every loop back-edge.
    pub loop_bound: bool,
    /// A global function called from more than one place whose body, with what it inlines, exceeds this
    /// many IR expressions is called, not inlined ([`DEFAULT_INLINE_LIMIT`]). 0 calls every global function
    /// that can be called, also from a single place (the smallest code; and what tests use to run every
    /// call through the call path).
    pub inline_limit: usize,
    /// In fast mode, fuse `a * b + c` (written out, and inside `dot`, `lerp`) into one `fma` where the
    /// target has it: one rounding instead of two, so each fused result is the correctly rounded
    /// `a * b + c`. Ignored in precise mode, which rounds every step as the interpreter does. Off by
    /// default: measured, fused phong ran slower (66 against 59 ns per point, `docs/benchmarks.md`).
    pub fuse_multiply_add: bool,
}

impl Default for LowerOptions {
    fn default() -> Self {
        LowerOptions {
            math: MathMode::default(),
            loop_bound: false,
            inline_limit: DEFAULT_INLINE_LIMIT,
            fuse_multiply_add: false,
        }
    }
}

/// The default [`LowerOptions::inline_limit`]. A call costs about 10-15 ns (the callee's context and
/// argument block are written to memory, its results read back, and nothing folds across the call);
/// a body of this size does a few hundred instructions, so the call adds a few percent where it is
/// taken, and every call site beyond the first no longer compiles the body again.
pub const DEFAULT_INLINE_LIMIT: usize = 400;

/// The IR expressions `f` expands to when everything it inlines is inlined, and whether each
/// function is called out of line (see [`LowerOptions::inline_limit`]). Only global functions
/// qualify (methods see their instance's folded inputs when specialised), and not those with unsized
/// array parameters (bound to the caller's memory by address).
fn out_of_line_functions(ir: &IrModule, inline_limit: usize) -> Vec<bool> {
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

/// What compiled code receives: pointers to the runtime table and the host blocks. The blocks must not
/// overlap one another (the state blocks may, being read-only): compiled code keeps what it knows about
/// each separately ([`crate::regions`]).
#[repr(C)]
#[derive(Debug)]
pub struct CallContext {
    /// Runtime services (textures, spectra, BSDF helpers).
    pub runtime: *const MslRuntimeTable,
    /// State block ([`BlockLayout::state`]).
    pub state: *const u8,
    /// d/dx of every state variable, same layout.
    pub state_dx: *const u8,
    /// d/dy of every state variable, same layout.
    pub state_dy: *const u8,
    /// Instance block of the shader whose method runs (null for other functions).
    pub instance: *mut u8,
    /// Argument block of the function ([`arg_layout`]).
    pub args: *mut u8,
    /// Loop iterations left for this call (used when compiled with a loop bound).
    pub loop_budget: u64,
}

/// The call completed.
pub const STATUS_OK: u32 = 0;
/// The call ran out of loop iterations and was ended; its results are unspecified.
pub const STATUS_LOOP_LIMIT: u32 = 1;

/// Largest stack use of one entry point (local arrays and temporaries), in bytes.
pub const MAX_STACK_BYTES: u32 = 1 << 20;

/// Stack counted per frame of an out-of-line call on top of its own allocations: spill slots, saved
/// registers and the return address ([`LowerEnv::check_stack`]).
pub const FRAME_ALLOWANCE: u32 = 1 << 10;

/// Largest number of expression nodes evaluated unconditionally in place of a branch (both arms of a
/// `?:` or an `if`, the right operand of `&&`/`||`): enough for typical masks and clamps, small enough
/// that computing the untaken side costs less than a mispredicted branch (about 15-20 cycles).
const SPECULATION_BUDGET: usize = 24;

/// Largest number of IR expressions after inlining, per entry point.
pub const MAX_INLINED_EXPRS: usize = 400_000;

/// The symbol of `f`'s entry, which out-of-line calls also call.
pub fn entry_symbol(f: FunctionId) -> String {
    format!("metasl_fn_{}", f.0)
}

/// The signature of every entry: `(ctx: pointer) -> u32`.
pub fn entry_signature<M: Module>(module: &M) -> Signature {
    let mut sig = module.make_signature();
    sig.params
        .push(AbiParam::new(module.target_config().pointer_type()));
    sig.returns.push(AbiParam::new(types::I32));
    sig
}

/// The argument block of `f`: its parameters in order, then its result.
pub fn arg_layout(m: &IrModule, f: &Function) -> BlockLayout {
    let types: Vec<&Type> = f
        .params
        .iter()
        .map(|p| &p.ty)
        .chain(std::iter::once(&f.ret))
        .collect();
    BlockLayout::of(m, types)
}

/// The instance block of a shader: its variables in order.
pub fn instance_layout(m: &IrModule, shader: &metasl_ir::Shader) -> BlockLayout {
    BlockLayout::of(m, shader.vars.iter().map(|v| &v.ty))
}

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
    /// Per function: called out of line rather than inlined ([`LowerOptions::inline_limit`]).
    out_of_line: Vec<bool>,
    /// Functions calls were emitted to since the last [`LowerEnv::take_called`]: the module must
    /// define them (each is an entry, `metasl_fn_<index>`).
    called: std::cell::RefCell<Vec<FunctionId>>,
    /// Per lowered function: the stack it allocates itself, and the functions it calls out of line.
    frames: std::cell::RefCell<std::collections::HashMap<FunctionId, (u32, Vec<FunctionId>)>>,
}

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
            out_of_line: out_of_line_functions(ir, options.inline_limit),
            called: std::cell::RefCell::new(Vec::new()),
            frames: std::cell::RefCell::new(std::collections::HashMap::new()),
        }
    }

    /// Checks that no chain of out-of-line calls from `entry` needs more than [`MAX_STACK_BYTES`] of
    /// stack in all (each frame's own allocations plus [`FRAME_ALLOWANCE`] for what Cranelift adds),
    /// the bound a single entry is held to; `entry` and every function it calls must have been lowered.
    pub fn check_stack(&self, entry: FunctionId) -> Result<()> {
        let frames = self.frames.borrow();
        // Deepest use from each function, callees first (call chains are at most 64 deep and acyclic).
        fn deepest(
            f: FunctionId,
            frames: &std::collections::HashMap<FunctionId, (u32, Vec<FunctionId>)>,
            memo: &mut std::collections::HashMap<FunctionId, u64>,
        ) -> u64 {
            if let Some(d) = memo.get(&f) {
                return *d;
            }
            let (own, callees) = frames.get(&f).cloned().unwrap_or_default();
            let below = callees
                .iter()
                .map(|c| deepest(*c, frames, memo))
                .max()
                .unwrap_or(0);
            let d = u64::from(own) + u64::from(FRAME_ALLOWANCE) + below;
            memo.insert(f, d);
            d
        }
        let used = deepest(entry, &frames, &mut std::collections::HashMap::new());
        if used > u64::from(MAX_STACK_BYTES) {
            return Err(unsupported(&format!(
                "a chain of calls using {} KiB of stack (more than {} KiB)",
                used / 1024,
                MAX_STACK_BYTES / 1024
            )));
        }
        Ok(())
    }

    /// Whether calls to `f` are calls, not inlined copies.
    pub fn calls_out_of_line(&self, f: FunctionId) -> bool {
        self.out_of_line.get(f.index()).copied().unwrap_or(false)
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

/// A place base in memory at `addr`: flat (loaded and stored whole) or an aggregate.
fn mem_base(m: &IrModule, addr: Value, ty: &Type, valid: Option<Value>) -> LocBase {
    let ty = ty.clone();
    if is_flat(m, &ty) {
        LocBase::FlatMem { addr, ty, valid }
    } else {
        LocBase::AggMem { addr, ty, valid }
    }
}

/// `1 / c` when `c` is a power of two (of either sign) whose reciprocal is a normal float.
fn exact_reciprocal(c: f32) -> Option<f32> {
    let bits = c.to_bits() & 0x7fff_ffff;
    let exponent = (bits >> 23) as i32;
    let power_of_two = bits & 0x007f_ffff == 0 && (1..=253).contains(&exponent);
    power_of_two.then(|| 1.0 / c)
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
    let abort = b.create_block();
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
        inlined_exprs: 0,
        sigs: Vec::new(),
        abort,
        spec_inputs,
        consts: vec![None; 256],
        dead: None,
        continued: Vec::new(),
        callees: Vec::new(),
    };
    // Parameters come from the argument block.
    let layout = arg_layout(env.ir, f);
    let mut param_vals = Vec::new();
    for (i, p) in f.params.iter().enumerate() {
        let addr = lw.b.ins().iadd_imm_s(args, i64::from(layout.offsets[i]));
        let v = match (&p.ty, p.mode) {
            (Type::Array(elem, None), _) => {
                let data = lw.b.ins().load(ptr, MemFlagsData::trusted(), addr, 0);
                let len =
                    lw.b.ins()
                        .load(types::I32, MemFlagsData::trusted(), addr, 8);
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
        let addr = lw.b.ins().iadd_imm_s(args, i64::from(layout.offsets[i]));
        lw.store_value(addr, &p.ty, &v)?;
    }
    if f.ret != Type::Void
        && let Some(ret) = ret
    {
        let addr =
            lw.b.ins()
                .iadd_imm_s(args, i64::from(layout.offsets[f.params.len()]));
        lw.store_value(addr, &f.ret, &ret)?;
    }
    let mut callees = std::mem::take(&mut lw.callees);
    callees.sort();
    callees.dedup();
    env.frames
        .borrow_mut()
        .insert(func, (lw.stack_bytes, callees));
    let ok = lw.b.ins().iconst(types::I32, i64::from(STATUS_OK));
    lw.b.ins().return_(&[ok]);
    lw.enter(abort);
    let limit = lw.b.ins().iconst(types::I32, i64::from(STATUS_LOOP_LIMIT));
    lw.b.ins().return_(&[limit]);
    Ok(())
}

/// A lowered value.
#[derive(Clone, Debug)]
enum Val {
    /// A flat value: one Cranelift value per lane (bools as `i8`).
    Lanes(LaneValues),
    /// A non-flat value (an array, or a struct holding one) in memory.
    Mem { addr: Value, ty: Type },
    /// An unsized array: data pointer, element count, element type.
    Unsized { addr: Value, len: Value, elem: Type },
}

impl Val {
    fn lanes(&self) -> &[Value] {
        match self {
            Val::Lanes(l) => l,
            _ => &[],
        }
    }
}

/// The lanes of a flat value: inline up to a `float4`/`Color`, the common case, so lowering an
/// expression does not allocate.
type LaneValues = SmallVec<[Value; 4]>;

/// The variables of a flat local's lanes (inline like [`LaneValues`]).
type LaneVars = SmallVec<[Variable; 4]>;

/// Lane indices into a flat value.
type LaneIndices = SmallVec<[usize; 4]>;

/// Where a local lives.
#[derive(Clone, Debug)]
enum Slot {
    /// A flat local: one variable per lane.
    Vars(LaneVars),
    /// A non-flat local in a stack slot.
    Mem(Value),
    /// An unsized array parameter bound to the caller's array.
    Unsized { addr: Value, len: Value },
}

/// One inlined function activation.
struct Frame {
    func: FunctionId,
    locals: Vec<Slot>,
    /// Where a `return` before the end of the body jumps; made on the first such `return`, so a body
    /// that returns only at its end adds no block (most inlined helpers).
    ret_block: Option<Block>,
    ret_vars: Option<Slot>,
    /// (break target, continue target) of the enclosing loops and switches (continue `None` for a switch).
    targets: Vec<(Block, Option<Block>)>,
}

/// Evaluated builtin arguments: values, their types, and the places of `out`/`inout` arguments.
type ArgValues = (Vec<Val>, Vec<Type>, Vec<Option<Loc>>);

/// A resolved place: a base and, within a flat base, the selected lanes (alternatives guarded by
/// conditions when an index is dynamic; no alternative matching means out of bounds).
struct Loc {
    base: LocBase,
    alts: SmallVec<[(Option<Value>, LaneIndices); 1]>,
    ty: Type,
}

enum LocBase {
    /// Lanes of a flat local.
    Vars(LaneVars),
    /// Lanes of a folded (specialised) input: constants defined in the entry block, read-only.
    Consts(LaneValues, Lanes),
    /// A flat value in memory (loaded whole, written back whole), valid when `valid` holds.
    FlatMem {
        addr: Value,
        ty: Type,
        valid: Option<Value>,
    },
    /// A non-flat value in memory.
    AggMem {
        addr: Value,
        ty: Type,
        valid: Option<Value>,
    },
    /// An unsized array.
    Unsized { addr: Value, len: Value, elem: Type },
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
    stack_bytes: u32,
    inlined_exprs: usize,
    sigs: Vec<(&'static str, SigRef)>,
    abort: Block,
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
}

/// A constant of one block: the block, its type and its bits.
type ConstKey = (Block, ClifType, u64);

fn reg_ty(k: LaneKind) -> ClifType {
    match k {
        LaneKind::F32 => types::F32,
        LaneKind::F64 => types::F64,
        LaneKind::I32 => types::I32,
        LaneKind::Bool => types::I8,
        LaneKind::Ptr => types::I64,
    }
}

/// The lane kind a register of type `ty` holds (the inverse of [`reg_ty`]).
fn lane_kind_of(ty: ClifType) -> LaneKind {
    match ty {
        types::F64 => LaneKind::F64,
        types::I32 => LaneKind::I32,
        types::I8 => LaneKind::Bool,
        types::I64 => LaneKind::Ptr,
        _ => LaneKind::F32,
    }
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
        Emit::new(self.b, Width::Scalar, self.env.features)
    }

    // ---- memory ------------------------------------------------------------------------------

    fn stack_alloc(&mut self, size: u32, align: u32) -> Result<Value> {
        self.stack_bytes = self
            .stack_bytes
            .saturating_add(size.max(1).next_multiple_of(16));
        if self.stack_bytes > MAX_STACK_BYTES {
            return Err(unsupported(&format!(
                "local arrays and temporaries above {} KiB of stack in one entry point",
                MAX_STACK_BYTES / 1024
            )));
        }
        let shift = align.max(1).trailing_zeros().min(4) as u8;
        let ss = self.b.create_sized_stack_slot(StackSlotData::new(
            StackSlotKind::ExplicitSlot,
            size.max(1),
            shift,
        ));
        Ok(self.b.ins().stack_addr(self.ptr, ss, 0))
    }

    fn load_lane(&mut self, k: LaneKind, addr: Value, off: u32) -> Value {
        let fl = MemFlagsData::trusted();
        match k {
            LaneKind::Bool => {
                let v = self.b.ins().load(types::I32, fl, addr, off as i32);
                self.b.ins().icmp_imm_s(IntCC::NotEqual, v, 0)
            }
            _ => self.b.ins().load(reg_ty(k), fl, addr, off as i32),
        }
    }

    fn store_lane(&mut self, k: LaneKind, v: Value, addr: Value, off: u32) {
        let fl = MemFlagsData::trusted();
        let v = if k == LaneKind::Bool {
            self.b.ins().uextend(types::I32, v)
        } else {
            v
        };
        self.b.ins().store(fl, v, addr, off as i32);
    }

    /// Reads a value of type `ty` at `addr` (flat: into lanes; otherwise a copy in a fresh slot).
    fn load_value(&mut self, addr: Value, ty: &Type) -> Result<Val> {
        let m = self.ir();
        if is_flat(m, ty) {
            let kinds = flat_lanes(m, ty);
            let offs = lane_offsets(m, ty);
            let lanes = kinds
                .iter()
                .zip(&offs)
                .map(|(k, o)| self.load_lane(*k, addr, *o))
                .collect();
            return Ok(Val::Lanes(lanes));
        }
        let (size, align) = size_align(m, ty);
        let dst = self.stack_alloc(size, align)?;
        self.copy_mem(dst, addr, ty);
        Ok(Val::Mem {
            addr: dst,
            ty: ty.clone(),
        })
    }

    /// Writes `v` (of type `ty`) at `addr`.
    fn store_value(&mut self, addr: Value, ty: &Type, v: &Val) -> Result<()> {
        let m = self.ir();
        match v {
            Val::Lanes(lanes) => {
                let kinds = flat_lanes(m, ty);
                let offs = lane_offsets(m, ty);
                for ((k, o), l) in kinds.iter().zip(&offs).zip(lanes) {
                    self.store_lane(*k, *l, addr, *o);
                }
            }
            Val::Mem { addr: src, .. } => self.copy_mem(addr, *src, ty),
            Val::Unsized { .. } => return Err(unsupported("storing an unsized array")),
        }
        Ok(())
    }

    /// Copies a value of type `ty`; large arrays copy element by element in a loop.
    /// For an array of more than 64 lanes: runs `f` on the byte offset of each element in an emitted
    /// loop (so large arrays do not become straight-line code) and returns true.
    fn per_element_loop(&mut self, ty: &Type, mut f: impl FnMut(&mut Self, Value, &Type)) -> bool {
        let m = self.ir();
        let Type::Array(elem, Some(n)) = ty else {
            return false;
        };
        if lane_count(m, ty) <= 64 {
            return false;
        }
        let stride = array_stride(m, elem);
        let elem = (**elem).clone();
        self.counted_loop(*n, |lw, i| {
            let off = lw.b.ins().imul_imm_s(i, i64::from(stride));
            f(lw, off, &elem);
        });
        true
    }

    fn copy_mem(&mut self, dst: Value, src: Value, ty: &Type) {
        if self.per_element_loop(ty, |lw, off, elem| {
            let s = lw.b.ins().iadd(src, off);
            let d = lw.b.ins().iadd(dst, off);
            lw.copy_mem(d, s, elem);
        }) {
            return;
        }
        let m = self.ir();
        let kinds = flat_lanes(m, ty);
        let offs = lane_offsets(m, ty);
        for (k, o) in kinds.iter().zip(&offs) {
            let raw = match k {
                LaneKind::Bool => types::I32,
                other => reg_ty(*other),
            };
            let v = self
                .b
                .ins()
                .load(raw, MemFlagsData::trusted(), src, *o as i32);
            self.b
                .ins()
                .store(MemFlagsData::trusted(), v, dst, *o as i32);
        }
    }

    fn zero_mem(&mut self, dst: Value, ty: &Type) {
        if self.per_element_loop(ty, |lw, off, elem| {
            let d = lw.b.ins().iadd(dst, off);
            lw.zero_mem(d, elem);
        }) {
            return;
        }
        let m = self.ir();
        let kinds = flat_lanes(m, ty);
        let offs = lane_offsets(m, ty);
        for (k, o) in kinds.iter().zip(&offs) {
            let raw = match k {
                LaneKind::Bool => types::I32,
                other => reg_ty(*other),
            };
            let z = self.zero_lane_raw(raw);
            self.b
                .ins()
                .store(MemFlagsData::trusted(), z, dst, *o as i32);
        }
    }

    /// `for i in 0..n { body(i) }` with `i` a pointer-sized integer.
    fn counted_loop(&mut self, n: u32, mut body: impl FnMut(&mut Self, Value)) {
        let header = self.b.create_block();
        let exit = self.b.create_block();
        let ptr = self.ptr;
        self.b.append_block_param(header, ptr);
        let zero = self.b.ins().iconst(ptr, 0);
        self.b.ins().jump(header, &[zero.into()]);
        self.b.switch_to_block(header);
        let i = self.b.block_params(header)[0];
        let body_block = self.b.create_block();
        let done = self
            .b
            .ins()
            .icmp_imm_s(IntCC::UnsignedGreaterThanOrEqual, i, i64::from(n));
        self.b.ins().brif(done, exit, &[], body_block, &[]);
        self.enter(body_block);
        body(self, i);
        let next = self.b.ins().iadd_imm_s(i, 1);
        self.b.ins().jump(header, &[next.into()]);
        self.b.seal_block(header);
        self.enter(exit);
    }

    fn zero_lane_raw(&mut self, t: ClifType) -> Value {
        self.konst(t, 0)
    }

    fn zero_lane(&mut self, k: LaneKind) -> Value {
        self.zero_lane_raw(reg_ty(k))
    }

    /// The zero value of a type.
    fn zero(&mut self, ty: &Type) -> Result<Val> {
        let m = self.ir();
        if is_flat(m, ty) {
            let lanes = flat_lanes(m, ty)
                .into_iter()
                .map(|k| self.zero_lane(k))
                .collect();
            return Ok(Val::Lanes(lanes));
        }
        let (size, align) = size_align(m, ty);
        let addr = self.stack_alloc(size, align)?;
        self.zero_mem(addr, ty);
        Ok(Val::Mem {
            addr,
            ty: ty.clone(),
        })
    }

    // ---- runtime table -----------------------------------------------------------------------

    fn runtime_fn(&mut self, offset: usize) -> Value {
        let fl = MemFlagsData::trusted().with_readonly().with_can_move();
        self.b.ins().load(self.ptr, fl, self.runtime, offset as i32)
    }

    fn sig(&mut self, name: &'static str, params: &[ClifType], ret: Option<ClifType>) -> SigRef {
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

    fn call_runtime(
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

    fn host_context(&mut self) -> Value {
        let fl = MemFlagsData::trusted().with_readonly().with_can_move();
        self.b.ins().load(
            self.ptr,
            fl,
            self.runtime,
            offset_of!(MslRuntimeTable, host_context) as i32,
        )
    }

    /// Stores float lanes into a fresh stack buffer (for spectra and arrays passed to the runtime).
    fn spill_f32(&mut self, lanes: &[Value]) -> Result<Value> {
        let addr = self.stack_alloc(4 * lanes.len() as u32, 4)?;
        for (i, l) in lanes.iter().enumerate() {
            self.b
                .ins()
                .store(MemFlagsData::trusted(), *l, addr, 4 * i as i32);
        }
        Ok(addr)
    }

    fn load_f32s(&mut self, addr: Value, n: usize) -> Vec<Value> {
        (0..n)
            .map(|i| {
                self.b
                    .ins()
                    .load(types::F32, MemFlagsData::trusted(), addr, 4 * i as i32)
            })
            .collect()
    }

    // ---- inlined calls -----------------------------------------------------------------------

    /// Lowers `func` with `args` (one per parameter; `out` parameters start at zero): returns the result
    /// (if any) and the final values of the `out`/`inout` parameters.
    ///
    /// `alias[i]`: the memory of the caller's variable passed to `out`/`inout` parameter `i`, used as the
    /// parameter itself (see [`Self::call`]); its final value is then already in place and is not among
    /// the returned values.
    fn inline_call(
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
    /// the block. The callee's loop budget is this call's: what it used is taken over, and when it ran
    /// out this call ends too.
    fn out_of_line_call(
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
        for (field, value) in [
            (offset_of!(CallContext, runtime), self.runtime),
            (offset_of!(CallContext, state), self.state),
            (offset_of!(CallContext, state_dx), self.state_dx),
            (offset_of!(CallContext, state_dy), self.state_dy),
            (offset_of!(CallContext, instance), self.instance),
            (offset_of!(CallContext, args), block),
        ] {
            self.b.ins().store(flags, value, child, field as i32);
        }
        let budget = offset_of!(CallContext, loop_budget) as i32;
        if self.env.options.loop_bound {
            let left = self.b.ins().load(types::I64, flags, self.ctx, budget);
            self.b.ins().store(flags, left, child, budget);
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
        if self.env.options.loop_bound {
            let left = self.b.ins().load(types::I64, flags, child, budget);
            self.b.ins().store(flags, left, self.ctx, budget);
            let go = self.b.create_block();
            let abort = self.abort;
            self.b.ins().brif(status, abort, &[], go, &[]);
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

    /// The value of a slot of a frame that has just returned. A slot in memory is handed out as it is,
    /// without a copy: nothing writes it again before the caller has consumed the value (only the same
    /// call site running again would).
    fn take_slot(&mut self, slot: &Slot, ty: &Type) -> Result<Val> {
        match slot {
            Slot::Mem(addr) => Ok(Val::Mem {
                addr: *addr,
                ty: ty.clone(),
            }),
            _ => self.read_slot(slot, ty),
        }
    }

    fn new_slot(&mut self, ty: &Type) -> Result<Slot> {
        let m = self.ir();
        if is_flat(m, ty) {
            let kinds = flat_lanes(m, ty);
            let mut vars = LaneVars::with_capacity(kinds.len());
            for k in kinds {
                let var = self.b.declare_var(reg_ty(k));
                let z = self.zero_lane(k);
                self.b.def_var(var, z);
                vars.push(var);
            }
            return Ok(Slot::Vars(vars));
        }
        let (size, align) = size_align(m, ty);
        let addr = self.stack_alloc(size, align)?;
        self.zero_mem(addr, ty);
        Ok(Slot::Mem(addr))
    }

    fn read_slot(&mut self, slot: &Slot, ty: &Type) -> Result<Val> {
        Ok(match slot {
            Slot::Vars(vars) => Val::Lanes(vars.iter().map(|v| self.b.use_var(*v)).collect()),
            Slot::Mem(addr) => self.load_value(*addr, ty)?,
            Slot::Unsized { addr, len } => {
                let Type::Array(elem, _) = ty else {
                    return Err(unsupported("unsized non-array"));
                };
                Val::Unsized {
                    addr: *addr,
                    len: *len,
                    elem: (**elem).clone(),
                }
            }
        })
    }

    fn write_slot(&mut self, slot: &Slot, ty: &Type, v: &Val) -> Result<()> {
        match (slot, v) {
            (Slot::Vars(vars), Val::Lanes(lanes)) => {
                for (var, l) in vars.iter().zip(lanes) {
                    self.b.def_var(*var, *l);
                }
                Ok(())
            }
            (Slot::Mem(addr), v) => self.store_value(*addr, ty, v),
            _ => Err(unsupported("assigning to an unsized array")),
        }
    }

    fn is_filled(&self) -> bool {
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
    fn enter(&mut self, block: Block) {
        self.b.switch_to_block(block);
        self.b.seal_block(block);
    }

    /// After a jump/return, code that follows is unreachable: give it a fresh block.
    fn continue_unreachable(&mut self) {
        let dead = self.b.create_block();
        self.enter(dead);
        self.dead = Some(dead);
    }

    // ---- statements --------------------------------------------------------------------------

    /// Whether `e` may be evaluated unconditionally: it writes nothing, calls nothing, lowers to
    /// straight-line code (no branch, no bounds check) and costs at most `budget` nodes in all (which it
    /// uses up). Both arms of such a `?:`, `if` or `&&`/`||` are computed and selected between.
    fn speculatable(&self, e: ExprId, budget: &mut usize) -> bool {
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
                Expr::State(_) => true,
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
                Expr::Select { .. } => true,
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
    fn plain_place(&self, place: &Place) -> bool {
        !place.path.iter().any(|p| matches!(p, Projection::Index(_)))
    }

    /// When both branches of an `if` are short lists of assignments to flat locals with cheap, pure
    /// right-hand sides: the variables they write (the `if` then becomes selects, see [`Self::if_convert`]).
    fn if_convertible(&self, then: &[Stmt], else_: &[Stmt]) -> Option<Vec<Variable>> {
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
    fn if_convert(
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

    fn block(&mut self, stmts: &[Stmt]) -> Result<()> {
        for s in stmts {
            self.stmt(s)?;
        }
        Ok(())
    }

    fn stmt(&mut self, s: &Stmt) -> Result<()> {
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
                self.write_slot(&slot, &ty, &v)?;
            }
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
                    self.loop_budget_check();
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
    fn branch_target(&mut self, body: &[Stmt], merge: Block) -> (Block, bool) {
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
    fn select_branchless(&mut self, c: Value, a: Value, b: Value) -> Value {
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

    /// `x` with additions and subtractions of a constant zero (of either sign) peeled off, for a
    /// conversion to `int`: `x + 0.0` differs from `x` only for `x = -0.0` (it gives `+0.0`), and both
    /// convert to 0. Lattice code such as `int(floor(p) + float3(1, 0, 0))` then converts each
    /// `floor(p.y)` once instead of once per corner (marble: 24 conversions and multiplications become 6).
    fn without_zero_addend(&self, mut x: Value) -> Value {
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

    /// Evaluates a `return`'s value into the frame's return slot.
    fn set_return_value(&mut self, value: Option<ExprId>) -> Result<()> {
        if let Some(e) = value {
            let val = self.expr(e)?;
            let ty = self.func().ret.clone();
            if let Some(slot) = self.frame().ret_vars.clone() {
                self.write_slot(&slot, &ty, &val)?;
            }
        }
        Ok(())
    }

    fn loop_budget_check(&mut self) {
        if !self.env.options.loop_bound {
            return;
        }
        let off = offset_of!(CallContext, loop_budget) as i32;
        let left = self
            .b
            .ins()
            .load(types::I64, MemFlagsData::trusted(), self.ctx, off);
        let out = self.b.ins().icmp_imm_s(IntCC::Equal, left, 0);
        let go = self.b.create_block();
        let abort = self.abort;
        self.b.ins().brif(out, abort, &[], go, &[]);
        self.enter(go);
        let next = self.b.ins().iadd_imm_s(left, -1);
        self.b
            .ins()
            .store(MemFlagsData::trusted(), next, self.ctx, off);
    }

    // ---- expressions -------------------------------------------------------------------------

    /// A scalar value (one lane).
    fn scalar(&mut self, e: ExprId) -> Result<Value> {
        match self.expr(e)? {
            Val::Lanes(l) if l.len() == 1 => Ok(l[0]),
            _ => Err(unsupported("non-scalar condition")),
        }
    }

    fn lanes_of(&mut self, e: ExprId) -> Result<LaneValues> {
        match self.expr(e)? {
            Val::Lanes(l) => Ok(l),
            _ => Err(unsupported("array value where lanes are expected")),
        }
    }

    /// Lowers one expression. Recursion follows the expression tree and, through inlined calls, the call
    /// chain; both are bounded by the front end, and the stack grows on demand so a small host thread
    /// stack suffices.
    fn expr(&mut self, id: ExprId) -> Result<Val> {
        stacker::maybe_grow(64 * 1024, 1024 * 1024, || self.expr_inner(id))
    }

    fn expr_inner(&mut self, id: ExprId) -> Result<Val> {
        let f = self.func();
        let node = &f.exprs[id.index()];
        let ty = &node.ty;
        match &node.kind {
            Expr::Literal(lit) => Ok(Val::Lanes(smallvec![match lit {
                Literal::Bool(v) => self.konst(types::I8, u64::from(*v)),
                Literal::Int(v) => self.konst(types::I32, i64::from(*v) as u64),
                Literal::Float(v) => self.fconst(*v),
                Literal::Double(v) => self.konst(types::F64, v.to_bits()),
                Literal::String(_) => return Err(unsupported("String values")),
            }])),
            Expr::Load(place) => {
                let loc = self.place(place)?;
                self.read_loc(&loc)
            }
            Expr::State(v) => self.state_var(*v, self.state),
            Expr::Unary { op, arg } => {
                let a = self.lanes_of(*arg)?;
                let s = ty.scalar();
                let out = a
                    .into_iter()
                    .map(|x| match (op, s) {
                        (UnaryOp::Neg, Some(Scalar::Int)) => self.b.ins().ineg(x),
                        (UnaryOp::Neg, _) => self.b.ins().fneg(x),
                        (UnaryOp::Not, _) => self.b.ins().icmp_imm_s(IntCC::Equal, x, 0),
                        (UnaryOp::BitNot, _) => self.b.ins().bnot(x),
                    })
                    .collect();
                Ok(Val::Lanes(out))
            }
            Expr::Binary { op, lhs, rhs } => self.binary(*op, *lhs, *rhs, ty),
            Expr::Select { cond, then, else_ } => {
                let c = self.scalar(*cond)?;
                let mut budget = SPECULATION_BUDGET;
                if self.speculatable(*then, &mut budget) && self.speculatable(*else_, &mut budget) {
                    // Both arms are cheap and pure: evaluate both, no branch to mispredict.
                    let (a, b) = (self.lanes_of(*then)?, self.lanes_of(*else_)?);
                    let lanes = a
                        .iter()
                        .zip(&b)
                        .map(|(x, y)| self.select_branchless(c, *x, *y))
                        .collect();
                    return Ok(Val::Lanes(lanes));
                }
                self.branch_value(c, *then, *else_, ty)
            }
            Expr::Convert { arg } => {
                let from = self.node_ty(*arg).clone();
                let v = self.expr(*arg)?;
                self.convert(v, &from, ty)
            }
            Expr::Construct { args } => self.construct(args, ty),
            Expr::Swizzle { base, lanes } => {
                let v = self.lanes_of(*base)?;
                Ok(Val::Lanes(lanes.iter().map(|&l| v[l as usize]).collect()))
            }
            Expr::Field { base, field } => {
                let bty = self.node_ty(*base).clone();
                let v = self.expr(*base)?;
                self.field_of(v, &bty, *field)
            }
            Expr::Index { base, index } => {
                let bty = self.node_ty(*base).clone();
                let v = self.expr(*base)?;
                if let Some(k) = literal_index(self.func(), *index)
                    && let Some(element) = self.index_literal(&v, &bty, k)?
                {
                    return Ok(element);
                }
                let i = self.scalar(*index)?;
                self.index_of(v, &bty, i)
            }
            Expr::Call { func, args } => self.call(*func, args),
            Expr::Builtin { func, args } => self.builtin(*func, args, ty),
            Expr::Derivative { axis, arg } => self.derivative(*arg, *axis),
            Expr::Assign { place, op, value } => {
                let loc = self.place(place)?;
                let v = self.expr(*value)?;
                let new = match op {
                    None => v,
                    Some(op) => {
                        let old = self.read_loc(&loc)?;
                        let vty = self.node_ty(*value).clone();
                        self.binary_values(*op, old, &loc.ty.clone(), v, &vty, ty)?
                    }
                };
                self.write_loc(&loc, &new)?;
                Ok(new)
            }
            Expr::IncDec {
                place,
                increment,
                prefix,
            } => {
                let loc = self.place(place)?;
                let old = self.read_loc(&loc)?;
                let s = ty.scalar().unwrap_or(Scalar::Int);
                let new: Vec<Value> = old
                    .lanes()
                    .iter()
                    .map(|&x| match (s, increment) {
                        (Scalar::Int, true) => self.b.ins().iadd_imm_s(x, 1),
                        (Scalar::Int, false) => self.b.ins().iadd_imm_s(x, -1),
                        (Scalar::Double, inc) => {
                            let one = self.b.ins().f64const(1.0);
                            if *inc {
                                self.b.ins().fadd(x, one)
                            } else {
                                self.b.ins().fsub(x, one)
                            }
                        }
                        (_, inc) => {
                            let one = self.b.ins().f32const(1.0);
                            if *inc {
                                self.b.ins().fadd(x, one)
                            } else {
                                self.b.ins().fsub(x, one)
                            }
                        }
                    })
                    .collect();
                let new = Val::Lanes(new.into());
                self.write_loc(&loc, &new)?;
                Ok(if *prefix { new } else { old })
            }
        }
    }

    fn state_var(&mut self, v: StateVar, block: Value) -> Result<Val> {
        let off = self.env.state_layout.offsets[v.index()];
        let addr = self.b.ins().iadd_imm_s(block, i64::from(off));
        let ty = v.ty();
        if !is_flat(self.ir(), &ty) {
            // The state blocks are read-only during a call: an array is used in place, not copied.
            return Ok(Val::Mem { addr, ty });
        }
        self.load_value(addr, &ty)
    }

    /// `c ? then : else` with only one arm evaluated; the result flows through block parameters.
    fn branch_value(&mut self, c: Value, then: ExprId, else_: ExprId, ty: &Type) -> Result<Val> {
        let (tb, eb, merge) = (
            self.b.create_block(),
            self.b.create_block(),
            self.b.create_block(),
        );
        self.b.ins().brif(c, tb, &[], eb, &[]);
        self.enter(tb);
        let a = self.expr(then)?;
        let a_args = self.val_params(&a, ty, merge)?;
        self.b.ins().jump(merge, &a_args);
        self.enter(eb);
        let b = self.expr(else_)?;
        let b_args: Vec<cranelift_codegen::ir::BlockArg> = match &b {
            Val::Lanes(l) => l.iter().map(|v| (*v).into()).collect(),
            Val::Mem { addr, .. } => vec![(*addr).into()],
            Val::Unsized { addr, len, .. } => vec![(*addr).into(), (*len).into()],
        };
        self.b.ins().jump(merge, &b_args);
        self.enter(merge);
        let params = self.b.block_params(merge).to_vec();
        Ok(match a {
            Val::Lanes(_) => Val::Lanes(params.into()),
            Val::Mem { ty, .. } => Val::Mem {
                addr: params[0],
                ty,
            },
            Val::Unsized { elem, .. } => Val::Unsized {
                addr: params[0],
                len: params[1],
                elem,
            },
        })
    }

    /// Appends block parameters to `merge` for a value's shape; returns the value as jump arguments.
    fn val_params(
        &mut self,
        v: &Val,
        _ty: &Type,
        merge: Block,
    ) -> Result<Vec<cranelift_codegen::ir::BlockArg>> {
        Ok(match v {
            Val::Lanes(l) => {
                for x in l {
                    let t = self.b.func.dfg.value_type(*x);
                    self.b.append_block_param(merge, t);
                }
                l.iter().map(|v| (*v).into()).collect()
            }
            Val::Mem { addr, .. } => {
                self.b.append_block_param(merge, self.ptr);
                vec![(*addr).into()]
            }
            Val::Unsized { addr, len, .. } => {
                self.b.append_block_param(merge, self.ptr);
                self.b.append_block_param(merge, types::I32);
                vec![(*addr).into(), (*len).into()]
            }
        })
    }

    /// Whether evaluating `e` reads or writes local `l` of the current function.
    fn mentions_local(&self, e: ExprId, l: metasl_ir::LocalId) -> bool {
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
    fn aliased_out_args(&self, args: &[Arg]) -> Vec<Option<Value>> {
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

    fn call(&mut self, func: FunctionId, args: &[Arg]) -> Result<Val> {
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

    // ---- places ------------------------------------------------------------------------------

    fn place(&mut self, p: &Place) -> Result<Loc> {
        let m = self.ir();
        let (mut base, mut ty) = match p.root {
            PlaceRoot::Local(l) => {
                let ty = self.func().locals[l.index()].ty.clone();
                match self.frame().locals[l.index()].clone() {
                    Slot::Vars(vars) => (LocBase::Vars(vars), ty),
                    Slot::Mem(addr) => (
                        LocBase::AggMem {
                            addr,
                            ty: ty.clone(),
                            valid: None,
                        },
                        ty,
                    ),
                    Slot::Unsized { addr, len } => {
                        let Type::Array(elem, _) = &ty else {
                            return Err(unsupported("unsized non-array"));
                        };
                        (
                            LocBase::Unsized {
                                addr,
                                len,
                                elem: (**elem).clone(),
                            },
                            ty,
                        )
                    }
                }
            }
            PlaceRoot::ShaderVar(v) => {
                let FunctionKind::Method(sid) = self.func().kind else {
                    return Err(unsupported("shader variable outside a method"));
                };
                let shader = &m.shaders[sid.index()];
                let ty = shader.vars[v.index()].ty.clone();
                if let Some(Some(values)) = self.spec_inputs.get(v.index()) {
                    (LocBase::Consts(values.clone(), flat_lanes(m, &ty)), ty)
                } else {
                    let layout = instance_layout(m, shader);
                    let addr = self
                        .b
                        .ins()
                        .iadd_imm_s(self.instance, i64::from(layout.offsets[v.index()]));
                    (mem_base(m, addr, &ty, None), ty)
                }
            }
        };
        let mut alts: SmallVec<[(Option<Value>, LaneIndices); 1]> =
            smallvec![(None, (0..lane_count(m, &ty)).collect())];
        for proj in &p.path {
            match (&mut base, proj) {
                // Inside memory: address arithmetic until the value is flat.
                (
                    LocBase::AggMem {
                        addr,
                        ty: mty,
                        valid,
                    },
                    Projection::Field(k),
                ) => {
                    let off = field_offset(m, mty, *k);
                    let fty = struct_field(m, mty, *k);
                    let a = self.b.ins().iadd_imm_s(*addr, i64::from(off));
                    let v = *valid;
                    base = mem_base(m, a, &fty, v);
                    ty = fty.clone();
                    alts = smallvec![(None, (0..lane_count(m, &fty)).collect())];
                }
                (
                    LocBase::AggMem {
                        addr,
                        ty: Type::Array(elem, Some(n)),
                        valid,
                    },
                    Projection::Index(e),
                ) => {
                    let (addr, n, elem, valid) = (*addr, *n, (**elem).clone(), *valid);
                    let (a, valid) = match literal_index(self.func(), *e) {
                        // A literal in-bounds index: a fixed offset, nothing to check.
                        Some(k) if (0..i64::from(n)).contains(&k) => {
                            let stride = i64::from(array_stride(m, &elem));
                            (self.b.ins().iadd_imm_s(addr, k * stride), valid)
                        }
                        _ => {
                            let i = self.scalar(*e)?;
                            let len = self.b.ins().iconst(types::I32, i64::from(n));
                            let (a, ok) = self.element_addr(addr, i, len, &elem);
                            let valid = Some(match valid {
                                Some(v) => self.b.ins().band(v, ok),
                                None => ok,
                            });
                            (a, valid)
                        }
                    };
                    base = mem_base(m, a, &elem, valid);
                    alts = smallvec![(None, (0..lane_count(m, &elem)).collect())];
                    ty = elem;
                }
                (LocBase::Unsized { addr, len, elem }, Projection::Index(e)) => {
                    let (addr, len, elem) = (*addr, *len, elem.clone());
                    let i = self.scalar(*e)?;
                    let (a, ok) = self.element_addr(addr, i, len, &elem);
                    base = mem_base(m, a, &elem, Some(ok));
                    alts = smallvec![(None, (0..lane_count(m, &elem)).collect())];
                    ty = elem;
                }
                // Inside a flat value: lane selection.
                (_, Projection::Field(k)) => {
                    let (start, fty) = field_lane_range(m, &ty, *k);
                    let n = lane_count(m, &fty);
                    for alt in &mut alts {
                        alt.1 = LaneIndices::from_slice(&alt.1[start..start + n]);
                    }
                    ty = fty;
                }
                (_, Projection::Swizzle(lanes)) => {
                    for alt in &mut alts {
                        alt.1 = lanes.iter().map(|&l| alt.1[l as usize]).collect();
                    }
                    ty = metasl_ir::swizzle_type(
                        &ty,
                        ty.scalar().unwrap_or(Scalar::Float),
                        lanes.len(),
                    );
                }
                (_, Projection::Index(e)) => {
                    let (count, ety) = index_parts(&ty);
                    let per = lane_count(m, &ety);
                    let literal = literal_index(self.func(), *e);
                    let i = self.scalar(*e)?;
                    let mut next = SmallVec::new();
                    for (cond, lanes) in &alts {
                        match literal {
                            Some(k) if (0..count as i64).contains(&k) => {
                                let k = k as usize;
                                next.push((
                                    *cond,
                                    LaneIndices::from_slice(&lanes[k * per..(k + 1) * per]),
                                ));
                            }
                            Some(_) => {}
                            None => {
                                for k in 0..count {
                                    let is_k = self.b.ins().icmp_imm_s(IntCC::Equal, i, k as i64);
                                    let c = match cond {
                                        Some(c) => self.b.ins().band(*c, is_k),
                                        None => is_k,
                                    };
                                    next.push((
                                        Some(c),
                                        LaneIndices::from_slice(&lanes[k * per..(k + 1) * per]),
                                    ));
                                }
                            }
                        }
                    }
                    alts = next;
                    ty = ety;
                }
            }
        }
        Ok(Loc { base, alts, ty })
    }

    /// Address of element `i` of an array of `len` elements, and whether `i` is in bounds (an
    /// out-of-bounds index addresses element 0, whose access is then masked).
    fn element_addr(&mut self, addr: Value, i: Value, len: Value, elem: &Type) -> (Value, Value) {
        let stride = array_stride(self.ir(), elem);
        let ok = self.b.ins().icmp(IntCC::UnsignedLessThan, i, len);
        let zero = self.b.ins().iconst(types::I32, 0);
        let safe = self.b.ins().select(ok, i, zero);
        let wide = self.b.ins().uextend(self.ptr, safe);
        let off = self.b.ins().imul_imm_s(wide, i64::from(stride));
        (self.b.ins().iadd(addr, off), ok)
    }

    /// The flat lanes of a place's base (read whole), or `None` for aggregates.
    fn base_lanes(&mut self, base: &LocBase) -> Result<Option<(LaneValues, Lanes)>> {
        let m = self.ir();
        Ok(match base {
            LocBase::Vars(vars) => {
                let lanes: LaneValues = vars.iter().map(|v| self.b.use_var(*v)).collect();
                let kinds = lanes
                    .iter()
                    .map(|&v| lane_kind_of(self.b.func.dfg.value_type(v)))
                    .collect();
                Some((lanes, kinds))
            }
            LocBase::Consts(values, kinds) => Some((values.clone(), kinds.clone())),
            LocBase::FlatMem { addr, ty, .. } => {
                let Val::Lanes(l) = self.load_value(*addr, ty)? else {
                    return Err(unsupported("flat load"));
                };
                Some((l, flat_lanes(m, ty)))
            }
            _ => None,
        })
    }

    fn read_loc(&mut self, loc: &Loc) -> Result<Val> {
        let m = self.ir();
        match &loc.base {
            LocBase::AggMem { addr, ty, valid } => {
                let v = self.load_value(*addr, ty)?;
                if let (Some(ok), Val::Mem { addr: copy, ty }) = (valid, &v) {
                    // An out-of-bounds element reads as zero.
                    let (copy, ty) = (*copy, ty.clone());
                    let (zb, done) = (self.b.create_block(), self.b.create_block());
                    self.b.ins().brif(*ok, done, &[], zb, &[]);
                    self.enter(zb);
                    self.zero_mem(copy, &ty);
                    self.b.ins().jump(done, &[]);
                    self.enter(done);
                }
                Ok(v)
            }
            LocBase::Unsized { addr, len, elem } => Ok(Val::Unsized {
                addr: *addr,
                len: *len,
                elem: elem.clone(),
            }),
            base => {
                let valid = match base {
                    LocBase::FlatMem { valid, .. } => *valid,
                    _ => None,
                };
                // The common case, a variable or some of its lanes with no dynamic index: just those
                // lanes (no zero defaults to merge with).
                if let ([(None, idx)], None) = (loc.alts.as_slice(), valid) {
                    return Ok(Val::Lanes(match base {
                        LocBase::Vars(vars) => {
                            idx.iter().map(|&i| self.b.use_var(vars[i])).collect()
                        }
                        LocBase::Consts(values, _) => idx.iter().map(|&i| values[i]).collect(),
                        _ => {
                            let (lanes, _) = self.base_lanes(base)?.expect("flat base");
                            idx.iter().map(|&i| lanes[i]).collect()
                        }
                    }));
                }
                let (lanes, kinds) = self.base_lanes(base)?.expect("flat base");
                let n = lane_count(m, &loc.ty);
                let out_kinds: Lanes = match loc.alts.first() {
                    Some((_, idx)) => idx.iter().map(|&i| kinds[i]).collect(),
                    None => flat_lanes(m, &loc.ty),
                };
                let mut out: LaneValues = out_kinds.iter().map(|k| self.zero_lane(*k)).collect();
                // Alternatives in reverse so the first matching one wins (they are disjoint anyway).
                for (cond, idx) in loc.alts.iter().rev() {
                    for j in 0..n {
                        let v = lanes[idx[j]];
                        out[j] = match cond {
                            Some(c) => self.select_branchless(*c, v, out[j]),
                            None => v,
                        };
                    }
                }
                if let Some(ok) = valid {
                    for (j, k) in out_kinds.iter().enumerate() {
                        let z = self.zero_lane(*k);
                        out[j] = self.b.ins().select(ok, out[j], z);
                    }
                }
                Ok(Val::Lanes(out))
            }
        }
    }

    fn write_loc(&mut self, loc: &Loc, v: &Val) -> Result<()> {
        match &loc.base {
            LocBase::AggMem { addr, ty, valid } => {
                let (addr, ty, valid) = (*addr, ty.clone(), *valid);
                self.guarded(valid, |lw| lw.store_value(addr, &ty, v))
            }
            LocBase::Unsized { .. } => Err(unsupported("assigning to an unsized array")),
            LocBase::FlatMem { addr, ty, valid }
                if loc.alts.len() == 1 && loc.alts[0].0.is_none() =>
            {
                // The written lanes are known: store just those, without reading the others.
                let m = self.ir();
                let (addr, valid) = (*addr, *valid);
                let (kinds, offs) = (flat_lanes(m, ty), lane_offsets(m, ty));
                let idx = loc.alts[0].1.clone();
                let new = v.lanes().to_vec();
                self.guarded(valid, |lw| {
                    for (j, &l) in idx.iter().enumerate() {
                        lw.store_lane(kinds[l], new[j], addr, offs[l]);
                    }
                    Ok(())
                })
            }
            base => {
                let (mut lanes, _) = self.base_lanes(base)?.expect("flat base");
                let new = v.lanes();
                for (cond, idx) in &loc.alts {
                    for (j, &l) in idx.iter().enumerate() {
                        lanes[l] = match cond {
                            Some(c) => self.select_branchless(*c, new[j], lanes[l]),
                            None => new[j],
                        };
                    }
                }
                match base {
                    LocBase::Vars(vars) => {
                        for (var, l) in vars.iter().zip(&lanes) {
                            self.b.def_var(*var, *l);
                        }
                        Ok(())
                    }
                    LocBase::FlatMem { addr, ty, valid } => {
                        let (addr, ty, valid) = (*addr, ty.clone(), *valid);
                        let val = Val::Lanes(lanes);
                        self.guarded(valid, |lw| lw.store_value(addr, &ty, &val))
                    }
                    LocBase::Consts(..) => Err(unsupported("a write to a shader input")),
                    _ => Ok(()),
                }
            }
        }
    }

    /// Runs `f` only when `valid` (if any) holds: out-of-bounds writes are dropped.
    fn guarded(
        &mut self,
        valid: Option<Value>,
        f: impl FnOnce(&mut Self) -> Result<()>,
    ) -> Result<()> {
        let Some(ok) = valid else { return f(self) };
        let (wb, done) = (self.b.create_block(), self.b.create_block());
        self.b.ins().brif(ok, wb, &[], done, &[]);
        self.enter(wb);
        f(self)?;
        self.b.ins().jump(done, &[]);
        self.enter(done);
        Ok(())
    }

    // ---- values ------------------------------------------------------------------------------

    fn field_of(&mut self, v: Val, bty: &Type, k: u32) -> Result<Val> {
        let m = self.ir();
        match v {
            Val::Lanes(l) => {
                let (start, fty) = field_lane_range(m, bty, k);
                let n = lane_count(m, &fty);
                Ok(Val::Lanes(LaneValues::from_slice(&l[start..start + n])))
            }
            Val::Mem { addr, ty } => {
                let fty = struct_field(m, &ty, k);
                let a = self
                    .b
                    .ins()
                    .iadd_imm_s(addr, i64::from(field_offset(m, &ty, k)));
                self.load_value(a, &fty)
            }
            Val::Unsized { .. } => Err(unsupported("field of an array")),
        }
    }

    fn index_of(&mut self, v: Val, bty: &Type, i: Value) -> Result<Val> {
        let m = self.ir();
        match v {
            Val::Lanes(l) => {
                let (count, ety) = index_parts(bty);
                let per = lane_count(m, &ety);
                let kinds = flat_lanes(m, &ety);
                let mut out: Vec<Value> = kinds.iter().map(|k| self.zero_lane(*k)).collect();
                for k in (0..count).rev() {
                    let is_k = self.b.ins().icmp_imm_s(IntCC::Equal, i, k as i64);
                    for j in 0..per {
                        out[j] = self.select_branchless(is_k, l[k * per + j], out[j]);
                    }
                }
                Ok(Val::Lanes(out.into()))
            }
            Val::Mem {
                addr,
                ty: Type::Array(elem, Some(n)),
            } => {
                let len = self.b.ins().iconst(types::I32, i64::from(n));
                self.read_element(addr, len, &elem, i)
            }
            Val::Unsized { addr, len, elem } => self.read_element(addr, len, &elem, i),
            Val::Mem { .. } => Err(unsupported("index of a struct")),
        }
    }

    /// `v[k]` for a literal index `k` in bounds (`state::texture_coordinate[0]`, `c[2]`): the element's
    /// lanes, or a read at its fixed offset, with no bounds test or lane selection to emit. `None` for an
    /// index out of bounds (which reads zeros) or an unsized array: [`Self::index_of`] does those.
    fn index_literal(&mut self, v: &Val, bty: &Type, k: i64) -> Result<Option<Val>> {
        let m = self.ir();
        match v {
            Val::Lanes(l) => {
                let (count, ety) = index_parts(bty);
                let per = lane_count(m, &ety);
                if !(0..count as i64).contains(&k) || l.len() < count * per {
                    return Ok(None);
                }
                let k = k as usize;
                Ok(Some(Val::Lanes(LaneValues::from_slice(
                    &l[k * per..(k + 1) * per],
                ))))
            }
            Val::Mem {
                addr,
                ty: Type::Array(elem, Some(n)),
            } if (0..i64::from(*n)).contains(&k) => {
                let stride = i64::from(array_stride(m, elem));
                let a = self.b.ins().iadd_imm_s(*addr, k * stride);
                let loc = Loc {
                    base: mem_base(m, a, elem, None),
                    alts: smallvec![(None, (0..lane_count(m, elem)).collect())],
                    ty: (**elem).clone(),
                };
                self.read_loc(&loc).map(Some)
            }
            _ => Ok(None),
        }
    }

    fn read_element(&mut self, addr: Value, len: Value, elem: &Type, i: Value) -> Result<Val> {
        let m = self.ir();
        let (a, ok) = self.element_addr(addr, i, len, elem);
        let base = mem_base(m, a, elem, Some(ok));
        let alts = smallvec![(None, (0..lane_count(m, elem)).collect())];
        self.read_loc(&Loc {
            base,
            alts,
            ty: elem.clone(),
        })
    }

    fn construct(&mut self, args: &[ExprId], ty: &Type) -> Result<Val> {
        let m = self.ir();
        match ty {
            Type::Struct(_) | Type::Array(..) if !is_flat(m, ty) => {
                let (size, align) = size_align(m, ty);
                let addr = self.stack_alloc(size, align)?;
                for (k, a) in args.iter().enumerate() {
                    let (off, ety) = match ty {
                        Type::Array(elem, _) => {
                            (array_stride(m, elem) * k as u32, (**elem).clone())
                        }
                        _ => (field_offset(m, ty, k as u32), struct_field(m, ty, k as u32)),
                    };
                    let v = self.expr(*a)?;
                    let at = self.b.ins().iadd_imm_s(addr, i64::from(off));
                    self.store_value(at, &ety, &v)?;
                }
                Ok(Val::Mem {
                    addr,
                    ty: ty.clone(),
                })
            }
            _ => {
                let mut lanes = Vec::new();
                for a in args {
                    lanes.extend(self.lanes_of(*a)?);
                }
                let n = lane_count(m, ty);
                if lanes.len() == 1 && n > 1 {
                    lanes = vec![lanes[0]; n];
                }
                Ok(Val::Lanes(lanes.into()))
            }
        }
    }

    fn convert(&mut self, v: Val, from: &Type, to: &Type) -> Result<Val> {
        if from == to {
            return Ok(v);
        }
        match (from, to) {
            (Type::Array(elem, Some(n)), Type::Array(_, None)) => {
                let Val::Mem { addr, .. } = v else {
                    return Err(unsupported("array conversion"));
                };
                let len = self.b.ins().iconst(types::I32, i64::from(*n));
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
                    lanes.push(self.b.ins().f32const(1.0));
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

    fn convert_lane(&mut self, x: Value, from: Scalar, to: Scalar) -> Value {
        use Scalar::*;
        let f = |s: Scalar| matches!(s, Float | Half);
        match (from, to) {
            _ if from == to || (f(from) && f(to)) => x,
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
                let z = self.b.ins().f32const(0.0);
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

    // ---- operators ---------------------------------------------------------------------------

    fn binary(&mut self, op: BinaryOp, lhs: ExprId, rhs: ExprId, ty: &Type) -> Result<Val> {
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

    fn binary_values(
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

    fn compare(&mut self, op: BinaryOp, p: Value, q: Value, s: Option<Scalar>) -> Value {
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
    fn int_div(&mut self, p: Value, q: Value, rem: bool) -> Value {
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
    fn matmul(&mut self, x: &[Value], at: &Type, y: &[Value], bt: &Type) -> Vec<Value> {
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
                    self.b.ins().f32const(0.0)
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

    // ---- math helpers ------------------------------------------------------------------------

    fn precise_call(&mut self, f: PreciseFn, args: &[Value]) -> Result<Value> {
        // Constant arguments (a literal such as `log(5.0)`, or an input compiled in by specialisation):
        // the value now, from the same C function the call would reach.
        let constants: Option<Vec<f32>> = args.iter().map(|a| self.f32_constant(*a)).collect();
        if let Some(value) = constants.and_then(|c| metasl_runtime::call_math(f.symbol().name, &c))
        {
            return Ok(self.fconst(value));
        }
        let mut e = Emit::new(self.b, Width::Scalar, self.env.features);
        self.precise
            .emit(self.module, &mut e, f, args)
            .ok_or_else(|| {
                unsupported(&format!(
                    "libm function {} is not among this module's imports",
                    f.symbol().name
                ))
            })
    }

    fn fconst(&mut self, v: f32) -> Value {
        self.konst(types::F32, u64::from(v.to_bits()))
    }

    /// A constant of type `ty` with these bits (ints sign-extended), made once per block.
    fn konst(&mut self, ty: ClifType, bits: u64) -> Value {
        let block = self.b.current_block();
        let key = block.map(|b| (b, ty, bits));
        // Direct-mapped: most constants are the same few zeros and literals. A constant that misses is
        // made again and Cranelift's value numbering merges the copies; a crafted set of constants can
        // only make it miss (a hash map keyed by the shader's literals with a fixed hash could be made to
        // collide, and a keyed hash showed in compile time).
        let slot = (bits ^ (bits >> 23) ^ (bits >> 47) ^ u64::from(ty.bytes())) as usize
            % self.consts.len();
        if let Some(key) = key
            && let Some((k, v)) = self.consts[slot]
            && k == key
        {
            return v;
        }
        let v = match ty {
            types::F32 => self.b.ins().f32const(f32::from_bits(bits as u32)),
            types::F64 => self.b.ins().f64const(f64::from_bits(bits)),
            t => self.b.ins().iconst(t, bits as i64),
        };
        if let Some(key) = key {
            self.consts[slot] = Some((key, v));
        }
        v
    }

    fn fmin(&mut self, a: Value, b: Value) -> Value {
        let lt = self.b.ins().fcmp(FloatCC::LessThan, a, b);
        self.b.ins().select(lt, a, b)
    }

    fn fmax(&mut self, a: Value, b: Value) -> Value {
        let gt = self.b.ins().fcmp(FloatCC::GreaterThan, a, b);
        self.b.ins().select(gt, a, b)
    }

    fn saturate(&mut self, x: Value) -> Value {
        let (z, o) = (self.fconst(0.0), self.fconst(1.0));
        let m = self.fmax(x, z);
        self.fmin(m, o)
    }

    fn dot(&mut self, a: &[Value], b: &[Value]) -> Value {
        let mut s = self.b.ins().fmul(a[0], b[0]);
        for i in 1..a.len() {
            s = self.mul_add(a[i], b[i], s);
        }
        s
    }

    /// Whether multiply-adds are fused: fast mode on a host with FMA (and AVX, see
    /// [`Features::native_fma`]). Precise mode rounds every step,
    /// as the interpreter and the dialect's formulas do.
    fn fuses(&self) -> bool {
        self.env.options.math == MathMode::Fast
            && self.env.options.fuse_multiply_add
            && self.env.features.native_fma()
    }

    /// `a * b + c` on `f32`: one `fma` (one rounding) when [`Lower::fuses`], else a multiply and an add.
    fn mul_add(&mut self, a: Value, b: Value, c: Value) -> Value {
        if self.fuses() && self.b.func.dfg.value_type(a) == types::F32 {
            return self.b.ins().fma(a, b, c);
        }
        let m = self.b.ins().fmul(a, b);
        self.b.ins().fadd(m, c)
    }

    /// The factors of `v` when it is an `f32` product (`fmul`).
    fn product(&self, v: Value) -> Option<(Value, Value)> {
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
    fn add_or_fuse(&mut self, p: Value, q: Value, subtract: bool) -> Value {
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

    fn sqrt(&mut self, x: Value) -> Value {
        self.b.ins().sqrt(x)
    }

    /// A transcendental over all lanes of its arguments. In fast mode, lanes go four at a time through
    /// the f32x4 polynomials (which beat libm by 1.5-2x there), while a lone scalar lane calls libm: the
    /// scalar polynomials are slower than libm (crates/metasl-codegen/README.md), and libm's accuracy is
    /// within every fast-mode bound.
    fn transcendental_lanes(&mut self, f: Builtin, args: &[LaneValues]) -> Result<LaneValues> {
        let n = args[0].len();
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
            let r = match f {
                Builtin::Sin => fastmath::sin(&mut e, packed[0]),
                Builtin::Cos => fastmath::cos(&mut e, packed[0]),
                Builtin::Tan => fastmath::tan(&mut e, packed[0]),
                Builtin::Asin => fastmath::asin(&mut e, packed[0]),
                Builtin::Acos => fastmath::acos(&mut e, packed[0]),
                Builtin::Atan => fastmath::atan(&mut e, packed[0]),
                Builtin::Atan2 => fastmath::atan2(&mut e, packed[0], packed[1]),
                Builtin::Exp => fastmath::exp(&mut e, packed[0]),
                Builtin::Exp2 => fastmath::exp2(&mut e, packed[0]),
                Builtin::Log => fastmath::log(&mut e, packed[0]),
                Builtin::Log2 => fastmath::log2(&mut e, packed[0]),
                Builtin::Log10 => fastmath::log10(&mut e, packed[0]),
                Builtin::Pow => fastmath::pow(&mut e, packed[0], packed[1]),
                _ => return Err(unsupported("fast math function")),
            };
            for k in 0..chunk.len() {
                out.push(self.b.ins().extractlane(r, k as u8));
            }
        }
        Ok(out)
    }

    fn transcendental(&mut self, f: Builtin, args: &[Value]) -> Result<Value> {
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
    fn libm_lane(&mut self, f: Builtin, args: &[Value]) -> Result<Value> {
        let pf = match f {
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
            Builtin::Rsqrt => {
                let s = self.sqrt(args[0]);
                let one = self.fconst(1.0);
                return Ok(self.b.ins().fdiv(one, s));
            }
            _ => return Err(unsupported("precise math function")),
        };
        self.precise_call(pf, args)
    }

    /// Exact integer power with wrapping (dialect 5): binary exponentiation in a loop; a negative exponent
    /// gives 0, except bases 1 (1) and -1 (+-1).
    fn ipow(&mut self, base: Value, exp: Value) -> Value {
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

    // ---- builtins ----------------------------------------------------------------------------

    /// Whether evaluating `e` can change any variable (assignments, `++`/`--`, calls with `out`
    /// arguments or of user functions, which may write shader variables).
    fn writes_memory(&self, e: ExprId) -> bool {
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
    fn arg_values(&mut self, args: &[Arg]) -> Result<ArgValues> {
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

    // Lane loops index several argument vectors in step; an index reads clearer than zipped iterators.
    #[allow(clippy::needless_range_loop)]
    fn builtin(&mut self, func: Builtin, args: &[Arg], ty: &Type) -> Result<Val> {
        use Builtin::*;
        let (vals, tys, locs) = self.arg_values(args)?;
        let n = ty.component_count().unwrap_or(1) as usize;
        let lanes = |i: usize| -> LaneValues {
            let l = LaneValues::from_slice(vals[i].lanes());
            if l.len() == 1 && n > 1 {
                smallvec![l[0]; n]
            } else {
                l
            }
        };
        let all_int = tys.iter().all(|t| t.is_int_based());
        fn one(v: impl Into<LaneValues>) -> Result<Val> {
            Ok(Val::Lanes(v.into()))
        }
        match func {
            Abs | Sign | Min | Max | Clamp | Pow if all_int => {
                let ls: Vec<LaneValues> = (0..vals.len()).map(lanes).collect();
                let mut out = LaneValues::with_capacity(n);
                for i in 0..n {
                    let x = |k: usize| ls[k][i];
                    out.push(match func {
                        Abs => self.b.ins().iabs(x(0)),
                        Sign => {
                            let (p, q) = (
                                self.b.ins().icmp_imm_s(IntCC::SignedGreaterThan, x(0), 0),
                                self.b.ins().icmp_imm_s(IntCC::SignedLessThan, x(0), 0),
                            );
                            let p = self.b.ins().uextend(types::I32, p);
                            let q = self.b.ins().uextend(types::I32, q);
                            self.b.ins().isub(p, q)
                        }
                        Min => {
                            let lt = self.b.ins().icmp(IntCC::SignedLessThan, x(0), x(1));
                            self.b.ins().select(lt, x(0), x(1))
                        }
                        Max => {
                            let gt = self.b.ins().icmp(IntCC::SignedGreaterThan, x(0), x(1));
                            self.b.ins().select(gt, x(0), x(1))
                        }
                        Clamp => {
                            let gt = self.b.ins().icmp(IntCC::SignedGreaterThan, x(0), x(1));
                            let m = self.b.ins().select(gt, x(0), x(1));
                            let lt = self.b.ins().icmp(IntCC::SignedLessThan, m, x(2));
                            self.b.ins().select(lt, m, x(2))
                        }
                        _ => self.ipow(x(0), x(1)),
                    });
                }
                one(out)
            }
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
                            let s = self.b.ins().select(lt, m, z);
                            self.b.ins().select(gt, o, s)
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
                        self.b.ins().select(lt, z, o)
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
            Transpose => {
                let Type::Matrix(_, r, c) = tys[0] else {
                    return Err(unsupported("transpose"));
                };
                let (r, c) = (usize::from(r), usize::from(c));
                let x = vals[0].lanes();
                one((0..c)
                    .flat_map(|j| (0..r).map(move |i| i * c + j))
                    .map(|k| x[k])
                    .collect::<LaneValues>())
            }
            Cross => {
                let (p, q) = (vals[0].lanes().to_vec(), vals[1].lanes().to_vec());
                let mut out = Vec::new();
                for (a, b, c, d) in [(1, 2, 2, 1), (2, 0, 0, 2), (0, 1, 1, 0)] {
                    let l = self.b.ins().fmul(p[a], q[b]);
                    let r = self.b.ins().fmul(p[c], q[d]);
                    out.push(self.b.ins().fsub(l, r));
                }
                one(out)
            }
            Dot => {
                let (p, q) = (vals[0].lanes().to_vec(), vals[1].lanes().to_vec());
                if tys[0].is_int_based() {
                    let mut s = self.b.ins().iconst(types::I32, 0);
                    for i in 0..p.len() {
                        let m = self.b.ins().imul(p[i], q[i]);
                        s = self.b.ins().iadd(s, m);
                    }
                    return one(vec![s]);
                }
                one(vec![self.dot(&p, &q)])
            }
            Length => {
                let v = vals[0].lanes().to_vec();
                let d = self.dot(&v, &v);
                one(vec![self.sqrt(d)])
            }
            Distance => {
                let (p, q) = (vals[0].lanes().to_vec(), vals[1].lanes().to_vec());
                let d: Vec<Value> = p
                    .iter()
                    .zip(&q)
                    .map(|(a, b)| self.b.ins().fsub(*a, *b))
                    .collect();
                let s = self.dot(&d, &d);
                one(vec![self.sqrt(s)])
            }
            Normalize => {
                let v = vals[0].lanes().to_vec();
                let d = self.dot(&v, &v);
                let len = self.sqrt(d);
                let z = self.fconst(0.0);
                let is_zero = self.b.ins().fcmp(FloatCC::Equal, len, z);
                one(v
                    .iter()
                    .map(|x| {
                        let q = self.b.ins().fdiv(*x, len);
                        self.b.ins().select(is_zero, *x, q)
                    })
                    .collect::<LaneValues>())
            }
            Faceforward => {
                let (nn, i, ng) = (
                    vals[0].lanes().to_vec(),
                    vals[1].lanes().to_vec(),
                    vals[2].lanes().to_vec(),
                );
                let d = self.dot(&i, &ng);
                let z = self.fconst(0.0);
                let lt = self.b.ins().fcmp(FloatCC::LessThan, d, z);
                one(nn
                    .iter()
                    .map(|x| {
                        let neg = self.b.ins().fneg(*x);
                        self.b.ins().select(lt, *x, neg)
                    })
                    .collect::<LaneValues>())
            }
            Reflect => {
                let (i, nn) = (vals[0].lanes().to_vec(), vals[1].lanes().to_vec());
                let dd = self.dot(&nn, &i);
                let two = self.fconst(2.0);
                let d = self.b.ins().fmul(two, dd);
                one((0..3)
                    .map(|k| {
                        let m = self.b.ins().fmul(d, nn[k]);
                        self.b.ins().fsub(i[k], m)
                    })
                    .collect::<LaneValues>())
            }
            Refract => {
                let (i, nn, eta) = (
                    vals[0].lanes().to_vec(),
                    vals[1].lanes().to_vec(),
                    vals[2].lanes()[0],
                );
                let c = self.dot(&nn, &i);
                let o = self.fconst(1.0);
                let cc = self.b.ins().fmul(c, c);
                let omc = self.b.ins().fsub(o, cc);
                let ee = self.b.ins().fmul(eta, eta);
                let t = self.b.ins().fmul(ee, omc);
                let k = self.b.ins().fsub(o, t);
                let z = self.fconst(0.0);
                let tir = self.b.ins().fcmp(FloatCC::LessThan, k, z);
                let ec = self.b.ins().fmul(eta, c);
                let sk = self.sqrt(k);
                let s = self.b.ins().fadd(ec, sk);
                one((0..3)
                    .map(|j| {
                        let a = self.b.ins().fmul(eta, i[j]);
                        let bb = self.b.ins().fmul(s, nn[j]);
                        let r = self.b.ins().fsub(a, bb);
                        self.b.ins().select(tir, z, r)
                    })
                    .collect::<LaneValues>())
            }
            TransformToLocal => {
                let d = vals[0].lanes().to_vec();
                let mut out = Vec::new();
                for k in 1..4 {
                    let basis = vals[k].lanes().to_vec();
                    out.push(self.dot(&d, &basis));
                }
                one(out)
            }
            TransformFromLocal => {
                let (d, u, v, w) = (
                    vals[0].lanes().to_vec(),
                    vals[1].lanes().to_vec(),
                    vals[2].lanes().to_vec(),
                    vals[3].lanes().to_vec(),
                );
                one((0..3)
                    .map(|k| {
                        let a = self.b.ins().fmul(d[0], u[k]);
                        let b = self.b.ins().fmul(d[1], v[k]);
                        let c = self.b.ins().fmul(d[2], w[k]);
                        let s = self.b.ins().fadd(a, b);
                        self.b.ins().fadd(s, c)
                    })
                    .collect::<LaneValues>())
            }
            RotateBasis => {
                let (u, v, a) = (
                    vals[0].lanes().to_vec(),
                    vals[1].lanes().to_vec(),
                    vals[2].lanes()[0],
                );
                let s = self.transcendental(Sin, &[a])?;
                let c = self.transcendental(Cos, &[a])?;
                let nu: Vec<Value> = (0..3)
                    .map(|k| {
                        let p = self.b.ins().fmul(c, u[k]);
                        let q = self.b.ins().fmul(s, v[k]);
                        self.b.ins().fadd(p, q)
                    })
                    .collect();
                let nv: Vec<Value> = (0..3)
                    .map(|k| {
                        let p = self.b.ins().fmul(c, v[k]);
                        let q = self.b.ins().fmul(s, u[k]);
                        self.b.ins().fsub(p, q)
                    })
                    .collect();
                if let Some(Some(loc)) = locs.first() {
                    self.write_loc(loc, &Val::Lanes(nu.into()))?;
                }
                if let Some(Some(loc)) = locs.get(1) {
                    self.write_loc(loc, &Val::Lanes(nv.into()))?;
                }
                one(Vec::new())
            }
            Luminance => {
                if tys[0] == Type::Spectrum {
                    return self.spectrum_float(
                        "spectrum_luminance",
                        offset_of!(MslRuntimeTable, spectrum_luminance),
                        &vals[0],
                    );
                }
                // Inline (measured: 1.3 ns against 2.7 ns through the table); the runtime's formula and
                // operation order, so both engines agree bit for bit.
                let c = vals[0].lanes().to_vec();
                let (kr, kg, kb) = (
                    self.fconst(0.2126),
                    self.fconst(0.7152),
                    self.fconst(0.0722),
                );
                let r = self.b.ins().fmul(kr, c[0]);
                let g = self.b.ins().fmul(kg, c[1]);
                let b = self.b.ins().fmul(kb, c[2]);
                let rg = self.b.ins().fadd(r, g);
                one(vec![self.b.ins().fadd(rg, b)])
            }
            EvalAtWavelength => {
                let s = self.spill_f32(vals[0].lanes())?;
                let w = vals[1].lanes()[0];
                let p = self.ptr;
                let r = self.call_runtime(
                    "spectrum_eval",
                    offset_of!(MslRuntimeTable, spectrum_eval),
                    &[p, types::F32],
                    Some(types::F32),
                    &[s, w],
                );
                one(r.into_iter().collect::<LaneValues>())
            }
            MaxValue => self.spectrum_float(
                "spectrum_max_value",
                offset_of!(MslRuntimeTable, spectrum_max_value),
                &vals[0],
            ),
            MinValue => self.spectrum_float(
                "spectrum_min_value",
                offset_of!(MslRuntimeTable, spectrum_min_value),
                &vals[0],
            ),
            MaxValueWavelength => self.spectrum_float(
                "spectrum_max_value_wavelength",
                offset_of!(MslRuntimeTable, spectrum_max_value_wavelength),
                &vals[0],
            ),
            MinValueWavelength => self.spectrum_float(
                "spectrum_min_value_wavelength",
                offset_of!(MslRuntimeTable, spectrum_min_value_wavelength),
                &vals[0],
            ),
            BsdfInvalidSample => {
                // Inline: zero both arguments, return `bsdf::no_components`.
                let z = self.fconst(0.0);
                if let Some(Some(loc)) = locs.first() {
                    self.write_loc(loc, &Val::Lanes(smallvec![z; 3]))?;
                }
                if let Some(Some(loc)) = locs.get(1) {
                    self.write_loc(loc, &Val::Lanes(smallvec![z; metasl_ir::SPECTRUM_SAMPLES]))?;
                }
                one(vec![self.b.ins().iconst(
                    types::I32,
                    i64::from(metasl_ir::bsdf::NO_COMPONENTS),
                )])
            }
            BsdfCheckType => {
                // Inline (measured: 1.8 ns against 3.0 ns through the table), the runtime's formula.
                let (nn, fixed, sampled) = (
                    vals[0].lanes().to_vec(),
                    vals[1].lanes().to_vec(),
                    vals[2].lanes().to_vec(),
                );
                let allowed = vals[3].lanes()[0];
                let z = self.fconst(0.0);
                let df = self.dot(&nn, &fixed);
                let ds = self.dot(&nn, &sampled);
                let pf = self.b.ins().fcmp(FloatCC::GreaterThan, df, z);
                let ps = self.b.ins().fcmp(FloatCC::GreaterThan, ds, z);
                let same = self.b.ins().icmp(IntCC::Equal, pf, ps);
                let refl = self
                    .b
                    .ins()
                    .band_imm_s(allowed, i64::from(metasl_ir::bsdf::REFLECTION));
                let trans = self
                    .b
                    .ins()
                    .band_imm_s(allowed, i64::from(metasl_ir::bsdf::TRANSMISSION));
                one(vec![self.b.ins().select(same, refl, trans)])
            }
            BsdfComponentSum if self.small_array_len(&vals[0], &vals[1]).is_some() => {
                let (pmf, tps) = self.small_arrays(&vals[0], &vals[1]);
                let allowed = vals[2].lanes()[0];
                one(vec![self.component_sum(&pmf, &tps, allowed)])
            }
            BsdfChooseComponent if self.small_array_len(&vals[0], &vals[1]).is_some() => {
                let (pmf, tps) = self.small_arrays(&vals[0], &vals[1]);
                let (k, select, norm) =
                    self.choose_component(&pmf, &tps, vals[2].lanes()[0], vals[3].lanes()[0]);
                if let Some(Some(loc)) = locs.get(2) {
                    self.write_loc(loc, &Val::Lanes(smallvec![select]))?;
                }
                if let Some(Some(loc)) = locs.get(4) {
                    self.write_loc(loc, &Val::Lanes(smallvec![norm]))?;
                }
                one(vec![k])
            }
            BsdfComponentSum => {
                let (pmf, plen) = self.array_arg(&vals[0])?;
                let (tps, tlen) = self.array_arg(&vals[1])?;
                let len = self.b.ins().umin(plen, tlen);
                let allowed = vals[2].lanes()[0];
                let p = self.ptr;
                let r = self.call_runtime(
                    "bsdf_component_sum",
                    offset_of!(MslRuntimeTable, bsdf_component_sum),
                    &[p, p, types::I32, types::I32],
                    Some(types::F32),
                    &[pmf, tps, len, allowed],
                );
                one(r.into_iter().collect::<LaneValues>())
            }
            BsdfChooseComponent => {
                let (pmf, plen) = self.array_arg(&vals[0])?;
                let (tps, tlen) = self.array_arg(&vals[1])?;
                let len = self.b.ins().umin(plen, tlen);
                let select = self.spill_f32(vals[2].lanes())?;
                let allowed = vals[3].lanes()[0];
                let norm = self.spill_f32(vals[4].lanes())?;
                let p = self.ptr;
                let r = self.call_runtime(
                    "bsdf_choose_component",
                    offset_of!(MslRuntimeTable, bsdf_choose_component),
                    &[p, p, types::I32, p, types::I32, p],
                    Some(types::I32),
                    &[pmf, tps, len, select, allowed, norm],
                );
                let s = self.load_f32s(select, 1);
                let nv = self.load_f32s(norm, 1);
                if let Some(Some(loc)) = locs.get(2) {
                    self.write_loc(loc, &Val::Lanes(s.into()))?;
                }
                if let Some(Some(loc)) = locs.get(4) {
                    self.write_loc(loc, &Val::Lanes(nv.into()))?;
                }
                one(r.into_iter().collect::<LaneValues>())
            }
            Tex1D | Tex2D | Tex3D | TexCube => {
                let handle = vals[0].lanes()[0];
                let coords = vals[1].lanes().to_vec();
                let ctx = self.host_context();
                let out = self.stack_alloc(16, 4)?;
                let z = self.fconst(0.0);
                let p = self.ptr;
                let (name, off, dims) = match func {
                    Tex1D => ("tex1d", offset_of!(MslRuntimeTable, tex1d), 1),
                    Tex2D => ("tex2d", offset_of!(MslRuntimeTable, tex2d), 2),
                    Tex3D => ("tex3d", offset_of!(MslRuntimeTable, tex3d), 3),
                    _ => ("tex_cube", offset_of!(MslRuntimeTable, tex_cube), 3),
                };
                // Coordinates, then d/dx and d/dy of each (zero in single-point code: mip level 0).
                let mut a = vec![ctx, handle];
                a.extend(&coords[..dims]);
                a.extend(std::iter::repeat_n(z, 2 * dims));
                a.push(out);
                let mut params = vec![p, types::I32];
                params.extend(std::iter::repeat_n(types::F32, 3 * dims));
                params.push(p);
                self.call_runtime(name, off, &params, None, &a);
                one(self.load_f32s(out, 4))
            }
            Ddx | Ddy => Err(unsupported("ddx/ddy outside Expr::Derivative")),
        }
    }

    /// The instruction that defines `v` (its first result), for the rewrites that look at operands.
    fn defining(&self, v: Value) -> Option<cranelift_codegen::ir::InstructionData> {
        match self.b.func.dfg.value_def(v) {
            cranelift_codegen::ir::ValueDef::Result(inst, 0) => Some(self.b.func.dfg.insts[inst]),
            _ => None,
        }
    }

    /// The value of `v` when it is an `iconst.i32` (an `int` literal).
    fn i32_constant(&self, v: Value) -> Option<i32> {
        use cranelift_codegen::ir::{InstructionData, Opcode};
        match self.defining(v)? {
            InstructionData::UnaryImm {
                opcode: Opcode::Iconst,
                imm,
            } if self.b.func.dfg.value_type(v) == types::I32 => Some(imm.bits() as i32),
            _ => None,
        }
    }

    /// The value of `v` when it is an `f32const` (a literal, a folded input, a folded expression) or the
    /// negation of one (a literal such as `-3.0`).
    fn f32_constant(&self, v: Value) -> Option<f32> {
        use cranelift_codegen::ir::{InstructionData, Opcode};
        match self.defining(v)? {
            InstructionData::UnaryIeee32 {
                opcode: Opcode::F32const,
                imm,
            } => Some(f32::from_bits(imm.bits())),
            InstructionData::Unary {
                opcode: Opcode::Fneg,
                arg,
            } => match self.defining(arg)? {
                InstructionData::UnaryIeee32 {
                    opcode: Opcode::F32const,
                    imm,
                } => Some(-f32::from_bits(imm.bits())),
                _ => None,
            },
            _ => None,
        }
    }

    /// Float division; by a constant power of two whose reciprocal is a normal float, a multiplication
    /// by that reciprocal: the same correctly rounded quotient (both are x * 2^-k rounded once), at a
    /// fraction of the latency.
    fn fdiv(&mut self, x: Value, y: Value) -> Value {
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
    fn fmod(&mut self, x: Value, y: Value) -> Result<Value> {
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
            return Ok(self.b.ins().fcopysign(d, x));
        }
        self.precise_call(PreciseFn::Fmod, &[x, y])
    }

    fn spectrum_float(&mut self, name: &'static str, offset: usize, s: &Val) -> Result<Val> {
        let addr = self.spill_f32(s.lanes())?;
        let p = self.ptr;
        let r = self.call_runtime(name, offset, &[p], Some(types::F32), &[addr]);
        Ok(Val::Lanes(r.into_iter().collect()))
    }

    /// The common length of two sized array arguments when it is small enough for the BSDF helpers to
    /// be inlined (unrolled) instead of called through the runtime table.
    fn small_array_len(&self, a: &Val, b: &Val) -> Option<u32> {
        const MAX_INLINE_LOBES: u32 = 16;
        match (a, b) {
            (
                Val::Mem {
                    ty: Type::Array(_, Some(n)),
                    ..
                },
                Val::Mem {
                    ty: Type::Array(_, Some(k)),
                    ..
                },
            ) if (*n).min(*k) <= MAX_INLINE_LOBES => Some((*n).min(*k)),
            _ => None,
        }
    }

    /// The elements of the `pmf` and `types` arrays, up to their common length.
    fn small_arrays(&mut self, pmf: &Val, tps: &Val) -> (Vec<Value>, Vec<Value>) {
        let n = self.small_array_len(pmf, tps).unwrap_or(0);
        let (Val::Mem { addr: pa, .. }, Val::Mem { addr: ta, .. }) = (pmf, tps) else {
            return (Vec::new(), Vec::new());
        };
        let (pa, ta) = (*pa, *ta);
        let fl = MemFlagsData::trusted();
        (0..n)
            .map(|i| {
                let off = 4 * i as i32;
                (
                    self.b.ins().load(types::F32, fl, pa, off),
                    self.b.ins().load(types::I32, fl, ta, off),
                )
            })
            .unzip()
    }

    /// `bsdf_component_sum` unrolled: the runtime's running sum, in index order, one branch per
    /// element (masks are usually uniform across neighbouring points, and a predicted branch costs less
    /// than a chain of selects).
    fn component_sum(&mut self, pmf: &[Value], tps: &[Value], allowed: Value) -> Value {
        let sum = self.b.declare_var(types::F32);
        let zero = self.fconst(0.0);
        self.b.def_var(sum, zero);
        for (p, t) in pmf.iter().zip(tps) {
            let on = self.b.ins().band(*t, allowed);
            let (add, next) = (self.b.create_block(), self.b.create_block());
            self.b.ins().brif(on, add, &[], next, &[]);
            self.enter(add);
            let s = self.b.use_var(sum);
            let added = self.b.ins().fadd(s, *p);
            self.b.def_var(sum, added);
            self.b.ins().jump(next, &[]);
            self.enter(next);
        }
        self.b.use_var(sum)
    }

    /// `bsdf_choose_component` unrolled, step for step the runtime's algorithm
    /// (`metasl_runtime::bsdf::bsdf_choose_component`), with one branch per test as the runtime has:
    /// returns the index, the new `select` and `norm`.
    fn choose_component(
        &mut self,
        pmf: &[Value],
        tps: &[Value],
        select: Value,
        allowed: Value,
    ) -> (Value, Value, Value) {
        let total = self.component_sum(pmf, tps, allowed);
        let zero = self.fconst(0.0);
        let target = self.b.ins().fmul(select, total);
        let [running, chosen, before_chosen, pmf_chosen] =
            [types::F32, types::I32, types::F32, types::F32].map(|t| self.b.declare_var(t));
        let minus_one = self.b.ins().iconst(types::I32, -1);
        self.b.def_var(running, zero);
        self.b.def_var(chosen, minus_one);
        self.b.def_var(before_chosen, zero);
        self.b.def_var(pmf_chosen, zero);
        let done = self.b.create_block();
        for (i, (p, t)) in pmf.iter().zip(tps).enumerate() {
            let bits = self.b.ins().band(*t, allowed);
            let (active, pick, next) = (
                self.b.create_block(),
                self.b.create_block(),
                self.b.create_block(),
            );
            self.b.ins().brif(bits, active, &[], next, &[]);
            self.enter(active);
            let before = self.b.use_var(running);
            let added = self.b.ins().fadd(before, *p);
            self.b.def_var(running, added);
            let positive = self.b.ins().fcmp(FloatCC::GreaterThan, *p, zero);
            self.b.ins().brif(positive, pick, &[], next, &[]);
            self.enter(pick);
            let index = self.b.ins().iconst(types::I32, i as i64);
            self.b.def_var(chosen, index);
            self.b.def_var(before_chosen, before);
            self.b.def_var(pmf_chosen, *p);
            let past = self.b.ins().fcmp(FloatCC::GreaterThan, added, target);
            self.b.ins().brif(past, done, &[], next, &[]);
            self.enter(next);
        }
        self.b.ins().jump(done, &[]);
        self.enter(done);
        let (chosen, before_chosen, pmf_chosen) = (
            self.b.use_var(chosen),
            self.b.use_var(before_chosen),
            self.b.use_var(pmf_chosen),
        );
        // `!(total > 0)` (also NaN) or no positive component: -1, `select` unchanged.
        let total_ok = self.b.ins().fcmp(FloatCC::GreaterThan, total, zero);
        let has = self
            .b
            .ins()
            .icmp_imm_s(IntCC::SignedGreaterThanOrEqual, chosen, 0);
        let ok = self.b.ins().band(total_ok, has);
        let k = self.b.ins().select(ok, chosen, minus_one);
        let offset = self.b.ins().fsub(target, before_chosen);
        let rescaled = self.b.ins().fdiv(offset, pmf_chosen);
        // NaN or negative: 0; at least 1: the largest float below 1.
        let nonneg = self
            .b
            .ins()
            .fcmp(FloatCC::GreaterThanOrEqual, rescaled, zero);
        let r = self.b.ins().select(nonneg, rescaled, zero);
        let one = self.fconst(1.0);
        let below_one = self.fconst(metasl_runtime::bsdf::BELOW_ONE);
        let at_least_one = self.b.ins().fcmp(FloatCC::GreaterThanOrEqual, r, one);
        let r = self.b.ins().select(at_least_one, below_one, r);
        let new_select = self.b.ins().select(ok, r, select);
        (k, new_select, total)
    }

    /// Pointer and length of an array argument for the runtime (float and flag arrays are 4-byte lanes).
    fn array_arg(&mut self, v: &Val) -> Result<(Value, Value)> {
        Ok(match v {
            Val::Unsized { addr, len, .. } => (*addr, *len),
            Val::Mem {
                addr,
                ty: Type::Array(_, Some(n)),
            } => (*addr, self.b.ins().iconst(types::I32, i64::from(*n))),
            _ => return Err(unsupported("array argument")),
        })
    }

    // ---- derivatives -------------------------------------------------------------------------

    /// Single-point `ddx`/`ddy`: forward-mode derivative from the state differentials (the interpreter's
    /// rules: constants and loads have derivative zero; sums, products and quotients by their rules).
    fn derivative(&mut self, e: ExprId, axis: Axis) -> Result<Val> {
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

fn struct_field(m: &IrModule, ty: &Type, k: u32) -> Type {
    match ty {
        Type::Struct(id) => m.structs[id.index()].fields[k as usize].ty.clone(),
        _ => Type::Void,
    }
}

/// First lane and type of field `k` of a flat struct.
fn field_lane_range(m: &IrModule, ty: &Type, k: u32) -> (usize, Type) {
    let Type::Struct(id) = ty else {
        return (0, Type::Void);
    };
    let fields = &m.structs[id.index()].fields;
    let start = fields[..k as usize]
        .iter()
        .map(|f| lane_count(m, &f.ty))
        .sum();
    (start, fields[k as usize].ty.clone())
}

/// Element count and element type of an indexable flat type.
fn index_parts(ty: &Type) -> (usize, Type) {
    match ty {
        Type::Vector(s, n) => (usize::from(*n), Type::Scalar(*s)),
        Type::Color => (4, Type::FLOAT),
        Type::Color3 => (3, Type::FLOAT),
        Type::Matrix(s, r, c) => (usize::from(*r), Type::Vector(*s, *c)),
        Type::Array(e, Some(n)) => (*n as usize, (**e).clone()),
        _ => (1, ty.clone()),
    }
}

fn literal_index(f: &Function, e: ExprId) -> Option<i64> {
    match &f.exprs[e.index()].kind {
        Expr::Literal(Literal::Int(v)) => Some(i64::from(*v)),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lane_kind_of_inverts_reg_ty() {
        for k in [
            LaneKind::F32,
            LaneKind::F64,
            LaneKind::I32,
            LaneKind::Bool,
            LaneKind::Ptr,
        ] {
            assert_eq!(lane_kind_of(reg_ty(k)), k);
        }
    }
}
