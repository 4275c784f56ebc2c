//! Shading benchmarks: MetaSL shaders run through the Cranelift JIT (precise and fast math) against the
//! same algorithms written in plain Rust with glam, plus compile time and embedding-API call overhead.
//!
//! ```text
//! CARGO_TARGET_DIR=/work/target-bench cargo bench --bench shading
//! CARGO_TARGET_DIR=/work/target-bench cargo bench --bench shading -- per_point   # one group only
//! ```
//!
//! Groups:
//! * `per_point/<shader>/{jit_precise,jit_fast,native,...}`: one iteration shades all `N` points; the JIT
//!   loop writes the point into a `StateBlock` (`set_float3` / `set_texture_coordinate`), calls
//!   `Instance::shade` and reads the outputs with `Instance::read_floats`; the native loop calls the
//!   Rust function on the point. Inputs and outputs go through `black_box` in both loops.
//!   `jit_precise_budget` and `jit_precise_budget_interrupt` are `jit_precise` compiled with budget
//!   checks, and with budget and interrupt checks (`EngineConfig::budget`, `interruptible`): their cost.
//! * `api/*`: the embedding API's per-call cost on an (almost) empty shader and an identity global
//!   function, so shading work can be told apart from call overhead.
//! * `per_point/<shader>/{quad_precise,quad_fast}`: the same points through the quad kernel
//!   (`Instance::shade_batch` over a `StateBatch` the loop fills from per-variable arrays with the bulk
//!   setters `set_floats_all` / `set_texture_coordinates`), and
//!   `native_runtime_inputs_host_features`: the native loop compiled for the host's SSE4.1/AVX2/FMA
//!   (the native functions are `#[inline(always)]` so the feature-enabled loop compiles them too).
//! * `image/*`: `Instance::shade_image` on a 256 x 128 image on one thread and on all cores (marble), and
//!   a bump shader with `ddx`/`ddy` against the same shader with `h * 0.0` slopes.
//!
//! The shading points, the native references and the state each shader reads are in
//! `benches/shading/shaders.rs`; this file is the harness.
//! * `compile/<shader>/{precise,fast,fast_compile}`: `Engine::compile` from source to a callable unit.
//!
//! Before measuring, every shader is run on all `N` points in both math modes and compared with the
//! native version; the benchmark panics when they disagree beyond the stated tolerance.
//!
//! `docs/benchmarks.md` has the figures and their analysis.

// `criterion_group!` defines an undocumented public function.
#![allow(missing_docs)]
// `!(a > b)` is deliberate here: it is true for NaN, as the dialect's formulas need.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use metasl::interp::Value;
use metasl::ir::FunctionKind;
use metasl::jit::StateVar;
use metasl::{Engine, EngineConfig, FloatOutput, Instance, MathMode, StateBatch, StateBlock, Unit};
use std::hint::black_box;
use std::time::{Duration, Instant};

/// Shading points per benchmark iteration (and points checked against native).
const N: usize = 512;

#[path = "shading/shaders.rs"]
mod shaders;
use shaders::*;

// ---------------------------------------------------------------------------------------------------
// Harness
// ---------------------------------------------------------------------------------------------------

fn engine(math: MathMode, fast_compile: bool) -> Engine {
    engine_with(math, fast_compile, false)
}

/// An engine; `specialize`: each instance's `main` is compiled with its input values as constants.
fn engine_with(math: MathMode, fast_compile: bool, specialize: bool) -> Engine {
    Engine::new(EngineConfig {
        math,
        fast_compile,
        specialize,
        ..EngineConfig::default()
    })
    .expect("engine for the host")
}

fn compile(engine: &Engine, src: &str, name: &str) -> Unit {
    match engine.compile(src, name) {
        Ok(u) => u,
        Err(e) => panic!("{name} does not compile:\n{e}"),
    }
}

/// Outputs `(name, lanes)` read after each `shade`, concatenated; at most 8 floats.
type Outputs = &'static [(&'static str, usize)];

