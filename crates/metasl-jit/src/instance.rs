//! [`Instance`]: a shader with its inputs bound (defaults, textures), its methods (by name or through a
//! [`MethodHandle`]) and `main()` called per shading point, outputs read by name or through
//! [`FloatOutput`] handles, and specialisation of `main()` to the instance's input values.

use crate::binding::{Bound, InputArray, RefreshStep};
use crate::error::CallError;
use crate::marshal::{Buffer, read_value};
use crate::state_block::StateBlock;
use crate::unit::{Scratch, Unit, read_results};
use cranelift_jit::JITModule;
use metasl_codegen::lower::Specialization;
use metasl_ir::{FunctionId, Module, ShaderId, VarRole};
use metasl_runtime::{MslRuntimeTable, TextureStore};
use metasl_value::Value;
use std::sync::{Arc, Mutex};

impl Unit {
    /// Creates an instance of a shader with inputs bound by name (defaults where unset), by the
    /// instantiation plan both engines follow (`metasl_value::plan`, `docs/language.md`). Texture inputs
    /// take a file name (`Value::String`) or `Value::Texture(TextureHandle::UNBOUND)`; defaults naming a
    /// file are loaded now, so a file that cannot be read is reported here, with its path. To bind
    /// textures made in memory, use [`Unit::instantiate_with_textures`].
    pub fn instantiate(
        &self,
        shader: &str,
        inputs: &[(&str, Value)],
    ) -> Result<Instance, CallError> {
        self.instantiate_with_textures(shader, inputs, TextureStore::new())
    }

    /// [`Unit::instantiate`] with `textures` as the instance's texture store: a store the host filled
    /// ([`TextureStore::insert`] of a [`metasl_runtime::Texture`] made in memory, or files it loaded
    /// itself), whose handles texture inputs can be bound to (`Value::Texture(handle)`; a handle that is
    /// not in the store, or is a texture of another kind, is a [`CallError::BadArguments`]). File names,
    /// bound or defaults, are loaded into the same store, resolved against its search paths and then
    /// the engine's. The store is the instance's (shared by its clones) and read-only from then on;
    /// instances that sample the same textures with different inputs each need a store holding them.
    pub fn instantiate_with_textures(
        &self,
        shader: &str,
        inputs: &[(&str, Value)],
        textures: TextureStore,
    ) -> Result<Instance, CallError> {
        let Bound {
            shader: sid,
            block,
            textures: store,
            refresh,
            input_arrays,
        } = crate::binding::bind(self, shader, inputs, textures)?;
        let m = &self.inner.module;
        let s = &m.shaders[sid.index()];
        let store = Arc::new(store);
        let table = SharedTable(MslRuntimeTable::builtin(&store));
        let main = s.methods.iter().copied().find(|id| {
            let f = m.function(*id);
            f.name == "main" && f.params.is_empty()
        });
        let scratch = Buffer::new(main.map_or(16, |id| self.inner.arg_layouts[id.index()].size));
        let mut instance = Instance {
            unit: self.clone(),
            shader: sid,
            block,
            store,
            table,
            refresh,
            input_arrays: Arc::new(input_arrays),
            main,
            scratch,
            arrays: Scratch::default(),
            specialized: None,
            shade_entry: 0,
            shade_scratch: 0,
            quad: None,
        };
        if self.inner.engine.config.specialize && main.is_some() {
            instance.specialize()?;
        }
        Ok(instance)
    }
}

/// A runtime table whose host context is an instance's `Arc<TextureStore>`.
#[derive(Clone, Copy)]
struct SharedTable(MslRuntimeTable);

// SAFETY: the table holds function pointers (thread-safe) and a host context pointing to a `TextureStore`
// owned by the same `Instance` through an `Arc`; the store is never mutated after instantiation and
// `TextureStore` is `Sync`, so moving or sharing the table across threads only shares read-only data.
unsafe impl Send for SharedTable {}
// SAFETY: as above: every access through the table is a read of immutable data.
unsafe impl Sync for SharedTable {}

/// Where an instance keeps the float lanes of one shader variable ([`Instance::float_output`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FloatOutput {
    /// The unit's identity (the address of its shared part), so a handle of another unit is refused.
    unit: usize,
    shader: ShaderId,
    offset: usize,
    lanes: usize,
}

impl FloatOutput {
    /// The number of float lanes (4 for a `Color`).
    pub fn lanes(&self) -> usize {
        self.lanes
    }
}

