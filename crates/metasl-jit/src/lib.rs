//! The embedding API of MetaSL: compile shaders to native code with Cranelift and call them.
//!
//! ```text
//! Engine (configuration: math mode, opt level, loop bound, specialisation)
//!   └─ compile(source, name) -> Unit          compiled code + reflection; Clone, Send + Sync
//!        ├─ call(function, &[Value])           any global function, typed arguments
//!        └─ instantiate(shader, inputs) -> Instance    inputs bound (defaults where unset)
//!             ├─ specialize()                  main() recompiled with the input values as constants
//!             └─ call_method(name, &StateBlock) / shade(&StateBlock)
//!                  outputs read back by name, or through FloatOutput handles per point
//! ```
//!
//! Inputs cannot change after instantiation (methods cannot write them, and the API has no setter), which
//! is what makes specialisation sound: a specialised instance computes bit for bit what the generic code
//! computes for it, only faster.
//!
//! Values are [`metasl_interp::Value`], the same as the reference interpreter's, so the two engines are
//! interchangeable in tests. A [`StateBlock`] holds every state variable (and its d/dx, d/dy) in the
//! layout compiled code reads; fill it once and update fields per shading point.
//!
//! Safety model: compiled code is produced only from validated IR, never traps (dialect section 10),
//! and reads and writes only the blocks this crate allocates with the sizes the layout computes. The
//! `unsafe` calls into it live in `Unit::run_entry` alone. Code memory is freed when the last [`Unit`] (or
//! [`Instance`]) referring to it is dropped.

#![allow(unsafe_code)]

mod marshal;

pub use marshal::{read_value, write_value};
pub use metasl_codegen::{MathMode, OptLevel};
pub use metasl_interp::Value;
pub use metasl_ir::{StateVar, Type};

use cranelift_jit::JITModule;
use cranelift_module::Linkage;
use metasl_codegen::layout::BlockLayout;
use metasl_codegen::lower::{
    CallContext, LowerEnv, LowerOptions, STATUS_LOOP_LIMIT, STATUS_OK, Specialization, arg_layout,
    entry_signature, entry_symbol, instance_layout, lower_entry,
};
use metasl_codegen::precise::{PreciseFn, PreciseImports};
use metasl_codegen::{CodegenError, CodegenOptions, Target, jit::Jit};
use metasl_diagnostics::{Diagnostic, SourceMap, has_errors, render};
use metasl_ir::{ConstValue, FunctionId, FunctionKind, Module, ParamMode, ShaderId, VarRole};
use metasl_runtime::{MslRuntimeTable, TextureHandle, TextureStore};
use metasl_syntax::{NoImports, SourceLoader, load_program_from_source};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

/// How an [`Engine`] compiles.
#[derive(Clone, Debug)]
pub struct EngineConfig {
    /// Precise (libm, within 2 ulp) or fast (inline polynomials) transcendentals.
    pub math: MathMode,
    /// Cranelift optimisation level.
    pub opt_level: OptLevel,
    /// The fast-compile tier: no mid-end optimisation and the single-pass register allocator.
    pub fast_compile: bool,
    /// Bound on loop iterations per call: a call that runs longer ends with [`CallError::LoopLimit`]
    /// instead of hanging the host (for untrusted shaders). `None`: no bound and no check emitted.
    pub loop_bound: Option<u64>,
    /// Folders where texture file names of input defaults are looked up.
    pub texture_search_paths: Vec<PathBuf>,
    /// Run Cranelift's IR verifier (default: in debug builds only).
    pub verifier: bool,
    /// Compile each instance's `main()` with its input values as constants when it is created
    /// ([`Instance::specialize`]; what OSL calls runtime optimisation). Shading gets faster (arithmetic
    /// on inputs folds, branches on them go away) at the price of one compile per instance; `compile`
    /// then leaves the generic `main()` to be compiled on first use.
    pub specialize: bool,
    /// A global function called from more than one place whose body (with what it inlines) exceeds
    /// this many IR expressions is compiled once and called, instead of inlined at every call
    /// (default [`metasl_codegen::lower::DEFAULT_INLINE_LIMIT`]). `usize::MAX` inlines every call; 0 calls
    /// every global function that can be called (not those with unsized array parameters), also from a
    /// single place.
    pub inline_limit: usize,
    /// In fast mode, fuse multiply-adds (`a * b + c` as written, and in `dot` and `lerp`) into one `fma`
    /// where the host has FMA: each is then the correctly rounded `a * b + c` (within 0.5 ulp of the exact
    /// value; two roundings without it). Ignored in precise mode, which rounds every step. Off by
    /// default: on this project's benchmark machine fused phong ran slower (66 against 59 ns per point).
    pub fuse_multiply_add: bool,
}

impl Default for EngineConfig {
    fn default() -> Self {
        EngineConfig {
            math: MathMode::Precise,
            opt_level: OptLevel::Speed,
            fast_compile: false,
            loop_bound: None,
            texture_search_paths: Vec::new(),
            verifier: cfg!(debug_assertions),
            specialize: false,
            inline_limit: metasl_codegen::lower::DEFAULT_INLINE_LIMIT,
            fuse_multiply_add: false,
        }
    }
}

/// Everything that can go wrong.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The source has errors; `rendered` is the diagnostic text.
    #[error("{rendered}")]
    Compile {
        /// The diagnostics.
        diagnostics: Vec<Diagnostic>,
        /// Rendered as `FILE:LINE:COL: error: ...` with snippets.
        rendered: String,
    },
    /// Code generation failed (a limitation of the back end, or an internal error).
    #[error("code generation failed: {0}")]
    Codegen(#[from] CodegenError),
    /// A call was made with the wrong name, arguments or types.
    #[error(transparent)]
    Call(#[from] CallError),
}

/// A call that could not be made or did not complete.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum CallError {
    /// No function, shader, method, input or output of that name.
    #[error("no {what} named `{name}`")]
    NotFound {
        /// What was looked for.
        what: &'static str,
        /// The name.
        name: String,
    },
    /// Arguments do not fit the parameters.
    #[error("wrong arguments for `{name}`: {why}")]
    BadArguments {
        /// The function.
        name: String,
        /// What is wrong.
        why: String,
    },
    /// The loop bound of the engine was exceeded.
    #[error("the call ran more than {0} loop iterations and was stopped")]
    LoopLimit(u64),
    /// Code generation of a function compiled on its first call failed.
    #[error("code generation failed: {0}")]
    Codegen(String),
    /// A texture named by an input could not be loaded.
    #[error("texture for input `{input}`: {message}")]
    Texture {
        /// The input.
        input: String,
        /// The loader's message (with the path).
        message: String,
    },
}

/// Compiles MetaSL.
#[derive(Clone, Debug)]
pub struct Engine {
    config: EngineConfig,
    target: Target,
}

