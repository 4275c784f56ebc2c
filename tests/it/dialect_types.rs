//! Dialect section 11's type rules on both engines: colours as four-vectors (every conversion
//! direction in initialisers, assignments, arguments, returns and binary operators; overload choices;
//! swizzles and indexing of colours), scalar broadcast where a value initialises or is assigned to a
//! variable, component-wise `?:` (with the side effects of both operands, in order) and the built-in
//! `Ray` struct. Each case is a program whose `f` is called with arguments in the text form of values
//! and must give the expected value, exactly, in the interpreter and in the JIT (inlined, and with
//! every function called out of line). What stays refused is checked by its diagnostic.

use crate::support::{calling_engine, compile_text, engine, function_id, values_match};
use metasl::StateBlock;
use metasl::interp::{Interpreter, Value, parse_value};

/// `(name, program, arguments of f, expected result of f)`.
type Case = (
    &'static str,
    &'static str,
    &'static [&'static str],
    &'static str,
);

const COLOR_VECTOR: &[Case] = &[
    // Initialisation, both directions, both widths.
    (
        "init float4 from Color",
        "float4 f(Color c) { float4 v = c; return v; }",
        &["Color(1, 2, 3, 4)"],
        "float4(1, 2, 3, 4)",
    ),
    (
        "init Color from float4",
        "Color f(float4 v) { Color c = v; return c; }",
        &["float4(1, 2, 3, 4)"],
        "Color(1, 2, 3, 4)",
    ),
    (
        "init float3 from Color3",
        "float3 f(Color3 c) { float3 v = c; return v; }",
        &["Color3(0.5, 1, 2)"],
        "float3(0.5, 1, 2)",
    ),
    (
        "init Color3 from float3",
        "Color3 f(float3 v) { Color3 c = v; return c; }",
        &["float3(0.5, 1, 2)"],
        "Color3(0.5, 1, 2)",
    ),
    (
        "init Color from int4 (lanes convert too)",
        "Color f(int4 v) { Color c = v; return c; }",
        &["int4(1, -2, 3, 4)"],
        "Color(1, -2, 3, 4)",
    ),
    // Assignment.
    (
        "assign float4 to Color",
        "Color f(float4 v) { Color c; c = v; return c; }",
        &["float4(4, 3, 2, 1)"],
        "Color(4, 3, 2, 1)",
    ),
    (
        "assign Color3 to float3",
        "float3 f(Color3 c) { float3 v = float3(9); v = c; return v; }",
        &["Color3(1, 2, 3)"],
        "float3(1, 2, 3)",
    ),
    (
        "assign to a Color field of a struct",
        "struct S { Color c; int k; };
         Color f(float4 v) { S s; s.c = v; return s.c; }",
        &["float4(1, 0, 1, 0)"],
        "Color(1, 0, 1, 0)",
    ),
    // Arguments.
    (
        "Color argument to a float4 parameter",
        "float g(float4 v) { return v.w; }
         float f(Color c) { return g(c); }",
        &["Color(1, 2, 3, 4)"],
        "4",
    ),
    (
        "float3 argument to a Color3 parameter",
        "float g(Color3 c) { return c.g; }
         float f(float3 v) { return g(v); }",
        &["float3(1, 2, 3)"],
        "2",
    ),
    (
        "Color3 argument to a builtin on float3 (dot)",
        "float f(Color3 c) { return dot(c, float3(1, 1, 1)); }",
        &["Color3(1, 2, 3)"],
        "6",
    ),
    // Returns.
    (
        "return Color as float4",
        "float4 f(Color c) { return c; }",
        &["Color(1, 2, 3, 4)"],
        "float4(1, 2, 3, 4)",
    ),
    (
        "return float3 as Color3",
        "Color3 f(float3 v) { return v; }",
        &["float3(1, 2, 3)"],
        "Color3(1, 2, 3)",
    ),
    // Mixed binary operators meet at the colour.
    (
        "float3 + Color3 is a Color3",
        "int k(Color3 c) { return 1; }
         int k(float3 v) { return 2; }
         int f(float3 v, Color3 c) { return k(v + c) * 10 + k(c - v); }",
        &["float3(1, 2, 3)", "Color3(1, 1, 1)"],
        "11",
    ),
    (
        "Color * float4 values",
        "Color f(Color c, float4 v) { return c * v; }",
        &["Color(1, 2, 3, 4)", "float4(2, 2, 0.5, -1)"],
        "Color(2, 4, 1.5, -4)",
    ),
    (
        "int4 - Color",
        "Color f(int4 v, Color c) { return v - c; }",
        &["int4(1, 2, 3, 4)", "Color(0.5)"],
        "Color(0.5, 1.5, 2.5, 3.5)",
    ),
    (
        "float3 == Color3 is lane-wise",
        "bool3 f(float3 v, Color3 c) { return v == c; }",
        &["float3(1, 2, 3)", "Color3(1, 0, 3)"],
        "bool3(true, false, true)",
    ),
    (
        "compound assignment of a float3 to a Color3",
        "Color3 f(Color3 c, float3 v) { c += v; c *= v; return c; }",
        &["Color3(1, 1, 1)", "float3(1, 2, 3)"],
        "Color3(2, 6, 12)",
    ),
    (
        "compound assignment of a Color to a float4 (and Color3 to float3) converts back",
        "float4 f(float4 w, Color c, float3 v) { w *= c; w += Color(1); v -= Color3(c.rgb); return w + float4(v, 0); }",
        &[
            "float4(1, 2, 3, 4)",
            "Color(2, 0.5, 1, 0.25)",
            "float3(1, 1, 1)",
        ],
        "float4(2, 2.5, 4, 2)",
    ),
];

