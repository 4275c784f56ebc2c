//! A stable text form of the syntax tree, for parser tests and `metaslc parse --dump`.
//!
//! Items and statements go one per line, indented; expressions are S-expressions: `(+ x (* y 2))`.

use crate::ast::*;
use crate::lexer::FloatSuffix;
use std::fmt::Write;

/// Renders a file's tree.
pub fn dump_file(file: &File) -> String {
    let mut d = Dumper {
        out: String::new(),
        indent: 0,
    };
    for item in &file.items {
        d.item(item);
    }
    d.out
}

/// Renders one expression as an S-expression.
pub fn dump_expr(e: &Expr) -> String {
    let mut s = String::new();
    expr(&mut s, e);
    s
}

struct Dumper {
    out: String,
    indent: usize,
}

fn dims(s: &mut String, dims: &[ArrayDim]) {
    for d in dims {
        match &d.size {
            Some(e) => {
                s.push('[');
                expr(s, e);
                s.push(']');
            }
            None => s.push_str("[]"),
        }
    }
}

fn annotations(s: &mut String, anns: &[Annotation]) {
    if anns.is_empty() {
        return;
    }
    s.push_str(" {");
    for a in anns {
        let _ = write!(s, " ({}", a.name.name);
        for e in &a.args {
            s.push(' ');
            expr(s, e);
        }
        s.push(')');
    }
    s.push_str(" }");
}

fn var_decl(s: &mut String, d: &VarDecl) {
    s.push_str("(var ");
    if d.is_const {
        s.push_str("const ");
    }
    s.push_str(&d.ty.name.name);
    for dec in &d.declarators {
        let _ = write!(s, " ({}", dec.name.name);
        dims(s, &dec.dims);
        if let Some(init) = &dec.init {
            s.push_str(" = ");
            expr(s, init);
        }
        annotations(s, &dec.annotations);
        s.push(')');
    }
    s.push(')');
}

/// Chains (`a + b + ...`, `else if`) make trees as deep as they are long: grow the stack on demand.
fn expr(s: &mut String, e: &Expr) {
    stacker::maybe_grow(64 * 1024, 1024 * 1024, || expr_inner(s, e));
}

fn expr_inner(s: &mut String, e: &Expr) {
    match &e.kind {
        ExprKind::Int { value, .. } => {
            let _ = write!(s, "{value}");
        }
        ExprKind::Float { text, suffix } => {
            s.push_str(text);
            s.push_str(match suffix {
                FloatSuffix::None => "f",
                FloatSuffix::Half => "h",
                FloatSuffix::Double => "d",
            });
        }
        ExprKind::Bool(b) => {
            let _ = write!(s, "{b}");
        }
        ExprKind::Str(t) => {
            let _ = write!(s, "{t:?}");
        }
        ExprKind::Name(i) => s.push_str(&i.name),
        ExprKind::State(i) => {
            let _ = write!(s, "state::{}", i.name);
        }
        ExprKind::BsdfFlag(i) => {
            let _ = write!(s, "bsdf::{}", i.name);
        }
        ExprKind::Unary(op, a) => {
            let name = match op {
                UnaryOp::PostInc => "post++",
                UnaryOp::PostDec => "post--",
                UnaryOp::Neg => "neg",
                other => other.as_str(),
            };
            let _ = write!(s, "({name} ");
            expr(s, a);
            s.push(')');
        }
        ExprKind::Binary(op, a, b) => {
            let _ = write!(s, "({} ", op.as_str());
            expr(s, a);
            s.push(' ');
            expr(s, b);
            s.push(')');
        }
        ExprKind::Assign(op, a, b) => {
            let _ = write!(s, "({}= ", op.map_or("", |o| o.as_str()));
            expr(s, a);
            s.push(' ');
            expr(s, b);
            s.push(')');
        }
        ExprKind::Ternary(c, a, b) => {
            s.push_str("(? ");
            expr(s, c);
            s.push(' ');
            expr(s, a);
            s.push(' ');
            expr(s, b);
            s.push(')');
        }
        ExprKind::Call(f, args) => {
            s.push_str("(call ");
            expr(s, f);
            for a in args {
                s.push(' ');
                expr(s, a);
            }
            s.push(')');
        }
        ExprKind::Member(b, f) => {
            s.push_str("(. ");
            expr(s, b);
            let _ = write!(s, " {})", f.name);
        }
        ExprKind::Index(b, i) => {
            s.push_str("([] ");
            expr(s, b);
            s.push(' ');
            expr(s, i);
            s.push(')');
        }
        ExprKind::InitList(items) => {
            s.push('{');
            for (i, a) in items.iter().enumerate() {
                if i > 0 {
                    s.push(' ');
                }
                expr(s, a);
            }
            s.push('}');
        }
        ExprKind::Error => s.push_str("<error>"),
    }
}

impl Dumper {
    fn line(&mut self, text: &str) {
        for _ in 0..self.indent {
            self.out.push_str("  ");
        }
        self.out.push_str(text);
        self.out.push('\n');
    }

    fn function(&mut self, f: &FunctionDef, what: &str) {
        let mut s = format!("{what} {} {}(", f.ret.name.name, f.name.name);
        for (i, p) in f.params.iter().enumerate() {
            if i > 0 {
                s.push_str(", ");
            }
            let mode = match p.mode {
                ParamMode::In => "in",
                ParamMode::Out => "out",
                ParamMode::InOut => "inout",
            };
            let _ = write!(
                s,
                "{mode} {}{} {}",
                if p.is_const { "const " } else { "" },
                p.ty.name.name,
                p.name.name
            );
            dims(&mut s, &p.dims);
        }
        s.push(')');
        match &f.body {
            None => {
                s.push_str(" prototype");
                self.line(&s);
            }
            Some(b) => {
                self.line(&s);
                self.block(b);
            }
        }
    }

