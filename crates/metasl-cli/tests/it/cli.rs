//! Behaviour of the `metaslc` binary as a user sees it: exit statuses (0 clean, 1 errors, 2 usage),
//! `--quiet`, `--format json` (one JSON object per diagnostic), several files in one run, `-I`
//! import folders, `eval` value printing and `--file` scope, `eval` under its budget (the default stops
//! an endless loop, `--budget N|none`, both engines alike), `emit-ir`, and that every shader in
//! `examples/` and `examples/library/` checks cleanly (the library's headers through the shaders that
//! include them) and lowers to IR.

use serde_json::Value;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::atomic::{AtomicUsize, Ordering};

fn metaslc(args: &[&str], dir: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_metaslc"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("cannot run metaslc")
}

fn code(out: &Output) -> i32 {
    out.status.code().expect("metaslc was killed by a signal")
}

fn stdout(out: &Output) -> String {
    String::from_utf8(out.stdout.clone()).expect("stdout is not UTF-8")
}

fn stderr(out: &Output) -> String {
    String::from_utf8(out.stderr.clone()).expect("stderr is not UTF-8")
}

/// A fresh scratch folder under the system temp folder, removed when dropped.
struct Scratch(PathBuf);

impl Scratch {
    fn new() -> Scratch {
        static COUNTER: AtomicUsize = AtomicUsize::new(0);
        let dir = std::env::temp_dir().join(format!(
            "metaslc-cli-test-{}-{}",
            std::process::id(),
            COUNTER.fetch_add(1, Ordering::SeqCst)
        ));
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir_all(&dir).unwrap();
        Scratch(dir)
    }

    fn write(&self, name: &str, text: &str) -> &Self {
        let path = self.0.join(name);
        fs::create_dir_all(path.parent().unwrap()).unwrap();
        fs::write(path, text).unwrap();
        self
    }

    fn path(&self) -> &Path {
        &self.0
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = fs::remove_dir_all(&self.0);
    }
}

const GOOD: &str = "float twice(float x) { return 2.0 * x; }\n";
/// One error: `y` is unknown (line 2, column 12).
const BAD: &str = "float f(float x) {\n    return y * x;\n}\n";
/// Two errors on lines 2 and 3.
const TWO_ERRORS: &str =
    "float3 f(float3 v) {\n    float a = dot(v, float2(1.0));\n    return normalise(v);\n}\n";

fn examples_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples")
}

// ---------------------------------------------------------------------------------------------
// Exit statuses

#[test]
fn clean_file_exits_0_and_prints_nothing() {
    let s = Scratch::new();
    s.write("good.msl", GOOD);
    let out = metaslc(&["check", "good.msl"], s.path());
    assert_eq!(code(&out), 0, "stderr: {}", stderr(&out));
    assert_eq!(stdout(&out), "");
    assert_eq!(stderr(&out), "");
}

#[test]
fn file_with_errors_exits_1_and_renders_them() {
    let s = Scratch::new();
    s.write("bad.msl", BAD);
    let out = metaslc(&["check", "bad.msl"], s.path());
    assert_eq!(code(&out), 1);
    let err = stderr(&out);
    assert!(
        err.starts_with("bad.msl:2:12: error: unknown name `y`"),
        "{err}"
    );
    assert_eq!(stdout(&out), "", "text diagnostics go to stderr");
}

#[test]
fn warnings_alone_exit_0() {
    let s = Scratch::new();
    s.write(
        "warn.msl",
        "shader S {\n  output:\n    float a;\n    float b;\n  void main() { a = 1.0; }\n};\n",
    );
    let out = metaslc(&["check", "warn.msl"], s.path());
    assert_eq!(code(&out), 0);
    assert!(stderr(&out).contains("warning: output `b` is never written"));
}

#[test]
fn missing_input_file_is_an_error() {
    let s = Scratch::new();
    let out = metaslc(&["check", "does_not_exist.msl"], s.path());
    assert_eq!(code(&out), 1);
    assert!(
        stderr(&out).contains("does_not_exist.msl"),
        "{}",
        stderr(&out)
    );
}

#[test]
fn usage_errors_exit_2() {
    let s = Scratch::new();
    s.write("good.msl", GOOD);
    for args in [
        &["check"][..],                            // no files
        &["check", "--no-such-flag", "good.msl"],  // unknown flag
        &["frobnicate", "good.msl"],               // unknown subcommand
        &[],                                       // no subcommand
        &["check", "--format", "xml", "good.msl"], // bad flag value
        &["emit-ir"],                              // missing file
        &["eval"],                                 // missing expression
    ] {
        let out = metaslc(args, s.path());
        assert_eq!(code(&out), 2, "metaslc {args:?}: {}", stderr(&out));
        assert!(!stderr(&out).is_empty(), "metaslc {args:?} explains itself");
    }
}

#[test]
fn both_engines_evaluate_and_fast_math_needs_the_jit() {
    let s = Scratch::new();
    for engine in ["jit", "interp"] {
        let out = metaslc(
            &["eval", "--engine", engine, "float3(1, 2, 3) * 2"],
            s.path(),
        );
        assert_eq!(code(&out), 0, "{}", stderr(&out));
        assert_eq!(
            String::from_utf8_lossy(&out.stdout).trim(),
            "float3(2, 4, 6)"
        );
    }
    let out = metaslc(&["eval", "--fast-math", "exp(0.0)"], s.path());
    assert_eq!(code(&out), 0, "{}", stderr(&out));
    assert_eq!(String::from_utf8_lossy(&out.stdout).trim(), "1");
    let out = metaslc(
        &["eval", "--engine", "interp", "--fast-math", "1"],
        s.path(),
    );
    assert_eq!(code(&out), 2);
}

