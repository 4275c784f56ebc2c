//! Quad kernels from the host's side: four shading points in lock step (a 2x2 pixel quad: lanes 0 1 /
//! 2 3), and batched shading built on them.
//!
//! A quad kernel (`metasl_codegen::lower::lower_quad_entry`) reads and writes its blocks in the quad
//! layout: the single-point layout with every 4-byte word widened to four, lane `j` of the word at
//! offset `o` at `4 * o + 4 * j` ([`widen`], [`narrow`]). Pointers in a block (unsized arrays' data)
//! are read from lane 0, so the elements of unsized arrays are shared by the four lanes.
//!
//! - [`QuadState`]: the state of four points (and their d/dx, d/dy, which quad kernels do not need:
//!   their derivatives are differences across the quad).
//! - [`Unit::call_quad`]: a global function on four argument lists at once.
//! - [`Instance::shade_quad`]: `main()` on four points; outputs per lane with
//!   [`Instance::read_quad_output`] and [`Instance::get_lane`].
//! - [`StateBatch`] and [`Instance::shade_batch`]: `main()` on N points, four at a time, the last quad's
//!   unused lanes computed and dropped; [`Instance::shade_batch_parallel`] the same across all cores.
//! - [`Instance::shade_image`]: an image shaded across all cores (rayon), in rows of quads, each worker
//!   with its own clone of the instance.
//!
//! Per-point input defaults (`docs/language.md`, "Instances") are evaluated per lane by the
//! single-point code before each quad call, so a quad sees what four single-point calls see.

use crate::error::CallError;
use crate::instance::{FloatOutput, Instance};
use crate::marshal::Buffer;
use crate::state_block::{StateBlock, state_layout};
use crate::unit::{Scratch, StateBlocks, Unit, read_results};
use metasl_ir::{FunctionKind, StateVar, Type};
use metasl_value::Value;
use rayon::prelude::*;

/// Number of lanes of a quad kernel.
pub const QUAD: usize = metasl_codegen::abi::QUAD_LANES;

/// Writes the four single-point blocks `lanes` into `out` (at least four times the longest block) in the
/// quad layout.
pub(crate) fn widen(lanes: [&[u8]; QUAD], out: &mut [u8]) {
    for (j, block) in lanes.iter().enumerate() {
        for (w, word) in block.chunks_exact(4).enumerate() {
            let at = QUAD * 4 * w + 4 * j;
            out[at..at + 4].copy_from_slice(word);
        }
    }
}

/// Lane `j` of the quad-layout block `quad` as a single-point block in `out`.
pub(crate) fn narrow(quad: &[u8], j: usize, out: &mut [u8]) {
    for (w, word) in out.chunks_exact_mut(4).enumerate() {
        let at = QUAD * 4 * w + 4 * j;
        if let Some(src) = quad.get(at..at + 4) {
            word.copy_from_slice(src);
        }
    }
}

/// A buffer for a quad-layout block of a single-point block of `size` bytes.
fn quad_buffer(size: usize) -> Buffer {
    Buffer::new((QUAD * size.next_multiple_of(8)) as u32)
}

fn bad_lane(lane: usize) -> CallError {
    CallError::BadArguments {
        name: "quad".into(),
        why: format!("lane {lane} of a quad (lanes are 0 to 3)"),
    }
}

fn bad_space(space: usize) -> CallError {
    CallError::BadArguments {
        name: "texture_coordinate".into(),
        why: format!(
            "texture space {space} (there are {})",
            metasl_ir::MAX_TEXTURE_SPACES
        ),
    }
}

/// The state of the four points of a quad, in the quad layout.
#[derive(Clone)]
pub struct QuadState {
    values: Buffer,
    dx: Buffer,
    dy: Buffer,
}

impl Default for QuadState {
    fn default() -> Self {
        QuadState::new()
    }
}

impl QuadState {
    /// Four points with the interpreter's default state ([`StateBlock::new`]).
    pub fn new() -> QuadState {
        let d = StateBlock::new();
        QuadState::from_points([&d, &d, &d, &d])
    }

