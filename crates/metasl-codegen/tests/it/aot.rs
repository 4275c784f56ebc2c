//! The lowering is generic over `cranelift_module::Module`: the same driver (`driver::define_entries`)
//! and `lower_entry` that feed the JIT build an object file with `cranelift-object`, which the system
//! `cc` links into a shared library that is loaded and called, and agrees with the reference
//! interpreter. Calls that are not inlined go to the callee's entry symbol in the same object. The quad
//! kernels (`driver::define_quad_entries`) go into the same object and are called there too.
#![allow(unsafe_code)]

use cranelift_module::default_libcall_names;
use cranelift_object::{ObjectBuilder, ObjectModule};
use metasl_codegen::abi::{QUAD_LANES, quad_entry_symbol};
use metasl_codegen::driver::{ModuleDefiner, define_entries, define_quad_entries};
use metasl_codegen::layout::BlockLayout;
use metasl_codegen::lower::{
    CallContext, LowerEnv, LowerOptions, STATUS_OK, STATUS_SCRATCH_TOO_SMALL, arg_layout,
    entry_symbol,
};
use metasl_codegen::precise::{PreciseFn, PreciseImports};
use metasl_codegen::{CodegenOptions, Target};
use metasl_diagnostics::SourceMap;
use metasl_interp::{Interpreter, Value};
use metasl_ir::{FunctionId, Module as IrModule};
use metasl_runtime::{MslRuntimeTable, TextureStore};
use std::path::Path;
use std::process::Command;

const SOURCE: &str = r#"
float wave(float x, int n) {
    float s = 0.0;
    for (int i = 1; i <= n; i++) { s += sin(x * float(i)) / float(i); }
    return s + pow(2.0, x) + floor(x * 3.5);
}

float two_waves(float x) {
    return wave(x, 3) - wave(x * 2.0, 5) * 0.5;
}
"#;

fn front_end() -> IrModule {
    front_end_of(SOURCE)
}

fn front_end_of(source: &str) -> IrModule {
    let mut sm = SourceMap::new();
    let (module, diags) = metasl_sema::pipeline::front_end(
        &mut sm,
        metasl_sema::pipeline::Source::Text(Path::new("wave.msl"), source),
        &[],
        &metasl_syntax::NoImports,
        &metasl_sema::Options::default(),
    );
    let rendered = metasl_diagnostics::render(&sm, &diags);
    assert!(diags.is_empty(), "{rendered}");
    module.unwrap_or_else(|| panic!("{rendered}"))
}

