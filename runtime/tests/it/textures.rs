//! Texture sampling, mip levels, wrap modes, cube faces and file loading (only regular files within
//! `MAX_TEXTURE_FILE_BYTES` are read).

use std::path::PathBuf;

use metasl_runtime::texture::load_file;
use metasl_runtime::{
    ColorEncoding, FilterMode, LoadOptions, MAX_TEXTURE_FILE_BYTES, MslColor, Sampler, Texture,
    TextureError, TextureHandle, TextureKind, TextureStore, WrapMode,
};

const Z2: [f32; 2] = [0.0; 2];
const Z3: [f32; 3] = [0.0; 3];

fn sampler(wrap: WrapMode, filter: FilterMode) -> Sampler {
    Sampler { wrap, filter }
}

/// A deterministic, irregular texel value so mip levels differ from each other.
fn value(i: usize, c: usize) -> f32 {
    ((i * 37 + c * 11) % 17) as f32 / 16.0
}

fn texels(n: usize) -> Vec<f32> {
    (0..n)
        .flat_map(|i| (0..4).map(move |c| value(i, c)))
        .collect()
}

fn store_with(t: Texture) -> (TextureStore, TextureHandle) {
    let mut store = TextureStore::new();
    let h = store.insert(t);
    (store, h)
}

fn close(a: MslColor, b: MslColor) -> bool {
    let (a, b) = (a.to_array(), b.to_array());
    a.iter().zip(b).all(|(x, y)| (x - y).abs() <= 1e-6)
}

fn avg(cs: &[MslColor]) -> MslColor {
    let n = cs.len() as f32;
    let mut s = [0.0f32; 4];
    for c in cs {
        for (acc, v) in s.iter_mut().zip(c.to_array()) {
            *acc += v;
        }
    }
    MslColor::from_array(s.map(|v| v / n))
}

#[test]
fn texel_centres_are_exact_and_bilinear_midpoints_average() {
    let (w, h) = (4, 2);
    for filter in [
        FilterMode::Nearest,
        FilterMode::Linear,
        FilterMode::LinearMipLinear,
    ] {
        let t = Texture::from_rgba32f(
            TextureKind::Tex2D,
            w,
            h,
            1,
            &texels(w * h),
            sampler(WrapMode::Repeat, filter),
        )
        .unwrap();
        let (store, handle) = store_with(t);
        let tex = store.get(handle).unwrap();
        for y in 0..h {
            for x in 0..w {
                let s = (x as f32 + 0.5) / w as f32;
                let t = (y as f32 + 0.5) / h as f32;
                assert_eq!(
                    store.tex2d(handle, [s, t], Z2, Z2),
                    tex.texel(0, x, y, 0).unwrap(),
                    "{filter:?} {x},{y}"
                );
            }
        }
    }
    let t = Texture::from_rgba32f(
        TextureKind::Tex2D,
        w,
        h,
        1,
        &texels(w * h),
        Sampler::default(),
    )
    .unwrap();
    let (store, handle) = store_with(t);
    let tex = store.get(handle).unwrap();
    let px = |x, y| tex.texel(0, x, y, 0).unwrap();
    // Halfway between the centres of texels 0 and 1 of row 0, and of all four of a 2x2 block.
    assert!(close(
        store.tex2d(handle, [0.25, 0.25], Z2, Z2),
        avg(&[px(0, 0), px(1, 0)])
    ));
    assert!(close(
        store.tex2d(handle, [0.5, 0.5], Z2, Z2),
        avg(&[px(1, 0), px(2, 0), px(1, 1), px(2, 1)])
    ));
    // A quarter of the way: weights 0.75 / 0.25.
    let q = store.tex2d(handle, [0.1875, 0.25], Z2, Z2);
    let e = MslColor::from_array(std::array::from_fn(|c| {
        0.75 * px(0, 0).to_array()[c] + 0.25 * px(1, 0).to_array()[c]
    }));
    assert!(close(q, e), "{q:?} vs {e:?}");
}

fn ramp_1d(wrap: WrapMode, filter: FilterMode) -> (TextureStore, TextureHandle) {
    let data: Vec<f32> = (0..4).flat_map(|i| [i as f32, 0.0, 0.0, 1.0]).collect();
    store_with(
        Texture::from_rgba32f(TextureKind::Tex1D, 4, 1, 1, &data, sampler(wrap, filter)).unwrap(),
    )
}

fn r1(store: &TextureStore, h: TextureHandle, s: f32) -> f32 {
    store.tex1d(h, s, 0.0, 0.0).r
}

