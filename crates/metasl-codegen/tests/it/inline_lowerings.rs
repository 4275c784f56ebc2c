//! Lowerings that replace a library call or an instruction by a cheaper exact sequence must give the
//! same bits as what they replace, on every input:
//! - `fmod(x, ±2^k)` (k >= 0) inline against C `fmodf`;
//! - `x / 2^k` as a multiplication by the reciprocal against IEEE division;
//! - `bsdf_component_sum` and `bsdf_choose_component` on sized arrays, unrolled inline, against the
//!   runtime's implementation (what the engines call for unsized arrays) and the interpreter;
//! - `int(x ± 0.0)` converted as `int(x)`, against Rust's saturating `as` on the sum;
//! - `int` literals converted to float at compile time (`float3(1, 0, 0)`), against `as f32`;
//! - libm calls with constant arguments folded at compile time, against the C function;
//! - literal indices (`v[2]`, `a[1]`, `m[2]`, `state::texture_coordinate[3]`), read at a fixed place
//!   without a bounds test, against the interpreter (Cranelift folds the general path to the same
//!   code, so only the results and the compile time tell them apart).

use metasl_interp::{Interpreter, State, Value};
use metasl_jit::{Engine, EngineConfig, Unit};
use proptest::prelude::*;
use std::sync::OnceLock;

const SOURCE: &str = r#"
float fmod_1(float x) { return fmod(x, 1.0); }
float fmod_2(float x) { return fmod(x, 2.0); }
float fmod_m4(float x) { return fmod(x, -4.0); }
float fmod_big(float x) { return fmod(x, 1099511627776.0); }
float fmod_top(float x) { return fmod(x, 170141183460469231731687303715884105728.0); }
float fmod_half(float x) { return fmod(x, 0.5); }
float fmod_three(float x) { return fmod(x, 3.0); }
float rem_2(float x) { return x % 2.0; }
float div_8(float x) { return x / 8.0; }
float div_eighth(float x) { return x / 0.125; }
float div_m2(float x) { return x / -2.0; }
float div_tiny(float x) { return x / 5.877471754111438e-39; }
float div_three(float x) { return x / 3.0; }
int int_plus_zero(float x) { return int(x + 0.0); }
int int_zero_plus(float x) { return int(0.0 + x); }
int int_plus_negative_zero(float x) { return int(x + -0.0); }
int int_minus_zero(float x) { return int(x - 0.0); }
int int_minus_negative_zero(float x) { return int(x - -0.0); }
int int_plus_one(float x) { return int(x + 1.0); }
float3 ints_to_float(float x) { return float3(16777217, -2147483647, 0) * x; }
float folded_calls(float x) { return x * pow(2.0, 0.5) + sin(1.0) - log(5.0) * atan2(1.0, -3.0); }
/* Lattice corners: `int(i.y)` is converted once for all four corners that share it. */
int corners(float3 p) {
    float3 i = floor(p);
    int3 a = int3(i);
    int3 b = int3(i + float3(1, 0, 0));
    int3 c = int3(i + float3(0, 1, 0));
    int3 d = int3(i + float3(1, 1, 0));
    return a.x + a.y * 3 + b.y * 5 + c.x * 7 + d.z * 11 + a.z * 13 + b.z * 17 + c.z * 19
        + b.x * 23 + d.y * 29;
}

Bsdf_components flags(int bits) {
    Bsdf_components c = bsdf::no_components;
    if ((bits & 1) != 0) c = c | bsdf::diffuse_reflection;
    if ((bits & 2) != 0) c = c | bsdf::glossy_reflection;
    if ((bits & 4) != 0) c = c | bsdf::specular_reflection;
    if ((bits & 8) != 0) c = c | bsdf::diffuse_transmission;
    if ((bits & 16) != 0) c = c | bsdf::glossy_transmission;
    if ((bits & 32) != 0) c = c | bsdf::specular_transmission;
    return c;
}

void lobes(float4 p, int4 t, out float pmf[4], out Bsdf_components types[4]) {
    pmf[0] = p.x; pmf[1] = p.y; pmf[2] = p.z; pmf[3] = p.w;
    types[0] = flags(t.x); types[1] = flags(t.y); types[2] = flags(t.z); types[3] = flags(t.w);
}