/// A shader with its inputs bound: call its methods per shading point, read its outputs.
///
/// An instance is `Send`; share one across threads by cloning it (each clone has its own variables,
/// while code and textures are shared).
#[derive(Clone)]
pub struct Instance {
    unit: Unit,
    shader: ShaderId,
    block: Buffer,
    /// The instance's textures; `table`'s host context points into this allocation.
    store: Arc<TextureStore>,
    /// The runtime table over `store` (which lives in its `Arc`, so the pointer stays valid in clones).
    table: SharedTable,
    /// `main()` if the shader has one, and its argument block, so `shade` allocates nothing.
    main: Option<FunctionId>,
    scratch: Buffer,
    /// What is redone before every call, in order: unbound inputs whose default is per point (the
    /// default called, its result copied in) and those that follow a state variable
    /// (`default_to_state`: byte copies from the state block).
    refresh: Vec<RefreshStep>,
    /// The elements of the unsized input arrays, which `block` points to: shared by the clones
    /// (read-only), so their addresses stay valid as long as any clone lives.
    input_arrays: Arc<Vec<InputArray>>,
    /// `main()` compiled with this instance's input values as constants ([`Instance::specialize`]).
    specialized: Option<Arc<SpecializedMain>>,
    /// The address `shade` calls (the specialised or the generic `main`), 0 until first resolved: the
    /// per-point path then reads no `Arc` and no entry table.
    shade_entry: usize,
    /// The scratch memory a call at `shade_entry` needs (0 for most shaders).
    shade_scratch: usize,
    /// Scratch memory for `shade`'s large arrays (`CallContext::scratch`), the instance's own so the
    /// per-point path allocates nothing after the first call (and takes no lock).
    arrays: Scratch,
    /// Quad calls ([`Instance::shade_quad`]): the variables of the four lanes (the quad layout), made
    /// from `block` at the first quad call; the quad kernel's address and scratch need (0 until first
    /// resolved) and `main()`'s argument block in the quad layout.
    quad: Option<QuadParts>,
}

/// What quad calls of an instance keep ([`Instance::quad`]).
#[derive(Clone)]
struct QuadParts {
    block: Buffer,
    entry: usize,
    scratch: usize,
    args: Buffer,
    /// The quad kernel of `main()` specialised to the inputs, when the instance is specialised.
    specialized: Option<Arc<SpecializedMain>>,
}

/// Code of one instance's specialised `main()`: its entry address and the module holding it.
struct SpecializedMain {
    entry: usize,
    /// The scratch memory a call at `entry` needs.
    scratch: usize,
    /// In a mutex only to make the `Arc` shareable; it is touched once, when dropped.
    code: Mutex<Option<JITModule>>,
}

impl Drop for SpecializedMain {
    fn drop(&mut self) {
        let code = match self.code.get_mut() {
            Ok(c) => c.take(),
            Err(poisoned) => poisoned.into_inner().take(),
        };
        if let Some(code) = code {
            // SAFETY: the last instance holding this `Arc` is gone, and only instances call `entry`.
            unsafe { code.free_memory() };
        }
    }
}

/// A method of a shader, looked up once by name ([`Instance::method`]) and then called with
/// [`Instance::call_method_handle`] on any instance of that shader in the same unit, without a name lookup.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MethodHandle {
    /// The serial number of the unit, so a handle of another unit is refused.
    unit: u64,
    shader: ShaderId,
    func: FunctionId,
}

/// The method `name` of shader `shader` of `m`.
fn find_method(m: &Module, shader: ShaderId, name: &str) -> Result<FunctionId, CallError> {
    m.shaders[shader.index()]
        .methods
        .iter()
        .copied()
        .find(|id| m.function(*id).name == name)
        .ok_or_else(|| CallError::NotFound {
            what: "method",
            name: name.to_string(),
        })
}

impl Unit {
    /// A handle to the method `name` of shader `shader`, valid for every instance of that shader in
    /// this unit: the handle [`Instance::method`] gives, for hosts that look their methods up once,
    /// before they instantiate.
    pub fn method(&self, shader: &str, name: &str) -> Result<MethodHandle, CallError> {
        let m = &self.inner.module;
        let sid = m.find_shader(shader).ok_or_else(|| CallError::NotFound {
            what: "shader",
            name: shader.to_string(),
        })?;
        Ok(MethodHandle {
            unit: self.serial(),
            shader: sid,
            func: find_method(m, sid, name)?,
        })
    }
}

