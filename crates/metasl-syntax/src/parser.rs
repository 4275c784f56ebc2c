//! Hand-written recursive-descent parser from tokens to [`ast::File`](crate::ast::File).
//!
//! The parser never fails: it always returns a tree (with [`ExprKind::Error`] / [`StmtKind::Error`] where
//! the source was malformed) plus diagnostics, and it recovers at statement and item boundaries so one run
//! reports several mistakes. Nesting is bounded by [`MAX_NESTING`]: deeper input gets one clear error
//! instead of a stack overflow, and every later pass that recurses over the tree inherits the bound.

use crate::ast::*;
use crate::lexer::{Keyword, Punct, Token, TokenKind, describe};
use metasl_diagnostics::{Diagnostic, Span};

/// The deepest nesting of expressions and statements the parser accepts.
pub const MAX_NESTING: u32 = 200;

/// After this many errors in one file the parser stops reporting.
pub const MAX_ERRORS: usize = 50;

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
}

type Prec = u8;

/// Whether a name is probably a type (a built-in type name, or capitalised as MetaSL types are), to tell
/// "parameter without a name" from "parameter without a type".
fn looks_like_type(name: &str) -> bool {
    const BUILTIN: [&str; 8] = [
        "bool",
        "int",
        "float",
        "half",
        "double",
        "void",
        "texture",
        "Bsdf_components",
    ];
    name.starts_with(|c: char| c.is_ascii_uppercase())
        || BUILTIN.iter().any(|b| name.starts_with(b))
}

fn binary_op(p: Punct) -> Option<(BinaryOp, Prec)> {
    Some(match p {
        Punct::OrOr => (BinaryOp::Or, 1),
        Punct::CaretCaret => (BinaryOp::Xor, 2),
        Punct::AndAnd => (BinaryOp::And, 3),
        Punct::Pipe => (BinaryOp::BitOr, 4),
        Punct::Caret => (BinaryOp::BitXor, 5),
        Punct::Amp => (BinaryOp::BitAnd, 6),
        Punct::EqEq => (BinaryOp::Eq, 7),
        Punct::NotEq => (BinaryOp::Ne, 7),
        Punct::Lt => (BinaryOp::Lt, 8),
        Punct::LtEq => (BinaryOp::Le, 8),
        Punct::Gt => (BinaryOp::Gt, 8),
        Punct::GtEq => (BinaryOp::Ge, 8),
        Punct::Shl => (BinaryOp::Shl, 9),
        Punct::Shr => (BinaryOp::Shr, 9),
        Punct::Plus => (BinaryOp::Add, 10),
        Punct::Minus => (BinaryOp::Sub, 10),
        Punct::Star => (BinaryOp::Mul, 11),
        Punct::Slash => (BinaryOp::Div, 11),
        Punct::Percent => (BinaryOp::Rem, 11),
        _ => return None,
    })
}

