//! What the lowering does differently at [`Width::X4`]: quad kernels, four shading points in lock step,
//! one `f32x4` lane each (a 2x2 pixel quad: lanes 0 1 / 2 3, dialect section 8).
//!
//! The same lowering serves both widths: a flat value is one Cranelift value per IR lane at either width,
//! an `f32`/`i32`/`i8` for one point or an `f32x4`/`i32x4`/`i32x4` mask for four. This module holds the
//! parts that are width-specific:
//!
//! - **Registers and memory.** Floats are `f32x4`, integers `i32x4`, bools `i32x4` masks (0 or all ones);
//!   pointers (texture handles, unsized arrays' data) stay scalar, as they are the same in every lane.
//!   Memory in the quad layout is the single-point layout with every 4-byte lane widened to 16 bytes
//!   (lane `j` of the value at offset `o` is at `4 * o + 4 * j`), so an array of `float3` is an array of
//!   three `f32x4` per element (structure of arrays). The argument, instance and state blocks of a quad
//!   entry are in this layout ([`crate::abi`]); the elements of unsized arrays, which the host owns, stay
//!   in the single-point layout and are shared by the four lanes.
//! - **Masked control flow.** A variable holds the lanes that are executing (`exec`). A divergent `if`
//!   runs each side under its share of the lanes, skipping a side no lane takes; a loop runs while any
//!   lane is in it; `break`, `continue` and `return` take their lanes out of `exec` (into the loop's break
//!   and continue masks; a returning lane simply stops), and the lanes that go on after a statement are
//!   the union of those that reached its end. Every write (locals, memory, results) keeps the old value in
//!   lanes that are not executing, so lanes that are off compute values nobody sees. Until the first
//!   divergent statement the mask is known to be full and writes are plain.
//! - **Lanes one at a time.** What has no vector form (integer division, shifts by a per-lane count,
//!   indexing with a per-lane index, the runtime's texture, spectrum and BSDF services, the builtins that
//!   are not yet lowered at four lanes) is done for each lane in turn with the single-point lowering of the
//!   same operation, so those results are the single-point ones bit for bit.
//! - **Derivatives.** `ddx`/`ddy` are the fine differences across the quad: lane 1 - lane 0 for lanes 0
//!   and 1, lane 3 - lane 2 for lanes 2 and 3 (x); lane 2 - lane 0 and lane 3 - lane 1 (y). Any expression
//!   can be differentiated; texture lookups take their level of detail from the derivatives of their
//!   coordinates.

use crate::error::Result;
use crate::layout::{LaneKind, flat_lanes, is_flat, lane_offsets, size_align};
use cranelift_codegen::entity::EntityRef;
use cranelift_codegen::ir::condcodes::IntCC;
use cranelift_codegen::ir::{
    ConstantData, InstBuilder, MemFlagsData, Type as ClifType, Value, types,
};
use cranelift_frontend::Variable;
use cranelift_module::Module;
use metasl_ir::{Axis, ExprId, Stmt, Type};
use smallvec::SmallVec;

use crate::lower::place::LocBase;
use crate::lower::values::{LaneValues, Val};
use crate::lower::{Lower, unsupported};
use crate::width::Width;

/// The masks of one loop (or `switch`) in a quad kernel: the lanes that left it by `break`, and (loops
/// only) the lanes that skipped to the next iteration by `continue`.
#[derive(Clone, Copy, Debug)]
pub(super) struct LaneExits {
    pub(super) broke: Variable,
    pub(super) continued: Option<Variable>,
}

/// Where `break` and `continue` go in a quad kernel: out of a divergent loop or `switch` by masks, or
/// out of a uniform loop ([`super::uniform`]) by a jump, every executing lane together.
#[derive(Clone, Copy, Debug)]
pub(super) enum QuadTarget {
    Masked(LaneExits),
    Uniform {
        exit: cranelift_codegen::ir::Block,
        cont: Option<cranelift_codegen::ir::Block>,
    },
}

impl<'a, 'b, 'c, M: Module> Lower<'a, 'b, 'c, M> {
    /// Whether this is a quad kernel (or the part of one being lowered at four lanes).
    pub(super) fn x4(&self) -> bool {
        self.width == Width::X4
    }

    /// The register type of one IR lane of kind `k` at the current width.
    pub(super) fn reg(&self, k: LaneKind) -> ClifType {
        match (self.width, k) {
            (Width::Scalar, k) => crate::lower::values::reg_ty(k),
            (Width::X4, LaneKind::F32) => types::F32X4,
            (Width::X4, LaneKind::I32 | LaneKind::Bool) => types::I32X4,
            (Width::X4, k) => crate::lower::values::reg_ty(k),
        }
    }

    /// Bytes of memory per byte of the single-point layout: 1, or 4 in the quad layout.
    pub(super) fn scale(&self) -> u32 {
        self.width.lanes() as u32
    }

    /// `size_align` in the current layout.
    pub(super) fn mem_size_align(&self, ty: &Type) -> (u32, u32) {
        let (s, a) = size_align(self.ir(), ty);
        if self.x4() { (s * 4, 16) } else { (s, a) }
    }

