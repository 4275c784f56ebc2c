//! What compiled code computes, through the embedding API (moved from the facade's API tests, as
//! they test the lowering, not the API):
//!
//! - defined behaviour of compiled code (dialect section 10) with runtime operands: integer division
//!   edge cases, saturating float-to-int conversion, out-of-bounds reads and writes, zero-initialised
//!   locals and `out` parameters;
//! - fast math: `MathMode::Fast` sin/cos/exp/log/pow stay within the bounds of the accuracy table in
//!   `src/fastmath.rs` (checked against the table's text), its special values, and fast mode is bit
//!   for bit identical to precise mode on code without transcendentals;
//! - fused multiply-adds (`EngineConfig::fuse_multiply_add`): one correctly rounded `fma` each.

use crate::support::ulp_diff;
use metasl_interp::Value;
use metasl_jit::{Engine, EngineConfig, MathMode, Unit};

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

/// The bits of every lane of a value (what "bit for bit" compares).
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
// Defined behaviour in compiled code (dialect section 10), with runtime operands
// ---------------------------------------------------------------------------------------------

const DEFINED: &str = r#"
int idiv(int a, int b) { return a / b; }
int irem(int a, int b) { return a % b; }
int4 idiv4(int4 a, int4 b) { return a / b; }
int4 irem4(int4 a, int4 b) { return a % b; }
void idiv_assign(inout int a, int b) { a /= b; }
int to_int(float x) { return int(x); }
int4 to_int4(float4 x) { return int4(x); }
float read_at(int i) { float a[3] = {1.0, 2.0, 3.0}; return a[i]; }
float3 read_vec_at(int i) { float3 a[2]; a[0] = float3(1.0); a[1] = float3(2.0, 3.0, 4.0); return a[i]; }
float write_at(int i) {
    float before = 10.0; float a[3]; float after = 20.0;
    a[0] = 1.0; a[1] = 2.0; a[2] = 4.0;
    a[i] = 100.0;
    a[i] += 1000.0;
    return a[0] + a[1] + a[2] + before + after;
}
int param_array(int i) { int a[4] = {1, 2, 3, 4}; int b[4] = a; b[i] = 50; return b[0] + b[1] + b[2] + b[3] + a[i]; }
float loop_locals(int n) {
    float s = 0.0;
    for (int t = 0; t < n; t++) {
        float acc;
        int cnt;
        float3 v;
        float arr[3];
        acc += 1.0; cnt += 2; v.y += 3.0; arr[t % 3] += 4.0;
        s += acc + float(cnt) + v.y + arr[0] + arr[1] + arr[2];
    }
    return s;
}
void out_zero(out float x, out int3 y) { x = x + 1.0; y.y = y.x + 5; }
"#;

#[test]
fn integer_division_edge_cases_are_defined() {
    let unit = compile(DEFINED);
    let int = |name: &str, a: i32, b: i32| call(&unit, name, &[Value::Int(a), Value::Int(b)]);
    assert_eq!(int("idiv", 7, 0), Value::Int(0));
    assert_eq!(int("idiv", i32::MIN, 0), Value::Int(0));
    assert_eq!(int("idiv", i32::MIN, -1), Value::Int(i32::MIN));
    assert_eq!(int("idiv", -7, 2), Value::Int(-3));
    assert_eq!(int("irem", 7, 0), Value::Int(0));
    assert_eq!(int("irem", i32::MIN, -1), Value::Int(0));
    assert_eq!(int("irem", -7, 2), Value::Int(-1));
    assert_eq!(
        call(
            &unit,
            "idiv4",
            &[
                Value::Ints(vec![7, i32::MIN, i32::MIN, -9]),
                Value::Ints(vec![0, -1, 0, 4])
            ]
        ),
        Value::Ints(vec![0, i32::MIN, 0, -2])
    );
    assert_eq!(
        call(
            &unit,
            "irem4",
            &[
                Value::Ints(vec![7, i32::MIN, i32::MIN, -9]),
                Value::Ints(vec![0, -1, 0, 4])
            ]
        ),
        Value::Ints(vec![0, 0, 0, -1])
    );
    let (_, outs) = unit
        .call("idiv_assign", &[Value::Int(i32::MIN), Value::Int(-1)])
        .unwrap();
    assert_eq!(outs, vec![Value::Int(i32::MIN)]);
    let (_, outs) = unit
        .call("idiv_assign", &[Value::Int(5), Value::Int(0)])
        .unwrap();
    assert_eq!(outs, vec![Value::Int(0)]);
}

