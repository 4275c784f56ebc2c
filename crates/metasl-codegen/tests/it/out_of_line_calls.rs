//! Calls that are not inlined (`EngineConfig::inline_limit`): a global function called from more than one
//! place whose expanded body is large is compiled once, as its own entry, and called. The results must be
//! those of the inlined code and of the interpreter, bit for bit, for every way values cross a call (`in`,
//! `out` and `inout` parameters of every shape, struct and array results, the state), the callee's loops
//! must count against the caller's loop bound, and a call tree that would be millions of expressions
//! inlined must compile.
//!
//! The inline budget (`EngineConfig::inline_budget`): once an entry has inlined its budget, a call that
//! would take it further is a call, also of a function called from one place; tiny callees, methods and
//! functions with unsized array parameters stay inlined (the error past the hard limit names the latter);
//! a helper called from 5,000 places compiles and gives the interpreter's results; the benchmark shaders
//! compile to the same code with the default budget as without one.

use metasl_codegen::lower::DEFAULT_INLINE_LIMIT;
use metasl_interp::{Interpreter, Value};
use metasl_jit::{CallError, Engine, EngineConfig, Unit};

const SOURCE: &str = r#"
struct Pair {
    float a;
    float b[3];
};

float big(float3 p, int n, out float side, inout float acc) {
    float s = 0.0;
    for (int k = 0; k < n; ++k)
        s += sin(p.x * float(k)) * p.y - p.z / float(k + 1);
    side = s * 0.5;
    acc = acc + s;
    return s + state::position.x;
}

Pair make_pair(float x) {
    Pair q;
    q.a = x;
    q.b[0] = x * 2.0;
    q.b[1] = x - 1.0;
    q.b[2] = -x;
    return q;
}

float sum_array(float v[3]) {
    return v[0] + v[1] * 10.0 + v[2] * 100.0;
}

void scale_all(inout float v[3], float by, out int3 signs) {
    for (int k = 0; k < 3; ++k)
        v[k] = v[k] * by;
    signs = int3(sign(v[0]), sign(v[1]), sign(v[2]));
}

float uses(float x, int n) {
    float side = 0.0;
    float acc = x;
    float r = big(float3(x, 2.0, 3.0), n, side, acc);
    float r2 = big(float3(-x, 0.5, 1.0), n + 1, side, acc);
    Pair q = make_pair(x);
    Pair q2 = make_pair(r);
    float arr[3] = { x, r, r2 };
    int3 s1;
    int3 s2;
    scale_all(arr, -2.0, s1);
    scale_all(q.b, 0.5, s2);
    return r + r2 + side + acc + q.a + q.b[0] + q.b[1] + q.b[2] + q2.b[2]
        + sum_array(arr) + sum_array(q.b) + float(s1.x + s1.y * 3 + s2.z * 9);
}

float spins(int n) {
    float s = 0.0;
    for (int k = 0; k < n; ++k)
        s += 1.0;
    return s;
}

float twice(int n) {
    return spins(n) + spins(n);
}
"#;

fn engine(inline_limit: usize, budget: Option<u64>) -> Engine {
    Engine::new(EngineConfig {
        inline_limit,
        budget,
        ..EngineConfig::default()
    })
    .unwrap()
}

fn budgeted(inline_limit: usize, inline_budget: usize) -> Engine {
    Engine::new(EngineConfig {
        inline_limit,
        inline_budget,
        ..EngineConfig::default()
    })
    .unwrap()
}

fn unit(inline_limit: usize, budget: Option<u64>) -> Unit {
    engine(inline_limit, budget)
        .compile(SOURCE, "calls.msl")
        .unwrap_or_else(|e| panic!("{e}"))
}

/// The functions compiled for `name`: the listing has a section for each.
fn compiled_functions(unit: &Unit, name: &str) -> Vec<String> {
    unit.disassemble(name)
        .unwrap()
        .lines()
        .filter_map(|l| l.strip_prefix("; "))
        .map(str::to_string)
        .collect()
}

