//! Arrays that know their length (dialect section 11): `a.count` of locals, global constants,
//! parameters (sized and unsized) and inputs, and unsized input arrays `T name[]` whose elements the
//! host gives at instantiation (the default when it gives none, empty without one). Every case runs on
//! the interpreter and on the JIT (generic and specialised) and the two are compared variable by
//! variable; binding errors must agree too.

use crate::support::{compile_text, engine, values_match};
use metasl::interp::{Interpreter, Method, State, Value};
use metasl::ir::{ConstValue, Module, StructId, Type};
use metasl::{CallError, Engine, EngineConfig, StateBlock};
use std::sync::OnceLock;

const SOURCE: &str = r#"
struct Light_info { float3 color; float intensity; };
struct WithCount { int count; float v; };
const float WEIGHTS[] = {1, 2, 3, 4};

int count_of(float a[]) { return a.count; }
float sum(float a[]) { float s = 0; for (int i = 0; i < a.count; i++) s += a[i]; return s; }
float3 total_of(Light_info l[]) {
  float3 t = float3(0);
  for (int i = 0; i < l.count; i++) t += l[i].color * l[i].intensity;
  return t;
}

int local_count() { float a[5]; int b[] = {1, 2, 3}; return a.count * 10 + b.count; }
int global_count() { float t[WEIGHTS.count]; return WEIGHTS.count * 10 + t.count; }
int case_label(int x) { switch (x) { case WEIGHTS.count: return 1; default: return 0; } }
int sized_param(float a[3]) { return a.count; }
int unsized_param() { float a[7]; return count_of(a); }
int unsized_param_of_global() { return count_of(WEIGHTS); }
int struct_field_named_count() { WithCount w; w.count = 9; return w.count; }
typedef float F3[3];
F3 make(inout int c) { c++; F3 r; return r; }
// A sized array's `.count` is a constant: the array expression is not evaluated.
int count_does_not_evaluate() { int c = 0; int n = make(c).count; return n * 10 + c; }
int array_of_structs_count() { WithCount w[6]; w[2].count = 4; return w.count + w[2].count; }

shader Lights {
  input:
    Light_info lights[];
    float weights[] = {0.5, 0.25};
    float3 dirs[];
    Color tints[] = {Color(1, 0, 0, 1), Color(0, 0.5, 0, 1), Color(0, 0, 0.25, 1)};
    int ids[] = WEIGHTS_INT;
    Light_info fixed[2] = { {float3(1, 0, 0), 2.0}, Light_info(float3(0, 1, 0), 3.0) };
    int extra = 0;
  output:
    int n_lights;
    int n_weights;
    int n_dirs;
    int n_tints;
    int n_ids;
    float3 total;
    float3 total_passed;
    float wsum;
    float3 dir_sum;
    Color tint_sum;
    int id_sum;
    float oob_weight;
    float3 oob_light;
    float3 oob_dir;
    float3 fixed_sum;
  void main() {
    n_lights = lights.count;
    n_weights = weights.count;
    n_dirs = dirs.count;
    n_tints = tints.count;
    n_ids = ids.count;
    total = float3(0);
    for (int i = 0; i < lights.count; i++) total += lights[i].color * lights[i].intensity;
    total_passed = total_of(lights);
    wsum = sum(weights);
    dir_sum = float3(0);
    for (int i = 0; i < dirs.count; i++) dir_sum += dirs[i];
    tint_sum = Color(0, 0, 0, 0);
    for (int i = 0; i < tints.count; i++) tint_sum += tints[i];
    id_sum = 0;
    for (int i = 0; i < ids.count; i++) id_sum += ids[i] * (i + 1);
    oob_weight = weights[weights.count + extra];
    oob_light = lights[extra - 1].color + lights[lights.count + extra].color;
    oob_dir = dirs[dirs.count];
    fixed_sum = total_of(fixed) + float3(fixed.count);
  }
};
"#;

/// The source with the global `int` array the `ids` default names.
fn source() -> String {
    format!("const int WEIGHTS_INT[] = {{3, 1, 4, 1, 5}};\n{SOURCE}")
}

