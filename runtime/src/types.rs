//! The `#[repr(C)]` value types shared by the Rust API and the C ABI.
//!
//! Each type is laid out exactly as the C header declares it, so generated code, C hosts and
//! Rust callers exchange the same bytes.

/// Number of samples in a [`MslSpectrum`]: 380 nm to 780 nm inclusive, every 10 nm.
///
/// An ABI constant: changing it changes the layout of [`MslSpectrum`] and therefore
/// [`crate::METASL_RUNTIME_ABI_VERSION`].
pub const METASL_SPECTRUM_SAMPLES: usize = 41;

/// Shortest wavelength of a spectrum, in nm (MetaSL `WAVELENGTH_MIN`).
pub const METASL_WAVELENGTH_MIN: f32 = 380.0;

/// Longest wavelength of a spectrum, in nm (MetaSL `WAVELENGTH_MAX`).
pub const METASL_WAVELENGTH_MAX: f32 = 780.0;

/// Spacing of the spectrum samples, in nm.
pub const METASL_WAVELENGTH_STEP: f32 = 10.0;

/// A MetaSL `Color`: linear RGB plus alpha, 16 bytes, 4-byte aligned.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MslColor {
    /// Red, linear (not gamma encoded).
    pub r: f32,
    /// Green, linear.
    pub g: f32,
    /// Blue, linear.
    pub b: f32,
    /// Alpha (coverage/opacity); colour conversions and luminance ignore it.
    pub a: f32,
}

impl MslColor {
    /// `Color(0)`: what an unbound texture returns.
    pub const ZERO: MslColor = MslColor::splat(0.0);

    /// A colour with all four channels set to `v` (MetaSL `Color(v)`).
    pub const fn splat(v: f32) -> MslColor {
        MslColor {
            r: v,
            g: v,
            b: v,
            a: v,
        }
    }

    /// A colour from its four channels.
    pub const fn new(r: f32, g: f32, b: f32, a: f32) -> MslColor {
        MslColor { r, g, b, a }
    }

    /// The channels as an array `[r, g, b, a]`.
    pub const fn to_array(self) -> [f32; 4] {
        [self.r, self.g, self.b, self.a]
    }

    /// A colour from an array `[r, g, b, a]`.
    pub const fn from_array(c: [f32; 4]) -> MslColor {
        MslColor {
            r: c[0],
            g: c[1],
            b: c[2],
            a: c[3],
        }
    }
}

/// A MetaSL `Color3`: linear RGB, 12 bytes, 4-byte aligned.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MslColor3 {
    /// Red, linear.
    pub r: f32,
    /// Green, linear.
    pub g: f32,
    /// Blue, linear.
    pub b: f32,
}

impl MslColor3 {
    /// A colour from its three channels.
    pub const fn new(r: f32, g: f32, b: f32) -> MslColor3 {
        MslColor3 { r, g, b }
    }
}

/// A MetaSL `float3` when it is passed by pointer (12 bytes, 4-byte aligned, no padding).
///
/// Functions that only read a `float3` take it as three `float` arguments instead, because
/// code generators pass scalars in registers without building a struct in memory.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MslFloat3 {
    /// First component.
    pub x: f32,
    /// Second component.
    pub y: f32,
    /// Third component.
    pub z: f32,
}

/// A MetaSL `Spectrum`: [`METASL_SPECTRUM_SAMPLES`] values, 164 bytes, 4-byte aligned.
///
/// `samples[i]` is the value at `380 + 10 i` nm; between samples a spectrum is linear.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MslSpectrum {
    /// The value at each sample wavelength, shortest wavelength first.
    pub samples: [f32; METASL_SPECTRUM_SAMPLES],
}

impl MslSpectrum {
    /// The constant spectrum `Spectrum(v)`.
    pub const fn splat(v: f32) -> MslSpectrum {
        MslSpectrum {
            samples: [v; METASL_SPECTRUM_SAMPLES],
        }
    }

    /// The wavelength in nm of sample `i` (exact in `f32`).
    pub fn wavelength(i: usize) -> f32 {
        METASL_WAVELENGTH_MIN + METASL_WAVELENGTH_STEP * i as f32
    }
}

impl Default for MslSpectrum {
    fn default() -> MslSpectrum {
        MslSpectrum::splat(0.0)
    }
}
