//! The benchmark shaders' side that is not MetaSL: the shading points, the MetaSL library semantics
//! written out in Rust with glam, each shader's native reference and inputs, and how each writes its
//! state into a `StateBlock` (single-point calls) or a `StateBatch` (quad kernels). The native functions
//! are `#[inline(always)]`, so the host-feature loop of the harness compiles them with the host's
//! features.

// `!(a > b)` is deliberate here: it is true for NaN, as the dialect's formulas need.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use crate::N;
use glam::{Vec3, Vec4};
use metasl::jit::StateVar;
use metasl::{StateBatch, StateBlock};

// ---------------------------------------------------------------------------------------------------
// Inputs
// ---------------------------------------------------------------------------------------------------

/// One shading point: everything any of the shaders reads from the state.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Point {
    pub(crate) normal: [f32; 3],
    pub(crate) direction: [f32; 3],
    pub(crate) position: [f32; 3],
    /// Texture coordinate 0; for the BSDF shader `x`, `y` are random numbers and `z` a component mask.
    pub(crate) uv: [f32; 4],
}

/// The points' state as a renderer's batch holds it, one array per state variable (structure of
/// arrays), for [`StateBatch`]'s bulk setters.
pub(crate) struct SoaPoints {
    pub(crate) normal: Vec<f32>,
    pub(crate) direction: Vec<f32>,
    pub(crate) position: Vec<f32>,
    pub(crate) uv: Vec<[f32; 4]>,
}

impl SoaPoints {
    pub(crate) fn new(pts: &[Point]) -> SoaPoints {
        SoaPoints {
            normal: pts.iter().flat_map(|p| p.normal).collect(),
            direction: pts.iter().flat_map(|p| p.direction).collect(),
            position: pts.iter().flat_map(|p| p.position).collect(),
            uv: pts.iter().map(|p| p.uv).collect(),
        }
    }
}

/// A deterministic, irregular set of points: normals over the upper hemisphere (not unit length, so
/// `normalize` does work), view directions towards the surface, positions in a cube, coordinates in
/// the unit square jittered off the pattern edges.
pub(crate) fn points() -> Vec<Point> {
    let mut seed = 0x2545_f491_u32;
    let mut rnd = move || {
        seed ^= seed << 13;
        seed ^= seed >> 17;
        seed ^= seed << 5;
        (seed >> 8) as f32 / 16_777_216.0
    };
    (0..N)
        .map(|i| {
            let (a, b) = (i % 32, i / 32);
            let theta = (a as f32 + rnd()) / 32.0 * 1.45;
            let phi = (b as f32 + rnd()) / (N / 32) as f32 * std::f32::consts::TAU;
            let len = 0.5 + rnd();
            let normal = [
                len * theta.sin() * phi.cos(),
                len * theta.sin() * phi.sin(),
                len * theta.cos(),
            ];
            let vt = rnd() * 1.3;
            let vp = rnd() * std::f32::consts::TAU;
            let direction = [-vt.sin() * vp.cos(), -vt.sin() * vp.sin(), -vt.cos()];
            let position = [2.0 * rnd() - 1.0, 2.0 * rnd() - 1.0, 2.0 * rnd() - 1.0];
            let uv = [rnd(), rnd(), (i % 8) as f32, 0.0];
            Point {
                normal,
                direction,
                position,
                uv,
            }
        })
        .collect()
}

// ---------------------------------------------------------------------------------------------------
// MetaSL library semantics (dialect section 5), written out so the native code computes the same thing
// ---------------------------------------------------------------------------------------------------

