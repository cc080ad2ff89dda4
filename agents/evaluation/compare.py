"""Scoring several policies on the same tasks, seeds and metrics (``evaluate.py``).

Every policy runs the same episodes: one native vector env per task, env i reset with
seed ``seed + i``. Per episode: the env's own cost (``info["cost"]`` summed, in total and
per term), tracking, tension and action-rate metrics (:func:`episode_metrics`). Per
policy and task: mean, interquartile mean (IQM) and a 95 % bootstrap CI of the cost, and
the paired ratio of its mean cost to the reference policy's (``baseline-colocated``) with
a paired bootstrap CI (``scipy.stats.bootstrap``, BCa, over the shared seeds). Run
folders named ``NAME_sK`` (one per training seed) are also pooled into a family row.
"""

from __future__ import annotations

import math
import re
import time
import warnings
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from tendon_gym.agents.common.io import (  # noqa: E402
    atomic_savefig,
    atomic_write_bytes,
    atomic_write_json,
)
from tendon_gym.agents.learning.policies import load_policy  # noqa: E402
from tendon_gym.agents.common.rollout import TERMS, Episode, run_episodes  # noqa: E402

from tendon_gym.env import DEFAULT_HORIZON  # noqa: E402
from tendon_gym.metrics import hold_metrics, tension_metrics, tracking_metrics  # noqa: E402
from tendon_gym.core.params import RewardParams  # noqa: E402

REFERENCE = "baseline-colocated"
#: per-episode metrics, in the order of the CSV columns, with readable headers + units
METRICS = {
    "cost": "cost",
    **{f"cost_{t}": f"cost: {t}" for t in TERMS},
    "cost_terminal": "cost: steps lost to termination",
    "rms_error_deg": "RMS error (°)",
    "max_error_deg": "max error (°)",
    "hold_error_deg": "error at the end of held targets (°)",
    "hold_gain": "held angle / target",
    "tension_flexor_mean_N": "flexor tension mean (N)",
    "tension_flexor_std_N": "flexor tension std (N)",
    "tension_extensor_mean_N": "extensor tension mean (N)",
    "tension_extensor_std_N": "extensor tension std (N)",
    "tension_fluctuation_N": "tension change per step (N)",
    "tension_p95_N": "tension p95 (N)",
    "tension_max_N": "tension max (N)",
    "tension_min_N": "tension min (N)",
    "action_rate": "action rate |Δa| per step",
    "slack_steps": "slack steps",
    "terminated": "terminated (fraction)",
}
_WEIGHTS = {"track": "w_track", "fluct": "w_fluct", "slack": "w_slack",
            "effort": "w_effort", "rate": "w_rate"}


def episode_metrics(ep: Episode, reward: RewardParams, horizon: int,
                    vmax: float, dt: float) -> dict[str, float]:
    """The comparison metrics of one episode. ``cost`` is the env's (summed
    ``info["cost"]``); ``cost_<term>`` its weighted terms before the per-step cap
    (they add up to ``cost`` unless a step reached the cap), ``cost_terminal`` the steps
    a termination left out × ``terminal_step_cost``; ``action_rate`` the mean over steps
    of |a_t − a_{t−1}|, averaged over both motors (a normalised to ±1); ``hold_*`` where
    the joint rests under held targets (:func:`~tendon_gym.metrics.hold_metrics`; NaN on a
    task without holds), ``dt`` the control period (s)."""
    m: dict[str, float] = {"cost": ep.total_cost}
    for t in TERMS:
        m[f"cost_{t}"] = float(getattr(reward, _WEIGHTS[t]) * np.sum(ep.terms[t]))
    left = max(horizon - len(ep.reward), 0) if ep.terminated else 0
    m["cost_terminal"] = float(reward.terminal_step_cost * left)
    m.update(tracking_metrics(ep.theta, ep.reference))
    m.update(hold_metrics(ep.theta, ep.reference, dt))
    m.update(tension_metrics(ep.tension_flexor, ep.tension_extensor))
    both = np.concatenate([ep.tension_flexor, ep.tension_extensor])
    m["tension_p95_N"] = float(np.percentile(both, 95))
    m["tension_max_N"] = float(np.max(both))
    a = np.stack([ep.voltage_flexor, ep.voltage_extensor]) / vmax
    m["action_rate"] = float(np.mean(np.abs(np.diff(a, axis=1)))) if a.shape[1] > 1 else 0.0
    m["slack_steps"] = float(np.sum(ep.slack))
    m["terminated"] = float(ep.terminated)
    return {k: m[k] for k in METRICS}


