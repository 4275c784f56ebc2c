//! The built-in texture system: float RGBA textures with mip chains, sampling, and the store
//! that maps handles to textures.
//!
//! # Conventions
//! * Coordinates are normalised: `s, t, r` in [0, 1] cover the texture once; texel `i` of an
//!   axis of `n` texels has its centre at `(i + 0.5) / n`.
//! * Texel memory is row-major RGBA `f32`: `x` fastest, then `y` (rows), then `z` (slices, or
//!   cube faces). Row 0 is at `t ≈ 0`; for image files that is the top row of the file (the
//!   HLSL/Direct3D convention, which MetaSL's Cg/HLSL heritage follows).
//! * Wrap modes act on texel indices, as OpenGL's `REPEAT`, `CLAMP_TO_EDGE` and
//!   `MIRRORED_REPEAT` do. Cube faces always clamp to their edges (seams are not filtered
//!   across faces).
//! * Filters: [`FilterMode::Nearest`] takes the nearest texel, [`FilterMode::Linear`]
//!   interpolates linearly along every axis of the texture (bilinear for 2D and cube faces,
//!   trilinear for 3D) within the nearest mip level, and [`FilterMode::LinearMipLinear`]
//!   does that in the two mip levels around the level of detail and blends them ("trilinear"
//!   mip-mapping). The default is repeat + linear, i.e. bilinear for 2D and trilinear for 3D.
//! * The level of detail comes from the coordinate derivatives as in OpenGL:
//!   `λ = log2(max(|∂u/∂x|, |∂u/∂y|))` where `u` is the coordinate in level-0 texels; zero
//!   derivatives select level 0, so lookups without derivatives sample the full-resolution
//!   image. λ is clamped to the mip chain, and nearest-level selection rounds as OpenGL does
//!   (λ ≤ 0.5 selects level 0).
//! * The mip chain is built when a texture is created, down to 1×1(×1), each level by a box
//!   filter over its parent (fractional footprints for odd sizes, so no texel is dropped).
//! * Cube maps select the face by the major axis of the direction and map to face (s, t) with
//!   the OpenGL table (`glTexImage2D` cube-map faces, OpenGL 4.6 §8.13). Faces are stored in
//!   the order +X, −X, +Y, −Y, +Z, −Z. On ties X wins over Y over Z. A zero or NaN direction
//!   samples as `Color(0)`.
//! * Non-finite coordinates are treated as 0, so every lookup returns a defined value.
//!
//! # Handles
//! [`TextureStore`] hands out [`TextureHandle`]s (`u32`, 0 = unbound). A handle that is
//! unbound, out of range or of another texture kind samples as `Color(0)`.
//!
//! # Concurrency
//! Sampling takes `&TextureStore` and may run on any number of threads; adding textures takes
//! `&mut`, so through the C ABI a host must not add textures while shaders sample the store.

use std::collections::HashMap;
use std::fmt;
use std::path::{Path, PathBuf};

use crate::types::MslColor;

/// What a texture input is: `texture1D`, `texture2D`, `texture3D` or `textureCUBE`.
#[repr(u32)]
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum TextureKind {
    /// `texture1D`, sampled by `tex1D`.
    Tex1D = 1,
    /// `texture2D`, sampled by `tex2D`.
    Tex2D = 2,
    /// `texture3D`, sampled by `tex3D`.
    Tex3D = 3,
    /// `textureCUBE`, sampled by `texCUBE`.
    Cube = 4,
}

impl TextureKind {
    /// The kind for its ABI value (`MSL_TEXTURE_*`), or `None`.
    pub fn from_u32(v: u32) -> Option<TextureKind> {
        match v {
            1 => Some(TextureKind::Tex1D),
            2 => Some(TextureKind::Tex2D),
            3 => Some(TextureKind::Tex3D),
            4 => Some(TextureKind::Cube),
            _ => None,
        }
    }

    /// Number of coordinate axes a level of this kind has (a cube face has 2).
    fn axes(self) -> usize {
        match self {
            TextureKind::Tex1D => 1,
            TextureKind::Tex2D | TextureKind::Cube => 2,
            TextureKind::Tex3D => 3,
        }
    }
}

/// How coordinates outside [0, 1] map to texels.
#[repr(u32)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum WrapMode {
    /// Tile the texture (OpenGL `REPEAT`).
    #[default]
    Repeat = 0,
    /// Repeat the edge texels (OpenGL `CLAMP_TO_EDGE`).
    Clamp = 1,
    /// Tile with every other copy mirrored (OpenGL `MIRRORED_REPEAT`).
    Mirror = 2,
}

