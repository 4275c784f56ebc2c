//! Compile-time constants: array sizes, enum values, `case` labels and annotation arguments.
//!
//! A small folder over the syntax tree: literals, unary minus/plus/not, integer arithmetic, references
//! to enum values and global `const` ints, and constructor calls of constants (for annotations such as
//! `soft_range(float(0), float(100))`). Anything else is "not a constant".

use crate::types::builtin_type;
use metasl_ir::{ConstValue, Module, Scalar, Type};
use metasl_syntax::ast::{BinaryOp, Expr, ExprKind, UnaryOp};
use metasl_syntax::lexer::FloatSuffix;

/// Names the folder can see: enum values and global integer constants.
pub trait ConstEnv {
    /// The integer value of a name, if it is an enum value or an integer constant that folds.
    fn int_value(&self, name: &str) -> Option<i64>;
    /// The length of a sized global constant array (for `name.count`).
    fn array_len(&self, _name: &str) -> Option<i64> {
        None
    }
}

/// The value of an integer constant expression (computed in i64, then checked against i32 by the caller).
pub fn fold_int(e: &Expr, env: &dyn ConstEnv) -> Option<i64> {
    // A chain of operators is as deep as it is long: grow the stack on demand.
    stacker::maybe_grow(64 * 1024, 1024 * 1024, || fold_int_inner(e, env))
}

fn fold_int_inner(e: &Expr, env: &dyn ConstEnv) -> Option<i64> {
    match &e.kind {
        ExprKind::Int { value, .. } => Some(*value as i64),
        ExprKind::Name(id) => env.int_value(&id.name),
        ExprKind::Member(base, field) if field.name == "count" => match &base.kind {
            ExprKind::Name(id) => env.array_len(&id.name),
            _ => None,
        },
        ExprKind::Unary(UnaryOp::Neg, a) => fold_int(a, env).map(|v| -v),
        ExprKind::Unary(UnaryOp::Plus, a) => fold_int(a, env),
        ExprKind::Unary(UnaryOp::BitNot, a) => fold_int(a, env).map(|v| !v),
        ExprKind::Binary(op, a, b) => {
            let (a, b) = (fold_int(a, env)?, fold_int(b, env)?);
            match op {
                BinaryOp::Add => a.checked_add(b),
                BinaryOp::Sub => a.checked_sub(b),
                BinaryOp::Mul => a.checked_mul(b),
                BinaryOp::Div => a.checked_div(b),
                BinaryOp::Rem => a.checked_rem(b),
                BinaryOp::Shl if (0..32).contains(&b) => a.checked_shl(b as u32),
                BinaryOp::Shr if (0..32).contains(&b) => Some(a >> b),
                BinaryOp::BitAnd => Some(a & b),
                BinaryOp::BitOr => Some(a | b),
                BinaryOp::BitXor => Some(a ^ b),
                _ => None,
            }
        }
        ExprKind::Call(callee, args) if args.len() == 1 => match &callee.kind {
            ExprKind::Name(id) if id.name == "int" => fold_int(&args[0], env),
            _ => None,
        },
        _ => None,
    }
}

/// Folds an annotation argument or a default value to a constant.
pub fn fold_value(e: &Expr, env: &dyn ConstEnv) -> Option<ConstValue> {
    stacker::maybe_grow(64 * 1024, 1024 * 1024, || fold_value_inner(e, env))
}

fn fold_value_inner(e: &Expr, env: &dyn ConstEnv) -> Option<ConstValue> {
    match &e.kind {
        ExprKind::Int { value, decimal } => {
            if *decimal && *value > i32::MAX as u64 {
                None
            } else {
                Some(ConstValue::Int(*value as u32 as i32))
            }
        }
        ExprKind::Float { text, suffix } => match suffix {
            FloatSuffix::Double => text.parse::<f64>().ok().map(ConstValue::Double),
            _ => text.parse::<f32>().ok().map(ConstValue::Float),
        },
        ExprKind::Bool(b) => Some(ConstValue::Bool(*b)),
        ExprKind::Str(s) => Some(ConstValue::String(s.clone())),
        ExprKind::Unary(UnaryOp::Neg, a) => match fold_value(a, env)? {
            ConstValue::Int(v) => Some(ConstValue::Int(v.wrapping_neg())),
            ConstValue::Float(v) => Some(ConstValue::Float(-v)),
            ConstValue::Double(v) => Some(ConstValue::Double(-v)),
            _ => None,
        },
        ExprKind::Unary(UnaryOp::Plus, a) => fold_value(a, env),
        ExprKind::Name(id) => env.int_value(&id.name).map(|v| ConstValue::Int(v as i32)),
        ExprKind::Member(..) => fold_int(e, env).map(|v| ConstValue::Int(v as i32)),
        ExprKind::Call(callee, args) => {
            let ExprKind::Name(id) = &callee.kind else {
                return None;
            };
            let ty = builtin_type(&id.name)?;
            let vals: Option<Vec<ConstValue>> = args.iter().map(|a| fold_value(a, env)).collect();
            construct(&ty, vals?)
        }
        _ => None,
    }
}

