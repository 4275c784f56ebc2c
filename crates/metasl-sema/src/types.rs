//! Type names, implicit conversions and operator typing: the rules of dialect sections 2 and 3.
//!
//! Implicit conversions (in calls, assignments, initialisers and `return`), with their cost for overload
//! ranking:
//!
//! | from | to | cost |
//! |---|---|---|
//! | `half` | `float` (and back), lane-wise | 1 |
//! | `int` | `float` | 2 |
//! | `float`, `half` | `double` | 2 |
//! | `int` | `half`, `double` | 3 |
//! | enum | `int` | 2 |
//! | `Color3`, `Color` | `Spectrum` | 4 |
//! | `float3`/`float4` (and `half`/`int` lanes) | `Color3`/`Color` | 1 (+ the lanes' cost) |
//! | `Color3`/`Color` | `float3`/`float4` (and `half`/`double` lanes) | 2 (+ the lanes' cost) |
//! | `T[N]` | `T[]` (parameters) | 0 |
//!
//! Vectors convert lane-wise between kinds of the same width (`int3` -> `float3`). Narrowing (`double` ->
//! `float`, `float` -> `int`) needs a constructor. Colours are four-vectors (dialect section 11):
//! `Color` <-> `float4` and `Color3` <-> `float3` convert implicitly, but overload resolution tries them
//! only when no candidate fits without them ([`color_vector`]), so a call that resolved before keeps its
//! choice. A scalar broadcasts in binary operators and, by [`broadcasts`], where a value initialises or
//! is assigned to a vector-like variable (initialisers, assignments, `return`), never in arguments.

use metasl_ir::{BinaryOp, Scalar, TextureKind, Type};

/// The built-in type a name denotes, if any.
pub fn builtin_type(name: &str) -> Option<Type> {
    let scalar = |s: &str| -> Option<Scalar> {
        Some(match s {
            "bool" => Scalar::Bool,
            "int" => Scalar::Int,
            "float" => Scalar::Float,
            "half" => Scalar::Half,
            "double" => Scalar::Double,
            _ => return None,
        })
    };
    if let Some(s) = scalar(name) {
        return Some(Type::Scalar(s));
    }
    let named = match name {
        "void" => Some(Type::Void),
        "Color" => Some(Type::Color),
        "Color3" => Some(Type::Color3),
        "Spectrum" => Some(Type::Spectrum),
        "String" => Some(Type::String),
        "Bsdf_components" => Some(Type::BsdfComponents),
        "texture1D" | "Texture1d" => Some(Type::Texture(TextureKind::Tex1D)),
        "texture2D" | "Texture2d" => Some(Type::Texture(TextureKind::Tex2D)),
        "texture3D" | "Texture3d" => Some(Type::Texture(TextureKind::Tex3D)),
        "textureCUBE" | "Texture_cube" => Some(Type::Texture(TextureKind::Cube)),
        _ => None,
    };
    if named.is_some() {
        return named;
    }
    // floatN, floatRxC and friends.
    let split = name.find(|c: char| c.is_ascii_digit())?;
    let (base, dims) = name.split_at(split);
    let s = scalar(base)?;
    let digit = |c: u8| (b'2'..=b'4').contains(&c).then_some(c - b'0');
    match dims.as_bytes() {
        [n] => Some(Type::Vector(s, digit(*n)?)),
        [r, b'x', c] if s.is_float() => Some(Type::Matrix(s, digit(*r)?, digit(*c)?)),
        _ => None,
    }
}