fn module() -> &'static (Module, metasl::Unit, metasl::Unit) {
    static M: OnceLock<(Module, metasl::Unit, metasl::Unit)> = OnceLock::new();
    M.get_or_init(|| {
        let m = compile_text(&source()).unwrap_or_else(|d| panic!("{d}"));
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

fn f3(x: f32, y: f32, z: f32) -> Value {
    Value::Floats(vec![x, y, z])
}

fn light(color: [f32; 3], intensity: f32) -> Value {
    Value::Struct(vec![
        f3(color[0], color[1], color[2]),
        Value::Float(intensity),
    ])
}

fn floats(xs: &[f32]) -> Value {
    Value::Array(xs.iter().map(|&x| Value::Float(x)).collect())
}

/// Instantiates `Lights` with `inputs` in both engines (the JIT generic and specialised), runs `main`
/// once, compares every variable, and returns the interpreter's values by name.
fn run(inputs: &[(&str, Value)]) -> Vec<(String, Value)> {
    let (m, generic, specializing) = module();
    let interp = Interpreter::new(m).unwrap();
    let sid = m.find_shader("Lights").unwrap();
    let mut a = interp.instantiate(sid, inputs).unwrap();
    interp
        .call_method(&mut a, Method::Name("main"), &State::default())
        .unwrap();
    for unit in [generic, specializing] {
        let mut b = unit.instantiate("Lights", inputs).unwrap();
        b.shade(&StateBlock::new()).unwrap();
        for var in &m.shaders[sid.index()].vars {
            let want = a.get(m, &var.name).unwrap();
            let got = b.get(&var.name).unwrap();
            assert!(
                values_match(want, &got, None),
                "{} (inputs {inputs:?}, specialized {}): interpreter {want:?}, JIT {got:?}",
                var.name,
                b.is_specialized()
            );
        }
    }
    m.shaders[sid.index()]
        .vars
        .iter()
        .map(|v| (v.name.clone(), a.get(m, &v.name).unwrap().clone()))
        .collect()
}

fn get<'a>(values: &'a [(String, Value)], name: &str) -> &'a Value {
    &values.iter().find(|(n, _)| n == name).unwrap().1
}

#[test]
fn count_of_locals_globals_and_parameters_agree_on_both_engines() {
    let (m, unit, _) = module();
    let interp = Interpreter::new(m).unwrap();
    for (function, args, want) in [
        ("local_count", vec![], 53),
        ("global_count", vec![], 44),
        ("case_label", vec![Value::Int(4)], 1),
        ("case_label", vec![Value::Int(3)], 0),
        ("sized_param", vec![floats(&[1.0, 2.0, 3.0])], 3),
        ("unsized_param", vec![], 7),
        ("unsized_param_of_global", vec![], 4),
        ("count_of", vec![floats(&[])], 0),
        ("count_of", vec![floats(&[1.0; 1])], 1),
        ("count_of", vec![floats(&[2.0; 300])], 300),
        ("struct_field_named_count", vec![], 9),
        ("array_of_structs_count", vec![], 10),
        ("count_does_not_evaluate", vec![], 30),
    ] {
        let fid = crate::support::function_id(m, function);
        let a = interp.call_function(fid, &args).unwrap().0;
        let b = unit.call_id(fid, &args, &StateBlock::new()).unwrap().0;
        assert_eq!(a, Value::Int(want), "{function}{args:?} on the interpreter");
        assert_eq!(b, Value::Int(want), "{function}{args:?} on the JIT");
    }
}

