//! Shader declarations of the shader-library dialect (dialect section 11) on both engines:
//! inheritance (inputs, outputs, members, defaults, overriding methods called directly and from a
//! base method, aliases, chains, a base imported with `#import`), annotations after the body and
//! `shader_type`, types declared in `input:` with enum inputs (reflection, defaults, binding), the
//! MetaSL 1.0 `brdf` block with its `Brdf` outputs, and the errors for what stays refused.
//!
//! Every run case instantiates its shader in the interpreter and the JIT, calls the listed methods
//! in order, and checks every listed output in both engines against the expected value.

use crate::support::values_match;
use metasl::diagnostics::{Severity, SourceMap, render};
use metasl::interp::{Interpreter, Method, State, Value};
use metasl::ir::{ConstValue, Module, ShaderKind, ShaderType};
use metasl::syntax::SourceLoader;
use metasl::{Engine, FrontendOptions, Source, StateBlock, compile};
use std::collections::HashMap;
use std::path::Path;

/// Serves imports from memory.
struct Files(HashMap<&'static str, &'static str>);

impl SourceLoader for Files {
    fn read(&self, path: &Path) -> Result<Option<Vec<u8>>, String> {
        let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("");
        Ok(self.0.get(name).map(|t| t.as_bytes().to_vec()))
    }
}

/// Compiles `main.msl` with `imports` available; the module or the rendered diagnostics, plus the
/// diagnostics themselves.
fn front(text: &str, imports: &[(&'static str, &'static str)]) -> (Option<Module>, String, usize) {
    let mut sources = SourceMap::new();
    let loader = Files(imports.iter().copied().collect());
    let (m, diags) = compile(
        &mut sources,
        Source::Text(Path::new("main.msl"), text),
        &loader,
        &FrontendOptions::default(),
    );
    let errors = diags
        .iter()
        .filter(|d| d.severity == Severity::Error)
        .count();
    (m, render(&sources, &diags), errors)
}

fn module(text: &str, imports: &[(&'static str, &'static str)]) -> Module {
    let (m, rendered, _) = front(text, imports);
    m.unwrap_or_else(|| panic!("does not compile:\n{rendered}"))
}

/// A base shader with inputs (one annotated), outputs, a member with a default, a method the derived
/// shaders override and a `main` that calls it; annotated after its body.
const BASE: &str = r#"
shader Base {
  input:
    float k = 2.0;
    Color tint = Color(1, 0.5, 0.25, 1) { display_name("Tint"); };
  output:
    float result;
    float twice;
    Color shade;
  member:
    float count = 10;
  float scale(float x) { return x * k; }
  void main() {
    count += 1.0;
    result = scale(1.0) + count;
    twice = twice_of(k);
    shade = tint * 0.5;
  }
  float twice_of(float x) { return 2.0 * x; }
} { shader_type("light"); description("base"); };
"#;

const DERIVED: &str = r#"
shader Derived : Base {
  input:
    float extra = 3.0;
  output:
    float sum;
  float scale(float x) { return x * k * 10.0; }
  void more() { sum = extra + k + count; }
} { description("derived"); };

shader Alias : Derived {};

shader Third : Derived {
  void main() { result = -1.0; sum = scale(2.0) + twice_of(1.0); }
} { shader_type("environment"); };
"#;

const IMPORTER: &str = r#"
#import "base.msl"
shader Imported : Base {
  float scale(float x) { return x + 100.0; }
};
"#;

const MODES: &str = r#"
shader Modes {
  input:
    enum Mode { mode_a, mode_b = 5, mode_c };
    struct Pair { float a; float b; };
    typedef Pair Couple;
    Mode mode = mode_b;
    float w = 1.0;
  output:
    float result;
    int code;
  Couple make() { Pair p; p.a = w; p.b = 2.0 * w; return p; }
  void main() {
    Pair p = make();
    code = int(mode);
    switch (mode) {
      case mode_a: result = p.a; break;
      case mode_b: result = p.b; break;
      default: result = p.a + p.b;
    }
  }
};

shader Modes2 : Modes {
  input:
    Mode second = mode_c;
  output:
    int second_code;
  void main2() { second_code = int(second) + int(mode_a); }
};
"#;