// ---------------------------------------------------------------------------------------------
// --quiet and --format json

#[test]
fn quiet_prints_nothing_but_keeps_the_status() {
    let s = Scratch::new();
    s.write("bad.msl", TWO_ERRORS).write("good.msl", GOOD);
    for format in ["text", "json"] {
        let out = metaslc(
            &["check", "--quiet", "--format", format, "bad.msl"],
            s.path(),
        );
        assert_eq!(code(&out), 1);
        assert_eq!(stdout(&out), "", "--quiet --format {format}");
        assert_eq!(stderr(&out), "", "--quiet --format {format}");
    }
    let out = metaslc(&["check", "-q", "good.msl"], s.path());
    assert_eq!(code(&out), 0);
    assert!(out.stdout.is_empty() && out.stderr.is_empty());
}

/// Parses `--format json` output: one object per line.
fn json_lines(text: &str) -> Vec<Value> {
    text.lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("not JSON ({e}): {l}")))
        .collect()
}

#[test]
fn json_prints_one_object_per_diagnostic() {
    let s = Scratch::new();
    s.write("bad.msl", TWO_ERRORS);
    let out = metaslc(&["check", "--format", "json", "bad.msl"], s.path());
    assert_eq!(code(&out), 1);
    assert_eq!(
        stderr(&out),
        "",
        "JSON goes to stdout, nothing else is printed"
    );
    let diags = json_lines(&stdout(&out));
    assert!(diags.len() >= 2, "{diags:?}");
    for d in &diags {
        let obj = d.as_object().expect("each line is an object");
        for key in ["file", "line", "column", "severity", "message"] {
            assert!(obj.contains_key(key), "missing `{key}` in {d}");
        }
        assert!(d["file"].is_string() && d["message"].is_string());
        assert!(d["line"].is_u64() && d["column"].is_u64());
        assert_eq!(d["file"], "bad.msl");
        assert_eq!(d["severity"], "error");
    }
    // The two real mistakes, at their positions (1-based line and column).
    let dot = diags
        .iter()
        .find(|d| d["message"].as_str().unwrap().contains("`dot`"))
        .expect("the bad dot call is reported");
    assert_eq!(
        (dot["line"].as_u64(), dot["column"].as_u64()),
        (Some(2), Some(15))
    );
    let typo = diags
        .iter()
        .find(|d| d["message"].as_str().unwrap().contains("normalise"))
        .expect("the misspelt call is reported");
    assert_eq!(
        (typo["line"].as_u64(), typo["column"].as_u64()),
        (Some(3), Some(12))
    );
}

#[test]
fn json_reports_warnings_with_their_severity() {
    let s = Scratch::new();
    s.write(
        "warn.msl",
        "shader S {\n  output:\n    float a;\n    float b;\n  void main() { a = 1.0; }\n};\n",
    );
    let out = metaslc(&["check", "--format", "json", "warn.msl"], s.path());
    assert_eq!(code(&out), 0);
    let diags = json_lines(&stdout(&out));
    assert_eq!(diags.len(), 1, "{diags:?}");
    assert_eq!(diags[0]["severity"], "warning");
    assert_eq!(diags[0]["line"], 4);
}

#[test]
fn json_for_a_clean_file_is_empty() {
    let s = Scratch::new();
    s.write("good.msl", GOOD);
    let out = metaslc(&["check", "--format", "json", "good.msl"], s.path());
    assert_eq!(code(&out), 0);
    assert_eq!(stdout(&out), "");
}

#[test]
fn json_escapes_messages_properly() {
    // A message quoting a name with a quote-like escape in the source must still parse.
    let s = Scratch::new();
    s.write(
        "esc.msl",
        "shader S {\n  input:\n    texture2D t = \"a\\qb.png\";\n  output:\n    Color result;\n  void main() { result = Color(0.0); }\n};\n",
    );
    let out = metaslc(&["check", "--format", "json", "esc.msl"], s.path());
    assert_eq!(code(&out), 1);
    let diags = json_lines(&stdout(&out));
    assert!(
        diags
            .iter()
            .any(|d| d["message"].as_str().unwrap().contains("\\q")),
        "{diags:?}"
    );
}

// ---------------------------------------------------------------------------------------------
// Several files

