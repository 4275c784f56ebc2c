//! The random program generator of the differential tests: a choice sequence in, a well-typed
//! MetaSL program (source text) out, with the ulp bound each result may differ by between engines.
//! It uses only `std`, so the fuzz targets can include this file (`#[path]`) and drive it with
//! fuzzer bytes; `differential` drives it with proptest.
//!
//! What the generator covers: expression trees over `bool`, `int`, `int2..4`, `float`, `float2..4`
//! (literals including `0`, `-0`, NaN as `0.0 / 0.0`, infinities, huge and tiny values, `INT_MIN`,
//! `INT_MAX`; parameters; locals (float3/float4 ones also read as `Color3`/`Color`, converting back
//! implicitly); state variables read bare or as `state::NAME`; arithmetic with int `/` and `%` by zero and `INT_MIN / -1`; shifts;
//! bit operations; comparisons; `?:` (also component-wise with a `boolN` condition and a scalar operand);
//! `&&`/`||`/`^^`; swizzles including scalar swizzles; constructors;
//! conversions `int(x)`, `float(i)`, `bool(x)`; implicit int-to-float conversion and scalar broadcast
//! in binary operators; the exactly specified builtins `abs min max clamp saturate floor ceil frac
//! round fmod sqrt dot cross normalize lerp step smoothstep sign length distance any all isnan
//! isfinite`, int `pow`, and the transcendental ones `sin cos exp log pow atan2`), and statements
//! (declarations with and without initialisers, scalar initialisers of vectors (broadcast), assignments, compound assignments, swizzle writes,
//! `if`/`else`, `for` loops with constant bounds or (in `f`) bounds that depend on the arguments,
//! `while` and `do`/`while` loops with a counter, `break`, `continue`, early `return`, `switch` with
//! fall-through and `default`, arrays with initialiser lists, constant in-bounds and variable (in- or
//! out-of-bounds) indices, calls of helpers with `out`/`inout` arguments).
//!
//! Each result carries the ulp bound the engines may differ by on it; how the bound is tracked
//! through the tree is described in `differential`, which compares with it.
//!
//! The choice sequence the generator consumes is the proptest input, so shrinking (fewer choices,
//! smaller numbers) shrinks the program: choice 0 is always the simplest alternative.

use std::fmt::Write as _;

/// How far apart (in representable f32 values) the engines may be on one transcendental result.
pub const TRANSCENDENTAL_ULP: u32 = 2;

// ---------------------------------------------------------------------------------------------
// Types and expressions of the generator
// ---------------------------------------------------------------------------------------------

#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub enum K {
    Bool,
    Int,
    Float,
}

