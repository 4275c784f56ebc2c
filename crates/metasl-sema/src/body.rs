//! Lowering of function bodies, methods, constant initialisers and defaults to typed IR.
//!
//! Every expression is typed bottom-up; implicit conversions become explicit `Convert` nodes; calls are
//! resolved against the builtin table or the user's overloads; places (l-values) are checked for
//! writability; loops become `Loop` with explicit exits. Errors are reported once, at the innermost
//! point, and lowering goes on (a failed sub-expression yields `None`, silently, to its parent).
//!
//! The lowering state ([`FnLower`]: the function being built, its scopes and the enclosing loops and
//! switches) and the entry point [`FnLower::lower`] live here; each submodule is one `impl FnLower`
//! block for one concern: [`statements`] (blocks, control flow, `switch`), [`locals`] (local
//! declarations), [`expressions`] (literals, names, operators, assignment), [`places`] (l-values,
//! member and index reads), [`calls`] (user and builtin calls, the linearity of derivative
//! arguments), [`derivative`] (the single-point form of `ddx`/`ddy`: the forward-mode rules written
//! as IR nodes), [`constructors`] (constructors and initialiser lists) and [`conversions`] (implicit
//! conversions). Submodules share the types declared here and call each other's methods; none
//! imports another.

mod calls;
mod constructors;
mod conversions;
mod derivative;
mod expressions;
mod locals;
mod places;
mod statements;