impl Engine {
    /// An engine for the host CPU (ISA features detected with `cranelift_native`).
    pub fn new(config: EngineConfig) -> Result<Engine, Error> {
        let mut options = if config.fast_compile {
            CodegenOptions::fast_compile()
        } else {
            CodegenOptions::default()
        };
        if !config.fast_compile {
            options.opt_level = config.opt_level;
        }
        options.verifier = config.verifier;
        let target = Target::host_jit(&options)?;
        Ok(Engine { config, target })
    }

    /// The configuration.
    pub fn config(&self) -> &EngineConfig {
        &self.config
    }

    /// Compiles a program given as text (`name` appears in diagnostics); `#import` is not available
    /// (use [`Engine::compile_with_imports`]).
    pub fn compile(&self, source: &str, name: &str) -> Result<Unit, Error> {
        self.compile_with_imports(source, name, &[], &NoImports)
    }

    /// Compiles a program whose imports are read through `loader` (searched in the file's folder, then
    /// `include_dirs`).
    pub fn compile_with_imports(
        &self,
        source: &str,
        name: &str,
        include_dirs: &[PathBuf],
        loader: &dyn SourceLoader,
    ) -> Result<Unit, Error> {
        let mut sources = SourceMap::new();
        let (program, mut diags) =
            load_program_from_source(&mut sources, Path::new(name), source, include_dirs, loader);
        if !has_errors(&diags) {
            let (module, more) = metasl_sema::analyze(&program, &metasl_sema::Options::default());
            diags.extend(more);
            if let Some(m) = module {
                // `analyze` returns only modules that passed `metasl_ir::validate`.
                return self.compile_validated(m);
            }
        }
        let rendered = render(&sources, &diags);
        Err(Error::Compile {
            diagnostics: diags,
            rendered,
        })
    }

    /// Compiles a validated IR module (e.g. from [`metasl_sema::analyze`]).
    pub fn compile_module(&self, module: Module) -> Result<Unit, Error> {
        if let Err(e) = metasl_ir::validate(&module) {
            return Err(CodegenError::Compile {
                function: String::new(),
                message: format!("invalid IR: {e}"),
            }
            .into());
        }
        self.compile_validated(module)
    }

    /// [`Engine::compile_module`] for a module known to be valid (validation is a tenth of a small
    /// shader's compile time, and `metasl_sema::analyze` has just done it).
    fn compile_validated(&self, module: Module) -> Result<Unit, Error> {
        // Eagerly: each shader's `main()` and the input defaults that are not constants (what
        // instantiating and shading need). Other methods and global functions are compiled on their first
        // call, so helpers are not compiled twice (on their own and inlined into `main`); constant
        // initialisers are only ever inlined, and constant defaults are written from their folded values.
        let mut eager = Vec::new();
        for (i, f) in module.functions.iter().enumerate() {
            if matches!(f.kind, FunctionKind::Method(_))
                && f.name == "main"
                && f.params.is_empty()
                && !self.config.specialize
            {
                eager.push(FunctionId(i as u32));
            }
        }
        for sh in &module.shaders {
            for v in &sh.vars {
                if let (Some(init), None) = (v.default, &v.default_value) {
                    eager.push(init);
                }
            }
        }
        let (code, compiled) = build_entries(&self.target, &self.config, &module, &eager)?;
        let entries: Vec<AtomicUsize> = (0..module.functions.len())
            .map(|_| AtomicUsize::new(0))
            .collect();
        for (f, addr) in compiled {
            entries[f.index()].store(addr, Ordering::Release);
        }
        Ok(Unit {
            inner: Arc::new(UnitInner {
                arg_layouts: module
                    .functions
                    .iter()
                    .map(|f| arg_layout(&module, f))
                    .collect(),
                instance_layouts: module
                    .shaders
                    .iter()
                    .map(|sh| instance_layout(&module, sh))
                    .collect(),
                module,
                entries,
                code: Mutex::new(vec![code]),
                engine: self.clone(),
            }),
        })
    }
}

/// Compiles entries for `funcs` into one new JIT module; returns it with each function's address.
fn build_entries(
    target: &Target,
    config: &EngineConfig,
    module: &Module,
    funcs: &[FunctionId],
) -> Result<(JITModule, Vec<(FunctionId, usize)>), CodegenError> {
    build_entries_with(target, config, module, funcs, None, None)
}

/// [`build_entries`], with input values compiled in for `spec`, and appending each function's optimised
/// CLIF and machine code to `listing` when given.
fn build_entries_with(
    target: &Target,
    config: &EngineConfig,
    module: &Module,
    funcs: &[FunctionId],
    spec: Option<Specialization<'_>>,
    mut listing: Option<&mut String>,
) -> Result<(JITModule, Vec<(FunctionId, usize)>), CodegenError> {
    let symbols: Vec<(&str, *const u8)> = metasl_runtime::math_symbols()
        .iter()
        .map(|s| (s.name, s.address))
        .collect();
    let mut jit = Jit::new(target, &symbols)?;
    let precise = PreciseImports::on_first_use(&PreciseFn::ALL);
    let sig = entry_signature(jit.module());
    let mut ids = Vec::with_capacity(funcs.len());
    for f in funcs {
        ids.push(jit.declare_function(&entry_symbol(*f), Linkage::Export, &sig)?);
    }
    let options = LowerOptions {
        math: config.math,
        loop_bound: config.loop_bound.is_some(),
        inline_limit: config.inline_limit,
        fuse_multiply_add: config.fuse_multiply_add,
    };
    let mut env = LowerEnv::new(module, options, jit.features(), &precise);
    if let Some(spec) = spec {
        env = env.specialized(spec);
    }
    if listing.is_some() {
        jit.keep_disassembly();
    }
    let mut todo: Vec<(FunctionId, cranelift_module::FuncId)> =
        funcs.iter().copied().zip(ids.iter().copied()).collect();
    let mut defined: std::collections::HashSet<FunctionId> = funcs.iter().copied().collect();
    // The requested entries, then every function they call out of line, and what those call.
    while !todo.is_empty() {
        for (f, id) in std::mem::take(&mut todo) {
            jit.define_function(id, |b, m| lower_entry(b, m, &env, f))
                .map_err(|e| name_function(e, &module.function(f).name))?;
            if let (Some(out), Some(text)) = (listing.as_deref_mut(), jit.last_disassembly()) {
                out.push_str(&format!("; {}\n{text}\n", module.function(f).name));
            }
        }
        for f in env.take_called() {
            if defined.insert(f) {
                let id = jit.declare_function(&entry_symbol(f), Linkage::Local, &sig)?;
                todo.push((f, id));
            }
        }
    }
    for f in funcs {
        env.check_stack(*f)
            .map_err(|e| name_function(e, &module.function(*f).name))?;
    }
    let finalized = jit.finalize()?;
    let addrs = funcs
        .iter()
        .zip(&ids)
        .map(|(f, id)| (*f, finalized.function_ptr(*id).map_or(0, |p| p as usize)))
        .collect();
    Ok((finalized.into_module(), addrs))
}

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

