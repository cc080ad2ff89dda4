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
from tendon_gym.agents.io import atomic_write_bytes, atomic_write_json  # noqa: E402
from tendon_gym.agents.policies import load_policy  # noqa: E402
from tendon_gym.agents.rollout import TERMS, Episode, run_episodes  # noqa: E402

from tendon_gym.env import DEFAULT_HORIZON  # noqa: E402
from tendon_gym.metrics import hold_metrics, tension_metrics, tracking_metrics  # noqa: E402
from tendon_gym.params import RewardParams  # noqa: E402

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


def vector_env(task: str, episodes: int, **task_fields: Any) -> Any:
    """The native vector env of ``episodes`` envs on ``task`` at its default horizon;
    ``task_fields`` change the task's fields (e.g. ``step_time=0.3``)."""
    from tendon_gym.vector import TendonArmVectorEnv

    return TendonArmVectorEnv(num_envs=episodes,
                              task={"kind": task, **task_fields} if task_fields else task,
                              max_episode_steps=DEFAULT_HORIZON[task])


def _run_policy(spec: str, venv: Any, task: str, seeds: list[int], best: bool,
                mpc: Any, mpc_episodes: int | None) -> tuple[list[Episode], list[int], float]:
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
        one = vector_env(task, 1)
        eps += run_episodes(one, load_policy("mpc", one, mpc=mpc), [s])
    return eps, seeds, (time.perf_counter() - t0) / len(seeds)


def run_all(policies: list[str], tasks: list[str], episodes: int, seed: int,
            best: bool = False, progress: bool = True, mpc: Any = None,
            mpc_episodes: int | None = None) -> tuple[pd.DataFrame,
                                                       dict[str, dict[str, Episode]]]:
    """Per-episode metrics of every policy on every task (a DataFrame), and the first
    episode of each (for the plots). ``mpc``: the MPC oracle's settings; it runs on the
    first ``mpc_episodes`` seeds only (None: all), being slow."""
    rows: list[dict[str, Any]] = []
    first: dict[str, dict[str, Episode]] = {}
    bar = _bar(len(policies) * len(tasks), progress)
    all_seeds = [seed + i for i in range(episodes)]
    for task in tasks:
        venv = vector_env(task, episodes)
        cfg = venv.configs[0]
        first[task] = {}
        for spec in policies:
            name = policy_name(spec)
            eps, seeds, wall = _run_policy(spec, venv, task, all_seeds, best, mpc,
                                           mpc_episodes)
            first[task][name] = eps[0]
            for s, ep in zip(seeds, eps, strict=True):
                rows.append({"task": task, "policy": name, "family": family_of(name),
                             "seed": s, **episode_metrics(ep, cfg.reward, venv.horizon,
                                                          cfg.motor.voltage_max,
                                                          cfg.sim.dt),
                             "seconds_per_episode": wall})
            bar.update(1, f"{name} on {task}")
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


def _on_shared_seeds(g: pd.DataFrame, ref: pd.DataFrame) -> pd.DataFrame:
    """``g``'s episodes with ``ref``'s cost on the same seed beside them (``cost_ref``)."""
    return g.merge(ref[["seed", "cost"]], on="seed", suffixes=("", "_ref"))


def _paired(g: pd.DataFrame, ref: pd.DataFrame) -> tuple[float, float, float]:
    """Ratio of mean costs of ``g`` to ``ref`` over the seeds both ran, with its paired
    95 % CI (NaN when they share no seed)."""
    both = _on_shared_seeds(g, ref)
    if both.empty:
        return math.nan, math.nan, math.nan
    return paired_ratio(both.cost.to_numpy(), both.cost_ref.to_numpy())


def _best(mb: pd.DataFrame, ref: pd.DataFrame) -> str:
    """The policy of ``mb`` with the lowest ratio of mean costs to ``ref`` over the seeds
    both ran (without ``ref``: the lowest mean cost)."""
    if ref.empty:
        return str(mb.groupby("policy").cost.mean().idxmin())
    sums = _on_shared_seeds(mb, ref).groupby("policy")[["cost", "cost_ref"]].sum()
    return str((sums.cost / sums.cost_ref).idxmin())


def summarize(df: pd.DataFrame, reference: str = REFERENCE) -> pd.DataFrame:
    """One row per (task, policy) and per (task, family of ≥ 2 seeds): the mean of every
    metric, and the cost's IQM, 95 % CI and paired ratio to ``reference`` with its CI;
    with model-based controllers in ``df``, also the paired ratio to the best of them on
    that task (``best_model_based`` names it): the gap to the best achievable. The best is
    the one of lowest cost ratio to ``reference`` on the seeds each ran (the MPC oracle
    runs fewer episodes than the others, so their mean costs are not comparable), or of
    lowest mean cost without a reference."""
    from tendon_gym.agents.policies import MODEL_BASED

    out = []
    for task, tdf in df.groupby("task", sort=False):
        ref = tdf[tdf.policy == reference]
        mb = tdf[tdf.policy.isin(MODEL_BASED)]
        best = _best(mb, ref) if len(mb) else None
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
            if len(ref):  # pair each episode with the reference's on the same seed
                row["ratio_to_reference"], row["ratio_ci_low"], row["ratio_ci_high"] = (
                    _paired(g, ref))
            if best is not None:
                row["best_model_based"] = best
                (row["ratio_to_best"], row["ratio_to_best_ci_low"],
                 row["ratio_to_best_ci_high"]) = _paired(g, tdf[tdf.policy == best])
                if len(ref):
                    best_ratio = _paired(tdf[tdf.policy == best], ref)[0]
                    row["gap_closed"] = gap_closed(row["ratio_to_reference"], best_ratio)
            out.append(row)
    return pd.DataFrame(out)


