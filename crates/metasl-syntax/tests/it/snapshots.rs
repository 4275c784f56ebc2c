//! Data-driven parser tests: each `tests/parse/NAME.msl` is parsed and its tree dump compared with
//! `NAME.ast`; diagnostics, if any, are appended to the dump. Run with `METASL_BLESS=1` to rewrite the
//! expected files after a deliberate change, then review the diff.

use metasl_diagnostics::{SourceMap, render};
use std::path::Path;

fn render_case(name: &str, text: &str) -> String {
    let mut sm = SourceMap::new();
    let id = sm.add(name, text);
    let (ast, diags) = metasl_syntax::parse_text(id, text);
    let mut out = metasl_syntax::dump::dump_file(&ast);
    if !diags.is_empty() {
        out.push_str("---- diagnostics\n");
        out.push_str(&render(&sm, &diags));
    }
    out
}

#[test]
fn parse_snapshots() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/parse");
    let bless = std::env::var_os("METASL_BLESS").is_some();
    let mut entries: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    entries.sort();
    let mut failures = Vec::new();
    let mut count = 0;
    for path in entries
        .iter()
        .filter(|p| p.extension().is_some_and(|e| e == "msl"))
    {
        count += 1;
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        let text = std::fs::read_to_string(path).unwrap();
        let got = render_case(&name, &text);
        let expected_path = path.with_extension("ast");
        if bless {
            std::fs::write(&expected_path, &got).unwrap();
            continue;
        }
        let expected = std::fs::read_to_string(&expected_path).unwrap_or_default();
        if got != expected {
            failures.push(format!("== {name}: expected\n{expected}\n== got\n{got}"));
        }
    }
    assert!(count >= 10, "expected parser cases in {}", dir.display());
    assert!(
        failures.is_empty(),
        "{} snapshot(s) differ (METASL_BLESS=1 to update):\n{}",
        failures.len(),
        failures.join("\n")
    );
}

/// Parsing the dump's own input twice gives the same tree: the parser is deterministic and spans do not
/// leak into the dump.
#[test]
fn whitespace_does_not_change_the_tree() {
    let a = "float f(float x){return x*2.0+1.0;}";
    let b = "float  f ( float x )\n{\n  return x * 2.0 + 1.0 ;\n}\n";
    assert_eq!(render_case("a", a), render_case("b", b));
}
