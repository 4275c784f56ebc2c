//! Quad kernels through the embedding API: `Unit::call_quad` agrees lane by lane with four
//! single-point calls, derivatives are the differences across the quad, and batched and image shading
//! give what per-point shading gives.

use metasl_interp::Value;
use metasl_ir::StateVar;
use metasl_jit::{Engine, EngineConfig, QuadState, StateBatch, StateBlock};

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

float tail(float x) {
    float r = 1.0;
    if (x < 0.0) { return -x; }
    r = x * 2.0;
    return r;
}

void early_out(float x, out float a) {
    a = 1.0;
    if (x < 0.0) { return; }
    a = x;
}

float loop_locals(int n) {
    float s = 0.0;
    for (int i = 0; i < 8; i++) {
        float t = float(i);
        if (i == n) { continue; }
        t = t * 2.0;
        s += t;
        if (s > float(n) * 3.0) { break; }
    }
    return s;
}

float nested(float x) {
    float acc = 0.0;
    int k = 0;
    while (k < 6) {
        k++;
        float v = x * float(k);
        if (v > 2.0) {
            if (v > 4.0) { break; }
            continue;
        }
        acc += v;
    }
    return acc + float(k);
}

float choose(float sel, Bsdf_components allowed, float w) {
    float pmf[4]; Bsdf_components t[4];
    pmf[0] = w; t[0] = bsdf::diffuse_reflection;
    pmf[1] = 0.5 - w; t[1] = bsdf::glossy_reflection;
    pmf[2] = 0.0; t[2] = bsdf::specular_reflection;
    pmf[3] = 0.25 * w; t[3] = bsdf::diffuse_transmission;
    float s = sel; float norm;
    int i = bsdf_choose_component(pmf, t, s, allowed, norm);
    float sum = bsdf_component_sum(pmf, t, allowed);
    return float(i) * 100.0 + s + norm * 10.0 + sum * 1000.0;
}

