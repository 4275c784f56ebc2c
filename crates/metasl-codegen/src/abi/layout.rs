//! Memory layout of IR values: the host ABI of compiled code.
//!
//! Compiled entry points exchange values with the host through byte blocks: the argument block of a
//! function (its parameters, then its result), the instance block of a shader (its inputs, outputs and
//! members) and the state blocks (every state variable, and its d/dx and d/dy). Every block uses this
//! one layout, which the embedding API mirrors to marshal values:
//!
//! | IR type | bytes | notes |
//! |---|---|---|
//! | `float`, `half` | 4 | binary32 |
//! | `double` | 8 | binary64, 8-byte aligned |
//! | `int`, enums, `Bsdf_components`, textures | 4 | texture: the `u32` handle (0 = unbound) |
//! | `bool` | 4 | 0 or 1 |
//! | `String` | 8 | pointer to NUL-terminated UTF-8 |
//! | vectors, `Color`, `Color3`, `Spectrum`, matrices | lanes | contiguous lanes, matrices row-major |
//! | structs | fields | in order, each at its own alignment |
//! | `T[N]` | N strides | stride = size of `T` rounded up to its alignment |
//! | `T[]` (parameters, unsized inputs) | 16 | pointer (8) and element count (4), then padding; an input's elements are the instance's |
//!
//! A type without arrays is *flat*: compiled code keeps it in registers, one Cranelift value per lane.

use metasl_ir::{Module, Scalar, StateVar, Type};

/// How one scalar lane is stored.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LaneKind {
    /// binary32 (`float`, `half`).
    F32,
    /// binary64.
    F64,
    /// 32-bit integer (ints, enums, flags, texture handles).
    I32,
    /// `bool`: 4 bytes in memory, `i8` (0/1) in registers.
    Bool,
    /// A pointer (`String`).
    Ptr,
}

impl LaneKind {
    /// Bytes in memory.
    pub fn size(self) -> u32 {
        match self {
            LaneKind::F64 | LaneKind::Ptr => 8,
            _ => 4,
        }
    }

    /// The lane kind of a scalar.
    pub fn of_scalar(s: Scalar) -> LaneKind {
        match s {
            Scalar::Bool => LaneKind::Bool,
            Scalar::Int => LaneKind::I32,
            Scalar::Float | Scalar::Half => LaneKind::F32,
            Scalar::Double => LaneKind::F64,
        }
    }
}

/// Whether a type holds no array (compiled code keeps it in registers).
pub fn is_flat(m: &Module, ty: &Type) -> bool {
    match ty {
        Type::Array(..) => false,
        Type::Struct(id) => m.structs[id.index()]
            .fields
            .iter()
            .all(|f| is_flat(m, &f.ty)),
        _ => true,
    }
}

/// The lanes of a type, in order; up to 16 (a matrix) without a heap allocation: the lowering asks for
/// them at nearly every expression, and allocating them was a tenth of its time.
pub type Lanes = smallvec::SmallVec<[LaneKind; 16]>;

/// The lanes of a flat type, in order.
pub fn flat_lanes(m: &Module, ty: &Type) -> Lanes {
    let mut out = Lanes::new();
    push_lanes(m, ty, &mut out);
    out
}

/// How many lanes a flat type has: `flat_lanes(m, ty).len()` without building the list.
pub fn lane_count(m: &Module, ty: &Type) -> usize {
    match ty {
        Type::Void | Type::Array(_, None) => 0,
        Type::Scalar(_)
        | Type::Vector(..)
        | Type::Matrix(..)
        | Type::Color
        | Type::Color3
        | Type::Spectrum => ty.component_count().unwrap_or(1) as usize,
        Type::Texture(_) | Type::BsdfComponents | Type::Enum(_) | Type::String => 1,
        Type::Struct(id) => m.structs[id.index()]
            .fields
            .iter()
            .map(|f| lane_count(m, &f.ty))
            .sum(),
        Type::Array(e, Some(n)) => lane_count(m, e) * *n as usize,
    }
}

fn push_lanes(m: &Module, ty: &Type, out: &mut Lanes) {
    match ty {
        Type::Void => {}
        Type::Scalar(s) | Type::Vector(s, _) | Type::Matrix(s, _, _) => {
            let n = ty.component_count().unwrap_or(1);
            out.extend(std::iter::repeat_n(LaneKind::of_scalar(*s), n as usize));
        }
        Type::Color | Type::Color3 | Type::Spectrum => {
            let n = ty.component_count().unwrap_or(1);
            out.extend(std::iter::repeat_n(LaneKind::F32, n as usize));
        }
        Type::Texture(_) | Type::BsdfComponents | Type::Enum(_) => out.push(LaneKind::I32),
        Type::String => out.push(LaneKind::Ptr),
        Type::Struct(id) => {
            for f in &m.structs[id.index()].fields {
                push_lanes(m, &f.ty, out);
            }
        }
        Type::Array(e, Some(n)) => {
            for _ in 0..*n {
                push_lanes(m, e, out);
            }
        }
        Type::Array(_, None) => {}
    }
}

