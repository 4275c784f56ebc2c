//! The embedding API of MetaSL: compile shaders to native code with Cranelift and call them.
//!
//! ```text
//! Engine (configuration: math mode, opt level, budget and interrupts, specialisation)
//!   └─ compile(source, name) -> Unit          compiled code + reflection; Clone, Send + Sync
//!        ├─ call(function, &[Value])           any global function, typed arguments
//!        └─ instantiate(shader, inputs) -> Instance    inputs bound (defaults where unset)
//!             ├─ specialize()                  main() recompiled with the input values as constants
//!             └─ call_method(name, &StateBlock) / shade(&StateBlock)
//!                  outputs read back by name, or through FloatOutput handles per point
//! ```
//!
//! Inputs cannot change after instantiation (methods cannot write them, and the API has no setter), which
//! is what makes specialisation sound: a specialised instance computes bit for bit what the generic code
//! computes for it, only faster.
//!
//! Values are [`metasl_value::Value`], the same as the reference interpreter's, so the two engines are
//! interchangeable in tests. A [`StateBlock`] holds every state variable (and its d/dx, d/dy) in the
//! layout compiled code reads; fill it once and update fields per shading point.
//!
//! Safety model: compiled code is produced only from validated IR, never traps (dialect section 10),
//! and reads and writes only the blocks this crate allocates with the sizes the layout computes. The
//! `unsafe` calls into it live in `Unit::run_entry` alone. Code memory is freed when the last [`Unit`] (or
//! [`Instance`]) referring to it is dropped.

#![allow(unsafe_code)]

mod binding;
mod engine;
mod error;
mod instance;
mod interrupt;
mod marshal;
mod quad;
mod reflection;
mod state_block;
mod unit;

pub use engine::{Engine, EngineConfig};
pub use error::{CallError, Error};
pub use instance::{FloatOutput, Instance, MethodHandle};
pub use interrupt::InterruptHandle;
pub use marshal::{read_value, write_value};
pub use metasl_codegen::{MathMode, OptLevel};
pub use metasl_ir::{StateVar, Type};
/// Textures a host makes or loads itself and binds with [`Unit::instantiate_with_textures`].
pub use metasl_runtime::{Texture, TextureHandle, TextureKind, TextureStore};
pub use metasl_value::Value;
pub use quad::{QUAD, QuadState, StateBatch};
pub use reflection::{EnumInfo, FunctionInfo, ParamInfo, ShaderInfo, VarInfo};
pub use state_block::{StateBlock, state_layout};
pub use unit::{FunctionHandle, Unit};

// The threading promises of the API, checked at compile time.
const _: () = {
    const fn send_sync<T: Send + Sync>() {}
    const fn send<T: Send>() {}
    send_sync::<Unit>();
    send_sync::<Engine>();
    send_sync::<StateBlock>();
    send_sync::<InterruptHandle>();
    send::<Instance>();
};
