#!/usr/bin/env python
"""The demo behind ``make demo``: reproduce the paper's figures, train the residual PPO
recipe for a few minutes, and compare it, the shipped models and the baselines on
held-out episodes of every task, in a report that says what the numbers mean.

    python demo.py --out runs/demo [--decisions 2000000] [--episodes 20]

Writes OUT/REPORT.md, OUT/paper/ (Figs 7-12), OUT/ppo_residual_demo/ (the run: model,
learning curve) and OUT/eval/ (results.json/.csv/.md, episodes.csv, PNGs). Progress is a
line per stage, per evaluation of the training run and per policy and task.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

TASKS = ["moves", "step", "sine", "chirp"]
RECIPE = "ppo_residual"
RUN = "ppo_residual_demo"
#: the controllers every report compares with
COMPARED = ["baseline-colocated", "baseline-tracking-colocated", "baseline-noncolocated",
            "lqr", "zero"]


def _cell(summary: Any, task: str, name: str, col: str = "ratio_to_reference") -> str:
    """'0.17x [0.15, 0.20]' of one policy, task and ratio column, or '–'."""
    r = summary[(summary.task == task) & (summary.policy == name)]
    if r.empty or col not in r or pd_isna(r.iloc[0][col]):
        return "–"
    r = r.iloc[0]
    lo, hi = ((r.ratio_ci_low, r.ratio_ci_high) if col == "ratio_to_reference"
              else (r[f"{col}_ci_low"], r[f"{col}_ci_high"]))
    return f"{r[col]:.3g}x [{lo:.3g}, {hi:.3g}]"


def pd_isna(v: Any) -> bool:
    import pandas as pd

    return bool(pd.isna(v))


def verdict(s: Any, name: str) -> str:
    """Whether ``name`` beats the paper's controller and the strongest same-information
    controller on every task, and whether it comes to rest at its held targets."""
    rows = s[s.policy == name].set_index("task")
    beat_paper = bool((rows.ratio_ci_high < 1.0).all())
    beat_best = [t for t in rows.index if rows.loc[t, "ratio_to_strongest_ci_high"] < 1.0
                 or rows.loc[t, "strongest_controller"] == name]
    short = {t: float(g) for t, g in rows.hold_gain.items()
             if not pd_isna(g) and g < HOLD_GAIN}
    parts = [("better than the paper's controller on every task" if beat_paper else
              "not yet better than the paper's controller on every task "
              f"(worst {rows.ratio_to_reference.max():.2f}x)")]
    parts.append(f"better than the strongest same-information controller on "
                 f"{len(beat_best)} of {len(rows)} tasks"
                 + (f" ({', '.join(beat_best)})" if 0 < len(beat_best) < len(rows) else ""))
    if short:
        parts.append("and it stops short of its held targets (held angle / target "
                     + ", ".join(f"{g:.2f} on {t}" for t, g in short.items())
                     + f", below {HOLD_GAIN}): not a policy to use as it is")
    return "; ".join(parts) + "."


#: a policy that comes to rest below this fraction of its held targets stops short
HOLD_GAIN = 0.97


def summary_lines(s: Any, run: str, families: list[str], minutes: float, decisions: int,
                  paper: dict[str, Any]) -> list[str]:
    """The report's opening: three lines a reader can stop after."""
    tasks = list(dict.fromkeys(s.task))
    best = {t: s[s.task == t].strongest_controller.dropna().iloc[0] for t in tasks}
    lines = [f"1. **The run trained here** ({RECIPE}, {decisions} decisions, {minutes:.1f} "
             "min) costs " + ", ".join(f"{_cell(s, t, run)} on {t}" for t in tasks)
             + " of the paper's controller's cost (1 = the paper's controller; [95 % CI]), "
             "and " + ", ".join(f"{_cell(s, t, run, 'ratio_to_strongest')} of {best[t]}'s "
                                f"on {t}" for t in tasks)
             + ", the strongest controller with the same information on each task: "
             + verdict(s, run)]
    if families:
        fam_best = {t: min(families, key=lambda f: float(
            s[(s.task == t) & (s.policy == f)].ratio_to_strongest.iloc[0])) for t in tasks}
        seeds = ", ".join(f"{f} {int(s[s.policy == f].pooled_seeds.iloc[0])}"
                          for f in families)
        lines.append(f"2. **The shipped models**, the training seeds of each family pooled "
                     f"({seeds}; the best family per task): "
                     + "; ".join(f"{t}: {fam_best[t]} {_cell(s, t, fam_best[t])} of the "
                                 f"paper's controller, "
                                 f"{_cell(s, t, fam_best[t], 'ratio_to_strongest')} of "
                                 f"{best[t]}" for t in tasks) + ".")
    else:
        lines.append("2. No shipped models were found (agents/models).")
    step, sine = paper["step/colocated"], paper["sine/colocated"]
    lines.append("3. The paper's experiments are reproduced (Figs 7-12 below): the 25° step "
                 f"settles (2 %) in {step['settling_time_s']:.2f} s with "
                 f"{step['overshoot_pct']:.1f} % overshoot, the 2 Hz sine lags by "
                 f"{sine['phase_lag_ms']:.0f} ms (colocated sensing).")
    return lines


