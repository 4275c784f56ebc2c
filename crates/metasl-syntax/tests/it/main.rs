//! The integration tests of `metasl-syntax`, one binary: each module is one concern (see its docs).
//! Layout and how to run one module: `docs/testing.md`.

mod fuzz_corpus;
mod preprocessor;
mod robustness;
mod snapshots;
