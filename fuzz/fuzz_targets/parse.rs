//! Fuzz target: any bytes through decoding, lexing, parsing and diagnostic rendering must not panic.
//! Run with `cargo +nightly fuzz run parse` from this folder.
#![no_main]

use libfuzzer_sys::fuzz_target;
use metasl_diagnostics::SourceMap;

fuzz_target!(|data: &[u8]| {
    let mut sources = SourceMap::new();
    let (id, problem) = metasl_syntax::decode_source(&mut sources, "fuzz.msl", data);
    if problem.is_none() {
        let text = sources.file(id).text.clone();
        let (_ast, diags) = metasl_syntax::parse_text(id, &text);
        let _ = metasl_diagnostics::render(&sources, &diags);
    }
});
