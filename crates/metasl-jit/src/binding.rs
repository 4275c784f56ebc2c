//! Binding a new instance's variables: the instantiation plan of `metasl_value::plan` (the rules the
//! reference interpreter executes too) executed into an instance block.
//!
//! The plan checks the host's names and types and says, per variable, where its value comes from;
//! here each value is produced (a folded default, an initialiser called as compiled code against the
//! default state, a default that is a method of the shader called with the instance block so far, a
//! texture file loaded into the instance's store) and written at its offset of the instance layout.
//! What the plan redoes before every call ([`Bound::refresh`]) becomes steps in the same order: calls
//! of per-point defaults whose result is copied into their input, and byte copies from the state
//! block for the inputs that follow a state variable (`default_to_state`).

use crate::error::CallError;
use crate::marshal::{Buffer, byte_size, read_value, write_value};
use crate::state_block::StateBlock;
use crate::unit::{Unit, read_results};
use metasl_codegen::layout::{BlockLayout, array_stride};
use metasl_ir::{FunctionId, FunctionKind, ShaderId, Type};
use metasl_runtime::{MslRuntimeTable, TextureStore};
use metasl_value::Value;
use metasl_value::plan::{BindError, Follow, Refresh, Source, runtime_texture_kind};

/// A new instance's variables, bound: what an [`crate::Instance`] is made of.
pub(crate) struct Bound {
    /// The shader.
    pub(crate) shader: ShaderId,
    /// The instance block with every variable written.
    pub(crate) block: Buffer,
    /// The instance's textures: the host's store with the files the binding loaded.
    pub(crate) textures: TextureStore,
    /// What is redone before every call, in order: per-point defaults and state follows.
    pub(crate) refresh: Vec<RefreshStep>,
    /// The elements of the unsized input arrays, which the instance block points to.
    pub(crate) input_arrays: Vec<InputArray>,
}

/// The elements of one unsized input array (`T name[]`) of an instance, marshalled as a `T[len]`
/// block; the instance block holds the address of `data` and `len` (`abi::layout`, `T[]`). The data
/// is never written after binding (inputs are read-only), so clones of the instance share it.
pub(crate) struct InputArray {
    /// The shader variable.
    pub(crate) var: usize,
    /// The elements (at least one element's bytes, zero when there is none: code reads element 0
    /// before masking an out-of-bounds read).
    pub(crate) data: Buffer,
    /// The element count.
    pub(crate) len: usize,
}

impl InputArray {
    /// Marshals `value` (a `Value::Array` of `elem`s; anything else is empty) and writes its address and
    /// count at `off` of `block`.
    fn bind(
        m: &metasl_ir::Module,
        var: usize,
        elem: &Type,
        value: &Value,
        block: &mut [u8],
        off: usize,
    ) -> InputArray {
        let len = match value {
            Value::Array(items) => items.len(),
            _ => 0,
        };
        let ty = Type::array(elem.clone(), Some(len.max(1) as u32));
        let mut data = Buffer::new(crate::marshal::byte_size(m, &ty) as u32);
        write_value(m, data.bytes_mut(), 0, &ty, value);
        let ptr = data.ptr() as usize as u64;
        block[off..off + 8].copy_from_slice(&ptr.to_le_bytes());
        block[off + 8..off + 12].copy_from_slice(&(len as u32).to_le_bytes());
        InputArray { var, data, len }
    }

    /// The elements as a value.
    pub(crate) fn value(&self, m: &metasl_ir::Module, elem: &Type) -> Value {
        let stride = array_stride(m, elem) as usize;
        Value::Array(
            (0..self.len)
                .map(|i| read_value(m, self.data.bytes(), i * stride, elem))
                .collect(),
        )
    }
}

/// One step an instance does before every method call ([`Bound::refresh`]).
#[derive(Clone, Debug)]
pub(crate) enum RefreshStep {
    /// An unbound input that follows a state variable: copy `len` bytes of the state block at `src`
    /// to the instance block at `dst`.
    Copy { dst: usize, src: usize, len: usize },
    /// An unbound input whose default is per point: call `func` (with the instance block when
    /// `method`) and copy its result (`len` bytes at `ret` of `args`) to the instance block at `dst`.
    Default {
        func: FunctionId,
        method: bool,
        args: Buffer,
        ret: usize,
        dst: usize,
        len: usize,
        /// For an unsized input array: its element count. The default's result (a `T[count]`) then
        /// stays in `args`, and the instance block's pointer and count are set to it, since the
        /// block holds no elements of such an input (`abi::layout`, `T[]`).
        array: Option<u32>,
    },
}

impl RefreshStep {
    /// Where in the instance block the step writes.
    pub(crate) fn dst(&self) -> usize {
        match self {
            RefreshStep::Copy { dst, .. } | RefreshStep::Default { dst, .. } => *dst,
        }
    }
}

/// The JIT's error for a plan's binding error.
fn bind_error(e: BindError) -> CallError {
    match e {
        BindError::NotAnInput { name } => CallError::NotFound {
            what: "input",
            name,
        },
        BindError::WrongType { input, expected } => CallError::BadArguments {
            why: format!("input `{input}` must be a `{expected}`"),
            name: input,
        },
        BindError::BadTexture { ref input, .. }
        | BindError::WrongElementType { ref input, .. }
        | BindError::TooManyElements { ref input, .. } => CallError::BadArguments {
            name: input.clone(),
            why: e.to_string(),
        },
    }
}

