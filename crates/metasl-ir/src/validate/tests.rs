//! Hand-built modules: one valid baseline, then one defect at a time, each of which must be rejected.

use super::*;
use crate::builder::{module, shader, shader_var};
use crate::expr::{Axis, ExprNode, SwitchCase};
use crate::ids::{LocalId, ShaderVarId};
use crate::module::{StructDef, VarRole};
use crate::state::StateVar;
use metasl_diagnostics::Span;

/// A function under construction.
type F = crate::builder::FnBuilder;

/// `float f(float x) { float3 v; v.xy = float2(x); return sin(x) + v.y; }`
fn baseline() -> F {
    let mut f = F::new("f", Type::FLOAT);
    let x = f.param(Type::FLOAT, ParamMode::In);
    let v = f.local(Type::FLOAT3);
    let lx = f.load_as(x, Type::FLOAT);
    let splat = f.e(Expr::Convert { arg: lx }, Type::FLOAT2);
    let assign = f.e(
        Expr::Assign {
            place: Place {
                root: PlaceRoot::Local(v),
                path: vec![Projection::Swizzle(vec![0, 1])],
            },
            op: None,
            value: splat,
        },
        Type::FLOAT2,
    );
    let lx2 = f.load_as(x, Type::FLOAT);
    let s = f.e(
        Expr::Builtin {
            func: Builtin::Sin,
            args: vec![Arg::Value(lx2)],
        },
        Type::FLOAT,
    );
    let lv = f.load_as(v, Type::FLOAT3);
    let y = f.e(
        Expr::Swizzle {
            base: lv,
            lanes: vec![1],
        },
        Type::FLOAT,
    );
    let sum = f.e(
        Expr::Binary {
            op: BinaryOp::Add,
            lhs: s,
            rhs: y,
        },
        Type::FLOAT,
    );
    f.f.body = vec![
        Stmt::Init {
            local: v,
            value: None,
        },
        Stmt::Expr(assign),
        Stmt::Return(Some(sum)),
    ];
    f
}

fn rejects(m: &Module, needle: &str) {
    let err = validate(m).expect_err("module must be rejected");
    assert!(
        err.to_string().contains(needle),
        "error `{err}` does not mention `{needle}`"
    );
}

#[test]
fn baseline_is_valid() {
    validate(&module(vec![baseline().f])).unwrap();
}

#[test]
fn out_of_range_ids() {
    let mut f = baseline();
    f.f.body.push(Stmt::Expr(ExprId(999)));
    rejects(&module(vec![f.f]), "out of range");

    let mut f = baseline();
    f.f.exprs[0].kind = Expr::Load(Place::local(LocalId(77)));
    rejects(&module(vec![f.f]), "local id 77");

    let mut f = baseline();
    f.f.exprs[0].ty = Type::Struct(crate::ids::StructId(3));
    rejects(&module(vec![f.f]), "struct id 3");
}

#[test]
fn operand_type_mismatches() {
    // float + int without a conversion.
    let mut f = baseline();
    let a = f.float(1.0);
    let b = f.int(2);
    let bad = f.e(
        Expr::Binary {
            op: BinaryOp::Add,
            lhs: a,
            rhs: b,
        },
        Type::FLOAT,
    );
    f.f.body.insert(0, Stmt::Expr(bad));
    rejects(&module(vec![f.f]), "`+` on float and int");

    // Comparison of float3 must yield bool3, not bool.
    let mut f = baseline();
    let v = f.load_as(LocalId(1), Type::FLOAT3);
    let bad = f.e(
        Expr::Binary {
            op: BinaryOp::Lt,
            lhs: v,
            rhs: v,
        },
        Type::BOOL,
    );
    f.f.body.insert(0, Stmt::Expr(bad));
    rejects(&module(vec![f.f]), "`<`");

    // A swizzle lane beyond the vector.
    let mut f = baseline();
    let v = f.load_as(LocalId(1), Type::FLOAT3);
    let bad = f.e(
        Expr::Swizzle {
            base: v,
            lanes: vec![3],
        },
        Type::FLOAT,
    );
    f.f.body.insert(0, Stmt::Expr(bad));
    rejects(&module(vec![f.f]), "lane 3");

    // Constructing float3 from four lanes.
    let mut f = baseline();
    let a = f.float(1.0);
    let bad = f.e(
        Expr::Construct {
            args: vec![a, a, a, a],
        },
        Type::FLOAT3,
    );
    f.f.body.insert(0, Stmt::Expr(bad));
    rejects(&module(vec![f.f]), "4 lanes");

    // The returned value must have the function's type.
    let mut f = baseline();
    let i = f.int(0);
    f.f.body.push(Stmt::Return(Some(i)));
    rejects(&module(vec![f.f]), "returned value");
}

