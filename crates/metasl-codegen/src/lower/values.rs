//! Lowered values and where locals live: [`Val`], [`Slot`], [`Frame`]; loads and stores of values and
//! lanes, copies and zeroing of memory, memory for locals and temporaries, and constants (made once per
//! block, and recognised again by the rewrites that look at operands).
//!
//! Memory for a local or temporary ([`Lower::stack_alloc`]) is a stack slot when it is smaller than
//! [`SCRATCH_THRESHOLD_BYTES`] and the frame's slots stay within [`MAX_FRAME_STACK_BYTES`]; otherwise it
//! is the next offset of the frame's area of scratch memory ([`CallContext::scratch`]), heap memory the
//! caller provides, so a large array never meets the machine stack's bound. The offsets are fixed at
//! compile time; the functions a frame calls out of line get the memory after its area (the area's size
//! is known only once the frame is lowered, so those constants are set at the end,
//! [`Lower::patch_scratch_bases`]). Each scratch allocation first checks that the caller gave enough.

use crate::error::Result;
use crate::layout::{LaneKind, array_stride, flat_lanes, is_flat, lane_count, lane_offsets};
use cranelift_codegen::ir::condcodes::IntCC;
use cranelift_codegen::ir::{
    Block, InstBuilder, MemFlagsData, StackSlotData, StackSlotKind, Type as ClifType, Value, types,
};
use cranelift_frontend::Variable;
use cranelift_module::Module;
use metasl_ir::{FunctionId, Type};
use smallvec::SmallVec;

use crate::abi::{
    CallContext, MAX_FRAME_STACK_BYTES, MAX_SCRATCH_BYTES, SCRATCH_THRESHOLD_BYTES,
    STATUS_SCRATCH_TOO_SMALL,
};
use crate::lower::{Lower, unsupported};
use std::mem::offset_of;

/// A lowered value.
#[derive(Clone, Debug)]
pub(super) enum Val {
    /// A flat value: one Cranelift value per lane (bools as `i8`).
    Lanes(LaneValues),
    /// A non-flat value (an array, or a struct holding one) in memory.
    Mem { addr: Value, ty: Type },
    /// An unsized array: data pointer, element count, element type.
    Unsized { addr: Value, len: Value, elem: Type },
}

impl Val {
    pub(super) fn lanes(&self) -> &[Value] {
        match self {
            Val::Lanes(l) => l,
            _ => &[],
        }
    }
}

/// The lanes of a flat value: inline up to a `float4`/`Color`, the common case, so lowering an
/// expression does not allocate.
pub(super) type LaneValues = SmallVec<[Value; 4]>;

/// The variables of a flat local's lanes (inline like [`LaneValues`]).
pub(super) type LaneVars = SmallVec<[Variable; 4]>;

/// Lane indices into a flat value.
pub(super) type LaneIndices = SmallVec<[usize; 4]>;

/// Where a local lives.
#[derive(Clone, Debug)]
pub(super) enum Slot {
    /// A flat local: one variable per lane.
    Vars(LaneVars),
    /// A non-flat local in a stack slot.
    Mem(Value),
    /// An unsized array parameter bound to the caller's array.
    Unsized { addr: Value, len: Value },
}

/// One inlined function activation.
pub(super) struct Frame {
    pub(super) func: FunctionId,
    pub(super) locals: Vec<Slot>,
    /// Where a `return` before the end of the body jumps; made on the first such `return`, so a body
    /// that returns only at its end adds no block (most inlined helpers).
    pub(super) ret_block: Option<Block>,
    pub(super) ret_vars: Option<Slot>,
    /// (break target, continue target) of the enclosing loops and switches (continue `None` for a switch).
    pub(super) targets: Vec<(Block, Option<Block>)>,
    /// Quad kernels: which of its values and loops are uniform.
    pub(super) uniform: Option<std::rc::Rc<super::uniform::Uniformity>>,
}

