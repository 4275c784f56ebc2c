//! Compile time and peak memory as programs grow, for the table "Compile time as programs grow" of
//! `docs/benchmarks.md`. It generates two kinds of program:
//!
//! - `marble N`: N copies of the marble benchmark shader's helper functions (`benches/shaders/marble.msl`,
//!   renamed `hash3i_0`, `fbm_0`, ...), and its shader whose `main` sums the `fbm` of every copy: N times
//!   the benchmark's source;
//! - `calls N`: a helper with a small loop called from N places in one function.
//!
//! and measures the wall time from source text to the first result (`Engine::compile`, which compiles a
//! shader's `main`, then for `calls` the first call, which compiles `calls`) and the process's peak
//! resident memory (`VmHWM` of `/proc/self/status`, so Linux only), each case in a process of its own:
//!
//! ```text
//! cargo run --release --example compile_scale                     # every case, budget on, as a table
//! cargo run --release --example compile_scale -- --no-budget      # every case without the budget
//! cargo run --release --example compile_scale -- --budget 2000 calls 5000   # another budget
//! cargo run --release --example compile_scale -- calls 5000       # one case
//! cargo run --release --example compile_scale -- --source marble 2  # print the generated program
//! ```
//!
//! A case that compiles in under a second is compiled again until a second has passed, and the fastest
//! compilation is reported.

use std::process::Command;
use std::time::Instant;

const MARBLE: &str = include_str!("../benches/shaders/marble.msl");

/// The cases of the table: (kind, size).
const CASES: &[(&str, usize)] = &[
    ("marble", 1),
    ("marble", 10),
    ("marble", 100),
    ("calls", 500),
    ("calls", 2000),
    ("calls", 5000),
];

/// `text` with every identifier that is a key of `rename` replaced by its value.
fn rename_identifiers(text: &str, rename: &[(String, String)]) -> String {
    let mut out = String::with_capacity(text.len() + 64);
    let mut word = String::new();
    let flush = |word: &mut String, out: &mut String| {
        match rename.iter().find(|(from, _)| from == word) {
            Some((_, to)) => out.push_str(to),
            None => out.push_str(word),
        }
        word.clear();
    };
    for c in text.chars() {
        if c.is_ascii_alphanumeric() || c == '_' {
            word.push(c);
        } else {
            flush(&mut word, &mut out);
            out.push(c);
        }
    }
    flush(&mut word, &mut out);
    out
}

/// N copies of marble's helpers and one shader summing their noise.
fn marble(copies: usize) -> String {
    let at = MARBLE
        .find("shader Bench_marble")
        .expect("the marble shader");
    let (helpers, shader) = MARBLE.split_at(at);
    // Global functions are the lines `type name(` at the start of a line.
    let names: Vec<String> = helpers
        .lines()
        .filter(|l| !l.starts_with(' ') && l.contains('('))
        .filter_map(|l| l.split_whitespace().nth(1))
        .filter_map(|w| w.split('(').next())
        .map(str::to_string)
        .collect();
    assert!(
        names.iter().any(|n| n == "fbm"),
        "marble's helpers: {names:?}"
    );
    let mut src = String::new();
    for k in 0..copies {
        let rename: Vec<(String, String)> = names
            .iter()
            .map(|n| (n.clone(), format!("{n}_{k}")))
            .collect();
        src.push_str(&rename_identifiers(helpers, &rename));
    }
    let one_fbm = "float t = fbm(p, octaves);";
    assert!(shader.contains(one_fbm), "marble's main calls fbm");
    let mut sum = String::from("float t = 0.0;\n");
    for k in 0..copies {
        sum.push_str(&format!(
            "      t += fbm_{k}(p + float3({k}.0, 0.0, 0.0), octaves);\n"
        ));
    }
    sum.push_str(&format!("      t = t / {copies}.0;"));
    src.push_str(&shader.replace(one_fbm, &sum));
    src
}

