//! Alias regions (`metasl_codegen::regions`): arrays and host blocks each get their own region, so
//! Cranelift forwards stores to loads; stores overwritten unread are removed, and state reads may move.
//! The results must not change where an address escapes, an index is dynamic, an array is copied (also
//! a large one, copied in a loop), or a method writes outputs between reads of an array.

use metasl_interp::{Interpreter, Value};
use metasl_ir::StateVar;
use metasl_jit::{Engine, EngineConfig, StateBlock, Unit};

const SOURCE: &str = r#"
float forwarded(float x) {
    float a[3];
    a[0] = x;
    a[1] = x * 2.0;
    a[2] = a[0] + a[1];
    return a[2] * a[1];
}

float dynamic_write(float x, int i) {
    float a[4] = { 1.0, 2.0, 3.0, 4.0 };
    a[i] = x;             // any element, or none when out of bounds
    return a[0] + a[1] * 10.0 + a[2] * 100.0 + a[3] * 1000.0;
}

float copies(float x, int i) {
    float a[3] = { x, x + 1.0, x + 2.0 };
    float b[3] = a;
    a[1] = -1.0;
    b[i] = 7.0;
    return a[1] + b[0] * 10.0 + b[1] * 100.0 + b[2] * 1000.0;
}

void fill(out float p[3], float x) { p[0] = x; p[1] = p[0] * 3.0; p[2] = p[1] - x; }

float through_out_parameter(float x) {
    float p[3];
    fill(p, x);
    float q[3];
    fill(q, p[2]);
    return p[0] + p[1] + p[2] + q[2] * 0.5;
}

/* Declared (zeroed), then filled: the zeroing of a[0..2] is overwritten before anything reads it, but
   after calls of libm (precise mode), which Cranelift must assume read memory. */
float filled(float x) {
    float a[4];
    a[0] = sin(x);
    a[1] = x * 2.0;
    a[2] = cos(a[1]) + 1.0;
    float r = 0.0;
    if (x > 1.0)
        r = a[0] + a[3];
    else
        r = a[1] * a[2];
    return r;
}

/* Read between two stores to the same element, and passed to a call between two others: those stores
   stay. */
float sum2(float a[2]) { return a[0] + a[1]; }

float read_between(float x, int i) {
    float a[2];
    a[0] = sin(x);
    float first = a[i & 1] * 3.0;
    a[0] = first + x;
    float b[2];
    b[1] = x;
    float s = sum2(b);
    b[1] = s;
    return a[0] + first + a[1] + b[1];
}

/* An array handed to the runtime through an unsized parameter, and an element stored again after the
   first call: the runtime must see the values stored before each call. (The store-removal rule for a
   slot a call receives is tested on hand-built CLIF in `metasl_codegen::regions`.) */
float runtime_sum(float p[], Bsdf_components t[]) {
    return bsdf_component_sum(p, t, bsdf::diffuse_reflection | bsdf::glossy_reflection);
}

float read_by_call(float x) {
    float p[2];
    Bsdf_components t[2];
    p[0] = x;
    p[1] = 0.5;
    t[0] = bsdf::diffuse_reflection;
    t[1] = bsdf::glossy_reflection;
    float s = runtime_sum(p, t);
    p[0] = s * 2.0;
    return p[0] + runtime_sum(p, t);
}

struct Pair { float v[2]; int n; };

float in_struct(float x, int i) {
    Pair s;
    s.v[0] = x;
    s.v[1] = x * x;
    s.n = i;
    Pair t = s;
    t.v[i % 2] = -x;
    return s.v[0] + s.v[1] + t.v[0] * 10.0 + t.v[1] * 100.0 + float(t.n);
}

/* More than 64 lanes: zeroed and copied in emitted loops rather than lane by lane. */
float large(float x, int i) {
    float a[100];
    a[i] = x;
    a[99] = a[i] * 2.0;
    float b[100] = a;
    b[0] = -1.0;
    float s = 0.0;
    for (int k = 0; k < 100; ++k) s += a[k] + b[k] * 0.5;
    return s + b[i] + a[0];
}

shader Outputs {
  input:
    float gain = 2.0;
  output:
    float first;
    float second;
    float table[3];
  void main() {
      float a[3];
      a[0] = state::position.x * gain;
      first = a[0];
      a[1] = first + 1.0;
      table[0] = a[1];
      table[1] = table[0] * 2.0;
      second = table[1] + a[0];
      a[2] = second;
      table[2] = a[2] + table[int(state::position.y) % 3];
  }
};
"#;

fn unit() -> Unit {
    Engine::new(EngineConfig::default())
        .unwrap()
        .compile(SOURCE, "regions.msl")
        .unwrap_or_else(|e| panic!("{e}"))
}

/// The optimised CLIF of `name` (the listing before the machine code).
fn clif(unit: &Unit, name: &str) -> String {
    let listing = unit.disassemble(name).unwrap();
    listing
        .split("\n\n  ")
        .next()
        .unwrap_or_default()
        .to_string()
}

/// The values holding a stack slot's address in `clif`.
fn slot_addresses(clif: &str) -> Vec<&str> {
    clif.lines()
        .filter(|l| l.contains("= stack_addr"))
        .filter_map(|l| l.split_whitespace().next())
        .collect()
}

