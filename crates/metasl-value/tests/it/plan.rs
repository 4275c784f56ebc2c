//! The instantiation plan on hand-built IR: what each kind of variable falls back to, which inputs
//! follow the state, how binding checks names, types and texture handles, and how a follow reads
//! the state. (The engines executing the plan are compared in the root tests, `tests/it/binding.rs`.)

use metasl_ir::builder::{FnBuilder, module, shader, shader_var};
use metasl_ir::{
    Annotation, ConstValue, FunctionId, FunctionKind, Module, Scalar, ShaderId, Span, StateVar,
    Stmt, TextureKind, Type, VarRole,
};
use metasl_runtime::{Sampler, Texture, TextureHandle, TextureStore};
use metasl_value::plan::{BindError, Fallback, Follow, ShaderPlan, Source, StateFollow};
use metasl_value::{Plan, State, Value};

fn to_state(args: &[&str]) -> Vec<Annotation> {
    vec![Annotation {
        name: "default_to_state".into(),
        args: args
            .iter()
            .map(|a| ConstValue::String(a.to_string()))
            .collect(),
        span: Span::default(),
    }]
}

/// `shader S` with one variable of each kind of fallback and follow; function 0 is the initialiser
/// of `n` (not folded).
fn sample_module() -> Module {
    let mut init = FnBuilder::new("S.n", Type::INT);
    init.f.kind = FunctionKind::Init;
    let seven = init.int(7);
    init.f.body = vec![Stmt::Return(Some(seven))];
    let mut m = module(vec![init.f]);
    let folded = |name: &str, ty: Type, cv: ConstValue| {
        let mut v = shader_var(name, ty, VarRole::Input, None);
        v.default_value = Some(cv);
        v
    };
    let annotated = |name: &str, ty: Type, role: VarRole, args: &[&str]| {
        let mut v = shader_var(name, ty, role, None);
        v.annotations = to_state(args);
        v
    };
    let tex2d = Type::Texture(TextureKind::Tex2D);
    m.shaders.push(shader(
        "S",
        vec![
            folded("k", Type::FLOAT, ConstValue::Float(0.5)),
            folded(
                "c",
                Type::FLOAT3,
                ConstValue::Composite(
                    Type::FLOAT3,
                    vec![
                        ConstValue::Float(1.0),
                        ConstValue::Float(2.0),
                        ConstValue::Float(3.0),
                    ],
                ),
            ),
            shader_var("n", Type::INT, VarRole::Input, Some(FunctionId(0))),
            folded("tex", tex2d.clone(), ConstValue::String("wood.png".into())),
            folded("empty", tex2d.clone(), ConstValue::String(String::new())),
            folded("flags", Type::BsdfComponents, ConstValue::Int(9)),
            shader_var("o", Type::FLOAT, VarRole::Output, None),
            annotated(
                "uv",
                Type::Vector(Scalar::Float, 2),
                VarRole::Input,
                &["texture_coordinate", "space"],
            ),
            folded("space", Type::INT, ConstValue::Int(1)),
            annotated("nrm", Type::FLOAT3, VarRole::Input, &["normal"]),
            annotated(
                "h",
                Type::Vector(Scalar::Half, 3),
                VarRole::Input,
                &["normal"],
            ),
            annotated("nope", Type::FLOAT, VarRole::Input, &["no_such_state"]),
            annotated("member", Type::FLOAT3, VarRole::Member, &["normal"]),
        ],
        Vec::new(),
    ));
    m
}

fn var<'a>(p: &'a ShaderPlan, name: &str) -> &'a metasl_value::plan::VarPlan {
    p.vars.iter().find(|v| v.name == name).unwrap()
}

