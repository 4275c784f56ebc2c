//! Lowering of function bodies, methods, constant initialisers and defaults to typed IR.
//!
//! Every expression is typed bottom-up; implicit conversions become explicit `Convert` nodes; calls are
//! resolved against the builtin table or the user's overloads; places (l-values) are checked for
//! writability; loops become `Loop` with explicit exits. Errors are reported once, at the innermost
//! point, and lowering goes on (a failed sub-expression yields `None`, silently, to its parent).

use crate::analyze::{Ctx, GlobalName, is_reserved_global, suggest};
use crate::overload::{Resolution, candidate_note, describe, resolve};
use crate::types::{binary_typing, builtin_type, implicit_cost};
use metasl_diagnostics::{Diagnostic, Span};
use metasl_ir::{
    Arg, Axis, BinaryOp, Block, Builtin, Expr, ExprId, ExprNode, Function, FunctionId,
    FunctionKind, Literal, Local, LocalId, Param, ParamMode, Place, PlaceRoot, Projection, Scalar,
    ShaderId, ShaderVarId, Signature, StateVar, Stmt, SwitchCase, Type, UnaryOp, VarRole,
    WAVELENGTH_MAX, WAVELENGTH_MIN, bsdf,
};
use metasl_syntax::ast;
use metasl_syntax::lexer::FloatSuffix;
use std::collections::HashMap;

/// One body to lower.
pub(crate) enum Work<'p> {
    /// A global function.
    Function {
        id: FunctionId,
        def: &'p ast::FunctionDef,
    },
    /// A shader method.
    Method {
        id: FunctionId,
        shader: ShaderId,
        def: &'p ast::FunctionDef,
    },
    /// A global const initialiser or a shader variable default: `return expr;` converted to `ty`.
    Init {
        id: FunctionId,
        expr: &'p ast::Expr,
        ty: Type,
        texture_default: bool,
    },
    /// The `eval` expression.
    Eval { id: FunctionId, expr: &'p ast::Expr },
}

impl Work<'_> {
    pub fn id(&self) -> FunctionId {
        match self {
            Work::Function { id, .. }
            | Work::Method { id, .. }
            | Work::Init { id, .. }
            | Work::Eval { id, .. } => *id,
        }
    }
}

#[derive(Clone, Debug)]
struct LocalBinding {
    id: LocalId,
    ty: Type,
    is_const: bool,
    span: Span,
    /// Declared, but its type or initialiser had an error: uses are skipped silently (already reported).
    poisoned: bool,
}

#[derive(Clone, Copy, PartialEq, Eq)]
enum Breakable {
    Loop,
    Switch,
}

type Typed = (ExprId, Type);

/// Lowers one body.
pub(crate) struct FnLower<'c> {
    cx: &'c mut Ctx,
    shader: Option<ShaderId>,
    f: Function,
    scopes: Vec<HashMap<String, LocalBinding>>,
    breakables: Vec<Breakable>,
}

/// Whether a function writes shader variable `var` anywhere (assignment, increment or out argument).
pub(crate) fn writes_shader_var(f: &Function, var: u32) -> bool {
    let hits = |p: &Place| p.root == PlaceRoot::ShaderVar(ShaderVarId(var));
    f.exprs.iter().any(|e| match &e.kind {
        Expr::Assign { place, .. } | Expr::IncDec { place, .. } => hits(place),
        Expr::Call { args, .. } | Expr::Builtin { args, .. } => {
            args.iter().any(|a| matches!(a, Arg::Place(p) if hits(p)))
        }
        _ => false,
    })
}

