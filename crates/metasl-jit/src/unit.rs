//! [`Unit`]: a compiled program. Entries are compiled eagerly or on first call; global functions are
//! called by name, by id, or through a [`FunctionHandle`] looked up once, with marshalled arguments.

use crate::engine::{Engine, EngineConfig, Kernel};
use crate::error::{CallError, status_error};
use crate::interrupt::InterruptHandle;
use crate::marshal::{self, Buffer, read_value, write_value};
use crate::state_block::StateBlock;
use cranelift_jit::JITModule;
use metasl_codegen::layout::BlockLayout;
use metasl_codegen::lower::{CallContext, STATUS_OK};
use metasl_ir::{FunctionId, FunctionKind, Module, ParamMode, Type};
use metasl_runtime::{MslRuntimeTable, TextureStore};
use metasl_value::Value;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

pub(crate) struct UnitInner {
    pub(crate) module: Module,
    /// Argument-block layout of each function, and instance-block layout of each shader (computed once).
    pub(crate) arg_layouts: Vec<BlockLayout>,
    pub(crate) instance_layouts: Vec<BlockLayout>,
    /// How each shader's instances are bound (computed once, as the interpreter does).
    pub(crate) plan: metasl_value::plan::Plan,
    /// Entry address of each IR function, 0 until compiled (integers, so the unit is `Send + Sync`).
    pub(crate) entries: Vec<AtomicUsize>,
    /// The code memory of every module compiled for this unit (the first eagerly, more as global
    /// functions are first called), freed on drop. The lock also serialises those lazy compiles.
    pub(crate) code: Mutex<Vec<JITModule>>,
    /// Per IR function: the scratch memory a call of its entry needs (`CallContext::scratch_size`; 0
    /// for most), stored before its entry address is published.
    pub(crate) scratch_needs: Vec<AtomicUsize>,
    /// Per function: its quad kernel's address (0: not compiled yet) and the scratch memory a call of
    /// it needs, compiled on first use like `entries`.
    pub(crate) quad_entries: Vec<AtomicUsize>,
    pub(crate) quad_scratch: Vec<AtomicUsize>,
    /// Scratch buffers for calls by function ([`Unit::run`]): a call takes one (or makes one, when every
    /// buffer is in use by a call on another thread) and puts it back, so calls allocate only until
    /// there is one per thread calling at once, each as large as the largest need seen.
    pub(crate) scratch_pool: Mutex<Vec<Scratch>>,
    /// The engine that compiled the unit (target and configuration, for lazy compiles).
    pub(crate) engine: Engine,
    /// A number no other unit of this process has ([`next_serial`]), which handles carry.
    pub(crate) serial: u64,
    /// The flag the code reads at its check points, when compiled `interruptible`.
    pub(crate) interrupt: Option<InterruptHandle>,
}

/// Heap memory for what compiled code keeps off the machine stack (`CallContext::scratch`: arrays of
/// `metasl_ir::limits::SCRATCH_THRESHOLD_BYTES` or more), kept between calls: it grows to the largest
/// need it is asked for and stays, so the steady state allocates nothing.
#[derive(Default)]
pub(crate) struct Scratch(Vec<ScratchChunk>);

impl Clone for Scratch {
    /// An empty buffer: the contents mean nothing between calls, and a clone (of an instance) calls on
    /// its own.
    fn clone(&self) -> Self {
        Scratch::default()
    }
}

/// The unit [`Scratch`] is allocated in: 16 bytes aligned to 16, the alignment compiled code gives the
/// offsets it uses.
#[derive(Clone, Copy)]
#[repr(C, align(16))]
pub(crate) struct ScratchChunk([u8; 16]);

impl Scratch {
    /// At least `bytes` bytes of memory: its address (16-byte aligned) and size, or null and 0 when none
    /// is needed. Inlined: it is on every call's path, and most entries need none.
    #[inline]
    pub(crate) fn reserve(&mut self, bytes: usize) -> (*mut u8, u64) {
        if bytes == 0 {
            return (std::ptr::null_mut(), 0);
        }
        self.reserve_some(bytes)
    }

