//! Instance specialisation (`EngineConfig::specialize`, `Instance::specialize`): `main` compiled with
//! the instance's input values as constants computes exactly what the generic code computes, for every
//! kind of input (float, int, bool, vectors, structs, arrays, enums, textures, `default_to_state`),
//! folds what it can, and frees its code with the last instance that uses it.

#[cfg(target_os = "linux")]
use crate::support::{in_own_process, rss_bytes};
use metasl_interp::Value;
use metasl_ir::StateVar;
use metasl_jit::{Engine, EngineConfig, Instance, StateBlock, Unit};

const SOURCE: &str = r#"
struct Tint { Color3 color; float weight; };

shader Specialized {
  input:
    float gain = 1.5;
    int octaves = 3;
    bool flip = false;
    float3 axis = float3(0.0, 0.6, 0.8);
    Tint tint = Tint(Color3(0.25, 0.5, 1.0), 0.75);
    float table[4] = { 0.5, 0.25, 0.125, 2.0 };
    float brick = 0.125;
    float3 n { default_to_state("normal"); };
    texture2D tex;
  output:
    Color result;
    float pattern;
    int steps;
  float calls;

  float octave(float3 p, int o) {
      return frac(dot(p, axis) * float(o + 1) * gain) / float(o + 1);
  }

  void main() {
      float3 p = state::position;
      float3 nn = flip ? -n : n;
      float s = 0.0;
      int c = 0;
      for (int o = 0; o < octaves; ++o) {
          s += octave(p, o) * table[o % 4];
          c++;
      }
      float u = p.x / brick;
      pattern = fmod(floor(u) + floor(p.y / brick), 2.0) + fmod(s, 4.0) + fmod(u, 0.5);
      calls += 1.0;
      steps = c * 100 + int(calls);
      Color t = tex2D(tex, p.xy);
      result = Color(tint.color * (s * tint.weight) + Color3(nn.x, nn.y, nn.z) * 0.5, 1.0) + t;
  }
};
"#;

fn unit(specialize: bool) -> Unit {
    Engine::new(EngineConfig {
        specialize,
        ..EngineConfig::default()
    })
    .unwrap()
    .compile(SOURCE, "specialized.msl")
    .unwrap_or_else(|e| panic!("{e}"))
}

fn states() -> Vec<StateBlock> {
    let mut out = Vec::new();
    for k in 0..24 {
        let x = k as f32 * 0.37 - 4.1;
        let mut st = StateBlock::new();
        st.set_float3(StateVar::Position, [x, 1.7 - x * 0.5, x * x * 0.1]);
        st.set_float3(StateVar::Normal, [0.1 * x, 0.5, -0.25]);
        out.push(st);
    }
    let mut odd = StateBlock::new();
    odd.set_float3(StateVar::Position, [f32::NAN, -0.0, f32::INFINITY]);
    out.push(odd);
    out
}

/// Bitwise equality of values (NaN payloads included: both are the same generated code path).
fn same(a: &Value, b: &Value) -> bool {
    format!("{a:?}") == format!("{b:?}")
}

fn compare(generic: &mut Instance, specialized: &mut Instance, what: &str) {
    assert!(!generic.is_specialized());
    assert!(specialized.is_specialized());
    for (i, st) in states().iter().enumerate() {
        generic.shade(st).unwrap();
        specialized.shade(st).unwrap();
        for name in ["result", "pattern", "steps", "calls"] {
            let (g, s) = (generic.get(name).unwrap(), specialized.get(name).unwrap());
            assert!(
                same(&g, &s),
                "{what}, state {i}, {name}: generic {g:?}, specialized {s:?}"
            );
        }
    }
}

