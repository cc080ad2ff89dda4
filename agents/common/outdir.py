"""Output folders: a tool deletes only what it wrote.

Every folder a tool of this package writes (a training run, evaluation results, the
demo's report, a shipped model, an Optuna study) carries a manifest, ``manifest.json``:
the tool's name and every file and folder it wrote there. The rules, the same for every
tool:

- A new or empty folder is claimed and written.
- A folder that holds anything no manifest lists (the user's ``thesis.tex``, another
  tool's output) is never written into by a new run and never emptied: the refusal names
  those files.
- ``overwrite`` removes exactly the files and folders the manifest lists, then writes
  afresh; it refuses the working directory, the home directory, ``/`` and any parent of
  the working directory, and a folder another tool wrote.
- ``resume`` (training) keeps the folder and goes on adding to its manifest.

A folder that a tool writes inside its own output (the demo's training run) has a
manifest of its own and is listed in the outer one as a folder it made. Writes go
through :mod:`tendon_gym.agents.common.io`, which records each file in the manifest of the
innermost folder being written in this process (:func:`note`).
"""

from __future__ import annotations

import fcntl
import json
import os
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

MANIFEST = "manifest.json"
#: what each tool's output is called in messages
KINDS = {"train.py": "a training run", "evaluate.py": "evaluation results",
         "demo.py": "a demo report", "reproduce-paper": "the paper's figures",
         "ship": "a shipped model", "optimize": "an Optuna study",
         "time_to_quality": "time-to-quality runs",
         "bench_scaleout": "the scale-out benchmark's runs"}


class OutputError(ValueError):
    """A folder a tool may not write or replace; the message says what it holds."""


