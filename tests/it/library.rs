//! The library-style examples (`examples/library/`, the shader-library dialect of dialect section
//! 11): every `.msl` file there compiles, with the folder as import path, without a single
//! diagnostic (warnings included), and every case of `examples/library/expected.txt` (inputs, state,
//! outputs worked out by hand, one case a line with its calculation in comments above it) gives its
//! expected outputs on the interpreter and on the JIT, generic and specialised, and on the quad kernel
//! (the case's point in all four lanes), and the engines agree
//! with each other within a few ulp. Every shader of the folder has at least two cases at different
//! inputs or state, so none is only parsed.

use crate::support::{engine, float_lanes_match};
use metasl::diagnostics::{SourceMap, render};
use metasl::interp::{Interpreter, Method, State, Value, parse_value};
use metasl::ir::{Module, StateVar, Type, VarRole};
use metasl::syntax::SourceLoader;
use metasl::{FrontendOptions, Source, StateBlock, compile};
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// Relative tolerance of a result against its hand-worked value (an absolute one near zero).
const REL_TOLERANCE: f64 = 1e-6;
const ABS_TOLERANCE: f64 = 1e-7;
/// How far apart, in ulp, the two engines' float lanes may be.
const ENGINE_ULPS: u32 = 4;

fn library_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/library")
}

/// Reads sources and imports from the file system (regular files only).
struct FsLoader;

impl SourceLoader for FsLoader {
    fn read(&self, path: &Path) -> Result<Option<Vec<u8>>, String> {
        if !path.is_file() {
            return Ok(None);
        }
        std::fs::read(path)
            .map(Some)
            .map_err(|e| format!("{}: {e}", path.display()))
    }
}

/// The `.msl` files of `dir` (not its subfolders: those hold the included headers), sorted.
fn shader_files(dir: &Path) -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_file() && p.extension().is_some_and(|x| x == "msl"))
        .collect();
    files.sort();
    files
}

/// Compiles `file` with its folder as import path; any diagnostic at all is an error.
fn compile_file(file: &Path) -> Result<Module, String> {
    let mut sources = SourceMap::new();
    let options = FrontendOptions {
        include_dirs: vec![file.parent().unwrap().to_path_buf()],
        ..FrontendOptions::default()
    };
    let (module, diags) = compile(&mut sources, Source::Path(file), &FsLoader, &options);
    match module {
        Some(m) if diags.is_empty() => Ok(m),
        _ => Err(render(&sources, &diags)),
    }
}

/// One line of the data file.
struct Case {
    line: usize,
    file: String,
    shader: String,
    inputs: Vec<(String, String)>,
    state: Vec<(String, String)>,
    outputs: Vec<(String, String)>,
}

impl Case {
    fn at(&self, data: &Path) -> String {
        format!(
            "{}:{}: {} {}",
            data.display(),
            self.line,
            self.file,
            self.shader
        )
    }
}

/// `name=value; name=value` (or `-`): the pairs, in order.
fn assignments(part: &str) -> Result<Vec<(String, String)>, String> {
    let part = part.trim();
    if part == "-" {
        return Ok(Vec::new());
    }
    part.split(';')
        .map(|a| {
            let (name, value) = a
                .split_once('=')
                .ok_or_else(|| format!("`{}` is not `name=value`", a.trim()))?;
            Ok((name.trim().to_string(), value.trim().to_string()))
        })
        .collect()
}

