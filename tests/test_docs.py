"""The README stays true to the code."""

from __future__ import annotations

from pathlib import Path

from tendon_gym.doc_tables import TABLES, blocks

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_tables_are_the_generated_ones():
    """Every table generated from the declarations (config fields, observation, info,
    kernel parameter and state rows) is in the README and equal to what the code gives."""
    found = blocks(README.read_text())
    assert set(found) == set(TABLES), f"README lacks generated blocks {set(TABLES) - set(found)}"
    for name, make in TABLES.items():
        assert found[name] == make().strip(), (
            f"README table {name!r} is stale: run `python -m tendon_gym.doc_tables --readme "
            "README.md`")


def test_readme_gives_the_two_commands():
    text = README.read_text()
    assert "make demo" in text and "make test" in text


ROOT = README.parent


def _local_references(text: str) -> set[str]:
    """Relative link targets and image paths, and every ``name.md`` mentioned."""
    import re

    refs = {m.group(1) for m in re.finditer(r"\]\(([^)#\s]+)", text)}
    refs = {r for r in refs if not re.match(r"[a-z]+://", r)}
    refs |= set(re.findall(r"(?<![\w/.-])((?:[\w.-]+/)*[\w.-]+\.md)\b", text))
    return refs


#: files the tools write (named in the docs as outputs, not as files of the repository)
GENERATED = {"REPORT.md", "results.md", "targets.md"}


def test_every_file_the_readme_and_docs_name_exists():
    missing = []
    for doc in [README, *sorted((ROOT / "docs").glob("*.md"))]:
        for ref in _local_references(doc.read_text()):
            if ref.startswith(("runs/", "OUT/")) or Path(ref).name in GENERATED:
                continue
            base = ROOT if ref.startswith(("docs/", "models/", "agents/", "tendon_gym/",
                                           "benchmarks/", "tests/")) else doc.parent
            target = (base / ref) if not (ROOT / ref).exists() else ROOT / ref
            if not target.exists():
                missing.append(f"{doc.name}: {ref}")
    assert not missing, f"named but missing: {missing}"


def test_the_reference_finder_sees_links_and_md_names():
    refs = _local_references("see [x](docs/a.png) and NOTES.md, not [y](https://e.org/z.md)")
    assert refs == {"docs/a.png", "NOTES.md"}
