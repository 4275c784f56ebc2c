//! Differential testing of the two engines: the reference interpreter (`metasl-interp`) and the
//! Cranelift JIT (`metasl-jit`) must compute the same results for the same validated module.
//!
//! [`random_programs_agree`] is a proptest property: it generates random well-typed MetaSL programs as
//! source text (a main function `f` plus up to two helper functions with `in`/`out`/`inout`
//! parameters), compiles each once with the front end, runs `f` and every helper on several argument
//! tuples in both engines and compares results and `out`/`inout` values.
//!
//! What the generator covers: expression trees over `bool`, `int`, `int2..4`, `float`, `float2..4`
//! (literals including `0`, `-0`, NaN as `0.0 / 0.0`, infinities, huge and tiny values, `INT_MIN`,
//! `INT_MAX`; parameters; locals; arithmetic with int `/` and `%` by zero and `INT_MIN / -1`; shifts;
//! bit operations; comparisons; `?:`; `&&`/`||`/`^^`; swizzles including scalar swizzles; constructors;
//! conversions `int(x)`, `float(i)`, `bool(x)`; implicit int-to-float conversion and scalar broadcast
//! in binary operators; the exactly specified builtins `abs min max clamp saturate floor ceil frac
//! round fmod sqrt dot cross normalize lerp step smoothstep sign length distance any all isnan
//! isfinite`, int `pow`, and the transcendental ones `sin cos exp log pow atan2`), and statements
//! (declarations with and without initialisers, assignments, compound assignments, swizzle writes,
//! `if`/`else`, `for` loops with constant bounds, `while` and `do`/`while` loops with a counter,
//! `break`, `continue`, early `return`, `switch` with fall-through and `default`, arrays with
//! initialiser lists, constant in-bounds and variable (in- or out-of-bounds) indices, calls of helpers
//! with `out`/`inout` arguments).
//!
//! Comparison: every lane must be bit-identical (NaN matches NaN whatever its payload; `-0` does not
//! match `+0`), except for values that depend on a transcendental. The interpreter computes those in
//! f64 with `libm` (within 0.5 ulp plus a vanishing term), the JIT's precise mode calls the C library's
//! `sinf`/`expf`/... (within 1 ulp), so one transcendental result may differ by [`TRANSCENDENTAL_ULP`]
//! = 2 ulp between the engines. The generator tracks an ulp bound through the tree: transcendental
//! results only flow into operations that keep relative error small (negation, `abs`, `*`, `/`,
//! `min`, `max`, `clamp`/`saturate` of the first argument, `sqrt`, `length`, swizzles, constructors,
//! the branches of `?:`, assignments), never into discontinuous ones (comparisons, conversions,
//! `floor`, `fmod`, ... and the arguments of other transcendentals) nor into `+`/`-` (cancellation).
//! `*` and `/` add their operands' bounds plus 1 ulp, `sqrt` halves the bound plus 1, `length` adds
//! 3. An approximate local written inside a loop must be declared inside that loop, so the bound found
//! in program order is the bound of every iteration. Approximate lanes then match within their bound
//! (in representable floats, so `MAX` and `inf` are 1 apart) or within 2^-126 absolutely (subnormal
//! results, whose relative precision is low).
//!
//! The choice sequence the generator consumes is the proptest input, so shrinking (fewer choices,
//! smaller numbers) shrinks the program: choice 0 is always the simplest alternative.
//!
//! The hand-written shader tests at the end instantiate shaders (inputs bound and defaulted), call
//! `main` and other methods in both engines and compare every output and member by name.

use metasl::diagnostics::{SourceMap, render};
use metasl::interp::{Interpreter, Method, State, Value};
use metasl::ir::{FunctionId, Module, StateVar};
use metasl::syntax::NoImports;
use metasl::{Engine, EngineConfig, FrontendOptions, Source, StateBlock, compile};
use proptest::prelude::*;
use proptest::test_runner::{Config as ProptestConfig, RngSeed};
use std::fmt::Write as _;
use std::path::Path;
use std::sync::OnceLock;

/// How far apart (in representable f32 values) the engines may be on one transcendental result.
const TRANSCENDENTAL_ULP: u32 = 2;

// ---------------------------------------------------------------------------------------------
// Types and expressions of the generator
// ---------------------------------------------------------------------------------------------

#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum K {
    Bool,
    Int,
    Float,
}

/// A generated type: a scalar kind and a width (bool only as a scalar).
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
struct Ty {
    k: K,
    n: u8,
}

impl Ty {
    const BOOL: Ty = Ty { k: K::Bool, n: 1 };
    const INT: Ty = Ty { k: K::Int, n: 1 };
    const FLOAT: Ty = Ty { k: K::Float, n: 1 };

    fn float(n: u8) -> Ty {
        Ty { k: K::Float, n }
    }

    fn int(n: u8) -> Ty {
        Ty { k: K::Int, n }
    }

    fn scalar(self) -> Ty {
        Ty { k: self.k, n: 1 }
    }

    fn name(self) -> String {
        let base = match self.k {
            K::Bool => "bool",
            K::Int => "int",
            K::Float => "float",
        };
        if self.n == 1 {
            base.to_string()
        } else {
            format!("{base}{}", self.n)
        }
    }
}

/// Value types the generator declares locals, parameters and results of.
const VALUE_TYPES: [Ty; 9] = [
    Ty::FLOAT,
    Ty { k: K::Float, n: 3 },
    Ty::INT,
    Ty::BOOL,
    Ty { k: K::Float, n: 2 },
    Ty { k: K::Float, n: 4 },
    Ty { k: K::Int, n: 3 },
    Ty { k: K::Int, n: 2 },
    Ty { k: K::Int, n: 4 },
];

/// A generated expression: its text, type and, when it depends on a transcendental, its ulp bound.
#[derive(Clone, Debug)]
struct E {
    s: String,
    ty: Ty,
    approx: Option<u32>,
}

fn join(a: Option<u32>, b: Option<u32>) -> Option<u32> {
    match (a, b) {
        (None, None) => None,
        (x, y) => Some(x.unwrap_or(0).max(y.unwrap_or(0))),
    }
}

/// Bound of a product or quotient: the operands' relative errors add, plus one rounding.
fn mul_bound(a: Option<u32>, b: Option<u32>) -> Option<u32> {
    match (a, b) {
        (None, None) => None,
        (x, y) => Some(x.unwrap_or(0) + y.unwrap_or(0) + 1),
    }
}

#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Mode {
    In,
    Out,
    InOut,
}

#[derive(Clone, Debug)]
struct Var {
    name: String,
    ty: Ty,
    approx: Option<u32>,
    /// Loop depth at the declaration.
    depth: u32,
    writable: bool,
    /// Array length, for arrays.
    array: Option<u32>,
}

#[derive(Clone, Debug)]
struct Helper {
    name: String,
    params: Vec<(Ty, Mode)>,
    ret: Option<Ty>,
}

impl Helper {
    fn pure(&self) -> bool {
        self.params.iter().all(|(_, m)| *m == Mode::In)
    }
}

const FLOAT_LITERALS: &[&str] = &[
    "1.0",
    "0.0",
    "-0.0",
    "-1.0",
    "0.5",
    "2.5",
    "-7.25",
    "3.0",
    "100.0",
    "0.1",
    "3.0e38",
    "-3.0e38",
    "1.0e-30",
    "1.5e-38",
    "16777217.0",
    "(0.0 / 0.0)",
    "(1.0 / 0.0)",
    "(-1.0 / 0.0)",
    "(1.0e-30 * 1.0e-10)",
    "2147483648.0",
    "-2147483904.0",
];

const INT_LITERALS: &[&str] = &[
    "1",
    "0",
    "-1",
    "2",
    "3",
    "7",
    "-5",
    "31",
    "32",
    "33",
    "46341",
    "65536",
    "2147483647",
    "-2147483648",
    "(-2147483647 - 1)",
    "0x7FFFFFFF",
    "0xFFFFFFFF",
    "0x80000000",
];

const SWZ: [char; 4] = ['x', 'y', 'z', 'w'];

/// `(source).sw`.
fn compose_swizzle(source: &str, sw: &str) -> String {
    format!("({source}).{sw}")
}

// ---------------------------------------------------------------------------------------------
// The generator
// ---------------------------------------------------------------------------------------------