/// The cases of the data file; a case without a comment line just above it (its hand calculation)
/// is an error, and so is a line that is not a case.
fn parse_cases(text: &str, data: &Path) -> Result<Vec<Case>, String> {
    let mut cases = Vec::new();
    let mut commented = false;
    for (i, raw) in text.lines().enumerate() {
        let line = raw.trim();
        let at = format!("{}:{}", data.display(), i + 1);
        if line.is_empty() {
            commented = false;
            continue;
        }
        if line.starts_with('#') {
            commented = true;
            continue;
        }
        if !commented {
            return Err(format!(
                "{at}: a case needs its hand calculation in a comment line just above it"
            ));
        }
        commented = false;
        let parts: Vec<&str> = line.split('|').collect();
        let [head, inputs, state, outputs] = parts[..] else {
            return Err(format!(
                "{at}: expected `FILE SHADER | INPUTS | STATE | OUTPUTS`, found {} part(s)",
                parts.len()
            ));
        };
        let mut words = head.split_whitespace();
        let (Some(file), Some(shader), None) = (words.next(), words.next(), words.next()) else {
            return Err(format!("{at}: expected `FILE SHADER` before the first `|`"));
        };
        let case = Case {
            line: i + 1,
            file: file.to_string(),
            shader: shader.to_string(),
            inputs: assignments(inputs).map_err(|e| format!("{at}: inputs: {e}"))?,
            state: assignments(state).map_err(|e| format!("{at}: state: {e}"))?,
            outputs: assignments(outputs).map_err(|e| format!("{at}: outputs: {e}"))?,
        };
        if case.outputs.is_empty() {
            return Err(format!("{at}: a case checks at least one output"));
        }
        cases.push(case);
    }
    Ok(cases)
}

/// The type of the shader variable `name`: an input when `inputs`, else an output.
fn var_type(m: &Module, shader: &str, name: &str, inputs: bool) -> Result<Type, String> {
    let sid = m
        .find_shader(shader)
        .ok_or_else(|| format!("no shader `{shader}`"))?;
    let role = if inputs {
        VarRole::Input
    } else {
        VarRole::Output
    };
    m.shaders[sid.index()]
        .vars
        .iter()
        .find(|v| v.name == name && v.role == role)
        .map(|v| v.ty.clone())
        .ok_or_else(|| format!("`{shader}` has no {role:?} `{name}`"))
}

/// `name=value` pairs read as values of the shader's inputs.
fn input_values(m: &Module, case: &Case) -> Result<Vec<(String, Value)>, String> {
    case.inputs
        .iter()
        .map(|(name, text)| {
            let ty = var_type(m, &case.shader, name, true)?;
            let v = parse_value(text, &ty, m).map_err(|e| format!("input `{name}`: {e}"))?;
            Ok((name.clone(), v))
        })
        .collect()
}

/// The default state with the case's state variables set (`name[i]` sets one texture space).
fn case_state(m: &Module, case: &Case) -> Result<State, String> {
    let mut state = State::default();
    for (key, text) in &case.state {
        let (name, index) = match key.split_once('[') {
            Some((n, rest)) => {
                let i: usize = rest
                    .strip_suffix(']')
                    .and_then(|i| i.parse().ok())
                    .ok_or_else(|| format!("state `{key}`: expected `name[index]`"))?;
                (n, Some(i))
            }
            None => (key.as_str(), None),
        };
        let var =
            StateVar::from_name(name).ok_or_else(|| format!("`{name}` is no state variable"))?;
        let value = match (index, var.ty()) {
            (None, ty) => parse_value(text, &ty, m).map_err(|e| format!("state `{key}`: {e}"))?,
            (Some(i), Type::Array(elem, Some(n))) if (i as u32) < n => {
                let elem =
                    parse_value(text, &elem, m).map_err(|e| format!("state `{key}`: {e}"))?;
                let Value::Array(mut items) = state.get(var).clone() else {
                    unreachable!("a per-space state variable holds an array")
                };
                items[i] = elem;
                Value::Array(items)
            }
            (Some(_), _) => return Err(format!("state `{key}`: no such element")),
        };
        state.set(var, value);
    }
    Ok(state)
}

/// Whether `got` is `want` within the hand-calculation tolerance, lane by lane.
fn near_expected(got: &Value, want: &Value) -> bool {
    let close = |g: f32, w: f32| {
        let (g, w) = (f64::from(g), f64::from(w));
        (g - w).abs() <= REL_TOLERANCE * w.abs() + ABS_TOLERANCE
    };
    match (got, want) {
        (Value::Float(g), Value::Float(w)) => close(*g, *w),
        (Value::Floats(g), Value::Floats(w)) => {
            g.len() == w.len() && g.iter().zip(w).all(|(g, w)| close(*g, *w))
        }
        (Value::Array(g), Value::Array(w)) | (Value::Struct(g), Value::Struct(w)) => {
            g.len() == w.len() && g.iter().zip(w).all(|(g, w)| near_expected(g, w))
        }
        _ => got == want,
    }
}

