//! Accuracy sweeps of the fast-math emitters against f64 references, at both widths and on
//! the native and SSE2-baseline ISAs. The bounds are read from the table in the
//! `metasl_codegen::fastmath` module docs, so the documentation is what gets checked.

use crate::support::{Kernels, Rng, bit_sweep, linspace, targets, ulp_diff};
use metasl_codegen::Width;
use metasl_codegen::fastmath::FastFn;
use metasl_codegen::kernel::MapOp;

type Reference = fn(f64, f64) -> f64;
/// First-argument values and, for two-argument functions, second-argument values.
type Inputs = (Vec<f32>, Option<Vec<f32>>);

/// One row of the accuracy table: a function over a named domain.
struct Sweep {
    f: FastFn,
    domain: &'static str,
    reference: Reference,
    inputs: fn() -> Inputs,
}

fn signed(v: Vec<f32>) -> Vec<f32> {
    v.iter().flat_map(|&x| [x, -x]).collect()
}

const PI: f64 = std::f64::consts::PI;

fn trig_small() -> Inputs {
    let mut v = linspace(-PI, PI, 100_001);
    v.extend(signed(bit_sweep(1e-30, std::f32::consts::PI, 9_973)));
    (v, None)
}

fn trig_large() -> Inputs {
    let lim = 8192.0 * PI;
    let mut v = linspace(-lim, lim, 400_001);
    v.extend(signed(bit_sweep(1e-30, lim as f32, 4_001)));
    (v, None)
}

fn unit_interval() -> Inputs {
    let mut v = linspace(-1.0, 1.0, 200_001);
    v.extend(signed(bit_sweep(1e-38, 1.0, 3_001)));
    (v, None)
}

fn all_finite() -> Inputs {
    let mut v = signed(bit_sweep(0.0, f32::MAX, 7_919));
    v.extend(linspace(-10.0, 10.0, 100_001));
    (v, None)
}

fn all_positive() -> Inputs {
    let mut v = bit_sweep(f32::from_bits(1), f32::MAX, 3_917);
    v.extend(linspace(0.5, 2.0, 100_001));
    (v, None)
}

fn exp_domain() -> Inputs {
    let mut v = linspace(-103.9, 88.7, 300_001);
    v.extend(signed(bit_sweep(1e-30, 88.0, 2_003)));
    (v, None)
}

fn exp2_domain() -> Inputs {
    let mut v = linspace(-149.9, 127.99, 300_001);
    v.extend(signed(bit_sweep(1e-30, 127.0, 2_003)));
    (v, None)
}

fn atan2_pairs() -> Inputs {
    let mut rng = Rng(0x5eed_a7a2);
    let n = 200_000;
    let mut ys = Vec::with_capacity(n + 20_000);
    let mut xs = Vec::with_capacity(n + 20_000);
    for _ in 0..n {
        // log-uniform magnitudes over the whole finite range, random signs
        let mag = |r: &mut Rng| {
            let e = r.uniform(-120.0, 120.0);
            let s = if r.next_u64() & 1 == 0 { 1.0 } else { -1.0 };
            (s * 2f64.powf(e)) as f32
        };
        ys.push(mag(&mut rng));
        xs.push(mag(&mut rng));
    }
    for i in 0..20_000 {
        let a = -PI + 2.0 * PI * i as f64 / 20_000.0;
        ys.push(a.sin() as f32);
        xs.push(a.cos() as f32);
    }
    (ys, Some(xs))
}

fn pow_shader() -> Inputs {
    let mut rng = Rng(0x0070_0bed);
    let n = 300_000;
    let mut xs = Vec::with_capacity(n);
    let mut ys = Vec::with_capacity(n);
    for _ in 0..n {
        xs.push(2f64.powf(rng.uniform(-10.0, 10.0)) as f32);
        ys.push(rng.uniform(-4.0, 4.0) as f32);
    }
    (xs, Some(ys))
}

fn pow_wide() -> Inputs {
    let mut rng = Rng(0x0070_0bee);
    let n = 300_000;
    let mut xs = Vec::with_capacity(n);
    let mut ys = Vec::with_capacity(n);
    while xs.len() < n {
        let x = 2f64.powf(rng.uniform(-126.0, 127.0));
        let y = rng.uniform(-64.0, 64.0);
        let r = x.powf(y);
        // results in the normal range only
        if (1.2e-38..3.4e38).contains(&r) {
            xs.push(x as f32);
            ys.push(y as f32);
        }
    }
    (xs, Some(ys))
}

