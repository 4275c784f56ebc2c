//! The one builtin table: every standard-library function of the seed (stdlib 1.2.2) and its
//! overloads, expanded over the seed's type sets.
//!
//! Sema resolves calls against [`Builtin::overloads`], the validator checks them against it, and the
//! engines `match` on [`Builtin`] exhaustively, so adding a function is a compile error everywhere
//! until it is handled.
//!
//! Type sets (seed, "Symbols for combined types"):
//! - B: `bool bool2 bool3 bool4`; I: `int int2 int3 int4`
//! - V: `float2 float3 float4 Color3 Color`; F: `float` + V; C: `Color3 Color Spectrum`
//! - S: F + `Spectrum`; N: I + S; A: B + I + S
//! - M: `{half,float,double}RxC`, R, C in 2..=4 (27 types)
//!
//! The mixed forms of clamp, fmod, lerp, pow and smoothstep are listed once per distinct signature:
//! where the set member is `float` itself the forms coincide and appear once, so that overload
//! resolution never sees two identical candidates.

use crate::types::{ParamMode, Scalar, TextureKind, Type};

/// One overload: parameter types with their passing modes, and the result type.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct Signature {
    /// Parameters in order.
    pub params: Vec<(Type, ParamMode)>,
    /// Result (`Void` for none).
    pub ret: Type,
}

macro_rules! builtins {
    ($($var:ident = $name:literal),* $(,)?) => {
        /// A standard-library function.
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
        pub enum Builtin {
            $(#[doc = concat!("`", $name, "`")] $var,)*
        }

        impl Builtin {
            /// Every builtin, in alphabetical order.
            pub const ALL: &'static [Builtin] = &[$(Builtin::$var,)*];

            /// The MetaSL name.
            pub fn name(self) -> &'static str {
                match self { $(Builtin::$var => $name,)* }
            }
        }
    };
}

builtins! {
    Abs = "abs", Acos = "acos", All = "all", Any = "any", Asin = "asin", Atan = "atan",
    Atan2 = "atan2", BsdfCheckType = "bsdf_check_type",
    BsdfChooseComponent = "bsdf_choose_component", BsdfComponentSum = "bsdf_component_sum",
    BsdfInvalidSample = "bsdf_invalid_sample", Ceil = "ceil", Clamp = "clamp", Cos = "cos",
    Cross = "cross", Ddx = "ddx", Ddy = "ddy", Degrees = "degrees", Distance = "distance",
    Dot = "dot", EvalAtWavelength = "eval_at_wavelength", Exp = "exp", Exp2 = "exp2",
    Faceforward = "faceforward", Floor = "floor", Fmod = "fmod", Frac = "frac",
    Isfinite = "isfinite", Isnan = "isnan", Length = "length", Lerp = "lerp", Log = "log",
    Log10 = "log10", Log2 = "log2", Luminance = "luminance", Max = "max", MaxValue = "max_value",
    MaxValueWavelength = "max_value_wavelength", Min = "min", MinValue = "min_value",
    MinValueWavelength = "min_value_wavelength", Modf = "modf", Normalize = "normalize",
    Pow = "pow", Radians = "radians", Reflect = "reflect", Refract = "refract",
    RotateBasis = "rotate_basis", Round = "round", Rsqrt = "rsqrt", Saturate = "saturate",
    Sign = "sign", Sin = "sin", Sincos = "sincos", Smoothstep = "smoothstep", Sqrt = "sqrt",
    Step = "step", Tan = "tan", Tex1D = "tex1D", Tex2D = "tex2D", Tex3D = "tex3D",
    TexCube = "texCUBE", TransformFromLocal = "transform_from_local",
    TransformToLocal = "transform_to_local", Transpose = "transpose",
}

