//! Runtime values: the [`Value`] enum, zero values, type checks and folded constants as values.
//!
//! Lane-structured values (vectors, matrices row-major, `Color`, `Color3`, `Spectrum`) are flat
//! vectors of one lane kind; scalars have their own variants. The type (always known from the IR)
//! says which shape a flat vector has, so the representation stays small and uniform.

use metasl_ir::{ConstValue, Module, Scalar, Type};
use metasl_runtime::TextureHandle;

/// A value of some MetaSL type.
#[derive(Clone, Debug, PartialEq)]
pub enum Value {
    /// `bool`
    Bool(bool),
    /// `int` and enum values.
    Int(i32),
    /// `float` and `half`.
    Float(f32),
    /// `double`
    Double(f64),
    /// Lanes of a bool vector.
    Bools(Vec<bool>),
    /// Lanes of an int vector.
    Ints(Vec<i32>),
    /// Lanes of a float/half vector or matrix, `Color`, `Color3` or `Spectrum`.
    Floats(Vec<f32>),
    /// Lanes of a double vector or matrix.
    Doubles(Vec<f64>),
    /// Array elements.
    Array(Vec<Value>),
    /// Struct fields.
    Struct(Vec<Value>),
    /// `String`
    String(String),
    /// A texture of the engine's texture store ([`TextureHandle::UNBOUND`] samples as zero).
    Texture(TextureHandle),
    /// `Bsdf_components` flag bits.
    BsdfComponents(u32),
}

impl Value {
    /// The zero value of a type: what uninitialised locals, out parameters and out-of-bounds
    /// reads give. Textures are unbound, strings empty.
    pub fn zero(ty: &Type, m: &Module) -> Value {
        match ty {
            Type::Void => Value::Struct(Vec::new()),
            Type::Scalar(Scalar::Bool) => Value::Bool(false),
            Type::Scalar(Scalar::Int) | Type::Enum(_) => Value::Int(0),
            Type::Scalar(Scalar::Float | Scalar::Half) => Value::Float(0.0),
            Type::Scalar(Scalar::Double) => Value::Double(0.0),
            Type::Texture(_) => Value::Texture(TextureHandle::UNBOUND),
            Type::BsdfComponents => Value::BsdfComponents(0),
            Type::String => Value::String(String::new()),
            Type::Array(e, n) => Value::Array(vec![Value::zero(e, m); n.unwrap_or(0) as usize]),
            Type::Struct(id) => Value::Struct(
                m.structs[id.index()]
                    .fields
                    .iter()
                    .map(|f| Value::zero(&f.ty, m))
                    .collect(),
            ),
            _ => {
                let n = ty.component_count().unwrap_or(1) as usize;
                match ty.scalar() {
                    Some(Scalar::Bool) => Value::Bools(vec![false; n]),
                    Some(Scalar::Int) => Value::Ints(vec![0; n]),
                    Some(Scalar::Double) => Value::Doubles(vec![0.0; n]),
                    _ => Value::Floats(vec![0.0; n]),
                }
            }
        }
    }

