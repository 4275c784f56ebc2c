//! The one place that drives `cranelift-jit`, with every failure reported as a `Result`.
//!
//! `cranelift-jit` panics instead of returning errors in a few places (Cranelift 0.135 notes,
//! section 7): a PIC ISA in `JITModule::new`, an unresolvable symbol or libcall in
//! `finalize_definitions`, and `get_finalized_function` before finalizing. [`Jit`] rules them
//! out by construction:
//! - [`Jit::new`] rejects PIC targets.
//! - Imports resolve only to symbols registered with [`Jit::new`] (one lookup function over that
//!   table; `dlsym` is never relied on): [`Jit::declare_import`] refuses any other name, and
//!   [`Jit::define_function`] checks every import a function references, including the libm imports
//!   that precise mode declares in the module on their first use.
//! - Each function is compiled by [`Jit::define_function`] itself (`Context::compile`), and its
//!   relocations are checked before the code is handed to the module: a libcall (`floorf`,
//!   `fmaf`, ...), an unregistered import or a data reference is an error there, long before
//!   finalization.
//! - [`Jit::finalize`] checks that every declared local function was defined, then consumes the
//!   builder; only the resulting [`FinalizedJit`] hands out code pointers.
//!
//! Calling the code is `unsafe` and left to the caller (the runtime, or tests that allow
//! `unsafe_code`); this crate only produces pointers.

use std::cell::RefCell;
use std::collections::{HashMap, HashSet};
use std::sync::Arc;

use cranelift_codegen::Context;
use cranelift_codegen::control::ControlPlane;
use cranelift_codegen::ir::{Signature, UserFuncName};
use cranelift_codegen::print_errors::pretty_error;
use cranelift_frontend::{FunctionBuilder, FunctionBuilderContext};
use cranelift_jit::{JITBuilder, JITModule};
use cranelift_module::{FuncId, Linkage, Module, ModuleReloc, ModuleRelocTarget};

use crate::error::{CodegenError, Result};
use crate::isa::{Features, Purpose, Target};
use crate::precise::{PreciseFn, PreciseImports};

thread_local! {
    /// Compilation contexts left by the last finished [`Jit`] on this thread. Cranelift keeps its
    /// working memory in them (IR, e-graph and register-allocator tables); reusing it saves a
    /// measurable share of a small shader's compile time (crate README), which otherwise goes to
    /// `malloc` and `free`.
    static SPARE_CONTEXTS: RefCell<Option<(Context, FunctionBuilderContext)>> =
        const { RefCell::new(None) };
}