/// A struct input declared and defaulted in `input:`, and an override whose parameters have the
/// shader's own types.
const PAIRS: &str = r#"
shader Pairs {
  input:
    struct Pair { float a; float b; };
    enum Pick { pick_a, pick_b };
    Pair p = Pair(1.0, 2.0);
    Pick which = pick_b;
  output:
    float r;
  float f(Pair q, Pick k) { return k == pick_a ? q.a : q.b; }
  void main() { r = f(p, which); }
};
shader Pairs10 : Pairs {
  float f(Pair q, Pick k) { return 10.0 * (k == pick_a ? q.b : q.a); }
};
"#;

const BRDF: &str = r#"
brdf Phong10 {
  input:
    Color diffuse = Color(0.5, 0.25, 1, 1) { display_name("Diffuse"); };
    float shininess = 20.0;
  output:
    Brdf result { brdf_type("phong"); display_name("Result"); };
    Color preview_result;
    float spec;
  void main() {
    preview_result = diffuse * 0.5;
    spec = shininess / 10.0;
  }
} { description("MetaSL 1.0 phong"); };

brdf Phong11 : Phong10 {
  output:
    Brdf extra { brdf_type("lambert"); };
    float doubled;
  void main() { preview_result = diffuse; doubled = shininess * 2.0; }
};
"#;

/// One run: a source (with imports), a shader, bound inputs, the methods to call in order and the
/// expected outputs afterwards.
struct Run {
    what: &'static str,
    src: &'static [&'static str],
    imports: &'static [(&'static str, &'static str)],
    shader: &'static str,
    inputs: Vec<(&'static str, Value)>,
    calls: &'static [&'static str],
    expect: Vec<(&'static str, Value)>,
}

fn color(c: [f32; 4]) -> Value {
    Value::Floats(c.to_vec())
}

