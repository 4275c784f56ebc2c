//! Defining a module's entries: the one driver the JIT and the AOT path share.
//!
//! [`define_entries`] declares an exported entry ([`entry_symbol`], [`entry_signature`]) for each
//! requested IR function and lowers it ([`lower_entry`]); then it defines every function the
//! lowered code calls out of line ([`LowerEnv::take_called`]), and what those call in turn, as
//! local entries of the same module; last it checks each requested entry's deepest chain of calls
//! against the stack bound ([`LowerEnv::check_stack`]).
//!
//! How a function is compiled into its module is the caller's [`DefineFunction`]:
//! [`crate::jit::Jit`], which compiles each function itself and checks its relocations, or
//! [`ModuleDefiner`] over any other `cranelift_module::Module` (`cranelift-object` for AOT). Both
//! seal and finalize the builder and run [`crate::regions::assign_alias_regions`] before compiling.

use std::collections::HashSet;

use cranelift_codegen::Context;
use cranelift_codegen::ir::Signature;
use cranelift_frontend::{FunctionBuilder, FunctionBuilderContext};
use cranelift_jit::JITModule;
use cranelift_module::{FuncId, Linkage, Module};
use metasl_ir::FunctionId;

use crate::abi::{entry_signature, entry_symbol, quad_entry_symbol};
use crate::error::{CodegenError, Result};
use crate::jit::{Jit, build_function};
use crate::lower::{LowerEnv, lower_entry, lower_quad_entry};

/// Where [`define_entries`] declares and defines functions: a module of type `M`, and how a function
/// body is compiled into it.
pub trait DefineFunction<M: Module> {
    /// The module (target configuration, declarations, default signature).
    fn module(&self) -> &M;

    /// Declares a function to be defined in the module (`Linkage::Export` or `Local`). Declaring a
    /// name again gives the same id (lowered code declares the entries it calls itself).
    fn declare(&mut self, name: &str, linkage: Linkage, sig: &Signature) -> Result<FuncId>;

    /// Builds the body of `id` with `build` (which receives a builder for a function with `id`'s
    /// signature and no blocks yet, and the module), seals and finalizes the builder, runs
    /// [`crate::regions::assign_alias_regions`] on the function and compiles it into the module.
    fn define(
        &mut self,
        id: FuncId,
        build: impl FnOnce(&mut FunctionBuilder, &mut M) -> Result<()>,
    ) -> Result<()>;
}

impl DefineFunction<JITModule> for Jit {
    fn module(&self) -> &JITModule {
        Jit::module(self)
    }

    fn declare(&mut self, name: &str, linkage: Linkage, sig: &Signature) -> Result<FuncId> {
        self.declare_function(name, linkage, sig)
    }

    fn define(
        &mut self,
        id: FuncId,
        build: impl FnOnce(&mut FunctionBuilder, &mut JITModule) -> Result<()>,
    ) -> Result<()> {
        self.define_function(id, build)
    }
}

/// [`DefineFunction`] for any `cranelift_module::Module`, such as an `ObjectModule`: each function is
/// compiled by `Module::define_function`, in one compilation context reused for every function.
pub struct ModuleDefiner<'m, M: Module> {
    module: &'m mut M,
    ctx: Context,
    fbc: FunctionBuilderContext,
}

impl<'m, M: Module> ModuleDefiner<'m, M> {
    /// A definer of functions in `module`.
    pub fn new(module: &'m mut M) -> Self {
        let ctx = module.make_context();
        ModuleDefiner {
            module,
            ctx,
            fbc: FunctionBuilderContext::new(),
        }
    }
}

impl<M: Module> DefineFunction<M> for ModuleDefiner<'_, M> {
    fn module(&self) -> &M {
        self.module
    }

    fn declare(&mut self, name: &str, linkage: Linkage, sig: &Signature) -> Result<FuncId> {
        Ok(self.module.declare_function(name, linkage, sig)?)
    }

    fn define(
        &mut self,
        id: FuncId,
        build: impl FnOnce(&mut FunctionBuilder, &mut M) -> Result<()>,
    ) -> Result<()> {
        build_function(self.module, &mut self.ctx, &mut self.fbc, id, build)?;
        self.module.define_function(id, &mut self.ctx)?;
        Ok(())
    }
}

