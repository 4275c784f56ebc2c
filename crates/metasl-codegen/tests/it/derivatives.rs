//! Single-point `ddx`/`ddy`: sema writes the derivative of the argument into the IR
//! (`Expr::Derivative::single_point`, built from `Expr::StateDifferential` leaves and ordinary
//! nodes), and the interpreter and the JIT evaluate that one expression. These tests check the IR
//! carries the form and that both engines compute the same bits for derivatives of sums, products,
//! quotients, selects, swizzles, constructors, fields and indices of state variables, over random
//! states and differentials (infinities, NaN and signed zeros included).

use metasl_diagnostics::SourceMap;
use metasl_interp::{Interpreter, State, Value};
use metasl_ir::{Axis, Expr, Module, StateVar, Type};
use metasl_jit::{Engine, EngineConfig, StateBlock};
use std::path::Path;

use crate::support::Rng;

/// Linear in state: what single-point kernels accept by default.
const LINEAR: &str = r#"
const float K = 1.5;
const float3x3 M = float3x3(1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0);
struct S { float a; int n; float3 v; };
float3 lin_sum(float k) { return ddx(state::position * 2.0 + state::normal * K - state::motion); }
float lin_quotient(float k) { return ddy(state::position.x / K + state::ray_length / -3.0); }
float2 lin_swizzle(float k) {
    return ddx(state::position.zx * K + state::texture_coordinate[1].yw - state::raster.yy);
}
float4 lin_construct(float k) { return ddy(float4(state::normal.y, state::raster * 0.5, -state::dot_nd)); }
float3 lin_matrix(float k) {
    return ddx(M * state::normal) + ddy(state::tangent_space[2][1] * K + state::texture_du[3] * M);
}
float lin_const(float k) { return ddx(K * state::position.x + 0.25 * state::position.y); }
float lin_field(float k) {
    return ddy(S(state::position.x * K, 3, state::normal).v.z - S(K, 1, state::motion).a);
}
float lin_truncated(float k) { return ddx(float(int(state::position.x * 8.0)) + state::position.y); }
float lin_index(float k) { return ddx(state::position[1] * K + state::texture_coordinate[2][3]); }
"#;

/// Outside the linear rules: accepted with `allow_nonlinear_derivatives` (for quad kernels); the
/// single-point form still applies the product and quotient rules and differentiates both arms of a
/// select.
const NONLINEAR: &str = r#"
float3 nl_product(float k) { return ddx(state::position * state::normal * k); }
float nl_quotient(float k) { return ddy(state::position.x / (state::normal.y + k)); }
float3 nl_select(float k) {
    return ddx(state::position.x > k ? state::normal * state::position.y : -state::motion);
}
float2 nl_swizzle(float k) { return ddy((state::position * state::position).zy / (k + state::normal.xx)); }
float3 nl_matmul(float k) { return ddx(state::tangent_space[0] * state::normal * k); }
float nl_nested(float k) {
    return ddx((state::position.x * state::position.y + k) / (state::normal.z * state::normal.z - k));
}
"#;

fn compile(source: &str, nonlinear: bool) -> Module {
    let mut sm = SourceMap::new();
    let (module, diags) = metasl_sema::pipeline::front_end(
        &mut sm,
        metasl_sema::pipeline::Source::Text(Path::new("derivatives.msl"), source),
        &[],
        &metasl_syntax::NoImports,
        &metasl_sema::Options {
            allow_nonlinear_derivatives: nonlinear,
        },
    );
    let rendered = metasl_diagnostics::render(&sm, &diags);
    module.unwrap_or_else(|| panic!("{rendered}"))
}

/// A float that is usually ordinary, sometimes a signed zero, an infinity or NaN.
fn float(rng: &mut Rng) -> f32 {
    match rng.next_u64() % 40 {
        0 => -0.0,
        1 => 0.0,
        2 => f32::INFINITY,
        3 => f32::NAN,
        _ => rng.uniform(-4.0, 4.0) as f32,
    }
}

fn floats(rng: &mut Rng, n: usize) -> Value {
    Value::Floats((0..n).map(|_| float(rng)).collect())
}

/// A random value (and d/dx, d/dy) for every floating-point state variable the programs read.
fn random_state(rng: &mut Rng) -> State {
    let mut st = State::default();
    for v in [
        StateVar::Position,
        StateVar::Normal,
        StateVar::Motion,
        StateVar::Raster,
        StateVar::RayLength,
        StateVar::DotNd,
        StateVar::TextureCoordinate,
        StateVar::TangentSpace,
        StateVar::TextureDu,
    ] {
        let make = |rng: &mut Rng| match v.ty() {
            Type::Array(e, Some(n)) => Value::Array(
                (0..n)
                    .map(|_| floats(rng, e.component_count().unwrap() as usize))
                    .collect(),
            ),
            Type::FLOAT => Value::Float(float(rng)),
            t => floats(rng, t.component_count().unwrap() as usize),
        };
        let (x, dx, dy) = (make(rng), make(rng), make(rng));
        st.set(v, x);
        st.set_dx(v, dx);
        st.set_dy(v, dy);
    }
    st
}