/// The error for an entry's non-zero status (out of line: the per-point path only tests for zero).
#[cold]
#[inline(never)]
fn status_error(status: u32, budget: u64) -> CallError {
    match status {
        STATUS_LOOP_LIMIT => CallError::LoopLimit(budget),
        other => CallError::BadArguments {
            name: String::new(),
            why: format!("unexpected status {other}"),
        },
    }
}

struct UnitInner {
    module: Module,
    /// Argument-block layout of each function, and instance-block layout of each shader (computed once).
    arg_layouts: Vec<BlockLayout>,
    instance_layouts: Vec<BlockLayout>,
    /// Entry address of each IR function, 0 until compiled (integers, so the unit is `Send + Sync`).
    entries: Vec<AtomicUsize>,
    /// The code memory of every module compiled for this unit (the first eagerly, more as global
    /// functions are first called), freed on drop. The lock also serialises those lazy compiles.
    code: Mutex<Vec<JITModule>>,
    /// The engine that compiled the unit (target and configuration, for lazy compiles).
    engine: Engine,
}

impl Drop for UnitInner {
    fn drop(&mut self) {
        let modules = match self.code.get_mut() {
            Ok(m) => std::mem::take(m),
            Err(poisoned) => std::mem::take(poisoned.into_inner()),
        };
        for module in modules {
            // SAFETY: this is the last owner of the unit: every `Unit` and `Instance` holds an `Arc` to it,
            // so no entry address can be called any more.
            unsafe { module.free_memory() };
        }
    }
}

/// A compiled program: callable code plus its reflection.
#[derive(Clone)]
pub struct Unit {
    inner: Arc<UnitInner>,
}

/// 8-byte aligned scratch memory for a block.
#[derive(Clone, Debug)]
struct Buffer(Vec<u64>);

impl Buffer {
    fn new(size: u32) -> Buffer {
        Buffer(vec![0u64; (size as usize).div_ceil(8).max(2)])
    }
    #[inline]
    fn bytes(&self) -> &[u8] {
        bytemuck::cast_slice(&self.0)
    }
    #[inline]
    fn bytes_mut(&mut self) -> &mut [u8] {
        bytemuck::cast_slice_mut(&mut self.0)
    }
    #[inline]
    fn ptr(&mut self) -> *mut u8 {
        self.0.as_mut_ptr().cast()
    }
}

/// Every state variable with its d/dx and d/dy, laid out as compiled code reads them.
#[derive(Clone, Debug)]
pub struct StateBlock {
    module_state: BlockLayout,
    values: Buffer,
    dx: Buffer,
    dy: Buffer,
}

impl StateBlock {
    /// A block holding the reference interpreter's default state (an eye ray hitting z = 0, normal +z).
    pub fn new() -> StateBlock {
        static DEFAULT: std::sync::OnceLock<StateBlock> = std::sync::OnceLock::new();
        DEFAULT
            .get_or_init(|| StateBlock::from_state(&metasl_interp::State::default()))
            .clone()
    }

    /// The same values as an interpreter state.
    pub fn from_state(state: &metasl_interp::State) -> StateBlock {
        let m = Module::default();
        let layout = BlockLayout::state(&m);
        let mut s = StateBlock {
            values: Buffer::new(layout.size),
            dx: Buffer::new(layout.size),
            dy: Buffer::new(layout.size),
            module_state: layout,
        };
        for &v in StateVar::ALL {
            s.set(v, state.get(v));
            s.set_dx(v, state.dx(v));
            s.set_dy(v, state.dy(v));
        }
        s
    }

    fn write(layout: &BlockLayout, buf: &mut Buffer, v: StateVar, value: &Value) {
        let m = Module::default();
        write_value(
            &m,
            buf.bytes_mut(),
            layout.offsets[v.index()] as usize,
            &v.ty(),
            value,
        );
    }

    /// Sets a state variable (a `Value` of its type; `String` variables are not visible to compiled code).
    pub fn set(&mut self, v: StateVar, value: &Value) {
        Self::write(&self.module_state, &mut self.values, v, value);
    }

    /// Sets d/dx of a state variable.
    pub fn set_dx(&mut self, v: StateVar, value: &Value) {
        Self::write(&self.module_state, &mut self.dx, v, value);
    }

    /// Sets d/dy of a state variable.
    pub fn set_dy(&mut self, v: StateVar, value: &Value) {
        Self::write(&self.module_state, &mut self.dy, v, value);
    }

    /// Sets a `float3` state variable without building a `Value` (the per-point fast path).
    #[inline]
    pub fn set_float3(&mut self, v: StateVar, x: [f32; 3]) {
        let off = self.module_state.offsets[v.index()] as usize;
        self.values.bytes_mut()[off..off + 12].copy_from_slice(bytemuck::bytes_of(&x));
    }

    /// Sets a `float` state variable.
    #[inline]
    pub fn set_float(&mut self, v: StateVar, x: f32) {
        let off = self.module_state.offsets[v.index()] as usize;
        self.values.bytes_mut()[off..off + 4].copy_from_slice(&x.to_le_bytes());
    }

    /// Sets texture coordinate `space` (`state::texture_coordinate[space]`, a `float4`).
    #[inline]
    pub fn set_texture_coordinate(&mut self, space: usize, uv: [f32; 4]) {
        let off = self.module_state.offsets[StateVar::TextureCoordinate.index()] as usize
            + 16 * space.min(3);
        self.values.bytes_mut()[off..off + 16].copy_from_slice(bytemuck::bytes_of(&uv));
    }

    /// Reads a state variable back.
    pub fn get(&self, v: StateVar) -> Value {
        let m = Module::default();
        read_value(
            &m,
            self.values.bytes(),
            self.module_state.offsets[v.index()] as usize,
            &v.ty(),
        )
    }
}

impl Default for StateBlock {
    fn default() -> Self {
        StateBlock::new()
    }
}

/// A parameter of a function, as reflection shows it.
#[derive(Clone, Debug, PartialEq)]
pub struct ParamInfo {
    /// Name.
    pub name: String,
    /// Type in MetaSL spelling.
    pub ty: String,
    /// `in`, `out` or `inout`.
    pub mode: &'static str,
}

/// A global function of a unit.
#[derive(Clone, Debug, PartialEq)]
pub struct FunctionInfo {
    /// Name.
    pub name: String,
    /// Parameters.
    pub params: Vec<ParamInfo>,
    /// Result type.
    pub ret: String,
}

