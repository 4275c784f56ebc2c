//! Typed intermediate representation of MetaSL programs.
//!
//! The contract between sema (the only producer), the reference interpreter and codegen; its shape
//! is documented in `docs/ir-design.md`. A module that passes [`validate`] may be indexed and
//! unwrapped freely by every consumer: ids are in range, types agree, builtin calls match the
//! [`builtins`] table, places are well formed and there is no recursion.
//!
//! Module dependency order (each module uses only those before it; there are no cycles):
//! [`ids`] -> [`types`] -> [`state`], [`builtins`] -> [`expr`] -> [`module`] -> [`builder`],
//! [`dump`](mod@dump), [`validate`](mod@validate). Everything a consumer needs is re-exported here at
//! the crate root.

pub mod builder;
pub mod builtins;
pub mod dump;
pub mod expr;
pub mod ids;
pub mod module;
pub mod state;
pub mod types;
pub mod validate;

pub use builtins::{Builtin, Signature};
pub use dump::dump;
pub use expr::{
    Arg, Axis, BinaryOp, Block, Expr, ExprNode, Literal, Operands, Place, PlaceRoot, Projection,
    Stmt, SwitchCase, UnaryOp,
};
pub use ids::{EnumId, ExprId, FunctionId, GlobalId, LocalId, ShaderId, ShaderVarId, StructId};
pub use module::{
    Annotation, BrdfOutput, ConstValue, EnumDef, Field, Function, FunctionKind, GlobalConst, Local,
    Module, Param, ParamMode, Shader, ShaderKind, ShaderType, ShaderVar, StructDef, VarRole,
};
pub use state::{
    MAX_TEXTURE_SPACES, SPECTRUM_SAMPLES, StateVar, WAVELENGTH_MAX, WAVELENGTH_MIN, bsdf,
};
pub use types::{Scalar, TextureKind, Type};
pub use validate::{ValidationError, swizzle_type, validate};

pub use metasl_diagnostics::Span;

/// The resource limits of every stage, in one place (the `metasl-limits` crate, which the syntax
/// crate also sees).
pub use metasl_limits as limits;
