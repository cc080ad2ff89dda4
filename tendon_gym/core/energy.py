"""The energy the plant stores (:func:`mechanical_energy`)."""

from __future__ import annotations

import numpy as np

from tendon_gym.core.geometry import stretches


def mechanical_energy(x: np.ndarray, cfg) -> np.ndarray:
    """Kinetic + tendon + joint-spring energy (J) of mechanical states x (..., 6), the
    stretches from :mod:`tendon_gym.core.geometry`."""
    m, t, l = cfg.motor, cfg.tendon, cfg.link
    df, de = stretches(x, cfg)
    kin = 0.5 * m.inertia * (x[..., 1] ** 2 + x[..., 3] ** 2) + 0.5 * l.inertia * x[..., 5] ** 2
    pot = 0.5 * t.stiffness * (np.maximum(df, 0.0) ** 2 + np.maximum(de, 0.0) ** 2)
    return kin + pot + 0.5 * l.stiffness * x[..., 4] ** 2
