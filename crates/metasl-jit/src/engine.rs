//! [`Engine`] and [`EngineConfig`]: the compile path from source (or a validated module) to a [`Unit`],
//! and the building of JIT modules holding entries.

use crate::error::Error;
use crate::unit::{Unit, UnitInner};
use cranelift_jit::JITModule;
use metasl_codegen::driver::{define_entries, define_quad_entries};
use metasl_codegen::lower::{LowerEnv, LowerOptions, Specialization, arg_layout, instance_layout};
use metasl_codegen::precise::{PreciseFn, PreciseImports};
use metasl_codegen::{CodegenError, CodegenOptions, MathMode, OptLevel, Target, jit::Jit};
use metasl_diagnostics::{SourceMap, render};
use metasl_ir::{FunctionId, FunctionKind, Module};
use metasl_sema::pipeline::{Source, front_end};
use metasl_syntax::{NoImports, SourceLoader};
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
    /// The units of work each call may spend (for untrusted shaders): one on entering any function or
    /// method (the called entry itself and every one it calls, inlined or not; not initialisers, which
    /// are single expressions) and one on every loop iteration that goes round again. A call that would spend more ends with [`crate::CallError::BudgetExhausted`]
    /// instead of hanging the host; the interpreter counts the same units
    /// (`metasl_interp::Options::budget`), so a program fails or completes alike in both. `None`
    /// (the default): no budget and no check emitted. [`crate::Unit::with_budget`] changes the amount per
    /// unit without compiling again.
    pub budget: Option<u64>,
    /// Emit interrupt checks at the same points as the budget's: [`crate::Unit::interrupt_handle`] then
    /// gives a handle that stops the unit's running and future calls from any thread
    /// ([`crate::InterruptHandle`]). Off by default: no check emitted.
    pub interruptible: bool,
    /// Folders where texture file names of input defaults are looked up.
    pub texture_search_paths: Vec<PathBuf>,
    /// Run Cranelift's IR verifier (default: in debug builds only).
    pub verifier: bool,
    /// Compile each instance's `main()` with its input values as constants when it is created
    /// ([`crate::Instance::specialize`]; what OSL calls runtime optimisation). Shading gets faster
    /// (arithmetic on inputs folds, branches on them go away) at the price of one compile per instance;
    /// `compile` then leaves the generic `main()` to be compiled on first use.
    pub specialize: bool,
    /// A global function called from more than one place whose body (with what it inlines) exceeds
    /// this many IR expressions is compiled once and called, instead of inlined at every call
    /// (default [`metasl_codegen::lower::DEFAULT_INLINE_LIMIT`]). `usize::MAX` inlines every call; 0 calls
    /// every global function that can be called (not those with unsized array parameters), also from a
    /// single place.
    pub inline_limit: usize,
    /// The most IR expressions one compiled function grows to by inlining (default
    /// [`metasl_codegen::lower::DEFAULT_INLINE_BUDGET`]): a call that would take it past this is compiled
    /// as a call of the callee's own entry, so compile time and memory grow linearly with the program.
    /// Shader methods and functions with unsized array parameters are inlined regardless (see
    /// [`metasl_codegen::lower::LowerOptions::inline_budget`]). `usize::MAX`: no budget.
    pub inline_budget: usize,
    /// In fast mode, fuse multiply-adds (`a * b + c` as written, and in `dot` and `lerp`) into one `fma`
    /// where the host has FMA: each is then the correctly rounded `a * b + c` (within 0.5 ulp of the exact
    /// value; two roundings without it). Ignored in precise mode, which rounds every step. Off by
    /// default: fusing did not pay on the project's benchmarks (`docs/benchmarks.md`).
    pub fuse_multiply_add: bool,
    /// The host shades with quad kernels ([`crate::Instance::shade_quad`], batches, images), so `ddx`
    /// and `ddy` may differentiate any expression (the differences across the quad). Single-point calls
    /// of a function whose derivatives are not linear in the state then fail when its entry is compiled
    /// ([`crate::CallError::Codegen`], naming the quad kernel), as they cannot compute them. Off by
    /// default: such derivatives are then compile errors of the source (dialect section 8).
    pub quad_derivatives: bool,
}

impl Default for EngineConfig {
    fn default() -> Self {
        EngineConfig {
            math: MathMode::Precise,
            opt_level: OptLevel::Speed,
            fast_compile: false,
            budget: None,
            interruptible: false,
            texture_search_paths: Vec::new(),
            verifier: cfg!(debug_assertions),
            specialize: false,
            inline_limit: metasl_codegen::lower::DEFAULT_INLINE_LIMIT,
            inline_budget: metasl_codegen::lower::DEFAULT_INLINE_BUDGET,
            fuse_multiply_add: false,
            quad_derivatives: false,
        }
    }
}