    /// `mask` as the integer vector of its lanes (`i32x4`), whatever vector type it has.
    fn as_i32x4(&mut self, v: Value) -> Value {
        let t = self.b.func.dfg.value_type(v);
        if t == types::I32X4 {
            v
        } else {
            self.b.ins().bitcast(
                types::I32X4,
                MemFlagsData::new().with_endianness(cranelift_codegen::ir::Endianness::Little),
                v,
            )
        }
    }

    /// `c ? a : b` lane by lane for an `i32x4` mask `c` and vector operands.
    pub(super) fn bitselect_lanes(&mut self, c: Value, a: Value, b: Value) -> Value {
        let t = self.b.func.dfg.value_type(a);
        let c = if t == types::I32X4 {
            c
        } else {
            self.b.ins().bitcast(
                t,
                MemFlagsData::new().with_endianness(cranelift_codegen::ir::Endianness::Little),
                c,
            )
        };
        self.b.ins().bitselect(c, a, b)
    }

    /// The executing lanes.
    pub(super) fn exec_mask(&mut self) -> Value {
        let var = self.exec.expect("quad kernel");
        self.b.use_var(var)
    }

    pub(super) fn set_exec(&mut self, m: Value) {
        let var = self.exec.expect("quad kernel");
        self.b.def_var(var, m);
    }

    /// The value to write into a lane register or memory lane holding `old`: `new` in executing lanes,
    /// `old` elsewhere (plain `new` in single-point code and while the mask is known to be full).
    pub(super) fn blend_exec(&mut self, new: Value, old: impl FnOnce(&mut Self) -> Value) -> Value {
        let t = self.b.func.dfg.value_type(new);
        if !self.x4() || self.exec_full || !t.is_vector() {
            return new;
        }
        let old = old(self);
        let m = self.exec_mask();
        self.bitselect_lanes(m, new, old)
    }

    /// Defines variable `var` as `new` in the executing lanes.
    ///
    /// A local declared in the region being lowered is written in every lane: the lanes that are off
    /// here were off at its declaration too (a region's lanes only shrink, by `break`, `continue` and
    /// `return`), or have left its scope for good, so none of them reads it again. Only writes in a
    /// region nested deeper than the declaration keep the other lanes' values, and so do writes of
    /// variables with no recorded declaration (parameters, results, `out` arguments, temporaries).
    /// Blending only where it is needed keeps the old values dead, which matters most in loops.
    pub(super) fn def_lane_var(&mut self, var: Variable, new: Value) {
        if self.x4()
            && let Some(&d) = self.var_depth.get(var.index())
            && d != u32::MAX
            && d >= self.region_depth
        {
            self.b.def_var(var, new);
            return;
        }
        let v = self.blend_exec(new, |lw| lw.b.use_var(var));
        self.b.def_var(var, v);
    }

    /// Records that the variables of a local are declared here (its `Init`).
    pub(super) fn declare_here(&mut self, vars: &[Variable]) {
        for v in vars {
            let i = v.index();
            if self.var_depth.len() <= i {
                self.var_depth.resize(i + 1, u32::MAX);
            }
            self.var_depth[i] = self.region_depth;
        }
    }

    /// Stores `v` at `addr + off` in the executing lanes.
    pub(super) fn store_exec(&mut self, v: Value, addr: Value, off: i32) {
        let t = self.b.func.dfg.value_type(v);
        let v = self.blend_exec(v, |lw| {
            lw.b.ins().load(t, MemFlagsData::trusted(), addr, off)
        });
        self.b.ins().store(MemFlagsData::trusted(), v, addr, off);
    }

    /// Whether any lane of mask `m` is set (an `i8`).
    pub(super) fn any_lane(&mut self, m: Value) -> Value {
        self.b.ins().vany_true(m)
    }

    /// All lanes set.
    pub(super) fn full_mask(&mut self) -> Value {
        self.konst(types::I32X4, u64::MAX)
    }

    /// A vector constant of type `ty` with `bits` in every lane.
    pub(super) fn vsplat_bits(&mut self, ty: ClifType, bits: u64) -> Value {
        let lane = ty.lane_type();
        let bytes: Vec<u8> = match lane.bytes() {
            8 => std::iter::repeat_n(bits.to_le_bytes(), 2)
                .flatten()
                .collect(),
            _ => std::iter::repeat_n((bits as u32).to_le_bytes(), 4)
                .flatten()
                .collect(),
        };
        let c = self.b.func.dfg.constants.insert(ConstantData::from(bytes));
        self.b.ins().vconst(ty, c)
    }

    /// A lane register of kind `k` from one scalar register: the same in every lane.
    pub(super) fn widen(&mut self, k: LaneKind, v: Value) -> Value {
        if !self.x4() {
            return v;
        }
        match k {
            LaneKind::F32 => self.b.ins().splat(types::F32X4, v),
            LaneKind::I32 => self.b.ins().splat(types::I32X4, v),
            LaneKind::Bool => {
                let wide = self.b.ins().bmask(types::I32, v);
                self.b.ins().splat(types::I32X4, wide)
            }
            _ => v,
        }
    }