    /// The state of four points, lane `j` from `points[j]`.
    pub fn from_points(points: [&StateBlock; QUAD]) -> QuadState {
        let size = points[0].values.bytes().len();
        let mut q = QuadState {
            values: quad_buffer(size),
            dx: quad_buffer(size),
            dy: quad_buffer(size),
        };
        widen(points.map(|p| p.values.bytes()), q.values.bytes_mut());
        widen(points.map(|p| p.dx.bytes()), q.dx.bytes_mut());
        widen(points.map(|p| p.dy.bytes()), q.dy.bytes_mut());
        q
    }

    /// Sets lane `lane` to the state of `point`.
    pub fn set_point(&mut self, lane: usize, point: &StateBlock) -> Result<(), CallError> {
        if lane >= QUAD {
            return Err(bad_lane(lane));
        }
        for (quad, single) in [
            (&mut self.values, &point.values),
            (&mut self.dx, &point.dx),
            (&mut self.dy, &point.dy),
        ] {
            let q = quad.bytes_mut();
            for (w, word) in single.bytes().chunks_exact(4).enumerate() {
                let at = QUAD * 4 * w + 4 * lane;
                q[at..at + 4].copy_from_slice(word);
            }
        }
        Ok(())
    }

    /// Lane `lane` as a single-point state.
    pub fn point(&self, lane: usize) -> Result<StateBlock, CallError> {
        if lane >= QUAD {
            return Err(bad_lane(lane));
        }
        let mut s = StateBlock::new();
        narrow(self.values.bytes(), lane, s.values.bytes_mut());
        narrow(self.dx.bytes(), lane, s.dx.bytes_mut());
        narrow(self.dy.bytes(), lane, s.dy.bytes_mut());
        Ok(s)
    }

    /// Sets the float lanes of state variable `v` in lane `lane` (a `float`, `float2`, `float3` or
    /// `Color` variable; extra values are ignored, missing ones left as they are).
    #[inline]
    pub fn set_floats(&mut self, lane: usize, v: StateVar, x: &[f32]) -> Result<(), CallError> {
        if lane >= QUAD {
            return Err(bad_lane(lane));
        }
        let Some(&(base, n)) = float_places().get(v.index()).and_then(Option::as_ref) else {
            return Err(CallError::BadArguments {
                name: v.name().into(),
                why: "not a float state variable".into(),
            });
        };
        // As floats: the buffer is 8-byte aligned, and lane `lane` of float `w` is float `4 * w + lane`.
        let q: &mut [f32] = bytemuck::cast_slice_mut(&mut self.values.0);
        let word = base / 4;
        for (k, value) in x.iter().take(n).enumerate() {
            q[QUAD * (word + k) + lane] = *value;
        }
        Ok(())
    }

    /// Sets texture coordinate `space` of lane `lane` (a `float4`; `space` below the number of texture
    /// spaces, [`metasl_ir::MAX_TEXTURE_SPACES`]).
    #[inline]
    pub fn set_texture_coordinate(
        &mut self,
        lane: usize,
        space: usize,
        uv: [f32; 4],
    ) -> Result<(), CallError> {
        if lane >= QUAD {
            return Err(bad_lane(lane));
        }
        if space >= metasl_ir::MAX_TEXTURE_SPACES as usize {
            return Err(bad_space(space));
        }
        let layout = state_layout_cached();
        let word = layout.offsets[StateVar::TextureCoordinate.index()] as usize / 4 + 4 * space;
        let q: &mut [f32] = bytemuck::cast_slice_mut(&mut self.values.0);
        for (k, value) in uv.iter().enumerate() {
            q[QUAD * (word + k) + lane] = *value;
        }
        Ok(())
    }

    pub(crate) fn blocks(&self) -> StateBlocks {
        StateBlocks {
            values: self.values.0.as_ptr().cast(),
            dx: self.dx.0.as_ptr().cast(),
            dy: self.dy.0.as_ptr().cast(),
        }
    }
}

