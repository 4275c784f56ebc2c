//! The integration tests of `metasl-runtime`, one binary: each module is one concern (see its docs).
//! Layout and how to run one module: `docs/testing.md`.

mod bsdf;
mod c_abi;
mod header;
mod math;
mod spectrum;
mod textures;
