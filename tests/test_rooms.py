"""The rooms of the code import downwards only, and no module imports itself back.

Every ``import`` of the package's sources is read with ``ast`` (function-level imports
included, nothing run). The rooms, from the bottom (docs/architecture.md): the compiled
core, the Gymnasium face, the agents' common base, controllers, learning, evaluation,
then the tools on top (system identification, the scale-out). A module may import its own
room and the rooms below it.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

pytestmark = pytest.mark.fast  # make check

ROOT = Path(__file__).resolve().parents[1]

#: room -> the rooms below it that it may import
ROOMS = {
    "core": set(),
    "face": {"core"},
    "common": {"core", "face"},
    "controllers": {"core", "face", "common"},
    "learning": {"core", "face", "common", "controllers"},
    "evaluation": {"core", "face", "common", "controllers", "learning"},
    "agents": {"core", "face", "common", "controllers", "learning", "evaluation"},
    "sysid": {"core", "face", "common", "controllers"},
}


def module_of(path: Path) -> str:
    """The import name of a source file (the repository's agents/ is tendon_gym.agents)."""
    rel = path.relative_to(ROOT).with_suffix("")
    parts = list(rel.parts)
    if parts[0] == "agents":
        parts = ["tendon_gym", *parts]
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def room_of(module: str) -> str | None:
    """The room of a module of the package (None: not the package's)."""
    parts = module.split(".")
    if parts[0] != "tendon_gym":
        return None
    if len(parts) == 1:
        return "face"  # the package's __init__: registers the ids
    if parts[1] == "core":
        return "core"
    if parts[1] == "sysid":
        return "sysid"
    if parts[1] == "agents":
        if len(parts) > 2 and parts[2] in ("common", "controllers", "learning", "evaluation"):
            return parts[2]
        return "agents"
    return "face"


def sources() -> dict[str, Path]:
    files = [*(ROOT / "tendon_gym").rglob("*.py"), *(ROOT / "agents").rglob("*.py")]
    return {module_of(p): p for p in files if "__pycache__" not in p.parts}


def imports(path: Path, module: str, known: set[str]) -> dict[str, int]:
    """The package's modules ``path`` imports (-> a line), function level included."""
    pkg = module if path.name == "__init__.py" else module.rpartition(".")[0]
    out: dict[str, int] = {}
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        names: list[str] = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = pkg.split(".")[: len(pkg.split(".")) - node.level + 1]
                base = ".".join(up + ([base] if base else []))
            names = [base] + [f"{base}.{a.name}" for a in node.names]
        for n in names:
            while n and n not in known:
                n = n.rpartition(".")[0]
            if n and n != module:
                out.setdefault(n, node.lineno)
    return out


GRAPH = {m: imports(p, m, set(sources())) for m, p in sources().items()}


def test_the_rooms_are_the_ones_the_architecture_page_names():
    rooms = {room_of(m) for m in GRAPH}
    assert rooms == set(ROOMS)
    assert "tendon_gym.core.dynamics" in GRAPH and "tendon_gym.agents.learning.training" in GRAPH


@pytest.mark.parametrize("module", sorted(GRAPH))
def test_a_module_imports_only_its_room_and_the_rooms_below(module):
    room = room_of(module)
    bad = {m: line for m, line in GRAPH[module].items()
           if room_of(m) not in ROOMS[room] | {room} and not m == "tendon_gym"}
    if room == "core":  # the core imports nothing of the package outside it
        bad = {m: line for m, line in GRAPH[module].items() if room_of(m) != "core"}
    assert not bad, f"{module} ({room}) imports {bad} (line numbers)"


def test_no_module_imports_one_that_imports_it_back():
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    circles: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in GRAPH[v]:
            if w not in GRAPH or sources()[w].name == "__init__.py":
                continue  # (importing a package runs its __init__: not a module's import)
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            group = []
            while True:
                w = stack.pop()
                on.discard(w)
                group.append(w)
                if w == v:
                    break
            if len(group) > 1:
                circles.append(sorted(group))

    for v in sorted(GRAPH):
        if v not in index:
            visit(v)
    assert not circles, circles
