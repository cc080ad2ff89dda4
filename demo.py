#!/usr/bin/env python
"""The demo behind ``make demo``: reproduce the paper's figures, train the residual PPO
recipe for a few minutes, and compare it, the shipped models and the baselines on
held-out episodes of every task, in a report that says what the numbers mean.

    python demo.py --out runs/demo [--timesteps 300000] [--episodes 20]

Writes OUT/REPORT.md, OUT/paper/ (Figs 7-12), OUT/ppo_residual_demo/ (the run: model,
learning curve) and OUT/eval/ (results.json/.csv/.md, episodes.csv, PNGs). Progress is a
line per stage, per evaluation of the training run and per policy and task.
"""

from __future__ import annotations

import argparse
import shutil
import sys
import time
from pathlib import Path
from typing import Any

TASKS = ["moves", "step", "sine", "chirp"]
RECIPE = "ppo_residual"
RUN = "ppo_residual_demo"


def ratio_sentence(summary: Any, task: str, name: str) -> str:
    """'name: 0.17x [0.15, 0.20]' for one policy and task, or ''."""
    r = summary[(summary.task == task) & (summary.policy == name)]
    if r.empty:
        return ""
    r = r.iloc[0]
    return f"{r.ratio_to_reference:.2f}x [{r.ratio_ci_low:.2f}, {r.ratio_ci_high:.2f}]"


def summary_lines(s: Any, run: str, families: list[str], minutes: float) -> list[str]:
    """The report's opening: three lines a reader can stop after."""
    worst = s[(s.policy == run)].ratio_to_reference.max()
    beat = bool((s[s.policy == run].ratio_ci_high < 1.0).all())
    lines = [f"1. **The run trained here** ({RECIPE}, {minutes:.1f} min) costs "
             + ", ".join(f"{ratio_sentence(s, t, run)} on {t}" for t in TASKS)
             + " of the paper's controller's cost (1 = the paper's controller; [95 % CI]): "
             + ("better on every task." if beat else
                f"not yet better on every task (worst {worst:.2f}x): train longer.")]
    if families:
        best = {t: min(families, key=lambda f: float(s[(s.task == t) & (s.policy == f)]
                                                      .ratio_to_reference.iloc[0]))
                for t in TASKS}
        lines.append("2. **The shipped models**, three training seeds pooled per family: "
                     + "; ".join(f"{t}: best {best[t]} {ratio_sentence(s, t, best[t])}"
                                 for t in TASKS) + ".")
    else:
        lines.append("2. No shipped models were found (agents/models).")
    lines.append("3. The paper's experiments are reproduced (Figs 7-12 below): a 25° step "
                 "settling in about 0.2 s, a 2 Hz sine lagging by about 78 ms.")
    return lines


