//! BSDF helper builtins: `bsdf_invalid_sample` and `bsdf_check_type` inline; `bsdf_component_sum` and
//! `bsdf_choose_component` unrolled inline on small sized arrays (step for step the runtime's algorithm)
//! and called through the runtime table otherwise.

use crate::error::Result;
use cranelift_codegen::ir::condcodes::{FloatCC, IntCC};
use cranelift_codegen::ir::{InstBuilder, MemFlagsData, Value, types};
use cranelift_module::Module;
use metasl_ir::{Builtin, Type};
use metasl_runtime::MslRuntimeTable;
use smallvec::smallvec;
use std::mem::offset_of;

use super::{BuiltinArgs, misrouted, one};
use crate::lower::values::{LaneValues, Val};
use crate::lower::{Lower, unsupported};

impl<'a, 'b, 'c, M: Module> Lower<'a, 'b, 'c, M> {
    /// The BSDF helpers.
    pub(super) fn builtin_bsdf(&mut self, func: Builtin, a: &BuiltinArgs) -> Result<Val> {
        use Builtin::*;
        let vals = &a.vals;
        let locs = &a.locs;
        match func {
            BsdfInvalidSample => {
                // Inline: zero both arguments, return `bsdf::no_components`.
                let z = self.fconst(0.0);
                if let Some(Some(loc)) = locs.first() {
                    self.write_loc(loc, &Val::Lanes(smallvec![z; 3]))?;
                }
                if let Some(Some(loc)) = locs.get(1) {
                    self.write_loc(loc, &Val::Lanes(smallvec![z; metasl_ir::SPECTRUM_SAMPLES]))?;
                }
                let t = self.reg(crate::layout::LaneKind::I32);
                one(vec![
                    self.konst(t, i64::from(metasl_ir::bsdf::NO_COMPONENTS) as u64),
                ])
            }
            BsdfCheckType => {
                // Inline (measured cheaper than the call through the table, README), the runtime's
                // formula.
                let (nn, fixed, sampled) = (
                    vals[0].lanes().to_vec(),
                    vals[1].lanes().to_vec(),
                    vals[2].lanes().to_vec(),
                );
                let allowed = vals[3].lanes()[0];
                let z = self.fconst(0.0);
                let df = self.dot(&nn, &fixed);
                let ds = self.dot(&nn, &sampled);
                let pf = self.b.ins().fcmp(FloatCC::GreaterThan, df, z);
                let ps = self.b.ins().fcmp(FloatCC::GreaterThan, ds, z);
                let same = self.b.ins().icmp(IntCC::Equal, pf, ps);
                let t = self.reg(crate::layout::LaneKind::I32);
                let refl_bits = self.konst(t, u64::from(metasl_ir::bsdf::REFLECTION));
                let trans_bits = self.konst(t, u64::from(metasl_ir::bsdf::TRANSMISSION));
                let refl = self.b.ins().band(allowed, refl_bits);
                let trans = self.b.ins().band(allowed, trans_bits);
                one(vec![self.select_any(same, refl, trans)])
            }
            BsdfComponentSum if self.small_array_len(&vals[0], &vals[1]).is_some() => {
                let (pmf, tps) = self.small_arrays(&vals[0], &vals[1]);
                let allowed = vals[2].lanes()[0];
                if self.x4() {
                    return one(vec![self.component_sum_x4(&pmf, &tps, allowed)]);
                }
                one(vec![self.component_sum(&pmf, &tps, allowed)])
            }
            BsdfChooseComponent if self.small_array_len(&vals[0], &vals[1]).is_some() => {
                let (pmf, tps) = self.small_arrays(&vals[0], &vals[1]);
                let (k, select, norm) = if self.x4() {
                    self.choose_component_x4(&pmf, &tps, vals[2].lanes()[0], vals[3].lanes()[0])
                } else {
                    self.choose_component(&pmf, &tps, vals[2].lanes()[0], vals[3].lanes()[0])
                };
                if let Some(Some(loc)) = locs.get(2) {
                    self.write_loc(loc, &Val::Lanes(smallvec![select]))?;
                }
                if let Some(Some(loc)) = locs.get(4) {
                    self.write_loc(loc, &Val::Lanes(smallvec![norm]))?;
                }
                one(vec![k])
            }
            BsdfComponentSum => {
                let (pmf, plen) = self.array_arg(&vals[0])?;
                let (tps, tlen) = self.array_arg(&vals[1])?;
                let len = self.b.ins().umin(plen, tlen);
                let allowed = vals[2].lanes()[0];
                let p = self.ptr;
                let r = self.call_runtime(
                    "bsdf_component_sum",
                    offset_of!(MslRuntimeTable, bsdf_component_sum),
                    &[p, p, types::I32, types::I32],
                    Some(types::F32),
                    &[pmf, tps, len, allowed],
                );
                one(r.into_iter().collect::<LaneValues>())
            }
            BsdfChooseComponent => {
                let (pmf, plen) = self.array_arg(&vals[0])?;
                let (tps, tlen) = self.array_arg(&vals[1])?;
                let len = self.b.ins().umin(plen, tlen);
                let select = self.spill_f32(vals[2].lanes())?;
                let allowed = vals[3].lanes()[0];
                let norm = self.spill_f32(vals[4].lanes())?;
                let p = self.ptr;
                let r = self.call_runtime(
                    "bsdf_choose_component",
                    offset_of!(MslRuntimeTable, bsdf_choose_component),
                    &[p, p, types::I32, p, types::I32, p],
                    Some(types::I32),
                    &[pmf, tps, len, select, allowed, norm],
                );
                let s = self.load_f32s(select, 1);
                let nv = self.load_f32s(norm, 1);
                if let Some(Some(loc)) = locs.get(2) {
                    self.write_loc(loc, &Val::Lanes(s.into()))?;
                }
                if let Some(Some(loc)) = locs.get(4) {
                    self.write_loc(loc, &Val::Lanes(nv.into()))?;
                }
                one(r.into_iter().collect::<LaneValues>())
            }
            _ => Err(misrouted(func)),
        }
    }

