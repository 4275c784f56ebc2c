//! Module validation: the invariant guard between sema and the engines.
//!
//! Sema reports user errors with good spans; this pass re-checks the IR it produced so that a
//! consumer of a validated module can index and unwrap without panicking: every id is in range,
//! types are well formed and bounded in size, each node's operand types agree with its own type,
//! builtin calls match one overload of the table, places are well formed, control flow is
//! structured and there is no recursion (callees come before callers).

use crate::builtins::Builtin;
use crate::expr::{
    Arg, BinaryOp, Block, Expr, ExprId, Literal, Place, PlaceRoot, Projection, Stmt, UnaryOp,
};
use crate::ids::{FunctionId, ShaderId};
use crate::module::{ConstValue, Function, FunctionKind, Module, ParamMode, VarRole};
use crate::types::{Scalar, Type};
use std::collections::HashSet;

pub use metasl_limits::MAX_VALUE_SLOTS;

/// Why a module is invalid: where, and what is wrong.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("invalid IR in {location}: {message}")]
pub struct ValidationError {
    /// The item (and node) at fault, e.g. "function `f` (#3), expr 7".
    pub location: String,
    /// What is wrong.
    pub message: String,
}

type Res<T = ()> = Result<T, String>;

/// Checks every invariant of `docs/ir-design.md`.
pub fn validate(m: &Module) -> Result<(), ValidationError> {
    let at = |location: String| move |message: String| ValidationError { location, message };
    // Struct references are checked for all structs first: sizing a type walks its structs,
    // which must terminate.
    for (i, s) in m.structs.iter().enumerate() {
        for field in &s.fields {
            if !struct_refs_below(&field.ty, i as u32) {
                return Err(at(format!("struct `{}` (#{i})", s.name))(format!(
                    "field `{}` uses a struct not declared before it",
                    field.name
                )));
            }
        }
    }
    for (i, s) in m.structs.iter().enumerate() {
        let loc = || format!("struct `{}` (#{i})", s.name);
        let mut names = HashSet::new();
        for field in &s.fields {
            check_type(m, &field.ty, false, false).map_err(|e| at(loc())(e))?;
            if !names.insert(&field.name) {
                return Err(at(loc())(format!("duplicate field `{}`", field.name)));
            }
        }
    }
    for (i, g) in m.globals.iter().enumerate() {
        // Locations are named only in an error's message: most modules are valid.
        let loc = || format!("global `{}` (#{i})", g.name);
        check_type(m, &g.ty, false, false).map_err(|e| at(loc())(e))?;
        check_init(m, g.init, &g.ty).map_err(|e| at(loc())(e))?;
    }
    for (si, sh) in m.shaders.iter().enumerate() {
        let loc = || format!("shader `{}` (#{si})", sh.name);
        for var in &sh.vars {
            let vloc = || format!("{}, variable `{}`", loc(), var.name);
            // An unsized input array (dialect section 11) takes its elements at instantiation; its
            // default, if any, is a sized array of the same element type.
            let unsized_input = var.role == VarRole::Input && var.ty.is_unsized_array();
            check_type(m, &var.ty, unsized_input, false).map_err(|e| at(vloc())(e))?;
            let default_ty = match (&var.ty, var.default) {
                (Type::Array(elem, None), Some(init)) if unsized_input => {
                    match m.functions.get(init.index()).map(|f| &f.ret) {
                        Some(Type::Array(e, Some(n))) if e == elem => {
                            Type::array((**elem).clone(), Some(*n))
                        }
                        _ => var.ty.clone(),
                    }
                }
                _ => var.ty.clone(),
            };
            if let Some(init) = var.default {
                check_default(m, ShaderId(si as u32), init, &default_ty)
                    .map_err(|e| at(vloc())(e))?;
            }
            if let Some(cv) = &var.default_value
                && !const_matches(m, &default_ty, cv)
            {
                return Err(at(vloc())(format!(
                    "default value does not have type {}",
                    m.type_name(&var.ty)
                )));
            }
        }
        if let Some(b) = sh.base
            && b.index() >= si
        {
            return Err(at(loc())(format!(
                "base shader #{} is not declared before it",
                b.0
            )));
        }
        for &fid in &sh.methods {
            let f = m
                .functions
                .get(fid.index())
                .ok_or_else(|| at(loc())(format!("method id {} out of range", fid.0)))?;
            if f.kind != FunctionKind::Method(ShaderId(si as u32)) {
                return Err(at(loc())(format!(
                    "listed method `{}` is not of kind Method(#{si})",
                    f.name
                )));
            }
        }
    }
    for (fi, f) in m.functions.iter().enumerate() {
        let loc = || format!("function `{}` (#{fi})", f.name);
        FnCheck {
            m,
            f,
            fi: FunctionId(fi as u32),
        }
        .run()
        .map_err(|(node, message)| ValidationError {
            location: match node {
                Some(e) => format!("{}, expr {}", loc(), e.0),
                None => loc(),
            },
            message,
        })?;
    }
    Ok(())
}

