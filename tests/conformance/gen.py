#!/usr/bin/env python3
"""Generator for the MetaSL conformance suite data files.

Every expected value is computed here, independently of the compiler, from the
formulas of the standard library (metasl-stdlib-1.2.2.txt) and of the project
dialect (metasl-dialect.md, sections 2, 3, 5, 6, 7, 10):

  * exactly rounded operations (+ - * / sqrt rsqrt, floor, ceil, fmod, ...) are
    evaluated in float64 (or exact rationals) and rounded to float32 after every
    operation, in the order the pinned formula is written;
  * transcendental functions are evaluated in float64 and rounded once to
    float32; those lines are compared with `~= ... ulp 2` (precise-mode bound);
  * results that depend on evaluation order / fusion use `ulp 2` or `abs E`.

Standard library only (math, struct, fractions, random).  Deterministic and
idempotent: running it twice produces identical files.

Usage:  python3 tests/conformance/gen.py
"""

import math
import os
import random
import re
import struct
from decimal import Decimal
from fractions import Fraction

ROOT = os.path.dirname(os.path.abspath(__file__))
AREAS = ["math", "geometric", "spectrum", "bsdf", "operators", "control"]
INF = math.inf
NAN = math.nan
INT_MIN = -(2 ** 31)
INT_MAX = 2 ** 31 - 1
FLT_MAX = struct.unpack("<f", struct.pack("<I", 0x7F7FFFFF))[0]
FLT_MIN_NORMAL = 2.0 ** -126

# --------------------------------------------------------------------------
# float32 emulation
# --------------------------------------------------------------------------


def f32_exact(q):
    """Correctly round a rational to float32 (round half to even)."""
    q = Fraction(q)
    if q == 0:
        return 0.0
    sign = -1.0 if q < 0 else 1.0
    a = abs(q)
    e = a.numerator.bit_length() - a.denominator.bit_length()
    if Fraction(2) ** e > a:
        e -= 1
    while Fraction(2) ** (e + 1) <= a:
        e += 1
    e = max(e, -126)
    quantum = Fraction(2) ** (e - 23)
    m = a / quantum
    n = m.numerator // m.denominator
    rem = m - n
    if rem > Fraction(1, 2) or (rem == Fraction(1, 2) and n % 2 == 1):
        n += 1
    r = n * quantum
    if r >= Fraction(2) ** 128:
        return sign * INF
    return sign * float(r)


def f32(x):
    """Round to float32; overflow maps to +-inf (struct.pack would raise)."""
    if isinstance(x, Fraction) or (isinstance(x, int) and not isinstance(x, bool)):
        return f32_exact(x)
    x = float(x)
    if x != x:
        return NAN
    try:
        return struct.unpack("<f", struct.pack("<f", x))[0]
    except OverflowError:
        return math.copysign(INF, x)


def bits(x):
    return struct.unpack("<I", struct.pack("<f", x))[0]


def same(a, b):
    """Bit equality, except all NaNs are equal."""
    if a != a or b != b:
        return a != a and b != b
    return bits(a) == bits(b)


def isspecial(x):
    return x != x or math.isinf(x)


def is_subnormal(x):
    return x != 0 and not isspecial(x) and abs(x) < FLT_MIN_NORMAL


def ulp_diff(a, b):
    def key(x):
        u = bits(x)
        return -(u & 0x7FFFFFFF) if u & 0x80000000 else u
    return abs(key(a) - key(b))


def fadd(a, b):
    return f32(a + b)


def fsub(a, b):
    return f32(a - b)


def fmul(a, b):
    return f32(a * b)


def fdiv(a, b):
    if b == 0:
        if a != a or a == 0:
            return NAN
        return math.copysign(INF, a) * math.copysign(1.0, b)
    return f32(a / b)


def fneg(a):
    return -a


def fsqrt(a):
    if a != a or a < 0:
        return NAN
    if a == 0 or math.isinf(a):
        return a
    return f32(math.sqrt(a))


def ffloor(a):
    if isspecial(a) or a == 0:
        return a
    return float(math.floor(a))


def fceil(a):
    if isspecial(a) or a == 0:
        return a
    r = float(math.ceil(a))
    if r == 0 and a < 0:
        return -0.0
    return r


def fmin(a, b):  # dialect 5: a < b ? a : b
    return a if a < b else b


def fmax(a, b):  # dialect 5: a > b ? a : b
    return a if a > b else b


def fclamp(x, lo, hi):
    return fmin(fmax(x, lo), hi)


def fsat(x):
    return fclamp(x, 0.0, 1.0)


def fstep(a, b):
    return 0.0 if b < a else 1.0


def fsmooth(a, b, x):
    t = fsat(fdiv(fsub(x, a), fsub(b, a)))
    return fmul(fmul(t, t), fsub(3.0, fmul(2.0, t)))


def flerp(a, b, x):
    return fadd(fmul(a, fsub(1.0, x)), fmul(b, x))


def ffrac(x):
    return fsub(x, ffloor(x))


def fround(x):
    return ffloor(fadd(x, 0.5))


def cfmod(a, b):
    if a != a or b != b or math.isinf(a) or b == 0:
        return NAN
    if math.isinf(b):
        return a
    return math.fmod(a, b)


def cmodf(x):
    """C modf: (fractional, integral), both with the sign of x."""
    if x != x:
        return (NAN, NAN)
    if math.isinf(x):
        return (math.copysign(0.0, x), x)
    fr, ip = math.modf(x)
    return (fr, ip)


def fabs(x):
    return abs(x) if x == x else NAN


def fsign(x):  # 1 if x > 0, -1 if x < 0, 0 otherwise (seed)
    return 1.0 if x > 0 else (-1.0 if x < 0 else 0.0)


def wrap32(x):
    return ((x + 2 ** 31) % 2 ** 32) - 2 ** 31


def idiv(a, b):  # dialect 10
    if b == 0:
        return 0
    if a == INT_MIN and b == -1:
        return INT_MIN
    q = abs(a) // abs(b)
    return wrap32(q if (a < 0) == (b < 0) else -q)


def irem(a, b):
    if b == 0:
        return 0
    if a == INT_MIN and b == -1:
        return 0
    return a - idiv(a, b) * b


def ipow(a, b):
    if b < 0:
        if a == 1:
            return 1
        if a == -1:
            return 1 if b % 2 == 0 else -1
        return 0
    return wrap32(pow(a, b, 2 ** 32))


def f2i(x):  # saturating truncation, NaN -> 0
    if x != x:
        return 0
    if x >= 2 ** 31:
        return INT_MAX
    if x <= -(2 ** 31):
        return INT_MIN
    return int(x)


def _c(fn):
    """Wrap a float64 libm function with C/IEEE special-case behaviour."""
    def g(*a):
        try:
            return fn(*a)
        except ValueError:
            return NAN
        except OverflowError:
            return INF
    return g


def r_sin(x):
    return NAN if isspecial(x) else math.sin(x)


def r_cos(x):
    return NAN if isspecial(x) else math.cos(x)


def r_tan(x):
    return NAN if isspecial(x) else math.tan(x)


def r_log(fn):
    def g(x):
        if x != x or x < 0:
            return NAN
        if x == 0:
            return -INF
        if math.isinf(x):
            return INF
        return fn(x)
    return g


def r_pow(a, b):
    try:
        return math.pow(a, b)
    except OverflowError:
        return INF
    except ValueError:
        if a == 0 and b < 0:
            return INF
        return NAN


def r_rsqrt(x):
    if x != x or x < 0:
        return NAN
    if x == 0:
        return math.copysign(INF, x)
    if math.isinf(x):
        return 0.0
    return 1.0 / math.sqrt(x)


def r_exp2(x):
    try:
        return math.pow(2.0, x)
    except OverflowError:
        return INF


REF = {
    "sin": r_sin, "cos": r_cos, "tan": r_tan,
    "asin": _c(math.asin), "acos": _c(math.acos), "atan": math.atan,
    "exp": _c(math.exp), "exp2": r_exp2,
    "log": r_log(math.log), "log2": r_log(math.log2), "log10": r_log(math.log10),
    "rsqrt": r_rsqrt,
    "degrees": lambda x: x * (180.0 / math.pi),
    "radians": lambda x: x * (math.pi / 180.0),
}

# --------------------------------------------------------------------------
# printing
# --------------------------------------------------------------------------


def shortest(x):
    for p in range(1, 10):
        s = "%.*g" % (p, x)
        # must read back both via float64 and by exact decimal -> float32 rounding
        if same(f32(float(s)), x) and same(f32_exact(Fraction(s)), x):
            break
    else:
        raise AssertionError("no round-trip repr for %r" % x)
    if "e" in s:
        mant, ex = s.split("e")
        if -4 <= int(ex) <= 16:
            s = format(Decimal(s), "f")
        else:
            s = mant + "e" + str(int(ex))
    return s


def fmt(x):
    """EXPECTED float: shortest round-tripping decimal, integral without .0."""
    x = f32(x) if not isinstance(x, float) else x
    assert same(f32(x), x), "expected value %r is not a float32" % x
    assert not is_subnormal(x), "subnormal expected value %r" % x
    if x != x:
        return "NaN"
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    if x == 0:
        return "-0" if math.copysign(1.0, x) < 0 else "0"
    s = shortest(x)
    # self-check: the printed decimal reads back to the same float32 bits
    assert same(f32(float(s)), x)
    return s


def lit(x):
    """A float32 literal usable inside EXPR."""
    assert same(f32(x), x), "input %r is not a float32" % x
    if x != x:
        return "(0.0/0.0)"
    if math.isinf(x):
        return "(1.0/0.0)" if x > 0 else "(-1.0/0.0)"
    if x == 0:
        return "-0.0" if math.copysign(1.0, x) < 0 else "0.0"
    s = shortest(x)
    if "." not in s and "e" not in s:
        s += ".0"
    return s


def ilit(n):
    assert INT_MIN <= n <= INT_MAX
    if n == INT_MIN:
        return "(-2147483647 - 1)"
    return str(n)


WIDTH = {"float": 1, "half": 1, "double": 1, "Spectrum": 1, "Color3": 3, "Color": 4,
         "int": 1, "bool": 1}
for _b in ("float", "int", "bool", "half", "double"):
    for _n in (2, 3, 4):
        WIDTH["%s%d" % (_b, _n)] = _n


def base(t):
    if t.startswith("int"):
        return "int"
    if t.startswith("bool"):
        return "bool"
    return "float"


def ecomp(t, v):
    b = base(t)
    if b == "int":
        assert isinstance(v, int) and INT_MIN <= v <= INT_MAX
        return str(v)
    if b == "bool":
        return "true" if v else "false"
    return fmt(v)


def lcomp(t, v):
    b = base(t)
    if b == "int":
        return ilit(v)
    if b == "bool":
        return "true" if v else "false"
    return lit(v)


def E(t, vals):
    """EXPECTED value of type t."""
    if not isinstance(vals, (list, tuple)):
        vals = [vals]
    assert len(vals) == WIDTH[t], (t, vals)
    if t in ("float", "int", "bool", "half", "double"):
        return ecomp(t, vals[0])
    return "%s(%s)" % (t, ", ".join(ecomp(t, v) for v in vals))


def L(t, vals):
    """A value of type t as an EXPR constructor."""
    if not isinstance(vals, (list, tuple)):
        vals = [vals]
    assert len(vals) == WIDTH[t], (t, vals)
    if t in ("float", "int", "bool"):
        return lcomp(t, vals[0])
    return "%s(%s)" % (t, ", ".join(lcomp(t, v) for v in vals))


def EM(t, rows):
    return "%s(%s)" % (t, ", ".join(fmt(float(v)) for r in rows for v in r))


def LM(t, rows):
    return "%s(%s)" % (t, ", ".join(lit(float(v)) for r in rows for v in r))


# --------------------------------------------------------------------------
# files
# --------------------------------------------------------------------------

FILES = []


class Conf:
    def __init__(self, area, name, *desc):
        assert area in AREAS
        self.area, self.name = area, name
        self.lines = ["// " + d for d in desc]
        self.nruns = 0
        FILES.append(self)

    def c(self, text):
        self.lines.append("// " + text)

    def decl(self, text):
        self.lines.extend(text.strip("\n").split("\n"))

    def _expr(self, expr):
        if re.search(r"==|!=|~=|<|>", expr) and not _wrapped(expr):
            expr = "(" + expr + ")"
        return expr

    def eq(self, expr, expected):
        self.lines.append("// run: %s == %s" % (self._expr(expr), expected))
        self.nruns += 1

    def ulp(self, expr, expected, n=2):
        self.lines.append("// run: %s ~= %s ulp %d" % (self._expr(expr), expected, n))
        self.nruns += 1

    def near(self, expr, expected, e):
        self.lines.append("// run: %s ~= %s abs %s" % (self._expr(expr), expected, e))
        self.nruns += 1

    def val(self, expr, t, vals, tol=None):
        """Emit with tolerance tol: None (exact), ('ulp', n) or ('abs', e)."""
        if not isinstance(vals, (list, tuple)):
            vals = [vals]
        if tol is not None and base(t) == "float":
            if all(isspecial(v) or v == 0 for v in vals):
                tol = None  # NaN / inf / zero results are exact
            else:
                assert not any(isspecial(v) for v in vals), (expr, vals)
        if tol is None or base(t) != "float":
            self.eq(expr, E(t, vals))
        elif tol[0] == "ulp":
            self.ulp(expr, E(t, vals), tol[1])
        else:
            self.near(expr, E(t, vals), tol[1])

    def path(self):
        return os.path.join(ROOT, self.area, self.name + ".msl")

    def text(self):
        return "\n".join(self.lines) + "\n"


def _wrapped(expr):
    if not (expr.startswith("(") and expr.endswith(")")):
        return False
    depth = 0
    for i, ch in enumerate(expr):
        depth += ch == "("
        depth -= ch == ")"
        if depth == 0 and i != len(expr) - 1:
            return False
    return True


RNG = random.Random(1)


def rnd(lo, hi):
    return f32(RNG.uniform(lo, hi))


S_FAMS = ["float", "float2", "float3", "float4", "Color3", "Color", "Spectrum"]
F_FAMS = ["float", "float2", "float3", "float4", "Color3", "Color"]
V_FAMS = ["float2", "float3", "float4", "Color3", "Color"]
I_FAMS = ["int", "int2", "int3", "int4"]
N_FAMS = I_FAMS + S_FAMS


def take(inputs, state, w):
    out = [inputs[(state[0] + k) % len(inputs)] for k in range(w)]
    state[0] += w
    return out


def unary_all(f, name, fn, fams, inputs, tol=None, per_scalar=True):
    """Every scalar input as a float call, then each family once (cycling)."""
    if per_scalar:
        for x in inputs:
            t = "int" if isinstance(x, int) else "float"
            f.val("%s(%s)" % (name, L(t, x)), t, fn(x), tol)
    st = [0]
    if tol is not None:  # vector lines with a tolerance use finite, non-zero results only
        inputs = [x for x in inputs if not isspecial(fn(x)) and fn(x) != 0]
    for t in fams:
        if t in ("float", "int") and per_scalar:
            continue
        xs = take(inputs, st, WIDTH[t])
        f.val("%s(%s)" % (name, L(t, xs)), t, [fn(x) for x in xs], tol)


# ==========================================================================
# math/
# ==========================================================================