impl Instance {
    fn find_method(&self, name: &str) -> Result<FunctionId, CallError> {
        find_method(&self.unit.inner.module, self.shader, name)
    }

    /// Calls a method with arguments; returns its result and `out`/`inout` values.
    pub fn call_method(
        &mut self,
        name: &str,
        args: &[Value],
        state: &StateBlock,
    ) -> Result<(Value, Vec<Value>), CallError> {
        let func = self.find_method(name)?;
        self.call_method_id(func, args, state)
    }

    /// A handle to the method `name` (the one [`Instance::call_method`] calls by that name), valid for
    /// every instance of this shader in this unit.
    pub fn method(&self, name: &str) -> Result<MethodHandle, CallError> {
        Ok(MethodHandle {
            unit: self.unit.serial(),
            shader: self.shader,
            func: self.find_method(name)?,
        })
    }

    /// [`Instance::call_method`] through a handle from [`Instance::method`]: no name lookup. A handle of
    /// another unit or shader is a [`CallError::ForeignHandle`]; arguments are checked as by name.
    pub fn call_method_handle(
        &mut self,
        method: &MethodHandle,
        args: &[Value],
        state: &StateBlock,
    ) -> Result<(Value, Vec<Value>), CallError> {
        if method.unit != self.unit.serial() || method.shader != self.shader {
            return Err(CallError::ForeignHandle { what: "method" });
        }
        self.call_method_id(method.func, args, state)
    }

    /// Calls method `func` of this instance's shader.
    fn call_method_id(
        &mut self,
        func: FunctionId,
        args: &[Value],
        state: &StateBlock,
    ) -> Result<(Value, Vec<Value>), CallError> {
        let unit = self.unit.clone();
        let m = &unit.inner.module;
        let (mut block, _arrays) = unit.arg_block(func, args)?;
        self.refresh(state)?;
        unit.run(
            func,
            &mut block,
            Some(&mut self.block),
            state,
            &self.table.0,
        )?;
        Ok(read_results(
            m,
            m.function(func),
            &unit.inner.arg_layouts[func.index()],
            &block,
        ))
    }

    /// The steps done before every call: per-point defaults run against `state` (each with the whole
    /// budget, as the interpreter runs them) and state lanes copied into inputs that follow it.
    #[inline]
    fn refresh(&mut self, state: &StateBlock) -> Result<(), CallError> {
        for step in &mut self.refresh {
            match step {
                RefreshStep::Copy { dst, src, len } => {
                    let (dst, src, len) = (*dst, *src, *len);
                    self.block.bytes_mut()[dst..dst + len]
                        .copy_from_slice(&state.values.bytes()[src..src + len]);
                }
                RefreshStep::Default {
                    func,
                    method,
                    args,
                    ret,
                    dst,
                    len,
                    array,
                } => {
                    let entry = self.unit.entry(*func)?;
                    let need = self.unit.scratch_need(*func);
                    let instance = if *method { Some(&mut self.block) } else { None };
                    self.unit.run_entry(
                        entry,
                        args,
                        instance,
                        state,
                        &self.table.0,
                        &mut self.arrays,
                        need,
                    )?;
                    let (ret, dst, len) = (*ret, *dst, *len);
                    match array {
                        // The elements stay in this step's own argument block (each clone of the
                        // instance has its own), so the pointer is set again on every call.
                        Some(count) => {
                            let at = args.ptr().wrapping_add(ret) as usize as u64;
                            let slot = &mut self.block.bytes_mut()[dst..dst + 12];
                            slot[..8].copy_from_slice(&at.to_le_bytes());
                            slot[8..].copy_from_slice(&count.to_le_bytes());
                        }
                        None => self.block.bytes_mut()[dst..dst + len]
                            .copy_from_slice(&args.bytes()[ret..ret + len]),
                    }
                }
            }
        }
        Ok(())
    }

    /// Compiles `main()` again with this instance's input values as constants, and uses that code for
    /// [`Instance::shade`] from now on (done at instantiation when
    /// [`crate::EngineConfig::specialize`] is set). Inputs that follow a state variable
    /// (`default_to_state`), inputs whose default is evaluated per point, and texture inputs are not
    /// folded; the results are those of the generic code, bit for bit.
    pub fn specialize(&mut self) -> Result<(), CallError> {
        let (code, entry, scratch) =
            self.compile_specialized(None, crate::engine::Kernel::Point)?;
        self.specialized = Some(Arc::new(SpecializedMain {
            entry,
            scratch,
            code: Mutex::new(Some(code)),
        }));
        self.shade_entry = entry;
        self.shade_scratch = scratch;
        Ok(())
    }