fn check_init(m: &Module, init: FunctionId, ty: &Type) -> Res {
    let f = m
        .functions
        .get(init.index())
        .ok_or_else(|| format!("init function id {} out of range", init.0))?;
    if f.kind != FunctionKind::Init || !f.params.is_empty() || f.ret != *ty {
        return Err(format!(
            "init function `{}` must be of kind Init, without parameters, returning {}",
            f.name,
            m.type_name(ty)
        ));
    }
    Ok(())
}

/// A shader variable's default: an `Init` function, or (a default that reads the shader's earlier
/// inputs) a method of the same shader without parameters, returning `ty`.
fn check_default(m: &Module, shader: ShaderId, init: FunctionId, ty: &Type) -> Res {
    match m.functions.get(init.index()) {
        Some(f) if f.kind == FunctionKind::Method(shader) => {
            if !f.params.is_empty() || f.ret != *ty {
                return Err(format!(
                    "default method `{}` must be without parameters, returning {}",
                    f.name,
                    m.type_name(ty)
                ));
            }
            Ok(())
        }
        _ => check_init(m, init, ty),
    }
}

/// Whether every struct `ty` mentions has an id below `limit` (no self-containing structs).
fn struct_refs_below(ty: &Type, limit: u32) -> bool {
    match ty {
        Type::Struct(id) => id.0 < limit,
        Type::Array(e, _) => struct_refs_below(e, limit),
        _ => true,
    }
}

/// Scalar slots a value of `ty` occupies (saturating); the unit of [`MAX_VALUE_SLOTS`].
pub fn slot_count(m: &Module, ty: &Type) -> u64 {
    match ty {
        Type::Array(e, n) => slot_count(m, e).saturating_mul(u64::from(n.unwrap_or(1))),
        Type::Struct(id) => m.structs.get(id.index()).map_or(1, |s| {
            s.fields
                .iter()
                .fold(1u64, |acc, f| acc.saturating_add(slot_count(m, &f.ty)))
        }),
        other => u64::from(other.component_count().unwrap_or(1)),
    }
}

/// Well-formedness of a type: sizes in range, ids in range, unsized arrays and void only where allowed.
fn check_type(m: &Module, ty: &Type, allow_unsized: bool, allow_void: bool) -> Res {
    match ty {
        Type::Void if !allow_void => return Err("`void` is not a value type".into()),
        Type::Vector(_, n) if !(2..=4).contains(n) => {
            return Err(format!("vector size {n} out of range"));
        }
        Type::Matrix(s, r, c)
            if (!s.is_float() || !(2..=4).contains(r) || !(2..=4).contains(c)) =>
        {
            return Err(format!("malformed matrix type {ty}"));
        }
        Type::Struct(id) if id.index() >= m.structs.len() => {
            return Err(format!("struct id {} out of range", id.0));
        }
        Type::Enum(id) if id.index() >= m.enums.len() => {
            return Err(format!("enum id {} out of range", id.0));
        }
        Type::Array(e, n) => {
            if n.is_none() && !allow_unsized {
                return Err("unsized array outside a function parameter".into());
            }
            if *n == Some(0) {
                return Err("zero-length array".into());
            }
            check_type(m, e, false, false)?;
        }
        _ => {}
    }
    if slot_count(m, ty) > MAX_VALUE_SLOTS {
        return Err(format!("type {} is too large", m.type_name(ty)));
    }
    Ok(())
}