def read_manifest(folder: Path) -> dict[str, Any] | None:
    """The manifest of ``folder`` ({"tool", "files", "dirs"}), or None."""
    p = Path(folder) / MANIFEST
    if not p.is_file():
        return None
    try:
        m = json.loads(p.read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(m, dict) or not isinstance(m.get("files"), list):
        return None
    m.setdefault("dirs", [])
    return m


def _entries(folder: Path) -> tuple[list[str], list[str]]:
    """(files, folders) below ``folder``, relative POSIX paths, links not followed."""
    files, dirs = [], []
    for root, dnames, fnames in os.walk(folder, followlinks=False):
        rel = Path(root).relative_to(folder)
        for d in dnames:
            p = Path(root) / d
            (files if p.is_symlink() else dirs).append((rel / d).as_posix())
        files += [(rel / f).as_posix() for f in fnames]
    return sorted(files), sorted(dirs)


def foreign(folder: Path, manifest: dict[str, Any] | None = None) -> list[str]:
    """What in ``folder`` its manifest does not account for (relative paths; a folder
    of another tool's, or with nothing of ours in it, as ``name/``). Everything when
    there is no manifest."""
    folder = Path(folder)
    manifest = read_manifest(folder) if manifest is None else manifest
    mine = set(manifest["files"]) | {MANIFEST} if manifest else set()
    made = set(manifest["dirs"]) if manifest else set()
    out: list[str] = []

    def visit(d: Path, rel: str) -> None:
        for entry in sorted(os.listdir(d)):
            p, r = d / entry, f"{rel}{entry}"
            if p.is_dir() and not p.is_symlink():
                if r not in made:  # not a folder this tool made: all of it is foreign
                    out.append(r + "/")
                elif (p / MANIFEST).is_file():  # a nested tool's folder: its own manifest
                    out.extend(f"{r}/{x}" for x in foreign(p))
                else:
                    visit(p, r + "/")
            elif r not in mine:
                out.append(r)

    if folder.is_dir():
        visit(folder, "")
    return out


def describe(folder: Path) -> str:
    """What ``folder`` holds, for a message."""
    folder = Path(folder)
    m = read_manifest(folder)
    strange = foreign(folder, m)
    parts = []
    if m:
        parts.append(f"{KINDS.get(m.get('tool'), 'output')} written by {m.get('tool')} "
                     f"({len(m['files'])} files)")
    if strange:
        shown = ", ".join(strange[:5]) + (f" and {len(strange) - 5} more"
                                          if len(strange) > 5 else "")
        parts.append(f"{len(strange)} {'entry' if len(strange) == 1 else 'entries'} no "
                     f"tendon-gym tool wrote there ({shown})")
    return " and ".join(parts) or "nothing"


def _protected(folder: Path) -> str | None:
    """Why ``folder`` may never be emptied, or None."""
    here = Path.cwd().resolve()
    if folder == here:
        return "it is the working directory"
    if folder == Path.home().resolve():
        return "it is the home directory"
    if folder == Path(folder.anchor):
        return "it is the file system's root"
    if here.is_relative_to(folder):
        return "it holds the working directory"
    return None


def check(folder: Path, tool: str, overwrite: bool = False, resume: bool = False,
          flag: str | None = "--overwrite") -> None:
    """``OutputError`` (saying what the folder holds) unless ``tool`` may write
    ``folder`` as asked: a new or empty folder; with ``overwrite`` one that holds only
    what ``tool`` wrote; with ``resume`` one that ``tool`` wrote (a training run).
    ``flag``: how the user asks ``tool`` to replace its earlier output (None: it always
    does, as the demo), named in the messages."""
    replaces = f"{tool} {flag}" if flag else tool
    folder = Path(folder).expanduser()
    if folder.exists() and not folder.is_dir():
        raise OutputError(f"{folder} is a file, not a folder")
    if not folder.exists() or not any(folder.iterdir()):
        return
    real = folder.resolve()
    m = read_manifest(real)
    strange = foreign(real, m)
    if resume:
        if m is not None and m.get("tool") != tool:
            raise OutputError(f"{folder} holds {describe(real)}, not a run of {tool}")
        return
    if not overwrite:
        if m is None:
            raise OutputError(f"{folder} holds {describe(real)}: give a new or empty folder")
        hint = (f"continue it with --resume {folder}, " if tool == "train.py" and
                m.get("tool") == tool else "")
        raise OutputError(f"{folder} already holds {describe(real)}: {hint}replace it with "
                          "--overwrite, or give another folder")
    why = _protected(real)
    if why:
        raise OutputError(f"refusing to empty {folder}: {why}")
    if m is not None and m.get("tool") != tool:
        raise OutputError(f"{folder} holds {describe(real)}; {replaces} replaces only "
                          f"what {tool} wrote: give another folder")
    if strange:
        raise OutputError(f"{folder} holds {describe(real)}: {replaces} removes only what "
                          f"{tool} wrote, so it leaves this folder alone; move those out or "
                          "give another folder")


def remove_written(folder: Path) -> None:
    """Delete what ``folder``'s manifest lists (nested tools' folders it made included,
    by their own manifests), the manifest, then the folders it made once empty."""
    folder = Path(folder).resolve()
    m = read_manifest(folder)
    if m is None:
        return
    for rel in m["files"]:
        p = folder / rel
        if p.resolve().is_relative_to(folder) and (p.is_file() or p.is_symlink()):
            p.unlink()
    for rel in sorted(m["dirs"], key=lambda r: -r.count("/")):  # deepest first
        p = folder / rel
        if p.is_dir() and not p.is_symlink():
            remove_written(p)
            try:
                p.rmdir()
            except OSError:  # something not ours is inside: it stays
                pass
    (folder / MANIFEST).unlink(missing_ok=True)


@dataclass
class OutputFolder:
    """A folder being written by ``tool`` in this process (see :func:`writing`)."""

    path: Path
    tool: str
    created: bool  #: new or empty when claimed: removable if the tool keeps nothing
    files: set[str] = field(default_factory=set)
    dirs: set[str] = field(default_factory=set)

    def _record(self, path: Path) -> bool:
        """Record a file below the folder and the folders on its way; whether it is new."""
        rel = Path(os.path.abspath(path)).relative_to(self.path)
        new = rel.as_posix() not in self.files
        self.files.add(rel.as_posix())
        for parent in rel.parents:
            if parent != Path(".") and parent.as_posix() not in self.dirs:
                self.dirs.add(parent.as_posix())
                new = True
        return new

    def add(self, path: Path) -> None:
        """Record a file written below the folder (and the folders on its way)."""
        if self._record(path):
            self.save()

    def add_dir(self, path: Path) -> None:
        """Record a folder made below this one (a nested tool's output, say)."""
        rel = Path(os.path.abspath(path)).relative_to(self.path)
        before = len(self.dirs)
        self.dirs.update(p.as_posix() for p in (rel, *rel.parents) if p != Path("."))
        if len(self.dirs) != before:
            self.save()

    def adopt(self, sub: Path) -> None:
        """Record every file below ``sub``, a folder this tool made that another library
        fills (SB3's tensorboard logs)."""
        sub = Path(os.path.abspath(sub))
        if sub.is_dir():
            for rel in _entries(sub)[0]:
                self._record(sub / rel)
            self.add_dir(sub)
            self.save()

    def save(self) -> None:
        """Write the manifest, merged with what other processes writing the same folder
        (an Optuna study's workers) recorded there meanwhile, under a lock on the folder."""
        fd = os.open(self.path, os.O_RDONLY)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX)
            on_disk = read_manifest(self.path)
            if on_disk is not None and on_disk.get("tool") == self.tool:
                self.files.update(on_disk["files"])
                self.dirs.update(on_disk["dirs"])
            data = {"tool": self.tool, "files": sorted(self.files), "dirs": sorted(self.dirs)}
            _write_manifest(self.path, data)
        finally:
            os.close(fd)  # (releases the lock)

    def discard(self) -> None:
        """Remove what the tool wrote here, and the folder itself if it made it and it is
        then empty (a run interrupted before it had anything worth keeping)."""
        self.save()
        remove_written(self.path)
        if self.created:
            try:
                self.path.rmdir()
            except OSError:
                pass


_open: list[OutputFolder] = []  # the folders being written in this process, outer first


