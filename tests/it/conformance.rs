//! The conformance suite: every `// run:` line of `tests/conformance/**/*.msl` is compiled in the scope
//! of its file's globals and evaluated by each engine, then compared with the expected value (computed
//! independently by `tests/conformance/gen.py`). Engines that land later (the JIT, quad kernels, AOT)
//! join [`ENGINES`].

use crate::support::ulp_distance;
use metasl::diagnostics::{SourceMap, render};
use metasl::interp::{Interpreter, Value, parse_value};
use metasl::ir::{FunctionId, Module};
use metasl::syntax::NoImports;
use metasl::{EngineConfig, FrontendOptions, Source, StateBlock, compile_expression};
use std::path::{Path, PathBuf};

type Engine = fn(&Module, FunctionId) -> Result<Value, String>;

fn interpreter(m: &Module, f: FunctionId) -> Result<Value, String> {
    let interp = Interpreter::new(m).map_err(|e| e.to_string())?;
    interp
        .call_function(f, &[])
        .map(|(v, _)| v)
        .map_err(|e| e.to_string())
}

fn jit(m: &Module, f: FunctionId, config: EngineConfig) -> Result<Value, String> {
    let engine = metasl::Engine::new(config).map_err(|e| e.to_string())?;
    let unit = engine
        .compile_module(m.clone())
        .map_err(|e| e.to_string())?;
    unit.call_id(f, &[], &StateBlock::new())
        .map(|(v, _)| v)
        .map_err(|e| e.to_string())
}

fn jit_precise(m: &Module, f: FunctionId) -> Result<Value, String> {
    jit(m, f, EngineConfig::default())
}

/// The quad kernel: all four lanes must give the same value, bit for bit (the run lines read no
/// state, so the lanes compute the same thing), and lane 0 is compared.
fn quad_precise(m: &Module, f: FunctionId) -> Result<Value, String> {
    let engine = metasl::Engine::new(EngineConfig::default()).map_err(|e| e.to_string())?;
    let unit = engine
        .compile_module(m.clone())
        .map_err(|e| e.to_string())?;
    let lanes = unit
        .call_quad_id(f, [&[], &[], &[], &[]], &metasl::QuadState::new())
        .map_err(|e| e.to_string())?;
    let bits = |v: &Value| format!("{v:?}");
    if lanes.iter().any(|l| bits(&l.0) != bits(&lanes[0].0)) {
        return Err(format!(
            "the lanes of the quad differ: {:?}",
            lanes.iter().map(|l| &l.0).collect::<Vec<_>>()
        ));
    }
    Ok(lanes[0].0.clone())
}

const ENGINES: &[(&str, Engine)] = &[
    ("interp", interpreter),
    ("jit", jit_precise),
    ("quad", quad_precise),
];

#[derive(Debug)]
enum Check {
    Exact,
    Ulp(u64),
    Abs(f64),
}

struct RunLine {
    line: usize,
    expr: String,
    expected: String,
    check: Check,
}

fn parse_run_lines(text: &str) -> Vec<RunLine> {
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let Some(rest) = line.trim_start().strip_prefix("// run:") else {
            continue;
        };
        let rest = rest.trim();
        let (pos, exact) = match (rest.rfind(" == "), rest.rfind(" ~= ")) {
            (Some(a), Some(b)) if b > a => (b, false),
            (Some(a), _) => (a, true),
            (None, Some(b)) => (b, false),
            (None, None) => panic!("line {}: run line without `==` or `~=`", i + 1),
        };
        let expr = rest[..pos].trim().to_string();
        let tail = rest[pos + 4..].trim();
        let (expected, check) = if exact {
            (tail.to_string(), Check::Exact)
        } else if let Some(k) = tail.rfind(" ulp ") {
            (
                tail[..k].trim().to_string(),
                Check::Ulp(tail[k + 5..].trim().parse().expect("ulp count")),
            )
        } else if let Some(k) = tail.rfind(" abs ") {
            (
                tail[..k].trim().to_string(),
                Check::Abs(tail[k + 5..].trim().parse().expect("abs bound")),
            )
        } else {
            panic!("line {}: `~=` needs `ulp N` or `abs E`", i + 1)
        };
        out.push(RunLine {
            line: i + 1,
            expr,
            expected,
            check,
        });
    }
    out
}

/// Every scalar lane of a value, as f64 for floats (with the bit pattern kept for exact checks).
#[derive(Debug, Clone, Copy)]
enum Lane {
    Bool(bool),
    Int(i32),
    F32(f32),
    F64(f64),
    Other,
}

fn lanes(v: &Value, out: &mut Vec<Lane>) {
    match v {
        Value::Bool(b) => out.push(Lane::Bool(*b)),
        Value::Int(i) => out.push(Lane::Int(*i)),
        Value::Float(f) => out.push(Lane::F32(*f)),
        Value::Double(d) => out.push(Lane::F64(*d)),
        Value::Bools(v) => out.extend(v.iter().map(|b| Lane::Bool(*b))),
        Value::Ints(v) => out.extend(v.iter().map(|b| Lane::Int(*b))),
        Value::Floats(v) => out.extend(v.iter().map(|b| Lane::F32(*b))),
        Value::Doubles(v) => out.extend(v.iter().map(|b| Lane::F64(*b))),
        Value::Array(items) | Value::Struct(items) => items.iter().for_each(|x| lanes(x, out)),
        Value::BsdfComponents(b) => out.push(Lane::Int(*b as i32)),
        Value::String(_) | Value::Texture(_) => out.push(Lane::Other),
    }
}

