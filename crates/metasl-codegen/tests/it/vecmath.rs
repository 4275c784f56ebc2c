//! Inline `f32x4` precise math (`vecmath`): every function against the `f64` reference over a
//! sweep of the whole `f32` range plus edge values, on the host ISA (FMA, SSE4.1) and on the SSE2
//! baseline (no FMA: the unfused code path), within the dialect's 2 ulp; and on special values,
//! the same NaN-ness, sign and (for 0, inf, 1) bits as scalar libm.
//!
//! Only whole vectors are compared (inputs are padded to a multiple of 4): the kernel's scalar
//! tail calls libm.

use crate::support::{Kernels, Rng, direct, reference, symbols, targets, ulp_diff};
use metasl_codegen::Width;
use metasl_codegen::kernel::MapOp;
use metasl_codegen::precise::PreciseFn;
use metasl_codegen::vecmath;

/// The dialect's bound.
const MAX_ULP: u64 = 2;

/// Every 997th bit pattern of all 2^32 (both signs, subnormals, inf, NaN): 4.3 million points.
fn full_sweep() -> Vec<f32> {
    (0..=u32::MAX).step_by(997).map(f32::from_bits).collect()
}

/// `n` bit patterns either side of `c` (and `c`).
fn around(c: f32, n: u32, out: &mut Vec<f32>) {
    let b = c.to_bits();
    for d in 0..=n {
        out.push(f32::from_bits(b.wrapping_add(d)));
        out.push(f32::from_bits(b.wrapping_sub(d)));
    }
}

/// Values where implementations go wrong, for the one-argument functions; both signs.
fn edges() -> Vec<f32> {
    let mut v = vec![
        0.0,
        f32::NAN,
        f32::INFINITY,
        f32::MIN_POSITIVE,
        f32::from_bits(1),
        f32::from_bits(0x007f_ffff),
        f32::MAX,
        1e30,
        1e38,
        1e7,
        3e7,
        123_456.79,
        0.5,
        2.0,
        10.0,
        1000.0,
        1e-10,
        1e-30,
    ];
    // exp/exp2 overflow and underflow thresholds, ln of the smallest normal and subnormal.
    for c in [
        88.722_84,
        -87.336_55,
        -103.278_93,
        -103.972_08,
        -104.0,
        128.0,
        -126.0,
        -149.0,
        -150.0,
    ] {
        around(c, 40, &mut v);
    }
    // The Cody–Waite threshold of sin/cos/tan.
    around(16_777_216.0, 8, &mut v);
    // Near 1 (log, asin, acos, pow's base).
    around(1.0, 200, &mut v);
    // Multiples of π/2 (and π/4) and their neighbours, up to 2000·π/2 and a few far out.
    for k in (-2000..=2000).chain([1_000_000, 3_000_000, 10_000_000, 10_680_000, 1_000_000_000]) {
        around(
            (f64::from(k) * std::f64::consts::FRAC_PI_4) as f32,
            2,
            &mut v,
        );
    }
    let neg: Vec<f32> = v.iter().map(|x| -x).collect();
    v.extend(neg);
    v
}

fn pad4(v: &mut Vec<f32>, fill: f32) {
    while !v.len().is_multiple_of(4) {
        v.push(fill);
    }
}

