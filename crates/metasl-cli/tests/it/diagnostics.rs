//! Rendered-diagnostic snapshot tests: runs the real `metaslc check` over every case in
//! `tests/errors/syntax/` and `tests/errors/semantic/` and compares what it prints on stderr, byte
//! for byte, and its exit status with the expected files.
//!
//! Layout of a case `NAME` (see `tests/errors/README.md`):
//! - `NAME.msl`: the input. Its first line is `// exit: N`, the expected exit status. A file that cannot
//!   carry that line (the empty file) has a side file `NAME.exit` holding the number instead.
//! - `NAME.stderr`: exactly what `metaslc check NAME.msl` prints on stderr when run from the case's
//!   folder (so paths in the output are the relative file name). Stdout must stay empty.
//! - Files in subfolders (e.g. `_inc/`) are helpers imported by cases, not cases themselves.
//!
//! `METASL_BLESS=1 cargo test -p metasl-cli --test it diagnostics::` rewrites the `.stderr` files and the
//! expected exit status from the current compiler; review the diff before committing it.

use std::fs;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Minimum number of cases per folder, so that losing case files cannot go unnoticed.
const MIN_SYNTAX_CASES: usize = 22;
const MIN_SEMANTIC_CASES: usize = 28;
/// A case that takes longer than this is reported as a hang.
const TIMEOUT: Duration = Duration::from_secs(60);

fn errors_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/errors")
}

fn blessing() -> bool {
    std::env::var_os("METASL_BLESS").is_some_and(|v| v != "0" && !v.is_empty())
}

/// Where a case keeps its expected exit status.
enum ExitSpec {
    /// `// exit: N` on the first line of the `.msl`.
    Header(i32),
    /// A `NAME.exit` side file.
    SideFile(i32),
}

impl ExitSpec {
    fn code(&self) -> i32 {
        match self {
            ExitSpec::Header(c) | ExitSpec::SideFile(c) => *c,
        }
    }
}

fn read_exit_spec(msl: &Path) -> Result<ExitSpec, String> {
    let bytes = fs::read(msl).map_err(|e| format!("cannot read: {e}"))?;
    let first_line = bytes.split(|&b| b == b'\n').next().unwrap_or(&[]);
    if let Some(rest) = std::str::from_utf8(first_line)
        .ok()
        .and_then(|l| l.trim_end().strip_prefix("// exit:"))
    {
        return rest
            .trim()
            .parse()
            .map(ExitSpec::Header)
            .map_err(|e| format!("bad `// exit:` header: {e}"));
    }
    let side = msl.with_extension("exit");
    match fs::read_to_string(&side) {
        Ok(s) => s
            .trim()
            .parse()
            .map(ExitSpec::SideFile)
            .map_err(|e| format!("bad {}: {e}", side.display())),
        Err(_) => Err("no `// exit: N` first line and no .exit side file".to_string()),
    }
}

fn write_exit_spec(msl: &Path, spec: &ExitSpec, code: i32) {
    match spec {
        ExitSpec::SideFile(_) => {
            fs::write(msl.with_extension("exit"), format!("{code}\n")).unwrap()
        }
        ExitSpec::Header(_) => {
            let bytes = fs::read(msl).unwrap();
            let end = bytes
                .iter()
                .position(|&b| b == b'\n')
                .unwrap_or(bytes.len());
            let mut out = format!("// exit: {code}").into_bytes();
            out.extend_from_slice(&bytes[end..]);
            fs::write(msl, out).unwrap();
        }
    }
}

/// Output of one `metaslc check` run.
struct Run {
    code: Option<i32>,
    stdout: Vec<u8>,
    stderr: Vec<u8>,
}

