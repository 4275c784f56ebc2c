#!/usr/bin/env python3
"""Fits the polynomial kernels of src/vecmath.rs and prints them as Rust constants.

Each kernel is fitted in f64 (Python floats) by weighted least squares at 400 Chebyshev nodes,
iterated with Lawson's reweighting towards the minimax solution, with the error weighted so that
what is minimised is the relative error of the final function. The printed bound is the maximum
relative error of the polynomial (evaluated in f64) against Python's math library on a 20001-point
grid; it is an approximation error only (the f64 evaluation adds ~1e-16). The target was about
2e-9 (0.03 ulp of f32), far inside the 2-ulp contract.

Run: python3 crates/metasl-codegen/tools/vecmath_fit.py (no dependencies).
"""
import math


def solve(a, b):
    n = len(a)
    m = [row[:] + [b[i]] for i, row in enumerate(a)]
    for c in range(n):
        p = max(range(c, n), key=lambda r: abs(m[r][c]))
        m[c], m[p] = m[p], m[c]
        for r in range(c + 1, n):
            f = m[r][c] / m[c][c]
            for k in range(c, n + 1):
                m[r][k] -= f * m[c][k]
    x = [0.0] * n
    for r in range(n - 1, -1, -1):
        x[r] = (m[r][n] - sum(m[r][k] * x[k] for k in range(r + 1, n))) / m[r][r]
    return x


def horner(c, z):  # c lowest degree first
    acc = 0.0
    for a in reversed(c):
        acc = acc * z + a
    return acc


def fit(g, lo, hi, deg, weight, iters=30, nodes=400):
    """Coefficients (lowest first) of p minimising max |weight(z) (p(z) - g(z))| on [lo, hi]."""
    scale = max(abs(lo), abs(hi))
    zs = [lo + (hi - lo) * (1 - math.cos(math.pi * (i + 0.5) / nodes)) / 2 for i in range(nodes)]
    w = [1.0] * nodes
    for _ in range(iters):
        a = [[0.0] * (deg + 1) for _ in range(deg + 1)]
        b = [0.0] * (deg + 1)
        for z, wi in zip(zs, w):
            u = z / scale
            ww = wi * weight(z) ** 2
            pw = [u**k for k in range(deg + 1)]
            gz = g(z)
            for i in range(deg + 1):
                b[i] += ww * pw[i] * gz
                for j in range(deg + 1):
                    a[i][j] += ww * pw[i] * pw[j]
        c = solve(a, b)
        errs = [abs(weight(z) * (horner(c, z / scale) - g(z))) for z in zs]
        s = sum(wi * e for wi, e in zip(w, errs))
        w = [wi * e / s * nodes for wi, e in zip(w, errs)]
    return [ck / scale**k for k, ck in enumerate(c)]


def max_rel(f_poly, f_true, lo, hi, n=20000):
    m = 0.0
    for i in range(n + 1):
        z = lo + (hi - lo) * i / n
        t = f_true(z)
        if t != 0:
            m = max(m, abs(f_poly(z) / t - 1))
    return m


def emit(name, c, bound, what):
    body = ",\n".join(f"    {x!r}" for x in reversed(c))
    print(f"/// {what}; max relative error {bound:.2g}.")
    print(f"const {name}: [f64; {len(c)}] = [\n{body},\n];")


# sin and cos alone: x = k pi + r (or (k + 1/2) pi + r), |r| <= pi/2, one odd polynomial.
ZW = (math.pi / 2 * 1.001) ** 2
w = fit(lambda z: (math.sin(math.sqrt(z)) / math.sqrt(z) - 1) / z if z > 1e-6 else -1 / 6 + z / 120,
        0, ZW, 4, lambda z: z)
emit("SIN_WIDE_P", w, max_rel(lambda r: r + r * r * r * horner(w, r * r), math.sin, 1e-9, math.sqrt(ZW)),
     "`sin r = r + r·z·P(z)`, `|r| <= π/2`")

# tan: sin r = r + r z S(z), cos r = 1 + z C(z), z = r^2, |r| <= pi/4 (plus 0.1% margin).
ZS = (math.pi / 4 * 1.001) ** 2
s = fit(lambda z: (math.sin(math.sqrt(z)) / math.sqrt(z) - 1) / z if z > 1e-6 else -1 / 6 + z / 120,
        0, ZS, 3, lambda z: z)
emit("SIN_P", s, max_rel(lambda r: r + r * r * r * horner(s, r * r), math.sin, 1e-9, math.sqrt(ZS)),
     "`sin r = r + r·z·P(z)`, `|r| <= π/4`")
c = fit(lambda z: (math.cos(math.sqrt(z)) - 1) / z if z > 1e-6 else -0.5 + z / 24,
        0, ZS, 3, lambda z: z)
emit("COS_Q", c, max_rel(lambda r: 1 + r * r * horner(c, r * r), math.cos, 0, math.sqrt(ZS)),
     "`cos r = 1 + z·Q(z)`")

# e^r = 1 + r Q(r), |r| <= ln2/2: the constant term is exactly 1 so that e^0 = 1 and 2^k
# (exp2 of an integer, pow of a power of two) come out exact, ties included.
H = math.log(2) / 2 * 1.001
q = fit(lambda r: math.expm1(r) / r if abs(r) > 1e-7 else 1 + r / 2, -H, H, 5,
        lambda r: abs(r) / math.exp(r) + 1e-300)
emit("EXP_P", [1.0] + q,
     max_rel(lambda r: 1 + r * horner(q, r), math.exp, -H, H),
     "`e^r = 1 + r·Q(r)` as one Horner chain, `|r| <= ln2/2`")

# ln m = s (2 + z L(z)), s = (m-1)/(m+1), z = s^2, m in [sqrt(1/2), sqrt(2)).
ZL = (0.171573 * 1.0001) ** 2


def g_log(z):
    if z < 1e-8:
        return 2 / 3 + 2 * z / 5
    t = math.sqrt(z)
    return (2 * math.atanh(t) / t - 2) / z


for name, deg, what in (("LOG_L", 2, "log"), ("POW_L", 4, "pow")):
    l = fit(g_log, 0, ZL, deg, lambda z: z)
    emit(name, l, max_rel(lambda t: t * (2 + t * t * horner(l, t * t)),
                          lambda t: 2 * math.atanh(t), 1e-9, math.sqrt(ZL)),
         f"`ln m = s·(2 + z·L(z))` for {what}")

# atan t = t + t z A(z), |t| <= tan(pi/8).
ZT = math.tan(math.pi / 8) ** 2 * 1.0001
a = fit(lambda z: (math.atan(math.sqrt(z)) / math.sqrt(z) - 1) / z if z > 1e-6 else -1 / 3 + z / 5,
        0, ZT, 4, lambda z: z)
emit("ATAN_A", a, max_rel(lambda t: t + t * t * t * horner(a, t * t), math.atan, 1e-9, math.sqrt(ZT)),
     "`atan t = t + t·z·A(z)`, `|t| <= tan(π/8)`")
