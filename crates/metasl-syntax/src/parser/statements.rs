//! Statements: blocks, declarations versus expression statements (with constructor-style
//! declarations `T name(args);`), control flow (`if`, loops, `switch`, jumps) and `return`.

use super::Parser;
use crate::ast::*;
use crate::lexer::{Keyword, Punct, TokenKind, describe};
use metasl_diagnostics::Diagnostic;

impl Parser<'_> {
    pub(super) fn parse_block(&mut self) -> Block {
        let start = self.span();
        self.expect(Punct::LBrace);
        let stmts = self.parse_stmts_until_brace(false);
        self.expect(Punct::RBrace);
        Block {
            stmts,
            span: start.to(self.prev_span()),
        }
    }

    /// Statements up to `}` (or, in a switch body, up to the next `case`/`default` label).
    fn parse_stmts_until_brace(&mut self, in_switch: bool) -> Vec<Stmt> {
        let mut stmts = Vec::new();
        while !self.is(Punct::RBrace) && !self.at_eof() {
            if in_switch && (self.is_kw(Keyword::Case) || self.is_kw(Keyword::Default)) {
                return stmts;
            }
            let before = self.pos;
            let s = self.parse_stmt();
            // A statement that recovered locally is kept; one that failed is skipped to its end.
            let failed = matches!(s.kind, StmtKind::Error);
            stmts.push(s);
            if failed {
                self.sync_stmt();
            }
            if self.pos == before {
                self.bump();
            }
        }
        stmts
    }

    fn is_decl_start(&self) -> bool {
        self.is_kw(Keyword::Const) || (self.ident_at(0) && self.ident_at(1))
    }

    /// A declaration in a body (a statement or a `for` initialiser).
    fn parse_local_decl(&mut self) -> Option<VarDecl> {
        let outer = std::mem::replace(&mut self.local_decl, true);
        let d = self.parse_var_decl(false);
        self.local_decl = outer;
        d
    }

    /// In a body, a declarator followed by `(`: `T name(args)` means `T name = T(args)`. Gives the
    /// initialiser `T(args)` (spanning `name(args)`), or `None` when this is not such a declarator.
    /// Arrays are refused: their initialiser is a `{...}` list.
    pub(super) fn parse_constructor_init(
        &mut self,
        ty: &TypeExpr,
        name: &Ident,
        dims: &[ArrayDim],
    ) -> Option<Expr> {
        if !self.local_decl || !self.is(Punct::LParen) {
            return None;
        }
        let open = self.bump().span;
        let args = self.parse_args();
        let span = name.span.to(self.prev_span());
        if !dims.is_empty() {
            self.error(
                Diagnostic::error(
                    format!(
                        "constructor-style initialisation of the array `{}`",
                        name.name
                    ),
                    open.to(self.prev_span()),
                )
                .with_span_label("an array cannot be constructed this way")
                .with_note(format!(
                    "write `{} {}[N] = {{ ... }};` with one value per element",
                    ty.name.name, name.name
                )),
            );
            return Some(Expr {
                kind: ExprKind::Error,
                span,
            });
        }
        let callee = Expr {
            kind: ExprKind::Name(ty.name.clone()),
            span: ty.name.span,
        };
        Some(Expr {
            kind: ExprKind::Call(Box::new(callee), args),
            span,
        })
    }

    fn parse_stmt(&mut self) -> Stmt {
        self.quiet = false;
        let start = self.span();
        if !self.enter() {
            return Stmt {
                kind: StmtKind::Error,
                span: start,
            };
        }
        let kind = self.parse_stmt_kind();
        self.leave();
        Stmt {
            kind,
            span: start.to(self.prev_span()),
        }
    }

    fn parse_stmt_kind(&mut self) -> StmtKind {
        match self.kind() {
            TokenKind::Punct(Punct::Semi) => {
                self.bump();
                StmtKind::Empty
            }
            TokenKind::Punct(Punct::LBrace) => StmtKind::Block(self.parse_block()),
            TokenKind::Keyword(Keyword::If) => self.parse_if(),
            TokenKind::Keyword(Keyword::While) => {
                self.bump();
                let cond = self.parse_paren_expr();
                StmtKind::While(cond, Box::new(self.parse_stmt()))
            }
            TokenKind::Keyword(Keyword::Do) => {
                self.bump();
                let body = Box::new(self.parse_stmt());
                if !self.eat_kw(Keyword::While) {
                    self.error_here("`while` after the `do` body");
                    return StmtKind::Error;
                }
                let cond = self.parse_paren_expr();
                if !self.expect_semi("`do ... while (...)`") {
                    return StmtKind::Error;
                }
                StmtKind::DoWhile(body, cond)
            }
            TokenKind::Keyword(Keyword::For) => self.parse_for(),
            TokenKind::Keyword(Keyword::Switch) => self.parse_switch(),
            TokenKind::Keyword(Keyword::Break) => {
                self.bump();
                if !self.expect_semi("`break`") {
                    return StmtKind::Error;
                }
                StmtKind::Break
            }
            TokenKind::Keyword(Keyword::Continue) => {
                self.bump();
                if !self.expect_semi("`continue`") {
                    return StmtKind::Error;
                }
                StmtKind::Continue
            }
            TokenKind::Keyword(Keyword::Return) => {
                self.bump();
                let value = if self.is(Punct::Semi) {
                    None
                } else {
                    Some(self.parse_expr())
                };
                if !self.expect_semi("`return`") {
                    return StmtKind::Error;
                }
                StmtKind::Return(value)
            }
            TokenKind::Import { .. } => {
                let span = self.span();
                self.error(
                    Diagnostic::error("import directive inside a body", span)
                        .with_span_label("imports stand between top-level declarations")
                        .with_note("move the `#import`/`#include` before the function or shader"),
                );
                self.bump();
                StmtKind::Empty
            }
            TokenKind::Keyword(Keyword::Case | Keyword::Default) => {
                let span = self.span();
                self.error(
                    Diagnostic::error("`case` label outside a `switch`", span)
                        .with_span_label("not in a switch"),
                );
                self.bump();
                StmtKind::Error
            }
            TokenKind::Keyword(Keyword::Else) => {
                let span = self.span();
                self.error(
                    Diagnostic::error("`else` without a matching `if`", span)
                        .with_span_label("no `if` before this"),
                );
                self.bump();
                StmtKind::Error
            }
            TokenKind::Ident(w)
                if w == "foreach" && matches!(self.nth(1), TokenKind::Punct(Punct::LParen)) =>
            {
                let span = self.span();
                self.error(
                    Diagnostic::error("`foreach` light loops are not supported", span)
                        .with_span_label("not supported")
                        .with_note("metasl has no light iterators; loop over lights the host passes as inputs"),
                );
                self.bump();
                self.parse_paren_expr();
                self.quiet = true;
                let _ = self.parse_stmt();
                StmtKind::Empty
            }
            _ if self.is_decl_start() => match self.parse_local_decl() {
                Some(d) => {
                    if !self.expect_semi("declaration") {
                        return StmtKind::Error;
                    }
                    StmtKind::Var(d)
                }
                None => StmtKind::Error,
            },
            _ => {
                let errors = self.errors;
                let e = self.parse_expr();
                if self.errors > errors {
                    return StmtKind::Error;
                }
                if !self.expect_semi("expression") {
                    return StmtKind::Error;
                }
                StmtKind::Expr(e)
            }
        }
    }

    /// `if (c) s [else s]`, at the `if`. An `else if` chain is read in a loop and built from the
    /// right, so however many branches it has it is one level of nesting; each branch's statement is
    /// a level, as any statement body is.
    fn parse_if(&mut self) -> StmtKind {
        // Per `if` of the chain: where it starts, its condition and its `then` statement.
        let mut branches = Vec::new();
        let mut else_ = None;
        loop {
            let start = self.span();
            self.bump();
            let cond = self.parse_paren_expr();
            let then = self.parse_stmt();
            branches.push((start, cond, then));
            if !self.eat_kw(Keyword::Else) {
                break;
            }
            if !self.is_kw(Keyword::If) {
                else_ = Some(self.parse_stmt());
                break;
            }
            // What `parse_stmt` would do on entering the `else`'s statement.
            self.quiet = false;
        }
        let end = self.prev_span();
        let (_, cond, then) = branches.remove(0);
        while let Some((start, cond, then)) = branches.pop() {
            else_ = Some(Stmt {
                kind: StmtKind::If(cond, Box::new(then), else_.map(Box::new)),
                span: start.to(end),
            });
        }
        StmtKind::If(cond, Box::new(then), else_.map(Box::new))
    }

    fn parse_paren_expr(&mut self) -> Expr {
        if !self.expect(Punct::LParen) {
            return Expr {
                kind: ExprKind::Error,
                span: self.span(),
            };
        }
        let e = self.parse_expr();
        self.expect(Punct::RParen);
        e
    }

    fn parse_for(&mut self) -> StmtKind {
        self.bump();
        if !self.expect(Punct::LParen) {
            return StmtKind::Error;
        }
        let init = if self.eat(Punct::Semi) {
            None
        } else {
            let start = self.span();
            let kind = if self.is_decl_start() {
                match self.parse_local_decl() {
                    Some(d) => StmtKind::Var(d),
                    None => return StmtKind::Error,
                }
            } else {
                StmtKind::Expr(self.parse_expr())
            };
            if !self.expect(Punct::Semi) {
                return StmtKind::Error;
            }
            Some(Box::new(Stmt {
                kind,
                span: start.to(self.prev_span()),
            }))
        };
        let cond = if self.is(Punct::Semi) {
            None
        } else {
            Some(self.parse_expr())
        };
        if !self.expect(Punct::Semi) {
            return StmtKind::Error;
        }
        let step = if self.is(Punct::RParen) {
            None
        } else {
            Some(self.parse_expr())
        };
        if !self.expect(Punct::RParen) {
            return StmtKind::Error;
        }
        let body = Box::new(self.parse_stmt());
        StmtKind::For {
            init,
            cond,
            step,
            body,
        }
    }

    fn parse_switch(&mut self) -> StmtKind {
        self.bump();
        let selector = self.parse_paren_expr();
        if !self.expect(Punct::LBrace) {
            return StmtKind::Error;
        }
        let mut cases: Vec<SwitchCase> = Vec::new();
        while !self.is(Punct::RBrace) && !self.at_eof() {
            let before = self.pos;
            if self.is_kw(Keyword::Case) || self.is_kw(Keyword::Default) {
                let start = self.span();
                let mut labels = Vec::new();
                while self.is_kw(Keyword::Case) || self.is_kw(Keyword::Default) {
                    if self.eat_kw(Keyword::Case) {
                        labels.push(Some(self.parse_ternary()));
                    } else {
                        self.bump();
                        labels.push(None);
                    }
                    if !self.expect(Punct::Colon) {
                        self.sync_stmt();
                    }
                }
                let span = start.to(self.prev_span());
                let body = self.parse_stmts_until_brace(true);
                cases.push(SwitchCase { labels, body, span });
            } else {
                let span = self.span();
                let found = describe(self.kind());
                self.error(
                    Diagnostic::error(format!("expected `case` or `default`, found {found}"), span)
                        .with_span_label("statements in a switch must follow a label"),
                );
                self.sync_stmt();
            }
            if self.pos == before {
                self.bump();
            }
        }
        self.expect(Punct::RBrace);
        StmtKind::Switch(selector, cases)
    }
}
