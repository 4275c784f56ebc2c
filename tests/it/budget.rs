//! Bounded execution in both engines: the budget (`EngineConfig::budget`, `interp::Options::budget`) and
//! interrupts (`InterruptHandle`, `interp::Options::interrupt`).
//!
//! - The same units: one per function entered (inlined or called out of line) and one per loop back
//!   edge. Programs complete with exactly the units stated here in both engines and give the same
//!   results, and fail with the same budget error one unit short (`support::compare_budgets`):
//!   counted and nested loops, `break`/`continue`, helpers inlined and out of line, global constants
//!   (whose initialisers are no check points).
//! - A call tree without loops (sixty functions, each calling the one below twice) fails identically
//!   under a budget; a smaller one completes identically.
//! - An interrupt from another thread stops an endless loop (no budget) in a global function, in a
//!   callee called out of line, in a shader's `main`, a call tree without loops, and in the
//!   interpreter; while set, new calls fail at their entry; after `reset` they run.
//! - The embedding API's choice: no checks emitted for trusted code, `Unit::with_budget` only for code
//!   with budget checks, an `InterruptHandle` only for interruptible code.
//! - The benchmark shaders' `main` needs the same units in both engines; every budget short of a need
//!   fails alike, also where the JIT's inlined entries overspend before a call out of line.

use crate::support::{compare_budgets, compile_text, function_id};
use metasl::interp::{InterpError, Interpreter, Method, Options, State, Value};
use metasl::ir::Module;
use metasl::{CallError, Engine, EngineConfig, StateBlock, Unit};
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::sync::mpsc;
use std::time::Duration;

/// How long a stopped call may take to return before the test gives up on it: far longer than any
/// check point is apart, so only a call that does not stop fails.
const STOP_TIMEOUT: Duration = Duration::from_secs(120);

/// Units with budget checks, inlined and called out of line, starting with `budget` units per call.
fn budgeted_units(module: &Module, budget: u64) -> Vec<Unit> {
    [EngineConfig::default().inline_limit, 0]
        .into_iter()
        .map(|inline_limit| {
            Engine::new(EngineConfig {
                budget: Some(budget),
                inline_limit,
                ..EngineConfig::default()
            })
            .expect("host JIT engine")
            .compile_module(module.clone())
            .expect("compiles")
        })
        .collect()
}

fn bounded_interp(module: &Module, budget: u64) -> Interpreter<'_> {
    Interpreter::with_options(
        module,
        Options {
            budget: Some(budget),
            interrupt: None,
        },
        Default::default(),
    )
    .expect("valid module")
}

const PROGRAMS: &str = r#"
const int BASE = 3;
int count(int n) { int s = 0; for (int k = 0; k < n; k++) s += k; return s; }
int nested(int n) { int c = 0; for (int x = 0; x < n; x++) for (int y = 0; y < n; y++) c++; return c; }
int early(int n) {
    int t = 0;
    while (true) {
        t++;
        if (t == n) break;
        if (t % 2 == 0) continue;
        t += 0;
    }
    return t;
}
float helper(float x) { float y = x; for (int k = 0; k < 2; k++) y = y * 1.5 + float(k); return y; }
float calls(int n) { float s = 0.0; for (int k = 0; k < n; k++) s += helper(float(k)) + helper(1.0); return s; }
int constants(int n) { int s = 0; for (int k = 0; k < n; k++) s += BASE; return s; }
"#;

/// Each program's need, counted by hand: the units are what both engines count.
#[test]
fn within_the_budget_alike_and_one_unit_short_fails_alike() {
    let module = compile_text(PROGRAMS).unwrap();
    let cases: [(&str, i32, u64); 7] = [
        // The entry, then one per completed iteration: 10 back edges.
        ("count", 10, 1 + 10),
        ("count", 0, 1),
        // 5 outer back edges, 25 inner ones.
        ("nested", 5, 1 + 5 + 25),
        // The iterations that go round again (`continue` included), not the one that breaks.
        ("early", 7, 1 + 6),
        // 4 iterations, each entering `helper` twice (2 back edges each).
        ("calls", 4, 1 + 4 + 4 * 2 * (1 + 2)),
        // Reading a global constant runs its initialiser, which is no check point.
        ("constants", 4, 1 + 4),
        ("nested", 0, 1),
    ];
    let mut bounded = bounded_interp(&module, 0);
    for unit in budgeted_units(&module, u64::MAX) {
        for (name, n, stated) in cases {
            let need = compare_budgets(
                &module,
                &mut bounded,
                &unit,
                name,
                &[Value::Int(n)],
                None,
                &[],
            )
            .unwrap_or_else(|e| panic!("{e}"))
            .expect("within the search cap");
            assert_eq!(need, stated, "{name}({n})");
        }
    }
}