#[test]
fn fallbacks_and_follows_come_from_the_ir() {
    let m = sample_module();
    let plan = Plan::new(&m);
    let p = plan.shader(ShaderId(0)).unwrap();
    assert_eq!(p.name, "S");
    assert_eq!(p.vars.len(), m.shaders[0].vars.len());
    assert_eq!(var(p, "k").fallback, Fallback::Constant(Value::Float(0.5)));
    assert_eq!(
        var(p, "c").fallback,
        Fallback::Constant(Value::Floats(vec![1.0, 2.0, 3.0]))
    );
    assert_eq!(var(p, "n").fallback, Fallback::Run(FunctionId(0)));
    assert_eq!(
        var(p, "tex").fallback,
        Fallback::TextureFile {
            file: "wood.png".into(),
            kind: TextureKind::Tex2D
        }
    );
    assert_eq!(
        var(p, "empty").fallback,
        Fallback::Zero,
        "an empty file name is unbound"
    );
    assert_eq!(
        var(p, "flags").fallback,
        Fallback::Constant(Value::BsdfComponents(9))
    );
    assert_eq!(var(p, "o").fallback, Fallback::Zero);

    let space = p.vars.iter().position(|v| v.name == "space").unwrap();
    assert_eq!(
        var(p, "uv").follow,
        Some(StateFollow {
            state: StateVar::TextureCoordinate,
            elements: Some((4, Some(space))),
            lanes: 2,
        })
    );
    assert_eq!(
        var(p, "nrm").follow,
        Some(StateFollow {
            state: StateVar::Normal,
            elements: None,
            lanes: 3,
        })
    );
    for name in ["h", "nope", "member", "k"] {
        assert_eq!(
            var(p, name).follow,
            None,
            "{name} does not follow the state"
        );
    }
}

#[test]
fn binding_checks_names_then_types_and_texture_handles() {
    let m = sample_module();
    let p = ShaderPlan::new(&m, ShaderId(0));
    let mut store = TextureStore::new();
    let texel = [0.25f32, 0.5, 0.75, 1.0];
    let h2d = store.insert(
        Texture::from_rgba32f(
            metasl_runtime::TextureKind::Tex2D,
            1,
            1,
            1,
            &texel,
            Sampler::default(),
        )
        .unwrap(),
    );
    let h1d = store.insert(
        Texture::from_rgba32f(
            metasl_runtime::TextureKind::Tex1D,
            1,
            1,
            1,
            &texel,
            Sampler::default(),
        )
        .unwrap(),
    );

    for name in ["nothing", "o", "member"] {
        assert_eq!(
            p.bind(&m, &[(name, Value::Float(1.0))], &store),
            Err(BindError::NotAnInput { name: name.into() })
        );
    }
    // Names are checked before types.
    assert_eq!(
        p.bind(
            &m,
            &[("k", Value::Int(1)), ("o", Value::Float(1.0))],
            &store
        ),
        Err(BindError::NotAnInput { name: "o".into() })
    );
    assert_eq!(
        p.bind(&m, &[("c", Value::Floats(vec![1.0, 2.0]))], &store),
        Err(BindError::WrongType {
            input: "c".into(),
            expected: "float3".into()
        })
    );
    assert!(matches!(
        p.bind(&m, &[("tex", Value::Texture(TextureHandle(9)))], &store),
        Err(BindError::BadTexture { input, .. }) if input == "tex"
    ));
    assert!(matches!(
        p.bind(&m, &[("tex", Value::Texture(h1d))], &store),
        Err(BindError::BadTexture { input, .. }) if input == "tex"
    ));

    let given = [
        ("tex", Value::Texture(h2d)),
        ("empty", Value::String("other.png".into())),
        ("k", Value::Float(-1.0)),
        ("nrm", Value::Floats(vec![0.0, 1.0, 0.0])),
        ("k", Value::Float(99.0)),
    ];
    let b = p.bind(&m, &given, &store).unwrap();
    let source = |name: &str| b.sources[p.vars.iter().position(|v| v.name == name).unwrap()];
    assert_eq!(source("tex"), Source::Given(&Value::Texture(h2d)));
    assert_eq!(
        source("empty"),
        Source::LoadTexture {
            file: "other.png",
            kind: TextureKind::Tex2D
        }
    );
    assert_eq!(
        source("k"),
        Source::Given(&Value::Float(-1.0)),
        "the first of a repeated name"
    );
    assert_eq!(source("n"), Source::Run(FunctionId(0)));
    assert_eq!(
        source("c"),
        Source::Constant(&Value::Floats(vec![1.0, 2.0, 3.0]))
    );
    assert_eq!(source("o"), Source::Zero);
    // `nrm` is bound, so only `uv` follows the state.
    let follows: Vec<&str> = b
        .follows
        .iter()
        .map(|(i, _)| p.vars[*i].name.as_str())
        .collect();
    assert_eq!(follows, ["uv"]);
    // The unbound handle is always accepted.
    assert!(
        p.bind(
            &m,
            &[("tex", Value::Texture(TextureHandle::UNBOUND))],
            &TextureStore::new()
        )
        .is_ok()
    );
}