    /// [`Scratch::reserve`] of a non-zero size, out of line.
    #[inline(never)]
    fn reserve_some(&mut self, bytes: usize) -> (*mut u8, u64) {
        let chunks = bytes.div_ceil(16);
        if self.0.len() < chunks {
            self.0.resize(chunks, ScratchChunk([0; 16]));
        }
        (self.0.as_mut_ptr().cast(), (self.0.len() * 16) as u64)
    }
}

/// A new unit serial number (a counter, so a unit allocated where a dropped one was is still told apart).
pub(crate) fn next_serial() -> u64 {
    static NEXT: AtomicU64 = AtomicU64::new(1);
    NEXT.fetch_add(1, Ordering::Relaxed)
}

impl Drop for UnitInner {
    fn drop(&mut self) {
        let modules = match self.code.get_mut() {
            Ok(m) => std::mem::take(m),
            Err(poisoned) => std::mem::take(poisoned.into_inner()),
        };
        for module in modules {
            // SAFETY: this is the last owner of the unit: every `Unit` and `Instance` holds an `Arc` to it,
            // so no entry address can be called any more.
            unsafe { module.free_memory() };
        }
    }
}

/// A compiled program: callable code plus its reflection.
#[derive(Clone)]
pub struct Unit {
    pub(crate) inner: Arc<UnitInner>,
    /// The units each call starts with ([`Unit::with_budget`]); unused without budget checks.
    pub(crate) budget: u64,
}

/// A global function of a unit, looked up once by name and parameter types ([`Unit::function`]) and then
/// called with [`Unit::call_handle`] without a name lookup or overload resolution.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FunctionHandle {
    /// The serial number of the unit, so a handle of another unit is refused.
    unit: u64,
    func: FunctionId,
}

impl Unit {
    /// This unit's serial number (shared by its clones).
    #[inline]
    pub(crate) fn serial(&self) -> u64 {
        self.inner.serial
    }

    /// The IR the unit was compiled from.
    pub fn module(&self) -> &Module {
        &self.inner.module
    }

    /// The configuration of the engine that compiled this unit.
    pub fn engine_config(&self) -> &EngineConfig {
        &self.inner.engine.config
    }

    /// The units of work each call of this handle starts with ([`EngineConfig::budget`], or what
    /// [`Unit::with_budget`] set); `None` when the unit was compiled without budget checks.
    pub fn budget(&self) -> Option<u64> {
        self.inner.engine.config.budget.map(|_| self.budget)
    }

    /// A handle to the same code whose calls (and those of instances made from it) start with `units`
    /// units of work instead of [`EngineConfig::budget`]: the budget is read per call, so changing it
    /// compiles nothing. `None` when the unit was compiled without budget checks (`budget: None`), where
    /// a budget could not be enforced.
    pub fn with_budget(&self, units: u64) -> Option<Unit> {
        self.inner.engine.config.budget.map(|_| Unit {
            inner: self.inner.clone(),
            budget: units,
        })
    }

    /// The handle that interrupts this unit's calls from any thread ([`InterruptHandle`]; every clone
    /// of the unit shares it); `None` unless the engine was configured
    /// [`interruptible`](EngineConfig::interruptible).
    pub fn interrupt_handle(&self) -> Option<InterruptHandle> {
        self.inner.interrupt.clone()
    }

    /// The entry address of `func`, compiling it now if it was not compiled eagerly and not called before.
    #[inline]
    pub(crate) fn entry(&self, func: FunctionId) -> Result<usize, CallError> {
        let addr = self.inner.entries[func.index()].load(Ordering::Acquire);
        if addr != 0 {
            return Ok(addr);
        }
        self.compile_entry(func, Kernel::Point)
    }

    /// The address of `func`'s quad kernel, compiled on first use.
    pub(crate) fn quad_entry(&self, func: FunctionId) -> Result<usize, CallError> {
        let addr = self.inner.quad_entries[func.index()].load(Ordering::Acquire);
        if addr != 0 {
            return Ok(addr);
        }
        self.compile_entry(func, Kernel::Quad)
    }

    /// The scratch memory a call of `func`'s quad kernel needs (0 when it is not compiled yet).
    pub(crate) fn quad_scratch_need(&self, func: FunctionId) -> usize {
        self.inner.quad_scratch[func.index()].load(Ordering::Relaxed)
    }

