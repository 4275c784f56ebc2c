//! Arrays that `check` accepts run on every engine (`metasl_ir::limits`): a `float4 a[65536]` (1 MiB)
//! and a function holding 8 MiB of arrays run on the JIT, whose large arrays live in scratch memory the
//! unit or instance keeps (`CallContext::scratch`) instead of the machine stack, and on the
//! interpreter, which reads and writes elements in place (the test writes and reads 65,536 elements,
//! minutes of work if each access copied the array), with the same results bit for bit; through calls
//! by name, calls out of line, instances and threads. Past the limits of one value or of what one call
//! holds, sema refuses the program with a diagnostic.

use metasl_interp::{Interpreter, Method, State, Value};
use metasl_jit::{Engine, EngineConfig, Error, StateBlock, Unit};

const ARRAYS: &str = r#"
float fill_and_sum(float x) {
    float4 a[65536];
    for (int i = 0; i < 65536; i++) {
        a[i] = float4(x * float(i % 97), float(i), 1.0, -x);
    }
    float s = 0.0;
    for (int i = 0; i < 65536; i++) {
        s += a[i].x + a[65535 - i].w * float(i % 3);
    }
    // An index past the end reads zero (dialect section 10).
    return s + a[65535].y + a[int(x) + 70000].z;
}

float eight_mib(float x) {
    float4 a0[65536]; float4 a1[65536]; float4 a2[65536]; float4 a3[65536];
    float4 a4[65536]; float4 a5[65536]; float4 a6[65536]; float4 a7[65536];
    for (int i = 0; i < 65536; i += 511) {
        a0[i] = float4(x + float(i));
        a1[i] = a0[i] * 2.0;
        a2[65535 - i] = a1[i] - float4(1.0);
        a3[i] = a2[65535 - i].xxyy;
        a4[i] = a3[i] + a0[i];
        a5[i] = a4[i] * 0.5;
        a6[i] = a5[i] + a1[i];
        a7[i] = a6[i] - a2[65535 - i];
    }
    float s = 0.0;
    for (int i = 0; i < 65536; i += 511) { s += a7[i].x + a7[i].w; }
    return s + a7[65535].x + a0[1].y;
}

float twice(float x) {
    return fill_and_sum(x) + fill_and_sum(x * 0.5);
}

float copied(float x) {
    float4 a[65536];
    a[12345] = float4(x, 2.0 * x, 3.0, 4.0);
    float4 b[65536] = a;
    b[1] = float4(1.0);
    return b[12345].y + b[1].x + a[1].x;
}

shader Heavy {
  input:
    float gain = 0.5;
  output:
    float result;
  void main() {
      float4 a[65536];
      for (int i = 0; i < 65536; i += 7) { a[i] = float4(gain * float(i)); }
      float s = 0.0;
      for (int i = 0; i < 65536; i += 7) { s += a[i].z; }
      result = s;
  }
};
"#;

fn compile(config: EngineConfig) -> Unit {
    Engine::new(config)
        .unwrap()
        .compile(ARRAYS, "arrays.msl")
        .unwrap_or_else(|e| panic!("{e}"))
}

/// `name(x)` on the JIT and the interpreter: the same value, which is returned.
fn both(unit: &Unit, name: &str, x: f32) -> Value {
    let jit = unit.call(name, &[Value::Float(x)]).unwrap().0;
    let interp = Interpreter::new(unit.module()).unwrap();
    let f = unit.module().find_function(name).unwrap();
    let want = interp.call_function(f, &[Value::Float(x)]).unwrap().0;
    assert_eq!(jit, want, "{name}({x})");
    jit
}

#[test]
fn a_float4_array_of_65536_elements_runs_in_both_engines() {
    let unit = compile(EngineConfig::default());
    let got = both(&unit, "fill_and_sum", 0.25);
    assert!(
        matches!(got, Value::Float(s) if s.is_finite() && s != 0.0),
        "{got:?}"
    );
    // The second call reuses the unit's scratch buffer, and finds its own zeroed locals.
    assert_eq!(
        unit.call("fill_and_sum", &[Value::Float(0.25)]).unwrap().0,
        got
    );
    let got = both(&unit, "copied", 1.5);
    assert_eq!(got, Value::Float(4.0));
}

