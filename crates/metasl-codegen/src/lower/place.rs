//! Places: resolving a [`Place`] to a [`Loc`] (a base in variables, constants or memory, and the
//! selected lanes), reading and writing it with bounds checks (out-of-bounds reads give zero, writes are
//! dropped), and fields and indices of values.

use crate::error::Result;
use crate::layout::{
    Lanes, array_stride, field_offset, flat_lanes, is_flat, lane_count, lane_offsets,
};
use cranelift_codegen::ir::condcodes::IntCC;
use cranelift_codegen::ir::{InstBuilder, MemFlagsData, Value, types};
use cranelift_module::Module;
use metasl_ir::{
    Expr, ExprId, Function, FunctionKind, Literal, Module as IrModule, Place, PlaceRoot,
    Projection, Scalar, Type,
};
use smallvec::{SmallVec, smallvec};

use crate::abi::instance_layout;
use crate::lower::quad::PerLaneSource;
use crate::lower::values::{LaneIndices, LaneValues, LaneVars, Slot, Val, lane_kind_of};
use crate::lower::{Lower, unsupported};

/// A resolved place: a base and, within a flat base, the selected lanes (alternatives guarded by
/// conditions when an index is dynamic; no alternative matching means out of bounds).
pub(super) struct Loc {
    pub(super) base: LocBase,
    pub(super) alts: SmallVec<[(Option<Value>, LaneIndices); 1]>,
    pub(super) ty: Type,
}

pub(super) enum LocBase {
    /// Lanes of a flat local.
    Vars(LaneVars),
    /// Lanes of a folded (specialised) input: constants defined in the entry block, read-only.
    Consts(LaneValues, Lanes),
    /// A flat value in memory (loaded whole, written back whole), valid when `valid` holds.
    FlatMem {
        addr: Value,
        ty: Type,
        valid: Option<Value>,
    },
    /// A non-flat value in memory.
    AggMem {
        addr: Value,
        ty: Type,
        valid: Option<Value>,
    },
    /// An unsized array.
    Unsized { addr: Value, len: Value, elem: Type },
    /// Quad kernels: an element picked by a per-lane index, so at a different address in each lane:
    /// lane `j`'s address (of the element in the quad layout, or in the single-point layout when
    /// `shared`: an unsized array's elements) and whether its index was in bounds.
    PerLane {
        addrs: [Value; 4],
        valids: [Value; 4],
        ty: Type,
        shared: bool,
    },
}

/// A place base in memory at `addr`: flat (loaded and stored whole) or an aggregate.
pub(super) fn mem_base(m: &IrModule, addr: Value, ty: &Type, valid: Option<Value>) -> LocBase {
    let ty = ty.clone();
    if is_flat(m, &ty) {
        LocBase::FlatMem { addr, ty, valid }
    } else {
        LocBase::AggMem { addr, ty, valid }
    }
}