def report(out: Path, args: argparse.Namespace, paper: Any, summary: Any, seconds: float,
           minutes: float) -> str:
    from tendon_gym.agents.common.commands import python
    from tendon_gym.agents.evaluation.paper import format_table
    from tendon_gym.agents.evaluation.tables import markdown_table, verdicts

    s = summary
    families = [p for p in dict.fromkeys(s[s.pooled_seeds > 0].policy)]
    zero = s[s.policy == "zero"].ratio_to_reference
    lines = ["# tendon-gym demo report", "",
             *summary_lines(s, RUN, families, minutes, args.decisions, paper), "",
             f"Made by `{python()} demo.py --out {out} --decisions {args.decisions} --episodes "
             f"{args.episodes}` in {seconds / 60:.1f} min.", "",
             "## The comparison", "",
             f"Every policy ran the same {args.episodes} held-out episodes per task (seeds "
             f"{args.seed}-{args.seed + args.episodes - 1}, disjoint from training and model "
             "selection; each step at its own time and size, each sine and chirp at its own "
             "phase and amplitude). The cost is the env's own (lower is better). A ratio "
             "divides a policy's mean cost by a controller's on the same episodes.", "",
             "The controllers it is measured against:", "",
             "- **baseline-colocated**, the paper's controller (Fig 5): the yardstick every "
             "ratio is to. Its velocity loop damps the joint speed, so on a moving reference "
             "it lags by design.",
             "- **baseline-tracking-colocated**, the same controller with its velocity loop "
             "on the tracking error and the reference's acceleration fed forward (the same "
             "gains; the information the observation carries anyway). On the step it is the "
             "paper's controller; on moving references it costs a few percent of it.",
             "- **lqr**, the model-based LQR with a Kalman filter on the same sensors and a "
             "tension guard that keeps it inside the tension limit.",
             "- The strongest of these on each task is the **strongest same-information "
             "controller**: a learned policy that beats it has learned something no "
             "controller here knows.",
             f"- **zero** (both amplifiers off) costs {zero.min():.0f}-{zero.max():.0f}x the "
             "paper's controller: the tendons go slack and the joint never moves. It is the "
             "floor that shows learning happened.", "",
             "Cost ratios with their 95 % CIs (log scale; 1 = the paper's controller; the "
             "zero policy is off this scale, its ratio written at the edge):", "",
             "![ratios](eval/cost_ratios.png)", "",
             *verdicts(s, only=[RUN, *families]), "",
             markdown_table(s, args.episodes, args.seed, details=False), "",
             "The first episode of each policy (joint angle against the reference, both "
             "tensions, both voltages):", ""]
    lines += [f"![{t}](eval/{t}.png)" for t in TASKS]
    lines += ["", "## The run trained here", "",
              f"`train.py --config {RECIPE} --decisions {args.decisions}`: the shipped "
              f"{RECIPE} recipe for a few minutes instead of its full budget (a decision "
              "every 10 ms, so "
              f"{5 * args.decisions} env steps of 2 ms). Its learning curve: the ratio to "
              "the recipe's selection yardstick on each model-selection task at each "
              "evaluation (dashed: that yardstick).", "",
              f"![curve]({RUN}/learning_curve.png)", "",
              "## The paper's experiments (the paper's controller, both sensing modes)", "",
              format_table(paper), "",
              "| | |", "|---|---|",
              "| ![Fig 7](paper/fig7_step_noncolocated.png) | "
              "![Fig 8](paper/fig8_step_colocated.png) |",
              "| ![Fig 10](paper/fig10_sine_noncolocated.png) | "
              "![Fig 11](paper/fig11_sine_colocated.png) |",
              "| ![Fig 9](paper/fig9_tension_profiles.png) | "
              "![Fig 12](paper/fig12_tendon_characteristic.png) |", ""]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", type=Path, default=Path("runs/demo"),
                   help="output folder (default runs/demo): new, empty, or an earlier "
                        "demo's, whose files (those its manifest lists) are replaced; a "
                        "folder holding anything else is refused")
    p.add_argument("--decisions", type=int, default=2_000_000,
                   help="decisions of the training run, 10 ms each (default 2000000: 2.3 "
                        "min on two cores; the whole demo 4.2 min)")
    p.add_argument("--episodes", type=int, default=20,
                   help="held-out evaluation episodes per task (default 20)")
    p.add_argument("--seed", type=int, default=1000, help="first evaluation seed")
    p.add_argument("--models", nargs="+", metavar="NAME", default=None,
                   help="shipped models to compare (default: every one in agents/models)")
    args = p.parse_args(argv)
    if args.decisions <= 0 or args.episodes <= 0:
        p.error("--decisions and --episodes must be positive")
    from tendon_gym.agents.common.outdir import OutputError, check

    try:
        check(args.out, "demo.py", overwrite=True, flag=None)
    except OutputError as e:
        p.error(f"--out: {e}")
    from tendon_gym.agents.learning.policies import shipped_models_dir

    models = sorted(str(m) for m in shipped_models_dir().glob("*_s[0-9]*")
                    if (m / "model.zip").exists()
                    and (args.models is None or m.name in args.models))
    if args.models is not None and len(models) < len(set(args.models)):
        p.error(f"--models: not every one of {args.models} is a shipped model "
                f"({', '.join(m.name for m in shipped_models_dir().glob('*_s[0-9]*'))})")
    stage = ["starting"]
    from tendon_gym.agents.common.io import interrupts
    from tendon_gym.agents.learning.training import Interrupted

    try:
        with interrupts():
            return run(args, models, stage)
    except (KeyboardInterrupt, Interrupted):  # (the training stage raises the latter)
        print(f"\ninterrupted while {stage[0]}: {kept(args.out)}", file=sys.stderr)
        return 130


