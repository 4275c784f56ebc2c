//! Dialect section 11 end to end on both engines: `#include`, object-like `#define`/`#undef` (in
//! arithmetic, across imported files, in input defaults and shader bodies), constructor-style
//! declarations and assignment as an expression. Every function is run by the interpreter and the
//! JIT (`support::compare_call`) and checked against the value the source means; shaders are
//! instantiated and shaded in both engines and their outputs compared.

use crate::support::{compare_call, engine, function_id, values_match};
use metasl::diagnostics::{Diagnostic, SourceMap, render};
use metasl::interp::{Interpreter, Method, State, Value};
use metasl::ir::Module;
use metasl::syntax::SourceLoader;
use metasl::{FrontendOptions, Source, StateBlock, compile};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// Source files served from memory.
struct Files(HashMap<PathBuf, String>);

impl SourceLoader for Files {
    fn read(&self, path: &Path) -> Result<Option<Vec<u8>>, String> {
        Ok(self.0.get(path).map(|t| t.clone().into_bytes()))
    }
}

/// Compiles `main` (named `main.msl`) with `files` beside it: the module, or the rendered diagnostics.
fn compile_with(main: &str, files: &[(&str, &str)]) -> Result<(Module, Vec<Diagnostic>), String> {
    let loader = Files(
        files
            .iter()
            .map(|(p, t)| (PathBuf::from(p), t.to_string()))
            .collect(),
    );
    let mut sources = SourceMap::new();
    let (module, diags) = compile(
        &mut sources,
        Source::Text(Path::new("main.msl"), main),
        &loader,
        &FrontendOptions::default(),
    );
    match module {
        Some(m) => Ok((m, diags)),
        None => Err(render(&sources, &diags)),
    }
}

/// Calls the float function `name` on each argument in both engines: they agree, and give `expect`.
fn check_floats(m: &Module, name: &str, args: &[f32], expect: impl Fn(f32) -> f32) {
    let interp = Interpreter::new(m).unwrap();
    let unit = engine().compile_module(m.clone()).unwrap();
    for &x in args {
        compare_call(m, &interp, &unit, name, &[Value::Float(x)], None, &[])
            .unwrap_or_else(|e| panic!("{e}"));
        let (got, _) = interp
            .call_function(function_id(m, name), &[Value::Float(x)])
            .unwrap();
        assert_eq!(got, Value::Float(expect(x)), "{name}({x})");
    }
}

#[test]
fn a_defined_constant_in_arithmetic_agrees_on_both_engines() {
    let src = "#define SCALE 2.5\n#define OFFSET (SCALE + 1.0)\n#define NEG -\n\
               float f(float x) { return x * SCALE + OFFSET; }\n\
               float g(float x) { return NEG x * SCALE; }\n\
               #undef SCALE\n#define SCALE 4.0\n\
               float h(float x) { return x * SCALE + OFFSET; }\n";
    let (m, diags) = compile_with(src, &[]).unwrap_or_else(|e| panic!("{e}"));
    assert!(diags.is_empty(), "{diags:?}");
    let args = [0.0, 1.0, -3.25, 1e6];
    check_floats(&m, "f", &args, |x| x * 2.5 + 3.5);
    check_floats(&m, "g", &args, |x| -x * 2.5);
    // OFFSET is expanded where it is used, with the SCALE in force there.
    check_floats(&m, "h", &args, |x| x * 4.0 + 5.0);
}

#[test]
fn an_included_headers_macros_serve_two_importing_files() {
    let common = "#define GAIN 3.0\n#define BIAS 0.5\n";
    let a = "#include \"common.msl\"\nfloat fa(float x) { return x * GAIN; }\n";
    let b = "#include <common.msl>\n#define BOTH (GAIN + BIAS)\nfloat fb(float x) { return x + BIAS; }\n";
    let main = "#include \"a.msl\"\n#include \"b.msl\"\nfloat fm(float x) { return fa(x) + fb(x) * BOTH; }\n";
    let (m, diags) = compile_with(main, &[("common.msl", common), ("a.msl", a), ("b.msl", b)])
        .unwrap_or_else(|e| panic!("{e}"));
    assert!(diags.is_empty(), "{diags:?}");
    let args = [0.0, 2.0, -1.5];
    check_floats(&m, "fa", &args, |x| x * 3.0);
    check_floats(&m, "fb", &args, |x| x + 0.5);
    check_floats(&m, "fm", &args, |x| x * 3.0 + (x + 0.5) * 3.5);
}