#[test]
fn several_files_all_reported_one_bad_fails_the_run() {
    let s = Scratch::new();
    s.write("a_good.msl", GOOD)
        .write("b_bad.msl", BAD)
        .write("c_good.msl", GOOD)
        .write("d_bad.msl", TWO_ERRORS);
    let out = metaslc(
        &[
            "check",
            "a_good.msl",
            "b_bad.msl",
            "c_good.msl",
            "d_bad.msl",
        ],
        s.path(),
    );
    assert_eq!(code(&out), 1);
    let err = stderr(&out);
    assert!(err.contains("b_bad.msl:2:12: error"), "{err}");
    assert!(
        err.contains("d_bad.msl:2:"),
        "files after a bad one are still checked: {err}"
    );
    assert!(err.contains("d_bad.msl:3:"), "{err}");
    assert!(
        !err.contains("a_good.msl") && !err.contains("c_good.msl"),
        "{err}"
    );
    // In the order given.
    assert!(err.find("b_bad.msl").unwrap() < err.find("d_bad.msl").unwrap());

    let json = metaslc(
        &[
            "check",
            "--format",
            "json",
            "b_bad.msl",
            "a_good.msl",
            "d_bad.msl",
        ],
        s.path(),
    );
    assert_eq!(code(&json), 1);
    let files: Vec<String> = json_lines(&stdout(&json))
        .iter()
        .map(|d| d["file"].as_str().unwrap().to_string())
        .collect();
    assert!(files.contains(&"b_bad.msl".to_string()), "{files:?}");
    assert!(files.contains(&"d_bad.msl".to_string()), "{files:?}");

    let all_good = metaslc(&["check", "a_good.msl", "c_good.msl"], s.path());
    assert_eq!(code(&all_good), 0);
}

#[test]
fn each_file_is_checked_independently() {
    // A function defined in one file is not visible in another file of the same run.
    let s = Scratch::new();
    s.write("defs.msl", GOOD)
        .write("uses.msl", "float g() { return twice(1.0); }\n");
    let out = metaslc(&["check", "defs.msl", "uses.msl"], s.path());
    assert_eq!(code(&out), 1);
    assert!(
        stderr(&out).contains("uses.msl:1:20: error: unknown function `twice`"),
        "{}",
        stderr(&out)
    );
}

// ---------------------------------------------------------------------------------------------
// -I include folders

#[test]
fn include_folder_resolves_imports() {
    let s = Scratch::new();
    s.write(
        "shaders/main.msl",
        "#import \"shared.msl\"\nfloat g() { return lib_value(); }\n",
    )
    .write("libs/shared.msl", "float lib_value() { return 0.25; }\n");

    let without = metaslc(&["check", "shaders/main.msl"], s.path());
    assert_eq!(code(&without), 1);
    assert!(
        stderr(&without).contains("cannot find imported file `shared.msl`"),
        "{}",
        stderr(&without)
    );

    for flag in ["-I", "--include"] {
        let with = metaslc(&["check", flag, "libs", "shaders/main.msl"], s.path());
        assert_eq!(code(&with), 0, "{flag}: {}", stderr(&with));
        assert_eq!(stderr(&with), "");
    }

    // The imported function is usable by eval in --file scope too.
    let eval = metaslc(
        &[
            "eval",
            "-I",
            "libs",
            "--file",
            "shaders/main.msl",
            "g() * 4.0",
        ],
        s.path(),
    );
    assert_eq!(code(&eval), 0, "{}", stderr(&eval));
    assert_eq!(stdout(&eval).trim(), "1");
}

#[test]
fn importing_folder_is_searched_before_include_folders() {
    let s = Scratch::new();
    s.write(
        "src/main.msl",
        "#import \"lib.msl\"\nfloat g() { return local_only(); }\n",
    )
    .write("src/lib.msl", "float local_only() { return 1.0; }\n")
    .write("inc/lib.msl", "float include_only() { return 2.0; }\n");
    let out = metaslc(&["check", "-I", "inc", "src/main.msl"], s.path());
    assert_eq!(code(&out), 0, "{}", stderr(&out));
}

#[test]
fn include_folders_are_searched_in_order() {
    let s = Scratch::new();
    s.write(
        "main.msl",
        "#import <lib.msl>\nfloat g() { return from_first(); }\n",
    )
    .write("first/lib.msl", "float from_first() { return 1.0; }\n")
    .write("second/lib.msl", "float from_second() { return 2.0; }\n");
    let ok = metaslc(
        &["check", "-I", "first", "-I", "second", "main.msl"],
        s.path(),
    );
    assert_eq!(code(&ok), 0, "{}", stderr(&ok));
    let wrong = metaslc(
        &["check", "-I", "second", "-I", "first", "main.msl"],
        s.path(),
    );
    assert_eq!(code(&wrong), 1, "the first folder holding lib.msl wins");
}

// ---------------------------------------------------------------------------------------------
// eval

fn eval(expr: &str) -> (i32, String, String) {
    let s = Scratch::new();
    let out = metaslc(&["eval", expr], s.path());
    (code(&out), stdout(&out), stderr(&out))
}

#[test]
fn eval_prints_values_in_constructor_form() {
    for (expr, expected) in [
        ("float3(1.0, 0.5, -2.0)", "float3(1, 0.5, -2)"),
        ("float3(1, 0.5, -2).zyx", "float3(-2, 0.5, 1)"),
        ("1 + 2 * 3", "7"),
        ("7 / 2", "3"),
        ("7.0 / 2", "3.5"),
        ("7 / 0", "0"),
        ("normalize(float3(0, 3, 4))", "float3(0, 0.6, 0.8)"),
        ("cross(float3(1, 0, 0), float3(0, 1, 0))", "float3(0, 0, 1)"),
        ("Color(0.5)", "Color(0.5, 0.5, 0.5, 0.5)"),
        ("Color3(0.25, 0.5, 1)", "Color3(0.25, 0.5, 1)"),
        ("int3(1, 2, 3) * 2", "int3(2, 4, 6)"),
        ("float3(1, 2, 3) < float3(2)", "bool3(true, false, false)"),
        ("lerp(0.0, 10.0, 0.25)", "2.5"),
        ("frac(-0.25)", "0.75"),
        ("clamp(float2(-1, 3), 0.0, 1.0)", "float2(0, 1)"),
        ("1 < 2 && !false", "true"),
        ("WAVELENGTH_MIN", "380"),
    ] {
        let (code, out, err) = eval(expr);
        assert_eq!(code, 0, "eval {expr}: {err}");
        assert_eq!(out.trim_end(), expected, "eval {expr}");
        assert!(out.ends_with('\n'), "eval {expr}: one line");
    }
}

