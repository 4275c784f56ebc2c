//! The standard library, one arm per [`Builtin`], with the formulas of dialect section 5.
//! Spectra, BSDF helpers and textures go through `metasl-runtime`, so the interpreter and
//! compiled code share one implementation of them.

use crate::interp::{Frame, InterpError, Interpreter, to_spectrum};
use crate::lanes::{Lanes, ValueExt};
use crate::math;
use metasl_ir::{Arg, Builtin, ParamMode, Scalar, Type};
use metasl_runtime::{MslFloat3, bsdf, spectrum};
use metasl_value::Value;

/// Evaluates a builtin call: arguments (in order; places read for `inout`), the function, then
/// the copy-back of `out`/`inout` places.
pub(crate) fn call(
    it: &Interpreter<'_>,
    fr: &mut Frame<'_>,
    func: Builtin,
    args: &[Arg],
    ty: &Type,
) -> Result<Value, InterpError> {
    let mut types = Vec::with_capacity(args.len());
    for a in args {
        types.push(match a {
            Arg::Value(e) => it.ty(fr, *e).clone(),
            Arg::Place(p) => it.place_type(fr, p),
        });
    }
    // Every overload of one builtin has the same parameter modes.
    let modes: Vec<ParamMode> = func.overloads()[0].params.iter().map(|(_, m)| *m).collect();
    let (vals, places) = it.args(fr, args, &modes, &types)?;
    let (ret, outs) = apply(it, func, &vals, &types, ty);
    it.write_back(fr, places, outs);
    Ok(ret)
}

fn floats(v: &Value, n: usize) -> Vec<f32> {
    let f = v.floats();
    if f.len() == 1 && n > 1 {
        vec![f[0]; n]
    } else {
        f
    }
}

fn fv(v: Vec<f32>, ty: &Type) -> Value {
    Lanes::F(v).into_value(ty)
}

fn map(v: &Value, ty: &Type, f: impl Fn(f32) -> f32) -> Value {
    fv(v.floats().into_iter().map(f).collect(), ty)
}

fn map2(a: &Value, b: &Value, ty: &Type, f: impl Fn(f32, f32) -> f32) -> Value {
    let n = ty.component_count().unwrap_or(1) as usize;
    fv(
        floats(a, n)
            .into_iter()
            .zip(floats(b, n))
            .map(|(x, y)| f(x, y))
            .collect(),
        ty,
    )
}

fn map3(a: &Value, b: &Value, c: &Value, ty: &Type, f: impl Fn(f32, f32, f32) -> f32) -> Value {
    let n = ty.component_count().unwrap_or(1) as usize;
    let (a, b, c) = (floats(a, n), floats(b, n), floats(c, n));
    fv((0..n).map(|i| f(a[i], b[i], c[i])).collect(), ty)
}

fn fmin(a: f32, b: f32) -> f32 {
    if a < b { a } else { b }
}

fn fmax(a: f32, b: f32) -> f32 {
    if a > b { a } else { b }
}

fn saturate(x: f32) -> f32 {
    fmin(fmax(x, 0.0), 1.0)
}

fn dot(a: &[f32], b: &[f32]) -> f32 {
    let mut s = a[0] * b[0];
    for i in 1..a.len() {
        s += a[i] * b[i];
    }
    s
}

fn v3(v: &Value) -> [f32; 3] {
    let f = v.floats();
    [f[0], f[1], f[2]]
}

fn f3(x: [f32; 3]) -> Value {
    Value::Floats(x.to_vec())
}

/// Exact integer power with wrapping; negative exponents per dialect section 5.
fn ipow(base: i32, exp: i32) -> i32 {
    if exp < 0 {
        return match base {
            1 => 1,
            -1 => {
                if exp % 2 == 0 {
                    1
                } else {
                    -1
                }
            }
            _ => 0,
        };
    }
    let (mut result, mut b, mut e) = (1i32, base, exp as u32);
    while e > 0 {
        if e & 1 == 1 {
            result = result.wrapping_mul(b);
        }
        b = b.wrapping_mul(b);
        e >>= 1;
    }
    result
}

fn is_int(t: &Type) -> bool {
    t.is_int_based()
}

