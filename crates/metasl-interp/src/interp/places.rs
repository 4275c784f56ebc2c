//! Places: a `Place` of the IR resolved to a root and a path of concrete steps once, then read or
//! written in place (elements of large arrays are not copied), with the out-of-bounds rules of dialect
//! section 10 (a read gives zero, a write is dropped); and `Expr::Convert` of values between types
//! (`Interpreter::convert`).

use super::{Frame, InterpError, Interpreter, R, Step, to_spectrum};
use crate::lanes::{Lanes, ValueExt};
use metasl_ir::{FunctionKind, Place, PlaceRoot, Projection, Scalar, Type};
use metasl_runtime::spectrum;
use metasl_value::Value;
use metasl_value::plan::runtime_texture_kind;

impl<'m> Interpreter<'m> {
    pub(super) fn resolve(&self, fr: &mut Frame<'_>, p: &Place) -> R<(PlaceRoot, Vec<Step>)> {
        let mut steps = Vec::with_capacity(p.path.len());
        for proj in &p.path {
            steps.push(match proj {
                Projection::Field(k) => Step::Field(*k as usize),
                Projection::Index(e) => Step::Index(self.eval(fr, *e)?.i()),
                Projection::Swizzle(l) => Step::Swizzle(l.clone()),
            });
        }
        Ok((p.root, steps))
    }