#[test]
fn builtin_calls_must_match_an_overload() {
    let mut f = baseline();
    let i = f.int(1);
    let bad = f.e(
        Expr::Builtin {
            func: Builtin::Sin,
            args: vec![Arg::Value(i)],
        },
        Type::INT,
    );
    f.f.body.insert(0, Stmt::Expr(bad));
    rejects(&module(vec![f.f]), "no overload of `sin`");

    // modf's second argument is an out place, not a value.
    let mut f = baseline();
    let a = f.float(1.5);
    let bad = f.e(
        Expr::Builtin {
            func: Builtin::Modf,
            args: vec![Arg::Value(a), Arg::Value(a)],
        },
        Type::FLOAT,
    );
    f.f.body.insert(0, Stmt::Expr(bad));
    rejects(&module(vec![f.f]), "no overload of `modf`");

    // Right overload, wrong result type.
    let mut f = baseline();
    let a = f.float(1.5);
    let bad = f.e(
        Expr::Builtin {
            func: Builtin::Sin,
            args: vec![Arg::Value(a)],
        },
        Type::FLOAT2,
    );
    f.f.body.insert(0, Stmt::Expr(bad));
    rejects(&module(vec![f.f]), "builtin `sin`");

    // ddx must be an Expr::Derivative.
    let mut f = baseline();
    let s = f.e(Expr::State(StateVar::Normal), Type::FLOAT3);
    let bad = f.e(
        Expr::Builtin {
            func: Builtin::Ddx,
            args: vec![Arg::Value(s)],
        },
        Type::FLOAT3,
    );
    f.f.body.insert(0, Stmt::Expr(bad));
    rejects(&module(vec![f.f]), "Expr::Derivative");

    // ... which is accepted.
    let mut f = baseline();
    let s = f.e(Expr::State(StateVar::Normal), Type::FLOAT3);
    let ds = f.e(
        Expr::StateDifferential {
            var: StateVar::Normal,
            axis: Axis::X,
        },
        Type::FLOAT3,
    );
    let d = f.e(
        Expr::Derivative {
            axis: Axis::X,
            arg: s,
            single_point: Some(ds),
        },
        Type::FLOAT3,
    );
    f.f.body.insert(0, Stmt::Expr(d));
    validate(&module(vec![f.f])).unwrap();
}

/// `ddx(state::position * k)` with its single-point form `dx(state::position) * k + state::position
/// * 0`, as sema writes it; returns the function and the derivative node.
fn derivative_of_product() -> (F, ExprId) {
    let mut f = baseline();
    let p = f.e(Expr::State(StateVar::Position), Type::FLOAT3);
    let k = f.float(2.0);
    let k3 = f.e(Expr::Convert { arg: k }, Type::FLOAT3);
    let prod = f.bin(BinaryOp::Mul, p, k3);
    let dp = f.e(
        Expr::StateDifferential {
            var: StateVar::Position,
            axis: Axis::X,
        },
        Type::FLOAT3,
    );
    let zero = f.float(0.0);
    let zero3 = f.e(Expr::Convert { arg: zero }, Type::FLOAT3);
    let t1 = f.bin(BinaryOp::Mul, dp, k3);
    let t2 = f.bin(BinaryOp::Mul, p, zero3);
    let form = f.bin(BinaryOp::Add, t1, t2);
    let d = f.e(
        Expr::Derivative {
            axis: Axis::X,
            arg: prod,
            single_point: Some(form),
        },
        Type::FLOAT3,
    );
    f.f.body.insert(0, Stmt::Expr(d));
    (f, d)
}

