//! The parser never panics, never overflows the stack and never hangs, whatever it is given:
//! property tests over random bytes and random token sequences, plus pathological inputs.

use metasl_diagnostics::{FileId, SourceMap, has_errors};
use proptest::prelude::*;

fn parse_bytes(bytes: &[u8]) {
    let mut sm = SourceMap::new();
    let (id, problem) = metasl_syntax::decode_source(&mut sm, "fuzz.msl", bytes);
    if problem.is_none() {
        let text = sm.file(id).text.clone();
        let (_ast, diags) = metasl_syntax::parse_text(id, &text);
        // Rendering must not panic either, whatever the spans.
        let _ = metasl_diagnostics::render(&sm, &diags);
    }
}

const FRAGMENTS: &[&str] = &[
    "float",
    "float3",
    "int",
    "x",
    "y",
    "Color",
    "shader",
    "bsdf",
    "technique",
    "struct",
    "enum",
    "typedef",
    "const",
    "in",
    "out",
    "inout",
    "if",
    "else",
    "switch",
    "case",
    "default",
    "while",
    "do",
    "for",
    "break",
    "continue",
    "return",
    "true",
    "false",
    "input",
    "output",
    ":",
    "::",
    "state",
    "(",
    ")",
    "{",
    "}",
    "[",
    "]",
    ";",
    ",",
    ".",
    "?",
    "=",
    "+=",
    "+",
    "-",
    "*",
    "/",
    "%",
    "<",
    ">",
    "<=",
    "==",
    "!",
    "~",
    "&&",
    "||",
    "^^",
    "&",
    "|",
    "^",
    "<<",
    "++",
    "--",
    "1",
    "0x1F",
    "017",
    "1.5",
    ".5",
    "1e3",
    "2.0f",
    "\"s\"",
    "#import \"a.msl\"\n",
    "#include <b.msl>\n",
    "#define x y\n",
    "#define y x x 1\n",
    "#define e\n",
    "#define F(a) a\n",
    "#undef x\n",
    "#ifdef x\n",
    "#endif\n",
    "\\\n",
    "#",
    "/* c */",
    "// c\n",
    "\n",
    "@",
    "\"open",
    "/* open",
];

proptest! {
    #![proptest_config(ProptestConfig { cases: 512, ..ProptestConfig::default() })]

    #[test]
    fn random_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..512)) {
        parse_bytes(&bytes);
    }

    #[test]
    fn random_token_sequences_never_panic(picks in proptest::collection::vec(0..FRAGMENTS.len(), 0..200)) {
        let text: Vec<&str> = picks.iter().map(|&i| FRAGMENTS[i]).collect();
        parse_bytes(text.join(" ").as_bytes());
    }
}

fn errors_of(text: &str) -> Vec<String> {
    let (_ast, diags) = metasl_syntax::parse_text(FileId(0), text);
    assert!(has_errors(&diags));
    diags.iter().map(|d| d.message.clone()).collect()
}

#[test]
fn deep_parentheses_are_an_error_not_a_crash() {
    let text = format!(
        "float f() {{ return {}1{}; }}",
        "(".repeat(10_000),
        ")".repeat(10_000)
    );
    let msgs = errors_of(&text);
    assert!(msgs[0].starts_with("nesting is too deep"), "{msgs:?}");
    assert_eq!(msgs.len(), 1, "one clear error, not a cascade: {msgs:?}");
}

#[test]
fn deep_blocks_unary_and_postfix_chains_are_bounded() {
    let blocks = format!("void f() {}{}", "{".repeat(5_000), "}".repeat(5_000));
    assert!(errors_of(&blocks)[0].starts_with("nesting is too deep"));
    let unary = format!("int f() {{ return {}1; }}", "-".repeat(20_000));
    assert!(errors_of(&unary)[0].starts_with("nesting is too deep"));
    let postfix = format!("float f(float3 v) {{ return v{}; }}", ".x".repeat(50_000));
    assert!(errors_of(&postfix)[0].starts_with("nesting is too deep"));
}

fn parses_cleanly(text: &str) -> metasl_syntax::ast::File {
    let (ast, diags) = metasl_syntax::parse_text(FileId(0), text);
    let msgs: Vec<&str> = diags.iter().map(|d| d.message.as_str()).collect();
    assert!(diags.is_empty(), "{msgs:?}");
    ast
}

/// Chains are not nesting (`MAX_NESTING`): a sum of 50,000 terms, 3,000 `else if`s, 10,000 chained
/// assignments and 5,000 chained `?:` parse without a diagnostic (and their trees dump and drop without
/// exhausting the test thread's 2 MiB stack).
#[test]
fn chains_of_operators_else_if_assignments_and_conditionals_are_not_nesting() {
    let sum = parses_cleanly(&format!(
        "float f(float x) {{ return x{}; }}",
        " + x".repeat(50_000)
    ));
    assert_eq!(
        metasl_syntax::dump::dump_file(&sum).matches("(+ ").count(),
        50_000
    );
    let chain = parses_cleanly(&format!(
        "void f(int x) {{ {} x = 0; }}",
        "if (x == 1) x = 2; else ".repeat(3_000)
    ));
    assert!(metasl_syntax::dump::dump_file(&chain).len() > 3_000);
    parses_cleanly(&format!(
        "float f(float x) {{ return x{}; }}",
        " * x - x / x".repeat(20_000)
    ));
    parses_cleanly(&format!(
        "void f(int x) {{ {} x = 0; }}",
        "if (x == 1) x = 2; else ".repeat(3_000)
    ));
    parses_cleanly(&format!(
        "void f(float x) {{ float a; {} = x; }}",
        vec!["a"; 10_000].join(" = ")
    ));
    parses_cleanly(&format!(
        "float f(float x) {{ return {}0.0; }}",
        "x > 1.0 ? 1.0 : ".repeat(5_000)
    ));
}

