"""Elementary functions in plain arithmetic, for the physics' SIMD loops.

A ``math.tanh``, ``math.sin`` or ``math.exp`` inside the loop over the envs of a lane
block compiles to a call into libm per env: the compiler cannot vectorise across it, and
the loop runs one env at a time (a ``math.sin`` there once cost 40 % of the vector env's
throughput, silently). The functions here use only +, ×, ÷, fabs, copysign, floor and
selects, which the compiler turns into SIMD instructions, to close to double precision on
the stated ranges. ``tests/test_simd.py`` holds them to libm and fails when the compiled
physics calls a libm function or stops vectorising.

Use them (not ``math.*``) in any code the physics loop reaches (:mod:`tendon_gym.core.dynamics`).
"""

from __future__ import annotations

import math

from numba import njit

from tendon_gym.core.jit import JIT

SIMD_JIT = {**JIT, "fastmath": {"contract"}, "inline": "always"}

# Taylor coefficients 1/k! of e^u, k = 13 … 3, for |u| ≤ 0.3125
_E13 = 1.0 / 6227020800.0
_E12 = 1.0 / 479001600.0
_E11 = 1.0 / 39916800.0
_E10 = 1.0 / 3628800.0
_E9 = 1.0 / 362880.0
_E8 = 1.0 / 40320.0
_E7 = 1.0 / 5040.0
_E6 = 1.0 / 720.0
_E5 = 1.0 / 120.0
_E4 = 1.0 / 24.0
_E3 = 1.0 / 6.0

#: the range :func:`exp_` is accurate on (the argument is clamped to it)
EXP_RANGE = 40.0


@njit(**SIMD_JIT)
def _exp_small(u: float) -> float:
    """e^u for |u| ≤ 0.3125: degree-13 Taylor polynomial (Horner)."""
    return 1.0 + u * (1.0 + u * (0.5 + u * (_E3 + u * (_E4 + u * (_E5 + u * (_E6 + u * (
        _E7 + u * (_E8 + u * (_E9 + u * (_E10 + u * (_E11 + u * (_E12 + u * _E13))))))))))))


@njit(**SIMD_JIT)
def exp_(x: float) -> float:
    """e^x for |x| ≤ 40 (clamped there), relative error < 1e-13: (e^{x/128})^128 from
    the Taylor polynomial and seven squarings."""
    x = max(min(x, EXP_RANGE), -EXP_RANGE)
    e = _exp_small(x * 0.0078125)
    e = e * e
    e = e * e
    e = e * e
    e = e * e
    e = e * e
    e = e * e
    return e * e


@njit(**SIMD_JIT)
def tanh_(x: float) -> float:
    """tanh(x), |error| < 1e-13: e = e^{−2|x|} (|x| clamped to 20, where tanh is 1 in
    double precision), tanh|x| = (1 − e)/(1 + e), the sign copied."""
    e = exp_(-2.0 * min(abs(x), 20.0))
    return math.copysign((1.0 - e) / (1.0 + e), x)


# π/2 in two parts (Cody-Waite): the first has 33 significant bits, so k·_PIO2_HI is exact
# for |k| < 2^20
_PIO2_HI = 1.5707963267341256
_PIO2_LO = 6.077100506506192e-11
_TWO_OVER_PI = 0.6366197723675814
#: the range :func:`sin_cos` is accurate on
TRIG_RANGE = 1.0e5

# Taylor coefficients of sin r = r − r³/3! + … (to r^17) and cos r = 1 − r²/2! + … (to
# r^18), for |r| ≤ π/4
_S = (-1.0 / 6.0, 1.0 / 120.0, -1.0 / 5040.0, 1.0 / 362880.0, -1.0 / 39916800.0,
      1.0 / 6227020800.0, -1.0 / 1307674368000.0, 1.0 / 355687428096000.0)
_C = (-0.5, 1.0 / 24.0, -1.0 / 720.0, 1.0 / 40320.0, -1.0 / 3628800.0, 1.0 / 479001600.0,
      -1.0 / 87178291200.0, 1.0 / 20922789888000.0, -1.0 / 6402373705728000.0)
_S1, _S2, _S3, _S4, _S5, _S6, _S7, _S8 = _S
_C1, _C2, _C3, _C4, _C5, _C6, _C7, _C8, _C9 = _C


@njit(**SIMD_JIT)
def sin_cos(x: float) -> tuple[float, float]:
    """(sin x, cos x) for |x| ≤ 1e5, |error| < 1e-14 (rounded, that is; beyond the range
    the reduction loses digits): x = k π/2 + r with |r| ≤ π/4, Taylor polynomials of
    sin r and cos r, then the quadrant k mod 4 by selects."""
    k = math.floor(x * _TWO_OVER_PI + 0.5)
    r = (x - k * _PIO2_HI) - k * _PIO2_LO
    r2 = r * r
    s = r + r * r2 * (_S1 + r2 * (_S2 + r2 * (_S3 + r2 * (_S4 + r2 * (_S5 + r2 * (
        _S6 + r2 * (_S7 + r2 * _S8)))))))
    c = 1.0 + r2 * (_C1 + r2 * (_C2 + r2 * (_C3 + r2 * (_C4 + r2 * (_C5 + r2 * (
        _C6 + r2 * (_C7 + r2 * (_C8 + r2 * _C9))))))))
    q = k - 4.0 * math.floor(k * 0.25)  # k mod 4 in {0, 1, 2, 3}
    sn = s if q == 0.0 else (c if q == 1.0 else (-s if q == 2.0 else -c))
    cs = c if q == 0.0 else (-s if q == 1.0 else (-c if q == 2.0 else s))
    return sn, cs
