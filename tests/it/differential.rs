//! Differential testing of the two engines: the reference interpreter (`metasl-interp`) and the
//! Cranelift JIT (`metasl-jit`) must compute the same results for the same validated module.
//!
//! [`random_programs_agree`] is a proptest property: it generates random well-typed MetaSL programs as
//! source text (a main function `f` plus up to two helper functions with `in`/`out`/`inout`
//! parameters), compiles each once with the front end, runs `f` and every helper on several argument
//! tuples in both engines and compares results and `out`/`inout` values.
//!
//! The generator is `program_gen` (what it covers and how it bounds ulps is documented there).
//!
//! Comparison: every lane must be bit-identical (NaN matches NaN whatever its payload; `-0` does not
//! match `+0`), except for values that depend on a transcendental. The interpreter computes those in
//! f64 with `libm` (within 0.5 ulp plus a vanishing term), the JIT's precise mode calls the C library's
//! `sinf`/`expf`/... (within 1 ulp), so one transcendental result may differ by [`TRANSCENDENTAL_ULP`]
//! = 2 ulp between the engines. The generator tracks an ulp bound through the tree: transcendental
//! results only flow into operations that keep relative error small (negation, `abs`, `*`, `/`,
//! `min`, `max`, `clamp`/`saturate` of the first argument, `sqrt`, `length`, swizzles, constructors,
//! the branches of `?:`, assignments), never into discontinuous ones (comparisons, conversions,
//! `floor`, `fmod`, ... and the arguments of other transcendentals) nor into `+`/`-` (cancellation).
//! `*` and `/` add their operands' bounds plus 1 ulp, `sqrt` halves the bound plus 1, `length` adds
//! 3. An approximate local written inside a loop must be declared inside that loop, so the bound found
//! in program order is the bound of every iteration. Approximate lanes then match within their bound
//! (in representable floats, so `MAX` and `inf` are 1 apart) or within 2^-126 absolutely (subnormal
//! results, whose relative precision is low).
//!
//! The choice sequence the generator consumes is the proptest input, so shrinking (fewer choices,
//! smaller numbers) shrinks the program: choice 0 is always the simplest alternative.
//!
//! Budgets: each program is also compiled with budget and interrupt checks (inlined and called out of
//! line), and every call is run at the edge of its budget (`support::compare_budgets`): the interpreter
//! finds the fewest units the call completes with, the JIT must complete with exactly those and give
//! the same results, and one unit short, and at half of them, both engines must fail with the same
//! budget error. The generator's loops with argument-dependent bounds make the need differ between
//! argument tuples.
//!
//! The hand-written shader tests at the end instantiate shaders (inputs bound and defaulted), call
//! `main` and other methods in both engines and compare every output and member by name.

use crate::program_gen::*;
use crate::support::{
    Args, calling_engine, check_program, compile_text, engine, float_lanes_match, values_match,
};
use metasl::interp::{Interpreter, Method, State, Value};
use metasl::ir::{Module, StateVar};
use metasl::{Engine, EngineConfig, StateBlock};
use proptest::prelude::*;
use proptest::test_runner::{Config as ProptestConfig, RngSeed};
use std::sync::OnceLock;

// ---------------------------------------------------------------------------------------------
// Argument strategies (the argument tuple and the comparison are in `support`)
// ---------------------------------------------------------------------------------------------

const SPECIAL_F: &[f32] = &[
    0.0,
    -0.0,
    1.0,
    -1.0,
    0.5,
    2.0,
    3.0,
    -2.5,
    100.0,
    f32::NAN,
    f32::INFINITY,
    f32::NEG_INFINITY,
    f32::MAX,
    f32::MIN,
    f32::MIN_POSITIVE,
    1.0e-45,
    2147483648.0,
    -2147483648.0,
    16777216.0,
    std::f32::consts::PI,
];

const SPECIAL_I: &[i32] = &[0, 1, -1, 2, 3, -3, 4, 5, 31, 32, i32::MAX, i32::MIN, 65536];

fn f32_arg() -> impl Strategy<Value = f32> {
    prop_oneof![
        3 => proptest::sample::select(SPECIAL_F),
        3 => -10.0f32..10.0,
        1 => any::<f32>(),
    ]
}

fn i32_arg() -> impl Strategy<Value = i32> {
    prop_oneof![
        3 => proptest::sample::select(SPECIAL_I),
        3 => -6i32..6,
        1 => any::<i32>(),
    ]
}