#[test]
fn eval_error_exits_1_with_a_diagnostic() {
    let (code, out, err) = eval("roughnes * 2.0");
    assert_eq!(code, 1);
    assert_eq!(out, "");
    assert!(err.contains("unknown name `roughnes`"), "{err}");
    let (code, _, err) = eval("normalize(1.0)");
    assert_eq!(code, 1);
    assert!(err.contains("no overload of `normalize`"), "{err}");
    let (code, _, err) = eval("1 +");
    assert_eq!(code, 1);
    assert!(err.contains("error"), "{err}");
}

#[test]
fn eval_file_scope_sees_functions_constants_and_types() {
    let s = Scratch::new();
    s.write(
        "scope.msl",
        "const float GAIN = 3.0;\n\
         enum Mode { OFF, HALF = 5, FULL };\n\
         struct Pair { float a; float b; };\n\
         float scaled(float x) { return GAIN * x; }\n\
         float3 tint(float3 v) { return v * float3(1.0, 0.5, 0.25); }\n\
         float sum(Pair p) { return p.a + p.b; }\n",
    );
    for (expr, expected) in [
        ("scaled(2.0)", "6"),
        ("GAIN + 1.0", "4"),
        ("tint(float3(2))", "float3(2, 1, 0.5)"),
        ("FULL", "6"),
        ("sum(Pair(1.5, 2.0))", "3.5"),
    ] {
        let out = metaslc(&["eval", "--file", "scope.msl", expr], s.path());
        assert_eq!(code(&out), 0, "eval {expr}: {}", stderr(&out));
        assert_eq!(stdout(&out).trim_end(), expected, "eval {expr}");
    }
    // Without --file, the names are unknown.
    let out = metaslc(&["eval", "scaled(2.0)"], s.path());
    assert_eq!(code(&out), 1);
}

#[test]
fn eval_reports_errors_in_the_scope_file() {
    let s = Scratch::new();
    s.write("broken.msl", BAD);
    let out = metaslc(&["eval", "--file", "broken.msl", "1 + 1"], s.path());
    assert_eq!(code(&out), 1);
    assert!(stderr(&out).contains("broken.msl:2:12"), "{}", stderr(&out));
}

#[test]
fn eval_accepts_a_leading_minus() {
    let (code, out, err) = eval("-2.5 * 2.0");
    assert_eq!(code, 0, "{err}");
    assert_eq!(out.trim_end(), "-5");
}

// ---------------------------------------------------------------------------------------------
// eval under a budget

const BUDGETED: &str = "int spin() { while (true) {} return 0; }\n\
    int count(int n) { int s = 0; for (int k = 0; k < n; k++) s += k; return s; }\n";

/// `levels` functions without loops, each calling the one below twice.
fn call_tree(levels: usize) -> String {
    let mut s = String::from("float t0(float x) { return x * 0.5 + 1.0; }\n");
    for i in 1..levels {
        s.push_str(&format!(
            "float t{i}(float x) {{ return t{p}(x) + t{p}(x * 0.5); }}\n",
            p = i - 1
        ));
    }
    s
}

/// `metaslc eval --file FILE ARGS... EXPR` on both engines: (exit status, stdout, stderr) of each.
fn eval_both(s: &Scratch, file: &str, args: &[&str], expr: &str) -> Vec<(i32, String, String)> {
    ["jit", "interp"]
        .iter()
        .map(|engine| {
            let mut all = vec!["eval", "--engine", engine, "--file", file];
            all.extend_from_slice(args);
            all.push(expr);
            let out = metaslc(&all, s.path());
            (code(&out), stdout(&out), stderr(&out))
        })
        .collect()
}

#[test]
fn eval_stops_an_endless_loop_with_the_default_budget_on_both_engines() {
    let s = Scratch::new();
    s.write("budgeted.msl", BUDGETED);
    let runs = eval_both(&s, "budgeted.msl", &[], "spin()");
    for (code, out, err) in &runs {
        assert_eq!(*code, 1, "{err}");
        assert!(out.is_empty(), "{out}");
        assert_eq!(
            err,
            "<expression>: error: budget of 10000000 units exceeded (one per function entered and \
             loop iteration)\n"
        );
    }
}