const OVERLOADS: &[Case] = &[
    (
        "exact matches win over colour conversions",
        "int k(float4 v) { return 1; }
         int k(Color c) { return 2; }
         int f(float4 v, Color c) { return k(v) * 10 + k(c); }",
        &["float4(0)", "Color(0)"],
        "12",
    ),
    (
        "a colour converts only when nothing fits without it: Color3 -> Spectrum is kept",
        "int k(float3 v) { return 1; }
         int k(Spectrum s) { return 2; }
         int f(Color3 c) { return k(c); }",
        &["Color3(1)"],
        "2",
    ),
    (
        "int -> float is preferred to a colour conversion",
        "int k(Color3 c, float x) { return 1; }
         int k(float3 v, float x) { return 2; }
         int f(float3 v) { return k(v, 1); }",
        &["float3(1)"],
        "2",
    ),
    (
        "the only candidate takes a colour for a vector",
        "int k(float3 v) { return 3; }
         int f(Color3 c) { return k(c); }",
        &["Color3(1)"],
        "3",
    ),
    (
        "lerp(Color, float4, float) picks the Color overload",
        "int kind(Color c) { return 1; }
         int kind(float4 v) { return 2; }
         int f(Color a, float4 b) { return kind(lerp(a, b, 0.5)) * 10 + kind(lerp(b, a, 0.5)); }",
        &["Color(0)", "float4(1)"],
        "11",
    ),
    (
        "lerp(Color, float4, float) values",
        "Color f(Color a, float4 b) { return lerp(a, b, 0.25); }",
        &["Color(0, 0, 0, 0)", "float4(4, 8, -4, 1)"],
        "Color(1, 2, -1, 0.25)",
    ),
];

const SWIZZLES: &[Case] = &[
    (
        ".xy of a Color",
        "float2 f(Color c) { return c.xy; }",
        &["Color(1, 2, 3, 4)"],
        "float2(1, 2)",
    ),
    (
        ".z of a Color3",
        "float f(Color3 c) { return c.z; }",
        &["Color3(1, 2, 3)"],
        "3",
    ),
    (
        ".wzyx of a Color is a Color",
        "Color f(Color c) { return c.wzyx; }",
        &["Color(1, 2, 3, 4)"],
        "Color(4, 3, 2, 1)",
    ),
    (
        ".xyz of a Color to float3",
        "float3 f(Color c) { float3 v = c.xyz; return v; }",
        &["Color(1, 2, 3, 4)"],
        "float3(1, 2, 3)",
    ),
    (
        "written .xw of a Color",
        "Color f(Color c) { c.xw = float2(8, 9); return c; }",
        &["Color(1, 2, 3, 4)"],
        "Color(8, 2, 3, 9)",
    ),
    (
        "written .y of a Color3",
        "Color3 f(Color3 c) { c.y += 5; return c; }",
        &["Color3(1, 2, 3)"],
        "Color3(1, 7, 3)",
    ),
    (
        ".rgba on a float4",
        "float4 f(float4 v) { return v.abgr; }",
        &["float4(1, 2, 3, 4)"],
        "float4(4, 3, 2, 1)",
    ),
    (
        "written .rb of a float3",
        "float3 f(float3 v) { v.rb = float2(7, 8); return v; }",
        &["float3(1, 2, 3)"],
        "float3(7, 2, 8)",
    ),
    (
        "constant and variable index reads of a Color",
        "float f(Color c, int i) { return c[2] * 10 + c[i]; }",
        &["Color(1, 2, 3, 4)", "3"],
        "34",
    ),
    (
        "index writes of a Color3",
        "Color3 f(Color3 c, int i) { c[0] = 9; c[i] *= 2; return c; }",
        &["Color3(1, 2, 3)", "2"],
        "Color3(9, 2, 6)",
    ),
    (
        "an index past the end of a Color reads zero",
        "float f(Color c, int i) { return c[i]; }",
        &["Color(1, 2, 3, 4)", "4"],
        "0",
    ),
];