    /// The optimised Cranelift IR and machine code of `main()` specialised to this instance's inputs (what
    /// [`Instance::specialize`] compiles; `metaslc emit-asm --specialize`), compiled afresh and discarded.
    pub fn disassemble_specialized(&self) -> Result<String, CallError> {
        let mut listing = String::new();
        let (code, _, _) =
            self.compile_specialized(Some(&mut listing), crate::engine::Kernel::Point)?;
        // SAFETY: the entry address of `code` was dropped unused.
        unsafe { code.free_memory() };
        Ok(listing)
    }

    /// Compiles `main()` with the foldable inputs (all but those following the state) as constants.
    fn compile_specialized(
        &self,
        listing: Option<&mut String>,
        kernel: crate::engine::Kernel,
    ) -> Result<(JITModule, usize, usize), CallError> {
        let Some(main) = self.main else {
            return Err(CallError::NotFound {
                what: "method",
                name: "main".into(),
            });
        };
        let inner = &self.unit.inner;
        let m = &inner.module;
        let layout = &inner.instance_layouts[self.shader.index()];
        let fold: Vec<bool> = m.shaders[self.shader.index()]
            .vars
            .iter()
            .enumerate()
            .map(|(i, v)| {
                let at = layout.offsets[i] as usize;
                v.role == VarRole::Input && !self.refresh.iter().any(|r| r.dst() == at)
            })
            .collect();
        let spec = Specialization {
            shader: self.shader,
            instance: self.block.bytes(),
            fold: &fold,
        };
        let (code, compiled) = crate::engine::build_kernels(
            &inner.engine.target,
            &inner.engine.config,
            m,
            &[main],
            Some(spec),
            listing,
            kernel,
        )?;
        let (entry, scratch) = compiled.first().map_or((0, 0), |c| (c.1, c.2));
        Ok((code, entry, scratch))
    }

    /// Whether `shade` runs code specialised to this instance's inputs.
    pub fn is_specialized(&self) -> bool {
        self.specialized.is_some()
    }

    /// Calls `main()` for one shading point (the per-point fast path: no allocation, no name lookup).
    #[inline]
    pub fn shade(&mut self, state: &StateBlock) -> Result<(), CallError> {
        if self.shade_entry == 0 || !self.refresh.is_empty() {
            return self.shade_prepare(state);
        }
        self.unit.run_entry(
            self.shade_entry,
            &mut self.scratch,
            Some(&mut self.block),
            state,
            &self.table.0,
            &mut self.arrays,
            self.shade_scratch,
        )
    }

    /// [`Instance::shade`] when there is more to do than the call: resolving `main` (the first call), or
    /// copying state into inputs that follow it. Kept out of line so the common path stays small enough
    /// to inline into the host's loop.
    #[inline(never)]
    fn shade_prepare(&mut self, state: &StateBlock) -> Result<(), CallError> {
        let Some(main) = self.main else {
            return Err(CallError::NotFound {
                what: "method",
                name: "main".into(),
            });
        };
        self.refresh(state)?;
        if self.shade_entry == 0 {
            (self.shade_entry, self.shade_scratch) = match &self.specialized {
                Some(spec) => (spec.entry, spec.scratch),
                None => (self.unit.entry(main)?, self.unit.scratch_need(main)),
            };
        }
        self.unit.run_entry(
            self.shade_entry,
            &mut self.scratch,
            Some(&mut self.block),
            state,
            &self.table.0,
            &mut self.arrays,
            self.shade_scratch,
        )
    }

    pub(crate) fn main_function(&self) -> Result<FunctionId, CallError> {
        self.main.ok_or_else(|| CallError::NotFound {
            what: "method",
            name: "main".into(),
        })
    }

    pub(crate) fn has_refresh(&self) -> bool {
        !self.refresh.is_empty()
    }

    /// Runs the per-point steps ([`Self::refresh`]) against `state` on the single-point block.
    pub(crate) fn refresh_for(&mut self, state: &StateBlock) -> Result<(), CallError> {
        self.refresh(state)
    }

    pub(crate) fn block_bytes(&self) -> &[u8] {
        self.block.bytes()
    }

    pub(crate) fn block_bytes_mut(&mut self) -> &mut [u8] {
        self.block.bytes_mut()
    }