/// Worst ulp error (and where) of `out` against the reference; panics past `MAX_ULP`, and on
/// a NaN-ness or zero-sign mismatch.
/// Also the worst error in ulps as a real number against the unrounded `f64` reference.
fn check(
    isa: &str,
    f: PreciseFn,
    x: &[f32],
    y: Option<&[f32]>,
    out: &[f32],
) -> (u64, f32, f32, f64) {
    let mut worst = (0, 0.0, 0.0, 0.0);
    for i in 0..x.len() {
        let yi = y.map_or(0.0, |y| y[i]);
        let exact = reference(f, f64::from(x[i]), f64::from(yi)) as f32;
        let d = ulp_diff(out[i], exact);
        let sign_ok = out[i].is_nan() || out[i] != 0.0 || out[i].to_bits() == exact.to_bits();
        assert!(
            d <= MAX_ULP && sign_ok,
            "{isa} {}({:e} [{:#x}], {yi:e}) = {:e} [{:#x}] vs {exact:e} ({d} ulp)",
            f.symbol().name,
            x[i],
            x[i].to_bits(),
            out[i],
            out[i].to_bits()
        );
        if d > worst.0 {
            worst = (d, x[i], yi, worst.3);
        }
        let r = reference(f, f64::from(x[i]), f64::from(yi));
        // The inline code's own error: not the lanes that sin/cos/tan hand to libm.
        let libm_lane = matches!(f, PreciseFn::Sin | PreciseFn::Cos | PreciseFn::Tan)
            && x[i].abs() >= 16_777_216.0;
        if r.is_finite() && r.abs() <= f64::from(f32::MAX) && out[i].is_finite() && !libm_lane {
            let e = (f64::from(out[i]) - r).abs() / ulp_of(r);
            if e > worst.3 {
                worst.3 = e;
                if std::env::var_os("VECMATH_DUMP").is_some() {
                    eprintln!(
                        "  {} worst so far {e:.3} at {:e} [{:#x}], {yi:e}",
                        f.symbol().name,
                        x[i],
                        x[i].to_bits()
                    );
                }
            }
        }
    }
    worst
}

/// The spacing of f32 values at the magnitude of `v` (subnormal spacing below 2^-126).
fn ulp_of(v: f64) -> f64 {
    let e = ((v.abs().to_bits() >> 52) as i32 - 1023).max(-126);
    2f64.powi(e - 23)
}

/// Special values: the vector result has libm's NaN-ness and sign, and libm's exact bits when
/// libm returns 0, ±inf or ±1 for an argument that is 0, inf or NaN (C99's tables); and exact
/// cases in the tests below.
fn check_vs_libm(isa: &str, f: PreciseFn, x: &[f32], y: Option<&[f32]>, out: &[f32]) {
    for i in 0..x.len() {
        let yi = y.map_or(0.0, |y| y[i]);
        let l = direct(f, x[i], yi);
        let o = out[i];
        // An argument that is 0, inf or NaN: the result is an entry of C99's tables.
        let table_case = [x[i], yi]
            .iter()
            .take(if y.is_some() { 2 } else { 1 })
            .any(|a| *a == 0.0 || !a.is_finite());
        let same = if l.is_nan() {
            o.is_nan()
        } else if (l.abs() == 1.0 || l == 0.0 || l.is_infinite()) && table_case {
            o.to_bits() == l.to_bits()
        } else {
            // A finite computation that rounds to 0, inf or 1 may round to the other neighbour
            // (pow(1 + 2^-23, 0.5) is 2^-49 below a midpoint), within the bound.
            !o.is_nan() && o.is_sign_negative() == l.is_sign_negative() && ulp_diff(o, l) <= MAX_ULP
        };
        assert!(
            same,
            "{isa} {}({:e}, {yi:e}) = {o:e} but libm gives {l:e}",
            f.symbol().name,
            x[i]
        );
    }
}

fn unary(f: PreciseFn) {
    assert!(vecmath::supports(f));
    let syms = symbols();
    let op = MapOp::VecPrecise(f);
    let mut x = full_sweep();
    x.extend(edges());
    pad4(&mut x, 0.0);
    let mut special = edges();
    pad4(&mut special, 0.0);
    for (isa, t) in targets() {
        let k = Kernels::compile(&t, &syms, &[op]);
        let out = k.run(op, Width::X4, &x, None);
        let (ulp, at, _, real) = check(isa, f, &x, None, &out);
        let out = k.run(op, Width::X4, &special, None);
        check_vs_libm(isa, f, &special, None, &out);
        eprintln!(
            "vecmath {isa} {}: max {ulp} ulp (at {at:e}; {real:.3} ulp from the exact value in inline lanes) over {} inputs",
            f.symbol().name,
            x.len()
        );
    }
}

