//! The C ABI: the function table generated code calls through, the built-in implementations
//! that fill it, and the host functions that create texture stores.
//!
//! # Calling convention
//! All functions use the platform C convention. `float2`/`float3` inputs are passed as separate
//! `float` arguments (code generators keep them in registers; no struct-by-value rules apply).
//! Results wider than one scalar are written through an out pointer (`MslColor *`,
//! `MslColor3 *`, `MslSpectrum *`); spectra are passed by `const MslSpectrum *`. Texture
//! functions take the table's `host_context` as their first argument and a texture handle
//! (`uint32_t`, 0 = unbound) as their second. Null pointers are tolerated: a null out pointer
//! makes the call a no-op, a null input spectrum reads as `Spectrum(0)`, a null context
//! samples as `Color(0)`.
//!
//! # Replacing the texture system
//! A host fills an [`MslRuntimeTable`] (usually starting from [`msl_runtime_table_init`]),
//! stores its own function pointers in the `tex*` entries and its own pointer in
//! `host_context`. Every entry must be non-null.

#![allow(clippy::too_many_arguments)]

use std::ffi::{CStr, c_char, c_void};

use crate::bsdf;
use crate::spectrum;
use crate::texture::{
    FilterMode, LoadOptions, Sampler, Texture, TextureHandle, TextureKind, TextureStore, WrapMode,
};
use crate::types::{METASL_SPECTRUM_SAMPLES, MslColor, MslColor3, MslFloat3, MslSpectrum};

/// Version of this ABI. Bumped on every incompatible change of the table or the types.
pub const METASL_RUNTIME_ABI_VERSION: u32 = 2;

/// Texture kind `texture1D` (for `msl_texture_store_create`/`_load`).
pub const MSL_TEXTURE_1D: u32 = 1;
/// Texture kind `texture2D`.
pub const MSL_TEXTURE_2D: u32 = 2;
/// Texture kind `texture3D`.
pub const MSL_TEXTURE_3D: u32 = 3;
/// Texture kind `textureCUBE`.
pub const MSL_TEXTURE_CUBE: u32 = 4;
/// Wrap mode repeat (the default).
pub const MSL_WRAP_REPEAT: u32 = 0;
/// Wrap mode clamp to edge.
pub const MSL_WRAP_CLAMP: u32 = 1;
/// Wrap mode mirrored repeat.
pub const MSL_WRAP_MIRROR: u32 = 2;
/// Nearest texel of the nearest mip level.
pub const MSL_FILTER_NEAREST: u32 = 0;
/// Linear (bilinear in 2D, trilinear in 3D) in the nearest mip level (the default).
pub const MSL_FILTER_LINEAR: u32 = 1;
/// Linear in the two nearest mip levels, blended.
pub const MSL_FILTER_LINEAR_MIP_LINEAR: u32 = 2;

/// `tex1D`: `(ctx, tex, s, ds/dx, ds/dy, out)`.
pub type MslTex1dFn = unsafe extern "C" fn(*mut c_void, u32, f32, f32, f32, *mut MslColor);
/// `tex2D`: `(ctx, tex, s, t, ds/dx, dt/dx, ds/dy, dt/dy, out)`.
pub type MslTex2dFn =
    unsafe extern "C" fn(*mut c_void, u32, f32, f32, f32, f32, f32, f32, *mut MslColor);
/// `tex3D`: `(ctx, tex, s, t, r, ds/dx, dt/dx, dr/dx, ds/dy, dt/dy, dr/dy, out)`.
pub type MslTex3dFn = unsafe extern "C" fn(
    *mut c_void,
    u32,
    f32,
    f32,
    f32,
    f32,
    f32,
    f32,
    f32,
    f32,
    f32,
    *mut MslColor,
);
/// `texCUBE`: `(ctx, tex, x, y, z, dx/dx, dy/dx, dz/dx, dx/dy, dy/dy, dz/dy, out)`: the direction
/// and its screen derivatives.
pub type MslTexCubeFn = MslTex3dFn;
/// Level of detail: `(ctx, tex, ds/dx, dt/dx, dr/dx, ds/dy, dt/dy, dr/dy) -> lambda`.
pub type MslTexLodFn = unsafe extern "C" fn(*mut c_void, u32, f32, f32, f32, f32, f32, f32) -> f32;
/// Four texture lookups at once, one per lane of a quad kernel, in structure-of-arrays form:
/// `(table, kind, handles, args, out)`. `kind` is [`MSL_TEXTURE_1D`] .. [`MSL_TEXTURE_CUBE`], with
/// `d` = 1, 2, 3, 3 coordinates; `handles[j]` is lane `j`'s texture; `args` holds `3 * d` rows of four
/// lanes (`args[4 * k + j]`): the `d` coordinates, then their d/dx, then their d/dy, as the scalar
/// entry of the kind takes them; `out` gets four rows of four lanes, r, g, b, a (`out[4 * c + j]`).
/// The built-in [`msl_tex_x4`] makes the four lookups through `table`'s scalar entry of the kind, so
/// a host that replaces only the scalar entries gets its own lookups here too.
pub type MslTexX4Fn =
    unsafe extern "C" fn(*const MslRuntimeTable, u32, *const u32, *const f32, *mut f32);
