//! Statements: blocks and their scopes, conditions, `if`, the loops (lowered to `Loop` with
//! explicit exits), `break`/`continue` placement, `return` and `switch`.

use super::{Breakable, FnLower};
use metasl_diagnostics::{Diagnostic, Span};
use metasl_ir::{Block, Expr, ExprId, Literal, Place, Scalar, Stmt, SwitchCase, Type};
use metasl_syntax::ast;
use std::collections::HashMap;

impl FnLower<'_> {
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

    pub(super) fn cond(&mut self, e: &ast::Expr, what: &str) -> Option<ExprId> {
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

    /// Lowers one statement into `out`. An `else if` chain nests as deep as it is long (the parser
    /// does not count chains as nesting): grow the stack on demand.
    pub(super) fn stmt(&mut self, s: &ast::Stmt, out: &mut Block) {
        stacker::maybe_grow(64 * 1024, 1024 * 1024, || self.stmt_inner(s, out));
    }

    fn stmt_inner(&mut self, s: &ast::Stmt, out: &mut Block) {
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
}

/// Whether a condition is the literal `true` (a loop without an exit test).
fn is_true(e: &ast::Expr) -> bool {
    matches!(e.kind, ast::ExprKind::Bool(true))
}
