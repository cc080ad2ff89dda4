"""The configuration of one env, and the checks it passes against the plant.

:class:`EnvConfig` holds a section of each kind (:mod:`tendon_gym.core.params`); its
construction validates every field and then the combination as a plant: the moves within
what the plant can deliver (:func:`move_limits`), the geometry's moment arm positive over
the joint's range, and the fixed-step RK4 stable wherever the env may go
(:func:`check_stability`, on the Jacobian of the dynamics' one right-hand side). Those
checks need the geometry and the dynamics, which need the parameter layout; so the
configuration sits above them and the sections below.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np

from tendon_gym.core.geometry import moment_arm, static_states
from tendon_gym.core.layout import P_FMJ, P_HFMJ, S_TMF, S_WJ, S_WME, S_WMF, pack_params
from tendon_gym.core.linearize import jacobians
from tendon_gym.core.params import (
    SECTIONS,
    ConfigSections,
    LinkParams,
    MotorParams,
    SimParams,
    TendonParams,
)


@dataclass(frozen=True)
class EnvConfig(ConfigSections):
    """Everything that defines one TendonArm environment: its sections
    (:class:`~tendon_gym.core.params.ConfigSections`), checked together as a plant on
    construction (a ``ValueError`` names what to change)."""

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.task.amplitude > self.link.joint_limit or (
            self.task.target_range > self.link.joint_limit
        ) or abs(self.task.step_size) > self.link.joint_limit:
            raise ValueError("TaskParams: references must stay inside LinkParams.joint_limit")
        if self.sensors.pot_span / 2 < self.link.joint_limit:
            raise ValueError("SensorParams.pot_span must cover ±LinkParams.joint_limit")
        check_moves(self)
        check_geometry(self)
        check_stability(self)

    def with_overrides(self, **sections: Any) -> EnvConfig:
        """This config with some sections overridden as in :meth:`from_overrides` (a dict of
        fields applies to this config's section, not to the defaults)."""
        built = _build_sections(sections, self)
        return dataclasses.replace(self, **built) if built else self

    @classmethod
    def from_overrides(cls, **sections: Any) -> EnvConfig:
        """Build from per-section overrides: a dataclass instance, a dict of fields, or
        (for ``task``) a kind name. Unknown sections or fields raise ``ValueError``."""
        return cls(**_build_sections(sections, None))


def _build_sections(sections: dict[str, Any], base: EnvConfig | None) -> dict[str, Any]:
    """The section dataclasses of ``sections`` (None values skipped): an instance as is, a
    kind name (task, disturbance) as that kind's defaults, a dict of fields applied to
    ``base``'s section (the defaults when ``base`` is None)."""
    unknown = sorted(set(sections) - set(SECTIONS))
    if unknown:
        raise ValueError(f"unknown configuration section(s) {unknown}; known: {list(SECTIONS)}")
    built: dict[str, Any] = {}
    for name, value in sections.items():
        sec_cls = SECTIONS[name]
        if value is None:
            continue
        if isinstance(value, sec_cls):
            built[name] = value
        elif name in ("task", "disturbance") and isinstance(value, str):
            built[name] = sec_cls(kind=value)
        elif isinstance(value, dict):
            built[name] = (sec_cls() if base is None else getattr(base, name)).replace(**value)
        else:
            raise ValueError(
                f"{name} must be a {sec_cls.__name__} or a dict of its fields, got {value!r}"
            )
    return built


def move_limits(cfg: EnvConfig) -> tuple[float, float]:
    """What the plant can deliver to the joint: (no-load speed (rad/s), peak acceleration
    (rad/s²)). Speed: the supply V_bus against the back-EMF k_e, V_bus / k_e at the motor
    output, × r_a / r_j at the joint (inf without back-EMF). Acceleration: the peak torque
    A_t i_max of one motor, × r_j / r_a at the joint, over the joint's inertia with both
    motors reflected, J_j + 2 (r_j / r_a)² J_eq, with the moment arm r_j at θ = 0
    (:mod:`tendon_gym.core.geometry`)."""

    m, t = cfg.motor, cfg.tendon
    n = _arms(cfg.tendon, cfg.link)[1] / t.drive_radius
    speed = math.inf if m.back_emf == 0 else m.bus_voltage / m.back_emf / n
    accel = m.torque_constant * m.current_max * n / (cfg.link.inertia + 2 * n * n * m.inertia)
    return speed, accel


def check_geometry(cfg: EnvConfig) -> None:
    """``ValueError`` unless the declared geometry (:mod:`tendon_gym.core.geometry`) gives the
    joint a positive moment arm over its whole range: where it vanished the tendons would
    lose the joint, and eq (11) could not tell the angle."""
    least = _arms(cfg.tendon, cfg.link)[0]
    if not least > 0:
        raise ValueError(f"TendonParams: the joint's moment arm falls to {least:.3g} m "
                         f"within LinkParams.joint_limit (±{cfg.link.joint_limit:.3g} rad); "
                         "it must stay > 0")


@lru_cache(maxsize=512)
def _arms(tendon: TendonParams, link: LinkParams) -> tuple[float, float]:
    """(the least moment arm over the joint's range, the arm at θ = 0) (m) (cached:
    configs that differ in task or reward, as a randomised task's at each reset, share a
    geometry)."""
    lim = link.joint_limit
    geometry = ConfigSections(tendon=tendon, link=link)
    return (float(moment_arm(np.linspace(-lim, lim, 65), geometry).min()),
            float(moment_arm(0.0, geometry)))


def check_moves(cfg: EnvConfig) -> None:
    """``ValueError`` unless the moves' speed and acceleration limits are below what the
    plant can deliver (:func:`move_limits`)."""
    speed, accel = move_limits(cfg)
    tk = cfg.task
    if tk.move_speed_max >= speed:
        raise ValueError(f"TaskParams.move_speed_max ({tk.move_speed_max:g} rad/s) must be "
                         f"below the joint's no-load speed ({speed:.3g} rad/s)")
    if tk.move_accel_max >= accel:
        raise ValueError(f"TaskParams.move_accel_max ({tk.move_accel_max:g} rad/s²) must be "
                         f"below the joint's peak acceleration ({accel:.3g} rad/s²)")


#: where the stability guard linearises the plant: joint angles as fractions of the joint
#: limit, and tendon tensions as fractions of the safe tension (both tendons at it)
GUARD_ANGLES = (-1.0, -0.5, 0.0, 0.5, 1.0)
GUARD_TENSIONS = (0.02, 1.0)
#: quasi-random operating points the guard adds to that grid, over the declared ranges
GUARD_SAMPLES = 96


def _halton(n: int, dims: int) -> np.ndarray:
    """The first ``n`` points (n, dims) of the Halton sequence in [0, 1)^dims."""
    primes = (2, 3, 5, 7, 11, 13, 17, 19)[:dims]
    out = np.empty((n, dims))
    for d, b in enumerate(primes):
        for i in range(n):
            f, r, k = 1.0, 0.0, i + 1
            while k:
                f /= b
                r += f * (k % b)
                k //= b
            out[i, d] = r
    return out


_UNIT_POINTS = _halton(GUARD_SAMPLES, 6)


def guard_points(cfg: EnvConfig) -> tuple[np.ndarray, np.ndarray]:
    """(states (n, N_MECH), currents (n, 2)): where the stability guard linearises the plant.
    The grid of :data:`GUARD_ANGLES` × the joint limit and both tendons statically at
    :data:`GUARD_TENSIONS` × the safe tension, and :data:`GUARD_SAMPLES` Halton points over
    the declared operating range: the joint anywhere in its range, each tendon's tension
    anywhere in 2-100 % of the safe tension (so the motor angles sweep every angle they
    reach with both tendons taut: a term that depends on a motor's angle is seen where it
    is stiffest), the motors at up to half the no-load speed (or of the sensors' velocity
    limit, if lower) and the joint at up to a fifth of that, either way
    (:func:`~tendon_gym.core.geometry.static_states` with those speeds). The currents
    hold the tensions."""
    m, t, lk = cfg.motor, cfg.tendon, cfg.link
    grid = [(a, f, f, 0.0, 0.0, 0.0) for a in GUARD_ANGLES for f in GUARD_TENSIONS]
    u = _UNIT_POINTS
    w_m = 0.5 * min(m.bus_voltage / m.back_emf if m.back_emf > 0 else math.inf,
                    cfg.sensors.velocity_limit)
    w_j = 0.2 * w_m * t.drive_radius / float(moment_arm(0.0, cfg))
    pts = np.array(grid + [(2 * a - 1, 0.02 + 0.98 * ff, 0.02 + 0.98 * fe,
                            (2 * b - 1) * w_m, (2 * c - 1) * w_m, (2 * d - 1) * w_j)
                           for a, ff, fe, b, c, d in u])
    theta = pts[:, 0] * lk.joint_limit
    tf, te = pts[:, 1] * t.safe_tension, pts[:, 2] * t.safe_tension
    xs = static_states(theta, tf, te, cfg)
    xs[:, [S_WMF - S_TMF, S_WME - S_TMF, S_WJ - S_TMF]] = pts[:, 3:6]
    currents = np.stack([tf, te], axis=1) * (t.drive_radius / m.torque_constant)
    return xs, currents


def check_stability(cfg: EnvConfig) -> None:
    """Reject parameter sets the fixed-step RK4 cannot integrate stably anywhere in the
    range the env allows.

    The stiffest behaviour is the plant linearised with both tendons taut, the smoothed
    path-friction law included (an extra damping K_fs / v on each tendon): the Jacobian of
    the same right-hand side the RK4 stages evaluate
    (:func:`tendon_gym.core.linearize.jacobians` of ``mech_derivative``), so a new force or
    geometry term is in the check as soon as it is in the plant. It is linearised over
    the operating range (:func:`guard_points`: the joint over its range, both tendons
    over 2-100 % of the safe tension and so the motors over every angle they reach, the
    motors and the joint moving either way). Every eigenvalue λ must satisfy |λ h| < 2.5
    (inside RK4's stability region, |λ h| ≤ 2.78 on the real axis and ≤ 2.83 on the
    imaginary axis); a ``ValueError`` names the parameter to change and the point that
    fails.
    """
    worst, theta, tf, te = _stiffest(cfg.motor, cfg.tendon, cfg.link, cfg.sim)
    if not worst < 2.5:
        raise ValueError(
            "SimParams.substeps too few for these parameters: the stiffest mode has "
            f"|λ|·h = {worst:.2f} (RK4 needs < 2.5) with the joint at {theta:.3g} rad and "
            f"the tendons at {tf:.3g} and {te:.3g} N; raise substeps or lower stiffness/"
            "friction_velocity ratio"
        )


@lru_cache(maxsize=512)
def _stiffest(motor: MotorParams, tendon: TendonParams, link: LinkParams,
              sim: SimParams) -> tuple[float, float, float, float]:
    """(max |λ| h, the joint angle and the tensions where it occurs) over the guard's
    operating points (cached: configs that differ in task or reward share a plant)."""
    cfg = ConfigSections(motor=motor, tendon=tendon, link=link, sim=sim)  # the plant only
    h = sim.dt / sim.substeps
    xs, currents = guard_points(cfg)
    p = pack_params(cfg, 1)
    p[P_FMJ] = p[P_HFMJ] = 0.0  # Coulomb friction left out: no derivative at rest
    lam = np.abs(np.linalg.eigvals(jacobians(p, xs, currents, 1e-7))).max(axis=1) * h
    k = int(np.argmax(lam))
    f = currents[k] * motor.torque_constant / tendon.drive_radius
    return float(lam[k]), float(xs[k, 4]), float(f[0]), float(f[1])