/// Per state variable: where its float lanes start in the single-point state block and how many there
/// are (`None` for variables that are not floats), computed once: hosts set state per point.
#[inline]
fn float_places() -> &'static [Option<(usize, usize)>] {
    static PLACES: std::sync::OnceLock<Vec<Option<(usize, usize)>>> = std::sync::OnceLock::new();
    PLACES.get_or_init(|| {
        let layout = state_layout_cached();
        StateVar::ALL
            .iter()
            .map(|v| {
                let ty = v.ty();
                (ty.scalar() == Some(metasl_ir::Scalar::Float) && !matches!(ty, Type::Array(..)))
                    .then(|| {
                        (
                            layout.offsets[v.index()] as usize,
                            ty.component_count().unwrap_or(1) as usize,
                        )
                    })
            })
            .collect()
    })
}

#[inline]
fn state_layout_cached() -> &'static metasl_codegen::layout::BlockLayout {
    static LAYOUT: std::sync::OnceLock<metasl_codegen::layout::BlockLayout> =
        std::sync::OnceLock::new();
    LAYOUT.get_or_init(state_layout)
}

/// The outputs of quad `q` (`places`: each output's first float in the quad block and its number of
/// floats) from the quad block into `out` at the quad's points (`stride` floats per point; points past
/// the end of `out`, the last quad's unused lanes, are dropped).
fn copy_outputs(
    block: &Buffer,
    places: &[(usize, usize)],
    stride: usize,
    q: usize,
    out: &mut [f32],
) {
    let floats: &[f32] = bytemuck::cast_slice(&block.0);
    let start = (q * QUAD * stride).min(out.len());
    let end = ((q + 1) * QUAD * stride).min(out.len());
    let values = &mut out[start..end];
    let mut at = 0;
    for &(word, lanes) in places {
        // Checked to be in the block when the handle was made; zeros if not.
        let words = floats
            .get(QUAD * word..QUAD * (word + lanes))
            .unwrap_or(&[]);
        let (words, _) = words.as_chunks::<QUAD>();
        // Each float's four lanes in one load (the kernel stored them as one vector), then one store
        // per point.
        for (k, &w) in words.iter().enumerate() {
            for (j, &x) in w.iter().enumerate() {
                if let Some(d) = values.get_mut(j * stride + at + k) {
                    *d = x;
                }
            }
        }
        at += lanes;
    }
}

impl Unit {
    /// Calls the global function `name` on four argument lists at once through its quad kernel (the
    /// overload is chosen by `lanes[0]`; every lane must fit it), with the state of `state`; returns
    /// each lane's result and final `out`/`inout` values, as [`Unit::call`] does for one.
    pub fn call_quad(
        &self,
        name: &str,
        lanes: [&[Value]; QUAD],
        state: &QuadState,
    ) -> Result<[(Value, Vec<Value>); QUAD], CallError> {
        let func = self.find_global(name, lanes[0])?;
        self.call_quad_id(func, lanes, state)
    }