#[test]
fn eval_budget_none_and_exact_budgets_agree_on_both_engines() {
    let s = Scratch::new();
    s.write("budgeted.msl", BUDGETED);
    // No bound: a terminating program runs as without the flag.
    for (code, out, err) in eval_both(&s, "budgeted.msl", &["--budget", "none"], "count(1000)") {
        assert_eq!(code, 0, "{err}");
        assert_eq!(out, "499500\n");
    }
    // `count(10)` needs 12 units: the expression's function, `count`, and 10 back edges. With 12 both
    // engines give the result, with 11 both fail alike.
    for (code, out, err) in eval_both(&s, "budgeted.msl", &["--budget", "12"], "count(10)") {
        assert_eq!(code, 0, "{err}");
        assert_eq!(out, "45\n");
    }
    let short = eval_both(&s, "budgeted.msl", &["--budget", "11"], "count(10)");
    for (code, _, err) in &short {
        assert_eq!(*code, 1, "{err}");
        assert!(err.contains("budget of 11 units exceeded"), "{err}");
    }
    assert_eq!(short[0], short[1]);
    // Neither a number nor `none`: a usage error.
    let out = metaslc(&["eval", "--budget", "lots", "1"], s.path());
    assert_eq!(code(&out), 2, "{}", stderr(&out));
    assert!(stderr(&out).contains("neither a number of units nor `none`"));
}

#[test]
fn eval_of_a_sixty_level_call_tree_fails_alike_under_a_budget() {
    let s = Scratch::new();
    s.write("tree.msl", &call_tree(60));
    // 2^60 calls and no loop: the budget counts function entries, so both engines stop.
    let runs = eval_both(&s, "tree.msl", &["--budget", "100000"], "t59(1.0)");
    for (code, out, err) in &runs {
        assert_eq!(*code, 1, "{err}");
        assert!(out.is_empty(), "{out}");
        assert!(err.contains("budget of 100000 units exceeded"), "{err}");
    }
    assert_eq!(runs[0], runs[1]);
    // A smaller tree completes alike: 2^11 - 1 entries for t10, one more for the expression.
    let runs = eval_both(&s, "tree.msl", &["--budget", "2048"], "t10(1.0)");
    assert_eq!(runs[0], runs[1]);
    assert_eq!(runs[0].0, 0, "{}", runs[0].2);
    let runs = eval_both(&s, "tree.msl", &["--budget", "2047"], "t10(1.0)");
    assert_eq!(runs[0], runs[1]);
    assert_eq!(runs[0].0, 1, "{}", runs[0].2);
}

// ---------------------------------------------------------------------------------------------
// emit-ir and parse

#[test]
fn emit_ir_prints_the_module() {
    let out = metaslc(&["emit-ir", "marble.msl"], &examples_dir());
    assert_eq!(code(&out), 0, "{}", stderr(&out));
    let ir = stdout(&out);
    assert!(ir.contains("Marble"), "{ir}");
    assert!(
        ir.contains("turbulence"),
        "imported functions are in the module: {ir}"
    );
    assert!(ir.contains("fn #"), "{ir}");
}

#[test]
fn emit_ir_of_a_bad_file_exits_1_without_ir() {
    let s = Scratch::new();
    s.write("bad.msl", BAD);
    let out = metaslc(&["emit-ir", "bad.msl"], s.path());
    assert_eq!(code(&out), 1);
    assert_eq!(stdout(&out), "");
    assert!(stderr(&out).contains("bad.msl:2:12"));
}

#[test]
fn parse_prints_a_tree_and_reports_syntax_errors() {
    let s = Scratch::new();
    s.write("good.msl", GOOD).write("bad.msl", "float f( {\n");
    let good = metaslc(&["parse", "good.msl"], s.path());
    assert_eq!(code(&good), 0, "{}", stderr(&good));
    assert!(stdout(&good).contains("twice"), "{}", stdout(&good));
    let bad = metaslc(&["parse", "bad.msl"], s.path());
    assert_eq!(code(&bad), 1);
    assert!(stderr(&bad).contains("bad.msl:1:"), "{}", stderr(&bad));
}

// ---------------------------------------------------------------------------------------------
// examples/

fn example_files() -> Vec<PathBuf> {
    fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
        for e in fs::read_dir(dir).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                walk(&p, out);
            } else if p.extension().is_some_and(|x| x == "msl") {
                out.push(p);
            }
        }
    }
    let mut v = Vec::new();
    walk(&examples_dir(), &mut v);
    v.sort();
    v
}

fn relative(p: &Path) -> String {
    p.strip_prefix(examples_dir())
        .unwrap()
        .to_str()
        .unwrap()
        .to_string()
}

#[test]
fn examples_check_cleanly() {
    let files = example_files();
    let top_level = files
        .iter()
        .filter(|p| p.parent() == Some(examples_dir().as_path()))
        .count();
    assert!(top_level >= 6, "only {top_level} example shaders");
    for f in &files {
        let rel = relative(f);
        let out = metaslc(&["check", &rel], &examples_dir());
        assert_eq!(code(&out), 0, "{rel}:\n{}", stderr(&out));
        assert_eq!(stderr(&out), "", "{rel}: no warnings either");
    }
    // And all at once, as a user would run `metaslc check *.msl`.
    let rels: Vec<String> = files.iter().map(|f| relative(f)).collect();
    let mut args = vec!["check"];
    args.extend(rels.iter().map(String::as_str));
    assert_eq!(code(&metaslc(&args, &examples_dir())), 0);
}

#[test]
fn examples_lower_to_ir() {
    for f in example_files() {
        let rel = relative(&f);
        let out = metaslc(&["emit-ir", &rel], &examples_dir());
        assert_eq!(code(&out), 0, "{rel}:\n{}", stderr(&out));
        assert!(stdout(&out).contains("fn #"), "{rel}: empty IR");
    }
}

