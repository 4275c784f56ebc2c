//! Dialect section 11 rules meeting each other, where each part's own module tests it alone: an
//! inherited per-point default, bare state names in an overriding method, an unsized input array
//! whose default reads the state, `.count` of an inherited unsized input, a macro and a
//! component-wise `?:` in a derived shader. Every program runs on the interpreter and on the JIT
//! (generic and specialised), every shader variable compared after each call
//! ([`run_both`](crate::dialect_names::run_both)).

use crate::dialect_names::{full_state, run_both};
use crate::support::compile_text;
use metasl::interp::{State, Value};
use metasl::ir::StateVar;

fn states() -> Vec<State> {
    (1..4).map(full_state).collect()
}

fn var(src: &str, v: &metasl::interp::Instance, name: &str) -> Value {
    let m = compile_text(src).expect("compiles");
    v.get(&m, name).expect("variable").clone()
}

#[test]
fn an_inherited_per_point_default_follows_the_state_in_the_derived_shader() {
    let src = r#"
        shader Base {
        input:
            float scale = 2;
            float3 n = normal * scale;
        output:
            float3 result;
            void main() { result = shade_n(); }
            float3 shade_n() { return n; }
        };
        shader Derived : Base {
            float3 shade_n() { return n + direction; }
        };
    "#;
    let states = states();
    let runs = run_both(src, "Derived", &[], &states);
    for (run, s) in runs.iter().zip(&states) {
        let (Value::Floats(nv), Value::Floats(dv)) =
            (s.get(StateVar::Normal), s.get(StateVar::Direction))
        else {
            panic!("float3 state")
        };
        let want: Vec<f32> = nv.iter().zip(dv).map(|(n, d)| n * 2.0 + d).collect();
        assert_eq!(var(src, run, "result"), Value::Floats(want));
    }
    // Bound, the input no longer follows the state.
    let bound = [("n", Value::Floats(vec![1.0, 2.0, 3.0]))];
    let runs = run_both(src, "Derived", &bound, &states);
    for (run, s) in runs.iter().zip(&states) {
        let Value::Floats(dv) = s.get(StateVar::Direction) else {
            panic!("float3 state")
        };
        let want: Vec<f32> = [1.0f32, 2.0, 3.0]
            .iter()
            .zip(dv)
            .map(|(n, d)| n + d)
            .collect();
        assert_eq!(var(src, run, "result"), Value::Floats(want));
    }
}

#[test]
fn unsized_inputs_inherited_and_with_state_defaults_agree() {
    let src = r#"
        #define OFFSET 0.5
        shader Base {
        input:
            float w[] = {ray_length, OFFSET, 2};
        output:
            float result;
            int n;
            void main() {
                result = 0;
                for (int i = 0; i < w.count; i++) result += w[i];
                n = w.count;
            }
        };
        shader Derived : Base {
        output:
            float3 picked;
            void main() {
                result = w.count > 2 ? w[0] : -1.0;
                n = w.count;
                picked = normal > float3(0.5) ? normal : float3(OFFSET);
            }
        };
    "#;
    let states = states();
    for shader in ["Base", "Derived"] {
        run_both(src, shader, &[], &states);
        run_both(
            src,
            shader,
            &[("w", Value::Array(vec![Value::Float(4.0)]))],
            &states,
        );
    }
    let runs = run_both(src, "Base", &[], &states);
    for (run, s) in runs.iter().zip(&states) {
        let Value::Float(len) = s.get(StateVar::RayLength) else {
            panic!("float state")
        };
        assert_eq!(var(src, run, "result"), Value::Float(len + 0.5 + 2.0));
        assert_eq!(var(src, run, "n"), Value::Int(3));
    }
}