const BROADCAST: &[Case] = &[
    (
        "float3 initialised by an int",
        "float3 f() { float3 v = 1; return v; }",
        &[],
        "float3(1, 1, 1)",
    ),
    (
        "Color assigned a float",
        "Color f() { Color c = Color(1, 2, 3, 4); c = 0.5; return c; }",
        &[],
        "Color(0.5, 0.5, 0.5, 0.5)",
    ),
    (
        "Color3 initialised by a runtime float",
        "Color3 f(float x) { Color3 c = x * 2; return c; }",
        &["1.25"],
        "Color3(2.5, 2.5, 2.5)",
    ),
    (
        "Spectrum initialised by an int",
        "Spectrum f() { Spectrum s = 2; return s; }",
        &[],
        "Spectrum(2)",
    ),
    (
        "return 0 from a Color function",
        "Color f() { return 0; }",
        &[],
        "Color(0, 0, 0, 0)",
    ),
    (
        "return a float from a float2 function",
        "float2 f(float x) { return x; }",
        &["-3"],
        "float2(-3, -3)",
    ),
    (
        "int3 and bool2 and half3 and double2",
        "float f() { int3 i = 7; bool2 b = true; half3 h = 1; double2 d = 1.5;
                     return float(i.y) + (b.y ? 1.0 : 0.0) + float(h.z) + float(d.x); }",
        &[],
        "10.5",
    ),
    (
        "a matrix initialised by a scalar",
        "float2x2 f() { float2x2 m = 3; return m; }",
        &[],
        "float2x2(3, 3, 3, 3)",
    ),
    (
        "compound assignment of a scalar to a Color",
        "Color f() { Color c = 1; c *= 2; c += 1; return c; }",
        &[],
        "Color(3, 3, 3, 3)",
    ),
    (
        "elements of an initialiser list",
        "float3 f() { float3 a[2] = {0, 1}; return a[0] + a[1]; }",
        &[],
        "float3(1, 1, 1)",
    ),
    (
        "a struct field assigned an int",
        "struct S { float3 v; Color c; };
         float4 f() { S s; s.v = 2; s.c = 1; return float4(s.v, s.c.a); }",
        &[],
        "float4(2, 2, 2, 1)",
    ),
    (
        "an element of a float3 array assigned a scalar",
        "float3 f(int i) { float3 a[3]; a[i] = 4; return a[1]; }",
        &["1"],
        "float3(4, 4, 4)",
    ),
];