fn runs() -> Vec<Run> {
    let f = Value::Float;
    vec![
        Run {
            what: "the base alone: its own scale",
            src: &[BASE],
            imports: &[],
            shader: "Base",
            inputs: vec![],
            calls: &["main"],
            expect: vec![
                ("result", f(2.0 + 11.0)),
                ("twice", f(4.0)),
                ("count", f(11.0)),
                ("shade", color([0.5, 0.25, 0.125, 0.5])),
            ],
        },
        Run {
            what: "derived: inherited main calls the overriding scale; own method reads inherited member",
            src: &[BASE, DERIVED],
            imports: &[],
            shader: "Derived",
            inputs: vec![],
            calls: &["main", "more"],
            expect: vec![
                ("result", f(20.0 + 11.0)),
                ("twice", f(4.0)),
                ("count", f(11.0)),
                ("sum", f(3.0 + 2.0 + 11.0)),
                ("shade", color([0.5, 0.25, 0.125, 0.5])),
            ],
        },
        Run {
            what: "derived with inherited and own inputs bound",
            src: &[BASE, DERIVED],
            imports: &[],
            shader: "Derived",
            inputs: vec![
                ("k", f(0.5)),
                ("extra", f(-1.0)),
                ("tint", color([1.0, 1.0, 1.0, 1.0])),
            ],
            calls: &["main", "more"],
            expect: vec![
                ("result", f(5.0 + 11.0)),
                ("twice", f(1.0)),
                ("sum", f(-1.0 + 0.5 + 11.0)),
                ("shade", color([0.5, 0.5, 0.5, 0.5])),
            ],
        },
        Run {
            what: "alias: `Alias : Derived {}` is Derived",
            src: &[BASE, DERIVED],
            imports: &[],
            shader: "Alias",
            inputs: vec![],
            calls: &["main", "more"],
            expect: vec![("result", f(31.0)), ("twice", f(4.0)), ("sum", f(16.0))],
        },
        Run {
            what: "chain: Third : Derived : Base overrides main, calls Derived's scale and Base's twice_of",
            src: &[BASE, DERIVED],
            imports: &[],
            shader: "Third",
            inputs: vec![("k", f(3.0))],
            calls: &["main"],
            expect: vec![
                ("result", f(-1.0)),
                ("sum", f(2.0 * 3.0 * 10.0 + 2.0)),
                ("twice", f(0.0)),
                ("count", f(10.0)),
            ],
        },
        Run {
            what: "a base imported with #import",
            src: &[IMPORTER],
            imports: &[("base.msl", BASE)],
            shader: "Imported",
            inputs: vec![],
            calls: &["main"],
            expect: vec![("result", f(101.0 + 11.0)), ("twice", f(4.0))],
        },
        Run {
            what: "enum input: its enumerator default, struct and typedef declared in input:",
            src: &[MODES],
            imports: &[],
            shader: "Modes",
            inputs: vec![("w", f(1.5))],
            calls: &["main"],
            expect: vec![("result", f(3.0)), ("code", Value::Int(5))],
        },
        Run {
            what: "enum input bound by the host to mode_a (Value::Int 0)",
            src: &[MODES],
            imports: &[],
            shader: "Modes",
            inputs: vec![("mode", Value::Int(0)), ("w", f(1.5))],
            calls: &["main"],
            expect: vec![("result", f(1.5)), ("code", Value::Int(0))],
        },
        Run {
            what: "enum input bound to mode_c (Value::Int 6)",
            src: &[MODES],
            imports: &[],
            shader: "Modes",
            inputs: vec![("mode", Value::Int(6))],
            calls: &["main"],
            expect: vec![("result", f(3.0)), ("code", Value::Int(6))],
        },
        Run {
            what: "enum input bound to an int that is no enumerator: the switch takes default",
            src: &[MODES],
            imports: &[],
            shader: "Modes",
            inputs: vec![("mode", Value::Int(42)), ("w", f(2.0))],
            calls: &["main"],
            expect: vec![("result", f(6.0)), ("code", Value::Int(42))],
        },
        Run {
            what: "a derived shader sees its base's enum and enumerators",
            src: &[MODES],
            imports: &[],
            shader: "Modes2",
            inputs: vec![],
            calls: &["main", "main2"],
            expect: vec![
                ("code", Value::Int(5)),
                ("second_code", Value::Int(6)),
                ("result", f(2.0)),
            ],
        },
        Run {
            what: "a struct input declared in input: with its default",
            src: &[PAIRS],
            imports: &[],
            shader: "Pairs",
            inputs: vec![],
            calls: &["main"],
            expect: vec![("r", f(2.0))],
        },
        Run {
            what: "a struct input bound by the host, an override with the shader's types",
            src: &[PAIRS],
            imports: &[],
            shader: "Pairs10",
            inputs: vec![
                ("p", Value::Struct(vec![f(3.0), f(4.0)])),
                ("which", Value::Int(0)),
            ],
            calls: &["main"],
            expect: vec![("r", f(40.0))],
        },
        Run {
            what: "a derived brdf block overrides main",
            src: &[BRDF],
            imports: &[],
            shader: "Phong11",
            inputs: vec![],
            calls: &["main"],
            expect: vec![
                ("preview_result", color([0.5, 0.25, 1.0, 1.0])),
                ("doubled", f(40.0)),
                ("spec", f(0.0)),
            ],
        },
        Run {
            what: "brdf block: the outputs other than the Brdf one are computed",
            src: &[BRDF],
            imports: &[],
            shader: "Phong10",
            inputs: vec![("shininess", f(5.0))],
            calls: &["main"],
            expect: vec![
                ("preview_result", color([0.25, 0.125, 0.5, 0.5])),
                ("spec", f(0.5)),
            ],
        },
    ]
}

fn source(parts: &[&str]) -> String {
    parts.concat()
}

#[test]
fn inheritance_enum_inputs_and_brdf_blocks_run_alike_on_both_engines() {
    let engine = Engine::new(Default::default()).unwrap();
    for run in runs() {
        let text = source(run.src);
        let m = module(&text, run.imports);
        let interp = Interpreter::new(&m).unwrap();
        let unit = engine.compile_module(m.clone()).unwrap();
        let sid = m
            .find_shader(run.shader)
            .unwrap_or_else(|| panic!("{}: no shader {}", run.what, run.shader));
        let mut a = interp.instantiate(sid, &run.inputs).unwrap();
        let mut b = unit.instantiate(run.shader, &run.inputs).unwrap();
        let state = State::default();
        for call in run.calls {
            interp
                .call_method(&mut a, Method::Name(call), &state)
                .unwrap_or_else(|e| panic!("{}: interpreter {call}: {e}", run.what));
            b.call_method(call, &[], &StateBlock::from_state(&state))
                .unwrap_or_else(|e| panic!("{}: JIT {call}: {e}", run.what));
        }
        for (name, want) in &run.expect {
            let ia = a
                .get(&m, name)
                .unwrap_or_else(|| panic!("{}: no {name}", run.what));
            let jb = b.get(name).unwrap();
            assert!(
                values_match(ia, want, None),
                "{}: interpreter {name} = {ia:?}, expected {want:?}",
                run.what
            );
            assert!(
                values_match(&jb, want, None),
                "{}: JIT {name} = {jb:?}, expected {want:?}",
                run.what
            );
        }
    }
}