float sum_inline(float4 p, int4 t, int allowed) {
    float pmf[4];
    Bsdf_components types[4];
    lobes(p, t, pmf, types);
    return bsdf_component_sum(pmf, types, flags(allowed));
}
float sum_called(float pmf[], Bsdf_components types[], Bsdf_components allowed) {
    return bsdf_component_sum(pmf, types, allowed);
}
float sum_runtime(float4 p, int4 t, int allowed) {
    float pmf[4];
    Bsdf_components types[4];
    lobes(p, t, pmf, types);
    return sum_called(pmf, types, flags(allowed));
}
float3 choose_inline(float4 p, int4 t, int allowed, float select) {
    float pmf[4];
    Bsdf_components types[4];
    lobes(p, t, pmf, types);
    float s = select;
    float norm = 7.0;
    int k = bsdf_choose_component(pmf, types, s, flags(allowed), norm);
    return float3(float(k), s, norm);
}
int choose_called(float pmf[], Bsdf_components types[], Bsdf_components allowed,
                  inout float s, out float norm) {
    return bsdf_choose_component(pmf, types, s, allowed, norm);
}
float3 choose_runtime(float4 p, int4 t, int allowed, float select) {
    float pmf[4];
    Bsdf_components types[4];
    lobes(p, t, pmf, types);
    float s = select;
    float norm = 7.0;
    int k = choose_called(pmf, types, flags(allowed), s, norm);
    return float3(float(k), s, norm);
}
"#;

const LITERAL_INDICES: &str = r#"
float4 literal_indices(float4 v, float3x4 m, int i) {
    float a[3] = { v[3], v[1] * 2.0, v[0] - 1.0 };
    int n[2] = { i, i * 3 };
    float4 row = m[2];
    return float4(a[1] + v[2], float(n[1]) + a[0], row.w + m[1][3], a[2] + v[i & 3]);
}

shader Tex {
  output:
    float4 uv0;
    float2 uv3;
  void main() {
      uv0 = state::texture_coordinate[0];
      uv3 = state::texture_coordinate[3].yw;
  }
};
"#;

#[test]
fn literal_indices_match_the_interpreter() {
    let unit = Engine::new(EngineConfig::default())
        .unwrap()
        .compile(LITERAL_INDICES, "indices.msl")
        .unwrap_or_else(|e| panic!("{e}"));
    // `state::texture_coordinate[k]` for a literal `k`: the right space's lanes.
    let mut tex = unit.instantiate("Tex", &[]).unwrap();
    let mut st = metasl_jit::StateBlock::new();
    for space in 0..4 {
        let k = space as f32;
        st.set_texture_coordinate(space, [k + 0.5, k - 0.25, -k, k * 10.0]);
    }
    tex.shade(&st).unwrap();
    assert_eq!(
        tex.get("uv0"),
        Some(Value::Floats(vec![0.5, -0.25, -0.0, 0.0]))
    );
    assert_eq!(tex.get("uv3"), Some(Value::Floats(vec![2.75, 30.0])));
    let m = unit.module().clone();
    let interp = Interpreter::new(&m).unwrap();
    let f = m.find_function("literal_indices").unwrap();
    for (v, i) in [
        ([1.0f32, -2.5, 3.25, 4.0], 0),
        ([-0.0, f32::NAN, 1e30, -7.0], 3),
        ([0.5, 0.25, 0.125, 0.0625], -1),
        ([9.0, 8.0, 7.0, 6.0], i32::MAX),
    ] {
        let mat: Vec<f32> = (0..12).map(|k| k as f32 * 0.5 - v[k % 4]).collect();
        let args = [Value::Floats(v.to_vec()), Value::Floats(mat), Value::Int(i)];
        let want = interp.call_function(f, &args).unwrap().0;
        let got = unit.call("literal_indices", &args).unwrap().0;
        assert_eq!(
            format!("{got:?}"),
            format!("{want:?}"),
            "literal_indices({args:?})"
        );
    }
}