impl<'a, 'b, 'c, M: Module> Lower<'a, 'b, 'c, M> {
    pub(super) fn place(&mut self, p: &Place) -> Result<Loc> {
        let m = self.ir();
        let (mut base, mut ty) = match p.root {
            PlaceRoot::Local(l) => {
                let ty = self.func().locals[l.index()].ty.clone();
                match self.frame().locals[l.index()].clone() {
                    Slot::Vars(vars) => (LocBase::Vars(vars), ty),
                    Slot::Mem(addr) => (
                        LocBase::AggMem {
                            addr,
                            ty: ty.clone(),
                            valid: None,
                        },
                        ty,
                    ),
                    Slot::Unsized { addr, len } => {
                        let Type::Array(elem, _) = &ty else {
                            return Err(unsupported("unsized non-array"));
                        };
                        (
                            LocBase::Unsized {
                                addr,
                                len,
                                elem: (**elem).clone(),
                            },
                            ty,
                        )
                    }
                }
            }
            PlaceRoot::ShaderVar(v) => {
                let FunctionKind::Method(sid) = self.func().kind else {
                    return Err(unsupported("shader variable outside a method"));
                };
                let shader = &m.shaders[sid.index()];
                let ty = shader.vars[v.index()].ty.clone();
                if let Some(Some(values)) = self.spec_inputs.get(v.index()) {
                    (LocBase::Consts(values.clone(), flat_lanes(m, &ty)), ty)
                } else if let Type::Array(elem, None) = &ty {
                    // An unsized input array: the instance block holds a pointer to the
                    // instance's elements and their count (`abi::layout`, `T[]`).
                    let layout = instance_layout(m, shader);
                    let off = layout.offsets[v.index()]
                        .checked_mul(self.scale())
                        .and_then(|o| i32::try_from(o).ok())
                        .ok_or_else(|| unsupported("instance block over 2 GiB"))?;
                    let flags = MemFlagsData::trusted();
                    let addr = self.load_block_ptr(self.instance, off);
                    let at_len = off + 8 * self.scale() as i32;
                    let len = self.b.ins().load(types::I32, flags, self.instance, at_len);
                    let elem = (**elem).clone();
                    (LocBase::Unsized { addr, len, elem }, ty)
                } else {
                    let layout = instance_layout(m, shader);
                    let off = i64::from(layout.offsets[v.index()]) * i64::from(self.scale());
                    let addr = self.b.ins().iadd_imm_s(self.instance, off);
                    (mem_base(m, addr, &ty, None), ty)
                }
            }
        };
        let mut alts: SmallVec<[(Option<Value>, LaneIndices); 1]> =
            smallvec![(None, (0..lane_count(m, &ty)).collect())];
        for proj in &p.path {
            match (&mut base, proj) {
                // Inside memory: address arithmetic until the value is flat.
                (
                    LocBase::AggMem {
                        addr,
                        ty: mty,
                        valid,
                    },
                    Projection::Field(k),
                ) => {
                    let off = field_offset(m, mty, *k) * self.scale();
                    let fty = struct_field(m, mty, *k);
                    let a = self.b.ins().iadd_imm_s(*addr, i64::from(off));
                    let v = *valid;
                    base = mem_base(m, a, &fty, v);
                    ty = fty.clone();
                    alts = smallvec![(None, (0..lane_count(m, &fty)).collect())];
                }
                (
                    LocBase::AggMem {
                        addr,
                        ty: Type::Array(elem, Some(n)),
                        valid,
                    },
                    Projection::Index(e),
                ) => {
                    let (addr, n, elem, valid) = (*addr, *n, (**elem).clone(), *valid);
                    let literal = literal_index(self.func(), *e);
                    if self.x4() && !matches!(literal, Some(k) if (0..i64::from(n)).contains(&k)) {
                        let i = self.scalar(*e)?;
                        let len = self.b.ins().iconst(types::I32, i64::from(n));
                        base = self.per_lane_element([addr; 4], None, i, len, &elem, false);
                        alts = smallvec![(None, (0..lane_count(m, &elem)).collect())];
                        ty = elem;
                        continue;
                    }
                    let (a, valid) = match literal {
                        // A literal in-bounds index: a fixed offset, nothing to check.
                        Some(k) if (0..i64::from(n)).contains(&k) => {
                            let stride = i64::from(array_stride(m, &elem) * self.scale());
                            (self.b.ins().iadd_imm_s(addr, k * stride), valid)
                        }
                        _ => {
                            let i = self.scalar(*e)?;
                            let len = self.b.ins().iconst(types::I32, i64::from(n));
                            let (a, ok) = self.element_addr(addr, i, len, &elem);
                            let valid = Some(match valid {
                                Some(v) => self.b.ins().band(v, ok),
                                None => ok,
                            });
                            (a, valid)
                        }
                    };
                    base = mem_base(m, a, &elem, valid);
                    alts = smallvec![(None, (0..lane_count(m, &elem)).collect())];
                    ty = elem;
                }
                (LocBase::Unsized { addr, len, elem }, Projection::Index(e)) if self.x4() => {
                    let (addr, len, elem) = (*addr, *len, elem.clone());
                    let i = self.scalar(*e)?;
                    let shared = self.shared_elements(len);
                    base = self.per_lane_element([addr; 4], None, i, len, &elem, shared);
                    alts = smallvec![(None, (0..lane_count(m, &elem)).collect())];
                    ty = elem;
                }
                (
                    LocBase::PerLane {
                        addrs,
                        valids,
                        ty: pty,
                        shared,
                    },
                    Projection::Field(k),
                ) if !is_flat(m, pty) => {
                    let scale = if *shared { 1 } else { 4 };
                    let off = i64::from(field_offset(m, pty, *k) * scale);
                    let fty = struct_field(m, pty, *k);
                    let (addrs, valids, shared) = (*addrs, *valids, *shared);
                    let addrs = addrs.map(|a| self.b.ins().iadd_imm_s(a, off));
                    base = LocBase::PerLane {
                        addrs,
                        valids,
                        ty: fty.clone(),
                        shared,
                    };
                    alts = smallvec![(None, (0..lane_count(m, &fty)).collect())];
                    ty = fty;
                }
                (
                    LocBase::PerLane {
                        addrs,
                        valids,
                        ty: Type::Array(elem, Some(n)),
                        shared,
                    },
                    Projection::Index(e),
                ) => {
                    let (addrs, valids, n, elem, shared) =
                        (*addrs, *valids, *n, (**elem).clone(), *shared);
                    let i = self.scalar(*e)?;
                    let len = self.b.ins().iconst(types::I32, i64::from(n));
                    base = self.per_lane_element(addrs, Some(valids), i, len, &elem, shared);
                    alts = smallvec![(None, (0..lane_count(m, &elem)).collect())];
                    ty = elem;
                }
                (LocBase::Unsized { addr, len, elem }, Projection::Index(e)) => {
                    let (addr, len, elem) = (*addr, *len, elem.clone());
                    let i = self.scalar(*e)?;
                    let (a, ok) = self.element_addr(addr, i, len, &elem);
                    base = mem_base(m, a, &elem, Some(ok));
                    alts = smallvec![(None, (0..lane_count(m, &elem)).collect())];
                    ty = elem;
                }
                // Inside a flat value: lane selection.
                (_, Projection::Field(k)) => {
                    let (start, fty) = field_lane_range(m, &ty, *k);
                    let n = lane_count(m, &fty);
                    for alt in &mut alts {
                        alt.1 = LaneIndices::from_slice(&alt.1[start..start + n]);
                    }
                    ty = fty;
                }
                (_, Projection::Swizzle(lanes)) => {
                    for alt in &mut alts {
                        alt.1 = lanes.iter().map(|&l| alt.1[l as usize]).collect();
                    }
                    ty = metasl_ir::swizzle_type(
                        &ty,
                        ty.scalar().unwrap_or(Scalar::Float),
                        lanes.len(),
                    );
                }
                (_, Projection::Index(e)) => {
                    let (count, ety) = index_parts(&ty);
                    let per = lane_count(m, &ety);
                    let literal = literal_index(self.func(), *e);
                    let i = self.scalar(*e)?;
                    let mut next = SmallVec::new();
                    for (cond, lanes) in &alts {
                        match literal {
                            Some(k) if (0..count as i64).contains(&k) => {
                                let k = k as usize;
                                next.push((
                                    *cond,
                                    LaneIndices::from_slice(&lanes[k * per..(k + 1) * per]),
                                ));
                            }
                            Some(_) => {}
                            None => {
                                for k in 0..count {
                                    let is_k = self.icmp_k(IntCC::Equal, i, k as i64);
                                    let c = match cond {
                                        Some(c) => self.b.ins().band(*c, is_k),
                                        None => is_k,
                                    };
                                    next.push((
                                        Some(c),
                                        LaneIndices::from_slice(&lanes[k * per..(k + 1) * per]),
                                    ));
                                }
                            }
                        }
                    }
                    alts = next;
                    ty = ety;
                }
            }
        }
        Ok(Loc { base, alts, ty })
    }