#[test]
fn functions_called_from_two_places_are_compiled_once_and_called() {
    let out_of_line = unit(0, None);
    let mut got = compiled_functions(&out_of_line, "uses");
    got.sort();
    assert_eq!(got, ["big", "make_pair", "scale_all", "sum_array", "uses"]);
    // By default these helpers are small enough to inline at every call.
    assert_eq!(
        compiled_functions(&unit(usize::MAX, None), "uses"),
        ["uses"]
    );
    assert_eq!(
        compiled_functions(
            &Engine::new(EngineConfig::default())
                .unwrap()
                .compile(SOURCE, "c.msl")
                .unwrap(),
            "uses"
        ),
        ["uses"]
    );
}

/// What the reference interpreter returns for `name(args)` on `unit`'s IR.
fn interpreted(unit: &Unit, name: &str, args: &[Value]) -> Value {
    let m = unit.module();
    let f = m.find_function(name).unwrap();
    Interpreter::new(m)
        .unwrap()
        .call_function(f, args)
        .unwrap()
        .0
}

fn same(a: &Value, b: &Value) -> bool {
    match (a, b) {
        (Value::Float(x), Value::Float(y)) => {
            x.to_bits() == y.to_bits() || (x.is_nan() && y.is_nan())
        }
        _ => a == b,
    }
}

#[test]
fn called_and_inlined_code_agree_with_the_interpreter() {
    let called = unit(0, None);
    let inlined = unit(usize::MAX, None);
    let m = called.module().clone();
    let interp = Interpreter::new(&m).unwrap();
    let f = m.find_function("uses").unwrap();
    for x in [
        -3.5f32,
        -0.0,
        0.0,
        0.25,
        1.0,
        7.0,
        1e20,
        f32::NAN,
        f32::INFINITY,
    ] {
        for n in [-1, 0, 1, 3, 8] {
            let args = [Value::Float(x), Value::Int(n)];
            let want = interp.call_function(f, &args).unwrap().0;
            for (what, unit) in [("called", &called), ("inlined", &inlined)] {
                let got = unit.call("uses", &args).unwrap().0;
                assert!(
                    same(&want, &got),
                    "uses({x}, {n}) {what}: interpreter {want:?}, JIT {got:?}"
                );
            }
        }
    }
}

#[test]
fn a_callee_spends_the_callers_budget() {
    for limit in [0, usize::MAX] {
        let unit = unit(limit, Some(100));
        // Two calls of 40 iterations each and three function entries (83 units) fit in 100.
        assert_eq!(
            unit.call("twice", &[Value::Int(40)]).unwrap().0,
            Value::Float(80.0)
        );
        // Two of 60 do not, though each alone would.
        assert_eq!(
            unit.call("spins", &[Value::Int(60)]).unwrap().0,
            Value::Float(60.0)
        );
        assert_eq!(
            unit.call("twice", &[Value::Int(60)]).unwrap_err(),
            CallError::BudgetExhausted(100),
            "inline limit {limit}"
        );
        // Exactly 83, inlined or called: the callee's units are the caller's.
        let twice = |units: u64| {
            let unit = unit.with_budget(units).expect("compiled with a budget");
            unit.call("twice", &[Value::Int(40)]).map(|(v, _)| v)
        };
        assert_eq!(twice(83), Ok(Value::Float(80.0)), "inline limit {limit}");
        assert_eq!(twice(82), Err(CallError::BudgetExhausted(82)));
    }
}

/// `levels` functions, each calling the one below `fanout` times: `fanout^levels` copies of the bottom
/// one when inlined.
fn call_tree(levels: usize, fanout: usize) -> String {
    let mut s = String::from(
        "float t0(float x) {\n    float y = x * 1.5 - 0.25;\n    y = y * y - x;\n    \
         return y * 0.125 + floor(y) * 0.5 + abs(x) * 0.001;\n}\n",
    );
    for level in 1..=levels {
        let calls: Vec<String> = (0..fanout)
            .map(|k| format!("t{}(x + {k}.0)", level - 1))
            .collect();
        s.push_str(&format!(
            "float t{level}(float x) {{\n    return ({}) * 0.01;\n}}\n",
            calls.join(" + ")
        ));
    }
    s
}