#[inline(always)]
pub(crate) fn min_h(a: f32, b: f32) -> f32 {
    if a < b { a } else { b }
}
#[inline(always)]
pub(crate) fn max_h(a: f32, b: f32) -> f32 {
    if a > b { a } else { b }
}
#[inline(always)]
pub(crate) fn saturate(x: f32) -> f32 {
    min_h(max_h(x, 0.0), 1.0)
}
#[inline(always)]
pub(crate) fn normalize(v: Vec3) -> Vec3 {
    let l = v.dot(v).sqrt();
    if l == 0.0 { v } else { v / l }
}
#[inline(always)]
pub(crate) fn reflect(i: Vec3, n: Vec3) -> Vec3 {
    i - 2.0 * n.dot(i) * n
}
#[inline(always)]
pub(crate) fn lerp(a: f32, b: f32, x: f32) -> f32 {
    a * (1.0 - x) + b * x
}
#[inline(always)]
pub(crate) fn lerp3(a: Vec3, b: Vec3, x: f32) -> Vec3 {
    a * (1.0 - x) + b * x
}
#[inline(always)]
pub(crate) fn frac(x: f32) -> f32 {
    x - x.floor()
}
#[inline(always)]
pub(crate) fn smoothstep(a: f32, b: f32, x: f32) -> f32 {
    let t = saturate((x - a) / (b - a));
    t * t * (3.0 - 2.0 * t)
}
#[inline(always)]
pub(crate) fn luminance(c: Vec3) -> f32 {
    0.2126 * c.x + 0.7152 * c.y + 0.0722 * c.z
}

// ---------------------------------------------------------------------------------------------------
// 1. Phong / Blinn-Phong surface
// ---------------------------------------------------------------------------------------------------

pub(crate) const PHONG_SRC: &str = include_str!("../shaders/phong.msl");

pub(crate) struct PhongInputs {
    diffuse_color: Vec3,
    specular_color: Vec3,
    shininess: f32,
    ior: f32,
    light_direction: Vec3,
}

pub(crate) const PHONG: PhongInputs = PhongInputs {
    diffuse_color: Vec3::new(0.8, 0.3, 0.2),
    specular_color: Vec3::new(1.0, 0.95, 0.9),
    shininess: 40.0,
    ior: 1.5,
    light_direction: Vec3::new(0.3, 0.8, 0.52),
};

#[inline(always)]
pub(crate) fn phong_native(s: &PhongInputs, p: &Point) -> [f32; 4] {
    let schlick = |cos_theta: f32| {
        let mut r0 = (s.ior - 1.0) / (s.ior + 1.0);
        r0 = r0 * r0;
        r0 + (1.0 - r0) * (1.0 - saturate(cos_theta)).powf(5.0)
    };
    let n = normalize(Vec3::from(p.normal));
    let l = normalize(s.light_direction);
    let v = -normalize(Vec3::from(p.direction));
    let ndotl = saturate(n.dot(l));
    let r = reflect(-l, n);
    let phong = saturate(r.dot(v)).powf(s.shininess);
    let h = normalize(l + v);
    let blinn = saturate(n.dot(h)).powf(4.0 * s.shininess);
    let spec = if ndotl > 0.0 {
        0.5 * (phong + blinn) * schlick(h.dot(v))
    } else {
        0.0
    };
    let c = s.diffuse_color * ndotl + s.specular_color * spec;
    [c.x, c.y, c.z, 1.0]
}

pub(crate) fn phong_state(st: &mut StateBlock, p: &Point) {
    st.set_float3(StateVar::Normal, p.normal);
    st.set_float3(StateVar::Direction, p.direction);
}

pub(crate) fn phong_batch(b: &mut StateBatch, p: &SoaPoints) {
    b.set_floats_all(StateVar::Normal, &p.normal)
        .expect("points");
    b.set_floats_all(StateVar::Direction, &p.direction)
        .expect("points");
}

// ---------------------------------------------------------------------------------------------------
// 2. Marble: integer-hash value noise, fbm with a sin/cos domain warp per octave, sin/pow/exp/log tone
// ---------------------------------------------------------------------------------------------------

pub(crate) const MARBLE_SRC: &str = include_str!("../shaders/marble.msl");

pub(crate) struct MarbleInputs {
    base_color: Vec3,
    vein_color: Vec3,
    scale: f32,
    octaves: i32,
    turbulence_amount: f32,
    vein_sharpness: f32,
}

pub(crate) const MARBLE: MarbleInputs = MarbleInputs {
    base_color: Vec3::new(0.92, 0.9, 0.85),
    vein_color: Vec3::new(0.25, 0.22, 0.3),
    scale: 3.0,
    octaves: 5,
    turbulence_amount: 6.0,
    vein_sharpness: 3.0,
};

