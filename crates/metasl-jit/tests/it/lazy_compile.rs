//! Global functions are compiled on their first call (shaders compile their methods eagerly): the first
//! call from several threads at once compiles once and every thread gets the right result; `compile_all`
//! compiles everything up front.

use metasl_interp::Value;
use metasl_jit::{Engine, EngineConfig};

const SOURCE: &str = r#"
float square(float x) { return x * x; }
float cube(float x) { return square(x) * x; }
shader S {
  output:
    float result;
  void main() { result = cube(2.0); }
};
"#;

#[test]
fn first_calls_from_many_threads_agree() {
    let unit = Engine::new(EngineConfig::default())
        .unwrap()
        .compile(SOURCE, "lazy.msl")
        .unwrap();
    std::thread::scope(|s| {
        let handles: Vec<_> = (0..6)
            .map(|t| {
                let unit = &unit;
                s.spawn(move || {
                    let x = t as f32 + 0.5;
                    let (v, _) = unit.call("cube", &[Value::Float(x)]).unwrap();
                    assert_eq!(v, Value::Float(x * x * x));
                })
            })
            .collect();
        for h in handles {
            h.join().unwrap();
        }
    });
    let mut inst = unit.instantiate("S", &[]).unwrap();
    inst.shade(&metasl_jit::StateBlock::new()).unwrap();
    assert_eq!(inst.get("result"), Some(Value::Float(8.0)));
}

#[test]
fn compile_all_compiles_every_global_function() {
    let unit = Engine::new(EngineConfig::default())
        .unwrap()
        .compile(SOURCE, "lazy.msl")
        .unwrap();
    unit.compile_all().unwrap();
    assert_eq!(
        unit.call("square", &[Value::Float(3.0)]).unwrap().0,
        Value::Float(9.0)
    );
}
