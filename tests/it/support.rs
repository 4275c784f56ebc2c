//! Helpers shared by the facade's integration tests: distances between floats, the lane-by-lane
//! comparison of engine results, and running a generated program (`program_gen`) in both engines
//! and comparing every call, also at the edge of its budget (`check_budgets`). Only `std`, the facade
//! and `program_gen`, so the fuzz targets include this file too (`#[path]`) and check generated
//! programs exactly as `differential` does.

use crate::program_gen::{K, Program, Ty};
use metasl::diagnostics::{SourceMap, render};
use metasl::interp::{InterpError, Interpreter, Options, Value};
use metasl::ir::{FunctionId, Module};
use metasl::syntax::NoImports;
use metasl::{CallError, Engine, EngineConfig, FrontendOptions, Source, StateBlock, compile};
use std::path::Path;
use std::sync::OnceLock;

#[path = "../common/process.rs"]
mod process;
pub use process::in_own_process;
#[cfg(target_os = "linux")]
pub use process::rss_bytes;

/// Distance in representable f32 values (`-0` and `+0` are 0 apart, `MAX` and `inf` 1).
pub fn ulp_distance(a: f32, b: f32) -> u64 {
    let key = |x: f32| {
        let i = x.to_bits() as i32;
        if i < 0 {
            i64::from(i32::MIN) - i64::from(i)
        } else {
            i64::from(i)
        }
    };
    (key(a) - key(b)).unsigned_abs()
}

/// Whether two float lanes agree: bit for bit without a bound (NaN matches any NaN, `-0` is not `+0`);
/// with a bound, within that many ulps or within the smallest normal absolutely.
pub fn float_lanes_match(a: f32, b: f32, bound: Option<u32>) -> bool {
    if a.is_nan() || b.is_nan() {
        return a.is_nan() && b.is_nan();
    }
    match bound {
        None => a.to_bits() == b.to_bits(),
        Some(u) => {
            a == b
                || ulp_distance(a, b) <= u64::from(u)
                || (f64::from(a) - f64::from(b)).abs() <= f64::from(f32::MIN_POSITIVE)
        }
    }
}

/// Compares two values lane by lane; `bound` applies to float lanes.
pub fn values_match(x: &Value, y: &Value, bound: Option<u32>) -> bool {
    match (x, y) {
        (Value::Float(a), Value::Float(b)) => float_lanes_match(*a, *b, bound),
        (Value::Floats(a), Value::Floats(b)) => {
            a.len() == b.len()
                && a.iter()
                    .zip(b)
                    .all(|(a, b)| float_lanes_match(*a, *b, bound))
        }
        (Value::Array(a), Value::Array(b)) | (Value::Struct(a), Value::Struct(b)) => {
            a.len() == b.len() && a.iter().zip(b).all(|(a, b)| values_match(a, b, bound))
        }
        _ => x == y,
    }
}

/// One argument tuple for `f`: `a b i j p u w k q` (`r` is `out`).
#[derive(Clone, Debug)]
pub struct Args {
    pub f: [f32; 2],
    pub i: [i32; 2],
    pub p: bool,
    pub u: [f32; 3],
    pub w: [f32; 4],
    pub k: [i32; 3],
    pub q: f32,
}

impl Args {
    pub fn main_values(&self) -> Vec<Value> {
        vec![
            Value::Float(self.f[0]),
            Value::Float(self.f[1]),
            Value::Int(self.i[0]),
            Value::Int(self.i[1]),
            Value::Bool(self.p),
            Value::Floats(self.u.to_vec()),
            Value::Floats(self.w.to_vec()),
            Value::Ints(self.k.to_vec()),
            Value::Float(self.q),
            Value::Int(0),
        ]
    }

    /// A value of `ty` built from the tuple (for calling helpers from the host).
    pub fn value_of(&self, ty: Ty, n: usize) -> Value {
        let fl = |i: usize| [self.f[0], self.f[1], self.q, self.u[0], self.w[3]][(n + i) % 5];
        let il = |i: usize| [self.i[0], self.i[1], self.k[0], self.k[1], self.k[2]][(n + i) % 5];
        match (ty.k, ty.n) {
            (K::Bool, _) => Value::Bool(self.p ^ (n % 2 == 1)),
            (K::Int, 1) => Value::Int(il(0)),
            (K::Int, m) => Value::Ints((0..m as usize).map(il).collect()),
            (K::Float, 1) => Value::Float(fl(0)),
            (K::Float, m) => Value::Floats((0..m as usize).map(fl).collect()),
        }
    }
}