fn lane_ok(got: Lane, want: Lane, check: &Check) -> bool {
    match (got, want) {
        (Lane::Bool(a), Lane::Bool(b)) => a == b,
        (Lane::Int(a), Lane::Int(b)) => a == b,
        (Lane::F32(a), Lane::F32(b)) => match check {
            _ if a.is_nan() || b.is_nan() => a.is_nan() && b.is_nan(),
            Check::Exact => a.to_bits() == b.to_bits(),
            _ if a.is_infinite() || b.is_infinite() => a == b,
            Check::Ulp(n) => ulp_distance(a, b) <= *n,
            Check::Abs(e) => (f64::from(a) - f64::from(b)).abs() <= *e,
        },
        (Lane::F64(a), Lane::F64(b)) => match check {
            _ if a.is_nan() || b.is_nan() => a.is_nan() && b.is_nan(),
            Check::Exact => a.to_bits() == b.to_bits(),
            Check::Ulp(_) => a == b || ((a - b).abs() <= 1e-12 * a.abs().max(b.abs())),
            Check::Abs(e) => (a - b).abs() <= *e,
        },
        _ => false,
    }
}

fn values_match(got: &Value, want: &Value, check: &Check) -> bool {
    let (mut g, mut w) = (Vec::new(), Vec::new());
    lanes(got, &mut g);
    lanes(want, &mut w);
    g.len() == w.len() && g.iter().zip(&w).all(|(a, b)| lane_ok(*a, *b, check))
}

fn files_under(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|x| x == "msl") {
                out.push(p);
            }
        }
    }
    out.sort();
    out
}

fn run_area(area: &str) {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/conformance")
        .join(area);
    let files = files_under(&dir);
    assert!(
        !files.is_empty(),
        "no conformance files in {}",
        dir.display()
    );
    let mut failures = Vec::new();
    let mut count = 0;
    for path in &files {
        let text = std::fs::read_to_string(path).unwrap();
        let rel = path
            .strip_prefix(Path::new(env!("CARGO_MANIFEST_DIR")))
            .unwrap()
            .display()
            .to_string();
        for run in parse_run_lines(&text) {
            count += 1;
            let mut sources = SourceMap::new();
            let (compiled, diags) = compile_expression(
                &mut sources,
                Some(Source::Text(Path::new(&rel), &text)),
                &run.expr,
                &NoImports,
                &FrontendOptions::default(),
            );
            let Some((module, func)) = compiled else {
                failures.push(format!(
                    "{rel}:{}: `{}` does not compile:\n{}",
                    run.line,
                    run.expr,
                    render(&sources, &diags)
                ));
                continue;
            };
            let ty = module.function(func).ret.clone();
            let want = match parse_value(&run.expected, &ty, &module) {
                Ok(v) => v,
                Err(e) => {
                    failures.push(format!(
                        "{rel}:{}: expected value `{}` does not read as `{}`: {e}",
                        run.line,
                        run.expected,
                        module.type_name(&ty)
                    ));
                    continue;
                }
            };
            for (engine, eval) in ENGINES {
                // A panic names the line instead of ending the whole area.
                let result =
                    std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| eval(&module, func)))
                        .unwrap_or_else(|_| Err("panicked".into()));
                match result {
                    Ok(got) if values_match(&got, &want, &run.check) => {}
                    Ok(got) => failures.push(format!(
                        "{rel}:{}: [{engine}] `{}` gave {}, expected {} ({:?})",
                        run.line,
                        run.expr,
                        metasl::interp::format_value(&got, &ty, &module),
                        run.expected,
                        run.check
                    )),
                    Err(e) => failures.push(format!(
                        "{rel}:{}: [{engine}] `{}` failed: {e}",
                        run.line, run.expr
                    )),
                }
            }
        }
    }
    assert!(count > 0);
    assert!(
        failures.is_empty(),
        "{} of {count} conformance checks failed in {area}:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

#[test]
fn math() {
    run_area("math");
}

#[test]
fn geometric() {
    run_area("geometric");
}

#[test]
fn spectrum() {
    run_area("spectrum");
}

#[test]
fn bsdf() {
    run_area("bsdf");
}

#[test]
fn operators() {
    run_area("operators");
}

#[test]
fn control() {
    run_area("control");
}

#[test]
fn run_line_parsing() {
    let lines = parse_run_lines(
        "// run: (1 == 1) == true\n// run: sin(1.0) ~= 0.84 ulp 2\n// run: x ~= 1 abs 1e-6\n",
    );
    assert_eq!(lines[0].expr, "(1 == 1)");
    assert!(matches!(lines[1].check, Check::Ulp(2)));
    assert!(matches!(lines[2].check, Check::Abs(e) if e == 1e-6));
    assert!(!lane_ok(Lane::F32(0.0), Lane::F32(-0.0), &Check::Exact));
    assert!(lane_ok(
        Lane::F32(f32::NAN),
        Lane::F32(f32::NAN),
        &Check::Exact
    ));
    assert_eq!(ulp_distance(1.0, f32::from_bits(1.0f32.to_bits() + 2)), 2);
    assert_eq!(ulp_distance(-0.0, 0.0), 0);
}
