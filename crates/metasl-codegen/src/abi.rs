//! The entry ABI of compiled code and the layout of the blocks it exchanges with the host, in one
//! place.
//!
//! Every lowered IR function is an exported entry `extern "C" fn(*mut CallContext) -> u32` named
//! [`entry_symbol`] with [`entry_signature`]: the [`CallContext`] points to the runtime table and
//! to the host blocks, and the returned status is [`STATUS_OK`], [`STATUS_BUDGET_EXHAUSTED`] or
//! [`STATUS_INTERRUPTED`] (the budget and interrupt checks, [`CallContext::budget`]). The
//! argument block of a function is [`arg_layout`], the instance block of a shader
//! [`instance_layout`], and the byte layout of every value in any block is [`layout`]. Out-of-line
//! calls between entries use the same ABI, on the stack limits [`MAX_STACK_BYTES`] and
//! [`FRAME_ALLOWANCE`].
//!
//! The paths `metasl_codegen::lower::{CallContext, ...}` and `metasl_codegen::layout` re-export
//! these.

pub mod layout;

use crate::layout::BlockLayout;
use cranelift_codegen::ir::{AbiParam, Signature, types};
use cranelift_module::Module;
use metasl_ir::{Function, FunctionId, Module as IrModule, Type};
use metasl_runtime::MslRuntimeTable;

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
    /// Units of work left for this call, when compiled with budget checks
    /// ([`LowerOptions::budget_checks`](crate::lower::LowerOptions::budget_checks)): one is spent on
    /// entering any IR function but initialisers (inlined or not, the entry itself included) and one
    /// on each loop back edge. The entry writes back what is left when it returns [`STATUS_OK`].
    pub budget: u64,
    /// The interrupt flag, when compiled with interrupt checks
    /// ([`LowerOptions::interrupt_checks`](crate::lower::LowerOptions::interrupt_checks)): read at
    /// every point where the budget is checked; once it is set (from any thread), the call ends with
    /// [`STATUS_INTERRUPTED`]. Unused (and may be null) otherwise.
    pub interrupt: *const std::sync::atomic::AtomicBool,
}

/// The call completed.
pub const STATUS_OK: u32 = 0;

/// The call ran out of budget ([`CallContext::budget`]) and was ended; its results are unspecified.
pub const STATUS_BUDGET_EXHAUSTED: u32 = 1;

/// The call found the interrupt flag ([`CallContext::interrupt`]) set and was ended; its results are
/// unspecified.
pub const STATUS_INTERRUPTED: u32 = 2;

/// Largest stack use of one entry point (local arrays and temporaries), in bytes.
pub const MAX_STACK_BYTES: u32 = 1 << 20;

/// Stack counted per frame of an out-of-line call on top of its own allocations: spill slots, saved
/// registers and the return address ([`LowerEnv::check_stack`](crate::lower::LowerEnv::check_stack)).
pub const FRAME_ALLOWANCE: u32 = 1 << 10;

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