#[test]
fn float_to_int_saturates_and_nan_gives_zero() {
    let unit = compile(DEFINED);
    for (x, want) in [
        (f32::NAN, 0),
        (-f32::NAN, 0),
        (f32::INFINITY, i32::MAX),
        (f32::NEG_INFINITY, i32::MIN),
        (3.0e9, i32::MAX),
        (-3.0e9, i32::MIN),
        (2_147_483_520.0, 2_147_483_520),
        (2_147_483_648.0, i32::MAX),
        (-2_147_483_648.0, i32::MIN),
        (-2.7, -2),
        (2.7, 2),
        (-0.0, 0),
        (1.0e-45, 0),
    ] {
        assert_eq!(
            call(&unit, "to_int", &[Value::Float(x)]),
            Value::Int(want),
            "int({x})"
        );
    }
    assert_eq!(
        call(
            &unit,
            "to_int4",
            &[Value::Floats(vec![f32::NAN, 1.0e10, -1.0e10, -5.5])]
        ),
        Value::Ints(vec![0, i32::MAX, i32::MIN, -5])
    );
}

#[test]
fn out_of_bounds_reads_give_zero_and_writes_are_dropped() {
    let unit = compile(DEFINED);
    for (i, want) in [
        (0, 1.0),
        (2, 3.0),
        (3, 0.0),
        (-1, 0.0),
        (1 << 20, 0.0),
        (i32::MIN, 0.0),
        (i32::MAX, 0.0),
    ] {
        assert_eq!(
            call(&unit, "read_at", &[Value::Int(i)]),
            Value::Float(want),
            "a[{i}]"
        );
    }
    assert_eq!(
        call(&unit, "read_vec_at", &[Value::Int(1)]),
        Value::Floats(vec![2.0, 3.0, 4.0])
    );
    assert_eq!(
        call(&unit, "read_vec_at", &[Value::Int(2)]),
        Value::Floats(vec![0.0; 3])
    );
    assert_eq!(
        call(&unit, "read_vec_at", &[Value::Int(-1)]),
        Value::Floats(vec![0.0; 3])
    );
    // In bounds: a[1] = 100 + 1000. Out of bounds: both writes dropped, neighbours intact.
    assert_eq!(
        call(&unit, "write_at", &[Value::Int(1)]),
        Value::Float(1135.0)
    );
    for i in [3, -1, 100, i32::MIN, i32::MAX] {
        assert_eq!(
            call(&unit, "write_at", &[Value::Int(i)]),
            Value::Float(37.0),
            "a[{i}] = ..."
        );
    }
    // b is a copy: writing b[i] leaves a alone.
    assert_eq!(
        call(&unit, "param_array", &[Value::Int(2)]),
        Value::Int(1 + 2 + 50 + 4 + 3)
    );
    assert_eq!(call(&unit, "param_array", &[Value::Int(9)]), Value::Int(10));
}

#[test]
fn locals_and_out_parameters_start_at_zero() {
    let unit = compile(DEFINED);
    // Every iteration: acc 1, cnt 2, v.y 3, one array element 4 -> 10 per iteration.
    assert_eq!(
        call(&unit, "loop_locals", &[Value::Int(5)]),
        Value::Float(50.0)
    );
    let (_, outs) = unit
        .call(
            "out_zero",
            &[Value::Float(99.0), Value::Ints(vec![7, 7, 7])],
        )
        .unwrap();
    assert_eq!(outs, vec![Value::Float(1.0), Value::Ints(vec![0, 5, 0])]);
}