def gen_math():
    n0 = -0.0
    # ---- abs ----
    f = Conf("math", "abs", "abs(N x): |x| per component (dialect 5: abs on ints wraps, abs(INT_MIN) == INT_MIN).",
             "Families: int, int2..4, float, float2..4, Color3, Color, Spectrum.")
    unary_all(f, "abs", fabs, S_FAMS, [2.5, -2.5, 0.0, n0, -INF, INF, NAN, -1e30, f32(3.4e38), -FLT_MIN_NORMAL])
    for x in [5, -5, 0, INT_MAX, -INT_MAX, INT_MIN]:
        f.val("abs(%s)" % ilit(x), "int", wrap32(abs(x)))
    f.val("abs(int2(-3, 4))", "int2", [3, 4])
    f.val("abs(int3(-1, -2147483647 - 1, 7))", "int3", [1, INT_MIN, 7])
    f.val("abs(int4(0, -9, 9, -2147483647))", "int4", [0, 9, 9, INT_MAX])

    # ---- min / max ----
    f = Conf("math", "minmax", "min(a,b) = a < b ? a : b; max(a,b) = a > b ? a : b (dialect 5, fixes NaN and -0 behaviour).",
             "Families: int, int2..4, float, float2..4, Color3, Color, Spectrum.")
    pairs = [(1.0, 2.0), (2.0, 1.0), (-1.5, -1.25), (NAN, 1.0), (1.0, NAN), (n0, 0.0), (0.0, n0),
             (-INF, 5.0), (INF, 5.0), (3.4e38, -3.4e38), (7.0, 7.0)]
    pairs = [(f32(a), f32(b)) for a, b in pairs]
    for a, b in pairs:
        f.val("min(%s, %s)" % (lit(a), lit(b)), "float", fmin(a, b))
        f.val("max(%s, %s)" % (lit(a), lit(b)), "float", fmax(a, b))
    flat_a = [p[0] for p in pairs]
    flat_b = [p[1] for p in pairs]
    st = [0]
    for t in S_FAMS[1:]:
        i0 = st[0]
        a = take(flat_a, [i0], WIDTH[t])
        b = take(flat_b, [i0], WIDTH[t])
        st[0] += WIDTH[t]
        f.val("min(%s, %s)" % (L(t, a), L(t, b)), t, [fmin(x, y) for x, y in zip(a, b)])
        f.val("max(%s, %s)" % (L(t, a), L(t, b)), t, [fmax(x, y) for x, y in zip(a, b)])
    ip = [(1, 2), (-3, -7), (INT_MIN, INT_MAX), (0, 0), (5, -5)]
    for a, b in ip:
        f.val("min(%s, %s)" % (ilit(a), ilit(b)), "int", min(a, b))
        f.val("max(%s, %s)" % (ilit(a), ilit(b)), "int", max(a, b))
    for t in I_FAMS[1:]:
        w = WIDTH[t]
        a = [p[0] for p in ip][:w]
        b = [p[1] for p in ip][:w]
        f.val("min(%s, %s)" % (L(t, a), L(t, b)), t, [min(x, y) for x, y in zip(a, b)])
        f.val("max(%s, %s)" % (L(t, a), L(t, b)), t, [max(x, y) for x, y in zip(a, b)])

    # ---- clamp / saturate ----
    f = Conf("math", "clamp_saturate", "clamp(x,lo,hi) = min(max(x,lo),hi); saturate(x) = clamp(x,0,1) (dialect 5).",
             "Overloads: clamp(N,float,float), clamp(N,float,N), clamp(N,N,float), clamp(N,N,N); saturate(S).")
    for x, lo, hi in [(0.5, 0.0, 1.0), (-2.0, 0.0, 1.0), (3.0, 0.0, 1.0), (NAN, 0.0, 1.0), (0.5, NAN, 1.0),
                      (0.5, 0.0, NAN), (2.0, 3.0, 1.0), (n0, 0.0, 1.0), (-INF, -1.0, 1.0), (INF, -1.0, 1.0)]:
        f.val("clamp(%s, %s, %s)" % (lit(x), lit(lo), lit(hi)), "float", fclamp(x, lo, hi))
    xs = [-1.0, 0.25, 2.0, 0.75]
    los = [0.0, 0.5, -1.0, 0.8]
    his = [0.5, 1.0, 1.5, 0.9]
    for t in S_FAMS[1:]:
        w = WIDTH[t]
        x, lo, hi = xs[:w], los[:w], his[:w]
        f.val("clamp(%s, 0.0, 1.0)" % L(t, x), t, [fclamp(a, 0.0, 1.0) for a in x])
        f.val("clamp(%s, 0.1, %s)" % (L(t, x), L(t, hi)), t, [fclamp(a, f32(0.1), c) for a, c in zip(x, hi)])
        f.val("clamp(%s, %s, 0.6)" % (L(t, x), L(t, lo)), t, [fclamp(a, b, f32(0.6)) for a, b in zip(x, lo)])
        f.val("clamp(%s, %s, %s)" % (L(t, x), L(t, lo), L(t, hi)), t, [fclamp(a, b, c) for a, b, c in zip(x, lo, hi)])
    f.c("int forms (N includes I); mixed forms with small int bounds are exact whatever the comparison type")
    f.val("clamp(7, 0, 5)", "int", 5)
    f.val("clamp(-7, 0, 5)", "int", 0)
    f.val("clamp(int2(-1, 9), int2(0, 0), int2(5, 5))", "int2", [0, 5])
    f.val("clamp(int3(-5, 3, 9), 0, 5)", "int3", [0, 3, 5])
    f.val("clamp(int4(-5, 3, 9, 1), int4(0, 4, 0, 0), int4(1, 5, 8, 2))", "int4", [0, 4, 8, 1])
    f.val("clamp(2147483647, -2147483647 - 1, 0)", "int", 0)
    for x in [0.5, -0.5, 1.5, NAN, n0, INF, -INF, 1.0, f32(0.99999994)]:
        f.val("saturate(%s)" % lit(x), "float", fsat(x))
    st = [0]
    sin_ = [-0.5, 0.25, 1.5, 0.75, 2.0, -3.0, 0.125]
    for t in S_FAMS[1:]:
        x = take(sin_, st, WIDTH[t])
        f.val("saturate(%s)" % L(t, x), t, [fsat(a) for a in x])

    # ---- step / smoothstep ----
    f = Conf("math", "step_smoothstep", "step(a,b) = b < a ? 0 : 1; smoothstep(a,b,x): t = saturate((x-a)/(b-a)); t*t*(3-2t)",
             "(dialect 5; smoothstep emulated in float32 as written: (t*t)*(3-2*t)). Overloads smoothstep(S,S,float), smoothstep(S,S,S).")
    for a, b in [(0.5, 0.25), (0.5, 0.5), (0.5, 0.75), (1.0, NAN), (NAN, 1.0), (0.0, n0), (INF, 1e30), (-INF, -1e30)]:
        a, b = f32(a), f32(b)
        f.val("step(%s, %s)" % (lit(a), lit(b)), "float", fstep(a, b))
    av = [0.5, 0.0, 1.0, -1.0]
    bv = [0.25, 0.0, 2.0, 1.0]
    for t in S_FAMS[1:]:
        w = WIDTH[t]
        f.val("step(%s, %s)" % (L(t, av[:w]), L(t, bv[:w])), t, [fstep(x, y) for x, y in zip(av[:w], bv[:w])])
    cases = [(0.0, 1.0, 0.5), (0.0, 1.0, 0.25), (0.0, 1.0, -1.0), (0.0, 1.0, 2.0), (2.0, 4.0, 3.5), (0.0, 1.0, NAN),
             (1.0, 0.0, 0.25), (0.0, 1.0, 0.1), (-1.0, 3.0, 0.3), (0.0, 0.0, 1.0), (0.0, 0.0, -1.0)]
    for _ in range(6):
        a = rnd(-2, 0)
        cases.append((a, rnd(0.1, 2), rnd(-1, 1)))
    for a, b, x in cases:
        a, b, x = f32(a), f32(b), f32(x)
        f.val("smoothstep(%s, %s, %s)" % (lit(a), lit(b), lit(x)), "float", fsmooth(a, b, x))
    xv = [0.25, 0.5, 0.75, 2.0]
    for t in S_FAMS[1:]:
        w = WIDTH[t]
        zs, os_ = [0.0] * w, [1.0] * w
        f.val("smoothstep(%s, %s, %s)" % (L(t, zs), L(t, os_), L(t, xv[:w])), t, [fsmooth(0.0, 1.0, x) for x in xv[:w]])
        f.val("smoothstep(%s, %s, 0.25)" % (L(t, av[:w]), L(t, [x + 2.0 for x in av[:w]])), t,
              [fsmooth(a, f32(a + 2.0), 0.25) for a in av[:w]])

    # ---- lerp ----
    f = Conf("math", "lerp", "lerp(a,b,x) = a*(1-x) + b*x exactly as written (dialect 5), emulated in float32 per operation.",
             "Overloads lerp(S,S,float), lerp(S,S,S).")
    cases = [(0.0, 10.0, 0.5), (1.0, 3.0, 0.25), (2.0, 2.0, 0.3), (0.0, 1.0, 2.0), (0.0, 1.0, -1.0), (5.0, -5.0, 1.0),
             (1.0, 2.0, NAN), (INF, 1.0, 0.5), (INF, 1.0, 1.0), (1e30, -1e30, 0.5), (3.4e38, 3.4e38, 0.5)]
    for _ in range(8):
        cases.append((rnd(-10, 10), rnd(-10, 10), rnd(0, 1)))
    for a, b, x in cases:
        a, b, x = f32(a), f32(b), f32(x)
        f.val("lerp(%s, %s, %s)" % (lit(a), lit(b), lit(x)), "float", flerp(a, b, x))
    A = [0.0, 1.0, -2.0, 0.5]
    B = [1.0, 3.0, 2.0, f32(0.7)]
    X = [0.5, 0.25, f32(0.1), 1.0]
    for t in S_FAMS[1:]:
        w = WIDTH[t]
        f.val("lerp(%s, %s, %s)" % (L(t, A[:w]), L(t, B[:w]), lit(f32(0.3))), t,
              [flerp(a, b, f32(0.3)) for a, b in zip(A[:w], B[:w])])
        f.val("lerp(%s, %s, %s)" % (L(t, A[:w]), L(t, B[:w]), L(t, X[:w])), t,
              [flerp(a, b, x) for a, b, x in zip(A[:w], B[:w], X[:w])])

    # ---- floor / ceil / round / frac ----
    f = Conf("math", "floor_ceil_round_frac", "floor, ceil exact; round(x) = floor(x + 0.5); frac(x) = x - floor(x) (dialect 5).")
    ins = [2.5, -2.5, 0.5, -0.5, 0.49999997, -0.2, 0.0, n0, 1e30, -1e30, INF, -INF, NAN, 8388607.5, -1e-8,
           3.0, -3.0, 16777215.0, 0.75, -0.75]
    ins = [f32(x) for x in ins]
    for name, fn in [("floor", ffloor), ("ceil", fceil), ("round", fround), ("frac", ffrac)]:
        f.c(name)
        unary_all(f, name, fn, S_FAMS, ins)

    # ---- fmod / modf ----
    f = Conf("math", "fmod_modf", "fmod(a,b): C fmod (exact, sign of a); modf(x, out i): C modf (both parts carry the sign of x).",
             "Overloads fmod(S,float), fmod(S,S); modf(S, out S) through helper functions.")
    fm = [(5.5, 2.0), (-5.5, 2.0), (5.5, -2.0), (n0, 1.0), (1.0, 0.0), (INF, 1.0), (1.0, INF), (NAN, 1.0), (1.0, NAN),
          (1e30, 3.0), (7.0, 7.0), (-4.0, 2.0), (0.1, 0.03), (3.4e38, 1.5)]
    for a, b in fm:
        a, b = f32(a), f32(b)
        f.val("fmod(%s, %s)" % (lit(a), lit(b)), "float", cfmod(a, b))
    A = [5.5, -7.25, 1e10, -0.5]
    Bv = [2.0, 3.0, 0.75, 0.125]
    for t in S_FAMS[1:]:
        w = WIDTH[t]
        a = [f32(x) for x in A[:w]]
        f.val("fmod(%s, 2.0)" % L(t, a), t, [cfmod(x, 2.0) for x in a])
        f.val("fmod(%s, %s)" % (L(t, a), L(t, Bv[:w])), t, [cfmod(x, y) for x, y in zip(a, Bv[:w])])
    for t in S_FAMS:
        f.decl("%s modf_frac_%s(%s x) { %s ip; return modf(x, ip); }" % (t, t, t, t))
        f.decl("%s modf_int_%s(%s x) { %s ip; %s fr = modf(x, ip); return ip; }" % (t, t, t, t, t))
    mins = [f32(x) for x in [2.5, -2.5, 3.0, -3.0, n0, 0.0, INF, -INF, NAN, 1e30, -0.75, 0.1]]
    for x in mins:
        fr, ip = cmodf(x)
        f.val("modf_frac_float(%s)" % lit(x), "float", fr)
        f.val("modf_int_float(%s)" % lit(x), "float", ip)
    st = [0]
    for t in S_FAMS[1:]:
        xs = take(mins, st, WIDTH[t])
        f.val("modf_frac_%s(%s)" % (t, L(t, xs)), t, [cmodf(x)[0] for x in xs])
        f.val("modf_int_%s(%s)" % (t, L(t, xs)), t, [cmodf(x)[1] for x in xs])

    # ---- sign ----
    f = Conf("math", "sign", "sign(N x): 1 if x > 0, -1 if x < 0, 0 otherwise (seed); returns the argument's type (dialect 5).",
             "sign(-0.0) is only checked to compare equal to 0 (the sign of that zero is not pinned).")
    for x in [2.5, -2.5, 0.0, INF, -INF, 1e-30, -3.4e38, NAN]:
        x = f32(x)
        f.val("sign(%s)" % lit(x), "float", fsign(x))
    f.eq("sign(-0.0) == 0.0", "true")
    st = [0]
    sg = [f32(x) for x in [3.0, -0.5, 0.0, 1e30, -INF, 7.0, -7.0]]
    for t in S_FAMS[1:]:
        xs = take(sg, st, WIDTH[t])
        f.val("sign(%s)" % L(t, xs), t, [fsign(x) for x in xs])
    for x in [5, -5, 0, INT_MIN, INT_MAX]:
        f.val("sign(%s)" % ilit(x), "int", (x > 0) - (x < 0))
    f.val("sign(int2(-3, 3))", "int2", [-1, 1])
    f.val("sign(int3(-3, 0, 7))", "int3", [-1, 0, 1])
    f.val("sign(int4(0, -1, 1, -2147483647 - 1))", "int4", [0, -1, 1, -1])
    f.eq("sign(2) + 0.5", "1.5")  # int result converts implicitly

    # ---- all / any ----
    f = Conf("math", "all_any", "all(A x)/any(A x): a non-bool component counts as true when non-zero (dialect 5); NaN is non-zero.",
             "Families: bool, bool2..4, int, int2..4, float, float2..4, Color3, Color, Spectrum.")
    cases = [
        ("true", True, True), ("false", False, False),
        ("bool2(true, false)", False, True), ("bool2(true, true)", True, True),
        ("bool3(false, false, false)", False, False), ("bool3(true, true, true)", True, True),
        ("bool4(false, false, true, false)", False, True), ("bool4(true, true, true, true)", True, True),
        ("0", False, False), ("-3", True, True), ("int2(0, 1)", False, True), ("int3(1, 2, 3)", True, True),
        ("int4(0, 0, 0, 0)", False, False), ("int4(-1, 1, -2147483647 - 1, 5)", True, True),
        ("0.0", False, False), ("-0.0", False, False), ("0.5", True, True), ("(0.0/0.0)", True, True),
        ("float2(0.0, -0.0)", False, False), ("float2(1.0, 0.0)", False, True), ("float3(1.0, 2.0, 1e-30)", True, True),
        ("float4(0.0, 0.0, 0.0, 0.25)", False, True), ("float4(1.0, 1.0, 1.0, 1.0)", True, True),
        ("Color3(0.0, 0.0, 0.0)", False, False), ("Color3(1.0, 0.0, 1.0)", False, True),
        ("Color(1.0, 1.0, 1.0, 0.0)", False, True), ("Color(0.5)", True, True),
        ("Spectrum(0.0)", False, False), ("Spectrum(0.5)", True, True), ("float3((1.0/0.0), 1.0, -1.0)", True, True),
    ]
    for x, al, an in cases:
        f.val("all(%s)" % x, "bool", al)
        f.val("any(%s)" % x, "bool", an)

    # ---- isnan / isfinite ----
    f = Conf("math", "isnan_isfinite", "isnan(F x), isfinite(F x) component-wise (bool result per component); aliases is_nan, is_finite.",
             "Families: float, float2..4, Color3, Color.")
    vals = [0.0, NAN, INF, -INF, 1e30, -3.4e38, n0, 1.5, NAN, -1.0]
    vals = [f32(v) for v in vals]
    isn = lambda v: v != v
    isf = lambda v: not isspecial(v)
    for name, fn in [("isnan", isn), ("is_nan", isn), ("isfinite", isf), ("is_finite", isf)]:
        for v in vals[:5]:
            f.val("%s(%s)" % (name, lit(v)), "bool", fn(v))
        st = [1]
        for t in F_FAMS[1:]:
            xs = take(vals, st, WIDTH[t])
            rt = "bool%d" % WIDTH[t]
            f.val("%s(%s)" % (name, L(t, xs)), rt, [fn(x) for x in xs])
    f.eq("isnan(sqrt(-1.0))", "true")
    f.eq("isfinite(3.4e38 * 10.0)", "false")

    # ---- sqrt / rsqrt ----
    f = Conf("math", "sqrt_rsqrt", "sqrt exactly rounded (IEEE); rsqrt(x) = 1/sqrt(x) correctly rounded in both engines (float64 quotient rounded once: exact for every float32).")
    sq = [f32(x) for x in [4.0, 2.0, 0.0, n0, -1.0, INF, -INF, NAN, 1e30, 3.4e38, 1e-30, 0.5, 10.0, 0.01, 123456.0]]
    unary_all(f, "sqrt", fsqrt, S_FAMS, sq)
    rs = [f32(x) for x in [4.0, 2.0, 0.0, n0, -1.0, INF, NAN, 1e30, 1e-30, 0.5, 10.0, 0.01, 0.25, 3.0]]
    for x in rs:
        f.val("rsqrt(%s)" % lit(x), "float", f32(r_rsqrt(x)))
    st = [0]
    rsv = [f32(x) for x in [4.0, 2.0, 0.5, 10.0, 0.01, 0.25, 3.0, 100.0]]
    for t in S_FAMS[1:]:
        xs = take(rsv, st, WIDTH[t])
        f.val("rsqrt(%s)" % L(t, xs), t, [f32(r_rsqrt(x)) for x in xs])

    # ---- trig ----
    gen_transcendental()

    # ---- pow ----
    f = Conf("math", "pow", "pow(N a, float b), pow(N a, N b). Floats: C powf, checked within 2 ulp (dialect 5).",
             "Ints with int exponent: exact wrapping power; negative exponent gives 0, except base 1 -> 1 and base -1 -> +-1.",
             "Negative float bases are only tested with non-integral exponents (NaN under both C powf and the dialect's rule).")
    fp = [(2.0, 10.0), (2.0, 0.5), (4.0, 0.5), (10.0, -2.0), (0.5, 3.0), (3.0, 2.5), (1.5, 20.0), (0.0, 2.0),
          (0.0, 0.0), (0.0, -1.0), (2.0, 0.0), (1.0, 1e30), (-2.0, 0.5), (-8.0, 0.3333333), (INF, -1.0), (INF, 2.0),
          (2.0, 128.0), (2.0, -INF), (0.5, INF), (NAN, 1.0), (1.0, NAN), (NAN, 0.0), (7.0, 1.0), (100.0, 0.25)]
    for a, b in fp:
        a, b = f32(a), f32(b)
        f.val("pow(%s, %s)" % (lit(a), lit(b)), "float", f32(r_pow(a, b)), ("ulp", 2))
    A = [2.0, 3.0, 0.5, 1.5]
    Bv = [3.0, 0.5, 2.0, f32(1.7)]
    for t in S_FAMS[1:]:
        w = WIDTH[t]
        f.val("pow(%s, 2.0)" % L(t, A[:w]), t, [f32(r_pow(a, 2.0)) for a in A[:w]], ("ulp", 2))
        f.val("pow(%s, %s)" % (L(t, A[:w]), L(t, Bv[:w])), t, [f32(r_pow(a, b)) for a, b in zip(A[:w], Bv[:w])], ("ulp", 2))
    ipc = [(2, 10), (3, 4), (-3, 3), (2, 31), (2, 32), (3, 40), (-2, 31), (7, 0), (0, 0), (0, 5), (2, -1), (1, -5),
           (-1, -3), (-1, -4), (0, -1), (5, -2), (-1, 7), (10, 9), (10, 10), (-2147483647 - 1, 2), (46341, 2)]
    for a, b in ipc:
        f.val("pow(%s, %s)" % (ilit(a), ilit(b)), "int", ipow(a, b))
    f.val("pow(int2(2, -3), int2(3, 3))", "int2", [8, -27])
    f.val("pow(int3(2, 1, -1), int3(-1, -1, -1))", "int3", [0, 1, -1])
    f.val("pow(int4(2, 3, 4, 65536), int4(16, 5, 2, 2))", "int4", [65536, 243, 16, 0])
    f.c("mixed pow(int3, float) with small positive bases: exact whatever the intermediate type")
    f.val("pow(int3(2, 3, 4), 2.0)", "int3", [4, 9, 16])

    # ---- degrees / radians ----
    f = Conf("math", "degrees_radians", "degrees(x) = x*180/pi, radians(x) = x*pi/180 (float64 reference, rounded once; ulp 2).")
    dr = [f32(x) for x in [1.0, math.pi, -0.5, 2.0, 0.0, n0, 10.0, INF, NAN, 1e-3]]
    unary_all(f, "degrees", lambda x: f32(REF["degrees"](x)), S_FAMS, dr, ("ulp", 2))
    rr = [f32(x) for x in [180.0, 90.0, -45.0, 360.0, 0.0, n0, 1.0, -INF, NAN, 1e30]]
    unary_all(f, "radians", lambda x: f32(REF["radians"](x)), S_FAMS, rr, ("ulp", 2))

    # ---- transpose ----
    f = Conf("math", "transpose", "transpose(M): (M^T)[i][j] = M[j][i]; all shapes RxC, R,C in {2,3,4}, float, half and double.",
             "Constructors and expected values are row-major (dialect 3).")
    for et in ["float", "half", "double"]:
        for r in (2, 3, 4):
            for c in (2, 3, 4):
                if et != "float" and (r, c) not in [(2, 2), (2, 3), (3, 4), (4, 4), (4, 2)]:
                    continue
                rows = [[float(1 + i * c + j) * (-1 if (i + j) % 3 == 2 else 1) for j in range(c)] for i in range(r)]
                tr = [[rows[i][j] for i in range(r)] for j in range(c)]
                f.eq("transpose(%s)" % LM("%s%dx%d" % (et, r, c), rows), EM("%s%dx%d" % (et, c, r), tr))
    f.eq("transpose(transpose(float2x3(1.0, 2.0, 3.0, 4.0, 5.0, 6.0)))", "float2x3(1, 2, 3, 4, 5, 6)")
    f.eq("transpose(float2x2(0.5, -0.0, (1.0/0.0), 2.5))", "float2x2(0.5, inf, -0, 2.5)")


