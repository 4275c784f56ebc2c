//! Function and method handles: looked up once by name (and, for functions, parameter types), then called
//! many times with the results of calls by name; a handle of another unit or shader, or wrong arguments,
//! is a `CallError`, not a crash.

use metasl_interp::Value;
use metasl_jit::{CallError, Engine, EngineConfig, StateBlock, Type, Unit};

const SOURCE: &str = r#"
float f(float x) { return x * x + 1.0; }
int f(int x) { return x * 3; }
float split(float x, out float rest, inout int calls) {
    calls = calls + 1;
    rest = x - floor(x);
    return floor(x);
}
float sum(float xs[]) { return xs[0] + xs[1]; }
shader Counter {
  input:
    float scale = 2.0;
  output:
    float result;
  member:
    int count;
  void main() { result = scale; }
  float advance(float k, inout int n) { count = count + 1; n = n + count; return k * scale + float(count); }
};
shader Other {
  output:
    float result;
  void main() { result = 1.0; }
  float advance(float k, inout int n) { return k; }
};
"#;

fn compile() -> Unit {
    Engine::new(EngineConfig::default())
        .unwrap()
        .compile(SOURCE, "handles.msl")
        .unwrap()
}

#[test]
fn a_function_handle_called_many_times_gives_the_results_of_calls_by_name() {
    let unit = compile();
    let float_f = unit.function("f", &[Type::FLOAT]).unwrap();
    let int_f = unit.function("f", &[Type::INT]).unwrap();
    assert_ne!(float_f, int_f, "each overload has its own handle");
    let split = unit
        .function("split", &[Type::FLOAT, Type::FLOAT, Type::INT])
        .unwrap();
    let sum = unit
        .function("sum", &[Type::array(Type::FLOAT, None)])
        .unwrap();
    for i in 0..200 {
        let x = i as f32 * 0.37 - 20.0;
        let args = [Value::Float(x)];
        assert_eq!(unit.call_handle(&float_f, &args), unit.call("f", &args));
        let args = [Value::Int(i - 100)];
        assert_eq!(unit.call_handle(&int_f, &args), unit.call("f", &args));
        let args = [Value::Float(x), Value::Float(0.0), Value::Int(i)];
        assert_eq!(unit.call_handle(&split, &args), unit.call("split", &args));
        let args = [Value::Array(vec![Value::Float(x), Value::Float(1.5)])];
        assert_eq!(unit.call_handle(&sum, &args), unit.call("sum", &args));
    }
    assert_eq!(
        unit.call_handle(&int_f, &[Value::Int(7)]).unwrap().0,
        Value::Int(21)
    );
    // A clone of the unit shares its functions, and so its handles.
    let clone = unit.clone();
    assert_eq!(
        clone.call_handle(&float_f, &[Value::Float(3.0)]).unwrap().0,
        Value::Float(10.0)
    );
}

#[test]
fn function_handles_are_refused_for_other_units_and_wrong_arguments() {
    let unit = compile();
    let other = compile();
    let float_f = unit.function("f", &[Type::FLOAT]).unwrap();
    assert_eq!(
        other.call_handle(&float_f, &[Value::Float(1.0)]),
        Err(CallError::ForeignHandle { what: "function" })
    );
    assert!(matches!(
        unit.call_handle(&float_f, &[Value::Int(1)]),
        Err(CallError::BadArguments { .. })
    ));
    assert!(matches!(
        unit.call_handle(&float_f, &[]),
        Err(CallError::BadArguments { .. })
    ));
    assert!(matches!(
        unit.call_handle(&float_f, &[Value::Float(1.0), Value::Float(2.0)]),
        Err(CallError::BadArguments { .. })
    ));
    // The lookup itself: an unknown name, and a known name without that signature.
    assert!(matches!(
        unit.function("nope", &[]),
        Err(CallError::NotFound {
            what: "function",
            ..
        })
    ));
    match unit.function("f", &[Type::DOUBLE]) {
        Err(CallError::BadArguments { name, why }) => {
            assert_eq!(name, "f");
            assert!(why.contains("(double)"), "{why}");
        }
        other => panic!("expected no overload, got {other:?}"),
    }
    assert!(matches!(
        unit.function("f", &[Type::FLOAT, Type::FLOAT]),
        Err(CallError::BadArguments { .. })
    ));
    // Methods are not global functions.
    assert!(matches!(
        unit.function("advance", &[Type::FLOAT, Type::INT]),
        Err(CallError::NotFound { .. })
    ));
}

