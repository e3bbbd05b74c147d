"""The golden vectors' ``eval`` values, computed exactly: the same numbers on every CPU.

numpy's sin/cos/expm1 and BLAS's matrix products take different SIMD paths on different CPUs and
may differ in the last bit, so float64 text written from them changes with the machine that
generated it. Here nothing depends on the hardware:

- ``x``: the features of spec section 10 of the angles (the float64 values of the JSON numbers),
  computed in 60-digit decimal arithmetic and rounded once, to nearest, to float32;
- ``y``: the network on those float32 features with the float32 weights, in exact rational
  arithmetic (no rounding inside the sums), rounded once to float64;
- ``f_r``: ``expm1`` applied four times to ``0.15 * y`` (exact y), in 60-digit decimal arithmetic,
  rounded once to float64; 0 below the horizon (decided exactly, too).

So each value is the correctly rounded result of the spec's definition, which a float32
implementation reproduces within the tolerance of spec section 16.
"""

from __future__ import annotations

from decimal import Decimal, localcontext
from fractions import Fraction

import numpy as np

DIGITS = 60

# What a conforming float32 reader must meet against these values (spec section 16): the
# difference d = |got - expected| must satisfy d <= rel * |expected| + abs for each quantity.
# x: one rounding of a value in [-1, 1]; y: float32 sums in any order over up to 33 terms;
# f_r: expm1 four times multiplies y's relative error by d(ln f_r)/dy (1.4 near f_r = 0.2).
READER_TOLERANCE = {
    "x": {"rel": 0.0, "abs": 1e-6},
    "y": {"rel": 1e-5, "abs": 1e-5},
    "f_r": {"rel": 1e-4, "abs": 1e-6},
}

# pi to 70 significant digits
PI = Decimal("3.141592653589793238462643383279502884197169399375105820974944592307816")
OUTPUT_SCALE = Decimal("0.15")


def _sin_cos(a: Decimal) -> tuple[Decimal, Decimal]:
    """Taylor series; the eval angles are below 4 in magnitude, where it converges quickly."""
    s, c = Decimal(0), Decimal(0)
    term = Decimal(1)  # a^k / k!
    k = 0
    eps = Decimal(10) ** -(DIGITS + 5)
    while True:
        r = k % 4
        if r == 0:
            c += term
        elif r == 1:
            s += term
        elif r == 2:
            c -= term
        else:
            s -= term
        k += 1
        term = term * a / k
        if abs(term) < eps and k > 2:
            return s, c


def _round_float32(v: Decimal) -> float:
    """Round-to-nearest-even from a decimal to float32 (one rounding, not via float64)."""
    f = np.float32(float(v))  # within one float32 step of the answer
    cands = [np.nextafter(f, np.float32(-np.inf)), f, np.nextafter(f, np.float32(np.inf))]
    best = min(cands, key=lambda c: (abs(Decimal(float(c)) - v), int(c.view(np.uint32)) & 1))
    return float(best)


def _to_decimal(q: Fraction) -> Decimal:
    return Decimal(q.numerator) / Decimal(q.denominator)


def features(theta_h: float, theta_d: float, phi_d: float) -> tuple[list[float], bool]:
    """-> (x rounded to float32, above the horizon) of one angle triple."""
    with localcontext() as ctx:
        ctx.prec = DIGITS
        th, td, pd = (Decimal(float(a)) for a in (theta_h, theta_d, phi_d))
        half_pi = PI / 2
        s2, c2 = _sin_cos(2 * pd)
        x = [max(th, Decimal(0)) / half_pi, td / half_pi, s2, c2]
        x[0] = x[0].sqrt()
        sh, ch = _sin_cos(th)
        sd, cd = _sin_cos(td)
        _, cp = _sin_cos(pd)
        a, b = ch * cd, sh * sd * cp
        above = (a - b > 0) and (a + b > 0)  # cos theta_i > 0 and cos theta_o > 0
        return [_round_float32(v) for v in x], above


def network(layers, x: list[float], last_relu: bool = True) -> list[Fraction]:
    """Dense layers with ReLU after each, exactly (float32 inputs and weights are exact rationals);
    ``last_relu=False``: none after the last layer (a latent entry's residual network)."""
    h = [Fraction(v) for v in x]
    for n, (W, b) in enumerate(layers):
        W = np.asarray(W, np.float32)
        b = np.asarray(b, np.float32)
        out = []
        for j in range(W.shape[1]):
            acc = Fraction(float(b[j])) + sum(Fraction(float(W[i, j])) * h[i] for i in range(W.shape[0]))
            out.append(max(acc, Fraction(0)) if last_relu or n < len(layers) - 1 else acc)
        h = out
    return h


def unmap(y: Fraction) -> float:
    with localcontext() as ctx:
        ctx.prec = DIGITS
        v = OUTPUT_SCALE * _to_decimal(y)
        for _ in range(4):
            v = v.exp() - 1
        return float(v)


def eval_at(layers, angles) -> dict:
    """The ``eval`` object of a golden mainNet vector: x, y and f_r at each angle triple."""
    xs, ys, fs = [], [], []
    for th, td, pd in angles:
        x, above = features(th, td, pd)
        y = network(layers, x)
        xs.append(x)
        ys.append([float(v) for v in y])
        fs.append([unmap(v) if above else 0.0 for v in y])
    return {"angles": [list(a) for a in angles], "x": xs, "y": ys, "f_r": fs}


def residual_eval_at(layers, angles) -> dict:
    """The ``eval`` object of a golden residual network: x and its output r (no last ReLU)."""
    xs, rs = [], []
    for th, td, pd in angles:
        x, _ = features(th, td, pd)
        xs.append(x)
        rs.append([float(v) for v in network(layers, x, last_relu=False)])
    return {"angles": [list(a) for a in angles], "x": xs, "r": rs}