/// The builtins of set N with int or float lanes: ints stay ints when every argument is int;
/// a float argument makes the computation float, rounded back to the int result saturating.
fn numeric(
    args: &[Value],
    types: &[Type],
    ty: &Type,
    fi: impl Fn(&[i32]) -> i32,
    ff: impl Fn(&[f32]) -> f32,
) -> Value {
    let n = ty.component_count().unwrap_or(1) as usize;
    if types.iter().all(is_int) {
        let lanes: Vec<Vec<i32>> = args
            .iter()
            .map(|a| match a.lanes() {
                Lanes::I(v) if v.len() == 1 && n > 1 => vec![v[0]; n],
                Lanes::I(v) => v,
                _ => unreachable!("validated IR: int lanes"),
            })
            .collect();
        return Lanes::I(
            (0..n)
                .map(|i| fi(&lanes.iter().map(|l| l[i]).collect::<Vec<_>>()))
                .collect(),
        )
        .into_value(ty);
    }
    let lanes: Vec<Vec<f32>> = args.iter().map(|a| floats(a, n)).collect();
    let out = Lanes::F(
        (0..n)
            .map(|i| ff(&lanes.iter().map(|l| l[i]).collect::<Vec<_>>()))
            .collect(),
    );
    out.convert(ty.scalar().unwrap_or(Scalar::Float))
        .into_value(ty)
}

fn void() -> Value {
    Value::Struct(Vec::new())
}

/// The function itself on evaluated arguments: result and `out`/`inout` values in argument order.
/// The one exhaustive match over [`Builtin`] (a builtin added to the table does not compile until it
/// is placed in a family); each family function handles its own arms.
fn apply(
    it: &Interpreter<'_>,
    func: Builtin,
    a: &[Value],
    types: &[Type],
    ty: &Type,
) -> (Value, Vec<Value>) {
    use Builtin::*;
    match func {
        Abs | Sign | Min | Max | Clamp | Pow | Acos | Asin | Atan | Cos | Sin | Tan | Exp
        | Exp2 | Log | Log2 | Log10 | Sqrt | Rsqrt | Ceil | Floor | Frac | Round | Saturate
        | Degrees | Radians | Atan2 | Step | Fmod | Lerp | Smoothstep | Isnan | Isfinite | All
        | Any | Modf | Sincos | Transpose => math(func, a, types, ty),
        Cross | Dot | Length | Distance | Normalize | Faceforward | Reflect | Refract
        | TransformToLocal | TransformFromLocal | RotateBasis => geometry(func, a, ty),
        Luminance | EvalAtWavelength | MaxValue | MinValue | MaxValueWavelength
        | MinValueWavelength => color(func, a, types),
        BsdfInvalidSample | BsdfCheckType | BsdfComponentSum | BsdfChooseComponent => {
            bsdf_helpers(func, a)
        }
        Tex1D | Tex2D | Tex3D | TexCube => texture(it, func, a),
        Ddx | Ddy => unreachable!("validated IR: ddx/ddy are Expr::Derivative"),
    }
}

