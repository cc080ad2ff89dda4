#!/usr/bin/env python
"""The demo behind ``make demo``: reproduce the paper's figures, train two short PPO runs
(plain and residual on the paper's controller), compare them with both baselines, and
write a report.

    python demo.py --out runs/demo [--timesteps 200000]

Writes OUT/REPORT.md, OUT/paper/ (Figs 7-12), OUT/ppo/, OUT/ppo_residual/ (models,
learning curves) and OUT/eval/ (results.json/.csv/.md and one PNG per task).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", type=Path, default=Path("runs/demo"), help="output folder")
    p.add_argument("--timesteps", type=int, default=200_000,
                   help="PPO timesteps per run (default 200k ≈ 30 s each)")
    p.add_argument("--episodes", type=int, default=3, help="evaluation episodes per task")
    args = p.parse_args(argv)
    if args.timesteps <= 0 or args.episodes <= 0:
        p.error("--timesteps and --episodes must be positive")

    from agents.compare import compare, markdown_table
    from agents.paper import format_table, reproduce_paper
    from agents.training import RunSpec, default_config, merge, train

    t0 = time.time()
    out = args.out
    print("[1/4] reproducing the paper's experiments (Figs 7-12) ...", flush=True)
    paper = reproduce_paper(out / "paper")
    runs = {}
    for i, (name, residual) in enumerate((("ppo", False), ("ppo_residual", True)), start=2):
        print(f"[{i}/4] training {name} for {args.timesteps} timesteps ...", flush=True)
        cfg = merge(default_config("ppo"), {"eval_freq": max(args.timesteps // 4, 1)})
        spec = RunSpec(algo="ppo", timesteps=args.timesteps, n_envs=cfg["n_envs"], seed=0,
                       out=out / name, config=cfg, residual=residual)
        train(spec)
        runs[name] = out / name
    print("[4/4] comparing against the paper's controller ...", flush=True)
    policies = [str(runs["ppo"]), str(runs["ppo_residual"]), "baseline-colocated",
                "baseline-noncolocated", "zero"]
    results = compare(policies, ["step", "sine", "random_steps"], args.episodes, 0,
                      out / "eval")
    report = [
        "# tendon-gym demo report", "",
        f"Made by `python demo.py --out {out} --timesteps {args.timesteps}` in "
        f"{time.time() - t0:.0f} s.", "",
        "## The paper's experiments, both sensing modes (baseline controller)", "",
        format_table(paper), "",
        "![Fig 7](paper/fig7_step_noncolocated.png) ![Fig 8](paper/fig8_step_colocated.png)",
        "![Fig 9](paper/fig9_tension_profiles.png)",
        "![Fig 10](paper/fig10_sine_noncolocated.png) ![Fig 11](paper/fig11_sine_colocated.png)",
        "![Fig 12](paper/fig12_tendon_characteristic.png)", "",
        f"## Short PPO runs ({args.timesteps} timesteps each) against the baselines", "",
        "Cost = −return (lower is better); mean ± std over the episodes.", "",
        markdown_table(results), "",
        "![step](eval/step.png) ![sine](eval/sine.png) ![random steps](eval/random_steps.png)",
        "", "Learning curves: ![ppo](ppo/learning_curve.png) "
        "![ppo residual](ppo_residual/learning_curve.png)", "",
    ]
    (out / "REPORT.md").write_text("\n".join(report))
    print(f"wrote {out / 'REPORT.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