    /// [`Unit::call_quad`] of the global function with id `func`.
    pub fn call_quad_id(
        &self,
        func: metasl_ir::FunctionId,
        lanes: [&[Value]; QUAD],
        state: &QuadState,
    ) -> Result<[(Value, Vec<Value>); QUAD], CallError> {
        let m = &self.inner.module;
        let Some(f) = m.functions.get(func.index()) else {
            return Err(CallError::NotFound {
                what: "function id",
                name: func.0.to_string(),
            });
        };
        if f.kind != FunctionKind::Global {
            return Err(CallError::BadArguments {
                name: f.name.clone(),
                why: "a method needs an instance".into(),
            });
        }
        let mut blocks = Vec::with_capacity(QUAD);
        let mut arrays = Vec::with_capacity(QUAD);
        for args in lanes {
            let (b, a) = self.arg_block(func, args)?;
            blocks.push(b);
            arrays.push(a);
        }
        // Unsized arrays are read through lane 0's pointer: every lane must pass the same elements.
        for (i, p) in f.params.iter().enumerate() {
            if matches!(p.ty, Type::Array(_, None)) && lanes.iter().any(|l| l[i] != lanes[0][i]) {
                return Err(CallError::BadArguments {
                    name: f.name.clone(),
                    why: format!(
                        "argument {} (`{}`), an unsized array, differs between lanes of a quad call",
                        i + 1,
                        p.name
                    ),
                });
            }
        }
        let size = self.inner.arg_layouts[func.index()].size as usize;
        let mut quad = quad_buffer(size);
        widen(
            [
                blocks[0].bytes(),
                blocks[1].bytes(),
                blocks[2].bytes(),
                blocks[3].bytes(),
            ],
            quad.bytes_mut(),
        );
        let entry = self.quad_entry(func)?;
        let store = metasl_runtime::TextureStore::new();
        let table = metasl_runtime::MslRuntimeTable::builtin(&store);
        let mut scratch = Scratch::default();
        let need = self.quad_scratch_need(func);
        self.run_entry_at(
            entry,
            &mut quad,
            None,
            state.blocks(),
            &table,
            &mut scratch,
            need,
        )?;
        drop(arrays);
        let layout = &self.inner.arg_layouts[func.index()];
        let mut out = Vec::with_capacity(QUAD);
        for (j, mut block) in blocks.into_iter().enumerate() {
            narrow(quad.bytes(), j, block.bytes_mut());
            out.push(read_results(m, f, layout, &block));
        }
        let mut it = out.into_iter();
        Ok(std::array::from_fn(|_| it.next().expect("four lanes")))
    }

    /// The listing (optimised CLIF and machine code) of the quad kernel of a global function or a
    /// method (`Shader::method`), as [`Unit::disassemble`] gives the single-point entry.
    pub fn disassemble_quad(&self, name: &str) -> Result<String, CallError> {
        self.disassemble_kernel(name, crate::engine::Kernel::Quad)
    }
}

/// The state of N shading points for [`Instance::shade_batch`], kept as quads (structure of arrays):
/// point `p` is lane `p % 4` of quad `p / 4`. Every point holds the whole state block three times
/// (values, d/dx, d/dy), as a [`StateBlock`] does: for very large point sets, shade batches of a few
/// thousand points in turn rather than one batch of all of them.
#[derive(Clone, Default)]
pub struct StateBatch {
    quads: Vec<QuadState>,
    len: usize,
}

impl StateBatch {
    /// `len` points with the default state.
    pub fn new(len: usize) -> StateBatch {
        StateBatch {
            quads: vec![QuadState::new(); len.div_ceil(QUAD)],
            len,
        }
    }

    /// The number of points.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether the batch has no points.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    #[inline]
    fn check(&self, point: usize) -> Result<(), CallError> {
        if point >= self.len {
            return Err(CallError::BadArguments {
                name: "batch".into(),
                why: format!("point {point} of a batch of {}", self.len),
            });
        }
        Ok(())
    }

    /// Sets point `point` to the state of `state`.
    pub fn set_point(&mut self, point: usize, state: &StateBlock) -> Result<(), CallError> {
        self.check(point)?;
        self.quads[point / QUAD].set_point(point % QUAD, state)
    }

    /// Sets the float lanes of state variable `v` of point `point` ([`QuadState::set_floats`]).
    #[inline]
    pub fn set_floats(&mut self, point: usize, v: StateVar, x: &[f32]) -> Result<(), CallError> {
        self.check(point)?;
        self.quads[point / QUAD].set_floats(point % QUAD, v, x)
    }

    /// Sets texture coordinate `space` of point `point`.
    #[inline]
    pub fn set_texture_coordinate(
        &mut self,
        point: usize,
        space: usize,
        uv: [f32; 4],
    ) -> Result<(), CallError> {
        self.check(point)?;
        self.quads[point / QUAD].set_texture_coordinate(point % QUAD, space, uv)
    }