/// Whether the two engines agree within [`ENGINE_ULPS`].
fn engines_agree(a: &Value, b: &Value) -> bool {
    let lanes = |a: &[f32], b: &[f32]| {
        a.len() == b.len()
            && a.iter()
                .zip(b)
                .all(|(x, y)| float_lanes_match(*x, *y, Some(ENGINE_ULPS)))
    };
    match (a, b) {
        (Value::Float(x), Value::Float(y)) => lanes(&[*x], &[*y]),
        (Value::Floats(x), Value::Floats(y)) => lanes(x, y),
        (Value::Array(x), Value::Array(y)) | (Value::Struct(x), Value::Struct(y)) => {
            x.len() == y.len() && x.iter().zip(y).all(|(x, y)| engines_agree(x, y))
        }
        _ => a == b,
    }
}

/// Runs one case on the interpreter and on the JIT (generic, then specialised to its inputs);
/// `Err` says what differs.
fn run_case(m: &Module, unit: &metasl::Unit, case: &Case) -> Result<(), String> {
    let inputs = input_values(m, case)?;
    let inputs: Vec<(&str, Value)> = inputs
        .iter()
        .map(|(n, v)| (n.as_str(), v.clone()))
        .collect();
    let state = case_state(m, case)?;
    let sid = m
        .find_shader(&case.shader)
        .ok_or_else(|| format!("no shader `{}`", case.shader))?;
    let interp = Interpreter::new(m).map_err(|e| format!("interpreter: {e}"))?;
    let mut a = interp
        .instantiate(sid, &inputs)
        .map_err(|e| format!("interpreter instantiation: {e}"))?;
    interp
        .call_method(&mut a, Method::Name("main"), &state)
        .map_err(|e| format!("interpreter main: {e}"))?;
    let mut problems = Vec::new();
    // The single-point JIT, generic and specialised, then the quad kernel with the case's point in all
    // four lanes (each lane read).
    for (specialized, quad_lane) in [
        (false, None),
        (true, None),
        (false, Some(0)),
        (false, Some(3)),
    ] {
        let mut b = unit
            .instantiate(&case.shader, &inputs)
            .map_err(|e| format!("JIT instantiation: {e}"))?;
        if specialized {
            b.specialize().map_err(|e| format!("JIT specialise: {e}"))?;
        }
        let point = StateBlock::from_state(&state);
        match quad_lane {
            None => b
                .shade(&point)
                .map_err(|e| format!("JIT shade (specialised {specialized}): {e}"))?,
            Some(_) => b
                .shade_quad(&metasl::QuadState::from_points([
                    &point, &point, &point, &point,
                ]))
                .map_err(|e| format!("quad shade: {e}"))?,
        }
        for (name, text) in &case.outputs {
            let ty = var_type(m, &case.shader, name, false)?;
            let want = parse_value(text, &ty, m).map_err(|e| format!("output `{name}`: {e}"))?;
            let got_i = a
                .get(m, name)
                .cloned()
                .ok_or_else(|| format!("interpreter: no output `{name}`"))?;
            let got_j = match quad_lane {
                None => b.get(name),
                Some(lane) => b.get_lane(name, lane),
            }
            .ok_or_else(|| format!("JIT: no output `{name}`"))?;
            let engine = match (specialized, quad_lane) {
                (true, _) => "JIT (specialised)".to_string(),
                (false, None) => "JIT".to_string(),
                (false, Some(lane)) => format!("quad kernel, lane {lane}"),
            };
            if !specialized && quad_lane.is_none() && !near_expected(&got_i, &want) {
                problems.push(format!(
                    "{name}: interpreter {got_i:?}, expected {want:?} ({text})"
                ));
            }
            if !near_expected(&got_j, &want) {
                problems.push(format!(
                    "{name}: {engine} {got_j:?}, expected {want:?} ({text})"
                ));
            }
            if !engines_agree(&got_i, &got_j) {
                problems.push(format!(
                    "{name}: interpreter {got_i:?} and {engine} {got_j:?} differ by more than \
                     {ENGINE_ULPS} ulp"
                ));
            }
        }
    }
    if problems.is_empty() {
        Ok(())
    } else {
        Err(problems.join("\n    "))
    }
}

