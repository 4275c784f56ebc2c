//! `rsqrt` is correctly rounded in both engines (the interpreter's `metasl_interp::math::rsqrt`, checked
//! against exact arithmetic in its own tests, and the JIT's f64 sequence): the JIT and the interpreter
//! agree bit for bit over a sweep of every kind of float (subnormals, ±0, ±inf, NaN, negative values, both
//! ends of binades), in both math modes, for scalar and vector arguments and for constant ones.

use metasl_interp::{Interpreter, Value};
use metasl_jit::{Engine, EngineConfig, MathMode, Unit};

const SOURCE: &str = r#"
float r1(float x) { return rsqrt(x); }
float4 r4(float4 x) { return rsqrt(x); }
float twice(float x) { return 1.0 / sqrt(x); }
float4 constants() {
    return float4(rsqrt(3.0), rsqrt(0.1), rsqrt(1e-40), rsqrt(-0.0));
}
"#;

fn unit(math: MathMode) -> Unit {
    Engine::new(EngineConfig {
        math,
        ..EngineConfig::default()
    })
    .unwrap()
    .compile(SOURCE, "rsqrt.msl")
    .unwrap_or_else(|e| panic!("{e}"))
}

/// Bit patterns over the whole float line: a stride through all of them (both signs), every subnormal
/// near zero, both ends of each binade, and the special values.
fn sweep() -> Vec<f32> {
    let mut bits: Vec<u32> = (0..=u32::MAX).step_by(1_000_003).collect();
    bits.extend(0..300);
    bits.extend((0x007f_f000..0x0080_1000).step_by(7));
    for e in 1..255u32 {
        bits.extend([e << 23, (e << 23) + 1, (e << 23) - 1, (e << 23) + 0x7f_ffff]);
    }
    bits.extend([
        0x7f80_0000,
        0xff80_0000,
        0x7fc0_0000,
        0xffc0_0000,
        0x7f80_0001,
        0x8000_0000,
    ]);
    bits.extend([0x8000_0001, 0x8000_0100, 0xbf80_0000, 0xff7f_ffff]);
    bits.into_iter().map(f32::from_bits).collect()
}

/// The same float, NaNs compared as NaN (the engines may give different NaN payloads).
fn same(a: f32, b: f32) -> bool {
    a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
}

fn floats(v: &Value) -> Vec<f32> {
    match v {
        Value::Float(x) => vec![*x],
        Value::Floats(xs) => xs.clone(),
        other => panic!("not floats: {other:?}"),
    }
}

#[test]
fn jit_and_interpreter_agree_bit_for_bit() {
    let xs = sweep();
    for math in [MathMode::Precise, MathMode::Fast] {
        let unit = unit(math);
        let m = unit.module().clone();
        let interp = Interpreter::new(&m).unwrap();
        let (r1, r4) = (
            m.find_function("r1").unwrap(),
            m.find_function("r4").unwrap(),
        );
        for &x in &xs {
            let args = [Value::Float(x)];
            let jit = floats(&unit.call("r1", &args).unwrap().0)[0];
            let want = floats(&interp.call_function(r1, &args).unwrap().0)[0];
            assert!(
                same(jit, want),
                "{math:?} rsqrt({x:e}) [{:#x}]: JIT {jit:e}, interpreter {want:e}",
                x.to_bits()
            );
            assert!(same(want, metasl_interp::math::rsqrt(x)));
        }
        for chunk in xs.chunks_exact(4) {
            let args = [Value::Floats(chunk.to_vec())];
            let jit = floats(&unit.call("r4", &args).unwrap().0);
            let want = floats(&interp.call_function(r4, &args).unwrap().0);
            for ((x, j), w) in chunk.iter().zip(&jit).zip(&want) {
                assert!(
                    same(*j, *w),
                    "{math:?} rsqrt({x:e}) in a float4: JIT {j:e}, interpreter {w:e}"
                );
            }
        }
        let jit = floats(&unit.call("constants", &[]).unwrap().0);
        let want = floats(
            &interp
                .call_function(m.find_function("constants").unwrap(), &[])
                .unwrap()
                .0,
        );
        assert_eq!(
            jit.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
            want.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
            "{math:?} constant arguments"
        );
    }
}

/// The sweep tells the two lowerings apart: `1 / sqrt(x)` in f32 (two roundings, the JIT's `rsqrt` before
/// it was made exact) differs from `rsqrt` by 1 ulp on part of it, and never by more.
#[test]
fn the_sweep_catches_two_roundings() {
    let unit = unit(MathMode::Precise);
    let mut differ = 0;
    for x in sweep().into_iter().filter(|x| *x > 0.0 && x.is_finite()) {
        let exact = floats(&unit.call("r1", &[Value::Float(x)]).unwrap().0)[0];
        let twice = floats(&unit.call("twice", &[Value::Float(x)]).unwrap().0)[0];
        let d = exact.to_bits().abs_diff(twice.to_bits());
        assert!(d <= 1, "rsqrt({x:e}): {exact:e} against 1/sqrt {twice:e}");
        differ += usize::from(d == 1);
    }
    assert!(differ > 100, "{differ} inputs where the roundings differ");
}
