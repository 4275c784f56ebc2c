//! Spectrum functions against independent computations from the CIE table.

use metasl_runtime::cie::{CIE_X, CIE_Y, CIE_Z};
use metasl_runtime::spectrum::{self, ROUND_TRIP_MAX_ERROR};
use metasl_runtime::{METASL_SPECTRUM_SAMPLES as N, MslSpectrum};

fn spectrum_from(f: impl Fn(f32) -> f32) -> MslSpectrum {
    let mut s = MslSpectrum::splat(0.0);
    for (i, v) in s.samples.iter_mut().enumerate() {
        *v = f(380.0 + 10.0 * i as f32);
    }
    s
}

/// Linear interpolation of a table sampled every `step` nm from 380 nm.
fn lerp_table(table: &[f64], step: f64, lambda: f64) -> f64 {
    let p = ((lambda - 380.0) / step).clamp(0.0, (table.len() - 1) as f64);
    let i = (p.floor() as usize).min(table.len() - 2);
    let t = p - i as f64;
    table[i] * (1.0 - t) + table[i + 1] * t
}

/// `∫ s(λ) cmf(λ) dλ` by the trapezoid rule on a 0.05 nm grid, both factors linear between
/// their samples: independent of the crate's exact Simpson weights.
fn integral(s: &MslSpectrum, cmf: &[f64]) -> f64 {
    let samples: Vec<f64> = s.samples.iter().map(|&v| f64::from(v)).collect();
    let steps = 8000;
    let h = 400.0 / steps as f64;
    let f = |l: f64| lerp_table(&samples, 10.0, l) * lerp_table(cmf, 5.0, l);
    let mut acc = 0.5 * (f(380.0) + f(780.0));
    for k in 1..steps {
        acc += f(380.0 + h * k as f64);
    }
    acc * h
}

#[test]
fn constant_spectra_are_exact_under_every_function() {
    for c in [0.0f32, 1.0, 0.37, -2.5, 1.0e6, 3.0e-20, f32::INFINITY] {
        let s = MslSpectrum::splat(c);
        for w in [
            380.0f32,
            385.5,
            391.0,
            555.5,
            779.9,
            780.0,
            0.0,
            1000.0,
            f32::NAN,
            -f32::INFINITY,
        ] {
            assert_eq!(spectrum::eval_at_wavelength(&s, w), c, "eval({c}, {w})");
        }
        assert_eq!(spectrum::max_value(&s), c);
        assert_eq!(spectrum::min_value(&s), c);
        assert_eq!(spectrum::max_value_wavelength(&s), 380.0);
        assert_eq!(spectrum::min_value_wavelength(&s), 380.0);
        if c.is_finite() {
            assert_eq!(spectrum::luminance(&s), c, "luminance(Spectrum({c}))");
            let rgb = spectrum::to_color3(&s);
            assert_eq!((rgb.r, rgb.g, rgb.b), (c, c, c), "Color3(Spectrum({c}))");
        }
    }
    assert_eq!(spectrum::luminance(&MslSpectrum::splat(1.0)), 1.0);
}

#[test]
fn eval_interpolates_linearly_and_clamps() {
    let s = spectrum_from(|l| (l - 380.0) / 10.0); // sample i holds i
    assert_eq!(spectrum::eval_at_wavelength(&s, 385.0), 0.5);
    assert_eq!(spectrum::eval_at_wavelength(&s, 552.5), 17.25);
    assert_eq!(spectrum::eval_at_wavelength(&s, 775.0), 39.5);
    assert_eq!(spectrum::eval_at_wavelength(&s, 780.0), 40.0);
    assert_eq!(spectrum::eval_at_wavelength(&s, 900.0), 40.0);
    assert_eq!(spectrum::eval_at_wavelength(&s, 100.0), 0.0);
    for i in 0..N {
        assert_eq!(
            spectrum::eval_at_wavelength(&s, MslSpectrum::wavelength(i)),
            i as f32
        );
    }
}

#[test]
fn extremes_report_the_smallest_wavelength() {
    let mut s = MslSpectrum::splat(0.5);
    s.samples[5] = 2.0;
    s.samples[10] = 2.0;
    s.samples[7] = -1.0;
    s.samples[30] = -1.0;
    assert_eq!(spectrum::max_value(&s), 2.0);
    assert_eq!(spectrum::max_value_wavelength(&s), 430.0);
    assert_eq!(spectrum::min_value(&s), -1.0);
    assert_eq!(spectrum::min_value_wavelength(&s), 450.0);
    s.samples[40] = 9.0;
    assert_eq!(spectrum::max_value_wavelength(&s), 780.0);
}

