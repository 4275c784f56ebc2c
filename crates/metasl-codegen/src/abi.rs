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
//! [`FRAME_ALLOWANCE`]; large locals live in the scratch memory the context points to
//! ([`CallContext::scratch`]), not on the stack.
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
    /// Scratch memory: where compiled code keeps its large locals and temporaries (those of at least
    /// [`SCRATCH_THRESHOLD_BYTES`], and any that would take a frame's stack past
    /// [`MAX_FRAME_STACK_BYTES`]) instead of the machine stack, at offsets fixed at compile time.
    /// 16-byte aligned, at least [`scratch_size`](Self::scratch_size) bytes, not shared with any other
    /// call running at the same time; its contents need not be zero and are garbage afterwards. The
    /// JIT keeps one buffer per unit and instance, sized for the entry it calls; an entry needing none
    /// never reads it (null is fine).
    pub scratch: *mut u8,
    /// Bytes at [`scratch`](Self::scratch): what
    /// [`LowerEnv::scratch_bytes`](crate::lower::LowerEnv::scratch_bytes) reports for the entry (the JIT
    /// always gives that). Each frame checks its own area before using it, so less memory is never
    /// overrun: an entry whose own area does not fit ends with [`STATUS_SCRATCH_TOO_SMALL`] (a callee
    /// called out of line that ends so is reported by its caller only when compiled with budget or
    /// interrupt checks; otherwise the caller's results are unspecified).
    pub scratch_size: u64,
    /// Units of work left for this call, when compiled with budget checks
    /// ([`LowerOptions::budget_checks`](crate::lower::LowerOptions::budget_checks)): one is spent on
    /// entering any IR function but initialisers (inlined or not, the entry itself included) and one
    /// on each loop back edge. The entry writes back what is left when it returns [`STATUS_OK`]. More
    /// than `i64::MAX` counts as `i64::MAX`.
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

/// The call was given less scratch memory ([`CallContext::scratch_size`]) than its code needs and ended
/// before using any; its results are unspecified.
pub const STATUS_SCRATCH_TOO_SMALL: u32 = 3;

/// The stack and scratch bounds of compiled code, from the one set of limits (`metasl_ir::limits`):
/// the stack of a chain of frames, the allowance per frame, the stack one frame gives its locals, the
/// size from which a local lives in scratch memory, and the scratch memory of one call.
pub use metasl_ir::limits::{
    FRAME_ALLOWANCE, MAX_FRAME_STACK_BYTES, MAX_SCRATCH_BYTES, MAX_STACK_BYTES,
    SCRATCH_THRESHOLD_BYTES,
};

/// The symbol of `f`'s entry, which out-of-line calls also call.
pub fn entry_symbol(f: FunctionId) -> String {
    format!("metasl_fn_{}", f.0)
}

/// The exported symbol of IR function `f`'s quad entry (four points in lock step, the blocks in the
/// quad layout: see [`QUAD_LANES`]).
pub fn quad_entry_symbol(f: FunctionId) -> String {
    format!("metasl_quad_{}", f.0)
}

/// Quad kernels' blocks (arguments, instance, state, state differentials) are the single-point
/// blocks with every 4-byte lane widened to four, lane `j` of the lane at offset `o` at `4 * o + 4 * j`
/// (8-byte pointers, the same in every lane, at `4 * o`): [`quad_offset`]; this constant names the
/// widening (the `quad_layout`). The size of a quad block is
/// four times the single-point block's.
pub const QUAD_LANES: usize = 4;

/// Where lane `j` of the 4-byte lane at single-point offset `offset` is in a quad block.
pub fn quad_offset(offset: usize, j: usize) -> usize {
    QUAD_LANES * offset + 4 * j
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
