"""The commands a tool prints for the user to run next, as the user can type them.

A tool started as ``.venv/bin/python train.py`` (the README's way, with no venv active)
must not say ``python train.py``: that runs another interpreter, or none. The printed
interpreter is the one running the tool: ``python`` when that is the first on the PATH,
else its path (relative to the working directory when it lies below it).
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path


def python() -> str:
    """The interpreter running this process, as a command the user can type here."""
    exe = Path(sys.executable)
    on_path = shutil.which("python")
    if on_path and Path(on_path).resolve() == exe.resolve():
        return "python"
    try:
        rel = exe.relative_to(Path.cwd())
    except ValueError:
        return str(exe)
    return str(rel) if rel.parts and rel.parts[0] != ".." else str(exe)


def command(tool: str) -> str:
    """How to run ``tool`` (train, evaluate, demo) again as the user started this one:
    the repository's script with this interpreter, else the installed command."""
    prog = Path(sys.argv[0]).name if sys.argv and sys.argv[0] else ""
    if prog.endswith(".py"):
        return f"{python()} {tool}.py"
    name = f"tendon-gym-{tool}"
    return name if shutil.which(name) else f"{python()} -m tendon_gym.agents." + {
        "train": "learning.cli", "evaluate": "evaluation.cli"}.get(tool, tool)


