"""The tendons' routing, declared once.

Each tendon's stretch is what its motor's drum winds in minus what the joint pulley pays
out, plus the pretension stretch δ0:

    δ_f = r_a θ_mf − ℓ(θ_j) + δ0,     δ_e = r_a θ_me + ℓ(θ_j) + δ0,

with ℓ(θ) = r_j S(θ) the tendon length the joint pulley takes up on the extensor's side
(and pays out on the flexor's) as the joint turns from 0 to θ, and its derivative
r(θ) = dℓ/dθ = r_j S'(θ) the joint's moment arm. So the stretch rates are
r_a ω_mk ∓ r(θ) ω_j and the joint torque is r(θ) (F_f − F_e): the moment arm is the
take-up's derivative by construction, which is what makes the tendons conservative.

:func:`joint_shape` declares S and S' (dimensionless; S(0) = 0). For the round pulley of
the test bed S(θ) = θ. A new geometry (an angle-dependent moment arm, a cam) is a new
body of :func:`joint_shape` (with its parameter as a row of ``tendon_gym.core.layout``), and
everything that needs the geometry reads it from here: the right-hand side
(:mod:`tendon_gym.core.dynamics`), the stored energy, the corrected eq (11), the tautness
check and the operating points of the linearisation and the stability guard, the LQR's
model and the paper's controller's torque estimate. ``joint_shape`` is compiled into the
SIMD physics (branch-free arithmetic on lane ``e`` of a lane block ``w``); the Python
helpers below call its Python form on arrays, with the lane block of a config.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from numba import njit

from tendon_gym.core.jit import JIT
from tendon_gym.core.lanes import lane_params
from tendon_gym.core.layout import N_MECH, S_TJ, S_TME, S_TMF, W_STRIDE, P, pack_params

#: as the physics' other functions (tendon_gym.core.dynamics.PHYS_JIT)
_PHYS_JIT = {**JIT, "fastmath": {"contract"}}
L = W_STRIDE
#: the parameter rows the geometry reads (layout.PARAMS)
_RA, _RJ = P["RA"], P["RJ"]


@njit(**_PHYS_JIT)
def joint_shape(tj: float, w: np.ndarray, e: int) -> tuple[float, float]:
    """(S(θ_j), S'(θ_j)): the joint pulley's take-up ℓ = r_j S(θ) over r_j, and its
    derivative, the moment arm r = r_j S'(θ) over r_j (a round pulley: θ, 1)."""
    return tj, 1.0


@lru_cache(maxsize=256)
def config_lanes(cfg) -> np.ndarray:
    """A lane block whose lane 0 is ``cfg``'s parameter row (cached per config: the
    controllers ask at every step)."""
    return lane_params(pack_params(cfg, 1))


def shape(theta, cfg) -> tuple[np.ndarray, np.ndarray]:
    """(S, S') of joint angles ``theta`` (rad; a scalar or an array) for ``cfg``."""
    s, ds = joint_shape.py_func(np.asarray(theta, dtype=np.float64), config_lanes(cfg), 0)
    return np.asarray(s, dtype=np.float64), np.broadcast_to(np.asarray(ds, np.float64),
                                                             np.shape(theta)).copy()


def moment_arm(theta, cfg) -> np.ndarray:
    """The joint's moment arm r(θ) = dℓ/dθ (m) at joint angles ``theta`` (rad)."""
    w = config_lanes(cfg)
    return w[_RJ * L] * shape(theta, cfg)[1]


def take_up(theta, cfg) -> np.ndarray:
    """ℓ(θ) (m): the tendon length the joint pulley takes up turning from 0 to ``theta``."""
    w = config_lanes(cfg)
    return w[_RJ * L] * shape(theta, cfg)[0]


def stretches(x: np.ndarray, cfg) -> tuple[np.ndarray, np.ndarray]:
    """(δ_f, δ_e) (m) of mechanical states x (..., 6) = [θ_mf, ω_mf, θ_me, ω_me, θ_j, ω_j]."""
    x = np.asarray(x, dtype=np.float64)
    ra = cfg.tendon.drive_radius
    d0 = cfg.tendon.pretension / cfg.tendon.stiffness
    ell = take_up(x[..., 4], cfg)
    return ra * x[..., 0] - ell + d0, ra * x[..., 2] + ell + d0


def stretch_rates(x: np.ndarray, cfg) -> tuple[np.ndarray, np.ndarray]:
    """(δ̇_f, δ̇_e) (m/s) of mechanical states x (..., 6): r_a ω_mk ∓ r(θ_j) ω_j."""
    x = np.asarray(x, dtype=np.float64)
    ra = cfg.tendon.drive_radius
    arm = moment_arm(x[..., 4], cfg)
    return ra * x[..., 1] - arm * x[..., 5], ra * x[..., 3] + arm * x[..., 5]


@njit(**_PHYS_JIT)
def take_up_angle(ell: float, w: np.ndarray, e: int, iterations: int) -> float:
    """θ with ℓ(θ) = ``ell`` (m) on lane ``e`` of ``w``: ``iterations`` Newton steps on the
    declaration from θ = ℓ / r_j (exact at once for a round pulley)."""
    rj = w[_RJ * L + e]
    theta = ell / rj
    for _ in range(iterations):
        s, ds = joint_shape(theta, w, e)
        theta = theta - (s - ell / rj) / ds
    return theta


@njit(**_PHYS_JIT)
def _take_up_angles(ell: np.ndarray, w: np.ndarray, iterations: int, out: np.ndarray) -> None:
    for i in range(ell.shape[0]):
        out[i] = take_up_angle(ell[i], w, 0, iterations)


def joint_angle_of_take_up(ell, cfg, iterations: int = 6) -> np.ndarray:
    """θ with ℓ(θ) = ``ell`` (m; a scalar or an array): :func:`take_up_angle`."""
    ell = np.asarray(ell, dtype=np.float64)
    out = np.empty(ell.size)
    _take_up_angles(ell.ravel(), config_lanes(cfg), int(iterations), out)
    return out.reshape(ell.shape)


def motor_angles_for(theta, tension_f, tension_e, cfg) -> tuple[np.ndarray, np.ndarray]:
    """The motor angles (rad) at which the tendons carry ``tension_f`` and ``tension_e``
    (N, static: no stretch rate) with the joint at ``theta``: the operating points of the
    linearisation and of the stability guard."""
    t = cfg.tendon
    w = config_lanes(cfg)
    ell = take_up(theta, cfg)
    d0 = t.pretension / t.stiffness
    ra = w[_RA * L]
    return ((np.asarray(tension_f) / t.stiffness - d0 + ell) / ra,
            (np.asarray(tension_e) / t.stiffness - d0 - ell) / ra)


def static_states(theta, tension_f, tension_e, cfg) -> np.ndarray:
    """Mechanical states (n, N_MECH) at rest with the joint at ``theta`` (rad) and the
    tendons carrying ``tension_f`` and ``tension_e`` (N): every speed 0, the motor angles
    of :func:`motor_angles_for`. The operating points of the stability guard and of the
    checks of the declarations start here; a new mechanical state gets its static value
    here."""
    theta = np.atleast_1d(np.asarray(theta, dtype=np.float64))
    tmf, tme = motor_angles_for(theta, tension_f, tension_e, cfg)
    x = np.zeros((theta.shape[0], N_MECH))
    x[:, S_TMF - S_TMF], x[:, S_TME - S_TMF], x[:, S_TJ - S_TMF] = tmf, tme, theta
    return x