def gap_closed(ratio: float, best_ratio: float) -> float:
    """The share of the gap between the paper's controller (ratio 1) and the best
    model-based controller (``best_ratio``) that a policy of cost ratio ``ratio`` closes:
    (1 − ratio) / (1 − best_ratio); 1 = as good as the best, < 0 = worse than the paper's
    controller; NaN when the best is no better than the paper's controller."""
    if not (math.isfinite(ratio) and math.isfinite(best_ratio)) or best_ratio >= 1.0:
        return math.nan
    return (1.0 - ratio) / (1.0 - best_ratio)


def compare(policies: list[str], tasks: list[str], episodes: int, seed: int,
            out: Path, best: bool = False, progress: bool = True, mpc: Any = None,
            mpc_episodes: int | None = None) -> dict[str, Any]:
    """Run every policy on every task for ``episodes`` seeds (the MPC oracle on the first
    ``mpc_episodes``); write files to ``out``: results.json/.csv (summary), episodes.csv
    (every episode), results.md, targets.md (the pooled families against the targets,
    when there are any), PNGs, and timing.csv (wall seconds per episode)."""
    df, first = run_all(policies, tasks, episodes, seed, best, progress, mpc, mpc_episodes)
    # wall time is the one number that changes from run to run: kept apart
    timing = df.groupby(["task", "policy"], sort=False).agg(
        episodes=("seed", "size"), seconds_per_episode=("seconds_per_episode", "first"))
    df = df.drop(columns="seconds_per_episode")
    summary = summarize(df)
    out.mkdir(parents=True, exist_ok=True)
    results = {"seed": seed, "episodes": episodes, "reference": REFERENCE,
               "summary": summary.to_dict(orient="records")}
    atomic_write_json(out / "results.json", results)
    atomic_write_bytes(out / "results.csv", summary.to_csv(index=False).encode())
    atomic_write_bytes(out / "episodes.csv", df.to_csv(index=False).encode())
    atomic_write_bytes(out / "timing.csv", timing.reset_index().to_csv(index=False).encode())
    atomic_write_bytes(out / "results.md", markdown_table(summary, episodes, seed).encode())
    targets = targets_table(summary)
    if targets:  # only when a pooled family was evaluated
        atomic_write_bytes(out / "targets.md", (targets + "\n").encode())
    for task in tasks:
        plot_task(first[task], task, out / f"{task}.png")
    plot_ratios(summary, out / "cost_ratios.png")
    return results


def _fmt_ci(mean: float, lo: float, hi: float, digits: int) -> str:
    if not math.isfinite(mean):
        return str(mean)
    return f"{mean:.{digits}f} [{lo:.{digits}f}, {hi:.{digits}f}]"


#: the Markdown table's columns: (summary column, header, digits)
TABLE = [("cost_mean", "cost, mean [95 % CI]", 1), ("cost_iqm", "cost IQM", 1),
         ("ratio", f"ratio to {REFERENCE} [95 % CI]", 3),
         ("ratio_to_best", "ratio to the best model-based [95 % CI]", 3),
         ("gap_closed", "gap closed", 2),
         ("rms_error_deg", "RMS error (°)", 2),
         ("hold_gain", "held angle / target", 3), ("cost_fluct", "cost: fluct", 1),
         ("cost_slack", "cost: slack", 1), ("cost_rate", "cost: rate", 1),
         ("action_rate", "action rate |Δa|", 4), ("tension_p95_N", "tension p95 (N)", 1),
         ("tension_max_N", "tension max (N)", 1), ("slack_steps", "slack steps", 1),
         ("terminated", "terminated", 2), ("episodes", "episodes", 0)]


