//! Acceptance tests of the JIT embedding API (`metasl::Engine`, `Unit`, `Instance`, `StateBlock`):
//!
//! - concurrency: one compiled shader and one global function called from 8 threads at once (each
//!   with its own `Instance` clone and `StateBlock`) give the single-threaded results; `Unit` and
//!   `Engine` are `Send + Sync`, `Instance` is `Send`;
//! - memory: compiling, instantiating, shading and dropping 10,000 small shaders keeps the resident
//!   set within 32 MiB of its size after a warm-up of 200 (a leak of one 4 KiB page per unit would
//!   be 39 MiB);
//! - errors instead of undefined behaviour: wrong argument counts and types, unknown names, compile
//!   errors rendered as `FILE:LINE:COL: error:`;
//! - the budget (`EngineConfig::budget`): infinite and long loops end with
//!   `CallError::BudgetExhausted`, loops within the budget complete, and without a budget long loops
//!   complete (both engines at the budget's edge, call trees and interrupts: `budget`);
//! - reflection: `Unit::shaders()` and `Unit::functions()`.
//!
//! What compiled code computes (dialect section 10, fast math, fused multiply-adds) is tested with the
//! lowering, in `crates/metasl-codegen/tests/it/compiled_semantics.rs`.
//!
//! The resident-memory measurement runs in a process of its own ([`in_own_process`]), since the
//! binary's other modules run beside this one; this file's tests also take [`serial`] among
//! themselves, as they did when they were a binary of their own.

#[cfg(target_os = "linux")]
use crate::support::{in_own_process, rss_bytes};
use metasl::interp::Value;
use metasl::ir::{Annotation, ConstValue, ParamMode, ShaderKind, StateVar, Type};
use metasl::jit::Error;
use metasl::{CallError, Engine, EngineConfig, Instance, StateBlock, Unit};
use std::sync::{Mutex, MutexGuard};

fn serial() -> MutexGuard<'static, ()> {
    static LOCK: Mutex<()> = Mutex::new(());
    LOCK.lock().unwrap_or_else(|e| e.into_inner())
}

fn engine_with(config: EngineConfig) -> Engine {
    Engine::new(config).expect("host JIT engine")
}

fn compile(source: &str) -> Unit {
    compile_with(EngineConfig::default(), source)
}

fn compile_with(config: EngineConfig, source: &str) -> Unit {
    match engine_with(config).compile(source, "test.msl") {
        Ok(u) => u,
        Err(e) => panic!("does not compile: {e}\n{source}"),
    }
}

fn call(unit: &Unit, name: &str, args: &[Value]) -> Value {
    unit.call(name, args)
        .unwrap_or_else(|e| panic!("{name}{args:?}: {e}"))
        .0
}

fn bits(v: &Value) -> Vec<u64> {
    match v {
        Value::Float(f) => vec![u64::from(f.to_bits())],
        Value::Floats(fs) => fs.iter().map(|f| u64::from(f.to_bits())).collect(),
        Value::Int(i) => vec![*i as u32 as u64],
        Value::Ints(is) => is.iter().map(|i| *i as u32 as u64).collect(),
        Value::Bool(b) => vec![u64::from(*b)],
        Value::Array(items) | Value::Struct(items) => items.iter().flat_map(bits).collect(),
        other => panic!("unexpected value {other:?}"),
    }
}

// ---------------------------------------------------------------------------------------------
// Concurrency
// ---------------------------------------------------------------------------------------------

#[test]
fn unit_and_engine_are_send_and_sync() {
    fn send_sync<T: Send + Sync>() {}
    send_sync::<Unit>();
    send_sync::<Engine>();
    send_sync::<StateBlock>();
    fn send<T: Send>() {}
    send::<Instance>();
}

const CONCURRENT: &str = r#"
float wave(float x, int n) {
    float s = 0.0;
    for (int t = 1; t <= n; t++) s += sin(x * t) / t;
    return s;
}

