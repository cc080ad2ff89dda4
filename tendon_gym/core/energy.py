"""The plant's power balance, declared element by element.

Each element of the model states what it stores, what it dissipates and what power
enters through it, at mechanical states ``x`` (..., N_MECH) of a config ``cfg``:

* :data:`STORED` -> :func:`stored_energy`: J;
* :data:`DISSIPATED` -> :func:`dissipation`: W, never negative (passive);
* :data:`SUPPLIED` -> :func:`supplied_power`: W, from the motor currents and the tip load.

Along the dynamics' one right-hand side
(:func:`~tendon_gym.core.dynamics.mech_derivative`), the rate of the stored energy equals
the supplied power less the dissipation, wherever the model is smooth (both tendons
pulling, the supply's headroom not reached, Coulomb friction apart: it has no derivative
at rest). ``tests/test_declarations.py`` checks that balance and the passivity over every
declared parameter's range; it reads the elements from here and carries no force law of
its own, so a term written with a wrong sign, an energy without its potential or a
dissipation that adds energy fails it. A new force or state adds its elements here.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from tendon_gym.core.geometry import stretch_rates, stretches
from tendon_gym.core.layout import S_TJ, S_TMF, S_WJ, S_WME, S_WMF

_TJ, _WMF, _WME, _WJ = (k - S_TMF for k in (S_TJ, S_WMF, S_WME, S_WJ))
Element = Callable[..., np.ndarray]


def _taut(x: np.ndarray, cfg) -> tuple[np.ndarray, np.ndarray]:
    """Each tendon's stretch δ (m) where it is taut, 0 where it is slack."""
    return tuple(np.maximum(d, 0.0) for d in stretches(x, cfg))  # type: ignore[return-value]


def _rates_of_taut(x: np.ndarray, cfg) -> tuple[np.ndarray, np.ndarray]:
    """Each tendon's stretch rate δ̇ (m/s) where it is taut, 0 where it is slack."""
    return tuple(np.where(d > 0.0, r, 0.0) for d, r in zip(stretches(x, cfg),
                                                            stretch_rates(x, cfg),
                                                            strict=True))  # type: ignore


#: what each element stores (J)
STORED: dict[str, Element] = {
    "motor inertias": lambda x, c: 0.5 * c.motor.inertia * (x[..., _WMF] ** 2
                                                            + x[..., _WME] ** 2),
    "link inertia": lambda x, c: 0.5 * c.link.inertia * x[..., _WJ] ** 2,
    "tendon springs": lambda x, c: 0.5 * c.tendon.stiffness * sum(
        d ** 2 for d in _taut(x, c)),
    "joint spring": lambda x, c: 0.5 * c.link.stiffness * x[..., _TJ] ** 2,
}

#: what each element dissipates (W, ≥ 0)
DISSIPATED: dict[str, Element] = {
    "motor viscous friction": lambda x, c: c.motor.damping * (x[..., _WMF] ** 2
                                                              + x[..., _WME] ** 2),
    "motor Coulomb friction": lambda x, c: c.motor.coulomb * (np.abs(x[..., _WMF])
                                                              + np.abs(x[..., _WME])),
    "link viscous friction": lambda x, c: c.link.damping * x[..., _WJ] ** 2,
    "tendon damping": lambda x, c: c.tendon.damping * sum(r ** 2
                                                          for r in _rates_of_taut(x, c)),
    "tendon path friction": lambda x, c: c.tendon.path_friction * sum(
        np.tanh(r / c.tendon.friction_velocity) * r for r in _rates_of_taut(x, c)),
}

#: the power each source supplies (W) with the winding currents ``i`` (..., 2) (A)
SUPPLIED: dict[str, Element] = {
    "motor torques": lambda x, i, c: c.motor.torque_constant * (
        i[..., 0] * x[..., _WMF] + i[..., 1] * x[..., _WME]),
    "tip load": lambda x, i, c: -c.link.length * c.link.external_force * x[..., _WJ],
}


def stored_energy(x: np.ndarray, cfg) -> dict[str, np.ndarray]:
    """What each element stores (J) at mechanical states ``x`` (..., N_MECH)."""
    x = np.asarray(x, dtype=np.float64)
    return {name: f(x, cfg) for name, f in STORED.items()}


def dissipation(x: np.ndarray, cfg) -> dict[str, np.ndarray]:
    """What each element dissipates (W, ≥ 0) at mechanical states ``x``."""
    x = np.asarray(x, dtype=np.float64)
    return {name: f(x, cfg) for name, f in DISSIPATED.items()}


def supplied_power(x: np.ndarray, current: np.ndarray, cfg) -> dict[str, np.ndarray]:
    """The power each source supplies (W) at mechanical states ``x`` with the winding
    currents ``current`` (..., 2) (A)."""
    x = np.asarray(x, dtype=np.float64)
    i = np.asarray(current, dtype=np.float64)
    return {name: f(x, i, cfg) for name, f in SUPPLIED.items()}


def mechanical_energy(x: np.ndarray, cfg) -> np.ndarray:
    """Kinetic + tendon + joint-spring energy (J) of mechanical states ``x``: the sum of
    :data:`STORED`, the stretches from :mod:`tendon_gym.core.geometry`."""
    return sum(stored_energy(x, cfg).values())  # type: ignore[return-value]
