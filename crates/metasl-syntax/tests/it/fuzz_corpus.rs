//! Replays the `parse` fuzz target on stable: every input of its corpus (`fuzz/corpus/parse/`) and
//! every kept crash (`fuzz/regressions/parse/`) runs through the target's own body
//! (`fuzz/src/parse.rs`, included here), so what the fuzzer once found stays tested by `cargo test`.

#[path = "../../../../fuzz/src/parse.rs"]
mod parse_target;

#[path = "../../../../tests/common/corpus.rs"]
mod corpus;

use std::path::Path;

#[test]
fn every_corpus_input_and_kept_crash_parses_without_panicking() {
    let fuzz = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fuzz");
    corpus::replay(&fuzz, "parse", parse_target::run);
}