#[test]
fn examples_readme_describes_every_example() {
    let readme = fs::read_to_string(examples_dir().join("README.md")).expect("examples/README.md");
    let library = library_dir();
    let library_readme =
        fs::read_to_string(library.join("README.md")).expect("examples/library/README.md");
    for f in example_files() {
        // The library's files are described in its own README, by their path in that folder.
        let (readme, rel, which) = match f.strip_prefix(&library) {
            Ok(rel) => (
                &library_readme,
                rel.to_str().unwrap().to_string(),
                "library/README.md",
            ),
            Err(_) => (&readme, relative(&f), "README.md"),
        };
        assert!(
            readme.contains(&format!("`{rel}`")),
            "{which} does not describe {rel}"
        );
    }
    // The headers the library's shaders include, too.
    for e in fs::read_dir(library.join("include")).unwrap() {
        let rel = format!("include/{}", e.unwrap().file_name().to_str().unwrap());
        assert!(
            library_readme.contains(&format!("`{rel}`")),
            "library/README.md does not describe {rel}"
        );
    }
}

fn library_dir() -> PathBuf {
    examples_dir().join("library")
}

/// `metaslc check *.msl` in `examples/library/`, as its README runs it: the shaders of the dialect of
/// section 11 check without a diagnostic, each alone and all at once, and with them the headers they
/// include.
#[test]
fn library_examples_check_cleanly() {
    let dir = library_dir();
    let mut files: Vec<String> = fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "msl"))
        .map(|p| p.file_name().unwrap().to_str().unwrap().to_string())
        .collect();
    files.sort();
    assert!(files.len() >= 8, "only {} library shaders", files.len());
    for f in &files {
        let out = metaslc(&["check", f], &dir);
        assert_eq!(code(&out), 0, "library/{f}:\n{}", stderr(&out));
        assert_eq!(stderr(&out), "", "library/{f}: no warnings either");
    }
    let mut args = vec!["check"];
    args.extend(files.iter().map(String::as_str));
    let out = metaslc(&args, &dir);
    assert_eq!(code(&out), 0, "{}", stderr(&out));
    assert_eq!(stderr(&out), "");
}

#[test]
fn example_libraries_compute_sensible_values() {
    let dir = examples_dir();
    let out = metaslc(
        &[
            "eval",
            "--file",
            "lib/color_utils.msl",
            "hsv_to_rgb(float3(0, 1, 1))",
        ],
        &dir,
    );
    assert_eq!(code(&out), 0, "{}", stderr(&out));
    assert_eq!(stdout(&out).trim_end(), "float3(1, 0, 0)");
    // Value noise stays in [0, 1] and turbulence is non-negative.
    for p in [
        "float3(0.3, 1.7, 2.2)",
        "float3(-4.1, 0.0, 9.5)",
        "float3(100.25)",
    ] {
        let expr = format!(
            "value_noise({p}) >= 0.0 && value_noise({p}) <= 1.0 && turbulence({p}, 5, 2.0, 0.5) >= 0.0"
        );
        let out = metaslc(&["eval", "--file", "lib/noise.msl", &expr], &dir);
        assert_eq!(code(&out), 0, "{}", stderr(&out));
        assert_eq!(stdout(&out).trim_end(), "true", "{expr}");
    }
    let out = metaslc(
        &["eval", "--file", "technique.msl", "toon_ramp(0.6, 4)"],
        &dir,
    );
    assert_eq!(code(&out), 0, "{}", stderr(&out));
    assert_eq!(stdout(&out).trim_end(), "Color3(0.5, 0.5, 0.5)");
}

// ---------------------------------------------------------------------------------------------
// emit-asm

#[test]
fn emit_asm_lists_clif_and_machine_code_generic_and_specialized() {
    let s = Scratch::new();
    s.write(
        "s.msl",
        "float twice(float x) { return 2.0 * x; }\n\
         shader S {\n  input: float gain = 0.25;\n  output: float r;\n  \
         void main() { r = state::position.x / gain; }\n};\n",
    );
    let out = metaslc(&["emit-asm", "s.msl", "twice"], s.path());
    assert_eq!(code(&out), 0, "stderr: {}", stderr(&out));
    let text = stdout(&out);
    assert!(text.starts_with("; twice\n"), "{text}");
    assert!(
        text.contains("function u0:") && text.contains("fmul"),
        "{text}"
    );
    assert!(
        text.contains("ret"),
        "machine code follows the CLIF: {text}"
    );
    // The generic method divides by the input; specialised to `gain = 0.25` it multiplies by 4.
    let generic = stdout(&metaslc(&["emit-asm", "s.msl", "S::main"], s.path()));
    assert!(generic.contains("fdiv"), "{generic}");
    let out = metaslc(&["emit-asm", "--specialize", "s.msl", "S"], s.path());
    assert_eq!(code(&out), 0, "stderr: {}", stderr(&out));
    let special = stdout(&out);
    assert!(!special.contains("fdiv"), "{special}");
    assert!(special.contains("f32const 0x1.000000p2"), "{special}");
    // Unknown names are errors with status 1.
    let out = metaslc(&["emit-asm", "s.msl", "S::nothing"], s.path());
    assert_eq!(code(&out), 1);
    assert!(stderr(&out).contains("S::nothing"), "{}", stderr(&out));
}

// ---------------------------------------------------------------------------------------------
// Reading files: only regular files, at most MAX_SOURCE_BYTES, never waiting

