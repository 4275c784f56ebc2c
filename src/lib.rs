//! MetaSL: compile MetaSL shaders and run them.
//!
//! This facade re-exports the embedding API ([`Engine`], [`Unit`], [`Instance`], [`StateBlock`]) and the
//! stages, and offers the front-end pipeline in one call ([`compile`], [`compile_expression`]). See
//! `ARCHITECTURE.md` for the code map.
//!
//! ```
//! use metasl::Value;
//! use metasl::ir::StateVar;
//!
//! let source = r#"
//!     shader Lambert {
//!       input:
//!         Color tint = Color(1, 0.5, 0.25, 1) { display_name("Tint"); };
//!       output:
//!         Color result;
//!       void main() { result = tint * saturate(dot(state::normal, -state::direction)); }
//!     };
//! "#;
//! let engine = metasl::Engine::new(metasl::EngineConfig::default())?;
//! let unit = engine.compile(source, "lambert.msl")?;
//! assert_eq!(unit.shaders()[0].inputs[0].name, "tint");
//! let mut shader = unit.instantiate("Lambert", &[("tint", Value::Floats(vec![1.0, 1.0, 1.0, 1.0]))])?;
//! let mut state = metasl::StateBlock::new();
//! state.set_float3(StateVar::Normal, [0.0, 0.0, 1.0]);
//! state.set_float3(StateVar::Direction, [0.0, 0.0, -1.0]);
//! shader.shade(&state)?;
//! assert_eq!(shader.get("result"), Some(Value::Floats(vec![1.0, 1.0, 1.0, 1.0])));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub use metasl_diagnostics as diagnostics;
pub use metasl_interp as interp;
pub use metasl_ir as ir;
pub use metasl_jit as jit;
pub use metasl_jit::{
    CallError, Engine, EngineConfig, FloatOutput, FunctionHandle, Instance, InterruptHandle,
    MathMode, MethodHandle, QUAD, QuadState, StateBatch, StateBlock, Texture, TextureHandle,
    TextureStore, Unit, Value,
};
pub use metasl_sema as sema;
pub use metasl_sema::pipeline::Source;
pub use metasl_syntax as syntax;

use metasl_diagnostics::{Diagnostic, FileId, SourceMap, has_errors};
use metasl_ir::{FunctionId, Module};
use metasl_sema::pipeline;
use metasl_syntax::{SourceLoader, parse_expression};
use std::path::PathBuf;

/// How to compile.
#[derive(Default)]
pub struct FrontendOptions {
    /// Folders searched for `#import` after the importing file's own folder.
    pub include_dirs: Vec<PathBuf>,
    /// Semantic-analysis options.
    pub sema: sema::Options,
}

/// Parses and checks a program: the validated module when there are no errors, plus all diagnostics
/// ([`sema::pipeline::front_end`]).
pub fn compile(
    sources: &mut SourceMap,
    source: Source<'_>,
    loader: &dyn SourceLoader,
    options: &FrontendOptions,
) -> (Option<Module>, Vec<Diagnostic>) {
    pipeline::front_end(
        sources,
        source,
        &options.include_dirs,
        loader,
        &options.sema,
    )
}

/// Compiles `expression` in the scope of a program's globals (functions, constants, types); `source`
/// may be `None` for an expression on its own. Returns the module and the function computing the
/// expression.
pub fn compile_expression(
    sources: &mut SourceMap,
    source: Option<Source<'_>>,
    expression: &str,
    loader: &dyn SourceLoader,
    options: &FrontendOptions,
) -> (Option<(Module, FunctionId)>, Vec<Diagnostic>) {
    let (program, mut diags) = match source {
        Some(source) => pipeline::load(sources, source, &options.include_dirs, loader),
        None => (Default::default(), Vec::new()),
    };
    let id: FileId = sources.add("<expression>", expression);
    let (expr, parse_diags) = parse_expression(id, expression);
    diags.extend(parse_diags);
    if has_errors(&diags) {
        return (None, diags);
    }
    let (result, more) = sema::analyze_with_expression(&program, &expr, &options.sema);
    diags.extend(more);
    (result, diags)
}