/// Lane-wise math of dialect section 5 (sets N and S), `modf`, `sincos`, `transpose`.
fn math(func: Builtin, a: &[Value], types: &[Type], ty: &Type) -> (Value, Vec<Value>) {
    use Builtin::*;
    let one = |v: Value| (v, Vec::new());
    match func {
        Abs => one(numeric(
            a,
            types,
            ty,
            |x| x[0].wrapping_abs(),
            |x| x[0].abs(),
        )),
        Sign => one(numeric(
            a,
            types,
            ty,
            |x| x[0].signum(),
            |x| {
                if x[0] > 0.0 {
                    1.0
                } else if x[0] < 0.0 {
                    -1.0
                } else {
                    0.0
                }
            },
        )),
        Min => one(numeric(
            a,
            types,
            ty,
            |x| if x[0] < x[1] { x[0] } else { x[1] },
            |x| fmin(x[0], x[1]),
        )),
        Max => one(numeric(
            a,
            types,
            ty,
            |x| if x[0] > x[1] { x[0] } else { x[1] },
            |x| fmax(x[0], x[1]),
        )),
        Clamp => one(numeric(
            a,
            types,
            ty,
            |x| {
                let m = if x[0] > x[1] { x[0] } else { x[1] };
                if m < x[2] { m } else { x[2] }
            },
            |x| fmin(fmax(x[0], x[1]), x[2]),
        )),
        Pow => one(numeric(
            a,
            types,
            ty,
            |x| ipow(x[0], x[1]),
            |x| math::pow(x[0], x[1]),
        )),
        Acos => one(map(&a[0], ty, math::acos)),
        Asin => one(map(&a[0], ty, math::asin)),
        Atan => one(map(&a[0], ty, math::atan)),
        Cos => one(map(&a[0], ty, math::cos)),
        Sin => one(map(&a[0], ty, math::sin)),
        Tan => one(map(&a[0], ty, math::tan)),
        Exp => one(map(&a[0], ty, math::exp)),
        Exp2 => one(map(&a[0], ty, math::exp2)),
        Log => one(map(&a[0], ty, math::log)),
        Log2 => one(map(&a[0], ty, math::log2)),
        Log10 => one(map(&a[0], ty, math::log10)),
        Sqrt => one(map(&a[0], ty, math::sqrt)),
        Rsqrt => one(map(&a[0], ty, math::rsqrt)),
        Ceil => one(map(&a[0], ty, libm::ceilf)),
        Floor => one(map(&a[0], ty, libm::floorf)),
        Frac => one(map(&a[0], ty, |x| x - libm::floorf(x))),
        Round => one(map(&a[0], ty, |x| libm::floorf(x + 0.5))),
        Saturate => one(map(&a[0], ty, saturate)),
        Degrees => one(map(&a[0], ty, |x| x * (180.0 / std::f32::consts::PI))),
        Radians => one(map(&a[0], ty, |x| x * (std::f32::consts::PI / 180.0))),
        Atan2 => one(map2(&a[0], &a[1], ty, math::atan2)),
        Step => one(map2(&a[0], &a[1], ty, |e, x| if x < e { 0.0 } else { 1.0 })),
        Fmod => one(map2(&a[0], &a[1], ty, libm::fmodf)),
        Lerp => one(map3(&a[0], &a[1], &a[2], ty, |p, q, x| {
            p * (1.0 - x) + q * x
        })),
        Smoothstep => one(map3(&a[0], &a[1], &a[2], ty, |lo, hi, x| {
            let t = saturate((x - lo) / (hi - lo));
            t * t * (3.0 - 2.0 * t)
        })),
        Isnan => one(Lanes::B(a[0].floats().into_iter().map(f32::is_nan).collect()).into_value(ty)),
        Isfinite => {
            one(Lanes::B(a[0].floats().into_iter().map(f32::is_finite).collect()).into_value(ty))
        }
        All | Any => {
            let Lanes::B(b) = a[0].lanes().convert(Scalar::Bool) else {
                unreachable!()
            };
            one(Value::Bool(if func == All {
                b.iter().all(|&x| x)
            } else {
                b.iter().any(|&x| x)
            }))
        }
        Modf => {
            let (frac, int): (Vec<f32>, Vec<f32>) =
                a[0].floats().into_iter().map(libm::modff).unzip();
            (fv(frac, ty), vec![fv(int, ty)])
        }
        Sincos => {
            let t = &types[0];
            (
                void(),
                vec![map(&a[0], t, math::sin), map(&a[0], t, math::cos)],
            )
        }
        Transpose => {
            let Type::Matrix(_, r, c) = types[0] else {
                unreachable!("validated IR")
            };
            let (r, c) = (usize::from(r), usize::from(c));
            let idx: Vec<usize> = (0..c)
                .flat_map(|j| (0..r).map(move |i| i * c + j))
                .collect();
            one(a[0].lanes().select(&idx).into_value(ty))
        }
        _ => unreachable!("{func:?} is not handled by `math`"),
    }
}

