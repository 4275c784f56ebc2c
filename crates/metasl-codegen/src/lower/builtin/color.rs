//! Colour and spectrum builtins: `luminance` (inline for colours, the runtime's formula), and the
//! spectrum queries through the runtime table (`eval_at_wavelength`, `max_value`, ...).

use crate::error::Result;
use cranelift_codegen::ir::{InstBuilder, types};
use cranelift_module::Module;
use metasl_ir::{Builtin, Type};
use metasl_runtime::MslRuntimeTable;
use std::mem::offset_of;

use super::{BuiltinArgs, misrouted, one};
use crate::lower::Lower;
use crate::lower::values::{LaneValues, Val};

impl<'a, 'b, 'c, M: Module> Lower<'a, 'b, 'c, M> {
    /// `luminance`, `eval_at_wavelength` and the spectrum extrema.
    pub(super) fn builtin_color(&mut self, func: Builtin, a: &BuiltinArgs) -> Result<Val> {
        use Builtin::*;
        let vals = &a.vals;
        let tys = &a.tys;
        match func {
            Luminance => {
                if tys[0] == Type::Spectrum {
                    return self.spectrum_float(
                        "spectrum_luminance",
                        offset_of!(MslRuntimeTable, spectrum_luminance),
                        &vals[0],
                    );
                }
                // Inline (measured cheaper than the call through the table, README); the runtime's
                // formula and operation order, so both engines agree bit for bit.
                let c = vals[0].lanes().to_vec();
                let (kr, kg, kb) = (
                    self.fconst(0.2126),
                    self.fconst(0.7152),
                    self.fconst(0.0722),
                );
                let r = self.b.ins().fmul(kr, c[0]);
                let g = self.b.ins().fmul(kg, c[1]);
                let b = self.b.ins().fmul(kb, c[2]);
                let rg = self.b.ins().fadd(r, g);
                one(vec![self.b.ins().fadd(rg, b)])
            }
            EvalAtWavelength => {
                let s = self.spill_f32(vals[0].lanes())?;
                let w = vals[1].lanes()[0];
                let p = self.ptr;
                let r = self.call_runtime(
                    "spectrum_eval",
                    offset_of!(MslRuntimeTable, spectrum_eval),
                    &[p, types::F32],
                    Some(types::F32),
                    &[s, w],
                );
                one(r.into_iter().collect::<LaneValues>())
            }
            MaxValue => self.spectrum_float(
                "spectrum_max_value",
                offset_of!(MslRuntimeTable, spectrum_max_value),
                &vals[0],
            ),
            MinValue => self.spectrum_float(
                "spectrum_min_value",
                offset_of!(MslRuntimeTable, spectrum_min_value),
                &vals[0],
            ),
            MaxValueWavelength => self.spectrum_float(
                "spectrum_max_value_wavelength",
                offset_of!(MslRuntimeTable, spectrum_max_value_wavelength),
                &vals[0],
            ),
            MinValueWavelength => self.spectrum_float(
                "spectrum_min_value_wavelength",
                offset_of!(MslRuntimeTable, spectrum_min_value_wavelength),
                &vals[0],
            ),
            _ => Err(misrouted(func)),
        }
    }

    pub(super) fn spectrum_float(
        &mut self,
        name: &'static str,
        offset: usize,
        s: &Val,
    ) -> Result<Val> {
        let addr = self.spill_f32(s.lanes())?;
        let p = self.ptr;
        let r = self.call_runtime(name, offset, &[p], Some(types::F32), &[addr]);
        Ok(Val::Lanes(r.into_iter().collect()))
    }
}