    /// Sets the float lanes of state variable `v` (a `float`, `float2`, `float3` or `Color` variable) of
    /// every point at once, from a structure-of-arrays source: `values` holds `n` floats per point, point
    /// `i`'s at `n * i..n * (i + 1)`, where `n` is the variable's number of floats (so `values.len()` is
    /// `n * len()`; anything else is an error and changes nothing).
    pub fn set_floats_all(&mut self, v: StateVar, values: &[f32]) -> Result<(), CallError> {
        let Some(&(base, n)) = float_places().get(v.index()).and_then(Option::as_ref) else {
            return Err(CallError::BadArguments {
                name: v.name().into(),
                why: "not a float state variable".into(),
            });
        };
        self.fill(v.name(), base / 4, n, values)
    }

    /// Sets texture coordinate `space` of every point at once: `uv[i]` for point `i` (`uv.len()` must be
    /// `len()`).
    pub fn set_texture_coordinates(
        &mut self,
        space: usize,
        uv: &[[f32; 4]],
    ) -> Result<(), CallError> {
        if space >= metasl_ir::MAX_TEXTURE_SPACES as usize {
            return Err(bad_space(space));
        }
        let layout = state_layout_cached();
        let word = layout.offsets[StateVar::TextureCoordinate.index()] as usize / 4 + 4 * space;
        self.fill("texture_coordinate", word, 4, uv.as_flattened())
    }

    /// Writes `n` floats per point from `values` to the `n` words from `word` of every point's state.
    fn fill(&mut self, name: &str, word: usize, n: usize, values: &[f32]) -> Result<(), CallError> {
        if Some(values.len()) != self.len.checked_mul(n) {
            return Err(CallError::BadArguments {
                name: name.into(),
                why: format!(
                    "{} values for {} points of {n} values each",
                    values.len(),
                    self.len
                ),
            });
        }
        // One copy loop per width, so the transposition compiles to fixed strides.
        match n {
            1 => self.fill_n::<1>(word, values),
            2 => self.fill_n::<2>(word, values),
            3 => self.fill_n::<3>(word, values),
            _ => self.fill_n::<4>(word, values),
        }
        Ok(())
    }

    fn fill_n<const N: usize>(&mut self, word: usize, values: &[f32]) {
        let (points, _) = values.as_chunks::<N>();
        for (quad, points) in self.quads.iter_mut().zip(points.chunks(QUAD)) {
            // As floats: lane `j` of float `w` is float `4 * w + j` (the buffer is 8-byte aligned).
            let q: &mut [f32] = bytemuck::cast_slice_mut(&mut quad.values.0);
            let Some(words) = q.get_mut(QUAD * word..QUAD * (word + N)) else {
                return;
            };
            let (words, _) = words.as_chunks_mut::<QUAD>();
            for (j, point) in points.iter().enumerate() {
                for k in 0..N {
                    words[k][j] = point[k];
                }
            }
        }
    }

    /// The quads (the last one's lanes past [`StateBatch::len`] are unused).
    pub fn quads(&self) -> &[QuadState] {
        &self.quads
    }
}

impl Instance {
    /// The values per point of `outputs` (handles of this shader), after checking that `out` holds
    /// `points` times that many (`None`: more points than memory has).
    fn check_outputs(
        &self,
        what: &str,
        points: Option<usize>,
        outputs: &[FloatOutput],
        out: &[f32],
    ) -> Result<usize, CallError> {
        for o in outputs {
            if self.output_place(*o).is_none() {
                return Err(CallError::ForeignHandle { what: "output" });
            }
        }
        let stride: usize = outputs.iter().map(|o| o.lanes()).sum();
        if points.and_then(|p| p.checked_mul(stride)) != Some(out.len()) {
            return Err(CallError::BadArguments {
                name: what.into(),
                why: format!(
                    "{} output values given for {} points of {stride} values each",
                    out.len(),
                    points.map_or_else(|| "too many".to_string(), |p| p.to_string()),
                ),
            });
        }
        Ok(stride)
    }

