//! Calls: array constructors `T[N](...)`, methods of the current shader, global functions and
//! builtins, overload resolution with `out`/`inout` arguments as places, and the linearity rule for
//! `ddx`/`ddy` arguments (their single-point form is built in `derivative`).

use super::{FnLower, PlaceResult, Typed};
use crate::context::suggest;
use crate::overload::{Resolution, candidate_note, describe, resolve};
use crate::types::{builtin_type, implicit_cost};
use metasl_diagnostics::{Diagnostic, Span};
use metasl_ir::{
    Arg, Axis, BinaryOp, Builtin, Expr, ExprId, FunctionId, FunctionKind, ParamMode, PlaceRoot,
    Projection, Signature, Type, UnaryOp, VarRole,
};
use metasl_syntax::ast;

impl FnLower<'_> {
    pub(super) fn call(
        &mut self,
        callee: &ast::Expr,
        args: &[ast::Expr],
        span: Span,
    ) -> Option<Typed> {
        let name = match &callee.kind {
            ast::ExprKind::Name(id) => id.clone(),
            ast::ExprKind::Index(base, size) => {
                // `T[N](...)`: an array constructor.
                if let ast::ExprKind::Name(id) = &base.kind
                    && (builtin_type(&id.name).is_some()
                        || self.cx.types.contains_key(&id.name)
                        || id.name == crate::context::RAY)
                {
                    let elem = self.cx.resolve_type_name(id)?;
                    let n = crate::consts::fold_int(size, self.cx);
                    let Some(n) = n.filter(|n| (1..=65_536).contains(n)) else {
                        self.error(
                            Diagnostic::error(
                                "array size must be a positive integer constant",
                                size.span,
                            )
                            .with_span_label("not a valid size"),
                        );
                        return None;
                    };
                    let ty = Type::array(elem, Some(n as u32));
                    return self.init_list(args, &ty, span).map(|id| (id, ty));
                }
                self.error(
                    Diagnostic::error("only named functions can be called", callee.span)
                        .with_span_label("not a function name"),
                );
                return None;
            }
            ast::ExprKind::State(id) => {
                self.error(
                    Diagnostic::error(
                        format!("`state::{}` is a variable, not a function", id.name),
                        callee.span,
                    )
                    .with_span_label("state functions are not supported"),
                );
                return None;
            }
            _ => {
                self.error(
                    Diagnostic::error("only named functions can be called", callee.span)
                        .with_span_label("not a function name"),
                );
                return None;
            }
        };
        if let Some(ty) = self.cx.type_named(&name.name, name.span) {
            return self.constructor(&ty, args, span, name.span);
        }
        // Methods of the current shader, then global functions, then the standard library.
        let user: Option<Vec<FunctionId>> = self
            .shader
            .and_then(|s| {
                let mut ids = self.cx.methods.get(s.index())?.get(&name.name)?.clone();
                if let Some(o) = self.inherited_from {
                    // Only the methods in the places of the origin's (and its bases') methods.
                    let depth = self.cx.shader_depth[o.index()];
                    ids.retain(|id| {
                        self.cx
                            .method_slot_depth
                            .get(id)
                            .is_some_and(|d| *d <= depth)
                    });
                }
                (!ids.is_empty()).then_some(ids)
            })
            .or_else(|| self.cx.functions.get(&name.name).cloned());
        if let Some(ids) = user {
            let sigs: Vec<Signature> = ids
                .iter()
                .map(|id| self.cx.sigs[id.index()].signature())
                .collect();
            let (chosen, call_args, ret) = self.resolve_call(&name, &sigs, args, span)?;
            let func = ids[chosen];
            if self.f.kind == FunctionKind::Init
                && matches!(self.cx.sigs[func.index()].kind, FunctionKind::Method(_))
            {
                self.error(
                    Diagnostic::error(
                        format!("a default cannot call method `{}`", name.name),
                        name.span,
                    )
                    .with_span_label("a method of the shader")
                    .with_note("a default may call global functions; move the computation into a global function, or compute it in a method"),
                );
                return None;
            }
            return Some((
                self.push(
                    Expr::Call {
                        func,
                        args: call_args,
                    },
                    ret.clone(),
                    span,
                ),
                ret,
            ));
        }
        if let Some(b) = Builtin::from_name(&name.name) {
            let sigs = b.overloads();
            let (chosen, call_args, ret) = self.resolve_call(&name, sigs, args, span)?;
            let _ = chosen;
            if matches!(b, Builtin::Ddx | Builtin::Ddy) {
                let Arg::Value(arg) = call_args[0] else {
                    return None;
                };
                if !self.cx.options.allow_nonlinear_derivatives
                    && let Err(reason) = self.linear_in_state(arg)
                {
                    self.error(
                        Diagnostic::error(format!("`{}` needs a linear combination of state variables here", name.name), args[0].span)
                            .with_span_label(reason)
                            .with_note("single-point kernels compute derivatives from the state differentials, which is exact only for linear combinations of `state::` variables written in the argument; a quad kernel (2x2 pixels in lock step) differentiates any expression"),
                    );
                    return None;
                }
                let axis = if b == Builtin::Ddx { Axis::X } else { Axis::Y };
                let single_point = self.single_point(arg, axis);
                return Some((
                    self.push(
                        Expr::Derivative {
                            axis,
                            arg,
                            single_point,
                        },
                        ret.clone(),
                        span,
                    ),
                    ret,
                ));
            }
            return Some((
                self.push(
                    Expr::Builtin {
                        func: b,
                        args: call_args,
                    },
                    ret.clone(),
                    span,
                ),
                ret,
            ));
        }
        let mut d = Diagnostic::error(format!("unknown function `{}`", name.name), name.span)
            .with_span_label("not a function");
        if self.cx.may_suggest() {
            let type_names = crate::types::builtin_type_names();
            let mut names: Vec<&str> = Builtin::ALL.iter().map(|b| b.name()).collect();
            names.extend(type_names.iter().map(String::as_str));
            names.extend(self.cx.types.keys().map(String::as_str));
            names.extend(self.cx.functions.keys().map(String::as_str));
            if let Some(s) = self.shader.and_then(|s| self.cx.methods.get(s.index())) {
                names.extend(s.keys().map(String::as_str));
            }
            let sugg = suggest(&name.name, names.into_iter());
            if let Some(s) = sugg {
                d = d.with_note(format!("did you mean `{s}`?"));
            }
        }
        if self.lookup_local(&name.name).is_some() {
            d = d.with_note(format!("`{}` is a variable", name.name));
        }
        let owner = self.cx.may_suggest().then(|| {
            self.cx
                .methods
                .iter()
                .position(|m| m.contains_key(&name.name))
        });
        let owner = owner.flatten();
        if let Some(si) = owner.filter(|si| self.shader.map(|s| s.index()) != Some(*si)) {
            let shader = &self.cx.module.shaders[si].name;
            d = d.with_note(format!(
                "`{}` is a method of shader `{shader}`; only that shader's methods can call it",
                name.name
            ));
        }
        self.error(d);
        None
    }

    /// Lowers arguments, picks an overload and builds the IR arguments (places for `out`/`inout`).
    fn resolve_call(
        &mut self,
        name: &ast::Ident,
        sigs: &[Signature],
        args: &[ast::Expr],
        span: Span,
    ) -> Option<(usize, Vec<Arg>, Type)> {
        let mut typed = Vec::new();
        for a in args {
            typed.push(self.expr(a));
        }
        let typed: Vec<Typed> = typed.into_iter().collect::<Option<Vec<_>>>()?;
        let types: Vec<Type> = typed.iter().map(|t| t.1.clone()).collect();
        let chosen = match resolve(sigs, &types) {
            Resolution::Chosen(i) => i,
            Resolution::NoMatch => {
                let shown: Vec<String> = types.iter().map(|t| self.tn(t)).collect();
                let arity_ok = sigs.iter().any(|s| s.params.len() == args.len());
                let msg = if arity_ok {
                    format!(
                        "no overload of `{}` takes ({})",
                        name.name,
                        shown.join(", ")
                    )
                } else {
                    let mut counts: Vec<usize> = sigs.iter().map(|s| s.params.len()).collect();
                    counts.sort();
                    counts.dedup();
                    let counts: Vec<String> = counts.iter().map(|c| c.to_string()).collect();
                    format!(
                        "`{}` takes {} argument(s), but {} were given",
                        name.name,
                        counts.join(" or "),
                        args.len()
                    )
                };
                let note = candidate_note(&self.cx.module, &name.name, sigs, None, args.len());
                let mut d = Diagnostic::error(msg, span)
                    .with_span_label(format!("called with ({})", shown.join(", ")))
                    .with_note(note);
                if sigs.iter().any(|s| {
                    s.params.len() == args.len()
                        && s.params.iter().any(|(_, m)| *m != ParamMode::In)
                }) {
                    d = d.with_note("`out` and `inout` arguments must be variables of exactly the parameter's type");
                }
                // A scalar where every candidate of this arity takes one vector-like type there.
                let broadcast_hint = types.iter().enumerate().find_map(|(i, t)| {
                    let wanted: Vec<&Type> = sigs
                        .iter()
                        .filter(|s| s.params.len() == args.len())
                        .map(|s| &s.params[i].0)
                        .collect();
                    (t.is_scalar()
                        && !wanted.is_empty()
                        && wanted.iter().all(|w| *w == wanted[0])
                        && wanted.iter().all(|w| {
                            crate::types::broadcasts(t, w) && implicit_cost(t, w).is_none()
                        }))
                    .then(|| (i, wanted[0].clone()))
                });
                if let Some((i, w)) = broadcast_hint {
                    d = d.with_note(format!(
                        "a scalar broadcasts in initialisers and assignments, not in arguments; write `{}(...)` for argument {}",
                        self.tn(&w),
                        i + 1
                    ));
                }
                self.error(d);
                return None;
            }
            Resolution::Ambiguous(idx) => {
                let shown: Vec<String> = types.iter().map(|t| self.tn(t)).collect();
                let note =
                    candidate_note(&self.cx.module, &name.name, sigs, Some(&idx), args.len());
                self.error(
                    Diagnostic::error(
                        format!(
                            "call of `{}` with ({}) is ambiguous",
                            name.name,
                            shown.join(", ")
                        ),
                        span,
                    )
                    .with_span_label("several overloads fit equally well")
                    .with_note(note),
                );
                return None;
            }
        };
        let sig = &sigs[chosen];
        let mut out = Vec::new();
        let mut ok = true;
        for (i, ((pt, mode), (a, v))) in sig.params.iter().zip(args.iter().zip(typed)).enumerate() {
            match mode {
                ParamMode::In => out.push(Arg::Value(self.convert(v, pt))),
                ParamMode::Out | ParamMode::InOut => {
                    let what = format!("an `{}` argument", mode.name());
                    match self.place_inner(a, Some(&what)) {
                        PlaceResult::Place(p, _) => out.push(Arg::Place(p)),
                        PlaceResult::Failed => ok = false,
                        PlaceResult::NotPlace => {
                            self.error(
                                Diagnostic::error(
                                    format!("argument {} of `{}` must be a variable: the parameter is `{}`", i + 1, name.name, mode.name()),
                                    a.span,
                                )
                                .with_span_label("a value, not a variable")
                                .with_note(describe(&self.cx.module, &name.name, sig)),
                            );
                            ok = false;
                        }
                    }
                }
            }
        }
        ok.then(|| (chosen, out, sig.ret.clone()))
    }

    /// Whether a derivative argument is a linear combination of state variables (coefficients may be
    /// literals, constants and shader inputs); the error names what is not.
    fn linear_in_state(&self, id: ExprId) -> Result<bool, String> {
        let node = &self.f.exprs[id.index()];
        match &node.kind {
            Expr::Literal(_) => Ok(false),
            Expr::State(v) => {
                if v.ty().is_float_based()
                    || matches!(v.ty(), Type::Array(ref e, _) if e.is_float_based())
                {
                    Ok(true)
                } else {
                    Err(format!(
                        "`state::{}` is not a floating-point variable",
                        v.name()
                    ))
                }
            }
            Expr::Load(p) => {
                for proj in &p.path {
                    if let Projection::Index(ix) = proj
                        && self.linear_in_state(*ix)?
                    {
                        return Err("an index depends on state".into());
                    }
                }
                match p.root {
                    PlaceRoot::ShaderVar(v) => {
                        let sh = &self.cx.module.shaders[self.shader.map_or(0, |s| s.index())];
                        let var = &sh.vars[v.index()];
                        if var.role == VarRole::Input {
                            Ok(false)
                        } else {
                            Err(format!(
                                "`{}` is a shader variable written at run time",
                                var.name
                            ))
                        }
                    }
                    PlaceRoot::Local(l) => Err(format!(
                        "`{}` is a local variable; write the state variables in the argument itself",
                        self.f.locals[l.index()].name
                    )),
                }
            }
            Expr::Call { func, args }
                if args.is_empty() && self.cx.sigs[func.index()].kind == FunctionKind::Init =>
            {
                Ok(false)
            }
            Expr::Unary {
                op: UnaryOp::Neg,
                arg,
            }
            | Expr::Convert { arg }
            | Expr::Swizzle { base: arg, .. }
            | Expr::Field { base: arg, .. } => self.linear_in_state(*arg),
            Expr::Index { base, index } => {
                if self.linear_in_state(*index)? {
                    return Err("an index depends on state".into());
                }
                self.linear_in_state(*base)
            }
            Expr::Construct { args } => {
                let mut any = false;
                for a in args {
                    any |= self.linear_in_state(*a)?;
                }
                Ok(any)
            }
            Expr::Binary { op, lhs, rhs } => {
                let (l, r) = (self.linear_in_state(*lhs)?, self.linear_in_state(*rhs)?);
                match op {
                    BinaryOp::Add | BinaryOp::Sub => Ok(l || r),
                    BinaryOp::Mul | BinaryOp::MatMul if !(l && r) => Ok(l || r),
                    BinaryOp::Div if !r => Ok(l),
                    BinaryOp::Mul | BinaryOp::MatMul => {
                        Err("a product of two state-dependent terms is not linear".into())
                    }
                    BinaryOp::Div => Err("dividing by a state-dependent term is not linear".into()),
                    _ => Err(format!("operator `{}` is not linear", op.symbol())),
                }
            }
            Expr::Builtin { func, .. } => Err(format!("`{}` is not linear", func.name())),
            _ => Err("this expression is not a linear combination of state variables".into()),
        }
    }
}