    /// Lane `j` of a lane register of kind `k`, as a single-point register.
    pub(super) fn lane_of(&mut self, k: LaneKind, v: Value, j: u8) -> Value {
        if !self.b.func.dfg.value_type(v).is_vector() {
            return v;
        }
        match k {
            LaneKind::Bool => {
                let x = self.b.ins().extractlane(v, j);
                self.b.ins().icmp_imm_s(IntCC::NotEqual, x, 0)
            }
            _ => self.b.ins().extractlane(v, j),
        }
    }

    /// The lane register holding `lanes[j]` in lane `j` (single-point registers of kind `k`).
    pub(super) fn gather_lanes(&mut self, k: LaneKind, lanes: &[Value]) -> Value {
        match k {
            LaneKind::F32 | LaneKind::I32 | LaneKind::Bool => {
                let lanes: SmallVec<[Value; 4]> = lanes
                    .iter()
                    .map(|&x| {
                        if k == LaneKind::Bool {
                            self.b.ins().bmask(types::I32, x)
                        } else {
                            x
                        }
                    })
                    .collect();
                let vt = if k == LaneKind::F32 {
                    types::F32X4
                } else {
                    types::I32X4
                };
                let mut acc = self.b.ins().splat(vt, lanes[0]);
                for (j, &x) in lanes.iter().enumerate().skip(1) {
                    acc = self.b.ins().insertlane(acc, x, j as u8);
                }
                acc
            }
            _ => lanes[0],
        }
    }

    /// Lane `j` of value `v` of type `ty` as a single-point value (arrays copied into single-point layout).
    pub(super) fn value_lane(&mut self, v: &Val, ty: &Type, j: u8) -> Result<Val> {
        let m = self.ir();
        match v {
            Val::Lanes(lanes) => {
                let kinds = if is_flat(m, ty) {
                    flat_lanes(m, ty)
                } else {
                    return Err(unsupported("a value whose lanes do not match its type"));
                };
                let kinds: SmallVec<[LaneKind; 4]> = if kinds.len() == lanes.len() {
                    kinds.into_iter().collect()
                } else {
                    // A scalar standing for every lane of a vector (broadcast).
                    std::iter::repeat_n(kinds[0], lanes.len()).collect()
                };
                let out: LaneValues = lanes
                    .iter()
                    .zip(&kinds)
                    .map(|(&x, &k)| self.lane_of(k, x, j))
                    .collect();
                Ok(Val::Lanes(out))
            }
            Val::Mem { addr, ty } => {
                let (size, align) = size_align(m, ty);
                let width = self.width;
                self.width = Width::Scalar;
                let dst = self.stack_alloc(size, align);
                self.width = width;
                let dst = dst?;
                let fl = MemFlagsData::trusted();
                for (k, o) in flat_lanes(m, ty).into_iter().zip(lane_offsets(m, ty)) {
                    let raw = match k {
                        LaneKind::F32 => types::F32,
                        LaneKind::Ptr => types::I64,
                        LaneKind::F64 => types::F64,
                        _ => types::I32,
                    };
                    let from = if k == LaneKind::Ptr {
                        4 * o
                    } else {
                        4 * o + 4 * u32::from(j)
                    };
                    let x = self.b.ins().load(raw, fl, *addr, from as i32);
                    self.b.ins().store(fl, x, dst, o as i32);
                }
                Ok(Val::Mem {
                    addr: dst,
                    ty: ty.clone(),
                })
            }
            Val::Unsized { len, .. } if !self.shared_elements(*len) => Err(unsupported(
                "an unsized array parameter bound to a local array, passed to a builtin, in a quad \
                 kernel",
            )),
            Val::Unsized { .. } => Ok(v.clone()),
        }
    }

    /// Whether the elements of an unsized array with length `len` are shared by the lanes (in the
    /// single-point layout: the host's arrays, one length `i32`) rather than in the quad layout (a
    /// sized array of the quad kernel bound to an unsized parameter, whose length is four lanes).
    pub(super) fn shared_elements(&self, len: Value) -> bool {
        !self.b.func.dfg.value_type(len).is_vector()
    }