const SELECT: &[Case] = &[
    (
        "bool2: v < 0 ? -v : v",
        "float2 f(float2 v) { return v < 0 ? -v : v; }",
        &["float2(-1, 2)"],
        "float2(1, 2)",
    ),
    (
        "bool3 with Color3 operands",
        "Color3 f(Color3 c) { return c > 0.5 ? c : Color3(0); }",
        &["Color3(0.25, 0.75, 1)"],
        "Color3(0, 0.75, 1)",
    ),
    (
        "bool4 with Color operands: color > threshold ? color : Color(0)",
        "Color f(Color color, float threshold) { return color > threshold ? color : Color(0); }",
        &["Color(0.1, 0.9, 0.5, 0.6)", "0.5"],
        "Color(0, 0.9, 0, 0.6)",
    ),
    (
        "bool3 condition from arguments, scalar operands broadcast",
        "float3 f(bool3 b) { return b ? 1.0 : 0.0; }",
        &["bool3(true, false, true)"],
        "float3(1, 0, 1)",
    ),
    (
        "bool3 ? v : 0.0",
        "float3 f(bool3 b, float3 v) { return b ? v : 0.0; }",
        &["bool3(false, true, true)", "float3(1, 2, 3)"],
        "float3(0, 2, 3)",
    ),
    (
        "bool4 ? int : Color (int converts to float lanes)",
        "Color f(bool4 b, Color c) { return b ? 1 : c; }",
        &["bool4(true, false, false, true)", "Color(5, 6, 7, 8)"],
        "Color(1, 6, 7, 1)",
    ),
    (
        "bool4 with int4 operands",
        "int4 f(bool4 b, int4 x, int4 y) { return b ? x : y; }",
        &["bool4(false, true, false, true)", "int4(1, 2, 3, 4)", "int4(-1, -2, -3, -4)"],
        "int4(-1, 2, -3, 4)",
    ),
    (
        "bool2 with bool2 operands",
        "bool2 f(bool2 b, bool2 x) { return b ? x : !x; }",
        &["bool2(true, false)", "bool2(true, true)"],
        "bool2(true, false)",
    ),
    (
        "bool3 with a float3 and a Color3 operand is a Color3",
        "int k(Color3 c) { return 1; }
         int k(float3 v) { return 2; }
         int f(bool3 b, float3 v, Color3 c) { return k(b ? v : c); }",
        &["bool3(true)", "float3(0)", "Color3(0)"],
        "1",
    ),
    (
        "both operands run, the left one first",
        "float3 g(inout int n, int k, float3 v) { n = n * 10 + k; return v; }
         int f(bool3 b) { int n = 0; float3 r = b ? g(n, 1, float3(1)) : g(n, 2, float3(2)); return n; }",
        &["bool3(true, false, true)"],
        "12",
    ),
    (
        "both operands run and each lane takes its side",
        "float3 g(inout int n, int k, float3 v) { n = n * 10 + k; return v; }
         float3 f(bool3 b) { int n = 0; float3 r = b ? g(n, 1, float3(1)) : g(n, 2, float3(2)); return r + float(n); }",
        &["bool3(true, false, true)"],
        "float3(13, 14, 13)",
    ),
    (
        "a bool condition still runs one operand only",
        "float3 g(inout int n, int k, float3 v) { n = n * 10 + k; return v; }
         int f(bool b) { int n = 0; float3 r = b ? g(n, 1, float3(1)) : g(n, 2, float3(2)); return n; }",
        &["false"],
        "2",
    ),
    (
        "a bool condition with a scalar branch broadcasts it",
        "float3 f(bool b, float3 v) { return b ? v : 0.0; }",
        &["false", "float3(1, 2, 3)"],
        "float3(0, 0, 0)",
    ),
    (
        "component-wise select with side effects in the condition",
        "bool3 g(inout int n) { n += 1; return bool3(true, false, n > 0); }
         float3 f() { int n = 0; float3 r = g(n) ? float3(1) : float3(2); return r + float(n); }",
        &[],
        "float3(2, 3, 2)",
    ),
];