/// A function of one spectrum giving a float.
pub type MslSpectrumFloatFn = unsafe extern "C" fn(*const MslSpectrum) -> f32;

/// The runtime function table. Generated code receives a pointer to it in its call context
/// and calls every runtime function through it, so JIT code and precompiled libraries need
/// no symbol resolution.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct MslRuntimeTable {
    /// Must be [`METASL_RUNTIME_ABI_VERSION`].
    pub abi_version: u32,
    /// `sizeof(MslRuntimeTable)` of the side that filled the table; callers check it is at
    /// least their own size before using entries.
    pub size: u32,
    /// Passed back as the first argument of the texture functions: the built-in runtime
    /// stores its `MslTextureStore *` here, a host texture system its own state.
    pub host_context: *mut c_void,
    /// `tex1D` lookup.
    pub tex1d: MslTex1dFn,
    /// `tex2D` lookup.
    pub tex2d: MslTex2dFn,
    /// `tex3D` lookup.
    pub tex3d: MslTex3dFn,
    /// `texCUBE` lookup.
    pub tex_cube: MslTexCubeFn,
    /// Level of detail the lookups use for given coordinate derivatives (for cube maps:
    /// derivatives of the face coordinates), clamped to the mip chain.
    pub tex_lod: MslTexLodFn,
    /// `eval_at_wavelength(s, wavelength_nm)`.
    pub spectrum_eval: unsafe extern "C" fn(*const MslSpectrum, f32) -> f32,
    /// `luminance(Spectrum)`.
    pub spectrum_luminance: MslSpectrumFloatFn,
    /// `max_value(Spectrum)`.
    pub spectrum_max_value: MslSpectrumFloatFn,
    /// `min_value(Spectrum)`.
    pub spectrum_min_value: MslSpectrumFloatFn,
    /// `max_value_wavelength(Spectrum)`.
    pub spectrum_max_value_wavelength: MslSpectrumFloatFn,
    /// `min_value_wavelength(Spectrum)`.
    pub spectrum_min_value_wavelength: MslSpectrumFloatFn,
    /// `Spectrum(Color3(r, g, b))` (Smits 1999): `(r, g, b, out)`.
    pub color_to_spectrum: unsafe extern "C" fn(f32, f32, f32, *mut MslSpectrum),
    /// `Color3(Spectrum)` through CIE XYZ: `(s, out)`.
    pub spectrum_to_color: unsafe extern "C" fn(*const MslSpectrum, *mut MslColor3),
    /// `luminance(Color3)`: `(r, g, b)`.
    pub color_luminance: unsafe extern "C" fn(f32, f32, f32) -> f32,
    /// `bsdf_invalid_sample(inout sampled, inout weight)`.
    pub bsdf_invalid_sample: unsafe extern "C" fn(*mut MslFloat3, *mut MslSpectrum) -> u32,
    /// `bsdf_check_type(normal, fixed, sampled, allowed)`: nine floats then the flags.
    pub bsdf_check_type:
        unsafe extern "C" fn(f32, f32, f32, f32, f32, f32, f32, f32, f32, u32) -> u32,
    /// `bsdf_component_sum(pmf, types, len, allowed)`.
    pub bsdf_component_sum: unsafe extern "C" fn(*const f32, *const u32, u32, u32) -> f32,
    /// `bsdf_choose_component(pmf, types, len, inout select, allowed, out norm)`.
    pub bsdf_choose_component:
        unsafe extern "C" fn(*const f32, *const u32, u32, *mut f32, u32, *mut f32) -> i32,
    /// Four lookups of a quad kernel's lanes in one call ([`MslTexX4Fn`]).
    pub tex_x4: MslTexX4Fn,
}