    /// The quad value whose lane `j` is `per_lane[j]` (single-point values of type `ty`).
    pub(super) fn value_from_lanes(&mut self, per_lane: &[Val], ty: &Type) -> Result<Val> {
        let m = self.ir();
        match &per_lane[0] {
            Val::Lanes(first) => {
                let n = first.len();
                let kinds = flat_lanes(m, ty);
                let mut out = LaneValues::with_capacity(n);
                for i in 0..n {
                    let k = kinds.get(i).copied().unwrap_or(kinds[0]);
                    let lanes: SmallVec<[Value; 4]> =
                        per_lane.iter().map(|v| v.lanes()[i]).collect();
                    out.push(self.gather_lanes(k, &lanes));
                }
                Ok(Val::Lanes(out))
            }
            Val::Mem { ty: mty, .. } => {
                let mty = mty.clone();
                let (size, align) = self.mem_size_align(&mty);
                let dst = self.stack_alloc(size, align)?;
                let fl = MemFlagsData::trusted();
                for (j, v) in per_lane.iter().enumerate() {
                    let Val::Mem { addr, .. } = v else {
                        return Err(unsupported("lanes of different shapes"));
                    };
                    for (k, o) in flat_lanes(m, &mty).into_iter().zip(lane_offsets(m, &mty)) {
                        let raw = match k {
                            LaneKind::F32 => types::F32,
                            LaneKind::Ptr => types::I64,
                            LaneKind::F64 => types::F64,
                            _ => types::I32,
                        };
                        if k == LaneKind::Ptr && j > 0 {
                            continue;
                        }
                        let x = self.b.ins().load(raw, fl, *addr, o as i32);
                        let to = if k == LaneKind::Ptr {
                            4 * o
                        } else {
                            4 * o + 4 * j as u32
                        };
                        self.b.ins().store(fl, x, dst, to as i32);
                    }
                }
                Ok(Val::Mem { addr: dst, ty: mty })
            }
            Val::Unsized { .. } => Ok(per_lane[0].clone()),
        }
    }

    /// Runs `f` once per lane with the lowering at one point (each lane's values extracted by the
    /// caller), then restores four lanes. Writes inside `f` are plain: `f` works on single-point
    /// temporaries, and the caller writes the combined result under the mask.
    pub(super) fn at_one_point<T>(&mut self, f: impl FnOnce(&mut Self) -> Result<T>) -> Result<T> {
        let (width, full) = (self.width, self.exec_full);
        self.width = Width::Scalar;
        self.exec_full = true;
        let r = f(self);
        self.width = width;
        self.exec_full = full;
        r
    }

    /// Fine `ddx` (axis x) or `ddy` of the four lanes of `v`.
    pub(super) fn quad_difference(&mut self, axis: Axis, v: Value) -> Value {
        let (hi, lo): ([u8; 4], [u8; 4]) = match axis {
            Axis::X => ([1, 1, 3, 3], [0, 0, 2, 2]),
            Axis::Y => ([2, 3, 2, 3], [0, 1, 0, 1]),
        };
        let bytes = self.b.ins().bitcast(
            types::I8X16,
            MemFlagsData::new().with_endianness(cranelift_codegen::ir::Endianness::Little),
            v,
        );
        let mut pick = |lanes: [u8; 4]| {
            let mask: Vec<u8> = lanes
                .iter()
                .flat_map(|&l| (0..4).map(move |k| l * 4 + k))
                .collect();
            let imm = self.b.func.dfg.immediates.push(ConstantData::from(mask));
            let s = self.b.ins().shuffle(bytes, bytes, imm);
            self.b.ins().bitcast(
                types::F32X4,
                MemFlagsData::new().with_endianness(cranelift_codegen::ir::Endianness::Little),
                s,
            )
        };
        let a = pick(hi);
        let b = pick(lo);
        self.b.ins().fsub(a, b)
    }

    /// `ddx(arg)`/`ddy(arg)` in a quad kernel: the argument at four lanes, then the lane differences
    /// of each float lane.
    pub(super) fn quad_derivative(&mut self, axis: Axis, arg: ExprId) -> Result<Val> {
        let lanes = self.lanes_of(arg)?;
        let out = lanes
            .iter()
            .map(|&v| {
                if self.b.func.dfg.value_type(v) == types::F32X4 {
                    self.quad_difference(axis, v)
                } else {
                    // Integer-valued arguments are converted by sema; anything else has no slope.
                    self.konst(types::F32X4, 0)
                }
            })
            .collect();
        Ok(Val::Lanes(out))
    }

    // ---- masked control flow ----------------------------------------------------------------

    /// Whether `stmts` can take lanes out of the flow that reaches their end (`break`, `continue` or
    /// `return` anywhere inside, except `break`/`continue` of a loop or `switch` inside them).
    pub(super) fn may_leave(stmts: &[Stmt], in_loop: bool, in_switch: bool) -> bool {
        stmts.iter().any(|s| match s {
            Stmt::Return(_) => true,
            Stmt::Break => !in_loop && !in_switch,
            Stmt::Continue => !in_loop,
            Stmt::If { then, else_, .. } => {
                Self::may_leave(then, in_loop, in_switch)
                    || Self::may_leave(else_, in_loop, in_switch)
            }
            Stmt::Loop { body, continuing } => {
                Self::may_leave(body, true, false) || Self::may_leave(continuing, true, false)
            }
            Stmt::Switch { cases, .. } => cases
                .iter()
                .any(|c| Self::may_leave(&c.body, in_loop, true)),
            Stmt::Block(b) => Self::may_leave(b, in_loop, in_switch),
            Stmt::Expr(_) | Stmt::Init { .. } => false,
        })
    }

    /// A mask variable starting at no lanes.
    fn mask_var(&mut self) -> Variable {
        let var = self.b.declare_var(types::I32X4);
        let z = self.konst(types::I32X4, 0);
        self.b.def_var(var, z);
        var
    }

    fn or_into(&mut self, var: Variable, m: Value) {
        let old = self.b.use_var(var);
        let new = self.b.ins().bor(old, m);
        self.b.def_var(var, new);
    }

