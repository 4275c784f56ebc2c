//! Dialect section 11, names: bare state variables (every one read bare equals its `state::` read,
//! shadowing by every kind of declaration, the local-initialiser rule, writes refused), the built-in
//! float constants (their bits, shadowing), and input defaults that read the state and earlier inputs
//! (evaluated per shading point while unbound; bound values override them). Every program runs on
//! the interpreter and on the JIT, generic and specialised, and every shader variable is compared.

use crate::support::{compile_text, engine, function_id, values_match};
use metasl::interp::{Interpreter, Method, State, Value};
use metasl::ir::{Module, Scalar, StateVar, Type};
use metasl::{Engine, EngineConfig, StateBlock};

/// A value of type `ty` that differs per `seed` and from the default state.
fn sample(ty: &Type, seed: u32) -> Value {
    let f = |k: u32| 0.125 * (seed * 7 + k) as f32 + 0.5;
    match ty {
        Type::Scalar(Scalar::Float) => Value::Float(f(0)),
        Type::Scalar(Scalar::Int) => Value::Int(3 + seed as i32),
        Type::Scalar(Scalar::Bool) => Value::Bool(true),
        Type::Vector(Scalar::Float, n) => Value::Floats((0..u32::from(*n)).map(f).collect()),
        Type::Matrix(Scalar::Float, r, c) => {
            Value::Floats((0..u32::from(*r) * u32::from(*c)).map(f).collect())
        }
        Type::Array(elem, Some(n)) => {
            Value::Array((0..*n).map(|i| sample(elem, seed * 5 + i + 1)).collect())
        }
        other => panic!("no sample for {other}"),
    }
}

/// A state with every non-string variable set to a sample value (seeded), and d/dx, d/dy of the
/// float ones set too.
pub(crate) fn full_state(seed: u32) -> State {
    let mut s = State::default();
    for (i, &v) in StateVar::ALL.iter().enumerate() {
        if v.ty() == Type::String {
            continue;
        }
        let k = seed * 100 + i as u32;
        s.set(v, sample(&v.ty(), k));
        if v.ty().is_float_based() || matches!(v.ty(), Type::Array(ref e, _) if e.is_float_based())
        {
            s.set_dx(v, sample(&v.ty(), k + 31));
            s.set_dy(v, sample(&v.ty(), k + 57));
        }
    }
    s
}

/// Runs `shader` of `source` with `inputs` on the interpreter and the JIT (generic and specialised):
/// `main` once per state, every variable compared after instantiation and after each call. Returns
/// the interpreter's instance after each call.
pub(crate) fn run_both(
    source: &str,
    shader: &str,
    inputs: &[(&str, Value)],
    states: &[State],
) -> Vec<metasl::interp::Instance> {
    let m = compile_text(source).unwrap_or_else(|d| panic!("{d}"));
    run_module(&m, shader, inputs, states, |_, _, _| {})
}