impl WrapMode {
    /// The mode for its ABI value (`MSL_WRAP_*`), or `None`.
    pub fn from_u32(v: u32) -> Option<WrapMode> {
        match v {
            0 => Some(WrapMode::Repeat),
            1 => Some(WrapMode::Clamp),
            2 => Some(WrapMode::Mirror),
            _ => None,
        }
    }
}

/// How texels are combined (see the module docs).
#[repr(u32)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum FilterMode {
    /// Nearest texel of the nearest mip level.
    Nearest = 0,
    /// Linear along each axis within the nearest mip level.
    #[default]
    Linear = 1,
    /// Linear within the two nearest mip levels, blended linearly.
    LinearMipLinear = 2,
}

impl FilterMode {
    /// The filter for its ABI value (`MSL_FILTER_*`), or `None`.
    pub fn from_u32(v: u32) -> Option<FilterMode> {
        match v {
            0 => Some(FilterMode::Nearest),
            1 => Some(FilterMode::Linear),
            2 => Some(FilterMode::LinearMipLinear),
            _ => None,
        }
    }
}

/// Wrap and filter of a texture. The default is repeat + linear.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct Sampler {
    /// Wrap mode, the same on every axis (ignored by cube maps, which clamp per face).
    pub wrap: WrapMode,
    /// Filter.
    pub filter: FilterMode,
}

/// How the integer channels of an image file are read.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum ColorEncoding {
    /// Values are used as stored (`v / 255` for 8-bit data): right for data textures.
    #[default]
    AsStored,
    /// RGB of 8- and 16-bit images are sRGB encoded and decoded to linear (alpha stays as
    /// stored); float images (HDR, EXR) are already linear and are not changed.
    Srgb,
}

/// Options for [`TextureStore::load`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct LoadOptions {
    /// Wrap and filter of the loaded texture.
    pub sampler: Sampler,
    /// How integer channels are read.
    pub encoding: ColorEncoding,
    /// For 3D textures: the number of slices stacked vertically in the image. `None` means
    /// square slices (`depth = height / width`).
    pub depth: Option<u32>,
}

/// Why a texture could not be made or loaded. Every variant about a file names the path.
#[derive(Debug)]
pub enum TextureError {
    /// No file of that name exists; `tried` lists every path that was looked at.
    NotFound {
        /// The name as the shader gave it.
        name: String,
        /// The candidate paths, in search order.
        tried: Vec<PathBuf>,
    },
    /// The file exists but could not be read.
    Io {
        /// The file.
        path: PathBuf,
        /// The error of the read.
        source: std::io::Error,
    },
    /// The file could not be decoded as an image.
    Decode {
        /// The file.
        path: PathBuf,
        /// The decoder's message.
        message: String,
    },
    /// The sizes do not fit the texture kind (or the texel data).
    BadDimensions {
        /// The file, when the texture came from one.
        path: Option<PathBuf>,
        /// What is wrong.
        message: String,
    },
}

impl TextureError {
    /// The path the error is about (for [`TextureError::NotFound`], the first one tried).
    pub fn path(&self) -> Option<&Path> {
        match self {
            TextureError::NotFound { tried, .. } => tried.first().map(PathBuf::as_path),
            TextureError::Io { path, .. } | TextureError::Decode { path, .. } => Some(path),
            TextureError::BadDimensions { path, .. } => path.as_deref(),
        }
    }
}

impl fmt::Display for TextureError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            TextureError::NotFound { name, tried } => {
                write!(f, "texture file \"{name}\" not found (tried ")?;
                for (i, p) in tried.iter().enumerate() {
                    if i > 0 {
                        f.write_str(", ")?;
                    }
                    write!(f, "\"{}\"", p.display())?;
                }
                f.write_str(")")
            }
            TextureError::Io { path, source } => {
                write!(f, "cannot read texture \"{}\": {source}", path.display())
            }
            TextureError::Decode { path, message } => {
                write!(f, "cannot decode texture \"{}\": {message}", path.display())
            }
            TextureError::BadDimensions {
                path: Some(path),
                message,
            } => {
                write!(f, "texture \"{}\": {message}", path.display())
            }
            TextureError::BadDimensions {
                path: None,
                message,
            } => write!(f, "texture: {message}"),
        }
    }
}

impl std::error::Error for TextureError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            TextureError::Io { source, .. } => Some(source),
            _ => None,
        }
    }
}

/// One mip level of one face.
#[derive(Clone, Debug)]
struct Level {
    dims: [usize; 3],
    texels: Vec<[f32; 4]>,
}

impl Level {
    #[inline]
    fn fetch(&self, x: usize, y: usize, z: usize) -> [f32; 4] {
        self.texels[(z * self.dims[1] + y) * self.dims[0] + x]
    }
}

