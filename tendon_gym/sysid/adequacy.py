"""Whether the model explains the logs, and what it may lack: the residual left against
the readings' own noise, and a score test that ranks the parameters not fitted by how
much freeing each would lower it."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from tendon_gym.core.config import EnvConfig
from tendon_gym.sysid.log import SENSOR_COLUMNS, Log
from tendon_gym.sysid.problem import _Problem, get_field, with_values
from tendon_gym.sysid.replay import simulate

#: the channels the adequacy ratio is taken over: the pot's and the tension sensors'
#: residual is their noise when the model explains the log; the encoders are nearly exact
#: (a count is 6e-5 rad), so theirs is set by the replay's start-state estimates instead
ADEQUACY_CHANNELS = ("pot", "tension_flexor", "tension_extensor")


#: the model explains the logs when its residual is at most this × the noise floor.
#: Measured (60 s excitation logs, the default five fitted): 1.01-1.06 on logs of the
#: model's own plant, nominal or off nominal; 18-21 with 3 N of tendon path friction
#: and 60 N·s/m of tendon damping left out of the fit
EXPLAINED = 1.5


def noise_floor(logs: list[Log]) -> dict[str, float]:
    """Per sensor column, the noise of the readings estimated from the logs themselves:
    the RMS second difference over √6 (white noise of σ has a second difference of
    variance 6σ²; a signal smooth at the control rate adds little to it)."""
    d2 = np.concatenate([np.diff(lg.sensors, n=2, axis=0) for lg in logs])
    sigma = np.sqrt(np.mean(d2 ** 2, axis=0) / 6.0)
    return dict(zip(SENSOR_COLUMNS, sigma.tolist(), strict=True))


def adequacy(residual_rms: dict[str, float], floor: dict[str, float]) -> dict[str, Any]:
    """Whether the model explains the logs: per channel the RMS residual over the noise
    floor, ``ratio`` their RMS over :data:`ADEQUACY_CHANNELS`, ``explained`` when it is
    at most :data:`EXPLAINED`."""
    per = {c: residual_rms[c] / floor[c] if floor[c] > 0 else math.inf
           for c in SENSOR_COLUMNS}
    ratio = float(np.sqrt(np.mean([per[c] ** 2 for c in ADEQUACY_CHANNELS])))
    return {"explained": bool(ratio <= EXPLAINED), "ratio": ratio, "threshold": EXPLAINED,
            "channels": per, "floor": floor, "residual_rms": residual_rms,
            "candidates": []}


def missing(prob: _Problem, fitted: EnvConfig, r: np.ndarray, jac: np.ndarray,
            candidates: list[str], top: int = 5) -> list[dict[str, Any]]:
    """The parameters not fitted, ranked by how much freeing each would lower the
    residual at the fit (a score test): with ``r`` the residual and ``jac`` its Jacobian
    in the fitted parameters, a candidate's column c (by a forward difference of its own)
    would remove (c⊥·r)² / (c⊥·c⊥) of r·r, c⊥ the part of c the fitted columns do not
    span. Each: ``name``, ``share`` (that fraction), ``start`` and ``estimate`` (its
    Gauss-Newton value). The best ``top`` (those with a share of at least 1e-3)."""
    names, cfgs, steps = [], [fitted], []
    for c in candidates:
        v = get_field(fitted, c)
        h = 1e-3 * abs(v) if v else 1e-4
        try:
            cfgs.append(with_values(fitted, [c], [v + h]))
        except ValueError:
            continue  # (a step the plant checks refuse)
        names.append(c)
        steps.append(h)
    if not names:
        return []
    sim = simulate(prob.logs, prob.seg, cfgs)
    res = (sim - prob.meas[None]) / prob.scale
    res = np.where(np.isfinite(res), res, 30.0)[:, :, prob.seg.burn_in:].reshape(len(cfgs), -1)
    cols = (res[1:] - res[0]) / np.array(steps)[:, None]  # (candidates, m)
    base_r = res[0]
    if jac.size:
        q, _ = np.linalg.qr(jac)
        cols = cols - (cols @ q) @ q.T
        r_perp = base_r - q @ (q.T @ base_r)
    else:
        r_perp = base_r
    rr = float(base_r @ base_r)
    out = []
    for name, c in zip(names, cols, strict=True):
        cc = float(c @ c)
        if cc <= 0 or rr <= 0:
            continue
        proj = float(c @ r_perp)
        share = proj ** 2 / cc / rr
        v = get_field(fitted, name)
        out.append({"name": name, "share": share, "start": v, "estimate": v - proj / cc})
    out.sort(key=lambda d: -d["share"])
    return [d for d in out if d["share"] >= 1e-3][:top]