    /// Runs `body` under the lanes of `m`, skipping it when no lane is set; adds the lanes that reach
    /// its end to `after`.
    fn masked_part(
        &mut self,
        m: Value,
        after: Variable,
        body: impl FnOnce(&mut Self) -> Result<()>,
    ) -> Result<()> {
        let (run, skip) = (self.b.create_block(), self.b.create_block());
        let any = self.any_lane(m);
        self.b.ins().brif(any, run, &[], skip, &[]);
        self.enter(run);
        self.set_exec(m);
        self.region_depth += 1;
        let uniform = std::mem::replace(&mut self.uniform_ctx, false);
        let r = body(self);
        self.uniform_ctx = uniform;
        self.region_depth -= 1;
        r?;
        if !self.is_filled() {
            let reached = self.exec_mask();
            self.or_into(after, reached);
            self.b.ins().jump(skip, &[]);
        }
        self.enter(skip);
        Ok(())
    }

    /// A divergent `if`: each side under its lanes.
    pub(super) fn quad_if(&mut self, c: Value, then: &[Stmt], else_: &[Stmt]) -> Result<()> {
        let full = self.exec_full;
        let leaves = Self::may_leave(then, false, false) || Self::may_leave(else_, false, false);
        let old = self.exec_mask();
        let c = self.as_i32x4(c);
        let mt = self.b.ins().band(old, c);
        let me = self.b.ins().band_not(old, c);
        let after = self.mask_var();
        self.exec_full = false;
        if !then.is_empty() {
            self.masked_part(mt, after, |lw| lw.block(then))?;
        } else {
            self.or_into(after, mt);
        }
        if !else_.is_empty() {
            self.masked_part(me, after, |lw| lw.block(else_))?;
        } else {
            self.or_into(after, me);
        }
        let rest = self.b.use_var(after);
        self.set_exec(rest);
        // Without a way out, the lanes after the `if` are those before it.
        self.exec_full = full && !leaves;
        Ok(())
    }

    /// `c ? then : else` in a quad kernel when an arm cannot be evaluated in every lane: each arm under
    /// its lanes, the results merged.
    pub(super) fn quad_select(
        &mut self,
        c: Value,
        then: ExprId,
        else_: ExprId,
        ty: &Type,
    ) -> Result<Val> {
        let full = self.exec_full;
        let old = self.exec_mask();
        let c = self.as_i32x4(c);
        let mt = self.b.ins().band(old, c);
        let me = self.b.ins().band_not(old, c);
        let slot = self.new_slot(ty)?;
        self.exec_full = false;
        let unused = self.mask_var();
        for (m, e) in [(mt, then), (me, else_)] {
            self.masked_part(m, unused, |lw| {
                let v = lw.expr(e)?;
                lw.write_slot(&slot, ty, &v)
            })?;
        }
        self.set_exec(old);
        self.exec_full = full;
        self.read_slot(&slot, ty)
    }

    /// A loop in a quad kernel: the body runs while any lane is in the loop.
    pub(super) fn quad_loop(&mut self, body: &[Stmt], continuing: &[Stmt]) -> Result<()> {
        let full = self.exec_full;
        let exits = LaneExits {
            broke: self.mask_var(),
            continued: Some(self.mask_var()),
        };
        let (header, exit) = (self.b.create_block(), self.b.create_block());
        self.b.ins().jump(header, &[]);
        self.b.switch_to_block(header);
        self.exec_full = false;
        self.quad_targets.push(QuadTarget::Masked(exits));
        self.region_depth += 1;
        let uniform = std::mem::replace(&mut self.uniform_ctx, false);
        let r = self.quad_loop_body(body, continuing, exits);
        self.uniform_ctx = uniform;
        self.region_depth -= 1;
        r?;
        self.quad_targets.pop();
        self.quad_back_edge(header, exit);
        let broke = self.b.use_var(exits.broke);
        self.set_exec(broke);
        // Lanes leave a loop only by `break` (into `broke`) or `return`.
        self.exec_full = full && !Self::may_leave(body, true, false);
        Ok(())
    }

    fn quad_loop_body(
        &mut self,
        body: &[Stmt],
        continuing: &[Stmt],
        exits: LaneExits,
    ) -> Result<()> {
        self.block(body)?;
        if !self.is_filled() {
            // Lanes that continued go on with the `continuing` part.
            let cont = exits.continued.expect("loop");
            let back = self.b.use_var(cont);
            let now = self.exec_mask();
            let m = self.b.ins().bor(now, back);
            self.set_exec(m);
            let z = self.konst(types::I32X4, 0);
            self.b.def_var(cont, z);
            self.block(continuing)?;
        }
        Ok(())
    }