    /// [`Unit::entry`] (or [`Unit::quad_entry`]) for a function not compiled yet.
    #[cold]
    #[inline(never)]
    fn compile_entry(&self, func: FunctionId, kernel: Kernel) -> Result<usize, CallError> {
        let inner = &self.inner;
        let (entries, scratch_needs) = match kernel {
            Kernel::Point => (&inner.entries, &inner.scratch_needs),
            Kernel::Quad => (&inner.quad_entries, &inner.quad_scratch),
        };
        let f = inner.module.function(func);
        if f.kind == FunctionKind::Init {
            return Err(CallError::NotFound {
                what: "compiled entry (constant initialisers are inlined)",
                name: f.name.clone(),
            });
        }
        let mut code = inner
            .code
            .lock()
            .map_err(|_| CallError::LazyCompilePanicked)?;
        // Another thread may have compiled it while this one waited for the lock.
        let addr = entries[func.index()].load(Ordering::Acquire);
        if addr != 0 {
            return Ok(addr);
        }
        let (module, compiled) = crate::engine::build_kernels(
            &inner.engine.target,
            &inner.engine.config,
            &inner.module,
            &[func],
            None,
            None,
            kernel,
        )?;
        code.push(module);
        for (f, a, scratch) in compiled {
            scratch_needs[f.index()].store(scratch, Ordering::Relaxed);
            entries[f.index()].store(a, Ordering::Release);
        }
        Ok(entries[func.index()].load(Ordering::Acquire))
    }

    /// The optimised Cranelift IR and the machine code of the entry of the global function or method
    /// named `name` (`Shader::method` for a method), as this unit's engine compiles it; for reading what
    /// the compiler made of a shader (`metaslc emit-asm`). The listing is compiled afresh and discarded.
    pub fn disassemble(&self, name: &str) -> Result<String, CallError> {
        self.disassemble_kernel(name, crate::engine::Kernel::Point)
    }

    /// The listing of `name` (as [`Unit::disassemble`]) as a single-point entry or a quad kernel.
    pub(crate) fn disassemble_kernel(
        &self,
        name: &str,
        kernel: crate::engine::Kernel,
    ) -> Result<String, CallError> {
        let m = &self.inner.module;
        let func = match name.split_once("::") {
            Some((shader, method)) => m.shaders.iter().find(|s| s.name == shader).and_then(|s| {
                s.methods
                    .iter()
                    .copied()
                    .find(|id| m.function(*id).name == method)
            }),
            None => m
                .functions
                .iter()
                .position(|f| f.kind == FunctionKind::Global && f.name == name)
                .map(|i| FunctionId(i as u32)),
        };
        let Some(func) = func else {
            return Err(CallError::NotFound {
                what: "function or method",
                name: name.into(),
            });
        };
        let mut listing = String::new();
        let (code, _) = crate::engine::build_kernels(
            &self.inner.engine.target,
            &self.inner.engine.config,
            m,
            &[func],
            None,
            Some(&mut listing),
            kernel,
        )?;
        // SAFETY: no pointer into `code` was handed out: its entry addresses were dropped above.
        unsafe { code.free_memory() };
        Ok(listing)
    }

    /// Compiles every global function and method now instead of on its first call (to see
    /// code-generation errors early, or to keep compile time off the first call).
    pub fn compile_all(&self) -> Result<(), CallError> {
        for (i, f) in self.inner.module.functions.iter().enumerate() {
            if f.kind != FunctionKind::Init {
                self.entry(FunctionId(i as u32))?;
            }
        }
        Ok(())
    }

    /// Runs the entry of `func` with the given blocks.
    #[inline]
    pub(crate) fn run(
        &self,
        func: FunctionId,
        args: &mut Buffer,
        instance: Option<&mut Buffer>,
        state: &StateBlock,
        table: &MslRuntimeTable,
    ) -> Result<(), CallError> {
        let entry = self.entry(func)?;
        let need = self.scratch_need(func);
        if need == 0 {
            return self.run_entry(
                entry,
                args,
                instance,
                state,
                table,
                &mut Scratch::default(),
                0,
            );
        }
        // A buffer from the pool for this call, back when it is done (also when it failed).
        let pooled = self
            .inner
            .scratch_pool
            .lock()
            .ok()
            .and_then(|mut p| p.pop());
        let mut scratch = pooled.unwrap_or_default();
        let result = self.run_entry(entry, args, instance, state, table, &mut scratch, need);
        if let Ok(mut pool) = self.inner.scratch_pool.lock() {
            pool.push(scratch);
        }
        result
    }

