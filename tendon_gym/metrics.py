"""Performance metrics of recorded trajectories (pure numpy; angles in rad unless noted)."""

from __future__ import annotations

import numpy as np


def step_metrics(t: np.ndarray, theta: np.ndarray, t_step: float, target: float,
                 start: float = 0.0) -> dict[str, float]:
    """Rise time (10-90 %, s), overshoot (%), 2 % settling time (s, from the step),
    steady-state error (rad, mean of the last 10 % of the record)."""
    after = t >= t_step
    ts, y = t[after] - t_step, theta[after]
    span = target - start
    frac = (y - start) / span
    i10 = int(np.argmax(frac >= 0.1)) if np.any(frac >= 0.1) else len(y) - 1
    i90 = int(np.argmax(frac >= 0.9)) if np.any(frac >= 0.9) else len(y) - 1
    outside = np.abs(y - target) > 0.02 * abs(span)
    if not outside.any():
        settle = 0.0
    elif outside[-1]:
        settle = float("inf")  # still outside the band at the end of the record
    else:
        settle = float(ts[np.flatnonzero(outside)[-1] + 1])
    tail = y[-max(len(y) // 10, 1):]
    return {
        "rise_time_s": float(ts[i90] - ts[i10]),
        "overshoot_pct": float(max(0.0, (np.max(frac) - 1.0) * 100.0)),
        "settling_time_s": settle,
        "steady_state_error_deg": float(np.degrees(abs(np.mean(tail) - target))),
    }


def _fit_sinusoids(t: np.ndarray, ys: tuple[np.ndarray, ...], frequency: float,
                   skip_periods: int) -> list[np.ndarray]:
    """Least-squares (a, b, c) of a sin(ωt) + b cos(ωt) + c for each signal, after
    ``skip_periods`` periods."""
    keep = t >= skip_periods / frequency
    w = 2 * np.pi * frequency
    basis = np.column_stack([np.sin(w * t[keep]), np.cos(w * t[keep]), np.ones(keep.sum())])
    return [np.linalg.lstsq(basis, y[keep], rcond=None)[0] for y in ys]


def phase_lag_ms(t: np.ndarray, ref: np.ndarray, theta: np.ndarray, frequency: float,
                 skip_periods: int = 1) -> float:
    """Lag (ms) of ``theta`` behind a sinusoidal ``ref`` of ``frequency`` (Hz), from the
    phases of least-squares sinusoid fits after ``skip_periods`` periods."""
    (a_r, b_r, _), (a_y, b_y, _) = _fit_sinusoids(t, (ref, theta), frequency, skip_periods)
    dphi = np.arctan2(b_r, a_r) - np.arctan2(b_y, a_y)
    dphi = (dphi + np.pi) % (2 * np.pi) - np.pi
    return float(dphi / (2 * np.pi * frequency) * 1000.0)


def amplitude_ratio(t: np.ndarray, ref: np.ndarray, theta: np.ndarray, frequency: float,
                    skip_periods: int = 1) -> float:
    """|θ| / |θ_ref| of the fitted sinusoids."""
    cr, cy = _fit_sinusoids(t, (ref, theta), frequency, skip_periods)
    return float(np.hypot(cy[0], cy[1]) / np.hypot(cr[0], cr[1]))


def tension_metrics(f_f: np.ndarray, f_e: np.ndarray) -> dict[str, float]:
    """Mean, std and min of each tension (N) and the mean per-step change (N)."""
    return {
        "tension_flexor_mean_N": float(np.mean(f_f)),
        "tension_flexor_std_N": float(np.std(f_f)),
        "tension_extensor_mean_N": float(np.mean(f_e)),
        "tension_extensor_std_N": float(np.std(f_e)),
        "tension_min_N": float(min(np.min(f_f), np.min(f_e))),
        "tension_fluctuation_N": float(np.mean(np.abs(np.diff(f_f))) + np.mean(
            np.abs(np.diff(f_e)))) if len(f_f) > 1 else 0.0,
    }


def tracking_metrics(theta: np.ndarray, ref: np.ndarray) -> dict[str, float]:
    """RMS and max tracking error (deg)."""
    e = np.degrees(theta - ref)
    return {"rms_error_deg": float(np.sqrt(np.mean(e**2))),
            "max_error_deg": float(np.max(np.abs(e)))}


def hold_metrics(theta: np.ndarray, ref: np.ndarray, dt: float, min_hold: float = 0.3,
                 window: float = 0.05) -> dict[str, float]:
    """Where the joint comes to rest under a held target.

    Every stretch of constant reference lasting at least ``min_hold`` s is a hold; its
    held angle is θ averaged over the hold's last ``window`` s. ``hold_error_deg`` is the
    mean |held angle − target| (°); ``hold_gain`` the least-squares slope of the held
    angles on the targets through the origin, Σ θ_held·θ_ref / Σ θ_ref²: 1 for a
    controller that reaches its targets, below 1 for one that stops short of them towards
    0 (the centre of the random targets). Both are NaN without a hold (a sine), the gain
    also when every held target is 0.
    """
    n_min, n_win = max(int(round(min_hold / dt)), 1), max(int(round(window / dt)), 1)
    bounds = np.concatenate([[0], np.flatnonzero(np.diff(ref) != 0) + 1, [len(ref)]])
    held, target = [], []
    for a, b in zip(bounds[:-1], bounds[1:], strict=True):
        if b - a >= n_min:
            held.append(float(np.mean(theta[b - n_win:b])))
            target.append(float(ref[a]))
    if not held:
        return {"hold_error_deg": float("nan"), "hold_gain": float("nan")}
    h, r = np.array(held), np.array(target)
    rr = float(np.dot(r, r))
    return {"hold_error_deg": float(np.degrees(np.mean(np.abs(h - r)))),
            "hold_gain": float(np.dot(h, r) / rr) if rr > 0 else float("nan")}