#[inline(always)]
pub(crate) fn hash3i(x: i32, y: i32, z: i32) -> i32 {
    let mut h = x.wrapping_mul(73856093) ^ y.wrapping_mul(19349663) ^ z.wrapping_mul(83492791);
    h = (h ^ (h >> 13)).wrapping_mul(1274126177);
    h ^ (h >> 16)
}

#[inline(always)]
pub(crate) fn lattice(c: Vec3) -> f32 {
    let h = hash3i(c.x as i32, c.y as i32, c.z as i32);
    (h & 0xFFFFFF) as f32 / 16777216.0
}

#[inline(always)]
pub(crate) fn value_noise(p: Vec3) -> f32 {
    let i = p.floor();
    let f = p - i;
    let u = f * f * (3.0 - 2.0 * f);
    let n000 = lattice(i);
    let n100 = lattice(i + Vec3::new(1.0, 0.0, 0.0));
    let n010 = lattice(i + Vec3::new(0.0, 1.0, 0.0));
    let n110 = lattice(i + Vec3::new(1.0, 1.0, 0.0));
    let n001 = lattice(i + Vec3::new(0.0, 0.0, 1.0));
    let n101 = lattice(i + Vec3::new(1.0, 0.0, 1.0));
    let n011 = lattice(i + Vec3::new(0.0, 1.0, 1.0));
    let n111 = lattice(i + Vec3::new(1.0, 1.0, 1.0));
    let x00 = lerp(n000, n100, u.x);
    let x10 = lerp(n010, n110, u.x);
    let x01 = lerp(n001, n101, u.x);
    let x11 = lerp(n011, n111, u.x);
    lerp(lerp(x00, x10, u.y), lerp(x01, x11, u.y), u.z)
}

#[inline(always)]
pub(crate) fn fbm(p: Vec3, octaves: i32) -> f32 {
    let mut sum = 0.0;
    let mut amplitude = 0.5;
    let mut q = p;
    for _ in 0..octaves {
        sum += amplitude * value_noise(q);
        let warp = Vec3::new((q.y * 1.7).sin(), (q.z * 1.3).cos(), (q.x * 2.1).sin());
        q = q * 2.03 + warp * 0.35;
        amplitude *= 0.5;
    }
    sum
}

#[inline(always)]
pub(crate) fn marble_native(s: &MarbleInputs, pt: &Point) -> [f32; 4] {
    let p = Vec3::from(pt.position) * s.scale;
    let t = fbm(p, s.octaves);
    let mut veins = 0.5 + 0.5 * (p.x * 2.0 + s.turbulence_amount * t).sin();
    veins = veins.powf(s.vein_sharpness);
    let fade = (-1.5 * t).exp();
    let tone = (1.0 + 4.0 * veins).ln() / 5.0f32.ln();
    let c = lerp3(s.vein_color, s.base_color, tone) * (0.75 + 0.25 * fade);
    [c.x, c.y, c.z, 1.0]
}

pub(crate) fn marble_state(st: &mut StateBlock, p: &Point) {
    st.set_float3(StateVar::Position, p.position);
}

pub(crate) fn marble_batch(b: &mut StateBatch, p: &SoaPoints) {
    b.set_floats_all(StateVar::Position, &p.position)
        .expect("points");
}

// ---------------------------------------------------------------------------------------------------
// 3. Tiles: multi-level checker (for loop, fmod, if) under a running-bond brick pattern (frac, ||)
// ---------------------------------------------------------------------------------------------------

pub(crate) const TILES_SRC: &str = include_str!("../shaders/tiles.msl");

pub(crate) struct TilesInputs {
    color_a: Vec3,
    color_b: Vec3,
    mortar_color: Vec3,
    brick_width: f32,
    brick_height: f32,
    mortar: f32,
    levels: i32,
}