impl MslRuntimeTable {
    /// The built-in runtime sampling `store`. The table borrows `store` through a raw
    /// pointer: keep the store alive and unmoved while the table is in use.
    pub fn builtin(store: &TextureStore) -> MslRuntimeTable {
        MslRuntimeTable::with_host_context(std::ptr::from_ref(store).cast_mut().cast())
    }

    /// The built-in entries with `host_context` set to `ctx`. The built-in texture entries
    /// read `ctx` as a `TextureStore` (or null); a host with its own texture system replaces
    /// them before handing the table out.
    pub fn with_host_context(ctx: *mut c_void) -> MslRuntimeTable {
        MslRuntimeTable {
            abi_version: METASL_RUNTIME_ABI_VERSION,
            size: size_of::<MslRuntimeTable>() as u32,
            host_context: ctx,
            tex1d: msl_tex1d,
            tex2d: msl_tex2d,
            tex3d: msl_tex3d,
            tex_cube: msl_tex_cube,
            tex_lod: msl_tex_lod,
            spectrum_eval: msl_spectrum_eval,
            spectrum_luminance: msl_spectrum_luminance,
            spectrum_max_value: msl_spectrum_max_value,
            spectrum_min_value: msl_spectrum_min_value,
            spectrum_max_value_wavelength: msl_spectrum_max_value_wavelength,
            spectrum_min_value_wavelength: msl_spectrum_min_value_wavelength,
            color_to_spectrum: msl_color_to_spectrum,
            spectrum_to_color: msl_spectrum_to_color,
            color_luminance: msl_color_luminance,
            bsdf_invalid_sample: msl_bsdf_invalid_sample,
            bsdf_check_type: msl_bsdf_check_type,
            bsdf_component_sum: msl_bsdf_component_sum,
            bsdf_choose_component: msl_bsdf_choose_component,
            tex_x4: msl_tex_x4,
        }
    }

    /// Whether the table was filled for this ABI (version and size).
    pub fn is_compatible(&self) -> bool {
        self.abi_version == METASL_RUNTIME_ABI_VERSION
            && self.size as usize >= size_of::<MslRuntimeTable>()
    }
}

/// # Safety
/// `ctx` is null or points to a live `TextureStore`.
unsafe fn store<'a>(ctx: *mut c_void) -> Option<&'a TextureStore> {
    // SAFETY: the caller guarantees `ctx` is null or a live store; `as_ref` maps null to None.
    unsafe { ctx.cast_const().cast::<TextureStore>().as_ref() }
}

/// # Safety
/// `out` is null or valid for a write of `T`.
unsafe fn write<T>(out: *mut T, value: T) {
    if !out.is_null() {
        // SAFETY: non-null and, by the caller's contract, valid and aligned for `T`.
        unsafe { out.write(value) };
    }
}

/// # Safety
/// `s` is null or points to a valid spectrum.
unsafe fn spectrum_in<'a>(s: *const MslSpectrum) -> &'a MslSpectrum {
    const ZERO: MslSpectrum = MslSpectrum::splat(0.0);
    // SAFETY: the caller guarantees `s` is null or valid; null reads as Spectrum(0).
    unsafe { s.as_ref() }.unwrap_or(&ZERO)
}

/// Built-in `tex1D`.
///
/// # Safety
/// `ctx` is null or a live `MslTextureStore *`; `out` is null or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn msl_tex1d(
    ctx: *mut c_void,
    tex: u32,
    s: f32,
    dsdx: f32,
    dsdy: f32,
    out: *mut MslColor,
) {
    // SAFETY: forwarded caller contract.
    let c = unsafe { store(ctx) }.map_or(MslColor::ZERO, |st| {
        st.tex1d(TextureHandle(tex), s, dsdx, dsdy)
    });
    // SAFETY: forwarded caller contract.
    unsafe { write(out, c) };
}

/// Built-in `tex2D`.
///
/// # Safety
/// `ctx` is null or a live `MslTextureStore *`; `out` is null or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn msl_tex2d(
    ctx: *mut c_void,
    tex: u32,
    s: f32,
    t: f32,
    dsdx: f32,
    dtdx: f32,
    dsdy: f32,
    dtdy: f32,
    out: *mut MslColor,
) {
    // SAFETY: forwarded caller contract.
    let c = unsafe { store(ctx) }.map_or(MslColor::ZERO, |st| {
        st.tex2d(TextureHandle(tex), [s, t], [dsdx, dtdx], [dsdy, dtdy])
    });
    // SAFETY: forwarded caller contract.
    unsafe { write(out, c) };
}