/// Whether a constant fits a type.
fn const_matches(m: &Module, ty: &Type, cv: &ConstValue) -> bool {
    match cv {
        ConstValue::Bool(_) => *ty == Type::BOOL,
        ConstValue::Int(_) => matches!(
            ty,
            Type::Scalar(Scalar::Int) | Type::Enum(_) | Type::BsdfComponents
        ),
        ConstValue::Float(_) => matches!(ty, Type::Scalar(Scalar::Float | Scalar::Half)),
        ConstValue::Double(_) => *ty == Type::DOUBLE,
        ConstValue::String(_) => matches!(ty, Type::String | Type::Texture(_)),
        ConstValue::Composite(t, items) => {
            if t != ty {
                return false;
            }
            match ty {
                Type::Struct(id) => m.structs.get(id.index()).is_some_and(|s| {
                    s.fields.len() == items.len()
                        && s.fields
                            .iter()
                            .zip(items)
                            .all(|(f, c)| const_matches(m, &f.ty, c))
                }),
                Type::Array(e, Some(n)) => {
                    items.len() == *n as usize && items.iter().all(|c| const_matches(m, e, c))
                }
                _ => match (ty.scalar(), ty.component_count()) {
                    (Some(s), Some(n)) => {
                        items.len() == n as usize
                            && items.iter().all(|c| const_matches(m, &Type::Scalar(s), c))
                    }
                    _ => false,
                },
            }
        }
    }
}

/// Whether `Expr::Convert` may turn `from` into `to`.
pub fn convertible(from: &Type, to: &Type) -> bool {
    if from == to {
        return true;
    }
    let lane = |t: &Type| t.scalar().is_some();
    match (from, to) {
        (Type::Enum(_) | Type::BsdfComponents, Type::Scalar(_)) => true,
        (Type::Scalar(Scalar::Int), Type::Enum(_) | Type::BsdfComponents) => true,
        (Type::Array(a, _), Type::Array(b, None)) => a == b,
        (Type::String, Type::Texture(_)) => true,
        (_, Type::Spectrum) => from.is_scalar() || from.is_color(),
        (Type::Spectrum, _) => to.is_color(),
        (Type::Matrix(_, r1, c1), Type::Matrix(_, r2, c2)) => r1 == r2 && c1 == c2,
        (Type::Matrix(..), _) => false,
        (_, Type::Matrix(..)) => from.is_scalar(),
        _ if lane(from) && lane(to) => {
            from.is_scalar() || from.component_count() == to.component_count()
        }
        _ => false,
    }
}

/// The result type of `lhs op rhs`, if the operand types are valid for it.
pub fn binary_result(op: BinaryOp, l: &Type, r: &Type) -> Option<Type> {
    use BinaryOp::*;
    let non_matrix = |t: &Type| !matches!(t, Type::Matrix(..));
    match op {
        Add | Sub | Mul | Div | Rem => {
            if l == r && l.is_numeric() && (op != Rem || non_matrix(l)) {
                return Some(l.clone());
            }
            match (op, l, r) {
                (Mul | Div, Type::Matrix(s, ..), Type::Scalar(t)) if s == t => Some(l.clone()),
                (Mul, Type::Scalar(t), Type::Matrix(s, ..)) if s == t => Some(r.clone()),
                _ => None,
            }
        }
        Eq | Ne if l == r => match l {
            Type::Spectrum
            | Type::Matrix(..)
            | Type::Enum(_)
            | Type::BsdfComponents
            | Type::String => Some(Type::BOOL),
            _ => l.bool_counterpart(),
        },
        Lt | Le | Gt | Ge if l == r => match l {
            Type::Enum(_) => Some(Type::BOOL),
            _ if l.is_numeric() => l.bool_counterpart(),
            _ => None,
        },
        And | Or | Xor if l == r && l.is_bool_based() => Some(l.clone()),
        BitAnd | BitOr | BitXor
            if l == r && (*l == Type::BsdfComponents || (l.is_int_based() && non_matrix(l))) =>
        {
            Some(l.clone())
        }
        Shl | Shr if l == r && l.is_int_based() => Some(l.clone()),
        MatMul => match (l, r) {
            (Type::Matrix(s, rows, c), Type::Vector(t, n)) if s == t && c == n => {
                Some(Type::Vector(*s, *rows))
            }
            (Type::Vector(t, n), Type::Matrix(s, rows, c)) if s == t && rows == n => {
                Some(Type::Vector(*s, *c))
            }
            (Type::Matrix(s, rows, k), Type::Matrix(t, k2, c)) if s == t && k == k2 => {
                Some(Type::Matrix(*s, *rows, *c))
            }
            _ => None,
        },
        _ => None,
    }
}

/// The type of lane `i` access (`Index`) on `base`.
fn index_result(base: &Type) -> Option<Type> {
    match base {
        Type::Array(e, _) => Some((**e).clone()),
        Type::Vector(s, _) => Some(Type::Scalar(*s)),
        Type::Color | Type::Color3 => Some(Type::FLOAT),
        Type::Matrix(s, _, c) => Some(Type::Vector(*s, *c)),
        _ => None,
    }
}