// ---------------------------------------------------------------------------------------------
// Fast math
// ---------------------------------------------------------------------------------------------

const TRANSCENDENTAL: &str = r#"
float f_sin(float x) { return sin(x); }
float f_cos(float x) { return cos(x); }
float f_exp(float x) { return exp(x); }
float f_log(float x) { return log(x); }
float f_pow(float x, float y) { return pow(x, y); }
float4 f_sin4(float4 x) { return sin(x); }
"#;

/// Bounds in ulp from the accuracy table of `crates/metasl-codegen/src/fastmath.rs`: (function,
/// domain as written in the table, max ulp).
const FAST_BOUNDS: &[(&str, &str, u64)] = &[
    ("sin", "[-π, π]", 1),
    ("sin", "\\|x\\| <= 8192π", 2),
    ("cos", "[-π, π]", 1),
    ("cos", "\\|x\\| <= 8192π", 2),
    ("exp", "[-103.9, 88.7]", 1),
    ("log", "(0, inf)", 1),
    ("pow", "x in [2^-10, 2^10], \\|y\\| <= 4", 3),
    ("pow", "normal results, \\|y\\| <= 64", 29),
];

fn fast_bound(f: &str, domain: &str) -> u64 {
    FAST_BOUNDS
        .iter()
        .find(|(n, d, _)| *n == f && *d == domain)
        .map(|b| b.2)
        .unwrap()
}

#[test]
fn fast_math_bounds_are_the_documented_ones() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/src/fastmath.rs");
    let text = std::fs::read_to_string(path).unwrap();
    for (f, domain, ulp) in FAST_BOUNDS {
        let row = format!("//! | {f} | {domain} | {ulp} ulp |");
        assert!(
            text.lines().any(|l| l.starts_with(&row)),
            "fastmath.rs no longer documents `{row}`: update this test's bounds"
        );
    }
}

fn as_f32(v: Value) -> f32 {
    match v {
        Value::Float(f) => f,
        other => panic!("{other:?}"),
    }
}

/// Worst ulp error of `name` over `xs` against the f64 function rounded to f32.
fn worst_ulp(unit: &Unit, name: &str, points: &[(f32, f32)], exact: fn(f64, f64) -> f64) -> u64 {
    let mut worst = 0;
    for &(x, y) in points {
        let args: Vec<Value> = if name == "f_pow" {
            vec![Value::Float(x), Value::Float(y)]
        } else {
            vec![Value::Float(x)]
        };
        let got = as_f32(call(unit, name, &args));
        let want = exact(f64::from(x), f64::from(y)) as f32;
        let d = if got.is_nan() && want.is_nan() {
            0
        } else {
            ulp_diff(got, want)
        };
        assert!(
            !got.is_nan() || want.is_nan(),
            "{name}({x}, {y}) = NaN, exact {want}"
        );
        worst = worst.max(d);
    }
    worst
}

fn linspace(lo: f32, hi: f32, n: usize) -> Vec<(f32, f32)> {
    (0..n)
        .map(|i| (lo + (hi - lo) * i as f32 / (n - 1) as f32, 0.0))
        .collect()
}

