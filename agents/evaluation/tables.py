"""The comparison's tables and sentences: per task, ratios to the yardsticks with their
CIs, tracking, safety and smoothness; the shipped families against their targets."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd
from tendon_gym.agents.common.stats import paired_ratio
from tendon_gym.agents.evaluation.summary import ORACLE, REFERENCE, family_of


def paired_ratio_text(x: np.ndarray, y: np.ndarray, digits: int = 3) -> str:
    """:func:`paired_ratio` as a table cell, ``ratio [low, high]``."""
    return _fmt_ci(*paired_ratio(x, y), digits)


def _fmt_ci(mean: float, lo: float, hi: float, digits: int) -> str:
    if not math.isfinite(mean):
        return "–"
    return f"{mean:.{digits}f} [{lo:.{digits}f}, {hi:.{digits}f}]"


def _ratio_cell(r: pd.Series, col: str, digits: int = 3) -> str:
    if col not in r or pd.isna(r.get(col)):
        return "–"
    return _fmt_ci(r[col], r[f"{col}_ci_low"], r[f"{col}_ci_high"], digits)


def _ref_cell(r: pd.Series) -> str:
    if pd.isna(r.get("ratio_to_reference")):
        return "–"
    return _fmt_ci(r.ratio_to_reference, r.ratio_ci_low, r.ratio_ci_high, 3)


def _num(v: Any, digits: int) -> str:
    return f"{v:.{digits}f}" if pd.notna(v) else "–"


#: what each column of the tables means (printed under them)
LEGEND = [
    "Columns: **ratio** = the policy's mean cost over a controller's on the same episodes "
    "(lower is better; below 1 = better than it), with its 95 % CI: a paired bootstrap "
    "over episodes, and for a family (rows in bold) a two-level bootstrap over its "
    "training seeds and then their episodes. **to the paper's controller**: "
    f"`{REFERENCE}`, the yardstick. **to the strongest same-information controller**: "
    "the controller with the policy's own observation that costs least on that task and "
    "ends no episode early (named in the header; the paper's controller in either form "
    "and sensing, or the LQR). **to the privileged MPC**: the bound, the sampling MPC that "
    "plans on the true model and state and knows the reference's future (its first "
    "episodes only; the ratio is on those); where a policy costs less than it on a task, "
    "the header says so: there it is no bound. **RMS error**: of the "
    "joint angle. **held angle / target**: where the joint rests at the end of each held "
    "target (1 = on it; – on tasks without holds). **slack steps**, **terminated**: per "
    "episode. **action rate**: mean |Δa| per step as a multiple of the paper's "
    "controller's.",
]


def beaten(task_rows: pd.DataFrame) -> bool:
    """Whether a policy of one task's summary rows costs less than the privileged MPC."""
    if "ratio_to_oracle" not in task_rows:
        return False
    others = task_rows[task_rows.policy != ORACLE]
    return bool((others.ratio_to_oracle < 1.0).any())


def mpc_column(task_rows: pd.DataFrame) -> str:
    """The header of the ratio to the privileged MPC on one task: it is called a bound
    nowhere, and where a policy beats it the header says so."""
    return ("ratio to the privileged MPC (beaten here: no bound)" if beaten(task_rows)
            else "ratio to the privileged MPC")