#[test]
fn unsized_inputs_bound_with_zero_one_and_many_elements() {
    let many: Vec<Value> = (0..50)
        .map(|i| light([i as f32, 1.0, -(i as f32)], 0.5))
        .collect();
    let many_total = (0..50).fold([0.0f32; 3], |t, i| {
        [t[0] + i as f32 * 0.5, t[1] + 0.5, t[2] - i as f32 * 0.5]
    });
    for (lights, n, total) in [
        (vec![], 0, [0.0, 0.0, 0.0]),
        (vec![light([1.0, 2.0, 3.0], 2.0)], 1, [2.0, 4.0, 6.0]),
        (
            vec![light([1.0, 0.0, 0.0], 1.0), light([0.0, 1.0, 0.0], 3.0)],
            2,
            [1.0, 3.0, 0.0],
        ),
        (many, 50, many_total),
    ] {
        let v = run(&[("lights", Value::Array(lights))]);
        assert_eq!(get(&v, "n_lights"), &Value::Int(n));
        let total = f3(total[0], total[1], total[2]);
        assert!(values_match(get(&v, "total"), &total, None), "{v:?}");
        // Passed on to a function taking `Light_info l[]`.
        assert!(values_match(get(&v, "total_passed"), &total, None), "{v:?}");
        // Reads before the first and past the last element give zero.
        assert_eq!(get(&v, "oob_light"), &f3(0.0, 0.0, 0.0));
    }
}

#[test]
fn defaults_are_used_while_unbound_and_empty_without_one() {
    let v = run(&[]);
    for (name, want) in [
        ("n_lights", Value::Int(0)),
        ("n_weights", Value::Int(2)),
        ("wsum", Value::Float(0.75)),
        ("n_dirs", Value::Int(0)),
        ("dir_sum", f3(0.0, 0.0, 0.0)),
        ("n_tints", Value::Int(3)),
        ("tint_sum", Value::Floats(vec![1.0, 0.5, 0.25, 3.0])),
        // `ids` defaults to the global constant array {3, 1, 4, 1, 5}.
        ("n_ids", Value::Int(5)),
        ("id_sum", Value::Int(3 + 2 + 12 + 4 + 25)),
        ("oob_weight", Value::Float(0.0)),
        ("oob_dir", f3(0.0, 0.0, 0.0)),
        // The sized struct-array input's `{...}` default: 2*(1,0,0) + 3*(0,1,0) + 2.
        ("fixed_sum", f3(4.0, 5.0, 2.0)),
    ] {
        assert_eq!(get(&v, name), &want, "{name}");
    }
    // A bound array replaces the default whatever its length.
    let v = run(&[
        ("weights", floats(&[1.0, 2.0, 3.0, 4.0, 5.0])),
        (
            "dirs",
            Value::Array(vec![f3(1.0, 2.0, 3.0), f3(0.5, 0.5, 0.5)]),
        ),
        ("tints", Value::Array(vec![])),
        ("ids", Value::Array(vec![Value::Int(7)])),
        (
            "fixed",
            Value::Array(vec![
                light([0.0, 0.0, 1.0], 1.0),
                light([1.0, 1.0, 1.0], 1.0),
            ]),
        ),
        ("extra", Value::Int(-5)),
    ]);
    for (name, want) in [
        ("n_weights", Value::Int(5)),
        ("wsum", Value::Float(15.0)),
        // weights[5 - 5] is in bounds now.
        ("oob_weight", Value::Float(1.0)),
        ("n_dirs", Value::Int(2)),
        ("dir_sum", f3(1.5, 2.5, 3.5)),
        ("n_tints", Value::Int(0)),
        ("tint_sum", Value::Floats(vec![0.0; 4])),
        ("n_ids", Value::Int(1)),
        ("id_sum", Value::Int(7)),
        ("fixed_sum", f3(3.0, 3.0, 4.0)),
    ] {
        assert_eq!(get(&v, name), &want, "{name}");
    }
}

#[test]
fn two_instances_of_one_unit_with_different_lengths() {
    let (_, unit, _) = module();
    let mut a = unit
        .instantiate("Lights", &[("weights", floats(&[1.0; 3]))])
        .unwrap();
    let b = unit
        .instantiate("Lights", &[("weights", floats(&[2.0; 1000]))])
        .unwrap();
    // A clone shares the elements; it must keep working after the original is gone.
    let mut c = b.clone();
    drop(b);
    for _ in 0..2 {
        a.shade(&StateBlock::new()).unwrap();
        c.shade(&StateBlock::new()).unwrap();
        assert_eq!(a.get("n_weights"), Some(Value::Int(3)));
        assert_eq!(a.get("wsum"), Some(Value::Float(3.0)));
        assert_eq!(c.get("n_weights"), Some(Value::Int(1000)));
        assert_eq!(c.get("wsum"), Some(Value::Float(2000.0)));
    }
    assert_eq!(c.get("weights"), Some(floats(&[2.0; 1000])));
}