    /// The four lanes' variables, made from the single-point block at the first use.
    pub(crate) fn quad_block_mut(&mut self) -> &mut Buffer {
        if self.quad.is_none() {
            let size = self.block.bytes().len();
            let mut block = Buffer::new((crate::quad::QUAD * size) as u32);
            let b = self.block.bytes();
            crate::quad::widen([b, b, b, b], block.bytes_mut());
            let args = match self.main {
                Some(main) => {
                    let n = self.unit.inner.arg_layouts[main.index()].size as usize;
                    Buffer::new((crate::quad::QUAD * n.next_multiple_of(8)) as u32)
                }
                None => Buffer::new(16),
            };
            self.quad = Some(QuadParts {
                block,
                entry: 0,
                scratch: 0,
                args,
                specialized: None,
            });
        }
        &mut self.quad.as_mut().expect("made above").block
    }

    pub(crate) fn quad_block(&self) -> Option<&Buffer> {
        self.quad.as_ref().map(|q| &q.block)
    }

    /// Where `output`'s lanes are in the single-point block, if it is a handle of this shader.
    pub(crate) fn output_place(&self, output: FloatOutput) -> Option<(usize, usize)> {
        if output.shader != self.shader || output.unit != Arc::as_ptr(&self.unit.inner) as usize {
            return None;
        }
        Some((output.offset, output.lanes))
    }

    /// A copy of this instance to read one lane's variables through (`get_lane`).
    pub(crate) fn clone_for_lane(&self) -> Instance {
        let mut c = self.clone();
        c.quad = None;
        c
    }

    /// Runs `main`'s quad kernel on `state` with the quad block.
    pub(crate) fn run_quad(
        &mut self,
        main: FunctionId,
        state: &crate::quad::QuadState,
    ) -> Result<(), CallError> {
        self.quad_block_mut();
        if self.quad.as_ref().is_some_and(|q| q.entry == 0) {
            // A specialised instance's quad kernel is specialised too (compiled at the first quad call).
            let (entry, scratch, code) = if self.specialized.is_some() {
                let (code, entry, scratch) =
                    self.compile_specialized(None, crate::engine::Kernel::Quad)?;
                let code = Arc::new(SpecializedMain {
                    entry,
                    scratch,
                    code: Mutex::new(Some(code)),
                });
                (entry, scratch, Some(code))
            } else {
                (
                    self.unit.quad_entry(main)?,
                    self.unit.quad_scratch_need(main),
                    None,
                )
            };
            let parts = self.quad.as_mut().expect("made by quad_block_mut");
            parts.entry = entry;
            parts.scratch = scratch;
            parts.specialized = code;
        }
        let parts = self.quad.as_mut().expect("made by quad_block_mut");
        self.unit.run_entry_at(
            parts.entry,
            &mut parts.args,
            Some(&mut parts.block),
            state.blocks(),
            &self.table.0,
            &mut self.arrays,
            parts.scratch,
        )
    }

    /// [`Instance::run_quad`] on each quad of `quads` in turn, the context built once; `after(i, block)`
    /// sees the quad block after quad `i`. For instances without per-point defaults (which
    /// `shade_quad` refreshes before each quad).
    pub(crate) fn run_quads(
        &mut self,
        main: FunctionId,
        quads: &[crate::quad::QuadState],
        after: impl FnMut(usize, &Buffer),
    ) -> Result<(), CallError> {
        let Some(first) = quads.first() else {
            return Ok(());
        };
        // The first quad call compiles the kernel and makes the quad block; the others reuse both.
        self.run_quad(main, first)?;
        let mut after = after;
        if let Some(block) = self.quad_block() {
            after(0, block);
        }
        let parts = self.quad.as_mut().expect("made by run_quad");
        self.unit.run_entry_each(
            parts.entry,
            &mut parts.args,
            &mut parts.block,
            quads[1..].iter().map(|q| q.blocks()),
            &self.table.0,
            &mut self.arrays,
            parts.scratch,
            |i, block| after(i + 1, block),
        )
    }