/// Runs `metaslc` and fails the test if it has not exited within 30 s: without the reading rules a
/// FIFO blocks it forever and `/dev/zero` reads until memory runs out, so "quickly" is the check.
fn metaslc_promptly(args: &[&str], dir: &Path) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_metaslc"))
        .args(args)
        .current_dir(dir)
        .stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("cannot run metaslc");
    let start = std::time::Instant::now();
    while child.try_wait().unwrap().is_none() {
        if start.elapsed() > std::time::Duration::from_secs(30) {
            let _ = child.kill();
            let _ = child.wait();
            panic!("metaslc {args:?} did not exit within 30 s");
        }
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    child.wait_with_output().unwrap()
}

/// A scratch folder holding a FIFO `pipe.msl`, a folder `folder.msl` and a sparse file `big.msl` one
/// byte over the limit, with the reason `metaslc` gives for each (and for `/dev/zero`).
fn unreadable_files() -> (Scratch, Vec<(&'static str, &'static str)>) {
    let s = Scratch::new();
    let made = Command::new("mkfifo")
        .arg(s.path().join("pipe.msl"))
        .status()
        .expect("cannot run mkfifo");
    assert!(made.success());
    fs::create_dir(s.path().join("folder.msl")).unwrap();
    // Sparse: claims the size without the bytes, so the test writes nothing big.
    fs::File::create(s.path().join("big.msl"))
        .unwrap()
        .set_len(metasl_syntax::MAX_SOURCE_BYTES as u64 + 1)
        .unwrap();
    let cases = vec![
        ("/dev/zero", "not a regular file (it is a character device)"),
        ("pipe.msl", "not a regular file (it is a FIFO)"),
        ("folder.msl", "not a regular file (it is a folder)"),
        (
            "big.msl",
            "file is too large (16777217 bytes; the limit is 16 MiB)",
        ),
    ];
    (s, cases)
}

#[test]
fn unreadable_imports_are_errors_at_the_import() {
    let (s, cases) = unreadable_files();
    for (target, why) in cases {
        s.write(
            "main.msl",
            &format!("float f() {{ return 1.0; }}\n#import \"{target}\"\n"),
        );
        let out = metaslc_promptly(&["check", "main.msl"], s.path());
        assert_eq!(code(&out), 1, "{target}: {}", stderr(&out));
        let want = format!("main.msl:2:1: error: cannot read imported file `{target}`: {why}\n");
        assert!(
            stderr(&out).starts_with(&want),
            "{target}: expected {want:?}, got:\n{}",
            stderr(&out)
        );
        // JSON: the same diagnostic, at the import.
        let out = metaslc_promptly(&["check", "--format", "json", "main.msl"], s.path());
        assert_eq!(code(&out), 1);
        let d = &json_lines(&stdout(&out))[0];
        assert_eq!(
            (d["line"].as_u64(), d["column"].as_u64()),
            (Some(2), Some(1))
        );
        assert!(
            d["message"].as_str().unwrap().contains(why),
            "{target}: {d}"
        );
    }
}

#[test]
fn unreadable_root_files_are_errors_naming_them() {
    let (s, cases) = unreadable_files();
    for (target, why) in cases {
        let want = format!("{target}: error: cannot read file: {why}\n");
        for args in [
            vec!["check", target],
            vec!["parse", target],
            vec!["emit-ir", target],
            vec!["eval", "--file", target, "1 + 1"],
        ] {
            let out = metaslc_promptly(&args, s.path());
            assert_eq!(code(&out), 1, "{args:?}: {}", stderr(&out));
            assert_eq!(stderr(&out), want, "{args:?}");
            assert!(stdout(&out).is_empty(), "{args:?}: {}", stdout(&out));
        }
    }
}

#[test]
fn a_source_of_exactly_the_limit_is_read() {
    // One byte under the over-limit case: read whole (and decoded), so the limit is where it says.
    let s = Scratch::new();
    let mut text = "float f() { return 1.0; }\n".to_string().into_bytes();
    text.resize(metasl_syntax::MAX_SOURCE_BYTES, b' ');
    fs::write(s.path().join("full.msl"), &text).unwrap();
    let out = metaslc_promptly(&["check", "full.msl"], s.path());
    assert_eq!(code(&out), 0, "{}", stderr(&out));
}

// ---------------------------------------------------------------------------------------------
// Limits (`metasl_ir::limits`): what `check` accepts, `eval` runs on both engines