/// A generated type: a scalar kind and a width (bool only as a scalar).
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub struct Ty {
    pub k: K,
    pub n: u8,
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

pub fn join(a: Option<u32>, b: Option<u32>) -> Option<u32> {
    match (a, b) {
        (None, None) => None,
        (x, y) => Some(x.unwrap_or(0).max(y.unwrap_or(0))),
    }
}

/// Bound of a product or quotient: the operands' relative errors add, plus one rounding.
pub fn mul_bound(a: Option<u32>, b: Option<u32>) -> Option<u32> {
    match (a, b) {
        (None, None) => None,
        (x, y) => Some(x.unwrap_or(0) + y.unwrap_or(0) + 1),
    }
}

#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub enum Mode {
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
pub struct Helper {
    pub name: String,
    pub params: Vec<(Ty, Mode)>,
    pub ret: Option<Ty>,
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
pub struct Gen {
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
    pub fn new(choices: Vec<u32>) -> Gen {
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
                    let v = self.vars[vi].clone();
                    // A float3/float4 read as a `Color3`/`Color` (dialect section 11: colours are
                    // vectors), which converts back implicitly wherever the vector is expected.
                    let colour = matches!((ty.k, ty.n), (K::Float, 3 | 4)) && self.pick(4) == 3;
                    let s = match (ty.n, colour) {
                        (3, true) => format!("Color3({})", v.name),
                        (4, true) => format!("Color({})", v.name),
                        _ => v.name.clone(),
                    };
                    return E {
                        s,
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
            7 => self.state_read(ty),
            _ => self.literal(ty),
        }
    }

    /// A state variable of type `ty` read by its bare name (dialect section 11) or as `state::NAME`;
    /// the engines read the same default state. A literal when no state variable has that type.
    fn state_read(&mut self, ty: Ty) -> E {
        const FLOAT1: &[&str] = &[
            "dot_nd",
            "ray_length",
            "near_clip",
            "far_clip",
            "aspect_ratio",
        ];
        const FLOAT2: &[&str] = &["raster"];
        const FLOAT3: &[&str] = &[
            "normal",
            "geometry_normal",
            "direction",
            "origin",
            "position",
        ];
        const FLOAT4: &[&str] = &["texture_coordinate[0]", "texture_coordinate[3]"];
        const INT1: &[&str] = &["image_x_resolution", "image_y_resolution", "window_left"];
        let names = match (ty.k, ty.n) {
            (K::Float, 1) => FLOAT1,
            (K::Float, 2) => FLOAT2,
            (K::Float, 3) => FLOAT3,
            (K::Float, 4) => FLOAT4,
            (K::Int, 1) => INT1,
            _ => return self.literal(ty),
        };
        let name = names[self.pick(names.len())];
        let prefix = if self.pick(2) == 0 { "" } else { "state::" };
        E {
            s: format!("{prefix}{name}"),
            ty,
            approx: None,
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
        // On vectors, also the component-wise form (dialect section 11): a `boolN` condition from a
        // lane-wise comparison, both operands evaluated, either of them possibly a broadcast scalar.
        let lanes = if ty.n > 1 { self.pick(3) } else { 0 };
        if lanes > 0 {
            let cmp_ty = if self.pick(2) == 0 {
                Ty::float(ty.n)
            } else {
                Ty::int(ty.n)
            };
            let op = ["<", "<=", ">", ">=", "==", "!="][self.pick(6)];
            let (l, r) = (self.exact(cmp_ty, depth - 1), self.exact(cmp_ty, depth - 1));
            let a = self.expr(ty, depth - 1, ap);
            let b = if lanes == 2 {
                self.expr(ty.scalar(), depth - 1, ap)
            } else {
                self.expr(ty, depth - 1, ap)
            };
            return E {
                s: format!("(({} {op} {}) ? {} : {})", l.s, r.s, a.s, b.s),
                ty,
                approx: join(a.approx, b.approx),
            };
        }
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
        let how = self.pick(5);
        let (s, approx) = if how == 0 {
            (format!("{} {name};", ty.name()), None)
        } else if how == 4 && ty.n > 1 {
            // Scalar broadcast in an initialiser (dialect section 11), an int one for int or float lanes.
            let k = if self.pick(2) == 0 {
                Ty::INT
            } else {
                ty.scalar()
            };
            let v = self.expr(k, depth, self.trans && k.k == K::Float);
            (format!("{} {name} = {};", ty.name(), v.s), v.approx)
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
                let bound = self.loop_bound();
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

    /// The bound of a `for` loop: a constant, or in `f` one that depends on the arguments (at most 7
    /// whatever the loop body writes), so the units a call spends differ from one argument tuple to the
    /// next and a budget near them is exceeded by some calls and not by others.
    fn loop_bound(&mut self) -> String {
        if self.trans && self.pick(4) == 0 {
            ["min(i, 7)", "(j & 7)"][self.pick(2)].to_string()
        } else {
            self.pick(5).to_string()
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
    pub fn program(mut self) -> Program {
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

pub const MAIN_PARAMS: [(&str, Ty); 10] = [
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
pub struct Program {
    pub text: String,
    pub ret_bound: Option<u32>,
    pub q_bound: Option<u32>,
    pub helpers: Vec<Helper>,
}
