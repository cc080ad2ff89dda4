"""Reading a run's learning curve (``learning_curve.csv``) and its selection yardstick."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np

import tendon_gym  # noqa: F401  (registers the envs)


def selection_reference(run: Path) -> str:
    """The controller a run's selection ratios are to (its ``selection_reference``)."""
    p = Path(run) / "run.json"
    cfg = (json.loads(p.read_text()).get("config") or {}) if p.exists() else {}
    return cfg.get("selection_reference") or "baseline-colocated"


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
