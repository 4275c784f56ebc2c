//! The body of the `parse` target: any bytes through decoding, lexing, parsing and diagnostic
//! rendering must not panic (nor overflow the stack, nor hang: libFuzzer's `-timeout` sees a hang).
//! Also run on every corpus file and kept crash by `crates/metasl-syntax/tests/it/fuzz_corpus.rs`,
//! which includes this file.

use metasl_diagnostics::SourceMap;

/// Runs one input.
pub fn run(data: &[u8]) {
    let mut sources = SourceMap::new();
    let (id, problem) = metasl_syntax::decode_source(&mut sources, "fuzz.msl", data);
    if problem.is_none() {
        let text = sources.file(id).text.clone();
        let (_ast, diags) = metasl_syntax::parse_text(id, &text);
        let _ = metasl_diagnostics::render(&sources, &diags);
    }
}
