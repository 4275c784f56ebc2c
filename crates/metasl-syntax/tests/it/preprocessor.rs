//! Directives and macros across files (dialect section 11): `#include` is `#import`, the macros of an
//! imported file are in force in the importer from the import on (also when the file was read for an
//! earlier importer), an importer's macros do not reach what it imports, `#undef`, rescanning, the
//! bounds on expansion, and where diagnostics about expanded tokens point.

use metasl_diagnostics::{Diagnostic, SourceMap, Span, render};
use metasl_syntax::{MAX_MACRO_DEPTH, Program, SourceLoader, dump, load_program_from_source};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// Files served from memory, by path.
struct Files(HashMap<PathBuf, String>);

impl SourceLoader for Files {
    fn read(&self, path: &Path) -> Result<Option<Vec<u8>>, String> {
        Ok(self.0.get(path).map(|t| t.clone().into_bytes()))
    }
}

/// Loads `root` (text of `main.msl`) with `files` beside it; gives the dumps of every file (by name)
/// and the rendered diagnostics.
fn load(
    root: &str,
    files: &[(&str, &str)],
) -> (Program, HashMap<String, String>, String, Vec<Diagnostic>) {
    let loader = Files(
        files
            .iter()
            .map(|(p, t)| (PathBuf::from(p), t.to_string()))
            .collect(),
    );
    let mut sources = SourceMap::new();
    let (program, diags) =
        load_program_from_source(&mut sources, Path::new("main.msl"), root, &[], &loader);
    let dumps = program
        .files
        .iter()
        .map(|f| (f.path.display().to_string(), dump::dump_file(&f.ast)))
        .collect();
    let rendered = render(&sources, &diags);
    (program, dumps, rendered, diags)
}

#[test]
fn include_is_import_and_brings_macros_from_the_directive_on() {
    let (program, dumps, rendered, diags) = load(
        "float before() { return SCALE; }\n#include \"lib.msl\"\nfloat after() { return SCALE * 2; }\n",
        &[(
            "lib.msl",
            "#define SCALE 3.0\nfloat lib() { return SCALE; }\n",
        )],
    );
    assert!(diags.is_empty(), "{rendered}");
    assert_eq!(program.files.len(), 2);
    assert!(
        dumps["lib.msl"].contains("return 3.0f"),
        "{}",
        dumps["lib.msl"]
    );
    let main = &dumps["main.msl"];
    // Before the include the name is not a macro; after it, it is.
    assert!(
        main.contains("function float before()\n  return SCALE\n"),
        "{main}"
    );
    assert!(main.contains("return (* 3.0f 2)"), "{main}");
}

#[test]
fn a_header_read_once_gives_its_macros_to_every_importer_transitively() {
    // main imports a.msl and b.msl; both include common.msl, which is read once. b.msl's macro names
    // common's, expanded in main (rescan across files).
    let (program, dumps, rendered, diags) = load(
        "#import \"a.msl\"\n#import \"b.msl\"\nfloat m() { return K + TWICE_K; }\n",
        &[
            ("common.msl", "#define K 2\n"),
            (
                "a.msl",
                "#include \"common.msl\"\nfloat a() { return K; }\n",
            ),
            (
                "b.msl",
                "#include <common.msl>\n#define TWICE_K (K * 2)\nfloat b() { return K; }\n",
            ),
        ],
    );
    assert!(diags.is_empty(), "{rendered}");
    let names: Vec<String> = program
        .files
        .iter()
        .map(|f| f.path.display().to_string())
        .collect();
    assert_eq!(names, ["common.msl", "a.msl", "b.msl", "main.msl"]);
    assert!(dumps["a.msl"].contains("return 2"));
    assert!(dumps["b.msl"].contains("return 2"));
    assert!(
        dumps["main.msl"].contains("return (+ 2 (* 2 2))"),
        "{}",
        dumps["main.msl"]
    );
}

#[test]
fn an_importers_macros_do_not_reach_the_imported_file() {
    let (_, dumps, rendered, diags) = load(
        "#define N 5\n#import \"lib.msl\"\nfloat m() { return N; }\n",
        &[("lib.msl", "float lib() { return N; }\n")],
    );
    assert!(diags.is_empty(), "{rendered}");
    assert!(
        dumps["lib.msl"].contains("return N"),
        "{}",
        dumps["lib.msl"]
    );
    assert!(dumps["main.msl"].contains("return 5"));
}

#[test]
fn undef_ends_an_imported_macro_here_only() {
    let (_, dumps, rendered, diags) = load(
        "#import \"lib.msl\"\n#undef N\nfloat m() { return N; }\n",
        &[("lib.msl", "#define N 5\nfloat lib() { return N; }\n")],
    );
    assert!(diags.is_empty(), "{rendered}");
    assert!(dumps["lib.msl"].contains("return 5"));
    assert!(
        dumps["main.msl"].contains("return N"),
        "{}",
        dumps["main.msl"]
    );
}