const RAY: &[Case] = &[
    (
        "Ray local from Ray(o, d)",
        "float3 f(float3 o, float3 d) { Ray r = Ray(o, d); return r.origin * 10 + r.direction; }",
        &["float3(1, 2, 3)", "float3(4, 5, 6)"],
        "float3(14, 25, 36)",
    ),
    (
        "Ray parameter and return value",
        "Ray make(float3 o, float3 d) { return Ray(o, d); }
         float3 at(Ray r, float t) { return r.origin + t * r.direction; }
         float3 f(float t) { return at(make(float3(1, 0, 0), float3(0, 1, 0)), t); }",
        &["2"],
        "float3(1, 2, 0)",
    ),
    (
        "Ray as f's own parameter and result",
        "Ray f(Ray r) { r.direction = -r.direction; return r; }",
        &["Ray(float3(1, 2, 3), float3(4, 5, 6))"],
        "Ray(float3(1, 2, 3), float3(-4, -5, -6))",
    ),
    (
        "Ray as a struct field, written through the field",
        "struct Hit { Ray ray; float t; };
         float f() { Hit h; h.ray = Ray(float3(1), float3(2)); h.ray.direction.y = 5; h.t = 0.5;
                     return h.ray.direction.y + h.ray.origin.x + h.t; }",
        &[],
        "6.5",
    ),
    (
        "an array of Rays",
        "float3 f(int i) { Ray rs[2]; rs[0] = Ray(float3(1), float3(2)); rs[1] = rs[0]; rs[i].origin.x = 7;
                           return rs[1].origin + rs[0].direction; }",
        &["1"],
        "float3(9, 3, 3)",
    ),
    (
        "Ray from colours (they convert to float3)",
        "float3 f(Color3 a, Color3 b) { Ray r = Ray(a, b); return r.direction; }",
        &["Color3(1, 2, 3)", "Color3(4, 5, 6)"],
        "float3(4, 5, 6)",
    ),
    (
        "Ray from an initialiser list, zero without one",
        "float3 f() { Ray a = {float3(1), float3(2)}; Ray z; return a.origin + z.direction + a.direction; }",
        &[],
        "float3(3, 3, 3)",
    ),
    (
        "a program's own struct Ray replaces the built-in one",
        "struct Ray { float length; };
         float f() { Ray r = Ray(2.5); return r.length; }",
        &[],
        "2.5",
    ),
];

/// Compiles `src`, runs `f` on `args` in the interpreter and on both JIT engines, and checks each
/// result against `expected` exactly.
fn run(name: &str, src: &str, args: &[&str], expected: &str) -> Result<(), String> {
    let m = compile_text(src).map_err(|d| format!("{name}: does not compile:\n{d}"))?;
    let fid = function_id(&m, "f");
    let func = m.function(fid);
    let vals: Vec<Value> = func
        .params
        .iter()
        .zip(args)
        .map(|(p, a)| parse_value(a, &p.ty, &m).map_err(|e| format!("{name}: {e}")))
        .collect::<Result<_, _>>()?;
    if vals.len() != func.params.len() {
        return Err(format!("{name}: f takes {} arguments", func.params.len()));
    }
    let want = parse_value(expected, &func.ret, &m).map_err(|e| format!("{name}: {e}"))?;
    let interp = Interpreter::new(&m).map_err(|e| format!("{name}: {e}"))?;
    let (got, _) = interp
        .call_function(fid, &vals)
        .map_err(|e| format!("{name}: interpreter: {e}"))?;
    if !values_match(&got, &want, None) {
        return Err(format!(
            "{name}: interpreter gives {got:?}, expected {want:?}"
        ));
    }
    for (label, eng) in [
        ("JIT", engine()),
        ("JIT, out-of-line calls", calling_engine()),
    ] {
        let unit = eng
            .compile_module(m.clone())
            .map_err(|e| format!("{name}: {label}: {e}"))?;
        let (got, _) = unit
            .call_id(fid, &vals, &StateBlock::new())
            .map_err(|e| format!("{name}: {label}: {e}"))?;
        if !values_match(&got, &want, None) {
            return Err(format!("{name}: {label} gives {got:?}, expected {want:?}"));
        }
    }
    Ok(())
}

fn run_table(cases: &[Case]) {
    let failures: Vec<String> = cases
        .iter()
        .filter_map(|(name, src, args, expected)| run(name, src, args, expected).err())
        .collect();
    assert!(failures.is_empty(), "{}", failures.join("\n\n"));
}

#[test]
fn colors_convert_to_and_from_vectors() {
    run_table(COLOR_VECTOR);
}

#[test]
fn overloads_with_colour_conversions() {
    run_table(OVERLOADS);
}

#[test]
fn swizzles_and_indexing_of_colours() {
    run_table(SWIZZLES);
}

#[test]
fn scalars_broadcast_where_they_initialise_or_are_assigned() {
    run_table(BROADCAST);
}

#[test]
fn component_wise_select() {
    run_table(SELECT);
}

#[test]
fn the_ray_type() {
    run_table(RAY);
}

