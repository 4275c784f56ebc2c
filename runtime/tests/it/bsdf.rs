//! BSDF helpers against dialect section 7.

use metasl_runtime::bsdf::*;
use metasl_runtime::{MslFloat3, MslSpectrum};

#[test]
fn flag_values_are_the_dialect_ones() {
    assert_eq!(
        [
            BSDF_NO_COMPONENTS,
            BSDF_DIFFUSE_REFLECTION,
            BSDF_GLOSSY_REFLECTION,
            BSDF_SPECULAR_REFLECTION,
            BSDF_DIFFUSE_TRANSMISSION,
            BSDF_GLOSSY_TRANSMISSION,
            BSDF_SPECULAR_TRANSMISSION
        ],
        [0, 1, 2, 4, 8, 16, 32]
    );
    assert_eq!(BSDF_REFLECTION, 1 | 2 | 4);
    assert_eq!(BSDF_TRANSMISSION, 8 | 16 | 32);
    assert_eq!(
        [
            BSDF_DIFFUSE,
            BSDF_GLOSSY,
            BSDF_SPECULAR,
            BSDF_ALL_COMPONENTS
        ],
        [9, 18, 36, 63]
    );
}

#[test]
fn invalid_sample_zeroes_both() {
    let mut v = MslFloat3 {
        x: 1.0,
        y: -2.0,
        z: 3.0,
    };
    let mut w = MslSpectrum::splat(0.7);
    assert_eq!(bsdf_invalid_sample(&mut v, &mut w), BSDF_NO_COMPONENTS);
    assert_eq!(v, MslFloat3::default());
    assert_eq!(w, MslSpectrum::splat(0.0));
}

#[test]
fn check_type_splits_reflection_and_transmission() {
    let n = [0.0, 0.0, 1.0];
    let up = [0.3, 0.1, 0.9];
    let down = [0.3, 0.1, -0.9];
    assert_eq!(
        bsdf_check_type(n, up, up, BSDF_ALL_COMPONENTS),
        BSDF_REFLECTION
    );
    assert_eq!(
        bsdf_check_type(n, down, down, BSDF_ALL_COMPONENTS),
        BSDF_REFLECTION
    );
    assert_eq!(
        bsdf_check_type(n, up, down, BSDF_ALL_COMPONENTS),
        BSDF_TRANSMISSION
    );
    assert_eq!(
        bsdf_check_type(n, down, up, BSDF_ALL_COMPONENTS),
        BSDF_TRANSMISSION
    );
    assert_eq!(
        bsdf_check_type(n, up, up, BSDF_GLOSSY),
        BSDF_GLOSSY_REFLECTION
    );
    assert_eq!(
        bsdf_check_type(n, up, down, BSDF_GLOSSY),
        BSDF_GLOSSY_TRANSMISSION
    );
    assert_eq!(
        bsdf_check_type(n, up, down, BSDF_REFLECTION),
        BSDF_NO_COMPONENTS
    );
    // dot == 0 is not "> 0": a grazing fixed direction is on the lower side.
    let grazing = [1.0, 0.0, 0.0];
    assert_eq!(
        bsdf_check_type(n, grazing, down, BSDF_ALL_COMPONENTS),
        BSDF_REFLECTION
    );
    assert_eq!(
        bsdf_check_type(n, grazing, up, BSDF_ALL_COMPONENTS),
        BSDF_TRANSMISSION
    );
}

const TYPES: [u32; 4] = [
    BSDF_DIFFUSE_REFLECTION,
    BSDF_GLOSSY_REFLECTION,
    BSDF_SPECULAR_TRANSMISSION,
    BSDF_GLOSSY_TRANSMISSION,
];

#[test]
fn component_sum_adds_enabled_components() {
    let pmf = [0.1, 0.2, 0.3, 0.4];
    assert_eq!(
        bsdf_component_sum(&pmf, &TYPES, BSDF_ALL_COMPONENTS),
        0.1 + 0.2 + 0.3 + 0.4
    );
    assert_eq!(bsdf_component_sum(&pmf, &TYPES, BSDF_GLOSSY), 0.2 + 0.4);
    assert_eq!(
        bsdf_component_sum(&pmf, &TYPES, BSDF_TRANSMISSION),
        0.3 + 0.4
    );
    assert_eq!(bsdf_component_sum(&pmf, &TYPES, BSDF_NO_COMPONENTS), 0.0);
    assert_eq!(bsdf_component_sum(&[], &[], BSDF_ALL_COMPONENTS), 0.0);
}