/// A texture with its mip chain (six chains for a cube map).
#[derive(Clone, Debug)]
pub struct Texture {
    kind: TextureKind,
    sampler: Sampler,
    /// `faces[f][level]`; one face except for cube maps.
    faces: Vec<Vec<Level>>,
}

fn bad(message: impl Into<String>) -> TextureError {
    TextureError::BadDimensions {
        path: None,
        message: message.into(),
    }
}

impl Texture {
    /// A texture from RGBA `f32` texels in host memory (4 floats per texel, layout as in the
    /// module docs). `height` and `depth` must be 1 for 1D, `depth` 1 for 2D; a cube map has
    /// `width == height` and `depth == 6` (the faces +X, −X, +Y, −Y, +Z, −Z one after another).
    pub fn from_rgba32f(
        kind: TextureKind,
        width: usize,
        height: usize,
        depth: usize,
        texels: &[f32],
        sampler: Sampler,
    ) -> Result<Texture, TextureError> {
        if width == 0 || height == 0 || depth == 0 {
            return Err(bad(format!(
                "size {width}x{height}x{depth} has a zero extent"
            )));
        }
        match kind {
            TextureKind::Tex1D if height != 1 || depth != 1 => {
                return Err(bad(format!(
                    "a 1D texture must be Nx1x1, not {width}x{height}x{depth}"
                )));
            }
            TextureKind::Tex2D if depth != 1 => {
                return Err(bad(format!("a 2D texture must have depth 1, not {depth}")));
            }
            TextureKind::Cube if width != height || depth != 6 => {
                return Err(bad(format!(
                    "a cube texture must be six square faces (NxNx6), not {width}x{height}x{depth}"
                )));
            }
            _ => {}
        }
        let count = width
            .checked_mul(height)
            .and_then(|n| n.checked_mul(depth))
            .and_then(|n| n.checked_mul(4))
            .ok_or_else(|| bad("size overflows"))?;
        if texels.len() != count {
            return Err(bad(format!(
                "{width}x{height}x{depth} RGBA needs {count} floats, got {}",
                texels.len()
            )));
        }
        let rgba: Vec<[f32; 4]> = texels
            .chunks_exact(4)
            .map(|c| [c[0], c[1], c[2], c[3]])
            .collect();
        let faces = if kind == TextureKind::Cube {
            let face_len = width * height;
            rgba.chunks_exact(face_len)
                .map(|face| {
                    mip_chain(Level {
                        dims: [width, height, 1],
                        texels: face.to_vec(),
                    })
                })
                .collect()
        } else {
            vec![mip_chain(Level {
                dims: [width, height, depth],
                texels: rgba,
            })]
        };
        Ok(Texture {
            kind,
            sampler,
            faces,
        })
    }

    /// The texture kind.
    pub fn kind(&self) -> TextureKind {
        self.kind
    }

    /// Wrap and filter.
    pub fn sampler(&self) -> Sampler {
        self.sampler
    }

    /// Changes wrap and filter.
    pub fn set_sampler(&mut self, sampler: Sampler) {
        self.sampler = sampler;
    }

    /// Size of level 0 as `[width, height, depth]` (depth 6 for a cube: the faces).
    pub fn dims(&self) -> [usize; 3] {
        let d = self.faces[0][0].dims;
        if self.kind == TextureKind::Cube {
            [d[0], d[1], 6]
        } else {
            d
        }
    }

    /// Number of mip levels (1 for a 1×1 texture).
    pub fn levels(&self) -> usize {
        self.faces[0].len()
    }

    /// Size of a mip level (of one face for a cube), or `None` past the chain.
    pub fn level_dims(&self, level: usize) -> Option<[usize; 3]> {
        self.faces[0].get(level).map(|l| l.dims)
    }

    /// The stored texel of a level (face `z` for cube maps), for tests and tools.
    pub fn texel(&self, level: usize, x: usize, y: usize, z: usize) -> Option<MslColor> {
        let (face, z) = if self.kind == TextureKind::Cube {
            (z, 0)
        } else {
            (0, z)
        };
        let l = self.faces.get(face)?.get(level)?;
        (x < l.dims[0] && y < l.dims[1] && z < l.dims[2])
            .then(|| MslColor::from_array(l.fetch(x, y, z)))
    }

    /// Level of detail λ for coordinate derivatives `dx = ∂(s,t,r)/∂x`, `dy = ∂(s,t,r)/∂y`
    /// (unused axes ignored; for cube maps, derivatives of the face coordinates), unclamped:
    /// `-inf` for zero derivatives.
    pub fn lod(&self, dx: [f32; 3], dy: [f32; 3]) -> f32 {
        let dims = self.faces[0][0].dims;
        let axes = self.kind.axes();
        let mut lx = 0.0f32;
        let mut ly = 0.0f32;
        for a in 0..axes {
            let n = dims[a] as f32;
            lx += (dx[a] * n) * (dx[a] * n);
            ly += (dy[a] * n) * (dy[a] * n);
        }
        0.5 * lx.max(ly).log2()
    }