#[test]
fn specialized_code_computes_what_generic_code_computes() {
    let (generic, specializing) = (unit(false), unit(true));
    let bindings: Vec<Vec<(&str, Value)>> = vec![
        vec![],
        vec![
            ("gain", Value::Float(-3.25)),
            ("octaves", Value::Int(7)),
            ("flip", Value::Bool(true)),
            ("brick", Value::Float(0.3)),
        ],
        vec![
            ("octaves", Value::Int(0)),
            ("gain", Value::Float(f32::NAN)),
            ("brick", Value::Float(0.0)),
        ],
        vec![
            ("octaves", Value::Int(i32::MIN)),
            ("axis", Value::Floats(vec![f32::INFINITY, -0.0, 1e30])),
            ("n", Value::Floats(vec![1.0, 2.0, 3.0])),
        ],
        vec![("table", Value::Array(vec![Value::Float(-1.0); 4]))],
    ];
    for inputs in &bindings {
        let mut g = generic.instantiate("Specialized", inputs).unwrap();
        let mut s = specializing.instantiate("Specialized", inputs).unwrap();
        compare(&mut g, &mut s, &format!("inputs {inputs:?}"));
        // Specialising an existing generic instance explicitly gives the same code.
        let mut g2 = generic.instantiate("Specialized", inputs).unwrap();
        let mut g3 = generic.instantiate("Specialized", inputs).unwrap();
        g3.specialize().unwrap();
        compare(&mut g2, &mut g3, &format!("explicit, inputs {inputs:?}"));
    }
}

/// Quad kernels of specialised instances are specialised too, and compute what the generic quad kernel
/// and single-point shading compute, lane by lane.
#[test]
fn specialized_quad_kernels_compute_what_generic_ones_compute() {
    let (generic, specializing) = (unit(false), unit(true));
    let inputs = [("gain", Value::Float(-3.25)), ("octaves", Value::Int(7))];
    let mut g = generic.instantiate("Specialized", &inputs).unwrap();
    let mut s = specializing.instantiate("Specialized", &inputs).unwrap();
    let mut points = specializing.instantiate("Specialized", &inputs).unwrap();
    let all = states();
    for quad in all.chunks_exact(4) {
        let q = metasl_jit::QuadState::from_points([&quad[0], &quad[1], &quad[2], &quad[3]]);
        g.shade_quad(&q).unwrap();
        s.shade_quad(&q).unwrap();
        for (j, st) in quad.iter().enumerate() {
            // The per-lane variables (`calls`) advance together: one single-point instance per lane
            // would count each lane's calls; compare the point-wise outputs only.
            points.shade(st).unwrap();
            for name in ["result", "pattern"] {
                let (a, b) = (g.get_lane(name, j).unwrap(), s.get_lane(name, j).unwrap());
                let p = points.get(name).unwrap();
                assert!(
                    same(&a, &b),
                    "lane {j}, {name}: generic {a:?}, specialized {b:?}"
                );
                assert!(
                    same(&a, &p),
                    "lane {j}, {name}: quad {a:?}, single point {p:?}"
                );
            }
        }
    }
}

#[test]
fn inputs_following_the_state_are_not_folded() {
    let mut inst = unit(true).instantiate("Specialized", &[]).unwrap();
    let mut st = StateBlock::new();
    for y in [0.5f32, -2.0] {
        st.set_float3(StateVar::Normal, [0.0, y, 0.0]);
        inst.shade(&st).unwrap();
        let Some(Value::Floats(c)) = inst.get("result") else {
            panic!("result")
        };
        // octaves = 3 over position 0 gives s = 0: the colour is n * 0.5.
        assert_eq!(c, vec![0.0, y * 0.5, 0.0, 1.0]);
    }
}

#[test]
fn folded_inputs_disappear_from_the_code() {
    let src = r#"
        shader Fold {
          input: float gain = 1.5; float brick = 0.125; int n = 2;
          output: float r;
          void main() {
              float s = 0.0;
              for (int i = 0; i < n; ++i) s += state::position.x;
              r = s * (gain * 2.0) / brick + fmod(state::position.y, 2.0);
          }
        };
    "#;
    let unit = Engine::new(EngineConfig::default())
        .unwrap()
        .compile(src, "fold.msl")
        .unwrap();
    let inst = unit.instantiate("Fold", &[]).unwrap();
    let generic = unit.disassemble("Fold::main").unwrap();
    let folded = inst.disassemble_specialized().unwrap();
    // `gain * 2.0` is folded to 3.0; `/ 0.125` became `* 8.0`; `fmod(_, 2.0)` is inline (no call).
    assert!(folded.contains("f32const 0x1.800000p1"), "{folded}");
    assert!(folded.contains("f32const 0x1.000000p3"), "{folded}");
    assert!(!folded.contains("fdiv"), "{folded}");
    let calls = |l: &str| l.contains("= call") || l.trim_start().starts_with("call");
    assert!(!folded.lines().any(calls), "{folded}");
    // The generic code reads `gain` and divides by a value it does not know.
    assert!(generic.contains("fdiv"), "{generic}");
    // Bound values are folded as well, and the results agree with the generic code.
    let mut a = unit
        .instantiate(
            "Fold",
            &[("brick", Value::Float(0.5)), ("n", Value::Int(5))],
        )
        .unwrap();
    let mut b = a.clone();
    b.specialize().unwrap();
    let mut st = StateBlock::new();
    for x in [0.3f32, -7.5, 1e-40, 3e38] {
        st.set_float3(StateVar::Position, [x, x * 3.0, 0.0]);
        a.shade(&st).unwrap();
        b.shade(&st).unwrap();
        assert!(same(&a.get("r").unwrap(), &b.get("r").unwrap()), "x = {x}");
    }
}