#[test]
fn an_import_that_redefines_a_macro_warns_and_wins() {
    let (_, dumps, rendered, diags) = load(
        "#define N 1\n#import \"lib.msl\"\nfloat m() { return N; }\n",
        &[("lib.msl", "#define N 2\n")],
    );
    assert_eq!(diags.len(), 1, "{rendered}");
    assert!(!diags[0].is_error());
    assert!(
        rendered.contains("main.msl:2:1: warning: macro `N` redefined with different tokens"),
        "{rendered}"
    );
    assert!(dumps["main.msl"].contains("return 2"));
}

#[test]
fn a_cycle_is_still_an_error_and_brings_no_macros() {
    let (_, _, rendered, diags) = load(
        "#include \"a.msl\"\n",
        &[
            ("a.msl", "#include \"b.msl\"\n#define A 1\n"),
            ("b.msl", "#include \"a.msl\"\nfloat b() { return A; }\n"),
        ],
    );
    assert!(diags.iter().any(|d| d.is_error()));
    assert!(
        rendered.contains("import cycle: a.msl -> b.msl -> a.msl"),
        "{rendered}"
    );
}

/// A diagnostic about expanded tokens points at the use in the importer and names the macro and the
/// file and line it was defined at.
#[test]
fn errors_in_an_expansion_point_at_the_use_and_name_the_definition() {
    let (_, _, rendered, diags) = load(
        "#import \"lib.msl\"\nfloat m() {\n    return BROKEN;\n}\n",
        &[("lib.msl", "// a header\n#define BROKEN 1 + * 2\n")],
    );
    assert_eq!(diags.len(), 1, "{rendered}");
    assert!(
        rendered.starts_with("main.msl:3:12: error: expected an expression, found `*`"),
        "{rendered}"
    );
    assert!(
        rendered.contains("= in the expansion of macro `BROKEN` defined at lib.msl:2"),
        "{rendered}"
    );
}

/// The text a span covers, for checking where a diagnostic points.
fn span_text(text: &str, s: Span) -> &str {
    &text[s.start as usize..s.end as usize]
}

#[test]
fn doubling_macros_stop_at_the_bound_with_one_error() {
    // M30 would expand to 2^30 tokens.
    let mut text = String::from("#define M0 1\n");
    for i in 1..=30 {
        text.push_str(&format!("#define M{i} M{} M{}\n", i - 1, i - 1));
    }
    text.push_str("float f() { return M30; }\nfloat g() { return M30; }\n");
    let (_, _, rendered, diags) = load(&text, &[]);
    let errors: Vec<_> = diags.iter().filter(|d| d.is_error()).collect();
    assert!(!errors.is_empty());
    assert!(
        errors[0]
            .message
            .contains("macro `M30` expands to too much"),
        "{rendered}"
    );
    assert_eq!(span_text(&text, errors[0].span.unwrap()), "M30");
    // Only one bound error: expansion stops after it.
    assert_eq!(
        diags
            .iter()
            .filter(|d| d.message.contains("too much"))
            .count(),
        1
    );
}

#[test]
fn empty_macros_opened_exponentially_often_stop_at_the_bound() {
    let mut text = String::from("#define E0\n");
    for i in 1..=40 {
        text.push_str(&format!("#define E{i} E{} E{}\n", i - 1, i - 1));
    }
    text.push_str("float f() { return 1 E40; }\n");
    let (_, _, rendered, diags) = load(&text, &[]);
    assert!(
        diags
            .iter()
            .any(|d| d.message.contains("expands to too much")),
        "{rendered}"
    );
}

#[test]
fn a_chain_deeper_than_the_bound_is_an_error_and_one_within_it_expands() {
    let chain = |n: usize| {
        let mut text = String::from("#define C0 7\n");
        for i in 1..=n {
            text.push_str(&format!("#define C{i} C{}\n", i - 1));
        }
        text.push_str(&format!("int f() {{ return C{n}; }}\n"));
        text
    };
    let (_, dumps, rendered, diags) = load(&chain(MAX_MACRO_DEPTH - 1), &[]);
    assert!(diags.is_empty(), "{rendered}");
    assert!(dumps["main.msl"].contains("return 7"));
    let (_, _, rendered, diags) = load(&chain(MAX_MACRO_DEPTH + 5), &[]);
    assert!(
        diags
            .iter()
            .any(|d| d.message.contains("nests expansions too deeply")),
        "{rendered}"
    );
}

#[test]
fn self_and_mutual_references_do_not_loop() {
    let (_, dumps, rendered, diags) = load(
        "#define X X + 1\n#define A B\n#define B A\nint f() { return X * A; }\n",
        &[],
    );
    assert!(diags.is_empty(), "{rendered}");
    // X gives `X + 1` (token level: `X + 1 * A`); A gives B gives A, not expanded again.
    assert!(
        dumps["main.msl"].contains("return (+ X (* 1 A))"),
        "{}",
        dumps["main.msl"]
    );
}
