//! Replays the `differential` fuzz target on stable: every input of its corpus
//! (`fuzz/corpus/differential/`) and every kept crash (`fuzz/regressions/differential/`) runs through
//! the target's own body (`fuzz/src/differential.rs`, included here; it uses this binary's
//! `program_gen` and `support` as the fuzz crate uses the same files), so each program the fuzzer found
//! interesting is compiled and compared in both engines by `cargo test`.

#[path = "../../fuzz/src/differential.rs"]
mod differential_target;

use std::path::{Path, PathBuf};

/// Fewer corpus files than this means the corpus went missing, not that it was minimised.
const MIN_CORPUS_FILES: usize = 100;

fn inputs(folder: &str) -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("fuzz")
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
fn every_corpus_input_and_kept_crash_agrees_in_both_engines() {
    let corpus = inputs("corpus/differential");
    assert!(
        corpus.len() >= MIN_CORPUS_FILES,
        "fuzz/corpus/differential holds {} files, expected at least {MIN_CORPUS_FILES}",
        corpus.len()
    );
    let mut failed = Vec::new();
    for file in corpus.iter().chain(&inputs("regressions/differential")) {
        let data = std::fs::read(file).unwrap();
        if let Err(panic) = std::panic::catch_unwind(|| differential_target::run(&data)) {
            let message = panic
                .downcast_ref::<String>()
                .map_or("(no message)", String::as_str);
            failed.push(format!("{}: {message}", file.display()));
        }
    }
    assert!(
        failed.is_empty(),
        "the differential target failed on {} inputs:\n{}",
        failed.len(),
        failed.join("\n\n")
    );
}
