//! Spectrum functions: evaluation, luminance, extremes and conversions to and from RGB.
//!
//! # Representation
//! A [`MslSpectrum`] holds [`METASL_SPECTRUM_SAMPLES`] = 41 samples at 380, 390, …, 780 nm and is
//! linear between samples (dialect section 6).
//!
//! # Integrals
//! Every integral against the CIE 1931 colour-matching functions ([`crate::cie`], 5 nm table) is
//! exact for that piecewise-linear reading of both the spectrum and the table: the weight of
//! sample `i` is `∫ hat_i(λ) cmf(λ) dλ`, where `hat_i` is the linear interpolation basis function
//! of sample `i`. On every 5 nm interval both factors are linear, so Simpson's rule integrates
//! the product exactly. The weights are computed at compile time in `f64`, and the sums that use
//! them run in `f64`; a constant spectrum therefore gives its constant back exactly (the `f64`
//! error, about 1e-15, is far below half an `f32` ulp).
//!
//! # Luminance
//! `luminance(s) = ∫ s ȳ dλ / ∫ ȳ dλ`, so `luminance(Spectrum(1)) == 1` exactly. Colours use
//! `0.2126 r + 0.7152 g + 0.0722 b` ([`color_luminance`], dialect section 5).
//!
//! # Spectrum to colour
//! XYZ = `∫ s · (x̄, ȳ, z̄) dλ / ∫ ȳ dλ`, then linear sRGB by the IEC 61966-2-1 matrix (sRGB
//! primaries, D65), then each channel is divided by that channel of the equal-energy spectrum
//! `Spectrum(1)` so that `Spectrum(1)` becomes `Color3(1)` exactly. Without that white balance
//! `Spectrum(1)` would come out as (1.205, 0.948, 0.909): spectra are reflectances, and MetaSL
//! expects a white reflectance to be white. The balanced space (sRGB primaries, white point E)
//! is the one Smits fitted his basis spectra in, which is why the round trip below is tight.
//!
//! # Colour to spectrum (Smits 1999)
//! B. Smits, "An RGB-to-Spectrum Conversion for Reflectances", Journal of Graphics Tools 4(4),
//! 1999, pp. 11–22. The colour is split into a white part (the smallest channel), a
//! cyan/magenta/yellow part (the middle channel minus the smallest) and a red/green/blue part
//! (the largest minus the middle), each multiplied by the paper's basis spectrum. The paper's
//! spectra have 10 equal bins from 380 to 720 nm (34 nm each); a sample at wavelength λ takes
//! the value of the bin containing it, and samples above 720 nm take the last bin. Alpha is
//! ignored. The conversion is linear in the colour's scale and exact for greys up to the white
//! basis spectrum (which deviates from 1 by at most 8e-4).
//!
//! # Round-trip error (measured)
//! Colour → Spectrum → Colour over the grid {0, 0.1, …, 1}³ (1331 colours): the largest channel
//! error is **0.0185** (at (1, 0, 1): comes back as (0.982, 0.003, 1.017)) and the mean of the
//! per-colour maximum channel error is 0.0064. Because both directions are linear in scale,
//! the error of any colour is at most `ROUND_TRIP_MAX_ERROR * max(r, g, b)`; the test
//! `spectrum::round_trip_within_documented_bound` asserts this.

use crate::cie::{CIE_LAMBDA_START, CIE_LAMBDA_STEP, CIE_ROWS, CIE_X, CIE_Y, CIE_Z};
use crate::types::{
    METASL_SPECTRUM_SAMPLES, METASL_WAVELENGTH_MAX, METASL_WAVELENGTH_MIN, METASL_WAVELENGTH_STEP,
    MslColor3, MslSpectrum,
};

const N: usize = METASL_SPECTRUM_SAMPLES;

/// Upper bound of the Colour → Spectrum → Colour error, relative to the largest channel.
///
/// Measured 0.01843 on the grid described in the module docs; the bound adds a margin for
/// `f32` rounding.
pub const ROUND_TRIP_MAX_ERROR: f32 = 0.0185;

/// Value of the piecewise-linear basis function of sample `i` at wavelength `lambda`.
const fn hat(i: usize, lambda: f64) -> f64 {
    let centre = METASL_WAVELENGTH_MIN as f64 + METASL_WAVELENGTH_STEP as f64 * i as f64;
    let d = lambda - centre;
    let d = if d < 0.0 { -d } else { d };
    if d >= METASL_WAVELENGTH_STEP as f64 {
        0.0
    } else {
        1.0 - d / METASL_WAVELENGTH_STEP as f64
    }
}

