//! Constructors and initialiser lists: `T(...)` for scalars, vectors, colors and matrices
//! (whole conversions or lanes that add up), and `{...}` / `T(...)` for arrays and structs.

use super::{FnLower, Typed};
use metasl_diagnostics::{Diagnostic, Span};
use metasl_ir::{Expr, ExprId, Scalar, Type};
use metasl_syntax::ast;

impl FnLower<'_> {
    pub(super) fn init_list(
        &mut self,
        items: &[ast::Expr],
        ty: &Type,
        span: Span,
    ) -> Option<ExprId> {
        match ty {
            Type::Array(elem, Some(n)) => {
                if items.len() != *n as usize {
                    self.error(
                        Diagnostic::error(
                            format!(
                                "`{}` needs {n} values, the list has {}",
                                self.tn(ty),
                                items.len()
                            ),
                            span,
                        )
                        .with_span_label("wrong number of values"),
                    );
                    return None;
                }
                let mut args = Vec::new();
                for it in items {
                    args.push(self.expr_as(it, elem, "an array element"));
                }
                let args: Option<Vec<ExprId>> = args.into_iter().collect();
                Some(self.push(Expr::Construct { args: args? }, ty.clone(), span))
            }
            Type::Struct(id) => {
                let fields = self.cx.module.structs[id.index()].fields.clone();
                if items.len() != fields.len() {
                    self.error(
                        Diagnostic::error(
                            format!(
                                "`{}` has {} fields, the list has {} values",
                                self.tn(ty),
                                fields.len(),
                                items.len()
                            ),
                            span,
                        )
                        .with_span_label("wrong number of values"),
                    );
                    return None;
                }
                let mut args = Vec::new();
                for (it, fd) in items.iter().zip(&fields) {
                    args.push(self.expr_as(it, &fd.ty, "a struct field"));
                }
                let args: Option<Vec<ExprId>> = args.into_iter().collect();
                Some(self.push(Expr::Construct { args: args? }, ty.clone(), span))
            }
            _ if ty.component_count().is_some() => {
                let mut args = Vec::new();
                for it in items {
                    args.push(self.expr(it));
                }
                let args: Option<Vec<Typed>> = args.into_iter().collect();
                let spans: Vec<Span> = items.iter().map(|i| i.span).collect();
                self.construct_lanes(ty, args?, &spans, span)
            }
            _ => {
                self.error(
                    Diagnostic::error(
                        format!("an initialiser list cannot make a `{}`", self.tn(ty)),
                        span,
                    )
                    .with_span_label("not an array, struct, vector or matrix"),
                );
                None
            }
        }
    }

    pub(super) fn constructor(
        &mut self,
        ty: &Type,
        args: &[ast::Expr],
        span: Span,
        name_span: Span,
    ) -> Option<Typed> {
        match ty {
            Type::Struct(_) | Type::Array(..) => {
                return self.init_list(args, ty, span).map(|id| (id, ty.clone()));
            }
            Type::Void | Type::String | Type::Texture(_) | Type::BsdfComponents | Type::Enum(_) => {
                let tn = self.tn(ty);
                self.error(
                    Diagnostic::error(format!("`{tn}` has no constructor"), name_span)
                        .with_span_label("cannot construct this type"),
                );
                return None;
            }
            _ => {}
        }
        let mut typed = Vec::new();
        for a in args {
            typed.push(self.expr(a));
        }
        let typed: Vec<Typed> = typed.into_iter().collect::<Option<Vec<_>>>()?;
        if typed.is_empty() {
            let tn = self.tn(ty);
            self.error(
                Diagnostic::error(format!("`{tn}(...)` needs at least one argument"), span)
                    .with_span_label("no arguments"),
            );
            return None;
        }
        if let Type::Scalar(s) = ty {
            if typed.len() != 1 {
                let tn = self.tn(ty);
                self.error(
                    Diagnostic::error(
                        format!("`{tn}(...)` takes one value, found {}", typed.len()),
                        span,
                    )
                    .with_span_label("too many arguments"),
                );
                return None;
            }
            let v = typed.into_iter().next()?;
            let ok = v.1.is_scalar()
                || matches!(v.1, Type::Enum(_))
                || (v.1 == Type::BsdfComponents && *s == Scalar::Int);
            if !ok {
                let t = self.tn(&v.1);
                let tn = self.tn(ty);
                self.error(
                    Diagnostic::error(format!("cannot convert `{t}` to `{tn}`"), args[0].span)
                        .with_span_label(format!("`{t}` has more than one component"))
                        .with_note("pick a component, e.g. `v.x`"),
                );
                return None;
            }
            return Some((self.convert(v, ty), ty.clone()));
        }
        // One argument of the same lane count converts as a whole (float3(Color3), Spectrum(Color3), ...).
        if typed.len() == 1 {
            let whole = match (&typed[0].1, ty) {
                (f, _) if f.is_scalar() => true,
                (Type::Matrix(_, a, b), Type::Matrix(_, c, d)) => a == c && b == d,
                (Type::Matrix(..), _) | (_, Type::Matrix(..)) => false,
                (Type::Spectrum, t) => t.is_color(),
                (f, Type::Spectrum) => f.is_color(),
                (f, t) => f.component_count() == t.component_count(),
            };
            if whole {
                let v = typed.into_iter().next()?;
                return Some((self.convert(v, ty), ty.clone()));
            }
        }
        let spans: Vec<Span> = args.iter().map(|a| a.span).collect();
        self.construct_lanes(ty, typed, &spans, span)
            .map(|id| (id, ty.clone()))
    }

    /// `T(pieces...)` for vector-like and matrix `T`: each piece a scalar, vector or color, converted to
    /// `T`'s lane kind; the lane counts must add up.
    fn construct_lanes(
        &mut self,
        ty: &Type,
        typed: Vec<Typed>,
        spans: &[Span],
        span: Span,
    ) -> Option<ExprId> {
        let (Some(s), Some(count)) = (ty.scalar(), ty.component_count()) else {
            let tn = self.tn(ty);
            self.error(
                Diagnostic::error(
                    format!("cannot construct `{tn}` from a list of values"),
                    span,
                )
                .with_span_label("not a vector, color or matrix"),
            );
            return None;
        };
        let mut pieces = Vec::new();
        let mut total = 0u32;
        for (v, sp) in typed.into_iter().zip(spans) {
            let piece_ty = match &v.1 {
                Type::Scalar(_) => Type::Scalar(s),
                Type::Vector(_, n) => Type::Vector(s, *n),
                Type::Color | Type::Color3 if s == Scalar::Float => v.1.clone(),
                Type::Color => Type::Vector(s, 4),
                Type::Color3 => Type::Vector(s, 3),
                other => {
                    let t = self.tn(other);
                    let tn = self.tn(ty);
                    self.error(
                        Diagnostic::error(format!("`{tn}` cannot be built from a `{t}`"), *sp)
                            .with_span_label("expected scalars, vectors or colors"),
                    );
                    return None;
                }
            };
            if v.1.is_bool_based() != (s == Scalar::Bool) {
                let t = self.tn(&v.1);
                let tn = self.tn(ty);
                self.error(
                    Diagnostic::error(format!("`{tn}` cannot be built from a `{t}`"), *sp)
                        .with_span_label(
                            "bool and numeric components do not mix; convert explicitly",
                        ),
                );
                return None;
            }
            total += v.1.component_count().unwrap_or(1);
            pieces.push(self.convert(v, &piece_ty));
        }
        if total != count {
            let tn = self.tn(ty);
            self.error(
                Diagnostic::error(
                    format!("`{tn}` has {count} components, but {total} were given"),
                    span,
                )
                .with_span_label(if total > count {
                    "too many components"
                } else {
                    "too few components"
                }),
            );
            return None;
        }
        Some(self.push(Expr::Construct { args: pieces }, ty.clone(), span))
    }
}
