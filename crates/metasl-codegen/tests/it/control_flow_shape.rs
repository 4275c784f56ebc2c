//! The shape of the control flow the lowering hands Cranelift: an inlined helper that returns at its
//! end adds no block, and an `if` whose branch is empty or a lone `break`/`continue` branches straight
//! to where it goes. Blocks that only forward to another block cost compile time in every later pass
//! (lowering, register allocation) and are what made the marble benchmark miss its compile target.
//! The results of the same functions are checked against the interpreter, early returns included.

use metasl_interp::{Interpreter, Value};
use metasl_jit::{Engine, EngineConfig, Unit};

const SOURCE: &str = r#"
float h(float x) {
    float y = x * x + 1.0;
    return y * 0.5;
}

float h2(float x) {
    return h(x) + h(x + 1.0);
}

float early(float x) {
    if (x < 0.0)
        return -x;
    float y = x;
    for (int k = 0; k < 4; ++k) {
        if (y > 100.0)
            return y;
        y = y * 3.0;
    }
    return y + 1.0;
}

float helpers(float x) {
    return h2(x) + h(x * 2.0) + early(x);
}

float straight(float x) {
    float a = (x * x + 1.0) * 0.5;
    float b = ((x + 1.0) * (x + 1.0) + 1.0) * 0.5;
    float c = (x * 2.0 * (x * 2.0) + 1.0) * 0.5;
    return a + b + c;
}

float nested(float x) {
    return h2(h2(x)) + h(h(x));
}

float loops(float x, int n) {
    float s = 0.0;
    for (int k = 0; k < n; ++k) {
        if (s > 50.0)
            break;
        if ((k & 1) != 0)
            continue;
        s += x * float(k);
    }
    int j = 0;
    while (true) {
        j++;
        if (j >= n)
            break;
        s += 1.0;
    }
    return s;
}

float pick(float a, float b, float c) {
    float r = c > 0.5 ? a * 2.0 : b + 1.0;
    if (a < b)
        r = r * 3.0;
    float4 v = float4(a, b, c, r);
    return r + v[int(c) & 3];
}

int after_return(int x) {
    if (x > 3) {
        return 1;
        x = 7;
    }
    return x;
}
"#;

fn unit() -> Unit {
    Engine::new(EngineConfig::default())
        .unwrap()
        .compile(SOURCE, "shape.msl")
        .unwrap_or_else(|e| panic!("{e}"))
}

/// The optimised CLIF of `name` (the listing before the machine code), as blocks of lines.
fn clif_blocks(unit: &Unit, name: &str) -> Vec<Vec<String>> {
    let listing = unit.disassemble(name).unwrap();
    let clif = listing.split("\n\n  ").next().unwrap_or_default();
    let mut blocks: Vec<Vec<String>> = Vec::new();
    for line in clif.lines() {
        if line.starts_with("block") {
            blocks.push(vec![line.to_string()]);
        } else if let Some(b) = blocks.last_mut()
            && !line.trim().is_empty()
            && line.trim() != "}"
        {
            b.push(line.trim().to_string());
        }
    }
    blocks
}

#[test]
fn inlined_helpers_that_return_at_their_end_add_no_block() {
    let unit = unit();
    for name in ["straight", "nested"] {
        let blocks = clif_blocks(&unit, name);
        assert_eq!(
            blocks.len(),
            1,
            "{name}: straight-line code, with or without helpers, is one block:\n{blocks:#?}"
        );
    }
}

#[test]
fn no_block_only_forwards_to_another() {
    let unit = unit();
    for name in ["helpers", "nested", "loops", "early", "after_return"] {
        for b in clif_blocks(&unit, name) {
            let forwards = b.len() == 2 && b[1].starts_with("jump ") && !b[1].contains('(');
            assert!(!forwards, "{name}: block {} only jumps on: {b:?}", b[0]);
        }
    }
}

/// A float `select` on a data-dependent condition (a speculated `?:`, an if-converted `if`, a dynamic
/// index) becomes a `cmov` on the bit patterns: x64 lowers a float `select` itself to a conditional jump
/// around a move (shown as `jz $next` in the listing), which mispredicts like a branch.
#[test]
fn data_dependent_float_selects_do_not_branch() {
    let listing = unit().disassemble("pick").unwrap();
    let (clif, machine) = listing.split_once("\n\n  ").unwrap();
    assert_eq!(
        clif.lines().filter(|l| l.starts_with("block")).count(),
        1,
        "one block:\n{clif}"
    );
    assert!(clif.contains("select"), "{clif}");
    assert!(
        !machine.contains("$next"),
        "a conditional jump around a move is left:\n{machine}"
    );
}

#[test]
fn results_match_the_interpreter() {
    let unit = unit();
    let m = unit.module().clone();
    let interp = Interpreter::new(&m).unwrap();
    let mut cases: Vec<(&str, Vec<Value>)> = Vec::new();
    for x in [
        -3.0f32,
        -0.0,
        0.0,
        0.5,
        2.0,
        40.0,
        1e30,
        f32::NAN,
        f32::INFINITY,
    ] {
        for name in ["helpers", "straight", "nested", "early"] {
            cases.push((name, vec![Value::Float(x)]));
        }
        for (b, c) in [
            (0.25f32, 0.75f32),
            (3.0, 0.5),
            (-1.0, 2.9),
            (f32::NAN, -0.0),
            (x, 1e9),
        ] {
            cases.push((
                "pick",
                vec![Value::Float(x), Value::Float(b), Value::Float(c)],
            ));
        }
        for n in [-1, 0, 1, 2, 7, 30, 1000] {
            cases.push(("loops", vec![Value::Float(x), Value::Int(n)]));
        }
    }
    for x in [i32::MIN, -1, 0, 3, 4, i32::MAX] {
        cases.push(("after_return", vec![Value::Int(x)]));
    }
    for (name, args) in cases {
        let f = m.find_function(name).unwrap();
        let want = interp.call_function(f, &args).unwrap().0;
        let got = unit.call(name, &args).unwrap().0;
        let same = match (&want, &got) {
            (Value::Float(a), Value::Float(b)) => {
                a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
            }
            (a, b) => a == b,
        };
        assert!(same, "{name}{args:?}: interpreter {want:?}, JIT {got:?}");
    }
}