/// `levels` functions without loops, each calling the one below twice: `2^(levels+1) - 1` entries
/// for a call of the top one.
fn call_tree(levels: usize) -> String {
    let mut s = String::from("float t0(float x) { return x * 0.5 + 1.0; }\n");
    for i in 1..levels {
        s.push_str(&format!(
            "float t{i}(float x) {{ return t{p}(x) + t{p}(x * 0.5); }}\n",
            p = i - 1
        ));
    }
    s
}

#[test]
fn a_call_tree_without_loops_fails_alike_under_a_budget() {
    let module = compile_text(&call_tree(60)).unwrap();
    // 2^60 calls: without a budget neither engine would return.
    let budget = 200_000;
    let interp = bounded_interp(&module, budget);
    let top = function_id(&module, "t59");
    let want = interp
        .call_function(top, &[Value::Float(1.0)])
        .expect_err("exceeds the budget");
    assert!(matches!(want, InterpError::BudgetExhausted(b) if b == budget));
    for unit in budgeted_units(&module, budget) {
        let got = unit
            .call("t59", &[Value::Float(1.0)])
            .expect_err("exceeds the budget");
        assert_eq!(got, CallError::BudgetExhausted(budget));
        assert_eq!(got.to_string(), want.to_string());
    }
    // A smaller tree of the same functions completes alike: 2^11 - 1 entries for t10.
    let mut bounded = bounded_interp(&module, 0);
    for unit in budgeted_units(&module, u64::MAX) {
        let need = compare_budgets(
            &module,
            &mut bounded,
            &unit,
            "t10",
            &[Value::Float(1.0)],
            None,
            &[],
        )
        .unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(need, Some((1 << 11) - 1));
    }
}

const SPINNERS: &str = r#"
int spin() { while (true) {} return 0; }
float spin_below(float x) { float s = x; while (s == s) { s = s + 1.0; } return s; }
float spin_above(float x) { return spin_below(x) + spin_below(x * 2.0); }
int one() { return 1; }
shader Spinner {
  output:
    int out_n;
  void main() { int t = 0; while (t >= 0) { t = t & 7; } out_n = t; }
};
"#;

/// Runs `call` on another thread, interrupts it after a moment through `interrupt`, and returns what
/// the call returned; panics if it does not return within [`STOP_TIMEOUT`].
fn interrupted<T: Send + 'static>(
    call: impl FnOnce() -> T + Send + 'static,
    interrupt: impl FnOnce(),
) -> T {
    let (done, result) = mpsc::channel();
    let (started, running) = mpsc::channel();
    std::thread::spawn(move || {
        started.send(()).unwrap();
        let _ = done.send(call());
    });
    running.recv().unwrap();
    // Give the call time to get into its loop; it stops at the next check point whenever the flag is
    // set (even before the call starts, at its entry).
    std::thread::sleep(Duration::from_millis(50));
    interrupt();
    result
        .recv_timeout(STOP_TIMEOUT)
        .expect("the interrupted call did not return")
}

fn interruptible(inline_limit: usize) -> Unit {
    Engine::new(EngineConfig {
        interruptible: true,
        inline_limit,
        ..EngineConfig::default()
    })
    .expect("host JIT engine")
    .compile(SPINNERS, "spinners.msl")
    .expect("compiles")
}

#[test]
fn an_interrupt_from_another_thread_stops_an_endless_loop_without_a_budget() {
    for inline_limit in [EngineConfig::default().inline_limit, 0] {
        let unit = interruptible(inline_limit);
        let handle = unit.interrupt_handle().expect("interruptible");
        assert!(!handle.is_interrupted());
        // A global function.
        let u = unit.clone();
        let got = interrupted(
            move || u.call("spin", &[]).map(|_| ()),
            || handle.interrupt(),
        );
        assert_eq!(got, Err(CallError::Interrupted));
        // While the flag is set, calls stop at their entry; reset, they run again.
        assert_eq!(
            unit.call("one", &[]).map(|(v, _)| v),
            Err(CallError::Interrupted)
        );
        handle.reset();
        assert_eq!(unit.call("one", &[]).unwrap().0, Value::Int(1));
        // Inside a callee (called out of line with inline limit 0): it stops, and so does its caller.
        let u = unit.clone();
        let got = interrupted(
            move || u.call("spin_above", &[Value::Float(1.0)]).map(|_| ()),
            || handle.interrupt(),
        );
        assert_eq!(got, Err(CallError::Interrupted));
        handle.reset();
        // A shader's `main`, through the instance's handle (the unit's flag).
        let mut inst = unit.instantiate("Spinner", &[]).unwrap();
        let inst_handle = inst.interrupt_handle().expect("interruptible");
        let got = interrupted(
            move || inst.shade(&StateBlock::new()),
            || inst_handle.interrupt(),
        );
        assert_eq!(got, Err(CallError::Interrupted));
        assert!(handle.is_interrupted(), "one flag per unit");
        handle.reset();
    }
}