/// The special inputs of the two-argument functions, combined with each other.
fn binary_specials() -> Vec<f32> {
    let mut v = vec![
        0.0,
        f32::NAN,
        f32::INFINITY,
        1.0,
        0.5,
        2.0,
        3.0,
        4.0,
        2.5,
        0.3,
        f32::MIN_POSITIVE,
        f32::from_bits(1),
        f32::MAX,
        16_777_216.0,
        16_777_217.0,
        16_777_215.0,
        8_388_609.0,
        1e10,
        1e-10,
        1.000_000_1,
        0.999_999_94,
        127.0,
        128.0,
        149.0,
        150.0,
    ];
    let neg: Vec<f32> = v.iter().map(|x| -x).collect();
    v.extend(neg);
    v
}

fn binary(f: PreciseFn, structured: impl Fn(&mut Rng) -> (f32, f32)) {
    let syms = symbols();
    let op = MapOp::VecPrecise(f);
    let mut rng = Rng(0x7ec_4a7);
    let (mut x, mut y) = (Vec::new(), Vec::new());
    // Uniform random bit patterns of both arguments.
    for _ in 0..1_000_000 {
        let b = rng.next_u64();
        x.push(f32::from_bits(b as u32));
        y.push(f32::from_bits((b >> 32) as u32));
    }
    for _ in 0..2_000_000 {
        let (a, b) = structured(&mut rng);
        x.push(a);
        y.push(b);
    }
    let specials = binary_specials();
    let (mut sx, mut sy) = (Vec::new(), Vec::new());
    for &a in &specials {
        for &b in &specials {
            sx.push(a);
            sy.push(b);
        }
    }
    x.extend(&sx);
    y.extend(&sy);
    pad4(&mut x, 1.0);
    pad4(&mut y, 1.0);
    pad4(&mut sx, 1.0);
    pad4(&mut sy, 1.0);
    for (isa, t) in targets() {
        let k = Kernels::compile(&t, &syms, &[op]);
        let out = k.run(op, Width::X4, &x, Some(&y));
        let (ulp, at_x, at_y, real) = check(isa, f, &x, Some(&y), &out);
        let out = k.run(op, Width::X4, &sx, Some(&sy));
        check_vs_libm(isa, f, &sx, Some(&sy), &out);
        eprintln!(
            "vecmath {isa} {}: max {ulp} ulp (at {at_x:e}, {at_y:e}; {real:.3} ulp from the exact value in inline lanes) over {} inputs",
            f.symbol().name,
            x.len()
        );
    }
}

#[test]
fn sin() {
    unary(PreciseFn::Sin);
}

#[test]
fn cos() {
    unary(PreciseFn::Cos);
}

#[test]
fn tan() {
    unary(PreciseFn::Tan);
}

#[test]
fn asin() {
    unary(PreciseFn::Asin);
}

#[test]
fn acos() {
    unary(PreciseFn::Acos);
}

#[test]
fn atan() {
    unary(PreciseFn::Atan);
}

#[test]
fn exp() {
    unary(PreciseFn::Exp);
}

#[test]
fn exp2() {
    unary(PreciseFn::Exp2);
}

#[test]
fn log() {
    unary(PreciseFn::Log);
}

#[test]
fn log2() {
    unary(PreciseFn::Log2);
}

#[test]
fn log10() {
    unary(PreciseFn::Log10);
}

#[test]
fn atan2() {
    binary(PreciseFn::Atan2, atan2_inputs);
}

/// Both signs, magnitudes over 2^±30 independently.
fn atan2_inputs(rng: &mut Rng) -> (f32, f32) {
    let s = rng.uniform(-30.0, 30.0);
    let y = rng.uniform(-1.0, 1.0) * 2f64.powf(s);
    let x = rng.uniform(-1.0, 1.0) * 2f64.powf(rng.uniform(-30.0, 30.0));
    (y as f32, x as f32)
}