/// A JIT module under construction.
pub struct Jit {
    module: JITModule,
    features: Features,
    /// The symbols imports may resolve to (name, address), shared with the module's lookup function.
    registered: Arc<[(&'static str, usize)]>,
    /// Functions declared for definition and not yet defined.
    pending: HashMap<FuncId, String>,
    names: HashMap<FuncId, String>,
    defined: HashSet<FuncId>,
    disasm: Option<String>,
    ctx: Context,
    fbc: FunctionBuilderContext,
}

/// Builds the body of `id` into `ctx`, ready to compile: the function gets `id`'s declared signature
/// and name, `build` writes its blocks, the builder is sealed and finalized, and the alias regions
/// are assigned ([`crate::regions`]). Shared by [`Jit::define_function`] and
/// [`crate::driver::ModuleDefiner`], which differ only in how they compile the result.
pub(crate) fn build_function<M: Module>(
    module: &mut M,
    ctx: &mut Context,
    fbc: &mut FunctionBuilderContext,
    id: FuncId,
    build: impl FnOnce(&mut FunctionBuilder, &mut M) -> Result<()>,
) -> Result<()> {
    module.clear_context(ctx);
    ctx.func.signature = module
        .declarations()
        .get_function_decl(id)
        .signature
        .clone();
    ctx.func.name = UserFuncName::user(0, id.as_u32());
    let mut b = FunctionBuilder::new(&mut ctx.func, fbc);
    if let Err(e) = build(&mut b, module) {
        // A builder dropped mid-function leaves its context dirty; start afresh.
        *fbc = FunctionBuilderContext::new();
        return Err(e);
    }
    b.seal_all_blocks();
    b.finalize(module.target_config());
    crate::regions::assign_alias_regions(&mut ctx.func);
    Ok(())
}

impl Jit {
    /// A JIT for `target` (which must be a [`Purpose::Jit`] target), with the host symbols
    /// that imports may resolve to.
    pub fn new(target: &Target, symbols: &[(&'static str, *const u8)]) -> Result<Self> {
        if target.purpose() != Purpose::Jit || target.is_pic() {
            return Err(CodegenError::TargetMismatch(
                "cranelift-jit needs a non-PIC target built for Purpose::Jit".into(),
            ));
        }
        let mut jb = JITBuilder::with_isa(
            target.owned_isa(),
            cranelift_module::default_libcall_names(),
        );
        // One lookup function over the table instead of a `symbol` call per entry: the module then
        // copies (and hashes) only the names that code imports, not the whole table on every compile.
        let registered: Arc<[(&'static str, usize)]> = symbols
            .iter()
            .map(|&(name, ptr)| (name, ptr as usize))
            .collect();
        let table = Arc::clone(&registered);
        jb.symbol_lookup_fn(Box::new(move |name| {
            table
                .iter()
                .find(|(n, _)| *n == name)
                .map(|&(_, addr)| addr as *const u8)
        }));
        let module = JITModule::new(jb);
        let (ctx, fbc) = SPARE_CONTEXTS
            .with(|spare| spare.borrow_mut().take())
            .unwrap_or_else(|| (module.make_context(), FunctionBuilderContext::new()));
        Ok(Jit {
            module,
            features: target.features(),
            registered,
            pending: HashMap::new(),
            names: HashMap::new(),
            defined: HashSet::new(),
            disasm: None,
            ctx,
            fbc,
        })
    }

    /// The target features, for emitters.
    pub fn features(&self) -> Features {
        self.features
    }

    /// Read access to the module (target config, declarations, default signature).
    pub fn module(&self) -> &JITModule {
        &self.module
    }

    /// A signature in the target's default calling convention, with no parameters.
    pub fn make_signature(&self) -> Signature {
        self.module.make_signature()
    }

    /// Keeps the optimised CLIF and the disassembly of each function compiled from now on (for
    /// tests that check instruction selection, and `metaslc emit-asm`); see
    /// [`Jit::last_disassembly`].
    pub fn keep_disassembly(&mut self) {
        self.disasm.get_or_insert_with(String::new);
    }

    /// The disassembly of the last function compiled after [`Jit::keep_disassembly`].
    pub fn last_disassembly(&self) -> Option<&str> {
        self.disasm.as_deref()
    }

    /// Declares an imported function; `name` must have been registered with [`Jit::new`].
    pub fn declare_import(&mut self, name: &str, sig: &Signature) -> Result<FuncId> {
        if !self.is_registered(name) {
            return Err(CodegenError::UnresolvedSymbol {
                function: "<declaration>".into(),
                symbol: name.into(),
                why: "import of a symbol that was not registered",
            });
        }
        let id = self.module.declare_function(name, Linkage::Import, sig)?;
        self.names.insert(id, name.to_owned());
        Ok(id)
    }

    fn is_registered(&self, name: &str) -> bool {
        self.registered.iter().any(|(n, _)| *n == name)
    }

    /// Declares the precise-mode libm imports in `funcs`; each symbol must be registered.
    pub fn declare_precise_imports(&mut self, funcs: &[PreciseFn]) -> Result<PreciseImports> {
        let cc = self.module.isa().default_call_conv();
        let mut ids = Vec::with_capacity(funcs.len());
        for &f in funcs {
            let s = f.symbol();
            ids.push((f, self.declare_import(s.name, &s.signature(cc))?));
        }
        Ok(PreciseImports::from_ids(ids))
    }

    /// Declares a function to be defined in this module (`Linkage::Export` or `Local`).
    pub fn declare_function(
        &mut self,
        name: &str,
        linkage: Linkage,
        sig: &Signature,
    ) -> Result<FuncId> {
        if linkage == Linkage::Import {
            return self.declare_import(name, sig);
        }
        let id = self.module.declare_function(name, linkage, sig)?;
        self.pending.insert(id, name.to_owned());
        self.names.insert(id, name.to_owned());
        Ok(id)
    }

    /// Builds and compiles the body of `id`.
    ///
    /// `build` receives a builder for a function with `id`'s signature (no blocks yet) and the
    /// module, for `declare_func_in_func`. Sealing and finalizing the builder is done here.
    /// Errors from `build`, the verifier or the backend are returned; so are references to
    /// anything the JIT could not resolve when finalizing.
    pub fn define_function<F>(&mut self, id: FuncId, build: F) -> Result<()>
    where
        F: FnOnce(&mut FunctionBuilder, &mut JITModule) -> Result<()>,
    {
        let name = self.names.get(&id).cloned().unwrap_or_default();
        if !self.pending.contains_key(&id) {
            return Err(CodegenError::Compile {
                function: name,
                message: "not declared for definition, or already defined".into(),
            });
        }
        let want_disasm = self.disasm.is_some();
        build_function(&mut self.module, &mut self.ctx, &mut self.fbc, id, build)?;
        self.ctx.set_disasm(want_disasm);

        let isa = self.module.isa();
        let (alignment, bytes, mach_relocs, vcode) =
            match self.ctx.compile(isa, &mut ControlPlane::default()) {
                Ok(code) => {
                    let vcode = want_disasm.then(|| code.vcode.clone().unwrap_or_default());
                    (
                        u64::from(code.buffer.alignment),
                        code.code_buffer().to_vec(),
                        code.buffer.relocs().to_vec(),
                        vcode,
                    )
                }
                Err(e) => {
                    return Err(CodegenError::Compile {
                        function: name,
                        message: pretty_error(e.func, e.inner),
                    });
                }
            };
        if let Some(vcode) = vcode {
            // `compile` optimised `ctx.func` in place: this is the CLIF the machine code was
            // selected from.
            self.disasm = Some(format!("{}\n{vcode}", self.ctx.func.display()));
        }
        let relocs: Vec<ModuleReloc> = mach_relocs
            .iter()
            .map(|r| ModuleReloc::from_mach_reloc(r, &self.ctx.func, id))
            .collect();
        for r in &relocs {
            self.check_reloc(&name, &r.name)?;
        }
        self.module
            .define_function_bytes(id, alignment, &bytes, &relocs)?;
        self.pending.remove(&id);
        self.defined.insert(id);
        Ok(())
    }

    fn check_reloc(&self, function: &str, target: &ModuleRelocTarget) -> Result<()> {
        let err = |symbol: String, why| {
            Err(CodegenError::UnresolvedSymbol {
                function: function.to_owned(),
                symbol,
                why,
            })
        };
        match target {
            ModuleRelocTarget::User {
                namespace: 0,
                index,
            } => {
                let fid = FuncId::from_u32(*index);
                let decl = self.module.declarations().get_function_decl(fid);
                let sym = decl.name.clone().unwrap_or_default();
                match decl.linkage {
                    Linkage::Import if !self.is_registered(&sym) => {
                        err(sym, "import of a symbol that was not registered")
                    }
                    // Locally defined functions are checked in `finalize`.
                    _ => Ok(()),
                }
            }
            ModuleRelocTarget::User { .. } => err("<data object>".into(), "data is unsupported"),
            ModuleRelocTarget::LibCall(lc) => err(
                format!("{lc:?}"),
                "Cranelift emitted a libcall; the emitters must avoid it",
            ),
            ModuleRelocTarget::KnownSymbol(ks) => {
                err(format!("{ks:?}"), "linker-known symbols are unsupported")
            }
            ModuleRelocTarget::FunctionOffset(..) => Ok(()),
        }
    }

    /// Resolves relocations and makes the code executable.
    pub fn finalize(mut self) -> Result<FinalizedJit> {
        if let Some(name) = self.pending.values().next() {
            return Err(CodegenError::Undefined(name.clone()));
        }
        self.module.finalize_definitions()?;
        // `define_function` clears the context before each use, so what is left in it does not matter.
        let contexts = (
            std::mem::replace(&mut self.ctx, Context::new()),
            std::mem::take(&mut self.fbc),
        );
        SPARE_CONTEXTS.with(|spare| *spare.borrow_mut() = Some(contexts));
        Ok(FinalizedJit {
            module: self.module,
            defined: self.defined,
        })
    }
}

/// A finalized JIT module: its functions can be called.
///
/// Dropping it leaks the code memory, because freeing it (`JITModule::free_memory`) is `unsafe`
/// (every pointer handed out dangles afterwards). The owner of the pointers takes the module
/// with [`FinalizedJit::into_module`] and frees it when no pointer is in use any more.
pub struct FinalizedJit {
    module: JITModule,
    defined: HashSet<FuncId>,
}

impl FinalizedJit {
    /// The entry address of a function defined in this module, or `None` for an import or an
    /// id of another module (where `cranelift-jit` would panic).
    pub fn function_ptr(&self, id: FuncId) -> Option<*const u8> {
        self.defined
            .contains(&id)
            .then(|| self.module.get_finalized_function(id))
    }

    /// Gives up the module, for the caller to free.
    pub fn into_module(self) -> JITModule {
        self.module
    }
}
