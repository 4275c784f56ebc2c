//! The integration tests of the embedding API (`metasl-jit`), one binary: each module is one concern
//! (see its docs). Tests of what the lowering emits live with `metasl-codegen`. Layout: `docs/testing.md`.

mod deep_programs;
mod handles;
mod host_textures;
mod large_arrays;
mod lazy_compile;
mod quad;
mod specialize;
mod state_defaults;
mod support;
mod textures;
