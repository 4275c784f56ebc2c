//! Programs at the front end's limits compile and run on a thread with a small (2 MiB) stack, in both
//! engines: the parser bounds nesting (`MAX_NESTING`) and sema bounds call chains (`MAX_CALL_DEPTH`), so
//! no pass can exhaust the stack; one level past either limit is a diagnostic.

use metasl_interp::Value;
use metasl_jit::{Engine, EngineConfig, Error};

fn on_small_stack(f: impl FnOnce() + Send + 'static) {
    std::thread::Builder::new()
        .stack_size(2 << 20)
        .spawn(f)
        .unwrap()
        .join()
        .unwrap();
}

fn nested(depth: usize) -> String {
    // Parentheses and the `+` chain both nest: `depth` pairs make about 2 * depth levels.
    format!(
        "float g(float x) {{ return {}x{}; }}",
        "(".repeat(depth),
        " + 1.0)".repeat(depth)
    )
}

fn chain(len: usize) -> String {
    let mut s = String::from("float f0(float x) { return x + 1.0; }\n");
    for i in 1..len {
        s.push_str(&format!(
            "float f{i}(float x) {{ return f{}(x) * 1.0 + 0.0; }}\n",
            i - 1
        ));
    }
    s
}

#[test]
fn deepest_accepted_expression_runs_in_both_engines() {
    on_small_stack(|| {
        let src = nested(95);
        let unit = Engine::new(EngineConfig::default())
            .unwrap()
            .compile(&src, "deep.msl")
            .unwrap();
        assert_eq!(
            unit.call("g", &[Value::Float(0.0)]).unwrap().0,
            Value::Float(95.0)
        );
        let interp = metasl_interp::Interpreter::new(unit.module()).unwrap();
        let f = unit.module().find_function("g").unwrap();
        assert_eq!(
            interp.call_function(f, &[Value::Float(0.0)]).unwrap().0,
            Value::Float(95.0)
        );
    });
}

#[test]
fn deepest_accepted_call_chain_runs_in_both_engines() {
    on_small_stack(|| {
        let src = chain(64);
        let unit = Engine::new(EngineConfig::default())
            .unwrap()
            .compile(&src, "chain.msl")
            .unwrap();
        assert_eq!(
            unit.call("f63", &[Value::Float(1.0)]).unwrap().0,
            Value::Float(2.0)
        );
        let interp = metasl_interp::Interpreter::new(unit.module()).unwrap();
        let f = unit.module().find_function("f63").unwrap();
        assert_eq!(
            interp.call_function(f, &[Value::Float(1.0)]).unwrap().0,
            Value::Float(2.0)
        );
    });
}

#[test]
fn one_level_past_the_limits_is_a_diagnostic() {
    on_small_stack(|| {
        let engine = Engine::new(EngineConfig::default()).unwrap();
        for (src, msg) in [
            (nested(150), "nesting is too deep"),
            (chain(65), "call chain too deep"),
        ] {
            match engine.compile(&src, "x.msl") {
                Err(Error::Compile { rendered, .. }) => {
                    assert!(rendered.contains(msg), "{rendered}")
                }
                Err(e) => panic!("unexpected error {e}"),
                Ok(_) => panic!("accepted a program past the limit"),
            }
        }
    });
}
