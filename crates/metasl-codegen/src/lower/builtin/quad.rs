//! Builtins in quad kernels. Those whose lowering is written for any width run at four lanes; the
//! others (runtime services, integer math, the BSDF helpers, results through `out` places) run their
//! single-point lowering once per lane, so their results are the single-point ones bit for bit.
//! Texture lookups are one call of the runtime's four-lane entry (`MslRuntimeTable::tex_x4`) with the
//! derivatives of their coordinates across the quad, so the runtime picks the level of detail a GPU
//! would.

use crate::error::Result;
use cranelift_module::Module;
use metasl_ir::{Axis, Builtin, Type};
use smallvec::smallvec;

use super::BuiltinArgs;
use crate::layout::lane_count;
use crate::lower::Lower;
use crate::lower::place::{Loc, LocBase};
use crate::lower::values::{LaneValues, Val};

/// Whether builtin `func` on arguments of types `tys` runs at four lanes in a quad kernel (its lowering
/// is written for any width) rather than once per lane. The BSDF helpers on arrays run at four lanes
/// only when their arrays are small enough to unroll, which [`Lower::quad_builtin`] decides; here they
/// count as per lane.
pub(in crate::lower) fn runs_at_four_lanes(func: Builtin, tys: &[Type]) -> bool {
    use Builtin::*;
    match func {
        Pow => !tys.iter().all(|t| t.is_int_based()),
        Abs | Sign | Min | Max | Clamp => true,
        Acos | Asin | Atan | Cos | Sin | Tan | Exp | Exp2 | Log | Log2 | Log10 | Rsqrt | Atan2
        | Sqrt | Ceil | Floor | Frac | Round | Saturate | Degrees | Radians | Step | Fmod
        | Lerp | Smoothstep => true,
        Isnan | Isfinite | All | Any | Modf | Sincos => true,
        Transpose | Cross | Dot | Length | Distance | Normalize | Faceforward | Reflect
        | Refract | TransformToLocal | TransformFromLocal => true,
        BsdfInvalidSample | BsdfCheckType => true,
        // A colour's luminance is arithmetic; a spectrum's goes through the runtime.
        Luminance => tys.first() != Some(&Type::Spectrum),
        _ => false,
    }
}

impl<'a, 'b, 'c, M: Module> Lower<'a, 'b, 'c, M> {
    /// Builtin `func` in a quad kernel, on arguments evaluated at four lanes.
    pub(super) fn quad_builtin(
        &mut self,
        func: Builtin,
        vals: Vec<Val>,
        tys: Vec<Type>,
        locs: Vec<Option<Loc>>,
        ty: &Type,
    ) -> Result<Val> {
        use Builtin::*;
        let n = ty.component_count().unwrap_or(1) as usize;
        if let Tex1D | Tex2D | Tex3D | TexCube = func {
            return self.quad_texture(func, &vals);
        }
        let any_width = match func {
            // Arrays small enough to unroll: the scan at four lanes; others through the runtime.
            BsdfComponentSum | BsdfChooseComponent => {
                vals.len() >= 2 && self.small_array_len(&vals[0], &vals[1]).is_some()
            }
            _ => runs_at_four_lanes(func, &tys),
        };
        if any_width {
            let a = BuiltinArgs { vals, tys, locs, n };
            return self.builtin_dispatch(func, &a, ty);
        }
        let m = self.ir();
        // Per lane: the arguments' lanes, `out` places as single-point temporaries.
        let mut results = Vec::with_capacity(4);
        let mut outs: Vec<Vec<Val>> = vec![Vec::new(); 4];
        for j in 0..4u8 {
            let mut lane_vals = Vec::with_capacity(vals.len());
            for (v, t) in vals.iter().zip(&tys) {
                lane_vals.push(self.value_lane(v, t, j)?);
            }
            let lane_tys = tys.clone();
            let r = self.at_one_point(|lw| {
                let mut lane_locs = Vec::with_capacity(locs.len());
                let mut temps = Vec::new();
                for (i, l) in locs.iter().enumerate() {
                    match l {
                        Some(loc) => {
                            let slot = lw.new_slot(&loc.ty)?;
                            lw.write_slot(&slot, &loc.ty, &lane_vals[i])?;
                            let crate::lower::values::Slot::Vars(vars) = &slot else {
                                return Err(crate::lower::unsupported(
                                    "an array `out` argument of a builtin in a quad kernel",
                                ));
                            };
                            temps.push((slot.clone(), loc.ty.clone()));
                            lane_locs.push(Some(Loc {
                                base: LocBase::Vars(vars.clone()),
                                alts: smallvec![(None, (0..lane_count(m, &loc.ty)).collect())],
                                ty: loc.ty.clone(),
                            }));
                        }
                        None => lane_locs.push(None),
                    }
                }
                let a = BuiltinArgs {
                    vals: lane_vals,
                    tys: lane_tys,
                    locs: lane_locs,
                    n,
                };
                let r = lw.builtin_dispatch(func, &a, ty)?;
                let mut written = Vec::new();
                for (slot, t) in &temps {
                    written.push(lw.read_slot(slot, t)?);
                }
                Ok((r, written))
            })?;
            results.push(r.0);
            outs[j as usize] = r.1;
        }
        for (k, loc) in locs.iter().flatten().enumerate() {
            let per: Vec<Val> = outs.iter().map(|o| o[k].clone()).collect();
            let v = self.value_from_lanes(&per, &loc.ty)?;
            self.write_loc(loc, &v)?;
        }
        if *ty == Type::Void || results[0].lanes().is_empty() && matches!(results[0], Val::Lanes(_))
        {
            return Ok(Val::Lanes(LaneValues::new()));
        }
        self.value_from_lanes(&results, ty)
    }