#[test]
fn a_function_holding_8_mib_of_arrays_runs_in_both_engines() {
    let unit = compile(EngineConfig::default());
    for x in [0.0, 1.0, -3.5] {
        both(&unit, "eight_mib", x);
    }
}

/// Every call out of line: `twice` calls `fill_and_sum`'s entry twice, whose array lives after
/// `twice`'s own scratch area.
#[test]
fn large_arrays_in_functions_called_out_of_line_run() {
    let unit = compile(EngineConfig {
        inline_limit: 0,
        ..EngineConfig::default()
    });
    both(&unit, "twice", 0.75);
    both(&unit, "eight_mib", 2.0);
}

#[test]
fn calls_from_several_threads_each_get_their_own_scratch_memory() {
    let unit = compile(EngineConfig::default());
    let want: Vec<Value> = (0..2)
        .map(|i| both(&unit, "fill_and_sum", i as f32))
        .collect();
    std::thread::scope(|s| {
        for (i, want) in want.iter().enumerate() {
            let unit = unit.clone();
            s.spawn(move || {
                for _ in 0..3 {
                    let got = unit
                        .call("fill_and_sum", &[Value::Float(i as f32)])
                        .unwrap()
                        .0;
                    assert_eq!(&got, want, "thread {i}");
                }
            });
        }
    });
}

#[test]
fn a_shader_with_a_large_array_shades_like_the_interpreter() {
    for specialize in [false, true] {
        let unit = compile(EngineConfig {
            specialize,
            ..EngineConfig::default()
        });
        let inputs = [("gain", Value::Float(0.125))];
        let mut jit = unit.instantiate("Heavy", &inputs).unwrap();
        let m = unit.module();
        let interp = Interpreter::new(m).unwrap();
        let mut reference = interp
            .instantiate(m.find_shader("Heavy").unwrap(), &inputs)
            .unwrap();
        interp
            .call_method(&mut reference, Method::Name("main"), &State::default())
            .unwrap();
        let want = reference.get(m, "result").cloned();
        for _ in 0..2 {
            jit.shade(&StateBlock::new()).unwrap();
            assert_eq!(jit.get("result"), want, "specialize {specialize}");
        }
        // A clone shades with its own scratch memory.
        let mut clone = jit.clone();
        clone.shade(&StateBlock::new()).unwrap();
        assert_eq!(clone.get("result"), want);
    }
}

fn refused(src: &str) -> String {
    match Engine::new(EngineConfig::default())
        .unwrap()
        .compile(src, "big.msl")
    {
        Err(Error::Compile { rendered, .. }) => rendered,
        Err(e) => panic!("unexpected error {e}"),
        Ok(_) => panic!("accepted a program past the limits"),
    }
}

#[test]
fn values_and_calls_past_the_limits_are_diagnostics() {
    let rendered =
        refused("struct Big { float4 a[65536]; };\nfloat f() { Big b[64]; return b[0].a[0].x; }\n");
    assert!(rendered.contains("too large"), "{rendered}");
    assert!(refused("float f() { float a[65537]; return a[0]; }").contains("out of range"));
    let fields: String = (0..65).map(|i| format!("float4 f{i}[65536]; ")).collect();
    let rendered = refused(&format!(
        "struct Huge {{ {fields}}};\nfloat f() {{ return 0.0; }}\n"
    ));
    assert!(
        rendered.contains("struct `Huge` is too large"),
        "{rendered}"
    );
    let fields: String = (0..60).map(|i| format!("float4 f{i}[65536]; ")).collect();
    let rendered = refused(&format!(
        "struct Wide {{ {fields}}};\nfloat f() {{ Wide a; Wide b; Wide c; return a.f0[0].x; }}\n"
    ));
    assert!(rendered.contains("needs too much memory"), "{rendered}");
}
