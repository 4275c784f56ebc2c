//! Helpers shared by the facade's integration tests: distances between floats, the lane-by-lane
//! comparison of engine results, and running a generated program (`program_gen`) in both engines
//! and comparing every call. Only `std`, the facade and `program_gen`, so the fuzz targets include
//! this file too (`#[path]`) and check generated programs exactly as `differential` does.

use crate::program_gen::{K, Program, Ty};
use metasl::diagnostics::{SourceMap, render};
use metasl::interp::{Interpreter, Value};
use metasl::ir::{FunctionId, Module};
use metasl::syntax::NoImports;
use metasl::{Engine, EngineConfig, FrontendOptions, Source, StateBlock, compile};
use std::path::Path;
use std::sync::OnceLock;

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
/// 0), so the generated helpers and the shaders' functions cross real calls.
pub fn calling_engine() -> &'static Engine {
    static ENGINE: OnceLock<Engine> = OnceLock::new();
    ENGINE.get_or_init(|| {
        Engine::new(EngineConfig {
            inline_limit: 0,
            ..EngineConfig::default()
        })
        .expect("host JIT engine")
    })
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
    let ok_ret = values_match(&want.0, &got.0, ret_bound);
    let ok_outs = want.1.len() == got.1.len()
        && want
            .1
            .iter()
            .zip(&got.1)
            .enumerate()
            .all(|(i, (a, b))| values_match(a, b, out_bounds.get(i).copied().flatten()));
    if ok_ret && ok_outs {
        Ok(())
    } else {
        Err(format!(
            "engines differ on {name}{args:?} (ulp bound of the result {ret_bound:?}, of outs \
             {out_bounds:?}):\n  interpreter: {:?} outs {:?}\n  JIT:         {:?} outs {:?}",
            want.0, want.1, got.0, got.1
        ))
    }
}

/// Compiles a generated program once and compares `f` and every helper on each argument tuple.
pub fn check_program(p: &Program, tuples: &[Args]) -> Result<(), String> {
    let module = compile_text(&p.text)
        .map_err(|d| format!("generated program does not compile:\n{}\n{d}", p.text))?;
    let interp = Interpreter::new(&module).map_err(|e| format!("interpreter: {e}"))?;
    for engine in [engine(), calling_engine()] {
        let unit = engine
            .compile_module(module.clone())
            .map_err(|e| format!("JIT compile failed: {e}\n{}", p.text))?;
        check_program_unit(p, &module, &interp, &unit, tuples)?;
    }
    Ok(())
}

/// [`check_program`] for one compiled unit.
pub fn check_program_unit(
    p: &Program,
    module: &Module,
    interp: &Interpreter,
    unit: &metasl::Unit,
    tuples: &[Args],
) -> Result<(), String> {
    for t in tuples {
        compare_call(
            module,
            interp,
            unit,
            "f",
            &t.main_values(),
            p.ret_bound,
            &[p.q_bound, None],
        )
        .map_err(|e| format!("{e}\nprogram:\n{}", p.text))?;
        for h in &p.helpers {
            let args: Vec<Value> = h
                .params
                .iter()
                .enumerate()
                .map(|(n, (ty, _))| t.value_of(*ty, n))
                .collect();
            compare_call(module, interp, unit, &h.name, &args, None, &[])
                .map_err(|e| format!("{e}\nprogram:\n{}", p.text))?;
        }
    }
    Ok(())
}