/// A helper with a small loop called from `sites` places in `calls` (the program of the test
/// `out_of_line_calls::a_helper_called_from_5000_places_compiles` of metasl-codegen).
fn calls(sites: usize) -> String {
    let mut s = String::from(
        "float helper(float x, int n) {\n    float s = x;\n    for (int k = 0; k < n; ++k)\n        \
         s = s * 0.5 + float(k) * 0.25;\n    return s;\n}\n\n\
         float calls(float x, int steps) {\n    float acc = x;\n",
    );
    for i in 0..sites {
        s.push_str(&format!(
            "    acc = acc * 0.5 + helper(acc + {i}.0, steps);\n"
        ));
    }
    s.push_str("    return acc;\n}\n");
    s
}

/// Peak resident memory of this process so far, in KiB.
fn peak_rss_kib() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

/// Compiles one case with `budget` (`None`: the default) and prints `kind size budget seconds peak_MiB
/// baseline_MiB ir_expressions`.
fn run_case(
    kind: &str,
    size: usize,
    budget: Option<usize>,
) -> Result<(), Box<dyn std::error::Error>> {
    let source = match kind {
        "marble" => marble(size),
        "calls" => calls(size),
        other => return Err(format!("unknown kind `{other}` (marble or calls)").into()),
    };
    let default = metasl::EngineConfig::default();
    let inline_budget = budget.unwrap_or(default.inline_budget);
    let engine = metasl::Engine::new(metasl::EngineConfig {
        inline_budget,
        ..default
    })?;
    let baseline = peak_rss_kib().unwrap_or(0);
    let mut best = f64::MAX;
    let mut exprs = 0;
    let started = Instant::now();
    while best == f64::MAX || started.elapsed().as_secs_f64() < 1.0 {
        let start = Instant::now();
        let unit = engine.compile(&source, "generated.msl")?;
        if kind == "calls" {
            let args = [metasl::jit::Value::Float(0.5), metasl::jit::Value::Int(3)];
            std::hint::black_box(unit.call("calls", &args)?);
        }
        best = best.min(start.elapsed().as_secs_f64());
        exprs = unit.module().functions.iter().map(|f| f.exprs.len()).sum();
    }
    let peak = peak_rss_kib().unwrap_or(0);
    println!(
        "{kind} {size} {} {best:.4} {:.1} {:.1} {exprs}",
        if inline_budget == usize::MAX {
            "none".to_string()
        } else {
            inline_budget.to_string()
        },
        peak as f64 / 1024.0,
        baseline as f64 / 1024.0
    );
    Ok(())
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let mut flag = |name: &str| {
        let found = args.iter().position(|a| a == name);
        found.map(|i| args.remove(i)).is_some()
    };
    let print_source = flag("--source");
    let mut budget = flag("--no-budget").then_some(usize::MAX);
    if let Some(i) = args.iter().position(|a| a == "--budget") {
        args.remove(i);
        if i >= args.len() {
            return Err("--budget needs a number of IR expressions".into());
        }
        budget = Some(args.remove(i).parse()?);
    }
    match args.as_slice() {
        [kind, size] => {
            let size: usize = size.parse()?;
            if print_source {
                print!(
                    "{}",
                    if kind == "marble" {
                        marble(size)
                    } else {
                        calls(size)
                    }
                );
                return Ok(());
            }
            run_case(kind, size, budget)
        }
        [] => {
            println!(
                "| program | IR expressions | budget | compile (s) | peak RSS (MiB) | baseline RSS (MiB) |"
            );
            println!("|---|---|---|---|---|---|");
            let exe = std::env::current_exe()?;
            for (kind, size) in CASES {
                let mut cmd = Command::new(&exe);
                cmd.arg(kind).arg(size.to_string());
                if let Some(b) = budget {
                    cmd.arg("--budget").arg(b.to_string());
                }
                let out = cmd.output()?;
                let text = String::from_utf8_lossy(&out.stdout);
                let f: Vec<&str> = text.split_whitespace().collect();
                if !out.status.success() || f.len() != 7 {
                    println!(
                        "| {kind} {size} | failed: {} |",
                        String::from_utf8_lossy(&out.stderr).trim()
                    );
                    continue;
                }
                println!(
                    "| {} {} | {} | {} | {} | {} | {} |",
                    f[0], f[1], f[6], f[2], f[3], f[4], f[5]
                );
            }
            Ok(())
        }
        _ => Err(
            "usage: compile_scale [--no-budget | --budget EXPRS] [--source] [marble N | calls N]"
                .into(),
        ),
    }
}