    /// A `switch` in a quad kernel: each case under the lanes whose selector matches it or that fell
    /// through from the case before.
    pub(super) fn quad_switch(
        &mut self,
        sel: Value,
        cases: &[metasl_ir::SwitchCase],
    ) -> Result<()> {
        let full = self.exec_full;
        let old = self.exec_mask();
        let exits = LaneExits {
            broke: self.mask_var(),
            continued: None,
        };
        // Lanes matching some listed value; the default takes the others.
        let mut matched_any = self.konst(types::I32X4, 0);
        let mut matches = Vec::with_capacity(cases.len());
        for c in cases {
            let mut m = self.konst(types::I32X4, 0);
            for v in &c.values {
                let k = self.konst(types::I32X4, i64::from(*v) as u64);
                let eq = self.b.ins().icmp(IntCC::Equal, sel, k);
                m = self.b.ins().bor(m, eq);
            }
            matched_any = self.b.ins().bor(matched_any, m);
            matches.push(m);
        }
        self.exec_full = false;
        self.quad_targets.push(QuadTarget::Masked(exits));
        let falling = self.mask_var();
        for (c, m) in cases.iter().zip(matches) {
            let m = if c.default {
                let others = self.b.ins().bnot(matched_any);
                self.b.ins().bor(m, others)
            } else {
                m
            };
            let entering = self.b.ins().band(old, m);
            let fell = self.b.use_var(falling);
            let here = self.b.ins().bor(entering, fell);
            let z = self.konst(types::I32X4, 0);
            self.b.def_var(falling, z);
            self.masked_part(here, falling, |lw| lw.block(&c.body))?;
        }
        self.quad_targets.pop();
        let broke = self.b.use_var(exits.broke);
        let fell = self.b.use_var(falling);
        let mut rest = self.b.ins().bor(broke, fell);
        if !cases.iter().any(|c| c.default) {
            // Without a default, lanes matching no case go on after the `switch`.
            let unmatched = self.b.ins().band_not(old, matched_any);
            rest = self.b.ins().bor(rest, unmatched);
        }
        self.set_exec(rest);
        self.exec_full = full && !cases.iter().any(|c| Self::may_leave(&c.body, false, true));
        Ok(())
    }

    /// `break` or `continue` in a quad kernel: the executing lanes leave, by masks or, out of a uniform
    /// loop, by a jump.
    pub(super) fn quad_break(&mut self, is_continue: bool) {
        enum Exit {
            Lanes(Variable),
            Jump(cranelift_codegen::ir::Block),
        }
        let exit = if is_continue {
            // The innermost loop's (a `switch` passes `continue` on).
            self.quad_targets.iter().rev().find_map(|t| match t {
                QuadTarget::Masked(e) => e.continued.map(Exit::Lanes),
                QuadTarget::Uniform { cont, .. } => cont.map(Exit::Jump),
            })
        } else {
            self.quad_targets.last().map(|t| match t {
                QuadTarget::Masked(e) => Exit::Lanes(e.broke),
                QuadTarget::Uniform { exit, .. } => Exit::Jump(*exit),
            })
        };
        match exit {
            Some(Exit::Lanes(var)) => {
                let m = self.exec_mask();
                self.or_into(var, m);
                let z = self.konst(types::I32X4, 0);
                self.set_exec(z);
            }
            Some(Exit::Jump(block)) => {
                if is_continue {
                    self.continued.push(block);
                }
                self.b.ins().jump(block, &[]);
                self.continue_unreachable();
            }
            None => {}
        }
    }

    /// The value of a uniform condition (an `i32x4` mask all executing lanes agree on), as an `i8`:
    /// whether an executing lane has it set.
    pub(super) fn uniform_condition(&mut self, c: Value) -> Value {
        let c = self.as_i32x4(c);
        let m = if self.exec_full {
            c
        } else {
            let e = self.exec_mask();
            self.b.ins().band(c, e)
        };
        self.any_lane(m)
    }

    /// A uniform `if` in a quad kernel: a real branch; every executing lane takes the same side.
    pub(super) fn quad_uniform_if(
        &mut self,
        c: Value,
        then: &[Stmt],
        else_: &[Stmt],
    ) -> Result<()> {
        let full = self.exec_full;
        let leaves = Self::may_leave(then, false, false) || Self::may_leave(else_, false, false);
        let cs = self.uniform_condition(c);
        let (tb, eb, merge) = (
            self.b.create_block(),
            self.b.create_block(),
            self.b.create_block(),
        );
        self.b.ins().brif(cs, tb, &[], eb, &[]);
        for (block, body) in [(tb, then), (eb, else_)] {
            self.enter(block);
            self.block(body)?;
            if !self.is_filled() {
                self.b.ins().jump(merge, &[]);
            }
        }
        self.enter(merge);
        self.exec_full = full && !leaves;
        Ok(())
    }

    /// A uniform loop in a quad kernel: a real loop, left by jumps, that also ends when no lane is left
    /// in it (every lane returned).
    pub(super) fn quad_uniform_loop(&mut self, body: &[Stmt], continuing: &[Stmt]) -> Result<()> {
        let full = self.exec_full;
        let (header, cont, exit) = (
            self.b.create_block(),
            self.b.create_block(),
            self.b.create_block(),
        );
        self.b.ins().jump(header, &[]);
        self.b.switch_to_block(header);
        self.quad_targets.push(QuadTarget::Uniform {
            exit,
            cont: Some(cont),
        });
        let r = self.block(body);
        self.quad_targets.pop();
        r?;
        if self.continued.contains(&cont) {
            if !self.is_filled() {
                self.b.ins().jump(cont, &[]);
            }
            self.enter(cont);
        }
        self.block(continuing)?;
        self.quad_back_edge(header, exit);
        self.exec_full = full && !Self::may_leave(body, true, false);
        Ok(())
    }

