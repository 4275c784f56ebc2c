//! Texture builtins: `tex1D`, `tex2D`, `tex3D`, `texCUBE`, called through the runtime table (the host
//! may replace the texture system), with zero derivatives (mip level 0) in single-point code; quad kernels
//! call the four-lane entry with the coordinates' derivatives across the quad (`quad.rs`).

use crate::error::Result;
use cranelift_codegen::ir::{Value, types};
use cranelift_module::Module;
use metasl_ir::Builtin;
use metasl_runtime::MslRuntimeTable;
use std::mem::offset_of;

use super::{BuiltinArgs, misrouted, one};
use crate::lower::Lower;
use crate::lower::values::Val;

impl<'a, 'b, 'c, M: Module> Lower<'a, 'b, 'c, M> {
    /// A texture lookup.
    pub(super) fn builtin_texture(&mut self, func: Builtin, a: &BuiltinArgs) -> Result<Val> {
        let vals = &a.vals;
        let handle = vals[0].lanes()[0];
        let coords = vals[1].lanes().to_vec();
        self.texture_lookup(func, handle, &coords, None)
    }

    /// `func` at one point: texture `handle` at `coords`, with the coordinates' derivatives `(d/dx,
    /// d/dy)` when known (quad kernels), zero otherwise (mip level 0).
    pub(super) fn texture_lookup(
        &mut self,
        func: Builtin,
        handle: Value,
        coords: &[Value],
        derivatives: Option<(&[Value], &[Value])>,
    ) -> Result<Val> {
        use Builtin::*;
        match func {
            Tex1D | Tex2D | Tex3D | TexCube => {
                let ctx = self.host_context();
                let out = self.stack_alloc(16, 4)?;
                let z = self.fconst(0.0);
                let p = self.ptr;
                let (name, off, dims) = match func {
                    Tex1D => ("tex1d", offset_of!(MslRuntimeTable, tex1d), 1),
                    Tex2D => ("tex2d", offset_of!(MslRuntimeTable, tex2d), 2),
                    Tex3D => ("tex3d", offset_of!(MslRuntimeTable, tex3d), 3),
                    _ => ("tex_cube", offset_of!(MslRuntimeTable, tex_cube), 3),
                };
                // Coordinates, then d/dx and d/dy of each.
                let mut a = vec![ctx, handle];
                a.extend(&coords[..dims]);
                match derivatives {
                    Some((dx, dy)) => {
                        a.extend(&dx[..dims]);
                        a.extend(&dy[..dims]);
                    }
                    None => a.extend(std::iter::repeat_n(z, 2 * dims)),
                }
                a.push(out);
                let mut params = vec![p, types::I32];
                params.extend(std::iter::repeat_n(types::F32, 3 * dims));
                params.push(p);
                self.call_runtime(name, off, &params, None, &a);
                one(self.load_f32s(out, 4))
            }
            _ => Err(misrouted(func)),
        }
    }
}
