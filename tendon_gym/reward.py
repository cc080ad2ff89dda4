"""Reward terms and their weighting.

Unweighted terms of one control step (true quantities, not sensor readings):

    track  = (θ_j − θ_ref)²                                   rad²
    fluct  = (F_f − F_f,prev)² + (F_e − F_e,prev)²             N² (tension change per step)
    slack  = Σ_k clip(1 − F_k / slack_band, 0, 1)²             0..2 (1 per fully slack tendon)
    effort = a_f² + a_e²                                      0..2 (normalised action)

    r = −(w_track·track + w_fluct·fluct + w_slack·slack + w_effort·effort)   ≤ 0

On a terminating step, −terminal_step_cost × (steps left in the episode) is added, so that
ending an episode early never pays.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from tendon_gym._jit_cache import JIT
from tendon_gym.layout import (
    P_INV_SLACK_BAND,
    P_W_EFFORT,
    P_W_FLUCT,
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
                 fe_prev: float, af: float, ae: float, w: np.ndarray, e: int):
    """(track, fluct, slack, effort, reward) of one step, weights from lane ``e`` of ``w``."""
    track = (theta - ref) ** 2
    fluct = (ff - ff_prev) ** 2 + (fe - fe_prev) ** 2
    inv_band = w[P_INV_SLACK_BAND * L + e]
    slack = _slack_one(ff, inv_band) + _slack_one(fe, inv_band)
    effort = af * af + ae * ae
    reward = -(w[P_W_TRACK * L + e] * track + w[P_W_FLUCT * L + e] * fluct
               + w[P_W_SLACK * L + e] * slack + w[P_W_EFFORT * L + e] * effort)
    return track, fluct, slack, effort, reward