/// Vector geometry: products, lengths, reflection and refraction, bases.
fn geometry(func: Builtin, a: &[Value], ty: &Type) -> (Value, Vec<Value>) {
    use Builtin::*;
    let one = |v: Value| (v, Vec::new());
    match func {
        Cross => {
            let (p, q) = (v3(&a[0]), v3(&a[1]));
            one(f3([
                p[1] * q[2] - p[2] * q[1],
                p[2] * q[0] - p[0] * q[2],
                p[0] * q[1] - p[1] * q[0],
            ]))
        }
        Dot => match (a[0].lanes(), a[1].lanes()) {
            (Lanes::I(p), Lanes::I(q)) => one(Value::Int(
                p.iter()
                    .zip(&q)
                    .fold(0i32, |s, (x, y)| s.wrapping_add(x.wrapping_mul(*y))),
            )),
            _ => one(Value::Float(dot(&a[0].floats(), &a[1].floats()))),
        },
        Length => {
            let v = a[0].floats();
            one(Value::Float(math::sqrt(dot(&v, &v))))
        }
        Distance => {
            let d: Vec<f32> = a[0]
                .floats()
                .iter()
                .zip(a[1].floats())
                .map(|(x, y)| x - y)
                .collect();
            one(Value::Float(math::sqrt(dot(&d, &d))))
        }
        Normalize => {
            let v = a[0].floats();
            let len = math::sqrt(dot(&v, &v));
            if len == 0.0 {
                one(a[0].clone())
            } else {
                one(fv(v.iter().map(|x| x / len).collect(), ty))
            }
        }
        Faceforward => {
            let (n, i, ng) = (a[0].floats(), a[1].floats(), a[2].floats());
            one(if dot(&i, &ng) < 0.0 {
                a[0].clone()
            } else {
                fv(n.iter().map(|x| -x).collect(), ty)
            })
        }
        Reflect => {
            let (i, n) = (v3(&a[0]), v3(&a[1]));
            let d = 2.0 * dot(&n, &i);
            one(f3([i[0] - d * n[0], i[1] - d * n[1], i[2] - d * n[2]]))
        }
        Refract => {
            let (i, n, eta) = (v3(&a[0]), v3(&a[1]), a[2].f());
            let c = dot(&n, &i);
            let k = 1.0 - eta * eta * (1.0 - c * c);
            if k < 0.0 {
                one(f3([0.0; 3]))
            } else {
                let s = eta * c + math::sqrt(k);
                one(f3([
                    eta * i[0] - s * n[0],
                    eta * i[1] - s * n[1],
                    eta * i[2] - s * n[2],
                ]))
            }
        }
        TransformToLocal => {
            let (d, u, v, n) = (v3(&a[0]), v3(&a[1]), v3(&a[2]), v3(&a[3]));
            one(f3([dot(&d, &u), dot(&d, &v), dot(&d, &n)]))
        }
        TransformFromLocal => {
            let (d, u, v, n) = (v3(&a[0]), v3(&a[1]), v3(&a[2]), v3(&a[3]));
            one(f3(std::array::from_fn(|k| {
                d[0] * u[k] + d[1] * v[k] + d[2] * n[k]
            })))
        }
        RotateBasis => {
            let (u, v, angle) = (v3(&a[0]), v3(&a[1]), a[2].f());
            let (s, c) = (math::sin(angle), math::cos(angle));
            let nu = std::array::from_fn(|k| c * u[k] + s * v[k]);
            let nv = std::array::from_fn(|k| c * v[k] - s * u[k]);
            (void(), vec![f3(nu), f3(nv)])
        }
        _ => unreachable!("{func:?} is not handled by `geometry`"),
    }
}

/// Colour and spectrum functions (through `metasl_runtime::spectrum`).
fn color(func: Builtin, a: &[Value], types: &[Type]) -> (Value, Vec<Value>) {
    use Builtin::*;
    let one = |v: Value| (v, Vec::new());
    match func {
        Luminance => one(Value::Float(match types[0] {
            Type::Spectrum => spectrum::luminance(&to_spectrum(&a[0])),
            _ => {
                let c = a[0].floats();
                spectrum::color_luminance(c[0], c[1], c[2])
            }
        })),
        EvalAtWavelength => one(Value::Float(spectrum::eval_at_wavelength(
            &to_spectrum(&a[0]),
            a[1].f(),
        ))),
        MaxValue => one(Value::Float(spectrum::max_value(&to_spectrum(&a[0])))),
        MinValue => one(Value::Float(spectrum::min_value(&to_spectrum(&a[0])))),
        MaxValueWavelength => one(Value::Float(spectrum::max_value_wavelength(&to_spectrum(
            &a[0],
        )))),
        MinValueWavelength => one(Value::Float(spectrum::min_value_wavelength(&to_spectrum(
            &a[0],
        )))),
        _ => unreachable!("{func:?} is not handled by `color`"),
    }
}

