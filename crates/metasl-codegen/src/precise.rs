//! Precise mode: the transcendentals as calls to the C math library.
//!
//! The dialect requires precise math within 2 ulp of the correctly rounded result; glibc's
//! single-precision functions are within 1 ulp, so precise mode calls them. The lowering
//! declares the symbols of [`LIBM_SYMBOLS`] as imports (one `(f32[, f32]) -> f32` signature
//! each, in the target's default calling convention) and calls them once per lane at
//! `f32x4` width (there is no vector libm).
//!
//! Addresses are never found through `dlsym`: a Rust binary does not link libm unless it
//! references it, so the JIT's default lookup fails and `finalize_definitions` panics. The host
//! registers every address explicitly (the runtime crate's `math_symbols()` returns the pairs,
//! which go to [`crate::jit::Jit::new`]), and the JIT wrapper refuses imports that were not
//! registered. `sqrt` and `rsqrt` are native instructions in both modes; `fmod` is only needed
//! here because fast mode has no approximation for it.

use std::cell::RefCell;

use cranelift_codegen::ir::{AbiParam, FuncRef, InstBuilder, Signature, Value, types};
use cranelift_codegen::isa::CallConv;
use cranelift_module::{FuncId, Linkage, Module};

use crate::error::Result;
use crate::width::{Emit, Width};

/// A libm function used by precise mode.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum PreciseFn {
    /// `sinf`.
    Sin,
    /// `cosf`.
    Cos,
    /// `tanf`.
    Tan,
    /// `asinf`.
    Asin,
    /// `acosf`.
    Acos,
    /// `atanf`.
    Atan,
    /// `atan2f(y, x)`.
    Atan2,
    /// `expf`.
    Exp,
    /// `exp2f`.
    Exp2,
    /// `logf`.
    Log,
    /// `log2f`.
    Log2,
    /// `log10f`.
    Log10,
    /// `powf(x, y)`.
    Pow,
    /// `fmodf(x, y)`.
    Fmod,
}

/// One entry of the import table: the function, its C symbol and its number of `f32`
/// arguments (the result is one `f32`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct LibmSymbol {
    /// Which function.
    pub func: PreciseFn,
    /// The C symbol name.
    pub name: &'static str,
    /// Number of `f32` parameters.
    pub arity: usize,
}

impl LibmSymbol {
    /// The CLIF signature `(f32[, f32]) -> f32` in `call_conv` (use the module's default,
    /// e.g. `module.isa().default_call_conv()`).
    pub fn signature(&self, call_conv: CallConv) -> Signature {
        let mut sig = Signature::new(call_conv);
        for _ in 0..self.arity {
            sig.params.push(AbiParam::new(types::F32));
        }
        sig.returns.push(AbiParam::new(types::F32));
        sig
    }
}

/// Every libm symbol precise mode may import, in [`PreciseFn`] order.
pub const LIBM_SYMBOLS: [LibmSymbol; 14] = [
    sym(PreciseFn::Sin, "sinf", 1),
    sym(PreciseFn::Cos, "cosf", 1),
    sym(PreciseFn::Tan, "tanf", 1),
    sym(PreciseFn::Asin, "asinf", 1),
    sym(PreciseFn::Acos, "acosf", 1),
    sym(PreciseFn::Atan, "atanf", 1),
    sym(PreciseFn::Atan2, "atan2f", 2),
    sym(PreciseFn::Exp, "expf", 1),
    sym(PreciseFn::Exp2, "exp2f", 1),
    sym(PreciseFn::Log, "logf", 1),
    sym(PreciseFn::Log2, "log2f", 1),
    sym(PreciseFn::Log10, "log10f", 1),
    sym(PreciseFn::Pow, "powf", 2),
    sym(PreciseFn::Fmod, "fmodf", 2),
];

const fn sym(func: PreciseFn, name: &'static str, arity: usize) -> LibmSymbol {
    LibmSymbol { func, name, arity }
}

impl PreciseFn {
    /// Every function, in table order.
    pub const ALL: [PreciseFn; 14] = [
        PreciseFn::Sin,
        PreciseFn::Cos,
        PreciseFn::Tan,
        PreciseFn::Asin,
        PreciseFn::Acos,
        PreciseFn::Atan,
        PreciseFn::Atan2,
        PreciseFn::Exp,
        PreciseFn::Exp2,
        PreciseFn::Log,
        PreciseFn::Log2,
        PreciseFn::Log10,
        PreciseFn::Pow,
        PreciseFn::Fmod,
    ];

    /// The table entry of this function.
    pub fn symbol(self) -> &'static LibmSymbol {
        &LIBM_SYMBOLS[self as usize]
    }
}

/// The libm functions declared as imports of one module, or declarable there on first use.
#[derive(Clone, Debug)]
pub struct PreciseImports {
    ids: RefCell<Vec<(PreciseFn, FuncId)>>,
    /// Bit `f as usize` set: `f` may be declared when a function first calls it.
    on_demand: u32,
}

