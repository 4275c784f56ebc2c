//! BSDF helpers exactly as dialect section 7 pins them.
//!
//! `Bsdf_components` is a `u32` bit set. Dot products are evaluated as `x*x' + y*y' + z*z'`
//! left to right in `f32` without fused multiply-add, so generated code that inlines
//! [`bsdf_check_type`] gets bit-identical decisions.

use crate::types::{MslFloat3, MslSpectrum};

/// `bsdf::no_components`.
pub const BSDF_NO_COMPONENTS: u32 = 0;
/// `bsdf::diffuse_reflection`.
pub const BSDF_DIFFUSE_REFLECTION: u32 = 1;
/// `bsdf::glossy_reflection`.
pub const BSDF_GLOSSY_REFLECTION: u32 = 2;
/// `bsdf::specular_reflection`.
pub const BSDF_SPECULAR_REFLECTION: u32 = 4;
/// `bsdf::diffuse_transmission`.
pub const BSDF_DIFFUSE_TRANSMISSION: u32 = 8;
/// `bsdf::glossy_transmission`.
pub const BSDF_GLOSSY_TRANSMISSION: u32 = 16;
/// `bsdf::specular_transmission`.
pub const BSDF_SPECULAR_TRANSMISSION: u32 = 32;
/// `bsdf::reflection` = diffuse | glossy | specular reflection.
pub const BSDF_REFLECTION: u32 = 7;
/// `bsdf::transmission` = diffuse | glossy | specular transmission.
pub const BSDF_TRANSMISSION: u32 = 56;
/// `bsdf::diffuse` = diffuse reflection | diffuse transmission.
pub const BSDF_DIFFUSE: u32 = 9;
/// `bsdf::glossy` = glossy reflection | glossy transmission.
pub const BSDF_GLOSSY: u32 = 18;
/// `bsdf::specular` = specular reflection | specular transmission.
pub const BSDF_SPECULAR: u32 = 36;
/// `bsdf::all_components`.
pub const BSDF_ALL_COMPONENTS: u32 = 63;

/// Largest `f32` below 1: where a rescaled `select` is clamped so it stays in [0, 1).
pub const BELOW_ONE: f32 = 1.0 - f32::EPSILON / 2.0;

/// `bsdf_invalid_sample(inout sampled, inout weight)`: zeroes both, returns `bsdf::no_components`.
pub fn bsdf_invalid_sample(sampled: &mut MslFloat3, weight: &mut MslSpectrum) -> u32 {
    *sampled = MslFloat3::default();
    *weight = MslSpectrum::splat(0.0);
    BSDF_NO_COMPONENTS
}

fn dot(a: [f32; 3], b: [f32; 3]) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// `bsdf_check_type(normal, fixed, sampled, allowed)`: `allowed & bsdf::reflection` when
/// `dot(normal, fixed) > 0` equals `dot(normal, sampled) > 0`, else `allowed & bsdf::transmission`.
pub fn bsdf_check_type(normal: [f32; 3], fixed: [f32; 3], sampled: [f32; 3], allowed: u32) -> u32 {
    if (dot(normal, fixed) > 0.0) == (dot(normal, sampled) > 0.0) {
        allowed & BSDF_REFLECTION
    } else {
        allowed & BSDF_TRANSMISSION
    }
}

/// `bsdf_component_sum(pmf, types, allowed)`: the sum, in index order, of `pmf[i]` over the
/// components with `types[i] & allowed != 0`. Only the first `min(pmf.len(), types.len())`
/// components exist.
pub fn bsdf_component_sum(pmf: &[f32], types: &[u32], allowed: u32) -> f32 {
    let mut sum = 0.0f32;
    for (p, t) in pmf.iter().zip(types) {
        if t & allowed != 0 {
            sum += *p;
        }
    }
    sum
}

/// `bsdf_choose_component(pmf, types, inout select, allowed, out norm)`.
///
/// Sets `norm` to [`bsdf_component_sum`]. If `norm <= 0` (or NaN) returns -1 and leaves
/// `select` alone. Otherwise walks the enabled components accumulating `pmf` in index order
/// and picks the first component with a positive `pmf` whose running sum exceeds
/// `select * norm`; if rounding runs past the end, the last enabled component with a positive
/// `pmf`. `select` becomes `(select * norm - sum before the chosen component) / pmf[chosen]`,
/// clamped into [0, 1) (a NaN gives 0). Returns the chosen index.
pub fn bsdf_choose_component(
    pmf: &[f32],
    types: &[u32],
    select: &mut f32,
    allowed: u32,
    norm: &mut f32,
) -> i32 {
    let total = bsdf_component_sum(pmf, types, allowed);
    *norm = total;
    if total.is_nan() || total <= 0.0 {
        return -1;
    }
    let target = *select * total;
    let mut running = 0.0f32;
    let mut chosen: Option<(usize, f32)> = None;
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
    // `total > 0` guarantees a positive enabled component, so `chosen` is set; the -1 keeps a
    // defined result should a caller hand in negative probabilities that cancel out.
    let Some((index, before)) = chosen else {
        return -1;
    };
    let rescaled = (target - before) / pmf[index];
    *select = if rescaled.is_nan() || rescaled < 0.0 {
        0.0
    } else if rescaled >= 1.0 {
        BELOW_ONE
    } else {
        rescaled
    };
    index as i32
}