#[test]
fn an_interrupt_stops_a_call_tree_without_loops() {
    let unit = Engine::new(EngineConfig {
        interruptible: true,
        ..EngineConfig::default()
    })
    .unwrap()
    .compile(&call_tree(60), "tree.msl")
    .unwrap();
    let handle = unit.interrupt_handle().unwrap();
    let u = unit.clone();
    let got = interrupted(
        move || u.call("t59", &[Value::Float(1.0)]).map(|_| ()),
        || handle.interrupt(),
    );
    assert_eq!(got, Err(CallError::Interrupted));
}

#[test]
fn an_interrupt_from_another_thread_stops_the_interpreter() {
    let flag = Arc::new(AtomicBool::new(false));
    let (theirs, mine) = (flag.clone(), flag.clone());
    let got = interrupted(
        move || {
            let module = compile_text(SPINNERS).unwrap();
            let interp = Interpreter::with_options(
                &module,
                Options {
                    budget: None,
                    interrupt: Some(theirs),
                },
                Default::default(),
            )
            .unwrap();
            let spin = interp
                .call_function(function_id(&module, "spin"), &[])
                .map(|_| ());
            let mut inst = interp.instantiate(metasl::ir::ShaderId(0), &[]).unwrap();
            let shade = interp.call_method(&mut inst, Method::Name("main"), &State::default());
            (
                spin.map_err(|e| e.to_string()),
                shade.map_err(|e| e.to_string()),
            )
        },
        move || mine.store(true, std::sync::atomic::Ordering::SeqCst),
    );
    assert_eq!(got.0, Err(CallError::Interrupted.to_string()));
    // Set before the method was called: it stops at its entry.
    assert_eq!(got.1, Err(CallError::Interrupted.to_string()));
    assert!(flag.load(std::sync::atomic::Ordering::SeqCst));
}

#[test]
fn trusted_code_has_no_checks_and_the_api_offers_only_what_was_compiled() {
    let compile = |budget: Option<u64>, interruptible: bool| {
        Engine::new(EngineConfig {
            budget,
            interruptible,
            ..EngineConfig::default()
        })
        .unwrap()
        .compile(SPINNERS, "spinners.msl")
        .unwrap()
    };
    let trusted = compile(None, false);
    assert!(trusted.with_budget(10).is_none());
    assert_eq!(trusted.budget(), None);
    assert!(trusted.interrupt_handle().is_none());
    // `while (true) {}` without checks is a jump to itself: no branch, no flag read.
    let listing = trusted.disassemble("spin").unwrap();
    assert!(
        !listing.contains("brif") && !listing.contains("atomic_load"),
        "{listing}"
    );

    let budgeted = compile(Some(500), false);
    assert_eq!(budgeted.budget(), Some(500));
    assert!(budgeted.interrupt_handle().is_none());
    let listing = budgeted.disassemble("spin").unwrap();
    assert!(
        listing.contains("brif") && !listing.contains("atomic_load"),
        "{listing}"
    );
    assert_eq!(
        budgeted.call("spin", &[]).unwrap_err(),
        CallError::BudgetExhausted(500)
    );
    // Another budget for the same code, and instances made from it, without compiling again.
    let more = budgeted.with_budget(5000).unwrap();
    assert_eq!(more.budget(), Some(5000));
    assert_eq!(
        more.call("spin", &[]).unwrap_err(),
        CallError::BudgetExhausted(5000)
    );
    let mut inst = budgeted
        .with_budget(7)
        .unwrap()
        .instantiate("Spinner", &[])
        .unwrap();
    assert_eq!(
        inst.shade(&StateBlock::new()),
        Err(CallError::BudgetExhausted(7))
    );
    assert_eq!(
        budgeted.budget(),
        Some(500),
        "the original handle keeps its budget"
    );

    // Both: the budget is checked first at a check point, as in the interpreter.
    let both = compile(Some(0), true);
    let handle = both.interrupt_handle().unwrap();
    handle.interrupt();
    assert_eq!(
        both.call("one", &[]).unwrap_err(),
        CallError::BudgetExhausted(0)
    );
    assert_eq!(
        both.with_budget(1).unwrap().call("one", &[]).unwrap_err(),
        CallError::Interrupted
    );
    let listing = both.disassemble("spin").unwrap();
    assert!(listing.contains("atomic_load"), "{listing}");
    let module = compile_text(SPINNERS).unwrap();
    let flag = Arc::new(AtomicBool::new(true));
    let interp = |budget| {
        Interpreter::with_options(
            &module,
            Options {
                budget: Some(budget),
                interrupt: Some(flag.clone()),
            },
            Default::default(),
        )
        .unwrap()
    };
    let one = function_id(&module, "one");
    assert!(matches!(
        interp(0).call_function(one, &[]),
        Err(InterpError::BudgetExhausted(0))
    ));
    assert!(matches!(
        interp(1).call_function(one, &[]),
        Err(InterpError::Interrupted)
    ));
}