#[test]
fn fast_math_transcendentals_stay_within_the_documented_bounds() {
    let fast = compile_with(
        EngineConfig {
            math: MathMode::Fast,
            ..EngineConfig::default()
        },
        TRANSCENDENTAL,
    );
    let pi = std::f32::consts::PI;
    let mut report = Vec::new();
    let mut check =
        |name: &str, f: &str, domain: &str, pts: Vec<(f32, f32)>, exact: fn(f64, f64) -> f64| {
            let worst = worst_ulp(&fast, name, &pts, exact);
            let bound = fast_bound(f, domain);
            report.push(format!("{f} on {domain}: {worst} ulp (bound {bound})"));
            assert!(
                worst <= bound,
                "fast {f} on {domain}: {worst} ulp, documented bound {bound}"
            );
        };
    check(
        "f_sin",
        "sin",
        "[-π, π]",
        linspace(-pi, pi, 4001),
        |x, _| x.sin(),
    );
    check(
        "f_sin",
        "sin",
        "\\|x\\| <= 8192π",
        linspace(-8192.0 * pi, 8192.0 * pi, 4001),
        |x, _| x.sin(),
    );
    check(
        "f_cos",
        "cos",
        "[-π, π]",
        linspace(-pi, pi, 4001),
        |x, _| x.cos(),
    );
    check(
        "f_cos",
        "cos",
        "\\|x\\| <= 8192π",
        linspace(-8192.0 * pi, 8192.0 * pi, 4001),
        |x, _| x.cos(),
    );
    check(
        "f_exp",
        "exp",
        "[-103.9, 88.7]",
        linspace(-103.9, 88.7, 4001),
        |x, _| x.exp(),
    );
    // log over every binade: bit patterns from the smallest subnormal to the largest finite.
    let log_pts: Vec<(f32, f32)> = (0..4000u32)
        .map(|i| (f32::from_bits(1 + i * (0x7f7f_ffff / 4000)), 0.0))
        .collect();
    check("f_log", "log", "(0, inf)", log_pts, |x, _| x.ln());
    let mut pow_pts = Vec::new();
    for xi in 0..60 {
        let x = 2f32.powf(-10.0 + 20.0 * xi as f32 / 59.0);
        for yi in 0..41 {
            pow_pts.push((x, -4.0 + 8.0 * yi as f32 / 40.0));
        }
    }
    check(
        "f_pow",
        "pow",
        "x in [2^-10, 2^10], \\|y\\| <= 4",
        pow_pts,
        f64::powf,
    );
    // |y| <= 64 with normal results: x in [0.25, 4] keeps x^y within 2^+-128.
    let mut pow_wide = Vec::new();
    for xi in 0..40 {
        let x = 0.25 + 3.75 * xi as f32 / 39.0;
        for yi in 0..41 {
            let y = -64.0 + 128.0 * yi as f32 / 40.0;
            let r = f64::from(x).powf(f64::from(y));
            if r > f64::from(f32::MIN_POSITIVE) && r < f64::from(f32::MAX) {
                pow_wide.push((x, y));
            }
        }
    }
    check(
        "f_pow",
        "pow",
        "normal results, \\|y\\| <= 64",
        pow_wide,
        f64::powf,
    );
    eprintln!("fast math worst errors: {}", report.join("; "));
    // The vector form agrees lane for lane with the scalar one.
    let xs = [0.5f32, -2.0, 100.0, 1.0e-3];
    let v = call(&fast, "f_sin4", &[Value::Floats(xs.to_vec())]);
    let lanes: Vec<Value> = xs
        .iter()
        .map(|x| call(&fast, "f_sin", &[Value::Float(*x)]))
        .collect();
    assert_eq!(
        bits(&v),
        lanes.iter().flat_map(bits).collect::<Vec<_>>(),
        "sin(float4) vs sin(float)"
    );
}