#[test]
fn pow() {
    binary(PreciseFn::Pow, pow_inputs);
}

/// A generator of structured argument pairs.
type Generator = fn(&mut Rng) -> (f32, f32);

/// Four families: moderate arguments, bases near 1 with large exponents, negative bases with
/// integer exponents, and results near overflow and underflow.
fn pow_inputs(rng: &mut Rng) -> (f32, f32) {
    match rng.next_u64() % 4 {
        // Moderate bases and exponents, results across the whole range.
        0 => (
            2f64.powf(rng.uniform(-20.0, 20.0)) as f32,
            rng.uniform(-40.0, 40.0) as f32,
        ),
        // Bases near 1 with large exponents: the accuracy of y·ln x matters most here.
        1 => (
            (1.0 + rng.uniform(-1e-3, 1e-3)) as f32,
            rng.uniform(-1e5, 1e5) as f32,
        ),
        // Negative bases with integer exponents (odd and even).
        2 => (
            -(2f64.powf(rng.uniform(-8.0, 8.0))) as f32,
            (rng.uniform(-30.0, 30.0)).round() as f32,
        ),
        // Results near overflow and underflow, subnormals included.
        _ => {
            let x = 2f64.powf(rng.uniform(-4.0, 4.0));
            let target = rng.uniform(-152.0, 130.0);
            (x as f32, (target / x.log2()) as f32)
        }
    }
}

/// Results that are exact (or exact ties) come out exactly, as from libm: powers of two from
/// exp2 and pow (2^-150 is a tie that rounds to 0), log2 of powers of two, log10 of powers of
/// ten, and the trivial values.
#[test]
fn exact_cases() {
    let syms = symbols();
    let mut cases: Vec<(PreciseFn, f32, f32)> = Vec::new();
    for k in -160..=130 {
        let k = k as f32;
        cases.push((PreciseFn::Exp2, k, 0.0));
        cases.push((PreciseFn::Pow, 2.0, k));
        cases.push((PreciseFn::Pow, 0.5, -k));
        cases.push((PreciseFn::Pow, 4.0, k / 2.0));
        if (-149.0..128.0).contains(&k) {
            cases.push((PreciseFn::Log2, 2f32.powf(k), 0.0));
        }
    }
    for k in 0..=10 {
        cases.push((PreciseFn::Log10, 10f32.powi(k), 0.0));
    }
    for (f, x) in [
        (PreciseFn::Exp, 0.0),
        (PreciseFn::Log, 1.0),
        (PreciseFn::Cos, 0.0),
        (PreciseFn::Acos, 1.0),
        (PreciseFn::Asin, 1.0),
        (PreciseFn::Acos, -1.0),
        (PreciseFn::Atan, 1.0),
    ] {
        cases.push((f, x, 0.0));
    }
    for (isa, t) in targets() {
        let ops: Vec<MapOp> = [
            PreciseFn::Exp2,
            PreciseFn::Pow,
            PreciseFn::Log2,
            PreciseFn::Log10,
            PreciseFn::Exp,
            PreciseFn::Log,
            PreciseFn::Cos,
            PreciseFn::Acos,
            PreciseFn::Asin,
            PreciseFn::Atan,
        ]
        .into_iter()
        .map(MapOp::VecPrecise)
        .collect();
        let k = Kernels::compile(&t, &syms, &ops);
        for &(f, x, y) in &cases {
            let op = MapOp::VecPrecise(f);
            let y4 = (f.symbol().arity == 2).then_some([y; 4]);
            let out = k.run(op, Width::X4, &[x; 4], y4.as_ref().map(|y| &y[..]));
            let l = direct(f, x, y);
            assert_eq!(
                out[0].to_bits(),
                l.to_bits(),
                "{isa} {}({x:e}, {y:e}) = {:e}, libm {l:e}",
                f.symbol().name,
                out[0]
            );
        }
    }
}