/// Turns a choice sequence into a program. Every `pick` consumes one choice; past the end every
/// choice is 0, the simplest alternative, so generation always ends.
struct Gen {
    choices: Vec<u32>,
    pos: usize,
    next_id: u32,
    vars: Vec<Var>,
    loop_depth: u32,
    in_loop: bool,
    in_switch: bool,
    /// Transcendentals are allowed in the current function (main only).
    trans: bool,
    ret_ty: Option<Ty>,
    ret_approx: Option<u32>,
    helpers: Vec<Helper>,
    /// Global `const` values, visible in every function.
    globals: Vec<Var>,
    stmt_budget: u32,
}

impl Gen {
    fn new(choices: Vec<u32>) -> Gen {
        Gen {
            choices,
            pos: 0,
            next_id: 0,
            vars: Vec::new(),
            loop_depth: 0,
            in_loop: false,
            in_switch: false,
            trans: false,
            ret_ty: None,
            ret_approx: None,
            helpers: Vec::new(),
            globals: Vec::new(),
            stmt_budget: 0,
        }
    }

    fn pick(&mut self, n: usize) -> usize {
        let c = self.choices.get(self.pos).copied().unwrap_or(0);
        self.pos += 1;
        c as usize % n.max(1)
    }

    fn fresh(&mut self, prefix: &str) -> String {
        self.next_id += 1;
        format!("{prefix}{}", self.next_id)
    }

    fn value_type(&mut self) -> Ty {
        VALUE_TYPES[self.pick(VALUE_TYPES.len())]
    }

    fn float_or_vec(&mut self) -> Ty {
        Ty::float(1 + self.pick(4) as u8)
    }

    // --- leaves -------------------------------------------------------------------------------

    fn literal(&mut self, ty: Ty) -> E {
        let scalar = |g: &mut Gen, k: K| -> String {
            match k {
                K::Bool => ["true", "false"][g.pick(2)].to_string(),
                K::Int => INT_LITERALS[g.pick(INT_LITERALS.len())].to_string(),
                K::Float => FLOAT_LITERALS[g.pick(FLOAT_LITERALS.len())].to_string(),
            }
        };
        let s = if ty.n == 1 {
            scalar(self, ty.k)
        } else if self.pick(2) == 0 {
            format!("{}({})", ty.name(), scalar(self, ty.k))
        } else {
            let parts: Vec<String> = (0..ty.n).map(|_| scalar(self, ty.k)).collect();
            format!("{}({})", ty.name(), parts.join(", "))
        };
        E {
            s,
            ty,
            approx: None,
        }
    }

    fn index(&mut self, len: u32, depth: u32) -> String {
        // Constant indices out of bounds are compile errors, so indices that may be out of bounds
        // involve a variable (an int parameter, local or loop counter; not a global `const` `C*`).
        let ints: Vec<String> = self
            .vars
            .iter()
            .filter(|v| v.ty == Ty::INT && v.array.is_none() && !v.name.starts_with('C'))
            .map(|v| v.name.clone())
            .collect();
        let in_bounds = format!("{}", self.pick(len as usize));
        let var = if ints.is_empty() {
            None
        } else {
            Some(ints[self.pick(ints.len())].clone())
        };
        let Some(v) = var else {
            return in_bounds;
        };
        match self.pick(6) {
            0 => "0".to_string(),
            1 => in_bounds,
            2 => v,
            3 => [format!("({v} + 1)"), format!("({v} - 2)")][self.pick(2)].clone(),
            4 => format!(
                "({} + ({v} & 0))",
                [len as i32, len as i32 + 4, -1][self.pick(3)]
            ),
            _ => {
                let e = self.expr(Ty::INT, depth.min(2), false);
                format!("({} ^ ({v} & 0))", e.s)
            }
        }
    }

    fn leaf(&mut self, ty: Ty, ap: bool) -> E {
        let usable = |v: &Var| ap || v.approx.is_none();
        match self.pick(8) {
            1..=3 => {
                let c: Vec<usize> = (0..self.vars.len())
                    .filter(|&i| {
                        let v = &self.vars[i];
                        v.ty == ty && v.array.is_none() && usable(v)
                    })
                    .collect();
                if !c.is_empty() {
                    let vi = c[self.pick(c.len())];
                    let v = &self.vars[vi];
                    return E {
                        s: v.name.clone(),
                        ty,
                        approx: v.approx,
                    };
                }
                self.literal(ty)
            }
            4 | 5 if ty.k != K::Bool => {
                // A swizzle of a variable of the same lane kind and any width (`a.xxx`, `w.zy`).
                let c: Vec<usize> = (0..self.vars.len())
                    .filter(|&i| {
                        let v = &self.vars[i];
                        v.ty.k == ty.k && v.array.is_none() && usable(v)
                    })
                    .collect();
                if !c.is_empty() {
                    let vi = c[self.pick(c.len())];
                    let v = self.vars[vi].clone();
                    let sw = self.swizzle(v.ty.n, ty.n, false);
                    return E {
                        s: format!("{}.{sw}", v.name),
                        ty,
                        approx: v.approx,
                    };
                }
                self.literal(ty)
            }
            6 => {
                let c: Vec<usize> = (0..self.vars.len())
                    .filter(|&i| {
                        let v = &self.vars[i];
                        v.ty == ty && v.array.is_some() && usable(v)
                    })
                    .collect();
                if !c.is_empty() {
                    let vi = c[self.pick(c.len())];
                    let v = self.vars[vi].clone();
                    let idx = self.index(v.array.unwrap_or(1), 1);
                    return E {
                        s: format!("{}[{idx}]", v.name),
                        ty,
                        approx: v.approx,
                    };
                }
                self.literal(ty)
            }
            _ => self.literal(ty),
        }
    }

    // --- expressions --------------------------------------------------------------------------

    fn expr(&mut self, ty: Ty, depth: u32, ap: bool) -> E {
        if depth == 0 {
            return self.leaf(ty, ap);
        }
        let e = match ty.k {
            K::Float => self.float_expr(ty, depth, ap),
            K::Int => self.int_expr(ty, depth),
            K::Bool => self.bool_expr(depth),
        };
        assert_eq!(e.ty, ty, "generator bug: `{}`", e.s);
        assert!(ap || e.approx.is_none(), "generator bug: `{}`", e.s);
        e
    }

    fn exact(&mut self, ty: Ty, depth: u32) -> E {
        self.expr(ty, depth, false)
    }

    /// A float operand of a binary operator whose other side has type `ty`: the same type, or a
    /// scalar that broadcasts.
    fn operands(&mut self, ty: Ty, depth: u32, ap: bool) -> (E, E) {
        let shape = if ty.n == 1 { 0 } else { self.pick(4) };
        let a = if shape == 2 {
            self.expr(ty.scalar(), depth - 1, ap)
        } else {
            self.expr(ty, depth - 1, ap)
        };
        let b = if shape == 3 {
            self.expr(ty.scalar(), depth - 1, ap)
        } else {
            self.expr(ty, depth - 1, ap)
        };
        (a, b)
    }

    fn swizzle(&mut self, from: u8, n: u8, distinct: bool) -> String {
        let mut letters: Vec<char> = SWZ[..from as usize].to_vec();
        let mut s = String::new();
        for _ in 0..n {
            let i = self.pick(letters.len());
            s.push(letters[i]);
            if distinct {
                letters.remove(i);
            }
        }
        s
    }

    fn helper_call(&mut self, ty: Ty, depth: u32) -> Option<E> {
        let c: Vec<Helper> = self
            .helpers
            .iter()
            .filter(|h| h.pure() && h.ret == Some(ty))
            .cloned()
            .collect();
        if c.is_empty() {
            return None;
        }
        let h = c[self.pick(c.len())].clone();
        let args: Vec<String> = h
            .params
            .iter()
            .map(|(t, _)| self.exact(*t, depth - 1).s)
            .collect();
        Some(E {
            s: format!("{}({})", h.name, args.join(", ")),
            ty,
            approx: None,
        })
    }

    fn ternary(&mut self, ty: Ty, depth: u32, ap: bool) -> E {
        let c = self.exact(Ty::BOOL, depth - 1);
        let a = self.expr(ty, depth - 1, ap);
        let b = self.expr(ty, depth - 1, ap);
        E {
            s: format!("({} ? {} : {})", c.s, a.s, b.s),
            ty,
            approx: join(a.approx, b.approx),
        }
    }