#[test]
fn wrap_modes_at_and_beyond_the_edges() {
    use FilterMode::*;
    use WrapMode::*;
    type Case = (WrapMode, FilterMode, &'static [(f32, f32)]);
    let cases: [Case; 6] = [
        (
            Repeat,
            Nearest,
            &[
                (0.0, 0.0),
                (0.999, 3.0),
                (1.0, 0.0),
                (1.125, 0.0),
                (-0.125, 3.0),
                (2.375, 1.0),
                (-3.875, 0.0),
            ],
        ),
        (
            Clamp,
            Nearest,
            &[
                (0.0, 0.0),
                (1.0, 3.0),
                (1.125, 3.0),
                (-0.125, 0.0),
                (57.0, 3.0),
                (-1e9, 0.0),
            ],
        ),
        (
            Mirror,
            Nearest,
            &[
                (1.125, 3.0),
                (1.375, 2.0),
                (1.875, 0.0),
                (2.125, 0.0),
                (-0.125, 0.0),
                (-0.375, 1.0),
            ],
        ),
        // Linear at the edges: the outer neighbour comes from the wrap mode.
        (
            Repeat,
            Linear,
            &[
                (0.0, 1.5),
                (1.0, 1.5),
                (0.125, 0.0),
                (1.125, 0.0),
                (-0.25, 2.5),
            ],
        ),
        (
            Clamp,
            Linear,
            &[(0.0, 0.0), (1.0, 3.0), (-2.0, 0.0), (3.0, 3.0), (0.5, 1.5)],
        ),
        (
            Mirror,
            Linear,
            &[(0.0, 0.0), (1.0, 3.0), (1.25, 2.5), (-0.25, 0.5)],
        ),
    ];
    for (wrap, filter, points) in cases {
        let (store, h) = ramp_1d(wrap, filter);
        for &(s, want) in points {
            let got = r1(&store, h, s);
            assert!(
                (got - want).abs() < 1e-6,
                "{wrap:?} {filter:?} s={s}: {got}, want {want}"
            );
        }
    }
    // Non-finite coordinates give a defined texel.
    let (store, h) = ramp_1d(Repeat, Linear);
    assert!(r1(&store, h, f32::NAN).is_finite());
    assert!(r1(&store, h, f32::INFINITY).is_finite());
}

#[test]
fn mip_chain_is_built_by_box_filtering() {
    let t = Texture::from_rgba32f(TextureKind::Tex2D, 8, 4, 1, &texels(32), Sampler::default())
        .unwrap();
    assert_eq!(t.levels(), 4);
    assert_eq!(t.level_dims(1), Some([4, 2, 1]));
    assert_eq!(t.level_dims(3), Some([1, 1, 1]));
    let px = |l, x, y| t.texel(l, x, y, 0).unwrap();
    assert!(close(
        px(1, 1, 1),
        avg(&[px(0, 2, 2), px(0, 3, 2), px(0, 2, 3), px(0, 3, 3)])
    ));
    let all: Vec<MslColor> = (0..4)
        .flat_map(|y| (0..8).map(move |x| (x, y)))
        .map(|(x, y)| px(0, x, y))
        .collect();
    assert!(close(px(3, 0, 0), avg(&all)));
    // Odd sizes keep every texel: 3 -> 1 averages all three.
    let data: Vec<f32> = [1.0, 2.0, 6.0].iter().flat_map(|&v| [v, v, v, v]).collect();
    let odd =
        Texture::from_rgba32f(TextureKind::Tex1D, 3, 1, 1, &data, Sampler::default()).unwrap();
    assert_eq!(odd.levels(), 2);
    assert!((odd.texel(1, 0, 0, 0).unwrap().r - 3.0).abs() < 1e-6);
}

#[test]
fn mip_level_follows_the_derivatives() {
    let n = 8;
    let data = texels(n * n);
    for filter in [FilterMode::Nearest, FilterMode::Linear] {
        let (store, h) = store_with(
            Texture::from_rgba32f(
                TextureKind::Tex2D,
                n,
                n,
                1,
                &data,
                sampler(WrapMode::Repeat, filter),
            )
            .unwrap(),
        );
        let tex = store.get(h).unwrap();
        // Texel centre of level 2 (2x2) texel (1, 0), which is a texel centre of no other level
        // except where noted, so nearest and linear agree on each level's value there.
        for (level, d) in [
            (0usize, 1.0f32 / 8.0),
            (1, 2.0 / 8.0),
            (2, 4.0 / 8.0),
            (3, 8.0 / 8.0),
            (3, 100.0),
        ] {
            let ls = tex.level_dims(level).unwrap()[0];
            let (x, y) = (ls - 1, 0);
            let coord = [(x as f32 + 0.5) / ls as f32, (y as f32 + 0.5) / ls as f32];
            let want = tex.texel(level, x, y, 0).unwrap();
            // dx along s, dy along t; the larger footprint decides.
            let got = store.tex2d(h, coord, [d, 0.0], [0.0, d * 0.5]);
            assert!(
                close(got, want),
                "{filter:?} level {level}: {got:?} vs {want:?}"
            );
            let got = store.tex2d(h, coord, [0.0, d * 0.25], [0.0, d]);
            assert!(close(got, want), "{filter:?} level {level} via dy");
        }
    }
    let (store, h) = store_with(
        Texture::from_rgba32f(TextureKind::Tex2D, n, n, 1, &data, Sampler::default()).unwrap(),
    );
    assert_eq!(store.lod(h, [2.0 / 8.0, 0.0, 0.0], Z3), 1.0);
    assert_eq!(
        store.lod(h, [0.0, 3.0 / 8.0, 0.0], [4.0 / 8.0, 0.0, 0.0]),
        2.0
    );
    assert_eq!(store.lod(h, Z3, Z3), 0.0);
    assert_eq!(store.lod(h, [1e6, 0.0, 0.0], Z3), 3.0);
    assert_eq!(store.lod(TextureHandle::UNBOUND, [1.0, 0.0, 0.0], Z3), 0.0);
    // Nearest-level rounding: λ = 0.5 stays on level 0, λ slightly above goes to level 1.
    let tex = store.get(h).unwrap();
    let c = [0.5 / 8.0, 0.5 / 8.0];
    let d = 2f32.powf(0.5) / 8.0;
    assert_eq!(store.tex2d(h, c, [d, 0.0], Z2), store.tex2d(h, c, Z2, Z2));
    let c1 = [0.125, 0.125]; // centre of level-1 texel (0, 0)
    assert!(close(
        store.tex2d(h, c1, [d * 1.01, 0.0], Z2),
        tex.texel(1, 0, 0, 0).unwrap()
    ));
}

#[test]
fn trilinear_mip_blends_two_levels() {
    let n = 8;
    let (store, h) = store_with(
        Texture::from_rgba32f(
            TextureKind::Tex2D,
            n,
            n,
            1,
            &texels(n * n),
            sampler(WrapMode::Repeat, FilterMode::LinearMipLinear),
        )
        .unwrap(),
    );
    let tex = store.get(h).unwrap();
    // (0.375, 0.125) is the centre of level-1 texel (1, 0); on level 2 (2x2) the point is
    // between texel centres, so take that level's bilinear value from a linear-filtered twin.
    let coord = [0.375, 0.125];
    let l1 = tex.texel(1, 1, 0, 0).unwrap();
    let level2_only = Texture::from_rgba32f(
        TextureKind::Tex2D,
        n,
        n,
        1,
        &texels(n * n),
        sampler(WrapMode::Repeat, FilterMode::Linear),
    )
    .unwrap();
    let l2 = level2_only.sample([coord[0], coord[1], 0.0], 2.0);
    let d = 2f32.powf(1.5) / 8.0; // λ = 1.5
    let got = store.tex2d(h, coord, [d, 0.0], Z2);
    assert!(
        close(got, avg(&[l1, l2])),
        "{got:?} vs {:?}",
        avg(&[l1, l2])
    );
    // λ = 1 exactly: level 1 only.
    assert!(close(store.tex2d(h, coord, [2.0 / 8.0, 0.0], Z2), l1));
}

#[test]
fn three_d_textures_interpolate_trilinearly() {
    // r = x + 2y + 4z on a 2x2x2 texture: trilinear interpolation reproduces the linear
    // function between the texel centres.
    let data: Vec<f32> = (0..8)
        .flat_map(|i| {
            [
                (i & 1) as f32 + 2.0 * ((i >> 1) & 1) as f32 + 4.0 * (i >> 2) as f32,
                0.0,
                0.0,
                1.0,
            ]
        })
        .collect();
    let (store, h) = store_with(
        Texture::from_rgba32f(
            TextureKind::Tex3D,
            2,
            2,
            2,
            &data,
            sampler(WrapMode::Clamp, FilterMode::Linear),
        )
        .unwrap(),
    );
    for &(s, t, r) in &[
        (0.5f32, 0.5f32, 0.5f32),
        (0.25, 0.25, 0.25),
        (0.75, 0.75, 0.75),
        (0.3, 0.6, 0.45),
        (0.7, 0.35, 0.6),
    ] {
        let (u, v, w) = (s * 2.0 - 0.5, t * 2.0 - 0.5, r * 2.0 - 0.5);
        let want = u + 2.0 * v + 4.0 * w;
        let got = store.tex3d(h, [s, t, r], Z3, Z3).r;
        assert!((got - want).abs() < 1e-5, "({s},{t},{r}): {got} vs {want}");
    }
    // The default for a 3D texture is linear along all three axes.
    let (store, h) = store_with(
        Texture::from_rgba32f(TextureKind::Tex3D, 2, 2, 2, &data, Sampler::default()).unwrap(),
    );
    assert!((store.tex3d(h, [0.5, 0.5, 0.5], Z3, Z3).r - 3.5).abs() < 1e-6);
    assert_eq!(store.get(h).unwrap().levels(), 2);
}

/// Cube map with 2x2 faces; face `f`, texel (x, y) holds (f, x, y, 1).
fn cube() -> (TextureStore, TextureHandle) {
    let mut data = Vec::new();
    for f in 0..6 {
        for y in 0..2 {
            for x in 0..2 {
                data.extend_from_slice(&[f as f32, x as f32, y as f32, 1.0]);
            }
        }
    }
    store_with(
        Texture::from_rgba32f(
            TextureKind::Cube,
            2,
            2,
            6,
            &data,
            sampler(WrapMode::Repeat, FilterMode::Nearest),
        )
        .unwrap(),
    )
}

#[test]
fn cube_faces_follow_the_opengl_table() {
    let (store, h) = cube();
    // Directions with sc = +0.5, tc = -0.5 on each face, from the OpenGL face table
    // (+X: sc=-rz tc=-ry; -X: sc=+rz tc=-ry; +Y: sc=+rx tc=+rz; -Y: sc=+rx tc=-rz;
    // +Z: sc=+rx tc=-ry; -Z: sc=-rx tc=-ry): s = 0.75, t = 0.25 -> texel (1, 0).
    let dirs = [
        [1.0, 0.5, -0.5],
        [-1.0, 0.5, 0.5],
        [0.5, 1.0, -0.5],
        [0.5, -1.0, 0.5],
        [0.5, 0.5, 1.0],
        [-0.5, 0.5, -1.0],
    ];
    for (face, dir) in dirs.iter().enumerate() {
        let c = store.tex_cube(h, *dir, Z3, Z3);
        assert_eq!(
            c,
            MslColor::new(face as f32, 1.0, 0.0, 1.0),
            "face {face} dir {dir:?}"
        );
        // The opposite quadrant: sc = -0.5, tc = +0.5 -> texel (0, 1).
        let mut other = *dir;
        for (a, v) in other.iter_mut().enumerate() {
            if a != face / 2 {
                *v = -*v;
            }
        }
        assert_eq!(
            store.tex_cube(h, other, Z3, Z3),
            MslColor::new(face as f32, 0.0, 1.0, 1.0),
            "face {face}"
        );
    }
    // The axis directions land on their faces; scale does not matter.
    for (face, axis) in [
        [3.0, 0.0, 0.0],
        [-3.0, 0.0, 0.0],
        [0.0, 2.0, 0.0],
        [0.0, -2.0, 0.0],
        [0.0, 0.0, 0.1],
        [0.0, 0.0, -0.1],
    ]
    .iter()
    .enumerate()
    {
        assert_eq!(store.tex_cube(h, *axis, Z3, Z3).r, face as f32);
    }
    assert_eq!(store.tex_cube(h, Z3, Z3, Z3), MslColor::ZERO);
    assert_eq!(store.tex_cube(h, [f32::NAN, 0.0, 1.0], Z3, Z3).r, 4.0);
    assert_eq!(store.tex_cube(h, [f32::NAN; 3], Z3, Z3), MslColor::ZERO);
}

#[test]
fn cube_lookups_choose_mip_levels_from_direction_derivatives() {
    // 4x4 faces of constant colour per level is not possible to author, so compare against
    // the face's own level-1 texel: face +Z, direction (0, 0, 1) is the face centre.
    let mut data = Vec::new();
    for f in 0..6 {
        for i in 0..16 {
            data.extend_from_slice(&[f as f32, value(i, 1), value(i, 2), 1.0]);
        }
    }
    let (store, h) = store_with(
        Texture::from_rgba32f(
            TextureKind::Cube,
            4,
            4,
            6,
            &data,
            sampler(WrapMode::Clamp, FilterMode::Linear),
        )
        .unwrap(),
    );
    let tex = store.get(h).unwrap();
    // ds/dx = 0.5 * d(rx)/dx at the face centre: d(rx) = 1 gives ds = 0.5, i.e. 2 texels of
    // level 0 per pixel -> λ = 1; level 1 is 2x2 and the centre is its 4-texel average.
    let l1 = avg(&(0..4)
        .map(|i| tex.texel(1, i % 2, i / 2, 4).unwrap())
        .collect::<Vec<_>>());
    let got = store.tex_cube(h, [0.0, 0.0, 1.0], [1.0, 0.0, 0.0], Z3);
    assert!(close(got, l1), "{got:?} vs {l1:?}");
    let l2 = tex.texel(2, 0, 0, 4).unwrap();
    assert!(close(
        store.tex_cube(h, [0.0, 0.0, 1.0], [2.0, 0.0, 0.0], Z3),
        l2
    ));
}

#[test]
fn unbound_and_mismatched_handles_sample_zero() {
    let (store, h) = ramp_1d(WrapMode::Repeat, FilterMode::Linear);
    assert_eq!(
        store.tex2d(TextureHandle::UNBOUND, [0.5, 0.5], Z2, Z2),
        MslColor::ZERO
    );
    assert_eq!(
        store.tex2d(TextureHandle(99), [0.5, 0.5], Z2, Z2),
        MslColor::ZERO
    );
    assert_eq!(store.tex2d(h, [0.5, 0.5], Z2, Z2), MslColor::ZERO);
    assert_eq!(store.tex3d(h, [0.5; 3], Z3, Z3), MslColor::ZERO);
    assert_eq!(store.tex_cube(h, [1.0, 0.0, 0.0], Z3, Z3), MslColor::ZERO);
    assert_ne!(store.tex1d(h, 0.5, 0.0, 0.0), MslColor::ZERO);
}

#[test]
fn bad_dimensions_are_rejected() {
    let s = Sampler::default();
    assert!(Texture::from_rgba32f(TextureKind::Tex2D, 2, 2, 1, &[0.0; 15], s).is_err());
    assert!(Texture::from_rgba32f(TextureKind::Tex2D, 0, 2, 1, &[], s).is_err());
    assert!(Texture::from_rgba32f(TextureKind::Tex1D, 2, 2, 1, &[0.0; 16], s).is_err());
    assert!(Texture::from_rgba32f(TextureKind::Cube, 2, 1, 6, &[0.0; 48], s).is_err());
    assert!(Texture::from_rgba32f(TextureKind::Cube, 2, 2, 1, &[0.0; 16], s).is_err());
}

fn temp_dir(name: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("textures-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn png_written_and_loaded_back() {
    let dir = temp_dir("png");
    let pixels: Vec<u8> = (0..3 * 2 * 4).map(|i| (i * 10 + 5) as u8).collect();
    image::RgbaImage::from_raw(3, 2, pixels.clone())
        .unwrap()
        .save(dir.join("tile.png"))
        .unwrap();

    let mut store = TextureStore::with_search_paths([dir.join("elsewhere"), dir.clone()]);
    let opts = LoadOptions {
        sampler: sampler(WrapMode::Clamp, FilterMode::Nearest),
        ..LoadOptions::default()
    };
    let h = store.load("tile.png", TextureKind::Tex2D, &opts).unwrap();
    assert_ne!(h, TextureHandle::UNBOUND);
    for y in 0..2 {
        for x in 0..3 {
            let c = store.tex2d(h, [(x as f32 + 0.5) / 3.0, (y as f32 + 0.5) / 2.0], Z2, Z2);
            let i = (y * 3 + x) * 4;
            let want =
                MslColor::from_array(std::array::from_fn(|k| f32::from(pixels[i + k]) / 255.0));
            assert_eq!(c, want, "texel {x},{y}");
        }
    }
    // Loading the same file again reuses the texture; other options load it anew.
    assert_eq!(
        store.load("tile.png", TextureKind::Tex2D, &opts).unwrap(),
        h
    );
    let srgb = LoadOptions {
        encoding: ColorEncoding::Srgb,
        ..opts
    };
    let hs = store.load("tile.png", TextureKind::Tex2D, &srgb).unwrap();
    assert_ne!(hs, h);
    let c = store.tex2d(hs, [0.5 / 3.0, 0.25], Z2, Z2);
    let lin = |v: f32| {
        if v <= 0.04045 {
            v / 12.92
        } else {
            ((v + 0.055) / 1.055).powf(2.4)
        }
    };
    assert!((c.g - lin(15.0 / 255.0)).abs() < 1e-6);
    assert_eq!(c.a, 35.0 / 255.0, "alpha is not decoded");
    // A 3x2 image is not a 1D texture, and not a cube strip.
    let err = store
        .load("tile.png", TextureKind::Tex1D, &opts)
        .unwrap_err();
    assert!(err.to_string().contains("tile.png"), "{err}");
    assert!(store.load("tile.png", TextureKind::Cube, &opts).is_err());
}

#[test]
fn exr_floats_load_unchanged() {
    let dir = temp_dir("exr");
    let values: Vec<f32> = vec![0.0, 0.5, 2.5, 1.0, 100.0, -0.25, 0.125, 1.0];
    image::Rgba32FImage::from_raw(2, 1, values.clone())
        .unwrap()
        .save(dir.join("hdr.exr"))
        .unwrap();
    let mut store = TextureStore::new();
    let path = dir.join("hdr.exr");
    let opts = LoadOptions {
        sampler: sampler(WrapMode::Clamp, FilterMode::Nearest),
        encoding: ColorEncoding::Srgb,
        depth: None,
    };
    let h = store
        .load(path.to_str().unwrap(), TextureKind::Tex1D, &opts)
        .unwrap();
    assert_eq!(
        store.tex1d(h, 0.25, 0.0, 0.0).to_array(),
        [0.0, 0.5, 2.5, 1.0]
    );
    assert_eq!(
        store.tex1d(h, 0.75, 0.0, 0.0).to_array(),
        [100.0, -0.25, 0.125, 1.0]
    );
}

#[test]
fn cube_and_3d_files_are_strips() {
    let dir = temp_dir("strips");
    // Vertical cube strip, 1x1 faces: face f has red = 40 f.
    let strip: Vec<u8> = (0..6).flat_map(|f| [40 * f as u8, 0, 0, 255]).collect();
    image::RgbaImage::from_raw(1, 6, strip.clone())
        .unwrap()
        .save(dir.join("cube_v.png"))
        .unwrap();
    image::RgbaImage::from_raw(6, 1, strip)
        .unwrap()
        .save(dir.join("cube_h.png"))
        .unwrap();
    let mut store = TextureStore::with_search_paths([&dir]);
    let opts = LoadOptions::default();
    for name in ["cube_v.png", "cube_h.png"] {
        let h = store.load(name, TextureKind::Cube, &opts).unwrap();
        for (f, dir) in [
            [1.0, 0.0, 0.0],
            [-1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, -1.0, 0.0],
            [0.0, 0.0, 1.0],
            [0.0, 0.0, -1.0],
        ]
        .iter()
        .enumerate()
        {
            assert_eq!(
                store.tex_cube(h, *dir, Z3, Z3).r,
                (40 * f) as f32 / 255.0,
                "{name} face {f}"
            );
        }
    }
    // 2x4 image = two 2x2 slices.
    let vol: Vec<u8> = (0..8).flat_map(|i| [(i * 30) as u8, 0, 0, 255]).collect();
    image::RgbaImage::from_raw(2, 4, vol)
        .unwrap()
        .save(dir.join("vol.png"))
        .unwrap();
    let h = store.load("vol.png", TextureKind::Tex3D, &opts).unwrap();
    assert_eq!(store.get(h).unwrap().dims(), [2, 2, 2]);
    let o = LoadOptions {
        sampler: sampler(WrapMode::Clamp, FilterMode::Nearest),
        ..opts
    };
    let h = store.load("vol.png", TextureKind::Tex3D, &o).unwrap();
    assert_eq!(store.tex3d(h, [0.75, 0.25, 0.75], Z3, Z3).r, 150.0 / 255.0); // x1 y0 z1 = texel 5
}

#[test]
fn failed_loads_name_the_path() {
    let dir = temp_dir("fail");
    let mut store = TextureStore::with_search_paths([dir.join("a"), dir.join("b")]);
    let opts = LoadOptions::default();

    let err = store
        .load("missing.png", TextureKind::Tex2D, &opts)
        .unwrap_err();
    assert!(matches!(err, TextureError::NotFound { .. }));
    let msg = err.to_string();
    assert!(
        msg.contains(&dir.join("a/missing.png").display().to_string()),
        "{msg}"
    );
    assert!(
        msg.contains(&dir.join("b/missing.png").display().to_string()),
        "{msg}"
    );

    let absent = dir.join("nowhere.exr");
    let err = store
        .load(absent.to_str().unwrap(), TextureKind::Tex2D, &opts)
        .unwrap_err();
    assert_eq!(err.path(), Some(absent.as_path()));
    assert!(err.to_string().contains(&absent.display().to_string()));

    let corrupt = dir.join("corrupt.png");
    std::fs::write(&corrupt, b"\x89PNG\r\n\x1a\nthis is not really a png").unwrap();
    let err = store
        .load(corrupt.to_str().unwrap(), TextureKind::Tex2D, &opts)
        .unwrap_err();
    assert!(matches!(err, TextureError::Decode { .. }), "{err:?}");
    assert!(
        err.to_string().contains(&corrupt.display().to_string()),
        "{err}"
    );

    let garbage = dir.join("garbage.jpg");
    std::fs::write(&garbage, [0u8, 1, 2, 3, 4, 5]).unwrap();
    let err = store
        .load(garbage.to_str().unwrap(), TextureKind::Tex2D, &opts)
        .unwrap_err();
    assert!(
        err.to_string().contains(&garbage.display().to_string()),
        "{err}"
    );
    assert!(store.is_empty());
}

/// Runs `f` on a thread and fails the test if it does not finish soon: a FIFO opened without
/// `O_NONBLOCK` would wait for a writer forever, and the test must say so rather than hang.
fn within_seconds<T: Send + 'static>(what: &str, f: impl FnOnce() -> T + Send + 'static) -> T {
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(f());
    });
    rx.recv_timeout(std::time::Duration::from_secs(30))
        .unwrap_or_else(|_| panic!("{what} did not return (blocked?)"))
}

