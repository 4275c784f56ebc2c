//! The integration tests of the `metasl` facade, one binary: the conformance suite (data in
//! `tests/conformance/`), the differential tests of the two engines over generated programs
//! (`program_gen` is the generator, also used by the fuzz targets), the `differential` fuzz target's
//! corpus replayed (`fuzz_corpus`), instance binding in both engines (`binding`), bounded execution
//! (budget and interrupts) in both engines (`budget`), the library-style examples of
//! `examples/library/` against hand-worked values on both engines (`library`) and the embedding-API
//! tests;
//! `support` holds what they share. Layout and how to run one module: `docs/testing.md`.

mod binding;
mod budget;
mod conformance;
mod differential;
mod fuzz_corpus;
mod jit_api;
mod library;
mod program_gen;
mod support;