    fn float_expr(&mut self, ty: Ty, depth: u32, ap: bool) -> E {
        let n = ty.n;
        let d = depth - 1;
        let e = |s: String, approx: Option<u32>| E { s, ty, approx };
        match self.pick(16) {
            0 | 1 => self.leaf(ty, ap),
            2 => {
                let op = ["+", "-", "*", "/", "%"][self.pick(5)];
                let keeps = op == "*" || op == "/";
                let (a, b) = self.operands(ty, depth, ap && keeps);
                let approx = if keeps {
                    mul_bound(a.approx, b.approx)
                } else {
                    None
                };
                e(format!("({} {op} {})", a.s, b.s), approx)
            }
            3 => {
                // Implicit int -> float conversion (and broadcast for vectors).
                let op = ["+", "-", "*", "/"][self.pick(4)];
                let a = self.exact(ty, d);
                let i = self.exact(Ty::INT, d);
                if self.pick(2) == 0 {
                    e(format!("({} {op} {})", a.s, i.s), None)
                } else {
                    e(format!("({} {op} {})", i.s, a.s), None)
                }
            }
            4 => {
                let a = self.expr(ty, d, ap);
                e(format!("(- {})", a.s), a.approx)
            }
            5 => {
                let f = [
                    "abs", "floor", "ceil", "frac", "round", "sqrt", "saturate", "sign",
                ][self.pick(8)];
                let keeps = matches!(f, "abs" | "sqrt" | "saturate");
                let a = self.expr(ty, d, ap && keeps);
                let approx = match f {
                    "sqrt" => a.approx.map(|u| u.div_ceil(2) + 1),
                    _ => a.approx,
                };
                e(format!("{f}({})", a.s), if keeps { approx } else { None })
            }
            6 => {
                let f = ["min", "max", "fmod", "step"][self.pick(4)];
                let keeps = matches!(f, "min" | "max");
                let a = self.expr(ty, d, ap && keeps);
                let b = if f == "fmod" && n > 1 && self.pick(2) == 0 {
                    self.exact(Ty::FLOAT, d)
                } else {
                    self.expr(ty, d, ap && keeps)
                };
                let approx = if keeps {
                    join(a.approx, b.approx)
                } else {
                    None
                };
                e(format!("{f}({}, {})", a.s, b.s), approx)
            }
            7 => {
                let f = ["clamp", "lerp", "smoothstep"][self.pick(3)];
                let mixed = n > 1 && self.pick(2) == 0;
                let a = self.expr(ty, d, ap && f == "clamp");
                let (b, c) = match (f, mixed) {
                    ("clamp", true) => (self.exact(Ty::FLOAT, d), self.exact(Ty::FLOAT, d)),
                    (_, true) => (self.exact(ty, d), self.exact(Ty::FLOAT, d)),
                    _ => (self.exact(ty, d), self.exact(ty, d)),
                };
                let approx = if f == "clamp" { a.approx } else { None };
                e(format!("{f}({}, {}, {})", a.s, b.s, c.s), approx)
            }
            8 => {
                if n == 1 {
                    let m = 2 + self.pick(3) as u8;
                    match self.pick(3) {
                        0 => {
                            let a = self.exact(Ty::float(m), d);
                            let b = self.exact(Ty::float(m), d);
                            e(format!("dot({}, {})", a.s, b.s), None)
                        }
                        1 => {
                            let a = self.expr(Ty::float(m), d, ap);
                            e(format!("length({})", a.s), a.approx.map(|u| u + 3))
                        }
                        _ => {
                            let a = self.exact(Ty::float(m), d);
                            let b = self.exact(Ty::float(m), d);
                            e(format!("distance({}, {})", a.s, b.s), None)
                        }
                    }
                } else if n == 3 && self.pick(2) == 0 {
                    let a = self.exact(ty, d);
                    let b = self.exact(ty, d);
                    e(format!("cross({}, {})", a.s, b.s), None)
                } else {
                    let a = self.exact(ty, d);
                    e(format!("normalize({})", a.s), None)
                }
            }
            9 => {
                // Conversions.
                if n == 1 && self.pick(3) == 0 {
                    let b = self.exact(Ty::BOOL, d);
                    e(format!("float({})", b.s), None)
                } else {
                    let i = self.exact(Ty::int(n), d);
                    e(format!("{}({})", ty.name(), i.s), None)
                }
            }
            10 => {
                let from = 1 + self.pick(4) as u8;
                let a = self.expr(Ty::float(from), d, ap);
                let sw = self.swizzle(from, n, false);
                e(compose_swizzle(&a.s, &sw), a.approx)
            }
            11 if n > 1 => {
                // Constructor from pieces (or one broadcast scalar).
                if self.pick(3) == 0 {
                    let a = self.expr(Ty::FLOAT, d, ap);
                    return e(format!("{}({})", ty.name(), a.s), a.approx);
                }
                let mut left = n;
                let mut parts = Vec::new();
                let mut approx = None;
                while left > 0 {
                    let w = 1 + self.pick(left as usize) as u8;
                    let w = if w == left && left == n { 1 } else { w };
                    let p = self.expr(Ty::float(w), d, ap);
                    approx = join(approx, p.approx);
                    parts.push(p.s);
                    left -= w;
                }
                e(format!("{}({})", ty.name(), parts.join(", ")), approx)
            }
            12 => self.ternary(ty, depth, ap),
            13 => match self.helper_call(ty, depth) {
                Some(x) => x,
                None => self.leaf(ty, ap),
            },
            _ if self.trans && ap => {
                let f = ["sin", "cos", "exp", "log", "pow", "atan2"][self.pick(6)];
                let a = self.exact(ty, d);
                let s = match f {
                    "pow" => {
                        let b = if n > 1 && self.pick(2) == 0 {
                            self.exact(Ty::FLOAT, d)
                        } else {
                            self.exact(ty, d)
                        };
                        format!("pow({}, {})", a.s, b.s)
                    }
                    "atan2" => {
                        let b = self.exact(ty, d);
                        format!("atan2({}, {})", a.s, b.s)
                    }
                    _ => format!("{f}({})", a.s),
                };
                e(s, Some(TRANSCENDENTAL_ULP))
            }
            _ => self.leaf(ty, ap),
        }
    }

    fn int_expr(&mut self, ty: Ty, depth: u32) -> E {
        let n = ty.n;
        let d = depth - 1;
        let e = |s: String| E {
            s,
            ty,
            approx: None,
        };
        match self.pick(14) {
            0 | 1 => self.leaf(ty, false),
            2 | 3 => {
                let op = ["+", "-", "*", "/", "%", "&", "|", "^", "<<", ">>"][self.pick(10)];
                let (a, b) = self.operands(ty, depth, false);
                e(format!("({} {op} {})", a.s, b.s))
            }
            4 => {
                let op = ["-", "~"][self.pick(2)];
                let a = self.exact(ty, d);
                e(format!("({op} {})", a.s))
            }
            5 => {
                let f = ["abs", "sign"][self.pick(2)];
                let a = self.exact(ty, d);
                e(format!("{f}({})", a.s))
            }
            6 => {
                let f = ["min", "max", "pow"][self.pick(3)];
                let a = self.exact(ty, d);
                let b = self.exact(ty, d);
                e(format!("{f}({}, {})", a.s, b.s))
            }
            7 => {
                let a = self.exact(ty, d);
                let b = self.exact(ty, d);
                let c = self.exact(ty, d);
                e(format!("clamp({}, {}, {})", a.s, b.s, c.s))
            }
            8 if n == 1 => {
                let m = 2 + self.pick(3) as u8;
                let a = self.exact(Ty::int(m), d);
                let b = self.exact(Ty::int(m), d);
                e(format!("dot({}, {})", a.s, b.s))
            }
            9 => {
                if n == 1 && self.pick(3) == 0 {
                    let b = self.exact(Ty::BOOL, d);
                    e(format!("int({})", b.s))
                } else {
                    let f = self.exact(Ty::float(n), d);
                    e(format!("{}({})", ty.name(), f.s))
                }
            }
            10 => {
                let from = 1 + self.pick(4) as u8;
                let a = self.exact(Ty::int(from), d);
                let sw = self.swizzle(from, n, false);
                e(compose_swizzle(&a.s, &sw))
            }
            11 if n > 1 => {
                if self.pick(3) == 0 {
                    let a = self.exact(Ty::INT, d);
                    return e(format!("{}({})", ty.name(), a.s));
                }
                let mut left = n;
                let mut parts = Vec::new();
                while left > 0 {
                    let w = 1 + self.pick(left as usize) as u8;
                    let w = if w == left && left == n { 1 } else { w };
                    parts.push(self.exact(Ty::int(w), d).s);
                    left -= w;
                }
                e(format!("{}({})", ty.name(), parts.join(", ")))
            }
            12 => self.ternary(ty, depth, false),
            13 => match self.helper_call(ty, depth) {
                Some(x) => x,
                None => self.leaf(ty, false),
            },
            _ => self.leaf(ty, false),
        }
    }

