//! Places (l-values) and member/index reads: locals and writable shader variables, fields,
//! elements and swizzles of them, with the writability rules; reads of `a.b` and `a[i]` go through
//! a place when the base is a variable and work on the value otherwise.

use super::expressions::BUILTIN_CONSTANTS;
use super::{FnLower, PlaceResult, Typed};
use crate::context::{is_reserved_global, suggest};
use metasl_diagnostics::{Diagnostic, Span};
use metasl_ir::{
    Builtin, Expr, ExprId, Literal, Place, Projection, Scalar, StateVar, Type, VarRole,
};
use metasl_syntax::ast;

impl FnLower<'_> {
    /// An l-value: a local, a writable shader variable, or a field/element/swizzle of one.
    pub(super) fn place(&mut self, e: &ast::Expr, what: &str) -> Option<(Place, Type)> {
        match self.place_inner(e, Some(what)) {
            PlaceResult::Place(p, t) => Some((p, t)),
            PlaceResult::Failed => None,
            PlaceResult::NotPlace => {
                self.error(
                    Diagnostic::error(
                        format!("cannot assign to this expression with {what}"),
                        e.span,
                    )
                    .with_span_label("not a variable, field, element or swizzle of one"),
                );
                None
            }
        }
    }

    /// `write`: `Some(operation)` when the place is written (then read-only roots are errors).
    pub(super) fn place_inner(&mut self, e: &ast::Expr, write: Option<&str>) -> PlaceResult {
        use ast::ExprKind as K;
        match &e.kind {
            K::Name(id) => {
                if let Some(b) = self.lookup_local(&id.name).cloned() {
                    if b.poisoned {
                        return PlaceResult::Failed;
                    }
                    if b.is_const
                        && let Some(w) = write
                    {
                        self.error(
                            Diagnostic::error(
                                format!("cannot modify constant `{}` with {w}", id.name),
                                e.span,
                            )
                            .with_span_label("declared `const`"),
                        );
                        return PlaceResult::Failed;
                    }
                    if b.ty.is_unsized_array()
                        && let Some(w) = write
                    {
                        // The elements are the caller's: compiled code reads them in place.
                        self.error(
                            Diagnostic::error(
                                format!(
                                    "cannot modify unsized array parameter `{}` with {w}",
                                    id.name
                                ),
                                e.span,
                            )
                            .with_span_label("unsized array parameters are read-only")
                            .with_note(
                                "copy the elements into a local array of a fixed size first",
                            ),
                        );
                        return PlaceResult::Failed;
                    }
                    return PlaceResult::Place(Place::local(b.id), b.ty);
                }
                if let Some((v, ty, role)) = self.shader_var(&id.name) {
                    if !self.default_may_read(id, v, role) {
                        return PlaceResult::Failed;
                    }
                    if role == VarRole::Input
                        && let Some(w) = write
                    {
                        self.error(
                            Diagnostic::error(
                                format!("cannot modify shader input `{}` with {w}", id.name),
                                e.span,
                            )
                            .with_span_label("inputs are read-only")
                            .with_note("copy it into a local variable first"),
                        );
                        return PlaceResult::Failed;
                    }
                    return PlaceResult::Place(Place::shader_var(v), ty);
                }
                if let Some(w) = write {
                    if self.cx.globals.contains_key(&id.name)
                        || is_reserved_global(&id.name)
                        || BUILTIN_CONSTANTS.contains(&id.name.as_str())
                    {
                        self.error(
                            Diagnostic::error(
                                format!("cannot modify constant `{}` with {w}", id.name),
                                e.span,
                            )
                            .with_span_label("a global constant"),
                        );
                        return PlaceResult::Failed;
                    }
                    if let Some(sv) = StateVar::from_name(&id.name) {
                        let ty = self.tn(&sv.ty());
                        let elem = match sv.ty() {
                            Type::Array(e, _) => Some(self.tn(&e)),
                            _ => None,
                        };
                        let hint = match elem {
                            Some(e) => format!(
                                "copy it into a local to change it: `{e} v = {}[0];`",
                                id.name
                            ),
                            None => format!(
                                "copy it into a local to change it: `{ty} v = {0};` (a local may take its name: `{ty} {0} = {0};` hides the state variable from there on)",
                                id.name
                            ),
                        };
                        self.error(
                            Diagnostic::error(
                                format!("cannot modify state variable `{}` with {w}", id.name),
                                e.span,
                            )
                            .with_span_label("state variables are read-only")
                            .with_note(hint),
                        );
                        return PlaceResult::Failed;
                    }
                    if self.cx.functions.contains_key(&id.name)
                        || Builtin::from_name(&id.name).is_some()
                    {
                        return PlaceResult::NotPlace;
                    }
                    self.unknown_name(id);
                    return PlaceResult::Failed;
                }
                PlaceResult::NotPlace
            }
            K::State(id) => {
                if let Some(w) = write {
                    self.error(
                        Diagnostic::error(
                            format!("cannot modify `state::{}` with {w}", id.name),
                            e.span,
                        )
                        .with_span_label("state variables are read-only"),
                    );
                    return PlaceResult::Failed;
                }
                PlaceResult::NotPlace
            }
            K::Member(base, field) => {
                let (mut place, bty) = match self.place_inner(base, write) {
                    PlaceResult::Place(p, t) => (p, t),
                    other => return other,
                };
                match &bty {
                    Type::Struct(sid) => {
                        let def = &self.cx.module.structs[sid.index()];
                        match def.fields.iter().position(|f| f.name == field.name) {
                            Some(k) => {
                                let ty = def.fields[k].ty.clone();
                                if matches!(place.path.last(), Some(Projection::Swizzle(_))) {
                                    return PlaceResult::NotPlace;
                                }
                                place.path.push(Projection::Field(k as u32));
                                PlaceResult::Place(place, ty)
                            }
                            None => {
                                self.unknown_field(&bty, field);
                                PlaceResult::Failed
                            }
                        }
                    }
                    t if t.is_scalar()
                        || matches!(t, Type::Vector(..) | Type::Color | Type::Color3) =>
                    {
                        let lanes = match swizzle_lanes(&field.name, t) {
                            Ok(l) => l,
                            Err(msg) => {
                                self.bad_member(t, field, msg);
                                return PlaceResult::Failed;
                            }
                        };
                        let s = t.scalar().unwrap_or(Scalar::Float);
                        let composed = matches!(place.path.last(), Some(Projection::Swizzle(_)));
                        let lanes = match place.path.last() {
                            Some(Projection::Swizzle(prev)) => {
                                let composed: Vec<u8> =
                                    lanes.iter().map(|&l| prev[l as usize]).collect();
                                place.path.pop();
                                composed
                            }
                            _ => lanes,
                        };
                        if let Some(w) = write {
                            let mut sorted = lanes.clone();
                            sorted.sort();
                            sorted.dedup();
                            if sorted.len() != lanes.len() {
                                self.error(
                                    Diagnostic::error(format!("swizzle `.{}` repeats a component and cannot be written with {w}", field.name), field.span)
                                        .with_span_label("each component may be written once"),
                                );
                                return PlaceResult::Failed;
                            }
                        }
                        let ty = metasl_ir::swizzle_type(t, s, lanes.len());
                        // `x.x` of a scalar variable is the variable itself; after a swizzle the
                        // composed lanes index the underlying vector and stay a swizzle.
                        if t.is_scalar() && lanes == [0] && !composed {
                            return PlaceResult::Place(place, ty);
                        }
                        place.path.push(Projection::Swizzle(lanes));
                        PlaceResult::Place(place, ty)
                    }
                    // `a.count` is a value, not a place: `access` reads it.
                    Type::Array(..) if field.name == "count" => match write {
                        Some(w) => {
                            self.error(
                                Diagnostic::error(
                                    format!("cannot modify `.count` of an array with {w}"),
                                    field.span,
                                )
                                .with_span_label("the length of an array is read-only")
                                .with_note(
                                    "keep the number of elements used in a local `int` instead",
                                ),
                            );
                            PlaceResult::Failed
                        }
                        None => PlaceResult::NotPlace,
                    },
                    t => {
                        let t = t.clone();
                        self.bad_member(&t, field, String::new());
                        PlaceResult::Failed
                    }
                }
            }
            K::Index(base, index) => {
                let (mut place, bty) = match self.place_inner(base, write) {
                    PlaceResult::Place(p, t) => (p, t),
                    other => return other,
                };
                if matches!(place.path.last(), Some(Projection::Swizzle(_))) {
                    return PlaceResult::NotPlace;
                }
                let Some(ety) = self.index_type(&bty, base.span) else {
                    return PlaceResult::Failed;
                };
                let Some(ix) = self.index_value(index, &bty) else {
                    return PlaceResult::Failed;
                };
                place.path.push(Projection::Index(ix));
                PlaceResult::Place(place, ety)
            }
            _ => PlaceResult::NotPlace,
        }
    }

    fn unknown_field(&mut self, ty: &Type, field: &ast::Ident) {
        let Type::Struct(sid) = ty else { return };
        let def = &self.cx.module.structs[sid.index()];
        let mut d = Diagnostic::error(
            format!("struct `{}` has no field `{}`", def.name, field.name),
            field.span,
        )
        .with_span_label("unknown field");
        if let Some(s) = suggest(&field.name, def.fields.iter().map(|f| f.name.as_str())) {
            d = d.with_note(format!("did you mean `{s}`?"));
        }
        self.error(d);
    }

    fn bad_member(&mut self, ty: &Type, field: &ast::Ident, msg: String) {
        let t = self.tn(ty);
        let msg = if msg.is_empty() {
            format!("`{t}` has no field or component `{}`", field.name)
        } else {
            msg
        };
        let mut d = Diagnostic::error(msg, field.span).with_span_label(format!("on a `{t}`"));
        if matches!(ty, Type::Array(..)) {
            d = d.with_note("an array has one member, its length: write `.count`");
        }
        self.error(d);
    }

    fn index_type(&mut self, bty: &Type, span: Span) -> Option<Type> {
        match bty {
            Type::Array(e, _) => Some((**e).clone()),
            Type::Vector(s, _) => Some(Type::Scalar(*s)),
            Type::Color | Type::Color3 => Some(Type::FLOAT),
            Type::Matrix(s, _, c) => Some(Type::Vector(*s, *c)),
            other => {
                let t = self.tn(other);
                self.error(
                    Diagnostic::error(format!("cannot index a value of type `{t}`"), span)
                        .with_span_label("not an array, vector or matrix"),
                );
                None
            }
        }
    }

    fn index_value(&mut self, index: &ast::Expr, bty: &Type) -> Option<ExprId> {
        let v = self.expr(index)?;
        let ix = match &v.1 {
            Type::Scalar(Scalar::Int) => v.0,
            Type::Enum(_) => self.convert(v.clone(), &Type::INT),
            other => {
                let t = self.tn(other);
                self.error(
                    Diagnostic::error(
                        format!("an index must be an `int`, found `{t}`"),
                        index.span,
                    )
                    .with_span_label("not an int"),
                );
                return None;
            }
        };
        // A constant index that is out of range is almost surely a mistake (it would read zero).
        let len = match bty {
            Type::Array(_, Some(n)) => Some(i64::from(*n)),
            Type::Vector(_, n) => Some(i64::from(*n)),
            Type::Color => Some(4),
            Type::Color3 => Some(3),
            Type::Matrix(_, r, _) => Some(i64::from(*r)),
            _ => None,
        };
        if let (Some(n), Some(k)) = (len, crate::consts::fold_int(index, self.cx))
            && !(0..n).contains(&k)
        {
            let t = self.tn(bty);
            self.error(
                Diagnostic::error(format!("index {k} is out of bounds for `{t}`"), index.span)
                    .with_span_label(format!("valid indices are 0 to {}", n - 1)),
            );
            return None;
        }
        Some(ix)
    }

    /// Reads of `a.b`, `a[i]`: through a place when the base is a variable, else on the value.
    pub(super) fn access(&mut self, e: &ast::Expr) -> Option<Typed> {
        match self.place_inner(e, None) {
            PlaceResult::Place(p, ty) => {
                return Some((self.push(Expr::Load(p), ty.clone(), e.span), ty));
            }
            PlaceResult::Failed => return None,
            PlaceResult::NotPlace => {}
        }
        match &e.kind {
            ast::ExprKind::Member(base, field) => {
                let b = self.expr(base)?;
                match &b.1 {
                    Type::Struct(sid) => {
                        let def = &self.cx.module.structs[sid.index()];
                        match def.fields.iter().position(|f| f.name == field.name) {
                            Some(k) => {
                                let ty = def.fields[k].ty.clone();
                                Some((
                                    self.push(
                                        Expr::Field {
                                            base: b.0,
                                            field: k as u32,
                                        },
                                        ty.clone(),
                                        e.span,
                                    ),
                                    ty,
                                ))
                            }
                            None => {
                                let t = b.1.clone();
                                self.unknown_field(&t, field);
                                None
                            }
                        }
                    }
                    t if t.is_scalar()
                        || matches!(t, Type::Vector(..) | Type::Color | Type::Color3) =>
                    {
                        let t = t.clone();
                        let lanes = match swizzle_lanes(&field.name, &t) {
                            Ok(l) => l,
                            Err(msg) => {
                                self.bad_member(&t, field, msg);
                                return None;
                            }
                        };
                        let ty = metasl_ir::swizzle_type(
                            &t,
                            t.scalar().unwrap_or(Scalar::Float),
                            lanes.len(),
                        );
                        Some((
                            self.push(Expr::Swizzle { base: b.0, lanes }, ty.clone(), e.span),
                            ty,
                        ))
                    }
                    // A sized array's length is a constant (the array is not evaluated); an
                    // unsized one's is read where the array is.
                    Type::Array(_, n) if field.name == "count" => {
                        let kind = match n {
                            Some(n) => Expr::Literal(Literal::Int(*n as i32)),
                            None => Expr::ArrayLength { array: b.0 },
                        };
                        Some((self.push(kind, Type::INT, e.span), Type::INT))
                    }
                    t => {
                        let t = t.clone();
                        self.bad_member(&t, field, String::new());
                        None
                    }
                }
            }
            ast::ExprKind::Index(base, index) => {
                let b = self.expr(base)?;
                let ety = self.index_type(&b.1, base.span)?;
                let ix = self.index_value(index, &b.1)?;
                Some((
                    self.push(
                        Expr::Index {
                            base: b.0,
                            index: ix,
                        },
                        ety.clone(),
                        e.span,
                    ),
                    ety,
                ))
            }
            _ => None,
        }
    }
}

fn swizzle_lanes(name: &str, ty: &Type) -> Result<Vec<u8>, String> {
    let count = ty.component_count().unwrap_or(1) as u8;
    let xyzw = "xyzw";
    let rgba = "rgba";
    if name.len() > 4 {
        return Err(format!("swizzle `.{name}` has more than 4 components"));
    }
    let set = if name.chars().all(|c| xyzw.contains(c)) {
        xyzw
    } else if name.chars().all(|c| rgba.contains(c)) {
        rgba
    } else if name.chars().all(|c| xyzw.contains(c) || rgba.contains(c)) {
        return Err(format!("swizzle `.{name}` mixes `xyzw` and `rgba` letters"));
    } else {
        return Err(String::new());
    };
    let mut lanes = Vec::new();
    for c in name.chars() {
        let lane = set.find(c).unwrap_or(0) as u8;
        if lane >= count {
            return Err(format!(
                "swizzle `.{name}` is out of range for `{ty}` ({count} components)"
            ));
        }
        lanes.push(lane);
    }
    Ok(lanes)
}