    /// Address of element `i` of an array of `len` elements, and whether `i` is in bounds (an
    /// out-of-bounds index addresses element 0, whose access is then masked).
    pub(super) fn element_addr(
        &mut self,
        addr: Value,
        i: Value,
        len: Value,
        elem: &Type,
    ) -> (Value, Value) {
        let stride = array_stride(self.ir(), elem);
        let ok = self.b.ins().icmp(IntCC::UnsignedLessThan, i, len);
        let zero = self.b.ins().iconst(types::I32, 0);
        let safe = self.b.ins().select(ok, i, zero);
        let wide = self.b.ins().uextend(self.ptr, safe);
        let off = self.b.ins().imul_imm_s(wide, i64::from(stride));
        (self.b.ins().iadd(addr, off), ok)
    }

    /// The flat lanes of a place's base (read whole), or `None` for aggregates.
    pub(super) fn base_lanes(&mut self, base: &LocBase) -> Result<Option<(LaneValues, Lanes)>> {
        let m = self.ir();
        Ok(match base {
            LocBase::Vars(vars) => {
                let lanes: LaneValues = vars.iter().map(|v| self.b.use_var(*v)).collect();
                let kinds = lanes
                    .iter()
                    .map(|&v| lane_kind_of(self.b.func.dfg.value_type(v)))
                    .collect();
                Some((lanes, kinds))
            }
            LocBase::Consts(values, kinds) => Some((values.clone(), kinds.clone())),
            LocBase::PerLane {
                addrs,
                valids,
                ty,
                shared,
            } if is_flat(m, ty) => {
                let lanes = self.per_lane_load(addrs, valids, ty, *shared, None)?;
                let Val::Lanes(l) = lanes else {
                    return Err(unsupported("flat load"));
                };
                Some((l, flat_lanes(m, ty)))
            }
            LocBase::FlatMem { addr, ty, .. } => {
                let Val::Lanes(l) = self.load_value(*addr, ty)? else {
                    return Err(unsupported("flat load"));
                };
                Some((l, flat_lanes(m, ty)))
            }
            _ => None,
        })
    }

