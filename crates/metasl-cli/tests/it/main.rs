//! The integration tests of `metaslc`, one binary: each module is one concern (see its docs).
//! Layout and how to run one module: `docs/testing.md`.

mod cli;
mod diagnostics;
