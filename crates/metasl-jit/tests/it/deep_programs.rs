//! Programs at the front end's limits compile and run on a thread with a small (2 MiB) stack, in both
//! engines: the parser bounds real nesting (`MAX_NESTING`) and sema bounds call chains
//! (`MAX_CALL_DEPTH`), so no pass can exhaust the stack; one level past either limit is a diagnostic.
//! Chains are not nesting: flat sums of 200 and 10,000 terms, a 2,000-branch `else if` chain, an
//! assignment to 500 targets and a shader summing 300 inputs in one expression make trees as deep as
//! they are long, which every pass after the parser handles by growing its stack on demand; both
//! engines agree on them bit for bit.

use metasl_interp::{Interpreter, Method, State, Value};
use metasl_jit::{Engine, EngineConfig, Error, StateBlock, Unit};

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

fn compile(src: &str) -> Unit {
    Engine::new(EngineConfig::default())
        .unwrap()
        .compile(src, "chain.msl")
        .unwrap_or_else(|e| panic!("{e}"))
}

/// `name(args)` on the JIT and the interpreter: the same value, which is returned.
fn both(unit: &Unit, name: &str, args: &[Value]) -> Value {
    let jit = unit.call(name, args).unwrap().0;
    let interp = Interpreter::new(unit.module()).unwrap();
    let f = unit.module().find_function(name).unwrap();
    let want = interp.call_function(f, args).unwrap().0;
    assert_eq!(jit, want, "{name}({args:?})");
    jit
}

/// `float sum(float x)` adding `terms` products `x * k` (k cycling through 1..7), left to right.
fn flat_sum(terms: usize) -> String {
    let body: Vec<String> = (0..terms).map(|i| format!("x * {}.0", i % 7 + 1)).collect();
    format!("float sum(float x) {{ return {}; }}", body.join(" + "))
}

#[test]
fn flat_sums_of_200_and_10000_terms_agree_in_both_engines() {
    on_small_stack(|| {
        for terms in [200, 10_000] {
            let unit = compile(&flat_sum(terms));
            // The IR's text form (`metaslc emit-ir`) recurses over the chain too.
            assert_eq!(
                metasl_ir::dump(unit.module()).matches(" + ").count(),
                terms - 1
            );
            for x in [0.0f32, 1.0, -0.37, 1.0e-3] {
                let got = both(&unit, "sum", &[Value::Float(x)]);
                // Each block of 7 terms adds 28 x.
                let exact = f64::from(x)
                    * (28.0 * (terms / 7) as f64 + ((terms % 7) * (terms % 7 + 1) / 2) as f64);
                let Value::Float(got) = got else {
                    panic!("a float")
                };
                assert!(
                    (f64::from(got) - exact).abs() <= 1e-3 * exact.abs().max(1.0),
                    "{terms}: {got} vs {exact}"
                );
            }
        }
    });
}

#[test]
fn an_else_if_chain_of_2000_branches_agrees_in_both_engines() {
    on_small_stack(|| {
        let mut src = String::from("float pick(int k) {\n    float r = -1.0;\n    ");
        for i in 0..2_000 {
            src.push_str(&format!("if (k == {i}) r = {i}.5;\n    else "));
        }
        src.push_str("r = 99999.0;\n    return r;\n}\n");
        let unit = compile(&src);
        for (k, want) in [
            (0, 0.5f32),
            (1, 1.5),
            (1_234, 1_234.5),
            (1_999, 1_999.5),
            (2_000, 99_999.0),
            (-3, 99_999.0),
        ] {
            assert_eq!(
                both(&unit, "pick", &[Value::Int(k)]),
                Value::Float(want),
                "k = {k}"
            );
        }
    });
}

#[test]
fn a_chained_assignment_to_500_targets_agrees_in_both_engines() {
    on_small_stack(|| {
        let names: Vec<String> = (0..500).map(|i| format!("a{i}")).collect();
        let src = format!(
            "float fill(float x) {{\n    float {};\n    {} = x * 2.0;\n    return a0 + a250 * 10.0 + a499 * 100.0;\n}}\n",
            names.join(", "),
            names.join(" = ")
        );
        let unit = compile(&src);
        assert_eq!(
            both(&unit, "fill", &[Value::Float(0.25)]),
            Value::Float(55.5)
        );
    });
}

#[test]
fn a_shader_summing_300_inputs_in_one_expression_agrees_in_both_engines() {
    on_small_stack(|| {
        let mut src = String::from("shader Mix {\n  input:\n");
        for i in 0..300 {
            src.push_str(&format!("    float in{i} = {}.25;\n", i % 5));
        }
        src.push_str("  output:\n    float total;\n  void main() {\n    total = ");
        let terms: Vec<String> = (0..300).map(|i| format!("in{i}")).collect();
        src.push_str(&terms.join(" + "));
        src.push_str(";\n  }\n};\n");
        let unit = compile(&src);
        let inputs = [("in7", Value::Float(100.0)), ("in299", Value::Float(-0.5))];
        let mut jit = unit.instantiate("Mix", &inputs).unwrap();
        jit.shade(&StateBlock::new()).unwrap();
        let m = unit.module();
        let interp = Interpreter::new(m).unwrap();
        let mut reference = interp
            .instantiate(m.find_shader("Mix").unwrap(), &inputs)
            .unwrap();
        interp
            .call_method(&mut reference, Method::Name("main"), &State::default())
            .unwrap();
        let got = jit.get("total").unwrap();
        assert_eq!(Some(&got), reference.get(m, "total"));
        // 60 of each of 0.25 .. 4.25 is 135 * 5 = 675; in7 (2.25) and in299 (4.25) replaced.
        assert_eq!(got, Value::Float(675.0 - 2.25 - 4.25 + 100.0 - 0.5));
    });
}

/// Chains of short-circuit operators (a branch per operator in compiled code) and of `?:` in the
/// `else` arm are chains too (`all_below(k)` is `k < 4001`).
#[test]
fn chains_of_logical_operators_and_conditionals_agree_in_both_engines() {
    on_small_stack(|| {
        let tests: Vec<String> = (0..2_000).map(|i| format!("k == {}", 3 * i)).collect();
        let arms: String = (0..1_000).map(|i| format!("k == {i} ? {i}.5 : ")).collect();
        let src = format!(
            "bool hit(int k) {{ return {}; }}\nbool all_below(int k) {{ return {}; }}\n\
             float arm(int k) {{ return {arms}-1.0; }}\n",
            tests.join(" || "),
            (0..2_000)
                .map(|i| format!("k < {}", 6_000 - i))
                .collect::<Vec<_>>()
                .join(" && "),
        );
        let unit = compile(&src);
        for (k, hit, below) in [
            (0, true, true),
            (3, true, true),
            (5_997, true, false),
            (4, false, true),
            (5_000, false, false),
            (-1, false, true),
            (4_000, false, true),
            (4_001, false, false),
        ] {
            assert_eq!(
                both(&unit, "hit", &[Value::Int(k)]),
                Value::Bool(hit),
                "hit({k})"
            );
            assert_eq!(
                both(&unit, "all_below", &[Value::Int(k)]),
                Value::Bool(below),
                "all_below({k})"
            );
        }
        for (k, want) in [(0, 0.5f32), (999, 999.5), (1_000, -1.0)] {
            assert_eq!(
                both(&unit, "arm", &[Value::Int(k)]),
                Value::Float(want),
                "arm({k})"
            );
        }
    });
}