/// Real nesting inside or around a chain still counts: parentheses around each term of a long sum
/// are fine one level deep, but a chain whose operands nest past the limit is refused.
#[test]
fn nesting_inside_chains_still_counts() {
    parses_cleanly(&format!(
        "float f(float x) {{ return (x){}; }}",
        " + (x * (x - 1.0))".repeat(10_000)
    ));
    let deep_term = format!(
        "float f(float x) {{ return x + x + {}x{} + x; }}",
        "(".repeat(300),
        ")".repeat(300)
    );
    assert!(errors_of(&deep_term)[0].starts_with("nesting is too deep"));
    let deep_branch = format!(
        "void f(int x) {{ if (x == 0) x = 1; else if (x == 1) {}x = 2;{} }}",
        "{".repeat(300),
        "}".repeat(300)
    );
    assert!(errors_of(&deep_branch)[0].starts_with("nesting is too deep"));
}

/// The loops build the trees the grammar says: binary chains left-associated, precedence kept,
/// assignments and `?:` right-associated, `else if` as the `else` statement of the `if` before, each
/// nested `if` spanning from its keyword to the end of the chain.
#[test]
fn chains_build_the_trees_of_the_grammar() {
    use metasl_syntax::dump::dump_expr;
    let expr = |text: &str| {
        let (e, diags) = metasl_syntax::parse_expression(FileId(0), text);
        assert!(diags.is_empty(), "{text}");
        dump_expr(&e)
    };
    assert_eq!(expr("a - b - c"), expr("(a - b) - c"));
    assert_eq!(expr("a + b * c + d"), expr("(a + (b * c)) + d"));
    assert_eq!(expr("a = b = c += d"), expr("a = (b = (c += d))"));
    assert_eq!(expr("a ? b : c ? d : e"), expr("a ? b : (c ? d : e)"));
    assert_eq!(expr("a ? b = 1 : c"), expr("a ? (b = 1) : c"));
    assert_eq!(expr("x = a || b ? c : d"), expr("x = ((a || b) ? c : d)"));

    use metasl_syntax::ast::{Item, StmtKind};
    let text = "void f(int x) { if (x == 1) x = 2; else if (x == 2) x = 3; else x = 4; }";
    let file = parses_cleanly(text);
    let Item::Function(f) = &file.items[0] else {
        panic!("a function")
    };
    let body = &f.body.as_ref().unwrap().stmts;
    let StmtKind::If(_, _, Some(second)) = &body[0].kind else {
        panic!("if with else")
    };
    let StmtKind::If(_, _, Some(last)) = &second.kind else {
        panic!("else if")
    };
    assert!(matches!(last.kind, StmtKind::Expr(_)));
    let at = |s: &str| text.find(s).unwrap() as u32;
    assert_eq!(second.span.start, at("if (x == 2)"));
    assert_eq!(second.span.end, at(" }"));
    assert_eq!(body[0].span.end, at(" }"));
}

#[test]
fn nesting_within_the_limit_parses() {
    let text = format!(
        "float f() {{ return {}1{}; }}",
        "(".repeat(50),
        ")".repeat(50)
    );
    let (_ast, diags) = metasl_syntax::parse_text(FileId(0), &text);
    assert!(diags.is_empty(), "{diags:?}");
}

#[test]
fn huge_and_non_utf8_inputs_are_reported() {
    let mut sm = SourceMap::new();
    let big = vec![b' '; metasl_syntax::MAX_SOURCE_BYTES + 1];
    let (_, problem) = metasl_syntax::decode_source(&mut sm, "big.msl", &big);
    assert!(problem.unwrap().message.starts_with("file is too large"));
    let (_, problem) = metasl_syntax::decode_source(&mut sm, "bad.msl", b"float x;\n\xff\xfe");
    let d = problem.unwrap();
    assert_eq!(d.message, "file is not valid UTF-8");
    assert_eq!(d.location(&sm), ("bad.msl".to_string(), 2, 1));
}

#[test]
fn many_errors_stop_at_the_limit() {
    let text = "@ ".repeat(10_000);
    let (_ast, diags) = metasl_syntax::parse_text(FileId(0), &text);
    // The lexer reports every bad character; the parser adds nothing past its limit.
    assert!(diags.len() <= 10_000 + 1);
    let text = "void f() { ".to_string() + &"x = ; ".repeat(10_000) + "}";
    let (_ast, diags) = metasl_syntax::parse_text(FileId(0), &text);
    assert_eq!(diags.len(), metasl_syntax::MAX_ERRORS + 1);
    assert!(diags.last().unwrap().message.starts_with("too many errors"));
}

#[test]
fn a_large_valid_file_parses() {
    let func = "float f_NAME(float x) { float y = x * 2.0 + 1.0; if (y > 3.0) { y = sqrt(y); } return y; }\n";
    let text: String = (0..20_000)
        .map(|i| func.replace("NAME", &i.to_string()))
        .collect();
    let (ast, diags) = metasl_syntax::parse_text(FileId(0), &text);
    assert!(diags.is_empty());
    assert_eq!(ast.items.len(), 20_000);
}