/// Built-in `tex3D`.
///
/// # Safety
/// `ctx` is null or a live `MslTextureStore *`; `out` is null or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn msl_tex3d(
    ctx: *mut c_void,
    tex: u32,
    s: f32,
    t: f32,
    r: f32,
    dsdx: f32,
    dtdx: f32,
    drdx: f32,
    dsdy: f32,
    dtdy: f32,
    drdy: f32,
    out: *mut MslColor,
) {
    // SAFETY: forwarded caller contract.
    let c = unsafe { store(ctx) }.map_or(MslColor::ZERO, |st| {
        st.tex3d(
            TextureHandle(tex),
            [s, t, r],
            [dsdx, dtdx, drdx],
            [dsdy, dtdy, drdy],
        )
    });
    // SAFETY: forwarded caller contract.
    unsafe { write(out, c) };
}

/// Built-in `texCUBE`.
///
/// # Safety
/// `ctx` is null or a live `MslTextureStore *`; `out` is null or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn msl_tex_cube(
    ctx: *mut c_void,
    tex: u32,
    x: f32,
    y: f32,
    z: f32,
    dxdx: f32,
    dydx: f32,
    dzdx: f32,
    dxdy: f32,
    dydy: f32,
    dzdy: f32,
    out: *mut MslColor,
) {
    // SAFETY: forwarded caller contract.
    let c = unsafe { store(ctx) }.map_or(MslColor::ZERO, |st| {
        st.tex_cube(
            TextureHandle(tex),
            [x, y, z],
            [dxdx, dydx, dzdx],
            [dxdy, dydy, dzdy],
        )
    });
    // SAFETY: forwarded caller contract.
    unsafe { write(out, c) };
}

/// Built-in four-lane lookup ([`MslTexX4Fn`]): lane after lane through `table`'s scalar entry
/// of `kind`. An unknown `kind` or a null `table` gives `Color(0)` in every lane.
///
/// # Safety
/// `table` is null or a valid table whose texture entries may be called with its `host_context`;
/// `handles` is valid for 4 reads and `args` for `12 * d` (`d` the kind's coordinates) unless
/// `table` is null or `kind` unknown; `out` is null or valid for 16 writes.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn msl_tex_x4(
    table: *const MslRuntimeTable,
    kind: u32,
    handles: *const u32,
    args: *const f32,
    out: *mut f32,
) {
    if out.is_null() {
        return;
    }
    // SAFETY: `out` is non-null and valid for 16 floats (caller contract).
    let out = unsafe { std::slice::from_raw_parts_mut(out, 16) };
    out.fill(0.0);
    // SAFETY: null or valid (caller contract).
    let Some(t) = (unsafe { table.as_ref() }) else {
        return;
    };
    let dims = match kind {
        MSL_TEXTURE_1D => 1,
        MSL_TEXTURE_2D => 2,
        MSL_TEXTURE_3D | MSL_TEXTURE_CUBE => 3,
        _ => return,
    };
    // SAFETY: valid for 4 handles and 12 * dims floats (caller contract, for a known kind).
    let (handles, args) = unsafe {
        (
            std::slice::from_raw_parts(handles, 4),
            std::slice::from_raw_parts(args, 12 * dims),
        )
    };
    let ctx = t.host_context;
    for (j, &tex) in handles.iter().enumerate() {
        let a = |k: usize| args[4 * k + j];
        let mut c = MslColor::ZERO;
        // SAFETY: the table's entries may be called with its host context (caller contract), and `c`
        // is a valid out pointer.
        unsafe {
            match kind {
                MSL_TEXTURE_1D => (t.tex1d)(ctx, tex, a(0), a(1), a(2), &mut c),
                MSL_TEXTURE_2D => (t.tex2d)(ctx, tex, a(0), a(1), a(2), a(3), a(4), a(5), &mut c),
                _ => {
                    // 3D and cube lookups take the same arguments.
                    let f = if kind == MSL_TEXTURE_3D {
                        t.tex3d
                    } else {
                        t.tex_cube
                    };
                    f(
                        ctx,
                        tex,
                        a(0),
                        a(1),
                        a(2),
                        a(3),
                        a(4),
                        a(5),
                        a(6),
                        a(7),
                        a(8),
                        &mut c,
                    )
                }
            }
        }
        for (ch, v) in [c.r, c.g, c.b, c.a].into_iter().enumerate() {
            out[4 * ch + j] = v;
        }
    }
}

