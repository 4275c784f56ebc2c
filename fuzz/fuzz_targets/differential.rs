//! Fuzz target `differential`: bytes to a generated program, through sema, both engines and the
//! comparison (`src/differential.rs`). Build and run with `fuzz/run` (stable Rust; `docs/testing.md`,
//! "Fuzzing").
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| metasl_fuzz::differential::run(data));