/// Set B.
pub fn set_b() -> Vec<Type> {
    (1..=4).map(|n| Type::vector(Scalar::Bool, n)).collect()
}
/// Set I.
pub fn set_i() -> Vec<Type> {
    (1..=4).map(|n| Type::vector(Scalar::Int, n)).collect()
}
/// Set V.
pub fn set_v() -> Vec<Type> {
    vec![
        Type::FLOAT2,
        Type::FLOAT3,
        Type::FLOAT4,
        Type::Color3,
        Type::Color,
    ]
}
/// Set F.
pub fn set_f() -> Vec<Type> {
    let mut v = vec![Type::FLOAT];
    v.extend(set_v());
    v
}
/// Set C.
pub fn set_c() -> Vec<Type> {
    vec![Type::Color3, Type::Color, Type::Spectrum]
}
/// Set S.
pub fn set_s() -> Vec<Type> {
    let mut v = set_f();
    v.push(Type::Spectrum);
    v
}
/// Set N.
pub fn set_n() -> Vec<Type> {
    let mut v = set_i();
    v.extend(set_s());
    v
}
/// Set A.
pub fn set_a() -> Vec<Type> {
    let mut v = set_b();
    v.extend(set_n());
    v
}
/// Set M.
pub fn set_m() -> Vec<Type> {
    let mut v = Vec::new();
    for s in [Scalar::Half, Scalar::Float, Scalar::Double] {
        for r in 2..=4 {
            for c in 2..=4 {
                v.push(Type::Matrix(s, r, c));
            }
        }
    }
    v
}

fn in_(t: &Type) -> (Type, ParamMode) {
    (t.clone(), ParamMode::In)
}

fn sig(params: Vec<(Type, ParamMode)>, ret: Type) -> Signature {
    Signature { params, ret }
}

/// `T f(T x)` for each T.
fn unary(set: Vec<Type>) -> Vec<Signature> {
    set.iter().map(|t| sig(vec![in_(t)], t.clone())).collect()
}

/// `T f(T a, T b)` for each T.
fn binary(set: Vec<Type>) -> Vec<Signature> {
    set.iter()
        .map(|t| sig(vec![in_(t), in_(t)], t.clone()))
        .collect()
}

/// `T f(T ...)` for each T with every parameter either T or float per `forms`, skipping duplicates.
fn mixed(set: Vec<Type>, forms: &[&[bool]]) -> Vec<Signature> {
    let mut out: Vec<Signature> = Vec::new();
    for t in &set {
        for form in forms {
            let params = form
                .iter()
                .map(|&is_float| in_(if is_float { &Type::FLOAT } else { t }))
                .collect();
            let s = sig(params, t.clone());
            if !out.contains(&s) {
                out.push(s);
            }
        }
    }
    out
}

/// `R f(T x)` for each T.
fn to(set: Vec<Type>, arity: usize, ret: impl Fn(&Type) -> Type) -> Vec<Signature> {
    set.iter()
        .map(|t| sig(vec![in_(t); arity], ret(t)))
        .collect()
}

impl Builtin {
    /// Looks up a name, including the MetaSL 1.0 aliases `is_nan` and `is_finite`.
    pub fn from_name(name: &str) -> Option<Builtin> {
        // Built once per process: the front end looks up every call's name, and a scan compared it with
        // each of the library's names.
        static BY_NAME: std::sync::OnceLock<std::collections::HashMap<&'static str, Builtin>> =
            std::sync::OnceLock::new();
        let table = BY_NAME.get_or_init(|| {
            let mut t: std::collections::HashMap<&'static str, Builtin> =
                Builtin::ALL.iter().map(|b| (b.name(), *b)).collect();
            t.insert("is_nan", Builtin::Isnan);
            t.insert("is_finite", Builtin::Isfinite);
            t
        });
        table.get(name).copied()
    }