    fn bool_expr(&mut self, depth: u32) -> E {
        let d = depth - 1;
        let e = |s: String| E {
            s,
            ty: Ty::BOOL,
            approx: None,
        };
        match self.pick(12) {
            0 | 1 => self.leaf(Ty::BOOL, false),
            2 | 3 => {
                let t = if self.pick(2) == 0 {
                    Ty::FLOAT
                } else {
                    Ty::INT
                };
                let op = ["<", "<=", ">", ">=", "==", "!="][self.pick(6)];
                let a = self.exact(t, d);
                let b = self.exact(t, d);
                e(format!("({} {op} {})", a.s, b.s))
            }
            4 => {
                let op = ["&&", "||", "^^", "=="][self.pick(4)];
                let a = self.exact(Ty::BOOL, d);
                let b = self.exact(Ty::BOOL, d);
                e(format!("({} {op} {})", a.s, b.s))
            }
            5 => {
                let a = self.exact(Ty::BOOL, d);
                e(format!("(!{})", a.s))
            }
            6 => {
                let m = 2 + self.pick(3) as u8;
                let t = if self.pick(2) == 0 {
                    Ty::float(m)
                } else {
                    Ty::int(m)
                };
                let f = ["any", "all"][self.pick(2)];
                let op = ["<", "<=", ">", ">=", "==", "!="][self.pick(6)];
                let a = self.exact(t, d);
                let b = self.exact(t, d);
                e(format!("{f}({} {op} {})", a.s, b.s))
            }
            7 => {
                let f = ["isnan", "isfinite"][self.pick(2)];
                let t = self.float_or_vec();
                let a = self.exact(t, d);
                if t.n == 1 {
                    e(format!("{f}({})", a.s))
                } else {
                    let g = ["any", "all"][self.pick(2)];
                    e(format!("{g}({f}({}))", a.s))
                }
            }
            8 => {
                let t = if self.pick(2) == 0 {
                    Ty::FLOAT
                } else {
                    Ty::INT
                };
                let a = self.exact(t, d);
                e(format!("bool({})", a.s))
            }
            9 => self.ternary(Ty::BOOL, depth, false),
            10 => match self.helper_call(Ty::BOOL, depth) {
                Some(x) => x,
                None => self.leaf(Ty::BOOL, false),
            },
            _ => self.leaf(Ty::BOOL, false),
        }
    }

    // --- statements ---------------------------------------------------------------------------

    fn edepth(&mut self) -> u32 {
        1 + self.pick(4) as u32
    }

    /// May an approximate value be stored in `v`?
    fn may_store_approx(&self, v: &Var) -> bool {
        self.trans && v.depth == self.loop_depth
    }

    fn writable(&self, filter: impl Fn(&Var) -> bool) -> Vec<usize> {
        (0..self.vars.len())
            .filter(|&i| self.vars[i].writable && filter(&self.vars[i]))
            .collect()
    }

    fn block(&mut self, nest: u32, out: &mut String, indent: usize) {
        let saved = self.vars.len();
        let count = self.pick(if nest == 0 { 12 } else { 5 });
        for _ in 0..count {
            if self.stmt_budget == 0 {
                break;
            }
            self.stmt_budget -= 1;
            self.stmt(nest, out, indent);
        }
        self.vars.truncate(saved);
    }

    fn line(out: &mut String, indent: usize, s: &str) {
        let _ = writeln!(out, "{:width$}{s}", "", width = indent * 2);
    }

    fn declare(&mut self, out: &mut String, indent: usize) {
        let ty = self.value_type();
        let name = self.fresh("x");
        let depth = self.edepth();
        let (s, approx) = if self.pick(4) == 0 {
            (format!("{} {name};", ty.name()), None)
        } else {
            let v = self.expr(ty, depth, self.trans);
            (format!("{} {name} = {};", ty.name(), v.s), v.approx)
        };
        Self::line(out, indent, &s);
        self.vars.push(Var {
            name,
            ty,
            approx,
            depth: self.loop_depth,
            writable: true,
            array: None,
        });
    }

