//! The integration tests of the `metasl` facade, one binary: the conformance suite (data in
//! `tests/conformance/`), the differential tests of the two engines over generated programs
//! (`program_gen` is the generator, also used by the fuzz targets), the `differential` fuzz target's
//! (budget and interrupts) in both engines (`budget`) and the embedding-API tests;
//! (budget and interrupts) in both engines (`budget`), the library-style examples of
//! (budget and interrupts) in both engines (`budget`), the names of dialect section 11 (bare state
//! (budget and interrupts) in both engines (`budget`), the shader declarations of the library dialect
//! (inheritance, `shader_type`, types in `input:`, `brdf` blocks) in both engines (`dialect_shaders`)
//! `examples/library/` against hand-worked values on both engines (`library`) and the embedding-API
//! and the embedding-API tests;
//! corpus replayed (`fuzz_corpus`), dialect section 11's type rules on both engines (`dialect_types`), instance binding in both engines (`binding`), bounded execution
//! corpus replayed (`fuzz_corpus`), instance binding in both engines (`binding`), bounded execution
//! names, built-in constants, per-point input defaults: `dialect_names`) and the embedding-API tests;
//! tests;
//! `support` holds what they share. Layout and how to run one module: `docs/testing.md`.

mod binding;
mod budget;
mod conformance;
mod dialect_arrays;
mod dialect_combined;
mod dialect_names;
mod dialect_preprocessor;
mod dialect_shaders;
mod dialect_types;
mod differential;
mod fuzz_corpus;
mod jit_api;
mod library;
mod program_gen;
mod support;
