//! Interpreter tests on hand-built IR: dialect section 10, control flow, out/inout, budget and interrupt,
//! derivatives, builtins and shader instances (the text form's tests are in `metasl-value`).

use crate::lanes::ValueExt;
use crate::*;
use metasl_ir::builder::{module, shader, shader_var};
use metasl_ir::*;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

/// A one-function module under construction.
type B = metasl_ir::builder::FnBuilder;

/// Runs the last function of `fs` with `args`.
fn run(fs: Vec<Function>, args: &[Value]) -> Result<(Value, Vec<Value>), InterpError> {
    let n = fs.len() as u32 - 1;
    let m = module(fs);
    let it = Interpreter::new(&m)?;
    it.call_function(FunctionId(n), args)
}

/// `int f(int a, int b) { return a OP b; }` on one input pair.
fn int_op(op: BinaryOp, a: i32, b: i32) -> i32 {
    let mut f = B::new("f", Type::INT);
    let (pa, pb) = (
        f.param(Type::INT, ParamMode::In),
        f.param(Type::INT, ParamMode::In),
    );
    let (la, lb) = (f.load(pa), f.load(pb));
    let r = f.bin(op, la, lb);
    f.f.body = vec![Stmt::Return(Some(r))];
    match run(vec![f.f], &[Value::Int(a), Value::Int(b)]).unwrap().0 {
        Value::Int(i) => i,
        other => panic!("{other:?}"),
    }
}

#[test]
fn section_10_integer_arithmetic() {
    assert_eq!(int_op(BinaryOp::Div, 7, 0), 0);
    assert_eq!(int_op(BinaryOp::Rem, 7, 0), 0);
    assert_eq!(int_op(BinaryOp::Div, i32::MIN, -1), i32::MIN);
    assert_eq!(int_op(BinaryOp::Rem, i32::MIN, -1), 0);
    assert_eq!(int_op(BinaryOp::Div, -7, 2), -3);
    assert_eq!(int_op(BinaryOp::Rem, -7, 2), -1);
    assert_eq!(int_op(BinaryOp::Add, i32::MAX, 1), i32::MIN);
    assert_eq!(int_op(BinaryOp::Mul, 65536, 65536), 0);
    assert_eq!(int_op(BinaryOp::Shr, -8, 1), -4);
}

fn float_to_int(x: f32) -> i32 {
    let mut f = B::new("f", Type::INT);
    let p = f.param(Type::FLOAT, ParamMode::In);
    let l = f.load(p);
    let c = f.e(Expr::Convert { arg: l }, Type::INT);
    f.f.body = vec![Stmt::Return(Some(c))];
    match run(vec![f.f], &[Value::Float(x)]).unwrap().0 {
        Value::Int(i) => i,
        other => panic!("{other:?}"),
    }
}

#[test]
fn section_10_conversions_saturate() {
    assert_eq!(float_to_int(f32::NAN), 0);
    assert_eq!(float_to_int(1.0e20), i32::MAX);
    assert_eq!(float_to_int(-1.0e20), i32::MIN);
    assert_eq!(float_to_int(-2.9), -2);
    assert_eq!(float_to_int(f32::INFINITY), i32::MAX);
}