    fn stmt(&mut self, nest: u32, out: &mut String, indent: usize) {
        let depth = self.edepth();
        match self.pick(16) {
            2 => {
                // Assignment.
                let c = self.writable(|v| v.array.is_none());
                if c.is_empty() {
                    return self.declare(out, indent);
                }
                let vi = c[self.pick(c.len())];
                let ap = self.may_store_approx(&self.vars[vi]);
                let ty = self.vars[vi].ty;
                let v = self.expr(ty, depth, ap);
                let var = &mut self.vars[vi];
                var.approx = join(var.approx, v.approx);
                Self::line(out, indent, &format!("{} = {};", var.name, v.s));
            }
            3 => {
                // Compound assignment.
                let c = self.writable(|v| v.array.is_none() && v.ty.k != K::Bool);
                if c.is_empty() {
                    return self.declare(out, indent);
                }
                let vi = c[self.pick(c.len())];
                let var = self.vars[vi].clone();
                let ops: &[&str] = if var.ty.k == K::Int {
                    &["+=", "-=", "*=", "/=", "%="]
                } else {
                    &["+=", "-=", "*=", "/="]
                };
                let mut op = ops[self.pick(ops.len())];
                if var.approx.is_some() && !self.may_store_approx(&var) {
                    return self.declare(out, indent);
                }
                if var.approx.is_some() && (op == "+=" || op == "-=") {
                    op = "*=";
                }
                let keeps = op == "*=" || op == "/=";
                let rty = if var.ty.n > 1 && keeps && self.pick(2) == 0 {
                    var.ty.scalar()
                } else {
                    var.ty
                };
                let ap = keeps && self.may_store_approx(&var);
                let v = self.expr(rty, depth, ap);
                if keeps {
                    let b = mul_bound(var.approx, v.approx);
                    self.vars[vi].approx = b;
                }
                Self::line(out, indent, &format!("{} {op} {};", var.name, v.s));
            }
            4 => {
                // Swizzle write.
                let c = self.writable(|v| v.array.is_none() && v.ty.n > 1);
                if c.is_empty() {
                    return self.declare(out, indent);
                }
                let vi = c[self.pick(c.len())];
                let var = self.vars[vi].clone();
                let w = 1 + self.pick(var.ty.n as usize) as u8;
                let sw = self.swizzle(var.ty.n, w, true);
                let ap = self.may_store_approx(&var);
                let v = self.expr(Ty { k: var.ty.k, n: w }, depth, ap);
                self.vars[vi].approx = join(var.approx, v.approx);
                Self::line(out, indent, &format!("{}.{sw} = {};", var.name, v.s));
            }
            5 => {
                let ints = self.writable(|v| v.ty == Ty::INT && v.array.is_none());
                let c = if !ints.is_empty() && self.pick(3) == 0 {
                    // A side effect behind `&&`/`||`: runs only when the left side does not decide.
                    // The counter is hidden (given a type nothing asks for) while the left side is
                    // generated, so the condition reads it once.
                    let vi = ints[self.pick(ints.len())];
                    self.vars[vi].ty = Ty { k: K::Bool, n: 4 };
                    let left = self.exact(Ty::BOOL, depth);
                    self.vars[vi].ty = Ty::INT;
                    let op = ["&&", "||"][self.pick(2)];
                    let inc = ["++", "--"][self.pick(2)];
                    let cmp = ["<", ">"][self.pick(2)];
                    let bound = INT_LITERALS[self.pick(INT_LITERALS.len())];
                    let name = &self.vars[vi].name;
                    E {
                        s: format!("({} {op} ({name}{inc} {cmp} {bound}))", left.s),
                        ty: Ty::BOOL,
                        approx: None,
                    }
                } else {
                    self.exact(Ty::BOOL, depth)
                };
                Self::line(out, indent, &format!("if ({}) {{", c.s));
                self.block(nest + 1, out, indent + 1);
                if self.pick(2) == 0 {
                    Self::line(out, indent, "} else {");
                    self.block(nest + 1, out, indent + 1);
                }
                Self::line(out, indent, "}");
            }
            6 if nest < 3 => {
                let k = self.fresh("k");
                let bound = self.pick(5);
                let step = if self.pick(3) == 0 { "k += 2" } else { "k++" };
                let step = step.replace('k', &k);
                Self::line(
                    out,
                    indent,
                    &format!("for (int {k} = 0; {k} < {bound}; {step}) {{"),
                );
                self.loop_body(&k, nest, out, indent);
                Self::line(out, indent, "}");
            }
            7 if nest < 3 => {
                let w = self.fresh("w");
                let bound = self.pick(5);
                Self::line(out, indent, &format!("int {w} = 0;"));
                let do_while = self.pick(2) == 0;
                if do_while {
                    Self::line(out, indent, "do {");
                } else {
                    Self::line(out, indent, &format!("while ({w} < {bound}) {{"));
                }
                Self::line(out, indent + 1, &format!("{w}++;"));
                self.loop_body(&w, nest, out, indent);
                if do_while {
                    Self::line(out, indent, &format!("}} while ({w} < {bound});"));
                } else {
                    Self::line(out, indent, "}");
                }
            }
            8 if self.in_loop || self.in_switch => {
                let c = self.exact(Ty::BOOL, depth);
                // `continue` needs an enclosing loop; `break` ends the innermost loop or switch.
                let kw = if self.in_loop && self.pick(2) == 0 {
                    "continue"
                } else {
                    "break"
                };
                Self::line(out, indent, &format!("if ({}) {kw};", c.s));
            }
            9 if nest < 3 => self.switch(nest, out, indent),
            10 => {
                // Array declaration.
                let ty = [Ty::FLOAT, Ty::INT, Ty::float(3), Ty::int(2)][self.pick(4)];
                let len = 1 + self.pick(4) as u32;
                let name = self.fresh("a");
                let mut approx = None;
                if self.pick(2) == 0 {
                    Self::line(out, indent, &format!("{} {name}[{len}];", ty.name()));
                } else {
                    let items: Vec<String> = (0..len)
                        .map(|_| {
                            let v = self.expr(ty, 2, self.trans);
                            approx = join(approx, v.approx);
                            v.s
                        })
                        .collect();
                    Self::line(
                        out,
                        indent,
                        &format!("{} {name}[{len}] = {{{}}};", ty.name(), items.join(", ")),
                    );
                }
                self.vars.push(Var {
                    name,
                    ty,
                    approx,
                    depth: self.loop_depth,
                    writable: true,
                    array: Some(len),
                });
            }
            11 => {
                // Array element write (in or out of bounds).
                let c = self.writable(|v| v.array.is_some());
                if c.is_empty() {
                    return self.declare(out, indent);
                }
                let vi = c[self.pick(c.len())];
                let var = self.vars[vi].clone();
                let idx = self.index(var.array.unwrap_or(1), 2);
                let compound = var.approx.is_none() && self.pick(3) == 0;
                let ap = !compound && self.may_store_approx(&var);
                let v = self.expr(var.ty, depth, ap);
                self.vars[vi].approx = join(var.approx, v.approx);
                let op = if compound { "+=" } else { "=" };
                Self::line(out, indent, &format!("{}[{idx}] {op} {};", var.name, v.s));
            }
            12 => self.call_stmt(depth, out, indent),
            13 if self.ret_ty.is_some() => {
                let ty = self.ret_ty.unwrap_or(Ty::INT);
                let c = self.exact(Ty::BOOL, depth);
                let v = self.expr(ty, depth, self.trans);
                self.ret_approx = join(self.ret_approx, v.approx);
                Self::line(out, indent, &format!("if ({}) return {};", c.s, v.s));
            }
            _ => self.declare(out, indent),
        }
    }

    fn loop_body(&mut self, counter: &str, nest: u32, out: &mut String, indent: usize) {
        self.vars.push(Var {
            name: counter.to_string(),
            ty: Ty::INT,
            approx: None,
            depth: self.loop_depth + 1,
            writable: false,
            array: None,
        });
        let (saved_loop, saved_switch) = (self.in_loop, self.in_switch);
        self.in_loop = true;
        self.in_switch = false;
        self.loop_depth += 1;
        self.block(nest + 1, out, indent + 1);
        self.loop_depth -= 1;
        self.in_loop = saved_loop;
        self.in_switch = saved_switch;
        self.vars.pop();
    }

    fn switch(&mut self, nest: u32, out: &mut String, indent: usize) {
        let scrutinee = self.exact(Ty::INT, 2);
        Self::line(out, indent, &format!("switch ({}) {{", scrutinee.s));
        let mut labels: Vec<i32> = vec![-1, 0, 1, 2, 3, 7];
        let cases = 1 + self.pick(3);
        let default_at = self.pick(cases + 2);
        let saved_switch = self.in_switch;
        self.in_switch = true;
        for c in 0..=cases {
            let label = if c == default_at {
                "default:".to_string()
            } else if c < cases {
                let l = labels.remove(self.pick(labels.len()));
                format!("case {l}:")
            } else {
                continue;
            };
            Self::line(out, indent + 1, &format!("{label} {{"));
            self.block(nest + 1, out, indent + 2);
            Self::line(out, indent + 1, "}");
            if self.pick(3) != 0 {
                Self::line(out, indent + 1, "break;");
            }
        }
        self.in_switch = saved_switch;
        Self::line(out, indent, "}");
    }

    fn call_stmt(&mut self, depth: u32, out: &mut String, indent: usize) {
        if self.helpers.is_empty() {
            return self.declare(out, indent);
        }
        let hi = self.pick(self.helpers.len());
        let h = self.helpers[hi].clone();
        let mut used: Vec<usize> = Vec::new();
        let mut args = Vec::new();
        for (t, m) in &h.params {
            if *m == Mode::In {
                args.push(self.exact(*t, depth.min(2)).s);
                continue;
            }
            let c = self.writable(|v| v.array.is_none() && v.ty == *t && v.approx.is_none());
            let c: Vec<usize> = c.into_iter().filter(|i| !used.contains(i)).collect();
            if c.is_empty() {
                return self.declare(out, indent);
            }
            let vi = c[self.pick(c.len())];
            used.push(vi);
            args.push(self.vars[vi].name.clone());
        }
        let call = format!("{}({})", h.name, args.join(", "));
        let target = match h.ret {
            Some(rt) if self.pick(3) != 0 => {
                let c = self.writable(|v| v.array.is_none() && v.ty == rt);
                let c: Vec<usize> = c.into_iter().filter(|i| !used.contains(i)).collect();
                if c.is_empty() {
                    None
                } else {
                    let vi = c[self.pick(c.len())];
                    Some(self.vars[vi].name.clone())
                }
            }
            _ => None,
        };
        match target {
            Some(t) => Self::line(out, indent, &format!("{t} = {call};")),
            None => Self::line(out, indent, &format!("{call};")),
        }
    }

    // --- functions ----------------------------------------------------------------------------

    fn param_var(name: &str, ty: Ty) -> Var {
        Var {
            name: name.to_string(),
            ty,
            approx: None,
            depth: 0,
            writable: true,
            array: None,
        }
    }

    fn helper(&mut self, index: usize, out: &mut String) {
        let name = format!("h{index}");
        let nparams = 1 + self.pick(3);
        let mut params = Vec::new();
        self.vars = self.globals.clone();
        let mut decl = Vec::new();
        for p in 0..nparams {
            let ty = self.value_type();
            let mode = [Mode::In, Mode::In, Mode::InOut, Mode::Out][self.pick(4)];
            let pname = format!("p{p}");
            let m = match mode {
                Mode::In => "",
                Mode::Out => "out ",
                Mode::InOut => "inout ",
            };
            decl.push(format!("{m}{} {pname}", ty.name()));
            params.push((ty, mode));
            self.vars.push(Self::param_var(&pname, ty));
        }
        let ret = if self.pick(4) == 0 {
            None
        } else {
            Some(self.value_type())
        };
        self.trans = false;
        self.ret_ty = ret;
        self.stmt_budget = 8;
        let ret_name = ret.map_or("void".to_string(), Ty::name);
        let _ = writeln!(out, "{ret_name} {name}({}) {{", decl.join(", "));
        self.block(0, out, 1);
        if let Some(rt) = ret {
            let d = self.edepth();
            let v = self.exact(rt, d);
            Self::line(out, 1, &format!("return {};", v.s));
        }
        out.push_str("}\n\n");
        self.helpers.push(Helper { name, params, ret });
    }