#[test]
fn derivatives_carry_a_single_point_form() {
    let (f, d) = derivative_of_product();
    // The form is an operand (after the argument), typed like the derivative.
    let Expr::Derivative {
        arg, single_point, ..
    } = &f.f.exprs[d.index()].kind
    else {
        unreachable!()
    };
    let form = single_point.expect("a form");
    assert_eq!(
        f.f.exprs[d.index()].kind.operands().as_slice(),
        &[*arg, form]
    );
    let m = module(vec![f.f.clone()]);
    validate(&m).unwrap();
    let text = crate::dump(&m);
    assert!(
        text.contains(
            "ddx((state::position * convert<float3>(2.0)); single_point: \
             ((dx(state::position) * convert<float3>(2.0)) + \
             (state::position * convert<float3>(0.0))))"
        ),
        "{text}"
    );

    // Without a form (an argument outside the rules): still valid, and dumped as such.
    let mut g = F { f: f.f.clone() };
    if let Expr::Derivative { single_point, .. } = &mut g.f.exprs[d.index()].kind {
        *single_point = None;
    }
    let m = module(vec![g.f]);
    validate(&m).unwrap();
    assert!(crate::dump(&m).contains("single_point: none)"));

    // A form of another type.
    let mut g = F { f: f.f.clone() };
    let one = g.float(1.0);
    if let Expr::Derivative { single_point, .. } = &mut g.f.exprs[d.index()].kind {
        *single_point = Some(one);
    }
    rejects(&module(vec![g.f]), "single-point form of a derivative");

    // A form out of range.
    let mut g = F { f: f.f.clone() };
    if let Expr::Derivative { single_point, .. } = &mut g.f.exprs[d.index()].kind {
        *single_point = Some(ExprId(9999));
    }
    rejects(&module(vec![g.f]), "out of range");

    // A form that is the derivative itself.
    let mut g = F { f: f.f.clone() };
    if let Expr::Derivative { single_point, .. } = &mut g.f.exprs[d.index()].kind {
        *single_point = Some(d);
    }
    rejects(&module(vec![g.f]), "cycle");

    // A differential typed unlike its state variable.
    let mut g = F { f: f.f.clone() };
    let bad = g.e(
        Expr::StateDifferential {
            var: StateVar::Position,
            axis: Axis::Y,
        },
        Type::FLOAT2,
    );
    g.f.body.insert(0, Stmt::Expr(bad));
    rejects(&module(vec![g.f]), "state differential");

    // Differentials exist only for floating-point state variables.
    let mut g = f;
    let bad = g.e(
        Expr::StateDifferential {
            var: StateVar::RayType,
            axis: Axis::X,
        },
        Type::String,
    );
    g.f.body.insert(0, Stmt::Expr(bad));
    rejects(&module(vec![g.f]), "not floating-point");
}

#[test]
fn places_must_be_well_formed() {
    // Writing a swizzle with a repeated lane.
    let mut f = baseline();
    let a = f.float(1.0);
    let two = f.e(Expr::Convert { arg: a }, Type::FLOAT2);
    let bad = f.e(
        Expr::Assign {
            place: Place {
                root: PlaceRoot::Local(LocalId(1)),
                path: vec![Projection::Swizzle(vec![0, 0])],
            },
            op: None,
            value: two,
        },
        Type::FLOAT2,
    );
    f.f.body.insert(1, Stmt::Expr(bad));
    rejects(&module(vec![f.f]), "repeats a lane");

    // A swizzle that is not the last projection.
    let mut f = baseline();
    let i = f.int(0);
    let bad = f.e(
        Expr::Load(Place {
            root: PlaceRoot::Local(LocalId(1)),
            path: vec![Projection::Swizzle(vec![0, 1]), Projection::Index(i)],
        }),
        Type::FLOAT,
    );
    f.f.body.insert(1, Stmt::Expr(bad));
    rejects(&module(vec![f.f]), "not the last projection");

    // A shader variable outside a method.
    let mut f = baseline();
    let bad = f.e(Expr::Load(Place::shader_var(ShaderVarId(0))), Type::FLOAT);
    f.f.body.insert(0, Stmt::Expr(bad));
    rejects(&module(vec![f.f]), "outside a method");
}