fn run_check(dir: &Path, file_name: &str) -> Result<Run, String> {
    let mut child = Command::new(env!("CARGO_BIN_EXE_metaslc"))
        .arg("check")
        .arg(file_name)
        .current_dir(dir)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| format!("cannot start metaslc: {e}"))?;
    // Drain both pipes on threads so a large output cannot block the child.
    let mut out_pipe = child.stdout.take().unwrap();
    let mut err_pipe = child.stderr.take().unwrap();
    let out_thread = std::thread::spawn(move || {
        let mut v = Vec::new();
        let _ = out_pipe.read_to_end(&mut v);
        v
    });
    let err_thread = std::thread::spawn(move || {
        let mut v = Vec::new();
        let _ = err_pipe.read_to_end(&mut v);
        v
    });
    let start = Instant::now();
    let status = loop {
        if let Some(status) = child.try_wait().map_err(|e| e.to_string())? {
            break status;
        }
        if start.elapsed() > TIMEOUT {
            let _ = child.kill();
            let _ = child.wait();
            return Err(format!("metaslc did not finish within {TIMEOUT:?}"));
        }
        std::thread::sleep(Duration::from_millis(10));
    };
    Ok(Run {
        code: status.code(),
        stdout: out_thread.join().unwrap(),
        stderr: err_thread.join().unwrap(),
    })
}

/// Checks (or blesses) every case of one folder; returns the failures and the number of cases.
fn check_folder(name: &str) -> (Vec<String>, usize) {
    let dir = errors_dir().join(name);
    let mut cases: Vec<PathBuf> = fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_file() && p.extension().is_some_and(|x| x == "msl"))
        .collect();
    cases.sort();
    let mut failures = Vec::new();

    // Expected files without a case would silently stop being checked.
    for entry in fs::read_dir(&dir).unwrap() {
        let p = entry.unwrap().path();
        if p.extension().is_some_and(|x| x == "stderr" || x == "exit")
            && !p.with_extension("msl").is_file()
        {
            failures.push(format!("{}: no matching .msl case", p.display()));
        }
    }

    for msl in &cases {
        let file_name = msl.file_name().unwrap().to_str().unwrap().to_string();
        let label = format!("{name}/{file_name}");
        let spec = match read_exit_spec(msl) {
            Ok(s) => s,
            Err(e) => {
                failures.push(format!("{label}: {e}"));
                continue;
            }
        };
        let run = match run_check(&dir, &file_name) {
            Ok(r) => r,
            Err(e) => {
                failures.push(format!("{label}: {e}"));
                continue;
            }
        };
        let Some(code) = run.code else {
            failures.push(format!("{label}: metaslc was killed by a signal (crash?)"));
            continue;
        };
        if !run.stdout.is_empty() {
            failures.push(format!(
                "{label}: `check` wrote to stdout:\n{}",
                String::from_utf8_lossy(&run.stdout)
            ));
        }
        let stderr_path = msl.with_extension("stderr");
        if blessing() {
            fs::write(&stderr_path, &run.stderr).unwrap();
            if code != spec.code() {
                write_exit_spec(msl, &spec, code);
            }
            continue;
        }
        if code != spec.code() {
            failures.push(format!(
                "{label}: exit status {code}, expected {}",
                spec.code()
            ));
        }
        match fs::read(&stderr_path) {
            Err(_) => failures.push(format!(
                "{label}: missing {} (run with METASL_BLESS=1); actual output:\n{}",
                stderr_path.display(),
                String::from_utf8_lossy(&run.stderr)
            )),
            Ok(expected) if expected != run.stderr => failures.push(format!(
                "{label}: stderr differs\n--- expected\n{}\n--- actual\n{}",
                String::from_utf8_lossy(&expected),
                String::from_utf8_lossy(&run.stderr)
            )),
            Ok(_) => {}
        }
        // Consistency: an error status must come with at least one rendered `error:`, and a
        // clean status with none.
        let text = String::from_utf8_lossy(&run.stderr);
        let has_error = text.contains(": error: ");
        if (code == 1) != has_error {
            failures.push(format!(
                "{label}: exit status {code} but {} rendered error",
                if has_error { "a" } else { "no" }
            ));
        }
    }
    (failures, cases.len())
}

fn run_folder(name: &str, min_cases: usize) {
    let (mut failures, count) = check_folder(name);
    if count < min_cases {
        failures.push(format!(
            "{name}: only {count} cases, expected at least {min_cases}"
        ));
    }
    assert!(
        failures.is_empty(),
        "{} of {count} `{name}` diagnostic cases failed \
         (METASL_BLESS=1 rewrites the expected files):\n\n{}",
        failures.len(),
        failures.join("\n\n")
    );
}

#[test]
fn syntax_diagnostics_match_snapshots() {
    run_folder("syntax", MIN_SYNTAX_CASES);
}

#[test]
fn semantic_diagnostics_match_snapshots() {
    run_folder("semantic", MIN_SEMANTIC_CASES);
}