    pub(super) fn read_loc(&mut self, loc: &Loc) -> Result<Val> {
        let m = self.ir();
        match &loc.base {
            LocBase::AggMem { addr, ty, valid } => {
                let v = self.load_value(*addr, ty)?;
                if let (Some(ok), Val::Mem { addr: copy, ty }) = (valid, &v) {
                    // An out-of-bounds element reads as zero.
                    let (copy, ty) = (*copy, ty.clone());
                    let (zb, done) = (self.b.create_block(), self.b.create_block());
                    self.b.ins().brif(*ok, done, &[], zb, &[]);
                    self.enter(zb);
                    self.zero_mem(copy, &ty);
                    self.b.ins().jump(done, &[]);
                    self.enter(done);
                }
                Ok(v)
            }
            LocBase::Unsized { addr, len, elem } => Ok(Val::Unsized {
                addr: *addr,
                len: *len,
                elem: elem.clone(),
            }),
            LocBase::PerLane {
                addrs,
                valids,
                ty,
                shared,
            } if !is_flat(m, ty) => {
                let (size, align) = self.mem_size_align(ty);
                let dst = self.stack_alloc(size, align)?;
                self.per_lane_load(addrs, valids, ty, *shared, Some(dst))
            }
            base => {
                let valid = match base {
                    LocBase::FlatMem { valid, .. } => *valid,
                    _ => None,
                };
                // The common case, a variable or some of its lanes with no dynamic index: just those
                // lanes (no zero defaults to merge with).
                if let ([(None, idx)], None) = (loc.alts.as_slice(), valid) {
                    return Ok(Val::Lanes(match base {
                        LocBase::Vars(vars) => {
                            idx.iter().map(|&i| self.b.use_var(vars[i])).collect()
                        }
                        LocBase::Consts(values, _) => idx.iter().map(|&i| values[i]).collect(),
                        _ => {
                            let (lanes, _) = self.base_lanes(base)?.expect("flat base");
                            idx.iter().map(|&i| lanes[i]).collect()
                        }
                    }));
                }
                let (lanes, kinds) = self.base_lanes(base)?.expect("flat base");
                let n = lane_count(m, &loc.ty);
                let out_kinds: Lanes = match loc.alts.first() {
                    Some((_, idx)) => idx.iter().map(|&i| kinds[i]).collect(),
                    None => flat_lanes(m, &loc.ty),
                };
                let mut out: LaneValues = out_kinds.iter().map(|k| self.zero_lane(*k)).collect();
                // Alternatives in reverse so the first matching one wins (they are disjoint anyway).
                for (cond, idx) in loc.alts.iter().rev() {
                    for j in 0..n {
                        let v = lanes[idx[j]];
                        out[j] = match cond {
                            Some(c) => self.select_branchless(*c, v, out[j]),
                            None => v,
                        };
                    }
                }
                if let Some(ok) = valid {
                    for (j, k) in out_kinds.iter().enumerate() {
                        let z = self.zero_lane(*k);
                        out[j] = self.b.ins().select(ok, out[j], z);
                    }
                }
                Ok(Val::Lanes(out))
            }
        }
    }