/// Built-in level of detail (0 for unbound handles).
///
/// # Safety
/// `ctx` is null or a live `MslTextureStore *`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn msl_tex_lod(
    ctx: *mut c_void,
    tex: u32,
    dsdx: f32,
    dtdx: f32,
    drdx: f32,
    dsdy: f32,
    dtdy: f32,
    drdy: f32,
) -> f32 {
    // SAFETY: forwarded caller contract.
    unsafe { store(ctx) }.map_or(0.0, |st| {
        st.lod(TextureHandle(tex), [dsdx, dtdx, drdx], [dsdy, dtdy, drdy])
    })
}

/// `eval_at_wavelength`.
///
/// # Safety
/// `s` is null or a valid spectrum.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn msl_spectrum_eval(s: *const MslSpectrum, wavelength: f32) -> f32 {
    // SAFETY: forwarded caller contract.
    spectrum::eval_at_wavelength(unsafe { spectrum_in(s) }, wavelength)
}

/// `luminance(Spectrum)`.
///
/// # Safety
/// `s` is null or a valid spectrum.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn msl_spectrum_luminance(s: *const MslSpectrum) -> f32 {
    // SAFETY: forwarded caller contract.
    spectrum::luminance(unsafe { spectrum_in(s) })
}

/// `max_value(Spectrum)`.
///
/// # Safety
/// `s` is null or a valid spectrum.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn msl_spectrum_max_value(s: *const MslSpectrum) -> f32 {
    // SAFETY: forwarded caller contract.
    spectrum::max_value(unsafe { spectrum_in(s) })
}

/// `min_value(Spectrum)`.
///
/// # Safety
/// `s` is null or a valid spectrum.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn msl_spectrum_min_value(s: *const MslSpectrum) -> f32 {
    // SAFETY: forwarded caller contract.
    spectrum::min_value(unsafe { spectrum_in(s) })
}

/// `max_value_wavelength(Spectrum)`.
///
/// # Safety
/// `s` is null or a valid spectrum.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn msl_spectrum_max_value_wavelength(s: *const MslSpectrum) -> f32 {
    // SAFETY: forwarded caller contract.
    spectrum::max_value_wavelength(unsafe { spectrum_in(s) })
}

/// `min_value_wavelength(Spectrum)`.
///
/// # Safety
/// `s` is null or a valid spectrum.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn msl_spectrum_min_value_wavelength(s: *const MslSpectrum) -> f32 {
    // SAFETY: forwarded caller contract.
    spectrum::min_value_wavelength(unsafe { spectrum_in(s) })
}

/// `Spectrum(Color3(r, g, b))` by Smits 1999.
///
/// # Safety
/// `out` is null or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn msl_color_to_spectrum(r: f32, g: f32, b: f32, out: *mut MslSpectrum) {
    // SAFETY: forwarded caller contract.
    unsafe { write(out, spectrum::from_color3(r, g, b)) };
}

/// `Color3(Spectrum)` through CIE XYZ and linear sRGB.
///
/// # Safety
/// `s` is null or a valid spectrum; `out` is null or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn msl_spectrum_to_color(s: *const MslSpectrum, out: *mut MslColor3) {
    // SAFETY: forwarded caller contract.
    unsafe { write(out, spectrum::to_color3(spectrum_in(s))) };
}

/// `luminance(Color3)`: `0.2126 r + 0.7152 g + 0.0722 b`.
#[unsafe(no_mangle)]
pub extern "C" fn msl_color_luminance(r: f32, g: f32, b: f32) -> f32 {
    spectrum::color_luminance(r, g, b)
}

/// `bsdf_invalid_sample`: zeroes `*sampled` and `*weight`, returns 0.
///
/// # Safety
/// Each pointer is null or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn msl_bsdf_invalid_sample(
    sampled: *mut MslFloat3,
    weight: *mut MslSpectrum,
) -> u32 {
    let mut v = MslFloat3::default();
    let mut w = MslSpectrum::splat(0.0);
    let flags = bsdf::bsdf_invalid_sample(&mut v, &mut w);
    // SAFETY: forwarded caller contract.
    unsafe {
        write(sampled, v);
        write(weight, w);
    }
    flags
}