#[test]
fn reflection_shows_inherited_variables_annotations_and_shader_types() {
    let engine = Engine::new(Default::default()).unwrap();
    let unit = engine
        .compile_module(module(&source(&[BASE, DERIVED]), &[]))
        .unwrap();
    let shaders = unit.shaders();
    let get = |n: &str| shaders.iter().find(|s| s.name == n).unwrap();
    let names = |v: &[metasl::jit::VarInfo]| v.iter().map(|x| x.name.clone()).collect::<Vec<_>>();

    let base = get("Base");
    assert_eq!(base.shader_type, ShaderType::Light);
    assert_eq!(base.base, None);

    let d = get("Derived");
    assert_eq!(d.base.as_deref(), Some("Base"));
    assert_eq!(names(&d.inputs), ["k", "tint", "extra"]);
    assert_eq!(names(&d.outputs), ["result", "twice", "shade", "sum"]);
    assert_eq!(names(&d.members), ["count"]);
    assert_eq!(d.inputs[0].default, Some(ConstValue::Float(2.0)));
    assert_eq!(d.inputs[1].annotations[0].name, "display_name");
    assert_eq!(
        d.inputs[1].annotations[0].args,
        [ConstValue::String("Tint".into())]
    );
    // Inherited `shader_type`; `description` replaced by its own.
    assert_eq!(d.shader_type, ShaderType::Light);
    let anns: Vec<(String, Vec<ConstValue>)> = d
        .annotations
        .iter()
        .map(|a| (a.name.clone(), a.args.clone()))
        .collect();
    assert_eq!(
        anns,
        [
            (
                "shader_type".to_string(),
                vec![ConstValue::String("light".into())]
            ),
            (
                "description".to_string(),
                vec![ConstValue::String("derived".into())]
            ),
        ]
    );
    // The override takes its base method's place; no method appears twice.
    let methods: Vec<String> = d.methods.iter().map(|f| f.name.clone()).collect();
    assert_eq!(methods, ["scale", "main", "twice_of", "more"]);

    let alias = get("Alias");
    assert_eq!(names(&alias.inputs), names(&d.inputs));
    assert_eq!(names(&alias.outputs), names(&d.outputs));
    assert_eq!(alias.shader_type, ShaderType::Light);

    let third = get("Third");
    assert_eq!(third.shader_type, ShaderType::Environment);
    assert_eq!(third.base.as_deref(), Some("Derived"));
    assert_eq!(third.methods.len(), 4);
}

#[test]
fn every_shader_type_is_reflected_and_the_default_is_surface() {
    let engine = Engine::new(Default::default()).unwrap();
    for t in ShaderType::ALL {
        let text = format!(
            "shader S {{ output: float r; void main() {{ r = 1.0; }} }} {{ shader_type(\"{}\"); }};\nshader Plain {{ }};",
            t.name()
        );
        let unit = engine.compile_module(module(&text, &[])).unwrap();
        let shaders = unit.shaders();
        assert_eq!(shaders[0].shader_type, t, "{}", t.name());
        assert_eq!(shaders[1].shader_type, ShaderType::Surface);
    }
}

#[test]
fn enum_inputs_are_reflected_with_their_enumerators_and_default() {
    let engine = Engine::new(Default::default()).unwrap();
    let unit = engine.compile_module(module(MODES, &[])).unwrap();
    let shaders = unit.shaders();
    let modes = &shaders[0];
    // Types declared in `input:` are not inputs.
    let inputs: Vec<&str> = modes.inputs.iter().map(|v| v.name.as_str()).collect();
    assert_eq!(inputs, ["mode", "w"]);
    let mode = &modes.inputs[0];
    assert_eq!(unit.type_name(&mode.ty), "Mode");
    let e = mode.enum_type.as_ref().expect("an enum input");
    assert_eq!(e.name, "Mode");
    assert_eq!(
        e.enumerators,
        [
            ("mode_a".to_string(), 0),
            ("mode_b".to_string(), 5),
            ("mode_c".to_string(), 6)
        ]
    );
    assert_eq!(mode.default, Some(ConstValue::Int(5)));
    assert_eq!(mode.default_enumerator(), Some("mode_b"));
    assert_eq!(modes.inputs[1].enum_type, None);
    let second = &shaders[1].inputs[2];
    assert_eq!(second.name, "second");
    assert_eq!(second.default_enumerator(), Some("mode_c"));
    // The text form takes an enumerator's name.
    let m = module(MODES, &[]);
    assert_eq!(
        metasl::interp::parse_value("mode_c", &mode.ty, &m).ok(),
        Some(Value::Int(6))
    );
}