def policy_name(spec: str) -> str:
    p = Path(spec)
    return spec if not p.exists() else (p.name if p.is_dir() else f"{p.parent.name}/{p.stem}")


def family_of(name: str) -> str:
    """``ppo_s2`` -> ``ppo``; any other name is its own family."""
    m = re.fullmatch(r"(.+)_s\d+", name)
    return m.group(1) if m else name


def check_policies(specs: list[str], env: Any, best: bool = False) -> str | None:
    """Load every policy once; the first failure as a one-line message, else None."""
    for spec in specs:
        try:
            load_policy(spec, env, best=best)
        except Exception as e:  # noqa: BLE001 - any failure to load is the user's message
            return f"--policy {spec}: {type(e).__name__}: {e}"
    return None


#: what a rerun of each of the paper's tasks varies, on the rig as in these episodes: when
#: the step comes and how large it is, where in its cycle the sine or the chirp starts and
#: its amplitude (``randomize`` ranges, absolute; moves are random anyway). Held-out
#: evaluation draws these per episode; the shipped recipes train over the same ranges.
VARIED = {
    "step": {"task.step_time": {"low": 0.0, "high": 0.5, "relative": False},
             "task.step_size": {"low": math.radians(20.0), "high": math.radians(30.0),
                                "relative": False}},
    "sine": {"task.phase": {"low": 0.0, "high": 2 * math.pi, "relative": False},
             "task.amplitude": {"low": math.radians(15.0), "high": math.radians(25.0),
                                "relative": False}},
}
VARIED["chirp"] = VARIED["sine"]


def vector_env(task: str, episodes: int, vary: bool = True, preview: dict[str, Any] | None
               = None, steps: int | None = None, **task_fields: Any) -> Any:
    """The native vector env of ``episodes`` envs on ``task`` at its default horizon (or
    ``steps`` control periods), each episode drawn as :data:`VARIED` says (``vary``; not
    when ``task_fields`` fix the task's fields, e.g. ``step_time=0.3``); ``preview``: the
    TaskParams preview fields (``preview_points``, ``preview_spacing``) of the policies
    compared."""
    from tendon_gym.vector import TendonArmVectorEnv

    fields = {**(preview or {}), **task_fields}
    kwargs: dict[str, Any] = {}
    if vary and not task_fields and VARIED.get(task):
        kwargs["randomize"] = VARIED[task]
    return TendonArmVectorEnv(num_envs=episodes,
                              task={"kind": task, **fields} if fields else task,
                              max_episode_steps=steps or DEFAULT_HORIZON[task],
                              horizon=steps or DEFAULT_HORIZON[task], **kwargs)


def _run_policy(spec: str, venv: Any, task: str, seeds: list[int], best: bool,
                mpc: Any, mpc_episodes: int | None, preview: dict[str, Any] | None = None,
                steps: int | None = None) -> tuple[list[Episode], list[int], float]:
    """(episodes, their seeds, wall seconds per episode) of one policy on one task. The
    MPC oracle plans one env at a time, on the first ``mpc_episodes`` seeds."""
    import time

    t0 = time.perf_counter()
    if spec != "mpc":
        eps = run_episodes(venv, load_policy(spec, venv, seed=seeds[0], best=best), seeds)
        return eps, seeds, (time.perf_counter() - t0) / len(seeds)
    seeds = seeds[:mpc_episodes] if mpc_episodes else seeds
    eps = []
    for s in seeds:
        one = vector_env(task, 1, preview=preview, steps=steps)
        eps += run_episodes(one, load_policy("mpc", one, mpc=mpc), [s])
    return eps, seeds, (time.perf_counter() - t0) / len(seeds)


def _rows(spec: str, venv: Any, task: str, seeds: list[int], best: bool, mpc: Any,
          mpc_episodes: int | None, preview: dict[str, Any] | None, steps: int | None
          ) -> tuple[list[dict[str, Any]], Episode]:
    """The per-episode rows of one policy on one task, and its first episode."""
    cfg = venv.configs[0]
    name = policy_name(spec)
    eps, seeds, wall = _run_policy(spec, venv, task, seeds, best, mpc, mpc_episodes, preview,
                                   steps)
    rows = [{"task": task, "policy": name, "family": family_of(name), "seed": s,
             **episode_metrics(ep, cfg.reward, venv.horizon, cfg.motor.voltage_max,
                               cfg.sim.dt),
             "seconds_per_episode": wall} for s, ep in zip(seeds, eps, strict=True)]
    return rows, eps[0]


