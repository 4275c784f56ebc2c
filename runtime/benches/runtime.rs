//! Cost per call of the runtime functions as generated code calls them: through the
//! function table, with arguments that vary between calls.

#![allow(unsafe_code)]

use std::hint::black_box;
use std::time::Duration;

use criterion::{Criterion, criterion_group, criterion_main};
use metasl_runtime::{
    FilterMode, MslColor, MslColor3, MslRuntimeTable, MslSpectrum, Sampler, Texture, TextureKind,
    TextureStore, WrapMode, spectrum,
};

fn texture(filter: FilterMode) -> Texture {
    let n = 256;
    let data: Vec<f32> = (0..n * n * 4)
        .map(|i| ((i * 7919) % 1000) as f32 / 1000.0)
        .collect();
    Texture::from_rgba32f(
        TextureKind::Tex2D,
        n,
        n,
        1,
        &data,
        Sampler {
            wrap: WrapMode::Repeat,
            filter,
        },
    )
    .unwrap()
}

/// Coordinates that walk the texture so lookups do not hit one cache line.
fn coord(i: u32) -> (f32, f32) {
    let k = i.wrapping_mul(2654435761);
    ((k & 0xffff) as f32 / 65536.0, (k >> 16) as f32 / 65536.0)
}

fn textures(c: &mut Criterion) {
    let mut store = TextureStore::new();
    let bilinear = store.insert(texture(FilterMode::Linear));
    let trilinear = store.insert(texture(FilterMode::LinearMipLinear));
    let table = MslRuntimeTable::builtin(&store);
    let mut i = 0u32;
    c.bench_function("tex2d bilinear via table", |b| {
        b.iter(|| {
            i = i.wrapping_add(1);
            let (s, t) = coord(i);
            let mut out = MslColor::ZERO;
            // SAFETY: the table's context is `store`, alive for the whole benchmark.
            unsafe {
                (table.tex2d)(
                    table.host_context,
                    bilinear.0,
                    s,
                    t,
                    0.0,
                    0.0,
                    0.0,
                    0.0,
                    &mut out,
                )
            };
            black_box(out)
        })
    });
    c.bench_function("tex2d bilinear Rust API", |b| {
        b.iter(|| {
            i = i.wrapping_add(1);
            let (s, t) = coord(i);
            black_box(store.tex2d(bilinear, [s, t], [0.0; 2], [0.0; 2]))
        })
    });
    c.bench_function("tex2d trilinear mip (lambda 2.5) via table", |b| {
        let d = 2f32.powf(2.5) / 256.0;
        b.iter(|| {
            i = i.wrapping_add(1);
            let (s, t) = coord(i);
            let mut out = MslColor::ZERO;
            // SAFETY: as above.
            unsafe {
                (table.tex2d)(
                    table.host_context,
                    trilinear.0,
                    s,
                    t,
                    d,
                    0.0,
                    0.0,
                    d,
                    &mut out,
                )
            };
            black_box(out)
        })
    });
    c.bench_function("tex2d unbound via table", |b| {
        b.iter(|| {
            let mut out = MslColor::ZERO;
            // SAFETY: as above.
            unsafe {
                (table.tex2d)(
                    table.host_context,
                    black_box(0),
                    0.5,
                    0.5,
                    0.0,
                    0.0,
                    0.0,
                    0.0,
                    &mut out,
                )
            };
            black_box(out)
        })
    });
}