    /// The whole program, the result type of `f` and the ulp bounds of its result and of its
    /// `inout`/`out` parameters `q` and `r`.
    fn program(mut self) -> Program {
        let mut out = String::new();
        for _ in 0..self.pick(3) {
            let ty = self.value_type();
            let name = self.fresh("C");
            self.vars.clear();
            let v = self.exact(ty, 2);
            let _ = writeln!(out, "const {} {name} = {};", ty.name(), v.s);
            let mut var = Self::param_var(&name, ty);
            var.writable = false;
            self.globals.push(var);
        }
        let helpers = self.pick(3);
        for h in 0..helpers {
            self.helper(h, &mut out);
        }
        self.vars = self.globals.clone();
        for (n, t) in MAIN_PARAMS {
            self.vars.push(Self::param_var(n, t));
        }
        let ret = self.value_type();
        self.trans = true;
        self.ret_ty = Some(ret);
        self.ret_approx = None;
        self.stmt_budget = 24;
        let _ = writeln!(
            out,
            "{} f(float a, float b, int i, int j, bool p, float3 u, float4 w, int3 k, \
             inout float q, out int r) {{",
            ret.name()
        );
        self.block(0, &mut out, 1);
        let d = self.edepth();
        let v = self.expr(ret, d, true);
        self.ret_approx = join(self.ret_approx, v.approx);
        Self::line(&mut out, 1, &format!("return {};", v.s));
        out.push_str("}\n");
        let q = self
            .vars
            .iter()
            .find(|v| v.name == "q")
            .and_then(|v| v.approx);
        Program {
            text: out,
            ret_bound: self.ret_approx,
            q_bound: q,
            helpers: self.helpers,
        }
    }
}

const MAIN_PARAMS: [(&str, Ty); 10] = [
    ("a", Ty::FLOAT),
    ("b", Ty::FLOAT),
    ("i", Ty::INT),
    ("j", Ty::INT),
    ("p", Ty::BOOL),
    ("u", Ty { k: K::Float, n: 3 }),
    ("w", Ty { k: K::Float, n: 4 }),
    ("k", Ty { k: K::Int, n: 3 }),
    ("q", Ty::FLOAT),
    ("r", Ty::INT),
];

#[derive(Debug)]
struct Program {
    text: String,
    ret_bound: Option<u32>,
    q_bound: Option<u32>,
    helpers: Vec<Helper>,
}

// ---------------------------------------------------------------------------------------------
// Arguments and comparison
// ---------------------------------------------------------------------------------------------

/// One argument tuple for `f`: `a b i j p u w k q` (`r` is `out`).
#[derive(Clone, Debug)]
struct Args {
    f: [f32; 2],
    i: [i32; 2],
    p: bool,
    u: [f32; 3],
    w: [f32; 4],
    k: [i32; 3],
    q: f32,
}

impl Args {
    fn main_values(&self) -> Vec<Value> {
        vec![
            Value::Float(self.f[0]),
            Value::Float(self.f[1]),
            Value::Int(self.i[0]),
            Value::Int(self.i[1]),
            Value::Bool(self.p),
            Value::Floats(self.u.to_vec()),
            Value::Floats(self.w.to_vec()),
            Value::Ints(self.k.to_vec()),
            Value::Float(self.q),
            Value::Int(0),
        ]
    }

    /// A value of `ty` built from the tuple (for calling helpers from the host).
    fn value_of(&self, ty: Ty, n: usize) -> Value {
        let fl = |i: usize| [self.f[0], self.f[1], self.q, self.u[0], self.w[3]][(n + i) % 5];
        let il = |i: usize| [self.i[0], self.i[1], self.k[0], self.k[1], self.k[2]][(n + i) % 5];
        match (ty.k, ty.n) {
            (K::Bool, _) => Value::Bool(self.p ^ (n % 2 == 1)),
            (K::Int, 1) => Value::Int(il(0)),
            (K::Int, m) => Value::Ints((0..m as usize).map(il).collect()),
            (K::Float, 1) => Value::Float(fl(0)),
            (K::Float, m) => Value::Floats((0..m as usize).map(fl).collect()),
        }
    }
}

const SPECIAL_F: &[f32] = &[
    0.0,
    -0.0,
    1.0,
    -1.0,
    0.5,
    2.0,
    3.0,
    -2.5,
    100.0,
    f32::NAN,
    f32::INFINITY,
    f32::NEG_INFINITY,
    f32::MAX,
    f32::MIN,
    f32::MIN_POSITIVE,
    1.0e-45,
    2147483648.0,
    -2147483648.0,
    16777216.0,
    std::f32::consts::PI,
];

const SPECIAL_I: &[i32] = &[0, 1, -1, 2, 3, -3, 4, 5, 31, 32, i32::MAX, i32::MIN, 65536];

fn f32_arg() -> impl Strategy<Value = f32> {
    prop_oneof![
        3 => proptest::sample::select(SPECIAL_F),
        3 => -10.0f32..10.0,
        1 => any::<f32>(),
    ]
}

fn i32_arg() -> impl Strategy<Value = i32> {
    prop_oneof![
        3 => proptest::sample::select(SPECIAL_I),
        3 => -6i32..6,
        1 => any::<i32>(),
    ]
}

fn args_strategy() -> impl Strategy<Value = Args> {
    (
        [f32_arg(), f32_arg()],
        [i32_arg(), i32_arg()],
        any::<bool>(),
        [f32_arg(), f32_arg(), f32_arg()],
        [f32_arg(), f32_arg(), f32_arg(), f32_arg()],
        [i32_arg(), i32_arg(), i32_arg()],
        f32_arg(),
    )
        .prop_map(|(f, i, p, u, w, k, q)| Args {
            f,
            i,
            p,
            u,
            w,
            k,
            q,
        })
}

/// Distance in representable f32 values (`-0` and `+0` are 0 apart, `MAX` and `inf` 1).
fn ulp_distance(a: f32, b: f32) -> u64 {
    let key = |x: f32| {
        let i = x.to_bits() as i32;
        if i < 0 {
            i64::from(i32::MIN) - i64::from(i)
        } else {
            i64::from(i)
        }
    };
    (key(a) - key(b)).unsigned_abs()
}

fn float_lanes_match(a: f32, b: f32, bound: Option<u32>) -> bool {
    if a.is_nan() || b.is_nan() {
        return a.is_nan() && b.is_nan();
    }
    match bound {
        None => a.to_bits() == b.to_bits(),
        Some(u) => {
            a == b
                || ulp_distance(a, b) <= u64::from(u)
                || (f64::from(a) - f64::from(b)).abs() <= f64::from(f32::MIN_POSITIVE)
        }
    }
}

/// Compares two values lane by lane; `bound` applies to float lanes.
fn values_match(x: &Value, y: &Value, bound: Option<u32>) -> bool {
    match (x, y) {
        (Value::Float(a), Value::Float(b)) => float_lanes_match(*a, *b, bound),
        (Value::Floats(a), Value::Floats(b)) => {
            a.len() == b.len()
                && a.iter()
                    .zip(b)
                    .all(|(a, b)| float_lanes_match(*a, *b, bound))
        }
        (Value::Array(a), Value::Array(b)) | (Value::Struct(a), Value::Struct(b)) => {
            a.len() == b.len() && a.iter().zip(b).all(|(a, b)| values_match(a, b, bound))
        }
        _ => x == y,
    }
}

fn engine() -> &'static Engine {
    static ENGINE: OnceLock<Engine> = OnceLock::new();
    ENGINE.get_or_init(|| Engine::new(EngineConfig::default()).expect("host JIT engine"))
}