/// `bsdf_check_type(normal, fixed, sampled, allowed)`.
#[unsafe(no_mangle)]
pub extern "C" fn msl_bsdf_check_type(
    nx: f32,
    ny: f32,
    nz: f32,
    fx: f32,
    fy: f32,
    fz: f32,
    sx: f32,
    sy: f32,
    sz: f32,
    allowed: u32,
) -> u32 {
    bsdf::bsdf_check_type([nx, ny, nz], [fx, fy, fz], [sx, sy, sz], allowed)
}

/// # Safety
/// `p` is null or valid for `len` reads.
unsafe fn slice_in<'a, T>(p: *const T, len: u32) -> &'a [T] {
    if p.is_null() || len == 0 {
        &[]
    } else {
        // SAFETY: non-null and valid for `len` elements by the caller's contract.
        unsafe { std::slice::from_raw_parts(p, len as usize) }
    }
}

/// `bsdf_component_sum(pmf, types, len, allowed)`.
///
/// # Safety
/// `pmf` and `types` are null or valid for `len` reads.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn msl_bsdf_component_sum(
    pmf: *const f32,
    types: *const u32,
    len: u32,
    allowed: u32,
) -> f32 {
    // SAFETY: forwarded caller contract.
    unsafe { bsdf::bsdf_component_sum(slice_in(pmf, len), slice_in(types, len), allowed) }
}

/// `bsdf_choose_component(pmf, types, len, inout select, allowed, out norm)`.
///
/// # Safety
/// `pmf` and `types` are null or valid for `len` reads; `select` and `norm` are null or
/// valid for reads and writes.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn msl_bsdf_choose_component(
    pmf: *const f32,
    types: *const u32,
    len: u32,
    select: *mut f32,
    allowed: u32,
    norm: *mut f32,
) -> i32 {
    // SAFETY: forwarded caller contract.
    let (pmf, types) = unsafe { (slice_in(pmf, len), slice_in(types, len)) };
    // SAFETY: `select` is null or valid for reads by the caller's contract.
    let mut sel = unsafe { select.as_ref() }.copied().unwrap_or(0.0);
    let mut n = 0.0;
    let index = bsdf::bsdf_choose_component(pmf, types, &mut sel, allowed, &mut n);
    // SAFETY: forwarded caller contract.
    unsafe {
        write(select, sel);
        write(norm, n);
    }
    index
}

/// Fills `*table` with the built-in runtime sampling `store` (which may be null: every lookup
/// then gives `Color(0)`). Returns 0, or -1 when `table` is null.
///
/// # Safety
/// `table` is null or writable; `store` is null or a store from `msl_texture_store_new` that
/// outlives every use of the table.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn msl_runtime_table_init(
    table: *mut MslRuntimeTable,
    store: *const TextureStore,
) -> i32 {
    if table.is_null() {
        return -1;
    }
    let t = MslRuntimeTable::with_host_context(store.cast_mut().cast());
    // SAFETY: `table` is non-null and writable by the caller's contract.
    unsafe { table.write(t) };
    0
}

/// A new, empty texture store. Free it with `msl_texture_store_free`.
#[unsafe(no_mangle)]
pub extern "C" fn msl_texture_store_new() -> *mut TextureStore {
    Box::into_raw(Box::new(TextureStore::new()))
}

/// Frees a store from `msl_texture_store_new` (null is ignored).
///
/// # Safety
/// `store` is null or from `msl_texture_store_new`, not yet freed, and no table uses it.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn msl_texture_store_free(store: *mut TextureStore) {
    if !store.is_null() {
        // SAFETY: ownership goes back to the Box that `msl_texture_store_new` leaked.
        drop(unsafe { Box::from_raw(store) });
    }
}

/// Appends a directory (NUL-terminated UTF-8) to the store's search path list. Returns 0, or
/// -1 for null arguments or invalid UTF-8.
///
/// # Safety
/// `store` is null or a live store not in use by a sampling thread; `path` is null or a
/// NUL-terminated string.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn msl_texture_store_add_search_path(
    store: *mut TextureStore,
    path: *const c_char,
) -> i32 {
    // SAFETY: forwarded caller contract.
    let (Some(store), Some(path)) = (unsafe { store.as_mut() }, unsafe { c_str(path) }) else {
        return -1;
    };
    store.add_search_path(path);
    0
}