fn as_f64(v: &ConstValue) -> Option<f64> {
    match v {
        ConstValue::Int(i) => Some(f64::from(*i)),
        ConstValue::Float(f) => Some(f64::from(*f)),
        ConstValue::Double(d) => Some(*d),
        ConstValue::Bool(b) => Some(f64::from(u8::from(*b))),
        _ => None,
    }
}

/// Converts a scalar constant to lane kind `s`.
pub fn convert_scalar(v: &ConstValue, s: Scalar) -> Option<ConstValue> {
    let x = as_f64(v)?;
    Some(match s {
        Scalar::Bool => ConstValue::Bool(x != 0.0),
        Scalar::Int => match v {
            ConstValue::Int(i) => ConstValue::Int(*i),
            _ => ConstValue::Int(x as i32),
        },
        Scalar::Float | Scalar::Half => ConstValue::Float(x as f32),
        Scalar::Double => ConstValue::Double(x),
    })
}

/// A constant of type `ty` built from constant arguments as a constructor would (broadcast of one
/// scalar, or flattening of scalar and composite pieces); `None` when the shapes do not fit.
pub fn construct(ty: &Type, args: Vec<ConstValue>) -> Option<ConstValue> {
    let s = ty.scalar()?;
    let count = ty.component_count()? as usize;
    let mut lanes = Vec::new();
    for a in &args {
        match a {
            ConstValue::Composite(_, parts) => lanes.extend(parts.iter().cloned()),
            ConstValue::String(_) => return None,
            other => lanes.push(other.clone()),
        }
    }
    let lanes: Option<Vec<ConstValue>> = lanes.iter().map(|l| convert_scalar(l, s)).collect();
    let mut lanes = lanes?;
    if ty.is_scalar() {
        return (lanes.len() == 1).then(|| lanes.remove(0));
    }
    if lanes.len() == 1 && args.len() == 1 {
        lanes = vec![lanes[0].clone(); count];
    }
    (lanes.len() == count).then(|| ConstValue::Composite(ty.clone(), lanes))
}

/// Converts a folded constant to a declared type (`float x = 50` gives `Float(50)`); `None` when the
/// value does not have that type.
pub fn coerce(v: ConstValue, ty: &Type) -> Option<ConstValue> {
    match (&v, ty) {
        (ConstValue::String(_), Type::String | Type::Texture(_)) => Some(v),
        (ConstValue::Composite(t, _), _) if t == ty => Some(v),
        (ConstValue::Composite(_, parts), _)
            if ty.component_count() == Some(parts.len() as u32) =>
        {
            construct(ty, vec![v.clone()])
        }
        (ConstValue::Bool(_), Type::Scalar(Scalar::Bool)) => Some(v),
        (ConstValue::Int(_) | ConstValue::Float(_) | ConstValue::Double(_), Type::Scalar(s))
            if *s != Scalar::Bool =>
        {
            convert_scalar(&v, *s)
        }
        (ConstValue::Int(_), Type::Enum(_) | Type::BsdfComponents) => Some(v),
        _ => None,
    }
}

/// Folds a default of type `ty` to a constant: what [`fold_value`] folds, and also initialiser lists
/// of arrays and structs and struct constructors (`{ Light(float3(0), 1.0), ... }`), element by
/// element, so reflection shows array and struct defaults. `None` when any part is not a constant.
pub fn fold_default(e: &Expr, ty: &Type, m: &Module, env: &dyn ConstEnv) -> Option<ConstValue> {
    stacker::maybe_grow(64 * 1024, 1024 * 1024, || {
        let parts = |items: &[Expr], types: Vec<&Type>| -> Option<ConstValue> {
            if items.len() != types.len() {
                return None;
            }
            let vals: Option<Vec<ConstValue>> = items
                .iter()
                .zip(types)
                .map(|(item, t)| fold_default(item, t, m, env))
                .collect();
            Some(ConstValue::Composite(ty.clone(), vals?))
        };
        match (&e.kind, ty) {
            (ExprKind::InitList(items), Type::Array(elem, Some(n))) => {
                parts(items, vec![&**elem; *n as usize])
            }
            (ExprKind::InitList(items), Type::Struct(id)) => {
                let def = m.structs.get(id.index())?;
                parts(items, def.fields.iter().map(|f| &f.ty).collect())
            }
            (ExprKind::Call(callee, args), Type::Struct(id)) => {
                let def = m.structs.get(id.index())?;
                match &callee.kind {
                    ExprKind::Name(n) if n.name == def.name => {
                        parts(args, def.fields.iter().map(|f| &f.ty).collect())
                    }
                    _ => None,
                }
            }
            _ => fold_value(e, env).and_then(|v| coerce(v, ty)),
        }
    })
}