def gen_transcendental():
    n0 = -0.0
    TOL = ("ulp", 2)

    def emit(f, name, xs, fams=S_FAMS, vec_inputs=None):
        fn = REF[name]
        for x in xs:
            x = f32(x)
            y = f32(fn(x))
            if name in ("sin", "tan") and abs(x) > 0.5 and abs(y) < 1e-3 and not isspecial(y):
                f.val("%s(%s)" % (name, lit(x)), "float", y, ("abs", "1e-6"))
            elif name == "cos" and abs(y) < 1e-3 and not isspecial(y):
                f.val("%s(%s)" % (name, lit(x)), "float", y, ("abs", "1e-6"))
            else:
                f.val("%s(%s)" % (name, lit(x)), "float", y, TOL)
        st = [0]
        vi = [f32(v) for v in vec_inputs]
        for t in fams[1:]:
            v = take(vi, st, WIDTH[t])
            f.val("%s(%s)" % (name, L(t, v)), t, [f32(fn(a)) for a in v], TOL)

    f = Conf("math", "trig", "sin, cos, tan (radians): float64 reference rounded to float32, within 2 ulp (dialect 5 precise mode);",
             "abs 1e-6 near zeros of the function; sincos(x, out s, out c) through helpers.")
    pi32 = f32(math.pi)
    base_in = [0.0, n0, 0.5, -0.5, 1.0, 2.0, -3.0, pi32, f32(math.pi / 2), f32(math.pi / 4), 10.0, 100.0, -100.0, 1e-3,
               1e-20, INF, -INF, NAN]
    vec_in = [0.5, 1.0, -1.25, 2.0, 0.3, -0.7, 1.1, 2.5]
    for _ in range(6):
        base_in.append(rnd(-6.3, 6.3))
    emit(f, "sin", base_in, vec_inputs=vec_in)
    emit(f, "cos", base_in, vec_inputs=vec_in)
    emit(f, "tan", [x for x in base_in if x != f32(math.pi / 2)], vec_inputs=vec_in)
    f.eq("abs(sin(1e30)) <= 1.0", "true")
    f.eq("abs(cos(-3.4e38)) <= 1.0", "true")
    for t in S_FAMS:
        f.decl("%s sincos_s_%s(%s x) { %s s; %s c; sincos(x, s, c); return s; }" % (t, t, t, t, t))
        f.decl("%s sincos_c_%s(%s x) { %s s; %s c; sincos(x, s, c); return c; }" % (t, t, t, t, t))
    for x in [0.0, n0, 0.5, -2.0, 1.25, NAN, INF]:
        x = f32(x)
        f.val("sincos_s_float(%s)" % lit(x), "float", f32(r_sin(x)), TOL)
        f.val("sincos_c_float(%s)" % lit(x), "float", f32(r_cos(x)), TOL)
    st = [0]
    for t in S_FAMS[1:]:
        v = take([f32(a) for a in vec_in], st, WIDTH[t])
        f.val("sincos_s_%s(%s)" % (t, L(t, v)), t, [f32(r_sin(a)) for a in v], TOL)
        f.val("sincos_c_%s(%s)" % (t, L(t, v)), t, [f32(r_cos(a)) for a in v], TOL)

    f = Conf("math", "inverse_trig", "asin, acos, atan, atan2(y, x) (quadrant from the signs, C atan2 special cases):",
             "float64 reference rounded to float32, within 2 ulp.")
    inv_in = [0.0, n0, 0.5, -0.5, 1.0, -1.0, 0.99, 1e-3, 1.5, -2.0, INF, NAN]
    emit(f, "asin", inv_in, vec_inputs=[0.5, -0.25, 0.75, 0.1, -0.9, 0.3, 0.6, -0.6])
    emit(f, "acos", inv_in, vec_inputs=[0.5, -0.25, 0.75, 0.1, -0.9, 0.3, 0.6, -0.6])
    emit(f, "atan", [0.0, n0, 1.0, -1.0, 0.5, 10.0, -1e30, 1e-3, INF, -INF, NAN],
         vec_inputs=[0.5, -2.0, 3.0, 0.1, 10.0, -0.3, 1.0, 7.0])
    a2 = [(1.0, 1.0), (1.0, -1.0), (-1.0, -1.0), (-1.0, 1.0), (0.0, 0.0), (n0, 0.0), (0.0, n0), (n0, n0), (0.0, -1.0),
          (n0, -1.0), (1.0, 0.0), (-1.0, 0.0), (INF, 1.0), (1.0, INF), (1.0, -INF), (INF, INF), (-INF, -INF), (NAN, 1.0),
          (1.0, NAN), (3.0, 4.0), (1e-30, 1e30)]
    for y, x in a2:
        y, x = f32(y), f32(x)
        f.val("atan2(%s, %s)" % (lit(y), lit(x)), "float", f32(math.atan2(y, x)) if not (x != x or y != y) else NAN, TOL)
    Y = [1.0, -2.0, 0.5, -0.25]
    X = [2.0, 1.0, -3.0, -1.0]
    for t in S_FAMS[1:]:
        w = WIDTH[t]
        f.val("atan2(%s, %s)" % (L(t, Y[:w]), L(t, X[:w])), t, [f32(math.atan2(a, b)) for a, b in zip(Y[:w], X[:w])], TOL)

    f = Conf("math", "exp_log", "exp, exp2, log, log2, log10: float64 reference rounded to float32, within 2 ulp (dialect 5);",
             "overflow gives inf, underflow 0, log(0) = -inf, log(negative) = NaN.")
    emit(f, "exp", [0.0, n0, 1.0, -1.0, 0.5, 10.0, -10.0, 88.0, 89.0, -110.0, 1000.0, INF, -INF, NAN, 1e-7],
         vec_inputs=[0.5, 1.0, -1.0, 2.0, 3.0, -0.25, 0.1, 4.0])
    emit(f, "exp2", [0.0, n0, 1.0, 3.0, -1.0, 0.5, 10.0, 127.0, 127.5, 128.0, -126.0, -200.0, INF, -INF, NAN, 0.1],
         vec_inputs=[0.5, 1.0, -1.0, 2.0, 3.0, -0.25, 0.1, 4.0])
    li = [1.0, 2.0, 0.5, 10.0, 100.0, 1e30, 1e-30, 3.4e38, 0.0, n0, -1.0, INF, -INF, NAN, 8.0, 1000.0, f32(math.e)]
    lv = [2.0, 0.5, 10.0, 3.0, 7.0, 0.1, 1000.0, 1e10]
    emit(f, "log", li, vec_inputs=lv)
    emit(f, "log2", li, vec_inputs=lv)
    emit(f, "log10", li, vec_inputs=lv)


# ==========================================================================
# geometric/
# ==========================================================================

def dot32(a, b):
    """dialect: ((a0*b0 + a1*b1) + a2*b2) + a3*b3, rounding after each op."""
    s = fmul(a[0], b[0])
    for x, y in zip(a[1:], b[1:]):
        s = fadd(s, fmul(x, y))
    return s


def dot_exact(a, b):
    return sum((Fraction(x) * Fraction(y) for x, y in zip(a, b)), Fraction(0))


def order_free(a, b):
    """True when the float32 dot is exact, so any order / fusion gives the same bits."""
    if any(isspecial(x) for x in list(a) + list(b)):
        return False
    return Fraction(dot32(a, b)) == dot_exact(a, b) and all(
        Fraction(fmul(x, y)) == Fraction(x) * Fraction(y) for x, y in zip(a, b))


def vsub(a, b):
    return [fsub(x, y) for x, y in zip(a, b)]


def vscale(s, a):
    return [fmul(s, x) for x in a]


def vadd(a, b):
    return [fadd(x, y) for x, y in zip(a, b)]


def unit3():
    while True:
        v = [RNG.uniform(-1, 1) for _ in range(3)]
        n = math.sqrt(sum(x * x for x in v))
        if 0.2 < n <= 1:
            return [f32(x / n) for x in v]