#[test]
fn stores_to_array_elements_are_forwarded_to_later_loads() {
    let clif = clif(&unit(), "forwarded");
    // The values holding the array's address, and the address operand of every load.
    let slots = slot_addresses(&clif);
    assert!(
        !slots.is_empty(),
        "the array lives in a stack slot:\n{clif}"
    );
    let load_addresses: Vec<&str> = clif
        .lines()
        .filter(|l| l.contains("= load"))
        .filter_map(|l| l.split(';').next()?.split_whitespace().last())
        .map(|a| a.split('+').next().unwrap_or(a))
        .collect();
    assert!(
        !load_addresses.iter().any(|a| slots.contains(a)),
        "loads from the array are left:\n{clif}"
    );
}

/// The stores of `name`'s optimised CLIF to its (one) stack slot, as their offset operands.
fn slot_stores(unit: &Unit, name: &str) -> Vec<String> {
    let clif = clif(unit, name);
    let slot = slot_addresses(&clif);
    assert_eq!(slot.len(), 1, "{name}: one array, one slot:\n{clif}");
    clif.lines()
        .filter(|l| l.trim_start().starts_with("store"))
        .filter_map(|l| l.split(';').next()?.split_whitespace().last())
        .filter(|a| a.split('+').next() == Some(slot[0]))
        .map(str::to_string)
        .collect()
}

/// State reads are `readonly` and `can_move` (nothing writes the state during a call), so Cranelift
/// computes them where they are used instead of holding them across calls; reads of the instance block
/// stay in place.
#[test]
fn state_reads_may_move() {
    let clif = clif(&unit(), "Outputs::main");
    let float_loads: Vec<&str> = clif.lines().filter(|l| l.contains("= load.f32")).collect();
    assert!(
        float_loads
            .iter()
            .any(|l| l.contains("readonly") && l.contains("can_move")),
        "no movable state read:\n{clif}"
    );
    assert!(
        float_loads.iter().any(|l| !l.contains("readonly")),
        "the instance block's reads (gain, table) are not read-only:\n{clif}"
    );
}

#[test]
fn stores_overwritten_before_a_read_are_removed() {
    let unit = unit();
    let mut stores = slot_stores(&unit, "filled");
    stores.sort();
    // One store per element: the three values and the zero of the element never written. The zeroing
    // stores of the other three are gone.
    assert_eq!(stores.len(), 4, "filled: {stores:?}");
    stores.dedup();
    assert_eq!(stores.len(), 4, "filled: one store per element: {stores:?}");
}

#[test]
fn results_match_the_interpreter() {
    let unit = unit();
    let m = unit.module().clone();
    let interp = Interpreter::new(&m).unwrap();
    let cases: &[(&str, Vec<Value>)] = &[
        ("forwarded", vec![Value::Float(1.5)]),
        ("forwarded", vec![Value::Float(-0.0)]),
        ("through_out_parameter", vec![Value::Float(0.75)]),
    ];
    let mut all_floats = Vec::new();
    for x in [
        -2.0f32,
        -0.0,
        0.0,
        0.5,
        1.0,
        1.5,
        1e30,
        f32::NAN,
        f32::INFINITY,
    ] {
        all_floats.push(("filled", vec![Value::Float(x)]));
        all_floats.push(("read_by_call", vec![Value::Float(x)]));
        for i in [0, 1, 7] {
            all_floats.push(("read_between", vec![Value::Float(x), Value::Int(i)]));
        }
    }
    let mut all: Vec<(&str, Vec<Value>)> = cases.to_vec();
    all.extend(all_floats);
    for i in [-1, 0, 1, 2, 3, 4, 99, 100, i32::MIN] {
        for name in ["dynamic_write", "copies", "in_struct", "large"] {
            all.push((name, vec![Value::Float(2.5), Value::Int(i)]));
        }
    }
    for (name, args) in all {
        let f = m.find_function(name).unwrap();
        let want = interp.call_function(f, &args).unwrap().0;
        let got = unit.call(name, &args).unwrap().0;
        assert_eq!(format!("{want:?}"), format!("{got:?}"), "{name}({args:?})");
    }
    // A method that writes outputs between reads and writes of an array, reading an output back with
    // a dynamic index.
    let mut jit = unit.instantiate("Outputs", &[]).unwrap();
    let sid = m.find_shader("Outputs").unwrap();
    let mut reference = interp.instantiate(sid, &[]).unwrap();
    for (x, y) in [(0.5f32, 0.0f32), (-3.25, 1.0), (7.0, 2.0), (1.0, 5.0)] {
        let mut st = StateBlock::new();
        st.set_float3(StateVar::Position, [x, y, 0.0]);
        let mut state = metasl_interp::State::default();
        state.set(StateVar::Position, Value::Floats(vec![x, y, 0.0]));
        jit.shade(&st).unwrap();
        interp
            .call_method(&mut reference, metasl_interp::Method::Name("main"), &state)
            .unwrap();
        for name in ["first", "second", "table"] {
            assert_eq!(
                format!("{:?}", reference.get(&m, name).unwrap()),
                format!("{:?}", jit.get(name).unwrap()),
                "{name} at ({x}, {y})"
            );
        }
    }
}