/// [`run_both`] on a compiled module, with `also` called after each call with both instances and
/// the state (to call other methods on them).
fn run_module(
    m: &Module,
    shader: &str,
    inputs: &[(&str, Value)],
    states: &[State],
    mut also: impl FnMut(&mut metasl::interp::Instance, &mut metasl::Instance, &State),
) -> Vec<metasl::interp::Instance> {
    let interp = Interpreter::new(m).unwrap();
    let sid = m.find_shader(shader).unwrap();
    let specializing = Engine::new(EngineConfig {
        specialize: true,
        ..EngineConfig::default()
    })
    .unwrap();
    let mut out = Vec::new();
    for (u, eng) in [engine(), &specializing].into_iter().enumerate() {
        let unit = eng.compile_module(m.clone()).unwrap();
        let mut a = interp.instantiate(sid, inputs).unwrap();
        let mut b = unit.instantiate(shader, inputs).unwrap();
        let check = |a: &metasl::interp::Instance, b: &metasl::Instance, when: &str| {
            for var in &m.shaders[sid.index()].vars {
                let want = a.get(m, &var.name).unwrap();
                let got = b.get(&var.name).unwrap();
                assert!(
                    values_match(want, &got, None),
                    "{shader}.{} {when} (inputs {inputs:?}, specialized {}): interpreter {want:?}, JIT {got:?}",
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
            also(&mut a, &mut b, s);
            check(&a, &b, &format!("after the other calls of call {i}"));
            if u == 0 {
                out.push(a.clone());
            }
        }
    }
    out
}

/// The MetaSL declaration of a variable `name` of type `ty`.
fn decl(m: &Module, ty: &Type, name: &str) -> String {
    match ty {
        Type::Array(elem, Some(n)) => format!("{} {name}[{n}]", m.type_name(elem)),
        t => format!("{} {name}", m.type_name(t)),
    }
}

#[test]
fn every_state_variable_read_bare_equals_its_state_read() {
    let m0 = Module::default();
    // The MetaSL 1.0 aliases work bare too.
    let mut names: Vec<(String, StateVar)> = StateVar::ALL
        .iter()
        .filter(|v| v.ty() != Type::String)
        .map(|v| (v.name().to_string(), *v))
        .collect();
    names.push(("texture_tangent".into(), StateVar::TextureTangentU));
    names.push(("texture_binormal".into(), StateVar::TextureTangentV));
    let mut globals = String::new();
    let mut outputs = String::new();
    let mut body = String::new();
    for (i, (name, v)) in names.iter().enumerate() {
        let ty = v.ty();
        outputs.push_str(&format!(
            "    {};\n    {};\n",
            decl(&m0, &ty, &format!("bare{i}")),
            decl(&m0, &ty, &format!("qual{i}"))
        ));
        body.push_str(&format!(
            "    bare{i} = {name};\n    qual{i} = state::{name};\n"
        ));
        if !v.is_array() {
            let t = m0.type_name(&ty);
            globals.push_str(&format!("{t} read{i}() {{ return {name}; }}\n"));
            outputs.push_str(&format!("    {};\n", decl(&m0, &ty, &format!("global{i}"))));
            body.push_str(&format!("    global{i} = read{i}();\n"));
        } else {
            // An element, as library code writes `texture_coordinate[i]`.
            let elem = match &ty {
                Type::Array(e, _) => (**e).clone(),
                _ => unreachable!(),
            };
            outputs.push_str(&format!("    {};\n", decl(&m0, &elem, &format!("elem{i}"))));
            body.push_str(&format!("    elem{i} = {name}[2];\n"));
        }
    }
    let source =
        format!("{globals}shader Bare {{\n  output:\n{outputs}  void main() {{\n{body}  }}\n}};\n");
    let states = [full_state(1), full_state(2)];
    let runs = run_both(&source, "Bare", &[], &states);
    let m = compile_text(&source).unwrap();
    for (inst, state) in runs.iter().zip(&states) {
        for (i, (name, v)) in names.iter().enumerate() {
            let want = state.get(*v);
            let bare = inst.get(&m, &format!("bare{i}")).unwrap();
            assert_eq!(bare, want, "`{name}` read bare");
            assert_eq!(
                inst.get(&m, &format!("qual{i}")),
                Some(want),
                "state::{name}"
            );
            if v.is_array() {
                let Value::Array(items) = want else { panic!() };
                assert_eq!(
                    inst.get(&m, &format!("elem{i}")),
                    Some(&items[2]),
                    "{name}[2]"
                );
            } else {
                assert_eq!(
                    inst.get(&m, &format!("global{i}")),
                    Some(want),
                    "{name} in a function"
                );
            }
        }
    }
}

const SHADOWING: &str = r#"
const float3 position = float3(7, 8, 9);
float3 by_param(float3 normal) { return normal * 2.0; }
float3 global_direction() { return direction; }
shader Shadow {
  input:
    float3 origin = float3(1, 2, 3);
  output:
    float3 motion;
    float3 o_local;
    float3 o_state_normal;
    float3 o_param;
    float3 o_input;
    float3 o_global;
    float3 o_output;
    float o_member;
    float3 o_init;
    float3 o_direction;
    float3 o_state_position;
  member:
    float ray_length;
  void main() {
    {
      float3 normal = float3(0.5, 0.25, 0.125);
      o_local = normal;
      o_state_normal = state::normal;
    }
    o_param = by_param(float3(1, 1, 1));
    o_input = origin;
    o_global = position;
    o_state_position = state::position;
    motion = float3(4, 5, 6);
    o_output = motion;
    ray_length = 11.0;
    o_member = ray_length;
    // The new local is in scope after its declarator: the initialiser reads the state.
    float3 normal = normal * 3.0;
    o_init = normal;
    o_direction = global_direction();
  }
};
"#;

#[test]
fn declarations_shadow_state_names_and_state_prefix_still_reaches_the_state() {
    let states = [full_state(3), full_state(4)];
    let runs = run_both(SHADOWING, "Shadow", &[], &states);
    let m = compile_text(SHADOWING).unwrap();
    for (inst, state) in runs.iter().zip(&states) {
        let get = |n: &str| inst.get(&m, n).unwrap().clone();
        let f3 = |x: f32, y: f32, z: f32| Value::Floats(vec![x, y, z]);
        assert_eq!(
            get("o_local"),
            f3(0.5, 0.25, 0.125),
            "a local hides the state"
        );
        assert_eq!(&get("o_state_normal"), state.get(StateVar::Normal));
        assert_eq!(get("o_param"), f3(2.0, 2.0, 2.0), "a parameter");
        assert_eq!(get("o_input"), f3(1.0, 2.0, 3.0), "an input");
        assert_eq!(get("o_global"), f3(7.0, 8.0, 9.0), "a global const");
        assert_eq!(&get("o_state_position"), state.get(StateVar::Position));
        assert_eq!(get("o_output"), f3(4.0, 5.0, 6.0), "an output");
        assert_eq!(get("o_member"), Value::Float(11.0), "a member");
        let Value::Floats(n) = state.get(StateVar::Normal) else {
            panic!()
        };
        assert_eq!(
            get("o_init"),
            Value::Floats(n.iter().map(|x| x * 3.0).collect()),
            "the local's own initialiser reads the state"
        );
        assert_eq!(&get("o_direction"), state.get(StateVar::Direction));
    }
}

#[test]
fn ddx_and_ddy_of_bare_state_names_are_those_of_state_reads() {
    let source = r#"
shader D {
  input:
    float k = 2;
  output:
    float dx_bare; float dx_qual; float3 dy_bare; float3 dy_qual; float2 uv_bare; float2 uv_qual;
  void main() {
    dx_bare = ddx(position.x * k + ray_length);
    dx_qual = ddx(state::position.x * k + state::ray_length);
    dy_bare = ddy(normal - 2.0 * direction);
    dy_qual = ddy(state::normal - 2.0 * state::direction);
    uv_bare = ddx(texture_coordinate[1].xy);
    uv_qual = ddx(state::texture_coordinate[1].xy);
  }
};
"#;
    let states = [full_state(5), full_state(6)];
    let runs = run_both(source, "D", &[], &states);
    let m = compile_text(source).unwrap();
    for (inst, state) in runs.iter().zip(&states) {
        for (bare, qual) in [
            ("dx_bare", "dx_qual"),
            ("dy_bare", "dy_qual"),
            ("uv_bare", "uv_qual"),
        ] {
            assert_eq!(inst.get(&m, bare), inst.get(&m, qual), "{bare}");
        }
        let Value::Floats(dp) = state.dx(StateVar::Position) else {
            panic!()
        };
        let Value::Float(dl) = state.dx(StateVar::RayLength) else {
            panic!()
        };
        assert_eq!(
            inst.get(&m, "dx_bare"),
            Some(&Value::Float(dp[0] * 2.0 + dl)),
            "not zero: the derivative of the state"
        );
    }
}

/// The float32 roundings of the exact values (pi = 0x40490FDB, ...).
const CONSTANT_BITS: &[(&str, u32)] = &[
    ("PI", 0x4049_0FDB),
    ("TWO_PI", 0x40C9_0FDB),
    ("HALF_PI", 0x3FC9_0FDB),
    ("INV_PI", 0x3EA2_F983),
    ("PI_DIV_180", 0x3C8E_FA35),
    ("DIRAC_DELTA", 0xBF80_0000),
];

#[test]
fn built_in_constants_have_the_bits_of_their_float32_roundings() {
    let source: String = CONSTANT_BITS
        .iter()
        .map(|(n, _)| format!("float f_{n}() {{ return {n}; }}\n"))
        .collect();
    let m = compile_text(&source).unwrap_or_else(|d| panic!("{d}"));
    let interp = Interpreter::new(&m).unwrap();
    let unit = engine().compile_module(m.clone()).unwrap();
    for (name, bits) in CONSTANT_BITS {
        let f = format!("f_{name}");
        let a = interp.call_function(function_id(&m, &f), &[]).unwrap().0;
        let b = unit.call(&f, &[]).unwrap().0;
        assert_eq!(
            a,
            Value::Float(f32::from_bits(*bits)),
            "{name} (interpreter)"
        );
        assert_eq!(b, Value::Float(f32::from_bits(*bits)), "{name} (JIT)");
    }
    // Computed in f64 and rounded once.
    assert_eq!(
        (std::f64::consts::PI / 180.0) as f32,
        f32::from_bits(0x3C8E_FA35)
    );
    assert_eq!(
        std::f64::consts::FRAC_1_PI as f32,
        f32::from_bits(0x3EA2_F983)
    );
}

#[test]
fn declarations_shadow_built_in_constants() {
    let source = r#"
const float PI = 3.0;
float by_param(float TWO_PI) { return TWO_PI; }
shader C {
  input:
    float HALF_PI = 0.25;
  output:
    float o_global; float o_param; float o_input; float o_local; float o_builtin;
  void main() {
    o_global = PI;
    o_param = by_param(5.0);
    o_input = HALF_PI;
    float INV_PI = 9.0;
    o_local = INV_PI;
    o_builtin = PI_DIV_180 + DIRAC_DELTA;
  }
};
"#;
    let runs = run_both(source, "C", &[], &[State::default()]);
    let m = compile_text(source).unwrap();
    let get = |n: &str| runs[0].get(&m, n).unwrap().clone();
    assert_eq!(get("o_global"), Value::Float(3.0));
    assert_eq!(get("o_param"), Value::Float(5.0));
    assert_eq!(get("o_input"), Value::Float(0.25));
    assert_eq!(get("o_local"), Value::Float(9.0));
    assert_eq!(
        get("o_builtin"),
        Value::Float(f32::from_bits(0x3C8E_FA35) + -1.0)
    );
}

#[test]
fn writes_to_bare_state_names_and_constants_are_refused() {
    for (stmt, message) in [
        (
            "normal = float3(0);",
            "cannot modify state variable `normal` with `=`",
        ),
        (
            "normal.x = 1.0;",
            "cannot modify state variable `normal` with `=`",
        ),
        (
            "ray_length += 1.0;",
            "cannot modify state variable `ray_length` with `+=`",
        ),
        (
            "animation_frame++;",
            "cannot modify state variable `animation_frame` with `++`",
        ),
        (
            "texture_coordinate[0] = float4(0);",
            "cannot modify state variable `texture_coordinate` with `=`",
        ),
        ("PI = 3.0;", "cannot modify constant `PI` with `=`"),
    ] {
        let source = format!("shader W {{ output: float o; void main() {{ {stmt} o = 1.0; }} }};");
        let err = compile_text(&source).expect_err(stmt);
        assert!(err.contains(message), "{stmt}: {err}");
        if !stmt.starts_with("PI") {
            assert!(
                err.contains("copy it into a local to change it"),
                "{stmt}: {err}"
            );
        }
    }
    // A local of that name is an ordinary variable.
    assert!(
        compile_text("float f() { float3 normal = normal; normal.x = 1.0; return normal.x; }")
            .is_ok()
    );
}

#[test]
fn unknown_names_suggest_a_near_state_name_or_constant() {
    for (expr, hint) in [
        ("nromal", "normal"),
        ("ray_lenght", "ray_length"),
        ("TWO_PII", "TWO_PI"),
    ] {
        let err =
            compile_text(&format!("float3 f() {{ return float3({expr}); }}")).expect_err(expr);
        assert!(
            err.contains(&format!("did you mean `{hint}`?")),
            "{expr}: {err}"
        );
    }
}

const PER_POINT: &str = r#"
float twice_ray() { return 2.0 * ray_length; }
shader P {
  input:
    int space = 1;
    float2 uv = texture_coordinate[space].xy;
    float3 n = normal;
    float k = 2 * uv.x;
    float c = 3;
    float d = c * 2;
    float e = twice_ray();
    float g = k + d;
  output:
    float2 o_uv; float3 o_n; float o_k; float o_d; float o_e; float o_g;
  float3 scaled() { return n * k; }
  void main() {
    o_uv = uv; o_n = n; o_k = k; o_d = d; o_e = e; o_g = g;
  }
};
"#;

fn floats(v: &Value) -> Vec<f32> {
    match v {
        Value::Float(x) => vec![*x],
        Value::Floats(x) => x.clone(),
        other => panic!("not floats: {other:?}"),
    }
}

/// Calls `scaled()` on both instances and checks they agree with `n * k` of the interpreter's.
fn call_scaled(
    m: &Module,
) -> impl FnMut(&mut metasl::interp::Instance, &mut metasl::Instance, &State) + '_ {
    move |a, b, s| {
        let interp = Interpreter::new(m).unwrap();
        let (ra, _) = interp
            .call_method_with_args(a, Method::Name("scaled"), &[], s)
            .unwrap();
        let (rb, _) = b
            .call_method("scaled", &[], &StateBlock::from_state(s))
            .unwrap();
        assert!(values_match(&ra, &rb, None), "scaled(): {ra:?} vs {rb:?}");
        let n = floats(a.get(m, "n").unwrap());
        let k = floats(a.get(m, "k").unwrap())[0];
        assert_eq!(floats(&ra), n.iter().map(|x| x * k).collect::<Vec<_>>());
    }
}

#[test]
fn input_defaults_over_state_are_evaluated_per_point_while_unbound() {
    let m = compile_text(PER_POINT).unwrap_or_else(|d| panic!("{d}"));
    let states = [full_state(7), full_state(8)];
    let runs = run_module(&m, "P", &[], &states, call_scaled(&m));
    let mut seen = Vec::new();
    for (inst, state) in runs.iter().zip(&states) {
        let Value::Array(tc) = state.get(StateVar::TextureCoordinate) else {
            panic!()
        };
        let uv = floats(&tc[1])[..2].to_vec();
        assert_eq!(
            floats(inst.get(&m, "o_uv").unwrap()),
            uv,
            "element `space` of the state"
        );
        assert_eq!(inst.get(&m, "o_n"), Some(state.get(StateVar::Normal)));
        assert_eq!(
            floats(inst.get(&m, "o_k").unwrap()),
            vec![2.0 * uv[0]],
            "a chain"
        );
        assert_eq!(inst.get(&m, "o_d"), Some(&Value::Float(6.0)), "run once");
        let Value::Float(rl) = state.get(StateVar::RayLength) else {
            panic!()
        };
        assert_eq!(
            inst.get(&m, "o_e"),
            Some(&Value::Float(2.0 * rl)),
            "through a function"
        );
        assert_eq!(inst.get(&m, "o_g"), Some(&Value::Float(2.0 * uv[0] + 6.0)));
        seen.push(floats(inst.get(&m, "o_uv").unwrap()));
    }
    assert_ne!(seen[0], seen[1], "two states give two results");
}

#[test]
fn bound_inputs_override_per_point_defaults() {
    let m = compile_text(PER_POINT).unwrap_or_else(|d| panic!("{d}"));
    let states = [full_state(9), full_state(10)];
    let inputs = [
        ("uv", Value::Floats(vec![0.25, 0.75])),
        ("c", Value::Float(10.0)),
    ];
    let runs = run_module(&m, "P", &inputs, &states, call_scaled(&m));
    for (inst, state) in runs.iter().zip(&states) {
        assert_eq!(floats(inst.get(&m, "o_uv").unwrap()), vec![0.25, 0.75]);
        // `k` reads only the bound `uv` now: one value for every point.
        assert_eq!(inst.get(&m, "o_k"), Some(&Value::Float(0.5)));
        assert_eq!(inst.get(&m, "o_d"), Some(&Value::Float(20.0)));
        assert_eq!(inst.get(&m, "o_g"), Some(&Value::Float(20.5)));
        // `n` is still unbound and follows the state.
        assert_eq!(inst.get(&m, "o_n"), Some(state.get(StateVar::Normal)));
    }
    // A bound `space` selects another element for the per-point `uv`.
    let runs = run_module(&m, "P", &[("space", Value::Int(3))], &states, |_, _, _| {});
    let Value::Array(tc) = states[0].get(StateVar::TextureCoordinate) else {
        panic!()
    };
    assert_eq!(
        floats(runs[0].get(&m, "o_uv").unwrap()),
        floats(&tc[3])[..2].to_vec()
    );
}

#[test]
fn per_point_defaults_are_not_folded_by_specialisation() {
    let m = compile_text(PER_POINT).unwrap_or_else(|d| panic!("{d}"));
    let unit = Engine::new(EngineConfig {
        specialize: true,
        ..EngineConfig::default()
    })
    .unwrap()
    .compile_module(m.clone())
    .unwrap();
    let mut inst = unit.instantiate("P", &[]).unwrap();
    assert!(inst.is_specialized());
    let mut got = Vec::new();
    for seed in [11, 12] {
        let s = full_state(seed);
        inst.shade(&StateBlock::from_state(&s)).unwrap();
        assert_eq!(inst.get("o_n").as_ref(), Some(s.get(StateVar::Normal)));
        got.push(inst.get("o_uv"));
    }
    assert_ne!(got[0], got[1]);
}

#[test]
fn defaults_reading_later_inputs_themselves_or_outputs_are_errors() {
    for (source, message) in [
        (
            "shader E { input: float a = b; float b = 1; output: float o; void main() { o = a; } };",
            "the default of input `a` reads input `b`, which is declared after it",
        ),
        (
            "shader E { input: float a = a + 1; output: float o; void main() { o = a; } };",
            "the default of input `a` reads `a` itself",
        ),
        (
            "shader E { input: float3 normal = normal; output: float3 o; void main() { o = normal; } };",
            "the default of input `normal` reads `normal` itself",
        ),
        (
            "shader E { input: float a = o; output: float o; void main() { o = a; } };",
            "the default of input `a` reads output `o`",
        ),
        (
            "shader E { input: float a = 1; output: float o; member: float m = a; void main() { o = m; } };",
            "the default of member `m` reads shader variable `a`",
        ),
        (
            "shader E { input: float a = f(); output: float o; float f() { return 1.0; } void main() { o = a; } };",
            "a default cannot call method `f`",
        ),
    ] {
        let err = compile_text(source).expect_err(source);
        assert!(err.contains(message), "{source}: {err}");
    }
    let err = compile_text(
        "shader E { input: float3 n = normal; float3 normal = float3(1); output: float3 o; void main() { o = n; } };",
    )
    .unwrap_err();
    assert!(
        err.contains("write `state::normal` to read the state"),
        "{err}"
    );
}

#[test]
fn defaults_over_state_following_inputs_are_per_point_after_the_follow() {
    let source = r#"
shader Q {
  input:
    float3 n = float3(5) { default_to_state("normal"); };
    float3 twice = n * 2.0;
    float3 both = float3(7) * ray_length { default_to_state("direction"); };
  output:
    float3 o_twice; float3 o_both;
  void main() { o_twice = twice; o_both = both; }
};
"#;
    let m = compile_text(source).unwrap_or_else(|d| panic!("{d}"));
    let states = [full_state(13), full_state(14)];
    let runs = run_module(&m, "Q", &[], &states, |_, _, _| {});
    for (inst, state) in runs.iter().zip(&states) {
        let n = floats(state.get(StateVar::Normal));
        assert_eq!(
            floats(inst.get(&m, "o_twice").unwrap()),
            n.iter().map(|x| x * 2.0).collect::<Vec<_>>(),
            "the default reads the followed value of this call"
        );
        // The default runs first, then the follow overwrites its lanes.
        assert_eq!(inst.get(&m, "o_both"), Some(state.get(StateVar::Direction)));
    }
    // Bound, `n` is constant and so is `twice`.
    let runs = run_module(
        &m,
        "Q",
        &[("n", Value::Floats(vec![1.0, 2.0, 3.0]))],
        &states,
        |_, _, _| {},
    );
    assert_eq!(
        floats(runs[1].get(&m, "o_twice").unwrap()),
        vec![2.0, 4.0, 6.0]
    );
}

#[test]
fn per_point_defaults_spend_the_same_units_in_both_engines() {
    // `loop_sum` spends one unit on entry and one per back edge; the default `s` is an initialiser
    // (no check point of its own), `t` reads an input so is a method (one check point).
    let source = r#"
float loop_sum(float x) { float a = 0; for (int i = 0; i < 5; i++) { a += x; } return a; }
shader B {
  input:
    float s = loop_sum(ray_length);
    float t = loop_sum(s);
  output:
    float o;
  void main() { o = s + t; }
};
"#;
    let m = compile_text(source).unwrap_or_else(|d| panic!("{d}"));
    let unit = crate::support::checked_engine()
        .compile_module(m.clone())
        .unwrap();
    let sid = m.find_shader("B").unwrap();
    let state = full_state(15);
    let mut outcomes = Vec::new();
    for budget in 0..12u64 {
        let interp = Interpreter::with_options(
            &m,
            metasl::interp::Options {
                budget: Some(budget),
                interrupt: None,
            },
            Default::default(),
        )
        .unwrap();
        // Each default (at instantiation and per point) and each call get the whole budget.
        let a = interp.instantiate(sid, &[]).map(|mut inst| {
            let r = interp.call_method(&mut inst, Method::Name("main"), &state);
            (r.is_ok(), inst.get(&m, "o").cloned())
        });
        let b = unit
            .with_budget(budget)
            .unwrap()
            .instantiate("B", &[])
            .map(|mut inst| {
                let r = inst.shade(&StateBlock::from_state(&state));
                (r.is_ok(), inst.get("o"))
            });
        let (a, b) = (a.map_err(|_| ()), b.map_err(|_| ()));
        assert_eq!(a, b, "budget {budget}");
        outcomes.push(a);
    }
    // Some budgets fail, the larger ones complete.
    assert!(outcomes.iter().any(|o| !matches!(o, Ok((true, _)))));
    assert!(matches!(outcomes.last(), Some(Ok((true, _)))));
}