#[test]
fn fast_math_special_values() {
    let fast = compile_with(
        EngineConfig {
            math: MathMode::Fast,
            ..EngineConfig::default()
        },
        TRANSCENDENTAL,
    );
    let f1 = |name: &str, x: f32| as_f32(call(&fast, name, &[Value::Float(x)]));
    let pow = |x: f32, y: f32| as_f32(call(&fast, "f_pow", &[Value::Float(x), Value::Float(y)]));
    assert_eq!(f1("f_sin", 0.0).to_bits(), 0.0f32.to_bits());
    assert_eq!(f1("f_sin", -0.0).to_bits(), (-0.0f32).to_bits());
    assert_eq!(f1("f_cos", 0.0), 1.0);
    assert!(f1("f_sin", f32::INFINITY).is_nan());
    assert!(f1("f_cos", f32::NAN).is_nan());
    for x in [1.0e30f32, -3.0e38, 1.0e7] {
        let s = f1("f_sin", x);
        assert!((-1.0..=1.0).contains(&s), "sin({x}) = {s}");
    }
    assert_eq!(f1("f_exp", f32::NEG_INFINITY), 0.0);
    assert_eq!(f1("f_exp", f32::INFINITY), f32::INFINITY);
    assert_eq!(f1("f_exp", 89.0), f32::INFINITY);
    assert_eq!(f1("f_exp", -104.0), 0.0);
    assert_eq!(f1("f_log", 0.0), f32::NEG_INFINITY);
    assert_eq!(f1("f_log", -0.0), f32::NEG_INFINITY);
    assert!(f1("f_log", -1.0).is_nan());
    assert_eq!(f1("f_log", f32::INFINITY), f32::INFINITY);
    assert_eq!(f1("f_log", 1.0), 0.0);
    assert_eq!(pow(f32::NAN, 0.0), 1.0);
    assert_eq!(pow(1.0, f32::NAN), 1.0);
    assert_eq!(pow(0.0, 2.0), 0.0);
    assert_eq!(pow(0.0, -2.0), f32::INFINITY);
    assert_eq!(pow(f32::INFINITY, 2.0), f32::INFINITY);
    assert_eq!(pow(f32::INFINITY, -2.0), 0.0);
    assert!(pow(-2.0, 0.5).is_nan());
}

/// Programs without transcendentals: fast mode must not change a single bit.
const NON_TRANSCENDENTAL: &str = r#"
float arith(float a, float b) { return (a * b + a / b - b) % 3.5 + sqrt(abs(a)) * floor(b) - ceil(a) + round(b) + frac(a); }
float blend(float a, float b) { return lerp(a, b, 0.3) + smoothstep(a, b, 0.5) + step(a, b) + clamp(a, -1.0, b) + saturate(b) + sign(a) + fmod(a, b); }
float3 geo(float3 u, float3 v) { return normalize(u) * dot(u, v) + cross(u, v) * length(v) + float3(distance(u, v)) + min(u, v) - max(u, v); }
int ints(int x, int y) { return (x * y + x / y - x % y) ^ (x << (y & 7)) ^ (x >> 3) + abs(x) + clamp(y, -5, 5) + pow(x, 3) + int(float(x) * 0.37); }
float loops(float a, int n) {
    float s = a;
    for (int t = 0; t < 16; t++) {
        if (t >= n) break;
        switch (t % 3) { case 0: s = s * 1.25 + 0.5; case 1: s -= float(t); break; default: s = -s / 3.0; }
    }
    return s;
}
"#;

/// Fast mode changes transcendentals and, with `fuse_multiply_add` where the host has FMA, multiply-adds
/// (`fast_multiply_adds_are_fused_and_correctly_rounded`); without fusion (the default), code without
/// transcendentals gives precise mode's bits.
#[test]
fn fast_math_is_bit_identical_to_precise_mode_without_transcendentals() {
    let precise = compile(NON_TRANSCENDENTAL);
    let fast = compile_with(
        EngineConfig {
            math: MathMode::Fast,
            ..EngineConfig::default()
        },
        NON_TRANSCENDENTAL,
    );
    let floats = [
        0.0f32,
        -0.0,
        1.0,
        -1.5,
        0.3,
        7.25,
        -100.0,
        1.0e-40,
        3.0e38,
        f32::NAN,
        f32::INFINITY,
        f32::NEG_INFINITY,
    ];
    let ints = [0, 1, -1, 7, -13, 1000, i32::MAX, i32::MIN];
    let mut checked = 0;
    let mut same = |name: &str, args: Vec<Value>| {
        let p = call(&precise, name, &args);
        let f = call(&fast, name, &args);
        assert_eq!(
            bits(&p),
            bits(&f),
            "{name}{args:?}: precise {p:?}, fast {f:?}"
        );
        checked += 1;
    };
    for &a in &floats {
        for &b in &floats {
            same("arith", vec![Value::Float(a), Value::Float(b)]);
            same("blend", vec![Value::Float(a), Value::Float(b)]);
            same(
                "geo",
                vec![
                    Value::Floats(vec![a, b, 0.5]),
                    Value::Floats(vec![b, -2.0, a]),
                ],
            );
        }
        for &n in &ints {
            same("loops", vec![Value::Float(a), Value::Int(n)]);
        }
    }
    for &x in &ints {
        for &y in &ints {
            same("ints", vec![Value::Int(x), Value::Int(y)]);
        }
    }
    assert_eq!(checked, 3 * 144 + 96 + 64);
}