#[test]
fn only_regular_files_within_the_size_limit_are_read() {
    let dir = temp_dir("kinds");
    let fifo = dir.join("pipe.png");
    let _ = std::fs::remove_file(&fifo);
    assert!(
        std::process::Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .unwrap()
            .success()
    );
    // Sparse: as large as claimed without writing the bytes; refused before anything is read.
    let big = dir.join("big.png");
    std::fs::File::create(&big)
        .unwrap()
        .set_len(MAX_TEXTURE_FILE_BYTES + 1)
        .unwrap();
    std::fs::create_dir_all(dir.join("folder.png")).unwrap();

    let cases = [
        (
            PathBuf::from("/dev/zero"),
            "not a regular file (it is a character device)",
        ),
        (fifo, "not a regular file (it is a FIFO)"),
        (
            dir.join("folder.png"),
            "not a regular file (it is a folder)",
        ),
        (big, "file is too large"),
    ];
    for (path, why) in cases {
        // Directly, and by name through a store (which resolves it first).
        let p = path.clone();
        let err = within_seconds("load_file", move || {
            load_file(&p, TextureKind::Tex2D, &LoadOptions::default()).unwrap_err()
        });
        assert!(matches!(err, TextureError::Io { .. }), "{err:?}");
        assert_eq!(err.path(), Some(path.as_path()));
        let msg = err.to_string();
        assert!(
            msg.contains(&path.display().to_string()) && msg.contains(why),
            "{msg}"
        );

        let name = path.to_str().unwrap().to_owned();
        let err = within_seconds("TextureStore::load", move || {
            TextureStore::new()
                .load(&name, TextureKind::Tex2D, &LoadOptions::default())
                .unwrap_err()
        });
        assert!(err.to_string().contains(why), "{err}");
    }
    // A relative name finds the first existing entry: a folder in the first search path is reported,
    // not skipped in favour of a file further on.
    std::fs::create_dir_all(dir.join("first/tile.png")).unwrap();
    std::fs::create_dir_all(dir.join("second")).unwrap();
    image::RgbaImage::from_raw(1, 1, vec![1, 2, 3, 4])
        .unwrap()
        .save(dir.join("second/tile.png"))
        .unwrap();
    let mut store = TextureStore::with_search_paths([dir.join("first"), dir.join("second")]);
    let err = store
        .load("tile.png", TextureKind::Tex2D, &LoadOptions::default())
        .unwrap_err();
    assert!(err.to_string().contains("it is a folder"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// The four-lane entry gives lane `j` what the scalar entry of the kind gives for lane `j`'s handle,
/// coordinates and derivatives, through whatever scalar entries the table holds.
#[test]
#[allow(unsafe_code)] // The C ABI's entries are `unsafe extern "C"`.
fn four_lane_lookups_are_the_scalar_lookups_of_each_lane() {
    use metasl_runtime::MslRuntimeTable;
    use metasl_runtime::abi::{
        MSL_TEXTURE_1D, MSL_TEXTURE_2D, MSL_TEXTURE_3D, MSL_TEXTURE_CUBE, msl_tex_x4,
    };
    let mut store = TextureStore::new();
    let linear = sampler(WrapMode::Repeat, FilterMode::LinearMipLinear);
    let t1 = store
        .insert(Texture::from_rgba32f(TextureKind::Tex1D, 16, 1, 1, &texels(16), linear).unwrap());
    let t2 = store
        .insert(Texture::from_rgba32f(TextureKind::Tex2D, 16, 8, 1, &texels(128), linear).unwrap());
    let t3 = store
        .insert(Texture::from_rgba32f(TextureKind::Tex3D, 4, 4, 4, &texels(64), linear).unwrap());
    let tc = store
        .insert(Texture::from_rgba32f(TextureKind::Cube, 4, 4, 6, &texels(96), linear).unwrap());
    let table = MslRuntimeTable::builtin(&store);
    // Per lane: coordinates and derivatives (minified in some lanes, so levels differ); lane 2 unbound.
    let coord = |j: usize, k: usize| 0.13 + 0.29 * j as f32 - 0.17 * k as f32;
    let deriv = |j: usize, k: usize| [0.0, 0.02, 0.3, 0.9][j] * (1.0 + k as f32);
    for (kind, dims, handle) in [
        (MSL_TEXTURE_1D, 1, t1),
        (MSL_TEXTURE_2D, 2, t2),
        (MSL_TEXTURE_3D, 3, t3),
        (MSL_TEXTURE_CUBE, 3, tc),
    ] {
        let handles = [handle.0, handle.0, 0, handle.0];
        let mut rows = vec![0.0f32; 12 * dims];
        for j in 0..4 {
            for k in 0..dims {
                rows[4 * k + j] = coord(j, k);
                rows[4 * (dims + k) + j] = deriv(j, k);
                rows[4 * (2 * dims + k) + j] = -0.5 * deriv(j, k);
            }
        }
        let mut out = [f32::NAN; 16];
        // SAFETY: the table is the built-in one over a live store; the arrays have the sizes the
        // entry reads and writes.
        unsafe {
            msl_tex_x4(
                &table,
                kind,
                handles.as_ptr(),
                rows.as_ptr(),
                out.as_mut_ptr(),
            )
        };
        for j in 0..4 {
            let h = TextureHandle(handles[j]);
            let c: Vec<f32> = (0..dims).map(|k| coord(j, k)).collect();
            let dx: Vec<f32> = (0..dims).map(|k| deriv(j, k)).collect();
            let dy: Vec<f32> = (0..dims).map(|k| -0.5 * deriv(j, k)).collect();
            let want = match kind {
                MSL_TEXTURE_1D => store.tex1d(h, c[0], dx[0], dy[0]),
                MSL_TEXTURE_2D => store.tex2d(h, [c[0], c[1]], [dx[0], dx[1]], [dy[0], dy[1]]),
                MSL_TEXTURE_3D => store.tex3d(
                    h,
                    [c[0], c[1], c[2]],
                    [dx[0], dx[1], dx[2]],
                    [dy[0], dy[1], dy[2]],
                ),
                _ => store.tex_cube(
                    h,
                    [c[0], c[1], c[2]],
                    [dx[0], dx[1], dx[2]],
                    [dy[0], dy[1], dy[2]],
                ),
            };
            let got = [out[j], out[4 + j], out[8 + j], out[12 + j]];
            assert_eq!(got, want.to_array(), "kind {kind} lane {j}");
        }
    }

    // A host that replaces only the scalar entry gets its own lookups through the four-lane one.
    unsafe extern "C" fn host_tex2d(
        _ctx: *mut std::ffi::c_void,
        tex: u32,
        s: f32,
        t: f32,
        _dsdx: f32,
        _dtdx: f32,
        _dsdy: f32,
        _dtdy: f32,
        out: *mut MslColor,
    ) {
        // SAFETY: the caller passes a valid out pointer.
        unsafe { out.write(MslColor::new(tex as f32, s, t, 1.0)) };
    }
    let mut host = MslRuntimeTable::with_host_context(std::ptr::null_mut());
    host.tex2d = host_tex2d;
    let rows: [f32; 24] = std::array::from_fn(|i| i as f32);
    let mut out = [0.0f32; 16];
    // SAFETY: the host's entry accepts any context; the arrays have the sizes the entry uses.
    unsafe {
        msl_tex_x4(
            &host,
            MSL_TEXTURE_2D,
            [5, 6, 7, 8].as_ptr(),
            rows.as_ptr(),
            out.as_mut_ptr(),
        )
    };
    assert_eq!(
        out,
        [
            5.0, 6.0, 7.0, 8.0, 0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 1.0, 1.0, 1.0, 1.0
        ]
    );

    // An unknown kind or a null table gives zeros; a null out pointer is a no-op.
    let mut out = [1.0f32; 16];
    // SAFETY: as above; the unknown kind and the null table read nothing.
    unsafe {
        msl_tex_x4(
            &table,
            99,
            std::ptr::null(),
            std::ptr::null(),
            out.as_mut_ptr(),
        );
        assert_eq!(out, [0.0; 16]);
        out = [1.0; 16];
        msl_tex_x4(
            std::ptr::null(),
            MSL_TEXTURE_2D,
            std::ptr::null(),
            std::ptr::null(),
            out.as_mut_ptr(),
        );
        assert_eq!(out, [0.0; 16]);
        msl_tex_x4(
            &table,
            MSL_TEXTURE_2D,
            std::ptr::null(),
            std::ptr::null(),
            std::ptr::null_mut(),
        );
    }
}
