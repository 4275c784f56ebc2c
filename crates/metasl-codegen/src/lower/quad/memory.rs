//! Memory in quad kernels: elements picked by per-lane indices (`LocBase::PerLane`), read and written
//! lane by lane with the bounds rules of dialect section 10 in each lane.

use crate::error::Result;
use crate::layout::{LaneKind, flat_lanes, lane_offsets};
use cranelift_codegen::ir::condcodes::IntCC;
use cranelift_codegen::ir::{InstBuilder, MemFlagsData, Type as ClifType, Value, types};
use cranelift_module::Module;
use metasl_ir::Type;
use smallvec::SmallVec;

use crate::lower::Lower;
use crate::lower::place::LocBase;
use crate::lower::values::{LaneValues, Val};

/// Where the lanes written through a [`LocBase::PerLane`] location come from.
pub(in crate::lower) enum PerLaneSource {
    /// A flat value's lane registers.
    Lanes(LaneValues),
    /// A value in memory in the quad layout.
    Mem(Value),
}

impl<'a, 'b, 'c, M: Module> Lower<'a, 'b, 'c, M> {
    /// `x cc k` for an integer lane register at either width.
    pub(in crate::lower) fn icmp_k(&mut self, cc: IntCC, x: Value, k: i64) -> Value {
        let t = self.b.func.dfg.value_type(x);
        if t.is_vector() {
            let kv = self.konst(t, k as u64);
            self.b.ins().icmp(cc, x, kv)
        } else {
            self.b.ins().icmp_imm_s(cc, x, k)
        }
    }

    /// Lane `j` of the executing mask as an `i8`, or `None` while the mask is known to be full.
    fn exec_lane(&mut self, j: u8) -> Option<Value> {
        if self.exec_full {
            return None;
        }
        let m = self.exec_mask();
        let x = self.b.ins().extractlane(m, j);
        Some(self.b.ins().icmp_imm_s(IntCC::NotEqual, x, 0))
    }

    /// The element at per-lane index `i` (an `i32x4`, or one `i32` for all lanes) of arrays of `len`
    /// elements of type `elem` at `addrs` (per lane): an index out of bounds reads zeros and drops writes
    /// (dialect section 10), its address clamped to the first element.
    pub(in crate::lower) fn per_lane_element(
        &mut self,
        addrs: [Value; 4],
        valids: Option<[Value; 4]>,
        i: Value,
        len: Value,
        elem: &Type,
        shared: bool,
    ) -> LocBase {
        let stride = crate::layout::array_stride(self.ir(), elem) * if shared { 1 } else { 4 };
        let len = if self.b.func.dfg.value_type(len).is_vector() {
            self.b.ins().extractlane(len, 0)
        } else {
            len
        };
        let vector = self.b.func.dfg.value_type(i).is_vector();
        let mut out_addrs = addrs;
        let mut out_valids = addrs;
        for j in 0..4u8 {
            let ij = if vector {
                self.b.ins().extractlane(i, j)
            } else {
                i
            };
            let ok = self.b.ins().icmp(IntCC::UnsignedLessThan, ij, len);
            let zero = self.b.ins().iconst(types::I32, 0);
            let safe = self.b.ins().select(ok, ij, zero);
            let wide = self.b.ins().uextend(self.ptr, safe);
            let off = self.b.ins().imul_imm_s(wide, i64::from(stride));
            out_addrs[j as usize] = self.b.ins().iadd(addrs[j as usize], off);
            out_valids[j as usize] = match valids {
                Some(v) => self.b.ins().band(v[j as usize], ok),
                None => ok,
            };
        }
        LocBase::PerLane {
            addrs: out_addrs,
            valids: out_valids,
            ty: elem.clone(),
            shared,
        }
    }

    /// Where lane `j` of the IR lane of kind `k` at single-point offset `o` is, from its element's
    /// address: in the quad layout `4 * o + 4 * j` (pointers: `4 * o`), shared `o`.
    fn lane_at(k: LaneKind, o: u32, j: u8, shared: bool) -> i32 {
        match (shared, k) {
            (true, _) => o as i32,
            (false, LaneKind::Ptr) => (4 * o) as i32,
            (false, _) => (4 * o + 4 * u32::from(j)) as i32,
        }
    }