/// An engine that calls, rather than inlines, every global function it can (`EngineConfig::inline_limit`
/// 0), so the generated helpers and the shaders' functions cross real calls.
fn calling_engine() -> &'static Engine {
    static ENGINE: OnceLock<Engine> = OnceLock::new();
    ENGINE.get_or_init(|| {
        Engine::new(EngineConfig {
            inline_limit: 0,
            ..EngineConfig::default()
        })
        .expect("host JIT engine")
    })
}

fn compile_text(text: &str) -> Result<Module, String> {
    let mut sources = SourceMap::new();
    let (module, diags) = compile(
        &mut sources,
        Source::Text(Path::new("gen.msl"), text),
        &NoImports,
        &FrontendOptions::default(),
    );
    module.ok_or_else(|| render(&sources, &diags))
}

fn function_id(m: &Module, name: &str) -> FunctionId {
    let i = m
        .functions
        .iter()
        .position(|f| f.name == name)
        .unwrap_or_else(|| panic!("no function `{name}` in the module"));
    FunctionId(i as u32)
}

/// Runs `name` on `args` in both engines; `Err` describes a difference.
fn compare_call(
    m: &Module,
    interp: &Interpreter<'_>,
    unit: &metasl::Unit,
    name: &str,
    args: &[Value],
    ret_bound: Option<u32>,
    out_bounds: &[Option<u32>],
) -> Result<(), String> {
    let fid = function_id(m, name);
    let want = interp
        .call_function(fid, args)
        .map_err(|e| format!("interpreter failed on {name}{args:?}: {e}"))?;
    let got = unit
        .call_id(fid, args, &StateBlock::new())
        .map_err(|e| format!("JIT failed on {name}{args:?}: {e}"))?;
    let ok_ret = values_match(&want.0, &got.0, ret_bound);
    let ok_outs = want.1.len() == got.1.len()
        && want
            .1
            .iter()
            .zip(&got.1)
            .enumerate()
            .all(|(i, (a, b))| values_match(a, b, out_bounds.get(i).copied().flatten()));
    if ok_ret && ok_outs {
        Ok(())
    } else {
        Err(format!(
            "engines differ on {name}{args:?} (ulp bound of the result {ret_bound:?}, of outs \
             {out_bounds:?}):\n  interpreter: {:?} outs {:?}\n  JIT:         {:?} outs {:?}",
            want.0, want.1, got.0, got.1
        ))
    }
}

/// Compiles a generated program once and compares `f` and every helper on each argument tuple.
fn check_program(p: &Program, tuples: &[Args]) -> Result<(), String> {
    let module = compile_text(&p.text)
        .map_err(|d| format!("generated program does not compile:\n{}\n{d}", p.text))?;
    let interp = Interpreter::new(&module).map_err(|e| format!("interpreter: {e}"))?;
    for engine in [engine(), calling_engine()] {
        let unit = engine
            .compile_module(module.clone())
            .map_err(|e| format!("JIT compile failed: {e}\n{}", p.text))?;
        check_program_unit(p, &module, &interp, &unit, tuples)?;
    }
    Ok(())
}

/// [`check_program`] for one compiled unit.
fn check_program_unit(
    p: &Program,
    module: &Module,
    interp: &Interpreter,
    unit: &metasl::Unit,
    tuples: &[Args],
) -> Result<(), String> {
    for t in tuples {
        compare_call(
            module,
            interp,
            unit,
            "f",
            &t.main_values(),
            p.ret_bound,
            &[p.q_bound, None],
        )
        .map_err(|e| format!("{e}\nprogram:\n{}", p.text))?;
        for h in &p.helpers {
            let args: Vec<Value> = h
                .params
                .iter()
                .enumerate()
                .map(|(n, (ty, _))| t.value_of(*ty, n))
                .collect();
            compare_call(module, interp, unit, &h.name, &args, None, &[])
                .map_err(|e| format!("{e}\nprogram:\n{}", p.text))?;
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 128,
        rng_seed: RngSeed::Fixed(0x6d65_7461_736c),
        max_shrink_iters: 2000,
        ..ProptestConfig::default()
    })]

    /// Random programs give the same results in the interpreter and the JIT.
    #[test]
    fn random_programs_agree(
        choices in proptest::collection::vec(0u32..1 << 16, 0..600),
        tuples in proptest::collection::vec(args_strategy(), 4),
    ) {
        let program = Gen::new(choices).program();
        if let Err(e) = check_program(&program, &tuples) {
            return Err(TestCaseError::fail(e));
        }
    }
}

/// The generator's output compiles for a spread of fixed choice sequences (so a front-end change that
/// rejects generated programs is noticed here, not as a mismatch), and it does produce the constructs
/// the property is meant to cover.
#[test]
fn generator_produces_valid_programs_with_every_construct() {
    let mut seen = String::new();
    let mut state = 0x2545_f491_4f6c_dd1du64;
    for case in 0..48u32 {
        let choices: Vec<u32> = (0..600)
            .map(|_| {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                (state >> 40) as u32
            })
            .collect();
        let p = Gen::new(choices).program();
        if let Err(d) = compile_text(&p.text) {
            panic!("case {case} does not compile:\n{}\n{d}", p.text);
        }
        seen.push_str(&p.text);
    }
    for needle in [
        "for (",
        "while (",
        "do {",
        "switch (",
        "case ",
        "default:",
        "break;",
        "continue;",
        "inout ",
        "out ",
        "return ",
        "sin(",
        "pow(",
        "% ",
        "<< ",
        "? ",
        "&&",
        "int(",
        "float(",
        "normalize(",
        "smoothstep(",
        "[",
        "(0.0 / 0.0)",
        "-2147483648",
        "else",
    ] {
        assert!(
            seen.contains(needle),
            "no generated program contains `{needle}`"
        );
    }
    // The empty choice sequence gives the simplest program, which must compile too.
    let p = Gen::new(Vec::new()).program();
    compile_text(&p.text).unwrap();
}

/// The comparison itself: bit-exact unless a bound is given, NaN matches NaN.
#[test]
fn comparison_rules() {
    assert!(float_lanes_match(f32::NAN, -f32::NAN, None));
    assert!(!float_lanes_match(0.0, -0.0, None));
    assert!(!float_lanes_match(
        1.0,
        f32::from_bits(1.0f32.to_bits() + 1),
        None
    ));
    assert!(float_lanes_match(
        1.0,
        f32::from_bits(1.0f32.to_bits() + 2),
        Some(2)
    ));
    assert!(!float_lanes_match(
        1.0,
        f32::from_bits(1.0f32.to_bits() + 3),
        Some(2)
    ));
    assert!(float_lanes_match(f32::MAX, f32::INFINITY, Some(1)));
    assert!(!float_lanes_match(1.0, f32::NAN, Some(100)));
    assert!(!values_match(&Value::Int(1), &Value::Int(2), Some(100)));
    assert_eq!(mul_bound(Some(2), None), Some(3));
    assert_eq!(join(None, None), None);
}

// ---------------------------------------------------------------------------------------------
// Hand-written shader programs
// ---------------------------------------------------------------------------------------------

const SHADERS: &str = r#"
struct Light { float3 dir; Color color; };

float3 shift(float3 p, float k) { return p * k + float3(0.25, -0.5, 1.0); }

shader Layered {
  input:
    Color base = Color(0.8, 0.4, 0.2, 1.0) { display_name("Base"); };
    float gain = 2.0 { soft_range(float(0), float(100)); };
    int octaves = 3;
    float3 light_dir = float3(0.0, 0.6, 0.8);
    bool flip = false;
  output:
    Color result;
    float weight;
    int steps;
  float acc;
  float3 last;

  float octave(float3 p, int o) {
      float s = 0.0;
      for (int t = 0; t <= o; t++) {
          s += frac(dot(p, float3(1.5, 2.25, 3.125)) * (t + 1)) / (t + 1);
      }
      return s;
  }

  void main() {
      float3 n = normalize(state::normal);
      if (flip) n = -n;
      float ndl = max(dot(n, normalize(light_dir)), 0.0);
      float s = 0.0;
      int c = 0;
      for (int o = 0; o < 8; o++) {
          if (o >= octaves) break;
          s += octave(shift(state::position, gain), o);
          c++;
      }
      acc += s;
      last = state::position;
      weight = s * ndl + acc;
      steps = c * 10 + octaves;
      result = base * Color(ndl, ndl, ndl, 1.0) * gain;
      result.a = 1.0;
  }
};