/// Defines the entries of `funcs` (exported, under [`entry_symbol`]) in `definer`'s module, then the
/// entry of every function they call out of line and of what those call (local), each once; then checks
/// the stack each requested entry's chain of calls needs ([`LowerEnv::check_stack`]). Returns the id of
/// each requested entry, in the order of `funcs`.
///
/// `defined` runs after each function is defined, requested entries first (in order), then the
/// functions called out of line in the order they were first called; it receives the definer (the JIT
/// uses it to collect [`Jit::last_disassembly`]).
///
/// A lowering error without a function name is given the name of the IR function being defined. The
/// precise-mode libm imports are `env`'s [`crate::precise::PreciseImports`], declared in the same module
/// (up front or on first use).
pub fn define_entries<M: Module, D: DefineFunction<M>>(
    definer: &mut D,
    env: &LowerEnv<'_>,
    funcs: &[FunctionId],
    mut defined: impl FnMut(&D, FunctionId),
) -> Result<Vec<FuncId>> {
    let sig = entry_signature(definer.module());
    let mut ids = Vec::with_capacity(funcs.len());
    for f in funcs {
        ids.push(definer.declare(&entry_symbol(*f), Linkage::Export, &sig)?);
    }
    let mut todo: Vec<(FunctionId, FuncId)> =
        funcs.iter().copied().zip(ids.iter().copied()).collect();
    let mut seen: HashSet<FunctionId> = funcs.iter().copied().collect();
    // The requested entries, then every function they call out of line, and what those call.
    while !todo.is_empty() {
        for (f, id) in std::mem::take(&mut todo) {
            definer
                .define(id, |b, m| lower_entry(b, m, env, f))
                .map_err(|e| name_function(e, &env.ir.function(f).name))?;
            defined(definer, f);
        }
        for f in env.take_called() {
            if seen.insert(f) {
                let id = definer.declare(&entry_symbol(f), Linkage::Local, &sig)?;
                todo.push((f, id));
            }
        }
    }
    for f in funcs {
        env.check_stack(*f)
            .map_err(|e| name_function(e, &env.ir.function(*f).name))?;
    }
    Ok(ids)
}

/// Defines the quad entries of `funcs` (exported, under [`quad_entry_symbol`]; the quad kernels of
/// [`crate::lower::lower_quad_entry`], which inline every call) and checks their stack and scratch.
/// Returns, per requested function, the entry's id and the scratch memory a call needs.
pub fn define_quad_entries<M: Module, D: DefineFunction<M>>(
    definer: &mut D,
    env: &LowerEnv<'_>,
    funcs: &[FunctionId],
    mut defined: impl FnMut(&D, FunctionId),
) -> Result<Vec<(FuncId, u64)>> {
    let sig = entry_signature(definer.module());
    let mut out = Vec::with_capacity(funcs.len());
    for f in funcs {
        let id = definer.declare(&quad_entry_symbol(*f), Linkage::Export, &sig)?;
        let name = &env.ir.function(*f).name;
        let lowered = definer.define(id, |b, m| lower_quad_entry(b, m, env, *f));
        let scratch = match lowered {
            Ok(()) => env
                .quad_scratch_bytes(*f)
                .map_err(|e| name_function(e, name))?,
            // What the four-lane lowering refuses (doubles, ...) runs one lane after the other
            // through the single-point entry (which refuses what it cannot do in turn).
            Err(CodegenError::Compile { message, .. }) if message.starts_with(QUAD_REFUSAL) => {
                let single = define_entries(definer, env, &[*f], |_, _| {})?[0];
                definer
                    .define(id, |b, m| lane_serial_quad(b, m, env, *f, single))
                    .map_err(|e| name_function(e, name))?;
                env.scratch_bytes(*f)
            }
            Err(e) => return Err(name_function(e, name)),
        };
        defined(definer, *f);
        out.push((id, scratch));
    }
    Ok(out)
}

/// How the lowering's refusals begin (`crate::lower::unsupported`).
const QUAD_REFUSAL: &str = "not supported by the JIT yet";