    /// The common length of two sized array arguments when it is small enough for the BSDF helpers to
    /// be inlined (unrolled) instead of called through the runtime table.
    pub(super) fn small_array_len(&self, a: &Val, b: &Val) -> Option<u32> {
        const MAX_INLINE_LOBES: u32 = 16;
        match (a, b) {
            (
                Val::Mem {
                    ty: Type::Array(_, Some(n)),
                    ..
                },
                Val::Mem {
                    ty: Type::Array(_, Some(k)),
                    ..
                },
            ) if (*n).min(*k) <= MAX_INLINE_LOBES => Some((*n).min(*k)),
            _ => None,
        }
    }

    /// The elements of the `pmf` and `types` arrays, up to their common length.
    pub(super) fn small_arrays(&mut self, pmf: &Val, tps: &Val) -> (Vec<Value>, Vec<Value>) {
        let n = self.small_array_len(pmf, tps).unwrap_or(0);
        let (Val::Mem { addr: pa, .. }, Val::Mem { addr: ta, .. }) = (pmf, tps) else {
            return (Vec::new(), Vec::new());
        };
        let (pa, ta) = (*pa, *ta);
        let fl = MemFlagsData::trusted();
        let (ft, it) = (
            self.reg(crate::layout::LaneKind::F32),
            self.reg(crate::layout::LaneKind::I32),
        );
        let stride = 4 * self.scale() as i32;
        (0..n)
            .map(|i| {
                let off = stride * i as i32;
                (
                    self.b.ins().load(ft, fl, pa, off),
                    self.b.ins().load(it, fl, ta, off),
                )
            })
            .unzip()
    }

