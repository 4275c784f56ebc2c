//! The types of the IR and the helpers sema and engines share to reason about them.
//!
//! Vectors, `Color`, `Color3` and `Spectrum` are all "component" types: a fixed number of lanes of one
//! scalar kind. Most engine code works lane-wise, so [`Type::component_count`] and [`Type::scalar`]
//! treat them uniformly; the distinct variants exist because MetaSL keeps them distinct types.
//!
//! Also home to what the types themselves need and what signatures are made of, so that this module
//! depends on nothing but [`crate::ids`]: [`SPECTRUM_SAMPLES`] (the lane count of `Spectrum`,
//! re-exported from [`crate::state`]) and [`ParamMode`] (re-exported from [`crate::module`]).

use crate::ids::{EnumId, StructId};
use std::fmt;

/// Samples of a `Spectrum`, uniformly spaced from `WAVELENGTH_MIN` to `WAVELENGTH_MAX` inclusive
/// (10 nm apart). An ABI constant: must equal `metasl_runtime::SPECTRUM_SAMPLES`.
pub const SPECTRUM_SAMPLES: usize = 41;

/// A scalar kind. `Half` is stored and computed as 32-bit float (dialect section 2).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Scalar {
    /// `bool`
    Bool,
    /// `int` (32-bit two's complement, wrapping)
    Int,
    /// `float` (IEEE binary32)
    Float,
    /// `half` (computed as binary32)
    Half,
    /// `double` (IEEE binary64)
    Double,
}

impl Scalar {
    /// The MetaSL spelling.
    pub fn name(self) -> &'static str {
        match self {
            Scalar::Bool => "bool",
            Scalar::Int => "int",
            Scalar::Float => "float",
            Scalar::Half => "half",
            Scalar::Double => "double",
        }
    }

    /// `float`, `half` or `double`.
    pub fn is_float(self) -> bool {
        matches!(self, Scalar::Float | Scalar::Half | Scalar::Double)
    }
}

/// The four texture shapes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum TextureKind {
    /// `texture1D`
    Tex1D,
    /// `texture2D`
    Tex2D,
    /// `texture3D`
    Tex3D,
    /// `textureCUBE`
    Cube,
}

impl TextureKind {
    /// The seed spelling.
    pub fn name(self) -> &'static str {
        match self {
            TextureKind::Tex1D => "texture1D",
            TextureKind::Tex2D => "texture2D",
            TextureKind::Tex3D => "texture3D",
            TextureKind::Cube => "textureCUBE",
        }
    }
}

/// A MetaSL type.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub enum Type {
    /// No value (function results only).
    Void,
    /// `bool int float half double`
    Scalar(Scalar),
    /// `float3` etc.: scalar kind and 2..=4 components.
    Vector(Scalar, u8),
    /// `float3x4` etc.: element `Half|Float|Double`, rows, columns (each 2..=4); stored row-major.
    Matrix(Scalar, u8, u8),
    /// RGBA, four f32.
    Color,
    /// RGB, three f32.
    Color3,
    /// [`SPECTRUM_SAMPLES`] f32 samples from `WAVELENGTH_MIN` to `WAVELENGTH_MAX` inclusive.
    Spectrum,
    /// A texture handle.
    Texture(TextureKind),
    /// `Bsdf_components`: a u32 flag set.
    BsdfComponents,
    /// An immutable string.
    String,
    /// `T[N]`; `None` is an unsized array (function parameters and shader inputs only).
    Array(Box<Type>, Option<u32>),
    /// A user struct.
    Struct(StructId),
    /// A user enum; its values are i32.
    Enum(EnumId),
}