#[test]
fn object_file_links_loads_and_agrees_with_the_interpreter() {
    let ir = front_end();
    let func = ir.find_function("wave").expect("wave");
    let target = Target::host_aot(&CodegenOptions::default()).expect("AOT target");
    let builder = ObjectBuilder::new(target.owned_isa(), "metasl_wave", default_libcall_names())
        .expect("builder");
    let mut module = ObjectModule::new(builder);
    let precise = PreciseImports::declare(&mut module, &PreciseFn::ALL).expect("imports");
    // Every call a call (not inlined), so `two_waves` calls `wave`'s entry in the object.
    let options = LowerOptions {
        inline_limit: 0,
        ..LowerOptions::default()
    };
    let env = LowerEnv::new(&ir, options, target.features(), &precise);
    assert!(env.calls_out_of_line(func));
    // Every function exported, so the ones called out of line are defined (once) as requested entries.
    let all: Vec<FunctionId> = (0..ir.functions.len())
        .map(|i| FunctionId(i as u32))
        .collect();
    let mut definer = ModuleDefiner::new(&mut module);
    let ids = define_entries(&mut definer, &env, &all, |_, _| {}).expect("define");
    assert_eq!(ids.len(), ir.functions.len());
    // The quad kernels of the same functions, in the same object.
    let quads = define_quad_entries(&mut definer, &env, &all, |_, _| {}).expect("define quads");
    assert_eq!(quads.len(), ir.functions.len());
    let object = module.finish().emit().expect("emit");
    assert!(object.len() > 100);

    let dir = std::env::temp_dir().join(format!("metasl-aot-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let obj_path = dir.join("wave.o");
    let lib_path = dir.join("libwave.so");
    std::fs::write(&obj_path, &object).unwrap();
    let status = Command::new("cc")
        .args(["-shared", "-o"])
        .arg(&lib_path)
        .arg(&obj_path)
        .arg("-lm")
        .status()
        .expect("run cc");
    assert!(status.success(), "cc failed to link the object");

    // SAFETY: the library was just built from our object file; loading runs no initialisers of its own.
    let lib = unsafe { libloading::Library::new(&lib_path) }.expect("dlopen");
    let interp = Interpreter::new(&ir).unwrap();
    let state = vec![0u64; BlockLayout::state(&ir).size as usize / 8 + 1];
    let store = TextureStore::new();
    let table = MslRuntimeTable::builtin(&store);
    let two_waves = ir.find_function("two_waves").expect("two_waves");
    let cases = [(0.0f32, 0i32), (0.5, 3), (-1.25, 7), (2.0, 1), (10.0, 20)];
    for (func, cases) in [
        (func, cases.to_vec()),
        (two_waves, cases.iter().map(|&(x, _)| (x, -1)).collect()),
    ] {
        let name = entry_symbol(func);
        // SAFETY: the symbol is an entry with `entry_signature`: `extern "C" fn(*mut CallContext) -> u32`.
        let entry: libloading::Symbol<extern "C" fn(*mut CallContext) -> u32> =
            unsafe { lib.get(name.as_bytes()) }.expect("symbol");
        let f = ir.function(func);
        let layout = arg_layout(&ir, f);
        for (x, n) in cases {
            // `n < 0`: `two_waves`, which takes only `x`.
            let values: Vec<Value> = if n < 0 {
                vec![Value::Float(x)]
            } else {
                vec![Value::Float(x), Value::Int(n)]
            };
            let mut args = vec![0u64; layout.size as usize / 8 + 1];
            let bytes: &mut [u8] = unsafe_bytes(&mut args);
            bytes[layout.offsets[0] as usize..][..4].copy_from_slice(&x.to_le_bytes());
            if n >= 0 {
                bytes[layout.offsets[1] as usize..][..4].copy_from_slice(&n.to_le_bytes());
            }
            let mut ctx = CallContext {
                runtime: &table,
                state: state.as_ptr().cast(),
                state_dx: state.as_ptr().cast(),
                state_dy: state.as_ptr().cast(),
                instance: std::ptr::null_mut(),
                args: args.as_mut_ptr().cast(),
                // Nothing here needs scratch memory (no array of the threshold's size).
                scratch: std::ptr::null_mut(),
                scratch_size: 0,
                budget: u64::MAX,
                interrupt: std::ptr::null(),
            };
            assert_eq!(entry(&mut ctx), STATUS_OK);
            let bytes = unsafe_bytes(&mut args);
            let off = layout.offsets[values.len()] as usize;
            let got = f32::from_le_bytes(bytes[off..off + 4].try_into().unwrap());
            let (want, _) = interp.call_function(func, &values).unwrap();
            let Value::Float(want) = want else {
                panic!("float result")
            };
            // libm's sinf/powf in both; the interpreter rounds f64 results: a few ulp apart at most.
            assert!(
                (got - want).abs() <= 4.0 * f32::EPSILON * want.abs().max(1.0),
                "{}({x}, {n}): aot {got}, interp {want}",
                f.name
            );
        }
    }
    // The quad kernels: four arguments at once, each lane what the single-point entry gives (within the
    // 2 ulp of precise mode: the quad kernel's sin and pow are the vector polynomials, not libm).
    let quad_state = vec![0u64; QUAD_LANES * (BlockLayout::state(&ir).size as usize / 8 + 1)];
    for (func, lanes) in [
        (func, [(0.0f32, 0i32), (0.5, 3), (-1.25, 7), (2.0, 1)]),
        (two_waves, [(0.1, -1), (-0.7, -1), (3.0, -1), (10.0, -1)]),
    ] {
        let f = ir.function(func);
        let layout = arg_layout(&ir, f);
        let words = layout.size as usize / 4 + 1;
        let mut quad_args = vec![0u64; QUAD_LANES * words / 2 + QUAD_LANES];
        {
            let q = unsafe_bytes(&mut quad_args);
            for (j, (x, n)) in lanes.iter().enumerate() {
                let at = |off: u32| QUAD_LANES * off as usize + 4 * j;
                q[at(layout.offsets[0])..][..4].copy_from_slice(&x.to_le_bytes());
                if *n >= 0 {
                    q[at(layout.offsets[1])..][..4].copy_from_slice(&n.to_le_bytes());
                }
            }
        }
        // SAFETY: as above, the quad entry has the same signature.
        let entry: libloading::Symbol<extern "C" fn(*mut CallContext) -> u32> =
            unsafe { lib.get(quad_entry_symbol(func).as_bytes()) }.expect("quad symbol");
        let mut ctx = CallContext {
            runtime: &table,
            state: quad_state.as_ptr().cast(),
            state_dx: quad_state.as_ptr().cast(),
            state_dy: quad_state.as_ptr().cast(),
            instance: std::ptr::null_mut(),
            args: quad_args.as_mut_ptr().cast(),
            scratch: std::ptr::null_mut(),
            scratch_size: 0,
            budget: u64::MAX,
            interrupt: std::ptr::null(),
        };
        assert_eq!(entry(&mut ctx), STATUS_OK);
        let q = unsafe_bytes(&mut quad_args);
        for (j, (x, n)) in lanes.iter().enumerate() {
            let at = QUAD_LANES * layout.offsets[f.params.len()] as usize + 4 * j;
            let got = f32::from_le_bytes(q[at..at + 4].try_into().unwrap());
            let values: Vec<Value> = if *n < 0 {
                vec![Value::Float(*x)]
            } else {
                vec![Value::Float(*x), Value::Int(*n)]
            };
            let (want, _) = interp.call_function(func, &values).unwrap();
            let Value::Float(want) = want else {
                panic!("float result")
            };
            assert!(
                (got - want).abs() <= 8.0 * f32::EPSILON * want.abs().max(1.0),
                "quad {}({x}, {n}) lane {j}: aot {got}, interp {want}",
                f.name
            );
        }
    }
    drop(lib);
    let _ = std::fs::remove_dir_all(Path::new(&dir));
}

fn unsafe_bytes(words: &mut [u64]) -> &mut [u8] {
    let len = words.len() * 8;
    // SAFETY: `u64` storage reinterpreted as bytes: same allocation, no invalid bit patterns for `u8`,
    // and the returned slice borrows `words` mutably for its whole life.
    unsafe { std::slice::from_raw_parts_mut(words.as_mut_ptr().cast::<u8>(), len) }
}

/// Arrays of 1 MiB, in an object file: the entry of `scan` (and of `outer`, which calls it out of
/// line) runs in scratch memory its caller provides, of the size `LowerEnv::scratch_bytes` gives, and
/// agrees with the interpreter; given less than its own area, it ends with `STATUS_SCRATCH_TOO_SMALL`
/// without touching it.
#[test]
fn large_arrays_live_in_the_scratch_memory_the_caller_gives() {
    const ARRAYS: &str = r#"
float scan(float x) {
    float4 a[65536];
    for (int i = 0; i < 65536; i++) { a[i] = float4(x * float(i), x, 0.0, 1.0); }
    float s = 0.0;
    for (int i = 1; i < 65536; i += 4093) { s += a[i].x - a[i - 1].x; }
    return s;
}

float outer(float x) {
    float4 b[65536];
    b[65535] = float4(scan(x) + scan(x * 2.0));
    return b[65535].z + 1.0;
}
"#;
    let ir = front_end_of(ARRAYS);
    let target = Target::host_aot(&CodegenOptions::default()).expect("AOT target");
    let builder = ObjectBuilder::new(target.owned_isa(), "metasl_scan", default_libcall_names())
        .expect("builder");
    let mut module = ObjectModule::new(builder);
    let precise = PreciseImports::declare(&mut module, &PreciseFn::ALL).expect("imports");
    let options = LowerOptions {
        inline_limit: 0,
        ..LowerOptions::default()
    };
    let env = LowerEnv::new(&ir, options, target.features(), &precise);
    let (scan, outer) = (
        ir.find_function("scan").unwrap(),
        ir.find_function("outer").unwrap(),
    );
    define_entries(
        &mut ModuleDefiner::new(&mut module),
        &env,
        &[scan, outer],
        |_, _| {},
    )
    .expect("define");
    let needs = [env.scratch_bytes(scan), env.scratch_bytes(outer)];
    assert!(needs[0] >= 1 << 20, "{needs:?}");
    assert!(needs[1] >= needs[0] + (1 << 20), "{needs:?}");
    let object = module.finish().emit().expect("emit");
    let dir = std::env::temp_dir().join(format!("metasl-aot-scratch-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (obj_path, lib_path) = (dir.join("scan.o"), dir.join("libscan.so"));
    std::fs::write(&obj_path, &object).unwrap();
    let status = Command::new("cc")
        .args(["-shared", "-o"])
        .arg(&lib_path)
        .arg(&obj_path)
        .arg("-lm")
        .status()
        .expect("run cc");
    assert!(status.success(), "cc failed to link the object");
    // SAFETY: the library was just built from our object file; loading runs no initialisers of its own.
    let lib = unsafe { libloading::Library::new(&lib_path) }.expect("dlopen");
    let interp = Interpreter::new(&ir).unwrap();
    let state = vec![0u64; BlockLayout::state(&ir).size as usize / 8 + 1];
    let store = TextureStore::new();
    let table = MslRuntimeTable::builtin(&store);
    for (func, need) in [(scan, needs[0]), (outer, needs[1])] {
        let name = entry_symbol(func);
        // SAFETY: the symbol is an entry with `entry_signature`: `extern "C" fn(*mut CallContext) -> u32`.
        let entry: libloading::Symbol<extern "C" fn(*mut CallContext) -> u32> =
            unsafe { lib.get(name.as_bytes()) }.expect("symbol");
        let layout = arg_layout(&ir, ir.function(func));
        // 16-byte aligned, as the context requires.
        let mut scratch = vec![0u128; (need as usize).div_ceil(16)];
        // `scan` needs its area only; `outer`'s own area is checked when it starts using it (the part
        // for `scan` is `scan`'s to check, and its status is not passed on without budget checks).
        let short = if func == scan { need - 1 } else { 0 };
        for (given, want_status) in [(need, STATUS_OK), (short, STATUS_SCRATCH_TOO_SMALL)] {
            let mut args = vec![0u64; layout.size as usize / 8 + 1];
            unsafe_bytes(&mut args)[layout.offsets[0] as usize..][..4]
                .copy_from_slice(&0.5f32.to_le_bytes());
            let mut ctx = CallContext {
                runtime: &table,
                state: state.as_ptr().cast(),
                state_dx: state.as_ptr().cast(),
                state_dy: state.as_ptr().cast(),
                instance: std::ptr::null_mut(),
                args: args.as_mut_ptr().cast(),
                scratch: scratch.as_mut_ptr().cast(),
                scratch_size: given,
                budget: u64::MAX,
                interrupt: std::ptr::null(),
            };
            assert_eq!(
                entry(&mut ctx),
                want_status,
                "{name} given {given} of {need}"
            );
            if want_status != STATUS_OK {
                continue;
            }
            let off = layout.offsets[1] as usize;
            let got = f32::from_le_bytes(unsafe_bytes(&mut args)[off..off + 4].try_into().unwrap());
            let (want, _) = interp.call_function(func, &[Value::Float(0.5)]).unwrap();
            assert_eq!(Value::Float(got), want, "{name}");
        }
    }
    drop(lib);
    let _ = std::fs::remove_dir_all(Path::new(&dir));
}