    /// Samples a 1D, 2D or 3D texture at `coord` (unused axes ignored) with level of detail
    /// `lambda` (see [`Texture::lod`]). For a cube map, samples face 0 at (s, t): use
    /// [`Texture::sample_cube`] for directions.
    pub fn sample(&self, coord: [f32; 3], lambda: f32) -> MslColor {
        MslColor::from_array(self.sample_face(0, coord, lambda, self.sampler.wrap))
    }

    /// Samples a cube map in direction `dir` with the derivatives of the direction (zero for
    /// level 0). A zero or NaN direction gives `Color(0)`.
    pub fn sample_cube(&self, dir: [f32; 3], ddx: [f32; 3], ddy: [f32; 3]) -> MslColor {
        let Some(face) = cube_face(dir) else {
            return MslColor::ZERO;
        };
        let (s, t) = face.coords(dir);
        let lambda = if ddx == [0.0; 3] && ddy == [0.0; 3] {
            f32::NEG_INFINITY
        } else {
            let dx = face.coord_derivs(dir, ddx);
            let dy = face.coord_derivs(dir, ddy);
            self.lod([dx.0, dx.1, 0.0], [dy.0, dy.1, 0.0])
        };
        MslColor::from_array(self.sample_face(face.index, [s, t, 0.0], lambda, WrapMode::Clamp))
    }

    fn sample_face(&self, face: usize, coord: [f32; 3], lambda: f32, wrap: WrapMode) -> [f32; 4] {
        let chain = &self.faces[face];
        let max_level = (chain.len() - 1) as f32;
        // NaN fails `> 0`: undefined derivatives fall back to level 0.
        let lambda = if lambda > 0.0 {
            lambda.min(max_level)
        } else {
            0.0
        };
        let axes = self.kind.axes();
        match self.sampler.filter {
            FilterMode::Nearest => sample_nearest(&chain[nearest_level(lambda)], axes, coord, wrap),
            FilterMode::Linear => sample_linear(&chain[nearest_level(lambda)], axes, coord, wrap),
            FilterMode::LinearMipLinear => {
                let l0 = lambda.floor();
                let f = lambda - l0;
                let l0 = l0 as usize;
                let a = sample_linear(&chain[l0], axes, coord, wrap);
                if f == 0.0 {
                    return a;
                }
                let b = sample_linear(&chain[l0 + 1], axes, coord, wrap);
                lerp4(a, b, f)
            }
        }
    }
}

/// OpenGL's nearest-level rule: λ ≤ 0.5 gives level 0, else `ceil(λ + 0.5) - 1`.
fn nearest_level(lambda: f32) -> usize {
    if lambda <= 0.5 {
        0
    } else {
        ((lambda + 0.5).ceil() - 1.0) as usize
    }
}

#[inline]
fn lerp4(a: [f32; 4], b: [f32; 4], t: f32) -> [f32; 4] {
    [
        a[0] + (b[0] - a[0]) * t,
        a[1] + (b[1] - a[1]) * t,
        a[2] + (b[2] - a[2]) * t,
        a[3] + (b[3] - a[3]) * t,
    ]
}

#[inline]
fn wrap_index(i: i64, n: usize, mode: WrapMode) -> usize {
    let n = n as i64;
    // Most lookups are inside the texture; skip the 64-bit divisions for them.
    if (0..n).contains(&i) {
        return i as usize;
    }
    let w = match mode {
        WrapMode::Repeat => i.rem_euclid(n),
        WrapMode::Clamp => i.clamp(0, n - 1),
        WrapMode::Mirror => {
            let m = i.rem_euclid(2 * n);
            if m >= n { 2 * n - 1 - m } else { m }
        }
    };
    w as usize
}

/// `floor(u)` as an integer without a libm call (x86-64 without SSE4.1 has no floor
/// instruction); `u` is finite, and the conversion saturates far outside any texture.
#[inline]
fn floor_index(u: f32) -> i64 {
    let i = u as i64;
    if (i as f32) > u { i - 1 } else { i }
}

#[inline]
fn finite_or_zero(v: f32) -> f32 {
    if v.is_finite() { v } else { 0.0 }
}