    pub(super) fn write_loc(&mut self, loc: &Loc, v: &Val) -> Result<()> {
        match &loc.base {
            LocBase::AggMem { addr, ty, valid } => {
                let (addr, ty, valid) = (*addr, ty.clone(), *valid);
                self.guarded(valid, |lw| lw.store_value(addr, &ty, v))
            }
            LocBase::Unsized { .. } => Err(unsupported("assigning to an unsized array")),
            LocBase::PerLane {
                addrs,
                valids,
                ty,
                shared,
            } if !is_flat(self.ir(), ty) => {
                let Val::Mem { addr: src, .. } = v else {
                    return Err(unsupported("storing lanes as an array"));
                };
                let (addrs, valids, ty, shared, src) = (*addrs, *valids, ty.clone(), *shared, *src);
                let all: LaneIndices = (0..lane_count(self.ir(), &ty)).collect();
                self.per_lane_store(&addrs, &valids, &ty, shared, PerLaneSource::Mem(src), &all)
            }
            LocBase::FlatMem { addr, ty, valid }
                if loc.alts.len() == 1 && loc.alts[0].0.is_none() =>
            {
                // The written lanes are known: store just those, without reading the others.
                let m = self.ir();
                let (addr, valid) = (*addr, *valid);
                let (kinds, offs) = (flat_lanes(m, ty), lane_offsets(m, ty));
                let idx = loc.alts[0].1.clone();
                let new = v.lanes().to_vec();
                self.guarded(valid, |lw| {
                    for (j, &l) in idx.iter().enumerate() {
                        lw.store_lane(kinds[l], new[j], addr, offs[l]);
                    }
                    Ok(())
                })
            }
            base => {
                let (mut lanes, _) = self.base_lanes(base)?.expect("flat base");
                let new = v.lanes();
                for (cond, idx) in &loc.alts {
                    for (j, &l) in idx.iter().enumerate() {
                        lanes[l] = match cond {
                            Some(c) => self.select_branchless(*c, new[j], lanes[l]),
                            None => new[j],
                        };
                    }
                }
                match base {
                    LocBase::Vars(vars) => {
                        for (var, l) in vars.iter().zip(&lanes) {
                            self.def_lane_var(*var, *l);
                        }
                        Ok(())
                    }
                    LocBase::FlatMem { addr, ty, valid } => {
                        let (addr, ty, valid) = (*addr, ty.clone(), *valid);
                        let val = Val::Lanes(lanes);
                        self.guarded(valid, |lw| lw.store_value(addr, &ty, &val))
                    }
                    LocBase::Consts(..) => Err(unsupported("a write to a shader input")),
                    LocBase::PerLane {
                        addrs,
                        valids,
                        ty,
                        shared,
                    } => {
                        let (addrs, valids, ty, shared) = (*addrs, *valids, ty.clone(), *shared);
                        let written: LaneIndices = {
                            let mut w: LaneIndices =
                                loc.alts.iter().flat_map(|a| a.1.iter().copied()).collect();
                            w.sort_unstable();
                            w.dedup();
                            w
                        };
                        let src = PerLaneSource::Lanes(lanes);
                        self.per_lane_store(&addrs, &valids, &ty, shared, src, &written)
                    }
                    _ => Ok(()),
                }
            }
        }
    }

    /// Runs `f` only when `valid` (if any) holds: out-of-bounds writes are dropped.
    pub(super) fn guarded(
        &mut self,
        valid: Option<Value>,
        f: impl FnOnce(&mut Self) -> Result<()>,
    ) -> Result<()> {
        let Some(ok) = valid else { return f(self) };
        let (wb, done) = (self.b.create_block(), self.b.create_block());
        self.b.ins().brif(ok, wb, &[], done, &[]);
        self.enter(wb);
        f(self)?;
        self.b.ins().jump(done, &[]);
        self.enter(done);
        Ok(())
    }

    pub(super) fn field_of(&mut self, v: Val, bty: &Type, k: u32) -> Result<Val> {
        let m = self.ir();
        match v {
            Val::Lanes(l) => {
                let (start, fty) = field_lane_range(m, bty, k);
                let n = lane_count(m, &fty);
                Ok(Val::Lanes(LaneValues::from_slice(&l[start..start + n])))
            }
            Val::Mem { addr, ty } => {
                let fty = struct_field(m, &ty, k);
                let off = i64::from(field_offset(m, &ty, k) * self.scale());
                let a = self.b.ins().iadd_imm_s(addr, off);
                self.load_value(a, &fty)
            }
            Val::Unsized { .. } => Err(unsupported("field of an array")),
        }
    }

