"""Copy a run's best model into a small shipped folder (``make models``).

    python -m tendon_gym.agents.ship runs/models/ppo_s0 models/ppo_s0

The shipped folder holds ``model.zip`` (the run's ``best_model.zip``: lowest mean cost on
the model-selection seeds), ``model_vecnormalize.pkl``, ``run.json`` and the learning
curve; ``tendon_gym.agents.load_policy`` loads it like a run folder.
"""

from __future__ import annotations

import argparse
import shutil
from pathlib import Path


def ship(run: Path, dest: Path) -> None:
    src = run / "best_model.zip"
    if not src.exists():
        raise FileNotFoundError(f"{src} not found: train the run first")
    tmp = dest.with_name(dest.name + ".tmp")
    if tmp.exists():
        shutil.rmtree(tmp)
    tmp.mkdir(parents=True)
    shutil.copy2(src, tmp / "model.zip")
    norm = run / "best_model_vecnormalize.pkl"
    if norm.exists():
        shutil.copy2(norm, tmp / "model_vecnormalize.pkl")
    for name in ("run.json", "learning_curve.csv", "learning_curve.png"):
        if (run / name).exists():
            shutil.copy2(run / name, tmp / name)
    if dest.exists():
        shutil.rmtree(dest)
    tmp.rename(dest)  # the folder appears whole


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("run", type=Path, help="trained run folder")
    p.add_argument("dest", type=Path, help="shipped folder to write")
    a = p.parse_args()
    ship(a.run, a.dest)
    print(f"shipped {a.run} -> {a.dest}")


if __name__ == "__main__":
    main()