    /// Whether the value has the shape of `ty` (arrays: any length for an unsized array).
    pub fn has_type(&self, ty: &Type, m: &Module) -> bool {
        let n = ty.component_count().unwrap_or(0) as usize;
        match (self, ty) {
            (Value::Bool(_), Type::Scalar(Scalar::Bool)) => true,
            (Value::Int(_), Type::Scalar(Scalar::Int) | Type::Enum(_)) => true,
            (Value::Float(_), Type::Scalar(Scalar::Float | Scalar::Half)) => true,
            (Value::Double(_), Type::Scalar(Scalar::Double)) => true,
            (Value::Bools(v), _) => {
                !ty.is_scalar() && ty.scalar() == Some(Scalar::Bool) && v.len() == n
            }
            (Value::Ints(v), _) => {
                !ty.is_scalar() && ty.scalar() == Some(Scalar::Int) && v.len() == n
            }
            (Value::Floats(v), _) => {
                !ty.is_scalar()
                    && matches!(ty.scalar(), Some(Scalar::Float | Scalar::Half))
                    && v.len() == n
            }
            (Value::Doubles(v), _) => {
                !ty.is_scalar() && ty.scalar() == Some(Scalar::Double) && v.len() == n
            }
            (Value::Array(v), Type::Array(e, len)) => {
                len.is_none_or(|l| l as usize == v.len()) && v.iter().all(|x| x.has_type(e, m))
            }
            (Value::Struct(v), Type::Struct(id)) => m.structs.get(id.index()).is_some_and(|s| {
                s.fields.len() == v.len()
                    && s.fields.iter().zip(v).all(|(f, x)| x.has_type(&f.ty, m))
            }),
            (Value::String(_), Type::String) => true,
            (Value::Texture(_), Type::Texture(_)) => true,
            (Value::BsdfComponents(_), Type::BsdfComponents) => true,
            _ => false,
        }
    }

    /// A folded constant (a default the front end folded, [`metasl_ir::ShaderVar::default_value`])
    /// as a value of type `ty`: lanes of composites in the type's lane kind, `Int` as flag bits for
    /// `Bsdf_components`, strings as strings; a constant of another shape gives the zero value.
    pub fn from_const(cv: &ConstValue, ty: &Type, m: &Module) -> Value {
        match (cv, ty) {
            (ConstValue::Int(i), Type::BsdfComponents) => Value::BsdfComponents(*i as u32),
            (ConstValue::String(s), Type::String) => Value::String(s.clone()),
            // Arrays (an unsized input's default too) and structs: one constant per element or field.
            (ConstValue::Composite(_, items), Type::Array(e, _)) => {
                Value::Array(items.iter().map(|c| Value::from_const(c, e, m)).collect())
            }
            (ConstValue::Composite(_, items), Type::Struct(id)) => {
                match m.structs.get(id.index()) {
                    Some(s) if s.fields.len() == items.len() => Value::Struct(
                        s.fields
                            .iter()
                            .zip(items)
                            .map(|(f, c)| Value::from_const(c, &f.ty, m))
                            .collect(),
                    ),
                    _ => Value::zero(ty, m),
                }
            }
            (ConstValue::Composite(_, lanes), _) => composite_lanes(lanes, ty),
            (c, t) if t.is_scalar() || matches!(t, Type::Enum(_)) => match c {
                ConstValue::Bool(b) => Value::Bool(*b),
                ConstValue::Int(i) => Value::Int(*i),
                ConstValue::Float(f) => Value::Float(*f),
                ConstValue::Double(d) => Value::Double(*d),
                ConstValue::String(_) | ConstValue::Composite(..) => Value::zero(ty, m),
            },
            _ => Value::zero(ty, m),
        }
    }
}

/// The lanes of a folded composite in `ty`'s lane kind (a lane of another kind reads as zero).
fn composite_lanes(lanes: &[ConstValue], ty: &Type) -> Value {
    match ty.scalar().unwrap_or(Scalar::Float) {
        Scalar::Bool => Value::Bools(
            lanes
                .iter()
                .map(|l| matches!(l, ConstValue::Bool(true)))
                .collect(),
        ),
        Scalar::Int => Value::Ints(
            lanes
                .iter()
                .map(|l| if let ConstValue::Int(i) = l { *i } else { 0 })
                .collect(),
        ),
        Scalar::Double => Value::Doubles(
            lanes
                .iter()
                .map(|l| {
                    if let ConstValue::Double(d) = l {
                        *d
                    } else {
                        0.0
                    }
                })
                .collect(),
        ),
        Scalar::Float | Scalar::Half => Value::Floats(
            lanes
                .iter()
                .map(|l| {
                    if let ConstValue::Float(f) = l {
                        *f
                    } else {
                        0.0
                    }
                })
                .collect(),
        ),
    }
}