shader Bands {
  input:
    float scale = 4.0;
    int terms = 6;
  output:
    float value;
    float3 color;
    int hits;
  int count;
  void main() {
      float3 p = state::position * scale;
      value = wave(p.x, terms) + wave(p.y, terms) * 0.5;
      color = float3(frac(p.x), frac(p.y), value);
      count++;
      hits = count;
  }
};
"#;

fn shade_points(inst: &mut Instance, points: std::ops::Range<u32>) -> Vec<u64> {
    let mut state = StateBlock::new();
    let mut out = Vec::new();
    for i in points {
        let x = i as f32 * 0.013 - 1.0;
        state.set_float3(StateVar::Position, [x, x * 0.7 + 0.2, -x]);
        inst.shade(&state).unwrap();
        for name in ["value", "color", "hits"] {
            out.extend(bits(&inst.get(name).unwrap()));
        }
    }
    out
}

#[test]
fn one_unit_shared_by_eight_threads_gives_single_threaded_results() {
    let _g = serial();
    let unit = compile(CONCURRENT);
    let base = unit
        .instantiate("Bands", &[("terms", Value::Int(9))])
        .unwrap();
    const THREADS: u32 = 8;
    const POINTS: u32 = 300;
    // Single-threaded reference: each "thread" gets its own clone and its own range of points.
    let expected: Vec<Vec<u64>> = (0..THREADS)
        .map(|t| shade_points(&mut base.clone(), t * 7..t * 7 + POINTS))
        .collect();
    let expected_fn: Vec<u64> = (0..POINTS)
        .flat_map(|i| {
            bits(&call(
                &unit,
                "wave",
                &[Value::Float(i as f32 * 0.1), Value::Int(7)],
            ))
        })
        .collect();
    let (got, got_fn): (Vec<Vec<u64>>, Vec<Vec<u64>>) = std::thread::scope(|s| {
        let handles: Vec<_> = (0..THREADS)
            .map(|t| {
                let unit = &unit;
                // Each thread its own clone of one instance, moved in.
                let own = base.clone();
                s.spawn(move || {
                    let mut inst = own.clone();
                    let shaded = shade_points(&mut inst, t * 7..t * 7 + POINTS);
                    assert_eq!(own.get("hits"), Some(Value::Int(0)));
                    let called: Vec<u64> = (0..POINTS)
                        .flat_map(|i| {
                            bits(&call(
                                unit,
                                "wave",
                                &[Value::Float(i as f32 * 0.1), Value::Int(7)],
                            ))
                        })
                        .collect();
                    (shaded, called)
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).unzip()
    });
    assert_eq!(got, expected, "shading results differ between threads");
    for g in &got_fn {
        assert_eq!(g, &expected_fn, "function results differ between threads");
    }
    // The clones had their own members: the original instance was never shaded.
    assert_eq!(base.get("hits"), Some(Value::Int(0)));
    // Clones in threads each counted their own calls.
    assert_eq!(
        got[0][got[0].len() - 1],
        u64::from(POINTS),
        "the last `hits` of a clone"
    );
}

#[test]
fn units_compiled_concurrently_by_one_engine_work() {
    let _g = serial();
    let engine = engine_with(EngineConfig::default());
    let results: Vec<i32> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..6)
            .map(|t| {
                let engine = &engine;
                s.spawn(move || {
                    let src = format!("int g(int x) {{ return x * {t} + {}; }}", t * 100);
                    let unit = engine.compile(&src, "t.msl").unwrap();
                    match unit.call("g", &[Value::Int(3)]).unwrap().0 {
                        Value::Int(v) => v,
                        other => panic!("{other:?}"),
                    }
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    let want: Vec<i32> = (0..6).map(|t| 3 * t + t * 100).collect();
    assert_eq!(results, want);
}

// ---------------------------------------------------------------------------------------------
// Memory
// ---------------------------------------------------------------------------------------------

/// Runs [`compiling_and_dropping_10000_shaders_does_not_grow_memory_alone`] in its own process: the
/// resident-memory measurement must not see the allocations of the binary's other tests.
#[cfg(target_os = "linux")]
#[test]
fn compiling_and_dropping_10000_shaders_does_not_grow_memory() {
    in_own_process("jit_api::compiling_and_dropping_10000_shaders_does_not_grow_memory_alone");
}

#[cfg(target_os = "linux")]
#[test]
#[ignore = "run in its own process by compiling_and_dropping_10000_shaders_does_not_grow_memory"]
fn compiling_and_dropping_10000_shaders_does_not_grow_memory_alone() {
    let engine = engine_with(EngineConfig::default());
    let state = StateBlock::new();
    let round = |n: u32| {
        // A different constant every time, so nothing can be shared between units.
        let src = format!(
            "shader S {{ input: float g = {n}.5; output: float o; int c; \
             void main() {{ c++; o = g * 2.0 + float(c); }} }};"
        );
        let unit = engine.compile(&src, "s.msl").unwrap();
        let mut inst = unit.instantiate("S", &[]).unwrap();
        inst.shade(&state).unwrap();
        assert_eq!(inst.get("o"), Some(Value::Float(n as f32 * 2.0 + 2.0)));
    };
    for n in 0..200 {
        round(n);
    }
    let before = rss_bytes();
    let start = std::time::Instant::now();
    for n in 200..10_200 {
        round(n);
    }
    let elapsed = start.elapsed();
    let after = rss_bytes();
    let growth = after.saturating_sub(before);
    eprintln!(
        "10,000 compile+instantiate+shade+drop rounds: {:.1} s, RSS {} KiB -> {} KiB (growth {} KiB)",
        elapsed.as_secs_f64(),
        before / 1024,
        after / 1024,
        growth / 1024
    );
    assert!(
        growth < 32 << 20,
        "RSS grew by {} KiB over 10,000 compiled and dropped units",
        growth / 1024
    );
}

// ---------------------------------------------------------------------------------------------
// Errors instead of undefined behaviour
// ---------------------------------------------------------------------------------------------

const API: &str = r#"
float add(float a, float b) { return a + b; }
int add(int a, int b) { return a + b; }
void split(float x, out int whole, inout float rest) { whole = int(x); rest = rest + x - float(whole); }
float total(float xs[]) { float s = 0.0; for (int t = 0; t < 3; t++) s += xs[t]; return s; }
float3 scale3(float3 v, float k) { return v * k; }

shader Api {
  input:
    float gain = 1.5;
    int count = 2;
    float3 tint = float3(1.0, 0.0, 0.5);
    texture2D tex;
  output:
    float result;
  void main() { result = gain * float(count) + tint.z; }
  float twice(float x) { return 2.0 * x * gain; }
};
"#;

fn bad_args(e: CallError) -> String {
    match e {
        CallError::BadArguments { why, .. } => why,
        other => panic!("expected BadArguments, got {other:?}"),
    }
}

#[test]
fn calls_with_wrong_arguments_are_errors() {
    let _g = serial();
    let unit = compile(API);
    // Overloads are chosen by argument types.
    assert_eq!(
        call(&unit, "add", &[Value::Float(1.5), Value::Float(2.0)]),
        Value::Float(3.5)
    );
    assert_eq!(
        call(&unit, "add", &[Value::Int(1), Value::Int(2)]),
        Value::Int(3)
    );
    // Wrong counts.
    let e = unit.call("add", &[Value::Float(1.0)]).unwrap_err();
    assert!(bad_args(e).contains("1 arguments given, 2 expected"));
    assert!(matches!(
        unit.call("scale3", &[]),
        Err(CallError::BadArguments { .. })
    ));
    // Wrong types: a scalar for a vector, a vector of the wrong width, a bool for a float.
    for args in [
        vec![Value::Float(1.0), Value::Float(2.0)],
        vec![Value::Floats(vec![1.0, 2.0]), Value::Float(2.0)],
        vec![Value::Floats(vec![1.0, 2.0, 3.0]), Value::Bool(true)],
        vec![Value::Ints(vec![1, 2, 3]), Value::Float(2.0)],
    ] {
        let e = unit.call("scale3", &args).unwrap_err();
        assert!(bad_args(e).contains("must be a"), "{args:?}");
    }
    // Mixed arguments matching no overload of `add`.
    assert!(matches!(
        unit.call("add", &[Value::Float(1.0), Value::Int(2)]),
        Err(CallError::BadArguments { .. })
    ));
    // Unsized array parameter: any length of the right element type; elements of another type fail.
    assert_eq!(
        call(
            &unit,
            "total",
            &[Value::Array(vec![
                Value::Float(1.0),
                Value::Float(2.0),
                Value::Float(4.0)
            ])]
        ),
        Value::Float(7.0)
    );
    // A shorter array than the loop reads: the missing elements read as zero (out of bounds).
    assert_eq!(
        call(&unit, "total", &[Value::Array(vec![Value::Float(5.0)])]),
        Value::Float(5.0)
    );
    assert!(matches!(
        unit.call("total", &[Value::Array(vec![Value::Int(1)])]),
        Err(CallError::BadArguments { .. })
    ));
    assert!(matches!(
        unit.call("total", &[Value::Float(1.0)]),
        Err(CallError::BadArguments { .. })
    ));
    // out / inout: the out value passed in is ignored, both come back.
    let (ret, outs) = unit
        .call(
            "split",
            &[Value::Float(2.75), Value::Int(99), Value::Float(10.0)],
        )
        .unwrap();
    assert_eq!(ret, Value::Struct(vec![]));
    assert_eq!(outs, vec![Value::Int(2), Value::Float(10.75)]);
    assert!(matches!(
        unit.call(
            "split",
            &[Value::Float(2.75), Value::Float(1.0), Value::Float(10.0)]
        ),
        Err(CallError::BadArguments { .. })
    ));
    // Unknown names.
    assert_eq!(
        unit.call("nope", &[]).unwrap_err(),
        CallError::NotFound {
            what: "function",
            name: "nope".into()
        }
    );
    // A method is not a global function.
    assert!(matches!(
        unit.call("twice", &[Value::Float(1.0)]),
        Err(CallError::NotFound { .. })
    ));
    let method = unit
        .module()
        .functions
        .iter()
        .position(|f| f.name == "twice")
        .unwrap();
    assert!(matches!(
        unit.call_id(
            metasl::ir::FunctionId(method as u32),
            &[Value::Float(1.0)],
            &StateBlock::new()
        ),
        Err(CallError::BadArguments { .. })
    ));
}

#[test]
fn instances_with_wrong_inputs_and_methods_are_errors() {
    let _g = serial();
    let unit = compile(API);
    assert_eq!(
        unit.instantiate("Nope", &[]).err(),
        Some(CallError::NotFound {
            what: "shader",
            name: "Nope".into()
        })
    );
    assert_eq!(
        unit.instantiate("Api", &[("nope", Value::Float(1.0))])
            .err(),
        Some(CallError::NotFound {
            what: "input",
            name: "nope".into()
        })
    );
    // An output is not an input.
    assert!(matches!(
        unit.instantiate("Api", &[("result", Value::Float(1.0))]),
        Err(CallError::NotFound { what: "input", .. })
    ));
    for (name, v) in [
        ("gain", Value::Int(1)),
        ("count", Value::Float(1.0)),
        ("tint", Value::Floats(vec![1.0, 2.0])),
        ("tint", Value::Float(1.0)),
        ("gain", Value::String("x".into())),
    ] {
        assert!(
            matches!(
                unit.instantiate("Api", &[(name, v.clone())]),
                Err(CallError::BadArguments { .. })
            ),
            "{name} = {v:?}"
        );
    }
    // A texture input naming a file that does not exist is reported at instantiation.
    assert!(matches!(
        unit.instantiate(
            "Api",
            &[("tex", Value::String("/nonexistent/x.png".into()))]
        ),
        Err(CallError::Texture { .. })
    ));
    let mut inst = unit
        .instantiate("Api", &[("count", Value::Int(4))])
        .unwrap();
    let state = StateBlock::new();
    inst.shade(&state).unwrap();
    assert_eq!(inst.get("result"), Some(Value::Float(6.5)));
    assert_eq!(inst.get("nope"), None);
    assert_eq!(
        inst.call_method("nope", &[], &state).unwrap_err(),
        CallError::NotFound {
            what: "method",
            name: "nope".into()
        }
    );
    assert!(matches!(
        inst.call_method("twice", &[], &state),
        Err(CallError::BadArguments { .. })
    ));
    assert!(matches!(
        inst.call_method("twice", &[Value::Int(1)], &state),
        Err(CallError::BadArguments { .. })
    ));
    assert!(matches!(
        inst.call_method("main", &[Value::Float(1.0)], &state),
        Err(CallError::BadArguments { .. })
    ));
    assert_eq!(
        inst.call_method("twice", &[Value::Float(2.0)], &state)
            .unwrap()
            .0,
        Value::Float(6.0)
    );
    // The instance is still usable after the errors.
    inst.shade(&state).unwrap();
    assert_eq!(inst.get("result"), Some(Value::Float(6.5)));
}

#[test]
fn compile_errors_are_rendered_with_file_line_and_column() {
    let _g = serial();
    let engine = engine_with(EngineConfig::default());
    let cases = [
        // Syntax error.
        ("float f( { return 1.0; }", "broken.msl", "broken.msl:1:"),
        // Type error on line 2.
        (
            "float g() { return 1.0; }\nint h() { return g() + true; }",
            "types.msl",
            "types.msl:2:",
        ),
        // Unknown name on line 3.
        (
            "\n\nfloat k() { return undefined_thing; }",
            "names.msl",
            "names.msl:3:",
        ),
    ];
    for (src, name, prefix) in cases {
        match engine.compile(src, name) {
            Err(Error::Compile {
                diagnostics,
                rendered,
            }) => {
                assert!(!diagnostics.is_empty());
                assert!(
                    rendered.contains(prefix) && rendered.contains(": error:"),
                    "rendered diagnostics lack `{prefix}COL: error:`:\n{rendered}"
                );
                let line = rendered.lines().find(|l| l.starts_with(prefix)).unwrap();
                let col = line[prefix.len()..].split(':').next().unwrap();
                assert!(col.parse::<u32>().is_ok(), "no column in `{line}`");
                // Display of the error is the rendered text.
                let e = engine.compile(src, name).err().unwrap();
                assert_eq!(e.to_string(), rendered);
            }
            Err(other) => panic!("expected Error::Compile, got {other:?}"),
            Ok(_) => panic!("`{src}` compiled"),
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Budget
// ---------------------------------------------------------------------------------------------

const LOOPS: &str = r#"
int spin() { while (true) {} }
int nested(int n) { int c = 0; for (int x = 0; x < n; x++) for (int y = 0; y < n; y++) c++; return c; }
int counted(int n) { int c = 0; int t = 0; while (t < n) { t++; c += 2; } return c; }
float long_sum(int n) { float s = 0.0; for (int t = 0; t < n; t++) s += 1.0; return s; }
shader Spinner {
  input:
    int n = 5;
  output:
    int out_n;
  void main() { int t = 0; while (t < n) { t++; } out_n = t; }
};
"#;

#[test]
fn budget_stops_infinite_and_long_loops() {
    let _g = serial();
    let bounded = compile_with(
        EngineConfig {
            budget: Some(10_000),
            ..EngineConfig::default()
        },
        LOOPS,
    );
    assert_eq!(
        bounded.call("spin", &[]).unwrap_err(),
        CallError::BudgetExhausted(10_000)
    );
    assert_eq!(
        bounded.call("nested", &[Value::Int(1000)]).unwrap_err(),
        CallError::BudgetExhausted(10_000)
    );
    assert_eq!(
        bounded
            .call("counted", &[Value::Int(i32::MAX)])
            .unwrap_err(),
        CallError::BudgetExhausted(10_000)
    );
    // Within the budget: completes, and the budget is per call, not cumulative.
    for _ in 0..5 {
        assert_eq!(
            call(&bounded, "nested", &[Value::Int(50)]),
            Value::Int(2500)
        );
        assert_eq!(
            call(&bounded, "counted", &[Value::Int(9000)]),
            Value::Int(18000)
        );
    }
    // A method too; the instance works again after running out.
    let mut inst = bounded
        .instantiate("Spinner", &[("n", Value::Int(1 << 30))])
        .unwrap();
    let state = StateBlock::new();
    assert_eq!(inst.shade(&state), Err(CallError::BudgetExhausted(10_000)));
    let mut ok = bounded.instantiate("Spinner", &[]).unwrap();
    ok.shade(&state).unwrap();
    assert_eq!(ok.get("out_n"), Some(Value::Int(5)));
}

#[test]
fn without_a_bound_long_finite_loops_complete() {
    let _g = serial();
    let unbounded = compile(LOOPS);
    assert_eq!(
        call(&unbounded, "counted", &[Value::Int(20_000_000)]),
        Value::Int(40_000_000)
    );
    assert_eq!(
        call(&unbounded, "nested", &[Value::Int(3000)]),
        Value::Int(9_000_000)
    );
    // 2^24 + 1000 additions of 1.0 saturate at 2^24 in f32.
    assert_eq!(
        call(&unbounded, "long_sum", &[Value::Int((1 << 24) + 1000)]),
        Value::Float(16_777_216.0)
    );
    let mut inst = unbounded
        .instantiate("Spinner", &[("n", Value::Int(5_000_000))])
        .unwrap();
    inst.shade(&StateBlock::new()).unwrap();
    assert_eq!(inst.get("out_n"), Some(Value::Int(5_000_000)));
}

// ---------------------------------------------------------------------------------------------
// Reflection
// ---------------------------------------------------------------------------------------------

const REFLECT: &str = r#"
float helper(float x, out int y, inout float3 z) { y = 1; z = z * x; return x; }
int count_it(int xs[]) { return xs[0]; }
const int LEVELS = 5;

shader Refl {
  input:
    float shininess = 50.0 {
        display_name("Shininess");
        soft_range(float(0), float(100));
        hard_range(0.0, 10000.0);
    };
    Color base = Color(0.5, 0.25, 1.0, 1.0) { display_name("Base"); };
    float3 dir = float3(1, 2, -3);
    int level = LEVELS;
    float varies = sqrt(16.0) + float(2);
    bool flag;
  output:
    Color result;
    float weight;
  member:
    int level_out;
    float3 dir_out;
  void main() { result = base * shininess; weight = float(level); }
  float scaled(float k, inout int n) { n = n + 1; return k * shininess; }
} { description("A test shader"); };
"#;

/// A function's name, parameters (name, type, mode) and result type.
type Signature = (String, Vec<(String, Type, ParamMode)>, Type);

fn annotation<'a>(anns: &'a [Annotation], name: &str) -> &'a Annotation {
    anns.iter()
        .find(|a| a.name == name)
        .unwrap_or_else(|| panic!("no annotation `{name}` in {anns:?}"))
}

#[test]
fn reflection_lists_inputs_outputs_methods_and_functions() {
    let _g = serial();
    let unit = compile(REFLECT);
    let shaders = unit.shaders();
    assert_eq!(shaders.len(), 1);
    let s = &shaders[0];
    assert_eq!(s.name, "Refl");
    assert_eq!(s.kind, ShaderKind::Shader);
    let names: Vec<(&str, &Type)> = s.inputs.iter().map(|v| (v.name.as_str(), &v.ty)).collect();
    assert_eq!(
        names,
        vec![
            ("shininess", &Type::FLOAT),
            ("base", &Type::Color),
            ("dir", &Type::FLOAT3),
            ("level", &Type::INT),
            ("varies", &Type::FLOAT),
            ("flag", &Type::BOOL),
        ]
    );
    let shin = &s.inputs[0];
    assert_eq!(shin.default, Some(ConstValue::Float(50.0)));
    assert_eq!(
        annotation(&shin.annotations, "display_name").args,
        vec![ConstValue::String("Shininess".into())]
    );
    assert_eq!(
        annotation(&shin.annotations, "soft_range").args,
        vec![ConstValue::Float(0.0), ConstValue::Float(100.0)]
    );
    assert_eq!(
        annotation(&shin.annotations, "hard_range").args,
        vec![ConstValue::Float(0.0), ConstValue::Float(10000.0)]
    );
    assert_eq!(
        s.inputs[1].default,
        Some(ConstValue::Composite(
            Type::Color,
            vec![
                ConstValue::Float(0.5),
                ConstValue::Float(0.25),
                ConstValue::Float(1.0),
                ConstValue::Float(1.0)
            ]
        ))
    );
    // Constant defaults are folded: int lanes converted to float, negation, named int constants.
    assert_eq!(
        s.inputs[2].default,
        Some(ConstValue::Composite(
            Type::FLOAT3,
            vec![
                ConstValue::Float(1.0),
                ConstValue::Float(2.0),
                ConstValue::Float(-3.0)
            ]
        ))
    );
    assert_eq!(s.inputs[3].default, Some(ConstValue::Int(5)));
    assert!(s.inputs[5].default.is_none(), "an input without a default");
    assert!(s.inputs[5].annotations.is_empty());
    let outs: Vec<(&str, &Type)> = s.outputs.iter().map(|v| (v.name.as_str(), &v.ty)).collect();
    assert_eq!(
        outs,
        vec![("result", &Type::Color), ("weight", &Type::FLOAT)]
    );
    let members: Vec<&str> = s.members.iter().map(|v| v.name.as_str()).collect();
    assert_eq!(members, vec!["level_out", "dir_out"]);
    let methods: Vec<&str> = s.methods.iter().map(|f| f.name.as_str()).collect();
    assert_eq!(methods, vec!["main", "scaled"]);
    let scaled = &s.methods[1];
    assert_eq!(scaled.ret, Type::FLOAT);
    let params: Vec<(&str, &Type, ParamMode)> = scaled
        .params
        .iter()
        .map(|p| (p.name.as_str(), &p.ty, p.mode))
        .collect();
    assert_eq!(
        params,
        vec![
            ("k", &Type::FLOAT, ParamMode::In),
            ("n", &Type::INT, ParamMode::InOut)
        ]
    );
    assert_eq!(
        annotation(&s.annotations, "description").args,
        vec![ConstValue::String("A test shader".into())]
    );
    // Reflected defaults are what instantiation uses.
    let mut inst = unit.instantiate("Refl", &[]).unwrap();
    assert_eq!(inst.get("varies"), Some(Value::Float(6.0)));
    inst.shade(&StateBlock::new()).unwrap();
    assert_eq!(inst.get("weight"), Some(Value::Float(5.0)));

    let functions = unit.functions();
    let sigs: Vec<Signature> = functions
        .iter()
        .map(|f| {
            (
                f.name.clone(),
                f.params
                    .iter()
                    .map(|p| (p.name.clone(), p.ty.clone(), p.mode))
                    .collect(),
                f.ret.clone(),
            )
        })
        .collect();
    let s = |x: &str| x.to_string();
    assert_eq!(
        sigs,
        vec![
            (
                s("helper"),
                vec![
                    (s("x"), Type::FLOAT, ParamMode::In),
                    (s("y"), Type::INT, ParamMode::Out),
                    (s("z"), Type::FLOAT3, ParamMode::InOut)
                ],
                Type::FLOAT
            ),
            (
                s("count_it"),
                vec![(s("xs"), Type::array(Type::INT, None), ParamMode::In)],
                Type::INT
            ),
        ]
    );
}