fn args_strategy() -> impl Strategy<Value = Args> {
    (
        [f32_arg(), f32_arg()],
        [i32_arg(), i32_arg()],
        any::<bool>(),
        [f32_arg(), f32_arg(), f32_arg()],
        [f32_arg(), f32_arg(), f32_arg(), f32_arg()],
        [i32_arg(), i32_arg(), i32_arg()],
        f32_arg(),
    )
        .prop_map(|(f, i, p, u, w, k, q)| Args {
            f,
            i,
            p,
            u,
            w,
            k,
            q,
        })
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 128,
        rng_seed: RngSeed::Fixed(0x6d65_7461_736c),
        max_shrink_iters: 2000,
        ..ProptestConfig::default()
    })]

    /// Random programs give the same results in the interpreter and the JIT.
    #[test]
    fn random_programs_agree(
        choices in proptest::collection::vec(0u32..1 << 16, 0..600),
        tuples in proptest::collection::vec(args_strategy(), 4),
    ) {
        let program = Gen::new(choices).program();
        if let Err(e) = check_program(&program, &tuples) {
            return Err(TestCaseError::fail(e));
        }
    }
}

/// The generator's output compiles for a spread of fixed choice sequences (so a front-end change that
/// rejects generated programs is noticed here, not as a mismatch), and it does produce the constructs
/// the property is meant to cover.
#[test]
fn generator_produces_valid_programs_with_every_construct() {
    let mut seen = String::new();
    let mut ir_seen = String::new();
    let mut state = 0x2545_f491_4f6c_dd1du64;
    for case in 0..48u32 {
        let choices: Vec<u32> = (0..600)
            .map(|_| {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                (state >> 40) as u32
            })
            .collect();
        let p = Gen::new(choices).program();
        match compile_text(&p.text) {
            Err(d) => panic!("case {case} does not compile:\n{}\n{d}", p.text),
            Ok(m) => ir_seen.push_str(&metasl::ir::dump(&m)),
        }
        seen.push_str(&p.text);
    }
    for needle in [
        "for (",
        "min(i, 7)",
        "(j & 7)",
        "while (",
        "do {",
        "switch (",
        "case ",
        "default:",
        "break;",
        "continue;",
        "inout ",
        "out ",
        "return ",
        "sin(",
        "pow(",
        "% ",
        "<< ",
        "? ",
        "&&",
        "int(",
        "float(",
        "normalize(",
        "smoothstep(",
        "[",
        "(0.0 / 0.0)",
        "-2147483648",
        "else",
        "state::",
        "Color3(",
        "Color(",
    ] {
        assert!(
            seen.contains(needle),
            "no generated program contains `{needle}`"
        );
    }
    // State variables read by their bare names (dialect section 11), not only as `state::NAME`.
    let bare_state = [
        "ray_length",
        "dot_nd",
        "raster",
        "direction",
        "origin",
        "near_clip",
    ]
    .iter()
    .any(|n| seen.matches(n).count() > seen.matches(&format!("state::{n}")).count());
    assert!(
        bare_state,
        "no generated program reads a state variable by its bare name"
    );
    // The component-wise `?:` of dialect section 11 (its IR node).
    assert!(
        ir_seen.contains("select_lanes("),
        "no generated program has a component-wise `?:`"
    );
    // The empty choice sequence gives the simplest program, which must compile too.
    let p = Gen::new(Vec::new()).program();
    compile_text(&p.text).unwrap();
}

/// The comparison itself: bit-exact unless a bound is given, NaN matches NaN.
#[test]
fn comparison_rules() {
    assert!(float_lanes_match(f32::NAN, -f32::NAN, None));
    assert!(!float_lanes_match(0.0, -0.0, None));
    assert!(!float_lanes_match(
        1.0,
        f32::from_bits(1.0f32.to_bits() + 1),
        None
    ));
    assert!(float_lanes_match(
        1.0,
        f32::from_bits(1.0f32.to_bits() + 2),
        Some(2)
    ));
    assert!(!float_lanes_match(
        1.0,
        f32::from_bits(1.0f32.to_bits() + 3),
        Some(2)
    ));
    assert!(float_lanes_match(f32::MAX, f32::INFINITY, Some(1)));
    assert!(!float_lanes_match(1.0, f32::NAN, Some(100)));
    assert!(!values_match(&Value::Int(1), &Value::Int(2), Some(100)));
    assert_eq!(mul_bound(Some(2), None), Some(3));
    assert_eq!(join(None, None), None);
}

// ---------------------------------------------------------------------------------------------
// Hand-written shader programs
// ---------------------------------------------------------------------------------------------

const SHADERS: &str = r#"
struct Light { float3 dir; Color color; };

float3 shift(float3 p, float k) { return p * k + float3(0.25, -0.5, 1.0); }