#[test]
fn section_10_array_bounds_and_zero_locals() {
    // float f(int i) { float a[3]; a[i] = 5; a[1] += 2; float u; return a[0] + a[1] + a[2] + a[i] + u; }
    let mut f = B::new("f", Type::FLOAT);
    let i = f.param(Type::INT, ParamMode::In);
    let a = f.local(Type::array(Type::FLOAT, Some(3)));
    let u = f.local(Type::FLOAT);
    let li = f.load(i);
    let five = f.float(5.0);
    let w1 = f.assign(
        Place {
            root: PlaceRoot::Local(a),
            path: vec![Projection::Index(li)],
        },
        five,
        None,
    );
    let one = f.int(1);
    let two = f.float(2.0);
    let w2 = f.assign(
        Place {
            root: PlaceRoot::Local(a),
            path: vec![Projection::Index(one)],
        },
        two,
        Some(BinaryOp::Add),
    );
    let mut sum = None;
    for k in 0..3 {
        let idx = f.int(k);
        let r = f.e(
            Expr::Load(Place {
                root: PlaceRoot::Local(a),
                path: vec![Projection::Index(idx)],
            }),
            Type::FLOAT,
        );
        sum = Some(match sum {
            None => r,
            Some(s) => f.bin(BinaryOp::Add, s, r),
        });
    }
    let li2 = f.load(i);
    let la = f.load(a);
    let ai = f.e(
        Expr::Index {
            base: la,
            index: li2,
        },
        Type::FLOAT,
    );
    let s = f.bin(BinaryOp::Add, sum.unwrap(), ai);
    let lu = f.load(u);
    let s = f.bin(BinaryOp::Add, s, lu);
    f.f.body = vec![
        Stmt::Init {
            local: a,
            value: None,
        },
        w1,
        w2,
        Stmt::Init {
            local: u,
            value: None,
        },
        Stmt::Return(Some(s)),
    ];
    let check = |idx: i32, want: f32| {
        let got = run(vec![f.f.clone()], &[Value::Int(idx)]).unwrap().0;
        assert_eq!(got, Value::Float(want), "i = {idx}");
    };
    check(0, 5.0 + 2.0 + 5.0);
    check(2, 2.0 + 5.0 + 5.0);
    check(3, 2.0); // write dropped, read of a[3] gives 0
    check(-1, 2.0);
}

/// `int f(int n)`: sum over k in 0..n of k, skipping odd k with `continue`, leaving at k == 7.
#[test]
fn loops_continue_break() {
    let mut f = B::new("f", Type::INT);
    let n = f.param(Type::INT, ParamMode::In);
    let k = f.local(Type::INT);
    let s = f.local(Type::INT);
    let zero = f.int(0);
    let lk = f.load(k);
    let ln = f.load(n);
    let done = f.bin(BinaryOp::Ge, lk, ln);
    let lk = f.load(k);
    let seven = f.int(7);
    let at7 = f.bin(BinaryOp::Eq, lk, seven);
    let lk = f.load(k);
    let two = f.int(2);
    let odd = f.bin(BinaryOp::Rem, lk, two);
    let one = f.int(1);
    let is_odd = f.bin(BinaryOp::Eq, odd, one);
    let lk = f.load(k);
    let acc = f.assign(Place::local(s), lk, Some(BinaryOp::Add));
    let inc = f.e(
        Expr::IncDec {
            place: Place::local(k),
            increment: true,
            prefix: false,
        },
        Type::INT,
    );
    let ls = f.load(s);
    f.f.body = vec![
        Stmt::Init {
            local: k,
            value: Some(zero),
        },
        Stmt::Init {
            local: s,
            value: None,
        },
        Stmt::Loop {
            body: vec![
                Stmt::If {
                    cond: done,
                    then: vec![Stmt::Break],
                    else_: vec![],
                },
                Stmt::If {
                    cond: at7,
                    then: vec![Stmt::Break],
                    else_: vec![],
                },
                Stmt::If {
                    cond: is_odd,
                    then: vec![Stmt::Continue],
                    else_: vec![],
                },
                acc,
            ],
            continuing: vec![Stmt::Expr(inc)],
        },
        Stmt::Return(Some(ls)),
    ];
    let sum = |x| run(vec![f.f.clone()], &[Value::Int(x)]).unwrap().0;
    assert_eq!(sum(5), Value::Int(2 + 4));
    assert_eq!(sum(100), Value::Int(2 + 4 + 6));
    assert_eq!(sum(0), Value::Int(0));
}