#[test]
fn a_clone_reads_its_own_per_point_array_after_the_original_is_dropped() {
    let src = r#"
        shader S {
        input:
            float w[] = {ray_length, 2};
        output:
            float result;
            void main() { result = w[0] * w[1] + float(w.count); }
        };
    "#;
    let unit = crate::support::engine()
        .compile(src, "clone.msl")
        .unwrap_or_else(|e| panic!("{e}"));
    let original = unit.instantiate("S", &[]).unwrap();
    let mut clone = original.clone();
    drop(original);
    for len in [0.25f32, 3.0] {
        let mut state = State::default();
        state.set(StateVar::RayLength, Value::Float(len));
        let handle = std::thread::spawn({
            let mut c = clone.clone();
            let block = metasl::StateBlock::from_state(&state);
            move || {
                c.shade(&block).unwrap();
                (c.get("result"), c.get("w"))
            }
        });
        let (result, w) = handle.join().unwrap();
        assert_eq!(result, Some(Value::Float(len * 2.0 + 2.0)));
        assert_eq!(
            w,
            Some(Value::Array(vec![Value::Float(len), Value::Float(2.0)]))
        );
        clone
            .shade(&metasl::StateBlock::from_state(&state))
            .unwrap();
        assert_eq!(clone.get("result"), Some(Value::Float(len * 2.0 + 2.0)));
    }
}

/// A base of `methods` methods (about 40 tokens each) and `aliases` shaders derived from it.
fn many_derived(methods: usize, aliases: usize) -> String {
    let mut src = String::from(
        "shader Base {\ninput:\n  float a = ray_length;\noutput:\n  float r;\n  void main() { r = m0(a); }\n",
    );
    for i in 0..methods {
        src.push_str(&format!(
            "  float m{i}(float x) {{ float y = x; for (int k = 0; k < 4; k++) y = y * {i}.5 + normal.x; return y; }}\n"
        ));
    }
    src.push_str("};\n");
    for i in 0..aliases {
        src.push_str(&format!("shader D{i} : Base {{}};\n"));
    }
    src
}

#[test]
fn many_shaders_derived_from_a_large_base_are_refused_once_not_compiled() {
    // Each derived shader lowers its own copy of the base: a few hundred kilobytes of source
    // would otherwise cost gigabytes and minutes. One error, at the first shader over the bound.
    let err = compile_text(&many_derived(100, 2000)).expect_err("over the inheritance bound");
    assert_eq!(err.matches("error:").count(), 1, "{err}");
    assert!(err.contains("inherits too much"), "{err}");
    assert!(
        err.contains("the shaders derived after this one are not checked"),
        "{err}"
    );
    // What is charged is what is copied: a long chain of aliases of a small base compiles (its
    // own empty bodies add nothing), and so does a library-sized family of a large one.
    let mut chain = String::from("shader C0 { output: float r; void main() { r = 1; } };\n");
    for i in 1..3000 {
        chain.push_str(&format!("shader C{i} : C{} {{}};\n", i - 1));
    }
    compile_text(&chain).unwrap_or_else(|e| panic!("{e}"));
    compile_text(&many_derived(100, 20)).unwrap_or_else(|e| panic!("{e}"));
}

#[test]
fn an_unknown_base_lists_a_few_of_the_shaders_declared_before_it() {
    // The note named every shader declared before: quadratic output for a file of many such errors.
    let mut src = String::new();
    for i in 0..20 {
        src.push_str(&format!("shader S{i} {{}};\n"));
    }
    src.push_str("shader X : Nope {};\nshader Y : Later {};\nshader Later {};\n");
    let err = compile_text(&src).expect_err("unknown bases");
    assert!(
        err.contains(
            "the shaders declared before `X` are `S0`, `S1`, `S2`, `S3`, `S4`, `S5`, `S6`, `S7`, 12 more"
        ),
        "{err}"
    );
    // A base declared after its derived shader is still found and pointed at.
    assert!(err.contains("declared later here"), "{err}");
}

#[test]
fn names_a_derived_shader_adds_do_not_capture_the_inherited_bodies() {
    // Base's `main` reads the state `direction`, the built-in `PI`, the global `K` and calls the
    // global `g`; D declares inputs and methods of those names. The inherited `main` keeps Base's
    // meaning (it used to read D's inputs and call D's `g`), the override it calls sees D's names.
    let src = r#"
        const float K = 2;
        float g(float x) { return x + 1; }
        shader Base {
        output:
            float3 r; float p; float q; float s;
            void main() { r = direction; p = PI * K; q = g(2); s = extra(); }
            float extra() { return 0; }
        };
        shader D : Base {
        input:
            float3 direction = float3(1, 2, 3);
            float PI = 10;
            float K = 100;
            float g(float x) { return x * 100; }
            float g(int x) { return x * 1000; }
            float extra() { return direction.x + PI + K + g(2); }
        };
    "#;
    let states = states();
    let runs = run_both(src, "D", &[], &states);
    for (run, s) in runs.iter().zip(&states) {
        assert_eq!(&var(src, run, "r"), s.get(StateVar::Direction));
        assert_eq!(var(src, run, "p"), Value::Float(std::f32::consts::PI * 2.0));
        assert_eq!(var(src, run, "q"), Value::Float(3.0));
        assert_eq!(
            var(src, run, "s"),
            Value::Float(1.0 + 10.0 + 100.0 + 2000.0)
        );
    }
}