fn sweeps() -> Vec<Sweep> {
    let s = |f, domain, reference: Reference, inputs| Sweep {
        f,
        domain,
        reference,
        inputs,
    };
    vec![
        s(FastFn::Sin, "[-π, π]", |x, _| x.sin(), trig_small),
        s(FastFn::Sin, "\\|x\\| <= 8192π", |x, _| x.sin(), trig_large),
        s(FastFn::Cos, "[-π, π]", |x, _| x.cos(), trig_small),
        s(FastFn::Cos, "\\|x\\| <= 8192π", |x, _| x.cos(), trig_large),
        s(FastFn::Tan, "[-π, π]", |x, _| x.tan(), trig_small),
        s(FastFn::Tan, "\\|x\\| <= 8192π", |x, _| x.tan(), trig_large),
        s(FastFn::Asin, "[-1, 1]", |x, _| x.asin(), unit_interval),
        s(FastFn::Acos, "[-1, 1]", |x, _| x.acos(), unit_interval),
        s(FastFn::Atan, "all finite", |x, _| x.atan(), all_finite),
        s(
            FastFn::Atan2,
            "all finite pairs",
            |y, x| y.atan2(x),
            atan2_pairs,
        ),
        s(FastFn::Exp, "[-103.9, 88.7]", |x, _| x.exp(), exp_domain),
        s(FastFn::Exp2, "[-149.9, 128)", |x, _| x.exp2(), exp2_domain),
        s(FastFn::Log, "(0, inf)", |x, _| x.ln(), all_positive),
        s(FastFn::Log2, "(0, inf)", |x, _| x.log2(), all_positive),
        s(FastFn::Log10, "(0, inf)", |x, _| x.log10(), all_positive),
        s(
            FastFn::Pow,
            "x in [2^-10, 2^10], \\|y\\| <= 4",
            |x, y| x.powf(y),
            pow_shader,
        ),
        s(
            FastFn::Pow,
            "normal results, \\|y\\| <= 64",
            |x, y| x.powf(y),
            pow_wide,
        ),
        s(FastFn::Sqrt, "(0, inf)", |x, _| x.sqrt(), all_positive),
        s(
            FastFn::Rsqrt,
            "(0, inf)",
            |x, _| 1.0 / x.sqrt(),
            all_positive,
        ),
    ]
}

#[derive(Debug, Default, Clone, Copy)]
struct Stats {
    max_ulp: u64,
    worst_ulp_at: (f32, f32),
    max_abs: f64,
    worst_abs_at: (f32, f32),
}

fn measure(k: &Kernels, sw: &Sweep) -> Stats {
    let (x, y) = (sw.inputs)();
    let op = MapOp::Fast(sw.f);
    let s = k.run(op, Width::Scalar, &x, y.as_deref());
    let v = k.run(op, Width::X4, &x, y.as_deref());
    let mut st = Stats::default();
    for i in 0..x.len() {
        assert_eq!(
            s[i].to_bits(),
            v[i].to_bits(),
            "{} scalar/f32x4 differ at x={:e} y={:?}",
            sw.f.name(),
            x[i],
            y.as_ref().map(|y| y[i])
        );
        let yi = y.as_ref().map_or(0.0, |y| y[i]);
        let exact = (sw.reference)(f64::from(x[i]), f64::from(yi));
        let u = ulp_diff(s[i], exact as f32);
        if u > st.max_ulp {
            st.max_ulp = u;
            st.worst_ulp_at = (x[i], yi);
        }
        let a = (f64::from(s[i]) - exact).abs();
        if a > st.max_abs || (a.is_nan() && !st.max_abs.is_nan()) {
            st.max_abs = a;
            st.worst_abs_at = (x[i], yi);
        }
    }
    st
}

/// A row of the docs table: (function, domain, max ulp, max abs error).
fn doc_bounds() -> Vec<(String, String, Option<u64>, Option<f64>)> {
    let src = include_str!("../../src/fastmath.rs");
    let mut rows = Vec::new();
    for line in src.lines() {
        let Some(row) = line.strip_prefix("//! | ") else {
            continue;
        };
        let cols: Vec<&str> = row
            .trim_end_matches('|')
            .split(" | ")
            .map(str::trim)
            .collect();
        if cols.len() != 4 || cols[0] == "function" || cols[0].starts_with("---") {
            continue;
        }
        let ulp = cols[2]
            .strip_suffix(" ulp")
            .map(|u| u.parse().expect("ulp bound"));
        let abs = (cols[3] != "–").then(|| cols[3].parse().expect("abs bound"));
        rows.push((cols[0].to_owned(), cols[1].to_owned(), ulp, abs));
    }
    rows
}

#[test]
fn accuracy_matches_the_documented_bounds() {
    let bounds = doc_bounds();
    let sweeps = sweeps();
    assert_eq!(bounds.len(), sweeps.len(), "one docs row per sweep");
    let ops: Vec<MapOp> = FastFn::ALL.iter().map(|&f| MapOp::Fast(f)).collect();
    let mut failures = Vec::new();
    for (isa, target) in targets() {
        let k = Kernels::compile(&target, &[], &ops);
        for sw in &sweeps {
            let st = measure(&k, sw);
            println!(
                "{isa:8} {:6} {:36} max {:>6} ulp at {:?}   max abs {:.3e} at {:?}",
                sw.f.name(),
                sw.domain,
                st.max_ulp,
                st.worst_ulp_at,
                st.max_abs,
                st.worst_abs_at
            );
            let row = bounds
                .iter()
                .find(|r| r.0 == sw.f.name() && r.1 == sw.domain)
                .unwrap_or_else(|| panic!("no docs row for {} over {}", sw.f.name(), sw.domain));
            if let Some(u) = row.2
                && st.max_ulp > u
            {
                failures.push(format!(
                    "{isa} {} {}: {} ulp > {u}",
                    row.0, row.1, st.max_ulp
                ));
            }
            // A NaN error counts as exceeding the bound.
            if let Some(a) = row.3
                && st.max_abs.partial_cmp(&a).is_none_or(|o| o.is_gt())
            {
                failures.push(format!(
                    "{isa} {} {}: abs {:e} > {a:e}",
                    row.0, row.1, st.max_abs
                ));
            }
        }
    }
    assert!(
        failures.is_empty(),
        "bounds exceeded:\n{}",
        failures.join("\n")
    );
}
