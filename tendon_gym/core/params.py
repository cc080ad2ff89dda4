"""Every constant of the plant, sensors, simulation, task and reward, in one place.

Each field of each frozen dataclass carries its unit and the source of its default in
the field metadata; :func:`parameter_table` renders them as the Markdown table shown in
the README. Construction validates every field: a non-finite value, or a zero/negative
value where the physics forbids it, raises ``ValueError`` naming the field.

Sources: "paper" = the paper (see docs/model.md); "model notes" = the estimates reasoned
out in docs/model.md; "RH-8D" = the model code of the
Harmonic Drive RH-8D-6006 servo (60 r/min rated output, 6 W, 50:1); "estimate" = a
physical estimate explained in the source column.

All motor quantities are at the harmonic-drive *output* shaft (reflected through 50:1).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

# Constraint tags used by the validator.
POS = "positive"  # finite and > 0
NONNEG = "nonneg"  # finite and >= 0
ANY = "finite"  # finite, any sign
INT_NONNEG = "int_nonneg"  # integer >= 0
INT_POS = "int_positive"  # integer >= 1


def _f(default: Any, unit: str, source: str, check: str = POS) -> Any:
    """A dataclass field with unit, source and validation tag in its metadata."""
    return field(default=default, metadata={"unit": unit, "source": source, "check": check})


class _Validated:
    """Mixin: validate every field on construction (frozen dataclasses)."""

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):  # type: ignore[arg-type]
            check = f.metadata.get("check")
            if check is None:
                continue
            _check_value(f"{type(self).__name__}.{f.name}", getattr(self, f.name), check)

    def replace(self, **changes: Any) -> Any:
        """Copy with some fields changed; unknown names raise ``ValueError``."""
        names = {f.name for f in dataclasses.fields(self)}  # type: ignore[arg-type]
        unknown = sorted(set(changes) - names)
        if unknown:
            raise ValueError(
                f"{type(self).__name__} has no field(s) {unknown}; known: {sorted(names)}"
            )
        return dataclasses.replace(self, **changes)  # type: ignore[type-var]


def _check_value(name: str, value: Any, check: str) -> None:
    if check in (INT_NONNEG, INT_POS):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
            raise ValueError(f"{name} must be an integer, got {value!r}")
        if value < (1 if check == INT_POS else 0):
            raise ValueError(f"{name} must be >= {1 if check == INT_POS else 0}, got {value}")
        return
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real number, got {value!r}") from None
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {value!r}")
    if check == POS and v <= 0.0:
        raise ValueError(f"{name} must be > 0, got {value!r}")
    if check == NONNEG and v < 0.0:
        raise ValueError(f"{name} must be >= 0, got {value!r}")


@dataclass(frozen=True)
class MotorParams(_Validated):
    """DC servo + 50:1 harmonic drive + PWM torque amplifier (one per tendon)."""

    gear_ratio: float = _f(50.0, "-", "paper (harmonic drive 50:1)")
    torque_constant: float = _f(
        1.6, "N·m/A", "estimate: 0.045 N·m/A motor × 50 × 0.7 drive efficiency (model notes)"
    )
    amp_gain: float = _f(0.125, "A/V", "estimate: ±10 V command → ±1.25 A (model notes)")
    voltage_max: float = _f(10.0, "V", "estimate: ±10 V D/A command range (model notes)")
    current_max: float = _f(1.25, "A", "estimate: amplifier peak current = gain × 10 V")
    current_lag: float = _f(
        5e-4, "s", "estimate: PWM current loop ≈ 320 Hz bandwidth; 0 = ideal i = K V", NONNEG
    )
    back_emf: float = _f(
        2.25, "V·s/rad", "estimate: 0.045 V·s/rad × 50 (model notes); limits current at speed",
        NONNEG
    )
    resistance: float = _f(6.0, "Ω", "estimate: winding resistance of a 6 W, 24 V motor")
    bus_voltage: float = _f(24.0, "V", "estimate: amplifier supply (model notes)")
    inertia: float = _f(
        4e-3, "kg·m²", "estimate: 50² × 1.6e-6 rotor + wave generator (model notes)"
    )
    damping: float = _f(
        0.01, "N·m·s/rad", "estimate (model notes): viscous loss of the drive", NONNEG
    )
    coulomb: float = _f(
        0.1, "N·m", "estimate (model notes): harmonic-drive Coulomb friction", NONNEG
    )
    travel_limit: float = _f(
        2 * math.pi, "rad", "design: one turn of cable wrap on the drive pulley"
    )


@dataclass(frozen=True)
class TendonParams(_Validated):
    """Flexor/extensor cable (SAVA 2032 SN, Ø 0.949 mm) and pulleys."""

    stiffness: float = _f(3.33e4, "N/m", "paper: compliance 0.03 mm/N (Fig 12)")
    damping: float = _f(40.0, "N·s/m", "estimate: tendon mode ζ ≈ 0.06 (model notes)", NONNEG)
    path_friction: float = _f(
        0.0, "N", "paper eq (4) K_fs; off by default (ball-bearing relay pulleys)", NONNEG
    )
    friction_velocity: float = _f(
        1e-3, "m/s", "smoothing of sgn() in the path-friction law tanh(δ̇/v); 1 mm/s"
    )
    pretension: float = _f(20.0, "N", "estimate (model notes): tension at θ = 0, motors holding")
    safe_tension: float = _f(
        100.0, "N", "estimate: ~500 N break (7x7 steel scaled by d²) / safety factor 5"
    )
    drive_radius: float = _f(0.015, "m", "design choice r_a (model notes)")
    joint_radius: float = _f(
        0.020, "m", "design choice r_j (model notes); unequal to r_a on purpose"
    )


@dataclass(frozen=True)
class LinkParams(_Validated):
    """The driven link, moving in a horizontal plane (eq (10) has no gravity term)."""

    inertia: float = _f(
        3.1e-3, "kg·m²", "estimate: 0.25 m Al bar 0.135 kg (m l²/3 = 2.8e-3) + pulley"
    )
    damping: float = _f(1e-3, "N·m·s/rad", "estimate: ball-bearing joint (model notes)", NONNEG)
    stiffness: float = _f(0.0, "N·m/rad", "paper eq (10) K_j; no spring on the test bed", NONNEG)
    length: float = _f(0.25, "m", "estimate ℓ (model notes)")
    joint_limit: float = _f(math.pi / 2, "rad", "design: mechanical range ±90°")
    external_force: float = _f(0.0, "N", "paper eq (10) F_ext at the tip; 0 nominal", ANY)


@dataclass(frozen=True)
class SensorParams(_Validated):
    """Joint potentiometer, motor encoders and strain-gauge tension sensors."""

    pot_span: float = _f(math.radians(340.0), "rad", "estimate: single-turn pot, 340° span")
    pot_bits: int = _f(12, "bit", "estimate: 12-bit A/D of a PC-386 board; 0 = exact", INT_NONNEG)
    pot_noise: float = _f(7e-4, "rad", "estimate: ≈0.5 LSB rms electrical noise", NONNEG)
    encoder_ppr: int = _f(
        500, "pulse/rev", "paper: 500 ppr on the motor shaft, ×4 quadrature ×50 gear; 0 = exact",
        INT_NONNEG,
    )
    tension_cutoff: float = _f(100.0, "Hz", "paper: 100 Hz low-pass after the bridge amp")
    tension_range: float = _f(200.0, "N", "estimate: ±full scale of the A/D channel")
    tension_bits: int = _f(12, "bit", "estimate: 12-bit A/D; 0 = exact", INT_NONNEG)
    tension_noise: float = _f(0.1, "N", "estimate: residual noise after the filter", NONNEG)
    velocity_limit: float = _f(50.0, "rad/s", "design: clip of the finite-difference rates")
    dropout_prob: float = _f(
        0.0, "1/step", "fault model: chance a channel misses a sample (holds its last "
        "reading); 0 = off", NONNEG,
    )
    dropout_steps: int = _f(
        1, "step", "fault model: how long a dropout holds the reading (large = stuck sensor)",
        INT_POS,
    )

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.dropout_prob > 1.0:
            raise ValueError(f"SensorParams.dropout_prob must be <= 1, got {self.dropout_prob}")

    @classmethod
    def ideal(cls) -> SensorParams:
        """Noise-free, unquantised sensors (the 100 Hz filter stays)."""
        return cls(pot_bits=0, pot_noise=0.0, encoder_ppr=0, tension_bits=0, tension_noise=0.0)


@dataclass(frozen=True)
class SimParams(_Validated):
    """Control period and integrator substeps."""

    dt: float = _f(0.002, "s", "paper: control torque updated at 500 Hz")
    substeps: int = _f(4, "-", "design: RK4 at 0.5 ms, stable and ~0.002° accurate (model notes)",
                       INT_POS)


@dataclass(frozen=True)
class RewardParams(_Validated):
    """Weights of the per-step cost and how termination is charged (v1 defaults).

    Per-step cost (true quantities, see :mod:`tendon_gym.core.reward`)::

        c = w_track·(θ−θ_ref)² + w_fluct·ΣΔF² + w_slack·Σ slack_k + w_effort·Σa² + w_rate·ΣΔa²

    ``termination="survival"`` (v1): r = C − min(c, C) ∈ [0, C] with C =
    ``terminal_step_cost``; an episode that ends early forgoes the (non-negative) rewards
    of the steps it does not live, so ending early never pays and no single reward is
    larger than C. ``termination="lump"`` (v0): r = −c, and a terminating step also
    subtracts C × (steps left in the horizon). Either way the comparison cost of an
    episode is Σ min(c, C) (``lump``: Σ c) + C × steps left (``info["cost"]`` summed).
    """

    w_track: float = _f(10.0, "1/rad²", "design: 5.7° error costs 0.1 a step; "
                        "98 % of the paper's controller's cost on random steps (measured)", NONNEG)
    w_fluct: float = _f(1e-2, "1/N²", "design: a 3 N tension jump in a step costs 0.09, "
                        "≈ a 5.4° error (v0: 1e-3, too small to discourage bang-bang)", NONNEG)
    w_slack: float = _f(10.0, "-", "design: a fully slack tendon costs 10 a step (≈ a 57° "
                        "error): learned policies traded (near-)slack for speed at 2 (v0: 1)",
                        NONNEG)
    slack_band: float = _f(2.0, "N", "design: slack term rises as tension falls below this")
    w_effort: float = _f(1e-3, "-", "design: full voltage on both motors costs 0.002", NONNEG)
    w_rate: float = _f(0.5, "-", "design: a full reversal (Δa = 2) of one motor in one step "
                       "costs 2; the paper's controller pays ≈ 1e-3 a step (measured; v0: 0)",
                       NONNEG)
    terminal_step_cost: float = _f(
        25.0, "-", "design: cost of a step not lived after termination, and the cap C of a "
        "step's cost (≈ w_track × joint_limit²), so ending early never pays", NONNEG,
    )
    termination: str = field(default="survival", metadata={
        "unit": "-", "source": "design: 'survival' (v1) r = C − min(c, C) ≥ 0; 'lump' (v0) "
        "r = −c and −C × steps left on the terminating step"})

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.termination not in TERMINATION_FORMS:
            raise ValueError(f"RewardParams.termination must be one of {TERMINATION_FORMS}, "
                             f"got {self.termination!r}")

    @classmethod
    def v0(cls) -> RewardParams:
        """The reward of the v0 env ids (before the v1 redesign)."""
        return cls(w_fluct=1e-3, w_slack=1.0, w_rate=0.0, termination="lump")


TERMINATION_FORMS = ("survival", "lump")


DISTURBANCE_KINDS = ("none", "impulses", "steps", "noise")


@dataclass(frozen=True)
class DisturbanceParams(_Validated):
    """External force F_ext at the link tip on top of ``LinkParams.external_force``.

    ``impulses``: ±magnitude for ``duration`` s at Poisson times (``rate`` per s);
    ``steps``: a new level uniform in ±magnitude at Poisson times; ``noise``: first-order
    band-limited Gaussian noise of std ``magnitude`` and bandwidth ``bandwidth``.
    """

    kind: str = field(default="none", metadata={
        "unit": "-", "source": "design: none (the paper's test bed has no external load)"})
    magnitude: float = _f(2.0, "N", "design: 2 N at 0.25 m = 0.5 N·m, ≈ 1/4 of the peak", NONNEG)
    rate: float = _f(1.0, "1/s", "design: mean events per second (impulses, steps)", NONNEG)
    duration: float = _f(0.02, "s", "design: impulse length")
    bandwidth: float = _f(5.0, "Hz", "design: noise bandwidth")

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.kind not in DISTURBANCE_KINDS:
            raise ValueError(f"DisturbanceParams.kind must be one of {DISTURBANCE_KINDS}, "
                             f"got {self.kind!r}")


TASK_KINDS = ("step", "sine", "random_steps", "chirp", "moves")
#: shapes of a ``moves`` move: the fraction s(u) of the distance covered at the fraction u
#: of the move time (docs: the choice between them is a measurement)
MOVE_PROFILES = ("minjerk", "trapezoid")
#: peak speed and peak acceleration of each profile for a unit distance in a unit time
#: (minimum jerk s = 10u³ − 15u⁴ + 6u⁵: 15/8 and 10/√3; trapezoid, a third of the time
#: each accelerating, cruising and braking: 3/2 and 9/2)
MOVE_PEAKS = {"minjerk": (1.875, 10.0 / math.sqrt(3.0)), "trapezoid": (1.5, 4.5)}
#: most preview points the observation can carry
MAX_PREVIEW = 10


@dataclass(frozen=True)
class TaskParams(_Validated):
    """The joint reference. ``kind`` is one of ``step``, ``sine``, ``random_steps``,
    ``chirp``, ``moves``."""

    kind: str = field(default="moves", metadata={
        "unit": "-", "source": "design: the default task of TendonArm-v2 (v1's: random_steps)"})
    step_size: float = _f(math.radians(25.0), "rad", "paper: 25° step (Figs 7, 8)", ANY)
    step_time: float = _f(0.1, "s", "design: time of the step", NONNEG)
    amplitude: float = _f(math.radians(20.0), "rad", "estimate: sine/chirp amplitude (Figs 10-11)")
    frequency: float = _f(2.0, "Hz", "paper: 2 Hz sine (Figs 10, 11)")
    phase: float = _f(0.0, "rad", "design: the sine's and the chirp's phase at t = 0 "
                      "(θ_ref(0) = amplitude · sin(phase)); held-out evaluation draws it "
                      "in [0, 2π), as a rerun on the rig starts anywhere in the cycle", ANY)
    chirp_f0: float = _f(0.1, "Hz", "design: chirp start frequency")
    chirp_f1: float = _f(4.0, "Hz", "design: chirp end frequency")
    chirp_duration: float = _f(5.0, "s", "design: sweep time, then the end frequency holds")
    target_range: float = _f(math.radians(60.0), "rad", "design: random targets in ±this")
    hold_min: float = _f(0.3, "s", "design: shortest hold of a random target")
    hold_max: float = _f(1.0, "s", "design: longest hold of a random target")
    move_time_min: float = _f(0.2, "s", "design (moves): shortest move time drawn, before "
                              "the speed and acceleration limits lengthen it")
    move_time_max: float = _f(0.6, "s", "design (moves): longest move time drawn")
    move_speed_max: float = _f(4.0, "rad/s", "design (moves): peak joint speed of a move, "
                               "half the no-load speed V_bus/k_e · r_a/r_j = 8.0 rad/s")
    move_accel_max: float = _f(40.0, "rad/s²", "design (moves): peak joint acceleration of a "
                               "move, ≈ 1/4 of what the peak motor torque gives the loaded "
                               "joint (154 rad/s²)")
    move_profile: str = field(default="minjerk", metadata={
        "unit": "-", "source": "design (moves): minjerk (a continuous acceleration: a "
        "feedforward's torque has no jumps) or trapezoid; both measured followable (docs)"})
    preview_points: int = _f(0, "-", f"design: reference values at t + k·preview_spacing, "
                             f"k = 1 … this, appended to the observation (0 = off, at most "
                             f"{MAX_PREVIEW})", INT_NONNEG)
    preview_spacing: float = _f(0.02, "s", "design: spacing of the preview points (10 "
                                "control periods)")

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.kind not in TASK_KINDS:
            raise ValueError(f"TaskParams.kind must be one of {TASK_KINDS}, got {self.kind!r}")
        if self.hold_max < self.hold_min:
            raise ValueError(
                f"TaskParams.hold_max ({self.hold_max}) must be >= hold_min ({self.hold_min})"
            )
        if self.chirp_f1 < self.chirp_f0:
            raise ValueError("TaskParams.chirp_f1 must be >= chirp_f0")
        if self.move_time_max < self.move_time_min:
            raise ValueError(f"TaskParams.move_time_max ({self.move_time_max}) must be >= "
                             f"move_time_min ({self.move_time_min})")
        if self.move_profile not in MOVE_PROFILES:
            raise ValueError(f"TaskParams.move_profile must be one of {MOVE_PROFILES}, "
                             f"got {self.move_profile!r}")
        if self.preview_points > MAX_PREVIEW:
            raise ValueError(f"TaskParams.preview_points must be <= {MAX_PREVIEW}, "
                             f"got {self.preview_points}")
        if self.preview_points and self.kind == "random_steps":
            raise ValueError("TaskParams.preview_points: random_steps draws each target when "
                             "it starts, so it has no future to preview; use kind 'moves'")
        if self.preview_points and self.kind == "moves" and (
                self.preview_horizon > self.move_time_min + self.hold_min):
            raise ValueError(
                f"TaskParams.preview_points × preview_spacing ({self.preview_horizon:g} s) "
                f"must not exceed move_time_min + hold_min ({self.move_time_min + self.hold_min:g}"
                " s): moves are drawn one ahead")

    @property
    def preview_horizon(self) -> float:
        """How far ahead the preview reaches (s; 0 when off)."""
        return self.preview_points * self.preview_spacing


SECTIONS: dict[str, type] = {
    "motor": MotorParams,
    "tendon": TendonParams,
    "link": LinkParams,
    "sensors": SensorParams,
    "sim": SimParams,
    "reward": RewardParams,
    "task": TaskParams,
    "disturbance": DisturbanceParams,
}


@dataclass(frozen=True)
class ConfigSections:
    """The sections of an env's configuration, each validated on its own; what the
    layout, geometry and dynamics read. :class:`~tendon_gym.core.config.EnvConfig` adds
    the checks of the whole against the plant."""

    motor: MotorParams = field(default_factory=MotorParams)
    tendon: TendonParams = field(default_factory=TendonParams)
    link: LinkParams = field(default_factory=LinkParams)
    sensors: SensorParams = field(default_factory=SensorParams)
    sim: SimParams = field(default_factory=SimParams)
    reward: RewardParams = field(default_factory=RewardParams)
    task: TaskParams = field(default_factory=TaskParams)
    disturbance: DisturbanceParams = field(default_factory=DisturbanceParams)

    def __post_init__(self) -> None:
        for name, cls in SECTIONS.items():
            if not isinstance(getattr(self, name), cls):
                raise ValueError(f"EnvConfig.{name} must be a {cls.__name__}")


def parameter_table() -> str:
    """Markdown table of every default with unit and source."""
    rows = ["| section | field | default | unit | source |", "|---|---|---|---|---|"]
    for name, cls in SECTIONS.items():
        inst = cls()
        for f in dataclasses.fields(cls):
            val = getattr(inst, f.name)
            sval = f"{val:.4g}" if isinstance(val, float) else str(val)
            rows.append(
                f"| {name} | `{f.name}` | {sval} | {f.metadata.get('unit', '')} "
                f"| {f.metadata.get('source', '')} |"
            )
    return "\n".join(rows)


if __name__ == "__main__":  # pragma: no cover
    print(parameter_table())