double precise_sum(double x, int n) {
    double s = 0.0;
    for (int i = 0; i < n; i++) { s += x / double(i + 1); }
    return s;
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
                    Value::Int([0, 2, 4, 7][j]),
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

const DERIVATIVES: &str = r#"
shader Slopes {
  input:
    texture2D tex;
  output:
    float linear_x;
    float linear_y;
    float square_x;
    float square_y;
    float wave_x;
    float branchy;
    float inside;
    Color looked_up;
  void main() {
      float3 p = state::position;
      linear_x = ddx(2.0 * p.x + 3.0 * p.y - p.z);
      linear_y = ddy(2.0 * p.x + 3.0 * p.y - p.z);
      square_x = ddx(p.x * p.x * p.y);
      square_y = ddy(p.x * p.x * p.y);
      wave_x = ddx(sin(p.x * 7.0) * p.y);
      // Divergent control flow after the derivative: every lane takes its own branch.
      float d = ddx(p.x * p.y);
      if (p.x > 0.3) { branchy = d * 2.0; } else { branchy = -d; }
      // A derivative inside divergent control flow: the lanes that are off still compute the
      // expression, so the lanes that are on see the true difference.
      if (p.x > 0.3) { inside = ddx(p.x * p.y); } else { inside = 0.0; }
      looked_up = tex2D(tex, state::texture_coordinate[0].xy);
  }
};
"#;

/// The quad (lanes 0 1 / 2 3) at pixel spacing `h` from (x, y), z fixed.
fn quad_positions(x: f32, y: f32, h: f32) -> [[f32; 3]; 4] {
    std::array::from_fn(|j| [x + h * (j % 2) as f32, y + h * (j / 2) as f32, 0.5])
}

/// The fine differences across a quad of values (x: per row, y: per column), as GPUs compute them.
fn fine(v: [f32; 4]) -> ([f32; 4], [f32; 4]) {
    let dx = [v[1] - v[0], v[1] - v[0], v[3] - v[2], v[3] - v[2]];
    let dy = [v[2] - v[0], v[3] - v[1], v[2] - v[0], v[3] - v[1]];
    (dx, dy)
}

/// An 8x8 checker of single black and white texels: level 0 is 0 or 1 everywhere, every coarser
/// level (box-filtered) is 0.5.
fn checker() -> metasl_runtime::Texture {
    use metasl_runtime::{FilterMode, Sampler, Texture, TextureKind, WrapMode};
    let mut texels = Vec::with_capacity(8 * 8 * 4);
    for y in 0..8 {
        for x in 0..8 {
            let c = ((x + y) % 2) as f32;
            texels.extend([c, c, c, 1.0]);
        }
    }
    let sampler = Sampler {
        wrap: WrapMode::Repeat,
        filter: FilterMode::Nearest,
    };
    Texture::from_rgba32f(TextureKind::Tex2D, 8, 8, 1, &texels, sampler).expect("texture")
}

fn slopes_instance() -> metasl_jit::Instance {
    let unit = Engine::new(EngineConfig {
        quad_derivatives: true,
        ..Default::default()
    })
    .expect("engine")
    .compile(DERIVATIVES, "slopes.msl")
    .expect("compiles");
    let mut store = metasl_runtime::TextureStore::new();
    let handle = store.insert(checker());
    unit.instantiate_with_textures("Slopes", &[("tex", Value::Texture(handle))], store)
        .expect("instance")
}

fn lane_float(inst: &metasl_jit::Instance, name: &str, lane: usize) -> f32 {
    match inst.get_lane(name, lane) {
        Some(Value::Float(v)) => v,
        other => panic!("{name} lane {lane}: {other:?}"),
    }
}

#[test]
fn derivatives_are_the_differences_across_the_quad() {
    let mut inst = slopes_instance();
    for (x, y, h) in [
        (0.25f32, 0.5f32, 0.125f32),
        (-1.5, 2.0, 0.5),
        (0.375, 0.625, 0.25),
    ] {
        let pos = quad_positions(x, y, h);
        let mut state = QuadState::new();
        for (j, p) in pos.iter().enumerate() {
            state.set_floats(j, StateVar::Position, p).expect("lane");
        }
        inst.shade_quad(&state).expect("shades");
        // Linear in the state: exact (dyadic spacing, every step exact).
        for j in 0..4 {
            assert_eq!(
                lane_float(&inst, "linear_x", j),
                2.0 * h,
                "linear_x lane {j}"
            );
            assert_eq!(
                lane_float(&inst, "linear_y", j),
                3.0 * h,
                "linear_y lane {j}"
            );
        }
        // Non-linear: the finite differences of the same f32 arithmetic, bit for bit.
        let square: [f32; 4] = std::array::from_fn(|j| pos[j][0] * pos[j][0] * pos[j][1]);
        let wave: [f32; 4] = std::array::from_fn(|j| (pos[j][0] * 7.0).sin() * pos[j][1]);
        let xy: [f32; 4] = std::array::from_fn(|j| pos[j][0] * pos[j][1]);
        let (sx, sy) = fine(square);
        let (wx, _) = fine(wave);
        let (dxy, _) = fine(xy);
        for j in 0..4 {
            assert_eq!(lane_float(&inst, "square_x", j), sx[j], "square_x lane {j}");
            assert_eq!(lane_float(&inst, "square_y", j), sy[j], "square_y lane {j}");
            // sin from the vector polynomials (within 2 ulp) against libm: the difference of two
            // values of magnitude at most |y| agrees to a few ulp of |y|.
            let tol = 4.0 * f32::EPSILON * pos[j][1].abs().max(1.0);
            let got = lane_float(&inst, "wave_x", j);
            assert!(
                (got - wx[j]).abs() <= tol,
                "wave_x lane {j}: {got} against {}",
                wx[j]
            );
            let branchy = if pos[j][0] > 0.3 {
                dxy[j] * 2.0
            } else {
                -dxy[j]
            };
            assert_eq!(lane_float(&inst, "branchy", j), branchy, "branchy lane {j}");
            let inside = if pos[j][0] > 0.3 { dxy[j] } else { 0.0 };
            assert_eq!(lane_float(&inst, "inside", j), inside, "inside lane {j}");
        }
    }
}

#[test]
fn texture_lookups_take_their_level_of_detail_from_the_quad() {
    let mut inst = slopes_instance();
    let tex = checker();
    // Magnified: 1/64 of the texture per pixel (1/8 texel): level 0, a black or white texel.
    // Minified: 1/4 per pixel (2 texels): level 1, the grey of every coarser level.
    for (step, want_level) in [(1.0f32 / 64.0, 0usize), (0.25, 1)] {
        let lambda = tex.lod([step, 0.0, 0.0], [0.0, step, 0.0]);
        assert_eq!(lambda.round() as usize, want_level, "lod of step {step}");
        let mut state = QuadState::new();
        let (u0, v0) = (3.0f32 / 16.0, 5.0f32 / 16.0);
        for j in 0..4 {
            let uv = [
                u0 + step * (j % 2) as f32,
                v0 + step * (j / 2) as f32,
                0.0,
                0.0,
            ];
            state.set_texture_coordinate(j, 0, uv).expect("lane");
        }
        inst.shade_quad(&state).expect("shades");
        for j in 0..4 {
            let Some(Value::Floats(c)) = inst.get_lane("looked_up", j) else {
                panic!("no colour");
            };
            let uv = [u0 + step * (j % 2) as f32, v0 + step * (j / 2) as f32, 0.0];
            let want = tex.sample(uv, lambda);
            assert_eq!(c[0], want.r, "step {step} lane {j}");
            if want_level == 0 {
                assert!(c[0] == 0.0 || c[0] == 1.0, "level 0 texel, got {}", c[0]);
            } else {
                assert_eq!(c[0], 0.5, "a coarser level");
            }
        }
    }
}

const POINTS: &str = r#"
shader Bands {
  input:
    float scale = 3.0;
    float offset { default_to_state("position"); };
  output:
    Color result;
    float level;
  void main() {
      float3 p = state::position;
      float s = 0.0;
      for (int i = 0; i < 6; i++) {
          if (p.x * float(i) > 2.0) { break; }
          s += sin(p.x * scale + float(i)) * 0.5;
      }
      level = s + offset;
      result = Color(frac(p.x * scale), s, p.y > 0.5 ? 1.0 : 0.25, 1.0);
  }
};
"#;

/// Equal up to the transcendentals: quad kernels take precise `sin` from the vector polynomials (within
/// 2 ulp), single-point code from libm; `Bands` sums six of them.
fn close(a: &[f32], b: &[f32]) -> bool {
    a.len() == b.len()
        && a.iter()
            .zip(b)
            .all(|(x, y)| x == y || (x - y).abs() <= 1e-6 * (1.0 + y.abs()))
}

fn bands() -> metasl_jit::Instance {
    let unit = Engine::new(EngineConfig::default())
        .expect("engine")
        .compile(POINTS, "bands.msl")
        .expect("compiles");
    unit.instantiate("Bands", &[]).expect("instance")
}

fn point(i: usize) -> [f32; 3] {
    [0.37 * i as f32 - 2.0, (i % 7) as f32 * 0.21, 1.0]
}

#[test]
fn batches_equal_per_point_shading_and_check_their_shapes() {
    let mut batched = bands();
    let mut single = bands();
    let result = batched.float_output("result").expect("output");
    let level = batched.float_output("level").expect("output");
    // 4k + 3 points: the last quad has an unused lane.
    let n = 23;
    let mut batch = StateBatch::new(n);
    for i in 0..n {
        batch
            .set_floats(i, StateVar::Position, &point(i))
            .expect("point");
    }
    let mut out = vec![0.0f32; n * 5];
    batched
        .shade_batch(&batch, &[result, level], &mut out)
        .expect("shades");
    let (result1, level1) = (
        single.float_output("result").expect("output"),
        single.float_output("level").expect("output"),
    );
    let mut state = StateBlock::new();
    for i in 0..n {
        state.set_float3(StateVar::Position, point(i));
        single.shade(&state).expect("shades");
        let mut want = [0.0f32; 5];
        single.read_output(result1, &mut want[..4]);
        single.read_output(level1, &mut want[4..]);
        assert!(
            close(&out[i * 5..i * 5 + 5], &want),
            "point {i}: {:?} against {want:?}",
            &out[i * 5..i * 5 + 5]
        );
    }
    // The bulk setters fill the same batch from per-variable arrays.
    let mut bulk = StateBatch::new(n);
    let positions: Vec<f32> = (0..n).flat_map(point).collect();
    bulk.set_floats_all(StateVar::Position, &positions)
        .expect("points");
    let mut bulk_out = vec![0.0f32; n * 5];
    batched
        .shade_batch(&bulk, &[result, level], &mut bulk_out)
        .expect("shades");
    assert_eq!(bulk_out, out);
    assert!(
        bulk.set_floats_all(StateVar::Position, &positions[1..])
            .is_err()
    );
    assert!(bulk.set_floats_all(StateVar::RayType, &[0.0; 23]).is_err());
    let uvs: Vec<[f32; 4]> = (0..n).map(|i| [i as f32, 0.5, 0.0, 1.0]).collect();
    bulk.set_texture_coordinates(1, &uvs).expect("points");
    for (i, uv) in uvs.iter().enumerate() {
        let q = &bulk.quads()[i / 4];
        let got = q
            .point(i % 4)
            .expect("lane")
            .get(StateVar::TextureCoordinate);
        let Value::Array(spaces) = got else {
            panic!("texture coordinates: {got:?}");
        };
        assert_eq!(spaces[1], Value::Floats(uv.to_vec()), "point {i}");
    }
    assert!(bulk.set_texture_coordinates(1, &uvs[1..]).is_err());
    assert!(bulk.set_texture_coordinates(99, &uvs).is_err());
    // Across all cores: the same values (the shader keeps no variables between points).
    let mut parallel = vec![0.0f32; n * 5];
    batched
        .shade_batch_parallel(&batch, &[result, level], &mut parallel)
        .expect("shades");
    assert_eq!(parallel, out);
    let long = StateBatch::new(1000);
    let mut a = vec![0.0f32; 1000 * 4];
    let mut b = a.clone();
    batched
        .shade_batch(&long, &[result], &mut a)
        .expect("shades");
    batched
        .shade_batch_parallel(&long, &[result], &mut b)
        .expect("shades");
    assert_eq!(a, b);
    assert!(
        batched
            .shade_batch_parallel(&long, &[result], &mut b[1..])
            .is_err()
    );
    // Shapes: a wrong output length, a point past the end, a lane past 3, a foreign handle.
    let mut short = vec![0.0f32; n * 5 - 1];
    assert!(matches!(
        batched.shade_batch(&batch, &[result, level], &mut short),
        Err(metasl_jit::CallError::BadArguments { .. })
    ));
    assert!(batch.set_floats(n, StateVar::Position, &[0.0; 3]).is_err());
    assert!(
        QuadState::new()
            .set_floats(4, StateVar::Position, &[0.0; 3])
            .is_err()
    );
    let other = slopes_instance();
    let foreign = other.float_output("linear_x").expect("output");
    assert!(matches!(
        batched.shade_batch(&batch, &[foreign], &mut vec![0.0; n]),
        Err(metasl_jit::CallError::ForeignHandle { .. })
    ));
}

#[test]
fn images_shade_across_threads_as_points_do() {
    let instance = bands();
    let result = instance.float_output("result").expect("output");
    // Odd sizes: the right column and bottom row of quads have helper lanes.
    let (w, h) = (13usize, 7usize);
    let pos = |x: usize, y: usize| [x as f32 * 0.31 - 1.0, y as f32 * 0.17, 0.0];
    let mut out = vec![0.0f32; w * h * 4];
    instance
        .shade_image(
            w,
            h,
            &[result],
            |x, y, lane, quad| quad.set_floats(lane, StateVar::Position, &pos(x, y)),
            &mut out,
        )
        .expect("shades");
    let mut single = bands();
    let result1 = single.float_output("result").expect("output");
    let mut state = StateBlock::new();
    for y in 0..h {
        for x in 0..w {
            state.set_float3(StateVar::Position, pos(x, y));
            single.shade(&state).expect("shades");
            let mut want = [0.0f32; 4];
            single.read_output(result1, &mut want);
            let at = (y * w + x) * 4;
            assert!(
                close(&out[at..at + 4], &want),
                "pixel {x},{y}: {:?} against {want:?}",
                &out[at..at + 4]
            );
        }
    }
    assert!(
        instance
            .shade_image(w, h, &[result], |_, _, _, _| Ok(()), &mut out[1..])
            .is_err()
    );
}

/// Instances, quad states and batches go to other threads (the image helper relies on it).
#[test]
fn quad_types_are_send_and_sync() {
    fn send_sync<T: Send + Sync>() {}
    send_sync::<QuadState>();
    send_sync::<StateBatch>();
    fn send<T: Send>() {}
    send::<metasl_jit::Instance>();
}

const DOUBLES: &str = r#"
shader Wide {
  input:
    double gain = 0.1;
  output:
    float result;
    int calls;
  void main() {
      double x = double(state::position.x) * gain;
      for (int i = 0; i < 3; i++) { x = x * x + 0.25; }
      result = float(x);
      calls += 1;
  }
};
"#;

#[test]
fn a_shader_the_four_lane_lowering_refuses_runs_lane_after_lane() {
    let unit = Engine::new(EngineConfig::default())
        .expect("engine")
        .compile(DOUBLES, "wide.msl")
        .expect("compiles");
    let mut quad = unit.instantiate("Wide", &[]).expect("instance");
    let single = unit.instantiate("Wide", &[]).expect("instance");
    let xs = [0.5f32, -1.25, 3.0, 7.5];
    let mut state = QuadState::new();
    for (j, x) in xs.iter().enumerate() {
        state
            .set_floats(j, StateVar::Position, &[*x, 0.0, 0.0])
            .expect("lane");
    }
    for round in 1..=2 {
        quad.shade_quad(&state).expect("shades");
        for (j, x) in xs.iter().enumerate() {
            let mut st = StateBlock::new();
            st.set_float3(StateVar::Position, [*x, 0.0, 0.0]);
            // Each lane keeps its own variables (`calls` counts that lane's calls).
            let mut lane_single = single.clone();
            for _ in 0..round {
                lane_single.shade(&st).expect("shades");
            }
            assert_eq!(
                quad.get_lane("result", j),
                lane_single.get("result"),
                "lane {j}"
            );
            assert_eq!(
                quad.get_lane("calls", j),
                Some(Value::Int(round)),
                "lane {j}"
            );
        }
    }
}

#[test]
fn quad_kernels_are_bounded_by_the_budget() {
    let src = "int spin(int n) { int i = 0; while (i != n) { i = i + 2; } return i; }\n\
               double dspin(double x) { while (x > 0.0) { x = x + 1.0; } return x; }";
    let unit = Engine::new(EngineConfig {
        budget: Some(10_000),
        ..Default::default()
    })
    .expect("engine")
    .compile(src, "spin.msl")
    .expect("compiles");
    let state = QuadState::new();
    // Lanes 0-2 finish, lane 3 (odd) never does: the quad runs out of budget, as a single call would.
    let lanes = four(|j| vec![Value::Int([0, 4, 100, 7][j])]);
    let r = unit.call_quad("spin", four(|j| &lanes[j][..]), &state);
    assert!(
        matches!(r, Err(metasl_jit::CallError::BudgetExhausted(_))),
        "{r:?}"
    );
    assert!(matches!(
        unit.call("spin", &[Value::Int(7)]),
        Err(metasl_jit::CallError::BudgetExhausted(_))
    ));
    let ok = four(|j| vec![Value::Int([0, 4, 100, 8][j])]);
    let r = unit
        .call_quad("spin", four(|j| &ok[j][..]), &state)
        .expect("within the budget");
    assert_eq!(r[2].0, Value::Int(100));
    // The lane-serial form (doubles) is bounded too.
    let d = four(|j| vec![Value::Double([-1.0, -2.0, 1.0, -3.0][j])]);
    let r = unit.call_quad("dspin", four(|j| &d[j][..]), &state);
    assert!(
        matches!(r, Err(metasl_jit::CallError::BudgetExhausted(_))),
        "{r:?}"
    );
}

/// A quad kernel past the inline budget (a helper inlined at thousands of call sites) is not built as one
/// huge function: its entry runs the lanes through the single-point entry, which calls the helper out
/// of line; the results are the same.
#[test]
fn a_quad_kernel_past_the_inline_budget_runs_lane_after_lane() {
    let mut src = String::from(
        "float step_of(float x, int k) { float s = x; for (int i = 0; i < k; i++) { s = s * 0.5 + 1.0; } return s; }\n\
         float many(float x) {\n  float acc = 0.0;\n",
    );
    for k in 0..3000 {
        src += &format!("  acc += step_of(x, {});\n", k % 5);
    }
    src += "  return acc;\n}\n";
    let unit = Engine::new(EngineConfig::default())
        .expect("engine")
        .compile(&src, "many.msl")
        .expect("compiles");
    let lanes = four(|j| vec![Value::Float([0.5, -1.0, 3.0, 10.0][j])]);
    let quad = unit
        .call_quad("many", four(|j| &lanes[j][..]), &QuadState::new())
        .expect("quad call");
    for j in 0..4 {
        assert_eq!(
            quad[j],
            unit.call("many", &lanes[j]).expect("single"),
            "lane {j}"
        );
    }
}

/// Control flow every lane agrees on stays real branches in a quad kernel (no masks, no blends), and
/// divergent control flow is masked: the listings say so.
#[test]
fn uniform_control_flow_is_not_masked() {
    let src = "float uniform_loop(float x) {\n\
                   float s = 0.0;\n\
                   for (int i = 0; i < 8; i++) { if (i == 3) { continue; } s += x * float(i); }\n\
                   return s;\n\
               }\n\
               float divergent(float x) {\n\
                   float s = 0.0;\n\
                   if (x > 0.5) { s = x * 2.0; }\n\
                   return s;\n\
               }\n";
    let unit = Engine::new(EngineConfig::default())
        .expect("engine")
        .compile(src, "shape.msl")
        .expect("compiles");
    let uniform = unit.disassemble_quad("uniform_loop").expect("listing");
    assert!(uniform.contains("f32x4"), "{uniform}");
    assert!(
        !uniform.contains("bitselect"),
        "no blends in uniform code:\n{uniform}"
    );
    let divergent = unit.disassemble_quad("divergent").expect("listing");
    assert!(
        divergent.contains("bitselect"),
        "the divergent write is blended:\n{divergent}"
    );
    assert!(
        divergent.contains("vany_true"),
        "a side no lane takes is skipped:\n{divergent}"
    );
    // And both compute what single-point calls compute.
    for name in ["uniform_loop", "divergent"] {
        let lanes = four(|j| vec![Value::Float([0.25, 0.75, -1.0, 2.0][j])]);
        let quad = unit
            .call_quad(name, four(|j| &lanes[j][..]), &QuadState::new())
            .expect("quad call");
        for j in 0..4 {
            assert_eq!(
                quad[j],
                unit.call(name, &lanes[j]).expect("single"),
                "{name} lane {j}"
            );
        }
    }
}

const UNIFORM_VALUES: &str = r#"
shader Uniform_values {
  input:
    float ior = 1.5;
    int n = 7;
    int m = 3;
    Color3 tint = Color3(0.25, 0.5, 0.75);
  output:
    float result;
    float late;
  void main() {
      // Uniform and worth computing once: two libm calls, one division, one spectrum conversion.
      float k = pow(ior, 2.5) + sin(ior);
      int q = 100 / n;
      float lum = luminance(Spectrum(tint));
      float x = state::position.x;
      result = x * k + float(q) + lum;
      // Reads a uniform local where all four lanes execute: once.
      result += float(q % m);
      late = 0.0;
      if (x < 0.0) { return; }
      // Uniform, but read after lanes may have returned: computed at four lanes, still the same.
      late = k * 2.0 + float(q / m) + x;
  }
};
"#;

#[test]
fn uniform_values_are_computed_once_at_one_lane() {
    let unit = Engine::new(EngineConfig::default())
        .expect("engine")
        .compile(UNIFORM_VALUES, "uniform.msl")
        .expect("compiles");
    let listing = unit
        .disassemble_quad("Uniform_values::main")
        .expect("listing");
    // CLIF lines (the machine code's are `call *%rax` and `idivl`).
    let count = |what: &str| listing.lines().filter(|l| l.contains(what)).count();
    // `pow` and `sin` of the input are single libm calls (at four lanes they would be polynomials).
    assert_eq!(count("= call fn"), 2, "two scalar libm calls:\n{listing}");
    // `100 / n` and `q % m` are one division each; `q / m` (after the return) is one per lane, of
    // which Cranelift may merge lane 0's with the remainder's (four lanes of `100 / n` would be 7+).
    assert!((4..=5).contains(&count(" sdiv ")), "{listing}");
    assert_eq!(count(" srem "), 1, "{listing}");
    // The spectrum conversion and its luminance go through the runtime once each, not per lane.
    assert_eq!(count("call_indirect"), 2, "{listing}");
    // And the four lanes are what four single-point calls give, bit for bit, also where lanes return.
    let xs = [0.25f32, -0.5, 3.0, -2.0];
    quad_and_points(&unit, "Uniform_values", xs, |j, quad, single| {
        for name in ["result", "late"] {
            assert_eq!(
                quad.get_lane(name, j),
                single.get(name),
                "{name} lane {j} (x = {})",
                xs[j]
            );
        }
    });
}

/// Shades `shader` on a quad whose lanes have `state::position.x` = `xs[j]`, and each of those points
/// alone on a second instance; `check(j, quad, single)` runs with the single-point instance just after it
/// shaded point `j`.
fn quad_and_points(
    unit: &metasl_jit::Unit,
    shader: &str,
    xs: [f32; 4],
    mut check: impl FnMut(usize, &metasl_jit::Instance, &metasl_jit::Instance),
) {
    let mut quad = unit.instantiate(shader, &[]).expect("instance");
    let mut single = unit.instantiate(shader, &[]).expect("instance");
    let mut state = QuadState::new();
    for (j, x) in xs.iter().enumerate() {
        state
            .set_floats(j, StateVar::Position, &[*x, 0.0, 0.0])
            .expect("lane");
    }
    quad.shade_quad(&state).expect("quad");
    let mut point = StateBlock::new();
    for (j, x) in xs.iter().enumerate() {
        point.set_float3(StateVar::Position, [*x, 0.0, 0.0]);
        single.shade(&point).expect("single");
        check(j, &quad, &single);
    }
}

/// Uniform expressions of every shape the one-lane lowering takes (transcendentals, integer division
/// and shifts, spectra, `?:` and `&&` on uniform conditions, swizzles, constructors, indices into a
/// uniform vector and a uniform local array), each added to a varying value.
const UNIFORM_SHAPES: &str = r#"
shader Uniform_shapes {
  input:
    float a = 0.7;
    float b = 2.3;
    int n = 11;
    int m = 3;
    Color3 c3 = Color3(0.2, 0.5, 0.8);
    float3 v = float3(1.0, -2.0, 3.0);
  output:
    float r0; float r1; float r2; float r3; float r4; float r5; float r6; float r7;
    float r8; float r9; float r10; float r11; float r12;
  void main() {
      float x = state::position.x;
      float t[3] = { a, b, 1.0 };
      r0 = pow(a, b) + x;
      r1 = sin(a) * cos(b) + atan2(a, b) + x;
      r2 = exp(a) + log(b) + log2(b) / log10(a + 1.0) + x;
      r3 = float(n / m) + float(n % m) + x;
      r4 = float(n << m) + float(n >> (m - 1)) + x;
      r5 = luminance(Spectrum(c3)) + x;
      r6 = Color3(Spectrum(c3)).g + x;
      r7 = (a > b ? sin(a) : cos(b)) + x;
      r8 = (n > 2 && m < 5 ? pow(a, 3.5) : 0.0) + x;
      r9 = float3(a, b, pow(a, b)).zyx.x + x;
      r10 = v[n % 3] * sin(a) + x;
      r11 = t[m % 3] * tan(a) + float(pow(n, 3)) + x;
      r12 = exp2(-a * float(n)) * x;
  }
};
"#;

#[test]
fn uniform_expressions_agree_with_single_point_calls() {
    for math in [metasl_jit::MathMode::Precise, metasl_jit::MathMode::Fast] {
        let unit = Engine::new(EngineConfig {
            math,
            ..Default::default()
        })
        .expect("engine")
        .compile(UNIFORM_SHAPES, "shapes.msl")
        .expect("compiles");
        quad_and_points(
            &unit,
            "Uniform_shapes",
            [0.25, -0.5, 3.0, 1.0e3],
            |j, quad, single| {
                for k in 0..13 {
                    let name = format!("r{k}");
                    let (q, s) = (lane_float(quad, &name, j), single.get(&name));
                    let Some(Value::Float(s)) = s else {
                        panic!("{name}: {s:?}");
                    };
                    // Precise mode: what is computed at one lane is libm's, as single-point code's, bit for
                    // bit. Fast mode computes uniform transcendentals at four lanes (no work to save), where
                    // the f32x4 polynomials differ from single-point libm calls within fast mode's bounds.
                    if math == metasl_jit::MathMode::Precise {
                        assert_eq!(
                            q.to_bits(),
                            s.to_bits(),
                            "{math:?} {name} lane {j}: {q} against {s}"
                        );
                    } else {
                        assert!(
                            (q - s).abs() <= 1e-5 * s.abs().max(1.0),
                            "{math:?} {name} lane {j}: {q} against {s}"
                        );
                    }
                }
            },
        );
    }
}

/// Exponents of `pow(x, n)` literals the quad kernels compute as `f64` products (`vecmath::powi`).
const POWI_EXPONENTS: [i32; 12] = [-32, -7, -2, -1, 1, 2, 3, 5, 8, 13, 31, 32];

/// Distance in representable `f32` values (0 for equal values and for two NaNs).
fn ulps(a: f32, b: f32) -> u64 {
    if a.is_nan() && b.is_nan() {
        return 0;
    }
    let key = |x: f32| {
        let b = x.to_bits() as i64;
        if b < 0x8000_0000 { b } else { 0x8000_0000 - b }
    };
    key(a).abs_diff(key(b))
}

/// `pow(x, n)` with a literal integer exponent, in quad kernels: within 1 ulp of the `f64` reference
/// (`f64::powf`, rounded once) over random bit patterns, moderate bases and the special values, and
/// exactly C's `powf` (sign included) where that is 0, an infinity or 1, NaN where it is NaN; in both
/// math modes.
#[test]
fn pow_with_a_constant_integer_exponent_is_within_one_ulp() {
    let src: String = POWI_EXPONENTS
        .iter()
        .enumerate()
        .map(|(i, n)| format!("float p{i}(float x) {{ return pow(x, {n}.0); }}\n"))
        .collect();
    let mut xs = vec![
        0.0f32,
        -0.0,
        1.0,
        -1.0,
        0.5,
        -2.0,
        3.0,
        f32::INFINITY,
        f32::NEG_INFINITY,
        f32::NAN,
        f32::MAX,
        -f32::MAX,
        f32::MIN_POSITIVE,
        1.0e-45,
        -1.0e-45,
        1.0 + f32::EPSILON,
        1.0 - f32::EPSILON / 2.0,
    ];
    let mut seed = 0x9e37_79b9_u32;
    for i in 0..3000 {
        seed ^= seed << 13;
        seed ^= seed >> 17;
        seed ^= seed << 5;
        xs.push(if i % 2 == 0 {
            f32::from_bits(seed)
        } else {
            // Moderate bases, where most results are finite and normal.
            (seed >> 8) as f32 / 16_777_216.0 * 8.0 - 4.0
        });
    }
    while xs.len() % 4 != 0 {
        xs.push(1.5);
    }
    for math in [metasl_jit::MathMode::Precise, metasl_jit::MathMode::Fast] {
        let unit = Engine::new(EngineConfig {
            math,
            ..Default::default()
        })
        .expect("engine")
        .compile(&src, "powi.msl")
        .expect("compiles");
        // The products, not a call: the path under test.
        let listing = unit.disassemble_quad("p7").expect("listing");
        assert!(!listing.contains("call"), "{listing}");
        for (i, &n) in POWI_EXPONENTS.iter().enumerate() {
            let name = format!("p{i}");
            for quad in xs.chunks(4) {
                let lanes = four(|j| vec![Value::Float(quad[j])]);
                let got = unit
                    .call_quad(&name, four(|j| &lanes[j][..]), &QuadState::new())
                    .expect("quad call");
                for (j, &x) in quad.iter().enumerate() {
                    let Value::Float(g) = got[j].0 else {
                        panic!("{name}: {:?}", got[j].0);
                    };
                    let reference = (f64::from(x)).powf(f64::from(n)) as f32;
                    let libm = metasl_runtime::call_math("powf", &[x, n as f32]).expect("powf");
                    if libm.is_nan() {
                        assert!(
                            g.is_nan(),
                            "{math:?} pow({x:e}, {n}) = {g:e}, powf gives NaN"
                        );
                    } else if libm.is_infinite() || libm == 0.0 || libm == 1.0 {
                        assert_eq!(
                            g.to_bits(),
                            libm.to_bits(),
                            "{math:?} pow({x:e}, {n}) = {g:e}, powf gives {libm:e}"
                        );
                    }
                    assert!(
                        ulps(g, reference) <= 1,
                        "{math:?} pow({x:e}, {n}) = {g:e}, reference {reference:e}"
                    );
                }
            }
        }
    }
}
