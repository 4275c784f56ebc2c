//! The front-end pipeline in one call: load a program (its root source and every `#import`, read through
//! the caller's [`SourceLoader`]), then analyse it to a validated module. The facade's `metasl::compile`,
//! the JIT's `Engine::compile_with_imports` and the tests share it, so every path from source to IR
//! takes the same steps: no analysis after a load error, and the diagnostics of both stages in order.

use crate::{Options, analyze};
use metasl_diagnostics::{Diagnostic, SourceMap, has_errors};
use metasl_ir::Module;
use metasl_syntax::{Program, SourceLoader, load_program, load_program_from_source};
use std::path::{Path, PathBuf};

/// Where a program's root source comes from.
#[derive(Clone, Copy, Debug)]
pub enum Source<'a> {
    /// A file the loader reads.
    Path(&'a Path),
    /// Text given by the caller; the path names it (its folder is where relative imports start).
    Text(&'a Path, &'a str),
}

/// Loads a program: the root source and its imports, searched in the importing file's folder, then
/// `include_dirs`. The files are added to `sources`; the program is partial when there are errors.
pub fn load(
    sources: &mut SourceMap,
    source: Source<'_>,
    include_dirs: &[PathBuf],
    loader: &dyn SourceLoader,
) -> (Program, Vec<Diagnostic>) {
    match source {
        Source::Path(p) => load_program(sources, p, include_dirs, loader),
        Source::Text(p, text) => load_program_from_source(sources, p, text, include_dirs, loader),
    }
}

/// Loads and analyses a program: the validated module when there are no errors (it has passed
/// [`metasl_ir::validate()`]), plus every diagnostic of loading and analysis (warnings included). A
/// program that does not load cleanly is not analysed.
pub fn front_end(
    sources: &mut SourceMap,
    source: Source<'_>,
    include_dirs: &[PathBuf],
    loader: &dyn SourceLoader,
    options: &Options,
) -> (Option<Module>, Vec<Diagnostic>) {
    let (program, mut diags) = load(sources, source, include_dirs, loader);
    if has_errors(&diags) {
        return (None, diags);
    }
    let (module, mut more) = analyze(&program, options);
    program.note_expansions(sources, &mut more);
    diags.extend(more);
    (module, diags)
}