/// The type of an `n`-lane swizzle of `base` (lane kind `s`): three or four lanes of a color are a
/// `Color3` / `Color`, everything else a scalar or vector.
pub fn swizzle_type(base: &Type, s: Scalar, n: usize) -> Type {
    match (base.is_color(), n) {
        (true, 3) => Type::Color3,
        (true, 4) => Type::Color,
        _ => Type::vector(s, n as u8),
    }
}

/// Lane count and kind of a swizzle base (scalars swizzle as one lane).
fn swizzle_base(base: &Type) -> Option<(u32, Scalar)> {
    match base {
        Type::Scalar(_) | Type::Vector(..) | Type::Color | Type::Color3 => {
            Some((base.component_count()?, base.scalar()?))
        }
        _ => None,
    }
}

fn check_lanes(lanes: &[u8], count: u32, written: bool) -> Res {
    if lanes.is_empty() || lanes.len() > 4 {
        return Err(format!("swizzle of {} lanes", lanes.len()));
    }
    if let Some(l) = lanes.iter().find(|&&l| u32::from(l) >= count) {
        return Err(format!("swizzle lane {l} out of range for {count} lanes"));
    }
    if written && lanes.iter().collect::<HashSet<_>>().len() != lanes.len() {
        return Err("written swizzle repeats a lane".into());
    }
    Ok(())
}

struct FnCheck<'a> {
    m: &'a Module,
    f: &'a Function,
    fi: FunctionId,
}

type FnRes<T = ()> = Result<T, (Option<ExprId>, String)>;

#[derive(Clone, Copy)]
struct Flow {
    in_loop: bool,
    breakable: bool,
}

impl<'a> FnCheck<'a> {
    fn run(&self) -> FnRes {
        let (m, f) = (self.m, self.f);
        let whole = |e: String| (None, e);
        match f.kind {
            FunctionKind::Method(s) => {
                let sh = m
                    .shaders
                    .get(s.index())
                    .ok_or_else(|| whole(format!("shader id {} out of range", s.0)))?;
                if !sh.methods.contains(&self.fi)
                    && !sh.vars.iter().any(|v| v.default == Some(self.fi))
                {
                    return Err(whole(format!(
                        "not listed among the methods of shader `{}`",
                        sh.name
                    )));
                }
            }
            FunctionKind::Init if f.ret == Type::Void => {
                return Err(whole("init function returns void".into()));
            }
            _ => {}
        }
        check_type(m, &f.ret, false, true).map_err(whole)?;
        let mut param_locals = HashSet::new();
        for p in &f.params {
            let local = f
                .locals
                .get(p.local.index())
                .ok_or_else(|| whole(format!("parameter `{}`: local out of range", p.name)))?;
            check_type(m, &p.ty, p.mode == ParamMode::In, false).map_err(whole)?;
            if local.ty != p.ty {
                return Err(whole(format!(
                    "parameter `{}` and its local differ in type",
                    p.name
                )));
            }
            if !param_locals.insert(p.local) {
                return Err(whole(format!("parameter `{}` shares its local", p.name)));
            }
        }
        for (li, l) in f.locals.iter().enumerate() {
            let is_param = param_locals.contains(&crate::ids::LocalId(li as u32));
            check_type(m, &l.ty, is_param, false)
                .map_err(|e| whole(format!("local `{}`: {e}", l.name)))?;
        }
        self.check_acyclic()?;
        for i in 0..f.exprs.len() {
            let id = ExprId(i as u32);
            self.check_expr(id).map_err(|e| (Some(id), e))?;
        }
        self.check_block(
            &f.body,
            Flow {
                in_loop: false,
                breakable: false,
            },
        )
    }

