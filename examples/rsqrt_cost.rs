//! The cost of `rsqrt` in JIT code: the correctly rounded lowering (the f64 square root and division,
//! rounded once) against `1.0 / sqrt(x)` in f32, which is what the JIT emitted for `rsqrt` before (two
//! roundings, 1 ulp off for some inputs). Figures in `crates/metasl-codegen/README.md` and
//! `docs/benchmarks.md`:
//!
//! ```text
//! cargo run --release --example rsqrt_cost
//! ```
//!
//! Each function runs a loop of `N` iterations inside one JIT call; the minimum over rounds is reported in
//! ns per iteration. "chained": each iteration's argument is the previous result (latency); "independent":
//! the arguments do not depend on the results (throughput; only the sum does).

use metasl::jit::Value;
use std::time::Instant;

const SOURCE: &str = r#"
float chained_exact(float x, int n) {
    float y = x;
    for (int k = 0; k < n; ++k)
        y = rsqrt(y + 1.0);
    return y;
}
float chained_twice(float x, int n) {
    float y = x;
    for (int k = 0; k < n; ++k)
        y = 1.0 / sqrt(y + 1.0);
    return y;
}
float chained_loop(float x, int n) {
    float y = x;
    for (int k = 0; k < n; ++k)
        y = y * 0.5 + 1.0;
    return y;
}
float independent_exact(float x, int n) {
    float s = 0.0;
    for (int k = 0; k < n; ++k)
        s += rsqrt(x + float(k));
    return s;
}
float independent_twice(float x, int n) {
    float s = 0.0;
    for (int k = 0; k < n; ++k)
        s += 1.0 / sqrt(x + float(k));
    return s;
}
float independent_loop(float x, int n) {
    float s = 0.0;
    for (int k = 0; k < n; ++k)
        s += x + float(k);
    return s;
}
"#;

const N: i32 = 2_000_000;
const ROUNDS: usize = 15;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let unit =
        metasl::Engine::new(metasl::EngineConfig::default())?.compile(SOURCE, "rsqrt.msl")?;
    for group in ["chained", "independent"] {
        let mut line = format!("{group}:");
        for variant in ["exact", "twice", "loop"] {
            let name = format!("{group}_{variant}");
            let args = [Value::Float(0.75), Value::Int(N)];
            unit.call(&name, &args)?;
            let mut best = f64::MAX;
            for _ in 0..ROUNDS {
                let start = Instant::now();
                std::hint::black_box(unit.call(&name, &args)?);
                best = best.min(start.elapsed().as_secs_f64());
            }
            line.push_str(&format!(" {variant} {:.2} ns", best * 1e9 / f64::from(N)));
        }
        println!("{line}");
    }
    Ok(())
}