/// Output handles of an instance, looked up once by name (as a renderer would).
fn output_handles(inst: &Instance, outputs: Outputs) -> Vec<FloatOutput> {
    outputs
        .iter()
        .map(|(name, _)| inst.float_output(name).expect("float output"))
        .collect()
}

/// Shades one point with the JIT and reads the outputs into `out`.
#[inline]
fn jit_point(
    inst: &mut Instance,
    st: &mut StateBlock,
    set: fn(&mut StateBlock, &Point),
    outputs: &[FloatOutput],
    p: &Point,
    out: &mut [f32; 8],
) {
    set(st, p);
    inst.shade(st).expect("shade");
    let mut at = 0;
    for &o in outputs {
        at += inst.read_output(o, &mut out[at..]);
    }
}

/// Tolerances for one math mode: |jit - native| <= abs + rel * |native|.
#[derive(Clone, Copy)]
struct Tol {
    abs: f32,
    rel: f32,
}

struct Shader<F> {
    /// Benchmark and file name.
    name: &'static str,
    src: &'static str,
    shader: &'static str,
    outputs: Outputs,
    set_state: fn(&mut StateBlock, &Point),
    /// The same state as `set_state`, for every point of a batch at once (quad kernels).
    fill_batch: fn(&mut StateBatch, &SoaPoints),
    native: F,
    precise_tol: Tol,
    fast_tol: Tol,
}

/// Checks JIT against native on every point and panics on a disagreement; returns the maximum
/// absolute difference.
fn check<F: Fn(&Point) -> [f32; 8]>(
    s: &Shader<F>,
    inst: &mut Instance,
    pts: &[Point],
    tol: Tol,
    mode: &str,
) -> f32 {
    let mut st = StateBlock::new();
    let lanes: usize = s.outputs.iter().map(|o| o.1).sum();
    let handles = output_handles(inst, s.outputs);
    let mut max_diff = 0.0f32;
    for (i, p) in pts.iter().enumerate() {
        let mut got = [0.0f32; 8];
        jit_point(inst, &mut st, s.set_state, &handles, p, &mut got);
        let d = agree(s, &got[..lanes], i, p, tol, mode);
        max_diff = max_diff.max(d);
    }
    max_diff
}

/// The largest |jit - native| over the lanes of point `i`; panics when one is beyond `tol`.
fn agree<F: Fn(&Point) -> [f32; 8]>(
    s: &Shader<F>,
    got: &[f32],
    i: usize,
    p: &Point,
    tol: Tol,
    mode: &str,
) -> f32 {
    let want = (s.native)(p);
    let mut max_diff = 0.0f32;
    for (k, (g, w)) in got.iter().zip(&want).enumerate() {
        let d = (g - w).abs();
        if !(d <= tol.abs + tol.rel * w.abs()) {
            panic!(
                "{} ({mode}): JIT and native disagree at point {i} {p:?}, lane {k}:\n  jit    {got:?}\n  native {:?}",
                s.name,
                &want[..got.len()]
            );
        }
        max_diff = max_diff.max(d);
    }
    max_diff
}