def claim(folder: Path, tool: str, overwrite: bool = False,
          resume: bool = False) -> OutputFolder:
    """Check ``folder`` (:func:`check`), then make it ready: with ``overwrite`` its old
    files removed, with ``resume`` its manifest read on."""
    check(folder, tool, overwrite, resume)
    path = Path(os.path.abspath(Path(folder).expanduser()))
    created = not path.exists() or not any(path.iterdir())
    old = read_manifest(path) if path.exists() else None
    if overwrite and old is not None and not resume:
        remove_written(path)
        old, created = None, not any(path.iterdir()) if path.exists() else True
    path.mkdir(parents=True, exist_ok=True)
    out = OutputFolder(path, tool, created)
    if old is not None:
        out.files, out.dirs = set(old["files"]), set(old["dirs"])
    out.save()
    for outer in reversed(_open):
        if path.is_relative_to(outer.path) and path != outer.path:
            outer.add_dir(path)
            break
    return out


@contextmanager
def writing(folder: Path, tool: str, overwrite: bool = False,
            resume: bool = False) -> Iterator[OutputFolder]:
    """``with writing(out, "train.py") as folder:`` claims ``out`` (:func:`claim`); the
    files written below it meanwhile through :mod:`tendon_gym.agents.common.io` go into its
    manifest."""
    out = claim(folder, tool, overwrite, resume)
    _open.append(out)
    try:
        yield out
    finally:
        _open.remove(out)


def record(folder: Path, paths: list[Path]) -> None:
    """Add ``paths`` (files moved into ``folder`` rather than written by
    :mod:`tendon_gym.agents.common.io`) to ``folder``'s manifest, if it has one."""
    m = read_manifest(folder)
    if m is None or not paths:
        return
    out = OutputFolder(Path(os.path.abspath(folder)), m["tool"], False)
    for p in paths:
        out._record(p)
    out.save()  # (merged with what the manifest lists)


def settle_staged(folder: Path, stage: Path, target: Path, marker: str) -> None:
    """Move the files staged in ``stage`` into ``target`` (both below ``folder``, whose
    manifest gets their new names) if the ``marker`` file says all of them were written;
    else drop them. Either way ``stage`` is left without the files the tool wrote there
    (only those the manifest lists are moved or dropped)."""
    m = read_manifest(folder)
    if not stage.is_dir() or m is None:
        return
    root = Path(os.path.abspath(folder))
    ours = [f for f in sorted(stage.iterdir())
            if Path(os.path.abspath(f)).relative_to(root).as_posix() in m["files"]]
    if any(f.name == marker for f in ours):
        moved = [target / f.name for f in ours if f.name != marker]
        record(folder, moved)
        for f in moved:
            os.replace(stage / f.name, f)
    for f in ours:
        f.unlink(missing_ok=True)
    forget(folder, ours)


def _write_manifest(folder: Path, data: dict[str, Any]) -> None:
    """Write ``folder``'s manifest through a temp file, the caller holding the folder's
    lock. A manifest temp file already there is a writer's that was killed mid-write (a
    live one would hold the lock): it is removed, this tool having written it."""
    for stale in folder.glob(f".{MANIFEST}.*.tmp"):
        stale.unlink(missing_ok=True)
    tmp = folder / f".{MANIFEST}.{os.getpid()}.tmp"
    tmp.write_text(json.dumps(data, indent=1) + "\n")
    os.replace(tmp, folder / MANIFEST)


def forget(folder: Path, paths: list[Path]) -> None:
    """Drop ``paths`` (files the tool moved away or removed) from ``folder``'s manifest,
    and from the manifest this process keeps of it if it is writing it."""
    root = Path(os.path.abspath(folder))
    gone = {Path(os.path.abspath(p)).relative_to(root).as_posix() for p in paths}
    if not gone:
        return
    for out in _open:
        if out.path == root:
            out.files -= gone
    fd = os.open(root, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        m = read_manifest(root)
        if m is not None:
            m["files"] = [f for f in m["files"] if f not in gone]
            _write_manifest(root, m)
    finally:
        os.close(fd)


def pack(folder: Path) -> bytes:
    """``folder``'s files (its manifest among them) as a tar.gz in memory."""
    import io
    import tarfile

    buf = io.BytesIO()
    with tarfile.open(fileobj=buf, mode="w:gz") as tar:
        tar.add(folder, arcname=".")
    return buf.getvalue()


def unpack(data: bytes, folder: Path, tool: str) -> None:
    """A :func:`pack`-ed folder of ``tool``'s into ``folder``: a new or empty one, or one
    that holds only what ``tool`` wrote, which is replaced (:func:`check`)."""
    import io
    import tarfile

    check(folder, tool, overwrite=True)
    remove_written(folder)
    folder.mkdir(parents=True, exist_ok=True)
    with tarfile.open(fileobj=io.BytesIO(data), mode="r:gz") as tar:
        tar.extractall(folder, filter="data")


def note(path: Path) -> None:
    """Record ``path`` in the innermost folder being written that holds it (if any)."""
    if not _open:
        return
    p = Path(os.path.abspath(path))
    for out in reversed(_open):
        if p.is_relative_to(out.path):
            if p.name != MANIFEST or p.parent != out.path:
                out.add(p)
            return