def report(out: Path, args: argparse.Namespace, paper: Any, summary: Any, seconds: float,
           minutes: float) -> str:
    from tendon_gym.agents.compare import markdown_table, verdicts
    from tendon_gym.agents.paper import format_table

    s = summary
    families = [p for p in dict.fromkeys(s[s.pooled_seeds > 0].policy)]
    zero = {t: s[(s.task == t) & (s.policy == "zero")].ratio_to_reference.iloc[0]
            for t in TASKS}
    lqr_chirp = s[(s.task == "chirp") & (s.policy == "lqr")].iloc[0]
    lines = ["# tendon-gym demo report", "",
             *summary_lines(s, RUN, families, minutes), "",
             f"Made by `python demo.py --out {out} --timesteps {args.timesteps} --episodes "
             f"{args.episodes}` in {seconds / 60:.1f} min.", "",
             "## The comparison", "",
             f"Every policy ran the same {args.episodes} held-out episodes per task (seeds "
             f"{args.seed}-{args.seed + args.episodes - 1}, disjoint from training and model "
             "selection). The cost is the env's own (lower is better). A ratio divides a "
             "policy's mean cost by the paper's colocated controller's on the same "
             "episodes; its 95 % CI is a paired bootstrap, much narrower than the cost's own "
             "CI because episodes differ far more from each other than the policies do on "
             "one episode. Bold rows pool a family's three training seeds.", "",
             "What looks alarming and is not:", "",
             f"- **zero** (both amplifiers off) costs {zero['moves']:.0f}-"
             f"{max(zero.values()):.0f}x the paper's controller: the tendons go slack and "
             "the joint never moves. It is the floor that shows learning happened.",
             f"- **lqr** (the model-based baseline) costs {lqr_chirp.ratio_to_reference:.0f}x"
             f" on the chirp: it has no tension constraint, follows the 4 Hz reference into "
             f"the 100 N tension limit and ends {lqr_chirp.terminated:.0%} of the episodes "
             "there, each charged the full cost of the steps it did not live. On the other "
             "tasks it is the strongest baseline (it feeds the reference rate forward).",
             "- **baseline-noncolocated** (the paper's controller on the joint "
             "potentiometer) costs about as much as the colocated one: the paper's two "
             "sensing modes differ in tension steadiness more than in tracking.", "",
             "Cost ratios with their 95 % CIs (log scale; 1 = the paper's controller; the "
             "zero policy is off this scale, its ratio written at the edge):", "",
             "![ratios](eval/cost_ratios.png)", "",
             *verdicts(s[s.policy.isin([RUN, *families])]), "",
             markdown_table(s, args.episodes, args.seed), "",
             "The first episode of each policy (joint angle against the reference, both "
             "tensions, both voltages):", ""]
    lines += [f"![{t}](eval/{t}.png)" for t in TASKS]
    lines += ["", "## The run trained here", "",
              f"`train.py --config {RECIPE} --timesteps {args.timesteps}`: the shipped "
              "residual recipe (a correction to the paper's controller's tension set-points, "
              "decided every 10 ms) for a few minutes instead of its full budget. Its "
              "learning curve: the ratio to the paper's controller on each model-selection "
              "task at each evaluation (dashed: the paper's controller).", "",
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
                   help="output folder (default runs/demo; replaced)")
    p.add_argument("--timesteps", type=int, default=300_000,
                   help="decisions of the training run (default 300000: 1.0 min on two "
                        "cores alone, 1.5 min with one of them busy; the whole demo 2.5 "
                        "and 3 min)")
    p.add_argument("--episodes", type=int, default=20,
                   help="held-out evaluation episodes per task (default 20)")
    p.add_argument("--seed", type=int, default=1000, help="first evaluation seed")
    p.add_argument("--models", nargs="+", metavar="NAME", default=None,
                   help="shipped models to compare (default: every one in agents/models)")
    args = p.parse_args(argv)
    if args.timesteps <= 0 or args.episodes <= 0:
        p.error("--timesteps and --episodes must be positive")

    import pandas as pd
    from tendon_gym.agents.compare import compare
    from tendon_gym.agents.paper import reproduce_paper
    from tendon_gym.agents.policies import shipped_models_dir
    from tendon_gym.agents.training import RunSpec, plot_learning_curves, recipe_config, train

    t0 = time.time()
    out = args.out
    if out.exists():
        shutil.rmtree(out)  # the demo's own folder: always a fresh report
    print("[1/3] reproducing the paper's experiments (Figs 7-12)", flush=True)
    paper = reproduce_paper(out / "paper")
    print(f"[2/3] training the {RECIPE} recipe for {args.timesteps} decisions "
          "(a line per evaluation)", flush=True)
    cfg = recipe_config(RECIPE)
    run = out / RUN
    t1 = time.time()
    train(RunSpec(algo="ppo", timesteps=args.timesteps, n_envs=cfg["n_envs"], seed=0,
                  out=run, config=cfg, residual=True, residual_scale=cfg["residual_scale"],
                  sensing=cfg.get("sensing", "colocated"), env_kwargs=cfg.get("env_kwargs", {}),
                  progress=False))
    minutes = (time.time() - t1) / 60
    plot_learning_curves([run], run / "learning_curve.png")
    models = sorted(str(m) for m in shipped_models_dir().glob("*_s[0-9]*")
                    if (m / "model.zip").exists()
                    and (args.models is None or m.name in args.models))
    if args.models is not None and len(models) < len(set(args.models)):
        p.error(f"--models: not every one of {args.models} is a shipped model "
                f"({', '.join(m.name for m in shipped_models_dir().glob('*_s[0-9]*'))})")
    policies = [str(run), *models, "baseline-colocated", "baseline-noncolocated", "lqr",
                "zero"]
    print(f"[3/3] comparing {len(policies)} policies on {args.episodes} held-out episodes "
          f"of each of {', '.join(TASKS)}", flush=True)
    results = compare(policies, TASKS, args.episodes, args.seed, out / "eval")
    summary = pd.DataFrame(results["summary"])
    text = report(out, args, paper, summary, time.time() - t0, minutes)
    (out / "REPORT.md").write_text(text)
    print(f"wrote {out / 'REPORT.md'} ({(time.time() - t0) / 60:.1f} min)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