    pub(super) fn root_type<'f>(&self, fr: &Frame<'f>, root: PlaceRoot) -> &'f Type
    where
        'm: 'f,
    {
        match root {
            PlaceRoot::Local(l) => &fr.f.locals[l.index()].ty,
            PlaceRoot::ShaderVar(v) => {
                let FunctionKind::Method(s) = fr.f.kind else {
                    unreachable!("validated IR")
                };
                &self.m.shaders[s.index()].vars[v.index()].ty
            }
        }
    }

    pub(super) fn root_value<'a>(&self, fr: &'a mut Frame<'_>, root: PlaceRoot) -> &'a mut Value {
        match root {
            PlaceRoot::Local(l) => &mut fr.locals[l.index()],
            PlaceRoot::ShaderVar(v) => {
                &mut fr
                    .shader
                    .as_mut()
                    .expect("validated IR: method has an instance")
                    .1[v.index()]
            }
        }
    }

    /// The static type of a place (index expressions are not evaluated).
    pub(crate) fn place_type(&self, fr: &Frame<'_>, p: &Place) -> Type {
        let mut ty = self.root_type(fr, p.root).clone();
        for proj in &p.path {
            let step = match proj {
                Projection::Field(k) => Step::Field(*k as usize),
                Projection::Index(_) => Step::Index(0),
                Projection::Swizzle(l) => Step::Swizzle(l.clone()),
            };
            ty = self.step_type(&ty, &step);
        }
        ty
    }

    /// The type one step below `ty`.
    pub(super) fn step_type(&self, ty: &Type, step: &Step) -> Type {
        match (ty, step) {
            (Type::Struct(id), Step::Field(k)) => self.m.structs[id.index()].fields[*k].ty.clone(),
            (Type::Array(e, _), Step::Index(_)) => (**e).clone(),
            (Type::Matrix(s, _, c), Step::Index(_)) => Type::Vector(*s, *c),
            (_, Step::Index(_)) => Type::Scalar(ty.scalar().expect("validated IR")),
            (_, Step::Swizzle(l)) => {
                Type::vector(ty.scalar().expect("validated IR"), l.len() as u8)
            }
            _ => unreachable!("validated IR: {step:?} of {ty}"),
        }
    }

    /// The value one step below `v` (of type `ty`); `None` when an index is out of bounds.
    pub(super) fn child(&self, v: &Value, ty: &Type, step: &Step) -> Option<Value> {
        match (v, step) {
            (Value::Struct(fs), Step::Field(k)) => fs.get(*k).cloned(),
            (Value::Array(items), Step::Index(i)) => {
                usize::try_from(*i).ok().and_then(|i| items.get(i)).cloned()
            }
            (_, Step::Index(i)) => {
                let i = usize::try_from(*i).ok()?;
                let lanes = v.lanes();
                match ty {
                    Type::Matrix(_, r, c) => {
                        let (r, c) = (usize::from(*r), usize::from(*c));
                        (i < r).then(|| {
                            lanes
                                .select(&(i * c..i * c + c).collect::<Vec<_>>())
                                .into_value(&self.step_type(ty, step))
                        })
                    }
                    _ => (i < lanes.len())
                        .then(|| lanes.select(&[i]).into_value(&self.step_type(ty, step))),
                }
            }
            (_, Step::Swizzle(l)) => {
                let idx: Vec<usize> = l.iter().map(|&x| usize::from(x)).collect();
                Some(v.lanes().select(&idx).into_value(&self.step_type(ty, step)))
            }
            _ => unreachable!("validated IR: {step:?} of {v:?}"),
        }
    }

    /// Stores `c` one step below `v`; out-of-bounds indices drop the write.
    pub(super) fn set_child(&self, v: &mut Value, ty: &Type, step: &Step, c: Value) {
        match (v, step) {
            (Value::Struct(fs), Step::Field(k)) => fs[*k] = c,
            (Value::Array(items), Step::Index(i)) => {
                if let Some(slot) = usize::try_from(*i).ok().and_then(|i| items.get_mut(i)) {
                    *slot = c;
                }
            }
            (v, step) => {
                let positions: Vec<usize> = match (ty, step) {
                    (Type::Matrix(_, r, cols), Step::Index(i)) => match usize::try_from(*i) {
                        Ok(i) if i < usize::from(*r) => {
                            (i * usize::from(*cols)..(i + 1) * usize::from(*cols)).collect()
                        }
                        _ => return,
                    },
                    (_, Step::Index(i)) => match usize::try_from(*i) {
                        Ok(i) if i < ty.component_count().unwrap_or(0) as usize => vec![i],
                        _ => return,
                    },
                    (_, Step::Swizzle(l)) => l.iter().map(|&x| usize::from(x)).collect(),
                    _ => unreachable!("validated IR"),
                };
                let new = c.lanes();
                let mut lanes = v.lanes();
                match (&mut lanes, new) {
                    (Lanes::B(a), Lanes::B(b)) => {
                        positions.iter().zip(b).for_each(|(&p, x)| a[p] = x)
                    }
                    (Lanes::I(a), Lanes::I(b)) => {
                        positions.iter().zip(b).for_each(|(&p, x)| a[p] = x)
                    }
                    (Lanes::F(a), Lanes::F(b)) => {
                        positions.iter().zip(b).for_each(|(&p, x)| a[p] = x)
                    }
                    (Lanes::D(a), Lanes::D(b)) => {
                        positions.iter().zip(b).for_each(|(&p, x)| a[p] = x)
                    }
                    _ => unreachable!("validated IR: lane kinds agree"),
                }
                *v = lanes.into_value(ty);
            }
        }
    }

    /// The value a shader variable or local holds, for reading.
    pub(super) fn root_ref<'a>(&self, fr: &'a Frame<'_>, root: PlaceRoot) -> &'a Value {
        match root {
            PlaceRoot::Local(l) => &fr.locals[l.index()],
            PlaceRoot::ShaderVar(v) => {
                &fr.shader
                    .as_ref()
                    .expect("validated IR: method has an instance")
                    .1[v.index()]
            }
        }
    }

    /// The type of the field or element one step below a value of type `ty`, for the steps that reach
    /// a value held in its own right (a struct's field, an array's element); `None` for lane steps.
    pub(super) fn member_type<'t>(&self, ty: &'t Type, step: &Step) -> Option<&'t Type>
    where
        'm: 't,
    {
        match (ty, step) {
            (Type::Struct(id), Step::Field(k)) => Some(&self.m.structs[id.index()].fields[*k].ty),
            (Type::Array(e, _), Step::Index(_)) => Some(e),
            _ => None,
        }
    }

    /// Reads a place. Fields and elements are followed by reference, so reading one element of an
    /// array copies that element, not the array; only lane steps (vector indices, swizzles) below
    /// that work on a copy, of a small value.
    pub(super) fn read(
        &self,
        fr: &mut Frame<'_>,
        root: PlaceRoot,
        steps: &[Step],
        result_ty: &Type,
    ) -> Value {
        let mut ty = self.root_type(fr, root);
        let mut v = self.root_ref(fr, root);
        let mut rest = steps;
        while let Some((s, more)) = rest.split_first() {
            let Some(member_ty) = self.member_type(ty, s) else {
                break;
            };
            let member = match (v, s) {
                (Value::Struct(fs), Step::Field(k)) => fs.get(*k),
                (Value::Array(items), Step::Index(i)) => {
                    usize::try_from(*i).ok().and_then(|i| items.get(i))
                }
                _ => unreachable!("validated IR: {s:?} of {ty}"),
            };
            let Some(member) = member else {
                return Value::zero(result_ty, self.m);
            };
            (ty, v, rest) = (member_ty, member, more);
        }
        let mut ty = ty.clone();
        let mut v = v.clone();
        for s in rest {
            match self.child(&v, &ty, s) {
                Some(c) => v = c,
                None => return Value::zero(result_ty, self.m),
            }
            ty = self.step_type(&ty, s);
        }
        v
    }

    /// The value a place holds when it is a variable, or a field or element of one (followed by
    /// reference); `None` for lane steps and out-of-bounds indices.
    pub(super) fn read_ref<'a>(
        &self,
        fr: &'a Frame<'_>,
        root: PlaceRoot,
        steps: &[Step],
    ) -> Option<&'a Value> {
        let mut v = self.root_ref(fr, root);
        for s in steps {
            v = match (v, s) {
                (Value::Struct(fs), Step::Field(k)) => fs.get(*k)?,
                (Value::Array(items), Step::Index(i)) => items.get(usize::try_from(*i).ok()?)?,
                _ => return None,
            };
        }
        Some(v)
    }

    /// Writes a place: fields and elements are reached by reference (writing one element of an array
    /// touches that element only); lane steps below them update a copy of the small value holding the
    /// lanes. An index out of bounds drops the write.
    pub(super) fn write(&self, fr: &mut Frame<'_>, root: PlaceRoot, steps: &[Step], new: Value) {
        let mut ty = self.root_type(fr, root);
        let mut v = self.root_value(fr, root);
        let mut rest = steps;
        while let Some((s, more)) = rest.split_first() {
            let Some(member_ty) = self.member_type(ty, s) else {
                break;
            };
            let member = match (v, s) {
                (Value::Struct(fs), Step::Field(k)) => &mut fs[*k],
                (Value::Array(items), Step::Index(i)) => {
                    match usize::try_from(*i).ok().and_then(|i| items.get_mut(i)) {
                        Some(item) => item,
                        None => return,
                    }
                }
                (_, s) => unreachable!("validated IR: {s:?} of {ty}"),
            };
            (ty, v, rest) = (member_ty, member, more);
        }
        let ty = ty.clone();
        self.write_at(v, &ty, rest, new);
    }

    pub(super) fn write_at(&self, v: &mut Value, ty: &Type, steps: &[Step], new: Value) {
        let Some((first, rest)) = steps.split_first() else {
            *v = new;
            return;
        };
        let Some(mut c) = self.child(v, ty, first) else {
            return;
        };
        self.write_at(&mut c, &self.step_type(ty, first), rest, new);
        self.set_child(v, ty, first, c);
    }

    /// `Expr::Convert` from `from` to `to`.
    pub(crate) fn convert(&self, v: Value, from: &Type, to: &Type) -> R<Value> {
        if from == to {
            return Ok(v);
        }
        Ok(match (from, to) {
            (Type::Array(..), Type::Array(..)) => v,
            (Type::Scalar(Scalar::Int), Type::Enum(_)) => v,
            (Type::Scalar(Scalar::Int), Type::BsdfComponents) => {
                Value::BsdfComponents(v.i() as u32)
            }
            (Type::String, Type::Texture(kind)) => {
                let Value::String(name) = v else {
                    unreachable!("validated IR")
                };
                if name.is_empty() {
                    return Ok(Value::Texture(metasl_runtime::TextureHandle::UNBOUND));
                }
                let handle = self
                    .textures
                    .borrow_mut()
                    .load(&name, runtime_texture_kind(*kind), &Default::default())
                    .map_err(|e| InterpError::Texture(e.to_string()))?;
                Value::Texture(handle)
            }
            (_, Type::Spectrum) if from.is_color() => {
                let c = v.floats();
                Value::Floats(spectrum::from_color3(c[0], c[1], c[2]).samples.to_vec())
            }
            (Type::Spectrum, _) => {
                let s = to_spectrum(&v);
                let c = spectrum::to_color3(&s);
                let mut lanes = vec![c.r, c.g, c.b];
                if *to == Type::Color {
                    lanes.push(1.0);
                }
                Value::Floats(lanes)
            }
            _ => {
                let n = to.component_count().expect("validated IR: lane conversion") as usize;
                let kind = to.scalar().expect("validated IR: lane conversion");
                v.lanes().convert(kind).broadcast(n).into_value(to)
            }
        })
    }
}