#[test]
fn a_call_tree_too_large_to_inline_compiles_with_calls() {
    let src = call_tree(6, 6);
    // 6^6 = 46,656 copies of `t0` inlined: past the lowering's limit on expressions per entry.
    let inlined = budgeted(usize::MAX, usize::MAX)
        .compile(&src, "tree.msl")
        .unwrap();
    match inlined.call("t6", &[Value::Float(0.5)]) {
        Err(CallError::Codegen(e)) => {
            let msg = e.to_string();
            assert!(msg.contains("expressions after inlining"), "{msg}")
        }
        other => panic!("expected the inlining limit, got {other:?}"),
    }
    // With the default limit, every level whose expanded body passes it (`t2`, 825 expressions, and
    // `t5`) is compiled once and called; the levels between are inlined into them.
    let called = engine(metasl_codegen::lower::DEFAULT_INLINE_LIMIT, None)
        .compile(&src, "tree.msl")
        .unwrap();
    let mut compiled = compiled_functions(&called, "t6");
    compiled.sort();
    assert_eq!(compiled, ["t2", "t5", "t6"]);
    let got = called.call("t6", &[Value::Float(0.5)]).unwrap().0;
    let want = interpreted(&called, "t6", &[Value::Float(0.5)]);
    assert!(same(&want, &got), "interpreter {want:?}, JIT {got:?}");
}

/// `levels` functions with a local array of `kib` KiB each, each calling the one below from two places.
fn stack_chain(levels: usize, kib: usize) -> String {
    let n = kib * 256;
    let mut s = format!(
        "float s0(float x) {{\n    float a[{n}];\n    a[{}] = x;\n    return a[{}] + x;\n}}\n",
        n - 1,
        n - 1
    );
    for level in 1..levels {
        s.push_str(&format!(
            "float s{level}(float x) {{\n    float a[{n}];\n    a[0] = s{p}(x) + s{p}(x + 1.0);\n    return a[0];\n}}\n",
            p = level - 1
        ));
    }
    s
}

/// The stack bound of one entry (1 MiB of explicit allocations) holds for a chain of calls as a whole:
/// eight frames of 100 KiB run, twelve are refused when `s11` is compiled on its first call (with a
/// message, not a crash).
#[test]
fn a_chain_of_calls_is_held_to_the_stack_bound_of_one_entry() {
    let calls = engine(0, None);
    let ok = calls.compile(&stack_chain(8, 100), "stack.msl").unwrap();
    let got = ok.call("s7", &[Value::Float(1.0)]).unwrap().0;
    let want = interpreted(&ok, "s7", &[Value::Float(1.0)]);
    assert!(same(&want, &got), "interpreter {want:?}, JIT {got:?}");
    let deep = calls.compile(&stack_chain(12, 100), "stack.msl").unwrap();
    match deep.call("s11", &[Value::Float(1.0)]) {
        Err(CallError::Codegen(e)) => {
            let msg = e.to_string();
            assert!(msg.contains("KiB of stack"), "{msg}")
        }
        other => panic!("expected the stack bound, got {other:?}"),
    }
}

/// `helper`, a small loop, called from `sites` places in `calls` (the program `examples/compile_scale.rs`
/// generates for its "calls" rows).
fn many_calls(sites: usize) -> String {
    let mut s = String::from(
        "float helper(float x, int n) {\n    float s = x;\n    for (int k = 0; k < n; ++k)\n        \
         s = s * 0.5 + float(k) * 0.25;\n    return s;\n}\n\n\
         float calls(float x, int steps) {\n    float acc = x;\n",
    );
    for i in 0..sites {
        s.push_str(&format!(
            "    acc = acc * 0.5 + helper(acc + {i}.0, steps);\n"
        ));
    }
    s.push_str("    return acc;\n}\n");
    s
}

/// The calls of other entries in the optimised CLIF of `name`'s own entry (the first section of the
/// listing; entries return a status, so each call has a result).
fn entry_calls(unit: &Unit, name: &str) -> usize {
    let listing = unit.disassemble(name).unwrap();
    let own = listing
        .split("\n; ")
        .next()
        .expect("the entry's own section");
    own.lines().filter(|l| l.contains("= call fn")).count()
}