def markdown_table(summary: pd.DataFrame, episodes: int, seed: int,
                   details: bool = True, preview: dict[str, Any] | None = None) -> str:
    """Per task: the comparison table (ratios to the yardsticks, tracking, safety and
    smoothness), then with ``details`` a second table of costs and tensions; the legend
    once, after them. Pooled families in bold. ``preview``: the reference preview every
    policy saw (said above the tables)."""
    lines = []
    if preview:
        lines += [f"Every policy, the controllers included, sees the reference "
                  f"{preview['preview_points']} times {preview['preview_spacing']:g} s ahead "
                  "(task.preview_points, preview_spacing).", ""]
    for task, t in summary.groupby("task", sort=False):
        best = t.strongest_controller.dropna() if "strongest_controller" in t else []
        best = best.iloc[0] if len(best) else None
        oracle = "ratio_to_oracle" in t and t.ratio_to_oracle.notna().any()
        mpc_header = mpc_column(t) if oracle else ""
        rows, more = [], []
        for _, r in t.iterrows():
            name = (f"**{r.policy}** ({r.pooled_seeds} seeds)" if r.pooled_seeds
                    else r.policy)
            row = {"policy": name, "ratio to the paper's controller [95 % CI]": _ref_cell(r)}
            if best is not None:
                row[f"ratio to the strongest same-information controller ({best})"] = (
                    _ratio_cell(r, "ratio_to_strongest"))
            if oracle:
                row[mpc_header] = _ratio_cell(r, "ratio_to_oracle")
            row.update({"RMS error (°)": _num(r.rms_error_deg, 2),
                        "held angle / target": _num(r.hold_gain, 3),
                        "slack steps": _num(r.slack_steps, 1),
                        "terminated": _num(r.terminated, 2),
                        "action rate (x paper's)": _num(r.get("action_rate_ratio"), 2),
                        "episodes": str(int(r.episodes))})
            rows.append(row)
            more.append({"policy": name,
                         "cost, mean [95 % CI]": _fmt_ci(r.cost, r.cost_ci_low,
                                                         r.cost_ci_high, 1),
                         "cost IQM": _num(r.cost_iqm, 1),
                         **{f"cost: {k}": _num(r[f"cost_{k}"], 1)
                            for k in ("track", "fluct", "slack", "rate")},
                         "tension p95 (N)": _num(r.tension_p95_N, 1),
                         "tension max (N)": _num(r.tension_max_N, 1)})
        lines += [f"#### {task} (up to {episodes} episodes per policy, seeds {seed}-"
                  f"{seed + episodes - 1})", "", pd.DataFrame(rows).to_markdown(index=False),
                  ""]
        if details:
            lines += [f"Costs and tensions on {task}:", "",
                      pd.DataFrame(more).to_markdown(index=False), ""]
    return "\n".join(lines + LEGEND + [""])


#: what a shipped family must do, pooled over its seeds, on every task evaluated
#: (TendonArm-v2's default task and the paper's tasks). A residual family: a cost ratio to
#: the strongest controller with its information of at most RATIO_TARGET with the 95 %
#: CI's upper end below 1, every seed alone at most SEED_TARGET, no slack step and no
#: termination in any episode, an action rate at most RATE_TARGET × the paper's
#: controller's, and on tasks that hold their targets a hold gain of at least HOLD_TARGET.
#: A family from scratch (no base controller): at most SCRATCH_TARGET × the paper's
#: controller in tracking form (TRACKING_FORM).
RATIO_TARGET, SEED_TARGET, RATE_TARGET, HOLD_TARGET = 0.90, 1.0, 1.5, 0.97
SCRATCH_TARGET = 1.0


TRACKING_FORM = "baseline-tracking-colocated"


TARGET_TASKS = ("moves", "step", "sine", "chirp")


def _worst_seed(summary: pd.DataFrame, family: str, task: str) -> float:
    """The highest ratio to the strongest controller of ``family``'s seeds on ``task``."""
    seeds = summary[(summary.task == task) & (summary.pooled_seeds == 0)
                    & (summary.policy != family) & (summary.policy.map(family_of) == family)]
    return float(seeds.ratio_to_strongest.max()) if len(seeds) else float("nan")


def family_met(r: pd.Series, residual: bool, worst_seed: float) -> bool:
    """Whether a pooled family's row ``r`` meets its kind's targets (above)."""
    if not residual:
        return bool(r[f"ratio_to_{TRACKING_FORM}"] <= SCRATCH_TARGET)
    held = pd.notna(r.hold_gain)
    return bool(r.ratio_to_strongest <= RATIO_TARGET and r.ratio_to_strongest_ci_high < 1.0
                and worst_seed <= SEED_TARGET
                and r.slack_steps == 0 and r.terminated == 0
                and r.action_rate_ratio <= RATE_TARGET
                and (not held or r.hold_gain >= HOLD_TARGET))


