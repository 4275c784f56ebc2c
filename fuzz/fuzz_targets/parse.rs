//! Fuzz target `parse`: any bytes through decoding, lexing, parsing and diagnostic rendering
//! (`src/parse.rs`). Build and run with `fuzz/run` (stable Rust; `docs/testing.md`, "Fuzzing").
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| metasl_fuzz::parse::run(data));
