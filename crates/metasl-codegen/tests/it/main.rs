//! The integration tests of `metasl-codegen`, one binary: each module is one concern (see its docs);
//! `support` holds the helpers they share. The modules `alias_regions`, `control_flow_shape`,
//! `derivatives`, `exact_rsqrt`, `inline_lowerings` and `out_of_line_calls` compile MetaSL through the
//! embedding API (`metasl-jit`, a dev-dependency) and inspect what the lowering emits or compare it
//! with the interpreter. Layout and how to run one module: `docs/testing.md`.

mod alias_regions;
mod aot;
mod compiled_semantics;
mod control_flow_shape;
mod derivatives;
mod exact_rsqrt;
mod fastmath;
mod fastmath_edges;
mod inline_lowerings;
mod jit;
mod out_of_line_calls;
mod precise;
mod rounding;
mod support;
mod vecmath;
