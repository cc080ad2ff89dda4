"""Time to quality: when a training run's selected model first beats its selection
yardstick on every model-selection task.

Read from each run's learning curve (``learning_curve.csv``: every evaluation's wall
time, decisions and, for a recipe with a ``selection_mix``, each task's cost ratio to its
``selection_reference`` on the same selection episodes, seeds 10000+: the paper's
controller, the tracking form, or the strongest same-information controller per task).
A run reaches quality at the first evaluation with every task's ratio below 1
(``--below``).

    python benchmarks/time_to_quality.py agents/models/ppo_residual_s0 runs/my_run ...
    python benchmarks/time_to_quality.py --train ppo_residual --seed 7 --minutes 6
    python benchmarks/time_to_quality.py --train ppo_residual --config fast.yaml --seed 7

``--train`` first trains the recipe on the given seeds (one run after another, each
alone on the machine; ``--side-by-side`` runs two at once, one per core), each stopped
after ``--minutes`` of training (a checkpoint is kept) or, with ``--stop-at-quality``, at
the evaluation that first reaches quality (its best model is then that evaluation's), and
then reads their curves. ``--held-out N`` scores each run's best model on N fresh
episodes per selection task (``evaluate.py``: seeds 1000+, held out from training and
model selection) against the run's selection yardstick (the strongest controller with its
information unless its ``selection_reference`` names another).
Prints a table and, with ``--json``, writes it. The wall times include the periodic
evaluations (they are part of what a user waits for).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tendon_gym.agents.learning.curves import best_index, read_curve, run_config  # noqa: E402


def time_to_quality(run: Path, below: float = 1.0) -> dict[str, object]:
    """When the run first had every selection task's ratio below ``below``: wall seconds,
    decisions, the ratios then, and the run's best ratios (at its best score)."""
    c = read_curve(Path(run) / "learning_curve.csv")
    tasks = [k[len("ratio_"):] for k in c if k.startswith("ratio_")]
    if not tasks:
        raise ValueError(f"{run}: the learning curve has no per-task ratios (a recipe "
                         "with a selection_mix writes them)")
    ok = np.all([c[f"ratio_{t}"] < below for t in tasks], axis=0)
    first = int(np.argmax(ok)) if ok.any() else None
    best = best_index(Path(run), c)
    return {"run": str(run), "tasks": tasks,
            "seconds": float(c["wall_s"][first]) if first is not None else math.nan,
            "decisions": int(c["decisions"][first]) if first is not None else None,
            "ratios": ({t: float(c[f"ratio_{t}"][first]) for t in tasks}
                       if first is not None else {}),
            "best_seconds": float(c["wall_s"][best]),
            "best_ratios": {t: float(c[f"ratio_{t}"][best]) for t in tasks},
            "trained_seconds": float(c["wall_s"][-1])}


def train(recipe: str, seed: int, out: Path, minutes: float, folder: Any,
          overlays: tuple[Path, ...] = ()) -> subprocess.Popen:
    """Start ``train.py`` on ``recipe`` (and the config files ``overlays`` over it) and
    ``seed`` into ``out`` (a run this benchmark wrote before is replaced; anything else
    there is refused), its log beside it."""
    cmd = [sys.executable, str(ROOT / "train.py"), "--config", recipe,
           *[a for f in overlays for a in ("--config", str(Path(f).resolve()))],
           "--seed", str(seed), "--out", str(out), "--overwrite", "--no-progress"]
    folder.add_dir(out)  # the run's own manifest lists its files
    folder.add(out.with_suffix(".log"))
    log = open(out.with_suffix(".log"), "w")  # noqa: SIM115 - closed with the process
    proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, cwd=ROOT,
                            env={**os.environ, "OMP_NUM_THREADS": "1"})
    proc.deadline = time.time() + 60.0 * minutes  # type: ignore[attr-defined]
    proc.run = out  # type: ignore[attr-defined]
    return proc


def reached(run: Path, below: float) -> bool:
    """Whether the run's curve has an evaluation with every task's ratio below ``below``."""
    try:
        return math.isfinite(time_to_quality(run, below)["seconds"])
    except (OSError, ValueError, KeyError, IndexError):  # no curve (or no row) yet
        return False


def wait(procs: list[subprocess.Popen], stop_below: float | None = None) -> None:
    """Wait for the runs, stopping each (SIGINT: it checkpoints) at its deadline or, with
    ``stop_below``, once it has reached quality."""
    while any(p.poll() is None for p in procs):
        for p in procs:
            if p.poll() is None and p.deadline < math.inf and (  # type: ignore[attr-defined]
                    time.time() > p.deadline  # type: ignore[attr-defined]
                    or (stop_below is not None and reached(p.run, stop_below))):  # type: ignore[attr-defined]
                p.send_signal(signal.SIGINT)
                p.deadline = math.inf  # type: ignore[attr-defined]
        time.sleep(0.5)