/// # Safety
/// `p` is null or a NUL-terminated string.
unsafe fn c_str<'a>(p: *const c_char) -> Option<&'a str> {
    if p.is_null() {
        return None;
    }
    // SAFETY: non-null and NUL-terminated by the caller's contract.
    unsafe { CStr::from_ptr(p) }.to_str().ok()
}

fn sampler_of(wrap: u32, filter: u32) -> Option<Sampler> {
    Some(Sampler {
        wrap: WrapMode::from_u32(wrap)?,
        filter: FilterMode::from_u32(filter)?,
    })
}

/// Adds a texture from host memory: `width * height * depth` RGBA float texels (layout in the
/// crate docs; a cube map is `width == height`, `depth == 6`). The data is copied. Returns
/// the new handle, or 0 when an argument is invalid.
///
/// # Safety
/// `store` is null or a live store not in use by a sampling thread; `texels` is null or
/// valid for `4 * width * height * depth` float reads.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn msl_texture_store_create(
    store: *mut TextureStore,
    kind: u32,
    width: u32,
    height: u32,
    depth: u32,
    texels: *const f32,
    wrap: u32,
    filter: u32,
) -> u32 {
    // SAFETY: forwarded caller contract.
    let Some(store) = (unsafe { store.as_mut() }) else {
        return 0;
    };
    let (Some(kind), Some(sampler)) = (TextureKind::from_u32(kind), sampler_of(wrap, filter))
    else {
        return 0;
    };
    let (w, h, d) = (width as usize, height as usize, depth as usize);
    let Some(count) = w
        .checked_mul(h)
        .and_then(|n| n.checked_mul(d))
        .and_then(|n| n.checked_mul(4))
    else {
        return 0;
    };
    if texels.is_null() || count == 0 {
        return 0;
    }
    // SAFETY: non-null and valid for `count` reads by the caller's contract.
    let data = unsafe { std::slice::from_raw_parts(texels, count) };
    match Texture::from_rgba32f(kind, w, h, d, data, sampler) {
        Ok(t) => store.insert(t).0,
        Err(_) => 0,
    }
}

/// Loads an image file (name resolved against the search paths) as a texture of `kind`.
/// Returns the handle, or 0 on failure with the message (naming the path) copied into
/// `error` (truncated to `error_len - 1` bytes, NUL-terminated) when `error` is non-null.
///
/// # Safety
/// `store` is null or a live store not in use by a sampling thread; `name` is null or a
/// NUL-terminated string; `error` is null or writable for `error_len` bytes.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn msl_texture_store_load(
    store: *mut TextureStore,
    name: *const c_char,
    kind: u32,
    wrap: u32,
    filter: u32,
    error: *mut c_char,
    error_len: usize,
) -> u32 {
    let result = (|| {
        // SAFETY: forwarded caller contract.
        let store = unsafe { store.as_mut() }.ok_or_else(|| "null texture store".to_owned())?;
        // SAFETY: forwarded caller contract.
        let name =
            unsafe { c_str(name) }.ok_or_else(|| "null or non-UTF-8 texture name".to_owned())?;
        let kind = TextureKind::from_u32(kind).ok_or_else(|| "invalid texture kind".to_owned())?;
        let sampler =
            sampler_of(wrap, filter).ok_or_else(|| "invalid wrap or filter mode".to_owned())?;
        let options = LoadOptions {
            sampler,
            ..LoadOptions::default()
        };
        store.load(name, kind, &options).map_err(|e| e.to_string())
    })();
    match result {
        Ok(h) => h.0,
        Err(msg) => {
            if !error.is_null() && error_len > 0 {
                let n = msg.len().min(error_len - 1);
                // SAFETY: `error` is writable for `error_len > n` bytes by the caller's contract.
                unsafe {
                    std::ptr::copy_nonoverlapping(msg.as_ptr().cast::<c_char>(), error, n);
                    error.add(n).write(0);
                }
            }
            0
        }
    }
}

// Layout guarantees the header documents; a change here is an ABI break.
const _: () = assert!(size_of::<MslColor>() == 16);
const _: () = assert!(size_of::<MslColor3>() == 12);
const _: () = assert!(size_of::<MslFloat3>() == 12);
const _: () = assert!(size_of::<MslSpectrum>() == 4 * METASL_SPECTRUM_SAMPLES);
