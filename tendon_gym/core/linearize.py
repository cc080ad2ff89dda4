"""The plant linearised: Jacobians of the dynamics' one right-hand side
(:func:`~tendon_gym.core.dynamics.mech_derivative`) by central differences, at one
operating point (:func:`linearize`, the LQR's model) or at many in one compiled call
(:func:`jacobians`, the stability guard), and an independent hand-derived linearisation
(:func:`linear_matrices`) the tests hold them to."""

from __future__ import annotations

import numpy as np
from numba import njit

from tendon_gym.core.dynamics import mech_derivative
from tendon_gym.core.geometry import moment_arm, stretches
from tendon_gym.core.jit import JIT
from tendon_gym.core.layout import N_MECH, P_FMJ, P_HFMJ, pack_params


@njit(**JIT)
def jacobians(p: np.ndarray, xs: np.ndarray, currents: np.ndarray, eps: float) -> np.ndarray:
    """A (n, 6, 6) of ẋ = f(x, i) at each state ``xs[k]`` with currents ``currents[k]``
    by central differences of :func:`mech_derivative` (the one right-hand side), for the
    parameter row ``p``: the stability guard's many operating points in one call."""
    n = xs.shape[0]
    out = np.empty((n, N_MECH, N_MECH))
    for i in range(n):
        for k in range(N_MECH):
            dx = np.zeros(N_MECH)
            dx[k] = eps
            out[i, :, k] = (mech_derivative(xs[i] + dx, currents[i], p)
                            - mech_derivative(xs[i] - dx, currents[i], p)) / (2 * eps)
    return out


def linear_matrices(cfg, include_path_friction: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Linearisation ẋ = A x + B i of the mechanics with both tendons taut, motors
    slipping (Coulomb friction left out, current headroom inactive), input = motor
    currents [i_f, i_e] (A). Independent, hand-derived Jacobian of the equations above:
    a test oracle for :func:`linearize` (which differentiates the right-hand side itself).

    With ``include_path_friction`` the smoothed path friction adds K_fs / v_fs to the
    tendon damping (its slope at δ̇ = 0), which sets the stiffest mode for stability checks.
    """
    m, t, l = cfg.motor, cfg.tendon, cfg.link
    k, ra, rj = t.stiffness, t.drive_radius, float(moment_arm(0.0, cfg))  # r(0)
    b = t.damping + (t.path_friction / t.friction_velocity if include_path_friction else 0.0)
    g_f = np.array([k * ra, b * ra, 0.0, 0.0, -k * rj, -b * rj])
    g_e = np.array([0.0, 0.0, k * ra, b * ra, k * rj, b * rj])
    e = np.eye(6)
    a = np.zeros((6, 6))
    a[0] = e[1]
    a[1] = (-m.damping * e[1] - ra * g_f) / m.inertia
    a[2] = e[3]
    a[3] = (-m.damping * e[3] - ra * g_e) / m.inertia
    a[4] = e[5]
    a[5] = (rj * (g_f - g_e) - l.damping * e[5] - l.stiffness * e[4]) / l.inertia
    bmat = np.zeros((6, 2))
    bmat[1, 0] = bmat[3, 1] = m.torque_constant / m.inertia
    return a, bmat


def jacobian(p: np.ndarray, x: np.ndarray, current: np.ndarray,
             eps: float = 1e-7) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of ẋ = f(x, i) at (``x``, ``current``) by central differences of
    :func:`mech_derivative`, the plant's one right-hand side (the function the RK4 stages
    evaluate), for the parameter row ``p``."""
    a = np.empty((N_MECH, N_MECH))
    b = np.empty((N_MECH, 2))
    for k in range(N_MECH):
        dx = np.zeros(N_MECH)
        dx[k] = eps
        a[:, k] = (mech_derivative(x + dx, current, p) - mech_derivative(x - dx, current, p)) / (
            2 * eps)
    for k in range(2):
        di = np.zeros(2)
        di[k] = eps
        b[:, k] = (mech_derivative(x, current + di, p) - mech_derivative(x, current - di, p)) / (
            2 * eps)
    return a, b


def linearize(cfg, x: np.ndarray | None = None, current: np.ndarray | None = None,
              eps: float = 1e-7) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of ẋ = f(x, i) about an operating point, from the plant's right-hand side
    (:func:`jacobian`; Coulomb friction left out: it has no derivative at rest; the
    smoothed path friction's slope K_fs / v_fs at δ̇ = 0 is in). Also what
    :func:`tendon_gym.core.config.check_stability` bounds.

    ``x`` (6,) defaults to rest at θ = 0, ``current`` (2,) to the holding currents. Both
    tendons must be taut there (``ValueError`` otherwise). For model-based baselines.
    """

    p = pack_params(cfg, 1)
    p[P_FMJ] = p[P_HFMJ] = 0.0  # Coulomb friction left out
    t = cfg.tendon
    x = np.zeros(N_MECH) if x is None else np.asarray(x, dtype=np.float64)
    if current is None:
        current = np.full(2, t.drive_radius * t.pretension / cfg.motor.torque_constant)
    current = np.asarray(current, dtype=np.float64)
    if min(stretches(x, cfg)) <= 0:
        raise ValueError("linearize: both tendons must be taut at the operating point")
    return jacobian(p, x, current, eps)
