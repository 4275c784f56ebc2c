//! Lane-wise working forms of values: [`Lanes`] (lanes of one kind, for conversions and lane-wise
//! arithmetic) and [`ValueExt`], the interpreter's accessors of a [`Value`]'s lanes and scalars.

use metasl_ir::{Scalar, Type};
use metasl_value::Value;

/// Lanes of one kind, the working form of lane-wise arithmetic.
#[derive(Clone, Debug, PartialEq)]
pub(crate) enum Lanes {
    B(Vec<bool>),
    I(Vec<i32>),
    F(Vec<f32>),
    D(Vec<f64>),
}

impl Lanes {
    pub(crate) fn len(&self) -> usize {
        match self {
            Lanes::B(v) => v.len(),
            Lanes::I(v) => v.len(),
            Lanes::F(v) => v.len(),
            Lanes::D(v) => v.len(),
        }
    }

    /// Converts every lane to `kind` (C conversions; float to int saturates, NaN gives 0).
    pub(crate) fn convert(self, kind: Scalar) -> Lanes {
        match (self, kind) {
            (Lanes::B(v), Scalar::Bool) => Lanes::B(v),
            (Lanes::B(v), Scalar::Int) => Lanes::I(v.into_iter().map(i32::from).collect()),
            (Lanes::B(v), Scalar::Float | Scalar::Half) => {
                Lanes::F(v.into_iter().map(|b| f32::from(u8::from(b))).collect())
            }
            (Lanes::B(v), Scalar::Double) => Lanes::D(v.into_iter().map(f64::from).collect()),
            (Lanes::I(v), Scalar::Bool) => Lanes::B(v.into_iter().map(|x| x != 0).collect()),
            (Lanes::I(v), Scalar::Int) => Lanes::I(v),
            (Lanes::I(v), Scalar::Float | Scalar::Half) => {
                Lanes::F(v.into_iter().map(|x| x as f32).collect())
            }
            (Lanes::I(v), Scalar::Double) => Lanes::D(v.into_iter().map(f64::from).collect()),
            (Lanes::F(v), Scalar::Bool) => Lanes::B(v.into_iter().map(|x| x != 0.0).collect()),
            // `as` saturates and maps NaN to 0: exactly dialect section 10.
            (Lanes::F(v), Scalar::Int) => Lanes::I(v.into_iter().map(|x| x as i32).collect()),
            (Lanes::F(v), Scalar::Float | Scalar::Half) => Lanes::F(v),
            (Lanes::F(v), Scalar::Double) => Lanes::D(v.into_iter().map(f64::from).collect()),
            (Lanes::D(v), Scalar::Bool) => Lanes::B(v.into_iter().map(|x| x != 0.0).collect()),
            (Lanes::D(v), Scalar::Int) => Lanes::I(v.into_iter().map(|x| x as i32).collect()),
            (Lanes::D(v), Scalar::Float | Scalar::Half) => {
                Lanes::F(v.into_iter().map(|x| x as f32).collect())
            }
            (Lanes::D(v), Scalar::Double) => Lanes::D(v),
        }
    }

    /// Lane i of `self` where `mask[i]`, else lane i of `other` (same kind and length).
    pub(crate) fn pick(self, mask: &[bool], other: Lanes) -> Lanes {
        fn mix<T: Copy>(a: Vec<T>, b: Vec<T>, mask: &[bool]) -> Vec<T> {
            a.into_iter()
                .zip(b)
                .zip(mask)
                .map(|((x, y), &m)| if m { x } else { y })
                .collect()
        }
        match (self, other) {
            (Lanes::B(a), Lanes::B(b)) => Lanes::B(mix(a, b, mask)),
            (Lanes::I(a), Lanes::I(b)) => Lanes::I(mix(a, b, mask)),
            (Lanes::F(a), Lanes::F(b)) => Lanes::F(mix(a, b, mask)),
            (Lanes::D(a), Lanes::D(b)) => Lanes::D(mix(a, b, mask)),
            (a, b) => unreachable!("validated IR: select of {a:?} and {b:?}"),
        }
    }

    /// Repeats a single lane `n` times (scalar broadcast); other lengths are kept.
    pub(crate) fn broadcast(self, n: usize) -> Lanes {
        if self.len() != 1 || n == 1 {
            return self;
        }
        match self {
            Lanes::B(v) => Lanes::B(vec![v[0]; n]),
            Lanes::I(v) => Lanes::I(vec![v[0]; n]),
            Lanes::F(v) => Lanes::F(vec![v[0]; n]),
            Lanes::D(v) => Lanes::D(vec![v[0]; n]),
        }
    }