#[test]
fn macros_in_input_defaults_and_shader_bodies_agree_on_both_engines() {
    let src = r#"
#define GAIN 2.0
#define TINT float3(0.25, 0.5, 1.0)
#define EMPTY
shader Tinted {
  input:
    float gain = GAIN EMPTY;
    float3 tint = TINT * GAIN;
  output:
    float3 result;
  void main() {
    float3 t(tint);
    result = t * gain + TINT;
  }
};
"#;
    let (m, diags) = compile_with(src, &[]).unwrap_or_else(|e| panic!("{e}"));
    assert!(diags.is_empty(), "{diags:?}");
    let interp = Interpreter::new(&m).unwrap();
    let unit = engine().compile_module(m.clone()).unwrap();
    let sid = m.find_shader("Tinted").unwrap();
    let overrides: [&[(&str, Value)]; 2] = [&[], &[("gain", Value::Float(3.0))]];
    for inputs in overrides {
        let mut a = interp.instantiate(sid, inputs).unwrap();
        let mut b = unit.instantiate("Tinted", inputs).unwrap();
        interp
            .call_method(&mut a, Method::Name("main"), &State::default())
            .unwrap();
        b.shade(&StateBlock::new()).unwrap();
        let gain = if inputs.is_empty() { 2.0 } else { 3.0 };
        let want = Value::Floats(
            [0.25f32, 0.5, 1.0]
                .iter()
                .map(|c| c * 2.0 * gain + c)
                .collect(),
        );
        let got_i = a.get(&m, "result").unwrap().clone();
        let got_j = b.get("result").unwrap();
        assert_eq!(got_i, want, "interpreter, inputs {inputs:?}");
        assert!(
            values_match(&got_i, &got_j, None),
            "JIT {got_j:?}, interpreter {got_i:?}"
        );
    }
}

#[test]
fn constructor_style_declarations_mean_initialised_declarations() {
    let src = r#"
struct Pair { float a; float b; };
float f(float x) {
    float3 v(x, 2, 3);
    float a(1), b = 2, c(a + b * x);
    const float k(0.5);
    float sum(0);
    for (int i(0); i < 3; i++) { sum += v[i]; }
    Color col(v, 1);
    float3 w(x);
    Pair p(x, 4);
    return sum + a + b + c + k + col.a + w.y + p.b;
}
"#;
    let (m, diags) = compile_with(src, &[]).unwrap_or_else(|e| panic!("{e}"));
    assert!(diags.is_empty(), "{diags:?}");
    check_floats(&m, "f", &[0.0, 1.0, -2.0, 7.5], |x| {
        (x + 2.0 + 3.0) + 1.0 + 2.0 + (1.0 + 2.0 * x) + 0.5 + 1.0 + x + 4.0
    });
}

#[test]
fn assignment_is_an_expression_on_both_engines() {
    let src = r#"
float f(float x) {
    float b, e;
    b = e = x + 1;
    float c = (b = b * 2) + e;
    float d;
    d = c += 1;
    return b + e * 10 + c * 100 + d * 1000;
}
"#;
    let (m, diags) = compile_with(src, &[]).unwrap_or_else(|e| panic!("{e}"));
    assert!(diags.is_empty(), "{diags:?}");
    check_floats(&m, "f", &[0.0, 1.0, -3.0], |x| {
        let e = x + 1.0;
        let b = e * 2.0;
        let c = b + e + 1.0;
        b + e * 10.0 + c * 100.0 + c * 1000.0
    });
}

/// A semantic error about expanded tokens points at the macro's use and names its definition.
#[test]
fn a_semantic_error_inside_an_expansion_names_the_macro() {
    let err = compile_with(
        "#include \"lib.msl\"\nfloat f() {\n    return LIMIT;\n}\n",
        &[(
            "lib.msl",
            "// limits\n#define LIMIT undefined_limit * 2.0\n",
        )],
    )
    .expect_err("undefined name");
    assert!(err.starts_with("main.msl:3:12: error: "), "{err}");
    assert!(err.contains("undefined_limit"), "{err}");
    assert!(
        err.contains("= in the expansion of macro `LIMIT` defined at lib.msl:2"),
        "{err}"
    );
}

#[test]
fn refused_directives_stop_compilation_with_their_reason() {
    for (src, want) in [
        (
            "#define SQR(x) ((x) * (x))\n",
            "function-like macros are not supported",
        ),
        (
            "#ifdef X\n#endif\n",
            "`#ifdef`: conditional compilation is not supported",
        ),
        ("#pragma once\n", "unknown directive `#pragma`"),
    ] {
        let err =
            compile_with(&format!("{src}float f(float x) {{ return x; }}\n"), &[]).expect_err(src);
        assert!(err.starts_with("main.msl:1:1: error: "), "{err}");
        assert!(err.contains(want), "{src}: {err}");
    }
}
