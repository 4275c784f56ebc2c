//! The error types: [`Error`] for compiling, [`CallError`] for calls that could not be made or did not
//! complete.

use metasl_codegen::CodegenError;
use metasl_codegen::lower::{STATUS_BUDGET_EXHAUSTED, STATUS_INTERRUPTED};
use metasl_diagnostics::Diagnostic;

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
///
/// Equality compares a code-generation failure by its message ([`CodegenError`] has no equality of its
/// own).
#[derive(Debug, thiserror::Error)]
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
    /// The call would have spent more than its budget of this many units of work (function entries and
    /// loop iterations, [`crate::EngineConfig::budget`]) and was stopped; the interpreter's
    /// `InterpError::BudgetExhausted` is the same failure, with the same message.
    #[error("budget of {0} units exceeded (one per function entered and loop iteration)")]
    BudgetExhausted(u64),
    /// The unit's [`crate::InterruptHandle`] was set, and the call stopped at a check point (or did not
    /// start); the interpreter's `InterpError::Interrupted` is the same failure.
    #[error("interrupted")]
    Interrupted,
    /// Code generation of a function compiled on its first call (or of a specialised `main`, or a
    /// listing) failed.
    #[error("code generation failed: {0}")]
    Codegen(#[from] CodegenError),
    /// An earlier lazy compile of this unit panicked, so its code is no longer trusted.
    #[error("code generation failed: a lazy compile panicked")]
    LazyCompilePanicked,
    /// A function or method handle was used with a unit (or, for a method, an instance of a shader) other
    /// than the one it was looked up in.
    #[error("the {what} handle belongs to another unit or shader")]
    ForeignHandle {
        /// `function` or `method`.
        what: &'static str,
    },
    /// A texture named by an input could not be loaded.
    #[error("texture for input `{input}`: {message}")]
    Texture {
        /// The input.
        input: String,
        /// The loader's message (with the path).
        message: String,
    },
}

impl PartialEq for CallError {
    fn eq(&self, other: &CallError) -> bool {
        use CallError::*;
        match (self, other) {
            (NotFound { what: w1, name: n1 }, NotFound { what: w2, name: n2 }) => {
                w1 == w2 && n1 == n2
            }
            (BadArguments { name: n1, why: y1 }, BadArguments { name: n2, why: y2 }) => {
                n1 == n2 && y1 == y2
            }
            (BudgetExhausted(a), BudgetExhausted(b)) => a == b,
            (Interrupted, Interrupted) => true,
            (Codegen(a), Codegen(b)) => a.to_string() == b.to_string(),
            (LazyCompilePanicked, LazyCompilePanicked) => true,
            (ForeignHandle { what: a }, ForeignHandle { what: b }) => a == b,
            (
                Texture {
                    input: i1,
                    message: m1,
                },
                Texture {
                    input: i2,
                    message: m2,
                },
            ) => i1 == i2 && m1 == m2,
            _ => false,
        }
    }
}

/// The error for an entry's non-zero status (out of line: the per-point path only tests for zero).
#[cold]
#[inline(never)]
pub(crate) fn status_error(status: u32, budget: u64) -> CallError {
    match status {
        STATUS_BUDGET_EXHAUSTED => CallError::BudgetExhausted(budget),
        STATUS_INTERRUPTED => CallError::Interrupted,
        other => CallError::BadArguments {
            name: String::new(),
            why: format!("unexpected status {other}"),
        },
    }
}