    /// Calls `main()` on the four points of `state` through its quad kernel. The instance's variables
    /// are then four sets (one per lane, read with [`Instance::read_quad_output`] and
    /// [`Instance::get_lane`]), kept from one quad call to the next as a single-point instance keeps
    /// its variables between calls; they start as the instance's at the first quad call.
    pub fn shade_quad(&mut self, state: &QuadState) -> Result<(), CallError> {
        let main = self.main_function()?;
        if !self.has_refresh() {
            return self.run_quad(main, state);
        }
        // Per-point defaults: each lane's as the single-point code computes them, then the quad.
        let size = self.block_bytes().len();
        let mut lanes: Vec<Buffer> = Vec::with_capacity(QUAD);
        for j in 0..QUAD {
            let point = state.point(j)?;
            self.refresh_for(&point)?;
            let mut b = Buffer::new(size as u32);
            b.bytes_mut().copy_from_slice(self.block_bytes());
            lanes.push(b);
        }
        let quad = self.quad_block_mut();
        let mut current = vec![0u8; size];
        for (j, lane) in lanes.iter().enumerate() {
            narrow(quad.bytes(), j, &mut current);
            // Only the refreshed inputs change: the lane keeps its other variables.
            let refreshed = lane.bytes();
            for (w, word) in refreshed.chunks_exact(4).enumerate() {
                let at = QUAD * 4 * w + 4 * j;
                if current[4 * w..4 * w + 4] != *word {
                    quad.bytes_mut()[at..at + 4].copy_from_slice(word);
                }
            }
        }
        self.run_quad(main, state)
    }

    /// The lanes of `output` in lane `lane` of the last quad call, into the start of `out`; returns how
    /// many were copied (0 for a handle of another shader or a lane past 3).
    #[inline]
    pub fn read_quad_output(&self, output: FloatOutput, lane: usize, out: &mut [f32]) -> usize {
        let Some((offset, lanes)) = self.output_place(output) else {
            return 0;
        };
        if lane >= QUAD {
            return 0;
        }
        let n = lanes.min(out.len());
        let Some(quad) = self.quad_block() else {
            return 0;
        };
        let floats: &[f32] = bytemuck::cast_slice(&quad.0);
        let word = offset / 4;
        for (k, o) in out.iter_mut().take(n).enumerate() {
            match floats.get(QUAD * (word + k) + lane) {
                Some(v) => *o = *v,
                None => return k,
            }
        }
        n
    }

    /// The value of shader variable `name` in lane `lane` after the last quad call.
    pub fn get_lane(&self, name: &str, lane: usize) -> Option<Value> {
        if lane >= QUAD {
            return None;
        }
        let quad = self.quad_block()?;
        let mut single = self.clone_for_lane();
        narrow(quad.bytes(), lane, single.block_bytes_mut());
        single.get(name)
    }

    /// Shades the points of `batch` (four at a time) and writes, per point, the float lanes of each of
    /// `outputs` in order into `out` (`batch.len()` times the outputs' lanes, or a
    /// [`CallError::BadArguments`]).
    pub fn shade_batch(
        &mut self,
        batch: &StateBatch,
        outputs: &[FloatOutput],
        out: &mut [f32],
    ) -> Result<(), CallError> {
        let stride = self.check_outputs("shade_batch", Some(batch.len()), outputs, out)?;
        let places = self.output_places(outputs);
        self.shade_quads(batch.quads(), &places, stride, out)
    }

    /// Where each of `outputs` (handles of this shader) starts in the quad block, in floats, and its
    /// number of floats.
    fn output_places(&self, outputs: &[FloatOutput]) -> Vec<(usize, usize)> {
        outputs
            .iter()
            .filter_map(|o| self.output_place(*o))
            .map(|(offset, lanes)| (offset / 4, lanes))
            .collect()
    }