shader Members {
  input:
    float3 tint = float3(1.0, 0.5, 0.25);
    int mode = 1;
  output:
    float3 out_color;
    int calls;
    float hist[4];
  int counter;
  float arr[4];

  float3 pick(int m, float3 c) {
      switch (m) {
        case 0: return c.zyx;
        case 1: c = c * 2.0;
        case 2: return c + float3(1.0);
        default: break;
      }
      return float3(-1.0);
  }

  void record(float v) {
      arr[counter % 4] = v;
      counter++;
  }

  void main() {
      record(float(counter) * 0.5 + state::position.x);
      out_color = pick(mode, tint) * arr[(counter + 3) % 4];
      calls = counter;
      for (int t = 0; t < 4; t++) hist[t] = arr[t];
  }

  float scaled(float x, out float y) {
      y = x * float(counter);
      return x + tint.y;
  }
};

shader Transcendental {
  input:
    float freq = 3.0;
    float2 uv = float2(0.25, 0.75);
  output:
    float wave;
    float3 env;
  void main() {
      float2 t = uv + state::position.xy;
      wave = sin(t.x * freq) * cos(t.y * freq);
      env = float3(exp(-t.x), log(1.0 + t.y * t.y), pow(abs(t.x) + 0.5, freq)) * atan2(t.y, t.x);
  }
};

shader StateReader {
  output:
    float4 tc;
    float3 pos;
    float nd;
    int res;
    bool back;
  void main() {
      tc = state::texture_coordinate[0] + state::texture_coordinate[1] * 10.0;
      pos = state::position * 2.0 - state::origin + state::direction;
      nd = state::dot_nd * state::ray_length;
      res = state::image_x_resolution * 1000 + state::image_y_resolution;
      back = state::backside;
  }
};
"#;

/// Ulp bound for a named shader variable (outputs computed with transcendentals).
fn shader_var_bound(name: &str) -> Option<u32> {
    match name {
        // sin * cos and products of exp/log/pow with atan2: 2 + 2 + 1 ulp, and one more multiply.
        "wave" | "env" => Some(3 * TRANSCENDENTAL_ULP + 2),
        _ => None,
    }
}

/// An engine that compiles each instance's `main` with its inputs folded in (`EngineConfig::specialize`).
fn specializing_engine() -> &'static Engine {
    static ENGINE: OnceLock<Engine> = OnceLock::new();
    ENGINE.get_or_init(|| {
        Engine::new(EngineConfig {
            specialize: true,
            ..EngineConfig::default()
        })
        .expect("host JIT engine")
    })
}

/// Instantiates `shader` in both engines, calls `main` `calls` times and compares every variable
/// after each call; then the same with the JIT instance specialised to its inputs, and with every
/// call of a global function made out of line.
fn compare_shader(
    m: &Module,
    unit: &metasl::Unit,
    shader: &str,
    inputs: &[(&str, Value)],
    state: &State,
    calls: usize,
) {
    let specializing = specializing_engine().compile_module(m.clone()).unwrap();
    let calling = calling_engine().compile_module(m.clone()).unwrap();
    for unit in [unit, &specializing, &calling] {
        compare_shader_with(m, unit, shader, inputs, state, calls);
    }
}

/// [`compare_shader`] for one unit.
fn compare_shader_with(
    m: &Module,
    unit: &metasl::Unit,
    shader: &str,
    inputs: &[(&str, Value)],
    state: &State,
    calls: usize,
) {
    let interp = Interpreter::new(m).unwrap();
    let sid = m.find_shader(shader).unwrap();
    let mut a = interp.instantiate(sid, inputs).unwrap();
    let mut b = unit.instantiate(shader, inputs).unwrap();
    let specialized = unit.engine_config().specialize;
    assert_eq!(b.is_specialized(), specialized);
    let block = StateBlock::from_state(state);
    let names: Vec<String> = m.shaders[sid.index()]
        .vars
        .iter()
        .map(|v| v.name.clone())
        .collect();
    for call in 0..=calls {
        for name in &names {
            let want = a.get(m, name).unwrap();
            let got = b.get(name).unwrap();
            assert!(
                values_match(want, &got, shader_var_bound(name)),
                "{shader}.{name} after {call} calls: interpreter {want:?}, JIT {got:?} \
                 (specialized: {specialized})"
            );
        }
        if call < calls {
            interp
                .call_method(&mut a, Method::Name("main"), state)
                .unwrap();
            b.shade(&block).unwrap();
        }
    }
}

fn shader_module() -> (Module, metasl::Unit) {
    let m = compile_text(SHADERS).unwrap_or_else(|d| panic!("{d}"));
    let unit = engine().compile_module(m.clone()).unwrap();
    (m, unit)
}

fn moved_state() -> State {
    let mut s = State::default();
    s.set(StateVar::Position, Value::Floats(vec![0.3, -1.7, 2.5]));
    s.set(StateVar::Normal, Value::Floats(vec![0.0, 0.6, 0.8]));
    s
}

#[test]
fn shader_defaults_and_overrides_agree() {
    let (m, unit) = shader_module();
    compare_shader(&m, &unit, "Layered", &[], &State::default(), 2);
    compare_shader(
        &m,
        &unit,
        "Layered",
        &[
            ("gain", Value::Float(-3.5)),
            ("octaves", Value::Int(7)),
            ("flip", Value::Bool(true)),
            ("base", Value::Floats(vec![0.1, 0.2, 0.3, 0.4])),
        ],
        &moved_state(),
        3,
    );
    compare_shader(
        &m,
        &unit,
        "Layered",
        &[
            ("octaves", Value::Int(i32::MIN)),
            ("gain", Value::Float(f32::NAN)),
        ],
        &moved_state(),
        1,
    );
}

#[test]
fn shader_members_persist_across_calls_in_both_engines() {
    let (m, unit) = shader_module();
    for mode in [0, 1, 2, 3, -7] {
        compare_shader(
            &m,
            &unit,
            "Members",
            &[("mode", Value::Int(mode))],
            &moved_state(),
            6,
        );
    }
}

#[test]
fn shader_method_with_arguments_agrees() {
    let (m, unit) = shader_module();
    let interp = Interpreter::new(&m).unwrap();
    let sid = m.find_shader("Members").unwrap();
    let mut a = interp.instantiate(sid, &[]).unwrap();
    let mut b = unit.instantiate("Members", &[]).unwrap();
    let state = State::default();
    let block = StateBlock::new();
    for x in [1.5f32, -0.0, f32::INFINITY] {
        interp
            .call_method(&mut a, Method::Name("main"), &state)
            .unwrap();
        b.shade(&block).unwrap();
        let args = [Value::Float(x), Value::Float(0.0)];
        let want = interp
            .call_method_with_args(&mut a, Method::Name("scaled"), &args, &state)
            .unwrap();
        let got = b.call_method("scaled", &args, &block).unwrap();
        assert!(
            values_match(&want.0, &got.0, None) && want.1.len() == got.1.len(),
            "scaled({x}): {want:?} vs {got:?}"
        );
        for (w, g) in want.1.iter().zip(&got.1) {
            assert!(values_match(w, g, None), "scaled({x}) out: {w:?} vs {g:?}");
        }
    }
}

#[test]
fn shader_transcendentals_and_state_agree() {
    let (m, unit) = shader_module();
    compare_shader(&m, &unit, "Transcendental", &[], &State::default(), 1);
    compare_shader(
        &m,
        &unit,
        "Transcendental",
        &[
            ("freq", Value::Float(17.25)),
            ("uv", Value::Floats(vec![-2.0, 0.125])),
        ],
        &moved_state(),
        1,
    );
    let mut s = moved_state();
    s.set(
        StateVar::TextureCoordinate,
        Value::Array(vec![
            Value::Floats(vec![0.5, 0.25, 0.0, 1.0]),
            Value::Floats(vec![1.0, 2.0, 3.0, 4.0]),
            Value::Floats(vec![9.0; 4]),
            Value::Floats(vec![-9.0; 4]),
        ]),
    );
    s.set(StateVar::DotNd, Value::Float(-0.25));
    s.set(StateVar::RayLength, Value::Float(12.5));
    s.set(StateVar::ImageXResolution, Value::Int(1920));
    s.set(StateVar::Backside, Value::Bool(true));
    compare_shader(&m, &unit, "StateReader", &[], &State::default(), 1);
    compare_shader(&m, &unit, "StateReader", &[], &s, 1);
}