def gen_geometric():
    n0 = -0.0
    # ---- dot ----
    f = Conf("geometric", "dot", "dot(F a, F b) float: ((a0*b0 + a1*b1) + a2*b2) + a3*b3; dot(I a, I b) int, wrapping (dialect 5).",
             "Exact (order-independent) inputs use ==, others ulp 2.")
    cases = {
        "float": [([2.0], [3.0]), ([n0], [1.0]), ([INF], [0.0]), ([1e30], [1e30])],
        "float2": [([1.0, 2.0], [3.0, 4.0]), ([0.5, -0.25], [8.0, 4.0]), ([1e30, 1e30], [1e30, -1e30])],
        "float3": [([1.0, 2.0, 3.0], [4.0, -5.0, 6.0]), ([0.5, 0.5, 0.5], [2.0, 2.0, 2.0]), ([n0, n0, n0], [1.0, 1.0, 1.0]),
                   ([NAN, 1.0, 1.0], [1.0, 1.0, 1.0]), ([INF, 1.0, 0.0], [1.0, 1.0, 1.0])],
        "float4": [([1.0, 2.0, 3.0, 4.0], [1.0, 1.0, 1.0, 1.0]), ([16777216.0, 1.0, -16777216.0, 0.0], [1.0, 1.0, 1.0, 1.0])],
        "Color3": [([0.5, 0.25, 1.0], [2.0, 4.0, -1.0])],
        "Color": [([1.0, 2.0, 3.0, 4.0], [0.5, 0.5, 0.5, 0.5])],
    }
    for t, cs in cases.items():
        for a, b in cs:
            a = [f32(x) for x in a]
            b = [f32(x) for x in b]
            f.val("dot(%s, %s)" % (L(t, a), L(t, b)), "float", dot32(a, b))
    f.c("16777216 + 1 - 16777216: left-to-right float32 evaluation gives 0 (pinned order)")
    for t in ["float2", "float3", "float4", "Color3", "Color"]:
        for _ in range(3):
            a = [rnd(0.1, 2) for _ in range(WIDTH[t])]
            b = [rnd(0.1, 2) for _ in range(WIDTH[t])]
            f.val("dot(%s, %s)" % (L(t, a), L(t, b)), "float", dot32(a, b), ("ulp", 2))
    for a, b, r in [([3], [4], 12), ([1, 2], [3, 4], 11), ([1, -2, 3], [4, 5, 6], 12), ([1, 2, 3, 4], [5, 6, 7, 8], 70),
                    ([65536, 65536], [32768, 32768], 0), ([INT_MAX, 1], [1, 1], INT_MIN), ([46341, 0, 0], [46341, 0, 0], None)]:
        t = "int" if len(a) == 1 else "int%d" % len(a)
        exp = wrap32(sum(x * y for x, y in zip(a, b)))
        if r is not None:
            assert exp == r
        f.val("dot(%s, %s)" % (L(t, a), L(t, b)), "int", exp)

    # ---- length / distance ----
    f = Conf("geometric", "length_distance", "length(x) = sqrt(dot(x,x)); distance(a,b) = length(a-b) (dialect 5).",
             "Exact cases (perfect squares, overflow/underflow of dot) use ==, the rest ulp 2.")
    exact = [("float", [-3.0]), ("float", [n0]), ("float", [INF]), ("float", [NAN]), ("float2", [3.0, 4.0]),
             ("float2", [1e30, 0.0]), ("float2", [1e-30, 0.0]), ("float3", [2.0, 3.0, 6.0]), ("float3", [0.0, 0.0, 0.0]),
             ("float4", [1.0, 1.0, 1.0, 1.0]), ("float4", [2.0, -4.0, 5.0, 6.0]), ("Color3", [1.0, 2.0, 2.0]),
             ("Color", [0.5, 0.5, 0.5, 0.5]), ("float3", [-INF, 0.0, 0.0])]
    for t, v in exact:
        v = [f32(x) for x in v]
        f.val("length(%s)" % L(t, v), "float", fsqrt(dot32(v, v)))
    for t in F_FAMS:
        for _ in range(2):
            v = [rnd(-3, 3) for _ in range(WIDTH[t])]
            f.val("length(%s)" % L(t, v), "float", fsqrt(dot32(v, v)), ("ulp", 2))
    dex = [("float", [1.0], [4.0]), ("float", [-2.5], [2.5]), ("float2", [1.0, 1.0], [4.0, 5.0]),
           ("float3", [1.0, 2.0, 3.0], [3.0, 5.0, 9.0]), ("float4", [1.0, 1.0, 1.0, 1.0], [2.0, 2.0, 2.0, 2.0]),
           ("Color3", [0.0, 0.0, 0.0], [3.0, 0.0, 4.0]), ("Color", [1.0, 0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 1.0]),
           ("float3", [3.4e38, 0.0, 0.0], [-3.4e38, 0.0, 0.0]), ("float2", [5.0, 5.0], [5.0, 5.0])]
    for t, a, b in dex:
        a = [f32(x) for x in a]
        b = [f32(x) for x in b]
        d = vsub(a, b)
        f.val("distance(%s, %s)" % (L(t, a), L(t, b)), "float", fsqrt(dot32(d, d)))
    for t in F_FAMS:
        a = [rnd(-3, 3) for _ in range(WIDTH[t])]
        b = [rnd(-3, 3) for _ in range(WIDTH[t])]
        d = vsub(a, b)
        f.val("distance(%s, %s)" % (L(t, a), L(t, b)), "float", fsqrt(dot32(d, d)), ("ulp", 2))

    # ---- normalize ----
    f = Conf("geometric", "normalize", "normalize(V v) = v / length(v); zero-length v is returned unchanged (dialect 5). ulp 2.")
    nz = [("float2", [3.0, 4.0]), ("float3", [3.0, 0.0, 4.0]), ("float3", [0.0, -2.0, 0.0]), ("float4", [1.0, 1.0, 1.0, 1.0]),
          ("Color3", [0.0, 0.0, 5.0]), ("Color", [2.0, 0.0, 0.0, 0.0]), ("float4", [0.5, -0.5, 0.5, -0.5])]
    for t, v in nz:
        ln = fsqrt(dot32(v, v))
        f.val("normalize(%s)" % L(t, v), t, [fdiv(x, ln) for x in v], ("ulp", 2))
    for t in V_FAMS:
        for _ in range(2):
            v = [rnd(-3, 3) for _ in range(WIDTH[t])]
            ln = fsqrt(dot32(v, v))
            f.val("normalize(%s)" % L(t, v), t, [fdiv(x, ln) for x in v], ("ulp", 2))
    for t in V_FAMS:
        f.val("normalize(%s)" % L(t, [0.0] * WIDTH[t]), t, [0.0] * WIDTH[t])
    f.val("normalize(float3(-0.0, 0.0, -0.0))", "float3", [n0, 0.0, n0])
    f.val("normalize(float2(1e-30, 0.0))", "float2", [f32(1e-30), 0.0])  # dot underflows to 0 -> unchanged
    f.val("normalize(float3((0.0/0.0), 1.0, 0.0))", "float3", [NAN, NAN, NAN])

    # ---- cross ----
    f = Conf("geometric", "cross", "cross(a,b) = (a.y*b.z - a.z*b.y, a.z*b.x - a.x*b.z, a.x*b.y - a.y*b.x); float3 only.")
    def cross(a, b):
        return [fsub(fmul(a[1], b[2]), fmul(a[2], b[1])), fsub(fmul(a[2], b[0]), fmul(a[0], b[2])),
                fsub(fmul(a[0], b[1]), fmul(a[1], b[0]))]
    for a, b in [([1.0, 0.0, 0.0], [0.0, 1.0, 0.0]), ([0.0, 1.0, 0.0], [1.0, 0.0, 0.0]), ([0.0, 0.0, 1.0], [1.0, 0.0, 0.0]),
                 ([1.0, 2.0, 3.0], [4.0, 5.0, 6.0]), ([2.0, 2.0, 2.0], [2.0, 2.0, 2.0]), ([0.5, -1.5, 2.0], [-4.0, 0.25, 8.0])]:
        f.val("cross(%s, %s)" % (L("float3", a), L("float3", b)), "float3", cross(a, b))
    for _ in range(4):
        a, b = unit3(), unit3()
        f.val("cross(%s, %s)" % (L("float3", a), L("float3", b)), "float3", cross(a, b), ("abs", "1e-6"))

    # ---- faceforward ----
    f = Conf("geometric", "faceforward", "faceforward(n,i,ng) = dot(i,ng) < 0 ? n : -n (dialect 5). Families: float2..4, Color3, Color.")
    for t in V_FAMS:
        w = WIDTH[t]
        n = [0.0] * (w - 1) + [1.0]
        n2 = [0.5] + [0.0] * (w - 2) + [-2.0]
        for i, ng in [([0.0] * (w - 1) + [-1.0], [0.0] * (w - 1) + [1.0]), ([0.0] * (w - 1) + [1.0], [0.0] * (w - 1) + [1.0]),
                      ([1.0] + [0.0] * (w - 1), [0.0] * (w - 1) + [1.0])]:
            for nn in (n, n2):
                r = nn if dot32(i, ng) < 0 else [-x for x in nn]
                f.val("faceforward(%s, %s, %s)" % (L(t, nn), L(t, i), L(t, ng)), t, r)

    # ---- reflect / refract ----
    f = Conf("geometric", "reflect_refract", "reflect(i,n) = i - 2*dot(n,i)*n; refract(i,n,eta): c = dot(n,i);",
             "k = 1 - eta*eta*(1 - c*c); k < 0 gives float3(0); else eta*i - (eta*c + sqrt(k))*n (dialect 5).",
             "Exact inputs use ==, random unit vectors abs 1e-5.")
    def reflect(i, n):
        s = fmul(2.0, dot32(n, i))
        return [fsub(a, fmul(s, b)) for a, b in zip(i, n)]
    def refract(i, n, eta):
        c = dot32(n, i)
        k = fsub(1.0, fmul(fmul(eta, eta), fsub(1.0, fmul(c, c))))
        if k < 0:
            return [0.0, 0.0, 0.0]
        s = fadd(fmul(eta, c), fsqrt(k))
        return [fsub(fmul(eta, a), fmul(s, b)) for a, b in zip(i, n)]
    for i, n in [([1.0, -1.0, 0.0], [0.0, 1.0, 0.0]), ([0.0, 0.0, -1.0], [0.0, 0.0, 1.0]), ([1.0, 2.0, 3.0], [0.0, 0.0, 1.0]),
                 ([0.5, -0.5, 0.0], [0.0, 1.0, 0.0]), ([1.0, 0.0, 0.0], [0.0, 1.0, 0.0])]:
        f.val("reflect(%s, %s)" % (L("float3", i), L("float3", n)), "float3", reflect(i, n))
    for _ in range(4):
        i, n = unit3(), unit3()
        f.val("reflect(%s, %s)" % (L("float3", i), L("float3", n)), "float3", reflect(i, n), ("abs", "1e-5"))
    for i, n, eta in [([0.0, 0.0, -1.0], [0.0, 0.0, 1.0], 1.0), ([0.0, 0.0, -1.0], [0.0, 0.0, 1.0], 0.5),
                      ([0.0, 0.0, -1.0], [0.0, 0.0, 1.0], 1.5), ([f32(0.8), 0.0, f32(-0.6)], [0.0, 0.0, 1.0], 1.5),
                      ([1.0, 0.0, 0.0], [0.0, 0.0, 1.0], 1.5), ([1.0, 0.0, 0.0], [0.0, 0.0, 1.0], 1.0)]:
        f.val("refract(%s, %s, %s)" % (L("float3", i), L("float3", n), lit(eta)), "float3", refract(i, n, eta))
    for eta in [f32(1 / 1.5), 1.5, f32(1.33), 1.0]:
        for _ in range(2):
            n = [0.0, 0.0, 1.0]
            i = unit3()
            if i[2] > 0:
                i[2] = -i[2]
            r = refract(i, n, eta)
            tol = ("abs", "1e-5")
            c = dot32(n, i)
            k = 1 - eta * eta * (1 - c * c)
            if abs(k) < 1e-3:
                continue  # too close to the total-internal-reflection edge to be order independent
            f.val("refract(%s, %s, %s)" % (L("float3", i), L("float3", n), lit(eta)), "float3", r, tol)

    # ---- rotate_basis ----
    f = Conf("geometric", "rotate_basis", "rotate_basis(inout u, inout v, a): u' = cos(a)*u + sin(a)*v, v' = cos(a)*v - sin(a)*u",
             "(dialect 5), through helpers with inout locals. angle 0 is exact; others abs 1e-6.")
    f.decl("float3 rb_u(float3 u, float3 v, float a) { float3 uu = u; float3 vv = v; rotate_basis(uu, vv, a); return uu; }\n"
           "float3 rb_v(float3 u, float3 v, float a) { float3 uu = u; float3 vv = v; rotate_basis(uu, vv, a); return vv; }")
    for u, v, a in [([1.0, 0.0, 0.0], [0.0, 1.0, 0.0], 0.0), ([0.0, 0.0, 1.0], [1.0, 0.0, 0.0], 0.0),
                    ([1.0, 0.0, 0.0], [0.0, 1.0, 0.0], f32(math.pi / 2)), ([1.0, 0.0, 0.0], [0.0, 1.0, 0.0], f32(math.pi)),
                    ([1.0, 0.0, 0.0], [0.0, 1.0, 0.0], 0.5), ([0.0, 1.0, 0.0], [0.0, 0.0, 1.0], -1.0),
                    ([1.0, 0.0, 0.0], [0.0, 1.0, 0.0], f32(2 * math.pi))]:
        ca, sa = math.cos(a), math.sin(a)
        uu = [f32(ca * x + sa * y) for x, y in zip(u, v)]
        vv = [f32(ca * y - sa * x) for x, y in zip(u, v)]
        tol = None if a == 0 else ("abs", "1e-6")
        args = "%s, %s, %s" % (L("float3", u), L("float3", v), lit(a))
        f.val("rb_u(%s)" % args, "float3", uu, tol)
        f.val("rb_v(%s)" % args, "float3", vv, tol)

    # ---- transform_to_local / transform_from_local ----
    f = Conf("geometric", "transform_local", "transform_to_local(d,u,v,n) = float3(dot(d,u), dot(d,v), dot(d,n));",
             "transform_from_local(d,u,v,n) = d.x*u + d.y*v + d.z*n (dialect 5).")
    bases = [([1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]), ([0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]),
             ([0.0, 0.0, -1.0], [1.0, 0.0, 0.0], [0.0, -1.0, 0.0]), ([0.5, 0.5, 0.0], [-0.5, 0.5, 0.0], [0.0, 0.0, 2.0])]
    for u, v, n in bases:
        for d in ([1.0, 2.0, 3.0], [-0.5, 0.25, 4.0]):
            args = ", ".join(L("float3", x) for x in (d, u, v, n))
            f.val("transform_to_local(%s)" % args, "float3", [dot32(d, u), dot32(d, v), dot32(d, n)])
            fr = [fadd(fadd(fmul(d[0], a), fmul(d[1], b)), fmul(d[2], c)) for a, b, c in zip(u, v, n)]
            f.val("transform_from_local(%s)" % args, "float3", fr)
    f.decl("float3 roundtrip(float3 d, float3 u, float3 v, float3 n) { return transform_from_local(transform_to_local(d, u, v, n), u, v, n); }")
    for _ in range(3):
        u = unit3()
        t = unit3()
        nn = [u[1] * t[2] - u[2] * t[1], u[2] * t[0] - u[0] * t[2], u[0] * t[1] - u[1] * t[0]]
        ln = math.sqrt(sum(x * x for x in nn))
        nn = [x / ln for x in nn]
        vv = [nn[1] * u[2] - nn[2] * u[1], nn[2] * u[0] - nn[0] * u[2], nn[0] * u[1] - nn[1] * u[0]]
        nn = [f32(x) for x in nn]
        vv = [f32(x) for x in vv]
        d = [rnd(-1, 1) for _ in range(3)]
        f.val("roundtrip(%s)" % ", ".join(L("float3", x) for x in (d, u, vv, nn)), "float3", d, ("abs", "1e-5"))