/// A constant of one block: the block, its type and its bits.
pub(super) type ConstKey = (Block, ClifType, u64);

pub(super) fn reg_ty(k: LaneKind) -> ClifType {
    match k {
        LaneKind::F32 => types::F32,
        LaneKind::F64 => types::F64,
        LaneKind::I32 => types::I32,
        LaneKind::Bool => types::I8,
        LaneKind::Ptr => types::I64,
    }
}

/// The lane kind a register of type `ty` holds (the inverse of [`reg_ty`]).
pub(super) fn lane_kind_of(ty: ClifType) -> LaneKind {
    match ty {
        types::F64 => LaneKind::F64,
        types::I32 | types::I32X4 => LaneKind::I32,
        types::I8 => LaneKind::Bool,
        types::I64 => LaneKind::Ptr,
        _ => LaneKind::F32,
    }
}

impl<'a, 'b, 'c, M: Module> Lower<'a, 'b, 'c, M> {
    /// Memory for a local or temporary of `size` bytes aligned to `align` (at most 16): a stack slot,
    /// or, when large or when the frame's slots are full, the next offset of scratch memory.
    pub(super) fn stack_alloc(&mut self, size: u32, align: u32) -> Result<Value> {
        let rounded = size.max(1).next_multiple_of(16);
        if size >= SCRATCH_THRESHOLD_BYTES
            || self.stack_bytes.saturating_add(rounded) > MAX_FRAME_STACK_BYTES
        {
            return self.scratch_alloc(size);
        }
        self.stack_bytes += rounded;
        let shift = align.max(1).trailing_zeros().min(4) as u8;
        let ss = self.b.create_sized_stack_slot(StackSlotData::new(
            StackSlotKind::ExplicitSlot,
            size.max(1),
            shift,
        ));
        Ok(self.b.ins().stack_addr(self.ptr, ss, 0))
    }

    /// `size` bytes of this frame's scratch area: the address of the next 16-byte aligned offset, after
    /// a check that the context's scratch memory reaches past it (or the call ends with
    /// [`STATUS_SCRATCH_TOO_SMALL`]).
    fn scratch_alloc(&mut self, size: u32) -> Result<Value> {
        let offset = self.scratch_bytes.next_multiple_of(16);
        let end = offset + u64::from(size.max(1));
        if end > MAX_SCRATCH_BYTES {
            return Err(unsupported(&format!(
                "local arrays and temporaries above {} MiB of scratch memory in one function",
                MAX_SCRATCH_BYTES >> 20
            )));
        }
        self.scratch_bytes = end;
        // The context's scratch fields do not change during the call.
        let fl = MemFlagsData::trusted().with_readonly().with_can_move();
        let at = offset_of!(CallContext, scratch_size) as i32;
        let given = self.b.ins().load(types::I64, fl, self.ctx, at);
        let enough = self
            .b
            .ins()
            .icmp_imm_s(IntCC::UnsignedGreaterThanOrEqual, given, end as i64);
        let status = self
            .b
            .ins()
            .iconst(types::I32, i64::from(STATUS_SCRATCH_TOO_SMALL));
        let go = self.b.create_block();
        let abort = self.abort;
        self.b.ins().brif(enough, go, &[], abort, &[status.into()]);
        self.enter(go);
        let at = offset_of!(CallContext, scratch) as i32;
        let base = self.b.ins().load(self.ptr, fl, self.ctx, at);
        Ok(self.b.ins().iadd_imm_s(base, offset as i64))
    }