impl Type {
    /// `bool`
    pub const BOOL: Type = Type::Scalar(Scalar::Bool);
    /// `int`
    pub const INT: Type = Type::Scalar(Scalar::Int);
    /// `float`
    pub const FLOAT: Type = Type::Scalar(Scalar::Float);
    /// `half`
    pub const HALF: Type = Type::Scalar(Scalar::Half);
    /// `double`
    pub const DOUBLE: Type = Type::Scalar(Scalar::Double);
    /// `float2`
    pub const FLOAT2: Type = Type::Vector(Scalar::Float, 2);
    /// `float3`
    pub const FLOAT3: Type = Type::Vector(Scalar::Float, 3);
    /// `float4`
    pub const FLOAT4: Type = Type::Vector(Scalar::Float, 4);

    /// A scalar (`n == 1`) or an `n`-component vector of `s`. Panics unless `1 <= n <= 4`.
    pub fn vector(s: Scalar, n: u8) -> Type {
        assert!((1..=4).contains(&n), "vector size {n} out of range");
        if n == 1 {
            Type::Scalar(s)
        } else {
            Type::Vector(s, n)
        }
    }

    /// A `rows x cols` matrix of `s`.
    pub fn matrix(s: Scalar, rows: u8, cols: u8) -> Type {
        Type::Matrix(s, rows, cols)
    }

    /// `T[n]` (`None`: unsized).
    pub fn array(elem: Type, n: Option<u32>) -> Type {
        Type::Array(Box::new(elem), n)
    }

    /// Number of scalar lanes of a scalar, vector, matrix, `Color`, `Color3` or `Spectrum`; `None` for the
    /// others. Matrices count `rows * cols` lanes, stored row-major.
    pub fn component_count(&self) -> Option<u32> {
        match self {
            Type::Scalar(_) => Some(1),
            Type::Vector(_, n) => Some(u32::from(*n)),
            Type::Matrix(_, r, c) => Some(u32::from(*r) * u32::from(*c)),
            Type::Color => Some(4),
            Type::Color3 => Some(3),
            Type::Spectrum => Some(SPECTRUM_SAMPLES as u32),
            _ => None,
        }
    }

    /// The lane kind of a lane-structured type (colors and spectra are `Float`); `None` otherwise.
    pub fn scalar(&self) -> Option<Scalar> {
        match self {
            Type::Scalar(s) | Type::Vector(s, _) | Type::Matrix(s, _, _) => Some(*s),
            Type::Color | Type::Color3 | Type::Spectrum => Some(Scalar::Float),
            _ => None,
        }
    }

    /// The same shape with lane kind `s` (colors and spectra only keep their shape for float kinds).
    pub fn with_scalar(&self, s: Scalar) -> Option<Type> {
        match self {
            Type::Scalar(_) => Some(Type::Scalar(s)),
            Type::Vector(_, n) => Some(Type::Vector(s, *n)),
            Type::Matrix(_, r, c) if s.is_float() => Some(Type::Matrix(s, *r, *c)),
            Type::Color | Type::Color3 | Type::Spectrum if s == Scalar::Float => Some(self.clone()),
            _ => None,
        }
    }

    /// A scalar type.
    pub fn is_scalar(&self) -> bool {
        matches!(self, Type::Scalar(_))
    }

    /// Vector, `Color`, `Color3` or `Spectrum`: lanes without matrix structure, more than one of them.
    pub fn is_vector_like(&self) -> bool {
        matches!(
            self,
            Type::Vector(..) | Type::Color | Type::Color3 | Type::Spectrum
        )
    }

    /// Arithmetic is defined lane-wise: int- or float-based scalars, vectors, matrices, colors, spectra.
    pub fn is_numeric(&self) -> bool {
        self.scalar().is_some_and(|s| s != Scalar::Bool)
    }

    /// Lanes are `float`, `half` or `double` (includes colors, spectra and matrices).
    pub fn is_float_based(&self) -> bool {
        self.scalar().is_some_and(Scalar::is_float)
    }

    /// Lanes are `int`.
    pub fn is_int_based(&self) -> bool {
        self.scalar() == Some(Scalar::Int)
    }

    /// Lanes are `bool`.
    pub fn is_bool_based(&self) -> bool {
        self.scalar() == Some(Scalar::Bool)
    }