# ==========================================================================
# spectrum/
# ==========================================================================

def lum(r, g, b):
    return fadd(fadd(fmul(f32(0.2126), r), fmul(f32(0.7152), g)), fmul(f32(0.0722), b))


def gen_spectrum():
    f = Conf("spectrum", "constant", "Constant spectra (dialect 6): eval_at_wavelength of a constant spectrum is exact and clamps",
             "outside [WAVELENGTH_MIN, WAVELENGTH_MAX] = [380, 780] nm; max/min_value of a constant are exact;",
             "max/min_value_wavelength return the smallest sample wavelength holding the extreme (380 for a constant).")
    f.eq("WAVELENGTH_MIN", "380")
    f.eq("WAVELENGTH_MAX", "780")
    for c in [0.5, 0.0, 1.0, f32(0.1), -2.0, 1e30]:
        for wl in [380.0, 500.0, 555.5, 780.0, 300.0, 1000.0, f32(123.4)]:
            f.val("eval_at_wavelength(Spectrum(%s), %s)" % (lit(c), lit(wl)), "float", c)
    f.val("eval_at_wavelength(Spectrum(0.25), WAVELENGTH_MIN)", "float", 0.25)
    f.val("eval_at_wavelength(Spectrum(0.25), WAVELENGTH_MAX)", "float", 0.25)
    for c in [0.5, 0.0, -1.5, f32(0.3), 1e30]:
        f.val("max_value(Spectrum(%s))" % lit(c), "float", c)
        f.val("min_value(Spectrum(%s))" % lit(c), "float", c)
        f.val("max_value_wavelength(Spectrum(%s))" % lit(c), "float", 380.0)
        f.val("min_value_wavelength(Spectrum(%s))" % lit(c), "float", 380.0)
    f.val("max_value(Spectrum(0.25) * 2.0)", "float", 0.5)
    f.val("min_value(Spectrum(1.0) - Spectrum(0.75))", "float", 0.25)

    f = Conf("spectrum", "luminance", "luminance(Color3/Color) = 0.2126 r + 0.7152 g + 0.0722 b, alpha ignored (dialect 5);",
             "single-channel cases are exact, sums ulp 2. luminance(Spectrum(c)) = c (normalised CIE Y, ulp 2).")
    for r, g, b in [(1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0), (0.0, 0.0, 0.0), (2.0, 0.0, 0.0), (0.0, 0.5, 0.0)]:
        y = lum(r, g, b)
        f.val("luminance(Color3(%s, %s, %s))" % (lit(r), lit(g), lit(b)), "float", y)
        f.val("luminance(Color(%s, %s, %s, 0.5))" % (lit(r), lit(g), lit(b)), "float", y)
    for r, g, b in [(1.0, 1.0, 1.0), (0.5, 0.5, 0.5), (0.2, 0.4, 0.6), (0.9, 0.1, 0.3)] + [
            (rnd(0, 1), rnd(0, 1), rnd(0, 1)) for _ in range(4)]:
        r, g, b = f32(r), f32(g), f32(b)
        y = f32(0.2126 * r + 0.7152 * g + 0.0722 * b)
        assert ulp_diff(y, lum(r, g, b)) <= 1
        f.val("luminance(Color3(%s, %s, %s))" % (lit(r), lit(g), lit(b)), "float", y, ("ulp", 2))
        f.val("luminance(Color(%s, %s, %s, 7.0))" % (lit(r), lit(g), lit(b)), "float", y, ("ulp", 2))
    f.eq("luminance(Spectrum(0.0))", "0")
    for c in [1.0, 0.5, 2.0, f32(0.3)]:
        f.val("luminance(Spectrum(%s))" % lit(c), "float", c, ("ulp", 2))

    f = Conf("spectrum", "arithmetic", "Spectrum arithmetic is component-wise (dialect 6), checked on constant spectra;",
             "scalar operands broadcast; S-family math functions accept Spectrum.")
    ops = [("+", fadd), ("-", fsub), ("*", fmul), ("/", fdiv)]
    for a, b in [(0.5, 0.25), (1.0, 3.0), (f32(0.1), f32(0.2)), (2.0, 0.0), (-1.5, 4.0)]:
        for op, fn in ops:
            f.val("Spectrum(%s) %s Spectrum(%s)" % (lit(a), op, lit(b)), "Spectrum", fn(a, b))
        f.val("Spectrum(%s) * %s" % (lit(a), lit(b)), "Spectrum", fmul(a, b))
        f.val("%s * Spectrum(%s)" % (lit(a), lit(b)), "Spectrum", fmul(a, b))
        f.val("Spectrum(%s) / %s" % (lit(a), lit(b)), "Spectrum", fdiv(a, b))
    f.val("-Spectrum(0.5)", "Spectrum", -0.5)
    f.val("Spectrum(0.5) + 1", "Spectrum", 1.5)
    f.decl("Spectrum spec_acc(float x) { Spectrum s = Spectrum(1.0); s += Spectrum(x); s *= 2.0; s -= Spectrum(0.5); return s; }")
    f.val("spec_acc(0.25)", "Spectrum", 2.0)
    f.val("max(Spectrum(0.5), Spectrum(0.75))", "Spectrum", 0.75)
    f.val("lerp(Spectrum(0.0), Spectrum(1.0), 0.25)", "Spectrum", 0.25)
    f.val("sqrt(Spectrum(0.25)) * Spectrum(4.0)", "Spectrum", 2.0)


# ==========================================================================
# bsdf/
# ==========================================================================

FLAGS = {"no_components": 0, "diffuse_reflection": 1, "glossy_reflection": 2, "specular_reflection": 4,
         "diffuse_transmission": 8, "glossy_transmission": 16, "specular_transmission": 32, "reflection": 7,
         "transmission": 56, "diffuse": 9, "glossy": 18, "specular": 36, "all_components": 63}


def gen_bsdf():
    f = Conf("bsdf", "flags", "Bsdf_components flags (dialect 7); int(flags) gives the bits; & | ^ on flag sets.")
    for k, v in FLAGS.items():
        f.eq("int(bsdf::%s)" % k, str(v))
    pairs = [("diffuse", "reflection"), ("glossy", "transmission"), ("specular", "all_components"), ("reflection", "transmission"),
             ("diffuse_reflection", "specular_transmission"), ("no_components", "all_components")]
    for a, b in pairs:
        f.eq("int(bsdf::%s & bsdf::%s)" % (a, b), str(FLAGS[a] & FLAGS[b]))
        f.eq("int(bsdf::%s | bsdf::%s)" % (a, b), str(FLAGS[a] | FLAGS[b]))
        f.eq("int(bsdf::%s ^ bsdf::%s)" % (a, b), str(FLAGS[a] ^ FLAGS[b]))
    f.eq("int(bsdf::diffuse_reflection | bsdf::glossy_reflection | bsdf::specular_reflection) == int(bsdf::reflection)", "true")
    f.eq("(bsdf::diffuse & bsdf::transmission) == bsdf::diffuse_transmission", "true")
    f.eq("(bsdf::glossy & bsdf::reflection) != bsdf::no_components", "true")

    f = Conf("bsdf", "invalid_sample", "bsdf_invalid_sample(inout float3 sampled, inout Spectrum weight): sets both to zero,",
             "returns bsdf::no_components (dialect 7).")
    f.decl("""int inv_ret() { float3 s = float3(1.0, 2.0, 3.0); Spectrum w = Spectrum(0.5); return int(bsdf_invalid_sample(s, w)); }
float3 inv_sampled() { float3 s = float3(1.0, 2.0, 3.0); Spectrum w = Spectrum(0.5); bsdf_invalid_sample(s, w); return s; }
Spectrum inv_weight() { float3 s = float3(1.0, 2.0, 3.0); Spectrum w = Spectrum(0.5); bsdf_invalid_sample(s, w); return w; }
bool inv_is_none() { float3 s = float3(-1.0); Spectrum w = Spectrum(2.0); return bsdf_invalid_sample(s, w) == bsdf::no_components; }""")
    f.eq("inv_ret()", "0")
    f.eq("inv_sampled()", "float3(0, 0, 0)")
    f.eq("inv_weight()", "Spectrum(0)")
    f.eq("max_value(inv_weight())", "0")
    f.eq("inv_is_none()", "true")

    f = Conf("bsdf", "check_type", "bsdf_check_type(normal, fixed, sampled, allowed): same side when dot(normal,fixed) > 0 equals",
             "dot(normal,sampled) > 0 -> allowed & bsdf::reflection, else allowed & bsdf::transmission (dialect 7).")
    vecs = [[0.0, 0.0, 1.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0], [0.5, 0.5, 0.5], [0.5, 0.0, -0.25]]
    nrm = [0.0, 0.0, 1.0]
    for fx in vecs:
        for sp in vecs:
            for al in ["all_components", "glossy", "diffuse_reflection"]:
                same_side = (dot32(nrm, fx) > 0) == (dot32(nrm, sp) > 0)
                r = FLAGS[al] & (FLAGS["reflection"] if same_side else FLAGS["transmission"])
                if al != "all_components" and fx is not vecs[0]:
                    continue
                f.eq("int(bsdf_check_type(%s, %s, %s, bsdf::%s))" % (L("float3", nrm), L("float3", fx), L("float3", sp), al), str(r))
    f.eq("int(bsdf_check_type(float3(0.0, 1.0, 0.0), float3(0.0, 1.0, 0.0), float3(0.0, 2.0, 0.0), bsdf::specular))", "4")

    # shared component table
    pmf = [0.25, 0.5, 0.0, 0.125, 0.125]
    types = ["diffuse_reflection", "glossy_reflection", "specular_reflection", "specular_transmission", "diffuse_transmission"]
    table = ("    float pmf[5]; Bsdf_components t[5];\n" +
             "".join("    pmf[%d] = %s; t[%d] = bsdf::%s;\n" % (i, lit(p), i, ty) for i, (p, ty) in enumerate(zip(pmf, types))))

    def csum(allowed):
        s = 0.0
        for p, ty in zip(pmf, types):
            if FLAGS[ty] & allowed:
                s = fadd(s, p)
        return s

    f = Conf("bsdf", "component_sum", "bsdf_component_sum(pmf[], types[], allowed) = sum of pmf[i] with (types[i] & allowed) != 0",
             "(dialect 7). Table: pmf = 0.25 diffuse_reflection, 0.5 glossy_reflection, 0 specular_reflection,",
             "0.125 specular_transmission, 0.125 diffuse_transmission.")
    f.decl("float csum(Bsdf_components allowed) {\n" + table + "    return bsdf_component_sum(pmf, t, allowed);\n}")
    f.decl("float csum2(float a, float b, Bsdf_components allowed) {\n    float pmf[2]; Bsdf_components t[2];\n"
           "    pmf[0] = a; pmf[1] = b; t[0] = bsdf::glossy_transmission; t[1] = bsdf::glossy_reflection;\n"
           "    return bsdf_component_sum(pmf, t, allowed);\n}")
    for k, v in FLAGS.items():
        f.val("csum(bsdf::%s)" % k, "float", csum(v))
    f.val("csum2(0.1, 0.2, bsdf::glossy)", "float", fadd(f32(0.1), f32(0.2)))
    f.val("csum2(0.1, 0.2, bsdf::transmission)", "float", f32(0.1))
    f.val("csum2(0.1, 0.2, bsdf::diffuse)", "float", 0.0)

    def choose(sel, allowed):
        norm = csum(allowed)
        if norm <= 0:
            return -1, sel, norm, sel
        target = fmul(sel, norm)
        run = 0.0
        last = None
        for i, (p, ty) in enumerate(zip(pmf, types)):
            if not FLAGS[ty] & allowed:
                continue
            prev = run
            run = fadd(run, p)
            if p > 0:
                last = (i, prev, p)
            if run > target:
                s1 = fdiv(fsub(target, prev), p)
                s2 = fdiv(fsub(sel, fdiv(prev, norm)), fdiv(p, norm))
                return i, s1, norm, s2
        i, prev, p = last
        return i, None, norm, None

    f = Conf("bsdf", "choose_component", "bsdf_choose_component(pmf[], types[], inout select, allowed, out norm) (dialect 7):",
             "norm = component sum; norm <= 0 -> -1; walk enabled components, pick the first whose running sum exceeds",
             "select*norm (the last enabled positive one if rounding runs past the end); select is rescaled into the",
             "chosen component: (select*norm - before) / pmf[i]. Same table as component_sum.")
    f.decl("int ch_idx(float sel, Bsdf_components allowed) {\n" + table +
           "    float s = sel; float norm;\n    return bsdf_choose_component(pmf, t, s, allowed, norm);\n}")
    f.decl("float ch_sel(float sel, Bsdf_components allowed) {\n" + table +
           "    float s = sel; float norm;\n    int i = bsdf_choose_component(pmf, t, s, allowed, norm);\n    return s;\n}")
    f.decl("float ch_norm(float sel, Bsdf_components allowed) {\n" + table +
           "    float s = sel; float norm = 7.0;\n    int i = bsdf_choose_component(pmf, t, s, allowed, norm);\n    return norm;\n}")
    for al in ["all_components", "reflection", "transmission", "glossy", "specular", "diffuse", "specular_reflection", "no_components"]:
        for sel in [0.0, 0.1, 0.25, 0.5, 0.7, 0.75, 0.9, f32(0.99999994), 1.0]:
            sel = f32(sel)
            idx, s1, norm, s2 = choose(sel, FLAGS[al])
            args = "%s, bsdf::%s" % (lit(sel), al)
            f.eq("ch_idx(%s)" % args, str(idx))
            if sel in (0.0, 0.5, 0.9):
                f.val("ch_norm(%s)" % args, "float", norm)
            if idx >= 0 and s1 is not None:
                if same(s1, s2):
                    f.val("ch_sel(%s)" % args, "float", s1)
                elif ulp_diff(s1, s2) <= 8 or abs(s1 - s2) < 1e-6:
                    f.val("ch_sel(%s)" % args, "float", s1, ("abs", "1e-6"))


# ==========================================================================
# operators/
# ==========================================================================

def P(x):
    """Parenthesise a float literal if negative (for binary operator operands)."""
    s = lit(x)
    return "(" + s + ")" if s.startswith("-") else s


def IP(n):
    s = ilit(n)
    return "(" + s + ")" if s.startswith("-") and not s.startswith("(") else s


