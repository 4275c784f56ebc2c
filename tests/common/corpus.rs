//! Replaying a fuzz target's committed inputs under `cargo test`: every file of `fuzz/corpus/TARGET/`
//! and of `fuzz/regressions/TARGET/` (kept crashes) through the target's own body. Only `std`;
//! included by `#[path]` into the integration binaries that replay a target (metasl-syntax for
//! `parse`, the facade for `differential`), so both replay alike.

use std::path::{Path, PathBuf};

/// Fewer corpus files than this means the corpus went missing, not that it was minimised.
pub const MIN_CORPUS_FILES: usize = 100;

/// The files of `fuzz_dir/folder`, sorted (none if the folder does not exist).
fn inputs(fuzz_dir: &Path, folder: &str) -> Vec<PathBuf> {
    let Ok(entries) = std::fs::read_dir(fuzz_dir.join(folder)) else {
        return Vec::new();
    };
    let mut files: Vec<PathBuf> = entries
        .map(|e| e.expect("a fuzz corpus entry").path())
        .filter(|p| p.is_file())
        .collect();
    files.sort();
    files
}

/// Runs `run` on every corpus input and kept crash of `target` under `fuzz_dir` (the repository's
/// `fuzz/`), catching panics, and fails with the list of inputs that panicked and their messages.
/// The corpus must hold at least [`MIN_CORPUS_FILES`] files.
pub fn replay(fuzz_dir: &Path, target: &str, run: impl Fn(&[u8]) + std::panic::RefUnwindSafe) {
    let corpus = inputs(fuzz_dir, &format!("corpus/{target}"));
    assert!(
        corpus.len() >= MIN_CORPUS_FILES,
        "fuzz/corpus/{target} holds {} files, expected at least {MIN_CORPUS_FILES}",
        corpus.len()
    );
    let mut failed = Vec::new();
    for file in corpus
        .iter()
        .chain(&inputs(fuzz_dir, &format!("regressions/{target}")))
    {
        let data = std::fs::read(file).expect("a fuzz input");
        if let Err(panic) = std::panic::catch_unwind(|| run(&data)) {
            let message = panic
                .downcast_ref::<String>()
                .map(String::as_str)
                .or_else(|| panic.downcast_ref::<&str>().copied())
                .unwrap_or("(no message)");
            failed.push(format!("{}: {message}", file.display()));
        }
    }
    assert!(
        failed.is_empty(),
        "the {target} target failed on {} inputs:\n{}",
        failed.len(),
        failed.join("\n\n")
    );
}