#[test]
fn an_enum_input_bound_with_a_value_of_another_type_is_refused_by_both_engines() {
    let m = module(MODES, &[]);
    let interp = Interpreter::new(&m).unwrap();
    let unit = Engine::new(Default::default())
        .unwrap()
        .compile_module(m.clone())
        .unwrap();
    let sid = m.find_shader("Modes").unwrap();
    for bad in [
        Value::Float(1.0),
        Value::Bool(true),
        Value::String("mode_a".into()),
    ] {
        let inputs = [("mode", bad.clone())];
        assert!(
            interp.instantiate(sid, &inputs).is_err(),
            "interpreter took {bad:?}"
        );
        assert!(
            unit.instantiate("Modes", &inputs).is_err(),
            "JIT took {bad:?}"
        );
    }
}

#[test]
fn brdf_outputs_are_reflected_with_their_brdf_type() {
    let engine = Engine::new(Default::default()).unwrap();
    let unit = engine.compile_module(module(BRDF, &[])).unwrap();
    let s = &unit.shaders()[0];
    assert_eq!(s.kind, ShaderKind::Brdf);
    assert_eq!(s.brdf_outputs.len(), 1);
    assert_eq!(s.brdf_outputs[0].name, "result");
    assert_eq!(s.brdf_outputs[0].brdf_type, "phong");
    let anns: Vec<&str> = s.brdf_outputs[0]
        .annotations
        .iter()
        .map(|a| a.name.as_str())
        .collect();
    assert_eq!(anns, ["brdf_type", "display_name"]);
    let outputs: Vec<&str> = s.outputs.iter().map(|v| v.name.as_str()).collect();
    assert_eq!(outputs, ["preview_result", "spec"]);
    assert_eq!(s.annotations[0].name, "description");
    // A derived brdf block inherits the Brdf outputs and adds its own.
    let d = &unit.shaders()[1];
    let brdfs: Vec<(&str, &str)> = d
        .brdf_outputs
        .iter()
        .map(|o| (o.name.as_str(), o.brdf_type.as_str()))
        .collect();
    assert_eq!(brdfs, [("result", "phong"), ("extra", "lambert")]);
    let outputs: Vec<&str> = d.outputs.iter().map(|v| v.name.as_str()).collect();
    assert_eq!(outputs, ["preview_result", "spec", "doubled"]);
}