def gen_operators():
    n0 = -0.0
    # ---- float arithmetic ----
    f = Conf("operators", "float_arith", "Float32 + - * / (IEEE, round to nearest), unary -, and % = C fmod (dialect 3).")
    fv = [f32(x) for x in [1.5, -2.25, 0.0, n0, f32(0.1), 3.0, 1e30, 3.4e38, INF, -INF, NAN, 16777216.0, 1.0]]
    pairs = [(1.5, -2.25), (f32(0.1), f32(0.2)), (1.0, 3.0), (16777216.0, 1.0), (3.4e38, 3.4e38), (1e30, 1e-30),
             (INF, INF), (INF, -INF), (0.0, n0), (n0, n0), (1.0, 0.0), (-1.0, 0.0), (0.0, 0.0), (n0, 1.0), (NAN, 1.0),
             (1e-20, 1e-20), (7.0, -7.0), (1.0, INF)]
    for _ in range(10):
        pairs.append((rnd(-100, 100), rnd(-100, 100)))
    for a, b in pairs:
        a, b = f32(a), f32(b)
        for op, fn in [("+", fadd), ("-", fsub), ("*", fmul), ("/", fdiv)]:
            r = fn(a, b)
            if is_subnormal(r):
                continue
            f.val("%s %s %s" % (P(a), op, P(b)), "float", r)
    for a, b in [(5.5, 2.0), (-5.5, 2.0), (5.5, -2.0), (1.0, 0.0), (INF, 1.0), (1.0, INF), (n0, 3.0), (7.25, 0.5), (1e30, 7.0)]:
        a, b = f32(a), f32(b)
        f.val("%s %% %s" % (P(a), P(b)), "float", cfmod(a, b))
    for x in [1.5, 0.0, n0, INF, NAN]:
        f.val("-%s" % P(x), "float", -x)
    f.val("-(0.0)", "float", n0)
    f.val("0.0 - 0.0", "float", 0.0)
    f.val("-0.0 + 0.0", "float", 0.0)
    f.val("-0.0 - 0.0", "float", n0)
    f.val("float3(1.0, 2.0, 3.0) + float3(0.5, 0.25, -3.0)", "float3", [1.5, 2.25, 0.0])
    f.val("float4(1.0, 2.0, 3.0, 4.0) * float4(2.0, 0.5, -1.0, 0.0)", "float4", [2.0, 1.0, -3.0, 0.0])
    f.val("float2(1.0, -1.0) / float2(0.0, 0.0)", "float2", [INF, -INF])
    f.val("float3(5.5, -5.5, 1.0) % float3(2.0, 2.0, 0.0)", "float3", [1.5, -1.5, NAN])
    f.val("Color(0.5, 0.25, 1.0, 1.0) * Color(0.5, 2.0, 0.0, 0.5)", "Color", [0.25, 0.5, 0.0, 0.5])
    f.val("Color3(1.0, 2.0, 3.0) - Color3(0.5, 0.5, 0.5)", "Color3", [0.5, 1.5, 2.5])
    f.val("-float3(1.0, -0.0, 0.0)", "float3", [-1.0, 0.0, n0])
    f.decl("float compound(float x) { float y = x; y += 1.0; y *= 3.0; y -= 0.5; y /= 2.0; y %= 2.0; return y; }\n"
           "float incdec(float x) { float y = x; y++; ++y; y--; return y; }")
    for x in [1.0, -3.0, 0.25]:
        y = cfmod(fdiv(fsub(fmul(fadd(x, 1.0), 3.0), 0.5), 2.0), 2.0)
        f.val("compound(%s)" % lit(x), "float", y)
        f.val("incdec(%s)" % lit(x), "float", fadd(x, 1.0))

    # ---- int arithmetic ----
    f = Conf("operators", "int_arith", "32-bit int arithmetic wraps; / truncates toward zero; division or remainder by zero gives 0;",
             "INT_MIN / -1 gives INT_MIN and INT_MIN % -1 gives 0 (dialect 10).")
    ip = [(7, 2), (-7, 2), (7, -2), (-7, -2), (0, 5), (5, 0), (-5, 0), (0, 0), (INT_MIN, -1), (INT_MIN, 1), (INT_MAX, 1),
          (INT_MAX, INT_MAX), (INT_MIN, INT_MIN), (65536, 65536), (46341, 46341), (INT_MAX, -1), (123456789, 1000)]
    for a, b in ip:
        f.val("%s + %s" % (IP(a), IP(b)), "int", wrap32(a + b))
        f.val("%s - %s" % (IP(a), IP(b)), "int", wrap32(a - b))
        f.val("%s * %s" % (IP(a), IP(b)), "int", wrap32(a * b))
        f.val("%s / %s" % (IP(a), IP(b)), "int", idiv(a, b))
        f.val("%s %% %s" % (IP(a), IP(b)), "int", irem(a, b))
    f.val("-(-2147483647 - 1)", "int", INT_MIN)
    f.val("-2147483647 - 2", "int", INT_MAX)
    f.val("int3(7, -7, 1) / int3(2, 2, 0)", "int3", [3, -3, 0])
    f.val("int4(7, -7, 5, 9) % int4(3, 3, 0, -4)", "int4", [1, -1, 0, 1])
    f.val("int2(2147483647, 1) + int2(1, 1)", "int2", [INT_MIN, 2])
    f.decl("int ipre(int x) { int y = x; int a = y++; int b = ++y; return a * 100 + b * 10 + y; }\n"
           "int icomp(int x) { int y = x; y += 5; y *= 3; y -= 1; y /= 2; y %= 7; return y; }\n"
           "int idivz(int a, int b) { return a / b; }\nint iremz(int a, int b) { return a % b; }\n"
           "int iwrapinc(int x) { int y = x; y++; return y; }")
    for x in [1, -4, 20]:
        f.val("ipre(%s)" % ilit(x), "int", x * 100 + (x + 2) * 10 + (x + 2))
        f.val("icomp(%s)" % ilit(x), "int", irem(idiv(wrap32((x + 5) * 3 - 1), 2), 7))
    f.c("runtime (non-constant) operands")
    for a, b in [(9, 0), (-9, 0), (INT_MIN, -1), (9, 4), (-9, 4)]:
        f.val("idivz(%s, %s)" % (ilit(a), ilit(b)), "int", idiv(a, b))
        f.val("iremz(%s, %s)" % (ilit(a), ilit(b)), "int", irem(a, b))
    f.val("iwrapinc(2147483647)", "int", INT_MIN)

    # ---- comparisons ----
    f = Conf("operators", "comparison", "== != < <= > >= : IEEE on floats (NaN unordered, -0 == 0), component-wise on vectors -> boolN.")
    cmp = [("==", lambda a, b: a == b), ("!=", lambda a, b: a != b), ("<", lambda a, b: a < b), ("<=", lambda a, b: a <= b),
           (">", lambda a, b: a > b), (">=", lambda a, b: a >= b)]
    for a, b in [(1.0, 2.0), (2.0, 2.0), (NAN, NAN), (NAN, 1.0), (0.0, n0), (-INF, INF), (INF, INF), (f32(0.1), f32(0.1000001))]:
        a, b = f32(a), f32(b)
        for op, fn in cmp:
            f.val("%s %s %s" % (P(a), op, P(b)), "bool", fn(a, b))
    for a, b in [(1, 2), (-3, -3), (INT_MIN, INT_MAX)]:
        for op, fn in cmp:
            f.val("%s %s %s" % (IP(a), op, IP(b)), "bool", fn(a, b))
    f.val("float3(1.0, 2.0, 3.0) < float3(2.0, 2.0, 2.0)", "bool3", [True, False, False])
    f.val("float4(1.0, 2.0, (0.0/0.0), 4.0) == float4(1.0, 0.0, (0.0/0.0), 4.0)", "bool4", [True, False, False, True])
    f.val("int2(1, 5) >= int2(1, 6)", "bool2", [True, False])
    f.val("Color3(0.5, 0.5, 0.5) != Color3(0.5, 0.25, 0.5)", "bool3", [False, True, False])
    f.val("Color(1.0, 0.0, 0.0, 1.0) > Color(0.5)", "bool4", [True, False, False, True])
    f.val("float2(1.0, 3.0) <= 2.0", "bool2", [True, False])
    f.val("1 < 1.5", "bool", True)
    f.val("true == false", "bool", False)
    f.val("bool2(true, false) == bool2(true, true)", "bool2", [True, False])

    # ---- logical ----
    f = Conf("operators", "logical", "&& || ! and ^^ (logical xor); precedence low to high: ?: || ^^ && (dialect 3); && and || short-circuit.")
    for a in (False, True):
        for b in (False, True):
            sa, sb = ("true" if a else "false"), ("true" if b else "false")
            f.val("%s && %s" % (sa, sb), "bool", a and b)
            f.val("%s || %s" % (sa, sb), "bool", a or b)
            f.val("%s ^^ %s" % (sa, sb), "bool", a != b)
    f.val("!true", "bool", False)
    f.val("!false", "bool", True)
    f.val("true ^^ true && false", "bool", True)     # ^^ binds looser than &&
    f.val("true || true ^^ true", "bool", True)      # || binds looser than ^^
    f.val("false && true || true", "bool", True)
    f.val("true ^^ false ^^ true", "bool", False)
    f.val("1 < 2 ^^ 3 < 2", "bool", True)
    f.val("true ? 1 : 2", "int", 1)
    f.val("false || false ? 1.5 : 2.5", "float", 2.5)
    f.decl("int bump(inout int n) { n = n + 1; return n; }\n"
           "int sc_and(bool a) { int n = 0; bool r = a && (bump(n) > 0); return n; }\n"
           "int sc_or(bool a) { int n = 0; bool r = a || (bump(n) > 0); return n; }")
    f.eq("sc_and(false)", "0")
    f.eq("sc_and(true)", "1")
    f.eq("sc_or(true)", "0")
    f.eq("sc_or(false)", "1")

    # ---- bitwise / shift ----
    f = Conf("operators", "bitwise", "& | ^ ~ << >> on 32-bit ints (>> is arithmetic on int); precedence | < ^ < & < == (dialect 3);",
             "shift counts are kept in 0..31 (larger counts are not pinned by the dialect).")
    for a, b in [(5, 3), (12, 10), (-1, 255), (INT_MIN, INT_MAX), (0, -1), (0x7FFFFFFF, 0x0F0F0F0F)]:
        f.val("%s & %s" % (IP(a), IP(b)), "int", wrap32(a & b))
        f.val("%s | %s" % (IP(a), IP(b)), "int", wrap32(a | b))
        f.val("%s ^ %s" % (IP(a), IP(b)), "int", wrap32(a ^ b))
    for a in [0, -1, 5, INT_MIN, INT_MAX]:
        f.val("~%s" % IP(a), "int", wrap32(~a))
    for a, s in [(1, 0), (1, 1), (1, 31), (3, 30), (-1, 4), (0x12345678, 8), (INT_MAX, 1)]:
        f.val("%s << %d" % (IP(a), s), "int", wrap32(a << s))
    for a, s in [(256, 4), (-16, 2), (-1, 31), (INT_MIN, 31), (INT_MIN, 1), (INT_MAX, 30), (-7, 1), (7, 0)]:
        f.val("%s >> %d" % (IP(a), s), "int", a >> s)
    f.val("1 | 2 ^ 3 & 6", "int", 1 | (2 ^ (3 & 6)))
    f.val("1 + 2 << 1", "int", (1 + 2) << 1)
    f.val("(6 & 3) == 2", "bool", True)
    f.val("0x0F", "int", 15)
    f.val("0x7fffffff", "int", INT_MAX)
    f.val("017", "int", 15)
    f.val("int2(5, 12) & int2(3, 10)", "int2", [1, 8])
    f.val("int3(1, 2, 4) << int3(1, 2, 3)", "int3", [2, 8, 32])
    f.decl("int bitacc(int x) { int y = x; y |= 16; y &= 0xFC; y ^= 1; y <<= 2; y >>= 1; return y; }")
    for x in [0, 7, 255, -1]:
        y = wrap32(((((x | 16) & 0xFC) ^ 1) << 2)) >> 1
        f.val("bitacc(%s)" % ilit(x), "int", y)

    # ---- conversions ----
    f = Conf("operators", "conversion", "int(x) of a float truncates toward zero, saturating, NaN gives 0 (dialect 2/10);",
             "implicit int -> float in arithmetic and calls; float(i) exact rounding to nearest.")
    for x in [3.7, -3.7, 0.5, -0.5, n0, 2147483520.0, 2147483648.0, -2147483648.0, 1e10, -1e10, INF, -INF, NAN, 16777217.0, 1e-30]:
        x = f32(x)
        f.val("int(%s)" % lit(x), "int", f2i(x))
    f.val("int3(float3(1.5, -2.5, 1e10))", "int3", [1, -2, INT_MAX])
    f.val("int4(float4((0.0/0.0), -1e10, 0.99, -0.99))", "int4", [0, INT_MIN, 0, 0])
    f.val("int2(float2((1.0/0.0), (-1.0/0.0)))", "int2", [INT_MAX, INT_MIN])
    for n in [1, -7, 16777217, INT_MAX, INT_MIN, 123456789]:
        f.val("float(%s)" % ilit(n), "float", f32(n))
    f.val("float3(int3(1, -2, 16777217))", "float3", [1.0, -2.0, 16777216.0])
    f.val("1 + 0.5", "float", 1.5)
    f.val("7 / 2 * 1.0", "float", 3.0)
    f.val("7 / 2.0", "float", 3.5)
    f.val("sqrt(16)", "float", 4.0)
    f.val("max(1, 2.5)", "float", 2.5)
    f.val("2147483647 + 1.0", "float", f32(2147483648.0))
    f.decl("float take_float(float x) { return x * 0.5; }\nint ftoi(float x) { return int(x); }")
    f.val("take_float(3)", "float", 1.5)
    for x in [2.9, -2.9, NAN, 3e9, -3e9]:
        x = f32(x)
        f.val("ftoi(%s)" % lit(x), "int", f2i(x))

    # ---- scalar broadcast ----
    f = Conf("operators", "broadcast", "scalar -> vector broadcast in binary operators (dialect 2), on both sides, ints and floats.")
    f.val("float3(1.0, 2.0, 3.0) * 2.0", "float3", [2.0, 4.0, 6.0])
    f.val("2.0 * float3(1.0, 2.0, 3.0)", "float3", [2.0, 4.0, 6.0])
    f.val("float2(1.0, 2.0) + 1", "float2", [2.0, 3.0])
    f.val("1.0 - float4(1.0, 2.0, 3.0, 4.0)", "float4", [0.0, -1.0, -2.0, -3.0])
    f.val("float3(1.0, 2.0, 4.0) / 2.0", "float3", [0.5, 1.0, 2.0])
    f.val("8.0 / float3(1.0, 2.0, 0.0)", "float3", [8.0, 4.0, INF])
    f.val("int3(1, 2, 3) * 3", "int3", [3, 6, 9])
    f.val("10 - int2(1, 20)", "int2", [9, -10])
    f.val("Color(0.5, 0.25, 1.0, 1.0) * 2.0", "Color", [1.0, 0.5, 2.0, 2.0])
    f.val("Color3(0.5, 0.25, 1.0) + 0.5", "Color3", [1.0, 0.75, 1.5])
    f.val("float3(5.0, 7.0, -7.0) % 4.0", "float3", [1.0, 3.0, -3.0])
    f.val("int3(7, 8, 9) % 4", "int3", [3, 0, 1])
    f.decl("float3 bacc(float3 v) { float3 r = v; r *= 2.0; r += 1.0; return r; }")
    f.val("bacc(float3(0.0, 1.0, -1.0))", "float3", [1.0, 3.0, -1.0])

    # ---- swizzles ----
    f = Conf("operators", "swizzle", "Swizzles .xyzw on vectors, .rgba on Color/Color3 and on vectors; repeats on reads;",
             "write masks v.xz = ... (dialect 3).")
    f.val("float4(1.0, 2.0, 3.0, 4.0).wzyx", "float4", [4.0, 3.0, 2.0, 1.0])
    f.val("float4(1.0, 2.0, 3.0, 4.0).xxy", "float3", [1.0, 1.0, 2.0])
    f.val("float3(1.0, 2.0, 3.0).zy", "float2", [3.0, 2.0])
    f.val("float2(1.0, 2.0).yyyy", "float4", [2.0, 2.0, 2.0, 2.0])
    f.val("float3(1.0, 2.0, 3.0).z", "float", 3.0)
    f.val("float3(1.0, 2.0, 3.0).b", "float", 3.0)
    f.val("float4(1.0, 2.0, 3.0, 4.0).abgr", "float4", [4.0, 3.0, 2.0, 1.0])
    f.val("int3(1, 2, 3).zzx", "int3", [3, 3, 1])
    f.val("bool3(true, false, true).yx", "bool2", [False, True])
    f.val("Color(0.1, 0.2, 0.3, 0.4).b", "float", f32(0.3))
    f.val("Color(0.1, 0.2, 0.3, 0.4).a", "float", f32(0.4))
    f.val("Color3(0.1, 0.2, 0.3).r", "float", f32(0.1))
    f.val("float3(Color(1.0, 2.0, 3.0, 4.0).bgr)", "float3", [3.0, 2.0, 1.0])
    f.val("float4(float2(1.0, 2.0).xy, float2(3.0, 4.0).yx)", "float4", [1.0, 2.0, 4.0, 3.0])
    f.val("float3(1.0, 2.0, 3.0).xy + float2(0.5, 0.5).yx", "float2", [1.5, 2.5])
    f.decl("""float4 wm_xz() { float4 v = float4(1.0, 2.0, 3.0, 4.0); v.xz = float2(9.0, 8.0); return v; }
float4 wm_wx() { float4 v = float4(1.0, 2.0, 3.0, 4.0); v.wx = float2(9.0, 8.0); return v; }
float3 wm_y() { float3 v = float3(1.0); v.y = 5.0; return v; }
float3 wm_zyx() { float3 v = float3(1.0, 2.0, 3.0); v.zyx = v; return v; }
Color wm_rgb() { Color c = Color(0.5); c.rgb = Color3(1.0, 0.0, 0.25); return c; }
Color3 wm_gb() { Color3 c = Color3(0.0); c.gb = float2(1.0, 2.0); return c; }
float4 wm_add() { float4 v = float4(1.0); v.yw += float2(1.0, 2.0); return v; }
int3 wm_int() { int3 v = int3(1, 2, 3); v.xz = int2(7, 9); return v; }
float2 wm_inout_helper(inout float2 p) { p = p * 2.0; return p; }
float4 wm_out() { float4 v = float4(1.0, 2.0, 3.0, 4.0); float2 t = v.yw; wm_inout_helper(t); v.yw = t; return v; }""")
    f.val("wm_xz()", "float4", [9.0, 2.0, 8.0, 4.0])
    f.val("wm_wx()", "float4", [8.0, 2.0, 3.0, 9.0])
    f.val("wm_y()", "float3", [1.0, 5.0, 1.0])
    f.val("wm_zyx()", "float3", [3.0, 2.0, 1.0])
    f.val("wm_rgb()", "Color", [1.0, 0.0, 0.25, 0.5])
    f.val("wm_gb()", "Color3", [0.0, 1.0, 2.0])
    f.val("wm_add()", "float4", [1.0, 2.0, 1.0, 3.0])
    f.val("wm_int()", "int3", [7, 2, 9])
    f.val("wm_out()", "float4", [1.0, 4.0, 3.0, 8.0])

    # ---- constructors ----
    f = Conf("operators", "constructors", "Constructors (dialect 3): broadcast float3(1), full, float4(v3, 1), Color(0.5), Color(r,g,b,a),",
             "Color3(...), Spectrum(float), conversions float3(Color3), Color(v3, a), float3(i3), int3(f3), bool casts.")
    f.val("float3(1.0)", "float3", [1.0, 1.0, 1.0])
    f.val("float3(1)", "float3", [1.0, 1.0, 1.0])
    f.val("float2(1.0, 2.0)", "float2", [1.0, 2.0])
    f.val("float4(float3(1.0, 2.0, 3.0), 4.0)", "float4", [1.0, 2.0, 3.0, 4.0])
    f.val("float4(0.5, float3(1.0, 2.0, 3.0))", "float4", [0.5, 1.0, 2.0, 3.0])
    f.val("float4(float2(1.0, 2.0), float2(3.0, 4.0))", "float4", [1.0, 2.0, 3.0, 4.0])
    f.val("float3(float2(1.0, 2.0), 3.0)", "float3", [1.0, 2.0, 3.0])
    f.val("float4(1.0, float2(2.0, 3.0), 4.0)", "float4", [1.0, 2.0, 3.0, 4.0])
    f.val("Color(0.5)", "Color", [0.5] * 4)
    f.val("Color(0.1, 0.2, 0.3, 1.0)", "Color", [f32(0.1), f32(0.2), f32(0.3), 1.0])
    f.val("Color3(0.25)", "Color3", [0.25] * 3)
    f.val("Color3(1.0, 0.5, 0.0)", "Color3", [1.0, 0.5, 0.0])
    f.val("Color(float3(1.0, 2.0, 3.0), 1.0)", "Color", [1.0, 2.0, 3.0, 1.0])
    f.val("Color(Color3(0.5, 0.25, 0.125), 0.0)", "Color", [0.5, 0.25, 0.125, 0.0])
    f.val("float3(Color3(0.5, 0.25, 0.125))", "float3", [0.5, 0.25, 0.125])
    f.val("float4(Color(1.0, 2.0, 3.0, 4.0))", "float4", [1.0, 2.0, 3.0, 4.0])
    f.val("Color3(float3(4.0, 5.0, 6.0))", "Color3", [4.0, 5.0, 6.0])
    f.val("float3(int3(1, -2, 3))", "float3", [1.0, -2.0, 3.0])
    f.val("int3(float3(1.9, -2.9, 0.5))", "int3", [1, -2, 0])
    f.val("int2(7)", "int2", [7, 7])
    f.val("int4(1, 2, 3, 4)", "int4", [1, 2, 3, 4])
    f.val("bool3(true)", "bool3", [True, True, True])
    f.val("bool2(true, false)", "bool2", [True, False])
    f.val("Spectrum(0.5)", "Spectrum", 0.5)
    f.val("half(1.5) + half(2.0)", "float", 3.5)
    f.val("float(half(0.1))", "float", f32(0.1))
    f.eq("float[3](1.0, 2.0, 3.0)", "float[3](1, 2, 3)")
    f.val("float[3](1.0, 2.0, 3.0)[1]", "float", 2.0)
    f.eq("int[2](5, -6)", "int[2](5, -6)")

    # ---- matrices ----
    f = Conf("operators", "matrix", "Matrices (dialect 3): RxC, row-major construction from R*C scalars or R row vectors; M[i] is row i;",
             "M*v: v column (C in, R out); v*M: v row (R in, C out); A*B matrix product; + - element-wise; scalar * / element-wise.",
             "Small-integer entries, so every product and sum is exact whatever the summation order.")
    def mm(A, B):
        return [[sum(A[i][k] * B[k][j] for k in range(len(B))) for j in range(len(B[0]))] for i in range(len(A))]
    def mv(M, v):
        return [sum(M[i][k] * v[k] for k in range(len(v))) for i in range(len(M))]
    def vm(v, M):
        return [sum(v[k] * M[k][j] for k in range(len(v))) for j in range(len(M[0]))]
    def mk(r, c, s):
        return [[float(((i * c + j) * s) % 7 - 3) for j in range(c)] for i in range(r)]
    for r in (2, 3, 4):
        for c in (2, 3, 4):
            M = mk(r, c, 1)
            t = "float%dx%d" % (r, c)
            v = [float(k + 1) for k in range(c)]
            w = [float(2 - k) for k in range(r)]
            f.eq("%s * %s" % (LM(t, M), L("float%d" % c, v)), E("float%d" % r, mv(M, v)))
            f.eq("%s * %s" % (L("float%d" % r, w), LM(t, M)), E("float%d" % c, vm(w, M)))
            f.eq("%s[%d]" % (LM(t, M), r - 1), E("float%d" % c, M[r - 1]))
    for (r, k, c) in [(2, 2, 2), (2, 3, 2), (3, 2, 4), (3, 3, 3), (4, 4, 4), (2, 4, 3)]:
        A = mk(r, k, 1)
        B = mk(k, c, 3)
        f.eq("%s * %s" % (LM("float%dx%d" % (r, k), A), LM("float%dx%d" % (k, c), B)), EM("float%dx%d" % (r, c), mm(A, B)))
    f.eq("float2x3(float3(1.0, 2.0, 3.0), float3(4.0, 5.0, 6.0))", "float2x3(1, 2, 3, 4, 5, 6)")
    f.eq("float2x3(1.0, 2.0, 3.0, 4.0, 5.0, 6.0)[1]", "float3(4, 5, 6)")
    f.eq("float2x3(1.0, 2.0, 3.0, 4.0, 5.0, 6.0)[0][2]", "3")
    f.eq("float2x3(1.0, 2.0, 3.0, 4.0, 5.0, 6.0) * float3(1.0, 1.0, 1.0)", "float2(6, 15)")
    f.eq("float2(1.0, 1.0) * float2x3(1.0, 2.0, 3.0, 4.0, 5.0, 6.0)", "float3(5, 7, 9)")
    f.eq("float2x2(1.0, 2.0, 3.0, 4.0) + float2x2(0.5, 0.5, 0.5, 0.5)", "float2x2(1.5, 2.5, 3.5, 4.5)")
    f.eq("float2x2(1.0, 2.0, 3.0, 4.0) - float2x2(1.0, 1.0, 1.0, 1.0)", "float2x2(0, 1, 2, 3)")
    f.eq("float2x2(1.0, 2.0, 3.0, 4.0) * 2.0", "float2x2(2, 4, 6, 8)")
    f.eq("2.0 * float3x2(1.0, 2.0, 3.0, 4.0, 5.0, 6.0)", "float3x2(2, 4, 6, 8, 10, 12)")
    f.eq("float2x2(1.0, 2.0, 3.0, 4.0) / 2.0", "float2x2(0.5, 1, 1.5, 2)")
    f.eq("transpose(float2x3(1.0, 2.0, 3.0, 4.0, 5.0, 6.0)) * float2(1.0, 1.0)", "float3(5, 7, 9)")
    f.decl("""float3x3 m_ident() { float3x3 m = float3x3(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0); m[0][0] = 1.0; m[1][1] = 1.0; m[2][2] = 1.0; return m; }
float2x2 m_setrow() { float2x2 m = float2x2(1.0, 2.0, 3.0, 4.0); m[1] = float2(7.0, 8.0); return m; }
float m_elem(int i, int j) { float3x3 m = float3x3(1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0); return m[i][j]; }
float2x2 m_mulassign() { float2x2 m = float2x2(1.0, 2.0, 3.0, 4.0); m *= 3.0; return m; }""")
    f.eq("m_ident()", "float3x3(1, 0, 0, 0, 1, 0, 0, 0, 1)")
    f.eq("m_ident() * float3(2.0, -3.0, 4.0)", "float3(2, -3, 4)")
    f.eq("m_setrow()", "float2x2(1, 2, 7, 8)")
    f.eq("m_elem(2, 0)", "7")
    f.eq("m_elem(1, 2)", "6")
    f.eq("m_mulassign()", "float2x2(3, 6, 9, 12)")
    f.eq("half2x2(1.0, 2.0, 3.0, 4.0) * half2(1.0, 1.0)", "half2(3, 7)")
    f.eq("double2x2(1.0, 2.0, 3.0, 4.0) * double2x2(1.0, 0.0, 0.0, 1.0)", "double2x2(1, 2, 3, 4)")


