"""The docs' tables of every declared quantity, generated from the declarations
(:mod:`tendon_gym.core.params` for the config fields, :mod:`tendon_gym.core.layout` for the
observation, ``info``, kernel parameter rows and state rows), so the docs cannot drift
from the code: ``python -m tendon_gym.doc_tables docs/*.md`` rewrites every block
between ``<!-- NAME:start -->`` and ``<!-- NAME:end -->`` in the files given, and the code
generated from the declarations (:data:`CODE`: the switched terms' dispatch in
``dynamics.py``); a test keeps them equal. ``python -m tendon_gym.doc_tables --block
NAME FROM PAGE`` puts a measured table (the text of FROM, e.g. ``results.md`` as
``evaluate.py`` wrote it) into PAGE's block NAME.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable
from pathlib import Path

from tendon_gym.core import layout
from tendon_gym.core.config import EnvConfig
from tendon_gym.core.params import parameter_table


def _table(header: tuple[str, ...], rows: list[tuple[str, ...]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def observation_table() -> str:
    """Index, name, unit, bound at the defaults and sensor model of each observation."""
    high = layout.observation_high(EnvConfig())
    return _table(
        ("idx", "name", "unit", "bound (defaults)", "what"),
        [(str(i), f"`{o.name}`", o.unit, f"±{float(high[i]):.4g}", o.what)
         for i, o in enumerate(layout.OBS)],
    )


def info_table() -> str:
    """The true per-step quantities the kernels hand out (``info``)."""
    return _table(("name", "unit", "info key", "what"),
                  [(f"`{a.name}`", a.unit, f"`{a.key}`" if a.key else "", a.what)
                   for a in layout.AUX])


def _formula(value: Callable[[EnvConfig, int], float]) -> str:
    """The source text of a row's value: the lambda's body."""
    src = inspect.getsource(value).strip()
    body = src.split("lambda c, n:", 1)[1]
    depth, out = 0, []
    for ch in body:  # cut at the comma that ends the lambda's expression
        depth += ch in "([{"
        depth -= ch in ")]}"
        if depth < 0 or (depth == 0 and ch == ","):
            break
        out.append(ch)
    return " ".join("".join(out).split())


def kernel_parameter_table() -> str:
    """Every packed parameter row: index, name, unit, formula from the EnvConfig ``c``
    (and the horizon ``n``), whether the physics reads it, what it is."""
    return _table(
        ("row", "name", "unit", "value (c = EnvConfig, n = horizon)", "physics", "what"),
        [(str(i), f"`{r.name}`", r.unit, f"`c.{r.field}`" if r.field else f"`{_formula(r.value)}`",
          "✓" if r.physics else "",
          r.what) for i, r in enumerate(layout.PARAMS)],
    )


def state_table() -> str:
    """Every state row of an env: index, name, unit, what it is."""
    return _table(("row", "name", "unit", "what"),
                  [(str(i), f"`{r.name}`", r.unit, r.what) for i, r in enumerate(layout.STATE)])


TABLES: dict[str, Callable[[], str]] = {
    "params": parameter_table,
    "observation": observation_table,
    "info": info_table,
    "kernel-params": kernel_parameter_table,
    "state": state_table,
}


#: the code generated from the declarations: (file of the package, block name)
CODE = {"switch-dispatch": "core/dynamics.py"}


def switch_dispatch() -> str:
    """``dynamics._advance_switched``: a call of ``_advance`` with the switched-term mask a
    constant, one per combination of :data:`tendon_gym.core.layout.SWITCHES` (so the compiler
    makes a copy of the loops per combination, each without the terms that are off)."""
    n = 1 << len(layout.SWITCHES)
    names = ", ".join(layout.SWITCHES)
    lines = ["@njit(**PHYS_JIT)",
             "def _advance_switched(w: np.ndarray, m: int, nmin: int, nmax: int, on: int) -> None:",
             f'    """:func:`_advance` with ``on`` (bits of {names}) a constant at each call: a',
             "    copy of the loops per combination of switched terms, each without the code of",
             '    the terms that are off."""']
    for k in range(n):
        lines.append(f"    {'if' if k == 0 else 'elif' if k < n - 1 else 'else'}"
                     + (f" on == {k}:" if k < n - 1 else ":"))
        lines.append(f"        _advance(w, m, nmin, nmax, {k})")
    return "\n".join(lines)


def code_blocks(text: str) -> dict[str, str]:
    """The generated code blocks found in a source file's ``text``."""
    out = {}
    for name in CODE:
        a, b = f"# <generated: {name}>", f"# </generated: {name}>"
        if a in text:
            out[name] = text.split(a, 1)[1].split("\n", 1)[1].split(b, 1)[0].strip()
    return out


def update_code() -> None:
    """Rewrite the generated code blocks of the package's sources (:data:`CODE`)."""
    makers = {"switch-dispatch": switch_dispatch}
    for name, fname in CODE.items():
        path = Path(__file__).parent / fname
        text = path.read_text()
        a, b = f"# <generated: {name}>", f"# </generated: {name}>"
        head, rest = text.split(a, 1)
        first, rest = rest.split("\n", 1)
        _, tail = rest.split(b, 1)
        new = f"{head}{a}{first}\n{makers[name]()}\n{b}{tail}"
        if new != text:
            path.write_text(new)


def blocks(text: str) -> dict[str, str]:
    """The text of each generated block ``NAME`` found in ``text``."""
    out = {}
    for name in TABLES:
        a, b = f"<!-- {name}:start -->", f"<!-- {name}:end -->"
        if a in text:
            out[name] = text.split(a, 1)[1].split(b, 1)[0].strip()
    return out


def update_file(path: str | Path, extra: dict[str, str] | None = None) -> None:
    """Rewrite every generated block of the file at ``path``; ``extra``: blocks whose text
    is given (name -> text), e.g. the results tables an evaluation wrote."""
    text = Path(path).read_text()
    makers = {**TABLES, **{k: (lambda v=v: v) for k, v in (extra or {}).items()}}
    for name, make in makers.items():
        a, b = f"<!-- {name}:start -->", f"<!-- {name}:end -->"
        if a in text:
            head, rest = text.split(a, 1)
            _, tail = rest.split(b, 1)
            text = f"{head}{a}\n{make()}\n{b}{tail}"
    Path(path).write_text(text)


if __name__ == "__main__":  # pragma: no cover
    import sys

    if len(sys.argv) == 5 and sys.argv[1] == "--block":  # --block NAME FROM.md PAGE.md
        update_file(sys.argv[4], {sys.argv[2]: Path(sys.argv[3]).read_text().strip()})
    elif len(sys.argv) > 1:
        update_code()
        for f in sys.argv[1:]:
            update_file(f)
    else:
        for name, make in TABLES.items():
            print(f"## {name}\n\n{make()}\n")
