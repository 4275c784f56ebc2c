//! [`StateBlock`]: the state variables (with d/dx, d/dy) in the layout compiled code reads.

use crate::marshal::{Buffer, read_value, write_value};
use metasl_codegen::layout::BlockLayout;
use metasl_ir::{Module, StateVar};
use metasl_value::Value;

/// Every state variable with its d/dx and d/dy, laid out as compiled code reads them.
#[derive(Clone, Debug)]
pub struct StateBlock {
    module_state: BlockLayout,
    pub(crate) values: Buffer,
    pub(crate) dx: Buffer,
    pub(crate) dy: Buffer,
}

impl StateBlock {
    /// A block holding the reference interpreter's default state (an eye ray hitting z = 0, normal +z).
    pub fn new() -> StateBlock {
        static DEFAULT: std::sync::OnceLock<StateBlock> = std::sync::OnceLock::new();
        DEFAULT
            .get_or_init(|| StateBlock::from_state(&metasl_value::State::default()))
            .clone()
    }

    /// The same values as an interpreter state.
    pub fn from_state(state: &metasl_value::State) -> StateBlock {
        let m = Module::default();
        let layout = BlockLayout::state(&m);
        let mut s = StateBlock {
            values: Buffer::new(layout.size),
            dx: Buffer::new(layout.size),
            dy: Buffer::new(layout.size),
            module_state: layout,
        };
        for &v in StateVar::ALL {
            s.set(v, state.get(v));
            s.set_dx(v, state.dx(v));
            s.set_dy(v, state.dy(v));
        }
        s
    }

    fn write(layout: &BlockLayout, buf: &mut Buffer, v: StateVar, value: &Value) {
        let m = Module::default();
        write_value(
            &m,
            buf.bytes_mut(),
            layout.offsets[v.index()] as usize,
            &v.ty(),
            value,
        );
    }

    /// Sets a state variable (a `Value` of its type; `String` variables are not visible to compiled code).
    pub fn set(&mut self, v: StateVar, value: &Value) {
        Self::write(&self.module_state, &mut self.values, v, value);
    }

    /// Sets d/dx of a state variable.
    pub fn set_dx(&mut self, v: StateVar, value: &Value) {
        Self::write(&self.module_state, &mut self.dx, v, value);
    }

    /// Sets d/dy of a state variable.
    pub fn set_dy(&mut self, v: StateVar, value: &Value) {
        Self::write(&self.module_state, &mut self.dy, v, value);
    }

    /// Sets a `float3` state variable without building a `Value` (the per-point fast path).
    #[inline]
    pub fn set_float3(&mut self, v: StateVar, x: [f32; 3]) {
        let off = self.module_state.offsets[v.index()] as usize;
        self.values.bytes_mut()[off..off + 12].copy_from_slice(bytemuck::bytes_of(&x));
    }

    /// Sets a `float` state variable.
    #[inline]
    pub fn set_float(&mut self, v: StateVar, x: f32) {
        let off = self.module_state.offsets[v.index()] as usize;
        self.values.bytes_mut()[off..off + 4].copy_from_slice(&x.to_le_bytes());
    }

    /// Sets texture coordinate `space` (`state::texture_coordinate[space]`, a `float4`).
    #[inline]
    pub fn set_texture_coordinate(&mut self, space: usize, uv: [f32; 4]) {
        let off = self.module_state.offsets[StateVar::TextureCoordinate.index()] as usize
            + 16 * space.min(3);
        self.values.bytes_mut()[off..off + 16].copy_from_slice(bytemuck::bytes_of(&uv));
    }

    /// Reads a state variable back.
    pub fn get(&self, v: StateVar) -> Value {
        let m = Module::default();
        read_value(
            &m,
            self.values.bytes(),
            self.module_state.offsets[v.index()] as usize,
            &v.ty(),
        )
    }
}

impl Default for StateBlock {
    fn default() -> Self {
        StateBlock::new()
    }
}

/// State layout of a module (the same for every module; exposed for hosts that fill blocks themselves).
pub fn state_layout() -> BlockLayout {
    BlockLayout::state(&Module::default())
}