fn per_point<F: Fn(&Point) -> [f32; 8], D: Fn(&Point) -> [f32; 8]>(
    c: &mut Criterion,
    s: Shader<F>,
    native_dynamic: D,
) {
    let pts = points();
    let instance = |math, specialize| {
        compile(&engine_with(math, false, specialize), s.src, s.name)
            .instantiate(s.shader, &[])
            .expect("instantiate")
    };
    // The generic precise code with the checks of bounded execution, against `jit_precise` without.
    let checked_instance = |budget: bool, interruptible: bool| {
        let engine = Engine::new(EngineConfig {
            budget: budget.then_some(1 << 40),
            interruptible,
            ..EngineConfig::default()
        })
        .expect("engine for the host");
        compile(&engine, s.src, s.name)
            .instantiate(s.shader, &[])
            .expect("instantiate")
    };
    let mut jits = [
        (
            "jit_precise",
            instance(MathMode::Precise, false),
            s.precise_tol,
        ),
        ("jit_fast", instance(MathMode::Fast, false), s.fast_tol),
        (
            "jit_precise_specialized",
            instance(MathMode::Precise, true),
            s.precise_tol,
        ),
        (
            "jit_fast_specialized",
            instance(MathMode::Fast, true),
            s.fast_tol,
        ),
        (
            "jit_precise_budget",
            checked_instance(true, false),
            s.precise_tol,
        ),
        (
            "jit_precise_budget_interrupt",
            checked_instance(true, true),
            s.precise_tol,
        ),
    ];
    for (label, inst, tol) in &mut jits {
        let d = check(&s, inst, &pts, *tol, label);
        eprintln!(
            "check {} {label}: {} points agree with native; max |jit - native| {d:.3e}",
            s.name,
            pts.len()
        );
    }
    for p in &pts {
        assert_eq!(
            (s.native)(p),
            native_dynamic(p),
            "{}: native variants",
            s.name
        );
    }

    // Quad kernels through the batched API, generic code in both math modes.
    let mut quads = [
        (
            "quad_precise",
            instance(MathMode::Precise, false),
            s.precise_tol,
        ),
        ("quad_fast", instance(MathMode::Fast, false), s.fast_tol),
    ];
    for (label, inst, tol) in &mut quads {
        let d = check_batch(&s, inst, &pts, *tol, label);
        eprintln!(
            "check {} {label}: {} points agree with native; max |quad - native| {d:.3e}",
            s.name,
            pts.len()
        );
    }

    interleaved_ratios(&s, &pts, &native_dynamic, &mut jits, &mut quads);

    let mut g = c.benchmark_group(format!("per_point/{}", s.name));
    g.throughput(Throughput::Elements(pts.len() as u64));
    for (label, inst, _) in &mut jits {
        let mut st = StateBlock::new();
        let handles = output_handles(inst, s.outputs);
        g.bench_function(*label, |b| {
            b.iter(|| {
                let mut out = [0.0f32; 8];
                for p in black_box(&pts[..]) {
                    jit_point(inst, &mut st, s.set_state, &handles, black_box(p), &mut out);
                    black_box(&out);
                }
            })
        });
    }
    let lanes: usize = s.outputs.iter().map(|o| o.1).sum();
    let soa = SoaPoints::new(&pts);
    for (label, inst, _) in &mut quads {
        let handles = output_handles(inst, s.outputs);
        let mut batch = StateBatch::new(pts.len());
        let mut out = vec![0.0f32; pts.len() * lanes];
        g.bench_function(*label, |b| {
            b.iter(|| {
                jit_batch(
                    inst,
                    &mut batch,
                    s.fill_batch,
                    &handles,
                    black_box(&soa),
                    &mut out,
                );
                black_box(&out);
            })
        });
    }
    g.bench_function("native", |b| {
        b.iter(|| {
            for p in black_box(&pts[..]) {
                black_box((s.native)(black_box(p)));
            }
        })
    });
    if native_host_loop(&native_dynamic, &pts[..1]).is_some() {
        g.bench_function("native_runtime_inputs_host_features", |b| {
            b.iter(|| native_host_loop(&native_dynamic, black_box(&pts[..])))
        });
    }
    // The inputs behind `black_box`: what a renderer's compiled-in shader sees (material parameters
    // known only at run time), and the fair reference for the generic (unspecialised) JIT code.
    g.bench_function("native_runtime_inputs", |b| {
        b.iter(|| {
            for p in black_box(&pts[..]) {
                black_box(native_dynamic(black_box(p)));
            }
        })
    });
    g.finish();
}

/// Shades all points through the quad kernel ([`Instance::shade_batch`]): the batch is filled with the
/// points' state from its arrays (the bulk setters), as the single-point loop writes each point's
/// state, then shaded.
fn jit_batch(
    inst: &mut Instance,
    batch: &mut StateBatch,
    fill: fn(&mut StateBatch, &SoaPoints),
    outputs: &[FloatOutput],
    pts: &SoaPoints,
    out: &mut [f32],
) {
    fill(batch, pts);
    inst.shade_batch(batch, outputs, out).expect("shade_batch");
}

