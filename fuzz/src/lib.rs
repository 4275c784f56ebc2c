//! The bodies of the fuzz targets, one module per target with a `run(&[u8])`: the libFuzzer binaries
//! (`fuzz_targets/`) call them, and the workspace's corpus replay tests include the same files by
//! `#[path]`, so every corpus file and kept crash is run on stable by `cargo test` exactly as the
//! fuzzer runs it. How to build and run the campaign: `docs/testing.md`, "Fuzzing".

pub mod differential;
pub mod parse;

// The differential tests' generator and comparison, shared with them file for file.
#[path = "../../tests/it/program_gen.rs"]
#[allow(dead_code)]
mod program_gen;
#[path = "../../tests/it/support.rs"]
// The fuzz targets use the comparison helpers, not the test binaries' process helpers.
#[allow(dead_code, unused_imports)]
mod support;