    /// The scratch memory of a function called out of line from this frame: the memory after this
    /// frame's area, as (address, bytes left, 0 when the caller gave less than the area).
    pub(super) fn callee_scratch(&mut self) -> (Value, Value) {
        let fl = MemFlagsData::trusted().with_readonly().with_can_move();
        let base = self.b.ins().load(
            self.ptr,
            fl,
            self.ctx,
            offset_of!(CallContext, scratch) as i32,
        );
        let given = self.b.ins().load(
            types::I64,
            fl,
            self.ctx,
            offset_of!(CallContext, scratch_size) as i32,
        );
        // Not from `konst`: the instruction is rewritten with the area's size at the end of the entry.
        let area = self.b.ins().iconst(types::I64, 0);
        let inst = self.b.func.dfg.value_def(area).unwrap_inst();
        self.scratch_bases.push(inst);
        let at = self.b.ins().iadd(base, area);
        let enough = self
            .b
            .ins()
            .icmp(IntCC::UnsignedGreaterThanOrEqual, given, area);
        let rest = self.b.ins().isub(given, area);
        let none = self.b.ins().iconst(types::I64, 0);
        let left = self.b.ins().select(enough, rest, none);
        (at, left)
    }

    /// Gives the constants [`Lower::callee_scratch`] made the final size of this frame's scratch area.
    pub(super) fn patch_scratch_bases(&mut self) {
        let area = self.scratch_bytes.next_multiple_of(16) as i64;
        for inst in std::mem::take(&mut self.scratch_bases) {
            self.b.func.replace(inst).iconst(types::I64, area);
        }
    }

    /// Loads the lane of kind `k` at `off` (an offset in the single-point layout) of the value at `addr`
    /// (in the current layout: quad kernels widen every lane to 16 bytes, [`super::quad`]).
    pub(super) fn load_lane(&mut self, k: LaneKind, addr: Value, off: u32) -> Value {
        let fl = MemFlagsData::trusted();
        let at = (off * self.scale()) as i32;
        match k {
            LaneKind::Bool if self.x4() => {
                let v = self.b.ins().load(types::I32X4, fl, addr, at);
                let z = self.konst(types::I32X4, 0);
                self.b.ins().icmp(IntCC::NotEqual, v, z)
            }
            LaneKind::Bool => {
                let v = self.b.ins().load(types::I32, fl, addr, at);
                self.b.ins().icmp_imm_s(IntCC::NotEqual, v, 0)
            }
            _ => {
                let t = self.reg(k);
                self.b.ins().load(t, fl, addr, at)
            }
        }
    }

    /// Stores lane `v` of kind `k` (see [`Self::load_lane`]); in a quad kernel only in the executing lanes.
    pub(super) fn store_lane(&mut self, k: LaneKind, v: Value, addr: Value, off: u32) {
        let at = (off * self.scale()) as i32;
        let v = match k {
            LaneKind::Bool if self.x4() => {
                let one = self.konst(types::I32X4, 1);
                self.b.ins().band(v, one)
            }
            LaneKind::Bool => self.b.ins().uextend(types::I32, v),
            _ => v,
        };
        self.store_exec(v, addr, at);
    }

    /// The register type a lane of kind `k` is copied through memory in (bools as their stored integers).
    pub(super) fn raw_ty(&self, k: LaneKind) -> ClifType {
        match k {
            LaneKind::Bool if self.x4() => types::I32X4,
            LaneKind::Bool => types::I32,
            other => self.reg(other),
        }
    }

    /// Reads a value of type `ty` at `addr` (flat: into lanes; otherwise a copy in a fresh slot).
    pub(super) fn load_value(&mut self, addr: Value, ty: &Type) -> Result<Val> {
        let m = self.ir();
        if is_flat(m, ty) {
            let kinds = flat_lanes(m, ty);
            let offs = lane_offsets(m, ty);
            let lanes = kinds
                .iter()
                .zip(&offs)
                .map(|(k, o)| self.load_lane(*k, addr, *o))
                .collect();
            return Ok(Val::Lanes(lanes));
        }
        let (size, align) = self.mem_size_align(ty);
        let dst = self.stack_alloc(size, align)?;
        self.copy_mem(dst, addr, ty);
        Ok(Val::Mem {
            addr: dst,
            ty: ty.clone(),
        })
    }

