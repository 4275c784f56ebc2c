//! The integration tests of `metasl-value`, one binary: the text form of values (`text`) and the
//! instantiation plan on hand-built IR (`plan`).

mod plan;
mod text;