    /// `bsdf_component_sum` unrolled: the runtime's running sum, in index order, one branch per
    /// element (masks are usually uniform across neighbouring points, and a predicted branch costs less
    /// than a chain of selects).
    pub(super) fn component_sum(&mut self, pmf: &[Value], tps: &[Value], allowed: Value) -> Value {
        let sum = self.b.declare_var(types::F32);
        let zero = self.fconst(0.0);
        self.b.def_var(sum, zero);
        for (p, t) in pmf.iter().zip(tps) {
            let on = self.b.ins().band(*t, allowed);
            let (add, next) = (self.b.create_block(), self.b.create_block());
            self.b.ins().brif(on, add, &[], next, &[]);
            self.enter(add);
            let s = self.b.use_var(sum);
            let added = self.b.ins().fadd(s, *p);
            self.b.def_var(sum, added);
            self.b.ins().jump(next, &[]);
            self.enter(next);
        }
        self.b.use_var(sum)
    }

    /// `bsdf_choose_component` unrolled, step for step the runtime's algorithm
    /// (`metasl_runtime::bsdf::bsdf_choose_component`), with one branch per test as the runtime has:
    /// returns the index, the new `select` and `norm`.
    pub(super) fn choose_component(
        &mut self,
        pmf: &[Value],
        tps: &[Value],
        select: Value,
        allowed: Value,
    ) -> (Value, Value, Value) {
        let total = self.component_sum(pmf, tps, allowed);
        let zero = self.fconst(0.0);
        let target = self.b.ins().fmul(select, total);
        let [running, chosen, before_chosen, pmf_chosen] =
            [types::F32, types::I32, types::F32, types::F32].map(|t| self.b.declare_var(t));
        let minus_one = self.b.ins().iconst(types::I32, -1);
        self.b.def_var(running, zero);
        self.b.def_var(chosen, minus_one);
        self.b.def_var(before_chosen, zero);
        self.b.def_var(pmf_chosen, zero);
        let done = self.b.create_block();
        for (i, (p, t)) in pmf.iter().zip(tps).enumerate() {
            let bits = self.b.ins().band(*t, allowed);
            let (active, pick, next) = (
                self.b.create_block(),
                self.b.create_block(),
                self.b.create_block(),
            );
            self.b.ins().brif(bits, active, &[], next, &[]);
            self.enter(active);
            let before = self.b.use_var(running);
            let added = self.b.ins().fadd(before, *p);
            self.b.def_var(running, added);
            let positive = self.b.ins().fcmp(FloatCC::GreaterThan, *p, zero);
            self.b.ins().brif(positive, pick, &[], next, &[]);
            self.enter(pick);
            let index = self.b.ins().iconst(types::I32, i as i64);
            self.b.def_var(chosen, index);
            self.b.def_var(before_chosen, before);
            self.b.def_var(pmf_chosen, *p);
            let past = self.b.ins().fcmp(FloatCC::GreaterThan, added, target);
            self.b.ins().brif(past, done, &[], next, &[]);
            self.enter(next);
        }
        self.b.ins().jump(done, &[]);
        self.enter(done);
        let (chosen, before_chosen, pmf_chosen) = (
            self.b.use_var(chosen),
            self.b.use_var(before_chosen),
            self.b.use_var(pmf_chosen),
        );
        self.choice_result(total, target, chosen, before_chosen, pmf_chosen, select)
    }