    /// Writes `v` (of type `ty`) at `addr`.
    pub(super) fn store_value(&mut self, addr: Value, ty: &Type, v: &Val) -> Result<()> {
        let m = self.ir();
        match v {
            Val::Lanes(lanes) => {
                let kinds = flat_lanes(m, ty);
                let offs = lane_offsets(m, ty);
                for ((k, o), l) in kinds.iter().zip(&offs).zip(lanes) {
                    self.store_lane(*k, *l, addr, *o);
                }
            }
            Val::Mem { addr: src, .. } => self.copy_mem(addr, *src, ty),
            Val::Unsized { .. } => return Err(unsupported("storing an unsized array")),
        }
        Ok(())
    }

    /// Copies a value of type `ty`; large arrays copy element by element in a loop.
    /// For an array of more than 64 lanes: runs `f` on the byte offset of each element in an emitted
    /// loop (so large arrays do not become straight-line code) and returns true.
    pub(super) fn per_element_loop(
        &mut self,
        ty: &Type,
        mut f: impl FnMut(&mut Self, Value, &Type),
    ) -> bool {
        let m = self.ir();
        let Type::Array(elem, Some(n)) = ty else {
            return false;
        };
        if lane_count(m, ty) <= 64 {
            return false;
        }
        let stride = array_stride(m, elem) * self.scale();
        let elem = (**elem).clone();
        self.counted_loop(*n, |lw, i| {
            let off = lw.b.ins().imul_imm_s(i, i64::from(stride));
            f(lw, off, &elem);
        });
        true
    }

    pub(super) fn copy_mem(&mut self, dst: Value, src: Value, ty: &Type) {
        if self.per_element_loop(ty, |lw, off, elem| {
            let s = lw.b.ins().iadd(src, off);
            let d = lw.b.ins().iadd(dst, off);
            lw.copy_mem(d, s, elem);
        }) {
            return;
        }
        let m = self.ir();
        let kinds = flat_lanes(m, ty);
        let offs = lane_offsets(m, ty);
        for (k, o) in kinds.iter().zip(&offs) {
            let raw = self.raw_ty(*k);
            let at = (*o * self.scale()) as i32;
            let v = self.b.ins().load(raw, MemFlagsData::trusted(), src, at);
            self.store_exec(v, dst, at);
        }
    }

    pub(super) fn zero_mem(&mut self, dst: Value, ty: &Type) {
        if self.per_element_loop(ty, |lw, off, elem| {
            let d = lw.b.ins().iadd(dst, off);
            lw.zero_mem(d, elem);
        }) {
            return;
        }
        let m = self.ir();
        let kinds = flat_lanes(m, ty);
        let offs = lane_offsets(m, ty);
        for (k, o) in kinds.iter().zip(&offs) {
            let raw = self.raw_ty(*k);
            let z = self.zero_lane_raw(raw);
            self.store_exec(z, dst, (*o * self.scale()) as i32);
        }
    }

    /// `for i in 0..n { body(i) }` with `i` a pointer-sized integer.
    pub(super) fn counted_loop(&mut self, n: u32, mut body: impl FnMut(&mut Self, Value)) {
        let header = self.b.create_block();
        let exit = self.b.create_block();
        let ptr = self.ptr;
        self.b.append_block_param(header, ptr);
        let zero = self.b.ins().iconst(ptr, 0);
        self.b.ins().jump(header, &[zero.into()]);
        self.b.switch_to_block(header);
        let i = self.b.block_params(header)[0];
        let body_block = self.b.create_block();
        let done = self
            .b
            .ins()
            .icmp_imm_s(IntCC::UnsignedGreaterThanOrEqual, i, i64::from(n));
        self.b.ins().brif(done, exit, &[], body_block, &[]);
        self.enter(body_block);
        body(self, i);
        let next = self.b.ins().iadd_imm_s(i, 1);
        self.b.ins().jump(header, &[next.into()]);
        self.b.seal_block(header);
        self.enter(exit);
    }

