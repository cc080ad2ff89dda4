"""The SIMD-safe functions (tendon_gym/core/simd_math.py) and a guard on the compiled physics:
it must not call libm and must stay vectorised."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from numba import njit

from tendon_gym.core import dynamics
from tendon_gym.core.kernel import lane_blocks
from tendon_gym.core.simd_math import exp_, sin_cos, tanh_

pytestmark = pytest.mark.fast  # make check

#: libm functions a physics loop must not call (each a call per env, no SIMD)
LIBM = ("sin", "cos", "tan", "exp", "exp2", "expm1", "log", "log1p", "log2", "log10",
        "pow", "sinh", "cosh", "tanh", "asin", "acos", "atan", "atan2", "fmod", "cbrt")


def test_tanh_matches_libm():
    xs = np.concatenate([np.linspace(-25, 25, 20001), np.geomspace(1e-12, 30, 2000)])
    xs = np.concatenate([xs, -xs])
    err = max(abs(tanh_(float(x)) - math.tanh(x)) for x in xs)
    assert err < 1e-13
    assert tanh_(0.0) == 0.0 and tanh_(40.0) == 1.0 and tanh_(-40.0) == -1.0


def test_exp_matches_libm_on_its_range():
    xs = np.linspace(-40, 40, 40001)
    rel = max(abs(exp_(float(x)) / math.exp(x) - 1.0) for x in xs)
    assert rel < 1e-13
    assert exp_(0.0) == 1.0 and exp_(100.0) == exp_(40.0)  # clamped


def test_sin_cos_match_libm_on_their_range():
    xs = np.concatenate([np.linspace(-20, 20, 40001), np.linspace(-1e5, 1e5, 20001)])
    s_err = max(abs(sin_cos(float(x))[0] - math.sin(x)) for x in xs)
    c_err = max(abs(sin_cos(float(x))[1] - math.cos(x)) for x in xs)
    assert s_err < 1e-14 and c_err < 1e-14
    assert sin_cos(0.0) == (0.0, 1.0)


def physics_asm() -> str:
    """Machine code of the lane physics (``advance_lanes``, its callees inlined, both
    path-friction variants), compiled afresh in this process (a cached function has no
    code to inspect)."""
    fresh = njit(**{**dynamics.PHYS_JIT, "cache": False})(dynamics.advance_lanes.py_func)
    fresh(lane_blocks(64)[0], 0)
    return fresh.inspect_asm(fresh.signatures[0])


def test_the_physics_calls_no_libm_function_and_stays_vectorised():
    asm = physics_asm()
    targets = set(re.findall(r"(?:movabsq\t\$|callq?\t)([A-Za-z_][\w.]*)", asm))
    libm = sorted(t for t in targets if t.rstrip("f") in LIBM or t.startswith("llvm.sin")
                  or t.startswith("llvm.cos") or t.startswith("llvm.exp"))
    assert not libm, f"the physics loop calls libm: {libm}"
    packed = len(re.findall(r"\tv?\w+pd\t", asm))  # packed-double (SIMD) instructions
    scalar = len(re.findall(r"\tv?\w+sd\t", asm))  # scalar-double ones
    # measured: 10085 packed / 6853 scalar vectorised (1.47); a lag clip that broke the
    # vectorisation of the substep loop gave 3365 / 3774, the tension filter's substep as
    # a function LLVM did not inline 3967 / 3951 (each at half the vector speed)
    assert packed > 1.3 * scalar, f"{packed} packed vs {scalar} scalar instructions: " \
        "the physics loop no longer vectorises"