    fn item(&mut self, item: &Item) {
        match item {
            Item::Import(i) => {
                let shown = if i.angle {
                    format!("<{}>", i.path)
                } else {
                    format!("{:?}", i.path)
                };
                self.line(&format!("import {shown}"));
            }
            Item::Function(f) => self.function(f, "function"),
            Item::Var(d) => {
                let mut s = String::new();
                var_decl(&mut s, d);
                self.line(&s);
            }
            Item::Struct(st) => {
                self.line(&format!("struct {}", st.name.name));
                self.indent += 1;
                for f in &st.fields {
                    let mut s = String::new();
                    var_decl(&mut s, f);
                    self.line(&s);
                }
                self.indent -= 1;
            }
            Item::Enum(en) => {
                let mut s = format!("enum {}", en.name.name);
                for (v, val) in &en.variants {
                    let _ = write!(s, " {}", v.name);
                    if let Some(e) = val {
                        s.push('=');
                        expr(&mut s, e);
                    }
                }
                self.line(&s);
            }
            Item::Typedef(t) => {
                let mut s = format!("typedef {} {}", t.ty.name.name, t.name.name);
                dims(&mut s, &t.dims);
                self.line(&s);
            }
            Item::Shader(sh) => {
                let kind = match sh.kind {
                    ShaderKind::Shader => "shader",
                    ShaderKind::Bsdf => "bsdf",
                    ShaderKind::Technique => "technique",
                    ShaderKind::Brdf => "brdf",
                };
                let mut s = format!("{kind} {}", sh.name.name);
                if let Some(b) = &sh.base {
                    let _ = write!(s, " : {}", b.name);
                }
                annotations(&mut s, &sh.annotations);
                self.line(&s);
                self.indent += 1;
                for m in &sh.members {
                    match m {
                        ShaderMember::Var(section, d) => {
                            let mut s = match section {
                                Section::Input => "input ",
                                Section::Output => "output ",
                                Section::Member => "member ",
                            }
                            .to_string();
                            var_decl(&mut s, d);
                            self.line(&s);
                        }
                        ShaderMember::Method(f) => self.function(f, "method"),
                        ShaderMember::Struct(st) => self.item(&Item::Struct(st.clone())),
                        ShaderMember::Enum(en) => self.item(&Item::Enum(en.clone())),
                        ShaderMember::Typedef(t) => self.item(&Item::Typedef(t.clone())),
                    }
                }
                self.indent -= 1;
            }
        }
    }

    fn block(&mut self, b: &Block) {
        self.indent += 1;
        for s in &b.stmts {
            self.stmt(s);
        }
        self.indent -= 1;
    }

    fn nested(&mut self, s: &Stmt) {
        match &s.kind {
            StmtKind::Block(b) => self.block(b),
            _ => {
                self.indent += 1;
                self.stmt(s);
                self.indent -= 1;
            }
        }
    }

    fn stmt(&mut self, s: &Stmt) {
        stacker::maybe_grow(64 * 1024, 1024 * 1024, || self.stmt_inner(s));
    }

    fn stmt_inner(&mut self, s: &Stmt) {
        match &s.kind {
            StmtKind::Empty => self.line(";"),
            StmtKind::Block(b) => {
                self.line("block");
                self.block(b);
            }
            StmtKind::Var(d) => {
                let mut t = String::new();
                var_decl(&mut t, d);
                self.line(&t);
            }
            StmtKind::Expr(e) => self.line(&dump_expr(e)),
            StmtKind::If(c, a, b) => {
                self.line(&format!("if {}", dump_expr(c)));
                self.nested(a);
                if let Some(b) = b {
                    self.line("else");
                    self.nested(b);
                }
            }
            StmtKind::While(c, body) => {
                self.line(&format!("while {}", dump_expr(c)));
                self.nested(body);
            }
            StmtKind::DoWhile(body, c) => {
                self.line("do");
                self.nested(body);
                self.line(&format!("while {}", dump_expr(c)));
            }
            StmtKind::For {
                init,
                cond,
                step,
                body,
            } => {
                let mut t = String::from("for");
                match init.as_deref().map(|s| &s.kind) {
                    Some(StmtKind::Var(d)) => {
                        t.push(' ');
                        var_decl(&mut t, d);
                    }
                    Some(StmtKind::Expr(e)) => {
                        t.push(' ');
                        expr(&mut t, e);
                    }
                    _ => t.push_str(" _"),
                }
                for part in [cond, step] {
                    t.push_str("; ");
                    match part {
                        Some(e) => expr(&mut t, e),
                        None => t.push('_'),
                    }
                }
                self.line(&t);
                self.nested(body);
            }
            StmtKind::Switch(sel, cases) => {
                self.line(&format!("switch {}", dump_expr(sel)));
                self.indent += 1;
                for c in cases {
                    let labels: Vec<String> = c
                        .labels
                        .iter()
                        .map(|l| {
                            l.as_ref()
                                .map_or("default".to_string(), |e| format!("case {}", dump_expr(e)))
                        })
                        .collect();
                    self.line(&labels.join(", "));
                    self.indent += 1;
                    for s in &c.body {
                        self.stmt(s);
                    }
                    self.indent -= 1;
                }
                self.indent -= 1;
            }
            StmtKind::Break => self.line("break"),
            StmtKind::Continue => self.line("continue"),
            StmtKind::Return(v) => match v {
                Some(e) => self.line(&format!("return {}", dump_expr(e))),
                None => self.line("return"),
            },
            StmtKind::Error => self.line("<error>"),
        }
    }
}
