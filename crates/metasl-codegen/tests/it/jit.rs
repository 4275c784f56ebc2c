//! The JIT wrapper reports, as errors, every situation in which `cranelift-jit` would panic or
//! link against something unregistered; and the shared kernel builder also feeds the AOT
//! (`cranelift-object`, PIC) path.

use cranelift_codegen::ir::{AbiParam, InstBuilder, types};
use cranelift_module::{Linkage, Module};
use cranelift_object::{ObjectBuilder, ObjectModule};
use metasl_codegen::fastmath::FastFn;
use metasl_codegen::jit::Jit;
use metasl_codegen::kernel::{MapOp, build_map_kernel, define_map_kernel, map_kernel_signature};
use metasl_codegen::precise::{PreciseCalls, PreciseFn, PreciseImports};
use metasl_codegen::{CodegenError, CodegenOptions, Emit, Purpose, Rounding, Target, Width};

fn jit_target() -> Target {
    Target::host_jit(&CodegenOptions::default()).unwrap()
}

fn f32_unary_sig(jit: &Jit) -> cranelift_codegen::ir::Signature {
    let mut sig = jit.make_signature();
    sig.params.push(AbiParam::new(types::F32));
    sig.returns.push(AbiParam::new(types::F32));
    sig
}

#[test]
fn pic_target_is_rejected() {
    let aot = Target::host_aot(&CodegenOptions::default()).unwrap();
    assert!(matches!(
        Jit::new(&aot, &[]),
        Err(CodegenError::TargetMismatch(_))
    ));
}

#[test]
fn unregistered_import_is_an_error_not_a_finalize_panic() {
    let mut jit = Jit::new(&jit_target(), &[]).unwrap();
    let sig = f32_unary_sig(&jit);
    let e = jit.declare_import("sinf", &sig).unwrap_err();
    assert!(matches!(e, CodegenError::UnresolvedSymbol { .. }), "{e}");
    // The precise kernel needs the same import.
    let e =
        define_map_kernel(&mut jit, "k", MapOp::Precise(PreciseFn::Sin), Width::X4).unwrap_err();
    assert!(matches!(e, CodegenError::UnresolvedSymbol { .. }), "{e}");

    // Bypassing the wrapper's declaration check is caught when the caller is compiled.
    let mut jit = Jit::new(&jit_target(), &[]).unwrap();
    let id = jit
        .declare_function("caller", Linkage::Export, &sig)
        .unwrap();
    let e = jit
        .define_function(id, |b, m| {
            let callee = m.declare_function(
                "no_such_function_xyz",
                Linkage::Import,
                &b.func.signature.clone(),
            )?;
            let fr = m.declare_func_in_func(callee, b.func);
            let blk = b.create_block();
            b.append_block_params_for_function_params(blk);
            b.switch_to_block(blk);
            let x = b.block_params(blk)[0];
            let call = b.ins().call(fr, &[x]);
            let r = b.inst_results(call)[0];
            b.ins().return_(&[r]);
            Ok(())
        })
        .unwrap_err();
    assert!(
        matches!(&e, CodegenError::UnresolvedSymbol { symbol, .. } if symbol == "no_such_function_xyz"),
        "{e}"
    );
}

/// Defines `f(x) = sinf(x)` through precise imports declared on first use.
fn define_sin_caller(jit: &mut Jit) -> Result<(), CodegenError> {
    let sig = f32_unary_sig(jit);
    let id = jit.declare_function("caller", Linkage::Export, &sig)?;
    let features = jit.features();
    let imports = PreciseImports::on_first_use(&PreciseFn::ALL);
    jit.define_function(id, |b, m| {
        let blk = b.create_block();
        b.append_block_params_for_function_params(blk);
        b.switch_to_block(blk);
        let x = b.block_params(blk)[0];
        let mut calls = PreciseCalls::new(&imports);
        let r = calls
            .emit(
                m,
                &mut Emit::new(b, Width::Scalar, features),
                PreciseFn::Sin,
                &[x],
            )
            .expect("sin is declarable on first use");
        b.ins().return_(&[r]);
        Ok(())
    })
}