/// A shader input, output or member.
#[derive(Clone, Debug, PartialEq)]
pub struct VarInfo {
    /// Name.
    pub name: String,
    /// Type in MetaSL spelling.
    pub ty: String,
    /// The default, when it is a constant.
    pub default: Option<ConstValue>,
    /// Annotations with their constant arguments.
    pub annotations: Vec<metasl_ir::Annotation>,
}

/// A shader, BSDF or technique.
#[derive(Clone, Debug, PartialEq)]
pub struct ShaderInfo {
    /// Name.
    pub name: String,
    /// `shader`, `bsdf` or `technique`.
    pub kind: &'static str,
    /// Inputs in declaration order.
    pub inputs: Vec<VarInfo>,
    /// Outputs.
    pub outputs: Vec<VarInfo>,
    /// Members.
    pub members: Vec<VarInfo>,
    /// Method signatures.
    pub methods: Vec<FunctionInfo>,
    /// Shader-level annotations.
    pub annotations: Vec<metasl_ir::Annotation>,
}

fn function_info(m: &Module, f: &metasl_ir::Function) -> FunctionInfo {
    FunctionInfo {
        name: f.name.clone(),
        params: f
            .params
            .iter()
            .map(|p| ParamInfo {
                name: p.name.clone(),
                ty: m.type_name(&p.ty),
                mode: p.mode.name(),
            })
            .collect(),
        ret: m.type_name(&f.ret),
    }
}

impl Unit {
    /// The IR the unit was compiled from.
    pub fn module(&self) -> &Module {
        &self.inner.module
    }

    /// Global functions with their signatures.
    pub fn functions(&self) -> Vec<FunctionInfo> {
        let m = &self.inner.module;
        m.functions
            .iter()
            .filter(|f| f.kind == FunctionKind::Global)
            .map(|f| function_info(m, f))
            .collect()
    }

    /// Shaders with their inputs (types, defaults, annotations), outputs and methods.
    pub fn shaders(&self) -> Vec<ShaderInfo> {
        let m = &self.inner.module;
        m.shaders
            .iter()
            .map(|s| {
                let vars = |role: VarRole| -> Vec<VarInfo> {
                    s.vars
                        .iter()
                        .filter(|v| v.role == role)
                        .map(|v| VarInfo {
                            name: v.name.clone(),
                            ty: m.type_name(&v.ty),
                            default: v.default_value.clone(),
                            annotations: v.annotations.clone(),
                        })
                        .collect()
                };
                ShaderInfo {
                    name: s.name.clone(),
                    kind: match s.kind {
                        metasl_ir::ShaderKind::Shader => "shader",
                        metasl_ir::ShaderKind::Bsdf => "bsdf",
                        metasl_ir::ShaderKind::Technique => "technique",
                    },
                    inputs: vars(VarRole::Input),
                    outputs: vars(VarRole::Output),
                    members: vars(VarRole::Member),
                    methods: s
                        .methods
                        .iter()
                        .map(|id| function_info(m, m.function(*id)))
                        .collect(),
                    annotations: s.annotations.clone(),
                }
            })
            .collect()
    }

    /// The configuration of the engine that compiled this unit.
    pub fn engine_config(&self) -> &EngineConfig {
        &self.inner.engine.config
    }

    /// The entry address of `func`, compiling it now if it was not compiled eagerly and not called before.
    #[inline]
    fn entry(&self, func: FunctionId) -> Result<usize, CallError> {
        let addr = self.inner.entries[func.index()].load(Ordering::Acquire);
        if addr != 0 {
            return Ok(addr);
        }
        self.compile_entry(func)
    }

    /// [`Unit::entry`] for a function not compiled yet.
    #[cold]
    #[inline(never)]
    fn compile_entry(&self, func: FunctionId) -> Result<usize, CallError> {
        let inner = &self.inner;
        let f = inner.module.function(func);
        if f.kind == FunctionKind::Init {
            return Err(CallError::NotFound {
                what: "compiled entry (constant initialisers are inlined)",
                name: f.name.clone(),
            });
        }
        let mut code = inner
            .code
            .lock()
            .map_err(|_| CallError::Codegen("a lazy compile panicked".into()))?;
        // Another thread may have compiled it while this one waited for the lock.
        let addr = inner.entries[func.index()].load(Ordering::Acquire);
        if addr != 0 {
            return Ok(addr);
        }
        let (module, compiled) = build_entries(
            &inner.engine.target,
            &inner.engine.config,
            &inner.module,
            &[func],
        )
        .map_err(|e| CallError::Codegen(e.to_string()))?;
        code.push(module);
        for (f, a) in compiled {
            inner.entries[f.index()].store(a, Ordering::Release);
        }
        Ok(inner.entries[func.index()].load(Ordering::Acquire))
    }

    /// The optimised Cranelift IR and the machine code of the entry of the global function or method
    /// named `name` (`Shader::method` for a method), as this unit's engine compiles it; for reading what
    /// the compiler made of a shader (`metaslc emit-asm`). The listing is compiled afresh and discarded.
    pub fn disassemble(&self, name: &str) -> Result<String, CallError> {
        let m = &self.inner.module;
        let func = match name.split_once("::") {
            Some((shader, method)) => m.shaders.iter().find(|s| s.name == shader).and_then(|s| {
                s.methods
                    .iter()
                    .copied()
                    .find(|id| m.function(*id).name == method)
            }),
            None => m
                .functions
                .iter()
                .position(|f| f.kind == FunctionKind::Global && f.name == name)
                .map(|i| FunctionId(i as u32)),
        };
        let Some(func) = func else {
            return Err(CallError::NotFound {
                what: "function or method",
                name: name.into(),
            });
        };
        let mut listing = String::new();
        let (code, _) = build_entries_with(
            &self.inner.engine.target,
            &self.inner.engine.config,
            m,
            &[func],
            None,
            Some(&mut listing),
        )
        .map_err(|e| CallError::Codegen(e.to_string()))?;
        // SAFETY: no pointer into `code` was handed out: its entry addresses were dropped above.
        unsafe { code.free_memory() };
        Ok(listing)
    }

    /// Compiles every global function and method now instead of on its first call (to see
    /// code-generation errors early, or to keep compile time off the first call).
    pub fn compile_all(&self) -> Result<(), CallError> {
        for (i, f) in self.inner.module.functions.iter().enumerate() {
            if f.kind != FunctionKind::Init {
                self.entry(FunctionId(i as u32))?;
            }
        }
        Ok(())
    }

    /// Runs the entry of `func` with the given blocks.
    #[inline]
    fn run(
        &self,
        func: FunctionId,
        args: &mut Buffer,
        instance: Option<&mut Buffer>,
        state: &StateBlock,
        table: &MslRuntimeTable,
    ) -> Result<(), CallError> {
        let entry = self.entry(func)?;
        self.run_entry(entry, args, instance, state, table)
    }