/// The BSDF helpers of dialect section 7 (through `metasl_runtime::bsdf`).
fn bsdf_helpers(func: Builtin, a: &[Value]) -> (Value, Vec<Value>) {
    use Builtin::*;
    let one = |v: Value| (v, Vec::new());
    match func {
        BsdfInvalidSample => {
            let s = v3(&a[0]);
            let mut sampled = MslFloat3 {
                x: s[0],
                y: s[1],
                z: s[2],
            };
            let mut weight = to_spectrum(&a[1]);
            let r = bsdf::bsdf_invalid_sample(&mut sampled, &mut weight);
            (
                Value::BsdfComponents(r),
                vec![
                    f3([sampled.x, sampled.y, sampled.z]),
                    Value::Floats(weight.samples.to_vec()),
                ],
            )
        }
        BsdfCheckType => one(Value::BsdfComponents(bsdf::bsdf_check_type(
            v3(&a[0]),
            v3(&a[1]),
            v3(&a[2]),
            a[3].bits(),
        ))),
        BsdfComponentSum => {
            let (pmf, types) = (array_floats(&a[0]), array_bits(&a[1]));
            one(Value::Float(bsdf::bsdf_component_sum(
                &pmf,
                &types,
                a[2].bits(),
            )))
        }
        BsdfChooseComponent => {
            let (pmf, types) = (array_floats(&a[0]), array_bits(&a[1]));
            let mut select = a[2].f();
            let mut norm = 0.0;
            let r = bsdf::bsdf_choose_component(&pmf, &types, &mut select, a[3].bits(), &mut norm);
            (
                Value::Int(r),
                vec![Value::Float(select), Value::Float(norm)],
            )
        }
        _ => unreachable!("{func:?} is not handled by `bsdf_helpers`"),
    }
}

/// Texture lookups in the interpreter's store (single-point: derivatives zero, level 0).
fn texture(it: &Interpreter<'_>, func: Builtin, a: &[Value]) -> (Value, Vec<Value>) {
    use Builtin::*;
    let one = |v: Value| (v, Vec::new());
    match func {
        Tex1D => {
            let c = it
                .textures
                .borrow()
                .tex1d(handle(&a[0]), a[1].f(), 0.0, 0.0);
            one(Value::Floats(vec![c.r, c.g, c.b, c.a]))
        }
        Tex2D => {
            let p = a[1].floats();
            let c = it
                .textures
                .borrow()
                .tex2d(handle(&a[0]), [p[0], p[1]], [0.0; 2], [0.0; 2]);
            one(Value::Floats(vec![c.r, c.g, c.b, c.a]))
        }
        Tex3D => {
            let c = it
                .textures
                .borrow()
                .tex3d(handle(&a[0]), v3(&a[1]), [0.0; 3], [0.0; 3]);
            one(Value::Floats(vec![c.r, c.g, c.b, c.a]))
        }
        TexCube => {
            let c = it
                .textures
                .borrow()
                .tex_cube(handle(&a[0]), v3(&a[1]), [0.0; 3], [0.0; 3]);
            one(Value::Floats(vec![c.r, c.g, c.b, c.a]))
        }
        _ => unreachable!("{func:?} is not handled by `texture`"),
    }
}

fn handle(v: &Value) -> metasl_runtime::TextureHandle {
    match v {
        Value::Texture(h) => *h,
        other => unreachable!("validated IR: {other:?} is not a texture"),
    }
}

fn array_floats(v: &Value) -> Vec<f32> {
    match v {
        Value::Array(items) => items.iter().map(Value::f).collect(),
        other => unreachable!("validated IR: {other:?} is not an array"),
    }
}

fn array_bits(v: &Value) -> Vec<u32> {
    match v {
        Value::Array(items) => items.iter().map(Value::bits).collect(),
        other => unreachable!("validated IR: {other:?} is not an array"),
    }
}
