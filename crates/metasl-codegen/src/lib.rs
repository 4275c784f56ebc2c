//! Cranelift back end of MetaSL: the groundwork the IR lowering builds on.
//!
//! - [`isa`]: the host target ISA (always via `cranelift_native`), codegen options and the
//!   detected [`isa::Features`] that decide instruction choice.
//! - [`width`]: [`width::Emit`], float code emitted once and instantiated at scalar `f32` or
//!   `f32x4` width, including the libcall-free rounding fallback.
//! - [`fastmath`]: inline polynomial transcendentals for fast mode, with stated and tested
//!   error bounds.
//! - [`precise`]: the libm import table and per-lane calls for precise mode.
//! - [`vecmath`]: precise mode at `f32x4` without libm calls: inline vector transcendentals
//!   within the same 2-ulp contract.
//! - [`jit`]: the only code that drives `cranelift-jit`; panicking paths are ruled out and
//!   reported as [`CodegenError`].
//! - [`kernel`]: array-map kernels over one operation, the harness of tests and benchmarks.
//! - [`abi`]: the entry ABI ([`abi::CallContext`], statuses, entry symbols and signatures, argument and
//!   instance blocks) and, in [`layout`] (`abi::layout`), the host layout of values.
//! - [`lower`]: the IR lowering of one entry; [`driver`]: defining a module's entries and the functions
//!   they call out of line, for the JIT and any other `cranelift_module::Module`.
//! - [`regions`]: alias regions for stack slots and host blocks, run on each lowered function before
//!   compiling.
//!
//! The library contains no `unsafe`: it produces code pointers, and calling them is the
//! caller's (runtime's or test's) responsibility.

pub mod abi;
pub mod driver;
pub mod error;
pub mod fastmath;
pub mod isa;
pub mod jit;
pub mod kernel;
pub mod lower;
pub mod precise;
pub mod regions;
pub mod vecmath;
pub mod width;

pub use abi::layout;
pub use error::{CodegenError, Result};
pub use isa::{CodegenOptions, Features, OptLevel, Purpose, RegallocAlgorithm, Target};
pub use lower::MathMode;
pub use width::{Emit, FloatCmp, Mask, Rounding, Width};
