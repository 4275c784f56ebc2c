//! Expressions: literals, names (locals, shader variables, globals, bare state variables, built-in
//! constants), `state::` and `bsdf::` names, unary and binary operators, `?:` (with a `bool`
//! condition, or component-wise with a `boolN` one) and assignment.

use super::{FnLower, Typed};
use crate::context::{GlobalName, suggest};
use crate::types::{binary_typing, broadcasts, builtin_type, implicit_cost};
use metasl_diagnostics::{Diagnostic, Span};
use metasl_ir::{
    BinaryOp, Builtin, Expr, Literal, Place, StateVar, Type, UnaryOp, WAVELENGTH_MAX,
    WAVELENGTH_MIN, bsdf,
};
use metasl_syntax::ast;
use metasl_syntax::lexer::FloatSuffix;

impl FnLower<'_> {
    /// Types and lowers one expression (growing the stack on demand: nesting is bounded by the parser,
    /// but a host may compile on a thread with a small stack).
    pub(super) fn expr(&mut self, e: &ast::Expr) -> Option<Typed> {
        stacker::maybe_grow(64 * 1024, 1024 * 1024, || self.expr_inner(e))
    }

    fn expr_inner(&mut self, e: &ast::Expr) -> Option<Typed> {
        use ast::ExprKind as K;
        match &e.kind {
            K::Error => None,
            K::Int { value, decimal } => {
                if *decimal && *value > i32::MAX as u64 {
                    self.error(
                        Diagnostic::error(
                            format!("integer literal `{value}` is out of range for `int`"),
                            e.span,
                        )
                        .with_span_label("the largest `int` is 2147483647"),
                    );
                    return None;
                }
                Some((
                    self.push(
                        Expr::Literal(Literal::Int(*value as u32 as i32)),
                        Type::INT,
                        e.span,
                    ),
                    Type::INT,
                ))
            }
            K::Float { text, suffix } => match float_literal(text, *suffix) {
                Some((lit, ty)) => Some((self.push(Expr::Literal(lit), ty.clone(), e.span), ty)),
                None => {
                    let name = match suffix {
                        FloatSuffix::Double => "double",
                        FloatSuffix::Half => "half",
                        FloatSuffix::None => "float",
                    };
                    self.error(
                        Diagnostic::error(
                            format!("float literal `{text}` is out of range for `{name}`"),
                            e.span,
                        )
                        .with_span_label("overflows to infinity"),
                    );
                    None
                }
            },
            K::Bool(b) => Some((
                self.push(Expr::Literal(Literal::Bool(*b)), Type::BOOL, e.span),
                Type::BOOL,
            )),
            K::Str(s) => Some((
                self.push(
                    Expr::Literal(Literal::String(s.clone())),
                    Type::String,
                    e.span,
                ),
                Type::String,
            )),
            K::Name(id) => self.name(id),
            K::State(id) => match StateVar::from_name(&id.name) {
                Some(v) => {
                    let ty = v.ty();
                    Some((self.push(Expr::State(v), ty.clone(), e.span), ty))
                }
                None => {
                    let mut d = Diagnostic::error(
                        format!("unknown state variable `state::{}`", id.name),
                        id.span,
                    )
                    .with_span_label("not a state variable");
                    if let Some(s) = suggest(&id.name, StateVar::ALL.iter().map(|v| v.name())) {
                        d = d.with_note(format!("did you mean `state::{s}`?"));
                    }
                    self.error(d);
                    None
                }
            },
            K::BsdfFlag(id) => match bsdf::flag(&id.name) {
                Some(v) => Some((
                    self.push(
                        Expr::Literal(Literal::Int(v as i32)),
                        Type::BsdfComponents,
                        e.span,
                    ),
                    Type::BsdfComponents,
                )),
                None => {
                    let mut d = Diagnostic::error(
                        format!("unknown BSDF component `bsdf::{}`", id.name),
                        id.span,
                    )
                    .with_span_label("not a component flag");
                    if let Some(s) = suggest(&id.name, bsdf::FLAGS.iter().map(|(n, _)| *n)) {
                        d = d.with_note(format!("did you mean `bsdf::{s}`?"));
                    }
                    self.error(d);
                    None
                }
            },
            K::Unary(op, arg) => self.unary(*op, arg, e.span),
            K::Binary(op, l, r) => self.binary(*op, l, r, e.span),
            K::Assign(op, l, r) => self.assign(*op, l, r, e.span),
            K::Ternary(c, a, b) => self.ternary(c, a, b, e.span),
            K::Call(callee, args) => self.call(callee, args, e.span),
            K::Member(..) | K::Index(..) => self.access(e),
            K::InitList(_) => {
                self.error(
                    Diagnostic::error("an initialiser list needs a declared type", e.span)
                        .with_span_label(
                            "use it to initialise a declared variable, or write a constructor",
                        ),
                );
                None
            }
        }
    }

    /// A bare name, looked up in order: locals and parameters, shader variables, global constants and
    /// enum values, state variables (dialect section 11: `normal` is `state::normal` unless a
    /// declaration shadows it), built-in constants.
    fn name(&mut self, id: &ast::Ident) -> Option<Typed> {
        if let Some(b) = self.lookup_local(&id.name).cloned() {
            if b.poisoned {
                return None;
            }
            return Some((
                self.push(Expr::Load(Place::local(b.id)), b.ty.clone(), id.span),
                b.ty,
            ));
        }
        if let Some((v, ty, role)) = self.shader_var(&id.name) {
            if !self.default_may_read(id, v, role) {
                return None;
            }
            return Some((
                self.push(Expr::Load(Place::shader_var(v)), ty.clone(), id.span),
                ty,
            ));
        }
        match self.cx.globals.get(&id.name).cloned() {
            Some((GlobalName::Const(g, ty), _)) => {
                let init = self.cx.module.globals[g.index()].init;
                return Some((
                    self.push(
                        Expr::Call {
                            func: init,
                            args: Vec::new(),
                        },
                        ty.clone(),
                        id.span,
                    ),
                    ty,
                ));
            }
            Some((GlobalName::EnumValue(e, v), _)) => {
                let ty = Type::Enum(e);
                return Some((
                    self.push(Expr::Literal(Literal::Int(v)), ty.clone(), id.span),
                    ty,
                ));
            }
            None => {}
        }
        if let Some(v) = StateVar::from_name(&id.name) {
            let ty = v.ty();
            return Some((self.push(Expr::State(v), ty.clone(), id.span), ty));
        }
        if let Some(value) = builtin_constant(&id.name) {
            return Some((
                self.push(Expr::Literal(Literal::Float(value)), Type::FLOAT, id.span),
                Type::FLOAT,
            ));
        }
        match id.name.as_str() {
            "WAVELENGTH_MIN" => {
                return Some((
                    self.push(
                        Expr::Literal(Literal::Float(WAVELENGTH_MIN)),
                        Type::FLOAT,
                        id.span,
                    ),
                    Type::FLOAT,
                ));
            }
            "WAVELENGTH_MAX" => {
                return Some((
                    self.push(
                        Expr::Literal(Literal::Float(WAVELENGTH_MAX)),
                        Type::FLOAT,
                        id.span,
                    ),
                    Type::FLOAT,
                ));
            }
            _ => {}
        }
        if Builtin::from_name(&id.name).is_some() || self.cx.functions.contains_key(&id.name) {
            self.error(
                Diagnostic::error(
                    format!("`{}` is a function; call it with `(...)`", id.name),
                    id.span,
                )
                .with_span_label("function used as a value"),
            );
            return None;
        }
        if builtin_type(&id.name).is_some() || self.cx.types.contains_key(&id.name) {
            self.error(
                Diagnostic::error(format!("`{}` is a type, not a value", id.name), id.span)
                    .with_span_label("construct a value with `(...)`"),
            );
            return None;
        }
        self.unknown_name(id);
        None
    }

    fn unary(&mut self, op: ast::UnaryOp, arg: &ast::Expr, span: Span) -> Option<Typed> {
        use ast::UnaryOp as U;
        match op {
            U::PreInc | U::PreDec | U::PostInc | U::PostDec => {
                let (place, ty) = self.place(arg, &format!("`{}`", op.as_str()))?;
                if !ty.is_numeric() || matches!(ty, Type::Matrix(..)) || ty == Type::Spectrum {
                    let t = self.tn(&ty);
                    self.error(
                        Diagnostic::error(
                            format!(
                                "`{}` needs a numeric scalar or vector, found `{t}`",
                                op.as_str()
                            ),
                            arg.span,
                        )
                        .with_span_label("cannot increment this"),
                    );
                    return None;
                }
                let increment = matches!(op, U::PreInc | U::PostInc);
                let prefix = matches!(op, U::PreInc | U::PreDec);
                Some((
                    self.push(
                        Expr::IncDec {
                            place,
                            increment,
                            prefix,
                        },
                        ty.clone(),
                        span,
                    ),
                    ty,
                ))
            }
            U::Plus => {
                let v = self.expr(arg)?;
                if !v.1.is_numeric() {
                    let t = self.tn(&v.1);
                    self.error(
                        Diagnostic::error(
                            format!("unary `+` needs a number, found `{t}`"),
                            arg.span,
                        )
                        .with_span_label("not numeric"),
                    );
                    return None;
                }
                Some(v)
            }
            U::Neg | U::Not | U::BitNot => {
                // `-2147483648` is INT_MIN, although `2147483648` alone does not fit in an int.
                if op == U::Neg
                    && let ast::ExprKind::Int {
                        value: 2_147_483_648,
                        decimal: true,
                    } = arg.kind
                {
                    return Some((
                        self.push(Expr::Literal(Literal::Int(i32::MIN)), Type::INT, span),
                        Type::INT,
                    ));
                }
                let v = self.expr(arg)?;
                let ok = match op {
                    U::Neg => v.1.is_numeric(),
                    U::Not => v.1.is_bool_based() && !matches!(v.1, Type::Matrix(..)),
                    _ => {
                        v.1 == Type::BsdfComponents
                            || (v.1.is_int_based() && !matches!(v.1, Type::Matrix(..)))
                    }
                };
                if !ok {
                    let t = self.tn(&v.1);
                    let need = match op {
                        U::Neg => "a number",
                        U::Not => "a `bool`",
                        _ => "an `int` or `Bsdf_components`",
                    };
                    let mut d = Diagnostic::error(
                        format!("unary `{}` needs {need}, found `{t}`", op.as_str()),
                        arg.span,
                    )
                    .with_span_label(format!("`{t}` here"));
                    if op == U::Not && v.1.is_numeric() {
                        d = d.with_note("compare explicitly, e.g. `x == 0`");
                    }
                    self.error(d);
                    return None;
                }
                let op = match op {
                    U::Neg => UnaryOp::Neg,
                    U::Not => UnaryOp::Not,
                    _ => UnaryOp::BitNot,
                };
                Some((
                    self.push(Expr::Unary { op, arg: v.0 }, v.1.clone(), span),
                    v.1,
                ))
            }
        }
    }

    fn ir_binop(op: ast::BinaryOp) -> BinaryOp {
        use ast::BinaryOp as A;
        match op {
            A::Or => BinaryOp::Or,
            A::Xor => BinaryOp::Xor,
            A::And => BinaryOp::And,
            A::BitOr => BinaryOp::BitOr,
            A::BitXor => BinaryOp::BitXor,
            A::BitAnd => BinaryOp::BitAnd,
            A::Eq => BinaryOp::Eq,
            A::Ne => BinaryOp::Ne,
            A::Lt => BinaryOp::Lt,
            A::Le => BinaryOp::Le,
            A::Gt => BinaryOp::Gt,
            A::Ge => BinaryOp::Ge,
            A::Shl => BinaryOp::Shl,
            A::Shr => BinaryOp::Shr,
            A::Add => BinaryOp::Add,
            A::Sub => BinaryOp::Sub,
            A::Mul => BinaryOp::Mul,
            A::Div => BinaryOp::Div,
            A::Rem => BinaryOp::Rem,
        }
    }

    fn binary_error(&mut self, op: ast::BinaryOp, l: &Type, r: &Type, span: Span) {
        let (tl, tr) = (self.tn(l), self.tn(r));
        let mut d = Diagnostic::error(
            format!(
                "operator `{}` cannot be applied to `{tl}` and `{tr}`",
                op.as_str()
            ),
            span,
        )
        .with_span_label(format!("`{tl}` {} `{tr}`", op.as_str()));
        use ast::BinaryOp as A;
        if let (A::Mul, Type::Matrix(_, _, c), Type::Vector(_, n)) = (op, l, r) {
            d = d.with_note(format!(
                "a `{tl}` times a column vector needs a vector of {c} components (its columns), found {n}"
            ));
        } else if let (A::Mul, Type::Vector(_, n), Type::Matrix(_, rows, _)) = (op, l, r) {
            d = d.with_note(format!(
                "a row vector times a `{tr}` needs {rows} components (its rows), found {n}"
            ));
        } else if matches!(op, A::And | A::Or | A::Xor) {
            d = d.with_note("logical operators take `bool` operands");
        } else if l.component_count().is_some()
            && r.component_count().is_some()
            && l.component_count() != r.component_count()
            && !l.is_scalar()
            && !r.is_scalar()
        {
            d = d.with_note("the operands have different numbers of components");
        } else if (l.is_color() && matches!(r, Type::Vector(..)))
            || (r.is_color() && matches!(l, Type::Vector(..)))
        {
            d = d.with_note("colors and vectors are distinct types; convert with a constructor such as `float3(c)` or `Color3(v)`");
        }
        self.error(d);
    }

    fn binary(
        &mut self,
        op: ast::BinaryOp,
        l: &ast::Expr,
        r: &ast::Expr,
        span: Span,
    ) -> Option<Typed> {
        let lv = self.expr(l);
        let rv = self.expr(r);
        let (lv, rv) = (lv?, rv?);
        let irop = Self::ir_binop(op);
        let Some(t) = binary_typing(irop, &lv.1, &rv.1) else {
            self.binary_error(op, &lv.1, &rv.1, span);
            return None;
        };
        let lhs = self.convert(lv, &t.lhs);
        let rhs = self.convert(rv, &t.rhs);
        Some((
            self.push(Expr::Binary { op: t.op, lhs, rhs }, t.result.clone(), span),
            t.result,
        ))
    }

    fn assign(
        &mut self,
        op: Option<ast::BinaryOp>,
        l: &ast::Expr,
        r: &ast::Expr,
        span: Span,
    ) -> Option<Typed> {
        let what = match op {
            None => "`=`".to_string(),
            Some(o) => format!("`{}=`", o.as_str()),
        };
        let place = self.place(l, &what);
        let Some(op) = op else {
            let (place, ty) = place?;
            let value = self.expr_as(r, &ty, "the assigned value")?;
            return Some((
                self.push(
                    Expr::Assign {
                        place,
                        op: None,
                        value,
                    },
                    ty.clone(),
                    span,
                ),
                ty,
            ));
        };
        let rv = self.expr(r);
        let ((place, ty), rv) = (place?, rv?);
        let irop = Self::ir_binop(op);
        if matches!(irop, BinaryOp::And | BinaryOp::Or | BinaryOp::Xor) || irop.is_comparison() {
            self.binary_error(op, &ty, &rv.1, span);
            return None;
        }
        let typing = binary_typing(irop, &ty, &rv.1);
        match typing {
            Some(t) if t.result == ty && t.lhs == ty && t.op != BinaryOp::MatMul => {
                let value = self.convert(rv, &t.rhs);
                Some((
                    self.push(
                        Expr::Assign {
                            place,
                            op: Some(t.op),
                            value,
                        },
                        ty.clone(),
                        span,
                    ),
                    ty,
                ))
            }
            Some(t) if t.op == BinaryOp::MatMul => {
                let tn = self.tn(&ty);
                self.error(
                    Diagnostic::error(
                        format!("`{what}` with a matrix product is not supported"),
                        span,
                    )
                    .with_span_label(format!("write `x = x * m` for `{tn}`")),
                );
                None
            }
            // A vector target and a colour operand (`w *= Color(...)`) meet at the colour, which
            // converts back to the target (dialect section 11: colours are vectors): the operation is
            // done at the target's type, lane for lane the same.
            Some(t)
                if t.result.is_color()
                    && !ty.is_color()
                    && implicit_cost(&t.result, &ty).is_some()
                    && binary_typing(irop, &ty, &ty).is_some_and(|s| s.result == ty) =>
            {
                let op = binary_typing(irop, &ty, &ty).map_or(t.op, |s| s.op);
                let value = self.convert(rv, &ty);
                Some((
                    self.push(
                        Expr::Assign {
                            place,
                            op: Some(op),
                            value,
                        },
                        ty.clone(),
                        span,
                    ),
                    ty,
                ))
            }
            Some(t) => {
                let (tp, tr) = (self.tn(&ty), self.tn(&t.result));
                self.error(
                    Diagnostic::error(
                        format!("{what} would change the type of the target from `{tp}` to `{tr}`"),
                        span,
                    )
                    .with_span_label("result does not fit the target"),
                );
                None
            }
            None => {
                self.binary_error(op, &ty, &rv.1, span);
                None
            }
        }
    }

    /// The type the two branches of `?:` meet at: the same type; a vector and a colour of its width
    /// at the colour (as in binary operators); else the type the other converts to implicitly; else
    /// the non-scalar type a scalar branch broadcasts to (`v < 0 ? -v : 0.0`).
    fn branch_type(a: &Type, b: &Type) -> Option<Type> {
        if a == b {
            return Some(a.clone());
        }
        if a.is_color() && implicit_cost(b, a).is_some() {
            return Some(a.clone());
        }
        if b.is_color() && implicit_cost(a, b).is_some() {
            return Some(b.clone());
        }
        if implicit_cost(b, a).is_some() {
            return Some(a.clone());
        }
        if implicit_cost(a, b).is_some() {
            return Some(b.clone());
        }
        if broadcasts(b, a) {
            return Some(a.clone());
        }
        if broadcasts(a, b) {
            return Some(b.clone());
        }
        None
    }

    /// `c ? a : b`: with a `bool` condition only the chosen branch is evaluated; with a `boolN`
    /// condition (dialect section 11) it selects per component between N-component operands, all
    /// three evaluated (condition, then left, then right).
    fn ternary(
        &mut self,
        c: &ast::Expr,
        a: &ast::Expr,
        b: &ast::Expr,
        span: Span,
    ) -> Option<Typed> {
        let cond = self.expr(c);
        let av = self.expr(a);
        let bv = self.expr(b);
        let (cond, av, bv) = (cond?, av?, bv?);
        let lanes = match &cond.1 {
            Type::Scalar(metasl_ir::Scalar::Bool) => None,
            Type::Vector(metasl_ir::Scalar::Bool, n) => Some(*n),
            other => {
                let t = self.tn(other);
                let mut d = Diagnostic::error(
                    format!("a `?:` condition must be `bool` or `boolN`, found `{t}`"),
                    c.span,
                )
                .with_span_label("not a `bool`");
                if other.is_numeric() && !matches!(other, Type::Matrix(..) | Type::Spectrum) {
                    d = d.with_note("compare explicitly, e.g. `x != 0`");
                }
                self.error(d);
                return None;
            }
        };
        let Some(mut ty) = Self::branch_type(&av.1, &bv.1) else {
            let (ta, tb) = (self.tn(&av.1), self.tn(&bv.1));
            self.error(
                Diagnostic::error(
                    format!("the branches of `?:` have different types `{ta}` and `{tb}`"),
                    span,
                )
                .with_span_label("no common type"),
            );
            return None;
        };
        let Some(n) = lanes else {
            let then = self.convert(av, &ty);
            let else_ = self.convert(bv, &ty);
            return Some((
                self.push(
                    Expr::Select {
                        cond: cond.0,
                        then,
                        else_,
                    },
                    ty.clone(),
                    span,
                ),
                ty,
            ));
        };
        if let Type::Scalar(s) = ty {
            ty = Type::Vector(s, n);
        }
        let fits = matches!(ty, Type::Vector(..) | Type::Color | Type::Color3)
            && ty.component_count() == Some(u32::from(n));
        if !fits {
            let (tc, tt) = (self.tn(&cond.1), self.tn(&ty));
            let found = match ty.component_count() {
                Some(k) if !matches!(ty, Type::Matrix(..) | Type::Spectrum) => {
                    format!("`{tt}` ({k} components)")
                }
                _ => format!("`{tt}`"),
            };
            self.error(
                Diagnostic::error(
                    format!(
                        "a `{tc}` condition selects between {n}-component operands, found {found}"
                    ),
                    span,
                )
                .with_span_label(format!("`{tc}` ? `{tt}` : `{tt}`"))
                .with_note(format!(
                    "make the operands {n}-component vectors or colours, or reduce the condition with `all(...)` or `any(...)`"
                )),
            );
            return None;
        }
        let then = self.convert(av, &ty);
        let else_ = self.convert(bv, &ty);
        Some((
            self.push(
                Expr::SelectLanes {
                    cond: cond.0,
                    then,
                    else_,
                },
                ty.clone(),
                span,
            ),
            ty,
        ))
    }
}

