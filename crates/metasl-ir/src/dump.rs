//! Stable, readable text form of a module (snapshot tests, `metaslc emit-ir`).
//!
//! One item per paragraph in module order. Expressions print as nested trees in MetaSL-like syntax
//! with these markers so that the text is unambiguous: locals are `name#id`, shader variables
//! `self.name`, user calls `name#fn(...)`, conversions `convert<T>(x)`, constructors `T{...}`,
//! matrix products `matmul(a, b)`, place arguments `&place`, derivatives `ddx(arg; single_point:
//! form)` (`none` without a form) and state differentials `dx(state::name)`. Literals carry a
//! suffix when the node type is not the literal's default (`1.5h`, `2.0d`, `4 as Bsdf_components`).
//! Tolerates invalid modules (out-of-range ids print as `?`), so it can be used to debug a
//! validation failure.

use crate::expr::{Arg, Block, Expr, ExprId, Literal, Place, PlaceRoot, Projection, Stmt, UnaryOp};
use crate::module::{Annotation, ConstValue, Function, FunctionKind, Module, ShaderKind, VarRole};
use crate::types::{Scalar, Type};
use std::fmt::Write;

/// The text form of a module.
pub fn dump(m: &Module) -> String {
    let mut out = String::new();
    for (i, s) in m.structs.iter().enumerate() {
        let _ = writeln!(out, "struct #{i} {} {{", s.name);
        for f in &s.fields {
            let _ = writeln!(out, "  {} {};", m.type_name(&f.ty), f.name);
        }
        out.push_str("}\n\n");
    }
    for (i, e) in m.enums.iter().enumerate() {
        let vs: Vec<String> = e
            .variants
            .iter()
            .map(|(n, v)| format!("{n} = {v}"))
            .collect();
        let _ = writeln!(out, "enum #{i} {} {{ {} }}\n", e.name, vs.join(", "));
    }
    for (i, g) in m.globals.iter().enumerate() {
        let _ = writeln!(
            out,
            "const #{i} {} {} = {}#{}()\n",
            m.type_name(&g.ty),
            g.name,
            fn_name(m, g.init.0),
            g.init.0
        );
    }
    for (i, s) in m.shaders.iter().enumerate() {
        let kind = match s.kind {
            ShaderKind::Shader => "shader",
            ShaderKind::Bsdf => "bsdf",
            ShaderKind::Technique => "technique",
            ShaderKind::Brdf => "brdf",
        };
        let base = s
            .base
            .and_then(|b| m.shaders.get(b.index()))
            .map_or(String::new(), |b| format!(" : {}", b.name));
        let _ = writeln!(
            out,
            "{kind} #{i} {}{base}{} {{",
            s.name,
            annotations(m, &s.annotations)
        );
        for o in &s.brdf_outputs {
            let _ = writeln!(
                out,
                "  output Brdf {}{};",
                o.name,
                annotations(m, &o.annotations)
            );
        }
        for (vi, v) in s.vars.iter().enumerate() {
            let role = match v.role {
                VarRole::Input => "input",
                VarRole::Output => "output",
                VarRole::Member => "member",
            };
            let _ = write!(out, "  {role} #{vi} {} {}", m.type_name(&v.ty), v.name);
            if let Some(d) = v.default {
                let _ = write!(out, " = {}#{}()", fn_name(m, d.0), d.0);
            }
            if let Some(c) = &v.default_value {
                let _ = write!(out, " /* {} */", const_value(m, c));
            }
            let _ = writeln!(out, "{};", annotations(m, &v.annotations));
        }
        let ms: Vec<String> = s
            .methods
            .iter()
            .map(|f| format!("{}#{}", fn_name(m, f.0), f.0))
            .collect();
        let _ = writeln!(out, "  methods: {}\n}}\n", ms.join(", "));
    }
    for (i, f) in m.functions.iter().enumerate() {
        Dumper {
            m,
            f,
            out: &mut out,
        }
        .function(i);
    }
    out
}

fn fn_name(m: &Module, id: u32) -> &str {
    m.functions
        .get(id as usize)
        .map_or("?", |f| f.name.as_str())
}