/// Texel index and weight of the lower neighbour along one axis for linear filtering.
#[inline]
fn linear_axis(coord: f32, n: usize, wrap: WrapMode) -> (usize, usize, f32) {
    let u = finite_or_zero(coord * n as f32 - 0.5);
    let i = floor_index(u);
    (
        wrap_index(i, n, wrap),
        wrap_index(i.saturating_add(1), n, wrap),
        u - i as f32,
    )
}

#[inline]
fn nearest_axis(coord: f32, n: usize, wrap: WrapMode) -> usize {
    wrap_index(floor_index(finite_or_zero(coord * n as f32)), n, wrap)
}

fn sample_nearest(level: &Level, axes: usize, coord: [f32; 3], wrap: WrapMode) -> [f32; 4] {
    let mut idx = [0usize; 3];
    for a in 0..axes {
        idx[a] = nearest_axis(coord[a], level.dims[a], wrap);
    }
    level.fetch(idx[0], idx[1], idx[2])
}

fn sample_linear(level: &Level, axes: usize, coord: [f32; 3], wrap: WrapMode) -> [f32; 4] {
    let [w, h, d] = level.dims;
    match axes {
        1 => {
            let (x0, x1, fx) = linear_axis(coord[0], w, wrap);
            lerp4(level.fetch(x0, 0, 0), level.fetch(x1, 0, 0), fx)
        }
        2 => {
            let (x0, x1, fx) = linear_axis(coord[0], w, wrap);
            let (y0, y1, fy) = linear_axis(coord[1], h, wrap);
            let top = lerp4(level.fetch(x0, y0, 0), level.fetch(x1, y0, 0), fx);
            let bottom = lerp4(level.fetch(x0, y1, 0), level.fetch(x1, y1, 0), fx);
            lerp4(top, bottom, fy)
        }
        _ => {
            let (x0, x1, fx) = linear_axis(coord[0], w, wrap);
            let (y0, y1, fy) = linear_axis(coord[1], h, wrap);
            let (z0, z1, fz) = linear_axis(coord[2], d, wrap);
            let slice = |z| {
                let top = lerp4(level.fetch(x0, y0, z), level.fetch(x1, y0, z), fx);
                let bottom = lerp4(level.fetch(x0, y1, z), level.fetch(x1, y1, z), fx);
                lerp4(top, bottom, fy)
            };
            lerp4(slice(z0), slice(z1), fz)
        }
    }
}

/// Builds the mip chain below `base`, halving every axis longer than 1 per level.
fn mip_chain(base: Level) -> Vec<Level> {
    let mut chain = vec![base];
    loop {
        let last = chain.last().expect("the chain starts with the base level");
        if last.dims.iter().all(|&n| n == 1) {
            return chain;
        }
        let mut level = last.clone();
        for axis in 0..3 {
            let n = level.dims[axis];
            if n > 1 {
                level = downsample_axis(&level, axis, n / 2);
            }
        }
        chain.push(level);
    }
}

/// Box-filters `level` along `axis` to `out_len` texels: output texel `i` averages the source
/// interval `[i, i + 1) * n / out_len` with fractional weights at its ends.
fn downsample_axis(level: &Level, axis: usize, out_len: usize) -> Level {
    let n = level.dims[axis];
    let mut dims = level.dims;
    dims[axis] = out_len;
    let scale = n as f64 / out_len as f64;
    // Source texels and weights for each output position along the axis.
    let taps: Vec<Vec<(usize, f64)>> = (0..out_len)
        .map(|i| {
            let (lo, hi) = (i as f64 * scale, (i + 1) as f64 * scale);
            (lo.floor() as usize..(hi.ceil() as usize).min(n))
                .filter_map(|j| {
                    let overlap = (hi.min(j as f64 + 1.0) - lo.max(j as f64)) / scale;
                    (overlap > 0.0).then_some((j, overlap))
                })
                .collect()
        })
        .collect();
    let mut texels = Vec::with_capacity(dims[0] * dims[1] * dims[2]);
    for z in 0..dims[2] {
        for y in 0..dims[1] {
            for x in 0..dims[0] {
                let out = [x, y, z];
                let mut acc = [0.0f64; 4];
                for &(j, w) in &taps[out[axis]] {
                    let mut src = out;
                    src[axis] = j;
                    let t = level.fetch(src[0], src[1], src[2]);
                    for c in 0..4 {
                        acc[c] += w * f64::from(t[c]);
                    }
                }
                texels.push(acc.map(|v| v as f32));
            }
        }
    }
    Level { dims, texels }
}

/// A selected cube face: which components of the direction give s, t and the major axis.
#[derive(Clone, Copy, Debug)]
struct CubeFace {
    index: usize,
    s: (usize, f32),
    t: (usize, f32),
    major: (usize, f32),
}