fn unit() -> &'static Unit {
    static UNIT: OnceLock<Unit> = OnceLock::new();
    UNIT.get_or_init(|| {
        Engine::new(EngineConfig::default())
            .unwrap()
            .compile(SOURCE, "inline.msl")
            .unwrap_or_else(|e| panic!("{e}"))
    })
}

fn call(name: &str, args: &[Value]) -> Value {
    unit().call(name, args).unwrap().0
}

fn float(v: Value) -> f32 {
    match v {
        Value::Float(x) => x,
        other => panic!("not a float: {other:?}"),
    }
}

/// Same bits, or both NaN.
fn same_f32(a: f32, b: f32) -> bool {
    a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
}

/// Interesting floats: every class (zeros, subnormals, normals, huge, infinities, NaN) as often as
/// arbitrary bit patterns.
fn any_f32() -> impl Strategy<Value = f32> {
    prop_oneof![
        any::<u32>().prop_map(f32::from_bits),
        prop::sample::select(vec![
            0.0,
            -0.0,
            1.0,
            -1.0,
            2.0,
            -2.0,
            4.0,
            -4.0,
            0.5,
            f32::MIN_POSITIVE,
            -f32::MIN_POSITIVE / 4.0,
            f32::MAX,
            f32::MIN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::NAN,
            16_777_216.0,
            16_777_217.0,
            3.0e38,
            1.0e-45,
        ]),
        -1.0e3f32..1.0e3,
        (-8.0f32..8.0).prop_map(|x| (x * 4.0).round() / 4.0),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 1024, ..ProptestConfig::default() })]

    #[test]
    fn inline_fmod_is_c_fmodf(x in any_f32()) {
        for (name, y) in [
            ("fmod_1", 1.0f32),
            ("fmod_2", 2.0),
            ("fmod_m4", -4.0),
            ("fmod_big", 1_099_511_627_776.0),
            ("fmod_top", 2.0f32.powi(127)),
            ("fmod_half", 0.5),
            ("fmod_three", 3.0),
            ("rem_2", 2.0),
        ] {
            // Rust's `%` on f32 is C `fmodf`.
            let want = x % y;
            let got = float(call(name, &[Value::Float(x)]));
            prop_assert!(same_f32(got, want), "{name}({x:e}) = {got:e}, fmodf gives {want:e}");
        }
    }

    #[test]
    fn conversion_to_int_ignores_a_zero_addend(x in any_f32()) {
        for (name, want) in [
            ("int_plus_zero", (x + 0.0) as i32),
            ("int_zero_plus", (0.0 + x) as i32),
            ("int_plus_negative_zero", (x + -0.0) as i32),
            ("int_minus_zero", (x - 0.0) as i32),
            ("int_minus_negative_zero", (x - -0.0) as i32),
            ("int_plus_one", (x + 1.0) as i32),
        ] {
            let got = call(name, &[Value::Float(x)]);
            prop_assert_eq!(&got, &Value::Int(want), "{}({:e})", name, x);
        }
        let got = call("ints_to_float", &[Value::Float(x)]);
        let want: Vec<f32> = [16_777_217i32 as f32, -2_147_483_647i32 as f32, 0.0].iter().map(|k| k * x).collect();
        let Value::Floats(got) = got else { panic!("float3") };
        prop_assert!(got.iter().zip(&want).all(|(a, b)| same_f32(*a, *b)), "{:?} {:?}", got, want);
    }

    #[test]
    fn division_by_a_power_of_two_is_exact(x in any_f32()) {
        for (name, y) in [
            ("div_8", 8.0f32),
            ("div_eighth", 0.125),
            ("div_m2", -2.0),
            ("div_tiny", 2.0f32.powi(-127)),
            ("div_three", 3.0),
        ] {
            let want = x / y;
            let got = float(call(name, &[Value::Float(x)]));
            prop_assert!(same_f32(got, want), "{name}({x:e}) = {got:e}, x / y gives {want:e}");
        }
    }

    #[test]
    fn inline_bsdf_helpers_match_the_runtime_and_the_interpreter(
        p in prop::array::uniform4(prop_oneof![
            4 => -0.25f32..1.0,
            1 => prop::sample::select(vec![0.0f32, -0.0, f32::NAN, f32::INFINITY, 1e-40]),
        ]),
        t in prop::array::uniform4(0i32..64),
        allowed in 0i32..64,
        select in prop_oneof![4 => 0.0f32..1.0, 1 => prop::sample::select(vec![1.0f32, -0.5, f32::NAN])],
    ) {
        let args = |with_select: bool| {
            let mut a = vec![Value::Floats(p.to_vec()), Value::Ints(t.to_vec()), Value::Int(allowed)];
            if with_select {
                a.push(Value::Float(select));
            }
            a
        };
        let module = unit().module();
        let interp = Interpreter::new(module).unwrap();
        let state = State::default();
        let interp_call = |name: &str, a: &[Value]| {
            let f = module.find_function(name).unwrap();
            interp.call_function_with_state(f, a, &state).unwrap().0
        };
        // The runtime's own implementation, on the same arrays.
        let types: Vec<u32> = t.iter().map(|&x| x as u32).collect();
        let want_sum = metasl_runtime::bsdf::bsdf_component_sum(&p, &types, allowed as u32);
        let (mut sel, mut norm) = (select, 7.0f32);
        let want_k = metasl_runtime::bsdf::bsdf_choose_component(
            &p, &types, &mut sel, allowed as u32, &mut norm,
        );
        let want_choose = [want_k as f32, sel, norm];

        for name in ["sum_inline", "sum_runtime"] {
            let got = float(call(name, &args(false)));
            prop_assert!(same_f32(got, want_sum), "{name}: {got:e}, runtime {want_sum:e}");
            let i = float(interp_call(name, &args(false)));
            prop_assert!(same_f32(i, want_sum), "{name} (interpreter): {i:e}, runtime {want_sum:e}");
        }
        for name in ["choose_inline", "choose_runtime"] {
            for engine_result in [call(name, &args(true)), interp_call(name, &args(true))] {
                let Value::Floats(got) = engine_result else { panic!("float3") };
                for (g, w) in got.iter().zip(&want_choose) {
                    prop_assert!(same_f32(*g, *w), "{name}: {got:?}, runtime {want_choose:?}");
                }
            }
        }
    }
}

