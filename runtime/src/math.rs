//! Addresses of the C library's single-precision math functions for the JIT's precise mode.
//!
//! A Rust binary does not necessarily link `libm` itself, so a Cranelift JIT that leaves
//! `sinf` and friends to symbol lookup fails at run time. Declaring them here with
//! `#[link(name = "m")]` makes the final binary link libm, and [`math_symbols`] hands the JIT
//! their addresses to register explicitly (`JITBuilder::symbol`).

use std::ffi::c_void;

#[link(name = "m")]
unsafe extern "C" {
    fn sinf(x: f32) -> f32;
    fn cosf(x: f32) -> f32;
    fn tanf(x: f32) -> f32;
    fn asinf(x: f32) -> f32;
    fn acosf(x: f32) -> f32;
    fn atanf(x: f32) -> f32;
    fn atan2f(y: f32, x: f32) -> f32;
    fn expf(x: f32) -> f32;
    fn exp2f(x: f32) -> f32;
    fn logf(x: f32) -> f32;
    fn log2f(x: f32) -> f32;
    fn log10f(x: f32) -> f32;
    fn powf(x: f32, y: f32) -> f32;
    fn floorf(x: f32) -> f32;
    fn ceilf(x: f32) -> f32;
    fn truncf(x: f32) -> f32;
    fn nearbyintf(x: f32) -> f32;
    fn fmaf(x: f32, y: f32, z: f32) -> f32;
    fn fmodf(x: f32, y: f32) -> f32;
    fn sqrtf(x: f32) -> f32;
}

/// One libm function: its C name, its number of `float` parameters (it returns `float`),
/// and its address.
#[derive(Clone, Copy, Debug)]
pub struct MathSymbol {
    /// The C symbol name, e.g. `"sinf"`.
    pub name: &'static str,
    /// Number of `f32` parameters: 1, 2 (`atan2f powf fmodf`) or 3 (`fmaf`).
    pub arity: u8,
    /// Address of the function, callable as `extern "C" fn(f32, ...) -> f32` with `arity`
    /// parameters.
    pub address: *const u8,
}

// SAFETY: `address` is the address of a function in the C library: immutable code that any
// thread may call; the struct holds no data that could be raced on.
unsafe impl Sync for MathSymbol {}
// SAFETY: as for `Sync`: a code address may move between threads freely.
unsafe impl Send for MathSymbol {}

type F1 = unsafe extern "C" fn(f32) -> f32;
type F2 = unsafe extern "C" fn(f32, f32) -> f32;
type F3 = unsafe extern "C" fn(f32, f32, f32) -> f32;

macro_rules! sym {
    ($name:ident, 1) => {
        MathSymbol {
            name: stringify!($name),
            arity: 1,
            address: $name as F1 as *const u8,
        }
    };
    ($name:ident, 2) => {
        MathSymbol {
            name: stringify!($name),
            arity: 2,
            address: $name as F2 as *const u8,
        }
    };
    ($name:ident, 3) => {
        MathSymbol {
            name: stringify!($name),
            arity: 3,
            address: $name as F3 as *const u8,
        }
    };
}

static MATH_SYMBOLS: [MathSymbol; 20] = [
    sym!(sinf, 1),
    sym!(cosf, 1),
    sym!(tanf, 1),
    sym!(asinf, 1),
    sym!(acosf, 1),
    sym!(atanf, 1),
    sym!(atan2f, 2),
    sym!(expf, 1),
    sym!(exp2f, 1),
    sym!(logf, 1),
    sym!(log2f, 1),
    sym!(log10f, 1),
    sym!(powf, 2),
    sym!(floorf, 1),
    sym!(ceilf, 1),
    sym!(truncf, 1),
    sym!(nearbyintf, 1),
    sym!(fmaf, 3),
    sym!(fmodf, 2),
    sym!(sqrtf, 1),
];

/// The libm functions the precise math mode calls, with their addresses.
pub fn math_symbols() -> &'static [MathSymbol] {
    &MATH_SYMBOLS
}

/// Address of one of the [`math_symbols`] by C name, or `None`.
pub fn math_symbol(name: &str) -> Option<*const c_void> {
    math_symbols()
        .iter()
        .find(|s| s.name == name)
        .map(|s| s.address.cast())
}

/// `name(args)` computed now, by the same C function compiled code calls: what a compiler folds a call
/// with constant arguments to, with the bits the call would give at run time in this process. `None` for
/// a name that is not one of [`math_symbols`] or the wrong number of arguments.
pub fn call_math(name: &str, args: &[f32]) -> Option<f32> {
    let symbol = math_symbols().iter().find(|s| s.name == name)?;
    if args.len() != usize::from(symbol.arity) {
        return None;
    }
    // SAFETY: `symbol.address` is the C library function named `name`, declared above as taking
    // `symbol.arity` floats and returning a float; it is pure apart from `errno`, and is called with
    // exactly that many arguments.
    Some(unsafe {
        match args {
            [x] => std::mem::transmute::<*const u8, F1>(symbol.address)(*x),
            [x, y] => std::mem::transmute::<*const u8, F2>(symbol.address)(*x, *y),
            [x, y, z] => std::mem::transmute::<*const u8, F3>(symbol.address)(*x, *y, *z),
            _ => return None,
        }
    })
}

#[cfg(test)]
mod tests {
    use super::call_math;

    #[test]
    fn call_math_is_the_c_function() {
        for x in [0.5f32, -3.25, 100.0, 1e-30, f32::INFINITY] {
            assert_eq!(
                call_math("sinf", &[x]).map(f32::to_bits),
                Some(x.sin().to_bits())
            );
            assert_eq!(
                call_math("logf", &[x]).map(f32::to_bits),
                Some(x.ln().to_bits())
            );
            assert_eq!(
                call_math("powf", &[x, 1.5]).map(f32::to_bits),
                Some(x.powf(1.5).to_bits())
            );
        }
        assert!(call_math("logf", &[f32::NAN]).is_some_and(f32::is_nan));
        assert_eq!(call_math("sinf", &[1.0, 2.0]), None);
        assert_eq!(call_math("no_such_function", &[1.0]), None);
    }
}
