//! Implicit conversions: explicit `Convert` nodes, type mismatches at an expected type, and
//! values lowered against a declared type (including texture defaults from file names). A value that
//! initialises or is assigned to a variable (initialisers, list elements, assignments, `return`) may
//! also be a scalar that broadcasts (dialect section 11, [`crate::types::broadcasts`]).

use super::{FnLower, Typed};
use crate::types::{broadcasts, implicit_cost};
use metasl_diagnostics::{Diagnostic, Span};
use metasl_ir::{Expr, ExprId, Type};
use metasl_syntax::ast;

impl FnLower<'_> {
    pub(super) fn convert(&mut self, (id, from): Typed, to: &Type) -> ExprId {
        if from == *to {
            return id;
        }
        let span = self.f.exprs[id.index()].span;
        self.push(Expr::Convert { arg: id }, to.clone(), span)
    }

    /// Converts implicitly to `to` or reports a mismatch (`what` names the expectation).
    fn coerce(&mut self, v: Typed, to: &Type, span: Span, what: &str) -> Option<ExprId> {
        if implicit_cost(&v.1, to).is_some() || broadcasts(&v.1, to) {
            return Some(self.convert(v, to));
        }
        let mut d = Diagnostic::error(
            format!(
                "mismatched types: expected `{}`, found `{}`",
                self.tn(to),
                self.tn(&v.1)
            ),
            span,
        )
        .with_span_label(format!("expected `{}` for {what}", self.tn(to)));
        if v.1.is_scalar() && (to.is_vector_like() || matches!(to, Type::Matrix(..))) {
            d = d.with_note(format!(
                "a `{}` does not convert to the lanes of `{}` implicitly; write `{}(...)`",
                self.tn(&v.1),
                self.tn(to),
                self.tn(to)
            ));
        } else if to.component_count().is_some() && v.1.component_count().is_some() {
            d = d.with_note(format!(
                "convert explicitly with a constructor: `{}(...)`",
                self.tn(to)
            ));
        }
        self.error(d);
        None
    }

    /// Lowers `e` where a value of type `ty` is expected (initialiser lists take their shape from `ty`).
    pub(super) fn expr_as(&mut self, e: &ast::Expr, ty: &Type, what: &str) -> Option<ExprId> {
        if let ast::ExprKind::InitList(items) = &e.kind {
            return self.init_list(items, ty, e.span);
        }
        let v = self.expr(e)?;
        self.coerce(v, ty, e.span, what)
    }

    pub(super) fn texture_default(&mut self, e: &ast::Expr, ty: &Type) -> Option<ExprId> {
        let v = self.expr(e)?;
        if v.1 == Type::String {
            return Some(self.push(Expr::Convert { arg: v.0 }, ty.clone(), e.span));
        }
        self.error(
            Diagnostic::error(
                format!("a `{}` default must be a file name string", self.tn(ty)),
                e.span,
            )
            .with_span_label(format!("found `{}`", self.tn(&v.1))),
        );
        None
    }
}