    fn ty(&self, e: ExprId) -> Res<&'a Type> {
        self.f
            .exprs
            .get(e.index())
            .map(|n| &n.ty)
            .ok_or_else(|| format!("expr id {} out of range", e.0))
    }

    /// Rejects operand cycles (which would make evaluation recurse forever).
    fn check_acyclic(&self) -> FnRes {
        let n = self.f.exprs.len();
        // What the front end builds: every operand made before its user. Such a graph has no cycle, and
        // checking it is one pass instead of a depth-first search.
        let topological = self
            .f
            .exprs
            .iter()
            .enumerate()
            .all(|(i, e)| e.kind.operands().iter().all(|op| op.index() < i));
        if topological {
            return Ok(());
        }
        // 0 = unvisited, 1 = on the stack, 2 = done.
        let mut state = vec![0u8; n];
        for start in 0..n {
            if state[start] != 0 {
                continue;
            }
            let mut stack: Vec<(usize, crate::expr::Operands, usize)> =
                vec![(start, self.f.exprs[start].kind.operands(), 0)];
            state[start] = 1;
            while let Some((node, ops, next)) = stack.last_mut() {
                if let Some(&op) = ops.get(*next) {
                    *next += 1;
                    let j = op.index();
                    if j >= n {
                        return Err((
                            Some(ExprId(*node as u32)),
                            format!("operand id {} out of range", op.0),
                        ));
                    }
                    match state[j] {
                        0 => {
                            state[j] = 1;
                            stack.push((j, self.f.exprs[j].kind.operands(), 0));
                        }
                        1 => {
                            return Err((Some(op), "expression is its own operand (cycle)".into()));
                        }
                        _ => {}
                    }
                } else {
                    state[*node] = 2;
                    stack.pop();
                }
            }
        }
        Ok(())
    }

    /// The type of a place; `written` places may not repeat swizzle lanes.
    fn place_type(&self, p: &Place, written: bool) -> Res<Type> {
        let mut ty = match p.root {
            PlaceRoot::Local(l) => self
                .f
                .locals
                .get(l.index())
                .ok_or_else(|| format!("local id {} out of range", l.0))?
                .ty
                .clone(),
            PlaceRoot::ShaderVar(v) => {
                let FunctionKind::Method(s) = self.f.kind else {
                    return Err("shader variable used outside a method".into());
                };
                self.m.shaders[s.index()]
                    .vars
                    .get(v.index())
                    .ok_or_else(|| format!("shader variable id {} out of range", v.0))?
                    .ty
                    .clone()
            }
        };
        if written && ty.is_unsized_array() {
            // Its elements are the caller's (a parameter) or the host's (an input): read-only.
            return Err("write into an unsized array".into());
        }
        for (i, proj) in p.path.iter().enumerate() {
            ty = match proj {
                Projection::Field(k) => self.field_type(&ty, *k)?,
                Projection::Index(e) => {
                    if *self.ty(*e)? != Type::INT {
                        return Err("index is not int".into());
                    }
                    index_result(&ty)
                        .ok_or_else(|| format!("cannot index {}", self.m.type_name(&ty)))?
                }
                Projection::Swizzle(lanes) => {
                    if i + 1 != p.path.len() {
                        return Err("swizzle is not the last projection of a place".into());
                    }
                    let (count, s) = swizzle_base(&ty)
                        .ok_or_else(|| format!("cannot swizzle {}", self.m.type_name(&ty)))?;
                    check_lanes(lanes, count, written)?;
                    swizzle_type(&ty, s, lanes.len())
                }
            };
        }
        Ok(ty)
    }

    fn field_type(&self, ty: &Type, k: u32) -> Res<Type> {
        match ty {
            Type::Struct(id) => self.m.structs[id.index()]
                .fields
                .get(k as usize)
                .map(|f| f.ty.clone())
                .ok_or_else(|| format!("field {k} out of range")),
            _ => Err(format!("field access on {}", self.m.type_name(ty))),
        }
    }

    fn callee(&self, func: FunctionId) -> Res<&'a Function> {
        if func.0 >= self.fi.0 {
            return Err(format!(
                "call of function #{} which does not come before its caller",
                func.0
            ));
        }
        let callee = &self.m.functions[func.index()];
        if let FunctionKind::Method(s) = callee.kind
            && self.f.kind != FunctionKind::Method(s)
        {
            return Err(format!(
                "method `{}` called from outside its shader",
                callee.name
            ));
        }
        Ok(callee)
    }

    fn check_expr(&self, id: ExprId) -> Res {
        let node = &self.f.exprs[id.index()];
        let ty = &node.ty;
        check_type(self.m, ty, true, true)?;
        // The description is built only on failure: validation runs on every compile.
        let want_with = |ok: bool, what: &dyn Fn() -> String| {
            if ok {
                Ok(())
            } else {
                Err(format!(
                    "{}: node type {} is inconsistent",
                    what(),
                    self.m.type_name(ty)
                ))
            }
        };
        let want = |ok: bool, what: &str| want_with(ok, &|| what.to_owned());
        if *ty == Type::Void && !matches!(node.kind, Expr::Call { .. } | Expr::Builtin { .. }) {
            return Err("only calls may be void".into());
        }
        match &node.kind {
            Expr::Literal(lit) => want(
                match lit {
                    Literal::Bool(_) => *ty == Type::BOOL,
                    Literal::Int(_) => matches!(
                        ty,
                        Type::Scalar(Scalar::Int) | Type::Enum(_) | Type::BsdfComponents
                    ),
                    Literal::Float(_) => matches!(ty, Type::Scalar(Scalar::Float | Scalar::Half)),
                    Literal::Double(_) => *ty == Type::DOUBLE,
                    Literal::String(_) => *ty == Type::String,
                },
                "literal",
            ),
            Expr::Load(p) => want(self.place_type(p, false)? == *ty, "load"),
            Expr::State(sv) => want(sv.ty() == *ty, "state variable"),
            Expr::Unary { op, arg } => {
                let a = self.ty(*arg)?;
                let ok = a == ty
                    && match op {
                        UnaryOp::Neg => a.is_numeric(),
                        UnaryOp::Not => a.is_bool_based() && !matches!(a, Type::Matrix(..)),
                        UnaryOp::BitNot => {
                            *a == Type::BsdfComponents
                                || (a.is_int_based() && !matches!(a, Type::Matrix(..)))
                        }
                    };
                want_with(ok, &|| format!("unary {op:?} on {}", self.m.type_name(a)))
            }
            Expr::Binary { op, lhs, rhs } => {
                let (l, r) = (self.ty(*lhs)?, self.ty(*rhs)?);
                want_with(binary_result(*op, l, r).as_ref() == Some(ty), &|| {
                    format!(
                        "`{}` on {} and {}",
                        op.symbol(),
                        self.m.type_name(l),
                        self.m.type_name(r)
                    )
                })
            }
            Expr::Select { cond, then, else_ } => {
                if *self.ty(*cond)? != Type::BOOL {
                    return Err("select condition is not bool".into());
                }
                want(self.ty(*then)? == ty && self.ty(*else_)? == ty, "select")
            }
            Expr::SelectLanes { cond, then, else_ } => {
                let c = self.ty(*cond)?;
                let lanes_ok = matches!(ty, Type::Vector(..) | Type::Color | Type::Color3)
                    && matches!(c, Type::Vector(Scalar::Bool, n) if Some(u32::from(*n)) == ty.component_count());
                if !lanes_ok {
                    return Err(format!(
                        "component-wise select of {} by {}",
                        self.m.type_name(ty),
                        self.m.type_name(c)
                    ));
                }
                want(
                    self.ty(*then)? == ty && self.ty(*else_)? == ty,
                    "component-wise select",
                )
            }
            Expr::Convert { arg } => {
                let a = self.ty(*arg)?;
                want_with(convertible(a, ty), &|| {
                    format!("conversion from {}", self.m.type_name(a))
                })
            }
            Expr::Construct { args } => self.check_construct(ty, args),
            Expr::Swizzle { base, lanes } => {
                let b = self.ty(*base)?;
                let (count, s) = swizzle_base(b)
                    .ok_or_else(|| format!("cannot swizzle {}", self.m.type_name(b)))?;
                check_lanes(lanes, count, false)?;
                want(*ty == swizzle_type(b, s, lanes.len()), "swizzle")
            }
            Expr::Field { base, field } => {
                want(self.field_type(self.ty(*base)?, *field)? == *ty, "field")
            }
            Expr::ArrayLength { array } => {
                let a = self.ty(*array)?;
                if !matches!(a, Type::Array(..)) {
                    return Err(format!("length of {}", self.m.type_name(a)));
                }
                want(*ty == Type::INT, "array length")
            }
            Expr::Index { base, index } => {
                if *self.ty(*index)? != Type::INT {
                    return Err("index is not int".into());
                }
                let b = self.ty(*base)?;
                want_with(index_result(b).as_ref() == Some(ty), &|| {
                    format!("index of {}", self.m.type_name(b))
                })
            }
            Expr::Call { func, args } => {
                let callee = self.callee(*func)?;
                if args.len() != callee.params.len() {
                    return Err(format!(
                        "call of `{}` with {} arguments, expected {}",
                        callee.name,
                        args.len(),
                        callee.params.len()
                    ));
                }
                for (i, (a, p)) in args.iter().zip(&callee.params).enumerate() {
                    let ok = match (a, p.mode) {
                        (Arg::Value(e), ParamMode::In) => p.ty.accepts(self.ty(*e)?),
                        (Arg::Place(pl), ParamMode::Out | ParamMode::InOut) => {
                            self.place_type(pl, true)? == p.ty
                        }
                        _ => false,
                    };
                    if !ok {
                        return Err(format!(
                            "argument {i} of `{}` does not match its {} parameter",
                            callee.name,
                            p.mode.name()
                        ));
                    }
                }
                want(callee.ret == *ty, "call")
            }
            Expr::Builtin { func, args } => {
                if matches!(func, Builtin::Ddx | Builtin::Ddy) {
                    return Err("ddx/ddy must be Expr::Derivative".into());
                }
                let mut got = Vec::with_capacity(args.len());
                for a in args {
                    got.push(match a {
                        Arg::Value(e) => (self.ty(*e)?.clone(), true),
                        Arg::Place(p) => (self.place_type(p, true)?, false),
                    });
                }
                let sig = func.overloads().iter().find(|s| {
                    s.params.len() == got.len()
                        && s.params.iter().zip(&got).all(|((pt, pm), (at, by_value))| {
                            if *by_value {
                                *pm == ParamMode::In && pt.accepts(at)
                            } else {
                                *pm != ParamMode::In && pt == at
                            }
                        })
                });
                let sig = sig.ok_or_else(|| {
                    let list: Vec<String> = got
                        .iter()
                        .map(|(t, v)| {
                            format!("{}{}", if *v { "" } else { "&" }, self.m.type_name(t))
                        })
                        .collect();
                    format!(
                        "no overload of `{}` takes ({})",
                        func.name(),
                        list.join(", ")
                    )
                })?;
                want_with(sig.ret == *ty, &|| format!("builtin `{}`", func.name()))
            }
            Expr::Derivative {
                arg, single_point, ..
            } => {
                let a = self.ty(*arg)?;
                want(
                    a == ty && crate::builtins::set_s().contains(a),
                    "derivative",
                )?;
                match single_point {
                    Some(d) => want(self.ty(*d)? == ty, "single-point form of a derivative"),
                    None => Ok(()),
                }
            }
            Expr::StateDifferential { var, .. } => {
                let vt = var.ty();
                let float = match &vt {
                    Type::Array(e, _) => e.is_float_based(),
                    t => t.is_float_based(),
                };
                if !float {
                    return Err(format!(
                        "differential of `state::{}`, which is not floating-point",
                        var.name()
                    ));
                }
                want(vt == *ty, "state differential")
            }
            Expr::Assign { place, op, value } => {
                let p = self.place_type(place, true)?;
                let v = self.ty(*value)?;
                let ok = match op {
                    None => p == *v,
                    Some(BinaryOp::And | BinaryOp::Or | BinaryOp::Xor) => false,
                    Some(op) if op.is_comparison() => false,
                    Some(op) => binary_result(*op, &p, v).as_ref() == Some(&p),
                };
                if !ok {
                    return Err(format!(
                        "cannot assign {} to {}",
                        self.m.type_name(v),
                        self.m.type_name(&p)
                    ));
                }
                want(p == *ty, "assignment")
            }
            Expr::IncDec { place, .. } => {
                let p = self.place_type(place, true)?;
                if !p.is_numeric() || matches!(p, Type::Matrix(..)) {
                    return Err(format!("++/-- on {}", self.m.type_name(&p)));
                }
                want(p == *ty, "increment")
            }
        }
    }

    fn check_construct(&self, ty: &Type, args: &[ExprId]) -> Res {
        // Named only in a message: most constructs are valid.
        let name = || self.m.type_name(ty);
        match ty {
            Type::Struct(id) => {
                let fields = &self.m.structs[id.index()].fields;
                if fields.len() != args.len() {
                    return Err(format!("{} constructed from {} values", name(), args.len()));
                }
                for (f, a) in fields.iter().zip(args) {
                    if *self.ty(*a)? != f.ty {
                        return Err(format!(
                            "field `{}` of {} constructed from a different type",
                            f.name,
                            name()
                        ));
                    }
                }
                Ok(())
            }
            Type::Array(e, Some(n)) => {
                if args.len() != *n as usize {
                    return Err(format!("{} constructed from {} values", name(), args.len()));
                }
                for a in args {
                    if self.ty(*a)? != &**e {
                        return Err(format!("element of {} has a different type", name()));
                    }
                }
                Ok(())
            }
            _ => {
                let (Some(s), Some(count)) = (ty.scalar(), ty.component_count()) else {
                    return Err(format!("cannot construct {}", name()));
                };
                let mut total = 0u32;
                for a in args {
                    let at = self.ty(*a)?;
                    let piece = matches!(
                        at,
                        Type::Scalar(_) | Type::Vector(..) | Type::Color | Type::Color3
                    );
                    if !piece || at.scalar() != Some(s) {
                        return Err(format!(
                            "{} constructed from a {} piece",
                            name(),
                            self.m.type_name(at)
                        ));
                    }
                    total += at.component_count().unwrap_or(0);
                }
                let broadcast = args.len() == 1 && total == 1;
                if total != count && !broadcast {
                    return Err(format!(
                        "{} constructed from {total} lanes, needs {count}",
                        name()
                    ));
                }
                Ok(())
            }
        }
    }

    fn stmt_expr(&self, e: ExprId) -> FnRes<&'a Type> {
        self.ty(e).map_err(|m| (None, m))
    }

    fn check_block(&self, block: &Block, flow: Flow) -> FnRes {
        for stmt in block {
            self.check_stmt(stmt, flow)?;
        }
        Ok(())
    }

    /// Checks one statement. An `else if` chain nests `If`s as deep as it is long (chains are not
    /// nesting, `metasl_limits::MAX_NESTING`): grow the stack on demand.
    fn check_stmt(&self, stmt: &Stmt, flow: Flow) -> FnRes {
        stacker::maybe_grow(64 * 1024, 1024 * 1024, || self.check_stmt_inner(stmt, flow))
    }

    fn check_stmt_inner(&self, stmt: &Stmt, flow: Flow) -> FnRes {
        let f = self.f;
        let err = |e: Option<ExprId>, m: &str| Err((e, m.to_string()));
        match stmt {
            Stmt::Expr(e) => self.stmt_expr(*e).map(|_| ()),
            Stmt::Init { local, value } => {
                let l = f
                    .locals
                    .get(local.index())
                    .ok_or_else(|| (None, format!("declared local {} out of range", local.0)))?;
                if l.ty.is_unsized_array() {
                    return err(None, "declaration of an unsized array");
                }
                match value {
                    Some(v) if *self.stmt_expr(*v)? != l.ty => err(
                        Some(*v),
                        &format!("initialiser of `{}` has a different type", l.name),
                    ),
                    _ => Ok(()),
                }
            }
            Stmt::If { cond, then, else_ } => {
                if *self.stmt_expr(*cond)? != Type::BOOL {
                    return err(Some(*cond), "if condition is not bool");
                }
                self.check_block(then, flow)?;
                self.check_block(else_, flow)
            }
            Stmt::Loop { body, continuing } => {
                self.check_block(
                    body,
                    Flow {
                        in_loop: true,
                        breakable: true,
                    },
                )?;
                self.check_block(
                    continuing,
                    Flow {
                        in_loop: false,
                        breakable: false,
                    },
                )
            }
            Stmt::Switch { selector, cases } => {
                if !matches!(
                    self.stmt_expr(*selector)?,
                    Type::Scalar(Scalar::Int) | Type::Enum(_)
                ) {
                    return err(Some(*selector), "switch selector is not int or enum");
                }
                let mut seen = HashSet::new();
                let mut defaults = 0;
                for c in cases {
                    defaults += usize::from(c.default);
                    for v in &c.values {
                        if !seen.insert(*v) {
                            return err(Some(*selector), &format!("duplicate case {v}"));
                        }
                    }
                    self.check_block(
                        &c.body,
                        Flow {
                            breakable: true,
                            ..flow
                        },
                    )?;
                }
                if defaults > 1 {
                    err(Some(*selector), "several default labels")
                } else {
                    Ok(())
                }
            }
            Stmt::Break if !flow.breakable => err(None, "break outside a loop or switch"),
            Stmt::Continue if !flow.in_loop => err(None, "continue outside a loop body"),
            Stmt::Break | Stmt::Continue => Ok(()),
            Stmt::Return(None) if f.ret != Type::Void => {
                err(None, "return without a value in a non-void function")
            }
            Stmt::Return(None) => Ok(()),
            Stmt::Return(Some(e)) => {
                if *self.stmt_expr(*e)? != f.ret {
                    err(
                        Some(*e),
                        "returned value has a different type than the function",
                    )
                } else {
                    Ok(())
                }
            }
            Stmt::Block(b) => self.check_block(b, flow),
        }
    }
}

#[cfg(test)]
mod tests;