#[test]
fn fmod_is_not_inline() {
    assert!(!vecmath::supports(PreciseFn::Fmod));
    // The kernel still works: libm per lane.
    let syms = symbols();
    let op = MapOp::VecPrecise(PreciseFn::Fmod);
    let (x, y) = ([5.5f32, -7.0, 1.0, 3.0], [2.0f32, 3.0, 0.0, 1.5]);
    for (isa, t) in targets() {
        let k = Kernels::compile(&t, &syms, &[op]);
        let out = k.run(op, Width::X4, &x, Some(&y));
        for i in 0..4 {
            let l = direct(PreciseFn::Fmod, x[i], y[i]);
            assert!(
                l.to_bits() == out[i].to_bits() || (l.is_nan() && out[i].is_nan()),
                "{isa}"
            );
        }
    }
}

/// The inline code makes no call: none at all for most functions, and for sin/cos/tan only the
/// four libm calls of the huge-argument branch, in a cold block entered by a vector test.
#[test]
fn the_common_path_makes_no_call() {
    use cranelift_codegen::ir::{AbiParam, InstBuilder};
    use cranelift_module::Linkage;
    use metasl_codegen::Emit;
    use metasl_codegen::jit::Jit;
    use metasl_codegen::precise::PreciseCalls;

    let syms = symbols();
    for (isa, t) in targets() {
        let mut jit = Jit::new(&t, &syms).expect("jit");
        jit.keep_disassembly();
        let imports = jit
            .declare_precise_imports(&PreciseFn::ALL)
            .expect("imports");
        let features = jit.features();
        for f in PreciseFn::ALL.into_iter().filter(|&f| vecmath::supports(f)) {
            let arity = f.symbol().arity;
            let mut sig = jit.make_signature();
            sig.params
                .extend(vec![AbiParam::new(Width::X4.float_ty()); arity]);
            sig.returns.push(AbiParam::new(Width::X4.float_ty()));
            let id = jit
                .declare_function(&format!("v_{}", f.symbol().name), Linkage::Local, &sig)
                .expect("declare");
            jit.define_function(id, |b, module| {
                let blk = b.create_block();
                b.append_block_params_for_function_params(blk);
                b.switch_to_block(blk);
                let args = b.block_params(blk).to_vec();
                let mut calls = PreciseCalls::new(&imports);
                let mut e = Emit::new(b, Width::X4, features);
                let r = vecmath::emit(&mut e, module, &mut calls, f, &args).expect("inline");
                b.ins().return_(&[r]);
                Ok(())
            })
            .expect("define");
            let text = jit.last_disassembly().expect("kept");
            if std::env::var_os("VECMATH_DUMP").is_some() {
                eprintln!("{isa} {}:\n{text}", f.symbol().name);
            }
            let text = text.to_owned();
            let (clif, asm) = text
                .split_once("\n}\n")
                .expect("CLIF, then the machine code");
            let mut cold = false;
            let mut clif_calls = 0;
            for line in clif.lines() {
                if line.starts_with("block") {
                    cold = line.ends_with(" cold:");
                }
                if line.contains(" call ") {
                    clif_calls += 1;
                    assert!(
                        cold,
                        "{isa} {}: call outside a cold block:\n{clif}",
                        f.symbol().name
                    );
                }
            }
            let asm_calls = asm
                .lines()
                .filter(|l| l.trim_start().starts_with("call"))
                .count();
            eprintln!(
                "vecmath {isa} {}: {} lines of machine code",
                f.symbol().name,
                asm.lines().count()
            );
            let trig = matches!(f, PreciseFn::Sin | PreciseFn::Cos | PreciseFn::Tan);
            let want = if trig { 4 } else { 0 };
            if std::env::var_os("VECMATH_DUMP").is_some() {
                let name = format!("k_{}", f.symbol().name);
                metasl_codegen::kernel::define_map_kernel(
                    &mut jit,
                    &name,
                    MapOp::VecPrecise(f),
                    Width::X4,
                )
                .expect("kernel");
                eprintln!(
                    "KERNEL {isa} {}:\n{}",
                    f.symbol().name,
                    jit.last_disassembly().expect("kept")
                );
            }
            assert_eq!(
                (clif_calls, asm_calls),
                (want, want),
                "{isa} {}:\n{text}",
                f.symbol().name
            );
        }
    }
}