def targets_table(summary: pd.DataFrame, residual: set[str] | frozenset[str] = frozenset()
                  ) -> str:
    """Every pooled family (≥ 2 seeds) against its targets (above; ``residual``: the
    families with a base controller), per task: its ratio to the strongest controller with
    its information (with CI, and its worst seed's), to the tracking form and to the
    privileged MPC (marked where a policy beats it on the task), hold gain, slack steps,
    terminations, action rate against the paper's controller's, and whether every target
    is met ("" when there is no pooled family or no tracking form)."""
    col = f"ratio_to_{TRACKING_FORM}"
    if col not in summary:
        return ""
    rows = []
    for _, r in summary[summary.pooled_seeds > 0].iterrows():
        if r.task not in TARGET_TASKS or pd.isna(r.get(col)):
            continue
        worst = _worst_seed(summary, r.policy, r.task)
        rows.append({
            "family (seeds)": f"{r.policy} ({r.pooled_seeds})", "task": r.task,
            "kind": "residual" if r.policy in residual else "from scratch",
            "ratio to the strongest [95 % CI]": _ratio_cell(r, "ratio_to_strongest")
            + f" ({r.strongest_controller})",
            "worst seed": _num(worst, 3),
            "ratio to the tracking form": _ratio_cell(r, col),
            "ratio to the privileged MPC": _ratio_cell(r, "ratio_to_oracle") + (
                " (beaten on this task: no bound)" if beaten(summary[summary.task == r.task])
                else ""),
            "hold gain": _num(r.hold_gain, 3),
            "slack steps / episode": f"{r.slack_steps:.2f}",
            "terminated": f"{r.terminated:.2f}",
            "action rate (x paper's)": f"{r.action_rate_ratio:.2f}",
            "met": "**yes**" if family_met(r, r.policy in residual, worst) else "no"})
    return pd.DataFrame(rows).to_markdown(index=False) if rows else ""


def verdicts(summary: pd.DataFrame, only: list[str] | None = None) -> list[str]:
    """One sentence per policy and task (``only``: for these policies): its cost against
    the paper's controller's and against the strongest controller with the same
    information, with the 95 % CIs, and which controllers that strongest one was chosen
    among (those ``summary`` holds)."""
    from tendon_gym.agents.learning.policies import CONTROLLERS

    out = []
    for _, r in summary.iterrows():
        if only is not None and r.policy not in only:
            continue
        if r.policy == REFERENCE or pd.isna(r.get("ratio_to_reference")):
            continue
        pooled = f" ({r.pooled_seeds} seeds pooled)" if r.pooled_seeds else ""
        text = (f"{r.policy}{pooled} costs {r.ratio_to_reference:.3f}x the paper's "
                f"controller on {r.task} [{r.ratio_ci_low:.3f}, {r.ratio_ci_high:.3f}]")
        best = r.get("strongest_controller")
        if isinstance(best, str) and best != r.policy and pd.notna(r.get("ratio_to_strongest")):
            seen = [c for c in CONTROLLERS if ((summary.task == r.task)
                                                & (summary.policy == c)).any()]
            among = (f"of all {len(seen)}" if len(seen) == len(CONTROLLERS) else
                     f"of the {len(seen)} evaluated, {', '.join(seen)}; not of all "
                     f"{len(CONTROLLERS)}")
            text += (f" and {r.ratio_to_strongest:.3f}x the strongest controller with its "
                     f"information ({among}), {best} [{r.ratio_to_strongest_ci_low:.3f}, "
                     f"{r.ratio_to_strongest_ci_high:.3f}]")
            text += ": " + _word(r.ratio_to_strongest_ci_low,
                                 r.ratio_to_strongest_ci_high) + " it."
        else:
            text += ": " + _word(r.ratio_ci_low, r.ratio_ci_high) + " it."
        out.append(text)
    return out


def _word(lo: float, hi: float) -> str:
    return "better than" if hi < 1.0 else "worse than" if lo > 1.0 else "not told apart from"