    /// The value of type `ty` (a lane-structured type) holding these lanes.
    pub(crate) fn into_value(self, ty: &Type) -> Value {
        let scalar = ty.is_scalar();
        match self {
            Lanes::B(v) if scalar => Value::Bool(v[0]),
            Lanes::I(v) if scalar => Value::Int(v[0]),
            Lanes::F(v) if scalar => Value::Float(v[0]),
            Lanes::D(v) if scalar => Value::Double(v[0]),
            Lanes::B(v) => Value::Bools(v),
            Lanes::I(v) => Value::Ints(v),
            Lanes::F(v) => Value::Floats(v),
            Lanes::D(v) => Value::Doubles(v),
        }
    }

    pub(crate) fn select(&self, idx: &[usize]) -> Lanes {
        match self {
            Lanes::B(v) => Lanes::B(idx.iter().map(|&i| v[i]).collect()),
            Lanes::I(v) => Lanes::I(idx.iter().map(|&i| v[i]).collect()),
            Lanes::F(v) => Lanes::F(idx.iter().map(|&i| v[i]).collect()),
            Lanes::D(v) => Lanes::D(idx.iter().map(|&i| v[i]).collect()),
        }
    }

    pub(crate) fn extend(&mut self, other: Lanes) {
        match (self, other) {
            (Lanes::B(a), Lanes::B(b)) => a.extend(b),
            (Lanes::I(a), Lanes::I(b)) => a.extend(b),
            (Lanes::F(a), Lanes::F(b)) => a.extend(b),
            (Lanes::D(a), Lanes::D(b)) => a.extend(b),
            _ => unreachable!("validated IR concatenates lanes of one kind"),
        }
    }
}

/// The interpreter's view of a [`Value`] as lanes and scalars. Validated IR guarantees the shapes,
/// so a mismatch is an internal error (`unreachable!`), which is why these are not public API of
/// `metasl-value`.
pub(crate) trait ValueExt {
    /// The lanes of a scalar or lane-structured value.
    fn lanes(&self) -> Lanes;
    /// The lanes as f32 (float-based values, as the builtins over S take them).
    fn floats(&self) -> Vec<f32>;
    /// A scalar as f32.
    fn f(&self) -> f32;
    /// An int scalar (ints, enum values, flag bits).
    fn i(&self) -> i32;
    /// A bool scalar.
    fn b(&self) -> bool;
    /// `Bsdf_components` bits.
    fn bits(&self) -> u32;
}

impl ValueExt for Value {
    fn lanes(&self) -> Lanes {
        match self {
            Value::Bool(b) => Lanes::B(vec![*b]),
            Value::Int(i) => Lanes::I(vec![*i]),
            Value::Float(x) => Lanes::F(vec![*x]),
            Value::Double(x) => Lanes::D(vec![*x]),
            Value::Bools(v) => Lanes::B(v.clone()),
            Value::Ints(v) => Lanes::I(v.clone()),
            Value::Floats(v) => Lanes::F(v.clone()),
            Value::Doubles(v) => Lanes::D(v.clone()),
            Value::BsdfComponents(b) => Lanes::I(vec![*b as i32]),
            other => unreachable!("validated IR takes lanes of lane types only, not {other:?}"),
        }
    }

    fn floats(&self) -> Vec<f32> {
        match self.lanes().convert(Scalar::Float) {
            Lanes::F(v) => v,
            _ => unreachable!(),
        }
    }

    fn f(&self) -> f32 {
        self.floats()[0]
    }

    fn i(&self) -> i32 {
        match self {
            Value::Int(i) => *i,
            Value::BsdfComponents(b) => *b as i32,
            Value::Bool(b) => i32::from(*b),
            other => unreachable!("validated IR: {other:?} is not an int"),
        }
    }

    fn b(&self) -> bool {
        match self {
            Value::Bool(b) => *b,
            other => unreachable!("validated IR: {other:?} is not a bool"),
        }
    }

    fn bits(&self) -> u32 {
        match self {
            Value::BsdfComponents(b) => *b,
            Value::Int(i) => *i as u32,
            other => unreachable!("validated IR: {other:?} is not Bsdf_components"),
        }
    }
}
