//! Replays the `parse` fuzz target on stable: every input of its corpus (`fuzz/corpus/parse/`) and
//! every kept crash (`fuzz/regressions/parse/`) runs through the target's own body
//! (`fuzz/src/parse.rs`, included here), so what the fuzzer once found stays tested by `cargo test`.

#[path = "../../../../fuzz/src/parse.rs"]
mod parse_target;

use std::path::{Path, PathBuf};

/// Fewer corpus files than this means the corpus went missing, not that it was minimised.
const MIN_CORPUS_FILES: usize = 100;

fn inputs(folder: &str) -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../fuzz")
        .join(folder);
    let Ok(entries) = std::fs::read_dir(&dir) else {
        return Vec::new();
    };
    let mut files: Vec<PathBuf> = entries
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_file())
        .collect();
    files.sort();
    files
}

#[test]
fn every_corpus_input_and_kept_crash_parses_without_panicking() {
    let corpus = inputs("corpus/parse");
    assert!(
        corpus.len() >= MIN_CORPUS_FILES,
        "fuzz/corpus/parse holds {} files, expected at least {MIN_CORPUS_FILES}",
        corpus.len()
    );
    let mut failed = Vec::new();
    for file in corpus.iter().chain(&inputs("regressions/parse")) {
        let data = std::fs::read(file).unwrap();
        if std::panic::catch_unwind(|| parse_target::run(&data)).is_err() {
            failed.push(file.display().to_string());
        }
    }
    assert!(
        failed.is_empty(),
        "the parse target panicked on:\n{}",
        failed.join("\n")
    );
}
