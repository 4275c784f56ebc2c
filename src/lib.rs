//! MetaSL: compile MetaSL shaders and run them.
//!
//! This facade re-exports the stages a host uses. See `ARCHITECTURE.md` for the code map.

pub use metasl_diagnostics as diagnostics;
pub use metasl_interp as interp;
pub use metasl_ir as ir;
pub use metasl_sema as sema;
pub use metasl_syntax as syntax;