fn swizzle_lanes(name: &str, ty: &Type) -> Result<Vec<u8>, String> {
    let count = ty.component_count().unwrap_or(1) as u8;
    let xyzw = "xyzw";
    let rgba = "rgba";
    if name.len() > 4 {
        return Err(format!("swizzle `.{name}` has more than 4 components"));
    }
    let set = if name.chars().all(|c| xyzw.contains(c)) {
        xyzw
    } else if name.chars().all(|c| rgba.contains(c)) {
        rgba
    } else if name.chars().all(|c| xyzw.contains(c) || rgba.contains(c)) {
        return Err(format!("swizzle `.{name}` mixes `xyzw` and `rgba` letters"));
    } else {
        return Err(String::new());
    };
    if ty.is_color() && set == xyzw {
        return Err(format!(
            "`{}` components are named `rgba`; write `.{}`",
            ty,
            name.chars()
                .map(|c| rgba.as_bytes()[xyzw.find(c).unwrap_or(0)] as char)
                .collect::<String>()
        ));
    }
    let mut lanes = Vec::new();
    for c in name.chars() {
        let lane = set.find(c).unwrap_or(0) as u8;
        if lane >= count {
            return Err(format!(
                "swizzle `.{name}` is out of range for `{ty}` ({count} components)"
            ));
        }
        lanes.push(lane);
    }
    Ok(lanes)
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

impl<'c> FnLower<'c> {
    pub(crate) fn lower(cx: &'c mut Ctx, work: Work<'_>) -> Option<Function> {
        let id = work.id();
        let sig = cx.sigs[id.index()].clone();
        let shader = match (&work, sig.kind) {
            (_, FunctionKind::Method(s)) => Some(s),
            (Work::Method { shader, .. }, _) => Some(*shader),
            _ => None,
        };
        let f = Function {
            name: sig.name.clone(),
            kind: sig.kind,
            params: Vec::new(),
            ret: sig.ret.clone(),
            locals: Vec::new(),
            exprs: Vec::new(),
            body: Vec::new(),
            span: sig.span,
        };
        let mut lw = FnLower {
            cx,
            shader,
            f,
            scopes: vec![HashMap::new()],
            breakables: Vec::new(),
        };
        let errors_before = lw.cx.diags.iter().filter(|d| d.is_error()).count();
        match work {
            Work::Function { def, .. } | Work::Method { def, .. } => {
                for (ty, mode, name) in &sig.params {
                    let local = lw.new_local(name, ty.clone());
                    lw.f.params.push(Param {
                        name: name.clone(),
                        ty: ty.clone(),
                        mode: *mode,
                        local,
                    });
                    lw.scopes[0].insert(
                        name.clone(),
                        LocalBinding {
                            id: local,
                            ty: ty.clone(),
                            is_const: false,
                            span: sig.span,
                            poisoned: false,
                        },
                    );
                }
                if let Some(body) = &def.body {
                    // The body shares the parameters' scope: redeclaring a parameter is an error.
                    let mut block = Vec::new();
                    for st in &body.stmts {
                        lw.stmt(st, &mut block);
                    }
                    if lw.f.ret != Type::Void && !always_returns(&block) {
                        let span = body.span.end_point();
                        let span = Span {
                            start: span.start.saturating_sub(1),
                            ..span
                        };
                        lw.cx.error(
                            Diagnostic::error(
                                format!(
                                    "function `{}` does not return a value on every path",
                                    sig.name
                                ),
                                span,
                            )
                            .with_span_label("control can reach the end of the body here")
                            .with_label(
                                sig.span,
                                format!("declared to return `{}`", lw.cx.type_name(&sig.ret)),
                            ),
                        );
                    }
                    lw.f.body = block;
                }
            }
            Work::Init {
                expr,
                ty,
                texture_default,
                ..
            } => {
                let value = if texture_default {
                    lw.texture_default(expr, &ty)
                } else {
                    lw.expr_as(expr, &ty, "the declared type")
                };
                if let Some(v) = value {
                    lw.f.body = vec![Stmt::Return(Some(v))];
                }
            }
            Work::Eval { expr, .. } => {
                if let Some((v, ty)) = lw.expr(expr) {
                    if ty == Type::Void {
                        lw.cx.error(
                            Diagnostic::error("the expression has no value", expr.span)
                                .with_span_label("this call returns `void`"),
                        );
                    } else {
                        lw.f.ret = ty.clone();
                        lw.cx.sigs[id.index()].ret = ty;
                        lw.f.body = vec![Stmt::Return(Some(v))];
                    }
                }
            }
        }
        let errors_after = lw.cx.diags.iter().filter(|d| d.is_error()).count();
        (errors_after == errors_before).then_some(lw.f)
    }

    // ---- helpers -------------------------------------------------------------------------------

    fn error(&mut self, d: Diagnostic) {
        self.cx.error(d);
    }

    fn tn(&self, t: &Type) -> String {
        self.cx.type_name(t)
    }

    fn push(&mut self, kind: Expr, ty: Type, span: Span) -> ExprId {
        self.f.exprs.push(ExprNode { kind, ty, span });
        ExprId(self.f.exprs.len() as u32 - 1)
    }

    fn new_local(&mut self, name: &str, ty: Type) -> LocalId {
        self.f.locals.push(Local {
            name: name.to_string(),
            ty,
        });
        LocalId(self.f.locals.len() as u32 - 1)
    }

    fn convert(&mut self, (id, from): Typed, to: &Type) -> ExprId {
        if from == *to {
            return id;
        }
        let span = self.f.exprs[id.index()].span;
        self.push(Expr::Convert { arg: id }, to.clone(), span)
    }

    /// Converts implicitly to `to` or reports a mismatch (`what` names the expectation).
    fn coerce(&mut self, v: Typed, to: &Type, span: Span, what: &str) -> Option<ExprId> {
        if implicit_cost(&v.1, to).is_some() {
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
                "a scalar does not broadcast here; write `{}(...)`",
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
    fn expr_as(&mut self, e: &ast::Expr, ty: &Type, what: &str) -> Option<ExprId> {
        if let ast::ExprKind::InitList(items) = &e.kind {
            return self.init_list(items, ty, e.span);
        }
        let v = self.expr(e)?;
        self.coerce(v, ty, e.span, what)
    }

    fn texture_default(&mut self, e: &ast::Expr, ty: &Type) -> Option<ExprId> {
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

    fn init_list(&mut self, items: &[ast::Expr], ty: &Type, span: Span) -> Option<ExprId> {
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

    fn lookup_local(&self, name: &str) -> Option<&LocalBinding> {
        self.scopes.iter().rev().find_map(|s| s.get(name))
    }

    fn shader_var(&self, name: &str) -> Option<(ShaderVarId, Type, VarRole)> {
        let sid = self.shader?;
        let sh = &self.cx.module.shaders[sid.index()];
        sh.vars.iter().position(|v| v.name == name).map(|i| {
            (
                ShaderVarId(i as u32),
                sh.vars[i].ty.clone(),
                sh.vars[i].role,
            )
        })
    }

    fn visible_names(&self) -> Vec<String> {
        let mut v: Vec<String> = self.scopes.iter().flat_map(|s| s.keys().cloned()).collect();
        if let Some(sid) = self.shader {
            v.extend(
                self.cx.module.shaders[sid.index()]
                    .vars
                    .iter()
                    .map(|x| x.name.clone()),
            );
        }
        v.extend(self.cx.globals.keys().cloned());
        v.push("WAVELENGTH_MIN".into());
        v.push("WAVELENGTH_MAX".into());
        v
    }

    fn unknown_name(&mut self, id: &ast::Ident) {
        let mut d = Diagnostic::error(format!("unknown name `{}`", id.name), id.span)
            .with_span_label("not found in this scope");
        let names = self.visible_names();
        if let Some(s) = suggest(&id.name, names.iter().map(String::as_str)) {
            d = d.with_note(format!("did you mean `{s}`?"));
        }
        self.error(d);
    }

    // ---- statements ----------------------------------------------------------------------------

    fn block(&mut self, stmts: &[ast::Stmt]) -> Block {
        self.scopes.push(HashMap::new());
        let mut out = Vec::new();
        for s in stmts {
            self.stmt(s, &mut out);
        }
        self.scopes.pop();
        out
    }

    /// A nested statement (if/loop body): its own scope.
    fn sub_block(&mut self, s: &ast::Stmt) -> Block {
        match &s.kind {
            ast::StmtKind::Block(b) => self.block(&b.stmts),
            _ => self.block(std::slice::from_ref(s)),
        }
    }

    fn cond(&mut self, e: &ast::Expr, what: &str) -> Option<ExprId> {
        let (id, ty) = self.expr(e)?;
        if ty != Type::BOOL {
            let mut d = Diagnostic::error(
                format!("{what} must be `bool`, found `{}`", self.tn(&ty)),
                e.span,
            )
            .with_span_label("not a `bool`");
            if ty.is_numeric() && ty.is_scalar() {
                d = d.with_note("compare explicitly, e.g. `x != 0`");
            } else if ty.is_bool_based() {
                d = d.with_note("reduce a vector condition with `all(...)` or `any(...)`");
            }
            self.error(d);
            return None;
        }
        Some(id)
    }

    fn local_decl(&mut self, decl: &ast::VarDecl, out: &mut Block) {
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

    fn stmt(&mut self, s: &ast::Stmt, out: &mut Block) {
        use ast::StmtKind as K;
        match &s.kind {
            K::Empty | K::Error => {}
            K::Block(b) => {
                let inner = self.block(&b.stmts);
                out.push(Stmt::Block(inner));
            }
            K::Var(decl) => self.local_decl(decl, out),
            K::Expr(e) => {
                if let Some((id, _)) = self.expr(e) {
                    out.push(Stmt::Expr(id));
                }
            }
            K::If(c, then, else_) => {
                let cond = self.cond(c, "an `if` condition");
                let then = self.sub_block(then);
                let else_ = else_
                    .as_ref()
                    .map(|e| self.sub_block(e))
                    .unwrap_or_default();
                if let Some(cond) = cond {
                    out.push(Stmt::If { cond, then, else_ });
                }
            }
            K::While(c, body) => {
                let cond = self.cond(c, "a `while` condition");
                self.breakables.push(Breakable::Loop);
                let inner = self.sub_block(body);
                self.breakables.pop();
                if let Some(cond) = cond {
                    // `while (true)` has no exit test, so a body that returns makes the loop return.
                    let mut body = if is_true(c) {
                        Vec::new()
                    } else {
                        vec![Stmt::If {
                            cond,
                            then: Vec::new(),
                            else_: vec![Stmt::Break],
                        }]
                    };
                    body.extend(inner);
                    out.push(Stmt::Loop {
                        body,
                        continuing: Vec::new(),
                    });
                }
            }
            K::DoWhile(body, c) => {
                self.breakables.push(Breakable::Loop);
                let inner = self.sub_block(body);
                self.breakables.pop();
                let Some(cond) = self.cond(c, "a `do ... while` condition") else {
                    return;
                };
                if is_true(c) {
                    out.push(Stmt::Loop {
                        body: inner,
                        continuing: Vec::new(),
                    });
                    return;
                }
                // `continue` must test the condition too, so the test sits at the top of the loop body and
                // is skipped on the first pass: `first = true; loop { if (!first && !c) break; first = false; body }`.
                let first = self.new_local("do_while.first", Type::BOOL);
                let t = self.push(Expr::Literal(Literal::Bool(true)), Type::BOOL, c.span);
                let fl = self.push(Expr::Literal(Literal::Bool(false)), Type::BOOL, c.span);
                let load = self.push(Expr::Load(Place::local(first)), Type::BOOL, c.span);
                let clear = self.push(
                    Expr::Assign {
                        place: Place::local(first),
                        op: None,
                        value: fl,
                    },
                    Type::BOOL,
                    c.span,
                );
                out.push(Stmt::Init {
                    local: first,
                    value: Some(t),
                });
                let test = Stmt::If {
                    cond: load,
                    then: Vec::new(),
                    else_: vec![Stmt::If {
                        cond,
                        then: Vec::new(),
                        else_: vec![Stmt::Break],
                    }],
                };
                let mut body = vec![test, Stmt::Expr(clear)];
                body.extend(inner);
                out.push(Stmt::Loop {
                    body,
                    continuing: Vec::new(),
                });
            }
            K::For {
                init,
                cond,
                step,
                body,
            } => {
                self.scopes.push(HashMap::new());
                let mut outer = Vec::new();
                if let Some(i) = init {
                    self.stmt(i, &mut outer);
                }
                let cond = cond.as_ref().map(|c| self.cond(c, "a `for` condition"));
                let step = step.as_ref().map(|s| self.expr(s));
                self.breakables.push(Breakable::Loop);
                let inner = self.sub_block(body);
                self.breakables.pop();
                self.scopes.pop();
                let mut lbody = Vec::new();
                match cond {
                    Some(Some(c)) => lbody.push(Stmt::If {
                        cond: c,
                        then: Vec::new(),
                        else_: vec![Stmt::Break],
                    }),
                    Some(None) => return,
                    None => {}
                }
                lbody.extend(inner);
                let continuing = match step {
                    Some(Some((s, _))) => vec![Stmt::Expr(s)],
                    Some(None) => return,
                    None => Vec::new(),
                };
                outer.push(Stmt::Loop {
                    body: lbody,
                    continuing,
                });
                out.push(Stmt::Block(outer));
            }
            K::Switch(sel, cases) => self.switch(sel, cases, out),
            K::Break => {
                if self.breakables.is_empty() {
                    self.error(
                        Diagnostic::error("`break` outside a loop or `switch`", s.span)
                            .with_span_label("nothing to break out of"),
                    );
                } else {
                    out.push(Stmt::Break);
                }
            }
            K::Continue => {
                if !self.breakables.contains(&Breakable::Loop) {
                    self.error(
                        Diagnostic::error("`continue` outside a loop", s.span)
                            .with_span_label("not in a loop"),
                    );
                } else {
                    out.push(Stmt::Continue);
                }
            }
            K::Return(value) => {
                let ret = self.f.ret.clone();
                match (value, &ret) {
                    (None, Type::Void) => out.push(Stmt::Return(None)),
                    (None, _) => {
                        self.error(
                            Diagnostic::error(
                                format!("`return` needs a value of type `{}`", self.tn(&ret)),
                                s.span,
                            )
                            .with_span_label("missing value"),
                        );
                        out.push(Stmt::Return(None));
                    }
                    (Some(e), Type::Void) => {
                        let _ = self.expr(e);
                        self.error(
                            Diagnostic::error("a `void` function cannot return a value", e.span)
                                .with_span_label("remove this value"),
                        );
                    }
                    (Some(e), _) => match self.expr_as(e, &ret, "the return value") {
                        Some(v) => out.push(Stmt::Return(Some(v))),
                        // Already reported; the path still returns, so no "missing return" follows.
                        None => out.push(Stmt::Return(None)),
                    },
                }
            }
        }
    }

    fn switch(&mut self, sel: &ast::Expr, cases: &[ast::SwitchCase], out: &mut Block) {
        let selector = self.expr(sel);
        let enum_ty = match &selector {
            Some((_, Type::Enum(e))) => Some(*e),
            Some((_, Type::Scalar(Scalar::Int))) => None,
            Some((_, other)) => {
                let t = self.tn(other);
                self.error(
                    Diagnostic::error(
                        format!("`switch` needs an `int` or enum value, found `{t}`"),
                        sel.span,
                    )
                    .with_span_label("not an int"),
                );
                None
            }
            None => None,
        };
        let _ = enum_ty;
        self.breakables.push(Breakable::Switch);
        let mut seen: HashMap<i32, Span> = HashMap::new();
        let mut default_seen: Option<Span> = None;
        let mut ir_cases = Vec::new();
        self.scopes.push(HashMap::new());
        for c in cases {
            let mut values = Vec::new();
            let mut default = false;
            for l in &c.labels {
                match l {
                    None => {
                        if let Some(prev) = default_seen {
                            self.error(
                                Diagnostic::error("`switch` has more than one `default`", c.span)
                                    .with_span_label("second default")
                                    .with_label(prev, "first default"),
                            );
                        }
                        default_seen = Some(c.span);
                        default = true;
                    }
                    Some(e) => match crate::consts::fold_int(e, self.cx) {
                        Some(v) if i32::try_from(v).is_ok() || (v >= 0 && v <= u32::MAX as i64) => {
                            let v = v as i32;
                            if let Some(prev) = seen.get(&v) {
                                let prev = *prev;
                                self.error(
                                    Diagnostic::error(format!("duplicate `case {v}`"), e.span)
                                        .with_span_label("repeated label")
                                        .with_label(prev, "first used here"),
                                );
                            } else {
                                seen.insert(v, e.span);
                                values.push(v);
                            }
                        }
                        _ => self.error(
                            Diagnostic::error("`case` label must be an integer constant", e.span)
                                .with_span_label("not a constant"),
                        ),
                    },
                }
            }
            let mut body = Vec::new();
            for s in &c.body {
                self.stmt(s, &mut body);
            }
            ir_cases.push(SwitchCase {
                values,
                default,
                body,
            });
        }
        self.scopes.pop();
        self.breakables.pop();
        if let Some((id, _)) = selector {
            // Enum selectors compare as their int values.
            let sel_ty = self.f.exprs[id.index()].ty.clone();
            let selector = if let Type::Enum(_) = sel_ty {
                self.convert((id, sel_ty), &Type::INT)
            } else {
                id
            };
            out.push(Stmt::Switch {
                selector,
                cases: ir_cases,
            });
        }
    }

    // ---- expressions ---------------------------------------------------------------------------

    /// Types and lowers one expression (growing the stack on demand: nesting is bounded by the parser,
    /// but a host may compile on a thread with a small stack).
    fn expr(&mut self, e: &ast::Expr) -> Option<Typed> {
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
            K::Ternary(c, a, b) => {
                let cond = self.cond(c, "a `?:` condition");
                let a = self.expr(a);
                let b = self.expr(b);
                let (cond, a, b) = (cond?, a?, b?);
                let ty = if implicit_cost(&b.1, &a.1).is_some() {
                    a.1.clone()
                } else if implicit_cost(&a.1, &b.1).is_some() {
                    b.1.clone()
                } else {
                    let (ta, tb) = (self.tn(&a.1), self.tn(&b.1));
                    self.error(
                        Diagnostic::error(
                            format!("the branches of `?:` have different types `{ta}` and `{tb}`"),
                            e.span,
                        )
                        .with_span_label("no common type"),
                    );
                    return None;
                };
                let then = self.convert(a, &ty);
                let else_ = self.convert(b, &ty);
                Some((
                    self.push(Expr::Select { cond, then, else_ }, ty.clone(), e.span),
                    ty,
                ))
            }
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
        if let Some((v, ty, _)) = self.shader_var(&id.name) {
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

    /// An l-value: a local, a writable shader variable, or a field/element/swizzle of one.
    fn place(&mut self, e: &ast::Expr, what: &str) -> Option<(Place, Type)> {
        match self.place_inner(e, Some(what)) {
            PlaceResult::Place(p, t) => Some((p, t)),
            PlaceResult::Failed => None,
            PlaceResult::NotPlace => {
                self.error(
                    Diagnostic::error(
                        format!("cannot assign to this expression with {what}"),
                        e.span,
                    )
                    .with_span_label("not a variable, field, element or swizzle of one"),
                );
                None
            }
        }
    }

    /// `write`: `Some(operation)` when the place is written (then read-only roots are errors).
    fn place_inner(&mut self, e: &ast::Expr, write: Option<&str>) -> PlaceResult {
        use ast::ExprKind as K;
        match &e.kind {
            K::Name(id) => {
                if let Some(b) = self.lookup_local(&id.name).cloned() {
                    if b.poisoned {
                        return PlaceResult::Failed;
                    }
                    if b.is_const
                        && let Some(w) = write
                    {
                        self.error(
                            Diagnostic::error(
                                format!("cannot modify constant `{}` with {w}", id.name),
                                e.span,
                            )
                            .with_span_label("declared `const`"),
                        );
                        return PlaceResult::Failed;
                    }
                    return PlaceResult::Place(Place::local(b.id), b.ty);
                }
                if let Some((v, ty, role)) = self.shader_var(&id.name) {
                    if role == VarRole::Input
                        && let Some(w) = write
                    {
                        self.error(
                            Diagnostic::error(
                                format!("cannot modify shader input `{}` with {w}", id.name),
                                e.span,
                            )
                            .with_span_label("inputs are read-only")
                            .with_note("copy it into a local variable first"),
                        );
                        return PlaceResult::Failed;
                    }
                    return PlaceResult::Place(Place::shader_var(v), ty);
                }
                if let Some(w) = write {
                    if self.cx.globals.contains_key(&id.name) || is_reserved_global(&id.name) {
                        self.error(
                            Diagnostic::error(
                                format!("cannot modify constant `{}` with {w}", id.name),
                                e.span,
                            )
                            .with_span_label("a global constant"),
                        );
                        return PlaceResult::Failed;
                    }
                    if self.cx.functions.contains_key(&id.name)
                        || Builtin::from_name(&id.name).is_some()
                    {
                        return PlaceResult::NotPlace;
                    }
                    self.unknown_name(id);
                    return PlaceResult::Failed;
                }
                PlaceResult::NotPlace
            }
            K::State(id) => {
                if let Some(w) = write {
                    self.error(
                        Diagnostic::error(
                            format!("cannot modify `state::{}` with {w}", id.name),
                            e.span,
                        )
                        .with_span_label("state variables are read-only"),
                    );
                    return PlaceResult::Failed;
                }
                PlaceResult::NotPlace
            }
            K::Member(base, field) => {
                let (mut place, bty) = match self.place_inner(base, write) {
                    PlaceResult::Place(p, t) => (p, t),
                    other => return other,
                };
                match &bty {
                    Type::Struct(sid) => {
                        let def = &self.cx.module.structs[sid.index()];
                        match def.fields.iter().position(|f| f.name == field.name) {
                            Some(k) => {
                                let ty = def.fields[k].ty.clone();
                                if matches!(place.path.last(), Some(Projection::Swizzle(_))) {
                                    return PlaceResult::NotPlace;
                                }
                                place.path.push(Projection::Field(k as u32));
                                PlaceResult::Place(place, ty)
                            }
                            None => {
                                self.unknown_field(&bty, field);
                                PlaceResult::Failed
                            }
                        }
                    }
                    t if t.is_scalar()
                        || matches!(t, Type::Vector(..) | Type::Color | Type::Color3) =>
                    {
                        let lanes = match swizzle_lanes(&field.name, t) {
                            Ok(l) => l,
                            Err(msg) => {
                                self.bad_member(t, field, msg);
                                return PlaceResult::Failed;
                            }
                        };
                        let s = t.scalar().unwrap_or(Scalar::Float);
                        let composed = matches!(place.path.last(), Some(Projection::Swizzle(_)));
                        let lanes = match place.path.last() {
                            Some(Projection::Swizzle(prev)) => {
                                let composed: Vec<u8> =
                                    lanes.iter().map(|&l| prev[l as usize]).collect();
                                place.path.pop();
                                composed
                            }
                            _ => lanes,
                        };
                        if let Some(w) = write {
                            let mut sorted = lanes.clone();
                            sorted.sort();
                            sorted.dedup();
                            if sorted.len() != lanes.len() {
                                self.error(
                                    Diagnostic::error(format!("swizzle `.{}` repeats a component and cannot be written with {w}", field.name), field.span)
                                        .with_span_label("each component may be written once"),
                                );
                                return PlaceResult::Failed;
                            }
                        }
                        let ty = metasl_ir::swizzle_type(t, s, lanes.len());
                        // `x.x` of a scalar variable is the variable itself; after a swizzle the
                        // composed lanes index the underlying vector and stay a swizzle.
                        if t.is_scalar() && lanes == [0] && !composed {
                            return PlaceResult::Place(place, ty);
                        }
                        place.path.push(Projection::Swizzle(lanes));
                        PlaceResult::Place(place, ty)
                    }
                    t => {
                        let t = t.clone();
                        self.bad_member(&t, field, String::new());
                        PlaceResult::Failed
                    }
                }
            }
            K::Index(base, index) => {
                let (mut place, bty) = match self.place_inner(base, write) {
                    PlaceResult::Place(p, t) => (p, t),
                    other => return other,
                };
                if matches!(place.path.last(), Some(Projection::Swizzle(_))) {
                    return PlaceResult::NotPlace;
                }
                let Some(ety) = self.index_type(&bty, base.span) else {
                    return PlaceResult::Failed;
                };
                let Some(ix) = self.index_value(index, &bty) else {
                    return PlaceResult::Failed;
                };
                place.path.push(Projection::Index(ix));
                PlaceResult::Place(place, ety)
            }
            _ => PlaceResult::NotPlace,
        }
    }

    fn unknown_field(&mut self, ty: &Type, field: &ast::Ident) {
        let Type::Struct(sid) = ty else { return };
        let def = &self.cx.module.structs[sid.index()];
        let mut d = Diagnostic::error(
            format!("struct `{}` has no field `{}`", def.name, field.name),
            field.span,
        )
        .with_span_label("unknown field");
        if let Some(s) = suggest(&field.name, def.fields.iter().map(|f| f.name.as_str())) {
            d = d.with_note(format!("did you mean `{s}`?"));
        }
        self.error(d);
    }

    fn bad_member(&mut self, ty: &Type, field: &ast::Ident, msg: String) {
        let t = self.tn(ty);
        let msg = if msg.is_empty() {
            format!("`{t}` has no field or component `{}`", field.name)
        } else {
            msg
        };
        self.error(Diagnostic::error(msg, field.span).with_span_label(format!("on a `{t}`")));
    }

    fn index_type(&mut self, bty: &Type, span: Span) -> Option<Type> {
        match bty {
            Type::Array(e, _) => Some((**e).clone()),
            Type::Vector(s, _) => Some(Type::Scalar(*s)),
            Type::Color | Type::Color3 => Some(Type::FLOAT),
            Type::Matrix(s, _, c) => Some(Type::Vector(*s, *c)),
            other => {
                let t = self.tn(other);
                self.error(
                    Diagnostic::error(format!("cannot index a value of type `{t}`"), span)
                        .with_span_label("not an array, vector or matrix"),
                );
                None
            }
        }
    }

    fn index_value(&mut self, index: &ast::Expr, bty: &Type) -> Option<ExprId> {
        let v = self.expr(index)?;
        let ix = match &v.1 {
            Type::Scalar(Scalar::Int) => v.0,
            Type::Enum(_) => self.convert(v.clone(), &Type::INT),
            other => {
                let t = self.tn(other);
                self.error(
                    Diagnostic::error(
                        format!("an index must be an `int`, found `{t}`"),
                        index.span,
                    )
                    .with_span_label("not an int"),
                );
                return None;
            }
        };
        // A constant index that is out of range is almost surely a mistake (it would read zero).
        let len = match bty {
            Type::Array(_, Some(n)) => Some(i64::from(*n)),
            Type::Vector(_, n) => Some(i64::from(*n)),
            Type::Color => Some(4),
            Type::Color3 => Some(3),
            Type::Matrix(_, r, _) => Some(i64::from(*r)),
            _ => None,
        };
        if let (Some(n), Some(k)) = (len, crate::consts::fold_int(index, self.cx))
            && !(0..n).contains(&k)
        {
            let t = self.tn(bty);
            self.error(
                Diagnostic::error(format!("index {k} is out of bounds for `{t}`"), index.span)
                    .with_span_label(format!("valid indices are 0 to {}", n - 1)),
            );
            return None;
        }
        Some(ix)
    }

    /// Reads of `a.b`, `a[i]`: through a place when the base is a variable, else on the value.
    fn access(&mut self, e: &ast::Expr) -> Option<Typed> {
        match self.place_inner(e, None) {
            PlaceResult::Place(p, ty) => {
                return Some((self.push(Expr::Load(p), ty.clone(), e.span), ty));
            }
            PlaceResult::Failed => return None,
            PlaceResult::NotPlace => {}
        }
        match &e.kind {
            ast::ExprKind::Member(base, field) => {
                let b = self.expr(base)?;
                match &b.1 {
                    Type::Struct(sid) => {
                        let def = &self.cx.module.structs[sid.index()];
                        match def.fields.iter().position(|f| f.name == field.name) {
                            Some(k) => {
                                let ty = def.fields[k].ty.clone();
                                Some((
                                    self.push(
                                        Expr::Field {
                                            base: b.0,
                                            field: k as u32,
                                        },
                                        ty.clone(),
                                        e.span,
                                    ),
                                    ty,
                                ))
                            }
                            None => {
                                let t = b.1.clone();
                                self.unknown_field(&t, field);
                                None
                            }
                        }
                    }
                    t if t.is_scalar()
                        || matches!(t, Type::Vector(..) | Type::Color | Type::Color3) =>
                    {
                        let t = t.clone();
                        let lanes = match swizzle_lanes(&field.name, &t) {
                            Ok(l) => l,
                            Err(msg) => {
                                self.bad_member(&t, field, msg);
                                return None;
                            }
                        };
                        let ty = metasl_ir::swizzle_type(
                            &t,
                            t.scalar().unwrap_or(Scalar::Float),
                            lanes.len(),
                        );
                        Some((
                            self.push(Expr::Swizzle { base: b.0, lanes }, ty.clone(), e.span),
                            ty,
                        ))
                    }
                    t => {
                        let t = t.clone();
                        self.bad_member(&t, field, String::new());
                        None
                    }
                }
            }
            ast::ExprKind::Index(base, index) => {
                let b = self.expr(base)?;
                let ety = self.index_type(&b.1, base.span)?;
                let ix = self.index_value(index, &b.1)?;
                Some((
                    self.push(
                        Expr::Index {
                            base: b.0,
                            index: ix,
                        },
                        ety.clone(),
                        e.span,
                    ),
                    ety,
                ))
            }
            _ => None,
        }
    }

    // ---- calls and constructors ----------------------------------------------------------------

    fn call(&mut self, callee: &ast::Expr, args: &[ast::Expr], span: Span) -> Option<Typed> {
        let name = match &callee.kind {
            ast::ExprKind::Name(id) => id.clone(),
            ast::ExprKind::Index(base, size) => {
                // `T[N](...)`: an array constructor.
                if let ast::ExprKind::Name(id) = &base.kind
                    && (builtin_type(&id.name).is_some() || self.cx.types.contains_key(&id.name))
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
        if let Some(ty) = builtin_type(&name.name)
            .or_else(|| self.cx.types.get(&name.name).map(|(t, _)| t.clone()))
        {
            return self.constructor(&ty, args, span, name.span);
        }
        // Methods of the current shader, then global functions, then the standard library.
        let user: Option<Vec<FunctionId>> = self
            .shader
            .and_then(|s| {
                self.cx
                    .methods
                    .get(s.index())
                    .and_then(|m| m.get(&name.name))
                    .cloned()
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
                return Some((
                    self.push(Expr::Derivative { axis, arg }, ret.clone(), span),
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
        if self.lookup_local(&name.name).is_some() {
            d = d.with_note(format!("`{}` is a variable", name.name));
        }
        let owner = self
            .cx
            .methods
            .iter()
            .position(|m| m.contains_key(&name.name));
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

    fn constructor(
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

enum PlaceResult {
    Place(Place, Type),
    NotPlace,
    Failed,
}

/// Whether a condition is the literal `true` (a loop without an exit test).
fn is_true(e: &ast::Expr) -> bool {
    matches!(e.kind, ast::ExprKind::Bool(true))
}

/// Whether control cannot fall off the end of `block`.
fn always_returns(block: &Block) -> bool {
    block.iter().any(stmt_returns)
}

fn stmt_returns(s: &Stmt) -> bool {
    match s {
        Stmt::Return(_) => true,
        Stmt::Block(b) => always_returns(b),
        Stmt::If { then, else_, .. } => always_returns(then) && always_returns(else_),
        Stmt::Loop { body, .. } => !contains_break(body),
        Stmt::Switch { cases, .. } => {
            cases.iter().any(|c| c.default)
                && !cases.iter().any(|c| contains_break(&c.body))
                && cases.last().is_some_and(|c| always_returns(&c.body))
        }
        _ => false,
    }
}

/// Whether a `break` in `block` leaves the enclosing loop or switch (not one nested inside).
fn contains_break(block: &Block) -> bool {
    block.iter().any(|s| match s {
        Stmt::Break => true,
        Stmt::Block(b) => contains_break(b),
        Stmt::If { then, else_, .. } => contains_break(then) || contains_break(else_),
        _ => false,
    })
}
