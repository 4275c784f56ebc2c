//! Compile time from source text to something callable, without criterion: the minimum over several
//! rounds of a loop of `Engine::compile` (and `instantiate`, for a specialising engine), which on a shared
//! machine is steadier than a median. Used for the compile-time table of `docs/benchmarks.md`:
//!
//! ```text
//! cargo run --release --example compile_time -- benches/shaders/marble.msl            # generic
//! cargo run --release --example compile_time -- benches/shaders/marble.msl Bench_marble  # specialised
//! cargo run --release --example compile_time -- --fast benches/shaders/marble.msl     # fast math
//! ```

use std::time::Instant;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let fast = args.first().is_some_and(|a| a == "--fast");
    if fast {
        args.remove(0);
    }
    let mut args = args.into_iter();
    let path = args
        .next()
        .ok_or("usage: compile_time [--fast] FILE [SHADER]")?;
    let shader = args.next();
    let source = std::fs::read_to_string(&path)?;
    let engine = metasl::Engine::new(metasl::EngineConfig {
        specialize: shader.is_some(),
        math: if fast {
            metasl::MathMode::Fast
        } else {
            metasl::MathMode::Precise
        },
        ..Default::default()
    })?;
    const ROUNDS: usize = 40;
    const PER_ROUND: usize = 25;
    let mut best = f64::MAX;
    for _ in 0..ROUNDS {
        let start = Instant::now();
        for _ in 0..PER_ROUND {
            let unit = engine.compile(&source, &path)?;
            if let Some(name) = &shader {
                std::hint::black_box(unit.instantiate(name, &[])?);
            } else {
                std::hint::black_box(unit);
            }
        }
        best = best.min(start.elapsed().as_secs_f64() / PER_ROUND as f64);
    }
    let what = if shader.is_some() {
        "to a specialised instance"
    } else {
        "to a unit"
    };
    let mode = if fast { "fast" } else { "precise" };
    println!(
        "{path} ({mode}): {:.0} us {what} (minimum of {ROUNDS} rounds of {PER_ROUND})",
        best * 1e6
    );
    Ok(())
}