/// Compiles MetaSL.
#[derive(Clone, Debug)]
pub struct Engine {
    pub(crate) config: EngineConfig,
    pub(crate) target: Target,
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
        let (module, diags) = front_end(
            &mut sources,
            Source::Text(Path::new(name), source),
            include_dirs,
            loader,
            &metasl_sema::Options {
                allow_nonlinear_derivatives: self.config.quad_derivatives,
            },
        );
        if let Some(m) = module {
            // The front end returns only modules that passed `metasl_ir::validate`.
            return self.compile_validated(m);
        }
        let rendered = render(&sources, &diags);
        Err(Error::Compile {
            diagnostics: diags,
            rendered,
        })
    }

    /// Compiles a validated IR module (e.g. from [`metasl_sema::pipeline::front_end`]).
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

    /// [`Engine::compile_module`] for a module known to be valid (the front end has just validated it, and
    /// validating again would repeat that work).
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
                // With quad derivatives `main` may have no single-point form: compiled when called.
                && !self.config.quad_derivatives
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
        let scratch_needs: Vec<AtomicUsize> = (0..module.functions.len())
            .map(|_| AtomicUsize::new(0))
            .collect();
        let quad_entries: Vec<AtomicUsize> = (0..module.functions.len())
            .map(|_| AtomicUsize::new(0))
            .collect();
        let quad_scratch: Vec<AtomicUsize> = (0..module.functions.len())
            .map(|_| AtomicUsize::new(0))
            .collect();
        for (f, addr, scratch) in compiled {
            scratch_needs[f.index()].store(scratch, Ordering::Relaxed);
            entries[f.index()].store(addr, Ordering::Release);
        }
        Ok(Unit {
            budget: self.config.budget.unwrap_or(u64::MAX),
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
                plan: metasl_value::plan::Plan::new(&module),
                module,
                entries,
                code: Mutex::new(vec![code]),
                scratch_needs,
                quad_entries,
                quad_scratch,
                scratch_pool: Mutex::new(Vec::new()),
                engine: self.clone(),
                serial: crate::unit::next_serial(),
                interrupt: self
                    .config
                    .interruptible
                    .then(crate::interrupt::InterruptHandle::new),
            }),
        })
    }
}

/// One compiled entry: the IR function, its address, and the scratch memory a call of it needs
/// (`CallContext::scratch_size`).
pub(crate) type Compiled = (FunctionId, usize, usize);

/// Compiles entries for `funcs` into one new JIT module; returns it with each function's address and
/// the scratch memory a call of it needs (`CallContext::scratch_size`, 0 for most).
pub(crate) fn build_entries(
    target: &Target,
    config: &EngineConfig,
    module: &Module,
    funcs: &[FunctionId],
) -> Result<(JITModule, Vec<Compiled>), CodegenError> {
    build_kernels(target, config, module, funcs, None, None, Kernel::Point)
}

/// Which entries a build defines: single-point ones, or quad kernels (four points in lock step, blocks
/// in the quad layout, `metasl_codegen::abi::QUAD_LANES`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Kernel {
    Point,
    Quad,
}

/// [`build_entries`] for either kind of entry (`kernel`), with input values compiled in for `spec`, and
/// appending each function's optimised CLIF and machine code to `listing` when given.
pub(crate) fn build_kernels(
    target: &Target,
    config: &EngineConfig,
    module: &Module,
    funcs: &[FunctionId],
    spec: Option<Specialization<'_>>,
    mut listing: Option<&mut String>,
    kernel: Kernel,
) -> Result<(JITModule, Vec<Compiled>), CodegenError> {
    let symbols: Vec<(&str, *const u8)> = metasl_runtime::math_symbols()
        .iter()
        .map(|s| (s.name, s.address))
        .collect();
    let mut jit = Jit::new(target, &symbols)?;
    let precise = PreciseImports::on_first_use(&PreciseFn::ALL);
    let options = LowerOptions {
        math: config.math,
        budget_checks: config.budget.is_some(),
        interrupt_checks: config.interruptible,
        inline_limit: config.inline_limit,
        inline_budget: config.inline_budget,
        fuse_multiply_add: config.fuse_multiply_add,
    };
    let mut env = LowerEnv::new(module, options, jit.features(), &precise);
    if let Some(spec) = spec {
        env = env.specialized(spec);
    }
    if listing.is_some() {
        jit.keep_disassembly();
    }
    // The requested entries, every function they call out of line and what those call, then the stack
    // check of each requested entry.
    let mut add_listing = |jit: &Jit, f: FunctionId| {
        if let (Some(out), Some(text)) = (listing.as_deref_mut(), jit.last_disassembly()) {
            out.push_str(&format!("; {}\n{text}\n", module.function(f).name));
        }
    };
    let (ids, scratch): (Vec<_>, Vec<usize>) = match kernel {
        Kernel::Point => {
            let ids = define_entries(&mut jit, &env, funcs, add_listing)?;
            let scratch = funcs
                .iter()
                .map(|f| usize::try_from(env.scratch_bytes(*f)).unwrap_or(usize::MAX))
                .collect();
            (ids, scratch)
        }
        Kernel::Quad => define_quad_entries(&mut jit, &env, funcs, &mut add_listing)?
            .into_iter()
            .map(|(id, s)| (id, usize::try_from(s).unwrap_or(usize::MAX)))
            .unzip(),
    };
    let finalized = jit.finalize()?;
    let addrs = funcs
        .iter()
        .zip(&ids)
        .zip(scratch)
        .map(|((f, id), scratch)| {
            let addr = finalized.function_ptr(*id).map_or(0, |p| p as usize);
            (*f, addr, scratch)
        })
        .collect();
    Ok((finalized.into_module(), addrs))
}