const MULTIPLY_ADDS: &str = r#"
float mad(float a, float b, float c) { return a * b + c; }
float msub(float a, float b, float c) { return a * b - c; }
float nmadd(float a, float b, float c) { return c - a * b; }
float dot2(float a, float b, float c) { return dot(float2(a, b), float2(c, a)); }
float lerp1(float a, float b, float c) { return lerp(a, b, c); }
"#;

/// Fast mode with `fuse_multiply_add` on a host with FMA: each multiply-add is one `fma`, so its result is
/// the correctly rounded `a * b + c` (Rust's `mul_add`), the bound the docs state; precise mode (and fast
/// mode without the option, or on a host without FMA) rounds the product and the sum apart.
#[test]
fn fast_multiply_adds_are_fused_and_correctly_rounded() {
    let host_fma =
        std::arch::is_x86_feature_detected!("fma") && std::arch::is_x86_feature_detected!("avx");
    let fast = compile_with(
        EngineConfig {
            math: MathMode::Fast,
            fuse_multiply_add: true,
            ..EngineConfig::default()
        },
        MULTIPLY_ADDS,
    );
    let precise = compile(MULTIPLY_ADDS);
    let fast_unfused = compile_with(
        EngineConfig {
            math: MathMode::Fast,
            ..EngineConfig::default()
        },
        MULTIPLY_ADDS,
    );
    for (unit, fused) in [(&fast, host_fma), (&precise, false), (&fast_unfused, false)] {
        let clif = unit.disassemble("mad").unwrap();
        assert_eq!(clif.contains("= fma "), fused, "{clif}");
    }
    let values = [
        0.1f32,
        -0.3,
        1.0 + f32::EPSILON,
        3.0e-20,
        1.0e20,
        -7.5,
        16_777_215.0,
        0.0,
        -0.0,
        f32::MIN_POSITIVE,
        f32::NAN,
        f32::INFINITY,
    ];
    let mut fused_differs = 0;
    for &a in &values {
        for &b in &values {
            for &c in &values {
                let args = [Value::Float(a), Value::Float(b), Value::Float(c)];
                let one = |f: f32, u: f32| {
                    if host_fma { f } else { u }
                };
                let expect = [
                    ("mad", one(a.mul_add(b, c), a * b + c)),
                    ("msub", one(a.mul_add(b, -c), a * b - c)),
                    ("nmadd", one((-a).mul_add(b, c), c - a * b)),
                    ("dot2", one(b.mul_add(a, a * c), a * c + b * a)),
                    (
                        "lerp1",
                        one(b.mul_add(c, a * (1.0 - c)), a * (1.0 - c) + b * c),
                    ),
                ];
                for (name, want) in expect {
                    let Value::Float(got) = call(&fast, name, &args) else {
                        panic!("float")
                    };
                    let same = got.to_bits() == want.to_bits() || (got.is_nan() && want.is_nan());
                    assert!(
                        same,
                        "fast {name}({a:e}, {b:e}, {c:e}) = {got:e}, want {want:e}"
                    );
                    if name == "mad" {
                        let Value::Float(p) = call(&precise, name, &args) else {
                            panic!("float")
                        };
                        let unfused = a * b + c;
                        assert!(p.to_bits() == unfused.to_bits() || p.is_nan());
                        fused_differs += usize::from(p.to_bits() != got.to_bits() && !p.is_nan());
                    }
                }
            }
        }
    }
    // The inputs include products that round (0.1 * -0.3, (1 + eps)^2 - 1): fusion is visible.
    assert_eq!(fused_differs > 0, host_fma);
}
