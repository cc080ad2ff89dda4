"""Reward terms and their weighting.

Unweighted terms of one control step (true quantities, not sensor readings):

    track  = (θ_j − θ_ref)²                                   rad²
    fluct  = (F_f − F_f,prev)² + (F_e − F_e,prev)²             N² (tension change per step)
    slack  = Σ_k clip(1 − F_k / slack_band, 0, 1)²             0..2 (1 per fully slack tendon)
    effort = a_f² + a_e²                                      0..2 (normalised action)
    rate   = (a_f − a_f,prev)² + (a_e − a_e,prev)²             0..8 (action change per step)

    c = w_track·track + w_fluct·fluct + w_slack·slack + w_effort·effort + w_rate·rate ≥ 0

With C = terminal_step_cost: ``survival`` (v1) r = C − min(c, C), and an episode that
terminates early simply stops collecting these non-negative rewards; ``lump`` (v0)
r = −c, and a terminating step also subtracts C × (steps left in the horizon). The
comparison cost of a step (``info["cost"]``) is min(c, C) (``lump``: c) plus, on a
terminating step, C × steps left: an episode's cost is the same sum under both forms.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from tendon_gym.core.jit import JIT
from tendon_gym.core.layout import (
    P_INV_SLACK_BAND,
    P_W_EFFORT,
    P_W_FLUCT,
    P_W_RATE,
    P_W_SLACK,
    P_W_TRACK,
    W_STRIDE,
)

L = W_STRIDE  # row length of a lane block: entry [row * L + e] is lane e's value


@njit(**JIT)
def _slack_one(f: float, inv_band: float) -> float:
    s = 1.0 - f * inv_band
    r = 1.0 if s >= 1.0 else s * s
    return 0.0 if s <= 0.0 else r


@njit(**JIT)
def reward_terms(theta: float, ref: float, ff: float, fe: float, ff_prev: float,
                 fe_prev: float, af: float, ae: float, rate: float, w: np.ndarray, e: int):
    """(track, fluct, slack, effort, c) of one step: the unweighted terms and the weighted
    cost c ≥ 0 (``rate`` = Σ Δa², computed with the actions), weights from lane ``e``."""
    track = (theta - ref) ** 2
    fluct = (ff - ff_prev) ** 2 + (fe - fe_prev) ** 2
    inv_band = w[P_INV_SLACK_BAND * L + e]
    slack = _slack_one(ff, inv_band) + _slack_one(fe, inv_band)
    effort = af * af + ae * ae
    cost = (w[P_W_TRACK * L + e] * track + w[P_W_FLUCT * L + e] * fluct
            + w[P_W_SLACK * L + e] * slack + w[P_W_EFFORT * L + e] * effort
            + w[P_W_RATE * L + e] * rate)
    return track, fluct, slack, effort, cost
