//! Reference interpreter over the MetaSL typed IR.
//!
//! The semantic reference that compiled code is tested against: float32 arithmetic (`half` as
//! f32, `double` as f64), precise math ([`math`], within 2 ulp), the defined results of dialect
//! section 10 (int division by zero gives 0, wrapping arithmetic, saturating float-to-int,
//! out-of-bounds reads give zero and writes are dropped, locals start at zero) and the
//! standard-library formulas of dialect section 5. Spectra, BSDF helpers and textures call the
//! `metasl-runtime` Rust API. `ddx`/`ddy` run in single-point mode: the interpreter evaluates the
//! single-point form sema wrote into the IR, which reads the state differentials held in [`State`].
//!
//! [`Value`], [`State`] and the text form live in `metasl-value` (shared with the JIT) and are
//! re-exported here; instances are bound by executing `metasl-value`'s instantiation plan.
//!
//! ```text
//! let interp = Interpreter::new(&module)?;                   // validates the module
//! let (ret, outs) = interp.call_function(fid, &[Value::Float(1.0)])?;
//! let mut inst = interp.instantiate(shader, &[("base", value)])?;
//! interp.call_method(&mut inst, Method::Name("main"), &State::default())?;
//! ```

mod builtins;
pub mod interp;
mod lanes;
pub mod math;

pub use interp::{Instance, InterpError, Interpreter, Method, Options};
pub use metasl_value::{ParseError, State, TextureHandle, Value, format_value, parse_value};

impl Instance {
    /// The value of the variable `name` (input, output or member).
    pub fn get<'a>(&'a self, m: &metasl_ir::Module, name: &str) -> Option<&'a Value> {
        let sh = m.shaders.get(self.shader.index())?;
        sh.vars
            .iter()
            .position(|v| v.name == name)
            .and_then(|i| self.vars.get(i))
    }

    /// Sets the variable `name`; false if there is none.
    pub fn set(&mut self, m: &metasl_ir::Module, name: &str, value: Value) -> bool {
        let Some(sh) = m.shaders.get(self.shader.index()) else {
            return false;
        };
        match sh.vars.iter().position(|v| v.name == name) {
            Some(i) if i < self.vars.len() => {
                self.vars[i] = value;
                true
            }
            _ => false,
        }
    }
}

#[cfg(test)]
mod tests;