/// The names of the built-in float constants of dialect section 11 (besides `WAVELENGTH_MIN`/`_MAX`,
/// which cannot be redeclared); a declaration of the same name shadows them.
pub(crate) const BUILTIN_CONSTANTS: &[&str] = &[
    "PI",
    "TWO_PI",
    "HALF_PI",
    "INV_PI",
    "PI_DIV_180",
    "DIRAC_DELTA",
];

/// The value of a built-in constant: the float32 rounding of the exact value, computed in f64 and
/// rounded once (`DIRAC_DELTA`, the `light_area` of a light without area, is -1).
pub(crate) fn builtin_constant(name: &str) -> Option<f32> {
    use std::f64::consts::PI;
    let v = match name {
        "PI" => PI,
        "TWO_PI" => 2.0 * PI,
        "HALF_PI" => PI / 2.0,
        "INV_PI" => 1.0 / PI,
        "PI_DIV_180" => PI / 180.0,
        "DIRAC_DELTA" => -1.0,
        _ => return None,
    };
    Some(v as f32)
}

fn float_literal(text: &str, suffix: FloatSuffix) -> Option<(Literal, Type)> {
    match suffix {
        FloatSuffix::Double => {
            let v: f64 = text.parse().ok()?;
            v.is_finite().then_some((Literal::Double(v), Type::DOUBLE))
        }
        FloatSuffix::Half => {
            let v: f32 = text.parse().ok()?;
            v.is_finite().then_some((Literal::Float(v), Type::HALF))
        }
        FloatSuffix::None => {
            let v: f32 = text.parse().ok()?;
            v.is_finite().then_some((Literal::Float(v), Type::FLOAT))
        }
    }
}
