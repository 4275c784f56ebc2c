//! Replays the `differential` fuzz target on stable: every input of its corpus
//! (`fuzz/corpus/differential/`) and every kept crash (`fuzz/regressions/differential/`) runs through
//! the target's own body (`fuzz/src/differential.rs`, included here; it uses this binary's
//! `program_gen` and `support` as the fuzz crate uses the same files), so each program the fuzzer found
//! interesting is compiled and compared in both engines by `cargo test`.

#[path = "../../fuzz/src/differential.rs"]
mod differential_target;

#[path = "../common/corpus.rs"]
mod corpus;

use std::path::Path;

#[test]
fn every_corpus_input_and_kept_crash_agrees_in_both_engines() {
    let fuzz = Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz");
    corpus::replay(&fuzz, "differential", differential_target::run);
}
