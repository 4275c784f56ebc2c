//! MetaSL source text to syntax tree.
//!
//! - [`lexer`]: tokens, literals, directives (`#import`/`#include`, `#define`, `#undef`);
//! - [`preprocess`]: object-like macros applied to a file's tokens, with the macros of its imports;
//! - [`parser`]: recovering recursive descent, precedence per the dialect (section 3);
//! - [`ast`]: the tree, with spans and no semantics;
//! - [`program`]: a root file plus its imports, loaded through a caller-provided [`SourceLoader`];
//! - [`dump`]: a stable text form of the tree for tests.
//!
//! **Invariant:** parsing never fails and never panics: every entry point returns a tree plus
//! diagnostics. Real nesting is bounded by [`MAX_NESTING`] (chains of operators, `else if` and
//! assignments are not nesting, and are parsed in loops); the limits live in `metasl-limits`, which
//! every stage sees. This crate knows nothing of types, the IR or Cranelift, and does no I/O.

pub mod ast;
pub mod dump;
pub mod lexer;
pub mod parser;
pub mod preprocess;
pub mod program;

pub use parser::{MAX_ERRORS, MAX_NESTING};
pub use preprocess::{MAX_MACRO_DEPTH, MAX_MACRO_STEPS};
pub use program::{
    MAX_SOURCE_BYTES, NoImports, ParsedFile, Program, SourceLoader, decode_source, load_program,
    load_program_from_source,
};

use metasl_diagnostics::{Diagnostic, FileId};

/// Parses one file's text, with its own macros (imports are not read: they bring none).
pub fn parse_text(file: FileId, text: &str) -> (ast::File, Vec<Diagnostic>) {
    let mut diags = Vec::new();
    let tokens = lexer::lex(file, text, &mut diags);
    let pre = preprocess::preprocess(tokens, &mut |_| None, &mut diags);
    let (ast, mut diags) = parse_tokens(text, pre.tokens, diags);
    let line = |s: metasl_diagnostics::Span| {
        let before = text.get(..s.start as usize).unwrap_or(text);
        format!("line {}", before.matches('\n').count() + 1)
    };
    preprocess::note_expansions(&mut diags, &pre.expansions, &line);
    (ast, diags)
}

/// Parses a file's preprocessed tokens; `diags` holds what the lexer and the preprocessor reported.
/// The diagnostics come back in source order.
pub(crate) fn parse_tokens(
    text: &str,
    tokens: Vec<lexer::Token>,
    diags: Vec<Diagnostic>,
) -> (ast::File, Vec<Diagnostic>) {
    let mut p = parser::Parser::new(text, tokens, diags);
    let ast = p.parse_file();
    (ast, sorted(p.finish()))
}

/// Parses a standalone expression (for `metaslc eval`); trailing tokens are an error.
pub fn parse_expression(file: FileId, text: &str) -> (ast::Expr, Vec<Diagnostic>) {
    let mut diags = Vec::new();
    let tokens = lexer::lex(file, text, &mut diags);
    let mut p = parser::Parser::new(text, tokens, diags);
    let e = p.parse_standalone_expr();
    (e, sorted(p.finish()))
}

/// Lexer and parser diagnostics in source order.
fn sorted(mut diags: Vec<Diagnostic>) -> Vec<Diagnostic> {
    diags.sort_by_key(|d| d.span.map(|s| (s.file, s.start)));
    diags
}