shader Layered {
  input:
    Color base = Color(0.8, 0.4, 0.2, 1.0) { display_name("Base"); };
    float gain = 2.0 { soft_range(float(0), float(100)); };
    int octaves = 3;
    float3 light_dir = float3(0.0, 0.6, 0.8);
    bool flip = false;
  output:
    Color result;
    float weight;
    int steps;
  float acc;
  float3 last;

  float octave(float3 p, int o) {
      float s = 0.0;
      for (int t = 0; t <= o; t++) {
          s += frac(dot(p, float3(1.5, 2.25, 3.125)) * (t + 1)) / (t + 1);
      }
      return s;
  }

  void main() {
      float3 n = normalize(state::normal);
      if (flip) n = -n;
      float ndl = max(dot(n, normalize(light_dir)), 0.0);
      float s = 0.0;
      int c = 0;
      for (int o = 0; o < 8; o++) {
          if (o >= octaves) break;
          s += octave(shift(state::position, gain), o);
          c++;
      }
      acc += s;
      last = state::position;
      weight = s * ndl + acc;
      steps = c * 10 + octaves;
      result = base * Color(ndl, ndl, ndl, 1.0) * gain;
      result.a = 1.0;
  }
};

shader Members {
  input:
    float3 tint = float3(1.0, 0.5, 0.25);
    int mode = 1;
  output:
    float3 out_color;
    int calls;
    float hist[4];
  int counter;
  float arr[4];

  float3 pick(int m, float3 c) {
      switch (m) {
        case 0: return c.zyx;
        case 1: c = c * 2.0;
        case 2: return c + float3(1.0);
        default: break;
      }
      return float3(-1.0);
  }

  void record(float v) {
      arr[counter % 4] = v;
      counter++;
  }

  void main() {
      record(float(counter) * 0.5 + state::position.x);
      out_color = pick(mode, tint) * arr[(counter + 3) % 4];
      calls = counter;
      for (int t = 0; t < 4; t++) hist[t] = arr[t];
  }

  float scaled(float x, out float y) {
      y = x * float(counter);
      return x + tint.y;
  }
};

shader Transcendental {
  input:
    float freq = 3.0;
    float2 uv = float2(0.25, 0.75);
  output:
    float wave;
    float3 env;
  void main() {
      float2 t = uv + state::position.xy;
      wave = sin(t.x * freq) * cos(t.y * freq);
      env = float3(exp(-t.x), log(1.0 + t.y * t.y), pow(abs(t.x) + 0.5, freq)) * atan2(t.y, t.x);
  }
};

shader StateReader {
  output:
    float4 tc;
    float3 pos;
    float nd;
    int res;
    bool back;
  void main() {
      tc = state::texture_coordinate[0] + state::texture_coordinate[1] * 10.0;
      pos = state::position * 2.0 - state::origin + state::direction;
      nd = state::dot_nd * state::ray_length;
      res = state::image_x_resolution * 1000 + state::image_y_resolution;
      back = state::backside;
  }
};
"#;

/// Ulp bound for a named shader variable (outputs computed with transcendentals).
fn shader_var_bound(name: &str) -> Option<u32> {
    match name {
        // sin * cos and products of exp/log/pow with atan2: 2 + 2 + 1 ulp, and one more multiply.
        "wave" | "env" => Some(3 * TRANSCENDENTAL_ULP + 2),
        _ => None,
    }
}

/// An engine that compiles each instance's `main` with its inputs folded in (`EngineConfig::specialize`).
fn specializing_engine() -> &'static Engine {
    static ENGINE: OnceLock<Engine> = OnceLock::new();
    ENGINE.get_or_init(|| {
        Engine::new(EngineConfig {
            specialize: true,
            ..EngineConfig::default()
        })
        .expect("host JIT engine")
    })
}

/// Instantiates `shader` in both engines, calls `main` `calls` times and compares every variable
/// after each call; then the same with the JIT instance specialised to its inputs, and with every
/// call of a global function made out of line.
fn compare_shader(
    m: &Module,
    unit: &metasl::Unit,
    shader: &str,
    inputs: &[(&str, Value)],
    state: &State,
    calls: usize,
) {
    let specializing = specializing_engine().compile_module(m.clone()).unwrap();
    let calling = calling_engine().compile_module(m.clone()).unwrap();
    for unit in [unit, &specializing, &calling] {
        compare_shader_with(m, unit, shader, inputs, state, calls);
    }
}