    /// Runs compiled entry `entry` (an address from this unit's engine) with the given blocks.
    #[inline]
    fn run_entry(
        &self,
        entry: usize,
        args: &mut Buffer,
        instance: Option<&mut Buffer>,
        state: &StateBlock,
        table: &MslRuntimeTable,
    ) -> Result<(), CallError> {
        let instance_ptr = instance.map_or(std::ptr::null_mut(), |b| b.ptr());
        let budget = self.inner.engine.config.loop_bound.unwrap_or(u64::MAX);
        let mut ctx = CallContext {
            runtime: table,
            state: state.values.0.as_ptr().cast(),
            state_dx: state.dx.0.as_ptr().cast(),
            state_dy: state.dy.0.as_ptr().cast(),
            instance: instance_ptr,
            args: args.ptr(),
            loop_budget: budget,
        };
        // SAFETY: `entry` is the finalized address of an entry with signature `extern "C" fn(*mut
        // CallContext) -> u32` (declared with `entry_signature`, the host's default calling convention); its
        // code is alive while `self.inner` is (or, for a specialised `main`, while the calling instance). The context points to blocks of the sizes the layout of this
        // module computes (argument block via `arg_layout`, instance block via `instance_layout`, state blocks
        // via `BlockLayout::state`), which is all compiled code accesses besides its own stack and the
        // runtime table, a valid `MslRuntimeTable` whose host context outlives the call.
        let status = unsafe {
            let f: extern "C" fn(*mut CallContext) -> u32 = std::mem::transmute(entry);
            f(&mut ctx)
        };
        if status == STATUS_OK {
            Ok(())
        } else {
            Err(status_error(status, budget))
        }
    }

    fn arg_block(
        &self,
        func: FunctionId,
        args: &[Value],
    ) -> Result<(Buffer, Vec<Buffer>), CallError> {
        let m = &self.inner.module;
        let f = m.function(func);
        if args.len() != f.params.len() {
            return Err(CallError::BadArguments {
                name: f.name.clone(),
                why: format!(
                    "{} arguments given, {} expected",
                    args.len(),
                    f.params.len()
                ),
            });
        }
        let layout = &self.inner.arg_layouts[func.index()];
        let mut block = Buffer::new(layout.size);
        let mut arrays = Vec::new();
        for (i, (p, a)) in f.params.iter().zip(args).enumerate() {
            let ok = match (&p.ty, a) {
                (Type::Array(elem, None), Value::Array(items)) => {
                    items.iter().all(|x| x.has_type(elem, m))
                }
                (t, v) if p.mode == ParamMode::Out => {
                    v.has_type(t, m) || matches!(v, Value::Struct(x) if x.is_empty())
                }
                (t, v) => v.has_type(t, m),
            };
            if !ok {
                return Err(CallError::BadArguments {
                    name: f.name.clone(),
                    why: format!(
                        "argument {} (`{}`) must be a `{}`",
                        i + 1,
                        p.name,
                        m.type_name(&p.ty)
                    ),
                });
            }
            let off = layout.offsets[i] as usize;
            if let (Type::Array(elem, None), Value::Array(items)) = (&p.ty, a) {
                let arr_ty = Type::array((**elem).clone(), Some(items.len().max(1) as u32));
                let mut data = Buffer::new(marshal::byte_size(m, &arr_ty) as u32);
                write_value(m, data.bytes_mut(), 0, &arr_ty, a);
                let ptr = data.ptr() as usize as u64;
                block.bytes_mut()[off..off + 8].copy_from_slice(&ptr.to_le_bytes());
                block.bytes_mut()[off + 8..off + 12]
                    .copy_from_slice(&(items.len() as u32).to_le_bytes());
                arrays.push(data);
            } else {
                write_value(m, block.bytes_mut(), off, &p.ty, a);
            }
        }
        Ok((block, arrays))
    }

    fn find_global(&self, name: &str, args: &[Value]) -> Result<FunctionId, CallError> {
        let m = &self.inner.module;
        let candidates: Vec<usize> = m
            .functions
            .iter()
            .enumerate()
            .filter(|(_, f)| f.kind == FunctionKind::Global && f.name == name)
            .map(|(i, _)| i)
            .collect();
        if candidates.is_empty() {
            return Err(CallError::NotFound {
                what: "function",
                name: name.to_string(),
            });
        }
        // With overloads, the one whose parameter types the arguments have.
        let fits = candidates.iter().copied().find(|&i| {
            let f = &m.functions[i];
            f.params.len() == args.len()
                && f.params
                    .iter()
                    .zip(args)
                    .all(|(p, a)| p.mode == ParamMode::Out || a.has_type(&p.ty, m))
        });
        Ok(FunctionId(fits.unwrap_or(candidates[0]) as u32))
    }

    /// Calls a global function: returns its result and the final values of its `out`/`inout` parameters.
    pub fn call(&self, name: &str, args: &[Value]) -> Result<(Value, Vec<Value>), CallError> {
        let func = self.find_global(name, args)?;
        self.call_id(func, args, &StateBlock::new())
    }

    /// Calls any IR function by id (global functions and constant initialisers), with a state.
    pub fn call_id(
        &self,
        func: FunctionId,
        args: &[Value],
        state: &StateBlock,
    ) -> Result<(Value, Vec<Value>), CallError> {
        let m = &self.inner.module;
        let Some(f) = m.functions.get(func.index()) else {
            return Err(CallError::NotFound {
                what: "function id",
                name: func.0.to_string(),
            });
        };
        if let FunctionKind::Method(_) = f.kind {
            return Err(CallError::BadArguments {
                name: f.name.clone(),
                why: "a method needs an instance".into(),
            });
        }
        let (mut block, _arrays) = self.arg_block(func, args)?;
        let store = TextureStore::new();
        let table = MslRuntimeTable::builtin(&store);
        self.run(func, &mut block, None, state, &table)?;
        Ok(read_results(
            m,
            f,
            &self.inner.arg_layouts[func.index()],
            &block,
        ))
    }