def yardstick(run: Path) -> str:
    """The ``results.json`` column of the run's selection yardstick: ``ratio_to_NAME`` for
    a ``selection_reference`` naming a controller, else ``ratio_to_strongest`` (the
    strongest controller with its information, the default)."""
    ref = run_config(run).get("selection_reference")
    return f"ratio_to_{ref}" if ref and ref != "strongest" else "ratio_to_strongest"


def held_out(run: Path, episodes: int, tasks: list[str]) -> dict[str, float]:
    """The run's best model's cost ratio to its selection yardstick (:func:`yardstick`) on
    ``episodes`` fresh episodes of each task (``evaluate.py`` into ``run``_heldout)."""
    out = Path(f"{run}_heldout")
    cmd = [sys.executable, str(ROOT / "evaluate.py"), "--policy", str(run),
           "--episodes", str(episodes), "--out", str(out), "--overwrite", "--no-progress",
           *[a for t in tasks for a in ("--task", t)]]
    subprocess.run(cmd, check=True, cwd=ROOT, stdout=subprocess.DEVNULL,
                   env={**os.environ, "OMP_NUM_THREADS": "1"})
    rows = json.loads((out / "results.json").read_text())["summary"]
    col = yardstick(run)
    return {r["task"]: float(r[col]) for r in rows
            if r["policy"] == run.name or r["policy"] == str(run)}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("runs", nargs="*", type=Path,
                   help="run folders (or shipped models, agents/models/NAME)")
    p.add_argument("--train", metavar="RECIPE", help="train this recipe first")
    p.add_argument("--config", action="append", default=[], type=Path, metavar="FILE",
                   help="with --train: a config file merged over the recipe (repeatable)")
    p.add_argument("--seed", type=int, action="append", help="seeds to train (repeatable)")
    p.add_argument("--minutes", type=float, default=8.0,
                   help="stop each trained run after this many minutes (default 8)")
    p.add_argument("--side-by-side", action="store_true",
                   help="train two runs at once (one per core)")
    p.add_argument("--out", type=Path, default=Path("runs/time_to_quality"),
                   help="folder for the trained runs")
    p.add_argument("--below", type=float, default=1.0,
                   help="quality: every task's ratio below this (default 1)")
    p.add_argument("--stop-at-quality", action="store_true",
                   help="with --train: stop each run at its first evaluation with quality")
    p.add_argument("--held-out", type=int, default=0, metavar="N",
                   help="score each run's best model on N fresh episodes per task")
    p.add_argument("--json", type=Path, help="also write the table as JSON")
    args = p.parse_args(argv)
    runs = list(args.runs)
    if args.train:
        from tendon_gym.agents.common.outdir import read_manifest, writing

        todo = [args.out / f"{args.train}_s{s}" for s in (args.seed or [0])]
        width = 2 if args.side_by_side else 1
        with writing(args.out, "time_to_quality",
                     resume=read_manifest(args.out) is not None) as folder:
            for i in range(0, len(todo), width):
                group = todo[i:i + width]
                wait([train(args.train, int(r.name.rsplit("_s", 1)[1]), r, args.minutes,
                            folder, tuple(args.config)) for r in group],
                     args.below if args.stop_at_quality else None)
                if args.held_out:
                    for r in group:
                        folder.add_dir(Path(f"{r}_heldout"))
        runs += todo
    if not runs:
        p.error("give run folders or --train RECIPE")
    results = [time_to_quality(r, args.below) for r in runs]
    for r, res in zip(runs, results, strict=True):
        if args.held_out:
            res["held_out"] = held_out(Path(r), args.held_out, res["tasks"])
    print(f"quality: every selection task's ratio to the run's selection yardstick below "
          f"{args.below:g}\n")
    extra = f" held out ({args.held_out} episodes a task) |" if args.held_out else ""
    print(f"| run | time to quality | decisions then | ratios then | best ratios (at) |{extra}")
    print("|---|---|---|---|---|" + ("---|" if args.held_out else ""))
    for r in results:
        when = (f"{r['seconds'] / 60:.1f} min" if math.isfinite(r["seconds"])
                else f"not within {r['trained_seconds'] / 60:.1f} min")
        then = ", ".join(f"{t} {v:.2f}" for t, v in r["ratios"].items()) or "–"
        best = ", ".join(f"{t} {v:.2f}" for t, v in r["best_ratios"].items())
        held = ", ".join(f"{t} {v:.2f}" for t, v in r.get("held_out", {}).items())
        print(f"| {r['run']} | {when} | {r['decisions'] or '–'} | {then} | {best} "
              f"({r['best_seconds'] / 60:.1f} min) |" + (f" {held} |" if args.held_out else ""))
    if args.json:
        args.json.write_text(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