def kept(out: Path) -> str:
    """What an interrupted demo leaves in ``out``, and how to go on."""
    parts = []
    if (out / "paper" / "fig12_tendon_characteristic.png").exists():
        parts.append(f"the paper's figures in {out / 'paper'}")
    run = out / RUN
    if (run / "checkpoints" / "latest.json").exists():
        from tendon_gym.agents.common.commands import python

        parts.append(f"the training run in {run} (continue it with {python()} train.py "
                     f"--resume {run})")
    if not parts:
        return "nothing worth keeping was written; run the demo again"
    return "kept " + " and ".join(parts) + "; run the demo again for the report"


def run(args: argparse.Namespace, models: list[str], stage: list[str]) -> int:
    """The demo's three stages (``stage[0]`` says which one is running)."""
    import pandas as pd
    from tendon_gym.agents.common.io import atomic_write_text
    from tendon_gym.agents.common.outdir import writing
    from tendon_gym.agents.evaluation.compare import compare
    from tendon_gym.agents.evaluation.paper import reproduce_paper
    from tendon_gym.agents.learning.plots import plot_learning_curves
    from tendon_gym.agents.learning.recipes import RunSpec, recipe_config
    from tendon_gym.agents.learning.training import train

    t0 = time.time()
    out = args.out
    with writing(out, "demo.py", overwrite=True):
        stage[0] = "reproducing the paper's experiments"
        print("[1/3] reproducing the paper's experiments (Figs 7-12)", flush=True)
        paper = reproduce_paper(out / "paper")
        stage[0] = "training"
        print(f"[2/3] training the {RECIPE} recipe for {args.decisions} decisions "
              f"({5 * args.decisions} env steps; a line per evaluation)", flush=True)
        cfg = recipe_config(RECIPE)
        run = out / RUN
        t1 = time.time()
        train(RunSpec(algo=cfg["algo"], decisions=args.decisions, n_envs=cfg["n_envs"],
                      seed=0, out=run, config=cfg, residual=cfg.get("residual", False),
                      residual_scale=cfg.get("residual_scale", 0.3),
                      sensing=cfg.get("sensing", "colocated"),
                      env_kwargs=cfg.get("env_kwargs", {}), progress=False))
        minutes = (time.time() - t1) / 60
        plot_learning_curves([run], run / "learning_curve.png")
        policies = [str(run), *models, *COMPARED]
        stage[0] = "comparing the policies"
        print(f"[3/3] comparing {len(policies)} policies on {args.episodes} held-out "
              f"episodes of each of {', '.join(TASKS)}", flush=True)
        results = compare(policies, TASKS, args.episodes, args.seed, out / "eval")
        summary = pd.DataFrame(results["summary"])
        text = report(out, args, paper, summary, time.time() - t0, minutes)
        atomic_write_text(out / "REPORT.md", text)
    print(f"wrote {out / 'REPORT.md'} ({(time.time() - t0) / 60:.1f} min)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