pub(crate) const TILES: TilesInputs = TilesInputs {
    color_a: Vec3::new(0.9, 0.85, 0.8),
    color_b: Vec3::new(0.2, 0.25, 0.3),
    mortar_color: Vec3::new(0.55, 0.55, 0.5),
    brick_width: 0.125,
    brick_height: 0.05,
    mortar: 0.006,
    levels: 4,
};

#[inline(always)]
pub(crate) fn tiles_native(s: &TilesInputs, p: &Point) -> [f32; 4] {
    let (ux, uy) = (p.uv[0], p.uv[1]);
    let mut check = 0.0f32;
    let mut w = 0.5f32;
    let mut freq = 2.0f32;
    for _ in 0..s.levels {
        let (sx, sy) = (ux * freq, uy * freq);
        let mut parity = (sx.floor() + sy.floor()) % 2.0;
        if parity < 0.0 {
            parity += 2.0;
        }
        if parity >= 1.0 {
            check += w;
        } else {
            check -= 0.5 * w;
        }
        w *= 0.5;
        freq *= 2.0;
    }
    let row = (uy / s.brick_height).floor();
    let mut u = ux / s.brick_width;
    if row.abs() % 2.0 >= 1.0 {
        u += 0.5;
    }
    let su = frac(u) * s.brick_width;
    let sv = frac(uy / s.brick_height) * s.brick_height;
    let (c, alpha) = if su < s.mortar || sv < s.mortar || su > s.brick_width - s.mortar {
        (s.mortar_color, 0.0)
    } else {
        let edge = min_h(
            min_h(su, s.brick_width - su),
            min_h(sv, s.brick_height - sv),
        );
        (
            lerp3(s.color_b, s.color_a, saturate(0.5 + check))
                * (0.8 + 0.2 * smoothstep(0.0, 4.0 * s.mortar, edge)),
            1.0,
        )
    };
    [c.x, c.y, c.z, alpha]
}

pub(crate) fn tiles_state(st: &mut StateBlock, p: &Point) {
    st.set_texture_coordinate(0, p.uv);
}

pub(crate) fn tiles_batch(b: &mut StateBatch, p: &SoaPoints) {
    b.set_texture_coordinates(0, &p.uv).expect("points");
}

// ---------------------------------------------------------------------------------------------------
// 4. BSDF component selection: pmf and Bsdf_components arrays, bsdf_choose_component, bsdf_component_sum
// ---------------------------------------------------------------------------------------------------

pub(crate) const BSDF_SRC: &str = include_str!("../shaders/bsdf_select.msl");

/// `Bsdf_components` flags (dialect section 7).
mod bsdf {
    pub const NO_COMPONENTS: u32 = 0;
    pub const DIFFUSE_REFLECTION: u32 = 1;
    pub const GLOSSY_REFLECTION: u32 = 2;
    pub const SPECULAR_REFLECTION: u32 = 4;
    pub const DIFFUSE_TRANSMISSION: u32 = 8;
    pub const REFLECTION: u32 = 7;
    pub const TRANSMISSION: u32 = 56;
    pub const DIFFUSE: u32 = 9;
    pub const GLOSSY: u32 = 18;
    pub const SPECULAR: u32 = 36;
}

/// Dialect section 7: sum of `pmf[i]` with `(types[i] & allowed) != 0`.
///
/// This and `bsdf_choose_component` restate `metasl_runtime::bsdf` on purpose: the native reference is
/// what a hand-written Rust shader would be, inlined and folded by LLVM, which a call into the runtime
/// crate (not inlinable across crates without LTO) would not be. The JIT-against-native check before
/// timing makes the two agree.
#[inline(always)]
pub(crate) fn bsdf_component_sum(pmf: &[f32], types: &[u32], allowed: u32) -> f32 {
    let mut sum = 0.0;
    for (p, t) in pmf.iter().zip(types) {
        if t & allowed != 0 {
            sum += *p;
        }
    }
    sum
}

