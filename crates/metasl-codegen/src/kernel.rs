//! Array-map kernels: one math operation applied over arrays, at scalar or `f32x4` width.
//!
//! This is the JIT harness of the tests and benchmarks, and a template for lowering tests: it
//! shows the loop shape, the loads/stores and the tail handling that real kernels use.
//!
//! Every kernel has the C signature
//! `extern "C" fn(x: *const f32, y: *const f32, out: *mut f32, n: usize)` and computes
//! `out[i] = op(x[i])` (unary ops; `y` is not read and may be null) or `out[i] = op(x[i], y[i])`.
//! At [`Width::X4`] the first `n & !3` elements are processed four at a time with unaligned
//! 16-byte loads and stores and the remaining `n % 4` with the scalar form of the same op, which
//! produces identical lanes, so results never depend on the array length.

use cranelift_codegen::ir::condcodes::IntCC;
use cranelift_codegen::ir::{AbiParam, InstBuilder, MemFlagsData, Signature, Value};
use cranelift_frontend::FunctionBuilder;
use cranelift_module::{FuncId, Linkage, Module};

use crate::error::{CodegenError, Result};
use crate::fastmath::FastFn;
use crate::isa::Features;
use crate::jit::Jit;
use crate::precise::{PreciseCalls, PreciseFn, PreciseImports};
use crate::width::{Emit, Rounding, Width};

/// The operation a map kernel applies.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum MapOp {
    /// A fast-mode function ([`crate::fastmath`]).
    Fast(FastFn),
    /// A precise-mode libm call ([`crate::precise`]); the symbol must be registered.
    Precise(PreciseFn),
    /// A precise-mode function as [`crate::vecmath`] emits it at [`Width::X4`]; libm per lane
    /// where vecmath has no implementation, and libm at scalar width (so the scalar tail of an
    /// `f32x4` kernel may differ from the vector lanes by the two implementations' errors).
    /// The symbol must be registered.
    VecPrecise(PreciseFn),
    /// Floor/ceil/trunc/nearest as lowering emits them (native where available).
    Round(Rounding),
    /// The inline rounding sequence, even where the native instruction exists.
    RoundFallback(Rounding),
}

impl MapOp {
    /// Number of input arrays read.
    pub fn arity(self) -> usize {
        match self {
            MapOp::Fast(f) => f.arity(),
            MapOp::Precise(f) | MapOp::VecPrecise(f) => f.symbol().arity,
            MapOp::Round(_) | MapOp::RoundFallback(_) => 1,
        }
    }
}

/// Emits `op` on `args` at the width of `e`.
fn emit_op<M: Module>(
    e: &mut Emit,
    module: &mut M,
    calls: &mut Option<PreciseCalls>,
    op: MapOp,
    args: &[Value],
) -> Result<Value> {
    Ok(match op {
        MapOp::Fast(f) => f.emit(e, args),
        MapOp::Precise(f) => calls
            .as_mut()
            .and_then(|c| c.emit(module, e, f, args))
            .ok_or_else(|| CodegenError::UnresolvedSymbol {
                function: "<map kernel>".into(),
                symbol: f.symbol().name.into(),
                why: "precise import was not declared",
            })?,
        MapOp::VecPrecise(f) => {
            let c = calls
                .as_mut()
                .ok_or_else(|| CodegenError::UnresolvedSymbol {
                    function: "<map kernel>".into(),
                    symbol: f.symbol().name.into(),
                    why: "precise import was not declared",
                })?;
            match crate::vecmath::emit(e, module, c, f, args) {
                Some(v) => v,
                None => {
                    c.emit(module, e, f, args)
                        .ok_or_else(|| CodegenError::UnresolvedSymbol {
                            function: "<map kernel>".into(),
                            symbol: f.symbol().name.into(),
                            why: "precise import was not declared",
                        })?
                }
            }
        }
        MapOp::Round(r) => match r {
            Rounding::Floor => e.floor(args[0]),
            Rounding::Ceil => e.ceil(args[0]),
            Rounding::Trunc => e.trunc(args[0]),
            Rounding::Nearest => e.nearest(args[0]),
        },
        MapOp::RoundFallback(r) => e.round_fallback(args[0], r),
    })
}

/// The map-kernel signature `(x, y, out, n)` in `module`'s default calling convention.
pub fn map_kernel_signature<M: Module>(module: &M) -> Signature {
    let ptr = module.target_config().pointer_type();
    let mut sig = module.make_signature();
    sig.params.extend([AbiParam::new(ptr); 4]);
    sig
}

