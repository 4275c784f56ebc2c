//! Hand-written recursive-descent parser from tokens to [`ast::File`](crate::ast::File).
//!
//! The parser never fails: it always returns a tree (with [`ExprKind::Error`] / [`StmtKind::Error`] where
//! the source was malformed) plus diagnostics, and it recovers at statement and item boundaries so one run
//! reports several mistakes. Real nesting is bounded by [`MAX_NESTING`]: deeper input gets one clear
//! error instead of a stack overflow. Chains are not nesting: left-associated binary operators, `else
//! if` chains, the `else` arms of chained `?:` and chained assignments are read in loops, so the
//! parser's recursion is bounded however long they are; the trees they make are as deep as they are
//! long, and the later passes that recurse over trees grow their stack on demand.
//!
//! The parser state, token access, error reporting and recovery, and the nesting bound live here;
//! each submodule is one `impl Parser` block: `declarations` (files, items, shaders, functions,
//! variable declarations and annotations), `types` (type names and array dimensions),
//! `statements` and `expressions` (precedence climbing, postfix and primary expressions).

mod declarations;
mod expressions;
mod statements;
mod types;

use crate::ast::*;
use crate::lexer::{Keyword, Punct, Token, TokenKind, describe};
use metasl_diagnostics::{Diagnostic, Span};

pub use metasl_limits::{MAX_ERRORS, MAX_NESTING};

pub(crate) struct Parser<'a> {
    tokens: Vec<Token>,
    pos: usize,
    text: &'a str,
    diags: Vec<Diagnostic>,
    errors: usize,
    depth: u32,
    /// Set when nesting overflowed or too many errors were seen: the rest of the file is skipped.
    gave_up: bool,
    /// Set after an invalid token (already reported by the lexer) was consumed: errors are not reported
    /// until the next statement or item, so one typo does not cascade.
    quiet: bool,
    /// Set while a declaration in a function or method body is parsed: there `T name(args)` is a
    /// constructor-style declaration (a body holds no prototypes).
    local_decl: bool,
}

impl<'a> Parser<'a> {
    pub(crate) fn new(text: &'a str, tokens: Vec<Token>, diags: Vec<Diagnostic>) -> Self {
        let errors = diags.iter().filter(|d| d.is_error()).count();
        Parser {
            tokens,
            pos: 0,
            text,
            diags,
            errors,
            depth: 0,
            gave_up: false,
            quiet: false,
            local_decl: false,
        }
    }

    pub(crate) fn finish(self) -> Vec<Diagnostic> {
        self.diags
    }

    // ---- token access -------------------------------------------------------------------------

    fn tok(&self) -> &Token {
        &self.tokens[self.pos.min(self.tokens.len() - 1)]
    }

    fn kind(&self) -> &TokenKind {
        &self.tok().kind
    }

    fn nth(&self, n: usize) -> &TokenKind {
        &self.tokens[(self.pos + n).min(self.tokens.len() - 1)].kind
    }

    fn span(&self) -> Span {
        self.tok().span
    }

    fn prev_span(&self) -> Span {
        if self.pos == 0 {
            self.span()
        } else {
            self.tokens[self.pos - 1].span
        }
    }

    fn at_eof(&self) -> bool {
        matches!(self.kind(), TokenKind::Eof)
    }

    /// Advances past the current token and gives its text: an identifier's name, a float's digits, a
    /// string's contents or an import's path (empty for other tokens).
    fn bump_text(&mut self) -> String {
        match self.bump().kind {
            TokenKind::Ident(text)
            | TokenKind::Str(text)
            | TokenKind::Float { text, .. }
            | TokenKind::Import { path: text, .. } => text,
            _ => String::new(),
        }
    }

    fn bump(&mut self) -> Token {
        let i = self.pos.min(self.tokens.len() - 1);
        if matches!(self.tokens[i].kind, TokenKind::Eof) {
            return self.tokens[i].clone();
        }
        self.pos += 1;
        // Moved out rather than cloned (an identifier's name is a `String`): the parser never moves back,
        // and behind the current token it looks only at spans.
        let kind = std::mem::replace(&mut self.tokens[i].kind, TokenKind::Error);
        Token {
            kind,
            span: self.tokens[i].span,
        }
    }

    fn is(&self, p: Punct) -> bool {
        matches!(self.kind(), TokenKind::Punct(q) if *q == p)
    }

    fn is_kw(&self, k: Keyword) -> bool {
        matches!(self.kind(), TokenKind::Keyword(q) if *q == k)
    }