/// Size and alignment in bytes.
pub fn size_align(m: &Module, ty: &Type) -> (u32, u32) {
    match ty {
        Type::Void => (0, 1),
        Type::Struct(id) => {
            let mut off = 0u32;
            let mut align = 4u32;
            for f in &m.structs[id.index()].fields {
                let (s, a) = size_align(m, &f.ty);
                off = off.next_multiple_of(a) + s;
                align = align.max(a);
            }
            (off.next_multiple_of(align), align)
        }
        Type::Array(e, Some(n)) => {
            let (_, a) = size_align(m, e);
            (array_stride(m, e).saturating_mul(*n), a)
        }
        Type::Array(_, None) => (16, 8),
        _ => {
            let lanes = flat_lanes(m, ty);
            let align = lanes.iter().map(|l| l.size()).max().unwrap_or(4);
            let mut off = 0u32;
            for l in &lanes {
                off = off.next_multiple_of(l.size()) + l.size();
            }
            (off.next_multiple_of(align), align)
        }
    }
}

/// Distance between consecutive elements of an array of `elem`.
pub fn array_stride(m: &Module, elem: &Type) -> u32 {
    let (s, a) = size_align(m, elem);
    s.next_multiple_of(a).max(a)
}

/// Byte offset of field `k` of struct type `ty`.
pub fn field_offset(m: &Module, ty: &Type, k: u32) -> u32 {
    let Type::Struct(id) = ty else { return 0 };
    let mut off = 0u32;
    for (i, f) in m.structs[id.index()].fields.iter().enumerate() {
        let (s, a) = size_align(m, &f.ty);
        off = off.next_multiple_of(a);
        if i as u32 == k {
            return off;
        }
        off += s;
    }
    off
}

/// Byte offsets of the lanes of a flat type (relative to the value's start).
pub fn lane_offsets(m: &Module, ty: &Type) -> Vec<u32> {
    let mut out = Vec::new();
    push_offsets(m, ty, 0, &mut out);
    out
}

fn push_offsets(m: &Module, ty: &Type, base: u32, out: &mut Vec<u32>) {
    match ty {
        Type::Struct(id) => {
            for (k, f) in m.structs[id.index()].fields.iter().enumerate() {
                push_offsets(m, &f.ty, base + field_offset(m, ty, k as u32), out);
            }
        }
        Type::Array(e, Some(n)) => {
            let stride = array_stride(m, e);
            for i in 0..*n {
                push_offsets(m, e, base + i * stride, out);
            }
        }
        _ => {
            let mut off = base;
            for l in flat_lanes(m, ty) {
                off = off.next_multiple_of(l.size());
                out.push(off);
                off += l.size();
            }
        }
    }
}

/// Offsets of a sequence of values laid out one after the other (argument blocks, instance blocks,
/// state blocks), and the total size (a multiple of 16).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct BlockLayout {
    /// Offset of each value.
    pub offsets: Vec<u32>,
    /// Total size in bytes.
    pub size: u32,
}

impl BlockLayout {
    /// Lays out values of `types` in order.
    pub fn of<'a>(m: &Module, types: impl IntoIterator<Item = &'a Type>) -> BlockLayout {
        let mut off = 0u32;
        let mut offsets = Vec::new();
        for t in types {
            let (s, a) = size_align(m, t);
            off = off.next_multiple_of(a.max(4));
            offsets.push(off);
            off += s;
        }
        BlockLayout {
            offsets,
            size: off.next_multiple_of(16).max(16),
        }
    }

    /// The state block: every [`StateVar`] in `StateVar::ALL` order.
    pub fn state(m: &Module) -> BlockLayout {
        let types: Vec<Type> = StateVar::ALL.iter().map(|v| v.ty()).collect();
        BlockLayout::of(m, types.iter())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scalar_and_aggregate_layouts() {
        let m = Module::default();
        assert_eq!(size_align(&m, &Type::FLOAT3), (12, 4));
        assert_eq!(size_align(&m, &Type::DOUBLE), (8, 8));
        assert_eq!(size_align(&m, &Type::array(Type::FLOAT3, Some(4))), (48, 4));
        assert_eq!(size_align(&m, &Type::Spectrum), (164, 4));
        assert_eq!(
            lane_offsets(&m, &Type::Vector(Scalar::Double, 2)),
            vec![0, 8]
        );
        let b = BlockLayout::of(&m, [Type::FLOAT, Type::DOUBLE, Type::INT].iter());
        assert_eq!(b.offsets, vec![0, 8, 16]);
        assert_eq!(b.size, 32);
        assert!(!is_flat(&m, &Type::array(Type::FLOAT, Some(2))));
    }

    #[test]
    fn lane_count_is_the_length_of_the_lane_list() {
        let mut m = Module::default();
        m.structs.push(metasl_ir::StructDef {
            name: "S".into(),
            fields: vec![
                metasl_ir::Field {
                    name: "a".into(),
                    ty: Type::FLOAT3,
                },
                metasl_ir::Field {
                    name: "b".into(),
                    ty: Type::array(Type::Color, Some(3)),
                },
            ],
            span: Default::default(),
        });
        let s = Type::Struct(metasl_ir::StructId(0));
        let types = [
            Type::Void,
            Type::FLOAT,
            Type::DOUBLE,
            Type::INT,
            Type::Vector(Scalar::Bool, 3),
            Type::Matrix(Scalar::Float, 4, 4),
            Type::Color,
            Type::Color3,
            Type::Spectrum,
            Type::String,
            Type::BsdfComponents,
            Type::array(Type::FLOAT3, Some(4)),
            Type::array(Type::FLOAT, None),
            Type::array(s.clone(), Some(2)),
            s,
        ];
        for ty in &types {
            assert_eq!(lane_count(&m, ty), flat_lanes(&m, ty).len(), "{ty:?}");
        }
    }
}
