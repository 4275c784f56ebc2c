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
//!   the union of those that reached its end. Writes keep the old value in lanes that are not executing
//!   where a lane could still read it (`Lower::def_lane_var`), so lanes that are off compute values
//!   nobody sees; conditions every executing lane agrees on stay real branches (`super::uniform`).
//! - **Lanes one at a time.** What has no vector form (integer division, shifts by a per-lane count,
//!   indexing with a per-lane index, the runtime's spectrum and BSDF services, the builtins that are not
//!   yet lowered at four lanes) is done for each lane in turn with the single-point lowering of the same
//!   operation, so those results are the single-point ones bit for bit. Texture lookups are one call of
//!   the runtime's four-lane entry (`tex_x4`).
//! - **Derivatives.** `ddx`/`ddy` are the fine differences across the quad: lane 1 - lane 0 for lanes 0
//!   and 1, lane 3 - lane 2 for lanes 2 and 3 (x); lane 2 - lane 0 and lane 3 - lane 1 (y). Any expression
//!   can be differentiated; texture lookups take their level of detail from the derivatives of their
//!   coordinates.
//!
//! Split by concern: this module (registers, masks, moving values between one and four lanes,
//! derivatives, operations done lane by lane), `control` (masked and uniform control flow) and `memory`
//! (elements at per-lane indices).

mod control;
mod memory;

use crate::error::Result;
use crate::layout::{LaneKind, flat_lanes, is_flat, lane_offsets, size_align};
use cranelift_codegen::entity::EntityRef;
use cranelift_codegen::ir::condcodes::IntCC;
use cranelift_codegen::ir::{
    ConstantData, InstBuilder, MemFlagsData, Type as ClifType, Value, types,
};
use cranelift_frontend::Variable;
use cranelift_module::Module;
use metasl_ir::{Axis, ExprId, Type};
use smallvec::SmallVec;

use crate::lower::values::{LaneValues, Val};
use crate::lower::{Lower, unsupported};
use crate::width::Width;

pub(super) use control::QuadTarget;
pub(super) use memory::PerLaneSource;

impl<'a, 'b, 'c, M: Module> Lower<'a, 'b, 'c, M> {
    /// Whether this is a quad kernel (or the part of one being lowered at four lanes).
    pub(in crate::lower) fn x4(&self) -> bool {
        self.width == Width::X4
    }

    /// The register type of one IR lane of kind `k` at the current width.
    pub(in crate::lower) fn reg(&self, k: LaneKind) -> ClifType {
        match (self.width, k) {
            (Width::Scalar, k) => crate::lower::values::reg_ty(k),
            (Width::X4, LaneKind::F32) => types::F32X4,
            (Width::X4, LaneKind::I32 | LaneKind::Bool) => types::I32X4,
            (Width::X4, k) => crate::lower::values::reg_ty(k),
        }
    }

    /// Bytes of memory per byte of the single-point layout: 1, or 4 in the quad layout.
    pub(in crate::lower) fn scale(&self) -> u32 {
        self.width.lanes() as u32
    }

