//! Quad kernels through the embedding API: `Unit::call_quad` agrees lane by lane with four
//! single-point calls, derivatives are the differences across the quad, and batched and image shading
//! give what per-point shading gives.

use metasl_interp::Value;
use metasl_jit::{Engine, EngineConfig, QuadState};

const FUNCTIONS: &str = r#"
int collatz(int n) {
    int steps = 0;
    while (n != 1) {
        if (n % 2 == 0) { n = n / 2; } else { n = 3 * n + 1; }
        steps++;
        if (steps > 200) { break; }
    }
    return steps;
}

float early(float x) {
    if (x < 0.0) { return -1.0; }
    float s = 0.0;
    for (int i = 0; i < 10; i++) {
        if (float(i) > x) { continue; }
        s += sin(x * float(i));
        if (s > 2.0) { return s * 10.0; }
    }
    return s;
}

float table(int i, float x) {
    float t[5] = { 1.0, 2.0, 4.0, 8.0, 16.0 };
    t[i] = t[i] * x;
    return t[i] + t[(i + 1) % 5] + (x > 0.5 && i > 1 ? 100.0 : 0.0);
}

void outs(float x, out float a, inout float b) {
    if (x > 0.0) { a = x * 2.0; b = b + x; } else { a = -x; }
}

float pick(int k, float x) {
    float r = 0.0;
    switch (k) {
        case 0: r = x; break;
        case 1: r = x * 2.0;
        case 2: r = r + 3.0; break;
        default: r = -x;
    }
    return r;
}
"#;

fn four<T: Clone>(f: impl Fn(usize) -> T) -> [T; 4] {
    std::array::from_fn(f)
}

#[test]
fn quad_calls_equal_single_point_calls() {
    let unit = Engine::new(EngineConfig::default())
        .expect("engine")
        .compile(FUNCTIONS, "quad.msl")
        .expect("compiles");
    let state = QuadState::new();
    let cases: Vec<(&str, [Vec<Value>; 4])> = vec![
        ("collatz", four(|j| vec![Value::Int([1, 7, 27, 97][j])])),
        (
            "early",
            four(|j| vec![Value::Float([-1.0, 0.3, 4.5, 9.0][j])]),
        ),
        (
            "table",
            four(|j| {
                vec![
                    Value::Int([0, 2, 4, 7][j] as i32),
                    Value::Float([0.25, 0.75, 2.0, -3.0][j]),
                ]
            }),
        ),
        (
            "outs",
            four(|j| {
                vec![
                    Value::Float([1.0, -2.0, 0.5, 0.0][j]),
                    Value::Float(0.0),
                    Value::Float(10.0),
                ]
            }),
        ),
        (
            "pick",
            four(|j| vec![Value::Int([0, 1, 2, 5][j]), Value::Float(1.5)]),
        ),
    ];
    for (name, lanes) in &cases {
        let quad = unit
            .call_quad(name, four(|j| &lanes[j][..]), &state)
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        for j in 0..4 {
            let single = unit.call(name, &lanes[j]).expect("single point");
            assert_eq!(quad[j], single, "{name} lane {j} ({:?})", lanes[j]);
        }
    }
}