    pub(super) fn index_of(&mut self, v: Val, bty: &Type, i: Value) -> Result<Val> {
        let m = self.ir();
        match v {
            Val::Lanes(l) => {
                let (count, ety) = index_parts(bty);
                let per = lane_count(m, &ety);
                let kinds = flat_lanes(m, &ety);
                let mut out: Vec<Value> = kinds.iter().map(|k| self.zero_lane(*k)).collect();
                for k in (0..count).rev() {
                    let is_k = self.icmp_k(IntCC::Equal, i, k as i64);
                    for j in 0..per {
                        out[j] = self.select_branchless(is_k, l[k * per + j], out[j]);
                    }
                }
                Ok(Val::Lanes(out.into()))
            }
            Val::Mem {
                addr,
                ty: Type::Array(elem, Some(n)),
            } => {
                let len = self.b.ins().iconst(types::I32, i64::from(n));
                self.read_element(addr, len, &elem, i, false)
            }
            Val::Unsized { addr, len, elem } => {
                let shared = self.shared_elements(len);
                self.read_element(addr, len, &elem, i, shared)
            }
            Val::Mem { .. } => Err(unsupported("index of a struct")),
        }
    }

    /// `v[k]` for a literal index `k` in bounds (`state::texture_coordinate[0]`, `c[2]`): the element's
    /// lanes, or a read at its fixed offset, with no bounds test or lane selection to emit. `None` for an
    /// index out of bounds (which reads zeros) or an unsized array: [`Self::index_of`] does those.
    pub(super) fn index_literal(&mut self, v: &Val, bty: &Type, k: i64) -> Result<Option<Val>> {
        let m = self.ir();
        match v {
            Val::Lanes(l) => {
                let (count, ety) = index_parts(bty);
                let per = lane_count(m, &ety);
                if !(0..count as i64).contains(&k) || l.len() < count * per {
                    return Ok(None);
                }
                let k = k as usize;
                Ok(Some(Val::Lanes(LaneValues::from_slice(
                    &l[k * per..(k + 1) * per],
                ))))
            }
            Val::Mem {
                addr,
                ty: Type::Array(elem, Some(n)),
            } if (0..i64::from(*n)).contains(&k) => {
                let stride = i64::from(array_stride(m, elem) * self.scale());
                let a = self.b.ins().iadd_imm_s(*addr, k * stride);
                let loc = Loc {
                    base: mem_base(m, a, elem, None),
                    alts: smallvec![(None, (0..lane_count(m, elem)).collect())],
                    ty: (**elem).clone(),
                };
                self.read_loc(&loc).map(Some)
            }
            _ => Ok(None),
        }
    }

    pub(super) fn read_element(
        &mut self,
        addr: Value,
        len: Value,
        elem: &Type,
        i: Value,
        shared: bool,
    ) -> Result<Val> {
        let m = self.ir();
        let base = if self.x4() {
            self.per_lane_element([addr; 4], None, i, len, elem, shared)
        } else {
            let (a, ok) = self.element_addr(addr, i, len, elem);
            mem_base(m, a, elem, Some(ok))
        };
        let alts = smallvec![(None, (0..lane_count(m, elem)).collect())];
        self.read_loc(&Loc {
            base,
            alts,
            ty: elem.clone(),
        })
    }
}

pub(super) fn struct_field(m: &IrModule, ty: &Type, k: u32) -> Type {
    match ty {
        Type::Struct(id) => m.structs[id.index()].fields[k as usize].ty.clone(),
        _ => Type::Void,
    }
}

/// First lane and type of field `k` of a flat struct.
pub(super) fn field_lane_range(m: &IrModule, ty: &Type, k: u32) -> (usize, Type) {
    let Type::Struct(id) = ty else {
        return (0, Type::Void);
    };
    let fields = &m.structs[id.index()].fields;
    let start = fields[..k as usize]
        .iter()
        .map(|f| lane_count(m, &f.ty))
        .sum();
    (start, fields[k as usize].ty.clone())
}

/// Element count and element type of an indexable flat type.
pub(super) fn index_parts(ty: &Type) -> (usize, Type) {
    match ty {
        Type::Vector(s, n) => (usize::from(*n), Type::Scalar(*s)),
        Type::Color => (4, Type::FLOAT),
        Type::Color3 => (3, Type::FLOAT),
        Type::Matrix(s, r, c) => (usize::from(*r), Type::Vector(*s, *c)),
        Type::Array(e, Some(n)) => (*n as usize, (**e).clone()),
        _ => (1, ty.clone()),
    }
}

pub(super) fn literal_index(f: &Function, e: ExprId) -> Option<i64> {
    match &f.exprs[e.index()].kind {
        Expr::Literal(Literal::Int(v)) => Some(i64::from(*v)),
        _ => None,
    }
}