    /// Creates an instance of a shader with inputs bound by name (defaults where unset). Texture inputs
    /// take a file name (`Value::String`) or a texture already in the instance's store; defaults naming a
    /// file are loaded now, so a file that cannot be read is reported here, with its path.
    pub fn instantiate(
        &self,
        shader: &str,
        inputs: &[(&str, Value)],
    ) -> Result<Instance, CallError> {
        let m = &self.inner.module;
        let sid = m.find_shader(shader).ok_or_else(|| CallError::NotFound {
            what: "shader",
            name: shader.to_string(),
        })?;
        let s = &m.shaders[sid.index()];
        let layout = &self.inner.instance_layouts[sid.index()];
        let mut block = Buffer::new(layout.size);
        let mut store = TextureStore::with_search_paths(
            self.inner
                .engine
                .config
                .texture_search_paths
                .iter()
                .cloned(),
        );
        for (name, _) in inputs {
            if !s
                .vars
                .iter()
                .any(|v| v.name == *name && v.role == VarRole::Input)
            {
                return Err(CallError::NotFound {
                    what: "input",
                    name: name.to_string(),
                });
            }
        }
        for (i, var) in s.vars.iter().enumerate() {
            let given = inputs
                .iter()
                .find(|(n, _)| *n == var.name)
                .map(|(_, v)| v.clone());
            let value = match (&var.ty, given) {
                (Type::Texture(kind), Some(Value::String(file))) => {
                    Value::Texture(load_texture(&mut store, &var.name, &file, *kind)?)
                }
                (Type::Texture(_), Some(v @ Value::Texture(_))) => v,
                (t, Some(v)) => {
                    if !v.has_type(t, m) {
                        return Err(CallError::BadArguments {
                            name: var.name.clone(),
                            why: format!("input `{}` must be a `{}`", var.name, m.type_name(t)),
                        });
                    }
                    v
                }
                (Type::Texture(kind), None) => match &var.default_value {
                    Some(ConstValue::String(file)) if !file.is_empty() => {
                        Value::Texture(load_texture(&mut store, &var.name, file, *kind)?)
                    }
                    _ => Value::Texture(TextureHandle::UNBOUND),
                },
                (_, None) => match (&var.default_value, var.default) {
                    (Some(cv), _) => const_value(m, cv, &var.ty),
                    (None, Some(init)) => self.call_id(init, &[], &StateBlock::new())?.0,
                    (None, None) => Value::zero(&var.ty, m),
                },
            };
            write_value(
                m,
                block.bytes_mut(),
                layout.offsets[i] as usize,
                &var.ty,
                &value,
            );
        }
        let from_state = state_defaults(m, s, layout, inputs, &block);
        let store = Arc::new(store);
        let table = SharedTable(MslRuntimeTable::builtin(&store));
        let main = s.methods.iter().copied().find(|id| {
            let f = m.function(*id);
            f.name == "main" && f.params.is_empty()
        });
        let scratch = Buffer::new(main.map_or(16, |id| self.inner.arg_layouts[id.index()].size));
        let mut instance = Instance {
            unit: self.clone(),
            shader: sid,
            block,
            store,
            table,
            from_state,
            main,
            scratch,
            specialized: None,
            shade_entry: 0,
        };
        if self.inner.engine.config.specialize && main.is_some() {
            instance.specialize()?;
        }
        Ok(instance)
    }
}

/// A folded constant as a value of type `ty`.
fn const_value(m: &Module, cv: &ConstValue, ty: &Type) -> Value {
    let scalar = |c: &ConstValue| -> Value {
        match c {
            ConstValue::Bool(b) => Value::Bool(*b),
            ConstValue::Int(i) => Value::Int(*i),
            ConstValue::Float(f) => Value::Float(*f),
            ConstValue::Double(d) => Value::Double(*d),
            ConstValue::String(s) => Value::String(s.clone()),
            ConstValue::Composite(..) => Value::Struct(Vec::new()),
        }
    };
    match (cv, ty) {
        (ConstValue::Int(i), Type::BsdfComponents) => Value::BsdfComponents(*i as u32),
        (ConstValue::Composite(_, lanes), _) => {
            let scalar_kind = ty.scalar().unwrap_or(metasl_ir::Scalar::Float);
            match scalar_kind {
                metasl_ir::Scalar::Bool => Value::Bools(
                    lanes
                        .iter()
                        .map(|l| matches!(l, ConstValue::Bool(true)))
                        .collect(),
                ),
                metasl_ir::Scalar::Int => Value::Ints(
                    lanes
                        .iter()
                        .map(|l| if let ConstValue::Int(i) = l { *i } else { 0 })
                        .collect(),
                ),
                metasl_ir::Scalar::Double => Value::Doubles(
                    lanes
                        .iter()
                        .map(|l| {
                            if let ConstValue::Double(d) = l {
                                *d
                            } else {
                                0.0
                            }
                        })
                        .collect(),
                ),
                _ => Value::Floats(
                    lanes
                        .iter()
                        .map(|l| {
                            if let ConstValue::Float(f) = l {
                                *f
                            } else {
                                0.0
                            }
                        })
                        .collect(),
                ),
            }
        }
        (c, t) if t.is_scalar() || matches!(t, Type::Enum(_)) => scalar(c),
        _ => Value::zero(ty, m),
    }
}

fn load_texture(
    store: &mut TextureStore,
    input: &str,
    file: &str,
    kind: metasl_ir::TextureKind,
) -> Result<TextureHandle, CallError> {
    let kind = match kind {
        metasl_ir::TextureKind::Tex1D => metasl_runtime::TextureKind::Tex1D,
        metasl_ir::TextureKind::Tex2D => metasl_runtime::TextureKind::Tex2D,
        metasl_ir::TextureKind::Tex3D => metasl_runtime::TextureKind::Tex3D,
        metasl_ir::TextureKind::Cube => metasl_runtime::TextureKind::Cube,
    };
    store
        .load(file, kind, &Default::default())
        .map_err(|e| CallError::Texture {
            input: input.to_string(),
            message: e.to_string(),
        })
}

fn read_results(
    m: &Module,
    f: &metasl_ir::Function,
    layout: &BlockLayout,
    block: &Buffer,
) -> (Value, Vec<Value>) {
    let ret = read_value(
        m,
        block.bytes(),
        layout.offsets[f.params.len()] as usize,
        &f.ret,
    );
    let outs = f
        .params
        .iter()
        .enumerate()
        .filter(|(_, p)| p.mode != ParamMode::In)
        .map(|(i, p)| read_value(m, block.bytes(), layout.offsets[i] as usize, &p.ty))
        .collect();
    (ret, outs)
}

/// A runtime table whose host context is an instance's `Arc<TextureStore>`.
#[derive(Clone, Copy)]
struct SharedTable(MslRuntimeTable);

// SAFETY: the table holds function pointers (thread-safe) and a host context pointing to a `TextureStore`
// owned by the same `Instance` through an `Arc`; the store is never mutated after instantiation and
// `TextureStore` is `Sync`, so moving or sharing the table across threads only shares read-only data.
unsafe impl Send for SharedTable {}
// SAFETY: as above: every access through the table is a read of immutable data.
unsafe impl Sync for SharedTable {}

/// Where an instance keeps the float lanes of one shader variable ([`Instance::float_output`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FloatOutput {
    /// The unit's identity (the address of its shared part), so a handle of another unit is refused.
    unit: usize,
    shader: ShaderId,
    offset: usize,
    lanes: usize,
}

