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
import time
from pathlib import Path
from typing import Any

import pandas as pd
from tendon_gym.agents.common.io import (
    atomic_write_bytes,
    atomic_write_json,
)
from tendon_gym.agents.common.progress import _bar
from tendon_gym.agents.common.rollout import Episode, run_episodes
from tendon_gym.agents.evaluation.aggregate import (
    aggregate_markdown,
    aggregate_table,
    plot_profiles,
    run_scores,
)
from tendon_gym.agents.evaluation.plots import plot_ratios, plot_task
from tendon_gym.agents.evaluation.summary import (
    REFERENCE,
    episode_metrics,
    family_of,
    policy_name,
    summarize,
)
from tendon_gym.agents.evaluation.tables import markdown_table, targets_table
from tendon_gym.agents.learning.policies import load_policy

from tendon_gym.env import DEFAULT_HORIZON


def name_clash(specs: list[str]) -> str | None:
    """Two policies the tables would name alike (a run folder ``x/NAME_s0`` and the shipped
    ``NAME_s0``, or two folders of one name): a one-line message, else None."""
    seen: dict[str, str] = {}
    for spec in specs:
        name = policy_name(spec)
        if name in seen and seen[name] != spec:
            return (f"--policy {seen[name]} and --policy {spec} would both be named {name!r} "
                    "in the tables: compare them in separate runs, or copy one run folder "
                    "to another name")
        seen[name] = spec
    return None


def check_policies(specs: list[str], env: Any, best: bool = False) -> str | None:
    """Load every policy once; the first failure (or a :func:`name_clash`) as a one-line
    message, else None."""
    clash = name_clash(specs)
    if clash:
        return clash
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
    privileged MPC plans one env at a time, on the first ``mpc_episodes`` seeds."""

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
    episode of each (for the plots). ``mpc``: the privileged MPC's settings; it runs on the
    first ``mpc_episodes`` seeds only (None: all), being slow. ``preview``: the reference
    preview every policy's observation carries (:func:`common_preview`); ``steps``: every
    task's episodes this many control periods long (default each task's own).
    ``mapper``: runs every policy × task as a task of its own
    (:func:`tendon_gym.agents.common.cluster.ray_mapper`); the results are the same."""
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


def compare(policies: list[str], tasks: list[str], episodes: int, seed: int,
            out: Path, best: bool = False, progress: bool = True, mpc: Any = None,
            mpc_episodes: int | None = None, overwrite: bool = False,
            steps: int | None = None, mapper: Any = None) -> dict[str, Any]:
    """Run every policy on every task for ``episodes`` seeds (the privileged MPC on the first
    ``mpc_episodes``); write files to ``out``: results.json/.csv (summary), episodes.csv
    (every episode), results.md, targets.md (the pooled families against the targets,
    when there are any), aggregate.csv and performance_profile.png (the families across
    tasks, rliable: :mod:`~tendon_gym.agents.evaluation.aggregate`), PNGs,
    learning_curves.png (of the trained policies), timing.csv (wall seconds per episode)
    and manifest.json. ``out`` must be new or empty, or with ``overwrite`` hold only an
    earlier comparison (:mod:`tendon_gym.agents.common.outdir`); it is checked first and
    written only once every episode has run, so an interrupted comparison leaves it as it
    was."""
    from tendon_gym.agents.common.outdir import check, writing

    check(out, "evaluate.py", overwrite=overwrite)
    clash = name_clash(policies)
    if clash:
        raise ValueError(clash)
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
    scores = run_scores(df, summary)
    across = aggregate_table(scores)
    if scores:
        atomic_write_bytes(out / "aggregate.csv", across.to_csv(index=False).encode())
        plot_profiles(scores, out / "performance_profile.png")
    atomic_write_bytes(out / "results.md", (markdown_table(
        summary, episodes, seed, preview=preview) + aggregate_markdown(across)).encode())
    targets = targets_table(summary, residual_families(policies, best))
    if targets:  # only when a pooled family was evaluated
        atomic_write_bytes(out / "targets.md", (targets + "\n").encode())
    for task in tasks:
        plot_task(first[task], task, out / f"{task}.png")
    plot_ratios(summary, out / "cost_ratios.png")
    runs = trained_runs(policies, best, curve=True)
    if runs:
        from tendon_gym.agents.learning.plots import plot_learning_curves

        plot_learning_curves(runs, out / "learning_curves.png")
    return results


def residual_families(policies: list[str], best: bool) -> set[str]:
    """The families (``NAME`` of ``NAME_sK``) among ``policies`` whose runs learned a
    correction to a base controller (``residual`` in their run.json)."""
    import json

    out = set()
    for run in trained_runs(policies, best):
        meta = run / "run.json"
        if meta.exists() and json.loads(meta.read_text()).get("config", {}).get("residual"):
            out.add(family_of(run.name))
    return out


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