#[test]
fn reflection_reports_unsized_inputs_with_their_element_type_and_default() {
    let (m, unit, _) = module();
    let info = unit
        .shaders()
        .into_iter()
        .find(|s| s.name == "Lights")
        .unwrap();
    let input = |name: &str| info.inputs.iter().find(|v| v.name == name).unwrap();
    let light = m
        .structs
        .iter()
        .position(|s| s.name == "Light_info")
        .unwrap();
    let light_ty = Type::Struct(StructId(light as u32));
    assert_eq!(input("lights").ty, Type::array(light_ty.clone(), None));
    assert_eq!(unit.type_name(&input("lights").ty), "Light_info[]");
    assert_eq!(input("lights").default, None);
    assert_eq!(input("weights").ty, Type::array(Type::FLOAT, None));
    assert_eq!(
        input("weights").default,
        Some(ConstValue::Composite(
            Type::array(Type::FLOAT, Some(2)),
            vec![ConstValue::Float(0.5), ConstValue::Float(0.25)]
        ))
    );
    assert_eq!(input("dirs").ty, Type::array(Type::FLOAT3, None));
    assert_eq!(input("tints").ty, Type::array(Type::Color, None));
    // A sized struct array's `{...}` default is folded too.
    let Some(ConstValue::Composite(ty, items)) = &input("fixed").default else {
        panic!("fixed: {:?}", input("fixed").default)
    };
    assert_eq!(*ty, Type::array(light_ty, Some(2)));
    assert_eq!(items.len(), 2);
    assert!(matches!(&items[1], ConstValue::Composite(_, f) if f[1] == ConstValue::Float(3.0)));
}

/// Instantiates `Lights` with `inputs` in both engines; both must fail with a message naming the
/// input and containing `needle`.
fn both_refuse(inputs: &[(&str, Value)], needle: &str) {
    let (m, unit, _) = module();
    let interp = Interpreter::new(m).unwrap();
    let a = interp
        .instantiate(m.find_shader("Lights").unwrap(), inputs)
        .err()
        .unwrap_or_else(|| panic!("interpreter accepted {inputs:?}"))
        .to_string();
    let b = match unit.instantiate("Lights", inputs) {
        Err(e @ CallError::BadArguments { .. }) => e.to_string(),
        Err(e) => panic!("JIT: unexpected error {e}"),
        Ok(_) => panic!("JIT accepted {inputs:?}"),
    };
    let input = inputs[0].0;
    for msg in [&a, &b] {
        assert!(
            msg.contains(&format!("`{input}`")) && msg.contains(needle),
            "{msg:?} should name `{input}` and say {needle:?}"
        );
    }
}

#[test]
fn binding_errors_name_the_input_and_the_element() {
    both_refuse(&[("weights", Value::Float(1.0))], "float[]");
    both_refuse(
        &[(
            "weights",
            Value::Array(vec![Value::Float(1.0), Value::Int(2)]),
        )],
        "element 1 must be a `float`",
    );
    both_refuse(
        &[(
            "lights",
            Value::Array(vec![light([1.0; 3], 1.0), f3(1.0, 2.0, 3.0)]),
        )],
        "element 1 must be a `Light_info`",
    );
    both_refuse(
        &[("dirs", Value::Array(vec![Value::Floats(vec![1.0, 2.0])]))],
        "element 0 must be a `float3`",
    );
    let too_many = metasl::ir::limits::MAX_ARRAY_LENGTH as usize + 1;
    both_refuse(
        &[("weights", floats(&vec![0.0; too_many]))],
        &format!("{too_many} elements given, at most 65536 fit"),
    );
}