/// Checks the quad kernel's results against native on every point, as [`check`] does for single-point
/// calls; returns the maximum absolute difference.
fn check_batch<F: Fn(&Point) -> [f32; 8]>(
    s: &Shader<F>,
    inst: &mut Instance,
    pts: &[Point],
    tol: Tol,
    mode: &str,
) -> f32 {
    let lanes: usize = s.outputs.iter().map(|o| o.1).sum();
    let handles = output_handles(inst, s.outputs);
    let mut batch = StateBatch::new(pts.len());
    let mut out = vec![0.0f32; pts.len() * lanes];
    jit_batch(
        inst,
        &mut batch,
        s.fill_batch,
        &handles,
        &SoaPoints::new(pts),
        &mut out,
    );
    let mut max_diff = 0.0f32;
    for (i, p) in pts.iter().enumerate() {
        let d = agree(s, &out[i * lanes..(i + 1) * lanes], i, p, tol, mode);
        max_diff = max_diff.max(d);
    }
    max_diff
}

/// The native loop built for the host's vector features (SSE4.1, AVX2, FMA), the fair opponent of code
/// Cranelift builds for the host; the plain [`native_loop`] is built for the x86-64 baseline. The native
/// shader functions are `#[inline(always)]`, so they are compiled into it with those features. `None`
/// when the host lacks them.
#[allow(unsafe_code)]
fn native_host_loop<G: Fn(&Point) -> [f32; 8]>(f: &G, pts: &[Point]) -> Option<()> {
    #[cfg(target_arch = "x86_64")]
    {
        #[target_feature(enable = "sse4.1,avx2,fma")]
        fn with_features<G: Fn(&Point) -> [f32; 8]>(f: &G, pts: &[Point]) {
            for p in black_box(pts) {
                black_box(f(black_box(p)));
            }
        }
        if std::is_x86_feature_detected!("sse4.1")
            && std::is_x86_feature_detected!("avx2")
            && std::is_x86_feature_detected!("fma")
        {
            // SAFETY: the features `with_features` is compiled for were detected on this CPU.
            unsafe { with_features(f, pts) };
            return Some(());
        }
    }
    let _ = (f, pts);
    None
}

/// The native loop at the x86-64 baseline.
fn native_loop<G: Fn(&Point) -> [f32; 8]>(f: &G, pts: &[Point]) {
    for p in black_box(pts) {
        black_box(f(black_box(p)));
    }
}

/// Rounds of the interleaved measurement.
const ROUNDS: usize = 1000;