/// The OpenGL cube-map face table: (sc, tc, ma) as (component, sign) per face.
const CUBE_FACES: [[(usize, f32); 3]; 6] = [
    [(2, -1.0), (1, -1.0), (0, 1.0)],  // +X: sc = -rz, tc = -ry, ma = rx
    [(2, 1.0), (1, -1.0), (0, -1.0)],  // -X: sc = +rz, tc = -ry, ma = -rx
    [(0, 1.0), (2, 1.0), (1, 1.0)],    // +Y: sc = +rx, tc = +rz, ma = ry
    [(0, 1.0), (2, -1.0), (1, -1.0)],  // -Y: sc = +rx, tc = -rz, ma = -ry
    [(0, 1.0), (1, -1.0), (2, 1.0)],   // +Z: sc = +rx, tc = -ry, ma = rz
    [(0, -1.0), (1, -1.0), (2, -1.0)], // -Z: sc = -rx, tc = -ry, ma = -rz
];

fn cube_face(dir: [f32; 3]) -> Option<CubeFace> {
    let [ax, ay, az] = dir.map(f32::abs);
    let (axis, m) = if ax >= ay && ax >= az {
        (0, ax)
    } else if ay >= az {
        (1, ay)
    } else {
        (2, az)
    };
    // Zero and NaN directions have no face.
    if !m.is_finite() || m <= 0.0 {
        return None;
    }
    let index = 2 * axis + usize::from(dir[axis] < 0.0);
    let [s, t, major] = CUBE_FACES[index];
    Some(CubeFace { index, s, t, major })
}

impl CubeFace {
    /// Face coordinates `s = (sc / |ma| + 1) / 2`, `t = (tc / |ma| + 1) / 2`.
    fn coords(&self, d: [f32; 3]) -> (f32, f32) {
        let ma = self.major.1 * d[self.major.0];
        let sc = self.s.1 * d[self.s.0];
        let tc = self.t.1 * d[self.t.0];
        (0.5 * (sc / ma + 1.0), 0.5 * (tc / ma + 1.0))
    }

    /// Derivatives of (s, t) for a direction derivative `dd`, by the quotient rule.
    fn coord_derivs(&self, d: [f32; 3], dd: [f32; 3]) -> (f32, f32) {
        let ma = self.major.1 * d[self.major.0];
        let dma = self.major.1 * dd[self.major.0];
        let sc = self.s.1 * d[self.s.0];
        let dsc = self.s.1 * dd[self.s.0];
        let tc = self.t.1 * d[self.t.0];
        let dtc = self.t.1 * dd[self.t.0];
        let inv = 0.5 / (ma * ma);
        ((dsc * ma - sc * dma) * inv, (dtc * ma - tc * dma) * inv)
    }
}

/// A texture handle: index + 1 into a [`TextureStore`]; 0 is unbound.
#[repr(transparent)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct TextureHandle(pub u32);

impl TextureHandle {
    /// The unbound handle: samples as `Color(0)`.
    pub const UNBOUND: TextureHandle = TextureHandle(0);
}

/// The host-side registry of textures: hands out handles, resolves file names against a
/// search path list and caches loaded files.
#[derive(Debug, Default)]
pub struct TextureStore {
    textures: Vec<Texture>,
    search_paths: Vec<PathBuf>,
    loaded: HashMap<(PathBuf, TextureKind, LoadOptions), TextureHandle>,
}

impl TextureStore {
    /// An empty store without search paths (relative names resolve against the working
    /// directory).
    pub fn new() -> TextureStore {
        TextureStore::default()
    }

    /// An empty store that resolves relative names against `paths`, in order.
    pub fn with_search_paths<P: Into<PathBuf>>(paths: impl IntoIterator<Item = P>) -> TextureStore {
        TextureStore {
            search_paths: paths.into_iter().map(Into::into).collect(),
            ..TextureStore::default()
        }
    }

    /// Appends a directory to the search path list.
    pub fn add_search_path(&mut self, path: impl Into<PathBuf>) {
        self.search_paths.push(path.into());
    }

    /// The search path list.
    pub fn search_paths(&self) -> &[PathBuf] {
        &self.search_paths
    }

    /// Adds a texture and returns its handle.
    ///
    /// # Panics
    /// When the store already holds `u32::MAX - 1` textures.
    pub fn insert(&mut self, texture: Texture) -> TextureHandle {
        self.textures.push(texture);
        TextureHandle(u32::try_from(self.textures.len()).expect("more than u32::MAX - 1 textures"))
    }

    /// The texture of a handle, or `None` for unbound and unknown handles.
    pub fn get(&self, handle: TextureHandle) -> Option<&Texture> {
        let index = usize::try_from(handle.0).ok()?.checked_sub(1)?;
        self.textures.get(index)
    }