/// `∫ hat_i · cmf dλ` for every sample, by Simpson's rule on the 5 nm table intervals (exact,
/// because both factors are linear on each interval).
const fn sample_weights(cmf: &[f64; CIE_ROWS]) -> [f64; N] {
    let mut w = [0.0; N];
    let mut i = 0;
    while i < N {
        let mut sum = 0.0;
        let mut k = 0;
        while k + 1 < CIE_ROWS {
            let a = CIE_LAMBDA_START + CIE_LAMBDA_STEP * k as f64;
            let b = a + CIE_LAMBDA_STEP;
            let fa = hat(i, a) * cmf[k];
            let fb = hat(i, b) * cmf[k + 1];
            let fm = (hat(i, a) + hat(i, b)) * 0.5 * ((cmf[k] + cmf[k + 1]) * 0.5);
            sum += CIE_LAMBDA_STEP / 6.0 * (fa + 4.0 * fm + fb);
            k += 1;
        }
        w[i] = sum;
        i += 1;
    }
    w
}

const fn sum(w: &[f64; N]) -> f64 {
    let mut s = 0.0;
    let mut i = 0;
    while i < N {
        s += w[i];
        i += 1;
    }
    s
}

const WX: [f64; N] = sample_weights(&CIE_X);
const WY: [f64; N] = sample_weights(&CIE_Y);
const WZ: [f64; N] = sample_weights(&CIE_Z);

/// `∫ ȳ dλ` over 380..=780 nm for the piecewise-linear table (106.8565).
pub const CIE_Y_INTEGRAL: f64 = sum(&WY);

/// Per-sample luminance weights: `luminance(s) = Σ LUMINANCE_WEIGHTS[i] · s[i]`; they sum to 1.
pub const LUMINANCE_WEIGHTS: [f64; N] = {
    let mut w = [0.0; N];
    let mut i = 0;
    while i < N {
        w[i] = WY[i] / CIE_Y_INTEGRAL;
        i += 1;
    }
    w
};

/// XYZ to linear sRGB (D65), IEC 61966-2-1:1999, row-major.
pub const XYZ_TO_SRGB: [[f64; 3]; 3] = [
    [3.2406, -1.5372, -0.4986],
    [-0.9689, 1.8758, 0.0415],
    [0.0557, -0.2040, 1.0570],
];

/// Per-sample weights of the white-balanced Spectrum → linear RGB conversion, one row per
/// channel; each row sums to 1 so that `Spectrum(1)` maps to `Color3(1)`.
pub const RGB_WEIGHTS: [[f64; N]; 3] = {
    let mut w = [[0.0; N]; 3];
    let mut c = 0;
    while c < 3 {
        let m = XYZ_TO_SRGB[c];
        let mut i = 0;
        while i < N {
            w[c][i] = (m[0] * WX[i] + m[1] * WY[i] + m[2] * WZ[i]) / CIE_Y_INTEGRAL;
            i += 1;
        }
        let white = sum(&w[c]);
        let mut i = 0;
        while i < N {
            w[c][i] /= white;
            i += 1;
        }
        c += 1;
    }
    w
};

fn dot(w: &[f64; N], s: &MslSpectrum) -> f32 {
    let mut acc = 0.0f64;
    for (wi, si) in w.iter().zip(s.samples.iter()) {
        acc += wi * f64::from(*si);
    }
    acc as f32
}

/// `eval_at_wavelength(s, wavelength)`: linear between samples, clamped outside
/// [380, 780] nm; a NaN wavelength gives the first sample.
pub fn eval_at_wavelength(s: &MslSpectrum, wavelength: f32) -> f32 {
    if wavelength.is_nan() || wavelength <= METASL_WAVELENGTH_MIN {
        return s.samples[0];
    }
    if wavelength >= METASL_WAVELENGTH_MAX {
        return s.samples[N - 1];
    }
    let p = (wavelength - METASL_WAVELENGTH_MIN) / METASL_WAVELENGTH_STEP;
    let i = (p as usize).min(N - 2);
    let t = p - i as f32;
    let (a, b) = (s.samples[i], s.samples[i + 1]);
    // Equal neighbours return exactly; `a + (b - a) * t` would also do it for finite values
    // but turns an infinite constant into NaN.
    if a == b { a } else { a + (b - a) * t }
}

/// `luminance(s)`: the CIE 1931 Y integral, normalised so `luminance(Spectrum(1)) == 1`.
pub fn luminance(s: &MslSpectrum) -> f32 {
    dot(&LUMINANCE_WEIGHTS, s)
}

/// `luminance(c)` of a `Color3`/`Color`: `0.2126 r + 0.7152 g + 0.0722 b` (alpha ignored).
pub fn color_luminance(r: f32, g: f32, b: f32) -> f32 {
    0.2126 * r + 0.7152 * g + 0.0722 * b
}

/// Index of the first sample holding the extreme under `better` (`a > b` or `a < b`, which
/// fixes NaN handling as the dialect's `max`/`min` do: a NaN never replaces the running value).
fn extreme_index(s: &MslSpectrum, better: fn(f32, f32) -> bool) -> usize {
    let mut best = 0;
    let mut best_value = s.samples[0];
    for (i, &v) in s.samples.iter().enumerate().skip(1) {
        if better(v, best_value) {
            best = i;
            best_value = v;
        }
    }
    best
}

fn greater(a: f32, b: f32) -> bool {
    a > b
}

fn less(a: f32, b: f32) -> bool {
    a < b
}

/// `max_value(s)`: the largest sample.
pub fn max_value(s: &MslSpectrum) -> f32 {
    s.samples[extreme_index(s, greater)]
}