#[test]
fn calls_must_go_backwards_and_pass_places_for_out() {
    // g(out float r) { r = 1; }  then f calls g with a value, which is wrong.
    let mut g = F::new("g", Type::Void);
    let r = g.param(Type::FLOAT, ParamMode::Out);
    let one = g.float(1.0);
    let st = g.e(
        Expr::Assign {
            place: Place::local(r),
            op: None,
            value: one,
        },
        Type::FLOAT,
    );
    g.f.body = vec![Stmt::Expr(st)];

    let mut f = baseline();
    let call = f.e(
        Expr::Call {
            func: FunctionId(0),
            args: vec![Arg::Place(Place::local(LocalId(0)))],
        },
        Type::Void,
    );
    f.f.body.insert(0, Stmt::Expr(call));
    validate(&module(vec![g.f.clone(), f.f.clone()])).unwrap();

    let mut bad = f.f.clone();
    let v = bad.exprs.len() as u32;
    bad.exprs.push(ExprNode {
        kind: Expr::Literal(Literal::Float(0.0)),
        ty: Type::FLOAT,
        span: Span::default(),
    });
    bad.exprs.push(ExprNode {
        kind: Expr::Call {
            func: FunctionId(0),
            args: vec![Arg::Value(ExprId(v))],
        },
        ty: Type::Void,
        span: Span::default(),
    });
    bad.body.insert(0, Stmt::Expr(ExprId(v + 1)));
    rejects(
        &module(vec![g.f.clone(), bad]),
        "does not match its out parameter",
    );

    // Callee after caller (this is how recursion would look).
    rejects(
        &module(vec![f.f.clone(), g.f.clone()]),
        "does not come before",
    );

    // Self call.
    let mut s = F::new("s", Type::Void);
    let c = s.e(
        Expr::Call {
            func: FunctionId(0),
            args: vec![],
        },
        Type::Void,
    );
    s.f.body = vec![Stmt::Expr(c)];
    rejects(&module(vec![s.f]), "does not come before");
}

#[test]
fn control_flow() {
    let mut f = baseline();
    f.f.body.insert(0, Stmt::Break);
    rejects(&module(vec![f.f]), "break outside");

    // continue inside a switch but outside any loop.
    let mut f = baseline();
    let sel = f.int(1);
    f.f.body.insert(
        0,
        Stmt::Switch {
            selector: sel,
            cases: vec![SwitchCase {
                values: vec![1],
                default: false,
                body: vec![Stmt::Continue],
            }],
        },
    );
    rejects(&module(vec![f.f]), "continue outside");

    // break in a loop's continuing block.
    let mut f = baseline();
    f.f.body.insert(
        0,
        Stmt::Loop {
            body: vec![Stmt::Break],
            continuing: vec![Stmt::Break],
        },
    );
    rejects(&module(vec![f.f]), "break outside");

    // A valid loop with a switch that breaks and continues.
    let mut f = baseline();
    let sel = f.int(1);
    f.f.body.insert(
        0,
        Stmt::Loop {
            body: vec![
                Stmt::Switch {
                    selector: sel,
                    cases: vec![
                        SwitchCase {
                            values: vec![1],
                            default: false,
                            body: vec![Stmt::Continue],
                        },
                        SwitchCase {
                            values: vec![],
                            default: true,
                            body: vec![Stmt::Break],
                        },
                    ],
                },
                Stmt::Break,
            ],
            continuing: vec![],
        },
    );
    validate(&module(vec![f.f.clone()])).unwrap();

    // Duplicate case labels.
    let mut dup = f.f.clone();
    if let Stmt::Loop { body, .. } = &mut dup.body[0]
        && let Stmt::Switch { cases, .. } = &mut body[0]
    {
        cases[1].values.push(1);
    }
    rejects(&module(vec![dup]), "duplicate case");

    // Missing return value.
    let mut f = baseline();
    f.f.body.insert(0, Stmt::Return(None));
    rejects(&module(vec![f.f]), "without a value");
}