/// A denser sweep than the default tests, for a measurement: every `VECMATH_STRIDE`-th bit pattern
/// (default 61; 1 is exhaustive) for every one-argument function on both ISAs, in chunks.
/// `cargo test -p metasl-codegen --test it vecmath::dense_sweep -- --ignored --nocapture`
#[test]
#[ignore = "minutes; a measurement, run by hand"]
fn dense_sweep() {
    let stride: u32 = std::env::var("VECMATH_STRIDE")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(61);
    let syms = symbols();
    let fns: Vec<PreciseFn> = PreciseFn::ALL
        .into_iter()
        .filter(|&f| f.symbol().arity == 1 && vecmath::supports(f))
        .collect();
    let ops: Vec<MapOp> = fns.iter().map(|&f| MapOp::VecPrecise(f)).collect();
    for (isa, t) in targets() {
        let k = Kernels::compile(&t, &syms, &ops);
        for &f in &fns {
            let op = MapOp::VecPrecise(f);
            let (mut ulp, mut real, mut n) = (0, 0.0f64, 0u64);
            let mut bits = (0..=u32::MAX).step_by(stride as usize).peekable();
            while bits.peek().is_some() {
                let mut x: Vec<f32> = bits.by_ref().take(1 << 20).map(f32::from_bits).collect();
                pad4(&mut x, 0.0);
                let out = k.run(op, Width::X4, &x, None);
                let (u, _, _, r) = check(isa, f, &x, None, &out);
                ulp = ulp.max(u);
                real = real.max(r);
                n += x.len() as u64;
            }
            eprintln!(
                "dense {isa} {}: max {ulp} ulp, {real:.3} ulp from the exact value in inline lanes, {n} inputs (stride {stride})",
                f.symbol().name
            );
        }
    }
}

/// The two-argument functions, for a measurement: 20 million random bit-pattern pairs and 20
/// million from the structured generators of the tests above, per ISA.
/// `cargo test -p metasl-codegen --test it vecmath::dense_pairs -- --ignored --nocapture`
#[test]
#[ignore = "minutes; a measurement, run by hand"]
fn dense_pairs() {
    let syms = symbols();
    let gens: [(PreciseFn, Generator); 2] = [
        (PreciseFn::Atan2, atan2_inputs),
        (PreciseFn::Pow, pow_inputs),
    ];
    for (isa, t) in targets() {
        let ops: Vec<MapOp> = gens.iter().map(|g| MapOp::VecPrecise(g.0)).collect();
        let k = Kernels::compile(&t, &syms, &ops);
        for (f, generate) in gens {
            let op = MapOp::VecPrecise(f);
            let mut rng = Rng(0xde_75e);
            let (mut ulp, mut real) = (0, 0.0f64);
            for chunk in 0..40 {
                let (mut x, mut y) = (Vec::new(), Vec::new());
                for _ in 0..1_000_000 {
                    let (a, b) = if chunk % 2 == 0 {
                        let b = rng.next_u64();
                        (f32::from_bits(b as u32), f32::from_bits((b >> 32) as u32))
                    } else {
                        generate(&mut rng)
                    };
                    x.push(a);
                    y.push(b);
                }
                let out = k.run(op, Width::X4, &x, Some(&y));
                let (u, _, _, r) = check(isa, f, &x, Some(&y), &out);
                ulp = ulp.max(u);
                real = real.max(r);
            }
            eprintln!(
                "dense {isa} {}: max {ulp} ulp, {real:.3} ulp from the exact value, 40000000 input pairs",
                f.symbol().name
            );
        }
    }
}