/// Every built-in type name (for suggestions).
pub fn builtin_type_names() -> Vec<String> {
    let mut v: Vec<String> = [
        "void",
        "bool",
        "int",
        "float",
        "half",
        "double",
        "Color",
        "Color3",
        "Spectrum",
        "String",
        "Bsdf_components",
        "texture1D",
        "texture2D",
        "texture3D",
        "textureCUBE",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    for s in ["bool", "int", "float", "half", "double"] {
        for n in 2..=4 {
            v.push(format!("{s}{n}"));
        }
    }
    for s in ["half", "float", "double"] {
        for r in 2..=4 {
            for c in 2..=4 {
                v.push(format!("{s}{r}x{c}"));
            }
        }
    }
    v
}

fn scalar_cost(from: Scalar, to: Scalar) -> Option<u32> {
    use Scalar::*;
    Some(match (from, to) {
        _ if from == to => 0,
        (Half, Float) | (Float, Half) => 1,
        (Int, Float) | (Float, Double) | (Half, Double) => 2,
        (Int, Half) | (Int, Double) => 3,
        _ => return None,
    })
}

/// Cost of the implicit conversion `from` -> `to`, or `None` when it needs a constructor.
pub fn implicit_cost(from: &Type, to: &Type) -> Option<u32> {
    if from == to {
        return Some(0);
    }
    match (from, to) {
        (Type::Scalar(a), Type::Scalar(b)) => scalar_cost(*a, *b),
        (Type::Vector(a, n), Type::Vector(b, m)) if n == m => scalar_cost(*a, *b),
        (Type::Matrix(a, r, c), Type::Matrix(b, r2, c2)) if r == r2 && c == c2 => {
            scalar_cost(*a, *b)
        }
        (Type::Enum(_), Type::Scalar(Scalar::Int)) => Some(2),
        (Type::Color | Type::Color3, Type::Spectrum) => Some(4),
        (Type::Array(a, _), Type::Array(b, None)) if a == b => Some(0),
        (Type::Vector(s, n), c) if c.is_color() && c.component_count() == Some(u32::from(*n)) => {
            Some(scalar_cost(*s, Scalar::Float)? + 1)
        }
        (c, Type::Vector(s, n)) if c.is_color() && c.component_count() == Some(u32::from(*n)) => {
            Some(scalar_cost(Scalar::Float, *s)? + 2)
        }
        _ => None,
    }
}

/// Whether `from` -> `to` is a conversion between a colour and a vector (`float3` <-> `Color3`,
/// `float4` <-> `Color`, other lane kinds included), which overload resolution tries only when no
/// candidate fits without one.
pub fn color_vector(from: &Type, to: &Type) -> bool {
    matches!(
        (from, to),
        (Type::Vector(..), Type::Color | Type::Color3)
            | (Type::Color | Type::Color3, Type::Vector(..))
    )
}

/// Whether a scalar of type `from` initialises or is assigned to a `to` by broadcast (dialect
/// section 11): a numeric scalar to a numeric vector, colour, spectrum or matrix whose lanes it
/// converts to implicitly (`float3 v = 0;`, `Color c = 0.5;`), a `bool` to a `boolN`.
pub fn broadcasts(from: &Type, to: &Type) -> bool {
    let Type::Scalar(s) = from else { return false };
    if !(to.is_vector_like() || matches!(to, Type::Matrix(..))) {
        return false;
    }
    let Some(lane) = to.scalar() else {
        return false;
    };
    if (*s == Scalar::Bool) != (lane == Scalar::Bool) {
        return false;
    }
    scalar_cost(*s, lane).is_some()
}

/// The lane kind two operands meet at in arithmetic (`int` + `float` -> `float`).
fn unify_scalar(a: Scalar, b: Scalar) -> Option<Scalar> {
    if a == b {
        return Some(a);
    }
    if scalar_cost(a, b).is_some() && scalar_cost(b, a).is_none() {
        return Some(b);
    }
    if scalar_cost(b, a).is_some() && scalar_cost(a, b).is_none() {
        return Some(a);
    }
    // half and float meet at float.
    match (a, b) {
        (Scalar::Half, Scalar::Float) | (Scalar::Float, Scalar::Half) => Some(Scalar::Float),
        _ => None,
    }
}

/// How a binary operator is typed: the operand types to convert to, the IR operator and the result.
#[derive(Clone, Debug, PartialEq)]
pub struct BinaryTyping {
    /// Type the left operand is converted to.
    pub lhs: Type,
    /// Type the right operand is converted to.
    pub rhs: Type,
    /// The IR operator (`*` with a matrix operand becomes `MatMul`).
    pub op: BinaryOp,
    /// Result type.
    pub result: Type,
}

/// The common type of two lane-structured operands of an element-wise operator, if there is one:
/// equal shapes meet at the unified lane kind; a scalar broadcasts to the other shape; `Color3`/`Color`
/// meet `Spectrum` at `Spectrum`.
pub fn common_type(l: &Type, r: &Type) -> Option<Type> {
    if l == r {
        return Some(l.clone());
    }
    match (l, r) {
        (Type::Spectrum, Type::Color | Type::Color3)
        | (Type::Color | Type::Color3, Type::Spectrum) => {
            return Some(Type::Spectrum);
        }
        (Type::Enum(_), Type::Scalar(Scalar::Int)) | (Type::Scalar(Scalar::Int), Type::Enum(_)) => {
            return Some(Type::INT);
        }
        // A vector and a colour of its width meet at the colour (`float3 + Color3` is a `Color3`),
        // when the vector's lanes convert to `float`.
        (Type::Vector(s, _), c) | (c, Type::Vector(s, _))
            if c.is_color() && implicit_cost(l, r).or(implicit_cost(r, l)).is_some() =>
        {
            return (unify_scalar(*s, Scalar::Float) == Some(Scalar::Float)).then(|| c.clone());
        }
        _ => {}
    }
    let (ls, rs) = (l.scalar()?, r.scalar()?);
    let s = unify_scalar(ls, rs)?;
    match (l, r) {
        (Type::Scalar(_), Type::Scalar(_)) => Some(Type::Scalar(s)),
        (Type::Scalar(_), other) | (other, Type::Scalar(_)) => other.with_scalar(s),
        (Type::Vector(_, n), Type::Vector(_, m)) if n == m => Some(Type::Vector(s, *n)),
        (Type::Matrix(_, a, b), Type::Matrix(_, c, d)) if a == c && b == d => {
            Some(Type::Matrix(s, *a, *b))
        }
        _ => None,
    }
}

fn float_like(t: &Type) -> bool {
    t.scalar().is_some_and(|s| s != Scalar::Bool)
}

/// Types `l op r` per dialect section 3, or `None` when the operands do not fit the operator.
pub fn binary_typing(op: BinaryOp, l: &Type, r: &Type) -> Option<BinaryTyping> {
    use BinaryOp::*;
    // Enum values are ints in arithmetic (and against other types); two values of one enum compare as such.
    let same_enum = l == r && matches!(l, Type::Enum(_));
    if !same_enum && (matches!(l, Type::Enum(_)) || matches!(r, Type::Enum(_))) {
        let int = |t: &Type| {
            if matches!(t, Type::Enum(_)) {
                Type::INT
            } else {
                t.clone()
            }
        };
        return binary_typing(op, &int(l), &int(r));
    }
    if same_enum && !matches!(op, Eq | Ne | Lt | Le | Gt | Ge) {
        return binary_typing(op, &Type::INT, &Type::INT);
    }
    let same = |t: Type, result: Type| BinaryTyping {
        lhs: t.clone(),
        rhs: t,
        op,
        result,
    };
    match op {
        Add | Sub | Mul | Div | Rem => {
            if !float_like(l) || !float_like(r) {
                return None;
            }
            let lm = matches!(l, Type::Matrix(..));
            let rm = matches!(r, Type::Matrix(..));
            if op == Mul && (lm || rm) {
                // Matrix products: M*v (column vector), v*M (row vector), A*B; scalars scale element-wise.
                return match (l, r) {
                    (Type::Matrix(a, rows, c), Type::Vector(b, n)) if c == n => {
                        let s = unify_scalar(*a, *b)?;
                        Some(BinaryTyping {
                            lhs: Type::Matrix(s, *rows, *c),
                            rhs: Type::Vector(s, *n),
                            op: MatMul,
                            result: Type::Vector(s, *rows),
                        })
                    }
                    (Type::Vector(b, n), Type::Matrix(a, rows, c)) if rows == n => {
                        let s = unify_scalar(*a, *b)?;
                        Some(BinaryTyping {
                            lhs: Type::Vector(s, *n),
                            rhs: Type::Matrix(s, *rows, *c),
                            op: MatMul,
                            result: Type::Vector(s, *c),
                        })
                    }
                    (Type::Matrix(a, rows, k), Type::Matrix(b, k2, c)) if k == k2 => {
                        let s = unify_scalar(*a, *b)?;
                        Some(BinaryTyping {
                            lhs: Type::Matrix(s, *rows, *k),
                            rhs: Type::Matrix(s, *k2, *c),
                            op: MatMul,
                            result: Type::Matrix(s, *rows, *c),
                        })
                    }
                    (Type::Matrix(a, rows, c), Type::Scalar(b)) => {
                        let s = unify_scalar(*a, *b)?;
                        let m = Type::Matrix(s, *rows, *c);
                        Some(BinaryTyping {
                            lhs: m.clone(),
                            rhs: Type::Scalar(s),
                            op: Mul,
                            result: m,
                        })
                    }
                    (Type::Scalar(b), Type::Matrix(a, rows, c)) => {
                        let s = unify_scalar(*a, *b)?;
                        let m = Type::Matrix(s, *rows, *c);
                        Some(BinaryTyping {
                            lhs: Type::Scalar(s),
                            rhs: m.clone(),
                            op: Mul,
                            result: m,
                        })
                    }
                    _ => None,
                };
            }
            if op == Div
                && lm
                && let (Type::Matrix(a, rows, c), Type::Scalar(b)) = (l, r)
            {
                let s = unify_scalar(*a, *b)?;
                let m = Type::Matrix(s, *rows, *c);
                return Some(BinaryTyping {
                    lhs: m.clone(),
                    rhs: Type::Scalar(s),
                    op: Div,
                    result: m,
                });
            }
            if op == Rem && (lm || rm) {
                return None;
            }
            let t = common_type(l, r)?;
            if !float_like(&t) {
                return None;
            }
            Some(same(t.clone(), t))
        }
        Eq | Ne => {
            if l == r && matches!(l, Type::BsdfComponents | Type::Enum(_) | Type::String) {
                return Some(same(l.clone(), Type::BOOL));
            }
            let t = common_type(l, r)?;
            let result = match &t {
                Type::Spectrum | Type::Matrix(..) => Type::BOOL,
                other => other.bool_counterpart()?,
            };
            Some(same(t, result))
        }
        Lt | Le | Gt | Ge => {
            if l == r && matches!(l, Type::Enum(_)) {
                return Some(same(l.clone(), Type::BOOL));
            }
            let t = common_type(l, r)?;
            if !float_like(&t) || matches!(t, Type::Matrix(..) | Type::Spectrum) {
                return None;
            }
            let result = t.bool_counterpart()?;
            Some(same(t, result))
        }
        And | Or | Xor => {
            if l == r && l.is_bool_based() && !matches!(l, Type::Matrix(..)) {
                return Some(same(l.clone(), l.clone()));
            }
            None
        }
        BitAnd | BitOr | BitXor => {
            if l == r && *l == Type::BsdfComponents {
                return Some(same(l.clone(), l.clone()));
            }
            let t = common_type(l, r)?;
            (t.is_int_based() && !matches!(t, Type::Matrix(..))).then(|| same(t.clone(), t))
        }
        Shl | Shr => {
            let t = common_type(l, r)?;
            (t.is_int_based() && !matches!(t, Type::Matrix(..))).then(|| same(t.clone(), t))
        }
        MatMul => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names() {
        assert_eq!(builtin_type("float3"), Some(Type::FLOAT3));
        assert_eq!(
            builtin_type("half2x4"),
            Some(Type::Matrix(Scalar::Half, 2, 4))
        );
        assert_eq!(builtin_type("int3x3"), None);
        assert_eq!(builtin_type("float5"), None);
        assert_eq!(
            builtin_type("Texture_cube"),
            Some(Type::Texture(TextureKind::Cube))
        );
    }

    #[test]
    fn arithmetic_typing() {
        let t = binary_typing(BinaryOp::Add, &Type::INT, &Type::FLOAT3).unwrap();
        assert_eq!(t.result, Type::FLOAT3);
        assert_eq!(t.lhs, Type::FLOAT3);
        let m = Type::Matrix(Scalar::Float, 2, 3);
        let t = binary_typing(BinaryOp::Mul, &m, &Type::FLOAT3).unwrap();
        assert_eq!((t.op, t.result), (BinaryOp::MatMul, Type::FLOAT2));
        let t = binary_typing(BinaryOp::Mul, &Type::FLOAT2, &m).unwrap();
        assert_eq!(t.result, Type::FLOAT3);
        let t = binary_typing(BinaryOp::Add, &Type::FLOAT3, &Type::Color3).unwrap();
        assert_eq!(
            (t.lhs, t.rhs, t.result),
            (Type::Color3, Type::Color3, Type::Color3)
        );
        let t = binary_typing(BinaryOp::Mul, &Type::Color, &Type::Vector(Scalar::Int, 4)).unwrap();
        assert_eq!(t.result, Type::Color);
        assert!(binary_typing(BinaryOp::Add, &Type::FLOAT3, &Type::Color).is_none());
        assert!(
            binary_typing(
                BinaryOp::Add,
                &Type::Vector(Scalar::Double, 3),
                &Type::Color3
            )
            .is_none()
        );
        assert!(binary_typing(BinaryOp::Add, &Type::FLOAT3, &Type::FLOAT2).is_none());
        let t = binary_typing(BinaryOp::Mul, &Type::Color3, &Type::Spectrum).unwrap();
        assert_eq!(t.result, Type::Spectrum);
        let t = binary_typing(BinaryOp::Lt, &Type::FLOAT3, &Type::FLOAT).unwrap();
        assert_eq!(t.result, Type::Vector(Scalar::Bool, 3));
    }

    #[test]
    fn costs() {
        assert_eq!(implicit_cost(&Type::INT, &Type::FLOAT), Some(2));
        assert_eq!(implicit_cost(&Type::FLOAT, &Type::INT), None);
        assert_eq!(implicit_cost(&Type::FLOAT, &Type::FLOAT3), None);
        assert_eq!(implicit_cost(&Type::Color3, &Type::Spectrum), Some(4));
        assert_eq!(implicit_cost(&Type::FLOAT4, &Type::Color), Some(1));
        assert_eq!(implicit_cost(&Type::Color, &Type::FLOAT4), Some(2));
        assert_eq!(implicit_cost(&Type::Color3, &Type::FLOAT4), None);
        assert_eq!(
            implicit_cost(&Type::Color3, &Type::Vector(Scalar::Int, 3)),
            None
        );
        assert!(color_vector(&Type::FLOAT3, &Type::Color3));
        assert!(broadcasts(&Type::INT, &Type::Color));
        assert!(broadcasts(&Type::FLOAT, &Type::Spectrum));
        assert!(!broadcasts(&Type::FLOAT, &Type::Vector(Scalar::Int, 3)));
        assert!(!broadcasts(&Type::BOOL, &Type::FLOAT3));
    }
}