#[test]
fn cycles_and_types() {
    let mut f = baseline();
    let a = f.e(Expr::Literal(Literal::Float(0.0)), Type::FLOAT);
    let b = f.e(
        Expr::Unary {
            op: UnaryOp::Neg,
            arg: a,
        },
        Type::FLOAT,
    );
    f.f.exprs[a.index()].kind = Expr::Unary {
        op: UnaryOp::Neg,
        arg: b,
    };
    rejects(&module(vec![f.f]), "cycle");

    let mut f = baseline();
    f.local(Type::Vector(Scalar::Float, 5));
    rejects(&module(vec![f.f]), "vector size 5");

    let mut f = baseline();
    f.local(Type::array(Type::FLOAT, None));
    rejects(&module(vec![f.f]), "unsized array");

    let mut f = baseline();
    f.local(Type::array(
        Type::array(Type::FLOAT4, Some(1 << 16)),
        Some(1 << 16),
    ));
    rejects(&module(vec![f.f]), "too large");

    // A struct containing itself.
    let mut m = module(vec![baseline().f]);
    m.structs.push(StructDef {
        name: "S".into(),
        fields: vec![crate::module::Field {
            name: "s".into(),
            ty: Type::Struct(crate::ids::StructId(0)),
        }],
        span: Span::default(),
    });
    rejects(&m, "not declared before");
}

#[test]
fn shaders_and_methods() {
    // shader S { input float k = init(); output float o; void main() { o = k; } }
    let mut init = F::new("k_default", Type::FLOAT);
    init.f.kind = FunctionKind::Init;
    let c = init.float(0.5);
    init.f.body = vec![Stmt::Return(Some(c))];

    let mut main = F::new("main", Type::Void);
    main.f.kind = FunctionKind::Method(ShaderId(0));
    let k = main.e(Expr::Load(Place::shader_var(ShaderVarId(0))), Type::FLOAT);
    let st = main.e(
        Expr::Assign {
            place: Place::shader_var(ShaderVarId(1)),
            op: None,
            value: k,
        },
        Type::FLOAT,
    );
    main.f.body = vec![Stmt::Expr(st)];

    let mut m = module(vec![init.f, main.f]);
    m.shaders.push(shader(
        "S",
        vec![
            shader_var("k", Type::FLOAT, VarRole::Input, Some(FunctionId(0))),
            shader_var("o", Type::FLOAT, VarRole::Output, None),
        ],
        vec![FunctionId(1)],
    ));
    validate(&m).unwrap();

    let mut bad = m.clone();
    bad.shaders[0].vars[0].default_value = Some(ConstValue::Int(1));
    rejects(&bad, "default value");

    let mut bad = m.clone();
    bad.shaders[0].vars[0].default = Some(FunctionId(1));
    rejects(
        &bad,
        "default method `main` must be without parameters, returning float",
    );

    // A default over an earlier input is a method of the shader, not listed among its methods:
    // shader S { input float k = 0.5; float j = k; ... }
    let mut with_method_default = m.clone();
    let mut j = F::new("j_default", Type::FLOAT);
    j.f.kind = FunctionKind::Method(ShaderId(0));
    let k = j.e(Expr::Load(Place::shader_var(ShaderVarId(0))), Type::FLOAT);
    j.f.body = vec![Stmt::Return(Some(k))];
    with_method_default.functions.push(j.f);
    with_method_default.shaders[0].vars.push(shader_var(
        "j",
        Type::FLOAT,
        VarRole::Input,
        Some(FunctionId(2)),
    ));
    validate(&with_method_default).unwrap();
    // Without being a default it must be listed.
    let mut bad = with_method_default.clone();
    bad.shaders[0].vars[2].default = None;
    rejects(&bad, "not listed");
    // A method of another shader is no default.
    let mut bad = with_method_default.clone();
    bad.functions[2].kind = FunctionKind::Method(ShaderId(1));
    bad.shaders.push(shader("T", Vec::new(), Vec::new()));
    rejects(&bad, "kind Init");

    let mut bad = m.clone();
    bad.shaders[0].methods.clear();
    rejects(&bad, "not listed");

    let mut bad = m.clone();
    bad.functions[1].exprs[0].kind = Expr::Load(Place::shader_var(ShaderVarId(9)));
    rejects(&bad, "shader variable id 9");
}