    fn eat(&mut self, p: Punct) -> bool {
        if self.is(p) {
            self.bump();
            true
        } else {
            false
        }
    }

    fn eat_kw(&mut self, k: Keyword) -> bool {
        if self.is_kw(k) {
            self.bump();
            true
        } else {
            false
        }
    }

    fn ident_at(&self, n: usize) -> bool {
        matches!(self.nth(n), TokenKind::Ident(_))
    }

    fn is_ident(&self, name: &str) -> bool {
        matches!(self.kind(), TokenKind::Ident(s) if s == name)
    }

    // ---- errors -------------------------------------------------------------------------------

    fn error(&mut self, d: Diagnostic) {
        if self.gave_up || self.quiet {
            // Still count it, so callers know parsing went wrong and recover.
            self.errors += usize::from(self.quiet && !self.gave_up);
            return;
        }
        self.errors += 1;
        if self.errors > MAX_ERRORS {
            let span = d.span.unwrap_or_default();
            self.diags.push(
                Diagnostic::error(
                    format!("too many errors (more than {MAX_ERRORS}); stopping"),
                    span,
                )
                .with_span_label("giving up here"),
            );
            self.give_up();
            return;
        }
        self.diags.push(d);
    }

    fn give_up(&mut self) {
        self.gave_up = true;
        self.pos = self.tokens.len() - 1;
    }

    fn error_here(&mut self, expected: &str) {
        let found = describe(self.kind());
        let span = self.span();
        if matches!(self.kind(), TokenKind::Error) {
            // The lexer already reported this token.
            return;
        }
        self.error(
            Diagnostic::error(format!("expected {expected}, found {found}"), span)
                .with_span_label(format!("expected {expected}")),
        );
    }

    /// Expects punctuation `p`; reports at the current token when it is missing.
    fn expect(&mut self, p: Punct) -> bool {
        if self.eat(p) {
            return true;
        }
        self.error_here(&format!("`{}`", p.as_str()));
        false
    }

    /// Whether a line break separates the previous token from the current one.
    fn newline_before_current(&self) -> bool {
        let a = self.prev_span().end as usize;
        let b = self.span().start as usize;
        a <= b && b <= self.text.len() && self.text[a..b].contains('\n')
    }

    /// Expects `;` ending a statement or declaration. A missing `;` is reported just after the previous token;
    /// returns whether parsing may go on without skipping (the next token starts a new line).
    fn expect_semi(&mut self, what: &str) -> bool {
        if self.eat(Punct::Semi) {
            return true;
        }
        if matches!(self.kind(), TokenKind::Error) {
            return false;
        }
        let at = self.prev_span().end_point();
        let found = describe(self.kind());
        self.error(
            Diagnostic::error(format!("expected `;` after {what}, found {found}"), at)
                .with_span_label("add `;` here"),
        );
        self.newline_before_current() && !self.at_eof()
    }

    fn expect_ident(&mut self, what: &str) -> Ident {
        match self.kind() {
            TokenKind::Ident(_) => {
                let span = self.span();
                Ident {
                    name: self.bump_text(),
                    span,
                }
            }
            _ => {
                self.error_here(what);
                Ident {
                    name: String::new(),
                    span: self.span(),
                }
            }
        }
    }

    /// Skips to just after the next `;` or to the next `}` at the current brace level (not consumed).
    fn sync_stmt(&mut self) {
        let mut depth = 0i32;
        loop {
            match self.kind() {
                TokenKind::Eof => return,
                TokenKind::Punct(Punct::Semi) if depth == 0 => {
                    self.bump();
                    return;
                }
                TokenKind::Punct(Punct::LBrace) => depth += 1,
                TokenKind::Punct(Punct::RBrace) => {
                    if depth == 0 {
                        return;
                    }
                    depth -= 1;
                    if depth == 0 {
                        self.bump();
                        // A `};` closes a declaration; a `}` alone closes a block statement.
                        self.eat(Punct::Semi);
                        return;
                    }
                }
                _ => {}
            }
            self.bump();
        }
    }

    fn enter(&mut self) -> bool {
        self.depth += 1;
        if self.depth > MAX_NESTING {
            if !self.gave_up {
                let span = self.span();
                self.error(
                    Diagnostic::error(
                        format!("nesting is too deep (more than {MAX_NESTING} levels)"),
                        span,
                    )
                    .with_span_label("too deeply nested")
                    .with_note(
                        "the rest of the file is not checked; split the expression or block",
                    ),
                );
                self.give_up();
            }
            return false;
        }
        true
    }

    fn leave(&mut self) {
        self.depth -= 1;
    }
}