    /// A texture lookup in a quad kernel, with the coordinates' derivatives across the quad: one call of
    /// the runtime's four-lane entry (`MslRuntimeTable::tex_x4`), the lanes' handles, coordinates and
    /// derivatives passed as rows of four lanes and the colour read back the same way, so no value is
    /// moved between lanes and the kernel's registers are saved around one call instead of four.
    fn quad_texture(&mut self, func: Builtin, vals: &[Val]) -> Result<Val> {
        use cranelift_codegen::ir::{InstBuilder, MemFlagsData, types};
        let (kind, dims) = match func {
            Builtin::Tex1D => (metasl_runtime::abi::MSL_TEXTURE_1D, 1),
            Builtin::Tex2D => (metasl_runtime::abi::MSL_TEXTURE_2D, 2),
            Builtin::Tex3D => (metasl_runtime::abi::MSL_TEXTURE_3D, 3),
            _ => (metasl_runtime::abi::MSL_TEXTURE_CUBE, 3),
        };
        let handle = vals[0].lanes()[0];
        let handles = if self.b.func.dfg.value_type(handle).is_vector() {
            handle
        } else {
            self.b.ins().splat(types::I32X4, handle)
        };
        let coords = vals[1].lanes()[..dims].to_vec();
        let mut rows = coords.clone();
        for axis in [Axis::X, Axis::Y] {
            for &c in &coords {
                rows.push(self.quad_difference(axis, c));
            }
        }
        let fl = MemFlagsData::trusted();
        let handles_at = self.stack_alloc(16, 16)?;
        self.b.ins().store(fl, handles, handles_at, 0);
        let args_at = self.stack_alloc(16 * rows.len() as u32, 16)?;
        for (k, &r) in rows.iter().enumerate() {
            self.b.ins().store(fl, r, args_at, 16 * k as i32);
        }
        let out = self.stack_alloc(64, 16)?;
        let kind = self.b.ins().iconst(types::I32, i64::from(kind));
        let p = self.ptr;
        self.call_runtime(
            "tex_x4",
            std::mem::offset_of!(metasl_runtime::MslRuntimeTable, tex_x4),
            &[p, types::I32, p, p, p],
            None,
            &[self.runtime, kind, handles_at, args_at, out],
        );
        let rgba: LaneValues = (0..4)
            .map(|c| self.b.ins().load(types::F32X4, fl, out, 16 * c))
            .collect();
        Ok(Val::Lanes(rgba))
    }
}