def markdown_table(summary: pd.DataFrame, episodes: int, seed: int) -> str:
    """One table per task (readable headers with units); pooled families in bold; the
    gap column names the best model-based controller it is measured to."""
    lines = []
    for task, t in summary.groupby("task", sort=False):
        best = t.best_model_based.dropna() if "best_model_based" in t else pd.Series([])
        table = [c for c in TABLE if c[0] not in ("ratio_to_best", "gap_closed") or len(best)]
        rows = []
        for _, r in t.iterrows():
            name = (f"**{r.policy}** ({r.pooled_seeds} seeds pooled)" if r.pooled_seeds
                    else r.policy)
            row = {"policy": name}
            for col, head, d in table:
                if col == "cost_mean":
                    row[head] = _fmt_ci(r.cost, r.cost_ci_low, r.cost_ci_high, d)
                elif col == "ratio":
                    row[head] = (_fmt_ci(r.ratio_to_reference, r.ratio_ci_low,
                                         r.ratio_ci_high, d)
                                 if "ratio_to_reference" in r and pd.notna(
                                     r.ratio_to_reference) else "")
                elif col == "ratio_to_best":
                    head = f"ratio to the best model-based ({best.iloc[0]}) [95 % CI]"
                    row[head] = (_fmt_ci(r.ratio_to_best, r.ratio_to_best_ci_low,
                                         r.ratio_to_best_ci_high, d)
                                 if pd.notna(r.ratio_to_best) else "")
                elif col == "gap_closed":
                    row[head] = f"{100 * r[col]:.0f} %" if pd.notna(r.get(col)) else "–"
                else:  # NaN: a metric the task has no value of (no held target)
                    row[head] = f"{r[col]:.{d}f}" if pd.notna(r[col]) else "–"
            rows.append(row)
        lines += [f"#### {task} (up to {episodes} episodes per policy, seeds {seed}-"
                  f"{seed + episodes - 1})", "", pd.DataFrame(rows).to_markdown(index=False),
                  ""]
    return "\n".join(lines)


#: what a shipped family must do, pooled over its seeds, on every task evaluated
#: (TendonArm-v2's default task and the paper's tasks): a cost ratio to the paper's
#: controller of at most RATIO_TARGET with the 95 % CI's upper end below 1, no slack step
#: and no termination in any episode, an action rate at most RATE_TARGET × the paper's
#: controller's, and on tasks that hold their targets a hold gain of at least HOLD_TARGET
RATIO_TARGET, RATE_TARGET, HOLD_TARGET = 0.90, 1.5, 0.97
TARGET_TASKS = ("moves", "step", "sine", "chirp")


def targets_table(summary: pd.DataFrame) -> str:
    """Every pooled family (≥ 2 seeds) against the targets above, per task: ratio with
    CI, gap closed, hold gain, slack steps, terminations, action rate against the
    reference's, and whether every target is met ("" when there is no pooled family)."""
    rows = []
    fams = summary[summary.pooled_seeds > 0]
    for _, r in fams.iterrows():
        if r.task not in TARGET_TASKS:
            continue
        ref = summary[(summary.task == r.task) & (summary.policy == REFERENCE)]
        if ref.empty:
            continue
        rate_ref = float(ref.iloc[0].action_rate)
        held = pd.notna(r.hold_gain)
        met = (r.ratio_to_reference <= RATIO_TARGET and r.ratio_ci_high < 1.0
               and r.slack_steps == 0 and r.terminated == 0
               and r.action_rate <= RATE_TARGET * rate_ref
               and (not held or r.hold_gain >= HOLD_TARGET))
        gap = r.get("gap_closed", math.nan)
        rows.append({
            "family (seeds pooled)": f"{r.policy} ({r.pooled_seeds})", "task": r.task,
            "cost ratio [95 % CI]": _fmt_ci(r.ratio_to_reference, r.ratio_ci_low,
                                            r.ratio_ci_high, 3),
            "gap closed": f"{100 * gap:.0f} %" if pd.notna(gap) else "–",
            "hold gain": f"{r.hold_gain:.3f}" if held else "–",
            "slack steps / episode": f"{r.slack_steps:.2f}",
            "terminated": f"{r.terminated:.2f}",
            "action rate (x the reference's)": f"{r.action_rate / rate_ref:.2f}",
            "met": "**yes**" if met else "no"})
    return pd.DataFrame(rows).to_markdown(index=False) if rows else ""


def verdicts(summary: pd.DataFrame) -> list[str]:
    """One sentence per policy and task: its cost against the paper's controller's, with
    the paired 95 % CI (seed-pooled families included)."""
    out = []
    for _, r in summary.iterrows():
        if r.policy == REFERENCE or "ratio_to_reference" not in r or pd.isna(
                r.ratio_to_reference):
            continue
        pooled = f" ({r.pooled_seeds} seeds pooled)" if r.pooled_seeds else ""
        ratio = r.ratio_to_reference
        word = "costs" if ratio >= 0.995 else "costs only"
        verdict = ("better than" if r.ratio_ci_high < 1.0 else "worse than"
                   if r.ratio_ci_low > 1.0 else "not told apart from")
        out.append(f"{r.policy}{pooled} {word} {ratio:.3f}x the paper's controller on "
                   f"{r.task} [{r.ratio_ci_low:.3f}, {r.ratio_ci_high:.3f}]: {verdict} it.")
    return out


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
    fig.savefig(path, dpi=100)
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
    fig.savefig(path, dpi=100)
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