#[test]
fn clones_share_specialized_code() {
    let specializing = unit(true);
    let mut st = StateBlock::new();
    st.set_float3(StateVar::Position, [0.25, 0.5, 0.75]);
    let mut first = specializing.instantiate("Specialized", &[]).unwrap();
    first.shade(&st).unwrap();
    let want = first.get("pattern").unwrap();
    let mut copy = first.clone();
    drop(first);
    copy.shade(&st).unwrap();
    assert!(same(&copy.get("pattern").unwrap(), &want));
}

/// Runs [`specialized_code_is_freed_with_the_last_instance_alone`] in its own process: the
/// resident-memory measurement must not see the allocations of the binary's other tests.
#[cfg(target_os = "linux")]
#[test]
fn specialized_code_is_freed_with_the_last_instance() {
    in_own_process("specialize::specialized_code_is_freed_with_the_last_instance_alone");
}

#[cfg(target_os = "linux")]
#[test]
#[ignore = "run in its own process by specialized_code_is_freed_with_the_last_instance"]
fn specialized_code_is_freed_with_the_last_instance_alone() {
    let specializing = unit(true);
    let mut st = StateBlock::new();
    st.set_float3(StateVar::Position, [0.25, 0.5, 0.75]);
    // One instance and a clone first, as a host's first frame would, so what the process keeps
    // after its first compilation is not counted.
    let mut first = specializing.instantiate("Specialized", &[]).unwrap();
    first.shade(&st).unwrap();
    let mut copy = first.clone();
    drop(first);
    copy.shade(&st).unwrap();
    drop(copy);
    // Many specialised instances created and dropped: their code memory is returned.
    let before = rss_bytes();
    for _ in 0..2_000 {
        let mut inst = specializing
            .instantiate("Specialized", &[("gain", Value::Float(2.0))])
            .unwrap();
        inst.shade(&st).unwrap();
    }
    let grown = rss_bytes().saturating_sub(before);
    // Holding the 2,000 instances instead grows RSS by about 26 MB (13 KiB each, most of it code
    // pages); dropped, they leave allocator noise of tens of KiB.
    assert!(
        grown < 4 << 20,
        "RSS grew by {grown} bytes over 2,000 specialised instances"
    );
}

#[test]
fn output_handles_read_the_outputs_of_their_own_unit_only() {
    let (a, b) = (unit(false), unit(true));
    let mut ia = a.instantiate("Specialized", &[]).unwrap();
    let ib = b.instantiate("Specialized", &[]).unwrap();
    let mut st = StateBlock::new();
    st.set_float3(StateVar::Position, [0.25, 0.5, 0.75]);
    ia.shade(&st).unwrap();
    let h = ia.float_output("result").unwrap();
    assert_eq!(h.lanes(), 4);
    let mut out = [9.0f32; 6];
    assert_eq!(ia.read_output(h, &mut out), 4);
    let Some(Value::Floats(want)) = ia.get("result") else {
        panic!("result")
    };
    assert_eq!(&out[..4], &want[..]);
    assert_eq!(out[4], 9.0);
    let mut short = [0.0f32; 2];
    assert_eq!(ia.read_output(h, &mut short), 2);
    assert_eq!(&short[..], &want[..2]);
    // A handle of another unit, or of a non-float variable, is refused.
    assert_eq!(ib.read_output(h, &mut out), 0);
    assert!(ia.float_output("steps").is_none());
    assert!(ia.float_output("no_such_output").is_none());
}