    /// The current value of a shader variable (output, input or member) by name.
    pub fn get(&self, name: &str) -> Option<Value> {
        let m = &self.unit.inner.module;
        let s = &m.shaders[self.shader.index()];
        let i = s.vars.iter().position(|v| v.name == name)?;
        if let metasl_ir::Type::Array(elem, None) = &s.vars[i].ty {
            let at = self.unit.inner.instance_layouts[self.shader.index()].offsets[i] as usize;
            // A per-point default's elements (its instantiation value until a call runs it).
            let refreshed = self.refresh.iter().find_map(|r| match r {
                RefreshStep::Default {
                    args,
                    ret,
                    dst,
                    array: Some(count),
                    ..
                } if *dst == at => Some((args, *ret, *count)),
                _ => None,
            });
            if let Some((args, ret, count)) = refreshed {
                let ty = metasl_ir::Type::array((**elem).clone(), Some(count));
                return Some(read_value(m, args.bytes(), ret, &ty));
            }
            let data = self.input_arrays.iter().find(|a| a.var == i)?;
            return Some(data.value(m, elem));
        }
        let layout = &self.unit.inner.instance_layouts[self.shader.index()];
        Some(read_value(
            m,
            self.block.bytes(),
            layout.offsets[i] as usize,
            &s.vars[i].ty,
        ))
    }

    /// Reads a `float` or vector/color output into `out` without building a `Value` (the per-point fast
    /// path); returns false when the name is unknown or the output has no float lanes.
    pub fn read_floats(&self, name: &str, out: &mut [f32]) -> bool {
        let m = &self.unit.inner.module;
        let s = &m.shaders[self.shader.index()];
        let Some(i) = s.vars.iter().position(|v| v.name == name) else {
            return false;
        };
        if s.vars[i].ty.scalar() != Some(metasl_ir::Scalar::Float) {
            return false;
        }
        let off = self.unit.inner.instance_layouts[self.shader.index()].offsets[i] as usize;
        let bytes = self.block.bytes();
        for (k, o) in out.iter_mut().enumerate() {
            let at = off + 4 * k;
            if let Some(b) = bytes.get(at..at + 4) {
                *o = f32::from_le_bytes([b[0], b[1], b[2], b[3]]);
            }
        }
        true
    }

    /// A handle to the float lanes of output (or other shader variable) `name`, for
    /// [`Instance::read_output`]: the name is looked up once instead of on every point. `None` when the
    /// name is unknown or the variable has no float lanes.
    pub fn float_output(&self, name: &str) -> Option<FloatOutput> {
        let s = &self.unit.inner.module.shaders[self.shader.index()];
        let i = s.vars.iter().position(|v| v.name == name)?;
        let ty = &s.vars[i].ty;
        if ty.scalar() != Some(metasl_ir::Scalar::Float) {
            return None;
        }
        Some(FloatOutput {
            unit: Arc::as_ptr(&self.unit.inner) as usize,
            shader: self.shader,
            offset: self.unit.inner.instance_layouts[self.shader.index()].offsets[i] as usize,
            lanes: ty.component_count().unwrap_or(1) as usize,
        })
    }

    /// Copies the lanes of `output` (from [`Instance::float_output`] on an instance of the same
    /// shader) into the start of `out`; returns how many were copied (0 for a handle of another
    /// shader).
    #[inline]
    pub fn read_output(&self, output: FloatOutput, out: &mut [f32]) -> usize {
        if output.shader != self.shader || output.unit != Arc::as_ptr(&self.unit.inner) as usize {
            return 0;
        }
        let n = output.lanes.min(out.len());
        let bytes = self.block.bytes();
        let Some(src) = bytes.get(output.offset..output.offset + 4 * n) else {
            return 0;
        };
        let src: &[f32] = bytemuck::cast_slice(src);
        // Fixed lengths for the common shapes: inline moves instead of a `memmove` call per output.
        match n {
            1 => out[0] = src[0],
            2 => out[..2].copy_from_slice(&src[..2]),
            3 => out[..3].copy_from_slice(&src[..3]),
            4 => out[..4].copy_from_slice(&src[..4]),
            _ => out[..n].copy_from_slice(src),
        }
        n
    }

    /// The textures bound to this instance (loaded from defaults or given at instantiation).
    pub fn textures(&self) -> &TextureStore {
        &self.store
    }

    /// The unit's [`InterruptHandle`] ([`Unit::interrupt_handle`]): interrupting stops this instance's
    /// calls and those of every other instance and clone of the unit. `None` unless the engine was
    /// configured `interruptible`.
    pub fn interrupt_handle(&self) -> Option<crate::InterruptHandle> {
        self.unit.interrupt_handle()
    }

    /// The unit this instance belongs to.
    pub fn unit(&self) -> &Unit {
        &self.unit
    }
}