/// The number of IR expressions of the function `name` itself.
fn own_exprs(unit: &Unit, name: &str) -> usize {
    let m = unit.module();
    m.function(m.find_function(name).unwrap()).exprs.len()
}

fn agrees_with_the_interpreter(unit: &Unit, name: &str, args: &[Value]) {
    let got = unit.call(name, args).unwrap().0;
    let want = interpreted(unit, name, args);
    assert!(
        same(&want, &got),
        "{name}{args:?}: interpreter {want:?}, JIT {got:?}"
    );
}

#[test]
fn an_entry_calls_what_would_take_it_past_its_inline_budget() {
    let src = many_calls(40);
    let unlimited = budgeted(DEFAULT_INLINE_LIMIT, usize::MAX)
        .compile(&src, "calls.msl")
        .unwrap();
    // `helper` is far below the inline limit: without a budget every call is inlined.
    assert_eq!(compiled_functions(&unlimited, "calls"), ["calls"]);
    assert_eq!(entry_calls(&unlimited, "calls"), 0);
    // Room for five copies of `helper` beside the expressions of `calls` itself, not six: the first five
    // calls are inlined, the other 35 call `helper`'s entry.
    let helper = own_exprs(&unlimited, "helper");
    let budget = own_exprs(&unlimited, "calls") + 5 * helper + helper / 2;
    let unit = budgeted(DEFAULT_INLINE_LIMIT, budget)
        .compile(&src, "calls.msl")
        .unwrap();
    let mut compiled = compiled_functions(&unit, "calls");
    compiled.sort();
    assert_eq!(compiled, ["calls", "helper"]);
    assert_eq!(entry_calls(&unit, "calls"), 35);
    for x in [-2.5f32, 0.0, -0.0, 1.0, 1e30, f32::NAN, f32::INFINITY] {
        for steps in [-1, 0, 3] {
            agrees_with_the_interpreter(&unit, "calls", &[Value::Float(x), Value::Int(steps)]);
        }
    }
}

#[test]
fn a_function_called_from_one_place_is_called_past_the_budget() {
    // `t2` (825 expressions expanded) is called once, so the inline limit inlines it; `t1` (six copies of
    // `t0`) is below the limit. With a budget of 300, `root` calls `t2`, and `t2`'s own entry calls `t1`
    // once the copies of it it has inlined fill its budget; `t1`'s entry inlines all of its `t0`s.
    let src = call_tree(2, 6) + "float root(float x) {\n    return t2(x) * 2.0 - x;\n}\n";
    let unit = budgeted(DEFAULT_INLINE_LIMIT, 300)
        .compile(&src, "tree.msl")
        .unwrap();
    let mut compiled = compiled_functions(&unit, "root");
    compiled.sort();
    assert_eq!(compiled, ["root", "t1", "t2"]);
    let unlimited = budgeted(DEFAULT_INLINE_LIMIT, usize::MAX)
        .compile(&src, "tree.msl")
        .unwrap();
    assert_eq!(compiled_functions(&unlimited, "root"), ["root"]);
    for x in [0.5f32, -3.25, 1e10, f32::NAN] {
        agrees_with_the_interpreter(&unit, "root", &[Value::Float(x)]);
    }
}

const UNCALLABLE: &str = r#"
float sq(float x) {
    return x * x;
}

float helper(float x, int n) {
    float s = x;
    for (int k = 0; k < n; ++k)
        s = s * 0.5 + float(k) * 0.25;
    return s;
}

float total(float v[]) {
    float s = 0.0;
    for (int k = 0; k < 3; ++k)
        s += helper(v[k], k) + sq(v[k]);
    return s;
}

float uses(float x) {
    float a[3] = { x, x + 1.0, x * 2.0 };
    float b[2] = { -x, sq(x) };
    return total(a) + total(b) * 0.5 + sq(x + 3.0);
}

shader Heavy {
  input:
    float gain = 1.5;
  output:
    float result;

  float scaled(float x) {
      return helper(x * gain, 2) + sq(x);
  }

  void main() {
      result = scaled(state::position.x) + scaled(state::position.y);
  }
};
"#;

