"""The paper's control law compiled: one call per control period for a batch of rows.

:class:`~tendon_gym.agents.controllers.baseline.BaselineController` runs its law here
(numba, row by row, in float64): a residual policy's training calls it at every control
period of every env, where the same law as ~40 NumPy operations on columns cost more than
the physics below it. The steps and their symbols are the baseline module's docstring's.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numba import njit

from tendon_gym.core.dynamics import colocated_estimate
from tendon_gym.core.geometry import joint_shape
from tendon_gym.core.jit import JIT, SOURCES, key_by_sources
from tendon_gym.core.layout import (
    O_ENCE,
    O_ENCE_RATE,
    O_ENCF,
    O_ENCF_RATE,
    O_FE,
    O_FF,
    O_POT,
    O_POT_RATE,
    O_REF,
    O_REF_RATE,
    W_STRIDE,
    P,
)

#: the compiled law's cache entries are keyed by this folder's sources and the core's
#: (whose functions it calls and inlines)
key_by_sources(Path(__file__).parent, SOURCES)

#: the law's constants, in this order (:func:`constants` packs them)
NAMES = ("dt", "drive_radius", "volts_per_unit", "a_joint", "a_motor", "stiffness",
         "velocity", "torque", "bias_tension", "tension_p", "tension_i", "integral_limit",
         "motor_damping", "accel_feedforward")
(C_DT, C_RA, C_VPU, C_AJ, C_AM, C_KS, C_KV, C_KT, C_FB, C_KF, C_KI, C_LIM, C_D,
 C_JFF) = range(len(NAMES))
#: per-row state: filtered joint speed, motor speeds, two tension integrals, the last
#: reference rate and whether there is one (tracking form)
_W, _WMF, _WME, _IF, _IE, _WREF, _HAS_WREF = range(7)
N_STATE = 7
_RJ = P["RJ"] * W_STRIDE


def constants(values: dict[str, float]) -> np.ndarray:
    """The constants array of the law from ``values`` (every name of :data:`NAMES`: the
    gains by their :class:`BaselineGains` names, and the plant's and filters' own)."""
    return np.array([float(values[k]) for k in NAMES])


@njit(**JIT)
def control_rows(obs: np.ndarray, st: np.ndarray, offset: np.ndarray, c: np.ndarray,
                 w: np.ndarray, noncolocated: bool, tracking: bool,
                 out: np.ndarray) -> None:
    """One control period of rows ``obs`` (n, 12): the actions (n, 2) into ``out`` (clipped
    to [-1, 1]) and the new state into ``st`` (n, 7), in place. ``offset`` (n, 2) N is
    added to the tension set-points (kept ≥ 0); ``w`` is the plant's lane block (the
    joint pulley's declared shape, the colocated estimate's constants)."""
    lim = c[C_LIM] / c[C_KI] if c[C_KI] > 0 else 0.0
    for i in range(obs.shape[0]):
        if noncolocated:
            theta = np.float64(obs[i, O_POT])
            w_meas = np.float64(obs[i, O_POT_RATE])
        else:
            theta = colocated_estimate(obs[i, O_ENCF], obs[i, O_ENCE], obs[i, O_FF],
                                       obs[i, O_FE], w, 0)
        arm = w[_RJ] * joint_shape(theta, w, 0)[1]  # r(θ): r_j for a round pulley
        if not noncolocated:
            w_meas = c[C_RA] * (obs[i, O_ENCF_RATE] - obs[i, O_ENCE_RATE]) / (2.0 * arm)
        st[i, _W] += c[C_AJ] * (w_meas - st[i, _W])
        st[i, _WMF] += c[C_AM] * (obs[i, O_ENCF_RATE] - st[i, _WMF])
        st[i, _WME] += c[C_AM] * (obs[i, O_ENCE_RATE] - st[i, _WME])

        t_d = c[C_KS] * (obs[i, O_REF] - theta) - c[C_KV] * st[i, _W]
        if tracking:
            w_ref = np.float64(obs[i, O_REF_RATE])
            accel = (w_ref - st[i, _WREF]) / c[C_DT] if st[i, _HAS_WREF] > 0 else 0.0
            t_d += c[C_KV] * w_ref + c[C_JFF] * accel
            st[i, _WREF] = w_ref
            st[i, _HAS_WREF] = 1.0
        t_hat = arm * (obs[i, O_FF] - obs[i, O_FE])
        t_c = t_d + c[C_KT] * (t_d - t_hat)
        f_star_f = max(c[C_FB] + max(t_c, 0.0) / arm + offset[i, 0], 0.0)
        f_star_e = max(c[C_FB] + max(-t_c, 0.0) / arm + offset[i, 1], 0.0)
        # common-mode motor speed = tendon stretch rate / r_a: damps the tension loop
        # without damping the joint motion the differential mode carries
        stretch_rate = 0.5 * (st[i, _WMF] + st[i, _WME])
        for k in range(2):
            f_star = f_star_f if k == 0 else f_star_e
            err = f_star - (obs[i, O_FF] if k == 0 else obs[i, O_FE])
            col = _IF if k == 0 else _IE
            st[i, col] = min(max(st[i, col] + err * c[C_DT], -lim), lim)
            f_cmd = f_star + c[C_KF] * err + c[C_KI] * st[i, col]
            torque = c[C_RA] * f_cmd - c[C_D] * stretch_rate
            out[i, k] = min(max(torque * c[C_VPU], -1.0), 1.0)