/// JIT-to-native time ratios measured interleaved, next to criterion's figures: each of [`ROUNDS`]
/// rounds times the native loop, the native loop with run-time inputs and every JIT variant once over
/// all points, back to back; the minimum over the rounds is kept for each (the least disturbed pass: on a
/// shared machine, load from elsewhere only ever adds time, and it hits all variants of a round alike).
fn interleaved_ratios<F: Fn(&Point) -> [f32; 8], D: Fn(&Point) -> [f32; 8]>(
    s: &Shader<F>,
    pts: &[Point],
    native_dynamic: &D,
    jits: &mut [(&'static str, Instance, Tol)],
    quads: &mut [(&'static str, Instance, Tol)],
) {
    fn time(f: impl FnOnce()) -> f64 {
        let t = Instant::now();
        f();
        t.elapsed().as_secs_f64()
    }
    let handles: Vec<Vec<FloatOutput>> = jits
        .iter()
        .map(|(_, inst, _)| output_handles(inst, s.outputs))
        .collect();
    let quad_handles: Vec<Vec<FloatOutput>> = quads
        .iter()
        .map(|(_, inst, _)| output_handles(inst, s.outputs))
        .collect();
    let lanes: usize = s.outputs.iter().map(|o| o.1).sum();
    let mut batch = StateBatch::new(pts.len());
    let soa = SoaPoints::new(pts);
    let mut out = vec![0.0f32; pts.len() * lanes];
    let host = native_host_loop(native_dynamic, &pts[..1]).is_some();
    let mut st = StateBlock::new();
    let mut best = vec![f64::MAX; 2 + jits.len()];
    let mut best_host = f64::MAX;
    let mut best_quads = vec![f64::MAX; quads.len()];
    for _ in 0..ROUNDS {
        if host {
            let t = time(|| {
                native_host_loop(native_dynamic, pts);
            });
            best_host = best_host.min(t);
        }
        for (k, (_, inst, _)) in quads.iter_mut().enumerate() {
            let t = time(|| {
                jit_batch(
                    inst,
                    &mut batch,
                    s.fill_batch,
                    &quad_handles[k],
                    black_box(&soa),
                    &mut out,
                );
                black_box(&out);
            });
            best_quads[k] = best_quads[k].min(t);
        }
        let t = time(|| {
            for p in black_box(pts) {
                black_box((s.native)(black_box(p)));
            }
        });
        best[0] = best[0].min(t);
        let t = time(|| native_loop(native_dynamic, pts));
        best[1] = best[1].min(t);
        for (k, (_, inst, _)) in jits.iter_mut().enumerate() {
            let t = time(|| {
                let mut out = [0.0f32; 8];
                for p in black_box(pts) {
                    jit_point(
                        inst,
                        &mut st,
                        s.set_state,
                        &handles[k],
                        black_box(p),
                        &mut out,
                    );
                    black_box(&out);
                }
            });
            best[2 + k] = best[2 + k].min(t);
        }
    }
    let ns = |t: f64| t * 1e9 / pts.len() as f64;
    let mut line = format!(
        "ratio {}: native {:.1} ns/pt, native_runtime_inputs {:.1}",
        s.name,
        ns(best[0]),
        ns(best[1])
    );
    for (k, (label, _, _)) in jits.iter().enumerate() {
        // Specialised code knows the inputs as the native code does; generic code is compared with the
        // native code that reads them at run time.
        let reference = if label.ends_with("specialized") {
            best[0]
        } else {
            best[1]
        };
        line += &format!(
            "; {label} {:.1} ({:.2}x)",
            ns(best[2 + k]),
            best[2 + k] / reference
        );
    }
    eprintln!("{line}");
    // Quad kernels (generic code): against the single-point generic code of the same math mode, the
    // baseline native code and the native code built for the host's features.
    let mut line = format!("ratio {} quad:", s.name);
    if host {
        line += &format!(" native_host_features {:.1} ns/pt;", ns(best_host));
    }
    for (k, (label, _, _)) in quads.iter().enumerate() {
        let single = if label.ends_with("fast") {
            "jit_fast"
        } else {
            "jit_precise"
        };
        let single_t = jits
            .iter()
            .position(|j| j.0 == single)
            .map_or(f64::NAN, |i| best[2 + i]);
        line += &format!(
            " {label} {:.1} ns/pt ({:.2}x {single}, {:.2}x native_runtime_inputs",
            ns(best_quads[k]),
            best_quads[k] / single_t,
            best_quads[k] / best[1]
        );
        if host {
            line += &format!(", {:.2}x native_host_features", best_quads[k] / best_host);
        }
        line += ");";
    }
    eprintln!("{line}");
}

fn bench_per_point(c: &mut Criterion) {
    fn pad<const K: usize>(x: [f32; K]) -> [f32; 8] {
        let mut o = [0.0; 8];
        o[..K].copy_from_slice(&x);
        o
    }
    let colour: Outputs = &[("result", 4)];
    per_point(
        c,
        Shader {
            name: "phong",
            src: PHONG_SRC,
            shader: "Bench_phong",
            outputs: colour,
            set_state: phong_state,
            fill_batch: phong_batch,
            native: |p: &Point| pad(phong_native(&PHONG, p)),
            precise_tol: Tol {
                abs: 1e-5,
                rel: 1e-5,
            },
            fast_tol: Tol {
                abs: 1e-4,
                rel: 1e-4,
            },
        },
        |p: &Point| pad(phong_native(black_box(&PHONG), p)),
    );
    per_point(
        c,
        Shader {
            name: "marble",
            src: MARBLE_SRC,
            shader: "Bench_marble",
            outputs: colour,
            set_state: marble_state,
            fill_batch: marble_batch,
            native: |p: &Point| pad(marble_native(&MARBLE, p)),
            precise_tol: Tol {
                abs: 1e-5,
                rel: 1e-5,
            },
            fast_tol: Tol {
                abs: 1e-4,
                rel: 1e-4,
            },
        },
        |p: &Point| pad(marble_native(black_box(&MARBLE), p)),
    );
    per_point(
        c,
        Shader {
            name: "tiles",
            src: TILES_SRC,
            shader: "Bench_tiles",
            outputs: colour,
            set_state: tiles_state,
            fill_batch: tiles_batch,
            native: |p: &Point| pad(tiles_native(&TILES, p)),
            precise_tol: Tol {
                abs: 1e-6,
                rel: 1e-6,
            },
            fast_tol: Tol {
                abs: 1e-6,
                rel: 1e-6,
            },
        },
        |p: &Point| pad(tiles_native(black_box(&TILES), p)),
    );
    per_point(
        c,
        Shader {
            name: "bsdf_select",
            src: BSDF_SRC,
            shader: "Bench_bsdf_select",
            outputs: &[("selection", 4), ("sums", 2)],
            set_state: bsdf_state,
            fill_batch: bsdf_batch,
            native: |p: &Point| pad(bsdf_native(&BSDF, p)),
            precise_tol: Tol {
                abs: 1e-5,
                rel: 1e-5,
            },
            fast_tol: Tol {
                abs: 1e-4,
                rel: 1e-4,
            },
        },
        |p: &Point| pad(bsdf_native(black_box(&BSDF), p)),
    );
}

fn bench_api(c: &mut Criterion) {
    let pts = points();
    let unit = compile(&engine(MathMode::Precise, false), EMPTY_SRC, "empty");
    let mut inst = unit.instantiate("Bench_empty", &[]).expect("instantiate");
    let mut g = c.benchmark_group("api");
    g.throughput(Throughput::Elements(pts.len() as u64));
    let st = StateBlock::new();
    g.bench_function("shade_empty", |b| {
        b.iter(|| {
            for _ in black_box(&pts[..]) {
                inst.shade(black_box(&st)).expect("shade");
            }
        })
    });
    let mut st = StateBlock::new();
    let handles = output_handles(&inst, &[("result", 4)]);
    g.bench_function("shade_empty+state+read", |b| {
        b.iter(|| {
            let mut out = [0.0f32; 8];
            for p in black_box(&pts[..]) {
                jit_point(
                    &mut inst,
                    &mut st,
                    phong_state,
                    &handles,
                    black_box(p),
                    &mut out,
                );
                black_box(&out);
            }
        })
    });
    g.bench_function("state_update_only", |b| {
        b.iter(|| {
            for p in black_box(&pts[..]) {
                phong_state(&mut st, black_box(p));
                black_box(&st);
            }
        })
    });
    g.bench_function("read_floats_only", |b| {
        b.iter(|| {
            let mut out = [0.0f32; 4];
            for _ in black_box(&pts[..]) {
                black_box(inst.read_floats(black_box("result"), &mut out));
                black_box(&out);
            }
        })
    });
    g.bench_function("read_output_only", |b| {
        b.iter(|| {
            let mut out = [0.0f32; 4];
            for _ in black_box(&pts[..]) {
                black_box(inst.read_output(black_box(handles[0]), &mut out));
                black_box(&out);
            }
        })
    });
    g.bench_function("call_identity_float3", |b| {
        b.iter(|| {
            for p in black_box(&pts[..]) {
                let r = unit
                    .call("identity", &[Value::Floats(p.normal.to_vec())])
                    .expect("call");
                black_box(r);
            }
        })
    });
    g.finish();
}

fn bench_compile(c: &mut Criterion) {
    let configs = [
        ("precise", engine(MathMode::Precise, false)),
        ("fast", engine(MathMode::Fast, false)),
        ("fast_compile", engine(MathMode::Precise, true)),
    ];
    for (name, src, shader) in [
        ("phong", PHONG_SRC, Some("Bench_phong")),
        ("marble", MARBLE_SRC, Some("Bench_marble")),
        ("tiles", TILES_SRC, Some("Bench_tiles")),
        ("bsdf_select", BSDF_SRC, Some("Bench_bsdf_select")),
        ("empty", EMPTY_SRC, None),
    ] {
        let module = frontend(src, name);
        let count =
            |k: fn(&FunctionKind) -> bool| module.functions.iter().filter(|f| k(&f.kind)).count();
        eprintln!(
            "compile {name}: {} IR functions compiled as entries ({} global, {} methods, {} initialisers)",
            module.functions.len(),
            count(|k| matches!(k, FunctionKind::Global)),
            count(|k| matches!(k, FunctionKind::Method(_))),
            count(|k| matches!(k, FunctionKind::Init)),
        );
        let mut g = c.benchmark_group(format!("compile/{name}"));
        for (label, e) in &configs {
            compile(e, src, name);
            g.bench_function(*label, |b| b.iter(|| compile(e, black_box(src), name)));
        }
        // Source to a callable specialised instance: the front end, then `main` compiled once, at
        // instantiation, with the input values folded in.
        if let Some(shader) = shader {
            for (label, math) in [
                ("precise_specialized", MathMode::Precise),
                ("fast_specialized", MathMode::Fast),
            ] {
                let e = engine_with(math, false, true);
                g.bench_function(label, |b| {
                    b.iter(|| {
                        compile(&e, black_box(src), name)
                            .instantiate(shader, &[])
                            .expect("instantiate")
                    })
                });
            }
        }
        // The share of the front end (parse, imports, semantic analysis, IR) in the figures above.
        g.bench_function("frontend_only", |b| {
            b.iter(|| frontend(black_box(src), name))
        });
        g.finish();
    }
}

/// The front end alone: source text to a validated IR module (what `Engine::compile` does before code
/// generation).
fn frontend(src: &str, name: &str) -> metasl::ir::Module {
    let mut sources = metasl::diagnostics::SourceMap::new();
    let (module, diags) = metasl::compile(
        &mut sources,
        metasl::Source::Text(std::path::Path::new(name), src),
        &metasl::syntax::NoImports,
        &metasl::FrontendOptions::default(),
    );
    module.unwrap_or_else(|| panic!("{name}: front end failed: {diags:?}"))
}

// ---------------------------------------------------------------------------------------------------
// Images: quad kernels over a whole image, on one core and on all; derivatives' cost
// ---------------------------------------------------------------------------------------------------

const BUMP_SRC: &str = include_str!("shaders/bump.msl");

/// Image size of the image benchmarks.
const IMAGE: (usize, usize) = (256, 128);

/// Pixel (x, y) of the image benchmarks: a plane seen from above, 1/256 unit per pixel.
fn image_position(x: usize, y: usize) -> [f32; 3] {
    [x as f32 / 256.0 - 0.5, y as f32 / 256.0 - 0.25, 0.0]
}

fn shade_image_once(inst: &Instance, out: &mut [f32]) {
    let result = inst.float_output("result").expect("output");
    inst.shade_image(
        IMAGE.0,
        IMAGE.1,
        &[result],
        |x, y, lane, quad| quad.set_floats(lane, StateVar::Position, &image_position(x, y)),
        out,
    )
    .expect("shade_image");
}

/// `Instance::shade_image` (quad kernels in rows of quads, rayon) on one thread and on every core of the
/// machine, for the marble shader; and the bump shader with its `ddx`/`ddy` against the same shader with
/// zero slopes. Ratios measured interleaved, as in `per_point`, each round timing four images in a row
/// per variant (a renderer shades image after image; a single image after the other variants' rounds also
/// timed how fast this VM's idle second vCPU comes back, which made two cores look 1.2x one).
fn bench_image(c: &mut Criterion) {
    let engine = Engine::new(EngineConfig {
        quad_derivatives: true,
        ..EngineConfig::default()
    })
    .expect("engine for the host");
    let marble = compile(&engine, MARBLE_SRC, "marble")
        .instantiate("Bench_marble", &[])
        .expect("instantiate");
    let bump_unit = compile(&engine, BUMP_SRC, "bump");
    let bump = bump_unit
        .instantiate("Bench_bump", &[])
        .expect("instantiate");
    let flat = bump_unit
        .instantiate("Bench_bump_flat", &[])
        .expect("instantiate");
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let pool = |n: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .expect("thread pool")
    };
    let (one, all) = (pool(1), pool(cores));
    let mut out = vec![0.0f32; IMAGE.0 * IMAGE.1 * 4];
    // The image on all cores equals the image on one, pixel for pixel.
    let mut one_out = out.clone();
    one.install(|| shade_image_once(&marble, &mut one_out));
    all.install(|| shade_image_once(&marble, &mut out));
    assert_eq!(one_out, out, "marble image: one thread and {cores} differ");
    // Seconds per image over four in a row.
    const IN_A_ROW: usize = 4;
    let time = |f: &mut dyn FnMut()| {
        let t = Instant::now();
        for _ in 0..IN_A_ROW {
            f();
        }
        t.elapsed().as_secs_f64() / IN_A_ROW as f64
    };
    let mut best = [f64::MAX; 4];
    for _ in 0..40 {
        best[0] = best[0].min(time(&mut || {
            one.install(|| shade_image_once(&marble, &mut out))
        }));
        best[1] = best[1].min(time(&mut || {
            all.install(|| shade_image_once(&marble, &mut out))
        }));
        best[2] = best[2].min(time(&mut || {
            one.install(|| shade_image_once(&bump, &mut out))
        }));
        best[3] = best[3].min(time(&mut || {
            one.install(|| shade_image_once(&flat, &mut out))
        }));
    }
    let px = (IMAGE.0 * IMAGE.1) as f64;
    eprintln!(
        "ratio image marble: 1 thread {:.2} ms ({:.1} ns/px), {cores} threads {:.2} ms: {:.2}x faster",
        best[0] * 1e3,
        best[0] * 1e9 / px,
        best[1] * 1e3,
        best[0] / best[1]
    );
    eprintln!(
        "ratio image bump: with ddx/ddy {:.1} ns/px, without {:.1} ns/px: {:.2}x",
        best[2] * 1e9 / px,
        best[3] * 1e9 / px,
        best[2] / best[3]
    );
    let mut g = c.benchmark_group("image");
    g.throughput(Throughput::Elements(px as u64));
    g.bench_function("marble_1_thread", |b| {
        b.iter(|| one.install(|| shade_image_once(&marble, &mut out)))
    });
    g.bench_function(format!("marble_{cores}_threads"), |b| {
        b.iter(|| all.install(|| shade_image_once(&marble, &mut out)))
    });
    g.bench_function("bump_ddx_ddy", |b| {
        b.iter(|| one.install(|| shade_image_once(&bump, &mut out)))
    });
    g.bench_function("bump_flat", |b| {
        b.iter(|| one.install(|| shade_image_once(&flat, &mut out)))
    });
    g.finish();
}

fn config() -> Criterion {
    Criterion::default()
        .sample_size(20)
        .measurement_time(Duration::from_secs(3))
        .warm_up_time(Duration::from_secs(1))
}

criterion_group! {
    name = benches;
    config = config();
    targets = bench_api, bench_per_point, bench_image, bench_compile
}
criterion_main!(benches);