    /// The end of `bsdf_choose_component` at either width, from the scan's results: the index (-1 when
    /// `!(total > 0)`, also NaN, or no positive component), the rescaled `select` (unchanged then) and
    /// `norm` (the total).
    fn choice_result(
        &mut self,
        total: Value,
        target: Value,
        chosen: Value,
        before_chosen: Value,
        pmf_chosen: Value,
        select: Value,
    ) -> (Value, Value, Value) {
        let zero = self.fconst(0.0);
        let total_ok = self.b.ins().fcmp(FloatCC::GreaterThan, total, zero);
        let has = self.icmp_k(IntCC::SignedGreaterThanOrEqual, chosen, 0);
        let ok = self.b.ins().band(total_ok, has);
        let minus_one = self.konst(self.b.func.dfg.value_type(chosen), u64::MAX);
        let k = self.select_any(ok, chosen, minus_one);
        let offset = self.b.ins().fsub(target, before_chosen);
        let rescaled = self.b.ins().fdiv(offset, pmf_chosen);
        // NaN or negative: 0; at least 1: the largest float below 1.
        let nonneg = self
            .b
            .ins()
            .fcmp(FloatCC::GreaterThanOrEqual, rescaled, zero);
        let r = self.select_any(nonneg, rescaled, zero);
        let one = self.fconst(1.0);
        let below_one = self.fconst(metasl_runtime::bsdf::BELOW_ONE);
        let at_least_one = self.b.ins().fcmp(FloatCC::GreaterThanOrEqual, r, one);
        let r = self.select_any(at_least_one, below_one, r);
        let new_select = self.select_any(ok, r, select);
        (k, new_select, total)
    }

    /// Pointer and length of an array argument for the runtime (float and flag arrays are 4-byte lanes).
    pub(super) fn array_arg(&mut self, v: &Val) -> Result<(Value, Value)> {
        Ok(match v {
            Val::Unsized { addr, len, .. } => (*addr, *len),
            Val::Mem {
                addr,
                ty: Type::Array(_, Some(n)),
            } => (*addr, self.b.ins().iconst(types::I32, i64::from(*n))),
            _ => return Err(unsupported("array argument")),
        })
    }

    /// [`Self::component_sum`] on four lanes: each element added in the lanes whose type is allowed (the
    /// same additions in the same order, so the same sums), without branches.
    pub(super) fn component_sum_x4(
        &mut self,
        pmf: &[Value],
        tps: &[Value],
        allowed: Value,
    ) -> Value {
        let mut sum = self.fconst(0.0);
        let zero = self.konst(types::I32X4, 0);
        for (p, t) in pmf.iter().zip(tps) {
            let bits = self.b.ins().band(*t, allowed);
            let on = self.b.ins().icmp(IntCC::NotEqual, bits, zero);
            let added = self.b.ins().fadd(sum, *p);
            sum = self.bitselect_lanes(on, added, sum);
        }
        sum
    }

    /// [`Self::choose_component`] on four lanes: the runtime's scan in every lane at once, each lane
    /// stopping (taking no more elements) where its own scan stops.
    pub(super) fn choose_component_x4(
        &mut self,
        pmf: &[Value],
        tps: &[Value],
        select: Value,
        allowed: Value,
    ) -> (Value, Value, Value) {
        let total = self.component_sum_x4(pmf, tps, allowed);
        let zero = self.fconst(0.0);
        let izero = self.konst(types::I32X4, 0);
        let target = self.b.ins().fmul(select, total);
        let mut running = zero;
        let mut chosen = self.konst(types::I32X4, u64::MAX);
        let mut before_chosen = zero;
        let mut pmf_chosen = zero;
        let mut done = izero;
        for (i, (p, t)) in pmf.iter().zip(tps).enumerate() {
            let bits = self.b.ins().band(*t, allowed);
            let on = self.b.ins().icmp(IntCC::NotEqual, bits, izero);
            let active = self.b.ins().band_not(on, done);
            let before = running;
            let added = self.b.ins().fadd(before, *p);
            running = self.bitselect_lanes(active, added, running);
            let positive = self.b.ins().fcmp(FloatCC::GreaterThan, *p, zero);
            let pick = self.b.ins().band(active, positive);
            let index = self.konst(types::I32X4, i as u64);
            chosen = self.bitselect_lanes(pick, index, chosen);
            before_chosen = self.bitselect_lanes(pick, before, before_chosen);
            pmf_chosen = self.bitselect_lanes(pick, *p, pmf_chosen);
            let past = self.b.ins().fcmp(FloatCC::GreaterThan, added, target);
            let stop = self.b.ins().band(pick, past);
            done = self.b.ins().bor(done, stop);
        }
        self.choice_result(total, target, chosen, before_chosen, pmf_chosen, select)
    }
}