    /// `Color` or `Color3`.
    pub fn is_color(&self) -> bool {
        matches!(self, Type::Color | Type::Color3)
    }

    /// The type with all lanes `bool` and the same lane count, for comparisons of non-matrix lane
    /// types other than `Spectrum` (which has no bool counterpart).
    pub fn bool_counterpart(&self) -> Option<Type> {
        match self {
            Type::Scalar(_) => Some(Type::BOOL),
            Type::Vector(_, n) => Some(Type::Vector(Scalar::Bool, *n)),
            Type::Color => Some(Type::Vector(Scalar::Bool, 4)),
            Type::Color3 => Some(Type::Vector(Scalar::Bool, 3)),
            _ => None,
        }
    }

    /// True if this is an unsized array at the top level.
    pub fn is_unsized_array(&self) -> bool {
        matches!(self, Type::Array(_, None))
    }

    /// Whether a value of type `arg` may be passed where `self` is expected: equal types, or `self` an
    /// unsized array and `arg` an array (sized or not) of the same element type.
    pub fn accepts(&self, arg: &Type) -> bool {
        match (self, arg) {
            (Type::Array(pe, None), Type::Array(ae, _)) => pe == ae,
            _ => self == arg,
        }
    }
}

/// MetaSL spelling. Structs and enums print as `struct#N` / `enum#N` (their names live in the module:
/// use [`crate::Module::type_name`]).
impl fmt::Display for Type {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Type::Void => f.write_str("void"),
            Type::Scalar(s) => f.write_str(s.name()),
            Type::Vector(s, n) => write!(f, "{}{}", s.name(), n),
            Type::Matrix(s, r, c) => write!(f, "{}{}x{}", s.name(), r, c),
            Type::Color => f.write_str("Color"),
            Type::Color3 => f.write_str("Color3"),
            Type::Spectrum => f.write_str("Spectrum"),
            Type::Texture(k) => f.write_str(k.name()),
            Type::BsdfComponents => f.write_str("Bsdf_components"),
            Type::String => f.write_str("String"),
            Type::Array(e, Some(n)) => write!(f, "{e}[{n}]"),
            Type::Array(e, None) => write!(f, "{e}[]"),
            Type::Struct(id) => write!(f, "struct#{}", id.0),
            Type::Enum(id) => write!(f, "enum#{}", id.0),
        }
    }
}

/// How an argument is passed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ParamMode {
    /// By value.
    In,
    /// Written by the callee (starts at zero), copied back on return.
    Out,
    /// Copied in and copied back on return.
    InOut,
}

impl ParamMode {
    /// The MetaSL keyword.
    pub fn name(self) -> &'static str {
        match self {
            ParamMode::In => "in",
            ParamMode::Out => "out",
            ParamMode::InOut => "inout",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spelling_and_counts() {
        assert_eq!(Type::FLOAT3.to_string(), "float3");
        assert_eq!(Type::matrix(Scalar::Half, 2, 3).to_string(), "half2x3");
        assert_eq!(Type::array(Type::Color, Some(4)).to_string(), "Color[4]");
        assert_eq!(
            Type::array(Type::BsdfComponents, None).to_string(),
            "Bsdf_components[]"
        );
        assert_eq!(Type::matrix(Scalar::Float, 2, 3).component_count(), Some(6));
        assert_eq!(
            Type::Spectrum.component_count(),
            Some(SPECTRUM_SAMPLES as u32)
        );
        assert_eq!(Type::vector(Scalar::Int, 1), Type::INT);
        assert!(Type::Color.is_float_based() && !Type::Vector(Scalar::Int, 2).is_float_based());
        assert_eq!(
            Type::Color.bool_counterpart(),
            Some(Type::Vector(Scalar::Bool, 4))
        );
        assert!(Type::array(Type::FLOAT, None).accepts(&Type::array(Type::FLOAT, Some(3))));
        assert!(!Type::array(Type::FLOAT, Some(3)).accepts(&Type::array(Type::FLOAT, None)));
    }
}