/// The benchmark shaders' `main` (`benches/shaders/`, with their default inputs): the interpreter's need
/// in units is the JIT's, for methods of instances too (the figures in `docs/benchmarks.md`, "Cost of
/// bounded execution", are these).
#[test]
fn the_benchmark_shaders_need_the_same_units_in_both_engines() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/benches/shaders");
    for (file, shader, stated) in [
        ("phong.msl", "Bench_phong", 2),
        ("marble.msl", "Bench_marble", 92),
        ("tiles.msl", "Bench_tiles", 5),
        ("bsdf_select.msl", "Bench_bsdf_select", 2),
    ] {
        let text = std::fs::read_to_string(format!("{dir}/{file}")).unwrap();
        let module = compile_text(&text).unwrap();
        let sid = metasl::ir::ShaderId(
            module
                .shaders
                .iter()
                .position(|s| s.name == shader)
                .unwrap() as u32,
        );
        let mut bounded = bounded_interp(&module, 0);
        let mut inst = bounded.instantiate(sid, &[]).unwrap();
        let need = crate::support::fewest_units(1 << 20, |units| {
            bounded.set_budget(Some(units));
            match bounded.call_method(&mut inst, Method::Name("main"), &State::default()) {
                Ok(()) => true,
                Err(InterpError::BudgetExhausted(_)) => false,
                Err(e) => panic!("{shader}: {e}"),
            }
        })
        .expect("within the cap");
        assert_eq!(need, stated, "{shader}");
        for unit in budgeted_units(&module, u64::MAX) {
            let shade = |units: u64| {
                let unit = unit.with_budget(units).unwrap();
                let mut inst = unit.instantiate(shader, &[]).unwrap();
                inst.shade(&StateBlock::new())
            };
            assert_eq!(shade(need), Ok(()), "{shader}");
            assert_eq!(
                shade(need - 1),
                Err(CallError::BudgetExhausted(need - 1)),
                "{shader}"
            );
        }
    }
}

/// Inlined entries spend their unit without a check in the JIT, which the next check settles (a back
/// edge, a call out of line, the return): every budget short of the need fails, also one that the
/// inlined entries overspend before a call out of line, and the need itself completes.
#[test]
fn every_budget_short_of_the_need_fails_alike() {
    let module = compile_text(
        "float tiny(float x) { return x + 1.0; }\n\
         float big(float x) { float s = x; for (int k = 0; k < 3; k++) s = s * 0.5 + 1.0; return s; }\n\
         float mix(float x) { float a = tiny(x); a = tiny(a); a = tiny(a); return big(a) + tiny(a); }\n",
    )
    .unwrap();
    // `mix`, four `tiny`s, `big` and its 3 back edges.
    let need = 1 + 4 + 1 + 3;
    let interp = bounded_interp(&module, 0);
    let mix = function_id(&module, "mix");
    let want = interp.call_function(mix, &[Value::Float(1.0)]);
    assert!(matches!(want, Err(InterpError::BudgetExhausted(0))));
    for unit in budgeted_units(&module, u64::MAX) {
        for units in 0..need {
            assert_eq!(
                unit.with_budget(units)
                    .unwrap()
                    .call("mix", &[Value::Float(1.0)])
                    .unwrap_err(),
                CallError::BudgetExhausted(units)
            );
        }
        let got = unit
            .with_budget(need)
            .unwrap()
            .call("mix", &[Value::Float(1.0)]);
        let want = bounded_interp(&module, need).call_function(mix, &[Value::Float(1.0)]);
        assert_eq!(got.unwrap().0, want.unwrap().0);
        let short = bounded_interp(&module, need - 1).call_function(mix, &[Value::Float(1.0)]);
        assert!(matches!(short, Err(InterpError::BudgetExhausted(_))));
    }
}