    /// The scratch memory a call of `func`'s compiled entry needs (0 when it is not compiled yet).
    #[inline]
    pub(crate) fn scratch_need(&self, func: FunctionId) -> usize {
        // Stored before the entry address was published (release), which the caller read (acquire).
        self.inner.scratch_needs[func.index()].load(Ordering::Relaxed)
    }

    /// Runs compiled entry `entry` (an address from this unit's engine) with the given blocks, and
    /// `scratch_need` bytes of `scratch` as its scratch memory (what its compilation reported).
    #[inline]
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn run_entry(
        &self,
        entry: usize,
        args: &mut Buffer,
        instance: Option<&mut Buffer>,
        state: &StateBlock,
        table: &MslRuntimeTable,
        scratch: &mut Scratch,
        scratch_need: usize,
    ) -> Result<(), CallError> {
        let blocks = StateBlocks {
            values: state.values.0.as_ptr().cast(),
            dx: state.dx.0.as_ptr().cast(),
            dy: state.dy.0.as_ptr().cast(),
        };
        self.run_entry_at(entry, args, instance, blocks, table, scratch, scratch_need)
    }

    /// [`Unit::run_entry`] with the state blocks given by address: a [`StateBlock`]'s, or a quad
    /// kernel's quad-layout blocks (`crate::quad::QuadState`), which are four times as large.
    #[allow(clippy::too_many_arguments)]
    #[inline]
    pub(crate) fn run_entry_at(
        &self,
        entry: usize,
        args: &mut Buffer,
        instance: Option<&mut Buffer>,
        state: StateBlocks,
        table: &MslRuntimeTable,
        scratch: &mut Scratch,
        scratch_need: usize,
    ) -> Result<(), CallError> {
        let scratch = scratch.reserve(scratch_need);
        let instance_ptr = instance.map_or(std::ptr::null_mut(), |b| b.ptr());
        let mut ctx = self.context(table, state, instance_ptr, args.ptr(), scratch);
        // SAFETY: `entry` is the finalized address of an entry with signature `extern "C" fn(*mut
        // CallContext) -> u32` (declared with `entry_signature`, the host's default calling convention);
        // its code is alive while `self.inner` is (or, for a specialised `main`, while the calling
        // instance). The context points to blocks of the sizes the layout of this module computes
        // (argument block via `arg_layout`, instance block via `instance_layout`, state blocks via
        // `BlockLayout::state`; for a quad kernel, callers give blocks of four times those sizes, in
        // the quad layout, `crate::quad`) and scratch memory of the size the compilation of `entry` reported
        // (`scratch_need`, checked by the code again), borrowed for the call only, which is all
        // compiled code accesses besides its own stack, the runtime
        // table (a valid `MslRuntimeTable` whose host context outlives the call) and, when compiled
        // interruptible, the interrupt flag, which `self.inner` keeps alive (null otherwise, and then
        // never read).
        let status = unsafe {
            let f: extern "C" fn(*mut CallContext) -> u32 = std::mem::transmute(entry);
            f(&mut ctx)
        };
        if status == STATUS_OK {
            Ok(())
        } else {
            Err(status_error(status, self.budget))
        }
    }

    /// The context of one call: every call starts with the unit's budget.
    fn context(
        &self,
        table: &MslRuntimeTable,
        state: StateBlocks,
        instance: *mut u8,
        args: *mut u8,
        (scratch, scratch_size): (*mut u8, u64),
    ) -> CallContext {
        CallContext {
            runtime: table,
            state: state.values,
            state_dx: state.dx,
            state_dy: state.dy,
            instance,
            args,
            scratch,
            scratch_size,
            budget: self.budget,
            interrupt: self
                .inner
                .interrupt
                .as_ref()
                .map_or(std::ptr::null(), InterruptHandle::flag_ptr),
        }
    }