    /// Number of textures held.
    pub fn len(&self) -> usize {
        self.textures.len()
    }

    /// Whether the store holds no texture.
    pub fn is_empty(&self) -> bool {
        self.textures.is_empty()
    }

    /// The file a texture name refers to: an absolute name as it is, a relative one joined to
    /// each search path in turn (or to the working directory when there are none); the first
    /// path where anything exists wins, as `#import` searches, so a folder or a FIFO of that name
    /// is reported as what it is by [`load_file`] rather than skipped.
    pub fn resolve(&self, name: &str) -> Result<PathBuf, TextureError> {
        let path = Path::new(name);
        let candidates: Vec<PathBuf> = if name.is_empty() {
            Vec::new()
        } else if path.is_absolute() || self.search_paths.is_empty() {
            vec![path.to_path_buf()]
        } else {
            self.search_paths.iter().map(|dir| dir.join(path)).collect()
        };
        match candidates.iter().find(|p| p.exists()) {
            Some(found) => Ok(found.clone()),
            None => Err(TextureError::NotFound {
                name: name.to_owned(),
                tried: candidates,
            }),
        }
    }

    /// Loads the texture input named `name` (resolved by [`TextureStore::resolve`]) as a
    /// texture of `kind`, or returns the handle of the same file loaded before with the same
    /// kind and options.
    ///
    /// How a file maps to a kind: 1D needs an image of height 1; 2D is the image; 3D stacks
    /// `depth` slices vertically (see [`LoadOptions::depth`]); a cube map is a vertical strip
    /// of six square faces (height = 6 × width) or a horizontal one (width = 6 × height), in
    /// the order +X, −X, +Y, −Y, +Z, −Z.
    pub fn load(
        &mut self,
        name: &str,
        kind: TextureKind,
        options: &LoadOptions,
    ) -> Result<TextureHandle, TextureError> {
        let path = self.resolve(name)?;
        let key = (path.clone(), kind, *options);
        if let Some(&handle) = self.loaded.get(&key) {
            return Ok(handle);
        }
        let texture = load_file(&path, kind, options)?;
        let handle = self.insert(texture);
        self.loaded.insert(key, handle);
        Ok(handle)
    }

    fn texture_of(&self, handle: TextureHandle, kind: TextureKind) -> Option<&Texture> {
        self.get(handle).filter(|t| t.kind == kind)
    }

    /// `tex1D` with the derivatives of `s` (zero: level 0).
    pub fn tex1d(&self, handle: TextureHandle, s: f32, dsdx: f32, dsdy: f32) -> MslColor {
        self.sample(
            handle,
            TextureKind::Tex1D,
            [s, 0.0, 0.0],
            [dsdx, 0.0, 0.0],
            [dsdy, 0.0, 0.0],
        )
    }

    /// `tex2D` with `dx = ∂(s,t)/∂x` and `dy = ∂(s,t)/∂y` (zero: level 0).
    pub fn tex2d(
        &self,
        handle: TextureHandle,
        coord: [f32; 2],
        dx: [f32; 2],
        dy: [f32; 2],
    ) -> MslColor {
        self.sample(
            handle,
            TextureKind::Tex2D,
            [coord[0], coord[1], 0.0],
            [dx[0], dx[1], 0.0],
            [dy[0], dy[1], 0.0],
        )
    }

    /// `tex3D` with `dx = ∂(s,t,r)/∂x` and `dy = ∂(s,t,r)/∂y` (zero: level 0).
    pub fn tex3d(
        &self,
        handle: TextureHandle,
        coord: [f32; 3],
        dx: [f32; 3],
        dy: [f32; 3],
    ) -> MslColor {
        self.sample(handle, TextureKind::Tex3D, coord, dx, dy)
    }

    /// `texCUBE` with the derivatives of the direction (zero: level 0).
    pub fn tex_cube(
        &self,
        handle: TextureHandle,
        dir: [f32; 3],
        dx: [f32; 3],
        dy: [f32; 3],
    ) -> MslColor {
        match self.texture_of(handle, TextureKind::Cube) {
            Some(t) => t.sample_cube(dir, dx, dy),
            None => MslColor::ZERO,
        }
    }

    /// The level of detail a lookup with these derivatives uses, clamped to the texture's mip
    /// chain (0 for unbound handles). For cube maps the derivatives are those of the face
    /// coordinates (s, t).
    pub fn lod(&self, handle: TextureHandle, dx: [f32; 3], dy: [f32; 3]) -> f32 {
        let Some(t) = self.get(handle) else {
            return 0.0;
        };
        let lambda = t.lod(dx, dy);
        if lambda > 0.0 {
            lambda.min((t.levels() - 1) as f32)
        } else {
            0.0
        }
    }