    /// Shades `quads` in turn, the outputs at `places` of quad `q` to `out` from point `4 * q` on.
    fn shade_quads(
        &mut self,
        quads: &[QuadState],
        places: &[(usize, usize)],
        stride: usize,
        out: &mut [f32],
    ) -> Result<(), CallError> {
        if self.has_refresh() {
            // Per-point defaults are evaluated before each quad (`shade_quad`).
            for (q, quad) in quads.iter().enumerate() {
                self.shade_quad(quad)?;
                if let Some(block) = self.quad_block() {
                    copy_outputs(block, places, stride, q, out);
                }
            }
            return Ok(());
        }
        let main = self.main_function()?;
        self.run_quads(main, quads, |q, block| {
            copy_outputs(block, places, stride, q, out)
        })
    }

    /// [`Instance::shade_batch`] across all cores (rayon): runs of quads are spread over the threads, each
    /// shading with its own clone of this instance (whose variables therefore do not carry from one run to
    /// the next as they do in `shade_batch`). The results are written as `shade_batch` writes them.
    pub fn shade_batch_parallel(
        &self,
        batch: &StateBatch,
        outputs: &[FloatOutput],
        out: &mut [f32],
    ) -> Result<(), CallError> {
        let stride = self.check_outputs("shade_batch_parallel", Some(batch.len()), outputs, out)?;
        if stride == 0 || batch.is_empty() {
            return Ok(());
        }
        let places = self.output_places(outputs);
        // Runs of 16 quads: enough work per task to pay for the split, few enough for the balance.
        const RUN: usize = 16;
        out.par_chunks_mut(RUN * QUAD * stride)
            .zip(batch.quads().par_chunks(RUN))
            .try_for_each_init(
                || self.clone(),
                |instance, (values, quads)| instance.shade_quads(quads, &places, stride, values),
            )
    }

    /// Shades a `width` x `height` image across all cores (rayon): each 2x2 block of pixels is one quad
    /// (lanes 0 1 / 2 3 = (x, y), (x+1, y), (x, y+1), (x+1, y+1)), rows of quads are spread over the
    /// threads, and each thread shades with its own clone of this instance. `setup(x, y, lane, quad)`
    /// sets the state of pixel (x, y) in lane `lane` of `quad` (pixels past the right or bottom edge
    /// are called too, so derivatives at the edge see a full quad; their results are dropped). `out`
    /// gets, per pixel in row-major order, the float lanes of each of `outputs` (a wrong length is a
    /// [`CallError::BadArguments`]). The first error of any thread is returned.
    pub fn shade_image<F>(
        &self,
        width: usize,
        height: usize,
        outputs: &[FloatOutput],
        setup: F,
        out: &mut [f32],
    ) -> Result<(), CallError>
    where
        F: Fn(usize, usize, usize, &mut QuadState) -> Result<(), CallError> + Sync,
    {
        let stride = self.check_outputs("shade_image", width.checked_mul(height), outputs, out)?;
        if width == 0 || height == 0 {
            return Ok(());
        }
        // Rows of quads: two pixel rows of output each.
        let band = 2 * width * stride;
        out.par_chunks_mut(band).enumerate().try_for_each_init(
            || (self.clone(), QuadState::new()),
            |(instance, quad), (qy, rows)| -> Result<(), CallError> {
                let y = 2 * qy;
                for x in (0..width).step_by(2) {
                    for j in 0..QUAD {
                        setup(x + j % 2, y + j / 2, j, quad)?;
                    }
                    instance.shade_quad(quad)?;
                    for j in 0..QUAD {
                        let (px, py) = (x + j % 2, y + j / 2);
                        if px >= width || py >= height {
                            continue;
                        }
                        let mut at = ((py - y) * width + px) * stride;
                        for o in outputs {
                            let lanes = o.lanes();
                            at += instance.read_quad_output(*o, j, &mut rows[at..at + lanes]);
                        }
                    }
                }
                Ok(())
            },
        )
    }
}