fn assign_op(p: Punct) -> Option<Option<BinaryOp>> {
    Some(match p {
        Punct::Assign => None,
        Punct::PlusAssign => Some(BinaryOp::Add),
        Punct::MinusAssign => Some(BinaryOp::Sub),
        Punct::StarAssign => Some(BinaryOp::Mul),
        Punct::SlashAssign => Some(BinaryOp::Div),
        Punct::PercentAssign => Some(BinaryOp::Rem),
        Punct::AmpAssign => Some(BinaryOp::BitAnd),
        Punct::PipeAssign => Some(BinaryOp::BitOr),
        Punct::CaretAssign => Some(BinaryOp::BitXor),
        Punct::ShlAssign => Some(BinaryOp::Shl),
        Punct::ShrAssign => Some(BinaryOp::Shr),
        _ => return None,
    })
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

    // ---- items --------------------------------------------------------------------------------

    pub(crate) fn parse_file(&mut self) -> File {
        let mut items = Vec::new();
        while !self.at_eof() {
            let start = self.pos;
            self.quiet = false;
            match self.parse_item() {
                Some(item) => items.push(item),
                None => self.sync_item(),
            }
            if self.pos == start && !self.at_eof() {
                self.bump();
            }
        }
        File { items }
    }

    fn sync_item(&mut self) {
        // Stop at a token that can start an item at brace depth 0.
        let mut depth = 0i32;
        loop {
            match self.kind() {
                TokenKind::Eof => return,
                TokenKind::Punct(Punct::LBrace) => depth += 1,
                TokenKind::Punct(Punct::RBrace) => {
                    depth -= 1;
                    if depth <= 0 {
                        self.bump();
                        self.eat(Punct::Semi);
                        return;
                    }
                }
                TokenKind::Punct(Punct::Semi) if depth <= 0 => {
                    self.bump();
                    return;
                }
                TokenKind::Keyword(
                    Keyword::Shader
                    | Keyword::Bsdf
                    | Keyword::Technique
                    | Keyword::Struct
                    | Keyword::Enum
                    | Keyword::Typedef,
                )
                | TokenKind::Import { .. }
                    if depth <= 0 =>
                {
                    return;
                }
                _ => {}
            }
            self.bump();
        }
    }

    fn parse_item(&mut self) -> Option<Item> {
        let start = self.span();
        match self.kind() {
            &TokenKind::Import { angle, .. } => Some(Item::Import(Import {
                path: self.bump_text(),
                angle,
                span: start,
            })),
            TokenKind::Keyword(Keyword::Struct) => self.parse_struct().map(Item::Struct),
            TokenKind::Keyword(Keyword::Enum) => self.parse_enum().map(Item::Enum),
            TokenKind::Keyword(Keyword::Typedef) => self.parse_typedef().map(Item::Typedef),
            TokenKind::Keyword(k @ (Keyword::Shader | Keyword::Bsdf | Keyword::Technique)) => {
                let kind = match k {
                    Keyword::Shader => ShaderKind::Shader,
                    Keyword::Bsdf => ShaderKind::Bsdf,
                    _ => ShaderKind::Technique,
                };
                self.parse_shader(kind).map(Item::Shader)
            }
            TokenKind::Keyword(Keyword::Const) | TokenKind::Ident(_) => {
                if !self.is_kw(Keyword::Const)
                    && self.ident_at(1)
                    && matches!(self.nth(2), TokenKind::Punct(Punct::LParen))
                {
                    return self.parse_function().map(Item::Function);
                }
                let decl = self.parse_var_decl(true)?;
                if !self.expect_semi("declaration") {
                    self.sync_stmt();
                }
                Some(Item::Var(decl))
            }
            TokenKind::Error => {
                self.bump();
                None
            }
            _ => {
                let found = describe(self.kind());
                self.error(
                    Diagnostic::error(format!("expected a declaration, found {found}"), start)
                        .with_span_label(
                            "expected a function, `const`, `struct`, `enum`, `typedef` or `shader`",
                        ),
                );
                None
            }
        }
    }

    fn parse_type(&mut self) -> TypeExpr {
        TypeExpr {
            name: self.expect_ident("a type name"),
        }
    }

    fn parse_dims(&mut self) -> Vec<ArrayDim> {
        let mut dims = Vec::new();
        while self.is(Punct::LBracket) {
            let start = self.bump().span;
            let size = if self.is(Punct::RBracket) {
                None
            } else {
                Some(self.parse_expr())
            };
            self.expect(Punct::RBracket);
            dims.push(ArrayDim {
                size,
                span: start.to(self.prev_span()),
            });
        }
        dims
    }

    fn parse_struct(&mut self) -> Option<StructDef> {
        let start = self.bump().span;
        let name = self.expect_ident("a struct name");
        if !self.expect(Punct::LBrace) {
            return None;
        }
        let mut fields = Vec::new();
        while !self.is(Punct::RBrace) && !self.at_eof() {
            let before = self.pos;
            let errors = self.errors;
            if let Some(d) = self.parse_var_decl(false) {
                fields.push(d);
                if !self.expect_semi("field") {
                    self.sync_stmt();
                }
            } else if self.errors > errors {
                self.sync_stmt();
            }
            if self.pos == before {
                self.bump();
            }
        }
        self.expect(Punct::RBrace);
        self.expect_semi("struct declaration");
        Some(StructDef {
            name,
            fields,
            span: start.to(self.prev_span()),
        })
    }

    fn parse_enum(&mut self) -> Option<EnumDef> {
        let start = self.bump().span;
        let name = self.expect_ident("an enum name");
        if !self.expect(Punct::LBrace) {
            return None;
        }
        let mut variants = Vec::new();
        while !self.is(Punct::RBrace) && !self.at_eof() {
            let v = self.expect_ident("an enumerator name");
            if v.name.is_empty() {
                return None;
            }
            let value = if self.eat(Punct::Assign) {
                Some(self.parse_ternary())
            } else {
                None
            };
            variants.push((v, value));
            if !self.eat(Punct::Comma) {
                break;
            }
        }
        self.expect(Punct::RBrace);
        self.expect_semi("enum declaration");
        Some(EnumDef {
            name,
            variants,
            span: start.to(self.prev_span()),
        })
    }

    fn parse_typedef(&mut self) -> Option<TypedefDef> {
        let start = self.bump().span;
        let ty = self.parse_type();
        let name = self.expect_ident("the new type name");
        let dims = self.parse_dims();
        if name.name.is_empty() {
            return None;
        }
        self.expect_semi("typedef");
        Some(TypedefDef {
            ty,
            name,
            dims,
            span: start.to(self.prev_span()),
        })
    }

    fn parse_shader(&mut self, kind: ShaderKind) -> Option<ShaderDef> {
        let start = self.bump().span;
        let name = self.expect_ident("a name");
        if name.name.is_empty() {
            return None;
        }
        let base = if self.eat(Punct::Colon) {
            Some(self.expect_ident("a base name"))
        } else {
            None
        };
        if !self.expect(Punct::LBrace) {
            return None;
        }
        let mut members = Vec::new();
        let mut section = Section::Member;
        while !self.is(Punct::RBrace) && !self.at_eof() {
            let before = self.pos;
            // Section labels: `input:`, `output:`, `member:`.
            if let TokenKind::Ident(word) = self.kind()
                && matches!(self.nth(1), TokenKind::Punct(Punct::Colon))
            {
                if let Some(next) = match word.as_str() {
                    "input" => Some(Section::Input),
                    "output" => Some(Section::Output),
                    "member" => Some(Section::Member),
                    _ => None,
                } {
                    section = next;
                } else {
                    let span = self.span();
                    self.error(
                        Diagnostic::error(format!("unknown section label `{word}:`"), span)
                            .with_span_label("expected `input:`, `output:` or `member:`"),
                    );
                }
                self.bump();
                self.bump();
                continue;
            }
            if self.ident_at(0)
                && self.ident_at(1)
                && matches!(self.nth(2), TokenKind::Punct(Punct::LParen))
            {
                match self.parse_function() {
                    Some(f) => members.push(ShaderMember::Method(f)),
                    None => self.sync_stmt(),
                }
                section = Section::Member;
            } else if let Some(d) = self.parse_var_decl(true) {
                members.push(ShaderMember::Var(section, d));
                if !self.expect_semi("declaration") {
                    self.sync_stmt();
                }
            } else {
                self.sync_stmt();
            }
            if self.pos == before {
                self.bump();
            }
        }
        self.expect(Punct::RBrace);
        let annotations = if self.is(Punct::LBrace) {
            self.parse_annotations()
        } else {
            Vec::new()
        };
        self.expect_semi(&format!("the declaration of `{}`", name.name));
        Some(ShaderDef {
            kind,
            name,
            base,
            members,
            annotations,
            span: start.to(self.prev_span()),
        })
    }

    fn parse_annotations(&mut self) -> Vec<Annotation> {
        self.bump(); // `{`
        let mut out = Vec::new();
        while !self.is(Punct::RBrace) && !self.at_eof() {
            if self.eat(Punct::Semi) {
                continue;
            }
            let name = self.expect_ident("an annotation name");
            if name.name.is_empty() {
                self.sync_stmt();
                continue;
            }
            let mut args = Vec::new();
            if self.eat(Punct::LParen) {
                args = self.parse_args();
            }
            let span = name.span.to(self.prev_span());
            out.push(Annotation { name, args, span });
            if !self.is(Punct::RBrace) && !self.expect_semi("annotation") {
                self.sync_stmt();
            }
        }
        self.expect(Punct::RBrace);
        out
    }

    fn parse_function(&mut self) -> Option<FunctionDef> {
        let ret = self.parse_type();
        let name = self.expect_ident("a function name");
        let start = ret.name.span;
        self.expect(Punct::LParen);
        let mut params = Vec::new();
        if !self.is(Punct::RParen) {
            // `f(void)` is an empty parameter list.
            if self.is_ident("void") && matches!(self.nth(1), TokenKind::Punct(Punct::RParen)) {
                self.bump();
            } else {
                loop {
                    if let Some(p) = self.parse_param() {
                        params.push(p);
                    } else {
                        return None;
                    }
                    if !self.eat(Punct::Comma) {
                        break;
                    }
                }
            }
        }
        if !self.expect(Punct::RParen) {
            return None;
        }
        let body = if self.eat(Punct::Semi) {
            None
        } else if self.is(Punct::LBrace) {
            Some(self.parse_block())
        } else {
            self.error_here("`{` or `;`");
            return None;
        };
        Some(FunctionDef {
            ret,
            name,
            params,
            body,
            span: start.to(self.prev_span()),
        })
    }

    fn parse_param(&mut self) -> Option<Param> {
        let start = self.span();
        let (mode, explicit_mode) = if self.eat_kw(Keyword::In) {
            (ParamMode::In, true)
        } else if self.eat_kw(Keyword::Out) {
            (ParamMode::Out, true)
        } else if self.eat_kw(Keyword::Inout) {
            (ParamMode::InOut, true)
        } else {
            (ParamMode::In, false)
        };
        let is_const = self.eat_kw(Keyword::Const);
        let ty = self.parse_type();
        if ty.name.name.is_empty() {
            return None;
        }
        if matches!(self.kind(), TokenKind::Punct(Punct::Comma | Punct::RParen))
            && !looks_like_type(&ty.name.name)
        {
            // `f(float a, b)`: `b` was read as the type.
            self.error(
                Diagnostic::error(
                    format!("parameter `{}` needs a type", ty.name.name),
                    ty.name.span,
                )
                .with_span_label("write the type before the name, e.g. `float b`"),
            );
            return None;
        }
        let name = self.expect_ident("a parameter name");
        if name.name.is_empty() {
            return None;
        }
        let dims = self.parse_dims();
        Some(Param {
            mode,
            explicit_mode,
            is_const,
            ty,
            name,
            dims,
            span: start.to(self.prev_span()),
        })
    }

    /// `[const] Type declarator, declarator...` (without the `;`).
    fn parse_var_decl(&mut self, allow_annotations: bool) -> Option<VarDecl> {
        let start = self.span();
        let is_const = self.eat_kw(Keyword::Const);
        let ty = self.parse_type();
        if ty.name.name.is_empty() {
            return None;
        }
        let mut declarators = Vec::new();
        loop {
            let name = self.expect_ident("a variable name");
            if name.name.is_empty() {
                return None;
            }
            let dims = self.parse_dims();
            let init = if self.eat(Punct::Assign) {
                Some(self.parse_assign())
            } else {
                None
            };
            let annotations = if allow_annotations && self.is(Punct::LBrace) {
                self.parse_annotations()
            } else {
                Vec::new()
            };
            let span = name.span.to(self.prev_span());
            declarators.push(Declarator {
                name,
                dims,
                init,
                annotations,
                span,
            });
            if !self.eat(Punct::Comma) {
                break;
            }
        }
        Some(VarDecl {
            is_const,
            ty,
            declarators,
            span: start.to(self.prev_span()),
        })
    }

    // ---- statements ---------------------------------------------------------------------------

    fn parse_block(&mut self) -> Block {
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
            TokenKind::Keyword(Keyword::If) => {
                self.bump();
                let cond = self.parse_paren_expr();
                let then = Box::new(self.parse_stmt());
                let else_ = if self.eat_kw(Keyword::Else) {
                    Some(Box::new(self.parse_stmt()))
                } else {
                    None
                };
                StmtKind::If(cond, then, else_)
            }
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
            _ if self.is_decl_start() => match self.parse_var_decl(false) {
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
                match self.parse_var_decl(false) {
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

    // ---- expressions --------------------------------------------------------------------------

    pub(crate) fn parse_expr(&mut self) -> Expr {
        self.parse_assign()
    }

    fn error_expr(&self) -> Expr {
        Expr {
            kind: ExprKind::Error,
            span: self.span(),
        }
    }

    fn parse_assign(&mut self) -> Expr {
        if !self.enter() {
            return self.error_expr();
        }
        let lhs = self.parse_ternary();
        let result = match self.kind() {
            TokenKind::Punct(p) if assign_op(*p).is_some() => {
                let op = assign_op(*p).flatten();
                self.bump();
                let rhs = self.parse_assign();
                let span = lhs.span.to(rhs.span);
                Expr {
                    kind: ExprKind::Assign(op, Box::new(lhs), Box::new(rhs)),
                    span,
                }
            }
            _ => lhs,
        };
        self.leave();
        result
    }

    fn parse_ternary(&mut self) -> Expr {
        let cond = self.parse_binary(1);
        if !self.is(Punct::Question) {
            return cond;
        }
        if !self.enter() {
            return self.error_expr();
        }
        self.bump();
        let then = self.parse_assign();
        self.expect(Punct::Colon);
        let else_ = self.parse_ternary();
        self.leave();
        let span = cond.span.to(else_.span);
        Expr {
            kind: ExprKind::Ternary(Box::new(cond), Box::new(then), Box::new(else_)),
            span,
        }
    }

    fn parse_binary(&mut self, min_prec: Prec) -> Expr {
        let mut lhs = self.parse_unary();
        let depth_before = self.depth;
        while let Some((op, prec)) = match self.kind() {
            TokenKind::Punct(p) => binary_op(*p).filter(|x| x.1 >= min_prec),
            _ => None,
        } {
            // Each operator of a left-associative chain nests the tree one level deeper.
            if !self.enter() {
                break;
            }
            self.bump();
            let rhs = self.parse_binary(prec + 1);
            let span = lhs.span.to(rhs.span);
            lhs = Expr {
                kind: ExprKind::Binary(op, Box::new(lhs), Box::new(rhs)),
                span,
            };
        }
        self.depth = depth_before;
        lhs
    }

    fn parse_unary(&mut self) -> Expr {
        let op = match self.kind() {
            TokenKind::Punct(Punct::Minus) => UnaryOp::Neg,
            TokenKind::Punct(Punct::Plus) => UnaryOp::Plus,
            TokenKind::Punct(Punct::Bang) => UnaryOp::Not,
            TokenKind::Punct(Punct::Tilde) => UnaryOp::BitNot,
            TokenKind::Punct(Punct::PlusPlus) => UnaryOp::PreInc,
            TokenKind::Punct(Punct::MinusMinus) => UnaryOp::PreDec,
            _ => return self.parse_postfix(),
        };
        if !self.enter() {
            return self.error_expr();
        }
        let start = self.bump().span;
        let arg = self.parse_unary();
        self.leave();
        let span = start.to(arg.span);
        Expr {
            kind: ExprKind::Unary(op, Box::new(arg)),
            span,
        }
    }

    fn parse_args(&mut self) -> Vec<Expr> {
        let mut args = Vec::new();
        if self.eat(Punct::RParen) {
            return args;
        }
        loop {
            args.push(self.parse_assign());
            if self.eat(Punct::Comma) {
                continue;
            }
            self.expect(Punct::RParen);
            break;
        }
        args
    }

    fn parse_postfix(&mut self) -> Expr {
        #[derive(Clone, Copy)]
        enum Op {
            Member,
            Index,
            Call,
            Inc,
            Dec,
        }
        let mut e = self.parse_primary();
        let depth_before = self.depth;
        loop {
            let op = match self.kind() {
                TokenKind::Punct(Punct::Dot) => Op::Member,
                TokenKind::Punct(Punct::LBracket) => Op::Index,
                TokenKind::Punct(Punct::LParen) => Op::Call,
                TokenKind::Punct(Punct::PlusPlus) => Op::Inc,
                TokenKind::Punct(Punct::MinusMinus) => Op::Dec,
                _ => break,
            };
            // Each postfix operator nests the tree one level deeper.
            if !self.enter() {
                break;
            }
            self.bump();
            let base_span = e.span;
            let base = Box::new(std::mem::replace(
                &mut e,
                Expr {
                    kind: ExprKind::Error,
                    span: base_span,
                },
            ));
            let kind = match op {
                Op::Member => {
                    let field = self.expect_ident("a field or swizzle name after `.`");
                    ExprKind::Member(base, field)
                }
                Op::Index => {
                    let index = self.parse_expr();
                    self.expect(Punct::RBracket);
                    ExprKind::Index(base, Box::new(index))
                }
                Op::Call => ExprKind::Call(base, self.parse_args()),
                Op::Inc => ExprKind::Unary(UnaryOp::PostInc, base),
                Op::Dec => ExprKind::Unary(UnaryOp::PostDec, base),
            };
            e = Expr {
                kind,
                span: base_span.to(self.prev_span()),
            };
        }
        self.depth = depth_before;
        e
    }

    fn parse_primary(&mut self) -> Expr {
        let start = self.span();
        let kind = match self.kind() {
            &TokenKind::Int { value, decimal } => {
                self.bump();
                ExprKind::Int { value, decimal }
            }
            &TokenKind::Float { suffix, .. } => ExprKind::Float {
                text: self.bump_text(),
                suffix,
            },
            TokenKind::Keyword(Keyword::True) => {
                self.bump();
                ExprKind::Bool(true)
            }
            TokenKind::Keyword(Keyword::False) => {
                self.bump();
                ExprKind::Bool(false)
            }
            TokenKind::Str(_) => {
                let mut s = self.bump_text();
                // Adjacent string literals concatenate, as in C.
                while let TokenKind::Str(_) = self.kind() {
                    let more = self.bump_text();
                    s.push_str(&more);
                }
                ExprKind::Str(s)
            }
            TokenKind::Ident(name)
                if name == "state"
                    && matches!(self.nth(1), TokenKind::Punct(Punct::ColonColon)) =>
            {
                self.bump();
                self.bump();
                ExprKind::State(self.expect_ident("a state variable name after `state::`"))
            }
            TokenKind::Keyword(Keyword::Bsdf)
                if matches!(self.nth(1), TokenKind::Punct(Punct::ColonColon)) =>
            {
                self.bump();
                self.bump();
                ExprKind::BsdfFlag(self.expect_ident("a component name after `bsdf::`"))
            }
            TokenKind::Ident(_) => {
                let span = self.span();
                ExprKind::Name(Ident {
                    name: self.bump_text(),
                    span,
                })
            }
            TokenKind::Punct(Punct::LParen) => {
                if !self.enter() {
                    return self.error_expr();
                }
                self.bump();
                let inner = self.parse_expr();
                self.expect(Punct::RParen);
                self.leave();
                // Keep the parenthesised span so diagnostics underline what the author wrote.
                return Expr {
                    kind: inner.kind,
                    span: start.to(self.prev_span()),
                };
            }
            TokenKind::Punct(Punct::LBrace) => {
                if !self.enter() {
                    return self.error_expr();
                }
                self.bump();
                let mut items = Vec::new();
                while !self.is(Punct::RBrace) && !self.at_eof() {
                    items.push(self.parse_assign());
                    if !self.eat(Punct::Comma) {
                        break;
                    }
                }
                self.expect(Punct::RBrace);
                self.leave();
                ExprKind::InitList(items)
            }
            TokenKind::Error => {
                self.bump();
                self.quiet = true;
                ExprKind::Error
            }
            _ => {
                self.error_here("an expression");
                return self.error_expr();
            }
        };
        Expr {
            kind,
            span: start.to(self.prev_span()),
        }
    }
}

impl Parser<'_> {
    pub(crate) fn parse_standalone_expr(&mut self) -> Expr {
        let e = self.parse_expr();
        if !self.at_eof() {
            let found = describe(self.kind());
            let span = self.span();
            self.error(
                Diagnostic::error(format!("unexpected {found} after the expression"), span)
                    .with_span_label("expected end of expression"),
            );
        }
        e
    }
}
