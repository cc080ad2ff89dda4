#!/usr/bin/env python
"""The demo behind ``make demo``: reproduce the paper's figures, train one short PPO run,
evaluate it and the shipped models against both baselines on held-out seeds, and write a
report that says what the numbers mean.

    python demo.py --out runs/demo [--timesteps 1000000] [--episodes 50]

Writes OUT/REPORT.md, OUT/paper/ (Figs 7-12), OUT/ppo_short/ (the short run: model,
learning curve) and OUT/eval/ (results.json/.csv/.md, episodes.csv, PNGs).
"""

from __future__ import annotations

import argparse
import shutil
import sys
import time
from pathlib import Path
from typing import Any

SHIPPED = Path(__file__).resolve().parent / "agents" / "models"


def shipped_models() -> list[str]:
    return sorted(str(p) for p in SHIPPED.glob("*_s[0-9]*") if (p / "model.zip").exists())


def sentence_for(summary: Any, task: str, name: str) -> str:
    """One sentence on ``name``'s cost ratio on ``task`` (with its CI), or ''."""
    r = summary[(summary.task == task) & (summary.policy == name)]
    if r.empty:
        return ""
    r = r.iloc[0]
    lo, hi, x = r.ratio_ci_low, r.ratio_ci_high, r.ratio_to_reference
    if hi < 1.0:
        verdict = "cheaper than the paper's controller (the whole 95 % CI is below 1)"
    elif lo > 1.0:
        verdict = "costlier than the paper's controller (the whole 95 % CI is above 1)"
    else:
        verdict = "not distinguishable from the paper's controller (the CI contains 1)"
    slack = f", {r.slack_steps:.1f} slack steps per episode" if r.slack_steps > 0 else ""
    return (f"- **{name}** on {task}: {x:.3f}x [{lo:.3f}, {hi:.3f}] the colocated "
            f"baseline's cost: {verdict}{slack}.")


def trained_timesteps(models: list[str]) -> list[int]:
    """Timesteps each shipped model's run reached (its learning curve's last row)."""
    from tendon_gym.agents.training import read_curve

    curves = [read_curve(Path(m) / "learning_curve.csv") for m in models
              if (Path(m) / "learning_curve.csv").exists()]
    return [int(c["timesteps"][-1]) for c in curves if c]


def _longer(models: list[str], timesteps: int) -> str:
    """'; the shipped models below were trained A-B times longer' (or '')."""
    steps = trained_timesteps(models)
    if not steps:
        return ""
    lo, hi = min(steps) / timesteps, max(steps) / timesteps
    return (f"; the shipped models below were trained {lo:.1f}-{hi:.1f} times as long "
            "(docs/experiments.md)")


def _verdict(short: Any, zero: Any, base: Any, learned: bool, longer: str = "") -> str:
    """What the short run has learned, in a sentence, from its metrics."""
    if not learned:
        return ("**this run has not learned yet** (less than half the zero policy's cost is "
                "the bar); a longer --timesteps is needed.")
    taut = (f"it has learned to hold the tendons taut ({short.slack_steps:.1f} slack steps "
            f"per episode against the zero policy's {zero.slack_steps:.0f})")
    if short.rms_error_deg < zero.rms_error_deg:
        track = (f" and to track (RMS error {short.rms_error_deg:.1f}° against the zero "
                 f"policy's {zero.rms_error_deg:.1f}° and the paper's controller's "
                 f"{base.rms_error_deg:.1f}°)")
    else:
        track = (f", but not yet to track (RMS error {short.rms_error_deg:.1f}°, no better "
                 f"than the zero policy's {zero.rms_error_deg:.1f}°; the paper's "
                 f"controller: {base.rms_error_deg:.1f}°)")
    return taut + track + longer + "."