    /// The end of a quad kernel's loop body: a check point, then round again while any lane is in the
    /// loop; the code after the loop continues in `exit`.
    fn quad_back_edge(
        &mut self,
        header: cranelift_codegen::ir::Block,
        exit: cranelift_codegen::ir::Block,
    ) {
        if !self.is_filled() {
            self.check_point();
            let m = self.exec_mask();
            let any = self.any_lane(m);
            self.b.ins().brif(any, header, &[], exit, &[]);
        }
        self.b.seal_block(header);
        self.enter(exit);
    }

    /// `return` in a quad kernel: the value is written in the executing lanes, which then stop; in
    /// uniform control flow (every executing lane returns) by a jump to the end of the function.
    pub(super) fn quad_return(&mut self, value: Option<ExprId>) -> Result<()> {
        self.set_return_value(value)?;
        if self.uniform_ctx {
            let frame = self.frames.last_mut().expect("frame");
            let rb = *frame.ret_block.get_or_insert_with(|| self.b.create_block());
            self.b.ins().jump(rb, &[]);
            self.continue_unreachable();
            return Ok(());
        }
        let z = self.konst(types::I32X4, 0);
        self.set_exec(z);
        Ok(())
    }

    /// Whether `e` is uniform in the function being lowered ([`super::uniform`]).
    pub(super) fn is_uniform(&self, e: ExprId) -> bool {
        self.frame()
            .uniform
            .as_ref()
            .is_some_and(|u| u.expr(self.ir(), e))
    }

    /// Whether loop statement `s` of the function being lowered is uniform.
    pub(super) fn is_uniform_loop(&self, s: &Stmt) -> bool {
        self.frame()
            .uniform
            .as_ref()
            .is_some_and(|u| u.is_uniform_loop(s))
    }
}

/// Where the lanes written through a [`LocBase::PerLane`] location come from.
pub(super) enum PerLaneSource {
    /// A flat value's lane registers.
    Lanes(LaneValues),
    /// A value in memory in the quad layout.
    Mem(Value),
}

/// Refuses what quad kernels do not lower: doubles (there is no four-lane `f64` register).
pub(super) fn check_quad_support(
    ir: &metasl_ir::Module,
    func: metasl_ir::FunctionId,
) -> Result<()> {
    let mut todo = vec![func];
    let mut seen = std::collections::HashSet::new();
    while let Some(f) = todo.pop() {
        if !seen.insert(f) {
            continue;
        }
        let fun = ir.function(f);
        let double = |t: &Type| t.scalar() == Some(metasl_ir::Scalar::Double);
        if fun.locals.iter().any(|l| double(&l.ty)) || fun.exprs.iter().any(|e| double(&e.ty)) {
            return Err(unsupported(&format!(
                "double values in a quad kernel (in `{}`)",
                fun.name
            )));
        }
        for e in &fun.exprs {
            if let metasl_ir::Expr::Call { func, .. } = &e.kind {
                todo.push(*func);
            }
        }
    }
    Ok(())
}

