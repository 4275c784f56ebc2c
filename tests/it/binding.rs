//! Instance binding in both engines: the interpreter and the JIT execute one instantiation plan
//! (`metasl_value::plan`), so given values, folded defaults, initialisers, state-following inputs
//! (`default_to_state`, copied in before every call), texture defaults and the errors for wrong
//! names, types and texture handles agree. Every variable is compared by name after instantiation and
//! after calls with changing state; the JIT runs generic and specialised.

use crate::support::{compile_text, engine, values_match};
use metasl::interp::{InterpError, Interpreter, Method, State, Value};
use metasl::ir::{Module, StateVar};
use metasl::{CallError, Engine, EngineConfig, StateBlock};
use std::sync::OnceLock;

const SOURCE: &str = r#"
int helper(int x) { return x * 3 + 1; }

shader Bind {
  input:
    float k = 0.5;
    float3 c = float3(1, 2, 3);
    int n = helper(4);
    float3 sn = state::normal;
    float w[3] = {1, 2, 3};
    Bsdf_components flags = bsdf::diffuse;
    int space = 1;
    float2 uv { default_to_state("texture_coordinate", "space"); };
    float3 nrm { default_to_state("normal"); };
    float4 v4 = float4(9) { default_to_state("normal"); };
    float r = 4 { default_to_state("ray_length"); };
    texture2D tex;
  output:
    float3 out_c;
    float2 out_uv;
    float3 out_nrm;
    float4 out_v4;
    float out_sum;
  member:
    float calls = 10;
  void main() {
    calls += 1.0;
    out_c = c * k;
    out_uv = uv;
    out_nrm = nrm + sn;
    out_v4 = v4;
    out_sum = w[0] + w[1] + w[2] + float(n) + r + float(int(flags));
  }
};
"#;

fn module() -> &'static (Module, metasl::Unit, metasl::Unit) {
    static M: OnceLock<(Module, metasl::Unit, metasl::Unit)> = OnceLock::new();
    M.get_or_init(|| {
        let m = compile_text(SOURCE).unwrap_or_else(|d| panic!("{d}"));
        let generic = engine().compile_module(m.clone()).unwrap();
        let specializing = Engine::new(EngineConfig {
            specialize: true,
            ..EngineConfig::default()
        })
        .unwrap()
        .compile_module(m.clone())
        .unwrap();
        (m, generic, specializing)
    })
}

/// A state whose texture coordinates, normal and ray length differ from the default and from `seed`
/// to `seed`.
fn state(seed: f32) -> State {
    let mut s = State::default();
    s.set(
        StateVar::TextureCoordinate,
        Value::Array(
            (0..4)
                .map(|i| Value::Floats(vec![seed + i as f32, -seed, 0.5, 1.0]))
                .collect(),
        ),
    );
    s.set(StateVar::Normal, Value::Floats(vec![seed, 0.6, 0.8]));
    s.set(StateVar::RayLength, Value::Float(2.0 * seed));
    s
}

/// Instantiates `Bind` with `inputs` in both engines and compares every variable after
/// instantiation and after each call, one call per state.
fn compare(inputs: &[(&str, Value)], states: &[State]) {
    let (m, generic, specializing) = module();
    let interp = Interpreter::new(m).unwrap();
    let sid = m.find_shader("Bind").unwrap();
    for unit in [generic, specializing] {
        let mut a = interp.instantiate(sid, inputs).unwrap();
        let mut b = unit.instantiate("Bind", inputs).unwrap();
        let check = |a: &metasl::interp::Instance, b: &metasl::Instance, when: &str| {
            for var in &m.shaders[sid.index()].vars {
                let want = a.get(m, &var.name).unwrap();
                let got = b.get(&var.name).unwrap();
                assert!(
                    values_match(want, &got, None),
                    "{} {when} (inputs {inputs:?}, specialized {}): interpreter {want:?}, JIT {got:?}",
                    var.name,
                    b.is_specialized()
                );
            }
        };
        check(&a, &b, "after instantiation");
        for (i, s) in states.iter().enumerate() {
            interp.call_method(&mut a, Method::Name("main"), s).unwrap();
            b.shade(&StateBlock::from_state(s)).unwrap();
            check(&a, &b, &format!("after call {i}"));
        }
    }
}