fn spectra(c: &mut Criterion) {
    let store = TextureStore::new();
    let table = MslRuntimeTable::builtin(&store);
    let s = spectrum::from_color3(0.2, 0.7, 0.4);
    let sp: *const MslSpectrum = &s;
    let mut w = 380.0f32;
    c.bench_function("spectrum eval_at_wavelength", |b| {
        b.iter(|| {
            w = if w > 780.0 { 380.0 } else { w + 3.7 };
            // SAFETY: `sp` points to a live spectrum.
            black_box(unsafe { (table.spectrum_eval)(black_box(sp), w) })
        })
    });
    let float_fns = [
        ("spectrum luminance", table.spectrum_luminance),
        ("spectrum max_value", table.spectrum_max_value),
        ("spectrum min_value", table.spectrum_min_value),
        (
            "spectrum max_value_wavelength",
            table.spectrum_max_value_wavelength,
        ),
        (
            "spectrum min_value_wavelength",
            table.spectrum_min_value_wavelength,
        ),
    ];
    for (name, f) in float_fns {
        c.bench_function(name, |b| {
            // SAFETY: `sp` points to a live spectrum.
            b.iter(|| black_box(unsafe { f(black_box(sp)) }))
        });
    }
    c.bench_function("color to spectrum (Smits)", |b| {
        let mut r = 0.0f32;
        b.iter(|| {
            r = if r > 1.0 { 0.0 } else { r + 0.013 };
            let mut out = MslSpectrum::splat(0.0);
            // SAFETY: `out` is writable.
            unsafe { (table.color_to_spectrum)(r, black_box(0.5), black_box(0.25), &mut out) };
            black_box(out)
        })
    });
    c.bench_function("spectrum to color", |b| {
        b.iter(|| {
            let mut out = MslColor3::default();
            // SAFETY: `sp` points to a live spectrum, `out` is writable.
            unsafe { (table.spectrum_to_color)(black_box(sp), &mut out) };
            black_box(out)
        })
    });
    c.bench_function("color luminance via table", |b| {
        // SAFETY: no pointers involved.
        b.iter(|| {
            black_box(unsafe {
                (table.color_luminance)(black_box(0.2), black_box(0.5), black_box(0.8))
            })
        })
    });
    c.bench_function("color luminance inline", |b| {
        b.iter(|| {
            black_box(spectrum::color_luminance(
                black_box(0.2),
                black_box(0.5),
                black_box(0.8),
            ))
        })
    });
}

fn bsdf(c: &mut Criterion) {
    let store = TextureStore::new();
    let table = MslRuntimeTable::builtin(&store);
    c.bench_function("bsdf_check_type via table", |b| {
        b.iter(|| {
            // SAFETY: no pointers involved.
            black_box(unsafe {
                (table.bsdf_check_type)(
                    0.0,
                    0.0,
                    1.0,
                    0.3,
                    0.1,
                    black_box(0.9),
                    0.2,
                    0.1,
                    black_box(-0.9),
                    63,
                )
            })
        })
    });
    c.bench_function("bsdf_check_type inline", |b| {
        b.iter(|| {
            black_box(metasl_runtime::bsdf::bsdf_check_type(
                [0.0, 0.0, 1.0],
                [0.3, 0.1, black_box(0.9)],
                [0.2, 0.1, black_box(-0.9)],
                63,
            ))
        })
    });
    let pmf = [0.1f32, 0.3, 0.2, 0.4];
    let types = [1u32, 2, 8, 16];
    c.bench_function("bsdf_choose_component (4) via table", |b| {
        let mut sel = 0.0f32;
        b.iter(|| {
            sel = if sel >= 0.99 { 0.0 } else { sel + 0.037 };
            let (mut s, mut norm) = (sel, 0.0f32);
            // SAFETY: the arrays hold 4 elements; `s` and `norm` are writable.
            black_box(unsafe {
                (table.bsdf_choose_component)(
                    pmf.as_ptr(),
                    types.as_ptr(),
                    4,
                    &mut s,
                    black_box(63),
                    &mut norm,
                )
            });
            black_box((s, norm))
        })
    });
}

fn config() -> Criterion {
    Criterion::default()
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2))
}

// The macro generates an undocumented public function.
#[allow(missing_docs)]
mod group {
    use super::*;
    criterion_group! { name = benches; config = config(); targets = textures, spectra, bsdf }
}
criterion_main!(group::benches);
