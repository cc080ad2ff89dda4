"""Copy a run's best model into a small shipped folder (``make models``).

    python -m tendon_gym.agents.learning.ship runs/models/ppo_s0 agents/models/ppo_s0

The shipped folder holds ``model.zip`` (the run's ``best_model.zip``: the model
selection's choice), ``model_vecnormalize.pkl``, ``run.json``, the learning curve and
``manifest.json``; ``tendon_gym.agents.load_policy`` loads it like a run folder. It is
written beside the destination and then renamed onto it, so it appears whole; a
destination is replaced only if it is a shipped model (its manifest says so, or it holds
only a shipped model's files), never a folder holding anything else.
"""

from __future__ import annotations

import argparse
import shutil
from pathlib import Path

from tendon_gym.agents.common.outdir import (
    OutputError,
    OutputFolder,
    check,
    foreign,
    read_manifest,
    remove_written,
    writing,
)

#: what a shipped folder holds (those of a folder shipped before manifests existed)
FILES = ("model.zip", "model_vecnormalize.pkl", "run.json", "learning_curve.csv",
         "learning_curve.png")


def _replaceable(dest: Path) -> None:
    """``OutputError`` unless ``dest`` may be replaced by a shipped model."""
    if not dest.exists() or read_manifest(dest) is not None:
        check(dest, "ship", overwrite=True)
        return
    strange = [f for f in foreign(dest) if f not in FILES]
    if strange:
        raise OutputError(f"{dest} holds files that are not a shipped model's "
                          f"({', '.join(strange[:5])}): not replaced")


def _remove(dest: Path) -> None:
    if read_manifest(dest) is None:  # shipped before manifests: its files by their names
        OutputFolder(dest.resolve(), "ship", created=True,
                     files={n for n in FILES if (dest / n).exists()}).save()
    remove_written(dest)
    dest.rmdir()


def ship(run: Path, dest: Path) -> None:
    """Ship ``run``'s best model to ``dest`` (see the module docstring)."""
    src = run / "best_model.zip"
    if not src.exists():
        raise FileNotFoundError(f"{src} not found: train the run first")
    dest = Path(dest)
    _replaceable(dest)
    tmp = dest.with_name(f".{dest.name}.tmp")
    if tmp.exists():
        if (read_manifest(tmp) or {}).get("tool") != "ship":
            raise OutputError(f"{tmp} is in the way and is not a shipped model being written")
        _remove(tmp)
    with writing(tmp, "ship") as folder:
        copies = [(src, "model.zip"), (run / "best_model_vecnormalize.pkl",
                                       "model_vecnormalize.pkl")]
        copies += [(run / name, name) for name in FILES[2:]]
        for s, name in copies:
            if s.exists():
                shutil.copy2(s, tmp / name)
                folder.add(tmp / name)
    if dest.exists():
        _remove(dest)
    tmp.rename(dest)  # the folder appears whole


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("run", type=Path, help="trained run folder")
    p.add_argument("dest", type=Path, help="shipped folder to write")
    a = p.parse_args()
    try:
        ship(a.run, a.dest)
    except (OutputError, FileNotFoundError) as e:
        p.error(str(e))
    print(f"shipped {a.run} -> {a.dest}")


if __name__ == "__main__":
    main()