/// `a.count` of an unsized parameter or input is an `int` read of an array; unsized arrays are
/// read-only; an unsized input's default returns a sized array of its element type.
#[test]
fn array_lengths_and_unsized_inputs() {
    let unsized_float = Type::array(Type::FLOAT, None);
    let mut f = F::new("n", Type::INT);
    let a = f.param(unsized_float.clone(), ParamMode::In);
    let la = f.load_as(a, unsized_float.clone());
    let n = f.e(Expr::ArrayLength { array: la }, Type::INT);
    f.f.body = vec![Stmt::Return(Some(n))];
    validate(&module(vec![f.f.clone()])).unwrap();
    assert!(crate::dump(&module(vec![f.f.clone()])).contains("v0#0.count"));

    let mut bad = F { f: f.f.clone() };
    bad.f.exprs[n.index()].ty = Type::FLOAT;
    rejects(&module(vec![bad.f]), "array length");
    let mut bad = F { f: f.f.clone() };
    let one = bad.int(1);
    bad.f.exprs[n.index()].kind = Expr::ArrayLength { array: one };
    rejects(&module(vec![bad.f]), "length of int");
    let mut bad = F { f: f.f.clone() };
    let (zero, x) = (bad.int(0), bad.float(1.0));
    let write = bad.assign(
        Place {
            root: PlaceRoot::Local(a),
            path: vec![Projection::Index(zero)],
        },
        x,
        None,
    );
    bad.f.body.insert(0, write);
    rejects(&module(vec![bad.f]), "write into an unsized array");

    // An unsized input with a default returning float[2]; `main` reads its length.
    let mut init = F::new("S.w", Type::array(Type::FLOAT, Some(2)));
    init.f.kind = FunctionKind::Init;
    let (p, q) = (init.float(0.5), init.float(0.25));
    let list = init.e(
        Expr::Construct { args: vec![p, q] },
        Type::array(Type::FLOAT, Some(2)),
    );
    init.f.body = vec![Stmt::Return(Some(list))];
    let mut main = F::new("main", Type::Void);
    main.f.kind = FunctionKind::Method(ShaderId(0));
    let lw = main.e(
        Expr::Load(Place::shader_var(ShaderVarId(0))),
        unsized_float.clone(),
    );
    let len = main.e(Expr::ArrayLength { array: lw }, Type::INT);
    let st = main.e(
        Expr::Assign {
            place: Place::shader_var(ShaderVarId(1)),
            op: None,
            value: len,
        },
        Type::INT,
    );
    main.f.body = vec![Stmt::Expr(st)];
    let mut m = module(vec![init.f, main.f]);
    m.shaders.push(shader(
        "S",
        vec![
            shader_var(
                "w",
                unsized_float.clone(),
                VarRole::Input,
                Some(FunctionId(0)),
            ),
            shader_var("o", Type::INT, VarRole::Output, None),
        ],
        vec![FunctionId(1)],
    ));
    validate(&m).unwrap();
    let mut bad = m.clone();
    bad.shaders[0].vars[0].role = VarRole::Member;
    rejects(&bad, "unsized array");
    let mut bad = m.clone();
    bad.functions[0].ret = Type::array(Type::INT, Some(2));
    rejects(&bad, "kind Init");
}

#[test]
fn dump_is_readable_and_stable() {
    let text = crate::dump(&module(vec![baseline().f]));
    let expected = "\
fn #0 (global) float f(in float v0#0) {
  // locals: v0#0: float, v1#1: float3
  let v1#1: float3;
  (v1#1.xy = convert<float2>(v0#0));
  return (sin(v0#0) + v1#1.y);
}

";
    assert_eq!(text, expected);
}
