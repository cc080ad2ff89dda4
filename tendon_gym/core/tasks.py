"""Joint references θ_ref(t) (rad) and their rates (rad/s), compiled.

- ``step``: 0 until ``step_time``, then ``step_size`` (paper: 25°, Figs 7-9).
- ``sine``: ``amplitude`` · sin(2π f t + ``phase``) (paper: 2 Hz, Figs 10-11).
- ``random_steps``: a new target uniform in ±``target_range`` after holds drawn uniform in
  [``hold_min``, ``hold_max``] s, the first at t = 0 (v1's default task).
- ``chirp``: amplitude · sin(φ(t) + phase) with the frequency rising linearly from ``chirp_f0`` to
  ``chirp_f1`` over ``chirp_duration``, then held.
- ``moves`` (v2's default task): from 0, moves to targets uniform in ±``target_range``,
  each followed by a hold drawn in [``hold_min``, ``hold_max``] s. A move of distance D
  takes a time T drawn in [``move_time_min``, ``move_time_max``], lengthened to
  T ≥ c_v D / ``move_speed_max`` and T² ≥ c_a D / ``move_accel_max`` (c_v, c_a: the
  profile's peak speed and acceleration for D = T = 1, ``params.MOVE_PEAKS``), and
  follows ``move_profile``: minimum jerk, s(u) = 10u³ − 15u⁴ + 6u⁵ of the distance at the
  fraction u of T, or a trapezoidal speed (a third of T each accelerating, cruising,
  braking). The move after the current one is drawn when the current one starts, so the
  reference is known ``move_time_min + hold_min`` ahead (the preview).
Random targets come from the env's kernel generator, so they follow ``reset(seed=...)``.

Preview (``preview_points`` K > 0; not random_steps): the references at t + k ·
``preview_spacing``, k = 1 … K, are staged as the observation entries after the
:data:`~tendon_gym.core.layout.OBS` ones.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from tendon_gym.core.jit import JIT
from tendon_gym.core.layout import (
    P_AMP,
    P_CDUR,
    P_CF0,
    P_CF1,
    P_DT,
    P_FREQ,
    P_HOLD_MAX,
    P_HOLD_MIN,
    P_JLIM,
    P_MOVE_KA,
    P_MOVE_KV,
    P_MOVE_PROFILE,
    P_MOVE_TMAX,
    P_MOVE_TMIN,
    P_NPREV,
    P_PHASE,
    P_PREV_STEPS,
    P_STEP_SIZE,
    P_STEP_TIME,
    P_TASK,
    P_TRANGE,
    PROFILE_MINJERK,
    S_MOVE_DUR,
    S_MOVE_END,
    S_MOVE_FROM,
    S_MOVE_T0,
    S_MOVE_TO,
    S_NEXT_DUR,
    S_NEXT_HOLD,
    S_NEXT_TO,
    S_REF,
    S_REF_NEXT,
    S_REF_RATE,
    S_REF_TARGET,
    S_STEP,
    TASK_CHIRP,
    TASK_MOVES,
    TASK_RANDOM_STEPS,
    TASK_SINE,
    TASK_STEP,
    W_PREVIEW,
    W_STATE,
    W_STRIDE,
)
from tendon_gym.core.rng import uniform

TWO_PI = 2.0 * math.pi
L = W_STRIDE  # row length of a lane block: entry [row * L + e] is lane e's value
S0 = W_STATE


@njit(**JIT)
def _profile(u: float, kind: int) -> tuple[float, float]:
    """(s, ds/du): the fraction of a move's distance covered at the fraction ``u`` ∈ [0, 1]
    of its time, and its slope, for profile ``kind`` (PROFILE_*)."""
    if kind == PROFILE_MINJERK:
        u2 = u * u
        return u2 * u * (10.0 - 15.0 * u + 6.0 * u2), 30.0 * u2 * (1.0 - u) * (1.0 - u)
    if u < 1.0 / 3.0:  # trapezoidal speed: accelerate, cruise at 3/2, brake
        return 2.25 * u * u, 4.5 * u
    if u > 2.0 / 3.0:
        v = 1.0 - u
        return 1.0 - 2.25 * v * v, 4.5 * v
    return 1.5 * u - 0.25, 1.5


@njit(**JIT)
def _move(start: float, target: float, t0: float, dur: float, t: float,
          kind: int) -> tuple[float, float]:
    """(θ, θ̇) at time ``t`` of the move from ``start`` at ``t0`` to ``target`` taking
    ``dur`` s, then held."""
    u = min(max((t - t0) / dur, 0.0), 1.0)
    s, ds = _profile(u, kind)
    d = target - start
    return start + d * s, d * ds / dur


@njit(**JIT)
def _moves_at(w: np.ndarray, e: int, t: float) -> tuple[float, float]:
    """The moves reference of lane ``e`` at time ``t`` (s), from its current move (before
    that move's hold ends) or the next one drawn ahead (up to the end of its own move)."""
    kind = int(w[P_MOVE_PROFILE * L + e])
    end = w[(S0 + S_MOVE_END) * L + e]
    if t < end:
        return _move(w[(S0 + S_MOVE_FROM) * L + e], w[(S0 + S_MOVE_TO) * L + e],
                     w[(S0 + S_MOVE_T0) * L + e], w[(S0 + S_MOVE_DUR) * L + e], t, kind)
    return _move(w[(S0 + S_MOVE_TO) * L + e], w[(S0 + S_NEXT_TO) * L + e], end,
                 w[(S0 + S_NEXT_DUR) * L + e], t, kind)


@njit(**JIT)
def _next_moves(w: np.ndarray, g: np.ndarray, e: int, t: float) -> None:
    """Advance lane ``e``'s moves to time ``t``: while the current move's hold is over,
    the next move becomes the current one and the one after it is drawn (target,
    move time within the limits, hold: three draws, in that order). From the zeroed state
    of a reset, the first pass makes an empty move at 0 and the second the first move."""
    frm, to = (S0 + S_MOVE_FROM) * L + e, (S0 + S_MOVE_TO) * L + e
    t0, dur, end = (S0 + S_MOVE_T0) * L + e, (S0 + S_MOVE_DUR) * L + e, (S0 + S_MOVE_END) * L + e
    nto, ndur, nhold = ((S0 + S_NEXT_TO) * L + e, (S0 + S_NEXT_DUR) * L + e,
                        (S0 + S_NEXT_HOLD) * L + e)
    while t >= w[end]:
        w[frm], w[to], w[t0], w[dur] = w[to], w[nto], w[end], w[ndur]
        w[end] = w[t0] + w[ndur] + w[nhold]
        target = w[P_TRANGE * L + e] * (2.0 * uniform(g, e) - 1.0)
        dist = abs(target - w[to])
        m0, m1 = w[P_MOVE_TMIN * L + e], w[P_MOVE_TMAX * L + e]
        move = m0 + (m1 - m0) * uniform(g, e)
        move = max(move, w[P_MOVE_KV * L + e] * dist, math.sqrt(w[P_MOVE_KA * L + e] * dist))
        h0, h1 = w[P_HOLD_MIN * L + e], w[P_HOLD_MAX * L + e]
        w[nto], w[ndur], w[nhold] = target, move, h0 + (h1 - h0) * uniform(g, e)


@njit(**JIT)
def _rule_at(w: np.ndarray, e: int, kind: int, t: float) -> tuple[float, float]:
    """(θ_ref, θ̇_ref) of a task given by a rule of time (step, sine, chirp) or drawn
    ahead (moves) at time ``t`` (s); (0, 0) for random_steps (drawn as it goes)."""
    amp = w[P_AMP * L + e]
    ref, rate = 0.0, 0.0
    if kind == TASK_STEP:
        ref = w[P_STEP_SIZE * L + e] * (t >= w[P_STEP_TIME * L + e])
    elif kind == TASK_SINE:
        om = TWO_PI * w[P_FREQ * L + e]
        phi = om * t + w[P_PHASE * L + e]
        ref, rate = amp * math.sin(phi), amp * om * math.cos(phi)
    elif kind == TASK_CHIRP:
        f0, f1, dur = w[P_CF0 * L + e], w[P_CF1 * L + e], w[P_CDUR * L + e]
        if t < dur:
            f = f0 + (f1 - f0) * t / dur
            phase = TWO_PI * (f0 * t + 0.5 * (f1 - f0) * t * t / dur)
        else:
            f = f1
            phase = TWO_PI * (0.5 * (f0 + f1) * dur + f1 * (t - dur))
        phase += w[P_PHASE * L + e]
        ref, rate = amp * math.sin(phase), amp * TWO_PI * f * math.cos(phase)
    elif kind == TASK_MOVES:
        ref, rate = _moves_at(w, e, t)
    return ref, rate


@njit(**JIT)
def reference_lanes(w: np.ndarray, rng: np.ndarray, lo: int, m: int) -> None:
    """θ_ref (rad) and dθ_ref/dt (rad/s) of lanes 0 … m−1 at their time step · dt, into
    their ``S_REF, S_REF_RATE`` state rows, and the preview points into the staged rows
    ``W_PREVIEW + k``; advances the random-step and move schedules with draws from
    generators lo … lo+m−1. (A lane loop in one function: per-lane calls that take
    arrays cost reference-count updates.)"""
    g = rng[lo:lo + m]
    for e in range(m):
        step, dt = w[(S0 + S_STEP) * L + e], w[P_DT * L + e]
        t = step * dt
        kind = int(w[P_TASK * L + e])
        if kind == TASK_RANDOM_STEPS:
            target, nxt = (S0 + S_REF_TARGET) * L + e, (S0 + S_REF_NEXT) * L + e
            while t >= w[nxt]:
                w[target] = w[P_TRANGE * L + e] * (2.0 * uniform(g, e) - 1.0)
                h0, h1 = w[P_HOLD_MIN * L + e], w[P_HOLD_MAX * L + e]
                w[nxt] += h0 + (h1 - h0) * uniform(g, e)
            ref, rate = w[target], 0.0
        else:
            if kind == TASK_MOVES:
                _next_moves(w, g, e, t)
            ref, rate = _rule_at(w, e, kind, t)
        w[(S0 + S_REF) * L + e], w[(S0 + S_REF_RATE) * L + e] = ref, rate
        spacing, lim = w[P_PREV_STEPS * L + e], w[P_JLIM * L + e]
        for k in range(int(w[P_NPREV * L + e])):
            r = _rule_at(w, e, kind, (step + (k + 1) * spacing) * dt)[0]
            w[(W_PREVIEW + k) * L + e] = min(max(r, -lim), lim)