/// Binds `inputs` to a new instance of `shader`, with `textures` as its texture store (the engine's
/// search paths are added after the store's own, for the files the binding loads).
pub(crate) fn bind(
    unit: &Unit,
    shader: &str,
    inputs: &[(&str, Value)],
    mut textures: TextureStore,
) -> Result<Bound, CallError> {
    let m = &unit.inner.module;
    let sid = m.find_shader(shader).ok_or_else(|| CallError::NotFound {
        what: "shader",
        name: shader.to_string(),
    })?;
    for path in &unit.inner.engine.config.texture_search_paths {
        textures.add_search_path(path.clone());
    }
    // The plan has one entry per shader of the module `sid` was found in.
    let plan = unit
        .inner
        .plan
        .shader(sid)
        .ok_or_else(|| CallError::NotFound {
            what: "shader",
            name: shader.to_string(),
        })?;
    let binding = plan.bind(m, inputs, &textures).map_err(bind_error)?;
    let layout = &unit.inner.instance_layouts[sid.index()];
    let mut block = Buffer::new(layout.size);
    let mut input_arrays = Vec::new();
    for (i, (var, source)) in plan.vars.iter().zip(&binding.sources).enumerate() {
        let owned;
        let value = match *source {
            Source::Given(v) | Source::Constant(v) => v,
            Source::LoadTexture { file, kind } => {
                let handle = textures
                    .load(file, runtime_texture_kind(kind), &Default::default())
                    .map_err(|e| CallError::Texture {
                        input: var.name.clone(),
                        message: e.to_string(),
                    })?;
                owned = Value::Texture(handle);
                &owned
            }
            Source::Run(init) if matches!(m.function(init).kind, FunctionKind::Method(_)) => {
                // A default over earlier inputs: the method reads the block written so far.
                let (mut args, _) = unit.arg_block(init, &[])?;
                let table = MslRuntimeTable::builtin(&textures);
                unit.run(
                    init,
                    &mut args,
                    Some(&mut block),
                    &StateBlock::new(),
                    &table,
                )?;
                let f = m.function(init);
                owned = read_results(m, f, &unit.inner.arg_layouts[init.index()], &args).0;
                &owned
            }
            Source::Run(init) => {
                owned = unit.call_id(init, &[], &StateBlock::new())?.0;
                &owned
            }
            Source::Zero => {
                owned = Value::zero(&var.ty, m);
                &owned
            }
        };
        let off = layout.offsets[i] as usize;
        if let Type::Array(elem, None) = &var.ty {
            let data = InputArray::bind(m, i, elem, value, block.bytes_mut(), off);
            input_arrays.push(data);
        } else {
            write_value(m, block.bytes_mut(), off, &var.ty, value);
        }
    }
    // The index input of a per-texture-space follow is read now (bound or defaulted).
    let state_layout = BlockLayout::state(m);
    let mut refresh = Vec::with_capacity(binding.refresh.len());
    for step in &binding.refresh {
        refresh.push(match *step {
            Refresh::Follow { var, follow: f } => {
                let index = f
                    .elements
                    .and_then(|(_, index)| index)
                    .map(|j| read_value(m, block.bytes(), layout.offsets[j] as usize, &Type::INT));
                let follow = f.resolve(var, index.as_ref());
                RefreshStep::Copy {
                    dst: layout.offsets[var] as usize,
                    src: state_offset(m, &state_layout, &follow),
                    len: 4 * follow.lanes as usize,
                }
            }
            Refresh::Default { var, init } => {
                let f = m.function(init);
                let (mut args, _) = unit.arg_block(init, &[])?;
                let ret = unit.inner.arg_layouts[init.index()].offsets[0] as usize;
                // An unsized input's elements live in the step's argument block from now on:
                // they start as the value bound above.
                if let (Type::Array(_, None), Some(bound)) = (
                    &plan.vars[var].ty,
                    input_arrays.iter().find(|a: &&InputArray| a.var == var),
                ) {
                    let n = byte_size(m, &f.ret).min(bound.data.bytes().len());
                    args.bytes_mut()[ret..ret + n].copy_from_slice(&bound.data.bytes()[..n]);
                }
                RefreshStep::Default {
                    func: init,
                    method: matches!(f.kind, FunctionKind::Method(_)),
                    args,
                    ret,
                    dst: layout.offsets[var] as usize,
                    len: byte_size(m, &f.ret),
                    array: match (&plan.vars[var].ty, &f.ret) {
                        (Type::Array(_, None), Type::Array(_, Some(n))) => Some(*n),
                        _ => None,
                    },
                }
            }
        });
    }
    Ok(Bound {
        shader: sid,
        block,
        textures,
        refresh,
        input_arrays,
    })
}

/// Where the followed lanes start in the state block.
fn state_offset(m: &metasl_ir::Module, state_layout: &BlockLayout, follow: &Follow) -> usize {
    let base = state_layout.offsets[follow.state.index()] as usize;
    match (follow.element, follow.state.ty()) {
        (Some(k), Type::Array(elem, _)) => base + k * array_stride(m, &elem) as usize,
        _ => base,
    }
}