def report(out: Path, args: argparse.Namespace, paper: Any, summary: Any, seconds: float,
           models: list[str]) -> str:
    from tendon_gym.agents.compare import TARGETS, markdown_table
    from tendon_gym.agents.paper import format_table

    s = summary
    short = s[(s.task == "random_steps") & (s.policy == "ppo_short")].iloc[0]
    zero = s[(s.task == "random_steps") & (s.policy == "zero")].iloc[0]
    base = s[(s.task == "random_steps") & (s.policy == "baseline-colocated")].iloc[0]
    learned = short.cost < 0.5 * zero.cost
    lines = [
        "# tendon-gym demo report", "",
        f"Made by `python demo.py --out {out} --timesteps {args.timesteps} --episodes "
        f"{args.episodes}` in {seconds:.0f} s.", "",
        "## 1. The paper's experiments (the paper's controller, both sensing modes)", "",
        "The table gives the step and sine metrics of the paper's Figs 7-11 as simulated. "
        "Both sensing modes settle the 25° step in about 0.2 s with a few per cent "
        "overshoot and keep both tendons taut; on the 2 Hz sine both lag by about 78 ms "
        "with the amplitude kept, as the paper describes (\"a time delay mostly due to the "
        "motor dynamics\").", "",
        format_table(paper), "",
        "| | |", "|---|---|",
        "| ![Fig 7](paper/fig7_step_noncolocated.png) | ![Fig 8](paper/fig8_step_colocated.png) |",
        "| ![Fig 10](paper/fig10_sine_noncolocated.png) | "
        "![Fig 11](paper/fig11_sine_colocated.png) |",
        "| ![Fig 9](paper/fig9_tension_profiles.png) | "
        "![Fig 12](paper/fig12_tendon_characteristic.png) |", "",
        "![randomised family](paper/randomized_step_family.png)", "",
        "The last figure is the colocated controller's 25° step on 20 randomly perturbed "
        "plants: the nominal gains are not robust-tuned, so the worst plants overshoot "
        "more and settle later.", "",
        f"## 2. A short PPO run ({args.timesteps} timesteps, recipe `agents/configs/ppo.yaml`)",
        "",
        f"Its learning curve (![curve](ppo_short/learning_curve.png)) shows the mean cost "
        f"over 32 model-selection episodes (shaded: ± 1.96 standard errors of that mean) at "
        f"each evaluation. On the {args.episodes} held-out random-steps episodes it costs "
        f"{short.cost:.0f} against the zero policy's {zero.cost:.0f} and the paper's "
        f"controller's {base.cost:.0f}: "
        + _verdict(short, zero, base, learned, _longer(models, args.timesteps)), "",
        "## 3. The shipped models against both baselines", "",
        f"Every policy ran the same {args.episodes} episodes per task (seeds "
        f"{args.seed}-{args.seed + args.episodes - 1}, disjoint from training and model "
        "selection). Cost is the env's own (lower is better); its 95 % CI is a bootstrap "
        "over the episodes. The ratio column divides each policy's mean cost by the "
        "colocated baseline's on the same episodes; its CI is a paired bootstrap, which is "
        "why it is much narrower than the cost's own CI: the episodes differ far more from "
        "each other than the policies do on one episode. The next column divides it by the "
        "LQR's (`agents/lqr.py`, the model-based baseline; the MPC oracle is too slow for "
        "the demo: `make results` runs it): the gap to a controller that knows the model. "
        "Bold rows pool the three training seeds of a family. \"Held angle / target\" is "
        "where the joint comes to rest under each target held at least 0.3 s, as a "
        "fraction of the target (no value on the sine): below 1 the policy stops short, "
        "towards 0. On random steps that pays, since the next target is equally likely "
        "anywhere in ±60°, and the policies trained there learn it; the paper's "
        "controller fed 0.9 × its reference gains as much (README, \"What this shows\").",
        "",
    ]
    families = (*TARGETS, "ppo_short")
    for task in ("random_steps", "step", "sine"):
        lines += [x for x in (sentence_for(s, task, n) for n in families) if x]
    lines += ["", markdown_table(s, args.episodes, args.seed), "",
              "Cost ratios with their 95 % CIs (log scale; 1 = the paper's controller):", "",
              "![ratios](eval/cost_ratios.png)", "",
              "The trajectories of each family's first episode (a column per family, each "
              "training seed a line): joint angle against the reference, both tensions, "
              "both voltages.", "",
              "![random steps](eval/random_steps.png)", "", "![step](eval/step.png)", "",
              "![sine](eval/sine.png)", ""]
    if not models:
        lines += ["(No shipped models were found in models/.)", ""]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", type=Path, default=Path("runs/demo"), help="output folder")
    p.add_argument("--timesteps", type=int, default=1_000_000,
                   help="timesteps of the short PPO run (default 1e6: ≈ 2 min on a quiet "
                        "2-core machine, longer when the cores are shared)")
    p.add_argument("--episodes", type=int, default=50, help="evaluation episodes per task")
    p.add_argument("--seed", type=int, default=1000, help="first evaluation seed")
    p.add_argument("--threads", type=int, default=1, help="torch threads")
    args = p.parse_args(argv)
    if args.timesteps <= 0 or args.episodes <= 0:
        p.error("--timesteps and --episodes must be positive")

    import pandas as pd
    from tendon_gym.agents.compare import compare
    from tendon_gym.agents.paper import reproduce_paper
    from tendon_gym.agents.training import RunSpec, default_config, merge, train

    t0 = time.time()
    out = args.out
    print("[1/3] reproducing the paper's experiments (Figs 7-12) ...", flush=True)
    paper = reproduce_paper(out / "paper")
    print(f"[2/3] training PPO for {args.timesteps} timesteps ...", flush=True)
    cfg = merge(default_config("ppo"), {"eval_freq": max(args.timesteps // 5, 1)})
    run = out / "ppo_short"
    if run.exists():
        shutil.rmtree(run)  # the demo's own run folder: always a fresh run
    train(RunSpec(algo="ppo", timesteps=args.timesteps, n_envs=cfg["n_envs"], seed=0,
                  out=run, config=cfg, threads=args.threads))
    models = shipped_models()
    print(f"[3/3] evaluating it, {len(models)} shipped models and the baselines on "
          f"{args.episodes} held-out episodes per task ...", flush=True)
    policies = [str(run), *models, "baseline-colocated", "baseline-noncolocated", "lqr",
                "zero"]
    results = compare(policies, ["random_steps", "step", "sine"], args.episodes, args.seed,
                      out / "eval")
    summary = pd.DataFrame(results["summary"])
    text = report(out, args, paper, summary, time.time() - t0, models)
    (out / "REPORT.md").write_text(text)
    print(f"wrote {out / 'REPORT.md'} ({time.time() - t0:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