impl FloatOutput {
    /// The number of float lanes (4 for a `Color`).
    pub fn lanes(&self) -> usize {
        self.lanes
    }
}

/// A shader with its inputs bound: call its methods per shading point, read its outputs.
///
/// An instance is `Send`; share one across threads by cloning it (each clone has its own variables,
/// while code and textures are shared).
#[derive(Clone)]
pub struct Instance {
    unit: Unit,
    shader: ShaderId,
    block: Buffer,
    /// The instance's textures; `table`'s host context points into this allocation.
    store: Arc<TextureStore>,
    /// The runtime table over `store` (which lives in its `Arc`, so the pointer stays valid in clones).
    table: SharedTable,
    /// `main()` if the shader has one, and its argument block, so `shade` allocates nothing.
    main: Option<FunctionId>,
    scratch: Buffer,
    /// Inputs left unbound that follow a state variable (`default_to_state`): byte copies
    /// (instance offset, state offset, length) done before every call.
    from_state: Vec<(usize, usize, usize)>,
    /// `main()` compiled with this instance's input values as constants ([`Instance::specialize`]).
    specialized: Option<Arc<SpecializedMain>>,
    /// The address `shade` calls (the specialised or the generic `main`), 0 until first resolved: the
    /// per-point path then reads no `Arc` and no entry table.
    shade_entry: usize,
}

/// Code of one instance's specialised `main()`: its entry address and the module holding it.
struct SpecializedMain {
    entry: usize,
    /// In a mutex only to make the `Arc` shareable; it is touched once, when dropped.
    code: Mutex<Option<JITModule>>,
}

impl Drop for SpecializedMain {
    fn drop(&mut self) {
        let code = match self.code.get_mut() {
            Ok(c) => c.take(),
            Err(poisoned) => poisoned.into_inner().take(),
        };
        if let Some(code) = code {
            // SAFETY: the last instance holding this `Arc` is gone, and only instances call `entry`.
            unsafe { code.free_memory() };
        }
    }
}

/// The copies that make unbound inputs annotated `default_to_state("state_var", "index_input")` read the
/// state variable (element `index_input` of a per-texture-space one) on every call. Only float inputs
/// following float state variables are supported; the first lanes are taken (`float2 uv` from the `float4`
/// texture coordinate).
fn state_defaults(
    m: &Module,
    s: &metasl_ir::Shader,
    layout: &BlockLayout,
    bound: &[(&str, Value)],
    block: &Buffer,
) -> Vec<(usize, usize, usize)> {
    let state_layout = BlockLayout::state(m);
    let mut out = Vec::new();
    for (i, var) in s.vars.iter().enumerate() {
        if var.role != VarRole::Input || bound.iter().any(|(n, _)| *n == var.name) {
            continue;
        }
        let Some(ann) = var
            .annotations
            .iter()
            .find(|a| a.name == "default_to_state")
        else {
            continue;
        };
        let Some(ConstValue::String(state_name)) = ann.args.first() else {
            continue;
        };
        let Some(sv) = StateVar::from_name(state_name) else {
            continue;
        };
        let (elem, base) = match sv.ty() {
            Type::Array(e, Some(n)) => {
                // The index comes from another input (bound or defaulted), read now: inputs are constant.
                let k = match ann.args.get(1) {
                    Some(ConstValue::String(idx)) => s
                        .vars
                        .iter()
                        .position(|v| v.name == *idx && v.ty == Type::INT)
                        .map(|j| {
                            read_value(m, block.bytes(), layout.offsets[j] as usize, &Type::INT)
                        })
                        .and_then(|v| if let Value::Int(k) = v { Some(k) } else { None })
                        .unwrap_or(0),
                    _ => 0,
                };
                let k = k.clamp(0, n as i32 - 1) as usize;
                (
                    *e.clone(),
                    k * metasl_codegen::layout::array_stride(m, &e) as usize,
                )
            }
            t => (t, 0),
        };
        let float_lanes = |t: &Type| {
            (t.scalar() == Some(metasl_ir::Scalar::Float))
                .then(|| t.component_count())
                .flatten()
        };
        if let (Some(a), Some(b)) = (float_lanes(&var.ty), float_lanes(&elem)) {
            let src = state_layout.offsets[sv.index()] as usize + base;
            out.push((layout.offsets[i] as usize, src, 4 * a.min(b) as usize));
        }
    }
    out
}

impl Instance {
    fn method(&self, name: &str) -> Result<FunctionId, CallError> {
        let m = &self.unit.inner.module;
        m.shaders[self.shader.index()]
            .methods
            .iter()
            .copied()
            .find(|id| m.function(*id).name == name)
            .ok_or_else(|| CallError::NotFound {
                what: "method",
                name: name.to_string(),
            })
    }

    /// Calls a method with arguments; returns its result and `out`/`inout` values.
    pub fn call_method(
        &mut self,
        name: &str,
        args: &[Value],
        state: &StateBlock,
    ) -> Result<(Value, Vec<Value>), CallError> {
        let func = self.method(name)?;
        let unit = self.unit.clone();
        let m = &unit.inner.module;
        let (mut block, _arrays) = unit.arg_block(func, args)?;
        self.follow_state(state);
        unit.run(
            func,
            &mut block,
            Some(&mut self.block),
            state,
            &self.table.0,
        )?;
        Ok(read_results(
            m,
            m.function(func),
            &unit.inner.arg_layouts[func.index()],
            &block,
        ))
    }

    #[inline]
    fn follow_state(&mut self, state: &StateBlock) {
        for &(dst, src, len) in &self.from_state {
            self.block.bytes_mut()[dst..dst + len]
                .copy_from_slice(&state.values.bytes()[src..src + len]);
        }
    }

    /// Compiles `main()` again with this instance's input values as constants, and uses that code for
    /// [`Instance::shade`] from now on (done at instantiation when [`EngineConfig::specialize`] is set).
    /// Inputs that follow a state variable (`default_to_state`) and texture inputs are not folded; the
    /// results are those of the generic code, bit for bit.
    pub fn specialize(&mut self) -> Result<(), CallError> {
        let (code, entry) = self.compile_specialized(None)?;
        self.specialized = Some(Arc::new(SpecializedMain {
            entry,
            code: Mutex::new(Some(code)),
        }));
        self.shade_entry = entry;
        Ok(())
    }

    /// The optimised Cranelift IR and machine code of `main()` specialised to this instance's inputs (what
    /// [`Instance::specialize`] compiles; `metaslc emit-asm --specialize`), compiled afresh and discarded.
    pub fn disassemble_specialized(&self) -> Result<String, CallError> {
        let mut listing = String::new();
        let (code, _) = self.compile_specialized(Some(&mut listing))?;
        // SAFETY: the entry address of `code` was dropped unused.
        unsafe { code.free_memory() };
        Ok(listing)
    }

