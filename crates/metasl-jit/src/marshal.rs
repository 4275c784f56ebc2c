//! Values in and out of the byte blocks compiled code reads and writes ([`metasl_codegen::layout`]),
//! and the aligned [`Buffer`] that holds a block.

use metasl_codegen::layout::{array_stride, field_offset, size_align};
use metasl_ir::{Module, Scalar, Type};
use metasl_runtime::TextureHandle;
use metasl_value::Value;

fn put<const N: usize>(buf: &mut [u8], off: usize, bytes: [u8; N]) {
    if let Some(dst) = buf.get_mut(off..off + N) {
        dst.copy_from_slice(&bytes);
    }
}

fn get<const N: usize>(buf: &[u8], off: usize) -> [u8; N] {
    let mut out = [0u8; N];
    if let Some(src) = buf.get(off..off + N) {
        out.copy_from_slice(src);
    }
    out
}

/// Writes `v` (of type `ty`) at `off`. Shapes that do not match the type write zero lanes.
pub fn write_value(m: &Module, buf: &mut [u8], off: usize, ty: &Type, v: &Value) {
    match ty {
        Type::Struct(id) => {
            let items: &[Value] = match v {
                Value::Struct(items) => items,
                _ => &[],
            };
            for (k, f) in m.structs[id.index()].fields.iter().enumerate() {
                let fo = off + field_offset(m, ty, k as u32) as usize;
                match items.get(k) {
                    Some(x) => write_value(m, buf, fo, &f.ty, x),
                    None => write_value(m, buf, fo, &f.ty, &Value::zero(&f.ty, m)),
                }
            }
        }
        Type::Array(elem, Some(n)) => {
            let stride = array_stride(m, elem) as usize;
            let items: &[Value] = match v {
                Value::Array(items) => items,
                _ => &[],
            };
            for i in 0..*n as usize {
                let eo = off + i * stride;
                match items.get(i) {
                    Some(x) => write_value(m, buf, eo, elem, x),
                    None => write_value(m, buf, eo, elem, &Value::zero(elem, m)),
                }
            }
        }
        Type::Array(_, None) | Type::Void | Type::String => {}
        Type::Texture(_) => {
            let h = match v {
                Value::Texture(h) => h.0,
                _ => 0,
            };
            put(buf, off, h.to_le_bytes());
        }
        Type::BsdfComponents => {
            let x = match v {
                Value::BsdfComponents(b) => *b,
                Value::Int(i) => *i as u32,
                _ => 0,
            };
            put(buf, off, x.to_le_bytes());
        }
        Type::Enum(_) => {
            let x = if let Value::Int(i) = v { *i } else { 0 };
            put(buf, off, x.to_le_bytes());
        }
        _ => {
            let s = ty.scalar().unwrap_or(Scalar::Float);
            let n = ty.component_count().unwrap_or(1) as usize;
            for i in 0..n {
                match s {
                    Scalar::Bool => {
                        let b = match v {
                            Value::Bool(b) => *b,
                            Value::Bools(bs) => bs.get(i).copied().unwrap_or(false),
                            _ => false,
                        };
                        put(buf, off + 4 * i, u32::from(b).to_le_bytes());
                    }
                    Scalar::Int => {
                        let x = match v {
                            Value::Int(x) => *x,
                            Value::Ints(xs) => xs.get(i).copied().unwrap_or(0),
                            _ => 0,
                        };
                        put(buf, off + 4 * i, x.to_le_bytes());
                    }
                    Scalar::Float | Scalar::Half => {
                        let x = match v {
                            Value::Float(x) => *x,
                            Value::Floats(xs) => xs.get(i).copied().unwrap_or(0.0),
                            _ => 0.0,
                        };
                        put(buf, off + 4 * i, x.to_le_bytes());
                    }
                    Scalar::Double => {
                        let x = match v {
                            Value::Double(x) => *x,
                            Value::Doubles(xs) => xs.get(i).copied().unwrap_or(0.0),
                            _ => 0.0,
                        };
                        put(buf, off + 8 * i, x.to_le_bytes());
                    }
                }
            }
        }
    }
}

/// Reads a value of type `ty` at `off`.
pub fn read_value(m: &Module, buf: &[u8], off: usize, ty: &Type) -> Value {
    match ty {
        Type::Struct(id) => Value::Struct(
            m.structs[id.index()]
                .fields
                .iter()
                .enumerate()
                .map(|(k, f)| {
                    read_value(m, buf, off + field_offset(m, ty, k as u32) as usize, &f.ty)
                })
                .collect(),
        ),
        Type::Array(elem, Some(n)) => {
            let stride = array_stride(m, elem) as usize;
            Value::Array(
                (0..*n as usize)
                    .map(|i| read_value(m, buf, off + i * stride, elem))
                    .collect(),
            )
        }
        Type::Array(_, None) | Type::Void => Value::Struct(Vec::new()),
        Type::String => Value::String(String::new()),
        Type::Texture(_) => Value::Texture(TextureHandle(u32::from_le_bytes(get(buf, off)))),
        Type::BsdfComponents => Value::BsdfComponents(u32::from_le_bytes(get(buf, off))),
        Type::Enum(_) => Value::Int(i32::from_le_bytes(get(buf, off))),
        _ => {
            let s = ty.scalar().unwrap_or(Scalar::Float);
            let n = ty.component_count().unwrap_or(1) as usize;
            let scalar = ty.is_scalar();
            match s {
                Scalar::Bool => {
                    let v: Vec<bool> = (0..n)
                        .map(|i| u32::from_le_bytes(get(buf, off + 4 * i)) != 0)
                        .collect();
                    if scalar {
                        Value::Bool(v[0])
                    } else {
                        Value::Bools(v)
                    }
                }
                Scalar::Int => {
                    let v: Vec<i32> = (0..n)
                        .map(|i| i32::from_le_bytes(get(buf, off + 4 * i)))
                        .collect();
                    if scalar {
                        Value::Int(v[0])
                    } else {
                        Value::Ints(v)
                    }
                }
                Scalar::Float | Scalar::Half => {
                    let v: Vec<f32> = (0..n)
                        .map(|i| f32::from_le_bytes(get(buf, off + 4 * i)))
                        .collect();
                    if scalar {
                        Value::Float(v[0])
                    } else {
                        Value::Floats(v)
                    }
                }
                Scalar::Double => {
                    let v: Vec<f64> = (0..n)
                        .map(|i| f64::from_le_bytes(get(buf, off + 8 * i)))
                        .collect();
                    if scalar {
                        Value::Double(v[0])
                    } else {
                        Value::Doubles(v)
                    }
                }
            }
        }
    }
}

/// Bytes a value of `ty` takes (for sizing host-side array buffers).
pub fn byte_size(m: &Module, ty: &Type) -> usize {
    size_align(m, ty).0 as usize
}

/// 8-byte aligned scratch memory for a block.
#[derive(Clone, Debug)]
pub(crate) struct Buffer(pub(crate) Vec<u64>);

impl Buffer {
    pub(crate) fn new(size: u32) -> Buffer {
        Buffer(vec![0u64; (size as usize).div_ceil(8).max(2)])
    }
    #[inline]
    pub(crate) fn bytes(&self) -> &[u8] {
        bytemuck::cast_slice(&self.0)
    }
    #[inline]
    pub(crate) fn bytes_mut(&mut self) -> &mut [u8] {
        bytemuck::cast_slice_mut(&mut self.0)
    }
    #[inline]
    pub(crate) fn ptr(&mut self) -> *mut u8 {
        self.0.as_mut_ptr().cast()
    }
}