use crate::context::{Ctx, suggest};
use expressions::BUILTIN_CONSTANTS;
use metasl_diagnostics::{Diagnostic, Span};
use metasl_ir::{
    Arg, Block, Expr, ExprId, ExprNode, Function, FunctionId, FunctionKind, Local, LocalId, Param,
    Place, PlaceRoot, ShaderId, ShaderVarId, Stmt, Type, VarRole,
};
use metasl_syntax::ast;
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
        /// The shader that declared the body (the shader itself, or the base it inherits the body
        /// from): the body sees the shader as that one declares it (`Ctx::shader_depth`).
        origin: ShaderId,
    },
    /// A global const initialiser or a shader variable default: `return expr;` converted to `ty`.
    Init {
        id: FunctionId,
        expr: &'p ast::Expr,
        ty: Type,
        texture_default: bool,
        /// For a shader variable's default: the shader and the variable's index. Such a default sees
        /// the shader's earlier inputs (dialect section 11); one that reads any becomes a method of
        /// the shader (`FunctionKind::Method`, not listed among its methods).
        var: Option<(ShaderId, u32)>,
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
    /// While lowering the default of shader variable `k`: `k` (only earlier inputs are in scope).
    default_of: Option<u32>,
    /// For a method body or a variable's default inherited from a base: that base.
    inherited_from: Option<ShaderId>,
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

impl<'c> FnLower<'c> {
    pub(crate) fn lower(cx: &'c mut Ctx, work: Work<'_>) -> Option<Function> {
        let id = work.id();
        let sig = cx.sigs[id.index()].clone();
        let shader = match (&work, sig.kind) {
            (_, FunctionKind::Method(s)) => Some(s),
            (Work::Method { shader, .. }, _) => Some(*shader),
            (
                Work::Init {
                    var: Some((s, _)), ..
                },
                _,
            ) => Some(*s),
            _ => None,
        };
        let default_of = match &work {
            Work::Init {
                var: Some((_, k)), ..
            } => Some(*k),
            _ => None,
        };
        // A body or default inherited from a base (`Work::Method::origin`, `Ctx::init_scopes`).
        let origin = match &work {
            Work::Method { origin, .. } => Some(*origin),
            Work::Init { var: Some(_), .. } => cx.init_scopes.get(&id).copied(),
            _ => None,
        };
        let inherited_from = origin.filter(|o| Some(*o) != shader);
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
            default_of,
            inherited_from,
        };
        // Diagnostics are only appended: the body failed if one of those after this is an error
        // (a count of all of them per body would make a file of many errors quadratic).
        let diags_before = lw.cx.diags.len();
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
                if let (Some(sid), Some(k)) = (lw.shader, lw.default_of)
                    && reads_shader_vars(&lw.f)
                {
                    // A default over earlier inputs runs with the instance: a method of the shader
                    // (never folded: its value depends on the binding).
                    lw.f.kind = FunctionKind::Method(sid);
                    lw.cx.sigs[id.index()].kind = FunctionKind::Method(sid);
                    lw.cx.module.shaders[sid.index()].vars[k as usize].default_value = None;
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
        let failed = lw.cx.diags[diags_before..].iter().any(|d| d.is_error());
        (!failed).then_some(lw.f)
    }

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

    fn lookup_local(&self, name: &str) -> Option<&LocalBinding> {
        self.scopes.iter().rev().find_map(|s| s.get(name))
    }

    fn shader_var(&self, name: &str) -> Option<(ShaderVarId, Type, VarRole)> {
        let sid = self.shader?;
        let sh = &self.cx.module.shaders[sid.index()];
        let visible = match self.inherited_from {
            Some(o) => self.cx.module.shaders[o.index()].vars.len(),
            None => sh.vars.len(),
        };
        sh.vars[..visible]
            .iter()
            .position(|v| v.name == name)
            .map(|i| {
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
        v.extend(
            metasl_ir::StateVar::ALL
                .iter()
                .map(|s| s.name().to_string()),
        );
        v.extend(BUILTIN_CONSTANTS.iter().map(|c| c.to_string()));
        v.push("WAVELENGTH_MIN".into());
        v.push("WAVELENGTH_MAX".into());
        v
    }

    /// Whether the body being lowered may read shader variable `v` (named by `id`): always in a
    /// method; in the default of variable `k`, only an input declared before `k` (reported otherwise).
    fn default_may_read(&mut self, id: &ast::Ident, v: ShaderVarId, role: VarRole) -> bool {
        let Some(k) = self.default_of else {
            return true;
        };
        let Some(sid) = self.shader else {
            return true;
        };
        let sh = &self.cx.module.shaders[sid.index()];
        let own = &sh.vars[k as usize];
        let what = match own.role {
            VarRole::Input => "input",
            VarRole::Output => "output",
            VarRole::Member => "member",
        };
        let (own_name, own_span) = (own.name.clone(), own.span);
        let read = &sh.vars[v.index()];
        let read_span = read.span;
        let state_note = metasl_ir::StateVar::from_name(&id.name).map(|_| {
            format!(
                "`{0}` names the shader's variable here, which hides the state variable; write `state::{0}` to read the state",
                id.name
            )
        });
        let mut d = if own.role != VarRole::Input {
            Diagnostic::error(
                format!(
                    "the default of {what} `{own_name}` reads shader variable `{}`",
                    id.name
                ),
                id.span,
            )
            .with_span_label("not available here")
            .with_note(
                "only input defaults may read other inputs; assign the value in a method instead",
            )
        } else if v.0 == k {
            Diagnostic::error(
                format!("the default of input `{own_name}` reads `{own_name}` itself"),
                id.span,
            )
            .with_span_label("the input being defined")
        } else if role != VarRole::Input {
            let r = if role == VarRole::Output {
                "output"
            } else {
                "member"
            };
            Diagnostic::error(
                format!("the default of input `{own_name}` reads {r} `{}`", id.name),
                id.span,
            )
            .with_span_label("not an input")
            .with_label(read_span, format!("`{}` declared here", id.name))
            .with_note("an input's default may read the state and the inputs declared before it")
        } else if v.0 > k {
            Diagnostic::error(
                format!(
                    "the default of input `{own_name}` reads input `{}`, which is declared after it",
                    id.name
                ),
                id.span,
            )
            .with_span_label("declared later")
            .with_label(read_span, format!("`{}` declared here", id.name))
            .with_label(own_span, format!("`{own_name}` declared here"))
            .with_note(format!(
                "inputs are set in declaration order: declare `{}` before `{own_name}`",
                id.name
            ))
        } else {
            return true;
        };
        if let Some(n) = state_note {
            d = d.with_note(n);
        }
        self.error(d);
        false
    }

    fn unknown_name(&mut self, id: &ast::Ident) {
        // A `Brdf` output is no variable: methods can do nothing with it.
        if let Some(out) = self.shader.and_then(|s| {
            self.cx.module.shaders[s.index()]
                .brdf_outputs
                .iter()
                .find(|o| o.name == id.name)
        }) {
            let d = Diagnostic::error(
                format!(
                    "`{}` is a `Brdf` output, which a method cannot read or write",
                    id.name
                ),
                id.span,
            )
            .with_span_label("opaque `Brdf`")
            .with_label(out.span, format!("names the host BRDF \"{}\"", out.brdf_type))
            .with_note("the renderer evaluates the BRDF the output names; methods compute the block's other outputs");
            self.error(d);
            return;
        }
        let mut d = Diagnostic::error(format!("unknown name `{}`", id.name), id.span)
            .with_span_label("not found in this scope");
        if self.cx.may_suggest() {
            let names = self.visible_names();
            if let Some(s) = suggest(&id.name, names.iter().map(String::as_str)) {
                d = d.with_note(format!("did you mean `{s}`?"));
            }
        }
        self.error(d);
    }
}

/// Whether a lowered body reads (or names in any place) a shader variable.
fn reads_shader_vars(f: &Function) -> bool {
    let hits = |p: &Place| matches!(p.root, PlaceRoot::ShaderVar(_));
    f.exprs.iter().any(|e| match &e.kind {
        Expr::Load(p) | Expr::Assign { place: p, .. } | Expr::IncDec { place: p, .. } => hits(p),
        Expr::Call { args, .. } | Expr::Builtin { args, .. } => {
            args.iter().any(|a| matches!(a, Arg::Place(p) if hits(p)))
        }
        _ => false,
    })
}

enum PlaceResult {
    Place(Place, Type),
    NotPlace,
    Failed,
}

/// Whether control cannot fall off the end of `block`.
fn always_returns(block: &Block) -> bool {
    block.iter().any(stmt_returns)
}

fn stmt_returns(s: &Stmt) -> bool {
    // An `else if` chain nests `If`s as deep as it is long.
    stacker::maybe_grow(64 * 1024, 1024 * 1024, || stmt_returns_inner(s))
}

fn stmt_returns_inner(s: &Stmt) -> bool {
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
    stacker::maybe_grow(64 * 1024, 1024 * 1024, || {
        block.iter().any(|s| match s {
            Stmt::Break => true,
            Stmt::Block(b) => contains_break(b),
            Stmt::If { then, else_, .. } => contains_break(then) || contains_break(else_),
            _ => false,
        })
    })
}
