//! The body of the `differential` target: fuzzer bytes drive the differential tests' program
//! generator (`tests/it/program_gen.rs`); every generated program must compile (sema, validation), and
//! the interpreter and the JIT (inlining, and calling every function out of line, and its quad kernels
//! on four tuples at once) must agree on `f` and each helper, by the same comparison
//! `tests/it/differential.rs` makes under proptest
//! (`tests/it/support.rs`). Also run on every corpus file and kept crash by `tests/it/fuzz_corpus.rs`,
//! which includes this file; both crates have `program_gen` and `support` at their root.

use crate::program_gen;
use crate::support::{self, Args};

/// Bytes of the argument tuple at the start of the input; the rest are choices, two bytes each.
const ARG_BYTES: usize = 61;

fn args(bytes: &[u8]) -> Args {
    let mut b = [0u8; ARG_BYTES];
    b[..bytes.len()].copy_from_slice(bytes);
    let word = |i: usize| u32::from_le_bytes([b[4 * i], b[4 * i + 1], b[4 * i + 2], b[4 * i + 3]]);
    let float = |i: usize| f32::from_bits(word(i));
    let int = |i: usize| word(i) as i32;
    Args {
        f: [float(0), float(1)],
        u: [float(2), float(3), float(4)],
        w: [float(5), float(6), float(7), float(8)],
        q: float(9),
        i: [int(10), int(11)],
        k: [int(12), int(13), int(14)],
        p: b[60] & 1 == 1,
    }
}

/// Runs one input; a program that does not compile or a difference between the engines panics with
/// the program and the values.
pub fn run(data: &[u8]) {
    let (head, tail) = data.split_at(data.len().min(ARG_BYTES));
    let choices: Vec<u32> = tail
        .chunks(2)
        .map(|c| u32::from(c[0]) | c.get(1).map_or(0, |&h| u32::from(h) << 8))
        .collect();
    let program = program_gen::Gen::new(choices).program();
    if let Err(e) = support::check_program(&program, &quad(args(head))) {
        panic!("{e}");
    }
}

/// Four argument tuples from one, so the quad kernels' lanes diverge (`support::check_quads` calls
/// them as one quad): the tuple, then with its floats negated and the flag flipped, its integers moved
/// by one, and its vectors rotated.
fn quad(t: Args) -> [Args; 4] {
    let mut negated = t.clone();
    negated.f = [-t.f[1], -t.f[0]];
    negated.q = -t.q;
    negated.p = !t.p;
    let mut moved = t.clone();
    moved.i = [t.i[0].wrapping_add(1), t.i[1].wrapping_sub(1)];
    moved.k = [t.k[1], t.k[2], t.k[0].wrapping_add(1)];
    let mut rotated = t.clone();
    rotated.u = [t.u[1], t.u[2], t.u[0]];
    rotated.w = [t.w[3], t.w[0], t.w[1], t.w[2]];
    [t, negated, moved, rotated]
}