/// Sources that must be refused: each with the number of errors it gives and what the first says.
const REFUSED: &[(&str, &str, usize, &[&str])] = &[
    (
        "unknown base",
        "shader A { };\nshader Q { };\nshader B : Nope { };",
        1,
        &[
            "unknown base shader `Nope`",
            "the shaders declared before `B` are `A`, `Q`",
        ],
    ),
    (
        "base with no shader before",
        "shader B : Nope { };",
        1,
        &[
            "unknown base shader `Nope`",
            "no shader is declared before `B`",
        ],
    ),
    (
        "base declared later",
        "shader B : A { };\nshader A { };",
        1,
        &["unknown base shader `A`", "declared later here"],
    ),
    (
        "a shader deriving from itself",
        "shader A : A { };",
        1,
        &[
            "unknown base shader `A`",
            "a shader cannot derive from itself",
        ],
    ),
    (
        "bsdf deriving from a shader",
        "shader A { };\nbsdf B : A { };",
        1,
        &["`A` is a shader, so the bsdf `B` cannot derive from it"],
    ),
    (
        "a redeclared inherited variable",
        "shader A { input: float k = 1.0; };\nshader B : A { output: float k; };",
        1,
        &[
            "`k` is already declared by base shader `A`",
            "declared in `A` here",
        ],
    ),
    (
        "an override with another return type",
        "shader A { float f(float x) { return x; } };\nshader B : A { int f(float x) { return 1; } };",
        1,
        &["`f` overrides the method of base shader `A` but returns `int`, not `float`"],
    ),
    (
        "an unknown shader type",
        "shader A { } { shader_type(\"material\"); };",
        1,
        &[
            "unknown shader type \"material\"",
            "\"surface\", \"light\", \"environment\", \"volume\", \"displace\", \"lens\"",
        ],
    ),
    (
        "shader_type without a string",
        "shader A { } { shader_type(3); };",
        1,
        &["`shader_type` takes one string"],
    ),
    (
        "a brdf block with a MetaSL 1.2 bsdf method: one error",
        r#"brdf Old {
  input: Color c = Color(1);
  output: Brdf result { brdf_type("phong"); };
  Bsdf_components sample(float3 fixed, inout float3 sampled, inout Spectrum weight) {
    return bsdf_invalid_sample(sampled, weight, not_a_name);
  }
  Spectrum eval(float3 a, float3 b) { return undefined_thing; }
};"#,
        1,
        &[
            "`brdf` block `Old` declares the method `sample`, which only a MetaSL 1.2 `bsdf` has",
            "write `bsdf Old { ... };`",
        ],
    ),
    (
        "a method using a Brdf output",
        "brdf P { output: Brdf result { brdf_type(\"phong\"); }; Color c; void main() { c = result; } };",
        1,
        &["`result` is a `Brdf` output, which a method cannot read or write"],
    ),
    (
        "a Brdf output without brdf_type",
        "brdf P { output: Brdf result; };",
        1,
        &["the `Brdf` output `result` needs a `brdf_type` annotation"],
    ),
    (
        "a Brdf local",
        "float f() { Brdf b; return 0.0; }",
        1,
        &["`Brdf` is an output type only"],
    ),
    (
        "a Brdf input",
        "brdf P { input: Brdf b { brdf_type(\"phong\"); }; };",
        1,
        &["`b` cannot have type `Brdf` here"],
    ),
    (
        "a shader's enum in a global function",
        "shader A { input: enum Mode { m_a, m_b }; Mode m = m_b; };\nint f() { return int(m_a); }\nvoid g() { Mode x; }",
        2,
        &["unknown type `Mode`", "unknown name `m_a`"],
    ),
    (
        "a shader type named as a global one",
        "struct P { float a; };\nshader A { input: struct P { float b; }; };",
        1,
        &["duplicate declaration of type `P`"],
    ),
    (
        "a shader's struct that contains itself",
        "shader A { input: struct P { float a; P inner; }; };",
        1,
        &["struct `P` contains itself"],
    ),
    (
        "a shader's type declared twice, once by the base",
        "shader A { input: enum Mode { m_a }; };\nshader B : A { input: struct Mode { float a; }; };",
        1,
        &["duplicate declaration of type `Mode`"],
    ),
    (
        "a shader's enum in another shader",
        "shader A { input: enum Mode { m_a }; };\nshader B { input: Mode m; };",
        1,
        &["unknown type `Mode`"],
    ),
];

#[test]
fn refused_declarations_name_the_construct_and_what_to_write() {
    for (what, text, count, wants) in REFUSED {
        let (m, rendered, errors) = front(text, &[]);
        assert!(m.is_none(), "{what}: accepted");
        assert_eq!(errors, *count, "{what}: {errors} errors:\n{rendered}");
        for want in *wants {
            assert!(
                rendered.contains(want),
                "{what}: no `{want}` in:\n{rendered}"
            );
        }
    }
}

#[test]
fn a_derived_shader_with_errors_in_inherited_code_reports_them_once() {
    let (m, rendered, errors) = front(
        "shader A { output: float r; void main() { r = nope; } };\nshader B : A { };\nshader C : B { };",
        &[],
    );
    assert!(m.is_none());
    assert_eq!(errors, 1, "{rendered}");
}

#[test]
fn constructs_a_shader_body_does_not_understand_are_errors_not_skipped() {
    // Each of these would leave the shader without the construct if it were skipped silently.
    for text in [
        "shader S { input: static float x; output: float r; void main() { r = 1.0; } };",
        "shader S { output: float r; operator+(float a) { } void main() { r = 1.0; } };",
        "shader S { output: float r; 3; void main() { r = 1.0; } };",
        "shader S { output: float r; void main() { r = 1.0; } void (int a) { } };",
    ] {
        let (m, rendered, errors) = front(text, &[]);
        assert!(m.is_none() && errors >= 1, "accepted: {text}\n{rendered}");
    }
}