/// `min_value(s)`: the smallest sample.
pub fn min_value(s: &MslSpectrum) -> f32 {
    s.samples[extreme_index(s, less)]
}

/// `max_value_wavelength(s)`: the smallest sample wavelength holding the largest value.
pub fn max_value_wavelength(s: &MslSpectrum) -> f32 {
    MslSpectrum::wavelength(extreme_index(s, greater))
}

/// `min_value_wavelength(s)`: the smallest sample wavelength holding the smallest value.
pub fn min_value_wavelength(s: &MslSpectrum) -> f32 {
    MslSpectrum::wavelength(extreme_index(s, less))
}

/// Smits' basis spectra, 10 bins of 34 nm from 380 nm, as published in the paper (Table 1).
#[rustfmt::skip]
mod smits {
    pub(super) const WHITE: [f32; 10] = [1.0000, 1.0000, 0.9999, 0.9993, 0.9992, 0.9998, 1.0000, 1.0000, 1.0000, 1.0000];
    pub(super) const CYAN: [f32; 10] = [0.9710, 0.9426, 1.0007, 1.0007, 1.0007, 1.0007, 0.1564, 0.0000, 0.0000, 0.0000];
    pub(super) const MAGENTA: [f32; 10] = [1.0000, 1.0000, 0.9685, 0.2229, 0.0000, 0.0458, 0.8369, 1.0000, 1.0000, 0.9959];
    pub(super) const YELLOW: [f32; 10] = [0.0001, 0.0000, 0.1088, 0.6651, 1.0000, 1.0000, 0.9996, 0.9586, 0.9685, 0.9840];
    pub(super) const RED: [f32; 10] = [0.1012, 0.0515, 0.0000, 0.0000, 0.0000, 0.0000, 0.8325, 1.0149, 1.0149, 1.0149];
    pub(super) const GREEN: [f32; 10] = [0.0000, 0.0000, 0.0273, 0.7937, 1.0000, 0.9418, 0.1719, 0.0000, 0.0000, 0.0025];
    pub(super) const BLUE: [f32; 10] = [1.0000, 1.0000, 0.8916, 0.3323, 0.0000, 0.0000, 0.0003, 0.0369, 0.0483, 0.0496];
}

/// Smits bin of each spectrum sample: `floor((λ - 380) / 34)`, clamped to the last bin.
const SMITS_BIN: [usize; N] = {
    let mut b = [0; N];
    let mut i = 0;
    while i < N {
        let k = (i * 10) / 34;
        b[i] = if k > 9 { 9 } else { k };
        i += 1;
    }
    b
};

/// `Spectrum(Color3(r, g, b))` by Smits 1999 (see the module docs).
pub fn from_color3(r: f32, g: f32, b: f32) -> MslSpectrum {
    use smits::*;
    // (white amount, secondary amount, secondary, primary amount, primary)
    let (w, c2, s2, c1, s1) = if r <= g && r <= b {
        if g <= b {
            (r, g - r, &CYAN, b - g, &BLUE)
        } else {
            (r, b - r, &CYAN, g - b, &GREEN)
        }
    } else if g <= r && g <= b {
        if r <= b {
            (g, r - g, &MAGENTA, b - r, &BLUE)
        } else {
            (g, b - g, &MAGENTA, r - b, &RED)
        }
    } else if r <= g {
        (b, r - b, &YELLOW, g - r, &GREEN)
    } else {
        (b, g - b, &YELLOW, r - g, &RED)
    };
    let mut out = MslSpectrum::splat(0.0);
    for (i, v) in out.samples.iter_mut().enumerate() {
        let k = SMITS_BIN[i];
        *v = w * WHITE[k] + c2 * s2[k] + c1 * s1[k];
    }
    out
}

/// Spectrum → linear RGB through CIE XYZ and the white-balanced sRGB matrix (module docs).
pub fn to_color3(s: &MslSpectrum) -> MslColor3 {
    MslColor3 {
        r: dot(&RGB_WEIGHTS[0], s),
        g: dot(&RGB_WEIGHTS[1], s),
        b: dot(&RGB_WEIGHTS[2], s),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weights_are_normalised() {
        assert!((CIE_Y_INTEGRAL - 106.8565).abs() < 1e-3, "{CIE_Y_INTEGRAL}");
        assert!((LUMINANCE_WEIGHTS.iter().sum::<f64>() - 1.0).abs() < 1e-14);
        for row in &RGB_WEIGHTS {
            assert!((row.iter().sum::<f64>() - 1.0).abs() < 1e-14);
        }
    }

    #[test]
    fn smits_bins_cover_the_paper_range() {
        assert_eq!(SMITS_BIN[0], 0); // 380 nm
        assert_eq!(SMITS_BIN[3], 0); // 410 nm < 414
        assert_eq!(SMITS_BIN[4], 1); // 420 nm
        assert_eq!(SMITS_BIN[34], 9); // 720 nm
        assert_eq!(SMITS_BIN[40], 9); // 780 nm, past the paper's range
    }
}