pub fn engine() -> &'static Engine {
    static ENGINE: OnceLock<Engine> = OnceLock::new();
    ENGINE.get_or_init(|| Engine::new(EngineConfig::default()).expect("host JIT engine"))
}

/// An engine that calls, rather than inlines, every global function it can (`EngineConfig::inline_limit`
/// 0), so the generated helpers and the shaders' functions cross real calls; with budget and interrupt
/// checks, so the budget crosses them too (its calls start with `u64::MAX` units: unbounded in effect,
/// [`check_budgets`] sets others per call).
pub fn calling_engine() -> &'static Engine {
    static ENGINE: OnceLock<Engine> = OnceLock::new();
    ENGINE.get_or_init(|| {
        Engine::new(EngineConfig {
            inline_limit: 0,
            budget: Some(u64::MAX),
            interruptible: true,
            ..EngineConfig::default()
        })
        .expect("host JIT engine")
    })
}

/// The default engine with budget and interrupt checks (see [`calling_engine`]).
pub fn checked_engine() -> &'static Engine {
    static ENGINE: OnceLock<Engine> = OnceLock::new();
    ENGINE.get_or_init(|| {
        Engine::new(EngineConfig {
            budget: Some(u64::MAX),
            interruptible: true,
            ..EngineConfig::default()
        })
        .expect("host JIT engine")
    })
}

/// The most units [`check_budgets`] searches for a call's need: generated programs need far fewer.
pub const BUDGET_SEARCH_CAP: u64 = 1 << 20;