fn engines_agree(source: &str, nonlinear: bool, seed: u64) {
    let m = compile(source, nonlinear);
    let interp = Interpreter::new(&m).unwrap();
    let unit = Engine::new(EngineConfig::default())
        .unwrap()
        .compile_module(m.clone())
        .unwrap_or_else(|e| panic!("{e}"));
    let names: Vec<&str> = m
        .functions
        .iter()
        .filter(|f| f.name.starts_with("lin_") || f.name.starts_with("nl_"))
        .map(|f| f.name.as_str())
        .collect();
    assert!(names.len() >= 6, "{names:?}");
    let mut rng = Rng(seed);
    for round in 0..200 {
        let st = random_state(&mut rng);
        let block = StateBlock::from_state(&st);
        let k = if round % 7 == 0 { 0.0 } else { float(&mut rng) };
        for name in &names {
            let f = m.find_function(name).unwrap();
            let args = [Value::Float(k)];
            let want = interp
                .call_function_with_state(f, &args, &st)
                .unwrap_or_else(|e| panic!("interpreter, {name}: {e}"))
                .0;
            let got = unit
                .call_id(f, &args, &block)
                .unwrap_or_else(|e| panic!("JIT, {name}: {e}"))
                .0;
            assert_eq!(
                format!("{want:?}"),
                format!("{got:?}"),
                "{name}({k}) at round {round}"
            );
        }
    }
}

#[test]
fn interpreter_and_jit_agree_on_linear_derivatives() {
    engines_agree(LINEAR, false, 0x5eed_0001);
}

#[test]
fn interpreter_and_jit_agree_on_products_quotients_and_selects() {
    engines_agree(NONLINEAR, true, 0x5eed_0002);
}

/// Every `Expr::Derivative` of a module: (function name, axis, has a single-point form).
fn derivatives(m: &Module) -> Vec<(String, Axis, bool)> {
    let mut out = Vec::new();
    for f in &m.functions {
        for node in &f.exprs {
            if let Expr::Derivative {
                axis,
                arg,
                single_point,
            } = &node.kind
            {
                assert_eq!(f.exprs[arg.index()].ty, node.ty);
                out.push((f.name.clone(), *axis, single_point.is_some()));
            }
        }
    }
    out
}

/// Whether the single-point form of the derivative `e` reads a differential along `axis` (and none
/// along the other).
fn form_reads_differentials(f: &metasl_ir::Function, e: metasl_ir::ExprId, axis: Axis) -> bool {
    let Expr::Derivative {
        single_point: Some(form),
        ..
    } = &f.exprs[e.index()].kind
    else {
        return false;
    };
    let (mut todo, mut found) = (vec![*form], false);
    while let Some(e) = todo.pop() {
        let node = &f.exprs[e.index()];
        match &node.kind {
            Expr::StateDifferential { var, axis: a } => {
                assert_eq!(*a, axis, "a differential along the other axis");
                assert_eq!(node.ty, var.ty());
                found = true;
            }
            Expr::State(_) | Expr::Derivative { .. } => {}
            other => todo.extend(other.operands()),
        }
    }
    found
}

#[test]
fn the_ir_of_a_derivative_carries_its_single_point_form() {
    // Every derivative sema accepts by default has a form, and the validator accepted it.
    let m = compile(LINEAR, false);
    metasl_ir::validate(&m).unwrap();
    let ds = derivatives(&m);
    assert_eq!(ds.len(), 10, "{ds:?}");
    assert!(ds.iter().all(|(_, _, form)| *form), "{ds:?}");
    for f in &m.functions {
        for (i, node) in f.exprs.iter().enumerate() {
            if let Expr::Derivative { axis, .. } = node.kind {
                let e = metasl_ir::ExprId(i as u32);
                assert!(form_reads_differentials(f, e, axis), "{}", f.name);
            }
        }
    }
    // The text form shows it: `ddx(ARG; single_point: FORM)` with `dx(state::NAME)` leaves.
    let text = metasl_ir::dump(&m);
    assert!(
        text.contains(
            "ddx((((state::position * convert<float3>(2.0)) + \
             (state::normal * convert<float3>(K#0()))) - state::motion); single_point: \
             ((((dx(state::position) * convert<float3>(2.0)) + \
             (state::position * convert<float3>(0.0))) + \
             ((dx(state::normal) * convert<float3>(K#0())) + \
             (state::normal * convert<float3>(0.0)))) - dx(state::motion)))"
        ),
        "{text}"
    );
    // A swizzle, a field and an index of a derivative stay projections of it.
    assert!(
        text.contains("dx(state::texture_coordinate)[1].yw"),
        "{text}"
    );
    assert!(text.contains("dy(state::texture_du)[3]"), "{text}");
    assert!(
        text.contains(
            "S{((dy(state::position).x * K#0()) + (state::position.x * 0.0)), 0, \
             dy(state::normal)}.v.z"
        ),
        "{text}"
    );
}

#[test]
fn an_argument_outside_the_rules_has_no_form_and_both_engines_refuse_it() {
    const SOURCE: &str = r#"
float twice(float x) { return x * 2.0; }
float nl_builtin(float k) { return ddx(sin(state::position.x) * k); }
float nl_call(float k) { return ddy(twice(state::position.y)); }
float nl_rem(float k) { return ddx(state::position.z % k); }
"#;
    let m = compile(SOURCE, true);
    let ds = derivatives(&m);
    assert_eq!(ds.len(), 3);
    assert!(ds.iter().all(|(_, _, form)| !form), "{ds:?}");
    assert!(metasl_ir::dump(&m).contains("single_point: none)"));
    let interp = Interpreter::new(&m).unwrap();
    let unit = Engine::new(EngineConfig::default())
        .unwrap()
        .compile_module(m.clone())
        .unwrap();
    for name in ["nl_builtin", "nl_call", "nl_rem"] {
        let f = m.find_function(name).unwrap();
        let args = [Value::Float(1.0)];
        let e = interp
            .call_function_with_state(f, &args, &State::default())
            .expect_err(name);
        assert!(e.to_string().contains("not a linear combination"), "{e}");
        let e = unit.call_id(f, &args, &StateBlock::new()).expect_err(name);
        assert!(e.to_string().contains("quad kernel"), "{e}");
    }
}