/// Dialect section 7: norm = the component sum; -1 when it is not positive; otherwise the first
/// enabled component whose running sum exceeds `select * norm` (the last enabled positive one if
/// rounding runs past the end), with `select` rescaled into [0, 1) within that component.
#[inline(always)]
pub(crate) fn bsdf_choose_component(
    pmf: &[f32],
    types: &[u32],
    select: &mut f32,
    allowed: u32,
    norm: &mut f32,
) -> i32 {
    let total = bsdf_component_sum(pmf, types, allowed);
    *norm = total;
    if !(total > 0.0) {
        return -1;
    }
    let target = *select * total;
    let mut running = 0.0f32;
    let mut chosen = None;
    for (i, (p, t)) in pmf.iter().zip(types).enumerate() {
        if t & allowed == 0 {
            continue;
        }
        let before = running;
        running += *p;
        if *p > 0.0 {
            chosen = Some((i, before));
            if running > target {
                break;
            }
        }
    }
    let Some((i, before)) = chosen else {
        return -1;
    };
    let r = (target - before) / pmf[i];
    *select = if !(r >= 0.0) {
        0.0
    } else if r >= 1.0 {
        1.0 - f32::EPSILON / 2.0 // the largest float below 1
    } else {
        r
    };
    i as i32
}

pub(crate) struct BsdfInputs {
    diffuse_color: Vec3,
    glossy_color: Vec3,
    transmission_color: Vec3,
    ior: f32,
}

pub(crate) const BSDF: BsdfInputs = BsdfInputs {
    diffuse_color: Vec3::new(0.6, 0.5, 0.4),
    glossy_color: Vec3::new(0.2, 0.2, 0.25),
    transmission_color: Vec3::new(0.3, 0.4, 0.3),
    ior: 1.45,
};

#[inline(always)]
pub(crate) fn bsdf_native(s: &BsdfInputs, p: &Point) -> [f32; 6] {
    let xi = Vec4::from(p.uv);
    let cos_theta = normalize(Vec3::from(p.normal)).dot(-Vec3::from(p.direction));
    let mut r0 = (s.ior - 1.0) / (s.ior + 1.0);
    r0 = r0 * r0;
    let fr = r0 + (1.0 - r0) * (1.0 - saturate(cos_theta)).powf(5.0);
    let pmf = [
        luminance(s.diffuse_color) * (1.0 - fr),
        luminance(s.glossy_color) * (1.0 - fr) + 0.25 * fr,
        fr * xi.y,
        luminance(s.transmission_color) * (1.0 - fr),
    ];
    let types = [
        bsdf::DIFFUSE_REFLECTION,
        bsdf::GLOSSY_REFLECTION,
        bsdf::SPECULAR_REFLECTION,
        bsdf::DIFFUSE_TRANSMISSION,
    ];
    let mask = xi.z as i32;
    let mut allowed = bsdf::NO_COMPONENTS;
    if mask & 1 != 0 {
        allowed |= bsdf::DIFFUSE;
    }
    if mask & 2 != 0 {
        allowed |= bsdf::GLOSSY;
    }
    if mask & 4 != 0 {
        allowed |= bsdf::SPECULAR;
    }
    let mut select = xi.x;
    let mut norm = 0.0;
    let k = bsdf_choose_component(&pmf, &types, &mut select, allowed, &mut norm);
    [
        k as f32,
        select,
        norm,
        0.0,
        bsdf_component_sum(&pmf, &types, allowed & bsdf::REFLECTION),
        bsdf_component_sum(&pmf, &types, allowed & bsdf::TRANSMISSION),
    ]
}

pub(crate) fn bsdf_state(st: &mut StateBlock, p: &Point) {
    st.set_float3(StateVar::Normal, p.normal);
    st.set_float3(StateVar::Direction, p.direction);
    st.set_texture_coordinate(0, p.uv);
}

pub(crate) fn bsdf_batch(b: &mut StateBatch, p: &SoaPoints) {
    phong_batch(b, p);
    b.set_texture_coordinates(0, &p.uv).expect("points");
}

// ---------------------------------------------------------------------------------------------------
// Call overhead: an (almost) empty shader and an identity global function
// ---------------------------------------------------------------------------------------------------

pub(crate) const EMPTY_SRC: &str = include_str!("../shaders/empty.msl");