/// Generated code at the limits: a flat sum of 10,000 terms, a 2,000-branch `else if` chain and an
/// assignment to 500 targets (chains are not nesting), and a `float4 a[65536]` array (in scratch memory
/// on the JIT) check cleanly and evaluate alike on the JIT and the interpreter; an array past the
/// limit of one value, and real nesting past `MAX_NESTING`, are diagnostics of `check`.
#[test]
fn programs_at_the_limits_check_and_evaluate_alike_on_both_engines() {
    let s = Scratch::new();
    let terms: Vec<String> = (0..10_000).map(|i| format!("x * {}.0", i % 3)).collect();
    let mut src = format!("float sum(float x) {{ return {}; }}\n", terms.join(" + "));
    src.push_str("float pick(int k) {\n    float r = -1.0;\n    ");
    for i in 0..2_000 {
        src.push_str(&format!("if (k == {i}) r = {i}.25;\n    else "));
    }
    src.push_str("r = 7.0;\n    return r;\n}\n");
    let names: Vec<String> = (0..500).map(|i| format!("a{i}")).collect();
    src.push_str(&format!(
        "float fill(float x) {{ float {}; {} = x; return a0 + a499; }}\n",
        names.join(", "),
        names.join(" = ")
    ));
    src.push_str(
        "float big(float x) {\n    float4 a[65536];\n    \
         for (int i = 0; i < 65536; i++) { a[i] = float4(x * float(i % 5)); }\n    \
         float s = 0.0;\n    for (int i = 0; i < 65536; i++) { s += a[i].w; }\n    return s;\n}\n",
    );
    s.write("limits.msl", &src);
    let out = metaslc(&["check", "limits.msl"], s.path());
    assert_eq!(code(&out), 0, "{}", stderr(&out));
    assert_eq!(stderr(&out), "");
    for (expr, want) in [
        ("sum(1.0)", "9999"),
        ("pick(1999)", "1999.25"),
        ("pick(5000)", "7"),
        ("fill(0.5)", "1"),
        ("big(1.0)", "131070"),
    ] {
        for engine in ["jit", "interp"] {
            let out = metaslc(
                &["eval", "--engine", engine, "--file", "limits.msl", expr],
                s.path(),
            );
            assert_eq!(code(&out), 0, "{engine} {expr}: {}", stderr(&out));
            assert_eq!(stdout(&out).trim(), want, "{engine} {expr}");
        }
    }
    s.write(
        "too_big.msl",
        "struct Big { float4 a[65536]; };\nfloat f() { Big b[64]; return b[0].a[0].x; }\n",
    );
    let out = metaslc(&["check", "too_big.msl"], s.path());
    assert_eq!(code(&out), 1);
    assert!(stderr(&out).contains("is too large"), "{}", stderr(&out));
    s.write(
        "too_deep.msl",
        &format!(
            "float f(float x) {{ return {}x{}; }}\n",
            "(".repeat(300),
            ")".repeat(300)
        ),
    );
    let out = metaslc(&["check", "too_deep.msl"], s.path());
    assert_eq!(code(&out), 1);
    assert!(
        stderr(&out).contains("nesting is too deep"),
        "{}",
        stderr(&out)
    );
}

// ---------------------------------------------------------------------------------------------
// The quad engine and quad listings

#[test]
fn quad_engine_prints_each_lane_and_differentiates_any_expression() {
    let s = Scratch::new();
    // Defaults: lane j is the default point moved by (j % 2, j / 2) pixels.
    let out = metaslc(
        &[
            "eval",
            "--engine",
            "quad",
            "ddx(state::raster.x * state::raster.x)",
        ],
        s.path(),
    );
    assert_eq!(code(&out), 0, "{}", stderr(&out));
    let lanes: Vec<String> = stdout(&out).lines().map(str::to_string).collect();
    assert_eq!(lanes.len(), 4, "{lanes:?}");
    assert!(lanes[0].starts_with("lane 0: ") && lanes[3].starts_with("lane 3: "));
    // Given lanes: a divergent `?:` and a derivative of a product.
    let out = metaslc(
        &[
            "eval",
            "--engine",
            "quad",
            "--lane-state",
            "position=float3(0,0,0):float3(1,0,0):float3(0,1,0):float3(1,1,0)",
            "state::position.x > 0.5 ? ddx(state::position.y * state::position.x) : -1.0",
        ],
        s.path(),
    );
    assert_eq!(code(&out), 0, "{}", stderr(&out));
    assert_eq!(
        stdout(&out),
        "lane 0: -1\nlane 1: 0\nlane 2: -1\nlane 3: 1\n"
    );
    // The single-point engines refuse a non-linear derivative, naming the quad kernel.
    let out = metaslc(&["eval", "ddx(sin(state::position.x))"], s.path());
    assert_eq!(code(&out), 1);
    assert!(stderr(&out).contains("quad kernel"), "{}", stderr(&out));
    // Bad lane settings are usage errors.
    for bad in [
        "position=float3(0,0,0)",
        "nothing=1:2:3:4",
        "position",
        "position=a:b:c:d",
    ] {
        let out = metaslc(
            &["eval", "--engine", "quad", "--lane-state", bad, "1"],
            s.path(),
        );
        assert_eq!(code(&out), 2, "{bad}: {}", stderr(&out));
        assert!(stderr(&out).contains("--lane-state"), "{}", stderr(&out));
    }
    let out = metaslc(&["eval", "--lane-state", "position=1:2:3:4", "1"], s.path());
    assert_eq!(code(&out), 2);
}

#[test]
fn emit_asm_quad_lists_the_quad_kernel() {
    let s = Scratch::new();
    s.write(
        "s.msl",
        "shader S {\n  output: float r;\n  \
         void main() { float x = state::position.x; r = ddx(x * x); }\n};\n",
    );
    let out = metaslc(&["emit-asm", "--quad", "s.msl", "S::main"], s.path());
    assert_eq!(code(&out), 0, "stderr: {}", stderr(&out));
    let text = stdout(&out);
    // Four lanes in vector registers, the derivative by two shuffles and a subtraction.
    assert!(text.contains("f32x4"), "{text}");
    assert!(text.contains("shuffle"), "{text}");
    // Without --quad the non-linear derivative has no single-point form.
    let out = metaslc(&["emit-asm", "s.msl", "S::main"], s.path());
    assert_eq!(code(&out), 1, "{}", stdout(&out));
}