/// [`compare_shader`] for one unit.
fn compare_shader_with(
    m: &Module,
    unit: &metasl::Unit,
    shader: &str,
    inputs: &[(&str, Value)],
    state: &State,
    calls: usize,
) {
    let interp = Interpreter::new(m).unwrap();
    let sid = m.find_shader(shader).unwrap();
    let mut a = interp.instantiate(sid, inputs).unwrap();
    let mut b = unit.instantiate(shader, inputs).unwrap();
    let specialized = unit.engine_config().specialize;
    assert_eq!(b.is_specialized(), specialized);
    let block = StateBlock::from_state(state);
    let names: Vec<String> = m.shaders[sid.index()]
        .vars
        .iter()
        .map(|v| v.name.clone())
        .collect();
    for call in 0..=calls {
        for name in &names {
            let want = a.get(m, name).unwrap();
            let got = b.get(name).unwrap();
            assert!(
                values_match(want, &got, shader_var_bound(name)),
                "{shader}.{name} after {call} calls: interpreter {want:?}, JIT {got:?} \
                 (specialized: {specialized})"
            );
        }
        if call < calls {
            interp
                .call_method(&mut a, Method::Name("main"), state)
                .unwrap();
            b.shade(&block).unwrap();
        }
    }
}

fn shader_module() -> (Module, metasl::Unit) {
    let m = compile_text(SHADERS).unwrap_or_else(|d| panic!("{d}"));
    let unit = engine().compile_module(m.clone()).unwrap();
    (m, unit)
}

fn moved_state() -> State {
    let mut s = State::default();
    s.set(StateVar::Position, Value::Floats(vec![0.3, -1.7, 2.5]));
    s.set(StateVar::Normal, Value::Floats(vec![0.0, 0.6, 0.8]));
    s
}

#[test]
fn shader_defaults_and_overrides_agree() {
    let (m, unit) = shader_module();
    compare_shader(&m, &unit, "Layered", &[], &State::default(), 2);
    compare_shader(
        &m,
        &unit,
        "Layered",
        &[
            ("gain", Value::Float(-3.5)),
            ("octaves", Value::Int(7)),
            ("flip", Value::Bool(true)),
            ("base", Value::Floats(vec![0.1, 0.2, 0.3, 0.4])),
        ],
        &moved_state(),
        3,
    );
    compare_shader(
        &m,
        &unit,
        "Layered",
        &[
            ("octaves", Value::Int(i32::MIN)),
            ("gain", Value::Float(f32::NAN)),
        ],
        &moved_state(),
        1,
    );
}

#[test]
fn shader_members_persist_across_calls_in_both_engines() {
    let (m, unit) = shader_module();
    for mode in [0, 1, 2, 3, -7] {
        compare_shader(
            &m,
            &unit,
            "Members",
            &[("mode", Value::Int(mode))],
            &moved_state(),
            6,
        );
    }
}

#[test]
fn shader_method_with_arguments_agrees() {
    let (m, unit) = shader_module();
    let interp = Interpreter::new(&m).unwrap();
    let sid = m.find_shader("Members").unwrap();
    let mut a = interp.instantiate(sid, &[]).unwrap();
    let mut b = unit.instantiate("Members", &[]).unwrap();
    let state = State::default();
    let block = StateBlock::new();
    for x in [1.5f32, -0.0, f32::INFINITY] {
        interp
            .call_method(&mut a, Method::Name("main"), &state)
            .unwrap();
        b.shade(&block).unwrap();
        let args = [Value::Float(x), Value::Float(0.0)];
        let want = interp
            .call_method_with_args(&mut a, Method::Name("scaled"), &args, &state)
            .unwrap();
        let got = b.call_method("scaled", &args, &block).unwrap();
        assert!(
            values_match(&want.0, &got.0, None) && want.1.len() == got.1.len(),
            "scaled({x}): {want:?} vs {got:?}"
        );
        for (w, g) in want.1.iter().zip(&got.1) {
            assert!(values_match(w, g, None), "scaled({x}) out: {w:?} vs {g:?}");
        }
    }
}

#[test]
fn shader_transcendentals_and_state_agree() {
    let (m, unit) = shader_module();
    compare_shader(&m, &unit, "Transcendental", &[], &State::default(), 1);
    compare_shader(
        &m,
        &unit,
        "Transcendental",
        &[
            ("freq", Value::Float(17.25)),
            ("uv", Value::Floats(vec![-2.0, 0.125])),
        ],
        &moved_state(),
        1,
    );
    let mut s = moved_state();
    s.set(
        StateVar::TextureCoordinate,
        Value::Array(vec![
            Value::Floats(vec![0.5, 0.25, 0.0, 1.0]),
            Value::Floats(vec![1.0, 2.0, 3.0, 4.0]),
            Value::Floats(vec![9.0; 4]),
            Value::Floats(vec![-9.0; 4]),
        ]),
    );
    s.set(StateVar::DotNd, Value::Float(-0.25));
    s.set(StateVar::RayLength, Value::Float(12.5));
    s.set(StateVar::ImageXResolution, Value::Int(1920));
    s.set(StateVar::Backside, Value::Bool(true));
    compare_shader(&m, &unit, "StateReader", &[], &State::default(), 1);
    compare_shader(&m, &unit, "StateReader", &[], &s, 1);
}