/// Compiles every `.msl` file of `dir` and runs every case of `data` on both engines; checks that
/// every shader of the folder has at least two cases at different inputs or state. Panics with
/// every failure, each at its `FILE:LINE`.
fn check_library(dir: &Path, data: &Path, min_files: usize) {
    let files = shader_files(dir);
    assert!(
        files.len() >= min_files,
        "only {} shader files in {}",
        files.len(),
        dir.display()
    );
    let mut failures = Vec::new();
    let mut units: BTreeMap<String, (Module, metasl::Unit)> = BTreeMap::new();
    for file in &files {
        let name = file.file_name().unwrap().to_str().unwrap().to_string();
        let module = match compile_file(file) {
            Ok(m) => m,
            Err(diags) => {
                failures.push(format!("{name} does not check cleanly:\n{diags}"));
                continue;
            }
        };
        let unit = match engine().compile_module(module.clone()) {
            Ok(u) => u,
            Err(e) => {
                failures.push(format!("{name}: the JIT does not compile it: {e}"));
                continue;
            }
        };
        if let Err(e) = unit.compile_all() {
            failures.push(format!(
                "{name}: the JIT does not compile every function: {e}"
            ));
        }
        units.insert(name, (module, unit));
    }
    let text = std::fs::read_to_string(data).unwrap_or_else(|e| panic!("{}: {e}", data.display()));
    let cases = parse_cases(&text, data).unwrap_or_else(|e| panic!("{e}"));
    // Per shader of each file, the distinct (inputs, state) the cases give it.
    let mut covered: BTreeMap<(String, String), BTreeSet<String>> = BTreeMap::new();
    for case in &cases {
        covered
            .entry((case.file.clone(), case.shader.clone()))
            .or_default()
            .insert(format!("{:?} {:?}", case.inputs, case.state));
        let Some((m, unit)) = units.get(&case.file) else {
            if !files
                .iter()
                .any(|f| f.file_name().unwrap() == case.file.as_str())
            {
                failures.push(format!("{}: no file `{}`", case.at(data), case.file));
            }
            continue;
        };
        if let Err(e) = run_case(m, unit, case) {
            failures.push(format!("{}:\n    {e}", case.at(data)));
        }
    }
    for (file, (m, _)) in &units {
        for s in &m.shaders {
            let n = covered
                .get(&(file.clone(), s.name.clone()))
                .map_or(0, BTreeSet::len);
            if n < 2 {
                failures.push(format!(
                    "{}: shader `{}` of {file} has {n} case(s) at distinct inputs or state; \
                     it needs at least two",
                    data.display(),
                    s.name
                ));
            }
        }
    }
    assert!(
        failures.is_empty(),
        "{} problem(s) in the library examples:\n{}",
        failures.len(),
        failures.join("\n")
    );
    assert!(!cases.is_empty(), "{}: no cases", data.display());
}

#[test]
fn every_library_example_checks_cleanly_and_computes_its_hand_worked_values_on_both_engines() {
    let dir = library_dir();
    check_library(&dir, &dir.join("expected.txt"), 8);
}

#[test]
fn the_case_file_format_is_refused_when_malformed() {
    let data = Path::new("expected.txt");
    let ok = "# 1 + 1\nf.msl S | a=1; b=float2(1, 2) | normal=float3(0, 0, 1) | r=2\n";
    let cases = parse_cases(ok, data).unwrap();
    assert_eq!(cases.len(), 1);
    assert_eq!(cases[0].line, 2);
    assert_eq!(
        cases[0].inputs,
        [
            ("a".to_string(), "1".to_string()),
            ("b".to_string(), "float2(1, 2)".to_string())
        ]
    );
    for (text, why) in [
        ("f.msl S | - | - | r=2\n", "hand calculation"),
        ("# x\n\nf.msl S | - | - | r=2\n", "hand calculation"),
        ("# x\nf.msl S | - | r=2\n", "3 part(s)"),
        ("# x\nf.msl | - | - | r=2\n", "FILE SHADER"),
        ("# x\nf.msl S | a | - | r=2\n", "not `name=value`"),
        ("# x\nf.msl S | - | - | -\n", "at least one output"),
    ] {
        let e = parse_cases(text, data).err().unwrap_or_default();
        assert!(
            e.contains(why) && e.contains("expected.txt:"),
            "{text:?}: {e}"
        );
    }
}
