//! Declarations: the file and its items (structs, enums, typedefs, shaders, functions and
//! their parameters, global and member variable declarations, annotations), with recovery at item
//! boundaries.

use super::Parser;
use crate::ast::*;
use crate::lexer::{Keyword, Punct, TokenKind, describe};
use metasl_diagnostics::Diagnostic;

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

/// What to write instead of a shader-body word of other MetaSL compilers this dialect refuses.
fn unsupported_member_word(word: &str) -> Option<&'static str> {
    Some(match word {
        "static" => {
            "there are no static members, constructors or destructors: declare a member with a default (`float n = 0;`) or set it in a method"
        }
        "operator" => "operators cannot be overloaded: write a method with a name",
        "native" => "there are no native (host-implemented) methods: give the method a MetaSL body",
        "uniform" | "varying" => {
            "storage qualifiers are not written in a shader: declare the variable without it"
        }
        _ => return None,
    })
}

impl Parser<'_> {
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
            // `brdf Name {` / `brdf Name : Base {`: the MetaSL 1.0 shading block. `brdf` is a
            // keyword only here, so other uses of the word stay identifiers.
            TokenKind::Ident(w)
                if w == "brdf"
                    && self.ident_at(1)
                    && matches!(self.nth(2), TokenKind::Punct(Punct::LBrace | Punct::Colon)) =>
            {
                self.parse_shader(ShaderKind::Brdf).map(Item::Shader)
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
        let body_start = self.pos;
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
            // Words of other MetaSL compilers that this dialect does not have: one error naming
            // the construct, then the declaration is skipped.
            if let TokenKind::Ident(word) = self.kind()
                && let Some(instead) = unsupported_member_word(word)
                && !matches!(
                    self.nth(1),
                    TokenKind::Punct(Punct::Semi | Punct::Comma | Punct::Assign | Punct::LBrace)
                )
            {
                let (word, span) = (word.clone(), self.span());
                self.error(
                    Diagnostic::error(
                        format!("`{word}` declarations are not supported in a shader"),
                        span,
                    )
                    .with_span_label(format!("`{word}`"))
                    .with_note(instead),
                );
                self.sync_stmt();
                continue;
            }
            // Types declared in the body (library code writes them in `input:`) are the shader's
            // own types; they do not end the section.
            match self.kind() {
                TokenKind::Keyword(Keyword::Struct) => {
                    if let Some(st) = self.parse_struct() {
                        members.push(ShaderMember::Struct(st));
                    } else {
                        self.sync_stmt();
                    }
                    continue;
                }
                TokenKind::Keyword(Keyword::Enum) => {
                    if let Some(en) = self.parse_enum() {
                        members.push(ShaderMember::Enum(en));
                    } else {
                        self.sync_stmt();
                    }
                    continue;
                }
                TokenKind::Keyword(Keyword::Typedef) => {
                    if let Some(t) = self.parse_typedef() {
                        members.push(ShaderMember::Typedef(t));
                    } else {
                        self.sync_stmt();
                    }
                    continue;
                }
                _ => {}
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
        let body_tokens = u32::try_from(self.pos.saturating_sub(body_start)).unwrap_or(u32::MAX);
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
            body_tokens,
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
    pub(super) fn parse_var_decl(&mut self, allow_annotations: bool) -> Option<VarDecl> {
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
                self.parse_constructor_init(&ty, &name, &dims)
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
}