def run_unit(spec: str, task: str, episodes: int, seed: int, best: bool, mpc: Any,
             mpc_episodes: int | None, preview: dict[str, Any] | None, steps: int | None
             ) -> tuple[list[dict[str, Any]], Episode]:
    """:func:`_rows` of one policy on one task in an env of its own (a Ray task's body)."""
    venv = vector_env(task, episodes, preview=preview, steps=steps)
    try:
        return _rows(spec, venv, task, [seed + i for i in range(episodes)], best, mpc,
                     mpc_episodes, preview, steps)
    finally:
        venv.close()


def run_all(policies: list[str], tasks: list[str], episodes: int, seed: int,
            best: bool = False, progress: bool = True, mpc: Any = None,
            mpc_episodes: int | None = None, preview: dict[str, Any] | None = None,
            steps: int | None = None, mapper: Any = None
            ) -> tuple[pd.DataFrame, dict[str, dict[str, Episode]]]:
    """Per-episode metrics of every policy on every task (a DataFrame), and the first
    episode of each (for the plots). ``mpc``: the MPC oracle's settings; it runs on the
    first ``mpc_episodes`` seeds only (None: all), being slow. ``preview``: the reference
    preview every policy's observation carries (:func:`common_preview`); ``steps``: every
    task's episodes this many control periods long (default each task's own).
    ``mapper``: runs every policy × task as a task of its own
    (:func:`tendon_gym.agents.scaleout.ray_mapper`); the results are the same."""
    rows: list[dict[str, Any]] = []
    first: dict[str, dict[str, Episode]] = {task: {} for task in tasks}
    units = [(spec, task) for task in tasks for spec in policies]
    if mapper is not None:
        done = mapper(run_unit, [(spec, task, episodes, seed, best, mpc, mpc_episodes,
                                  preview, steps) for spec, task in units],
                      lambda i: f"{policy_name(units[i][0])} on {units[i][1]}")
        for (spec, task), (r, ep) in zip(units, done, strict=True):
            rows += r
            first[task][policy_name(spec)] = ep
        return pd.DataFrame(rows), first
    bar = _bar(len(units), progress)
    all_seeds = [seed + i for i in range(episodes)]
    for task in tasks:
        venv = vector_env(task, episodes, preview=preview, steps=steps)
        for spec in policies:
            r, first[task][policy_name(spec)] = _rows(spec, venv, task, all_seeds, best, mpc,
                                                      mpc_episodes, preview, steps)
            rows += r
            bar.update(1, f"{policy_name(spec)} on {task}")
        venv.close()
    bar.close()
    return pd.DataFrame(rows), first


def _ci(x: np.ndarray, stat: Any, paired_with: np.ndarray | None = None,
        seed: int = 0) -> tuple[float, float]:
    """95 % BCa bootstrap CI of ``stat`` (paired with a second sample if given)."""
    from scipy.stats import bootstrap

    data = (x,) if paired_with is None else (x, paired_with)
    if len(x) < 2 or np.ptp(x) == 0 and (paired_with is None or np.ptp(paired_with) == 0):
        v = float(stat(*data))
        return v, v
    with warnings.catch_warnings():  # BCa of a (near-)degenerate sample: handled below
        warnings.simplefilter("ignore")
        res = bootstrap(data, stat, paired=paired_with is not None, vectorized=False,
                        n_resamples=2000, confidence_level=0.95, method="BCa",
                        rng=np.random.default_rng(seed))
    lo, hi = res.confidence_interval
    if not (math.isfinite(lo) and math.isfinite(hi)):  # degenerate BCa: percentile
        res = bootstrap(data, stat, paired=paired_with is not None, vectorized=False,
                        n_resamples=2000, method="percentile", rng=np.random.default_rng(seed))
        lo, hi = res.confidence_interval
    return float(lo), float(hi)


def iqm(x: np.ndarray) -> float:
    """Interquartile mean: the mean of the middle 50 % (scipy's trim_mean at 25 %)."""
    from scipy.stats import trim_mean

    return float(trim_mean(np.asarray(x, dtype=float), 0.25))


def _ratio(x: np.ndarray, y: np.ndarray) -> float:
    return float(np.mean(x) / np.mean(y))