/// The quad entry of `f` as four calls of its single-point entry `single`, one per lane: each lane's
/// argument, instance and state blocks are copied out of the quad layout (word `w` of lane `j` at
/// `16 * w + 4 * j`), the entry called with a copy of the context pointing to them, and the argument
/// and instance blocks copied back. The lanes share the budget (spent in lane order). For what the
/// four-lane lowering refuses; it computes exactly what four single-point calls do.
fn lane_serial_quad<M: Module>(
    b: &mut FunctionBuilder,
    module: &mut M,
    env: &LowerEnv<'_>,
    f: FunctionId,
    single: FuncId,
) -> Result<()> {
    use crate::abi::{CallContext, QUAD_LANES, STATUS_OK, arg_layout, instance_layout};
    use cranelift_codegen::ir::condcodes::IntCC;
    use cranelift_codegen::ir::{InstBuilder, MemFlagsData, StackSlotData, StackSlotKind, types};
    use std::mem::{offset_of, size_of};
    let ir = env.ir;
    let func = ir.function(f);
    let args_size = arg_layout(ir, func).size;
    let instance_size = match func.kind {
        metasl_ir::FunctionKind::Method(sid) => instance_layout(ir, &ir.shaders[sid.index()]).size,
        _ => 0,
    };
    let state_size = env.state_layout.size;
    let ptr = module.target_config().pointer_type();
    let fl = MemFlagsData::trusted();
    let entry = b.create_block();
    b.append_block_params_for_function_params(entry);
    b.switch_to_block(entry);
    b.seal_block(entry);
    let quad_ctx = b.block_params(entry)[0];
    let slot = |b: &mut FunctionBuilder, bytes: u32| {
        let ss = b.create_sized_stack_slot(StackSlotData::new(
            StackSlotKind::ExplicitSlot,
            bytes.max(8).next_multiple_of(8),
            4,
        ));
        b.ins().stack_addr(ptr, ss, 0)
    };
    let ctx = slot(b, size_of::<CallContext>() as u32);
    // The context as given; its block pointers are replaced below, the rest (runtime, scratch, budget,
    // interrupt flag) serves every lane.
    for off in (0..size_of::<CallContext>()).step_by(8) {
        let v = b.ins().load(types::I64, fl, quad_ctx, off as i32);
        b.ins().store(fl, v, ctx, off as i32);
    }
    let field = |b: &mut FunctionBuilder, at: usize| b.ins().load(ptr, fl, quad_ctx, at as i32);
    // (context field, block size, copied back after the call).
    let quad_blocks = [
        (offset_of!(CallContext, args), args_size, true),
        (offset_of!(CallContext, instance), instance_size, true),
        (offset_of!(CallContext, state), state_size, false),
        (offset_of!(CallContext, state_dx), state_size, false),
        (offset_of!(CallContext, state_dy), state_size, false),
    ]
    .map(|(at, size, back)| (field(b, at), size, at, back));
    let mut blocks = Vec::new();
    for (quad, size, at, written) in quad_blocks {
        if size == 0 {
            continue;
        }
        let single_block = slot(b, size);
        b.ins().store(fl, single_block, ctx, at as i32);
        blocks.push((quad, single_block, size / 4, written));
    }
    // `for w in 0..words { to[w] = from[w] }` with the quad side at `16 * w + 4 * lane`.
    let copy = |b: &mut FunctionBuilder,
                quad: cranelift_codegen::ir::Value,
                single,
                words: u32,
                lane: u32,
                narrow: bool| {
        let (header, body, exit) = (b.create_block(), b.create_block(), b.create_block());
        b.append_block_param(header, ptr);
        let zero = b.ins().iconst(ptr, 0);
        b.ins().jump(header, &[zero.into()]);
        b.switch_to_block(header);
        let w = b.block_params(header)[0];
        let done = b
            .ins()
            .icmp_imm_s(IntCC::UnsignedGreaterThanOrEqual, w, i64::from(words));
        b.ins().brif(done, exit, &[], body, &[]);
        b.switch_to_block(body);
        b.seal_block(body);
        let q_off = b.ins().imul_imm_s(w, (4 * QUAD_LANES) as i64);
        let q_at = b.ins().iadd(quad, q_off);
        let s_off = b.ins().imul_imm_s(w, 4);
        let s_at = b.ins().iadd(single, s_off);
        let lane_at = (4 * lane) as i32;
        if narrow {
            let v = b.ins().load(types::I32, fl, q_at, lane_at);
            b.ins().store(fl, v, s_at, 0);
        } else {
            let v = b.ins().load(types::I32, fl, s_at, 0);
            b.ins().store(fl, v, q_at, lane_at);
        }
        let next = b.ins().iadd_imm_s(w, 1);
        b.ins().jump(header, &[next.into()]);
        b.seal_block(header);
        b.switch_to_block(exit);
        b.seal_block(exit);
    };
    let callee = module.declare_func_in_func(single, b.func);
    let abort = b.create_block();
    b.append_block_param(abort, types::I32);
    for lane in 0..QUAD_LANES as u32 {
        for &(quad, single_block, words, _) in &blocks {
            copy(b, quad, single_block, words, lane, true);
        }
        let call = b.ins().call(callee, &[ctx]);
        let status = b.inst_results(call)[0];
        let go = b.create_block();
        b.ins().brif(status, abort, &[status.into()], go, &[]);
        b.switch_to_block(go);
        b.seal_block(go);
        for &(quad, single_block, words, written) in &blocks {
            if written {
                copy(b, quad, single_block, words, lane, false);
            }
        }
    }
    // The budget the lanes left goes back to the caller.
    let at = offset_of!(CallContext, budget) as i32;
    let left = b.ins().load(types::I64, fl, ctx, at);
    b.ins().store(fl, left, quad_ctx, at);
    let ok = b.ins().iconst(types::I32, i64::from(STATUS_OK));
    b.ins().return_(&[ok]);
    b.switch_to_block(abort);
    b.seal_block(abort);
    let status = b.block_params(abort)[0];
    b.ins().return_(&[status]);
    Ok(())
}