#[test]
fn an_inherited_body_sees_the_shader_as_the_base_that_declared_it_along_a_chain() {
    // C inherits A's `main` and B's `h` (through B): `main` and A's default see A's names (the
    // global `K`, the state `ray_length`, not B's input `K` nor C's enumerator `ray_length`); B's
    // `h` sees B's `K`.
    let src = r#"
        const float K = 2;
        shader A {
        input:
            float d = ray_length * K;
        output:
            float r; float s;
            void main() { r = K + ray_length + d; s = h(); }
            float h() { return 1; }
        };
        shader B : A {
        input:
            float K = 50;
            float h() { return K; }
        };
        shader C : B {
        input:
            enum Mode { ray_length };
            Mode m = ray_length;
            float K2 = 3;
        };
    "#;
    let states = states();
    for shader in ["B", "C"] {
        let runs = run_both(src, shader, &[], &states);
        for (run, st) in runs.iter().zip(&states) {
            let Value::Float(len) = st.get(StateVar::RayLength) else {
                panic!("float state")
            };
            assert_eq!(
                var(src, run, "r"),
                Value::Float(2.0 + len + len * 2.0),
                "{shader}"
            );
            assert_eq!(var(src, run, "s"), Value::Float(50.0), "{shader}");
        }
    }
}

#[test]
fn a_shader_scoped_ray_hides_the_built_in_only_in_its_shader_in_either_order() {
    // The built-in `Ray` is added on first use; a shader's own `Ray` used to remove it for the
    // shaders analysed after it ("expected `Ray`, found `Ray`"), or, declared after a use, was a
    // duplicate of it.
    let own = r#"
        shader S {
        input:
            struct Ray { int z; };
            Ray r;
        output:
            int k;
            void main() { Ray x; x.z = 4; k = x.z + r.z; }
        };
    "#;
    let builtin = r#"
        shader T {
        input:
            Ray r = Ray(position, direction);
        output:
            float3 o;
            void main() { Ray x = Ray(normal, r.direction); o = x.origin + x.direction; }
        };
    "#;
    let states = states();
    for src in [format!("{own}{builtin}"), format!("{builtin}{own}")] {
        for (run, s) in run_both(&src, "T", &[], &states).iter().zip(&states) {
            let (Value::Floats(nv), Value::Floats(dv)) =
                (s.get(StateVar::Normal), s.get(StateVar::Direction))
            else {
                panic!("float3 state")
            };
            let want: Vec<f32> = nv.iter().zip(dv).map(|(n, d)| n + d).collect();
            assert_eq!(var(&src, run, "o"), Value::Floats(want));
        }
        let runs = run_both(&src, "S", &[], &states);
        assert_eq!(var(&src, &runs[0], "k"), Value::Int(4));
    }
}

#[test]
fn many_unknown_names_stop_suggesting_after_a_hundred_diagnostics() {
    // Each suggestion scans every name in scope, and each body counted every diagnostic so far:
    // a file of many unknown names took quadratic time (40,000 of them: 20 s). Now the first
    // hundred diagnostics suggest, the later ones do not.
    let mut src = String::new();
    for i in 0..300 {
        src.push_str(&format!(
            "const float weight_{i} = 1;\nfloat fn{i}() {{ return weigth_{i}; }}\n"
        ));
    }
    let err = compile_text(&src).expect_err("unknown names");
    assert_eq!(err.matches("error: unknown name").count(), 300, "{err}");
    let suggestions = err.matches("did you mean").count();
    assert!(
        (90..=100).contains(&suggestions),
        "{suggestions} suggestions"
    );
}