    /// `size_align` in the current layout.
    pub(in crate::lower) fn mem_size_align(&self, ty: &Type) -> (u32, u32) {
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
    pub(in crate::lower) fn bitselect_lanes(&mut self, c: Value, a: Value, b: Value) -> Value {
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
    pub(in crate::lower) fn exec_mask(&mut self) -> Value {
        let var = self.exec.expect("quad kernel");
        self.b.use_var(var)
    }

    pub(in crate::lower) fn set_exec(&mut self, m: Value) {
        let var = self.exec.expect("quad kernel");
        self.b.def_var(var, m);
    }

    /// The value to write into a lane register or memory lane holding `old`: `new` in executing lanes,
    /// `old` elsewhere (plain `new` in single-point code and while the mask is known to be full).
    pub(in crate::lower) fn blend_exec(
        &mut self,
        new: Value,
        old: impl FnOnce(&mut Self) -> Value,
    ) -> Value {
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
    pub(in crate::lower) fn def_lane_var(&mut self, var: Variable, new: Value) {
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
    pub(in crate::lower) fn declare_here(&mut self, vars: &[Variable]) {
        for v in vars {
            let i = v.index();
            if self.var_depth.len() <= i {
                self.var_depth.resize(i + 1, u32::MAX);
            }
            self.var_depth[i] = self.region_depth;
        }
    }

    /// Stores `v` at `addr + off` in the executing lanes.
    pub(in crate::lower) fn store_exec(&mut self, v: Value, addr: Value, off: i32) {
        let t = self.b.func.dfg.value_type(v);
        let v = self.blend_exec(v, |lw| {
            lw.b.ins().load(t, MemFlagsData::trusted(), addr, off)
        });
        self.b.ins().store(MemFlagsData::trusted(), v, addr, off);
    }

    /// Whether any lane of mask `m` is set (an `i8`).
    pub(in crate::lower) fn any_lane(&mut self, m: Value) -> Value {
        self.b.ins().vany_true(m)
    }

    /// All lanes set.
    pub(in crate::lower) fn full_mask(&mut self) -> Value {
        self.konst(types::I32X4, u64::MAX)
    }

    /// A vector constant of type `ty` with `bits` in every lane.
    pub(in crate::lower) fn vsplat_bits(&mut self, ty: ClifType, bits: u64) -> Value {
        let lane = ty.lane_type();
        let bytes: Vec<u8> = match lane.bytes() {
            8 => std::iter::repeat_n(bits.to_le_bytes(), 2)
                .flatten()
                .collect(),
            _ => std::iter::repeat_n((bits as u32).to_le_bytes(), 4)
                .flatten()
                .collect(),
        };
        let c = crate::width::pool_constant(self.b, bytes);
        self.b.ins().vconst(ty, c)
    }

    /// A lane register of kind `k` from one scalar register: the same in every lane.
    pub(in crate::lower) fn widen(&mut self, k: LaneKind, v: Value) -> Value {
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
    pub(in crate::lower) fn lane_of(&mut self, k: LaneKind, v: Value, j: u8) -> Value {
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
    pub(in crate::lower) fn gather_lanes(&mut self, k: LaneKind, lanes: &[Value]) -> Value {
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
    pub(in crate::lower) fn value_lane(&mut self, v: &Val, ty: &Type, j: u8) -> Result<Val> {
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
    pub(in crate::lower) fn shared_elements(&self, len: Value) -> bool {
        !self.b.func.dfg.value_type(len).is_vector()
    }

    /// The quad value whose lane `j` is `per_lane[j]` (single-point values of type `ty`).
    pub(in crate::lower) fn value_from_lanes(
        &mut self,
        per_lane: &[Val],
        ty: &Type,
    ) -> Result<Val> {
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
    pub(in crate::lower) fn at_one_point<T>(
        &mut self,
        f: impl FnOnce(&mut Self) -> Result<T>,
    ) -> Result<T> {
        let (width, full) = (self.width, self.exec_full);
        self.width = Width::Scalar;
        self.exec_full = true;
        let r = f(self);
        self.width = width;
        self.exec_full = full;
        r
    }

    /// A uniform expression computed once at one lane and broadcast (`super::uniform::ScalarForm`), or
    /// `None` when it is computed at four lanes.
    pub(in crate::lower) fn quad_uniform_expr(&mut self, id: ExprId) -> Option<Result<Val>> {
        let u = self.frame().uniform.clone()?;
        let precise = self.env.options.math == crate::lower::MathMode::Precise;
        let form = u.scalar_form(self.ir(), id, precise);
        if !form.ok || !form.gain || form.reads_locals && !self.exec_full {
            return None;
        }
        let r = self.expr_in_mode(id, Width::Scalar, true);
        Some(r.and_then(|v| {
            let ty = self.node_ty(id).clone();
            self.broadcast(v, &ty)
        }))
    }

    /// Whether `id` is a leaf of a uniform expression lowered at one lane: a read of a variable or of
    /// an element or field of a value in memory (`super::uniform::ScalarForm`).
    pub(in crate::lower) fn is_uniform_leaf(&self, id: ExprId) -> bool {
        let f = self.func();
        let non_flat = |x: &ExprId| !is_flat(self.ir(), &f.exprs[x.index()].ty);
        match &f.exprs[id.index()].kind {
            metasl_ir::Expr::Load(_) | metasl_ir::Expr::ArrayLength { .. } => true,
            metasl_ir::Expr::Index { base, .. } | metasl_ir::Expr::Field { base, .. } => {
                non_flat(base)
            }
            _ => false,
        }
    }

    /// A leaf of a uniform expression lowered at one lane: read at four lanes, lane 0 taken.
    pub(in crate::lower) fn uniform_leaf(&mut self, id: ExprId) -> Result<Val> {
        let r = self.expr_in_mode(id, Width::X4, false);
        let ty = self.node_ty(id).clone();
        self.value_lane(&r?, &ty, 0)
    }

    /// `id` lowered at `width`, with `uniform_leaves` set as given, then the mode restored.
    fn expr_in_mode(&mut self, id: ExprId, width: Width, uniform_leaves: bool) -> Result<Val> {
        let saved = (self.width, self.uniform_leaves);
        (self.width, self.uniform_leaves) = (width, uniform_leaves);
        let r = self.expr_inner(id);
        (self.width, self.uniform_leaves) = saved;
        r
    }

    /// A flat single-point value in every lane.
    fn broadcast(&mut self, v: Val, ty: &Type) -> Result<Val> {
        let Val::Lanes(lanes) = v else {
            return Err(unsupported("a uniform value that is not flat"));
        };
        let kinds = flat_lanes(self.ir(), ty);
        let mut out = LaneValues::with_capacity(lanes.len());
        for (i, &x) in lanes.iter().enumerate() {
            let k = kinds.get(i).copied().unwrap_or(kinds[0]);
            out.push(self.widen(k, x));
        }
        Ok(Val::Lanes(out))
    }

    /// Fine `ddx` (axis x) or `ddy` of the four lanes of `v`.
    pub(in crate::lower) fn quad_difference(&mut self, axis: Axis, v: Value) -> Value {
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
    pub(in crate::lower) fn quad_derivative(&mut self, axis: Axis, arg: ExprId) -> Result<Val> {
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
}

/// Refuses what quad kernels do not lower: doubles (there is no four-lane `f64` register).
pub(in crate::lower) fn check_quad_support(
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
    /// An integer operation without a vector form, done for each lane with `f` at one point
    /// (`args` are `i32x4` registers; `f` gets and returns `i32` ones).
    pub(in crate::lower) fn per_lane_ints(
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
    pub(in crate::lower) fn per_lane(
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
    pub(in crate::lower) fn load_block_ptr(&mut self, base: Value, at: i32) -> Value {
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
    pub(in crate::lower) fn rsqrt_x4(&mut self, x: Value) -> Value {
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
    pub(in crate::lower) fn splat_i32_constant(&self, v: Value) -> Option<i32> {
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