    /// Compiles `main()` with the foldable inputs (all but those following the state) as constants.
    fn compile_specialized(
        &self,
        listing: Option<&mut String>,
    ) -> Result<(JITModule, usize), CallError> {
        let Some(main) = self.main else {
            return Err(CallError::NotFound {
                what: "method",
                name: "main".into(),
            });
        };
        let inner = &self.unit.inner;
        let m = &inner.module;
        let layout = &inner.instance_layouts[self.shader.index()];
        let fold: Vec<bool> = m.shaders[self.shader.index()]
            .vars
            .iter()
            .enumerate()
            .map(|(i, v)| {
                let at = layout.offsets[i] as usize;
                v.role == VarRole::Input && !self.from_state.iter().any(|c| c.0 == at)
            })
            .collect();
        let spec = Specialization {
            shader: self.shader,
            instance: self.block.bytes(),
            fold: &fold,
        };
        let (code, compiled) = build_entries_with(
            &inner.engine.target,
            &inner.engine.config,
            m,
            &[main],
            Some(spec),
            listing,
        )
        .map_err(|e| CallError::Codegen(e.to_string()))?;
        let entry = compiled.first().map_or(0, |c| c.1);
        Ok((code, entry))
    }

    /// Whether `shade` runs code specialised to this instance's inputs.
    pub fn is_specialized(&self) -> bool {
        self.specialized.is_some()
    }

    /// Calls `main()` for one shading point (the per-point fast path: no allocation, no name lookup).
    #[inline]
    pub fn shade(&mut self, state: &StateBlock) -> Result<(), CallError> {
        if self.shade_entry == 0 || !self.from_state.is_empty() {
            return self.shade_prepare(state);
        }
        self.unit.run_entry(
            self.shade_entry,
            &mut self.scratch,
            Some(&mut self.block),
            state,
            &self.table.0,
        )
    }

    /// [`Instance::shade`] when there is more to do than the call: resolving `main` (the first call), or
    /// copying state into inputs that follow it. Kept out of line so the common path stays small enough
    /// to inline into the host's loop.
    #[inline(never)]
    fn shade_prepare(&mut self, state: &StateBlock) -> Result<(), CallError> {
        let Some(main) = self.main else {
            return Err(CallError::NotFound {
                what: "method",
                name: "main".into(),
            });
        };
        self.follow_state(state);
        if self.shade_entry == 0 {
            self.shade_entry = match &self.specialized {
                Some(spec) => spec.entry,
                None => self.unit.entry(main)?,
            };
        }
        self.unit.run_entry(
            self.shade_entry,
            &mut self.scratch,
            Some(&mut self.block),
            state,
            &self.table.0,
        )
    }

    /// The current value of a shader variable (output, input or member) by name.
    pub fn get(&self, name: &str) -> Option<Value> {
        let m = &self.unit.inner.module;
        let s = &m.shaders[self.shader.index()];
        let i = s.vars.iter().position(|v| v.name == name)?;
        let layout = &self.unit.inner.instance_layouts[self.shader.index()];
        Some(read_value(
            m,
            self.block.bytes(),
            layout.offsets[i] as usize,
            &s.vars[i].ty,
        ))
    }

    /// Reads a `float` or vector/color output into `out` without building a `Value` (the per-point fast
    /// path); returns false when the name is unknown or the output has no float lanes.
    pub fn read_floats(&self, name: &str, out: &mut [f32]) -> bool {
        let m = &self.unit.inner.module;
        let s = &m.shaders[self.shader.index()];
        let Some(i) = s.vars.iter().position(|v| v.name == name) else {
            return false;
        };
        if s.vars[i].ty.scalar() != Some(metasl_ir::Scalar::Float) {
            return false;
        }
        let off = self.unit.inner.instance_layouts[self.shader.index()].offsets[i] as usize;
        let bytes = self.block.bytes();
        for (k, o) in out.iter_mut().enumerate() {
            let at = off + 4 * k;
            if let Some(b) = bytes.get(at..at + 4) {
                *o = f32::from_le_bytes([b[0], b[1], b[2], b[3]]);
            }
        }
        true
    }

    /// A handle to the float lanes of output (or other shader variable) `name`, for
    /// [`Instance::read_output`]: the name is looked up once instead of on every point. `None` when the
    /// name is unknown or the variable has no float lanes.
    pub fn float_output(&self, name: &str) -> Option<FloatOutput> {
        let s = &self.unit.inner.module.shaders[self.shader.index()];
        let i = s.vars.iter().position(|v| v.name == name)?;
        let ty = &s.vars[i].ty;
        if ty.scalar() != Some(metasl_ir::Scalar::Float) {
            return None;
        }
        Some(FloatOutput {
            unit: Arc::as_ptr(&self.unit.inner) as usize,
            shader: self.shader,
            offset: self.unit.inner.instance_layouts[self.shader.index()].offsets[i] as usize,
            lanes: ty.component_count().unwrap_or(1) as usize,
        })
    }

    /// Copies the lanes of `output` (from [`Instance::float_output`] on an instance of the same
    /// shader) into the start of `out`; returns how many were copied (0 for a handle of another
    /// shader).
    #[inline]
    pub fn read_output(&self, output: FloatOutput, out: &mut [f32]) -> usize {
        if output.shader != self.shader || output.unit != Arc::as_ptr(&self.unit.inner) as usize {
            return 0;
        }
        let n = output.lanes.min(out.len());
        let bytes = self.block.bytes();
        let Some(src) = bytes.get(output.offset..output.offset + 4 * n) else {
            return 0;
        };
        let src: &[f32] = bytemuck::cast_slice(src);
        // Fixed lengths for the common shapes: inline moves instead of a `memmove` call per output.
        match n {
            1 => out[0] = src[0],
            2 => out[..2].copy_from_slice(&src[..2]),
            3 => out[..3].copy_from_slice(&src[..3]),
            4 => out[..4].copy_from_slice(&src[..4]),
            _ => out[..n].copy_from_slice(src),
        }
        n
    }

    /// The textures bound to this instance (loaded from defaults or given at instantiation).
    pub fn textures(&self) -> &TextureStore {
        &self.store
    }

    /// The unit this instance belongs to.
    pub fn unit(&self) -> &Unit {
        &self.unit
    }
}

/// State layout of a module (the same for every module; exposed for hosts that fill blocks themselves).
pub fn state_layout() -> BlockLayout {
    BlockLayout::state(&Module::default())
}

// The threading promises of the API, checked at compile time.
const _: () = {
    const fn send_sync<T: Send + Sync>() {}
    const fn send<T: Send>() {}
    send_sync::<Unit>();
    send_sync::<Engine>();
    send_sync::<StateBlock>();
    send::<Instance>();
};