#[test]
fn budget_is_spent_on_function_entries_and_back_edges() {
    fn with(
        m: &Module,
        budget: Option<u64>,
        interrupt: Option<Arc<AtomicBool>>,
    ) -> Interpreter<'_> {
        Interpreter::with_options(m, Options { budget, interrupt }, Default::default()).unwrap()
    }
    // An empty function spends one unit: entering it.
    let empty = module(vec![B::new("f", Type::Void).f]);
    assert!(matches!(
        with(&empty, Some(0), None).call_function(FunctionId(0), &[]),
        Err(InterpError::BudgetExhausted(0))
    ));
    assert!(
        with(&empty, Some(1), None)
            .call_function(FunctionId(0), &[])
            .is_ok()
    );
    // An endless loop spends one per back edge, and every call starts with the whole budget again.
    let mut f = B::new("f", Type::Void);
    f.f.body = vec![Stmt::Loop {
        body: vec![],
        continuing: vec![],
    }];
    let spin = module(vec![f.f]);
    let it = with(&spin, Some(1000), None);
    for _ in 0..2 {
        assert!(matches!(
            it.call_function(FunctionId(0), &[]),
            Err(InterpError::BudgetExhausted(1000))
        ));
    }
    // A set interrupt flag stops it without a budget, at the entry already; cleared, calls run again.
    let flag = Arc::new(AtomicBool::new(true));
    assert!(matches!(
        with(&spin, None, Some(flag.clone())).call_function(FunctionId(0), &[]),
        Err(InterpError::Interrupted)
    ));
    flag.store(false, std::sync::atomic::Ordering::Relaxed);
    assert!(
        with(&empty, None, Some(flag))
            .call_function(FunctionId(0), &[])
            .is_ok()
    );
}

/// switch (x) { case 1: r += 1; case 2: r += 10; break; case 3: r += 100; default: r += 1000; }
#[test]
fn switch_falls_through() {
    let mut f = B::new("f", Type::INT);
    let x = f.param(Type::INT, ParamMode::In);
    let r = f.local(Type::INT);
    let sel = f.load(x);
    let add = |f: &mut B, v| {
        let c = f.int(v);
        f.assign(Place::local(r), c, Some(BinaryOp::Add))
    };
    let (a1, a10, a100, a1000) = (
        add(&mut f, 1),
        add(&mut f, 10),
        add(&mut f, 100),
        add(&mut f, 1000),
    );
    let lr = f.load(r);
    f.f.body = vec![
        Stmt::Switch {
            selector: sel,
            cases: vec![
                SwitchCase {
                    values: vec![1],
                    default: false,
                    body: vec![a1],
                },
                SwitchCase {
                    values: vec![2],
                    default: false,
                    body: vec![a10, Stmt::Break],
                },
                SwitchCase {
                    values: vec![3],
                    default: false,
                    body: vec![a100],
                },
                SwitchCase {
                    values: vec![],
                    default: true,
                    body: vec![a1000],
                },
            ],
        },
        Stmt::Return(Some(lr)),
    ];
    let go = |v| run(vec![f.f.clone()], &[Value::Int(v)]).unwrap().0;
    assert_eq!(go(1), Value::Int(11));
    assert_eq!(go(2), Value::Int(10));
    assert_eq!(go(3), Value::Int(1100));
    assert_eq!(go(9), Value::Int(1000));
}

