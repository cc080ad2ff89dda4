"""Fitting chosen plant constants to logs: least squares on the batched replay residual.

The residual: on every training segment (:mod:`tendon_gym.sysid.replay`), after its
burn-in, the simulated minus the measured sensor readings, each channel divided by its
scale (the spread of the measured channel, times ``1 / weight``), so that the pot, the
encoders and the tensions count alike. The parameters are searched in log space about
their starting values (within bounds, by default a factor 3 either way; a parameter that
starts at 0 is searched linearly within its bounds), by scipy's trust-region least squares
with a Jacobian from forward differences: the base point and one perturbation per
parameter are a population of candidate plants replayed in one vector env call.

Before the solve, :func:`identifiability` looks at the Jacobian at the start: a
parameter whose effect on the residual is negligible (flat) or that moves it the way
another one does (collinear) is reported and held at its starting value. After it: the
uncertainty from the curvature (a cluster-robust Gauss-Newton covariance, the segments
the independent units), the validation error on held-out segments before and after, and
an override dict and ``randomize=`` ranges for training on the fitted plant.

Whether the model explains the logs (:func:`adequacy`): the residual left on the
held-out segments against the noise of the readings estimated from the logs themselves
(:func:`noise_floor`). When it does not, the parameters not fitted are ranked by how much
freeing each would lower the residual (:func:`missing`, a score test from the Jacobian at
the fit), and the uncertainties are widened by the misfit.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from tendon_gym.core.config import EnvConfig
from tendon_gym.sysid.adequacy import EXPLAINED, adequacy, missing, noise_floor
from tendon_gym.sysid.log import SENSOR_COLUMNS, Log, check_encoders
from tendon_gym.sysid.problem import (
    _Problem,
    channel_rms,
    channel_scales,
    check_names,
    fittable,
    get_field,
    joint_rms,
    plant_overrides,
    with_values,
)
from tendon_gym.sysid.replay import cut

#: a parameter "moved" when it changed by more than this relative to its start
MOVED = 1e-4


@dataclass(frozen=True)
class FitSettings:
    """How a fit cuts, weighs and solves (units given)."""

    segment: float = 0.5  #: s, the length of a replayed segment
    burn_in: float = 0.05  #: s at each segment's start not scored (the estimate settles)
    validation: float = 0.2  #: fraction of each log's segments held out (its last ones)
    weights: tuple[float, ...] = (1.0, 1.0, 1.0, 1.0, 1.0)  #: per sensor column
    bound_factor: float = 3.0  #: default bounds: start / this … start × this
    diff_step: float = 1e-3  #: forward-difference step in log space
    max_iterations: int = 30  #: least-squares iterations (Jacobians) at most
    flat: float = 1e-3  #: a parameter is flat below this × the largest sensitivity
    collinear: float = 0.995  #: |correlation| of two sensitivities above which they are
    max_segments: int = 160  #: training segments used at most (evenly spread)

    def __post_init__(self) -> None:
        for name in ("segment", "bound_factor", "diff_step"):
            if not getattr(self, name) > 0:
                raise ValueError(f"FitSettings.{name} must be positive")
        if not 0.0 <= self.validation < 1.0:
            raise ValueError("FitSettings.validation must be in [0, 1)")
        if len(self.weights) != len(SENSOR_COLUMNS) or min(self.weights) < 0:
            raise ValueError(f"FitSettings.weights: {len(SENSOR_COLUMNS)} non-negative "
                             f"weights, for {SENSOR_COLUMNS}")
        if not 0 <= self.burn_in < self.segment:
            raise ValueError("FitSettings.burn_in must be in [0, segment)")


def identifiability(jac: np.ndarray, names: list[str], settings: FitSettings
                    ) -> dict[str, Any]:
    """From a residual Jacobian (m, n) in the search variables: each parameter's
    sensitivity (the column norm, relative to the largest), the correlations of the
    columns, and the parameters that are flat or collinear (with which)."""
    norms = np.linalg.norm(jac, axis=0)
    rel = norms / max(norms.max(), 1e-300)
    unit = jac / np.maximum(norms, 1e-300)
    corr = unit.T @ unit
    flat = [n for n, r in zip(names, rel, strict=True) if r < settings.flat]
    collinear = []
    for i in range(len(names)):
        for j in range(i + 1, len(names)):
            if names[i] not in flat and names[j] not in flat and \
                    abs(corr[i, j]) > settings.collinear:
                collinear.append((names[i], names[j], float(corr[i, j])))
    drop = set(flat) | {b for _, b, _ in collinear}
    return {"sensitivity": dict(zip(names, rel.tolist(), strict=True)),
            "correlation": corr.tolist(), "flat": flat, "collinear": collinear,
            "identifiable": [n for n in names if n not in drop]}


@dataclass
class FitResult:
    """What a fit found. ``values``/``start``/``std``: per fitted parameter (its units);
    ``identifiability``: :func:`identifiability` at the start; ``validation``: RMS joint
    error (°) and normalised residual on held-out segments, before and after;
    ``overrides``: ``gym.make`` keyword arguments of the fitted plant; ``randomize``:
    ranges of ± 2 standard deviations for training on what was measured."""

    names: list[str]
    start: dict[str, float]
    values: dict[str, float]
    std: dict[str, float]
    held: list[str]
    identifiability: dict[str, Any]
    validation: dict[str, dict[str, float]]
    iterations: int
    seconds: float
    segments: dict[str, int]
    base: EnvConfig
    config: EnvConfig
    history: list[float] = field(default_factory=list)
    #: per sensor column, the RMS residual left (held-out segments; their units)
    residual_rms: dict[str, float] = field(default_factory=dict)
    #: :func:`adequacy`: whether the model explains the logs, the ratio to the floor,
    #: the candidates (:func:`missing`) when it does not
    adequacy: dict[str, Any] = field(default_factory=dict)
    #: the standard deviations the curvature gives (``std`` is widened under misfit)
    std_curvature: dict[str, float] = field(default_factory=dict)
    #: whether any fitted parameter moved from its start (:data:`MOVED`)
    moved: bool = True

    @property
    def overrides(self) -> dict[str, dict[str, Any]]:
        """``gym.make`` keyword arguments that build the fitted plant: every constant of
        it that differs from the defaults, the fitted ones and those the fit started from
        (``--set``) alike."""
        return plant_overrides(self.config)

    @property
    def improved(self) -> bool:
        """Whether the fit lowered the held-out error (True without held-out segments)."""
        v = self.validation
        return not v or v["after"]["rms_residual"] <= v["before"]["rms_residual"] * 1.001

    @property
    def randomize(self) -> dict[str, dict[str, Any]]:
        out = {}
        for n, v in self.values.items():
            s = self.std.get(n, math.nan)
            if math.isfinite(s) and n not in self.held:
                lo = max(v - 2 * s, 0.0) if self.start[n] >= 0 else v - 2 * s
                out[n] = {"low": lo, "high": v + 2 * s, "relative": False}
        return out

    def to_json(self) -> dict[str, Any]:
        return {"parameters": {n: {"start": self.start[n], "fitted": self.values[n],
                                   "std": self.std.get(n), "relative_change":
                                   self.values[n] / self.start[n] - 1
                                   if self.start[n] else None,
                                   "held": n in self.held} for n in self.names},
                "identifiability": self.identifiability, "validation": self.validation,
                "iterations": self.iterations, "seconds": self.seconds,
                "segments": self.segments, "overrides": self.overrides,
                "randomize": self.randomize, "cost_history": self.history,
                "residual_rms": self.residual_rms, "adequacy": self.adequacy,
                "std_curvature": self.std_curvature, "moved": self.moved,
                "improved": self.improved}


def _inside(z: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """A start strictly inside the bounds: one on a bound (a parameter that starts at 0
    with bounds from 0) moves 5 % of the range in, where the trust-region solver can move
    it (on the bound its scaling holds it there)."""
    z = z.copy()
    gap = 0.05 * (hi - lo)
    z = np.where(z <= lo, lo + gap, z)
    return np.where(z >= hi, hi - gap, z)


def _bounds(names: list[str], start: np.ndarray, bounds: dict[str, tuple[float, float]],
            factor: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(log_scale, span, lo, hi) of the search variables."""
    log_scale = start > 0
    span = np.ones(len(names))
    lo, hi = np.empty(len(names)), np.empty(len(names))
    for k, n in enumerate(names):
        b = bounds.get(n)
        if log_scale[k]:
            a, c = b if b else (start[k] / factor, start[k] * factor)
            if not 0 < a <= start[k] <= c:
                raise ValueError(f"bounds of {n}: need 0 < low <= start ({start[k]:g}) "
                                 f"<= high, got {b}")
            lo[k], hi[k] = math.log(a / start[k]), math.log(c / start[k])
        else:
            if not b:
                raise ValueError(f"{n} starts at {start[k]:g}: give its bounds "
                                 "(section.field=low:high)")
            a, c = b
            if not a <= start[k] <= c or a == c:
                raise ValueError(f"bounds of {n}: need low <= start <= high, got {b}")
            span[k] = c - a
            lo[k], hi[k] = (a - start[k]) / span[k], (c - start[k]) / span[k]
    return log_scale, span, lo, hi