#[test]
fn tiny_callees_methods_and_unsized_array_parameters_stay_inlined() {
    // A budget of 0 calls every callee that can be called: `helper`, and neither `sq` (a copy is smaller
    // than a call), nor `total` (unsized array parameter), nor the method `scaled`, whose own calls of
    // `helper` are calls.
    let unit = budgeted(DEFAULT_INLINE_LIMIT, 0)
        .compile(UNCALLABLE, "uncallable.msl")
        .unwrap();
    let mut compiled = compiled_functions(&unit, "uses");
    compiled.sort();
    assert_eq!(compiled, ["helper", "uses"]);
    let mut main = compiled_functions(&unit, "Heavy::main");
    main.sort();
    assert_eq!(main, ["helper", "main"]);
    for x in [0.75f32, -2.0, 0.0, f32::INFINITY] {
        agrees_with_the_interpreter(&unit, "uses", &[Value::Float(x)]);
    }
}

/// A method of about 1,200 expressions called from 400 places: 480,000 expressions inlined, past the
/// lowering's hard limit. The budget cannot call a method, and the error says which one it is.
#[test]
fn the_error_past_the_limit_names_what_cannot_be_called() {
    let mut body = String::new();
    for k in 0..200 {
        body.push_str(&format!("      s = s * 1.5 + x * {k}.0;\n"));
    }
    let mut calls = String::new();
    for k in 0..400 {
        calls.push_str(&format!("      acc += heavy(acc + {k}.0);\n"));
    }
    let src = format!(
        "shader Big {{\n  output:\n    float result;\n\n  float heavy(float x) {{\n      float s = x;\n\
         {body}      return s;\n  }}\n\n  void main() {{\n      float acc = state::position.x;\n\
         {calls}      result = acc;\n  }}\n}};\n"
    );
    let msg = match Engine::new(EngineConfig::default())
        .unwrap()
        .compile(&src, "big.msl")
    {
        Err(e) => e.to_string(),
        Ok(_) => panic!("a main of 480,000 inlined expressions compiled"),
    };
    assert!(msg.contains("expressions after inlining"), "{msg}");
    assert!(msg.contains("`heavy` (a shader method"), "{msg}");
    assert!(msg.contains("cannot be called out of line"), "{msg}");
}

/// The program of "a helper called from thousands of places" (25 s and 1.15 GB to compile before the
/// budget) compiles in the normal test run and gives the interpreter's results.
#[test]
fn a_helper_called_from_5000_places_compiles() {
    let unit = Engine::new(EngineConfig::default())
        .unwrap()
        .compile(&many_calls(5000), "calls.msl")
        .unwrap();
    for (x, steps) in [(0.5f32, 3), (-7.0, 1), (1e20, 4), (f32::NAN, 2)] {
        agrees_with_the_interpreter(&unit, "calls", &[Value::Float(x), Value::Int(steps)]);
    }
}

/// The four benchmark shaders are far below the default budget: the same code as without a budget, one
/// entry each.
#[test]
fn the_benchmark_shaders_are_inside_the_default_budget() {
    for (shader, src) in [
        (
            "Bench_phong",
            include_str!("../../../../benches/shaders/phong.msl"),
        ),
        (
            "Bench_marble",
            include_str!("../../../../benches/shaders/marble.msl"),
        ),
        (
            "Bench_tiles",
            include_str!("../../../../benches/shaders/tiles.msl"),
        ),
        (
            "Bench_bsdf_select",
            include_str!("../../../../benches/shaders/bsdf_select.msl"),
        ),
    ] {
        let main = format!("{shader}::main");
        let listing = |engine: Engine| {
            let unit = engine.compile(src, "bench.msl").unwrap();
            assert_eq!(compiled_functions(&unit, &main), ["main"], "{shader}");
            unit.disassemble(&main).unwrap()
        };
        let default = listing(Engine::new(EngineConfig::default()).unwrap());
        let unlimited = listing(budgeted(DEFAULT_INLINE_LIMIT, usize::MAX));
        assert_eq!(default, unlimited, "{shader}");
    }
}