    /// [`Unit::run_entry_at`] once per state of `states`, with the context built once (each call starts
    /// with the unit's budget, as separate calls do); `after(i, instance)` runs after call `i` with the
    /// instance block it wrote. Stops at the first error.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn run_entry_each(
        &self,
        entry: usize,
        args: &mut Buffer,
        instance: &mut Buffer,
        states: impl Iterator<Item = StateBlocks>,
        table: &MslRuntimeTable,
        scratch: &mut Scratch,
        scratch_need: usize,
        mut after: impl FnMut(usize, &Buffer),
    ) -> Result<(), CallError> {
        let scratch = scratch.reserve(scratch_need);
        // SAFETY: as in `run_entry_at`: `entry` is a finalized entry of this unit with the entry
        // signature, alive while `self.inner` is; each call's context points to the argument and
        // instance blocks (their pointers taken again before every call, after `after` has read the
        // instance block), that call's state blocks, of the sizes the caller's kernel expects, and the
        // scratch memory, all borrowed for the whole loop and touched by nothing else during a call.
        let f: extern "C" fn(*mut CallContext) -> u32 = unsafe { std::mem::transmute(entry) };
        for (i, state) in states.enumerate() {
            let mut ctx = self.context(table, state, instance.ptr(), args.ptr(), scratch);
            let status = f(&mut ctx);
            if status != STATUS_OK {
                return Err(status_error(status, self.budget));
            }
            after(i, instance);
        }
        Ok(())
    }

    pub(crate) fn arg_block(
        &self,
        func: FunctionId,
        args: &[Value],
    ) -> Result<(Buffer, Vec<Buffer>), CallError> {
        let m = &self.inner.module;
        let f = m.function(func);
        if args.len() != f.params.len() {
            return Err(CallError::BadArguments {
                name: f.name.clone(),
                why: format!(
                    "{} arguments given, {} expected",
                    args.len(),
                    f.params.len()
                ),
            });
        }
        let layout = &self.inner.arg_layouts[func.index()];
        let mut block = Buffer::new(layout.size);
        let mut arrays = Vec::new();
        for (i, (p, a)) in f.params.iter().zip(args).enumerate() {
            let ok = match (&p.ty, a) {
                (Type::Array(elem, None), Value::Array(items)) => {
                    items.iter().all(|x| x.has_type(elem, m))
                }
                (t, v) if p.mode == ParamMode::Out => {
                    v.has_type(t, m) || matches!(v, Value::Struct(x) if x.is_empty())
                }
                (t, v) => v.has_type(t, m),
            };
            if !ok {
                return Err(CallError::BadArguments {
                    name: f.name.clone(),
                    why: format!(
                        "argument {} (`{}`) must be a `{}`",
                        i + 1,
                        p.name,
                        m.type_name(&p.ty)
                    ),
                });
            }
            let off = layout.offsets[i] as usize;
            if let (Type::Array(elem, None), Value::Array(items)) = (&p.ty, a) {
                let arr_ty = Type::array((**elem).clone(), Some(items.len().max(1) as u32));
                let mut data = Buffer::new(marshal::byte_size(m, &arr_ty) as u32);
                write_value(m, data.bytes_mut(), 0, &arr_ty, a);
                let ptr = data.ptr() as usize as u64;
                block.bytes_mut()[off..off + 8].copy_from_slice(&ptr.to_le_bytes());
                block.bytes_mut()[off + 8..off + 12]
                    .copy_from_slice(&(items.len() as u32).to_le_bytes());
                arrays.push(data);
            } else {
                write_value(m, block.bytes_mut(), off, &p.ty, a);
            }
        }
        Ok((block, arrays))
    }

    pub(crate) fn find_global(&self, name: &str, args: &[Value]) -> Result<FunctionId, CallError> {
        let m = &self.inner.module;
        let candidates: Vec<usize> = m
            .functions
            .iter()
            .enumerate()
            .filter(|(_, f)| f.kind == FunctionKind::Global && f.name == name)
            .map(|(i, _)| i)
            .collect();
        if candidates.is_empty() {
            return Err(CallError::NotFound {
                what: "function",
                name: name.to_string(),
            });
        }
        // With overloads, the one whose parameter types the arguments have.
        let fits = candidates.iter().copied().find(|&i| {
            let f = &m.functions[i];
            f.params.len() == args.len()
                && f.params
                    .iter()
                    .zip(args)
                    .all(|(p, a)| p.mode == ParamMode::Out || a.has_type(&p.ty, m))
        });
        Ok(FunctionId(fits.unwrap_or(candidates[0]) as u32))
    }

    /// Calls a global function: returns its result and the final values of its `out`/`inout` parameters.
    pub fn call(&self, name: &str, args: &[Value]) -> Result<(Value, Vec<Value>), CallError> {
        let func = self.find_global(name, args)?;
        self.call_id(func, args, &StateBlock::new())
    }

    /// A handle to the global function `name` whose parameters have exactly the types `params` (in
    /// declaration order, `out` and `inout` parameters included), for [`Unit::call_handle`].
    pub fn function(&self, name: &str, params: &[Type]) -> Result<FunctionHandle, CallError> {
        let m = &self.inner.module;
        let mut named = m
            .functions
            .iter()
            .enumerate()
            .filter(|(_, f)| f.kind == FunctionKind::Global && f.name == name)
            .peekable();
        if named.peek().is_none() {
            return Err(CallError::NotFound {
                what: "function",
                name: name.to_string(),
            });
        }
        let found = named.find(|(_, f)| {
            f.params.len() == params.len() && f.params.iter().zip(params).all(|(p, t)| p.ty == *t)
        });
        match found {
            Some((i, _)) => Ok(FunctionHandle {
                unit: self.serial(),
                func: FunctionId(i as u32),
            }),
            None => Err(CallError::BadArguments {
                name: name.to_string(),
                why: format!(
                    "no overload has the parameter types ({})",
                    params
                        .iter()
                        .map(|t| m.type_name(t))
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            }),
        }
    }

    /// [`Unit::call`] through a handle from [`Unit::function`] of this unit (or a clone): no name lookup
    /// and no overload resolution; the arguments are checked against the parameters as by name. A
    /// handle of another unit is a [`CallError::ForeignHandle`].
    pub fn call_handle(
        &self,
        function: &FunctionHandle,
        args: &[Value],
    ) -> Result<(Value, Vec<Value>), CallError> {
        if function.unit != self.serial() {
            return Err(CallError::ForeignHandle { what: "function" });
        }
        self.call_id(function.func, args, &StateBlock::new())
    }

    /// Calls any IR function by id (global functions and constant initialisers), with a state.
    pub fn call_id(
        &self,
        func: FunctionId,
        args: &[Value],
        state: &StateBlock,
    ) -> Result<(Value, Vec<Value>), CallError> {
        let m = &self.inner.module;
        let Some(f) = m.functions.get(func.index()) else {
            return Err(CallError::NotFound {
                what: "function id",
                name: func.0.to_string(),
            });
        };
        if let FunctionKind::Method(_) = f.kind {
            return Err(CallError::BadArguments {
                name: f.name.clone(),
                why: "a method needs an instance".into(),
            });
        }
        let (mut block, _arrays) = self.arg_block(func, args)?;
        let store = TextureStore::new();
        let table = MslRuntimeTable::builtin(&store);
        self.run(func, &mut block, None, state, &table)?;
        Ok(read_results(
            m,
            f,
            &self.inner.arg_layouts[func.index()],
            &block,
        ))
    }
}

/// The addresses of the state blocks a call reads (values, d/dx, d/dy).
#[derive(Clone, Copy)]
pub(crate) struct StateBlocks {
    pub(crate) values: *const u8,
    pub(crate) dx: *const u8,
    pub(crate) dy: *const u8,
}

pub(crate) fn read_results(
    m: &Module,
    f: &metasl_ir::Function,
    layout: &BlockLayout,
    block: &Buffer,
) -> (Value, Vec<Value>) {
    let ret = read_value(
        m,
        block.bytes(),
        layout.offsets[f.params.len()] as usize,
        &f.ret,
    );
    let outs = f
        .params
        .iter()
        .enumerate()
        .filter(|(_, p)| p.mode != ParamMode::In)
        .map(|(i, p)| read_value(m, block.bytes(), layout.offsets[i] as usize, &p.ty))
        .collect();
    (ret, outs)
}
