"""Reading a run's learning curve (``learning_curve.csv``) and its selection yardstick."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np

import tendon_gym  # noqa: F401  (registers the envs)


def selection_reference(run: Path) -> str:
    """The controller a run's selection ratios are to (its ``selection_reference``)."""
    return run_config(run).get("selection_reference") or "baseline-colocated"


def run_config(run: Path) -> dict:
    """A run's resolved config (run.json's ``config``; empty without one)."""
    p = Path(run) / "run.json"
    return (json.loads(p.read_text()).get("config") or {}) if p.exists() else {}


def best_key(score: float, hold_gain: float, least: float | None) -> tuple[bool, float]:
    """What the best model is the lowest of: (short of the hold gain ``least``, score). A
    model whose hold gain is below ``least`` is kept only until one reaches it; without a
    gate (``least`` None) or a held target (NaN gain) the score alone decides."""
    short = least is not None and bool(np.isfinite(hold_gain)) and hold_gain < least
    return short, float(score)


def best_index(run: Path, curve: dict[str, np.ndarray]) -> int:
    """The row of ``curve`` (the run's learning curve) whose model is its best_model.zip:
    the lowest :func:`best_key` under the run's ``selection_hold_gain``, the first of
    equals."""
    least = run_config(run).get("selection_hold_gain")
    gains = curve.get("hold_gain", np.full(len(curve["eval_score"]), np.nan))
    keys = [best_key(s, g, least) for s, g in zip(curve["eval_score"], gains, strict=True)]
    return min(range(len(keys)), key=keys.__getitem__)


def read_curve_rows(csv_path: Path) -> list[dict[str, str]]:
    """The rows of a learning_curve.csv (the decisions column named so also in curves
    written before it was renamed from timesteps)."""
    with open(csv_path) as fh:
        rows = list(csv.DictReader(fh))
    for r in rows:
        if "decisions" not in r and "timesteps" in r:
            r["decisions"] = r.pop("timesteps")
        r.setdefault("eval_score", r.get("eval_cost_mean", "nan"))
    return rows


def read_curve(csv_path: Path) -> dict[str, np.ndarray]:
    """A run's learning_curve.csv as columns (CURVE_COLUMNS; empty if it has no rows)."""
    rows = read_curve_rows(csv_path)
    return {k: np.array([float(r[k]) for r in rows]) for k in (rows[0] if rows else {})}