/// Precise imports declared on first use: the module declares just what code calls, and an import the
/// JIT has no address for is still an error when the caller is defined, not a panic when finalizing.
#[test]
fn first_use_imports_declare_only_what_is_called() {
    let symbols: Vec<(&str, *const u8)> = [("sinf", host_sinf as *const u8)].to_vec();
    let mut jit = Jit::new(&jit_target(), &symbols).unwrap();
    define_sin_caller(&mut jit).unwrap();
    let imported: Vec<String> = jit
        .module()
        .declarations()
        .get_functions()
        .filter(|(_, d)| d.linkage == Linkage::Import)
        .filter_map(|(_, d)| d.name.clone())
        .collect();
    assert_eq!(imported, ["sinf"]);
    // Finalizing resolves `sinf` through the registered table.
    jit.finalize().unwrap();

    let mut jit = Jit::new(&jit_target(), &[]).unwrap();
    let e = define_sin_caller(&mut jit).unwrap_err();
    assert!(
        matches!(&e, CodegenError::UnresolvedSymbol { symbol, .. } if symbol == "sinf"),
        "{e}"
    );
}

extern "C" fn host_sinf(x: f32) -> f32 {
    x.sin()
}

#[cfg(target_arch = "x86_64")]
#[test]
fn a_libcall_is_rejected_and_the_emitter_avoids_it() {
    let base = Target::host_baseline(Purpose::Jit, &CodegenOptions::default()).unwrap();
    let mut jit = Jit::new(&base, &[]).unwrap();
    let sig = f32_unary_sig(&jit);
    // A raw `floor` on SSE2 lowers to a `floorf` libcall.
    let id = jit
        .declare_function("raw_floor", Linkage::Export, &sig)
        .unwrap();
    let e = jit
        .define_function(id, |b, _| {
            let blk = b.create_block();
            b.append_block_params_for_function_params(blk);
            b.switch_to_block(blk);
            let x = b.block_params(blk)[0];
            let r = b.ins().floor(x);
            b.ins().return_(&[r]);
            Ok(())
        })
        .unwrap_err();
    assert!(
        matches!(&e, CodegenError::UnresolvedSymbol { symbol, .. } if symbol.contains("Floor")),
        "{e}"
    );
    // The same JIT still works, and the emitter's floor, fma-using exp and every fast function
    // compile without libcalls on this ISA.
    for (i, w) in Width::ALL.into_iter().enumerate() {
        define_map_kernel(
            &mut jit,
            &format!("floor{i}"),
            MapOp::Round(Rounding::Floor),
            w,
        )
        .unwrap();
        for f in FastFn::ALL {
            define_map_kernel(&mut jit, &format!("{}{i}", f.name()), MapOp::Fast(f), w).unwrap();
        }
    }
    // raw_floor was declared but never successfully defined.
    assert!(matches!(jit.finalize(), Err(CodegenError::Undefined(n)) if n == "raw_floor"));
}

#[test]
fn build_errors_verifier_errors_and_redefinition_are_reported() {
    let mut jit = Jit::new(&jit_target(), &[]).unwrap();
    let sig = f32_unary_sig(&jit);
    let id = jit.declare_function("f", Linkage::Local, &sig).unwrap();
    // The builder's own error passes through and leaves the JIT usable.
    let e = jit
        .define_function(id, |b, _| {
            let blk = b.create_block();
            b.switch_to_block(blk);
            Err(CodegenError::Undefined("from the builder".into()))
        })
        .unwrap_err();
    assert!(matches!(e, CodegenError::Undefined(ref s) if s == "from the builder"));
    // Returning an i32 from an f32 function is a verifier error (verifier is on in tests).
    let e = jit
        .define_function(id, |b, _| {
            let blk = b.create_block();
            b.append_block_params_for_function_params(blk);
            b.switch_to_block(blk);
            let v = b.ins().iconst(types::I32, 1);
            b.ins().return_(&[v]);
            Ok(())
        })
        .unwrap_err();
    assert!(matches!(e, CodegenError::Compile { .. }), "{e}");
    // A correct body now compiles; defining it again is refused.
    let body = |b: &mut cranelift_frontend::FunctionBuilder, _: &mut cranelift_jit::JITModule| {
        let blk = b.create_block();
        b.append_block_params_for_function_params(blk);
        b.switch_to_block(blk);
        let x = b.block_params(blk)[0];
        b.ins().return_(&[x]);
        Ok(())
    };
    jit.define_function(id, body).unwrap();
    assert!(matches!(
        jit.define_function(id, body),
        Err(CodegenError::Compile { .. })
    ));
    let imp = jit.declare_function("g", Linkage::Export, &sig).unwrap();
    jit.define_function(imp, body).unwrap();
    let done = jit.finalize().unwrap();
    assert!(done.function_ptr(id).is_some());
}