/// `e`, naming `name` as the function when it is a compile error that names none.
fn name_function(e: CodegenError, name: &str) -> CodegenError {
    match e {
        CodegenError::Compile { function, message } if function.is_empty() => {
            CodegenError::Compile {
                function: name.to_string(),
                message,
            }
        }
        other => other,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lower::LowerOptions;
    use crate::precise::{PreciseFn, PreciseImports};
    use crate::{CodegenOptions, Target};
    use metasl_ir::Module as IrModule;

    const SOURCE: &str = r#"
float wave(float x, int n) {
    float s = 0.0;
    for (int i = 1; i <= n; i++) { s += sin(x * float(i)) / float(i); }
    return s + pow(2.0, x);
}

float two_waves(float x) {
    return wave(x, 3) - wave(x * 2.0, 5) * 0.5;
}

float big(float x) {
    float a[30000];
    float c[30000];
    float e[30000];
    float g[30000];
    a[1] = x;
    c[1] = a[1];
    e[1] = c[1];
    g[1] = e[1];
    return g[1];
}

float bigger(float x) {
    float b[30000];
    float d[30000];
    float f[30000];
    float h[30000];
    b[2] = big(x) + big(x * 2.0);
    d[2] = b[2];
    f[2] = d[2];
    h[2] = f[2];
    return h[2];
}

float biggest(float x) {
    float b[30000];
    float d[30000];
    float f[30000];
    float h[30000];
    b[3] = bigger(x) + bigger(x * 2.0);
    d[3] = b[3];
    f[3] = d[3];
    h[3] = f[3];
    return h[3];
}

float huge(float x) {
    float4 a[65536];
    float4 b[65536];
    a[65535] = float4(x);
    b[0] = a[65535] + float4(big(x));
    return b[0].y;
}

float huger(float x) {
    float4 c[65536];
    c[7] = float4(huge(x) + huge(x + 1.0));
    return c[7].w;
}
"#;

    fn front_end() -> IrModule {
        let mut sm = metasl_diagnostics::SourceMap::new();
        let (module, diags) = metasl_sema::pipeline::front_end(
            &mut sm,
            metasl_sema::pipeline::Source::Text(std::path::Path::new("driver.msl"), SOURCE),
            &[],
            &metasl_syntax::NoImports,
            &metasl_sema::Options::default(),
        );
        assert!(
            diags.is_empty(),
            "{}",
            metasl_diagnostics::render(&sm, &diags)
        );
        module.expect("a module without diagnostics")
    }

    /// Every call a call, so `two_waves` calls `wave`'s entry.
    fn all_calls() -> LowerOptions {
        LowerOptions {
            inline_limit: 0,
            ..LowerOptions::default()
        }
    }

    fn jit_symbols() -> Vec<(&'static str, *const u8)> {
        metasl_runtime::math_symbols()
            .iter()
            .map(|s| (s.name, s.address))
            .collect()
    }

    #[test]
    fn jit_defines_the_entry_and_what_it_calls() {
        let ir = front_end();
        let (two_waves, wave) = (
            ir.find_function("two_waves").unwrap(),
            ir.find_function("wave").unwrap(),
        );
        let target = Target::host_jit(&CodegenOptions::default()).unwrap();
        let mut jit = Jit::new(&target, &jit_symbols()).unwrap();
        let precise = PreciseImports::on_first_use(&PreciseFn::ALL);
        let env = LowerEnv::new(&ir, all_calls(), jit.features(), &precise);
        assert!(env.calls_out_of_line(wave));
        jit.keep_disassembly();
        let mut order = Vec::new();
        let ids = define_entries(&mut jit, &env, &[two_waves], |jit, f| {
            assert!(jit.last_disassembly().is_some_and(|d| !d.is_empty()));
            order.push(f);
        })
        .unwrap();
        assert_eq!(order, [two_waves, wave]);
        assert_eq!(ids.len(), 1);
        // `finalize` fails on a declared function that was not defined: `wave`'s entry was.
        let finalized = jit.finalize().unwrap();
        assert!(finalized.function_ptr(ids[0]).is_some());
    }

    #[test]
    fn object_module_gets_every_entry_once() {
        let ir = front_end();
        let target = Target::host_aot(&CodegenOptions::default()).unwrap();
        let builder = cranelift_object::ObjectBuilder::new(
            target.owned_isa(),
            "driver_test",
            cranelift_module::default_libcall_names(),
        )
        .unwrap();
        let mut module = cranelift_object::ObjectModule::new(builder);
        let precise = PreciseImports::declare(&mut module, &PreciseFn::ALL).unwrap();
        let env = LowerEnv::new(&ir, all_calls(), target.features(), &precise);
        let (two_waves, wave) = (
            ir.find_function("two_waves").unwrap(),
            ir.find_function("wave").unwrap(),
        );
        // `wave` is requested and called: defined once, exported.
        let mut count = 0;
        let ids = define_entries(
            &mut ModuleDefiner::new(&mut module),
            &env,
            &[wave, two_waves],
            |_, _| count += 1,
        )
        .unwrap();
        assert_eq!((ids.len(), count), (2, 2));
        let object = module.finish().emit().unwrap();
        for f in [wave, two_waves] {
            let name = entry_symbol(f);
            assert!(
                object.windows(name.len()).any(|w| w == name.as_bytes()),
                "{name} in the object"
            );
        }
    }

    /// Frames of small arrays (each under the scratch threshold, the frame under its stack share)
    /// stay on the stack: two of 480 KB fit the bound, a chain of three does not.
    #[test]
    fn a_chain_of_calls_over_the_stack_bound_is_an_error_naming_the_entry() {
        let ir = front_end();
        let target = Target::host_jit(&CodegenOptions::default()).unwrap();
        let precise = PreciseImports::on_first_use(&PreciseFn::ALL);
        let mut jit = Jit::new(&target, &jit_symbols()).unwrap();
        let env = LowerEnv::new(&ir, all_calls(), jit.features(), &precise);
        let bigger = ir.find_function("bigger").unwrap();
        define_entries(&mut jit, &env, &[bigger], |_, _| {}).unwrap();
        assert_eq!(
            env.scratch_bytes(bigger),
            0,
            "small arrays stay on the stack"
        );
        let mut jit = Jit::new(&target, &jit_symbols()).unwrap();
        let env = LowerEnv::new(&ir, all_calls(), jit.features(), &precise);
        let biggest = ir.find_function("biggest").unwrap();
        let err = define_entries(&mut jit, &env, &[biggest], |_, _| {}).unwrap_err();
        match err {
            CodegenError::Compile { function, message } => {
                assert_eq!(function, "biggest");
                assert!(message.contains("chain of calls"), "{message}");
            }
            other => panic!("unexpected error {other}"),
        }
    }

    /// Arrays of the scratch threshold or more live in scratch memory: a chain of out-of-line calls
    /// holding 3 MiB of them compiles, and needs the caller's area plus the deepest callee's, each
    /// frame's area after its caller's.
    #[test]
    fn large_arrays_take_scratch_memory_along_the_chain_of_calls() {
        let ir = front_end();
        let target = Target::host_jit(&CodegenOptions::default()).unwrap();
        let precise = PreciseImports::on_first_use(&PreciseFn::ALL);
        let mut jit = Jit::new(&target, &jit_symbols()).unwrap();
        let env = LowerEnv::new(&ir, all_calls(), jit.features(), &precise);
        let (huge, huger) = (
            ir.find_function("huge").unwrap(),
            ir.find_function("huger").unwrap(),
        );
        define_entries(&mut jit, &env, &[huger], |_, _| {}).unwrap();
        let array = 65536 * 16;
        // `huge`: its two arrays (and no more than a copy of one as a temporary); `big` needs none.
        let own = env.scratch_bytes(huge);
        assert!((2 * array..=3 * array).contains(&own), "{own}");
        let total = env.scratch_bytes(huger);
        assert!(
            (own + array..=own + 2 * array).contains(&total),
            "{total} {own}"
        );
    }
}
