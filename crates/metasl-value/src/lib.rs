//! Values, renderer state and the instantiation plan: what the MetaSL engines share.
//!
//! Both engines (the reference interpreter `metasl-interp` and the Cranelift embedding API
//! `metasl-jit`) speak [`Value`] and [`State`], so a host or a test can drive either with the same
//! data, and both bind shader instances by executing one [`plan::Plan`] computed from the IR, so they
//! follow one set of rules for inputs, defaults, texture files and state-following inputs.
//!
//! - [`value`]: [`Value`], zero values, type checks, folded constants as values;
//! - [`state`]: [`State`], every state variable with its d/dx, d/dy;
//! - [`text`]: the MetaSL constructor-syntax text form ([`format_value`], [`parse_value`]);
//! - [`plan`]: the instantiation plan.
//!
//! Depends on `metasl-ir` (types, the module) and `metasl-runtime` (texture handles and store) only.

pub mod plan;
pub mod state;
pub mod text;
pub mod value;

/// The handle of a texture in an engine's texture store, as [`Value::Texture`] holds it.
pub use metasl_runtime::TextureHandle;
pub use plan::{BindError, Binding, Fallback, Follow, Plan, ShaderPlan, Source, StateFollow};
pub use state::State;
pub use text::{ParseError, format_value, parse_value};
pub use value::Value;
