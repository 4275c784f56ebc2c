//! Inputs annotated `default_to_state` follow the state variable when the host leaves them unbound, and
//! keep the bound value otherwise; a per-texture-space variable is indexed by the named input.

use metasl_interp::Value;
use metasl_ir::StateVar;
use metasl_jit::{Engine, EngineConfig, StateBlock};

const SOURCE: &str = r#"
shader Uv {
  input:
    int space = 1;
    float2 uv { default_to_state("texture_coordinate", "space"); };
    float3 n { default_to_state("normal"); };
  output:
    float2 result;
    float3 normal_out;
  void main() { result = uv; normal_out = n; }
};
"#;

#[test]
fn unbound_inputs_read_the_state_on_every_call() {
    let unit = Engine::new(EngineConfig::default())
        .unwrap()
        .compile(SOURCE, "uv.msl")
        .unwrap();
    let mut inst = unit.instantiate("Uv", &[]).unwrap();
    let mut state = StateBlock::new();
    for (u, v) in [(0.25f32, 0.75f32), (0.5, 0.125)] {
        state.set_texture_coordinate(0, [9.0, 9.0, 0.0, 0.0]);
        state.set_texture_coordinate(1, [u, v, 0.0, 0.0]);
        state.set_float3(StateVar::Normal, [0.0, u, v]);
        inst.shade(&state).unwrap();
        assert_eq!(inst.get("result"), Some(Value::Floats(vec![u, v])));
        assert_eq!(inst.get("normal_out"), Some(Value::Floats(vec![0.0, u, v])));
    }
}

#[test]
fn bound_inputs_keep_their_value_and_the_index_input_selects_the_space() {
    let unit = Engine::new(EngineConfig::default())
        .unwrap()
        .compile(SOURCE, "uv.msl")
        .unwrap();
    let mut inst = unit
        .instantiate(
            "Uv",
            &[
                ("n", Value::Floats(vec![1.0, 2.0, 3.0])),
                ("space", Value::Int(0)),
            ],
        )
        .unwrap();
    let mut state = StateBlock::new();
    state.set_texture_coordinate(0, [0.5, 0.25, 0.0, 0.0]);
    state.set_texture_coordinate(1, [7.0, 7.0, 0.0, 0.0]);
    inst.shade(&state).unwrap();
    assert_eq!(inst.get("result"), Some(Value::Floats(vec![0.5, 0.25])));
    assert_eq!(
        inst.get("normal_out"),
        Some(Value::Floats(vec![1.0, 2.0, 3.0]))
    );
}
