//! The integration tests of the `metasl` facade, one binary: the conformance suite (data in
//! `tests/conformance/`), the differential tests of the two engines over generated programs
//! (`program_gen` is the generator, also used by the fuzz targets), the `differential` fuzz target's
//! corpus replayed (`fuzz_corpus`), instance binding in both engines (`binding`), bounded execution
//! (budget and interrupts) in both engines (`budget`), the shader declarations of the library dialect
//! (inheritance, `shader_type`, types in `input:`, `brdf` blocks) in both engines (`dialect_shaders`)
//! and the embedding-API tests;
//! `support` holds what they share. Layout and how to run one module: `docs/testing.md`.

mod binding;
mod budget;
mod conformance;
mod dialect_shaders;
mod differential;
mod fuzz_corpus;
mod jit_api;
mod program_gen;
mod support;