#[test]
fn defaults_given_values_and_state_following_inputs_agree() {
    let states = [state(0.25), state(-3.0), state(7.5)];
    compare(&[], &states);
    compare(
        &[
            ("k", Value::Float(-2.0)),
            ("n", Value::Int(-8)),
            ("w", Value::Array(vec![Value::Float(0.5); 3])),
            ("flags", Value::BsdfComponents(63)),
            ("space", Value::Int(3)),
        ],
        &states,
    );
    // Bound inputs do not follow the state; an index out of range is clamped.
    compare(
        &[
            ("uv", Value::Floats(vec![0.125, 0.375])),
            ("nrm", Value::Floats(vec![1.0, 2.0, 3.0])),
            ("space", Value::Int(99)),
        ],
        &states,
    );
    compare(
        &[("space", Value::Int(-5)), ("r", Value::Float(1.5))],
        &states,
    );
}

#[test]
fn state_following_inputs_take_the_state_of_each_call() {
    let (m, unit, _) = module();
    let interp = Interpreter::new(m).unwrap();
    let mut a = interp
        .instantiate(m.find_shader("Bind").unwrap(), &[])
        .unwrap();
    let mut b = unit.instantiate("Bind", &[]).unwrap();
    // Before any call a following input holds its default (zero without one).
    for (name, want) in [
        ("uv", Value::Floats(vec![0.0, 0.0])),
        ("v4", Value::Floats(vec![9.0; 4])),
        ("r", Value::Float(4.0)),
    ] {
        assert_eq!(a.get(m, name), Some(&want), "{name}");
        assert_eq!(b.get(name), Some(want), "{name}");
    }
    let s = state(0.25);
    interp
        .call_method(&mut a, Method::Name("main"), &s)
        .unwrap();
    b.shade(&StateBlock::from_state(&s)).unwrap();
    for (name, want) in [
        // Element `space` (1) of the texture coordinates, first two lanes.
        ("uv", Value::Floats(vec![1.25, -0.25])),
        ("nrm", Value::Floats(vec![0.25, 0.6, 0.8])),
        // Three lanes follow the float3 normal, the fourth keeps its default.
        ("v4", Value::Floats(vec![0.25, 0.6, 0.8, 9.0])),
        ("r", Value::Float(0.5)),
        // A default that reads the state is evaluated per point while the input is unbound
        // (dialect section 11).
        ("sn", Value::Floats(vec![0.25, 0.6, 0.8])),
    ] {
        assert_eq!(a.get(m, name), Some(&want), "{name}");
        assert_eq!(b.get(name), Some(want), "{name}");
    }
}

/// What kind of error each engine gave.
#[derive(Debug, PartialEq)]
enum Kind {
    NotFound,
    BadArguments,
    Texture,
}

fn interp_kind(e: InterpError) -> Kind {
    match e {
        InterpError::NotFound(_) => Kind::NotFound,
        InterpError::BadArguments(_) => Kind::BadArguments,
        InterpError::Texture(_) => Kind::Texture,
        other => panic!("unexpected interpreter error {other}"),
    }
}

fn jit_kind(e: CallError) -> Kind {
    match e {
        CallError::NotFound { what: "input", .. } => Kind::NotFound,
        CallError::BadArguments { .. } => Kind::BadArguments,
        CallError::Texture { .. } => Kind::Texture,
        other => panic!("unexpected JIT error {other}"),
    }
}

/// Instantiates `shader` in both engines and returns the kind of error both gave.
fn both_fail(m: &Module, unit: &metasl::Unit, shader: &str, inputs: &[(&str, Value)]) -> Kind {
    let interp = Interpreter::new(m).unwrap();
    let a = interp
        .instantiate(m.find_shader(shader).unwrap(), inputs)
        .map(|_| ())
        .map_err(interp_kind);
    let b = unit
        .instantiate(shader, inputs)
        .map(|_| ())
        .map_err(jit_kind);
    assert_eq!(a, b, "{shader} with {inputs:?}");
    a.expect_err("instantiation should fail")
}

