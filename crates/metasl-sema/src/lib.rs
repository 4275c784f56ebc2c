//! Semantic analysis: MetaSL syntax trees to a validated typed IR.
//!
//! The only producer of [`metasl_ir::Module`] from source, and the home of every user-facing semantic
//! error: name resolution (scopes, globals, shader inputs/outputs/members, `state::` variables, `bsdf::`
//! flags, `WAVELENGTH_MIN`/`WAVELENGTH_MAX`), type checking of every expression and statement, implicit
//! conversions and overload resolution ([`types`], [`overload`]), l-value rules, return paths,
//! `break`/`continue` placement, recursion, input defaults and annotations.
//!
//! **Invariant:** a module is returned only when there are no errors, and it has passed
//! [`metasl_ir::validate`] (a validation failure is reported as an internal error, never a panic).
//!
//! Modules, each using only those before it (no two import each other):
//! 1. [`types`]: type names, implicit conversions, operator typing;
//! 2. [`consts`] and [`overload`]: constant folding and overload resolution, both over [`types`];
//! 3. `context`: [`Options`] and what the whole analysis shares (global tables, the module being
//!    built, the diagnostics sink);
//! 4. `body`: lowering of one body to IR (its submodules are `impl` blocks of one lowering state);
//! 5. `analyze`: the global pass, which declares everything and lowers every body through `body`
//!    (its child `analyze::shaders`: inheritance, shader-scoped types, `shader_type`, `Brdf` outputs);
//! 6. this root: the public entry points, which call `analyze`;
//! 7. [`pipeline`]: loading with imports, then analysis through the root's entry points.

mod analyze;
mod body;
pub mod consts;
mod context;
pub mod overload;
pub mod pipeline;
pub mod types;

pub use context::{EVAL_FUNCTION, Options};
use metasl_diagnostics::Diagnostic;
use metasl_ir::{FunctionId, Module};
use metasl_syntax::{Program, ast};

/// Analyses a whole program. Returns the module when there are no errors, plus all diagnostics
/// (warnings included).
pub fn analyze(program: &Program, options: &Options) -> (Option<Module>, Vec<Diagnostic>) {
    let (module, _, diags) = analyze::run(program, None, options);
    (module, diags)
}

/// Analyses a program plus a standalone expression evaluated in the scope of its globals (what
/// `metaslc eval` runs). The expression becomes a global function with no parameters, whose id is
/// returned with the module.
pub fn analyze_with_expression(
    program: &Program,
    expr: &ast::Expr,
    options: &Options,
) -> (Option<(Module, FunctionId)>, Vec<Diagnostic>) {
    let (module, eval, diags) = analyze::run(program, Some(expr), options);
    (module.zip(eval), diags)
}