#[test]
fn a_follow_takes_the_first_lanes_of_the_chosen_element() {
    let f = StateFollow {
        state: StateVar::TextureCoordinate,
        elements: Some((4, Some(0))),
        lanes: 2,
    };
    assert_eq!(f.resolve(3, Some(&Value::Int(2))).element, Some(2));
    assert_eq!(
        f.resolve(3, Some(&Value::Int(9))).element,
        Some(3),
        "clamped"
    );
    assert_eq!(
        f.resolve(3, Some(&Value::Int(-4))).element,
        Some(0),
        "clamped"
    );
    assert_eq!(f.resolve(3, None).element, Some(0));

    let mut state = State::default();
    state.set(
        StateVar::TextureCoordinate,
        Value::Array(
            (0..4)
                .map(|i| Value::Floats(vec![i as f32, 0.5, 7.0, 8.0]))
                .collect(),
        ),
    );
    let follow = f.resolve(3, Some(&Value::Int(2)));
    assert_eq!(
        follow,
        Follow {
            var: 3,
            state: StateVar::TextureCoordinate,
            element: Some(2),
            lanes: 2
        }
    );
    let mut uv = Value::Floats(vec![-1.0, -1.0]);
    follow.apply(&state, &mut uv);
    assert_eq!(uv, Value::Floats(vec![2.0, 0.5]));

    // A float4 input following the float3 normal keeps its last lane; a float takes the first.
    state.set(StateVar::Normal, Value::Floats(vec![0.0, 0.6, 0.8]));
    let normal = |lanes| Follow {
        var: 0,
        state: StateVar::Normal,
        element: None,
        lanes,
    };
    let mut v4 = Value::Floats(vec![9.0; 4]);
    normal(3).apply(&state, &mut v4);
    assert_eq!(v4, Value::Floats(vec![0.0, 0.6, 0.8, 9.0]));
    let mut x = Value::Float(9.0);
    normal(1).apply(&state, &mut x);
    assert_eq!(x, Value::Float(0.0));
}

#[test]
fn a_texture_default_file_is_read_through_string_constants() {
    let tex2d = Type::Texture(TextureKind::Tex2D);
    // fn 0: `const String NAME = "wood.png";`
    let mut name = FnBuilder::new("NAME", Type::String);
    name.f.kind = FunctionKind::Init;
    let lit = name.e(
        metasl_ir::Expr::Literal(metasl_ir::Literal::String("wood.png".into())),
        Type::String,
    );
    name.f.body = vec![Stmt::Return(Some(lit))];
    // fn 1: `texture2D a = NAME;`
    let mut a = FnBuilder::new("S.a", tex2d.clone());
    a.f.kind = FunctionKind::Init;
    let call = a.e(
        metasl_ir::Expr::Call {
            func: FunctionId(0),
            args: Vec::new(),
        },
        Type::String,
    );
    let conv = a.e(metasl_ir::Expr::Convert { arg: call }, tex2d.clone());
    a.f.body = vec![Stmt::Return(Some(conv))];
    // fn 2: `texture2D b = state::ray_type;`
    let mut b = FnBuilder::new("S.b", tex2d.clone());
    b.f.kind = FunctionKind::Init;
    let st = b.e(metasl_ir::Expr::State(StateVar::RayType), Type::String);
    let conv = b.e(metasl_ir::Expr::Convert { arg: st }, tex2d.clone());
    b.f.body = vec![Stmt::Return(Some(conv))];
    let mut m = module(vec![name.f, a.f, b.f]);
    m.shaders.push(shader(
        "S",
        vec![
            shader_var("a", tex2d.clone(), VarRole::Input, Some(FunctionId(1))),
            shader_var("b", tex2d.clone(), VarRole::Input, Some(FunctionId(2))),
            shader_var("c", tex2d, VarRole::Input, None),
        ],
        Vec::new(),
    ));
    let p = ShaderPlan::new(&m, ShaderId(0));
    assert_eq!(
        var(&p, "a").fallback,
        Fallback::TextureFile {
            file: "wood.png".into(),
            kind: TextureKind::Tex2D
        }
    );
    assert_eq!(var(&p, "b").fallback, Fallback::Run(FunctionId(2)));
    assert_eq!(var(&p, "c").fallback, Fallback::Zero);
}