#[test]
fn out_and_inout_arguments() {
    // void g(inout float3 v, out float l) { l = length(v); v = normalize(v); }
    let mut g = B::new("f", Type::Void);
    let v = g.param(Type::FLOAT3, ParamMode::InOut);
    let l = g.param(Type::FLOAT, ParamMode::Out);
    let lv = g.load(v);
    let len = g.builtin(Builtin::Length, vec![Arg::Value(lv)], Type::FLOAT);
    let s1 = g.assign(Place::local(l), len, None);
    let lv = g.load(v);
    let nv = g.builtin(Builtin::Normalize, vec![Arg::Value(lv)], Type::FLOAT3);
    let s2 = g.assign(Place::local(v), nv, None);
    g.f.body = vec![s1, s2];

    // float f(float3 p) { float len; g(p, len); return p.y + len * 100; }  via a swizzled out place too.
    let mut f = B::new("f", Type::FLOAT);
    let p = f.param(Type::FLOAT3, ParamMode::In);
    let len = f.local(Type::FLOAT);
    let call = f.e(
        Expr::Call {
            func: FunctionId(0),
            args: vec![Arg::Place(Place::local(p)), Arg::Place(Place::local(len))],
        },
        Type::Void,
    );
    let lp = f.load(p);
    let y = f.e(
        Expr::Swizzle {
            base: lp,
            lanes: vec![1],
        },
        Type::FLOAT,
    );
    let ll = f.load(len);
    let hundred = f.float(100.0);
    let scaled = f.bin(BinaryOp::Mul, ll, hundred);
    let r = f.bin(BinaryOp::Add, y, scaled);
    f.f.body = vec![
        Stmt::Init {
            local: len,
            value: None,
        },
        Stmt::Expr(call),
        Stmt::Return(Some(r)),
    ];
    let (ret, _) = run(
        vec![g.f.clone(), f.f],
        &[Value::Floats(vec![0.0, 3.0, 4.0])],
    )
    .unwrap();
    assert_eq!(ret, Value::Float(0.6 + 500.0));

    // The outs of a direct call, in parameter order; a zero vector stays zero under normalize.
    let (_, outs) = run(vec![g.f], &[Value::Floats(vec![0.0; 3]), Value::Float(9.0)]).unwrap();
    assert_eq!(outs, vec![Value::Floats(vec![0.0; 3]), Value::Float(0.0)]);
}