fn choose(pmf: &[f32], select: f32, allowed: u32) -> (i32, f32, f32) {
    let mut s = select;
    let mut norm = f32::NAN;
    let i = bsdf_choose_component(pmf, &TYPES[..pmf.len()], &mut s, allowed, &mut norm);
    (i, s, norm)
}

#[test]
fn choose_component_walks_the_running_sum() {
    let pmf = [0.25, 0.25, 0.5, 1.0];
    // norm = 2; select * norm = 0.125 -> first, 0.375 -> second, 0.75 -> third, 1.75 -> fourth.
    assert_eq!(choose(&pmf, 0.0625, BSDF_ALL_COMPONENTS), (0, 0.5, 2.0));
    assert_eq!(choose(&pmf, 0.1875, BSDF_ALL_COMPONENTS), (1, 0.5, 2.0));
    assert_eq!(choose(&pmf, 0.375, BSDF_ALL_COMPONENTS), (2, 0.5, 2.0));
    assert_eq!(choose(&pmf, 0.875, BSDF_ALL_COMPONENTS), (3, 0.75, 2.0));
    assert_eq!(choose(&pmf, 0.0, BSDF_ALL_COMPONENTS), (0, 0.0, 2.0));
    // A running sum equal to the target does not exceed it: the next component is picked.
    assert_eq!(choose(&pmf, 0.125, BSDF_ALL_COMPONENTS), (1, 0.0, 2.0));
    // Only glossy components: norm = 1.25, 0.5 * 1.25 = 0.625 > 0.25 -> index 3.
    assert_eq!(choose(&pmf, 0.5, BSDF_GLOSSY), (3, 0.375, 1.25));
}

#[test]
fn choose_component_edge_cases() {
    // No enabled component: -1, norm 0, select untouched.
    assert_eq!(choose(&[0.5, 0.5], 0.3, BSDF_TRANSMISSION), (-1, 0.3, 0.0));
    // Enabled but zero probability.
    assert_eq!(
        choose(&[0.0, 0.0, 0.0], 0.3, BSDF_ALL_COMPONENTS),
        (-1, 0.3, 0.0)
    );
    // Zero-probability components are never chosen, even where the walk passes them.
    assert_eq!(
        choose(&[0.0, 0.5, 0.0, 0.5], 0.0, BSDF_ALL_COMPONENTS),
        (1, 0.0, 1.0)
    );
    assert_eq!(
        choose(&[0.5, 0.0, 0.5, 0.0], 0.5, BSDF_ALL_COMPONENTS),
        (2, 0.0, 1.0)
    );
    // Rounding past the end (select = 1 here): the last enabled positive component, with the
    // rescaled select clamped below 1.
    let (i, s, norm) = choose(&[0.5, 0.5, 0.0], 1.0, BSDF_ALL_COMPONENTS);
    assert_eq!((i, norm), (1, 1.0));
    assert!(s < 1.0 && s > 0.9999, "{s}");
    let (i, _, _) = choose(&[0.1, 0.7, 0.2, 0.0], 1.0, BSDF_ALL_COMPONENTS);
    assert_eq!(i, 2);
    // Sums that do not add up exactly in f32 still pick a component for every select < 1.
    let pmf = [0.1, 0.2, 0.3, 0.4];
    let mut select = 0.0f32;
    while select < 1.0 {
        let (i, s, _) = choose(&pmf, select, BSDF_ALL_COMPONENTS);
        assert!(
            (0..4).contains(&i) && (0.0..1.0).contains(&s),
            "select {select}: {i} {s}"
        );
        select += 1.0 / 64.0;
    }
    let (i, s, _) = choose(&pmf, 1.0 - f32::EPSILON / 2.0, BSDF_ALL_COMPONENTS);
    assert!(i == 3 && s < 1.0);
    // A NaN select picks the last positive component and comes back as 0.
    let (i, s, _) = choose(&pmf, f32::NAN, BSDF_ALL_COMPONENTS);
    assert_eq!((i, s), (3, 0.0));
}