    pub(super) fn zero_lane_raw(&mut self, t: ClifType) -> Value {
        self.konst(t, 0)
    }

    pub(super) fn zero_lane(&mut self, k: LaneKind) -> Value {
        self.zero_lane_raw(self.reg(k))
    }

    /// The zero value of a type.
    pub(super) fn zero(&mut self, ty: &Type) -> Result<Val> {
        let m = self.ir();
        if is_flat(m, ty) {
            let lanes = flat_lanes(m, ty)
                .into_iter()
                .map(|k| self.zero_lane(k))
                .collect();
            return Ok(Val::Lanes(lanes));
        }
        let (size, align) = self.mem_size_align(ty);
        let addr = self.stack_alloc(size, align)?;
        self.zero_mem(addr, ty);
        Ok(Val::Mem {
            addr,
            ty: ty.clone(),
        })
    }

    /// The value of a slot of a frame that has just returned. A slot in memory is handed out as it is,
    /// without a copy: nothing writes it again before the caller has consumed the value (only the same
    /// call site running again would).
    pub(super) fn take_slot(&mut self, slot: &Slot, ty: &Type) -> Result<Val> {
        match slot {
            Slot::Mem(addr) => Ok(Val::Mem {
                addr: *addr,
                ty: ty.clone(),
            }),
            _ => self.read_slot(slot, ty),
        }
    }

    pub(super) fn new_slot(&mut self, ty: &Type) -> Result<Slot> {
        let m = self.ir();
        if is_flat(m, ty) {
            let kinds = flat_lanes(m, ty);
            let mut vars = LaneVars::with_capacity(kinds.len());
            for k in kinds {
                let var = self.b.declare_var(self.reg(k));
                let z = self.zero_lane(k);
                self.b.def_var(var, z);
                vars.push(var);
            }
            return Ok(Slot::Vars(vars));
        }
        let (size, align) = self.mem_size_align(ty);
        let addr = self.stack_alloc(size, align)?;
        // A fresh slot: zeroed in every lane, whatever the mask.
        let full = std::mem::replace(&mut self.exec_full, true);
        self.zero_mem(addr, ty);
        self.exec_full = full;
        Ok(Slot::Mem(addr))
    }

    pub(super) fn read_slot(&mut self, slot: &Slot, ty: &Type) -> Result<Val> {
        Ok(match slot {
            Slot::Vars(vars) => Val::Lanes(vars.iter().map(|v| self.b.use_var(*v)).collect()),
            Slot::Mem(addr) => self.load_value(*addr, ty)?,
            Slot::Unsized { addr, len } => {
                let Type::Array(elem, _) = ty else {
                    return Err(unsupported("unsized non-array"));
                };
                Val::Unsized {
                    addr: *addr,
                    len: *len,
                    elem: (**elem).clone(),
                }
            }
        })
    }

    pub(super) fn write_slot(&mut self, slot: &Slot, ty: &Type, v: &Val) -> Result<()> {
        match (slot, v) {
            (Slot::Vars(vars), Val::Lanes(lanes)) => {
                for (var, l) in vars.iter().zip(lanes) {
                    self.def_lane_var(*var, *l);
                }
                Ok(())
            }
            (Slot::Mem(addr), v) => self.store_value(*addr, ty, v),
            _ => Err(unsupported("assigning to an unsized array")),
        }
    }

    /// A float lane constant at the current width.
    pub(super) fn fconst(&mut self, v: f32) -> Value {
        let t = self.reg(LaneKind::F32);
        self.konst(t, u64::from(v.to_bits()))
    }