#[test]
fn builtins_follow_section_5() {
    let call = |func: Builtin, args: Vec<(Value, Type)>, ret: Type| {
        let mut f = B::new("f", ret.clone());
        let mut a = Vec::new();
        for (_, t) in &args {
            let p = f.param(t.clone(), ParamMode::In);
            a.push(Arg::Value(f.load(p)));
        }
        let r = f.builtin(func, a, ret);
        f.f.body = vec![Stmt::Return(Some(r))];
        let vals: Vec<Value> = args.into_iter().map(|(v, _)| v).collect();
        run(vec![f.f], &vals).unwrap().0
    };
    use Value::{Float as F, Int as I};
    assert_eq!(
        call(
            Builtin::Pow,
            vec![(I(-2), Type::INT), (I(3), Type::INT)],
            Type::INT
        ),
        I(-8)
    );
    assert_eq!(
        call(
            Builtin::Pow,
            vec![(I(2), Type::INT), (I(-1), Type::INT)],
            Type::INT
        ),
        I(0)
    );
    assert_eq!(
        call(
            Builtin::Pow,
            vec![(I(-1), Type::INT), (I(-3), Type::INT)],
            Type::INT
        ),
        I(-1)
    );
    assert_eq!(
        call(Builtin::Abs, vec![(I(i32::MIN), Type::INT)], Type::INT),
        I(i32::MIN)
    );
    assert_eq!(
        call(Builtin::Frac, vec![(F(-1.25), Type::FLOAT)], Type::FLOAT),
        F(0.75)
    );
    assert_eq!(
        call(Builtin::Round, vec![(F(-2.5), Type::FLOAT)], Type::FLOAT),
        F(-2.0)
    );
    assert_eq!(
        call(
            Builtin::Fmod,
            vec![(F(-7.0), Type::FLOAT), (F(3.0), Type::FLOAT)],
            Type::FLOAT
        ),
        F(-1.0)
    );
    assert_eq!(
        call(
            Builtin::Max,
            vec![(F(f32::NAN), Type::FLOAT), (F(1.0), Type::FLOAT)],
            Type::FLOAT
        ),
        F(1.0)
    );
    assert!(
        call(
            Builtin::Min,
            vec![(F(1.0), Type::FLOAT), (F(f32::NAN), Type::FLOAT)],
            Type::FLOAT
        )
        .f()
        .is_nan()
    );
    assert_eq!(
        call(
            Builtin::Step,
            vec![(F(0.5), Type::FLOAT), (F(0.5), Type::FLOAT)],
            Type::FLOAT
        ),
        F(1.0)
    );
    assert_eq!(
        call(
            Builtin::Smoothstep,
            vec![
                (F(0.0), Type::FLOAT),
                (F(2.0), Type::FLOAT),
                (F(1.0), Type::FLOAT)
            ],
            Type::FLOAT
        ),
        F(0.5)
    );
    let f3 = |x: f32, y: f32, z: f32| (Value::Floats(vec![x, y, z]), Type::FLOAT3);
    assert_eq!(
        call(
            Builtin::Clamp,
            vec![
                f3(-1.0, 0.5, 9.0),
                (F(0.0), Type::FLOAT),
                (F(1.0), Type::FLOAT)
            ],
            Type::FLOAT3
        ),
        Value::Floats(vec![0.0, 0.5, 1.0])
    );
    assert_eq!(
        call(
            Builtin::Cross,
            vec![f3(1.0, 0.0, 0.0), f3(0.0, 1.0, 0.0)],
            Type::FLOAT3
        ),
        Value::Floats(vec![0.0, 0.0, 1.0])
    );
    assert_eq!(
        call(
            Builtin::Reflect,
            vec![f3(1.0, -1.0, 0.0), f3(0.0, 1.0, 0.0)],
            Type::FLOAT3
        ),
        Value::Floats(vec![1.0, 1.0, 0.0])
    );
    // Total internal reflection gives float3(0).
    assert_eq!(
        call(
            Builtin::Refract,
            vec![f3(0.8, -0.6, 0.0), f3(0.0, 1.0, 0.0), (F(1.5), Type::FLOAT)],
            Type::FLOAT3
        ),
        Value::Floats(vec![0.0; 3])
    );
    let i3 = Type::Vector(Scalar::Int, 3);
    assert_eq!(
        call(
            Builtin::Dot,
            vec![
                (Value::Ints(vec![1, 2, 3]), i3.clone()),
                (Value::Ints(vec![4, 5, 6]), i3)
            ],
            Type::INT
        ),
        I(32)
    );
    assert_eq!(
        call(
            Builtin::Luminance,
            vec![(Value::Floats(vec![1.0; 41]), Type::Spectrum)],
            Type::FLOAT
        )
        .f(),
        1.0
    );
    let m23 = Type::Matrix(Scalar::Float, 2, 3);
    assert_eq!(
        call(
            Builtin::Transpose,
            vec![(Value::Floats(vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0]), m23)],
            Type::Matrix(Scalar::Float, 3, 2)
        ),
        Value::Floats(vec![1.0, 4.0, 2.0, 5.0, 3.0, 6.0])
    );
}

#[test]
fn matrix_products_are_row_major() {
    // float2 f(float2x3 m, float3 v) { return m * v; }
    let mut f = B::new("f", Type::FLOAT2);
    let m = f.param(Type::Matrix(Scalar::Float, 2, 3), ParamMode::In);
    let v = f.param(Type::FLOAT3, ParamMode::In);
    let (lm, lv) = (f.load(m), f.load(v));
    let r = f.e(
        Expr::Binary {
            op: BinaryOp::MatMul,
            lhs: lm,
            rhs: lv,
        },
        Type::FLOAT2,
    );
    f.f.body = vec![Stmt::Return(Some(r))];
    let got = run(
        vec![f.f],
        &[
            Value::Floats(vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0]),
            Value::Floats(vec![1.0, 0.0, -1.0]),
        ],
    );
    assert_eq!(got.unwrap().0, Value::Floats(vec![-2.0, -2.0]));
}