/// Declares and defines the map kernel `name` applying `op` at `width` in `jit`.
pub fn define_map_kernel(jit: &mut Jit, name: &str, op: MapOp, width: Width) -> Result<FuncId> {
    let features = jit.features();
    let imports = match op {
        MapOp::Precise(f) | MapOp::VecPrecise(f) => Some(jit.declare_precise_imports(&[f])?),
        _ => None,
    };
    let sig = map_kernel_signature(jit.module());
    let id = jit.declare_function(name, Linkage::Export, &sig)?;
    jit.define_function(id, |b, module| {
        build_map_kernel(b, module, features, imports.as_ref(), op, width)
    })?;
    Ok(id)
}

/// Builds the body of a map kernel into `b`, whose function must have the map-kernel signature
/// (four pointer-sized parameters, no results). Generic over the module so the AOT path
/// (`cranelift-object`) shares it with the JIT; precise ops need `imports` declared in `module`.
pub fn build_map_kernel<M: Module>(
    b: &mut FunctionBuilder,
    module: &mut M,
    features: Features,
    imports: Option<&PreciseImports>,
    op: MapOp,
    width: Width,
) -> Result<()> {
    if matches!(op, MapOp::Precise(_) | MapOp::VecPrecise(_)) && imports.is_none() {
        return Err(CodegenError::UnresolvedSymbol {
            function: "<map kernel>".into(),
            symbol: format!("{op:?}"),
            why: "precise op without declared imports",
        });
    }
    let mut calls = imports.map(PreciseCalls::new);
    let ptr = module.target_config().pointer_type();
    // Unaligned, non-trapping: callers pass ordinary Rust slices.
    let mem = MemFlagsData::new().with_notrap();

    let entry = b.create_block();
    let vhead = b.create_block();
    let vbody = b.create_block();
    let shead = b.create_block();
    let sbody = b.create_block();
    let exit = b.create_block();
    b.append_block_params_for_function_params(entry);
    b.append_block_param(vhead, ptr);
    b.append_block_param(shead, ptr);

    b.switch_to_block(entry);
    let params = b.block_params(entry).to_vec();
    let (xp, yp, outp, n) = (params[0], params[1], params[2], params[3]);
    let zero = b.ins().iconst(ptr, 0);
    let nv = match width {
        Width::X4 => b.ins().band_imm_s(n, -4),
        Width::Scalar => zero,
    };
    b.ins().jump(vhead, &[zero.into()]);

    // Vector loop over [0, nv).
    b.switch_to_block(vhead);
    let i = b.block_params(vhead)[0];
    let more = b.ins().icmp(IntCC::UnsignedLessThan, i, nv);
    b.ins().brif(more, vbody, &[], shead, &[i.into()]);

    b.switch_to_block(vbody);
    if width == Width::X4 {
        let off = b.ins().ishl_imm_u(i, 2);
        map_at(
            b,
            module,
            &mut calls,
            features,
            op,
            Width::X4,
            mem,
            xp,
            yp,
            outp,
            off,
        )?;
        let i4 = b.ins().iadd_imm_u(i, 4);
        b.ins().jump(vhead, &[i4.into()]);
    } else {
        // Unreachable for scalar kernels (nv = 0); keep the block well-formed.
        b.ins().jump(shead, &[i.into()]);
    }

    // Scalar loop over [nv, n).
    b.switch_to_block(shead);
    let j = b.block_params(shead)[0];
    let more = b.ins().icmp(IntCC::UnsignedLessThan, j, n);
    b.ins().brif(more, sbody, &[], exit, &[]);

    b.switch_to_block(sbody);
    let off = b.ins().ishl_imm_u(j, 2);
    map_at(
        b,
        module,
        &mut calls,
        features,
        op,
        Width::Scalar,
        mem,
        xp,
        yp,
        outp,
        off,
    )?;
    let j1 = b.ins().iadd_imm_u(j, 1);
    b.ins().jump(shead, &[j1.into()]);

    b.switch_to_block(exit);
    b.ins().return_(&[]);
    Ok(())
}

/// Loads the inputs at byte offset `off`, applies `op`, stores the result.
#[allow(clippy::too_many_arguments)]
fn map_at<M: Module>(
    b: &mut FunctionBuilder,
    module: &mut M,
    calls: &mut Option<PreciseCalls>,
    features: Features,
    op: MapOp,
    width: Width,
    mem: MemFlagsData,
    xp: Value,
    yp: Value,
    outp: Value,
    off: Value,
) -> Result<()> {
    let ty = width.float_ty();
    let xa = b.ins().iadd(xp, off);
    let mut args = vec![b.ins().load(ty, mem, xa, 0)];
    if op.arity() == 2 {
        let ya = b.ins().iadd(yp, off);
        args.push(b.ins().load(ty, mem, ya, 0));
    }
    let mut e = Emit::new(b, width, features);
    let v = emit_op(&mut e, module, calls, op, &args)?;
    let oa = b.ins().iadd(outp, off);
    b.ins().store(mem, v, oa, 0);
    Ok(())
}