#[test]
fn luminance_matches_the_cie_integral() {
    let y_integral = integral(&MslSpectrum::splat(1.0), &CIE_Y);
    assert!((y_integral - 106.8565).abs() < 1e-3, "∫ȳ = {y_integral}");
    let cases = [
        ("ramp", spectrum_from(|l| (l - 380.0) / 400.0)),
        (
            "box 500-600",
            spectrum_from(|l| {
                if (500.0..=600.0).contains(&l) {
                    1.0
                } else {
                    0.0
                }
            }),
        ),
        (
            "spike 550",
            spectrum_from(|l| if l == 550.0 { 1.0 } else { 0.0 }),
        ),
        (
            "blue",
            spectrum_from(|l| if l < 490.0 { 0.8 } else { 0.05 }),
        ),
        ("smits colour", spectrum::from_color3(0.2, 0.7, 0.4)),
    ];
    for (name, s) in cases {
        let expected = integral(&s, &CIE_Y) / y_integral;
        let got = f64::from(spectrum::luminance(&s));
        assert!((got - expected).abs() < 2e-6, "{name}: {got} vs {expected}");
    }
}

#[test]
fn spectrum_to_color_goes_through_xyz_and_srgb() {
    // Independent: XYZ by integration, the IEC 61966-2-1 matrix, then the white balance that
    // maps Spectrum(1) to (1, 1, 1).
    let m = [
        [3.2406, -1.5372, -0.4986],
        [-0.9689, 1.8758, 0.0415],
        [0.0557, -0.2040, 1.0570],
    ];
    let rgb_of = |s: &MslSpectrum| {
        let xyz = [
            integral(s, &CIE_X),
            integral(s, &CIE_Y),
            integral(s, &CIE_Z),
        ];
        m.map(|row| row[0] * xyz[0] + row[1] * xyz[1] + row[2] * xyz[2])
    };
    let white = rgb_of(&MslSpectrum::splat(1.0));
    let s = spectrum_from(|l| ((l - 380.0) / 57.0).sin().abs());
    let expected = rgb_of(&s);
    let got = spectrum::to_color3(&s);
    for (g, (e, w)) in [got.r, got.g, got.b]
        .into_iter()
        .zip(expected.into_iter().zip(white))
    {
        assert!((f64::from(g) - e / w).abs() < 1e-5, "{g} vs {}", e / w);
    }
}

#[test]
fn round_trip_within_documented_bound() {
    let mut worst = 0.0f32;
    for scale in [1.0f32, 0.25, 7.5] {
        for ri in 0..=10 {
            for gi in 0..=10 {
                for bi in 0..=10 {
                    let (r, g, b) = (
                        ri as f32 * scale / 10.0,
                        gi as f32 * scale / 10.0,
                        bi as f32 * scale / 10.0,
                    );
                    let c = spectrum::to_color3(&spectrum::from_color3(r, g, b));
                    let err = (c.r - r).abs().max((c.g - g).abs()).max((c.b - b).abs());
                    let bound = ROUND_TRIP_MAX_ERROR * r.max(g).max(b) + 1e-6;
                    assert!(
                        err <= bound,
                        "({r},{g},{b}) -> ({},{},{}): error {err}",
                        c.r,
                        c.g,
                        c.b
                    );
                    if scale == 1.0 {
                        worst = worst.max(err);
                    }
                }
            }
        }
    }
    // The documented figure is a measurement, not only a bound: it must stay close to it.
    assert!(
        worst > 0.018,
        "worst error {worst} no longer matches the documented 0.0184"
    );
}

#[test]
fn smits_greys_use_the_white_spectrum_and_ignore_nothing_else() {
    let s = spectrum::from_color3(0.5, 0.5, 0.5);
    for v in s.samples {
        assert!((0.4996..=0.5).contains(&v), "{v}");
    }
    assert_eq!(
        spectrum::from_color3(0.0, 0.0, 0.0),
        MslSpectrum::splat(0.0)
    );
    // Pure red: low in the blue-green, high above 600 nm.
    let red = spectrum::from_color3(1.0, 0.0, 0.0);
    assert_eq!(spectrum::eval_at_wavelength(&red, 500.0), 0.0);
    assert!(spectrum::eval_at_wavelength(&red, 700.0) > 1.0);
}

#[test]
fn color_luminance_uses_rec709_weights() {
    assert_eq!(spectrum::color_luminance(1.0, 0.0, 0.0), 0.2126);
    assert_eq!(spectrum::color_luminance(0.0, 1.0, 0.0), 0.7152);
    assert_eq!(spectrum::color_luminance(0.0, 0.0, 1.0), 0.0722);
    let l = spectrum::color_luminance(0.5, 0.25, 2.0);
    assert!((l - (0.2126 * 0.5 + 0.7152 * 0.25 + 0.0722 * 2.0)).abs() < 1e-7);
}