#[test]
fn single_point_derivatives_use_state_differentials() {
    // float3 f() { return ddx(state::position * 2 + state::normal); }
    let mut f = B::new("f", Type::FLOAT3);
    let p = f.e(Expr::State(StateVar::Position), Type::FLOAT3);
    let two = f.float(2.0);
    let two3 = f.e(Expr::Convert { arg: two }, Type::FLOAT3);
    let scaled = f.bin(BinaryOp::Mul, p, two3);
    let n = f.e(Expr::State(StateVar::Normal), Type::FLOAT3);
    let sum = f.bin(BinaryOp::Add, scaled, n);
    // Its single-point form, as sema writes it: dx(p) * two3 + p * convert(0.0) + dx(n).
    let differential =
        |f: &mut B, var| f.e(Expr::StateDifferential { var, axis: Axis::X }, Type::FLOAT3);
    let (dp, dn) = (
        differential(&mut f, StateVar::Position),
        differential(&mut f, StateVar::Normal),
    );
    let zero = f.float(0.0);
    let zero3 = f.e(Expr::Convert { arg: zero }, Type::FLOAT3);
    let t1 = f.bin(BinaryOp::Mul, dp, two3);
    let t2 = f.bin(BinaryOp::Mul, p, zero3);
    let dscaled = f.bin(BinaryOp::Add, t1, t2);
    let dsum = f.bin(BinaryOp::Add, dscaled, dn);
    let d = f.e(
        Expr::Derivative {
            axis: Axis::X,
            arg: sum,
            single_point: Some(dsum),
        },
        Type::FLOAT3,
    );
    f.f.body = vec![Stmt::Return(Some(d))];
    let m = module(vec![f.f]);
    let it = Interpreter::new(&m).unwrap();
    let mut st = State::default();
    st.set_dx(StateVar::Position, Value::Floats(vec![0.5, 0.0, 0.25]));
    st.set_dx(StateVar::Normal, Value::Floats(vec![0.0, 1.0, 0.0]));
    let (r, _) = it
        .call_function_with_state(FunctionId(0), &[], &st)
        .unwrap();
    assert_eq!(r, Value::Floats(vec![1.0, 1.0, 0.5]));
}

#[test]
fn shader_instances() {
    // shader S { input float k = 0.5; output float o; void main() { o = k * 2; } }
    let mut init = B::new("f", Type::FLOAT);
    init.f.kind = FunctionKind::Init;
    let c = init.float(0.5);
    init.f.body = vec![Stmt::Return(Some(c))];
    let mut main = B::new("f", Type::Void);
    main.f.name = "main".into();
    main.f.kind = FunctionKind::Method(ShaderId(0));
    let k = main.e(Expr::Load(Place::shader_var(ShaderVarId(0))), Type::FLOAT);
    let two = main.float(2.0);
    let k2 = main.bin(BinaryOp::Mul, k, two);
    let s = main.assign(Place::shader_var(ShaderVarId(1)), k2, None);
    main.f.body = vec![s];
    let mut m = module(vec![init.f, main.f]);
    m.shaders.push(shader(
        "S",
        vec![
            shader_var("k", Type::FLOAT, VarRole::Input, Some(FunctionId(0))),
            shader_var("o", Type::FLOAT, VarRole::Output, None),
        ],
        vec![FunctionId(1)],
    ));
    let it = Interpreter::new(&m).unwrap();
    let mut inst = it.instantiate(ShaderId(0), &[]).unwrap();
    it.call_method(&mut inst, Method::Name("main"), &State::default())
        .unwrap();
    assert_eq!(inst.get(&m, "o"), Some(&Value::Float(1.0)));
    let mut inst = it
        .instantiate(ShaderId(0), &[("k", Value::Float(3.0))])
        .unwrap();
    it.call_method(&mut inst, Method::Id(FunctionId(1)), &State::default())
        .unwrap();
    assert_eq!(inst.get(&m, "o"), Some(&Value::Float(6.0)));
    assert!(
        it.instantiate(ShaderId(0), &[("o", Value::Float(1.0))])
            .is_err()
    );
    assert!(
        it.instantiate(ShaderId(0), &[("k", Value::Int(1))])
            .is_err()
    );
    assert!(
        it.call_method(&mut inst, Method::Name("nope"), &State::default())
            .is_err()
    );
}