    /// Every overload the seed lists, expanded over its type sets (built once per process: overload
    /// resolution asks for them at every call site).
    pub fn overloads(self) -> &'static [Signature] {
        static TABLE: std::sync::OnceLock<Vec<Vec<Signature>>> = std::sync::OnceLock::new();
        let table =
            TABLE.get_or_init(|| Builtin::ALL.iter().map(|b| b.build_overloads()).collect());
        &table[self as usize]
    }

    fn build_overloads(self) -> Vec<Signature> {
        use Builtin::*;
        use ParamMode::{InOut, Out};
        let f3 = Type::FLOAT3;
        let fl = Type::FLOAT;
        let bc = Type::BsdfComponents;
        match self {
            Abs | Sign => unary(set_n()),
            Acos | Asin | Atan | Ceil | Cos | Degrees | Exp | Exp2 | Floor | Frac | Log | Log2
            | Log10 | Radians | Round | Rsqrt | Saturate | Sin | Sqrt | Tan | Ddx | Ddy => {
                unary(set_s())
            }
            All | Any => to(set_a(), 1, |_| Type::BOOL),
            Atan2 | Step => binary(set_s()),
            Max | Min => binary(set_n()),
            Clamp => mixed(
                set_n(),
                &[
                    &[false, true, true],
                    &[false, true, false],
                    &[false, false, true],
                    &[false, false, false],
                ],
            ),
            Fmod => mixed(set_s(), &[&[false, true], &[false, false]]),
            Lerp | Smoothstep => mixed(set_s(), &[&[false, false, true], &[false, false, false]]),
            Pow => mixed(set_n(), &[&[false, true], &[false, false]]),
            Isnan | Isfinite => to(set_f(), 1, |t| {
                t.bool_counterpart()
                    .expect("set F types have bool counterparts")
            }),
            Modf => set_s()
                .iter()
                .map(|t| sig(vec![in_(t), (t.clone(), Out)], t.clone()))
                .collect(),
            Sincos => set_s()
                .iter()
                .map(|t| sig(vec![in_(t), (t.clone(), Out), (t.clone(), Out)], Type::Void))
                .collect(),
            Transpose => set_m()
                .iter()
                .map(|t| match t {
                    Type::Matrix(s, r, c) => sig(vec![in_(t)], Type::Matrix(*s, *c, *r)),
                    _ => unreachable!("set M holds matrices only"),
                })
                .collect(),
            Cross | Reflect => vec![sig(vec![in_(&f3), in_(&f3)], f3)],
            Distance => to(set_f(), 2, |_| Type::FLOAT),
            Dot => {
                let mut v = to(set_i(), 2, |_| Type::INT);
                v.extend(to(set_f(), 2, |_| Type::FLOAT));
                v
            }
            Faceforward => to(set_v(), 3, Type::clone),
            Length => to(set_f(), 1, |_| Type::FLOAT),
            Normalize => unary(set_v()),
            Refract => vec![sig(vec![in_(&f3), in_(&f3), in_(&fl)], f3)],
            RotateBasis => {
                vec![sig(
                    vec![(f3.clone(), InOut), (f3, InOut), in_(&fl)],
                    Type::Void,
                )]
            }
            TransformFromLocal | TransformToLocal => vec![sig(vec![in_(&f3); 4], f3)],
            EvalAtWavelength => vec![sig(vec![in_(&Type::Spectrum), in_(&fl)], fl)],
            Luminance => to(set_c(), 1, |_| Type::FLOAT),
            MaxValue | MinValue | MaxValueWavelength | MinValueWavelength => {
                vec![sig(vec![in_(&Type::Spectrum)], fl)]
            }
            BsdfInvalidSample => {
                vec![sig(vec![(f3, InOut), (Type::Spectrum, InOut)], bc)]
            }
            BsdfCheckType => vec![sig(vec![in_(&f3), in_(&f3), in_(&f3), in_(&bc)], bc)],
            BsdfComponentSum => vec![sig(
                vec![
                    in_(&Type::array(fl.clone(), None)),
                    in_(&Type::array(bc.clone(), None)),
                    in_(&bc),
                ],
                fl,
            )],
            BsdfChooseComponent => vec![sig(
                vec![
                    in_(&Type::array(fl.clone(), None)),
                    in_(&Type::array(bc.clone(), None)),
                    (fl.clone(), InOut),
                    in_(&bc),
                    (fl, Out),
                ],
                Type::INT,
            )],
            Tex1D => vec![sig(
                vec![in_(&Type::Texture(TextureKind::Tex1D)), in_(&fl)],
                Type::Color,
            )],
            Tex2D => vec![sig(
                vec![in_(&Type::Texture(TextureKind::Tex2D)), in_(&Type::FLOAT2)],
                Type::Color,
            )],
            Tex3D => vec![sig(
                vec![in_(&Type::Texture(TextureKind::Tex3D)), in_(&f3)],
                Type::Color,
            )],
            TexCube => {
                vec![sig(
                    vec![in_(&Type::Texture(TextureKind::Cube)), in_(&f3)],
                    Type::Color,
                )]
            }
        }
    }

    /// The overload whose parameter types and modes accept exactly these argument types and modes
    /// (an unsized-array parameter accepts any array of its element type).
    pub fn find_overload(self, args: &[(Type, ParamMode)]) -> Option<Signature> {
        self.overloads()
            .iter()
            .find(|s| {
                s.params.len() == args.len()
                    && s.params
                        .iter()
                        .zip(args)
                        .all(|((pt, pm), (at, am))| pm == am && pt.accepts(at))
            })
            .cloned()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashSet;

    #[test]
    fn the_cached_table_is_indexed_by_builtin() {
        for b in Builtin::ALL {
            assert_eq!(b.overloads(), &b.build_overloads()[..], "{}", b.name());
        }
    }

    #[test]
    fn overload_counts_match_the_seed() {
        // Set sizes: B 4, I 4, V 5, F 6 (float + V), C 3, S 7 (F + Spectrum), N 11 (I + S),
        // A 15 (B + I + S), M 27 (3 element kinds x 3 rows x 3 cols).
        let expected: &[(&str, usize)] = &[
            ("abs", 11),                  // N = 4 + 7
            ("acos", 7),                  // S
            ("all", 15),                  // A = 4 + 4 + 7
            ("any", 15),                  // A
            ("asin", 7),                  // S
            ("atan", 7),                  // S
            ("atan2", 7),                 // S
            ("bsdf_check_type", 1),       // one explicit signature
            ("bsdf_choose_component", 1), // one
            ("bsdf_component_sum", 1),    // one
            ("bsdf_invalid_sample", 1),   // one
            ("ceil", 7),                  // S
            ("clamp", 41), // 4 forms x N(11) = 44, minus 3: for N = float all four coincide
            ("cos", 7),    // S
            ("cross", 1),  // float3 only
            ("ddx", 7),    // S
            ("ddy", 7),    // S
            ("degrees", 7), // S
            ("distance", 6), // F
            ("dot", 10),   // I (4, int result) + F (6)
            ("eval_at_wavelength", 1), // one
            ("exp", 7),    // S
            ("exp2", 7),   // S
            ("faceforward", 5), // V
            ("floor", 7),  // S
            ("fmod", 13),  // 2 forms x S(7) = 14, minus 1 (S = float)
            ("frac", 7),   // S
            ("isfinite", 6), // F
            ("isnan", 6),  // F
            ("length", 6), // F
            ("lerp", 13),  // 2 forms x S(7) - 1
            ("log", 7),    // S
            ("log10", 7),  // S
            ("log2", 7),   // S
            ("luminance", 3), // C
            ("max", 11),   // N
            ("max_value", 1), // Spectrum
            ("max_value_wavelength", 1), // Spectrum
            ("min", 11),   // N
            ("min_value", 1), // Spectrum
            ("min_value_wavelength", 1), // Spectrum
            ("modf", 7),   // S
            ("normalize", 5), // V
            ("pow", 21),   // 2 forms x N(11) = 22, minus 1 (N = float)
            ("radians", 7), // S
            ("reflect", 1), // float3
            ("refract", 1), // float3
            ("rotate_basis", 1), // float3 tangents
            ("round", 7),  // S
            ("rsqrt", 7),  // S
            ("saturate", 7), // S
            ("sign", 11),  // N
            ("sin", 7),    // S
            ("sincos", 7), // S
            ("smoothstep", 13), // 2 forms x S(7) - 1
            ("sqrt", 7),   // S
            ("step", 7),   // S
            ("tan", 7),    // S
            ("tex1D", 1),
            ("tex2D", 1),
            ("tex3D", 1),
            ("texCUBE", 1),
            ("transform_from_local", 1),
            ("transform_to_local", 1),
            ("transpose", 27), // M
        ];
        assert_eq!(
            expected.len(),
            Builtin::ALL.len(),
            "the seed lists 65 functions"
        );
        for &(name, count) in expected {
            let b = Builtin::from_name(name).unwrap_or_else(|| panic!("{name} missing"));
            assert_eq!(b.name(), name);
            let ov = b.overloads();
            assert_eq!(ov.len(), count, "{name}");
            let distinct: HashSet<_> = ov.iter().collect();
            assert_eq!(distinct.len(), ov.len(), "{name} has duplicate overloads");
        }
    }

    #[test]
    fn specific_rows() {
        let int3 = Type::Vector(Scalar::Int, 3);
        let dot =
            Builtin::Dot.find_overload(&[(int3.clone(), ParamMode::In), (int3, ParamMode::In)]);
        assert_eq!(dot.unwrap().ret, Type::INT);
        let clamp = Builtin::Clamp
            .find_overload(&[
                (Type::INT, ParamMode::In),
                (Type::FLOAT, ParamMode::In),
                (Type::INT, ParamMode::In),
            ])
            .unwrap();
        assert_eq!(clamp.ret, Type::INT);
        let t = Builtin::Transpose
            .find_overload(&[(Type::Matrix(Scalar::Half, 2, 4), ParamMode::In)])
            .unwrap();
        assert_eq!(t.ret, Type::Matrix(Scalar::Half, 4, 2));
        let isnan = Builtin::Isnan
            .find_overload(&[(Type::Color, ParamMode::In)])
            .unwrap();
        assert_eq!(isnan.ret, Type::Vector(Scalar::Bool, 4));
        let two_in = [(Type::FLOAT, ParamMode::In), (Type::FLOAT, ParamMode::In)];
        assert!(Builtin::Modf.find_overload(&two_in).is_none());
        let sized = Type::array(Type::FLOAT, Some(3));
        let types = Type::array(Type::BsdfComponents, Some(3));
        assert!(
            Builtin::BsdfComponentSum
                .find_overload(&[
                    (sized, ParamMode::In),
                    (types, ParamMode::In),
                    (Type::BsdfComponents, ParamMode::In)
                ])
                .is_some()
        );
        assert_eq!(Builtin::from_name("is_nan"), Some(Builtin::Isnan));
        assert_eq!(Builtin::from_name("is_finite"), Some(Builtin::Isfinite));
        assert_eq!(Builtin::from_name("noise"), None);
    }

    /// The name table gives what a scan of `ALL` gives: every name is one builtin's.
    #[test]
    fn from_name_is_the_first_builtin_of_that_name() {
        for b in Builtin::ALL {
            let first = Builtin::ALL.iter().copied().find(|c| c.name() == b.name());
            assert_eq!(Builtin::from_name(b.name()), first, "{}", b.name());
            assert_eq!(first, Some(*b), "two builtins named `{}`", b.name());
        }
        assert_eq!(Builtin::from_name(""), None);
        assert_eq!(Builtin::from_name("Sin"), None);
    }
}