impl PreciseImports {
    /// Declares `funcs` as `Linkage::Import` in `module`. With [`crate::jit::Jit`] prefer
    /// [`crate::jit::Jit::declare_precise_imports`], which also checks that each symbol was
    /// registered.
    pub fn declare<M: Module>(module: &mut M, funcs: &[PreciseFn]) -> Result<Self> {
        let cc = module.isa().default_call_conv();
        let mut ids = Vec::with_capacity(funcs.len());
        for &f in funcs {
            let s = f.symbol();
            let id = module.declare_function(s.name, Linkage::Import, &s.signature(cc))?;
            ids.push((f, id));
        }
        Ok(Self::from_ids(ids))
    }

    pub(crate) fn from_ids(ids: Vec<(PreciseFn, FuncId)>) -> Self {
        PreciseImports {
            ids: RefCell::new(ids),
            on_demand: 0,
        }
    }

    /// None declared yet: each of `funcs` is declared in the module the first time code calls it, so
    /// a module declares (and the JIT resolves) only the functions its code uses. The symbols must be
    /// registered with the JIT; [`crate::jit::Jit::define_function`] checks every import a function
    /// references.
    pub fn on_first_use(funcs: &[PreciseFn]) -> Self {
        PreciseImports {
            ids: RefCell::new(Vec::new()),
            on_demand: funcs.iter().fold(0, |bits, &f| bits | 1 << f as u32),
        }
    }

    /// The import of `f`, if it was declared.
    pub fn id(&self, f: PreciseFn) -> Option<FuncId> {
        self.ids
            .borrow()
            .iter()
            .find(|(g, _)| *g == f)
            .map(|(_, id)| *id)
    }

    /// The import of `f`, declared in `module` now if it is one of [`PreciseImports::on_first_use`]'s.
    fn id_or_declare<M: Module>(&self, module: &mut M, f: PreciseFn) -> Option<FuncId> {
        if let Some(id) = self.id(f) {
            return Some(id);
        }
        if self.on_demand & (1 << f as u32) == 0 {
            return None;
        }
        let s = f.symbol();
        let sig = s.signature(module.isa().default_call_conv());
        let id = module
            .declare_function(s.name, Linkage::Import, &sig)
            .ok()?;
        self.ids.borrow_mut().push((f, id));
        Some(id)
    }
}

/// Per-function cache of the `FuncRef`s of precise imports, so each is declared in the function
/// once however often it is called.
pub struct PreciseCalls<'i> {
    imports: &'i PreciseImports,
    refs: Vec<(PreciseFn, FuncRef)>,
}

impl<'i> PreciseCalls<'i> {
    /// Starts a cache for one function being built.
    pub fn new(imports: &'i PreciseImports) -> Self {
        PreciseCalls {
            imports,
            refs: Vec::new(),
        }
    }

    /// The `FuncRef` of `f` in the function being built, declaring it on first use; `None` if
    /// `f` is not available in [`PreciseImports`].
    pub(crate) fn func_ref<M: Module>(
        &mut self,
        module: &mut M,
        e: &mut Emit,
        f: PreciseFn,
    ) -> Option<FuncRef> {
        if let Some((_, r)) = self.refs.iter().find(|(g, _)| *g == f) {
            return Some(*r);
        }
        let id = self.imports.id_or_declare(module, f)?;
        let r = module.declare_func_in_func(id, e.b.func);
        self.refs.push((f, r));
        Some(r)
    }

    /// Emits `f(args)` at the width of `e`: one call for scalars, four (extract, call,
    /// insert) for `f32x4`. Returns `None` if `f` was not declared in [`PreciseImports`].
    pub fn emit<M: Module>(
        &mut self,
        module: &mut M,
        e: &mut Emit,
        f: PreciseFn,
        args: &[Value],
    ) -> Option<Value> {
        assert_eq!(args.len(), f.symbol().arity, "{} arity", f.symbol().name);
        let r = self.func_ref(module, e, f)?;
        Some(match e.width {
            Width::Scalar => {
                let call = e.b.ins().call(r, args);
                e.b.inst_results(call)[0]
            }
            Width::X4 => {
                let mut acc = args[0];
                for lane in 0..4u8 {
                    let lane_args: Vec<Value> = args
                        .iter()
                        .map(|&a| e.b.ins().extractlane(a, lane))
                        .collect();
                    let call = e.b.ins().call(r, &lane_args);
                    let v = e.b.inst_results(call)[0];
                    acc = e.b.ins().insertlane(acc, v, lane);
                }
                acc
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_is_in_enum_order_with_c_names() {
        for (i, f) in PreciseFn::ALL.iter().enumerate() {
            assert_eq!(LIBM_SYMBOLS[i].func, *f);
            assert!(LIBM_SYMBOLS[i].name.ends_with('f'));
        }
        let names: Vec<_> = LIBM_SYMBOLS.iter().map(|s| s.name).collect();
        assert_eq!(
            names,
            [
                "sinf", "cosf", "tanf", "asinf", "acosf", "atanf", "atan2f", "expf", "exp2f",
                "logf", "log2f", "log10f", "powf", "fmodf"
            ]
        );
        let sig = PreciseFn::Pow.symbol().signature(CallConv::SystemV);
        assert_eq!(sig.params.len(), 2);
        assert_eq!(sig.returns, vec![AbiParam::new(types::F32)]);
    }
}