def sensitivities(logs: list[Log], names: list[str], base: EnvConfig | None = None,
                  settings: FitSettings | None = None) -> dict[str, Any]:
    """:func:`identifiability` of ``names`` at ``base``'s values on every segment of
    ``logs`` (what an experiment tells of each parameter, before any fit)."""
    base = base or EnvConfig()
    s = settings or FitSettings()
    check_names(names, base)
    seg = cut(logs, s.segment, s.burn_in, base.sim.dt)
    if len(seg) > s.max_segments:
        seg = seg.take(np.linspace(0, len(seg) - 1, s.max_segments).astype(int))
    start = np.array([get_field(base, n) for n in names])
    bounds = {n: (-1.0, 1.0) for n, v in zip(names, start, strict=True) if v <= 0}
    log_scale, span, _, _ = _bounds(names, start, bounds, s.bound_factor)
    prob = _Problem(logs, seg, base, names, start, log_scale, span,
                    channel_scales(logs, s.weights))
    return identifiability(prob.jacobian(np.zeros(len(names)), s.diff_step)[1], names, s)


def fit(logs: list[Log], names: list[str], base: EnvConfig | None = None,
        bounds: dict[str, tuple[float, float]] | None = None,
        settings: FitSettings | None = None, progress: Any = None,
        candidates: list[str] | None = None) -> FitResult:
    """Fit the fields ``names`` of ``base`` (default the nominal plant) to ``logs``.

    ``bounds``: per name (low, high) in its units (default start / 3 … start × 3; needed
    for a parameter that starts at 0). ``progress(text)``: called with a line per
    iteration (e.g. ``print``). ``candidates``: what :func:`missing` ranks when the model
    does not explain the logs (default every :func:`fittable` constant not fitted). See
    the module docstring for the method."""
    import scipy.optimize as so

    t0 = time.perf_counter()
    base = base or EnvConfig()
    s = settings or FitSettings()
    check_names(names, base)
    say = progress or (lambda text: None)
    dt = base.sim.dt
    for lg in logs:
        if abs(lg.dt - dt) > 1e-12:
            raise ValueError(f"{lg.name}: sampled at {lg.dt:g} s, the config's sim.dt is "
                             f"{dt:g} s")
        check_encoders(lg, base)
    seg = cut(logs, s.segment, s.burn_in, dt)
    val_idx, train_idx = [], []
    for i in range(len(logs)):  # each log's last segments are held out
        own = np.flatnonzero(seg.log == i)
        k = int(round(s.validation * len(own)))
        val_idx += list(own[len(own) - k:]) if k else []
        train_idx += list(own[:len(own) - k])
    train_idx = np.array(train_idx)
    if len(train_idx) > s.max_segments:
        train_idx = train_idx[np.linspace(0, len(train_idx) - 1, s.max_segments).astype(int)]
    train, val = seg.take(train_idx), seg.take(np.array(val_idx, dtype=int))
    start = np.array([get_field(base, n) for n in names])
    log_scale, span, lo, hi = _bounds(names, start, bounds or {}, s.bound_factor)
    scale = channel_scales(logs, s.weights)
    prob = _Problem(logs, train, base, names, start, log_scale, span, scale)
    z0 = np.zeros(len(names))
    say(f"fitting {', '.join(names)} on {len(train)} segments of {s.segment:g} s "
        f"({len(val)} held out)")
    r0, j0 = prob.jacobian(z0, s.diff_step)
    ident = identifiability(j0, names, s)
    for n in ident["flat"]:
        say(f"  {n}: not identifiable from these logs (its effect is "
            f"{ident['sensitivity'][n]:.1e} of the largest): held at {get_field(base, n):g}")
    for a, b, c in ident["collinear"]:
        say(f"  {b}: collinear with {a} (correlation {c:+.3f}): held at "
            f"{get_field(base, b):g}")
    free = [k for k, n in enumerate(names) if n in ident["identifiable"]]
    history = [float(0.5 * r0 @ r0)]
    cache: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}

    def full(zf: np.ndarray) -> np.ndarray:
        z = z0.copy()
        z[free] = zf
        return z

    def point(zf: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        key = zf.tobytes()
        if key not in cache:
            cache.clear()
            r, jac = prob.jacobian(full(zf), s.diff_step)
            cache[key] = (r, jac[:, free])
            history.append(float(0.5 * r @ r))
            say(f"  iteration {len(history) - 1}: cost {history[-1]:.6g}  "
                + ", ".join(f"{names[k]} {v:.5g}" for k, v in
                            zip(free, prob.values(full(zf))[free], strict=True)))
        return cache[key]

    zf = _inside(z0[free], lo[free], hi[free])
    if free:
        sol = so.least_squares(lambda z: point(z)[0], zf, jac=lambda z: point(z)[1],
                               bounds=(lo[free], hi[free]), method="trf", x_scale=1.0,
                               max_nfev=s.max_iterations, xtol=1e-6, ftol=1e-8)
        zf = sol.x
    z = full(zf)
    values = prob.values(z)
    r, jac = prob.jacobian(z, s.diff_step)
    std = _curvature_std(r, jac[:, free], values[free], log_scale[free], span[free],
                         len(train))
    fitted = with_values(base, names, values)
    validation = {}
    channels = channel_rms(r, scale, train)
    if len(val):
        vprob = _Problem(logs, val, base, names, start, log_scale, span, scale)
        rv = vprob.residuals(np.vstack([z0, z]))
        for label, cfg_r in (("before", rv[0]), ("after", rv[1])):
            validation[label] = {"rms_residual": float(np.sqrt(np.mean(cfg_r ** 2))),
                                 "rms_joint_error_deg": joint_rms(cfg_r, scale, val)}
        channels = channel_rms(rv[1], scale, val)
    residual = dict(zip(SENSOR_COLUMNS, channels.tolist(), strict=True))
    adequate = adequacy(residual, noise_floor(logs))
    std_curv = {names[k]: float(v) for k, v in zip(free, std, strict=True)}
    widen = 1.0
    if not adequate["explained"]:
        pool = [c for c in (candidates if candidates is not None else fittable(base))
                if c not in names]
        adequate["candidates"] = missing(prob, fitted, r, jac[:, free], pool)
        widen = adequate["ratio"]
        say(f"warning: the model does not explain the logs: the residual is "
            f"{adequate['ratio']:.1f}x the noise of the readings (at most {EXPLAINED} if "
            "it did); the uncertainties are widened by that factor")
        for c in adequate["candidates"]:
            say(f"  missing? {c['name']}: freeing it would remove {100 * c['share']:.0f} % "
                f"of the residual (estimate {c['estimate']:.4g}, now {c['start']:.4g})")
    adequate["std_method"] = (
        "curvature (cluster-robust Gauss-Newton covariance)" if widen == 1.0 else
        f"curvature × {widen:.3g}, the residual's ratio to the noise floor: the model does "
        "not explain the logs, so these bound the fit's spread under that misfit, not the "
        "error of a model that lacks an effect")
    moved = bool(np.any(np.abs(values[free] - start[free])
                        > MOVED * np.maximum(np.abs(start[free]), 1e-12)))
    return FitResult(
        names=list(names), start=dict(zip(names, start.tolist(), strict=True)),
        values=dict(zip(names, values.tolist(), strict=True)),
        std={k: v * widen for k, v in std_curv.items()},
        std_curvature=std_curv, adequacy=adequate, moved=moved,
        held=[n for n in names if n not in ident["identifiable"]], identifiability=ident,
        validation=validation, iterations=len(history) - 1,
        seconds=time.perf_counter() - t0, segments={"train": len(train), "validation": len(val),
                                                    "length_steps": seg.length},
        base=base, config=fitted, history=history, residual_rms=residual)


def _curvature_std(r: np.ndarray, jac: np.ndarray, values: np.ndarray,
                   log_scale: np.ndarray, span: np.ndarray, segments: int) -> np.ndarray:
    """Standard deviations of the parameters from the curvature of the fit, by the
    cluster-robust (sandwich) covariance H⁻¹ (Σ_s g_s g_sᵀ) H⁻¹ with H = JᵀJ and g_s = J_sᵀ
    r_s the gradient of segment s: the segments are the independent units (the samples
    of one segment are not: they share its state estimate), and what varies between them
    (noise, state estimates, misfit) is what the spread measures."""
    m, n = jac.shape
    if n == 0:
        return np.zeros(0)
    try:
        h_inv = np.linalg.inv(jac.T @ jac)
    except np.linalg.LinAlgError:
        return np.full(n, math.inf)
    js = jac.reshape(segments, -1, n)
    g = np.einsum("skn,sk->sn", js, r.reshape(segments, -1))
    meat = g.T @ g * segments / max(segments - 1, 1)
    cov = h_inv @ meat @ h_inv
    sd = np.sqrt(np.maximum(np.diag(cov), 0.0))
    return np.where(log_scale, values * sd, span * sd)
