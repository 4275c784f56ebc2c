//! Local variable and constant declarations: types (arrays sized from their initialiser),
//! initialisers, redeclaration and reserved names, and poisoned names after a failed declaration.

use super::{FnLower, LocalBinding};
use crate::context::is_reserved_global;
use metasl_diagnostics::Diagnostic;
use metasl_ir::{Block, ExprId, LocalId, Stmt, Type};
use metasl_syntax::ast;

impl FnLower<'_> {
    pub(super) fn local_decl(&mut self, decl: &ast::VarDecl, out: &mut Block) {
        for d in &decl.declarators {
            let Some(mut ty) = self.cx.resolve_type(&decl.ty, &d.dims, true) else {
                self.poison(d);
                continue;
            };
            if let (Type::Array(elem, None), Some(ast::ExprKind::InitList(items))) =
                (&ty, d.init.as_ref().map(|e| &e.kind))
            {
                ty = Type::array((**elem).clone(), Some(items.len() as u32));
            }
            if let (Type::Array(elem, None), Some(init)) = (&ty, &d.init) {
                // `float b[] = a;` takes the size of the array it copies.
                let elem = (**elem).clone();
                if let Some(v) = self.expr(init) {
                    if let Type::Array(e2, Some(n)) = &v.1
                        && **e2 == elem
                    {
                        let t = Type::array(elem, Some(*n));
                        self.bind_local(d, t, Some(v.0), decl.is_const, out);
                        continue;
                    }
                    let found = self.tn(&v.1);
                    self.error(
                        Diagnostic::error(
                            format!("cannot size array `{}` from a `{found}`", d.name.name),
                            init.span,
                        )
                        .with_span_label("expected an array or an initialiser list"),
                    );
                }
                self.poison(d);
                continue;
            }
            if ty == Type::Void || ty.is_unsized_array() {
                let t = self.tn(&ty);
                self.error(
                    Diagnostic::error(
                        format!("variable `{}` cannot have type `{t}`", d.name.name),
                        d.name.span,
                    )
                    .with_span_label("invalid type for a variable"),
                );
                self.poison(d);
                continue;
            }
            if !d.annotations.is_empty() {
                self.error(
                    Diagnostic::error("annotations are allowed only on shader inputs", d.span)
                        .with_span_label("local variable"),
                );
            }
            let value = match &d.init {
                Some(init) => match self.expr_as(init, &ty, "the initialiser") {
                    Some(v) => Some(v),
                    None => {
                        // Declared with its written type, so later uses report nothing more.
                        self.bind_local(d, ty, None, decl.is_const, out);
                        continue;
                    }
                },
                None if decl.is_const => {
                    self.error(
                        Diagnostic::error(
                            format!("constant `{}` needs a value", d.name.name),
                            d.name.span,
                        )
                        .with_span_label("add `= value`"),
                    );
                    None
                }
                None => None,
            };
            self.bind_local(d, ty, value, decl.is_const, out);
        }
    }

    /// Declares a name whose declaration failed: its uses are skipped without further errors.
    fn poison(&mut self, d: &ast::Declarator) {
        if let Some(scope) = self.scopes.last_mut() {
            let b = LocalBinding {
                id: LocalId(0),
                ty: Type::Void,
                is_const: true,
                span: d.name.span,
                poisoned: true,
            };
            scope.entry(d.name.name.clone()).or_insert(b);
        }
    }

    fn bind_local(
        &mut self,
        d: &ast::Declarator,
        ty: Type,
        value: Option<ExprId>,
        is_const: bool,
        out: &mut Block,
    ) {
        if let Some(prev) = self.scopes.last().and_then(|s| s.get(&d.name.name)) {
            let prev = prev.span;
            self.error(
                Diagnostic::error(
                    format!("`{}` is already declared in this scope", d.name.name),
                    d.name.span,
                )
                .with_span_label("declared again")
                .with_label(prev, "first declared here"),
            );
            return;
        }
        if is_reserved_global(&d.name.name) {
            self.error(
                Diagnostic::error(format!("`{}` is a built-in name", d.name.name), d.name.span)
                    .with_span_label("choose another name"),
            );
            return;
        }
        let id = self.new_local(&d.name.name, ty.clone());
        out.push(Stmt::Init { local: id, value });
        if let Some(scope) = self.scopes.last_mut() {
            scope.insert(
                d.name.name.clone(),
                LocalBinding {
                    id,
                    ty,
                    is_const,
                    span: d.name.span,
                    poisoned: false,
                },
            );
        }
    }
}