    fn scalar_raw(k: LaneKind) -> ClifType {
        match k {
            LaneKind::F32 => types::F32,
            LaneKind::F64 => types::F64,
            LaneKind::Ptr => types::I64,
            LaneKind::I32 | LaneKind::Bool => types::I32,
        }
    }

    /// Reads a [`LocBase::PerLane`] element of type `ty`: its lane registers (flat types), or a copy in
    /// the quad layout at `dst`.
    pub(in crate::lower) fn per_lane_load(
        &mut self,
        addrs: &[Value; 4],
        valids: &[Value; 4],
        ty: &Type,
        shared: bool,
        dst: Option<Value>,
    ) -> Result<Val> {
        let m = self.ir();
        let fl = MemFlagsData::trusted();
        let mut out = LaneValues::new();
        for (k, o) in flat_lanes(m, ty).into_iter().zip(lane_offsets(m, ty)) {
            let raw = Self::scalar_raw(k);
            let mut lanes: SmallVec<[Value; 4]> = SmallVec::new();
            for j in 0..4u8 {
                if k == LaneKind::Ptr && j > 0 {
                    break;
                }
                let at = Self::lane_at(k, o, j, shared);
                let x = self.b.ins().load(raw, fl, addrs[j as usize], at);
                let z = if raw == types::F32 {
                    self.b.ins().f32const(0.0)
                } else {
                    self.b.ins().iconst(raw, 0)
                };
                let x = self.b.ins().select(valids[j as usize], x, z);
                match dst {
                    Some(d) => {
                        let to = Self::lane_at(k, o, j, false);
                        self.b.ins().store(fl, x, d, to);
                    }
                    None => lanes.push(if k == LaneKind::Bool {
                        self.b.ins().icmp_imm_s(IntCC::NotEqual, x, 0)
                    } else {
                        x
                    }),
                }
            }
            if dst.is_none() {
                out.push(self.gather_lanes(k, &lanes));
            }
        }
        Ok(match dst {
            Some(addr) => Val::Mem {
                addr,
                ty: ty.clone(),
            },
            None => Val::Lanes(out),
        })
    }

    /// Writes the IR lanes `written` of a [`LocBase::PerLane`] element of type `ty` from `src`, in each
    /// executing lane whose index was in bounds.
    pub(in crate::lower) fn per_lane_store(
        &mut self,
        addrs: &[Value; 4],
        valids: &[Value; 4],
        ty: &Type,
        shared: bool,
        src: PerLaneSource,
        written: &[usize],
    ) -> Result<()> {
        let m = self.ir();
        let fl = MemFlagsData::trusted();
        let kinds = flat_lanes(m, ty);
        let offs = lane_offsets(m, ty);
        let conds: SmallVec<[Value; 4]> = (0..4u8)
            .map(|j| match self.exec_lane(j) {
                Some(e) => self.b.ins().band(e, valids[j as usize]),
                None => valids[j as usize],
            })
            .collect();
        for &l in written {
            let (k, o) = (kinds[l], offs[l]);
            let raw = Self::scalar_raw(k);
            for j in 0..4u8 {
                if k == LaneKind::Ptr && j > 0 {
                    break;
                }
                let v = match &src {
                    PerLaneSource::Lanes(lanes) => {
                        let x = lanes[l];
                        if self.b.func.dfg.value_type(x).is_vector() {
                            let e = self.b.ins().extractlane(x, j);
                            if k == LaneKind::Bool {
                                self.b.ins().band_imm_s(e, 1)
                            } else {
                                e
                            }
                        } else {
                            x
                        }
                    }
                    PerLaneSource::Mem(addr) => {
                        let from = Self::lane_at(k, o, j, false);
                        self.b.ins().load(raw, fl, *addr, from)
                    }
                };
                let at = Self::lane_at(k, o, j, shared);
                let a = addrs[j as usize];
                let old = self.b.ins().load(raw, fl, a, at);
                let new = self.b.ins().select(conds[j as usize], v, old);
                self.b.ins().store(fl, new, a, at);
            }
        }
        Ok(())
    }
}