#[test]
fn wrong_names_types_and_texture_handles_are_errors_in_both_engines() {
    let (m, unit, _) = module();
    for (input, kind) in [
        (("nope", Value::Float(1.0)), Kind::NotFound),
        (("out_c", Value::Floats(vec![0.0; 3])), Kind::NotFound),
        (("calls", Value::Float(1.0)), Kind::NotFound),
        (("k", Value::Int(1)), Kind::BadArguments),
        (("k", Value::Double(1.0)), Kind::BadArguments),
        (("c", Value::Floats(vec![1.0, 2.0])), Kind::BadArguments),
        (("uv", Value::Float(1.0)), Kind::BadArguments),
        (
            ("w", Value::Array(vec![Value::Float(1.0); 2])),
            Kind::BadArguments,
        ),
        (("flags", Value::Int(1)), Kind::BadArguments),
        (("tex", Value::Float(1.0)), Kind::BadArguments),
        // A handle the engine's (empty) texture store does not hold.
        (
            ("tex", Value::Texture(metasl::interp::TextureHandle(3))),
            Kind::BadArguments,
        ),
        // A file name for a texture input is loaded at instantiation.
        (
            (
                "tex",
                Value::String("/nonexistent/metasl-binding.png".into()),
            ),
            Kind::Texture,
        ),
    ] {
        assert_eq!(
            both_fail(m, unit, "Bind", std::slice::from_ref(&input)),
            kind,
            "{input:?}"
        );
    }
    // Names are checked before types.
    assert_eq!(
        both_fail(
            m,
            unit,
            "Bind",
            &[("k", Value::Int(1)), ("nope", Value::Float(1.0))]
        ),
        Kind::NotFound
    );
}

#[test]
fn texture_defaults_are_loaded_at_instantiation_in_both_engines() {
    let source = r#"
shader Missing { input: texture2D t = "/nonexistent/metasl-binding-default.png"; output: Color c; void main() { c = tex2D(t, float2(0.5)); } };
shader Empty { input: texture2D t = ""; output: Color c; void main() { c = tex2D(t, float2(0.5)); } };
"#;
    let m = compile_text(source).unwrap_or_else(|d| panic!("{d}"));
    let unit = engine().compile_module(m.clone()).unwrap();
    // A default file that cannot be loaded is an error at instantiation, unless the input is bound.
    assert_eq!(both_fail(&m, &unit, "Missing", &[]), Kind::Texture);
    let unbound = [("t", Value::Texture(metasl::interp::TextureHandle::UNBOUND))];
    for (shader, inputs) in [("Empty", &[][..]), ("Missing", &unbound[..])] {
        let interp = Interpreter::new(&m).unwrap();
        let mut a = interp
            .instantiate(m.find_shader(shader).unwrap(), inputs)
            .unwrap();
        let mut b = unit.instantiate(shader, inputs).unwrap();
        interp
            .call_method(&mut a, Method::Name("main"), &State::default())
            .unwrap();
        b.shade(&StateBlock::new()).unwrap();
        let zero = Value::Floats(vec![0.0; 4]);
        assert_eq!(
            a.get(&m, "c"),
            Some(&zero),
            "{shader}: an unbound texture samples Color(0)"
        );
        assert_eq!(b.get("c"), Some(zero), "{shader}");
    }
}

#[test]
fn a_texture_default_naming_a_const_string_runs_on_the_interpreter_only() {
    let source = r#"
const String MISSING = "/nonexistent/metasl-binding-const.png";
shader FromConst { input: texture2D t = MISSING; output: Color c; void main() { c = tex2D(t, float2(0.5)); } };
"#;
    let m = compile_text(source).unwrap_or_else(|d| panic!("{d}"));
    // The plan reads the `const`'s file name: the interpreter loads it (here: reports it missing).
    let interp = Interpreter::new(&m).unwrap();
    let sid = m.find_shader("FromConst").unwrap();
    assert!(matches!(
        interp.instantiate(sid, &[]),
        Err(InterpError::Texture(message)) if message.contains("metasl-binding-const.png")
    ));
    // Compiled code has no `String` values yet, so the JIT does not compile the module.
    assert!(engine().compile_module(m).is_err());
}