/// `(name, program, what the first error must say)`.
const REFUSED: &[(&str, &str, &str)] = &[
    (
        "a bool3 condition with 4-component operands",
        "Color f(bool3 b, Color c) { return b ? c : Color(0); }",
        "a `bool3` condition selects between 3-component operands, found `Color` (4 components)",
    ),
    (
        "a bool2 condition with float3 operands",
        "float3 f(bool2 b, float3 v) { return b ? v : 0.0; }",
        "a `bool2` condition selects between 2-component operands, found `float3` (3 components)",
    ),
    (
        "a float condition",
        "float f(float x) { return x ? 1.0 : 0.0; }",
        "a `?:` condition must be `bool` or `boolN`, found `float`",
    ),
    (
        "a scalar does not broadcast in an argument",
        "float g(float3 v) { return v.x; }
         float f() { return g(0); }",
        "no overload of `g`",
    ),
    (
        "a float does not broadcast to int lanes",
        "int3 f() { int3 v = 1.5; return v; }",
        "mismatched types: expected `int3`, found `float`",
    ),
    (
        "Color3 and float4 differ in width",
        "float4 f(Color3 c) { float4 v = c; return v; }",
        "mismatched types: expected `float4`, found `Color3`",
    ),
    (
        "float3 + Color has no common type",
        "Color f(float3 v, Color c) { return v + c; }",
        "operator `+` cannot be applied to `float3` and `Color`",
    ),
    (
        "an overload tie through colour conversions is an ambiguity",
        "int k(float4 a, Color b) { return 1; }
         int k(Color a, float4 b) { return 2; }
         int f(Color c) { return k(c, c); }",
        "ambiguous",
    ),
    (
        "a Ray needs two float3 values",
        "Ray f() { return Ray(float3(1)); }",
        "`Ray` has 2 fields, the list has 1 values",
    ),
];

#[test]
fn what_stays_refused_is_named() {
    let mut failures = Vec::new();
    for (name, src, want) in REFUSED {
        match compile_text(src) {
            Ok(_) => failures.push(format!("{name}: compiles")),
            Err(d) if !d.contains(want) => {
                failures.push(format!("{name}: expected `{want}` in:\n{d}"))
            }
            Err(_) => {}
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n\n"));
}

const RAY_SHADER: &str = "
shader Probe {
  input:
    Ray probe = Ray(float3(1, 2, 3), float3(0, 0, 1));
    Color3 tint = float3(0.5, 1, 2);
  output:
    float3 hit;
    Color result;
  void main() {
    hit = probe.origin + 2 * probe.direction;
    result = hit.z > 4 ? Color(tint, 0) : 0;
    result.a = 1;
  }
};
";

/// A `Ray` input is an ordinary struct input: reflected as `Ray`, defaulted and bound alike in both
/// engines (and the outputs it feeds agree).
#[test]
fn a_ray_input_is_reflected_and_bound_in_both_engines() {
    let m = compile_text(RAY_SHADER).unwrap_or_else(|d| panic!("{d}"));
    let unit = engine().compile_module(m.clone()).unwrap();
    let info = unit
        .shaders()
        .into_iter()
        .find(|s| s.name == "Probe")
        .unwrap();
    let probe = info.inputs.iter().find(|v| v.name == "probe").unwrap();
    assert_eq!(unit.type_name(&probe.ty), "Ray");
    let ray_ty = probe.ty.clone();
    let bound = parse_value("Ray(float3(0), float3(1, 1, 1))", &ray_ty, &m).unwrap();
    let interp = Interpreter::new(&m).unwrap();
    let sid = m.find_shader("Probe").unwrap();
    for (inputs, hit, result) in [
        (vec![], "float3(1, 2, 5)", "Color(0.5, 1, 2, 1)"),
        (
            vec![("probe", bound)],
            "float3(2, 2, 2)",
            "Color(0, 0, 0, 1)",
        ),
    ] {
        let mut a = interp.instantiate(sid, &inputs).unwrap();
        let mut b = unit.instantiate("Probe", &inputs).unwrap();
        let state = metasl::interp::State::default();
        interp
            .call_method(&mut a, metasl::interp::Method::Name("main"), &state)
            .unwrap();
        b.shade(&StateBlock::from_state(&state)).unwrap();
        for (name, want) in [("hit", hit), ("result", result)] {
            let var = m.shaders[sid.index()]
                .vars
                .iter()
                .find(|v| v.name == name)
                .unwrap();
            let want = parse_value(want, &var.ty, &m).unwrap();
            let (x, y) = (a.get(&m, name).unwrap(), b.get(name).unwrap());
            assert!(
                values_match(x, &want, None) && values_match(&y, &want, None),
                "{name} with {inputs:?}: interpreter {x:?}, JIT {y:?}, expected {want:?}"
            );
        }
    }
}