def paired_ratio(x: np.ndarray, y: np.ndarray) -> tuple[float, float, float]:
    """mean(x) / mean(y) of paired episodes, with its 95 % paired-bootstrap CI."""
    return (_ratio(x, y), *_ci(x, _ratio, y))


def paired_ratio_text(x: np.ndarray, y: np.ndarray, digits: int = 3) -> str:
    """:func:`paired_ratio` as a table cell, ``ratio [low, high]``."""
    return _fmt_ci(*paired_ratio(x, y), digits)


def two_level_ratio(x: np.ndarray, y: np.ndarray, resamples: int = 4000,
                    seed: int = 0) -> tuple[float, float, float]:
    """The ratio of mean costs of a family of training runs to a controller's, with a 95 %
    CI that resamples what varies between reruns in two levels (the stratified bootstrap
    of rliable): the training runs with replacement, then within each drawn run its
    episodes with replacement, each paired with the controller's cost on the same
    episode. ``x``: (runs, episodes) costs, ``y``: (episodes,) the controller's."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    k, m = x.shape
    ratio = float(x.mean() / y.mean())
    if k < 2 or m < 2:
        return ratio, ratio, ratio
    rng = np.random.default_rng(seed)
    runs = rng.integers(0, k, size=(resamples, k))
    eps = rng.integers(0, m, size=(resamples, k, m))
    r = x[runs[..., None], eps].sum(axis=(1, 2)) / y[eps].sum(axis=(1, 2))
    lo, hi = np.percentile(r, [2.5, 97.5])
    return ratio, float(lo), float(hi)


def _on_shared_seeds(g: pd.DataFrame, ref: pd.DataFrame) -> pd.DataFrame:
    """``g``'s episodes with ``ref``'s cost on the same seed beside them (``cost_ref``)."""
    return g.merge(ref[["seed", "cost"]], on="seed", suffixes=("", "_ref"))


def _paired(g: pd.DataFrame, ref: pd.DataFrame) -> tuple[float, float, float]:
    """Ratio of mean costs of ``g`` to ``ref`` over the seeds both ran, with its 95 % CI:
    paired over episodes for one policy, two-level (:func:`two_level_ratio`) for a family
    of training runs; NaN when they share no seed."""
    both = _on_shared_seeds(g, ref)
    if both.empty:
        return math.nan, math.nan, math.nan
    if both.policy.nunique() < 2:
        return paired_ratio(both.cost.to_numpy(), both.cost_ref.to_numpy())
    seeds = sorted(set.intersection(*(set(m.seed) for _, m in both.groupby("policy"))))
    both = both[both.seed.isin(seeds)].sort_values(["policy", "seed"])
    x = both.pivot(index="policy", columns="seed", values="cost").to_numpy()
    y = both.drop_duplicates("seed").set_index("seed").loc[seeds].cost_ref.to_numpy()
    return two_level_ratio(x, y)


def strongest(tdf: pd.DataFrame, ref: pd.DataFrame) -> str | None:
    """The controller with the policies' own information (:data:`~tendon_gym.agents.
    policies.CONTROLLERS`) of lowest cost ratio to ``ref`` on the seeds each ran, among
    those that complete the task (no episode ends early); None without one."""
    from tendon_gym.agents.learning.policies import CONTROLLERS

    ctrl = tdf[tdf.policy.isin(CONTROLLERS)]
    ok = ctrl.groupby("policy").terminated.max()
    ctrl = ctrl[ctrl.policy.isin(ok[ok == 0].index)]
    if ctrl.empty or ref.empty:
        return None
    sums = _on_shared_seeds(ctrl, ref).groupby("policy")[["cost", "cost_ref"]].sum()
    return str((sums.cost / sums.cost_ref).idxmin())


#: the privileged oracle every policy is also measured against (true model and state)
ORACLE = "mpc"


def summarize(df: pd.DataFrame, reference: str = REFERENCE) -> pd.DataFrame:
    """One row per (task, policy) and per (task, family of ≥ 2 training seeds): the mean
    of every metric, and the cost's IQM and 95 % CI; ratios of mean costs on the shared
    episodes, with 95 % CIs (paired over episodes; for a family two-level, over training
    seeds and episodes): to ``reference`` (``ratio_to_reference``), to the strongest
    controller with the same information on that task (``strongest_controller``,
    ``ratio_to_strongest``), to every deployable controller evaluated
    (``ratio_to_<name>``) and to the MPC oracle (``ratio_to_oracle``); the action rate
    as a multiple of the reference's (``action_rate_ratio``)."""
    from tendon_gym.agents.learning.policies import CONTROLLERS

    out = []
    for task, tdf in df.groupby("task", sort=False):
        ref = tdf[tdf.policy == reference]
        best = strongest(tdf, ref)
        yardsticks = {f"ratio_to_{c}": c for c in CONTROLLERS if (tdf.policy == c).any()}
        if best is not None:
            yardsticks["ratio_to_strongest"] = best
        if (tdf.policy == ORACLE).any():
            yardsticks["ratio_to_oracle"] = ORACLE
        rate_ref = ref.action_rate.mean() if len(ref) else math.nan
        groups = [(name, g, False) for name, g in tdf.groupby("policy", sort=False)]
        groups += [(fam, g, True) for fam, g in tdf.groupby("family", sort=False)
                   if g.policy.nunique() >= 2]
        for name, g, pooled in groups:
            cost = g.cost.to_numpy()
            row: dict[str, Any] = {"task": task, "policy": name, "pooled_seeds":
                                   int(g.policy.nunique()) if pooled else 0,
                                   "episodes": len(g)}
            row.update(g[list(METRICS)].mean().to_dict())
            row["cost_iqm"] = iqm(cost)
            row["cost_ci_low"], row["cost_ci_high"] = _ci(cost, np.mean)
            row["cost_std"] = float(np.std(cost))
            row["action_rate_ratio"] = (row["action_rate"] / rate_ref if rate_ref > 0
                                        else math.nan)
            if len(ref):
                row["ratio_to_reference"], row["ratio_ci_low"], row["ratio_ci_high"] = (
                    _paired(g, ref))
            row["strongest_controller"] = best
            for col, other in yardsticks.items():
                (row[col], row[f"{col}_ci_low"], row[f"{col}_ci_high"]) = _paired(
                    g, tdf[tdf.policy == other])
            out.append(row)
    return pd.DataFrame(out)


def compare(policies: list[str], tasks: list[str], episodes: int, seed: int,
            out: Path, best: bool = False, progress: bool = True, mpc: Any = None,
            mpc_episodes: int | None = None, overwrite: bool = False,
            steps: int | None = None, mapper: Any = None) -> dict[str, Any]:
    """Run every policy on every task for ``episodes`` seeds (the MPC oracle on the first
    ``mpc_episodes``); write files to ``out``: results.json/.csv (summary), episodes.csv
    (every episode), results.md, targets.md (the pooled families against the targets,
    when there are any), PNGs, learning_curves.png (of the trained policies), timing.csv
    (wall seconds per episode) and manifest.json. ``out`` must be new or empty, or with
    ``overwrite`` hold only an earlier comparison (:mod:`tendon_gym.agents.common.outdir`); it
    is checked first and written only once every episode has run, so an interrupted
    comparison leaves it as it was."""
    from tendon_gym.agents.common.outdir import check, writing

    check(out, "evaluate.py", overwrite=overwrite)
    preview = common_preview(policies, best)
    df, first = run_all(policies, tasks, episodes, seed, best, progress, mpc, mpc_episodes,
                        preview, steps, mapper)
    with writing(out, "evaluate.py", overwrite=overwrite):
        return _write(df, first, policies, tasks, episodes, seed, out, best, preview)


def common_preview(policies: list[str], best: bool = True) -> dict[str, Any]:
    """The reference preview of the trained policies among ``policies`` (their runs'
    ``task.preview_points``, ``preview_spacing``; {} for none), which every policy of
    the comparison then gets, the controllers included; ``ValueError`` when the trained
    ones differ (compare them in separate calls)."""
    import json

    from tendon_gym.agents.learning.policies import preview_of

    seen: dict[str, dict[str, Any]] = {}
    for run in trained_runs(policies, best, curve=False):
        meta = json.loads((run / "run.json").read_text()) if (run / "run.json").exists() \
            else {}
        seen[str(run)] = preview_of(meta)
    kinds = {json.dumps(v, sort_keys=True) for v in seen.values()}
    if len(kinds) > 1:
        raise ValueError("the trained policies were trained with different reference "
                         f"previews ({seen}): compare them in separate evaluations")
    return next(iter(seen.values()), {})


def _write(df: pd.DataFrame, first: dict[str, dict[str, Episode]], policies: list[str],
           tasks: list[str], episodes: int, seed: int, out: Path, best: bool,
           preview: dict[str, Any]) -> dict[str, Any]:
    """Every file of :func:`compare` (``out`` claimed)."""
    # wall time is the one number that changes from run to run: kept apart
    timing = df.groupby(["task", "policy"], sort=False).agg(
        episodes=("seed", "size"), seconds_per_episode=("seconds_per_episode", "first"))
    df = df.drop(columns="seconds_per_episode")
    summary = summarize(df)
    results = {"seed": seed, "episodes": episodes, "reference": REFERENCE,
               "preview": preview, "summary": summary.to_dict(orient="records")}
    atomic_write_json(out / "results.json", results)
    atomic_write_bytes(out / "results.csv", summary.to_csv(index=False).encode())
    atomic_write_bytes(out / "episodes.csv", df.to_csv(index=False).encode())
    atomic_write_bytes(out / "timing.csv", timing.reset_index().to_csv(index=False).encode())
    atomic_write_bytes(out / "results.md",
                       markdown_table(summary, episodes, seed, preview=preview).encode())
    targets = targets_table(summary)
    if targets:  # only when a pooled family was evaluated
        atomic_write_bytes(out / "targets.md", (targets + "\n").encode())
    for task in tasks:
        plot_task(first[task], task, out / f"{task}.png")
    plot_ratios(summary, out / "cost_ratios.png")
    runs = trained_runs(policies, best, curve=True)
    if runs:
        from tendon_gym.agents.learning.training import plot_learning_curves

        plot_learning_curves(runs, out / "learning_curves.png")
    return results


def trained_runs(policies: list[str], best: bool, curve: bool = False) -> list[Path]:
    """The run folders among ``policies`` (with ``curve``: those with a learning
    curve)."""
    from tendon_gym.agents.learning.policies import NAMED, find_model, model_path

    runs = []
    for spec in policies:
        if spec not in NAMED:
            run = find_model(model_path(spec), best)[1]
            if not curve or (run / "learning_curve.csv").exists():
                runs.append(run)
    return runs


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
    "and sensing, or the LQR). **to the MPC oracle**: the sampling MPC that plans on the "
    "true model and state (privileged; its first episodes only). **RMS error**: of the "
    "joint angle. **held angle / target**: where the joint rests at the end of each held "
    "target (1 = on it; – on tasks without holds). **slack steps**, **terminated**: per "
    "episode. **action rate**: mean |Δa| per step as a multiple of the paper's "
    "controller's.",
]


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
        rows, more = [], []
        for _, r in t.iterrows():
            name = (f"**{r.policy}** ({r.pooled_seeds} seeds)" if r.pooled_seeds
                    else r.policy)
            row = {"policy": name, "ratio to the paper's controller [95 % CI]": _ref_cell(r)}
            if best is not None:
                row[f"ratio to the strongest same-information controller ({best})"] = (
                    _ratio_cell(r, "ratio_to_strongest"))
            if oracle:
                row["ratio to the MPC oracle"] = _ratio_cell(r, "ratio_to_oracle")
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
#: (TendonArm-v2's default task and the paper's tasks): a cost ratio to TARGET_YARDSTICK
#: (the paper's controller in tracking form) of at most RATIO_TARGET with the 95 % CI's
#: upper end below 1, no slack step and no termination in any episode, an action rate at
#: most RATE_TARGET × the paper's controller's, and on tasks that hold their targets a
#: hold gain of at least HOLD_TARGET
RATIO_TARGET, RATE_TARGET, HOLD_TARGET = 0.90, 1.5, 0.97
TARGET_YARDSTICK = "baseline-tracking-colocated"
TARGET_TASKS = ("moves", "step", "sine", "chirp")
#: the best family's further target: at most RATIO_TARGET × the LQR on every task
BEST_YARDSTICK = "lqr"


def targets_table(summary: pd.DataFrame) -> str:
    """Every pooled family (≥ 2 seeds) against the targets above, per task: its ratio to
    the tracking form (with CI), to the LQR and to the MPC oracle, hold gain, slack
    steps, terminations, action rate against the paper's controller's, and whether every
    target is met ("" when there is no pooled family or no tracking form)."""
    col = f"ratio_to_{TARGET_YARDSTICK}"
    if col not in summary:
        return ""
    rows = []
    for _, r in summary[summary.pooled_seeds > 0].iterrows():
        if r.task not in TARGET_TASKS or pd.isna(r.get(col)):
            continue
        held = pd.notna(r.hold_gain)
        met = (r[col] <= RATIO_TARGET and r[f"{col}_ci_high"] < 1.0
               and r.slack_steps == 0 and r.terminated == 0
               and r.action_rate_ratio <= RATE_TARGET
               and (not held or r.hold_gain >= HOLD_TARGET))
        rows.append({
            "family (seeds)": f"{r.policy} ({r.pooled_seeds})", "task": r.task,
            "ratio to the tracking form [95 % CI]": _ratio_cell(r, col),
            "ratio to the LQR": _ratio_cell(r, f"ratio_to_{BEST_YARDSTICK}"),
            "ratio to the MPC oracle": _ratio_cell(r, "ratio_to_oracle"),
            "hold gain": _num(r.hold_gain, 3),
            "slack steps / episode": f"{r.slack_steps:.2f}",
            "terminated": f"{r.terminated:.2f}",
            "action rate (x paper's)": f"{r.action_rate_ratio:.2f}",
            "met": "**yes**" if met else "no"})
    return pd.DataFrame(rows).to_markdown(index=False) if rows else ""


def verdicts(summary: pd.DataFrame) -> list[str]:
    """One sentence per policy and task: its cost against the paper's controller's and
    against the strongest controller with the same information, with the 95 % CIs."""
    out = []
    for _, r in summary.iterrows():
        if r.policy == REFERENCE or pd.isna(r.get("ratio_to_reference")):
            continue
        pooled = f" ({r.pooled_seeds} seeds pooled)" if r.pooled_seeds else ""
        text = (f"{r.policy}{pooled} costs {r.ratio_to_reference:.3f}x the paper's "
                f"controller on {r.task} [{r.ratio_ci_low:.3f}, {r.ratio_ci_high:.3f}]")
        best = r.get("strongest_controller")
        if isinstance(best, str) and best != r.policy and pd.notna(r.get("ratio_to_strongest")):
            text += (f" and {r.ratio_to_strongest:.3f}x the strongest controller with its "
                     f"information, {best} [{r.ratio_to_strongest_ci_low:.3f}, "
                     f"{r.ratio_to_strongest_ci_high:.3f}]")
            text += ": " + _word(r.ratio_to_strongest_ci_low,
                                 r.ratio_to_strongest_ci_high) + " it."
        else:
            text += ": " + _word(r.ratio_ci_low, r.ratio_ci_high) + " it."
        out.append(text)
    return out


def _word(lo: float, hi: float) -> str:
    return "better than" if hi < 1.0 else "worse than" if lo > 1.0 else "not told apart from"


def plot_task(first: dict[str, Episode], task: str, path: Path) -> None:
    """A row per policy family (its seeds as separate lines), three panels each: joint
    angle against the reference, tensions, voltages (the first evaluation episode)."""
    fams: dict[str, list[tuple[str, Episode]]] = {}
    for name, ep in first.items():
        fams.setdefault(family_of(name), []).append((name, ep))
    nrow = len(fams)
    fig, axes = plt.subplots(nrow, 3, figsize=(11, 2.3 * nrow + 0.6), sharex=True,
                             squeeze=False)
    for i, (fam, members) in enumerate(fams.items()):
        ax = axes[i]
        ref = members[0][1]
        ax[0].plot(ref.t, np.degrees(ref.reference), "k--", lw=1, label="reference")
        for name, ep in members:
            (line,) = ax[0].plot(ep.t, np.degrees(ep.theta), lw=1.2, label=name)
            c = line.get_color()
            ax[1].plot(ep.t, ep.tension_flexor, color=c, lw=1.0)
            ax[1].plot(ep.t, ep.tension_extensor, color=c, lw=1.0, ls=":")
            ax[2].plot(ep.t, ep.voltage_flexor, color=c, lw=0.8)
            ax[2].plot(ep.t, ep.voltage_extensor, color=c, lw=0.8, ls=":")
        ax[0].set_ylabel(f"{fam}\njoint angle (°)", fontsize=9)
        ax[0].legend(fontsize=8, loc="best")
        ax[1].set_ylabel("tension (N)", fontsize=9)
        ax[2].set_ylabel("voltage (V)", fontsize=9)
        for a in ax:
            a.grid(alpha=0.3)
    for a in axes[-1]:
        a.set_xlabel("time (s)")
    axes[0, 1].set_title("— flexor, ··· extensor", fontsize=9)
    axes[0, 2].set_title("— flexor, ··· extensor", fontsize=9)
    fig.suptitle(f"{task}: the first evaluation episode of each policy")
    fig.tight_layout()
    atomic_savefig(fig, path, dpi=100)
    plt.close(fig)


#: policies far off the learned-vs-controller scale: drawn as an arrow at the axis' edge
OFF_SCALE = ("zero", "random")


def plot_ratios(summary: pd.DataFrame, path: Path) -> None:
    """Cost ratio to the reference with its 95 % CI, a panel per task (log scale), the
    axis fitted to the policies that control the joint; the zero and random policies,
    10-100x off that scale, are marked at its right edge with their ratio."""
    if "ratio_to_reference" not in summary:
        return
    tasks = list(dict.fromkeys(summary.task))
    names = list(dict.fromkeys(summary.policy))
    fig, axes = plt.subplots(1, len(tasks), figsize=(3.6 * len(tasks) + 1.5,
                                                     0.32 * len(names) + 1.6),
                             squeeze=False, sharey=True)
    for ax, task in zip(axes[0], tasks, strict=True):
        t = summary[summary.task == task].set_index("policy").reindex(names)
        y = np.arange(len(names))
        r = t.ratio_to_reference.to_numpy(float)
        lo, hi = t.ratio_ci_low.to_numpy(float), t.ratio_ci_high.to_numpy(float)
        off = np.array([n in OFF_SCALE for n in names])
        ok = np.isfinite(r) & ~off
        pooled = t.pooled_seeds.to_numpy(float) > 0
        for sel, color in ((ok & ~pooled, "C0"), (ok & pooled, "C3")):
            ax.errorbar(r[sel], y[sel], xerr=[r[sel] - lo[sel], hi[sel] - r[sel]], fmt="o",
                        ms=4, capsize=2, color=color)
        ax.axvline(1.0, color="k", lw=1, ls="--")
        ax.set_xscale("log")
        shown = np.concatenate([lo[ok], hi[ok], [1.0]])
        left, right = np.nanmin(shown) / 1.3, np.nanmax(shown) * 1.3
        ax.set_xlim(left, right)
        for k in np.flatnonzero(off & np.isfinite(r)):
            ax.annotate(f"{r[k]:.0f}x →", (right, y[k]), xytext=(-3, 0),
                        textcoords="offset points", ha="right", va="center", fontsize=8,
                        color="0.4")
        ax.set_title(task)
        ax.set_xlabel(f"cost / cost of {REFERENCE}")
        ax.grid(alpha=0.3, which="both")
    axes[0, 0].set_yticks(np.arange(len(names)), names, fontsize=8)
    axes[0, 0].invert_yaxis()
    fig.suptitle("cost ratio with its paired 95 % CI (red: a family, seeds pooled; dashed: "
                 "the paper's controller)", fontsize=9)
    fig.tight_layout()
    atomic_savefig(fig, path, dpi=100)
    plt.close(fig)


class _NoBar:
    def update(self, n: int, what: str = "") -> None:
        pass

    def close(self) -> None:
        pass


class _Lines:
    """Progress as a line per finished run (for output that is not a terminal)."""

    def __init__(self, total: int) -> None:
        self.total, self.done, self.t0 = total, 0, time.perf_counter()

    def update(self, n: int, what: str = "") -> None:
        self.done = min(self.done + n, self.total)
        print(f"[{self.done:>{len(str(self.total))}}/{self.total} policy x task, "
              f"{time.perf_counter() - self.t0:.0f} s] {what}", flush=True)

    def close(self) -> None:
        pass


def _bar(total: int, progress: bool) -> Any:
    """A tqdm bar on a terminal, a line per update otherwise; nothing without progress."""
    if not progress:
        return _NoBar()
    import sys

    if not sys.stderr.isatty():
        return _Lines(total)
    try:
        from tqdm import tqdm
    except ImportError:  # pragma: no cover
        return _Lines(total)
    return _Tqdm(tqdm(total=total, desc="policy x task", unit="run"))


class _Tqdm:
    """A tqdm bar with the update signature of the others."""

    def __init__(self, bar: Any) -> None:
        self.bar = bar

    def update(self, n: int, what: str = "") -> None:
        self.bar.set_postfix_str(what, refresh=False)
        self.bar.update(n)

    def close(self) -> None:
        self.bar.close()
