"""A griffe extension for the API page (mkdocs.yml loads it):

- Sphinx-style roles in the docstrings (``:class:`~tendon_gym.core.config.EnvConfig```,
  ``:mod:``, ``:func:``, ``:meth:``, ``:data:``, ``:attr:``) become mkdocstrings
  cross-references (optional ones: a target not on the API page renders as code);
- the fields of the parameter dataclasses get their unit and source (their declared
  metadata, the one place they are written) as docstrings, so the page lists them.
"""

from __future__ import annotations

import dataclasses
import importlib
import re
from typing import Any

import griffe

_ROLE = re.compile(r":(?:class|mod|func|meth|data|attr|obj):`(~?)([\w.]+)`")


def _link(m: re.Match) -> str:
    short, target = m.group(1), m.group(2)
    title = target.rsplit(".", 1)[-1] if short else target
    # the page documents the repository's agents/ folder as ``agents``
    ident = target.replace("tendon_gym.agents.", "agents.", 1)
    return f'<autoref identifier="{ident}" optional><code>{title}</code></autoref>'


class TendonDocs(griffe.Extension):
    def on_object(self, *, obj: griffe.Object, **kwargs: Any) -> None:
        if obj.docstring is not None:
            obj.docstring.value = _ROLE.sub(_link, obj.docstring.value)

    def on_class_members(self, *, cls: griffe.Class, **kwargs: Any) -> None:
        if not cls.path.startswith(("tendon_gym.core.params.", "agents.")):
            return
        module = cls.module.path.replace("agents.", "tendon_gym.agents.", 1) \
            if cls.module.path.startswith("agents.") else cls.module.path
        try:
            runtime = getattr(importlib.import_module(module), cls.name)
        except Exception:  # noqa: BLE001 - documentation only: leave the class as it is
            return
        if not dataclasses.is_dataclass(runtime):
            return
        for f in dataclasses.fields(runtime):
            member = cls.members.get(f.name)
            if member is None or member.docstring is not None or "unit" not in f.metadata:
                continue
            default = "" if f.default is dataclasses.MISSING else f"{f.default!r} "
            text = (f"Default {default}{f.metadata['unit']}. "
                    f"{f.metadata.get('source', '')}").strip()
            member.docstring = griffe.Docstring(text, parent=member)