#[test]
fn lattice_corners_convert_each_coordinate_once() {
    let listing = unit().disassemble("corners").unwrap();
    let clif = listing.split("\n\n  ").next().unwrap_or_default();
    let conversions = clif.matches("fcvt_to_sint_sat").count();
    // floor(p).x, .y, .z and floor(p).x + 1, .y + 1: five distinct values.
    assert_eq!(conversions, 5, "{clif}");
    let m = unit().module();
    let interp = Interpreter::new(m).unwrap();
    for p in [
        [0.5f32, -1.5, 2.25],
        [-0.0, 0.0, -0.0],
        [1e10, -1e10, f32::NAN],
        [-0.75, 3.0, 7.9],
    ] {
        let args = [Value::Floats(p.to_vec())];
        let want = interp
            .call_function(m.find_function("corners").unwrap(), &args)
            .unwrap()
            .0;
        assert_eq!(call("corners", &args), want, "corners({p:?})");
    }
}

#[test]
fn libm_calls_of_constants_are_folded_to_the_c_functions_values() {
    let listing = unit().disassemble("folded_calls").unwrap();
    let clif = listing.split("\n\n  ").next().unwrap_or_default();
    assert!(!clif.contains("call "), "a call is left:\n{clif}");
    for x in [0.0f32, -1.5, 3.0, 1e30, f32::NAN] {
        // Rust's `powf`, `sin`, `ln` and `atan2` on f32 are the C library's `powf`, `sinf`, `logf` and
        // `atan2f`, the functions precise mode calls.
        let want = x * 2.0f32.powf(0.5) + 1.0f32.sin() - 5.0f32.ln() * 1.0f32.atan2(-3.0);
        let got = float(call("folded_calls", &[Value::Float(x)]));
        assert!(
            same_f32(got, want),
            "folded_calls({x:e}) = {got:e}, want {want:e}"
        );
    }
}