fn annotations(m: &Module, anns: &[Annotation]) -> String {
    if anns.is_empty() {
        return String::new();
    }
    let list: Vec<String> = anns
        .iter()
        .map(|a| {
            let args: Vec<String> = a.args.iter().map(|c| const_value(m, c)).collect();
            format!("{}({})", a.name, args.join(", "))
        })
        .collect();
    format!(" {{ {} }}", list.join("; "))
}

fn const_value(m: &Module, c: &ConstValue) -> String {
    match c {
        ConstValue::Bool(b) => b.to_string(),
        ConstValue::Int(i) => i.to_string(),
        ConstValue::Float(x) => format!("{x:?}"),
        ConstValue::Double(x) => format!("{x:?}d"),
        ConstValue::String(s) => format!("{s:?}"),
        ConstValue::Composite(t, items) => {
            let v: Vec<String> = items.iter().map(|c| const_value(m, c)).collect();
            format!("{}{{{}}}", m.type_name(t), v.join(", "))
        }
    }
}

struct Dumper<'a> {
    m: &'a Module,
    f: &'a Function,
    out: &'a mut String,
}

impl Dumper<'_> {
    fn function(&mut self, i: usize) {
        let (m, f) = (self.m, self.f);
        let kind = match f.kind {
            FunctionKind::Global => "global".to_string(),
            FunctionKind::Method(s) => {
                format!(
                    "method of {}",
                    m.shaders.get(s.index()).map_or("?", |s| s.name.as_str())
                )
            }
            FunctionKind::Init => "init".to_string(),
        };
        let params: Vec<String> = f
            .params
            .iter()
            .map(|p| {
                format!(
                    "{} {} {}",
                    p.mode.name(),
                    m.type_name(&p.ty),
                    self.local(p.local.0)
                )
            })
            .collect();
        let _ = writeln!(
            self.out,
            "fn #{i} ({kind}) {} {}({}) {{",
            m.type_name(&f.ret),
            f.name,
            params.join(", ")
        );
        if !f.locals.is_empty() {
            let ls: Vec<String> = f
                .locals
                .iter()
                .enumerate()
                .map(|(li, l)| format!("{}#{li}: {}", l.name, m.type_name(&l.ty)))
                .collect();
            let _ = writeln!(self.out, "  // locals: {}", ls.join(", "));
        }
        self.block(&f.body, 1);
        self.out.push_str("}\n\n");
    }

    fn local(&self, l: u32) -> String {
        format!(
            "{}#{l}",
            self.f
                .locals
                .get(l as usize)
                .map_or("?", |l| l.name.as_str())
        )
    }

    fn indent(&mut self, depth: usize) {
        for _ in 0..depth {
            self.out.push_str("  ");
        }
    }

    fn block(&mut self, b: &Block, depth: usize) {
        for s in b {
            self.stmt(s, depth);
        }
    }

    fn braced(&mut self, b: &Block, depth: usize) {
        self.out.push_str("{\n");
        self.block(b, depth + 1);
        self.indent(depth);
        self.out.push('}');
    }

    fn stmt(&mut self, s: &Stmt, depth: usize) {
        stacker::maybe_grow(64 * 1024, 1024 * 1024, || self.stmt_inner(s, depth));
    }

    fn stmt_inner(&mut self, s: &Stmt, depth: usize) {
        self.indent(depth);
        match s {
            Stmt::Expr(e) => {
                let t = self.expr(*e);
                let _ = writeln!(self.out, "{t};");
            }
            Stmt::Init { local, value } => {
                let ty = self
                    .f
                    .locals
                    .get(local.index())
                    .map_or("?".into(), |l| self.m.type_name(&l.ty));
                let name = self.local(local.0);
                match value {
                    Some(v) => {
                        let t = self.expr(*v);
                        let _ = writeln!(self.out, "let {name}: {ty} = {t};");
                    }
                    None => {
                        let _ = writeln!(self.out, "let {name}: {ty};");
                    }
                }
            }
            Stmt::If { cond, then, else_ } => {
                let c = self.expr(*cond);
                let _ = write!(self.out, "if {c} ");
                self.braced(then, depth);
                if !else_.is_empty() {
                    self.out.push_str(" else ");
                    self.braced(else_, depth);
                }
                self.out.push('\n');
            }
            Stmt::Loop { body, continuing } => {
                self.out.push_str("loop ");
                self.braced(body, depth);
                if !continuing.is_empty() {
                    self.out.push_str(" continuing ");
                    self.braced(continuing, depth);
                }
                self.out.push('\n');
            }
            Stmt::Switch { selector, cases } => {
                let sel = self.expr(*selector);
                let _ = writeln!(self.out, "switch {sel} {{");
                for c in cases {
                    self.indent(depth + 1);
                    let mut labels: Vec<String> =
                        c.values.iter().map(|v| format!("case {v}:")).collect();
                    if c.default {
                        labels.push("default:".into());
                    }
                    let _ = write!(self.out, "{} ", labels.join(" "));
                    self.braced(&c.body, depth + 1);
                    self.out.push('\n');
                }
                self.indent(depth);
                self.out.push_str("}\n");
            }
            Stmt::Break => self.out.push_str("break;\n"),
            Stmt::Continue => self.out.push_str("continue;\n"),
            Stmt::Return(None) => self.out.push_str("return;\n"),
            Stmt::Return(Some(e)) => {
                let t = self.expr(*e);
                let _ = writeln!(self.out, "return {t};");
            }
            Stmt::Block(b) => {
                self.braced(b, depth);
                self.out.push('\n');
            }
        }
    }

    fn place(&self, p: &Place) -> String {
        let (mut s, mut ty) = match p.root {
            PlaceRoot::Local(l) => (
                self.local(l.0),
                self.f.locals.get(l.index()).map(|l| l.ty.clone()),
            ),
            PlaceRoot::ShaderVar(v) => {
                let var = match self.f.kind {
                    FunctionKind::Method(sh) => self
                        .m
                        .shaders
                        .get(sh.index())
                        .and_then(|s| s.vars.get(v.index())),
                    _ => None,
                };
                let name = var.map_or(format!("?{}", v.0), |v| v.name.clone());
                (format!("self.{name}"), var.map(|v| v.ty.clone()))
            }
        };
        for proj in &p.path {
            match proj {
                Projection::Field(k) => {
                    let field = match &ty {
                        Some(Type::Struct(id)) => self
                            .m
                            .structs
                            .get(id.index())
                            .and_then(|st| st.fields.get(*k as usize)),
                        _ => None,
                    };
                    let _ = write!(
                        s,
                        ".{}",
                        field.map_or(format!("field{k}"), |f| f.name.clone())
                    );
                    ty = field.map(|f| f.ty.clone());
                }
                Projection::Index(e) => {
                    let _ = write!(s, "[{}]", self.expr(*e));
                    ty = match ty {
                        Some(Type::Array(e, _)) => Some(*e),
                        Some(Type::Matrix(sc, _, c)) => Some(Type::Vector(sc, c)),
                        _ => None,
                    };
                }
                Projection::Swizzle(l) => {
                    let _ = write!(s, ".{}", lanes(l));
                    ty = None;
                }
            }
        }
        s
    }

    fn args(&self, args: &[Arg]) -> String {
        let v: Vec<String> = args
            .iter()
            .map(|a| match a {
                Arg::Value(e) => self.expr(*e),
                Arg::Place(p) => format!("&{}", self.place(p)),
            })
            .collect();
        v.join(", ")
    }

    /// One expression as text. A chain of operators nests as deep as it is long: grow the stack on
    /// demand.
    fn expr(&self, id: ExprId) -> String {
        stacker::maybe_grow(64 * 1024, 1024 * 1024, || self.expr_inner(id))
    }

    fn expr_inner(&self, id: ExprId) -> String {
        let Some(node) = self.f.exprs.get(id.index()) else {
            return format!("?e{}", id.0);
        };
        let m = self.m;
        let ty = &node.ty;
        match &node.kind {
            Expr::Literal(l) => match l {
                Literal::Bool(b) => b.to_string(),
                Literal::Int(i) if *ty == Type::INT => i.to_string(),
                Literal::Int(i) => format!("({i} as {})", m.type_name(ty)),
                Literal::Float(x) if *ty == Type::Scalar(Scalar::Half) => format!("{x:?}h"),
                Literal::Float(x) => format!("{x:?}"),
                Literal::Double(x) => format!("{x:?}d"),
                Literal::String(s) => format!("{s:?}"),
            },
            Expr::Load(p) => self.place(p),
            Expr::State(s) => format!("state::{}", s.name()),
            Expr::Unary { op, arg } => {
                let o = match op {
                    UnaryOp::Neg => "-",
                    UnaryOp::Not => "!",
                    UnaryOp::BitNot => "~",
                };
                format!("({o}{})", self.expr(*arg))
            }
            Expr::Binary {
                op: crate::BinaryOp::MatMul,
                lhs,
                rhs,
            } => {
                format!("matmul({}, {})", self.expr(*lhs), self.expr(*rhs))
            }
            Expr::Binary { op, lhs, rhs } => {
                format!("({} {} {})", self.expr(*lhs), op.symbol(), self.expr(*rhs))
            }
            Expr::Select { cond, then, else_ } => {
                format!(
                    "({} ? {} : {})",
                    self.expr(*cond),
                    self.expr(*then),
                    self.expr(*else_)
                )
            }
            Expr::SelectLanes { cond, then, else_ } => {
                format!(
                    "select_lanes({}, {}, {})",
                    self.expr(*cond),
                    self.expr(*then),
                    self.expr(*else_)
                )
            }
            Expr::Convert { arg } => format!("convert<{}>({})", m.type_name(ty), self.expr(*arg)),
            Expr::Construct { args } => {
                let v: Vec<String> = args.iter().map(|a| self.expr(*a)).collect();
                format!("{}{{{}}}", m.type_name(ty), v.join(", "))
            }
            Expr::Swizzle { base, lanes: l } => format!("{}.{}", self.expr(*base), lanes(l)),
            Expr::Field { base, field } => {
                let name = self
                    .f
                    .exprs
                    .get(base.index())
                    .and_then(|b| match &b.ty {
                        Type::Struct(s) => m.structs.get(s.index()),
                        _ => None,
                    })
                    .and_then(|s| s.fields.get(*field as usize))
                    .map_or(format!("field{field}"), |f| f.name.clone());
                format!("{}.{name}", self.expr(*base))
            }
            Expr::ArrayLength { array } => format!("{}.count", self.expr(*array)),
            Expr::Index { base, index } => format!("{}[{}]", self.expr(*base), self.expr(*index)),
            Expr::Call { func, args } => {
                format!("{}#{}({})", fn_name(m, func.0), func.0, self.args(args))
            }
            Expr::Builtin { func, args } => format!("{}({})", func.name(), self.args(args)),
            Expr::Derivative {
                axis,
                arg,
                single_point,
            } => {
                let n = match axis {
                    crate::Axis::X => "ddx",
                    crate::Axis::Y => "ddy",
                };
                let form = single_point.map_or("none".to_owned(), |d| self.expr(d));
                format!("{n}({}; single_point: {form})", self.expr(*arg))
            }
            Expr::StateDifferential { var, axis } => {
                let n = match axis {
                    crate::Axis::X => "dx",
                    crate::Axis::Y => "dy",
                };
                format!("{n}(state::{})", var.name())
            }
            Expr::Assign { place, op, value } => {
                let o = op.map_or("", |o| o.symbol());
                format!("({} {o}= {})", self.place(place), self.expr(*value))
            }
            Expr::IncDec {
                place,
                increment,
                prefix,
            } => {
                let o = if *increment { "++" } else { "--" };
                if *prefix {
                    format!("({o}{})", self.place(place))
                } else {
                    format!("({}{o})", self.place(place))
                }
            }
        }
    }
}

fn lanes(l: &[u8]) -> String {
    l.iter()
        .map(|&i| ['x', 'y', 'z', 'w'].get(i as usize).copied().unwrap_or('?'))
        .collect()
}