#[test]
fn import_has_no_function_pointer() {
    extern "C" fn host_id(x: f32) -> f32 {
        x
    }
    let mut jit = Jit::new(&jit_target(), &[("host_id", host_id as *const u8)]).unwrap();
    let sig = f32_unary_sig(&jit);
    let imp = jit.declare_import("host_id", &sig).unwrap();
    let done = jit.finalize().unwrap();
    assert!(done.function_ptr(imp).is_none());
}

#[test]
fn aot_objects_share_the_kernel_builder() {
    let target = Target::host_aot(&CodegenOptions::default()).unwrap();
    assert!(target.is_pic());
    let ob = ObjectBuilder::new(
        target.owned_isa(),
        "fastmath",
        cranelift_module::default_libcall_names(),
    )
    .unwrap();
    let mut m = ObjectModule::new(ob);
    let sig = map_kernel_signature(&m);
    for (i, f) in [FastFn::Sin, FastFn::Pow, FastFn::Log]
        .into_iter()
        .enumerate()
    {
        let id = m
            .declare_function(&format!("msl_{}", f.name()), Linkage::Export, &sig)
            .unwrap();
        let mut ctx = m.make_context();
        ctx.func.signature = sig.clone();
        let mut fbc = cranelift_frontend::FunctionBuilderContext::new();
        let mut b = cranelift_frontend::FunctionBuilder::new(&mut ctx.func, &mut fbc);
        build_map_kernel(
            &mut b,
            &mut m,
            target.features(),
            None,
            MapOp::Fast(f),
            Width::X4,
        )
        .unwrap();
        b.seal_all_blocks();
        b.finalize(m.target_config());
        m.define_function(id, &mut ctx)
            .unwrap_or_else(|e| panic!("{i}: {e:?}"));
    }
    let bytes = m.finish().emit().unwrap();
    assert!(bytes.starts_with(b"\x7fELF") || cfg!(not(target_os = "linux")));
    for sym in [&b"msl_sin"[..], b"msl_pow", b"msl_log"] {
        assert!(bytes.windows(sym.len()).any(|w| w == sym));
    }
    // Fast math imports nothing: no libm names in the symbol table.
    for libm in [&b"sinf"[..], b"powf", b"floorf", b"fmaf"] {
        assert!(!bytes.windows(libm.len()).any(|w| w == libm));
    }
}

#[cfg(target_arch = "x86_64")]
#[test]
fn hlsl_min_max_lower_to_single_instructions_and_fast_math_has_no_calls() {
    use metasl_codegen::Emit;
    let t = jit_target();
    let mut jit = Jit::new(&t, &[]).unwrap();
    jit.keep_disassembly();
    for w in Width::ALL {
        let mut sig = jit.make_signature();
        sig.params.extend([AbiParam::new(w.float_ty()); 2]);
        sig.returns.push(AbiParam::new(w.float_ty()));
        for (name, max) in [("min", false), ("max", true)] {
            let id = jit
                .declare_function(&format!("{name}{w:?}"), Linkage::Local, &sig)
                .unwrap();
            let features = jit.features();
            jit.define_function(id, |b, _| {
                let blk = b.create_block();
                b.append_block_params_for_function_params(blk);
                b.switch_to_block(blk);
                let (x, y) = (b.block_params(blk)[0], b.block_params(blk)[1]);
                let mut e = Emit::new(b, w, features);
                let r = if max {
                    e.fmax_hlsl(x, y)
                } else {
                    e.fmin_hlsl(x, y)
                };
                b.ins().return_(&[r]);
                Ok(())
            })
            .unwrap();
            let asm = jit.last_disassembly().unwrap().to_owned();
            // One minss/maxss or minps/maxps, and no conditional branch.
            let suffix = if w == Width::X4 { "ps" } else { "ss" };
            assert!(
                asm.contains(&format!("{name}{suffix}")),
                "{name} at {w:?}:\n{asm}"
            );
            let branches = asm
                .lines()
                .any(|l| l.trim_start().starts_with('j') || l.contains("; j"));
            assert!(!branches, "{name} at {w:?} branches:\n{asm}");
        }
        let id =
            define_map_kernel(&mut jit, &format!("sin{w:?}"), MapOp::Fast(FastFn::Sin), w).unwrap();
        let _ = id;
        let asm = jit.last_disassembly().unwrap();
        let calls = asm.lines().any(|l| l.trim_start().starts_with("call"));
        assert!(!calls, "sin at {w:?} calls out:\n{asm}");
    }
}