    /// A constant of type `ty` with these bits (ints sign-extended), made once per block.
    pub(super) fn konst(&mut self, ty: ClifType, bits: u64) -> Value {
        let block = self.b.current_block();
        let key = block.map(|b| (b, ty, bits));
        // Direct-mapped: most constants are the same few zeros and literals. A constant that misses is
        // made again and Cranelift's value numbering merges the copies; a crafted set of constants can
        // only make it miss (a hash map keyed by the shader's literals with a fixed hash could be made to
        // collide, and a keyed hash showed in compile time).
        let slot = (bits ^ (bits >> 23) ^ (bits >> 47) ^ u64::from(ty.bytes())) as usize
            % self.consts.len();
        if let Some(key) = key
            && let Some((k, v)) = self.consts[slot]
            && k == key
        {
            return v;
        }
        let v = match ty {
            types::F32 => self.b.ins().f32const(f32::from_bits(bits as u32)),
            types::F64 => self.b.ins().f64const(f64::from_bits(bits)),
            t if t.is_vector() => self.vsplat_bits(t, bits),
            t => self.b.ins().iconst(t, bits as i64),
        };
        if let Some(key) = key {
            self.consts[slot] = Some((key, v));
        }
        v
    }

    /// The instruction that defines `v` (its first result), for the rewrites that look at operands.
    pub(super) fn defining(&self, v: Value) -> Option<cranelift_codegen::ir::InstructionData> {
        match self.b.func.dfg.value_def(v) {
            cranelift_codegen::ir::ValueDef::Result(inst, 0) => Some(self.b.func.dfg.insts[inst]),
            _ => None,
        }
    }

    /// The value of `v` when it is an `iconst.i32` (an `int` literal).
    pub(super) fn i32_constant(&self, v: Value) -> Option<i32> {
        use cranelift_codegen::ir::{InstructionData, Opcode};
        if let Some(k) = self.splat_i32_constant(v) {
            return Some(k);
        }
        match self.defining(v)? {
            InstructionData::UnaryImm {
                opcode: Opcode::Iconst,
                imm,
            } if self.b.func.dfg.value_type(v) == types::I32 => Some(imm.bits() as i32),
            _ => None,
        }
    }

    /// The value of `v` when it is an `f32const` (a literal, a folded input, a folded expression) or the
    /// negation of one (a literal such as `-3.0`).
    pub(super) fn f32_constant(&self, v: Value) -> Option<f32> {
        use cranelift_codegen::ir::{InstructionData, Opcode};
        if self.b.func.dfg.value_type(v) == types::F32X4 {
            // A quad kernel's literal: the same bits in every lane (its negation is folded below).
            return match self.defining(v)? {
                InstructionData::UnaryConst {
                    opcode: Opcode::Vconst,
                    constant_handle,
                } => {
                    let b = self.b.func.dfg.constants.get(constant_handle).as_slice();
                    let lane = |j: usize| {
                        u32::from_le_bytes([b[4 * j], b[4 * j + 1], b[4 * j + 2], b[4 * j + 3]])
                    };
                    (b.len() == 16 && (1..4).all(|j| lane(j) == lane(0)))
                        .then(|| f32::from_bits(lane(0)))
                }
                InstructionData::Unary {
                    opcode: Opcode::Fneg,
                    arg,
                } => self.f32_constant(arg).map(|c| -c),
                // A scalar constant widened (a specialised input in a quad kernel).
                InstructionData::Unary {
                    opcode: Opcode::Splat,
                    arg,
                } => self.f32_constant(arg),
                _ => None,
            };
        }
        match self.defining(v)? {
            InstructionData::UnaryIeee32 {
                opcode: Opcode::F32const,
                imm,
            } => Some(f32::from_bits(imm.bits())),
            InstructionData::Unary {
                opcode: Opcode::Fneg,
                arg,
            } => match self.defining(arg)? {
                InstructionData::UnaryIeee32 {
                    opcode: Opcode::F32const,
                    imm,
                } => Some(-f32::from_bits(imm.bits())),
                _ => None,
            },
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lane_kind_of_inverts_reg_ty() {
        for k in [
            LaneKind::F32,
            LaneKind::F64,
            LaneKind::I32,
            LaneKind::Bool,
            LaneKind::Ptr,
        ] {
            assert_eq!(lane_kind_of(reg_ty(k)), k);
        }
    }
}
