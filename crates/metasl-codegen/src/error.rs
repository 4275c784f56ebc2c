//! The one error type of the back end.
//!
//! Cranelift reports failures through several unrelated types (`SetError`, `CodegenError`,
//! `ModuleError`, `&'static str` from `cranelift_native`) and, in a few places, by panicking. Every
//! public function of this crate folds them into [`CodegenError`] so callers handle one type, and
//! checks the panicking cases up front so they surface as values instead.

use thiserror::Error;

/// Result alias used throughout the crate.
pub type Result<T, E = CodegenError> = std::result::Result<T, E>;

/// Everything that can go wrong while building a target or compiling code.
#[derive(Debug, Error)]
pub enum CodegenError {
    /// The host could not be described to Cranelift (unknown architecture, support compiled out,
    /// or feature detection failed).
    #[error("host target is not supported by Cranelift: {0}")]
    UnsupportedHost(String),

    /// A Cranelift setting was rejected. This is a bug in this crate or a Cranelift API change.
    #[error("invalid Cranelift setting `{name} = {value}`: {reason}")]
    Setting {
        /// Setting name.
        name: String,
        /// Value that was attempted.
        value: String,
        /// Cranelift's explanation.
        reason: String,
    },

    /// The target is not usable for the requested purpose (for example a PIC target handed to
    /// the JIT, which `cranelift-jit` would answer with a panic).
    #[error("target mismatch: {0}")]
    TargetMismatch(String),

    /// Cranelift failed to compile a function: verifier errors, unsupported lowerings, limits.
    /// The message includes the pretty-printed function for verifier errors.
    #[error("compiling `{function}` failed: {message}")]
    Compile {
        /// Name of the function being compiled.
        function: String,
        /// Cranelift's message.
        message: String,
    },

    /// The compiled code references something that would only be resolved at finalize time,
    /// where `cranelift-jit` panics instead of returning an error: an unregistered import, a
    /// libcall (`floorf`, `fmaf`, ...) or a linker-known symbol.
    #[error("`{function}` references `{symbol}`, which is not registered with the JIT ({why})")]
    UnresolvedSymbol {
        /// Function containing the reference.
        function: String,
        /// The symbol or libcall name.
        symbol: String,
        /// Why it cannot be resolved.
        why: &'static str,
    },

    /// A function was declared but never defined, so finalizing would panic.
    #[error("function `{0}` was declared for definition but never defined")]
    Undefined(String),

    /// An error from `cranelift-module` (declaration clashes, memory allocation, ...).
    #[error("module error: {0}")]
    Module(#[from] Box<cranelift_module::ModuleError>),
}

impl From<cranelift_module::ModuleError> for CodegenError {
    fn from(e: cranelift_module::ModuleError) -> Self {
        CodegenError::Module(Box::new(e))
    }
}