/// The fewest units `completes` is true for, if at most `cap` (it must be monotonic, as the budget of a
/// deterministic call is): doubling, then bisecting.
pub fn fewest_units(cap: u64, mut completes: impl FnMut(u64) -> bool) -> Option<u64> {
    let mut hi = 1;
    while !completes(hi) {
        if hi >= cap {
            return None;
        }
        hi = (hi * 2).min(cap);
    }
    // `lo` fails (or is below every success), `hi` completes.
    let mut lo = hi / 2;
    if lo == 0 && completes(0) {
        return Some(0);
    }
    while hi - lo > 1 {
        let mid = lo + (hi - lo) / 2;
        if completes(mid) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    Some(hi)
}

/// Runs `name` on `args` at the edge of its budget in both engines: `bounded` (an interpreter with a
/// budget) finds the fewest units the call completes with; then the JIT (`unit`, compiled with budget
/// checks) must complete with exactly as many, giving the interpreter's results, and both engines must
/// fail with the same budget error, one unit short and at half the need (where the failure is somewhere
/// in the middle of the call: inside a loop, a helper, a call out of line). A call needing more than
/// [`BUDGET_SEARCH_CAP`] must fail in both at the cap. Returns the need (`None`: beyond the cap).
pub fn compare_budgets(
    m: &Module,
    bounded: &mut Interpreter<'_>,
    unit: &metasl::Unit,
    name: &str,
    args: &[Value],
    ret_bound: Option<u32>,
    out_bounds: &[Option<u32>],
) -> Result<Option<u64>, String> {
    let fid = function_id(m, name);
    let mut interp_at = |units: u64| {
        bounded.set_budget(Some(units));
        bounded.call_function(fid, args)
    };
    let jit_at = |units: u64| {
        let unit = unit.with_budget(units).expect("a unit with budget checks");
        unit.call_id(fid, args, &StateBlock::new())
    };
    let fails_alike = |units: u64, interp: Result<(Value, Vec<Value>), InterpError>| {
        let jit = jit_at(units);
        match (&interp, &jit) {
            (Err(InterpError::BudgetExhausted(a)), Err(CallError::BudgetExhausted(b)))
                if *a == units && *b == units =>
            {
                let a = interp.as_ref().map(|_| ()).unwrap_err().to_string();
                let b = jit.as_ref().map(|_| ()).unwrap_err().to_string();
                if a == b {
                    Ok(())
                } else {
                    Err(format!(
                        "{name}{args:?}: the budget errors read differently: {a} / {b}"
                    ))
                }
            }
            _ => Err(format!(
                "{name}{args:?} with a budget of {units} units: interpreter {interp:?}, JIT {jit:?}                  (both should exceed it)"
            )),
        }
    };
    let need = fewest_units(BUDGET_SEARCH_CAP, |units| match interp_at(units) {
        Ok(_) => true,
        Err(InterpError::BudgetExhausted(_)) => false,
        Err(e) => panic!("interpreter failed on {name}{args:?}: {e}"),
    });
    let Some(need) = need else {
        let at_cap = interp_at(BUDGET_SEARCH_CAP);
        return fails_alike(BUDGET_SEARCH_CAP, at_cap).map(|()| None);
    };
    let want = interp_at(need).expect("completes with what it needs");
    let got = jit_at(need).map_err(|e| {
        format!("{name}{args:?} needs {need} units in the interpreter, but the JIT: {e}")
    })?;
    let ok_outs = want.1.len() == got.1.len()
        && want
            .1
            .iter()
            .zip(&got.1)
            .enumerate()
            .all(|(i, (a, b))| values_match(a, b, out_bounds.get(i).copied().flatten()));
    if !values_match(&want.0, &got.0, ret_bound) || !ok_outs {
        return Err(format!(
            "engines differ on {name}{args:?} at a budget of {need} units:
  interpreter: {:?} outs              {:?}
  JIT:         {:?} outs {:?}",
            want.0, want.1, got.0, got.1
        ));
    }
    for short in [need - 1, need / 2] {
        let interp = interp_at(short);
        fails_alike(short, interp)?;
    }
    Ok(Some(need))
}

pub fn compile_text(text: &str) -> Result<Module, String> {
    let mut sources = SourceMap::new();
    let (module, diags) = compile(
        &mut sources,
        Source::Text(Path::new("gen.msl"), text),
        &NoImports,
        &FrontendOptions::default(),
    );
    module.ok_or_else(|| render(&sources, &diags))
}

pub fn function_id(m: &Module, name: &str) -> FunctionId {
    let i = m
        .functions
        .iter()
        .position(|f| f.name == name)
        .unwrap_or_else(|| panic!("no function `{name}` in the module"));
    FunctionId(i as u32)
}

/// Runs `name` on `args` in both engines; `Err` describes a difference.
pub fn compare_call(
    m: &Module,
    interp: &Interpreter<'_>,
    unit: &metasl::Unit,
    name: &str,
    args: &[Value],
    ret_bound: Option<u32>,
    out_bounds: &[Option<u32>],
) -> Result<(), String> {
    let fid = function_id(m, name);
    let want = interp
        .call_function(fid, args)
        .map_err(|e| format!("interpreter failed on {name}{args:?}: {e}"))?;
    let got = unit
        .call_id(fid, args, &StateBlock::new())
        .map_err(|e| format!("JIT failed on {name}{args:?}: {e}"))?;
    if results_match(&want, &got, ret_bound, out_bounds) {
        Ok(())
    } else {
        Err(format!(
            "engines differ on {name}{args:?} (ulp bound of the result {ret_bound:?}, of outs \
             {out_bounds:?}):\n  interpreter: {:?} outs {:?}\n  JIT:         {:?} outs {:?}",
            want.0, want.1, got.0, got.1
        ))
    }
}

/// Whether two calls' results (the return value and the `out` values) agree within the bounds.
fn results_match(
    want: &(Value, Vec<Value>),
    got: &(Value, Vec<Value>),
    ret_bound: Option<u32>,
    out_bounds: &[Option<u32>],
) -> bool {
    values_match(&want.0, &got.0, ret_bound)
        && want.1.len() == got.1.len()
        && want
            .1
            .iter()
            .zip(&got.1)
            .enumerate()
            .all(|(i, (a, b))| values_match(a, b, out_bounds.get(i).copied().flatten()))
}

/// Compiles a generated program once per engine and compares `f` and every helper on each argument
/// tuple: without budget checks ([`engine`]), and with them, inlined ([`checked_engine`]) and called
/// ([`calling_engine`]), where every call is also compared at the edge of its budget ([`check_budgets`]).
pub fn check_program(p: &Program, tuples: &[Args]) -> Result<(), String> {
    let module = compile_text(&p.text)
        .map_err(|d| format!("generated program does not compile:\n{}\n{d}", p.text))?;
    let interp = Interpreter::new(&module).map_err(|e| format!("interpreter: {e}"))?;
    let mut bounded = Interpreter::with_options(
        &module,
        Options {
            budget: Some(0),
            interrupt: None,
        },
        Default::default(),
    )
    .map_err(|e| format!("interpreter: {e}"))?;
    for (engine, checked) in [
        (engine(), false),
        (checked_engine(), true),
        (calling_engine(), true),
    ] {
        let unit = engine
            .compile_module(module.clone())
            .map_err(|e| format!("JIT compile failed: {e}\n{}", p.text))?;
        check_program_unit(p, &module, &interp, &unit, tuples)?;
        if checked {
            check_budgets(p, &module, &mut bounded, &unit, tuples)?;
        } else {
            check_quads(p, &module, &interp, &unit, tuples)?;
        }
    }
    Ok(())
}

/// The quad kernels of a generated program: `f` and every helper called on four argument tuples at
/// once (lane `j` gets tuple `j`, so branches, loops and early returns diverge between the lanes) give,
/// in each lane, the single-point JIT's result and the interpreter's: bit for bit, or within the
/// program's bounds where transcendentals come in.
pub fn check_quads(
    p: &Program,
    module: &Module,
    interp: &Interpreter,
    unit: &metasl::Unit,
    tuples: &[Args],
) -> Result<(), String> {
    let with_text = |e: String| format!("{e}\nprogram:\n{}", p.text);
    for quad in tuples.chunks_exact(metasl::QUAD) {
        // (name, each lane's arguments, the result's ulp bound, the `out` arguments' bounds)
        type QuadCall = (String, Vec<Vec<Value>>, Option<u32>, Vec<Option<u32>>);
        let mut calls: Vec<QuadCall> = vec![(
            "f".into(),
            quad.iter().map(Args::main_values).collect(),
            p.ret_bound,
            vec![p.q_bound, None],
        )];
        for h in &p.helpers {
            let lanes = quad
                .iter()
                .map(|t| {
                    h.params
                        .iter()
                        .enumerate()
                        .map(|(n, (ty, _))| t.value_of(*ty, n))
                        .collect()
                })
                .collect();
            calls.push((h.name.clone(), lanes, None, Vec::new()));
        }
        for (name, lanes, ret_bound, out_bounds) in calls {
            let fid = function_id(module, &name);
            let got = unit
                .call_quad_id(
                    fid,
                    std::array::from_fn(|j| &lanes[j][..]),
                    &metasl::QuadState::new(),
                )
                .map_err(|e| with_text(format!("quad kernel failed on {name}: {e}")))?;
            for (j, args) in lanes.iter().enumerate() {
                let single = unit
                    .call_id(fid, args, &StateBlock::new())
                    .map_err(|e| with_text(format!("JIT failed on {name}{args:?}: {e}")))?;
                // Bit for bit, except where transcendentals come in (the program's bounds): the
                // quad kernel's are the vector polynomials of precise mode, not libm.
                if !results_match(&single, &got[j], ret_bound, &out_bounds) {
                    return Err(with_text(format!(
                        "quad lane {j} differs from the single-point call of {name}{args:?}:\n  \
                         quad:   {:?}\n  single: {single:?}",
                        got[j]
                    )));
                }
                let want = interp
                    .call_function(fid, args)
                    .map_err(|e| format!("interpreter failed on {name}{args:?}: {e}"))?;
                if !results_match(&want, &got[j], ret_bound, &out_bounds) {
                    return Err(with_text(format!(
                        "quad lane {j} differs from the interpreter on {name}{args:?}:\n  \
                         interpreter: {want:?}\n  quad: {:?}",
                        got[j]
                    )));
                }
            }
        }
    }
    Ok(())
}

/// Calls `compare` on every call the differential tests make of a generated program: `f` and every
/// helper on each argument tuple (name, arguments, the result's ulp bound, the `out` arguments' bounds),
/// adding the program's text to a failure.
fn each_call(
    p: &Program,
    tuples: &[Args],
    mut compare: impl FnMut(&str, &[Value], Option<u32>, &[Option<u32>]) -> Result<(), String>,
) -> Result<(), String> {
    let with_text = |e: String| format!("{e}\nprogram:\n{}", p.text);
    for t in tuples {
        compare("f", &t.main_values(), p.ret_bound, &[p.q_bound, None]).map_err(with_text)?;
        for h in &p.helpers {
            let args: Vec<Value> = h
                .params
                .iter()
                .enumerate()
                .map(|(n, (ty, _))| t.value_of(*ty, n))
                .collect();
            compare(&h.name, &args, None, &[]).map_err(with_text)?;
        }
    }
    Ok(())
}

/// [`compare_budgets`] of `f` and every helper of a generated program on each argument tuple.
pub fn check_budgets(
    p: &Program,
    module: &Module,
    bounded: &mut Interpreter<'_>,
    unit: &metasl::Unit,
    tuples: &[Args],
) -> Result<(), String> {
    each_call(p, tuples, |name, args, ret, outs| {
        compare_budgets(module, bounded, unit, name, args, ret, outs).map(|_| ())
    })
}

/// [`check_program`] for one compiled unit.
pub fn check_program_unit(
    p: &Program,
    module: &Module,
    interp: &Interpreter,
    unit: &metasl::Unit,
    tuples: &[Args],
) -> Result<(), String> {
    each_call(p, tuples, |name, args, ret, outs| {
        compare_call(module, interp, unit, name, args, ret, outs)
    })
}