#[test]
fn a_method_handle_called_many_times_gives_the_results_of_calls_by_name() {
    let unit = compile();
    let state = StateBlock::new();
    let mut by_name = unit
        .instantiate("Counter", &[("scale", Value::Float(1.5))])
        .unwrap();
    let mut by_handle = by_name.clone();
    let advance = by_handle.method("advance").unwrap();
    for i in 0..200 {
        let args = [Value::Float(i as f32 * 0.25), Value::Int(i)];
        let want = by_name.call_method("advance", &args, &state);
        let got = by_handle.call_method_handle(&advance, &args, &state);
        assert_eq!(got, want);
        assert_eq!(by_handle.get("count"), by_name.get("count"));
    }
    assert_eq!(by_handle.get("count"), Some(Value::Int(200)));
    // Another instance of the same shader takes the handle too.
    let mut fresh = unit.instantiate("Counter", &[]).unwrap();
    assert_eq!(
        fresh
            .call_method_handle(&advance, &[Value::Float(1.0), Value::Int(0)], &state)
            .unwrap(),
        (Value::Float(3.0), vec![Value::Int(1)])
    );
}

/// A handle looked up on the unit, before any instance exists, is the one the instance gives and
/// works for every instance of its shader.
#[test]
fn a_method_handle_from_the_unit_serves_every_instance_of_its_shader() {
    let unit = compile();
    let state = StateBlock::new();
    let advance = unit.method("Counter", "advance").unwrap();
    let mut a = unit.instantiate("Counter", &[]).unwrap();
    let mut b = unit
        .instantiate("Counter", &[("scale", Value::Float(3.0))])
        .unwrap();
    assert_eq!(advance, a.method("advance").unwrap());
    let args = [Value::Float(1.0), Value::Int(0)];
    let by_name = a.clone().call_method("advance", &args, &state);
    assert_eq!(
        by_name,
        Ok((Value::Float(1.0 * 2.0 + 1.0), vec![Value::Int(1)]))
    );
    assert_eq!(a.call_method_handle(&advance, &args, &state), by_name);
    assert_eq!(
        b.call_method_handle(&advance, &args, &state),
        Ok((Value::Float(1.0 * 3.0 + 1.0), vec![Value::Int(1)]))
    );
    let mut other = unit.instantiate("Other", &[]).unwrap();
    assert_eq!(
        other.call_method_handle(&advance, &args, &state),
        Err(CallError::ForeignHandle { what: "method" })
    );
}

#[test]
fn method_handles_are_refused_for_other_shaders_units_and_wrong_arguments() {
    let unit = compile();
    let state = StateBlock::new();
    let mut inst = unit.instantiate("Counter", &[]).unwrap();
    let advance = inst.method("advance").unwrap();
    let args = [Value::Float(1.0), Value::Int(0)];
    let mut other_shader = unit.instantiate("Other", &[]).unwrap();
    assert_eq!(
        other_shader.call_method_handle(&advance, &args, &state),
        Err(CallError::ForeignHandle { what: "method" })
    );
    let mut other_unit = compile().instantiate("Counter", &[]).unwrap();
    assert_eq!(
        other_unit.call_method_handle(&advance, &args, &state),
        Err(CallError::ForeignHandle { what: "method" })
    );
    assert!(matches!(
        inst.call_method_handle(&advance, &[Value::Int(1), Value::Int(0)], &state),
        Err(CallError::BadArguments { .. })
    ));
    assert!(matches!(
        inst.call_method_handle(&advance, &[Value::Float(1.0)], &state),
        Err(CallError::BadArguments { .. })
    ));
    assert!(matches!(
        inst.method("nope"),
        Err(CallError::NotFound { what: "method", .. })
    ));
    assert!(matches!(
        unit.method("Counter", "nope"),
        Err(CallError::NotFound { what: "method", .. })
    ));
    assert!(matches!(
        unit.method("Nobody", "advance"),
        Err(CallError::NotFound { what: "shader", .. })
    ));
    // The refused calls ran nothing.
    assert_eq!(inst.get("count"), Some(Value::Int(0)));
    assert_eq!(other_unit.get("count"), Some(Value::Int(0)));
}