# ==========================================================================
# control/
# ==========================================================================

def gen_control():
    f = Conf("control", "if_else", "if / else, else-if chains, nested ifs, ?: (dialect 4).")
    f.decl("""int classify(float x) { if (x < 0.0) return -1; else if (x == 0.0) return 0; else return 1; }
int nested(int a, int b) { int r = 0; if (a > 0) { if (b > 0) r = 1; else r = 2; } else { r = 3; } return r; }
float tern(float x) { return x > 1.0 ? x * 2.0 : (x < -1.0 ? -x : 0.0); }
int nan_branch(float x) { if (x < 0.0) return 1; if (x >= 0.0) return 2; return 3; }""")
    for x, r in [(-2.0, -1), (0.0, 0), (-0.0, 0), (3.0, 1), (NAN, 1)]:
        f.eq("classify(%s)" % lit(x), str(r))
    for a, b, r in [(1, 1, 1), (1, -1, 2), (-1, 1, 3), (0, 0, 3)]:
        f.eq("nested(%d, %d)" % (a, b), str(r))
    for x, r in [(3.0, 6.0), (-3.0, 3.0), (0.5, 0.0)]:
        f.eq("tern(%s)" % lit(x), fmt(r))
    f.eq("nan_branch((0.0/0.0))", "3")
    f.eq("nan_branch(-0.0)", "2")

    f = Conf("control", "loops", "for / while / do-while, break, continue, nested loops (dialect 4).")
    f.decl("""int sum_to(int n) { int s = 0; for (int i = 1; i <= n; i++) s += i; return s; }
int while_pow2(int n) { int p = 1; while (p < n) p = p * 2; return p; }
int do_once(int n) { int c = 0; do { c++; } while (c < n); return c; }
int first_div(int n) { int r = -1; for (int i = 2; i < n; i++) { if (n % i == 0) { r = i; break; } } return r; }
int sum_odd(int n) { int s = 0; for (int i = 0; i < n; i++) { if (i % 2 == 0) continue; s += i; } return s; }
int nested_break(int n) { int c = 0; for (int i = 0; i < n; i++) { for (int j = 0; j < n; j++) { if (j > i) break; c++; } } return c; }
float fsum(int n) { float s = 0.0; int i = 0; while (true) { if (i >= n) break; s += 0.5; i++; } return s; }
int while_continue(int n) { int i = 0; int s = 0; while (i < n) { i++; if (i == 3) continue; s += i; } return s; }
int do_continue(int n) { int i = 0; int s = 0; do { i++; if (i % 2 == 1) continue; s += i; } while (i < n); return s; }
int count_down(int n) { int c = 0; for (int i = n; i > 0; i -= 2) c++; return c; }
int two_decl(int n) { int s = 0; for (int i = 0, j = 10; i < n; i++) { s += i * j; j--; } return s; }""")
    for n in [0, 1, 10, 100]:
        f.eq("sum_to(%d)" % n, str(n * (n + 1) // 2))
    for n in [1, 5, 64, 1000]:
        p = 1
        while p < n:
            p *= 2
        f.eq("while_pow2(%d)" % n, str(p))
    for n in [0, 1, 5]:
        f.eq("do_once(%d)" % n, str(max(n, 1)))
    for n in [15, 49, 13]:
        r = next((i for i in range(2, n) if n % i == 0), -1)
        f.eq("first_div(%d)" % n, str(r))
    for n in [0, 10, 7]:
        f.eq("sum_odd(%d)" % n, str(sum(i for i in range(n) if i % 2)))
    for n in [0, 3, 5]:
        f.eq("nested_break(%d)" % n, str(n * (n + 1) // 2))
    f.eq("fsum(7)", "3.5")
    f.eq("while_continue(5)", str(1 + 2 + 4 + 5))
    f.eq("do_continue(6)", str(2 + 4 + 6))
    f.eq("do_continue(0)", "0")
    f.eq("count_down(9)", "5")
    f.eq("two_decl(4)", str(sum(i * (10 - i) for i in range(4))))

    f = Conf("control", "switch", "switch on int and enum: case labels, fall-through without break, default anywhere (dialect 4).")
    f.decl("""int sw(int i) { int r = 0; switch (i) { case 0: r += 1; case 1: r += 10; break; case 2: r += 100; break; default: r += 1000; } return r; }
int sw_default_first(int i) { int r = 0; switch (i) { default: r = -1; break; case 3: r = 3; break; case 4: r = 4; } return r; }
int sw_no_default(int i) { int r = 7; switch (i) { case 1: r = 1; break; case -5: r = -5; break; } return r; }
int sw_fall_default(int i) { int r = 0; switch (i) { case 1: r += 1; default: r += 2; case 9: r += 4; } return r; }
enum Shade { RED, GREEN = 5, BLUE };
int sw_enum(int k) { Shade s = RED; if (k == 1) s = GREEN; if (k == 2) s = BLUE; switch (s) { case RED: return 10; case GREEN: return 20; case BLUE: return 30; } return 0; }
int sw_loop(int n) { int s = 0; for (int i = 0; i < n; i++) { switch (i % 3) { case 0: continue; case 1: s += 1; break; default: s += 10; } s += 100; } return s; }""")
    def sw(i):
        r = 0
        if i == 0:
            r += 1
        if i in (0, 1):
            return r + 10
        if i == 2:
            return 100
        return 1000
    for i in [0, 1, 2, 3, -1]:
        f.eq("sw(%d)" % i, str(sw(i)))
    for i, r in [(3, 3), (4, 4), (5, -1)]:
        f.eq("sw_default_first(%d)" % i, str(r))
    for i, r in [(1, 1), (-5, -5), (2, 7)]:
        f.eq("sw_no_default(%d)" % i, str(r))
    for i, r in [(1, 7), (9, 4), (0, 6)]:
        f.eq("sw_fall_default(%d)" % i, str(r))
    for k, r in [(0, 10), (1, 20), (2, 30)]:
        f.eq("sw_enum(%d)" % k, str(r))
    def swl(n):
        s = 0
        for i in range(n):
            m = i % 3
            if m == 0:
                continue
            s += 1 if m == 1 else 10
            s += 100
        return s
    for n in [0, 3, 7]:
        f.eq("sw_loop(%d)" % n, str(swl(n)))

    f = Conf("control", "params", "Parameter modes in (default, a copy), out, inout (dialect 4), incl. vectors and arrays.")
    f.decl("""void set_out(out float a, out int b) { a = 1.5; b = -3; }
void twice(inout float x) { x = x * 2.0; }
void swap(inout float3 a, inout float3 b) { float3 t = a; a = b; b = t; }
float in_copy(float x) { x = x + 100.0; return x; }
float use_out() { float a; int b; set_out(a, b); return a + b; }
float use_inout(float x) { float y = x; twice(y); twice(y); return y; }
float3 use_swap() { float3 a = float3(1.0, 2.0, 3.0); float3 b = float3(4.0, 5.0, 6.0); swap(a, b); return a - b; }
float caller_unchanged(float x) { float y = x; float z = in_copy(y); return y; }
void fill(out float a[3]) { a[0] = 1.0; a[1] = 2.0; a[2] = 4.0; }
float use_fill() { float a[3]; fill(a); return a[0] + a[1] + a[2]; }
float sum_arr(float a[]) { float s = 0.0; for (int i = 0; i < 4; i++) s += a[i]; return s; }
float use_sum_arr() { float a[4]; a[0] = 1.0; a[1] = 2.0; a[2] = 3.0; a[3] = 4.0; return sum_arr(a); }
void inc_arr(inout int a[2]) { a[0] += 1; a[1] += 2; }
int use_inc_arr() { int a[2]; a[0] = 10; a[1] = 20; inc_arr(a); return a[0] * 100 + a[1]; }
void set_swz(out float2 p) { p = float2(3.0, 4.0); }
float4 use_swz() { float4 v = float4(0.0); float2 t; set_swz(t); v.zw = t; return v; }""")
    f.eq("use_out()", "-1.5")
    f.eq("use_inout(1.5)", "6")
    f.eq("use_swap()", "float3(3, 3, 3)")
    f.eq("in_copy(1.0)", "101")
    f.eq("caller_unchanged(2.0)", "2")
    f.eq("use_fill()", "7")
    f.eq("use_sum_arr()", "10")
    f.eq("use_inc_arr()", "1122")
    f.eq("use_swz()", "float4(0, 0, 3, 4)")

    f = Conf("control", "arrays", "Arrays: out-of-bounds read gives zero, out-of-bounds write is dropped (dialect 10);",
             "indices are runtime values so the accesses are not rejected at compile time.")
    f.decl("""float oob_read(int i) { float a[3]; a[0] = 1.0; a[1] = 2.0; a[2] = 3.0; return a[i]; }
int oob_read_int(int i) { int a[2]; a[0] = 7; a[1] = 8; return a[i]; }
float3 oob_read_vec(int i) { float3 a[2]; a[0] = float3(1.0); a[1] = float3(2.0); return a[i]; }
float oob_write(int i) { float before = 10.0; float a[3]; float after = 20.0; a[0] = 1.0; a[1] = 2.0; a[2] = 4.0; a[i] = 100.0; return a[0] + a[1] + a[2] + before + after; }
float arr_loop() { float a[5]; for (int i = 0; i < 5; i++) a[i] = i * 0.5; float s = 0.0; for (int i = 0; i < 5; i++) s += a[i]; return s; }
float arr_of_vec() { float2 a[2]; a[0] = float2(1.0, 2.0); a[1] = a[0].yx; return a[1].x * 10.0 + a[1].y; }
float arr_copy(int i) { float a[2]; a[0] = 1.0; a[1] = 2.0; float b[2] = a; b[0] = 5.0; return a[0] * 10.0 + b[i]; }""")
    for i, r in [(0, 1.0), (2, 3.0), (3, 0.0), (-1, 0.0), (1000000, 0.0), (-2147483647, 0.0)]:
        f.eq("oob_read(%s)" % ilit(i), fmt(r))
    for i, r in [(1, 8), (2, 0), (-1, 0)]:
        f.eq("oob_read_int(%d)" % i, str(r))
    f.eq("oob_read_vec(1)", "float3(2, 2, 2)")
    f.eq("oob_read_vec(5)", "float3(0, 0, 0)")
    for i, r in [(1, 1.0 + 100.0 + 4.0 + 30.0), (3, 37.0), (-1, 37.0), (100, 37.0)]:
        f.eq("oob_write(%d)" % i, fmt(r))
    f.eq("arr_loop()", "5")
    f.eq("arr_of_vec()", "21")
    f.eq("arr_copy(0)", "15")
    f.eq("arr_copy(1)", "12")

    f = Conf("control", "locals", "Local variables without an initialiser start at zero (dialect 10); several declarators; scopes.")
    f.decl("""float z_float() { float x; return x; }
int z_int() { int n; return n; }
float3 z_vec() { float3 v; return v; }
bool z_bool() { bool b; return b; }
Color z_color() { Color c; return c; }
float z_arr(int i) { float a[4]; return a[i]; }
float2x2 z_mat() { float2x2 m; return m; }
int z_loop() { int s = 0; for (int i = 0; i < 3; i++) { int t; s += t; t = 5; } return s; }
int multi_decl() { int a = 1, b, c = 3; return a + b + c; }
int shadow() { int x = 1; { int x = 2; x = x + 1; } return x; }
Spectrum z_spec() { Spectrum s; return s; }""")
    f.eq("z_float()", "0")
    f.eq("z_int()", "0")
    f.eq("z_vec()", "float3(0, 0, 0)")
    f.eq("z_bool()", "false")
    f.eq("z_color()", "Color(0, 0, 0, 0)")
    f.eq("z_arr(2)", "0")
    f.eq("z_mat()", "float2x2(0, 0, 0, 0)")
    f.eq("z_loop()", "0")
    f.eq("multi_decl()", "4")
    f.eq("shadow()", "1")
    f.eq("z_spec()", "Spectrum(0)")

    f = Conf("control", "structs", "struct declarations, member access and assignment, structs as parameters / results, nested structs.")
    f.decl("""struct S { float x; int n; };
struct T { S inner; float3 v; };
S make_s(float x, int n) { S s; s.x = x; s.n = n; return s; }
float s_sum(S s) { return s.x + s.n; }
void bump_s(inout S s) { s.n = s.n + 1; s.x = s.x * 2.0; }
float use_bump() { S s = make_s(1.5, 2); bump_s(s); return s_sum(s); }
float nested_t() { T t; t.inner = make_s(0.5, 3); t.v = float3(1.0, 2.0, 3.0); t.inner.x += t.v.z; return t.inner.x * 10.0 + t.inner.n; }
int s_zero() { S s; return s.n; }
float s_copy() { S a = make_s(1.0, 1); S b = a; b.x = 9.0; return a.x; }
float s_array() { S arr[2]; arr[0] = make_s(1.0, 2); arr[1] = make_s(3.0, 4); return arr[0].x + arr[1].n; }""")
    f.eq("make_s(2.5, 4).x", "2.5")
    f.eq("make_s(2.5, 4).n", "4")
    f.eq("s_sum(make_s(0.5, -3))", "-2.5")
    f.eq("use_bump()", "6")
    f.eq("nested_t()", "38")
    f.eq("s_zero()", "0")
    f.eq("s_copy()", "1")
    f.eq("s_array()", "5")

    f = Conf("control", "enums_consts", "enum values are ints (implicit numbering continues after an explicit value); global const values.")
    f.decl("""enum E { A, B = 5, C, D = -2, F };
const float K = 2.0;
const int N = 7;
const float3 UP = float3(0.0, 0.0, 1.0);
const float HALF_K = K * 0.5;
int e_pass(E e) { return e; }
float scale(float x) { return x * K; }""")
    for name, v in [("A", 0), ("B", 5), ("C", 6), ("D", -2), ("F", -1)]:
        f.eq("int(%s)" % name, str(v))
    f.eq("C + 0", "6")
    f.eq("B * 2", "10")
    f.eq("e_pass(C)", "6")
    f.eq("A == A", "true")
    f.eq("B != C", "true")
    f.eq("K * 3.0", "6")
    f.eq("N / 2", "3")
    f.eq("UP.z", "1")
    f.eq("UP", "float3(0, 0, 1)")
    f.eq("HALF_K", "1")
    f.eq("scale(1.25)", "2.5")


# ==========================================================================
# driver
# ==========================================================================

README = """# MetaSL conformance data

Generated by `gen.py` (Python 3.11, standard library only). Do not edit the `.msl`
files by hand: change the generator and run `python3 tests/conformance/gen.py`
(deterministic; running it twice changes nothing).

Expected values are computed independently of the compiler, from the formulas of
`metasl-stdlib-1.2.2.txt` and the project dialect (`metasl-dialect.md`): exactly
rounded operations are emulated in float32 (float64 / exact rationals, rounded to
float32 after every operation, in the order the pinned formula is written);
transcendentals are computed in float64 and rounded once.

## Areas

- `math/` - every math builtin and overload family (scalar, float2..4, Color3, Color,
  Spectrum, int forms, the mixed clamp/fmod/lerp/pow/smoothstep forms, is_nan/is_finite
  aliases, modf/sincos through helpers, transpose of float/half/double matrices).
- `geometric/` - dot, length, distance, normalize, cross, faceforward, reflect, refract,
  rotate_basis, transform_to_local / transform_from_local.
- `spectrum/` - only what is exact without colour tables: constant spectra,
  eval_at_wavelength / max/min_value(_wavelength) of constant spectra, luminance of
  Color3 / Color (and of constant spectra, ulp 2), Spectrum arithmetic.
- `bsdf/` - Bsdf_components flags, bsdf_invalid_sample, bsdf_check_type,
  bsdf_component_sum, bsdf_choose_component (dialect section 7).
- `operators/` - arithmetic, comparisons, logical (incl. `^^`), bitwise/shift, `%` on
  floats, dialect section 10 integer rules, conversions, broadcast, swizzles and write
  masks, constructors, matrices.
- `control/` - if/else, loops, switch, parameter modes, arrays (out-of-bounds rules),
  zero-initialised locals, structs, enums, global consts.

Out of scope here: the texture functions `tex1D tex2D tex3D texCUBE` (they need a
runtime texture binding) and `ddx` / `ddy` (they need a 2x2 quad or state
differentials). They are to be tested by harnesses that provide those.

## File format

```
// <free text description of the formula checked>
float twice(float x) { return x * 2.0; }     // ordinary MetaSL global declarations, anywhere
// run: smoothstep(0.0, 1.0, 0.5) == 0.5
// run: sin(1.0) ~= 0.84147096 ulp 2
// run: sin(3.1415927) ~= -8.742278e-8 abs 1e-6
```

- One check per `// run:` line: `EXPR == EXPECTED`, `EXPR ~= EXPECTED ulp N` or
  `EXPR ~= EXPECTED abs E`. The separator is the **last** ` == ` / ` ~= ` on the line;
  an EXPR that itself contains a comparison is wrapped in parentheses.
- EXPR is a MetaSL expression evaluated in the scope of the file's global declarations
  (functions, consts, structs, enums). Float literals in EXPR are float32; NaN and inf
  operands are written `(0.0/0.0)`, `(1.0/0.0)`, `(-1.0/0.0)`, negative zero `-0.0`,
  INT_MIN `(-2147483647 - 1)`.
- EXPECTED is a value in constructor syntax: scalars bare (`0.25`, `7`, `-3`, `true`,
  `NaN`, `inf`, `-inf`, `-0`); floats use the shortest decimal that reads back to the same
  float32, integral floats without `.0`, exponents as `1e30` / `8.742278e-8`; vectors
  `float3(1, 0.5, -2)`, `int2(3, -1)`, `bool3(true, false, true)`, `Color(1, 0, 0, 1)`,
  `Color3(...)`, matrices row-major `float2x3(1, 2, 3, 4, 5, 6)` (also `half..`, `double..`),
  `Spectrum(0.5)` for a constant spectrum, arrays `float[3](1, 2, 3)`.
  `Bsdf_components` results are compared as `int(...)`.
- `==` is exact: floats bit-exact except that every NaN equals every NaN, and `-0` is
  distinct from `0`. `ulp N` allows N units in the last place per component (float32);
  `abs E` allows an absolute difference E per component. Tolerances are only used with
  finite expected components; NaN / inf / zero results are always written with `==`.
"""


def main():
    gen_math()
    gen_geometric()
    gen_spectrum()
    gen_bsdf()
    gen_operators()
    gen_control()
    names = set()
    for f in FILES:
        assert (f.area, f.name) not in names, f.name
        names.add((f.area, f.name))
    # self-check: every seed builtin (textures and derivatives excepted) is called by some run line
    seed = ("abs acos all any asin atan atan2 bsdf_check_type bsdf_choose_component bsdf_component_sum "
            "bsdf_invalid_sample ceil clamp cos cross degrees distance dot eval_at_wavelength exp exp2 faceforward "
            "floor fmod frac isfinite isnan is_finite is_nan length lerp log log10 log2 luminance max max_value "
            "max_value_wavelength min min_value min_value_wavelength modf normalize pow radians reflect refract "
            "rotate_basis round rsqrt saturate sign sin sincos smoothstep sqrt step tan transform_from_local "
            "transform_to_local transpose").split()
    alltext = "\n".join(f.text() for f in FILES)
    runs = "\n".join(l for f in FILES for l in f.lines if l.startswith("// run:"))
    for name in seed:
        pat = re.compile(r"\b%s\(" % name)
        assert pat.search(runs) or (pat.search(alltext) and name in ("modf", "sincos", "rotate_basis",
               "bsdf_invalid_sample", "bsdf_component_sum", "bsdf_choose_component")), "no test for " + name
    for area in AREAS:
        d = os.path.join(ROOT, area)
        os.makedirs(d, exist_ok=True)
        for fn in os.listdir(d):
            if fn.endswith(".msl") and (area, fn[:-4]) not in names:
                os.remove(os.path.join(d, fn))
    for f in FILES:
        text = f.text()
        p = f.path()
        old = open(p).read() if os.path.exists(p) else None
        if old != text:
            with open(p, "w") as fh:
                fh.write(text)
    rd = os.path.join(ROOT, "README.md")
    if not os.path.exists(rd) or open(rd).read() != README:
        with open(rd, "w") as fh:
            fh.write(README)
    total = {}
    for f in FILES:
        total[f.area] = total.get(f.area, 0) + f.nruns
    for a in AREAS:
        print("%-10s %4d run lines" % (a, total.get(a, 0)))
    print("%-10s %4d run lines in %d files" % ("total", sum(total.values()), len(FILES)))


if __name__ == "__main__":
    main()