impl<'a, 'b, 'c, M: Module> Lower<'a, 'b, 'c, M> {
    /// `x cc k` for an integer lane register at either width.
    pub(super) fn icmp_k(&mut self, cc: IntCC, x: Value, k: i64) -> Value {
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
    pub(super) fn per_lane_element(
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
    pub(super) fn per_lane_load(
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
    pub(super) fn per_lane_store(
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

impl<'a, 'b, 'c, M: Module> Lower<'a, 'b, 'c, M> {
    /// `a && b` / `a || b` in a quad kernel: `b` is evaluated in the lanes where it decides the result.
    pub(super) fn quad_short_circuit(&mut self, and: bool, a: Value, rhs: ExprId) -> Result<Val> {
        let full = self.exec_full;
        let old = self.exec_mask();
        let m = if and {
            self.b.ins().band(old, a)
        } else {
            self.b.ins().band_not(old, a)
        };
        let r = self.mask_var();
        let unused = self.mask_var();
        self.exec_full = false;
        self.masked_part(m, unused, |lw| {
            let v = lw.scalar(rhs)?;
            lw.def_lane_var(r, v);
            Ok(())
        })?;
        self.set_exec(old);
        self.exec_full = full;
        let rv = self.b.use_var(r);
        let out = if and {
            self.b.ins().band(a, rv)
        } else {
            self.b.ins().bor(a, rv)
        };
        Ok(Val::Lanes(smallvec::smallvec![out]))
    }

    /// An integer operation without a vector form, done for each lane with `f` at one point
    /// (`args` are `i32x4` registers; `f` gets and returns `i32` ones).
    pub(super) fn per_lane_ints(
        &mut self,
        args: &[Value],
        mut f: impl FnMut(&mut Self, &[Value]) -> Value,
    ) -> Value {
        let mut lanes: SmallVec<[Value; 4]> = SmallVec::new();
        for j in 0..4u8 {
            let a: SmallVec<[Value; 2]> = args
                .iter()
                .map(|&x| self.b.ins().extractlane(x, j))
                .collect();
            let width = std::mem::replace(&mut self.width, Width::Scalar);
            lanes.push(f(self, &a));
            self.width = width;
        }
        self.gather_lanes(LaneKind::I32, &lanes)
    }

    /// `f` (the single-point lowering of an operation on values `args` of the given types, giving a
    /// value of type `out`) once per lane on that lane's values; the four results as one quad value.
    pub(super) fn per_lane(
        &mut self,
        args: &[(&Val, &Type)],
        out: &Type,
        mut f: impl FnMut(&mut Self, Vec<Val>) -> Result<Val>,
    ) -> Result<Val> {
        let mut results = Vec::with_capacity(4);
        for j in 0..4u8 {
            let mut lane_args = Vec::with_capacity(args.len());
            for (v, t) in args {
                lane_args.push(self.value_lane(v, t, j)?);
            }
            results.push(self.at_one_point(|lw| f(lw, lane_args))?);
        }
        if *out == Type::Void
            || results[0].lanes().is_empty() && matches!(results[0], Val::Lanes(_))
        {
            return Ok(Val::Lanes(LaneValues::new()));
        }
        self.value_from_lanes(&results, out)
    }
}

impl<'a, 'b, 'c, M: Module> Lower<'a, 'b, 'c, M> {
    /// The pointer at offset `at` (in the current layout) of a block: in the quad layout its two words
    /// are lane 0 of two widened lanes (`at` and `at + 16`).
    pub(super) fn load_block_ptr(&mut self, base: Value, at: i32) -> Value {
        let fl = MemFlagsData::trusted();
        if !self.x4() {
            return self.b.ins().load(self.ptr, fl, base, at);
        }
        let lo = self.b.ins().load(types::I32, fl, base, at);
        let hi = self.b.ins().load(types::I32, fl, base, at + 16);
        let lo = self.b.ins().uextend(types::I64, lo);
        let hi = self.b.ins().uextend(types::I64, hi);
        let hi = self.b.ins().ishl_imm_u(hi, 32);
        self.b.ins().bor(hi, lo)
    }
}

impl<'a, 'b, 'c, M: Module> Lower<'a, 'b, 'c, M> {
    /// `rsqrt` on four lanes, rounded as on one ([`Self::rsqrt`]): `1 / sqrt(x)` in `f64`, two lanes
    /// at a time, then one rounding to `f32`.
    pub(super) fn rsqrt_x4(&mut self, x: Value) -> Value {
        let le = MemFlagsData::new().with_endianness(cranelift_codegen::ir::Endianness::Little);
        let shuffle = |lw: &mut Self, a: Value, b: Value, words: [u8; 4]| {
            let mask: Vec<u8> = words
                .iter()
                .flat_map(|&w| (0..4).map(move |k| w * 4 + k))
                .collect();
            let imm = lw.b.func.dfg.immediates.push(ConstantData::from(mask));
            let a = lw.b.ins().bitcast(types::I8X16, le, a);
            let b = lw.b.ins().bitcast(types::I8X16, le, b);
            let s = lw.b.ins().shuffle(a, b, imm);
            lw.b.ins().bitcast(types::F32X4, le, s)
        };
        let high = shuffle(self, x, x, [2, 3, 2, 3]);
        let one = self.vsplat_bits(types::F64X2, 1.0f64.to_bits());
        let mut halves = [x, high].map(|h| {
            let wide = self.b.ins().fvpromote_low(h);
            let root = self.b.ins().sqrt(wide);
            let r = self.b.ins().fdiv(one, root);
            self.b.ins().fvdemote(r)
        });
        let [lo, hi] = &mut halves;
        shuffle(self, *lo, *hi, [0, 1, 4, 5])
    }
}

impl<'a, 'b, 'c, M: Module> Lower<'a, 'b, 'c, M> {
    /// The value of every lane of `v` when it is an `i32x4` constant with the same value in each (the
    /// quad form of an `int` literal), for the rewrites that want a scalar.
    pub(super) fn splat_i32_constant(&self, v: Value) -> Option<i32> {
        use cranelift_codegen::ir::{InstructionData, Opcode};
        if self.b.func.dfg.value_type(v) != types::I32X4 {
            return None;
        }
        // Not a mask: those are I32X4 too, but come from comparisons, never from `konst`.
        let InstructionData::UnaryConst {
            opcode: Opcode::Vconst,
            constant_handle,
        } = self.defining(v)?
        else {
            return None;
        };
        let bytes = self.b.func.dfg.constants.get(constant_handle).as_slice();
        let lane = |j: usize| {
            i32::from_le_bytes([
                bytes[4 * j],
                bytes[4 * j + 1],
                bytes[4 * j + 2],
                bytes[4 * j + 3],
            ])
        };
        (bytes.len() == 16 && (1..4).all(|j| lane(j) == lane(0))).then(|| lane(0))
    }
}