    #[inline]
    fn sample(
        &self,
        handle: TextureHandle,
        kind: TextureKind,
        coord: [f32; 3],
        dx: [f32; 3],
        dy: [f32; 3],
    ) -> MslColor {
        match self.texture_of(handle, kind) {
            Some(t) => {
                let lambda = if dx == [0.0; 3] && dy == [0.0; 3] {
                    f32::NEG_INFINITY
                } else {
                    t.lod(dx, dy)
                };
                t.sample(coord, lambda)
            }
            None => MslColor::ZERO,
        }
    }
}

fn srgb_to_linear(v: f32) -> f32 {
    if v <= 0.04045 {
        v / 12.92
    } else {
        ((v + 0.055) / 1.055).powf(2.4)
    }
}

/// Largest image file [`load_file`] reads, in bytes. The decoder refuses to allocate more than 512 MiB
/// by default, and an image rarely decodes to fewer bytes than its file holds, so a larger file would
/// most likely fail only after being read whole.
///
/// cbindgen:ignore
// (The C ABI loads no files, so the header does not carry the limit.)
pub const MAX_TEXTURE_FILE_BYTES: u64 = 512 * 1024 * 1024;

/// Reads an image file into a texture of `kind` (layout rules in [`TextureStore::load`]). Only a
/// regular file of at most [`MAX_TEXTURE_FILE_BYTES`] is read ([`crate::file`]); anything else (a
/// folder, a FIFO, a device) is a [`TextureError::Io`] naming the path.
pub fn load_file(
    path: &Path,
    kind: TextureKind,
    options: &LoadOptions,
) -> Result<Texture, TextureError> {
    let file =
        crate::file::open_regular(path, MAX_TEXTURE_FILE_BYTES).map_err(|e| TextureError::Io {
            path: path.to_path_buf(),
            source: e.into(),
        })?;
    let mut reader = image::ImageReader::new(std::io::BufReader::new(file));
    // The extension is the fallback when the content is not recognised, as `ImageReader::open` does.
    if let Ok(format) = image::ImageFormat::from_path(path) {
        reader.set_format(format);
    }
    let reader = reader
        .with_guessed_format()
        .map_err(|source| TextureError::Io {
            path: path.to_path_buf(),
            source,
        })?;
    let image = reader.decode().map_err(|e| TextureError::Decode {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    let is_float = matches!(
        image.color(),
        image::ColorType::Rgb32F | image::ColorType::Rgba32F
    );
    let rgba = image.into_rgba32f();
    let (w, h) = (rgba.width() as usize, rgba.height() as usize);
    let mut data = rgba.into_raw();
    if options.encoding == ColorEncoding::Srgb && !is_float {
        for px in data.chunks_exact_mut(4) {
            for c in &mut px[..3] {
                *c = srgb_to_linear(*c);
            }
        }
    }
    let with_path = |e: TextureError| match e {
        TextureError::BadDimensions { message, .. } => TextureError::BadDimensions {
            path: Some(path.to_path_buf()),
            message,
        },
        other => other,
    };
    let sampler = options.sampler;
    match kind {
        TextureKind::Tex1D | TextureKind::Tex2D => {
            Texture::from_rgba32f(kind, w, h, 1, &data, sampler).map_err(with_path)
        }
        TextureKind::Tex3D => {
            let depth = match options.depth {
                Some(d) => d as usize,
                None if h % w == 0 => h / w,
                None => {
                    return Err(with_path(bad(format!(
                        "a {w}x{h} image is not a stack of square slices; give the depth"
                    ))));
                }
            };
            if depth == 0 || h % depth != 0 {
                return Err(with_path(bad(format!(
                    "{h} rows do not split into {depth} slices"
                ))));
            }
            Texture::from_rgba32f(kind, w, h / depth, depth, &data, sampler).map_err(with_path)
        }
        TextureKind::Cube => {
            if h == 6 * w {
                Texture::from_rgba32f(kind, w, w, 6, &data, sampler).map_err(with_path)
            } else if w == 6 * h {
                // Horizontal strip: gather each face's rows into face-major order.
                let mut faces = Vec::with_capacity(data.len());
                for f in 0..6 {
                    for y in 0..h {
                        let row = (y * w + f * h) * 4;
                        faces.extend_from_slice(&data[row..row + h * 4]);
                    }
                }
                Texture::from_rgba32f(kind, h, h, 6, &faces, sampler).map_err(with_path)
            } else {
                Err(with_path(bad(format!(
                    "a {w}x{h} image is not a strip of six square cube faces"
                ))))
            }
        }
    }
}
